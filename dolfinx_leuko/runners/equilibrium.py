"""The ``equilibrium`` scene: the t0 state (docs/model.md §7.1).

The ring adhered by bonds at N_b0 over the initial contact length L_c0, in elastic
equilibrium under the exterior flow.

Shell ↔ exterior flow are iterated to a fixed point on the shape: the flow around the current
shape gives the fluid traction (:mod:`dolfinx_leuko.coupling.exterior`), the shell with the bonds
finds its equilibrium under it, and so on until the shape moves by less than ``tol``. The
traction is ramped in over the first iterations and under-relaxed (Aitken's factor, from
``relax`` at the first iteration).

Scene tables: ``[shape] contact_length`` (default ``parameters.initial_contact_length``);
``[mesh] level`` (exterior flow), ``edge`` (shell elements at the contact edges, default
20 nm), ``h_cut`` (default 0.1 µm: above the bond length, so the bonded contact is not
wetted); ``[solver] tol`` (shape change, units of R_c, default 1e-8), ``relax`` (0.7, the
first relaxation factor).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from dolfinx_leuko.continuation import FLUID_FIELDS, ramp_fluid_load
from dolfinx_leuko.coupling.exterior import (
    applied_fluid_resultant,
    conservative_fluid_force,
    fluid_traction_on_shell,
    shell_outline,
)
from dolfinx_leuko.geometry.channel import ChannelSizes
from dolfinx_leuko.io.clock import Clock
from dolfinx_leuko.io.tables import provenance, write_csv, write_json, write_resolved
from dolfinx_leuko.log import logger
from dolfinx_leuko.physics.kinetics import equilibrium_bond_density
from dolfinx_leuko.physics.peeling_zone import peeling_zone
from dolfinx_leuko.problems.adhered_ring import AdhesionSetup, bond_profile, solve_adhered_ring
from dolfinx_leuko.problems.exterior_flow import ExteriorFlow
from dolfinx_leuko.problems.shell import ShellMaterial
from dolfinx_leuko.scaling import Scaling
from dolfinx_leuko.scene import Scene
from dolfinx_leuko.schema import as_given
from dolfinx_leuko.solvers import SolverError


def solve_equilibrium(comm, p, contact_length: float, level: int = 1, edge: float = 2e-6,
                      h_cut: float = 1e-5, tol: float = 1e-7, relax: float = 0.7,
                      max_iterations: int = 60, log=None, margin: float | None = None,
                      apply_flow: bool = True) -> dict:
    """The t0 equilibrium (lengths in cm); returns the state and the diagnostics.

    ``margin`` (cm): fine shell elements over the whole zone and this far beyond its ends
    (for a contact whose edges move later); by default fine only at the edges.
    ``apply_flow``: False gives the ring bonded over the zone with no flow on it (the
    ``circle`` start of :mod:`dolfinx_leuko.closure`); the flow problem is built, not solved
    (``flow_result`` is None).
    """
    R, B = p.cell_radius, p.bending_stiffness
    A0 = p.reference_area / R**2
    lam0 = math.sqrt(A0 / math.pi)
    # the bonded material zone, whose current length is L_c0 on the pre-compressed circle
    setup = AdhesionSetup.from_parameters(p, contact_length / lam0, fine=edge / R,
                                          body_load=(0.0, 0.0), fine_zone=margin is not None,
                                          fine_margin=(margin or 0.0) / R)
    material = ShellMaterial.from_parameters(p)
    shell = solve_adhered_ring(comm, material, A0, setup, context="equilibrium: bonds")
    hc = h_cut / R
    flow = ExteriorFlow(comm, p, sizes=ChannelSizes(wedge=max(hc, 0.0025)).refined(2.0**level),
                        h_cut=hc)
    try:  # a failure frees the PETSc objects of the shell and the flow
        stress_ratio = p.wall_shear_stress * R**3 / B
        if not apply_flow:
            shell.shape_everywhere()  # (collective, as before the flow is applied)
            return _result(shell, setup, flow, None, [], None, stress_ratio, applied=False)
        res, fluid, history = _fixed_point(shell, flow, hc, stress_ratio, tol, relax,
                                           max_iterations, log)
        return _result(shell, setup, flow, res, history, fluid, stress_ratio, applied=True)
    except BaseException:
        shell.destroy()
        flow.flow.destroy()
        raise


def _result(shell, setup, flow, res, history, fluid, stress_ratio, applied: bool) -> dict:
    """What :func:`solve_equilibrium` returns: the state, the bonds and the resultants."""
    # the tractions applied to the shell (units B/R³ × R): their resultant against the bonds'
    return {"shell": shell, "setup": setup, "flow": flow, "flow_result": res,
            "bonds": bond_profile(shell, setup), "diagnostics": shell.diagnostics(),
            "history": history, "fluid": fluid, "bond_resultant": shell.bond_resultant(),
            "applied_fluid": applied_fluid_resultant(shell) if applied else (0.0, 0.0),
            "stress_ratio": stress_ratio}


class AitkenRelaxation:
    """Aitken's dynamic relaxation factor of a fixed-point iteration y ← y + ω (G(y) − y).

    With r_k = G(y_k) − y_k, ω_k = −ω_k−1 (r_k−1 · (r_k − r_k−1)) / |r_k − r_k−1|²
    (Irons & Tuck 1969; Küttler & Wall 2008), kept in [0.05, 1]; the first is ``first``.
    The dot products run over the owned dofs of the fields (collective).
    """

    def __init__(self, comm, fields, first: float):
        self.comm, self.omega, self.r = comm, first, None
        self.owned = [f.function_space.dofmap.index_map.size_local
                      * f.function_space.dofmap.index_map_bs for f in fields]

    def factor(self, new: list[np.ndarray], old: list[np.ndarray]) -> float:
        """ω for the step from ``old`` (y_k) to the unrelaxed ``new`` (G(y_k))."""
        r = np.concatenate([(a - b)[:n] for a, b, n in zip(new, old, self.owned)])
        if self.r is not None:
            d = r - self.r
            num, den = self.comm.allreduce(np.array([self.r @ d, d @ d]))
            if den > 0.0:
                self.omega = float(np.clip(-self.omega * num / den, 0.05, 1.0))
        self.r = r
        return self.omega


def _fixed_point(shell, flow, hc: float, stress_ratio: float, tol: float, relax: float,
                 max_iterations: int, log) -> tuple:
    """The shell under the flow around its shape, iterated until the shape stops moving.

    Returns the last flow result, the fluid force handed over and the iteration history.
    """
    force_ratio = stress_ratio  # τ_w R_c (force per width) in units of B/R_c²
    names = FLUID_FIELDS
    history = []
    x_prev = shell.shape_everywhere()[:, 1:]

    def flow_on(shape_iteration):
        outline, nodes = shell_outline(shell, hc)
        r = flow.solve(outline, context=f"equilibrium iteration {shape_iteration}",
                       tables=False, move=True)
        return r, nodes

    def transfer(scale):
        """Follower traction fields plus the conservative correction (exact resultant)."""
        fluid_traction_on_shell(flow, shell, nodes, hc, scale * stress_ratio)
        return conservative_fluid_force(flow, shell, nodes, scale * force_ratio,
                                        over_fields=True)

    # 1. the drag on the initial shape, ramped in by continuation: the bonds resist it by
    #    tilting, a geometric stiffness that is nil at zero load (no damping helps there)
    res, nodes = flow_on(1)
    fluid_total = transfer(1.0)
    ramp_fluid_load(shell, lambda f: shell.solve(context=f"equilibrium: drag ramp {f:.3g}",
                                                 max_it=30), context="equilibrium: drag ramp")
    # 2. fixed point on the shape: flow around the current shape, shell under it
    old = [shell.fields[n].x.array.copy() for n in names]
    aitken = AitkenRelaxation(shell.comm, [shell.fields[n] for n in names], relax)
    for k in range(max_iterations):
        x = shell.shape_everywhere()[:, 1:]
        dx = float(np.abs(x - x_prev).max())
        x_prev = x
        history.append({"iteration": k + 1, "shape_change": dx,
                        "drag_volume_method": res.fx, "newton": shell.last.iterations})
        if log is not None:
            log(history[-1])
        if k > 0 and dx < tol:
            return res, fluid_total, history
        res, nodes = flow_on(k + 2)
        fluid_total = transfer(1.0)
        # near the fixed point: no relaxation, and the correction matched to the final
        # shape, so that the resultant handed over is the flow's to round-off
        if dx >= 100 * tol:
            omega = aitken.factor([shell.fields[n].x.array for n in names], old)
            for n, b in zip(names, old):
                f = shell.fields[n].x.array
                f[:] = omega * f + (1 - omega) * b
        old = [shell.fields[n].x.array.copy() for n in names]
        shell.solve(context=f"equilibrium iteration {k + 1}", max_it=30)
    raise SolverError(f"shell-flow iteration did not converge in {max_iterations} "
                      f"iterations (last shape change {dx:.3g} R_c)", context="equilibrium")


def summarize(p, out: dict) -> dict:
    """The summary entries (CGS) of an equilibrium state."""
    R, B = p.cell_radius, p.bending_stiffness
    shell, bp, d, res = out["shell"], out["bonds"], out["diagnostics"], out["flow_result"]
    xs = shell.shape_everywhere()
    setup = out["setup"]
    zone = 0.5 * setup.zone_length
    inz = np.abs(xs[:, 0]) <= zone + 1e-12
    Lc = float(np.ptp(xs[inz, 1]))
    # δ by the one rule of every scene (along the wall, from the trailing end of the bonds)
    ones = np.ones_like(bp["sigma"])
    delta = peeling_zone(bp["sigma"], bp["x"][:, 0], bp["stretch"], ones,
                         ones.astype(bool)).length
    xi = bp["stretch"]
    force = np.maximum(setup.bond_stiffness * xi, 0.0)
    tilt = float(np.sum(force * bp["tilt_deg"]) / max(np.sum(force), 1e-300))
    fx_b, fy_b = out["bond_resultant"]
    ax, ay = out["applied_fluid"]
    sc = Scaling.from_parameters(p)
    drag = sc.flow_force(res.fx)
    applied = sc.shell_force(ax)
    return {
        "shape_height_um": d["height"] * R * 1e4, "shape_width_um": d["width"] * R * 1e4,
        "shape_ratio": d["height"] / d["width"], "contact_length_um": Lc * R * 1e4,
        "tension_zone_um": delta * R * 1e4, "tension_zone_ratio": delta / Lc if Lc else None,
        "bond_tilt_deg": tilt,
        "drag_force_dyn": drag, "torque_dyn_cm": sc.flow_torque(res.tz),
        "applied_fluid_force_dyn": applied,
        "bond_force_dyn": [sc.shell_force(fx_b), sc.shell_force(fy_b)],
        "max_bond_force_dyn": bp["max_force"] * B / R,
        "force_balance_residual": math.hypot(d["resultant_x"], d["resultant_y"])
        / max(math.hypot(ax, ay), 1e-300),
        "traction_transfer_error": abs(applied - drag) / abs(drag),
        "area_error": d["area_error"],
        "initial_bond_density_cm2": equilibrium_bond_density(
            p.on_rate, p.off_rate, p.receptor_density, p.ligand_density),
        "iterations": len(out["history"]),
    }


def run(scene: Scene, out_dir: Path, comm) -> dict:
    """Run an equilibrium scene: summary, shape, bond and traction tables, plot."""
    clock = Clock()
    cfg = scene.resolved()  # the tables in CGS (dolfinx_leuko.schema, SceneError)
    p = scene.physical()

    def log(h):
        if comm.rank == 0:
            logger.info(f"iteration {h['iteration']:2d}: shape change {h['shape_change']:.2e} "
                        f"R_c, F_s/(tau_w R_c) = {h['drag_volume_method']:.6f}, Newton "
                        f"{h['newton']}")

    if comm.rank == 0:
        logger.info(f"equilibrium scene '{scene.name}': tau_w = {p.wall_shear_stress:g} "
                    f"dyn/cm^2, L_c0 = {cfg.contact_length * 1e4:g} um")
    state = solve_equilibrium(comm, p, cfg.contact_length, cfg.level, cfg.edge, cfg.h_cut,
                              cfg.tol, cfg.relax, cfg.max_iterations, log)
    try:
        summary = {"scene": scene.name, "kind": "equilibrium", **summarize(p, state),
                   **clock.times(comm), "parameters": p.values,
                   "provenance": provenance(),
                   "paper": {"tension_zone_ratio": "0.02-0.04", "bond_tilt_deg": "45.5-65"}}
        R_um = p.cell_radius * 1e4
        shell = state["shell"]
        xs = shell.shape_everywhere()
        write_csv(out_dir / "shape.csv", {"sigma_um": xs[:, 0] * R_um, "x_um": xs[:, 1] * R_um,
                                          "y_um": xs[:, 2] * R_um}, comm)
        bp = state["bonds"]
        write_csv(out_dir / "bonds.csv", {"sigma_um": bp["sigma"] * R_um,
                                          "stretch_nm": bp["stretch"] * R_um * 1e3,
                                          "force_dyn": bp["force"] * p.bending_stiffness
                                          / p.cell_radius, "tilt_deg": bp["tilt_deg"]}, comm)
        write_json(out_dir / "summary.json", summary, comm)
        write_resolved(out_dir, scene, as_given(scene), comm)
        if comm.rank == 0:
            _plot(out_dir / "equilibrium.png", xs, bp, p, summary)
            logger.info(f"H_c/W_c = {summary['shape_ratio']:.3f}, L_c = "
                        f"{summary['contact_length_um']:.3f} um, delta/L_c = "
                        f"{summary['tension_zone_ratio']:.4f}, tilt = "
                        f"{summary['bond_tilt_deg']:.1f} deg, "
                        f"F_s = {summary['drag_force_dyn']:.4e} dyn, balance "
                        f"{summary['force_balance_residual']:.1e} -> {out_dir}")
    finally:
        state["shell"].destroy()
        state["flow"].flow.destroy()
    return summary


def _plot(path: Path, xs, bp, p, summary) -> None:
    """The t0 shape (like Fig 4b) and the bond force near the trailing edge."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    R_um = p.cell_radius * 1e4
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    xc = np.vstack([xs, xs[:1]])
    ax[0].plot(xc[:, 1] * R_um, xc[:, 2] * R_um, "C3")
    ax[0].axhline(0, color="0.5")
    ax[0].set_aspect("equal")
    ax[0].set_xlabel("x (µm)  (flow →)")
    ax[0].set_ylabel("y (µm)")
    ax[0].set_title(f"τ_w = {p.wall_shear_stress:g} dyn/cm², H_c/W_c = "
                    f"{summary['shape_ratio']:.3f}")
    s0 = bp["sigma"][0]
    ax[1].plot((bp["sigma"] - s0) * R_um * 1e3, bp["force"] * p.bending_stiffness
               / p.cell_radius * 1e7)
    ax[1].set_xlim(0, 500)
    ax[1].set_xlabel("distance from the trailing edge (nm)")
    ax[1].set_ylabel("bond force (pN)")
    ax[1].grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
