"""Adhesion work-precision: the default scene's error against its CPU time, level by level.

    ./leuko bench adhesion-work-precision [--levels 0 1 2 3] [--repeat 3]
                                          [--old REV_OR_TREE] [--json F] [--out DIR]
                                          [--set key=value ...] [--new-set key=value ...]

Level k refines everything together by f = 2^(-(k - 1)/2) from each code's default values
(read from its ``run --dry-run``, so that level 1 is its default scene): the shell element
at the contact (``mesh.edge``), the interior mesh (``interior_size``, ``interior_fine``) and
its rebuild tolerance (``interior_tol``), the step tolerances (``shape_tol``, ``flow_tol``,
``max_change``, ``max_log_change``) and, from level 3, the exterior mesh level. Each run
goes to t_p (``after_peeling = 0 s``) as its own process; its CPU time is the child
process's (user + system, from ``getrusage``), ``--repeat`` times (the median is kept).
The reference is the finest level; where the three finest levels give an order p of
convergence (0.5 ≤ p ≤ 4), a Richardson estimate t_ref = t_h + (t_h - t_2h)/(r^p - 1),
r = √2, is given beside it. The errors of t_p, L_c(t_p) and H_c/W_c(t_p) are relative to
the reference.

``--old``: the same levels with another version of the code, run in the same invocation
(a git revision, checked out as a worktree under ``DIR/old-tree``, or a folder that holds
one), so that the ratio of CPU times at equal error is measured side by side. ``--set`` items
go to both codes' runs, ``--new-set`` items to this code's only (an option the old code does
not have, e.g. ``time.kinetics=explicit``: this code with the kinetics of a code before it).
``speedup_at_equal_error``: the smallest CPU ratio old/new at equal t_p error over the levels
whose error lies on the old curve (interpolated log-log); ``speedup_at_least``: for the levels
more accurate than the old code's best, the ratio to that best (a lower bound).
Writes ``DIR/adhesion_work_precision.{md,json,png}`` (after each level: the levels so far,
the finest of them the reference); each run keeps its folder under
``DIR/runs/``.
"""

from __future__ import annotations

import json
import math
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as bench  # noqa: E402
from fidelity import child_env  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_LEVEL = 1
R = math.sqrt(2.0)
QUANTITIES = {"tp": "peeling_time_s", "lc": "contact_length_tp_um", "hw": "shape_ratio_tp"}


# the values a level scales: (section, key, unit of the --set item, factor from CGS)
SCALED = [("mesh", "edge", "nm", 1e7), ("mesh", "interior_fine", "nm", 1e7),
          ("mesh", "interior_tol", "nm", 1e7), ("mesh", "interior_size", "um", 1e4),
          ("time", "shape_tol", "nm", 1e7), ("time", "flow_tol", "nm", 1e7),
          ("time", "max_change", "", 1.0), ("time", "max_log_change", "", 1.0)]


def defaults(tree: Path) -> dict[str, float]:
    """The default scene's values of :data:`SCALED` in the code in ``tree`` (its
    ``run --dry-run``), so that each code's level 1 is its own default scene."""
    cmd = [sys.executable, "-m", "dolfinx_leuko", "run", "--dry-run"]
    env = child_env()
    env["PYTHONPATH"] = str(tree)
    r = subprocess.run(cmd, cwd=tree, capture_output=True, text=True, env=env)
    if r.returncode != 0:
        bench.error("adhesion-work-precision", f"{tree}: run --dry-run failed: "
                    f"{r.stderr.strip()[-300:]}")
    resolved = json.loads(r.stdout)["resolved"]
    return {f"{sec}.{key}": float(resolved[sec][key]) * factor
            for sec, key, _, factor in SCALED}


def level_sets(k: int, base: dict[str, float]) -> list[str]:
    """The ``--set`` items of level k (none for the default level) from ``base``, the
    default scene's values (:func:`defaults`)."""
    if k == DEFAULT_LEVEL:
        return []
    f = 2.0 ** (-(k - DEFAULT_LEVEL) / 2.0)
    out = [f"{sec}.{key}={base[f'{sec}.{key}'] * f:.6g}" + (f" {unit}" if unit else "")
           for sec, key, unit, _ in SCALED]
    return out + [f"mesh.level={max(0, (k - 1) // 2)}"]


def old_tree(spec: str, out: Path) -> Path:
    """The folder of the old code: ``spec`` itself, or a worktree of revision ``spec``."""
    if Path(spec, "dolfinx_leuko").is_dir():
        return Path(spec).resolve()
    tree = out / "old-tree"
    if tree.exists():
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)],
                       capture_output=True)
    r = subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), spec],
                       capture_output=True, text=True)
    if r.returncode != 0:
        bench.error("adhesion-work-precision", f"--old {spec}: {r.stderr.strip()}")
    return tree


def run_once(tree: Path, sets: list[str], out: Path, scene: Path | None = None,
             quantities: dict[str, str] = QUANTITIES) -> dict:
    """One run by the code in ``tree``, of ``scene`` or of the default scene to t_p; the
    ``quantities`` of its summary (row key: summary key) and its CPU time."""
    out.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-m", "dolfinx_leuko", "run", "--out", str(out)]
    cmd += [str(scene)] if scene is not None else ["--set", "time.after_peeling=0 s"]
    for s in sets:
        cmd += ["--set", s]
    env = child_env()
    env["PYTHONPATH"] = str(tree)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    with open(out / "run.log", "w") as log:
        rc = subprocess.call(cmd, cwd=tree, stdout=log, stderr=subprocess.STDOUT, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    row = {"returncode": rc, "wall_time_s": wall,
           "cpu_time_s": (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)}
    try:
        s = json.loads((out / "summary.json").read_text())
    except (OSError, ValueError) as e:
        row["stopped"] = f"no summary ({e})"
        return row
    row.update({k: s.get(v) for k, v in quantities.items()}, steps=s.get("steps"),
               stopped=s.get("stopped"))
    return row


def _median_row(runs: list[dict], k: int) -> dict:
    row = dict(runs[0], label=f"L{k}", level=k,
               cpu_time_s=statistics.median(r["cpu_time_s"] for r in runs),
               wall_time_s=statistics.median(r["wall_time_s"] for r in runs),
               cpu_times_s=[r["cpu_time_s"] for r in runs])
    row["repeat_identical"] = all(r.get("tp") == runs[0].get("tp") for r in runs)
    return row


def run_levels(trees: dict[str, Path], levels: list[int], repeat: int,
               extra: dict[str, list[str]], out: Path, done=None) -> dict[str, list[dict]]:
    """Every level ``repeat`` times with each code, the codes taking turns run by run (so
    that both see the same load of the machine); the median CPU and wall times kept.
    ``extra[name]``: that code's ``--set`` items. ``done(rows)`` is called after each level
    (the results so far are written)."""
    rows: dict[str, list[dict]] = {name: [] for name in trees}
    base = {name: defaults(tree) for name, tree in trees.items()}
    for k in levels:
        runs: dict[str, list[dict]] = {name: [] for name in trees}
        for i in range(repeat):
            for name, tree in trees.items():
                runs[name].append(run_once(tree, level_sets(k, base[name]) + extra[name],
                                           out / "runs" / f"{name}-L{k}-{i}"))
        for name in trees:
            row = _median_row(runs[name], k)
            print(f"bench adhesion-work-precision: {name} L{k}: t_p = {row.get('tp')} s, "
                  f"cpu {row['cpu_time_s']:.1f} s (median of {repeat})", flush=True)
            rows[name].append(row)
        if done is not None:
            done(rows)
    return rows


def richardson(rows: list[dict], key: str) -> float | None:
    """The extrapolated value from the three finest levels, if they converge monotonically
    with an observed order between 0.5 and 4."""
    vals = [r.get(key) for r in rows[-3:]]
    if len(vals) < 3 or any(v is None for v in vals):
        return None
    d1, d2 = vals[1] - vals[0], vals[2] - vals[1]
    if d1 == 0 or d2 == 0 or d1 * d2 < 0 or abs(d2) >= abs(d1):
        return None
    p = math.log(abs(d1 / d2)) / math.log(R)
    if not 0.5 <= p <= 4.0:  # no clear asymptotic order: no estimate
        return None
    return vals[2] + d2 / (R**p - 1.0)


def errors(rows: list[dict], ref: dict) -> None:
    """Relative errors against the reference values (in place)."""
    for r in rows:
        for q in QUANTITIES:
            v, x = r.get(q), ref.get(q)
            r[f"{q}_error"] = None if v is None or x in (None, 0) else abs(v - x) / abs(x)


def speedup(new: list[dict], old: list[dict]) -> float | None:
    """CPU(old)/CPU(new) at equal t_p error: the old curve interpolated (log-log) at each
    new level's error, the smallest such ratio over the levels where both are defined."""
    pts = sorted((r["tp_error"], r["cpu_time_s"]) for r in old
                 if r.get("tp_error") not in (None, 0.0))
    out = []
    for r in new:
        e = r.get("tp_error")
        if e in (None, 0.0) or len(pts) < 2 or not pts[0][0] <= e <= pts[-1][0]:
            continue
        for (e0, c0), (e1, c1) in zip(pts, pts[1:]):
            if e0 <= e <= e1 and e0 != e1:
                w = math.log(e / e0) / math.log(e1 / e0)
                out.append(math.exp((1 - w) * math.log(c0) + w * math.log(c1))
                           / r["cpu_time_s"])
                break
    return min(out) if out else None


def speedup_bounds(new: list[dict], old: list[dict]) -> list[dict]:
    """The levels of this code more accurate in t_p than every old level: for each, CPU of
    the old level with the smallest error over its CPU, a lower bound of the ratio at equal
    error (the old code would need a finer level than it ran)."""
    old = [r for r in old if r.get("tp_error") not in (None, 0.0)]
    if not old:
        return []
    best = min(old, key=lambda r: r["tp_error"])
    return [{"level": r["label"], "tp_error": r["tp_error"], "old_level": best["label"],
             "old_tp_error": best["tp_error"], "at_least": best["cpu_time_s"] / r["cpu_time_s"]}
            for r in new if r.get("tp_error") not in (None, 0.0)
            and r["tp_error"] <= best["tp_error"]]


COLUMNS = [("code", "code"), ("level", "label"), ("steps", "steps"),
           ("t_p (s)", ("tp", ".5f")), ("L_c(t_p) (µm)", ("lc", ".4f")),
           ("H_c/W_c(t_p)", ("hw", ".4f")), ("t_p error", ("tp_error", ".1e")),
           ("L_c error", ("lc_error", ".1e")), ("H/W error", ("hw_error", ".1e")),
           ("CPU (s)", ("cpu_time_s", ".1f")), ("wall (s)", ("wall_time_s", ".1f"))]


def plot(doc: dict, path: Path) -> None:
    """Error of t_p against CPU time, one curve per code; the default level marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4))
    for name, rows, style in (("this code", doc["levels"], "o-"),
                              ("old", doc.get("old", {}).get("levels", []), "s--")):
        pts = [(r["cpu_time_s"], r["tp_error"], r["label"]) for r in rows
               if r.get("tp_error")]
        if not pts:
            continue
        ax.loglog([p[0] for p in pts], [p[1] for p in pts], style, label=name)
        for c, e, k in pts:
            if k == doc["default_level"]:  # the label, e.g. "L1"
                ax.plot(c, e, "k*", ms=12)
    ax.set_xlabel("CPU time (s)")
    ax.set_ylabel("relative error of t_p")
    ax.set_title("default scene: work against precision (★ the default)")
    if ax.lines:
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    ap = bench.parser(__doc__, "adhesion-work-precision", scene=True)
    ap.add_argument("--levels", type=int, nargs="+", default=[0, 1, 2, 3])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--old", metavar="REV_OR_TREE", help="also run this version of the code")
    ap.add_argument("--new-set", action="append", default=[], metavar="KEY=VALUE",
                    help="a scene value for this code's runs only")
    args = bench.parse(ap)
    if os.environ.get("OMPI_COMM_WORLD_SIZE", "1") != "1":
        bench.error("adhesion-work-precision", "runs its scenes one at a time, in serial: "
                    "no --np")
    for item in args.new_set:
        if "=" not in item:
            bench.error("adhesion-work-precision", f"--new-set {item!r}: expected dotted.key=value")
    levels = sorted(set(args.levels))
    if levels[0] < 0 or levels[-1] > 5 or len(levels) < 1:
        bench.error("adhesion-work-precision", f"--levels {levels}: each in 0..5")
    out = Path(args.out).resolve()
    trees = {"new": ROOT}
    if args.old:
        trees["old"] = old_tree(args.old, out)
    extra = {"new": list(args.set) + list(args.new_set), "old": list(args.set)}
    run_levels(trees, levels, args.repeat, extra, out,
               done=lambda rows: write(rows, args, out))


def write(rows: dict[str, list[dict]], args, out: Path) -> None:
    """The table, JSON and plot of the levels run so far (the finest is the reference)."""
    doc = {"levels": [dict(r) for r in rows["new"]], "default_level": f"L{DEFAULT_LEVEL}"}
    if "old" in rows:
        doc["old"] = {"code": args.old, "levels": [dict(r) for r in rows["old"]]}
    doc["new_set"] = list(args.new_set)
    ref = dict(doc["levels"][-1])
    doc["reference"] = {"level": ref["label"], **{q: ref.get(q) for q in QUANTITIES},
                        "richardson": {q: richardson(doc["levels"], q) for q in QUANTITIES}}
    errors(doc["levels"], ref)
    if "old" in doc:
        errors(doc["old"]["levels"], ref)
        doc["speedup_at_equal_error"] = speedup(doc["levels"], doc["old"]["levels"])
        doc["speedup_at_least"] = speedup_bounds(doc["levels"], doc["old"]["levels"])
        doc["cpu_ratio_old_new_per_level"] = [
            o["cpu_time_s"] / n["cpu_time_s"]
            for n, o in zip(doc["levels"], doc["old"]["levels"])]
    table_rows = [dict(r, code="this code") for r in doc["levels"]]
    table_rows += [dict(r, code=f"old ({args.old})")
                   for r in doc.get("old", {}).get("levels", [])]
    lines = [f"Reference: level {ref['label']} (Richardson: "
             + ", ".join(f"{q} {bench.fmt(v, '.6g')}"
                         for q, v in doc["reference"]["richardson"].items()) + ")", ""]
    lines += bench.table(COLUMNS, table_rows)
    if "old" in doc:
        lines += ["", "CPU old/new per level: "
                  + ", ".join(f"{x:.2f}" for x in doc["cpu_ratio_old_new_per_level"])
                  + f"; at equal t_p error: {bench.fmt(doc['speedup_at_equal_error'], '.2f')}"]
        lines += [f"{b['level']} (t_p error {b['tp_error']:.1e}) is more accurate than the old "
                  f"code's best, {b['old_level']} ({b['old_tp_error']:.1e}): at equal error "
                  f"at least {b['at_least']:.2f}× faster" for b in doc["speedup_at_least"]]
    bench.write_markdown(out / "adhesion_work_precision.md", lines)
    bench.write_json(out / "adhesion_work_precision.json", doc)
    bench.write_json(args.json, doc)
    plot(doc, out / "adhesion_work_precision.png")


if __name__ == "__main__":
    main()
