"""Model-assisted active disturbance rejection control (ADRC) in task space.

The paper's future work (its conclusion): an extended state observer estimates the total
disturbance f — everything the controller's Lagrange model does not explain — and the law
cancels it. With the known part of the dynamics Ẍ = M̂⁻¹(F − Ĉ·Ẋ − Ĝ) + f,

    F = M̂·(Ẍ_d + k_d·(Ẋ_d − Ẋ̂) + k_p·(X_d − X̂) − f̂) + Ĉ(X̂, Ẋ̂)·Ẋ̂ + Ĝ(X̂),
    k_p = ω_c²,  k_d = 2·ω_c                      (Gao 2003: both poles at −ω_c),

and τ = Ĵ⁻ᵀ·F. (X̂, Ẋ̂, f̂) come from the discrete ESO of
:mod:`crusher_pin.control.chain.observer` at the control rate, with observer bandwidth ω_o. If f̂ = f
and the estimates are exact, every coordinate follows ë + k_d·ė + k_p·e = 0 whatever the model
error. Design, discretisation and what is proved: docs/adrc.md.
"""

from __future__ import annotations

import numpy as np

from ...machine.lagrange import LagrangeModel
from ...machine.parameters import CrusherParameters
from .base import Controller, Reference, positive

#: default bandwidths [rad/s] (CHOSEN, docs/adrc.md "Gains"): controller 2π·40 Hz, observer 4×
OMEGA_C = 2.0 * np.pi * 40.0
OMEGA_O = 4.0 * OMEGA_C


class ADRCController(Controller):
    """Task-space ADRC; ``omega_c`` [rad/s] the closed-loop bandwidth, ``omega_o`` [rad/s] the
    bandwidth of its extended state observer (used by the digital controller that runs it)."""

    name = "adrc"
    uses_disturbance_estimate = True

    def __init__(self, model: LagrangeModel | CrusherParameters, omega_c: float = OMEGA_C,
                 omega_o: float = OMEGA_O) -> None:
        super().__init__(model)
        self.omega_c = positive(omega_c, "omega_c")
        self.omega_o = positive(omega_o, "omega_o")
        self.kp, self.kd = self.omega_c**2, 2.0 * self.omega_c
        self._law = np.concatenate([[0.0], np.full(6, self.kp), np.full(6, self.kd), [0.0]])

    def law_vector(self) -> np.ndarray:
        """The law at f̂ = 0 has the computed-torque form with K_p = ω_c², K_d = 2ω_c: that
        vector {0, K_p, K_d, force limit} for the compiled twin (its feedback part)."""
        return self._law

    def task_force(self, t: float, X: np.ndarray, Xd: np.ndarray, ref: Reference,
                   f_hat: np.ndarray | None = None):
        """(F, J) of the ADRC law at the estimate (X̂, Ẋ̂) with disturbance estimate f̂."""
        X_d, Xd_d, Xdd_d = ref
        M, cXd, G, J = self.model.terms(X, Xd, check=False)
        a = Xdd_d + self.kd * (Xd_d - Xd) + self.kp * (X_d - X)
        if f_hat is not None:
            a = a - f_hat
        return M @ a + cXd + G, J

    def task_linearization(self, t: float, X: np.ndarray, Xd: np.ndarray, ref: Reference):
        """(F, J, −M̂·k_p, −M̂·k_d) with f̂ = 0 (the feedback part of the law)."""
        F, J = self.task_force(t, X, Xd, ref)
        M = self.model.terms(X, Xd, check=False)[0]
        return F, J, -self.kp * M, -self.kd * M

    def __call__(self, t: float, X: np.ndarray, Xd: np.ndarray, ref: Reference,
                 f_hat: np.ndarray | None = None) -> np.ndarray:
        """Actuator forces τ = Ĵ⁻ᵀ·F [N]."""
        F, J = self.task_force(t, X, Xd, ref, f_hat)
        return self._saturate(np.linalg.solve(J.T, F))
