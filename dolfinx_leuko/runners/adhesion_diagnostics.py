"""The diagnostics of an adhesion state (docs/model.md §7.4): one row of ``history.csv``.

Shape measures, the bonded contact L_c and the length touching the wall, the peeling zone δ
(one rule, :mod:`dolfinx_leuko.physics.peeling_zone`) and the paper's δ-zone balance on the
state (balance angle, bonds in δ, their load and shared stretch), the fluid's resultant and
torque, the bonds' resultant and tilt, the conservation checks (area, force balance) and the
solver's counters; CGS, lengths in µm.
"""

from __future__ import annotations

import math

import numpy as np

from dolfinx_leuko.coupling.exterior import applied_fluid_resultant
from dolfinx_leuko.gather import gather_by_sigma
from dolfinx_leuko.geometry.ring import position
from dolfinx_leuko.physics import kinetics, motion
from dolfinx_leuko.physics.peeling_zone import contact_run, peeling_zone
from dolfinx_leuko.scaling import Scaling


def wall_contact_length(shell, bond_length: float, xs: np.ndarray | None = None) -> float:
    """The length of the membrane touching the wall, bonded or not (units of R_c).

    L_w = ∮ φ(y) |dx| with φ = 1 below the bond length L_b, 0 above 2 L_b and a smooth
    (C¹) step between: the contact one sees, which grows as the flow presses the downstream
    membrane onto the wall's repulsion (bonded or not yet bonded). Being a weighted integral over
    the shape, it varies smoothly with the shape (and with the parameters, for fitting).
    """
    xs = shell.shape_everywhere() if xs is None else xs  # (σ, x, y) on every rank
    x, y = xs[:, 1], xs[:, 2]
    dx = np.abs(np.roll(x, -1) - x)
    ym = 0.5 * (y + np.roll(y, -1))
    z = np.clip((ym - bond_length) / bond_length, 0.0, 1.0)
    return float(np.sum(dx * (1.0 - z * z * (3.0 - 2.0 * z))))


def diagnostics(sim, extra: dict) -> dict:
    """The diagnostics of the current state (docs/model.md §7.4; CGS, lengths in µm)."""
    shell, bonds = sim.shell, sim.bonds
    R = sim.R
    d = shell.diagnostics()
    xi, vec = bonds.stretch()
    x = bonds.positions()
    n = bonds.N.function_space.dofmap.index_map.size_local
    # one entry per material point: at a cell end the two DG1 values differ only where a
    # bonded zone ends; the bonded side's (larger N) is kept, whatever the ranks' order
    kp, km = bonds.rates(xi)
    Nr, Nl = bonds.densities()
    rate = kinetics.rate(bonds.N.x.array, kp, km, Nr, Nl)  # eq 7 at fixed s
    s, Nn, xin, vecn, xn, rn = gather_by_sigma(sim.comm, bonds.sigma[:n], bonds.N.x.array[:n],
                                               xi[:n], vec[:n], x[:n], rate[:n], merge="max")
    bonded = contact_run(s, Nn > bonds.N_c)
    out = {"t_s": sim.t, "dt_s": extra.get("dt", 0.0)}
    xs = shell.shape_everywhere()  # (collective) once for the whole record
    if bonded.any():
        xb = xn[bonded]
        lc = float(xb[:, 0].max() - xb[:, 0].min())
        # the peeling zone δ: one rule for every scene (physics.peeling_zone)
        zone = peeling_zone(s, xn[:, 0], xin, Nn, bonded)
        delta = zone.length
        share = sim.kinetic_load.load(zone, sim.fluid_resultant())  # the paper's δ balance
        ds = np.gradient(s)
        force = np.where(bonded & (xin > 0), Nn * sim.setup.bond_stiffness * xin * ds, 0.0)
        tilt = np.degrees(np.arctan2(np.abs(vecn[:, 1]), np.abs(vecn[:, 0])))
        mean_tilt = float((force * tilt).sum() / force.sum()) if force.sum() > 0 else None
    else:
        lc, delta, mean_tilt, zone, share = 0.0, 0.0, None, None, None
    nan = float("nan")
    fx_b, fy_b = shell.bond_resultant()
    ax, ay = applied_fluid_resultant(shell)
    sc = Scaling.from_parameters(sim.p).with_flow_stress(sim.tau)  # the flow acting now
    fr = sim.flow_result
    out.update({
        "contact_length_um": lc * R * 1e4,
        "wall_contact_length_um": wall_contact_length(shell, sim.setup.bond_length, xs)
        * R * 1e4,
        "height_um": d["height"] * R * 1e4,
        "width_um": d["width"] * R * 1e4, "shape_ratio": d["height"] / d["width"],
        "tension_zone_um": delta * R * 1e4,
        "tension_zone_ratio": delta / lc if lc > 0 else float("nan"),
        "drag_force_dyn": sc.flow_force(fr.fx), "lift_force_dyn": sc.flow_force(fr.fy),
        "torque_dyn_cm": sc.flow_torque(fr.tz),
        "bond_tilt_deg": float("nan") if mean_tilt is None else mean_tilt,
        # the paper's δ-zone balance on this state, whatever the closure: the angle of the
        # bond force resultant, the bonds in δ, their load and the stretch if they shared it
        "bond_force_angle_deg": nan if share is None else share.angle_deg,
        # the true stretch of the trailing bond (at P_c): Y(0) − L_b of Fig 8a
        "edge_stretch_nm": nan if zone is None else float(xin[zone.first]) * R * 1e7,
        "peeling_zone_bonds": nan if share is None else share.bonds,
        "peeling_zone_load_dyn": nan if share is None else share.force,
        "shared_stretch_nm": nan if share is None else share.stretch_cm * 1e7,
        "bond_force_x_dyn": sc.shell_force(fx_b), "bond_force_y_dyn": sc.shell_force(fy_b),
        "edge_density_ratio": sim.edge_density() / (sim.data.initial * R**2),
        "area_error": d["area_error"],
        "force_balance_residual": math.hypot(d["resultant_x"], d["resultant_y"])
        / max(math.hypot(ax, ay), 1e-300),
        "stretch_min": d.get("stretch_min", float("nan")),
        "stretch_max": d.get("stretch_max", float("nan")),
        "newton": extra.get("newton", 0), "cuts": extra.get("cuts", 0),
        "interior_remeshes": extra.get("remeshes", 0),
        "interior_quality": extra.get("quality", float("nan")),
        "exterior_solves": sim.exterior_solves,
    })
    out.update(_motion(sim, xs, xn[:, 0], Nn, rn, bonded))
    _check_fine_zone(sim, s[bonded])
    return out


def _check_fine_zone(sim, s_bonded: np.ndarray) -> None:
    """Say once when the bonded contact reaches beyond the fine shell elements.

    They cover the t0 zone and ``mesh.margin`` beyond it, in the material coordinate σ; a
    contact that travels (after t_p) past them is resolved by the coarse elements from there.
    """
    setup = sim.setup
    if not len(s_bonded) or getattr(sim, "left_fine_zone", False) or not setup.fine_zone:
        return
    reach = 0.5 * setup.zone_length + setup.fine_margin
    if float(np.abs(s_bonded).max()) > reach + 1e-12:
        sim.left_fine_zone = True
        if sim.comm.rank == 0:
            from dolfinx_leuko.log import logger

            logger.info(f"t = {sim.t:.4g} s: the bonded contact reaches beyond the "
                        "fine shell elements (mesh.margin = "
                        f"{setup.fine_margin * sim.R * 1e4:.3g} um beyond the t0 contact); "
                        "there it is resolved by coarser ones (a larger mesh.margin keeps it "
                        "fine)")


# what the measured speeds difference against: the last record's (kept in the checkpoint)
MOTION_KEYS = ("t", "xc", "pc", "theta")


def motion_state(sim) -> np.ndarray | None:
    """``sim.motion`` as an array for a checkpoint (None before the first record)."""
    return None if sim.motion is None else np.array([sim.motion[k] for k in MOTION_KEYS])


def restore_motion(sim, values) -> None:
    """Put back :func:`motion_state` (None: the next record has no speeds)."""
    sim.motion = None if values is None else dict(zip(MOTION_KEYS, map(float, values)))


def _motion(sim, xs, x_wall, N, rate, bonded) -> dict:
    """The cell's motion (:mod:`dolfinx_leuko.physics.motion`; µm, µm/s, degrees).

    The centroid, P_c and the leading edge (where N_b crosses N_bc), the rotation of the
    material points, V_p of eq 11 at P_c, and the measured speeds of the centroid and of
    P_c since the last record (``sim.motion``, kept in the checkpoint).
    """
    um = sim.R * 1e4
    xc, yc = motion.centroid(xs[:, 1], xs[:, 2])
    prev = sim.motion
    X = position(xs[:, 0])  # the material points on the reference circle
    theta = motion.unwrap(None if prev is None else prev["theta"],
                          motion.rotation(np.arctan2(X[:, 1], X[:, 0]), xs[:, 1], xs[:, 2]))
    edges = motion.contact_edges(x_wall, N, bonded, sim.bonds.N_c)
    nan = float("nan")
    pc, front, vp = nan, nan, nan
    if edges is not None:
        pc, front, k, towards = edges
        # the paper's V_p: 0 before t_p, eq 11 at P_c after
        vp = 0.0 if sim.t_p is None else motion.peeling_velocity(x_wall, N, rate, k, towards)
    now = {"t": sim.t, "xc": xc, "pc": pc, "theta": theta}
    dt = nan if prev is None else sim.t - prev["t"]
    speed = (lambda key: (now[key] - prev[key]) / dt * um) if prev is not None and dt > 0 \
        else (lambda key: nan)
    sim.motion = now
    return {"centroid_x_um": xc * um, "centroid_y_um": yc * um,
            "trailing_edge_x_um": pc * um, "leading_edge_x_um": front * um,
            "rotation_deg": math.degrees(theta), "peeling_velocity_um_s": vp * um,
            "trailing_edge_speed_um_s": speed("pc"), "centroid_speed_um_s": speed("xc"),
            "rotation_rate_deg_s": math.degrees(speed("theta") / um)}
