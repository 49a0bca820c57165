"""Tests that pin the physics to values written from the paper and the parameter file, not
only to a second copy of the same code: the paper's disturbance, the bed's pressure law,
each law's derivatives against finite differences with unequal gains, the scalar and array
paths of the functions that have both, and the error estimate's and step controller's
orders on a known problem."""

from __future__ import annotations

import math

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin.control.laws import ComputedTorqueController, RobustController
from crusher_pin.errors import ConvergenceError
from crusher_pin.machine.lagrange import LagrangeModel
from crusher_pin.sim.config import PAPER_MATERIAL_SCALE
from crusher_pin.sim.integrators import make_integrator
from tests.test_integrators import Oscillator

OMEGA = 2 * math.pi  # [rad/s] the gyration of the paper's runs (1 Hz), the disturbance's ω


@pytest.mark.parametrize("t", [0.0, 0.1, 0.37, 1.25])
def test_the_papers_disturbance_at_given_times(t):
    # d(t) = (10 sin ωt, 15 cos ωt, 10 sin ωt, 15 cos ωt, 10 sin ωt, 10 sin ωt) [N, N·m]
    cfg = cp.SimulationConfig(scenario="disturbed")
    s, c = math.sin(OMEGA * t), math.cos(OMEGA * t)
    expected = [10 * s, 15 * c, 10 * s, 15 * c, 10 * s, 10 * s]
    np.testing.assert_allclose(cfg.disturbance(float(t)), expected, rtol=0, atol=1e-12)
    # the array path gives the same
    np.testing.assert_allclose(cfg.disturbance(np.array([t, t]))[1], expected, rtol=0,
                               atol=1e-12)
    assert not np.any(cp.SimulationConfig(scenario="nominal").disturbance(float(t)))


def test_the_bed_pressure_at_given_compression_ratios(params):
    # the parameter file's (calibrated) bed: P(s) = k1·s + k2·s², k1 = 2840 kPa, k2 = 5680 kPa
    bed = params.bed
    assert (bed.k1, bed.k2) == (2840e3, 5680e3)
    for s, p in [(0.0, 0.0), (0.1, 284e3 + 56.8e3), (0.25, 710e3 + 355e3), (1.0, 8520e3)]:
        assert bed.pressure(np.array(s)) == pytest.approx(p, rel=1e-14)
    # the paper-speed runs' weak bed is 1/71 of it: the former 40 / 80 kPa
    assert bed.k1 * PAPER_MATERIAL_SCALE == pytest.approx(40e3, rel=1e-14)
    assert bed.closing_speed == pytest.approx(0.010)


@pytest.fixture(scope="module")
def models(params):
    return {b: LagrangeModel(params, backend=b) for b in ("numpy", "auto")}


def _finite_differences(law, t, X, Xd, ref, h=1e-7):
    dX, dXd = np.zeros((6, 6)), np.zeros((6, 6))
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        dX[:, j] = (law(t, X + e, Xd, ref) - law(t, X - e, Xd, ref)) / (2 * h)
        dXd[:, j] = (law(t, X, Xd + e, ref) - law(t, X, Xd - e, ref)) / (2 * h)
    return dX, dXd


@pytest.mark.parametrize("backend", ["numpy", "auto"])
@pytest.mark.parametrize("make", [
    lambda m: ComputedTorqueController(m, Kp=[400, 380, 360, 340, 320, 300],
                                       Kd=[30, 35, 40, 45, 50, 55]),
    lambda m: RobustController(m),
], ids=["ctc-unequal-gains", "robust"])
def test_each_laws_derivatives_match_finite_differences(models, params, backend, make):
    # ∂τ/∂Ẋ with Kd ≠ Kp (a C twin computing it with Kp would pass every test at Kp = Kd)
    law = make(models[backend])
    traj = cp.PrecessionTrajectory(params=params)
    ref = traj(0.3)
    X = ref[0] + np.array([2e-4, -1e-4, 3e-4, 1e-4, -2e-4, 1e-4])
    Xd = ref[1] + np.array([1e-3, 2e-3, -1e-3, 2e-3, 1e-3, -3e-3])
    _, dX, dXd = law.linearize(0.3, X, Xd, ref)
    # the model terms are held in the derivatives (documented): finite differences of the
    # law with its terms frozen, on the compiled and the NumPy law alike
    fX, fXd = _finite_differences(lambda t, a, b, r: _held_terms(law, t, a, b, r, (X, Xd)),
                                  0.3, X, Xd, ref)
    np.testing.assert_allclose(dXd, fXd, rtol=1e-5, atol=1e-6 * np.abs(fXd).max())
    np.testing.assert_allclose(dX, fX, rtol=1e-5, atol=1e-6 * np.abs(fX).max())


def _held_terms(law, t, X, Xd, ref, base):
    """The law's τ with its model terms (M̂, Ĉ·w, Ĝ, J) frozen at the state ``base`` = (X,
    Ẋ): what its derivatives differentiate (the feedback terms only, as documented)."""
    model = law.model
    saved = model.terms
    frozen_terms = saved(*base, check=False)

    def frozen(X_, Xd_, w=None, check=False):
        return frozen_terms

    model.terms = frozen
    try:
        F, J = law.task_force(t, X, Xd, ref)
    finally:
        model.terms = saved
    return np.linalg.solve(J.T, F)


def test_the_trajectory_scalar_and_array_paths_agree(params):
    traj = cp.PrecessionTrajectory(params=params)
    ts = np.array([0.0, 0.1, 0.45, 0.9, 1.7])
    arr = traj(ts)
    for k, t in enumerate(ts):
        for a, b in zip(traj._at(float(t)), arr):
            np.testing.assert_allclose(a, b[k], rtol=0, atol=1e-14)


def test_the_embedded_estimate_and_the_scheme_have_their_orders():
    # one imex3 step on the oscillator: the true local error scales as h⁴ (third order) and
    # the embedded estimate as h³ (the second-order companion's error)
    osc = Oscillator()
    y0 = np.array([1.0, 0.0])
    integ = make_integrator("imex3", 1.0, None)
    errs, ests = [], []
    for h in (0.02, 0.01):
        y, est = integ.step(osc, 0.0, y0, h)
        errs.append(abs(y[0] - osc.exact(h)))
        ests.append(osc.error_norm(est))
    assert math.log2(errs[0] / errs[1]) == pytest.approx(4.0, abs=0.3)
    assert math.log2(ests[0] / ests[1]) == pytest.approx(3.0, abs=0.3)


def test_the_step_controller_follows_the_elementary_rule():
    # after an accepted step h_new = h·min(2, 0.9·(tol/err)^(1/3)): a tolerance 8× looser
    # than the error gives 1.8×, 20× looser the cap 2×, an equal one 0.9×
    class Known(Oscillator):
        err = 1e-6

        def error_norm(self, err):
            return self.err

    for err, tol, factor in [(1e-6, 8e-6, 1.8), (1e-6, 20e-6, 2.0), (1e-6, 1e-6, 0.9)]:
        sys = Known()
        sys.err = err
        integ = make_integrator("imex3", 1.0, tol)
        integ.h = 0.01
        integ.advance(sys, 0.0, np.array([1.0, 0.0]), 0.01)
        assert integ.h == pytest.approx(0.01 * factor, rel=1e-12)
    # a rejected one shrinks by max(0.2, min(0.5, 0.9·(tol/err)^(1/3)))
    sys = Known()
    sys.err = 8e-6
    integ = make_integrator("imex3", 1.0, 1e-6)
    integ.h = 0.01
    with pytest.raises(ConvergenceError, match="fell below 1e-12 s"):
        integ.advance(sys, 0.0, np.array([1.0, 0.0]), 0.01)  # never accepted: shrinks away
    # 0.9·(1/8)^(1/3) = 0.45 a rejection: from 0.01 s below 1e-12 s in 29 of them
    assert integ.stats.rejected == math.ceil(math.log(1e-12 / 0.01) / math.log(0.45))
