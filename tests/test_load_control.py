"""Control under the real load (issue 32): the soft start, the closed-side setting and the
controller's bed model. The harmonic observer's own tests are in test_chain.py."""

from __future__ import annotations

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin.control.chain import DelayLine, DigitalController, ForceActuator, IdealSensor
from crusher_pin.control.trajectory import PrecessionTrajectory, blend, preset
from crusher_pin.errors import ConfigurationError
from crusher_pin.machine import chamber as chamber_module
from crusher_pin.machine import kinematics
from crusher_pin.machine.chamber import radius


@pytest.fixture(scope="module")
def params():
    return cp.default_parameters()


@pytest.fixture(scope="module")
def soft(params):
    return PrecessionTrajectory(*preset("production"), params=params, soft_start=0.5)


def test_the_blend_is_a_quintic_with_flat_ends():
    s, s1, s2 = blend(np.array([0.0, 1.0]))
    np.testing.assert_array_equal(s, [0.0, 1.0])
    np.testing.assert_array_equal(s1, [0.0, 0.0])
    np.testing.assert_array_equal(s2, [0.0, 0.0])
    u, h = np.linspace(0.05, 0.95, 7), 1e-6
    np.testing.assert_allclose(blend(u)[1], (blend(u + h)[0] - blend(u - h)[0]) / (2 * h),
                               atol=1e-8)
    np.testing.assert_allclose(blend(u)[2], (blend(u + h)[1] - blend(u - h)[1]) / (2 * h),
                               atol=1e-6)


def test_the_soft_start_begins_at_rest_at_the_machine_and_becomes_the_gyration(soft, params):
    X, Xd, Xdd = soft(0.0)
    np.testing.assert_array_equal(X, params.home_pose)
    np.testing.assert_array_equal(Xd, np.zeros(6))
    np.testing.assert_array_equal(Xdd, np.zeros(6))
    plain = PrecessionTrajectory(*preset("production"), params=params)
    for t in (0.5, 0.73, 2.0):  # from T_s on, the gyration itself
        for a, b in zip(soft(t), plain(t)):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-15)


def test_the_soft_start_is_continuous_in_velocity_and_acceleration(soft):
    """Position, velocity and acceleration are continuous across T_s (left and right limits
    agree) and inside the blend the rates are the derivatives (central differences)."""
    eps = 1e-9  # across 2·eps each moves by its rate: the gyration's jerk is ~2e3 m/s³, rad/s³
    for a, b in zip(soft(0.5 - eps), soft(0.5 + eps)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e4 * eps)
    h = 1e-6
    for t in (0.05, 0.2, 0.45):
        X, Xd, Xdd = soft(t)
        np.testing.assert_allclose((soft(t + h)[0] - soft(t - h)[0]) / (2 * h), Xd, atol=1e-8)
        np.testing.assert_allclose((soft(t + h)[1] - soft(t - h)[1]) / (2 * h), Xdd, atol=2e-7)


def test_the_compiled_soft_start_is_the_python_one(soft):
    t = np.linspace(0.0, 0.8, 37)
    vec = soft(t)
    for k, tk in enumerate(t):  # scalar times go through the compiled kernel
        for a, b in zip(soft(float(tk)), vec):
            np.testing.assert_allclose(a, b[k], rtol=0, atol=1e-14)
        for a, b in zip(soft._blend(float(tk), *soft._at(float(tk))), vec):
            np.testing.assert_allclose(a, b[k], rtol=0, atol=1e-14)


@pytest.mark.parametrize("settings, match", [
    (dict(soft_start=-0.1), r"soft_start = -0.1 s must be finite and >= 0"),
    (dict(soft_start=2.0), r"soft_start = 2 s is longer than the run \(duration = 1 s\)"),
    (dict(soft_start=float("nan")), r"soft_start = nan s must be finite"),
    (dict(bed_feedforward=-1.0, control_rate=1e3), r"bed_feedforward = -1.0 must be finite and >= 0"),
    (dict(bed_feedforward=float("inf"), control_rate=1e3), r"bed_feedforward = inf must be finite"),
    (dict(bed_feedforward=1.0), r"bed_feedforward = 1 needs a control_rate"),
])
def test_bad_start_and_bed_model_settings_are_refused(settings, match):
    with pytest.raises(ConfigurationError, match=match):
        cp.SimulationConfig(**{"duration": 1.0, **settings})


def test_the_operating_points_choose_their_start():
    assert cp.SimulationConfig(trajectory="paper").soft_start == 0.0  # the reproduction's
    assert cp.SimulationConfig(trajectory="production").soft_start == 0.5
    assert cp.SimulationConfig(trajectory="production", duration=0.2, dt=1e-3).soft_start == 0.2


def test_the_closed_side_setting_at_home_is_the_profiles_own_gap(params):
    """At home the chamber is a surface of revolution: the discharge gap is the same at every
    azimuth and is the 2-D intersection of the mantle's normal with the concave's cone."""
    ch = params.chamber
    zeta, h = ch.discharge, params.home_height
    r, slope = radius(ch.mantle, zeta)
    k = 1 / np.sqrt(1 + slope ** 2)
    n = np.array([k, -slope * k])  # the outward normal in the (ρ, z) plane
    c = ch.concave
    b = (c[1, 1] - c[0, 1]) / (c[1, 0] - c[0, 0])
    a = c[0, 1] - b * c[0, 0]
    z0 = zeta + h  # ρ = a + b·z on the ray (r, z0) + t·n
    t = (a + b * z0 - r) / (n[0] - b * n[1])
    np.testing.assert_allclose(ch.closed_side(params.home_pose[None]), [t], rtol=0, atol=1e-12)


def test_the_closed_side_setting_of_a_tilted_pose_is_the_smallest_gap_found_densely(soft):
    X = np.array([soft(0.1)[0], soft(0.9)[0],
                  [0.004, -0.003, soft.params.home_height - 0.002, 0.01, -0.02, 0.03]])
    ch = soft.params.chamber
    phi = np.broadcast_to(np.linspace(0, 2 * np.pi, 400_001), (3, 400_001))
    dense = ch.discharge_gaps(X, phi).min(axis=1)
    found = ch.closed_side(X)
    assert np.all(found <= dense + 1e-12)  # never above a gap that exists
    np.testing.assert_allclose(found, dense, rtol=0, atol=1e-10)


@pytest.mark.skipif(chamber_module._compiled is None, reason="built without the C twins")
def test_the_compiled_closed_side_is_the_numpy_search(params):
    """css.c runs the same search as Chamber.closed_side: the same settings to round-off, on
    poses across the workspace and along a run."""
    tr = PrecessionTrajectory(*preset("production"), params=params)
    rng = np.random.default_rng(42)
    X = np.concatenate([tr(rng.uniform(0, 1, 300))[0] + rng.normal(0, 2e-3, (300, 6)),
                        params.home_pose + rng.normal(0, [0.01] * 3 + [0.02] * 3, (300, 6))])
    ch = params.chamber
    np.testing.assert_allclose(ch.closed_side(X), ch.closed_side(X, backend="numpy"), rtol=0,
                               atol=1e-14)


def test_a_gyration_holds_one_closed_side_setting(params):
    tr = PrecessionTrajectory(*preset("production"), params=params)
    css = params.chamber.closed_side(tr(np.linspace(0, tr.period, 40))[0])
    assert np.ptp(css) < 1e-12 and 0.03 < css[0] < 0.08


class _Zero(cp.Controller):
    """A law that commands nothing: what reaches the legs is the chain's own part."""

    def task_force(self, t, X, Xd, ref):
        return np.zeros(6), self.model.terms(X, Xd)[3]


def test_the_bed_model_is_fed_forward_at_the_hold_the_command_will_act_in(params):
    model = cp.LagrangeModel(params)
    ref = PrecessionTrajectory(params=params)
    seen = []

    def bed(t, X, Xd):  # a known wrench, recorded where it is asked
        seen.append((t, X.copy()))
        return np.array([100.0, -50.0, 2000.0, 30.0, -20.0, 5.0]) * (1 + t)

    rate, delay = 1000.0, 2
    dc = DigitalController(_Zero(model), ref, rate, IdealSensor(), None,
                           kinematics.geometry_from_params(params), DelayLine(delay),
                           ForceActuator(), bed=bed)
    X0 = params.home_pose
    dc.reset(X0, np.zeros(6))
    X, Xd = ref(0.01)[:2]
    dc.sample(0.01, X, Xd, None)
    lead = (delay + 0.5) / rate
    assert seen[-1][0] == pytest.approx(0.01 + lead, abs=1e-15)
    np.testing.assert_array_equal(seen[-1][1], ref(0.01 + lead)[0])
    J = model.terms(X, Xd)[3]
    w = bed(0.01 + lead, X, Xd)
    np.testing.assert_allclose(dc.command, -np.linalg.solve(J.T, w), rtol=1e-12)


def test_the_soft_start_starts_the_chain_at_the_holding_force(params):
    """With a soft start the delay line and the actuators begin at the forces that hold the
    controller's model at rest at home, so the first samples ask for no step."""
    model = cp.LagrangeModel(params)
    ref = PrecessionTrajectory(params=params)
    dc = DigitalController(_Zero(model), ref, 1000.0, IdealSensor(), None,
                           kinematics.geometry_from_params(params), DelayLine(2),
                           ForceActuator(200.0))
    X0 = params.home_pose
    dc.reset(X0, np.zeros(6), hold=True)
    M, cXd, G, J = model.terms(X0, np.zeros(6))
    hold = np.linalg.solve(J.T, G)
    np.testing.assert_allclose(dc.force(0.0), hold, rtol=1e-12)
    dc.sample(0.0, X0, np.zeros(6), None)  # the zero command enters the line behind hold
    np.testing.assert_allclose(dc.applied, hold, rtol=1e-12)


def test_a_paper_run_with_the_soft_start_stays_within_the_rating(crusher):
    """The paper's start asks ~51 kN in the first sample; the soft start holds the same run
    within the 10 kN rating from t = 0 on."""
    kw = dict(crusher=crusher, control_rate=2000.0, sensing="encoders", control_delay=1)
    hard = cp.simulate("adrc", "disturbed", 0.05, 1e-3, **kw)
    soft = cp.simulate("adrc", "disturbed", 0.5, 1e-3, soft_start=0.5, **kw)
    rating = crusher.params.effort_limit
    assert np.abs(hard.tau).max() > 2 * rating
    assert np.abs(soft.tau).max() < 0.1 * rating
    np.testing.assert_array_equal(soft.X_d[0], crusher.params.home_pose)


def test_a_crushing_run_reports_its_closed_side_setting(crusher, tmp_path):
    r = cp.simulate("adrc", "crushing", 0.05, 1e-3, crusher=crusher, trajectory="production",
                    control_rate=2000.0, bed_feedforward=1.0, observer_harmonics=[1])
    css = r.metrics(0.0)["css"]
    assert set(css) == {"rms", "max", "min", "reference", "oss_reference"}
    assert 0 <= css["rms"] <= css["max"] < 1e-3
    assert css["reference"] < css["oss_reference"] < 0.1  # the open side, wider
    assert 0.05 < css["reference"] < 0.075  # between the gyration's 55 mm and home's 71 mm
    r.save(tmp_path / "run")
    back = cp.SimulationResult.load(tmp_path / "run.npz")
    np.testing.assert_array_equal(back.css, r.css)
    assert "css_d" in r.to_csv().splitlines()[0]
    assert cp.simulate("adrc", "disturbed", 0.02, 1e-3, crusher=crusher,
                       control_rate=2000.0).css is None  # no bed, no setting


@pytest.mark.parametrize("sampled", [False, True])
def test_a_compiled_soft_start_run_equals_the_pure_python_run(crusher, sampled):
    """The compiled engine (and its compiled digital chain) blends the reference as the
    Python trajectory does, and starts the chain at the same holding force."""
    kw = dict(soft_start=0.15, **({"control_rate": 1000.0, "control_delay": 1}
                                  if sampled else {}))
    a = cp.simulate("robust", "disturbed", 0.2, crusher=crusher, **kw)
    b = cp.simulate("robust", "disturbed", 0.2, crusher=crusher, backend="numpy", **kw)
    np.testing.assert_allclose(a.X, b.X, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.tau, b.tau, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(a.X_d[0], crusher.params.home_pose)
