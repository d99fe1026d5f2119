"""Dof values of all ranks in the reference coordinate σ of the ring: gathered, sorted, merged.

A field on the S-mesh is distributed over the ranks; profiles along the ring need it whole and
ordered by σ. At a cell end a discontinuous (DG) field has two dofs at one material point;
``merge`` keeps one row per point (σ to 1e-12).
"""

from __future__ import annotations

import numpy as np

KEY_DECIMALS = 12  # σ rounded to this many decimals names a material point


def gather_by_sigma(comm, sigma: np.ndarray, *columns: np.ndarray, root: int | None = None,
                    merge: str | None = None, by: int = 0) -> tuple[np.ndarray, ...]:
    """(σ, *columns) of the dofs given by every rank, sorted by σ (stable: rank order on ties).

    Each rank passes its owned dofs only. ``root``: None gives the result on every rank, a
    rank number on that rank only (the others get empty arrays of the same trailing shapes).
    ``merge``: None keeps every dof; ``"max"`` one row per material point, the one whose column
    ``by`` is largest (the first in σ order on a tie: at a cell end the bonded side of N_b);
    ``"mean"`` the mean of each column over the point. Merged rows carry the rounded σ.
    """
    local = (np.asarray(sigma), *(np.asarray(c) for c in columns))
    if root is None:
        parts = comm.allgather(local)
    else:
        parts = comm.gather(local, root=root)
        if comm.rank != root:
            return tuple(np.zeros((0, *c.shape[1:]), dtype=c.dtype) for c in local)
    cols = [np.concatenate([p[k] for p in parts]) for k in range(len(local))]
    order = np.argsort(cols[0], kind="stable")
    cols = [c[order] for c in cols]
    if merge is None or not len(cols[0]):
        return tuple(cols)
    key = np.round(cols[0], KEY_DECIMALS)
    first = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    if merge == "max":
        group = np.cumsum(np.r_[True, key[1:] != key[:-1]])
        ranked = np.lexsort((np.arange(len(key)), -cols[1 + by], group))
        pick = ranked[first]
        return (key[first], *(c[pick] for c in cols[1:]))
    if merge == "mean":
        count = np.diff(np.r_[first, len(key)])
        return (key[first], *(np.add.reduceat(c, first, axis=0)
                              / count.reshape(-1, *([1] * (c.ndim - 1))) for c in cols[1:]))
    raise ValueError(f"merge = {merge!r} is not one of None, 'max', 'mean'")
