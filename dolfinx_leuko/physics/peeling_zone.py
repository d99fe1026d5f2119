"""The active peeling zone δ (Fig 2a, 2c; Fig 9a) on a bond profile, and its load.

The paper: δ is the "active peeling region … near the trailing edge", from the trailing edge
P_c (X = 0) to "X = δ … the end point of the peeling zone, at which the membrane surface is
tangential to the substrate with zero-bond stretch or compression". One rule, used by every
scene and by the kinetic closures (:mod:`dolfinx_leuko.closure`):

    δ = x(σ_0) − x(σ_c),

σ_c the trailing end of the bonded contact (the first material point with N_b above N_bc),
σ_0 the first zero of the bond stretch ξ(σ) inward from it, ξ linear between the points
(so δ does not move in steps of the mesh); lengths are horizontal (along the wall), as the
contact length L_c is. δ = 0 when the trailing bond is not stretched.

The paper's balance in δ (Discussion: F_s = f_x, f_x = A_c N_b f_b sin(θ + φ), and the fluid
torque T_z about O balanced by the δ-zone bonds, "the torque generated beyond the δ zone was
neglected") gives the load the δ-zone bonds share:

    F_h = F_s,   F_v = T_z / (x_O − x_δ),   F_b = √(F_h² + F_v²),   θ_b = atan(F_v / F_h),

x_O the pivot O (the projection of the centroid on the wall), x_δ the bond-weighted centre of
δ; θ_b is the balance angle of the bond force resultant (the paper's θ).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PeelingZone:
    """δ on a profile sorted by σ: material bounds, current x bounds, bonds and their centre.

    Attributes:
        first: index of the first bonded point (σ_c).
        sigma_start, sigma_end: σ_c and σ_0 (reference coordinate).
        x_start, x_end: their current x.
        bonds: ∫_δ N_b dσ (bonds per unit width; the density's units times length's).
        centre: the bond-weighted mean x over δ.
    """

    first: int
    sigma_start: float
    sigma_end: float
    x_start: float
    x_end: float
    bonds: float
    centre: float

    @property
    def length(self) -> float:
        """δ, along the wall."""
        return self.x_end - self.x_start

    def contains(self, sigma: np.ndarray) -> np.ndarray:
        """Material points inside δ (closed interval in σ)."""
        return (sigma >= self.sigma_start - 1e-12) & (sigma <= self.sigma_end + 1e-12)


def piecewise_linear_integral(s: np.ndarray, f: np.ndarray, a: float, b: float,
                              g: np.ndarray | None = None) -> float:
    """∫_a^b f dσ, or ∫_a^b f g dσ, of f, g piecewise linear on the points s (exact).

    s sorted, a ≤ b inside [s_0, s_end] (0 if b ≤ a); the points of s between a and b and
    the ends a, b (f, g interpolated there) split [a, b] into intervals of length h with end
    values f_0, f_1 and g_0, g_1, on which

        ∫ f dσ = h (f_0 + f_1)/2,    ∫ f g dσ = h (2 f_0 g_0 + f_0 g_1 + f_1 g_0 + 2 f_1 g_1)/6.
    """
    if b <= a:
        return 0.0
    grid = np.concatenate([[a], s[(s > a) & (s < b)], [b]])
    h = np.diff(grid)
    u = np.interp(grid, s, f)
    if g is None:
        return float(np.sum(0.5 * (u[1:] + u[:-1]) * h))
    v = np.interp(grid, s, g)
    return float(np.sum(h * (2 * u[:-1] * v[:-1] + u[:-1] * v[1:] + u[1:] * v[:-1]
                             + 2 * u[1:] * v[1:]) / 6.0))


def peeling_zone(s: np.ndarray, x: np.ndarray, xi: np.ndarray, N: np.ndarray,
                 bonded: np.ndarray, fraction: float | None = None) -> PeelingZone | None:
    """δ of a profile (σ sorted, one entry per material point); None if nothing is bonded.

    Args:
        s: σ.
        x: current x of the membrane.
        xi: bond stretch.
        N: bond density.
        bonded: the bonded contact (a contiguous run of points).
        fraction: instead of the zero of ξ, δ as this fraction of the contact length L_c
            (a sensitivity study of the rule; the paper gives δ/L_c ≈ 2-4 %, Fig 9a).
    """
    idx = np.flatnonzero(bonded)
    if not len(idx):
        return None
    k0, k1 = int(idx[0]), int(idx[-1])
    if fraction is not None:
        target = x[k0] + fraction * (x[k1] - x[k0])
        xs = np.maximum.accumulate(x[k0:k1 + 1])  # x increases along the contact
        end = float(np.interp(target, xs, s[k0:k1 + 1]))
    else:
        end = _first_fall(s, xi, k0, k1)
    start = float(s[k0])
    xa, xb = float(x[k0]), float(np.interp(end, s, x))
    n = piecewise_linear_integral(s, N, start, end)
    centre = piecewise_linear_integral(s, N, start, end, x) / n if n > 0 else xa
    return PeelingZone(k0, start, end, xa, xb, n, centre)


def balance_load(drag: float, torque: float, pivot_x: float, zone: PeelingZone,
                 length_unit: float = 1.0) -> tuple[float, float, float]:
    """(F_h, F_v, θ_b in degrees): the load the δ-zone bonds carry in the paper's balance.

    ``drag`` F_s and ``torque`` T_z (about O) in any consistent units; ``pivot_x`` and the
    zone's x in units of ``length_unit`` (the arm is converted to the torque's length unit).
    The arm x_O − x_δ is kept above a tenth of δ (it is a cell radius in practice).
    """
    arm = max(pivot_x - zone.centre, 0.1 * max(zone.length, 1e-12)) * length_unit
    fh, fv = abs(drag), abs(torque) / arm
    return fh, fv, math.degrees(math.atan2(fv, fh))


def centroid_x(xy: np.ndarray) -> float:
    """The x of the centroid of a closed polygon (rows of x, y)."""
    x, y = xy[:, 0], xy[:, 1]
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    c = x * y1 - x1 * y
    return float(((x + x1) * c).sum() / (3.0 * c.sum()))


def contact_run(s: np.ndarray, bonded: np.ndarray) -> np.ndarray:
    """The contact: the unbroken run of bonded dofs (sorted by σ) around σ = 0.

    Isolated patches that form where the membrane crosses the bond length elsewhere join it
    only when they connect.
    """
    out = np.zeros_like(bonded)
    if not bonded.any():
        return out
    k = int(np.argmin(np.abs(s)))
    if not bonded[k]:
        near = np.flatnonzero(bonded)
        k = int(near[np.argmin(np.abs(s[near]))])
    lo = k
    while lo > 0 and bonded[lo - 1]:
        lo -= 1
    hi = k
    while hi < len(s) - 1 and bonded[hi + 1]:
        hi += 1
    out[lo:hi + 1] = True
    return out


def _first_fall(s: np.ndarray, f: np.ndarray, k0: int, k1: int) -> float:
    """σ of the first fall of f through 0 inward from k0 (f linear between the points).

    σ_k1 if f does not fall, σ_k0 if f ≤ 0 there.
    """
    if f[k0] <= 0:
        return float(s[k0])
    for k in range(k0 + 1, k1 + 1):
        if f[k] <= 0:
            return float(s[k - 1] + f[k - 1] / (f[k - 1] - f[k]) * (s[k] - s[k - 1]))
    return float(s[k1])


def zone_rules(s: np.ndarray, x: np.ndarray, y: np.ndarray, xi: np.ndarray, N: np.ndarray,
               bonded: np.ndarray, bond_length: float, rest_density: float) -> dict:
    """δ of one profile by the readings of the paper's words a run can be measured with.

    A sensitivity study of δ's rule: each entry is a length along the wall (x's units) from
    the trailing end σ_c of the bonded contact, except where said. ``y`` the membrane's
    height, ``rest_density`` N_b0 (N's units), ``bond_length`` L_b (y's units).

    - ``stretch_zero``: to the first zero of ξ (the rule of :func:`peeling_zone`);
    - ``stretch_zero_arc``: the same end, measured along the membrane;
    - ``gap_zero``: to where the gap Y = y − L_b first vanishes (Fig 8a's "peeling gap");
    - ``tangent``: to where the membrane first turns tangential to the wall (dy/dx = 0);
    - ``stretch_tenth``: to where ξ falls below a tenth of the trailing bond's;
    - ``bond_weighted``: ∫_δ N_b/N_b0 dx over the first rule's δ: the wall its bonds would
      fill at the rest density ("A_c N_b" of the Discussion's f_x = A_c N_b f_b sin(θ + φ));
    - ``load_span``: the span of the first rule's δ carrying the central 90 % of the bonds'
      tension ∫ N_b max(ξ, 0) dσ.
    """
    idx = np.flatnonzero(bonded)
    if not len(idx):
        return {}
    k0, k1 = int(idx[0]), int(idx[-1])
    x0 = float(x[k0])

    def along(end: float) -> float:
        return float(np.interp(end, s, x)) - x0

    end = _first_fall(s, xi, k0, k1)
    grid = np.concatenate([s[(s >= s[k0]) & (s < end)], [end]])
    gx, gy, gN = (np.interp(grid, s, f) for f in (x, y, N))
    gt = np.interp(grid, s, N * np.maximum(xi, 0.0))
    slope = np.gradient(y, x) if k1 > k0 else np.zeros_like(y)
    cum = np.r_[0.0, np.cumsum(0.5 * (gt[1:] + gt[:-1]) * np.diff(grid))]
    if cum[-1] > 0:
        span = float(np.interp(0.95 * cum[-1], cum, gx) - np.interp(0.05 * cum[-1], cum, gx))
    else:
        span = 0.0
    return {
        "stretch_zero": along(end),
        "stretch_zero_arc": float(np.sum(np.hypot(np.diff(gx), np.diff(gy)))),
        "gap_zero": along(_first_fall(s, y - bond_length, k0, k1)),
        "tangent": along(_first_fall(s, -slope, k0, k1)),
        "stretch_tenth": along(_first_fall(s, xi - 0.1 * xi[k0], k0, k1)),
        "bond_weighted": float(np.sum(0.5 * (gN[1:] + gN[:-1]) * np.diff(gx))) / rest_density,
        "load_span": span,
    }
