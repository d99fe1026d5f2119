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
    assert "| agrees |" in trend and "commit abc123" in trend
    assert "| partly |" in rows["contact length at t_p against τ_w"]
    assert "| agrees |" in rows["t_p against K_ts (slip bonds)"]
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
    assert "| differs |" in trend
    assert "no run here speaks to it" in md  # e.g. the Fig 7 minimum: no drag study given


def test_a_flow_onset_is_not_the_papers_t0(tmp_path):
    """A run started from τ_w0 (time.onset_from) does not enter the t0/t_p comparisons."""
    _run(tmp_path / "runs" / "a", 3.0, 1.2)
    _run(tmp_path / "runs" / "b", 9.0, 0.4, onset=1.0)
    md = write(tmp_path / "rep", [tmp_path / "runs"]).read_text()
    trend = next(line for line in md.splitlines() if line.startswith("| t_p against τ_w"))
    assert "no run here speaks to it" in trend
