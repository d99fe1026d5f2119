"""Drag and torque on the Table 1 cell against wall shear stress (paper Fig 6, rigid t0 cap).

Runs the `drag` scene for τ_w = 3, 6, 9 dyn/cm² and two contact lengths, prints F_s, T_z,
F_s/τ_w and T_z/τ_w beside the Goldman–Cox–Brenner rigid sphere, and plots them.

    ./leuko mpirun -n 2 python3 demos/drag.py [--fast] [--out DIR]

At Re ≈ 0.006 the flow is Stokes-like: F_s/τ_w is nearly constant for a rigid shape, so the
paper's fall of F_s/τ_w with τ_w comes from the cell's deformation, not from inertia.
"""

import argparse
from pathlib import Path

from mpi4py import MPI

import numpy as np

from dolfinx_leuko.runners import drag
from dolfinx_leuko.scene import load_scene

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--fast", action="store_true", help="coarse mesh, fewer cases")
ap.add_argument("--out", default="results/demo-drag")
args = ap.parse_args()
comm = MPI.COMM_WORLD
out = Path(args.out)
DRAG = Path(__file__).resolve().parent.parent / "scenes" / "drag.toml"
taus = [3.0, 9.0] if args.fast else [3.0, 6.0, 9.0]
contacts = ["2 um"] if args.fast else ["1 um", "2 um", "3 um"]
level = 0 if args.fast else 1
rows = []
for lc in contacts:
    for tau in taus:
        scene = load_scene(DRAG, [f"parameters.wall_shear_stress={tau}",
                                  f'shape.contact_length="{lc}"',
                                  f"mesh.level={level}",
                                  f"name=\"drag-{lc.replace(' ', '')}-{tau:g}\""])
        s = drag.run(scene, out / scene.name, comm)
        rows.append((lc, tau, s["drag_force_dyn"], s["torque_dyn_cm"],
                     s["goldman_drag_force_dyn"], s["goldman_torque_dyn_cm"]))

if comm.rank == 0:
    print(f"{'L_c':>6s} {'tau_w':>6s} {'F_s (dyn)':>11s} {'T_z (dyn cm)':>13s} "
          f"{'F_s/tau_w':>10s} {'Goldman F':>11s}")
    for lc, tau, F, T, gF, _ in rows:
        print(f"{lc:>6s} {tau:6.1f} {F:11.4e} {T:13.4e} {F / tau:10.4e} {gF:11.4e}")
    # linear Stokes response: F_s/tau_w the same for every tau_w of one shape
    for lc in contacts:
        r = np.array([F / tau for c, tau, F, *_ in rows if c == lc])
        assert np.ptp(r) < 1e-2 * r.mean(), f"F_s/tau_w not constant for a rigid cell: {r}"
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for lc in contacts:
        t = [tau for c, tau, *_ in rows if c == lc]
        ax[0].plot(t, [F for c, tau, F, *_ in rows if c == lc], "o-", label=f"ring, L_c = {lc}")
        ax[1].plot(t, [-T for c, tau, F, T, *_ in rows if c == lc], "o-", label=f"L_c = {lc}")
    ax[0].plot(taus, [r[4] for r in rows[: len(taus)]], "k--", label="Goldman sphere")
    ax[1].plot(taus, [-r[5] for r in rows[: len(taus)]], "k--", label="Goldman sphere (about O)")
    ax[0].set_ylabel("F_s (dyn)")
    ax[1].set_ylabel("-T_z (dyn cm)")
    for a in ax:
        a.set_xlabel("τ_w (dyn/cm²)")
        a.legend()
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "drag_vs_shear.png", dpi=120)
    print(f"plot: {out / 'drag_vs_shear.png'}")
