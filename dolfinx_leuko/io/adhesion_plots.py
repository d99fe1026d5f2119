"""Plots of an adhesion run: shapes (Fig 4a), time courses (Fig 9), peeling zone (Fig 8).

Every axis names its quantity and unit (dimensionless ratios say so), tick labels carry no
offset (no "1e-5 + 3.825"), the peeling time t_p is a labelled line, and each figure's title
names the scene and its main parameters (τ_w, μ_c, L_c0).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

COLOURS = ("C0", "C1", "C3", "k")


def _times(rows, tp, detached=None):
    """t0, t_p/2, t_p and the end (or t0, mid, end without t_p).

    The end is labelled t_e if the cell came off.
    """
    t_end = rows[-1]["t_s"]
    end = "end" if detached is None else "t_e"
    if tp is None:
        return [("t0", 0.0), ("mid", 0.5 * t_end), (end, t_end)]
    return [("t0", 0.0), ("t_p/2", 0.5 * tp), ("t_p", tp), (end, t_end)]


def _nearest(snapshots, t):
    k = int(np.argmin([abs(s[0] - t) for s in snapshots]))
    return snapshots[k]


def title_of(sim, name: str | None = None) -> str:
    """The scene and its main parameters, for a figure's title.

    ``name: τ_w = 6 dyn/cm², μ_c = 100 P, L_c0 = 2 µm`` (a flow onset: ``τ_w = 1 → 6 dyn/cm²``).
    """
    p = sim.p
    cfg = getattr(sim, "cfg", None)  # the scene's resolved tables (a bare state has none)
    onset, lc = (getattr(cfg, k, None) for k in ("onset_from", "contact_length"))
    tau = f"{p.wall_shear_stress:g}"
    if onset is not None:
        tau = f"{onset:g} → {tau}"
    text = f"τ_w = {tau} dyn/cm², μ_c = {p.cytoplasm_viscosity:g} P"
    if lc is not None:
        text += f", L_c0 = {lc * 1e4:g} µm"
    return f"adhesion scene '{name}': {text}" if name else text


def plain_ticks(ax) -> None:
    """Tick labels without an offset or a common power (the numbers as they are)."""
    for axis in (ax.xaxis, ax.yaxis):
        fmt = axis.get_major_formatter()
        if hasattr(fmt, "set_useOffset"):
            fmt.set_useOffset(False)


def _tp_line(ax, tp, label: bool = True) -> None:
    """The peeling time as a dotted vertical line, labelled ``t_p`` at the top of the axis."""
    ax.axvline(tp, color="C3", ls=":", lw=1.0)
    if label:
        ax.text(tp, 0.98, f" t_p = {tp:.3g} s", color="C3", fontsize=8, va="top",
                ha="left", transform=ax.get_xaxis_transform())


def _save(fig, path: Path) -> None:
    """Lay the figure out, write it at 120 dpi and close it."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_all(out: Path, rows: list[dict], snapshots: list, sim,
             title: str | None = None) -> dict:
    """Write shapes.png, history.png, peeling_zone.png and (with the motion columns) motion.png.

    ``rows``: the history of the whole run; ``snapshots``: (t, shape, (σ, N_b, y, x)) of the
    states to draw from (at least the first and the last); ``title``: the scene and its
    parameters (:func:`title_of`). Returns, per figure, what it drew: {"shapes.png":
    [{"label", "t", "x", "y"}, ...], "peeling_zone.png": [...], "history.png": [{"label",
    "xlabel", "ylabel"}, ...] (one per panel)}.
    """
    import matplotlib

    matplotlib.use("Agg")

    drawn: dict[str, list[dict]] = {"shapes.png": [], "peeling_zone.png": [],
                                    "history.png": []}
    if not rows or not snapshots:
        return drawn
    title = title or title_of(sim)
    times = _times(rows, sim.t_p, sim.detached)
    drawn["shapes.png"] = _plot_shapes(out / "shapes.png", snapshots, sim, times, title)
    drawn["history.png"] = _plot_history(out / "history.png", rows, sim.t_p, title)
    drawn["peeling_zone.png"] = _plot_peeling_zone(out / "peeling_zone.png", snapshots,
                                                   sim, times, title)
    if "centroid_x_um" in rows[0]:
        drawn["motion.png"] = _plot_motion(out / "motion.png", rows, sim.t_p, title,
                                           sim.R * 1e4)
    return drawn


def _smooth(t: np.ndarray, f: np.ndarray, window: float) -> np.ndarray:
    """The mean of f over the records within ``window``/2 of each time (NaN ignored)."""
    out = np.full_like(f, np.nan)
    ok = np.isfinite(f)
    for k, tk in enumerate(t):
        inside = ok & (np.abs(t - tk) <= 0.5 * window)
        if inside.any():
            out[k] = f[inside].mean()
    return out


def _plot_motion(path: Path, rows: list[dict], tp, title: str, radius_um: float) -> list[dict]:
    """Positions along the wall and velocities against time; returns one entry a panel.

    Positions: the centroid, P_c and the leading edge (where N_b crosses N_bc). Velocities:
    V_p of eq 11 at P_c (0 before t_p), the measured speeds of P_c and of the centroid, and
    −R_c dθ/dt (``radius_um``: the speed of a membrane treadmilling without slip at the
    measured rotation rate, as the summary's rolling fraction), each averaged over a fiftieth
    of the run (P_c moves by whole shell elements).
    """
    import matplotlib.pyplot as plt

    t = np.array([r["t_s"] for r in rows])
    col = lambda k: np.array([float(r[k]) for r in rows])  # noqa: E731
    fig, axs = plt.subplots(2, 1, figsize=(7.5, 7), sharex=True)
    for key, lab, c in (("centroid_x_um", "centroid", "C0"),
                        ("trailing_edge_x_um", "trailing edge P_c", "C3"),
                        ("leading_edge_x_um", "leading edge", "C2")):
        axs[0].plot(t, col(key), c, label=lab)
    axs[0].set_ylabel("position x along the wall (µm)")
    window = max(t[-1] - t[0], 1e-300) / 50.0
    rate = col("rotation_rate_deg_s")
    curves = []
    for f, lab, c in ((col("peeling_velocity_um_s"), "V_p, eq 11 at P_c", "C1"),
                      (_smooth(t, col("trailing_edge_speed_um_s"), window),
                       "dP_c/dt (measured)", "C3"),
                      (_smooth(t, col("centroid_speed_um_s"), window),
                       "centroid speed (measured)", "C0"),
                      (_smooth(t, -np.radians(rate) * radius_um, window),
                       "−R_c dθ/dt (rolling)", "C4")):
        axs[1].plot(t, f, c, label=lab)
        curves.append(f)
    _clip_runaway(axs[1], t, curves)
    axs[1].set_ylabel("velocity (µm/s)")
    axs[1].set_xlabel("time t (s)")
    drawn = []
    for a in axs:
        a.grid(alpha=0.3)
        plain_ticks(a)
        if tp is not None:
            _tp_line(a, tp)
        a.legend(fontsize=8)
        drawn.append({"ylabel": a.get_ylabel(), "xlabel": "time t (s)"})
    fig.suptitle(title, fontsize=10)
    _save(fig, path)
    return drawn


def _clip_runaway(ax, t: np.ndarray, curves: list[np.ndarray]) -> None:
    """Velocity limits from the run before its last ``RUNAWAY``, a note giving the peak beyond.

    The last bonds' runaway before t_e (speeds of mm/s over microseconds) would flatten the
    rest of the curves.
    """
    from dolfinx_leuko.physics.motion import RUNAWAY

    early = t <= t[0] + (1.0 - RUNAWAY) * (t[-1] - t[0])
    vals = np.concatenate([f[early] for f in curves])
    every = np.concatenate(curves)
    vals, every = vals[np.isfinite(vals)], every[np.isfinite(every)]
    if not vals.size or not every.size:
        return
    lo, hi = float(vals.min()), float(vals.max())
    if every.min() >= lo and every.max() <= hi:
        return
    pad = 0.15 * max(hi - lo, 1e-12)
    ax.set_ylim(lo - pad, hi + pad)
    peak = float(every[np.argmax(np.abs(every))])
    ax.text(0.99, 0.02, f"off scale at the end: up to {peak:.3g} µm/s", transform=ax.transAxes,
            ha="right", va="bottom", fontsize=7, color="0.3")


def _plot_shapes(path: Path, snapshots: list, sim, times, title: str) -> list[dict]:
    """The membrane at each of ``times`` (Fig 4a); returns what each curve drew."""
    import matplotlib.pyplot as plt

    R_um = sim.R * 1e4
    drawn = []
    fig, ax = plt.subplots(figsize=(6.5, 5.2))
    for (label, t), c in zip(times, COLOURS):
        tt, xs, _ = _nearest(snapshots, t)
        xc = np.vstack([xs, xs[:1]])
        lab = f"{label} = {tt:.3g} s"
        ax.plot(xc[:, 1] * R_um, xc[:, 2] * R_um, color=c, lw=1.0, label=lab)
        drawn.append({"label": lab, "t": tt, "x": xc[:, 1] * R_um, "y": xc[:, 2] * R_um})
    ax.axhline(0.0, color="0.4")
    ax.set_aspect("equal")
    ax.set_xlabel("x along the wall (µm), flow →")
    ax.set_ylabel("y above the wall (µm)")
    plain_ticks(ax)
    ax.legend(fontsize=8, title="the membrane at", title_fontsize=8)
    ax.set_title(title, fontsize=9)
    _save(fig, path)
    return drawn


def _plot_history(path: Path, rows: list[dict], tp, title: str) -> list[dict]:
    """The time courses of L_c, H_c/W_c, δ/L_c and F_s (Fig 9); returns one entry a panel."""
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    drawn = []
    t = np.array([r["t_s"] for r in rows])
    fig, axs = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    axs[0, 0].plot(t, [r["wall_contact_length_um"] for r in rows], "C2--",
                   label="touching the wall (y < L_b to 2 L_b)")
    panels = ((axs[0, 0], "contact_length_um", 1.0, "contact length L_c (µm)"),
              (axs[0, 1], "shape_ratio", 1.0, "shape ratio H_c/W_c (dimensionless)"),
              (axs[1, 0], "tension_zone_ratio", 1.0, "peeling zone δ/L_c (dimensionless)"),
              (axs[1, 1], "drag_force_dyn", 1e-5, "drag force F_s (10⁻⁵ dyn)"))
    for a, key, unit, lab in panels:
        a.plot(t, [r[key] / unit for r in rows], "C0")
        a.set_ylabel(lab)
        a.grid(alpha=0.3)
        plain_ticks(a)
        if tp is not None:
            _tp_line(a, tp)
        drawn.append({"label": key, "ylabel": lab, "xlabel": "time t (s)"})
    axs[0, 0].plot([], [], "C0", label="bonded (N_b ≥ N_bc)")
    if tp is not None:
        axs[0, 0].plot([], [], color="C3", ls=":", label="peeling time t_p")
    axs[0, 0].legend(fontsize=8)
    for a in axs[1]:
        a.set_xlabel("time t (s)")
        a.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(6))
    fig.suptitle(title, fontsize=10)
    _save(fig, path)
    return drawn


def _plot_peeling_zone(path: Path, snapshots: list, sim, times, title: str) -> list[dict]:
    """The gap Y/L_b and N_b/N_b0 against x near the trailing edge P_c (Fig 8).

    Returns what each curve drew (a state without bonds draws none).
    """
    import matplotlib.pyplot as plt

    R_um = sim.R * 1e4
    nb0 = sim.data.initial * sim.R**2
    L_b = sim.setup.bond_length
    drawn = []
    fig, axs = plt.subplots(2, 1, figsize=(7, 6.8), sharex=True)
    for (label, tq), c in zip(times, COLOURS):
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
        axs[1].semilogy((x[near] - x0) * R_um, np.maximum(N[near] / nb0, 1e-6), color=c)
        drawn.append({"label": lab, "t": tt, "x": (x[near] - x0) * R_um,
                      "y": y[near] / L_b, "N": N[near] / nb0})
    axs[0].set_ylabel("membrane height Y/L_b (dimensionless)")
    axs[1].set_ylabel("bond density N_b/N_b0 (dimensionless)")
    axs[1].axhline(sim.p.critical_density_ratio, color="0.5", ls=":", lw=0.8,
                   label=f"N_bc/N_b0 = {sim.p.critical_density_ratio:g}")
    axs[1].legend(fontsize=8, loc="lower right")
    axs[1].set_xlabel("x − x(P_c): distance from the trailing edge P_c (µm)")
    axs[0].legend(fontsize=8, title="the lower membrane at", title_fontsize=8)
    for a in axs:
        a.grid(alpha=0.3)
    plain_ticks(axs[0])
    fig.suptitle(title, fontsize=10)
    _save(fig, path)
    return drawn
