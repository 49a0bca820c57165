"""A law from outside the package, called back from the compiled engine (crusher_pin/_ext/
engine.c): the engine steps the plant in C and calls the law's own Python at each stage, so a
user's law runs at close to the built-ins' speed without a C twin of its own.

A law that gives :meth:`~crusher_pin.Controller.task_linearization` (the derivative of its force
in Ẋ) is treated implicitly, as the built-ins are: the engine solves each implicit stage by
damped Newton with it. A law that does not give one acts **explicitly** when it is not stiff
(the force evaluated at each stage's state, the scheme its explicit tableau with its error
control): no derivative is taken, so a stage costs one call of the law. Whether it is stiff is
measured once, before the run: the largest rate |λ| of the feedback's closed-loop modes at the
reference (:meth:`~crusher_pin.sim.closed_loop.ClosedLoop.stiffness`, by finite differences)
against :data:`EXPLICIT_LIMIT` over the longest step. A PD law with gains of a few hundred 1/s
is explicit; a boundary-layer law with a gain of 10⁵ (the paper's robust term) is not: it runs
implicitly with the finite-difference derivative of the base class (an explicit scheme there is
stable in the positions the error control watches but chatters in the rates). Every call goes
through :func:`~.base.guarded`: an exception or a force that is not six finite numbers stops
the run naming the law, the time and the values.
"""

from __future__ import annotations

import numpy as np

from .base import Controller, guarded

#: h·|λ| at which a law without derivatives is run implicitly instead: below the explicit
#: tableau's stability limit on the negative real axis (2.5 for imex3's, RK4's is 2.785)
EXPLICIT_LIMIT = 1.0


def can_call(law) -> bool:
    """Whether the engine may call ``law`` back: a :class:`Controller` whose forces are the
    base class's (τ = J⁻ᵀ·F of its task_force, saturated): neither ``__call__`` nor
    ``linearize`` overridden, and no compiled twin of its own."""
    cls = type(law)
    return (isinstance(law, Controller) and law.law_vector() is None
            and cls.__call__ is Controller.__call__ and cls.linearize is Controller.linearize)


class CalledLaw:
    """``law`` as the engine calls it: ``self(t, derivative)`` reads the stage's X, Ẋ and
    reference (18) from the buffers it shares with the engine and writes τ [N] (and, with
    ``derivative``, ∂τ/∂Ẋ row major) back. :attr:`implicit`: the law gives its derivative."""

    def __init__(self, law: Controller) -> None:
        self.law = law
        self.implicit = type(law).task_linearization is not Controller.task_linearization
        self.X, self.Xd, self.ref = np.zeros(6), np.zeros(6), np.zeros(18)
        self.tau, self.dtau = np.zeros(6), np.zeros(36)

    def __call__(self, t: float, derivative: bool) -> None:
        """The engine's call at a stage of time t [s] (the buffers hold its state)."""
        ref = self.ref.copy()
        r = (ref[:6], ref[6:12], ref[12:])  # the law may keep what it is given: copies
        if derivative:
            tau, _, dtau = guarded(self.law, self.law.linearize, t, self.X.copy(),
                                   self.Xd.copy(), r)
            self.dtau[:] = np.asarray(dtau, dtype=float).ravel()
        else:
            tau = guarded(self.law, self.law, t, self.X.copy(), self.Xd.copy(), r)
        self.tau[:] = tau

    def rate_derivative(self, t: float, X: np.ndarray, Xd: np.ndarray, ref) -> np.ndarray:
        """∂τ/∂Ẋ (6, 6) by central differences of the law's forces (steps
        :attr:`Controller.FD_STEP`), quietly: what decides whether it runs explicitly."""
        h = self.law.FD_STEP[1]
        out = np.empty((6, 6))
        for k in range(6):
            e = np.zeros(6)
            e[k] = h
            out[:, k] = (guarded(self.law, self.law, t, X, Xd + e, ref)
                         - guarded(self.law, self.law, t, X, Xd - e, ref)) / (2 * h)
        return out

    def engine_argument(self) -> tuple:
        """What ``_compiled.Engine`` takes in place of a law vector."""
        return (self, self.X, self.Xd, self.ref, self.tau, self.dtau, self.implicit)
