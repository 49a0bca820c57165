"""The precession trajectory: closed-form derivatives, geometry, workspace errors."""

from __future__ import annotations

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin.errors import ConfigurationError, WorkspaceError
from crusher_pin.machine.rotations import rpy_matrix


@pytest.fixture(scope="module")
def traj():
    return cp.PrecessionTrajectory()


def test_derivatives_match_finite_differences(traj):
    # central differences with h = 1e-5: truncation ~h²·|X'''| ~ 1e-9, rounding ~1e-11
    t = np.linspace(0.0, 2.0, 41)
    h = 1e-5
    X, Xd, Xdd = traj(t)
    np.testing.assert_allclose((traj(t + h)[0] - traj(t - h)[0]) / (2 * h), Xd, atol=1e-8)
    np.testing.assert_allclose((traj(t + h)[1] - traj(t - h)[1]) / (2 * h), Xdd, atol=1e-7)


def test_scalar_and_array_calls_agree(traj):
    t = np.array([0.0, 0.37, 1.9])
    batch = traj(t)
    for k, tk in enumerate(t):
        for a, b in zip(traj(tk), batch):
            np.testing.assert_allclose(a, b[k], atol=1e-15)
    assert traj(0.5)[0].shape == (6,) and batch[0].shape == (3, 6)


def test_it_is_a_precession_about_the_suspension_point(traj, params):
    t = np.linspace(0, 1, 13)
    X = traj(t)[0]
    R = rpy_matrix(X[:, 3:])
    axis = R[:, :, 2]
    # the mantle axis keeps the eccentric angle to the vertical ...
    np.testing.assert_allclose(np.degrees(np.arccos(axis[:, 2])), 2.0, atol=1e-12)
    # ... and passes through P = (0, 0, h + d) at distance d from O1
    P = X[:, :3] + 0.4 * axis
    np.testing.assert_allclose(P, np.tile([0, 0, params.home_height + 0.4], (13, 1)), atol=1e-15)
    # SPEC §6 closed form
    wt = 2 * np.pi * t
    s = 0.4 * np.sin(np.radians(2.0))
    np.testing.assert_allclose(X[:, 0], -s * np.sin(wt), atol=1e-15)
    np.testing.assert_allclose(X[:, 1], s * np.cos(wt), atol=1e-15)


def test_no_net_spin(traj):
    # R(t) = Rz(ωt)·Rx(θ)·Rz(−ωt): the mantle comes back to its orientation every
    # period and its twist angle stays within 1 − cos θ (no spin about its axis)
    X = traj(np.linspace(0, traj.period, 721))[0]
    np.testing.assert_allclose(rpy_matrix(X[-1, 3:]), rpy_matrix(X[0, 3:]), atol=1e-14)
    assert np.abs(X[:, 5]).max() <= 1 - np.cos(traj.theta)


def test_unreachable_motion_raises():
    with pytest.raises(WorkspaceError, match=r"leaves the workspace at t = .* outside stroke"):
        cp.PrecessionTrajectory(theta=np.radians(15))
    with pytest.raises(ConfigurationError, match="d = -1"):
        cp.PrecessionTrajectory(d=-1)
    with pytest.raises(ConfigurationError, match="theta = nan"):
        cp.PrecessionTrajectory(theta=float("nan"))


def test_the_compiled_scalar_closed_form_is_the_python_one(traj):
    # __call__ of a float uses crusher_pin/_ext/stage.c when built; _at is the reference
    for t in (0.0, 0.123, 0.77, 3.4):
        for a, b in zip(traj(t), traj._at(t)):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-15)
