"""Plots (matplotlib, Agg): called on rank 0 with gathered data."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def stress_along_wall_and_cell(path: Path, wall: dict, cell: dict, um: float,
                               title: str = "") -> None:
    """Shear and normal stress along the wall and the cell surface over τ_w (like Fig 5).

    The abscissa runs A (upstream wall) → B (trailing cut) → C (over the cell) → D (leading
    cut) → downstream wall, by arc length in µm.
    """
    plt = _plt()
    x = wall["x"]
    up = x <= cell["x"][0] + 1e-12
    s_up = (x[up] - cell["x"][0]) * um
    s_cell = cell["s"] * um
    s_dn = s_cell[-1] + (x[~up] - cell["x"][-1]) * um
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for a, key, name in ((ax[0], "shear", "shear stress"), (ax[1], "normal", "normal stress")):
        a.plot(s_up, wall[key][up], "C0", label="wall")
        a.plot(s_dn, wall[key][~up], "C0")
        a.plot(s_cell, cell[key], "C3", label="cell surface")
        a.set_ylabel(f"{name} / τ_w (dimensionless)")
        a.ticklabel_format(useOffset=False)
        a.axvline(0.0, color="0.7", lw=0.8)
        a.axvline(s_cell[-1], color="0.7", lw=0.8)
        a.grid(alpha=0.3)
    ax[0].legend()
    ax[1].set_xlabel("distance along wall and cell surface (µm), 0 at the trailing cut")
    ax[1].set_xlim(-30, s_cell[-1] + 30)
    if title:
        ax[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def work_precision(path: Path, series: dict[str, tuple[np.ndarray, np.ndarray]],
                   xlabel: str = "wall time (s)", ylabel: str = "error",
                   title: str = "") -> None:
    """Error against wall time, log-log, one line per series."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for name, (t, e) in series.items():
        ax.loglog(t, e, "o-", label=name)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    if title:
        ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
