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


def _integral(s, f, a, b, g=None):
    """∫_a^b f dσ, or ∫_a^b f g dσ, of piecewise-linear f, g on the points s (exact).

    s sorted, a ≤ b inside [s_0, s_end]; per interval of length h with end values f_i, g_i
    the product integrates to h (2 f_0 g_0 + f_0 g_1 + f_1 g_0 + 2 f_1 g_1)/6.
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
        s: σ; x: current x of the membrane; xi: bond stretch; N: bond density;
        bonded: the bonded contact (a contiguous run of points).
        fraction: instead of the zero of ξ, δ as this fraction of the contact length L_c
            (a sensitivity study of the rule; the paper gives δ/L_c ≈ 2-4 %, Fig 9a).
    """
    idx = np.flatnonzero(bonded)
    if not len(idx):
        return None
    k0, k1 = int(idx[0]), int(idx[-1])
    end = float(s[k1])
    if fraction is not None:
        target = x[k0] + fraction * (x[k1] - x[k0])
        xs = np.maximum.accumulate(x[k0:k1 + 1])  # x increases along the contact
        end = float(np.interp(target, xs, s[k0:k1 + 1]))
    elif xi[k0] <= 0:
        end = float(s[k0])
    else:
        for k in range(k0 + 1, k1 + 1):
            if xi[k] <= 0:
                t = xi[k - 1] / (xi[k - 1] - xi[k])
                end = float(s[k - 1] + t * (s[k] - s[k - 1]))
                break
    start = float(s[k0])
    xa, xb = float(x[k0]), float(np.interp(end, s, x))
    n = _integral(s, N, start, end)
    centre = _integral(s, N, start, end, x) / n if n > 0 else xa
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
    """x of the centroid of a closed polygon (rows of x, y)."""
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
