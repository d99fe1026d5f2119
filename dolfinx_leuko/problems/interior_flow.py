"""Stokes flow of the cytoplasm inside the cell (docs/model.md §4), driven by the membrane.

The cell interior is meshed by gmsh from the shell's current shape (a closed spline through
its nodes, order-2 cells), the velocity of the membrane is the Dirichlet datum on the whole
boundary, and the traction the cytoplasm exerts on the membrane is read from the residual's
reactions — the nodal forces that the coupling hands to the shell conservatively.

Only the symmetric viscous form 2μ_c ε(u):ε(v) gives the true traction σ n on a moving
boundary (the Laplacian form's reactions are the pseudo-traction μ ∇u n − p n;
``tests/test_interior_flow.py`` shows the difference). Nondimensional: lengths R_c,
viscosity μ_c = 1; Re ~ 1e-8, so ρ = 0 (Stokes). With velocity data on the whole boundary
the pressure is fixed only up to a constant, which MUMPS's null-pivot detection handles; the
data must carry no net flux (the enclosed area is conserved).
"""

from __future__ import annotations

from mpi4py import MPI

import numpy as np

from dolfinx_leuko.geometry.mesher import Meshed, to_dolfinx
from dolfinx_leuko.problems.stationary_flow import StationaryFlow

MEMBRANE = 1


def interior_mesh(points: np.ndarray, size: float, comm: MPI.Comm = MPI.COMM_WORLD,
                  order: int = 2) -> Meshed:
    """The region inside the closed outline ``points`` (counter-clockwise, units of R_c)."""
    pts = np.asarray(points, dtype=float)

    def build(gmsh):
        geo = gmsh.model.geo
        tags = [geo.addPoint(x, y, 0.0, size) for x, y in pts]
        curve = geo.addSpline([*tags, tags[0]])
        surf = geo.addPlaneSurface([geo.addCurveLoop([curve])])
        geo.synchronize()
        gmsh.model.addPhysicalGroup(2, [surf], 1, "cytoplasm")
        gmsh.model.addPhysicalGroup(1, [curve], MEMBRANE, "membrane")
        gmsh.option.setNumber("Mesh.MeshSizeMax", size)
        gmsh.option.setNumber("Mesh.MeshSizeMin", 0.2 * size)

    return to_dolfinx(build, comm, order, {"membrane": MEMBRANE}, key="interior")


class InteriorFlow:
    """Stokes flow in the cell driven by the membrane velocity (symmetric viscous form)."""

    def __init__(self, comm: MPI.Comm, degree: int = 2, viscous: str = "symmetric"):
        self.comm = comm
        self.flow = StationaryFlow(comm, degree=degree, geometry_degree=2, viscous=viscous,
                                   body_tags={"membrane": MEMBRANE}, prefix="interior_",
                                   mumps_icntl={24: 1})  # the pressure constant: null pivot

    def solve(self, meshed: Meshed, velocity) -> dict:
        """Solve with the membrane velocity ``velocity(x) -> (2, n)``.

        Returns the force and torque on the membrane about the origin.
        """
        self.flow.set_mesh(meshed, mu=1.0, rho=0.0, dirichlet={MEMBRANE: velocity})
        res = self.flow.solve(context="interior flow", stokes_only=True)
        f = self.flow.body_force([MEMBRANE], (0.0, 0.0))
        return {"force": (f["fx"], f["fy"]), "torque": f["tz"], "result": res}

    def reactions(self) -> tuple[np.ndarray, np.ndarray]:
        """Nodal forces of the cytoplasm on the membrane: (positions, forces), owned dofs."""
        fl = self.flow
        r = fl.reaction()
        V, _ = fl.W.sub(0).collapse()
        coords = V.tabulate_dof_coordinates()[:, :2]
        wd, vd = fl._bc_dofs[MEMBRANE]
        own = wd < fl.W.dofmap.index_map.size_local
        rl = r.getArray(readonly=True)
        nodes: dict = {}
        for w, v in zip(wd[own], vd[own]):
            node, comp = divmod(int(v), 2)
            nodes.setdefault(node, np.zeros(2))[comp] = -rl[w]
        r.destroy()
        keys = np.array(sorted(nodes), dtype=int)
        if len(keys) == 0:
            return np.zeros((0, 2)), np.zeros((0, 2))
        return coords[keys], np.array([nodes[k] for k in keys])
