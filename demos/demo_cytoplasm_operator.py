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
# # The cytoplasm seen from the membrane: the condensed Stokes operator
#
# Inside the cell the cytoplasm is a viscous liquid (μ_c = 100 P in Table 1) at a Reynolds
# number of about 1e-8: Stokes flow. The membrane drags it along, and what the shell needs
# to know is only the force that the cytoplasm exerts back on the membrane for a given
# membrane velocity. This demo builds that map, the Dirichlet-to-Neumann operator D, from
# its pieces (`dolfinx_leuko.problems.interior_operator`) and checks it against flows whose
# dissipation is known exactly.
#
#     ./leuko python demos/demo_cytoplasm_operator.py [--fast] [--out DIR]
#     ./leuko mpirun -n 2 python3 demos/demo_cytoplasm_operator.py --fast
#
# ## The interior problem
#
# In the cell Ω, bounded by the membrane Γ, with the membrane velocity v_b on Γ:
#
# $$ -\nabla\cdot\sigma = 0, \quad \nabla\cdot u = 0 \ \text{in } \Omega, \qquad
#    u = v_b \ \text{on } \Gamma, \qquad \sigma = 2\mu_c\,\varepsilon(u) - p I . $$
#
# With Taylor–Hood P2/P1 elements the discrete system is
#
# $$ \begin{pmatrix} K_{bb} & K_{br} \\ K_{rb} & K_{rr} \end{pmatrix}
#    \begin{pmatrix} v_b \\ w_r \end{pmatrix} = \begin{pmatrix} f \\ 0 \end{pmatrix}, $$
#
# b the boundary velocity dofs, r the rest (interior velocities, the pressure, and a real
# multiplier that fixes the pressure's mean). The reactions f on the boundary dofs are the
# nodal forces that the membrane exerts on the cytoplasm, and eliminating w_r gives
#
# $$ f = D\, v_b, \qquad D = K_{bb} - K_{br} K_{rr}^{-1} K_{rb} , $$
#
# the Schur complement, a dense matrix on the few hundred boundary dofs. The shell adds
# −D v_b (with v_b = Δu/Δt over a time step) to its Newton equations: that is how the
# adhesion scene solves shell and cytoplasm together.
#
# ## What is known exactly
#
# D is symmetric and positive semi-definite, and v_bᵀ D v_b is the power dissipated in the
# cytoplasm, ∫ 2μ_c ε(u):ε(u) dA (μ_c = 1 here: forces are per μ_c × velocity). For
# boundary data that are traces of exact Stokes flows in the discrete space, the discrete
# flow is that flow and the power is exact on the meshed polygon Ω_h:
#
# - rigid motions u = (1, 0), (0, 1), (−y, x): ε = 0, so D v_b = 0 (no resultant, no
#   torque: the cytoplasm cannot hold the cell);
# - the pure strain u = (x, −y) (a mode-2 flattening): ε:ε = 2, power 4 |Ω_h|;
# - the mode-3 potential flow u = (x² − y², −2xy) (divergence-free, harmonic, uniform
#   pressure): ε:ε = 8r², power 16 ∫_{Ω_h} r² dA.
#
# A Stokes flow with a non-uniform pressure: the stream function ψ = r⁴ sin 2θ
# (biharmonic), u = (∂ψ/∂y, −∂ψ/∂x) = (2x³ + 6xy², −6x²y − 2y³), p = 12μ_c(x² − y²). It
# is cubic, not in P2; ε = 6r² diag(1, −1), so its power on the unit disk is
# ∫ 2 · 72 r⁴ dA = 48π. The discrete power approaches it at second order (the polygon's
# area error; the P2/P1 error in the power is O(h⁴)).

# %%
import argparse
import math
from pathlib import Path

from mpi4py import MPI

import numpy as np
import ufl
from dolfinx import fem

from dolfinx_leuko.problems.interior_operator import InteriorOperator

ap = argparse.ArgumentParser(description="The cytoplasm's condensed Stokes operator")
ap.add_argument("--fast", action="store_true", help="two meshes (else three)")
ap.add_argument("--out", default="results/demo-cytoplasm-operator")
args = ap.parse_args()
comm = MPI.COMM_WORLD
out = Path(args.out)

# %% [markdown]
# ## The mesh and the operator
#
# The interior is meshed by gmsh from the membrane's outline: here the reference circle,
# its vertices at the material points σ (the arc length on the ring, as in the shell). The
# mesh and D live on rank 0 (`MPI.COMM_SELF`): the interior is small, and the shell's ranks
# receive D v_b from there. The boundary velocity dofs are the polygon's vertices and edge
# midpoints, ordered by σ; D acts on (v_x, v_y) pairs.

# %%


def operator(n: int):
    """D on the polygon of n vertices on the unit circle, and the pieces to test it."""
    sigma = -math.pi + 2 * math.pi * np.arange(n) / n
    points = np.column_stack([np.sin(sigma), -np.cos(sigma)])  # the ring's X(σ)
    op = InteriorOperator(size=2 * math.pi / n)
    op.build(sigma, points)
    D = op.condensed().matrix
    xb = op.V.tabulate_dof_coordinates()[op.bdofs, :2]  # the boundary nodes, by σ
    return op, D, xb


def trace(field, xb):
    """Boundary data (v_x, v_y per node) of a velocity field given as a function of x, y."""
    return np.column_stack(field(xb[:, 0], xb[:, 1])).ravel()


def integral(op, expr) -> float:
    return fem.assemble_scalar(fem.form(expr * ufl.dx(domain=op.msh)))


def stokes_quartic(x, y):
    """u of ψ = r⁴ sin 2θ = 2xy(x² + y²): (∂ψ/∂y, −∂ψ/∂x)."""
    return (2 * x**3 + 6 * x * y * y, -6 * x * x * y - 2 * y**3)


# %% [markdown]
# ## The checks
#
# For each polygon: the largest |D v_b| of the rigid motions against the size of D, the
# smallest eigenvalue of D, and the powers of the strain and mode-3 flows against their
# exact values on the polygon (the area and ∫ r² dA assembled on the interior mesh); then
# the power of the quartic flow against 48π, and its order of convergence.

# %%
sizes = [32, 64] if args.fast else [32, 64, 128]
rows = []
power_quartic_disk = 48 * math.pi
if comm.rank == 0:
    for n in sizes:
        op, D, xb = operator(n)
        scale = np.abs(D).max()
        rigid = [trace(lambda x, y: (np.ones_like(x), np.zeros_like(x)), xb),
                 trace(lambda x, y: (np.zeros_like(x), np.ones_like(x)), xb),
                 trace(lambda x, y: (-y, x), xb)]
        rigid_err = max(np.abs(D @ v).max() for v in rigid) / scale
        lam_min = float(np.linalg.eigvalsh(D).min()) / scale
        area = integral(op, 1.0)
        X = ufl.SpatialCoordinate(op.msh)
        r2 = integral(op, X[0] ** 2 + X[1] ** 2)
        strain = trace(lambda x, y: (x, -y), xb)
        mode3 = trace(lambda x, y: (x * x - y * y, -2 * x * y), xb)
        quartic = trace(stokes_quartic, xb)
        err_strain = abs(strain @ D @ strain - 4 * area) / (4 * area)
        err_mode3 = abs(mode3 @ D @ mode3 - 16 * r2) / (16 * r2)
        p4 = float(quartic @ D @ quartic)
        rows.append({"n": n, "dofs": len(D), "rigid": rigid_err, "lam_min": lam_min,
                     "strain": err_strain, "mode3": err_mode3, "quartic": p4,
                     "quartic_err": abs(p4 - power_quartic_disk) / power_quartic_disk})
        last = (op, D, xb, quartic)
    print(f"quartic flow: exact power on the unit disk 48π = {power_quartic_disk:.6f} μ_c")
    print(f"{'vertices':>8s} {'D size':>6s} {'|D v_rigid|':>11s} {'min eig':>9s} "
          f"{'strain':>8s} {'mode 3':>8s} {'quartic power':>13s} {'its error':>9s}")
    for r_ in rows:
        print(f"{r_['n']:8d} {r_['dofs']:6d} {r_['rigid']:11.1e} {r_['lam_min']:9.1e} "
              f"{r_['strain']:8.1e} {r_['mode3']:8.1e} {r_['quartic']:13.6f} "
              f"{r_['quartic_err']:9.2e}")
    for r_ in rows:
        assert r_["rigid"] < 1e-10, f"D does not annihilate the rigid motions: {r_['rigid']}"
        assert r_["lam_min"] > -1e-10, f"D not positive semi-definite: {r_['lam_min']}"
        assert r_["strain"] < 1e-10, f"strain power off 4|Ω_h|: {r_['strain']:.1e}"
        assert r_["mode3"] < 1e-10, f"mode-3 power off 16∫r² dA: {r_['mode3']:.1e}"
    rates = [math.log2(a["quartic_err"] / b["quartic_err"]) for a, b in zip(rows, rows[1:])]
    print("observed order of the quartic flow's power: " + ", ".join(f"{q:.2f}" for q in rates))
    assert all(q > 1.8 for q in rates), f"the quartic flow's power does not converge: {rates}"

# %% [markdown]
# ## Output
#
# The interior velocity and pressure of the quartic flow on the finest mesh
# (`InteriorOperator.fields`: the interior unknowns recovered from the boundary data), as
# ParaView files `DIR/quartic_velocity.bp` and `DIR/quartic_pressure.bp`, and the boundary
# forces D v_b as a plot.

# %%
if comm.rank == 0:
    from dolfinx.io import VTXWriter

    op, D, xb, quartic = last
    u, p = op.fields(quartic)
    out.mkdir(parents=True, exist_ok=True)
    for name, f_ in (("quartic_velocity.bp", u), ("quartic_pressure.bp", p)):
        with VTXWriter(MPI.COMM_SELF, out / name, [f_]) as vtx:
            vtx.write(0.0)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f = (D @ quartic).reshape(-1, 2)
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.plot(*np.vstack([xb, xb[:1]]).T, "k-", lw=0.8)
    ax.quiver(xb[:, 0], xb[:, 1], f[:, 0], f[:, 1], color="C3", angles="xy")
    ax.set_aspect("equal")
    ax.set_title("D v_b for ψ = r⁴ sin 2θ: the membrane's nodal forces on the cytoplasm",
                 fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "cytoplasm_forces.png", dpi=110)
    print(f"fields: {out}/quartic_velocity.bp, quartic_pressure.bp; plot: "
          f"{out / 'cytoplasm_forces.png'}")
comm.Barrier()
