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

from dolfinx_leuko.geometry import shapes
from dolfinx_leuko.point_values import evaluate_function
from dolfinx_leuko.problems.exterior_flow import ExteriorFlow
from dolfinx_leuko.problems.shell import Shell


def shell_outline(shell: Shell, h_cut: float) -> tuple[shapes.Outline, np.ndarray]:
    """The wetted outline of the shell's current shape and its nodes (σ, x, y), every rank.

    Lengths in units of R_c.
    """
    xs = shell.shape_everywhere()
    return shapes.from_points(xs[:, 1:], h_cut), xs


def fluid_traction_on_shell(flow: ExteriorFlow, shell: Shell, nodes: np.ndarray,
                            h_cut: float, stress_ratio: float) -> dict:
    """Set the shell's traction fields from the solved exterior flow (pointwise σ n).

    Returns the nodal tractions (units of τ_w) and their resultant per unit width (τ_w R_c).
    """
    sig = flow.stress()
    s, x = nodes[:, 0], nodes[:, 1:]
    # counter-clockwise tangent and outward normal at the nodes (periodic differences)
    d = np.roll(x, -1, axis=0) - np.roll(x, 1, axis=0)
    tang = d / np.linalg.norm(d, axis=1)[:, None]
    n_out = np.column_stack([tang[:, 1], -tang[:, 0]])
    wet = x[:, 1] >= h_cut
    pts = x + 1e-6 * n_out
    vals = evaluate_function(sig, pts[wet]).reshape(-1, 2, 2)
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


def _project_sigma(points: np.ndarray, s: np.ndarray, x: np.ndarray,
                   block: int = 256) -> np.ndarray:
    """σ of the nearest point on the closed polyline x(σ) (nodes sorted by σ) to each point.

    (:func:`~dolfinx_leuko.geometry.shapes.nearest_segments`, ``block`` points at a time.)
    """
    sb = np.roll(s, -1)
    sb = np.where(sb <= s, sb + 2 * np.pi, sb)
    j, t = shapes.nearest_segments(points, x, np.roll(x, -1, axis=0) - x, block)
    return (s[j] + t * (sb[j] - s[j]) + np.pi) % (2 * np.pi) - np.pi


def _cell_lengths(shell: Shell) -> np.ndarray:
    """Reference length of each cell, ∫ dS over it, per DG0 dof of the fluid-force space."""
    import ufl
    from dolfinx import fem, la

    def build():
        v = ufl.TestFunction(fem.functionspace(shell.ring.mesh, ("DG", 0)))
        dS = ufl.Measure("dx", domain=shell.ring.mesh, metadata={"quadrature_degree": 4})
        return fem.form(v * dS)

    b = fem.assemble_vector(shell.compiled("cell_lengths", build))
    b.scatter_reverse(la.InsertMode.add)
    # the blocked DG0 vector space and the scalar DG0 space number cells alike
    return b.array


def _cell_traction_integrals(shell: Shell) -> np.ndarray:
    """∫ over each cell of the traction fields as the shell applies them, per DG0 block.

    Follower loads in the current configuration; shape (n_cells_local, 2).
    """
    import ufl
    from dolfinx import fem, la

    from dolfinx_leuko.physics import shell as phys

    def build():
        v = ufl.TestFunction(shell.fields["fluid_force"].function_space)
        kin = phys.Kinematics(shell.ring.mesh, shell.w[0], shell.w[1])
        t = phys.surface_traction(kin, shell.fields["traction_n"], shell.fields["traction_t"])
        dS = ufl.Measure("dx", domain=shell.ring.mesh, metadata={"quadrature_degree": 6})
        return fem.form(ufl.inner(t, v) * dS)

    b = fem.assemble_vector(shell.compiled("cell_tractions", build))
    b.scatter_reverse(la.InsertMode.add)
    return b.array.reshape(-1, 2)


def applied_fluid_resultant(shell: Shell) -> tuple[float, float]:
    """∮ (t + f) dS: the resultant of the fluid loads as the shell carries them (units B/R_c²).

    t the follower traction of the fields ``traction_n``, ``traction_t`` (current
    configuration), f the field ``fluid_force``; the forms are compiled once per shell.
    """
    import ufl
    from dolfinx import fem

    from dolfinx_leuko.physics import shell as phys

    def build():
        kin = phys.Kinematics(shell.ring.mesh, shell.w[0], shell.w[1])
        f = phys.surface_traction(kin, shell.fields["traction_n"], shell.fields["traction_t"])
        f = f + shell.fields["fluid_force"]
        dS = ufl.Measure("dx", domain=shell.ring.mesh, metadata={"quadrature_degree": 6})
        return [fem.form(f[i] * dS) for i in range(2)]

    forms = shell.compiled("applied_fluid_resultant", build)
    return tuple(shell.comm.allreduce(fem.assemble_scalar(a)) for a in forms)


def conservative_fluid_force(flow: ExteriorFlow, shell: Shell, nodes: np.ndarray,
                             force_ratio: float, over_fields: bool = False) -> np.ndarray:
    """Put the fluid's force on the shell so that it sums exactly to the volume-method force.

    The reactions of the flow residual at the velocity dofs of the cell and the wedge
    closures are the nodal forces of the fluid on the cell (they sum to the volume-method
    drag and lift). Each is spread over its lumped tile of the boundary (for P2: h/6 at either
    side of a vertex, the middle 2h/3 of a facet for a midpoint, so that force / tile length
    is the traction), the tiles are mapped to the shell's reference coordinate by projecting
    the nodes onto the shell, and the shell's DG0 field ``fluid_force`` (per reference length)
    receives, cell by cell, the part of each tile it overlaps. ``force_ratio`` converts the
    flow's force units (τ_w R_c) to the shell's (B/R_c²). Returns the total force handed over
    (flow units).

    ``over_fields``: the traction fields (:func:`fluid_traction_on_shell`, follower loads
    that turn with the membrane) carry the bulk of the load, and ``fluid_force`` only the
    difference cell by cell, so that the sum is still exactly the nodal forces (in the current
    configuration) while the dead part of the load stays small.
    """
    pts, forces = _nodal_fluid_forces(flow, shell.comm)
    s_nodes, x_nodes = nodes[:, 0], nodes[:, 1:]
    # the chain runs from the leading foot over the top to the trailing foot: in σ mod 2π it
    # does not cross the contact (σ = 0), where the outline is cut
    sig = np.mod(_project_sigma(pts, s_nodes, x_nodes), 2 * np.pi)
    order = np.argsort(sig)
    sig, pts, forces = sig[order], pts[order], forces[order]
    A, Bt, node, weight = _lumped_tiles(sig)
    Fw = forces[node] * weight[:, None]
    _spread_over_cells(shell, A, Bt, Fw, force_ratio, over_fields)
    return forces.sum(axis=0)


def _nodal_fluid_forces(flow: ExteriorFlow, comm) -> tuple[np.ndarray, np.ndarray]:
    """The fluid's nodal forces on the cell, every node on every rank.

    The forces are −(the reactions of the flow residual) at the velocity dofs of the body,
    summed over the ranks by node coordinate. Returns the node coordinates (n, 2) and the
    forces (n, 2), in the flow's units.
    """
    fl = flow.flow
    r = fl.reaction()
    coords = fl.V.tabulate_dof_coordinates()[:, :2]
    wd, vd = fl.dirichlet_dofs(flow.BODY)
    n_owned = fl.W.dofmap.index_map.size_local
    own = wd < n_owned
    rl = r.getArray(readonly=True)
    # a dof on two tagged facets (the cell's and a closure's) is listed twice: taken once
    pick = np.sort(np.unique(vd[own], return_index=True)[1])
    node, comp = np.divmod(vd[own][pick].astype(np.int64), 2)
    force = np.zeros((len(node), 2))
    force[np.arange(len(node)), comp] = -rl[wd[own][pick]]
    r.destroy()
    # a node's two components (and its parts on other ranks) summed by its coordinates
    parts = comm.allgather((np.round(coords[node], 12), force))
    keys = np.concatenate([k for k, _ in parts])
    forces = np.concatenate([f for _, f in parts])
    unique, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    total = np.zeros((len(unique), 2))
    np.add.at(total, inverse.ravel(), forces)
    order = np.argsort(first, kind="stable")  # the nodes in the order they are first met
    return unique[order], total[order]


def _lumped_tiles(sig: np.ndarray) -> tuple[np.ndarray, ...]:
    """The lumped tiles of a chain of P2 facets whose nodes lie at ``sig`` (sorted).

    The chain foot - cut - top - cut - foot alternates vertex, midpoint, vertex, ...; a facet
    gives its vertices the arc fractions 1/6 at either end and its midpoint the middle 2/3.
    Returns per tile its start and end σ, its node (index into ``sig``) and the part of that
    node's force it carries (a vertex shared by two facets splits by the tile lengths).
    """
    n = len(sig)
    if n % 2 == 0:
        raise RuntimeError("the cell's boundary nodes do not form a chain of P2 facets")
    tiles = []
    for k in range(0, n - 1, 2):
        v0, m, v1 = k, k + 1, k + 2
        # tile boundaries at arc fractions 1/6 and 5/6 of the facet, mapped to σ along the
        # piecewise-linear σ(arc) through the three nodes (the midpoint at arc 1/2)
        b = np.interp([0.0, 1 / 6, 5 / 6, 1.0], [0.0, 0.5, 1.0], [sig[v0], sig[m], sig[v1]])
        tiles.append((b[0], b[1], v0, 1 / 6))
        tiles.append((b[1], b[2], m, 2 / 3))
        tiles.append((b[2], b[3], v1, 1 / 6))
    share: dict = {}
    for _, _, node, w in tiles:
        share[node] = share.get(node, 0.0) + w
    A = np.array([t[0] for t in tiles])
    Bt = np.array([t[1] for t in tiles])
    node = np.array([t[2] for t in tiles], dtype=np.int64)
    weight = np.array([t[3] / share[t[2]] for t in tiles])
    return A, Bt, node, weight


def _overlap_integrals(ca: np.ndarray, cb: np.ndarray, A: np.ndarray, Bt: np.ndarray,
                       Fw: np.ndarray) -> np.ndarray:
    """Σ_k Fw_k |[ca, cb] ∩ [A_k, Bt_k]| / |[A_k, Bt_k]| for each interval [ca, cb], periodic in σ.

    The tiles [A_k, Bt_k] are sorted and follow one another (Bt_k = A_k+1), so the force over
    σ < s is piecewise linear in s, C(s) (zero before the first tile, the total after the last):
    each interval takes C(cb) − C(ca), with its copies shifted by ±2π.
    """
    edges = np.maximum.accumulate(np.r_[A[:1], Bt])
    C = np.vstack([np.zeros((1, Fw.shape[1])), np.cumsum(Fw, axis=0)])
    out = np.zeros((len(ca), Fw.shape[1]))
    for shift in (0.0, 2 * np.pi, -2 * np.pi):
        for i in range(Fw.shape[1]):
            out[:, i] += (np.interp(cb - shift, edges, C[:, i])
                          - np.interp(ca - shift, edges, C[:, i]))
    return out


def _spread_over_cells(shell: Shell, A: np.ndarray, Bt: np.ndarray, Fw: np.ndarray,
                       force_ratio: float, over_fields: bool) -> None:
    """Set the DG0 field ``fluid_force`` (per reference length) from the tiles' forces.

    The tile k spans [A_k, Bt_k] in σ and carries the force ``Fw[k]``; each cell takes the
    part of each tile it overlaps (periodic in σ; :func:`_overlap_integrals`), times
    ``force_ratio``; ``over_fields``: less what the traction fields already put there.
    """
    from dolfinx_leuko.geometry.ring import sigma_of

    field = shell.fields["fluid_force"]
    Vf = field.function_space
    msh = Vf.mesh
    geo = msh.geometry
    ncells = msh.topology.index_map(1).size_local + msh.topology.index_map(1).num_ghosts
    lengths = _cell_lengths(shell)
    follower = _cell_traction_integrals(shell) if over_fields else None
    ends = sigma_of(geo.x[geo.dofmap[:ncells, :2], :2])  # (cells, 2): σ of the two vertices
    ca, cb = ends[:, 0], ends[:, 1]
    cb = np.where(cb <= ca, cb + 2 * np.pi, cb)
    vals = np.zeros((len(field.x.array) // 2, 2))
    dofs = Vf.dofmap.list[:ncells, 0]
    vals[dofs] = force_ratio * _overlap_integrals(ca, cb, A, Bt, Fw)
    if follower is not None:
        vals[dofs] -= follower[dofs]
    vals[dofs] /= lengths[dofs][:, None]
    field.x.array[:] = vals.ravel()
    field.x.scatter_forward()
