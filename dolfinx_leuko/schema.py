"""The scene schema: every key of the scene kinds' tables, defined once (docs/model.md).

A key (:class:`Key`) is a table and a name (``mesh.h_cut``) with its unit, its default, its
validated range and a one-line description. The range may depend on the scene's
``[parameters]`` (the cell radius R_c, the channel height D): a bound is then a function of
the :class:`~dolfinx_leuko.params.Parameters`. The keys several kinds take (``SHARED``) have
one range for all of them; a kind (:class:`Kind`, in ``KINDS``) lists the keys it takes, with
its own default where the kinds differ, and adds its own keys.

:func:`resolve` checks a scene's tables against its kind (pydantic for the structure: unknown
keys, types, choices; then every number converted to CGS and range-checked) and returns one
resolved object per scene: the kind's keys as attributes in CGS (cm, s, dyn/cm², dyn/cm),
the defaults filled in. An error names the file (or the ``--set`` item the value came from),
the table and key, the value and what is allowed (:func:`dolfinx_leuko.scene.describe_error`).

``KINDS`` is the one list of scene kinds (:mod:`dolfinx_leuko.scene` takes the allowed
``kind`` from it, :mod:`dolfinx_leuko.runners` the module that runs each kind).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

from pydantic import ConfigDict, Field, ValidationError, create_model

Bound = float | Callable[[Any], float]  # a number, or one of the scene's Parameters


@dataclass(frozen=True)
class Key:
    """One key of a kind's tables.

    Attributes:
        table, name: where it is written (``[table] name = ...``).
        type: ``"quantity"`` (a number in ``unit`` or a string with units), ``"number"``
            (a plain number), ``"int"``, ``"choice"`` (one of ``choices``), ``"text"``.
        unit: the CGS unit of a quantity (pint syntax; "" dimensionless).
        default: the default as a scene would write it (converted like a given value);
            None: no value (the key is optional) or, with ``default_from``, that parameter.
        low, high: the validated range, inclusive (``low_open``: low excluded); a bound may be
            a function of the scene's Parameters.
        description: one line: what it is (and why the range is what it is).
        default_from: the default is ``parameters.<default_from>``.
    """

    table: str
    name: str
    type: str
    description: str
    unit: str = ""
    default: Any = None
    low: Bound = -math.inf
    high: Bound = math.inf
    low_open: bool = False
    choices: tuple = ()
    default_from: str = ""

    @property
    def dotted(self) -> str:
        """``table.name``."""
        return f"{self.table}.{self.name}"

    def bounds(self, p) -> tuple[float, float]:
        """The range for the scene's parameters ``p``."""
        lo = self.low(p) if callable(self.low) else self.low
        hi = self.high(p) if callable(self.high) else self.high
        return float(lo), float(hi)

    def range_text(self, p=None) -> str:
        """The range as written in the errors: ``[1e-07, 1e-05] cm``, ``(0, 0.5]``."""
        if self.type == "choice":
            return "one of " + ", ".join(map(repr, self.choices))
        if p is None and (callable(self.low) or callable(self.high)):
            return f"{'(' if self.low_open else '['}{_bound_text(self.low)}, " \
                   f"{_bound_text(self.high)}]{' ' + self.unit if self.unit else ''}"
        lo, hi = self.bounds(p)
        unit = f" {self.unit}" if self.unit else ""
        return f"{'(' if self.low_open else '['}{lo:g}, {hi:g}]{unit}"

    def annotation(self):
        """The pydantic type of the key's value."""
        if self.type == "quantity":
            return float | str | None
        if self.type == "number":
            return float | None
        if self.type == "int":
            return int
        if self.type == "choice":
            return Literal[self.choices]
        return str | None

    def field(self):
        """The pydantic field (ranges of integers checked by pydantic)."""
        if self.type == "int":
            kw = {}
            if math.isfinite(self.low):
                kw["ge"] = int(self.low)
            if math.isfinite(self.high):
                kw["le"] = int(self.high)
            return Field(self.default, **kw, description=self.description)
        return Field(self.default, description=self.description)

    def resolve(self, value: Any, p) -> Any:
        """The value (None: the default) in CGS, range-checked (ParameterError)."""
        from dolfinx_leuko.params import ParameterError, quantity

        if value is None and self.default_from:
            value = getattr(p, self.default_from)
        if value is None or self.type in ("choice", "text"):
            return value
        if self.type == "int":
            return int(value)
        if self.type == "number":
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ParameterError(f"{self.dotted} = {value!r}: expected a number")
            x = float(value)
        else:
            x = quantity(self.dotted, value, self.unit)
        lo, hi = self.bounds(p)
        # a relative 1e-12 of slack so that "1 um" (9.99...e-5 cm after conversion) is in range
        lo_ok = x > lo if self.low_open else x >= lo - 1e-12 * abs(lo)
        if not (math.isfinite(x) and lo_ok and x <= hi + 1e-12 * abs(hi)):
            unit = f" {self.unit}" if self.unit else ""
            raise ParameterError(f"{self.dotted} = {x:g}{unit} is outside the validated range "
                                 f"{self.range_text(p)}")
        return x


def _bound_text(b: Bound) -> str:
    return getattr(b, "text", "?") if callable(b) else f"{b:g}"


def _of_radius(factor: float) -> Callable:
    """A bound ``factor`` × R_c (``parameters.cell_radius``)."""
    def bound(p):
        return factor * p.cell_radius
    bound.text = f"{factor:g} R_c"
    return bound


def _channel(p) -> float:
    return p.channel_height


_channel.text = "D"

_CL = "parameters.initial_contact_length"

# -- the keys several kinds take: one range each -------------------------------------------
SHARED: dict[str, Key] = {k.dotted: k for k in [
    Key("shape", "contact_length", "quantity",
        "contact length L_c0 of the cell at t0 (the cap's chord for drag; the bonded zone "
        "otherwise); one range for every kind: [1e-5 cm, 1.99 R_c] (a cap below 0.1 um is the "
        "circle, shape.type = 'circle'; 1.99 R_c: shapes.cap needs L_c < 2 R_c)",
        unit="cm", default_from="initial_contact_length", low=1e-5, high=_of_radius(1.99)),
    Key("mesh", "level", "int",
        "refinement level of the exterior flow mesh: every mesh size halves per level",
        low=0, high=6),
    Key("mesh", "edge", "quantity",
        "shell element size at the contact (its edges; the whole zone with a margin)",
        unit="cm", low=1e-7, high=1e-5),
    Key("mesh", "h_cut", "quantity",
        "gap below which the contact wedges are cut from the exterior flow domain; one range "
        "for every kind: [1e-8 cm, 0.2 R_c]; the bonded kinds also need h_cut >= 2 L_b "
        "(BONDED_H_CUT)",
        unit="cm", low=1e-8, high=_of_radius(0.2)),
    Key("time", "end", "quantity",
        "end time of the run (adhesion: default t_p + time.after_peeling)",
        unit="s", low=1e-6, high=1e5),
    Key("time", "max_step", "quantity", "largest time step", unit="s", low=1e-8, high=1e3),
    Key("time", "max_change", "number",
        "largest change of the bond density per step, as a fraction of N_b0",
        low=0.0, high=0.5, low_open=True),
    Key("solver", "tol", "number",
        "tolerance of the shell-flow fixed point at t0 (shape change, units of R_c)",
        low=0.0, high=1e-2, low_open=True),
    Key("solver", "relax", "number",
        "first under-relaxation factor of the fluid traction in the t0 fixed point (then "
        "Aitken's; 1: none)",
        low=0.0, high=1.0, low_open=True),
    Key("solver", "rate_law", "choice",
        "bond kinetics: 'dembo' (eqs 8-9) or 'bell' (ref 3)",
        choices=("dembo", "bell"), default="dembo"),
]}


def shared(dotted: str, **default) -> Key:
    """A shared key, with a kind's own default (``default=...``) if given."""
    key = SHARED[dotted]
    return dataclasses.replace(key, **default) if default else key


@dataclass(frozen=True)
class Check:
    """A condition on a resolved value beyond its range, for the kinds that list it.

    ``ok(value, p, values)``: whether ``value`` (CGS) is acceptable with the parameters ``p``
    and the kind's other resolved ``values`` (by key name); ``why(value, p, values)``: what is
    wrong, after ``dotted = value unit``.
    """

    dotted: str
    ok: Callable[[Any, Any], bool]
    why: Callable[[Any, Any], str]


# the bonded scenes (equilibrium, adhesion) wet the outline above h_cut only: the bonded
# membrane, near y = L_b, must stay below it (docs/model.md §2.2)
BONDED_H_CUT = Check(
    "mesh.h_cut", lambda v, p, _: v >= 2.0 * p.bond_length * (1.0 - 1e-12),
    lambda v, p, _: f"is below 2 L_b = {2.0 * p.bond_length:g} cm (parameters.bond_length): the "
                 f"bonded membrane (near y = L_b) would be wetted (docs/model.md §2.2)")

# the t0 bonds (at N_b0 over the contact) must stand on ligands
LIGANDS_UNDER_CONTACT = Check(
    "wall.ligand_end", lambda v, p, k: v >= 0.5 * k["contact_length"] * (1.0 - 1e-12),
    lambda v, p, k: f"is inside the t0 contact: it must be at least its leading edge, "
                    f"shape.contact_length / 2 = {0.5 * k['contact_length']:g} cm")


@dataclass(frozen=True)
class Kind:
    """A scene kind: the module that runs it and the keys of its tables.

    ``keys``: in the order the errors list them (by table: shape, load, wall, mesh, time,
    solver, output); ``model``: whether it reads the ``[model]`` table (the closures).
    """

    name: str
    runner: str
    description: str
    keys: tuple[Key, ...]
    model: bool = False
    checks: tuple[Check, ...] = ()

    @property
    def tables(self) -> tuple[str, ...]:
        """The tables the kind reads, in order."""
        return tuple(dict.fromkeys(k.table for k in self.keys))

    def key(self, name: str) -> Key:
        """The kind's key ``name``."""
        return next(k for k in self.keys if k.name == name)


def _kind_keys(*keys: Key) -> tuple[Key, ...]:
    order = ("shape", "load", "wall", "mesh", "time", "solver", "output")
    names = [k.name for k in keys]
    assert len(set(names)) == len(names), names
    return tuple(sorted(keys, key=lambda k: order.index(k.table)))


def _bonded_zone(level: int) -> tuple[Key, ...]:
    """The keys of the kinds whose ring is bonded over L_c0 (equilibrium, adhesion)."""
    return (shared("shape.contact_length"), shared("mesh.level", default=level),
            shared("mesh.edge", default="20 nm"), shared("mesh.h_cut", default="0.1 um"))


_KINDS = [
    Kind("drag", "dolfinx_leuko.runners.drag",
         "exterior flow around a prescribed rigid cell shape (Figs 5, 6, 7)", _kind_keys(
             Key("shape", "type", "choice", "the cell's shape",
                 choices=("cap", "circle", "ellipse", "points"), default="cap"),
             shared("shape.contact_length"),
             Key("shape", "aspect", "number",
                 "ellipse: H_c/W_c, at the enclosed area of parameters.area_rule",
                 low=0.05, high=2.0),
             Key("shape", "center_height", "quantity",
                 "circle: the centre's height (resting on the wall if absent)",
                 unit="cm", low=0.0, high=_channel),
             Key("shape", "points", "text",
                 "points: a CSV file of x, y (cm), or the shape.csv of an equilibrium or peel "
                 "run"),
             shared("mesh.level", default=1),
             Key("mesh", "degree", "choice", "velocity degree (P2/P1 or P3/P2)",
                 choices=(2, 3), default=2),
             shared("mesh.h_cut", default="0.04 um"))),
    Kind("equilibrium", "dolfinx_leuko.runners.equilibrium",
         "the t0 state: the ring adhered over L_c0 in equilibrium under the flow", _kind_keys(
             *_bonded_zone(level=1),
             shared("solver.tol", default=1e-8),
             shared("solver.relax", default=0.7),
             Key("solver", "max_iterations", "int", "iterations of the shell-flow fixed point",
                 default=60, low=1)),
         checks=(BONDED_H_CUT,)),
    Kind("adhesion", "dolfinx_leuko.runners.adhesion",
         "from the t0 equilibrium through t_p into peeling", _kind_keys(
             *_bonded_zone(level=0),
             Key("wall", "ligand_end", "quantity",
                 "downstream end of the ligand-coated wall, x from the middle of the t0 "
                 "contact; no bond forms beyond it (absent: ligands along the whole wall); "
                 "at least the t0 contact's leading edge, shape.contact_length / 2",
                 unit="cm", low=0.0, high=1.0),
             Key("mesh", "interior_size", "quantity", "interior (cytoplasm) element size",
                 unit="cm", default="0.6 um", low=_of_radius(0.02), high=_of_radius(0.5)),
             Key("mesh", "interior_fine", "quantity",
                 "interior boundary spacing where the shell is fine",
                 unit="cm", default="160 nm", low=1e-7, high=_of_radius(0.5)),
             Key("mesh", "interior_tol", "quantity",
                 "the interior operator is rebuilt when the membrane has moved this far since "
                 "(0: every step)", unit="cm", default="20 nm", low=0.0, high=_of_radius(0.1)),
             Key("mesh", "margin", "quantity",
                 "fine shell elements this far beyond the contact edges",
                 unit="cm", default="1 um", low=0.0, high=_of_radius(2.0)),
             shared("time.end"),
             Key("time", "limit", "quantity", "the run stops there at the latest, t_p or not",
                 unit="s", low=1e-6, high=1e5),
             Key("time", "onset_from", "quantity",
                 "a flow onset: the t0 equilibrium under this tau_w0, then tau_w",
                 unit="dyn/cm**2", low=1e-3, high=100.0),
             Key("time", "after_peeling", "quantity", "the run goes on this long after t_p",
                 unit="s", default="1 s", low=0.0, high=1e5),
             Key("time", "first_step", "quantity", "the first time step",
                 unit="s", default="1e-3 s", low=1e-9, high=10.0),
             Key("time", "min_step", "quantity",
                 "the smallest step the bond kinetics may ask for (Newton failures cut below)",
                 unit="s", default="1e-6 s", low=1e-12, high=1.0),
             shared("time.max_step", default="0.2 s"),
             shared("time.max_change", default=0.02),
             Key("time", "max_log_change", "number",
                 "largest change of ln N_b per step where bonds decay",
                 default=0.5, low=0.0, high=1.0, low_open=True),
             Key("time", "kinetics", "choice",
                 "the stretch a step's bond kinetics see: 'explicit' (at the start of the "
                 "step, first order) or 'midpoint' (predicted at its middle, second order)",
                 choices=("explicit", "midpoint"), default="midpoint"),
             Key("time", "scheme", "choice",
                 "the membrane's velocity in the cytoplasm's term: 'bdf2' (from the last "
                 "three states, second order) or 'euler' (backward Euler, first order)",
                 choices=("bdf2", "euler"), default="bdf2"),
             Key("time", "shape_tol", "quantity", "membrane motion per step",
                 unit="cm", default="20 nm", low=1e-8, high=_of_radius(0.1)),
             Key("time", "flow_tol", "quantity",
                 "the exterior flow is recomputed when the shape has moved this far",
                 unit="cm", default="20 nm", low=1e-9, high=_of_radius(0.1)),
             Key("time", "fields_every", "quantity", "fields written this often",
                 unit="s", default="1 s", low=1e-6, high=1e5),
             Key("time", "max_steps", "int", "the run stops after this many steps",
                 default=5000, low=1),
             Key("time", "detach_stretch", "number",
                 "a step without equilibrium is the cell coming off (t_e) when a bond at N_bc "
                 "or more is stretched beyond this (units of L_b); otherwise the run fails",
                 default=0.8, low=0.0, high=math.inf, low_open=True),
             shared("solver.tol", default=1e-8),
             shared("solver.relax", default=0.7),
             shared("solver.rate_law"),
             Key("output", "checkpoint_every", "int", "a checkpoint every this many steps",
                 default=10, low=1),
             Key("output", "figures", "choice",
                 "the PNG figures and renders (false: the tables, fields, checkpoints and "
                 "summary only)", choices=(True, False), default=True)),
         model=True, checks=(BONDED_H_CUT, LIGANDS_UNDER_CONTACT)),
    Kind("peel", "dolfinx_leuko.runners.peel",
         "no flow: the adhered ring pulled off the wall", _kind_keys(
             shared("shape.contact_length"),
             Key("load", "pull", "quantity", "upward load per unit width",
                 unit="dyn/cm", default=2e-3, low=0.0, high=1.0),
             Key("load", "repulsion_stiffness", "number",
                 "stiffness of the wall's repulsion (units B/R_c^3 per reference length)",
                 default=1e6, low=0.0, high=math.inf, low_open=True),
             shared("mesh.edge", default="20 nm"),
             shared("time.end", default=30.0),
             shared("time.max_change", default=0.02),
             shared("time.max_step", default=0.05),
             Key("time", "detach_stretch", "number",
                 "detachment threshold of the largest bond stretch (units of L_b)",
                 default=1.0, low=0.0, high=math.inf, low_open=True),
             shared("solver.rate_law"))),
]
KINDS: dict[str, Kind] = {k.name: k for k in _KINDS}
KIND_NAMES: tuple[str, ...] = tuple(KINDS)

# the pydantic model of each kind's tables (merged): types, choices, unknown keys
_MODELS = {
    k.name: create_model(f"{k.name.capitalize()}Tables",
                         __config__=ConfigDict(extra="forbid"),
                         __doc__=f"The tables of a {k.name} scene ({', '.join(k.tables)}).",
                         **{key.name: (key.annotation(), key.field()) for key in k.keys})
    for k in _KINDS
}


def _make_class(kind: Kind):
    fields = [(key.name, Any) for key in kind.keys]
    if kind.model:
        fields.append(("model", Any))

    def tables(self) -> dict[str, dict[str, Any]]:
        """The resolved values by table (CGS; the ``[model]`` options as a table)."""
        out: dict[str, dict[str, Any]] = {}
        for key in kind.keys:
            out.setdefault(key.table, {})[key.name] = getattr(self, key.name)
        if kind.model:
            out["model"] = self.model.model_dump()
        return out

    cls = dataclasses.make_dataclass(
        f"Resolved{kind.name.capitalize()}", fields, frozen=True,
        namespace={"tables": tables, "kind": kind.name, "__module__": __name__,
                   "__doc__": f"A {kind.name} scene's tables resolved: every key of the kind "
                              f"as an attribute, in CGS (see ``KINDS['{kind.name}']``)."})
    return cls


RESOLVED = {k.name: _make_class(k) for k in _KINDS}


def _raise(scene, msg: str, dotted: str | None = None):
    from dolfinx_leuko.scene import SceneError, origin

    where = origin(scene.source, dotted) if dotted else scene.source
    raise SceneError(f"{where}: {msg}" if where else msg) from None


def resolve(scene):
    """The scene's kind tables checked and resolved (one object, attributes in CGS).

    Raises:
        SceneError: naming the file or the ``--set`` item, the table and key, the value
            and what is allowed.
    """
    from dolfinx_leuko.params import ParameterError
    from dolfinx_leuko.scene import SceneError, describe_error

    kind = KINDS.get(scene.kind)
    if kind is None:
        raise SceneError(f"scene kind '{scene.kind}' is not available in this version "
                         f"(available: {', '.join(KINDS)})")
    given = {t: dict(getattr(scene, t) or {}) for t in ("shape", "load", "wall", "mesh",
                                                        "time", "solver", "output")}
    # a key of the kind written in another table than its own
    for table, values in given.items():
        for name in values:
            if any(k.name == name for k in kind.keys) and kind.key(name).table != table:
                own = kind.key(name).table
                allowed = [k.name for k in kind.keys if k.table == table]
                _raise(scene, f"unknown key '{name}' in [{table}] (allowed in [{table}] of "
                              f"{_a(kind.name)} scene: {', '.join(allowed) or 'none'}); "
                              f"'{name}' belongs in [{own}]", f"{table}.{name}")
    merged = {name: v for values in given.values() for name, v in values.items()}
    try:
        tab = _MODELS[kind.name].model_validate(merged)
    except ValidationError as e:
        raise SceneError(describe_error(e, scene.source)) from None
    if scene.model and not kind.model:
        _raise(scene, f"[model] is read by the adhesion scene only, not by {_a(kind.name)} "
                      "scene", "model")
    p = scene.physical()
    values = {}
    for key in kind.keys:
        try:
            values[key.name] = key.resolve(getattr(tab, key.name), p)
        except ParameterError as e:
            _raise(scene, str(e), key.dotted)
    for check in kind.checks:
        key = next(k for k in kind.keys if k.dotted == check.dotted)
        value = values[key.name]
        if value is not None and not check.ok(value, p, values):
            unit = f" {key.unit}" if key.unit else ""
            _raise(scene, f"{key.dotted} = {value:g}{unit} {check.why(value, p, values)}",
                   key.dotted)
    if kind.model:
        from dolfinx_leuko.closure import ModelOptions

        try:
            values["model"] = ModelOptions.model_validate(scene.model)
        except ValidationError as e:
            raise SceneError(describe_error(e, scene.source)) from None
    return RESOLVED[kind.name](**values)


def as_given(scene) -> dict[str, dict[str, Any]]:
    """The scene's kind tables as the scene writes them, the defaults filled in.

    Numbers and strings with units (None: a default from the parameters, or no value); for
    the ``scene.toml`` of a run.
    """
    kind = KINDS[scene.kind]
    out: dict[str, dict[str, Any]] = {}
    for key in kind.keys:
        value = (getattr(scene, key.table) or {}).get(key.name, key.default)
        out.setdefault(key.table, {})[key.name] = value
    if kind.model:
        from dolfinx_leuko.closure import ModelOptions

        out["model"] = ModelOptions.model_validate(scene.model).model_dump()
    return out


def _a(word: str) -> str:
    return f"{'an' if word[:1] in 'aeiou' else 'a'} {word}"


def table() -> list[dict[str, Any]]:
    """Every key of every kind as rows (for documentation): kind, key, unit, default, range."""
    rows = []
    for kind in _KINDS:
        for key in kind.keys:
            default = (f"parameters.{key.default_from}" if key.default_from else key.default)
            rows.append(dict(kind=kind.name, key=key.dotted, unit=key.unit, default=default,
                             range="" if key.type == "text" else key.range_text(),
                             description=key.description))
    return rows
