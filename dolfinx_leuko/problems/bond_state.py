"""Bond state on the shell's S-mesh and its update by the kinetics (eqs 7-13).

N_b lives on the DG1 dofs of the shell's ``bond_density`` field: bonds per unit reference
length and width (Lagrangian: attached to material points, so eq 7 loses its convective
term), in units of R_c⁻² inside the shell (``density_scale`` converts to cm⁻²). Each dof has
its ligand anchor on the wall. Between mechanical solves the density is advanced by the exact
Riccati step of :mod:`dolfinx_leuko.physics.kinetics` with the rates at the current stretch
(operator splitting; no gap switch inside Newton). New bonds form only where the membrane is
within reach of the wall (|ξ| below ``reach``) and over the ligand-coated wall (anchor x up to
``ligand_end``; by default the whole wall); bonds break everywhere.

The trailing edge P_c is where N_b falls to N_bc on the upstream side of the bonded zone;
its Lagrangian speed is computed two ways: eq 11 (V_p = −(∂N/∂t)/(∂N/∂σ) at P_c) and the
speed of the N_bc level set between steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mpi4py import MPI

import numpy as np
from dolfinx import fem

from dolfinx_leuko.gather import gather_by_sigma
from dolfinx_leuko.physics import kinetics as kin
from dolfinx_leuko.problems.shell import Shell


@dataclass
class KineticsData:
    """CGS data of the kinetics: the rate law and the densities (cm⁻²)."""

    law: kin.RateLaw
    receptors: float
    ligands: float
    critical_ratio: float
    initial: float  # N_b0 (cm⁻²)

    @classmethod
    def from_parameters(cls, p, law: str = "dembo") -> KineticsData:
        """From CGS parameters (eqs 8-10)."""
        nb0 = kin.equilibrium_bond_density(p.on_rate, p.off_rate, p.receptor_density,
                                           p.ligand_density)
        return cls(kin.rate_law_of(p, law), p.receptor_density, p.ligand_density,
                   p.critical_density_ratio, nb0)


class BondState:
    """N_b and anchors on a shell, with the kinetics update.

    Args:
        shell: the shell (its ``bond_density`` and ``anchor`` fields are the state).
        data: kinetics data (CGS).
        length_scale: R_c (cm), to convert stretches to cm and densities to cm⁻².
        rest_length: L_b / R_c.
        reach: formation allowed where |ξ| < reach (units of R_c).
        ligand_end: formation allowed where the anchor's x is at most this (units of R_c):
            the downstream end of the ligand-coated wall (``wall.ligand_end``).
    """

    def __init__(self, shell: Shell, data: KineticsData, length_scale: float,
                 rest_length: float, reach: float, ligand_end: float = math.inf):
        self.shell = shell
        self.data = data
        self.R = length_scale
        self.L_b = rest_length
        self.reach = reach
        self.ligand_end = ligand_end
        self.N = shell.fields["bond_density"]
        self.anchor = shell.fields["anchor"]
        V = self.N.function_space
        self._x_space = self.anchor.function_space
        self.sigma = shell.sigma(V)
        self.X = V.tabulate_dof_coordinates()[:, :2]
        self._u = fem.Function(self._x_space)
        self.N_c = data.critical_ratio * data.initial * self.R**2  # nondimensional
        self.kinetic_load = None  # a closure.KineticLoad: the stretch the kinetics see

    # -- state -------------------------------------------------------------------------
    def positions(self) -> np.ndarray:
        """Current membrane positions at the bond dofs (units of R_c)."""
        self._u.interpolate(self.shell.w[0])
        return self.X + self._u.x.array.reshape(-1, 2)

    def stretch(self) -> tuple[np.ndarray, np.ndarray]:
        """(ξ, x − a): bond stretch (units of R_c) and bond vector at every bond dof."""
        d = self.positions() - self.anchor.x.array.reshape(-1, 2)
        return np.linalg.norm(d, axis=1) - self.L_b, d

    def rates(self, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """K+ (units R_c²/s, zero where out of reach) and K− (1/s) at stretch ξ (R_c).

        The rates are taken at the stretch of the closure (``kinetic_load``, the true ξ by
        default); formation is allowed where the true |ξ| is below the reach and the anchor
        (under the membrane where there are no bonds) is on the ligands, x ≤ ``ligand_end``.
        """
        xk = xi if self.kinetic_load is None else self.kinetic_load.stretch(self, xi)
        xi_cm = xk * self.R
        kp = self.data.law.on_rate(xi_cm) / self.R**2
        forms = np.abs(xi) < self.reach
        if math.isfinite(self.ligand_end):
            forms &= self.anchor.x.array.reshape(-1, 2)[:, 0] <= self.ligand_end
        kp = np.where(forms, kp, 0.0)
        return kp, self.data.law.off_rate(xi_cm)

    def densities(self) -> tuple[float, float]:
        """N_r, N_l in units of R_c⁻²."""
        return self.data.receptors * self.R**2, self.data.ligands * self.R**2

    def advance(self, dt: float) -> np.ndarray:
        """Advance N_b over a step dt (s) at the current stretch (exact Riccati step).

        Returns dN/dt at the start of the step.
        """
        xi, _ = self.stretch()
        kp, km = self.rates(xi)
        Nr, Nl = self.densities()
        N = self.N.x.array
        dNdt = kin.rate(N, kp, km, Nr, Nl)
        self.N.x.array[:] = kin.step_exact(N, dt, kp, km, Nr, Nl)
        self.N.x.scatter_forward()
        return dNdt

    def max_step(self, dt: float, max_change: float,
                 max_log_change: float | None = None) -> float:
        """The step ``dt`` limited by the change of N_b.

        At most ``max_change`` N_b0 over the step anywhere, and where bonds decay, at most
        ``max_log_change`` in ln N_b (default ``max_change``) down to 10 N_bc, so that the
        approach to N_bc stays resolved. Formation from nothing is limited by the first
        rule only.
        """
        xi, _ = self.stretch()
        kp, km = self.rates(xi)
        Nr, Nl = self.densities()
        N = self.N.x.array
        r = kin.rate(N, kp, km, Nr, Nl)
        scale = self.data.initial * self.R**2
        mag = np.maximum(np.abs(r), 1e-300)
        lim = max_change * scale / mag
        rel = (max_change if max_log_change is None else max_log_change) * np.maximum(
            N, 10.0 * self.N_c) / mag
        lim = np.where(r < 0, np.minimum(lim, rel), lim)
        local = float(lim.min()) if lim.size else dt
        return min(dt, self.shell.comm.allreduce(local, op=MPI.MIN))

    def max_density(self) -> float:
        """The largest N_b on the ring (units of R_c⁻², every rank)."""
        n = self.N.function_space.dofmap.index_map.size_local
        local = float(self.N.x.array[:n].max()) if n else 0.0
        return self.shell.comm.allreduce(local, op=MPI.MAX)

    def max_bonded_stretch(self) -> float:
        """The largest stretch ξ of a bond dof with N_b ≥ N_bc (units of R_c, every rank).

        −inf without one.
        """
        n = self.N.function_space.dofmap.index_map.size_local
        xi, _ = self.stretch()
        held = self.N.x.array[:n] >= self.N_c
        local = float(xi[:n][held].max()) if held.any() else -math.inf
        return self.shell.comm.allreduce(local, op=MPI.MAX)

    # -- the edge ------------------------------------------------------------------------
    def profile(self) -> tuple[np.ndarray, np.ndarray]:
        """(σ, N_b) of all bond dofs, sorted, every rank.

        At a cell end the two DG1 values differ only where a bonded zone ends; the larger,
        the bonded side's, is taken (an average would halve N at the zone's end).
        """
        n = self.N.function_space.dofmap.index_map.size_local
        return gather_by_sigma(self.shell.comm, self.sigma[:n], self.N.x.array[:n], merge="max")

    def form_under_membrane(self, N_old: np.ndarray) -> None:
        """Anchors after a kinetics step: new bonds attach to the wall under the membrane.

        Where N grew, the anchor becomes the bond-weighted mean of the old anchor and the
        wall point under the current membrane position; where there are no bonds, the anchor
        waits under the membrane (so that formation is measured from there).
        """
        x = self.positions()
        below = np.column_stack([x[:, 0], np.zeros(len(x))])
        a = self.anchor.x.array.reshape(-1, 2)
        N = self.N.x.array
        w_old = np.where(N > 0, np.minimum(N_old, N) / np.maximum(N, 1e-300), 0.0)
        a[:] = w_old[:, None] * a + (1.0 - w_old)[:, None] * below
        empty = N <= 0.0
        a[empty] = below[empty]
        self.anchor.x.scatter_forward()

    def trailing_edge(self, zone: tuple[float, float]) -> float | None:
        """P_c, the σ where N_b rises through N_bc, from the zone's trailing end inward.

        None when the whole zone is below N_bc (detached).
        """
        s, N = self.profile()
        inside = (s >= zone[0] - 1e-12) & (s <= zone[1] + 1e-12)
        s, N = s[inside], N[inside]
        if not len(s) or N.max() < self.N_c:
            return None
        if N[0] >= self.N_c:
            return float(s[0])
        k = int(np.argmax(N >= self.N_c))
        # interpolate log N between the bracketing points (N varies exponentially)
        a, b = np.log(max(N[k - 1], 1e-300)), np.log(N[k])
        t = (np.log(self.N_c) - a) / (b - a) if b != a else 0.0
        return float(s[k - 1] + t * (s[k] - s[k - 1]))

    def bonded_length(self, zone: tuple[float, float]) -> float:
        """The reference length of the zone where N_b ≥ N_bc (log-linear between dofs)."""
        s, N = self.profile()
        inside = (s >= zone[0] - 1e-12) & (s <= zone[1] + 1e-12)
        s, N = s[inside], N[inside]
        if len(s) < 2:
            return 0.0
        g = np.log(np.maximum(N, 1e-300)) - np.log(self.N_c)  # ≥ 0 where bonded
        a, b, ds = g[:-1], g[1:], np.diff(s)
        both = (a >= 0) & (b >= 0)
        one = (a >= 0) != (b >= 0)  # the front lies in this interval: the bonded part of it
        part = ds[one] * np.maximum(a, b)[one] / np.abs(b - a)[one]
        return float(ds[both].sum() + part.sum())

    def edge_speed_eq11(self, zone, dNdt_profile) -> float | None:
        """V_p (Lagrangian, σ per s) from eq 11 at P_c: −(∂N/∂t)/(∂N/∂σ).

        N varies exponentially across the front, so both derivatives are taken of ln N:
        V_p = −(∂ ln N/∂t)/(∂ ln N/∂σ), interpolated linearly in σ between the dofs that
        bracket P_c.
        """
        pc = self.trailing_edge(zone)
        if pc is None:
            return None
        s, N = self.profile()
        sd, r = dNdt_profile
        k = int(np.searchsorted(s, pc))
        k = min(max(k, 1), len(s) - 1)
        lnN = np.log(np.maximum(N, 1e-300))
        g = (lnN[k] - lnN[k - 1]) / (s[k] - s[k - 1])
        rl = np.interp(s, sd, r) / np.maximum(N, 1e-300)  # ∂ ln N/∂t at the dofs
        t = (pc - s[k - 1]) / (s[k] - s[k - 1])
        rate = (1 - t) * rl[k - 1] + t * rl[k]
        return float(-rate / g) if g != 0 else None

    def rate_profile(self, dNdt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(σ, dN/dt) sorted like :meth:`profile`."""
        n = self.N.function_space.dofmap.index_map.size_local
        return gather_by_sigma(self.shell.comm, self.sigma[:n], dNdt[:n], merge="mean")


def crossing_time(t: float, dt: float, before: float, after: float,
                  level: float) -> float | None:
    """When N falls through ``level`` over the step (t − dt, t], log-linear in time.

    t_c = t − dt + dt (ln level − ln N⁻)/(ln N⁺ − ln N⁻), N⁻ = ``before`` and N⁺ = ``after``
    (N varies exponentially as bonds decay at a rate K−); None unless N⁺ ≤ level < N⁻.
    """
    if not after <= level < before:
        return None
    a, b = math.log(before), math.log(max(after, 1e-300))
    return t - dt + dt * (math.log(level) - a) / (b - a)
