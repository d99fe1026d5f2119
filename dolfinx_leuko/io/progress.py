"""Progress of a long run: a bar on a terminal, a line every 10 s otherwise, and its ETA.

The end of an adhesion run is t_p + ``after_peeling`` (or ``time.end``), and t_p is not known
until it happens; before it the end is estimated from the decay of the trailing bonds: with
n(t) = ln N_b(P_c, t) falling at the rate it fell over the last steps, n reaches ln N_bc at

    t_p ≈ t + (n − ln N_bc) / (−dn/dt)

(the decay speeds up as the edge stretches, so the estimate is late rather than early). The
time left is that distance in simulated time at the wall-clock pace of the last steps.
Shown on rank 0, and not with ``-q``.
"""

from __future__ import annotations

import math
import time
from collections import deque

from dolfinx_leuko.log import logger, progress_wanted


def _clock(seconds: float | None) -> str:
    if seconds is None or not math.isfinite(seconds):
        return "?"
    s = int(round(seconds))
    if s >= 3600:
        return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"
    return f"{s // 60}:{s % 60:02d}"


class RunProgress:
    """Call :meth:`update` after every step and :meth:`close` at the end (every rank)."""

    def __init__(self, comm, tty: bool, after_peeling: float, limit: float | None,
                 every: float = 10.0, window: int = 20):
        self.on = comm.rank == 0 and progress_wanted()
        self.after_peeling, self.limit, self.every = after_peeling, limit, every
        self.samples: deque = deque(maxlen=window)  # (wall, t, ln N_edge)
        self.last_line = time.perf_counter()
        self.bar = None
        if self.on and tty:
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            self.bar = Progress(BarColumn(bar_width=16), TextColumn("{task.description}"),
                                TimeElapsedColumn(), TextColumn("left ~{task.fields[left]}"))
            self.task = self.bar.add_task("adhesion", total=None, left="?")
            self.bar.start()

    def end_estimate(self, sim) -> float | None:
        """The run's end: sim.end once known, else the estimated t_p + after_peeling."""
        if sim.end is not None:
            return sim.end
        if len(self.samples) < 2:
            return None
        (_, t0, n0), (_, t1, n1) = self.samples[0], self.samples[-1]
        rate = (n0 - n1) / (t1 - t0) if t1 > t0 else 0.0
        if rate <= 0.0:
            return self.limit
        tp = t1 + max(0.0, n1 - math.log(sim.bonds.N_c)) / rate
        end = tp + self.after_peeling
        return min(end, self.limit) if self.limit else end

    def time_left(self, sim) -> tuple[float | None, float | None]:
        """(estimated end in s of simulated time, estimated wall seconds left)."""
        end = self.end_estimate(sim)
        if end is None or len(self.samples) < 2:
            return end, None
        (w0, t0, _), (w1, t1, _) = self.samples[0], self.samples[-1]
        pace = (w1 - w0) / (t1 - t0) if t1 > t0 else math.inf
        return end, max(0.0, end - sim.t) * pace

    def update(self, sim, dt: float, contact_length_um: float) -> None:
        """After a step: the clock, Δt, L_c, t_p and the estimate of the time left."""
        if not self.on:
            return
        edge = sim.N_edge_prev if sim.N_edge_prev and sim.N_edge_prev > 0 else 1e-300
        self.samples.append((time.perf_counter(), sim.t, math.log(edge)))
        end, left = self.time_left(sim)
        tp = "-" if sim.t_p is None else f"{sim.t_p:.4f} s"
        msg = (f"t = {sim.t:.4f} s  dt = {dt:.2e} s  L_c = {contact_length_um:.3f} um  "
               f"t_p = {tp}")
        if self.bar is not None:
            total = end if end is not None and end > sim.t else None
            self.bar.update(self.task, description=msg, completed=sim.t, total=total,
                            left=_clock(left))
        elif time.perf_counter() - self.last_line > self.every:
            self.last_line = time.perf_counter()
            to = "" if end is None else f", end ~{end:.3g} s"
            logger.info(f"{msg}{to}, ~{_clock(left)} left")

    def close(self) -> None:
        """Remove the bar."""
        if self.bar is not None:
            self.bar.stop()
            self.bar = None
