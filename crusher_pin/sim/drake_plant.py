"""The Drake export as a plant: set a task state, read the mantle's motion, and run our
controllers on Drake's discrete SAP plant (needs ``drake``, the ``[drake]`` extra).

:class:`DrakePlant` maps our task coordinates X = (x, y, z, α, β, γ) to Drake's state: the
mantle's floating joint is its pose in the world (the base frame) and its spatial velocity
(ω and the origin's velocity, world axes); the legs' joints are the URDF's, looked up by name.
A generalized force d on X (the paper's disturbance) is the force d[:3] at the mantle frame's
origin O1 and the moment E⁻ᵀ·d[3:] (world axes), an externally applied spatial force.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from ..errors import CrusherError
from ..machine.rotations import euler_moment, euler_rate_matrix, euler_rates, matrix_rpy, rpy_matrix

DRAKE_MISSING = ("Drake is not installed: checking or simulating the Drake export needs the "
                 "extra (pip install -e \".[drake]\")")
TIMESTEP = 1e-4  # [s] the default SAP step


def import_drake():
    """pydrake's multibody modules, or a :class:`CrusherError` saying how to install it."""
    try:
        from pydrake.multibody import parsing, plant, tree
        from pydrake.systems import analysis
    except ImportError:
        raise CrusherError(DRAKE_MISSING) from None
    return parsing, plant, tree, analysis


def parse(path: str | Path, timestep: float = TIMESTEP, near_rigid: float | None = None):
    """A finalized discrete ``MultibodyPlant`` of the Drake URDF at ``path`` (its parser's
    refusal as one-line :class:`CrusherError`); ``near_rigid`` SAP's near-rigid threshold β
    (Drake's default 1: the constraints' regularisation, a compliance ∝ β², see
    validation/drake_crosscheck.py)."""
    parsing, plant_mod, _, _ = import_drake()
    plant = plant_mod.MultibodyPlant(time_step=float(timestep))
    if near_rigid is not None:
        plant.set_sap_near_rigid_threshold(float(near_rigid))
    try:
        parsing.Parser(plant).AddModels(str(path))
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CrusherError(f"Drake's parser refuses {path}: {first}") from None
    plant.Finalize()
    return plant


class DrakePlant:
    """Drake's discrete (SAP) plant of the crusher with our task coordinates.

    ``crusher`` supplies the closure (the legs' joint values of a consistent state); ``path``
    a Drake URDF (default: written from ``crusher.params`` into a temporary folder);
    ``timestep`` [s] SAP's step; ``near_rigid`` its near-rigid threshold (:func:`parse`).
    """

    def __init__(self, crusher, path: str | Path | None = None,
                 timestep: float = TIMESTEP, near_rigid: float | None = None) -> None:
        from pydrake.math import RigidTransform, RotationMatrix
        from pydrake.multibody.math import SpatialForce, SpatialVelocity

        self._RT, self._RM, self._SV, self._SF = (RigidTransform, RotationMatrix,
                                                  SpatialVelocity, SpatialForce)
        parsing, plant_mod, _, analysis = import_drake()
        self.c = crusher
        if path is None:
            from ..machine.drake import DRAKE_NAME, export_drake

            self._dir = tempfile.TemporaryDirectory(prefix="crusher_pin_drake_")
            path = Path(self._dir.name) / DRAKE_NAME
            export_drake(path, crusher.params)
        self.plant = parse(path, timestep, near_rigid)
        self.context = self.plant.CreateDefaultContext()
        self.simulator = analysis.Simulator(self.plant, self.context)
        self.mantle = self.plant.GetBodyByName("mantle")
        pm = crusher.model
        self._pin_q, self._dk_q, self._pin_v, self._dk_v = [], [], [], []
        for j in range(1, pm.njoints):
            name = pm.names[j]
            if name == "mantle_joint":
                continue
            joint = self.plant.GetJointByName(name)
            self._pin_q.append(pm.joints[j].idx_q)
            self._pin_v.append(pm.joints[j].idx_v)
            self._dk_q.append(joint.position_start())
            self._dk_v.append(joint.velocity_start())
        self.legs_q = [self.plant.GetJointByName(f"leg{i}_actuator").position_start()
                       for i in range(1, 7)]
        self.legs_v = [self.plant.GetJointByName(f"leg{i}_actuator").velocity_start()
                       for i in range(1, 7)]
        # actuation is in the plant's actuator order; ours is leg 1 … 6
        self._order = [self.plant.GetJointActuatorByName(f"leg{i}").input_start()
                       for i in range(1, 7)]
        self._u = np.zeros(self.plant.num_actuated_dofs())
        self._act = self.plant.get_actuation_input_port().FixValue(self.context, self._u)
        self._force = self.plant.get_applied_spatial_force_input_port()
        from pydrake.multibody.plant import ExternallyAppliedSpatialForce

        self._ext = ExternallyAppliedSpatialForce()
        self._ext.body_index = self.mantle.index()
        self._force_value = self._force.FixValue(self.context, [])

    @property
    def timestep(self) -> float:
        """SAP's step [s]."""
        return float(self.plant.time_step())

    def set_state(self, X: np.ndarray, Xd: np.ndarray, t: float = 0.0) -> None:
        """Put Drake at pose X and rate Ẋ with every leg closed on the mantle."""
        c, plant, ctx = self.c, self.plant, self.context
        X, Xd = np.asarray(X, dtype=float), np.asarray(Xd, dtype=float)
        q, v = c.configuration(X), c.velocity(X, Xd)
        pos, vel = plant.GetPositions(ctx), plant.GetVelocities(ctx)
        pos[self._dk_q], vel[self._dk_v] = q[self._pin_q], v[self._pin_v]
        plant.SetPositions(ctx, pos)
        plant.SetVelocities(ctx, vel)
        R = rpy_matrix(X[3:])
        plant.SetFreeBodyPose(ctx, self.mantle, self._RT(self._RM(R), X[:3]))
        omega = euler_rate_matrix(X[3:]) @ Xd[3:]
        plant.SetFreeBodySpatialVelocity(ctx, self.mantle, self._SV(omega, Xd[:3]))
        ctx.SetTime(float(t))
        self.simulator.Initialize()

    def task_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(X, Ẋ) of the mantle [m, rad, m/s, rad/s]."""
        pose = self.plant.EvalBodyPoseInWorld(self.context, self.mantle)
        twist = self.plant.EvalBodySpatialVelocityInWorld(self.context, self.mantle)
        R = pose.rotation().matrix()
        theta = matrix_rpy(R)
        X = np.concatenate([pose.translation(), theta])
        Xd = np.concatenate([twist.translational(), euler_rates(theta, twist.rotational())])
        return X, Xd

    def apply(self, tau: np.ndarray, disturbance: np.ndarray | None = None,
              X: np.ndarray | None = None) -> None:
        """Hold the leg forces τ [N] (and a generalized force on X, at pose X) until the next
        step."""
        self._u[self._order] = np.asarray(tau, dtype=float)
        self._act.GetMutableData().set_value(self._u)
        if disturbance is None:
            self._force_value.GetMutableData().set_value([])
            return
        X = self.task_state()[0] if X is None else X
        d = np.asarray(disturbance, dtype=float)
        self._ext.F_Bq_W = self._SF(euler_moment(X[3:], d[3:]), d[:3])
        self._force_value.GetMutableData().set_value([self._ext])

    def step(self, tau: np.ndarray, disturbance: np.ndarray | None = None,
             X: np.ndarray | None = None) -> None:
        """Advance one SAP step with τ (and a disturbance) held over it."""
        self.apply(tau, disturbance, X)
        self.simulator.AdvanceTo(self.context.get_time() + self.timestep)

    def leg_lengths(self) -> np.ndarray:
        """(6,) the slide joints' positions [m]."""
        return self.plant.GetPositions(self.context)[self.legs_q]

    def loop_violation(self) -> float:
        """Largest distance between a rod's origin and its mantle anchor [m]."""
        plant, ctx = self.plant, self.context
        pose = plant.EvalBodyPoseInWorld(ctx, self.mantle)
        gap = 0.0
        for i in range(1, 7):
            rod = plant.EvalBodyPoseInWorld(ctx, plant.GetBodyByName(f"leg{i}_rod"))
            anchor = pose.multiply(self.c.params.mantle_points[i - 1])
            gap = max(gap, float(np.abs(rod.translation() - anchor).max()))
        return gap


def simulate_drake(plant: DrakePlant, config=None, progress: bool = False, **settings):
    """The closed loop of :func:`crusher_pin.simulate` with Drake as the plant: the same
    controller (and believed model), reference and disturbance. Continuous: the controller
    evaluated at every SAP step and its forces held over it. With ``control_rate``: the
    digital controller of :func:`crusher_pin.simulate` (sensor, observer, law, delay line,
    actuators) sampling every 1/rate, which must be a whole number of SAP steps, its actuators'
    forces held over each step. The recording interval ``dt`` must be a whole number of steps.
    Returns a :class:`SimulationResult` (``loop_drift``: the constraints' violation [m]; a
    sampled run also records its commands and estimates)."""
    import dataclasses
    import time

    from .result import SimulationResult
    from .simulation import (
        closed_side_record,
        make_digital_controller,
        material_load,
        plant_load,
        reference_and_controller,
        resolve_config,
    )

    cfg = resolve_config(config, **settings)
    c, h = plant.c, plant.timestep
    every = None  # SAP steps per control sample
    if cfg.control_rate is not None:
        every = 1.0 / (cfg.control_rate * h)
        if abs(every - round(every)) > 1e-9 * every or round(every) < 1:
            raise CrusherError(f"control_rate = {cfg.control_rate:g} Hz: its period is not a "
                               f"whole number of Drake steps of {h:g} s")
        every = int(round(every))
    per = cfg.dt * cfg.record_every / h
    if abs(per - round(per)) > 1e-9 * per or round(per) < 1:
        raise CrusherError(f"the recording interval {cfg.dt * cfg.record_every:g} s is not a "
                           f"whole number of Drake steps of {h:g} s")
    per, n = int(round(per)), int(round(cfg.duration / (cfg.dt * cfg.record_every)))
    traj, ctrl = reference_and_controller(cfg, c)
    bed = material_load(cfg, c, traj)
    load = plant_load(cfg, bed)
    X0 = c.params.home_pose if cfg.X0 is None else np.asarray(cfg.X0, dtype=float)
    V0 = np.zeros(6) if cfg.Xd0 is None else np.asarray(cfg.Xd0, dtype=float)
    plant.set_state(X0, V0)
    digital = None if every is None else make_digital_controller(cfg, c, traj, ctrl)
    if digital is not None:
        digital.reset(X0, V0, hold=cfg.soft_start > 0)
    names = ("X", "Xd", "tau", "legs", "load") + (() if digital is None else
                                                  ("tau_cmd", "X_hat"))
    rec = {k: np.zeros((n + 1, 6)) for k in names}
    t_rec, viol = np.zeros(n + 1), np.zeros(n + 1)
    t0 = time.perf_counter()
    for j in range(n + 1):
        for k in range(per if j else 0):
            step = (j - 1) * per + k
            t = step * h
            X, Xd = plant.task_state()
            if digital is None:
                tau = ctrl(t, X, Xd, traj(t))
            else:
                if step and step % every == 0:  # a sample instant: the controller reads
                    digital.sample(t, X, Xd, plant.leg_lengths)
                tau = digital.force(t)
            plant.step(tau, None if load is None else load(t, X, Xd), X)
        t = j * per * h
        X, Xd = plant.task_state()
        viol[j] = plant.loop_violation()
        if not (np.all(np.isfinite(X)) and viol[j] < 1e-3):
            raise CrusherError(f"the Drake run diverged at t = {t:.4g} s")
        if digital is None:
            rec["X"][j], rec["Xd"][j], rec["tau"][j] = X, Xd, ctrl(t, X, Xd, traj(t))
        else:
            if j == 0:  # the first sample, at t = 0
                digital.sample(0.0, X, Xd, plant.leg_lengths)
            rec["X"][j], rec["Xd"][j], rec["tau"][j] = X, Xd, digital.force(t)
            rec["tau_cmd"][j], rec["X_hat"][j] = digital.command, digital.estimate
        rec["legs"][j] = plant.leg_lengths()
        if load is not None:
            rec["load"][j] = load(t, X, Xd)
        t_rec[j] = t
        if progress and j % max(1, n // 10) == 0:
            print(f"drake {cfg.controller}/{cfg.scenario} t = {t:.2f} s", flush=True)
    wall = time.perf_counter() - t0
    Xr, Xdr, _ = traj(t_rec)
    meta = dataclasses.asdict(cfg)
    meta.update(engine="drake", timestep=h, wall_time=wall, steps=n * per,
                control_samples=None if digital is None else digital.samples,
                chain=None if digital is None else
                "compiled" if digital.compiled is not None else "python")
    return SimulationResult(t=t_rec, X=rec["X"], Xd=rec["Xd"], X_d=Xr, Xd_d=Xdr, tau=rec["tau"],
                            leg_lengths=rec["legs"], loop_residual=viol, loop_drift=viol,
                            energy=np.zeros(n + 1), external_load=rec["load"], meta=meta,
                            tau_cmd=rec.get("tau_cmd"), X_hat=rec.get("X_hat"),
                            css=None if bed is None else closed_side_record(c.params.chamber,
                                                                            rec["X"], Xr))


__all__ = ["DRAKE_MISSING", "DrakePlant", "import_drake", "parse", "simulate_drake"]
