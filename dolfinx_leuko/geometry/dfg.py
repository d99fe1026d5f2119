"""The DFG 2D-1 benchmark mesh from ``meshes/dfg_2d1.geo`` (gmsh on rank 0)."""

from __future__ import annotations

from pathlib import Path

from mpi4py import MPI

from dolfinx_leuko.geometry.mesher import Meshed, to_dolfinx

GEO = Path(__file__).resolve().parents[2] / "meshes" / "dfg_2d1.geo"
TAGS = {"inlet": 1, "outlet": 2, "walls": 3, "cylinder": 5}


def dfg_mesh(level: int, comm: MPI.Comm = MPI.COMM_WORLD, order: int = 2) -> Meshed:
    """The DFG 2D-1 channel with the cylinder at mesh ``level`` (sizes halve per level)."""

    def build(gmsh):
        gmsh.onelab.setNumber("Parameters/level", [float(level)])
        gmsh.merge(str(GEO))

    return to_dolfinx(build, comm, order, TAGS, key=f"dfg-{level}")
