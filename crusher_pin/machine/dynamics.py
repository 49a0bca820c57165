"""Closed-chain dynamics of the crusher solved by Pinocchio.

Forward dynamics uses ``pin.constraintDynamics`` with the six 3-D loop
constraints (containers built once); inverse dynamics solves
``[S  Jcᵀ]·[τ; λ] = rnea(q, v, a)`` for the actuator forces τ and the loop
forces λ; the task-space M, C·Ẋ and G are the tree's projected on the
6-dimensional constraint manifold by v = T(X)·Ẋ (docs/integration.md).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .rotations import (
    euler_moment,
    euler_rate_matrix,
    euler_rate_matrix_dot,
    euler_rates,
    rpy_matrix,
)

if TYPE_CHECKING:
    from .model import Crusher

#: Proximal settings for constraintDynamics: absolute accuracy, mu > 0 (docs/integration.md), iterations.
PROXIMAL_ACCURACY = 1e-13
PROXIMAL_MU = 1e-10
PROXIMAL_MAX_ITER = 10


def disturbance_wrench(R: np.ndarray, theta: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Free-flyer generalized force (LOCAL frame at O1) of a generalized force d on X.

    d = (f, Eᵀ·m): f the force [N] and m the moment [N·m] in base axes, so the
    wrench is (f, E⁻ᵀ·d_rot), expressed in the mantle frame.
    """
    return np.concatenate([d[:3] @ R, euler_moment(theta, d[3:]) @ R])


class TreeDynamics:
    """Pinocchio dynamics of the crusher tree with its loop constraints."""

    def __init__(self, crusher: Crusher) -> None:
        self.c = crusher
        self.model, self.data = crusher.model, crusher.data
        self.cms, self.cds = crusher.chain.rigid_models, crusher.chain.rigid_datas
        pin.initConstraintDynamics(self.model, self.data, self.cms, self.cds)
        self.prox = pin.ProximalSettings(PROXIMAL_ACCURACY, PROXIMAL_MU, PROXIMAL_MAX_ITER)
        nv = self.model.nv
        self._S = np.zeros((nv, 6))
        self._S[crusher.actuator_v, np.arange(6)] = 1.0
        self._tau = np.zeros(nv)

    # -- tree level (the simulator's plant) -----------------------------------
    def tree_forward(self, q: np.ndarray, v: np.ndarray, tau_tree: np.ndarray) -> np.ndarray:
        """Tree acceleration a (nv,) under the loop constraints; forces in ``data.lambda_c``."""
        return pin.constraintDynamics(self.model, self.data, q, v, tau_tree, self.cms, self.cds,
                                      self.prox)

    def loop_forces(self) -> np.ndarray:
        """(6, 3) loop-closure forces of the last :meth:`tree_forward` call [N] (LOCAL)."""
        return self.data.lambda_c.reshape(6, 3).copy()

    def actuation(self, tau: np.ndarray, R: np.ndarray | None = None,
                  theta: np.ndarray | None = None,
                  disturbance: np.ndarray | None = None) -> np.ndarray:
        """Tree generalized force (nv,) of actuator forces τ [N] and a task disturbance
        (which needs the mantle rotation R and its angles Θ)."""
        out = np.zeros(self.model.nv)
        out[self.c.actuator_v] = tau
        if disturbance is not None:
            out[self.c.mantle_v] = disturbance_wrench(R, theta, disturbance)
        return out

    # -- task level ------------------------------------------------------------
    def task_acceleration(self, X, Xd, R, v, a) -> np.ndarray:
        """Ẍ from the free-flyer's LOCAL velocity and acceleration."""
        vm, am = v[self.c.mantle_v], a[self.c.mantle_v]
        w, u = vm[3:], vm[:3]
        cor = np.array([w[1] * u[2] - w[2] * u[1], w[2] * u[0] - w[0] * u[2],
                        w[0] * u[1] - w[1] * u[0]])
        pdd = R @ (am[:3] + cor)
        omega_dot = R @ am[3:]
        thdd = euler_rates(X[3:], omega_dot - euler_rate_matrix_dot(X[3:], Xd[3:]) @ Xd[3:])
        return np.concatenate([pdd, thdd])

    def forward(self, X, Xd, tau, disturbance=None) -> np.ndarray:
        """Ẍ for actuator forces τ (and an optional task disturbance) at (X, Ẋ)."""
        R = rpy_matrix(X[3:])
        q, v = self.c.tree_state(X[:3], R, Xd[:3], euler_rate_matrix(X[3:]) @ Xd[3:])
        a = self.tree_forward(q, v, self.actuation(tau, R, X[3:], disturbance))
        return self.task_acceleration(X, Xd, R, v, a)

    def _tree_state(self, X, Xd):
        R = rpy_matrix(X[3:])
        return (R, *self.c.tree_state(X[:3], R, Xd[:3], euler_rate_matrix(X[3:]) @ Xd[3:]))

    def tree_acceleration(self, X, Xd, Xdd, R, q, v) -> tuple[np.ndarray, np.ndarray]:
        """(a, Jc): tree acceleration consistent with the loops for Ẍ, and the constraint Jacobian."""
        c = self.c
        vm = v[c.mantle_v]
        E, Ed = euler_rate_matrix(X[3:]), euler_rate_matrix_dot(X[3:], Xd[3:])
        a = np.zeros(self.model.nv)
        a[c.mantle_v] = np.concatenate([
            R.T @ Xdd[:3] - np.cross(vm[3:], vm[:3]),
            R.T @ (E @ Xdd[3:] + Ed @ Xd[3:]),
        ])
        _, _, drift = c.chain.constraint_errors(q, v, a)
        Jc = c.chain.constraint_jacobian(q)
        a[c.legs_v] = -np.linalg.solve(Jc[:, c.legs_v], drift)
        return a, Jc

    def inverse(self, X, Xd, Xdd, disturbance=None) -> np.ndarray:
        """Actuator forces τ [N] producing Ẍ at (X, Ẋ) with an optional generalized force on
        X acting too, with the loop forces solved alongside."""
        R, q, v = self._tree_state(X, Xd)
        a, Jc = self.tree_acceleration(X, Xd, Xdd, R, q, v)
        rhs = pin.rnea(self.model, self.data, q, v, a)
        if disturbance is not None:
            rhs = rhs - self.actuation(np.zeros(6), R, X[3:], disturbance)
        sol = np.linalg.solve(np.hstack([self._S, Jc.T]), rhs)
        return sol[:6]

    def projection(self, X, R, q, Jc=None) -> np.ndarray:
        """T (nv, 6) with v = T·Ẋ on the constraint manifold."""
        c = self.c
        if Jc is None:
            Jc = c.chain.constraint_jacobian(q)
        T = np.zeros((self.model.nv, 6))
        T[c.mantle_v.start:c.mantle_v.start + 3, :3] = R.T
        T[c.mantle_v.start + 3:c.mantle_v.stop, 3:] = R.T @ euler_rate_matrix(X[3:])
        T[c.legs_v] = -np.linalg.solve(Jc[:, c.legs_v], Jc[:, c.mantle_v] @ T[c.mantle_v])
        return T

    def task_space(self, X, Xd):
        """(M, C·Ẋ, G, J) projected from the tree (see :meth:`Crusher.task_dynamics`)."""
        R, q, v = self._tree_state(X, Xd)
        a0, Jc = self.tree_acceleration(X, Xd, np.zeros(6), R, q, v)
        T = self.projection(X, R, q, Jc)
        Mt = pin.crba(self.model, self.data, q)
        Mt = np.triu(Mt) + np.triu(Mt, 1).T
        g = pin.computeGeneralizedGravity(self.model, self.data, q)
        cv = pin.rnea(self.model, self.data, q, v, a0) - g
        return T.T @ Mt @ T, T.T @ cv, T.T @ g, T[self.c.actuator_v]
