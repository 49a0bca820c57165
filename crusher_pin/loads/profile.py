"""A bed that moves (docs/crushing.md, issue 47): the plant's bed coefficients follow a factor
over time, as the feed's size and hardness, the fill and the moisture change.

``bed_profile`` is either

- a list of ``(t, factor)`` points [s, -]: the factor piecewise linear between them (times
  strictly increasing), held at the first before and at the last after — a step is two
  points close together, ``[(0, 1), (2, 1), (2.001, 1.3)]``, a ramp two points apart; or
- a slow random walk, ``{"kind": "walk", "seed": 3}`` (with optional ``"step_s"``, the time
  between its knots, 0.5 s; ``"spread"``, how far it may wander, 0.3; ``"sigma"``, each knot's
  step, 0.08; ``"start_s"``, its first knot, 1 s): a seeded walk from 1 reflected at
  1 ± spread, linear between knots — the hidden bed nobody tuned on.

**Wear** (``bed_wear``): the concave worn away along its normal by a depth [m] that grows over
the run — a number (from 0 at the start to it at the end, linearly) or (t, depth) points,
piecewise linear — up to :data:`MAX_WEAR` (CHOSEN: a manganese liner is replaced long before;
the issue's 2 mm over a run is the scale). It opens every gap of the plant's chamber, so the
plant's bed is weaker and its closed-side setting wider than the controller's model says
(:meth:`crusher_pin.machine.chamber.Chamber.worn`); applied at each output interval.

**A CSS setpoint** (``css_setpoint``, the CSS loop of
:mod:`crusher_pin.control.chain.css_loop`): a closed-side setting [m], or (t, css) points,
piecewise linear — a product change.

The factor multiplies the bed's pressure (both coefficients of P(s) = k1·s + k2·s²) on the
plant only: the controller's own bed model does not follow it (an estimator may learn it,
:mod:`crusher_pin.control.chain.bed_estimator`). Every value CHOSEN: ±30 % over seconds is the
issue's "bed that moves"; no measured profile of a robotic crusher exists.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigurationError

WALK_DEFAULTS = {"step_s": 0.5, "spread": 0.3, "sigma": 0.08, "start_s": 1.0}
MAX_WEAR = 0.01  # [m] CHOSEN: the module docstring


class BedProfile:
    """The factor f(t) [-] on the plant's bed at t [s] (the module docstring)."""

    def __init__(self, times, factors, source=None) -> None:
        self.times = np.asarray(times, dtype=float)
        self.factors = np.asarray(factors, dtype=float)
        #: what it was made from (the list of points or the walk's table), for the record
        self.source = source

    def __call__(self, t: float) -> float:
        """The factor at t [s]."""
        return float(np.interp(t, self.times, self.factors))

    def as_points(self) -> list[tuple[float, float]]:
        """The profile as its (t, factor) points."""
        return [(float(a), float(b)) for a, b in zip(self.times, self.factors)]

    @classmethod
    def walk(cls, seed: int, duration: float, step_s: float = 0.5, spread: float = 0.3,
             sigma: float = 0.08, start_s: float = 1.0) -> BedProfile:
        """The seeded random walk over ``duration`` [s] (the module docstring)."""
        rng = np.random.default_rng(seed)
        n = max(1, int(math.ceil(max(duration - start_s, 0.0) / step_s)) + 1)
        f, values = 1.0, [1.0, 1.0]  # at 0 and at start_s
        for _ in range(n):
            f += sigma * rng.standard_normal()
            lo, hi = 1.0 - spread, 1.0 + spread
            while f < lo or f > hi:  # reflected at the bounds
                f = 2 * lo - f if f < lo else 2 * hi - f
            values.append(f)
        times = [0.0] + [start_s + step_s * k for k in range(n + 1)]
        return cls(times, values)


def time_points(name: str, value, what: str, check) -> tuple[list, list]:
    """(times, values) of a setting ``name`` given as (t [s], value) points, times strictly
    increasing, each value passed to ``check(t, v)`` (which raises naming the rule); ``what``
    names the value and its unit in the messages. A :class:`ConfigurationError` otherwise."""
    try:
        points = [tuple(p) for p in value]
    except TypeError:
        raise ConfigurationError(f"{name} = {value!r:.80} must be (t [s], {what}) "
                                 f"points") from None
    if not points:
        raise ConfigurationError(f"{name} = []: give at least one (t [s], {what}) point")
    times, values = [], []
    for p in points:
        if len(p) != 2 or any(isinstance(v, bool) or not isinstance(v, (int, float))
                              for v in p):
            raise ConfigurationError(f"{name} point {p!r} must be (t [s], {what})")
        t, v = float(p[0]), float(p[1])
        if not (math.isfinite(t) and math.isfinite(v)):
            raise ConfigurationError(f"{name} point ({p[0]!r}, {p[1]!r}) must be finite")
        check(t, v)
        if times and t <= times[-1]:
            raise ConfigurationError(f"{name} times must increase: {t:g} s after "
                                     f"{times[-1]:g} s")
        times.append(t)
        values.append(v)
    return times, values


def check_profile(value, duration: float) -> BedProfile | None:
    """The run's :class:`BedProfile` of ``bed_profile`` (None: the constant bed), or a
    :class:`ConfigurationError` naming the value and the rule."""
    if value is None:
        return None
    if isinstance(value, BedProfile):
        return value
    if isinstance(value, dict):
        if value.get("kind") != "walk":
            raise ConfigurationError(f"bed_profile = {value!r:.80}: a table must be "
                                     f"{{kind = \"walk\", seed = N}} (a seeded random walk)")
        bad = sorted(set(value) - {"kind", "seed", *WALK_DEFAULTS})
        if bad:
            raise ConfigurationError(f"bed_profile: unknown {bad[0]!r} (known: kind, seed, "
                                     f"{', '.join(WALK_DEFAULTS)})")
        seed = value.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ConfigurationError(f"bed_profile seed = {seed!r} must be an integer >= 0")
        kw = {k: value.get(k, v) for k, v in WALK_DEFAULTS.items()}
        for k, v in kw.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                    math.isfinite(v) and v > 0):
                raise ConfigurationError(f"bed_profile {k} = {v!r} must be finite and > 0")
        if kw["spread"] >= 1.0:
            raise ConfigurationError(f"bed_profile spread = {kw['spread']!r} must be < 1: the "
                                     f"factor 1 - spread would make the bed's coefficients "
                                     f"negative")
        prof = BedProfile.walk(seed, duration, **{k: float(v) for k, v in kw.items()})
        prof.source = dict(value)
        return prof
    if not isinstance(value, (list, tuple)):
        raise ConfigurationError(f"bed_profile = {value!r:.80} must be a list of (t, factor) "
                                 f"points or a walk's table")

    def factor(t: float, f: float) -> None:
        if f < 0:
            raise ConfigurationError(f"bed_profile factor {f:g} at t = {t:g} s is negative: it "
                                     f"would make the bed's coefficients negative (the bed "
                                     f"pushes, it never pulls)")

    times, factors = time_points("bed_profile", value, "factor", factor)
    return BedProfile(times, factors, [list(p) for p in value])


def check_wear(value, duration: float) -> BedProfile | None:
    """The run's wear depth over time [m] of ``bed_wear`` (None: none), or a
    :class:`ConfigurationError` naming the value and the rule."""
    if value is None:
        return None
    if isinstance(value, BedProfile):
        return value
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [(0.0, 0.0), (float(duration), float(value))]

    def depth(t: float, d: float) -> None:
        if not 0.0 <= d <= MAX_WEAR:
            raise ConfigurationError(f"bed_wear {1e3 * d:g} mm at t = {t:g} s must lie in 0 ... "
                                     f"{1e3 * MAX_WEAR:g} mm (a liner worn, not grown, and not "
                                     f"through)")

    times, depths = time_points("bed_wear", value, "depth [m]", depth)
    return BedProfile(times, depths, [list(p) for p in value])


@dataclass(frozen=True)
class CSSSetpoint:
    """s(t) [m]: piecewise linear through ``times`` [s] and ``values`` [m], held outside."""

    times: np.ndarray
    values: np.ndarray

    def __call__(self, t: float) -> tuple[float, float]:
        """(s(t) [m], ṡ(t) [m/s]) (the rate of the piece t lies in; 0 outside)."""
        ts, vs = self.times, self.values
        s = float(np.interp(t, ts, vs))
        if len(ts) < 2 or t < ts[0] or t >= ts[-1]:
            return s, 0.0
        k = int(np.searchsorted(ts, t, side="right")) - 1
        return s, float((vs[k + 1] - vs[k]) / (ts[k + 1] - ts[k]))


def check_setpoint(value, duration: float) -> CSSSetpoint | None:
    """The :class:`CSSSetpoint` of ``css_setpoint`` (None: the nominal trajectory), or a
    :class:`ConfigurationError` naming the value and the rule (its range against the machine:
    :func:`check_range`)."""
    if value is None:
        return None
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [(0.0, float(value))]
    def css(t: float, s: float) -> None:
        if not s > 0:
            raise ConfigurationError(f"css_setpoint {s:g} m at t = {t:g} s must be > 0: the "
                                     f"liners would touch")

    times, values = time_points("css_setpoint", value, "css [m]", css)
    return CSSSetpoint(np.array(times), np.array(values))
