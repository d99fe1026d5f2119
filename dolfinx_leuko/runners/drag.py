"""The ``drag`` scene: exterior flow around a prescribed rigid cell shape (Figs 5, 6, 7).

Scene tables (their keys, units, defaults and ranges: ``dolfinx_leuko.schema.KINDS["drag"]``):

``[shape]``
    ``type`` = "cap" | "circle" | "ellipse" | "points";
    ``contact_length`` (cap; default ``parameters.initial_contact_length``);
    ``aspect`` (ellipse: H_c/W_c, at the enclosed area of ``parameters.area_rule``);
    ``center_height`` (circle: resting on the wall if absent, free above it if given);
    ``points`` (a CSV file of x, y in cm, or the ``shape.csv`` of an equilibrium or peel run).
``[mesh]``
    ``level`` (0, 1, 2, ...: every mesh size halves per level; default 1); ``degree`` (2 or 3);
    ``h_cut`` (gap below which the contact wedges are cut, default 0.04 µm).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from dolfinx_leuko.geometry import shapes
from dolfinx_leuko.geometry.channel import ChannelSizes
from dolfinx_leuko.io import plots
from dolfinx_leuko.io.clock import Clock
from dolfinx_leuko.io.tables import provenance, write_csv, write_json, write_resolved
from dolfinx_leuko.log import logger
from dolfinx_leuko.problems.exterior_flow import ExteriorFlow
from dolfinx_leuko.scene import Scene, SceneError
from dolfinx_leuko.schema import as_given


def goldman(p) -> dict[str, float]:
    """Goldman, Cox & Brenner (1967): rigid sphere of radius a = R_c touching the wall in shear.

    F = 1.7005 · 6π μ a² γ̇ and, about the sphere's centre, T_C = −0.944 · 4π μ a³ γ̇ with
    μ γ̇ = τ_w (negative: clockwise, the sign convention of T_z here). About O, the contact
    point below the centre, T_O = T_C − a F (the drag acts at the height a).
    """
    a, tau = p.cell_radius, p.wall_shear_stress
    force = 1.7005 * 6.0 * math.pi * a**2 * tau
    torque_c = -0.944 * 4.0 * math.pi * a**3 * tau
    return {"goldman_drag_force_dyn": force, "goldman_torque_center_dyn_cm": torque_c,
            "goldman_torque_dyn_cm": torque_c - a * force}


def outline_of(scene: Scene, cfg, p) -> shapes.Outline:
    """The cell outline in units of R_c (``cfg``: the scene resolved, CGS)."""
    R = p.cell_radius
    h_cut = cfg.h_cut / R
    try:
        if cfg.type == "cap":
            return shapes.cap(cfg.contact_length / R, h_cut)
        if cfg.type == "circle":
            ch = cfg.center_height
            if ch is not None:
                ch = ch / R
                if ch < 1.0:
                    raise SceneError(f"shape.center_height = {ch * R:g} cm is below the cell "
                                     f"radius {R:g} cm: the circle would cross the wall")
            return shapes.circle(h_cut, center_height=ch)
        if cfg.type == "ellipse":
            if cfg.aspect is None:
                raise SceneError("shape.aspect (H_c/W_c) is needed for shape = 'ellipse'")
            return shapes.ellipse(cfg.aspect, h_cut, area=p.reference_area / R**2)
        if cfg.points is None:
            raise SceneError("shape.points (a CSV file of x, y in cm) is needed")
        path = Path(cfg.points)
        if not path.is_absolute() and scene.source:
            path = Path(scene.source).parent / path
        return shapes.from_points(read_points(path) / R, h_cut)
    except shapes.ShapeError as e:
        raise SceneError(str(e)) from None
    except OSError as e:
        raise SceneError(f"shape.points: {e}") from None


def read_points(path: Path) -> np.ndarray:
    """Cell outline points (cm) from a CSV file.

    Columns ``x_um, y_um`` (a shape table written by the equilibrium or peel scene),
    ``x, y`` (cm), or the first two columns (cm).
    """
    import pandas as pd

    head = _header_rows(path)
    if head == 0:
        return np.loadtxt(path, delimiter=",", comments="#", ndmin=2, usecols=(0, 1))
    d = pd.read_csv(path, comment="#")
    if {"x_um", "y_um"} <= set(d.columns):
        return 1e-4 * d[["x_um", "y_um"]].to_numpy(dtype=float)
    if {"x", "y"} <= set(d.columns):
        return d[["x", "y"]].to_numpy(dtype=float)
    return d.iloc[:, :2].to_numpy(dtype=float)


def _header_rows(path: Path) -> int:
    with path.open() as f:
        for i, line in enumerate(f):
            s = line.strip()
            if s and not s.startswith("#"):
                try:
                    float(s.split(",")[0])
                    return i
                except ValueError:
                    return i + 1
    return 0


def check(scene: Scene, cfg) -> None:
    """The drag scene's own check (``--dry-run``): the outline can be built (SceneError)."""
    outline_of(scene, cfg, scene.physical())


def run(scene: Scene, out: Path, comm) -> dict:
    """Solve the exterior flow around the scene's cell and write the outputs to ``out``."""
    clock = Clock()
    cfg = scene.resolved()
    p = scene.physical()
    outline = outline_of(scene, cfg, p)
    h_cut = outline.start[1]
    sizes = ChannelSizes(wedge=max(h_cut, 0.0025)).refined(2.0**cfg.level)
    if comm.rank == 0:
        logger.info(f"drag scene '{scene.name}': {cfg.type} cell, tau_w = "
                    f"{p.wall_shear_stress:g} dyn/cm^2, level {cfg.level}, P{cfg.degree}/"
                    f"P{cfg.degree - 1}, {comm.size} rank(s)")
    flow = ExteriorFlow(comm, p, degree=cfg.degree, sizes=sizes, h_cut=h_cut)
    try:
        return _solve_and_write(scene, out, comm, p, cfg, outline, flow, clock)
    finally:
        flow.flow.destroy()


def _solve_and_write(scene: Scene, out: Path, comm, p, cfg, outline: shapes.Outline,
                     flow: ExteriorFlow, clock: Clock) -> dict:
    """The flow around ``outline``: its summary, wall and cell stress tables, fields, plot."""
    R = p.cell_radius
    h_cut = outline.start[1]
    try:
        res = flow.solve(outline, context=f"scene '{scene.name}'")
    except shapes.ShapeError as e:
        raise SceneError(str(e)) from None
    cgs = res.cgs(p)
    tau = p.wall_shear_stress
    summary = {
        "scene": scene.name,
        "kind": "drag",
        **cgs,
        **goldman(p),
        "drag_force_per_width_dyn_cm": res.fx * tau * R,
        "shape_height_um": outline.height * R * 1e4,
        "shape_width_um": outline.width * R * 1e4,
        "shape_ratio": outline.height / outline.width,
        # H_c/D with D the half height of the channel (the paper's 2D = 30 µm; Fig 7)
        "height_over_half_channel": outline.height * R / (0.5 * p.channel_height),
        "cut_points_um": [c * R * 1e4 for c in (*outline.start, *outline.end)],
        "h_cut_um": h_cut * R * 1e4,
        "reynolds_number": flow.re,
        "newton_iterations": res.flow.newton.iterations,
        "newton_history": res.flow.newton.history,
        "mesh_s": res.mesh_seconds,
        "solve_s": res.flow.timings.solve,
        **clock.times(comm),
        "ranks": comm.size,
        "parameters": p.values,
        "provenance": provenance(),
        "notes": "lift_force_dyn depends on the absolute pressure level: the flat contact "
                 "patch under the cell is not wetted (docs/model.md §2.5)",
    }
    out.mkdir(parents=True, exist_ok=True) if comm.rank == 0 else None
    wt, ct = res.wall_table, res.cell_table
    write_csv(out / "wall_stress.csv", {"x_um": wt["x"] * R * 1e4,
                                        "shear_over_tau_w": wt["shear"],
                                        "normal_over_tau_w": wt["normal"]}, comm,
              header="stresses on the wall y = 0 in units of tau_w (shear: sigma_xy)")
    write_csv(out / "cell_stress.csv", {"s_um": ct["s"] * R * 1e4, "x_um": ct["x"] * R * 1e4,
                                        "y_um": ct["y"] * R * 1e4,
                                        "normal_over_tau_w": ct["normal"],
                                        "shear_over_tau_w": ct["shear"],
                                        "pressure_over_tau_w": ct["pressure"]}, comm,
              header="traction of the fluid on the cell surface, from the trailing cut point "
                     "over the top, in units of tau_w")
    flow.write_fields(out / "exterior_flow.bp")
    write_json(out / "summary.json", summary, comm)
    write_resolved(out, scene, as_given(scene), comm)
    if comm.rank == 0:
        plots.stress_along_wall_and_cell(out / "stress.png", wt, ct, R * 1e4,
                                         title=f"{scene.name}: tau_w = {tau:g} dyn/cm^2")
        logger.info(f"F_s = {cgs['drag_force_dyn']:.4e} dyn (Goldman sphere "
                    f"{summary['goldman_drag_force_dyn']:.4e}), T_z = {cgs['torque_dyn_cm']:.4e} "
                    f"dyn cm, tau_max/tau_w = {cgs['peak_cell_shear_ratio']:.3f}, "
                    f"{res.ndofs} dofs, {summary['wall_time_s']:.1f} s -> {out}")
    return summary
