"""Peeling of the adhered ring without flow (the `peel` scene): N_b(S, t), P_c(t), V_p.

    ./leuko python demos/peel.py [--fast] [--out DIR]      (or ./leuko run scenes/peel.toml)
    ./leuko mpirun -n 2 python3 demos/peel.py --fast

The bond model by hand, step by step: demos/demo_bonds_peeling.py.
"""

import argparse
from pathlib import Path

from mpi4py import MPI

from dolfinx_leuko.runners import peel
from dolfinx_leuko.scene import load_scene

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--fast", action="store_true",
                help="coarse zone elements and steps, to 0.15 s: past t_p, not to the "
                     "detachment")
ap.add_argument("--out", default="results/demo-peel")
args = ap.parse_args()
scene_file = Path(__file__).resolve().parent.parent / "scenes" / "peel.toml"
sets = ['mesh.edge="40 nm"', "time.end=0.15", "time.max_change=0.1"] if args.fast else []
summary = peel.run(load_scene(scene_file, sets), Path(args.out), MPI.COMM_WORLD)
if MPI.COMM_WORLD.rank == 0:
    tp = summary["first_rupture_time_s"]
    assert tp is not None and tp > 0, "the trailing edge did not rupture"
    print(f"t_p (N_b at the trailing edge reaches N_bc) = {tp:.4f} s")
    td = summary["detachment_time_s"]
    print("detachment (onset of the runaway) = "
          + (f"{td:.4f} s" if td is not None else f"not reached by {summary['steps']} steps"))
