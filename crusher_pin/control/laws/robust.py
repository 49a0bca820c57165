"""The robust controller with dynamic compensation (paper eqs. 17-30; structure CHOSEN).

With e = X − X_d, the auxiliary signal s = ė + α·e and the reference rate
Ẋ_r = Ẋ_d − α·e (so s = Ẋ − Ẋ_r), the law is

    F = M̂·Ẍ_r + Ĉ(X, Ẋ)·Ẋ_r + Ĝ − K·s − β·ρf·s/(‖s‖ + ε),
    K = (α1 + 1/(2γ²) + r2²/2)·I.

With the true plant M·ṡ + C·s = −K·s − β·ρf·s/(‖s‖ + ε) + Δ + d, where
Δ = (M̂ − M)·Ẍ_r + (Ĉ − C)(X, Ẋ)·Ẋ_r + Ĝ − G is the model error at the actual state
acting on the reference rates. V = ½·sᵀ·M·s and the skew-symmetry of Ṁ − 2C give
V̇ + ½‖z‖² − ½γ²‖d‖² <= −α1·‖s‖² + β·ρf·ε wherever ‖Δ‖ <= β·ρf, with the
penalty z = r1·e + r2·ė = r2·s (r1 = α·r2). At the paper's gains the argument does not close
in the one family of sets searched, with estimated constants (no invariant set holding the
paper's start was found there), so nothing is proved at those gains; the stability seen is
measured (docs/robust_control.md, "What is proved and what is measured").
"""

from __future__ import annotations

import numpy as np

from ...errors import ConfigurationError
from ...machine.lagrange import LagrangeModel
from ...machine.parameters import CrusherParameters
from .base import Controller, Reference, positive


class RobustController(Controller):
    """The paper's robust tracking law; defaults are its gains.

    ``alpha`` [1/s] shapes s = ė + α·e, ``alpha1`` is the dissipation margin,
    ``beta`` scales the robust term, ``gamma`` is the H∞ attenuation level,
    ``r2`` the penalty weight, ``eps`` the boundary layer of s/(‖s‖ + ε)
    (units of s, mixed m/s and rad/s as in the paper) and ``rho_f`` [N, N·m]
    the bound on the model error.
    """

    name = "robust"

    def __init__(self, model: LagrangeModel | CrusherParameters, alpha: float = 50.0,
                 alpha1: float = 10.0, beta: float = 1.0, gamma: float = 1.0, r2: float = 0.1,
                 eps: float = 0.01, rho_f: float = 2000.0) -> None:
        super().__init__(model)
        self.alpha = positive(alpha, "alpha")
        self.alpha1 = positive(alpha1, "alpha1")
        self.beta = positive(beta, "beta")
        self.gamma = positive(gamma, "gamma")
        self.r2 = positive(r2, "r2")
        self.eps = positive(eps, "eps")
        self.rho_f = positive(rho_f, "rho_f")
        if self.beta < 1.0:
            raise ConfigurationError(f"beta = {beta!r} must be >= 1 for the robustness bound")
        self._law = np.array([1.0, self.alpha, self.K, self.beta * self.rho_f, self.eps, 0.0])

    def law_vector(self) -> np.ndarray:
        """{1, α, K, β·ρf, ε, force limit} for the compiled twin."""
        return self._law

    @property
    def K(self) -> float:
        """The feedback gain α1 + 1/(2γ²) + r2²/2."""
        return self.alpha1 + 0.5 / self.gamma**2 + 0.5 * self.r2**2

    @property
    def r1(self) -> float:
        """The error weight r1 = α·r2 of the penalty z = r1·e + r2·ė."""
        return self.alpha * self.r2

    def signals(self, X, Xd, ref: Reference):
        """(e, ė, s, Ẋ_r, Ẍ_r) for the measured state and the reference."""
        X_d, Xd_d, Xdd_d = ref
        e, ed = X - X_d, Xd - Xd_d
        return e, ed, ed + self.alpha * e, Xd_d - self.alpha * e, Xdd_d - self.alpha * ed

    def task_force(self, t: float, X: np.ndarray, Xd: np.ndarray, ref: Reference):
        """(F, J) of the robust law."""
        _, _, s, Xd_r, Xdd_r = self.signals(X, Xd, ref)
        M, cXr, G, J = self.model.terms(X, Xd, Xd_r, check=False)
        robust = (self.beta * self.rho_f / (np.sqrt(s @ s) + self.eps)) * s
        return M @ Xdd_r + cXr + G - self.K * s - robust, J

    def task_linearization(self, t: float, X: np.ndarray, Xd: np.ndarray, ref: Reference):
        """(F, J, ∂F/∂X, ∂F/∂Ẋ) with ∂s/∂Ẋ = I, ∂s/∂X = α·I, ∂Ẍ_r/∂Ẋ = −α·I and

        ∂(ρ·s/(‖s‖+ε))/∂s = ρ/(‖s‖+ε)·(I − s·sᵀ/(‖s‖·(‖s‖+ε))), ρ = β·ρf.
        """
        _, _, s, Xd_r, Xdd_r = self.signals(X, Xd, ref)
        M, cXr, G, J = self.model.terms(X, Xd, Xd_r, check=False)
        ns = float(np.sqrt(s @ s))
        gain = self.beta * self.rho_f / (ns + self.eps)
        D = gain * np.eye(6)
        if ns > 0.0:
            D -= (gain / (ns * (ns + self.eps))) * np.outer(s, s)
        D[np.diag_indices(6)] += self.K
        F = M @ Xdd_r + cXr + G - (self.K + gain) * s
        return F, J, -self.alpha * D, -self.alpha * M - D
