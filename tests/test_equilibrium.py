"""The t0 equilibrium: the adhered ring under the exterior flow (shell <-> flow fixed point)."""

from mpi4py import MPI

import pytest

from dolfinx_leuko.params import make_parameters
from dolfinx_leuko.runners.equilibrium import solve_equilibrium, summarize


def equilibrium(comm, tau):
    p = make_parameters({"wall_shear_stress": tau})
    state = solve_equilibrium(comm, p, 2e-4, level=0, edge=2e-6, h_cut=1e-5, tol=1e-8)
    out = summarize(p, state)
    state["shell"].destroy()
    state["flow"].flow.destroy()
    return out


def test_equilibrium_under_flow():
    lo, hi = equilibrium(MPI.COMM_WORLD, 3.0), equilibrium(MPI.COMM_WORLD, 9.0)
    for s in (lo, hi):
        # the shell carries the fluid traction it is given: bonds + wall balance it
        assert s["force_balance_residual"] < 1e-8
        assert s["bond_force_dyn"][0] == pytest.approx(-s["applied_fluid_force_dyn"],
                                                       rel=1e-8)
        # the fluid force handed to the shell is the flow's own (volume-method) drag, and the
        # bonds balance it: exterior drag + bond forces = 0 to 1e-8
        assert s["traction_transfer_error"] < 1e-8
        assert abs(s["drag_force_dyn"] + s["bond_force_dyn"][0]) < 1e-8 * s["drag_force_dyn"]
        assert s["area_error"] < 1e-12
        assert 0.0 < s["tension_zone_ratio"] < 0.5 and 0.0 < s["bond_tilt_deg"] < 90.0
    # more deformed and pulled harder at higher shear (Figs 4b, 6c, 9a): flatter shape,
    # F_s/tau_w smaller, wider peeling zone
    assert hi["shape_ratio"] < lo["shape_ratio"]
    assert hi["drag_force_dyn"] / 9.0 < lo["drag_force_dyn"] / 3.0
    assert hi["tension_zone_ratio"] > lo["tension_zone_ratio"]


@pytest.mark.parallel
def test_equilibrium_serial_equals_parallel():
    if MPI.COMM_WORLD.size == 1:
        pytest.skip("needs 2 ranks")
    a = equilibrium(MPI.COMM_WORLD, 6.0)
    b = equilibrium(MPI.COMM_SELF, 6.0)
    assert a["drag_force_dyn"] == pytest.approx(b["drag_force_dyn"], rel=1e-6)
    assert a["shape_ratio"] == pytest.approx(b["shape_ratio"], rel=1e-6)


def test_drag_scene_on_the_equilibrium_shape(tmp_path):
    """The shape an equilibrium run writes is a valid `points` cell for the drag scene, which
    then feels the same drag (same flow, the outline re-meshed from the written points)."""
    from pathlib import Path

    from dolfinx_leuko import runners
    from dolfinx_leuko.scene import load_scene

    repo = Path(__file__).resolve().parent.parent
    comm = MPI.COMM_WORLD
    eq = runners.run(load_scene(repo / "scenes" / "equilibrium.toml"), tmp_path / "eq", comm)
    drag = runners.run(load_scene(repo / "scenes" / "drag.toml", ['shape.type="points"',
                                        f'shape.points="{tmp_path / "eq" / "shape.csv"}"',
                                        'mesh.h_cut="0.1 um"', "mesh.level=0"]),
                      tmp_path / "drag", comm)
    assert drag["drag_force_dyn"] == pytest.approx(eq["drag_force_dyn"], rel=1e-3)


@pytest.mark.slow
def test_one_peeling_zone_rule_for_equilibrium_and_adhesion(tmp_path):
    """The t0 state gives one δ/L_c whether the equilibrium scene or the adhesion scene
    reports it (one rule, physics/peeling_zone.py: along the wall, from the trailing end of
    the bonds to the zero of their stretch). Measured along σ in one and along x in the other,
    the two differed by 26 % (0.0838 against 0.0665)."""
    from dolfinx_leuko.runners import adhesion
    from dolfinx_leuko.scene import load_scene

    comm = MPI.COMM_WORLD
    p = make_parameters({"wall_shear_stress": 6.0})
    state = solve_equilibrium(comm, p, 2e-4, level=0, edge=2e-6, h_cut=1e-5, tol=1e-8,
                              margin=1e-4)
    eq = summarize(p, state)
    state["shell"].destroy()
    state["flow"].flow.destroy()
    out = comm.bcast(str(tmp_path) if comm.rank == 0 else None, root=0)
    run = adhesion.run(load_scene(None, ["time.max_steps=1", 'time.fields_every="10 s"',
                                         "output.figures=false"]), out, comm)
    assert run["contact_length_t0_um"] == pytest.approx(eq["contact_length_um"], rel=1e-6)
    assert run["peeling_zone_ratio_t0"] == pytest.approx(eq["tension_zone_ratio"], rel=0.01)


def test_aitken_relaxation_solves_a_linear_fixed_point():
    """On a linear map G(y) = m y + c, Aitken's factor after one step is the exact secant
    1/(1 − m), so the next step lands on the fixed point; a fixed relaxation of 0.7 would
    still be off by a factor |1 − 0.7 (1 − m)| = 0.33 per step (m = −0.9: an overshooting map)."""
    import numpy as np
    from dolfinx import fem, mesh

    from dolfinx_leuko.runners.equilibrium import AitkenRelaxation

    msh = mesh.create_unit_interval(MPI.COMM_WORLD, 8)
    f = fem.Function(fem.functionspace(msh, ("Lagrange", 1)))
    m, c = -0.9, 1.0
    exact = c / (1.0 - m)
    y = np.zeros_like(f.x.array)
    aitken = AitkenRelaxation(msh.comm, [f], 0.7)
    omegas = []
    for _ in range(2):
        g = m * y + c
        omegas.append(aitken.factor([g], [y]))
        y = y + omegas[-1] * (g - y)
    assert omegas[0] == 0.7
    assert omegas[1] == pytest.approx(1.0 / (1.0 - m), rel=1e-12)
    assert np.abs(y - exact).max() < 1e-12


def test_two_processes_reach_the_same_t0_bit_for_bit(tmp_path, repo):
    """The same scene run by two processes gives the same numbers, bit for bit: GMRES's
    Gram–Schmidt by PETSc's loops, not BLAS gemv (solvers.py::_orthogonalise_reproducibly;
    with gemv three runs of this scene gave three drags, 1e-7 apart)."""
    if MPI.COMM_WORLD.size > 1:
        pytest.skip("serial (runs subprocesses)")
    import json
    import subprocess
    import sys

    runs = []
    for name in ("a", "b"):
        r = subprocess.run([sys.executable, "-m", "dolfinx_leuko", "run",
                            f"{repo}/scenes/equilibrium.toml", "--out", name, "-q",
                            "--set", "mesh.level=0", "--set", 'mesh.edge="40 nm"',
                            "--set", "solver.tol=1e-6"],
                           capture_output=True, text=True, cwd=tmp_path)
        assert r.returncode == 0, r.stderr[-2000:]
        s = json.loads((tmp_path / name / "summary.json").read_text())
        runs.append({k: v for k, v in s.items()
                     if k not in ("wall_time_s", "cpu_time_s", "provenance")})
    assert runs[0] == runs[1]
