"""The modelling closures a scene can choose (``[model]``): this code's or the paper's.

The mechanics (eqs 1-6, 12-13) are the same in every closure: each bond is a spring with its
true stretch and acts on the membrane where it is. What differs is the stretch the bond
*kinetics* (eqs 7-9) see, and the state the run starts from. See docs/model.md, "Closures
and the comparison with the paper".

``[model]`` keys:

- ``kinetic_load``: ``"local"`` (default): the rates at every bond's own spring stretch;
  ``"paper_shared"``: the bonds of the peeling zone δ share the paper's δ-zone load
  F_b = √(F_s² + (T_z/arm)²) uniformly (eqs 12-13 with the Discussion's F_s = f_x and the
  torque balance about O): one stretch ξ_δ = F_b/(K_s n_δ) for all of them;
  ``"paper_profile"``: the local stretch profile in δ scaled so that it carries F_b.
- ``beyond_zone``: rates of bonded points beyond δ: ``"local"`` or ``"rest"`` (K+0, K−0:
  "in the region beyond the δ zone, K+ and K− were assumed to be constant and equal to K+0
  and K−0"). Default: ``"local"`` with the local load, ``"rest"`` with the paper's.
- ``load_factor``: the δ-zone load F_b times this factor (paper closures only; 1).
- ``zone_fraction``: for the kinetics, δ as this fraction of L_c instead of the rule of
  :mod:`dolfinx_leuko.physics.peeling_zone` (the zero of the bond stretch); default none.
- ``interior_flow``: ``"coupled"`` (default: the cytoplasm driven by the membrane's own
  velocity, its viscous traction in the shell's balance) or ``"paper_rotation"`` ("velocity
  boundary conditions … along the cell membrane … the pivot point of the membrane rotational
  motion … the projection point of the cell center of gravity on the substrate"): the
  membrane's velocity taken as a rotation about O, a rigid motion, whose viscous traction is
  zero; the ring is then in quasi-static elastic equilibrium at every instant and μ_c has no
  effect (the paper's Fig 10a, 10d cannot come from this closure).
- ``start``: ``"equilibrium"`` (default: t0 is the elastic equilibrium of the ring bonded
  over L_c0 under the flow) or ``"circle"`` (the ring bonded over L_c0 with no flow, the
  flow applied at t0 = 0+: "an undeformed cell shape was assumed to be a circular ring that
  touches the substrate at time t = 0", Fig 4a).

Unbonded points (below N_bc) keep the local formation rule in every closure.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from dolfinx_leuko.gather import gather_by_sigma
from dolfinx_leuko.physics.peeling_zone import (
    PeelingZone,
    balance_load,
    contact_run,
    peeling_zone,
    piecewise_linear_integral,
)

KINETIC_LOADS = ("local", "paper_shared", "paper_profile")
STARTS = ("equilibrium", "circle")


class ModelOptions(BaseModel):
    """The ``[model]`` table."""

    model_config = ConfigDict(extra="forbid")
    kinetic_load: Literal["local", "paper_shared", "paper_profile"] = "local"
    beyond_zone: Literal["local", "rest"] | None = None
    load_factor: float = Field(1.0, gt=0.0, le=10.0)
    zone_fraction: float | None = Field(None, gt=0.0, le=0.5)
    start: Literal["equilibrium", "circle"] = "equilibrium"
    interior_flow: Literal["coupled", "paper_rotation"] = "coupled"

    @property
    def paper_load(self) -> bool:
        """The kinetics see the paper's δ-zone load."""
        return self.kinetic_load != "local"

    @property
    def rest_beyond(self) -> bool:
        """Bonded points beyond δ have the rest rates K±0."""
        return (self.beyond_zone or ("rest" if self.paper_load else "local")) == "rest"

    @property
    def is_default(self) -> bool:
        """Every option at this code's own closure."""
        return not self.paper_load and not self.rest_beyond and self.load_factor == 1.0 \
            and self.start == "equilibrium" and self.zone_fraction is None \
            and self.interior_flow == "coupled"


@dataclass
class FluidResultant:
    """The fluid's resultant on the cell: F_s (dyn), T_z about O (dyn·cm), x_O (units R_c)."""

    drag: float
    torque: float
    pivot_x: float


@dataclass
class ZoneLoad:
    """What the kinetics saw in δ at the last update (CGS)."""

    zone: PeelingZone
    bonds: float        # n_δ, bonds in δ across the ring width
    force: float        # F_b (dyn), the load δ carries in the kinetics
    angle_deg: float    # θ_b = atan(F_v/F_s)
    stretch_cm: float   # the shared stretch ξ_δ (paper_shared), the trailing one otherwise


def gathered_profile(bonds, xi: np.ndarray, height: bool = False):
    """(σ, x, ξ, N) of all bond dofs on every rank, one entry per material point, sorted.

    With ``height`` also the membrane's height y: (σ, x, ξ, N, y). At a cell end the two DG1
    values differ only where a bonded zone ends; the larger N, the bonded side's, is kept
    (on a tie the dof first in σ: :func:`dolfinx_leuko.gather.gather_by_sigma`).
    """
    n = bonds.N.function_space.dofmap.index_map.size_local
    pos = bonds.positions()
    sigma = bonds.sigma[:n]
    cols = (pos[:n, 0], xi[:n], bonds.N.x.array[:n]) + ((pos[:n, 1],) if height else ())
    # σ goes in twice: a merged row carries σ rounded to the key, the profile the kept dof's own
    _, *prof = gather_by_sigma(bonds.shell.comm, sigma, sigma, *cols, merge="max", by=3)
    return tuple(prof)


class KineticLoad:
    """The stretch the kinetics see at each bond dof (units of R_c), by the chosen closure.

    Args:
        options: the ``[model]`` options.
        stiffness: K_s (dyn/cm); width: w (cm); length_scale: R_c (cm).
    """

    def __init__(self, options: ModelOptions, stiffness: float, width: float,
                 length_scale: float):
        self.options = options
        self.Ks, self.w, self.R = stiffness, width, length_scale
        self.fluid: FluidResultant | None = None
        self.last: ZoneLoad | None = None

    def zone(self, bonds, xi: np.ndarray) -> tuple[PeelingZone | None, tuple]:
        """δ of the current state and the gathered profile it was found on."""
        prof = gathered_profile(bonds, xi)
        s, x, xg, N = prof
        return peeling_zone(s, x, xg, N, contact_run(s, N > bonds.N_c),
                            self.options.zone_fraction), prof

    def stretch(self, bonds, xi: np.ndarray) -> np.ndarray:
        """ξ_k at this rank's dofs: the true ξ, or the closure's in and beyond δ."""
        o = self.options
        if not o.paper_load and not o.rest_beyond:
            return xi
        z, prof = self.zone(bonds, xi)
        if z is None:
            return xi
        s = bonds.sigma
        bonded = bonds.N.x.array > bonds.N_c
        in_d = bonded & z.contains(s) & (z.length > 0)
        beyond = bonded & ~in_d & (s > z.sigma_start)
        out = np.array(xi, dtype=float)
        if o.rest_beyond:
            out[beyond] = 0.0
        if o.paper_load:
            if self.fluid is None:
                raise RuntimeError("the paper's kinetic load needs the fluid resultant")
            load = self.last = self.load(z, self.fluid)
            if o.kinetic_load == "paper_shared":
                out[in_d] = load.stretch_cm / self.R
            else:
                sp, _, xp, Np = prof
                gross = self._gross(sp, xp, Np, z)  # K_s ∫_δ N max(ξ, 0) (dyn)
                c = load.force / gross if gross > 0 else 0.0
                out[in_d] = np.maximum(xi[in_d], 0.0) * c
                load.stretch_cm = float(np.interp(z.sigma_start, sp, xp)) * c * self.R
        return out

    def load(self, z: PeelingZone, f: FluidResultant) -> ZoneLoad:
        """The δ-zone load F_b of the paper's balance and the shared stretch (CGS)."""
        fh, fv, angle = balance_load(f.drag, f.torque, f.pivot_x, z, self.R)
        force = self.options.load_factor * float(np.hypot(fh, fv))
        n = z.bonds / self.R * self.w  # N (R_c⁻²) dσ (R_c) → per cm, × width
        xi = force / (n * self.Ks) if n > 0 else 0.0
        return ZoneLoad(z, n, force, angle, xi)

    def _gross(self, s, xi, N, z: PeelingZone) -> float:
        """K_s ∫_δ N_b max(ξ, 0) dS × w (dyn): the springs' own pull in δ."""
        return self.Ks * piecewise_linear_integral(s, N, z.sigma_start, z.sigma_end,
                                                   np.maximum(xi, 0.0)) * self.w

