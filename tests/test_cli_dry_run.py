"""``run --dry-run`` prints its report and writes no file: a finished run stays as it is."""

import json
import os
import subprocess
import sys

from dolfinx_leuko.cli import build_parser


def tree(folder):
    return {str(p.relative_to(folder)): p.read_bytes() if p.is_file() else None
            for p in sorted(folder.rglob("*"))}


def dry_run(repo, cwd, *args):
    return subprocess.run([sys.executable, "-m", "dolfinx_leuko", "run", *args, "--dry-run"],
                          capture_output=True, text=True, cwd=cwd,
                          env={**os.environ, "PYTHONPATH": repo})


def test_dry_run_leaves_a_finished_run_alone(repo, tmp_path):
    run = tmp_path / "results" / "drag"
    run.mkdir(parents=True)
    (run / "summary.json").write_text(json.dumps({"kind": "drag", "drag_force_dyn": 1.5e-5}))
    (run / "scene.toml").write_text('kind = "drag"\n')
    before = tree(tmp_path)
    r = dry_run(repo, tmp_path, os.path.join(repo, "scenes", "drag.toml"))
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    assert report["dry_run"] is True and report["scene"]["kind"] == "drag"
    assert report["output_folder"] == os.path.join("results", "drag")
    assert tree(tmp_path) == before  # nothing replaced, nothing added


def test_dry_run_with_out_creates_nothing(repo, tmp_path):
    r = dry_run(repo, tmp_path, "--out", str(tmp_path / "new"))
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["output_folder"] == str(tmp_path / "new")
    assert list(tmp_path.iterdir()) == []


def test_help_says_a_dry_run_writes_nothing():
    ap = build_parser()
    run = ap._subparsers._group_actions[0].choices["run"]
    text = " ".join(run.format_help().split())
    assert "writes no file" in text and "JSON on stdout" in text
