"""Blood flow in the channel past the adherent cell (eqs 14-17, Figs 3a, 5, 6).

Nondimensional (:mod:`dolfinx_leuko.scaling`): lengths in R_c, velocity in τ_w R_c / μ,
stress in τ_w, so μ = 1 and ρ = Re. The inlet profile u = (τ_w/μ) y (1 − y/D) (wall shear
stress τ_w) becomes u = y (1 − y/D); no slip on both walls and on the cell; traction-free
outlet. Forces per unit width are multiplied by the ring width w (paper) to give forces on the
cell, in dyn; torques about O, the projection of the cell's centroid on the wall (eq 17).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from mpi4py import MPI

import numpy as np
import ufl
from dolfinx import fem

from dolfinx_leuko.forms import FormTemplate
from dolfinx_leuko.geometry import channel
from dolfinx_leuko.geometry.channel import ChannelSizes
from dolfinx_leuko.geometry.channel_motion import ChannelMotion
from dolfinx_leuko.geometry.shapes import Outline
from dolfinx_leuko.params import Parameters
from dolfinx_leuko.physics import fluid
from dolfinx_leuko.point_values import evaluate_function
from dolfinx_leuko.problems.stationary_flow import FlowResult, StationaryFlow
from dolfinx_leuko.scaling import Scaling, reynolds_number


@dataclass
class DragResult:
    """The exterior flow's answers for one cell shape, in nondimensional and CGS units."""

    fx: float
    fy: float
    tz: float
    fx_surface: float
    fy_surface: float
    tz_surface: float
    pressure_drop_excess: float
    pressure_difference_cell: float
    peak_cell_shear: float
    ndofs: int
    flow: FlowResult
    mesh_seconds: float
    wall_table: dict = field(default_factory=dict)
    cell_table: dict = field(default_factory=dict)

    def cgs(self, p: Parameters) -> dict[str, float]:
        """The summary entries in CGS (forces on the cell of width w; torques about O)."""
        sc = Scaling.from_parameters(p)
        tau, R, w = sc.flow_stress, sc.length, sc.width
        return {
            "drag_force_dyn": sc.flow_force(self.fx),
            "lift_force_dyn": sc.flow_force(self.fy),
            "torque_dyn_cm": sc.flow_torque(self.tz),
            "drag_force_surface_dyn": sc.flow_force(self.fx_surface),
            "torque_surface_dyn_cm": sc.flow_torque(self.tz_surface),
            "drag_per_shear_cm2": self.fx * R * w,
            "torque_per_shear_cm3": self.tz * R**2 * w,
            "pressure_drop_cell_dyn_cm2": self.pressure_drop_excess * tau,
            "pressure_difference_cell_dyn_cm2": self.pressure_difference_cell * tau,
            "peak_cell_shear_ratio": self.peak_cell_shear,
            "ndofs": self.ndofs,
        }


_PRESSURE_FORMS: dict = {}


class ExteriorFlow:
    """Steady Navier–Stokes outside the cell in the channel; one instance serves many shapes.

    Args:
        comm: communicator.
        params: physical parameters (CGS).
        degree: 2 (Taylor–Hood P2/P1) or 3 (P3/P2).
        sizes: mesh sizes in units of R_c.
        h_cut: gap (units of R_c) below which the contact wedges are cut.
        cache: folder of cached .msh files (None: no cache).
    """

    BODY = (channel.CELL, channel.CLOSURE)  # the cell's facets: its outline, the closures

    def __init__(self, comm: MPI.Comm, params: Parameters, degree: int = 2,
                 sizes: ChannelSizes | None = None, h_cut: float = 0.01,
                 cache: Path | None = None):
        self.comm = comm
        self.params = params
        self.sizes = sizes or ChannelSizes()
        self.h_cut = h_cut
        self.cache = cache
        self.height = params.channel_height / params.cell_radius
        self.re = reynolds_number(params)
        self._motion: ChannelMotion | None = None  # moves of the last mesh (solve(move=True))
        self._meshed = None
        self.flow = StationaryFlow(
            comm, degree=degree, geometry_degree=self.sizes.order, viscous="laplacian",
            body_tags={"cell": channel.CELL, "closure": channel.CLOSURE}, prefix="exterior_",
            mumps_icntl={7: 6})  # QAMD: half the time of MUMPS's choice, docs/model.md §2.3
        # mean pressure on inlet and outlet (for the pressure drop), compiled once
        key = ("pressure-ends", id(self.flow.templates))
        if key not in _PRESSURE_FORMS:
            tp = self.flow.templates
            dom = tp.w.ufl_function_space().ufl_domain()
            ds = ufl.Measure("ds", domain=dom)
            pw = ufl.split(tp.w)[1]
            _PRESSURE_FORMS[key] = [FormTemplate(comm, pw * ds(t))
                                    for t in (channel.INLET, channel.OUTLET)]
        self._pressure_templates = _PRESSURE_FORMS[key]

    def inflow(self, x):
        """U = y (1 − y/D): the Poiseuille profile with unit wall shear stress."""
        return np.vstack([x[1] * (1.0 - x[1] / self.height), np.zeros_like(x[0])])

    def solve(self, outline: Outline, context: str = "exterior flow",
              tables: bool = True, move: bool = False) -> DragResult:
        """Mesh the channel around ``outline``, solve, and compute the outputs.

        ``move``: move the last mesh to ``outline`` where it has the same points, each moved
        by at most a quarter of the mesh size at the cell (:mod:`.geometry.channel_motion`),
        instead of meshing anew.
        """
        t0 = time.perf_counter()
        if move and self._motion is not None and self._motion.move(outline.points):
            meshed = self._meshed
            self.flow.moved()
        else:
            meshed = channel.channel_mesh(outline, self.height, self.sizes, self.comm,
                                          self.cache)
            noslip = {channel.WALL: None, channel.TOP: None, channel.CELL: None,
                      channel.CLOSURE: None}
            self.flow.set_mesh(meshed, mu=1.0, rho=self.re,
                               dirichlet={channel.INLET: self.inflow, **noslip})
            self._motion = (ChannelMotion(meshed, outline.points, 0.25 * self.sizes.cell)
                            if move and outline.kind == "spline" else None)
            self._meshed = meshed
        t_mesh = time.perf_counter() - t0
        H = self.height
        res = self.flow.solve(context=context)
        origin = (outline.centroid[0], 0.0)
        f = self.flow.body_force(list(self.BODY), origin)
        # pressure drop: inlet mean minus outlet mean, minus the cell-free Poiseuille drop
        # 2 τ_w L / D (units of τ_w, lengths in R_c)
        ends = [self.comm.allreduce(fem.assemble_scalar(
            t.create([], meshed.mesh, {self.flow.templates.w: self.flow.w}, {},
                     meshed.facet_tags)), op=MPI.SUM) / H for t in self._pressure_templates]
        dp_excess = (ends[0] - ends[1]) - 2.0 * channel.LENGTH / H
        result = DragResult(
            fx=f["fx"], fy=f["fy_surface"], tz=f["tz"], fx_surface=f["fx_surface"],
            fy_surface=f["fy_surface"], tz_surface=f["tz_surface"],
            pressure_drop_excess=dp_excess, pressure_difference_cell=0.0, peak_cell_shear=0.0,
            ndofs=self.flow.ndofs(), flow=res, mesh_seconds=t_mesh)
        if tables:
            self._tables(outline, result)
        return result

    def stress(self) -> fem.Function:
        """σ = −p I + 2 ε(u) of the solved flow (μ = 1, units τ_w).

        Interpolated into discontinuous P(k−1) tensors (exact on straight cells).
        """
        msh = self.flow.mesh
        u, p = ufl.split(self.flow.w)
        k = self.flow.degree - 1
        T = fem.functionspace(msh, ("DG", k, (2, 2)))
        sig = fem.Function(T)
        sig.interpolate(fem.Expression(fluid.cauchy_stress(u, p, 1.0),
                                       T.element.interpolation_points()))
        return sig

    def _tables(self, outline: Outline, result: DragResult) -> None:
        """Stresses along the wall and the cell surface (Fig 5), in units of τ_w."""
        sig = self.stress()
        eps = 1e-7
        # wall, upstream and downstream of the cell: shear σ_xy, pressure −σ_yy
        xc = channel.centre(outline)
        xs = np.concatenate([np.linspace(xc - channel.UPSTREAM, outline.start[0], 300),
                             np.linspace(outline.end[0], xc + channel.DOWNSTREAM, 400)])
        pts = np.column_stack([xs, np.full_like(xs, eps)])
        s = evaluate_function(sig, pts).reshape(-1, 2, 2)
        result.wall_table = {"x": xs, "shear": s[:, 0, 1], "normal": s[:, 1, 1]}
        # cell surface: traction on the cell, split into normal and tangential parts
        xy = outline.sample(600)
        d = np.gradient(xy, axis=0)
        tang = d / np.linalg.norm(d, axis=1)[:, None]
        # the outline runs trailing -> over the top -> leading (clockwise): the normal out of
        # the cell (into the fluid) is the tangent turned to the left... check by the top point
        nrm = np.column_stack([-tang[:, 1], tang[:, 0]])
        top = np.argmax(xy[:, 1])
        if nrm[top, 1] < 0:
            nrm = -nrm
        pts = xy + 1e-6 * nrm
        s = evaluate_function(sig, pts).reshape(-1, 2, 2)
        trac = np.einsum("nij,nj->ni", s, nrm)
        sarc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
        normal = np.einsum("ni,ni->n", trac, nrm)
        shear = np.einsum("ni,ni->n", trac, tang)
        pressure = -0.5 * (s[:, 0, 0] + s[:, 1, 1])
        result.cell_table = {"s": sarc, "x": xy[:, 0], "y": xy[:, 1], "normal": normal,
                             "shear": shear, "pressure": pressure}
        result.peak_cell_shear = float(np.max(np.abs(shear)))
        result.pressure_difference_cell = float(pressure.max() - pressure.min())

    def write_fields(self, path: Path, t: float = 0.0, append: bool = False,
                     after: float | None = None) -> list[Path]:
        """Velocity and pressure in physical units as VTX for ParaView, one file per field.

        ``path`` = ``DIR/NAME.bp``: ``DIR/NAME_velocity.bp`` (µm/s) and
        ``DIR/NAME_pressure.bp`` (dyn/cm², relative to the outlet's), on the channel mesh in
        µm, as the step at time ``t`` (s). ``append``: a new step of the files (the mesh of
        each step is its own: the channel is meshed anew around every shape), else the files
        start anew; ``after``: the steps later than ``after`` dropped first (a resumed run).
        Collective. Returns the two paths.
        """
        from dolfinx_leuko.io.tables import write_vtx_step

        msh = self.flow.mesh
        k = self.flow.degree
        p = self.params
        V = fem.functionspace(msh, ("Lagrange", k, (2,)))
        Q = fem.functionspace(msh, ("Lagrange", k))
        uh = fem.Function(V, name="velocity")
        ph = fem.Function(Q, name="pressure")
        uh.interpolate(self.flow.w.sub(0))
        ph.interpolate(self.flow.w.sub(1))
        path = Path(path)
        stem = path.name[:-3] if path.name.endswith(".bp") else path.name
        length = p.cell_radius * 1e4  # µm per R_c
        out = []
        for f, name, units, scale in (
                (uh, "velocity", "um/s", Scaling.from_parameters(p).velocity * 1e4),
                (ph, "pressure", "dyn/cm^2", p.wall_shear_stress)):
            target = path.with_name(f"{stem}_{name}.bp")
            write_vtx_step(target, f, t, name, units=units, length=length, length_unit="um",
                           value=scale, append=append, after=after)
            out.append(target)
        return out
