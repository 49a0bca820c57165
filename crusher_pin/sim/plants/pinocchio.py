"""Pinocchio's constrained dynamics of the whole tree as a plant: the default engine.

Its state is the tree configuration and the mantle's twist (:mod:`crusher_pin.sim.tree`),
advanced by :class:`~crusher_pin.sim.closed_loop.ClosedLoop` and the integrators of
:mod:`crusher_pin.sim.integrators`: a continuous law is treated implicitly by the adaptive
IMEX scheme (in the compiled engine, whole chunks of output instants in one call, where the
law has a compiled twin or can be called back from it); held forces take the held-force
steps of :mod:`crusher_pin.sim.held` (compiled where the actuators' law allows, the digital
chain itself run inside the engine where the compiled controller step applies).
"""

from __future__ import annotations

import numpy as np

from ...errors import ConfigurationError
from ..closed_loop import ClosedLoop
from ..held import CompiledHeldForces, HeldForces
from ..integrators import DEFAULT_INTEGRATOR, DenseOutput, make_integrator
from .base import Plant, PlantCaps, PlantOutputs, PlantStatus

HELD_STEP = 1e-3  # [s] the longest plant step under held forces (validation/step_convergence.py)
RK4_STABILITY = 2.785  # RK4's stability limit on the negative real axis, h·|λ|


class _Batch:
    """Rows of output instants the compiled engine reached in one call (:meth:`Plant.
    advance_many`): their leg lengths, drifts and finiteness for the checks, and their named
    outputs for the rows a record keeps (:meth:`outputs`)."""

    def __init__(self, plant: PinocchioPlant, times, Y, TAU, KIN, DRIFT, failure) -> None:
        self.plant, self.times = plant, times
        self.Y, self.TAU, self.KIN, self.drift, self.failure = Y, TAU, KIN, DRIFT, failure
        self.legs = Y[:, plant.c.leg_q[:, 2]]
        self.finite = np.isfinite(Y).all(axis=1)

    def outputs(self, rows: np.ndarray) -> PlantOutputs:
        """The named outputs of ``rows`` (indices into this batch)."""
        c, Y, K = self.plant.c, self.Y[rows], self.KIN[rows]
        nq = self.plant.system.nq
        energy = np.array([sum(c.energy(q, v)) for q, v in zip(Y[:, :nq], K[:, 12:36])])
        return PlantOutputs(t=self.times[rows], X=K[:, :6], Xd=K[:, 6:12],
                            leg_lengths=Y[:, c.leg_q[:, 2]], leg_rates=K[:, 12:36][:, c.actuator_v],
                            force=self.TAU[rows], load=K[:, 37:43], bed=K[:, 43:49],
                            loop_residual=K[:, 36], energy=energy)


class PinocchioPlant(Plant):
    """The crusher tree in Pinocchio (the module docstring); ``config`` a
    :class:`~crusher_pin.SimulationConfig` (its integrator, dt, tolerance, Baumgarte gains,
    projection and backend)."""

    def __init__(self, crusher, config) -> None:
        self.c, self.cfg = crusher, config
        self.caps = PlantCaps("pinocchio", None, batch=True, chain=True,
                              settings=("integrator", "tolerance", "fixed_step", "baumgarte",
                                        "project"))
        self.system: ClosedLoop | None = None
        self.integ = None
        self.dense = None
        self.held = None
        self._dense_now = False

    # -- the protocol ----------------------------------------------------------------------
    def bind(self, law, reference, load, *, project: bool = True) -> None:  # noqa: D102
        cfg = self.cfg
        self.load = load
        self.system = ClosedLoop(self.c, law, reference, load, baumgarte=cfg.baumgarte,
                                 project=cfg.project, backend=cfg.backend)
        self._check_step()
        self.integ = make_integrator(cfg.integrator, cfg.dt, cfg.step_tolerance)

    def _check_step(self) -> None:
        """Refuse an explicit scheme at a step beyond its stability limit for the feedback."""
        cfg = self.cfg
        if cfg.integrator != "rk4" or cfg.control_rate is not None:
            return
        lam = self.system.stiffness(self.c)
        if cfg.dt * lam > RK4_STABILITY:
            raise ConfigurationError(
                f"integrator 'rk4' is unstable at dt = {cfg.dt:g} s with this controller: its "
                f"stiffest closed-loop mode (|λ| = {lam:.3g} 1/s) needs dt <= "
                f"{RK4_STABILITY / lam:.3g} s (use the default integrator {DEFAULT_INTEGRATOR!r})")

    def reset(self, t: float, X: np.ndarray, Xd: np.ndarray) -> None:  # noqa: D102
        self.t = float(t)
        self.y = self.system.state(self.c, X, Xd)
        self.system.step_drift = 0.0

    def start(self) -> None:
        """A continuous run's dense output (the compiled engine's whole steps where it
        applies), once the first instant is recorded."""
        if self.integ.adaptive and self.system.held is None:
            self.dense = DenseOutput(self.integ, self.system, self.t, self.y,
                                     companion=self.system.forces)

    def hold(self, digital, piece: float) -> None:  # noqa: D102
        self.system.hold(digital.force)
        if self.integ.adaptive:
            tol = self.cfg.step_tolerance
            compiled = None if digital.python_force else CompiledHeldForces.make(
                self.system, digital.actuator, piece, HELD_STEP, tol)  # a faulty leg's
            # force is the injector's (Python)
            self.held = compiled or HeldForces(self.system, piece, HELD_STEP, tol)
            self.held.reset(self.t, self.y)

    def sampled(self) -> None:
        """A sample changed the held forces: the loop's stage cache ends (the Python held
        steps' own force function reads the new command)."""
        if not isinstance(self.held, CompiledHeldForces):
            self.system.hold(self.system.held)

    def attach(self, digital, every: int) -> bool:  # noqa: D102
        self._chain = (isinstance(self.held, CompiledHeldForces)
                       and self.held.attach(digital, every, self.c.leg_q[:, 2]))
        return self._chain

    def advance(self, t_end: float, t: float | None = None) -> None:  # noqa: D102
        sys, t = self.system, self.t if t is None else t
        self._dense_now = False
        if self.dense is not None:
            self.y = self.dense.state_at(t_end)
            if self.cfg.project and self.dense.fused is None:  # interpolated: legs re-closed
                self.y[:sys.nq] = sys.plant.close_loops(self.y[:sys.nq])[0]
            self._dense_now = True  # the record reads the forces of the steps' ends
        elif self.held is not None:
            self.y = self.held.advance(t_end)
        else:
            self.y = self.integ.advance(sys, t, self.y, t_end)
        self.t = float(t_end)

    def advance_sampled(self, t: float, h: float, pieces: int) -> None:  # noqa: D102
        self.y = self.held.advance_sampled(t, h, pieces)
        self._dense_now = False
        self.t = t + pieces * h

    @property
    def batches(self) -> bool:
        """Whether :meth:`advance_many` runs (a continuous run in the compiled engine)."""
        return self.dense is not None and self.dense.fused is not None

    def advance_many(self, times: np.ndarray) -> _Batch:  # noqa: D102
        fused = self.dense.fused
        Y, TAU, KIN, DRIFT, _ = fused.states_at(times)
        self.t = float(times[len(Y) - 1]) if len(Y) else self.t
        return _Batch(self, times, Y, TAU, KIN, DRIFT, fused.failure)

    def status(self) -> PlantStatus:  # noqa: D102
        drift = self.system.step_drift
        self.system.step_drift = 0.0
        return PlantStatus(self.y[self.c.leg_q[:, 2]], drift, bool(np.all(np.isfinite(self.y))))

    def outputs(self, t: float) -> PlantOutputs:  # noqa: D102
        c, sys, y = self.c, self.system, self.y
        q = y[:sys.nq]
        dense = self.dense if self._dense_now else None
        # forces from the steps' own states (a stiff law's, not re-evaluated on the
        # interpolated one), and the compiled engine's kinematics where it ran
        companion = None if dense is None else dense.companion_at(t)
        kin = None if dense is None or dense.fused is None else dense.fused.kinematics
        if kin is None:
            tau_y, v, _, X, Xd, _ = sys.evaluate(t, y)
            tau = tau_y if companion is None else companion
            residual = c.loop_drift(q)
            load, bed = (np.zeros(6), np.zeros(6)) if self.load is None else self.load.parts(
                t, X, Xd)
        else:  # the compiled engine's kinematics of y: X, Ẋ, v, loop residual, loads
            X, Xd, v, residual = kin[:6], kin[6:12], kin[12:36], kin[36]
            load, bed, tau = kin[37:43], kin[43:49], companion
        T, V = c.energy(q, v)
        return PlantOutputs(t=t, X=np.array(X), Xd=np.array(Xd), leg_lengths=q[c.leg_q[:, 2]],
                            leg_rates=np.asarray(v)[c.actuator_v], force=np.array(tau),
                            load=np.array(load), bed=np.array(bed), loop_residual=residual,
                            energy=T + V)

    def sense(self, encoders: bool):  # noqa: D102
        legs = self.y[self.c.leg_q[:, 2]]
        if encoders:  # the legs only: the pose is not measured
            return None, None, legs
        X, Xd = self.system.task_state(self.y)
        return X, Xd, lambda: legs

    def statistics(self) -> dict:  # noqa: D102
        sys, held = self.system, self.held
        out = {"plant_evaluations": sys.plant.evaluations,
               "newton_iterations": sys.newton_iterations,
               "implicit_solves": sys.implicit_solves,
               "held_steps": None if held is None else held.steps,
               "held_h_min": None if held is None else held.h_min,
               "held_h_max": None if held is None else held.h_max,
               "law_called": sys.law_called,
               "engine_chain": bool(getattr(self, "_chain", False))}
        out.update(self.integ.stats.as_dict())
        return out
