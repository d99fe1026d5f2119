"""Receptor-ligand bond kinetics (eqs 7-10): rate laws and the update of N_b over a step.

In the Lagrangian frame of the shell (bonds attached to material points), eq 7 loses its
convective term: at each material point

    dN/dt = K+ (N_l − N)(N_r − N) − K− N,                                        (7)

with rates that depend on the bond stretch ξ through a rate law. The paper's family (Dembo
et al. 1988, ref 5): K+ = K+0 exp(−K_ts ξ²/2k_BT) (eq 8) and

    K− = K−0 exp(+(K_s − K_ts) ξ²/2k_BT)                                          (9)

— the printed eq 9 has a minus sign, which would make stretched slip bonds (K_ts < K_s) live
longer, against ref 5 and the paper's own Fig 11(c); we use the corrected sign. K_ts = K_s is
an ideal bond (stretch-independent off-rate), K_ts > K_s a catch bond. Bell's model (ref 3)
is the second law: K− = K−0 exp(γ K_s |ξ| / k_BT), K+ = K+0.

For rates frozen over a step, eq 7 is a Riccati equation with the exact solution

    N(t) = N₋ + (N₀ − N₋)(N₊ − N₋) e^{−λt} / ((N₊ − N₀) + (N₀ − N₋) e^{−λt}),

N∓ the roots of the right-hand side (N₋ ≤ min(N_r, N_l) ≤ N₊), λ = K+ (N₊ − N₋): that is the
update used (exact at fixed stretch, unconditionally stable and bounded in [0, min(N_r, N_l)]);
backward Euler is offered for comparison.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

BOLTZMANN = 1.380649e-16  # erg/K


def equilibrium_bond_density(on_rate: float, off_rate: float, receptors: float,
                             ligands: float) -> float:
    """N_b0, the smaller root of 0 = K+0 (N_l − N)(N_r − N) − K−0 N (eq 10).

    Written in the cancellation-free form 2c / (b + sqrt(b² − 4ac)) of the quadratic
    K+0 N² − (K+0 (N_l + N_r) + K−0) N + K+0 N_l N_r = 0.
    """
    a = on_rate
    b = on_rate * (receptors + ligands) + off_rate
    c = on_rate * receptors * ligands
    return 2.0 * c / (b + math.sqrt(b * b - 4.0 * a * c))


class RateLaw(Protocol):
    """A rate law: forward and reverse rates as functions of the bond stretch ξ (cm)."""

    def on_rate(self, xi: np.ndarray) -> np.ndarray:
        """K+ (cm²/s)."""

    def off_rate(self, xi: np.ndarray) -> np.ndarray:
        """K− (1/s)."""


@dataclass(frozen=True)
class DemboRates:
    """Eqs 8-9 (with the corrected sign of eq 9): slip (K_ts < K_s), ideal, catch bonds."""

    on_rate0: float
    off_rate0: float
    bond_stiffness: float
    transition_stiffness: float
    kBT: float

    @property
    def kind(self) -> str:
        """'slip', 'ideal' or 'catch'."""
        d = self.bond_stiffness - self.transition_stiffness
        return "ideal" if d == 0 else ("slip" if d > 0 else "catch")

    def on_rate(self, xi):
        """K+ = K+0 exp(−K_ts ξ²/2k_BT) (eq 8)."""
        return self.on_rate0 * np.exp(-self.transition_stiffness * np.square(xi)
                                      / (2.0 * self.kBT))

    def off_rate(self, xi):
        """K− = K−0 exp((K_s − K_ts) ξ²/2k_BT) (eq 9, sign corrected)."""
        e = (self.bond_stiffness - self.transition_stiffness) * np.square(xi) / (2.0 * self.kBT)
        return self.off_rate0 * np.exp(np.minimum(e, 700.0))


@dataclass(frozen=True)
class BellRates:
    """Bell (1978): K− = K−0 exp(γ f/k_BT), f = K_s |ξ|; K+ = K+0 (γ: reactive compliance)."""

    on_rate0: float
    off_rate0: float
    bond_stiffness: float
    compliance: float
    kBT: float

    def on_rate(self, xi):
        """K+ = K+0."""
        return np.full_like(np.asarray(xi, dtype=float), self.on_rate0)

    def off_rate(self, xi):
        """K− = K−0 exp(γ K_s |ξ| / k_BT)."""
        e = self.compliance * self.bond_stiffness * np.abs(xi) / self.kBT
        return self.off_rate0 * np.exp(np.minimum(e, 700.0))


def rate_law_of(p, law: str = "dembo", compliance: float = 5e-8) -> RateLaw:
    """The rate law of a parameter set: ``"dembo"`` (eqs 8-9) or ``"bell"``."""
    kBT = BOLTZMANN * p.temperature
    if law == "dembo":
        return DemboRates(p.on_rate, p.off_rate, p.bond_stiffness, p.transition_stiffness, kBT)
    if law == "bell":
        return BellRates(p.on_rate, p.off_rate, p.bond_stiffness, compliance, kBT)
    raise ValueError(f"bonds.rate_law = {law!r} is not one of 'dembo', 'bell'")


def rate(N, kp, km, Nr, Nl):
    """Right-hand side of eq 7: K+ (N_l − N)(N_r − N) − K− N."""
    return kp * (Nl - N) * (Nr - N) - km * N


def _minus_root(kp, km, Nr, Nl):
    """(N₋, λ): the smaller root of K+ (N_l − N)(N_r − N) − K− N and λ = K+(N₊ − N₋).

    λ is the discriminant √(b² − 4K+²N_rN_l), b = K+(N_r + N_l) + K−, written so that a huge
    off-rate does not overflow b²; N₋ = 2K+N_rN_l/(b + λ) has no cancellation. Neither
    involves N₊, which grows as 1/K+ and overflows for K+ ~ 1e-306.
    """
    b = kp * (Nr + Nl) + km
    c = kp * Nr * Nl
    safe = np.where(b > 0, b, 1.0)
    lam = b * np.sqrt(np.maximum(1.0 - (4.0 * kp * c / safe) / safe, 0.0))
    n_minus = np.where(b > 0, 2.0 * c / np.where(b + lam > 0, b + lam, 1.0), 0.0)
    return n_minus, lam


def _roots(kp, km, Nr, Nl):
    """N₋ ≤ N₊, the roots of K+ (N_l − N)(N_r − N) − K− N (N₊ = ∞ for K+ = 0)."""
    n_minus, lam = _minus_root(kp, km, Nr, Nl)
    with np.errstate(over="ignore", divide="ignore"):  # N₊ − N₋ = λ/K+
        n_plus = np.where(kp > 0, n_minus + lam / np.where(kp > 0, kp, 1.0), np.inf)
    return n_minus, n_plus


def step_exact(N0, dt, kp, km, Nr, Nl):
    """N after a step dt of eq 7 with frozen rates: the exact Riccati solution.

    With N₋ ≤ N₊ the roots of the right-hand side and λ = K+(N₊ − N₋) (= the discriminant
    √(b² − 4K+²N_rN_l), b = K+(N_r + N_l) + K−),

        N(dt) = N₋ + (N0 − N₋) e^{−λdt} / (1 − K+ (N0 − N₋) (1 − e^{−λdt})/λ),

    the textbook form divided through by N₊ − N₋, so that N₊ (which grows as 1/K+ and
    overflows for K+ ~ 1e-306) never appears; K+ = 0 gives the pure decay N0 e^{−K− dt}, a
    double root (λ = 0) the limit (1 − e^{−λdt})/λ → dt. The denominator is ≥ e^{−λdt} for
    0 ≤ N0 ≤ N₊, so N stays in [0, min(N_r, N_l)] for any dt ≥ 0 (N tends to N₋
    monotonically).
    """
    N0 = np.asarray(N0, dtype=float)
    n_m, lam = _minus_root(kp, km, Nr, Nl)
    x = lam * dt
    e = np.exp(-x)
    with np.errstate(invalid="ignore", divide="ignore"):
        # (1 − e^{−λdt})/λ, → dt as λ → 0
        phi = np.where(x > 1e-8, -np.expm1(-x) / np.where(lam > 0, lam, 1.0),
                       dt * (1.0 - 0.5 * x))
    out = n_m + (N0 - n_m) * e / (1.0 - kp * (N0 - n_m) * phi)
    return np.clip(out, 0.0, np.minimum(Nr, Nl))


def step_backward_euler(N0, dt, kp, km, Nr, Nl):
    """N after a backward-Euler step of eq 7 (first order; the root in [0, min(N_r, N_l)])."""
    N0 = np.asarray(N0, dtype=float)
    a = kp * dt
    b = 1.0 + dt * (kp * (Nr + Nl) + km)
    c = N0 + dt * kp * Nr * Nl
    disc = b * np.sqrt(np.maximum(1.0 - (4.0 * a * c / b) / b, 0.0))
    return 2.0 * c / (b + disc)


def cluster_critical_stretch(law: RateLaw, receptors: float, ligands: float,
                             initial: float, tol: float = 1e-6) -> float:
    """Bell's critical load of a bond cluster, as the stretch per bond at N_b0 (cm).

    A cluster of N bonds sharing a fixed force F: each is stretched ξ = ξ0 N_b0/N, with
    ξ0 = F/(K_s N_b0) the stretch the load gives at N_b0. Eq 7 at that stretch,
    dN/dt = K+(ξ)(N_l − N)(N_r − N) − K−(ξ) N, has a stable root in (0, N_b0] (the cluster
    holds) only while ξ0 is below the value returned; above it N falls to 0 in a finite time
    (the cluster ruptures). Found by bisection on ξ0 with the right-hand side sampled on a
    logarithmic grid of N from 1e-6 N_b0 to N_b0.
    """
    N = initial * np.logspace(-6, 0, 4000)

    def holds(xi0):
        xi = xi0 * initial / N
        with np.errstate(over="ignore", invalid="ignore"):
            r = rate(N, law.on_rate(xi), law.off_rate(xi), receptors, ligands)
        return bool(np.any(r >= 0.0))

    lo, hi = 0.0, 1e-7
    while holds(hi):
        lo, hi = hi, 2.0 * hi
    while hi - lo > tol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if holds(mid) else (lo, mid)
    return 0.5 * (lo + hi)
