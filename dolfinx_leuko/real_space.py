"""A space of global constants ("real" space) on the mesh's own communicator.

scifem 0.6's real space builds its index map on MPI_COMM_WORLD whatever the mesh's
communicator, which breaks meshes on sub-communicators (studies run scenes on groups of
ranks) with MPI_ERR_ARG at matrix creation. This builds the same space — one global dof
(block), owned by rank 0 of the mesh's communicator and ghosted on the others, every cell
pointing to it — with DOLFINx's own constructors.
"""

from __future__ import annotations

import math

import basix.ufl
import dolfinx
import numpy as np
from dolfinx import cpp as _cpp
from dolfinx import fem


def real_functionspace(mesh: dolfinx.mesh.Mesh, value_shape: tuple[int, ...] = ()
                       ) -> fem.FunctionSpace:
    """The real space of ``value_shape`` on ``mesh`` (its dofs are global constants)."""
    comm = mesh.comm
    el = basix.ufl.element("DG", mesh.basix_cell(), 0, shape=value_shape,
                           dtype=mesh.geometry.x.dtype)
    V0 = fem.functionspace(mesh, el)
    bs = int(math.prod(value_shape)) if value_shape else 1
    if comm.rank == 0:
        imap = _cpp.common.IndexMap(comm, 1, np.zeros(0, dtype=np.int64),
                                    np.zeros(0, dtype=np.int32))
    else:
        imap = _cpp.common.IndexMap(comm, 0, np.zeros(1, dtype=np.int64),
                                    np.zeros(1, dtype=np.int32))
    tdim = mesh.topology.dim
    cmap = mesh.topology.index_map(tdim)
    ncells = cmap.size_local + cmap.num_ghosts
    dofs = np.zeros(ncells, dtype=np.int32)
    offsets = np.arange(ncells + 1, dtype=np.int32)
    adj = _cpp.graph.AdjacencyList_int32(dofs, offsets)
    dofmap = _cpp.fem.DofMap(V0.dofmap.dof_layout, imap, bs, adj, bs)
    cppV = _cpp.fem.FunctionSpace_float64(mesh._cpp_object, V0.element._cpp_object
                                          if hasattr(V0.element, "_cpp_object")
                                          else V0.element, dofmap, list(value_shape))
    return fem.FunctionSpace(mesh, el, cppV)
