"""``./leuko report DIR...``: the paper's stated numbers beside ours, with the figures.

Reads every ``summary.json`` (one scene run) and ``study.csv`` (a study) below the given
folders, picks for each of the paper's statements the runs that speak to it (by scene kind and
parameters), and writes ``report.md`` and ``report.html`` to ``--out``: one row per statement
with the paper's value, ours, where ours comes from (the run folder, its scene file and the
commit that computed it) and a verdict. A statement that no run speaks to says so.
"""

from __future__ import annotations

import csv
import html
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import quote

import numpy as np

TABLE1 = {"receptor_density": 3e10, "ligand_density": 3e10, "bending_stiffness": 1.15e-9,
          "cytoplasm_viscosity": 100.0, "transition_stiffness": 3.96}
# A number against a range of the paper: "within" it, "close" if beyond an end by at most this
# fraction of that end, else "differs".
RANGE_TOLERANCE = 0.10
LOCAL = "this code's"  # the closure of the default [model] options
LEGEND = (f"Verdicts: within: inside the paper's range; close: outside it by at most "
          f"{100 * RANGE_TOLERANCE:g} % of the nearer end; agrees / partly / differs: the test "
          "in brackets is met / met in part / not met.")


@dataclass
class Run:
    """One scene run: its summary and where it is."""

    path: Path
    summary: dict

    @property
    def kind(self) -> str:
        """The scene kind."""
        return self.summary.get("kind", "")

    @property
    def params(self) -> dict:
        """The run's parameters (CGS)."""
        return self.summary.get("parameters", {})

    def scene(self) -> dict:
        """The resolved scene.toml of the run ({} when absent)."""
        import tomllib

        f = self.path / "scene.toml"
        try:
            return tomllib.loads(f.read_text())
        except (OSError, tomllib.TOMLDecodeError):
            return {}

    def is_t0_cap(self) -> bool:
        """A drag run on the t0 cap of the default contact (the paper's Fig 5 cell)."""
        sc = self.scene()
        shape = sc.get("shape", {}) or sc.get("drag", {})
        lc = self.params.get("initial_contact_length", 2e-4)
        return (shape.get("type", "cap") == "cap" and abs(lc - 2e-4) < 1e-9
                and "contact_length" not in {k for k, v in shape.items() if v not in
                                             ("2 um", 2e-4, None)})

    def source(self) -> str:
        """Where the number comes from: the folder and the commit."""
        prov = self.summary.get("provenance", {})
        commit = str(prov.get("commit", "?"))[:10] + ("+" if prov.get("dirty") else "")
        return f"`{self.path}` (scene.toml, commit {commit})"

    @property
    def closure(self) -> str:
        """The modelling closure of an adhesion run (``[model]``): ``"this code's"`` for the
        defaults, else the options that differ (e.g. ``paper: start circle, kinetic_load
        paper_profile``)."""
        from dolfinx_leuko.closure import ModelOptions

        m = self.summary.get("model") or {}
        try:
            opts = ModelOptions.model_validate(m)
        except ValueError:
            return "unknown"
        if opts.is_default:
            return LOCAL
        ref = ModelOptions().model_dump()
        return "paper: " + ", ".join(f"{k} {v}" for k, v in opts.model_dump().items()
                                     if v != ref[k])

    def is_table1(self, *except_keys: str) -> bool:
        """Whether the run has Table 1's values (but ``except_keys``) and the paper's t0.

        A flow onset (``time.onset_from``) is not the paper's t0.
        """
        if self.summary.get("onset_from_dyn_cm2") is not None:
            return False
        return all(abs(self.params.get(k, v) - v) <= 1e-9 * abs(v) for k, v in TABLE1.items()
                   if k not in except_keys)


@dataclass
class Row:
    """One statement of the paper; ``criterion``: the test the verdict applied."""

    what: str
    paper: str
    ours: str = "no run here speaks to it"
    source: str = ""
    verdict: str = "—"
    notes: str = ""
    criterion: str = ""

    def judge(self, ok: bool, criterion: str, partly: bool = False) -> None:
        """``agrees`` if ``ok``, else ``partly`` if ``partly``, else ``differs``."""
        self.verdict = "agrees" if ok else "partly" if partly else "differs"
        self.criterion = f"test: {criterion}"

    def judge_range(self, values: list[float], lo: float, hi: float, unit: str = "",
                    scale: float = 1.0, tol: float = RANGE_TOLERANCE) -> None:
        """Every value against the paper's range [lo, hi]: within, close (``tol``), differs."""
        if all(lo <= v <= hi for v in values):
            self.verdict = "within"
        elif all(lo * (1 - tol) <= v <= hi * (1 + tol) for v in values):
            self.verdict = "close"
        else:
            self.verdict = "differs"
        self.criterion = (f"test: inside {scale * lo:g}–{scale * hi:g}{unit}; close: at most "
                          f"{100 * tol:g} % beyond an end, {scale * lo * (1 - tol):.4g}–"
                          f"{scale * hi * (1 + tol):.4g}{unit}")

    def cell(self) -> str:
        """The verdict with its criterion."""
        return f"{self.verdict} ({self.criterion})" if self.criterion else self.verdict


@dataclass
class Collection:
    """All runs and studies below some folders."""

    runs: list[Run] = field(default_factory=list)
    studies: list[tuple[Path, list[dict]]] = field(default_factory=list)
    figures: list[Path] = field(default_factory=list)

    @classmethod
    def scan(cls, folders: list[Path]) -> Collection:
        """Every summary.json and study.csv below ``folders``."""
        c = cls()
        for top in folders:
            for f in sorted(Path(top).rglob("summary.json")):
                try:
                    s = json.loads(f.read_text())
                except (OSError, json.JSONDecodeError):
                    continue
                if s.get("dry_run"):
                    continue
                c.runs.append(Run(f.parent, s))
            for f in sorted(Path(top).rglob("study.csv")):
                with f.open() as fh:
                    c.studies.append((f.parent, list(csv.DictReader(fh))))
            c.figures += sorted(Path(top).rglob("study.png")) + sorted(
                Path(top).rglob("plot_*.png")) + sorted(Path(top).rglob("histories.png"))
        return c

    def closures(self) -> list[str]:
        """The closures of the adhesion runs (this code's first); [this code's] if none."""
        found = {r.closure for r in self.runs if r.kind == "adhesion"}
        return [LOCAL] + sorted(found - {LOCAL}) if LOCAL in found or not found else sorted(found)

    def with_closure(self, closure: str) -> Collection:
        """The same runs with only the adhesion runs of one closure (the others as they are)."""
        keep = [r for r in self.runs if r.kind != "adhesion" or r.closure == closure]
        return Collection(keep, self.studies, self.figures)

    def of(self, kind: str) -> list[Run]:
        """The runs of a kind that did not stop early."""
        return [r for r in self.runs if r.kind == kind and not r.summary.get("stopped")]


def _num(v) -> float | None:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _tau(r: Run) -> float:
    return float(r.params.get("wall_shear_stress", float("nan")))


def _unique(runs: list[Run], key) -> list[Run]:
    """One run per value of ``key(run)`` (the first found), sorted by that value."""
    seen: dict = {}
    for r in runs:
        seen.setdefault(key(r), r)
    return [seen[k] for k in sorted(seen)]


ROWS: list = []


def row(fn):
    """Register a statement: ``fn(c)`` gives its Row (or Rows); the report keeps this order."""
    ROWS.append(fn)
    return fn


def build_rows(c: Collection) -> list[Row]:
    """The paper's statements with our numbers (one table per closure)."""
    rows = []
    for fn in ROWS:
        out = fn(c)
        rows += out if isinstance(out, list) else [out]
    return rows


@row
def _bond_density(c: Collection) -> Row:
    r = Row("initial bond density N_b0 (eq 10), N_r = N_l = 3e10 cm⁻²", "1.3e10 cm⁻²")
    cand = [x for x in c.runs if "initial_bond_density_cm2" in x.summary and x.is_table1()]
    if cand:
        v = cand[0].summary["initial_bond_density_cm2"]
        r.ours, r.source = f"{v:.4g} cm⁻²", cand[0].source()
        r.judge(abs(v - 1.3e10) / 1.3e10 <= 0.05, "within 5 % of 1.3e10 cm⁻²")
    return r


@row
def _peak_shear(c: Collection) -> Row:
    r = Row("peak shear stress on the cell τ_max/τ_w (t0)", "≈ 2.5")
    cand = [x for x in c.of("drag") if "peak_cell_shear_ratio" in x.summary and x.is_t0_cap()]
    if cand:
        v = [x.summary["peak_cell_shear_ratio"] for x in cand]
        r.ours = f"{min(v):.2f}–{max(v):.2f} ({len(v)} drag runs)"
        r.source = cand[0].source()
        r.judge(min(abs(np.array(v) - 2.5)) <= 0.5, "some run within ± 0.5 of 2.5")
        r.notes = ("our rigid t0 cap protrudes further into the flow than the flattened "
                   "cells of the paper; an aspect-0.3 ellipse gives ≈ 1.9")
    return r


@row
def _pressure_difference(c: Collection) -> Row:
    r = Row("pressure difference over the cell, τ_w = 3–9 dyn/cm²", "14–45 dyn/cm²")
    cand = sorted([x for x in c.of("drag") if "pressure_difference_cell_dyn_cm2" in x.summary
                   and 2.9 <= _tau(x) <= 9.1], key=_tau)
    if cand:
        lo, hi = (cand[0].summary["pressure_difference_cell_dyn_cm2"],
                  cand[-1].summary["pressure_difference_cell_dyn_cm2"])
        r.ours = (f"{lo:.1f} (τ_w = {_tau(cand[0]):g}) – {hi:.1f} (τ_w = {_tau(cand[-1]):g}) "
                  f"dyn/cm² (max − min on the cell surface)")
        r.source = cand[0].source()
        r.judge(lo >= 0.5 * 14 and hi <= 2 * 45, "within a factor 2 of 14–45 dyn/cm²: 7–90")
    return r


@row
def _drag_force(c: Collection) -> Row:
    r = Row("drag force F_s on the adhered cell, τ_w = 3–9", "1.3–2.3e-5 dyn; F_s/τ_w falls "
            "with τ_w")
    cand = _unique([x for x in c.of("adhesion") if x.is_table1() and 2.9 <= _tau(x) <= 9.1],
                   _tau)
    key = "drag_force_tp_dyn"
    if not cand:
        cand = _unique([x for x in c.of("equilibrium") if 2.9 <= _tau(x) <= 9.1], _tau)
        key = "drag_force_dyn"
    if cand:
        f = [(_tau(x), x.summary.get(key)) for x in cand if x.summary.get(key)]
        r.ours = ", ".join(f"{v:.3g} (τ_w {t:g})" for t, v in f) + " dyn"
        per = [v / t for t, v in f]
        falls = all(b < a for a, b in zip(per, per[1:])) if len(per) > 1 else None
        r.notes = f"F_s/τ_w {'falls' if falls else 'does not fall'} with τ_w" if len(
            per) > 1 else ""
        r.source = cand[0].source()
        in_range = all(0.5e-5 <= v <= 5e-5 for _, v in f)
        r.judge(in_range and bool(falls), "every F_s in 0.5e-5–5e-5 dyn (the paper's within "
                "a factor 2.6) and F_s/τ_w falling", partly=in_range or bool(falls))
    return r


@row
def _goldman(c: Collection) -> Row:
    r = Row("2D ring drag against the 3D sphere (Goldman, Cox & Brenner)",
            "the sphere's drag is much larger (Fig 6)")
    cand = [x for x in c.of("drag") if x.summary.get("goldman_drag_force_dyn")
            and x.is_t0_cap()]
    if cand:
        ratios = [x.summary["drag_force_dyn"] / x.summary["goldman_drag_force_dyn"]
                  for x in cand]
        r.ours = f"F_s(ring)/F(sphere) = {min(ratios):.2f}–{max(ratios):.2f}"
        r.source = cand[0].source()
        r.judge(max(ratios) < 1, "the ratio below 1 in every run")
    return r


@row
def _fig7_minimum(c: Collection) -> Row:
    r = Row("F_s/τ_w against H_c/W_c (rigid cells, Fig 7)", "minimum near H_c/W_c ≈ 0.2")
    for folder, srows in c.studies:
        if not srows or "shape.aspect" not in srows[0] or "drag_force_dyn" not in srows[0]:
            continue
        groups: dict = {}
        for s in srows:
            if s.get("error"):
                continue
            groups.setdefault(s.get("parameters.channel_height", ""), []).append(
                (_num(s["shape_ratio"]), _num(s["drag_force_dyn"])
                 / (_num(s.get("parameters.wall_shear_stress")) or 6.0)))
        mins = []
        for d, pts in groups.items():
            pts = sorted(p for p in pts if p[0] is not None and p[1] is not None)
            if len(pts) > 2:
                mins.append((d, min(pts, key=lambda p: p[1])[0]))
        if mins:
            r.ours = "minimum at H_c/W_c = " + ", ".join(f"{m:.2f} (D = {d})" for d, m in mins)
            r.source = f"`{folder}` (study.csv)"
            r.judge(all(0.1 <= m <= 0.35 for _, m in mins), "every minimum at H_c/W_c "
                    "0.1–0.35")
            break
    return r


@row
def _peeling_time(c: Collection) -> Row:
    r = Row("peeling time t_p at τ_w = 6 dyn/cm² (Table 1)", "3.8 s")
    cand = [x for x in c.of("adhesion") if x.is_table1() and abs(_tau(x) - 6) < 1e-9
            and x.summary.get("peeling_time_s")]
    if cand:
        v = cand[0].summary["peeling_time_s"]
        r.ours, r.source = f"{v:.3f} s", cand[0].source()
        r.judge(abs(v - 3.8) / 3.8 <= 0.25, "within 25 % of 3.8 s: 2.85–4.75 s")
        if cand[0].closure == LOCAL:
            r.notes = ("the trailing-edge bonds are stretched by ≈ 13 nm at t0 (the bending "
                       "boundary layer, resolved at 20 nm), so they break at ≈ 3 K−0, and "
                       "faster as the edge weakens; t_p is then short against the cell's "
                       "viscous time μ_c R³/B = 5.6 s, so the cell barely deforms before t_p "
                       "(docs/model.md, closures)")
    return r


@row
def _zone_and_tilt(c: Collection) -> list[Row]:
    rows = []
    for what, paper, key, lo, hi in (
            ("peeling zone δ/L_c", "2–4 %", "peeling_zone_ratio_tp", 0.02, 0.04),
            ("mean bond tilt θ (geometric)", "45.5–65°", "bond_tilt_deg_tp", 45.5, 65.0),
            ("bond force angle θ_b = atan(F_v/F_s) (the paper's balance)", "45.5–65°",
             "bond_force_angle_deg_tp", 45.5, 65.0)):
        r = Row(f"{what} at t_p, τ_w = 3–9", paper)
        cand = _unique([x for x in c.of("adhesion") if x.is_table1() and 2.9 <= _tau(x) <= 9.1
                        and x.summary.get(key) is not None], _tau)
        if cand:
            v = [x.summary[key] for x in cand]
            fmt = (lambda a: f"{100 * a:.1f} %") if "ratio" in key else (lambda a: f"{a:.1f}°")
            r.ours = ", ".join(f"{fmt(a)} (τ_w {_tau(x):g})" for a, x in zip(v, cand))
            r.source = cand[0].source()
            if "ratio" in key:
                r.judge_range(v, lo, hi, " %", scale=100.0)
            else:
                r.judge_range(v, lo, hi, "°")
        rows.append(r)
    return rows


@row
def _shape_change(c: Collection) -> Row:
    r = Row("shape change β = (H_c/W_c)_tp/(H_c/W_c)_t0, τ_w = 6", "≈ 0.8 (Figs 4a, 11)")
    cand = [x for x in c.of("adhesion") if x.is_table1() and abs(_tau(x) - 6) < 1e-9
            and x.summary.get("shape_change_ratio") is not None]
    if cand:
        v = cand[0].summary["shape_change_ratio"]
        r.ours, r.source = f"{v:.3f}", cand[0].source()
        r.judge_range([v], 0.7, 0.9)
    return r


def _by_tau(c: Collection) -> list[Run]:
    """One Table 1 adhesion run with a t_p per τ_w, sorted by τ_w (the trend rows)."""
    return _unique([x for x in c.of("adhesion") if x.is_table1()
                    and x.summary.get("peeling_time_s")], _tau)


@row
def _tp_against_tau(c: Collection) -> Row:
    r = Row("t_p against τ_w (3 → 6 → 9)", "falls")
    cand = _by_tau(c)
    taus = sorted({_tau(x) for x in cand})
    if len(taus) > 1:
        tp = [next(x for x in cand if _tau(x) == t).summary["peeling_time_s"] for t in taus]
        r.ours = ", ".join(f"{v:.3f} s (τ_w {t:g})" for t, v in zip(taus, tp))
        r.source = cand[0].source()
        r.judge(all(b < a for a, b in zip(tp, tp[1:])), "t_p falls at every step of τ_w")
    return r


@row
def _contact_against_tau(c: Collection) -> Row:
    r = Row("contact length at t_p against τ_w", "grows")
    cand = _by_tau(c)
    taus = sorted({_tau(x) for x in cand})
    if len(taus) > 1:
        sel = [next(x for x in cand if _tau(x) == t) for t in taus]
        lb = [x.summary.get("contact_length_tp_um") for x in sel]
        lw = [x.summary.get("wall_contact_length_tp_um") for x in sel]
        r.ours = ("bonded: " + ", ".join(f"{v:.2f}" for v in lb) + " µm; touching the wall: "
                  + ", ".join(f"{v:.2f}" for v in lw if v is not None) + " µm (τ_w "
                  + ", ".join(f"{t:g}" for t in taus) + ")")
        r.source = sel[0].source()
        grows_w = all(b > a for a, b in zip(lw, lw[1:])) if None not in lw else False
        grows_b = all(b > a for a, b in zip(lb, lb[1:]))
        r.judge(grows_b, "the bonded length grows at every step of τ_w", partly=grows_w)
        if not grows_b and grows_w:
            r.criterion += "; partly: only the length touching the wall does"
        r.notes = ("the flow presses more membrane onto the wall at higher τ_w; it rests near "
                   "the bond length (wall repulsion reach 1.1 L_b) and bonds form under it"
                   if grows_b else "the membrane the flow presses onto the wall grows with "
                   "τ_w; the bonded contact does not (bonds cannot form under it)")
    return r


def _tp_against(c: Collection, key: str) -> tuple[list[Run], list[tuple]]:
    """The Table 1 runs at τ_w = 6 but for ``key``, one per value; their (value, t_p)."""
    sel = _unique([x for x in c.of("adhesion") if x.is_table1(key)
                   and abs(_tau(x) - 6) < 1e-9 and x.summary.get("peeling_time_s")],
                  lambda x: x.params.get(key))
    return sel, [(x.params.get(key), x.summary["peeling_time_s"]) for x in sel]


@row
def _tp_against_kts(c: Collection) -> Row:
    r = Row("t_p against K_ts (slip bonds)", "smaller K_ts shortens t_p")
    sel, pairs = _tp_against(c, "transition_stiffness")
    if len(pairs) > 1:
        r.ours = ", ".join(f"{v:.3f} s (K_ts {k:g})" for k, v in pairs)
        r.source = "; ".join(x.source() for x in sel)
        r.judge(all(b[1] > a[1] for a, b in zip(pairs, pairs[1:])),
                "t_p grows with K_ts at every step")
    return r


@row
def _tp_against_bending(c: Collection) -> Row:
    r = Row("t_p against the bending stiffness B", "deformable cells hold longer")
    sel, pairs = _tp_against(c, "bending_stiffness")
    if len(pairs) > 1:
        r.ours = ", ".join(f"{v:.3f} s (B {k:.3g})" for k, v in pairs)
        r.source = "; ".join(x.source() for x in sel)
        falls = all(b[1] < a[1] for a, b in zip(pairs, pairs[1:]))
        softest = pairs[0][1] == max(v for _, v in pairs)
        r.judge(falls, "t_p falls as B grows, at every step", partly=softest)
        if not falls and softest:
            r.criterion += "; partly: the smallest B holds longest"
    return r


@row
def _critical_ligands(c: Collection) -> Row:
    r = Row("critical ligand density", "N_l ≈ 1e9 cm⁻²: below it the cell does not hold")
    sel = [x for x in c.runs if x.kind == "adhesion" and x.is_table1("ligand_density")
           and abs(_tau(x) - 6) < 1e-9]
    held: dict = {}
    for x in sel:
        held.setdefault(x.params.get("ligand_density"),
                        (x.summary.get("peeling_time_s"), x.summary.get("stopped")))
    if len(held) > 1:
        r.ours = "; ".join(f"N_l {k:.2g}: " + (f"t_p {v[0]:.3g} s" if v[0] is not None else
                                               f"no t_p ({(v[1] or '')[:60]})")
                           for k, v in sorted(held.items()))
        weak = [v[0] for k, v in held.items() if k <= 1.5e9 and v[0] is not None]
        strong = [v[0] for k, v in held.items() if k >= 1e10 and v[0] is not None]
        if weak and strong:
            r.judge(max(weak) < 0.01 and min(strong) > 0.1, "t_p < 0.01 s at N_l ≤ 1.5e9 "
                    "and > 0.1 s at N_l ≥ 1e10 cm⁻²")
        r.notes = ("t_p → 0 (the trailing edge lets go at once) as N_l falls to a few 1e9 "
                   "cm⁻²")
        r.source = sel[0].source()
    return r


def fig6(c: Collection, out: Path) -> Path | None:
    """Fig 6: F_s, T_z and F_s/τ_w, T_z/τ_w against τ_w.

    The rigid t0 caps (drag runs, per contact length), the deformable cell at t0 and t_p
    (Table 1 adhesion runs) and the Goldman–Cox–Brenner sphere of the cell's radius.
    """
    caps: dict = {}
    gold = []
    for r in c.of("drag"):
        sc = r.scene()
        shape = sc.get("shape", {}) or {}
        if shape.get("type", "cap") != "cap" or "drag_force_dyn" not in r.summary:
            continue
        tau = _tau(r)
        lc = (shape.get("contact_length")
              or f"{r.params.get('initial_contact_length', 2e-4) * 1e4:g} um")
        caps.setdefault(str(lc), []).append((tau, r.summary["drag_force_dyn"],
                                             abs(r.summary["torque_dyn_cm"])))
        if r.summary.get("goldman_drag_force_dyn"):
            gold.append((tau, r.summary["goldman_drag_force_dyn"],
                         abs(r.summary.get("goldman_torque_dyn_cm", float("nan")))))
    adh = {}
    for r in c.of("adhesion"):
        if r.is_table1() and r.summary.get("drag_force_tp_dyn"):
            adh[_tau(r)] = r.summary
    if not caps and not adh:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 4, figsize=(17, 3.8))

    def line(pts, label, style):
        pts = sorted(set(pts))
        if not pts:
            return
        t = [p[0] for p in pts]
        for k, (i, per) in enumerate(((1, False), (2, False), (1, True), (2, True))):
            ax[k].plot(t, [p[i] / (p[0] if per else 1.0) for p in pts], style, label=label)

    for lc, pts in sorted(caps.items()):
        line(pts, f"rigid cap, L_c = {lc}", "o-")
    line(gold, "sphere (Goldman et al.)", "k--")
    taus = sorted(adh)
    for when in ("t0", "tp"):
        line([(t, adh[t][f"drag_force_{when}_dyn"], abs(adh[t][f"torque_{when}_dyn_cm"]))
              for t in taus], f"deformable, {'t0' if when == 't0' else 't_p'}",
             "s-" if when == "t0" else "^:")
    for a, y in zip(ax, ("F_s (dyn)", "|T_z| (dyn cm)", "F_s/τ_w (cm²)", "|T_z|/τ_w (cm³)")):
        a.set_xlabel("τ_w (dyn/cm²)")
        a.set_ylabel(y)
        a.grid(alpha=0.3)
    ax[0].legend(fontsize=7)
    fig.tight_layout()
    path = out / "fig6.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write(out: Path, folders: list[Path]) -> Path:
    """Write report.md and report.html; returns the Markdown path."""
    c = Collection.scan(folders)
    # one table per modelling closure of the adhesion runs (this code's, the paper's)
    tables = [(k, build_rows(c.with_closure(k))) for k in c.closures()]
    out.mkdir(parents=True, exist_ok=True)
    f6 = fig6(c, out)
    if f6 is not None:
        c.figures.insert(0, f6)
    md = ["# dolfinx_leuko against Dong et al. (1999)", "",
          f"{len(c.runs)} scene runs and {len(c.studies)} studies read from "
          + ", ".join(f"`{f}`" for f in folders) + ".", "", LEGEND, ""]
    for closure, rows in tables:
        md += [f"## Closure: {closure}", "",
               "| statement | paper | ours | from | verdict | why we differ |",
               "|---|---|---|---|---|---|"]
        for r in rows:
            md.append(f"| {r.what} | {r.paper} | {r.ours} | {r.source} | {r.cell()} | "
                      f"{r.notes} |")
        md.append("")
    md += ["## Figures", ""]
    # the figures by their paths from the report's folder: the report moves with the runs
    here = out.resolve()
    links = [quote(Path(os.path.relpath(f.resolve(), here)).as_posix()) for f in c.figures]
    for f, link in zip(c.figures, links):
        md.append(f"![{f.parent.name}]({link})")
    (out / "report.md").write_text("\n".join(md) + "\n")
    head = ("<tr><th>statement</th><th>paper</th><th>ours</th><th>from</th><th>verdict</th>"
            "<th>why we differ</th></tr>")
    cells = "".join(
        f"<h2>Closure: {html.escape(closure)}</h2><table>{head}" + "".join(
            "<tr>" + "".join(f"<td>{html.escape(x)}</td>" for x in
                             (r.what, r.paper, r.ours, r.source.replace("`", ""), r.cell(),
                              r.notes)) + "</tr>" for r in rows) + "</table>"
        for closure, rows in tables)
    figs = "".join(f'<figure><img src="{html.escape(link)}" style="max-width:100%">'
                   f"<figcaption>{html.escape(str(f))}</figcaption></figure>"
                   for f, link in zip(c.figures, links))
    (out / "report.html").write_text(
        "<!doctype html><meta charset='utf-8'><title>dolfinx_leuko report</title>"
        "<style>body{font-family:sans-serif;max-width:1200px;margin:auto}td,th{border:1px "
        "solid #ccc;padding:4px;vertical-align:top}table{border-collapse:collapse}</style>"
        "<h1>dolfinx_leuko against Dong et al. (1999)</h1>"
        f"<p>{html.escape(LEGEND)}</p>" + cells + "<h2>Figures</h2>" + figs)
    return out / "report.md"
