"""The controllers: closed-loop error equations and the Lyapunov identity of the robust law."""

from __future__ import annotations

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin.errors import ConfigurationError


@pytest.fixture(scope="module")
def lm(params):
    return cp.LagrangeModel(params)


@pytest.fixture(scope="module")
def cases(crusher):
    """Seeded (t, X, Ẋ, reference) tuples near the trajectory."""
    traj = cp.PrecessionTrajectory(params=crusher.params)
    rng = np.random.default_rng(8)
    out = []
    for t in rng.uniform(0, 2, 30):
        ref = traj(t)
        X = ref[0] + rng.normal(size=6) * np.array([2e-3, 2e-3, 2e-3, 1e-2, 1e-2, 1e-2])
        Xd = ref[1] + rng.normal(size=6) * 0.05
        out.append((t, X, Xd, ref))
    return out


def test_ctc_closed_loop_is_linear_with_exact_model(lm, cases):
    ctrl = cp.ComputedTorqueController(lm, Kp=100.0, Kd=[100.0, 90, 80, 70, 60, 50])
    for t, X, Xd, (X_d, Xd_d, Xdd_d) in cases:
        Xdd = lm.forward_dynamics(X, Xd, ctrl(t, X, Xd, (X_d, Xd_d, Xdd_d)))
        e, ed, edd = X_d - X, Xd_d - Xd, Xdd_d - Xdd
        np.testing.assert_allclose(edd + ctrl.Kd * ed + ctrl.Kp * e, 0.0, atol=1e-9)


def test_robust_closed_loop_error_equation(lm, cases):
    ctrl = cp.RobustController(lm)
    for t, X, Xd, ref in cases:
        Xdd = lm.forward_dynamics(X, Xd, ctrl(t, X, Xd, ref))
        e, ed, s, Xd_r, Xdd_r = ctrl.signals(X, Xd, ref)
        sd = Xdd - Xdd_r
        lhs = lm.mass_matrix(X) @ sd + lm.coriolis_matrix(X, Xd) @ s
        rhs = -ctrl.K * s - ctrl.beta * ctrl.rho_f * s / (np.linalg.norm(s) + ctrl.eps)
        np.testing.assert_allclose(lhs, rhs, atol=1e-9 * np.abs(rhs).max())


def test_robust_lyapunov_derivative(lm, cases):
    # V = ½ sᵀMs; with an exact model and a disturbance d the error equation gives
    # V̇ = −K‖s‖² − βρf‖s‖²/(‖s‖+ε) + sᵀd (Ṁ − 2C skew); Ṁ by central differences.
    ctrl = cp.RobustController(lm)
    d = np.array([10.0, 15.0, 10.0, 15.0, 10.0, 10.0])
    h = 1e-6
    for t, X, Xd, ref in cases:
        tau = ctrl(t, X, Xd, ref)
        Xdd = lm.forward_dynamics(X, Xd, tau, disturbance=d)
        _, _, s, _, Xdd_r = ctrl.signals(X, Xd, ref)
        Mdot = (lm.mass_matrix(X + h * Xd) - lm.mass_matrix(X - h * Xd)) / (2 * h)
        Vdot = s @ lm.mass_matrix(X) @ (Xdd - Xdd_r) + 0.5 * s @ Mdot @ s
        ns = np.linalg.norm(s)
        expected = -ctrl.K * ns**2 - ctrl.beta * ctrl.rho_f * ns**2 / (ns + ctrl.eps) + s @ d
        assert Vdot == pytest.approx(expected, rel=1e-6)
        # and the H∞ inequality V̇ + ½‖z‖² − ½γ²‖d‖² <= −α1‖s‖² (+ ρf·ε with model error)
        z = ctrl.r2 * s
        assert Vdot + 0.5 * z @ z - 0.5 * ctrl.gamma**2 * d @ d <= -ctrl.alpha1 * ns**2 + 1e-9


def test_penalty_output_is_r2_times_s(lm, cases):
    ctrl = cp.RobustController(lm)
    _, X, Xd, ref = cases[0]
    e, ed, s, _, _ = ctrl.signals(X, Xd, ref)
    np.testing.assert_allclose(ctrl.r1 * e + ctrl.r2 * ed, ctrl.r2 * s, atol=1e-15)
    assert ctrl.K == pytest.approx(10.0 + 0.5 + 0.005)


def test_model_error_bound_holds_in_the_uncertain_scenario(crusher, cases):
    # Δ = (M̂ − M)Ẍ_r + (Ĉ − C)Ẋ_r + (Ĝ − G) stays well below ρf = 2000 near the trajectory
    true, wrong = cp.LagrangeModel(crusher.params), cp.LagrangeModel(
        crusher.params.scaled(mantle=0.8, legs=0.0))
    ctrl = cp.RobustController(wrong)
    for _, X, Xd, ref in cases:
        _, _, _, Xd_r, Xdd_r = ctrl.signals(X, Xd, ref)
        delta = [m.mass_matrix(X) @ Xdd_r + m.coriolis_product(X, Xd, Xd_r) + m.gravity(X)
                 for m in (wrong, true)]
        assert np.linalg.norm(delta[0] - delta[1]) < ctrl.rho_f


def test_controllers_hold_their_own_model(params):
    wrong = params.scaled(mantle=0.8)
    ctrl = cp.RobustController(wrong)
    assert ctrl.model.mass == pytest.approx(0.8 * 182.0)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda p: cp.ComputedTorqueController(p, Kp=[1.0, 2.0]), r"Kp .* shape \(6,\)"),
        (lambda p: cp.ComputedTorqueController(p, Kd=-1.0), "Kd must be finite and > 0"),
        (lambda p: cp.ComputedTorqueController(p, Kp=np.eye(6)), r"shape \(6,\), got \(6, 6\)"),
        (lambda p: cp.RobustController(p, eps=0.0), "eps must be finite and > 0"),
        (lambda p: cp.RobustController(p, beta=0.5), "beta = 0.5 must be >= 1"),
        (lambda p: cp.RobustController(p, alpha="fast"), "alpha must be a number"),
    ],
)
def test_bad_gains(params, make, match):
    with pytest.raises(ConfigurationError, match=match):
        make(params)
