"""Solver plumbing: PETSc linear solvers with checked converged reasons, and a Newton loop.

Every solve checks PETSc's converged reason; a failure raises :class:`SolverError` carrying
the context (scene, step), the residual history and PETSc's reason, so that a caller can cut
its step or report it — it is never silently accepted.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

from mpi4py import MPI
from petsc4py import PETSc

import dolfinx.fem.petsc as fem_petsc
import numpy as np
from dolfinx import fem

from dolfinx_leuko.block_assembly import BlockAssembler


def _orthogonalise_reproducibly() -> None:
    """GMRES's Gram–Schmidt (VecMDot, VecMAXPY) by PETSc's own loops, not by BLAS gemv.

    With gemv (OpenBLAS) two processes solving one system with the same matrix, factor and
    right-hand side got solutions that differ at round-off (presumably the order of its sums
    follows where the vectors lie in memory), and the t0 fixed point, which remeshes the channel at
    every iteration, made different t0 states of that (docs/model.md §7.1). Set before the
    first vector is made (this module is imported by every solver); a user's own
    ``-vec_mdot_use_gemv`` or ``-vec_maxpy_use_gemv`` wins.
    """
    opts = PETSc.Options()
    for name in ("vec_mdot_use_gemv", "vec_maxpy_use_gemv"):
        if not opts.hasName(name):
            opts[name] = 0
        opts.getBool(name)  # read once: no "unused option" warning from a process without GMRES


_orthogonalise_reproducibly()

_KSP_REASONS = {v: k for k, v in PETSc.KSP.ConvergedReason.__dict__.items()
                if isinstance(v, int)}


class SolverError(RuntimeError):
    """A linear or nonlinear solve that did not converge."""

    def __init__(self, message: str, history: list[float] | None = None,
                 reason: str = "", context: str = ""):
        self.history = list(history or [])
        self.reason = reason
        self.context = context
        hist = ", ".join(f"{r:.3e}" for r in self.history)
        super().__init__(f"{context + ': ' if context else ''}{message}"
                         f"{' (' + reason + ')' if reason else ''}"
                         f"{'; residual history [' + hist + ']' if hist else ''}")


def ksp_reason(ksp: PETSc.KSP) -> str:
    """PETSc's converged reason as a name."""
    return _KSP_REASONS.get(ksp.getConvergedReason(), str(ksp.getConvergedReason()))


def direct_solver(comm: MPI.Comm, prefix: str, solver: str = "mumps",
                  krylov: str = "preonly", rtol: float = 1e-12,
                  mumps_icntl: dict[int, int] | None = None) -> PETSc.KSP:
    """A KSP with an LU factorisation (MUMPS by default) as its preconditioner.

    ``krylov = "gmres"`` makes the factor a preconditioner for another operator (e.g. the
    Stokes factor for the Navier–Stokes Jacobian at small Re); then ``reuse`` the factor.
    ``mumps_icntl`` sets MUMPS controls (e.g. {7: 6}: the QAMD ordering, for matrices with
    the dense rows of multipliers) unless the user's PETSc options already do.
    """
    opts = PETSc.Options()
    for k, v in (mumps_icntl or {}).items():
        if not opts.hasName(f"{prefix}mat_mumps_icntl_{k}"):
            opts[f"{prefix}mat_mumps_icntl_{k}"] = v
    ksp = PETSc.KSP().create(comm)
    ksp.setOptionsPrefix(prefix)
    ksp.setType(krylov)
    pc = ksp.getPC()
    pc.setType("lu")
    pc.setFactorSolverType(solver)
    if krylov != "preonly":
        ksp.setTolerances(rtol=rtol, atol=1e-14, max_it=200)
        ksp.setGMRESRestart(200) if krylov == "gmres" else None
    ksp.setFromOptions()
    return ksp


def solve_linear(ksp: PETSc.KSP, b: PETSc.Vec, x: PETSc.Vec, context: str = "") -> int:
    """Solve and check the converged reason; returns the iteration count."""
    ksp.solve(b, x)
    r = ksp.getConvergedReason()
    if r <= 0:
        raise SolverError("linear solve failed", reason=ksp_reason(ksp), context=context)
    x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
    return ksp.getIterationNumber()


@dataclass
class NewtonResult:
    """What a Newton solve did: residual norms (the first is the initial residual)."""

    iterations: int
    history: list[float] = field(default_factory=list)
    linear_iterations: list[int] = field(default_factory=list)
    assembly_s: float = 0.0
    solve_s: float = 0.0


def _residual(assemble_residual: Callable, b: PETSc.Vec, res: NewtonResult, it: int,
              on_iterate: Callable | None) -> float:
    """‖F‖ at iterate ``it``: assembled into ``b``, timed and recorded in ``res``."""
    t0 = time.perf_counter()
    assemble_residual()
    norm = b.norm()
    res.assembly_s += time.perf_counter() - t0
    res.history.append(norm)
    if on_iterate is not None:
        on_iterate(it, norm)
    return norm


def _newton_loop(assemble_residual: Callable, assemble_jacobian: Callable, update: Callable,
                 b: PETSc.Vec, dx: PETSc.Vec, ksp: PETSc.KSP, rtol: float, atol: float,
                 stol: float, max_it: int, max_step: float | None, context: str,
                 on_iterate: Callable | None = None,
                 stall_atol: float | None = None,
                 linear: Callable | None = None) -> NewtonResult:
    """The Newton iteration shared by :func:`newton` and :func:`newton_block`.

    ``assemble_residual()`` fills ``b`` with F(u) (boundary rows set), ``assemble_jacobian()``
    the matrix of ``ksp``, ``update(dx)`` adds the step to the unknowns and returns ‖x‖∞.
    Converged when ‖F‖ ≤ max(atol, rtol ‖F₀‖), or when the step is below round-off,
    ‖δ‖∞ ≤ stol max(1, ‖x‖∞), while ‖F‖ has stopped falling (the round-off floor of a stiff
    problem, e.g. a nearly inextensible ring). ``max_step`` caps ‖δ‖∞ (a damped step).
    ``stall_atol``: also converged when ‖F‖ < stall_atol has not halved over three
    iterations (the round-off floor of a stiff problem, which scales with its stiffness).
    ``linear(b, dx, context)``: the linear solve (default: ``ksp``, checked).
    """
    if linear is None:
        def linear(rhs, x, context):
            return solve_linear(ksp, rhs, x, context=context)
    res = NewtonResult(0)
    for it in range(max_it + 1):
        norm = _residual(assemble_residual, b, res, it, on_iterate)
        if norm != norm:  # NaN
            raise SolverError("Newton residual is NaN", res.history, context=context)
        if norm <= max(atol, rtol * res.history[0]):
            res.iterations = it
            return res
        if (stall_atol is not None and len(res.history) >= 4 and norm < stall_atol
                and min(res.history[-3:]) > 0.5 * res.history[-4]):
            res.iterations = it
            return res
        if it == max_it:
            break
        t0 = time.perf_counter()
        assemble_jacobian()
        b.scale(-1.0)
        t1 = time.perf_counter()
        res.assembly_s += t1 - t0
        res.linear_iterations.append(linear(b, dx, f"{context} Newton step {it + 1}"))
        res.solve_s += time.perf_counter() - t1
        m = dx.norm(PETSc.NormType.INFINITY)
        if max_step is not None and m > max_step:
            dx.scale(max_step / m)
        xmax = update(dx)
        if (m <= stol * max(1.0, xmax) and len(res.history) > 2
                and norm > 0.1 * res.history[-2]):
            res.iterations = it + 1
            res.history.append(norm)  # not re-assembled: the floor
            return res
    raise SolverError(f"Newton did not converge in {max_it} iterations", res.history,
                      context=context)


def newton(residual: fem.Form, jacobian: fem.Form, u: fem.Function, bcs: list,
           ksp: PETSc.KSP, preconditioner: PETSc.Mat | None = None, rtol: float = 1e-10,
           atol: float = 1e-12, max_it: int = 25, context: str = "",
           on_iterate: Callable | None = None, stol: float = 0.0,
           chord: bool = False, chord_contraction: float = 0.1,
           nullspace: PETSc.NullSpace | None = None) -> NewtonResult:
    """Newton's method for F(u) = 0 with Dirichlet conditions ``bcs`` on ``u``.

    The residual has its Dirichlet rows set to the boundary-value mismatch (lifting).
    ``preconditioner``: a fixed matrix P whose factor the KSP reuses (e.g. Stokes), instead of
    factorising every Jacobian. Convergence as in :func:`_newton_loop`.

    ``chord`` (with ``preconditioner``, its factor already made by ``ksp``): first the chord
    (simplified Newton) iteration u ← u − P⁻¹F(u), P's factor applied, no Jacobian assembled;
    it converges at the rate ‖I − P⁻¹J‖ (about Re for the Stokes factor of Navier–Stokes).
    When an iteration reduces ‖F‖ by less than ``chord_contraction``, it is undone and Newton
    (GMRES on J, preconditioned by P's factor) goes on from the iterate before it, to the
    same tolerance; the history holds both.

    ``nullspace``: the Jacobian's null space (e.g. the constant pressures of an enclosed
    flow), attached to it for the Krylov solve.
    """
    A = None  # made when Newton needs it (not when the chord iteration converges)
    b = fem_petsc.create_vector(residual)
    du = fem_petsc.create_vector(residual)
    x = u.x.petsc_vec

    def assemble_residual():
        with b.localForm() as bl:
            bl.set(0.0)
        fem_petsc.assemble_vector(b, residual)
        fem_petsc.apply_lifting(b, [jacobian], [bcs], x0=[x], alpha=-1.0)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        fem_petsc.set_bc(b, bcs, x, -1.0)

    def assemble_jacobian():
        A.zeroEntries()
        fem_petsc.assemble_matrix(A, jacobian, bcs=bcs)
        A.assemble()

    def update(d):
        x.axpy(1.0, d)
        x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        return x.norm(PETSc.NormType.INFINITY)

    try:
        first = None
        if chord and preconditioner is not None:
            first = _chord_loop(assemble_residual, update, b, du, ksp.getPC(), rtol, atol,
                                max_it, context, chord_contraction, on_iterate)
            if first.iterations >= 0:
                return first
        A = fem_petsc.create_matrix(jacobian)
        if nullspace is not None:
            A.setNullSpace(nullspace)
        if preconditioner is not None:
            ksp.setOperators(A, preconditioner)
            ksp.getPC().setReusePreconditioner(True)
        else:
            ksp.setOperators(A)
        if first is not None:  # the tolerance of the chord's first residual
            atol = max(atol, rtol * first.history[0])
        res = _newton_loop(assemble_residual, assemble_jacobian, update, b, du, ksp, rtol,
                           atol, stol, max_it, None, context, on_iterate)
        if first is not None:  # the chord's history first
            res.history = first.history[:-1] + res.history  # its last iterate: Newton's first
            res.linear_iterations = first.linear_iterations + res.linear_iterations
            res.iterations += len(first.linear_iterations)
            res.assembly_s += first.assembly_s
            res.solve_s += first.solve_s
        return res
    finally:
        for obj in (A, b, du):
            if obj is not None:
                obj.destroy()


def _chord_loop(assemble_residual: Callable, update: Callable, b: PETSc.Vec, dx: PETSc.Vec,
                pc: PETSc.PC, rtol: float, atol: float, max_it: int, context: str,
                contraction: float, on_iterate: Callable | None) -> NewtonResult:
    """The chord iteration u ← u − P⁻¹F(u) (``pc``: P's factor) to max(atol, rtol ‖F₀‖).

    Returns the result (``iterations`` ≥ 0) when converged, or with ``iterations`` = −1 when
    an iteration reduced ‖F‖ by less than ``contraction``: that step is undone (u is the
    iterate before it, the last one in the history).
    """
    res = NewtonResult(0)
    for it in range(max_it + 1):
        norm = _residual(assemble_residual, b, res, it, on_iterate)
        if it == 0 and norm != norm:
            raise SolverError("the residual is NaN at the start", res.history,
                              context=context)
        if norm <= max(atol, rtol * res.history[0]):
            res.iterations = it
            return res
        if it > 0 and not norm <= contraction * res.history[-2]:  # too slow, or NaN
            dx.scale(-1.0)  # undo the last step: Newton goes on from the better iterate
            update(dx)
            res.history.pop()
            res.linear_iterations.pop()
            break
        t0 = time.perf_counter()
        b.scale(-1.0)
        pc.apply(b, dx)
        dx.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        res.linear_iterations.append(1)
        res.solve_s += time.perf_counter() - t0
        update(dx)
    res.iterations = -1
    return res


class BlockNewton:
    """Newton's method for a block system F_i(u_0, ..., u_m) = 0, its matrix and LU kept.

    No Dirichlet conditions; the matrix and factorisation are kept from one solve to the next.

    The blocks are assembled into one monolithic PETSc matrix (MUMPS copes with the zero
    diagonal blocks of the multipliers), created once: its pattern is the forms' plus that
    of ``extra`` (a condensed operator that is not a UFL form: ``extra.add_residual(b)``,
    ``extra.add_jacobian(A)``, ``extra.start_jacobian(A)``: A ← its matrix if A holds
    its pattern; ``extra.pattern``), made anew only when that pattern changes.

    ``reuse_factor``: the Jacobian is assembled at every iteration as before, but the LU
    factorisation of an earlier Jacobian (of this solve or of an earlier one) preconditions
    GMRES on it (right-preconditioned: the true residual is tested, to the tolerance of
    :meth:`_forcing`, no tighter than ``linear_rtol``). A
    GMRES solve that has not converged in ``reuse_its`` iterations is replaced by a direct
    solve with a fresh factorisation, and one that needed more than half of them asks for a
    fresh one at the next iteration. A fresh factorisation is applied directly, as without
    reuse. The Newton iteration and its tests are those of :func:`_newton_loop`, so the
    answer is the same to the Newton tolerance.
    """

    def __init__(self, residuals: list, jacobians: list[list], functions: list[fem.Function],
                 ksp: PETSc.KSP, reuse_factor: bool = False, reuse_its: int = 12,
                 linear_rtol: float = 1e-9, eta_max: float = 1e-3):
        from dolfinx.cpp.la.petsc import get_local_vectors

        self._local = get_local_vectors
        self.residuals, self.jacobians, self.functions = residuals, jacobians, functions
        self.assembler = BlockAssembler(residuals, jacobians)
        self.maps = [(f.function_space.dofmap.index_map, f.function_space.dofmap.index_map_bs)
                     for f in functions]
        self.comm = functions[0].function_space.mesh.comm
        self.ksp = ksp  # the direct solve (its PC holds the factorisation)
        self.A: PETSc.Mat | None = None
        self._pattern = None  # the extra operator's pattern that A holds
        self.b = fem_petsc.create_vector_block(residuals)
        self.dx = fem_petsc.create_vector_block(residuals)
        self.reuse_factor = reuse_factor
        self.linear_rtol, self.eta_max = linear_rtol, eta_max
        self.reuse_its = reuse_its
        g = self.gmres = PETSc.KSP().create(self.comm)  # used while reuse_factor is set
        g.setType("gmres")
        g.setPC(ksp.getPC())
        g.setPCSide(PETSc.PC.Side.RIGHT)
        g.setTolerances(rtol=linear_rtol, atol=0.0, max_it=reuse_its)
        g.setGMRESRestart(reuse_its)
        self.fresh = True  # the next linear solve factorises
        self.factorisations = 0
        self.krylov_solves = 0

    def refresh(self) -> None:
        """Factorise the Jacobian at the next iteration (e.g. to use the factor afterwards)."""
        self.fresh = True

    def _matrix(self, extra) -> PETSc.Mat:
        key = None if extra is None else extra.pattern
        if self.A is None or key != self._pattern:
            if self.A is not None:
                self.A.destroy()
            self.A = fem_petsc.create_matrix_block(self.jacobians)
            self._pattern = key
            self._first = extra is not None  # the union of the patterns on the first add
            self.fresh = True
            # a new matrix: the factorisation of the old one is dropped (PCReset), so that a
            # state counter that happens to match cannot make PETSc keep it
            self.ksp.reset()
            self.ksp.setOperators(self.A)
            self.gmres.setOperators(self.A)
        return self.A

    def _linear(self, b: PETSc.Vec, dx: PETSc.Vec, context: str) -> int:
        pc = self.ksp.getPC()
        eta = self._forcing(b.norm())
        if not self.fresh and self.reuse_factor:
            pc.setReusePreconditioner(True)
            self.gmres.setTolerances(rtol=eta)
            self.gmres.solve(b, dx)
            its = self.gmres.getIterationNumber()
            if self.gmres.getConvergedReason() > 0:
                self.krylov_solves += 1
                self.fresh = its > self.reuse_its // 2
                dx.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
                return its
        pc.setReusePreconditioner(False)
        self.fresh = True  # until the factorisation has succeeded
        its = solve_linear(self.ksp, b, dx, context=context)
        self.factorisations += 1
        self.fresh = False
        return its

    def _forcing(self, norm: float) -> float:
        """GMRES's relative tolerance at a Newton iterate with ‖F‖ = ``norm``.

        Eisenstat & Walker's choice 2, η = 0.9 (‖F_k‖/‖F_k−1‖)², at most ``eta_max``, but no
        tighter than needed to land a tenth below the Newton tolerance, nor than
        ``linear_rtol``.
        """
        prev, self._norm = self._norm, norm
        if prev is None:  # the first iterate: the Newton tolerance max(atol, rtol ‖F_0‖)
            self._target = max(self._target, self._rtol * norm)
        eta = self.eta_max if prev is None else min(self.eta_max, 0.9 * (norm / prev) ** 2)
        return max(eta, 0.1 * self._target / max(norm, 1e-300), self.linear_rtol)

    def solve(self, rtol: float = 1e-10, atol: float = 1e-12, max_it: int = 25,
              context: str = "", max_step: float | None = None, stol: float = 1e-13,
              extra=None, stall_atol: float | None = None) -> NewtonResult:
        """Newton from the functions' current values; convergence as in :func:`_newton_loop`."""
        A, b, functions = self._matrix(extra), self.b, self.functions
        self._norm, self._target, self._rtol = None, atol, rtol

        def assemble_residual():
            self.assembler.vector(b)
            if extra is not None:
                extra.add_residual(b)
            b.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)

        def assemble_jacobian():
            # A ← the extra operator, the forms added to it; or, on a new matrix, the
            # forms, then the extra added (A takes the union of the patterns)
            kept = extra is not None and not self._first and extra.start_jacobian(A)
            if not kept:
                A.zeroEntries()
            self.assembler.matrix(A)
            A.assemble()
            if extra is not None and not kept:
                extra.add_jacobian(A)
                self._first = False

        def update(d):
            xmax = 0.0
            for f, part in zip(functions, self._local(d, self.maps)):
                n = len(part)
                f.x.array[:n] += part
                f.x.scatter_forward()
                xmax = max(xmax, float(np.abs(f.x.array[:n]).max()) if n else 0.0)
            return self.comm.allreduce(xmax, op=MPI.MAX)

        return _newton_loop(assemble_residual, assemble_jacobian, update, b, self.dx, self.ksp,
                            rtol, atol, stol, max_it, max_step, context,
                            stall_atol=stall_atol, linear=self._linear)

    def destroy(self) -> None:
        """Free the PETSc objects (not the direct KSP, which the caller owns)."""
        for obj in (self.A, self.b, self.dx, self.gmres):
            if obj is not None:
                obj.destroy()
        self.A = self.gmres = None


def newton_block(residuals: list, jacobians: list[list], functions: list[fem.Function],
                 ksp: PETSc.KSP, rtol: float = 1e-10, atol: float = 1e-12, max_it: int = 25,
                 context: str = "", max_step: float | None = None,
                 stol: float = 1e-13, extra=None,
                 stall_atol: float | None = None) -> NewtonResult:
    """One Newton solve of a block system (:class:`BlockNewton`), its objects freed after.

    A direct solve at every iteration (no factor reuse).
    """
    newton = BlockNewton(residuals, jacobians, functions, ksp)
    try:
        return newton.solve(rtol, atol, max_it, context, max_step, stol, extra, stall_atol)
    finally:
        newton.destroy()
