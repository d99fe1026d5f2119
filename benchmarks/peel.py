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

import sys
import time
from pathlib import Path

from mpi4py import MPI

from dolfinx_leuko.runners import peel
from dolfinx_leuko.scene import SceneError, load_scene

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as bench  # noqa: E402

SCENE = Path(__file__).resolve().parent.parent / "scenes" / "peel.toml"
LEVELS = {40: 0.04, 20: 0.02, 10: 0.01, 5: 0.005}  # zone element (nm): time.max_change
TOL = 0.01


def level_scene(edge_nm: int, sets: list[str]):
    """The peel scene at one level: the --set items, then the level's element and step."""
    try:
        return load_scene(SCENE, [*sets, f'mesh.edge="{edge_nm} nm"',
                                  f"time.max_change={LEVELS[edge_nm]}"])
    except SceneError as e:
        bench.error("peel", str(e))


def run_level(scene, edge_nm: int, comm) -> dict:
    cfg, p = scene.resolved(), scene.physical()
    t0 = time.perf_counter()
    h = peel.simulate(comm, p, cfg.contact_length, cfg.pull, cfg.edge, cfg.end, cfg.max_change,
                      cfg.max_step, cfg.rate_law, detach_stretch=cfg.detach_stretch,
                      repulsion_stiffness=cfg.repulsion_stiffness)
    met = h.fronts_meet is not None
    return {"edge_nm": edge_nm, "max_change": cfg.max_change, "pull_dyn_cm": cfg.pull,
            "first_rupture_s": h.first_rupture, "detachment_s": h.detachment,
            "stretch_2Lb_s": h.runaway_time(2.0) if met else None,
            "stretch_4Lb_s": h.runaway_time(4.0) if met else None,
            "bonded_below_0.1um_s": h.shrink_time(1e-5 / p.cell_radius) if met else None,
            "fronts_meet_s": h.fronts_meet, "steps": h.steps,
            "wall_s": time.perf_counter() - t0, "stopped": h.stopped}


def rel(a, b):
    return None if a is None or b is None else abs(a - b) / abs(b)


def timed(key):
    """A time with its relative change from the previous level: '1.2345 (0.12 %)'."""
    def cell(r):
        v = r.get(f"change_{key}")
        return bench.fmt(r[key], ".4f") + ("" if v is None else f" ({100 * v:.2f} %)")
    return cell


def ended(r):
    if r["stopped"]:
        return r["stopped"][:120]
    return "detached" if r["detachment_s"] is not None else "not detached"


COLUMNS = [("edge (nm)", "edge_nm"), ("max_change", ("max_change", "g")),
           ("t_p (s)", timed("first_rupture_s")), ("detachment (s)", timed("detachment_s")),
           ("ξ_max = 2 L_b (s)", timed("stretch_2Lb_s")),
           ("ξ_max = 4 L_b (s)", timed("stretch_4Lb_s")),
           ("bonded < 0.1 µm (s)", timed("bonded_below_0.1um_s")),
           ("fronts meet (s)", timed("fronts_meet_s")), ("steps", "steps"),
           ("wall (s)", ("wall_s", ".0f")), ("ended", ended)]


def main() -> None:
    ap = bench.parser(__doc__, "peel", scene=True)
    ap.add_argument("--levels", default="40,20,10", help="zone elements (nm), of 40, 20, 10, 5")
    args = bench.parse(ap)
    comm = MPI.COMM_WORLD
    try:
        levels = [int(v) for v in args.levels.split(",")]
        assert all(e in LEVELS for e in levels)
    except (ValueError, AssertionError):
        bench.error("peel", f"--levels {args.levels}: a list of {', '.join(map(str, LEVELS))}")
    scenes = [level_scene(e, args.set) for e in levels]
    rows = []
    for e, scene in zip(levels, scenes):
        rows.append(run_level(scene, e, comm))
        if comm.rank == 0:
            print(f"bench peel: {rows[-1]}", flush=True)
    keys = ("first_rupture_s", "detachment_s", "stretch_2Lb_s", "stretch_4Lb_s",
            "bonded_below_0.1um_s", "fronts_meet_s")
    for prev, r in zip(rows, rows[1:]):
        for k in keys:
            r[f"change_{k}"] = rel(r[k], prev[k])
    ok = len(rows) > 1 and all(
        (rows[-1].get(f"change_{k}") or 1.0) < TOL for k in ("first_rupture_s", "detachment_s"))
    out = Path(args.out)
    bench.write_json(out / "peel.json", rows)
    bench.write_json(args.json, rows)
    lines = bench.table(COLUMNS, rows)
    lines += ["", f"Finer pair within {100 * TOL:g} % (t_p and detachment): "
                  f"{'yes' if ok else 'NO'}"]
    bench.write_markdown(out / "peel.md", lines)
    if not ok:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
