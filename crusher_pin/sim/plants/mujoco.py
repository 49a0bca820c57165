"""The generated MJCF as a plant: set a task state, read the mantle's motion (needs ``mujoco``).

:class:`MujocoPlant` maps between our task coordinates X = (x, y, z, α, β, γ)
(docs/lagrange.md, Coordinates) and MuJoCo's state, so that the same controllers, poses and
forces drive either engine:

- qpos: the mantle's free joint is (position, quaternion w-x-y-z) in base axes, the legs'
  joints are the URDF's (hinge angles [rad], leg length [m]), looked up by name;
- qvel: MuJoCo's free joint takes the linear velocity in base axes and the angular
  velocity in the mantle's axes (Pinocchio's free flyer: both in the mantle's axes);
- a generalized force d on X (the paper's disturbance, docs/robust_control.md, Plant) is the force d[:3] at
  the mantle frame's origin O1 and the moment E⁻ᵀ·d[3:] (base axes), applied with
  ``mj_applyFT``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import CrusherError
from ...machine.mjcf import TIMESTEP  # noqa: F401 - the default step, for make_plant
from ...machine.rotations import (
    angles_and_rates,
    euler_moment,
    euler_rate_matrix,
    euler_rate_matrix_dot,
    euler_rates,
    rpy_matrix,
)
from .fixed import FixedStepPlant, elastic_start, leg_joint_map

MUJOCO_MISSING = ("MuJoCo is not installed: the MuJoCo engine, checking or simulating the MJCF "
                  "need the extra (pip install \"crusher-pin[mujoco]\"; from a clone "
                  "pip install -e \".[mujoco]\")")


def import_mujoco():
    """The ``mujoco`` module, or a :class:`CrusherError` saying how to install it."""
    try:
        import mujoco
    except ImportError:
        raise CrusherError(MUJOCO_MISSING) from None
    return mujoco


class MujocoPlant(FixedStepPlant):
    """A MuJoCo model of the crusher with our task coordinates, a :class:`Plant` of the one
    loop (:class:`~.fixed.FixedStepPlant`).

    ``crusher`` supplies the closed-form leg closure (:meth:`Crusher.tree_state`) used to
    put MuJoCo into a state consistent with the loops; ``path`` is an MJCF file (default:
    generated from ``crusher.params`` in memory, meshes included) — or, with ``timestep``
    [s] or ``feedback=True``, the generated model at that step and with the six feedback
    actuators of ``simulate_mujoco(..., feedback="implicit")``. The legs' force ranges of
    the MJCF are lifted: the rating is the loop's to enforce (``actuator_limits``), as on every
    engine.
    """

    def __init__(self, crusher, path: str | Path | None = None, timestep: float | None = None,
                 feedback: bool = False) -> None:
        mj = self.mj = import_mujoco()
        if path is not None and (timestep is not None or feedback):
            raise CrusherError("MujocoPlant: timestep and feedback make the model from the "
                               "parameters; they do not apply to a given MJCF path")
        if path is None:
            from ...machine.mjcf import TIMESTEP, generate_mjcf
            from ...machine.model_text import meshes

            assets = {k: v.encode() for k, v in meshes(crusher.params).items()}
            text = generate_mjcf(crusher.params, timestep=timestep or TIMESTEP,
                                 feedback=feedback)
            self.model = mj.MjModel.from_xml_string(text, assets)
        else:
            self.model = mj.MjModel.from_xml_path(str(path))
        self.data = mj.MjData(self.model)
        self.c = crusher
        m = self.model
        jid = {mj.mj_id2name(m, mj.mjtObj.mjOBJ_JOINT, j): j for j in range(m.njnt)}
        # Pinocchio's leg joints (q and v indices) -> MuJoCo's (qpos and qvel indices)
        self._pin_q, self._mj_q, self._pin_v, self._mj_v = leg_joint_map(
            crusher, lambda name: (m.jnt_qposadr[jid[name]], m.jnt_dofadr[jid[name]]))
        f = jid["mantle_joint"]
        self.fq, self.fv = m.jnt_qposadr[f], m.jnt_dofadr[f]
        self.body = mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, "mantle")
        self._R9 = np.empty(9)
        self.actuators = [mj.mj_name2id(m, mj.mjtObj.mjOBJ_ACTUATOR, f"leg{i}")
                          for i in range(1, 7)]
        # the legs' rating is the loop's to enforce (actuator_limits, before any engine), so
        # MuJoCo does not clip the forces on its own: the MJCF's ranges are for its users
        m.actuator_ctrllimited[self.actuators] = 0
        m.actuator_forcelimited[self.actuators] = 0
        fb = [mj.mj_name2id(m, mj.mjtObj.mjOBJ_ACTUATOR, f"fb{i}") for i in range(1, 7)]
        self.feedback = fb if all(k >= 0 for k in fb) else None
        def slides(name):  # (qpos, qvel) addresses of leg i's joint ``name``
            ids = [jid[f"leg{i}_{name}"] for i in range(1, 7)]
            return [m.jnt_qposadr[j] for j in ids], [m.jnt_dofadr[j] for j in ids]

        self._lq, self._lv = slides("actuator")  # the drives' slides (the legs, if rigid)
        # the elastic machine: the leg springs in series (a leg's length is drive + spring)
        self._sq, self._sv = slides("spring") if "leg1_spring" in jid else (None, None)
        self.encoder_side = "leg"  # what sense() reads on an elastic machine (make_plant sets it)
        m.opt.enableflags |= mj.mjtEnableBit.mjENBL_ENERGY
        self.implicit_feedback = False  # hand the law's velocity tangent to MuJoCo (below)

    def set_feedback(self, X: np.ndarray, Xd: np.ndarray, dF_dXd: np.ndarray) -> np.ndarray:
        """Hand the feedback's velocity tangent to MuJoCo's implicit integrator: with
        twist = T·Ẋ in the mantle frame (T = diag(Rᵀ, Rᵀ·E)), the wrench tangent
        W = T⁻ᵀ·(∂F/∂Ẋ)·T⁻¹ is symmetrised and its damping part −W = Σ λ_i·e_i·e_iᵀ (λ_i > 0)
        becomes six velocity actuators along e_i with gain λ_i and target e_iᵀ·twist (no force
        at the current state: the caller's legs supply the law's force itself). Returns the
        eigenvalues λ (the negative ones, a non-damping part, are left to the legs)."""
        R = rpy_matrix(np.asarray(X[3:], dtype=float))
        T = np.zeros((6, 6))
        T[:3, :3] = R.T
        T[3:, 3:] = R.T @ euler_rate_matrix(np.asarray(X[3:], dtype=float))
        Ti = np.linalg.inv(T)
        W = Ti.T @ dF_dXd @ Ti
        lam, vec = np.linalg.eigh(-0.5 * (W + W.T))
        twist = T @ np.asarray(Xd, dtype=float)
        m, d = self.model, self.data
        for k, i in enumerate(self.feedback):
            gain = max(float(lam[k]), 0.0)
            m.actuator_gear[i] = vec[:, k]
            m.actuator_gainprm[i, 0] = gain
            m.actuator_biasprm[i, 2] = -gain
            d.ctrl[i] = float(vec[:, k] @ twist)
        return lam

    @property
    def timestep(self) -> float:
        """The integration step [s]."""
        return float(self.model.opt.timestep)

    def set_state(self, X: np.ndarray, Xd: np.ndarray, t: float = 0.0) -> None:
        """Put MuJoCo at pose X and rate Ẋ with every leg closed on the mantle (loops exact)."""
        c, d = self.c, self.data
        if c.elastic is None:
            q, v = c.configuration(X), c.velocity(X, Xd)
        else:  # at the springs' static equilibrium, the drives moving with the legs
            q, v = elastic_start(c, np.asarray(X, dtype=float), np.asarray(Xd, dtype=float))
        R = rpy_matrix(np.asarray(X[3:], dtype=float))
        qm = q[c.mantle_q]
        d.qpos[self.fq:self.fq + 3] = qm[:3]
        d.qpos[self.fq + 3:self.fq + 7] = [qm[6], qm[3], qm[4], qm[5]]
        vm = v[c.mantle_v]
        d.qvel[self.fv:self.fv + 3] = R @ vm[:3]
        d.qvel[self.fv + 3:self.fv + 6] = vm[3:]
        d.qpos[self._mj_q] = q[self._pin_q]
        d.qvel[self._mj_v] = v[self._pin_v]
        d.qacc_warmstart[:] = 0.0
        d.time = t

    def rotation(self) -> np.ndarray:
        """The mantle's rotation matrix (3, 3), mantle to base axes."""
        quat = self.data.qpos[self.fq + 3:self.fq + 7]
        self.mj.mju_quat2Mat(self._R9, quat / np.sqrt(quat @ quat))
        return self._R9.reshape(3, 3).copy()

    def task_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(X, Ẋ) of the mantle [m, rad, m/s, rad/s]: the free joint's unit quaternion to its
        rotation matrix and its body-frame angular velocity to base axes, then
        :func:`angles_and_rates` (scalar arithmetic: it runs at every MuJoCo step)."""
        f, v = self.fq, self.fv
        px, py, pz, w, x, y, z = self.data.qpos[f:f + 7].tolist()
        vx, vy, vz, ox, oy, oz = self.data.qvel[v:v + 6].tolist()
        s = 2.0 / (w * w + x * x + y * y + z * z)
        R = (1.0 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y),
             s * (x * y + w * z), 1.0 - s * (x * x + z * z), s * (y * z - w * x),
             s * (x * z - w * y), s * (y * z + w * x), 1.0 - s * (x * x + y * y))
        omega = (R[0] * ox + R[1] * oy + R[2] * oz, R[3] * ox + R[4] * oy + R[5] * oz,
                 R[6] * ox + R[7] * oy + R[8] * oz)
        a, b, g, ad, bd, gd = angles_and_rates(R, omega)
        return np.array([px, py, pz, a, b, g]), np.array([vx, vy, vz, ad, bd, gd])

    def task_acceleration(self) -> np.ndarray:
        """Ẍ [m/s², rad/s²] from MuJoCo's last qacc (after :meth:`forward` or a step)."""
        d = self.data
        R = self.rotation()
        X, Xd = self.task_state()
        omega_dot = R @ d.qacc[self.fv + 3:self.fv + 6]
        thdd = euler_rates(X[3:], omega_dot - euler_rate_matrix_dot(X[3:], Xd[3:]) @ Xd[3:])
        return np.concatenate([d.qacc[self.fv:self.fv + 3], thdd])

    def apply(self, tau: np.ndarray, disturbance: np.ndarray | None = None,
              X: np.ndarray | None = None) -> None:
        """Set the six actuator forces τ [N] and an optional generalized force on X (the
        current pose ``X`` when the caller has it)."""
        d = self.data
        d.ctrl[self.actuators] = tau
        d.qfrc_applied[:] = 0.0
        if disturbance is not None:
            X = self.task_state()[0] if X is None else X
            moment = euler_moment(X[3:], np.asarray(disturbance[3:], dtype=float))
            self.mj.mj_applyFT(self.model, d, np.array(disturbance[:3], dtype=float), moment,
                               d.qpos[self.fq:self.fq + 3].copy(), self.body, d.qfrc_applied)

    def forward(self, tau: np.ndarray, disturbance: np.ndarray | None = None) -> np.ndarray:
        """Ẍ under τ (and a disturbance) at the current state, without stepping."""
        self.apply(tau, disturbance)
        self.mj.mj_forward(self.model, self.data)
        return self.task_acceleration()

    def step(self, tau: np.ndarray, disturbance: np.ndarray | None = None,
             X: np.ndarray | None = None) -> None:
        """Advance one time step with τ (and a disturbance) held over it; ``X`` as in
        :meth:`apply`."""
        self.apply(tau, disturbance, X)
        self.mj.mj_step(self.model, self.data)

    def loop_violation(self) -> float:
        """Largest distance between a rod's top and its mantle anchor [m]."""
        self.mj.mj_kinematics(self.model, self.data)
        gap = 0.0
        for i in range(1, 7):
            a = self.data.site(f"leg{i}_top").xpos - self.data.site(f"leg{i}_anchor").xpos
            gap = max(gap, float(np.abs(a).max()))
        return gap

    # -- the one loop's plant (FixedStepPlant's hooks) ----------------------------------------
    engine = "mujoco"
    scheme = "implicitfast"

    def use_implicit_feedback(self, on: bool = True) -> None:
        """Integrate the continuous law's velocity feedback implicitly in MuJoCo
        (:meth:`set_feedback` at every step; a plant made with ``feedback=True``)."""
        if on and self.feedback is None:
            raise CrusherError("implicit feedback needs the feedback actuators: make the plant "
                               "with MujocoPlant(crusher, feedback=True)")
        self.implicit_feedback = bool(on)

    def _state(self, X, Xd, t: float) -> None:
        self.set_state(X, Xd, t)

    _step = step  # the hook is the public step itself (one call less at every step)

    def _legs(self):
        d = self.data
        if self._sq is None:
            return d.qpos[self._lq].copy(), d.qvel[self._lv].copy()
        return (d.qpos[self._lq] + d.qpos[self._sq], d.qvel[self._lv] + d.qvel[self._sv])

    def sense(self, encoders: bool):  # noqa: D102 - the encoders' side of the springs
        if self._sq is None or self.encoder_side == "leg":
            return super().sense(encoders)
        drives = self.data.qpos[self._lq].copy()
        if encoders:
            return None, None, drives
        X, Xd = self.task_state()
        return X, Xd, lambda: drives

    def _finite(self) -> bool:
        d = self.data
        return bool(np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel)))

    def _energy(self) -> float:
        self.mj.mj_forward(self.model, self.data)
        return float(self.data.energy.sum())

    def _feedback(self, X, Xd, dtau_dXd) -> None:
        self.set_feedback(X, Xd, self.c.jacobian(X).T @ dtau_dXd)

    def set_softness(self, impedance: float | None = None, timeconst: float | None = None) -> None:
        """Change the loop equalities' impedance d (dmin = dmax) and time constant [s]."""
        m = self.model
        if impedance is not None:
            m.eq_solimp[:, 0] = impedance
            m.eq_solimp[:, 1] = impedance
        if timeconst is not None:
            m.eq_solref[:, 0] = timeconst



__all__ = ["MUJOCO_MISSING", "MujocoPlant", "TIMESTEP", "import_mujoco"]
