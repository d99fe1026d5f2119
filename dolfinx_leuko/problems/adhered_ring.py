"""The ring held on the wall by bond springs on a fixed material zone, under a load.

The reference ring (radius 1, centred at the origin) is translated so that its bottom sits a
bond length L_b above the wall y = 0; bonds of density N_b on the material zone |σ| ≤ L/2
are anchored at (σ, 0) below their reference positions. A load (a uniform body load per
reference length, downward for a ring pressed onto the wall, and/or tractions) deforms the
ring; the springs flatten its base. The bond stiffness is ramped up to its full value by
continuation (the springs are ~10⁶ times stiffer than the ring in bending), then the load
is applied in steps; rigid-body
multipliers are off: the bonds hold the ring, so the resultant of all loads vanishes at
equilibrium.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dolfinx_leuko.geometry.ring import RingSizes, ring_mesh
from dolfinx_leuko.problems.shell import Shell, ShellMaterial
from dolfinx_leuko.stepping import Continuation


@dataclass
class AdhesionSetup:
    """Nondimensional data of the adhered ring (units R_c, B)."""

    zone_length: float          # L (units of R_c)
    bond_stiffness: float       # K_s R²/B
    bond_density: float         # N_b R²
    bond_length: float          # L_b / R
    body_load: tuple[float, float] = (0.0, -1.0)   # per reference length, units B/R³
    repulsion_stiffness: float = 1e4
    repulsion_reach: float | None = None  # units of R_c; None: half the bond length
    coarse: float = 2 * math.pi / 64
    fine: float = 0.005
    growth: float = 1.15
    anchor_stretch: float = 1.0  # anchors at x = λ σ (set by solve_adhered_ring)
    fine_zone: bool = False  # the whole zone at the fine size (a peeling front crosses it)
    fine_margin: float = 0.0  # with fine_zone: fine elements this far beyond the zone's ends

    @classmethod
    def from_parameters(cls, p, zone_length_cm: float, **kw) -> AdhesionSetup:
        """From CGS parameters: N_b0 of eq 10, K_s, L_b of Table 1."""
        from dolfinx_leuko.physics.kinetics import equilibrium_bond_density

        R, B = p.cell_radius, p.bending_stiffness
        nb0 = equilibrium_bond_density(p.on_rate, p.off_rate, p.receptor_density,
                                       p.ligand_density)
        kw.setdefault("repulsion_reach", p.repulsion_reach / R)
        return cls(zone_length=zone_length_cm / R, bond_stiffness=p.bond_stiffness * R**2 / B,
                   bond_density=nb0 * R**2, bond_length=p.bond_length / R, **kw)

    def sizes(self) -> RingSizes:
        """Fine at the two zone edges, growing away; the edges are nodes."""
        e = 0.5 * self.zone_length
        m = e + self.fine_margin
        pts = (-e, e) if not (self.fine_zone and self.fine_margin > 0) else (-m, -e, e, m)
        return RingSizes(coarse=self.coarse, fine=self.fine, points=pts,
                         growth=self.growth, breaks=(-e, e),
                         zones=((-e - self.fine_margin, e + self.fine_margin),)
                         if self.fine_zone else ())


def bond_zone_fields(shell: Shell, setup: AdhesionSetup, fraction: float = 1.0,
                     stretch: float = 1.0) -> None:
    """Bond density (a fraction of the full one) on the zone, anchors below it.

    The anchors lie on the wall under the material points of the ring as it was when the
    bonds formed: the circle of stretch ``stretch`` (the ring is pre-compressed when it
    encloses less than πR²), at x = λ σ.
    """
    V = shell.fields["bond_density"].function_space
    # DG1 dofs at the zone edges belong to the cell on one side: decide by the cell midpoint
    mid = _cell_midpoints(V)
    inside = np.abs(mid) <= 0.5 * setup.zone_length + 1e-12
    shell.fields["bond_density"].x.array[:] = np.where(inside, fraction * setup.bond_density,
                                                       0.0)
    # the wall repels everywhere (within its reach h_r, ``parameters.repulsion_reach``):
    # without it a compressed spring can pass through zero length to its mirror image
    shell.fields["repulsion_mask"].x.array[:] = 1.0
    Va = shell.fields["anchor"].function_space
    sa = shell.sigma(Va)
    mida = _cell_midpoints(Va)
    ins = np.abs(mida) <= 0.5 * setup.zone_length + 1e-12
    anchor = np.column_stack([stretch * sa, np.zeros_like(sa)])
    far = np.column_stack([sa, np.full_like(sa, -1.0)])
    shell.fields["anchor"].x.array[:] = np.where(ins[:, None], anchor, far).ravel()


def _cell_midpoints(V) -> np.ndarray:
    """σ of the midpoint of the cell that owns each dof of a DG space (local dofs)."""
    from dolfinx_leuko.geometry.ring import sigma_of

    msh = V.mesh
    dm = V.dofmap
    nc = msh.topology.index_map(1).size_local + msh.topology.index_map(1).num_ghosts
    x = V.tabulate_dof_coordinates()[:, :2]
    out = np.zeros(len(x))
    for c in range(nc):
        dofs = dm.cell_dofs(c)
        m = x[dofs].mean(axis=0)
        out[dofs] = sigma_of(m / np.linalg.norm(m))
    return out


def solve_adhered_ring(comm, material: ShellMaterial, area: float, setup: AdhesionSetup,
                       ramp: tuple[float, ...] = (1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 0.1, 0.3, 1.0),
                       context: str = "adhered ring") -> Shell:
    """Build the ring, translate it onto the wall and ramp the bonds to full stiffness.

    A failed continuation step is cut in half (in log of the stiffness) up to 12 times per
    stage of ``ramp`` (:class:`~dolfinx_leuko.stepping.Continuation`); StepError otherwise,
    with the history.
    """
    ring = ring_mesh(comm, setup.sizes())
    shell = Shell(ring, material, area=area, rigid=False, prefix="adhered_")
    c = shell.constants
    c["K_s"].value = setup.bond_stiffness
    c["L_b"].value = setup.bond_length
    c["rep_k"].value = setup.repulsion_stiffness
    c["rep_h"].value = (0.5 * setup.bond_length if setup.repulsion_reach is None
                        else setup.repulsion_reach)
    c["body"].value[:] = 0.0
    # start: the circle of the prescribed area, its bottom a bond length above the wall
    lam = math.sqrt(area / math.pi)
    setup.anchor_stretch = lam
    T_circle = material.T_pre + material.E * (lam - 1.0)
    shell.set_uniform_state(lam, T_circle, T_circle / lam)
    lift = lam + setup.bond_length
    shell.w[0].interpolate(lambda x: np.vstack([(lam - 1.0) * x[0],
                                                (lam - 1.0) * x[1] + lift]))

    def bonds_at(fraction):
        bond_zone_fields(shell, setup, fraction, setup.anchor_stretch)
        return shell.solve(context=f"{context}, bonds at {fraction:.3g} of full", max_it=40)

    stiffening = Continuation(floor=1e-9, max_cuts=12, context=context)
    for target in ramp:
        stiffening.reach(shell, bonds_at, target, where=f"to bonds at {target:.3g} of full")
    # then the load, in steps
    for f in (0.25, 0.5, 0.75, 1.0):
        c["body"].value[:] = np.asarray(setup.body_load) * f
        shell.solve(context=f"{context}, load at {f:.2f}", max_it=40)
    return shell


def bond_profile(shell: Shell, setup: AdhesionSetup) -> dict:
    """Bond stretch ξ and force f = K_s ξ along the zone, the tension zones at both edges.

    Returns σ, the current position x, ξ, the bond force per bond (units B/R), the maximum
    bond force and the reference widths of the tension (ξ > 0) zones at the trailing
    (σ < 0) and leading edges, and the bond resultant. The peeling zone δ itself is
    :func:`dolfinx_leuko.physics.peeling_zone.peeling_zone` (one rule for every scene).
    """
    from dolfinx_leuko.geometry.ring import position

    s, u = shell.gather("u")
    out = {}
    if shell.comm.rank == 0:
        L = setup.zone_length
        keep = np.abs(s) <= 0.5 * L + 1e-12
        s, u = s[keep], u[keep]
        x = position(s) + u
        anchor = np.column_stack([setup.anchor_stretch * s, np.zeros_like(s)])
        d = x - anchor
        xi = np.linalg.norm(d, axis=1) - setup.bond_length
        force = setup.bond_stiffness * xi
        tilt = np.degrees(np.arctan2(np.abs(d[:, 1]), np.abs(d[:, 0])))

        def zone(ss, xx):
            """From the edge (first point) inward to the first zero of ξ (interpolated)."""
            if xx[0] <= 0:
                return 0.0
            for k in range(1, len(xx)):
                if xx[k] <= 0:
                    t = xx[k - 1] / (xx[k - 1] - xx[k])
                    return float(abs(ss[k - 1] + t * (ss[k] - ss[k - 1]) - ss[0]))
            return float(abs(ss[-1] - ss[0]))

        out = {"sigma": s, "x": x, "stretch": xi, "force": force, "tilt_deg": tilt,
               "max_force": float(np.abs(force).max()),
               "tension_zone_trailing": zone(s, xi),
               "tension_zone_leading": zone(s[::-1], xi[::-1])}
    out = shell.comm.bcast(out, root=0)
    out["bond_resultant"] = shell.bond_resultant()
    return out
