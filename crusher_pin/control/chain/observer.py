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

**A disturbance that turns with the gyration** (``harmonics``): the bed's load on the mantle
is periodic at the gyration frequency ω, so f = d₀ + Σ_k h_k with ḋ₀ = 0 and
ḧ_k = −(k·ω)²·h_k for each harmonic k (an internal model of the sinusoid: Pan & Wang 2016; the
generalized ESO of Miklosovic & Gao). The state is (x, ẋ, d₀, h₁, ḣ₁, …); Φ and Γ are the
exact zero-order-hold discretisation of its (A, B) (the matrix exponential of the augmented
system), and L puts every eigenvalue of (I − L·H)·Φ at β = exp(−ω_o·T) by Ackermann's
formula on (Φ, H·Φ). With no harmonics this is the constant model above, to round-off.

References: Z. Gao, "Scaling and bandwidth-parameterization based controller tuning", ACC 2003;
R. Miklosovic, A. Radke, Z. Gao, "Discrete implementation and generalization of the extended
state observer", ACC 2006; H. Pan, W. Wang, "Internal-model-based ADRC", (2016).
"""

from __future__ import annotations

import math

import numpy as np

from ...errors import ConfigurationError

#: [Hz] the sample rates an observer is designed for: beyond them its gains' T² and 1/T²
#: leave the floating-point range (the runs' own limit is the config's 1e5 Hz)
RATE_RANGE = (1e-3, 1e7)


def transition(period: float) -> tuple[np.ndarray, np.ndarray]:
    """(Φ (3, 3), Γ (3,)) of the extended double integrator held over ``period`` [s]."""
    T = float(period)
    return (np.array([[1.0, T, 0.5 * T * T], [0.0, 1.0, T], [0.0, 0.0, 1.0]]),
            np.array([0.5 * T * T, T, 0.0]))


def harmonic_model(period: float, omega: float, harmonics=()) -> tuple[np.ndarray, np.ndarray]:
    """(Φ (n, n), Γ (n,)) of x, ẋ, d₀ and (h_k, ḣ_k) per harmonic k of ``omega`` [rad/s],
    ẍ = u + d₀ + Σ h_k, held over ``period`` [s]: the exact ZOH discretisation."""
    from scipy.linalg import expm

    n = 3 + 2 * len(harmonics)
    A, B = np.zeros((n, n)), np.zeros(n)
    A[0, 1], A[1, 2], B[1] = 1.0, 1.0, 1.0
    for j, k in enumerate(harmonics):
        i = 3 + 2 * j
        A[1, i], A[i, i + 1], A[i + 1, i] = 1.0, 1.0, -(k * omega) ** 2
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n] = A * period, B * period
    E = expm(M)
    return E[:n, :n], E[:n, n]


def pole_placement(Phi: np.ndarray, beta: float) -> np.ndarray:
    """L with every eigenvalue of (I − L·H)·Φ = Φ − L·(H·Φ) at ``beta`` (H = (1, 0, …)):
    Ackermann's formula for the observer of (Φ, C = H·Φ)."""
    n = len(Phi)
    C = Phi[0]
    O = np.array([C @ np.linalg.matrix_power(Phi, k) for k in range(n)])
    p = np.eye(n)
    for _ in range(n):
        p = p @ (Phi - beta * np.eye(n))
    e = np.zeros(n)
    e[-1] = 1.0
    return p @ np.linalg.solve(O, e)


def current_gains(omega_o: float, period: float) -> np.ndarray:
    """L (3,) of the current-form ESO with its three error poles at exp(−ω_o·T)."""
    T = float(period)
    b = math.exp(-float(omega_o) * T)
    return np.array([1.0 - b**3, 1.5 * (1.0 - b) ** 2 * (1.0 + b) / T, (1.0 - b) ** 3 / T**2])


def check_harmonics(harmonics, omega: float | None, rate: float | None = None) -> tuple[int, ...]:
    """Harmonics of the gyration for the observer: distinct positive whole numbers, with a
    gyration to be harmonics of (ω ≠ 0), and, with the sample ``rate`` [Hz], each strictly
    below the Nyquist frequency: k·|ω| < π·rate. A sinusoid at or above it is sampled as
    another frequency (one below Nyquist, another harmonic's, or DC at a multiple of the
    rate), so its internal model is not observable from the samples and no gains place the
    poles (at exactly Nyquist the model's transition matrix has the double eigenvalue −1)."""
    if harmonics is None:
        return ()
    if isinstance(harmonics, (int, float)) and not isinstance(harmonics, bool):
        harmonics = [harmonics]
    items = list(harmonics) if isinstance(harmonics, (list, tuple)) else None
    if items is None or any(isinstance(k, bool) or not isinstance(k, (int, np.integer))
                            or k < 1 for k in items) or len(set(items)) != len(items):
        raise ConfigurationError(f"observer_harmonics = {harmonics!r} must list distinct whole "
                                 f"numbers >= 1 (multiples of the gyration frequency)")
    if items and not (omega is not None and math.isfinite(omega) and omega != 0.0):
        raise ConfigurationError(f"observer_harmonics = {items!r} need a gyration: omega = "
                                 f"{omega!r} rad/s has no frequency to be harmonics of")
    if items and rate is not None:
        nyquist = 0.5 * float(rate)  # [Hz]
        for k in items:
            f = k * abs(float(omega)) / (2 * math.pi)
            if not f < nyquist:
                raise ConfigurationError(
                    f"observer_harmonics = {items!r}: harmonic {k} of the gyration is at "
                    f"{f:.6g} Hz, not below the {nyquist:.6g} Hz Nyquist frequency of the "
                    f"{float(rate):g} Hz control rate (the rule: k·f_gyration < rate/2; above it "
                    f"the sinusoid aliases onto another frequency, another harmonic or DC and "
                    f"the observer cannot be designed): drop it or sample faster")
    return tuple(int(k) for k in items)


class ExtendedStateObserver:
    """A bank of ``n`` identical current-form ESOs at ``rate`` [Hz].

    ``omega_o`` [rad/s] is the observer bandwidth; ``harmonics`` (multiples of the gyration
    ``omega`` [rad/s]) add a sinusoidal part to the disturbance model (module docstring).
    :meth:`update` takes the newest measurement y_k (n,) [m or rad] and the known
    acceleration u_{k-1} (n,) that acted over the last period, and returns (x̂, ẋ̂, f̂)
    [m, m/s, m/s² or rad, rad/s, rad/s²], f̂ = d̂₀ + Σ ĥ_k.
    """

    def __init__(self, rate: float, omega_o: float, n: int = 6, harmonics=(),
                 omega: float | None = None) -> None:
        if not (math.isfinite(rate) and RATE_RANGE[0] <= rate <= RATE_RANGE[1]):
            raise ConfigurationError(f"observer rate = {rate!r} Hz must be finite and in "
                                     f"[{RATE_RANGE[0]:g}, {RATE_RANGE[1]:g}] Hz")
        if not (math.isfinite(omega_o) and omega_o > 0):
            raise ConfigurationError(f"observer bandwidth omega_o = {omega_o!r} rad/s must be "
                                     f"finite and > 0")
        self.period, self.omega_o, self.n = 1.0 / float(rate), float(omega_o), int(n)
        self.harmonics = check_harmonics(harmonics, omega, rate)
        if self.harmonics:
            self.Phi, self.Gamma = harmonic_model(self.period, float(omega), self.harmonics)
            try:
                self.L = pole_placement(self.Phi, math.exp(-self.omega_o * self.period))
            except np.linalg.LinAlgError:
                self.L = np.full(len(self.Phi), np.nan)
            if not np.isfinite(self.L).all():  # below Nyquist, yet too close to it to invert
                raise ConfigurationError(
                    f"observer_harmonics = {list(self.harmonics)} at omega = {omega:g} rad/s "
                    f"and {rate:g} Hz: the harmonics' internal model is not observable from "
                    f"the samples (a harmonic too close to the Nyquist frequency {rate / 2:g} "
                    f"Hz): drop it or sample faster")
        else:
            self.Phi, self.Gamma = transition(self.period)
            self.L = current_gains(self.omega_o, self.period)
        self.size = len(self.Phi)
        self.disturbance_weights = np.zeros(self.size)  # f̂ = d̂₀ + Σ ĥ_k: (x, ẋ, d₀, h₁, ḣ₁, h₂, ḣ₂, …)
        self.disturbance_weights[2] = 1.0
        self.disturbance_weights[3::2] = 1.0
        self.z = np.zeros((self.size, self.n))

    @property
    def error_matrix(self) -> np.ndarray:
        """(I − L·H)·Φ: one period of the estimation error's dynamics."""
        H = np.zeros(self.size)
        H[0] = 1.0
        return (np.eye(self.size) - np.outer(self.L, H)) @ self.Phi

    def reset(self, x0, xd0=None, f0=None) -> None:
        """Start from the estimate (x0, ẋ0, f0) (rates and disturbance default to 0; the
        harmonics' states to 0)."""
        self.z[:] = 0.0
        self.z[0] = x0
        self.z[1] = 0.0 if xd0 is None else xd0
        self.z[2] = 0.0 if f0 is None else f0

    def update(self, y: np.ndarray, u_prev: np.ndarray):
        """Predict with u_{k-1}, correct with y_k; (x̂, ẋ̂, f̂) views of the new estimate."""
        z = self.Phi @ self.z + np.outer(self.Gamma, u_prev)
        z += np.outer(self.L, np.asarray(y, dtype=float) - z[0])
        self.z = z
        return z[0], z[1], (z[2] if not self.harmonics else self.disturbance_weights @ z)
