"""Data between the shell and the exterior flow, in the reference coordinate σ.

- shape → flow: the shell's nodes (sorted by σ, counter-clockwise) are the points of the cell
  outline that gmsh meshes (:func:`dolfinx_leuko.geometry.shapes.from_points`), cut where
  the gap to the wall is below h_cut;
- flow → shell: the traction of the fluid on the cell, σ(u, p) n, evaluated just outside
  the cell at the shell's nodes, split into its outward-normal and tangential parts and put
  on the shell's DG2 traction fields by linear interpolation in σ (zero on the unwetted
  contact, where y < h_cut). Stresses are converted from units of τ_w to B/R_c³.
"""

from __future__ import annotations

import numpy as np
import scifem

from dolfinx_leuko.geometry import shapes
from dolfinx_leuko.problems.exterior_flow import ExteriorFlow
from dolfinx_leuko.problems.shell import Shell


def shell_outline(shell: Shell, h_cut: float) -> tuple[shapes.Outline, np.ndarray]:
    """The wetted outline of the shell's current shape (units of R_c), and the nodes
    (σ, x, y) it was made from, on every rank.
    """
    xs = shell.comm.bcast(shell.shape(), root=0)
    return shapes.from_points(xs[:, 1:], h_cut), xs


def fluid_traction_on_shell(flow: ExteriorFlow, shell: Shell, nodes: np.ndarray,
                            h_cut: float, stress_ratio: float) -> dict:
    """Set the shell's traction fields from the solved exterior flow; return the nodal
    tractions (units of τ_w) and their resultant per unit width (units τ_w R_c).
    """
    sig = flow._stress()
    s, x = nodes[:, 0], nodes[:, 1:]
    # counter-clockwise tangent and outward normal at the nodes (periodic differences)
    d = np.roll(x, -1, axis=0) - np.roll(x, 1, axis=0)
    tang = d / np.linalg.norm(d, axis=1)[:, None]
    n_out = np.column_stack([tang[:, 1], -tang[:, 0]])
    wet = x[:, 1] >= h_cut
    pts = x + 1e-6 * n_out
    vals = scifem.evaluate_function(sig, pts[wet]).reshape(-1, 2, 2)
    t = np.zeros_like(x)
    t[wet] = np.einsum("nij,nj->ni", vals, n_out[wet])
    tn = np.einsum("ni,ni->n", t, n_out)
    tt = np.einsum("ni,ni->n", t, tang)
    for name, v in (("traction_n", tn), ("traction_t", tt)):
        f = shell.fields[name]
        sf = shell.sigma(f.function_space)
        f.x.array[:] = stress_ratio * np.interp(sf, s, v, period=2 * np.pi)
        f.x.scatter_forward()
    # resultant of the nodal tractions by the trapezoidal rule on the current shape
    seg = np.linalg.norm(np.roll(x, -1, axis=0) - x, axis=1)
    mid = 0.5 * (t + np.roll(t, -1, axis=0))
    return {"sigma": s, "normal": tn, "tangential": tt,
            "resultant": (mid * seg[:, None]).sum(axis=0)}
