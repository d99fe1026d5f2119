"""When the cell comes off the wall: t_e of an adhesion run (docs/model.md §7.4).

As a contact shrinks to its last bonds, they carry the whole load and break in a finite-time
runaway of about a millisecond. t_e is its onset: the time the largest stretch of a bond at
N_bc or more last rose through ``time.detach_stretch`` L_b (:func:`track_runaway`), once the
run has ended by the last bond falling through N_bc (:func:`without_bonds`) or by a step
without equilibrium during the runaway (:func:`by_runaway`). Without a runaway, t_e is the
last bond's fall, interpolated log-linearly in its step.
"""

from __future__ import annotations

from dolfinx_leuko.log import logger
from dolfinx_leuko.problems.bond_state import crossing_time


def in_runaway(sim) -> bool:
    """Whether a bond at N_bc or more is stretched beyond ``time.detach_stretch`` L_b.

    Its K− is then e^{(K_s − K_ts) ξ²/2k_BT} K−0, about 2e3 K−0 or more at the default 0.8
    (Table 1), and the last bonds break within a millisecond.
    """
    return sim.bonds.max_bonded_stretch() >= sim.cfg.detach_stretch * sim.bonds.L_b


def track_runaway(sim, dt: float) -> None:
    """After a step ``dt``: the runaway's onset (``sim.runaway_onset``).

    Linear in time over the step where the largest bonded stretch rises through the
    threshold; None while it is below.
    """
    level = sim.cfg.detach_stretch * sim.bonds.L_b
    xi = sim.bonds.max_bonded_stretch()
    before = sim.stretch_prev
    if xi < level:
        sim.runaway_onset = None
    elif before is not None and before < level:
        sim.runaway_onset = sim.t - dt + dt * (level - before) / (xi - before)
    sim.stretch_prev = xi


def by_runaway(sim, err) -> bool:
    """A step without equilibrium (``err``): the cell comes off if the bonds run away."""
    if not in_runaway(sim):
        return False
    onset = sim.runaway_onset
    sim.detached = sim.t if onset is None else onset
    sim.detachment_criterion = (
        f"bond runaway: no equilibrium after t = {sim.t:.6g} s with a bond at N_bc or more "
        f"stretched beyond {sim.cfg.detach_stretch:g} L_b")
    if sim.comm.rank == 0:
        logger.info(f"the cell comes off the wall at t_e = {sim.detached:.6g} s: "
                    f"{sim.detachment_criterion} ({str(err)[:200]})")
    return True


def without_bonds(sim, dt: float, n_before: float) -> None:
    """The last bond fell through N_bc in the step ``dt``.

    ``n_before``: the largest N_b at the step's start.
    """
    te = crossing_time(sim.t, dt, n_before, sim.bonds.max_density(), sim.bonds.N_c)
    te = sim.t if te is None else te
    sim.detached = te if sim.runaway_onset is None else sim.runaway_onset
    sim.detachment_criterion = "the last bond fell through N_bc" + (
        "" if sim.runaway_onset is None else
        f", after the runaway of the bonds left (t_e: its onset, the largest stretch rising "
        f"through {sim.cfg.detach_stretch:g} L_b)")
