"""The cortical shell as an elastic ring (eqs 1-5), written as a virtual-work residual in UFL.

Lagrangian coordinate S on the reference ring (the mesh, counter-clockwise). Unknowns:
displacement u (x = X + u), angle change ψ = φ − φ₀ (φ the tangent angle), tension T and
transverse shear Q (Q the multiplier of the Kirchhoff constraint), the interior pressure p
(multiplier of the area constraint) and optionally the rigid-body multipliers c.

With t(φ) = cos ψ T₀ + sin ψ N₀ and n(φ) = e_z × t (T₀, N₀ the reference tangent and its
left normal), the stretch λ = x_S · t and the resultant N = T t + Q n, the balance laws
(1)-(3) read, per unit reference length,

    N_S + λ f = 0,        M_S + x_S ∧ N = 0,        x_S · n = 0,

with the force laws M = λ B (k − k₀) = B (φ_S − λ k₀) (eq 4) and T = T₀ + E (λ − 1)ⁿ (eq 5),
the latter in the compliance form (T − T₀)/E − (λ − 1)ⁿ = 0 so that a nearly inextensible ring
(E → ∞) does not lock. The laws (4)-(5) derive from no stored energy: the residual is the weak
form of the balance laws and its Jacobian (``ufl.derivative``) is not symmetric.

The paper's Q and n have opposite signs to the ones here (its eq 3 reads M' − Q = 0); the
physics is the same. All quantities are nondimensional (:mod:`dolfinx_leuko.scaling`: length
R_c, tension B/R_c², stress B/R_c³).
"""

from __future__ import annotations

import ufl


def cross(a, b):
    """The z-component of a × b for plane vectors."""
    return a[0] * b[1] - a[1] * b[0]


def rot90(a):
    """e_z × a: a turned by +90°."""
    return ufl.as_vector((-a[1], a[0]))


def reference_frame(domain):
    """Unit tangent T₀ (counter-clockwise about the origin) and left normal N₀ of the mesh.

    Built from ``ufl.Jacobian`` (not from grad(SpatialCoordinate), which on a manifold is not
    the tangent projector) and made independent of the cells' orientation by the sign of
    X ∧ J: the reference ring is centred at the origin.
    """
    J = ufl.Jacobian(domain)
    tj = ufl.as_vector((J[0, 0], J[1, 0]))
    tj = tj / ufl.sqrt(ufl.inner(tj, tj))
    X = ufl.SpatialCoordinate(domain)
    sgn = ufl.sign(cross(X, tj))
    T0 = sgn * tj
    return T0, rot90(T0)


def d_ds(f, T0):
    """Derivative with respect to the reference arc length S (tangential gradient along T₀)."""
    g = ufl.grad(f)
    if len(g.ufl_shape) == 1:
        return ufl.dot(g, T0)
    return ufl.dot(g, T0)


class Kinematics:
    """Current position, tangent frame, stretch and curvature from (u, ψ)."""

    def __init__(self, domain, u, psi):
        self.T0, self.N0 = reference_frame(domain)
        self.X = ufl.SpatialCoordinate(domain)
        self.x = self.X + u
        self.x_S = self.T0 + d_ds(u, self.T0)
        self.t = ufl.cos(psi) * self.T0 + ufl.sin(psi) * self.N0
        self.n = rot90(self.t)
        self.stretch = ufl.dot(self.x_S, self.t)
        self.psi_S = d_ds(psi, self.T0)


def moment(kin: Kinematics, B, k0):
    """M = λ B (k − k₀) = B (φ_S − λ k₀) (eq 4), with φ_S = k₀ + ψ_S on the reference circle."""
    return B * (k0 + kin.psi_S - kin.stretch * k0)


def tension_compliance(kin: Kinematics, T, T_pre, E, n_exp: float):
    """(T − T₀)/E − (λ − 1)ⁿ (eq 5 in compliance form; the power odd-extended, e|e|ⁿ⁻¹).

    ``n_exp`` is a number fixed when the form is compiled: n = 1 is the plain linear law
    (a symbolic power would lose its derivative at λ = 1).
    """
    e = kin.stretch - 1.0
    power = e if float(n_exp) == 1.0 else e * abs(e) ** (float(n_exp) - 1.0)
    return (T - T_pre) / E - power


def enclosed_area(kin: Kinematics):
    """Integrand of A = ½ ∮ x ∧ dx (positive for the counter-clockwise ring), per dS."""
    return 0.5 * cross(kin.x, kin.x_S)


def residual(kin: Kinematics, T, Q, p, tests, B, k0, T_pre, E, n_exp, A0, L0, load,
             rigid=None, dS=ufl.dx, area_on=1.0):
    """The shell's virtual-work residual.

    Args:
        kin: kinematics of (u, ψ).
        T: tension.
        Q: transverse shear (the Kirchhoff multiplier).
        p: interior pressure (the area multiplier).
        tests: (v_u, v_ψ, v_T, v_Q, v_p[, v_c]) test functions.
        B: bending stiffness (eq 4).
        k0: reference curvature.
        T_pre: prestress tension T0 (eq 5).
        E: area modulus (eq 5).
        n_exp: tension exponent n (eq 5), a number.
        load: external load per unit reference length (λ f), a UFL vector, excluding the
            interior pressure (which is p, outward, per unit current length).
        rigid: the rigid-body multiplier c = (c_x, c_y, c_θ) or None.
        A0: the enclosed area to keep.
        L0: the reference perimeter.
        dS: the measure on the reference ring.
        area_on: 1 keeps the area (p its multiplier), 0 frees it (p = 0).
    """
    v_u, v_psi, v_T, v_Q, v_p = tests[:5]
    N = T * kin.t + Q * kin.n
    M = moment(kin, B, k0)
    # interior pressure p pushes outwards: its virtual work is p δA = p ∫ δx ∧ x_S dS
    F = (ufl.inner(N, d_ds(v_u, kin.T0)) - ufl.inner(load, v_u) - p * cross(v_u, kin.x_S)) * dS
    F += (M * d_ds(v_psi, kin.T0) - cross(kin.x_S, N) * v_psi) * dS
    F += tension_compliance(kin, T, T_pre, E, n_exp) * v_T * dS
    F += ufl.dot(kin.x_S, kin.n) * v_Q * dS
    F += (area_on * (enclosed_area(kin) - A0 / L0) + (1.0 - area_on) * p) * v_p * dS
    if rigid is not None:
        v_c = tests[5]
        u = kin.x - kin.X
        F += (rigid[0] * v_u[0] + rigid[1] * v_u[1] + rigid[2] * cross(kin.X, v_u)) * dS
        F += (u[0] * v_c[0] + u[1] * v_c[1] + cross(kin.X, u) * v_c[2]) * dS
    return F


def follower_pressure(kin: Kinematics, p_ext):
    """External pressure p_ext (inward, per current length) as a load per reference length."""
    # outward normal times current length: −e_z × x_S (counter-clockwise ring)
    return -p_ext * (-rot90(kin.x_S))


def surface_traction(kin: Kinematics, normal, tangential):
    """Traction given per current length by its outward-normal and tangential components."""
    lam_n_out = -rot90(kin.x_S)  # λ n_out
    return normal * lam_n_out + tangential * kin.x_S


def wall_repulsion(kin: Kinematics, stiffness, reach, active=1.0):
    """A smooth non-penetration force from the wall y = 0, per reference length.

    f_y = k ((h − y)/h)³ for y < h and 0 above (C² at y = h); ``active`` masks it (e.g. off
    where bonds hold the membrane).
    """
    y = kin.x[1]
    s = ufl.max_value(reach - y, 0.0) / reach
    return ufl.as_vector((0.0, active * stiffness * s**3))
