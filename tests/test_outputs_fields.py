"""The files an adhesion run writes: VTX time series of the flow in physical units, read back."""

import csv
import subprocess
import sys

from mpi4py import MPI

import numpy as np
import pytest

from dolfinx_leuko.io.tables import read_vtx, vtx_times, write_vtx_step

# the module fixture is built once: these tests run in one pytest-xdist process
pytestmark = pytest.mark.xdist_group("outputs_fields")

SCENE = ('kind = "adhesion"\nname = "f"\n[shape]\ncontact_length = "1.5 um"\n'
         '[mesh]\nedge = "40 nm"\nmargin = "0.3 um"\n'
         '[time]\nfirst_step = "0.01 s"\nend = "0.02 s"\nfields_every = "0.005 s"\n'
         '[output]\nfigures = false\n')  # the tables and fields tested here, no PNG


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A short adhesion run (4 steps to 0.02 s, fields at every step)."""
    if MPI.COMM_WORLD.size > 1:
        pytest.skip("serial (runs a subprocess)")
    tmp = tmp_path_factory.mktemp("fields")
    (tmp / "s.toml").write_text(SCENE)
    r = subprocess.run([sys.executable, "-m", "dolfinx_leuko", "run", "s.toml", "--out", "out"],
                       capture_output=True, text=True, cwd=tmp)
    assert r.returncode == 0, r.stderr[-3000:]
    return tmp / "out"


def _history_times(out):
    with open(out / "history.csv") as f:
        return [float(r["t_s"]) for r in csv.DictReader(f)]


def test_exterior_fields_are_a_time_series_in_physical_units(run):
    """One file per field, a step at each output time (the real times, in s); the mesh in
    µm and the velocity in µm/s: the inlet carries the Poiseuille profile
    u = (τ_w/μ) y (1 − y/D) of the scene (τ_w = 6 dyn/cm², μ = 1.3 cP, D = 30 µm)."""
    fields = run / "fields"
    times = _history_times(run)
    assert len(times) == 5 and times[-1] == pytest.approx(0.02)
    for name in ("velocity", "pressure"):
        assert vtx_times(fields / f"exterior_{name}.bp") == pytest.approx(times, abs=1e-12)
    assert not list(fields.glob("exterior_0*.bp"))  # no file per output time
    steps = read_vtx(fields / "exterior_velocity.bp", "velocity")
    assert [s["t"] for s in steps] == pytest.approx(times, abs=1e-12)
    for s in steps:
        x, u = s["x"], s["velocity"]
        assert x[:, 1].min() == pytest.approx(0.0, abs=1e-9)
        assert x[:, 1].max() == pytest.approx(30.0, rel=1e-12)  # the channel height, µm
        inlet = np.isclose(x[:, 0], x[:, 0].min(), atol=1e-9)
        y = x[inlet, 1] * 1e-4  # cm
        exact = 6.0 / 0.013 * y * (1.0 - y / 30e-4) * 1e4  # µm/s
        assert inlet.sum() > 5 and exact.max() == pytest.approx(3461.5, rel=1e-4)
        assert np.allclose(u[inlet, 0], exact, rtol=1e-9, atol=1e-6)
        assert np.allclose(u[inlet, 1:], 0.0, atol=1e-6)
    # the pressure in dyn/cm²: at least the cell-free Poiseuille drop 2 τ_w L / D between
    # inlet and outlet (L = 42 R_c = 168 µm), not much more
    p = read_vtx(fields / "exterior_pressure.bp", "pressure")[0]
    x, pr = p["x"], p["pressure"][:, 0]
    drop = (pr[np.isclose(x[:, 0], x[:, 0].min())].mean()
            - pr[np.isclose(x[:, 0], x[:, 0].max())].mean())
    assert 2 * 6.0 * 168.0 / 30.0 < drop < 1.3 * 2 * 6.0 * 168.0 / 30.0


def test_interior_fields_are_a_time_series(run):
    """The cytoplasm's velocity from the first step on, in µm/s, on the cell (in µm)."""
    times = _history_times(run)
    steps = read_vtx(run / "fields" / "interior_velocity.bp", "velocity")
    assert [s["t"] for s in steps] == pytest.approx(times[1:], abs=1e-12)
    shape = np.loadtxt(run / "fields" / "shape_004_end.csv", delimiter=",", skiprows=1)
    x = steps[-1]["x"]
    assert x[:, 0].min() == pytest.approx(shape[:, 1].min(), abs=0.05)
    assert x[:, 1].max() == pytest.approx(shape[:, 2].max(), abs=0.05)
    speed = np.linalg.norm(steps[-1]["velocity"], axis=1)
    assert 1e-3 < speed.max() < 10.0  # µm/s: the cell creeps (a few nm per step of ~5 ms)


@pytest.mark.parallel
def test_vtx_series_round_trip(tmp_path_factory):
    """write_vtx_step / read_vtx on any number of ranks: every node once with its value,
    a new mesh at a step, and a resumed series drops the steps after its checkpoint."""
    import dolfinx
    from dolfinx import fem

    comm = MPI.COMM_WORLD
    tmp = comm.bcast(tmp_path_factory.mktemp("vtx") if comm.rank == 0 else None, root=0)
    path = tmp / "u.bp"

    def field(n):
        msh = dolfinx.mesh.create_unit_square(comm, n, n)
        V = fem.functionspace(msh, ("Lagrange", 2, (2,)))
        u = fem.Function(V)
        u.interpolate(lambda x: np.vstack([x[0] ** 2, x[0] * x[1]]))
        return u, V.dofmap.index_map.size_global

    u4, n4 = field(4)
    u6, n6 = field(6)
    write_vtx_step(path, u4, 0.0, "u", length=2.0, value=10.0)
    write_vtx_step(path, u6, 0.5, "u", length=2.0, value=10.0, append=True)
    write_vtx_step(path, u4, 1.0, "u", length=2.0, value=10.0, append=True)
    # resumed from a checkpoint at t = 0.5: the step at 1.0 goes, the new one follows
    write_vtx_step(path, u4, 0.75, "u", length=2.0, value=10.0, append=True, after=0.5)
    comm.Barrier()
    if comm.rank == 0:
        assert vtx_times(path) == [0.0, 0.5, 0.75]
        steps = read_vtx(path, "u")
        assert [len(s["x"]) for s in steps] == [n4, n6, n4]
        for s in steps:
            x = s["x"] / 2.0
            assert np.allclose(s["u"][:, 0], 10 * x[:, 0] ** 2, atol=1e-12)
            assert np.allclose(s["u"][:, 1], 10 * x[:, 0] * x[:, 1], atol=1e-12)
            assert np.allclose(s["u"][:, 2], 0.0)
            assert len(np.unique(np.round(x, 9), axis=0)) == len(x)
    comm.Barrier()


def test_every_csv_reads_with_pandas_without_options(run, tmp_path):
    """history.csv, fields/shape_*.csv and fields/bonds_*.csv (and the drag scene's tables):
    one line of column names, numbers below; what described a table is in its JSON sidecar
    <name>.csv.json (with the time of the state)."""
    import json

    import pandas as pd

    r = subprocess.run([sys.executable, "-m", "dolfinx_leuko", "run", "scenes/drag.toml",
                        "--set", "mesh.level=0", "--out", str(tmp_path / "drag")],
                       capture_output=True, text=True,
                       cwd=str(__import__("pathlib").Path(__file__).resolve().parents[1]))
    assert r.returncode == 0, r.stderr[-3000:]
    files = sorted(run.rglob("*.csv")) + sorted((tmp_path / "drag").glob("*.csv"))
    names = {f.name for f in files}
    assert {"history.csv", "shape_000_t0.0000.csv", "bonds_004_end.csv", "wall_stress.csv",
            "cell_stress.csv"} <= names
    for f in files:
        d = pd.read_csv(f)
        assert len(d) > 3, f
        assert list(d.columns) == f.read_text().splitlines()[0].split(","), f
        assert all(pd.api.types.is_numeric_dtype(t) for t in d.dtypes), (f, d.dtypes)
        assert not d.isna().all().any(), f
    summary = json.loads((run / "summary.json").read_text())
    hist = pd.read_csv(run / "history.csv")
    assert len(hist) == 5 and hist["t_s"].iloc[-1] == pytest.approx(0.02)
    assert hist["contact_length_um"].iloc[0] == pytest.approx(summary["contact_length_t0_um"])
    bonds = pd.read_csv(run / "fields" / "bonds_000_t0.0000.csv")
    assert list(bonds.columns) == ["sigma_um", "bond_density_cm2"]
    assert bonds["bond_density_cm2"].max() == pytest.approx(
        summary["initial_bond_density_cm2"], rel=1e-6)
    for k, t in enumerate(hist["t_s"]):  # an output at every step, the last one "end"
        (f,) = (run / "fields").glob(f"bonds_{k:03d}_*.csv")
        meta = json.loads(f.with_name(f.name + ".json").read_text())
        assert meta["file"] == f.name and meta["columns"] == list(bonds.columns)
        assert meta["t_s"] == pytest.approx(t, abs=1e-12) and "N_b(S)" in meta["description"]
    wall = json.loads((tmp_path / "drag" / "wall_stress.csv.json").read_text())
    assert "tau_w" in wall["description"]
