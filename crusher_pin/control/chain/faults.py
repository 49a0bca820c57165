"""Faults of the machine, injected by time and leg (docs/faults.md).

A fault is a table ``{"kind", "leg" (1..6), "time" [s], "value"}``; each injector changes exactly
the signal its kind names, from the time it names, and nothing else:

- ``encoder_freeze``: the leg's reading keeps the value it had at the onset;
- ``encoder_dropout``: the leg's encoder reads nothing (NaN: its interface reports no value);
- ``encoder_step``: the reading jumps by ``value`` [m];
- ``encoder_drift``: the reading drifts at ``value`` [m/s];
- ``force_loss``: the leg makes no force (a burst hose, a tripped drive);
- ``force_stuck``: the leg keeps the force it made at the onset;
- ``force_limited``: the leg makes at most ``value`` × the rating (0 < value <= 1);
- ``sensor_fail``: the leg's pressure sensor (a hydraulic drive's force loop) reads tank;
- ``feed_surge``: the bed ``value`` × stronger for a second (no leg; the ``crushing`` bed).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from ...errors import ConfigurationError

#: kind -> (the signal it acts on, whether it takes a value, the value's rule)
KINDS = {
    "encoder_freeze": ("reading", False, None),
    "encoder_dropout": ("reading", False, None),
    "encoder_step": ("reading", True, "nonzero"),
    "encoder_drift": ("reading", True, "nonzero"),
    "force_loss": ("force", False, None),
    "force_stuck": ("force", False, None),
    "force_limited": ("force", True, "fraction"),
    "sensor_fail": ("pressure", False, None),
    "feed_surge": ("bed", True, "factor"),
}
SURGE_SECONDS = 1.0  # [s] how long a feed surge lasts (the "for a second")
MAX_SURGE = 10.0  # CHOSEN: a bed more than this many times stronger is not a surge


def check_faults(faults, duration: float) -> list[dict]:
    """The run's fault list, checked (one line naming the value and the rule)."""
    if faults is None:
        return []
    if isinstance(faults, dict):
        faults = [faults]
    if not isinstance(faults, (list, tuple)):
        raise ConfigurationError(f"faults = {faults!r:.60} must be a list of "
                                 f"{{kind, leg, time[, value]}} tables")
    out = []
    for k, f in enumerate(faults):
        if not isinstance(f, dict):
            raise ConfigurationError(f"faults[{k}] = {f!r:.60} must be a table")
        kind = f.get("kind")
        if kind not in KINDS:
            raise ConfigurationError(f"faults[{k}]: unknown kind {kind!r} (choose from "
                                     f"{', '.join(KINDS)})")
        _, takes, rule = KINDS[kind]
        known = {"kind", "time"} | ({"value"} if takes else set()) | (
            set() if kind == "feed_surge" else {"leg"})
        extra = sorted(set(f) - known)
        if extra:
            raise ConfigurationError(f"faults[{k}] ({kind}): unknown {', '.join(extra)} "
                                     f"(it takes {', '.join(sorted(known))})")
        t = f.get("time")
        if isinstance(t, bool) or not isinstance(t, numbers.Real) or not (
                math.isfinite(t) and 0 <= t < duration):
            raise ConfigurationError(f"faults[{k}] ({kind}): time = {t!r} s must lie in the run, "
                                     f"[0, {duration:g}) s")
        item = {"kind": kind, "time": float(t)}
        if kind != "feed_surge":
            leg = f.get("leg")
            if isinstance(leg, bool) or not isinstance(leg, numbers.Integral) or not 1 <= leg <= 6:
                raise ConfigurationError(f"faults[{k}] ({kind}): leg = {leg!r} must be 1 … 6")
            item["leg"] = int(leg)
        if takes:
            v = f.get("value")
            ok = not isinstance(v, bool) and isinstance(v, numbers.Real) and math.isfinite(v)
            what = {"nonzero": "a finite number, not 0",
                    "fraction": "a fraction of the rating in [0, 1]",
                    "factor": f"a factor on the bed in (1, {MAX_SURGE:g}]"}[rule]
            if ok:
                ok = {"nonzero": v != 0, "fraction": 0 <= v <= 1,
                      "factor": 1 < v <= MAX_SURGE}[rule]
            if not ok:
                raise ConfigurationError(f"faults[{k}] ({kind}): value = {v!r} must be {what}")
            item["value"] = float(v)
        out.append(item)
    return out


class Faults:
    """The injectors of a checked fault list (module docstring). Stateless in time except
    for what a fault holds from its onset (a frozen reading, a stuck force), taken the first
    time the signal is asked for at or after the onset."""

    def __init__(self, faults: list[dict], rating: float = math.inf) -> None:
        self.faults = [dict(f) for f in faults]
        self.rating = float(rating)
        self._held: dict[int, float] = {}
        self._on = {s: [(k, f) for k, f in enumerate(self.faults) if KINDS[f["kind"]][0] == s]
                    for s in {v[0] for v in KINDS.values()}}  # asked at every force evaluation

    def of(self, signal: str) -> list[tuple[int, dict]]:
        """(index, fault) of the faults on ``signal``."""
        return self._on[signal]

    def reset(self) -> None:
        """Forget what the faults held (a run's start)."""
        self._held.clear()

    def reading(self, t: float, lengths: np.ndarray) -> np.ndarray:
        """The leg readings [m] at t [s] as the faulty encoders give them."""
        out = None
        for k, f in self.of("reading"):
            if t < f["time"]:
                continue
            out = np.array(lengths, dtype=float) if out is None else out
            i, kind = f["leg"] - 1, f["kind"]
            if kind == "encoder_freeze":
                out[i] = self._held.setdefault(k, float(lengths[i]))
            elif kind == "encoder_dropout":
                out[i] = np.nan
            elif kind == "encoder_step":
                out[i] += f["value"]
            else:  # encoder_drift
                out[i] += f["value"] * (t - f["time"])
        return lengths if out is None else out

    def force(self, t: float, tau: np.ndarray) -> np.ndarray:
        """The forces [N] the legs make at t [s] when commanded ``tau`` (after the actuator)."""
        out = None
        for k, f in self.of("force"):
            if t < f["time"]:
                continue
            out = np.array(tau, dtype=float) if out is None else out
            i, kind = f["leg"] - 1, f["kind"]
            if kind == "force_loss":
                out[i] = 0.0
            elif kind == "force_stuck":
                out[i] = self._held.setdefault(k, float(tau[i]))
            else:  # force_limited
                lim = f["value"] * self.rating
                out[i] = min(max(out[i], -lim), lim)
        return tau if out is None else out

    def pressure_failed(self, t: float) -> np.ndarray:
        """(6,) bool: the legs whose pressure sensor has failed by t [s]."""
        out = np.zeros(6, dtype=bool)
        for _, f in self.of("pressure"):
            if t >= f["time"]:
                out[f["leg"] - 1] = True
        return out

    def bed_factor(self, t: float) -> float:
        """The factor on the bed at t [s] (1 outside a surge)."""
        factor = 1.0
        for _, f in self.of("bed"):
            if f["time"] <= t < f["time"] + SURGE_SECONDS:
                factor *= f["value"]
        return factor
