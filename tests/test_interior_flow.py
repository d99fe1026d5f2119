"""Cytoplasm flow driven by the membrane: exact tractions for linear fields, and why the
symmetric viscous form is needed where the boundary moves."""

from mpi4py import MPI
from petsc4py import PETSc

import dolfinx.fem.petsc as fem_petsc
import numpy as np
import pytest
import ufl
from dolfinx import fem

from dolfinx_leuko.problems.interior_flow import MEMBRANE, InteriorFlow, interior_mesh


def cell_shape(n=96):
    t = np.linspace(0, 2 * np.pi, n + 1)[:-1]
    return np.column_stack([1.2 * np.cos(t), 0.8 * np.sin(t) + 0.3 * np.sin(t) ** 2])


@pytest.mark.parallel
def test_rigid_motion_exerts_no_traction():
    """A rigidly moving cell: no stress, no nodal force (symmetric form). The Laplacian form
    reports a torque on a rigidly rotating boundary — its pseudo-traction μ ∇u n."""
    comm = MPI.COMM_WORLD
    m = interior_mesh(cell_shape(), 0.1, comm)
    rigid = lambda x: np.vstack([0.3 - 0.5 * x[1], 0.1 + 0.5 * x[0]])  # noqa: E731
    sym = InteriorFlow(comm, viscous="symmetric")
    out = sym.solve(m, rigid)
    _, f = sym.reactions()
    fmax = comm.allreduce(np.abs(f).max(initial=0.0), op=MPI.MAX)
    assert fmax < 1e-12 and abs(out["torque"]) < 1e-12
    lap = InteriorFlow(comm, viscous="laplacian")
    assert abs(lap.solve(m, rigid)["torque"]) > 1.0


@pytest.mark.parallel
def test_linear_strain_traction_is_exact():
    """u = (x, −y): σ = 2 diag(1, −1) − p̄ I exactly; the nodal reactions equal the exact
    traction's load vector ∫ (σ n)·φ_i ds on the membrane to round-off."""
    comm = MPI.COMM_WORLD
    m = interior_mesh(cell_shape(), 0.1, comm)
    flow = InteriorFlow(comm)
    flow.solve(m, lambda x: np.vstack([x[0], -x[1]]))
    fl = flow.flow
    p = fl.w.sub(1).collapse()
    n_own = p.function_space.dofmap.index_map.size_local
    pbar = comm.allreduce(p.x.array[:n_own].sum(), op=MPI.SUM) / comm.allreduce(n_own,
                                                                                 op=MPI.SUM)
    assert comm.allreduce(np.abs(p.x.array[:n_own] - pbar).max(initial=0.0),
                          op=MPI.MAX) < 1e-9
    v, _ = ufl.TestFunctions(fl.W)
    n = ufl.FacetNormal(m.mesh)
    sigma = ufl.as_matrix([[2.0 - pbar, 0.0], [0.0, -2.0 - pbar]])
    ds = ufl.Measure("ds", domain=m.mesh, subdomain_data=m.facet_tags)
    b = fem_petsc.assemble_vector(fem.form(ufl.inner(sigma * n, v) * ds(MEMBRANE)))
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    r = fl.reaction()
    wd = fl._bc_dofs[MEMBRANE][0]
    own = wd[wd < fl.W.dofmap.index_map.size_local]
    ra, ba = r.getArray(readonly=True)[own], b.getArray(readonly=True)[own]
    scale = comm.allreduce(np.abs(ba).max(initial=0.0), op=MPI.MAX)
    err = comm.allreduce(np.abs(ra - ba).max(initial=0.0), op=MPI.MAX)
    assert scale > 0.01 and err < 1e-10 * scale
    r.destroy()
    b.destroy()
