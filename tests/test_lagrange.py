"""The Lagrange model: known answers, structure (symmetry, skew-symmetry), batches, errors."""

from __future__ import annotations

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin.errors import CrusherError, InvalidInputError
from crusher_pin.machine import known_answers as ka
from crusher_pin.reports import crossval
from crusher_pin.reports.paper import SKEW_TOLERANCE


@pytest.fixture(scope="module")
def lm(params):
    return cp.LagrangeModel(params)


def test_home_mass_matrix_and_static_forces(lm, params):
    X0 = params.home_pose
    err = np.abs(np.diag(lm.mass_matrix(X0)) - ka.HOME_MASS_DIAGONAL)
    assert np.all(err <= ka.HOME_MASS_DIAGONAL_DIGITS), err
    tau = lm.inverse_dynamics(X0, np.zeros(6), np.zeros(6))
    np.testing.assert_allclose(tau, ka.HOME_STATIC_FORCE, atol=5e-3)
    mantle_only = cp.LagrangeModel(params.scaled(legs=0.0))
    np.testing.assert_allclose(mantle_only.inverse_dynamics(X0, np.zeros(6), np.zeros(6)),
                               ka.HOME_STATIC_FORCE_MANTLE_ONLY, atol=5e-3)


def test_mass_matrix_is_symmetric_positive_definite(lm, poses):
    M = lm.mass_matrix(poses)
    np.testing.assert_allclose(M, np.swapaxes(M, -1, -2), rtol=0, atol=1e-13)
    assert np.linalg.eigvalsh(M).min() > 0


def test_mdot_minus_2c_is_skew(lm, poses, rng):
    # Ṁ from extrapolated central differences along Ẋ (crossval.SKEW_STEP): rounding-limited,
    # ~1e-10 measured; the report's tolerance SKEW_TOLERANCE
    worst = max(crossval.skew_residual(lm, X, rng.normal(size=6)) for X in poses[:50])
    assert worst <= SKEW_TOLERANCE


def test_coriolis_matrix_reproduces_the_coriolis_vector(lm, poses, rng):
    Xd = rng.normal(size=(50, 6))
    C = lm.coriolis_matrix(poses[:50], Xd)
    np.testing.assert_allclose((C @ Xd[..., None])[..., 0], lm.coriolis(poses[:50], Xd),
                               rtol=0, atol=1e-12)
    w = rng.normal(size=(50, 6))
    np.testing.assert_allclose(lm.coriolis_product(poses[:50], Xd, w),
                               (C @ w[..., None])[..., 0], rtol=0, atol=1e-12)


def test_christoffel_c_is_symmetric_in_its_velocity_arguments(lm, poses, rng):
    u, w = rng.normal(size=6), rng.normal(size=6)
    X = poses[0]
    np.testing.assert_allclose(lm.coriolis_matrix(X, u) @ w, lm.coriolis_matrix(X, w) @ u,
                               atol=1e-12)


def test_gravity_is_the_gradient_of_the_potential(lm, poses):
    h = 1e-6
    for X in poses[:20]:
        grad = [(lm.energy(X + h * e, np.zeros(6))[1] - lm.energy(X - h * e, np.zeros(6))[1])
                / (2 * h) for e in np.eye(6)]
        np.testing.assert_allclose(lm.gravity(X), grad, rtol=1e-7, atol=1e-7)


def test_batch_equals_one_at_a_time(lm, poses, rng):
    Xd, tau = rng.normal(size=(20, 6)), rng.uniform(100, 700, (20, 6))
    batch = lm.forward_dynamics(poses[:20], Xd, tau)
    single = np.array([lm.forward_dynamics(X, v, t) for X, v, t in zip(poses[:20], Xd, tau)])
    np.testing.assert_allclose(batch, single, rtol=1e-13, atol=1e-12)


def test_inverse_inverts_forward_with_disturbance(lm, poses, rng):
    X, Xd, Xdd = poses[3], rng.normal(size=6), rng.normal(size=6)
    d = np.array([10.0, 15.0, 10.0, 15.0, 10.0, 10.0])
    tau = lm.inverse_dynamics(X, Xd, Xdd, disturbance=d)
    np.testing.assert_allclose(lm.forward_dynamics(X, Xd, tau, disturbance=d), Xdd, atol=1e-11)


def test_lagrange_module_does_not_use_pinocchio():
    import crusher_pin.machine.lagrange as mod

    source = open(mod.__file__).read()
    assert "pinocchio" not in source.replace("No Pinocchio", "").replace(
        "independently of Pinocchio", "").replace("without Pinocchio", "")


def test_bad_state_shape(lm):
    with pytest.raises(InvalidInputError, match="shape"):
        lm.mass_matrix(np.zeros(5))


@pytest.mark.skipif(cp.LagrangeModel(cp.default_parameters()).backend != "c",
                    reason="the compiled Lagrange model was not built (no C compiler)")
def test_compiled_twin_matches_numpy(params, rng):
    # same algorithm in C and NumPy: they differ only by rounding (~1e-16 relative)
    fast, ref = cp.LagrangeModel(params), cp.LagrangeModel(params, backend="numpy")
    wrong = params.scaled(mantle=0.8, legs=0.0)
    X = cp.load(with_visuals=False).sample_poses(300, rng)
    Xd, w = rng.normal(size=(300, 6)), rng.normal(size=(300, 6))
    for a, b in ((fast, ref), (cp.LagrangeModel(wrong), cp.LagrangeModel(wrong, backend="numpy"))):
        for got, want in zip(a.terms(X, Xd, w), b.terms(X, Xd, w)):
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-13 * np.abs(want).max())
        for got, want in zip(a.terms(X[0], Xd[0]), b.terms(X[0], Xd[0])):
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-13 * np.abs(want).max())


def test_backend_choice(params):
    assert cp.LagrangeModel(params, backend="numpy").backend == "numpy"
    with pytest.raises(cp.CrusherError, match="backend 'fortran'"):
        cp.LagrangeModel(params, backend="fortran")


@pytest.mark.parametrize(("call", "match"), [
    (lambda lm, X0: lm.mass_matrix([np.nan] * 6), r"X must be finite, got \[nan"),
    (lambda lm, X0: lm.gravity(X0 + [0, 0, 0.7, 0, 0, 0]), "leg 1 length .* outside stroke"),
    (lambda lm, X0: lm.jacobian(X0[:5]), r"X must have shape \(..., 6\), got \(5,\)"),
    (lambda lm, X0: lm.forward_dynamics(X0, np.zeros(6), [1.0, np.inf, 0, 0, 0, 0]),
     "tau must be finite"),
    (lambda lm, X0: lm.inverse_dynamics(X0, np.zeros(5), np.zeros(6)), "Xd must have shape"),
    (lambda lm, X0: lm.coriolis_matrix(np.stack([X0, X0 + [0, 0, 0, 0.9, 0, 0]]), np.zeros(6)),
     "hinge tilt|outside stroke|singularity"),
])
def test_lagrange_model_checks_its_inputs_like_the_crusher(params, call, match):
    # the same refusals as Crusher: non-finite values, wrong shapes, poses outside the workspace
    lm = cp.LagrangeModel(params)
    with pytest.raises(CrusherError, match=match):
        call(lm, params.home_pose)
