"""Cell outlines (dolfinx_leuko/geometry/shapes.py): the self-intersection test of a polygon
given by points, against a brute-force check of every pair of edges."""

import numpy as np
import pytest

from dolfinx_leuko.geometry.shapes import _self_intersects


def crosses_brute_force(xy):
    n = len(xy)

    def o(a, b, c):
        return np.sign((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

    for i in range(n):
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:
                continue
            p, q, r, s = xy[i], xy[(i + 1) % n], xy[j], xy[(j + 1) % n]
            if o(p, q, r) * o(p, q, s) < 0 and o(r, s, p) * o(r, s, q) < 0:
                return True
    return False


@pytest.mark.parametrize("kind", ["star", "wavy", "tangled", "teardrop"])
def test_self_intersection_agrees_with_every_pair_checked(kind):
    rng = np.random.default_rng(7)
    found = set()
    for _ in range(60):
        n = int(rng.integers(4, 80))
        t = np.sort(rng.uniform(0.0, 2 * np.pi, n))
        if kind == "star":  # star-shaped about its mean: never crosses
            r = 1.0 + 0.3 * rng.uniform(size=n)
        elif kind == "wavy":  # large radial noise: may fold over
            r = 1.0 + 2.0 * rng.uniform(size=n)
        else:
            r = np.ones(n)
        xy = np.c_[r * np.cos(t), r * np.sin(t)]
        if kind == "tangled":
            xy = rng.normal(size=(n, 2))
        if kind == "teardrop":  # flat bottom and a tail: not star-shaped about its mean
            xy = np.c_[np.cos(t) + 1.5 * np.maximum(np.cos(t), 0) ** 8, np.sin(t)]
            xy[:, 1] = np.maximum(xy[:, 1], -0.8)
        for poly in (xy, xy[::-1]):
            expected = crosses_brute_force(poly)
            assert _self_intersects(poly, block=5) == expected
            found.add(expected)
    if kind == "star":
        assert found == {False}
    if kind == "tangled":
        assert True in found
