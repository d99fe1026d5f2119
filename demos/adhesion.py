"""The default scene (`adhesion`): t0 equilibrium under flow, then shell + cytoplasm + bonds
in time to t_p (N_b at the trailing edge reaches N_bc) and beyond.

    ./leuko python demos/adhesion.py [--fast] [--out DIR]     (or ./leuko run)
    ./leuko mpirun -n 2 python3 demos/adhesion.py --fast

Its pieces built by hand: demos/demo_shell_under_load.py (the shell), demos/demo_bonds_peeling.py
(bonds and their kinetics), demos/demo_cytoplasm_operator.py (the cytoplasm).
"""

import argparse
from pathlib import Path

from mpi4py import MPI

from dolfinx_leuko.runners import adhesion
from dolfinx_leuko.scene import load_scene

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--fast", action="store_true",
                help="a 1.5 um contact, 40 nm shell elements at the edges, the t0 fixed "
                     "point to 1e-6 R_c, 25 steps")
ap.add_argument("--out", default="results/demo-adhesion")
args = ap.parse_args()
sets = (['shape.contact_length="1.5 um"', 'mesh.edge="40 nm"', 'mesh.margin="0.3 um"',
         "time.max_steps=25", 'time.first_step="0.01 s"', "solver.tol=1e-6"]
        if args.fast else [])
summary = adhesion.run(load_scene(None, sets), Path(args.out), MPI.COMM_WORLD)
if MPI.COMM_WORLD.rank == 0:
    assert summary["force_balance_residual_max"] < 1e-6, "force balance not closed"
    assert summary["area_error_max"] < 1e-6, "area not conserved"
    print(f"steps {summary['steps']}, t = {summary['end_time_s']:.4f} s, t_p = "
          f"{summary['peeling_time_s']}, force balance <= "
          f"{summary['force_balance_residual_max']:.1e}, area error <= "
          f"{summary['area_error_max']:.1e}")
