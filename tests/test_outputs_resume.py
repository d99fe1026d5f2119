"""Resuming adhesion runs: a finished run is left as it is; a resumed run's plots are those of
the run that was not stopped."""

import hashlib
import subprocess
import sys
from pathlib import Path

from mpi4py import MPI

import pytest

SCENE = ('kind = "adhesion"\nname = "r"\n[shape]\ncontact_length = "1.5 um"\n'
         '[mesh]\nedge = "40 nm"\nmargin = "0.3 um"\n'
         '[time]\nfirst_step = "0.01 s"\nend = "0.02 s"\nfields_every = "0.01 s"\n')

# the module fixture is built once: these tests run in one pytest-xdist process
pytestmark = [pytest.mark.skipif(MPI.COMM_WORLD.size > 1, reason="serial (runs subprocesses)"),
              pytest.mark.xdist_group("outputs_resume")]


def leuko(cwd, *args):
    """``python -m dolfinx_leuko run ARGS`` in ``cwd``; its stdout."""
    r = subprocess.run([sys.executable, "-m", "dolfinx_leuko", "run", *args],
                       capture_output=True, text=True, cwd=cwd)
    assert r.returncode == 0, r.stderr[-3000:]
    return r.stdout


def checksums(folder: Path) -> dict:
    """Every file below ``folder``: its SHA-256 and modification time."""
    return {str(f.relative_to(folder)): (hashlib.sha256(f.read_bytes()).hexdigest(),
                                         f.stat().st_mtime_ns)
            for f in sorted(folder.rglob("*")) if f.is_file()}


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A short scene run to its end (time.end = 0.02 s)."""
    tmp = tmp_path_factory.mktemp("resume")
    (tmp / "s.toml").write_text(SCENE)
    leuko(tmp, "s.toml", "--out", "full")
    return tmp


def test_resume_of_a_finished_run_changes_nothing(finished):
    """--resume on a run that reached its end: one line saying so, no file touched."""
    import json

    full = finished / "full"
    summary = json.loads((full / "summary.json").read_text())
    assert not summary["stopped"] and summary["end_time_s"] >= 0.02 - 1e-12
    before = checksums(full)
    out = leuko(finished, "--resume", "full")
    lines = out.strip().splitlines()
    assert len(lines) == 1, out
    assert "complete" in lines[0] and "nothing" in lines[0]
    assert checksums(full) == before
    # a later end is not finished: asking for it would go on (checked without running it)
    from dolfinx_leuko.io.adhesion_output import finished as is_finished
    from dolfinx_leuko.io.adhesion_output import read_checkpoint
    from dolfinx_leuko.scene import load_scene

    st, _ = read_checkpoint(full, MPI.COMM_SELF)
    for sets, done in (([], True), (['time.end="0.05 s"'], False)):
        sc = load_scene(full / "scene_input.toml", sets)
        assert (is_finished(full, st, sc.resolved(), MPI.COMM_SELF) is not None) is done, sets


@pytest.mark.slow
def test_resumed_plots_are_those_of_the_whole_run(tmp_path, monkeypatch):
    """Stopped after 2 steps and resumed to the same end: shapes.png and peeling_zone.png
    draw the same states with the same labels as the run that was not stopped (t0 = 0 s, not
    the time of the restart), and the pictures are the same."""
    import numpy as np
    from matplotlib.image import imread

    from dolfinx_leuko import runners
    from dolfinx_leuko.io import adhesion_plots
    from dolfinx_leuko.scene import load_scene

    drawn = []
    plot_all = adhesion_plots.plot_all

    def spy(*args, **kwargs):
        drawn.append(plot_all(*args, **kwargs))
        return drawn[-1]

    monkeypatch.setattr(adhesion_plots, "plot_all", spy)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text(SCENE)
    comm = MPI.COMM_SELF
    runners.run(load_scene(tmp_path / "s.toml"), tmp_path / "full", comm)
    stopped = runners.run(load_scene(tmp_path / "s.toml", ["time.max_steps=2"]),
                         tmp_path / "part", comm)
    assert stopped["stopped"].startswith("stopped after time.max_steps = 2")
    part = tmp_path / "part"
    # as if the run had gone on past its checkpoint and been killed: an output of later
    for name in ("shape_007_t9.9999.csv", "bonds_007_t9.9999.csv", "bonds_007_t9.9999.csv.json"):
        (part / "fields" / name).write_text("x\n1\n")
    resumed = runners.run(load_scene(part / "scene_input.toml", ["time.max_steps=5000"]), part,
                         comm, resume=part)
    assert not resumed["stopped"] and resumed["steps"] > 2
    assert sorted(f.name for f in (part / "fields").glob("*.csv*")) == sorted(
        f.name for f in (tmp_path / "full" / "fields").glob("*.csv*"))
    full, _, again = drawn
    labels = [c["label"] for c in full["shapes.png"]]
    assert labels[0] == "t0 = 0 s" and len(labels) == 3
    for fig in ("shapes.png", "peeling_zone.png"):
        assert [c["label"] for c in again[fig]] == [c["label"] for c in full[fig]], fig
        for a, b in zip(full[fig], again[fig]):
            assert b["t"] == pytest.approx(a["t"], rel=1e-9, abs=1e-12)
            for k in ("x", "y"):
                assert np.allclose(b[k], a[k], rtol=1e-7, atol=1e-9), (fig, a["label"], k)
        ia, ib = imread(tmp_path / "full" / fig), imread(part / fig)
        assert ia.shape == ib.shape
        assert np.mean(np.abs(ia - ib).max(axis=-1) > 0.1) < 1e-3, fig
    # the field series: the same output times
    from dolfinx_leuko.io.tables import vtx_times

    for f in ("exterior_velocity.bp", "exterior_pressure.bp", "interior_velocity.bp"):
        ta, tb = vtx_times(tmp_path / "full" / "fields" / f), vtx_times(part / "fields" / f)
        assert tb == pytest.approx(ta, abs=1e-12) and len(ta) >= 2, f


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT"])
def test_a_signal_writes_a_checkpoint_and_says_how_to_resume(tmp_path, sig):
    """SIGTERM (a job's time limit) or Ctrl-C: the run stops after the step it is in, writes
    its checkpoint and summary, names the signal, says how to go on, exits 128 + signal; the
    checkpoint holds the last step of history.csv (nothing computed is lost)."""
    import json
    import signal
    import time

    import pandas as pd

    (tmp_path / "s.toml").write_text(SCENE.replace('end = "0.02 s"', 'end = "5 s"')
                                     + '[output]\nfigures = false\n')  # no t0 render first
    p = subprocess.Popen([sys.executable, "-m", "dolfinx_leuko", "run", "s.toml", "--out",
                          "run"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    hist = tmp_path / "run" / "history.csv"
    deadline = time.time() + 600
    while time.time() < deadline and p.poll() is None:
        if hist.exists() and len(hist.read_text().splitlines()) >= 4:  # t0 and 2 steps
            break
        time.sleep(0.2)
    assert p.poll() is None, p.communicate()[1][-2000:]
    p.send_signal(getattr(signal, sig))
    out, err = p.communicate(timeout=600)
    assert p.returncode == 128 + getattr(signal, sig), err[-2000:]
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["interrupted"] == sig and summary["stopped"].startswith(f"interrupted by {sig}")
    assert "go on with ./leuko run --resume run " in out  # the folder as given
    info = json.loads((tmp_path / "run" / "checkpoint" / "info.json").read_text())
    rows = pd.read_csv(hist)
    assert info["t_s"] == pytest.approx(rows["t_s"].iloc[-1], abs=1e-12)
    assert info["step"] == summary["steps"] == len(rows) - 1 >= 2
    assert info["t_s"] < 5.0
