"""The simulated machine: Pinocchio's constrained dynamics of the full tree, integrated.

State (q, v) of the whole tree (mantle free-flyer and 18 leg joints). Each
step is classical RK4 on q̇ = F(q)·v, v̇ = a(q, v, τ) with the quaternion
carried as four numbers (so the scheme is 4th order), Baumgarte stabilisation
inside the constrained dynamics, then a projection back onto the constraint
manifold by coordinate partitioning: the mantle's pose and twist are kept and
every leg is re-closed in closed form. The loop residual before projection
(the drift of one step) is what the plant reports.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .dynamics import PROXIMAL_ACCURACY, PROXIMAL_MAX_ITER, PROXIMAL_MU
from .errors import URDFError

if TYPE_CHECKING:
    from .model import Crusher

#: Default Baumgarte gains (Kp [1/s²], Kd [1/s]): critically damped at 50 rad/s.
BAUMGARTE = (2500.0, 100.0)

Forcing = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


class Plant:
    """RK4 integration of the crusher tree under its six loop constraints.

    ``forcing(t, q, v)`` returns the tree's generalized force (nv,) [N, N·m]:
    actuator forces on the prismatic joints plus any disturbance. With
    ``project=False`` only Baumgarte holds the loops closed.
    """

    def __init__(self, crusher: Crusher, baumgarte: tuple[float, float] | None = BAUMGARTE,
                 project: bool = True) -> None:
        self.c = crusher
        self.model = crusher.model
        self.data = self.model.createData()
        self.cms, self.cds = crusher.chain.rigid_constraints(baumgarte)
        pin.initConstraintDynamics(self.model, self.data, self.cms, self.cds)
        self.prox = pin.ProximalSettings(PROXIMAL_ACCURACY, PROXIMAL_MU, PROXIMAL_MAX_ITER)
        self.project = project
        self._mq, self._mv = crusher.mantle_q.start, crusher.mantle_v.start
        if self._mq != self.model.nq - 7 or self._mv != self.model.nv - 6:
            raise URDFError("the plant expects the mantle free-flyer to be the last joint")
        self.evaluations = 0

    def acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Tree acceleration (nv,) from ``pin.constraintDynamics``."""
        self.evaluations += 1
        return pin.constraintDynamics(self.model, self.data, q, v, tau, self.cms, self.cds,
                                      self.prox)

    def qdot(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """dq/dt (nq,): ṗ = R·v_lin, quaternion rate ½·q⊗(ω_local, 0), legs q̇ = v."""
        out = np.empty(self.model.nq)
        mq, mv = self._mq, self._mv
        out[:mq] = v[:mq]  # the legs come first in Pinocchio's order (checked at load)
        x, y, z, w = q[mq + 3:mq + 7]
        R = pin.Quaternion(w, x, y, z).matrix()
        vl, wl = v[mv:mv + 3], v[mv + 3:mv + 6]
        out[mq:mq + 3] = R @ vl
        out[mq + 3] = 0.5 * (w * wl[0] + y * wl[2] - z * wl[1])
        out[mq + 4] = 0.5 * (w * wl[1] + z * wl[0] - x * wl[2])
        out[mq + 5] = 0.5 * (w * wl[2] + x * wl[1] - y * wl[0])
        out[mq + 6] = -0.5 * (x * wl[0] + y * wl[1] + z * wl[2])
        return out

    def step(self, t: float, q: np.ndarray, v: np.ndarray, dt: float, forcing: Forcing):
        """One RK4 step of length dt [s]; returns (q, v, drift) with drift the loop
        residual [m] before projection."""
        f = self.acceleration
        k1q, k1v = self.qdot(q, v), f(q, v, forcing(t, q, v))
        q2, v2 = q + 0.5 * dt * k1q, v + 0.5 * dt * k1v
        k2q, k2v = self.qdot(q2, v2), f(q2, v2, forcing(t + 0.5 * dt, q2, v2))
        q3, v3 = q + 0.5 * dt * k2q, v + 0.5 * dt * k2v
        k3q, k3v = self.qdot(q3, v3), f(q3, v3, forcing(t + 0.5 * dt, q3, v3))
        q4, v4 = q + dt * k3q, v + dt * k3v
        k4q, k4v = self.qdot(q4, v4), f(q4, v4, forcing(t + dt, q4, v4))
        qn = q + (dt / 6.0) * (k1q + 2.0 * k2q + 2.0 * k3q + k4q)
        vn = v + (dt / 6.0) * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
        mq = self._mq
        qn[mq + 3:mq + 7] /= np.linalg.norm(qn[mq + 3:mq + 7])
        drift = self.c.loop_drift(qn)
        if self.project:
            qn, vn = self.projected(qn, vn)
        return qn, vn, drift

    def projected(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) moved onto the constraint manifold, keeping the mantle's pose and twist."""
        mq, mv = self._mq, self._mv
        x, y, z, w = q[mq + 3:mq + 7]
        R = pin.Quaternion(w, x, y, z).matrix()
        vm = v[mv:mv + 6]
        qp, vp = self.c._assemble(q[mq:mq + 3], R, R @ vm[:3], R @ vm[3:])
        return qp, vp
