"""The cell's motion measures (physics.motion): centroid, rotation, contact edges, eq 11."""

import math

import numpy as np
import pytest

from dolfinx_leuko.physics import motion


def _ellipse(n=400, a=1.3, b=0.8):
    """Material points at reference angles Φ on an ellipse stretched along x (centre 0)."""
    phi = np.linspace(-math.pi, math.pi, n, endpoint=False)
    return phi, a * np.cos(phi), b * np.sin(phi)


def _turn(x, y, alpha, c=(0.0, 0.0)):
    ca, sa = math.cos(alpha), math.sin(alpha)
    return c[0] + ca * x - sa * y, c[1] + sa * x + ca * y


@pytest.mark.parametrize("alpha", [0.0, 0.3, -2.0, 3.1])
def test_rigid_rotation_and_translation_are_measured_exactly(alpha):
    """A stretched ring turned by α and moved by c: centroid c, rotation α (to round-off)."""
    phi, x, y = _ellipse()
    c = (7.5, 1.2)
    xr, yr = _turn(x, y, alpha, c)
    assert motion.centroid(xr, yr) == pytest.approx(c, abs=1e-12)
    assert motion.rotation(phi, xr, yr) == pytest.approx(alpha, abs=1e-12)
    # the other orientation of the polygon gives the same centroid
    assert motion.centroid(xr[::-1], yr[::-1]) == pytest.approx(c, abs=1e-12)


def test_rolling_without_slip_turns_by_distance_over_radius():
    """A circle of radius r rolled a distance d along the wall turns by −d/r (clockwise), and
    the unwrapped angle follows it past ±π."""
    phi = np.linspace(-math.pi, math.pi, 360, endpoint=False)
    r, theta = 1.0, None
    for d in np.linspace(0.0, 12.0, 61):  # almost two turns
        x, y = _turn(r * np.cos(phi), r * np.sin(phi), -d / r, (d, r))
        theta = motion.unwrap(theta, motion.rotation(phi, x, y))
        assert theta == pytest.approx(-d / r, abs=1e-12)


def test_crossing_is_exact_for_an_exponential_profile():
    x = np.array([0.0, 0.5])
    N = 2.0 * np.exp(-x / 0.3)
    assert motion.crossing(x, N, 0, 1, 1.0) == pytest.approx(0.3 * math.log(2.0), rel=1e-12)
    # linear where the outer value is zero
    assert motion.crossing(x, np.array([2.0, 0.0]), 0, 1, 1.0) == pytest.approx(0.25)


def test_contact_edges_across_the_seam_and_eq11_on_a_travelling_front():
    """A bonded run that crosses σ = ±π: its upstream edge is P_c, and eq 11 recovers the
    speed V of a front N(x − Vt) moving downstream from its kinetic rate −V ∂N/∂x."""
    n = 40
    x = np.linspace(-1.0, 1.0, n)  # along the wall, in σ order but the run wraps
    x = np.roll(x, 7)
    ell = 0.07  # an exponential front: N grows downstream as exp(x/ℓ)
    N = np.where(np.abs(x) < 0.5, np.exp(x / ell), 0.0)
    bonded = N > 0.5
    pc, front, k, towards = motion.contact_edges(x, N, bonded, 0.5)
    assert pc < front and x[k] == x[bonded].min()
    assert pc == pytest.approx(ell * math.log(0.5), rel=1e-12)  # log-linear: exact
    V = 3.7
    rate = -V * N / ell  # ∂N/∂t = −V ∂N/∂x in the contact
    assert motion.peeling_velocity(x, N, rate, k, towards) == pytest.approx(V, rel=1e-12)
    assert motion.contact_edges(x, N, np.zeros(n, dtype=bool), 0.5) is None


def test_summary_of_a_cell_rolling_then_coming_off():
    """A cell rolling without slip at V from t_p to t_e: the displacement V (t_e − t_p), the
    rolling fraction 1, the mean of eq 11's V_p equal to V and the paper's estimate equal to
    the displacement, although V_p diverges in the last bonds' runaway just before t_e (left
    out of the mean)."""
    V, R, t_p, t_e = 0.2, 4.0, 0.5, 6.0
    t = np.concatenate([np.linspace(0.0, t_e - 0.01, 600), np.linspace(t_e - 0.01, t_e, 200)])
    t = np.unique(t)
    x = V * np.clip(t - t_p, 0.0, None)
    vp = np.where(t >= t_p, V, 0.0)
    vp[t > t_e - 0.005] = 5e5  # the runaway: ∂ ln N/∂x → 0 between the last bonded dofs
    m = motion.summarise(t, 2.0 + x, x - 1.0, -x / R, vp, R, t_p, t_e)
    assert m["displacement_tp_te"] == pytest.approx(V * (t_e - t_p), rel=1e-9)
    assert m["rolling_fraction"] == pytest.approx(1.0, rel=1e-9)
    assert m["mean_peeling_velocity"] == pytest.approx(V, rel=1e-9)
    assert m["paper_displacement_estimate"] == pytest.approx(V * (t_e - t_p), rel=1e-9)
    # rolling at a steady V, it would also be settled
    assert m["rolling_velocity"] == pytest.approx(V, rel=1e-6)
