"""Outputs of the adhesion scene: history CSV, fields (VTX), checkpoints, summary, plots.

- ``history.csv``: one row per step (the diagnostics of docs/model.md §7.4), appended and flushed
  as the run goes, so a stopped run keeps its history.
- ``fields/``: the exterior flow (``exterior_velocity.bp``, ``exterior_pressure.bp``) and
  the interior flow (``interior_velocity.bp``) as VTX time series in µm, µm/s and dyn/cm²
  (ParaView: open a ``.bp`` folder, it plays the steps; :func:`dolfinx_leuko.io.tables.read_vtx`
  reads them), and CSV of the shape and N_b(S), every ``fields_every`` seconds, at t_p and
  at the end.
- ``render_t0.png``, ``render_tp.png``: the speed of the blood and of the cytoplasm near the
  cell at t0 and t_p, the membrane and streamlines (:mod:`dolfinx_leuko.io.renders`).
- ``checkpoint/``: ``state.npz`` (the shell's unknowns and fields, bonds, anchors, the
  interior mesh, the clock; :mod:`dolfinx_leuko.io.checkpoint`), written atomically;
  ``./leuko run --resume DIR`` continues from it on any number of ranks.
  ``checkpoint/snapshots/``: the shapes and bond profiles the plots may draw (a resumed run
  draws them from the whole run).
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path

import numpy as np

from dolfinx_leuko.gather import gather_by_sigma
from dolfinx_leuko.io.tables import write_csv
from dolfinx_leuko.log import logger


class Writer:
    """Writes what the adhesion run produces; rank 0 keeps the shapes and profiles."""

    def __init__(self, out: Path, sim, comm, fields_every: float = 1.0,
                 name: str | None = None, figures: bool = True):
        self.out, self.comm, self.sim = Path(out), comm, sim
        self.name = name  # the scene's, for the titles
        self.figures = figures  # output.figures: the PNGs (renders and plots) or none
        self._t0_rendered = False
        self.rows: list[dict] = []
        self.snapshots: list[tuple] = []  # (t, shape, (σ, N, y)) per step, rank 0
        self.fields_every = fields_every
        self.next_fields = 0.0
        self.field_count = 0
        self._csv = None
        self._tp_written = False
        self._snapshot_steps: list[int] = []  # the step of each snapshot
        self._started: set[str] = set()  # the VTX series written to by this process
        self._resumed_at: float | None = None  # the checkpoint's time of a resumed run
        self._vtx_t: float | None = None  # the time of the last VTX step

    # -- every step -------------------------------------------------------------------------
    def record(self, diag: dict, sim) -> None:
        """Append a row to history.csv; keep the shape and the bond profile."""
        shape = sim.shell.shape()
        gap = self._bond_gap(sim)
        if self.comm.rank == 0:
            self.rows.append(diag)
            if self._csv is None:
                f = open(self.out / "history.csv", "w", newline="")
                self._csv = (f, csv.DictWriter(f, fieldnames=list(diag)))
                self._csv[1].writeheader()
            self._csv[1].writerow(diag)
            self._csv[0].flush()
            self._snapshot(sim.step, sim.t, shape, gap, sim.t_p)
        if sim.t >= self.next_fields - 1e-12:
            self.fields(sim, f"t{sim.t:.4f}")
            self.next_fields = sim.t + self.fields_every
        if sim.t_p is not None and not self._tp_written:
            self.fields(sim, "tp")
            self._tp_written = True

    # -- the states the plots are drawn from ------------------------------------------------
    def _snapshot(self, step: int, t: float, shape, gap, t_p) -> None:
        """Keep a step's shape and bond profile (rank 0), in memory and in
        ``checkpoint/snapshots/`` (a resumed run draws its plots from the whole run); only
        the states a plot may still draw are kept (:func:`plotted_states`).
        """
        d = self.out / SNAPSHOTS
        d.mkdir(parents=True, exist_ok=True)
        tmp = d / f".step_{step:06d}.tmp.npz"
        np.savez(tmp, t=t, step=step, shape=shape, gap=np.vstack(gap))
        os.replace(tmp, d / f"step_{step:06d}.npz")
        self.snapshots.append((t, shape, gap))
        self._snapshot_steps.append(step)
        keep = plotted_states([s[0] for s in self.snapshots], t_p)
        self.snapshots = [self.snapshots[k] for k in keep]
        self._snapshot_steps = [self._snapshot_steps[k] for k in keep]

    def _prune_snapshots(self) -> None:
        """Delete the snapshot files no plot will draw (at a checkpoint: a run resumed from
        it finds every state it may draw, whatever end it is given).
        """
        keep = set(self._snapshot_steps)
        for f in (self.out / SNAPSHOTS).glob("step_*.npz"):
            if int(f.stem.split("_")[1]) not in keep:
                f.unlink(missing_ok=True)

    def _load_snapshots(self, step: int, t_p) -> None:
        """The snapshots of the run up to its checkpoint at ``step`` (later ones deleted)."""
        self.snapshots, self._snapshot_steps = [], []
        for f in sorted((self.out / SNAPSHOTS).glob("step_*.npz")):
            k = int(f.stem.split("_")[1])
            if k > step:
                f.unlink(missing_ok=True)
                continue
            with np.load(f) as z:
                gap = z["gap"]
                self.snapshots.append((float(z["t"]), z["shape"], tuple(gap)))
            self._snapshot_steps.append(k)
        keep = plotted_states([s[0] for s in self.snapshots], t_p)
        self.snapshots = [self.snapshots[k] for k in keep]
        self._snapshot_steps = [self._snapshot_steps[k] for k in keep]

    @staticmethod
    def _bond_gap(sim) -> tuple[np.ndarray, ...]:
        """(σ, N_b, y, x) at the bond dofs (membrane height y above the wall), every rank."""
        b = sim.bonds
        x = b.positions()
        n = b.N.function_space.dofmap.index_map.size_local
        return gather_by_sigma(sim.comm, b.sigma[:n], b.N.x.array[:n], x[:n, 1], x[:n, 0])

    # -- fields -----------------------------------------------------------------------------
    def fields(self, sim, label: str, force: bool = False) -> None:
        """The flow as the next step of the VTX series in ``fields/`` and the shell's shape and
        N_b (CSV, one pair per output, tagged ``NNN_label``); collective.

        ``exterior_velocity.bp`` (µm/s), ``exterior_pressure.bp`` (dyn/cm²) and
        ``interior_velocity.bp`` (µm/s, from the first step on), on meshes in µm, TIME the
        time in s: ParaView plays each file as an animation (the meshes change from one step
        to the next). A time already written is not written again.
        """
        from dolfinx_leuko.io.tables import write_vtx_step

        d = self.out / "fields"
        if self.comm.rank == 0:
            d.mkdir(parents=True, exist_ok=True)
        self.comm.barrier()
        tag = f"{self.field_count:03d}_{label}"
        self.field_count += 1
        new_time = self._vtx_t is None or abs(sim.t - self._vtx_t) > 1e-12 * max(1.0, sim.t)
        if new_time:
            try:
                sim.flow.write_fields(d / "exterior.bp", t=sim.t, **self._series("exterior"))
            except Exception as e:  # a field file is not worth a run
                if self.comm.rank == 0:
                    logger.warning(f"exterior fields not written ({e})")
        v = sim.coupling.boundary_velocity() if sim.coupling.dt else None  # collective
        u = None
        R_um = sim.R * 1e4
        if self.comm.rank == 0 and v is not None:
            u, _ = sim.interior.fields(v)
            if new_time:
                try:
                    write_vtx_step(d / "interior_velocity.bp", u, sim.t, "velocity",
                                   units="um/s", length=R_um, length_unit="um",
                                   value=sim.R / sim.tstar * 1e4, **self._series("interior"))
                except Exception as e:  # a field file is not worth a run
                    logger.warning(f"interior fields not written ({e})")
        self._vtx_t = sim.t
        xs = sim.shell.shape()
        self._render(sim, label, u, xs)
        s, N = sim.bonds.profile()
        if self.comm.rank == 0:
            meta = {"t_s": sim.t, "output": label}
            write_csv(d / f"shape_{tag}.csv", {"sigma_um": xs[:, 0] * R_um,
                                               "x_um": xs[:, 1] * R_um,
                                               "y_um": xs[:, 2] * R_um}, self.comm,
                      header="the membrane: reference arc length sigma from the ring's bottom "
                      "point, position (x, y) in the channel", meta=meta)
            write_csv(d / f"bonds_{tag}.csv", {"sigma_um": s * R_um,
                                               "bond_density_cm2": N / sim.R**2}, self.comm,
                      header=f"N_b(S) at t = {sim.t:.6g} s", meta=meta)

    def _series(self, key: str) -> dict:
        """How the next step of a VTX series is written: the first one of a run starts the
        file anew, of a resumed run drops the steps after its checkpoint; then appended.
        """
        if key in self._started:
            return {"append": True}
        self._started.add(key)
        if self._resumed_at is not None:
            return {"append": True, "after": self._resumed_at}
        return {"append": False}

    def _render(self, sim, label: str, u, xs) -> None:
        """render_t0.png (the first fields, t = 0) and render_tp.png (t_p); collective.

        ``u``: the interior velocity (rank 0, None if there is no interior flow yet),
        ``xs``: the shell's shape (rank 0). A picture is not worth a run: any failure is one
        line on rank 0.
        """
        first = not self._t0_rendered  # the first fields of the run: t0
        name = "tp" if label == "tp" else "t0" if first and label != "end" else None
        if name is None or not self.figures:
            return
        if name == "t0":
            self._t0_rendered = True
        try:
            from dolfinx_leuko.io.renders import render_state

            title = (f"t0: t = {sim.t:.4g} s" if name == "t0" else
                     f"t_p = {sim.t_p:.4f} s (the step at t = {sim.t:.4f} s)")
            if self.name:
                title = f"adhesion scene '{self.name}', {title}"
            tau = getattr(sim, "tau", sim.p.wall_shear_stress)  # the flow acting now
            title += (f"\nwall shear stress {tau:g} dyn/cm², "
                      f"cytoplasm viscosity {sim.p.cytoplasm_viscosity:g} P")
            render_state(self.out / f"render_{name}.png", sim, u, xs, title)
        except Exception as e:  # a picture is not worth a run
            if self.comm.rank == 0:
                logger.warning(f"render not written ({e})")

    # -- checkpoints ------------------------------------------------------------------------
    def checkpoint(self, sim) -> None:
        """checkpoint/state.npz and info.json (:mod:`dolfinx_leuko.io.checkpoint`)."""
        from dolfinx_leuko.io import checkpoint

        st = dict(sim.state(), next_fields=self.next_fields, field_count=self.field_count,
                  tp_written=self._tp_written)
        checkpoint.write(self.out / "checkpoint", self.comm, st, sim.functions())
        if self.comm.rank == 0:
            self._prune_snapshots()

    def resume(self, st: dict) -> None:
        """Continue the field numbering and the history of a checkpointed run."""
        self.next_fields = float(st["next_fields"])
        self.field_count = int(st["field_count"])
        self._tp_written = bool(st["tp_written"])
        self._t0_rendered = self.field_count > 0
        self._resumed_at = self._vtx_t = float(st["t"])
        if self.comm.rank == 0:
            self._load_snapshots(int(st["step"]), st["t_p"])
            # the CSV of outputs after the checkpoint (a run killed between checkpoints)
            for f in (self.out / "fields").glob("*_[0-9][0-9][0-9]_*.csv*"):
                if f.name.split("_")[0] in ("shape", "bonds") and \
                        int(f.name.split("_")[1]) >= self.field_count:
                    f.unlink(missing_ok=True)
        if self.comm.rank == 0 and (self.out / "history.csv").exists():
            with open(self.out / "history.csv") as f:
                rows = [r for r in csv.DictReader(f)]
            rows = [{k: float(v) for k, v in r.items()} for r in rows
                    if float(r["t_s"]) <= float(st["t"]) + 1e-12]
            self.rows = rows
            with open(self.out / "history.csv", "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=list(rows[0]))
                w.writeheader()
                w.writerows(rows)
            f = open(self.out / "history.csv", "a", newline="")
            self._csv = (f, csv.DictWriter(f, fieldnames=list(rows[0])))

    # -- the end ----------------------------------------------------------------------------
    def summary(self, sim, stopped: str, times: dict, p) -> dict:
        """The summary entries (docs/model.md §7.4 and the scene's contract)."""
        rows = self.comm.bcast(self.rows, root=0)
        first = rows[0]

        def at(t):
            if t is None or not rows:
                return None
            k = int(np.argmin([abs(r["t_s"] - t) for r in rows]))
            return rows[k]

        tp = at(sim.t_p)
        get = lambda r, k: None if r is None else float(r[k])  # noqa: E731
        return {
            "peeling_time_s": sim.t_p,
            "end_time_s": sim.t,
            "detachment_time_s": sim.detached,
            "contact_length_t0_um": float(first["contact_length_um"]),
            "contact_length_tp_um": get(tp, "contact_length_um"),
            "wall_contact_length_t0_um": float(first["wall_contact_length_um"]),
            "wall_contact_length_tp_um": get(tp, "wall_contact_length_um"),
            "shape_ratio_t0": float(first["shape_ratio"]),
            "shape_ratio_tp": get(tp, "shape_ratio"),
            "peeling_zone_ratio_t0": float(first["tension_zone_ratio"]),
            "peeling_zone_ratio_tp": get(tp, "tension_zone_ratio"),
            "bond_tilt_deg_t0": float(first["bond_tilt_deg"]),
            "bond_tilt_deg_tp": get(tp, "bond_tilt_deg"),
            # the paper's θ: the balance angle of the δ-zone bond force, atan(F_v/F_s)
            "bond_force_angle_deg_t0": float(first["bond_force_angle_deg"]),
            "bond_force_angle_deg_tp": get(tp, "bond_force_angle_deg"),
            # β = (H_c/W_c)_tp / (H_c/W_c)_t0 (Fig 11)
            "shape_change_ratio": None if tp is None else
            float(tp["shape_ratio"]) / float(first["shape_ratio"]),
            "drag_force_t0_dyn": float(first["drag_force_dyn"]),
            "drag_force_tp_dyn": get(tp, "drag_force_dyn"),
            "torque_t0_dyn_cm": float(first["torque_dyn_cm"]),
            "torque_tp_dyn_cm": get(tp, "torque_dyn_cm"),
            "initial_bond_density_cm2": sim.data.initial,
            "force_balance_residual_max": max(float(r["force_balance_residual"]) for r in rows),
            "area_error_max": max(float(r["area_error"]) for r in rows),
            "steps": sim.step,
            "exterior_solves": sim.exterior_solves,
            "interior_remeshes": sim.interior.remeshes if self.comm.rank == 0 else None,
            # the interior operator D built (coupling.interior.begin_step)
            "interior_builds": sim.coupling.operator_builds if self.comm.rank == 0 else None,
            "time_unit_s": sim.tstar,
            "stopped": stopped,
            **motion_summary(rows, sim),
            **times,  # wall_time_s, cpu_time_s (dolfinx_leuko.io.clock)
        }

    def plots(self) -> dict:
        """Fig 4a-like shapes, Fig 9-like time courses, Fig 8-like peeling-zone profiles
        (rank 0); returns what each figure drew (:func:`adhesion_plots.plot_all`), nothing
        with ``output.figures = false``.
        """
        if not self.figures:
            return {}
        from dolfinx_leuko.io.adhesion_plots import plot_all, title_of

        return plot_all(self.out, self.rows, self.snapshots, self.sim,
                        title=title_of(self.sim, self.name))


SNAPSHOTS = Path("checkpoint") / "snapshots"


def motion_summary(rows: list[dict], sim) -> dict:
    """The motion after t_p (docs/model.md §7.5; µm, µm/s, degrees) and the regime.

    ``motion_regime``: ``detachment`` (t_e: no bond left at N_bc, or the bonds left ran away;
    ``detachment_criterion`` says which), ``firm adhesion`` (t_p not
    reached), ``rolling`` (the centroid's velocity settled after t_p) or ``peeling`` (t_p
    reached, neither).
    """
    from dolfinx_leuko.physics.motion import summarise

    col = lambda k: [float(r.get(k, "nan")) for r in rows]  # noqa: E731
    m = summarise(col("t_s"), col("centroid_x_um"), col("trailing_edge_x_um"),
                  np.radians(col("rotation_deg")), col("peeling_velocity_um_s"),
                  sim.R * 1e4, sim.t_p, sim.detached)
    if sim.detached is not None:
        regime, why = "detachment", None
    elif sim.t_p is None:
        regime, why = "firm adhesion", f"t_p not reached by t = {sim.t:.4g} s"
    else:
        regime = "rolling" if m["rolling_velocity"] is not None else "peeling"
        why = f"bonds at N_bc or more remain at the end, t = {sim.t:.4g} s"
    return {
        "motion_regime": regime,
        "detachment_reason": why,  # why detachment_time_s is null (None when it is not)
        "detachment_criterion": sim.detachment_criterion,  # how t_e was found
        "displacement_tp_te_um": m["displacement_tp_te"],
        "displacement_tp_end_um": m["displacement_tp_end"],
        "trailing_edge_displacement_tp_end_um": m["trailing_edge_displacement_tp_end"],
        "rotation_tp_end_deg": m["rotation_tp_end_deg"],
        "rolling_fraction": m["rolling_fraction"],
        "mean_peeling_velocity_um_s": m["mean_peeling_velocity"],
        "paper_displacement_estimate_um": m["paper_displacement_estimate"],
        "rolling_velocity_um_s": m["rolling_velocity"],
    }


def plotted_states(times: list[float], t_p: float | None) -> list[int]:
    """The indices of the states (at ``times``, increasing, the last one now) that a plot of
    the whole run may still draw: the plots draw the states nearest to t0, t_p/2, t_p and the
    end (t0, end/2 and the end without t_p; :mod:`dolfinx_leuko.io.adhesion_plots`).

    Without t_p yet, t_p and the end are later than now, so a state before t/2 other than the
    last one is farther from t_p/2 (or end/2) than that one; with t_p, the nearest states to
    t_p/2 and t_p are known, later ones are farther.
    """
    n = len(times)
    if n <= 2:
        return list(range(n))
    ts = np.asarray(times, dtype=float)
    keep = {0, n - 1}
    if t_p is None:
        half = 0.5 * ts[-1]
        below = np.flatnonzero(ts <= half)
        if below.size:
            keep.add(int(below[-1]))
        keep.update(int(k) for k in np.flatnonzero(ts > half))
    else:
        keep.update(int(np.argmin(np.abs(ts - q))) for q in (0.5 * t_p, t_p))
    return sorted(keep)


def read_checkpoint(folder: Path, comm) -> tuple[dict, dict]:
    """The checkpoint of a run folder (or of its checkpoint/ subfolder), on any rank count:
    (scalars and rank 0's arrays, the gathered shell functions).
    """
    from dolfinx_leuko.io import checkpoint
    from dolfinx_leuko.scene import SceneError

    folder = Path(folder)
    d = folder / "checkpoint" if (folder / "checkpoint").is_dir() else folder
    info = d / "info.json"
    if not info.exists():
        raise SceneError(f"--resume {folder}: no checkpoint there (expected {info})")
    fmt = json.loads(info.read_text()).get("format", 1)
    if fmt != checkpoint.FORMAT or not (d / "state.npz").exists():
        raise SceneError(f"--resume {folder}: the checkpoint is of format {fmt} (one file per "
                         f"rank, dolfinx_leuko 0.1); this version reads format "
                         f"{checkpoint.FORMAT}: run the scene again")
    return checkpoint.read(d)


def finished(resume: Path, st: dict, cfg, comm) -> dict | None:
    """The summary of the run in ``resume`` if it has nothing left to compute, else None.

    ``cfg``: the scene's resolved tables (:func:`dolfinx_leuko.schema.resolve`).

    Finished: its summary.json names no stop reason and belongs to the checkpoint (the same
    end time), and the checkpoint is at the end this scene asks for (``time.end``, or
    t_p + ``after_peeling`` within ``time.limit``), or the cell came off the wall.
    """
    summary = None
    if comm.rank == 0:
        f = Path(resume) / "summary.json"
        try:
            summary = json.loads(f.read_text())
        except (OSError, ValueError):
            summary = None
    summary = comm.bcast(summary, root=0)
    if not summary or summary.get("stopped") or summary.get("end_time_s") is None:
        return None
    t = float(st["t"])
    if abs(float(summary["end_time_s"]) - t) > 1e-12 * max(1.0, abs(t)):
        return None  # the summary of an earlier part: the checkpoint went further
    if summary.get("detachment_time_s") is not None:
        return summary
    t_p = st.get("t_p")
    if cfg.end is not None:
        end = cfg.end
    elif t_p is not None:
        end = min(float(t_p) + cfg.after_peeling, cfg.limit or math.inf)
    else:
        return None
    return summary if t >= end - 1e-12 else None
