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

from ...errors import CrusherError
from ...machine.rotations import (
    angles_and_rates,
    euler_moment,
    euler_rate_matrix,
    rpy_matrix,
)
from .fixed import FixedStepPlant, elastic_start, leg_joint_map

DRAKE_MISSING = ("Drake is not installed: the Drake engine, checking or simulating the Drake "
                 "export need the extra (pip install \"crusher-pin[drake]\"; from a clone "
                 "pip install -e \".[drake]\")")
TIMESTEP = 1e-4  # [s] the default SAP step


def import_drake():
    """pydrake's multibody modules, or a :class:`CrusherError` saying how to install it."""
    try:
        from pydrake.multibody import parsing, plant, tree
        from pydrake.systems import analysis
    except ImportError:
        raise CrusherError(DRAKE_MISSING) from None
    return parsing, plant, tree, analysis


def parse(path: str | Path, timestep: float = TIMESTEP, near_rigid: float | None = None,
          effort_limits: bool = True):
    """A finalized discrete ``MultibodyPlant`` of the Drake URDF at ``path`` (its parser's
    refusal as one-line :class:`CrusherError`); ``near_rigid`` SAP's near-rigid threshold β
    (Drake's default 1: the constraints' regularisation, a compliance ∝ β², see
    validation/drake_crosscheck.py); ``effort_limits=False`` clears the actuators' effort
    limits, which SAP enforces (the one loop enforces the rating itself, on every engine)."""
    parsing, plant_mod, _, _ = import_drake()
    plant = plant_mod.MultibodyPlant(time_step=float(timestep))
    if near_rigid is not None:
        plant.set_sap_near_rigid_threshold(float(near_rigid))
    try:
        parsing.Parser(plant).AddModels(str(path))
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CrusherError(f"Drake's parser refuses {path}: {first}") from None
    if not effort_limits:
        for i in plant.GetJointActuatorIndices():
            plant.get_mutable_joint_actuator(i).set_effort_limit(float("inf"))
    plant.Finalize()
    return plant


class DrakePlant(FixedStepPlant):
    """Drake's discrete (SAP) plant of the crusher with our task coordinates, a :class:`Plant`
    of the one loop (:class:`~.fixed.FixedStepPlant`).

    ``crusher`` supplies the closure (the legs' joint values of a consistent state); ``path``
    a Drake URDF (default: written from ``crusher.params`` into a temporary folder);
    ``timestep`` [s] SAP's step; ``near_rigid`` its near-rigid threshold (:func:`parse`).
    The actuators' effort limits are cleared: the rating is the loop's to enforce
    (``actuator_limits``), as on every engine.
    """

    def __init__(self, crusher, path: str | Path | None = None,
                 timestep: float = TIMESTEP, near_rigid: float | None = None) -> None:
        parsing, plant_mod, _, analysis = import_drake()  # first: a missing Drake, in words
        from pydrake.math import RigidTransform, RotationMatrix
        from pydrake.multibody.math import SpatialForce, SpatialVelocity

        self._RT, self._RM, self._SV, self._SF = (RigidTransform, RotationMatrix,
                                                  SpatialVelocity, SpatialForce)
        self.c = crusher
        if path is None:
            from ...machine.drake import DRAKE_NAME, export_drake

            self._dir = tempfile.TemporaryDirectory(prefix="crusher_pin_drake_")
            path = Path(self._dir.name) / DRAKE_NAME
            export_drake(path, crusher.params)
        self.plant = parse(path, timestep, near_rigid, effort_limits=False)
        self._h = float(self.plant.time_step())
        self.context = self.plant.CreateDefaultContext()
        self.simulator = analysis.Simulator(self.plant, self.context)
        self.mantle = self.plant.GetBodyByName("mantle")
        self._rods = [self.plant.GetBodyByName(f"leg{i}_rod") for i in range(1, 7)]
        self._pin_q, self._dk_q, self._pin_v, self._dk_v = leg_joint_map(
            crusher, lambda name: (self.plant.GetJointByName(name).position_start(),
                                   self.plant.GetJointByName(name).velocity_start()))
        self.legs_q = [self.plant.GetJointByName(f"leg{i}_actuator").position_start()
                       for i in range(1, 7)]
        self.legs_v = [self.plant.GetJointByName(f"leg{i}_actuator").velocity_start()
                       for i in range(1, 7)]
        el = crusher.elastic  # the elastic machine: leg springs in series, sockets on springs
        self._springs = None if el is None or not el.legs else (
            [self.plant.GetJointByName(f"leg{i}_spring").position_start() for i in range(1, 7)],
            [self.plant.GetJointByName(f"leg{i}_spring").velocity_start() for i in range(1, 7)])
        self._anchors = ([self.plant.GetBodyByName(f"leg{i}_socket") for i in range(1, 7)]
                         if el is not None and el.hinges else None)
        self.encoder_side = "leg"  # what sense() reads on an elastic machine (make_plant sets it)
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
        return self._h

    def set_state(self, X: np.ndarray, Xd: np.ndarray, t: float = 0.0) -> None:
        """Put Drake at pose X and rate Ẋ with every leg closed on the mantle."""
        c, plant, ctx = self.c, self.plant, self.context
        X, Xd = np.asarray(X, dtype=float), np.asarray(Xd, dtype=float)
        q, v = ((c.configuration(X), c.velocity(X, Xd)) if c.elastic is None
                else elastic_start(c, X, Xd))  # the springs at their static equilibrium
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
        self._n0, self._k = int(round(float(t) / self._h)), 0  # SAP's updates fall at n·h

    def task_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(X, Ẋ) of the mantle [m, rad, m/s, rad/s]."""
        pose = self.plant.EvalBodyPoseInWorld(self.context, self.mantle)
        twist = self.plant.EvalBodySpatialVelocityInWorld(self.context, self.mantle)
        a, b, g, ad, bd, gd = angles_and_rates(pose.rotation().matrix().ravel().tolist(),
                                               twist.rotational().tolist())
        return (np.array([*pose.translation().tolist(), a, b, g]),
                np.array([*twist.translational().tolist(), ad, bd, gd]))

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
        """Advance one SAP step with τ (and a disturbance) held over it: to half a step past
        the next update's time n·h, so that each call takes exactly one update (advancing to
        the accumulated time + h let rounding skip an update at some steps and take two at
        the next: 3 in the first 22,000 steps, each a kick of ~1e-5 in the mantle's state)."""
        self.apply(tau, disturbance, X)
        self._k += 1
        self.simulator.AdvanceTo((self._n0 + self._k - 0.5) * self._h)

    def leg_lengths(self) -> np.ndarray:
        """(6,) the legs' hinge-to-hinge lengths [m]: the slide joints' positions (with the
        leg springs' on an elastic machine)."""
        q = self.plant.GetPositions(self.context)
        return q[self.legs_q] if self._springs is None else q[self.legs_q] + q[self._springs[0]]

    def loop_violation(self) -> float:
        """Largest distance between a rod's origin and its mantle anchor [m]."""
        plant, ctx = self.plant, self.context
        pose = plant.EvalBodyPoseInWorld(ctx, self.mantle)
        gap = 0.0
        for i, body in enumerate(self._rods):
            rod = plant.EvalBodyPoseInWorld(ctx, body)
            anchor = (pose.multiply(self.c.params.mantle_points[i]) if self._anchors is None
                      else plant.EvalBodyPoseInWorld(ctx, self._anchors[i]).translation())
            gap = max(gap, float(np.abs(rod.translation() - anchor).max()))
        return gap



    # -- the one loop's plant (FixedStepPlant's hooks) ----------------------------------------
    engine = "drake"
    scheme = "SAP, discrete"

    def _state(self, X, Xd, t: float) -> None:
        self.set_state(X, Xd, t)

    _step = step  # the hook is the public step itself (one call less at every step)

    def _legs(self):
        v = self.plant.GetVelocities(self.context)
        rates = v[self.legs_v] if self._springs is None else v[self.legs_v] + v[self._springs[1]]
        return self.leg_lengths(), rates.copy()

    def sense(self, encoders: bool):  # noqa: D102 - the encoders' side of the springs
        if self._springs is None or self.encoder_side == "leg":
            return super().sense(encoders)
        drives = self.plant.GetPositions(self.context)[self.legs_q].copy()
        if encoders:
            return None, None, drives
        X, Xd = self.task_state()
        return X, Xd, lambda: drives

    def _finite(self) -> bool:
        plant, ctx = self.plant, self.context
        return bool(np.all(np.isfinite(plant.GetPositions(ctx)))
                    and np.all(np.isfinite(plant.GetVelocities(ctx))))

    def _energy(self) -> float:
        plant, ctx = self.plant, self.context
        return float(plant.CalcKineticEnergy(ctx) + plant.CalcPotentialEnergy(ctx))


__all__ = ["DRAKE_MISSING", "TIMESTEP", "DrakePlant", "import_drake", "parse"]
