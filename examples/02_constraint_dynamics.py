"""Closed-chain dynamics by hand with Pinocchio: pin.constraintDynamics on the tree with its
six loop constraints, then the same state through crusher-pin's task-space call and the
independent Lagrange model."""

import numpy as np
import pinocchio as pin

import crusher_pin as cp

if __name__ == "__main__":
    c = cp.load()
    r = cp.robot()
    X = c.params.home_pose + np.array([0.01, -0.005, 0.004, 0.02, -0.01, 0.03])
    Xd = np.array([0.02, 0.0, -0.01, 0.05, 0.0, 0.1])
    tau = np.full(6, 400.0)  # [N] on each actuator
    q, v = c.configuration(X), c.velocity(X, Xd)  # the assembled tree state
    tau_tree = np.zeros(r.model.nv)
    for i in range(1, 7):  # the actuators are the prismatic joints
        tau_tree[r.model.joints[r.model.getJointId(f"leg{i}_actuator")].idx_v] = tau[i - 1]
    datas = pin.StdVec_RigidConstraintData()
    for cm in r.constraint_models:
        datas.append(cm.createData())
    pin.initConstraintDynamics(r.model, r.data, r.constraint_models, datas)
    settings = pin.ProximalSettings(1e-12, 1e-10, 20)
    a = pin.constraintDynamics(r.model, r.data, q, v, tau_tree, r.constraint_models, datas,
                               settings)
    j = r.model.joints[r.model.getJointId("mantle_joint")]
    print("mantle acceleration (tree, local frame) [m/s², rad/s²]:",
          np.round(a[j.idx_v:j.idx_v + 6], 4))
    Xdd = c.forward_dynamics(X, Xd, tau)
    lm = cp.LagrangeModel(c.params)
    print("task-space Ẍ, Pinocchio:", np.round(Xdd, 5))
    print("task-space Ẍ, Lagrange :", np.round(lm.forward_dynamics(X, Xd, tau), 5))
    print(f"largest difference: {np.abs(Xdd - lm.forward_dynamics(X, Xd, tau)).max():.1e}")
