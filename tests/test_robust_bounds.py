"""docs/robust_control.md quotes the numbers validation/robust_bounds.py computes, and the script
keeps running."""

from __future__ import annotations

import json
import math

import numpy as np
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
    assert rb.main(["--duration", "1.5", "--poses", "100", "--samples", "40",
                    "--tube-samples", "20", "--validate-budget", "300", "--validate-scale", "4",
                    "--out", str(tmp_path)]) == 0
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
    pg, cg = res["paper_gains"], res["found_gains"]
    assert pg["closes"] is False and pg["delta_bound_on_omega"] > pg["rho_f"]
    assert pg["c_ult"] == pytest.approx(
        g["rho"] * g["eps"] * max(t["lambda_max"] for t in res["tubes"]) / g["alpha1"] / 2)
    assert cg["closes"] is True and cg["omega"]["delta_bound"] < cg["gains"]["rho_f"]
    assert len(cg["rms"]) == 6 and cg["force_range"][0] < cg["force_range"][1]
    assert 0 < cg["ultimate_e_bound"] < cg["omega"]["e_bound"]
    # boxes this coarse cannot bound M's change on a budget of 300: not proved, and said so
    assert res["validated"]["proved"] is False and res["validated"]["why_not"]
    assert cg["validated"] is False and cg["kind"] == "estimated"


def test_the_stored_proof_hangs_together():
    """The stored result at the gains found: validated constants that bound the estimated
    ones' samples, a decrease condition that holds with them, and a workspace proof."""
    rb = _bounds()
    res = json.loads((ROOT / "validation" / "results" / "robust_bounds.json").read_text())
    v, cg = res["validated"], res["found_gains"]
    assert cg["validated"] is v["proved"]
    assert v["proved"], v.get("why_not")
    t = v["tube"]
    assert t["validated"] is True and all(x["validated"] is False for x in res["tubes"])
    est = next(x for x in res["tubes"] if x["radius"] >= t["radius"])
    for name in rb.ERROR_NAMES:  # a bound lies beyond every sampled value
        if name in rb.LOWER:
            assert t[name] <= est["sample_extreme"][name]
        else:
            assert t[name] >= est["sample_extreme"][name]
    om = v["certificate"]["omega"]
    assert om["e_P_bound"] <= t["radius"] and v["workspace"]["radius"] >= om["e_P_bound"]
    assert om["delta_bound"] < v["delta_tolerated"] and v["decrease_margin"] > 1e-6
    ws = v["workspace"]
    assert ws["proved"] and ws["boxes_failing"] == 0
    assert ws["stroke"][0] <= ws["leg_length_min"] <= ws["leg_length_max"] <= ws["stroke"][1]
    assert ws["condition_max"] <= ws["condition_limit"] and ws["tilt_max"] <= ws["cone_limit"]
    K = v["certificate"]["gains"]["K"]
    g = cg["gains"]
    s_star = rb.threshold(om["delta_bound"] + res["d_bar"], K, g["rho_f"], g["eps"])
    assert math.sqrt(2 * om["c"] / t["lambda_max"]) >= s_star


def test_the_decrease_threshold_is_the_root_of_its_quadratic():
    rb = _bounds()
    for D, K, rho, eps in ((500.0, 10.5, 2000.0, 0.01), (1900.0, 200.0, 2000.0, 0.1),
                           (3000.0, 10.5, 2000.0, 0.01)):
        s = rb.threshold(D, K, rho, eps)
        assert s > 0
        assert K * s * s + (K * eps + rho - D) * s - D * eps == pytest.approx(0.0, abs=1e-9 * D)
        # beyond it V̇'s bound ‖s‖·(D − K‖s‖ − ρ‖s‖/(‖s‖ + ε)) is negative, before it positive
        for x, sign in ((1.01 * s, -1), (0.99 * s, 1)):
            assert np.sign(D - K * x - rho * x / (x + eps)) == sign


def test_with_an_exact_model_the_argument_closes_down_to_the_disturbance_alone():
    """With no model error the certificate's Δ̄ is 0: every set is invariant and the ultimate
    bound is the disturbance's, s* = ε·d/(β·ρf − d) to first order (K small)."""
    rb = _bounds()
    tube = {"radius": 1.0, "dM": 0.0, "a_s": 0.0, "a_e": 0.0, "dC": 0.0, "dG": 0.0,
            "lambda_min": 4.0, "lambda_max": 100.0, "q2": 1.0}
    P = np.diag([100.0, 100.0, 100.0, 4.0, 4.0, 4.0])
    cert = rb.Certificate([tube], {"xd_dot_max": 0.2, "xdd_max": 1.5},
                          lambda a: np.full(6, 0.01 * a), P, 0.05, 20.0)
    out = cert.check(50.0, 1e-6, 2000.0, 0.01)
    assert out["closes"] and out["delta_bound_on_smallest_omega"] == 0.0
    s_star = rb.threshold(20.0, 1e-6 + 0.5 + 0.005, 2000.0, 0.01)
    assert s_star == pytest.approx(0.01 * 20.0 / (2000.0 - 20.0), rel=1e-3)
    assert out["ultimate_s_bound"] == pytest.approx(math.sqrt(100.0 / 4.0) * s_star, rel=1e-9)


@pytest.mark.parametrize("d, theta_deg, omega", [(0.40, 2.0, 2 * math.pi),
                                                 (0.40, 2.0, 2 * math.pi * 356 / 60),
                                                 (0.30, 10.0, 3.0)])
def test_the_closed_form_reference_bounds_hold_at_every_sample_and_are_close(d, theta_deg,
                                                                             omega):
    import crusher_pin as cp

    rb = _bounds()
    theta = math.radians(theta_deg)
    bound = rb.reference_bounds(d, theta, omega)
    traj = cp.PrecessionTrajectory(d, theta, omega, check=False)
    _, V, A = traj(np.linspace(0.0, traj.period, 200_001))
    v, a = np.linalg.norm(V, axis=1).max(), np.linalg.norm(A, axis=1).max()
    assert v <= bound["xd_dot_max"] and a <= bound["xdd_max"]  # never below a real value
    if theta_deg == 2.0:  # at the operating points the slack is small (the factor 1/√(1 − sin θ)
        # and ‖Ė·Θ̇‖ ≤ ‖Θ̇‖²; at 10° they give 8 % and 27 %)
        assert bound["xd_dot_max"] < 1.02 * v and bound["xdd_max"] < 1.06 * a
    assert bound["validated"] is True
