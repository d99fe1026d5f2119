"""Adhesion scene: self-convergence, robustness over μ_c and τ_w, the paper's trends.

    ./leuko bench adhesion [--cases convergence,robustness,trends] [--out DIR]

Each case is an adhesion scene run to t_p (plus ``after_peeling``); the table gives t_p,
L_c(t_p), steps, wall time, the worst force balance residual and area error, and how the
run ended. Writes ``DIR/adhesion.md`` and ``DIR/adhesion.json``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from mpi4py import MPI

from dolfinx_leuko.scene import load_scene_data, merge_tables
from dolfinx_leuko.scenes import adhesion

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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="convergence")
    ap.add_argument("--out", default="results/bench-adhesion")
    ap.add_argument("--set", action="append", default=[])
    args = ap.parse_args()
    comm = MPI.COMM_WORLD
    out = Path(args.out)
    rows = []
    for group in args.cases.split(","):
        for name, change in CASES[group]:
            data = merge_tables(BASE, change)
            data["name"] = f"{group}-{name}".replace("=", "_")
            scene = load_scene_data(data, f"benchmark {group}/{name}")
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
    if comm.rank == 0:
        out.mkdir(parents=True, exist_ok=True)
        (out / "adhesion.json").write_text(json.dumps(rows, indent=2, default=str))
        lines = ["| group | case | t_p (s) | L_c(t0) (µm) | L_c(t_p) (µm) | wall contact(t_p) (µm) "
                 "| H/W(t_p) | δ/L_c(t_p) | tilt(t_p) | steps | wall (s) | balance max | area max "
                 "| ended |", "|---" * 14 + "|"]

        def f(v, fmt):
            return "—" if v is None else format(v, fmt)

        for r in rows:
            lines.append(
                f"| {r['group']} | {r['case']} | {f(r.get('peeling_time_s'), '.4f')} | "
                f"{f(r.get('contact_length_t0_um'), '.3f')} | "
                f"{f(r.get('contact_length_tp_um'), '.3f')} | "
                f"{f(r.get('wall_contact_length_tp_um'), '.3f')} | "
                f"{f(r.get('shape_ratio_tp'), '.3f')} | "
                f"{f(r.get('peeling_zone_ratio_tp'), '.4f')} | "
                f"{f(r.get('bond_tilt_deg_tp'), '.1f')} | "
                f"{r.get('steps', '—')} | {r['wall_s']:.0f} | "
                f"{f(r.get('force_balance_residual_max'), '.1e')} | "
                f"{f(r.get('area_error_max'), '.1e')} | {r.get('stopped') or 'ok'} |")
        (out / "adhesion.md").write_text("\n".join(lines) + "\n")
        print("\n".join(lines))


if __name__ == "__main__":
    main()
