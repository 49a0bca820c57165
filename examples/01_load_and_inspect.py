"""Load the crusher as Pinocchio users load robots and look at it: the tree, the loops, the
home pose, leg lengths and static forces."""

import numpy as np
import pinocchio as pin

import crusher_pin as cp

if __name__ == "__main__":
    r = cp.robot()  # a pin.RobotWrapper: model, data, visual and collision models, q0
    print(f"{r.model.nq} tree coordinates, {r.model.nv} velocities, "
          f"{len(r.constraint_models)} loop closures, {r.collision_model.ngeoms} collision shapes")
    for name in ("mantle_joint", "leg1_hinge_x", "leg1_actuator"):
        print(f"  joint {name}: index {r.model.getJointId(name)}")
    pin.forwardKinematics(r.model, r.data, r.q0)
    mantle = r.model.getJointId("mantle_joint")
    print("mantle frame at home [m]:", np.round(r.data.oMi[mantle].translation, 5))
    c = cp.load()  # the same machine with task-space kinematics and dynamics
    X0 = c.params.home_pose
    print("leg lengths at home [m]:", np.round(c.leg_lengths(X0), 6))
    print("holding forces at home [N]:", np.round(c.inverse_dynamics(X0, np.zeros(6), np.zeros(6)), 2))
    print("Jacobian condition at home:", f"{np.linalg.cond(c.jacobian(X0)):.2f}")
