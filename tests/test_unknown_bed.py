"""The bed nobody knows (docs/crushing.md, issue 47): the bed that moves, the estimator that
learns it (its known answers, the compiled step against the Python chain, its margins), and
the bad inputs."""

from __future__ import annotations

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin.control.chain.bed_estimator import (
    BedFactorRLS,
    EstimatorParameters,
    HarmonicCompensator,
)
from crusher_pin.errors import ConfigurationError
from crusher_pin.loads.profile import check_profile
from crusher_pin.sim import setup as sim_setup
from crusher_pin.sim.simulation import (
    make_digital_controller,
    reference_and_controller,
    resolve_config,
)

W = 2 * np.pi * 60
PRODUCTION = dict(trajectory="production", control_rate=2000.0, sensing="encoders",
                  control_delay=1, encoder_resolution=1e-6, actuator_limits=True,
                  gains={"omega_c": W, "omega_o": 4 * W})
STEP = [(0.0, 1.0), (1.0, 1.0), (1.001, 1.3), (9.0, 1.3)]


@pytest.fixture(scope="module")
def legs65():
    """The production machine on legs rated for the bed's +30 % (65 kN, docs/crushing.md)."""
    return cp.build(cp.default_parameters().replace(effort_limit=6.5e4))


def test_a_profile_is_piecewise_linear_held_outside_and_a_walk_is_seeded_and_bounded():
    p = check_profile([(1.0, 1.0), (2.0, 1.4)], 5.0)
    assert [p(0.0), p(1.5), p(2.0), p(9.0)] == pytest.approx([1.0, 1.2, 1.4, 1.4])
    a, b = (check_profile({"kind": "walk", "seed": 3}, 20.0) for _ in range(2))
    np.testing.assert_array_equal(a.factors, b.factors)
    assert 0.7 <= a.factors.min() and a.factors.max() <= 1.3 and a.times[-1] >= 20.0
    c = check_profile({"kind": "walk", "seed": 4}, 20.0)
    assert not np.array_equal(a.factors, c.factors)


def test_rls_recovers_the_factor_of_a_synthetic_bed_exactly_and_stays_within_its_bounds():
    """Without noise the estimate is the factor from the first sample on; after a step it
    forgets the old one with its memory; a wild sample is projected onto the bounds."""
    rng = np.random.default_rng(0)
    est = BedFactorRLS(2000.0, EstimatorParameters(memory_s=0.02))

    def phi():
        return rng.normal(size=6) * [3e4, 3e4, 1e5, 4e3, 4e3, 10.0]

    for _ in range(50):
        p = phi()
        assert est.update(1.3 * p, p) == pytest.approx(1.3, rel=1e-12)
    errors = []
    for _ in range(400):  # 0.2 s at 2 kHz: ten memories
        p = phi()
        errors.append(abs(est.update(0.75 * p, p) - 0.75))
    assert errors[0] > 0.1 and errors[-1] < 1e-3 * errors[0]
    est.reset()
    p = phi()
    assert est.update(100.0 * p, p) == est.p.upper  # from no data: the sample's 100, projected
    est.reset()
    est.limit = 5e4  # a command at the actuators' limit: no update
    assert est.update(2 * p, p, applied=np.full(6, 5e4)) == 1.0


def test_a_constant_profile_and_no_estimator_are_todays_run_to_the_bit(legs65):
    kw = dict(crusher=legs65, bed_feedforward=1.0, **PRODUCTION)
    a = cp.simulate("adrc", "crushing", 0.6, 1e-3, **kw)
    b = cp.simulate("adrc", "crushing", 0.6, 1e-3, bed_profile=[(0.0, 1.0)], **kw)
    np.testing.assert_array_equal(a.X, b.X)
    np.testing.assert_array_equal(a.tau, b.tau)
    assert a.bed_factor is None and a.meta["chain"] == b.meta["chain"] == "compiled"


def test_the_compiled_engines_profile_is_the_python_loads(legs65, monkeypatch):
    kw = dict(crusher=legs65, bed_feedforward=1.0, bed_profile=[(0.0, 1.0), (0.3, 1.3)],
              **{**PRODUCTION, "encoder_resolution": 1e-12})  # (why: the wear's test)
    a = cp.simulate("adrc", "crushing", 0.5, 1e-3, **kw)
    monkeypatch.setattr(sim_setup.PlantLoad, "compiled_parameters", property(lambda s: None))
    b = cp.simulate("adrc", "crushing", 0.5, 1e-3, **kw)
    np.testing.assert_allclose(a.material_load, b.material_load, rtol=1e-6, atol=1e-3)
    np.testing.assert_allclose(a.X, b.X, rtol=0, atol=1e-9)


def _pair(cfg, crusher, believed, start):
    """The run's digital controller twice, the Python chain and the compiled step, started as
    the run ``start`` was."""
    pair = []
    for backend in ("python", "auto"):
        traj, ctrl = reference_and_controller(cfg, crusher, believed)
        dc = make_digital_controller(cfg, crusher, traj, ctrl, believed)
        dc.backend = backend
        dc.reset(start.X[0], start.Xd[0], hold=cfg.soft_start > 0)
        pair.append(dc)
    return pair


def test_the_compiled_estimator_is_the_python_one_on_the_same_readings(legs65):
    nominal = cp.default_parameters()
    r = cp.simulate("adrc", "crushing", 1.6, 5e-4, crusher=legs65, model_params=nominal,
                    bed_profile=STEP, bed_estimator="rls", **PRODUCTION)
    assert r.meta["chain"] == "compiled"
    cfg = resolve_config(controller="adrc", scenario="crushing", duration=1.6, dt=5e-4,
                         bed_profile=STEP, bed_estimator="rls", **PRODUCTION)
    pair = _pair(cfg, legs65, nominal, r)
    assert pair[0].compiled is None and pair[1].compiled is not None
    diff = size = dtheta = 0.0
    for k in range(len(r.t)):
        for dc in pair:
            dc.sample(float(r.t[k]), None, None, r.l_measured[k])
        size = max(size, float(np.abs(pair[0].command).max()))
        diff = max(diff, float(np.abs(pair[1].command - pair[0].command).max()))
        dtheta = max(dtheta, abs(pair[1].bed_factor - pair[0].bed_factor))
    assert diff <= 1e-9 * size and dtheta < 1e-9
    assert pair[0].bed_factor == pytest.approx(1.3, rel=0.02)  # the step learnt
    assert r.bed_factor[-1, 1] == pytest.approx(pair[1].bed_factor, abs=1e-9)  # the run's


def test_a_step_is_learnt_within_5_percent_in_a_second_and_a_constant_bed_does_not_drift(legs65):
    kw = dict(crusher=legs65, model_params=cp.default_parameters(), bed_estimator="rls",
              **PRODUCTION)
    r = cp.simulate("adrc", "crushing", 2.2, 1e-3, bed_profile=STEP, **kw)
    late = r.t >= 1.001 + 1.0 - 1e-9
    assert np.abs(r.bed_factor[late, 1] / 1.3 - 1).max() < 0.05
    c = cp.simulate("adrc", "crushing", 2.0, 1e-3, **kw)
    assert np.abs(c.bed_factor[c.t >= 0.5, 1] - 1).max() < 0.01
    assert c.metrics()["bed_factor"]["final_true"] == 1.0


def test_the_loop_with_the_estimator_keeps_its_margins():
    from crusher_pin.sim.sampled_loop import adrc_loop

    c = cp.load(with_visuals=False)
    cfg = resolve_config(controller="adrc", scenario="crushing", trajectory="production",
                         duration=2.0, control_rate=2000.0, sensing="encoders",
                         bed_feedforward=1.0)
    traj, _ = reference_and_controller(cfg, c)
    bed = sim_setup.material_load(cfg, c, traj)
    X, Xd, _ = traj(1.0)
    weights = BedFactorRLS(2000.0, length_scale=c.params.mantle_radius).weights
    a = adrc_loop(c, 2000.0, 1, W, 4 * W, scenario="crushing", trajectory="production",
                  estimator=(EstimatorParameters().memory_s, bed(1.0, X, Xd), weights))
    assert a.stable and np.nanmin(a.phase_margins_deg) >= 40.0 and a.ms <= 1.6


@pytest.mark.parametrize("kw, match", [
    (dict(bed_profile=[(0.0, 1.0), (1.0, float("nan"))]), "finite"),
    (dict(bed_profile=[(0.0, 1.0), (1.0, -0.2)]), "negative"),
    (dict(bed_profile=[(1.0, 1.0), (0.5, 1.2)]), "increase"),
    (dict(bed_profile={"kind": "walk", "seed": 1, "spread": 1.2}), "spread"),
    (dict(bed_profile={"kind": "drift"}), "walk"),
    (dict(bed_estimator="kalman"), "unknown bed_estimator"),
    (dict(bed_estimator="rls", bed_estimator_params={"forgetting": 1.5}), r"\(0, 1\]"),
    (dict(bed_estimator="rls", bed_estimator_params={"lower": 1.2}), "lower"),
])
def test_bad_bed_settings_are_refused_naming_the_value_and_the_rule(kw, match):
    with pytest.raises(ConfigurationError, match=match):
        resolve_config(controller="adrc", scenario="crushing", duration=2.0, **PRODUCTION, **kw)


def test_a_bed_profile_needs_a_bed_and_the_cli_refuses_a_bad_one_in_one_line(tmp_path, capsys):
    with pytest.raises(ConfigurationError, match="needs one"):
        resolve_config(controller="ctc", scenario="disturbed", bed_profile=[(0.0, 1.2)])
    from crusher_pin.cli import main

    out = tmp_path / "run"
    rc = main(["simulate", "--scenario", "crushing", "--controller", "adrc", "--duration", "1",
               "--control-rate", "2000", "--bed-profile", "0:1,1:-2", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "negative" in err[0] and not out.exists()


CSS_CHANGE = [(0.0, 0.05513), (1.0, 0.05513), (2.0, 0.05713)]  # +2 mm over a second


def test_the_css_follows_a_setpoint_change_of_2_mm_within_the_rating():
    """The production machine on its 50 kN legs: the CSS loop moves the gyration's height so
    the CSS follows a 2 mm product change made in 1 s, within µm, the legs within rating."""
    plant = cp.build(cp.default_parameters().replace(effort_limit=5e4))
    r = cp.simulate("adrc", "crushing", 2.5, 1e-3, crusher=plant, bed_feedforward=1.0,
                    css_setpoint=CSS_CHANGE, **PRODUCTION)
    css = r.metrics(0.6)["css"]
    assert css["setpoint_max"] < 20e-6 and np.abs(r.tau).max() <= 5e4
    assert r.css[-1, 0] == pytest.approx(0.05713, abs=2e-5)
    assert r.css_loop[-1, 1] == pytest.approx(-2e-3 / 0.2919, rel=0.02)  # δz = ΔCSS / k_z
    assert r.metrics(0.6)["z"]["rms"] < 5e-6  # the pose loop tracks the raised reference


def test_the_compiled_css_loop_is_the_python_one_on_the_same_readings(legs65):
    nominal = cp.default_parameters()
    kw = dict(bed_feedforward=1.0, css_setpoint=CSS_CHANGE, **PRODUCTION)
    r = cp.simulate("adrc", "crushing", 1.4, 5e-4, crusher=legs65, model_params=nominal, **kw)
    cfg = resolve_config(controller="adrc", scenario="crushing", duration=1.4, dt=5e-4, **kw)
    pair = _pair(cfg, legs65, nominal, r)
    assert pair[0].compiled is None and pair[1].compiled is not None
    diff = size = doff = 0.0
    for k in range(len(r.t)):
        for dc in pair:
            dc.sample(float(r.t[k]), None, None, r.l_measured[k])
        size = max(size, float(np.abs(pair[0].command).max()))
        diff = max(diff, float(np.abs(pair[1].command - pair[0].command).max()))
        doff = max(doff, abs(pair[1].css_state[0] - pair[0].css_state[0]))
    assert diff <= 1e-9 * size and doff < 1e-12
    assert pair[1].css_state[1] == pytest.approx(pair[0].css_state[1], abs=1e-12)


@pytest.mark.parametrize("setpoint, match", [
    (-0.01, "must be > 0"),
    (0.2, "open side"),
    (0.02, "outside the stroke"),
    ([(1.0, 0.055), (0.5, 0.056)], "increase"),
])
def test_a_css_setpoint_beyond_the_chamber_or_the_stroke_is_refused(setpoint, match):
    kw = dict(bed_feedforward=1.0, css_setpoint=setpoint, **PRODUCTION)
    with pytest.raises(ConfigurationError, match=match):
        cp.simulate("adrc", "crushing", 1.0, 1e-3, **kw)


def test_a_css_setpoint_needs_a_soft_start_and_a_bed():
    with pytest.raises(ConfigurationError, match="soft start"):
        resolve_config(controller="adrc", scenario="crushing", duration=1.0, soft_start=0.0,
                       css_setpoint=0.055, **PRODUCTION)
    with pytest.raises(ConfigurationError, match="crushing chamber"):
        resolve_config(controller="adrc", scenario="disturbed", duration=1.0,
                       control_rate=2000.0, css_setpoint=0.055)


def _observer(rate=2000.0):
    from crusher_pin.control.chain.observer import ExtendedStateObserver

    return ExtendedStateObserver(rate, 4 * W)


def test_the_observers_response_is_one_at_rest_and_what_it_does_to_a_sinusoid():
    """observer_response: 1 for a constant; at 30 Hz the amplitude and phase of f̂ when the
    observer runs on a double integrator pushed by a sinusoid (its known input cancelling)."""
    from crusher_pin.control.chain.bed_estimator import observer_response

    rate, obs = 2000.0, _observer()
    assert observer_response(obs, rate, 1e-6) == pytest.approx(1.0, abs=1e-6)
    w = 2 * np.pi * 30.0
    T, n = 1 / rate, 4000
    x, xd, out = 0.0, 0.0, []
    obs.reset(np.zeros(1) if obs.n == 1 else np.zeros(6), np.zeros(6))
    for k in range(n):  # f held over each period at its middle
        f = np.cos(w * (k + 0.5) * T)
        x, xd = x + T * xd + 0.5 * T * T * f, xd + T * f
        out.append(obs.update(np.full(6, x), np.zeros(6))[2][0])
    t = np.arange(1, n + 1) * T
    late = t > 1.0
    G = observer_response(obs, rate, w)
    np.testing.assert_allclose(np.array(out)[late], np.real(G * np.exp(1j * w * t[late])),
                               atol=1e-9)


def test_the_harmonic_compensator_cancels_its_harmonics_and_passes_the_next():
    """Its internal model: on a synthetic loop y = d − w (the observer's response taken as 1)
    a residual of harmonics 1 … H is cancelled (each to 1e-4 of its size); harmonic H + 1 is
    not (more than half of it stays: only the learnt ones' tails touch it)."""
    omega, rate = 2 * np.pi * 6.0, 2000.0  # whole periods in a second: exact harmonics
    comp = HarmonicCompensator(rate, omega, _observer(), 0.0)
    comp.gains = np.full(len(comp.h), 2.0 / (comp.p.learning_s * rate))  # G = 1
    H = len(comp.h)
    amp = np.array([3e3, -1e3, 2e2, 5e2, 1e2, 4e1])
    n = int(10.0 * rate)
    ys = np.empty((n, 6))
    for k in range(n):
        t = k / rate
        d = sum(amp * np.cos(h * omega * t + 0.3 * h) for h in range(1, H + 2))
        ys[k] = d - comp.wrench(t)
        comp.update(ys[k], None, t)
    t = np.arange(n)[-int(rate):] / rate
    for h in range(1, H + 2):
        left = 2 * np.abs(np.exp(-1j * h * omega * t) @ ys[-int(rate):]) / len(t)
        if h <= H:
            assert np.all(left <= 1e-4 * np.abs(amp)), (h, left)
        else:
            assert np.all(left >= 0.5 * np.abs(amp)), (h, left)


@pytest.mark.parametrize("error_deg, converges", [(80.0, True), (100.0, False)])
def test_the_compensator_converges_while_its_phase_model_is_within_90_degrees(error_deg,
                                                                               converges):
    """Its stability bound: with the loop's phase off its model by less than 90° the learning
    converges; beyond, it does not."""
    omega, rate = 37.28, 2000.0
    comp = HarmonicCompensator(rate, omega, _observer(), 0.0,
                               EstimatorParameters(harmonics=1, learning_s=0.1))
    comp.gains = np.full(1, 2.0 / (0.1 * rate))
    rot = np.exp(-1j * np.radians(error_deg))  # the true loop's phase against the model's
    D = np.full(6, 1e3)
    for k in range(int(6.0 * rate)):
        t = k / rate
        e = (D - comp.C[0]) * rot  # the residual's phasor through the true loop
        comp.update(np.real(e * np.exp(1j * omega * t)), None, t)
    err = np.abs(comp.C[0] - D).max() / 1e3
    assert (err < 1e-3) == converges


def test_the_compiled_compensator_is_the_python_one_and_its_loop_keeps_the_margins(legs65):
    from crusher_pin.sim.sampled_loop import adrc_loop

    nominal = cp.default_parameters()
    kw = dict(bed_profile=STEP, bed_estimator="repetitive", **PRODUCTION)
    r = cp.simulate("adrc", "crushing", 1.6, 5e-4, crusher=legs65, model_params=nominal,
                    bed_feedforward=1.0, **kw)
    cfg = resolve_config(controller="adrc", scenario="crushing", duration=1.6, dt=5e-4,
                         bed_feedforward=1.0, **kw)
    pair = _pair(cfg, legs65, nominal, r)
    assert pair[1].compiled is not None and r.bed_factor is None
    diff = size = 0.0
    for k in range(len(r.t)):
        for dc in pair:
            dc.sample(float(r.t[k]), None, None, r.l_measured[k])
        size = max(size, float(np.abs(pair[0].command).max()))
        diff = max(diff, float(np.abs(pair[1].command - pair[0].command).max()))
    assert diff <= 1e-9 * size
    assert np.abs(pair[0].estimator.C).max() > 0  # it learnt
    c = cp.load(with_visuals=False)
    a = adrc_loop(c, 2000.0, 1, W, 4 * W, scenario="crushing", trajectory="production",
                  estimator=pair[0].estimator)
    assert a.stable and np.nanmin(a.phase_margins_deg) >= 40.0 and a.ms <= 1.6


@pytest.mark.parametrize("params, match", [({"harmonics": 0}, "harmonics"),
                                           ({"harmonics": 17}, "harmonics"),
                                           ({"learning_s": 0.0}, "learning_s")])
def test_bad_compensator_settings_are_refused(params, match):
    with pytest.raises(ConfigurationError, match=match):
        resolve_config(controller="adrc", scenario="crushing", duration=2.0,
                       bed_estimator="repetitive", bed_estimator_params=params, **PRODUCTION)


def test_a_worn_concave_opens_every_gap_by_its_depth_and_weakens_the_bed():
    """Worn 1 mm along its normal the closed side opens by 1 mm over the cosine between the
    liners' normals (within 20 %), the bed at the same pose and rate pushes less."""
    from crusher_pin.loads.material import MaterialLoad

    c = cp.load(with_visuals=False)
    ch, X = c.params.chamber, c.params.home_pose.copy()
    X[3] = 0.02
    opened = ch.worn(1e-3).closed_side(X[None])[0] - ch.closed_side(X[None])[0]
    assert 1e-3 <= opened <= 1.2e-3
    assert ch.worn(0.0).segments == ch.segments and ch.worn(1e-3).worn(0.0).segments == \
        ch.segments
    bed = MaterialLoad(ch, c.params.bed)
    Xd = np.zeros(6)
    Xd[2] = 0.05  # closing: the bed loaded
    fresh = np.abs(bed(1.0, X, Xd)).max()
    bed.set_wear(1e-3)
    worn = np.abs(bed(1.0, X, Xd)).max()
    np.testing.assert_allclose(bed.packed, MaterialLoad(ch.worn(1e-3), c.params.bed).packed)
    assert 0 < worn < fresh


def test_a_run_on_a_wearing_concave_records_the_plants_css_and_the_engine_follows(
        legs65, monkeypatch):
    """The plant's CSS opens by the wear (the reference's is the drawing's); the compiled
    engine, whose packed bed the wear moves in place, runs as the bed evaluated from Python
    does (on encoders of 1e-12 m: on 1 µm ones a reading now and then falls into the next
    quantum and the two agree to a few quanta, not round-off)."""
    kw = dict(crusher=legs65, bed_feedforward=1.0, bed_wear=2e-3,
              **{**PRODUCTION, "encoder_resolution": 1e-12})
    a = cp.simulate("adrc", "crushing", 1.0, 1e-3, **kw)
    opened = a.css[-1, 0] - a.css[-1, 1]  # the plant's against the drawn reference's
    assert 1.8e-3 <= opened <= 2.6e-3
    monkeypatch.setattr(sim_setup.PlantLoad, "compiled_parameters", property(lambda s: None))
    b = cp.simulate("adrc", "crushing", 1.0, 1e-3, **kw)  # the bed evaluated from Python
    np.testing.assert_allclose(a.X, b.X, rtol=0, atol=1e-9)


@pytest.mark.parametrize("wear, match", [(-1e-3, "0 ... 10 mm"), (0.02, "0 ... 10 mm"),
                                         ([(1.0, 0.0), (0.5, 1e-3)], "increase"),
                                         (float("inf"), "finite")])
def test_bad_wear_is_refused(wear, match):
    with pytest.raises(ConfigurationError, match=match):
        resolve_config(controller="adrc", scenario="crushing", duration=2.0, bed_wear=wear,
                       **PRODUCTION)
    with pytest.raises(ConfigurationError, match="control_rate"):
        resolve_config(controller="robust", scenario="crushing", duration=2.0, bed_wear=1e-3)
