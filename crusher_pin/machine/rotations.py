"""Orientation helpers for the task coordinates Θ = (α, β, γ): R = Rz(γ)·Ry(β)·Rx(α).

All functions accept a single angle triple (3,) or a batch (..., 3).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin


def rpy_matrix(theta: np.ndarray) -> np.ndarray:
    """Rotation matrix Rz(γ)·Ry(β)·Rx(α), shape (..., 3, 3)."""
    if np.ndim(theta) == 1:
        return pin.rpy.rpyToMatrix(np.asarray(theta, dtype=float))
    a, b, g = np.moveaxis(np.asarray(theta, dtype=float), -1, 0)
    ca, sa, cb, sb, cg, sg = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(g), np.sin(g)
    R = np.stack([
        cg * cb, cg * sb * sa - sg * ca, cg * sb * ca + sg * sa,
        sg * cb, sg * sb * sa + cg * ca, sg * sb * ca - cg * sa,
        -sb, cb * sa, cb * ca,
    ], axis=-1)
    return R.reshape(R.shape[:-1] + (3, 3))


def matrix_rpy(R: np.ndarray) -> np.ndarray:
    """Angles (α, β, γ) of a rotation matrix, β in (-π/2, π/2); shape (..., 3)."""
    if np.ndim(R) == 2:
        return pin.rpy.matrixToRpy(np.asarray(R, dtype=float))
    R = np.asarray(R, dtype=float)
    beta = np.arcsin(-np.clip(R[..., 2, 0], -1.0, 1.0))
    alpha = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    gamma = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return np.stack([alpha, beta, gamma], axis=-1)


def euler_rate_matrix(theta: np.ndarray) -> np.ndarray:
    """E(Θ) with ω = E·Θ̇, ω the angular velocity in base axes; shape (..., 3, 3)."""
    if np.ndim(theta) == 1:
        cb, sb, cg, sg = (math.cos(theta[1]), math.sin(theta[1]), math.cos(theta[2]),
                          math.sin(theta[2]))
        return np.array([[cg * cb, -sg, 0.0], [sg * cb, cg, 0.0], [-sb, 0.0, 1.0]])
    _, b, g = np.moveaxis(np.asarray(theta, dtype=float), -1, 0)
    cb, sb, cg, sg = np.cos(b), np.sin(b), np.cos(g), np.sin(g)
    z = np.zeros_like(b)
    E = np.stack([cg * cb, -sg, z, sg * cb, cg, z, -sb, z, z + 1.0], axis=-1)
    return E.reshape(E.shape[:-1] + (3, 3))


def euler_rate_matrix_dot(theta: np.ndarray, theta_dot: np.ndarray) -> np.ndarray:
    """Ė(Θ, Θ̇), the time derivative of :func:`euler_rate_matrix`; shape (..., 3, 3)."""
    if np.ndim(theta) == 1:
        cb, sb, cg, sg = (math.cos(theta[1]), math.sin(theta[1]), math.cos(theta[2]),
                          math.sin(theta[2]))
        bd, gd = theta_dot[1], theta_dot[2]
        return np.array([[-sg * gd * cb - cg * sb * bd, -cg * gd, 0.0],
                         [cg * gd * cb - sg * sb * bd, -sg * gd, 0.0],
                         [-cb * bd, 0.0, 0.0]])
    _, b, g = np.moveaxis(np.asarray(theta, dtype=float), -1, 0)
    _, bd, gd = np.moveaxis(np.asarray(theta_dot, dtype=float), -1, 0)
    cb, sb, cg, sg = np.cos(b), np.sin(b), np.cos(g), np.sin(g)
    z = np.zeros_like(b)
    Ed = np.stack([
        -sg * gd * cb - cg * sb * bd, -cg * gd, z,
        cg * gd * cb - sg * sb * bd, -sg * gd, z,
        -cb * bd, z, z,
    ], axis=-1)
    return Ed.reshape(Ed.shape[:-1] + (3, 3))


def euler_rates(theta: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Θ̇ = E(Θ)⁻¹·ω in closed form (det E = cos β); shapes (..., 3)."""
    if np.ndim(theta) == 1 and np.ndim(omega) == 1:
        cb, sb, cg, sg = (math.cos(theta[1]), math.sin(theta[1]), math.cos(theta[2]),
                          math.sin(theta[2]))
        wx, wy, wz = omega
        ad = (cg * wx + sg * wy) / cb
        return np.array([ad, cg * wy - sg * wx, wz + sb * ad])
    theta, omega = np.asarray(theta, dtype=float), np.asarray(omega, dtype=float)
    b, g = theta[..., 1], theta[..., 2]
    cb, sb, cg, sg = np.cos(b), np.sin(b), np.cos(g), np.sin(g)
    wx, wy, wz = omega[..., 0], omega[..., 1], omega[..., 2]
    ad = (cg * wx + sg * wy) / cb
    out = np.empty(np.broadcast_shapes(theta.shape, omega.shape))
    out[..., 0], out[..., 1], out[..., 2] = ad, cg * wy - sg * wx, wz + sb * ad
    return out


def angles_and_rates(R: list, omega: list) -> tuple[float, ...]:
    """(α, β, γ, α̇, β̇, γ̇) of a rotation matrix given as its nine entries row by row
    (``R.ravel().tolist()``) and an angular velocity ω [rad/s] in base axes: the angles by
    Pinocchio's ``matrixToRpy`` formulas (β = atan2(−R₂₀, √(R₂₁² + R₂₂²))) and the rates by
    :func:`euler_rates`, in scalar arithmetic (an engine's task state at every step). At
    β = ±90° (outside any workspace) Pinocchio's own treatment of the singular case."""
    r00, _, _, r10, _, _, r20, r21, r22 = R
    wx, wy, wz = omega
    cb = math.sqrt(r21 * r21 + r22 * r22)
    if cb < 1e-9:
        theta = matrix_rpy(np.reshape(np.asarray(R, dtype=float), (3, 3)))
        return (*theta.tolist(), *euler_rates(theta, np.asarray(omega, dtype=float)).tolist())
    beta, gamma = math.atan2(-r20, cb), math.atan2(r10, r00)
    cg, sg = math.cos(gamma), math.sin(gamma)
    ad = (cg * wx + sg * wy) / math.cos(beta)
    return (math.atan2(r21, r22), beta, gamma, ad, cg * wy - sg * wx, wz + math.sin(beta) * ad)


def euler_moment(theta: np.ndarray, d: np.ndarray) -> np.ndarray:
    """m = E(Θ)⁻ᵀ·d: the moment [N·m, base axes] whose generalized force on Θ is d."""
    b, g = theta[1], theta[2]
    cb, sb, cg, sg = math.cos(b), math.sin(b), math.cos(g), math.sin(g)
    a = (d[0] + sb * d[2]) / cb
    return np.array([cg * a - sg * d[1], sg * a + cg * d[1], d[2]])
