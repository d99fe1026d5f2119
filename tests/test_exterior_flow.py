"""Exterior flow: exact Poiseuille outlet, Couette torque, DFG 2D-1, the cell's drag."""

import math

from mpi4py import MPI

import dolfinx
import numpy as np
import pytest
import ufl
from dolfinx import fem

from dolfinx_leuko.geometry import shapes
from dolfinx_leuko.geometry.channel import CELL, CLOSURE, INLET, TOP, WALL, ChannelSizes
from dolfinx_leuko.geometry.dfg import TAGS, dfg_mesh
from dolfinx_leuko.geometry.mesher import Meshed, to_dolfinx
from dolfinx_leuko.params import make_parameters
from dolfinx_leuko.problems import stationary_flow
from dolfinx_leuko.problems.exterior_flow import ExteriorFlow
from dolfinx_leuko.problems.stationary_flow import StationaryFlow

CD_REF = 5.57953523384


def rectangle(comm, L=4.0, H=1.0, n=8):
    msh = dolfinx.mesh.create_rectangle(comm, [[0, 0], [L, H]], [4 * n, n],
                                        dolfinx.mesh.CellType.triangle)
    fdim = 1
    msh.topology.create_connectivity(fdim, 2)
    marks = [(1, lambda x: np.isclose(x[0], 0)), (2, lambda x: np.isclose(x[0], L)),
             (3, lambda x: np.isclose(x[1], 0) | np.isclose(x[1], H))]
    facets, values = [], []
    for tag, f in marks:
        e = dolfinx.mesh.locate_entities_boundary(msh, fdim, f)
        facets.append(e)
        values.append(np.full_like(e, tag))
    facets, values = np.concatenate(facets), np.concatenate(values)
    order = np.argsort(facets)
    ft = dolfinx.mesh.meshtags(msh, fdim, facets[order], values[order])
    return Meshed(msh, None, ft, {"inlet": 1, "outlet": 2, "walls": 3})


@pytest.mark.parallel
@pytest.mark.parametrize("viscous", ["laplacian", "symmetric"])
def test_poiseuille_do_nothing_outlet(viscous):
    """The do-nothing outlet is exact for Poiseuille flow with the Laplacian form only."""
    comm = MPI.COMM_WORLD
    m = rectangle(comm)
    flow = StationaryFlow(comm, geometry_degree=1, viscous=viscous, prefix=f"pois_{viscous}_")
    exact = lambda x: np.vstack([x[1] * (1 - x[1]), 0 * x[0]])  # noqa: E731
    flow.set_mesh(m, mu=1.0, rho=1.0, dirichlet={1: exact, 3: None})
    assert flow.nullspace is None  # the open outlet fixes the pressure
    res = flow.solve()
    assert res.newton.history[-1] < 1e-11
    u = flow.w.sub(0).collapse()
    ue = fem.Function(u.function_space)
    ue.interpolate(exact)
    err = math.sqrt(comm.allreduce(fem.assemble_scalar(fem.form(
        ufl.inner(u - ue, u - ue) * ufl.dx)), op=MPI.SUM))
    if viscous == "laplacian":
        assert err < 1e-11
    else:
        assert err > 1e-3  # the symmetric form's natural outlet condition is not do-nothing
    flow.destroy()


def annulus(comm, r1=1.0, r2=2.0, h=0.1):
    def build(gmsh):
        geo = gmsh.model.geo
        c = geo.addPoint(0, 0, 0)
        loops = []
        for r in (r2, r1):
            p = [geo.addPoint(r * math.cos(a), r * math.sin(a), 0, h)
                 for a in (0, math.pi / 2, math.pi, 3 * math.pi / 2)]
            arcs = [geo.addCircleArc(p[i], c, p[(i + 1) % 4]) for i in range(4)]
            loops.append((geo.addCurveLoop(arcs), arcs))
        s = geo.addPlaneSurface([loops[0][0], loops[1][0]])
        geo.synchronize()
        gmsh.model.addPhysicalGroup(2, [s], 1)
        gmsh.model.addPhysicalGroup(1, loops[0][1], 1)  # outer
        gmsh.model.addPhysicalGroup(1, loops[1][1], 2)  # inner
        gmsh.option.setNumber("Mesh.MeshSizeMax", h)
    return to_dolfinx(build, comm, 2, {"outer": 1, "inner": 2}, key="annulus")


@pytest.mark.parallel
def test_couette_torque_needs_the_symmetric_form():
    """Rotating inner cylinder: T = 4π μ ω r1² r2² / (r2² − r1²) (= 16.755 for 1, 2).

    Where the boundary moves, only the symmetric form gives the true traction; the
    Laplacian form's torque is wrong (10.47 instead of 16.76, checked with an independent FE code).
    """
    comm = MPI.COMM_WORLD
    m = annulus(comm)
    exact = 4 * math.pi * 1.0 * 1.0 * 4.0 / (4.0 - 1.0)
    torques = {}
    for viscous in ("symmetric", "laplacian"):
        flow = StationaryFlow(comm, viscous=viscous, body_tags={"inner": 2},
                              prefix=f"couette_{viscous}_")
        spin = lambda x: np.vstack([-x[1], x[0]])  # noqa: E731  ω = 1
        flow.set_mesh(m, mu=1.0, rho=0.0, dirichlet={2: spin, 1: None})
        flow.solve(stokes_only=True)
        f = flow.body_force([2], (0.0, 0.0))
        # the fluid resists the rotation: torque on the cylinder is -T
        torques[viscous] = -f["tz"]
        assert abs(f["fx"]) < 1e-4 and abs(f["fy"]) < 1e-4
        flow.destroy()
    assert torques["symmetric"] == pytest.approx(exact, rel=1e-4)
    assert abs(torques["laplacian"] - exact) > 0.3 * exact


@pytest.mark.parallel
def test_translating_cylinder_force_with_the_symmetric_form():
    """Inner cylinder a = 1 moving at U inside a fixed one b = 2 (Stokes):
    F = 4π μ U / (ln(b/a) − (b² − a²)/(b² + a²)) opposes the motion."""
    comm = MPI.COMM_WORLD
    m = annulus(comm, h=0.05)
    a, b = 1.0, 2.0
    exact = 4 * math.pi / (math.log(b / a) - (b * b - a * a) / (b * b + a * a))
    flow = StationaryFlow(comm, viscous="symmetric", body_tags={"inner": 2},
                          prefix="translate_")
    move = lambda x: np.vstack([np.ones_like(x[0]), 0 * x[0]])  # noqa: E731
    flow.set_mesh(m, mu=1.0, rho=0.0, dirichlet={2: move, 1: None})
    # enclosed: the pressure is fixed only to a constant, the Stokes matrix singular
    assert flow.nullspace is not None
    flow.solve(stokes_only=True)
    # the solve removed the constant: the pressure dofs sum to zero (a singular factor alone
    # leaves an arbitrary constant, and GMRES on it stalled in some runs on 2 ranks)
    p = flow.w.sub(1).collapse().x
    n_own = p.index_map.size_local
    total = comm.allreduce(p.array[:n_own].sum(), op=MPI.SUM)
    largest = comm.allreduce(np.abs(p.array[:n_own]).max(initial=0.0), op=MPI.MAX)
    assert abs(total) < 1e-10 * largest * p.index_map.size_global
    f = flow.body_force([2], (0.0, 0.0))
    flow.destroy()
    assert -f["fx"] == pytest.approx(exact, rel=1e-4)
    assert abs(f["fy"]) < 1e-6 * exact and abs(f["tz"]) < 1e-6 * exact


def dfg_drag(level, degree, comm):
    m = dfg_mesh(level, comm)
    flow = StationaryFlow(comm, degree=degree, body_tags={"cylinder": 5}, newton_pc="jacobian",
                          prefix=f"tdfg{degree}_")
    inflow = lambda x: np.vstack([1.2 * x[1] * (0.41 - x[1]) / 0.41**2, 0 * x[0]])  # noqa
    flow.set_mesh(m, mu=1e-3, rho=1.0, dirichlet={TAGS["inlet"]: inflow, TAGS["walls"]: None,
                                                  TAGS["cylinder"]: None})
    res = flow.solve()
    f = flow.body_force([5], (0.2, 0.2))
    flow.destroy()
    return 2 * f["fx"] / (0.04 * 0.1), res


def test_stokes_factor_chord_iteration_and_its_fallback():
    """With ``newton_pc = "stokes"`` the chord iteration w ← w − S⁻¹F(w) solves the cell's
    flow (Re ≈ 0.006) contracting by about Re an iteration, to the answer of Newton with every
    Jacobian factorised (1e-10); at DFG 2D-1's Re = 20 its first step raises the residual, is
    undone, and Newton goes on from the Stokes guess: the same c_D as the factorised Newton,
    to 1e-10."""
    comm = MPI.COMM_WORLD
    res, flow = cap_flow(comm, level=0)
    h = np.array(res.flow.newton.history)
    assert res.flow.newton.iterations == len(h) - 1 <= 8
    rate = h[1:-1] / h[:-2]
    assert (rate < 20 * flow.re).all() and (rate > 0.05 * flow.re).all()
    m = flow._meshed
    exact = StationaryFlow(comm, degree=2, viscous="laplacian", newton_pc="jacobian",
                           body_tags={"cell": CELL, "closure": CLOSURE}, prefix="tchord_")
    exact.set_mesh(m, mu=1.0, rho=flow.re, dirichlet={
        INLET: flow.inflow, WALL: None, TOP: None, CELL: None, CLOSURE: None})
    exact.solve()
    fx = exact.body_force([CELL, CLOSURE], (0.0, 0.0))["fx"]  # the force: any origin
    exact.destroy()
    assert fx == pytest.approx(res.fx, rel=1e-10)

    m = dfg_mesh(0, comm)
    inflow = lambda x: np.vstack([1.2 * x[1] * (0.41 - x[1]) / 0.41**2, 0 * x[0]])  # noqa
    cd = {}
    for pc in ("stokes", "jacobian"):
        f = StationaryFlow(comm, degree=2, body_tags={"cylinder": 5}, newton_pc=pc,
                           prefix=f"tfall{pc}_")
        f.set_mesh(m, mu=1e-3, rho=1.0, dirichlet={TAGS["inlet"]: inflow, TAGS["walls"]: None,
                                                   TAGS["cylinder"]: None})
        r = f.solve()
        cd[pc] = f.body_force([5], (0.2, 0.2))["fx"]
        f.destroy()
        if pc == "stokes":  # the chord's step undone, then Newton from the Stokes guess
            assert r.newton.linear_iterations[0] > 1  # a GMRES solve: Newton's first step
            assert r.newton.history[-1] <= 1e-10 * r.newton.history[0] + 1e-13
    assert cd["stokes"] == pytest.approx(cd["jacobian"], rel=1e-10)


def test_dfg_drag_converges():
    """c_D of DFG 2D-1 converges to the reference with P2/P1 (rate > 2 per halving)."""
    comm = MPI.COMM_WORLD
    errs = []
    for lev in (0, 1, 2):
        cd, res = dfg_drag(lev, 2, comm)
        errs.append(abs(cd - CD_REF))
        # Newton converges quadratically: each residual below the square of the previous
        # one (in units of the first), until round-off
        h = np.array(res.newton.history) / res.newton.history[0]
        assert all(b < max(10 * a * a, 1e-11) for a, b in zip(h[1:-1], h[2:]))
    assert errs[2] < 1e-4
    assert errs[0] / errs[1] > 4 and errs[1] / errs[2] > 4
    cd3, _ = dfg_drag(1, 3, comm)
    assert abs(cd3 - CD_REF) < 3e-5


@pytest.mark.parallel
def test_dfg_serial_equals_parallel():
    """The same c_D on all ranks as on one (to solver tolerance)."""
    if MPI.COMM_WORLD.size == 1:
        pytest.skip("needs 2 ranks")
    cd_par, _ = dfg_drag(1, 2, MPI.COMM_WORLD)
    cd_ser, _ = dfg_drag(1, 2, MPI.COMM_SELF)
    assert cd_par == pytest.approx(cd_ser, rel=1e-9)


def cap_flow(comm, level=1, h_cut_um=0.04, lc_um=2.0):
    p = make_parameters()
    R = p.cell_radius * 1e4
    sizes = ChannelSizes(wedge=h_cut_um / R).refined(2.0**level)
    flow = ExteriorFlow(comm, p, sizes=sizes, h_cut=h_cut_um / R)
    res = flow.solve(shapes.cap(lc_um / R, h_cut_um / R), tables=False)
    flow.flow.destroy()
    return res, flow


def test_cap_drag_converged_and_insensitive_to_the_wedge_cut():
    """F_s on the Table 1 cap (L_c = 2 µm, D = 30 µm): volume vs surface method, mesh
    convergence, insensitivity to h_cut, and an independent prototype's value
    F_s/(τ_w w) = 64.8909 µm = 16.2227 in units of R_c."""
    comm = MPI.COMM_WORLD
    r1, _ = cap_flow(comm, level=1)
    r2, _ = cap_flow(comm, level=2)
    assert abs(r2.fx - r1.fx) < 1e-4 * r2.fx
    assert abs(r2.fx - r2.fx_surface) < 2e-5 * r2.fx
    assert abs(r2.tz - r2.tz_surface) < 1e-4 * abs(r2.tz)
    r_cut, _ = cap_flow(comm, level=2, h_cut_um=0.02)
    assert abs(r_cut.fx - r2.fx) < 1e-4 * r2.fx
    assert r2.fx == pytest.approx(64.8909 / 4.0, rel=1e-4)
    # the excess pressure drop is positive and of the paper's size (5-16 dyn/cm² at τ_w 3-9)
    assert 1.0 < r2.pressure_drop_excess < 3.0


def test_forms_compiled_once_across_meshes():
    """A second shape reuses the compiled forms (no JIT) and gives a different drag."""
    comm = MPI.COMM_WORLD
    before = len(stationary_flow._CACHE)
    r1, f1 = cap_flow(comm, level=0, lc_um=2.0)
    mid = len(stationary_flow._CACHE)
    r2, f2 = cap_flow(comm, level=0, lc_um=3.0)
    assert len(stationary_flow._CACHE) == mid <= before + 1
    assert f2.flow.compile_seconds < 0.01
    assert r2.fx < r1.fx  # a flatter cap obstructs less


@pytest.mark.parallel
def test_cap_drag_serial_equals_parallel():
    if MPI.COMM_WORLD.size == 1:
        pytest.skip("needs 2 ranks")
    rp, _ = cap_flow(MPI.COMM_WORLD, level=0)
    rs, _ = cap_flow(MPI.COMM_SELF, level=0)
    assert rp.fx == pytest.approx(rs.fx, rel=1e-9)
    assert rp.tz == pytest.approx(rs.tz, rel=1e-9)


def test_goldman_sphere_exceeds_the_ring():
    """Fig 6: the Goldman sphere's drag is larger than the 2D ring's (× w) for Table 1."""
    from dolfinx_leuko.runners.drag import goldman

    p = make_parameters()
    r, _ = cap_flow(MPI.COMM_WORLD, level=0)
    g = goldman(p)
    assert g["goldman_drag_force_dyn"] == pytest.approx(
        1.7005 * 6 * math.pi * (4e-4) ** 2 * 6.0, rel=1e-12)
    assert r.cgs(p)["drag_force_dyn"] < g["goldman_drag_force_dyn"]


def test_cell_and_closure_tags_are_present():
    comm = MPI.COMM_WORLD
    from dolfinx_leuko.geometry.channel import channel_mesh

    m = channel_mesh(shapes.cap(0.5, 0.01), 7.5, ChannelSizes(), comm)
    tags = set(comm.allreduce(set(np.unique(m.facet_tags.values).tolist()), op=MPI.BOR))
    assert {CELL, CLOSURE} <= tags
    # the cell boundary length equals the exact arc length of the cut circle (curved cells)
    ds = ufl.Measure("ds", domain=m.mesh, subdomain_data=m.facet_tags)
    length = comm.allreduce(fem.assemble_scalar(fem.form(1.0 * ds(CELL))), op=MPI.SUM)
    o = shapes.cap(0.5, 0.01)
    ts, te = o.angles()
    assert length == pytest.approx(ts - te, rel=1e-6)


def test_drag_linear_in_shear_and_scales_with_size():
    """Re << 1: F_s/τ_w the same at τ_w = 3 and 9 (to 1e-4); doubling R_c and D at fixed
    ring width doubles F_s (the nondimensional problem is the same)."""
    comm = MPI.COMM_WORLD
    p = make_parameters()
    out = {}
    for name, q in {"3": p.replace(wall_shear_stress=3.0), "9": p.replace(wall_shear_stress=9.0),
                    "big": p.replace(wall_shear_stress=3.0, cell_radius=8e-4,
                                     channel_height=60e-4)}.items():
        flow = ExteriorFlow(comm, q, sizes=ChannelSizes(wedge=0.01))
        r = flow.solve(shapes.cap(0.5, 0.01), tables=False)
        out[name] = r.cgs(q)["drag_force_dyn"]
        flow.flow.destroy()
    assert out["9"] / 9.0 == pytest.approx(out["3"] / 3.0, rel=1e-4)
    # doubling R_c at fixed τ_w doubles the Reynolds number by 4: still a Stokes flow
    assert out["big"] == pytest.approx(2.0 * out["3"], rel=1e-4)


@pytest.mark.parallel
def test_free_circle_on_the_axis_feels_no_lift_and_no_torque():
    """A circle centred on the channel axis: by symmetry no lift and no torque about its
    centre; the drag is positive."""
    comm = MPI.COMM_WORLD
    p = make_parameters()
    flow = ExteriorFlow(comm, p, sizes=ChannelSizes())
    H = p.channel_height / p.cell_radius
    o = shapes.circle(0.01, center_height=H / 2)
    assert o.closed
    r = flow.solve(o, tables=False)
    f = flow.flow.body_force([CELL], (0.0, H / 2))
    flow.flow.destroy()
    assert r.fx > 0
    # zero up to the asymmetry of the unstructured mesh (1e-5 of the drag at this size)
    assert abs(f["fy"]) < 1e-4 * r.fx
    assert abs(f["tz"]) < 1e-4 * r.fx


def test_points_shape_reproduces_the_cap():
    """The cap given as a CSV of points (spline) has the drag of the exact cap (to 1e-4)."""
    comm = MPI.COMM_WORLD
    p = make_parameters()
    cy = shapes.cap(0.5, 1e-6).center[1]
    t_right = math.atan2(-cy, 0.25)
    t = np.linspace(t_right, math.pi - t_right, 721)  # from the right foot over the top
    xy = np.column_stack([np.cos(t), cy + np.sin(t)])
    xy = np.vstack([xy, [[0.0, 0.0]]])  # back along the flat contact
    o_pts = shapes.from_points(xy, 0.01)
    o_cap = shapes.cap(0.5, 0.01)
    assert o_pts.area == pytest.approx(o_cap.area, rel=1e-4)
    res = {}
    for name, o in (("pts", o_pts), ("cap", o_cap)):
        flow = ExteriorFlow(comm, p, sizes=ChannelSizes(wedge=0.01))
        res[name] = flow.solve(o, tables=False).fx
        flow.flow.destroy()
    assert res["pts"] == pytest.approx(res["cap"], rel=2e-4)


@pytest.mark.parallel
def test_outlines_apart_by_round_off_get_the_same_mesh():
    """The outline of a shell shape differs at round-off between a run in serial and on
    several ranks; gmsh's mesh is not a continuous function of its input, so the mesher sees
    the outline snapped to a 1e-8 R_c grid, within half of it of the outline: the same mesh,
    bit for bit, for points apart by 1e-15."""
    from dolfinx_leuko.geometry.channel import channel_mesh, snapped
    from dolfinx_leuko.geometry.mesher import GRID

    comm = MPI.COMM_WORLD
    cy = shapes.cap(0.5, 1e-6).center[1]
    t_right = math.atan2(-cy, 0.25)
    t = np.linspace(t_right, math.pi - t_right, 301)
    xy = np.vstack([np.column_stack([np.cos(t), cy + np.sin(t)]), [[0.0, 0.0]]])
    rng = np.random.default_rng(7)
    outlines = [shapes.from_points(xy, 0.01),
                shapes.from_points(xy * (1.0 + 1e-15 * rng.standard_normal(xy.shape)), 0.01)]
    assert 0 < np.abs(outlines[0].points - outlines[1].points).max() < 1e-14
    snap = snapped(outlines[0])
    assert np.abs(snap.points - outlines[0].points).max() <= 0.5 * GRID
    assert np.array_equal(snap.points, snapped(outlines[1]).points)

    def nodes(o):
        """The mesh's nodes in gmsh's numbering (on any partition)."""
        g = channel_mesh(o, 7.5, ChannelSizes(), comm).mesh.geometry
        n = g.index_map().size_local
        idx = np.concatenate(comm.allgather(np.asarray(g.input_global_indices[:n])))
        x = np.concatenate(comm.allgather(g.x[:n, :2].copy()))
        return x[np.argsort(idx)]

    x = [nodes(o) for o in outlines]
    assert np.array_equal(x[0], x[1])


@pytest.mark.parametrize("sets,words", [
    (["shape.type=\"circle\"", "shape.center_height=\"3 um\""],
     ["shape.center_height", "cross the wall"]),
    (["shape.contact_length=\"9 um\""], ["shape.contact_length", "outside the validated range"]),
    (["shape.type=\"circle\"", "shape.center_height=\"27 um\""], ["does not fit in the channel"]),
    (["shape.type=\"ellipse\""], ["shape.aspect"]),
    (["shape.type=\"ellipse\"", "shape.aspect=0.01"], ["shape.aspect", "[0.05, 2]"]),
    (["mesh.h_cut=\"2 um\""], ["mesh.h_cut"]),
])
def test_bad_shapes_stop_with_one_line(sets, words, tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    drag = Path(__file__).resolve().parent.parent / "scenes" / "drag.toml"
    args = [sys.executable, "-m", "dolfinx_leuko", "run", str(drag), "--out", str(tmp_path)]
    for s in sets:
        args += ["--set", s]
    r = subprocess.run(args, capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    err = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(err) == 1 and err[0].startswith("leuko: error:"), r.stderr
    for w in words:
        assert w in err[0]


def test_self_intersecting_points_are_refused():
    xy = np.array([[0, 0], [2, 2], [2, 0], [0, 2], [0.5, 3], [1, 3.5], [1.5, 3], [1, 1.5]],
                  dtype=float)
    with pytest.raises(shapes.ShapeError, match="intersects itself"):
        shapes.from_points(xy, 0.01)
    with pytest.raises(shapes.ShapeError, match="crosses the wall"):
        shapes.from_points(xy - [0, 1], 0.01)


def _leaning_cell(shift: float) -> shapes.Outline:
    """An asymmetric cell leaning downstream (points shape), translated by ``shift`` R_c."""
    t = np.linspace(0.0, 2.0 * math.pi, 721)[:-1]
    r = 1.0 + 0.12 * np.cos(t - 0.6) + 0.05 * np.sin(2.0 * t)
    xy = np.column_stack([r * np.cos(t), 0.93 + r * np.sin(t)])
    xy = xy[xy[:, 1] >= 0.0]
    xy = xy[np.argsort(np.arctan2(xy[:, 1] - 0.93, xy[:, 0]))]
    return shapes.from_points(xy + [shift, 0.0], 0.01)


def _mesh_quality(msh) -> tuple[float, float, int]:
    """(worst, mean, count) of 4√3 A/(ℓ₁² + ℓ₂² + ℓ₃²) over the straight-sided cells."""
    from dolfinx_leuko.problems.interior_operator import triangle_quality

    n = msh.topology.index_map(2).size_local
    q = triangle_quality(msh.geometry.x[:, :2], msh.geometry.dofmap[:n, :3])
    comm = msh.comm
    return (comm.allreduce(q.min(), op=MPI.MIN), comm.allreduce(q.sum(), op=MPI.SUM)
            / comm.allreduce(n, op=MPI.SUM), comm.allreduce(n, op=MPI.SUM))


def test_drag_is_invariant_under_translation_along_the_wall():
    """The channel follows the cell (it is centred at its centroid): the same leaning shape
    at x = 0 and 40 µm downstream gets the same drag and torque about O to 1e-4 (volume
    method; measured: 2e-6 and 4e-7). gmsh does not mesh the translated geometry into the
    translated mesh, so the lift, a surface integral, agrees to its discretisation error
    (measured: 1.4e-4; the surface and volume drags of one mesh differ by 6e-5). In a channel
    fixed around x = 0 the cell 40 µm downstream is nearer the outlet, where p = 0: the
    pressure about it is lower, and its lift changes by 26 %, its torque by 0.4 %."""
    comm = MPI.COMM_WORLD
    p = make_parameters()
    shift = 40e-4 / p.cell_radius
    res, quality = [], []
    for s in (0.0, shift):
        flow = ExteriorFlow(comm, p, sizes=ChannelSizes(wedge=0.01))
        res.append(flow.solve(_leaning_cell(s), tables=False))
        quality.append(_mesh_quality(flow.flow.mesh))
        flow.flow.destroy()
    a, b = res
    # 40 µm is 5 cell diameters: the mesh around the cell there is as good as at x = 0,
    # measured by the triangle quality 4√3 A/Σℓ² (1: equilateral): its mean and the number
    # of cells to 1 %, its worst value to 5 % (measured: mean 0.9652 and 0.9641, worst 0.737
    # and 0.723 (−2 %); 1501 and 1497 cells: gmsh does not mesh the translated geometry
    # alike)
    (w0, m0, n0), (w1, m1, n1) = quality
    assert m1 == pytest.approx(m0, rel=1e-2) and n1 == pytest.approx(n0, rel=1e-2)
    assert w1 == pytest.approx(w0, rel=5e-2)
    assert abs(a.tz) > 1.0 and abs(a.fy) > 0.1 * abs(a.fx)  # a shape with lift and torque
    assert b.fx == pytest.approx(a.fx, rel=1e-4)
    assert b.tz == pytest.approx(a.tz, rel=1e-4)
    assert b.fy == pytest.approx(a.fy, rel=5e-4)


def _bulging_cell(eps: float) -> shapes.Outline:
    """The leaning cell with a radial bulge of ``eps`` (y/y_max)² sin 3θ R_c.

    None at the wall: the outline keeps its points.
    """
    t = np.linspace(0.0, 2.0 * math.pi, 721)[:-1]
    r = 1.0 + 0.12 * np.cos(t - 0.6) + 0.05 * np.sin(2.0 * t)
    xy = np.column_stack([r * np.cos(t), 0.93 + r * np.sin(t)])
    xy = xy[xy[:, 1] >= 0.0]
    xy = xy[np.argsort(np.arctan2(xy[:, 1] - 0.93, xy[:, 0]))]
    bulge = eps * (xy[:, 1] / xy[:, 1].max()) ** 2 * np.sin(3.0 * np.arctan2(xy[:, 1] - 0.93,
                                                                           xy[:, 0]))
    centre = np.array([0.0, 0.93])
    radial = (xy - centre) / np.linalg.norm(xy - centre, axis=1)[:, None]
    return shapes.from_points(xy + bulge[:, None] * radial, 0.01)


@pytest.mark.parallel
def test_a_moved_channel_mesh_gives_the_flow_of_a_new_mesh():
    """The mesh made around one shape and moved to a shape 0.004 R_c away (no new mesh: the
    same mesh object) gives the drag and torque (volume method) of a mesh made for that shape
    to 1e-5 (measured: 1.2e-6), where the two shapes' drags differ by 8e-4, and its lift (a
    surface integral) to its discretisation error, 1e-3 (measured: 5.6e-4; as for a
    translated mesh, test_drag_is_invariant_under_translation_along_the_wall); moved back to
    the shape it was made for, it gives its own flow again to round-off; moved too far, the
    channel is meshed anew. In serial and on 2 ranks."""
    comm = MPI.COMM_WORLD
    p = make_parameters()
    a, b = _bulging_cell(0.0), _bulging_cell(0.004)
    assert a.points.shape == b.points.shape
    flow = ExteriorFlow(comm, p, sizes=ChannelSizes(wedge=0.01))
    ra = flow.solve(a, tables=False, move=True)
    mesh_a = flow.flow.mesh
    x_a = mesh_a.geometry.x.copy()
    moved = flow.solve(b, tables=False, move=True)
    assert flow.flow.mesh is mesh_a
    assert np.abs(mesh_a.geometry.x - x_a).max() > 1e-3
    back = flow.solve(a, tables=False, move=True)
    assert np.abs(mesh_a.geometry.x - x_a).max() < 1e-14
    assert back.fx == pytest.approx(ra.fx, rel=1e-10)
    far = _bulging_cell(0.04)
    flow.solve(far, tables=False, move=True)
    assert flow.flow.mesh is not mesh_a
    flow.flow.destroy()
    fresh = ExteriorFlow(comm, p, sizes=ChannelSizes(wedge=0.01))
    rb = fresh.solve(b, tables=False)
    fresh.flow.destroy()
    assert abs(rb.fx - ra.fx) > 5e-4 * abs(ra.fx)
    assert moved.fx == pytest.approx(rb.fx, rel=1e-5)
    assert moved.tz == pytest.approx(rb.tz, rel=1e-5)
    assert moved.fy == pytest.approx(rb.fy, rel=1e-3)
