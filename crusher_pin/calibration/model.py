"""The 42-parameter kinematic model of a Gough platform and its identification Jacobian.

θ = (b_1 … b_6, a_1 … a_6, o_1 … o_6): the base hinge points b_i in the base frame, the mantle
hinge points a_i in the mantle frame (36 coordinates [m]) and the encoders' zero offsets o_i
[m] (6), the standard model of Masory, Wang & Zhuang (1993). An encoder at pose X reads
y_i = |p + R·a_i − b_i| + o_i. The inverse-kinematics residual of a measured pose X_j and the
readings y_j at it is

    r_ij(θ) = |p_j + R_j·a_i − b_i| − (y_ij − o_i)

with the analytic derivatives ∂r/∂b_i = −u_ij, ∂r/∂a_i = R_jᵀ·u_ij, ∂r/∂o_i = 1 (u_ij the unit
leg vector). The gauge: the instrument's frame is the base frame and its target defines the
mantle frame, so no frame parameters are identified (docs/calibration.md).
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigurationError
from ..machine.parameters import CrusherParameters
from ..machine.rotations import rpy_matrix

N_PARAMETERS = 42
NAMES = tuple([f"b{i}.{c}" for i in range(1, 7) for c in "xyz"]
              + [f"a{i}.{c}" for i in range(1, 7) for c in "xyz"]
              + [f"o{i}" for i in range(1, 7)])


def theta_of(params: CrusherParameters) -> np.ndarray:
    """(42,) θ of a parameter set: its hinge points (offsets included) and encoder offsets [m]."""
    return np.concatenate([params.base_points.ravel(), params.mantle_points.ravel(),
                           np.asarray(params.encoder_offsets, dtype=float)])


def params_of(theta: np.ndarray, nominal: CrusherParameters) -> CrusherParameters:
    """The parameter set whose hinge points and encoder offsets are θ; everything else (masses,
    stroke, chamber) from ``nominal``. The hinge points are written as offsets from the
    nominal circle points (how a parameter file carries them)."""
    theta = np.asarray(theta, dtype=float)
    circle = nominal.replace(base_offsets=None, mantle_offsets=None)
    return nominal.replace(
        base_offsets=theta[:18].reshape(6, 3) - circle.base_points,
        mantle_offsets=theta[18:36].reshape(6, 3) - circle.mantle_points,
        encoder_offsets=tuple(theta[36:]))


def _legs(theta: np.ndarray, poses: np.ndarray):
    """(p + R·a − b, R) per pose and leg: (n, 6, 3), (n, 3, 3)."""
    b, a = theta[:18].reshape(6, 3), theta[18:36].reshape(6, 3)
    R = rpy_matrix(poses[:, 3:])
    legs = poses[:, None, :3] + np.einsum("nij,kj->nki", R, a) - b[None]
    return legs, R


def predicted_readings(theta: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """(n, 6) the noise-free readings [m] of a machine θ at poses (n, 6) [m, rad]."""
    theta = np.asarray(theta, dtype=float)
    legs, _ = _legs(theta, np.atleast_2d(poses))
    return np.linalg.norm(legs, axis=-1) + theta[36:]


def residuals(theta: np.ndarray, poses: np.ndarray, readings: np.ndarray) -> np.ndarray:
    """(6n,) the inverse-kinematics residuals r_ij [m], pose-major."""
    return (predicted_readings(theta, poses) - readings).ravel()


def jacobian(theta: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """(6n, 42) ∂r/∂θ of :func:`residuals` (analytic; see the module docstring)."""
    theta = np.asarray(theta, dtype=float)
    poses = np.atleast_2d(poses)
    legs, R = _legs(theta, poses)
    u = legs / np.linalg.norm(legs, axis=-1, keepdims=True)
    n = len(poses)
    J = np.zeros((n, 6, N_PARAMETERS))
    for i in range(6):
        J[:, i, 3 * i:3 * i + 3] = -u[:, i]
        J[:, i, 18 + 3 * i:18 + 3 * i + 3] = np.einsum("nji,nj->ni", R, u[:, i])
        J[:, i, 36 + i] = 1.0
    return J.reshape(6 * n, N_PARAMETERS)


def information(theta: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """(n, 42, 42) each pose's contribution J_jᵀ·J_j to the information matrix [-]."""
    J = jacobian(theta, poses).reshape(len(np.atleast_2d(poses)), 6, N_PARAMETERS)
    return np.einsum("nki,nkj->nij", J, J)


def identifiability(J: np.ndarray, rcond: float = 1e-8) -> dict:
    """The singular values of an identification Jacobian, its condition number and the
    directions it cannot see (singular values below ``rcond`` × the largest), each named by
    its largest parameters."""
    _, s, Vt = np.linalg.svd(J, full_matrices=False)
    blind = [k for k in range(len(s)) if s[k] < rcond * s[0]]
    if J.shape[0] < J.shape[1]:
        blind += list(range(len(s), J.shape[1]))
        Vt = np.linalg.svd(J, full_matrices=True)[2]
    directions = []
    for k in blind:
        v = Vt[k]
        top = np.argsort(-np.abs(v))[:3]
        directions.append(" + ".join(f"{v[j]:+.2f}·{NAMES[j]}" for j in top))
    return {"singular_values": s.tolist(),
            "condition_number": float(s[0] / s[-1]) if s[-1] > 0 else float("inf"),
            "unidentified": directions}


def observability(J: np.ndarray, poses: int) -> dict:
    """The observability indices of an identification Jacobian J (its columns as they are:
    here whitened rows, θ in metres) over ``poses`` poses, from its singular values
    σ_1 ≥ … ≥ σ_m: O1 = (σ_1⋯σ_m)^{1/m}/√poses (Borm & Menq 1991), O2 = σ_m/σ_1 (the inverse
    condition number, Driels & Pathre), O3 = σ_m (the smallest, Nahvi, Hollerbach & Hayward
    1994), O4 = σ_m²/σ_1 (the noise amplification index, Nahvi & Hollerbach 1996),
    O5 = 1/Σ 1/σ_i (Sun & Hollerbach 2008). Larger is better for each."""
    s = np.linalg.svd(np.asarray(J, dtype=float), compute_uv=False)
    if s[-1] <= 0:
        return dict.fromkeys(("O1", "O2", "O3", "O4", "O5"), 0.0)
    return {"O1": float(np.exp(np.mean(np.log(s))) / np.sqrt(poses)), "O2": float(s[-1] / s[0]),
            "O3": float(s[-1]), "O4": float(s[-1] ** 2 / s[0]),
            "O5": float(1.0 / np.sum(1.0 / s))}


def check_identifiable(J: np.ndarray, poses: int) -> dict:
    """:func:`identifiability`, refusing a design that leaves a direction unidentified
    (:class:`ConfigurationError` naming the counts or the directions)."""
    if 6 * poses < N_PARAMETERS:
        raise ConfigurationError(f"{poses} poses give {6 * poses} equations for "
                                 f"{N_PARAMETERS} parameters: at least "
                                 f"{-(-N_PARAMETERS // 6)} poses are needed")
    ident = identifiability(J)
    if ident["unidentified"]:
        raise ConfigurationError(f"the campaign cannot identify {len(ident['unidentified'])} "
                                 f"direction(s) of the 42 parameters: "
                                 + "; ".join(ident["unidentified"][:3])
                                 + " (add poses that move these legs differently)")
    return ident


def pose_jacobian(theta: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """(n, 6, 6) ∂y/∂X of the six readings at each of ``poses`` (n, 6) [m, rad]: u_i and
    (R·a_i × u_i)ᵀ·E (ω = E·Θ̇)."""
    from ..machine.rotations import euler_rate_matrix

    poses = np.atleast_2d(poses)
    legs, R = _legs(np.asarray(theta, dtype=float), poses)
    u = legs / np.linalg.norm(legs, axis=-1, keepdims=True)
    a = np.asarray(theta, dtype=float)[18:36].reshape(6, 3)
    Ra = np.einsum("nij,kj->nki", R, a)
    E = euler_rate_matrix(poses[:, 3:])
    return np.concatenate([u, np.einsum("nki,nij->nkj", np.cross(Ra, u), E)], axis=-1)


def pose_covariance(theta: np.ndarray, covariance: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """(n, 6, 6) the covariance [m², rad²] of the pose the geometry θ computes from readings
    at ``poses``, from θ's ``covariance``: y = l(X, θ) held, δX = −(∂y/∂X)⁻¹·(∂y/∂θ)·δθ."""
    poses = np.atleast_2d(poses)
    A = -np.linalg.solve(pose_jacobian(theta, poses),
                         jacobian(theta, poses).reshape(len(poses), 6, -1))
    return np.einsum("nij,jk,nlk->nil", A, covariance, A)


def whitening(theta: np.ndarray, poses: np.ndarray, pose_noise: tuple[float, float],
              reading_noise: float) -> np.ndarray:
    """(n, 6, 6) W_j with W_j·Σ_j·W_jᵀ = I, Σ_j the covariance of pose j's residuals: the
    instrument's noise δX enters them as J_X·δX (J_X = ∂l/∂X at the measured pose), the
    readings' as ``reading_noise`` [m] (σ; quantisation r/√12 and white noise). Weighting the
    residuals by W makes the least squares the maximum-likelihood estimate (to first order)."""
    poses = np.atleast_2d(poses)
    Jx = pose_jacobian(theta, poses)
    sp, so = pose_noise
    cov_x = np.diag([sp ** 2] * 3 + [so ** 2] * 3)
    cov = np.einsum("nki,ij,nlj->nkl", Jx, cov_x, Jx) + reading_noise ** 2 * np.eye(6)
    return np.linalg.inv(np.linalg.cholesky(cov))
