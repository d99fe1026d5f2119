"""Adhesion scene: self-convergence, robustness over μ_c and τ_w, the paper's trends.

    ./leuko bench adhesion [--cases convergence,robustness,trends] [--out DIR]
                           [--set key=value ...]  (applied to every case, after its change)

Each case is an adhesion scene run to t_p (plus ``after_peeling``); the table gives t_p,
L_c(t_p), steps, wall time, the worst force balance residual and area error, and how the
run ended. Writes ``DIR/adhesion.md`` and ``DIR/adhesion.json``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from mpi4py import MPI

from dolfinx_leuko.runners import adhesion
from dolfinx_leuko.scene import merge_tables

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as bench  # noqa: E402

BASE = {"kind": "adhesion", "parameters": {"wall_shear_stress": 6.0},
        "time": {"after_peeling": "0 s"}}

FINE = {"mesh": {"edge": "10 nm", "level": 1, "interior_size": "0.3 um",
                 "interior_fine": "80 nm"},
        "time": {"max_change": 0.01, "max_log_change": 0.05, "shape_tol": "10 nm",
                 "flow_tol": "10 nm", "after_peeling": "0 s"}}

CASES = {
    "convergence": [("default", {}), ("fine", FINE),
                    ("interior_tol=0", {"mesh": {"interior_tol": 0.0}})],
    "robustness": [(f"mu_c={m:g}", {"parameters": {"cytoplasm_viscosity": m}})
                   for m in (10.0, 1000.0)]
    + [(f"tau_w={t:g}", {"parameters": {"wall_shear_stress": t}}) for t in (1.0, 15.0)],
    "trends": [(f"tau_w={t:g}", {"parameters": {"wall_shear_stress": t}}) for t in (3.0, 9.0)]
    + [("K_ts=3.90", {"parameters": {"transition_stiffness": 3.90}})],
}

COLUMNS = [("group", "group"), ("case", "case"), ("t_p (s)", ("peeling_time_s", ".4f")),
           ("L_c(t0) (µm)", ("contact_length_t0_um", ".3f")),
           ("L_c(t_p) (µm)", ("contact_length_tp_um", ".3f")),
           ("wall contact(t_p) (µm)", ("wall_contact_length_tp_um", ".3f")),
           ("H/W(t_p)", ("shape_ratio_tp", ".3f")),
           ("δ/L_c(t_p)", ("peeling_zone_ratio_tp", ".4f")),
           ("tilt(t_p)", ("bond_tilt_deg_tp", ".1f")), ("steps", "steps"),
           ("wall (s)", ("wall_s", ".0f")),
           ("balance max", ("force_balance_residual_max", ".1e")),
           ("area max", ("area_error_max", ".1e")),
           ("ended", lambda r: r.get("stopped") or "ok")]


def main() -> None:
    ap = bench.parser(__doc__, "adhesion", scene=True)
    ap.add_argument("--cases", default="convergence")
    args = bench.parse(ap)
    comm = MPI.COMM_WORLD
    out = Path(args.out)
    groups = args.cases.split(",")
    for group in groups:
        if group not in CASES:
            bench.error("adhesion", f"--cases: unknown group {group!r} (choices: "
                                    f"{', '.join(CASES)})")
    # every scene validated (with the --set items) before any runs
    runs = []
    for group in groups:
        for name, change in CASES[group]:
            data = merge_tables(BASE, change)
            data["name"] = f"{group}-{name}".replace("=", "_")
            runs.append((group, name, data, bench.load("adhesion", data,
                                                       f"benchmark {group}/{name}", args.set)))
    rows = []
    for group, name, data, scene in runs:
        t0 = time.perf_counter()
        try:
            s = adhesion.run(scene, out / data["name"], comm)
            row = {k: s.get(k) for k in ("peeling_time_s", "contact_length_t0_um",
                                         "contact_length_tp_um", "wall_contact_length_tp_um",
                                         "shape_ratio_tp",
                                         "peeling_zone_ratio_tp", "bond_tilt_deg_tp",
                                         "steps", "force_balance_residual_max",
                                         "area_error_max", "stopped")}
        except Exception as e:  # a case that fails is a row, not a lost benchmark
            row = {"stopped": f"{type(e).__name__}: {e}"}
        row.update(group=group, case=name, wall_s=time.perf_counter() - t0)
        rows.append(row)
        if comm.rank == 0:
            print(f"bench adhesion: {group}/{name}: {row}", flush=True)
    bench.write_json(out / "adhesion.json", rows)
    bench.write_json(args.json, rows)
    bench.write_markdown(out / "adhesion.md", bench.table(COLUMNS, rows))


if __name__ == "__main__":
    main()
