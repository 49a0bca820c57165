"""Time-stepping schemes for the closed loop, behind one interface.

A scheme advances a :class:`SplitSystem` y' = f_E(t, y) + f_I(t, y) — f_I the
stiff part, treated implicitly; f_E the rest, treated explicitly — by whole
steps. The simulation loop never sees a stage: the scheme owns its stages, its
step-size control and the post-step projection hook (:meth:`SplitSystem.accept`).
With error control the loop reads the solution through :class:`DenseOutput`:
steps run past the output instants and the state there is interpolated (the
default); :meth:`Integrator.advance` lands on the end of an interval instead
(fixed steps, RK4, and the tests of the schemes).

Schemes (``INTEGRATORS``):

- ``"imex3"`` (default): the IMEX Runge-Kutta pair ARS(4,4,3) of Ascher, Ruuth
  and Spiteri (1997): third order, L-stable, stiffly accurate implicit part,
  globally stiffly accurate (the new state is the last implicit stage). Local
  error control on the position components with a second-order embedded
  solution from the same stages.
- ``"imex2"``: ARS(2,2,2), second order, same properties, for comparison.
- ``"rk4"``: classical explicit RK4 on f_E + f_I, fixed step (the reference).

Why IMEX and not a linearly implicit (Rosenbrock/W) scheme: the robust law's
s/(‖s‖ + ε) term is strongly nonlinear over one stage, and a linearised stage
loses the accuracy (docs/integration.md has the measurements).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ..errors import ConfigurationError, ConvergenceError


class StageFailure(ConvergenceError):
    """An implicit stage equation could not be solved; the step is retried smaller."""


class SplitSystem(Protocol):
    """What a scheme needs from the system it integrates (state y, time t [s])."""

    def start(self, t: float, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(f_E, f_I) at the first stage of a step; fixes the implicit part for the step."""

    def explicit(self, t: float, y: np.ndarray) -> np.ndarray:
        """f_E(t, y) at a stage the implicit solve just returned."""

    def implicit(self, t: float, r: np.ndarray, c: float) -> tuple[np.ndarray, np.ndarray]:
        """(y, f_I(t, y)) with y = r + c·f_I(t, y); raises :class:`StageFailure`."""

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        """f_E + f_I, for explicit schemes."""

    def error_norm(self, err: np.ndarray) -> float:
        """Size of a local error estimate (the system knows its components' units)."""

    def accept(self, t: float, y: np.ndarray) -> np.ndarray:
        """Called once per accepted step with the new state; returns it projected."""


@dataclass(frozen=True)
class IMEXTableau:
    """An additive Runge-Kutta pair with an explicit first stage.

    ``AE``/``AI`` (s, s) explicit and implicit coefficients, ``c`` (s,) abscissae
    shared by both. Globally stiffly accurate: the last row of both is the
    weight vector, so the last stage is the new state. ``bE_hat`` are explicit
    weights of an embedded solution of order ``order - 1`` (with the implicit
    weights unchanged) used for the error estimate.
    """

    name: str
    order: int
    c: np.ndarray
    AE: np.ndarray
    AI: np.ndarray
    bE_hat: np.ndarray
    reference: str

    def __post_init__(self) -> None:
        s = len(self.c)
        for name, A in (("AE", self.AE), ("AI", self.AI)):
            if A.shape != (s, s) or np.any(np.triu(A, 1 if name == "AI" else 0)):
                raise ValueError(f"{self.name}: {name} has the wrong shape or structure")
            if not np.allclose(A.sum(1), self.c, atol=1e-14):
                raise ValueError(f"{self.name}: rows of {name} do not sum to c")
        if self.AI[0, 0] != 0 or np.any(self.AI[:, 0]):
            raise ValueError(f"{self.name}: the first stage must be explicit")


def _ars443() -> IMEXTableau:
    AE = np.zeros((5, 5))
    AE[1, 0] = 1 / 2
    AE[2, :2] = (11 / 18, 1 / 18)
    AE[3, :3] = (5 / 6, -5 / 6, 1 / 2)
    AE[4, :4] = (1 / 4, 7 / 4, 3 / 4, -7 / 4)
    AI = np.zeros((5, 5))
    AI[1, 1] = 1 / 2
    AI[2, 1:3] = (1 / 6, 1 / 2)
    AI[3, 1:4] = (-1 / 2, 1 / 2, 1 / 2)
    AI[4, 1:5] = (3 / 2, -3 / 2, 1 / 2, 1 / 2)
    # embedded: explicit weights (1/4, 0, 3/4, 0, 0) — second order with c = (0, 1/2, 2/3, 1/2, 1)
    return IMEXTableau("imex3", 3, np.array([0, 1 / 2, 2 / 3, 1 / 2, 1]), AE, AI,
                       np.array([1 / 4, 0, 3 / 4, 0, 0]),
                       "Ascher, Ruuth & Spiteri, Appl. Numer. Math. 25 (1997) 151-167, ARS(4,4,3)")


def _ars222() -> IMEXTableau:
    g = 1 - 1 / np.sqrt(2)
    d = 1 - 1 / (2 * g)
    AE = np.array([[0, 0, 0], [g, 0, 0], [d, 1 - d, 0]])
    AI = np.array([[0, 0, 0], [0, g, 0], [0, 1 - g, g]])
    # embedded: forward Euler on the explicit part (first order)
    return IMEXTableau("imex2", 2, np.array([0, g, 1]), AE, AI, np.array([1.0, 0, 0]),
                       "Ascher, Ruuth & Spiteri, Appl. Numer. Math. 25 (1997) 151-167, ARS(2,2,2)")


TABLEAUX = {t.name: t for t in (_ars443(), _ars222())}


@dataclass
class StepStatistics:
    """Counters of one run: accepted and rejected steps, smallest and largest step [s]."""

    steps: int = 0
    rejected: int = 0
    h_min: float = float("inf")
    h_max: float = 0.0
    extra: dict = field(default_factory=dict)

    def record(self, h: float) -> None:
        """Count an accepted step of size h [s]."""
        self.steps += 1
        self.h_min, self.h_max = min(self.h_min, h), max(self.h_max, h)

    def as_dict(self) -> dict:
        """Plain numbers for a result's metadata."""
        return {"steps": self.steps, "rejected_steps": self.rejected,
                "h_min": self.h_min if self.steps else None, "h_max": self.h_max, **self.extra}


class Integrator(ABC):
    """A time-stepping scheme: :meth:`advance` takes the state across [t, t_end]."""

    name = "integrator"
    order = 0
    adaptive = False

    def __init__(self, max_step: float) -> None:
        self.max_step = float(max_step)
        self.stats = StepStatistics()

    @abstractmethod
    def step(self, system: SplitSystem, t: float, y: np.ndarray, h: float):
        """One step of size h: (new state, error estimate or None)."""

    def advance(self, system: SplitSystem, t: float, y: np.ndarray, t_end: float) -> np.ndarray:
        """The state at t_end [s], in steps no longer than :attr:`max_step` that land on t_end."""
        n = max(1, int(np.ceil((t_end - t) / self.max_step - 1e-9)))
        h = (t_end - t) / n
        for k in range(n):
            y, _ = self.step(system, t, y, h)
            t = t_end if k == n - 1 else t + h
            y = system.accept(t, y)
            self.stats.record(h)
        return y


class RK4(Integrator):
    """Classical explicit fourth-order Runge-Kutta, fixed step (stable only for h·|λ| <~ 2.8)."""

    name = "rk4"
    order = 4

    def step(self, system: SplitSystem, t: float, y: np.ndarray, h: float):
        """One RK4 step on f_E + f_I."""
        k1 = system.rhs(t, y)
        k2 = system.rhs(t + 0.5 * h, y + (0.5 * h) * k1)
        k3 = system.rhs(t + 0.5 * h, y + (0.5 * h) * k2)
        k4 = system.rhs(t + h, y + h * k3)
        return y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4), None


class IMEX(Integrator):
    """An additive (implicit-explicit) Runge-Kutta scheme of an :class:`IMEXTableau`.

    With ``tolerance`` [units of :meth:`SplitSystem.error_norm`] each output
    interval is crossed in as many steps as the local error estimate asks
    (never longer than ``max_step``); with ``tolerance=None`` the step is fixed.
    """

    adaptive = True
    SAFETY, GROW, SHRINK = 0.9, 2.0, 0.2

    def __init__(self, tableau: IMEXTableau, max_step: float, tolerance: float | None) -> None:
        super().__init__(max_step)
        self.tab = tableau
        self.name, self.order = tableau.name, tableau.order
        self.tolerance = tolerance
        self.adaptive = tolerance is not None
        self.h = self.max_step
        self._eb = tableau.AE[-1] - tableau.bE_hat  # explicit weights of the error estimate
        self._rows = [(tableau.AE[i, :i].copy(), tableau.AI[i, :i].copy(), tableau.AI[i, i])
                      for i in range(len(tableau.c))]

    @property
    def error_weights(self) -> np.ndarray:
        """The explicit stages' weights of the error estimate (what the compiled engine takes)."""
        return self._eb

    def step(self, system: SplitSystem, t: float, y: np.ndarray, h: float, first=None):
        """One step of size h; returns (y_new, error estimate). ``first`` = (f_E, f_I) of
        :meth:`SplitSystem.start` at (t, y) when the caller already has it."""
        tab = self.tab
        s = len(tab.c)
        FE = np.empty((s - 1, y.size))
        FI = np.empty((s - 1, y.size))
        FE[0], FI[0] = system.start(t, y) if first is None else first
        for i in range(1, s):
            ae, ai, aii = self._rows[i]
            r = y + h * (ae @ FE[:i] + ai @ FI[:i])
            yi, fi = system.implicit(t + tab.c[i] * h, r, h * aii)
            if i < s - 1:
                FE[i], FI[i] = system.explicit(t + tab.c[i] * h, yi), fi
        return yi, h * (self._eb[:s - 1] @ FE)

    def advance(self, system: SplitSystem, t: float, y: np.ndarray, t_end: float) -> np.ndarray:
        """The state at t_end [s]: fixed steps, or steps chosen by the error estimate."""
        if not self.adaptive:
            return super().advance(system, t, y, t_end)
        expo = 1.0 / self.order  # the estimate is of the embedded solution, error ~ h^order
        while t < t_end - 1e-12 * max(1.0, abs(t_end)):
            h = min(self.h, t_end - t)
            if t_end - (t + h) < 1e-9 * h:  # land exactly on t_end
                h = t_end - t
            try:
                y_new, est = self.step(system, t, y, h)
                err = system.error_norm(est)
            except StageFailure:
                y_new, err = None, np.inf
            fac = self.SAFETY * (self.tolerance / err) ** expo if err > 0 else self.GROW
            if err <= self.tolerance:
                y = system.accept(t + h, y_new)
                t += h
                self.stats.record(h)
                if h >= self.h * (1 - 1e-12) or fac < 1:  # a step cut short by t_end keeps self.h
                    self.h = min(self.max_step, h * min(self.GROW, fac))
            else:
                self.stats.rejected += 1
                self.h = h * max(self.SHRINK, min(fac, 0.5))
                if self.h < 1e-12:
                    raise ConvergenceError(f"{self.name}: step size fell below 1e-12 s at "
                                           f"t = {t:.6g} s (error estimate {err:.3g})")
        return y


class DenseOutput:
    """An adaptive scheme's solution read at any instant: steps run past the instants asked
    for, never shortened to land on them, and the state between two step ends is the cubic
    Hermite interpolant of their states and derivatives (error O(h⁴), below the scheme's own
    O(h³) global error). The derivative at a step's end is the next step's first stage,
    evaluated at once, so reading costs no evaluation of the system.

    ``companion(t, y)`` (optional) is a quantity of the state read at every step end and
    interpolated linearly between them (:meth:`companion_at`): for what a stiff law
    makes of the state (forces), which must come from the steps' own states and not from
    re-evaluating the law on an interpolated one (an error of 1e-6 m/s in Ẋ is ~3 N of the
    robust law's force).
    """

    def __init__(self, scheme: IMEX, system: SplitSystem, t: float, y: np.ndarray,
                 companion=None) -> None:
        if not scheme.adaptive:
            raise ConfigurationError(f"{scheme.name}: dense output needs error control")
        self.scheme, self.system, self.companion = scheme, system, companion
        self.t, self.y = float(t), y
        self._prev: tuple | None = None  # (t, y, y', companion) at the start of the last step
        maker = getattr(system, "fused", None)
        self.fused = maker(scheme, t, y) if maker is not None else None
        if self.fused is not None:  # whole steps compiled; the companion is its forces
            self.y, self.first, self._c = None, None, None
            return
        self.first = system.start(t, y)
        self._c = None if companion is None else np.array(companion(self.t, y), dtype=float)

    def _step(self) -> None:
        """One accepted step from (t, y), however many tries it takes."""
        sch, sysm = self.scheme, self.system
        t, y, first = self.t, self.y, self.first
        while True:
            h = sch.h
            try:
                y_new, est = sch.step(sysm, t, y, h, first)
                err = sysm.error_norm(est)
            except StageFailure:
                y_new, err = None, np.inf
            fac = sch.SAFETY * (sch.tolerance / err) ** (1.0 / sch.order) if err > 0 else sch.GROW
            if err <= sch.tolerance:
                break
            sch.stats.rejected += 1
            sch.h = h * max(sch.SHRINK, min(fac, 0.5))
            if sch.h < 1e-12:
                raise ConvergenceError(f"{sch.name}: step size fell below 1e-12 s at "
                                       f"t = {t:.6g} s (error estimate {err:.3g})")
        y_new = sysm.accept(t + h, y_new)
        sch.stats.record(h)
        sch.h = min(sch.max_step, h * min(sch.GROW, fac))
        self._prev = (t, y, first[0] + first[1], self._c)
        self.t, self.y = t + h, y_new
        self.first = sysm.start(self.t, y_new)
        if self.companion is not None:
            self._c = np.array(self.companion(self.t, y_new), dtype=float)

    def state_at(self, t_out: float) -> np.ndarray:
        """The state at t_out [s] (not before the last instant read): stepping on as far as
        needed; a new array."""
        if self.fused is not None:
            y, self._c = self.fused.state_at(t_out)
            self.t = t_out
            return y
        tol = 1e-12 * max(1.0, abs(t_out))
        while self.t < t_out - tol:
            self._step()
        if self.t - t_out <= tol or self._prev is None:
            return self.y.copy()
        t0, y0, f0, _ = self._prev
        h = self.t - t0
        s = (t_out - t0) / h
        f1 = self.first[0] + self.first[1]
        s2, s3 = s * s, s * s * s
        return ((2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + s) * h * f0
                + (3 * s2 - 2 * s3) * self.y + (s3 - s2) * h * f1)

    def companion_at(self, t_out: float) -> np.ndarray:
        """The companion quantity at t_out [s], after :meth:`state_at` (t_out) was read."""
        if self.fused is not None:
            return self._c.copy()
        if self._prev is None or self.t - t_out <= 1e-12 * max(1.0, abs(t_out)):
            return self._c.copy()
        t0, c0 = self._prev[0], self._prev[3]
        s = (t_out - t0) / (self.t - t0)
        return (1 - s) * c0 + s * self._c


INTEGRATORS = ("imex3", "imex2", "rk4")
DEFAULT_INTEGRATOR = "imex3"


def make_integrator(name: str, max_step: float, tolerance: float | None) -> Integrator:
    """The scheme called ``name`` with its maximum (or fixed) step [s] and tolerance."""
    if name == "rk4":
        if tolerance is not None:
            raise ConfigurationError("integrator 'rk4' has a fixed step: set tolerance = None")
        return RK4(max_step)
    if name in TABLEAUX:
        return IMEX(TABLEAUX[name], max_step, tolerance)
    raise ConfigurationError(f"unknown integrator {name!r} (choose from {', '.join(INTEGRATORS)})")
