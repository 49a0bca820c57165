"""The plant between control samples: forces held (known functions of time), not feedback.

Between two samples of a digital controller the actuator forces τ(t) are fixed by the last
command (held, or the actuators' lag towards it), so nothing in the interval is stiff and an
implicit step per sample would waste three quarters of its plant evaluations. The plant is

    q̇ = Q(q)·v_m,        v̇_m = α(q, v_m, t) + A(q)·τ(t),

α the mantle's acceleration without actuator forces (loads, gravity, the loops' Baumgarte
term) and A = ∂v̇_m/∂τ, both from one ``pin.constraintDynamics`` call and its factorization
(:class:`~crusher_pin.sim.tree.TreeDynamics`). :class:`HeldForces` takes plant steps of size H with one
evaluation each, at the step's start:

- α and A are extrapolated linearly over the step from this evaluation and the last (a
  second-order Adams-Bashforth form); the forces are not extrapolated: τ(t) is integrated as
  it is, by two-point Gauss-Legendre quadrature on every piece between samples (exact for a
  held force; for a lagged one, error O(h⁵) per piece);
- v_m(t) = v_n + ∫ a,  q(t) = q_n + s·q̇_n + ½s²·κ + Q_n·∫(v_m − v_n), with κ the change of
  q̇ over the last step not due to the change of v_m (what the geometry Q(q) does), so a
  force that changes inside the step moves the positions at once, not one step later;
- each step ends on the loops (legs re-closed on the mantle, quaternion normalised).

A step may span several samples (high rates: the controller reads the state at the sample
instants from the same polynomials, re-closed on the loops) or a sample several steps (low
rates). The first step, with no history, extrapolates nothing (first order, once).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import SingularityError
from .integrators import TABLEAUX
from .tree import unit_quaternion

#: two-point Gauss-Legendre nodes on [0, 1] and their weight
_GAUSS = (0.5 - 0.5 / math.sqrt(3.0), 0.5 + 0.5 / math.sqrt(3.0))


class HeldForces:
    """Plant steps under forces a :class:`~crusher_pin.sim.closed_loop.ClosedLoop` holds
    (``loop.hold(callable)``); see the module docstring.

    Drive it with :meth:`advance` over consecutive pieces of length ``piece`` [s] (between
    samples, or output instants) inside which the force function does not change. The step
    follows an estimate of its position error [m] against ``tolerance`` (the next step only:
    a step is never redone, since the controller has read the states inside it), never
    longer than ``longest`` [s], and always ends on a piece boundary: a whole number of
    pieces, or a piece in equal parts. It starts at one piece.
    """

    def __init__(self, loop, piece: float, longest: float, tolerance: float) -> None:
        self.loop, self.plant = loop, loop.plant
        self.g, self.longest, self.tolerance = float(piece), float(longest), float(tolerance)
        self.nq = loop.nq
        self.steps, self.h_min, self.h_max = 0, float("inf"), 0.0
        self.reset(0.0, None)

    def reset(self, t: float, y: np.ndarray | None) -> None:
        """Start from state y at time t [s]: no history, the first step one piece or less."""
        self._last = None  # (H, α, A, q̇, v_m, α', A', ∫τ) of the last step: the history
        self._open = None  # the plant step in progress
        self.H = min(self.g, self.longest)
        self.t = float(t)
        self.y = None if y is None else np.array(y, dtype=float)

    def _next_size(self, est: float) -> None:
        """The next step from the last one's error estimate [m]: grown at most 2×, shrunk at
        most 4×, at most ``longest``, then fitted to the pieces (a whole number of pieces, or
        the rest of the piece in equal parts)."""
        fac = 2.0 if est <= 0 else min(2.0, max(0.25, 0.9 * (self.tolerance / est) ** (1 / 3)))
        want = min(self.longest, self.H * fac)
        g = self.g
        if want >= g:
            self.H = g * math.floor(want / g + 1e-9)
        else:
            k = self.t / g  # pieces so far; the rest of the current one:
            rest = (math.floor(k + 1e-6) + 1 - k) * g if k - math.floor(k + 1e-6) > 1e-6 else g
            rest = g if rest > g * (1 + 1e-6) else rest
            self.H = rest / max(1, math.ceil(rest / want - 1e-9))

    # -- one evaluation --------------------------------------------------------------------
    def _evaluate(self, t: float, y: np.ndarray):
        """(α, A, q̇, R) at (t, y): the force-free mantle acceleration, its response and dq/dt."""
        loop, pl = self.loop, self.plant
        _, v, qd, X, Xd, R = loop.evaluate(t, y)
        zero = np.zeros(6)
        alpha = loop.acceleration(t, y, zero, v, X, Xd, R)
        return alpha, pl.response(), qd, R

    def _twist_rates(self, q: np.ndarray, R: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Q(q)·w: dq/dt of mantle twist w (linear in w) at configuration q."""
        pl = self.plant
        return pl.qdot(q, pl.tree_velocity(q, w, R), R)

    def _open_step(self) -> None:
        t, y = self.t, self.y
        alpha, A, qd, R = self._evaluate(t, y)
        q, vm = y[:self.nq], y[self.nq:]
        if self._last is None:
            da, dA, kappa = np.zeros(6), np.zeros((6, 6)), np.zeros(self.nq)
        else:
            H0, a0, A0, qd0, vm0, da0, dA0, tau_int, q0, R0, W, kappa0 = self._last
            da, dA = (alpha - a0) / H0, (A - A0) / H0
            # the change of q̇ over the last step less what the change of v_m accounts for
            kappa = (qd - qd0 - self._twist_rates(q, R, vm - vm0)) / H0
            # the last step's error, what the scheme leaves out: α and A against their
            # trapezoid over the step (Milne's device; a velocity error, times the step), and
            # the positions against Q taken linear over the step (the scheme froze it at the
            # start but for κ): ½H·((Q₁ − Q₀)·v₀ − H·κ) + (Q₁ − Q₀)·∫u·δv du / H
            dv = 0.5 * H0 * ((alpha - a0 - H0 * da0) + (A - A0 - H0 * dA0) @ (tau_int / H0))
            m = self.plant.mq
            dq = (0.5 * H0 * (self._twist_rates(q, R, vm0) - qd0 - H0 * kappa0)
                  + self._twist_rates(q, R, W / H0) - self._twist_rates(q0, R0, W / H0))[m:]
            self._next_size(max(H0 * float(np.abs(dv).max()), float(np.abs(dq).max())))
        self._open = {"t0": t, "y0": y, "alpha": alpha, "A": A, "da": da, "dA": dA,
                      "qd": qd, "kappa": kappa, "R": R, "s": 0.0, "H": self.H,
                      "V": np.zeros(6), "D": np.zeros(6), "T": np.zeros(6), "W": np.zeros(6)}

    def _acc(self, st: dict, s: float, tau: np.ndarray) -> np.ndarray:
        """The mantle's acceleration at s [s] into the step under forces τ."""
        return st["alpha"] + s * st["da"] + (st["A"] + s * st["dA"]) @ tau

    def _mantle_rates(self, q: np.ndarray, R: np.ndarray, w: np.ndarray) -> np.ndarray:
        """The mantle's part of Q(q)·w (7,): ṗ = R·w_lin and the quaternion's rate."""
        x, y, z, s = unit_quaternion(q, self.plant.mq + 3)
        wx, wy, wz = w[3:]
        return np.concatenate([R @ w[:3], 0.5 * np.array([s * wx + y * wz - z * wy,
                                                           s * wy + z * wx - x * wz,
                                                           s * wz + x * wy - y * wx,
                                                           -(x * wx + y * wy + z * wz)])])

    def _state(self, st: dict, legs: bool) -> np.ndarray:
        """The state at the step's current time, legs not yet re-closed: with ``legs`` False
        their values are the step's start (only the mantle's pose is integrated for a reading
        inside the step; the loops then place the legs)."""
        y0, s = st["y0"], st["s"]
        q0, m = y0[:self.nq], self.plant.mq
        y = y0.copy()
        if legs:
            y[:self.nq] += (s * st["qd"] + 0.5 * s * s * st["kappa"]
                            + self._twist_rates(q0, st["R"], st["D"]))
        else:
            y[m:self.nq] += (s * st["qd"][m:] + 0.5 * s * s * st["kappa"][m:]
                             + self._mantle_rates(q0, st["R"], st["D"]))
        y[self.nq:] += st["V"]
        return y

    def advance(self, t_end: float) -> np.ndarray:
        """The state at t_end [s] under the loop's held forces, on the loops (a new array)."""
        force = self.loop.held_force
        while self.t < t_end - 1e-12 * max(1.0, abs(t_end)):
            if self._open is None:
                self._open_step()
            st = self._open
            H = st["H"]
            end = min(t_end, st["t0"] + H)
            a, b = st["s"], end - st["t0"]
            h = b - a
            V, D = st["V"], st["D"]
            dV, dD = np.zeros(6), np.zeros(6)
            for g in _GAUSS:
                u = a + g * h
                tau = force(st["t0"] + u)
                acc = self._acc(st, u, tau)
                dV += 0.5 * h * acc
                dD += 0.5 * h * (b - u) * acc
                st["T"] += 0.5 * h * tau
            st["D"] = D + h * V + dD
            st["W"] += h * (a + 0.5 * h) * (V + 0.5 * dV)  # ∫u·δv du, for the estimate only
            st["V"] = V + dV
            st["s"] = b
            self.t = end
            done = abs(b - H) <= 1e-12 * max(1.0, H)
            y = self._state(st, legs=done)
            q, drift = self.plant.close_loops(y[:self.nq])
            if done:
                self.loop.step_drift = max(self.loop.step_drift, drift)
            y[:self.nq] = q
            self.y = y
            if done:
                y0 = st["y0"]
                self._last = (H, st["alpha"], st["A"], st["qd"], y0[self.nq:].copy(), st["da"],
                              st["dA"], st["T"], y0[:self.nq], st["R"], st["W"], st["kappa"])
                self._open = None
                self.steps += 1
                self.h_min, self.h_max = min(self.h_min, H), max(self.h_max, H)
        return self.y.copy()


class CompiledHeldForces:
    """:class:`HeldForces` in compiled code (``crusher_pin/_ext/engine.c``), the same steps and
    numbers, for forces of a :class:`~crusher_pin.control.chain.ForceActuator` (held or lagged,
    clipped). Make it with :meth:`make`, which gives None where the compiled engine does not
    apply (then use :class:`HeldForces`)."""

    def __init__(self, loop, engine, state: tuple, actuator, piece: float, longest: float,
                 tolerance: float) -> None:
        self.loop, self._engine, self._state, self.actuator = loop, engine, state, actuator
        self.g, self.longest, self.tolerance = float(piece), float(longest), float(tolerance)
        self.steps, self.h_min, self.h_max = 0, float("inf"), 0.0
        self._out = np.zeros(state[0].size)

    @classmethod
    def make(cls, loop, actuator, piece: float, longest: float, tolerance: float):
        """The compiled stepper on ``loop`` for ``actuator``'s forces, or None."""
        tab = TABLEAUX["imex3"]  # the engine's constructor wants one; held steps do not use it
        n = loop.nq + 6
        state = tuple(np.zeros(k) for k in (n, n, n, 36, 6, 6))
        engine = loop.compiled_engine(tab, tab.AE[-1] - tab.bE_hat, state)
        if engine is None:
            return None
        return cls(loop, engine, state, actuator, piece, longest, tolerance)

    def reset(self, t: float, y: np.ndarray) -> None:
        """Start from state y at time t [s] (forgets the history)."""
        self._state[0][:] = y
        self._engine.held_reset(float(t), self.g, self.longest, self.tolerance)
        self._base = self.loop.plant.evaluations
        self._e0 = self._engine.held_statistics()[3]
        self.digital = None

    def attach(self, digital, every: int, legs_q=None) -> bool:
        """Run ``digital`` (a :class:`~crusher_pin.control.chain.DigitalController`, after its first
        sample) in compiled code too, sampling at the end of every ``every``-th piece: either
        its compiled step (:class:`~crusher_pin.control.chain.compiled.CompiledStep`, reading
        the exact pose or noise-free leg encoders, the legs at the state's q indices
        ``legs_q``), or, when it reads the exact state with no observer or bed model, this
        loop's compiled law. True if so (then drive the run with :meth:`advance_sampled`)."""
        sensor, step = digital.sensor, digital.compiled
        if digital.faults is not None or digital.supervisor is not None \
                or digital.estimator is not None:
            return False  # the faults act on what the step reads, in Python, sample by sample;
            # the supervisor's and the estimator's record follows each sample
        chain = (step is not None and step.handle is not None and legs_q is not None
                 and (sensor.kind == "ideal"
                      or (sensor.kind == "encoders" and sensor.noise == 0)))
        if not chain and (
                sensor.kind != "ideal" or digital.observer is not None
                or digital.law is not self.loop.controller or digital.takes_disturbance
                or digital.bed is not None
                or digital.delay.delay > 64 or not getattr(digital.law, "compiled", False)):
            return False
        act, queue = digital.actuator, digital.delay.contents()
        t0, start, command = act.state()
        # the compiled chain keeps its own delay line: the engine's is empty then
        d = 0 if chain else int(digital.delay.delay)
        self._engine.digital_reset(int(every), d,
                                   -1.0 if act.rate is None else act.rate,
                                   -1.0 if act.limit is None else float(act.limit), t0,
                                   start, command,
                                   np.concatenate(queue) if queue and d else np.zeros(0))
        if chain:
            encoders = sensor.kind == "encoders"
            self._engine.digital_chain(step.handle, int(encoders),
                                       sensor.resolution if encoders else 1.0,
                                       np.array(sensor.offsets if encoders else np.zeros(6),
                                                dtype=float),
                                       np.array(legs_q, dtype=float))
        self.digital, self._every = digital, int(every)
        self._samples0 = digital.samples
        return True

    def advance_sampled(self, t: float, h: float, pieces: int) -> np.ndarray:
        """The state after ``pieces`` pieces of h [s] from t [s] with the attached controller
        sampling on the way (a new array): the pieces end at (t + j·h) + h and the samples
        are at t + (j + 1)·h, as the Python loop computes them. The controller's record
        (command, estimate, samples, reading) follows."""
        drift, self.steps, self.h_min, self.h_max, evals, samples, status = (
            self._engine.digital_advance(float(t), float(h), int(pieces), self._out))
        self.loop.step_drift = max(self.loop.step_drift, drift)
        self.loop.plant.evaluations = self._base + evals - self._e0
        dg = self.digital
        if self._samples0 + samples != dg.samples or status != 0:  # the record follows
            (command, X, Xd, applied, start, t0, reading, f,
             iterations) = self._engine.digital_state()
            dg.samples = self._samples0 + samples
            dg.command, dg.estimate, dg.rate_estimate = (np.array(command), np.array(X),
                                                         np.array(Xd))
            dg.applied = np.array(applied)
            dg.actuator.restore(t0, start, dg.applied)
            step = dg.compiled
            if step is not None:  # the compiled chain sampled: its estimates and reading
                dg.disturbance = np.array(f)
                if dg.sensor.kind == "encoders":
                    dg.reading = np.array(reading)
                step.max_iterations = max(step.max_iterations, iterations)
                step.restore(X, Xd, f, applied, command)
                if status != 0:  # what the Python chain raises for that sample
                    step.refuse(status, t0 + self._every * self.g, np.array(reading))
        if status != 0:
            raise SingularityError(float("inf"), dg.model.params.condition_limit)
        return self._out.copy()

    def advance(self, t_end: float) -> np.ndarray:
        """The state at t_end [s] under the actuators' forces, on the loops (a new array)."""
        act = self.actuator
        t0, start, command = act.state()
        start = command if start is None else start
        drift, self.steps, self.h_min, self.h_max, evals = self._engine.held_advance(
            float(t_end), t0, start, command, -1.0 if act.rate is None else act.rate,
            -1.0 if act.limit is None else float(act.limit), self._out)
        self.loop.step_drift = max(self.loop.step_drift, drift)
        self.loop.plant.evaluations = self._base + evals - self._e0
        return self._out.copy()
