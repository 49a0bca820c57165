"""The closed loop as a split ODE: its parts against each other, the compiled path against the
pure-Python one, and the controllers' derivatives against finite differences."""

from __future__ import annotations

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin import _compiled
from crusher_pin.machine.rotations import euler_rate_matrix, rpy_matrix
from crusher_pin.sim.closed_loop import ClosedLoop
from crusher_pin.sim.simulation import SimulationConfig, make_controller, plant_load
from crusher_pin.sim.tree import TreeDynamics as Plant

pytestmark = pytest.mark.skipif(_compiled is None, reason="the compiled twins are not built")


@pytest.fixture(scope="module")
def traj(params):
    return cp.PrecessionTrajectory(params=params)


def loops(crusher, traj, controller):
    cfg = SimulationConfig(controller=controller)
    ctrl = make_controller(cfg, crusher.params)
    ctrl_py = make_controller(SimulationConfig(controller=controller, backend="numpy"),
                              crusher.params)
    return (ClosedLoop(crusher, ctrl, traj, plant_load(cfg)),
            ClosedLoop(crusher, ctrl_py, traj, plant_load(cfg), backend="numpy"))


def states(loop, crusher, traj, n, rng):
    """n seeded states near the reference: (t, y) with errors of ~1 mm, 5 mrad, 0.05 m/s."""
    out = []
    for t in rng.uniform(0.0, 2.0, n):
        X, Xd, _ = traj(float(t))
        X = X + rng.normal(size=6) * np.array([1e-3, 1e-3, 1e-3, 5e-3, 5e-3, 5e-3])
        out.append((float(t), loop.state(crusher, X, Xd + rng.normal(size=6) * 0.05)))
    return out


@pytest.mark.parametrize("controller", ["robust", "ctc"])
def test_compiled_stages_equal_the_numpy_reference(crusher, traj, rng, controller):
    fast, ref = loops(crusher, traj, controller)
    assert fast.backend == "c" and ref.backend == "numpy"
    for t, y in states(fast, crusher, traj, 20, rng):
        h = 2.5e-3
        out = []
        for S in (fast, ref):
            fE, fI = S.start(t, y)
            r = y + 0.5 * h * fE
            yi, fi = S.implicit(t + 0.5 * h, r, 0.5 * h)
            out.append((fE, fI, yi, fi, S.explicit(t + 0.5 * h, yi), S.task_state(yi)[1]))
        for a, b in zip(*out):
            scale = max(np.abs(b).max(), 1e-12)
            assert np.abs(a - b).max() <= 1e-11 * scale


def test_a_compiled_run_equals_the_pure_python_run(crusher):
    a = cp.simulate("robust", "disturbed", 0.2, crusher=crusher)
    b = cp.simulate("robust", "disturbed", 0.2, crusher=crusher, backend="numpy")
    np.testing.assert_allclose(a.X, b.X, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.tau, b.tau, rtol=1e-9, atol=0)
    assert a.meta["steps"] == b.meta["steps"]


def test_the_implicit_stage_solves_its_equation(crusher, traj, rng):
    # y = r + c·(0, A·τ(y)) holds to Newton's tolerance, with τ the controller's force at y
    fast, _ = loops(crusher, traj, "robust")
    for t, y in states(fast, crusher, traj, 10, rng):
        fast.start(t, y)
        yi, fi = fast.implicit(t + 1e-3, y, 1e-3)
        X, Xd = fast.task_state(yi)
        tau = fast.controller(t + 1e-3, X, Xd, traj(t + 1e-3))
        np.testing.assert_allclose(yi[fast.nq:], y[fast.nq:] + 1e-3 * (fast.A @ tau),
                                   atol=1e-9 * np.abs(yi[fast.nq:]).max())


def test_response_is_the_derivative_of_the_acceleration(crusher, traj):
    # ∂a_m/∂τ from the KKT factorization equals a finite difference (the plant is affine in τ)
    plant = Plant(crusher)
    X, Xd, _ = traj(0.4)
    y = np.concatenate([crusher.configuration(X), crusher.velocity(X, Xd)[plant.mv:]])
    q, vm = y[:plant.nq], y[plant.nq:]
    v = plant.tree_velocity(q, vm, plant.pose(q)[1])
    tau = np.full(6, 392.0)
    a0 = plant.acceleration(q, v, tau).copy()
    A = plant.response()
    fd = np.column_stack([plant.acceleration(q, v, tau + 10.0 * e) - a0 for e in np.eye(6)]) / 10
    np.testing.assert_allclose(A, fd, atol=1e-8 * np.abs(A).max())


@pytest.mark.parametrize("Controller", [cp.RobustController, cp.ComputedTorqueController])
def test_force_derivative_matches_finite_differences(params, traj, rng, Controller):
    # the analytic ∂τ/∂Ẋ holds the model terms fixed; what that leaves out (Ĉ's dependence on
    # Ẋ, ~40 N·s next to the robust gain's 2e5) stays below 1 % of the derivative
    ctrl = Controller(params.scaled(mantle=0.8, legs=0.0))
    for t in rng.uniform(0, 2, 10):
        ref = traj(float(t))
        X = ref[0] + rng.normal(size=6) * 1e-4
        Xd = ref[1] + rng.normal(size=6) * 1e-3
        _, _, dXd = ctrl.linearize(t, X, Xd, ref)
        h = 1e-7
        fd = np.column_stack([(ctrl(t, X, Xd + h * e, ref) - ctrl(t, X, Xd - h * e, ref)) / (2 * h)
                              for e in np.eye(6)])
        assert np.abs(dXd - fd).max() <= 1e-2 * np.abs(fd).max()


@pytest.mark.parametrize("Controller", [cp.RobustController, cp.ComputedTorqueController])
def test_compiled_law_equals_the_python_law(params, traj, rng, Controller):
    fast = Controller(cp.LagrangeModel(params.scaled(0.8, 0.0)))
    slow = Controller(cp.LagrangeModel(params.scaled(0.8, 0.0), backend="numpy"))
    assert fast.compiled and not slow.compiled
    for t in rng.uniform(0, 2, 10):
        ref = traj(float(t))
        X, Xd = ref[0] + rng.normal(size=6) * 1e-3, ref[1] + rng.normal(size=6) * 1e-2
        for a, b in zip(fast.linearize(t, X, Xd, ref), slow.linearize(t, X, Xd, ref)):
            assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max()


def test_compiled_closure_equals_numpy(crusher, rng):
    for X in crusher.sample_poses(20, rng):
        Xd = rng.normal(size=6) * 0.1
        R = rpy_matrix(X[3:])
        w = euler_rate_matrix(X[3:]) @ Xd[3:]
        a = crusher.leg_closure(X[:3], R, Xd[:3], w, backend="c")
        b = crusher.leg_closure(X[:3], R, Xd[:3], w, backend="numpy")
        np.testing.assert_allclose(a[0], b[0], atol=1e-15)
        np.testing.assert_allclose(a[1], b[1], atol=1e-13 * np.abs(b[1]).max())
        q = crusher.configuration(X)
        q[crusher.leg_q] += rng.normal(size=(6, 3)) * 1e-6
        assert crusher.loop_drift(q, backend="c") == pytest.approx(
            crusher.loop_drift(q, backend="numpy"), rel=1e-12)
