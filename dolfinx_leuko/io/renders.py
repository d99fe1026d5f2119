"""Off-screen pictures of the flow: the exterior and the cytoplasmic velocity around the cell.

One picture of the region near the cell: the speed |u| of the blood in the channel and of the
cytoplasm in the cell, each with its own colour bar in µm/s (the cytoplasm moves a few orders
of magnitude slower than the blood, so one common scale would show it as uniform), the
membrane as a line, the wall, streamlines of the exterior flow and arrows of the interior
one. Lengths in µm, the time in the title in s. The adhesion scene writes ``render_t0.png``
and ``render_tp.png`` in the run folder (:class:`dolfinx_leuko.io.adhesion_output.Writer`).

The velocity fields are put into pyvista exactly as DOLFINx holds them: the Lagrange cells of
the function space (P2: six-node triangles) with the nodal values, no resampling. A function
distributed over MPI ranks is gathered to rank 0 by global node number, so rank 0 has every
node once (the same grid as in serial, up to the numbering).

Units: the exterior solver's velocity is in τ_w R_c/μ, the cytoplasm's in R_c/t* (t* = μ_c
R_c³/B, the time unit of the coupling), lengths in R_c (:mod:`dolfinx_leuko.scaling`); the
callers pass those scales.

Rendering needs an X display with Debian's VTK (it is built for X/GLX only: no OSMesa or EGL
back end to choose at run time). Without ``$DISPLAY`` a private Xvfb (package ``xvfb`` of
``containers/packages.txt``) is started once per process on a free display number
(``-displayfd``) and stopped at exit; without Xvfb the picture is refused with an exception
before VTK is touched (VTK would abort the process).
"""

from __future__ import annotations

import atexit
import os
import select
import shutil
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

_XVFB: subprocess.Popen | None = None  # the private X server of this process, if any
_XVFB_DISPLAY = ""


# -- the display ----------------------------------------------------------------------------
def ensure_display(timeout: float = 20.0) -> str:
    """An X display for VTK: ``$DISPLAY`` if set, else a private Xvfb (started once).

    The Xvfb gets SIGTERM when this process dies (``setpriv --pdeathsig``: a killed MPI rank
    leaves no server behind) and is stopped at exit; if it has died it is started anew.
    """
    global _XVFB, _XVFB_DISPLAY
    current = os.environ.get("DISPLAY", "")
    if _XVFB is not None and current in ("", _XVFB_DISPLAY):
        if _XVFB.poll() is None:
            os.environ["DISPLAY"] = _XVFB_DISPLAY
            return _XVFB_DISPLAY
        os.environ.pop("DISPLAY", None)  # our server has gone: start another
        _XVFB = None
    if os.environ.get("DISPLAY"):
        return os.environ["DISPLAY"]
    exe = shutil.which("Xvfb")
    if exe is None:
        raise RuntimeError("no X display and no Xvfb (Debian package xvfb) to start one")
    guard = ["setpriv", "--pdeathsig", "TERM"] if shutil.which("setpriv") else []
    r, w = os.pipe()
    try:
        proc = subprocess.Popen(
            [*guard, exe, "-displayfd", str(w), "-screen", "0", "1920x1200x24",
             "-nolisten", "tcp"],
            pass_fds=(w,), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL)
    finally:
        os.close(w)
    # Xvfb writes the number, then a newline (a second write: closing the pipe before it
    # would kill the server), then closes its end
    data = b""
    deadline = time.monotonic() + timeout
    try:
        while b"\n" not in data and time.monotonic() < deadline:
            ready, _, _ = select.select([r], [], [], max(deadline - time.monotonic(), 0.0))
            chunk = os.read(r, 32) if ready else b""
            if not chunk:
                break
            data += chunk
    finally:
        os.close(r)
    number = data.decode().strip()
    if not number.isdigit() or proc.poll() is not None:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        raise RuntimeError(f"Xvfb did not start (exit status {proc.returncode})")
    if not _XVFB_DISPLAY:
        atexit.register(_stop_xvfb)
    _XVFB, _XVFB_DISPLAY = proc, f":{number}"
    os.environ["DISPLAY"] = _XVFB_DISPLAY
    return os.environ["DISPLAY"]


def _stop_xvfb() -> None:
    global _XVFB
    if _XVFB is not None and _XVFB.poll() is None:
        _XVFB.terminate()
        try:
            _XVFB.wait(timeout=5)
        except subprocess.TimeoutExpired:
            _XVFB.kill()
    _XVFB = None


# -- DOLFINx functions to pyvista grids -----------------------------------------------------
def _local_part(u) -> dict:
    """This rank's owned nodes (global number, coordinates, values) and owned cells."""
    import dolfinx.plot

    V = u.function_space
    imap, bs = V.dofmap.index_map, V.dofmap.index_map_bs
    n = imap.size_local
    topo, types, x = dolfinx.plot.vtk_mesh(V)
    nper = int(topo[0]) if len(topo) else 0
    cells = topo.reshape(-1, nper + 1)[:, 1:] if nper else np.zeros((0, 0), np.int32)
    glob = imap.local_to_global(np.arange(n + imap.num_ghosts, dtype=np.int32))
    vals = u.x.array.reshape(-1, bs)
    return {"nodes": glob[:n].astype(np.int64), "x": x[:n, :2].copy(),
            "u": np.real(vals[:n]).copy(), "cells": glob[cells].astype(np.int64),
            "types": np.asarray(types, dtype=np.uint8), "n_global": imap.size_global,
            "bs": bs}


def gather_grid(u, comm, length: float = 1.0, value: float = 1.0):
    """The function u as a pyvista grid on rank 0 (None on the other ranks); collective.

    Points are the nodes of u's space times ``length``, point data ``u`` (3 components for a
    2-vector, z = 0; or the scalar) and ``speed`` = |u|, times ``value``. Every rank reaches
    the gather even if its own part failed; rank 0 then raises.
    """
    try:
        part = _local_part(u)
    except Exception as e:  # reported by rank 0 below
        part = f"rank {comm.rank}: {e}"
    parts = comm.gather(part, root=0)
    if comm.rank != 0:
        return None
    bad = [p for p in parts if isinstance(p, str)]
    if bad:
        raise RuntimeError("; ".join(bad))
    import pyvista as pv

    N, bs = parts[0]["n_global"], parts[0]["bs"]
    pts = np.zeros((N, 3))
    vals = np.zeros((N, bs))
    seen = np.zeros(N, dtype=bool)
    for p in parts:
        pts[p["nodes"], :2] = p["x"]
        vals[p["nodes"]] = p["u"]
        seen[p["nodes"]] = True
    if not seen.all():
        raise RuntimeError(f"{np.count_nonzero(~seen)} of {N} nodes owned by no rank")
    cells = [p["cells"] for p in parts if len(p["cells"])]
    types = np.concatenate([p["types"] for p in parts])
    conn = np.concatenate([np.column_stack([np.full(len(c), c.shape[1]), c]).ravel()
                           for c in cells])
    grid = pv.UnstructuredGrid(conn, types, pts * length)
    if bs == 2:
        vec = np.zeros((N, 3))
        vec[:, :2] = vals * value
        grid.point_data["u"] = vec
        grid.point_data["speed"] = np.linalg.norm(vec, axis=1)
    else:
        grid.point_data["u"] = vals[:, 0] * value
        grid.point_data["speed"] = np.abs(vals[:, 0] * value)
    return grid


# -- the picture ----------------------------------------------------------------------------
@dataclass
class Window:
    """The region shown, in the grids' length unit (µm)."""

    x0: float
    x1: float
    y0: float
    y1: float

    @classmethod
    def around(cls, outline: np.ndarray, margin: float, aspect: float = 2.0) -> Window:
        """From the wall (y = 0) to above the cell, ``margin`` beyond it, width/height aspect."""
        x0, x1 = outline[:, 0].min() - margin, outline[:, 0].max() + margin
        y1 = outline[:, 1].max() + 0.6 * margin
        w = max(x1 - x0, aspect * y1)
        xc = 0.5 * (outline[:, 0].min() + outline[:, 0].max())
        return cls(xc - 0.5 * w, xc + 0.5 * w, 0.0, w / aspect)


def _clip(grid, win: Window):
    """The part of the grid inside the window.

    Four plane clips: they split the Lagrange cells into linear ones (vtkBoxClipDataSet drops
    Lagrange cells).
    """
    for normal, origin in (("x", (win.x1, 0, 0)), ("-x", (win.x0, 0, 0)),
                           ("y", (0, win.y1, 0)), ("-y", (0, win.y0, 0))):
        grid = grid.clip(normal, origin=origin, invert=True)
    return grid


def _axes(pl, win: Window) -> None:
    """A frame with ticks and labels in µm (drawn here: VTK's cube axes mislabel 2-D views)."""
    import pyvista as pv

    w, h = win.x1 - win.x0, win.y1 - win.y0
    step = next(s for s in (0.5, 1, 2, 4, 5, 10, 20, 50, 100) if w / s <= 9)
    z = 1e-2 * h
    frame = np.array([[win.x0, win.y0, z], [win.x1, win.y0, z], [win.x1, win.y1, z],
                      [win.x0, win.y1, z], [win.x0, win.y0, z]])
    pl.add_mesh(pv.lines_from_points(frame), color="black", line_width=1.5)
    tick = 0.02 * h
    xt = np.arange(np.ceil(win.x0 / step), np.floor(win.x1 / step) + 1) * step
    yt = np.arange(np.ceil(win.y0 / step), np.floor(win.y1 / step) + 1) * step
    for x in xt:
        pl.add_mesh(pv.Line((x, win.y0, z), (x, win.y0 - tick, z)), color="black",
                    line_width=1.5)
    for y in yt:
        pl.add_mesh(pv.Line((win.x0, y, z), (win.x0 - tick, y, z)), color="black",
                    line_width=1.5)
    lab = dict(shape=None, show_points=False, always_visible=True, bold=False, font_size=18,
               text_color="black")
    pl.add_point_labels(np.column_stack([xt, np.full(len(xt), win.y0 - 2.2 * tick),
                                         np.full(len(xt), z)]),
                        [f"{x:g}" for x in xt], justification_horizontal="center",
                        justification_vertical="top", **lab)
    pl.add_point_labels(np.column_stack([np.full(len(yt), win.x0 - 1.6 * tick), yt,
                                         np.full(len(yt), z)]),
                        [f"{y:g}" for y in yt], justification_horizontal="right",
                        justification_vertical="center", **lab)
    pl.add_point_labels([(0.5 * (win.x0 + win.x1), win.y0 - 0.11 * h, z)],
                        ["x (µm)   (flow from left to right)"], justification_horizontal="center",
                        justification_vertical="top", **lab)
    pl.add_point_labels([(win.x0 - 1.6 * tick, win.y1 + 0.03 * h, z)], ["y (µm)"],
                        justification_horizontal="center", justification_vertical="bottom",
                        **lab)


def _arrows(pl, inner, n: int, z: float) -> None:
    """Arrows of the cytoplasm's velocity on an n-across lattice inside the cell, at height z."""
    import pyvista as pv

    b = inner.bounds
    d = max(b[1] - b[0], b[3] - b[2]) / n
    xs = np.arange(b[0] + 0.5 * d, b[1], d)
    ys = np.arange(b[2] + 0.5 * d, b[3], d)
    X, Y = np.meshgrid(xs, ys)
    pts = np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, 0.5 * (b[4] + b[5]))])
    sampled = pv.PolyData(pts).sample(inner)
    keep = np.asarray(sampled["vtkValidPointMask"], bool)
    top = float(inner["speed"].max())
    if top <= 0.0 or not keep.any():
        return
    probe = pv.PolyData(np.column_stack([pts[keep, :2], np.full(keep.sum(), z)]))
    probe["u"] = np.asarray(sampled["u"])[keep]
    probe["speed"] = np.linalg.norm(probe["u"], axis=1)
    glyphs = probe.glyph(orient="u", scale="speed", factor=0.75 * d / top,
                         geom=pv.Arrow(tip_length=0.35, tip_radius=0.12, shaft_radius=0.04))
    pl.add_mesh(glyphs, color="#7fd8ff", lighting=False)


_TEXT = {"color": "black", "font": "arial"}
_BAR = dict(vertical=False, height=0.06, width=0.36, position_y=0.07, title_font_size=22,
            label_font_size=18, n_labels=5, fmt="%.3g", color="black")


def _add_exterior(pl, exterior, win: Window, streamlines: int) -> None:
    """The blood's speed inside the window with its colour bar, and its streamlines.

    ``streamlines`` seeds at the window's upstream edge (decoration: left out if VTK fails
    to trace them).
    """
    import pyvista as pv

    ext = _clip(exterior, win)
    pl.add_mesh(ext, scalars="speed", cmap="viridis", show_edges=False, lighting=False,
                clim=[0.0, float(ext["speed"].max())],
                scalar_bar_args={**_BAR, "title": "blood |u| (µm/s)",
                                 "position_x": 0.08, "fmt": "%.0f"})
    if not streamlines:
        return
    h = win.y1 - win.y0
    seeds = np.column_stack([np.full(streamlines, win.x0 + 0.01 * h),
                             np.linspace(0.04, 0.97, streamlines) * h + win.y0,
                             np.zeros(streamlines)])
    try:
        sl = ext.streamlines_from_source(
            pv.PolyData(seeds), vectors="u", surface_streamlines=True,
            integration_direction="forward", max_time=8.0 * (win.x1 - win.x0),
            initial_step_length=0.2, step_unit="cl")
        if sl.n_points:
            pl.add_mesh(sl, color="white", line_width=1.2, opacity=0.7,
                        show_scalar_bar=False)
    except Exception:  # streamlines are decoration
        pass


def _add_interior(pl, interior, outline: np.ndarray, win: Window, arrows: int,
                  size: tuple[int, int]) -> None:
    """The cytoplasm's speed with its colour bar and ``arrows`` across the cell.

    Without an interior flow: the cell in grey and a note saying so.
    """
    import pyvista as pv

    if interior is None:
        cell = pv.PolyData(np.column_stack([outline, np.zeros(len(outline))]),
                           faces=np.concatenate([[len(outline)], np.arange(len(outline))]))
        pl.add_mesh(cell.triangulate(), color="#d9d9d9", lighting=False)
        pl.add_text("no cytoplasmic flow at this instant", position=(0.58 * size[0], 22),
                    font_size=12, **_TEXT)
        return
    inner = _clip(interior, win)
    inner.points[:, 2] += 1e-3 * (win.y1 - win.y0)  # above the blood where they touch
    if arrows:
        try:
            _arrows(pl, inner, arrows, z=3e-3 * (win.y1 - win.y0))
        except Exception:  # arrows are decoration
            pass
    pl.add_mesh(inner, scalars="speed", cmap="inferno", show_edges=False, lighting=False,
                clim=[0.0, float(inner["speed"].max())],
                scalar_bar_args={**_BAR, "title": "cytoplasm |u| (µm/s)",
                                 "position_x": 0.56})


def _add_outline_and_wall(pl, outline: np.ndarray, win: Window) -> None:
    """The membrane as a closed black line and the wall y = 0, above the flows."""
    import pyvista as pv

    ring = np.vstack([outline, outline[:1]])
    zl = 6e-3 * (win.y1 - win.y0)  # lines above the cytoplasm and its arrows
    pl.add_mesh(pv.lines_from_points(np.column_stack([ring, np.full(len(ring), zl)])),
                color="black", line_width=3)
    pl.add_mesh(pv.Line((win.x0, 0.0, zl), (win.x1, 0.0, zl)), color="#4d4d4d",
                line_width=5)


def _set_camera(pl, win: Window, size: tuple[int, int]) -> None:
    """A parallel projection onto the x-y plane that shows the window.

    The view leaves room below the window for the colour bars and the x label.
    """
    pl.view_xy()
    pl.enable_parallel_projection()
    cx, cy = 0.5 * (win.x0 + win.x1), 0.5 * (win.y0 + win.y1)
    pl.camera.focal_point = (cx, cy - 0.14 * (win.y1 - win.y0), 0.0)
    pl.camera.position = (cx, cy - 0.14 * (win.y1 - win.y0), 100.0)
    pl.camera.up = (0.0, 1.0, 0.0)
    pl.camera.parallel_scale = 0.5 * max(win.y1 - win.y0,
                                         (win.x1 - win.x0) * size[1] / size[0]) * 1.42


def render(path: Path, exterior, interior, outline: np.ndarray, title: str,
           window: Window | None = None, streamlines: int = 14, arrows: int = 9,
           size: tuple[int, int] = (1600, 1000)) -> Path:
    """Write a PNG (rank 0): exterior and interior speed, the outline, the wall, streamlines.

    ``exterior`` and ``interior`` are grids from :func:`gather_grid` in µm and µm/s (either
    may be None); ``outline`` is (n, 2) in µm, a closed curve (the first point is repeated
    here); ``title`` may have several lines. ``streamlines``: seeds of exterior streamlines
    at the window's upstream edge, ``arrows``: arrows of the interior velocity across the cell
    (0: none).
    """
    ensure_display()
    import pyvista as pv

    path = Path(path)
    outline = np.asarray(outline, dtype=float)
    win = window or Window.around(outline, margin=1.5 * np.ptp(outline[:, 1]) / 2)
    pl = pv.Plotter(off_screen=True, window_size=list(size))
    try:
        pl.set_background("white")
        if exterior is not None:
            _add_exterior(pl, exterior, win, streamlines)
        _add_interior(pl, interior, outline, win, arrows, size)
        _add_outline_and_wall(pl, outline, win)
        pl.add_text(title, position="upper_edge", font_size=14, **_TEXT)
        _axes(pl, win)
        _set_camera(pl, win, size)
        path.parent.mkdir(parents=True, exist_ok=True)
        pl.screenshot(str(path))
    finally:
        pl.close()
    return path


# -- the adhesion run's pictures ------------------------------------------------------------
def render_state(path: Path, sim, interior_u, shape: np.ndarray, title: str) -> Path | None:
    """Gather the exterior flow of ``sim`` (collective) and draw it on rank 0.

    ``interior_u``: the cytoplasm's velocity (rank 0, None if there is none), ``shape``: the
    shell's ``shape()`` (rank 0: columns σ, x, y in R_c).
    """
    from dolfinx_leuko.scaling import Scaling

    R_um = sim.R * 1e4
    # the flow's own parameters: at t0 of a flow onset its τ_w is τ_w0, not the scene's
    U_ext = Scaling.from_parameters(getattr(sim.flow, "params", None) or sim.p).velocity * 1e4
    U_int = sim.R / sim.tstar * 1e4  # µm/s per R_c/t*
    u = sim.flow.flow.w.sub(0).collapse()
    ext = gather_grid(u, sim.comm, length=R_um, value=U_ext)
    if sim.comm.rank != 0:
        return None
    from mpi4py import MPI

    inner = None
    if interior_u is not None:
        inner = gather_grid(interior_u, MPI.COMM_SELF, length=R_um, value=U_int)
    return render(path, ext, inner, np.asarray(shape)[:, 1:3] * R_um, title)
