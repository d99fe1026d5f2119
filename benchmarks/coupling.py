"""Shell ↔ cytoplasm coupling over one time step from t0: three ways, side by side.

    ./leuko bench coupling [--out DIR] [--set key=value ...]      (serial; --set applies to
                                                                   the scene at every μ_c)

- ``condensed``: the interior operator Pᵀ D P/Δt inside the shell's Newton solve (what the
  adhesion scene does): Newton iterations of the coupled problem.
- ``dirichlet-neumann``: the shell solved with the interior force of the previous iterate,
  the interior with the shell's new velocity, repeated (a fixed-point iteration; its error is
  multiplied by ~ ‖J_shell⁻¹ Pᵀ D P‖/Δt each time, which is ≫ 1 for these parameters).
- ``iqn-ils``: the same fixed point accelerated by interface quasi-Newton with inverse Jacobian
  from a least-squares model (Degroote et al. 2009), the interface being the displacement
  at the shell dofs that the interior touches.

For μ_c = 10, 100, 1000 P and Δt = 1e-3 … 1e-1 s: iterations to ‖Δu‖∞ < 1e-10 R_c (or
divergence), the coupled displacement's difference from the condensed solution, wall time.
Writes ``DIR/coupling.md`` and ``.json``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from mpi4py import MPI

import numpy as np

from dolfinx_leuko.runners import adhesion as A
from dolfinx_leuko.solvers import SolverError

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as bench  # noqa: E402


class Frozen:
    """The interior force of a given displacement, as a fixed load (no Jacobian)."""

    def __init__(self, K, z, scale):
        self.y = K.createVecLeft()
        K.mult(z, self.y)
        self.y.scale(scale)

    def add_residual(self, b):
        b.axpy(1.0, self.y)

    pattern = None  # adds nothing to the Jacobian

    def start_jacobian(self, A_):
        return False

    def add_jacobian(self, A_):
        pass


def one_step(sim, dt, method, tol=1e-10, max_it=40):
    shell, c = sim.shell, sim.coupling
    snap = shell.snapshot()
    N_old = sim.bonds.N.x.array.copy()
    c.begin_step(dt / sim.tstar)
    sim.bonds.advance(dt)
    sim.bonds.form_under_membrane(N_old)
    u_n = c.u_prev.copy()
    cols = np.sort(c.coupled_dofs)
    t0 = time.perf_counter()
    out = {"method": method}
    hist: list[float] = []
    try:
        if method == "condensed":
            res = shell.solve(atol=A.NEWTON_ATOL, max_it=max_it)
            out.update(iterations=res.iterations, converged=True)
        else:
            shell.coupling = None
            z = c.increment
            x = u_n[cols].copy()
            V, W = [], []
            r_prev = xt_prev = None
            for _ in range(max_it):
                arr = z.getArray()
                arr[:] = 0.0
                full = u_n.copy()
                full[cols] = x
                arr[: len(u_n)] = full - u_n
                shell.coupling = Frozen(c.K, z, c.scale)
                shell.solve(atol=A.NEWTON_ATOL, max_it=25)
                xt = shell.w[0].x.array[cols].copy()
                r = xt - x
                hist.append(float(np.abs(r).max()))
                if hist[-1] < tol:
                    break
                if not np.isfinite(hist[-1]) or hist[-1] > 1e3:
                    break
                if method == "dirichlet-neumann" or r_prev is None:
                    x_new = x + (r if method == "dirichlet-neumann" else 0.5 * r)
                else:
                    V.insert(0, r - r_prev)
                    W.insert(0, xt - xt_prev)
                    Vm, Wm = np.array(V).T, np.array(W).T
                    alpha = np.linalg.lstsq(Vm, -r, rcond=None)[0]
                    x_new = xt + Wm @ alpha
                r_prev, xt_prev, x = r, xt, x_new
            out.update(iterations=len(hist), converged=bool(hist and hist[-1] < tol),
                       history=hist)
    except SolverError as e:
        # the iterate's frozen interior force was too large for the shell to balance
        out.update(iterations=len(hist) + 1, converged=False, history=hist + [float("inf")],
                   error=str(e)[:200])
    out["wall_s"] = time.perf_counter() - t0
    u = shell.w[0].x.array.copy()
    shell.coupling = c
    shell.restore(snap)
    sim.bonds.N.x.array[:] = N_old
    return out, u


def _history(r):
    h = r.get("history")
    return f"{h[0]:.1e} / {h[-1]:.1e}" if h else "—"


COLUMNS = [("μ_c (P)", ("mu_c", "g")), ("Δt (s)", ("dt", "g")), ("method", "method"),
           ("iterations", "iterations"), ("converged", "converged"),
           ("max abs(u − u_condensed) (R_c)", ("difference", ".1e")),
           ("wall (s)", ("wall_s", ".2f")), ("first / last interface residual", _history)]


def main() -> None:
    ap = bench.parser(__doc__, "coupling", scene=True)
    args = bench.parse(ap)
    comm = MPI.COMM_WORLD
    if comm.size > 1:
        bench.error("coupling", "serial only (run it without --np or mpirun)")
    # the adhesion scene at each μ_c (the --set items laid over it), validated first
    scenes = {mu: bench.load("coupling", {"kind": "adhesion", "name": "c",
                                          "parameters": {"cytoplasm_viscosity": mu},
                                          "shape": {"contact_length": "2 um"}},
                             "bench coupling", args.set)
              for mu in (10.0, 100.0, 1000.0)}
    rows = []
    for mu, sc in scenes.items():
        sim = A.Adhesion(comm, sc.physical(), sc.resolved())
        for dt in (1e-3, 1e-2, 1e-1):
            ref = None
            for method in ("condensed", "dirichlet-neumann", "iqn-ils"):
                r, u = one_step(sim, dt, method)
                if method == "condensed":
                    ref = u
                r["difference"] = float(np.abs(u - ref).max()) if r["converged"] else None
                r.update(mu_c=mu, dt=dt)
                rows.append(r)
                print(f"bench coupling: mu_c {mu:g} P, dt {dt:g} s, {method}: "
                      f"{r['iterations']} iterations, converged {r['converged']}, "
                      f"{r['wall_s']:.2f} s", flush=True)
        sim.coupling.destroy()
        sim.shell.destroy()
    out = Path(args.out)
    bench.write_json(out / "coupling.json", rows)
    bench.write_json(args.json, rows)
    bench.write_markdown(out / "coupling.md", bench.table(COLUMNS, rows))


if __name__ == "__main__":
    main()
