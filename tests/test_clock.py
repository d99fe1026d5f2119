"""The run clock of the summaries (dolfinx_leuko/io/clock.py): CPU time summed over ranks."""

import time

import pytest
from mpi4py import MPI

from dolfinx_leuko.io.clock import Clock


@pytest.mark.parallel
def test_cpu_time_counts_work_on_every_rank_and_not_waiting():
    """Each rank spins 0.3 s of CPU, then sleeps 0.3 s: the summed CPU time is about
    0.3 s per rank (not 0.6), the wall time at least 0.6 s."""
    comm = MPI.COMM_WORLD
    clock = Clock()
    t = time.process_time()
    while time.process_time() - t < 0.3:
        pass
    time.sleep(0.3)
    times = clock.times(comm)
    assert times["wall_time_s"] >= 0.6
    assert 0.3 * comm.size <= times["cpu_time_s"] < 0.5 * comm.size
