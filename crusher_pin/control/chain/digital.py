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
"""

from __future__ import annotations

import numpy as np

from ...machine import kinematics
from .actuators import DelayLine, ForceActuator
from .observer import ExtendedStateObserver


class DigitalController:
    """A sampled controller on what its sensor reads (see the module docstring).

    ``law(t, X, Ẋ, ref[, f_hat]) -> τ`` [N]; ``reference(t) -> (X_d, Ẋ_d, Ẍ_d)``;
    ``rate`` [Hz]; ``sensor``; ``observer`` an :class:`ExtendedStateObserver` or None (exact
    rates: only with an ideal sensor); ``geometry`` the controller's
    :class:`~crusher_pin.machine.kinematics.LegGeometry` (for the forward kinematics of readings);
    ``delay`` [samples]; ``actuator`` a :class:`ForceActuator`; ``offsets`` [m] the encoder
    zero offsets the controller believes (subtracted from the readings; default zeros).
    """

    def __init__(self, law, reference, rate: float, sensor, observer: ExtendedStateObserver | None,
                 geometry: kinematics.LegGeometry, delay: DelayLine, actuator: ForceActuator,
                 offsets=None):
        if observer is None and sensor.kind != "ideal":
            raise ValueError("a sensor that does not read the rates needs an observer")
        self.law, self.reference, self.rate = law, reference, float(rate)
        self.sensor, self.observer, self.geometry = sensor, observer, geometry
        self.delay, self.actuator = delay, actuator
        self.offsets = np.zeros(6) if offsets is None else np.asarray(offsets, dtype=float)
        self.model = law.model
        self.takes_disturbance = bool(getattr(law, "uses_disturbance_estimate", False))
        self.samples = 0
        self.reading = np.full(6, np.nan)  # the last leg readings [m] (NaN: none, ideal sensing)
        self.estimate = np.zeros(6)  # X̂ [m, rad]
        self.rate_estimate = np.zeros(6)  # Ẋ̂
        self.disturbance = np.zeros(6)  # f̂ [m/s², rad/s²]
        self.command = np.zeros(6)  # τ_cmd of the last sample [N]
        self.applied = np.zeros(6)  # the (delayed) command acting since the last sample [N]
        self._u = np.zeros(6)  # the known acceleration of the applied command

    def reset(self, X0: np.ndarray, Xd0: np.ndarray) -> None:
        """Start at rest knowledge: the estimate is the initial state (known at power-up)."""
        self.sensor.reset()
        self.delay.reset()
        self.actuator.reset()
        if self.observer is not None:
            self.observer.reset(X0, Xd0)
        self.estimate, self.rate_estimate = np.array(X0, float), np.array(Xd0, float)
        self.disturbance = np.zeros(6)
        self._u = np.zeros(6)
        self.samples = 0

    def _known_acceleration(self, X: np.ndarray, Xd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """M̂⁻¹·(Ĵᵀ·τ − Ĉ·Ẋ − Ĝ): what the controller's model says τ does [m/s², rad/s²]."""
        M, cXd, G, J = self.model.terms(X, Xd, check=False)
        return np.linalg.solve(M, J.T @ tau - cXd - G)

    def sample(self, t: float, X: np.ndarray, Xd: np.ndarray, lengths) -> None:
        """Read the sensor at t [s], estimate, compute and issue the next command. ``lengths``
        [m] are the legs' (or a function giving them, called only by a sensor that reads
        them)."""
        if callable(lengths):  # the leg lengths only when the sensor reads them
            lengths = lengths() if self.sensor.kind != "ideal" else None
        X_meas, Xd_meas, reading = self.sensor.read(X, Xd, lengths)
        if reading is not None:
            self.reading = reading
            X_meas, _ = kinematics.forward_kinematics(self.geometry, reading - self.offsets,
                                                      self.estimate)
        if self.observer is not None:
            Xh, Xdh, fh = self.observer.update(X_meas, self._u)
            self.estimate, self.rate_estimate, self.disturbance = Xh.copy(), Xdh.copy(), fh.copy()
        else:
            self.estimate, self.rate_estimate = np.array(X_meas), np.array(Xd_meas)
        ref = self.reference(t)
        if self.takes_disturbance:
            tau = self.law(t, self.estimate, self.rate_estimate, ref, self.disturbance)
        else:
            tau = self.law(t, self.estimate, self.rate_estimate, ref)
        self.command = np.array(tau, dtype=float)
        self.applied = self.delay.push(self.command)
        self.actuator.command(t, self.applied)
        if self.observer is not None:
            self._u = self._known_acceleration(self.estimate, self.rate_estimate, self.applied)
        self.samples += 1

    def force(self, t: float) -> np.ndarray:
        """The actuator forces acting at t [N] (between this sample and the next)."""
        return self.actuator.force(t)
