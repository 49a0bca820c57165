"""Learning the bed online (docs/crushing.md, issue 47): the controller starts with the
calibrated bed's model and learns how far the bed it crushes is from it.

**The bed's factor by recursive least squares** (``bed_estimator = "rls"``). The controller's
bed model gives the wrench ŵ₀(t) [N, N·m] of its bed at the reference; the plant's bed is
θ·ŵ₀ for an unknown factor θ (the bed's coefficients scaled: the feed's hardness, the fill;
:mod:`crusher_pin.loads.profile`). The feedforward and the observer's known input take θ̂·ŵ₀,
so the extended state observer's disturbance estimate f̂ holds what that misses; as a force,
M̂·f̂ ≈ (θ − θ̂_a)·ŵ₀,a with θ̂_a, ŵ₀,a those of the command acting now. Hence the regression

    y = M̂·f̂ + θ̂_a·ŵ₀,a = θ·ŵ₀,a + (what else the observer holds),

solved for θ by least squares with exponential forgetting λ (a memory of 1/((1 − λ)·f_s)
seconds), each of the six rows weighted by W = diag(1, 1, 1, ℓ⁻², ℓ⁻², ℓ⁻²) (ℓ the machine's
length scale, so a moment counts as the force at ℓ):

    S_k = λ·S_{k−1} + φᵀWφ,   θ̂_k = Π(θ̂_{k−1} + φᵀW(y − θ̂_{k−1}·φ) / S_k),   φ = ŵ₀,a

(the scalar case of RLS, S = 1/P), Π the projection onto [lower, upper]. While a command
acting reaches the actuators' limit the estimate holds (f̂ then holds the clipping too: a
bed too strong for the legs would otherwise look stronger still); before ``start_s`` (the
soft start's end) it holds 1: the mantle is blended into the gyration and the bed fed in.

The regressor is the model's bed at the *estimated* state (X̂, Ẋ̂), not at the reference:
the plant's bed acts where the mantle is, and a bed is stiff — taken at the reference, an
over-estimate pushes the mantle into the bed, which then pushes harder, and the estimate
climbs (a 30 % step was learnt as more than twice itself).

*Boundedness and stability.* θ̂ stays in [lower, upper] by the projection, so the fed-forward
wrench is bounded. With the regressor exciting (the bed's wrench, nonzero while crushing)
the error θ̂ − θ obeys S_k·(θ̂_k − θ) = λ·S_{k−1}·(θ̂_{k−1} − θ) + φᵀW·ε (ε the observer's
other content): it decays with λ and is bounded by the forgetting-weighted mean of ε's
projection on φ. Without noise it recovers θ in one sample (tests). The estimate closes a
new, slow loop through f̂: θ̂ a first-order low-pass of f̂'s projection on φ with the memory's
time constant (0.02 s, CHOSEN: 7.5 × ADRC's 1/ω_c = 2.7 ms at the production point, 2 kHz).
:func:`crusher_pin.sim.sampled_loop.adrc_loop` (``estimator=``) linearises it with the
loop, the regressor frozen at the bed's wrench of a pose of the gyration, and computes the
margins with it: docs/crushing.md.

**A high-order harmonic compensator at the gyration** (``bed_estimator = "repetitive"``;
Bodson, Sacks & Khosla 1994, adaptive harmonic cancellation): what the bed model misses is
periodic with the gyration, whatever its shape. The compensator learns its first H harmonics
as a generalized force w(t) = Σ_h Re(C_h·e^{jhωt}) (C_h complex, six per harmonic), feeds it
forward with the bed's (at t + lead, the hold the command acts in) and into the observer's
known input, from the residual y = M̂·f̂ of each sample:

    C_h ← C_h + (2 / (N_τ·Ĝ_h))·y_k·e^{−jhωt_k},    N_τ = τ·f_s,

Ĝ_h the observer's own response to a disturbance at hω (its f̂ over the true f: computed
from its Φ, Γ, L, :func:`observer_response`). Averaged over a period the update is
C_h ← C_h + (G_h/Ĝ_h)·(D_h − C_h)/N_τ: each harmonic converges in τ (``learning_s``), and
it converges at all while the phase of G_h/Ĝ_h is within ±90° (the averaging condition: the
stability bound of the compensator's phase model) and N_τ ≫ 1. Its internal model: an
integrator on each rotating phasor, infinite gain at h·ω, h = 1 … H (tests), so a periodic
residual of those harmonics is cancelled exactly; above H nothing is learnt. H = 4 (up to
24 Hz at 356 rpm, well below the 2 kHz loop's 60 Hz crossover and the observer's 240 Hz) and
τ = 0.1 s CHOSEN: the fastest learning at which the linearised loop with the compensator in
it (:func:`crusher_pin.sim.sampled_loop.adrc_loop`, its phasors states of the loop) keeps
PM ≥ 40° and Ms ≤ 1.6 at 2 kHz (validation/unknown_bed.py, the margins). In the time domain at
2 kHz on a ±30 % walk 0.05 s holds it best, 0.04 s degrades and 0.03 s breaks down (the
learnt force moves the mantle and the stiff bed answers, a path the linearised loop leaves
out): 0.1 s keeps 2.5× from there. It holds while the legs saturate and before ``start_s``,
as the RLS.

Every parameter CHOSEN (:class:`EstimatorParameters`, with why).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ...errors import ConfigurationError

ESTIMATORS = ("rls", "repetitive")
MAX_HARMONICS = 16  # crusher_chain.h CHAIN_REP_HARMONICS


@dataclass(frozen=True)
class EstimatorParameters:
    """The bed estimator's settings (the module docstring); every value CHOSEN."""

    #: [s] the forgetting's memory: long against the loop (1/ω_c ~ 3 ms: the margins computed
    #: with it, docs/crushing.md), short against the bed's change (validation/unknown_bed.py,
    #: the choices: 50 and 20 ms on a ±30 % walk at 2 kHz)
    memory_s: float = 0.02
    #: λ per sample in (0, 1] (None: 1 − 1/(memory_s·f_s)); 1: no forgetting
    forgetting: float | None = None
    lower: float = 0.2  # the projection's bounds on θ̂: a bed 5× weaker or stronger than believed
    upper: float = 5.0
    #: the harmonic compensator's harmonics of the gyration (1 … H) and learning time [s]
    #: (the module docstring: measured where it degrades and diverges)
    harmonics: int = 4
    learning_s: float = 0.1

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if v is None and f.name == "forgetting":
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigurationError(f"bed_estimator_params {f.name} = {v!r} must be a "
                                         f"finite number")
        if isinstance(self.harmonics, bool) or not isinstance(self.harmonics, int) or not (
                1 <= self.harmonics <= MAX_HARMONICS):
            raise ConfigurationError(f"bed_estimator_params harmonics = {self.harmonics!r} must "
                                     f"be a whole number 1 ... {MAX_HARMONICS}")
        if not self.learning_s > 0:
            raise ConfigurationError(f"bed_estimator_params learning_s = {self.learning_s!r} "
                                     f"must be > 0 [s] (the compensator's gain, 2/(τ·f_s), "
                                     f"> 0)")
        if self.forgetting is not None and not 0.0 < self.forgetting <= 1.0:
            raise ConfigurationError(f"bed_estimator_params forgetting = {self.forgetting!r} "
                                     f"must lie in (0, 1] (1: no forgetting)")
        if not self.memory_s > 0:
            raise ConfigurationError(f"bed_estimator_params memory_s = {self.memory_s!r} must "
                                     f"be > 0 [s]")
        if not 0.0 < self.lower < 1.0 < self.upper:
            raise ConfigurationError(f"bed_estimator_params lower = {self.lower!r}, upper = "
                                     f"{self.upper!r} must satisfy 0 < lower < 1 < upper (the "
                                     f"believed bed, factor 1, inside)")

    @classmethod
    def given(cls, table: dict | None) -> EstimatorParameters:
        """The parameters of a config's ``bed_estimator_params`` table over the defaults."""
        if table is None:
            return cls()
        if not isinstance(table, dict):
            raise ConfigurationError(f"bed_estimator_params = {table!r:.60} must be a table")
        known = [f.name for f in fields(cls)]
        bad = [k for k in table if k not in known]
        if bad:
            raise ConfigurationError(f"bed_estimator_params: unknown {bad[0]!r} (known: "
                                     f"{', '.join(known)})")
        return cls(**table)

    def lam(self, rate: float) -> float:
        """λ per sample at ``rate`` [Hz]."""
        return self.forgetting if self.forgetting is not None else 1.0 - 1.0 / (
            self.memory_s * rate)


class BedFactorRLS:
    """θ̂, the plant's bed over the controller's model (the module docstring), at ``rate``
    [Hz]; ``length_scale`` ℓ [m] weighs the moments."""

    kind = "rls"

    def __init__(self, rate: float, params: EstimatorParameters | None = None,
                 length_scale: float = 0.28, limit: float | None = None,
                 start_s: float = 0.0) -> None:
        self.p = params or EstimatorParameters()
        self.start_s = float(start_s)  # [s] it learns from then on
        #: [N] the actuators' limit (None: none): no update while a command acting reaches it
        self.limit = limit
        self.lam = self.p.lam(rate)
        self.weights = np.array([1.0, 1.0, 1.0] + [length_scale ** -2] * 3)
        self.reset()

    def reset(self) -> None:
        """θ̂ = 1 (the believed bed), no data."""
        self.theta, self.S = 1.0, 0.0

    def update(self, y: np.ndarray, phi: np.ndarray, applied: np.ndarray | None = None,
               t: float | None = None) -> float:
        """One sample at t [s] (None: learning): ``y`` = M̂·f̂ + ŵ_a (the wrench fed forward
        with the command acting now) and the regressor ``phi`` = ŵ₀ at the estimated state
        [N, N·m], the command acting ``applied`` [N]; returns θ̂."""
        if self.limit is not None and applied is not None and np.abs(applied).max() >= self.limit:
            return self.theta
        if t is not None and t < self.start_s:
            return self.theta
        wphi = self.weights * phi
        self.S = self.lam * self.S + float(wphi @ phi)
        if self.S > 0.0:
            theta = self.theta + float(wphi @ (y - self.theta * phi)) / self.S
            self.theta = min(max(theta, self.p.lower), self.p.upper)
        return self.theta

    @property
    def compiled_parameters(self) -> np.ndarray:
        """(λ, lower, upper, the six weights, the limit or 0, the start) for the compiled step
        (crusher_chain.h)."""
        return np.concatenate([[self.lam, self.p.lower, self.p.upper], self.weights,
                               [0.0 if self.limit is None else self.limit, self.start_s]])


def observer_response(observer, rate: float, omega: float) -> complex:
    """G(ω): the observer's f̂ over a disturbance f = Re(F·e^{jωt}) on ẍ = u + f, held over
    each period (its value at the period's middle), the known input cancelling: the exact
    discrete response of the double integrator and the current-form observer (its Φ, L)."""
    T = 1.0 / float(rate)
    n = observer.size
    Ap = np.array([[1.0, T], [0.0, 1.0]])
    Bp = np.array([0.5 * T * T, T])
    IL = np.eye(n) - np.outer(observer.L, np.eye(n)[0])
    A = np.zeros((2 + n, 2 + n))
    A[:2, :2] = Ap
    A[2:, :2] = np.outer(observer.L, Ap[0])
    A[2:, 2:] = IL @ observer.Phi
    B = np.concatenate([Bp, observer.L * Bp[0]])
    C = np.concatenate([[0.0, 0.0], observer.disturbance_weights])
    z = np.exp(1j * omega * T)
    return complex(C @ np.linalg.solve(z * np.eye(2 + n) - A, B) * np.exp(0.5j * omega * T))


class HarmonicCompensator:
    """The gyration's first H harmonics of what the bed model misses, learnt online (the
    module docstring): ``omega`` [rad/s] the gyration, ``observer`` the chain's
    :class:`~crusher_pin.control.chain.observer.ExtendedStateObserver`, ``lead`` [s] how far
    ahead its wrench is fed forward."""

    kind = "repetitive"

    def __init__(self, rate: float, omega: float, observer, lead: float,
                 params: EstimatorParameters | None = None, limit: float | None = None,
                 start_s: float = 0.0) -> None:
        self.p = params or EstimatorParameters()
        self.omega, self.lead = float(omega), float(lead)
        self.limit, self.start_s = limit, float(start_s)
        h = np.arange(1, self.p.harmonics + 1)
        #: the observer's response at each harmonic, and the update's complex gains
        self.response = np.array([observer_response(observer, rate, k * omega) for k in h])
        self.gains = 2.0 / (self.p.learning_s * rate * self.response)
        self.h = h.astype(float)
        self.reset()

    def reset(self) -> None:
        """Nothing learnt."""
        self.C = np.zeros((len(self.h), 6), dtype=complex)

    def update(self, y: np.ndarray, applied: np.ndarray | None, t: float) -> None:
        """One sample at t [s]: the residual ``y`` = M̂·f̂ [N, N·m], the command acting
        ``applied`` [N] (no update while it reaches the legs' limit, nor before start_s)."""
        if self.limit is not None and applied is not None and np.abs(applied).max() >= self.limit:
            return
        if t < self.start_s:
            return
        a = self.h * self.omega * t
        rot = np.cos(a) - 1j * np.sin(a)  # e^{−jhωt}
        self.C += np.outer(self.gains * rot, np.asarray(y, dtype=float))

    def wrench(self, t: float) -> np.ndarray:
        """The learnt generalized force [N, N·m] at t [s] (to feed forward: t + lead)."""
        a = self.h * self.omega * t
        return np.real((np.cos(a) + 1j * np.sin(a)) @ self.C)

    @property
    def compiled_parameters(self) -> np.ndarray:
        """{H, ω, lead, limit or 0, start, gains (re, im) × H} for the compiled step."""
        g = np.stack([self.gains.real, self.gains.imag], axis=1).ravel()
        return np.concatenate([[len(self.h), self.omega, self.lead,
                               0.0 if self.limit is None else self.limit, self.start_s], g])

