"""The peel scene: bonds at the trailing edge rupture in finite time, the edge advances,
its speed from eq 11 agrees with the level-set speed, and the times converge."""

import math

from mpi4py import MPI

import numpy as np
import pytest

from dolfinx_leuko.params import make_parameters
from dolfinx_leuko.problems.adhered_ring import AdhesionSetup, solve_adhered_ring
from dolfinx_leuko.problems.shell import ShellMaterial
from dolfinx_leuko.runners.peel import simulate, softest_eigenvalue

P = make_parameters()


def run(comm, edge, max_change, t_end=3.5):
    return simulate(comm, P, 2e-4, 2e-3, edge, t_end, max_change=max_change)


def mean_speeds(h):
    t = np.array(h.t)
    e = np.array([np.nan if v is None else v for v in h.edge])
    v = np.array([np.nan if x is None else x for x in h.speed_eq11])
    m = (t > h.first_rupture + 0.3) & np.isfinite(v) & np.isfinite(e)
    ti, ei, vi = t[m], e[m], v[m]
    level_set = (ei[-1] - ei[0]) / (ti[-1] - ti[0])
    eq11 = np.trapezoid(vi, ti) / (ti[-1] - ti[0])
    return level_set, eq11, e[t > h.first_rupture]


@pytest.mark.slow
def test_peeling_front():
    # the peel scene's zone elements (20 nm) and step limit, and both refined by √2
    coarse = run(MPI.COMM_WORLD, 2e-6, 0.02)
    fine = run(MPI.COMM_WORLD, 2e-6 / math.sqrt(2.0), 0.02 / math.sqrt(2.0))
    for h in (coarse, fine):
        # N_b at the trailing edge reaches N_bc in finite time (the paper's t_p)
        assert h.first_rupture is not None and 1.0 < h.first_rupture < 3.5
        ls, v11, e = mean_speeds(h)
        # P_c moves monotonically inward once the edge has ruptured
        assert np.all(np.diff(e[np.isfinite(e)]) >= -1e-12)
        assert ls > 0
    # refining the zone elements (20 -> 14 nm) and the step limit by √2 changes t_p by
    # < 0.5 % (measured 0.16 %; halving both, to 10 nm, changes it by 0.25 %)
    assert abs(fine.first_rupture - coarse.first_rupture) < 0.005 * fine.first_rupture
    # V_p two ways (eq 11 and the speed of the N_bc level set), over the peeling phase
    ls, v11, _ = mean_speeds(fine)
    assert v11 == pytest.approx(ls, rel=0.01)


@pytest.mark.slow
def test_detachment_is_the_runaway():
    # 0.25 dyn/cm pulls the ring off (scenes/peel.toml); coarse zone (40 nm) and steps
    # (max_change 0.06: 2793 steps instead of 4169 at 0.04, the detachment time 0.27 % later)
    # for speed: the convergence of the detachment time under refinement is benchmarks/peel.py
    h = simulate(MPI.COMM_WORLD, P, 2e-4, 0.25, 4e-6, 10.0, max_change=0.06)
    assert not h.stopped and h.fronts_meet is not None
    assert h.first_rupture < 0.5 * h.detachment  # not the first rupture
    # the onset of the runaway: the bonds left reach L_b, then 2 L_b and 4 L_b, then the
    # fronts meet, all within a fraction of a per cent of the detachment time
    for later in (h.runaway_time(2.0), h.runaway_time(4.0), h.fronts_meet):
        assert h.detachment <= later < h.detachment * 1.002
    t = np.array(h.t)
    bonded = np.array(h.bonded_length)
    assert bonded[t < h.detachment].min() > 0.01  # ~40 nm of bonds are left at the onset
    # the pull keeps the membrane out of the formation range: the bond total only falls
    # (stretched bonds, K+ ~ e^{-700} K+0, must not re-form: see test_kinetics)
    assert np.all(np.diff(h.bonds_total) <= 0.0)


def test_softest_eigenvalue():
    # the limit-point indicator of a stop: inverse iteration on the shell's tangent stiffness
    # gives its eigenvalue of smallest modulus (checked against a dense eigensolve)
    setup = AdhesionSetup.from_parameters(P, 2e-4, fine=4e-6 / P.cell_radius, fine_zone=True,
                                          body_load=(0.0, 0.05), repulsion_stiffness=1e6)
    shell = solve_adhered_ring(MPI.COMM_SELF, ShellMaterial.from_parameters(P),
                               P.reference_area / P.cell_radius**2, setup)
    lam = softest_eigenvalue(shell)
    A = shell.ksp.getOperators()[0]
    dense = A.convert("dense").getDenseArray()
    shell.destroy()
    ev = np.sort(np.abs(np.linalg.eigvals(dense)))
    # the two softest modes (symmetric and antisymmetric) are 0.1 % apart, the next 13 %
    # above: inverse iteration lands on the pair, slowly between its two members
    assert ev[2] > 1.1 * ev[0]
    assert lam == pytest.approx(ev[0], rel=0.01)


@pytest.mark.parallel
def test_peel_serial_equals_parallel():
    if MPI.COMM_WORLD.size == 1:
        pytest.skip("needs 2 ranks")
    a = run(MPI.COMM_WORLD, 4e-6, 0.04, t_end=3.0)
    b = run(MPI.COMM_SELF, 4e-6, 0.04, t_end=3.0)
    assert a.steps == b.steps
    assert a.first_rupture == pytest.approx(b.first_rupture, rel=1e-6)
