"""Studies on MPI sub-communicators: 4 drag scenes on 1 rank against 2, side by side.

    ./leuko bench study-speedup [--repeat 3] [--level 3] [--out DIR] [--set key=value ...]

``--set`` goes to each ``study`` command (it changes the study's base scene).

Alternates ``study`` runs on 1 and 2 ranks ``--repeat`` times and reports the medians and
their ratio (wall time of the whole command, start-up included).
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as bench  # noqa: E402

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
    ap = bench.parser(__doc__, "study-speedup", scene=True)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--level", type=int, default=3)
    args = bench.parse(ap)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    study = out / "speed.toml"
    study.write_text(STUDY.format(level=args.level))
    sets = [a for item in args.set for a in ("--set", item)]  # the study's base scene
    check = subprocess.run([sys.executable, "-m", "dolfinx_leuko", "study", str(study),
                            "--dry-run", *sets], capture_output=True, text=True)
    if check.returncode != 0:  # a --set the study refuses: its one-line message
        sys.stderr.write(check.stderr)
        raise SystemExit(check.returncode)
    times: dict[int, list[float]] = {1: [], 2: []}
    for k in range(args.repeat):
        for n in (1, 2):
            cmd = ["mpirun", "-n", str(n), sys.executable, "-m", "dolfinx_leuko", "study",
                   str(study), "--out", str(out / f"np{n}")]
            cmd += sets
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True)
            times[n].append(time.perf_counter() - t0)
            print(f"bench study-speedup: run {k + 1}, {n} rank(s): {times[n][-1]:.1f} s",
                  flush=True)
    m1, m2 = statistics.median(times[1]), statistics.median(times[2])
    ratios = [a / b for a, b in zip(times[1], times[2])]
    line = (f"medians {m1:.1f} s (1 rank) and {m2:.1f} s (2 ranks): speedup {m1 / m2:.2f}x; "
            f"median of the pairwise ratios {statistics.median(ratios):.2f}x")
    bench.write_markdown(out / "speedup.md", [line], echo=False)
    bench.write_json(args.json, {"seconds": times, "median_1_rank_s": m1, "median_2_ranks_s": m2,
                                 "speedup": m1 / m2, "median_ratio": statistics.median(ratios)})
    print(f"bench study-speedup: {line}")


if __name__ == "__main__":
    main()
