"""Studies: a base scene swept over a grid of values.

The scenes run as independent groups of MPI ranks (sub-communicators), one row per scene in
``study.csv``.

A study file::

    base = "scene.toml"            # or an inline [base] table holding a scene
    ranks_per_scene = 1            # size of each group (default 1)
    [sweep]
    "parameters.wall_shear_stress" = [3.0, 6.0, 9.0]
    "shape.contact_length" = ["1 um", "2 um"]      # a full grid over all keys
    [[extra]]                      # optional scenes besides the grid (their own values)
    "parameters.wall_shear_stress" = 12.0
    [[plot]]                       # optional figures, plot_<name>.png: summary entries
    name = "drag"                  # against a summary entry or a swept key, one line per
    x = "shape_ratio"              # value of ``group`` (a swept key)
    y = ["drag_per_shear_cm2"]
    group = "parameters.channel_height"
    # kind = "states": the motion regime of each scene at (x, y[0]), a state diagram

Without ``[[plot]]`` the main summary entries are drawn against the first swept key
(``study.png``).

``mpirun -n N python3 -m dolfinx_leuko study STUDY.toml`` runs N / ranks_per_scene scenes at a
time; the same command runs unchanged on a cluster. A scene that fails is a row with its
error, not a lost study.
"""

from __future__ import annotations

import itertools
import json
import math
import time
import traceback
from pathlib import Path
from typing import Any, Literal

from mpi4py import MPI

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from dolfinx_leuko.log import logger
from dolfinx_leuko.scene import SceneError, apply_overrides, load_scene_data, read_toml

TEXT_ENTRIES = ("motion_regime", "stopped")  # summary entries that are words, kept
PLOTTED = ("drag_force_dyn", "torque_dyn_cm", "peak_cell_shear_ratio",
           "pressure_drop_cell_dyn_cm2", "shape_ratio", "tension_zone_ratio", "bond_tilt_deg",
           "first_rupture_time_s", "peeling_time_s", "contact_length_tp_um",
           "wall_contact_length_tp_um", "shape_ratio_tp", "peeling_zone_ratio_tp")


class PlotSpec(BaseModel):
    """One figure of a study: summary entries ``y`` against ``x``, a line per ``group``."""

    model_config = ConfigDict(extra="forbid")
    name: str
    x: str
    y: list[str]
    group: str | None = None
    logx: bool = False
    logy: bool = False
    kind: Literal["lines", "states"] = "lines"  # states: the regime at (x, y[0])


class StudyFile(BaseModel):
    """The structure of a study file."""

    model_config = ConfigDict(extra="forbid")
    name: str = ""
    base: str | dict[str, Any]
    ranks_per_scene: int = Field(1, ge=1)
    sweep: dict[str, list[Any]] = Field(default_factory=dict)
    # scenes besides the grid: each a table of values (a row of a state diagram, ...)
    extra: list[dict[str, Any]] = Field(default_factory=list)
    plot: list[PlotSpec] = Field(default_factory=list)


def _format(v) -> str:
    return str(v).replace(" ", "").replace("/", "_")


def expand(path: Path, overrides: list[str] | None = None,
           tiny: bool = False) -> tuple[StudyFile, list[dict]]:
    """The study and its scenes: a list of {"name", "values", "data"} (grid over the sweep).

    ``tiny``: only the first and last value of the first swept key and the first value of
    the others, the ``overrides`` applied over the swept values too (a quick check that a
    study runs: its step budget wins over a sweep's ``time.max_steps``).
    """
    raw = read_toml(path, "study")
    try:
        study = StudyFile.model_validate(raw)
    except ValidationError as e:
        raise SceneError(f"{path}: " + "; ".join(
            f"{'.'.join(map(str, x['loc']))}: {x['msg']}" for x in e.errors())) from None
    if isinstance(study.base, str):
        base_path = Path(study.base)
        if not base_path.is_absolute():
            base_path = path.parent / base_path
        base = read_toml(base_path, f"{path}: base scene")
        source = str(base_path)
    else:
        base, source = dict(study.base), str(path)
    base = apply_overrides(base, overrides or [])
    keys = list(study.sweep)
    for k in keys:
        if not study.sweep[k]:
            raise SceneError(f"{path}: sweep '{k}' has no values")
    if tiny and keys:
        first = study.sweep[keys[0]]
        study.sweep = {keys[0]: [first[0], first[-1]] if len(first) > 1 else first[:1],
                       **{k: study.sweep[k][:1] for k in keys[1:]}}
    scenes = []
    stem = study.name or path.stem
    grid = [dict(zip(keys, combo)) for combo in
            (itertools.product(*(study.sweep[k] for k in keys)) if keys else [()])]
    for values in grid + ([] if tiny else [dict(e) for e in study.extra]):
        sets = [f"{k}={json.dumps(v)}" for k, v in values.items()]
        name = "-".join([stem] + [f"{k.split('.')[-1]}={_format(v)}" for k, v in values.items()])
        data = apply_overrides(base, sets)
        if tiny:  # a tiny run's limits (the overrides) win over the sweep's values
            data = apply_overrides(data, overrides or [])
        data["name"] = name
        scenes.append({"name": name, "values": values, "data": data, "source": source})
    return study, scenes


def run_study(path: Path, out: Path, overrides: list[str] | None = None,
              dry_run: bool = False, comm: MPI.Comm = MPI.COMM_WORLD,
              tiny: bool = False) -> list[dict]:
    """Run every scene of a study on sub-communicators; write ``study.csv`` and plots."""
    from dolfinx_leuko import runners as kinds

    study, items = expand(path, overrides, tiny=tiny)
    # validate every scene before running any
    for it in items:
        it["scene"] = load_scene_data(it["data"], it["source"])
    if dry_run:
        if comm.rank == 0:
            for it in items:
                print(f"{it['name']}: {it['values']}")
            print(f"{len(items)} scene(s), {study.ranks_per_scene} rank(s) each")
        return []
    size = min(study.ranks_per_scene, comm.size)
    ngroups = max(1, comm.size // size)
    color = comm.rank // size if comm.rank < ngroups * size else MPI.UNDEFINED
    sub = comm.Split(color, comm.rank)
    rows = []
    if sub != MPI.COMM_NULL:
        try:
            for i, it in enumerate(items):
                if i % ngroups == color:
                    row = _run_one(it, i, color, out, sub, kinds)
                    if sub.rank == 0:
                        rows.append(row)
        finally:
            sub.Free()
    gathered = comm.gather(rows, root=0)
    if comm.rank != 0:
        return []
    rows = sorted((r for g in gathered for r in g), key=lambda r: r["index"])
    write_study_csv(out / "study.csv", rows, list(study.sweep))
    plot_study(out, rows, list(study.sweep))
    for spec in study.plot:
        if spec.kind == "states":
            from dolfinx_leuko.io.state_diagram import plot_states

            plot_states(out / f"plot_{spec.name}.png", rows, spec.x, spec.y[0], _number,
                        spec.logx, spec.logy, title=study.name or path.stem,
                        group=spec.group)
        else:
            plot_spec(out, rows, spec)
    failed = [r for r in rows if r["error"]]
    logger.info(f"study '{study.name or path.stem}': {len(rows)} scene(s), {len(failed)} "
                f"failed, on {ngroups} group(s) of {size} rank(s) -> {out / 'study.csv'}")
    return rows


def _run_one(it: dict, index: int, group: int, out: Path, sub, kinds) -> dict:
    """One scene of a study on the sub-communicator ``sub``: its row (an error is a row)."""
    t0 = time.perf_counter()
    row = {"scene": it["name"], **it["values"], "error": ""}
    try:
        summary = kinds.run(it["scene"], out / it["name"], sub)
        row.update({k: v for k, v in summary.items()
                    if isinstance(v, int | float) and not isinstance(v, bool)
                    or k in TEXT_ENTRIES and isinstance(v, str)})
    except Exception as e:  # a failed scene is a row, not a lost study
        row["error"] = f"{type(e).__name__}: {e}".replace("\n", " ")
        if sub.rank == 0:
            (out / it["name"]).mkdir(parents=True, exist_ok=True)
            (out / it["name"] / "error.txt").write_text(traceback.format_exc())
    row["study_wall_s"] = time.perf_counter() - t0
    row["group"] = group
    row["index"] = index
    return row


def write_study_csv(path: Path, rows: list[dict], keys: list[str]) -> None:
    """One row per scene: the swept values, the scalar summary entries, the error."""
    import csv

    path.parent.mkdir(parents=True, exist_ok=True)
    cols = ["scene", *keys]
    for r in rows:
        cols += [k for k in r if k not in cols and k not in ("error", "index")]
    cols.append("error")
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow(r)


def _number(v) -> float | None:
    if isinstance(v, int | float) and not isinstance(v, bool):
        return float(v)
    if isinstance(v, str):
        from dolfinx_leuko.params import unit_registry

        try:
            return float(unit_registry().Quantity(v).magnitude)
        except Exception:
            return None
    return None


def plot_study(out: Path, rows: list[dict], keys: list[str]) -> None:
    """The main summary entries against the first swept key (one line per other combination)."""
    if not keys or not rows:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    k0 = keys[0]
    wanted = [k for k in PLOTTED if any(k in r for r in rows)]
    if not wanted:
        return
    fig, axes = plt.subplots(1, len(wanted), figsize=(4.5 * len(wanted), 3.8), squeeze=False)
    groups: dict = {}
    for r in rows:
        groups.setdefault(tuple((k, str(r.get(k))) for k in keys[1:]), []).append(r)
    for ax, y in zip(axes[0], wanted):
        for label, rs in groups.items():
            pts = [(_number(r[k0]), r.get(y)) for r in rs if not r["error"] and y in r]
            pts = [(a, b) for a, b in pts if a is not None and b is not None
                   and math.isfinite(b)]
            if pts:
                pts.sort()
                ax.plot(*zip(*pts), "o-", label=", ".join(f"{k}={v}" for k, v in label) or None)
        ax.set_xlabel(k0)
        ax.set_ylabel(y)
        ax.grid(alpha=0.3)
        if len(groups) > 1:
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "study.png", dpi=110)
    plt.close(fig)
    _plot_shapes(out, rows, k0)
    _plot_histories(out, rows, keys)


def plot_spec(out: Path, rows: list[dict], spec: PlotSpec) -> None:
    """``plot_<name>.png``: the figure a ``[[plot]]`` table asks for (failed scenes left out)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(spec.y), figsize=(4.5 * len(spec.y), 3.8), squeeze=False)
    groups: dict = {}
    for r in rows:
        if not r["error"]:
            groups.setdefault(None if spec.group is None else str(r.get(spec.group)),
                              []).append(r)
    for ax, y in zip(axes[0], spec.y):
        for label, rs in groups.items():
            pts = [(_number(r.get(spec.x)), _number(r.get(y))) for r in rs]
            pts = sorted((a, b) for a, b in pts if a is not None and b is not None
                         and math.isfinite(a) and math.isfinite(b))
            if pts:
                ax.plot(*zip(*pts), "o-", label=None if label is None else
                        f"{spec.group.split('.')[-1]} = {label}")
        ax.set_xlabel(spec.x)
        ax.set_ylabel(y)
        ax.set_xscale("log" if spec.logx else "linear")
        ax.set_yscale("log" if spec.logy else "linear")
        ax.grid(alpha=0.3)
        if len(groups) > 1:
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / f"plot_{spec.name}.png", dpi=110)
    plt.close(fig)


def _plot_shapes(out: Path, rows: list[dict], key: str) -> None:
    """The scenes' cell shapes overlaid (like the paper's Fig 4b), where they wrote one."""
    import matplotlib.pyplot as plt
    import numpy as np

    def shape_file(r):
        """The scene's shape: shape.csv, or an adhesion run's shape at t_p."""
        f = out / r["scene"] / "shape.csv"
        if not f.exists():
            at_tp = sorted((out / r["scene"] / "fields").glob("shape_*_tp.csv"))
            f = at_tp[0] if at_tp else f
        return f

    shapes = [(r, shape_file(r)) for r in rows]
    shapes = [(r, f) for r, f in shapes if f.exists() and not r["error"]]
    if not shapes:
        return
    fig, ax = plt.subplots(figsize=(6, 4))
    for r, f in shapes:
        import pandas as pd

        d = pd.read_csv(f, comment="#")
        x, y = np.append(d["x_um"], d["x_um"][0]), np.append(d["y_um"], d["y_um"][0])
        ax.plot(x, y, label=f"{key.split('.')[-1]} = {r[key]}")
    ax.axhline(0, color="0.5")
    ax.set_aspect("equal")
    ax.set_xlabel("x (µm), flow →")
    ax.set_ylabel("y (µm)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "shapes.png", dpi=120)
    plt.close(fig)


def _plot_histories(out: Path, rows: list[dict], keys: list[str]) -> None:
    """Time courses of the scenes that wrote a history.csv (like the paper's Fig 9)."""
    import matplotlib.pyplot as plt
    import pandas as pd

    runs = [(r, out / r["scene"] / "history.csv") for r in rows if not r["error"]]
    runs = [(r, f) for r, f in runs if f.exists()]
    if not runs:
        return
    cols = (("contact_length_um", "L_c, bonded (µm)"),
            ("wall_contact_length_um", "touching the wall (µm)"),
            ("tension_zone_ratio", "δ/L_c"), ("shape_ratio", "H_c/W_c"))
    fig, axes = plt.subplots(1, len(cols), figsize=(4.2 * len(cols), 3.6))
    for r, f in runs:
        d = pd.read_csv(f)
        for ax, (c, _) in zip(axes, cols):
            if c in d:
                ax.plot(d["t_s"], d[c], label=", ".join(
                    f"{k.split('.')[-1]} = {r[k]}" for k in keys
                    if len({str(x.get(k)) for x in rows}) > 1))
        tp = r.get("peeling_time_s")
        for ax in axes:
            if tp is not None and isinstance(tp, float) and math.isfinite(tp):
                ax.axvline(tp, color="0.6", ls=":", lw=0.8)
    for ax, (_, lab) in zip(axes, cols):
        ax.set_xlabel("t (s)")
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "histories.png", dpi=110)
    plt.close(fig)
