"""The sampled ADRC loop linearised on a machine, rigid or elastic: its closed-loop poles,
spectral radius, input sensitivity peak and loop-at-a-time phase margins (docs/elasticity.md,
The loop on springs).

The plant is the machine linearised about its static equilibrium at a pose (drives free, the
six drive forces its input: :func:`crusher_pin.machine.modes.state_space`), held over each
control period T (the exact zero-order-hold discretisation). The controller is the digital
chain of :class:`~crusher_pin.control.chain.digital.DigitalController` with the ADRC law,
linearised term by term at the same state: the encoders read the legs' lengths (a linear scale
across the spring, ``encoder_side = "leg"``) or the drives' (``"drive"``); the pose estimate is
the readings through the controller's leg Jacobian, δX̂ = Ĵ⁻¹·δl; the current-form ESO of each
task coordinate (:class:`~crusher_pin.control.chain.observer.ExtendedStateObserver`, its own Φ,
Γ, L) is fed the known acceleration δu = M̂⁻¹·Ĵᵀ·δτ of the command that acted; the law is
δτ = −Ĵ⁻ᵀ·M̂·(k_p·δx̂ + k_d·δẋ̂ + δf̂); the delay line holds d commands. (The variation of Ĉ·Ẋ,
Ĝ and Ĵ with the estimate is left out: ~1e-4 of k_p·M̂ here.)

Broken at the command entering the delay line (as validation/adrc_report.py breaks the
scalar loop: the delay line, the plant and what the observer knows acted are on one side,
the estimator and the law on the other), the return difference gives the sensitivity
S(z) = (I + G(z))⁻¹ on the unit circle: its peak Ms = max σ̄(S), and for each leg the loop
with the other five closed, g_i = 1/S_ii − 1, whose phase margin is read at |g_i| = 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from ..control.chain.observer import ExtendedStateObserver
from ..control.laws.adrc import OMEGA_C
from ..errors import ConfigurationError
from ..machine.modes import state_space
from .config import ENCODER_SIDES
from .setup import controller_model, resolve_config

#: frequencies at which the loop's sensitivity is evaluated, per decade up to Nyquist
POINTS_PER_DECADE = 400


@dataclass(frozen=True)
class LoopAnalysis:
    """A sampled loop's linear figures: ``spectral_radius`` (< 1: stable), ``poles`` the
    closed-loop eigenvalues z, ``ms`` the peak of σ̄(S) over the unit circle, ``phase_margins_deg``
    (6,) the legs' loop-at-a-time margins [deg] (NaN where the loop never crosses 1),
    ``crossover_hz`` (6,) where it crosses; ``rate`` [Hz], ``encoder_side``, ``omega_c``,
    ``omega_o`` [rad/s] and ``delay`` [samples] say what was analysed."""

    spectral_radius: float
    poles: np.ndarray
    ms: float
    phase_margins_deg: np.ndarray
    crossover_hz: np.ndarray
    rate: float
    encoder_side: str
    omega_c: float
    omega_o: float
    delay: int

    @property
    def stable(self) -> bool:
        """Whether every closed-loop pole lies inside the unit circle."""
        return self.spectral_radius < 1.0

    def as_dict(self) -> dict:
        """JSON-ready figures (the poles left out)."""
        return {"spectral_radius": self.spectral_radius, "stable": self.stable, "ms": self.ms,
                "phase_margin_deg": float(np.nanmin(self.phase_margins_deg))
                if np.isfinite(self.phase_margins_deg).any() else None,
                "crossover_hz": self.crossover_hz.tolist(), "rate_hz": self.rate,
                "encoder_side": self.encoder_side, "omega_c": self.omega_c,
                "omega_o": self.omega_o, "delay": self.delay}


def _discrete(A: np.ndarray, B: np.ndarray, T: float):
    n, m = B.shape
    E = np.zeros((n + m, n + m))
    E[:n, :n], E[:n, n:] = A * T, B * T
    F = expm(E)
    return F[:n, :n], F[:n, n:]


def adrc_loop(crusher, rate: float, delay: int = 1, omega_c: float = OMEGA_C,
              omega_o: float | None = None, encoder_side: str = "leg",
              scenario: str = "disturbed", X: np.ndarray | None = None,
              model_params=None) -> LoopAnalysis:
    """The linearised sampled ADRC loop on ``crusher`` at pose X (default home): control
    ``rate`` [Hz], ``delay`` [samples], bandwidths ``omega_c`` and ``omega_o`` (default
    4·ω_c) [rad/s], the encoders on ``encoder_side``, the controller holding the model of
    ``scenario`` (its factors on ``model_params``, default the machine's own, rigid)."""
    if encoder_side not in ENCODER_SIDES:
        raise ConfigurationError(f"encoder_side = {encoder_side!r} must be one of "
                                 f"{', '.join(ENCODER_SIDES)}")
    if isinstance(delay, bool) or not isinstance(delay, int) or delay < 0:
        raise ConfigurationError(f"delay = {delay!r} must be a whole number of samples >= 0")
    omega_o = 4.0 * omega_c if omega_o is None else float(omega_o)
    T = 1.0 / float(rate)
    X = crusher.params.home_pose if X is None else np.asarray(X, dtype=float)
    ss = state_space(crusher, X)
    Ad, Bd = _discrete(ss.A, ss.B, T)
    C = ss.C_drive if encoder_side == "drive" else ss.C_leg
    model = controller_model(resolve_config(scenario=scenario),
                             crusher.params if model_params is None else model_params)
    M, J = model.mass_matrix(X), model.jacobian(X)
    eso = ExtendedStateObserver(float(rate), omega_o)
    Phi, Gamma, L = eso.Phi, eso.Gamma, eso.L
    kp, kd = omega_c**2, 2.0 * omega_c
    Jinv_C = np.linalg.solve(J, C)  # δX̂ from the plant's state
    K = np.linalg.solve(J.T, M)  # δτ = −K·(k_p·x̂ + k_d·ẋ̂ + f̂)
    U = np.linalg.solve(M, J.T)  # δu = U·δτ
    nx, d = Ad.shape[0], delay
    q = d + 1  # the commands c_k … c_{k−d} in the delay line, newest first
    n = nx + 18 + 6 * q

    def step(s, w):
        """(s_{k+1}, y): one period with the command w entering the delay line; y the command
        the controller computes at the next sample (the loop closes with w = y)."""
        x, z, c = s[:nx], s[nx:nx + 18].reshape(3, 6), s[nx + 18:].reshape(q, 6)
        x1 = Ad @ x + Bd @ c[-1]  # what acts over the period: the oldest command
        zbar = Phi @ z + np.outer(Gamma, U @ c[-1])  # the observer knows what acted
        z1 = zbar + np.outer(L, Jinv_C @ x1 - zbar[0])
        y = -K @ (kp * z1[0] + kd * z1[1] + z1[2])
        return np.concatenate([x1, z1.ravel(), w, c[:-1].ravel()]), y

    eye, zero = np.eye(n), np.zeros(6)
    cols = [step(eye[k], zero) for k in range(n)]
    Ao = np.stack([col[0] for col in cols], axis=1)
    Co = np.stack([col[1] for col in cols], axis=1)
    Bo = np.stack([step(np.zeros(n), np.eye(6)[k])[0] for k in range(6)], axis=1)
    Do = np.stack([step(np.zeros(n), np.eye(6)[k])[1] for k in range(6)], axis=1)
    poles = np.linalg.eigvals(Ao + Bo @ np.linalg.solve(np.eye(6) - Do, Co))
    nyquist = 0.5 * float(rate)
    f = np.logspace(0, np.log10(nyquist), int(POINTS_PER_DECADE * np.log10(nyquist)))
    ms, g = 0.0, np.empty((len(f), 6), dtype=complex)
    for i, fi in enumerate(f):
        zf = np.exp(2j * np.pi * fi * T)
        Lz = Co @ np.linalg.solve(zf * np.eye(n) - Ao, Bo) + Do  # y = Lz·w: G = −Lz
        S = np.linalg.inv(np.eye(6) - Lz)
        ms = max(ms, float(np.linalg.svd(S, compute_uv=False)[0]))
        g[i] = 1.0 / np.diag(S) - 1.0
    pm, fc = np.full(6, np.nan), np.full(6, np.nan)
    for leg in range(6):
        mag = np.abs(g[:, leg])
        cross = np.flatnonzero((mag[:-1] >= 1.0) & (mag[1:] < 1.0))
        if cross.size:
            k = cross[0]
            pm[leg] = 180.0 + np.degrees(np.angle(g[k, leg]))
            pm[leg] = (pm[leg] + 180.0) % 360.0 - 180.0
            fc[leg] = f[k]
    return LoopAnalysis(float(np.abs(poles).max()), poles, ms, pm, fc, float(rate), encoder_side,
                        float(omega_c), omega_o, d)
