"""Critical pressure of the ring under uniform external pressure (Lévy), mesh convergence.

For the scene parameters (``--set parameters.area_modulus=...`` etc.) and for a nearly
inextensible ring (E R²/B = 1e9), the critical pressure from the smallest eigenvalue of the
linearised shell problem (SLEPc) on 16 ... 256 cells, beside Lévy's 3B/R³ and the analytic
extensible value (:mod:`dolfinx_leuko.problems.ring_buckling`). Writes a table, a
convergence plot and, with ``--json``, the numbers.

    ./leuko bench ring-buckling [--cells 16 32 64 128 256] [--json FILE]
"""

import argparse
import json
import math
import time
from pathlib import Path

from mpi4py import MPI

import numpy as np

from dolfinx_leuko.geometry.ring import RingSizes, ring_mesh
from dolfinx_leuko.io import plots
from dolfinx_leuko.io.tables import provenance
from dolfinx_leuko.problems.ring_buckling import analytic_critical_pressure, critical_pressure
from dolfinx_leuko.problems.shell import Shell, ShellMaterial
from dolfinx_leuko.scene import SceneError, apply_overrides, load_scene_data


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
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, nargs="+", default=[16, 32, 64, 128, 256])
    ap.add_argument("--json")
    ap.add_argument("--out", default="results/bench-ring-buckling")
    ap.add_argument("--set", action="append", default=[])
    args = ap.parse_args()
    comm = MPI.COMM_WORLD
    try:
        scene = load_scene_data(apply_overrides({"kind": "equilibrium"}, args.set),
                                "ring-buckling")
    except SceneError as e:
        if comm.rank == 0:
            print(f"leuko: error: {e}")
        raise SystemExit(2) from None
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
    out.mkdir(parents=True, exist_ok=True)
    lines = ["| ring | cells | p_c R^3/B | analytic | error | rate | wall s |",
             "|---|---|---|---|---|---|---|"]
    for name, rows in results.items():
        for r in rows:
            rate = f"{r['rate']:.2f}" if r["rate"] else ""
            lines.append(f"| {name} | {r['cells']} | {r['critical_pressure']:.10f} | "
                         f"{r['analytic']:.10f} | {r['error']:.2e} | {rate} | "
                         f"{r['wall_s']:.2f} |")
    (out / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"critical pressure {doc['critical_pressure_dyn_cm2']:.4f} dyn/cm^2 "
          f"(Levy 3B/R^3 = {doc['levy_pressure_dyn_cm2']:.4f})")
    h = {k: (np.array([2 * math.pi / r["cells"] for r in v]), np.array([r["error"] for r in v]))
         for k, v in results.items()}
    plots.work_precision(out / "convergence.png", h, xlabel="element size h (R_c)",
                         ylabel="|p_c − p_c,exact| R³/B", title="Ring buckling: rate h⁴")
    if args.json:
        Path(args.json).write_text(json.dumps(doc, indent=2) + "\n")


if __name__ == "__main__":
    main()
