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
from ..machine.axial import AxialMassModel
from ..machine.modes import state_space
from .config import ENCODER_SIDES
from .setup import controller_model, resolve_config

#: frequencies at which the loop's sensitivity is evaluated, per decade from LOWEST_FREQUENCY
#: [Hz] (below the machine's ~1.6 Hz divergence under held forces) up to Nyquist
POINTS_PER_DECADE, LOWEST_FREQUENCY = 400, 0.1
#: the margins a design must keep (issue 32's production rule): PM [deg] at least, Ms at most
MARGINS = (40.0, 1.6)
#: the observer-to-controller bandwidth ratios :func:`choose_bandwidth` tries (CHOSEN: 4 is
#: today's design, 2 the lowest that keeps the ESO's poles apart from the law's)
RATIOS = (2.0, 3.0, 4.0)
#: the bandwidth grid :func:`choose_bandwidth` climbs: from LOWEST_HZ [Hz], STEPS_PER_OCTAVE a
#: factor of two, then REFINE bisections of the last step (CHOSEN: the band's top to 2 %)
LOWEST_HZ, STEPS_PER_OCTAVE, REFINE = 2.0, 4, 3


@dataclass(frozen=True)
class LoopAnalysis:
    """A sampled loop's linear figures: ``spectral_radius`` (< 1: stable), ``poles`` the
    closed-loop eigenvalues z, ``ms`` the peak of σ̄(S) over the unit circle, ``phase_margins_deg``
    (6,) the legs' loop-at-a-time margins [deg] (NaN where the loop never crosses 1),
    ``crossover_hz`` (6,) where it crosses; ``rate`` [Hz], ``encoder_side``, ``omega_c``,
    ``omega_o`` [rad/s] and ``delay`` [samples] say what was analysed; ``sigma_s`` the largest
    singular value of S at each of ``frequencies_hz`` (0.1 Hz to Nyquist); ``harmonics`` the
    observer's."""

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
    frequencies_hz: np.ndarray
    sigma_s: np.ndarray
    harmonics: tuple = ()

    @property
    def stable(self) -> bool:
        """Whether every closed-loop pole lies inside the unit circle."""
        return self.spectral_radius < 1.0

    @property
    def phase_margin_deg(self) -> float:
        """The smallest of the legs' phase margins [deg] (NaN if no loop crosses 1)."""
        pm = self.phase_margins_deg
        return float(np.nanmin(pm)) if np.isfinite(pm).any() else float("nan")

    def rejection(self, f_hz: float) -> float:
        """σ̄(S) at ``f_hz`` [Hz] (log-log between grid points): how much of a force at the
        legs' input at that frequency the loop leaves (1: all of it)."""
        f = self.frequencies_hz
        if not (np.isfinite(f_hz) and f[0] <= f_hz <= f[-1]):
            raise ConfigurationError(f"frequency {f_hz!r} Hz outside the analysed "
                                     f"{f[0]:g}-{f[-1]:g} Hz")
        return float(np.exp(np.interp(np.log(f_hz), np.log(f), np.log(self.sigma_s))))

    def meets(self, margins: tuple[float, float] = MARGINS) -> bool:
        """Stable, with every leg's PM >= margins[0] [deg] and Ms <= margins[1]."""
        return bool(self.stable and self.ms <= margins[1]
                    and self.phase_margin_deg >= margins[0])

    def as_dict(self) -> dict:
        """JSON-ready figures (the poles left out)."""
        return {"spectral_radius": self.spectral_radius, "stable": self.stable, "ms": self.ms,
                "phase_margin_deg": self.phase_margin_deg
                if np.isfinite(self.phase_margins_deg).any() else None,
                "crossover_hz": self.crossover_hz.tolist(), "rate_hz": self.rate,
                "encoder_side": self.encoder_side, "omega_c": self.omega_c,
                "omega_o": self.omega_o, "delay": self.delay,
                "harmonics": list(self.harmonics)}


def _discrete(A: np.ndarray, B: np.ndarray, T: float):
    n, m = B.shape
    E = np.zeros((n + m, n + m))
    E[:n, :n], E[:n, n:] = A * T, B * T
    F = expm(E)
    return F[:n, :n], F[:n, n:]


def _with_drive(ss, crusher, drive, X, C):
    """(A, B, C) of the machine with ``drive``'s states appended (the drive's command the
    input): the drive's force acts where the machine's input did."""
    from ..drives.base import linearised
    from ..machine.modes import equilibrium

    e, tau = equilibrium(crusher, X)
    D_s, D_c, D_u, D_ud, F_s, F_ud, ns = linearised(drive, tau, e[:6])
    nx = ss.A.shape[0]
    Cu = ss.C_drive[:, :nx // 2]
    Cp, Cv = np.hstack([Cu, np.zeros_like(Cu)]), np.hstack([np.zeros_like(Cu), Cu])
    A = np.block([[ss.A + ss.B @ F_ud @ Cv, ss.B @ F_s],
                  [D_u @ Cp + D_ud @ Cv, D_s]])
    B = np.vstack([np.zeros((nx, 6)), D_c])
    return A, B, np.hstack([C, np.zeros((6, ns))])


def adrc_loop(crusher, rate: float, delay: int = 1, omega_c: float = OMEGA_C,
              omega_o: float | None = None, encoder_side: str = "leg",
              scenario: str = "disturbed", X: np.ndarray | None = None,
              model_params=None, harmonics=(), trajectory: str | None = None,
              drive=None, model_drive_mass: float = 0.0, estimator=None) -> LoopAnalysis:
    """The linearised sampled ADRC loop on ``crusher`` at pose X (default home): control
    ``rate`` [Hz], ``delay`` [samples], bandwidths ``omega_c`` and ``omega_o`` (default
    4·ω_c) [rad/s], the encoders on ``encoder_side``, the controller holding the model of
    ``scenario`` (its factors on ``model_params``, default the machine's own, rigid); the
    observer's ``harmonics`` of the gyration of ``trajectory`` (default the scenario's) in
    its disturbance model, as ``observer_harmonics`` puts them there; with a real ``drive``
    (:mod:`crusher_pin.drives`, on the elastic machine it makes: ``crusher`` built by
    :func:`crusher_pin.drives.drive_machine`) its states and force loop linearised in the
    plant, the controller's force its command; ``model_drive_mass`` [kg] a mass on each leg's
    axis in the controller's model (M̂ + Jᵀ·m·J: a drive side it knows of); ``estimator``
    ``(memory_s, phi, weights)`` the bed's factor learnt online
    (:mod:`crusher_pin.control.chain.bed_estimator`) with the regressor frozen at the bed's
    wrench ``phi`` [N, N·m] (a pose of the gyration): its estimate θ̂ a state of the loop, the
    command carrying the feedforward −Ĵ⁻ᵀ·φ·θ̂ and the observer its wrench φ·θ̂ₐ; or a
    :class:`~crusher_pin.control.chain.bed_estimator.HarmonicCompensator`: its rotating
    phasors v_h = C_h·e^{jhωt} (an LTI resonator at each h·ω, v_h ← e^{jhωT}·(v_h + g_h·y))
    states of the loop, the command carrying −Ĵ⁻ᵀ·w and the observer w, w its learnt force."""
    if encoder_side not in ENCODER_SIDES:
        raise ConfigurationError(f"encoder_side = {encoder_side!r} must be one of "
                                 f"{', '.join(ENCODER_SIDES)}")
    if isinstance(delay, bool) or not isinstance(delay, int) or delay < 0:
        raise ConfigurationError(f"delay = {delay!r} must be a whole number of samples >= 0")
    omega_o = 4.0 * omega_c if omega_o is None else float(omega_o)
    T = 1.0 / float(rate)
    X = crusher.params.home_pose if X is None else np.asarray(X, dtype=float)
    ss = state_space(crusher, X)
    A, B, C = ss.A, ss.B, ss.C_drive if encoder_side == "drive" else ss.C_leg
    if drive is not None:
        A, B, C = _with_drive(ss, crusher, drive, X, C)
    Ad, Bd = _discrete(A, B, T)
    cfg = resolve_config(scenario=scenario, **({} if trajectory is None
                                               else {"trajectory": trajectory}))
    model = controller_model(cfg, crusher.params if model_params is None else model_params)
    if model_drive_mass:  # the drive side the controller knows of (at rest: M̂ + Jᵀ·m·J)
        model = AxialMassModel(model.params, model_drive_mass)
    M, J = model.mass_matrix(X), model.jacobian(X)
    eso = ExtendedStateObserver(float(rate), omega_o, harmonics=harmonics or (),
                                omega=cfg.omega)
    Phi, Gamma, L, wf, m = eso.Phi, eso.Gamma, eso.L, eso.disturbance_weights, eso.size
    kp, kd = omega_c**2, 2.0 * omega_c
    Jinv_C = np.linalg.solve(J, C)  # δX̂ from the plant's state
    K = np.linalg.solve(J.T, M)  # δτ = −K·(k_p·x̂ + k_d·ẋ̂ + f̂)
    U = np.linalg.solve(M, J.T)  # δu = U·δτ
    nx, d = Ad.shape[0], delay
    q = d + 1  # the commands c_k … c_{k−d} in the delay line, newest first
    harmonic = getattr(estimator, "kind", None) == "repetitive"
    if harmonic:  # 12 per harmonic (six complex phasors), and the wrenches in the line
        comp = estimator
        H = len(comp.h)
        rot = np.exp(1j * comp.h * comp.omega * T)
        ahead = np.exp(1j * comp.h * comp.omega * comp.lead)
        ne = 12 * H + 6 * q
    else:
        ne = 0 if estimator is None else 1 + q  # θ̂ and the factors of the wrenches in line
    n = nx + 6 * m + 6 * q + ne
    Mi = np.linalg.inv(M)
    ffm = -np.linalg.inv(J.T)
    if estimator is not None and not harmonic:
        memory, phi, weights = estimator
        phi, weights = np.asarray(phi, float), np.asarray(weights, float)
        lam = 1.0 - T / float(memory)
        gain = (1.0 - lam) / float(weights * phi @ phi)  # 1/S at its steady value
        Mphi = np.linalg.solve(M, phi)  # the wrench's known acceleration
        ff = -np.linalg.solve(J.T, phi)  # the feedforward per unit θ̂

    def step(s, w):
        """(s_{k+1}, y): one period with the command w entering the delay line; y the command
        the controller computes at the next sample (the loop closes with w = y)."""
        x, z = s[:nx], s[nx:nx + 6 * m].reshape(m, 6)
        c = s[nx + 6 * m:nx + 6 * m + 6 * q].reshape(q, 6)
        x1 = Ad @ x + Bd @ c[-1]  # what acts over the period: the oldest command
        known = U @ c[-1]
        if harmonic:
            v = s[n - ne:n - 6 * q].reshape(2, H, 6)
            v = v[0] + 1j * v[1]
            line = s[n - 6 * q:].reshape(q, 6)
            known = known + Mi @ line[-1]  # the learnt force acting, known to the observer
        elif ne:
            theta, line = s[n - ne], s[n - ne + 1:]
            known = known + Mphi * line[-1]  # the wrench the model fed forward acts too
        zbar = Phi @ z + np.outer(Gamma, known)  # the observer knows what acted
        z1 = zbar + np.outer(L, Jinv_C @ x1 - zbar[0])
        y = -K @ (kp * z1[0] + kd * z1[1] + wf @ z1)
        out = [x1, z1.ravel(), w, c[:-1].ravel()]
        if harmonic:  # the residual's harmonics learnt, the new command's feedforward
            u = v + np.outer(comp.gains, M @ (wf @ z1))
            force = np.real(ahead @ u)
            y = y + ffm @ force
            v1 = rot[:, None] * u
            out += [v1.real.ravel(), v1.imag.ravel(), force, line[:-1].ravel()]
        elif ne:  # θ̂ from y = M̂·f̂ + φ·θ̂ₐ on φ, then the new command's feedforward
            reg = M @ (wf @ z1) + phi * line[-1]
            theta1 = theta + gain * float(weights * phi @ (reg - phi * theta))
            y = y + ff * theta1
            out += [[theta1], [theta1], line[:-1]]
        return np.concatenate(out), y

    eye, zero = np.eye(n), np.zeros(6)
    cols = [step(eye[k], zero) for k in range(n)]
    Ao = np.stack([col[0] for col in cols], axis=1)
    Co = np.stack([col[1] for col in cols], axis=1)
    Bo = np.stack([step(np.zeros(n), np.eye(6)[k])[0] for k in range(6)], axis=1)
    Do = np.stack([step(np.zeros(n), np.eye(6)[k])[1] for k in range(6)], axis=1)
    poles = np.linalg.eigvals(Ao + Bo @ np.linalg.solve(np.eye(6) - Do, Co))
    nyquist = 0.5 * float(rate)
    decades = np.log10(nyquist / LOWEST_FREQUENCY)
    f = np.logspace(np.log10(LOWEST_FREQUENCY), np.log10(nyquist),
                    int(POINTS_PER_DECADE * decades))
    sig, g = np.empty(len(f)), np.empty((len(f), 6), dtype=complex)
    for i, fi in enumerate(f):
        zf = np.exp(2j * np.pi * fi * T)
        Lz = Co @ np.linalg.solve(zf * np.eye(n) - Ao, Bo) + Do  # y = Lz·w: G = −Lz
        S = np.linalg.inv(np.eye(6) - Lz)
        sig[i] = np.linalg.svd(S, compute_uv=False)[0]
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
    return LoopAnalysis(float(np.abs(poles).max()), poles, float(sig.max()), pm, fc,
                        float(rate), encoder_side, float(omega_c), omega_o, d, f, sig,
                        eso.harmonics)


@dataclass(frozen=True)
class BandwidthChoice:
    """:func:`choose_bandwidth`'s answer: ``omega_c`` and ``omega_o`` [rad/s] (``gains`` the
    ADRC law's dict of them), ``analysis`` the loop's :class:`LoopAnalysis` there, and
    ``tried``: for each ratio ω_o/ω_c, the top ω_c [rad/s] of the grid's highest band that
    met the margins (None: none did)."""

    omega_c: float
    omega_o: float
    analysis: LoopAnalysis
    tried: dict

    @property
    def gains(self) -> dict:
        """``{"omega_c": …, "omega_o": …}`` for ``cp.simulate(..., gains=...)``."""
        return {"omega_c": self.omega_c, "omega_o": self.omega_o}


def choose_bandwidth(crusher, rate: float, delay: int = 1, encoder_side: str = "leg",
                     margins: tuple[float, float] = MARGINS, ratios=RATIOS,
                     scenario: str = "disturbed", X: np.ndarray | None = None,
                     model_params=None, reject_hz: float = 1.0, drive=None,
                     model_drive_mass: float = 0.0, harmonics=(),
                     trajectory: str | None = None) -> BandwidthChoice:
    """ADRC's bandwidths chosen from the machine's modes (docs/elasticity.md, A bandwidth from
    the modes): for each ratio ω_o/ω_c of ``ratios``, climb ω_c from LOWEST_HZ by
    STEPS_PER_OCTAVE a factor of two to half the Nyquist frequency for ω_o, and take the top
    (to REFINE bisections) of the highest band of at least two steps in which
    :func:`adrc_loop` on ``crusher`` (rigid or elastic, at pose X) meets ``margins`` (PM
    [deg] at least, Ms at most; the slowest designs do not: under gravity with its drives'
    forces held the published machine diverges at ~1.6 Hz, state_space's A); of the ratios'
    top designs, the one that rejects a force at ``reject_hz`` [Hz] best (the smallest σ̄(S)
    there, :meth:`LoopAnalysis.rejection`; default 1 Hz, the paper's gyration, at which the
    model's error and the paper's disturbance act); ``drive``, ``model_drive_mass``,
    ``harmonics`` (the observer's) and ``trajectory`` as :func:`adrc_loop` takes them.
    Raises ConfigurationError if no design of the grid meets the margins."""
    pm, ms = (float(v) for v in margins)
    if not (np.isfinite(pm) and np.isfinite(ms) and 0 < pm < 90 and ms > 1):
        raise ConfigurationError(f"margins = {margins!r} must be a phase margin in (0, 90) deg "
                                 f"and an Ms above 1")
    if not (np.isfinite(reject_hz) and reject_hz >= LOWEST_FREQUENCY):
        raise ConfigurationError(f"reject_hz = {reject_hz!r} Hz must be >= {LOWEST_FREQUENCY:g} "
                                 f"Hz (the loop is analysed from there)")
    loop = dict(crusher=crusher, rate=rate, delay=delay, encoder_side=encoder_side,
                scenario=scenario, X=X, model_params=model_params, drive=drive,
                model_drive_mass=model_drive_mass, harmonics=tuple(harmonics),
                trajectory=trajectory)
    best, tried = None, {}
    for ratio in ratios:
        ratio = float(ratio)
        if not (np.isfinite(ratio) and ratio >= 1):
            raise ConfigurationError(f"ratio omega_o/omega_c = {ratio!r} must be >= 1")
        top = _band_top(loop, ratio, (pm, ms))
        tried[ratio] = None if top is None else top.omega_c
        if top is not None and (best is None or top.rejection(reject_hz)
                                < best.rejection(reject_hz)):
            best = top
    if best is None:
        raise ConfigurationError(
            f"no ADRC bandwidth from {LOWEST_HZ:g} Hz up meets PM >= {pm:g} deg, Ms <= {ms:g} "
            f"at {rate:g} Hz with encoders on the {encoder_side} (ratios {tuple(ratios)})")
    return BandwidthChoice(best.omega_c, best.omega_o, best, tried)


def _band_top(loop: dict, ratio: float, margins) -> LoopAnalysis | None:
    """The loop at the top of the highest band of the grid (ω_o = ratio·ω_c) that meets
    ``margins`` over at least two steps; None if none does."""
    def design(fc):
        w = 2 * np.pi * fc
        a = adrc_loop(omega_c=w, omega_o=ratio * w, **loop)
        return a if a.meets(margins) else None

    top_hz = 0.25 * float(loop["rate"]) / ratio  # ω_o/2π below half the Nyquist frequency
    grid = LOWEST_HZ * 2.0 ** (np.arange(1 + int(STEPS_PER_OCTAVE * np.log2(
        top_hz / LOWEST_HZ))) / STEPS_PER_OCTAVE) if top_hz >= LOWEST_HZ else np.array([])
    got = [design(fc) for fc in grid]
    # the top of the highest band at least two steps wide (a design with room below it)
    tops = [k for k in range(1, len(grid)) if got[k] is not None and got[k - 1] is not None]
    if not tops:
        return None
    k = tops[-1]
    last, fail = got[k], (grid[k + 1] if k + 1 < len(grid) else None)
    for _ in range(REFINE if fail is not None else 0):  # bisect the band's top (in log)
        fc = np.sqrt(last.omega_c / (2 * np.pi) * fail)
        got_fc = design(fc)
        last, fail = (got_fc, fail) if got_fc is not None else (last, fc)
    return last
