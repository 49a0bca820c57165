"""The controllers' shared interface and gain handling."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np

from ...errors import ConfigurationError, ControllerError, CrusherError, SingularityError
from ...machine.lagrange import LagrangeModel
from ...machine.parameters import CrusherParameters

try:  # the compiled twin of the laws (crusher_pin/_ext/laws.c)
    from ... import _compiled
except ImportError:  # pragma: no cover - no C compiler at install time
    _compiled = None

Reference = tuple[np.ndarray, np.ndarray, np.ndarray]


def task_gain(value: object, name: str) -> np.ndarray:
    """A task-space gain as a (6,) array: a scalar or six positive values."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigurationError(
            f"gain {name} must be a number or six numbers, got {value!r}") from None
    if arr.ndim == 0:
        arr = np.full(6, float(arr))
    if arr.shape != (6,):
        raise ConfigurationError(f"gain {name} must be a scalar or have shape (6,), got {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ConfigurationError(f"gain {name} must be finite and > 0, got {arr.tolist()}")
    return arr


def positive(value: object, name: str) -> float:
    """A finite, strictly positive scalar setting."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ConfigurationError(f"{name} must be a number, got {value!r}") from None
    if not (np.isfinite(x) and x > 0):
        raise ConfigurationError(f"{name} must be finite and > 0, got {value!r}")
    return x


def law_label(law) -> str:
    """How a message names a law: its class's import path "module:Class"."""
    return f"{type(law).__module__}:{type(law).__qualname__}"


def guarded(law, method, t: float, *args):
    """``method(t, *args)`` — a law's ``__call__`` or ``linearize`` — as the closed loop takes
    it (continuous or digital): whatever the law raises but a :class:`CrusherError` becomes a
    :class:`ControllerError` naming the law and the time, and forces (the first of a tuple;
    with ``linearize`` its derivatives too) that are not six finite numbers stop the run at
    once, naming the law, the time t [s] and the values, instead of reaching the plant."""
    try:
        out = method(t, *args)
    except CrusherError:
        raise
    except Exception as exc:  # noqa: BLE001 - a user's law may raise anything
        raise ControllerError(f"controller {law_label(law)} raised {type(exc).__name__} at "
                              f"t = {t:.6g} s: {exc}") from None
    if type(out) is np.ndarray and out.shape == (6,) and all(map(math.isfinite, out.tolist())):
        return out  # six finite forces: the common case, checked in 0.2 µs
    parts = out if isinstance(out, tuple) else (out,)
    for k, (what, shape) in enumerate((("forces", (6,)), ("dtau/dX", (6, 6)),
                                       ("dtau/dXd", (6, 6)))[:len(parts)]):
        try:
            v = np.asarray(parts[k], dtype=float)
        except (TypeError, ValueError):  # not numbers at all
            v = np.full(1, np.nan)
        if v.shape != shape or not np.isfinite(v).all():
            shown = (np.array2string(v, precision=4, max_line_width=400, threshold=12)
                     if v.size > 1 or v.shape == shape else f"{parts[k]!r:.80}")
            raise ControllerError(f"controller {law_label(law)} returned {what} that are not "
                                  f"{'six' if k == 0 else '6 x 6'} finite numbers at t = "
                                  f"{t:.6g} s: {shown}" + (" N" if k == 0 else ""))
    return out


class Controller(ABC):
    """A task-space control law: ``controller(t, X, Xd, reference) -> tau`` [N].

    Write your own by subclassing it (docs/controllers.md)::

        class MyLaw(cp.Controller):
            name = "my_law"
            def __init__(self, model, kp=100.0):      # model: the controller's LagrangeModel
                super().__init__(model)
                self.kp = kp
            def task_force(self, t, X, Xd, ref):      # ref = (X_d, Ẋ_d, Ẍ_d)
                M, cXd, G, J = self.model.terms(X, Xd)
                return M @ (ref[2] + self.kp * (ref[0] - X)) + cXd + G, J

    A law receives the time t [s], the pose X and its rate Ẋ as the controller knows them
    (exact, or estimated on encoders: base frame, m and rad, Ẋ the time derivative of X) and
    the reference; it returns the task-space force F [N, N·m] on X and the model's leg
    Jacobian J, and the actuators get τ = J⁻ᵀ·F [N]. A law with
    ``uses_disturbance_estimate = True`` gets the observer's estimate f̂ [m/s², rad/s²] as a
    fifth argument on the digital chain. ``task_linearization`` (the derivatives of F with
    respect to X and Ẋ, for the implicit engine) is optional: without it they are taken by
    central finite differences of ``task_force`` (12 more evaluations, said once per class).
    ``reset()`` is called before every run. ``self.model`` is the controller's Lagrange model
    (``self.model.params`` its parameters, ``terms``, ``jacobian``, ``mass_matrix``…).
    """

    name = "controller"
    #: [m, rad] and [m/s, rad/s] the finite-difference steps of the default linearization
    FD_STEP = (1e-6, 1e-5)
    _said_fd: set = set()

    def __init__(self, model: LagrangeModel | CrusherParameters) -> None:
        self.model = model if isinstance(model, LagrangeModel) else LagrangeModel(model)
        self._tau = np.empty(6)
        self._dX, self._dXd = np.empty((6, 6)), np.empty((6, 6))
        self.force_limit: float | None = None

    def limit_forces(self, limit: float | None) -> None:
        """Saturate every force at ±``limit`` [N] (the actuators' rating), or not (None).

        A saturated force is the limit and no longer moves with the state: its derivatives
        in :meth:`linearize` are zero.
        """
        if limit is not None and not (np.isfinite(limit) and limit > 0):
            raise ConfigurationError(f"force limit = {limit!r} N must be finite and > 0")
        self.force_limit = None if limit is None else float(limit)
        law = self.law_vector()
        if law is not None:
            law[-1] = 0.0 if limit is None else float(limit)

    def _saturate(self, tau: np.ndarray, *derivatives: np.ndarray) -> np.ndarray:
        if self.force_limit is not None:
            held = np.abs(tau) > self.force_limit
            if held.any():
                tau = np.clip(tau, -self.force_limit, self.force_limit)
                for d in derivatives:
                    d[held] = 0.0
        return tau

    def law_vector(self) -> np.ndarray | None:
        """The law's gains for the compiled twin (crusher_pin/_ext/laws.h), or None."""
        return None

    @property
    def compiled(self) -> bool:
        """True when forces and derivatives come from the compiled twin of this law."""
        return self.model.backend == "c" and self.law_vector() is not None

    def _compiled_linearize(self, X, Xd, ref, dX, dXd) -> np.ndarray:
        law = self._law
        refv = np.concatenate(ref)
        if not _compiled.linearize(self.model.compiled_parameters, law, X, Xd, refv, self._tau,
                                   dX, dXd):
            raise SingularityError(float("inf"), self.model.params.condition_limit)
        return self._tau.copy()

    @abstractmethod
    def task_force(self, t: float, X: np.ndarray, Xd: np.ndarray, ref: Reference):
        """(F, J): the task-space force F [N, N·m] and the model's leg Jacobian at X."""

    def task_linearization(self, t: float, X: np.ndarray, Xd: np.ndarray, ref: Reference):
        """(F, J, ∂F/∂X, ∂F/∂Ẋ) with the derivatives of the feedback terms (6, 6).

        The built-in laws hold the model terms M̂, Ĉ, Ĝ and J at their values: their own
        dependence on the state is slow next to the feedback gains, and leaving it out only
        slows an iterative solver down, never changes its answer. This default, for a law
        that gives none, takes central finite differences of :meth:`task_force`.
        """
        cls = type(self)
        if cls not in Controller._said_fd:
            Controller._said_fd.add(cls)
            import warnings

            warnings.warn(f"{cls.__module__}.{cls.__qualname__} gives no task_linearization: "
                          f"the implicit engine takes its derivatives by finite differences",
                          UserWarning, stacklevel=3)
        F, J = self.task_force(t, X, Xd, ref)
        hx, hv = self.FD_STEP
        dX, dXd = np.empty((6, 6)), np.empty((6, 6))
        for k in range(6):
            e = np.zeros(6)
            e[k] = hx
            dX[:, k] = (self.task_force(t, X + e, Xd, ref)[0]
                        - self.task_force(t, X - e, Xd, ref)[0]) / (2 * hx)
            e[k] = hv
            dXd[:, k] = (self.task_force(t, X, Xd + e, ref)[0]
                         - self.task_force(t, X, Xd - e, ref)[0]) / (2 * hv)
        return F, J, dX, dXd

    def reset(self) -> None:  # noqa: B027 - optional: most laws hold no state
        """Forget any state of the law (called before every run); the built-ins hold none."""

    def __call__(self, t: float, X: np.ndarray, Xd: np.ndarray, ref: Reference) -> np.ndarray:
        """Actuator forces τ = J⁻ᵀ·F [N]."""
        if self.compiled:
            return self._compiled_linearize(X, Xd, ref, None, None)
        F, J = self.task_force(t, X, Xd, ref)
        return self._saturate(np.linalg.solve(J.T, F))

    def linearize(self, t: float, X: np.ndarray, Xd: np.ndarray, ref: Reference):
        """(τ [N], ∂τ/∂X, ∂τ/∂Ẋ): the forces and their derivatives (J held, see above)."""
        if self.compiled:
            tau = self._compiled_linearize(X, Xd, ref, self._dX, self._dXd)
            return tau, self._dX.copy(), self._dXd.copy()
        F, J, dX, dXd = self.task_linearization(t, X, Xd, ref)
        out = np.linalg.solve(J.T, np.column_stack([F, dX, dXd]))
        dtau_dX, dtau_dXd = out[:, 1:7].copy(), out[:, 7:].copy()
        return self._saturate(out[:, 0], dtau_dX, dtau_dXd), dtau_dX, dtau_dXd


class ConstantForces:
    """Open loop: the same actuator forces τ [N] whatever the state (a passive test case)."""

    name = "constant"

    def __init__(self, tau: np.ndarray) -> None:
        self.tau = np.array(tau, dtype=float)
        if self.tau.shape != (6,) or not np.all(np.isfinite(self.tau)):
            raise ConfigurationError(f"constant forces must be six finite values, got {tau!r}")
        self._zero = np.zeros((6, 6))

    def __call__(self, t: float, X: np.ndarray, Xd: np.ndarray, ref: Reference) -> np.ndarray:
        """The constant forces [N]."""
        return self.tau

    def linearize(self, t: float, X: np.ndarray, Xd: np.ndarray, ref: Reference):
        """(τ, 0, 0): the forces do not depend on the state."""
        return self.tau, self._zero, self._zero
