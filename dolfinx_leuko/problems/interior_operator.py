"""The interior Stokes flow condensed onto the membrane: its Dirichlet-to-Neumann operator D.

The cytoplasm (viscosity μ_c, Re ~ 1e-8: Stokes, docs/model.md §4) fills the cell. For a
membrane velocity v_b at the boundary velocity dofs, the interior Stokes problem

    −div σ = 0,  div u = 0 in Ω,    u = v_b on Γ,    σ = 2μ_c ε(u) − p I,

gives the nodal forces that the membrane exerts on the cytoplasm, f = D v_b (the reactions of
the symmetric viscous form, which are the true traction σn; the cytoplasm acts on the membrane
with −D v_b). D is the Schur complement of the Taylor–Hood P2/P1 system onto the boundary
velocity dofs:

    D = K_bb − K_br K_rr⁻¹ K_rb.

The constant pressure is the shell's area multiplier, so here the pressure has zero mean and
a real multiplier r relaxes the constant mode of div u = 0 (a velocity with net flux, which
the area-conserving shell does not produce beyond round-off, meets a uniform dilatation
instead of a singular system). D is symmetric, positive semi-definite, and annihilates the
rigid motions exactly: the interior force has zero resultant.

The interior is small (a few thousand dofs) and lives on rank 0 (``MPI.COMM_SELF``): gmsh
meshes it there from the shell's outline, boundary vertices at known material points σ (the
edge midpoints take the mean σ of their ends), straight edges (order 1). Between remeshings
it follows the membrane by ALE: the boundary vertices move with their material points, the
interior vertices by the harmonic extension of that motion; a new mesh is made when a
triangle's quality 4√3 A/Σℓ² falls below ``min_quality``. Nondimensional: lengths R_c,
μ_c = 1 (forces per width μ_c × velocity).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mpi4py import MPI

import basix.ufl
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
import ufl
from dolfinx import fem
from dolfinx import mesh as dmesh

from dolfinx_leuko.geometry.mesher import snap


def triangle_quality(x: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """4√3 A / (ℓ₁² + ℓ₂² + ℓ₃²) per triangle: 1 for equilateral, ≤ 0 when inverted."""
    a, b, c = x[cells[:, 0]], x[cells[:, 1]], x[cells[:, 2]]
    area = 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1])
                  - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    l2 = ((b - a) ** 2).sum(1) + ((c - b) ** 2).sum(1) + ((a - c) ** 2).sum(1)
    return 4.0 * math.sqrt(3.0) * area / l2


def harmonic_extension(x: np.ndarray, cells: np.ndarray, boundary: np.ndarray,
                       displacement: np.ndarray) -> np.ndarray:
    """Vertex displacements: the P1 harmonic extension of the boundary displacement.

    The cotangent (P1 finite-element) Laplacian on the current triangles, Dirichlet data on the
    vertices ``boundary``.
    """
    n = len(x)
    rows, cols, vals = [], [], []
    for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        # the angle at vertex k faces the edge (i, j)
        e1 = x[cells[:, i]] - x[cells[:, k]]
        e2 = x[cells[:, j]] - x[cells[:, k]]
        cot = (e1 * e2).sum(1) / np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
        w = 0.5 * cot
        for a, b in ((i, j), (j, i)):
            rows.append(cells[:, a])
            cols.append(cells[:, b])
            vals.append(-w)
        for a in (i, j):
            rows.append(cells[:, a])
            cols.append(cells[:, a])
            vals.append(w)
    L = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(n, n))
    free = np.setdiff1d(np.arange(n), boundary)
    out = np.zeros((n, 2))
    out[boundary] = displacement
    if len(free):
        rhs = -L[free][:, boundary] @ displacement
        out[free] = spla.splu(L[free][:, free].tocsc()).solve(np.asarray(rhs))
    return out


def _solve_many(A: sp.csr_matrix, B: np.ndarray) -> np.ndarray:
    """X = A⁻¹ B for a dense block of right-hand sides (MUMPS on this rank alone).

    MUMPS solves the block at once (BLAS 3): for the few hundred columns of K_rb it is
    several times faster than SuperLU column by column.
    """
    from petsc4py import PETSc

    from dolfinx_leuko.solvers import direct_solver

    A = A.tocsr()
    M = PETSc.Mat().createAIJ(A.shape, csr=(A.indptr.astype(PETSc.IntType),
                                            A.indices.astype(PETSc.IntType), A.data),
                              comm=MPI.COMM_SELF)
    ksp = direct_solver(MPI.COMM_SELF, "interior_")
    rhs = PETSc.Mat().createDense(B.shape, array=np.asfortranarray(B), comm=MPI.COMM_SELF)
    X = PETSc.Mat().createDense(B.shape, comm=MPI.COMM_SELF)
    try:
        M.assemble()
        ksp.setOperators(M)
        ksp.setUp()
        pc = ksp.getPC()
        F = pc.getFactorMatrix()
        if pc.getFailedReason():
            raise RuntimeError(f"interior operator: the LU factorisation failed "
                               f"({pc.getFailedReason()})")
        X.setUp()
        F.matSolve(rhs, X)
        return X.getDenseArray().copy()
    finally:
        for obj in (M, ksp, rhs, X):
            obj.destroy()


def _scipy(form) -> sp.csr_matrix:
    """A bilinear form on a COMM_SELF mesh as a SciPy CSR matrix (unrolled blocks)."""
    import dolfinx.fem.petsc as fem_petsc

    M = fem_petsc.assemble_matrix(form)
    M.assemble()
    indptr, indices, data = M.getValuesCSR()
    out = sp.csr_matrix((data, indices, indptr), shape=M.getSize())
    M.destroy()
    return out


@dataclass
class Condensed:
    """D on the boundary velocity dofs (2 per node, x then y) and the nodes' σ."""

    sigma: np.ndarray      # (n_b,) material point of each boundary velocity node
    matrix: np.ndarray     # (2 n_b, 2 n_b)


class InteriorOperator:
    """The cytoplasm's Dirichlet-to-Neumann operator on the moving membrane (rank 0)."""

    def __init__(self, size: float = 0.15, min_quality: float = 0.25, fine: float | None = None):
        self.size = size
        self.fine = size if fine is None else fine  # boundary spacing where the shell is fine
        self.min_quality = min_quality
        self.msh = None
        self.remeshes = 0
        self.quality = 1.0

    # -- mesh ------------------------------------------------------------------------------
    def build(self, sigma: np.ndarray, points: np.ndarray) -> None:
        """Mesh the interior of the closed polygon ``points`` (counter-clockwise).

        Its vertices are the material points ``sigma``; rank 0 only (gmsh runs here).
        """
        import gmsh

        exact = np.asarray(points, dtype=float)
        pts = snap(exact)  # gmsh's input; the boundary vertices are set to ``exact`` after
        # interruptible=False: gmsh would reset SIGINT to its default (see interrupt.py)
        gmsh.initialize(["-noenv"], readConfigFiles=False, interruptible=False)
        try:
            gmsh.option.setNumber("General.Terminal", 0)
            gmsh.option.setNumber("General.NumThreads", 1)
            gmsh.model.add("interior")
            geo = gmsh.model.geo
            gap = np.hypot(*(np.roll(pts, -1, axis=0) - pts).T)
            lc = np.minimum(self.size, np.maximum(gap, np.roll(gap, 1)))
            tags = [geo.addPoint(x, y, 0.0, h) for (x, y), h in zip(pts, lc)]
            lines = [geo.addLine(tags[k], tags[(k + 1) % len(tags)]) for k in range(len(tags))]
            geo.addPlaneSurface([geo.addCurveLoop(lines)])
            geo.synchronize()
            for line in lines:  # the boundary vertices are exactly the given points
                gmsh.model.mesh.setTransfiniteCurve(line, 2)
            gmsh.option.setNumber("Mesh.MeshSizeMax", self.size)
            gmsh.option.setNumber("Mesh.Algorithm", 6)
            gmsh.model.mesh.generate(2)
            tags_n, coords, _ = gmsh.model.mesh.getNodes()
            _, elem_nodes = gmsh.model.mesh.getElementsByType(2)
            point_nodes = [int(gmsh.model.mesh.getNodes(0, t)[0][0]) for t in tags]
        finally:
            gmsh.finalize()
        x = coords.reshape(-1, 3)[:, :2]
        pos = {int(t): k for k, t in enumerate(tags_n)}
        cells = np.array([pos[int(t)] for t in elem_nodes], dtype=np.int64).reshape(-1, 3)
        node_sigma = np.full(len(x), np.nan)
        for k, t in enumerate(point_nodes):
            node_sigma[pos[t]] = sigma[k]
            x[pos[t]] = exact[k]
        self.remeshes += 1
        self.from_arrays(x, cells, node_sigma)

    def state(self) -> dict:
        """The mesh as arrays in gmsh's numbering (current coordinates), for a checkpoint."""
        x_in = np.empty_like(self._x_in)
        x_in[self.msh.geometry.input_global_indices] = self.msh.geometry.x[:, :2]
        return {"x": x_in, "cells": self._cells_in, "sigma": self._sigma_in,
                "remeshes": self.remeshes}

    def restore(self, state: dict) -> None:
        """Rebuild the mesh of :meth:`state` (the same numbering: the same operator)."""
        self.remeshes = int(state["remeshes"])
        self.from_arrays(state["x"], state["cells"], state["sigma"])

    def from_arrays(self, x_in: np.ndarray, cells_in: np.ndarray,
                    sigma_in: np.ndarray) -> None:
        """The DOLFINx mesh (on ``MPI.COMM_SELF``), spaces and forms from vertex arrays.

        ``sigma_in`` is σ at the boundary vertices and NaN inside.
        """
        self._x_in, self._cells_in, self._sigma_in = x_in.copy(), cells_in.copy(), sigma_in
        coord = basix.ufl.element("Lagrange", "triangle", 1, shape=(2,))
        self.msh = msh = dmesh.create_mesh(MPI.COMM_SELF, cells_in, x_in, ufl.Mesh(coord))
        x = msh.geometry.x[:, :2]
        node_sigma = np.asarray(sigma_in)[msh.geometry.input_global_indices]
        self._bnodes = np.flatnonzero(~np.isnan(node_sigma))
        self._bsigma = node_sigma[self._bnodes]
        self._cells = msh.geometry.dofmap.copy()
        self.quality = float(triangle_quality(x, self._cells).min())
        # spaces and forms
        P2 = basix.ufl.element("Lagrange", "triangle", 2, shape=(2,))
        P1 = basix.ufl.element("Lagrange", "triangle", 1)
        self.V = V = fem.functionspace(msh, P2)
        self.Q = Q = fem.functionspace(msh, P1)
        u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
        q = ufl.TestFunction(Q)
        eps = lambda w: ufl.sym(ufl.grad(w))  # noqa: E731
        self._forms = (fem.form(2.0 * ufl.inner(eps(u), eps(v)) * ufl.dx),
                       fem.form(-q * ufl.div(u) * ufl.dx),
                       fem.form(q * ufl.dx))
        msh.topology.create_connectivity(1, 2)
        facets = dmesh.exterior_facet_indices(msh.topology)
        bdofs = fem.locate_dofs_topological(V, 1, facets)  # blocked (node) dofs
        # σ of each boundary velocity node: a vertex, or the mean of its edge's ends
        xd = V.tabulate_dof_coordinates()[:, :2]
        sb = np.empty(len(bdofs))
        bx = x[self._bnodes]
        for k, d in enumerate(bdofs):
            dist = ((bx - xd[d]) ** 2).sum(1)
            j = int(np.argmin(dist))
            if dist[j] < 1e-20:
                sb[k] = self._bsigma[j]
            else:
                sb[k] = self._edge_sigma(xd[d], bx)
        order = np.argsort(sb)
        self.bdofs = bdofs[order]
        self.bsigma = sb[order]

    def _edge_sigma(self, point, bx) -> float:
        """The mean σ of the two boundary vertices whose midpoint is ``point``."""
        n = len(self._bsigma)
        order = np.argsort(self._bsigma)
        s, xs = self._bsigma[order], bx[order]
        mids = 0.5 * (xs + np.roll(xs, -1, axis=0))
        k = int(np.argmin(((mids - point) ** 2).sum(1)))
        a, b = s[k], s[(k + 1) % n]
        if b < a:
            b += 2 * math.pi
        m = 0.5 * (a + b)
        return (m + math.pi) % (2 * math.pi) - math.pi

    def boundary_sigma(self) -> np.ndarray:
        """σ of the boundary vertices (sorted)."""
        return np.sort(self._bsigma)

    def move(self, positions) -> float:
        """Move the mesh and return the minimum triangle quality after the move.

        The boundary vertices go to ``positions(σ) -> (n, 2)``, the interior vertices by
        harmonic extension.
        """
        x = self.msh.geometry.x
        d_b = positions(self._bsigma) - x[self._bnodes, :2]
        d = harmonic_extension(x[:, :2], self._cells, self._bnodes, d_b)
        x[:, :2] += d
        self.quality = float(triangle_quality(x[:, :2], self._cells).min())
        return self.quality

    # -- the operator ----------------------------------------------------------------------
    def condensed(self) -> Condensed:
        """D on the current mesh (μ_c = 1)."""
        A, B, c = self._assemble()
        nv = A.shape[0]
        nq = B.shape[0]
        K = sp.bmat([[A, B.T, None], [B, None, sp.csr_matrix(c[:, None])],
                     [None, sp.csr_matrix(c[None, :]), None]], format="csr")
        b = np.column_stack([2 * self.bdofs, 2 * self.bdofs + 1]).ravel()  # (x, y) per node
        rest = np.setdiff1d(np.arange(nv + nq + 1), b)
        Kbb = K[b][:, b].toarray()
        Krb = K[rest][:, b]
        X = _solve_many(K[rest][:, rest], Krb.toarray())
        D = Kbb - (K[b][:, rest] @ X)
        self._rest, self._b, self._X = rest, b, X
        return Condensed(self.bsigma.copy(), 0.5 * (D + D.T))

    def _assemble(self):
        a, bq, cq = self._forms
        A, B = _scipy(a), _scipy(bq)
        c = fem.assemble_vector(cq).array.copy()
        c /= c.sum()
        return A, B, c

    def fields(self, boundary_velocity: np.ndarray) -> tuple[fem.Function, fem.Function]:
        """The interior velocity and pressure (zero mean) for boundary data (2 n_b).

        On the mesh of the last :meth:`condensed` call.
        """
        V, Q = self.V, self.Q
        nv = 2 * V.dofmap.index_map.size_local
        x = np.zeros(nv + Q.dofmap.index_map.size_local + 1)
        x[self._b] = boundary_velocity
        x[self._rest] = -self._X @ boundary_velocity
        u = fem.Function(V, name="velocity")
        p = fem.Function(Q, name="pressure")
        u.x.array[:] = x[:nv]
        p.x.array[:] = x[nv:-1]
        return u, p
