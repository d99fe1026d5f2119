"""Input errors of the command line: one line ``leuko: error: ...``, exit status 2.

Each names where the value came from (the file or the ``--set`` item), the table and key,
and what is allowed, with the closest allowed name for a typo.
"""

import os
import subprocess
import sys

import pytest


def leuko(repo, *args, cwd=None):
    return subprocess.run([sys.executable, "-m", "dolfinx_leuko", *args], capture_output=True,
                          text=True, cwd=cwd or repo, env=dict(os.environ))


def one_line(r):
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("leuko: error: "), lines[0]
    return lines[0]


def test_unknown_parameter_from_set_names_set_not_the_file(repo):
    line = one_line(leuko(repo, "run", "--dry-run", "--set", "parameters.cell_radus=4e-4"))
    assert line.startswith("leuko: error: --set parameters.cell_radus=4e-4: "), line
    assert "default.toml" not in line
    assert "did you mean 'cell_radius'" in line and "allowed: cell_radius, " in line


def test_bad_parameter_value_from_set(repo):
    line = one_line(leuko(repo, "run", "--dry-run", "--set", "parameters.bending_stiffness=-3"))
    assert line.startswith("leuko: error: --set parameters.bending_stiffness=-3: "), line
    assert "outside the validated range [1e-13, 1e-07] erg" in line


def test_unknown_parameter_in_the_file_names_the_file(repo, tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('kind = "drag"\n[parameters]\nwall_shear_stres = 3\n')
    line = one_line(leuko(repo, "run", str(f), "--dry-run"))
    assert line.startswith(f"leuko: error: {f}: unknown parameter 'parameters.wall_shear_stres'")
    assert "did you mean 'wall_shear_stress'" in line


def test_typo_in_a_kind_table_from_set(repo):
    line = one_line(leuko(repo, "run", "scenes/peel.toml", "--dry-run", "--set", "load.pul=3"))
    assert line.startswith("leuko: error: --set load.pul=3: unknown key 'pul' in [load]"), line
    assert "Extra inputs" not in line
    assert "allowed in the tables of a peel scene: contact_length, pull," in line
    assert line.endswith("did you mean 'pull'?")


@pytest.mark.parametrize("kind,table,typo,right", [
    ("drag", "shape", "contact_lenght", "contact_length"),
    ("drag", "mesh", "levl", "level"),
    ("equilibrium", "mesh", "h_cutt", "h_cut"),
    ("adhesion", "time", "after_peling", "after_peeling"),
    ("peel", "load", "pul", "pull"),
])
def test_typo_in_a_kind_table_in_the_file(repo, tmp_path, kind, table, typo, right):
    f = tmp_path / "typo.toml"
    f.write_text(f'kind = "{kind}"\n[{table}]\n{typo} = 1\n')
    line = one_line(leuko(repo, "run", str(f), "--dry-run"))
    assert line.startswith(f"leuko: error: {f}: unknown key '{typo}' in [{table}] (allowed in "
                           f"the tables of "), line
    assert f" {right}," in line or f" {right})" in line  # the allowed keys are listed
    assert line.endswith(f"did you mean '{right}'?"), line


def test_unknown_table(repo, tmp_path):
    f = tmp_path / "t.toml"
    f.write_text('kind = "drag"\n[shap]\ntype = "cap"\n')
    line = one_line(leuko(repo, "run", str(f), "--dry-run"))
    assert line.startswith(f"leuko: error: {f}: unknown table [shap] (allowed: [parameters], "
                           "[shape], "), line
    assert line.endswith("did you mean [shape]?")
    line = one_line(leuko(repo, "run", str(f), "--dry-run", "--set", "sovler.tol=1"))
    assert "; --set sovler.tol=1: unknown table [sovler] (allowed: [parameters]" in line, line
    assert "did you mean [solver]?" in line
    assert f"{f}: unknown table [shap]" in line  # the file's own is reported too


def test_out_of_range_from_set_is_one_line(repo):
    line = one_line(leuko(repo, "run", "--dry-run", "--set", "mesh.level=9"))
    assert line == "leuko: error: --set mesh.level=9: input should be less than or equal to 6"


def test_bad_kind_suggests(repo, tmp_path):
    f = tmp_path / "k.toml"
    f.write_text('kind = "dreg"\n')
    line = one_line(leuko(repo, "run", str(f), "--dry-run"))
    assert f"{f}: kind = 'dreg': input should be 'drag', 'equilibrium'" in line
    assert "did you mean 'drag'?" in line


@pytest.mark.parametrize("args,words", [
    (["run", "--np", "abc"], "--np 'abc': expected a positive whole number of MPI ranks"),
    (["run", "--np", "0"], "--np '0': expected a positive whole number of MPI ranks"),
    (["run", "--bogus"], "arguments: --bogus"),
    (["frobnicate"], "invalid choice: 'frobnicate'"),
    (["fit", "no-such.csv"], "fit: no such data file: no-such.csv"),
])
def test_command_line_errors_are_one_line_status_2(repo, args, words):
    line = one_line(leuko(repo, *args))
    assert words in line, line
