"""Buckling of the ring under uniform external (follower) pressure: Lévy's problem.

The critical pressure is where the Jacobian of the shell at the uniformly compressed circle
becomes singular: the generalized eigenproblem J(p) v = 0 solved by SLEPc (shift-invert,
MUMPS). J depends on p through the pre-buckled state (radius λ₀, tension T = −p λ₀) and the
load; J(p + μ) ≈ J(p) + μ J'(p) is iterated to the root (exact in one step for an
inextensible ring, where J is linear in p).

Analytic critical pressure of the extensible ring of this model (units B = R_c = 1)
-------------------------------------------------------------------------------------
Laws: M = B (φ_S − λ k₀), T = T₀ + E (λ − 1), equilibrium N_S + λ f = 0, M_S + x_S ∧ N = 0.
Pre-buckled circle of radius λ₀: T = −p λ₀ and T = T₀ + E(λ₀ − 1), so
λ₀ = (E − T₀)/(E + p); M is uniform, Q = 0. Perturb x = x₀ + ε (w e_r + v e_θ) with
w = a cos nθ, v = b sin nθ (θ = S). To first order the stretch changes by v' + w, the tangent
turns by β = (v − w')/λ₀, the tension by E (v' + w), the moment by B (β' − v' − w) and
Q₁ = −M₁'/λ₀. The θ and r components of the perturbed force balance, with the follower load
p e_z × x_S, give (after the p-terms of the load and of −T β cancel in the first)

    a (p + E) + n E b = 0,
    a [B − n² B/λ₀ − λ₀ E] + n b [B − B/λ₀ − λ₀ E] = 0,

whose determinant vanishes when

    p λ₀² E + p B (1 − λ₀) = (n² − 1) E B,     λ₀ = (E − T₀)/(E + p).

For E → ∞ (λ₀ → 1) this is Lévy's p = (n² − 1) B/R³, 3 B/R³ for n = 2. The extensible ring
of Table 1 (E R²/B = 16.7, T₀ = 0) buckles at a higher pressure: compressed to a smaller
radius it is stiffer (3 B/r³), which outweighs the softening by the compression.
"""

from __future__ import annotations

import math

from petsc4py import PETSc

import dolfinx.fem.petsc as fem_petsc
import numpy as np

from dolfinx_leuko.problems.shell import Shell, ShellMaterial
from dolfinx_leuko.solvers import SolverError


def analytic_critical_pressure(E: float, T_pre: float = 0.0, n: int = 2) -> float:
    """The root p of p λ₀² E + p (1 − λ₀) = (n² − 1) E, λ₀ = (E − T₀)/(E + p) (B = R = 1)."""
    def f(p):
        lam = (E - T_pre) / (E + p)
        return p * lam * lam * E + p * (1.0 - lam) - (n * n - 1) * E

    lo, hi = 0.0, float(n * n - 1)
    while f(hi) < 0:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if f(mid) < 0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def prebuckled_state(shell: Shell, p: float) -> None:
    """The uniformly compressed circle under external pressure p (no area constraint)."""
    m = shell.material
    lam = (m.E - m.T_pre) / (m.E + p)
    shell.set_uniform_state(lam, -p * lam, 0.0)
    shell.constants["p_ext"].value = p


def _jacobian(shell: Shell, p: float) -> PETSc.Mat:
    prebuckled_state(shell, p)
    A = fem_petsc.assemble_matrix_block(shell.J, bcs=[])
    A.assemble()
    return A


def critical_pressure(shell: Shell, guess: float = 3.0, tol: float = 1e-12,
                      max_it: int = 20) -> tuple[float, int]:
    """Smallest critical external pressure near ``guess`` (nondimensional p R³/B).

    The shell must have the area constraint off and the rigid-body multipliers on.
    Returns (p_c, iterations).
    """
    from slepc4py import SLEPc

    shell.constants["area_on"].value = 0.0
    p = guess
    for it in range(1, max_it + 1):
        h = 1e-6 * max(1.0, abs(p))
        A = _jacobian(shell, p)
        Ah = _jacobian(shell, p + h)
        dA = Ah.copy()
        dA.axpy(-1.0, A)
        dA.scale(1.0 / h)
        # A v = μ (−dA) v: the step μ to the singular point
        dA.scale(-1.0)
        eps = SLEPc.EPS().create(shell.comm)
        eps.setOperators(A, dA)
        eps.setProblemType(SLEPc.EPS.ProblemType.GNHEP)
        eps.setDimensions(4)
        eps.setTarget(0.0)
        eps.setWhichEigenpairs(SLEPc.EPS.Which.TARGET_MAGNITUDE)
        st = eps.getST()
        st.setType(SLEPc.ST.Type.SINVERT)
        ksp = st.getKSP()
        ksp.setType("preonly")
        ksp.getPC().setType("lu")
        ksp.getPC().setFactorSolverType("mumps")
        eps.setTolerances(1e-14, 200)
        eps.solve()
        nconv = eps.getConverged()
        vals = [eps.getEigenvalue(i) for i in range(nconv)]
        eps.destroy()
        for m in (A, Ah, dA):
            m.destroy()
        real = [v.real for v in vals if abs(v.imag) < 1e-8 * max(1.0, abs(v.real))]
        if not real:
            raise SolverError(f"no real eigenvalue near p = {p:g} ({nconv} converged)",
                              context="ring buckling")
        mu = min(real, key=abs)
        p += mu
        if abs(mu) < tol * max(1.0, abs(p)):
            return p, it
    raise SolverError(f"critical pressure iteration did not converge (p = {p:g})",
                      context="ring buckling")


def levy_material(E: float = 1e9, T_pre: float = 0.0) -> ShellMaterial:
    """A nearly inextensible ring (E R²/B = 1e9) without prestress."""
    return ShellMaterial(E=E, T_pre=T_pre)


__all__ = ["analytic_critical_pressure", "critical_pressure", "levy_material", "math"]


def _gap(shell: Shell) -> float:
    """Distance between the two points that approach in the mode-2 buckled ring.

    At σ = 0, π vertically or σ = ±π/2 horizontally (the smaller one), at mesh nodes.
    """
    xs = shell.shape()
    g = None
    if shell.comm.rank == 0:
        s, x = xs[:, 0], xs[:, 1:]

        def at(v):
            return x[np.argmin(np.abs(np.angle(np.exp(1j * (s - v)))))]

        g = min(at(math.pi)[1] - at(0.0)[1], at(math.pi / 2)[0] - at(-math.pi / 2)[0])
    return shell.comm.bcast(g, root=0)


def set_mode2_guess(shell: Shell, amplitude: float) -> None:
    """Set u, ψ to the inextensible mode-2 buckle of amplitude ε.

    w = ε cos 2θ, v = −(ε/2) sin 2θ, ψ = (3ε/2) sin 2θ (θ = σ − π/2 the reference angle);
    tension, shear and pressure zero.
    """
    def u_of(x):
        th = np.arctan2(x[1], x[0])
        w, v = amplitude * np.cos(2 * th), -0.5 * amplitude * np.sin(2 * th)
        return np.vstack([w * np.cos(th) - v * np.sin(th), w * np.sin(th) + v * np.cos(th)])

    shell.w[0].interpolate(u_of)
    shell.w[1].interpolate(lambda x: 1.5 * amplitude * np.sin(2 * np.arctan2(x[1], x[0])))
    for f in shell.w[2:]:
        f.x.array[:] = 0.0


def follow_to_contact(shell: Shell, steps: int = 40, final_area: float = 0.2,
                      start_amplitude: float = 0.15, orientation_load: float = 1e-6) -> dict:
    """Post-buckling of the ring under area control until opposite sides touch.

    From an inextensible mode-2 buckle of small amplitude (solved at its own area, which
    puts it on the buckled branch of the perfect ring), the area is lowered in ``steps``
    steps towards ``final_area`` (fraction of the circle's). The perfect ring's buckle may
    turn (its orientation is free up to the rigid-rotation constraint): a normal load of
    ``orientation_load`` cos 2θ, far below anything that changes the pressure at the
    tolerance asked, holds it elongated along x. The contact area is located by
    regula falsi on the gap; the pressure there is −p (p the area multiplier). Flaherty,
    Keller & Rubinow (1972): first contact at P = p R³/B = 5.2469 (inextensible ring).

    Every Newton step is a direct solve (no old factor preconditioning GMRES): the buckle's
    rotation is held only by the orientation load, so the Jacobian is nearly singular, and
    GMRES steps to a loose forcing term made Newton cycle for 40 iterations in some
    processes and not in others.
    """
    shell.newton.reuse_factor = False
    shell.constants["area_on"].value = 1.0
    shell.constants["p_ext"].value = 0.0
    shell.fields["traction_n"].x.array[:] = 0.0
    shell.set_uniform_state(1.0, 0.0, 0.0)
    shell.constants["A0"].value = shell.area()
    A_circle = shell.area()
    V = shell.fields["traction_n"].function_space
    theta = shell.sigma(V) - math.pi / 2
    shell.fields["traction_n"].x.array[:] = orientation_load * np.cos(2.0 * theta)
    set_mode2_guess(shell, start_amplitude)
    A_start = shell.area()

    def solve_at(A):
        shell.constants["A0"].value = A
        shell.solve(max_it=40)
        return _gap(shell)

    g = solve_at(A_start)
    history = [(A_start / A_circle, -_pressure(shell), g)]
    prev = (A_start, g, shell.snapshot())
    for A in np.linspace(A_start, final_area * A_circle, steps + 1)[1:]:
        g = solve_at(A)
        history.append((A / A_circle, -_pressure(shell), g))
        if g >= 0.0:
            prev = (A, g, shell.snapshot())
            continue
        a0, g0, s0 = prev
        a1, g1 = A, g
        side = 0
        a = a1
        for _ in range(80):
            a = a1 - g1 * (a1 - a0) / (g1 - g0)
            shell.restore(s0)
            g = solve_at(a)
            if abs(g) < 1e-12 or abs(a1 - a0) < 1e-14:
                break
            if g > 0:
                a0, g0, s0 = a, g, shell.snapshot()
                if side == +1:
                    g1 *= 0.5
                side = +1
            else:
                a1, g1 = a, g
                if side == -1:
                    g0 *= 0.5
                side = -1
        return {"pressure": -_pressure(shell), "area_ratio": a / A_circle, "gap": g,
                "history": history}
    raise SolverError(f"no contact down to area {final_area:g} of the circle's",
                      context="ring post-buckling")


def _pressure(shell: Shell) -> float:
    p = shell.w[4].x.array
    return shell.comm.allreduce(float(p[0]) if len(p) and shell.comm.rank == 0 else 0.0)
