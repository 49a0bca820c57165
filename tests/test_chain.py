"""The real controller's signal chain: encoders, the discrete ESO, delay, force lag, ADRC."""

from __future__ import annotations

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin.control.chain import (
    DelayLine,
    EncoderSensor,
    ExtendedStateObserver,
    ForceActuator,
    current_gains,
    transition,
)
from crusher_pin.errors import ConfigurationError

#: the engine's convergence criterion (engine II): 2 % + 0.01 µm / 0.01 µrad, forces 1 % + 2 N
CRITERION = (0.02, 1e-8, 1e-8, 2.0)


@pytest.mark.parametrize("omega_o, rate", [(1000.0, 2000.0), (250.0, 500.0), (3e4, 2e4)])
def test_the_closed_form_gains_put_all_three_error_poles_at_exp_minus_omega_T(omega_o, rate):
    eso = ExtendedStateObserver(rate, omega_o, n=1)
    beta = np.exp(-omega_o / rate)
    # characteristic polynomial of (I − L·H)·Φ against (z − β)³ (eigenvalues of a defective
    # matrix are ill-conditioned, its coefficients are not)
    np.testing.assert_allclose(np.poly(eso.error_matrix), np.poly([beta] * 3), rtol=0, atol=1e-12)
    np.testing.assert_allclose(current_gains(omega_o, 1 / rate), eso.L)


@pytest.mark.parametrize("harmonics", [[1], [1, 2]])
def test_the_harmonic_eso_has_its_poles_at_exp_minus_omega_T_and_is_the_constant_one_without(
        harmonics):
    rate, omega_o, w = 2000.0, 4 * 2 * np.pi * 40, 2 * np.pi * 5.93
    eso = ExtendedStateObserver(rate, omega_o, n=1, harmonics=harmonics, omega=w)
    n = 3 + 2 * len(harmonics)
    beta = np.exp(-omega_o / rate)
    # the coefficients to the accuracy Ackermann's formula keeps: it solves with the
    # observability matrix, cond 5e11 (one harmonic) and 4e15 (two) at 2 kHz
    np.testing.assert_allclose(np.poly(eso.error_matrix), np.poly([beta] * n), rtol=0,
                               atol=1e-9 if len(harmonics) == 1 else 1e-6)
    from crusher_pin.control.chain.observer import harmonic_model, pole_placement

    Phi, Gamma = harmonic_model(1 / rate, w, ())
    constant = ExtendedStateObserver(rate, omega_o, n=1)
    np.testing.assert_allclose(Phi, constant.Phi, rtol=0, atol=1e-15)
    np.testing.assert_allclose(Gamma, constant.Gamma, rtol=0, atol=1e-15)
    np.testing.assert_allclose(pole_placement(Phi, beta), constant.L, rtol=1e-12)


def test_the_harmonic_eso_rejects_a_sinusoid_at_the_gyration_exactly():
    """On ẍ = d₀ + A·sin(ωt + φ), sampled exactly, the harmonic model's estimate of the
    disturbance converges to it to round-off; the constant model's lags it by ~10 %."""
    rate, w = 2000.0, 2 * np.pi * 5.93
    T, d0, A, ph = 1 / rate, 0.7, 3.0, 0.3

    def x(t):
        return d0 * t * t / 2 - (A / w**2) * (np.sin(w * t + ph) - np.sin(ph) - w * t * np.cos(ph))

    harmonic = ExtendedStateObserver(rate, 1000.0, n=1, harmonics=[1], omega=w)
    constant = ExtendedStateObserver(rate, 1000.0, n=1)
    for eso in (harmonic, constant):
        eso.reset(np.zeros(1))
    err = {id(harmonic): [], id(constant): []}
    for k in range(4000):
        t = k * T
        for eso in (harmonic, constant):
            f = eso.update(np.array([x(t)]), np.zeros(1))[2][0]
            err[id(eso)].append(abs(f - (d0 + A * np.sin(w * t + ph))))
    assert max(err[id(harmonic)][-1000:]) < 1e-6
    assert max(err[id(constant)][-1000:]) > 0.05 * A


def test_the_discrete_eso_converges_with_its_designed_poles_on_a_known_double_integrator():
    T, omega_o = 1 / 2000, 1000.0
    eso = ExtendedStateObserver(1 / T, omega_o, n=1)
    A = eso.error_matrix
    I_LH = np.eye(3) - np.outer(eso.L, [1.0, 0.0, 0.0])
    Phi, Gamma = transition(T)
    for ramp in (0.0, 3.0):  # a constant disturbance, then a ramp
        x = np.array([0.01, -0.2, 5.0])  # true position, rate, disturbance
        z = np.zeros(3)
        eso.reset(np.array([z[0]]), np.array([z[1]]), np.array([z[2]]))
        w = ramp * np.array([T**3 / 6, T**2 / 2, T])
        e_inf = np.linalg.solve(np.eye(3) - A, I_LH @ w)
        e0 = x - z
        u_prev = 0.0
        for k in range(1, 61):
            x = Phi @ x + Gamma * u_prev + w
            eso.update(np.array([x[0]]), np.array([u_prev]))
            u_prev = np.cos(0.3 * k)  # any known input: the error must not depend on it
            # closed form: e_k = A^k·(e_0 − e_∞) + e_∞
            want = np.linalg.matrix_power(A, k) @ (e0 - e_inf) + e_inf
            np.testing.assert_allclose(x - eso.z[:, 0], want, rtol=1e-9, atol=1e-9 * abs(e0).max())
        if ramp == 0.0:  # a constant disturbance is found exactly (e_∞ = 0, β^60 ≈ 1e-13)
            assert abs(x[2] - eso.z[2, 0]) < 1e-6 * 5.0


def test_encoder_readings_are_whole_multiples_of_the_resolution_and_noise_has_its_sigma():
    r = 1e-6
    s = EncoderSensor(r, 0.0)
    lengths = 0.35 + np.random.default_rng(1).uniform(-0.01, 0.01, (1000, 6))
    q = np.array([s.read(None, None, l)[2] for l in lengths])
    np.testing.assert_allclose(q / r, np.round(q / r), atol=1e-6)
    assert np.abs(q - lengths).max() <= 0.5 * r * (1 + 1e-9)
    noisy = EncoderSensor(r, 5e-6, seed=3)
    n = np.array([noisy.read(None, None, lengths[0])[2] for _ in range(20000)]) - s.quantise(
        lengths[0])
    assert abs(n.std() / 5e-6 - 1) < 0.02  # the std of 120,000 draws is known to 0.2 %
    assert abs(n.mean()) < 5e-6 * 0.02
    noisy.reset()  # the seed restarts the sequence
    again = np.array([noisy.read(None, None, lengths[0])[2] for _ in range(3)]) - s.quantise(
        lengths[0])
    np.testing.assert_array_equal(again, n[:3])


def test_a_delay_line_shifts_the_commands_by_exactly_d_samples():
    line = DelayLine(3)
    out = [line.push(np.full(6, k)) for k in range(10)]
    assert [o[0] for o in out] == [0, 0, 0, 0, 1, 2, 3, 4, 5, 6]


def test_the_force_lag_has_the_requested_time_constant():
    fa = 50.0
    act = ForceActuator(fa)
    act.reset(np.zeros(6))
    act.command(0.0, np.zeros(6))
    act.command(0.1, np.full(6, 100.0))  # a step of 100 N at t = 0.1 s
    tc = 1 / (2 * np.pi * fa)
    np.testing.assert_allclose(act.force(0.1 + tc), 100 * (1 - np.exp(-1)), rtol=1e-12)
    np.testing.assert_allclose(act.force(0.1 + 5 * tc), 100 * (1 - np.exp(-5)), rtol=1e-12)
    # a new command starts from where the lag is, continuously
    before = act.force(0.1 + tc)
    act.command(0.1 + tc, np.zeros(6))
    np.testing.assert_allclose(act.force(0.1 + tc), before)
    lim = ForceActuator(None, limit=10.0)
    lim.command(0.0, np.array([20.0, -20, 5, 0, 0, 0]))
    np.testing.assert_array_equal(lim.force(0.0), [10.0, -10, 5, 0, 0, 0])


@pytest.fixture(scope="module")
def adrc_run(crusher):
    """ADRC at 1 kHz on 1 µm encoders with two samples of delay, recorded every sample."""
    return cp.simulate("adrc", "disturbed", 1.2, 1e-3, crusher=crusher, control_rate=1000.0,
                       sensing="encoders", control_delay=2)


def test_a_sampled_run_records_readings_estimates_and_delayed_forces(adrc_run):
    r = adrc_run
    q = r.l_measured / 1e-6
    np.testing.assert_allclose(q, np.round(q), atol=1e-6)  # the readings the controller used
    assert np.abs(r.l_measured - r.leg_lengths).max() <= 0.5e-6 * (1 + 1e-9)
    # the applied force at sample k is the command of sample k − 2 (no lag, no saturation)
    np.testing.assert_array_equal(r.tau[2:], r.tau_cmd[:-2])
    m = r.metrics()
    assert m["estimation"]["z"]["rms"] < 1e-6  # the pose from 1 µm readings is right to ~µm
    assert r.meta["control_samples"] == 1201


def test_adrc_on_encoders_tracks_to_micrometres(adrc_run):
    # at 1 kHz with 2 ms of delay: the paper's robust accuracy (≤ 50 µm in z, ≤ 5 µrad)
    m = adrc_run.metrics()
    assert m["z"]["rms"] < 5e-6 and m["alpha"]["rms"] < 5e-6, m


def test_a_force_lag_applies_less_than_the_command(crusher):
    r = cp.simulate("adrc", "disturbed", 0.2, 1e-3, crusher=crusher, control_rate=1000.0,
                    actuator_bandwidth=200.0)
    assert np.abs(r.tau - r.tau_cmd)[1:].max() > 1.0  # the lag is felt
    assert np.all(np.isfinite(r.tau))


def test_encoders_of_vanishing_resolution_reproduce_the_ideal_runs(crusher):
    # CTC on encoders (resolution 1e-12 m, no noise, no delay, 10 kHz, a fast observer) is
    # the continuous CTC run within the convergence criterion
    ctc = cp.simulate("ctc", "disturbed", 1.2, 1e-3, crusher=crusher)
    enc = cp.simulate("ctc", "disturbed", 1.2, 1e-3, crusher=crusher, control_rate=1e4,
                      sensing="encoders", encoder_resolution=1e-12, observer_bandwidth=1e4)
    assert enc.deviations(ctc, tolerance=CRITERION) == []
    # ADRC (no continuous form: its observer is discrete) on encoders is ADRC on the exact pose
    ideal = cp.simulate("adrc", "disturbed", 1.2, 1e-3, crusher=crusher, control_rate=2000.0)
    enc = cp.simulate("adrc", "disturbed", 1.2, 1e-3, crusher=crusher, control_rate=2000.0,
                      sensing="encoders", encoder_resolution=1e-12)
    assert enc.deviations(ideal, tolerance=CRITERION) == []


def test_the_robust_law_on_fine_encoders_at_50_khz_is_the_ideal_sampled_law(crusher):
    # the robust law's gain needs ~50 kHz; there the observer-fed law is the exact-state one
    kw = dict(crusher=crusher, control_rate=5e4)
    ideal = cp.simulate("robust", "disturbed", 0.3, 1e-3, **kw)
    enc = cp.simulate("robust", "disturbed", 0.3, 1e-3, sensing="encoders",
                      encoder_resolution=1e-12, observer_bandwidth=5e4, **kw)
    assert enc.deviations(ideal, t_from=0.2, tolerance=CRITERION) == []


@pytest.mark.parametrize("settings, match", [
    (dict(sensing="encoders"), "sensing = 'encoders' needs a control_rate"),
    (dict(control_delay=1), "control_delay = 1 needs a control_rate"),
    (dict(controller="adrc"), "adrc.*needs a control_rate"),
    (dict(actuator_bandwidth=50.0), "actuator_bandwidth = 50.0 needs a control_rate"),
    (dict(control_rate=1e3, encoder_resolution=0.0), r"encoder_resolution = 0.0 m must be"),
    (dict(control_rate=1e3, encoder_resolution=float("nan")), r"encoder_resolution = nan"),
    (dict(control_rate=1e3, encoder_noise=-1e-6), r"encoder_noise = -1e-06 m must be"),
    (dict(control_rate=1e3, control_delay=1.5), r"control_delay = 1.5 must be a whole number"),
    (dict(control_rate=1e3, control_delay=-1), r"control_delay = -1 must be a whole number"),
    (dict(control_rate=1e3, actuator_bandwidth=0.0), r"actuator_bandwidth = 0.0 Hz must be"),
    (dict(control_rate=1e3, sensing="camera"), r"unknown sensing 'camera'"),
    (dict(control_rate=1e12), r"control_rate = 1e\+12 Hz is above"),
    (dict(controller="adrc", control_rate=1e3, observer_bandwidth=500.0), "omega_o"),
    (dict(controller="pid"), r"unknown controller 'pid'"),
    (dict(control_rate=1e3, observer_harmonics=[0]), r"observer_harmonics = \[0\] must list"),
    (dict(control_rate=1e3, observer_harmonics=[1.5]), r"must list distinct whole numbers"),
    (dict(control_rate=1e3, observer_harmonics=[1, 1]), r"must list distinct whole numbers"),
    (dict(control_rate=1e3, observer_harmonics=[1], omega=0.0), r"need a gyration: omega = 0"),
    (dict(observer_harmonics=[1]), r"observer_harmonics = \[1\] needs a control_rate"),
])
def test_bad_chain_settings_are_refused_naming_the_value_and_the_rule(settings, match):
    with pytest.raises(ConfigurationError, match=match):
        cp.SimulationConfig(**{"duration": 1.0, **settings})


def test_an_unknown_adrc_gain_is_refused(crusher):
    with pytest.raises(ConfigurationError, match="bad gains for adrc"):
        cp.simulate("adrc", "disturbed", 0.01, 1e-3, crusher=crusher, control_rate=1e3,
                    gains={"omega": 10.0})
    with pytest.raises(ConfigurationError, match="omega_c must be finite and > 0"):
        cp.simulate("adrc", "disturbed", 0.01, 1e-3, crusher=crusher, control_rate=1e3,
                    gains={"omega_c": -1.0})


def test_a_sampled_result_keeps_its_chain_through_save_and_load(adrc_run, tmp_path):
    adrc_run.save(tmp_path / "adrc")
    back = cp.SimulationResult.load(tmp_path / "adrc.npz")
    for k in ("tau_cmd", "X_hat", "l_measured"):
        np.testing.assert_array_equal(getattr(back, k), getattr(adrc_run, k))
    assert "tau_cmd1" in adrc_run.to_csv().splitlines()[0]
