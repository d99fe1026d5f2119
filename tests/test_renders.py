"""The off-screen pictures of the flow: the pyvista grids carry the DOLFINx functions' nodal
values exactly (in serial and gathered from 2 ranks), and the PNG shows the field."""

from types import SimpleNamespace

from mpi4py import MPI

import numpy as np
import pytest
from dolfinx import fem, mesh

from dolfinx_leuko.io import renders
from dolfinx_leuko.io.adhesion_output import Writer

LENGTH, VALUE = 4.0, 250.0  # µm per length unit, µm/s per velocity unit


def quadratic(x):
    """A vector field in P2 exactly: its interpolant equals it at every node."""
    return np.vstack([x[1] * (1.0 - x[1] / 8.0) + 0.1 * x[0] ** 2 - 0.2 * x[0] * x[1],
                      0.3 * x[0] * x[1] - 0.05 * x[1] ** 2 + 0.7])


def p2_field(comm, f=quadratic, box=((-6.0, 0.0), (6.0, 4.0)), n=(24, 8)):
    msh = mesh.create_rectangle(comm, [list(box[0]), list(box[1])], list(n),
                                mesh.CellType.triangle)
    V = fem.functionspace(msh, ("Lagrange", 2, (2,)))
    u = fem.Function(V)
    u.interpolate(f)
    return u


@pytest.mark.parallel
def test_grid_carries_the_nodal_values():
    """Every node once, its value the field's at its coordinates (to 1e-12), the six-node
    cells in VTK order (corners, then the midpoints of edges 01, 12, 20)."""
    comm = MPI.COMM_WORLD
    u = p2_field(comm)
    g = renders.gather_grid(u, comm, length=LENGTH, value=VALUE)
    n_cells = comm.allreduce(u.function_space.mesh.topology.index_map(2).size_local)
    if comm.rank != 0:
        assert g is None
        return
    assert g.n_points == u.function_space.dofmap.index_map.size_global
    assert g.n_cells == n_cells == 2 * 24 * 8
    x = g.points / LENGTH
    exact = quadratic(x.T).T * VALUE
    assert np.abs(g.point_data["u"][:, :2] - exact).max() < 1e-12 * VALUE
    assert np.all(g.point_data["u"][:, 2] == 0.0)
    assert np.allclose(g.point_data["speed"], np.linalg.norm(exact, axis=1), rtol=0,
                       atol=1e-12 * VALUE)
    c = g.cells.reshape(-1, 7)
    assert np.all(c[:, 0] == 6)
    p = g.points[c[:, 1:]]
    for k, (a, b) in enumerate(((0, 1), (1, 2), (2, 0))):
        assert np.abs(p[:, 3 + k] - 0.5 * (p[:, a] + p[:, b])).max() < 1e-12
    # in serial the grid's values are u.x.array itself, node by node
    if comm.size == 1:
        assert np.array_equal(g.point_data["u"][:, :2], u.x.array.reshape(-1, 2) * VALUE)


@pytest.mark.parallel
def test_gathered_grid_equals_the_serial_one():
    """On 2 ranks rank 0 gets the serial grid: the same nodes, values and maximum speed."""
    comm = MPI.COMM_WORLD
    if comm.size == 1:
        pytest.skip("needs 2 ranks")
    u = p2_field(comm)
    g = renders.gather_grid(u, comm, length=LENGTH, value=VALUE)
    if comm.rank != 0:
        return
    s = renders.gather_grid(p2_field(MPI.COMM_SELF), MPI.COMM_SELF, length=LENGTH, value=VALUE)
    assert (g.n_points, g.n_cells) == (s.n_points, s.n_cells)
    assert g.point_data["speed"].max() == pytest.approx(s.point_data["speed"].max(),
                                                        rel=1e-14)
    og = np.lexsort(np.round(g.points[:, :2].T, 10))
    os_ = np.lexsort(np.round(s.points[:, :2].T, 10))
    assert np.abs(g.points[og] - s.points[os_]).max() < 1e-12
    assert np.abs(g.point_data["u"][og] - s.point_data["u"][os_]).max() < 1e-12 * VALUE


def _near(img, rgb, tol=30.0):
    return np.linalg.norm(img[..., :3] * 255.0 - np.asarray(rgb, float), axis=-1) < tol


def test_png_shows_the_shear_flow_and_the_cell(tmp_path):
    """A shear flow u = (y, 0) with a rotating cell: the PNG has the size asked for, many
    colours, the top of the blood's scale (viridis yellow) above its bottom (dark purple,
    at the wall), the top of the cytoplasm's scale (inferno) and the black outline."""
    from matplotlib.image import imread

    ext = renders.gather_grid(p2_field(MPI.COMM_SELF, lambda x: np.vstack([x[1], 0 * x[0]])),
                              MPI.COMM_SELF, length=LENGTH, value=VALUE)
    th = np.linspace(0.0, 2.0 * np.pi, 120, endpoint=False)
    outline = np.column_stack([np.cos(th), 1.1 + np.sin(th)]) * LENGTH
    inner = renders.gather_grid(
        p2_field(MPI.COMM_SELF, lambda x: np.vstack([x[1] - 1.1, -x[0]]),
                 box=((-0.7, 0.4), (0.7, 1.8)), n=(4, 4)),
        MPI.COMM_SELF, length=LENGTH, value=1.0)
    size = (800, 500)
    path = renders.render(tmp_path / "r.png", ext, inner, outline, "t = 0 s", size=size)
    img = imread(path)
    assert img.shape[:2] == (size[1], size[0])
    top = img[: int(0.8 * size[1])]  # above the colour bars
    assert len(np.unique((top[..., :3] * 255).astype(int).reshape(-1, 3), axis=0)) > 100
    rows = np.arange(top.shape[0])[:, None] * np.ones(top.shape[1])
    fast, slow = _near(top, (253, 231, 37)), _near(top, (68, 1, 84))
    assert fast.sum() > 100 and slow.sum() > 100
    assert rows[fast].mean() < rows[slow].mean() - 0.3 * top.shape[0]
    assert _near(top, (252, 255, 164), 40.0).sum() > 10  # the cytoplasm's fastest
    assert _near(top, (0, 0, 0), 40.0).sum() > 200  # the membrane and the frame


def test_render_failure_is_one_line(tmp_path, capsys):
    """Writer renders at t0 and t_p only, and a failure is reported, not raised."""
    from dolfinx_leuko import log

    log.configure()  # the command line's lines, on the captured stdout
    w = Writer(tmp_path, None, MPI.COMM_SELF)
    sim = SimpleNamespace(t=0.0, R=4e-4, tstar=1.0, comm=MPI.COMM_SELF, flow=None,
                          p=SimpleNamespace(wall_shear_stress=6.0, cytoplasm_viscosity=100.0))
    w._render(sim, "t0.0000", None, np.zeros((4, 3)))
    assert capsys.readouterr().out.startswith("leuko: render not written (")
    sim.t = 1.0
    w._render(sim, "t1.0000", None, np.zeros((4, 3)))
    w._render(sim, "end", None, np.zeros((4, 3)))
    assert capsys.readouterr().out == ""
    w._render(sim, "tp", None, np.zeros((4, 3)))
    assert "render not written" in capsys.readouterr().out
    assert not list(tmp_path.glob("render_*.png"))


def test_no_display_and_no_xvfb_is_an_error(monkeypatch):
    """Without X and Xvfb the picture is refused before VTK is touched (it would abort)."""
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.setattr(renders, "_XVFB", None)  # not the server an earlier test started
    monkeypatch.setattr(renders.shutil, "which", lambda name: None)
    with pytest.raises(RuntimeError, match="Xvfb"):
        renders.ensure_display()


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_private_xvfb_is_restarted_and_dies_with_its_process(monkeypatch, repo):
    """A dead private Xvfb is replaced on the next call; the server of a killed process
    (SIGKILL: no atexit) goes with it."""
    import signal
    import subprocess
    import sys
    import time

    monkeypatch.delenv("DISPLAY", raising=False)
    renders.ensure_display()
    first = renders._XVFB
    assert first is not None and first.poll() is None
    first.kill()
    first.wait()
    renders.ensure_display()
    assert renders._XVFB is not first and renders._XVFB.poll() is None
    child = subprocess.Popen(
        [sys.executable, "-c", "import os, time\nos.environ.pop('DISPLAY', None)\n"
         "from dolfinx_leuko.io import renders\nrenders.ensure_display()\n"
         "print(renders._XVFB.pid, flush=True)\ntime.sleep(60)"],
        stdout=subprocess.PIPE, text=True, cwd=repo)
    pid = int(child.stdout.readline())
    assert _alive(pid)
    child.send_signal(signal.SIGKILL)
    child.wait()
    deadline = time.monotonic() + 10.0
    while _alive(pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _alive(pid)
