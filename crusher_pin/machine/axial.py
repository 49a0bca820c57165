"""The paper's Lagrange model with a mass on each leg's axis: a drive side the controller knows
of (docs/drives.md, What they do to the loop).

A mass m_i moving with the leg's length l_i (a nut and its motor's rotor reflected through the
lead, a piston) adds the kinetic energy ½·l̇ᵀ·diag(m)·l̇ with l̇ = J·Ẋ, hence

    M_a = Jᵀ·diag(m)·J,   c_a = Jᵀ·diag(m)·J̇·Ẋ

(the ∂T/∂X term cancels against J̇ᵀ·diag(m)·l̇ because ∂J_ik/∂X_j is symmetric in k, j), and
no potential: the plant carries the drive side as an armature on the leg's axis
(:mod:`crusher_pin.machine.elastic`). J̇·v is the central difference of J along v.
"""

from __future__ import annotations

import numpy as np

from .lagrange import LagrangeModel

#: the central difference's step along v [m or rad]
STEP = 1e-6


class AxialMassModel(LagrangeModel):
    """:class:`LagrangeModel` of ``params`` with ``axial_mass`` [kg] (a number or six) on the
    legs' axes. It has no compiled twin: a digital chain holding it runs in Python."""

    compiled_twin = False

    def __init__(self, params, axial_mass, backend: str = "auto") -> None:
        super().__init__(params, backend)
        self.axial_mass = np.broadcast_to(np.asarray(axial_mass, dtype=float), (6,)).copy()

    def _bias(self, X, v):
        """J̇(v)·v (..., 6): the legs' acceleration along v at no acceleration."""
        X, v = np.asarray(X, dtype=float), np.asarray(v, dtype=float)
        norm = np.linalg.norm(v, axis=-1, keepdims=True)
        h = STEP / np.where(norm > 0, norm, 1.0)
        jp = super().terms(X + h * v, np.zeros_like(X), check=False)[3]
        jm = super().terms(X - h * v, np.zeros_like(X), check=False)[3]
        return (((jp - jm) / (2 * h[..., None])) @ v[..., None])[..., 0]

    def terms(self, X, Xd, w=None, check: bool = True):  # noqa: D102
        M, cw, G, J = super().terms(X, Xd, w, check)
        Jt_m = np.swapaxes(J, -1, -2) * self.axial_mass  # Jᵀ·diag(m)
        M = M + Jt_m @ J
        Xd = np.broadcast_to(np.asarray(Xd, dtype=float), np.shape(X))
        if w is None and not Xd.any():  # at rest (mass_matrix, gravity, jacobian): none
            return M, cw, G, J
        if w is None:
            extra = self._bias(X, Xd)
        else:  # C·w by polarization of the quadratic c(v) = Jᵀ·m·J̇(v)·v
            w = np.broadcast_to(np.asarray(w, dtype=float), np.shape(X))
            extra = 0.25 * (self._bias(X, Xd + w) - self._bias(X, Xd - w))
        return M, cw + (Jt_m @ extra[..., None])[..., 0], G, J
