"""Adaptive steps: try a step, and on a SolverError put the state back, cut and try again.

One mechanism for the time steps of the scenes and the continuations in a load or stiffness
fraction (after the idea of FESTIM's ``Stepsize``): a :class:`StepController` holds the step,
its cut after a failure, its growth after a success and the limits, and raises a
:class:`StepError` (the context, where, the cuts, the last failure's residual history) when
it gives up. :class:`Continuation` is the same for a fraction raised to a target.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, TypeVar

from dolfinx_leuko.solvers import SolverError

T = TypeVar("T")


class State(Protocol):
    """What a step changes and a failed step puts back."""

    def snapshot(self) -> Any:
        """A copy of the state."""

    def restore(self, snap: Any) -> None:
        """Put back a :meth:`snapshot`."""


class Arrays:
    """The dof arrays of some functions (e.g. the bond density and anchors) as a State."""

    def __init__(self, *functions):
        self.functions = functions

    def snapshot(self) -> list:
        """Copies of the arrays."""
        return [f.x.array.copy() for f in self.functions]

    def restore(self, snap: list) -> None:
        """Put back a :meth:`snapshot`."""
        for f, a in zip(self.functions, snap):
            f.x.array[:] = a


class Composite:
    """Several states as one (snapshot and restore in the order given)."""

    def __init__(self, *parts: State):
        self.parts = parts

    def snapshot(self) -> list:
        """The parts' snapshots."""
        return [p.snapshot() for p in self.parts]

    def restore(self, snap: list) -> None:
        """Put back a :meth:`snapshot`."""
        for p, s in zip(self.parts, snap):
            p.restore(s)


class StepError(SolverError):
    """No step found: where, after how many cuts, the last step tried, the last failure."""

    def __init__(self, context: str, where: str, cuts: int, step: float, last: SolverError):
        self.where, self.cuts, self.step, self.last = where, cuts, step, last
        super().__init__(f"no step found{' ' + where if where else ''} after {cuts} cuts "
                         f"(the last step tried {step:.3g}): {last}",
                         history=getattr(last, "history", []), context=context)


@dataclass
class StepController:
    """An adaptive step: tried, cut by ``cut`` on a SolverError, grown by ``growth``.

    ``dt`` is the last accepted step. A failed step s is tried again at ``cut`` × s (the state
    restored first) unless that is below ``min_step`` or the step was cut ``max_cuts`` times:
    then :class:`StepError`. :meth:`proposal` is the next step after a success.
    """

    dt: float
    cut: float = 0.25
    growth: float = 1.5
    min_step: float = 0.0
    max_step: float = math.inf
    max_cuts: int | None = None
    context: str = ""
    on_cut: Callable[[float, SolverError], None] | None = None  # (the failed step, why)
    cuts: int = field(default=0, init=False)
    reasons: list = field(default_factory=list, init=False)

    def proposal(self) -> float:
        """``growth`` × the last step, at most ``max_step``."""
        return min(self.max_step, self.growth * self.dt)

    def retarget(self, ratio: float) -> float:
        """Scale the step by ``ratio`` kept within [cut, growth] (e.g. target/measured)."""
        self.dt *= min(self.growth, max(self.cut, ratio))
        return self.dt

    def cut_step(self, tried: float) -> float:
        """The step to try after ``tried`` failed."""
        return tried * self.cut

    def exhausted(self, tried: float, cut: float) -> bool:
        """Whether to give up rather than try ``cut`` after ``tried`` failed."""
        return (self.max_cuts is not None and self.cuts > self.max_cuts) or cut < self.min_step

    def attempt(self, state: State, solve: Callable[[float], T],
                step: float | Callable[[], float], where: str = "") -> T:
        """``solve(step)`` from ``state`` as it is now; returns its result, ``dt`` the step.

        After a SolverError the state is restored and the step cut (:meth:`cut_step`); a
        callable ``step`` proposes each try anew, after a cut from ``dt`` = the cut step.
        """
        self.cuts, self.reasons = 0, []
        return self._attempt(state, solve, step, where)

    def _attempt(self, state, solve, step, where):
        propose = step if callable(step) else None
        tried = propose() if propose else step
        snap = state.snapshot()
        while True:
            try:
                result = solve(tried)
            except SolverError as err:
                state.restore(snap)
                self.cuts += 1
                self.reasons.append(str(err)[:160])
                if self.on_cut is not None:
                    self.on_cut(tried, err)
                nxt = self.cut_step(tried)
                if self.exhausted(tried, nxt):
                    raise StepError(self.context, where, self.cuts, tried, err) from None
                if propose:
                    self.dt = nxt
                    tried = propose()
                else:
                    tried = nxt
                continue
            self.dt = tried
            return result


@dataclass
class Continuation(StepController):
    """A fraction (of a load, a stiffness) raised to a target by continuation.

    ``dt`` is the fraction reached. A failed fraction is cut to the geometric mean of the
    one reached (at least ``floor``) and itself; after a success the next is ``growth`` ×
    the one reached (None: the target), at most the target. Gives up after ``max_cuts``
    cuts on the way to one target, or when a cut comes within ``tol`` of the fraction reached.
    """

    dt: float = 0.0
    growth: float | None = None
    floor: float = 1e-8
    tol: float | None = None

    def cut_step(self, tried: float) -> float:
        """The geometric mean of the fraction reached (at least ``floor``) and ``tried``."""
        return math.sqrt(max(self.dt, self.floor) * tried)

    def exhausted(self, tried: float, cut: float) -> bool:
        """After ``max_cuts`` cuts, or when ``cut`` is within ``tol`` of the fraction reached."""
        return super().exhausted(tried, cut) or (self.tol is not None
                                                 and cut - self.dt < self.tol)

    def reach(self, state: State, solve: Callable[[float], T], target: float,
              first: float | None = None, where: str = "") -> T | None:
        """``solve(f)`` at fractions f up to ``target``; returns the last result.

        The first fraction is ``first`` (None: the target), at most the target; None is
        returned if the target was reached already.
        """
        self.cuts, self.reasons = 0, []
        step = target if first is None else min(target, first)
        result = None
        while self.dt < target:
            result = self._attempt(state, solve, step, where)
            step = target if self.growth is None else min(target, self.growth * self.dt)
        return result
