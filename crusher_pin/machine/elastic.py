"""The elastic machine: leg springs in series with the drives and compliant mantle hinges, as
freedoms of the Pinocchio tree (docs/elasticity.md).

A compliant leg is its drive (the prismatic ``leg{i}_actuator``, its coordinate u_i the drive's
length [m], the drive-side mass ``drive_mass`` on it as Pinocchio's armature) in series with a
passive prismatic ``leg{i}_spring`` (deflection s_i = l_i − u_i [m], force −k·s − d·ṡ on the rod);
a compliant hinge is a socket on the mantle on three passive prismatic freedoms
``leg{i}_socket_{x,y,z}`` (deflection δ_i [m] in the mantle frame, force −k_h·δ − d_h·δ̇). The
loops stay Pinocchio's rigid constraints, now closing each rod on its socket.

The elastic coordinates e = (u (6) with leg springs, δ (18) with hinge springs, leg by leg)
and their rates ė join the mantle's pose X: the machine's state is (X, e, Ẋ, ė). Everything
else in the tree (hinge angles, leg lengths, spring deflections) follows in closed form.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..errors import ConfigurationError
from .kinematics import as_vector
from .rotations import euler_rate_matrix, rpy_matrix

if TYPE_CHECKING:
    from .model import Crusher


class ElasticMachine:
    """The compliant freedoms of a :class:`~crusher_pin.machine.model.Crusher` built from
    elastic parameters, and its dynamics in the coordinates (X, e).

    Attributes: ``legs``/``hinges`` (which compliance there is), ``n`` (the number of elastic
    coordinates), ``names`` (one a coordinate), ``spring_q``/``spring_v`` (6,) and
    ``socket_q``/``socket_v`` (6, 3) tree indices, ``leg_stiffness``/``leg_damping``/
    ``hinge_stiffness``/``hinge_damping`` (6,) [N/m, N·s/m], ``drive_mass`` [kg].
    """

    def __init__(self, crusher: Crusher) -> None:
        c, p, model = crusher, crusher.params, crusher.model
        self.c = c
        self.legs, self.hinges = p.leg_stiffness is not None, p.hinge_stiffness is not None
        self.names: list[str] = []
        if self.legs:
            ids = [model.getJointId(f"leg{i}_spring") for i in range(1, 7)]
            self.spring_q = np.array([model.idx_qs[j] for j in ids])
            self.spring_v = np.array([model.idx_vs[j] for j in ids])
            self.leg_stiffness = np.array(p.leg_stiffness)
            self.leg_damping = np.array(p.leg_damping or (0.0,) * 6)
            self.drive_mass = p.drive_mass
            model.armature[c.actuator_v] = p.drive_mass  # the drive side moves along u only
            self.names += [f"leg{i}_drive" for i in range(1, 7)]
        if self.hinges:
            ids = np.array([[model.getJointId(f"leg{i}_socket_{a}") for a in "xyz"]
                            for i in range(1, 7)])
            self.socket_q = np.array([[model.idx_qs[int(j)] for j in row] for row in ids])
            self.socket_v = np.array([[model.idx_vs[int(j)] for j in row] for row in ids])
            self.hinge_stiffness = np.array(p.hinge_stiffness)
            self.hinge_damping = np.array(p.hinge_damping or (0.0,) * 6)
            self.names += [f"leg{i}_socket_{a}" for i in range(1, 7) for a in "xyz"]
        self.n = len(self.names)
        self._n_u = 6 if self.legs else 0

    # -- state ---------------------------------------------------------------------------
    def split(self, e: np.ndarray) -> tuple[np.ndarray | None, np.ndarray]:
        """(u (6,) or None, δ (6, 3)) of elastic coordinates e."""
        u = e[:6] if self.legs else None
        delta = e[self._n_u:].reshape(6, 3) if self.hinges else np.zeros((6, 3))
        return u, delta

    def rest(self, X: np.ndarray) -> np.ndarray:
        """The elastic coordinates with every spring at its free length at pose X (u = l)."""
        X = as_vector(X, 6, "X")
        parts = [self.c.leg_lengths(X)] if self.legs else []
        if self.hinges:
            parts.append(np.zeros(18))
        return np.concatenate(parts)

    def tree_state(self, p, R, pd=None, omega=None, e=None, ed=None):
        """(q, v) of the tree for the mantle's position p, rotation R (its velocity ṗ, angular
        velocity ω in base axes) and elastic coordinates e with rates ė (default: every spring
        at its free length, at rest relative to the mantle); v is None without ṗ and ω."""
        c = self.c
        if e is None:
            Ra0 = c.geometry.mantle_points @ R.T
            l0 = np.linalg.norm(p + Ra0 - c.geometry.base_points, axis=1)
            e = np.concatenate(([l0] if self.legs else []) + ([np.zeros(18)] if self.hinges
                                                               else []))
        if ed is None:
            ed = np.zeros(self.n)
        u, delta = self.split(e)
        Ra = (c.geometry.mantle_points + delta) @ R.T
        tips = p + Ra
        tip_rates = None
        if pd is not None:
            wx = (omega @ c._skew_basis).reshape(3, 3)
            _, delta_d = self.split(ed)
            tip_rates = pd + Ra @ wx.T + delta_d @ R.T
        legs, rates = c.closure_from_tips(tips, tip_rates)
        q, v = c.assemble(p, R, pd, omega, legs, rates)
        if self.legs:
            q[c.leg_q[:, 2]] = u
            q[self.spring_q] = legs[:, 2] - u
        if self.hinges:
            q[self.socket_q] = delta
        if pd is None:
            return q, None
        if self.legs:
            ud = ed[:6]
            v[c.leg_v[:, 2]] = ud
            v[self.spring_v] = rates[:, 2] - ud
        if self.hinges:
            v[self.socket_v] = ed[self._n_u:].reshape(6, 3)
        return q, v

    def state(self, X, Xd, e, ed):
        """(q, v, R) of the tree at the machine's state (X, Ẋ, e, ė)."""
        X, Xd = as_vector(X, 6, "X"), as_vector(Xd, 6, "Xd")
        e, ed = as_vector(e, self.n, "e"), as_vector(ed, self.n, "ed")
        R = rpy_matrix(X[3:])
        q, v = self.tree_state(X[:3], R, Xd[:3], euler_rate_matrix(X[3:]) @ Xd[3:], e, ed)
        return q, v, R

    def leg_lengths(self, X: np.ndarray, e: np.ndarray) -> np.ndarray:
        """(6,) hinge-to-hinge leg lengths l [m] (what a linear scale on the leg reads)."""
        q, _, _ = self.state(X, np.zeros(6), e, np.zeros(self.n))
        out = q[self.c.leg_q[:, 2]]
        return out + q[self.spring_q] if self.legs else out

    def drive_lengths(self, X: np.ndarray, e: np.ndarray) -> np.ndarray:
        """(6,) the drives' lengths [m] (what a motor encoder reads): u, or l with rigid legs."""
        if self.legs:
            return as_vector(e, self.n, "e")[:6].copy()
        return self.leg_lengths(X, e)

    # -- forces and dynamics --------------------------------------------------------------
    def spring_forces(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Tree generalized force (nv,) of the springs and dampers at (q, v) [N]."""
        out = np.zeros(self.c.model.nv)
        if self.legs:
            out[self.spring_v] = (-self.leg_stiffness * q[self.spring_q]
                                  - self.leg_damping * v[self.spring_v])
        if self.hinges:
            out[self.socket_v] = (-self.hinge_stiffness[:, None] * q[self.socket_q]
                                  - self.hinge_damping[:, None] * v[self.socket_v])
        return out

    def forward(self, X, Xd, e, ed, tau, disturbance=None):
        """(Ẍ (6,), ë (n,)): the machine's accelerations under the drives' forces τ [N] and an
        optional generalized force on X [N, N·m], by Pinocchio's constrained dynamics."""
        tau = as_vector(tau, 6, "tau")
        dist = None if disturbance is None else as_vector(disturbance, 6, "disturbance")
        q, v, R = self.state(X, Xd, e, ed)
        dyn = self.c.dynamics
        a = dyn.tree_forward(q, v, dyn.actuation(tau, R, X[3:], dist) + self.spring_forces(q, v))
        Xdd = dyn.task_acceleration(np.asarray(X, float), np.asarray(Xd, float), R, v, a)
        parts = [a[self.c.actuator_v]] if self.legs else []
        if self.hinges:
            parts.append(a[self.socket_v].ravel())
        return Xdd, np.concatenate(parts)

    def energy(self, X, Xd, e, ed) -> tuple[float, float, float]:
        """(kinetic, gravitational, elastic) energy of the machine's state [J]."""
        q, v, _ = self.state(X, Xd, e, ed)
        kin, grav = self.c.energy(q, v)
        el = 0.0
        if self.legs:
            el += 0.5 * float(self.leg_stiffness @ q[self.spring_q] ** 2)
        if self.hinges:
            el += 0.5 * float(self.hinge_stiffness @ (q[self.socket_q] ** 2).sum(axis=1))
        return kin, grav, el


def rigid_only(crusher: Crusher, what: str) -> None:
    """Raise :class:`ConfigurationError` when ``crusher`` is elastic: ``what`` is a rigid-body
    answer (in X alone) that the elastic machine does not have."""
    if crusher.elastic is not None:
        raise ConfigurationError(
            f"{what} is the rigid machine's (a function of X alone); this crusher is elastic "
            f"({6 + crusher.elastic.n} freedoms): use crusher.elastic.forward(X, Xd, e, ed, tau)")
