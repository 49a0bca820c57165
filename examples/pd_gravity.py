"""A PD law with gravity compensation, written outside the package (examples/04).

F = M̂·(Kp·(X_d − X) + Kd·(Ẋ_d − Ẋ)) + Ĝ: no feedforward of the reference's acceleration and
no Coriolis term, the simplest law that holds the mantle up and follows the gyration.
"""

from __future__ import annotations

import numpy as np

import crusher_pin as cp


class PDGravity(cp.Controller):
    """PD plus gravity compensation in task space; gains [1/s², 1/s] (scalars or six)."""

    name = "pd_gravity"

    def __init__(self, model, kp: float = 2500.0, kd: float = 100.0) -> None:
        super().__init__(model)
        self.kp, self.kd = np.broadcast_to(kp, 6).astype(float), np.broadcast_to(kd, 6).astype(float)

    def task_force(self, t, X, Xd, ref):
        """(F [N, N·m], J): the force on X and the model's leg Jacobian."""
        X_d, Xd_d, _ = ref
        M, _, G, J = self.model.terms(X, Xd)
        return M @ (self.kp * (X_d - X) + self.kd * (Xd_d - Xd)) + G, J

    def task_linearization(self, t, X, Xd, ref):
        """Optional: ∂F/∂X = −M̂·Kp, ∂F/∂Ẋ = −M̂·Kd (the engine then treats the law
        implicitly; without it, explicitly). The model's terms once, for F and its slope."""
        X_d, Xd_d, _ = ref
        M, _, G, J = self.model.terms(X, Xd)
        return (M @ (self.kp * (X_d - X) + self.kd * (Xd_d - Xd)) + G, J, -M * self.kp,
                -M * self.kd)
