"""Task-space trajectory-tracking controllers (docs/robust_control.md).

Every controller is called as ``controller(t, X, Xd, reference) -> tau``:
time t [s], measured pose X and rate Ẋ (6,) [m, rad, m/s, rad/s], the
reference (X_d, Ẋ_d, Ẍ_d), and returns the six actuator forces τ [N] with
τ = J⁻ᵀ·F for the task-space force F the law computes. Each controller holds
its own :class:`~crusher_pin.machine.lagrange.LagrangeModel`, possibly built from
deliberately wrong parameters.
"""

from .adrc import ADRCController
from .base import ConstantForces, Controller, task_gain
from .ctc import ComputedTorqueController
from .robust import RobustController

__all__ = ["ADRCController", "ComputedTorqueController", "ConstantForces", "Controller", "RobustController",
           "task_gain"]
