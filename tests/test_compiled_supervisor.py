"""The supervisor compiled into the controller step (``supervise.c``) against the Python
supervisor, the reference: on the same readings (a tramp run's, a lost leg's, a clean run's
with a miscounting, a missing and a frozen encoder written into them) the same detections at
the same samples, the same actions and the same commands to round-off."""

from __future__ import annotations

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin.sim.simulation import (
    make_digital_controller,
    reference_and_controller,
    resolve_config,
)

pytestmark = pytest.mark.skipif(not hasattr(getattr(cp, "_compiled", None), "chain_events"),
                                reason="the compiled twins are not built")

PAPER = dict(control_rate=2000.0, control_delay=1, sensing="encoders")
W = 2 * np.pi * 60
PRODUCTION = dict(trajectory="production", encoder_resolution=1e-6, actuator_limits=True,
                  bed_feedforward=1.0, gains={"omega_c": W, "omega_o": 4 * W}, **PAPER)


@pytest.fixture(scope="module")
def strong():
    return cp.build(cp.default_parameters().replace(effort_limit=5e4))


def _pair(crusher, scenario, start, model_params=None, **settings):
    """The same supervised digital controller twice, the Python chain and the compiled step,
    started as the run ``start`` was."""
    cfg = resolve_config(controller="adrc", scenario=scenario, duration=1.0, dt=5e-4,
                         supervisor=True, **settings)
    out = []
    for backend in ("python", "auto"):
        traj, ctrl = reference_and_controller(cfg, crusher, model_params)
        dc = make_digital_controller(cfg, crusher, traj, ctrl, model_params)
        dc.backend = backend
        dc.reset(start.X[0], start.Xd[0], hold=cfg.soft_start > 0)
        out.append(dc)
    assert out[0].compiled is None and out[1].compiled is not None
    return out


def _replay(pair, t, readings):
    """Both controllers on the readings, sample by sample: the largest command difference
    relative to the largest command."""
    py, cc = pair
    diff = size = 0.0
    for k in range(len(t)):  # from the run's first sample, at t = 0
        for dc in pair:
            dc.sample(float(t[k]), None, None, readings[k].copy())
        size = max(size, float(np.abs(py.command).max()))
        diff = max(diff, float(np.abs(cc.command - py.command).max()))
        np.testing.assert_array_equal(np.isfinite(cc.reading), np.isfinite(py.reading))
    return diff / size


def _same_record(py, cc):
    a, b = py.supervisor, cc.supervisor
    strip = [{k: v for k, v in d.items() if k != "azimuth"} for d in a.detections]
    assert [{k: v for k, v in d.items() if k != "azimuth"} for d in b.detections] == strip
    for x, y in zip(a.detections, b.detections):  # from the wrench: to its round-off
        assert y.get("azimuth") == pytest.approx(x.get("azimuth"), abs=1e-9)
    assert b.envelope == pytest.approx(a.envelope, rel=1e-9)
    np.testing.assert_array_equal(b.excluded, a.excluded)
    np.testing.assert_allclose(b.rezero, a.rezero, rtol=1e-12, atol=1e-15)


def test_a_tramp_is_detected_opened_and_cleared_as_the_python_supervisor_does(strong):
    """Production: a block as large as the open side; the overload's detection, its azimuth
    and its end at the same samples, the commands of the opened chamber to 1e-9."""
    block = [{"time": 1.3, "size": 0.0871, "angle": 0.7}]
    nominal = cp.default_parameters()
    r = cp.simulate("adrc", "crushing", 2.0, 5e-4, tramp=block, crusher=strong,
                    model_params=nominal, **PRODUCTION)
    assert r.meta["chain"] == "compiled"
    pair = _pair(strong, "crushing", r, model_params=nominal, **PRODUCTION)
    assert _replay(pair, r.t, r.l_measured) < 1e-9
    _same_record(*pair)
    (d,) = pair[0].supervisor.detections
    assert d["class"] == "overload" and d["cleared_at"] is not None
    assert r.events[0]["detected_at"] == pytest.approx(d["detected_at"], abs=1e-12)  # the run's


def test_a_lost_leg_is_found_on_its_leg_as_the_python_supervisor_finds_it():
    r = cp.simulate("adrc", "disturbed", 0.85, 5e-4, supervisor=False,
                    faults=[{"kind": "force_loss", "leg": 1, "time": 0.8}], **PAPER)
    c = cp.load(with_visuals=False)
    pair = _pair(c, "disturbed", r, **PAPER)
    assert _replay(pair, r.t, r.l_measured) < 1e-9
    _same_record(*pair)
    assert [(d["class"], d["leg"]) for d in pair[0].supervisor.detections] == [("leg", 1)]


@pytest.mark.parametrize("write, expect", [
    # a miscount re-zeroed, then a second one: no miscount, the reading excluded
    (lambda t, q: q[:, 1].__iadd__(2e-4 * (t >= 0.6) + 2e-4 * (t >= 0.65)),
     [("encoder", 2, "reading jumped +200 um: re-zeroed, running on"),
      ("encoder", 2, "reading jumping again: excluded, controlled stop")]),
    (lambda t, q: q[:, 2].__setitem__(t >= 0.7, np.nan),
     [("encoder", 3, "reading missing: excluded, controlled stop")]),
    (lambda t, q: q[:, 3].__setitem__(t >= 0.6, q[np.argmax(t >= 0.6), 3]),
     [("encoder", 4, "reading frozen: excluded, controlled stop")]),
])
def test_encoder_faults_are_screened_as_the_python_supervisor_screens_them(write, expect):
    r = cp.simulate("adrc", "disturbed", 1.0, 5e-4, **PAPER)
    readings = r.l_measured.copy()
    write(r.t, readings)
    c = cp.load(with_visuals=False)
    pair = _pair(c, "disturbed", r, **PAPER)
    assert _replay(pair, r.t, readings) < 1e-9
    _same_record(*pair)
    got = [(d["class"], d["leg"], d["action"]) for d in pair[1].supervisor.detections]
    assert got == expect
    np.testing.assert_allclose(pair[1].reading, pair[0].reading, rtol=0, atol=1e-12)  # screened


def test_a_supervised_run_is_compiled_and_a_missing_reading_without_one_is_named():
    """The runs with faults and a supervisor take the compiled step; without a supervisor a
    missing reading is refused naming the leg (no pose from it)."""
    f = [{"kind": "encoder_dropout", "leg": 2, "time": 0.6}]
    r = cp.simulate("adrc", "disturbed", 0.7, faults=f, **PAPER)
    assert r.meta["chain"] == "compiled" and 0.6 <= r.events[0]["detected_at"] <= 0.6005 + 1e-12
    with pytest.raises(cp.CrusherError, match="leg 2 reading"):
        cp.simulate("adrc", "disturbed", 0.7, faults=f, supervisor=False, **PAPER)
