"""Kinematic calibration: the identification Jacobian is the residuals' derivative, a campaign
on a machine whose errors are known predicts its poses to the instrument's noise and recovers
the combinations it sees, the designed poses beat random ones, the calibrated parameter file
reads back, and bad campaigns are refused in one line naming what is wrong."""

from __future__ import annotations

import json

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin import calibration
from crusher_pin.calibration import campaign as camp
from crusher_pin.calibration import model
from crusher_pin.cli import main

SIGMA = 5e-4  # [m] the machines: 0.5 mm hinge errors and encoder offsets


@pytest.fixture(scope="module")
def nominal():
    return cp.default_parameters()


@pytest.fixture(scope="module")
def machine(nominal):
    return cp.plant_parameters(nominal, {"hinge_error": SIGMA, "encoder_offset": SIGMA,
                                         "seed": 7})


@pytest.fixture(scope="module")
def calibrated(machine, nominal):
    return calibration.calibrate(machine, nominal, poses=60, seed=7)


def test_the_jacobian_is_the_derivative_of_the_residuals(machine, nominal):
    poses = camp.candidates(nominal, 5, seed=3)
    theta = model.theta_of(machine)
    J = model.jacobian(theta, poses)
    h = 1e-7
    fd = np.column_stack([(model.residuals(theta + h * e, poses, 0.0)
                           - model.residuals(theta - h * e, poses, 0.0)) / (2 * h)
                          for e in np.eye(model.N_PARAMETERS)])
    assert np.abs(J - fd).max() < 1e-8


def test_encoder_offsets_are_drawn_per_seed_and_read_by_the_encoders(machine, nominal):
    assert np.std(machine.encoder_offsets) > 0.2 * SIGMA
    same = cp.plant_parameters(nominal, {"hinge_error": SIGMA, "seed": 7})
    assert same.base_offsets == machine.base_offsets  # the hinge pattern of a seed is kept
    X = nominal.home_pose
    c = camp.simulate(machine, X[None], pose_noise=(0.0, 0.0))
    lengths = model.predicted_readings(model.theta_of(machine.replace(
        encoder_offsets=(0.0,) * 6)), X[None])[0]
    assert np.abs(c.readings[0] - (lengths + machine.encoder_offsets)).max() <= 0.5e-6 + 1e-15
    with pytest.raises(cp.CrusherError, match="encoder_offset = -0.001 m is a standard"):
        cp.plant_parameters(nominal, {"encoder_offset": -1e-3, "seed": 1})


def test_a_campaign_on_a_known_machine_predicts_its_poses_to_the_instrument_noise(
        calibrated, machine, nominal):
    cal = calibrated.calibration
    # the fit explains the measurements as well as the instrument's noise allows: the true
    # machine's own residuals on the same noisy campaign are as large
    truth = np.sqrt(np.mean(model.residuals(model.theta_of(machine), calibrated.campaign.poses,
                                            calibrated.campaign.readings) ** 2))
    assert cal.residual_rms_after <= truth
    assert cal.residual_rms_before > 30 * cal.residual_rms_after
    report = calibration.report(cal, nominal, machine)
    pos, ang = np.array(report["pose_error_rms"][:3]), np.array(report["pose_error_rms"][3:])
    # along the gyration: to the instrument's level (10 µm, 20 µrad per pose, 60 poses) —
    # the uncalibrated geometry is off by hundreds of µm and mrad
    assert pos.max() < 5e-6 and ang.max() < 1e-5
    assert all(n > 20 * c for n, c in zip(report["nominal_pose_error_rms"],
                                          report["pose_error_rms"]))
    # the combinations the campaign sees well are recovered to the noise level; the single
    # hinge coordinates are not (a hinge moved along its leg looks like an encoder offset)
    assert report["well_identified_directions"] >= 12
    assert report["well_identified_error_rms_m"] < 2e-5
    assert report["hinge_error_rms_m"] > report["well_identified_error_rms_m"]


def test_the_design_beats_random_poses_of_the_same_count(nominal):
    """The task-oriented design lowers the predicted pose variance along the gyration below
    that of random reachable poses (the same pool), at 60 poses."""
    pool = camp.candidates(nominal, 1500, seed=11)
    G = camp.pose_sensitivity(nominal, camp.gyration_poses(48))
    theta = model.theta_of(nominal)

    def predicted(poses):
        W = model.whitening(theta, poses, camp.POSE_NOISE, 1e-6 / np.sqrt(12))
        J = (W @ model.jacobian(theta, poses).reshape(len(poses), 6, -1)).reshape(-1, 42)
        return float(np.trace(G @ np.linalg.solve(J.T @ J, G.T)))

    designed = predicted(camp.design(nominal, 60, pool=pool))
    randoms = [predicted(pool[np.random.default_rng(s).choice(len(pool), 60, replace=False)])
               for s in range(5)]
    assert designed < 0.7 * min(randoms)


def test_the_calibrated_file_reads_back_and_the_controller_uses_it(calibrated, tmp_path,
                                                                  machine):
    path = calibration.write_parameter_file(tmp_path / "calibrated.toml",
                                            calibrated.calibration.params)
    back = cp.CrusherParameters.from_file(path)
    np.testing.assert_allclose(model.theta_of(back), calibrated.calibration.theta, atol=1e-12)
    assert back.mantle_mass == machine.mantle_mass  # only the geometry is calibrated
    # the controller on the calibrated geometry reads the real machine's encoders right
    err = calibration.pose_errors(back, machine, calibration.gyration_poses(24))
    assert np.abs(err).max() < 3e-5


def test_a_simulated_run_on_the_calibrated_geometry_tracks_the_true_pose(calibrated, machine):
    true_machine = cp.build(machine)
    settings = dict(control_rate=2000.0, sensing="encoders", encoder_resolution=1e-6,
                    control_delay=1, crusher=true_machine)
    raw = cp.simulate("adrc", "disturbed", 1.5, model_params=cp.default_parameters(),
                      **settings).metrics()
    cal = cp.simulate("adrc", "disturbed", 1.5, model_params=calibrated.calibration.params,
                      **settings).metrics()
    assert raw["z"]["rms"] > 1e-4 and cal["z"]["rms"] < 5e-6
    assert raw["alpha"]["rms"] > 1e-3 and cal["alpha"]["rms"] < 2e-5


@pytest.mark.parametrize("make, match", [
    (lambda n: camp.Campaign(np.zeros((5, 6)) + n.home_pose, np.full((5, 6), 0.35)),
     "5 poses give 30 equations for 42 parameters: at least 7 poses"),
    (lambda n: camp.Campaign(np.tile(n.home_pose, (10, 1)),
                             np.full((10, 6), 0.35) + 1e-7 * np.arange(10)[:, None]),
     "cannot identify .* direction"),
    (lambda n: camp.Campaign(np.tile(n.home_pose, (10, 1)), np.full((10, 6), 0.35)),
     "rows 1 and 2 are the same pose and readings"),
    (lambda n: camp.Campaign(np.zeros((8, 5)), np.zeros((8, 6))), r"poses must be \(n, 6\)"),
    (lambda n: camp.Campaign(np.zeros((8, 6)), np.full((8, 6), np.nan)),
     r"readings\[0, 0\] = nan is not finite"),
    (lambda n: camp.Campaign(np.zeros((8, 6)), np.zeros((8, 6)), pose_noise=(-1e-6, 0.0)),
     "must be finite and >= 0"),
])
def test_bad_campaigns_are_refused_naming_what_is_wrong(nominal, make, match):
    with pytest.raises(cp.CrusherError, match=match):
        calibration.identify(make(nominal), nominal)


def test_a_pose_outside_the_machine_is_refused(machine):
    far = machine.home_pose + np.array([0.0, 0.0, 0.2, 0.0, 0.0, 0.0])
    with pytest.raises(cp.CrusherError, match="campaign pose 0 .* outside the machine's"):
        camp.simulate(machine, far[None])


def test_the_cli_calibrates_and_refuses_in_one_line(capsys, tmp_path):
    out = tmp_path / "cal"
    assert main(["calibrate", "--poses", "30", "--out", str(out)]) == 0
    rep = json.loads((out / "calibration.json").read_text())
    for key in ("poses", "condition_number", "residual_rms_before_m", "residual_rms_after_m",
                "hinge_error_rms_m", "encoder_offset_error_rms_m"):
        assert isinstance(rep[key], (int, float)), key
    assert rep["poses"] == 30 and len(rep["pose_error_rms"]) == 6
    cp.CrusherParameters.from_file(out / "calibrated.toml")
    # a real campaign's file: what the simulated one wrote, read back without the truth
    assert main(["calibrate", "--measurements", str(out / "campaign.csv"), "--out",
                 str(tmp_path / "real")]) == 0
    again = json.loads((tmp_path / "real" / "calibration.json").read_text())
    assert again["pose_error_rms"] is None
    assert again["residual_rms_after_m"] == pytest.approx(rep["residual_rms_after_m"], rel=1e-6)
    capsys.readouterr()
    for argv, match in ((["--poses", "5"], "5 poses give 30 equations for 42 parameters"),
                        (["--hinge-error=-1e-4"], "--hinge-error -0.0001 m is a standard"),
                        (["--pose-noise", "1e-5", "nan"], "must be finite and >= 0"),
                        (["--measurements", str(out / "campaign.csv"), "--hinge-error", "1e-4"],
                         "--measurements reads a real campaign")):
        target = tmp_path / "refused"
        assert main(["calibrate", *argv, "--out", str(target)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("crusher-pin: error: ") and match in err[0]
        assert not target.exists()  # nothing written
