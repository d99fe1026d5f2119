"""gmsh meshes of the 2D channel with a cell on its lower wall (paper Fig 3a), rank 0 only.

Lengths are in units of the cell radius R_c. The channel runs from 8 cell diameters upstream
of the cell centroid to 13 downstream (the paper's entrance and exit lengths), wherever the
cell is along the wall (the channel is meshed anew around each shape), between the wall
y = 0 (the endothelium) and y = D. The cell's wetted outline (:mod:`.shapes`) is joined to the
wall by two short segments normal to it at the cut points (gap = h_cut), so the contact wedges
are cut. Cells are order 2 so that their edges lie on the curved cell surface.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from mpi4py import MPI

import numpy as np

from dolfinx_leuko.geometry.mesher import Meshed, snap, to_dolfinx
from dolfinx_leuko.geometry.shapes import Outline, ShapeError

# physical tags of the channel mesh
FLUID = 1
INLET, OUTLET, WALL, TOP, CELL, CLOSURE = 1, 2, 3, 4, 5, 6
TAGS = {"inlet": INLET, "outlet": OUTLET, "wall": WALL, "top": TOP, "cell": CELL,
        "closure": CLOSURE}
# the channel's extent from the cell centroid (units of R_c): 8 cell diameters upstream,
# 13 downstream (the paper's entrance and exit lengths)
UPSTREAM, DOWNSTREAM = 16.0, 26.0
LENGTH = UPSTREAM + DOWNSTREAM


@dataclass(frozen=True)
class ChannelSizes:
    """Mesh sizes (units of R_c): at the cell, far away, at the wedge cuts; growth distance."""

    cell: float = 0.08
    far: float = 1.0
    wedge: float = 0.01
    growth: float = 3.0
    order: int = 2

    def refined(self, factor: float) -> ChannelSizes:
        """All sizes divided by ``factor``."""
        return ChannelSizes(self.cell / factor, self.far / factor, self.wedge / factor,
                            self.growth, self.order)


def _ellipse_pieces(geo, outline: Outline, p_start: int, p_end: int, n: int = 4):
    """Exact ellipse (circle) arcs from the start to the end cut point, each below π."""
    cx, cy = outline.center
    a, b = outline.a, outline.b
    ts, te = outline.angles()
    # from the trailing angle ts (in (π/2, 3π/2]) down... the arc over the top goes from ts
    # decreasing through π/2 to te; parametrise t from ts to te going clockwise.
    if te > ts:
        te -= 2 * math.pi
    c = geo.addPoint(cx, cy, 0.0)
    major = geo.addPoint(cx + a, cy, 0.0) if a >= b else geo.addPoint(cx, cy + b, 0.0)
    tags = [p_start]
    for k in range(1, n):
        t = ts + (te - ts) * k / n
        tags.append(geo.addPoint(cx + a * math.cos(t), cy + b * math.sin(t), 0.0))
    tags.append(p_end)
    curves = []
    for p, q in zip(tags[:-1], tags[1:]):
        if abs(a - b) < 1e-14:
            curves.append(geo.addCircleArc(p, c, q))
        else:
            curves.append(geo.addEllipseArc(p, c, major, q))
    return curves


def channel_key(outline: Outline, height: float, sizes: ChannelSizes,
                x_centre: float = 0.0) -> str:
    """A hash of everything the mesh depends on (for the mesh cache)."""
    spec = {
        "v": 2,
        "x_centre": x_centre,
        "kind": outline.kind,
        "start": outline.start,
        "end": outline.end,
        "center": outline.center,
        "a": outline.a,
        "b": outline.b,
        "points": np.round(outline.points, 12).tolist(),
        "height": height,
        "closed": outline.closed,
        "sizes": asdict(sizes),
    }
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:16]


def build_channel(gmsh, outline: Outline, height: float, sizes: ChannelSizes,
                  x_centre: float = 0.0) -> None:
    """Fill the current gmsh model with the channel around ``outline`` (rank 0)."""
    geo = gmsh.model.geo
    x_in, x_out = x_centre - UPSTREAM, x_centre + DOWNSTREAM
    (xs, ys), (xe, ye) = outline.start, outline.end
    if outline.height >= height - 2.0 * sizes.cell:
        raise ShapeError(f"the cell (height {outline.height:g} R_c) does not fit in the channel "
                         f"(parameters.channel_height = {height:g} R_c)")
    model = gmsh.model
    p_in0 = geo.addPoint(x_in, 0.0, 0.0)
    p_out0 = geo.addPoint(x_out, 0.0, 0.0)
    p_out1 = geo.addPoint(x_out, height, 0.0)
    p_in1 = geo.addPoint(x_in, height, 0.0)
    outlet = geo.addLine(p_out0, p_out1)
    top = geo.addLine(p_out1, p_in1)
    inlet = geo.addLine(p_in1, p_in0)
    if outline.closed:  # a free cell: a hole in the channel
        wall = [geo.addLine(p_in0, p_out0)]
        p_s = geo.addPoint(xs, ys, 0.0)
        cell = _ellipse_pieces(geo, outline, p_s, p_s)
        closures, corners = [], []
        outer = geo.addCurveLoop([wall[0], outlet, top, inlet])
        surf = geo.addPlaneSurface([outer, geo.addCurveLoop(cell)])
    else:
        p_fl = geo.addPoint(xs, 0.0, 0.0)
        p_s = geo.addPoint(xs, ys, 0.0)
        p_e = geo.addPoint(xe, ye, 0.0)
        p_fr = geo.addPoint(xe, 0.0, 0.0)
        wall_up = geo.addLine(p_in0, p_fl)
        clos_l = geo.addLine(p_fl, p_s)
        if outline.kind == "ellipse":
            cell = _ellipse_pieces(geo, outline, p_s, p_e)
        else:
            inner = [geo.addPoint(x, y, 0.0) for x, y in outline.points[1:-1]]
            cell = [geo.addSpline([p_s, *inner, p_e])]
        clos_r = geo.addLine(p_e, p_fr)
        wall_down = geo.addLine(p_fr, p_out0)
        wall, closures, corners = [wall_up, wall_down], [clos_l, clos_r], [p_s, p_e, p_fl, p_fr]
        loop = geo.addCurveLoop([wall_up, clos_l, *cell, clos_r, wall_down, outlet, top, inlet])
        surf = geo.addPlaneSurface([loop])
    geo.synchronize()
    model.addPhysicalGroup(2, [surf], FLUID, "fluid")
    model.addPhysicalGroup(1, [inlet], INLET, "inlet")
    model.addPhysicalGroup(1, [outlet], OUTLET, "outlet")
    model.addPhysicalGroup(1, wall, WALL, "wall")
    model.addPhysicalGroup(1, [top], TOP, "top")
    model.addPhysicalGroup(1, cell, CELL, "cell")
    if closures:
        model.addPhysicalGroup(1, closures, CLOSURE, "closure")
    # size fields: fine at the cell, finer at the wedge cuts, growing away
    f = model.mesh.field
    d_cell = f.add("Distance")
    f.setNumbers(d_cell, "CurvesList", [*cell, *closures])
    f.setNumber(d_cell, "Sampling", 400)
    t_cell = f.add("Threshold")
    f.setNumber(t_cell, "InField", d_cell)
    f.setNumber(t_cell, "SizeMin", sizes.cell)
    f.setNumber(t_cell, "SizeMax", sizes.far)
    f.setNumber(t_cell, "DistMin", 0.0)
    f.setNumber(t_cell, "DistMax", sizes.growth)
    fields = [t_cell]
    if corners:
        d_w = f.add("Distance")
        f.setNumbers(d_w, "PointsList", corners)
        t_w = f.add("Threshold")
        f.setNumber(t_w, "InField", d_w)
        f.setNumber(t_w, "SizeMin", sizes.wedge)
        f.setNumber(t_w, "SizeMax", sizes.far)
        f.setNumber(t_w, "DistMin", 2.0 * max(ys, ye))
        f.setNumber(t_w, "DistMax", 2.0 * max(ys, ye) + 40.0 * sizes.cell)
        fields.append(t_w)
    m = f.add("Min")
    f.setNumbers(m, "FieldsList", fields)
    f.setAsBackgroundMesh(m)
    gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
    gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
    gmsh.option.setNumber("Mesh.Algorithm", 6)


def centre(outline: Outline) -> float:
    """Where the channel is centred along the wall: the cell's centroid (units of R_c)."""
    return float(outline.centroid[0])


def snapped(outline: Outline) -> Outline:
    """A spline outline with its points and cut points snapped to the mesher's grid.

    Rounded by :func:`~dolfinx_leuko.geometry.mesher.snap`; an ellipse is returned as it is.
    """
    if outline.kind != "spline":
        return outline
    return replace(outline, points=snap(outline.points), start=tuple(snap(outline.start)),
                   end=tuple(snap(outline.end)))


def channel_mesh(outline: Outline, height: float, sizes: ChannelSizes,
                 comm: MPI.Comm = MPI.COMM_WORLD, cache: Path | None = None,
                 x_centre: float | None = None) -> Meshed:
    """The distributed DOLFINx mesh of the channel with the cell; gmsh runs on rank 0.

    The channel spans ``x_centre`` − UPSTREAM to ``x_centre`` + DOWNSTREAM; by default
    ``x_centre`` is the cell's centroid, so that the channel follows a cell that travels
    (a shape translated along the wall gets the same mesh, translated, up to the grid below).
    With ``cache`` (a folder), the .msh file is kept there under a hash of the geometry and
    the sizes and read back next time. A spline outline and ``x_centre`` are first snapped to
    the mesher's grid (:func:`snapped`, 1e-8 R_c), so that shapes that differ at round-off (a
    run in serial and on several ranks) get the same mesh.
    """
    xc = float(snap(centre(outline) if x_centre is None else x_centre))
    outline = snapped(outline)
    key = channel_key(outline, height, sizes, xc)
    return to_dolfinx(lambda g: build_channel(g, outline, height, sizes, xc), comm,
                      sizes.order, TAGS, cache=cache, key=f"channel-{key}")
