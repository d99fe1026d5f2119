"""Plots of an adhesion run: shapes (Fig 4a), time courses (Fig 9), peeling zone (Fig 8)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _times(rows, tp):
    """t0, t_p/2, t_p and the end (or t0, mid, end without t_p)."""
    t_end = rows[-1]["t_s"]
    if tp is None:
        return [("t0", 0.0), ("mid", 0.5 * t_end), ("end", t_end)]
    return [("t0", 0.0), ("t_p/2", 0.5 * tp), ("t_p", tp), ("end", t_end)]


def _nearest(snapshots, t):
    k = int(np.argmin([abs(s[0] - t) for s in snapshots]))
    return snapshots[k]


def plot_all(out: Path, rows: list[dict], snapshots: list, sim) -> dict:
    """Write shapes.png, history.png and peeling_zone.png.

    ``rows``: the history of the whole run; ``snapshots``: (t, shape, (σ, N_b, y, x)) of the
    states to draw from (at least the first and the last). Returns, per figure, the curves
    drawn: {"shapes.png": [{"label", "t", "x", "y"}, ...], "peeling_zone.png": [...]}.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    drawn: dict[str, list[dict]] = {"shapes.png": [], "peeling_zone.png": []}
    if not rows or not snapshots:
        return drawn
    R_um = sim.R * 1e4
    tp = sim.t_p
    times = _times(rows, tp)
    # shapes
    fig, ax = plt.subplots(figsize=(6.5, 5))
    for (label, t), c in zip(times, ("C0", "C1", "C3", "k")):
        tt, xs, _ = _nearest(snapshots, t)
        xc = np.vstack([xs, xs[:1]])
        lab = f"{label} = {tt:.3g} s"
        ax.plot(xc[:, 1] * R_um, xc[:, 2] * R_um, color=c, lw=1.0, label=lab)
        drawn["shapes.png"].append({"label": lab, "t": tt, "x": xc[:, 1] * R_um,
                                    "y": xc[:, 2] * R_um})
    ax.axhline(0.0, color="0.4")
    ax.set_aspect("equal")
    ax.set_xlabel("x (µm)  (flow →)")
    ax.set_ylabel("y (µm)")
    ax.legend(fontsize=8)
    ax.set_title(f"τ_w = {sim.p.wall_shear_stress:g} dyn/cm², μ_c = "
                 f"{sim.p.cytoplasm_viscosity:g} P")
    fig.tight_layout()
    fig.savefig(out / "shapes.png", dpi=120)
    plt.close(fig)
    # time courses
    t = np.array([r["t_s"] for r in rows])
    fig, axs = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    axs[0, 0].plot(t, [r["wall_contact_length_um"] for r in rows], "C2--",
                   label="touching the wall (y < L_b to 2 L_b)")
    for a, key, lab in ((axs[0, 0], "contact_length_um", "L_c (µm)"),
                        (axs[0, 1], "shape_ratio", "H_c/W_c"),
                        (axs[1, 0], "tension_zone_ratio", "δ/L_c"),
                        (axs[1, 1], "drag_force_dyn", "F_s (dyn)")):
        a.plot(t, [r[key] for r in rows])
        a.set_ylabel(lab)
        a.grid(alpha=0.3)
        if tp is not None:
            a.axvline(tp, color="C3", ls=":", lw=0.8)
    axs[0, 0].plot([], [], "C0", label="bonded (N_b ≥ N_bc)")
    axs[0, 0].legend(fontsize=8)
    for a in axs[1]:
        a.set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(out / "history.png", dpi=120)
    plt.close(fig)
    # the peeling zone: gap Y/L_b and N_b/N_b0 against x near the trailing edge
    nb0 = sim.data.initial * sim.R**2
    L_b = sim.setup.bond_length
    fig, axs = plt.subplots(2, 1, figsize=(7, 6.5), sharex=True)
    for (label, tq), c in zip(times, ("C0", "C1", "C3", "k")):
        tt, _, (s, N, y, x) = _nearest(snapshots, tq)
        bonded = N > sim.bonds.N_c
        if not bonded.any():
            continue
        x0 = x[np.flatnonzero(bonded)[0]]
        # the lower membrane near the trailing edge P_c (within 5 L_b of the wall)
        near = np.flatnonzero((x > x0 - 0.15) & (x < x0 + 0.3) & (y < 5 * L_b))
        near = near[np.argsort(x[near], kind="stable")]
        lab = f"{label} = {tt:.3g} s"
        axs[0].plot((x[near] - x0) * R_um, y[near] / L_b, color=c, label=lab)
        drawn["peeling_zone.png"].append({"label": lab, "t": tt, "x": (x[near] - x0) * R_um,
                                          "y": y[near] / L_b, "N": N[near] / nb0})
        axs[1].semilogy((x[near] - x0) * R_um, np.maximum(N[near] / nb0, 1e-6), color=c)
    axs[0].set_ylabel("Y / L_b")
    axs[1].set_ylabel("N_b / N_b0")
    axs[1].axhline(sim.p.critical_density_ratio, color="0.5", ls=":", lw=0.8)
    axs[1].set_xlabel("x − x(P_c) (µm)")
    axs[0].legend(fontsize=8)
    for a in axs:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "peeling_zone.png", dpi=120)
    plt.close(fig)
    return drawn
