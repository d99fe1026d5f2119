"""A finite-element function's values at given points, on every rank.

As ``scifem.evaluate_function`` (a point's value from the cell that holds it; where several
ranks hold it, at a cell boundary of a discontinuous function, the largest; −inf where no
cell does), with one reduction for all points instead of one per point and component.
"""

from __future__ import annotations

from mpi4py import MPI

import dolfinx
import numpy as np


def evaluate_function(u: dolfinx.fem.Function, points: np.ndarray) -> np.ndarray:
    """The values at ``points`` (n, gdim): (n, block size), the same on every rank; collective."""
    msh = u.function_space.mesh
    u.x.scatter_forward()
    pts = np.zeros((len(points), 3))
    pts[:, :msh.geometry.dim] = np.asarray(points, dtype=np.float64).reshape(len(points), -1)
    tree = dolfinx.geometry.bb_tree(msh, msh.topology.dim)
    candidates = dolfinx.geometry.compute_collisions_points(tree, pts)
    adj = dolfinx.geometry.compute_colliding_cells(msh, candidates, pts)
    found = np.flatnonzero(adj.offsets[1:] > adj.offsets[:-1])
    bs = u.function_space.dofmap.index_map_bs
    out = np.full((len(pts), bs), -np.inf)
    if len(found):
        out[found] = u.eval(pts[found], adj.array[adj.offsets[found]]).reshape(len(found), bs)
    msh.comm.Allreduce(MPI.IN_PLACE, out, op=MPI.MAX)
    return out
