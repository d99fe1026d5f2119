"""The state diagram of a study: each scene's motion regime at its two swept values.

Every adhesion scene reports ``motion_regime`` (firm adhesion, peeling, rolling, detachment;
docs/model.md §7.4); a scene that failed is drawn as a failure, its error shortened. The
points carry the rolling velocity or t_e.
"""

from __future__ import annotations

import math
from pathlib import Path

STYLE = {"firm adhesion": ("s", "C0"), "peeling": ("D", "C1"), "rolling": ("o", "C2"),
         "detachment": ("^", "C3"), "failed": ("x", "0.3")}


def regime_of(row: dict) -> str:
    """A study row's regime ("failed" for a scene with an error)."""
    return "failed" if row.get("error") else str(row.get("motion_regime", "failed"))


def _value(row: dict, key: str) -> float | None:
    """A row's entry as a finite float, or None (missing, empty as read from a CSV, NaN)."""
    try:
        v = float(row.get(key))
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _note(row: dict) -> str:
    if row.get("error"):
        return row["error"].split(":")[0][:24]
    if "max_steps" in str(row.get("stopped", "")):
        return f"steps spent at t = {_value(row, 'end_time_s') or float('nan'):.2g} s"
    for key, text in (("rolling_velocity_um_s", "{:.2g} µm/s"),
                      ("detachment_time_s", "t_e {:.3g} s"), ("peeling_time_s", "t_p {:.3g} s")):
        v = _value(row, key)
        if v is not None:
            return text.format(v)
    return ""


def plot_states(path: Path, rows: list[dict], x: str, y: str, number, logx: bool = False,
                logy: bool = False, title: str = "", group: str | None = None) -> list[dict]:
    """``path``: the regime of every row at (x, y), one marker per regime, annotated.

    ``number(v)``: a swept value as a float (strings with units allowed); ``group``: a key
    whose values get a panel each (rows without it: the base scene's). Returns the points
    drawn: [{"x", "y", "regime", "note", "group"}].
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels: dict = {}
    for r in rows:
        key = None if group is None else r.get(group)
        panels.setdefault(None if key in (None, "") else key, []).append(r)
    keys = sorted(panels, key=lambda v: (v is not None, str(v)))
    fig, axs = plt.subplots(1, len(keys), figsize=(8.0 * len(keys), 5), squeeze=False)
    drawn = []
    for ax, key in zip(axs[0], keys):
        seen = set()
        for r in panels[key]:
            a, b = number(r.get(x)), number(r.get(y))
            if a is None or b is None:
                continue
            regime = regime_of(r)
            marker, colour = STYLE.get(regime, ("*", "k"))
            ax.scatter([a], [b], marker=marker, color=colour, s=70,
                       label=None if regime in seen else regime)
            seen.add(regime)
            note = _note(r)
            ax.annotate(note, (a, b), textcoords="offset points", xytext=(6, 5), fontsize=7)
            drawn.append({"x": a, "y": b, "regime": regime, "note": note, "group": key})
        ax.set_xscale("log" if logx else "linear")
        ax.set_yscale("log" if logy else "linear")
        ax.set_xlabel(x)
        ax.set_ylabel(y)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, title="regime", title_fontsize=8, loc="upper left",
                  bbox_to_anchor=(1.01, 1.0))  # beside the points, never over them
        if group is not None:
            ax.set_title("the base scene" if key is None else f"{group} = {key}", fontsize=9)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return drawn
