"""Studies on MPI sub-communicators: 4 drag scenes on 1 rank against 2, side by side.

    ./leuko bench study-speedup [--repeat 3] [--level 3] [--out DIR]

Alternates ``study`` runs on 1 and 2 ranks ``--repeat`` times and reports the medians and
their ratio (wall time of the whole command, start-up included).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

STUDY = """name = "speed"
[base]
kind = "drag"
[base.shape]
type = "cap"
[base.mesh]
level = {level}
[sweep]
"parameters.wall_shear_stress" = [3.0, 5.0, 7.0, 9.0]
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--level", type=int, default=3)
    ap.add_argument("--out", default="results/bench-study-speedup")
    ap.add_argument("--set", action="append", default=[])
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    study = out / "speed.toml"
    study.write_text(STUDY.format(level=args.level))
    times: dict[int, list[float]] = {1: [], 2: []}
    for k in range(args.repeat):
        for n in (1, 2):
            cmd = ["mpirun", "-n", str(n), sys.executable, "-m", "dolfinx_leuko", "study",
                   str(study), "--out", str(out / f"np{n}")]
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True)
            times[n].append(time.perf_counter() - t0)
            print(f"bench study-speedup: run {k + 1}, {n} rank(s): {times[n][-1]:.1f} s",
                  flush=True)
    m1, m2 = statistics.median(times[1]), statistics.median(times[2])
    ratios = [a / b for a, b in zip(times[1], times[2])]
    line = (f"medians {m1:.1f} s (1 rank) and {m2:.1f} s (2 ranks): speedup {m1 / m2:.2f}x; "
            f"median of the pairwise ratios {statistics.median(ratios):.2f}x")
    (out / "speedup.md").write_text(line + "\n")
    print(f"bench study-speedup: {line}")


if __name__ == "__main__":
    main()
