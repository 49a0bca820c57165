"""The crusher the way Pinocchio users load robots: a :class:`pinocchio.RobotWrapper`.

``crusher_pin.robot()`` returns what ``example_robot_data.load(...)`` returns for other
robots — ``model``, ``data``, ``collision_model``, ``visual_model`` and ``q0`` — plus what a
closed chain needs beside them: ``constraint_models``, the six loop closures as Pinocchio
``RigidConstraintModel`` objects (``pin.constraintDynamics`` takes them directly), and
``crusher``, the :class:`~crusher_pin.Crusher` (task-space kinematics, dynamics, limits).

``q0`` is the closed home configuration (every loop closed to ~1e-16 m): ``pin.neutral(model)``
is not — the tree's neutral configuration leaves the loops 0.22 m open. The collision model
is the URDF's ``<collision>`` geometry: the leg cylinders and rods as cylinders, the mantle
and the concave as their liner meshes, with the mantle–concave pair registered, so
``pin.computeDistances`` gives the gap between the liners.
"""

from __future__ import annotations

import pinocchio as pin

from .model import load


def robot(with_visuals: bool = True) -> pin.RobotWrapper:
    """The crusher as a ``pin.RobotWrapper`` (see the module docstring); the frames and units
    are the URDF's (SI; base frame at the centre of the base hinge circle, z up)."""
    c = load(with_visuals=with_visuals)
    path = c.chain.path
    dirs = [str(path.parent)]
    collision = pin.buildGeomFromUrdf(c.model, str(path), pin.GeometryType.COLLISION,
                                      package_dirs=dirs)
    names = [g.name for g in collision.geometryObjects]
    mantle = next(i for i, n in enumerate(names) if n.startswith("mantle"))
    concave = next(i for i, n in enumerate(names) if n.startswith("base"))
    collision.addCollisionPair(pin.CollisionPair(mantle, concave))
    visual = c.visual_model if c.visual_model is not None else pin.GeometryModel()
    r = pin.RobotWrapper(c.model, collision, visual)
    r.q0 = c.configuration(c.params.home_pose)
    r.constraint_models = c.chain.rigid_models  # a pin.StdVec_RigidConstraintModel
    r.crusher = c
    return r
