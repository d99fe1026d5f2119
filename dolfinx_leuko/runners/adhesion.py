"""The ``adhesion`` scene: from the t0 equilibrium through t_p into peeling (docs/model.md §7).

1. t0 (:mod:`dolfinx_leuko.runners.equilibrium`): the ring adhered over L_c0 with N_b0, in
   elastic equilibrium under the exterior flow (the paper's t0). With ``time.onset_from`` =
   τ_w0 the t0 equilibrium is taken under τ_w0 and the flow steps to τ_w at t0+ (a flow
   onset: the cell then creeps at a rate set by μ_c, which makes μ_c measurable).
2. Time steps (adaptive Δt; the membrane's velocity by BDF2 or backward Euler,
   ``time.scheme``), each:
   - the bond density advanced by the kinetics at a fixed stretch (exact Riccati step,
     eqs 7-9): the membrane's at the step's start, or at its predicted middle
     (``time.kinetics``); new bonds anchored under the membrane (operator splitting);
   - the shell and the cytoplasm solved together: one Newton solve of the shell with the
     condensed interior operator (:mod:`dolfinx_leuko.coupling.interior`), the interior mesh
     moved by ALE to the shape at the start of the step and remeshed when its quality drops;
   - the exterior flow recomputed when the shape has moved by more than ``flow_tol`` since
     the last flow solve (its traction lagged, docs/model.md §7.2);
   - the diagnostics of §2.6 appended to ``history.csv``, a checkpoint every
     ``checkpoint_every`` steps.
   Δt grows by at most 1.5× a step and is limited by the change of N_b (``max_change`` of
   N_b0, and relatively near N_bc), by the membrane's displacement (``shape_tol``) and by
   ``max_step``; a failed Newton solve is retried with Δt/4.
3. t_p: N_b at the trailing end of the bonded zone reaches N_bc (log-linear interpolation
   in time). The run goes on to t_p + ``after_peeling`` (or ``time.end``), or detachment.

Scene tables: ``./leuko params --scene adhesion`` lists every key with its default, unit,
validated range and meaning (:mod:`dolfinx_leuko.schema`, the one place they are defined);
the ``[model]`` closures are in :mod:`dolfinx_leuko.closure`.
"""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

import numpy as np
from dolfinx import fem

from dolfinx_leuko.closure import FluidResultant, KineticLoad, ModelOptions
from dolfinx_leuko.continuation import ramp_fluid_load
from dolfinx_leuko.coupling.exterior import (
    conservative_fluid_force,
    fluid_traction_on_shell,
    shell_outline,
)
from dolfinx_leuko.coupling.interior import ViscousCoupling
from dolfinx_leuko.geometry.shapes import ShapeError
from dolfinx_leuko.interrupt import stop_on_signal
from dolfinx_leuko.io import adhesion_output as out_io
from dolfinx_leuko.io.clock import Clock
from dolfinx_leuko.io.progress import RunProgress
from dolfinx_leuko.io.tables import provenance, write_json, write_resolved
from dolfinx_leuko.log import logger
from dolfinx_leuko.physics.peeling_zone import centroid_x
from dolfinx_leuko.problems.bond_state import BondState, KineticsData, crossing_time
from dolfinx_leuko.problems.interior_operator import InteriorOperator
from dolfinx_leuko.runners import detachment
from dolfinx_leuko.runners.adhesion_diagnostics import diagnostics, motion_state, restore_motion
from dolfinx_leuko.runners.equilibrium import solve_equilibrium
from dolfinx_leuko.scaling import Scaling
from dolfinx_leuko.scene import Scene, SceneError
from dolfinx_leuko.schema import as_given
from dolfinx_leuko.solvers import SolverError
from dolfinx_leuko.stepping import Arrays, Composite, StepController

# Newton's absolute tolerance on the shell's nodal forces (units B/R_c²: the drag on the
# cell is ~1 in these units). The coupled term's large entries (D/Δt) set a round-off floor
# near 1e-11 that the default 1e-11 would not always reach.
NEWTON_ATOL = 1e-9
# That floor grows as 1/Δt (about 1e-14 s/Δt in these units): below ROUNDOFF_STEP the
# tolerance grows with it (:func:`newton_atol`), up to 100 NEWTON_ATOL (Δt = time.min_step's
# default, 1e-6 s), so that the tiny steps of the bonds' final runaway before detachment are
# not failed by round-off while the force balance stays within 1e-7.
ROUNDOFF_STEP = 1e-4
# The circle start: the fraction of the fluid load applied elastically at 0+ to tilt the bonds
PRELOAD = 1e-3


def newton_atol(dt: float) -> float:
    """Newton's absolute tolerance for a step Δt (s).

    NEWTON_ATOL min(100, max(1, ROUNDOFF_STEP/Δt)).
    """
    return NEWTON_ATOL * min(100.0, max(1.0, ROUNDOFF_STEP / dt))


def _log_cut(dt: float, err: SolverError) -> None:
    logger.debug(f"step cut (dt = {dt:.3g} s): {str(err)[:400]}")


class Adhesion:
    """The coupled transient problem: state, one step, diagnostics, checkpoints."""

    def __init__(self, comm, p, cfg, log=print, model: ModelOptions | None = None):
        """The t0 state of the scene.

        ``cfg``: the scene's tables resolved (:func:`dolfinx_leuko.schema.resolve`, CGS);
        ``model``: the closures (default ``cfg.model``).
        """
        self.comm, self.p, self.cfg = comm, p, cfg
        self.model = model if model is not None else cfg.model
        circle = self.model.start == "circle"
        R, B = p.cell_radius, p.bending_stiffness
        self.R, self.B, self.w = R, B, p.ring_width
        self.tstar = p.cytoplasm_viscosity * R**3 / B  # the time unit of the coupling (s)
        self.log = log
        t0 = time.perf_counter()
        # the wall shear stress of the t0 equilibrium: τ_w, or τ_w0 for a flow onset
        self.tau = p.wall_shear_stress if cfg.onset_from is None else cfg.onset_from
        if circle and cfg.onset_from is not None:
            raise SceneError("model.start = 'circle' applies the flow at t0 = 0+; it cannot be "
                             "combined with time.onset_from")
        eq = solve_equilibrium(comm, p.replace(wall_shear_stress=self.tau), cfg.contact_length,
                               cfg.level, cfg.edge, cfg.h_cut, cfg.tol, cfg.relax, 60,
                               margin=cfg.margin, apply_flow=not circle)
        self.flow_started = not circle  # the circle start applies the flow at t0 = 0+
        self.t0_seconds = time.perf_counter() - t0
        self.shell, self.setup, self.flow = eq["shell"], eq["setup"], eq["flow"]
        self.flow_result = eq["flow_result"]
        self.hc = cfg.h_cut / R
        self.stress_ratio = eq["stress_ratio"]
        self.data = KineticsData.from_parameters(p, cfg.rate_law)
        self.bonds = BondState(self.shell, self.data, R, self.setup.bond_length,
                               reach=self.setup.bond_length,
                               ligand_end=math.inf if cfg.ligand_end is None
                               else cfg.ligand_end / R)
        # the load the kinetics see (also used for the balance angle of every closure)
        self.kinetic_load = KineticLoad(self.model, p.bond_stiffness, self.w, R)
        if not self.model.is_default:
            self.bonds.kinetic_load = self.kinetic_load
        self.interior = InteriorOperator(size=cfg.interior_size / R, fine=cfg.interior_fine / R)
        self.coupling = ViscousCoupling(self.shell, self.interior, tol=cfg.interior_tol / R)
        # the cytoplasm's viscous traction in the shell's balance, or none at all with the
        # paper's rigid rotation about O (a rigid motion exerts no viscous traction)
        self.shell.coupling = None if self.model.interior_flow == "paper_rotation" \
            else self.coupling
        self.x_flow = self._shape()
        self.t = 0.0
        # Δt: at most 1.5× a step and max_step; a failed step is retried at Δt/4, at most 12
        # times and down to 1e-9 s (the motion-based growth is in :meth:`advance`)
        self.stepper = StepController(dt=cfg.first_step, cut=0.25, growth=1.5,
                                      min_step=0.25e-9, max_step=cfg.max_step, max_cuts=12,
                                      context="adhesion",
                                      on_cut=_log_cut if comm.rank == 0 else None)
        self._state = Composite(self.shell, Arrays(self.bonds.N, self.bonds.anchor))
        self.scaling = Scaling.from_parameters(p)
        self.step = 0
        self.exterior_solves = 1
        self.t_p = None
        # time.end, or t_p + after_peeling once known; never beyond time.limit
        self.end: float | None = cfg.end if cfg.end is not None else cfg.limit
        self.end_from_tp = False
        self.detached = None  # t_e
        self.detachment_criterion: str | None = None  # how t_e was found
        self.interrupted: str | None = None  # the signal that stopped the run
        self.N_edge_prev = None
        # the bonds' runaway: the largest stretch of a bond at N_bc or more at the last
        # record (units of R_c) and when it last rose through detach_stretch L_b (s)
        self.stretch_prev: float | None = None
        self.runaway_onset: float | None = None
        self.motion: dict | None = None  # the last record's positions (diagnostics._motion)
        self.kinetics = cfg.kinetics  # the stretch the kinetics see (:meth:`_advance_bonds`)
        self.scheme = cfg.scheme  # the membrane's velocity in the cytoplasm's term
        self._previous = None  # (wⁿ⁻¹, Δtⁿ⁻¹) of the last accepted step
        self.zone0 = -0.5 * self.setup.zone_length  # the trailing end at t0 (σ)
        self.timing = {"equilibrium": self.t0_seconds, "interior": 0.0, "shell": 0.0,
                       "exterior": 0.0, "bonds": 0.0, "diagnostics": 0.0, "output": 0.0}

    # -- state ------------------------------------------------------------------------------
    @property
    def dt(self) -> float:
        """The last time step (s); the next grows from it (:attr:`stepper`)."""
        return self.stepper.dt

    @dt.setter
    def dt(self, value: float) -> None:
        self.stepper.dt = value

    def _shape(self) -> np.ndarray:
        return self.shell.shape_everywhere()[:, 1:]

    def functions(self) -> dict:
        """The shell's distributed unknowns and fields, by the name a checkpoint gives them.

        With them wⁿ⁻¹ of the midpoint kinetics and of BDF2 (``previous_w{k}``), once there
        is one.
        """
        out = {f"w{k}": f for k, f in enumerate(self.shell.w)}
        out.update({f"field_{k}": f for k, f in self.shell.fields.items()})
        if self._previous is not None:
            for k, (f, a) in enumerate(zip(self.shell.w, self._previous[0])):
                g = fem.Function(f.function_space)
                g.x.array[:] = a
                out[f"previous_w{k}"] = g
        return out

    def state(self) -> dict:
        """The scalars and rank 0's arrays a resumed run needs (with :meth:`functions`)."""
        st = dict(t=self.t, dt=self.dt, step=self.step, x_flow=self.x_flow,
                  exterior_solves=self.exterior_solves, t_p=self.t_p,
                  N_edge_prev=self.N_edge_prev, stretch_prev=self.stretch_prev,
                  runaway_onset=self.runaway_onset, flow_fx=self.flow_result.fx,
                  flow_fy=self.flow_result.fy, flow_tz=self.flow_result.tz,
                  dt_previous=None if self._previous is None else self._previous[1],
                  motion=motion_state(self))
        if self.comm.rank == 0 and self.interior.msh is not None:
            st.update({f"interior_{k}": v for k, v in self.interior.state().items()})
            st.update(self.coupling.state())
        return st

    def restore(self, st: dict, functions: dict) -> None:
        """Put back a :meth:`state` and the gathered :meth:`functions` (any rank count)."""
        from dolfinx_leuko.io.checkpoint import scatter_function

        self._previous = None
        for name, f in self.functions().items():
            scatter_function(f, *functions[name], name)
        self.t, self.dt, self.step = float(st["t"]), float(st["dt"]), int(st["step"])
        self.x_flow = st["x_flow"]
        self.exterior_solves = int(st["exterior_solves"])
        self.t_p = None if st["t_p"] is None else float(st["t_p"])
        self.N_edge_prev = st["N_edge_prev"]
        self.stretch_prev = st.get("stretch_prev")
        self.runaway_onset = st.get("runaway_onset")
        restore_motion(self, st.get("motion"))
        # wⁿ⁻¹ of the midpoint kinetics and of BDF2 (a checkpoint of an earlier version has
        # none: the first step after the resume then takes the explicit kinetics and Euler)
        dt_prev = st.get("dt_previous")
        names = [f"previous_w{k}" for k in range(len(self.shell.w))]
        if dt_prev is not None and all(n in functions for n in names):
            prev = []
            for f, n in zip(self.shell.w, names):
                g = fem.Function(f.function_space)
                scatter_function(g, *functions[n], n)
                prev.append(g.x.array.copy())
            self._previous = (prev, float(dt_prev))
        fr = self.flow_result
        fr.fx, fr.fy, fr.tz = float(st["flow_fx"]), float(st["flow_fy"]), float(st["flow_tz"])
        self.coupling.drop_matrix()  # (collective) rebuilt from the restored block
        if self.comm.rank == 0 and "interior_x" in st:
            self.interior.restore({k: st[f"interior_{k}"] for k in
                                   ("x", "cells", "sigma", "remeshes")})
            self.coupling.restore(st)

    # -- one step ---------------------------------------------------------------------------
    def edge_density(self) -> float:
        """N_b at the trailing end of the t0 bonded zone (units R_c⁻²)."""
        s, N = self.bonds.profile()
        return float(np.interp(self.zone0, s, N))

    def _tilt_bonds(self, fraction: float) -> None:
        """The ring's elastic response to ``fraction`` of the fluid load (no cytoplasm).

        Rest-length springs at zero tilt resist a lateral load only to third order (their
        tangent stiffness is nil), so a Newton solve from the untilted bonded circle is
        singular; this elastic pre-load (the load ramped 1e-6 → ``fraction``) tilts them by
        a few degrees and moves the shape by ``fraction`` of the elastic teardrop's change,
        before the first time step applies the rest with the cytoplasm's resistance.
        """
        shell = self.shell
        coupling, shell.coupling = shell.coupling, None
        try:
            ramp_fluid_load(shell, lambda f: shell.solve(
                context=f"circle start: elastic pre-load {f:.3g}", max_it=30),
                start=1e-6, stop=fraction)
        finally:
            shell.coupling = coupling

    def _solve_step(self, context: str, ramp: bool, dt: float):
        """The shell and cytoplasm over the step: one Newton solve, or the load ramped in.

        With ``ramp`` the fluid load is ramped in by continuation within the step
        (:func:`ramp_fluid_load`, at most 8 cuts), as when the flow is applied to the bonded
        circle. The last solve is the step under the full load either way. Newton's absolute
        tolerance is :func:`newton_atol` of the step ``dt`` (s).
        """
        shell, atol = self.shell, newton_atol(dt)
        if not ramp:
            return shell.solve(context=context, max_it=25, atol=atol)
        return ramp_fluid_load(shell, lambda f: shell.solve(
            context=f"{context}, flow ramp {f:.3g}", max_it=25, atol=atol), max_cuts=8,
            context=context)

    def advance(self, ramp: bool = False) -> dict:
        """One accepted step (Δt cut on failure); returns the step's solver info.

        ``ramp``: the fluid load ramped in within the step (:meth:`_solve_step`).
        """
        bonds, cfg, stepper = self.bonds, self.cfg, self.stepper
        if self.N_edge_prev is None:
            self.N_edge_prev = self.edge_density()
        self.kinetic_load.fluid = self.fluid_resultant()
        dt = bonds.max_step(stepper.proposal(), cfg.max_change, cfg.max_log_change)
        if self.end is not None:
            dt = min(dt, self.end - self.t)
        # bonds whose rates exceed 1/min_step (a bond stretched far beyond its rest length)
        # break within one step of min_step: the exact kinetics step takes that in one go
        dt = max(dt, min(cfg.min_step, stepper.dt))
        self._N_old, self._x_old = bonds.N.x.array.copy(), self._shape()
        keep = self.kinetics == "midpoint" or self.scheme == "bdf2"  # they need wⁿ⁻¹
        w_n = [f.x.array.copy() for f in self.shell.w] if keep else None
        res, info, x_new, move = stepper.attempt(
            self._state, lambda dt: self._try_step(dt, ramp), dt,
            where=f"from t = {self.t:.6g} s (step {self.step + 1})")
        dt = stepper.dt
        # wⁿ⁻¹ for the next step's midpoint kinetics and BDF2
        self._previous = None if ramp or not keep else (w_n, dt)
        self.t += dt
        self.step += 1
        # the next step: grow, but keep the membrane's motion per step near shape_tol
        stepper.retarget(cfg.shape_tol / self.R / max(move, 1e-300))
        # t_p: N_b at the trailing end of the t0 zone crosses N_bc
        Ne = self.edge_density()
        if self.t_p is None:
            self.t_p = crossing_time(self.t, dt, self.N_edge_prev, Ne, bonds.N_c)
        self.N_edge_prev = Ne
        detachment.track_runaway(self, dt)
        self.x_new = x_new
        return {"dt": dt, "newton": res.iterations, "cuts": stepper.cuts, "move": move,
                "cut_reasons": stepper.reasons, **info}

    def _try_step(self, dt: float, ramp: bool) -> tuple:
        """The step ``dt`` from the state at its start: the interior, the bonds, the shell.

        A membrane that moved more than twice ``shape_tol`` fails the step (SolverError).
        Returns the solve's result, the interior's info, the new shape and its motion.
        """
        c0 = time.perf_counter()
        previous = None  # (uⁿ⁻¹, Δtⁿ⁻¹) for BDF2; none after the flow's ramp (a jump)
        if self.scheme == "bdf2" and not ramp and self._previous is not None:
            previous = (self._previous[0][0], self._previous[1] / self.tstar)
        info = self.coupling.begin_step(dt / self.tstar, previous)
        c1 = time.perf_counter()
        self._advance_bonds(dt, midpoint=self.kinetics == "midpoint" and not ramp)
        c2 = time.perf_counter()
        try:
            res = self._solve_step(f"adhesion step {self.step + 1}, t = "
                                   f"{self.t + dt:.6g} s, dt = {dt:.3g} s", ramp, dt)
            x_new = self._shape()
            move = float(np.abs(x_new - self._x_old).max())
            # (not on the step that applies the flow to the circle: the cell jumps there
            # rigidly, unresisted by the cytoplasm, until its bonds tilt)
            tol = self.cfg.shape_tol
            if not ramp and move > 2.0 * tol / self.R and dt > 1e-9:
                raise SolverError(f"membrane moved {move * self.R * 1e7:.3g} nm in the "
                                  f"step (limit {2 * tol * 1e7:.3g} nm)")
        finally:
            self.timing["shell"] += time.perf_counter() - c2
        self.timing["interior"] += c1 - c0
        self.timing["bonds"] += c2 - c1
        return res, info, x_new, move

    def _advance_bonds(self, dt: float, midpoint: bool) -> None:
        """N_b over the step (exact Riccati step at a fixed stretch), new bonds anchored.

        The stretch is the membrane's at tⁿ (``time.kinetics = "explicit"``: splitting error
        O(Δt)), or at tⁿ⁺¹ᐟ² predicted by :meth:`_predict` (``"midpoint"``: the midpoint rule
        in the stretch, O(Δt²)); the membrane is put back to tⁿ after.
        """
        w_n = [f.x.array.copy() for f in self.shell.w] if midpoint else None
        if midpoint:
            self._predict(0.5 * dt)
        self.bonds.advance(dt)
        self.bonds.form_under_membrane(self._N_old)
        if midpoint:
            for f, a in zip(self.shell.w, w_n):
                f.x.array[:] = a

    def _predict(self, dt: float) -> None:
        """The unknowns extrapolated linearly from the last two steps, to tⁿ + Δt.

        w = wⁿ + (Δt/Δtⁿ⁻¹)(wⁿ − wⁿ⁻¹): the membrane of the midpoint kinetics (Δt/2). Newton
        starts from wⁿ, never from it: a step's equations can have more than one solution
        within reach (the leading edge down on the wall or not), and a start from the
        extrapolation can land on another one.
        """
        if self._previous is None:
            return
        w_prev, dt_prev = self._previous
        r = dt / dt_prev
        for f, a in zip(self.shell.w, w_prev):
            f.x.array[:] += r * (f.x.array - a)

    def fluid_resultant(self) -> FluidResultant:
        """F_s (dyn), T_z about O (dyn·cm) of the flow acting now, and x_O (units R_c)."""
        fr, sc = self.flow_result, self.scaling.with_flow_stress(self.tau)
        return FluidResultant(sc.flow_force(fr.fx), sc.flow_torque(fr.tz),
                              centroid_x(self._shape()))

    def start_flow(self) -> None:
        """The flow at t0+, on the bonded circle or stepped from τ_w0 to τ_w.

        Applied to the bonded circle (``model.start = 'circle'``), or stepped from τ_w0 to
        τ_w (a flow onset, ``time.onset_from``). Stokes traction is linear in τ_w for a given
        shape, but the channel flow's Reynolds number is not, so the exterior flow is solved
        anew at τ_w on the t0 shape.
        """
        if not self.flow_started:
            c = time.perf_counter()
            self.update_exterior()
            self.flow_started = True
            self.timing["exterior"] += time.perf_counter() - c
            self._tilt_bonds(PRELOAD)
            return
        if self.tau == self.p.wall_shear_stress:
            return
        from dolfinx_leuko.problems.exterior_flow import ExteriorFlow

        c = time.perf_counter()
        old = self.flow
        self.flow = ExteriorFlow(self.comm, self.p, sizes=old.sizes, h_cut=old.h_cut)
        old.flow.destroy()
        self.tau = self.p.wall_shear_stress
        self.stress_ratio = self.tau * self.R**3 / self.B
        self.update_exterior()
        self.timing["exterior"] += time.perf_counter() - c

    def refresh_exterior(self) -> bool:
        """Recompute the exterior flow if the shape moved by more than ``flow_tol``.

        Measured since the last flow solve; called after the step's diagnostics, so the new
        traction acts from the next step.
        """
        c = time.perf_counter()
        moved = float(np.abs(self.x_new - self.x_flow).max())
        done = moved > self.cfg.flow_tol / self.R
        if done:
            self.update_exterior()
            self.x_flow = self.x_new
        self.timing["exterior"] += time.perf_counter() - c
        return done

    def update_exterior(self) -> None:
        """Flow around the current shape; its traction on the shell's fields."""
        try:
            outline, nodes = shell_outline(self.shell, self.hc)
            self.flow_result = self.flow.solve(outline, tables=False,
                                               context=f"exterior flow, step {self.step}")
        except ShapeError as e:  # the shape cannot be meshed: a named stop, state kept
            raise SolverError(f"no exterior flow mesh for the shape at t = {self.t:.6g} s: {e}",
                              context=f"exterior flow, step {self.step}") from None
        fluid_traction_on_shell(self.flow, self.shell, nodes, self.hc, self.stress_ratio)
        conservative_fluid_force(self.flow, self.shell, nodes, self.stress_ratio,
                                 over_fields=True)
        self.exterior_solves += 1


def run(scene: Scene, out_dir: Path, comm, resume: Path | None = None) -> dict:
    """Run an adhesion scene (from t0, or from the checkpoint in ``resume``).

    A ``resume`` of a run that is already finished
    (:func:`dolfinx_leuko.io.adhesion_output.finished`) prints one line, writes nothing and
    returns the summary on disk.
    """
    clock = Clock()
    cfg = scene.resolved()  # the tables in CGS (dolfinx_leuko.schema, SceneError)
    p = scene.physical()
    out_dir = Path(out_dir)
    st = functions = None
    if resume is not None:
        # before anything expensive: the checkpoint (its ranks checked), a finished run
        st, functions = out_io.read_checkpoint(Path(resume), comm)
        done = out_io.finished(Path(resume), st, cfg, comm)
        if done is not None:
            if comm.rank == 0:
                tp = done.get("peeling_time_s")
                logger.info(f"the run in {resume} is complete (t = {float(st['t']):.6g} s, "
                            f"its end; t_p = {'-' if tp is None else f'{tp:.6g} s'}): "
                            f"nothing to do, nothing written")
            return done
    _prepare(scene, p, cfg, out_dir, resume, comm)
    model = cfg.model
    sim = _t0_state(scene, p, cfg, out_dir, comm)
    try:  # the PETSc objects are freed however the run ends
        writer = out_io.Writer(out_dir, sim, comm, cfg.fields_every, scene.name, cfg.figures)
        _first_record(sim, writer, model, resume, st, functions)
        stopped = _iterate(sim, cfg, writer)
        return _post_process(sim, writer, scene, p, cfg, model, out_dir, stopped, clock)
    finally:
        sim.coupling.destroy()
        sim.shell.destroy()
        sim.flow.flow.destroy()


def _prepare(scene: Scene, p, cfg, out_dir: Path, resume: Path | None, comm) -> None:
    """The output folder, the scene as given (for --resume), the run's first line."""
    if comm.rank != 0:
        return
    out_dir.mkdir(parents=True, exist_ok=True)
    if resume is None:  # the scene as given, for --resume
        from dolfinx_leuko.scene import to_toml

        data = {k: v for k, v in scene.model_dump().items() if k != "source" and v}
        (out_dir / "scene_input.toml").write_text(to_toml(data))
    logger.info(f"adhesion scene '{scene.name}': tau_w = {p.wall_shear_stress:g} "
                f"dyn/cm^2, mu_c = {p.cytoplasm_viscosity:g} P, L_c0 = "
                f"{cfg.contact_length * 1e4:g} um")


def _t0_state(scene: Scene, p, cfg, out_dir: Path, comm) -> Adhesion:
    """The problem at t0; without a t0 equilibrium a summary saying so and SceneError."""
    try:
        return Adhesion(comm, p, cfg)
    except SolverError as err:
        msg = (f"no t0 equilibrium (the bonds at N_b0 against the flow at tau_w = "
               f"{p.wall_shear_stress:g} dyn/cm^2): {err}")
        write_json(out_dir / "summary.json", {"scene": scene.name, "kind": "adhesion",
                                              "stopped": msg, "peeling_time_s": None,
                                              "parameters": p.values,
                                              "provenance": provenance()}, comm)
        raise SceneError(msg[:2000]) from None


def _first_record(sim: Adhesion, writer, model, resume, st, functions) -> None:
    """The state at the start: the checkpoint of ``resume``, or t0 recorded; the flow on."""
    if resume is not None:
        sim.start_flow()  # the flow after an onset; its state is then overwritten
        sim.restore(st, functions)
        writer.resume(st)
        if sim.comm.rank == 0:
            logger.info(f"resumed from {resume} at t = {sim.t:.6g} s (step {sim.step})")
        return
    if model.start == "circle":
        # t0 = 0+: the flow acts on the bonded circle; the bonds balance it only once the
        # cell has moved (rigidly: the cytoplasm resists deformation, not rigid motion),
        # so the t0 state is the end of the first step (a few ms)
        sim.start_flow()
        writer.record(diagnostics(sim, sim.advance(ramp=True)), sim)
    else:
        writer.record(diagnostics(sim, {}), sim)
    sim.start_flow()


def _iterate(sim: Adhesion, cfg, writer) -> str:
    """The time loop with its progress and signals; returns why it stopped early ("")."""
    stopped = ""
    # under mpirun stdout is a pseudo-terminal even when redirected: lines, not a bar
    tty = sys.stdout.isatty() and "OMPI_COMM_WORLD_SIZE" not in os.environ
    progress = RunProgress(sim.comm, tty, cfg.after_peeling, cfg.limit)
    try:
        with stop_on_signal() as stop:
            stopped = _time_loop(sim, cfg, writer, progress, stop)
    except SolverError as err:
        stopped = f"{err}"
        if sim.comm.rank == 0:
            logger.warning(f"the run stopped: {err}")
    finally:
        progress.close()
    return stopped


def _post_process(sim: Adhesion, writer, scene: Scene, p, cfg, model, out_dir: Path,
                  stopped: str, clock: Clock) -> dict:
    """The last checkpoint and fields, the summary, the plots; returns the summary."""
    comm = sim.comm
    rank0 = comm.rank == 0
    writer.checkpoint(sim)
    writer.fields(sim, "end", force=True)
    summary = writer.summary(sim, stopped, clock.times(comm), p)
    summary.update(scene=scene.name, kind="adhesion", onset_from_dyn_cm2=cfg.onset_from,
                   interrupted=sim.interrupted,
                   model=model.model_dump(),
                   parameters=p.values,
                   provenance=provenance(), timing_s=sim.timing)
    write_json(out_dir / "summary.json", summary, comm)
    write_resolved(out_dir, scene, as_given(scene), comm)
    if rank0:
        writer.plots()
        tp = summary["peeling_time_s"]
        logger.info(f"t_p = {tp if tp is None else round(tp, 4)} s, L_c(t0) = "
                    f"{summary['contact_length_t0_um']:.3f} um, L_c(t_p) = "
                    f"{summary['contact_length_tp_um']} um, {summary['steps']} steps, "
                    f"{summary['wall_time_s']:.1f} s -> {out_dir}")
    if sim.interrupted and rank0:
        again = f" --np {comm.size}" if comm.size > 1 else ""
        logger.warning(f"{stopped}: the checkpoint is in {out_dir}; go on with "
                       f"./leuko run --resume {out_dir}{again} (any number of ranks)")
    return summary


def _time_loop(sim: Adhesion, cfg, writer, progress, stop) -> str:
    """Step to the end (t_p + after_peeling, time.end), detachment, a signal or max_steps.

    Returns why the run stopped early ("" when it did not).
    """
    while sim.step < cfg.max_steps:
        if sim.t_p is not None and cfg.end is None and not sim.end_from_tp:
            sim.end = min(sim.t_p + cfg.after_peeling, cfg.limit or math.inf)
            sim.end_from_tp = True
        if sim.end is not None and sim.t >= sim.end - 1e-12:
            if sim.t_p is None and cfg.end is None:
                return f"t_p not reached by time.limit = {cfg.limit:g} s"
            return ""
        n_before = sim.bonds.max_density()
        try:
            info = sim.advance()
        except SolverError as err:
            if not detachment.by_runaway(sim, err):
                raise
            return ""
        c = time.perf_counter()
        diag = diagnostics(sim, info)
        sim.timing["diagnostics"] += time.perf_counter() - c
        sim.refresh_exterior()
        if info["cut_reasons"] and sim.comm.rank == 0:
            logger.debug("step cut: " + "\n  ".join(info["cut_reasons"]))
        c = time.perf_counter()
        writer.record(diag, sim)
        if sim.step % cfg.checkpoint_every == 0:
            writer.checkpoint(sim)
        sim.timing["output"] += time.perf_counter() - c
        progress.update(sim, info["dt"], diag["contact_length_um"])
        if diag["contact_length_um"] <= 0.0:
            detachment.without_bonds(sim, info["dt"], n_before)
            return ""
        if stop.requested(sim.comm):
            sim.interrupted = stop.name
            return f"interrupted by {stop.name} at t = {sim.t:.6g} s (step {sim.step})"
    return f"stopped after time.max_steps = {cfg.max_steps} steps at t = {sim.t:g} s"
