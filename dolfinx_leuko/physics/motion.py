"""How the cell moves along the wall (docs/model.md §7.4).

Its centroid, its rotation, the edges of its contact and the peeling velocity of eq 11.

Pure functions of the gathered, σ-sorted membrane and bond profiles (units of R_c, times in
s); the adhesion scene records them at every step.
"""

from __future__ import annotations

import math

import numpy as np


def centroid(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """The centroid of the area enclosed by the closed polygon (x, y) (either orientation)."""
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = 0.5 * cross.sum()
    return (float(((x + xn) * cross).sum() / (6.0 * area)),
            float(((y + yn) * cross).sum() / (6.0 * area)))


def rotation(reference: np.ndarray, x: np.ndarray, y: np.ndarray) -> float:
    """The membrane's rotation about its centroid (rad, in (−π, π]), from its material points.

    θ = arg Σ_k |Δs_k| exp(i(φ_k − Φ_k)): φ_k the polar angle of material point k about the
    centroid now, Φ_k (``reference``) its polar angle on the reference circle, so θ = 0 in
    the reference configuration and θ = α for it rotated rigidly by α (counter-clockwise
    positive: a cell rolling downstream, +x, over the wall below it turns clockwise). A
    deformed shape gives the mean rotation of its material points, weighted by arc length.
    """
    xc, yc = centroid(x, y)
    phi = np.arctan2(y - yc, x - xc)
    ds = np.hypot(np.roll(x, -1) - np.roll(x, 1), np.roll(y, -1) - np.roll(y, 1))
    z = np.sum(ds * np.exp(1j * (phi - reference)))
    return float(np.angle(z))


def unwrap(previous: float | None, angle: float) -> float:
    """``angle`` shifted by a multiple of 2π to within π of ``previous`` (a continuous θ(t))."""
    if previous is None:
        return angle
    return previous + (angle - previous + math.pi) % (2.0 * math.pi) - math.pi


def crossing(x: np.ndarray, N: np.ndarray, k_in: int, k_out: int, level: float) -> float:
    """Where N crosses ``level`` between the dofs k_in (N ≥ level) and k_out (N < level).

    Log-linear in N between the two (the decay of N is exponential in time and nearly so
    along the wall); linear where N at k_out is 0.
    """
    a, b = N[k_in], N[k_out]
    if b > 0.0 and a > 0.0:
        w = math.log(a / level) / math.log(a / b)
    else:
        w = (a - level) / max(a - b, 1e-300)
    w = min(max(w, 0.0), 1.0)
    return float(x[k_in] + w * (x[k_out] - x[k_in]))


def contact_edges(x_wall: np.ndarray, N: np.ndarray, bonded: np.ndarray,
                  level: float) -> tuple[float, float, int, int] | None:
    """(P_c, the leading edge, the trailing bonded dof, the step from it into the contact).

    ``bonded``: the contact's dofs (σ-sorted, one run, possibly across σ = ±π); the edges are
    the positions along the wall where N crosses ``level`` (N_bc) past its two ends, P_c the
    upstream one. None without bonds, or bonded all round.
    """
    n = len(N)
    idx = np.flatnonzero(bonded)
    starts = [k for k in idx if not bonded[(k - 1) % n]]
    ends = [k for k in idx if not bonded[(k + 1) % n]]
    if not starts or not ends:
        return None
    lo, hi = starts[0], ends[0]
    a = crossing(x_wall, N, lo, (lo - 1) % n, level)
    b = crossing(x_wall, N, hi, (hi + 1) % n, level)
    return (a, b, lo, 1) if a <= b else (b, a, hi, -1)


def peeling_velocity(x_wall: np.ndarray, N: np.ndarray, rate: np.ndarray, k: int,
                     towards: int) -> float:
    """V_p of eq 11 at the trailing bonded dof k: −(∂N_b/∂t)_kinetics / (∂N_b/∂s).

    s along the wall; ``rate`` = K+(N_l − N_b)(N_r − N_b) − K− N_b (eq 7). N_b varies
    exponentially across the front, so both derivatives are taken of ln N_b:
    V_p = −(rate/N_b) / (∂ ln N_b/∂s), ∂ ln N_b/∂s by the difference to the neighbour
    ``towards`` (±1, into the contact, where N_b grows): exact for a front N_b(s − V_p t) of
    exponential profile. Positive when the bonds decay and the trailing edge moves
    downstream; NaN where N_b does not change along the wall.
    """
    j = (k + towards) % len(N)
    dx = x_wall[j] - x_wall[k]
    if dx == 0.0 or N[j] <= 0.0 or N[k] <= 0.0 or N[j] == N[k]:
        return float("nan")
    return float(-(rate[k] / N[k]) / (math.log(N[j] / N[k]) / dx))


def _at(t: np.ndarray, f: np.ndarray, when: float) -> float:
    """The value of f at time ``when`` (linear between records)."""
    ok = np.isfinite(f)
    return float(np.interp(when, t[ok], f[ok])) if ok.any() else float("nan")


def _mean(t: np.ndarray, f: np.ndarray, t0: float, t1: float) -> float:
    """The time average of f over [t0, t1] (trapezoidal over the records in it)."""
    inside = (t >= t0) & (t <= t1) & np.isfinite(f)
    if inside.sum() < 2:
        return float("nan")
    ts, fs = t[inside], f[inside]
    return float(np.sum(0.5 * (fs[1:] + fs[:-1]) * np.diff(ts)) / (ts[-1] - ts[0]))


def settled_velocity(t: np.ndarray, x: np.ndarray, t0: float, t1: float,
                     tolerance: float = 0.1) -> float | None:
    """The velocity of x(t) over the second half of [t0, t1], if it has settled.

    Settled: the least-squares slopes over the two quarters of that half agree to
    ``tolerance`` (relative) and are positive (downstream). None otherwise.
    """
    mid = 0.5 * (t0 + t1)
    q = 0.5 * (mid + t1)
    slopes = []
    for a, b in ((mid, q), (q, t1)):
        inside = (t >= a) & (t <= b) & np.isfinite(x)
        if inside.sum() < 3:
            return None
        slopes.append(float(np.polyfit(t[inside], x[inside], 1)[0]))
    v1, v2 = slopes
    if v1 <= 0.0 or v2 <= 0.0 or abs(v2 - v1) > tolerance * max(v1, v2):
        return None
    return float(np.polyfit(t[(t >= mid) & (t <= t1)], x[(t >= mid) & (t <= t1)], 1)[0])


# the fraction of [t_p, t_e] at its end left out of the time mean of V_p and of the scale of
# motion.png's velocities: the last bonds' runaway (a few ms of a t_e − t_p of seconds)
RUNAWAY = 0.02


def summarise(t, xc, pc, theta, vp, radius: float, t_p: float | None,
              t_e: float | None) -> dict:
    """The motion after t_p (lengths and speeds in the units of xc, pc, radius; θ in rad).

    Measured: the displacement of the centroid and of P_c from t_p to t_e (or to the end),
    the rotation over it and the rolling fraction −R Δθ/Δx_c (1: rolling without slip, 0:
    sliding), the settled centroid velocity (:func:`settled_velocity`). The paper's: the
    mean of V_p (eq 11) over [t_p, t_e] and its estimate of the distance, V_p (t_e − t_p).
    With a t_e the mean leaves out the last ``RUNAWAY`` of [t_p, t_e]: the last bonds'
    runaway, where the front is no longer exponential and eq 11's V_p diverges (its
    ∂ ln N/∂x vanishes between the last two bonded dofs).
    """
    t, xc, pc, theta, vp = (np.asarray(a, dtype=float) for a in (t, xc, pc, theta, vp))
    out = {"displacement_tp_te": None, "displacement_tp_end": None,
           "trailing_edge_displacement_tp_end": None, "rotation_tp_end_deg": None,
           "rolling_fraction": None, "mean_peeling_velocity": None,
           "paper_displacement_estimate": None, "rolling_velocity": None}
    if t_p is None or t_p >= t[-1]:
        return out
    t1 = t[-1] if t_e is None else t_e
    dx = _at(t, xc, t1) - _at(t, xc, t_p)
    dth = _at(t, theta, t1) - _at(t, theta, t_p)
    v = _mean(t, vp, t_p, t1 if t_e is None else t_p + (1.0 - RUNAWAY) * (t1 - t_p))
    out.update({
        "displacement_tp_end": dx,
        "displacement_tp_te": dx if t_e is not None else None,
        "trailing_edge_displacement_tp_end": _at(t, pc, t1) - _at(t, pc, t_p),
        "rotation_tp_end_deg": math.degrees(dth),
        "rolling_fraction": -radius * dth / dx if dx != 0.0 else None,
        "mean_peeling_velocity": v,
        "paper_displacement_estimate": float(v * (t1 - t_p)) if math.isfinite(v) else None,
        "rolling_velocity": settled_velocity(t, xc, t_p, t1),
    })
    return {k: (None if isinstance(val, float) and not math.isfinite(val) else val)
            for k, val in out.items()}
