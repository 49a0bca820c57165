"""The time-stepping schemes on small systems with known solutions: order, stiffness, control."""

from __future__ import annotations

import numpy as np
import pytest

from crusher_pin.errors import ConfigurationError, ConvergenceError
from crusher_pin.sim.integrators import INTEGRATORS, TABLEAUX, StageFailure, make_integrator


class Oscillator:
    """x'' = −k·x − d·x' split as f_E = (x', 0), f_I = (0, −k·x − d·x') with x implicit in the
    stage: the implicit solve is exact and linear. Solution known in closed form."""

    def __init__(self, k: float = 4.0, d: float = 0.4) -> None:
        self.k, self.d = k, d
        self.accepted = 0

    def _fI(self, y):
        return np.array([0.0, -self.k * y[0] - self.d * y[1]])

    def start(self, t, y):
        return np.array([y[1], 0.0]), self._fI(y)

    def explicit(self, t, y):
        return np.array([y[1], 0.0])

    def implicit(self, t, r, c):
        v = (r[1] - c * self.k * r[0]) / (1.0 + c * self.d)  # y = r + c·f_I(y), x = r_x
        y = np.array([r[0], v])
        return y, self._fI(y)

    def rhs(self, t, y):
        return np.array([y[1], -self.k * y[0] - self.d * y[1]])

    def error_norm(self, err):
        return float(np.abs(err[:1]).max())

    def accept(self, t, y):
        self.accepted += 1
        return y

    def exact(self, t):
        w = np.sqrt(self.k - self.d**2 / 4)
        a = -self.d / 2
        x = np.exp(a * t) * (np.cos(w * t) - a / w * np.sin(w * t))
        return x


class StiffTracking:
    """x'' = (m·(ẍ_d − α·ė) − K·s − ρ·s/(|s| + ε)) / m with s = ė + α·e: the robust law on one
    inertia, stiff (ρ/(ε·m) = 4e4 1/s) and strongly nonlinear. The exact solution tracks x_d."""

    m, alpha, K, rho, eps = 5.0, 50.0, 10.5, 2000.0, 0.01

    def __init__(self) -> None:
        self.w, self.a = 2 * np.pi, 0.035

    def ref(self, t):
        w, a = self.w, self.a
        return a * np.sin(w * t), a * w * np.cos(w * t), -a * w * w * np.sin(w * t)

    def force(self, t, x, v):
        xd, vd, ad = self.ref(t)
        s = (v - vd) + self.alpha * (x - xd)
        u = self.m * (ad - self.alpha * (v - vd)) - self.K * s - self.rho * s / (abs(s) + self.eps)
        du = -self.m * self.alpha - self.K - self.rho * self.eps / (abs(s) + self.eps) ** 2
        return u, du

    def start(self, t, y):
        return np.array([y[1], 0.0]), np.array([0.0, self.force(t, *y)[0] / self.m])

    def explicit(self, t, y):
        return np.array([y[1], 0.0])

    def implicit(self, t, r, c):
        v = r[1]
        for _ in range(60):
            u, du = self.force(t, r[0], v)
            res = v - r[1] - c * u / self.m
            if abs(res) < 1e-14:
                break
            step = res / (1 - c * du / self.m)
            lam = 1.0
            while abs((v - lam * step) - r[1] - c * self.force(t, r[0], v - lam * step)[0] / self.m) \
                    >= abs(res) and lam > 1e-8:
                lam /= 2
            v -= lam * step
        else:
            raise StageFailure("no convergence")
        return np.array([r[0], v]), np.array([0.0, self.force(t, r[0], v)[0] / self.m])

    def rhs(self, t, y):
        return np.array([y[1], self.force(t, *y)[0] / self.m])

    def error_norm(self, err):
        return float(abs(err[0]))

    def accept(self, t, y):
        return y


def run(name, system, y0, T, h, tol=None):
    integ = make_integrator(name, h, tol)
    y = np.array(y0, dtype=float)
    n = int(round(T / h))
    for k in range(n):
        y = integ.advance(system, k * h, y, (k + 1) * h)
    return y, integ


@pytest.mark.parametrize(("name", "order"), [("imex3", 3), ("imex2", 2), ("rk4", 4)])
def test_observed_order_on_a_smooth_problem(name, order):
    # the error of x(2) falls as h^order when the step is halved (to within 0.3 in the exponent)
    osc = Oscillator()
    errs = [abs(run(name, osc, [1.0, 0.0], 2.0, h)[0][0] - osc.exact(2.0)) for h in (0.02, 0.01)]
    observed = np.log2(errs[0] / errs[1])
    assert abs(observed - order) < 0.3, (errs, observed)


def test_imex3_resolves_a_stiff_nonlinear_law_where_rk4_cannot():
    # at h = 1 ms (h·|λ| = 40) imex3 stays within 1e-9 of its 0.1 ms solution (measured 4e-10;
    # the 0.1 ms one is within 2e-11 of 0.01 ms); RK4 at the same step blows up
    sys = StiffTracking()
    ref, _ = run("imex3", sys, [0.0, 0.0], 1.0, 1e-4)
    y, _ = run("imex3", sys, [0.0, 0.0], 1.0, 1e-3)
    assert abs(y[0] - ref[0]) < 1e-9
    with np.errstate(all="ignore"):
        bad, _ = run("rk4", sys, [0.0, 0.0], 0.05, 1e-3)
    assert not np.all(np.isfinite(bad)) or abs(bad[0] - ref[0]) > 1e-3


def test_adaptive_steps_land_on_the_interval_end_and_respect_the_maximum():
    osc = Oscillator()
    integ = make_integrator("imex3", 0.05, 1e-9)
    y = integ.advance(osc, 0.0, np.array([1.0, 0.0]), 0.37)
    assert abs(y[0] - osc.exact(0.37)) < 1e-7
    assert integ.stats.h_max <= 0.05 + 1e-15
    assert integ.stats.steps == osc.accepted > 0.37 / 0.05
    # a looser tolerance takes fewer steps
    loose = make_integrator("imex3", 0.05, 1e-5)
    loose.advance(Oscillator(), 0.0, np.array([1.0, 0.0]), 0.37)
    assert loose.stats.steps < integ.stats.steps


def test_a_failed_stage_is_retried_with_a_smaller_step():
    class Fragile(Oscillator):
        def implicit(self, t, r, c):
            if c > 0.01:
                raise StageFailure("too long")
            return super().implicit(t, r, c)

    integ = make_integrator("imex3", 0.1, 1e-6)
    y = integ.advance(Fragile(), 0.0, np.array([1.0, 0.0]), 0.2)
    assert integ.stats.rejected >= 1 and np.isfinite(y).all()


def test_tableaux_are_consistent():
    for tab in TABLEAUX.values():
        np.testing.assert_allclose(tab.AE.sum(1), tab.c, atol=1e-15)
        np.testing.assert_allclose(tab.AI.sum(1), tab.c, atol=1e-15)
        assert tab.AE[-1, -1] == 0 and tab.c[-1] == 1.0  # globally stiffly accurate
        assert abs(tab.bE_hat.sum() - 1) < 1e-15 and abs(tab.bE_hat @ tab.c - 0.5) < 1e-15 \
            or tab.order == 2


@pytest.mark.parametrize("name", sorted(TABLEAUX))
def test_implicit_parts_are_l_stable(name):
    # R(z) = 1 + z·bᵀ(I − zA)⁻¹·1: |R| <= 1 on the imaginary axis and R(z) -> 0 as z -> −∞
    A = TABLEAUX[name].AI
    b, one = A[-1], np.ones(len(A))

    def R(z):
        return 1 + z * b @ np.linalg.solve(np.eye(len(b)) - z * A, one)

    assert max(abs(R(1j * y)) for y in np.logspace(-3, 6, 400)) <= 1 + 1e-12
    assert abs(R(-1e8)) < 1e-7 and abs(R(-1e4)) < 1e-3


@pytest.mark.parametrize(("name", "tol", "match"), [
    ("euler", None, "unknown integrator 'euler' .choose from imex3, imex2, rk4"),
    ("rk4", 1e-6, "fixed step"),
])
def test_bad_integrator_settings(name, tol, match):
    with pytest.raises(ConfigurationError, match=match):
        make_integrator(name, 1e-3, tol)


def test_step_size_collapse_is_an_error():
    class Hopeless(Oscillator):
        def error_norm(self, err):
            return 1.0

    with pytest.raises(ConvergenceError, match="step size fell below"):
        make_integrator("imex3", 0.01, 1e-9).advance(Hopeless(), 0.0, np.array([1.0, 0.0]), 0.01)


def test_every_listed_scheme_is_constructible():
    for name in INTEGRATORS:
        make_integrator(name, 1e-3, None if name == "rk4" else 1e-6)
