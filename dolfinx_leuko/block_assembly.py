"""Monolithic assembly of block forms that have no Dirichlet conditions.

``dolfinx.fem.petsc.assemble_vector_block`` packs the coefficients of every block of the
Jacobian for the lifting of Dirichlet conditions, and ``assemble_matrix_block`` builds its
index sets and makes a second pass over the blocks to insert diagonals, at every call. A system
without Dirichlet conditions (the shell: its rigid modes are fixed by multipliers) needs none of
that. :class:`BlockAssembler` makes the index sets once and assembles

    b_i = F_i(w),      A_ij = J_ij(w)

block by block into the same monolithic vector and matrix as DOLFINx does (same layout, same
values), with the coefficients of each form packed once a call.
"""

from __future__ import annotations

from petsc4py import PETSc

import dolfinx.cpp as _cpp
from dolfinx.cpp.fem import pack_coefficients, pack_constants


class BlockAssembler:
    """b ← [F_i], A ← [J_ij] for forms without Dirichlet conditions (collective)."""

    def __init__(self, residuals: list, jacobians: list[list]):
        self.residuals = [f._cpp_object for f in residuals]
        self.jacobians = [[None if a is None else a._cpp_object for a in row]
                          for row in jacobians]
        spaces = [f.function_spaces[0] for f in residuals]
        self.maps = [(V.dofmap.index_map, V.dofmap.index_map_bs) for V in spaces]
        self.index_sets = _cpp.la.petsc.create_index_sets(self.maps)

    def vector(self, b: PETSc.Vec) -> None:
        """The vector b ← F, zeroed first; ghost contributions added to their owners.

        Not yet scattered forward: the caller may add to b first.
        """
        parts = _cpp.la.petsc.get_local_vectors(b, self.maps)
        for part, L in zip(parts, self.residuals):
            part[:] = 0.0
            _cpp.fem.assemble_vector(part, L, pack_constants(L), pack_coefficients(L))
        _cpp.la.petsc.scatter_local_vectors(b, parts, self.maps)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)

    def matrix(self, A: PETSc.Mat) -> None:
        """The matrix A += J, block by block (the caller zeroes and assembles A)."""
        rows = cols = self.index_sets
        for i, row in enumerate(self.jacobians):
            for j, a in enumerate(row):
                if a is None:
                    continue
                sub = A.getLocalSubMatrix(rows[i], cols[j])
                _cpp.fem.petsc.assemble_matrix(sub, a, pack_constants(a), pack_coefficients(a),
                                               [], True)
                A.restoreLocalSubMatrix(rows[i], cols[j], sub)
