"""Closed-loop simulation: convergence, chatter vs step, loop closure, settings and files."""

from __future__ import annotations

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin.errors import ConfigurationError, CrusherError


@pytest.fixture(scope="module")
def ctc_nominal(crusher):
    # critically damped gains (double pole at -20/s) so the initial 14 mm / 2 deg error dies fast
    return cp.simulate("ctc", "nominal", duration=2.0, crusher=crusher, gains={"Kp": 400.0,
                                                                              "Kd": 40.0})


def test_ctc_nominal_converges_below_a_micrometre(ctc_nominal):
    e = np.abs(ctc_nominal.error[ctc_nominal.t >= 1.5])
    assert e.max() < 1e-6, e.max(0)
    assert ctc_nominal.max_loop_residual <= 1e-12
    assert ctc_nominal.max_loop_drift <= 1e-9


def test_ctc_with_paper_gains_decays_at_its_slow_pole(crusher):
    # Kp = Kd = 100: s² + 100 s + 100 has a slow pole at -1.0102/s, so the exact-model
    # closed loop (Pinocchio plant, Lagrange controller) shrinks the error by e^-1.0102 per s
    r = cp.simulate("ctc", "nominal", duration=2.0, crusher=crusher)
    y = np.abs(r.error[:, 1])
    ratio = y[r.t == 2.0][0] / y[r.t == 1.0][0]
    slow = (100 - np.sqrt(100**2 - 4 * 100)) / 2
    assert ratio == pytest.approx(np.exp(-slow), rel=1e-3)


def test_robust_chatter_shrinks_with_the_step(crusher):
    rms = []
    for dt in (1e-3, 5e-4, 2.5e-4):
        r = cp.simulate("robust", "nominal", duration=0.6, dt=dt, crusher=crusher)
        e = r.error[r.t >= 0.3]
        assert np.all(np.isfinite(e))
        rms.append(np.sqrt((e**2).mean(0)))
    rms = np.array(rms)
    assert np.all(rms[1] < rms[0]) and np.all(rms[2] < rms[1]), rms
    # at the default step the chatter stays at the prototype's level (~2e-5 m, ~2e-4 rad)
    assert rms[0, :3].max() < 1e-4 and rms[0, 3:].max() < 1e-3


def test_robust_beats_ctc_when_disturbed(crusher):
    out = {c: cp.simulate(c, "disturbed", duration=2.0, crusher=crusher).metrics(t_from=1.0)
           for c in ("ctc", "robust")}
    for dof in ("x", "y", "z", "alpha", "beta", "gamma"):
        assert out["robust"][dof]["rms"] < 0.2 * out["ctc"][dof]["rms"], dof


def test_loop_closure_is_held(crusher):
    r = cp.simulate("robust", "disturbed", duration=0.3, crusher=crusher)
    assert r.max_loop_residual <= 1e-12
    # without projection Baumgarte alone keeps the CTC run closed too
    r = cp.simulate("ctc", "disturbed", duration=0.3, crusher=crusher, project=False)
    assert r.max_loop_residual <= 1e-9


def test_zero_order_hold(crusher):
    r = cp.simulate("ctc", "uncertain", duration=0.2, crusher=crusher, control_rate=250.0)
    held = r.tau[:4]
    assert np.all(held == held[0]) and not np.all(r.tau[4] == held[0])


def test_result_round_trip(tmp_path, crusher):
    r = cp.simulate("ctc", "uncertain", duration=0.05, crusher=crusher)
    npz, csv = r.save(tmp_path / "run")
    back = cp.SimulationResult.load(npz)
    np.testing.assert_array_equal(back.X, r.X)
    assert back.meta["scenario"] == "uncertain"
    assert csv.read_text().splitlines()[0].startswith("t,x,y,z,alpha")
    assert len(csv.read_text().splitlines()) == len(r.t) + 1
    assert not list(tmp_path.glob(".*"))  # no temporary files left behind
    assert r.save(tmp_path / "run_x0.5")[0].name == "run_x0.5.npz"
    m = r.metrics(t_from=0.0)
    assert set(m) >= {"x", "gamma", "max_loop_residual", "max_loop_drift"}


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
        ({"dt": 0.05, "duration": 1.0}, "too coarse"),
        ({"control_rate": 300.0}, "must divide"),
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
