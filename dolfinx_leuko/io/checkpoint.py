"""Checkpoints that any number of ranks can resume: one file, keyed by position.

A run's state is a few scalars, the interior mesh and coupling data (held by rank 0) and the
shell's functions on the ring mesh, which MPI distributes. Each function is written as global
arrays from rank 0 — for every degree of freedom its *key* and its values — and read back on
any partition by matching keys:

- continuous spaces (P2): the key is the dof's point on the reference ring (unique there);
- discontinuous spaces (DG): the point and the midpoint node of its cell (a vertex is shared
  by two cells; the cell tells their dofs apart);
- real spaces (one global dof): no key, the values only.

The ring mesh of a scene is built from the same input on every rank count, so the keys are
the same to round-off; they are matched after rounding to 1e-9 (ring radius 1; the ring's
nodes are further apart than 1e-6) and a key that finds no match is an error.

``checkpoint/state.npz`` is written atomically by rank 0; ``checkpoint/info.json`` records
the time, the step and the ranks that wrote it (for information: any count may resume).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

FORMAT = 2  # 1: one .npz per rank (same rank count only)
DIGITS = 9


def _is_real(V) -> bool:
    return V.dofmap.index_map.size_global == 1


def _keys(V) -> np.ndarray:
    """(local dofs, 4): the key of every local dof (owned, then ghosts)."""
    msh = V.mesh
    X = V.tabulate_dof_coordinates()[:, :2]
    cells = V.dofmap.list
    mid = msh.geometry.x[msh.geometry.dofmap[:, -1], :2]  # the P2 cell's midpoint node
    keys = np.repeat(X, 2, axis=1)
    if V.ufl_element().discontinuous:
        keys[cells.ravel(), :2] = np.repeat(mid, cells.shape[1], axis=0)
    return np.round(keys, DIGITS)


def gather_function(f, comm) -> tuple[np.ndarray, np.ndarray] | None:
    """(keys, values) of ``f``'s owned dofs on every rank, gathered on rank 0 (else None)."""
    V = f.function_space
    bs = V.dofmap.index_map_bs
    vals = f.x.array.reshape(-1, bs)
    if _is_real(V):
        return (np.zeros((0, 4)), vals[:1].copy()) if comm.rank == 0 else None
    n = V.dofmap.index_map.size_local
    parts = comm.gather((_keys(V)[:n], vals[:n].copy()), root=0)
    if comm.rank != 0:
        return None
    return (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]))


def scatter_function(f, keys: np.ndarray, values: np.ndarray, name: str) -> None:
    """Set every local dof of ``f`` (owned and ghosts) from gathered ``keys``, ``values``."""
    V = f.function_space
    bs = V.dofmap.index_map_bs
    out = f.x.array.reshape(-1, bs)
    values = np.asarray(values).reshape(-1, bs)
    if _is_real(V):
        out[:] = values[0]
        return
    index = {tuple(k): i for i, k in enumerate(np.asarray(keys))}
    mine = _keys(V)
    try:
        rows = np.fromiter((index[tuple(k)] for k in mine), dtype=np.int64, count=len(mine))
    except KeyError as e:
        raise ValueError(f"the checkpoint's '{name}' does not fit this scene's ring mesh "
                         f"(no dof at {e.args[0]}): was it written by another scene?") from None
    out[:] = values[rows]


def write(folder: Path, comm, scalars: dict, functions: dict) -> None:
    """``folder/state.npz`` (atomic) and ``folder/info.json``: the scalars and arrays of
    ``scalars`` (rank 0's) and every function of ``functions`` (all ranks call).
    """
    folder = Path(folder)
    gathered = {k: gather_function(f, comm) for k, f in functions.items()}
    if comm.rank == 0:
        folder.mkdir(parents=True, exist_ok=True)
        data = {k: (np.array(np.nan) if v is None else np.asarray(v))
                for k, v in scalars.items()}
        for k, (keys, vals) in gathered.items():
            data[f"fn_keys:{k}"], data[f"fn_values:{k}"] = keys, vals
        tmp = folder / ".state.tmp.npz"
        np.savez(tmp, **data)
        os.replace(tmp, folder / "state.npz")
        for old in folder.glob("rank*.npz"):  # an earlier format's files
            old.unlink()
        (folder / "info.json").write_text(json.dumps(
            {"format": FORMAT, "ranks": comm.size, "t_s": float(scalars.get("t", np.nan)),
             "step": int(scalars.get("step", -1)),
             "written": time.strftime("%Y-%m-%d %H:%M:%S")}, indent=2))
    comm.barrier()


def read(folder: Path) -> tuple[dict, dict]:
    """(scalars and arrays, {function name: (keys, values)}) of ``folder/state.npz``."""
    with np.load(Path(folder) / "state.npz", allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    scalars, functions = {}, {}
    for k, v in data.items():
        if k.startswith("fn_keys:"):
            name = k.split(":", 1)[1]
            functions[name] = (v, data[f"fn_values:{name}"])
        elif not k.startswith("fn_values:"):
            val = v.item() if v.ndim == 0 else v
            scalars[k] = None if isinstance(val, float) and np.isnan(val) else val
    return scalars, functions
