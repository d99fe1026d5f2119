"""Continuation in the fluid load: the shell's fluid traction fields ramped from a small
fraction of their value to a target, each stage one solve.

Rest-length bond springs resist a lateral load only by tilting, a tangent stiffness that is
nil at zero load, so a Newton solve under the full drag from untilted bonds fails; ramped in,
each stage starts where the bonds are already tilted. Used by the t0 equilibrium, the elastic
pre-load of the circle start and its first time step.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from dolfinx_leuko.solvers import SolverError

FLUID_FIELDS = ("traction_n", "traction_t", "fluid_force")


def ramp_fluid_load(shell, solve: Callable[[float], object], start: float = 1e-4,
                    stop: float = 1.0, growth: float = 3.0, max_cuts: int | None = None):
    """Solve at fractions ``start`` → ``stop`` of the fluid load now in the shell's fields.

    After a success the fraction grows ``growth``-fold; after a failure (SolverError from
    ``solve(fraction)``) the state is restored and the fraction is the geometric mean of the
    last success and the failed one, until ``max_cuts`` failures (None: until the fractions
    meet to 1e-9). The fields hold the full load again on return or failure. Returns the last
    ``solve``'s result.
    """
    full = [shell.fields[n].x.array.copy() for n in FLUID_FIELDS]
    done, scale, cuts = 0.0, start, 0
    try:
        while True:
            target = min(stop, scale)
            snap = shell.snapshot()
            for n, a in zip(FLUID_FIELDS, full):
                shell.fields[n].x.array[:] = target * a
            try:
                res = solve(target)
            except SolverError:
                shell.restore(snap)
                cuts += 1
                scale = math.sqrt(max(done, 1e-8) * target)
                if (max_cuts is not None and cuts > max_cuts) or scale - done < 1e-9:
                    raise
                continue
            done = target
            if done >= stop:
                return res
            scale = min(stop, growth * target)
    finally:
        for n, a in zip(FLUID_FIELDS, full):
            shell.fields[n].x.array[:] = a
