"""What a fixed-step engine (MuJoCo, Drake) shares behind the :class:`~.base.Plant` protocol:
its steps of ``timestep`` under the law (evaluated at each step's start, held over the step)
or the digital controller's forces, the loads applied the same way, its outputs read from the
engine's own state.

A subclass gives the engine's few hooks: ``_state(X, Ẋ, t)`` (set a task state, every loop
closed), ``task_state()`` (X, Ẋ), ``_step(τ, load, X)`` (one step with τ and the load held),
``_legs()`` (the slide joints' lengths and rates), ``_finite()``, ``loop_violation()`` [m],
``_energy()`` [J], ``timestep`` [s]; and, for ``implicit_feedback``, ``_feedback(X, Ẋ,
∂τ/∂Ẋ)`` (the law's velocity tangent handed to the engine's implicit integrator).

The law's force at an output instant is what acts over the next step: it is evaluated once,
for the record and that step alike.
"""

from __future__ import annotations

import numpy as np

from ...control.laws.base import guarded
from .base import Plant, PlantCaps, PlantOutputs, PlantStatus


def leg_joint_map(crusher, address) -> tuple[list, list, list, list]:
    """(Pinocchio's q indices, the engine's, Pinocchio's v indices, the engine's) of every leg
    joint, by name; ``address(name) -> (position index, velocity index)`` is the engine's."""
    pm = crusher.model
    pin_q, eng_q, pin_v, eng_v = [], [], [], []
    for j in range(1, pm.njoints):
        name = pm.names[j]
        if name == "mantle_joint":
            continue
        iq, iv = address(name)
        pin_q.append(pm.joints[j].idx_q)
        pin_v.append(pm.joints[j].idx_v)
        eng_q.append(iq)
        eng_v.append(iv)
    return pin_q, eng_q, pin_v, eng_v


def elastic_start(c, X: np.ndarray, Xd: np.ndarray):
    """(q, v) of the elastic tree at pose X and rate Ẋ with the springs at their static
    equilibrium under gravity and the drives moving with the legs (as the elastic plant
    starts: :class:`~crusher_pin.sim.plants.elastic.ElasticPlant`)."""
    from ...machine.modes import equilibrium

    e, _ = equilibrium(c, X)
    ed = np.zeros(c.elastic.n)
    if c.elastic.legs:
        ed[:6] = c.jacobian(X) @ Xd
    q, v, _ = c.elastic.state(X, Xd, e, ed)
    return q, v


class FixedStepPlant(Plant):
    """A fixed-step engine (the module docstring); ``engine`` its name."""

    implicit_feedback = False
    engine = "fixed"
    #: the engine's own scheme, named in a run's meta["integrator"]
    scheme = "fixed step"

    @property
    def caps(self) -> PlantCaps:
        """The engine's name and its step as it is now."""
        return PlantCaps(self.engine, self.timestep)

    def bind(self, law, reference, load, *, project: bool = True) -> None:  # noqa: D102
        self.law, self.reference, self.load = law, reference, load
        self.held = None
        self._next = None  # (step, τ): the law's force at the start of that step
        self._viol = None  # (step, the loops' closure error there [m])
        self.n = self.steps_taken = self.law_evaluations = 0

    def reset(self, t: float, X: np.ndarray, Xd: np.ndarray) -> None:  # noqa: D102
        self._state(np.asarray(X, dtype=float), np.asarray(Xd, dtype=float), t)
        self.n = int(round(t / self.timestep))
        self._next = self._viol = None

    def hold(self, digital, piece: float) -> None:  # noqa: D102
        self.held, self._next = digital.force, None

    def sampled(self) -> None:
        """The held forces changed: nothing to drop (they are read at each step)."""

    def _step_force(self, t: float, X: np.ndarray, Xd: np.ndarray) -> np.ndarray:
        """The forces over the step starting now [N]: held, or the law's (evaluated once a
        step; with implicit feedback its velocity tangent goes to the engine too)."""
        if self.held is not None:
            return self.held(t)
        if self._next is not None and self._next[0] == self.n:
            return self._next[1]
        law, ref = self.law, self.reference(t)
        if self.implicit_feedback:
            tau, _, dtau = guarded(law, law.linearize, t, X, Xd, ref)
            self._feedback(X, Xd, dtau)
        else:
            tau = guarded(law, law, t, X, Xd, ref)
        self.law_evaluations += 1
        self._next = (self.n, tau)
        return tau

    def advance(self, t_end: float, t: float | None = None) -> None:  # noqa: D102
        h = self.timestep
        target = int(round(t_end / h))
        n0, load, state, force, step = self.n, self.load, self.task_state, self._step_force, \
            self._step
        while self.n < target:
            t = self.n * h
            X, Xd = state()
            step(force(t, X, Xd), None if load is None else load(t, X, Xd), X)
            self.n += 1
        self.steps_taken += self.n - n0

    def _violation(self) -> float:
        """:meth:`loop_violation` of the state now, once a step (status and outputs both
        read it)."""
        if self._viol is None or self._viol[0] != self.n:
            self._viol = (self.n, self.loop_violation())
        return self._viol[1]

    def status(self) -> PlantStatus:  # noqa: D102
        finite = self._finite()
        legs = self._legs()[0] if finite else np.full(6, np.nan)
        return PlantStatus(legs, self._violation() if finite else np.inf, finite)

    def outputs(self, t: float) -> PlantOutputs:  # noqa: D102
        X, Xd = self.task_state()
        legs, rates = self._legs()
        tau = self._step_force(self.n * self.timestep, X, Xd) if self.held is None else self.held(t)
        load, bed = (np.zeros(6), np.zeros(6)) if self.load is None else self.load.parts(
            t, X, Xd)
        viol = self._violation()
        return PlantOutputs(t=t, X=X, Xd=Xd, leg_lengths=legs, leg_rates=rates,
                            force=np.array(tau), load=np.array(load), bed=np.array(bed),
                            loop_residual=viol, energy=self._energy())

    def sense(self, encoders: bool):  # noqa: D102
        legs = self._legs()[0]
        if encoders:
            return None, None, legs
        X, Xd = self.task_state()
        return X, Xd, lambda: legs

    def statistics(self) -> dict:  # noqa: D102
        return {"integrator": self.scheme, "timestep": self.timestep, "steps": self.steps_taken,
                "law_evaluations": self.law_evaluations,
                "feedback": "implicit" if self.implicit_feedback else "explicit",
                "plant_evaluations": self.steps_taken, "law_called": None}
