"""The coupled adhesion problem: the condensed interior operator, balance laws on every step,
resume from a checkpoint, serial = parallel."""

import math
import subprocess
import sys
from pathlib import Path

from mpi4py import MPI

import numpy as np
import pytest

from dolfinx_leuko.coupling.interior import RingInterpolation
from dolfinx_leuko.problems.interior_operator import InteriorOperator
from dolfinx_leuko.runners.adhesion_diagnostics import wall_contact_length
from dolfinx_leuko.scene import Scene

ROOT = Path(__file__).resolve().parent.parent
# the t0 fixed point's tolerance (units R_c) in the scenes whose subject is not t0 and whose
# checks are far coarser than t0's precision: 4 pm, not the default 0.04 pm (below ~1e-6 R_c a
# shape change is the noise of the remeshed exterior flow, tests/test_study.py::TINY); t_p
# moves by ~3e-7 (relative), about 1 s less per t0. Not where two runs are compared to 1e-8
# (the resume tests): at this tolerance two processes' t0 states differed enough for the
# resume test's centroid speeds to differ by 1.2e-8 µm/s, over its limit of 1e-8.
T0_TOL = 1e-6


def polygon_moments(pts):
    """Area, ∫x², ∫y² of a counter-clockwise polygon (exact)."""
    x, y = pts[:, 0], pts[:, 1]
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    c = x * y1 - x1 * y
    area = 0.5 * c.sum()
    ixx = (c * (x**2 + x * x1 + x1**2)).sum() / 12.0
    iyy = (c * (y**2 + y * y1 + y1**2)).sum() / 12.0
    return area, ixx, iyy


@pytest.fixture(scope="module")
def disk_operator():
    if MPI.COMM_WORLD.rank != 0 and MPI.COMM_WORLD.size > 1:
        pytest.skip("the interior lives on rank 0")
    n = 48
    s = np.linspace(-math.pi, math.pi, n, endpoint=False)
    pts = np.column_stack([np.sin(s) * 1.2, -np.cos(s)])  # an ellipse-like polygon
    op = InteriorOperator(size=0.2)
    op.build(s, pts)
    return op, op.condensed(), pts


def _nodes(op):
    return op.V.tabulate_dof_coordinates()[op.bdofs, :2]


def test_interior_mesh_is_the_same_for_boundaries_apart_by_round_off():
    """The interior is meshed around the membrane's points snapped to the mesher's grid and
    its boundary vertices are then the points themselves: boundaries apart by round-off get
    the same interior vertices, each its own boundary exactly."""
    if MPI.COMM_WORLD.rank != 0 and MPI.COMM_WORLD.size > 1:
        pytest.skip("the interior lives on rank 0")
    s = np.linspace(-math.pi, math.pi, 48, endpoint=False)
    pts = np.column_stack([np.sin(s) * 1.2, -np.cos(s)])
    moved = pts * (1.0 + 1e-15 * np.random.default_rng(3).standard_normal(pts.shape))
    ops = []
    for p in (pts, moved):
        ops.append(InteriorOperator(size=0.2))
        ops[-1].build(s, p)
    x = [op._x_in for op in ops]
    inside = np.isnan(ops[0]._sigma_in)
    assert inside.sum() > 48
    assert np.array_equal(x[0][inside], x[1][inside])
    for op, p in zip(ops, (pts, moved)):
        on = np.flatnonzero(~np.isnan(op._sigma_in))
        order = np.argsort(op._sigma_in[on])
        assert np.array_equal(op._x_in[on][order], p[np.argsort(s)])


def test_interior_operator_rigid_modes_and_symmetry(disk_operator):
    op, C, _ = disk_operator
    D = C.matrix
    x = _nodes(op)
    scale = np.abs(D).max()
    for v in (np.tile([1.0, 0.0], (len(x), 1)), np.tile([0.0, 1.0], (len(x), 1)),
              np.column_stack([-x[:, 1], x[:, 0]])):
        assert np.abs(D @ v.ravel()).max() < 1e-12 * scale
    assert np.allclose(D, D.T, atol=1e-13 * scale)
    w = np.linalg.eigvalsh(D)
    assert w[3] > 1e-6 * w[-1] and w[0] > -1e-12 * w[-1]  # three rigid modes, else positive


def test_interior_operator_exact_stokes_power(disk_operator):
    """Two exact Stokes solutions in the P2/P1 space: a pure strain (p = 0) and
    u = (x², −2xy), p = 2μx: the dissipation vᵀDv = ∫ 2μ ε:ε dA exactly."""
    op, C, pts = disk_operator
    D = C.matrix
    x = _nodes(op)
    area, ixx, iyy = polygon_moments(pts)
    v = np.column_stack([x[:, 0], -x[:, 1]]).ravel()
    assert v @ D @ v == pytest.approx(4.0 * area, rel=1e-11)
    v = np.column_stack([x[:, 0] ** 2, -2 * x[:, 0] * x[:, 1]]).ravel()
    assert v @ D @ v == pytest.approx(2.0 * (8 * ixx + 2 * iyy), rel=1e-10)
    # and the interior field it reconstructs is the exact one
    u, _ = op.fields(v)
    xd = op.V.tabulate_dof_coordinates()[:, :2]
    ue = np.column_stack([xd[:, 0] ** 2, -2 * xd[:, 0] * xd[:, 1]])
    assert np.abs(u.x.array.reshape(-1, 2) - ue).max() < 1e-10


def test_interior_ale_move_keeps_the_operator_consistent(disk_operator):
    """After an ALE move the boundary follows the material points and D is still exact."""
    op = InteriorOperator(size=0.2)
    n = 40
    s = np.linspace(-math.pi, math.pi, n, endpoint=False)
    op.build(s, np.column_stack([np.sin(s), -np.cos(s)]))
    q = op.move(lambda ss: np.column_stack([1.3 * np.sin(ss), -0.8 * np.cos(ss)]))
    assert q > 0.2
    C = op.condensed()
    x = _nodes(op)
    pts = np.column_stack([1.3 * np.sin(op.boundary_sigma()), -0.8 * np.cos(op.boundary_sigma())])
    area, _, _ = polygon_moments(pts)
    v = np.column_stack([x[:, 0], -x[:, 1]]).ravel()
    assert v @ C.matrix @ v == pytest.approx(4.0 * area, rel=1e-11)


def test_ring_interpolation_is_p2():
    """Quadratics in σ within a cell are reproduced; weights sum to one everywhere."""
    v = np.linspace(-math.pi, math.pi, 13, endpoint=False)
    s = np.sort(np.concatenate([v, v + 0.5 * (v[1] - v[0])]))
    is_v = np.isin(s, v)
    it = RingInterpolation(s, is_v)
    q = np.linspace(-3.0, 2.5, 57)
    f = (s**2 - s)[:, None]
    assert np.allclose(it.evaluate(f, q)[:, 0], q**2 - q, atol=1e-12)
    _, w = it.weights(np.linspace(-math.pi, math.pi, 200))
    assert np.allclose(w.sum(axis=1), 1.0)


def _simulation(comm, steps, wall=None, **time_table):
    from dolfinx_leuko.runners import adhesion as A

    sc = Scene(kind="adhesion", name="t", parameters={"wall_shear_stress": 6.0},
               shape={"contact_length": "1.5 um"}, mesh={"edge": "40 nm", "margin": "0.3 um"},
               wall=wall or {}, time={"first_step": "0.01 s", **time_table})
    sim = A.Adhesion(comm, sc.physical(), sc.resolved())
    rows = []
    for _ in range(steps):
        info = sim.advance()
        rows.append(A.diagnostics(sim, info))
        sim.refresh_exterior()
    return sim, rows


def test_old_factor_reuse_reaches_the_direct_newton_solution():
    """One step solved twice from the same state: with an old LU factor preconditioning GMRES
    (the default) and with a fresh factorisation at every Newton iteration. Both converge to
    the same Newton tolerance, so the shapes agree to a millionth of the step's motion; the
    first needs fewer factorisations than Newton iterations."""
    sim, _ = _simulation(MPI.COMM_SELF, 3)
    newton, state = sim.shell.newton, sim._state
    snap = state.snapshot()
    sim._N_old, sim._x_old = sim.bonds.N.x.array.copy(), sim._shape()
    out = {}
    for reuse in (True, False):
        state.restore(snap)
        newton.reuse_factor = reuse
        f0, k0 = newton.factorisations, newton.krylov_solves
        res, _, x, move = sim._try_step(0.004, False)
        out[reuse] = (x, res.iterations, newton.factorisations - f0, newton.krylov_solves - k0,
                      move)
    newton.reuse_factor = True
    (xr, itr, fr, kr, move), (xd, itd, fd, kd, _) = out[True], out[False]
    assert kd == 0 and fd == itd  # without reuse: a factorisation per iteration
    assert kr >= 1 and fr < itr  # with reuse: GMRES on an old factor at least once
    assert move > 1e-5  # the step moves the membrane (units R_c) ...
    # ... and both solves land on the same shape, to a millionth of that motion
    assert np.abs(xr - xd).max() < 1e-6 * move
    sim.coupling.destroy()
    sim.shell.destroy()
    sim.flow.flow.destroy()


def test_midpoint_kinetics_are_second_order():
    """The same 0.032 s after a few steps, at fixed Δt = 8, 4, 2 ms, with the kinetics at the
    stretch of the step's start (explicit) and at its predicted middle (midpoint), the
    membrane by backward Euler. The change of N_b with Δt halves as Δt halves for the first
    (first order) and falls by 4 for the second (second order), and is smaller at every Δt;
    the membrane's shape converges too. With BDF2 for the membrane as well (the default) the
    shape's change falls by more than 2.2 a halving, and is 4-9 times smaller than with
    backward Euler."""
    from dolfinx_leuko.runners import adhesion as A

    sc = Scene(kind="adhesion", name="t", parameters={"wall_shear_stress": 6.0},
               shape={"contact_length": "1.5 um"},
               mesh={"edge": "40 nm", "margin": "0.3 um", "interior_tol": "0.4 um"},
               time={"first_step": "0.01 s", "shape_tol": "0.2 um"}, solver={"tol": 1e-6})
    sim = A.Adhesion(MPI.COMM_SELF, sc.physical(), sc.resolved())
    for _ in range(3):
        sim.advance()
    snap = sim._state.snapshot()
    N, x = {}, {}
    for scheme, kinetics in (("euler", "explicit"), ("euler", "midpoint"),
                             ("bdf2", "midpoint")):
        sim.scheme, sim.kinetics = scheme, kinetics
        for n in (4, 8, 16):
            sim._state.restore(snap)
            sim._previous = None
            dt = 0.032 / n
            for _ in range(n):  # the steps of Adhesion.advance, at a fixed Δt
                w_n = [f.x.array.copy() for f in sim.shell.w]
                sim._N_old, sim._x_old = sim.bonds.N.x.array.copy(), sim._shape()
                sim._try_step(dt, False)
                sim._previous = (w_n, dt)
            N[kinetics, scheme, n] = sim.bonds.N.x.array / (sim.bonds.data.initial * sim.R**2)
            x[kinetics, scheme, n] = sim._shape()
    sim.coupling.destroy()
    sim.shell.destroy()
    sim.flow.flow.destroy()

    def changes(f, *k):
        return [float(np.abs(f[(*k, a)] - f[(*k, b)]).max()) for a, b in ((4, 8), (8, 16))]

    ex, mid = changes(N, "explicit", "euler"), changes(N, "midpoint", "euler")
    assert 1.7 < ex[0] / ex[1] < 2.4  # first order
    assert 3.2 < mid[0] / mid[1] < 5.0  # second order
    assert mid[0] < 0.5 * ex[0] and mid[1] < 0.25 * ex[1]
    for k in ("explicit", "midpoint"):
        dx = changes(x, k, "euler")
        assert dx[1] < 0.8 * dx[0] and dx[0] < 1e-4  # units R_c: 0.4 nm
    eu, bdf = changes(x, "midpoint", "euler"), changes(x, "midpoint", "bdf2")
    assert bdf[1] < 0.45 * bdf[0]
    assert bdf[0] < 0.3 * eu[0] and bdf[1] < 0.15 * eu[1]


def test_bdf2_membrane_velocity_is_second_order():
    """A flow onset (τ_w 1 → 6) creeping for 1 ms on the viscous time, at fixed Δt = 1/4,
    1/8, 1/16 ms, with the membrane's velocity in the cytoplasm's term by backward Euler and
    by BDF2 (D, the traction and, over 1 ms, nearly the bonds fixed). The change of the shape
    with Δt halves as Δt halves with Euler and falls by about 4 with BDF2, and is smaller at
    every Δt."""
    from dolfinx_leuko.runners import adhesion as A

    sc = Scene(kind="adhesion", name="t",
               parameters={"wall_shear_stress": 6.0, "cytoplasm_viscosity": 100.0},
               shape={"contact_length": "1.5 um"},
               mesh={"edge": "40 nm", "margin": "0.3 um", "interior_tol": "0.4 um"},
               time={"first_step": "2e-4 s", "onset_from": 1.0, "shape_tol": "0.2 um"})
    sim = A.Adhesion(MPI.COMM_SELF, sc.physical(), sc.resolved())
    sim.start_flow()
    snap = sim._state.snapshot()
    x0 = sim._shape()
    x = {}
    for scheme in ("euler", "bdf2"):
        sim.scheme = scheme
        for n in (4, 8, 16):
            sim._state.restore(snap)
            sim._previous = None
            dt = 1e-3 / n
            for _ in range(n):  # the steps of Adhesion.advance, at a fixed Δt
                w_n = [f.x.array.copy() for f in sim.shell.w]
                sim._N_old, sim._x_old = sim.bonds.N.x.array.copy(), sim._shape()
                sim._try_step(dt, False)
                sim._previous = (w_n, dt)
            x[scheme, n] = sim._shape()
    sim.coupling.destroy()
    sim.shell.destroy()
    sim.flow.flow.destroy()

    def changes(k):
        return [float(np.abs(x[k, a] - x[k, b]).max()) for a, b in ((4, 8), (8, 16))]

    eu, bdf = changes("euler"), changes("bdf2")
    assert float(np.abs(x["bdf2", 16] - x0).max()) > 50 * eu[1]  # the cell creeps
    assert 1.7 < eu[0] / eu[1] < 2.4  # first order
    assert 3.2 < bdf[0] / bdf[1] < 5.0  # second order
    assert bdf[0] < 0.5 * eu[0] and bdf[1] < 0.25 * eu[1]


@pytest.mark.parallel
def test_balance_laws_on_every_step():
    """Exterior traction + bonds balance to solver tolerance and the area is kept, at every
    step; the trailing-edge bonds decay and bonds form under the membrane that the flow
    presses onto the wall (the bonded contact grows)."""
    sim, rows = _simulation(MPI.COMM_WORLD, 12)
    for r in rows:
        assert r["force_balance_residual"] < 1e-8
        assert r["area_error"] < 1e-12
    edge = [r["edge_density_ratio"] for r in rows]
    assert all(b < a for a, b in zip(edge, edge[1:]))
    assert rows[-1]["contact_length_um"] > 1.1 * rows[0]["contact_length_um"]
    sim.coupling.destroy()


def test_no_bond_forms_beyond_the_ligands():
    """The wall coated up to x = 0.8 µm (``wall.ligand_end``, 50 nm beyond the t0 contact):
    no bond forms at a membrane point whose anchor is beyond it, so the leading edge stays
    within one shell element (40 nm) of the end, while on the wall coated everywhere it runs
    on past it; upstream, the trailing edge hardly feels the end."""
    end, edge = 0.8, 0.04  # µm
    runs = {}
    for wall in ({}, {"ligand_end": f"{end} um"}):
        sim, rows = _simulation(MPI.COMM_SELF, 12, wall=wall)
        a = sim.bonds.anchor.x.array.reshape(-1, 2)[:, 0] * sim.R * 1e4
        runs[bool(wall)] = (rows, a, sim.bonds.N.x.array.copy())
        sim.coupling.destroy()
        sim.shell.destroy()
        sim.flow.flow.destroy()
    (free, _, _), (ended, anchor, N) = runs[False], runs[True]
    assert max(r["leading_edge_x_um"] for r in free) > end + 2 * edge
    assert all(r["leading_edge_x_um"] <= end + edge for r in ended)
    assert np.all(N[anchor > end + edge] == 0.0) and np.any(N[anchor > end - edge] > 0.0)
    assert ended[-1]["trailing_edge_x_um"] == pytest.approx(free[-1]["trailing_edge_x_um"],
                                                            abs=1e-3)


@pytest.mark.slow
def test_a_cell_rolls_off_the_end_of_the_ligands(tmp_path):
    """A 0.6 µm t0 contact on a wall whose ligands end 0.35 µm downstream of its middle: the
    leading edge cannot pass the end, the trailing bonds break after t_p, and the cell comes
    off once the trailing edge has reached the end (t_e: the onset of the last bonds'
    runaway); the balance laws hold to the last step, through that runaway."""
    if MPI.COMM_WORLD.size > 1:
        pytest.skip("serial")
    import csv
    import json

    end, edge = 0.35, 0.04  # µm
    scene = tmp_path / "s.toml"
    # coarse in time and in the flow's and interior's updates (the rolling is what is
    # tested, not its accuracy): 316 steps, 30 flow solves, 56 interior builds instead of
    # 422, 57 and 107 with max_log_change 0.3 and the default tolerances; t_p 0.4 %, t_e
    # 0.7 % and the displacements 0.1 % from those
    scene.write_text('kind = "adhesion"\nname = "off"\n[parameters]\n'
                     'initial_contact_length = "0.6 um"\n'
                     f'[wall]\nligand_end = "{end} um"\n'
                     f'[mesh]\nedge = "{1e3 * edge:g} nm"\nmargin = "0.6 um"\n'
                     'interior_tol = "20 nm"\n'
                     '[time]\nend = "10 s"\nfirst_step = "0.01 s"\nmax_log_change = 0.6\n'
                     'flow_tol = "40 nm"\n'
                     f'max_steps = 800\n[solver]\ntol = {T0_TOL}\n[output]\nfigures = false\n')
    r = subprocess.run([sys.executable, "-m", "dolfinx_leuko", "run", str(scene), "--out",
                        "out", "-q"], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    rows = list(csv.DictReader(open(tmp_path / "out" / "history.csv")))
    col = {k: np.array([float(x[k]) for x in rows]) for k in rows[0]}
    assert s["motion_regime"] == "detachment" and not s["stopped"]
    t_p, t_e = s["peeling_time_s"], s["detachment_time_s"]
    assert 0.0 < t_p < t_e <= col["t_s"][-1] and col["contact_length_um"][-1] == 0.0
    assert np.all(col["contact_length_um"][:-1] > 0.0)
    assert col["leading_edge_x_um"].max() <= end + edge
    # the trailing edge ends at the end of the ligands: the contact shrank to nothing there;
    # t_e is the onset of the last bonds' runaway, in the last 0.1 µm of the contact
    assert abs(col["trailing_edge_x_um"][-1] - end) < edge
    assert end - 0.1 < np.interp(t_e, col["t_s"], col["trailing_edge_x_um"]) <= end + edge
    assert "runaway" in s["detachment_criterion"]
    # the centroid travelled with the contact, rolling without slip
    assert s["displacement_tp_te_um"] == pytest.approx(
        s["trailing_edge_displacement_tp_end_um"], rel=0.1)
    assert 0.8 < s["rolling_fraction"] < 1.2
    assert col["force_balance_residual"].max() < 1e-8 and col["area_error"].max() < 1e-12


@pytest.mark.parallel
def test_adhesion_serial_equals_parallel():
    if MPI.COMM_WORLD.size == 1:
        pytest.skip("needs 2 ranks")
    _, a = _simulation(MPI.COMM_WORLD, 6)
    _, b = _simulation(MPI.COMM_SELF, 6)
    for ra, rb in zip(a, b):
        assert ra["t_s"] == pytest.approx(rb["t_s"], rel=1e-9)
        for k in ("edge_density_ratio", "contact_length_um", "shape_ratio", "drag_force_dyn",
                  "centroid_x_um", "trailing_edge_x_um", "leading_edge_x_um"):
            assert ra[k] == pytest.approx(rb[k], rel=1e-6), k
        assert ra["rotation_deg"] == pytest.approx(rb["rotation_deg"], abs=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("kinetics", ["explicit", "midpoint"])
def test_resume_gives_the_same_run(tmp_path, kinetics):
    """A run stopped after 5 steps and resumed from its checkpoint follows the same path as
    the run that was not stopped (to 1e-8); with the midpoint kinetics the checkpoint carries
    the last step's start, which the first step after the resume extrapolates from."""
    if MPI.COMM_WORLD.size > 1:
        pytest.skip("serial")
    scene = tmp_path / "s.toml"
    scene.write_text('kind = "adhesion"\nname = "r"\n[shape]\ncontact_length = "1.5 um"\n'
                     '[mesh]\nedge = "40 nm"\nmargin = "0.3 um"\n[time]\nfirst_step = "0.01 s"'
                     f'\nmax_steps = 10\nkinetics = "{kinetics}"\n[output]\nfigures = false\n')

    def leuko(*args):
        r = subprocess.run([sys.executable, "-m", "dolfinx_leuko", "run", *args],
                           capture_output=True, text=True, cwd=tmp_path)
        assert r.returncode == 0, r.stderr[-2000:]

    leuko(str(scene), "--out", "full")
    leuko(str(scene), "--out", "part", "--set", "time.max_steps=5")
    leuko("--resume", "part", "--set", "time.max_steps=10")
    import csv

    assert not list((tmp_path / "full").glob("*.png"))  # output.figures = false
    full = list(csv.DictReader(open(tmp_path / "full" / "history.csv")))
    part = list(csv.DictReader(open(tmp_path / "part" / "history.csv")))
    assert len(full) == len(part) == 11
    for a, b in zip(full, part):
        for k in ("t_s", "edge_density_ratio", "contact_length_um", "height_um",
                  "centroid_x_um", "rotation_deg"):
            assert float(a[k]) == pytest.approx(float(b[k]), rel=1e-8, abs=1e-12), k
        # the measured speeds difference against the last record, which the checkpoint
        # keeps (without it the first speed after the resume is NaN); a difference quotient
        # of positions equal to 1e-12 µm over ms steps is equal to ~1e-9 µm/s
        for k in ("centroid_speed_um_s", "trailing_edge_speed_um_s"):
            assert float(a[k]) == pytest.approx(float(b[k]), abs=1e-8, nan_ok=True), k


def _peeling_time(tau_w, K_ts=3.96):
    from dolfinx_leuko.runners import adhesion as A

    sc = Scene(kind="adhesion", name="t",
               parameters={"wall_shear_stress": tau_w, "transition_stiffness": K_ts},
               shape={"contact_length": "1.5 um"}, mesh={"edge": "40 nm", "margin": "0.3 um"},
               time={"first_step": "0.01 s", "max_log_change": 0.3},
               solver={"tol": T0_TOL})
    sim = A.Adhesion(MPI.COMM_WORLD, sc.physical(), sc.resolved())
    while sim.t_p is None and sim.step < 400:
        sim.advance()
        sim.refresh_exterior()
    bonded = A.diagnostics(sim, {})["contact_length_um"]
    wall = wall_contact_length(sim.shell, sim.setup.bond_length) * sim.R * 1e4
    sim.coupling.destroy()
    return sim.t_p, bonded, wall


@pytest.mark.slow
def test_peeling_time_trends():
    """The paper's trends: t_p falls as τ_w rises and as K_ts falls (a faster slip bond);
    the contact at t_p, bonded and touching the wall, grows with τ_w (Fig 9b)."""
    (t3, b3, c3), (t9, b9, c9) = _peeling_time(3.0), _peeling_time(9.0)
    t9_slip, _, _ = _peeling_time(9.0, K_ts=3.90)
    assert t3 is not None and t9 is not None and t9_slip is not None
    assert t3 > 1.5 * t9 > 1.5 * t9_slip
    assert b9 > 1.2 * b3
    assert c9 > 1.2 * c3


def _onset(mu_c, t_end):
    """A flow onset (τ_w 1 → 6 at t0): the shape ratio H_c/W_c(t) up to ``t_end``."""
    from dolfinx_leuko.runners import adhesion as A

    sc = Scene(kind="adhesion", name="t",
               parameters={"wall_shear_stress": 6.0, "cytoplasm_viscosity": mu_c},
               shape={"contact_length": "1.5 um"}, mesh={"edge": "40 nm", "margin": "0.3 um"},
               time={"first_step": "2e-4 s", "max_step": "5e-4 s", "onset_from": 1.0})
    sim = A.Adhesion(MPI.COMM_WORLD, sc.physical(), sc.resolved())
    rows = [A.diagnostics(sim, {})]
    sim.start_flow()
    rows.append(A.diagnostics(sim, {}))
    while sim.t < t_end:
        rows.append(A.diagnostics(sim, sim.advance()))
        sim.refresh_exterior()
    sim.coupling.destroy()
    return rows


def test_flow_onset_creeps_on_the_viscous_time():
    """After a step in τ_w the drag jumps by τ_w/τ_w0 on the t0 shape and the cell creeps at a
    rate set by μ_c: over times too short for the bond kinetics, H_c/W_c of a cell twice as
    viscous at 2t equals that of the first at t (the interior is Stokes flow)."""
    a, b = _onset(100.0, 1.0e-3), _onset(200.0, 2.0e-3)
    assert a[1]["drag_force_dyn"] / a[0]["drag_force_dyn"] == pytest.approx(6.0, rel=1e-4)
    assert a[0]["force_balance_residual"] < 1e-8 and a[1]["force_balance_residual"] > 0.5
    for r in a[2:] + b[2:]:
        assert r["force_balance_residual"] < 1e-8 and r["area_error"] < 1e-12

    def ratio(rows, t):
        return np.interp(t, [r["t_s"] for r in rows[1:]], [r["shape_ratio"] for r in rows[1:]])

    hw0 = a[0]["shape_ratio"]
    for t in (5e-4, 1e-3):
        change = ratio(a, t) - hw0
        assert change < -2e-4  # the cell flattens
        assert abs(ratio(b, 2 * t) - ratio(a, t)) < 0.05 * abs(change)
