"""The comparison report: statements matched to runs, verdicts, traceability."""

import json

from dolfinx_leuko.io.report import write


def _run(folder, tau, tp, nb0=1.2685e10, commit="abc123", onset=None, kts=3.96):
    folder.mkdir(parents=True)
    (folder / "summary.json").write_text(json.dumps({
        "kind": "adhesion", "peeling_time_s": tp, "initial_bond_density_cm2": nb0,
        "onset_from_dyn_cm2": onset,
        "contact_length_tp_um": 2.0, "wall_contact_length_tp_um": 2.0 + tau,
        "parameters": {"wall_shear_stress": tau, "receptor_density": 3e10,
                       "ligand_density": 3e10, "bending_stiffness": 1.15e-9,
                       "cytoplasm_viscosity": 100.0, "transition_stiffness": kts},
        "provenance": {"commit": commit, "dirty": False}}))


def test_report_trends_and_sources(tmp_path):
    _run(tmp_path / "runs" / "a", 3.0, 1.2)
    _run(tmp_path / "runs" / "b", 9.0, 0.4)
    _run(tmp_path / "runs" / "c", 6.0, 0.6)
    _run(tmp_path / "runs" / "d", 6.0, 0.2, kts=3.90)
    md = write(tmp_path / "rep", [tmp_path / "runs"]).read_text()
    rows = {line.split("|")[1].strip(): line for line in md.splitlines() if line.startswith("| ")}
    assert "1.268e+10" in rows["initial bond density N_b0 (eq 10), N_r = N_l = 3e10 cm⁻²"]
    trend = rows["t_p against τ_w (3 → 6 → 9)"]
    assert "| agrees (test: t_p falls at every step of τ_w) |" in trend
    assert "commit abc123" in trend
    assert "| partly (test: " in rows["contact length at t_p against τ_w"]
    assert "| agrees (test: " in rows["t_p against K_ts (slip bonds)"]
    assert (tmp_path / "rep" / "report.html").exists()
    for line in rows.values():  # every number of ours names its folder and commit
        cells = [c.strip() for c in line.split("|")]
        if cells[3] != "no run here speaks to it" and cells[1] != "statement":
            assert "commit abc123" in cells[4], line


def test_report_says_when_the_paper_is_not_met(tmp_path):
    _run(tmp_path / "runs" / "a", 3.0, 0.3)
    _run(tmp_path / "runs" / "b", 9.0, 0.5)
    md = write(tmp_path / "rep", [tmp_path / "runs"]).read_text()
    trend = next(line for line in md.splitlines() if line.startswith("| t_p against τ_w"))
    assert "| differs (test: t_p falls at every step of τ_w) |" in trend
    assert "no run here speaks to it" in md  # e.g. the Fig 7 minimum: no drag study given


def test_a_flow_onset_is_not_the_papers_t0(tmp_path):
    """A run started from τ_w0 (time.onset_from) does not enter the t0/t_p comparisons."""
    _run(tmp_path / "runs" / "a", 3.0, 1.2)
    _run(tmp_path / "runs" / "b", 9.0, 0.4, onset=1.0)
    md = write(tmp_path / "rep", [tmp_path / "runs"]).read_text()
    trend = next(line for line in md.splitlines() if line.startswith("| t_p against τ_w"))
    assert "no run here speaks to it" in trend


def _tilt_run(folder, tau, tilt, zone=0.03):
    _run(folder, tau, 1.0)
    s = json.loads((folder / "summary.json").read_text())
    s.update(bond_tilt_deg_tp=tilt, peeling_zone_ratio_tp=zone)
    (folder / "summary.json").write_text(json.dumps(s))


def _row(md, start):
    return next(line for line in md.splitlines() if line.startswith(f"| {start}"))


def _verdict(line):
    return line.split("|")[5].strip()


def test_range_verdicts_state_and_apply_their_tolerance(tmp_path):
    """45.5-65°: inside is "within"; up to 10 % beyond an end "close"; 77.8° "differs"."""
    cases = {"in": ([50.0, 60.0], "within"), "near": ([50.0, 70.0], "close"),
             "far": ([50.0, 77.8], "differs"), "low": ([42.0, 50.0], "close")}
    for name, (tilts, verdict) in cases.items():
        for tau, tilt in zip((3.0, 9.0), tilts):
            _tilt_run(tmp_path / name / f"t{tau:g}", tau, tilt)
        md = write(tmp_path / f"rep-{name}", [tmp_path / name]).read_text()
        cell = _verdict(_row(md, "mean bond tilt θ"))
        assert cell.split(" ")[0] == verdict, (name, cell)
        # the tolerance is stated
        assert cell.endswith("(test: inside 45.5–65°; close: at most 10 % beyond an end, "
                             "40.95–71.5°)"), cell
    assert "within: inside the paper's range" in md  # and explained once


def test_every_verdict_states_its_criterion(tmp_path):
    _run(tmp_path / "runs" / "a", 3.0, 1.2)
    _run(tmp_path / "runs" / "b", 9.0, 0.4)
    _run(tmp_path / "runs" / "c", 6.0, 0.6)
    md = write(tmp_path / "rep", [tmp_path / "runs"]).read_text()
    rows = [line for line in md.splitlines() if line.startswith("| ")][1:]
    judged = [r for r in rows if _verdict(r) != "—"]
    assert len(judged) >= 4
    for r in judged:
        v = _verdict(r)
        word, _, why = v.partition(" (test: ")
        assert word in ("within", "close", "agrees", "partly", "differs"), v
        assert why.endswith(")") and len(why) > 8, v
    assert _verdict(_row(md, "initial bond density")) == (
        "agrees (test: within 5 % of 1.3e10 cm⁻²)")
    # 0.6 s against 3.8 s
    assert _verdict(_row(md, "peeling time t_p at τ_w = 6")) == (
        "differs (test: within 25 % of 3.8 s: 2.85–4.75 s)")


def test_figure_paths_are_relative_to_the_report(tmp_path):
    import shutil

    runs = tmp_path / "work" / "runs"
    _run(runs / "a", 3.0, 1.2)
    (runs / "a" / "histories.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    (runs / "my study").mkdir()
    (runs / "my study" / "study.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    out = tmp_path / "work" / "reports" / "r1"
    write(out, [runs])
    html_text = (out / "report.html").read_text()
    md = (out / "report.md").read_text()
    assert 'src="../../runs/a/histories.png"' in html_text
    assert 'src="../../runs/my%20study/study.png"' in html_text
    assert "](../../runs/a/histories.png)" in md
    assert all(str(tmp_path) not in p.split('"')[0] for p in html_text.split('src="')[1:])
    # the report and the runs move together: the images are still found
    shutil.move(tmp_path / "work", tmp_path / "moved")
    html_moved = (tmp_path / "moved" / "reports" / "r1" / "report.html").read_text()
    for src in [p.split('"')[0] for p in html_moved.split('src="')[1:]]:
        from urllib.parse import unquote

        assert (tmp_path / "moved" / "reports" / "r1" / unquote(src)).exists(), src


def test_report_has_one_table_per_closure(tmp_path):
    """Runs of this code's closure and of the paper's are judged apart: each closure's table
    holds only its own t_p, and the balance angle and β are judged against the paper."""
    _run(tmp_path / "runs" / "local", 6.0, 0.64)
    _run(tmp_path / "runs" / "paper", 6.0, 6.3)
    f = tmp_path / "runs" / "paper" / "summary.json"
    s = json.loads(f.read_text())
    s.update(model={"start": "circle", "kinetic_load": "paper_profile"},
             bond_force_angle_deg_tp=52.0, shape_change_ratio=0.81)
    f.write_text(json.dumps(s))
    md = write(tmp_path / "rep", [tmp_path / "runs"]).read_text()
    local, paper = md.split("## Closure: paper")
    assert "## Closure: this code's" in local
    assert "start circle" in paper.splitlines()[0] and "kinetic_load paper_profile" in paper
    assert "0.640 s" in _row(local, "peeling time t_p") and "6.3" not in _row(local, "peeling")
    assert "6.300 s" in _row(paper, "peeling time t_p")
    assert _verdict(_row(paper, "bond force angle")).startswith("within")
    assert _verdict(_row(paper, "shape change β")).startswith("within")
    assert "no run here speaks to it" in _row(local, "shape change β")
