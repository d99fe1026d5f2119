"""Cell shapes above the wall y = 0, as closed curves, in units of the cell radius R_c.

A shape gives the part of the cell outline that the exterior flow sees: the arc from the
trailing to the leading cut point, where the gap to the wall has grown to ``h_cut``. Below
that the contact wedges are cut and closed by short segments normal to the wall (the paper
smoothed the corners too); :mod:`dolfinx_leuko.geometry.channel` builds the mesh.

Each shape returns a :class:`Outline`: either exact arcs (``arcs``: circle or ellipse pieces
that gmsh represents exactly, so order-2 cells lie on the true curve) or a closed spline
through points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


class ShapeError(ValueError):
    """A shape that cannot be built from its parameters."""


@dataclass
class Outline:
    """The wetted outline of the cell, from the trailing cut point over the top to the leading.

    Attributes:
        start, end: the trailing (upstream, smaller x) and leading cut points, y = h_cut
            (for a free cell, ``closed``, both are its leftmost point).
        kind: ``"ellipse"`` (exact arc of an axis-aligned ellipse, a circle if a == b) or
            ``"spline"``.
        center, a, b: the ellipse (kind ``"ellipse"``).
        points: (n, 2) points from start to end (kind ``"spline"``).
        area: the area enclosed by the full (uncut) cell outline and the wall.
        centroid: the centroid of that area.
    """

    start: tuple[float, float]
    end: tuple[float, float]
    kind: str
    center: tuple[float, float] = (0.0, 0.0)
    a: float = 1.0
    b: float = 1.0
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    area: float = 0.0
    centroid: tuple[float, float] = (0.0, 0.0)
    closed: bool = False

    @property
    def height(self) -> float:
        """H_c: the top of the cell above the wall."""
        if self.kind == "ellipse":
            return self.center[1] + self.b
        return float(self.points[:, 1].max())

    @property
    def width(self) -> float:
        """W_c: the projection length of the cell on the wall."""
        if self.kind == "ellipse":
            if self.center[1] >= 0.0 or self.closed:
                return 2.0 * self.a
            return abs(self.end[0] - self.start[0])
        return float(np.ptp(self.points[:, 0]))

    def sample(self, n: int = 400) -> np.ndarray:
        """Points along the wetted outline, from start to end."""
        if self.kind != "ellipse":
            return self.points
        t0, t1 = self.angles()
        t = np.linspace(t0, t1, n)
        cx, cy = self.center
        return np.column_stack([cx + self.a * np.cos(t), cy + self.b * np.sin(t)])

    def angles(self) -> tuple[float, float]:
        """(t_s, t_e), t_s > t_e: the angles of the trailing and leading cut points.

        On the ellipse x = c + (a cos t, b sin t); a closed outline gives (π, −π).
        """
        if self.closed:
            return math.pi, -math.pi
        cx, cy = self.center
        ts = math.atan2((self.start[1] - cy) / self.b, (self.start[0] - cx) / self.a)
        te = math.atan2((self.end[1] - cy) / self.b, (self.end[0] - cx) / self.a)
        if ts < 0:
            ts += 2 * math.pi
        return ts, te


def _ellipse_on_wall(a: float, b: float, cy: float, h_cut: float, cx: float = 0.0,
                     cut_by_wall: bool = False) -> Outline:
    """An axis-aligned ellipse with centre (cx, cy), cut by the wall and at height h_cut.

    ``cut_by_wall``: the ellipse may reach below y = 0 (a cap, flattened by the wall).
    """
    if cy - b < -1e-12 and not cut_by_wall:
        raise ShapeError(f"the cell's centre height {cy:g} R_c is below its half height {b:g}: "
                         "it would cross the wall y = 0")
    if cy - b >= h_cut:  # a free cell: a hole in the channel, no wedges
        area = math.pi * a * b
        return Outline(start=(cx - a, cy), end=(cx - a, cy), kind="ellipse", center=(cx, cy),
                       a=a, b=b, area=area, centroid=(cx, cy), closed=True)
    # cut points where y = h_cut
    s = math.sqrt(max(0.0, 1.0 - ((h_cut - cy) / b) ** 2))
    start = (cx - a * s, h_cut)
    end = (cx + a * s, h_cut)
    # area above the wall of the ellipse (segment above y = 0) and its centroid height
    area, ybar = _ellipse_segment(a, b, cy)
    return Outline(start=start, end=end, kind="ellipse", center=(cx, cy), a=a, b=b,
                   area=area, centroid=(cx, ybar))


def _ellipse_segment(a: float, b: float, cy: float) -> tuple[float, float]:
    """Area and centroid height of the part y > 0 of the ellipse centred at (0, cy)."""
    # map to the unit circle: y = cy + b Y, x = a X; part Y > -cy/b
    c = max(-1.0, min(1.0, -cy / b))
    # unit-circle segment Y > c: area = acos(c) - c sqrt(1 - c²), first moment = (2/3)(1-c²)^1.5
    seg = math.acos(c) - c * math.sqrt(1.0 - c * c)
    mom = (2.0 / 3.0) * (1.0 - c * c) ** 1.5
    area = a * b * seg
    ybar = cy + b * mom / seg
    return area, ybar


def cap(contact_length: float, h_cut: float, radius: float = 1.0) -> Outline:
    """Circle of radius R cut flat by the wall over the contact length L_c (lengths in R_c)."""
    if not 0.0 <= contact_length < 2.0 * radius:
        raise ShapeError(f"shape.contact_length = {contact_length:g} R_c must be in [0, 2R)")
    cy = math.sqrt(radius**2 - (0.5 * contact_length) ** 2)
    return _ellipse_on_wall(radius, radius, cy, h_cut, cut_by_wall=True)


def circle(h_cut: float, radius: float = 1.0, center_height: float | None = None) -> Outline:
    """Circle resting on the wall (or with its centre at ``center_height``)."""
    cy = radius if center_height is None else center_height
    return _ellipse_on_wall(radius, radius, cy, h_cut)


def ellipse(aspect: float, h_cut: float, area: float = math.pi) -> Outline:
    """Ellipse resting on the wall with H_c/W_c = ``aspect`` and enclosed area ``area``.

    H_c = 2b, W_c = 2a, b/a = aspect, π a b = area (Fig 7's family at fixed area).
    """
    if not 0.05 <= aspect <= 2.0:
        raise ShapeError(f"shape.aspect = {aspect:g} is outside the validated range [0.05, 2]")
    a = math.sqrt(area / (math.pi * aspect))
    b = aspect * a
    return _ellipse_on_wall(a, b, b, h_cut)


def from_points(xy: np.ndarray, h_cut: float) -> Outline:
    """A closed outline given by points (any orientation), cut where y < h_cut.

    The part of the outline above h_cut must be one connected arc; it is ordered from the
    trailing (upstream) cut point over the top to the leading cut point.
    """
    xy = np.asarray(xy, dtype=float)
    if xy.ndim != 2 or xy.shape[1] != 2 or len(xy) < 8:
        raise ShapeError("a points shape needs at least 8 points (x, y)")
    if np.allclose(xy[0], xy[-1]):
        xy = xy[:-1]
    x, y = xy[:, 0], xy[:, 1]
    if y.min() < -1e-9:
        raise ShapeError(f"the outline crosses the wall: its lowest point is y = {y.min():g} R_c")
    if _self_intersects(xy):
        raise ShapeError("the outline intersects itself")
    signed = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    if signed < 0:  # make it counter-clockwise
        xy = xy[::-1]
        x, y = xy[:, 0], xy[:, 1]
    area_full = abs(signed)
    cx = np.sum((x + np.roll(x, -1)) * (x * np.roll(y, -1) - np.roll(x, -1) * y)) / (6 * area_full)
    cyc = np.sum((y + np.roll(y, -1)) * (x * np.roll(y, -1) - np.roll(x, -1) * y)) / (6 * area_full)
    above = y >= h_cut
    if above.all() or not above.any():
        raise ShapeError(f"the outline does not cross y = h_cut = {h_cut:g}")
    # rotate so that index 0 is the first point above after a run below
    n = len(xy)
    starts = [i for i in range(n) if above[i] and not above[i - 1]]
    if len(starts) != 1:
        raise ShapeError("the outline crosses y = h_cut more than twice: wetted part not connected")
    i0 = starts[0]
    idx = [(i0 + k) % n for k in range(n)]
    arc = [k for k in idx]
    m = next(k for k, i in enumerate(arc) if not above[i])
    arc = arc[:m]

    def cut(i_below, i_above):
        p, q = xy[i_below], xy[i_above]
        t = (h_cut - p[1]) / (q[1] - p[1])
        return p + t * (q - p)

    first = cut((i0 - 1) % n, i0)
    last = cut((arc[-1] + 1) % n, arc[-1])
    pts = np.vstack([first, xy[arc], last])
    # counter-clockwise outline: the wetted arc above the wall runs from the leading side
    # (larger x) over the top to the trailing side; reverse to go trailing -> leading.
    if pts[0, 0] > pts[-1, 0]:
        pts = pts[::-1]
    return Outline(start=tuple(pts[0]), end=tuple(pts[-1]), kind="spline", points=pts,
                   area=area_full, centroid=(float(cx), float(cyc)))


def _self_intersects(xy: np.ndarray, block: int = 512) -> bool:
    """Whether a closed polygon has two non-adjacent edges that cross.

    Edges i (p_i → q_i) and j cross when each separates the other's ends: the orientation
    o(i, j) = sign((q_i − p_i) × (p_j − p_i)) and its analogue for q_j differ in sign, and so do
    o(j, i) and its analogue. All pairs j ≥ i + 2 (not the first with the last edge) are
    tested at once, ``block`` rows of edges at a time. First a sufficient test: if every edge
    turns the same way about the vertices' mean c (each in (0, π)) and they wind once about it,
    the polygon is star-shaped about c, its edges lie in disjoint sectors, and none cross.
    """
    p, q = xy, np.roll(xy, -1, axis=0)
    n = len(xy)
    r = p - p.mean(axis=0)
    r1 = np.roll(r, -1, axis=0)
    turn = r[:, 0] * r1[:, 1] - r[:, 1] * r1[:, 0]
    if np.all(turn > 0) or np.all(turn < 0):
        winding = np.arctan2(turn, (r * r1).sum(axis=1)).sum() / (2 * np.pi)
        if abs(abs(winding) - 1.0) < 1e-9:
            return False
    e = q - p

    def orient(rows: slice, pts: np.ndarray) -> np.ndarray:
        """sign((q_i − p_i) × (x_j − p_i)) for the edges i in ``rows`` and the points x_j."""
        a, d = p[rows, None, :], e[rows, None, :]
        return np.sign(d[..., 0] * (pts[None, :, 1] - a[..., 1])
                       - d[..., 1] * (pts[None, :, 0] - a[..., 0]))

    o_p, o_q = np.empty((n, n)), np.empty((n, n))  # o_p[i, j] = o(edge i, p_j)
    for start in range(0, n, block):
        rows = slice(start, min(n, start + block))
        o_p[rows], o_q[rows] = orient(rows, p), orient(rows, q)
    cross = (o_p * o_q < 0) & (o_p.T * o_q.T < 0)
    pairs = np.triu(np.ones((n, n), dtype=bool), k=2)
    if n > 1:
        pairs[0, n - 1] = False  # the first and the last edge share p_0
    return bool(np.any(cross & pairs))


def nearest_segments(points: np.ndarray, a: np.ndarray, ab: np.ndarray,
                     block: int = 256) -> tuple[np.ndarray, np.ndarray]:
    """(j, t) of each point: its nearest segment a_j + t ab_j, 0 ≤ t ≤ 1, of a polyline.

    The distances to every segment are computed ``block`` points at a time; on a tie the
    first segment is taken.
    """
    L2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    j = np.empty(len(points), dtype=np.int64)
    t = np.empty(len(points))
    for k in range(0, len(points), block):
        q = np.asarray(points[k:k + block])[:, None, :]  # (m, 1, 2)
        tk = np.clip(np.einsum("mij,ij->mi", q - a, ab) / L2, 0.0, 1.0)  # (m, n)
        d = np.linalg.norm(a + tk[:, :, None] * ab - q, axis=2)
        j[k:k + block] = np.argmin(d, axis=1)
        t[k:k + block] = tk[np.arange(len(q)), j[k:k + block]]
    return j, t
