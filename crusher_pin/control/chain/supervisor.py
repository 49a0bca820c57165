"""The supervisor beside the controller (docs/faults.md): on the digital chain, at the control
rate, from what a real controller has — the leg readings, its own observer's estimate and
disturbance estimate, its commands and the reference — it detects faults and overloads,
decides and acts by reshaping the reference the law tracks.

Detections (each with its threshold, a :class:`SupervisorParameters` field, chosen in
docs/faults.md from the fault-free runs' envelopes), from ``arm_s`` on (the start-up's
transients are the start's):

- **a missing reading** (an encoder that reports no value): at once;
- **a jump**: one leg's reading off the observer's one-sample prediction by more than
  ``jump_m`` while every other is within ``quiet_m`` of its own (an impact moves the mantle:
  all the readings leave their predictions together, one first);
- **a frozen reading**: the same value for as long as the reference moved the leg by more
  than ``freeze_m`` plus twice the leg's tracking envelope when it froze (not during a stop or
  an overload: a mantle stopping, or held by the load, reads still). The envelope is the
  largest |l(X̂) − l(X_d)| the leg had since ``arm_s``, fading over the gyration's period (1 s
  without one):
  a leg that lags its reference rests at its turning point while the reference moves on, by
  up to twice its lag;
- **a leg's force**: the observer's disturbance estimate as leg forces, r = Ĵ⁻ᵀ·M̂·f̂ [N],
  beyond its baseline by more than ``force_fraction`` × the rating on one leg, and that leg's
  |r| at least ``isolation`` × the next largest (a leg that does not make what it is told;
  not while an overload's residual is there, nor ``clear_s`` + ``return_s`` after it);
- **an overload** (tramp, a feed surge): the same residual beyond its baseline by more than
  ``overload_fraction`` × the rating, not isolated on one leg (once open, it lasts while the
  residual is beyond).

Each leg's **baseline** is the largest |r| it had over the gyration's period (``period``)
that ended ``baseline_lag_s`` ago, the steady load a controller without a bed model
sees as residual (at the production point the whole bed), held from an overload's
detection until ``clear_s`` + ``return_s`` after it; with no gyration, none (zero).

Actions:

- an overload: open the closed side where it is — the azimuth the residual force comes
  from, atan2(−F_y, −F_x) (the block pushes the mantle away from the concave there) — by
  blending over ``retract_s`` into the gyration's pose whose open side faces it, lowered by
  ``retract_m``, held while the overload lasts and ``clear_s`` after, then blended back into
  the gyration over ``return_s`` (during which a new overload must be ``return_factor`` ×
  larger: the bed re-engaging loads the mantle too); meanwhile the law gets the disturbance
  estimate of ``before_s`` before the detection (it stops rejecting the block: ADRC would
  otherwise push the mantle into it with all the legs' rating);
- a jump: the encoder re-zeroed — the jump (the reading less its prediction) taken off its
  readings from then on, the run going on (an incremental encoder's miscount: the leg did
  not move, its count did); a second jump within ``clear_s`` is no miscount (a frozen or
  erratic reading): excluded as below;
- a missing or frozen reading: the reading excluded (replaced by the leg length of the
  observer's one-sample prediction, the model and the other five holding the pose), then a
  controlled stop;
- a leg fault: a controlled stop.

A controlled stop blends the gyration into its centre pose over ``stop_s`` and lowers the
mantle by ``retract_m`` (the liners apart), then holds there. No detection, no action.

The compiled controller step runs the same algorithm in C (``crusher_pin/_ext/supervise.c``,
fixed memory, its record read back by :meth:`Supervisor.load`); this class stays the
reference it is tested against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ...errors import ConfigurationError
from ...machine import kinematics


@dataclass(frozen=True)
class SupervisorParameters:
    """The supervisor's thresholds and motions (SI); how each was chosen: docs/faults.md."""

    # every value CHOSEN; the thresholds against the fault-free runs' envelopes
    # (validation/faults_check.py: residual <= 0.014 of the rating, innovation <= 3.6 µm)
    arm_s: float = 0.5  # [s] after the start-up's transients (the soft start's 0.5 s)
    jump_m: float = 50e-6  # [m] ~14x the largest fault-free innovation
    quiet_m: float = 10e-6  # [m] ~3x it: the other legs' readings where one alone jumped
    freeze_m: float = 20e-6  # [m] 20 quanta of the 1 µm encoders
    force_fraction: float = 0.05  # of the rating: 3.5x the fault-free residual
    isolation: float = 2.0  # one leg's residual this many times the next: the leg's own
    overload_fraction: float = 0.1  # of the rating: 7x the fault-free residual
    retract_m: float = 0.005  # [m] the mantle lowered (~1.4 mm more gap), within the stroke
    retract_s: float = 0.05  # [s] a third of a gyration at 356 rpm: the legs within rating
    clear_s: float = 0.2  # [s] quiet before the chamber closes again (about a gyration)
    return_s: float = 0.5  # [s] back into the gyration: the production soft start's
    stop_s: float = 0.5  # [s] the controlled stop's blend, as the soft start's
    before_s: float = 0.005  # [s] the disturbance estimate kept: before the ESO saw the load
    return_factor: float = 3.0  # the re-engaging bed's overload room during return_s
    baseline_lag_s: float = 0.01  # [s] the baseline ends this long ago: 5x the tramp's 2 ms

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                    math.isfinite(v) and v > 0):
                raise ConfigurationError(f"supervisor parameter {f.name} = {v!r} must be "
                                         f"finite and > 0")


#: the compiled record's codes (crusher_chain.h CHAIN_EVENT_*, CHAIN_ACT_*)
_CLASSES = ("encoder", "leg", "overload")
_EXCLUDED = {1: "missing", 2: "frozen", 3: "jumping again"}


@dataclass(frozen=True, repr=False)
class FacingTable:
    """The gyration's poses (n, 6) [m, rad] and the azimuths [rad] (n,) of their open sides:
    called with φ [rad], the pose whose open side faces it (the nearest azimuth, the first of
    equals)."""

    poses: np.ndarray
    open_side: np.ndarray

    def __call__(self, phi: float) -> np.ndarray:
        """The pose [m, rad] whose open side faces azimuth ``phi`` [rad]."""
        off = np.abs(np.angle(np.exp(1j * (self.open_side - phi))))
        return self.poses[int(np.argmin(off))]


def _ramp(tau: float) -> tuple[float, float, float]:
    """½(1 − cos πτ) on [0, 1] and its first two derivatives in τ (0 before, 1 after)."""
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    return (0.5 * (1.0 - math.cos(math.pi * tau)), 0.5 * math.pi * math.sin(math.pi * tau),
            0.5 * math.pi ** 2 * math.cos(math.pi * tau))


class Supervisor:
    """The supervisor (module docstring) of a digital controller whose nominal reference is
    ``reference`` (t -> (X_d, Ẋ_d, Ẍ_d)); ``centre`` [m, rad] the gyration's centre pose;
    ``rating`` [N] the legs'; ``geometry`` the controller's leg geometry."""

    def __init__(self, reference, centre, rating: float, geometry,
                 params: SupervisorParameters | None = None, facing=None,
                 period: float = 0.0) -> None:
        self.nominal, self.centre = reference, np.asarray(centre, dtype=float)
        #: [s] the gyration's period: the residual's baseline window (0: no baseline)
        self.period = float(period)
        #: φ [rad] -> the gyration's pose whose open side faces φ (None: the centre pose)
        self.facing = facing
        self.rating, self.geometry = float(rating), geometry
        self.p = params or SupervisorParameters()
        self.reset()

    def reset(self) -> None:
        """No detection, no action (a run's start)."""
        self.detections: list[dict] = []  # {"class", "leg", "detected_at", "action", "cleared_at"}
        self.excluded = np.zeros(6, dtype=bool)
        self.rezero = np.zeros(6)  # [m] jumps taken off the readings (re-zeroed encoders)
        self._rezeroed_at = np.full(6, -np.inf)  # [s] when each was last re-zeroed
        self._last = None  # the last readings [m]
        self._frozen_since = np.full(6, np.nan)  # when each reading last changed [s]
        self._frozen_ref = np.full(6, np.nan)  # the reference's leg length then [m]
        self._frozen_lag = np.zeros(6)  # the tracking envelope then [m]
        #: each leg's tracking envelope [m] (the module docstring) and when it was last updated
        self.tracking, self._t_track = np.zeros(6), None
        self._retract = None  # (start, end or None, blend) [s]: the chamber opened
        self._hold = None  # the pose held while the chamber is open [m, rad]
        self._stop = None  # start [s] of a controlled stop
        self._overload = None  # the open overload detection
        self._quiet_since = None
        self._history: list = []  # (t, f̂) of the last before_s [s]
        self._f_before = None  # the disturbance estimate the law gets during an overload
        self._residuals: list = []  # (t, |r|) of the baseline's window and its lag
        self._base_held = None  # the baseline held through an overload [N]
        #: the largest leg-force residual [N] and reading innovation [m] seen while armed and
        #: before any detection: the fault-free envelope its thresholds are chosen against
        self.envelope = {"residual_n": 0.0, "innovation_m": 0.0}

    # -- the reference -------------------------------------------------------------------
    def reference(self, t: float):
        """(X_d, Ẋ_d, Ẍ_d) at t [s]: the nominal reference reshaped by the actions taken."""
        Xn, Xdn, Xddn = self.nominal(t)
        if self._retract is None and self._stop is None:
            return Xn, Xdn, Xddn
        p = self.p
        X, Xd, Xdd = np.array(Xn, float), np.array(Xdn, float), np.array(Xddn, float)
        if self._retract is not None:  # blend into the held pose, and back
            start, end, span = self._retract
            a, da, dda = _ramp((t - start) / span)
            da, dda = da / span, dda / span ** 2
            if end is not None:  # returning over return_s from ``end``
                b, db, ddb = _ramp((t - end) / p.return_s)
                db, ddb = db / p.return_s, ddb / p.return_s ** 2
                a, da, dda = (a * (1 - b), da * (1 - b) - a * db,
                              dda * (1 - b) - 2 * da * db - a * ddb)
            target = self._held_pose()
            e = target - X
            X, Xd, Xdd = X + a * e, (1 - a) * Xd + da * e, (1 - a) * Xdd - 2 * da * Xd + dda * e
        return X, Xd, Xdd

    def _held_pose(self) -> np.ndarray:
        """The pose the open chamber holds: the facing pose (or the centre), lowered."""
        X = (self.centre if self._hold is None else self._hold).copy()
        X[2] -= self.p.retract_m
        return X

    # -- the readings --------------------------------------------------------------------
    def screen(self, t: float, reading: np.ndarray, predicted: np.ndarray,
               legs: np.ndarray | None = None) -> np.ndarray:
        """The readings [m] the estimator may use at t [s]: each checked against the leg
        readings of the observer's one-sample prediction ``predicted`` [m] (missing, jumped,
        frozen), an excluded one replaced by its prediction; ``legs`` [m] the prediction's leg
        lengths (``predicted`` less the encoder offsets: the tracking envelope; None: none)."""
        reading = np.array(reading, dtype=float)
        if t < self.p.arm_s:  # the start-up's transients are the start's
            self._last = reading.copy()
            return reading
        ref_legs = kinematics.leg_lengths(self.geometry, self.reference(t)[0])
        if legs is not None:  # the tracking envelope, fading over its period
            fade = 1.0 if self._t_track is None else math.exp(-(t - self._t_track) / (
                self.period if self.period > 0.0 else 1.0))
            self._t_track = t
            self.tracking = np.maximum(np.abs(np.asarray(legs, float) - ref_legs),
                                       self.tracking * fade)
        reading = reading - self.rezero  # the re-zeroed encoders' readings
        err = np.abs(reading - predicted)
        ok = np.isfinite(reading) & ~self.excluded
        if not self.detections and ok.all():
            self.envelope["innovation_m"] = max(self.envelope["innovation_m"], float(err.max()))
        for i in range(6):
            if self.excluded[i]:
                continue
            why = None
            others = np.delete(np.where(ok, err, 0.0), i)
            if not math.isfinite(reading[i]):
                why = "missing"
            elif err[i] > self.p.jump_m and others.max() < self.p.quiet_m:  # this leg alone
                why = "jump"
            elif self._stop is None and not self._loaded(t) and self._last is not None \
                    and reading[i] == self._last[i]:
                if math.isnan(self._frozen_since[i]):
                    self._frozen_since[i], self._frozen_ref[i] = t, ref_legs[i]
                    self._frozen_lag[i] = self.tracking[i]
                elif abs(ref_legs[i] - self._frozen_ref[i]) > (self.p.freeze_m
                                                               + 2 * self._frozen_lag[i]):
                    why = "frozen"
            else:
                self._frozen_since[i] = np.nan
            if why == "jump" and t - self._rezeroed_at[i] < self.p.clear_s:
                why = "jumping again"  # not a miscount: a reading that will not hold
            if why == "jump":  # a miscount: the jump taken off the leg's reading from now on
                self._rezeroed_at[i] = t
                jump = float(reading[i] - predicted[i])
                self.rezero[i] += jump
                reading[i] -= jump
                self._detect(t, "encoder", i + 1,
                             f"reading jumped {1e6 * jump:+.0f} um: re-zeroed, running on")
            elif why is not None:
                if not self.excluded.any():  # the law keeps the estimate from before
                    self._f_before = self._history[0][1] if self._history else None
                self.excluded[i] = True
                self._detect(t, "encoder", i + 1, f"reading {why}: excluded, controlled stop")
                self._begin_stop(t)
        self._last = reading.copy()
        reading[self.excluded] = predicted[self.excluded]
        return reading

    def _loaded(self, t: float) -> bool:
        """Whether an overload is open or ended within clear_s + return_s: the residual is
        then the load's, and no leg is judged by it."""
        if self._overload is not None:
            return True
        last = next((d for d in reversed(self.detections) if d["class"] == "overload"), None)
        return last is not None and last["cleared_at"] is not None and (
            t - last["cleared_at"] < self.p.clear_s + self.p.return_s)

    # -- the forces ----------------------------------------------------------------------
    def check(self, t: float, residual: np.ndarray, wrench: np.ndarray | None = None) -> None:
        """The observer's disturbance estimate as leg forces ``residual`` [N] and as the
        generalized force on X ``wrench`` (M̂·f̂ [N, N·m]) at t [s]: a leg fault or an
        overload detected, an overload's end."""
        p = self.p
        r = np.abs(np.asarray(residual, dtype=float))
        base = self._baseline(t, r)
        if t < p.arm_s:
            return
        if not self.detections:
            self.envelope["residual_n"] = max(self.envelope["residual_n"], float(r.max()))
        excess = r - base
        leg = int(np.argmax(excess))
        top = excess[leg]
        isolated = r[leg] > p.isolation * np.delete(r, leg).max()
        if self._stop is None and not self._loaded(t) and top > p.force_fraction * self.rating \
                and isolated:
            self._detect(t, "leg", leg + 1, "controlled stop")
            self._begin_stop(t)
            return
        over = top > p.overload_fraction * self.rating and (
            self._overload is not None or not isolated)
        returning = self._retract is not None and self._retract[1] is not None and (
            t - self._retract[1] < p.return_s)  # back into the gyration: the bed re-engaging
        if over and self._overload is None and self._stop is None and not (
                returning and top < p.return_factor * p.overload_fraction * self.rating):
            self._base_held = base
            phi = None
            if wrench is not None and self.facing is not None:
                phi = float(np.arctan2(-wrench[1], -wrench[0]))
                self._hold = np.asarray(self.facing(phi), dtype=float)
            self._overload = self._detect(
                t, "overload", None, "chamber opened" + (
                    "" if phi is None else f" at {np.degrees(phi) % 360:.0f} deg"))
            self._overload["azimuth"] = phi
            self._f_before = self._history[0][1] if self._history else None
            if self._retract is None or self._retract[1] is not None:
                self._retract = (t, None, p.retract_s)
        if self._overload is not None:
            if over:
                self._quiet_since = None
            elif self._quiet_since is None:
                self._quiet_since = t
            elif t - self._quiet_since >= p.clear_s and t - self._retract[0] >= p.retract_s:
                self._overload["cleared_at"] = t
                self._overload = None
                if self._stop is None:  # a stop since holds its own pose
                    self._retract = (self._retract[0], t, self._retract[2])

    def _baseline(self, t: float, r: np.ndarray) -> np.ndarray:
        """Each leg's baseline [N] at t [s] (the module docstring), |r| of t recorded."""
        p = self.p
        if self.period <= 0.0:
            return np.zeros(6)
        self._residuals.append((t, r))
        while self._residuals[0][0] < t - p.baseline_lag_s - self.period:
            self._residuals.pop(0)
        if self._base_held is not None and self._loaded(t):
            return self._base_held
        self._base_held = None
        window = [v for (ti, v) in self._residuals if ti <= t - p.baseline_lag_s]
        return np.max(window, axis=0) if window else np.zeros(6)

    def disturbance(self, t: float, f_hat: np.ndarray) -> np.ndarray:
        """The disturbance estimate the law gets at t [s]: the observer's ``f_hat``, or during
        an overload the one of ``before_s`` before its detection."""
        self._history.append((t, np.array(f_hat, dtype=float)))
        while self._history and self._history[0][0] < t - self.p.before_s:
            self._history.pop(0)
        frozen = self._overload is not None or self.excluded.any()
        return f_hat if not frozen or self._f_before is None else self._f_before

    # -- the compiled twin ---------------------------------------------------------------
    def packed(self, limit: int = 144) -> np.ndarray | None:
        """The settings of the compiled supervisor (``supervise.h``): the parameters in their
        declared order, the rating, the period, the centre pose, the facing table; None when it has no
        compiled twin (a facing that is not a :class:`FacingTable` of at most ``limit``
        poses)."""
        facing = self.facing
        if facing is None:
            poses, sides = np.zeros((0, 6)), np.zeros(0)
        elif isinstance(facing, FacingTable) and len(facing.open_side) <= limit:
            poses, sides = np.asarray(facing.poses, float), np.asarray(facing.open_side, float)
        else:
            return None
        head = [float(getattr(self.p, f.name)) for f in fields(self.p)]
        return np.concatenate([head, [self.rating, self.period], self.centre, [len(sides)],
                               poses.ravel(), sides])

    def load(self, record: tuple) -> None:
        """Take the compiled supervisor's record ``(detected, [(kind, leg, action,
        detected_at, cleared_at, value)], (residual_max, innovation_max))``
        (``_compiled.chain_events``) as this one's detections and envelope."""
        _, events, envelope = record
        self.detections = []
        self.excluded = np.zeros(6, dtype=bool)
        self.rezero = np.zeros(6)
        for kind, leg, action, detected, cleared, value in events:
            if action == 0:
                text = f"reading jumped {1e6 * value:+.0f} um: re-zeroed, running on"
                self.rezero[leg - 1] += value
            elif action in _EXCLUDED:
                text = f"reading {_EXCLUDED[action]}: excluded, controlled stop"
                self.excluded[leg - 1] = True
            elif action == 4:
                text = "controlled stop"
            else:
                phi = None if math.isnan(value) else float(value)
                text = "chamber opened" + (
                    "" if phi is None else f" at {np.degrees(phi) % 360:.0f} deg")
            d = self._detect(detected, _CLASSES[kind], leg or None, text)
            if not math.isnan(cleared):
                d["cleared_at"] = float(cleared)
            if kind == 2:
                d["azimuth"] = phi
        self.envelope = {"residual_n": float(envelope[0]), "innovation_m": float(envelope[1])}

    # -- the record ----------------------------------------------------------------------
    def _detect(self, t: float, kind: str, leg, action: str) -> dict:
        d = {"class": kind, "leg": leg, "detected_at": float(t), "action": action,
             "cleared_at": None}
        self.detections.append(d)
        return d

    def _begin_stop(self, t: float) -> None:
        if self._stop is None:
            self._stop = float(t)
            self._hold = None  # the stop's pose: the centre, lowered
            self._retract = (float(t), None, self.p.stop_s)
