"""DFG 2D-1 (Schäfer & Turek 1996): steady flow around a cylinder at Re = 20.

The exterior-flow solver (:class:`dolfinx_leuko.problems.stationary_flow.StationaryFlow`) on
the gmsh meshes of ``meshes/dfg_2d1.geo`` at several levels, P2/P1 and P3/P2, beside the same
problem solved by FreeFEM++ (``benchmarks/dfg_2d1.edp``, P2/P1) in the same run. Writes a table
(dofs, c_D, c_L, Δp, errors, wall time split into meshing / compile / assembly / solve, medians
of ``--repeat`` runs), a work-precision plot (c_D error against wall time) and, with ``--json``,
the machine-readable results. Reference values: Schäfer & Turek (1996), c_D = 5.57953523384,
c_L = 0.010618948146, Δp = 0.11752016697.

    ./leuko bench dfg-2d1 [--levels 0 1 2 3 4] [--degrees 2 3] [--repeat 3] [--json FILE]
"""

from __future__ import annotations

import json
import math
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

from mpi4py import MPI

import numpy as np
from dolfinx import fem

from dolfinx_leuko.geometry.dfg import TAGS, dfg_mesh
from dolfinx_leuko.io import plots
from dolfinx_leuko.io.tables import provenance
from dolfinx_leuko.problems.stationary_flow import StationaryFlow

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as bench  # noqa: E402

REFERENCE = {"drag_coefficient": 5.57953523384, "lift_coefficient": 0.010618948146,
             "pressure_difference": 0.11752016697}
NU, UMAX, H, DIAM, UBAR = 1e-3, 0.3, 0.41, 0.1, 0.2
EDP = Path(__file__).with_suffix(".edp")


def inflow(x):
    """u = 4 U_m y (H − y) / H², the DFG inlet profile."""
    return np.vstack([4.0 * UMAX * x[1] * (H - x[1]) / H**2, np.zeros_like(x[0])])


def point_value(p, x) -> float:
    """The value of a continuous function at a mesh vertex (the two Δp points are vertices
    of the cylinder in ``dfg_2d1.geo``), read from its dof: no point location on curved cells.
    """
    dofs = fem.locate_dofs_geometrical(
        p.function_space, lambda y: np.isclose(y[0], x[0]) & np.isclose(y[1], x[1]))
    n_owned = p.function_space.dofmap.index_map.size_local
    own = dofs[dofs < n_owned]
    comm = p.function_space.mesh.comm
    vals = comm.allgather(p.x.array[own].tolist())
    vals = [v for vs in vals for v in vs]
    if len(vals) != 1:
        raise RuntimeError(f"the point {x} is not a single mesh vertex ({len(vals)} dofs)")
    return float(vals[0])


def solve_dolfinx(level: int, degree: int, comm) -> dict:
    """One DOLFINx solve at a level; coefficients and the split of the wall time."""
    t0 = time.perf_counter()
    m = dfg_mesh(level, comm)
    t_mesh = time.perf_counter() - t0
    flow = StationaryFlow(comm, degree=degree, body_tags={"cylinder": TAGS["cylinder"]},
                          newton_pc="jacobian", prefix=f"dfg{degree}_")
    flow.set_mesh(m, mu=NU, rho=1.0, dirichlet={TAGS["inlet"]: inflow, TAGS["walls"]: None,
                                                TAGS["cylinder"]: None})
    res = flow.solve(context=f"DFG 2D-1 level {level}")
    f = flow.body_force([TAGS["cylinder"]], (0.2, 0.2))
    pa, pb = (point_value(flow.w.sub(1).collapse(), x) for x in ((0.15, 0.2), (0.25, 0.2)))
    wall = time.perf_counter() - t0
    flow.destroy()
    scale = 2.0 / (UBAR**2 * DIAM)
    return {"level": level, "degree": degree, "ndofs": flow.ndofs(),
            "drag_coefficient": scale * f["fx"], "lift_coefficient": scale * f["fy"],
            "drag_coefficient_surface": scale * f["fx_surface"],
            "pressure_difference": float(pa - pb), "mesh_s": t_mesh,
            "compile_s": res.timings.compile, "setup_s": res.timings.setup,
            "assembly_s": res.timings.assembly, "solve_s": res.timings.solve, "wall_s": wall,
            "newton_iterations": res.newton.iterations}


def solve_freefem(level: int) -> dict | None:
    """One FreeFEM++ solve (P2/P1) at a level: the last line it prints is JSON."""
    exe = shutil.which("FreeFem++")
    if exe is None or not EDP.exists():
        return None
    t0 = time.perf_counter()
    r = subprocess.run([exe, "-nw", "-v", "0", str(EDP), "-level", str(level)],
                       capture_output=True, text=True, timeout=1800)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise RuntimeError(f"FreeFem++ failed at level {level}: {r.stderr[-500:]}")
    out = json.loads(r.stdout.strip().splitlines()[-1])
    out["process_wall_s"] = wall
    return out


def errors(row: dict) -> dict:
    """Absolute errors against the reference values."""
    return {f"{k}_error": abs(row[k] - v) for k, v in REFERENCE.items() if k in row}


def median_runs(fun, repeat: int) -> dict:
    """Run ``fun`` ``repeat`` times; keep the last result with median times."""
    rows = [fun() for _ in range(repeat)]
    out = dict(rows[-1])
    for k in out:
        if k.endswith("_s"):
            out[k] = statistics.median(r[k] for r in rows)
    out["repeats"] = repeat
    return out


def time_at_error(levels: list[dict], target: float) -> float | None:
    """Wall time to reach a c_D error ``target``: log-log interpolation between levels."""
    pts = sorted((r["wall_s"], r["drag_coefficient_error"]) for r in levels)
    for (t0, e0), (t1, e1) in zip(pts[:-1], pts[1:]):
        if e0 > target >= e1:
            s = (np.log(target) - np.log(e0)) / (np.log(e1) - np.log(e0))
            return float(np.exp(np.log(t0) + s * (np.log(t1) - np.log(t0))))
    for t, e in pts:
        if e <= target:
            return t
    return None


def main():
    ap = bench.parser(__doc__, "dfg-2d1", scene=False)
    ap.add_argument("--levels", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--degrees", type=int, nargs="+", default=[2, 3])
    ap.add_argument("--peer-levels", type=int, nargs="+", default=None,
                    help="FreeFEM levels (default: --levels; its meshes are coarser at "
                         "equal level)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--target", type=float, default=1e-4, help="c_D error for the time ratio")
    ap.add_argument("--no-peer", action="store_true", help="skip FreeFEM++")
    args = bench.parse(ap)
    comm = MPI.COMM_WORLD
    out = Path(args.out)
    # compile once before timing, so that "compile" is the cost of a warm JIT cache
    solve_dolfinx(0, args.degrees[0], comm)
    results = {}
    for k in args.degrees:
        rows = []
        for lev in args.levels:
            row = median_runs(lambda lev=lev, k=k: solve_dolfinx(lev, k, comm), args.repeat)
            row.update(errors(row))
            rows.append(row)
            if comm.rank == 0:
                print(f"dolfinx P{k}/P{k - 1} level {lev}: {row['ndofs']} dofs, c_D error "
                      f"{row['drag_coefficient_error']:.2e}, {row['wall_s']:.2f} s", flush=True)
        results[k] = rows
    for rows in results.values():
        for prev, row in zip(rows[:-1], rows[1:]):
            for k in ("drag_coefficient", "lift_coefficient", "pressure_difference"):
                e0, e1 = prev[f"{k}_error"], row[f"{k}_error"]
                row[f"{k}_order"] = math.log2(e0 / e1) if e0 > 0 and e1 > 0 else None
    peer = []
    if not args.no_peer and comm.rank == 0:
        peer_levels = args.peer_levels or list(args.levels)
        for lev in peer_levels:
            row = (median_runs(lambda lev=lev: solve_freefem(lev), args.repeat)
                   if EDP.exists() else None)
            if row is None:
                break
            row.update(errors(row))
            peer.append(row)
            print(f"freefem P2/P1 level {lev}: {row['ndofs']} dofs, c_D error "
                  f"{row['drag_coefficient_error']:.2e}, {row['wall_s']:.2f} s", flush=True)
    if comm.rank != 0:
        return
    out.mkdir(parents=True, exist_ok=True)
    t_ours = time_at_error(results[2], args.target) if 2 in results else None
    t_peer = time_at_error(peer, args.target) if peer else None
    ratio = t_ours / t_peer if t_ours and t_peer else None
    doc = {"reference": REFERENCE, "target_error": args.target, "ranks": comm.size,
           "levels": results.get(2, []),
           "levels_p3": results.get(3, []),
           "peer": {"name": "freefem", "levels": peer, "time_at_target_s": t_peer,
                    "time_ratio_at_equal_error": ratio},
           "time_at_target_s": t_ours, "provenance": provenance()}
    cols = ["degree", "level", "ndofs", "drag_coefficient", "lift_coefficient",
            "pressure_difference", "drag_coefficient_error", "lift_coefficient_error",
            "pressure_difference_error", "drag_coefficient_order", "mesh_s", "compile_s",
            "assembly_s", "solve_s",
            "wall_s"]

    def cell(c):
        return lambda r: (f"{r.get(c, float('nan')):.6g}" if isinstance(r.get(c), float)
                          else str(r.get(c, "")))

    rows = ([{**r, "code": "dolfinx"} for r in results.get(2, []) + results.get(3, [])]
            + [{**r, "degree": 2, "code": "freefem"} for r in peer])
    lines = bench.table([("code", "code")] + [(c, cell(c)) for c in cols], rows)
    lines += ["", f"time to c_D error {args.target:g}: dolfinx {t_ours}, freefem {t_peer}, "
              f"ratio dolfinx/freefem = {ratio}"]
    bench.write_markdown(out / "table.md", lines)
    series = {f"dolfinx P{k}/P{k - 1}": (np.array([r["wall_s"] for r in rows]),
                                         np.array([r["drag_coefficient_error"] for r in rows]))
              for k, rows in results.items()}
    if peer:
        series["FreeFEM++ P2/P1"] = (np.array([r["wall_s"] for r in peer]),
                                     np.array([r["drag_coefficient_error"] for r in peer]))
    plots.work_precision(out / "work_precision.png", series, ylabel="|c_D − c_D,ref|",
                         title="DFG 2D-1: drag coefficient error against wall time")
    bench.write_json(args.json, doc)


if __name__ == "__main__":
    main()
