"""Fidelity: each modelling closure alone and combined, beside the paper's numbers.

    ./leuko bench fidelity [--taus 3,6,9] [--cases local,paper_shared,...] [--jobs 2]
                           [--limit 12] [--max_change 0.05] [--out DIR] [--set key=value ...]
    ./leuko bench fidelity --sensitivity [--jobs 2] [--out DIR]
    ./leuko bench fidelity --zone-rules [--out DIR] [--set key=value ...]

Each case is the default scene (Table 1) with the ``[model]`` options of the case
(:mod:`dolfinx_leuko.closure`), run at each wall shear stress to t_p (or to ``--limit``
seconds when t_p is not reached), as its own process, ``--jobs`` at a time. The table gives
t_p, β = (H_c/W_c)_tp/(H_c/W_c)_t0, the balance angle θ_b = atan(F_v/F_s) of the δ-zone
bond force and the geometric tilt, δ/L_c, L_c and F_s at t0 and t_p, beside the paper's values.
``--sensitivity``: at τ_w = 6, under ``scenes/paper.toml``, t_p against what the paper leaves
unstated (the δ-zone load factor, δ's rule, L_c0, N_l over Table 1's 2-5e10 cm⁻², the wall
repulsion's reach; the contact mesh as a check), and the
trends of Figs 10 (μ_c, B) and 11a (N_l from 1e9 to 1e11 cm⁻²) under both closures.
``--zone-rules``: one run of ``scenes/paper.toml``, δ measured on each of its states by every
rule of :func:`dolfinx_leuko.physics.peeling_zone.zone_rules`, at t0 and t_p.
Writes ``DIR/fidelity.json`` and ``DIR/fidelity.md`` (``sensitivity.*`` with
``--sensitivity``, ``zone_rules.*`` with ``--zone-rules``); each run keeps its folder under
``DIR/runs/`` (``DIR/run/`` with ``--zone-rules``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as bench  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
DEFAULT = ROOT / "dolfinx_leuko" / "runners" / "default.toml"
PAPER = ROOT / "scenes" / "paper.toml"

# name: (scene, [model] overrides); the paper's scene is the closest combination
CASES = {
    "local": (DEFAULT, []),
    "rest_beyond": (DEFAULT, ["model.beyond_zone=rest"]),
    "paper_shared": (DEFAULT, ["model.kinetic_load=paper_shared"]),
    "paper_profile": (DEFAULT, ["model.kinetic_load=paper_profile"]),
    "circle": (DEFAULT, ["model.start=circle"]),
    "circle+paper_shared": (DEFAULT, ["model.start=circle", "model.kinetic_load=paper_shared"]),
    "paper_rotation": (DEFAULT, ["model.interior_flow=paper_rotation"]),
    "paper.toml": (PAPER, []),
    "paper.toml+paper_rotation": (PAPER, ["model.interior_flow=paper_rotation"]),
}
# the unstated quantities (paper closure) and the trends of Figs 10 and 11a (both closures)
SENSITIVITY = {
    "paper": [("model.load_factor", (0.8, 1.25)),
              ("parameters.initial_contact_length", ("3 um",)),
              # the wall's non-penetration reach (this code's, not the paper's) and the
              # contact mesh: what δ/L_c at t_p depends on, and what it does not
              ("parameters.repulsion_reach", ("45 nm", "50 nm", "70 nm")),
              ("mesh.edge", ("10 nm",)),
              ("parameters.ligand_density", (1e9, 1e10, 1e11)),
              ("parameters.cytoplasm_viscosity", (30.0, 300.0)),
              ("parameters.bending_stiffness", (0.5e-9, 3e-9))],
    "local": [("parameters.ligand_density", (1e9, 1e10, 1e11)),
              ("parameters.cytoplasm_viscosity", (30.0, 300.0)),
              ("parameters.bending_stiffness", (0.5e-9, 3e-9))],
}
PAPER_VALUES = {  # the paper's statements (text, Figs 4, 6, 9, 11)
    "peeling_time_s": {6.0: "3.8"},
    "shape_change_ratio": "≈ 0.8 (Fig 4a, 11)",
    "bond_force_angle": "45.5-65 (τ_w 3-9)",
    "peeling_zone_ratio": "0.02-0.04 (Fig 9a)",
    "drag_force": "1.3-2.3e-5 (τ_w 3-9)",
}


def child_env() -> dict:
    """The environment for a child run: without the MPI singleton's variables."""
    return {k: v for k, v in os.environ.items()
            if not k.startswith(("OMPI_COMM", "OMPI_MCA_ess", "PMIX", "OMPI_FILE", "OMPI_UNIVERSE",
                                 "OMPI_APP", "OMPI_FIRST", "OMPI_NUM", "OMPI_ARGV",
                                 "OMPI_MCA_orte", "OMPI_MCA_pmix"))}


def run_case(label: str, scene: Path, sets: list[str], out: Path) -> dict:
    """One run as its own process; its summary (or the failure) as a row."""
    out.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-m", "dolfinx_leuko", "run", str(scene), "--out", str(out)]
    for s in sets:
        cmd += ["--set", s]
    t0 = time.perf_counter()
    with open(out / "run.log", "w") as log:
        rc = subprocess.call(cmd, stdout=log, stderr=subprocess.STDOUT, env=child_env())
    row = {"case": label, "returncode": rc, "wall_s": time.perf_counter() - t0, "sets": sets}
    try:
        row.update(json.loads((out / "summary.json").read_text()))
    except (OSError, ValueError) as e:
        row["stopped"] = f"no summary ({e})"
    print(f"bench fidelity: {label}: t_p = {row.get('peeling_time_s')} "
          f"({row['wall_s']:.0f} s)", flush=True)
    return row


fmt = bench.fmt


def pct(v):
    return bench.DASH if v is None else f"{100 * v:.1f}"


def pair(a: str, b: str, spec: str, scale: float = 1.0):
    """A cell 'a / b' of two summary values (a dash for a missing one)."""
    def cell(r):
        return " / ".join(fmt(None if r.get(k) is None else r[k] * scale, spec) for k in (a, b))
    return cell


def pct_pair(a: str, b: str):
    return lambda r: f"{pct(r.get(a))} / {pct(r.get(b))}"


def ended(r) -> str:
    return (r.get("stopped") or "at t_p")[:60]


FIDELITY_COLUMNS = [
    ("τ_w", lambda r: fmt(r.get("parameters", {}).get("wall_shear_stress"), "g")),
    ("case", "case"), ("t_p (s)", ("peeling_time_s", ".3f")), ("β", ("shape_change_ratio", ".3f")),
    ("θ_b t0 / t_p (°)", pair("bond_force_angle_deg_t0", "bond_force_angle_deg_tp", ".1f")),
    ("tilt t0 / t_p (°)", pair("bond_tilt_deg_t0", "bond_tilt_deg_tp", ".1f")),
    ("δ/L_c t0 / t_p (%)", pct_pair("peeling_zone_ratio_t0", "peeling_zone_ratio_tp")),
    ("L_c t0 / t_p (µm)", pair("contact_length_t0_um", "contact_length_tp_um", ".2f")),
    ("F_s t0 / t_p (1e-5 dyn)", pair("drag_force_t0_dyn", "drag_force_tp_dyn", ".3f", 1e5)),
    ("ended", ended)]

SENSITIVITY_COLUMNS = [
    ("closure", "closure"), ("varied", "varied"), ("value", "value"),
    ("t_p (s)", ("peeling_time_s", ".3f")), ("β", ("shape_change_ratio", ".3f")),
    ("θ_b t_p (°)", ("bond_force_angle_deg_tp", ".1f")),
    ("δ/L_c t0 / t_p (%)", pct_pair("peeling_zone_ratio_t0", "peeling_zone_ratio_tp")),
    ("L_c t0 / t_p (µm)", pair("contact_length_t0_um", "contact_length_tp_um", ".2f")),
    ("H_c/W_c t0 / t_p", pair("shape_ratio_t0", "shape_ratio_tp", ".3f")),
    ("ended", ended)]


def zone_rules_run(scene: Path, sets: list[str], out: Path) -> list[dict]:
    """One run in this process, δ by every rule of :func:`zone_rules` on each of its states;
    rows for t0 and t_p (the state nearest t_p, as in ``summary.json``), δ/L_c and δ (µm)."""
    import dolfinx_leuko.runners.adhesion as adhesion
    from dolfinx_leuko.cli import main as leuko
    from dolfinx_leuko.closure import gathered_profile
    from dolfinx_leuko.physics.peeling_zone import contact_run, zone_rules

    states, diagnostics = [], adhesion.diagnostics

    def measured(sim, extra):
        b = sim.bonds
        s, x, xi, N, y = gathered_profile(b, b.stretch()[0], height=True)
        bonded = contact_run(s, N > b.N_c)
        if bonded.any():
            lc = float(np.ptp(x[bonded]))
            rules = zone_rules(s, x, y, xi, N, bonded, b.L_b, sim.data.initial * sim.R**2)
            um = sim.R * 1e4
            states.append((sim.t, lc * um, {k: v * um for k, v in rules.items()}))
        return diagnostics(sim, extra)

    adhesion.diagnostics = measured
    try:
        leuko(["run", str(scene), "--out", str(out), *sum((["--set", v] for v in sets), [])])
    finally:
        adhesion.diagnostics = diagnostics
    tp = json.loads((out / "summary.json").read_text()).get("peeling_time_s")
    picks = [("t0", states[0])]
    if tp is not None:
        picks.append(("t_p", min(states, key=lambda st: abs(st[0] - tp))))
    return [{"state": lab, "t_s": t, "contact_length_um": lc, "delta_um": r}
            for lab, (t, lc, r) in picks]


def zone_rules_table(rows: list[dict]) -> list[str]:
    labels = " | ".join(f"{r['state']} (t = {r['t_s']:.3f} s)" for r in rows)
    columns = [
        ("rule", "rule"),
        (f"δ/L_c (%): {labels}", lambda q: " / ".join(
            f"{100 * r['delta_um'][q['rule']] / r['contact_length_um']:.2f}" for r in rows)),
        ("δ (µm)", lambda q: " / ".join(f"{r['delta_um'][q['rule']]:.3f}" for r in rows))]
    return bench.table(columns, [{"rule": rule} for rule in rows[0]["delta_um"]])


def main() -> None:
    ap = bench.parser(__doc__, "fidelity", scene=True, json_file=False)
    ap.add_argument("--taus", default="3,6,9")
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--limit", type=float, default=12.0, help="the last time if no t_p (s)")
    ap.add_argument("--max_change", type=float, default=0.05,
                    help="time.max_change of every run (the scenes' default is 0.02)")
    ap.add_argument("--sensitivity", action="store_true")
    ap.add_argument("--closures", default="paper,local", help="with --sensitivity")
    ap.add_argument("--skip", default="", help="with --sensitivity: ';'-separated key=value "
                    "pairs not to run (e.g. measured already)")
    ap.add_argument("--zone-rules", action="store_true",
                    help="one run of scenes/paper.toml (with --set): δ by each rule of "
                    "physics.peeling_zone.zone_rules at t0 and t_p, from the same states")
    args = bench.parse(ap)
    out = Path(args.out)
    if args.zone_rules:
        rows = zone_rules_run(PAPER, args.set, out / "run")
        lines = zone_rules_table(rows) + ["", f"scenes/paper.toml {' '.join(args.set)}"]
        bench.write_json(out / "zone_rules.json", rows)
        bench.write_markdown(out / "zone_rules.md", lines)
        return
    common = [f"time.limit={args.limit}", 'time.after_peeling="0.05 s"',
              f"time.max_change={args.max_change}", 'time.fields_every="100 s"', *args.set]
    jobs = []
    if args.sensitivity:
        for closure in args.closures.split(","):
            scene = PAPER if closure == "paper" else DEFAULT
            for key, values in SENSITIVITY[closure]:
                for v in values:
                    if f"{closure}:{key}={v}" in args.skip.split(";"):
                        continue
                    jobs.append(({"closure": closure, "varied": key, "value": v}, scene,
                                 [*common, f"{key}={v}"]))
    else:
        for tau in (float(v) for v in args.taus.split(",")):
            for name in args.cases.split(","):
                scene, sets = CASES[name]
                jobs.append(({"case": name, "tau": tau}, scene,
                              [*common, *sets, f"parameters.wall_shear_stress={tau}"]))

    def go(job):
        meta, scene, sets = job
        label = "-".join(f"{v}" for v in meta.values()).replace("+", "_")
        row = run_case(meta.get("case", label), scene, sets,
                       out / "runs" / label.replace(" ", "").replace("/", "_"))
        row.update(meta)
        return row

    out.mkdir(parents=True, exist_ok=True)
    stem = "sensitivity" if args.sensitivity else "fidelity"
    done: dict[int, dict] = {}

    def write():
        """The table so far (in the order of the jobs): nothing is lost if the bench stops."""
        rows = [done[k] for k in sorted(done)]
        bench.write_json(out / f"{stem}.json", rows)
        lines = bench.table(SENSITIVITY_COLUMNS if args.sensitivity else FIDELITY_COLUMNS, rows)
        lines += ["", f"Common settings: {' '.join(common)}",
                  "The paper: " + "; ".join(f"{k}: {v}" for k, v in PAPER_VALUES.items())]
        bench.write_markdown(out / f"{stem}.md", lines, echo=False)
        return lines

    with ThreadPoolExecutor(max_workers=args.jobs) as ex:
        futures = {ex.submit(go, job): k for k, job in enumerate(jobs)}
        for f in as_completed(futures):
            done[futures[f]] = f.result()
            lines = write()
    print("\n".join(lines))


if __name__ == "__main__":
    main()
