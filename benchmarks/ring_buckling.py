"""Critical pressure of the ring under uniform external pressure (Lévy), mesh convergence.

For the scene parameters (``--set parameters.area_modulus=...`` etc.) and for a nearly
inextensible ring (E R²/B = 1e9), the critical pressure from the smallest eigenvalue of the
linearised shell problem (SLEPc) on 16 ... 256 cells, beside Lévy's 3B/R³ and the analytic
extensible value (:mod:`dolfinx_leuko.problems.ring_buckling`). Writes a table, a
convergence plot and, with ``--json``, the numbers.

    ./leuko bench ring-buckling [--cells 16 32 64 128 256] [--json FILE]
"""

import math
import sys
import time
from pathlib import Path

from mpi4py import MPI

import numpy as np

from dolfinx_leuko.geometry.ring import RingSizes, ring_mesh
from dolfinx_leuko.io import plots
from dolfinx_leuko.io.tables import provenance
from dolfinx_leuko.problems.ring_buckling import analytic_critical_pressure, critical_pressure
from dolfinx_leuko.problems.shell import Shell, ShellMaterial

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as bench  # noqa: E402


def convergence(comm, material: ShellMaterial, cells: list[int]) -> list[dict]:
    exact = analytic_critical_pressure(material.E, material.T_pre)
    rows, prev = [], None
    for n in cells:
        t0 = time.perf_counter()
        ring = ring_mesh(comm, RingSizes(coarse=2 * math.pi / n, fine=2 * math.pi / n))
        shell = Shell(ring, material, area=math.pi, rigid=True, prefix=f"buckle{n}_")
        pc, its = critical_pressure(shell, guess=exact)
        shell.destroy()
        err = abs(pc - exact)
        rows.append({"cells": n, "critical_pressure": pc, "analytic": exact, "error": err,
                     "rate": math.log2(prev / err) if prev and err > 0 else None,
                     "iterations": its, "wall_s": time.perf_counter() - t0})
        prev = err
    return rows


def main():
    ap = bench.parser(__doc__, "ring-buckling", scene=True)
    ap.add_argument("--cells", type=int, nargs="+", default=[16, 32, 64, 128, 256])
    args = bench.parse(ap)
    comm = MPI.COMM_WORLD
    # the scene's parameters (--set parameters.area_modulus=...) give the second ring
    scene = bench.load("ring-buckling", {"kind": "equilibrium"}, "ring-buckling", args.set)
    p = scene.physical()
    scale = p.bending_stiffness / p.cell_radius**3
    scene_mat = ShellMaterial(E=p.area_modulus * p.cell_radius**2 / p.bending_stiffness,
                              T_pre=0.0)
    results = {"inextensible": convergence(comm, ShellMaterial(E=1e9, T_pre=0.0), args.cells),
               "scene": convergence(comm, scene_mat, args.cells)}
    if comm.rank != 0:
        return
    fine = results["scene"][-1]
    doc = {
        "critical_pressure_dyn_cm2": fine["critical_pressure"] * scale,
        "analytic_critical_pressure_dyn_cm2": fine["analytic"] * scale,
        "levy_pressure_dyn_cm2": 3.0 * scale,
        "inextensible_critical_pressure_over_B_R3": results["inextensible"][-1][
            "critical_pressure"],
        "area_modulus_nondimensional": scene_mat.E,
        "note": "prestress T0 set to 0 here (a prestressed ring without interior pressure "
                "contracts); the analytic formula covers T0 too",
        "table": results, "provenance": provenance(),
    }
    out = Path(args.out)
    rows = [{"ring": name, **r} for name, rs in results.items() for r in rs]
    bench.write_markdown(out / "table.md", bench.table([
        ("ring", "ring"), ("cells", "cells"), ("p_c R^3/B", ("critical_pressure", ".10f")),
        ("analytic", ("analytic", ".10f")), ("error", ("error", ".2e")),
        ("rate", lambda r: f"{r['rate']:.2f}" if r["rate"] else ""),
        ("wall s", ("wall_s", ".2f"))], rows))
    print(f"critical pressure {doc['critical_pressure_dyn_cm2']:.4f} dyn/cm^2 "
          f"(Levy 3B/R^3 = {doc['levy_pressure_dyn_cm2']:.4f})")
    h = {k: (np.array([2 * math.pi / r["cells"] for r in v]), np.array([r["error"] for r in v]))
         for k, v in results.items()}
    plots.work_precision(out / "convergence.png", h, xlabel="element size h (R_c)",
                         ylabel="|p_c − p_c,exact| R³/B", title="Ring buckling: rate h⁴")
    bench.write_json(args.json, doc)


if __name__ == "__main__":
    main()
