"""The estimate of a run's end and of the time left (dolfinx_leuko.io.progress)."""

import math
from types import SimpleNamespace

from mpi4py import MPI

import pytest

from dolfinx_leuko import log
from dolfinx_leuko.io.progress import RunProgress


def test_end_estimate_of_an_exponential_decay(monkeypatch):
    """N_edge = N0 exp(−k t) reaches N_bc at t_p = ln(N0/N_bc)/k: the estimate is exact for a
    constant rate; the time left is (end − t) at the wall-clock pace of the samples; once the
    run knows its end the estimate is that end."""
    log.configure(0)
    pr = RunProgress(MPI.COMM_SELF, tty=False, after_peeling=1.0, limit=12.0, every=1e9)
    N0, Nc, k = 1.0, 1e-4, 5.0
    wall = {"now": 0.0}
    monkeypatch.setattr("dolfinx_leuko.io.progress.time.perf_counter", lambda: wall["now"])
    sim = SimpleNamespace(end=None, t_p=None, bonds=SimpleNamespace(N_c=Nc))
    for t in (0.1, 0.2, 0.3):  # 2 s of wall time per 0.1 s simulated
        sim.t, sim.N_edge_prev, wall["now"] = t, N0 * math.exp(-k * t), 20.0 * t
        pr.update(sim, 0.1, 3.0)
    tp = math.log(N0 / Nc) / k
    end, left = pr.time_left(sim)
    assert end == pytest.approx(tp + 1.0, rel=1e-12)
    assert left == pytest.approx((tp + 1.0 - 0.3) * 20.0, rel=1e-12)
    sim.end = 2.5
    assert pr.time_left(sim)[0] == 2.5
    # a run whose bonds do not decay ends at time.limit
    pr2 = RunProgress(MPI.COMM_SELF, tty=False, after_peeling=1.0, limit=12.0, every=1e9)
    sim2 = SimpleNamespace(end=None, t_p=None, bonds=SimpleNamespace(N_c=Nc), N_edge_prev=N0)
    for t in (0.1, 0.2):
        sim2.t = t
        pr2.update(sim2, 0.1, 3.0)
    assert pr2.end_estimate(sim2) == 12.0


def test_quiet_shows_no_progress():
    log.configure(-1)
    try:
        assert not RunProgress(MPI.COMM_SELF, tty=False, after_peeling=1.0, limit=None).on
    finally:
        log.configure(0)
