"""The channel mesh moved with the cell's outline, for small changes of the shape.

A channel mesh (:mod:`.channel`) is made for one outline. For an outline with the same points
moved a little (the t0 fixed point's later iterations), the mesh is moved instead of made anew:

- each of its nodes on the cell keeps its place along the outline's polyline (the segment, the
  fraction along it and the offset along its normal: gmsh put the node on a spline through the
  points), and the nodes of a contact closure move along the wall with its cut point;
- a node inside the channel moves by the inverse-distance mean of those displacements d_k,
  faded out with its distance r_min to the nearest of them (zero beyond ``FADE`` R_c, so the
  inlet, outlet and top stay), and a node on the wall only along it:

      d(x) = φ(r_min / FADE) Σ_k r_k⁻³ d_k / Σ_k r_k⁻³,    φ(s) = 1 − 3s² + 2s³ (s < 1).

Every node's displacement depends only on its coordinates and on the outline (the cell's
nodes gathered on every rank), so a move is the same bit for bit in serial and on any number
of ranks. Moves are made from the mesh as it was made each time, so they do not accumulate. A
move is refused (the caller remeshes) when the outline has other points, when a point has
moved more than ``max_move``, or when a cell's area would change by more than a factor 2.
"""

from __future__ import annotations

from mpi4py import MPI

import numpy as np
from dolfinx import fem

from dolfinx_leuko.geometry.channel import CELL, CLOSURE, INLET, OUTLET, TOP, WALL
from dolfinx_leuko.geometry.shapes import nearest_segments

FADE = 2.0  # R_c: the displacement fades to zero at this distance from the cell's nodes
BLOCK = 512  # nodes at a time in the inverse-distance sums


def _on_polyline(points: np.ndarray, poly: np.ndarray) -> tuple[np.ndarray, ...]:
    """(j, t, offset) of each point: its nearest segment j of the open polyline.

    t is the fraction along it and offset the point's distance along the segment's left
    normal.
    """
    ab = np.diff(poly, axis=0)
    j, t = nearest_segments(points, poly[:-1], ab)
    foot = poly[j] + t[:, None] * ab[j]
    return j, t, np.einsum("ij,ij->i", points - foot, _normals(poly)[j])


def _normals(poly: np.ndarray) -> np.ndarray:
    """The unit left normals of the segments of a polyline."""
    ab = np.diff(poly, axis=0)
    n = np.column_stack([-ab[:, 1], ab[:, 0]])
    return n / np.linalg.norm(n, axis=1)[:, None]


def _vertex_areas(x: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Signed areas of the triangles of the cells' vertices."""
    e1 = x[cells[:, 1], :2] - x[cells[:, 0], :2]
    e2 = x[cells[:, 2], :2] - x[cells[:, 0], :2]
    return 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


class ChannelMotion:
    """Moves of one channel mesh to nearby outlines (collective)."""

    def __init__(self, meshed, points: np.ndarray, max_move: float):
        msh, ft = meshed.mesh, meshed.facet_tags
        self.mesh, self.comm = msh, msh.comm
        self.max_move = max_move
        self.points = np.array(points, dtype=float)
        self.x_ref = msh.geometry.x.copy()
        fdim = msh.topology.dim - 1
        # the geometry node of each dof of the mesh's own Lagrange space (the same element:
        # the same place in every cell)
        V = fem.functionspace(msh, ("Lagrange", msh.geometry.cmap.degree))
        node_of = np.empty(V.dofmap.index_map.size_local + V.dofmap.index_map.num_ghosts,
                           dtype=np.int64)
        node_of[V.dofmap.list] = msh.geometry.dofmap

        def nodes(tag):
            return node_of[fem.locate_dofs_topological(V, fdim, ft.find(tag))]

        # the cell's and the closures' nodes, every rank's, in one order on every rank
        local = [self.x_ref[nodes(t), :2] for t in (CELL, CLOSURE)]
        gathered = self.comm.allgather(local)
        cell, closure = (np.unique(np.vstack([g[k] for g in gathered]), axis=0)
                         for k in range(2))
        closure = closure[~(closure[:, None, :] == cell[None, :, :]).all(axis=2).any(axis=1)]
        self.seg, self.frac, self.offset = _on_polyline(cell, self.points)
        self.x_cell, self.x_closure = cell, closure
        self.left = closure[:, 0] < 0.5 * (self.points[0, 0] + self.points[-1, 0])
        self.x_moving = np.vstack([cell, closure])
        self.wall = nodes(WALL)
        self.fixed = np.unique(np.concatenate([nodes(t) for t in (INLET, OUTLET, TOP)]))
        # the nodes near enough to move
        x = self.x_ref[:, :2]
        near = np.flatnonzero(np.abs(x[:, 0] - 0.5 * (self.points[0, 0] + self.points[-1, 0]))
                              < FADE + np.ptp(self.points[:, 0]))
        self.near = near
        self.cells = msh.geometry.dofmap
        self.area_ref = _vertex_areas(self.x_ref, self.cells)

    def _boundary_displacement(self, P: np.ndarray) -> np.ndarray:
        """The displacements of the cell's and the closures' nodes for the outline P."""
        new = P[self.seg] + self.frac[:, None] * (P[self.seg + 1] - P[self.seg])
        new += self.offset[:, None] * _normals(P)[self.seg]
        d_closure = np.zeros((len(self.x_closure), 2))
        d_closure[:, 0] = np.where(self.left, P[0, 0] - self.points[0, 0],
                                   P[-1, 0] - self.points[-1, 0])
        return np.vstack([new - self.x_cell, d_closure])

    def _interior_displacement(self, d_b: np.ndarray) -> np.ndarray:
        """d(x) at the nodes near the cell (``near``), by the faded inverse-distance mean."""
        xb = self.x_moving
        out = np.zeros((len(self.near), 2))
        for k in range(0, len(self.near), BLOCK):
            x = self.x_ref[self.near[k:k + BLOCK], :2]
            r = np.sqrt(((x[:, None, :] - xb[None, :, :]) ** 2).sum(axis=2))
            nearest = r.argmin(axis=1)
            r_min = r[np.arange(len(x)), nearest]
            on = r_min == 0.0
            w = 1.0 / np.where(on[:, None], 1.0, r) ** 3
            mean = np.stack([(w * d_b[:, i]).sum(axis=1) for i in range(2)], axis=1)
            mean /= w.sum(axis=1)[:, None]
            s = np.minimum(r_min / FADE, 1.0)
            block = mean * (1.0 - 3.0 * s**2 + 2.0 * s**3)[:, None]
            block[on] = d_b[nearest[on]]
            out[k:k + BLOCK] = block
        return out

    def move(self, points: np.ndarray) -> bool:
        """Move the mesh to the outline ``points``; False (the mesh as it was made) if refused."""
        P = np.asarray(points, dtype=float)
        if P.shape != self.points.shape or np.abs(P - self.points).max() > self.max_move:
            self.reset()
            return False
        d = np.zeros_like(self.x_ref[:, :2])
        d[self.near] = self._interior_displacement(self._boundary_displacement(P))
        d[self.wall, 1] = 0.0  # along the wall
        d[self.fixed] = 0.0
        geo = self.mesh.geometry.x
        geo[:, :2] = self.x_ref[:, :2] + d
        ratio = _vertex_areas(geo, self.cells) / self.area_ref
        local = bool(ratio.size == 0 or (ratio.min() > 0.5 and ratio.max() < 2.0))
        if not self.comm.allreduce(local, op=MPI.LAND):
            self.reset()
            return False
        return True

    def reset(self) -> None:
        """The mesh as it was made."""
        self.mesh.geometry.x[:] = self.x_ref
