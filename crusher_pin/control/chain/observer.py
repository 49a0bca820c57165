"""The discrete linear extended state observer (ESO) of ADRC, one per task coordinate.

Each coordinate is modelled as ẍ = u + f: u the acceleration the controller's model
explains (known), f the *total disturbance* (everything else: model error, external loads,
friction, actuator lag), extended as a state with ḟ ≈ 0. With z = (x, ẋ, f) and a
zero-order-held u over the sample period T the exact discretisation is

    z_{k+1} = Φ·z_k + Γ·u_k,   Φ = [[1, T, T²/2], [0, 1, T], [0, 0, 1]],   Γ = (T²/2, T, 0).

The observer is the *current* estimator of Miklosovic, Radke & Gao (2006): predict with the
last applied input, then correct with the newest measurement y_k of x,

    z̄_k = Φ·ẑ_{k-1} + Γ·u_{k-1},   ẑ_k = z̄_k + L·(y_k − z̄_{k,1}),

so the estimation error obeys e_k = (I − L·H)·Φ·e_{k-1} (H = (1, 0, 0)). Gao's bandwidth
parameterisation places the continuous observer's poles at −ω_o (triple); discretised, the
three eigenvalues of (I − L·H)·Φ are put at β = exp(−ω_o·T), which gives the closed form

    L = (1 − β³,  3(1 − β)²(1 + β)/(2T),  (1 − β)³/T²)      (docs/adrc.md derives it).

References: Z. Gao, "Scaling and bandwidth-parameterization based controller tuning", ACC 2003;
R. Miklosovic, A. Radke, Z. Gao, "Discrete implementation and generalization of the extended
state observer", ACC 2006.
"""

from __future__ import annotations

import math

import numpy as np

from ...errors import ConfigurationError


def transition(period: float) -> tuple[np.ndarray, np.ndarray]:
    """(Φ (3, 3), Γ (3,)) of the extended double integrator held over ``period`` [s]."""
    T = float(period)
    return (np.array([[1.0, T, 0.5 * T * T], [0.0, 1.0, T], [0.0, 0.0, 1.0]]),
            np.array([0.5 * T * T, T, 0.0]))


def current_gains(omega_o: float, period: float) -> np.ndarray:
    """L (3,) of the current-form ESO with its three error poles at exp(−ω_o·T)."""
    T = float(period)
    b = math.exp(-float(omega_o) * T)
    return np.array([1.0 - b**3, 1.5 * (1.0 - b) ** 2 * (1.0 + b) / T, (1.0 - b) ** 3 / T**2])


class ExtendedStateObserver:
    """A bank of ``n`` identical third-order current-form ESOs at ``rate`` [Hz].

    ``omega_o`` [rad/s] is the observer bandwidth. :meth:`update` takes the newest
    measurement y_k (n,) [m or rad] and the known acceleration u_{k-1} (n,) that acted over
    the last period, and returns (x̂, ẋ̂, f̂) [m, m/s, m/s² or rad, rad/s, rad/s²].
    """

    def __init__(self, rate: float, omega_o: float, n: int = 6) -> None:
        if not (math.isfinite(rate) and rate > 0):
            raise ConfigurationError(f"observer rate = {rate!r} Hz must be finite and > 0")
        if not (math.isfinite(omega_o) and omega_o > 0):
            raise ConfigurationError(f"observer bandwidth omega_o = {omega_o!r} rad/s must be "
                                     f"finite and > 0")
        self.period, self.omega_o, self.n = 1.0 / float(rate), float(omega_o), int(n)
        self.Phi, self.Gamma = transition(self.period)
        self.L = current_gains(self.omega_o, self.period)
        self.z = np.zeros((3, self.n))

    @property
    def error_matrix(self) -> np.ndarray:
        """(I − L·H)·Φ (3, 3): one period of the estimation error's dynamics."""
        H = np.array([[1.0, 0.0, 0.0]])
        return (np.eye(3) - np.outer(self.L, H)) @ self.Phi

    def reset(self, x0, xd0=None, f0=None) -> None:
        """Start from the estimate (x0, ẋ0, f0) (rates and disturbance default to 0)."""
        self.z[0] = x0
        self.z[1] = 0.0 if xd0 is None else xd0
        self.z[2] = 0.0 if f0 is None else f0

    def update(self, y: np.ndarray, u_prev: np.ndarray):
        """Predict with u_{k-1}, correct with y_k; (x̂, ẋ̂, f̂) views of the new estimate."""
        z = self.Phi @ self.z + np.outer(self.Gamma, u_prev)
        z += np.outer(self.L, np.asarray(y, dtype=float) - z[0])
        self.z = z
        return z[0], z[1], z[2]
