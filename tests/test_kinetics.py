"""Bond kinetics (eqs 7-10): exact Riccati solution, step convergence, bounds, rate laws."""

import math

import numpy as np
import pytest

from dolfinx_leuko.params import make_parameters
from dolfinx_leuko.physics import kinetics as kin

P = make_parameters()
LAW = kin.rate_law_of(P)
NR, NL = P.receptor_density, P.ligand_density


def riccati_from_zero(t, kp, km):
    """The issue's closed form N(t) = N₋N₊(1 − e^{−λt})/(N₊ − N₋ e^{−λt}), N(0) = 0."""
    b = kp * (NR + NL) + km
    disc = math.sqrt(b * b - 4 * kp * kp * NR * NL)
    n_m, n_p = 2 * kp * NR * NL / (b + disc), (b + disc) / (2 * kp)  # no cancellation
    lam = kp * (n_p - n_m)
    e = math.exp(-lam * t)
    return n_m * n_p * (1 - e) / (n_p - n_m * e)


@pytest.mark.parametrize("xi_nm", [0.0, 5.0, 10.0])
def test_exact_update_matches_riccati(xi_nm):
    xi = xi_nm * 1e-7
    kp, km = LAW.on_rate(xi), LAW.off_rate(xi)
    # march t = 0 .. 2 s in steps of 0.01 s from N = 0
    N, t = 0.0, 0.0
    for _ in range(200):
        N = kin.step_exact(N, 0.01, kp, km, NR, NL)
        t += 0.01
    ref = riccati_from_zero(t, kp, km)
    assert abs(N - ref) <= 1e-8 * ref
    # the residual of eq 7 at the limit is zero: N_b0 at zero stretch
    if xi == 0.0:
        N_inf = kin.step_exact(0.0, 1e6, kp, km, NR, NL)
        assert N_inf == pytest.approx(kin.equilibrium_bond_density(
            P.on_rate, P.off_rate, NR, NL), rel=1e-12)


def test_backward_euler_first_order():
    kp, km = LAW.on_rate(5e-7), LAW.off_rate(5e-7)
    T = 1.0
    ref = riccati_from_zero(T, kp, km)
    errs = []
    for n in (50, 100, 200, 400):
        N = 0.0
        for _ in range(n):
            N = kin.step_backward_euler(N, T / n, kp, km, NR, NL)
        errs.append(abs(N - ref) / ref)
    orders = [math.log2(a / b) for a, b in zip(errs[:-1], errs[1:])]
    assert all(0.9 < o < 1.2 for o in orders), orders


def test_large_steps_stay_bounded():
    """Steps 1000 times the fastest time scale 1/λ: both updates stay in [0, min(N_r, N_l)]."""
    xi = np.linspace(0, 20e-7, 41)
    kp, km = LAW.on_rate(xi), LAW.off_rate(xi)
    n_m, n_p = kin._roots(kp, km, NR, NL)
    lam = np.max(kp * (n_p - n_m) + km)
    dt = 1000.0 / lam
    for N0 in (0.0, 0.5 * NR, NR):
        for step in (kin.step_exact, kin.step_backward_euler):
            N = step(np.full_like(xi, N0), dt, kp, km, NR, NL)
            assert np.all(N >= 0) and np.all(N <= min(NR, NL))
            # and, where λ dt >> 1, they land on the stretched equilibrium N₋ (stable root)
            fast = kp * (n_p - n_m) * dt > 50
            assert fast.sum() > 5
            # (exactly for the Riccati step; backward Euler is off by O(1/(λ dt)))
            lam_dt = kp[fast] * (n_p - n_m)[fast] * dt
            err = np.abs(N[fast] - n_m[fast])
            if step is kin.step_exact:
                assert np.all(err <= 1e-6 * n_m[fast] + 1e-12 * NR)
            else:
                assert np.all(err <= 2.0 * np.abs(N0 - n_m[fast]) / lam_dt + 1e-12 * NR)


@pytest.mark.parametrize("length_scale", [1.0, 4e-4])  # CGS, and the shell's units of R_c
def test_step_at_vanishing_on_rate(length_scale):
    """Across the stretches where K+ ~ e^{-700} K+0 (N₊ ~ 1/K+ near the overflow of a
    double) the step is the decay N0 e^{-K− dt} plus at most the formation K+ N_r N_l dt,
    and N after a step never increases with the stretch (slip bonds, N0 = N_b0)."""
    L2 = length_scale**2
    xi = np.linspace(0.0, 60e-7, 1201)  # 0-60 nm by 0.05 nm, through 37-40 nm
    kp, km = LAW.on_rate(xi) / L2, LAW.off_rate(xi)
    Nr, Nl = NR * L2, NL * L2
    N0 = kin.equilibrium_bond_density(P.on_rate, P.off_rate, NR, NL) * L2
    for dt in (1e-6, 1e-3, 0.1):
        N = kin.step_exact(np.full_like(xi, N0), dt, kp, km, Nr, Nl)
        decay = N0 * np.exp(-km * dt)
        assert np.all(N >= decay * (1 - 1e-12))
        assert np.all(N <= decay * (1 + 1e-12) + kp * Nr * Nl * dt)
        assert np.all(np.diff(N) <= 1e-12 * N0)


def test_initial_density_table1():
    """Eq 10 for N_r = N_l = 3e10 cm⁻²: 1.268e10 (the paper rounds to 1.3e10)."""
    nb0 = kin.equilibrium_bond_density(P.on_rate, P.off_rate, NR, NL)
    assert nb0 == pytest.approx(1.268e10, rel=5e-4)
    assert abs(kin.rate(nb0, P.on_rate, P.off_rate, NR, NL)) < 1e-12 * P.off_rate * nb0


def test_slip_ideal_catch():
    """Ideal bonds: stretch-independent off-rate; slip bonds break faster when stretched,
    catch bonds slower (eq 9 with the corrected sign)."""
    kBT = kin.BOLTZMANN * P.temperature
    xi = np.array([0.0, 5e-7, 1e-6])
    ideal = kin.DemboRates(P.on_rate, P.off_rate, 4.0, 4.0, kBT)
    slip = kin.DemboRates(P.on_rate, P.off_rate, 4.0, 3.96, kBT)
    catch = kin.DemboRates(P.on_rate, P.off_rate, 4.0, 4.04, kBT)
    assert ideal.kind == "ideal" and slip.kind == "slip" and catch.kind == "catch"
    assert np.allclose(ideal.off_rate(xi), P.off_rate)
    assert np.all(np.diff(slip.off_rate(xi)) > 0)
    assert np.all(np.diff(catch.off_rate(xi)) < 0)
    # formation is slower for a stretched bond (eq 8), for all three
    for law in (ideal, slip, catch):
        assert np.all(np.diff(law.on_rate(xi)) < 0)
    # Table 1: at 10 nm the slip bond's off-rate rises by exp(0.04 * 1e-12 / 2kBT)
    assert slip.off_rate(1e-6) / P.off_rate == pytest.approx(
        math.exp(0.04 * 1e-12 / (2 * kBT)), rel=1e-12)


def test_bell_law_is_a_rate_law():
    bell = kin.rate_law_of(P, "bell", compliance=5e-8)
    xi = np.array([0.0, 1e-6])
    assert np.allclose(bell.on_rate(xi), P.on_rate)
    f = P.bond_stiffness * 1e-6
    assert bell.off_rate(xi)[1] / bell.off_rate(xi)[0] == pytest.approx(
        math.exp(5e-8 * f / (kin.BOLTZMANN * P.temperature)))
    # the same update serves any law
    N = kin.step_exact(1e10, 0.1, bell.on_rate(xi), bell.off_rate(xi), NR, NL)
    assert N[1] < N[0]
    with pytest.raises(ValueError, match="bonds.rate_law"):
        kin.rate_law_of(P, "hookean")


def test_cluster_critical_stretch_separates_holding_from_rupture():
    """A cluster under a fixed force holds below Bell's critical load and ruptures above it:
    eq 7 integrated by the exact step at ξ = ξ0 N_b0/N settles at 0.98 ξ_c and falls below
    N_bc at 1.02 ξ_c (Table 1)."""
    from dolfinx_leuko.params import make_parameters

    p = make_parameters({})
    law = kin.rate_law_of(p)
    n0 = kin.equilibrium_bond_density(p.on_rate, p.off_rate, p.receptor_density,
                                      p.ligand_density)
    xc = kin.cluster_critical_stretch(law, p.receptor_density, p.ligand_density, n0)
    assert 0.5e-7 < xc < 2e-7  # about a nanometre for Table 1

    def final(xi0, t_end=400.0):
        N, t = n0, 0.0
        while t < t_end and N > 1e-4 * n0:
            xi = xi0 * n0 / N
            kp, km = law.on_rate(xi), law.off_rate(xi)
            # at most 2 % of N per step, but no step below 1e-6 s: the exact step is stable
            # for any step, and the last bonds go at an off-rate near e^700 K−0
            dt = min(max(0.02 / max(abs(kin.rate(N, kp, km, p.receptor_density,
                                                 p.ligand_density)) / N, 1e-12), 1e-6), 1.0)
            N = float(kin.step_exact(N, dt, kp, km, p.receptor_density, p.ligand_density))
            t += dt
        return N

    assert final(0.98 * xc) > 0.3 * n0
    assert final(1.02 * xc) < 1e-4 * n0
