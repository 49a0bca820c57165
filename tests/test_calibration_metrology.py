"""A calibration a metrologist would sign (docs/calibration.md, issue 48): the uncertainty of
every identified value, consistent with the truth's errors; the χ² test; a bad pose or a bad
reading named and excluded, not absorbed; a repeated campaign refused; the files carry it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin import calibration
from crusher_pin.calibration import model
from crusher_pin.cli import main
from crusher_pin.errors import ConfigurationError


@pytest.fixture(scope="module")
def nominal():
    return cp.default_parameters()


@pytest.fixture(scope="module")
def runs(nominal):
    """Three machines as built (0.5 mm hinge and encoder errors), 60 designed poses each."""
    out = []
    for seed in (7, 8, 9):
        m = cp.plant_parameters(nominal, {"hinge_error": 5e-4, "encoder_offset": 5e-4,
                                          "seed": seed})
        out.append((m, calibration.calibrate(m, nominal, poses=60, seed=seed)))
    return out


def test_the_truths_z_scores_and_the_chi2_are_those_of_a_model_that_holds(runs):
    """Over the 3 × 42 identified values the truth lies within the stated uncertainties as a
    standard normal would (RMS of the z-scores in [0.7, 1.3]); each fit's χ² is not
    improbable (P(larger) between 0.001 and 0.999) on its 6n − 42 degrees of freedom."""
    z = []
    for m, res in runs:
        c = res.calibration
        assert c.dof == 6 * 60 - 42 and 1e-3 < c.chi2_p < 0.999
        z.append((c.theta - model.theta_of(m)) / c.uncertainty)
        assert c.outliers == [] and np.abs(c.normalised_residuals).max() < 5.0
    assert 0.7 <= float(np.sqrt(np.mean(np.concatenate(z) ** 2))) <= 1.3


@pytest.mark.parametrize("case, what", [("pose", "the pose"), ("reading", "leg 3's reading")])
def test_one_bad_pose_or_reading_is_named_and_excluded(nominal, runs, case, what):
    m, res = runs[0]
    camp = res.campaign
    poses, readings = camp.poses.copy(), camp.readings.copy()
    if case == "pose":
        poses[17, 0] += 1e-3
    else:
        readings[17, 2] += 1e-3
    cal = calibration.identify(dataclasses.replace(camp, poses=poses, readings=readings),
                               nominal)
    (o,) = cal.outliers
    assert o["row"] == 17 and o["what"] == what and abs(o["normalised_residual"]) > 20
    assert cal.poses == 59
    # the result is the clean campaign's within its own uncertainty, not pulled by the 1 mm
    clean = res.calibration
    assert np.all(np.abs(cal.theta - clean.theta) < 2 * clean.uncertainty)


def test_a_campaign_repeated_is_refused_on_the_command_line_in_one_line(nominal, runs, tmp_path,
                                                                        capsys):
    camp = runs[0][1].campaign
    twice = calibration.Campaign(np.vstack([camp.poses, camp.poses]),
                                 np.vstack([camp.readings, camp.readings]))
    path = calibration.write_csv(tmp_path / "twice.csv", twice)
    out = tmp_path / "cal"
    assert main(["calibrate", "--measurements", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "rows 1 and 61 are the same pose" in err[0] and not out.exists()


def test_the_files_carry_the_uncertainty_and_the_outliers(runs, tmp_path):
    out = tmp_path / "cal"
    assert main(["calibrate", "--machine-seed", "7", "--out", str(out)]) == 0
    import json

    rep = json.loads((out / "calibration.json").read_text())
    assert set(rep["uncertainty"]) == set(model.NAMES) and rep["outliers"] == []
    assert all(0 < v < 2e-3 for v in rep["uncertainty"].values())
    assert all(0 < v for v in rep["pose_uncertainty_gyration"])
    text = (out / "calibrated.toml").read_text()
    assert "encoder_offsets_u_mm" in text and "base_offsets_u_mm" in text
    back = cp.CrusherParameters.from_file(out / "calibrated.toml")  # still reads back
    assert back.encoder_offsets is not None


def test_a_prior_toward_the_drawing_keeps_the_unseen_directions_there(nominal, runs):
    """With the drawing's tolerance as a prior every uncertainty is at most the tolerance,
    the parameters come closer to the truth than without it (the directions the campaign
    does not see no longer wander), and the truth's z-scores stay consistent."""
    z, closer = [], 0
    for m, res in runs:
        free = res.calibration
        c = calibration.identify(res.campaign, nominal, prior=5e-4)
        assert np.all(c.uncertainty <= 5e-4 * (1 + 1e-9))
        truth = model.theta_of(m)
        closer += np.linalg.norm(c.theta - truth) < np.linalg.norm(free.theta - truth)
        z.append((c.theta - truth) / c.uncertainty)
    assert closer == len(runs)
    assert 0.7 <= float(np.sqrt(np.mean(np.concatenate(z) ** 2))) <= 1.3


def _csv(tmp_path, camp, name, poses=None, readings=None):
    c = calibration.Campaign(camp.poses if poses is None else poses,
                             camp.readings if readings is None else readings)
    return calibration.write_csv(tmp_path / name, c)


@pytest.mark.parametrize("edit, cause", [
    (lambda p, r: (p * np.r_[[1e3] * 3, [1.0] * 3], r), "in millimetres"),
    (lambda p, r: (p * np.r_[[1.0] * 3, [np.degrees(1.0)] * 3] + np.r_[[0.0] * 3, [5.0] * 3],
                   r), "in degrees"),
    (lambda p, r: (p, r * 1e3), "readings reach .* in millimetres"),
    (lambda p, r: (p, r[:, ::-1]), "reverse order"),
    (lambda p, r: (p, r + 0.05), "another machine"),
])
def test_a_campaign_in_other_units_order_or_machine_is_refused_naming_the_cause(
        runs, tmp_path, capsys, edit, cause):
    camp = runs[0][1].campaign
    poses, readings = edit(camp.poses.copy(), camp.readings.copy())
    path = _csv(tmp_path, camp, "bad.csv", poses, readings)
    assert main(["calibrate", "--measurements", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and not (tmp_path / "o").exists()
    import re

    assert re.search(cause, err[0]), err[0]


@pytest.mark.parametrize("poses, noise, lacks", [
    (lambda n: calibration.design(n, 7, seed=0), None, "7 poses"),
    (lambda n: np.asarray(n.home_pose) + np.random.default_rng(0).uniform(-1, 1, (60, 6))
     * np.r_[[2e-3] * 3, [np.radians(0.2)] * 3], None, "tilts within"),
    (lambda n: calibration.gyration_poses(60), None, "too weak to identify the machine"),
    (lambda n: calibration.design(n, 60, seed=0), (1e-4, 2e-4), "an instrument of 100 µm"),
])
def test_weak_campaigns_are_refused_before_the_fit_naming_what_they_lack(nominal, runs, poses,
                                                                         noise, lacks):
    m = runs[0][0]
    camp = calibration.simulate(m, poses(nominal), noise or calibration.POSE_NOISE, 1e-6, 0.0, 0)
    with pytest.raises(ConfigurationError, match="too weak") as err:
        calibration.identify(camp, nominal)
    assert lacks in str(err.value)


def test_a_registered_campaign_is_calibrated_as_if_the_instruments_frame_were_the_base(
        nominal, runs, tmp_path):
    """A 1 mm / 1 mrad instrument frame: absorbed without registration (the residual as
    clean, the pose ~1 mm off); registered from 8 exact reference points, the calibration is
    the clean one's; through the CLI the same, the frame in calibration.json."""
    from crusher_pin.calibration import registration as reg
    from crusher_pin.machine.rotations import rpy_matrix

    m, res = runs[0]
    true = reg.Registration(rpy_matrix(np.array([1e-3, -1e-3, 1e-3])),
                            np.array([1e-3, -1e-3, 1e-3]), 0.0, 0)
    inst = reg.from_base(res.campaign, true)
    ang = np.radians(np.arange(8) * 45.0)
    base = np.stack([0.35 * np.cos(ang), 0.35 * np.sin(ang), np.zeros(8)], axis=1)
    found = reg.register(base, base @ true.R.T + true.t)
    np.testing.assert_allclose(found.R, true.R, atol=1e-12)
    np.testing.assert_allclose(found.t, true.t, atol=1e-12)
    cal = calibration.identify(reg.to_base(inst, found), nominal)
    np.testing.assert_allclose(cal.theta, res.calibration.theta, rtol=0, atol=1e-9)
    blind = calibration.identify(inst, nominal)  # the frame absorbed by the hinges
    assert blind.residual_rms_after < 1.2 * res.calibration.residual_rms_after
    assert np.abs(blind.theta - res.calibration.theta).max() > 5e-4
    points = tmp_path / "points.csv"
    points.write_text(",".join(reg.HEADER) + "\n" + "\n".join(
        ",".join(repr(float(v)) for v in np.r_[b, b @ true.R.T + true.t]) for b in base) + "\n")
    path = calibration.write_csv(tmp_path / "inst.csv", inst)
    out = tmp_path / "cal"
    assert main(["calibrate", "--measurements", str(path), "--reference-points", str(points),
                 "--out", str(out)]) == 0
    import json

    frame = json.loads((out / "calibration.json").read_text())["registration"]
    np.testing.assert_allclose(frame["translation_m"], true.t, atol=1e-9)


@pytest.mark.parametrize("base, measured, match", [
    (np.zeros((2, 3)), np.zeros((2, 3)), "on a line"),
    (np.eye(3), np.eye(3) + np.array([[0, 0, 0], [0, 0, 0], [0.01, 0, 0]]), "misfit"),
    (np.eye(3), np.zeros((4, 3)), r"\(k, 3\) alike"),
])
def test_reference_points_that_cannot_fix_a_frame_are_refused(base, measured, match):
    from crusher_pin.calibration import registration as reg

    with pytest.raises(ConfigurationError, match=match):
        reg.register(base, measured)


def test_held_out_poses_give_iso_9283_accuracy_and_repeatability(nominal, runs):
    """A campaign split: every 5th pose held out, the fit on the rest. With a noise-free
    instrument ISO 9283's pose accuracy is the calibrated geometry's own pose error there
    (the truth's); with the instrument's noise and five visits of each held-out pose the
    repeatability is that noise's (RP_l = l̄ + 3·S_l of a 3-D normal of σ = 10 µm: ~5σ)."""
    from crusher_pin.calibration import holdout

    m = runs[0][0]
    poses = calibration.design(nominal, 60, seed=1)
    exact = calibration.simulate(m, poses, (0.0, 0.0), 1e-6, 0.0, 1)
    fit, held = holdout.split(exact, 0.2)
    assert len(held.poses) == 12 and len(fit.poses) == 48
    cal = calibration.identify(fit, nominal)
    iso = holdout.pose_accuracy(cal.params, held)
    truth = calibration.pose_errors(cal.params, m, held.true_poses)
    np.testing.assert_allclose(iso["AP_P_max_m"], np.linalg.norm(truth[:, :3], axis=1).max(),
                               rtol=0.05)
    assert iso["RP_l_max_m"] is None  # one visit each: no repeatability
    visits = np.repeat(held.true_poses, 5, axis=0)
    noisy = calibration.simulate(m, visits, calibration.POSE_NOISE, 1e-6, 0.0, 2)
    iso = holdout.pose_accuracy(cal.params, noisy)
    assert iso["poses"] == 12 and iso["visits"] == 60
    assert 2 * 1e-5 < iso["RP_l_max_m"] < 12 * 1e-5
    with pytest.raises(ConfigurationError, match="holdout"):
        holdout.split(exact, 0.7)


def test_the_observability_indices_are_blind_to_the_task(nominal, runs):
    """Random poses score higher on every index O1 … O5 than the designed campaign of the same
    count, yet the design predicts the pose along the gyration better: it is designed for
    that task (I-optimal), the indices measure all 42 parameters alike."""
    from crusher_pin.calibration.identify import predicted_uncertainty

    m, res = runs[0]
    rand = calibration.calibrate(m, nominal, poses=60, rule="random", seed=7)
    d, r = res.calibration.observability, rand.calibration.observability
    assert set(d) == {"O1", "O2", "O3", "O4", "O5"}
    assert all(r[k] > d[k] > 0 for k in d)
    ud = predicted_uncertainty(res.campaign, nominal)[0]
    ur = predicted_uncertainty(rand.campaign, nominal)[0]
    assert ud[3:].max() < ur[3:].max()
