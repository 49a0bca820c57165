"""Pinocchio's closed-chain dynamics: known answers, inverse vs forward, vs Lagrange, errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import crusher_pin as cp
from crusher_pin.errors import InvalidInputError, StrokeLimitError
from crusher_pin.machine import known_answers as ka
from crusher_pin.reports import crossval

from .test_loops import robot_file


def test_static_forces_at_home(crusher, params):
    tau = crusher.inverse_dynamics(params.home_pose, np.zeros(6), np.zeros(6))
    np.testing.assert_allclose(tau, ka.HOME_STATIC_FORCE, atol=5e-3)
    M = crusher.task_dynamics(params.home_pose, np.zeros(6))[0]
    assert np.all(np.abs(np.diag(M) - ka.HOME_MASS_DIAGONAL) <= ka.HOME_MASS_DIAGONAL_DIGITS)


def test_loop_forces_at_rest(crusher, params):
    # holding the crusher at home, each rod is pushed by the actuator (392.43 N along the leg)
    # and pulled by its weight: the mantle hinge takes 392.43 − m2·g·cos(39.435°) along the leg
    X0 = params.home_pose
    tau = crusher.inverse_dynamics(X0, np.zeros(6), np.zeros(6))
    a = crusher.dynamics.tree_forward(crusher.configuration(X0), np.zeros(crusher.model.nv),
                                      crusher.dynamics.actuation(tau))
    assert np.abs(a).max() < 1e-10
    axial = np.abs(crusher.dynamics.loop_forces()[:, 2])  # rod frame: z along the leg
    expected = tau[0] - params.rod_mass * params.gravity * params.home_leg_directions[0, 2]
    np.testing.assert_allclose(axial, expected, rtol=1e-10)


def test_inverse_dynamics_inverts_forward_dynamics(crusher):
    states = crossval.crusher_states(crusher, 100, seed=3)
    worst = 0.0
    for X, Xd, tau in states:
        Xdd = crusher.forward_dynamics(X, Xd, tau)
        worst = max(worst, crossval.relative_error(crusher.inverse_dynamics(X, Xd, Xdd), tau))
    assert worst <= 1e-10


def test_pinocchio_agrees_with_lagrange(crusher):
    # The two are independent derivations; double precision gives ~1e-14, so 1e-10 is a
    # real tolerance that any modelling slip (a missed term, a wrong frame) breaks.
    lm = cp.LagrangeModel(crusher.params)
    results = crossval.compare(crossval.crusher_quantities(crusher, lm),
                               crossval.crusher_states(crusher, 200, seed=11))
    bad = {r.name: r.max for r in results.values() if not r.passes(1e-10)}
    assert bad == {}


def test_comparison_detects_a_wrong_model(crusher):
    wrong = cp.LagrangeModel(crusher.params.replace(rod_com=0.11))
    results = crossval.compare(crossval.crusher_quantities(crusher, wrong),
                               crossval.crusher_states(crusher, 5, seed=1))
    assert results["M"].max > 1e-6 and results["forward dynamics"].max > 1e-6


def test_disturbance_enters_as_a_generalized_force(crusher, rng):
    lm = cp.LagrangeModel(crusher.params)
    X, Xd, tau = crossval.crusher_states(crusher, 1, seed=5)[0]
    d = np.array([10.0, -15.0, 10.0, 15.0, -10.0, 10.0])
    np.testing.assert_allclose(crusher.forward_dynamics(X, Xd, tau, disturbance=d),
                               lm.forward_dynamics(X, Xd, tau, disturbance=d), rtol=1e-10,
                               atol=1e-10)


def test_errors(crusher, params):
    with pytest.raises(StrokeLimitError):
        crusher.forward_dynamics(params.home_pose + [0, 0, 0.1, 0, 0, 0], np.zeros(6), np.zeros(6))
    with pytest.raises(InvalidInputError, match="tau must be finite"):
        crusher.forward_dynamics(params.home_pose, np.zeros(6), [np.nan] * 6)
    with pytest.raises(InvalidInputError, match="Xdd must have shape"):
        crusher.inverse_dynamics(params.home_pose, np.zeros(6), np.zeros(3))


# -- check the checker: the same comparison on a textbook double pendulum --------------------
def pendulum_lagrange(q, qd, p):
    """Textbook planar double pendulum (angles from the upward vertical, about x)."""
    m1, m2, l1, c1, c2, I1, I2, g = p
    c, s = np.cos(q[1]), np.sin(q[1])
    M = np.array([[I1 + I2 + m1 * c1**2 + m2 * (l1**2 + c2**2 + 2 * l1 * c2 * c),
                   I2 + m2 * (c2**2 + l1 * c2 * c)],
                  [I2 + m2 * (c2**2 + l1 * c2 * c), I2 + m2 * c2**2]])
    h = m2 * l1 * c2 * s
    C = np.array([-h * (2 * qd[0] * qd[1] + qd[1] ** 2), h * qd[0] ** 2])
    G = -g * np.array([(m1 * c1 + m2 * l1) * np.sin(q[0]) + m2 * c2 * np.sin(q[0] + q[1]),
                       m2 * c2 * np.sin(q[0] + q[1])])
    return M, C, G


def test_the_checker_on_a_textbook_double_pendulum():
    path = Path(robot_file("double_pendulum_simple.urdf"))
    chain = cp.load_closed_chain(path)
    model, data = chain.model, chain.data
    assert chain.loops == []
    # textbook parameters, as written in the URDF (masses, CoM offsets, inertias about x)
    p = (0.2, 0.3, 0.1, 0.05, 0.1, 0.000177083, 0.001015625, 9.81)
    rng = np.random.default_rng(4)
    states = [(rng.uniform(-3, 3, 2), rng.uniform(-5, 5, 2), rng.uniform(-1, 1, 2))
              for _ in range(200)]

    def pin_M(q, qd, tau):
        M = pin.crba(model, data, q)
        return np.triu(M) + np.triu(M, 1).T

    def pin_fd(q, qd, tau):
        return pin.aba(model, data, q, qd, tau)

    def ref_fd(q, qd, tau):
        M, C, G = pendulum_lagrange(q, qd, p)
        return np.linalg.solve(M, tau - C - G)

    quantities = {
        "M": (pin_M, lambda q, qd, tau: pendulum_lagrange(q, qd, p)[0]),
        "C·qd": (lambda q, qd, tau: pin.nonLinearEffects(model, data, q, qd)
                 - pin.computeGeneralizedGravity(model, data, q),
                 lambda q, qd, tau: pendulum_lagrange(q, qd, p)[1]),
        "G": (lambda q, qd, tau: pin.computeGeneralizedGravity(model, data, q),
              lambda q, qd, tau: pendulum_lagrange(q, qd, p)[2]),
        "forward dynamics": (pin_fd, ref_fd),
    }
    results = crossval.compare(quantities, states)
    # the inertias are given to 6 digits in the URDF; the rest is exact
    assert {r.name: r.max < 1e-12 for r in results.values()} == {k: True for k in quantities}
    # and the checker sees a wrong textbook parameter
    wrong = dict(quantities, M=(pin_M, lambda q, qd, tau: pendulum_lagrange(
        q, qd, (0.2, 0.3, 0.1, 0.05, 0.1, 0.000177083, 0.0011, 9.81))[0]))
    assert crossval.compare(wrong, states[:5])["M"].max > 1e-3
