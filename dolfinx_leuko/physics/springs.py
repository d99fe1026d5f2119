"""Receptor-ligand bonds as springs (eqs 12-13): forces on the membrane, in UFL.

A bond is a linear spring of stiffness K_s and rest length L_b from the membrane point x to
its ligand anchor a on the wall; stretch ξ = |x − a| − L_b, force K_s ξ along the bond (bonds
also resist compression). With N_b bonds per unit reference length of the ring (Lagrangian
density, per unit width), the traction on the ring per unit reference length is

    f_b = −N_b K_s ξ (x − a)/|x − a|,

whose normal and tangential parts are the paper's σ_b and τ_b (eqs 12-13) with the tilt θ
the angle of x − a to the wall. Written in UFL of x so that the Newton Jacobian contains the
springs exactly (``ufl.derivative``).
"""

from __future__ import annotations

import ufl


def spring_traction(x, anchor, density, stiffness, rest_length):
    """f_b = −N_b K_s (|x − a| − L_b) (x − a)/|x − a| per unit reference length."""
    d = x - anchor
    length = ufl.sqrt(ufl.inner(d, d))
    return -density * stiffness * (length - rest_length) * d / length
