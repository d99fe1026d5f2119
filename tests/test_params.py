"""Parameters: units, ranges, defaults from Table 1, derived numbers, clear errors."""

import json
import math
import subprocess
import sys

import pytest

from dolfinx_leuko.params import REGISTRY, ParameterError, make_parameters, to_cgs
from dolfinx_leuko.physics.kinetics import equilibrium_bond_density
from dolfinx_leuko.scene import SceneError, apply_overrides, load_scene


def test_equilibrium_bond_density_table1():
    """Eq 10 for N_r = N_l = 3e10: 1.268e10 cm^-2 (the paper rounds to 1.3e10)."""
    p = make_parameters()
    nb0 = equilibrium_bond_density(p.on_rate, p.off_rate, p.receptor_density, p.ligand_density)
    assert nb0 == pytest.approx(1.268e10, rel=5e-4)
    residual = p.on_rate * (p.ligand_density - nb0) * (p.receptor_density - nb0) - p.off_rate * nb0
    assert abs(residual) < 1e-12 * p.off_rate * nb0 * 1e3


@pytest.mark.parametrize("key,text,cgs", [
    ("cell_radius", "4 um", 4e-4),
    ("blood_viscosity", "1.3 cP", 0.013),
    ("cytoplasm_viscosity", "10 Pa*s", 100.0),
    ("wall_shear_stress", "0.6 Pa", 6.0),
    ("bending_stiffness", "1.15e-16 J", 1.15e-9),
    ("bond_length", "50 nm", 5e-6),
    ("ligand_density", "3e14 1/m**2", 3e10),
    ("on_rate", "5.5e-15 m**2/s", 5.5e-11),
])
def test_units_convert_to_cgs(key, text, cgs):
    assert to_cgs(key, text) == pytest.approx(cgs, rel=1e-12)


def test_range_and_name_errors():
    with pytest.raises(ParameterError, match=r"cell_radius = -1 cm is outside .*\[0.0001, 0.002\]"):
        to_cgs("cell_radius", -1.0)
    with pytest.raises(ParameterError, match="did you mean 'cell_radius'"):
        to_cgs("cell_radus", 1.0)
    with pytest.raises(ParameterError, match="cannot read it as a quantity in cm"):
        to_cgs("cell_radius", "4 seconds")
    with pytest.raises(ParameterError, match="must exceed the cell diameter"):
        make_parameters({"channel_height": "10 um", "cell_radius": "6 um"})
    with pytest.raises(ParameterError, match="not one of"):
        to_cgs("area_rule", "sphere")


def test_every_default_in_its_range():
    for p in REGISTRY.values():
        assert p.source, p.key
        if not p.choices:
            assert p.low <= p.default <= p.high, p.key
            assert to_cgs(p.key, p.default) == p.default


def test_reference_area_rule():
    """Volume/width: A0 = 4 pi R^3 / (3 w) = 44.68 um^2 (docs/model.md §8); circle: pi R^2."""
    p = make_parameters()
    assert p.reference_area * 1e8 == pytest.approx(44.68, abs=5e-3)
    c = p.replace(area_rule="circle")
    assert c.reference_area == pytest.approx(math.pi * 16e-8)


def test_overrides_and_scene_validation(tmp_path):
    d = apply_overrides({"parameters": {}}, ["parameters.wall_shear_stress=9",
                                             "geometry.shape=cap", "resolution.h=[1, 2]"])
    assert d["parameters"]["wall_shear_stress"] == 9
    assert d["geometry"]["shape"] == "cap" and d["resolution"]["h"] == [1, 2]
    bad = tmp_path / "bad.toml"
    bad.write_text('kind = "drag"\ncolour = "red"\n')
    with pytest.raises(SceneError, match="colour"):
        load_scene(bad)
    bad.write_text('kind = "sail"\n')
    with pytest.raises(SceneError, match="kind"):
        load_scene(bad)


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "dolfinx_leuko", *args], capture_output=True,
                          text=True)


def test_dry_run_reports_derived_numbers():
    r = run_cli("run", "--dry-run", "--set", "parameters.ligand_density=5e10")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    nb0 = out["derived"]["initial_bond_density_cm2"]
    assert nb0 == pytest.approx(equilibrium_bond_density(5.5e-11, 1.3, 3e10, 5e10))
    assert out["parameters"]["ligand_density"] == 5e10


def test_cli_errors_are_one_line():
    r = run_cli("run", "--set", "parameters.bending_stiffness=-3")
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0
    assert "bending_stiffness = -3 erg is outside the validated range" in r.stderr
    r = run_cli("run", "no-such-scene.toml")
    assert r.returncode == 2 and "scene file not found" in r.stderr


@pytest.mark.parametrize("args,words", [
    (["scenes/peel.toml", "--set", "load.pul=3"], "--set load.pul=3: unknown key 'pul' in [load]"),
    (["--set", "mesh.level=9"], "--set mesh.level=9: input should be less than or equal to 6"),
    (["scenes/equilibrium.toml", "--set", 'mesh.h_cut="1 nm"'], "mesh.h_cut = 1e-07 cm"),
    (["scenes/equilibrium.toml"], None),
])
def test_dry_run_validates_the_kind_tables(args, words, repo):
    import os

    r = subprocess.run([sys.executable, "-m", "dolfinx_leuko", "run", "--dry-run", *args],
                       capture_output=True, text=True, cwd=repo, env=dict(os.environ))
    if words is None:
        assert r.returncode == 0, r.stderr
        return
    assert r.returncode == 2
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and words in lines[0], r.stderr
