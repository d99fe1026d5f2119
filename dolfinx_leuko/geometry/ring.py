"""The shell's reference mesh: the undeformed ring of radius 1 (units of R_c), in S.

The Lagrangian coordinate is σ ∈ [−π, π) (arc length from the bottom point of the reference
ring, counter-clockwise), the reference position X(σ) = (sin σ, −cos σ). Cells are order 2 with
their middle node on the exact circle, so the discrete ring is stress-free to O(h⁴) (a P1
polygon is not). Element sizes are a function of σ: coarse far away, graded down to a fine
size at chosen points (the contact edges), which may move between meshes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from mpi4py import MPI

import basix.ufl
import dolfinx
import numpy as np


@dataclass(frozen=True)
class RingSizes:
    """Element sizes in σ.

    ``coarse`` far away, ``fine`` at the ``points``, growing by the factor ``growth`` from
    one element to the next; ``zone`` intervals are kept fine whole.
    ``breaks`` are σ values that must be nodes (e.g. the edges of a bonded zone).
    """

    coarse: float = 2 * math.pi / 64
    fine: float = 2 * math.pi / 64
    points: tuple[float, ...] = ()
    growth: float = 1.2
    zones: tuple[tuple[float, float], ...] = ()
    breaks: tuple[float, ...] = ()

    def size(self, s: np.ndarray) -> np.ndarray:
        """The element size wanted at σ = s."""
        h = np.full_like(s, self.coarse, dtype=float)
        for p in self.points:
            d = np.abs(periodic(s - p))
            h = np.minimum(h, self.fine + (self.growth - 1.0) * d)
        for a, b in self.zones:
            inside = (periodic(s - a) >= 0) & (periodic(s - a) <= periodic(b - a) % (2 * math.pi))
            h = np.where(inside, np.minimum(h, self.fine), h)
        return h


def periodic(s):
    """σ wrapped into [−π, π)."""
    return (np.asarray(s) + math.pi) % (2 * math.pi) - math.pi


def node_positions(sizes: RingSizes, min_cells: int = 8) -> np.ndarray:
    """Vertex σ values in [−π, π), increasing, graded by ``sizes`` (equidistribution of 1/h).

    The ``breaks`` are nodes; between consecutive breaks the nodes equidistribute 1/h.
    """
    breaks = sorted({float(periodic(b)) for b in sizes.breaks} | {-math.pi})
    out = []
    fine = np.linspace(-math.pi, math.pi, 200001)
    rho = 1.0 / sizes.size(fine)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (rho[1:] + rho[:-1]) * np.diff(fine))])
    ends = breaks[1:] + [math.pi]
    for a, b in zip(breaks, ends):
        ca, cb = np.interp([a, b], fine, cum)
        n = max(1, int(math.ceil(cb - ca)))
        targets = ca + (cb - ca) * np.arange(n) / n
        out.append(np.interp(targets, cum, fine))
    s = np.concatenate(out)
    if len(s) < min_cells:
        s = np.linspace(-math.pi, math.pi, min_cells, endpoint=False)
    return s


def position(s) -> np.ndarray:
    """Reference position X(σ) = (sin σ, −cos σ) (the bottom point at σ = 0)."""
    s = np.asarray(s)
    return np.stack([np.sin(s), -np.cos(s)], axis=-1)


def sigma_of(x: np.ndarray) -> np.ndarray:
    """σ of reference points X (inverse of :func:`position`)."""
    return np.arctan2(x[..., 0], -x[..., 1])


@dataclass
class RingMesh:
    """The ring mesh and the σ values of its vertices."""

    mesh: dolfinx.mesh.Mesh
    vertices: np.ndarray
    sizes: RingSizes = field(default_factory=RingSizes)

    @property
    def cells(self) -> int:
        """Number of cells."""
        return len(self.vertices)


def ring_mesh(comm: MPI.Comm, sizes: RingSizes | None = None,
              vertices: np.ndarray | None = None) -> RingMesh:
    """The reference ring as an order-2 interval mesh in 2D (all nodes given by rank 0)."""
    sizes = sizes or RingSizes()
    s = node_positions(sizes) if vertices is None else np.asarray(vertices, dtype=float)
    n = len(s)
    if comm.rank == 0:
        s_next = np.concatenate([s[1:], [s[0] + 2 * math.pi]])
        mids = 0.5 * (s + s_next)
        x = np.vstack([position(s), position(mids)])
        cells = np.column_stack([np.arange(n), (np.arange(n) + 1) % n, n + np.arange(n)])
    else:
        x = np.zeros((0, 2))
        cells = np.zeros((0, 3), dtype=np.int64)
    el = basix.ufl.element("Lagrange", "interval", 2, shape=(2,))
    msh = dolfinx.mesh.create_mesh(comm, cells.astype(np.int64), x, el)
    return RingMesh(msh, s, sizes)
