"""Dofs gathered by σ (one row per material point), the log-linear crossing, the CGS scales."""

import math

from mpi4py import MPI

import numpy as np
import pytest

from dolfinx_leuko.gather import gather_by_sigma
from dolfinx_leuko.params import make_parameters
from dolfinx_leuko.problems.bond_state import crossing_time
from dolfinx_leuko.scaling import Scaling


@pytest.mark.parallel
def test_gather_by_sigma_merges_cell_ends():
    """DG1-like data split over the ranks: a cell end holds two values; "max" keeps the larger
    (with its other columns), "mean" their mean, None every dof, sorted by σ."""
    comm = MPI.COMM_WORLD
    s_all = np.array([-1.0, -0.5, -0.5, 0.0, 0.0, 0.5 + 1e-14, 0.5, 1.0])
    N_all = np.array([1.0, 2.0, 4.0, 3.0, 3.0, 0.0, 6.0, 5.0])
    mine = np.arange(len(s_all))[comm.rank::comm.size]
    s, N, tag = gather_by_sigma(comm, s_all[mine], N_all[mine], mine, merge="max")
    assert np.allclose(s, [-1.0, -0.5, 0.0, 0.5, 1.0], atol=1e-12)
    assert np.array_equal(N, [1.0, 4.0, 3.0, 6.0, 5.0])
    assert tag[1] == 2 and tag[2] in (3, 4)  # the larger value's row; a tie: either
    _, m = gather_by_sigma(comm, s_all[mine], N_all[mine], merge="mean")
    assert np.allclose(m, [1.0, 3.0, 3.0, 3.0, 5.0])
    s, N = gather_by_sigma(comm, s_all[mine], N_all[mine])
    assert len(s) == len(s_all) and np.all(np.diff(s) >= 0)
    s, N = gather_by_sigma(comm, s_all[mine], N_all[mine], root=0)
    assert len(s) == (len(s_all) if comm.rank == 0 else 0)


def test_crossing_time_is_log_linear():
    """N = N0 e^{−kt} sampled at the step's ends: the crossing of N_c is exact."""
    k, n0, nc, t, dt = 2.0, 1e10, 1e9, 1.5, 0.5
    before, after = n0 * math.exp(-k * (t - dt)), n0 * math.exp(-k * t)
    assert crossing_time(t, dt, before, after, nc) == pytest.approx(math.log(n0 / nc) / k,
                                                                  rel=1e-12)
    assert crossing_time(t, dt, before, after, 0.5 * after) is None  # not crossed yet
    assert crossing_time(t, dt, after, before, nc) is None  # rising


def test_scaling_forces():
    """F = f τ_w R_c w, T = t τ_w R_c² w, F = f B/R_c² w; another τ_w scales the flow's."""
    p = make_parameters()
    sc = Scaling.from_parameters(p)
    R, w, tau = p.cell_radius, p.ring_width, p.wall_shear_stress
    assert sc.flow_force(2.0) == pytest.approx(2.0 * tau * R * w, rel=1e-15)
    assert sc.flow_torque(2.0) == pytest.approx(2.0 * tau * R**2 * w, rel=1e-15)
    assert sc.shell_force(2.0) == pytest.approx(2.0 * p.bending_stiffness / R**2 * w,
                                                rel=1e-15)
    half = sc.with_flow_stress(0.5 * tau)
    assert half.flow_force(2.0) == pytest.approx(0.5 * sc.flow_force(2.0), rel=1e-15)
    assert half.velocity == pytest.approx(0.5 * sc.velocity, rel=1e-15)
