"""Pinocchio's constrained dynamics of the whole crusher tree (the Pinocchio plant's engine,
:mod:`crusher_pin.sim.plants.pinocchio`).

State of a run: the tree configuration q (nq,) — every leg joint and the
mantle free-flyer, all integrated — and the mantle's free-flyer twist
v_m = (v, ω) (6,) [m/s, rad/s, mantle (LOCAL) axes]. The leg joint rates are
not integrated: at every evaluation they follow from the mantle's pose and
twist through the loop closures in closed form (velocity-level coordinate
partitioning), so the tree velocity handed to Pinocchio is always consistent.
Because the leg *positions* are integrated like the mantle's, the loop
residual of a new state before :meth:`TreeDynamics.close_loops` re-closes it
(:meth:`TreeDynamics.loop_drift`) is what one integration step left behind.

The plant answers ``pin.constraintDynamics`` for the mantle's acceleration
and, from the same factorization, the mantle's response to the actuator
forces (the acceleration is affine in them).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..errors import URDFError
from ..machine.dynamics import PROXIMAL_ACCURACY, PROXIMAL_MAX_ITER, PROXIMAL_MU

try:  # the compiled loop closure (crusher_pin/_ext/closure.c)
    from .. import _compiled
except ImportError:  # pragma: no cover - no C compiler at install time
    _compiled = None

if TYPE_CHECKING:
    from ..machine.model import Crusher

#: Default Baumgarte gains (Kp [1/s²], Kd [1/s]): critically damped at 50 rad/s.
BAUMGARTE = (2500.0, 100.0)


def unit_quaternion(q: np.ndarray, start: int) -> tuple[float, float, float, float]:
    """(x, y, z, w) of the quaternion q[start:start+4], normalised."""
    x, y, z, w = q[start:start + 4]
    n = (x * x + y * y + z * z + w * w) ** 0.5
    return x / n, y / n, z / n, w / n


def quaternion_matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    """Rotation matrix of a unit quaternion (x, y, z, w)."""
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


class TreeDynamics:
    """Pinocchio's constrained dynamics of the crusher tree with its six loop constraints.

    ``baumgarte`` = (Kp, Kd) sets the drift corrector inside the constrained
    dynamics (None: off). ``evaluations`` counts constraintDynamics calls.
    """

    def __init__(self, crusher: Crusher, baumgarte: tuple[float, float] | None = BAUMGARTE,
                 backend: str | None = None) -> None:
        self.c = crusher
        self.backend = backend or crusher.backend  # of the closed-form leg closure
        self.model = crusher.model
        self.data = self.model.createData()
        self.cms, self.cds = crusher.chain.rigid_constraints(baumgarte)
        pin.initConstraintDynamics(self.model, self.data, self.cms, self.cds)
        self.prox = pin.ProximalSettings(PROXIMAL_ACCURACY, PROXIMAL_MU, PROXIMAL_MAX_ITER)
        self.nq, self.nv = self.model.nq, self.model.nv
        self.mq, self.mv = crusher.mantle_q.start, crusher.mantle_v.start
        if self.mq != self.nq - 7 or self.mv != self.nv - 6:
            raise URDFError("the plant expects the mantle free-flyer to be the last joint")
        nc = crusher.chain.n_constraints
        self._unit = np.zeros((nc + self.nv, 6))  # KKT right-hand sides of unit actuator forces
        self._unit[nc + crusher.actuator_v, np.arange(6)] = 1.0
        self._rows = slice(nc + self.mv, nc + self.nv)
        self._tau = np.zeros(self.nv)
        self._act = crusher.actuator_v
        self._leg_q, self._leg_v = crusher.leg_q.ravel(), crusher.leg_v.ravel()
        #: True when q and v hold the 18 leg joints first, in leg order (the compiled kernel's layout)
        self.standard_layout = bool(np.array_equal(self._leg_q, np.arange(18))
                                    and np.array_equal(self._leg_v, np.arange(18)))
        self.evaluations = 0

    # -- kinematics of the state ----------------------------------------------------------
    @property
    def unit_forces(self) -> np.ndarray:
        """The KKT right-hand sides of unit actuator forces (nc + nv, 6) (for ∂a/∂τ)."""
        return self._unit

    @property
    def mantle_rows(self) -> slice:
        """The mantle's rows in the factorization's solution."""
        return self._rows

    @property
    def actuator_indices(self) -> np.ndarray:
        """The six legs' actuated joints in the tree velocity v."""
        return self._act

    def pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(p, R): the mantle's position [m] and rotation in the base frame."""
        return q[self.mq:self.mq + 3], quaternion_matrix(*unit_quaternion(q, self.mq + 3))

    def tree_velocity(self, q: np.ndarray, vm: np.ndarray, R: np.ndarray) -> np.ndarray:
        """The tree velocity (nv,) of mantle twist vm with every leg rate from the loops."""
        _, rates = self.c.leg_closure(q[self.mq:self.mq + 3], R, R @ vm[:3], R @ vm[3:],
                                      backend=self.backend)
        v = np.empty(self.nv)
        v[self._leg_v] = rates.ravel()
        v[self.mv:] = vm
        return v

    def qdot(self, q: np.ndarray, v: np.ndarray, R: np.ndarray) -> np.ndarray:
        """dq/dt (nq,): legs q̇ = v, ṗ = R·v_lin, quaternion rate ½·q̂⊗(ω, 0) (q̂ = q/|q|)."""
        out = np.empty(self.nq)
        mq, mv = self.mq, self.mv
        out[:mq] = v[:mq]  # the legs come first in Pinocchio's order (checked at load)
        x, y, z, w = unit_quaternion(q, mq + 3)
        wx, wy, wz = v[mv + 3:mv + 6]
        out[mq:mq + 3] = R @ v[mv:mv + 3]
        out[mq + 3] = 0.5 * (w * wx + y * wz - z * wy)
        out[mq + 4] = 0.5 * (w * wy + z * wx - x * wz)
        out[mq + 5] = 0.5 * (w * wz + x * wy - y * wx)
        out[mq + 6] = -0.5 * (x * wx + y * wy + z * wz)
        return out

    # -- dynamics ---------------------------------------------------------------------------
    def acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
                     wrench: np.ndarray | None = None) -> np.ndarray:
        """The mantle's free-flyer acceleration (6,) [LOCAL] under actuator forces τ [N] and
        an optional wrench on the mantle at O1 [N, N·m, LOCAL]; keeps the factorization."""
        self.evaluations += 1
        self._tau[self._act] = tau
        self._tau[self.mv:] = 0.0 if wrench is None else wrench
        a = pin.constraintDynamics(self.model, self.data, q, v, self._tau, self.cms, self.cds,
                                   self.prox)
        return a[self.mv:]

    def response(self) -> np.ndarray:
        """∂a_m/∂τ (6, 6) at the configuration of the last :meth:`acceleration` call."""
        return self.data.constraint_chol.solve(self._unit)[self._rows]

    # -- the constraint manifold -------------------------------------------------------------
    def loop_drift(self, q: np.ndarray) -> float:
        """Largest loop-closure error of configuration q [m] (closed-form leg kinematics)."""
        return self.c.loop_drift(q, backend=self.backend)

    def close_loops(self, q: np.ndarray) -> tuple[np.ndarray, float]:
        """(q with the mantle's quaternion normalised and every leg re-closed on the mantle,
        the loop drift of q before that [m])."""
        if self.backend == "c" and self.standard_layout:
            out = np.empty(self.nq)
            drift = _compiled.close_loops(self.c.closure_geometry, q, out)
            return out, drift
        p, R = self.pose(q)
        drift = self.c.loop_drift(q, backend=self.backend, rotation=R)
        out = q.copy()
        out[self._leg_q] = self.c.leg_closure(p, R, backend=self.backend)[0].ravel()
        out[self.mq + 3:] = unit_quaternion(q, self.mq + 3)
        return out, drift
