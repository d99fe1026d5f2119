"""``./leuko fit DATA.csv``: parameters from measured L_c(t) (and H_c/W_c(t)), least squares.

The data file has a column ``t_s`` and one or both of ``contact_length_um`` (the length of the
cell in contact with the wall, as seen in the video: compared with the model's
``wall_contact_length_um``) and ``shape_ratio`` (H_c/W_c). Each evaluation of the model is an
adhesion run to the last data time with the trial parameters; the residuals are the relative
misfits at the data times. The parameters are fitted in log space (positive, scale-free)
within their validated ranges by ``scipy.optimize.least_squares``; the uncertainty is the
Gauss–Newton covariance s² (JᵀJ)⁻¹ (s² the residual variance), given as a relative standard
error and a correlation matrix. A parameter that the data cannot determine shows up as a
large standard error, and the report says so.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from mpi4py import MPI

import numpy as np

OBSERVABLES = {"contact_length_um": "wall_contact_length_um", "shape_ratio": "shape_ratio"}


@dataclass
class Data:
    """Measured time courses: times (s) and observables at those times."""

    t: np.ndarray
    values: dict[str, np.ndarray]

    @classmethod
    def read(cls, path: Path) -> Data:
        """Read a CSV (``#`` comments allowed) with ``t_s`` and the observables."""
        from dolfinx_leuko.scene import SceneError

        with open(path) as f:
            rows = list(csv.DictReader(line for line in f if not line.startswith("#")))
        if not rows or "t_s" not in rows[0]:
            raise SceneError(f"{path}: needs a column t_s and at least one of "
                             f"{', '.join(OBSERVABLES)}")
        cols = [c for c in OBSERVABLES if c in rows[0]]
        if not cols:
            raise SceneError(f"{path}: no observable column (allowed: {', '.join(OBSERVABLES)})")
        t = np.array([float(r["t_s"]) for r in rows])
        if np.any(np.diff(t) <= 0) or t[0] < 0:
            raise SceneError(f"{path}: t_s must increase from t >= 0")
        return cls(t, {c: np.array([float(r[c]) for r in rows]) for c in cols})


@dataclass
class FitResult:
    """The estimate, its uncertainty and the path of the optimiser."""

    names: list[str]
    start: np.ndarray
    estimate: np.ndarray
    relative_error: np.ndarray
    correlation: np.ndarray
    cost: float
    evaluations: int
    history: list = field(default_factory=list)
    identifiable: list = field(default_factory=list)

    def as_dict(self) -> dict:
        """For fit.json."""
        return {"parameters": self.names, "start": self.start.tolist(),
                "estimate": self.estimate.tolist(),
                "relative_standard_error": self.relative_error.tolist(),
                "correlation": self.correlation.tolist(), "cost": self.cost,
                "evaluations": self.evaluations, "identifiable": self.identifiable,
                "history": self.history}


def least_squares_fit(residuals: Callable[[np.ndarray], np.ndarray], names: list[str],
                      start: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                      max_evaluations: int = 40, diff_step: float = 0.02,
                      identifiable_below: float = 0.25) -> FitResult:
    """Minimise ‖residuals(θ)‖² over θ in log space within [lower, upper].

    ``identifiable_below``: a parameter whose relative standard error exceeds this is
    reported as not determined by the data.
    """
    from scipy.optimize import least_squares

    history = []

    def f(z):
        theta = np.exp(z)
        r = residuals(theta)
        history.append({"theta": theta.tolist(), "cost": float(0.5 * r @ r)})
        return r

    res = least_squares(f, np.log(start), bounds=(np.log(lower), np.log(upper)),
                        diff_step=diff_step, x_scale=1.0, max_nfev=max_evaluations,
                        method="trf")
    J = res.jac
    m, n = J.shape
    s2 = float(res.fun @ res.fun) / max(m - n, 1)
    try:
        cov = np.linalg.inv(J.T @ J) * s2
    except np.linalg.LinAlgError:
        cov = np.full((n, n), np.inf)
    err = np.sqrt(np.abs(np.diag(cov)))  # standard error of ln θ = relative error of θ
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(err, err)
    return FitResult(names, np.asarray(start, float), np.exp(res.x), err, corr,
                     float(res.cost), int(res.nfev), history,
                     [bool(e < identifiable_below) for e in err])


def adhesion_model(base: dict, names: list[str], data: Data, out: Path, comm,
                   overrides: list[str] | None = None) -> Callable[[np.ndarray], np.ndarray]:
    """Residuals of adhesion runs against ``data`` as a function of the parameters."""
    from dolfinx_leuko.runners import adhesion
    from dolfinx_leuko.scene import apply_overrides, load_scene_data

    count = {"n": 0}

    def residuals(theta: np.ndarray) -> np.ndarray:
        count["n"] += 1
        d = apply_overrides(base, list(overrides or []) + [
            f"parameters.{k}={float(v)!r}" for k, v in zip(names, theta)] + [
            f'time.end="{float(data.t[-1]) * 1.0001:.9g} s"', 'time.fields_every="1e4 s"'])
        d["name"] = f"fit-{count['n']:03d}"
        scene = load_scene_data(d, "fit")
        folder = out / "runs" / d["name"]
        summary = adhesion.run(scene, folder, comm)
        rows = comm.bcast(_history(folder) if comm.rank == 0 else None, root=0)
        t = np.array([r["t_s"] for r in rows])
        parts = []
        for col, values in data.values.items():
            model = np.interp(data.t, t, [r[OBSERVABLES[col]] for r in rows])
            if summary.get("stopped") and t[-1] < data.t[-1]:
                model = np.where(data.t > t[-1], np.nan, model)
            parts.append((model - values) / np.abs(values))
        r = np.concatenate(parts)
        return np.where(np.isfinite(r), r, 10.0)  # a failed run: a large misfit

    return residuals


def _history(folder: Path) -> list[dict]:
    with open(folder / "history.csv") as f:
        return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]


def run_fit(data_path: Path, names: list[str], out: Path, scene_path: Path | None = None,
            start: list[float] | None = None, overrides: list[str] | None = None,
            max_evaluations: int = 40, comm=MPI.COMM_WORLD) -> FitResult:
    """The ``fit`` command: read, fit, write fit.json and fit.png."""
    from dolfinx_leuko.params import REGISTRY
    from dolfinx_leuko.scene import DEFAULT_SCENE, SceneError, apply_overrides, read_toml

    data = Data.read(data_path)
    scene_path = Path(scene_path or DEFAULT_SCENE)
    base = apply_overrides(read_toml(scene_path, "scene"), overrides or [])
    for n in names:
        if n not in REGISTRY:
            raise SceneError(f"fit: unknown parameter '{n}' (see ./leuko python -m "
                             f"dolfinx_leuko params)")
    from dolfinx_leuko.scene import load_scene_data

    p = load_scene_data(dict(base), str(scene_path)).physical()
    x0 = np.array(start if start else [p.values[n] for n in names], dtype=float)
    lo = np.array([max(REGISTRY[n].low, 1e-300) for n in names])
    hi = np.array([REGISTRY[n].high for n in names])
    if np.any(x0 <= lo) or np.any(x0 >= hi):
        raise SceneError(f"fit: start {x0.tolist()} outside the validated ranges "
                         f"{list(zip(lo.tolist(), hi.tolist()))}")
    model = adhesion_model(base, names, data, out, comm)
    res = least_squares_fit(model, names, x0, lo, hi, max_evaluations)
    if comm.rank == 0:
        out.mkdir(parents=True, exist_ok=True)
        (out / "fit.json").write_text(json.dumps(res.as_dict(), indent=2))
        _plot(out, data, res)
    return res


def _plot(out: Path, data: Data, res: FitResult) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = sorted((out / "runs").glob("fit-*"))
    first, last = (runs[0], runs[-1]) if runs else (None, None)
    fig, axes = plt.subplots(1, len(data.values), figsize=(5.5 * len(data.values), 4),
                             squeeze=False)
    for ax, (col, values) in zip(axes[0], data.values.items()):
        ax.plot(data.t, values, "ko", ms=3, label="data")
        for folder, style, lab in ((first, "C1--", "start"), (last, "C0-", "last run")):
            if folder is not None and (folder / "history.csv").exists():
                h = _history(folder)
                ax.plot([r["t_s"] for r in h], [r[OBSERVABLES[col]] for r in h], style,
                        label=lab)
        ax.set_xlabel("t (s)")
        ax.set_ylabel(col)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    est = ", ".join(f"{n} = {v:.4g} (± {100 * e:.1f} %)" for n, v, e in
                    zip(res.names, res.estimate, res.relative_error))
    fig.suptitle(est, fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "fit.png", dpi=110)
    plt.close(fig)


def report_line(res: FitResult) -> str:
    """One line per parameter: estimate, relative standard error, identifiable or not."""
    return "; ".join(
        f"{n} = {v:.4g} ± {100 * e:.1f} %" + ("" if ok else " (not determined by these data)")
        for n, v, e, ok in zip(res.names, res.estimate, res.relative_error, res.identifiable)
        if math.isfinite(v))
