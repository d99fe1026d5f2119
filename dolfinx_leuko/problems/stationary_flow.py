"""Steady incompressible Navier–Stokes on a tagged 2D mesh (Taylor–Hood P2/P1 or P3/P2).

Solved from a Stokes guess with MUMPS. At small Reynolds numbers (the cell's Re ≈ 0.006)
each mesh is factorised once: the chord iteration w ← w − S⁻¹F(w) with the Stokes factor S
contracts by about Re an iteration (no Jacobian assembled), and should it contract by less
than 0.1, Newton goes on with GMRES on the Jacobian, preconditioned by the same factor
(:func:`~dolfinx_leuko.solvers.newton`); ``newton_pc = "jacobian"`` factorises every
Jacobian instead (large Re).

Forms are compiled once per (degree, geometry degree, viscous form) and bound to each new
mesh with :class:`~dolfinx_leuko.forms.FormTemplate`; PETSc objects of the previous mesh are
destroyed. Forces on a body use the volume (test-function) method: the residual vector
assembled without boundary conditions, dotted with a field equal to the rigid motion on the
body and zero on the other Dirichlet boundaries.
"""

from __future__ import annotations

import functools
import gc
import operator
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from mpi4py import MPI
from petsc4py import PETSc

import basix.ufl
import dolfinx.fem.petsc as fem_petsc
import numpy as np
import ufl
from dolfinx import fem
from dolfinx import mesh as dmesh

from dolfinx_leuko.forms import FormTemplate, abstract_domain
from dolfinx_leuko.physics import fluid
from dolfinx_leuko.solvers import NewtonResult, SolverError, direct_solver, newton, solve_linear


@dataclass
class FlowTimings:
    """Wall time (s) of the parts of one solve."""

    compile: float = 0.0
    setup: float = 0.0
    assembly: float = 0.0
    solve: float = 0.0


@dataclass
class FlowResult:
    """A solved flow: Newton history and timings."""

    newton: NewtonResult
    timings: FlowTimings = field(default_factory=FlowTimings)


class _Templates:
    """The compiled forms for one element pair / geometry degree / viscous form."""

    def __init__(self, comm, degree: int, gdeg: int, viscous: str, tags: dict[str, int]):
        dom = abstract_domain("triangle", gdeg)
        el = basix.ufl.mixed_element([
            basix.ufl.element("Lagrange", "triangle", degree, shape=(2,)),
            basix.ufl.element("Lagrange", "triangle", degree - 1)])
        self.element = el
        W = ufl.FunctionSpace(dom, el)
        self.w = ufl.Coefficient(W)
        self.mu = ufl.Constant(dom)
        self.rho = ufl.Constant(dom)
        self.origin = ufl.Constant(dom, shape=(2,))
        u, p = ufl.split(self.w)
        v, q = ufl.TestFunctions(W)
        du = ufl.TrialFunction(W)
        ut, pt = ufl.TrialFunctions(W)
        qdeg = 3 * degree + gdeg
        dx = ufl.Measure("dx", domain=dom, metadata={"quadrature_degree": qdeg})
        F = fluid.navier_stokes_residual(u, p, v, q, self.mu, self.rho, viscous, dx=dx)
        J = ufl.derivative(F, self.w, du)
        S = fluid.stokes_form(ut, pt, v, q, self.mu, viscous, dx=dx)
        # Stokes right-hand side: zero (the data come in through the boundary conditions)
        zero = ufl.Constant(dom, shape=(2,))
        self.zero = zero
        L = ufl.inner(zero, v) * dx
        self.F, self.J, self.S, self.L = (FormTemplate(comm, f) for f in (F, J, S, L))
        # surface-integral force and torque on the body (for cross-checking)
        ds = ufl.Measure("ds", domain=dom, metadata={"quadrature_degree": qdeg})
        n = ufl.FacetNormal(dom)
        t = fluid.surface_traction(u, p, self.mu, n)
        x = ufl.SpatialCoordinate(dom)
        r = x - self.origin
        self.surface = []
        if tags:
            body = functools.reduce(operator.add, [ds(t) for t in tags.values()])
            self.surface = [FormTemplate(comm, t[0] * body), FormTemplate(comm, t[1] * body),
                            FormTemplate(comm, (r[0] * t[1] - r[1] * t[0]) * body)]


_CACHE: dict = {}


class StationaryFlow:
    """Steady Navier–Stokes with Dirichlet data on tagged boundaries, natural elsewhere.

    Args:
        comm: communicator.
        degree: velocity degree k (pressure k − 1).
        viscous: ``"laplacian"`` or ``"symmetric"`` (:mod:`dolfinx_leuko.physics.fluid`).
        body_tags: facet tags of the body whose force and torque are wanted.
        newton_pc: ``"stokes"`` (reuse the Stokes factor) or ``"jacobian"``.
        mumps_icntl: MUMPS controls (e.g. {24: 1}: null-pivot detection).
    """

    def __init__(self, comm: MPI.Comm, degree: int = 2, geometry_degree: int = 2,
                 viscous: str = "laplacian", body_tags: dict[str, int] | None = None,
                 newton_pc: str = "stokes", prefix: str = "flow_",
                 mumps_icntl: dict[int, int] | None = None):
        if degree not in (2, 3):
            raise ValueError(f"velocity degree {degree} not supported (2: P2/P1, 3: P3/P2)")
        if newton_pc not in ("stokes", "jacobian"):
            raise ValueError(f"newton_pc = {newton_pc!r} is not 'stokes' or 'jacobian'")
        self.comm = comm
        self.degree = degree
        self.newton_pc = newton_pc
        self.prefix = prefix
        self.mumps_icntl = mumps_icntl
        body_tags = dict(body_tags or {})
        key = (degree, geometry_degree, viscous, tuple(sorted(body_tags.items())))
        t0 = time.perf_counter()
        if key not in _CACHE:
            _CACHE[key] = _Templates(comm, degree, geometry_degree, viscous, body_tags)
        self.templates = _CACHE[key]
        self.compile_seconds = time.perf_counter() - t0
        self.body_tags = body_tags
        self._petsc: list = []
        self.nullspace: PETSc.NullSpace | None = None  # an enclosed flow's constant pressures
        self.mesh = None
        self._reaction: tuple | None = None  # (w's values, the reaction vector at them)

    # -- mesh --------------------------------------------------------------------------------
    def set_mesh(self, meshed, mu: float, rho: float, dirichlet: dict[int, Callable | None]):
        """Bind the forms to a new mesh.

        Args:
            meshed: a :class:`~dolfinx_leuko.geometry.mesher.Meshed`.
            mu: viscosity (in the solver's units).
            rho: density (in the solver's units).
            dirichlet: facet tag → velocity ``f(x) -> (2, n)`` array, or None for no slip.
        """
        self.destroy(final=False)
        t0 = time.perf_counter()
        tp = self.templates
        msh, ft = meshed.mesh, meshed.facet_tags
        self.mesh, self.facet_tags = msh, ft
        W = fem.functionspace(msh, tp.element)
        self.W = W
        self.w = fem.Function(W, name="flow")
        self.mu = fem.Constant(msh, PETSc.ScalarType(mu))
        self.rho = fem.Constant(msh, PETSc.ScalarType(rho))
        self.origin = fem.Constant(msh, np.zeros(2, dtype=PETSc.ScalarType))
        zero = fem.Constant(msh, np.zeros(2, dtype=PETSc.ScalarType))
        consts = {tp.mu: self.mu, tp.rho: self.rho}
        coeffs = {tp.w: self.w}
        self.F = tp.F.create([W], msh, coeffs, consts)
        self.J = tp.J.create([W, W], msh, coeffs, consts)
        self.S = tp.S.create([W, W], msh, {}, {tp.mu: self.mu})
        self.L = tp.L.create([W], msh, {}, {tp.zero: zero})
        self.surface = [f.create([], msh, coeffs, {**consts, tp.origin: self.origin}, ft)
                        for f in tp.surface]
        # boundary conditions
        V, _ = W.sub(0).collapse()
        self.V = V  # the velocity space, collapsed
        fdim = msh.topology.dim - 1
        self.bcs = []
        self._bc_dofs = {}
        for tag, fun in dirichlet.items():
            facets = ft.find(tag)
            dofs = fem.locate_dofs_topological((W.sub(0), V), fdim, facets)
            g = fem.Function(V)
            if fun is not None:
                g.interpolate(fun)
            self.bcs.append(fem.dirichletbc(g, dofs, W.sub(0)))
            self._bc_dofs[tag] = dofs
        # solvers
        self.P = fem_petsc.assemble_matrix(self.S, bcs=self.bcs)
        self.P.assemble()
        krylov = "gmres" if self.newton_pc == "stokes" else "preonly"
        self.ksp = direct_solver(self.comm, self.prefix, krylov=krylov, rtol=1e-12,
                                 mumps_icntl=self.mumps_icntl)
        self._petsc = [self.P, self.ksp]
        self.nullspace = self._pressure_nullspace(msh, ft, list(dirichlet))
        self.setup_seconds = time.perf_counter() - t0

    def _pressure_nullspace(self, msh, ft, tags: list[int]) -> PETSc.NullSpace | None:
        """The constant pressures, when every boundary facet has a Dirichlet velocity; else None.

        Such an enclosed flow fixes the pressure only to a constant (∇·u = 0 and ∮ u·n = 0
        leave p + c a solution): the Stokes matrix is singular. The null space is attached to
        it (the Krylov solve removes the constant: Σ p_i = 0 over the pressure dofs) and MUMPS
        detects the null pivot (ICNTL(24) = 1) instead of dividing by a round-off pivot.
        """
        fdim = msh.topology.dim - 1
        msh.topology.create_connectivity(fdim, msh.topology.dim)
        boundary = dmesh.exterior_facet_indices(msh.topology)
        tagged = np.concatenate([ft.find(t) for t in tags]) if tags else np.zeros(0, np.int32)
        free = np.setdiff1d(boundary, tagged).size
        if self.comm.allreduce(free, op=MPI.SUM) > 0:
            return None
        _, pressure_dofs = self.W.sub(1).collapse()
        constant = fem.Function(self.W)
        constant.x.array[pressure_dofs] = 1.0
        vec = constant.x.petsc_vec.copy()
        vec.normalize()
        nullspace = PETSc.NullSpace().create(vectors=[vec], comm=self.comm)
        self.P.setNullSpace(nullspace)
        self.ksp.setOperators(self.P)
        pc = self.ksp.getPC()
        pc.setFactorSetUpSolverType()
        pc.getFactorMatrix().setMumpsIcntl(icntl=24, ival=1)
        pc.getFactorMatrix().setMumpsIcntl(icntl=25, ival=0)
        self._petsc += [nullspace, vec]
        return nullspace

    def moved(self) -> None:
        """The mesh's nodes have moved (its cells, dofs and tags as they were).

        The Stokes matrix is assembled anew, its factorisation remade at the next solve.
        """
        self.P.zeroEntries()
        fem_petsc.assemble_matrix(self.P, self.S, bcs=self.bcs)
        self.P.assemble()
        self.ksp.getPC().setReusePreconditioner(False)
        if self._reaction is not None:
            self._reaction[1].destroy()
            self._reaction = None

    def destroy(self, final: bool = True):
        """Free the PETSc objects of the current mesh (collectively: gc on all ranks).

        Before a new mesh (``final=False``) the old mesh's objects, which form reference
        cycles, are collected and what is left is frozen (gc.freeze), so that the next
        collection scans only the objects made since: a full scan of the long-lived ones cost
        ~80 ms a mesh. The last destroy (``final``) unfreezes them first, so that nothing
        frozen outlives the problem (e.g. the scenes of a study run in one process).
        """
        for obj in self._petsc:
            obj.destroy()
        self._petsc = []
        self.nullspace = None
        if self._reaction is not None:
            self._reaction[1].destroy()
            self._reaction = None
        if self.mesh is not None:
            self.mesh = None
            if final:
                gc.unfreeze()
            gc.collect()
            if not final:
                gc.freeze()
            PETSc.garbage_cleanup(self.comm)

    # -- solve -------------------------------------------------------------------------------
    def solve(self, context: str = "", rtol: float = 1e-10, stokes_only: bool = False
              ) -> FlowResult:
        """Stokes guess, then Newton; raises SolverError with the history on failure."""
        tm = FlowTimings(compile=self.compile_seconds, setup=self.setup_seconds)
        t0 = time.perf_counter()
        b = fem_petsc.assemble_vector(self.L)
        fem_petsc.apply_lifting(b, [self.S], [self.bcs])
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        fem_petsc.set_bc(b, self.bcs)
        tm.assembly += time.perf_counter() - t0
        t0 = time.perf_counter()
        self.ksp.setOperators(self.P)
        try:
            solve_linear(self.ksp, b, self.w.x.petsc_vec, context=f"{context} Stokes guess")
        finally:
            b.destroy()
        tm.solve += time.perf_counter() - t0
        if stokes_only:
            return FlowResult(NewtonResult(0, [0.0]), tm)
        pre = self.P if self.newton_pc == "stokes" else None
        res = newton(self.F, self.J, self.w, self.bcs, self.ksp, preconditioner=pre,
                     rtol=rtol, atol=1e-13, context=f"{context} Navier-Stokes",
                     chord=pre is not None, nullspace=self.nullspace)
        tm.assembly += res.assembly_s
        tm.solve += res.solve_s
        return FlowResult(res, tm)

    # -- outputs -----------------------------------------------------------------------------
    def reaction(self) -> PETSc.Vec:
        """The residual vector without boundary conditions: nodal reactions at Dirichlet dofs.

        A new vector (the caller destroys it), assembled once for the current flow values.
        """
        w = self.w.x.array
        if self._reaction is None or not np.array_equal(self._reaction[0], w):
            if self._reaction is not None:
                self._reaction[1].destroy()
            r = fem_petsc.assemble_vector(self.F)
            r.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
            self._reaction = (w.copy(), r)
        return self._reaction[1].copy()

    def dirichlet_dofs(self, tags) -> tuple[np.ndarray, np.ndarray]:
        """The local velocity dofs of the Dirichlet boundaries ``tags``, in the order given.

        Their indices in the mixed space W and in the collapsed velocity space.
        """
        wd = np.concatenate([self._bc_dofs[t][0] for t in tags])
        vd = np.concatenate([self._bc_dofs[t][1] for t in tags])
        return wd, vd

    def body_field(self, tags: list[int], motion: Callable) -> fem.Function:
        """A velocity field equal to ``motion(x)`` at the dofs of ``tags``, zero elsewhere.

        The dofs where the body meets another Dirichlet boundary (the feet of the wedge
        closures on the wall) belong to the body: the drag then converges at the rate of the
        volume method (assigning them to the wall costs one order, measured).
        """
        g = fem.Function(self.V)
        g.interpolate(motion)
        wd, vd = self.dirichlet_dofs(tags)
        phi = fem.Function(self.W)
        phi.x.array[wd] = g.x.array[vd]
        phi.x.scatter_forward()
        return phi

    def body_force(self, tags: list[int], origin: tuple[float, float]) -> dict[str, float]:
        """Force (x, y) and torque about ``origin`` on the body: volume and surface methods."""
        r = self.reaction()
        out = {}
        fields = {
            "fx": lambda x: np.vstack([np.ones_like(x[0]), np.zeros_like(x[0])]),
            "fy": lambda x: np.vstack([np.zeros_like(x[0]), np.ones_like(x[0])]),
            "tz": lambda x: np.vstack([-(x[1] - origin[1]), x[0] - origin[0]]),
        }
        for name, motion in fields.items():
            phi = self.body_field(tags, motion)
            out[name] = -r.dot(phi.x.petsc_vec)
        r.destroy()
        self.origin.value[:] = origin
        for name, f in zip(("fx", "fy", "tz"), self.surface):
            out[name + "_surface"] = self.comm.allreduce(fem.assemble_scalar(f), op=MPI.SUM)
        return out

    def ndofs(self) -> int:
        """Global number of velocity and pressure dofs."""
        im = self.W.dofmap.index_map
        return im.size_global * self.W.dofmap.index_map_bs


__all__ = ["StationaryFlow", "FlowResult", "SolverError"]
