"""Closed-loop simulation: converged defaults, loop drift, sampled control, settings and files."""

from __future__ import annotations

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin.errors import ConfigurationError, CrusherError
from crusher_pin.sim.result import DOF

CASES = [(c, s) for c in ("ctc", "robust") for s in ("nominal", "uncertain", "disturbed")]
SHORT = 1.2  # [s]: metrics over t in [1.0, 1.2]
REFERENCE_DT = 4e-5  # [s] RK4: within its stability limit (4.9e-5 s for the robust law) and
# equal to RK4 at 2.5e-5 s to the digits of validation/results/step_convergence.md


@pytest.fixture(scope="module", params=CASES, ids=[f"{c}-{s}" for c, s in CASES])
def pair(request, crusher):
    """(default run, step-converged RK4 reference recorded at the same instants)."""
    controller, scenario = request.param
    default = cp.simulate(controller, scenario, SHORT, crusher=crusher)
    every = int(round(default.meta["dt"] / REFERENCE_DT))
    reference = cp.simulate(controller, scenario, SHORT, REFERENCE_DT, integrator="rk4",
                            record_every=every, crusher=crusher)
    np.testing.assert_allclose(reference.t, default.t, atol=1e-12)
    return default, reference


def test_defaults_are_step_converged(pair):
    # the acceptance test of the engine: every per-DOF RMS and max error over t >= 1 s within
    # 3 % + 1.5 µm / 2 µrad of the reference, and the force range within 3 % + 10 N
    default, reference = pair
    assert default.deviations(reference) == []
    # the check itself rejects a run that is off by more than the tolerance
    spike = default.X.copy()
    spike[-1, 0] += 1e-2  # 10 mm at the last sample
    off = cp.SimulationResult(**{**default.__dict__, "X": spike})
    assert [d for d in off.deviations(reference) if d.startswith("x max")]


def test_loop_drift_per_step_stays_below_a_nanometre(pair):
    default, _ = pair
    assert default.max_loop_drift <= 1e-9
    assert 0 < default.max_loop_drift  # the legs are integrated: the drift is measured, not zero
    assert default.max_loop_residual <= 1e-14  # after the projection


def test_without_projection_the_accumulated_loop_residual_stays_bounded(crusher):
    # no projection: nothing removes what each step leaves, the state's residual is the drift
    # accumulated — 1.5e-9 m over 2 s, nearly all of it from the start-up transient (the
    # Baumgarte corrector holds it there: 1.386e-9 m at 1 s, 1.372e-9 m at 2 s)
    r = cp.simulate("robust", "disturbed", 2.0, crusher=crusher, project=False)
    assert r.max_loop_residual <= 5e-9
    at = {t: r.loop_residual[np.isclose(r.t, t)][0] for t in (1.0, 2.0)}
    assert at[2.0] <= at[1.0] + 1e-10


def test_ctc_nominal_converges_below_a_micrometre(crusher):
    # critically damped gains (double pole at -20/s) so the initial 14 mm / 2 deg error dies fast
    r = cp.simulate("ctc", "nominal", duration=2.0, crusher=crusher,
                    gains={"Kp": 400.0, "Kd": 40.0})
    assert np.abs(r.error[r.t >= 1.5]).max() < 1e-6


def test_ctc_with_paper_gains_decays_at_its_slow_pole(crusher):
    # Kp = Kd = 100: s² + 100 s + 100 has a slow pole at -1.0102/s, so the exact-model
    # closed loop (Pinocchio plant, Lagrange controller) shrinks the error by e^-1.0102 per s
    r = cp.simulate("ctc", "nominal", duration=2.0, crusher=crusher)
    y = np.abs(r.error[:, 1])
    ratio = y[np.isclose(r.t, 2.0)][0] / y[np.isclose(r.t, 1.0)][0]
    slow = (100 - np.sqrt(100**2 - 4 * 100)) / 2
    assert ratio == pytest.approx(np.exp(-slow), rel=1e-3)


def test_robust_beats_ctc_when_disturbed(crusher):
    out = {c: cp.simulate(c, "disturbed", duration=2.0, crusher=crusher).metrics(t_from=1.0)
           for c in ("ctc", "robust")}
    for dof in DOF:
        assert out["robust"][dof]["rms"] < 0.01 * out["ctc"][dof]["rms"], dof


def test_the_step_size_follows_the_error_estimate(crusher):
    # small steps while the start-up transient lasts, the longest ones once it is tracking
    r = cp.simulate("robust", "disturbed", 0.5, crusher=crusher)
    assert r.meta["h_min"] < 1e-3 < r.meta["h_max"] <= r.meta["dt"]
    assert r.meta["steps"] < 0.5 / r.meta["h_min"]
    tight = cp.simulate("robust", "disturbed", 0.5, crusher=crusher, tolerance=1e-8)
    assert tight.meta["steps"] > r.meta["steps"] and tight.max_loop_drift < r.max_loop_drift


def test_zero_order_hold_changes_forces_only_at_sample_instants(crusher):
    r = cp.simulate("ctc", "uncertain", duration=0.1, crusher=crusher, control_rate=50.0)
    per = int(round(1.0 / (50.0 * r.meta["dt"])))  # 4 recorded steps per 20 ms sample
    assert per == 4
    for k in range(0, len(r.t) - per, per):
        assert np.all(r.tau[k + 1:k + per] == r.tau[k]) and np.any(r.tau[k + per] != r.tau[k])


def test_sampled_control_approaches_continuous_control(crusher):
    # the zero-order hold delays by half a sample: its deviation from the continuous loop falls
    # about linearly with the sample period (1, 2, 10 kHz, the last faster than dt)
    c = cp.simulate("ctc", "uncertain", duration=0.2, crusher=crusher)
    dev = [np.abs(cp.simulate("ctc", "uncertain", duration=0.2, crusher=crusher,
                              control_rate=rate).X - c.X).max() for rate in (1e3, 2e3, 1e4)]
    assert dev[1] < 0.7 * dev[0] and dev[2] < 0.3 * dev[1], dev


def test_rk4_beyond_its_stability_limit_is_refused(crusher):
    with pytest.raises(ConfigurationError, match=r"'rk4' is unstable at dt = 0.001 s .*dt <= 4.9"):
        cp.simulate("robust", "disturbed", 0.01, 1e-3, integrator="rk4", crusher=crusher)
    cp.simulate("ctc", "disturbed", 0.01, 1e-3, integrator="rk4", crusher=crusher)  # not stiff


def test_result_round_trip(tmp_path, crusher):
    r = cp.simulate("ctc", "uncertain", duration=0.05, crusher=crusher)
    npz, csv, manifest = r.save(tmp_path / "run")
    assert manifest.name == "run.manifest.json"
    back = cp.SimulationResult.load(npz)
    np.testing.assert_array_equal(back.X, r.X)
    assert back.meta["scenario"] == "uncertain" and back.meta["integrator"] == "imex3"
    assert csv.read_text().splitlines()[0].startswith("t,x,y,z,alpha")
    assert len(csv.read_text().splitlines()) == len(r.t) + 1
    assert not list(tmp_path.glob(".*"))  # no temporary files left behind
    assert r.save(tmp_path / "run_x0.5")[0].name == "run_x0.5.npz"
    m = r.metrics(t_from=0.0)
    assert set(m) >= {"x", "gamma", "max_loop_residual", "max_loop_drift", "force_range"}


def test_numpy_numbers_are_settings_too(crusher):
    # NumPy scalars are numbers (a float32 duration rounds to whole steps), booleans are not
    r = cp.simulate("ctc", "nominal", duration=np.float32(0.01), crusher=crusher)
    assert r.meta["duration"] == 0.01 and len(r.t) == 3
    assert len(cp.simulate("ctc", "nominal", duration=np.int64(1), dt=np.float64(0.01),
                           crusher=crusher).t) == 101


def test_rms_is_time_weighted(crusher):
    # the same run recorded every step and every 4th step gives the same RMS to 1e-3
    a = cp.simulate("ctc", "uncertain", duration=1.2, crusher=crusher)
    b = cp.simulate("ctc", "uncertain", duration=1.2, crusher=crusher, record_every=4)
    for dof in DOF:
        assert a.metrics()[dof]["rms"] == pytest.approx(b.metrics()[dof]["rms"], rel=1e-3)


def test_toml_config(tmp_path, crusher):
    cfg = tmp_path / "run.toml"
    cfg.write_text('[simulation]\ncontroller = "ctc"\nscenario = "nominal"\nduration = 0.02\n'
                   'theta = 0.03\n[gains]\nKp = 50.0\nKd = 20.0\n')
    r = cp.simulate(config=cfg, crusher=crusher)
    assert r.meta["controller"] == "ctc" and r.meta["gains"] == {"Kp": 50.0, "Kd": 20.0}
    assert r.meta["theta"] == 0.03
    cfg.write_text("[simulation]\nspeed = 3\n")
    with pytest.raises(ConfigurationError, match="unknown settings speed"):
        cp.simulate(config=cfg, crusher=crusher)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"scenario": "windy"}, "unknown scenario 'windy'"),
        ({"controller": "pid"}, "unknown controller 'pid'"),
        ({"dt": -1e-3}, "dt = -0.001 s must be finite and > 0"),
        ({"dt": 0.02, "duration": 1.0}, "longer than the 0.01 s"),
        ({"dt": 0.003, "duration": 0.01}, "not a whole number of steps"),
        ({"control_rate": 300.0}, "must be commensurate"),
        ({"integrator": "euler"}, r"unknown integrator 'euler' \(choose from imex3, imex2, rk4\)"),
        ({"integrator": "rk4", "tolerance": 1e-6}, "needs error control"),
        ({"tolerance": -1.0}, "tolerance = -1.0 must be finite and > 0"),
        ({"backend": "gpu"}, r"unknown backend 'gpu' \(choose from auto, numpy\)"),
        ({"duration": True}, r"duration = True must be a number \[s\]"),
        ({"project": "no"}, "project = 'no' must be true or false"),
        ({"X0": "home"}, "X0 = 'home' must be 6 finite numbers"),
        ({"gains": {"Kp": [1, 2]}}, r"Kp must be a scalar or have shape \(6,\)"),
        ({"gains": {"kp": 1}}, "bad gains for ctc"),
        ({"mantle_factor": -1.0}, "mantle_factor"),
        ({"warp": 9}, "unknown simulation setting"),
    ],
)
def test_bad_settings(crusher, kwargs, match):
    args = {"controller": "ctc", "duration": 0.01, **kwargs}
    with pytest.raises(ConfigurationError, match=match):
        cp.simulate(crusher=crusher, **args)


def test_unreachable_trajectory(crusher):
    with pytest.raises(CrusherError, match="leaves the workspace"):
        cp.simulate("ctc", "nominal", duration=0.01, theta=0.3, crusher=crusher)


def test_leaving_the_stroke_stops_the_run(crusher):
    # a far too weak model (5 % of the mantle) lets the mantle sink out of the stroke
    with pytest.raises(CrusherError, match=r"left the workspace at t = .* outside stroke"):
        cp.simulate("ctc", "nominal", duration=2.0, crusher=crusher, mantle_factor=0.05,
                    leg_factor=0.0)
