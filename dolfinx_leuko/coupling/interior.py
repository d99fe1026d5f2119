"""Shell ↔ interior flow, strongly coupled through the condensed interior operator.

Over a time step Δt the membrane moves from x(tⁿ) to x(tⁿ⁺¹) and the cytoplasm at its
boundary nodes takes the membrane's velocity v_b = P u̇ⁿ⁺¹, with P the Lagrange interpolation
of the shell's P2 displacement at the interior nodes' material points σ, and u̇ⁿ⁺¹ by the
variable-step BDF2 formula (:func:`bdf2_weights`) or by backward Euler,

    u̇ⁿ⁺¹ = [a₀ (uⁿ⁺¹ − uⁿ) − a₂ (uⁿ − uⁿ⁻¹)]/Δt     (BDF2; Euler: a₀ = 1, a₂ = 0).

The interior acts on the membrane with the nodal forces −D v_b
(:mod:`dolfinx_leuko.problems.interior_operator`), handed back conservatively by Pᵀ. So the
shell's u equations get the term

    (a₀/Δt) Pᵀ D P (uⁿ⁺¹ − ūⁿ),   ūⁿ = uⁿ + (a₂/a₀)(uⁿ − uⁿ⁻¹),

a constant matrix within the step, added to the residual and to the Jacobian of the shell's
Newton solve: one monolithic Newton solve per step, no fixed-point iteration between the
shell and the cytoplasm (a Dirichlet–Neumann iteration diverges for μ_c/(stiffness Δt) ≫ 1).
D is computed on the interior mesh at tⁿ and reused while the membrane moves less than a
tolerance. Nondimensional: time in units of μ_c R_c³/B, so that the term has the shell's
force units.

The interior lives on rank 0; its operator is broadcast and each rank inserts its own rows.
"""

from __future__ import annotations

import math

from petsc4py import PETSc

import numpy as np

from dolfinx_leuko.gather import gather_by_sigma
from dolfinx_leuko.geometry.ring import position
from dolfinx_leuko.problems.interior_operator import InteriorOperator
from dolfinx_leuko.problems.shell import Shell

#: the largest step ratio Δt/Δtⁿ⁻¹ taken by BDF2 (zero-stable below 1 + √2); above it, Euler
BDF2_MAX_RATIO = 2.0


def bdf2_weights(dt: float, dt_prev: float) -> tuple[float, float]:
    """(a₀, a₂) of the variable-step BDF2 velocity, ω = Δt/Δtⁿ⁻¹.

        u̇ⁿ⁺¹ ≈ [a₀ (uⁿ⁺¹ − uⁿ) − a₂ (uⁿ − uⁿ⁻¹)]/Δt,  a₀ = (1 + 2ω)/(1 + ω),  a₂ = ω²/(1 + ω),

    exact for quadratics in t; (3/2, 1/2) at a constant step. Backward Euler's (1, 0) when
    ω > :data:`BDF2_MAX_RATIO`.
    """
    om = dt / dt_prev
    if not (0.0 < om <= BDF2_MAX_RATIO):
        return 1.0, 0.0
    return (1.0 + 2.0 * om) / (1.0 + om), om * om / (1.0 + om)


class RingInterpolation:
    """Lagrange interpolation of a P2 field on the ring at any σ, from its sorted dofs."""

    def __init__(self, sigma: np.ndarray, is_vertex: np.ndarray):
        self.sigma = sigma
        v = np.flatnonzero(is_vertex)
        n = len(sigma)
        # cells (v_k, m_k, v_k+1) in σ order; the ring closes over σ = ±π
        self.cells = np.column_stack([v, (v + 1) % n, np.roll(v, -1)])
        self.start = sigma[v]

    def weights(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(dof indices (q, 3), weights (q, 3)) of the values at σ = s."""
        s = (np.asarray(s, dtype=float) + math.pi) % (2 * math.pi) - math.pi
        k = np.searchsorted(self.start, s, side="right") - 1  # −1: the closing cell
        idx = self.cells[k]
        nodes = self.sigma[idx].copy()
        nodes[nodes < nodes[:, :1] - 1e-12] += 2 * math.pi  # unwrap the closing cell
        q = np.where(s[:] < nodes[:, 0] - 1e-12, s + 2 * math.pi, s)
        w = np.ones_like(nodes)
        for j in range(3):
            for m in range(3):
                if m != j:
                    w[:, j] *= (q - nodes[:, m]) / (nodes[:, j] - nodes[:, m])
        return idx, w

    def evaluate(self, values: np.ndarray, s: np.ndarray) -> np.ndarray:
        """The field (values at the sorted dofs, (n, bs)) at σ = s."""
        idx, w = self.weights(s)
        return np.einsum("qj,qjc->qc", w, values[idx])


class ViscousCoupling:
    """The term (a₀/Δt) Pᵀ D P (u − ūⁿ) in the shell's u equations (collective)."""

    def __init__(self, shell: Shell, interior: InteriorOperator | None, tol: float = 0.0):
        self.shell = shell
        self.tol = tol  # reuse D while the boundary moved less than this (units R_c)
        self._x_D = None
        self.operator_builds = 0
        self.comm = shell.comm
        self.interior = interior if self.comm.rank == 0 else None
        self.K: PETSc.Mat | None = None
        self._z: PETSc.Vec | None = None
        self.coupled_dofs = np.zeros(0, dtype=np.int64)
        self._y: PETSc.Vec | None = None  # K z, reused (the layout of K never changes)
        self.dt = None
        self.scale = 1.0  # the coupled term is scale·K, scale = a₀/Δt
        self.a0 = 1.0
        self._pattern = None
        self._T: PETSc.Mat | None = None  # K in the Jacobian's pattern (start_jacobian)
        self._version = self._T_version = 0
        self._table()

    def _table(self) -> None:
        s, is_v, gi = self.shell.u_dof_table()
        self.sigma, self.global_index = s, gi
        self.interp = RingInterpolation(s, is_v)

    def displacement(self) -> np.ndarray:
        """U at the sorted dofs (n, 2), rank 0 (empty elsewhere)."""
        return self.shell.gather("u")[1]

    def positions(self, u: np.ndarray):
        """x(σ) = X(σ) + u(σ) as a function of σ (rank 0)."""
        return lambda s: position(s) + self.interp.evaluate(u, s)

    # -- per step ---------------------------------------------------------------------------
    def begin_step(self, dt: float, previous: tuple[np.ndarray, float] | None = None) -> dict:
        """Freeze uⁿ (and ūⁿ), move (or remesh) the interior to x(tⁿ), build Pᵀ D P.

        ``previous``: (uⁿ⁻¹ as the local array of the shell's u, Δtⁿ⁻¹) for BDF2; None:
        backward Euler. Returns what the interior did (remeshed, quality, size of D).
        """
        shell = self.shell
        self.dt = dt
        u_n = shell.w[0].x.array.copy()
        a0, a2 = (1.0, 0.0) if previous is None else bdf2_weights(dt, previous[1])
        self.a0 = a0
        info = None
        payload = None
        u = self.displacement()  # collective
        self.u_prev = u_n if a2 == 0.0 else u_n + (a2 / a0) * (u_n - previous[0])  # ūⁿ
        if self.comm.rank == 0:
            x_of = self.positions(u)
            op = self.interior
            remeshed = False
            reuse = (self._x_D is not None and op.msh is not None
                     and float(np.abs(x_of(op.boundary_sigma()) - self._x_D).max()) < self.tol)
            if reuse:
                payload = (self._cols, self._Kc)
                info = {"remeshed": False, "quality": op.quality, "reused": True,
                        "boundary_nodes": len(self._cond.sigma), "coupled_dofs": len(self._cols),
                        "remeshes": op.remeshes}
        reuse = self.comm.bcast(payload is not None, root=0)
        if reuse and self.K is not None:
            self.scale = a0 / dt  # K and its kept copy T are unchanged: only a₀/Δt is new
            return self.comm.bcast(info, root=0)
        if reuse:  # after a restore: K rebuilt from the kept block
            cols, Kc = self.comm.bcast(payload, root=0)
            self.coupled_dofs = cols  # the shell dofs P touches (global indices)
            self._build_matrix(cols, Kc)
            self.scale = a0 / dt
            return self.comm.bcast(info, root=0)
        if self.comm.rank == 0:
            if op.msh is None or op.move(x_of) < op.min_quality:
                self._remesh(u)
                remeshed = True
            cond = op.condensed()
            self._x_D = x_of(op.boundary_sigma())
            self.operator_builds += 1
            cols, Kc = self._condense(cond)
            nb, m = len(cond.sigma), len(cols) // 2
            payload = (cols, Kc)
            self._cols, self._Kc = cols, Kc
            info = {"remeshed": remeshed, "quality": op.quality, "reused": False,
                    "boundary_nodes": nb,
                    "coupled_dofs": 2 * m, "remeshes": op.remeshes}
        cols, Kc = self.comm.bcast(payload, root=0)
        self.coupled_dofs = cols  # the shell dofs P touches (global indices)
        self._build_matrix(cols, Kc)
        self.scale = a0 / dt
        return self.comm.bcast(info, root=0)

    @property
    def increment(self) -> PETSc.Vec:
        """The block vector that the coupled term multiplies.

        Its displacement block holds uⁿ⁺¹ − ūⁿ; it is made with the matrix at :meth:`begin_step`.
        """
        return self._z

    def _condense(self, cond) -> tuple[np.ndarray, np.ndarray]:
        """P and Pᵀ D P on the shell dofs that P touches.

        P interpolates the shell's displacement at the interior's boundary nodes; returns
        the touched dofs' global indices and the dense block.
        """
        idx, w = self.interp.weights(cond.sigma)
        used, inv = np.unique(idx.ravel(), return_inverse=True)
        inv = inv.reshape(idx.shape)
        nb, m = len(cond.sigma), len(used)
        P = np.zeros((2 * nb, 2 * m))
        for j in range(3):
            for c in range(2):
                P[2 * np.arange(nb) + c, 2 * inv[:, j] + c] += w[:, j]
        self._P, self._used, self._cond = P, used, cond
        return self.global_index[used].ravel(), P.T @ cond.matrix @ P

    def _remesh(self, u: np.ndarray) -> None:
        """A new interior mesh from the current shape.

        Boundary vertices along the membrane at the spacing min(size, max(fine, 4 h_shell)),
        h_shell the local shell element: fine where the shell is fine (the contact edges,
        where the membrane bends over ~0.1 µm and the cytoplasm's resistance to that motion
        lives at the same scale), ``size`` elsewhere.
        """
        op = self.interior
        s = self.sigma
        x = position(s) + u
        seg = np.hypot(*(np.roll(x, -1, axis=0) - x).T)
        # the local shell element: two P2 dof intervals
        h_shell = 2.0 * np.minimum(seg, np.roll(seg, 1))
        spacing = np.minimum(op.size, np.maximum(op.fine, 4.0 * h_shell))
        # place points where the integral of 1/spacing along the arc crosses integers
        density = np.concatenate([[0.0], np.cumsum(seg / spacing)])
        n = max(16, int(round(density[-1])))
        target = np.linspace(0.0, density[-1], n, endpoint=False)
        s_closed = np.concatenate([s, [s[0] + 2 * math.pi]])
        sv = np.interp(target, density, s_closed)
        sv = (sv + math.pi) % (2 * math.pi) - math.pi
        sv = np.sort(sv)
        op.build(sv, self.positions(u)(sv))

    def _build_matrix(self, cols: np.ndarray, Kc: np.ndarray) -> None:
        """Each rank's rows of the dense block PᵀDP as a PETSc AIJ matrix ``K``.

        The coupled term is ``scale`` K, scale = a₀/Δt: a new Δt changes no matrix.
        """
        import dolfinx.fem.petsc as fem_petsc

        if self._z is None:
            self._z = fem_petsc.create_vector_block(self.shell.F)
        z = self._z
        lo, hi = z.getOwnershipRange()
        n_local, n_global = z.getLocalSize(), z.getSize()
        mine = np.flatnonzero((cols >= lo) & (cols < hi))
        mine = mine[np.argsort(cols[mine])]  # this rank's rows, in increasing order
        order = np.argsort(cols)
        counts = np.zeros(n_local, dtype=PETSc.IntType)
        counts[cols[mine] - lo] = len(cols)
        indptr = np.concatenate([[0], np.cumsum(counts)]).astype(PETSc.IntType)
        indices = np.tile(cols[order], len(mine)).astype(PETSc.IntType)
        data = np.ascontiguousarray(Kc[mine][:, order]).ravel()
        self._pattern = cols.tobytes()  # compared exactly
        self._rows = cols[mine].astype(PETSc.IntType)
        self._columns = cols[order].astype(PETSc.IntType)
        self._block = data.reshape(len(mine), len(cols))
        self._version += 1  # K's values changed (D rebuilt)
        if self.K is not None:
            self.K.destroy()
        self.K = PETSc.Mat().createAIJ(((n_local, n_global), (n_local, n_global)),
                                       csr=(indptr, indices, data), comm=self.comm)
        self.K.assemble()

    def state(self) -> dict:
        """The operator kept for reuse (rank 0), for a checkpoint."""
        if self.comm.rank != 0 or self._x_D is None:
            return {}
        return {"coupling_x_D": self._x_D, "coupling_Kc": self._Kc,
                "coupling_builds": self.operator_builds}

    def restore(self, st: dict) -> None:
        """Put back :meth:`state` (the interior mesh is restored by its own state).

        Rank 0 only; :meth:`drop_matrix` (on every rank) makes the next step build K anew.
        """
        if self.comm.rank == 0 and "coupling_x_D" in st:
            self._x_D, self._Kc = st["coupling_x_D"], st["coupling_Kc"]
            self.operator_builds = int(st["coupling_builds"])
            # the columns in this partition's numbering (the checkpoint's may be another's)
            self._cols = self._condense(self.interior.condensed())[0]

    def drop_matrix(self) -> None:
        """Free K (collective): the next :meth:`begin_step` builds it from the kept block."""
        if self.K is not None:
            self.K.destroy()
            self.K = None

    # -- the hooks of newton_block ----------------------------------------------------------
    def add_residual(self, b: PETSc.Vec) -> None:
        """B += (a₀/Δt) K (u − ūⁿ)."""
        z = self._z
        arr = z.getArray()
        arr[:] = 0.0
        n = 2 * self.shell.spaces[0].dofmap.index_map.size_local
        arr[:n] = self.shell.w[0].x.array[:n] - self.u_prev[:n]
        if self._y is None:
            self._y = self.K.createVecLeft()
        self.K.mult(z, self._y)
        b.axpy(self.scale, self._y)

    @property
    def pattern(self) -> bytes:
        """What fixes the pattern of K: its coupled dofs (a new pattern only at a remesh)."""
        return self._pattern

    def start_jacobian(self, A: PETSc.Mat) -> bool:
        """A ← (a₀/Δt) K, zero elsewhere, if A holds K's pattern; False (A untouched) if not.

        A holds it once :meth:`add_jacobian` has been called on it; the forms' terms are then
        added to A. Copies a kept matrix, refreshed when D is rebuilt, and scales it.
        """
        T = self._T
        if T is None:
            return False
        if self._T_version != self._version:
            T.zeroEntries()
            T.setValues(self._rows, self._columns, self._block,
                        addv=PETSc.InsertMode.ADD_VALUES)
            T.assemble()
            self._T_version = self._version
        T.copy(A, structure=PETSc.Mat.Structure.SAME_NONZERO_PATTERN)
        A.scale(self.scale)
        return True

    def add_jacobian(self, A: PETSc.Mat) -> None:
        """A += (a₀/Δt) K, A taking the union of the patterns.

        K is kept in that pattern for :meth:`start_jacobian`.
        """
        A.axpy(self.scale, self.K, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
        if self._T is not None:
            self._T.destroy()
        self._T = A.duplicate(copy=False)
        self._T_version = -1  # filled at the first start_jacobian

    # -- what the interior does -------------------------------------------------------------
    def boundary_velocity(self) -> np.ndarray | None:
        """v_b = P u̇ⁿ⁺¹ = (a₀/Δt) P (u − ūⁿ) at the interior's boundary nodes (rank 0)."""
        shell = self.shell
        V = shell.spaces[0]
        n = V.dofmap.index_map.size_local
        d = (shell.w[0].x.array[: 2 * n] - self.u_prev[: 2 * n]).reshape(n, 2)
        _, du = gather_by_sigma(self.comm, shell.sigma(V)[:n], d, root=0)
        if self.comm.rank != 0:
            return None
        return self.a0 * (self._P @ du[self._used].ravel()) / self.dt

    def destroy(self) -> None:
        """Free the PETSc objects."""
        for obj in (self.K, self._z, self._y, self._T):
            if obj is not None:
                obj.destroy()
        self.K = self._z = self._y = self._T = None
