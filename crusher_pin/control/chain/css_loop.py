"""The closed-side setting as a controlled output (docs/crushing.md, issue 47): an outer loop,
slower than the pose loop, that holds the CSS at an operator's setpoint by moving the
gyration's height, rather than running the nominal trajectory.

The CSS of this machine's chamber is the discharge ring's smallest gap; under the precession
it is constant around the gyration and linear in the mantle's height z,
CSS(X + δz·e_z) = CSS(X) + k_z·δz, k_z = ∂CSS/∂z (−0.29 at the production point: the cones'
slope). The loop shifts the reference by δz = δz_ff + δz_i:

- the feedforward δz_ff(t) = (s(t) − CSS₀)/k_z, s the setpoint, CSS₀ the nominal
  trajectory's (its rate ṡ/k_z in the reference's rate), so a setpoint change is a planned
  motion, not an error;
- an integrator on what the controller measures, δż_i = ω_css·(s(t) − CSS(X̂))/k_z, X̂ its
  pose estimate: it removes what the pose loop leaves in the CSS direction (a steady error
  under the bed).

``ω_css`` = 2π·``bandwidth_hz`` (0.5 Hz, CHOSEN: 120× below the 2 kHz pose loop's 60 Hz, so
the pose loop sees a slowly moving reference and keeps its margins; the integrator alone is
a first-order loop on the CSS, unconditionally stable for ω_css·T < 2). It acts from
``start_s`` on (the soft start's end); before, δz = δz_ff(start_s)·½(1 − cos(π·t/start_s)),
blended in with the soft start as the gyration is.

The setpoint ``css_setpoint`` is a number [m] or (t [s], css [m]) points, piecewise linear
(a product change: a ramp between two points): :func:`crusher_pin.loads.profile.check_setpoint`.
"""

from __future__ import annotations

import math

import numpy as np

from ...errors import ConfigurationError

BANDWIDTH_HZ = 0.5  # CHOSEN: the module docstring


class CSSLoop:
    """The outer loop (the module docstring) on the nominal reference ``nominal`` (t ->
    (X_d, Ẋ_d, Ẍ_d)): ``setpoint`` a :class:`~crusher_pin.loads.profile.CSSSetpoint`,
    ``chamber`` the controller's
    (:class:`~crusher_pin.machine.chamber.Chamber`), ``css0`` [m] the nominal CSS, ``k_z``
    ∂CSS/∂z, ``rate`` [Hz] the control rate, ``start_s`` [s] when the integrator starts."""

    def __init__(self, nominal, setpoint, chamber, css0: float, k_z: float,
                 rate: float, start_s: float, bandwidth_hz: float = BANDWIDTH_HZ,
                 backend: str = "auto") -> None:
        if not start_s > 0:
            raise ConfigurationError("css_setpoint needs a soft start (soft_start > 0): the "
                                     "height it asks blends in with it")
        if not (math.isfinite(bandwidth_hz) and 0 < 2 * np.pi * bandwidth_hz / rate < 2):
            raise ConfigurationError(f"css bandwidth {bandwidth_hz!r} Hz must be > 0 and keep "
                                     f"ω·T < 2 at {rate:g} Hz (the integrator's stability)")
        self.nominal, self.setpoint, self.chamber = nominal, setpoint, chamber
        self.css0, self.k_z, self.start_s = float(css0), float(k_z), float(start_s)
        self.gain = 2 * np.pi * bandwidth_hz / float(rate)  # ω_css·T per sample
        self.backend = backend
        self.reset()

    def reset(self) -> None:
        """No integral (a run's start)."""
        self.integral = 0.0  # δz_i [m]
        self.measured = float("nan")  # the last CSS(X̂) [m]

    def offset(self, t: float) -> tuple[float, float]:
        """(δz [m], δż [m/s]) at t [s] (the integral's rate, slow, is not in δż)."""
        if t < self.start_s:  # blended in with the soft start
            s, _ = self.setpoint(self.start_s)
            a = math.pi * max(t, 0.0) / self.start_s
            ff = (s - self.css0) / self.k_z
            return (ff * (0.5 * (1.0 - math.cos(a))) + self.integral,
                    ff * 0.5 * math.pi * math.sin(a) / self.start_s)
        s, ds = self.setpoint(t)
        return (s - self.css0) / self.k_z + self.integral, ds / self.k_z

    def reference(self, t: float):
        """(X_d, Ẋ_d, Ẍ_d) at t [s]: the nominal reference raised by δz."""
        X, Xd, Xdd = self.nominal(t)
        dz, dzd = self.offset(t)
        X, Xd = np.array(X, dtype=float), np.array(Xd, dtype=float)
        X[2] += dz
        Xd[2] += dzd
        return X, Xd, Xdd

    @property
    def compiled_parameters(self) -> np.ndarray:
        """{CSS₀, k_z, ω·T, start_s, n, times (n), values (n)} for the compiled step."""
        sp = self.setpoint
        return np.concatenate([[self.css0, self.k_z, self.gain, self.start_s, len(sp.times)],
                               sp.times, sp.values])

    def update(self, t: float, X_hat: np.ndarray) -> None:
        """One sample at t [s] on the pose estimate X̂: the integrator steps."""
        self.measured = float(self.chamber.closed_side(np.asarray(X_hat, float)[None, :],
                                                       self.backend)[0])
        if t < self.start_s:
            return
        s, _ = self.setpoint(t)
        self.integral += self.gain * (s - self.measured) / self.k_z


def check_range(setpoint, css0: float, k_z: float, poses: np.ndarray, geometry,
                oss: float) -> None:
    """A :class:`ConfigurationError` when a setpoint is beyond what the chamber and the
    stroke allow: below zero (checked before), at or above the open side ``oss`` [m], or
    needing a height δz that takes one of the gyration's ``poses`` (N, 6) outside the legs'
    stroke (``geometry``, a :class:`~crusher_pin.machine.kinematics.LegGeometry`)."""
    from ...machine import kinematics

    for s in setpoint.values:
        if s >= oss:
            raise ConfigurationError(f"css_setpoint {1e3 * s:.2f} mm is at or beyond the "
                                     f"open side ({1e3 * oss:.2f} mm): the chamber would not "
                                     f"close")
        dz = (s - css0) / k_z
        shifted = np.array(poses, dtype=float)
        shifted[:, 2] += dz
        lengths = np.stack([kinematics.leg_lengths(geometry, X) for X in shifted])
        lo, hi = float(lengths.min()), float(lengths.max())
        if lo < geometry.stroke_min or hi > geometry.stroke_max:
            raise ConfigurationError(
                f"css_setpoint {1e3 * s:.2f} mm needs the mantle {1e3 * dz:+.1f} mm in height: "
                f"legs {1e3 * lo:.1f} ... {1e3 * hi:.1f} mm, outside the stroke "
                f"[{1e3 * geometry.stroke_min:.1f}, {1e3 * geometry.stroke_max:.1f}] mm")
