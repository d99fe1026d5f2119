"""The flow → shell transfer's geometry: projection onto the ring's polyline in σ, and the
lumped tiles' forces integrated over the shell's cells (exact for a piecewise-constant load).
"""

import numpy as np
import pytest

from dolfinx_leuko.coupling.exterior import _lumped_tiles, _overlap_integrals, _project_sigma


def _polygon(n=97, a=1.3, b=0.8):
    s = np.sort(np.random.default_rng(1).uniform(-np.pi, np.pi, n))
    return s, np.column_stack([a * np.sin(s), -b * np.cos(s)])


def test_points_off_the_polyline_project_to_their_sigma():
    """Points put at a known σ on a segment and moved along its normal come back to that σ."""
    s, x = _polygon()
    rng = np.random.default_rng(2)
    j = rng.integers(0, len(s), 400)
    t = rng.uniform(0.05, 0.95, 400)
    k = (j + 1) % len(s)
    sk = np.where(s[k] <= s[j], s[k] + 2 * np.pi, s[k])
    seg = x[k] - x[j]
    normal = np.column_stack([seg[:, 1], -seg[:, 0]]) / np.linalg.norm(seg, axis=1)[:, None]
    pts = x[j] + t[:, None] * seg + 1e-4 * normal  # outward (the polygon runs counter-clockwise)
    want = (s[j] + t * (sk - s[j]) + np.pi) % (2 * np.pi) - np.pi
    got = _project_sigma(pts, s, x, block=37)  # blocks that do not divide the count
    assert np.abs(got - want).max() < 1e-12


def _brute_force(ca, cb, A, Bt, Fw):
    width = np.maximum(Bt - A, 1e-300)
    out = np.zeros((len(ca), 2))
    for c in range(len(ca)):
        for shift in (0.0, 2 * np.pi, -2 * np.pi):
            ov = np.clip(np.minimum(Bt + shift, cb[c]) - np.maximum(A + shift, ca[c]), 0.0, None)
            out[c] += (Fw * (ov / width)[:, None]).sum(axis=0)
    return out


@pytest.mark.parametrize("n_nodes", [7, 41])
def test_tile_forces_over_cells_match_the_overlaps_and_sum_to_the_total(n_nodes):
    """Cells covering the circle once (one across σ = ±π) take exactly the overlapped share."""
    rng = np.random.default_rng(n_nodes)
    sig = np.sort(rng.uniform(0.2, 2 * np.pi - 0.2, n_nodes))  # a chain of P2 facets' nodes
    A, Bt, node, weight = _lumped_tiles(sig)
    Fw = rng.normal(size=(n_nodes, 2))[node] * weight[:, None]
    v = np.sort(rng.uniform(-np.pi, np.pi, 53))
    ca, cb = v, np.roll(v, -1)
    cb = np.where(cb <= ca, cb + 2 * np.pi, cb)
    got = _overlap_integrals(ca, cb, A, Bt, Fw)
    assert np.abs(got - _brute_force(ca, cb, A, Bt, Fw)).max() < 1e-13
    assert np.abs(got.sum(axis=0) - Fw.sum(axis=0)).max() < 1e-13


@pytest.mark.parallel
def test_point_values_are_exact_for_a_field_in_the_space_and_agree_with_scifem():
    """A DG2 tensor field of quadratics is exact at any point, the same on every rank and
    as scifem's point-by-point reduction gives; −inf outside the mesh."""
    from mpi4py import MPI

    import dolfinx
    import scifem

    from dolfinx_leuko.point_values import evaluate_function

    msh = dolfinx.mesh.create_unit_square(MPI.COMM_WORLD, 7, 5)
    V = dolfinx.fem.functionspace(msh, ("DG", 2, (2, 2)))
    u = dolfinx.fem.Function(V)
    exact = lambda x: np.vstack([x[0] ** 2, x[0] * x[1], 1 - x[1] ** 2, x[0] + 2 * x[1]])  # noqa: E731
    u.interpolate(exact)
    pts = np.random.default_rng(3).uniform(0, 1, (60, 2))
    pts = np.vstack([pts, [[1.5, 0.5]]])
    got = evaluate_function(u, pts)
    assert np.abs(got[:-1] - exact(pts[:-1].T).T).max() < 1e-12
    assert np.all(got[-1] == -np.inf)
    assert np.array_equal(got[:-1], scifem.evaluate_function(u, pts[:-1]))
    assert np.array_equal(got, msh.comm.bcast(got, root=0))
