"""Studies: grid expansion, sub-communicator groups, one row per scene, failures kept."""

import csv
import os
from pathlib import Path

from mpi4py import MPI

import pytest

from dolfinx_leuko.study import expand, run_study

STUDY = """
name = "tiny"
ranks_per_scene = 1
[base]
kind = "drag"
[base.shape]
type = "circle"
[base.mesh]
level = 0
[sweep]
"parameters.wall_shear_stress" = [2.0, 4.0]
"parameters.channel_height" = ["30 um", "8.3 um"]
"""


def test_grid_expansion(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(STUDY)
    study, scenes = expand(f)
    assert len(scenes) == 4
    assert {s["data"]["parameters"]["wall_shear_stress"] for s in scenes} == {2.0, 4.0}
    assert len({s["name"] for s in scenes}) == 4


def test_extra_scenes_and_the_state_diagram(tmp_path):
    """``[[extra]]`` scenes run besides the grid (not in --tiny); a ``states`` plot draws each
    row's regime at its two values, a failed scene as a failure with its error's name."""
    from dolfinx_leuko.io.state_diagram import plot_states
    from dolfinx_leuko.study import _number

    f = tmp_path / "s.toml"
    f.write_text(STUDY + '[[extra]]\n"parameters.wall_shear_stress" = 9.0\n'
                 '"parameters.channel_height" = "20 um"\n')
    _, scenes = expand(f)
    assert len(scenes) == 5 and scenes[-1]["data"]["parameters"]["wall_shear_stress"] == 9.0
    assert len(expand(f, tiny=True)[1]) == 2
    rows = [{"a": 1.0, "b": "2 um", "motion_regime": "rolling", "rolling_velocity_um_s": 0.25,
             "error": ""},
            {"a": 3.0, "b": "2 um", "motion_regime": "detachment", "detachment_time_s": 1.5,
             "error": ""},
            {"a": 3.0, "b": "5 um", "error": "SceneError: no t0 equilibrium"}]
    rows.append({"a": 1.0, "b": "2 um", "k": 4.4, "motion_regime": "firm adhesion",
                 "error": ""})
    drawn = plot_states(tmp_path / "states.png", rows, "a", "b", _number, group="k")
    assert [(d["x"], d["y"], d["regime"], d["note"], d["group"]) for d in drawn] == [
        (1.0, 2.0, "rolling", "0.25 µm/s", None), (3.0, 2.0, "detachment", "t_e 1.5 s", None),
        (3.0, 5.0, "failed", "SceneError", None), (1.0, 2.0, "firm adhesion", "", 4.4)]
    assert (tmp_path / "states.png").exists()


@pytest.mark.parallel
def test_study_rows_and_failures(tmp_path_factory):
    comm = MPI.COMM_WORLD
    tmp = tmp_path_factory.mktemp("study") if comm.rank == 0 else None
    tmp = comm.bcast(tmp, root=0)
    f = tmp / "s.toml"
    if comm.rank == 0:
        f.write_text(STUDY)
    comm.Barrier()
    run_study(f, tmp / "out", comm=comm)
    comm.Barrier()
    with (tmp / "out" / "study.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4
    ok = [r for r in rows if not r["error"]]
    bad = [r for r in rows if r["error"]]
    # the resting circle (8 um tall) does not fit the 8.3 um channel: a row with its error
    assert len(bad) == 2 and all("does not fit" in r["error"] for r in bad)
    assert all(r["parameters.channel_height"] == "8.3 um" for r in bad)
    # Stokes flow: F_s proportional to tau_w for the same shape
    f2, f4 = (float(r["drag_force_dyn"]) for r in sorted(
        ok, key=lambda r: float(r["parameters.wall_shear_stress"])))
    assert f4 / f2 == pytest.approx(2.0, rel=1e-4)
    # the groups: on 2 ranks two scenes ran at a time
    assert {int(r["group"]) for r in rows} == set(range(min(comm.size, 4)))
    assert (tmp / "out" / "study.png").exists()


TINY = {
    "drag": ["mesh.level=0"],
    "equilibrium": ["mesh.level=0", 'mesh.edge="40 nm"', "solver.tol=1e-6"],
    # solver.tol: the t0 fixed point to 40 pm, not 0.04 pm (below a few 1e-6 R_c the shape
    # change it tests is the noise of the remeshed exterior flow, and the iterations only wait
    # for a lucky one: 29 instead of 8 for the soft cell of fig11a at 1e-6, 19 instead of 11
    # at 15 dyn/cm² in rolling_states); every row's balance laws are still checked at every
    # step; output.figures: the study's figures, not each row's
    "adhesion": ['shape.contact_length="1.5 um"', 'mesh.edge="40 nm"', 'mesh.margin="0.3 um"',
                 "time.max_steps=3", 'time.first_step="0.01 s"', 'time.fields_every="10 s"',
                 "solver.tol=1e-5", "output.figures=false"],
}
STUDIES = sorted((Path(__file__).resolve().parent.parent / "studies").glob("*.toml"))


@pytest.mark.parallel
@pytest.mark.parametrize("path", STUDIES, ids=[p.stem for p in STUDIES])
def test_every_study_runs_tiny(path, tmp_path_factory):
    """Each study of studies/ at a tiny size: every scene runs, one row each, and the rows
    obey the balance laws (drag linear in τ_w; the adhesion steps balanced, area kept)."""
    comm = MPI.COMM_WORLD
    if comm.size == 1 and os.environ.get("LEUKO_SERIAL_STUDIES") != "1":
        # on 2 ranks (./leuko test) the two scenes run at once, each on a 1-rank group: the
        # same serial runs and checks, so the serial suite does not repeat them
        pytest.skip("runs on 2 MPI ranks, a scene on each (LEUKO_SERIAL_STUDIES=1: here too)")
    study, items = expand(path, tiny=True)
    kind = items[0]["data"]["kind"]
    tmp = comm.bcast(tmp_path_factory.mktemp("tiny") if comm.rank == 0 else None, root=0)
    run_study(path, tmp, TINY[kind], comm=comm, tiny=True)
    comm.Barrier()
    with (tmp / "study.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(items)
    assert all(not r["error"] for r in rows), [r["error"] for r in rows]
    if comm.rank == 0:
        for spec in study.plot:
            assert (tmp / f"plot_{spec.name}.png").exists()
    if kind == "adhesion":
        for r in rows:
            assert float(r["force_balance_residual_max"]) < 1e-6
            assert float(r["area_error_max"]) < 1e-9
    keys = list(study.sweep)
    if kind == "drag" and keys[0] == "parameters.wall_shear_stress" and len(rows) == 2:
        a, b = (float(r["drag_force_dyn"]) / float(r[keys[0]]) for r in rows)
        assert a == pytest.approx(b, rel=1e-3)
