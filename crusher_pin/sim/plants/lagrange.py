"""The paper's Lagrange model as a plant: the independent check on Pinocchio, run through the
same loop.

The state is the task state y = (X, Ẋ) [m, rad, m/s, rad/s]; the dynamics are the hand-derived
M(X)·Ẍ + C(X, Ẋ)·Ẋ + G(X) = J(X)ᵀ·τ + w (:class:`~crusher_pin.machine.lagrange.LagrangeModel`
with the machine's true parameters, point-mass legs; no loops to close: they hold by
construction). It is split as Pinocchio's plant is (:mod:`crusher_pin.sim.closed_loop`),

    f_I(t, y) = (0, A·τ),    f_E(t, y) = (Ẋ, M⁻¹·(Jᵀ·τ + w − C·Ẋ − G) − A·τ),

A = M⁻¹·Jᵀ frozen at each step's first stage, so the same adaptive IMEX scheme treats a
continuous law's feedback implicitly (Newton on the six rates with the law's derivative:
:func:`~crusher_pin.sim.closed_loop.solve_feedback`), and held forces take the same error-
controlled steps between samples.
"""

from __future__ import annotations

import numpy as np

from ...control.laws.base import guarded
from ...machine import kinematics
from ...machine.lagrange import LagrangeModel
from ..closed_loop import solve_feedback
from ..integrators import DenseOutput, make_integrator
from .base import Plant, PlantCaps, PlantOutputs, PlantStatus


class LagrangeSystem:
    """The split ODE of the Lagrange model under a law or held forces (module docstring),
    with the integrators' stage interface (start, implicit, explicit, error_norm, accept)."""

    def __init__(self, model: LagrangeModel, law, reference, load) -> None:
        self.model, self.law, self.reference, self.load = model, law, reference, load
        self.held = None  # forces as a function of time, when sampled
        self.A = np.zeros((6, 6))
        self.evaluations = self.newton_iterations = self.implicit_solves = 0
        self._stage = None  # (y, t, τ) of the last implicit stage
        self._guess = np.zeros(6)

    def _tau(self, t: float, X: np.ndarray, Xd: np.ndarray) -> np.ndarray:
        if self.held is not None:
            return self.held(t)
        return guarded(self.law, self.law, t, X, Xd, self.reference(t))

    def forces(self, t: float, y: np.ndarray) -> np.ndarray:
        """τ [N] acting at state y (the last implicit stage's, where it is that state)."""
        if self._stage is not None and self._stage[0] is y and self._stage[1] == t:
            return self._stage[2]
        return self._tau(t, y[:6], y[6:])

    def acceleration(self, t: float, X: np.ndarray, Xd: np.ndarray, tau: np.ndarray,
                     response: bool = False):
        """Ẍ under τ and the load at (t, X, Ẋ); with ``response`` also A = M⁻¹·Jᵀ."""
        self.evaluations += 1
        M, cXd, G, J = self.model.terms(X, Xd, check=False)
        w = np.zeros(6) if self.load is None else self.load(t, X, Xd)
        rhs = np.column_stack([J.T @ tau + w - cXd - G, J.T]) if response else (
            J.T @ tau + w - cXd - G)
        out = np.linalg.solve(M, rhs)
        return (out[:, 0], out[:, 1:]) if response else out

    def start(self, t: float, y: np.ndarray):
        """(f_E, f_I) at a step's first stage; freezes A there."""
        X, Xd = y[:6], y[6:]
        tau = self.forces(t, y)
        a, self.A = self.acceleration(t, X, Xd, tau, response=True)
        fI = np.zeros(12)
        fI[6:] = self.A @ tau
        fE = np.concatenate([Xd, a - fI[6:]])
        self._guess = Xd.copy()
        return fE, fI

    def implicit(self, t: float, r: np.ndarray, c: float):
        """(y, f_I) with y = r + c·f_I(t, y): the positions given, Newton on the rates."""
        X = r[:6]
        if self.held is not None:
            tau = self.held(t)
            Xd = r[6:] + c * (self.A @ tau)
        else:
            def linearize(tt, XX, XXd, ref):
                return guarded(self.law, self.law.linearize, tt, XX, XXd, ref)

            Xd, tau, it = solve_feedback(linearize, t, X, self.reference(t), self.A, c, r[6:],
                                         self._guess)
            self.newton_iterations += it
            self.implicit_solves += 1
            self._guess = Xd.copy()
        y = np.concatenate([X, Xd])
        self._stage = (y, t, tau)
        fI = np.zeros(12)
        fI[6:] = self.A @ tau
        return y, fI

    def explicit(self, t: float, y: np.ndarray) -> np.ndarray:
        """f_E at the stage the last implicit call returned (or any state)."""
        tau = self.forces(t, y)
        a = self.acceleration(t, y[:6], y[6:], tau)
        return np.concatenate([y[6:], a - self.A @ tau])

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        """The whole right-hand side (for explicit schemes)."""
        return np.concatenate([y[6:], self.acceleration(t, y[:6], y[6:], self.forces(t, y))])

    def error_norm(self, err: np.ndarray) -> float:
        """Largest local error of the pose [m, rad]."""
        return float(np.abs(err[:6]).max())

    def accept(self, t: float, y: np.ndarray) -> np.ndarray:
        """Nothing to project: the Lagrange model has no loops to drift off."""
        return y


class LagrangePlant(Plant):
    """The crusher as the Lagrange model of its true parameters (module docstring); ``config``
    a :class:`~crusher_pin.SimulationConfig` (integrator, dt, tolerance)."""

    def __init__(self, crusher, config) -> None:
        self.c, self.cfg = crusher, config
        self.caps = PlantCaps("lagrange", None, settings=("integrator", "tolerance",
                                                          "fixed_step"))
        self.model = LagrangeModel(crusher.params,
                                   backend="numpy" if config.backend == "numpy" else "auto")
        self.geometry = kinematics.geometry_from_params(crusher.params)
        self.dense = None
        self._dense_now = False

    def bind(self, law, reference, load, *, project: bool = True) -> None:  # noqa: D102
        self.system = LagrangeSystem(self.model, law, reference, load)
        self.load = load
        cfg = self.cfg
        self.integ = make_integrator(cfg.integrator, cfg.dt, cfg.step_tolerance)

    def reset(self, t: float, X: np.ndarray, Xd: np.ndarray) -> None:  # noqa: D102
        self.t, self.y = float(t), np.concatenate([X, Xd]).astype(float)

    def start(self) -> None:
        """A continuous run's dense output."""
        if self.integ.adaptive and self.system.held is None:
            self.dense = DenseOutput(self.integ, self.system, self.t, self.y,
                                     companion=self.system.forces)

    def hold(self, digital, piece: float) -> None:  # noqa: D102
        self.system.held = digital.force

    def sampled(self) -> None:
        """A sample changed the held forces: nothing cached survives it."""
        self.system._stage = None

    def advance(self, t_end: float, t: float | None = None) -> None:  # noqa: D102
        self._dense_now = self.dense is not None
        if self.dense is not None:
            self.y = self.dense.state_at(t_end)
        else:
            self.y = self.integ.advance(self.system, self.t if t is None else t, self.y, t_end)
        self.t = float(t_end)

    def status(self) -> PlantStatus:  # noqa: D102
        ok = bool(np.all(np.isfinite(self.y)))
        legs = (kinematics.leg_lengths(self.geometry, self.y[:6]) if ok
                else np.full(6, np.nan))
        return PlantStatus(legs, 0.0, ok)

    def outputs(self, t: float) -> PlantOutputs:  # noqa: D102
        X, Xd = self.y[:6], self.y[6:]
        tau = self.dense.companion_at(t) if self._dense_now else self.system.forces(t, self.y)
        load, bed = (np.zeros(6), np.zeros(6)) if self.load is None else self.load.parts(
            t, X, Xd)
        T, V = self.model.energy(X, Xd)
        J = kinematics.jacobian(self.geometry, X)
        return PlantOutputs(t=t, X=X.copy(), Xd=Xd.copy(),
                            leg_lengths=kinematics.leg_lengths(self.geometry, X),
                            leg_rates=J @ Xd, force=np.array(tau), load=np.array(load),
                            bed=np.array(bed), loop_residual=0.0, energy=float(T + V))

    def sense(self, encoders: bool):  # noqa: D102
        X, Xd = self.y[:6].copy(), self.y[6:].copy()
        legs = kinematics.leg_lengths(self.geometry, X)
        return (None, None, legs) if encoders else (X, Xd, lambda: legs)

    def statistics(self) -> dict:  # noqa: D102
        s = self.system
        out = {"plant_evaluations": s.evaluations, "newton_iterations": s.newton_iterations,
               "implicit_solves": s.implicit_solves, "held_steps": None, "held_h_min": None,
               "held_h_max": None, "law_called": None}
        out.update(self.integ.stats.as_dict())
        return out
