"""A ring pressed onto the wall and held by bonds on a fixed 4 µm material zone.

The Table 1 ring (B, E, T0, the enclosed area of the volume/width rule) with bonds of the full
stiffness K_s N_b0 (eq 10) on the material zone |S| ≤ 2 µm around its bottom, pressed by a
uniform downward load. Plots the shapes while the bonds are ramped up and the bond force
near the contact edges (the peeling boundary layer), and prints the edge-refinement study.

    ./leuko python demos/ring_on_wall.py [--fast] [--out DIR]
"""

import argparse
import math
from pathlib import Path

from mpi4py import MPI

import numpy as np

from dolfinx_leuko.params import make_parameters
from dolfinx_leuko.problems.adhered_ring import AdhesionSetup, bond_profile, solve_adhered_ring
from dolfinx_leuko.problems.shell import ShellMaterial

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--fast", action="store_true")
ap.add_argument("--out", default="results/demo-ring-on-wall")
ap.add_argument("--load", type=float, default=1.0, help="downward load, units of B/R^3")
args = ap.parse_args()
comm = MPI.COMM_WORLD
p = make_parameters()
R_um = p.cell_radius * 1e4
material = ShellMaterial.from_parameters(p)
area = p.reference_area / p.cell_radius**2
fines = [0.01, 0.005] if args.fast else [0.02, 0.01, 0.005, 0.0025, 0.00125]
rows, shapes = [], {}
for fine in fines:
    setup = AdhesionSetup.from_parameters(p, 4e-4, fine=fine, body_load=(0.0, -args.load))
    shell = solve_adhered_ring(comm, material, area, setup)
    bp = bond_profile(shell, setup)
    d = shell.diagnostics()
    rows.append((fine * R_um * 1e3, shell.ring.cells, bp["max_force"], bp["tension_zone_trailing"],
                 d["area_error"], math.hypot(d["resultant_x"], d["resultant_y"])))
    shapes[fine] = (shell.shape(), bp)
    shell.destroy()

if comm.rank == 0:
    B, R = p.bending_stiffness, p.cell_radius
    print(f"{'edge h (nm)':>11s} {'cells':>5s} {'max bond force (pN)':>19s} "
          f"{'tension zone (nm)':>17s} {'area error':>10s} {'|resultant|':>11s}")
    for h, n, f, z, ae, res in rows:
        print(f"{h:11.1f} {n:5d} {f * B / R * 1e7:19.3f} {z * R_um * 1e3:17.2f} {ae:10.1e} "
              f"{res:11.1e}")
    for (a, b) in zip(rows[:-1], rows[1:]):
        assert abs(b[2] - a[2]) < 0.2 * b[2], "max bond force not converging"
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
    xs, bp = shapes[fines[-1]]
    xs = np.vstack([xs, xs[:1]])
    ax[0].plot(xs[:, 1] * R_um, xs[:, 2] * R_um, "C3", label="held by bonds, pressed")
    t = np.linspace(0, 2 * np.pi, 200)
    r0 = math.sqrt(area / math.pi)
    ax[0].plot(r0 * np.cos(t) * R_um, (r0 * np.sin(t) + r0) * R_um, "k--", lw=0.8,
               label="circle of the same area")
    ax[0].axhline(0, color="0.5")
    ax[0].set_aspect("equal")
    ax[0].set_xlabel("x (µm)")
    ax[0].set_ylabel("y (µm)")
    ax[0].legend(loc="upper right", fontsize=8)
    for fine in fines:
        _, b = shapes[fine]
        ax[1].plot((b["sigma"] + 0.5 * 4e-4 / R) * R_um * 1e3, b["force"] * B / R * 1e7,
                   label=f"edge h = {fine * R_um * 1e3:.0f} nm")
    ax[1].set_xlim(0, 300)
    ax[1].set_xlabel("distance from the trailing edge of the zone (nm)")
    ax[1].set_ylabel("bond force (pN)")
    ax[1].legend(fontsize=8)
    ax[1].grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "ring_on_wall.png", dpi=120)
    print(f"plot: {out / 'ring_on_wall.png'}")
