"""Computed-torque control in task space (the paper's baseline, eq. 60)."""

from __future__ import annotations

import numpy as np

from ...machine.lagrange import LagrangeModel
from ...machine.parameters import CrusherParameters
from .base import Controller, Reference, task_gain


class ComputedTorqueController(Controller):
    """F = M̂·(Ẍ_d + Kd·ė + Kp·e) + Ĉ·Ẋ + Ĝ with e = X_d − X.

    With an exact model the closed loop is ë + Kd·ė + Kp·e = 0. Gains are
    scalars or six values [1/s², 1/s]; the paper uses Kp = Kd = 100.
    """

    name = "ctc"

    def __init__(self, model: LagrangeModel | CrusherParameters, Kp: object = 100.0,
                 Kd: object = 100.0) -> None:
        super().__init__(model)
        self.Kp, self.Kd = task_gain(Kp, "Kp"), task_gain(Kd, "Kd")
        self._law = np.concatenate([[0.0], self.Kp, self.Kd, [0.0]])

    def law_vector(self) -> np.ndarray:
        """{0, Kp, Kd, force limit} for the compiled twin."""
        return self._law

    def task_force(self, t: float, X: np.ndarray, Xd: np.ndarray, ref: Reference):
        """(F, J) of the computed-torque law."""
        X_d, Xd_d, Xdd_d = ref
        M, cXd, G, J = self.model.terms(X, Xd, check=False)
        a = Xdd_d + self.Kd * (Xd_d - Xd) + self.Kp * (X_d - X)
        return M @ a + cXd + G, J

    def task_linearization(self, t: float, X: np.ndarray, Xd: np.ndarray, ref: Reference):
        """(F, J, ∂F/∂X = −M̂·Kp, ∂F/∂Ẋ = −M̂·Kd)."""
        X_d, Xd_d, Xdd_d = ref
        M, cXd, G, J = self.model.terms(X, Xd, check=False)
        a = Xdd_d + self.Kd * (Xd_d - Xd) + self.Kp * (X_d - X)
        return M @ a + cXd + G, J, -M * self.Kp, -M * self.Kd
