"""README.md, "From Python": the snippet as it stands, run on a tiny scene."""

import json
from pathlib import Path

from mpi4py import MPI

import pytest

README = Path(__file__).resolve().parent.parent / "README.md"
TINY = ['shape.contact_length="1.5 um"', 'mesh.edge="40 nm"', 'mesh.margin="0.3 um"',
        'time.first_step="0.01 s"', 'time.end="0.02 s"']


def snippet() -> str:
    section = README.read_text().split("\n## From Python\n", 1)[1].split("\n## ", 1)[0]
    return section.split("```python\n", 1)[1].split("```", 1)[0]


@pytest.mark.skipif(MPI.COMM_WORLD.size > 1, reason="serial (one folder)")
@pytest.mark.slow
def test_from_python_snippet(tmp_path, monkeypatch, capsys):
    code = snippet()
    assert "load_scene(None, overrides)" in code
    assert "runners.run(scene, out, MPI.COMM_WORLD)" in code
    # the same lines, with the tiny settings put before the snippet's own overrides
    tiny = code.replace("overrides = [", f"overrides = {TINY!r} + [", 1)
    assert tiny != code
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    exec(compile(tiny, str(README), "exec"), ns)
    summary, history, steps = ns["summary"], ns["history"], ns["steps"]
    # the overrides took: τ_w = 9 dyn/cm², μ_c = 50 P (CGS); the run reached its end
    assert summary["parameters"]["wall_shear_stress"] == 9.0
    assert summary["parameters"]["cytoplasm_viscosity"] == 50.0
    assert summary["stopped"] == "" and summary["end_time_s"] == pytest.approx(0.02)
    on_disk = json.loads((tmp_path / "results" / "tau9" / "summary.json").read_text())
    assert on_disk["contact_length_t0_um"] == summary["contact_length_t0_um"]
    assert len(history) == summary["steps"] + 1
    assert history["t_s"].iloc[-1] == pytest.approx(0.02)
    # fields every second by default: t0 and the end
    assert [s["t"] for s in steps] == pytest.approx([0.0, 0.02])
    out = capsys.readouterr().out
    assert f"{summary['contact_length_t0_um']}" in out
