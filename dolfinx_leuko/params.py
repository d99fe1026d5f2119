"""Model parameters: name, unit, default with its source, validated range (docs/model.md §1).

Every interface speaks the paper's CGS units (cm, s, g, dyn, P, erg). A scene may give a
number (read in the parameter's CGS unit) or a string with units, e.g. ``"4 um"``,
``"1.3 cP"``, ``"6 dyn/cm**2"``, converted here with pint.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from functools import cache
from typing import Any


class ParameterError(ValueError):
    """A parameter that is unknown, malformed or outside its validated range."""


@dataclass(frozen=True)
class Parameter:
    """One model parameter.

    Attributes:
        key: the scene key under ``[parameters]``.
        symbol: the paper's symbol.
        unit: the CGS unit in which values are stored (pint syntax); "" if dimensionless.
        default: default value in ``unit`` (or a string for choices).
        low, high: the validated range, inclusive, in ``unit``.
        source: where the default comes from.
        choices: allowed strings for a choice parameter.
    """

    key: str
    symbol: str
    unit: str
    default: float | str
    low: float = -math.inf
    high: float = math.inf
    source: str = ""
    choices: tuple[str, ...] = ()
    low_open: bool = False


_P = Parameter
REGISTRY: dict[str, Parameter] = {
    p.key: p
    for p in [
        _P("cell_radius", "R_c", "cm", 4.0e-4, 1.0e-4, 2.0e-3, "Table 1"),
        _P("channel_height", "D", "cm", 30.0e-4, 8.0e-4, 5.0e-2, "Table 1 and text"),
        _P("ring_width", "w", "cm", 6.0e-4, 1.0e-4, 2.0e-3, "text: ring width 6 um"),
        _P("blood_viscosity", "mu", "P", 1.3e-2, 1.0e-3, 1.0, "text: 1.3 cP"),
        _P("blood_density", "rho", "g/cm**3", 1.0, 0.0, 2.0, "assumption"),
        _P("cytoplasm_viscosity", "mu_c", "P", 100.0, 0.1, 1.0e5, "text: about 100 P"),
        _P("area_modulus", "E", "dyn/cm", 0.12, 1.0e-4, 10.0, "Table 1 (text cites 0.15)"),
        _P("tension_exponent", "n", "", 1.0, 0.5, 4.0, "text: n = 1"),
        _P("prestress_tension", "T_0", "dyn/cm", 0.035, 0.0, 1.0,
           "not given in the paper: Evans & Yeung 1989 (ref 13)"),
        _P("bending_stiffness", "B", "erg", 1.15e-9, 1.0e-13, 1.0e-7,
           "Table 1 (text and Fig 10 use 1.5e-9)"),
        _P("receptor_density", "N_r", "1/cm**2", 3.0e10, 1.0e6, 1.0e13, "Table 1: 2-5e10"),
        _P("ligand_density", "N_l", "1/cm**2", 3.0e10, 1.0e6, 1.0e13, "Table 1: 2-5e10"),
        _P("on_rate", "K+0", "cm**2/s", 5.5e-11, 1.0e-16, 1.0e-6, "Table 1"),
        _P("off_rate", "K-0", "1/s", 1.3, 1.0e-6, 1.0e4, "Table 1"),
        _P("bond_stiffness", "K_s", "dyn/cm", 4.0, 1.0e-3, 1.0e2, "Table 1"),
        _P("transition_stiffness", "K_ts", "dyn/cm", 3.96, 0.0, 1.0e2,
           "Table 1 (K_ts > K_s: catch bond)"),
        _P("bond_length", "L_b", "cm", 50.0e-7, 1.0e-7, 1.0e-4, "Table 1: 50 nm"),
        _P("repulsion_reach", "h_r", "cm", 55.0e-7, 1.0e-7, 1.0e-4,
           "model choice: the wall repels the membrane closer than h_r (a smooth, C2 "
           "non-penetration force); 1.1 L_b, so that membrane pressed onto the wall rests "
           "near the bond length, where bonds can form"),
        _P("critical_density_ratio", "N_bc/N_b0", "", 1.0e-4, 0.0, 0.5, "text: 1e-4",
           low_open=True),
        _P("temperature", "T", "K", 310.0, 273.0, 320.0, "assumption: body temperature"),
        _P("wall_shear_stress", "tau_w", "dyn/cm**2", 6.0, 0.0, 100.0,
           "paper uses 3, 6, 9", low_open=True),
        _P("initial_contact_length", "L_c0", "cm", 2.0e-4, 0.0, 8.0e-4,
           "chosen: about 2 um, the t0 contact of Figs 1(a) and 4(a)"),
        _P("area_rule", "", "", "volume/width",
           source="paper: V = area × width = 4πR_c³/3 (docs/model.md §8)",
           choices=("volume/width", "circle")),
    ]
}


@cache
def unit_registry():
    """The pint unit registry that reads every quantity with units.

    One per process, made on first use (importing pint is slow).
    """
    import pint

    return pint.UnitRegistry()


def quantity(name: str, value: Any, unit: str, low: float = -math.inf,
             high: float = math.inf) -> float:
    """A scene value (a number in ``unit`` or a string with units) in ``unit``, range-checked.

    Raises:
        ParameterError: naming ``name``, the value and the allowed range.
    """
    if isinstance(value, bool) or not isinstance(value, int | float | str):
        raise ParameterError(f"{name} = {value!r}: expected a number [{unit}] or a string")
    if isinstance(value, str):
        try:
            x = float(unit_registry().Quantity(value).to(unit or "dimensionless").magnitude)
        except Exception as e:
            raise ParameterError(f"{name} = {value!r}: cannot read it as a quantity in "
                                 f"{unit or 'no unit'} ({type(e).__name__}: {e})") from None
    else:
        x = float(value)
    if not (math.isfinite(x) and low - 1e-12 * abs(low) <= x <= high + 1e-12 * abs(high)):
        raise ParameterError(f"{name} = {x:g} {unit} is outside the validated range "
                             f"[{low:g}, {high:g}] {unit}")
    return x


def to_cgs(key: str, value: Any) -> float | str:
    """Convert a scene value of parameter ``key`` to its CGS unit and check its range.

    Raises:
        ParameterError: naming the parameter, the value and the allowed range.
    """
    if key not in REGISTRY:
        close = difflib.get_close_matches(key, REGISTRY, n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise ParameterError(f"unknown parameter 'parameters.{key}' (allowed: "
                             f"{', '.join(REGISTRY)}){hint}")
    p = REGISTRY[key]
    if p.choices:
        if value not in p.choices:
            raise ParameterError(
                f"parameters.{key} = {value!r} is not one of {', '.join(map(repr, p.choices))}"
            )
        return value
    if isinstance(value, bool):
        raise ParameterError(f"parameters.{key} = {value!r}: expected a number [{p.unit}]")
    if isinstance(value, int | float):
        x = float(value)
    elif isinstance(value, str):
        ureg = unit_registry()
        try:
            q = ureg.Quantity(value)
            x = float(q.to(p.unit or "dimensionless").magnitude)
        except Exception as e:  # pint raises several types
            raise ParameterError(
                f"parameters.{key} = {value!r}: cannot read it as a quantity in "
                f"{p.unit or 'no unit'} ({type(e).__name__}: {e})"
            ) from None
    else:
        raise ParameterError(f"parameters.{key} = {value!r}: expected a number or a string")
    if not math.isfinite(x):
        raise ParameterError(f"parameters.{key} = {value!r} is not finite")
    # a relative 1e-12 of slack so that "1 um" (9.99...e-5 cm after conversion) is in range
    lo, hi = p.low - 1e-12 * abs(p.low), p.high + 1e-12 * abs(p.high)
    lo_ok = x > p.low if p.low_open else x >= lo
    if not (lo_ok and x <= hi):
        br = "(" if p.low_open else "["
        raise ParameterError(
            f"parameters.{key} = {x:g} {p.unit} is outside the validated range "
            f"{br}{p.low:g}, {p.high:g}] {p.unit}"
        )
    return x


@dataclass(frozen=True)
class Parameters:
    """Validated model parameters in CGS units; attribute access by key."""

    values: dict[str, float | str]

    def __getattr__(self, key: str):
        try:
            return self.values[key]
        except KeyError:
            raise AttributeError(key) from None

    def replace(self, **changes) -> Parameters:
        """A copy with some values changed (validated)."""
        return make_parameters({**self.values, **changes})

    @property
    def kBT(self) -> float:
        """Thermal energy k_B T in erg (eqs 8-9)."""
        return 1.380649e-16 * self.values["temperature"]

    @property
    def reference_area(self) -> float:
        """Enclosed area the ring conserves, cm² (docs/model.md §8).

        ``volume/width``: A0 = (4/3) π R_c³ / w (the paper's V = area × w);
        ``circle``: A0 = π R_c².
        """
        R, w = self.values["cell_radius"], self.values["ring_width"]
        if self.values["area_rule"] == "circle":
            return math.pi * R**2
        return 4.0 * math.pi * R**3 / (3.0 * w)


def make_parameters(given: dict[str, Any] | None = None) -> Parameters:
    """Defaults overridden by ``given``, converted to CGS and checked (with cross-checks)."""
    vals: dict[str, float | str] = {k: p.default for k, p in REGISTRY.items()}
    for k, v in (given or {}).items():
        vals[k] = to_cgs(k, v)
    if vals["channel_height"] <= 2.0 * vals["cell_radius"]:
        raise ParameterError(
            f"parameters.channel_height = {vals['channel_height']:g} cm must exceed the cell "
            f"diameter 2*cell_radius = {2 * vals['cell_radius']:g} cm"
        )
    if vals["initial_contact_length"] >= 2.0 * vals["cell_radius"]:
        raise ParameterError(
            f"parameters.initial_contact_length = {vals['initial_contact_length']:g} cm must be "
            f"below the cell diameter {2 * vals['cell_radius']:g} cm"
        )
    P = Parameters(vals)
    lam = math.sqrt(P.reference_area / math.pi) / vals["cell_radius"]
    if lam > 1.5:
        raise ParameterError(
            f"the enclosed area A0 = {P.reference_area:g} cm^2 (parameters.area_rule = "
            f"{vals['area_rule']!r}, ring_width = {vals['ring_width']:g} cm) would need the "
            f"ring's perimeter stretched by {lam:.3g}, beyond the validated 1.5: the perimeter "
            "2*pi*cell_radius cannot enclose it"
        )
    return P


def table() -> list[dict[str, Any]]:
    """The registry as rows (for documentation and --dry-run)."""
    return [
        dict(key=p.key, symbol=p.symbol, unit=p.unit, default=p.default, low=p.low,
             high=p.high, source=p.source)
        for p in REGISTRY.values()
    ]
