"""Incompressible viscous flow in UFL (eqs 14-15): stresses and weak forms.

Two viscous forms (docs/model.md §2.3):

- ``"laplacian"``: μ ∇u : ∇v. On boundaries at rest with no slip it gives the same traction
  as the symmetric form, and it makes the do-nothing outlet exact for Poiseuille flow: the
  form for the exterior flow.
- ``"symmetric"``: 2μ ε(u) : ε(v). The only one whose natural traction is the true Cauchy
  traction σ n where the boundary moves (the interior flow of a deforming cell).
"""

from __future__ import annotations

import ufl

VISCOUS_FORMS = ("laplacian", "symmetric")


def strain_rate(u):
    """ε(u) = (∇u + ∇uᵀ)/2."""
    return ufl.sym(ufl.grad(u))


def cauchy_stress(u, p, mu):
    """σ = −p I + 2μ ε(u), the Newtonian stress."""
    return -p * ufl.Identity(len(u)) + 2.0 * mu * strain_rate(u)


def _viscous(u, v, mu, form: str):
    if form == "laplacian":
        return mu * ufl.inner(ufl.grad(u), ufl.grad(v))
    if form == "symmetric":
        return 2.0 * mu * ufl.inner(strain_rate(u), strain_rate(v))
    raise ValueError(f"viscous form {form!r} is not one of {VISCOUS_FORMS}")


def navier_stokes_residual(u, p, v, q, mu, rho, form: str = "laplacian", dx=ufl.dx):
    """Steady Navier–Stokes residual (eqs 14-15 without ∂u/∂t), do-nothing outflow.

    R = ∫ ρ (∇u) u · v + a_visc(u, v) − p ∇·v − q ∇·u dx. Its value tested with a field equal
    to e_i on a body and zero on the other Dirichlet boundaries is −F_i, minus the force of
    the fluid on the body (the volume method).
    """
    return (rho * ufl.inner(ufl.grad(u) * u, v) + _viscous(u, v, mu, form)
            - p * ufl.div(v) - q * ufl.div(u)) * dx


def stokes_form(u, p, v, q, mu, form: str = "laplacian", dx=ufl.dx):
    """Bilinear Stokes form a((u, p), (v, q)) (Re → 0)."""
    return (_viscous(u, v, mu, form) - p * ufl.div(v) - q * ufl.div(u)) * dx


def surface_traction(u, p, mu, n):
    """Traction of the fluid on a body, σ(u, p) n_body, with n_body = −n (n: the fluid's)."""
    return -cauchy_stress(u, p, mu) * n
