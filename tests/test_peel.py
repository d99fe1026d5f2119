"""The peel scene: bonds at the trailing edge rupture in finite time, the edge advances,
its speed from eq 11 agrees with the level-set speed, and the times converge."""

from mpi4py import MPI

import numpy as np
import pytest

from dolfinx_leuko.params import make_parameters
from dolfinx_leuko.scenes.peel import simulate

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


def test_peeling_front():
    coarse = run(MPI.COMM_WORLD, 2e-6, 0.02)
    fine = run(MPI.COMM_WORLD, 1e-6, 0.01)
    for h in (coarse, fine):
        # N_b at the trailing edge reaches N_bc in finite time (the paper's t_p)
        assert h.first_rupture is not None and 1.0 < h.first_rupture < 3.5
        ls, v11, e = mean_speeds(h)
        # P_c moves monotonically inward once the edge has ruptured
        assert np.all(np.diff(e[np.isfinite(e)]) >= -1e-12)
        assert ls > 0
    # halving the zone elements (20 -> 10 nm) and the step limit changes t_p by < 1%
    assert abs(fine.first_rupture - coarse.first_rupture) < 0.01 * fine.first_rupture
    # V_p two ways (eq 11 and the speed of the N_bc level set), over the peeling phase
    ls, v11, _ = mean_speeds(fine)
    assert v11 == pytest.approx(ls, rel=0.01)


@pytest.mark.parallel
def test_peel_serial_equals_parallel():
    if MPI.COMM_WORLD.size == 1:
        pytest.skip("needs 2 ranks")
    a = run(MPI.COMM_WORLD, 4e-6, 0.04, t_end=3.0)
    b = run(MPI.COMM_SELF, 4e-6, 0.04, t_end=3.0)
    assert a.steps == b.steps
    assert a.first_rupture == pytest.approx(b.first_rupture, rel=1e-6)
