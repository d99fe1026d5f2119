"""Summary JSON and CSV tables, written by rank 0 of the communicator."""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np

import dolfinx_leuko


def provenance() -> dict:
    """Code version and git commit (for traceability of every number)."""
    repo = Path(__file__).resolve().parents[2]
    try:
        commit = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"],
                                capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = bool(subprocess.run(["git", "-C", str(repo), "status", "--porcelain",
                                     "--untracked-files=no"], capture_output=True, text=True,
                                    timeout=10).stdout.strip())
    except (OSError, subprocess.SubprocessError):
        commit, dirty = "", False
    return {"version": dolfinx_leuko.__version__, "commit": commit, "dirty": dirty}


def _clean(v):
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_clean(x) for x in v]
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def write_json(path: Path, data: dict, comm) -> None:
    """Write ``data`` as JSON (rank 0), creating the folder."""
    if comm.rank == 0:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(_clean(data), indent=2) + "\n")


def write_csv(path: Path, columns: dict[str, np.ndarray], comm, header: str = "") -> None:
    """Write equal-length columns as CSV (rank 0); ``header`` lines are prefixed with '#'."""
    if comm.rank != 0:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(columns)
    data = np.column_stack([np.asarray(columns[k], dtype=float) for k in names])
    comments = "".join(f"# {line}\n" for line in header.splitlines() if line)
    with path.open("w") as f:
        f.write(comments + ",".join(names) + "\n")
        np.savetxt(f, data, delimiter=",", fmt="%.10g")


def write_resolved(out: Path, scene, tables: dict, comm) -> None:
    """The scene as resolved (defaults filled in, parameters in CGS) as ``scene.toml``."""
    from dolfinx_leuko.scene import to_toml

    data = scene.model_dump()
    data.update({k: {kk: vv for kk, vv in v.items() if vv is not None}
                 for k, v in tables.items()})
    data["parameters"] = dict(scene.physical().values)
    if comm.rank == 0:
        out.mkdir(parents=True, exist_ok=True)
        (out / "scene.toml").write_text(
            "# the scene as resolved by dolfinx_leuko (defaults filled in; CGS units)\n"
            + to_toml(data))
