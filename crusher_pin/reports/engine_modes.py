"""The elastic machine's natural frequencies from MuJoCo and Drake, each linearised by its own
dynamics at the static equilibrium Pinocchio finds, with the drives held (docs/elasticity.md,
Three engines).

- MuJoCo (the export's MJCF, sprung ``slide`` joints): the drives held by a joint equality
  at their lengths; the smooth continuous dynamics (soft loop constraints included)
  differentiated by central differences of ``mj_forward``'s accelerations in MuJoCo's
  tangent space; the eigenvalues of [[0, I], [∂q̈/∂q, ∂q̈/∂q̇]].
- Drake (the export's URDF, ``drake:linear_spring_damper`` springs): the drives ``Lock``-ed
  (SAP treats them as welds); the discrete SAP step differentiated by central differences in
  the tangent space (positions mapped by ``MapVelocityToQDot``), the eigenvalues μ of that
  map turned into continuous ones by ln μ / h. Its step h sets an O(h) frequency error of its
  own (checked at two steps).

Both need their extra (``pip install -e .[mujoco]``, ``.[drake]``).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from ..machine.modes import equilibrium

#: central-difference steps in the engines' tangent spaces: positions [m, rad], rates
POSITION_STEP = 1e-8
RATE_STEP = 1e-5
#: [s] Drake's SAP step for the modes (its frequency error ~ (ωh)²: 4e-5 at 2 kHz modes)
DRAKE_STEP = 2e-6


def _state(crusher, X):
    """(q, e, τ) of Pinocchio's tree at the static equilibrium at pose X (default home)."""
    X = crusher.params.home_pose if X is None else np.asarray(X, dtype=float)
    e, tau = equilibrium(crusher, X)
    q, _, _ = crusher.elastic.state(X, np.zeros(6), e, np.zeros(crusher.elastic.n))
    return X, q, e, tau


def _frequencies(lam: np.ndarray, count: int | None) -> np.ndarray:
    """The oscillating eigenvalues' |λ|/2π [Hz], ascending (the first ``count``)."""
    lam = lam[lam.imag > 1e-6 * max(1.0, float(np.abs(lam).max()))]
    f = np.sort(np.abs(lam)) / (2 * np.pi)
    return f if count is None else f[:count]


def mujoco_modes(crusher, X=None, count: int | None = None) -> np.ndarray:
    """MuJoCo's natural frequencies [Hz] of ``crusher`` (elastic) with its drives held, at the
    static equilibrium at pose X (module docstring)."""
    import mujoco

    from ..machine.files import machine_dir
    from ..machine.mjcf import generate_mjcf

    p = crusher.params
    X, q, e, _ = _state(crusher, X)
    xml = generate_mjcf(p, meshdir=str(machine_dir() / "meshes"))
    held = "".join(f'<joint joint1="leg{i}_actuator" polycoef="{float(e[i - 1] - l0)!r} 0 0 0 0"/>'
                   for i, l0 in enumerate(p.home_leg_lengths, start=1))
    element = "\n  <equality>\n"  # the element (its name is in the header's comment too)
    model = mujoco.MjModel.from_xml_string(xml.replace(element, element + held + "\n", 1))
    data = mujoco.MjData(model)
    pm = crusher.model
    for j in range(1, pm.njoints):
        name, iq = pm.names[j], pm.joints[j].idx_q
        adr = model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]
        if name == "mantle_joint":
            x, y, z, w = q[iq + 3:iq + 7]
            data.qpos[adr:adr + 7] = [*q[iq:iq + 3], w, x, y, z]
        else:
            data.qpos[adr] = q[iq]
    qpos0, nv = data.qpos.copy(), model.nv

    def qacc(dq, dv):
        data.qpos[:] = qpos0
        mujoco.mj_integratePos(model, data.qpos, dq, 1.0)
        data.qvel[:] = dv
        mujoco.mj_forward(model, data)
        return data.qacc.copy()

    eye = np.eye(nv)
    Fq = np.stack([(qacc(POSITION_STEP * eye[k], 0 * eye[k]) - qacc(-POSITION_STEP * eye[k],
                                                                     0 * eye[k]))
                   / (2 * POSITION_STEP) for k in range(nv)], axis=1)
    Fv = np.stack([(qacc(0 * eye[k], RATE_STEP * eye[k]) - qacc(0 * eye[k], -RATE_STEP * eye[k]))
                   / (2 * RATE_STEP) for k in range(nv)], axis=1)
    A = np.block([[np.zeros((nv, nv)), np.eye(nv)], [Fq, Fv]])
    return _frequencies(np.linalg.eigvals(A), count)


def drake_modes(crusher, X=None, count: int | None = None,
                timestep: float = DRAKE_STEP) -> np.ndarray:
    """Drake's natural frequencies [Hz] of ``crusher`` (elastic) with its drives locked, at
    the static equilibrium at pose X, from its SAP step of ``timestep`` [s] (module
    docstring)."""
    from pydrake.common.eigen_geometry import Quaternion
    from pydrake.math import RigidTransform
    from pydrake.systems.analysis import Simulator

    from ..machine.drake import DRAKE_NAME, export_drake
    from ..sim.plants.drake import parse

    X, q, _, _ = _state(crusher, X)
    with tempfile.TemporaryDirectory(prefix="crusher_pin_drake_modes_") as tmp:
        path = Path(tmp) / DRAKE_NAME
        export_drake(path, crusher.params)
        plant = parse(path, timestep, effort_limits=False)
    ctx = plant.CreateDefaultContext()
    pm = crusher.model
    for j in range(1, pm.njoints):
        name, iq = pm.names[j], pm.joints[j].idx_q
        if name == "mantle_joint":
            x, y, z, w = q[iq + 3:iq + 7]
            plant.SetFreeBodyPose(ctx, plant.GetBodyByName("mantle"),
                                  RigidTransform(Quaternion(w, x, y, z), q[iq:iq + 3]))
        else:
            joint = plant.GetJointByName(name)
            (joint.set_angle if hasattr(joint, "set_angle") else joint.set_translation)(ctx, q[iq])
    for i in range(1, 7):
        plant.GetJointByName(f"leg{i}_actuator").Lock(ctx)
    plant.get_actuation_input_port().FixValue(ctx, np.zeros(plant.num_actuated_dofs()))
    sim = Simulator(plant, ctx)
    nq, nv = plant.num_positions(), plant.num_velocities()
    x0 = plant.GetPositionsAndVelocities(ctx).copy()

    def step(dq, dv):  # one SAP update from the perturbed state
        plant.SetPositionsAndVelocities(ctx, x0)
        x = x0.copy()
        x[:nq] += plant.MapVelocityToQDot(ctx, dq)
        x[nq:] += dv
        ctx.SetTime(0.0)
        plant.SetPositionsAndVelocities(ctx, x)
        sim.Initialize()
        sim.AdvanceTo(0.5 * timestep)
        return plant.GetPositionsAndVelocities(ctx).copy()

    def tangent(xa, xb):
        plant.SetPositionsAndVelocities(ctx, x0)
        return np.concatenate([plant.MapQDotToVelocity(ctx, xa[:nq] - xb[:nq]),
                               xa[nq:] - xb[nq:]])

    cols = []
    for k in range(2 * nv):
        d = np.zeros(2 * nv)
        d[k] = POSITION_STEP * 10 if k < nv else RATE_STEP
        cols.append(tangent(step(d[:nv], d[nv:]), step(-d[:nv], -d[nv:])) / (2 * d[k]))
    mu = np.linalg.eigvals(np.stack(cols, axis=1)).astype(complex)
    return _frequencies(np.log(mu[np.abs(mu) > 0]) / timestep, count)
