"""Fit recovery on synthetic data: L_c(t) and H_c/W_c(t) computed by the code, 2 % noise.

    ./leuko bench fit [--out DIR] [--params cytoplasm_viscosity,bending_stiffness]
                      [--set key=value ...]  (applied to the data's scene and the fit's)

The data come from an adhesion run at the true parameters: a flow onset (the t0 equilibrium
under 1 dyn/cm², the flow stepped to 6 dyn/cm² at t0+; ``time.onset_from``), in a coarse
variant of the default scene (1.5 µm contact, 40 nm shell elements), to 0.6 s (before t_p),
sampled every 0.03 s with 2 % Gaussian noise (seed 1); the fit starts 2× off. In the paper's
t0 (the cell already in equilibrium with the flow) μ_c is not determined by L_c(t): the shape
hardly changes before t_p. After a flow onset the cell creeps on the viscous time μ_c R_c³/B.
Writes the data, ``fit.json``, ``fit.png``, ``recovery.md`` and ``recovery.json`` (truth,
start, estimate, deviation) and a line with the recovered values and their errors.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

from mpi4py import MPI

import numpy as np

from dolfinx_leuko.fit import report_line, run_fit
from dolfinx_leuko.scene import SceneError, load_scene

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as bench  # noqa: E402

END = 0.6  # s
COARSE = ['shape.contact_length="1.5 um"', 'mesh.edge="40 nm"', 'mesh.margin="0.3 um"',
          'time.first_step="2e-4 s"', "time.max_log_change=0.3", f'time.end="{END} s"',
          'time.onset_from="1 dyn/cm**2"', 'time.fields_every="1e4 s"']


def main() -> None:
    ap = bench.parser(__doc__, "fit", scene=True)
    ap.add_argument("--params", default="cytoplasm_viscosity,bending_stiffness")
    ap.add_argument("--max-evaluations", type=int, default=30)
    args = bench.parse(ap)
    comm = MPI.COMM_WORLD
    out = Path(args.out)
    names = args.params.split(",")
    from dolfinx_leuko.runners import adhesion

    # the scene of the data and of every fit evaluation: COARSE, then the --set items
    sets = COARSE + list(args.set)
    try:
        truth_scene = load_scene(None, sets + ['name="truth"'])
    except SceneError as e:
        bench.error("fit", str(e))
    adhesion.run(truth_scene, out / "truth", comm)
    truth = [truth_scene.physical().values[n] for n in names]
    if comm.rank == 0:
        with open(out / "truth" / "history.csv") as f:
            h = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]
        t = np.arange(0.0, END + 1e-9, 0.03)
        ht = [r["t_s"] for r in h]
        rng = np.random.default_rng(1)
        lc = np.interp(t, ht, [r["wall_contact_length_um"] for r in h])
        hw = np.interp(t, ht, [r["shape_ratio"] for r in h])
        lc *= 1 + 0.02 * rng.standard_normal(t.size)
        hw *= 1 + 0.02 * rng.standard_normal(t.size)
        with open(out / "data.csv", "w") as f:
            f.write("# synthetic: the code's own L_c(t), H_c/W_c(t) with 2 % noise\n")
            f.write("t_s,contact_length_um,shape_ratio\n")
            for row in zip(t, lc, hw):
                f.write(",".join(f"{v:.6g}" for v in row) + "\n")
    comm.Barrier()
    res = run_fit(out / "data.csv", names, out, None, [2.0 * v for v in truth], sets,
                  args.max_evaluations, comm)
    if comm.rank != 0:
        return
    err = [float(e / t - 1) for e, t in zip(res.estimate, truth)]
    doc = {"truth": truth, "start": [2.0 * v for v in truth], "estimate": res.estimate.tolist(),
           "relative_deviation": err, "relative_standard_error": res.relative_error.tolist(),
           "evaluations": res.evaluations}
    bench.write_json(out / "recovery.json", doc)
    bench.write_json(args.json, doc)
    rows = [{"name": n, "truth": t, "start": 2.0 * t, "estimate": float(e), "deviation": d,
             "stderr": float(se)}
            for n, t, e, d, se in zip(names, truth, res.estimate, err, res.relative_error)]
    bench.write_markdown(out / "recovery.md", bench.table([
        ("parameter", "name"), ("truth", ("truth", ".6g")), ("start", ("start", ".6g")),
        ("estimate", ("estimate", ".6g")),
        ("deviation", lambda r: f"{100 * r['deviation']:+.1f} %"),
        ("relative standard error", lambda r: f"{100 * r['stderr']:.1f} %")], rows),
        echo=False)
    print(f"bench fit: {report_line(res)}; deviation from the truth "
          + ", ".join(f"{n} {100 * e:+.1f} %" for n, e in zip(names, err)))


if __name__ == "__main__":
    main()
