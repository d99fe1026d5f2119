"""The ``peel`` scene: no flow; the adhered ring pulled off the wall, bonds evolving in time.

The ring of Table 1 is held by bonds at N_b0 (eq 10) on a material zone of length
``shape.contact_length`` (default ``parameters.initial_contact_length``) and pulled by a
uniform upward load of resultant ``load.pull`` (force per unit width, dyn/cm). Time
stepping is operator splitting: the shell in elastic equilibrium with the current bonds,
then the bond density advanced by the kinetics (exact Riccati step at the current stretch,
eqs 7-9), the step limited by the change of N_b; bonds that form attach to the wall under
the membrane (as in the adhesion scene). The trailing edge P_c (where N_b = N_bc on the
upstream side) and its speed V_p (eq 11 and the level-set speed) are recorded until the
fronts meet or ``time.end``.

Detachment. The bonds are linear springs, so an equilibrium exists while any bond is left;
but as the bonded zone shrinks the stretch of the bonds left grows, K− ∝ exp((K_s − K_ts)
ξ²/2k_BT) with it, and the end is a finite-time runaway. The detachment time is the onset
of that runaway: the time the largest stretch of a bond still above N_bc rises through
``time.detach_stretch`` × L_b for the last time (default 1: there K− = e^{(K_s−K_ts)L_b²/
2k_BT} K−0 ≈ 1e5 K−0 for Table 1, and the bonds left go within milliseconds), counted only
if the fronts then meet (the ring comes off); edge bonds stretched beyond it earlier in the
peeling and then relieved (at a large pull) do not count. The time hardly depends on the
threshold (``benchmarks/peel.py`` tabulates 1, 2 and 4 L_b, the bonded length falling below
0.1 µm and the fronts meeting). It is not the first rupture at the zone end
(``first_rupture``, the paper's t_p). The peeling fronts slow down as the bonded patch
shrinks and the last patch decays at about K−0 until the runaway; the pull keeps the membrane
off the formation range, so the bond total only falls. The measured times, their convergence
under refinement and the fronts' course are in ``benchmarks/README.md`` (``benchmarks/peel.py``).

The wall. The membrane is kept off the wall by the repulsion of ``parameters.
repulsion_reach``; its stiffness ``load.repulsion_stiffness`` (units B/R_c³ per reference
length, default 1e6) is stiff enough that the base pressed onto the wall stays near the
bond length. On a soft wall (1e4, the adhered-ring default) the pressed base sinks further
and bonds re-form under it during the peeling (``benchmarks/README.md``).

If no equilibrium is found even for a tiny step, the run stops there and says so
(``stopped`` in the summary), telling a limit point (the tangent stiffness nearly singular)
from a solver failure, and keeps what it computed.

Scene tables: ``[shape] contact_length``; ``[load] pull`` (dyn/cm, default 2e-3),
``repulsion_stiffness`` (default 1e6); ``[mesh] edge`` (element size in the zone, default
20 nm), ``[time] end`` (s, default 30), ``max_change`` (fraction of N_b0 per step, default
0.02), ``max_step`` (s, default 0.05), ``detach_stretch`` (default 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from mpi4py import MPI

import numpy as np

from dolfinx_leuko.io.clock import Clock
from dolfinx_leuko.io.tables import provenance, write_csv, write_json, write_resolved
from dolfinx_leuko.log import logger
from dolfinx_leuko.physics import kinetics as kin
from dolfinx_leuko.problems.adhered_ring import AdhesionSetup, solve_adhered_ring
from dolfinx_leuko.problems.bond_state import BondState, KineticsData, crossing_time
from dolfinx_leuko.problems.shell import ShellMaterial
from dolfinx_leuko.scene import Scene
from dolfinx_leuko.schema import as_given
from dolfinx_leuko.solvers import SolverError
from dolfinx_leuko.stepping import Arrays, Composite, StepController, StepError


@dataclass
class PeelHistory:
    """What the peel scene records at every step (times in s, σ in units of R_c)."""

    t: list = field(default_factory=list)
    edge: list = field(default_factory=list)
    speed_eq11: list = field(default_factory=list)
    bonds_total: list = field(default_factory=list)
    max_bond_force: list = field(default_factory=list)
    max_stretch: list = field(default_factory=list)
    bonded_length: list = field(default_factory=list)
    newton: list = field(default_factory=list)
    residual: list = field(default_factory=list)
    profiles: list = field(default_factory=list)
    first_rupture: float | None = None
    detachment: float | None = None
    fronts_meet: float | None = None
    detach_stretch: float = 1.0
    stiffness_ratio: float | None = None
    stopped: str = ""
    steps: int = 0

    def runaway_time(self, stretch: float) -> float | None:
        """Start of the final excursion of the largest bond stretch above ``stretch`` L_b.

        The last upward crossing (linear in time), so that edge bonds stretched beyond the
        threshold earlier in the peeling, and then relieved, do not count; None if the
        stretch is below the threshold at the end.
        """
        xs = np.asarray(self.max_stretch, dtype=float)
        if not len(xs) or xs[-1] < stretch:
            # the last record is taken with the zone gone (no bond above N_bc): use the
            # record before it
            xs = xs[:-1]
            if not len(xs) or xs[-1] < stretch:
                return None
        below = np.flatnonzero(xs < stretch)
        if not len(below):
            return float(self.t[0])
        k = int(below[-1]) + 1
        a, b = xs[k - 1], xs[k]
        return float(self.t[k - 1] + (self.t[k] - self.t[k - 1]) * (stretch - a) / (b - a))

    def shrink_time(self, length: float) -> float | None:
        """First time the bonded length falls below ``length`` (σ units, linear in time)."""
        bl = np.asarray(self.bonded_length, dtype=float)
        k = np.flatnonzero(bl < length)
        if not len(k) or k[0] == 0:
            return None
        k = int(k[0])
        a, b = bl[k - 1], bl[k]
        return float(self.t[k - 1] + (self.t[k] - self.t[k - 1]) * (a - length) / (a - b))

    def level_set_speed(self) -> np.ndarray:
        """dP_c/dt from the recorded edge positions (central differences)."""
        t = np.array(self.t, dtype=float)
        e = np.array([np.nan if v is None else v for v in self.edge], dtype=float)
        return np.gradient(e, t) if len(t) > 2 else np.full_like(t, np.nan)


def simulate(comm, p, zone_length: float, pull: float, edge: float, t_end: float,
             max_change: float = 0.02, max_step: float = 0.05, law: str = "dembo",
             keep_profiles: int = 6, progress=None, detach_stretch: float = 1.0,
             repulsion_stiffness: float = 1e6) -> PeelHistory:
    """Run the peel problem; lengths in cm, pull in dyn/cm (per unit width), times in s.

    ``detach_stretch``: the detachment threshold (units of L_b, see the module);
    ``repulsion_stiffness``: of the wall (units B/R_c³ per reference length).
    """
    R, B = p.cell_radius, p.bending_stiffness
    setup = AdhesionSetup.from_parameters(p, zone_length, fine=edge / R, fine_zone=True,
                                          body_load=(0.0, pull / (2 * math.pi * R) * R**3 / B),
                                          repulsion_stiffness=repulsion_stiffness)
    material = ShellMaterial.from_parameters(p)
    shell = solve_adhered_ring(comm, material, p.reference_area / R**2, setup,
                               context="peel: initial equilibrium")
    try:
        return _march(shell, setup, p, t_end, max_change, max_step, law, keep_profiles,
                      progress, detach_stretch)
    finally:
        shell.destroy()


def _march(shell, setup: AdhesionSetup, p, t_end: float, max_change: float, max_step: float,
           law: str, keep_profiles: int, progress, detach_stretch: float) -> PeelHistory:
    """The time steps of :func:`simulate` from the initial equilibrium ``shell``."""
    return _PeelMarch(shell, setup, p, law, detach_stretch).run(
        t_end, max_change, max_step, keep_profiles, progress)


class _PeelMarch:
    """The state of the peel's time steps: the shell, the bonds, the history."""

    def __init__(self, shell, setup: AdhesionSetup, p, law: str, detach_stretch: float):
        self.shell, self.setup = shell, setup
        self.lam0 = softest_eigenvalue(shell)
        self.bonds = BondState(shell, KineticsData.from_parameters(p, law), p.cell_radius,
                               setup.bond_length, reach=setup.bond_length)
        self.zone = (-0.5 * setup.zone_length, 0.5 * setup.zone_length)
        self.h = PeelHistory(detach_stretch=detach_stretch)
        self.t = 0.0

    def record(self, with_speed=True):
        """Append the state just reached to the history; returns the profile (σ, N)."""
        bonds, h, zone, setup = self.bonds, self.h, self.zone, self.setup
        xi, _ = bonds.stretch()
        # ∂N/∂t of eq 7 in the state just reached (N and the stretch after the solve)
        kp, km = bonds.rates(xi)
        dNdt = kin.rate(bonds.N.x.array, kp, km, *bonds.densities()) if with_speed else None
        e = bonds.trailing_edge(zone)
        h.t.append(self.t)
        h.edge.append(e)
        h.speed_eq11.append(None if dNdt is None else bonds.edge_speed_eq11(
            zone, bonds.rate_profile(dNdt)))
        s, N = bonds.profile()
        h.bonds_total.append(float(np.trapezoid(N[(s >= zone[0]) & (s <= zone[1])],
                                                s[(s >= zone[0]) & (s <= zone[1])])))
        bonded = bonds.N.x.array > bonds.N_c
        f = setup.bond_stiffness * np.abs(xi) * bonded
        h.max_bond_force.append(self.shell.comm.allreduce(float(f.max(initial=0.0)),
                                                          op=MPI.MAX))
        h.max_stretch.append(self.shell.comm.allreduce(
            float((np.maximum(xi, 0.0) * bonded).max(initial=0.0)), op=MPI.MAX)
            / setup.bond_length)
        h.bonded_length.append(bonds.bonded_length(zone))
        return s, N

    def edge_value(self, s, N) -> float:
        """N_b at the trailing end of the zone."""
        return float(np.interp(self.zone[0], s, N))

    def solve(self, dt: float):
        """One step from t: the bonds over dt (new ones under the membrane), then the shell."""
        self.bonds.advance(dt)
        self.bonds.form_under_membrane(self.N_old)
        return self.shell.solve(context=f"peel t = {self.t + dt:.4g} s", max_it=40)

    def run(self, t_end, max_change, max_step, keep_profiles, progress) -> PeelHistory:
        """Step to ``t_end``, the fronts meeting or a step not found."""
        shell, bonds, h = self.shell, self.bonds, self.h
        s0, N0 = self.record(with_speed=False)
        N_edge_prev = self.edge_value(s0, N0)
        # profiles at t = 0 and each time the bonded length falls through k/keep_profiles of
        # its initial value (the peeling, whatever its duration), and the last bonded state
        levels = list(h.bonded_length[0] * np.arange(keep_profiles - 1, 0, -1) / keep_profiles)
        h.profiles.append((0.0, s0, N0, shell.shape()))
        prev = (0.0, s0, N0)
        calm = (0.0, s0, N0, shell.snapshot())  # the last accepted state before the runaway
        # a failed step is cut to 1/4 and proposed anew from there; none below 1e-7 s
        stepper = StepController(dt=min(max_step, 1e-3), cut=0.25, growth=1.5, min_step=1e-7,
                               max_step=max_step, context="peel")
        state = Composite(Arrays(bonds.N, bonds.anchor), shell)
        while self.t < t_end:
            self.N_old = bonds.N.x.array.copy()
            try:
                res = stepper.attempt(state, self.solve, lambda: min(
                    t_end - self.t, bonds.max_step(stepper.proposal(), max_change)),
                    where=f"from t = {self.t:.6g} s")
            except StepError as err:
                self.stop(stepper.cut_step(err.step), err.last)
                break
            dt = stepper.dt
            self.t += dt
            t = self.t
            h.steps += 1
            h.newton.append(res.iterations)
            h.residual.append(res.history[-1])
            s, N = self.record()
            Ne = self.edge_value(s, N)
            if h.first_rupture is None:  # N at the zone end through N_bc
                h.first_rupture = crossing_time(t, dt, N_edge_prev, Ne, bonds.N_c)
            N_edge_prev = Ne
            if levels and h.bonded_length[-1] < levels[0]:
                while levels and h.bonded_length[-1] < levels[0]:
                    levels.pop(0)
                h.profiles.append((t, s, N, shell.shape()))
            if progress is not None:
                progress(t, dt, h.edge[-1])
            e = h.edge[-1]
            if e is None or e >= 0.0:  # the two fronts meet at the centre: the last bonds go
                self.fronts_meet(dt, calm)
                break
            prev = (t, s, N)
            if h.max_stretch[-1] < h.detach_stretch:
                calm = (t, s, N, shell.snapshot())
        return self.finish(prev)

    def stop(self, dt: float, err: SolverError) -> None:
        """No equilibrium found even for a tiny step (down to ``dt``): why, in ``stopped``.

        Told apart by the tangent stiffness of the last equilibrium against the initial one
        (a limit point when its smallest eigenvalue has nearly vanished). Not a detachment
        either way; what was computed so far is kept.
        """
        h = self.h
        h.stiffness_ratio = softest_eigenvalue(self.shell) / self.lam0
        kind = ("a limit point of the quasi-static branch: the smallest eigenvalue "
                f"of the tangent stiffness is {h.stiffness_ratio:.1e} of its initial "
                "value" if h.stiffness_ratio < 0.05 else
                f"a solver failure: the tangent stiffness is regular "
                f"({h.stiffness_ratio:.2g} of its initial smallest eigenvalue)")
        h.stopped = (f"Newton failed at t = {self.t:.6g} s with steps down to {dt:.1e} s, "
                     f"{kind}: {err}")

    def fronts_meet(self, dt: float, calm: tuple) -> None:
        """The time the fronts met; the last profile: the last state before the runaway."""
        h, t = self.h, self.t
        e = h.edge[-1]
        e_prev = h.edge[-2] if len(h.edge) > 1 else None
        if e is not None and e_prev is not None and e_prev < 0.0:
            h.fronts_meet = t - dt + dt * (0.0 - e_prev) / (e - e_prev)
        else:
            h.fronts_meet = t
        # the last state before the runaway, not the ring pulled away
        t_last, s, N, state = calm
        self.shell.restore(state)
        if h.profiles[-1][0] < t_last:
            h.profiles.append((t_last, s, N, self.shell.shape()))

    def finish(self, prev: tuple) -> PeelHistory:
        """The last profile of a run that ended or stopped; the detachment time."""
        h = self.h
        if h.fronts_meet is None and h.profiles[-1][0] < prev[0]:  # the end, or a stop
            h.profiles.append((*prev, self.shell.shape()))
        if h.fronts_meet is not None:
            # detachment: the onset of the final runaway (the bonds left reach detach_stretch
            # L_b, where K− is e^{(K_s − K_ts) L_b²/2k_BT} K−0); the meeting if it never did
            h.detachment = h.runaway_time(h.detach_stretch)
            if h.detachment is None:
                h.detachment = h.fronts_meet
        return h


def softest_eigenvalue(shell, iterations: int = 30) -> float:
    """|λ_min| of the shell's tangent stiffness at its current state (inverse iteration).

    The Jacobian is assembled and factorised at the current unknowns (one Newton step,
    undone); a value near zero marks a limit point of the quasi-static branch.
    """
    snap = shell.snapshot()
    shell.newton.refresh()
    try:  # one Newton step assembles and factorises J at the current state
        shell.solve(context="tangent stiffness", rtol=0.0, atol=0.0, max_it=1)
    except SolverError:
        pass
    shell.restore(snap)
    A = shell.ksp.getOperators()[0]
    x, y = A.createVecs()
    x.getArray()[:] = np.random.default_rng(shell.comm.rank).random(x.getLocalSize()) - 0.5
    x.normalize()
    lam = math.inf
    for _ in range(iterations):
        shell.ksp.solve(x, y)
        nrm = y.norm()
        if not nrm > 0.0:
            break
        lam = 1.0 / nrm
        y.copy(x)
        x.scale(1.0 / nrm)
    x.destroy()
    y.destroy()
    return lam


def run(scene: Scene, out: Path, comm) -> dict:
    """Run a peel scene and write N_b(S, t), Y(X, t), P_c(t), V_p(t) and the summary."""
    clock = Clock()
    cfg = scene.resolved()  # the tables in CGS (dolfinx_leuko.schema, SceneError)
    p = scene.physical()
    lc, pull = cfg.contact_length, cfg.pull
    if comm.rank == 0:
        logger.info(f"peel scene '{scene.name}': contact {lc * 1e4:g} um, pull {pull:g} "
                    f"dyn/cm, zone element {cfg.edge * 1e7:g} nm, to {cfg.end:g} s")
    h = simulate(comm, p, lc, pull, cfg.edge, cfg.end, cfg.max_change, cfg.max_step,
                 cfg.rate_law, detach_stretch=cfg.detach_stretch,
                 repulsion_stiffness=cfg.repulsion_stiffness)
    R_um = p.cell_radius * 1e4
    vls = h.level_set_speed()
    summary = {
        "scene": scene.name, "kind": "peel",
        "first_rupture_time_s": h.first_rupture, "detachment_time_s": h.detachment,
        "fronts_meet_time_s": h.fronts_meet, "detach_stretch": h.detach_stretch,
        "stopped": h.stopped, "stiffness_ratio_at_stop": h.stiffness_ratio,
        "steps": h.steps, "initial_bond_density_cm2": KineticsData.from_parameters(p).initial,
        "contact_length_um": lc * 1e4, "pull_dyn_cm": pull,
        **clock.times(comm), "parameters": p.values,
        "provenance": provenance(),
    }
    edge_um = [np.nan if e is None else e * R_um for e in h.edge]
    write_csv(out / "edge.csv", {"t_s": h.t, "trailing_edge_um": edge_um,
                                 "speed_eq11_um_s": [np.nan if v is None else v * R_um
                                                     for v in h.speed_eq11],
                                 "speed_level_set_um_s": vls * R_um,
                                 "bonds_per_width": h.bonds_total,
                                 "bonded_length_um": np.array(h.bonded_length) * R_um,
                                 "max_stretch_per_L_b": h.max_stretch,
                                 "max_bond_force_dyn": np.array(h.max_bond_force)
                                 * p.bending_stiffness / p.cell_radius}, comm,
              header="trailing edge P_c (reference arc length from the ring's bottom) and "
                     "its speed two ways")
    for k, (tk, s, N, xs) in enumerate(h.profiles):
        write_csv(out / f"profile_{k:02d}.csv",
                  {"sigma_um": s * R_um, "bond_density_cm2": N / p.cell_radius**2}, comm,
                  header=f"N_b(S) at t = {tk:.6g} s")
        if comm.rank == 0:
            write_csv(out / f"shape_{k:02d}.csv", {"sigma_um": xs[:, 0] * R_um,
                                                   "x_um": xs[:, 1] * R_um,
                                                   "y_um": xs[:, 2] * R_um}, comm)
    write_json(out / "summary.json", summary, comm)
    write_resolved(out, scene, as_given(scene), comm)
    if comm.rank == 0:
        _plot(out, h, p)
        logger.info(f"first rupture at {h.first_rupture} s, detachment at {h.detachment} s "
                    f"after {h.steps} steps -> {out}")
        if h.stopped:
            logger.warning(f"stopped early: {h.stopped}")
    return summary


def _plot(out: Path, h: PeelHistory, p) -> None:
    """peel.png: N_b(S), the ring, the membrane near the wall and P_c(t), at the profiles."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    R_um = p.cell_radius * 1e4
    L_b_nm = p.bond_length * 1e7
    nb0 = KineticsData.from_parameters(p).initial
    nbc = p.critical_density_ratio * nb0
    fig, ax = plt.subplots(2, 2, figsize=(12, 8))
    ax = ax.ravel()
    half = 0.0
    colours = plt.cm.viridis(np.linspace(0.0, 0.9, max(len(h.profiles), 1)))
    for (tk, s, N, xs), c in zip(h.profiles, colours):
        bonded = s[N / p.cell_radius**2 > nbc]
        half = max(half, float(np.abs(bonded).max()) if len(bonded) else 0.0)
        ax[0].semilogy(s * R_um, np.maximum(N / p.cell_radius**2, 0.1 * nbc), color=c,
                       label=f"{tk:.3g} s")
        ring = np.vstack([xs, xs[:1]])
        ax[1].plot(ring[:, 1] * R_um, ring[:, 2] * R_um, color=c, lw=0.8)
        low = xs[:, 2] * R_um < 0.3  # the membrane within 300 nm of the wall
        order = np.argsort(xs[low, 1])
        ax[2].plot(xs[low, 1][order] * R_um, xs[low, 2][order] * R_um * 1e3, ".-", color=c,
                   ms=2, lw=0.8)
    ax[0].axhline(nbc, color="0.5", ls=":", lw=0.8)
    ax[0].set_xlim(-1.2 * half * R_um, 1.2 * half * R_um)
    ax[0].set_ylim(0.1 * nbc, 3 * nb0)
    ax[0].set(xlabel="S (µm)", ylabel="N_b (cm⁻²)", title="bond density (N_bc dotted)")
    ax[0].legend(fontsize=7)
    ax[1].set_aspect("equal")
    ax[1].set(xlabel="x (µm)", ylabel="y (µm)", title="the ring")
    ax[2].axhline(L_b_nm, color="0.5", ls=":", lw=0.8)
    ax[2].set_xlim(-1.3 * half * R_um, 1.3 * half * R_um)
    ax[2].set_ylim(0.0, 300.0)
    ax[2].set(xlabel="x (µm)", ylabel="height above the wall (nm)",
              title="membrane near the wall (L_b dotted)")
    e = np.array([np.nan if v is None else v * R_um for v in h.edge])
    ax[3].plot(h.t, e, label="P_c")
    ax[3].plot(h.t, -e, color="C0", ls="--", lw=0.8, label="−P_c (the other front)")
    for tm, name, ls in ((h.first_rupture, "first rupture", ":"),
                         (h.detachment, "detachment", "-.")):
        if tm is not None:
            ax[3].axvline(tm, color="0.4", ls=ls, lw=0.8, label=f"{name} {tm:.4g} s")
    ax[3].set(xlabel="t (s)", ylabel="P_c (µm)", title="trailing edge")
    ax[3].legend(fontsize=7)
    for a in ax:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "peel.png", dpi=110)
    plt.close(fig)
