"""docs/robust_control.md quotes the numbers validation/robust_bounds.py computes, and the script
keeps running."""

from __future__ import annotations

import json

import pytest

from .scripts import ROOT, validation_script


def _bounds():
    return validation_script("robust_bounds")


def test_the_page_quotes_the_computed_numbers():
    rb = _bounds()
    res = json.loads((ROOT / "validation" / "results" / "robust_bounds.json").read_text())
    text = (ROOT / "docs" / "robust_control.md").read_text()
    i, j = text.index(rb.BEGIN), text.index(rb.END) + len(rb.END)
    assert text[i:j] == rb.doc_block(res), (
        "docs/robust_control.md disagrees with validation/results/robust_bounds.json: run "
        "python validation/robust_bounds.py --write-doc")


def test_the_script_runs_and_its_numbers_hang_together(tmp_path):
    rb = _bounds()
    assert rb.main(["--duration", "1.5", "--poses", "100", "--samples", "40", "--out",
                    str(tmp_path)]) == 0
    res = json.loads((tmp_path / "robust_bounds.json").read_text())
    M, b, g = res["M"], res["bounds"], res["gains"]
    assert 40 < M["trajectory"]["ratio"] < 70 and M["trajectory"]["lambda_min"] > 3
    assert M["model_error_norm"] == pytest.approx(39.0, abs=1.0)
    assert b["d_inf2"] == pytest.approx(450.0, rel=1e-6)
    assert b["s_ultimate"] ** 2 == pytest.approx(
        M["trajectory"]["ratio"] * g["rho"] * g["eps"] / g["alpha1"], rel=1e-12)
    assert res["start"]["s0"] == pytest.approx(1.895, abs=0.01)
    for run in res["runs"].values():  # the runs stay where the proof's hypothesis holds ...
        assert run["delta_max"] < g["rho"]
        assert run["e_max_after_1s"] < b["e_ultimate"] / 100  # ... far inside its e bound
    assert res["balls"]["s0"]["fraction_over_rho"] > 0.1  # ... which is not global
