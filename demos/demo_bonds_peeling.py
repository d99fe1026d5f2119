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
# # Bonds on an adhered ring: springs, kinetics, and the start of peeling
#
# A leukocyte is held on the vessel wall by receptor–ligand bonds. This demo puts the
# pieces of the bond model together by hand for a short run without flow: the ring of
# Table 1 held by bonds on a 2 µm material zone and pulled off the wall by a uniform load.
# The mechanics (the shell with the bond springs in its Newton Jacobian) and the kinetics
# (eq 7 for the bond density) are advanced in turn, the way the `peel` and `adhesion`
# scenes do it. It asserts two things with a known answer: at a fixed stretch, the
# kinetics follow the closed-form solution of eq 7; and at every step the bonds, the wall
# and the pull are in force balance.
#
#     ./leuko python demos/demo_bonds_peeling.py [--fast] [--out DIR]
#     ./leuko mpirun -n 2 python3 demos/demo_bonds_peeling.py --fast
#
# ## Bonds as springs (eqs 12–13)
#
# A bond is a linear spring of stiffness K_s and rest length L_b from the membrane point x
# to its ligand anchor a on the wall, stretched by ξ = |x − a| − L_b. With N_b bonds per
# unit reference length (attached to material points of the ring), the traction on the
# ring is
#
# $$ f_b = -N_b K_s\, \xi \, \frac{x - a}{|x - a|}, $$
#
# whose normal and tangential parts are the paper's σ_b = N_b f sin(θ + φ) and
# τ_b = −N_b f cos(θ + φ) (eqs 12–13, f = K_s ξ the force per bond, θ the tilt of the bond).
# It is written in UFL of x (`dolfinx_leuko.physics.springs.spring_traction`), so the
# springs enter the shell's Newton Jacobian exactly.
#
# ## Bond kinetics (eqs 7–10)
#
# Attached to material points, eq 7 loses its convective term:
#
# $$ \frac{dN_b}{dt} = K_+ (N_l - N_b)(N_r - N_b) - K_- N_b , $$
#
# with the rates of Dembo et al. (eqs 8–9; eq 9 with the sign that makes a stretched slip
# bond break faster, `dolfinx_leuko.physics.kinetics`)
#
# $$ K_+ = K_+^0 e^{-K_{ts}\xi^2/2k_BT}, \qquad K_- = K_-^0 e^{(K_s - K_{ts})\xi^2/2k_BT}, $$
#
# and the initial density N_b0 the equilibrium of eq 7 at ξ = 0 (eq 10). For rates frozen
# over a step, eq 7 is a Riccati equation with the roots N₋ ≤ N₊ of its right-hand side
# and the exact solution
#
# $$ N_b(t) = N_- + \frac{(N_0 - N_-)(N_+ - N_-)\,e^{-\lambda t}}
#                          {(N_+ - N_0) + (N_0 - N_-)\,e^{-\lambda t}},
#    \qquad \lambda = K_+(N_+ - N_-) , $$
#
# which `BondState.advance` uses as its update (exact at a fixed stretch, bounded, stable
# for any step).
#
# ## The time loop (operator splitting)
#
# Each step: (1) the step Δt limited by the change of N_b; (2) N_b advanced by the exact
# step at the current stretch; new bonds attach to the wall under the membrane; (3) the
# shell solved for its elastic equilibrium with the new bonds; if Newton fails, everything
# is put back and Δt is cut. The trailing end of the zone is where the bonds are most
# stretched; the paper's t_p is when N_b there falls to N_bc = 1e-4 N_b0.

# %%
import argparse
import math
from pathlib import Path

from mpi4py import MPI

import numpy as np

from dolfinx_leuko.params import make_parameters
from dolfinx_leuko.problems.adhered_ring import AdhesionSetup, solve_adhered_ring
from dolfinx_leuko.problems.bond_state import BondState, KineticsData
from dolfinx_leuko.problems.shell import ShellMaterial
from dolfinx_leuko.solvers import SolverError

ap = argparse.ArgumentParser(description="Bonds on an adhered ring: springs, kinetics, peeling")
ap.add_argument("--fast", action="store_true", help="40 nm zone elements, to 0.15 s")
ap.add_argument("--out", default="results/demo-bonds-peeling")
args = ap.parse_args()
comm = MPI.COMM_WORLD
out = Path(args.out)

# %% [markdown]
# ## The adhered ring
#
# Table 1 parameters in CGS (`make_parameters`), made nondimensional with the cell radius
# R_c and the bending stiffness B. The ring sits a bond length above the wall; bonds at
# N_b0 on the zone |S| ≤ 1 µm are ramped up to their full stiffness by continuation
# (`solve_adhered_ring`: the springs are ~10⁶ times stiffer than the ring in bending),
# then the pull is applied: a uniform upward load of total 0.25 dyn/cm per unit width. A
# stiff wall repulsion keeps the pressed base off the wall. The zone is meshed at the fine
# size throughout (a peeling front crosses it).

# %%
p = make_parameters()
R, B = p.cell_radius, p.bending_stiffness
edge = (40e-7 if args.fast else 20e-7) / R
pull = 0.25  # dyn/cm
setup = AdhesionSetup.from_parameters(p, 2e-4, fine=edge, fine_zone=True,
                                      body_load=(0.0, pull / (2 * math.pi * R) * R**3 / B),
                                      repulsion_stiffness=1e6)
shell = solve_adhered_ring(comm, ShellMaterial.from_parameters(p), p.reference_area / R**2,
                           setup, context="demo: initial equilibrium")
bonds = BondState(shell, KineticsData.from_parameters(p, "dembo"), R, setup.bond_length,
                  reach=setup.bond_length)
zone = (-0.5 * setup.zone_length, 0.5 * setup.zone_length)
pull_total = abs(setup.body_load[1]) * shell.reference_length  # units B/R_c^2
if comm.rank == 0:
    print(f"ring of {shell.ring.cells} cells; N_b0 = {bonds.data.initial:.3e} /cm², "
          f"K_s = {p.bond_stiffness} dyn/cm, L_b = {p.bond_length * 1e7:.0f} nm, "
          f"pull {pull} dyn/cm")

# %% [markdown]
# ## Check 1: the kinetics at a fixed stretch
#
# Freeze the ring (no shell solve) so that every bond keeps its stretch, advance N_b by
# ten steps of 10 ms with `BondState.advance`, and compare at every bond dof with the
# closed form above evaluated once at t = 0.1 s, from the roots N± of
# K₊N² − (K₊(N_r + N_l) + K₋)N + K₊N_rN_l written out here (where no new bond can form,
# K₊ = 0, it is the decay N₀e^{−K₋t}). The composition of ten exact steps must equal the
# exact solution to round-off. Then N_b is put back.

# %%
xi, _ = bonds.stretch()
kp, km = bonds.rates(xi)
Nr, Nl = bonds.densities()
N0 = bonds.N.x.array.copy()
for _ in range(10):
    bonds.advance(0.01)
t_check = 0.1
b_ = kp * (Nr + Nl) + km
disc = np.sqrt(np.maximum(b_**2 - 4 * kp * kp * Nr * Nl, 0.0))
with np.errstate(divide="ignore", invalid="ignore"):
    n_minus = np.where(kp > 0, (b_ - disc) / (2 * np.where(kp > 0, kp, 1.0)), 0.0)
    n_plus = np.where(kp > 0, (b_ + disc) / (2 * np.where(kp > 0, kp, 1.0)), np.inf)
    e = np.exp(-kp * (n_plus - n_minus) * t_check)
    riccati = n_minus + (N0 - n_minus) * (n_plus - n_minus) * e / (
        (n_plus - N0) + (N0 - n_minus) * e)
exact = np.where(kp > 0, riccati, N0 * np.exp(-km * t_check))
scale = bonds.data.initial * R**2
kin_err = comm.allreduce(float(np.abs(bonds.N.x.array - exact).max(initial=0.0)),
                         op=MPI.MAX) / scale
edge_drop = comm.allreduce(float((exact / np.maximum(N0, 1e-300))[N0 > 0].min(initial=1.0)),
                           op=MPI.MIN)
if comm.rank == 0:
    print(f"fixed stretch, t = {t_check} s: max |N_b - Riccati| = {kin_err:.1e} N_b0; the "
          f"most stretched bonds keep {edge_drop:.3f} of their density")
assert kin_err < 1e-10, f"kinetics off the exact solution of eq 7: {kin_err:.1e} N_b0"
bonds.N.x.array[:] = N0
bonds.N.x.scatter_forward()

# %% [markdown]
# ## Check 2: the time loop, in force balance
#
# Run the operator splitting for a short time. The ring has no rigid-body multipliers: the
# bonds alone hold it, so at each equilibrium the resultant of all loads on it — pull,
# bond springs, wall repulsion, interior pressure — vanishes (`Shell.load_resultant`); the
# demo asserts it below 1e-8 of the pull. The bonds carry more than the pull: the ring,
# pulled up at its sides, presses the middle of its base onto the wall, whose repulsion
# the bonds also balance. The demo records N_b at the trailing end of the zone and the
# first time it reaches N_bc (log-linear in time between steps); under the pull it only
# falls (the membrane stays out of reach of the wall where bonds have broken).

# %%
t_end = 0.15 if args.fast else 0.5
# at most this change of N_b per step (a fraction of N_b0), and of ln N_b where bonds decay
max_change, max_log_change = (0.05, 0.25) if args.fast else (0.02, 0.02)
max_step = 0.05
t, dt = 0.0, 1e-3
history = []  # (t, N_b at the trailing end / N_b0, bond resultant y / pull, balance)
profiles = []
t_p = None


def edge_density():
    s, N = bonds.profile()
    return float(np.interp(zone[0], s, N)), (s, N)


def balance():
    fx, fy, _ = shell.load_resultant()
    return math.hypot(fx, fy) / pull_total


N_prev, prof = edge_density()
history.append((0.0, N_prev / scale, shell.bond_resultant()[1] / pull_total, balance()))
profiles.append((0.0, prof))
snap = shell.snapshot()
steps = 0
while t < t_end - 1e-12:
    dt = min(max_step, t_end - t, bonds.max_step(1.5 * dt, max_change, max_log_change))
    N_old, a_old = bonds.N.x.array.copy(), bonds.anchor.x.array.copy()
    bonds.advance(dt)
    bonds.form_under_membrane(N_old)
    try:
        shell.solve(context=f"demo t = {t + dt:.4g} s", max_it=40)
    except SolverError:
        bonds.N.x.array[:], bonds.anchor.x.array[:] = N_old, a_old
        shell.restore(snap)
        dt *= 0.25
        assert dt > 1e-7, "no equilibrium even for a tiny step"
        continue
    t += dt
    steps += 1
    snap = shell.snapshot()
    N_e, prof = edge_density()
    bal = balance()
    history.append((t, N_e / scale, shell.bond_resultant()[1] / pull_total, bal))
    assert bal < 1e-8, f"force balance not closed at t = {t:.4g} s: {bal:.1e} of the pull"
    if t_p is None and N_e <= bonds.N_c < N_prev:
        a, b = math.log(N_prev), math.log(max(N_e, 1e-300))
        t_p = t - dt + dt * (math.log(bonds.N_c) - a) / (b - a)
    N_prev = N_e
    if len(profiles) < 5 and t >= len(profiles) * t_end / 4:
        profiles.append((t, prof))
shell.destroy()
h = np.array(history)
if comm.rank == 0:
    print(f"{steps} steps to t = {t:.3f} s; worst force balance {h[1:, 3].max():.1e} of the "
          f"pull. At the end the bonds pull the ring down with {-h[-1, 2]:.2f} times the "
          f"pull and the wall pushes its base up with {-h[-1, 2] - 1:.2f} times it")
    print(f"N_b at the trailing end: {h[-1, 1]:.2e} N_b0 at t = {t:.3f} s; t_p (N_b = N_bc "
          f"there) = " + (f"{t_p:.4f} s" if t_p is not None else f"not reached by {t:.3f} s"))
assert np.all(np.diff(h[:, 1]) <= 1e-12), "N_b at the trailing end rose under a pull"
assert t_p is not None, "the trailing end did not peel within the run"

# %% [markdown]
# ## Output
#
# N_b at the trailing end against time (with N_bc) and the bond density across the zone
# at a few times, in `DIR/bonds_peeling.png`; the history in `DIR/bonds_peeling.csv`.

# %%
if comm.rank == 0:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    np.savetxt(out / "bonds_peeling.csv", h, delimiter=",",
               header="t_s,N_b_trailing_end_over_N_b0,bond_resultant_y_over_pull,"
                      "force_balance_residual_over_pull", comments="")
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    ax[0].semilogy(h[:, 0], np.maximum(h[:, 1], 1e-8), "C3.-", label="N_b at the trailing end")
    ax[0].axhline(p.critical_density_ratio, color="k", ls="--", lw=0.8, label="N_bc")
    if t_p is not None:
        ax[0].axvline(t_p, color="0.5", lw=0.8, label=f"t_p = {t_p:.3f} s")
    ax[0].set_xlabel("t (s)")
    ax[0].set_ylabel("N_b / N_b0")
    ax[0].legend(fontsize=8)
    ax[0].grid(alpha=0.3)
    R_um = R * 1e4
    for tk, (s, N) in profiles:
        inside = (s >= zone[0]) & (s <= zone[1])
        ax[1].semilogy((s[inside] - zone[0]) * R_um, np.maximum(N[inside] / scale, 1e-8),
                       label=f"t = {tk:.3f} s")
    ax[1].set_xlabel("distance from the trailing end of the zone (µm)")
    ax[1].set_ylabel("N_b / N_b0")
    ax[1].legend(fontsize=8)
    ax[1].grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "bonds_peeling.png", dpi=110)
    print(f"plot: {out / 'bonds_peeling.png'}")
