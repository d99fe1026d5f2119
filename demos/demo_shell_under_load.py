# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
# ---

# %% [markdown]
# # The cortical shell under a load, built by hand
#
# The leukocyte's cortex is modelled as an elastic ring (Dong et al. 1999, eqs 1–5). This
# demo writes the shell problem out of its pieces: the reference ring mesh
# (`dolfinx_leuko.geometry.ring`), the balance laws in UFL (`dolfinx_leuko.physics.shell`),
# the block forms and their Jacobian (assembled here, as `dolfinx_leuko.problems.shell` does
# inside `Shell`), and Newton's method with a direct solver (`dolfinx_leuko.solvers`). It
# loads the ring by a normal traction q₀ cos 2θ and checks the answer of linear ring theory,
# then follows a large load of the same shape into the geometrically nonlinear range.
#
# Run it with
#
#     ./leuko python demos/demo_shell_under_load.py [--fast] [--out DIR]
#     ./leuko mpirun -n 2 python3 demos/demo_shell_under_load.py --fast
#
# ## The model
#
# Everything is nondimensional: lengths in units of the cell radius R_c, tensions in B/R_c²,
# loads in B/R_c³ (B the bending stiffness), so B = 1 and the reference curvature k₀ = 1.
# The Lagrangian coordinate S ∈ [−π, π) is the arc length on the reference ring
# X(S) = (sin S, −cos S). The unknowns are the displacement u (x = X + u), the change of
# the tangent angle ψ, the tension T, the transverse shear Q, the interior pressure p and
# three rigid-body multipliers c. With the tangent t = cos ψ T₀ + sin ψ N₀, the normal
# n = e_z × t, the stretch λ = x_S · t and the stress resultant N = T t + Q n, the balance
# laws per unit reference length are
#
# $$ N_S + \lambda f = 0, \qquad M_S + x_S \wedge N = 0, \qquad x_S \cdot n = 0, $$
#
# with the bending law (eq 4) and the extensible tension law (eq 5, n = 1)
#
# $$ M = B(\varphi_S - \lambda k_0), \qquad T = T_0 + E(\lambda - 1). $$
#
# The cytoplasm is incompressible: the enclosed area is kept,
#
# $$ \tfrac12 \oint x \wedge x_S \, dS = A_0 , $$
#
# with p its multiplier. Multiplying by test functions (v_u, v_ψ, v_T, v_Q, v_p, v_c) and
# integrating the first law by parts gives the residual of
# `dolfinx_leuko.physics.shell.residual`:
#
# $$ \int N\cdot v_{u,S} - \lambda f\cdot v_u - p\, v_u\wedge x_S
#    + M v_{\psi,S} - (x_S\wedge N) v_\psi
#    + \Big(\frac{T-T_0}{E} - (\lambda-1)\Big) v_T + (x_S\cdot n) v_Q
#    + \Big(\tfrac12 x\wedge x_S - \frac{A_0}{L_0}\Big) v_p \, dS
#    + (\text{rigid-body terms in } c) = 0 . $$
#
# The tension law is written in compliance form so that a nearly inextensible ring
# (E → ∞) does not lock. The laws derive from no stored energy, so the Jacobian is not
# symmetric: MUMPS LU factorises it.
#
# ## The load and the known answer
#
# A normal traction q = q₀ cos 2θ per current length, outward, θ the polar angle of the
# reference point. It has no resultant and keeps the area to first order. Linear theory of
# this ring (B = R = 1, T₀ = 0, the area kept) gives the radial and tangential displacements
#
# $$ u_r = \frac{q_0}{9} \cos 2\theta, \qquad
#    u_\theta = -\frac{q_0}{2}\Big(\frac19 + \frac{1}{3E}\Big) \sin 2\theta , $$
#
# the classical bending deflection q₀R⁴/((n² − 1)² B) of a mode n = 2 plus the tangential
# motion that the stretch condition v′ + w = T₁/E gives for the tension change
# T₁ = −(q₀/3) cos 2θ. The demo asserts both to a relative 1e-5 at q₀ = 1e-6.

# %%
import argparse
import math
from pathlib import Path

from mpi4py import MPI
from petsc4py import PETSc

import basix.ufl
import numpy as np
import ufl
from dolfinx import fem

from dolfinx_leuko.geometry.ring import RingSizes, ring_mesh
from dolfinx_leuko.physics import shell as phys
from dolfinx_leuko.real_space import real_functionspace
from dolfinx_leuko.solvers import direct_solver, newton_block

ap = argparse.ArgumentParser(description="The cortical shell under a mode-2 load, by hand")
ap.add_argument("--fast", action="store_true", help="128 cells, two loads (else 256, five)")
ap.add_argument("--out", default="results/demo-shell-under-load")
args = ap.parse_args()
comm = MPI.COMM_WORLD
out = Path(args.out)

# %% [markdown]
# ## The mesh and the spaces
#
# The reference ring is an order-2 interval mesh in the plane: its middle nodes lie on the
# exact circle, so the discrete reference ring is stress-free to O(h⁴). u and ψ are P2, T
# and Q are DG1, and p and c are *real* spaces (one global value each, owned by rank 0 of
# the mesh's communicator; `dolfinx_leuko.real_space`).

# %%
cells = 128 if args.fast else 256
ring = ring_mesh(comm, RingSizes(coarse=2 * math.pi / cells, fine=2 * math.pi / cells))
msh = ring.mesh
P2v = basix.ufl.element("Lagrange", "interval", 2, shape=(2,))
P2 = basix.ufl.element("Lagrange", "interval", 2)
DG1 = basix.ufl.element("DG", "interval", 1)
spaces = [fem.functionspace(msh, P2v), fem.functionspace(msh, P2), fem.functionspace(msh, DG1),
          fem.functionspace(msh, DG1), real_functionspace(msh), real_functionspace(msh, (3,))]
w = [fem.Function(V, name=n) for V, n in zip(spaces, ("u", "psi", "T", "Q", "p", "c"))]
u, psi, T, Q, p, c = w

# %% [markdown]
# ## The residual
#
# `Kinematics` turns (u, ψ) into x, t, n, λ and ψ_S on the reference ring;
# `surface_traction` turns a traction given per current length by its normal and
# tangential parts into a load per reference length (λ f). The constants are
# `fem.Constant`s so that the load can change without recompiling. The area A₀ to keep is
# the area of the discrete reference ring.

# %%
E, T_pre, q0 = 16.7, 0.0, fem.Constant(msh, PETSc.ScalarType(0.0))
dS = ufl.Measure("dx", domain=msh, metadata={"quadrature_degree": 6})
kin = phys.Kinematics(msh, u, psi)
X = ufl.SpatialCoordinate(msh)
cos2theta = (X[0] ** 2 - X[1] ** 2) / (X[0] ** 2 + X[1] ** 2)
load = phys.surface_traction(kin, q0 * cos2theta, 0.0)


def integral(expr) -> float:
    return comm.allreduce(fem.assemble_scalar(fem.form(expr * dS)), op=MPI.SUM)


L0 = integral(fem.Constant(msh, PETSc.ScalarType(1.0)))
A0 = integral(phys.enclosed_area(kin))
tests = ufl.TestFunctions(ufl.MixedFunctionSpace(*spaces))
F = phys.residual(kin, T, Q, p, tests, B=1.0, k0=1.0, T_pre=T_pre, E=E, n_exp=1.0,
                  A0=A0, L0=L0, load=load, rigid=c, dS=dS)

# %% [markdown]
# ## Blocks and Jacobian
#
# `ufl.extract_blocks` splits the residual by test function; each block is differentiated
# with respect to each unknown (the Gateaux derivative `ufl.derivative`), and the blocks
# that vanish are left out. `newton_block` assembles them into one monolithic PETSc matrix
# and vector per iteration and solves with MUMPS.

# %%
F_blocks = ufl.extract_blocks(F)
J_blocks = []
for Fi in F_blocks:
    row = []
    for wj, Vj in zip(w, spaces):
        a = ufl.algorithms.expand_derivatives(ufl.derivative(Fi, wj, ufl.TrialFunction(Vj)))
        row.append(None if a.empty() else fem.form(a))
    J_blocks.append(row)
F_forms = [fem.form(Fi) for Fi in F_blocks]
ksp = direct_solver(comm, "demo_shell_", mumps_icntl={7: 6})

# %% [markdown]
# ## A small load: linear theory
#
# The reference ring is in equilibrium with u = ψ = T = Q = p = c = 0 (T₀ = 0). One
# Newton solve at q₀ = 1e-6; the displacement at the owned P2 nodes of each rank is split
# into its radial and tangential parts and compared with the formulas above.

# %%
Xu = spaces[0].tabulate_dof_coordinates()[:, :2]
n_owned = spaces[0].dofmap.index_map.size_local
Xu = Xu[:n_owned]
theta = np.arctan2(Xu[:, 1], Xu[:, 0])


def radial_tangential():
    uu = u.x.array[: 2 * n_owned].reshape(-1, 2)
    return (np.sum(uu * Xu, axis=1),
            np.sum(uu * np.column_stack([-Xu[:, 1], Xu[:, 0]]), axis=1))


def gather_shape():
    """(θ, x) of the current shape at all P2 nodes, sorted by θ (rank 0)."""
    x = Xu + u.x.array[: 2 * n_owned].reshape(-1, 2)
    parts = comm.gather((theta, x), root=0)
    if comm.rank != 0:
        return None
    th = np.concatenate([a for a, _ in parts])
    xs = np.concatenate([b for _, b in parts])
    order = np.argsort(th)
    return th[order], xs[order]


small = 1e-6
q0.value = small
res = newton_block(F_forms, J_blocks, w, ksp, rtol=1e-12, atol=1e-14 * small,
                   context="small load")
ur, ut = radial_tangential()
a_exact = small / 9.0
b_exact = -(small / 2.0) * (1.0 / 9.0 + 1.0 / (3.0 * E))
err_r = comm.allreduce(float(np.abs(ur - a_exact * np.cos(2 * theta)).max()), op=MPI.MAX)
err_t = comm.allreduce(float(np.abs(ut - b_exact * np.sin(2 * theta)).max()), op=MPI.MAX)
area_err = abs(integral(phys.enclosed_area(kin)) - A0) / A0
if comm.rank == 0:
    print(f"{cells} cells, q0 = {small:g}: Newton {res.iterations} iteration(s); "
          f"max |u_r - q0/9 cos 2θ| / (q0/9) = {err_r / a_exact:.2e}, "
          f"max |u_θ - b sin 2θ| / |b| = {err_t / abs(b_exact):.2e}, area error {area_err:.1e}")
assert err_r < 1e-5 * a_exact, f"radial displacement off linear theory: {err_r / a_exact:.2e}"
assert err_t < 1e-5 * abs(b_exact), f"tangential displacement off: {err_t / abs(b_exact):.2e}"
shapes = {small: gather_shape()}

# %% [markdown]
# ## Large loads: the nonlinear range
#
# The same load shape, increased step by step to q₀ = 1.5 B/R³ (each solve starts from the
# last). The ring flattens into an ellipse-like shape while its area stays A₀ to round-off
# (the multiplier p adjusts) and, the load having no resultant, the rigid-body multipliers
# stay zero. Newton converges quadratically: the residual is squared each iteration.

# %%
loads = [0.5, 1.5] if args.fast else [0.3, 0.6, 0.9, 1.2, 1.5]
rows = []
for q in loads:
    q0.value = q
    res = newton_block(F_forms, J_blocks, w, ksp, rtol=1e-12, atol=1e-12, max_it=30,
                       context=f"load {q:g}")
    area_err = abs(integral(phys.enclosed_area(kin)) - A0) / A0
    c_max = comm.allreduce(float(np.abs(c.x.array).max(initial=0.0)), op=MPI.MAX)
    p_val = comm.allreduce(float(p.x.array[0]) if comm.rank == 0 else 0.0, op=MPI.SUM)
    ur, _ = radial_tangential()
    flat = comm.allreduce(float(ur.max(initial=-np.inf)), op=MPI.MAX)
    rows.append((q, res.iterations, area_err, c_max, p_val, flat, res.history))
    shapes[q] = gather_shape()
    assert area_err < 1e-10, f"area not kept at q0 = {q}: {area_err:.1e}"
    assert c_max < 1e-9, f"rigid-body multipliers not zero at q0 = {q}: {c_max:.1e}"
if comm.rank == 0:
    print(f"{'q0 R^3/B':>9s} {'Newton':>6s} {'area error':>10s} {'max |c|':>9s} "
          f"{'p R^3/B':>9s} {'max u_r':>8s}  residual history")
    for q, its, ae, cm, pv, fl, hist in rows:
        print(f"{q:9.2f} {its:6d} {ae:10.1e} {cm:9.1e} {pv:9.4f} {fl:8.4f}  "
              + " ".join(f"{r:.1e}" for r in hist))

# %% [markdown]
# ## Output
#
# The shapes (the small-load deflection magnified to be seen) and the Newton residual
# histories, in `DIR/shell_under_load.png`.

# %%
if comm.rank == 0:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(1, 2, figsize=(10, 4.5))
    t = np.linspace(-math.pi, math.pi, 200)
    ax[0].plot(np.cos(t), np.sin(t), "k--", lw=0.8, label="reference ring")
    th, xs = shapes[small]
    mag = 0.2 / a_exact
    X0 = np.column_stack([np.cos(th), np.sin(th)])
    xm = X0 + mag * (xs - X0)
    ax[0].plot(*np.vstack([xm, xm[:1]]).T, "C0", label=f"q0 = {small:g} (×{mag:.0e})")
    for k, q in enumerate(loads):
        th, xs = shapes[q]
        ax[0].plot(*np.vstack([xs, xs[:1]]).T, f"C{k + 1}", label=f"q0 = {q:g} B/R³")
    ax[0].set_aspect("equal")
    ax[0].legend(fontsize=7, loc="upper right")
    ax[0].set_title("shapes under q0 cos 2θ")
    for k, (q, *_, hist) in enumerate(rows):
        ax[1].semilogy(hist, "o-", color=f"C{k + 1}", label=f"q0 = {q:g}")
    ax[1].set_xlabel("Newton iteration")
    ax[1].set_ylabel("residual norm")
    ax[1].legend(fontsize=7)
    ax[1].grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "shell_under_load.png", dpi=110)
    print(f"plot: {out / 'shell_under_load.png'}")
ksp.destroy()
