"""Tramp, fault injection and the supervisor (docs/faults.md, issue 46): the known answers,
one detection per kind of fault, no false alarm on a clean run, the bad inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin.control.chain.faults import Faults, check_faults
from crusher_pin.errors import ConfigurationError
from crusher_pin.loads.tramp import TrampLoad, TrampParameters

PAPER = dict(control_rate=2000.0, control_delay=1, sensing="encoders")


def _tramp(size=0.07):
    p = cp.default_parameters()
    return TrampLoad(p.chamber, [{"time": 0.0, "size": size, "angle": 0.7}],
                     p.bed.fill_height, p.mantle_mass)


def test_the_tramp_contact_is_k_times_the_squeeze_plus_damping_and_none_when_open():
    tl = _tramp()
    k = TrampParameters().stiffness_n_m
    c = 2 * 0.1 * math.sqrt(k * cp.default_parameters().mantle_mass)
    assert tl.contact(0.07, 0.0695, 0.0) == pytest.approx(k * 0.0005, rel=1e-12)
    assert tl.contact(0.07, 0.0695, -0.01) == pytest.approx(k * 0.0005 + c * 0.01, rel=1e-12)
    assert tl.contact(0.07, 0.0701, -1.0) == 0.0  # the gap wider than the block: none
    assert tl.contact(0.07, 0.0699, 10.0) == 0.0  # opening fast: no pull (one-sided)


def test_the_tramp_wrench_is_the_contact_force_at_the_blocks_place():
    """The generalized force on X of a squeezed block: −F·n at its point, (F, Eᵀ·(r × F))."""
    from crusher_pin.machine.rotations import euler_rate_matrix

    tl = _tramp(size=0.09)
    X = cp.default_parameters().home_pose
    b = tl.blocks[0]
    b.zeta = 0.03
    p, n, g = tl._place(X, b.zeta, b.angle)
    Q, forces = tl.wrench(0.1, X, np.zeros(6))
    assert g < 0.09 and forces[0] == pytest.approx(tl.stiffness(0.09) * (0.09 - g))
    F = -forces[0] * n
    assert np.allclose(Q[:3], F) and np.allclose(
        Q[3:], euler_rate_matrix(X[3:]).T @ np.cross(p - X[:3], F))
    assert F[2] < 0 < -F[:2] @ np.array([math.cos(0.7), math.sin(0.7)])  # down and inward


def test_each_injector_changes_exactly_its_signal_from_its_time():
    legs, tau = np.linspace(0.34, 0.36, 6), np.linspace(-3e3, 3e3, 6)
    cases = {"encoder_freeze": None, "encoder_dropout": None, "encoder_step": 1e-4,
             "encoder_drift": 2e-3, "force_loss": None, "force_stuck": None,
             "force_limited": 0.1}
    for kind, value in cases.items():
        f = Faults(check_faults([{"kind": kind, "leg": 3, "time": 1.0,
                                  **({} if value is None else {"value": value})}], 5.0), 1e4)
        assert np.array_equal(f.reading(0.5, legs), legs)  # before its time: nothing
        assert np.array_equal(f.force(0.5, tau), tau)
        later_legs, later_tau = legs + 1e-5, tau * 1.1
        f.reading(1.0, legs), f.force(1.0, tau)  # the onset: what a freeze or a stuck leg holds
        r, u = f.reading(2.0, later_legs), f.force(2.0, later_tau)
        others = [0, 1, 3, 4, 5]
        assert np.array_equal(r[others], later_legs[others])
        assert np.array_equal(u[others], later_tau[others])
        want_r = {"encoder_freeze": legs[2], "encoder_dropout": np.nan,
                  "encoder_step": later_legs[2] + 1e-4,
                  "encoder_drift": later_legs[2] + 2e-3 * 1.0}.get(kind, later_legs[2])
        want_u = {"force_loss": 0.0, "force_stuck": tau[2],
                  "force_limited": -1e3}.get(kind, later_tau[2])  # tau[2] = -600 → -660
        if kind == "force_limited":
            want_u = max(later_tau[2], -1e3)
        assert (np.isnan(r[2]) if kind == "encoder_dropout" else r[2] == pytest.approx(want_r))
        assert u[2] == pytest.approx(want_u)
    surge = Faults(check_faults([{"kind": "feed_surge", "time": 1.0, "value": 3.0}], 5.0))
    assert [surge.bed_factor(t) for t in (0.99, 1.0, 1.99, 2.0)] == [1.0, 3.0, 3.0, 1.0]


def test_a_clean_run_with_the_supervisor_has_no_event_and_is_the_run_without_it():
    """No fault, no action: the run is the one without the supervisor, to the bit (both on
    the compiled step: the supervised one sampled by Python, the other inside the engine)."""
    a = cp.simulate("adrc", "disturbed", 1.5, supervisor=True, **PAPER)
    b = cp.simulate("adrc", "disturbed", 1.5, **PAPER)
    assert a.events == [] and a.meta["ended"] is None and a.meta["chain"] == "compiled"
    np.testing.assert_array_equal(a.X, b.X)
    np.testing.assert_array_equal(a.tau, b.tau)
    assert 0 < a.meta["supervisor_envelope"]["residual_n"] < 0.05 * 1e4


@pytest.mark.parametrize("fault, within", [
    ({"kind": "encoder_dropout", "leg": 3}, 5e-4),  # the first sample from its onset
    ({"kind": "encoder_step", "leg": 2, "value": 2e-4}, 5e-4),
    ({"kind": "encoder_freeze", "leg": 4}, 5e-3),
    ({"kind": "force_loss", "leg": 1}, 0.015),
    ({"kind": "force_limited", "leg": 5, "value": 0.02}, 0.015),
])
def test_each_fault_is_detected_on_its_leg_and_the_run_ends_recorded(fault, within):
    """The paper's point: each fault detected on its own leg within its delay; a run that the
    controlled stop cannot save ends recorded (meta["ended"]), not with an exception."""
    r = cp.simulate("adrc", "disturbed", 1.4, faults=[dict(fault, time=1.1)], **PAPER)
    (e,) = [e for e in r.events if e["kind"] == fault["kind"]]
    assert e["leg"] == fault["leg"] and e["detected_at"] is not None
    assert 0 <= e["detected_at"] - 1.1 <= within + 1e-9
    assert not [x for x in r.events if x["kind"] == "false_alarm"]
    assert r.meta["ended"] is None or r.t[-1] <= r.meta["ended"]["time"]


def test_a_block_at_the_open_side_is_passed_with_the_supervisor_and_breaks_the_run_without():
    """The production point: a steel block as large as the open side at the discharge. The
    supervisor detects it within 2 ms of first contact, holds the open side at it and lets
    it pass; without it the mantle is thrown out of the stroke."""
    nominal = cp.default_parameters()
    plant = cp.build(nominal.replace(effort_limit=5e4))
    w = 2 * np.pi * 60
    kw = dict(trajectory="production", crusher=plant, model_params=nominal,
              encoder_resolution=1e-6, actuator_limits=True, bed_feedforward=1.0,
              gains={"omega_c": w, "omega_o": 4 * w}, **PAPER)
    block = [{"time": 1.3, "size": 0.0871, "angle": 0.7}]
    r = cp.simulate("adrc", "crushing", 2.0, 1e-3, tramp=block, **kw)
    (e,) = r.events
    assert e["kind"] == "tramp" and e["first_contact"] is not None and e["left"] is not None
    assert e["detected_at"] - e["first_contact"] <= 2e-3 + 1e-9
    assert np.abs(r.tau).max() <= 5e4 and r.meta["ended"] is None
    # the open side the block was as large as is the reference's, which metrics() reports
    assert r.metrics()["css"]["oss_reference"] == pytest.approx(0.0871, abs=5e-4)
    with pytest.raises(cp.CrusherError, match="outside stroke"):
        cp.simulate("adrc", "crushing", 2.0, 1e-3, tramp=block, supervisor=False, **kw)


def test_events_are_saved_loaded_and_shown(tmp_path):
    """The events travel with the result; the viewer lists them and reds the faulty leg from
    its detection."""
    from crusher_pin.view.viewer import _events_html, faulty_legs

    r = cp.simulate("adrc", "disturbed", 1.3, faults=[{"kind": "encoder_dropout", "leg": 2,
                                                      "time": 1.1}], **PAPER)
    r.save(tmp_path / "run")
    loaded = cp.SimulationResult.load(tmp_path / "run.npz")
    assert loaded.events == r.events != []
    (leg, seen), = faulty_legs(loaded)
    assert leg == 1 and 1.1 <= seen <= 1.1006
    assert "encoder_dropout leg 2 at 1.1 s; detected at" in _events_html(loaded)


@pytest.mark.parametrize("kw, match", [
    ({"tramp": [{"time": 1.0, "size": -0.01, "angle": 0.0}]}, r"tramp\[0\].size = -0.01 m must"),
    ({"tramp": [{"time": 9.0, "size": 0.05, "angle": 0.0}]}, r"tramp\[0\].time = 9 s must lie"),
    ({"tramp": [{"time": 1.0, "size": 0.05, "angle": math.inf}]}, "angle = inf must be a finite number"),
    ({"tramp": [{"time": 1.0, "size": 0.05}]}, "exactly time"),
    ({"faults": [{"kind": "melt", "leg": 1, "time": 1.0}]}, "unknown kind 'melt'"),
    ({"faults": [{"kind": "force_loss", "leg": 0, "time": 1.0}]}, "leg = 0 must be 1 … 6"),
    ({"faults": [{"kind": "force_loss", "leg": 7, "time": 1.0}]}, "leg = 7 must be 1 … 6"),
    ({"faults": [{"kind": "force_loss", "leg": 1, "time": -1.0}]}, "time = -1.0 s must lie"),
    ({"faults": [{"kind": "force_loss", "leg": 1, "time": math.nan}]}, "time = nan s must lie"),
    ({"faults": [{"kind": "force_limited", "leg": 1, "time": 1.0, "value": 1.5}]},
     "value = 1.5 must be a fraction"),
    ({"faults": [{"kind": "sensor_fail", "leg": 1, "time": 1.0}]}, "has none"),
    ({"faults": [{"kind": "feed_surge", "time": 1.0, "value": 3.0}]}, "needs a material bed"),
    ({"supervisor_params": {"jump": 1.0}}, "unknown 'jump'"),
])
def test_bad_tramp_and_faults_are_refused_in_one_line(kw, match):
    with pytest.raises(ConfigurationError, match=match):
        cp.SimulationConfig(controller="adrc", duration=2.0, **{
            "scenario": "crushing" if "tramp" in kw else "disturbed", **PAPER, **kw})


def test_a_block_larger_than_the_open_side_is_refused_naming_it(tmp_path, capsys):
    from crusher_pin.cli import main

    assert main(["simulate", "--scenario", "crushing", "--trajectory", "production",
                 "--controller", "adrc", "--control-rate", "2000", "--duration", "2",
                 "--tramp", "1.0,0.2,0.5", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "larger than the open side" in err[0]
    assert not (tmp_path / "r").exists()
