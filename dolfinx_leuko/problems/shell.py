"""The shell problem: spaces, functions, compiled block forms, Newton solve, diagnostics.

Mixed finite elements on the reference ring (:mod:`dolfinx_leuko.geometry.ring`): u vector P2,
ψ P2, T and Q DG1, the interior pressure p and the rigid-body multipliers c in scifem real
spaces (separate blocks: inside ``basix.ufl.mixed_element`` a real space becomes DG0;
:mod:`dolfinx_leuko.real_space`, on the mesh's own communicator).
The block forms are compiled once per process (:class:`~dolfinx_leuko.forms.FormTemplate`)
and bound to each new S-mesh. The residual is :func:`dolfinx_leuko.physics.shell.residual`
with the loads

- external pressure ``p_ext`` (inward, per current length),
- a uniform body load ``body`` (per reference length),
- fluid tractions ``traction_n``, ``traction_t`` (outward normal and tangential, per current
  length; DG2 fields on the S-mesh), or the fluid force ``fluid_force`` per reference length
  (a DG0 vector field: the conservative transfer of :mod:`dolfinx_leuko.coupling.exterior`),
- bond springs (:mod:`dolfinx_leuko.physics.springs`: density, anchors, K_s, L_b),
- the wall repulsion (stiffness, reach, a mask).

All in the nondimensional units of :mod:`dolfinx_leuko.scaling` (R_c, B/R_c², B/R_c³).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mpi4py import MPI
from petsc4py import PETSc

import basix.ufl
import numpy as np
import ufl
from dolfinx import fem

from dolfinx_leuko.forms import FormTemplate, abstract_domain
from dolfinx_leuko.gather import gather_by_sigma
from dolfinx_leuko.geometry.ring import RingMesh, sigma_of
from dolfinx_leuko.physics import shell as phys
from dolfinx_leuko.physics import springs as bond_physics
from dolfinx_leuko.real_space import real_functionspace
from dolfinx_leuko.solvers import BlockNewton, NewtonResult, direct_solver

QUADRATURE = 6
# Newton accepts a residual that stalls below this (units B/R_c²; the drag on the cell is
# ~1): the round-off floor grows with the bond and membrane stiffness in these units
STALL_ATOL = 1e-8
NAMES = ("u", "psi", "T", "Q", "p", "c")


def _elements():
    P2v = basix.ufl.element("Lagrange", "interval", 2, shape=(2,))
    P2 = basix.ufl.element("Lagrange", "interval", 2)
    DG1 = basix.ufl.element("DG", "interval", 1)
    R1 = basix.ufl.element("DG", "interval", 0)
    R3 = basix.ufl.element("DG", "interval", 0, shape=(3,))
    DG1v = basix.ufl.element("DG", "interval", 1, shape=(2,))
    DG2 = basix.ufl.element("DG", "interval", 2)
    DG0v = basix.ufl.element("DG", "interval", 0, shape=(2,))
    return P2v, P2, DG1, R1, R3, DG1v, DG2, DG0v


class _ShellForms:
    """The abstract block forms of the shell, compiled once."""

    def __init__(self, comm, rigid: bool, n_exp: float = 1.0):
        dom = abstract_domain("interval", 2, gdim=2)
        P2v, P2, DG1, R1, R3, DG1v, DG2, DG0v = _elements()
        self.elements = [P2v, P2, DG1, DG1, R1] + ([R3] if rigid else [])
        spaces = [ufl.FunctionSpace(dom, e) for e in self.elements]
        self.unknowns = [ufl.Coefficient(V) for V in spaces]
        W = ufl.MixedFunctionSpace(*spaces)
        tests = ufl.TestFunctions(W)
        c = lambda shape=(): ufl.Constant(dom, shape=shape)  # noqa: E731
        self.consts = {k: c() for k in ("B", "k0", "T_pre", "E", "A0", "L0", "p_ext",
                                        "K_s", "L_b", "rep_k", "rep_h", "area_on")}
        self.consts["body"] = c((2,))
        # fields on the S-mesh
        self.field_elements = {"traction_n": DG2, "traction_t": DG2, "bond_density": DG1,
                               "anchor": DG1v, "repulsion_mask": DG1, "fluid_force": DG0v}
        self.fields = {k: ufl.Coefficient(ufl.FunctionSpace(dom, e))
                       for k, e in self.field_elements.items()}
        u, psi, T, Q, p = self.unknowns[:5]
        cr = self.unknowns[5] if rigid else None
        k = self.consts
        f = self.fields
        kin = phys.Kinematics(dom, u, psi)
        self.kin = kin
        dS = ufl.Measure("dx", domain=dom, metadata={"quadrature_degree": QUADRATURE})
        bond = bond_physics.spring_traction(kin.x, f["anchor"], f["bond_density"], k["K_s"],
                                            k["L_b"])
        load = (phys.follower_pressure(kin, k["p_ext"]) + k["body"] + f["fluid_force"]
                + phys.surface_traction(kin, f["traction_n"], f["traction_t"]) + bond
                + phys.wall_repulsion(kin, k["rep_k"], k["rep_h"], f["repulsion_mask"]))
        self.load = load
        self.bond = bond
        F = phys.residual(kin, T, Q, p, tests, k["B"], k["k0"], k["T_pre"], k["E"], n_exp,
                          k["A0"], k["L0"], load, rigid=cr, dS=dS, area_on=k["area_on"])
        Fb = ufl.extract_blocks(F)
        # J_ij = ∂F_i/∂w_j block by block (extract_blocks on the whole Jacobian confuses
        # the blocks of the two identical DG1 spaces of T and Q)
        Jb = []
        for Fi in Fb:
            row = []
            for w, V in zip(self.unknowns, spaces):
                a = ufl.algorithms.expand_derivatives(
                    ufl.derivative(Fi, w, ufl.TrialFunction(V)))
                row.append(None if a.empty() else a)
            Jb.append(row)
        self.F = [FormTemplate(comm, f_) for f_ in Fb]
        self.J = [[None if a is None else FormTemplate(comm, a) for a in row] for row in Jb]
        # diagnostics (rank-0 forms)
        self.d_area = FormTemplate(comm, phys.enclosed_area(kin) * dS)
        self.d_length = FormTemplate(comm, kin.stretch * dS)
        self.d_ref_length = FormTemplate(comm, 1.0 * dS)
        pressure_force = p * (-phys.rot90(kin.x_S))
        self.d_resultant = [FormTemplate(comm, (load[i] + pressure_force[i]) * dS)
                            for i in range(2)]
        self.d_bond = [FormTemplate(comm, bond[i] * dS) for i in range(2)]
        self.d_moment_resultant = FormTemplate(comm, phys.cross(kin.x, load + pressure_force)
                                               * dS)


_FORMS: dict = {}


@dataclass
class ShellMaterial:
    """Nondimensional material constants: B = 1, k0 = 1 in units of R_c and B."""

    E: float
    T_pre: float
    n_exp: float = 1.0

    @classmethod
    def from_parameters(cls, p) -> ShellMaterial:
        """E R²/B and T0 R²/B from CGS parameters."""
        R, B = p.cell_radius, p.bending_stiffness
        return cls(E=p.area_modulus * R**2 / B, T_pre=p.prestress_tension * R**2 / B,
                   n_exp=p.tension_exponent)


class Shell:
    """The ring on an S-mesh; one instance per mesh, forms compiled once per process."""

    def __init__(self, ring: RingMesh, material: ShellMaterial, area: float,
                 rigid: bool = True, prefix: str = "shell_"):
        comm = ring.mesh.comm
        self.comm = comm
        self.ring = ring
        self.rigid = rigid
        # not keyed by the communicator: the compiled code serves any (the mesh comm is a
        # duplicate per mesh); all ranks of a communicator build shells in the same order
        key = (rigid, float(material.n_exp))
        if key not in _FORMS:
            _FORMS[key] = _ShellForms(comm, rigid, float(material.n_exp))
        tf = self.forms = _FORMS[key]
        msh = ring.mesh
        spaces = []
        for e in tf.elements:
            if e.degree == 0 and e.family_name in ("P", "DG", "Q", "DQ") and e.discontinuous:
                spaces.append(real_functionspace(msh, e.reference_value_shape))
            else:
                spaces.append(fem.functionspace(msh, e))
        self.spaces = spaces
        self.w = [fem.Function(V, name=n) for V, n in zip(spaces, NAMES)]
        self.constants = {k: fem.Constant(msh, PETSc.ScalarType(0.0)) for k in tf.consts
                          if k != "body"}
        self.constants["body"] = fem.Constant(msh, np.zeros(2, dtype=PETSc.ScalarType))
        self.fields = {k: fem.Function(fem.functionspace(msh, tf.field_elements[k]), name=k)
                       for k in tf.fields}
        cmap = {tf.consts[k]: v for k, v in self.constants.items()}
        wmap = {a: b for a, b in zip(tf.unknowns, self.w)}
        wmap.update({tf.fields[k]: v for k, v in self.fields.items()})
        self._maps = (wmap, cmap)
        self._compiled: dict = {}  # forms bound once on this shell (:meth:`compiled`)
        self.F = [t.create([V], msh, wmap, cmap) for t, V in zip(tf.F, spaces)]
        self.J = [[None if t is None else t.create([Vi, Vj], msh, wmap, cmap)
                   for t, Vj in zip(row, spaces)] for row, Vi in zip(tf.J, spaces)]
        c = self.constants
        c["B"].value = 1.0
        c["k0"].value = 1.0
        c["L_b"].value = 0.0125
        c["rep_h"].value = 0.01
        c["area_on"].value = 1.0
        self.set_material(material)
        self.reference_length = self._scalar(tf.d_ref_length)
        c["L0"].value = self.reference_length
        c["A0"].value = area
        self.fields["repulsion_mask"].x.array[:] = 1.0
        # anchors far below the ring where there are no bonds (the spring law needs x != a)
        self.fields["anchor"].interpolate(lambda x: np.vstack([x[0], x[1] - 1.0]))
        # QAMD ordering: the real-space multipliers make dense rows (halves the solve time);
        # workspace +200 %: the condensed interior operator adds a dense block (pivoting fill)
        self.ksp = direct_solver(comm, prefix, mumps_icntl={7: 6, 14: 200})
        # the matrix and its factorisation kept between solves; an old factor preconditions
        # GMRES on the new Jacobian (solvers.BlockNewton)
        self.newton = BlockNewton(self.F, self.J, self.w, self.ksp, reuse_factor=True)
        self.last: NewtonResult | None = None
        self.coupling = None  # a condensed operator added to the u equations (interior flow)

    # -- parameters ------------------------------------------------------------------------
    def set_material(self, m: ShellMaterial) -> None:
        """Set E, T0, n (nondimensional)."""
        if not (m.E > 0 and m.T_pre >= 0 and m.n_exp > 0):
            raise ValueError(f"shell material out of range: E = {m.E:g} (> 0), T0 = "
                             f"{m.T_pre:g} (>= 0), n = {m.n_exp:g} (> 0)")
        self.material = m
        self.constants["E"].value = m.E
        self.constants["T_pre"].value = m.T_pre
        if hasattr(self, "_n_exp") and float(m.n_exp) != self._n_exp:
            raise ValueError("the tension exponent n is fixed per Shell (compiled in)")
        self._n_exp = float(m.n_exp)

    def sigma(self, V) -> np.ndarray:
        """σ of the dofs (local, with ghosts) of a space on the ring."""
        return sigma_of(V.tabulate_dof_coordinates()[:, :2])

    def set_uniform_state(self, stretch: float, tension: float, pressure: float) -> None:
        """A uniformly stretched circle: u = (λ − 1) X, ψ = 0, T, Q = 0, p."""
        u, psi, T, Q, p = self.w[:5]
        u.interpolate(lambda x: np.vstack([(stretch - 1.0) * x[0], (stretch - 1.0) * x[1]]))
        psi.x.array[:] = 0.0
        T.x.array[:] = tension
        Q.x.array[:] = 0.0
        p.x.array[:] = pressure
        if self.rigid:
            self.w[5].x.array[:] = 0.0

    # -- solve -----------------------------------------------------------------------------
    def solve(self, context: str = "shell", rtol: float = 1e-10, atol: float = 1e-11,
              max_it: int = 30, max_step: float | None = None) -> NewtonResult:
        """Newton on the block system; raises SolverError with the residual history."""
        self.last = self.newton.solve(rtol=rtol, atol=atol, max_it=max_it, context=context,
                                      max_step=max_step, extra=self.coupling,
                                      stall_atol=STALL_ATOL)
        return self.last

    def snapshot(self) -> list[np.ndarray]:
        """A copy of the unknowns (to restore after a failed step)."""
        return [f.x.array.copy() for f in self.w]

    def restore(self, snap: list[np.ndarray]) -> None:
        """Put back a snapshot."""
        for f, a in zip(self.w, snap):
            f.x.array[:] = a

    # -- diagnostics -----------------------------------------------------------------------
    def _scalar(self, template) -> float:
        wmap, cmap = self._maps
        form = self.compiled(template, lambda: template.create([], self.ring.mesh, wmap, cmap))
        return self.comm.allreduce(fem.assemble_scalar(form), op=MPI.SUM)

    def area(self) -> float:
        """Enclosed area."""
        return self._scalar(self.forms.d_area)

    def perimeter(self) -> float:
        """Current perimeter ∮ λ dS."""
        return self._scalar(self.forms.d_length)

    def load_resultant(self) -> tuple[float, float, float]:
        """Resultant force (x, y) and moment about the origin of all loads and the pressure.

        Zero at equilibrium when no rigid-body multiplier acts (a free body in balance).
        """
        fx, fy = (self._scalar(t) for t in self.forms.d_resultant)
        return fx, fy, self._scalar(self.forms.d_moment_resultant)

    def bond_resultant(self) -> tuple[float, float]:
        """Resultant force of the bond springs on the ring."""
        return tuple(self._scalar(t) for t in self.forms.d_bond)

    def gather(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(σ, values) of an unknown or field at the owned dofs of all ranks, sorted by σ.

        Rank 0 gets them; the other ranks get empty arrays.
        """
        f = self.fields[name] if name in self.fields else self.w[NAMES.index(name)]
        V = f.function_space
        n = V.dofmap.index_map.size_local
        bs = V.dofmap.index_map_bs
        return gather_by_sigma(self.comm, self.sigma(V)[:n], f.x.array[: n * bs].reshape(n, bs),
                               root=0)

    def u_dof_table(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The displacement dofs of all ranks, sorted by σ, on every rank.

        Returns σ (n,), whether each is a mesh vertex (n,), and the global indices of its
        x and y components in the monolithic block layout of :func:`newton_block` (n, 2).
        """
        import dolfinx.fem.petsc as fem_petsc

        V = self.spaces[0]
        n = V.dofmap.index_map.size_local
        b = fem_petsc.create_vector_block(self.F)
        start = b.getOwnershipRange()[0]
        b.destroy()
        s = self.sigma(V)[:n]
        geo = self.ring.mesh.geometry
        im = self.ring.mesh.topology.index_map(1)
        nc = im.size_local + im.num_ghosts
        vert = np.unique(np.round(sigma_of(geo.x[geo.dofmap[:nc, :2].ravel(), :2]), 11))
        is_v = np.isin(np.round(s, 11), vert)
        gi = start + np.column_stack([2 * np.arange(n), 2 * np.arange(n) + 1])
        return gather_by_sigma(self.comm, s, is_v, gi)

    def shape(self) -> np.ndarray:
        """Current positions x(σ) at the P2 nodes, sorted by σ (rank 0)."""
        s, u = self.gather("u")
        if self.comm.rank != 0:
            return np.zeros((0, 3))
        from dolfinx_leuko.geometry.ring import position

        x = position(s) + u
        return np.column_stack([s, x])

    def shape_everywhere(self) -> np.ndarray:
        """(σ, x, y) at the P2 nodes, sorted by σ, as :meth:`shape` but on every rank."""
        return self.comm.bcast(self.shape(), root=0)

    def compiled(self, key, build):
        """The form ``build()`` on this shell's own functions, compiled once per ``key``.

        It serves every later call: the functions it reads are updated in place.
        """
        if key not in self._compiled:
            self._compiled[key] = build()
        return self._compiled[key]

    def diagnostics(self) -> dict:
        """Scalar diagnostics: shape measures, area and its error, stretch/tension ranges."""
        xs = self.shape()
        area = self.area()
        A0 = float(self.constants["A0"].value)
        d = {"area": area, "area_error": abs(area - A0) / A0, "perimeter": self.perimeter()}
        fx, fy, mz = self.load_resultant()
        d.update(resultant_x=fx, resultant_y=fy, resultant_moment=mz)
        _, psi = self.gather("psi")
        if self.comm.rank == 0 and len(xs):
            x, y = xs[:, 1], xs[:, 2]
            d.update(height=float(y.max() - y.min()), width=float(np.ptp(x)),
                     bottom=float(y.min()))
            # stretch and bending moment at the nodes (periodic central differences)
            s = xs[:, 0]
            ds = np.roll(s, -1) - np.roll(s, 1)
            ds = np.where(ds <= 0, ds + 2 * math.pi, ds)
            lam = np.hypot(np.roll(x, -1) - np.roll(x, 1), np.roll(y, -1) - np.roll(y, 1)) / ds
            psi_s = (np.roll(psi[:, 0], -1) - np.roll(psi[:, 0], 1)) / ds
            M = 1.0 + psi_s - lam  # B (k0 + ψ_S − λ k0) with B = k0 = 1 (eq 4)
            d.update(stretch_min=float(lam.min()), stretch_max=float(lam.max()),
                     moment_min=float(M.min()), moment_max=float(M.max()))
        T = self.w[2].x.array
        lo = self.comm.allreduce(T.min() if T.size else math.inf, op=MPI.MIN)
        hi = self.comm.allreduce(T.max() if T.size else -math.inf, op=MPI.MAX)
        d.update(tension_min=lo, tension_max=hi)
        return self.comm.bcast(d, root=0)

    def destroy(self) -> None:
        """Free the PETSc solver."""
        self.newton.destroy()
        self.ksp.destroy()


def _cell_table(f: fem.Function) -> list[tuple[float, float, np.ndarray, np.ndarray]]:
    """Per owned cell, gathered on every rank: its ends, its dofs' σ and their values.

    (σ_a, σ_b) unwrapped so that σ_b > σ_a, the dofs' σ unwrapped alike, values (n_dofs, bs).
    """
    V = f.function_space
    msh = V.mesh
    x = V.tabulate_dof_coordinates()[:, :2]
    s_dof = sigma_of(x)
    bs = V.dofmap.index_map_bs
    vals = f.x.array.reshape(-1, bs)
    geo = msh.geometry
    ncells = msh.topology.index_map(1).size_local
    rows = []
    for c in range(ncells):
        nodes = geo.dofmap[c]
        sa, sb = sigma_of(geo.x[nodes[:2], :2])
        if sb <= sa:
            sb += 2 * math.pi
        dofs = V.dofmap.cell_dofs(c)
        sd = s_dof[dofs].copy()
        sd[sd < sa - 1e-12] += 2 * math.pi
        rows.append((sa, sb, sd, vals[dofs].copy()))
    gathered = msh.comm.allgather(rows)
    return [r for part in gathered for r in part]


def _interpolate_cells(table, targets: np.ndarray) -> np.ndarray:
    """Values at σ = targets by the Lagrange polynomial of the cell that contains each."""
    starts = np.array([r[0] for r in table])
    order = np.argsort(starts)
    starts = starts[order]
    bs = table[0][3].shape[1]
    out = np.zeros((len(targets), bs))
    for i, s in enumerate(targets):
        k = np.searchsorted(starts, s, side="right") - 1
        sa, sb, sd, v = table[order[k]]
        if not (sa - 1e-12 <= s <= sb + 1e-12):
            s = s + 2 * math.pi
            sa, sb, sd, v = table[order[-1]]
        # Lagrange basis through the cell's dof positions
        w = np.ones(len(sd))
        for j in range(len(sd)):
            for m in range(len(sd)):
                if m != j:
                    w[j] *= (s - sd[m]) / (sd[j] - sd[m])
        out[i] = w @ v
    return out


def transfer(source: Shell, target: Shell) -> None:
    """Put the state of ``source`` onto ``target``, another S-mesh of the same ring.

    Each unknown is evaluated in σ: the edges move, so the refinement follows them.

    Lagrange interpolation on the source cells (P2: quadratic, DG1: linear per cell), the
    real-space multipliers copied; the bond and traction fields are the caller's.
    """
    for fs, ft in zip(source.w, target.w):
        V = ft.function_space
        if V.dofmap.index_map.size_global == 1:  # a real space: a global constant
            bs = V.dofmap.index_map_bs
            val = source.comm.bcast(fs.x.array[:bs].copy() if source.comm.rank == 0 else None,
                                    root=0)
            ft.x.array[:] = np.tile(val, len(ft.x.array) // bs)
            continue
        table = _cell_table(fs)
        s_t = sigma_of(V.tabulate_dof_coordinates()[:, :2])
        bs = V.dofmap.index_map_bs
        # discontinuous targets: evaluate just inside the target cell, not on its ends
        vals = np.zeros((len(s_t), bs))
        ncells = V.mesh.topology.index_map(1).size_local + V.mesh.topology.index_map(1).num_ghosts
        geo = V.mesh.geometry
        done = np.zeros(len(s_t), dtype=bool)
        for c in range(ncells):
            nodes = geo.dofmap[c]
            sa, sb = sigma_of(geo.x[nodes[:2], :2])
            if sb <= sa:
                sb += 2 * math.pi
            for d in V.dofmap.cell_dofs(c):
                if done[d]:
                    continue
                s = s_t[d]
                if s < sa - 1e-12:
                    s += 2 * math.pi
                # nudge onto the cell's side so that DG values are taken from the right cell
                s_in = min(max(s, sa + 1e-9 * (sb - sa)), sb - 1e-9 * (sb - sa))
                s_in = (s_in + math.pi) % (2 * math.pi) - math.pi
                vals[d] = _interpolate_cells(table, np.array([s_in]))[0]
                done[d] = True
        ft.x.array[:] = vals.ravel()[: len(ft.x.array)]
        ft.x.scatter_forward()
