"""The entry point (``leuko``, ``python3 -m dolfinx_leuko``) takes ./leuko's subcommands."""

import json
import os
import subprocess
import sys

import pytest

from dolfinx_leuko import __version__
from dolfinx_leuko.cli import COMMANDS, main


def leuko(*args, **kw):
    return subprocess.run([sys.executable, "-m", "dolfinx_leuko", *args], capture_output=True,
                          text=True, env=dict(os.environ), **kw)


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f"dolfinx_leuko {__version__}"


def test_help_lists_every_subcommand(capsys):
    assert main(["help"]) == 0
    text = capsys.readouterr().out
    for cmd in COMMANDS:
        assert f"    {cmd} " in text or f"    {cmd}\n" in text, cmd


def test_python_and_mpirun_run_programs_of_this_environment():
    r = leuko("python", "-c", "import sys; print(sys.executable)")
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == sys.executable
    r = leuko("mpirun", "-n", "1", sys.executable, "-c", "print('ranks ok')")
    assert r.returncode == 0, r.stderr
    assert "ranks ok" in r.stdout


def test_shell_and_env():
    r = leuko("shell", "-c", "echo $0")
    assert r.returncode == 0 and r.stdout.strip() == "bash", r.stderr
    r = leuko("env", "path")
    assert r.returncode == 0 and r.stdout.strip() == sys.prefix
    r = leuko("env", "info")
    assert r.returncode == 0, r.stderr
    assert f"dolfinx_leuko={__version__}" in r.stdout.splitlines()
    r = leuko("env", "frob")
    assert r.returncode == 2
    assert r.stderr.strip() == ("leuko: error: env frob: expected one of build, rebuild, path, "
                                "info")


def test_np_starts_mpirun(monkeypatch):
    """``--np 2`` outside mpirun starts the same command, without --np, on 2 ranks."""
    calls = []

    def execvp(prog, argv):
        calls.append(argv)
        raise SystemExit(0)

    for var in ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setattr(os, "execvp", execvp)
    with pytest.raises(SystemExit):
        main(["run", "--np", "2", "--dry-run", "--set", "mesh.level=1"])
    assert calls == [["mpirun", "-n", "2", sys.executable, "-m", "dolfinx_leuko", "run",
                      "--dry-run", "--set", "mesh.level=1"]]


def test_np_under_mpirun_must_match(monkeypatch, capsys):
    monkeypatch.setenv("OMPI_COMM_WORLD_SIZE", "1")
    assert main(["run", "--np=2", "--dry-run"]) == 2
    assert capsys.readouterr().err.strip() == (
        "leuko: error: --np 2: this command already runs on 1 MPI rank (give --np or "
        "mpirun -n, not both)")


def test_np_2_really_runs_and_prints_once():
    r = subprocess.run([sys.executable, "-m", "dolfinx_leuko", "run", "--np", "2", "--dry-run",
                        "--set", "parameters.wall_shear_stress=3"], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)  # one report: printed by rank 0 only
    assert out["parameters"]["wall_shear_stress"] == 3.0
