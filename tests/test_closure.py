"""The modelling closures of ``[model]``: the peeling zone δ and the load the kinetics see."""

import math

from mpi4py import MPI

import numpy as np
import pytest

from dolfinx_leuko.closure import FluidResultant, KineticLoad, ModelOptions
from dolfinx_leuko.params import make_parameters
from dolfinx_leuko.physics.peeling_zone import centroid_x, contact_run, peeling_zone, zone_rules
from dolfinx_leuko.problems.bond_state import BondState, KineticsData
from dolfinx_leuko.runners.equilibrium import solve_equilibrium

# the module fixture is built once: these tests run in one pytest-xdist process
pytestmark = pytest.mark.xdist_group("closure")


def test_peeling_zone_is_mesh_independent():
    """A stretch falling linearly to zero at σ = 0.3 and a linear density: δ and the bond
    count are exact on any mesh that brackets the zero (no steps of the mesh)."""
    for n in (7, 40, 333):
        s = np.sort(np.r_[np.linspace(-1.0, 1.0, n), np.random.default_rng(n).uniform(-1, 1, 5)])
        x = 2.0 * s + 0.1          # current x: the membrane stretched 2×
        xi = 0.3 - s                # zero at σ = 0.3 (inward from the trailing end σ = −1)
        N = 1.0 + 0.5 * s
        z = peeling_zone(s, x, xi, N, np.ones_like(s, dtype=bool))
        assert z.sigma_end == pytest.approx(0.3, abs=1e-14)
        assert z.length == pytest.approx(2.0 * 1.3, abs=1e-13)
        # ∫_{-1}^{0.3} (1 + σ/2) dσ and the bond-weighted centre in x
        n_exact = 1.3 + 0.25 * (0.09 - 1.0)
        assert z.bonds == pytest.approx(n_exact, rel=1e-13)
        m1 = (0.045 - 0.5) + (0.027 + 1.0) / 6.0  # ∫ σ (1 + σ/2) dσ
        assert z.centre == pytest.approx(2.0 * m1 / n_exact + 0.1, rel=1e-12)
        # the alternative rule: δ a fixed fraction of the contact length (here 4 × 0.1)
        zf = peeling_zone(s, x, xi, N, np.ones_like(s, dtype=bool), fraction=0.1)
        assert zf.length == pytest.approx(0.4, abs=1e-13)


def test_zone_rules_on_a_profile_with_known_ends():
    """Each reading of δ (zone_rules) on a profile whose every end is known in closed form:
    ξ = 0.3 − σ, the gap y − L_b = (σ − 0.5)² − 0.04 (zero at σ = 0.3, tangent at 0.5),
    N_b rising linearly to N_b0 over the first half unit (a decayed front), x = 2σ + 0.1."""
    Lb, N0 = 0.05, 2.0
    s = np.unique(np.r_[np.linspace(-1.0, 1.0, 4001), -0.5])
    x, xi = 2.0 * s + 0.1, 0.3 - s
    y = Lb + (s - 0.5) ** 2 - 0.04
    N = N0 * np.minimum((s + 1.0) / 0.5, 1.0)
    bonded = np.ones_like(s, dtype=bool)
    r = zone_rules(s, x, y, xi, N, bonded, Lb, N0)
    assert r["stretch_zero"] == pytest.approx(peeling_zone(s, x, xi, N, bonded).length, abs=1e-13)
    assert r["stretch_zero"] == pytest.approx(2.6, abs=1e-12)
    assert r["gap_zero"] == pytest.approx(2.6, abs=1e-9)          # y = L_b at σ = 0.3
    assert r["tangent"] == pytest.approx(3.0, abs=1e-3)           # dy/dx = 0 at σ = 0.5
    assert r["stretch_tenth"] == pytest.approx(2.0 * 1.17, abs=1e-12)
    # ∫ N/N0 dx over σ in [−1, 0.3]: 2 (0.25 + 0.8); intact bonds: the extent itself
    assert r["bond_weighted"] == pytest.approx(2.1, abs=1e-12)
    intact = zone_rules(s, x, y, xi, np.full_like(s, N0), bonded, Lb, N0)
    assert intact["bond_weighted"] == pytest.approx(intact["stretch_zero"], abs=1e-12)
    # arc length of (2σ, y(σ)) over the zone, against a fine quadrature
    u = np.linspace(-1.0, 0.3, 200001)
    arc = np.trapezoid(np.hypot(2.0, 2.0 * (u - 0.5)), u)
    assert r["stretch_zero_arc"] == pytest.approx(arc, rel=1e-6)
    # the central 90 % of the tension N ξ (intact bonds): C(σ) = 0.3(σ+1) − (σ² − 1)/2
    total = 0.845
    ends = [np.roots([-0.5, 0.3, 0.8 - q * total]) for q in (0.05, 0.95)]
    lo, hi = (float(min(rt[(rt >= -1) & (rt <= 0.3)])) for rt in ends)
    assert intact["load_span"] == pytest.approx(2.0 * (hi - lo), abs=1e-6)
    assert zone_rules(s, x, y, xi, N, np.zeros_like(bonded), Lb, N0) == {}


def test_peeling_zone_edge_cases():
    s = np.linspace(-1, 1, 11)
    bonded = contact_run(s, np.abs(s) < 0.55)
    z = peeling_zone(s, s, -np.ones_like(s), np.ones_like(s), bonded)
    assert z.length == 0.0 and z.sigma_start == pytest.approx(-0.4)  # compressed edge: δ = 0
    assert peeling_zone(s, s, s, s, np.zeros_like(s, dtype=bool)) is None
    # a square's centroid
    assert centroid_x(np.array([[1.0, 0], [3, 0], [3, 2], [1, 2]])) == pytest.approx(2.0)


@pytest.fixture(scope="module")
def bonded_ring():
    """The Table 1 ring bonded over 2 µm, no flow (the ``circle`` start), coarse."""
    p = make_parameters({})
    eq = solve_equilibrium(MPI.COMM_WORLD, p, 2e-4, level=0, edge=4e-6, apply_flow=False)
    data = KineticsData.from_parameters(p)
    bonds = BondState(eq["shell"], data, p.cell_radius, eq["setup"].bond_length,
                      reach=eq["setup"].bond_length)
    yield p, eq, bonds
    eq["shell"].destroy()
    eq["flow"].flow.destroy()


def _kinetic_stretch(bonds, p, km):
    """ξ_k (cm) back from K− = K−0 exp((K_s − K_ts) ξ²/2k_BT) (eq 9)."""
    e = np.log(km / p.off_rate)
    return np.sqrt(np.maximum(e, 0.0) * 2.0 * p.kBT / (p.bond_stiffness
                                                        - p.transition_stiffness))


def _in_zone(bonds, load):
    xi, _ = bonds.stretch()
    z, _ = load.zone(bonds, xi)
    bonded = bonds.N.x.array > bonds.N_c
    return xi, z, bonded & z.contains(bonds.sigma), bonded & (bonds.sigma > z.sigma_end + 1e-12)


def _rates_under(bonds, load):
    """(ξ, δ, in δ, beyond δ, K+, K−) with ``load`` as the bonds' kinetic closure."""
    bonds.kinetic_load = load
    try:
        xi, z, in_d, beyond = _in_zone(bonds, load)
        return (xi, z, in_d, beyond, *bonds.rates(xi))
    finally:
        bonds.kinetic_load = None


def _integral_over_zone(bonds, z, f, g):
    """∫_δ f g dσ from every rank's dofs (one value per σ, the larger N's at a cell end; f, g
    piecewise linear)."""
    from dolfinx_leuko.gather import gather_by_sigma
    from dolfinx_leuko.physics.peeling_zone import piecewise_linear_integral

    n = bonds.N.function_space.dofmap.index_map.size_local
    s, u, v, _ = gather_by_sigma(bonds.shell.comm, bonds.sigma[:n], f[:n], g[:n],
                                 bonds.N.x.array[:n], merge="max", by=2)
    return piecewise_linear_integral(s, u, z.sigma_start, z.sigma_end, v)


@pytest.mark.parallel
@pytest.mark.parametrize("mode", ["paper_shared", "paper_profile"])
def test_paper_load_carries_the_fluid_resultant(bonded_ring, mode):
    """The δ-zone bonds, at the stretch the kinetics see, carry exactly the paper's load
    √(F_s² + (T_z/arm)²) (to 1e-8), and bonded points beyond δ have K±0."""
    p, eq, bonds = bonded_ring
    R, w = p.cell_radius, p.ring_width
    load = KineticLoad(ModelOptions(kinetic_load=mode), p.bond_stiffness, w, R)
    xO = centroid_x(bonds.shell.shape_everywhere()[:, 1:])
    load.fluid = FluidResultant(drag=1.9e-5, torque=-5.1e-9, pivot_x=xO)
    xi, z, in_d, beyond, kp, km = _rates_under(bonds, load)
    comm = bonds.shell.comm
    assert z.length > 0 and comm.allreduce(int(in_d.sum())) > 0
    assert comm.allreduce(int(beyond.sum())) > 0
    xk = _kinetic_stretch(bonds, p, km)  # cm
    N_cgs = bonds.N.x.array / R**2
    if mode == "paper_shared":  # one stretch for all of them: K_s ξ_δ ∫_δ N dS × w
        v = np.concatenate(comm.allgather(xk[in_d]))
        assert np.ptp(v) < 1e-12 * v.max()
        carried = p.bond_stiffness * v.mean() * _integral_over_zone(
            bonds, z, N_cgs, np.full_like(N_cgs, R)) * w
    else:  # the local profile scaled by one factor c: c K_s ∫_δ N ξ dS × w
        keep = in_d & (xi * R > 1e-9)
        ratio = np.concatenate(comm.allgather(xk[keep] / (xi[keep] * R)))
        assert np.ptp(ratio) < 1e-7 * ratio.max()
        carried = ratio.mean() * p.bond_stiffness * _integral_over_zone(
            bonds, z, N_cgs, np.maximum(xi, 0.0) * R * R) * w
    arm = (xO - z.centre) * R
    expected = math.hypot(1.9e-5, 5.1e-9 / arm)
    assert carried == pytest.approx(expected, rel=1e-8)
    assert load.last.force == pytest.approx(expected, rel=1e-12)
    kp0 = p.on_rate / R**2
    assert np.allclose(km[beyond], p.off_rate, rtol=1e-14)
    assert np.allclose(kp[beyond], kp0, rtol=1e-14)


@pytest.mark.parallel
def test_local_closure_is_the_default(bonded_ring):
    """With every option at its default the kinetics see the true stretch (the default run
    is unchanged), and ``beyond_zone = 'rest'`` alone changes only the bonded points beyond δ."""
    p, eq, bonds = bonded_ring
    xi, _ = bonds.stretch()
    ref = bonds.rates(xi)
    opts = ModelOptions()
    assert opts.is_default and not opts.rest_beyond
    load = KineticLoad(ModelOptions(beyond_zone="rest"), p.bond_stiffness, p.ring_width,
                       p.cell_radius)
    _, z, in_d, beyond, kp, km = _rates_under(bonds, load)
    same = ~beyond
    assert np.array_equal(km[same], ref[1][same]) and np.array_equal(kp[same], ref[0][same])
    assert np.allclose(km[beyond], p.off_rate, rtol=1e-14)


def test_circle_start_is_the_unloaded_bonded_ring(bonded_ring):
    """``start = 'circle'``: no flow acts at t = 0; the ring bonded over the zone is mirror
    symmetric about x = 0 (x(−σ) = −x(σ), y(−σ) = y(σ)) and its bonds pull straight down."""
    p, eq, bonds = bonded_ring
    assert eq["flow_result"] is None
    xs = eq["shell"].shape_everywhere()
    s, x, y = xs[:, 0], xs[:, 1], xs[:, 2]
    per = 2.0 * math.pi
    assert np.abs(np.interp(-s, s, x, period=per) + x).max() < 1e-8
    assert np.abs(np.interp(-s, s, y, period=per) - y).max() < 1e-8
    fx, fy = eq["bond_resultant"]
    assert abs(fx) < 1e-8 * max(abs(fy), 1.0)


def test_rotation_about_the_pivot_exerts_no_interior_traction():
    """``interior_flow = 'paper_rotation'``: the membrane's velocity a rotation about O, the
    projection of the centroid on the wall; the cytoplasm's Dirichlet-to-Neumann operator maps
    it to zero nodal force (a rigid motion), while a shear of the same size does not vanish."""
    from dolfinx_leuko.problems.interior_operator import InteriorOperator

    if MPI.COMM_WORLD.rank != 0 and MPI.COMM_WORLD.size > 1:
        pytest.skip("the interior lives on rank 0")
    n = 64
    s = np.linspace(-math.pi, math.pi, n, endpoint=False)
    pts = np.column_stack([1.3 * np.sin(s) + 0.4, 0.8 * (1.0 - np.cos(s)) + 0.05])  # above y=0
    op = InteriorOperator(size=0.25)
    op.build(s, pts)
    D = op.condensed().matrix
    x = op.V.tabulate_dof_coordinates()[op.bdofs, :2]
    xO = centroid_x(pts)  # O = (x_O, 0)
    rot = np.column_stack([-(x[:, 1] - 0.0), x[:, 0] - xO]).ravel()
    shear = np.column_stack([x[:, 1], np.zeros(len(x))]).ravel()
    scale = np.abs(D).max() * np.abs(rot).max()
    assert np.abs(D @ rot).max() < 1e-12 * scale
    assert np.abs(D @ shear).max() > 1e-3 * scale


def test_paper_rotation_makes_the_cytoplasm_viscosity_irrelevant(tmp_path):
    """With the paper's rotation about O the ring is in quasi-static elastic equilibrium:
    the same steps at μ_c = 10 and 1000 P give the same shapes (to solver tolerance)."""
    from dolfinx_leuko.runners import adhesion
    from dolfinx_leuko.scene import load_scene

    comm = MPI.COMM_WORLD
    out = comm.bcast(str(tmp_path) if comm.rank == 0 else None, root=0)
    rows = []
    for mu in (10.0, 1000.0):
        scene = load_scene(None, ["model.interior_flow=paper_rotation",
                                  f"parameters.cytoplasm_viscosity={mu}",
                                  'shape.contact_length="1.5 um"', 'mesh.edge="40 nm"',
                                  'mesh.margin="0.3 um"', "time.max_steps=3",
                                  'time.first_step="0.01 s"', 'time.fields_every="10 s"',
                                  "output.figures=false"])
        summary = adhesion.run(scene, f"{out}/mu{mu:g}", comm)
        rows.append(summary)
        assert summary["force_balance_residual_max"] < 1e-6
    a, b = rows
    for k in ("end_time_s", "contact_length_t0_um", "shape_ratio_t0"):
        assert a[k] == pytest.approx(b[k], rel=1e-8), k
    if comm.rank == 0:
        import csv

        ha = list(csv.DictReader(open(f"{out}/mu10/history.csv")))
        hb = list(csv.DictReader(open(f"{out}/mu1000/history.csv")))
        assert len(ha) == len(hb) == 4
        for ra, rb in zip(ha, hb):
            for k in ("shape_ratio", "height_um", "contact_length_um", "edge_density_ratio"):
                assert float(ra[k]) == pytest.approx(float(rb[k]), rel=1e-7), k


def test_a_bad_model_option_is_one_line_naming_it():
    """A [model] value outside its choices stops with one line: where it came from, the key
    and the allowed values; a mistyped key gets the closest one."""
    from dolfinx_leuko.scene import SceneError, load_scene

    with pytest.raises(SceneError) as e:
        load_scene(None, ["model.kinetic_load=paper"]).resolved()
    msg = str(e.value)
    assert "\n" not in msg and "--set model.kinetic_load=paper" in msg
    assert "'paper_shared'" in msg and "'paper_profile'" in msg
    with pytest.raises(SceneError) as e:
        load_scene(None, ["model.kinetic_lod=local"]).resolved()
    assert "did you mean 'kinetic_load'" in str(e.value)
