"""Inverse and forward kinematics, Jacobian, tree assembly and the workspace errors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from crusher_pin.errors import (
    ConvergenceError,
    CrusherError,
    InvalidInputError,
    JointLimitError,
    SingularityError,
    StrokeLimitError,
)
from crusher_pin.machine import kinematics
from crusher_pin.machine import known_answers as ka


def test_home_leg_lengths_and_tilt(crusher, params):
    l = crusher.leg_lengths(params.home_pose)
    np.testing.assert_allclose(l, ka.HOME_LEG_LENGTH, atol=5e-7)
    tilt = np.degrees(np.arccos(params.home_leg_directions[:, 2]))
    np.testing.assert_allclose(tilt, ka.HOME_LEG_TILT_DEG, atol=1e-2)


def test_forward_kinematics_inverts_inverse_kinematics(crusher, poses):
    # Newton stops at 1e-13 m in leg length; cond(J) <= 50 bounds the pose error.
    worst = 0.0
    for X in poses:
        Xs = crusher.forward_kinematics(crusher.leg_lengths(X))
        worst = max(worst, np.abs(Xs - X).max())
    assert worst <= 1e-10


def test_forward_kinematics_takes_few_newton_steps(crusher, poses):
    its = [crusher.forward_kinematics(crusher.leg_lengths(X), return_iterations=True)[1]
           for X in poses[:100]]
    assert max(its) <= 8


def test_jacobian_matches_finite_differences(crusher, poses, rng):
    # central differences: truncation ~h² ≈ 1e-12, rounding ~1e-16/h ≈ 1e-10
    h = 1e-6
    for X in poses[:50]:
        J = crusher.jacobian(X)
        Jfd = np.column_stack([
            (crusher.leg_lengths(X + h * e) - crusher.leg_lengths(X - h * e)) / (2 * h)
            for e in np.eye(6)
        ])
        np.testing.assert_allclose(J, Jfd, atol=1e-8)


def test_configuration_closes_every_loop(crusher, poses):
    m, d = crusher.model, crusher.data
    rods = [m.getFrameId(f"leg{i}_rod") for i in range(1, 7)]
    mantle = m.getFrameId("mantle")
    worst = 0.0
    for X in poses[:200]:
        q = crusher.configuration(X)
        pin.framesForwardKinematics(m, d, q)
        for i, f in enumerate(rods):
            anchor = d.oMf[mantle].act(crusher.params.mantle_points[i])
            worst = max(worst, np.abs(d.oMf[f].translation - anchor).max())
        np.testing.assert_allclose(d.oMf[mantle].translation, X[:3], atol=1e-15)
    assert worst <= 1e-12


def test_velocity_satisfies_the_constraints(crusher, poses, rng):
    worst = 0.0
    for X in poses[:200]:
        Xd = rng.normal(size=6) * np.array([0.05, 0.05, 0.05, 0.5, 0.5, 0.5])
        q, v = crusher.configuration(X), crusher.velocity(X, Xd)
        _, vel, _ = crusher.chain.constraint_errors(q, v)
        worst = max(worst, np.abs(vel).max())
        # actuator joint rates are the leg-length rates
        np.testing.assert_allclose(v[crusher.actuator_v], crusher.jacobian(X) @ Xd, atol=1e-15)
        Xr, Xdr = crusher.task_state(q, v)
        np.testing.assert_allclose(Xr, X, atol=1e-14)
        np.testing.assert_allclose(Xdr, Xd, atol=1e-13)
    assert worst <= 1e-12


def test_condition_number_at_home_is_small(crusher, params):
    assert 1.0 <= crusher.condition_number(params.home_pose) < 3.0


def test_stroke_error_names_leg_value_and_limit(crusher, params):
    X = params.home_pose + np.array([0, 0, 0.08, 0, 0, 0])
    with pytest.raises(StrokeLimitError, match=r"leg 1 length 0.4\d+ m outside stroke "
                                               r"\[0.305, 0.405\] m"):
        crusher.configuration(X)
    l = np.full(6, ka.HOME_LEG_LENGTH)
    l[2] = 0.412
    with pytest.raises(StrokeLimitError, match=r"leg 3 length 0.412 m outside stroke"):
        crusher.forward_kinematics(l)


def test_hinge_cone_limit(crusher, params):
    # within the CHOSEN stroke the cone limit is never reached: widen the stroke to test it
    geom = dataclasses.replace(crusher.geometry, stroke_min=0.1, stroke_max=1.0)
    X = params.home_pose + np.array([0.2, 0.0, 0.0, 0, 0, 0])
    with pytest.raises(JointLimitError, match=r"leg \d hinge tilt 3\d.\d+ deg from its home "
                                              r"direction exceeds the cone limit 30 deg"):
        kinematics.check_workspace(geom, X)


def test_singularity_is_detected(crusher, params):
    # spinning the mantle by ~90 deg about its axis lines the legs up with the hinge circle
    geom = dataclasses.replace(crusher.geometry, stroke_min=0.1, stroke_max=1.0, cone_limit=3.0)
    X = params.home_pose + np.array([0, 0, 0, 0, 0, np.radians(89)])
    with pytest.raises(SingularityError, match="condition number 15\\d.* exceeds the limit 50"):
        kinematics.check_workspace(geom, X)
    assert not kinematics.in_workspace(geom, X)


def test_workspace_stays_well_conditioned(crusher, poses):
    assert max(crusher.condition_number(X) for X in poses) < 5.0


@pytest.mark.parametrize("bad", [np.full(6, np.nan), np.ones(5), [[1.0] * 6], "home"])
def test_bad_inputs_raise_value_errors(crusher, bad):
    with pytest.raises(InvalidInputError) as info:
        crusher.leg_lengths(bad)
    assert isinstance(info.value, ValueError) and isinstance(info.value, CrusherError)


def test_forward_kinematics_reports_failure(crusher, params):
    X_far = params.home_pose + np.array([0, 0, 0, 0, 0, 3.0])
    with pytest.raises(CrusherError):
        crusher.forward_kinematics(np.full(6, 0.33), X_guess=X_far)
    with pytest.raises(InvalidInputError, match="l must be finite"):
        crusher.forward_kinematics([0.35, 0.35, np.inf, 0.35, 0.35, 0.35])
    assert issubclass(ConvergenceError, CrusherError)
