"""Peel scene: convergence of the detachment time under refinement of the S-mesh and the step.

    ./leuko bench peel [--levels 40,20,10] [--out DIR] [--set key=value ...]

The scene ``scenes/peel.toml`` (the Table 1 ring held over 2 µm, pulled off by 0.25 dyn/cm)
is run with zone elements of 40, 20 and 10 nm (``mesh.edge``) and ``time.max_change``
0.04, 0.02, 0.01 (halved with the element), each to the detachment. The table gives the
first-rupture time t_p (N_b at the zone end reaches N_bc), the detachment time (the onset
of the runaway: the largest stretch of the bonds left reaches L_b) and, to show that the
definition does not hinge on its threshold, the times at which that stretch reaches 2 and
4 L_b, the bonded length falls below 0.1 µm and the two fronts meet; each with its
relative change from the previous level. The assertion of issue 5 (point 4): the finer
pair changes the detachment time and t_p by less than 1 %; the script exits with status 1
when it does not hold. Writes ``DIR/peel.md`` and ``DIR/peel.json``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from mpi4py import MPI

from dolfinx_leuko.scene import load_scene
from dolfinx_leuko.scenes import peel

SCENE = Path(__file__).resolve().parent.parent / "scenes" / "peel.toml"
LEVELS = {40: 0.04, 20: 0.02, 10: 0.01, 5: 0.005}  # zone element (nm): time.max_change
TOL = 0.01


def run_level(edge_nm: int, sets: list[str], comm) -> dict:
    scene = load_scene(SCENE, [*sets, f'mesh.edge="{edge_nm} nm"',
                               f"time.max_change={LEVELS[edge_nm]}"])
    tables, p, lc, pull, edge, t_end, max_step = peel.resolve(scene)
    t0 = time.perf_counter()
    h = peel.simulate(comm, p, lc, pull, edge, t_end, tables.max_change, max_step,
                      tables.rate_law, detach_stretch=tables.detach_stretch,
                      repulsion_stiffness=tables.repulsion_stiffness)
    met = h.fronts_meet is not None
    return {"edge_nm": edge_nm, "max_change": tables.max_change, "pull_dyn_cm": pull,
            "first_rupture_s": h.first_rupture, "detachment_s": h.detachment,
            "stretch_2Lb_s": h.runaway_time(2.0) if met else None,
            "stretch_4Lb_s": h.runaway_time(4.0) if met else None,
            "bonded_below_0.1um_s": h.shrink_time(1e-5 / p.cell_radius) if met else None,
            "fronts_meet_s": h.fronts_meet, "steps": h.steps,
            "wall_s": time.perf_counter() - t0, "stopped": h.stopped}


def rel(a, b):
    return None if a is None or b is None else abs(a - b) / abs(b)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", default="40,20,10", help="zone elements (nm), of 40, 20, 10, 5")
    ap.add_argument("--out", default="results/bench-peel")
    ap.add_argument("--set", action="append", default=[])
    args = ap.parse_args()
    comm = MPI.COMM_WORLD
    rows = []
    for e in (int(v) for v in args.levels.split(",")):
        rows.append(run_level(e, args.set, comm))
        if comm.rank == 0:
            print(f"bench peel: {rows[-1]}", flush=True)
    keys = ("first_rupture_s", "detachment_s", "stretch_2Lb_s", "stretch_4Lb_s",
            "bonded_below_0.1um_s", "fronts_meet_s")
    for prev, r in zip(rows, rows[1:]):
        for k in keys:
            r[f"change_{k}"] = rel(r[k], prev[k])
    ok = len(rows) > 1 and all(
        (rows[-1].get(f"change_{k}") or 1.0) < TOL for k in ("first_rupture_s", "detachment_s"))
    if comm.rank == 0:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "peel.json").write_text(json.dumps(rows, indent=2, default=str))

        def f(v, fmt=".4f"):
            return "—" if v is None else format(v, fmt)

        def ended(r):
            if r["stopped"]:
                return r["stopped"][:120]
            return "detached" if r["detachment_s"] is not None else "not detached"

        def c(r, k):
            v = r.get(f"change_{k}")
            return "" if v is None else f" ({100 * v:.2f} %)"

        lines = ["| edge (nm) | max_change | t_p (s) | detachment (s) | ξ_max = 2 L_b (s) "
                 "| ξ_max = 4 L_b (s) | bonded < 0.1 µm (s) | fronts meet (s) | steps "
                 "| wall (s) | ended |", "|---" * 11 + "|"]
        for r in rows:
            lines.append(
                f"| {r['edge_nm']} | {r['max_change']:g} | {f(r['first_rupture_s'])}"
                f"{c(r, 'first_rupture_s')} | {f(r['detachment_s'])}{c(r, 'detachment_s')} | "
                f"{f(r['stretch_2Lb_s'])}{c(r, 'stretch_2Lb_s')} | "
                f"{f(r['stretch_4Lb_s'])}{c(r, 'stretch_4Lb_s')} | "
                f"{f(r['bonded_below_0.1um_s'])}{c(r, 'bonded_below_0.1um_s')} | "
                f"{f(r['fronts_meet_s'])}{c(r, 'fronts_meet_s')} | {r['steps']} | "
                f"{r['wall_s']:.0f} | {ended(r)} |")
        lines.append("")
        lines.append(f"Finer pair within {100 * TOL:g} % (t_p and detachment): "
                     f"{'yes' if ok else 'NO'}")
        (out / "peel.md").write_text("\n".join(lines) + "\n")
        print("\n".join(lines))
    if not ok:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
