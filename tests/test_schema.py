"""The scene schema (dolfinx_leuko/schema.py): one range per shared key, the kinds' defaults,
one list of kinds, and every shipped scene and study valid."""

import math
from pathlib import Path
from typing import get_args

import pytest

from dolfinx_leuko import schema
from dolfinx_leuko.closure import ModelOptions
from dolfinx_leuko.params import make_parameters
from dolfinx_leuko.scene import KINDS, Scene, SceneError, load_scene, load_scene_data

ROOT = Path(__file__).resolve().parent.parent
P = make_parameters()
L_C0 = 2e-4  # parameters.initial_contact_length (cm)

# the defaults of every kind before the schema (the pydantic tables of runners/*.py), in CGS
DEFAULTS = {
    "drag": dict(type="cap", contact_length=L_C0, aspect=None, center_height=None,
                 points=None, level=1, degree=2, h_cut=4e-6),
    "equilibrium": dict(contact_length=L_C0, level=1, edge=2e-6, h_cut=1e-5, tol=1e-8,
                        relax=0.7, max_iterations=60),
    "adhesion": dict(contact_length=L_C0, level=0, edge=2e-6, h_cut=1e-5,
                     interior_size=6e-5, interior_fine=1.6e-5, interior_tol=2e-6,
                     margin=1e-4, ligand_end=None, end=None, limit=None, onset_from=None,
                     after_peeling=1.0,
                     first_step=1e-3, min_step=1e-6, max_step=0.2, max_change=0.02,
                     max_log_change=0.5, kinetics="midpoint", scheme="bdf2", shape_tol=2e-6,
                     flow_tol=2e-6,
                     fields_every=1.0, max_steps=5000, detach_stretch=0.8, tol=1e-8,
                     relax=0.7, rate_law="dembo",
                     checkpoint_every=10, figures=True),
    "peel": dict(contact_length=L_C0, pull=2e-3, repulsion_stiffness=1e6, edge=2e-6,
                 end=30.0, max_change=0.02, max_step=0.05, detach_stretch=1.0,
                 rate_law="dembo"),
}


def kinds_taking(dotted: str) -> list[str]:
    return [k.name for k in schema.KINDS.values()
            if any(key.dotted == dotted for key in k.keys)]


def scene_with(kind: str, dotted: str, value, source: str = "test.toml") -> Scene:
    table, name = dotted.split(".")
    return load_scene_data({"kind": kind, table: {name: value}}, source)


def test_one_list_of_kinds():
    from dolfinx_leuko.runners import RUNNERS

    assert tuple(KINDS) == tuple(schema.KINDS) == tuple(RUNNERS)
    assert get_args(Scene.model_fields["kind"].annotation) == tuple(KINDS)
    assert set(DEFAULTS) == set(KINDS)


@pytest.mark.parametrize("dotted", sorted(schema.SHARED))
def test_a_shared_key_has_one_range(dotted):
    """Every kind that takes a shared key takes it with the same unit, range and meaning
    (only the default may differ), and it is shared by more than one kind."""
    ref = schema.SHARED[dotted]
    kinds = kinds_taking(dotted)
    assert len(kinds) >= 2, (dotted, kinds)
    for kind in kinds:
        key = schema.KINDS[kind].key(ref.name)
        assert (key.table, key.type, key.unit, key.low, key.high, key.low_open, key.choices,
                key.description, key.default_from) == \
            (ref.table, ref.type, ref.unit, ref.low, ref.high, ref.low_open, ref.choices,
             ref.description, ref.default_from), (dotted, kind)
        assert key.description


def _inside_and_outside(key):
    lo, hi = key.bounds(P)
    inside = 0.5 * (lo + hi) if math.isfinite(hi) else 2.0 * lo + 1.0
    outside = [2.0 * hi + 1.0] if math.isfinite(hi) else []
    outside.append(lo if key.low_open else (lo / 2 if lo > 0 else lo - 1.0))
    if key.type == "int":
        inside, outside = int(inside), [int(v) for v in outside]
    return inside, outside


@pytest.mark.parametrize("dotted", sorted(k for k, v in schema.SHARED.items()
                                          if v.type in ("quantity", "number", "int")))
def test_a_shared_range_is_the_same_for_every_kind(dotted):
    """A value in the range is taken by every kind with the key, one outside is refused by
    all of them with one message naming the file, the key, the value and the range."""
    key = schema.SHARED[dotted]
    inside, outside = _inside_and_outside(key)
    for kind in kinds_taking(dotted):
        got = getattr(scene_with(kind, dotted, inside).resolved(), key.name)
        assert got == pytest.approx(inside, rel=1e-12), (kind, dotted)
        for bad in outside:
            with pytest.raises(SceneError) as e:
                scene_with(kind, dotted, bad).resolved()
            msg = str(e.value)
            assert "\n" not in msg and msg.startswith("test.toml: "), msg
            if key.type == "int":  # pydantic's words: 'input should be less than or equal'
                assert key.name in msg and "input should be" in msg, msg
            else:
                assert f"{dotted} = {bad:g}" in msg, msg
                assert f"outside the validated range {key.range_text(P)}" in msg, msg


def test_a_choice_is_refused_by_every_kind_with_its_choices():
    for kind in kinds_taking("solver.rate_law"):
        assert scene_with(kind, "solver.rate_law", "bell").resolved().rate_law == "bell"
        with pytest.raises(SceneError) as e:
            scene_with(kind, "solver.rate_law", "bel").resolved()
        assert "solver.rate_law = 'bel'" in str(e.value) and "'dembo'" in str(e.value)
        assert "did you mean 'bell'?" in str(e.value)


def test_the_ranges_chosen():
    """The unified ranges (the union of what the scenes, studies and tests use)."""
    R = P.cell_radius
    assert schema.SHARED["shape.contact_length"].bounds(P) == pytest.approx((1e-5, 1.99 * R))
    assert schema.SHARED["mesh.h_cut"].bounds(P) == pytest.approx((1e-8, 0.2 * R))
    assert schema.SHARED["mesh.edge"].bounds(P) == (1e-7, 1e-5)
    assert schema.SHARED["time.end"].bounds(P) == (1e-6, 1e5)
    assert schema.SHARED["time.max_step"].bounds(P) == (1e-8, 1e3)
    assert schema.SHARED["time.max_change"].range_text(P) == "(0, 0.5]"
    assert schema.SHARED["mesh.level"].bounds(P) == (0, 6)


@pytest.mark.parametrize("kind", sorted(DEFAULTS))
def test_resolved_defaults_are_the_previous_ones(kind):
    cfg = Scene(kind=kind).resolved()
    names = [k.name for k in schema.KINDS[kind].keys]
    assert sorted(names) == sorted(DEFAULTS[kind])
    for name, want in DEFAULTS[kind].items():
        got = getattr(cfg, name)
        if isinstance(want, float):
            assert isinstance(got, float) and got == pytest.approx(want, rel=1e-12), name
        else:
            assert got == want and type(got) is type(want), name
    if kind == "adhesion":
        assert cfg.model == ModelOptions()
    tables = cfg.tables()
    assert {n for t, v in tables.items() if t != "model" for n in v} == set(names)


def test_the_default_contact_is_the_parameter():
    sc = load_scene_data({"kind": "peel", "parameters": {"initial_contact_length": "3 um"}},
                         "t.toml")
    assert sc.resolved().contact_length == pytest.approx(3e-4, rel=1e-12)


SCENES = sorted((ROOT / "scenes").glob("*.toml")) + [ROOT / "dolfinx_leuko" / "runners" /
                                                      "default.toml"]


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_every_shipped_scene_validates(path):
    sc = load_scene(path)
    cfg = sc.resolved()
    assert cfg.kind == sc.kind


STUDIES = sorted((ROOT / "studies").glob("*.toml"))


@pytest.mark.parametrize("path", STUDIES, ids=[p.stem for p in STUDIES])
def test_every_study_scene_validates(path):
    """Every scene of every study (its base with each point of the sweep)."""
    from dolfinx_leuko.study import expand

    _, items = expand(path, [])
    assert items
    for it in items:
        load_scene_data(it["data"], it["source"]).resolved()


def test_an_error_from_set_names_the_set_item():
    with pytest.raises(SceneError) as e:
        load_scene(ROOT / "scenes" / "equilibrium.toml", ['mesh.h_cut="1 nm"']).resolved()
    assert str(e.value) == ('--set mesh.h_cut="1 nm": mesh.h_cut = 1e-07 cm is below 2 L_b = '
                            '1e-05 cm (parameters.bond_length): the bonded membrane (near y = '
                            'L_b) would be wetted (docs/model.md §2.2)')
    with pytest.raises(SceneError) as e:
        load_scene(ROOT / "scenes" / "drag.toml", ['mesh.h_cut="2 um"']).resolved()
    assert str(e.value) == ('--set mesh.h_cut="2 um": mesh.h_cut = 0.0002 cm is outside the '
                            'validated range [1e-08, 8e-05] cm')


def test_the_bonded_kinds_keep_h_cut_above_twice_the_bond_length():
    """h_cut in its range but below 2 L_b: a drag scene takes it, the bonded kinds do not."""
    assert scene_with("drag", "mesh.h_cut", 5e-6).resolved().h_cut == 5e-6
    for kind in ("equilibrium", "adhesion"):
        with pytest.raises(SceneError, match=r"test.toml: mesh.h_cut = 5e-06 cm is below 2 L_b"):
            scene_with(kind, "mesh.h_cut", 5e-6).resolved()
        assert scene_with(kind, "mesh.h_cut", 1e-5).resolved().h_cut == 1e-5


def test_a_key_in_the_wrong_table_says_where_it_belongs():
    with pytest.raises(SceneError) as e:
        load_scene(None, ["time.level=1"]).resolved()
    msg = str(e.value)
    assert msg.startswith("--set time.level=1: unknown key 'level' in [time]"), msg
    assert "'level' belongs in [mesh]" in msg


def test_a_table_the_kind_does_not_read_is_refused():
    with pytest.raises(SceneError) as e:
        scene_with("drag", "time.end", 1.0).resolved()
    assert "unknown key 'end' in [time] (allowed in the tables of a drag scene" in str(e.value)
    with pytest.raises(SceneError) as e:
        load_scene_data({"kind": "peel", "model": {"start": "circle"}}, "p.toml").resolved()
    assert str(e.value).startswith("p.toml: [model] is read by the adhesion scene only")


def test_the_table_of_keys():
    rows = schema.table()
    assert len(rows) == sum(len(k.keys) for k in schema.KINDS.values())
    assert all(r["description"] for r in rows)
    row = next(r for r in rows if r["kind"] == "drag" and r["key"] == "mesh.h_cut")
    assert row["range"] == "[1e-08, 0.2 R_c] cm" and row["default"] == "0.04 um"


@pytest.mark.parametrize("kind", list(DEFAULTS))
def test_params_scene_lists_every_key_with_the_default_the_code_uses(kind, capsys):
    """``leuko params --scene KIND`` prints one line per key of the kind; each printed
    default, read back as a scene file would give it, is the kind's default in CGS."""
    import ast

    from dolfinx_leuko.cli import main

    assert main(["params", "--scene", kind]) == 0
    lines = capsys.readouterr().out.splitlines()[1:]
    printed = {ln[13:39].strip(): ln[40:74].strip() for ln in lines}
    keys = {key.dotted: key for key in schema.KINDS[kind].keys}
    assert set(printed) == set(keys)
    for dotted, text in printed.items():
        key = keys[dotted]
        if text.startswith("parameters."):
            value = None  # the default comes from the parameter named
            assert text == f"parameters.{key.default_from}"
        else:
            try:
                value = ast.literal_eval(text)
            except (ValueError, SyntaxError):
                value = text  # a string with its unit ("20 nm") or a choice
        expected = DEFAULTS[kind][key.name]
        if isinstance(expected, float):
            expected = pytest.approx(expected, rel=1e-12)  # "20 nm" is 2.0000000000000003e-06 cm
        assert key.resolve(value, P) == expected, dotted
