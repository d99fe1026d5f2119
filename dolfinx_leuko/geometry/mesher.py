"""The glue to gmsh: build a model on rank 0, mesh it, hand it to DOLFINx, cache .msh files."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from mpi4py import MPI

import dolfinx
import numpy as np
from dolfinx.io import gmshio

# gmsh's input is snapped to this grid (in the model's length unit, R_c): a mesh is not a
# continuous function of the points it is made around, so shapes that differ at round-off
# (one run in serial and on several ranks) would now and then get different meshes, and
# their solutions would part at the discretisation error's level
GRID = 1e-8


def snap(values) -> np.ndarray:
    """Coordinates rounded to the grid :data:`GRID` (the input of a mesher)."""
    return np.round(np.asarray(values, dtype=float) / GRID) * GRID


@dataclass
class Meshed:
    """A DOLFINx mesh with its cell and facet tags and the names of the facet tags."""

    mesh: dolfinx.mesh.Mesh
    cell_tags: dolfinx.mesh.MeshTags
    facet_tags: dolfinx.mesh.MeshTags
    tags: dict[str, int]
    seconds: float = 0.0
    from_cache: bool = False
    info: dict = field(default_factory=dict)


def to_dolfinx(build: Callable, comm: MPI.Comm, order: int, tags: dict[str, int],
               cache: Path | None = None, key: str = "") -> Meshed:
    """Run ``build(gmsh)`` on rank 0 (it fills the model), mesh at ``order``, distribute.

    gmsh is initialised and finalised here, on rank 0 only. With ``cache`` the .msh file
    ``cache/key.msh`` is read instead when it exists and written when it does not.
    """
    import gmsh

    t0 = time.perf_counter()
    path = Path(cache) / f"{key}.msh" if cache is not None and key else None
    hit = False
    error = None
    if comm.rank == 0:
        # interruptible=False: gmsh would reset SIGINT to its default (see interrupt.py)
        gmsh.initialize(["-noenv"], readConfigFiles=False, interruptible=False)
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("General.NumThreads", 1)
        try:
            if path is not None and path.exists():
                gmsh.open(str(path))
                hit = True
            else:
                gmsh.model.add(key or "model")
                build(gmsh)
                gmsh.model.mesh.generate(2)
                if order > 1:
                    gmsh.model.mesh.setOrder(order)
                if path is not None:
                    path.parent.mkdir(parents=True, exist_ok=True)
                    tmp = path.with_suffix(f".tmp{os.getpid()}.msh")
                    gmsh.write(str(tmp))
                    tmp.replace(path)
        except Exception as e:  # raised on every rank below, so that none waits forever
            gmsh.finalize()
            error = e
    error = comm.bcast(error, root=0)
    if error is not None:
        raise error
    try:
        msh, ct, ft = gmshio.model_to_mesh(gmsh.model, comm, 0, gdim=2)
    finally:
        if comm.rank == 0:
            gmsh.finalize()
    msh.topology.create_connectivity(1, 2)
    hit = comm.bcast(hit, root=0)
    return Meshed(msh, ct, ft, dict(tags), time.perf_counter() - t0, hit)
