"""The plant between control samples: forces held (known functions of time), not feedback.

Between two samples of a digital controller the actuator forces τ(t) are fixed by the last
command (held, or the actuators' lag towards it), so nothing in the interval is stiff and an
implicit step per sample would waste three quarters of its plant evaluations. The plant is

    q̇ = Q(q)·v_m,        v̇_m = α(q, v_m, t) + A(q)·τ(t),

α the mantle's acceleration without actuator forces (loads, gravity, the loops' Baumgarte
term) and A = ∂v̇_m/∂τ, both from one ``pin.constraintDynamics`` call and its factorization
(:class:`~crusher_pin.plant.Plant`). :class:`HeldForces` takes plant steps of size H with one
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

#: two-point Gauss-Legendre nodes on [0, 1] and their weight
_GAUSS = (0.5 - 0.5 / math.sqrt(3.0), 0.5 + 0.5 / math.sqrt(3.0))


class HeldForces:
    """Plant steps of size ``step`` [s] under forces a :class:`~crusher_pin.closed_loop.
    ClosedLoop` holds (``loop.hold(callable)``); see the module docstring.

    Drive it with :meth:`advance` over consecutive pieces [t, t_end] inside which the force
    function does not change (between samples); the plant steps must end on piece ends
    (the simulation chooses ``step`` so: a whole number of pieces, or a piece a whole number
    of steps).
    """

    def __init__(self, loop, step: float) -> None:
        self.loop, self.plant = loop, loop.plant
        self.H = float(step)
        self.nq = loop.nq
        self.steps = 0
        self._last = None  # (H, α, A, q̇ − Q·v) of the last step's start: the history
        self._open = None  # the plant step in progress

    def reset(self, t: float, y: np.ndarray) -> None:
        """Start from state y at time t [s] (forgets the history)."""
        self._last = None
        self._open = None
        self.t, self.y = float(t), np.array(y, dtype=float)

    # -- one evaluation --------------------------------------------------------------------
    def _evaluate(self, t: float, y: np.ndarray):
        """(α, A, q̇, R) at (t, y): the force-free mantle acceleration, its response and dq/dt."""
        loop, pl = self.loop, self.plant
        _, v, qd, X, Xd, R = loop.evaluate(t, y)
        zero = np.zeros(6)
        alpha = loop._acceleration(t, y, zero, v, X, Xd, R)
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
            H0, a0, A0, qd0, vm0 = self._last
            da, dA = (alpha - a0) / H0, (A - A0) / H0
            # the change of q̇ over the last step less what the change of v_m accounts for
            kappa = (qd - qd0 - self._twist_rates(q, R, vm - vm0)) / H0
        self._open = {"t0": t, "y0": y, "alpha": alpha, "A": A, "da": da, "dA": dA,
                      "qd": qd, "kappa": kappa, "R": R, "s": 0.0,
                      "V": np.zeros(6), "D": np.zeros(6)}
        self._pending = (self.H, alpha, A, qd, vm.copy())

    def _acc(self, st: dict, s: float, tau: np.ndarray) -> np.ndarray:
        """The mantle's acceleration at s [s] into the step under forces τ."""
        return st["alpha"] + s * st["da"] + (st["A"] + s * st["dA"]) @ tau

    def _state(self, st: dict) -> np.ndarray:
        """The state at the step's current time (legs not yet re-closed)."""
        y0, s = st["y0"], st["s"]
        q0 = y0[:self.nq]
        y = np.empty_like(y0)
        y[:self.nq] = (q0 + s * st["qd"] + 0.5 * s * s * st["kappa"]
                       + self._twist_rates(q0, st["R"], st["D"]))
        y[self.nq:] = y0[self.nq:] + st["V"]
        return y

    def advance(self, t_end: float) -> np.ndarray:
        """The state at t_end [s] under the loop's held forces, on the loops (a new array)."""
        force = self.loop._held_force
        while self.t < t_end - 1e-12 * max(1.0, abs(t_end)):
            if self._open is None:
                self._open_step()
            st = self._open
            end = min(t_end, st["t0"] + self.H)
            a, b = st["s"], end - st["t0"]
            h = b - a
            V, D = st["V"], st["D"]
            dV, dD = np.zeros(6), np.zeros(6)
            for g in _GAUSS:
                u = a + g * h
                acc = self._acc(st, u, force(st["t0"] + u))
                dV += 0.5 * h * acc
                dD += 0.5 * h * (b - u) * acc
            st["D"] = D + h * V + dD
            st["V"] = V + dV
            st["s"] = b
            self.t = end
            y = self._state(st)
            done = abs(b - self.H) <= 1e-12 * max(1.0, self.H)
            q, drift = self.plant.close_loops(y[:self.nq])
            if done:
                self.loop.step_drift = max(self.loop.step_drift, drift)
            y[:self.nq] = q
            self.y = y
            if done:
                self._last = self._pending
                self._open = None
                self.steps += 1
        return self.y.copy()
