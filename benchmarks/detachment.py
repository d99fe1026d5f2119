"""Detachment scene: t_e and the distance travelled under refinement.

    ./leuko bench detachment [--only base,steps,meshes] [--out DIR] [--json F]
                             [--set key=value ...]

``scenes/detachment.toml`` (Table 1 at τ_w = 6 dyn/cm², a 1 µm t0 contact on a wall whose
ligands end 0.6 µm downstream of its middle) is run to detachment three times, each as its
own process:

- ``base``: the scene as shipped;
- ``steps``: the shell elements at the contact (``mesh.edge``) and every step limit
  (``max_change``, ``max_log_change``, ``shape_tol``, ``flow_tol``) halved;
- ``meshes``: the exterior flow mesh one level finer (every size halved), the interior mesh
  refined (``interior_size`` / √2, ``interior_fine`` / 2) and rebuilt twice as often
  (``interior_tol`` / 2).

The table gives t_p, t_e (``detachment_time_s``), t_e − t_p, the centroid's displacement
from t_p to t_e, the mean V_p of eq 11 and the paper's estimate V_p (t_e − t_p), with the
relative change of t_e and of the displacement from ``base``, and each run's steps, exterior
solves and CPU time (the child's user + system time). The script exits with status 1 unless
every refinement changes t_e and the displacement by at most 2 %. Writes
``DIR/detachment.md`` and ``DIR/detachment.json``; each run keeps its folder under
``DIR/runs/``.
"""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as bench  # noqa: E402
from adhesion_work_precision import run_once  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SCENE = ROOT / "scenes" / "detachment.toml"
TOL = 0.02
QUANTITIES = {"tp": "peeling_time_s", "te": "detachment_time_s",
              "displacement": "displacement_tp_te_um", "vp": "mean_peeling_velocity_um_s",
              "estimate": "paper_displacement_estimate_um", "regime": "motion_regime",
              "exterior_solves": "exterior_solves"}


def refinements(scene: dict) -> dict[str, list[str]]:
    """The ``--set`` items of each refinement, from the scene's own values or the defaults."""
    from dolfinx_leuko.schema import KINDS

    kind = KINDS["adhesion"]

    def value(dotted: str):
        table, name = dotted.split(".")
        v = scene.get(table, {}).get(name, kind.key(name).default)
        return v

    def length(dotted: str, factor: float) -> str:
        from dolfinx_leuko.params import quantity

        cm = quantity(dotted, value(dotted), "cm")
        return f"{dotted}={cm * factor * 1e7:.6g} nm"

    steps = [length("mesh.edge", 0.5), length("time.shape_tol", 0.5),
             length("time.flow_tol", 0.5),
             f"time.max_change={float(value('time.max_change')) / 2:g}",
             f"time.max_log_change={float(value('time.max_log_change')) / 2:g}",
             f"time.max_steps={4 * int(value('time.max_steps'))}"]
    meshes = [f"mesh.level={int(value('mesh.level')) + 1}",
              length("mesh.interior_size", 2 ** -0.5), length("mesh.interior_fine", 0.5),
              length("mesh.interior_tol", 0.5)]
    return {"base": [], "steps": steps, "meshes": meshes}


def changes(rows: list[dict]) -> None:
    """The relative change of t_e and of the displacement from the base row."""
    base = next((r for r in rows if r["label"] == "base"), None)
    for r in rows:
        for key in ("te", "displacement"):
            a, b = r.get(key), None if base is None else base.get(key)
            r[f"change_{key}"] = None if a is None or b is None else (a - b) / abs(b)


def _pct(key):
    def cell(r):
        v = r.get(f"change_{key}")
        return bench.fmt(r.get(key), ".4f") + ("" if v is None or r["label"] == "base"
                                               else f" ({100 * v:+.2f} %)")
    return cell


COLUMNS = [("run", "label"), ("t_p (s)", ("tp", ".4f")), ("t_e (s)", _pct("te")),
           ("centroid t_p → t_e (µm)", _pct("displacement")),
           ("mean V_p (µm/s)", ("vp", ".4f")), ("V_p (t_e − t_p) (µm)", ("estimate", ".4f")),
           ("steps", "steps"), ("exterior solves", "exterior_solves"),
           ("CPU (s)", ("cpu_time_s", ".0f")), ("regime", "regime")]


def main() -> None:
    ap = bench.parser(__doc__, "detachment", scene=True)
    ap.add_argument("--only", default="base,steps,meshes",
                    help="the runs, comma-separated (default: %(default)s)")
    args = bench.parse(ap)
    out = Path(args.out)
    data = bench.scene_data(tomllib.loads(SCENE.read_text()), args.set)
    bench.load("detachment", data, str(SCENE), args.set)  # a bad --set: one line, status 2
    sets = refinements(data)
    labels = [s.strip() for s in args.only.split(",") if s.strip()]
    unknown = [s for s in labels if s not in sets]
    if unknown or "base" not in labels:
        bench.error("detachment", f"--only {args.only}: choose from {', '.join(sets)}, with "
                                  "base (the changes are measured from it)")
    rows = []
    for label in labels:
        row = run_once(ROOT, [*args.set, *sets[label]], out / "runs" / label, scene=SCENE,
                       quantities=QUANTITIES)
        row["label"], row["sets"] = label, sets[label]
        rows.append(row)
        changes(rows)
        print(f"bench detachment: {label}: t_e = {row.get('te')} s, displacement = "
              f"{row.get('displacement')} um, cpu {row['cpu_time_s']:.0f} s", flush=True)
        bench.write_markdown(out / "detachment.md", bench.table(COLUMNS, rows), echo=False)
    held = all(r.get("te") is not None and r.get("displacement") is not None for r in rows) \
        and all(abs(r[f"change_{k}"]) <= TOL for r in rows for k in ("te", "displacement"))
    doc = {"rows": rows, "tolerance": TOL, "held": held}
    bench.write_json(out / "detachment.json", doc)
    bench.write_json(args.json, doc)
    bench.write_markdown(out / "detachment.md", bench.table(COLUMNS, rows))
    print(f"bench detachment: t_e and the displacement within {100 * TOL:g} % under every "
          f"refinement: {'yes' if held else 'NO'}", flush=True)
    raise SystemExit(0 if held else 1)


if __name__ == "__main__":
    main()
