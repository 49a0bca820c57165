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

from ..errors import CrusherError
from ..machine.rotations import (
    euler_moment,
    euler_rate_matrix,
    euler_rate_matrix_dot,
    euler_rates,
    matrix_rpy,
    rpy_matrix,
)

MUJOCO_MISSING = ("MuJoCo is not installed: checking or simulating the MJCF needs the extra "
                  "(pip install -e \".[mujoco]\")")


def import_mujoco():
    """The ``mujoco`` module, or a :class:`CrusherError` saying how to install it."""
    try:
        import mujoco
    except ImportError:
        raise CrusherError(MUJOCO_MISSING) from None
    return mujoco


class MujocoPlant:
    """A MuJoCo model of the crusher with our task coordinates.

    ``crusher`` supplies the closed-form leg closure (:meth:`Crusher.tree_state`) used to
    put MuJoCo into a state consistent with the loops; ``path`` is an MJCF file (default:
    generated from ``crusher.params`` in memory, meshes included) — or, with ``timestep``
    [s] or ``feedback=True``, the generated model at that step and with the six feedback
    actuators of ``simulate_mujoco(..., feedback="implicit")``.
    """

    def __init__(self, crusher, path: str | Path | None = None, timestep: float | None = None,
                 feedback: bool = False) -> None:
        mj = self.mj = import_mujoco()
        if path is not None and (timestep is not None or feedback):
            raise CrusherError("MujocoPlant: timestep and feedback make the model from the "
                               "parameters; they do not apply to a given MJCF path")
        if path is None:
            from ..machine.mjcf import TIMESTEP, generate_mjcf
            from ..machine.model_text import meshes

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
        pm = crusher.model
        # Pinocchio's leg joints (q and v indices) -> MuJoCo's (qpos and qvel indices)
        self._pin_q, self._mj_q, self._pin_v, self._mj_v = [], [], [], []
        for j in range(1, pm.njoints):
            name = pm.names[j]
            if name == "mantle_joint":
                continue
            k = jid[name]
            self._pin_q.append(pm.joints[j].idx_q)
            self._pin_v.append(pm.joints[j].idx_v)
            self._mj_q.append(m.jnt_qposadr[k])
            self._mj_v.append(m.jnt_dofadr[k])
        f = jid["mantle_joint"]
        self.fq, self.fv = m.jnt_qposadr[f], m.jnt_dofadr[f]
        self.body = mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, "mantle")
        self._R9 = np.empty(9)
        self.actuators = [mj.mj_name2id(m, mj.mjtObj.mjOBJ_ACTUATOR, f"leg{i}")
                          for i in range(1, 7)]
        fb = [mj.mj_name2id(m, mj.mjtObj.mjOBJ_ACTUATOR, f"fb{i}") for i in range(1, 7)]
        self.feedback = fb if all(k >= 0 for k in fb) else None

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
        q, v = c.configuration(X), c.velocity(X, Xd)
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
        """(X, Ẋ) of the mantle [m, rad, m/s, rad/s]."""
        d = self.data
        R = self.rotation()
        theta = matrix_rpy(R)
        X = np.concatenate([d.qpos[self.fq:self.fq + 3], theta])
        Xd = np.concatenate([d.qvel[self.fv:self.fv + 3],
                             euler_rates(theta, R @ d.qvel[self.fv + 3:self.fv + 6])])
        return X, Xd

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

    def set_softness(self, impedance: float | None = None, timeconst: float | None = None) -> None:
        """Change the loop equalities' impedance d (dmin = dmax) and time constant [s]."""
        m = self.model
        if impedance is not None:
            m.eq_solimp[:, 0] = impedance
            m.eq_solimp[:, 1] = impedance
        if timeconst is not None:
            m.eq_solref[:, 0] = timeconst


FEEDBACK = ("explicit", "implicit")


def simulate_mujoco(plant: MujocoPlant, config=None, progress: bool = False,
                    feedback: str = "explicit", **settings):
    """The closed loop of :func:`crusher_pin.simulate` with MuJoCo as the plant.

    Same controller (and its believed model), reference, disturbance and material load
    as :func:`crusher_pin.simulate` for ``config``/``settings``; the controller is
    evaluated at every MuJoCo step and its forces held over it (the loads too).
    ``feedback="implicit"`` (a plant made with ``feedback=True``) also hands the law's
    velocity tangent to MuJoCo's implicit integrator through six velocity actuators on the
    mantle (:meth:`MujocoPlant.set_feedback`): the stiff feedback is then integrated
    implicitly and far longer steps stay free of chatter. The
    recording interval ``dt`` must be a whole number of MuJoCo steps. Returns a
    :class:`SimulationResult` (``loop_drift`` and ``loop_residual``: the equalities'
    violation [m]; ``energy``: MuJoCo's kinetic + potential energy [J]).
    """
    import dataclasses
    import time

    from .result import SimulationResult
    from .simulation import (
        closed_side_record,
        material_load,
        plant_load,
        reference_and_controller,
        resolve_config,
    )

    cfg = resolve_config(config, **settings)
    if feedback not in FEEDBACK:
        raise CrusherError(f"feedback = {feedback!r}: choose from {', '.join(FEEDBACK)}")
    implicit = feedback == "implicit"
    if implicit and plant.feedback is None:
        raise CrusherError("feedback = 'implicit' needs the feedback actuators: make the plant "
                           "with MujocoPlant(crusher, feedback=True)")
    if cfg.control_rate is not None:
        raise CrusherError("simulate_mujoco evaluates the controller at every MuJoCo step: "
                           f"control_rate = {cfg.control_rate:g} Hz is not supported")
    c, h = plant.c, plant.timestep
    per = cfg.dt * cfg.record_every / h
    if abs(per - round(per)) > 1e-9 * per or round(per) < 1:
        raise CrusherError(f"the recording interval {cfg.dt * cfg.record_every:g} s is not a "
                           f"whole number of MuJoCo steps of {h:g} s")
    per, n = int(round(per)), int(round(cfg.duration / (cfg.dt * cfg.record_every)))
    traj, ctrl = reference_and_controller(cfg, c)
    bed = material_load(cfg, c, traj)
    load = plant_load(cfg, bed)
    X0 = c.params.home_pose if cfg.X0 is None else np.asarray(cfg.X0, dtype=float)
    V0 = np.zeros(6) if cfg.Xd0 is None else np.asarray(cfg.Xd0, dtype=float)
    plant.set_state(X0, V0)
    m, d, mj = plant.model, plant.data, plant.mj
    m.opt.enableflags |= mj.mjtEnableBit.mjENBL_ENERGY
    rec = {k: np.zeros((n + 1, 6)) for k in ("X", "Xd", "tau", "legs", "rates", "load")}
    t_rec, viol, energy = np.zeros(n + 1), np.zeros(n + 1), np.zeros(n + 1)
    lq = [plant._mj_q[3 * i + 2] for i in range(6)]
    lv = [plant._mj_v[3 * i + 2] for i in range(6)]
    t0 = time.perf_counter()
    for j in range(n + 1):
        for k in range(per if j else 0):
            t = ((j - 1) * per + k) * h
            X, Xd = plant.task_state()
            if implicit:
                tau, _, dtau_dXd = ctrl.linearize(t, X, Xd, traj(t))
                plant.set_feedback(X, Xd, c.jacobian(X).T @ dtau_dXd)
            else:
                tau = ctrl(t, X, Xd, traj(t))
            plant.step(tau, None if load is None else load(t, X, Xd), X)
        t = j * per * h
        X, Xd = plant.task_state()
        viol[j] = plant.loop_violation()
        if not (np.all(np.isfinite(X)) and viol[j] < 1e-3):
            raise CrusherError(f"the MuJoCo run diverged at t = {t:.4g} s")
        rec["X"][j], rec["Xd"][j], rec["tau"][j] = X, Xd, ctrl(t, X, Xd, traj(t))
        rec["legs"][j], rec["rates"][j] = d.qpos[lq], d.qvel[lv]
        if load is not None:
            rec["load"][j] = load(t, X, Xd)
        t_rec[j] = t
        mj.mj_forward(m, d)
        energy[j] = d.energy.sum()
        if progress and j % max(1, n // 10) == 0:
            print(f"mujoco {cfg.controller}/{cfg.scenario} t = {t:.2f} s", flush=True)
    wall = time.perf_counter() - t0
    Xr, Xdr, _ = traj(t_rec)
    meta = dataclasses.asdict(cfg)
    meta.update(engine="mujoco", timestep=h, wall_time=wall, steps=n * per, feedback=feedback)
    return SimulationResult(t=t_rec, X=rec["X"], Xd=rec["Xd"], X_d=Xr, Xd_d=Xdr, tau=rec["tau"],
                            leg_lengths=rec["legs"], loop_residual=viol, loop_drift=viol,
                            energy=energy, leg_rates=rec["rates"], external_load=rec["load"],
                            meta=meta,
                            css=None if bed is None else closed_side_record(c.params.chamber,
                                                                            rec["X"], Xr))


__all__ = ["MUJOCO_MISSING", "MujocoPlant", "import_mujoco", "simulate_mujoco"]
