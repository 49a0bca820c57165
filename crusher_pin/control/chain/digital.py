"""The digital controller: sensor -> estimator -> law -> delay line -> actuator, per sample.

At each sample instant t_k = k/f_s the simulation hands :meth:`DigitalController.sample` the
plant's outputs (pose, rate and leg lengths); the controller sees only what its sensor gives:

1. **sensor** (:mod:`~crusher_pin.control.chain.sensors`): the exact state, or encoder readings;
2. **estimator**: with encoders, the pose is the forward kinematics of the readings in the
   controller's own (nominal) geometry, warm-started from the last estimate; the rates (and,
   for ADRC, the total disturbance) come from the extended state observer
   (:mod:`~crusher_pin.control.chain.observer`), fed with the acceleration the controller's model
   predicts for the force that acted over the last period;
3. **law**: any task-space controller; one that takes the disturbance estimate
   (``uses_disturbance_estimate``, the ADRC law) gets f̂ as well;
4. **delay line**, then the **actuator** (force lag, saturation), which the plant reads
   between samples through :meth:`force`.

Optionally the controller holds a model of the material bed (``bed``: its own chamber and bed,
a generalized force on X at (t, X, Ẋ)): its wrench at the reference is fed forward,
τ += −Ĵ⁻ᵀ·ŵ(t', X_d(t'), Ẋ_d(t')), and enters the observer's known input, so the observer
estimates only what the model misses. The reference is known ahead, so the wrench is taken at
t' = t + (d + ½)/f_s, the middle of the hold in which the command will act after its d
samples of delay (:attr:`DigitalController.lead`). A soft start (``reset(..., hold=True)``)
starts the delay line and the actuators at the holding force of the controller's model at the
start state.
"""

from __future__ import annotations

import numpy as np

from ...machine import kinematics
from ..laws.base import guarded
from .actuators import DelayLine, ForceActuator
from .compiled import compiled_step
from .observer import ExtendedStateObserver

#: [Hz] CHOSEN: the corner of the low-pass through which the deflection compensation takes
#: the force — above the production gyration's 6 Hz, below the loop's ~56 Hz crossover, so it
#: follows the quasi-static deflection and adds no fast path from force to reading
COMPENSATION_BANDWIDTH = 20.0


class DigitalController:
    """A sampled controller on what its sensor reads (see the module docstring).

    ``law(t, X, Ẋ, ref[, f_hat]) -> τ`` [N]; ``reference(t) -> (X_d, Ẋ_d, Ẍ_d)``;
    ``rate`` [Hz]; ``sensor``; ``observer`` an :class:`ExtendedStateObserver` or None (exact
    rates: only with an ideal sensor); ``geometry`` the controller's
    :class:`~crusher_pin.machine.kinematics.LegGeometry` (for the forward kinematics of readings);
    ``delay`` [samples]; ``actuator`` a :class:`ForceActuator`; ``offsets`` [m] the encoder
    zero offsets the controller believes (subtracted from the readings; default zeros);
    ``bed`` the controller's bed model ``(t, X, Ẋ) -> w`` [N, N·m] (None: none);
    ``compliance`` (6,) [m/N] the compliance outside the encoders it believes (None: none),
    by which each reading is corrected for the force that acted, l₀ = l − c·τ.

    ``backend="auto"`` runs each sample in compiled code (:mod:`.compiled`, the step a
    real-time loop could call) where every part has a compiled twin; ``"python"`` runs this
    class's own code, the reference the compiled step is tested against.
    """

    def __init__(self, law, reference, rate: float, sensor, observer: ExtendedStateObserver | None,
                 geometry: kinematics.LegGeometry, delay: DelayLine, actuator: ForceActuator,
                 offsets=None, bed=None, compliance=None, backend: str = "auto",
                 faults=None, supervisor=None, estimator=None, bed_scale: float = 1.0,
                 css_loop=None):
        if observer is None and sensor.kind != "ideal":
            raise ValueError("a sensor that does not read the rates needs an observer")
        #: the injected faults (:class:`~.faults.Faults`) and the supervisor
        #: (:class:`~.supervisor.Supervisor`), or None (the compiled step has the supervisor
        #: in it; the faults act on what it is given and on what the legs make)
        self.faults, self.supervisor = faults, supervisor
        #: the CSS loop (:class:`~.css_loop.CSSLoop`) or None: it raises the reference (the
        #: supervisor's nominal is then the loop's reference)
        self.css_loop = css_loop
        if css_loop is not None and supervisor is None:
            reference = css_loop.reference
        if supervisor is not None:  # the law tracks the supervisor's reshaped reference
            reference = supervisor.reference
        #: whether the forces the legs make pass through Python (faults on them): the
        #: compiled held-force steps then do not apply
        self.python_force = faults is not None and bool(faults.of("force"))
        self.law, self.reference, self.rate = law, reference, float(rate)
        self.sensor, self.observer, self.geometry = sensor, observer, geometry
        self.delay, self.actuator = delay, actuator
        self.offsets = np.zeros(6) if offsets is None else np.asarray(offsets, dtype=float)
        self.model, self.bed = law.model, bed
        #: the bed estimator (:mod:`.bed_estimator`) or None, and the controller's bed model
        #: over the calibrated bed (its bed_feedforward): the estimate of the plant's bed is
        #: bed_scale·θ̂ (:attr:`bed_factor`)
        self.estimator, self.bed_scale = estimator, float(bed_scale)
        if estimator is not None and bed is None:
            raise ValueError("a bed estimator learns the factor on the controller's bed model: "
                             "give it one (bed)")

        #: (6,) [m/N] the compliance outside the encoders the controller believes: each reading
        #: corrected by −compliance·τ̄, τ̄ the force that acted through a first-order low-pass
        #: at COMPENSATION_BANDWIDTH (the static and quasi-static deflection only), or None
        self.compliance = None if compliance is None else np.asarray(compliance, dtype=float)
        self._smooth = 1.0 - np.exp(-2 * np.pi * COMPENSATION_BANDWIDTH / self.rate)
        self.quasi_static_force = np.zeros(6)
        #: [s] how far ahead of a sample the bed model's wrench is taken (module docstring)
        self.lead = (delay.delay + 0.5) / self.rate
        self.feedforward = np.zeros(6)  # −Ĵ⁻ᵀ·ŵ of the last sample [N]
        self._w = np.zeros(6)  # the bed model's wrench over the hold now starting [N, N·m]
        self._w_line = DelayLine(delay.delay)  # the wrenches of the commands in the delay line
        if backend not in ("auto", "python"):
            raise ValueError(f"backend = {backend!r} must be 'auto' or 'python'")
        self.backend = backend
        self.compiled = None  # the compiled step (reset makes it), or None: this Python chain
        self.takes_disturbance = bool(getattr(law, "uses_disturbance_estimate", False))
        self.samples = 0
        self._t = 0.0  # the last sample's time [s]
        self.reading = np.full(6, np.nan)  # the last leg readings [m] (NaN: none, ideal sensing)
        self.estimate = np.zeros(6)  # X̂ [m, rad]
        self.rate_estimate = np.zeros(6)  # Ẋ̂
        self.disturbance = np.zeros(6)  # f̂ [m/s², rad/s²]
        self.command = np.zeros(6)  # τ_cmd of the last sample [N]
        self.applied = np.zeros(6)  # the (delayed) command acting since the last sample [N]
        self._u = np.zeros(6)  # the known acceleration of the applied command

    def reset(self, X0: np.ndarray, Xd0: np.ndarray, hold: bool = False) -> None:
        """Start at rest knowledge: the estimate is the initial state (known at power-up).
        ``hold``: the delay line and the actuators start at the forces that hold the model
        at (X0, Ẋ0), τ₀ = Ĵ⁻ᵀ·(Ĉ·Ẋ₀ + Ĝ) [N] (else at the first command)."""
        self.sensor.reset()
        self.estimate, self.rate_estimate = np.array(X0, float), np.array(Xd0, float)
        self.disturbance = np.zeros(6)
        self._u = np.zeros(6)
        self._w = np.zeros(6)
        self._w_line.reset(np.zeros(6))  # the bed starts empty (its feed ramp)
        if self.estimator is not None:
            self.estimator.reset()
        if self.css_loop is not None:
            self.css_loop.reset()
        self.samples = 0
        tau0 = None
        if hold:
            M, cXd, G, J = self.model.terms(self.estimate, self.rate_estimate)
            tau0 = np.linalg.solve(J.T, cXd + G)
            self.applied = tau0.copy()
        self.delay.reset(tau0)
        self.actuator.reset(tau0)
        self.quasi_static_force = np.zeros(6) if tau0 is None else tau0.copy()
        if self.observer is not None:
            self.observer.reset(X0, Xd0)
            if hold:
                self._u = self._known_acceleration(self.estimate, self.rate_estimate, tau0)
        if self.compiled is not None:
            self.compiled.close()
        if self.faults is not None:
            self.faults.reset()
        if self.supervisor is not None:
            self.supervisor.reset()
        self.compiled = (compiled_step(self) if self.backend == "auto" and self.compliance is None
                         else None)  # the compiled step has no deflection compensation
        if self.compiled is not None:
            self.compiled.start(self.estimate, self.rate_estimate, hold)

    def _known_acceleration(self, X: np.ndarray, Xd: np.ndarray, tau: np.ndarray,
                            terms=None) -> np.ndarray:
        """M̂⁻¹·(Ĵᵀ·τ + ŵ − Ĉ·Ẋ − Ĝ): what the controller's model says τ (and its bed model's
        wrench ŵ at the reference, when it has one) does [m/s², rad/s²]."""
        M, cXd, G, J = self.model.terms(X, Xd, check=False) if terms is None else terms
        return np.linalg.solve(M, J.T @ tau + self._w - cXd - G)

    def sample(self, t: float, X: np.ndarray, Xd: np.ndarray, lengths) -> None:
        """Read the sensor at t [s], estimate, compute and issue the next command. ``lengths``
        [m] are the legs' (or a function giving them, called only by a sensor that reads
        them)."""
        self._t = t
        if callable(lengths):  # the leg lengths only when the sensor reads them
            lengths = lengths() if self.sensor.kind != "ideal" else None
        X_meas, Xd_meas, reading = self.sensor.read(X, Xd, lengths)
        if self.faults is not None and reading is not None:
            reading = self.faults.reading(t, reading)
        if self.compiled is not None:  # the whole sample in compiled code, the supervisor's too
            self.command = self.compiled.step(t, reading if reading is not None else X_meas)
            if reading is not None:  # as the estimator used them
                self.reading = (reading if self.supervisor is None
                                else self.compiled.readings())
            self.estimate, self.rate_estimate, self.disturbance, self.applied = (
                self.compiled.state())
            self.actuator.command(t, self.applied)
            self.samples += 1
            return
        if self.supervisor is not None and reading is not None:
            ahead = self.estimate + self.rate_estimate / self.rate  # one sample on
            legs = kinematics.leg_lengths(self.geometry, ahead)
            reading = self.supervisor.screen(t, reading, legs + self.offsets, legs)
        if reading is not None:
            self.reading = reading
            lengths = reading - self.offsets
            if self.compliance is not None:  # the springs outside the encoders: l₀ = l − c·τ̄
                self.quasi_static_force += self._smooth * (self.applied
                                                           - self.quasi_static_force)
                lengths = lengths - self.compliance * self.quasi_static_force
            X_meas, _ = kinematics.forward_kinematics(self.geometry, lengths, self.estimate)
        terms = None  # the model's terms at the estimate, once a sample
        if self.observer is not None:
            Xh, Xdh, fh = self.observer.update(X_meas, self._u)
            self.estimate, self.rate_estimate, self.disturbance = Xh.copy(), Xdh.copy(), fh.copy()
            if self.css_loop is not None:  # the CSS at the estimate: the outer loop steps
                self.css_loop.update(t, self.estimate)
            if self.supervisor is not None or self.estimator is not None:
                terms = self.model.terms(self.estimate, self.rate_estimate, check=False)
                w = terms[0] @ self.disturbance  # f̂ as a generalized force, M̂·f̂
                if self.supervisor is not None:  # and as leg forces: r = Ĵ⁻ᵀ·M̂·f̂ [N]
                    self.supervisor.check(t, np.linalg.solve(terms[3].T, w), w)
                if self.estimator is not None and self.estimator.kind == "rls":
                    # the bed's factor: y = M̂·f̂ + ŵₐ on ŵ₀(t, X̂, Ẋ̂)
                    phi = np.asarray(self.bed(t, self.estimate, self.rate_estimate), float)
                    self.estimator.update(w + self._w, phi, self.applied, t)
                elif self.estimator is not None:  # the harmonics of the residual M̂·f̂
                    self.estimator.update(w, self.applied, t)
        else:
            self.estimate, self.rate_estimate = np.array(X_meas), np.array(Xd_meas)
        ref = self.reference(t)
        f_hat = self.disturbance if self.supervisor is None else self.supervisor.disturbance(
            t, self.disturbance)
        args = (self.estimate, self.rate_estimate, ref) + (
            (f_hat,) if self.takes_disturbance else ())
        tau = guarded(self.law, self.law, t, *args)
        if self.bed is not None:  # the bed model's wrench at the reference, fed forward
            if terms is None:
                terms = self.model.terms(self.estimate, self.rate_estimate, check=False)
            ahead = t + self.lead
            X_a, Xd_a, _ = self.reference(ahead)
            w = np.asarray(self.bed(ahead, X_a, Xd_a), dtype=float)
            if self.estimator is not None and self.estimator.kind == "rls":
                w = self.estimator.theta * w  # the model's wrench times the learnt factor
            elif self.estimator is not None:  # and the learnt harmonics
                w = w + self.estimator.wrench(ahead)
            self.feedforward = -np.linalg.solve(terms[3].T, w)
            self._w = self._w_line.push(w)  # the wrench of the command that acts now
            tau = np.asarray(tau, dtype=float) + self.feedforward
        self.command = np.array(tau, dtype=float)
        self.applied = self.delay.push(self.command)
        self.actuator.command(t, self.applied)
        if self.observer is not None:
            self._u = self._known_acceleration(self.estimate, self.rate_estimate, self.applied,
                                               terms)
        self.samples += 1

    @property
    def css_state(self) -> tuple[float, float]:
        """(the CSS loop's height offset of the reference [m], the CSS it measured on the
        estimate [m]) after the last sample; (0, NaN) without the loop."""
        if self.css_loop is None:
            return 0.0, float("nan")
        if self.compiled is not None:
            return self.compiled.css_state()
        return self.css_loop.offset(self._t)[0], self.css_loop.measured

    @property
    def bed_factor(self) -> float:
        """The controller's estimate of the plant's bed over the calibrated one: its bed
        model's scale times the estimator's θ̂ (the scale alone without an estimator)."""
        if self.estimator is None or self.estimator.kind != "rls":
            return self.bed_scale
        theta = (self.estimator.theta if self.compiled is None
                 else self.compiled.bed_factor())
        return self.bed_scale * theta

    def force(self, t: float) -> np.ndarray:
        """The actuator forces acting at t [N] (between this sample and the next), as the
        legs make them (a faulty leg's, :class:`~.faults.Faults`)."""
        if self.python_force:
            return self.faults.force(t, self.actuator.force(t))
        return self.actuator.force(t)
