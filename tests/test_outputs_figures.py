"""The adhesion run's figures: every axis names its quantity and unit, tick labels carry no
offset or common power, the peeling time is a labelled line, the title names the scene and
its main parameters."""

import math
import re
from types import SimpleNamespace

import numpy as np
import pytest

UNIT = re.compile(r"\((µm|s|µm/s|dimensionless|10⁻⁵ dyn)\)")


def _run_data(t_p=0.6):
    """A made-up run that needs offsets if nothing prevents them: H_c/W_c varies in its 6th
    digit, F_s ~ 1.9e-5 dyn."""
    R = 4e-4
    t = np.linspace(0.0, 1.0, 21)
    rows = [{"t_s": s, "contact_length_um": 2.0 + s, "wall_contact_length_um": 3.0 + s,
             "shape_ratio": 0.768673 + 1e-5 * math.sin(5 * s),
             "tension_zone_ratio": 0.05 + 0.01 * s,
             "drag_force_dyn": 1.86e-5 + 1e-9 * s, "width_um": 8.0,
             "centroid_x_um": 2.0 + 1e-6 * s, "trailing_edge_x_um": -1.0 + s,
             "leading_edge_x_um": 1.0 + s, "peeling_velocity_um_s": 1.0 + 1e-7 * s,
             "trailing_edge_speed_um_s": 1.0, "centroid_speed_um_s": 1e-6,
             "rotation_rate_deg_s": -1.0} for s in t]
    n0 = 3e10 * R**2
    snaps = []
    for s in t:
        sig = np.linspace(-math.pi, math.pi, 200, endpoint=False)
        xs = np.column_stack([sig, np.sin(sig) + 0.1 * s, 1.0 - np.cos(sig) + 0.0125])
        N = np.where(np.abs(sig) < 0.25 - 0.1 * s, n0, 0.0)
        snaps.append((s, xs, (sig, N, xs[:, 2], xs[:, 1])))
    p = SimpleNamespace(wall_shear_stress=6.0, cytoplasm_viscosity=100.0,
                        critical_density_ratio=1e-4)
    sim = SimpleNamespace(R=R, t_p=t_p, detached=None, p=p, data=SimpleNamespace(initial=3e10),
                          setup=SimpleNamespace(bond_length=0.0125),
                          bonds=SimpleNamespace(N_c=1e-4 * n0),
                          cfg=SimpleNamespace(contact_length=2e-4, onset_from=None))
    return rows, snaps, sim


@pytest.fixture
def figures(monkeypatch):
    """The figures plot_all saves, as they were drawn: {file name: Figure}."""
    from matplotlib.figure import Figure

    saved = {}
    save = Figure.savefig

    def spy(self, fname, *args, **kwargs):
        save(self, fname, *args, **kwargs)  # draws: offset texts are set by now
        saved[str(fname).rsplit("/", 1)[-1]] = self

    monkeypatch.setattr(Figure, "savefig", spy)
    return saved


def _texts(fig):
    out = [t.get_text() for t in fig.texts]
    for ax in fig.axes:
        out += [ax.get_title(), *(t.get_text() for t in ax.texts)]
        if ax.get_legend():
            out += [t.get_text() for t in ax.get_legend().get_texts()]
    return out


@pytest.mark.parametrize("t_p", [0.6, None])
def test_adhesion_figures_label_every_axis(tmp_path, figures, t_p):
    from dolfinx_leuko.io.adhesion_plots import plot_all, title_of

    rows, snaps, sim = _run_data(t_p)
    plot_all(tmp_path, rows, snaps, sim, title=title_of(sim, "tiny"))
    assert set(figures) == {"shapes.png", "history.png", "peeling_zone.png", "motion.png"}
    for name, fig in figures.items():
        for ax in fig.axes:
            # shared x axes label only the bottom panel
            xl = ax.get_xlabel() or next(a.get_xlabel() for a in fig.axes if a.get_xlabel())
            for label in (xl, ax.get_ylabel()):
                assert UNIT.search(label), (name, label)
            for axis in (ax.xaxis, ax.yaxis):
                assert axis.get_offset_text().get_text() == "", (name, ax.get_ylabel())
        texts = _texts(fig)
        assert any("adhesion scene 'tiny'" in s and "τ_w = 6 dyn/cm²" in s
                   and "μ_c = 100 P" in s and "L_c0 = 2 µm" in s for s in texts), name
        assert (tmp_path / name).exists()
    hist = figures["history.png"]
    if t_p is None:
        assert not any("t_p" in s for s in _texts(hist))
    else:
        # every panel names the dotted line at t_p; the legend says what it is
        for ax in hist.axes:
            assert [t.get_text() for t in ax.texts] == [" t_p = 0.6 s"]
            assert any(abs(line.get_xdata()[0] - t_p) < 1e-12 for line in ax.lines
                       if line.get_linestyle() == ":")
        assert "peeling time t_p" in _texts(hist)
        labels = [t for t in _texts(figures["shapes.png"]) if " = " in t and "scene" not in t]
        assert labels == ["t0 = 0 s", "t_p/2 = 0.3 s", "t_p = 0.6 s", "end = 1 s"]
    # F_s in units of 1e-5 dyn: the numbers on the axis are those of the data
    ax = next(a for a in hist.axes if "F_s" in a.get_ylabel())
    assert ax.get_ylim()[0] == pytest.approx(1.86, abs=0.01)


def test_stress_figure_labels(tmp_path, figures):
    from dolfinx_leuko.io.plots import stress_along_wall_and_cell

    x = np.linspace(-16.0, 26.0, 100)
    wall = {"x": x, "shear": 1.0 + 1e-6 * x, "normal": -10.0 + 1e-6 * x}
    s = np.linspace(0.0, 5.0, 50)
    cell = {"s": s, "x": np.linspace(-1.0, 1.0, 50), "shear": np.sin(s), "normal": np.cos(s)}
    stress_along_wall_and_cell(tmp_path / "stress.png", wall, cell, 4.0, title="drag: x")
    fig = figures["stress.png"]
    for ax in fig.axes:
        assert "(dimensionless)" in ax.get_ylabel()
        assert ax.yaxis.get_offset_text().get_text() == ""
    assert "(µm)" in fig.axes[-1].get_xlabel()
