"""Time per Newton iteration of the shell (block assembly + MUMPS solve) against mesh size.

A geometrically nonlinear load case (mode-2 normal load of 1.5 B/R³ on the Table 1 ring,
area kept) on 250 ... 4000 cells; median of ``--repeat`` solves after a warm-up (so the JIT
cache and the compiled forms are warm), split into assembly and solve.

    ./leuko bench shell-newton [--cells 250 1000 4000] [--repeat 5] [--json FILE]
"""

import math
import statistics
import sys
import time
from pathlib import Path

from mpi4py import MPI

import numpy as np

from dolfinx_leuko.geometry.ring import RingSizes, ring_mesh
from dolfinx_leuko.io.tables import provenance
from dolfinx_leuko.problems.shell import Shell, ShellMaterial

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as bench  # noqa: E402


def one(comm, n, q0=1.5):
    ring = ring_mesh(comm, RingSizes(coarse=2 * math.pi / n, fine=2 * math.pi / n))
    sh = Shell(ring, ShellMaterial(E=16.7, T_pre=4.87), area=2.79, rigid=True,
               prefix=f"sn{n}_")
    lam = math.sqrt(2.79 / math.pi)
    T = 4.87 + 16.7 * (lam - 1)
    sh.set_uniform_state(lam, T, T / lam)
    V = sh.fields["traction_n"].function_space
    sh.fields["traction_n"].x.array[:] = q0 * np.cos(2 * (sh.sigma(V) - math.pi / 2))
    t0 = time.perf_counter()
    res = sh.solve()
    wall = time.perf_counter() - t0
    sh.destroy()
    its = max(1, res.iterations)
    return {"cells": n, "iterations": res.iterations, "wall_s": wall,
            "ms_per_iteration": 1e3 * wall / its,
            "assembly_ms_per_iteration": 1e3 * res.assembly_s / its,
            "solve_ms_per_iteration": 1e3 * res.solve_s / its}


def main():
    ap = bench.parser(__doc__, "shell-newton", scene=False)
    ap.add_argument("--cells", type=int, nargs="+", default=[250, 1000, 4000])
    ap.add_argument("--repeat", type=int, default=5)
    args = bench.parse(ap)
    comm = MPI.COMM_WORLD
    one(comm, 64)  # warm-up: compile the forms once
    rows = []
    for n in args.cells:
        runs = [one(comm, n) for _ in range(args.repeat)]
        row = dict(runs[-1])
        for k in row:
            if k.endswith("_s") or k.endswith("iteration"):
                row[k] = statistics.median(r[k] for r in runs)
        rows.append(row)
    if comm.rank != 0:
        return
    bench.write_markdown(Path(args.out) / "table.md", bench.table([
        ("cells", "cells"), ("Newton its", "iterations"),
        ("ms/iteration", ("ms_per_iteration", ".2f")),
        ("assembly ms", ("assembly_ms_per_iteration", ".2f")),
        ("solve ms", ("solve_ms_per_iteration", ".2f"))], rows))
    bench.write_json(args.json, {"rows": rows, "ranks": comm.size, "repeat": args.repeat,
                                 "provenance": provenance()})


if __name__ == "__main__":
    main()
