"""Ctrl-C and SIGTERM as a request to stop at the end of the step (and write a checkpoint).

Slurm's time limit and ``kill`` send SIGTERM, a terminal's Ctrl-C sends SIGINT. Inside
:func:`stop_on_signal` either one only sets a flag; the time loop asks :meth:`Stop.requested`
after each step, all ranks together (one collective), so that every rank stops after the
same step and the checkpoint is consistent. A second Ctrl-C stops at once, as usual. (gmsh's
API puts back SIGINT's default action when it starts, unless it is started with
``interruptible=False``, as the meshers here do.)
"""

from __future__ import annotations

import contextlib
import signal
import threading

from mpi4py import MPI


class Stop:
    """The signal received, if any."""

    def __init__(self):
        self.signum: int | None = None

    @property
    def name(self) -> str | None:
        """``SIGINT`` or ``SIGTERM`` once one arrived."""
        return None if self.signum is None else signal.Signals(self.signum).name

    def requested(self, comm) -> bool:
        """Whether any rank received a signal (collective); the signal is then known on all."""
        got = comm.allreduce(self.signum or 0, op=MPI.MAX)
        if got and self.signum is None:
            self.signum = got
        return bool(got)


@contextlib.contextmanager
def stop_on_signal():
    """A :class:`Stop` that SIGINT and SIGTERM set while the block runs (main thread only)."""
    stop = Stop()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def handler(signum, frame):
        if stop.signum == signal.SIGINT and signum == signal.SIGINT:
            raise KeyboardInterrupt  # the second Ctrl-C
        stop.signum = signum

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for s, h in old.items():
            signal.signal(s, h)
