"""Stress suite of the adhesion scene: extreme parameters, meshes and steps.

    ./leuko bench stress [--out DIR] [--only "NAME;NAME..."]
                         [--set key=value ...]  (applied to every case, after its change)

Each case runs the adhesion scene to t_p (or ``time.end`` = 5 s, at most 1500 steps). The
outcome is one of: ``t_p`` (peeling time reached), ``no t_p`` (ran to the end, bonds held),
``stopped`` (a named failure: which solve, which step, the residual history; the last good
state is in the case's ``checkpoint/``), ``error`` (an exception before t0, with its
message). Any NaN in a case's history is flagged: there must be none. Writes
``DIR/stress.md`` and ``DIR/stress.json``.
"""

from __future__ import annotations

import csv
import math
import sys
import time
from pathlib import Path

from mpi4py import MPI

from dolfinx_leuko.runners import adhesion
from dolfinx_leuko.scene import merge_tables

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as bench  # noqa: E402

P = "parameters"
CASES = {
    "B=1e-11": {P: {"bending_stiffness": 1e-11}},
    "B=1e-10": {P: {"bending_stiffness": 1e-10}},
    "B=1e-8": {P: {"bending_stiffness": 1e-8}},
    "mu_c=1": {P: {"cytoplasm_viscosity": 1.0}},
    "mu_c=10": {P: {"cytoplasm_viscosity": 10.0}},
    "mu_c=1000": {P: {"cytoplasm_viscosity": 1000.0}},
    "mu_c=5000": {P: {"cytoplasm_viscosity": 5000.0}},
    "tau_w=1": {P: {"wall_shear_stress": 1.0}},
    "tau_w=15": {P: {"wall_shear_stress": 15.0}},
    "tau_w=30": {P: {"wall_shear_stress": 30.0}},
    "N_l=1e9": {P: {"ligand_density": 1e9}},
    "N_l=1e8": {P: {"ligand_density": 1e8}},
    "N_r=N_l=5e10": {P: {"receptor_density": 5e10, "ligand_density": 5e10}},
    "K_ts=0 (fast slip)": {P: {"transition_stiffness": 0.0}},
    "K_ts=K_s (ideal)": {P: {"transition_stiffness": 4.0}},
    "K_ts=4.2 (catch)": {P: {"transition_stiffness": 4.2}},
    "L_c0=0.5um": {"shape": {"contact_length": "0.5 um"}},
    "L_c0=5um": {"shape": {"contact_length": "5 um"}},
    "coarse meshes": {"mesh": {"edge": "80 nm", "interior_size": "1.5 um"}},
    "fine meshes": {"mesh": {"edge": "10 nm", "interior_size": "0.3 um", "level": 1}},
    "max_step=2s, loose": {"time": {"max_step": "2 s", "max_change": 0.2,
                                    "max_log_change": 0.5, "shape_tol": "200 nm",
                                    "first_step": "0.1 s"}},
    "tau_w=30, mu_c=1": {P: {"wall_shear_stress": 30.0, "cytoplasm_viscosity": 1.0}},
    "B=1e-11, tau_w=15": {P: {"bending_stiffness": 1e-11, "wall_shear_stress": 15.0}},
}


SOLVER_COLUMNS = ("height_um", "width_um", "area_error", "force_balance_residual",
                  "drag_force_dyn", "edge_density_ratio", "stretch_min", "stretch_max")


def has_nan(path: Path) -> bool:
    """Any NaN or infinity in the columns that the solvers produce (δ/L_c and the tilt are
    undefined, written as nan, when there is no contact or no tension zone)."""
    if not path.exists():
        return False
    with open(path) as f:
        for row in csv.DictReader(f):
            if any(not math.isfinite(float(row[k])) for k in SOLVER_COLUMNS):
                return True
    return False

COLUMNS = [("case", "case"), ("outcome", "outcome"), ("t_p (s)", ("t_p", ".4f")),
           ("end (s)", ("end", ".3f")), ("steps", "steps"), ("L_c(t_p) (µm)", ("L_c_tp", ".3f")),
           ("balance max", ("balance", ".1e")), ("area max", ("area", ".1e")),
           ("NaN", "nan_in_history"), ("wall (s)", ("wall_s", ".0f")),
           ("message", lambda r: r.get("message", "")[:120])]


def main() -> None:
    ap = bench.parser(__doc__, "stress", scene=True)
    ap.add_argument("--only", default="")
    args = bench.parse(ap)
    comm = MPI.COMM_WORLD
    out = Path(args.out)
    base = {"kind": "adhesion", "time": {"after_peeling": "0 s", "end": "5 s",
                                         "max_steps": 1500}}
    only = [s.strip() for s in args.only.split(";") if s.strip()]
    # every scene validated (with the --set items) before any runs
    runs = []
    for name, change in CASES.items():
        if only and name not in only:
            continue
        folder = out / "".join(c if c.isalnum() or c in "=._-" else "_" for c in name)
        data = merge_tables(base, change)
        data["name"] = folder.name
        runs.append((name, folder, bench.load("stress", data, f"stress case {name}", args.set)))
    rows = []
    for name, folder, scene in runs:
        t0 = time.perf_counter()
        row = {"case": name}
        try:
            s = adhesion.run(scene, folder, comm)
            outcome = ("stopped" if s["stopped"] else "t_p" if s["peeling_time_s"] is not None
                       else "no t_p")
            row.update(outcome=outcome, t_p=s["peeling_time_s"], end=s["end_time_s"],
                       steps=s["steps"], L_c_tp=s["contact_length_tp_um"],
                       balance=s["force_balance_residual_max"], area=s["area_error_max"],
                       message=s["stopped"][:300])
        except Exception as e:
            row.update(outcome="error", message=f"{type(e).__name__}: {str(e)[:300]}")
        row["nan_in_history"] = has_nan(folder / "history.csv")
        row["wall_s"] = time.perf_counter() - t0
        rows.append(row)
        if comm.rank == 0:
            print(f"bench stress: {name}: {row['outcome']} t_p={row.get('t_p')} "
                  f"({row['wall_s']:.0f} s) {row.get('message', '')[:160]}", flush=True)
    bench.write_json(out / "stress.json", rows)
    bench.write_json(args.json, rows)
    bench.write_markdown(out / "stress.md", bench.table(COLUMNS, rows))


if __name__ == "__main__":
    main()
