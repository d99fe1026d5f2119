"""The step controller: snapshot/restore, the cut sequence, the give-up error, the growth."""

import math

import numpy as np
import pytest

from dolfinx_leuko.solvers import SolverError
from dolfinx_leuko.stepping import Arrays, Composite, Continuation, StepController, StepError


class FakeState:
    """An array a step changes; snapshot/restore counted."""

    def __init__(self):
        self.x = np.arange(5.0)
        self.snapshots = self.restores = 0

    def snapshot(self):
        self.snapshots += 1
        return self.x.copy()

    def restore(self, snap):
        self.restores += 1
        self.x[:] = snap


class FakeSolve:
    """Changes the state, then fails above ``limit`` (a residual history in the error)."""

    def __init__(self, state, limit):
        self.state, self.limit, self.tried = state, limit, []

    def __call__(self, dt):
        self.tried.append(dt)
        self.state.x += 100.0 * dt  # the state a failed step leaves behind
        if dt > self.limit:
            raise SolverError("Newton did not converge", history=[1.0, 0.5, 0.7 * dt],
                              context=f"fake step dt = {dt:g}")
        return f"ok at {dt:g}"


def test_cut_sequence_and_restore():
    state = FakeState()
    x0 = state.x.copy()
    solve = FakeSolve(state, limit=0.01)
    ctrl = StepController(dt=1.0, cut=0.25, max_cuts=12, context="fake")
    assert ctrl.attempt(state, solve, 1.0) == f"ok at {0.25**4:g}"
    assert solve.tried == [0.25**k for k in range(5)]
    assert ctrl.dt == 0.25**4 and ctrl.cuts == 4 and len(ctrl.reasons) == 4
    # each failed try put back exactly the state at the start, once snapshot
    assert state.snapshots == 1 and state.restores == 4
    np.testing.assert_array_equal(state.x, x0 + 100.0 * 0.25**4)


def test_gives_up_after_max_cuts_with_context_and_history():
    state = FakeState()
    x0 = state.x.copy()
    solve = FakeSolve(state, limit=0.0)  # every step fails
    ctrl = StepController(dt=1.0, cut=0.5, max_cuts=3, context="fake scene")
    with pytest.raises(StepError) as e:
        ctrl.attempt(state, solve, 1.0, where="from t = 2 s (step 7)")
    err = e.value
    assert isinstance(err, SolverError)
    assert solve.tried == [1.0, 0.5, 0.25, 0.125]  # max_cuts + 1 tries
    assert err.cuts == 4 and err.step == 0.125
    assert err.history == [1.0, 0.5, 0.7 * 0.125]  # the last failure's residuals
    msg = str(err)
    assert msg.startswith("fake scene: no step found from t = 2 s (step 7) after 4 cuts")
    assert "fake step dt = 0.125" in msg and "residual history" in msg
    np.testing.assert_array_equal(state.x, x0)  # restored before giving up
    assert ctrl.dt == 1.0  # the last accepted step is kept


def test_gives_up_below_min_step():
    state = FakeState()
    solve = FakeSolve(state, limit=0.0)
    ctrl = StepController(dt=1.0, cut=0.25, min_step=1e-3)
    with pytest.raises(StepError):
        ctrl.attempt(state, solve, 1.0)
    # no step below min_step is tried: 1, 1/4, ..., 1/4**4 ≈ 3.9e-3 (the next would be 9.8e-4)
    assert solve.tried == [0.25**k for k in range(5)]


def test_growth_capped_at_max_step_and_retarget():
    ctrl = StepController(dt=0.1, growth=1.5, max_step=0.2)
    assert ctrl.proposal() == pytest.approx(0.15)
    ctrl.dt = 0.15
    assert ctrl.proposal() == 0.2
    ctrl.dt = 1.0
    assert ctrl.retarget(10.0) == 1.5  # at most growth
    assert ctrl.retarget(1e-6) == 1.5 * 0.25  # at least cut
    assert ctrl.retarget(0.8) == 1.5 * 0.25 * 0.8


def test_proposed_anew_after_a_cut():
    """A callable step is proposed from the cut step (the peel scene's rule)."""
    state = FakeState()
    solve = FakeSolve(state, limit=0.05)
    ctrl = StepController(dt=0.2, cut=0.25, growth=1.5, max_step=0.3)
    ctrl.attempt(state, solve, lambda: min(0.25, ctrl.proposal()))
    # 0.25 (limited) fails -> dt = 0.0625, proposed 0.09375 fails -> 0.0234375 -> 0.03515625
    assert solve.tried == [0.25, 0.09375, 1.5 * 0.25 * 0.09375]
    assert ctrl.dt == solve.tried[-1]


def test_continuation_geometric_mean_and_growth():
    state = FakeState()
    done, tried = [0.0], []

    def solve(f):  # fails when the fraction jumps by more than 0.02
        tried.append(f)
        state.x += 1.0
        if f - done[0] > 0.02:
            raise SolverError("too far", history=[f])
        done[0] = f

    ramp = Continuation(growth=3.0, floor=1e-8, tol=1e-9, context="fake ramp")
    ramp.reach(state, solve, 0.05, first=1e-3)
    f1 = 1e-3
    f2 = 3.0 * f1
    f3 = 3.0 * f2
    f4 = 3.0 * f3  # 0.027
    g = math.sqrt(f4 * 0.05)  # 0.05 (grown 3x, at most the target) failed: the mean
    assert tried == [f1, f2, f3, f4, 0.05, g, 0.05]
    assert ramp.dt == 0.05 == done[0]
    assert ramp.cuts == 1
    # every failure put back the state: one increment per success
    assert state.x[0] == len(tried) - ramp.cuts


def test_continuation_gives_up_when_the_fractions_meet():
    state = FakeState()
    solve = FakeSolve(state, limit=0.02)
    ramp = Continuation(growth=3.0, floor=1e-8, tol=1e-9, context="fake ramp")
    with pytest.raises(StepError) as e:
        ramp.reach(state, solve, 0.1, first=1e-3)
    assert 0.02 - 1e-8 < ramp.dt <= 0.02 and e.value.step > 0.02


def test_continuation_to_each_target_and_give_up():
    state = FakeState()
    solve = FakeSolve(state, limit=0.02)
    ramp = Continuation(floor=1e-9, max_cuts=2, context="stiffening")
    ramp.reach(state, solve, 0.01)
    assert solve.tried == [0.01] and ramp.dt == 0.01
    with pytest.raises(StepError) as e:
        ramp.reach(state, solve, 1.0, where="to bonds at 1 of full")
    g1 = math.sqrt(0.01 * 1.0)
    assert solve.tried[1:] == [1.0, g1, math.sqrt(0.01 * g1)]
    assert "stiffening: no step found to bonds at 1 of full after 3 cuts" in str(e.value)
    assert ramp.dt == 0.01


def test_continuation_back_to_the_target_after_a_cut():
    """Without growth, a success at a cut value is followed by the target itself; the cuts
    count over the way to one target."""
    state = FakeState()
    solve = FakeSolve(state, limit=0.5)
    ramp = Continuation(floor=1e-9, max_cuts=2)
    ramp.reach(state, solve, 0.1)
    with pytest.raises(StepError):
        ramp.reach(state, solve, 1.0)
    g1 = math.sqrt(0.1 * 1.0)
    # 1 fails, its mean with 0.1 passes, 1 fails again, the mean with g1 (0.56) fails: 3 cuts
    assert solve.tried == [0.1, 1.0, g1, 1.0, math.sqrt(g1 * 1.0)]
    assert ramp.dt == g1


def test_arrays_and_composite():
    class F:
        def __init__(self, a):
            self.x = type("X", (), {"array": np.array(a, dtype=float)})()

    f, g = F([1.0, 2.0]), F([3.0])
    other = FakeState()
    st = Composite(Arrays(f, g), other)
    snap = st.snapshot()
    f.x.array[:] = 0.0
    g.x.array[:] = -1.0
    other.x[:] = 7.0
    st.restore(snap)
    np.testing.assert_array_equal(f.x.array, [1.0, 2.0])
    np.testing.assert_array_equal(g.x.array, [3.0])
    np.testing.assert_array_equal(other.x, np.arange(5.0))
