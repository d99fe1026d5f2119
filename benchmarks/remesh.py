"""Successive exterior-flow solves on slightly moved shapes: recompilation, memory, time.

The coupled model remeshes the exterior flow whenever the cell has moved. This runs N solves
of the Table 1 cap with the contact length growing from 2 to 2.5 µm (a new gmsh mesh each
time) and records the time per solve, the resident memory and the JIT compilations.

    ./leuko bench remesh [--solves 50] [--level 1] [--json FILE]
"""

import json
import sys
import time
from pathlib import Path

from mpi4py import MPI

import dolfinx.jit
import numpy as np

from dolfinx_leuko.geometry import shapes
from dolfinx_leuko.geometry.channel import ChannelSizes
from dolfinx_leuko.io.tables import provenance
from dolfinx_leuko.params import make_parameters
from dolfinx_leuko.problems.exterior_flow import ExteriorFlow

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as bench  # noqa: E402

JIT_CALLS = [0]
_jit = dolfinx.jit.ffcx_jit


def _counting_jit(*a, **k):
    JIT_CALLS[0] += 1
    return _jit(*a, **k)


dolfinx.jit.ffcx_jit = _counting_jit
import dolfinx.fem.forms  # noqa: E402

dolfinx.fem.forms.jit.ffcx_jit = _counting_jit


def rss_mb() -> float:
    """Resident set size of this process, MB (from /proc/self/statm)."""
    pages = int(Path("/proc/self/statm").read_text().split()[1])
    return pages * 4096 / 1e6


def main():
    ap = bench.parser(__doc__, "remesh", scene=False)
    ap.add_argument("--solves", type=int, default=50)
    ap.add_argument("--level", type=int, default=1)
    args = bench.parse(ap)
    comm = MPI.COMM_WORLD
    p = make_parameters()
    R = p.cell_radius * 1e4
    sizes = ChannelSizes(wedge=0.01).refined(2.0**args.level)
    flow = ExteriorFlow(comm, p, sizes=sizes)
    rows = []
    for i, lc in enumerate(np.linspace(2.0, 2.5, args.solves)):
        jit0 = JIT_CALLS[0]
        t0 = time.perf_counter()
        r = flow.solve(shapes.cap(lc / R, 0.01), tables=False)
        dt = time.perf_counter() - t0
        rows.append({"solve": i + 1, "contact_length_um": lc, "fx": r.fx, "seconds": dt,
                     "mesh_s": r.mesh_seconds, "rss_mb": comm.allreduce(rss_mb(), op=MPI.MAX),
                     "jit_calls": JIT_CALLS[0] - jit0, "ndofs": r.ndofs})
    if comm.rank != 0:
        return
    times = np.array([r["seconds"] for r in rows])
    rss = np.array([r["rss_mb"] for r in rows])
    n10 = min(9, len(rows) - 1)
    summary = {
        "solves": len(rows), "ndofs": rows[-1]["ndofs"], "ranks": comm.size,
        "jit_calls_after_first": int(sum(r["jit_calls"] for r in rows[1:])),
        "median_seconds_per_solve": float(np.median(times[1:])),
        "first_solve_seconds": float(times[0]),
        "rss_mb_solve_10": float(rss[n10]), "rss_mb_last": float(rss[-1]),
        "rss_growth_10_to_last": float(rss[-1] / rss[n10] - 1.0),
        "provenance": provenance(),
    }
    bench.write_markdown(Path(args.out) / "table.md", bench.table([
        ("solve", "solve"), ("L_c (um)", ("contact_length_um", ".4f")),
        ("F_s/(tau_w R_c)", ("fx", ".6f")), ("s", ("seconds", ".3f")),
        ("mesh s", ("mesh_s", ".3f")), ("RSS MB", ("rss_mb", ".1f")),
        ("JIT calls", "jit_calls")], rows), echo=False)
    print(json.dumps(summary, indent=2))
    bench.write_json(args.json, {**summary, "rows": rows})


if __name__ == "__main__":
    main()
