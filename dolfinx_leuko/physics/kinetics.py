"""Receptor-ligand bond kinetics (eqs 7-10)."""

from __future__ import annotations

import math


def equilibrium_bond_density(on_rate: float, off_rate: float, receptors: float,
                             ligands: float) -> float:
    """N_b0, the smaller root of 0 = K+0 (N_l - N)(N_r - N) - K-0 N (eq 10).

    Written in the cancellation-free form 2c / (b + sqrt(b² - 4ac)) of the quadratic
    K+0 N² - (K+0 (N_l + N_r) + K-0) N + K+0 N_l N_r = 0.
    """
    a = on_rate
    b = on_rate * (receptors + ligands) + off_rate
    c = on_rate * receptors * ligands
    return 2.0 * c / (b + math.sqrt(b * b - 4.0 * a * c))
