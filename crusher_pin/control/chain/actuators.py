"""Between the controller's output and the legs: a transport delay, a force loop, saturation.

- :class:`DelayLine`: the command computed from the sample at t_k acts from t_{k+d}
  (d whole samples; before the first d samples the first command acts, as if the controller
  had been running at rest).
- :class:`ForceActuator`: each leg's force follows its command through a first-order lag
  τ̇ = 2π·f_a·(τ_c − τ) (f_a the force loop's bandwidth [Hz]; none: τ = τ_c), then saturates
  at ±limit [N] when a limit is given. Between samples the command is constant, so the lag is
  integrated exactly: τ(t) = τ_c + (τ_k − τ_c)·exp(−2π·f_a·(t − t_k)).
"""

from __future__ import annotations

import math
import numbers
from collections import deque

import numpy as np

from ...errors import ConfigurationError


class DelayLine:
    """A FIFO of ``delay`` samples of six forces [N]."""

    def __init__(self, delay: int = 0) -> None:
        if isinstance(delay, bool) or not isinstance(delay, numbers.Integral) or delay < 0:
            raise ConfigurationError(f"control_delay = {delay!r} must be a whole number of "
                                     f"samples >= 0")
        self.delay = int(delay)
        self._queue: deque = deque()

    def reset(self, fill: np.ndarray | None = None) -> None:
        """Empty the line, or fill it with the forces ``fill`` [N] (a controller that has been
        holding them: the soft start's holding force)."""
        self._queue.clear()
        if fill is not None and self.delay:
            self._queue.extend(np.array(fill, dtype=float) for _ in range(self.delay))

    def push(self, command: np.ndarray) -> np.ndarray:
        """Put the newest command in; return the one that acts from now on."""
        if self.delay == 0:
            return np.array(command, dtype=float)
        if not self._queue:  # the first command fills the line
            self._queue.extend(np.array(command, dtype=float) for _ in range(self.delay))
        self._queue.append(np.array(command, dtype=float))
        return self._queue.popleft()

    def contents(self) -> list[np.ndarray]:
        """The commands in the line, oldest first (copies): what a compiled twin takes over."""
        return [q.copy() for q in self._queue]


class ForceActuator:
    """Six force-controlled legs: first-order lag of ``bandwidth`` [Hz] (None: ideal), then
    saturation at ±``limit`` [N] (None: none)."""

    def __init__(self, bandwidth: float | None = None, limit: float | None = None) -> None:
        if bandwidth is not None and not (math.isfinite(bandwidth) and bandwidth > 0):
            raise ConfigurationError(f"actuator_bandwidth = {bandwidth!r} Hz must be finite "
                                     f"and > 0")
        if limit is not None and not (math.isfinite(limit) and limit > 0):
            raise ConfigurationError(f"actuator force limit = {limit!r} N must be finite and > 0")
        self.rate = None if bandwidth is None else 2.0 * math.pi * float(bandwidth)  # [1/s]
        self.limit = limit
        self.reset()

    def reset(self, tau0: np.ndarray | None = None) -> None:
        """Start at rest at forces ``tau0`` [N] (default: none yet; the first command)."""
        self._t0 = 0.0
        self._start = None if tau0 is None else np.array(tau0, dtype=float)
        self._command = None

    def command(self, t: float, tau_cmd: np.ndarray) -> None:
        """A new command from time t [s] on (held until the next one)."""
        tau_cmd = np.array(tau_cmd, dtype=float)
        if self._command is None:
            start = tau_cmd if self._start is None else self._start
        elif self.rate is None:  # no lag: the force is the command from now on
            start = tau_cmd
        else:
            start = self._lagged(t)
        self._t0, self._start, self._command = float(t), start, tau_cmd

    def _lagged(self, t: float) -> np.ndarray:
        if self._command is None:  # before the first command: at rest at the start forces
            if self._start is None:
                raise RuntimeError("the actuators have no force before their first command "
                                   "or a start force (reset(tau0))")
            return self._start.copy()
        if self.rate is None:
            return self._command.copy()
        return self._command + (self._start - self._command) * math.exp(-self.rate * (t - self._t0))

    def state(self) -> tuple[float, np.ndarray | None, np.ndarray | None]:
        """(t0 [s], start [N], command [N]): the lag runs from ``start`` at t0 towards
        ``command`` (None before the first command; start None without a start force). What a
        compiled engine that runs the actuators takes over, and gives back by :meth:`restore`."""
        return (self._t0, None if self._start is None else self._start.copy(),
                None if self._command is None else self._command.copy())

    def restore(self, t0: float, start: np.ndarray, command: np.ndarray) -> None:
        """Continue from a :meth:`state` another implementation reached."""
        self._t0 = float(t0)
        self._start = np.array(start, dtype=float)
        self._command = np.array(command, dtype=float)

    def force(self, t: float) -> np.ndarray:
        """The forces the legs apply at time t [N] (t within the current command's hold)."""
        tau = self._lagged(t)
        if self.limit is not None:
            np.clip(tau, -self.limit, self.limit, out=tau)
        return tau
