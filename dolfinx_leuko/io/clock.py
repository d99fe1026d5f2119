"""The wall-clock and CPU time of a run, for its summary.

``cpu_time_s`` is the CPU time of every rank of the run's communicator, summed (all the
threads of each process: BLAS and MPI's progress included), since the clock started;
``wall_time_s`` is the elapsed real time. Their ratio is the number of cores kept busy.
"""

from __future__ import annotations

import time

from mpi4py import MPI


class Clock:
    """Started when made; :meth:`times` reads it (collective on ``comm``)."""

    def __init__(self):
        self.wall0 = time.perf_counter()
        self.cpu0 = time.process_time()

    def wall(self) -> float:
        """Seconds of real time since the start."""
        return time.perf_counter() - self.wall0

    def times(self, comm) -> dict[str, float]:
        """``{"wall_time_s", "cpu_time_s"}``; the CPU time summed over the ranks of ``comm``."""
        cpu = comm.allreduce(time.process_time() - self.cpu0, op=MPI.SUM)
        return {"wall_time_s": self.wall(), "cpu_time_s": cpu}
