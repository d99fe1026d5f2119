"""The shell: Lévy buckling (and the extensible formula), small deflection, post-buckling to
contact (Flaherty-Keller-Rubinow), the ring held by bonds, serial = parallel, bad input."""

import math

from mpi4py import MPI

import numpy as np
import pytest

from dolfinx_leuko.geometry.ring import RingSizes, position, ring_mesh
from dolfinx_leuko.params import ParameterError, make_parameters
from dolfinx_leuko.problems import shell as shell_mod
from dolfinx_leuko.problems.adhered_ring import AdhesionSetup, bond_profile, solve_adhered_ring
from dolfinx_leuko.problems.ring_buckling import (
    analytic_critical_pressure,
    critical_pressure,
    follow_to_contact,
)
from dolfinx_leuko.problems.shell import Shell, ShellMaterial


def uniform_ring(comm, n, E, T_pre=0.0, rigid=True):
    ring = ring_mesh(comm, RingSizes(coarse=2 * math.pi / n, fine=2 * math.pi / n))
    return Shell(ring, ShellMaterial(E=E, T_pre=T_pre), area=math.pi, rigid=rigid)


def test_levy_buckling_rate_h4():
    """p_c R³/B → 3 (Lévy) with error h⁴; 1e-6 reached at 128 cells."""
    comm = MPI.COMM_WORLD
    exact = analytic_critical_pressure(1e9)
    assert exact == pytest.approx(3.0, abs=1e-7)
    errs = []
    for n in (32, 64, 128):
        pc, _ = critical_pressure(uniform_ring(comm, n, 1e9))
        errs.append(abs(pc - exact))
    rates = [math.log2(a / b) for a, b in zip(errs[:-1], errs[1:])]
    assert all(3.8 < r < 4.2 for r in rates), rates
    assert errs[-1] < 1e-6


def test_extensible_buckling_matches_the_derived_formula():
    """E R²/B = 16.7 (Table 1), with and without prestress: FE = analytic to 1e-6."""
    comm = MPI.COMM_WORLD
    for T_pre in (0.0, 2.0):
        exact = analytic_critical_pressure(16.7, T_pre)
        pc, _ = critical_pressure(uniform_ring(comm, 256, 16.7, T_pre), guess=exact)
        assert pc == pytest.approx(exact, rel=1e-6)
    assert analytic_critical_pressure(16.7) > 3.0  # stiffer when compressed to r < R


def _solve_loaded(comm, n, E, q0, T_pre=0.0):
    sh = uniform_ring(comm, n, E, T_pre)
    sh.set_uniform_state(1.0, 0.0, 0.0)
    sh.solve(atol=1e-16)
    A_ref = sh.area()
    sh.constants["A0"].value = A_ref
    _, u_ref = sh.gather("u")
    V = sh.fields["traction_n"].function_space
    theta = sh.sigma(V) - math.pi / 2
    sh.fields["traction_n"].x.array[:] = q0 * np.cos(2 * theta)
    res = sh.solve(atol=1e-14 * max(q0, 1e-8), rtol=1e-14)
    s, u = sh.gather("u")
    return sh, res, s, (u - u_ref if comm.rank == 0 else u), A_ref


@pytest.mark.parallel
def test_small_deflection_cos2theta():
    """q = q0 cos 2θ outward: u_r = q0 R⁴/(9B) cos 2θ, u_θ = −(q0/2)(R⁴/(9B) + R²/(3E))
    sin 2θ (linear theory of this model, with the area kept); area to 1e-12."""
    comm = MPI.COMM_WORLD
    E, q0 = 16.7, 1e-7
    sh, res, s, u, A_ref = _solve_loaded(comm, 256, E, q0)
    assert abs(sh.area() - A_ref) / A_ref < 1e-12
    if comm.rank == 0:
        th = s - math.pi / 2
        X = position(s)
        ur = np.sum(u * X, axis=1)
        ut = np.sum(u * np.column_stack([-X[:, 1], X[:, 0]]), axis=1)
        a = q0 / 9.0
        b = -(q0 / 2.0) * (1.0 / 9.0 + 1.0 / (3.0 * E))
        assert np.abs(ur - a * np.cos(2 * th)).max() < 1e-6 * a
        assert np.abs(ut - b * np.sin(2 * th)).max() < 1e-6 * abs(b)


def test_newton_converges_quadratically():
    """A large mode-2 load (geometrically nonlinear): r_{k+1} ≤ C r_k² down to round-off."""
    comm = MPI.COMM_WORLD
    _, res, *_ = _solve_loaded(comm, 128, 16.7, 1.5)
    h = np.array(res.history) / res.history[0]
    assert len(h) >= 4
    tail = [(a, b) for a, b in zip(h[:-1], h[1:]) if b > 1e-12]
    # quadratic: the ratio r_{k+1}/r_k² stays bounded while r falls by orders of magnitude
    assert all(b < 50.0 * a * a for a, b in tail[1:]), h
    assert h[-1] < 1e-10


def test_post_buckling_to_contact_flaherty_keller_rubinow():
    """Area control through buckling until opposite sides touch: P = 5.2469 within 1e-3."""
    comm = MPI.COMM_WORLD
    out = follow_to_contact(uniform_ring(comm, 128, 1e7))
    assert out["pressure"] == pytest.approx(5.2469, abs=1e-3)
    assert 0.26 < out["area_ratio"] < 0.28
    assert abs(out["gap"]) < 1e-9
    # the pressure rises monotonically along the branch after buckling at 3
    P = [h[1] for h in out["history"]]
    assert P[0] == pytest.approx(3.0, abs=0.05)
    assert all(b >= a for a, b in zip(P[:-1], P[1:]))


def adhered(comm, fine):
    p = make_parameters()
    setup = AdhesionSetup.from_parameters(p, 4e-4, fine=fine)
    sh = solve_adhered_ring(comm, ShellMaterial.from_parameters(p),
                            p.reference_area / p.cell_radius**2, setup)
    return sh, setup, bond_profile(sh, setup)


def test_ring_held_by_full_stiffness_bonds_converges_with_edge_refinement():
    """Table 1 bonds (K_s N_b0 R⁴/B = 1.13e6) on a 4 µm zone, ring pressed by a load:
    Newton converges, max bond force and tension-zone width change < 1% between the two
    finest edge sizes (10 nm, 5 nm), the load resultant vanishes to 1e-10."""
    comm = MPI.COMM_WORLD
    results = []
    for fine in (0.0025, 0.00125):
        sh, setup, bp = adhered(comm, fine)
        d = sh.diagnostics()
        total = 2 * math.pi * abs(setup.body_load[1])
        assert math.hypot(d["resultant_x"], d["resultant_y"]) < 1e-10 * total
        assert d["area_error"] < 1e-12
        results.append(bp)
    a, b = results
    assert abs(b["max_force"] - a["max_force"]) < 0.01 * b["max_force"]
    for k in ("tension_zone_trailing", "tension_zone_leading"):
        assert abs(b[k] - a[k]) < 0.01 * b[k]
        # the peeling boundary layer is of the order of (B/(K_s N_b0))^(1/4) = 0.03 R_c
        assert 0.003 < b[k] < 0.1
    # symmetric problem: both edges alike, no net horizontal bond force (the balance of
    # load, bonds and wall repulsion is the resultant checked above)
    assert b["tension_zone_trailing"] == pytest.approx(b["tension_zone_leading"], rel=1e-6)
    fx, fy = b["bond_resultant"]
    assert abs(fx) < 1e-9 * abs(fy)


@pytest.mark.parallel
def test_adhered_ring_serial_equals_parallel():
    if MPI.COMM_WORLD.size == 1:
        pytest.skip("needs 2 ranks")
    _, _, par = adhered(MPI.COMM_WORLD, 0.005)
    _, _, ser = adhered(MPI.COMM_SELF, 0.005)
    assert par["max_force"] == pytest.approx(ser["max_force"], rel=1e-8)
    assert par["tension_zone_trailing"] == pytest.approx(ser["tension_zone_trailing"], rel=1e-8)


def test_forms_compiled_once_per_process():
    comm = MPI.COMM_WORLD
    uniform_ring(comm, 16, 10.0)
    n = len(shell_mod._FORMS)
    for cells in (24, 40):
        uniform_ring(comm, cells, 20.0)
    assert len(shell_mod._FORMS) == n


@pytest.mark.parametrize("key,value,words", [
    ("bending_stiffness", -1e-9, "bending_stiffness = -1e-09 erg is outside"),
    ("area_modulus", 0.0, "area_modulus = 0 dyn/cm is outside"),
    ("prestress_tension", -0.01, "prestress_tension"),
    ("tension_exponent", 0.0, "tension_exponent"),
    ("ring_width", "1 um", "cannot enclose it"),
])
def test_bad_shell_parameters(key, value, words):
    with pytest.raises(ParameterError, match=words):
        make_parameters({key: value})


@pytest.mark.parallel
def test_transfer_between_s_meshes():
    """A smooth state moved onto a graded mesh (refinement elsewhere) is reproduced to the
    interpolation error of the source (P2: h³, DG1: h²), which falls with the source's h."""
    from dolfinx_leuko.problems.shell import transfer

    comm = MPI.COMM_WORLD
    exact = {
        "u": lambda s: np.stack([0.1 * np.cos(3 * s), 0.05 * np.sin(2 * s)], axis=-1),
        "psi": lambda s: 0.2 * np.sin(s) + 0.1 * np.cos(4 * s),
        "T": lambda s: 1.0 + 0.3 * np.cos(2 * s),
    }
    target = Shell(ring_mesh(comm, RingSizes(coarse=0.2, fine=0.01, points=(-0.4, 0.7))),
                   ShellMaterial(E=10.0, T_pre=0.0), area=math.pi)
    errs = {k: [] for k in exact}
    for n in (32, 64, 128):
        src = uniform_ring(comm, n, 10.0)
        for i, name in enumerate(("u", "psi", "T")):
            f = src.w[i]
            s = src.sigma(f.function_space)
            f.x.array[:] = np.asarray(exact[name](s)).ravel()
        src.w[4].x.array[:] = 2.5
        transfer(src, target)
        assert np.allclose(target.w[4].x.array, 2.5)
        for i, name in enumerate(("u", "psi", "T")):
            f = target.w[i]
            s = target.sigma(f.function_space)
            e = np.abs(f.x.array - np.asarray(exact[name](s)).ravel())
            errs[name].append(comm.allreduce(e.max(initial=0.0), op=MPI.MAX))
    for name, order in (("u", 2.8), ("psi", 2.8), ("T", 1.8)):
        rates = [math.log2(a / b) for a, b in zip(errs[name][:-1], errs[name][1:])]
        assert min(rates) > order, (name, errs[name], rates)


def test_adhered_state_transferred_to_a_finer_mesh_converges_at_once():
    """The edge refinement follows the contact edges: a converged state moved to a finer
    S-mesh is an initial guess from which Newton converges in a few steps."""
    from dolfinx_leuko.problems.adhered_ring import bond_zone_fields
    from dolfinx_leuko.problems.shell import transfer

    comm = MPI.COMM_WORLD
    sh, setup, _ = adhered(comm, 0.005)
    p = make_parameters()
    fine = AdhesionSetup.from_parameters(p, 4e-4, fine=0.0025)
    fine.anchor_stretch = setup.anchor_stretch
    new = Shell(ring_mesh(comm, fine.sizes()), ShellMaterial.from_parameters(p),
                area=p.reference_area / p.cell_radius**2, rigid=False, prefix="fine_")
    for k in ("K_s", "L_b", "rep_k", "rep_h"):
        new.constants[k].value = sh.constants[k].value
    new.constants["body"].value[:] = sh.constants["body"].value
    transfer(sh, new)
    bond_zone_fields(new, fine, 1.0, fine.anchor_stretch)
    res = new.solve()
    assert res.iterations <= 4
    ref = bond_profile(new, fine)["max_force"]
    assert ref == pytest.approx(adhered(comm, 0.0025)[2]["max_force"], rel=1e-8)


@pytest.mark.parallel
def test_block_assembly_equals_dolfinx():
    """The shell's residual and Jacobian by BlockAssembler equal DOLFINx's block assembly
    (same layout, same values) on a bonded, deformed state, in serial and on 2 ranks."""
    from petsc4py import PETSc

    import dolfinx.fem.petsc as fem_petsc

    sh, _, _ = adhered(MPI.COMM_WORLD, 0.02)
    nw = sh.newton
    for f in sh.w:  # away from the solution: every term of the residual non-zero
        f.x.array[:] += 1e-3 * np.sin(np.arange(len(f.x.array)))
        f.x.scatter_forward()
    b0 = fem_petsc.assemble_vector_block(sh.F, sh.J, bcs=[])
    b1 = b0.duplicate()
    nw.assembler.vector(b1)
    b1.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
    assert b0.norm() > 1e-3
    b1.axpy(-1.0, b0)
    assert b1.norm() < 1e-12 * b0.norm()
    A0 = fem_petsc.assemble_matrix_block(sh.J, bcs=[])
    A0.assemble()
    A1 = fem_petsc.create_matrix_block(sh.J)
    A1.zeroEntries()
    nw.assembler.matrix(A1)
    A1.assemble()
    A1.axpy(-1.0, A0)
    assert A1.norm() < 1e-12 * A0.norm()
    # added to what A holds (the condensed interior operator's part), as often as called
    A1.zeroEntries()
    A1.shift(1.0)
    for _ in range(2):
        nw.assembler.matrix(A1)
    A1.assemble()
    A1.axpy(-2.0, A0)
    A1.shift(-1.0)
    assert A1.norm() < 1e-12 * A0.norm()
    for obj in (b0, b1, A0, A1):
        obj.destroy()
    sh.destroy()
