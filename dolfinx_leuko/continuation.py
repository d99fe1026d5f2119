"""Continuation in the fluid load, each stage one solve.

The shell's fluid traction fields are ramped from a small fraction of their value to a target.

Rest-length bond springs resist a lateral load only by tilting, a tangent stiffness that is
nil at zero load, so a Newton solve under the full drag from untilted bonds fails; ramped in,
each stage starts where the bonds are already tilted. Used by the t0 equilibrium, the elastic
pre-load of the circle start and its first time step.
"""

from __future__ import annotations

from collections.abc import Callable

from dolfinx_leuko.stepping import Continuation

FLUID_FIELDS = ("traction_n", "traction_t", "fluid_force")


def ramp_fluid_load(shell, solve: Callable[[float], object], start: float = 1e-4,
                    stop: float = 1.0, growth: float = 3.0, max_cuts: int | None = None,
                    context: str = "fluid load ramp"):
    """Solve at fractions ``start`` → ``stop`` of the fluid load now in the shell's fields.

    After a success the fraction grows ``growth``-fold; after a failure (SolverError from
    ``solve(fraction)``) the state is restored and the fraction is the geometric mean of the
    last success and the failed one (:class:`~dolfinx_leuko.stepping.Continuation`), until
    ``max_cuts`` failures (None: until the fractions meet to 1e-9): then StepError. The
    fields hold the full load again on return or failure. Returns the last ``solve``'s result.
    """
    full = [shell.fields[n].x.array.copy() for n in FLUID_FIELDS]

    def stage(fraction):
        for n, a in zip(FLUID_FIELDS, full):
            shell.fields[n].x.array[:] = fraction * a
        return solve(fraction)

    ramp = Continuation(growth=growth, floor=1e-8, tol=1e-9, max_cuts=max_cuts,
                        context=context)
    try:
        return ramp.reach(shell, stage, stop, first=start, where=f"up to {stop:.3g} of the load")
    finally:
        for n, a in zip(FLUID_FIELDS, full):
            shell.fields[n].x.array[:] = a
