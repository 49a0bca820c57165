"""Closed-form kinematics of the crusher's Stewart-Gough platform.

Task coordinates X = (x, y, z, α, β, γ) [m, rad] (docs/lagrange.md, Coordinates). Leg i joins the
base hinge b_i (base frame) to the mantle hinge a_i (mantle frame); its length
is l_i = ‖p + R·a_i − b_i‖ and l̇ = J(X)·Ẋ.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import (
    ConvergenceError,
    InvalidInputError,
    JointLimitError,
    SingularityError,
    StrokeLimitError,
)
from .rotations import euler_rate_matrix, rpy_matrix


@dataclass(frozen=True)
class LegGeometry:
    """Geometry the kinematics needs, read from the loaded model (SI).

    ``base_points`` (6, 3) b_i and ``hinge_rotations`` (6, 3, 3) of the base
    universal joints in the base frame; ``mantle_points`` (6, 3) a_i in the
    mantle frame; ``home_directions`` (6, 3) unit legs at home; stroke [m];
    ``cone_limit`` [rad]; ``condition_limit`` of the dimensionless Jacobian
    whose rotation columns are divided by ``length_scale`` [m] (R_p).
    """

    base_points: np.ndarray
    hinge_rotations: np.ndarray
    mantle_points: np.ndarray
    home_directions: np.ndarray
    stroke_min: float
    stroke_max: float
    cone_limit: float
    condition_limit: float
    length_scale: float


def geometry_from_params(params) -> LegGeometry:
    """The :class:`LegGeometry` a :class:`CrusherParameters` describes (as the URDF does)."""
    from .model_text import hinge_frames

    return LegGeometry(
        base_points=params.base_points, hinge_rotations=hinge_frames(params),
        mantle_points=params.mantle_points, home_directions=params.home_leg_directions,
        stroke_min=params.stroke_min, stroke_max=params.stroke_max,
        cone_limit=params.cone_limit, condition_limit=params.condition_limit,
        length_scale=params.mantle_radius,
    )


def float_array(x: object, name: str, what: str = "numbers") -> np.ndarray:
    """``x`` as a float array, or :class:`InvalidInputError` naming ``name`` and the value
    (text, None, ragged lists, objects: what NumPy cannot read as numbers)."""
    try:
        return np.asarray(x, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInputError(f"{name} must be {what}, got {x!r:.80}") from None


#: the largest magnitude an input of the machine may have in SI units (m, rad, m/s, N, ...):
#: far beyond any value of a 1 m machine, and small enough that its square cannot overflow
MAX_MAGNITUDE = 1e9


def as_vector(x: object, n: int, name: str) -> np.ndarray:
    """``x`` as a finite float array of shape (n,) within ±:data:`MAX_MAGNITUDE`, else
    :class:`InvalidInputError`."""
    arr = float_array(x, name, f"{n} numbers")
    if arr.shape != (n,):
        raise InvalidInputError(f"{name} must have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name} must be finite, got {arr.tolist()}")
    if np.abs(arr).max() > MAX_MAGNITUDE:
        raise InvalidInputError(f"{name} = {arr.tolist()} is beyond any value of this machine "
                                f"(|{name}_i| <= {MAX_MAGNITUDE:g} in SI units)")
    return arr


def leg_vectors(geom: LegGeometry, X: np.ndarray):
    """(R, Ra, d, l, u): rotation, R·a_i (6,3), legs d_i = p + R·a_i − b_i (6,3),
    lengths (6,) [m] and unit directions (6,3), all in base axes."""
    R = rpy_matrix(X[3:])
    Ra = geom.mantle_points @ R.T
    d = X[:3] + Ra - geom.base_points
    l = np.sqrt((d * d).sum(1))
    return R, Ra, d, l, d / l[:, None]


def leg_lengths(geom: LegGeometry, X: np.ndarray) -> np.ndarray:
    """(6,) actuator lengths, hinge to hinge [m]."""
    return leg_vectors(geom, X)[3]


_NEXT, _PREV = [1, 2, 0], [2, 0, 1]


def jacobian_from(Ra: np.ndarray, u: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """(6, 6) leg Jacobian from R·a_i and u_i: row i = [u_iᵀ, ((R·a_i) × u_i)ᵀ·E(Θ)]."""
    J = np.empty((6, 6))
    J[:, :3] = u
    J[:, 3:] = (Ra[:, _NEXT] * u[:, _PREV] - Ra[:, _PREV] * u[:, _NEXT]) @ euler_rate_matrix(theta)
    return J


def jacobian(geom: LegGeometry, X: np.ndarray) -> np.ndarray:
    """(6, 6) J(X) with l̇ = J·Ẋ [m/m, m/rad]."""
    _, Ra, _, _, u = leg_vectors(geom, X)
    return jacobian_from(Ra, u, X[3:])


def condition_number(geom: LegGeometry, J: np.ndarray) -> float:
    """Condition number of J with its rotation columns divided by the length scale."""
    Jd = J.copy()
    Jd[:, 3:] /= geom.length_scale
    s = np.linalg.svd(Jd, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")


def check_workspace(geom: LegGeometry, X: np.ndarray) -> None:
    """Raise unless X is inside the workspace: stroke, hinge cone, singularity."""
    _, Ra, _, l, u = leg_vectors(geom, X)
    check_lengths(geom, l)
    tilt = np.arccos(np.clip((u * geom.home_directions).sum(1), -1.0, 1.0))
    k = int(np.argmax(tilt))
    if tilt[k] > geom.cone_limit:
        raise JointLimitError(k + 1, float(tilt[k]), geom.cone_limit)
    cond = condition_number(geom, jacobian_from(Ra, u, X[3:]))
    if cond > geom.condition_limit:
        raise SingularityError(cond, geom.condition_limit)


def check_lengths(geom: LegGeometry, l: np.ndarray) -> None:
    """Raise :class:`StrokeLimitError` for the first leg outside its stroke."""
    if geom.stroke_min <= l.min() and l.max() <= geom.stroke_max:
        return
    bad = np.flatnonzero((l < geom.stroke_min) | (l > geom.stroke_max))
    if bad.size:
        k = int(bad[0])
        raise StrokeLimitError(k + 1, float(l[k]), geom.stroke_min, geom.stroke_max)


def in_workspace(geom: LegGeometry, X: np.ndarray) -> bool:
    """True when :func:`check_workspace` would not raise."""
    try:
        check_workspace(geom, X)
    except (StrokeLimitError, JointLimitError, SingularityError):
        return False
    return True


def forward_kinematics(geom: LegGeometry, l: np.ndarray, X_guess: np.ndarray,
                       tol: float = 1e-13, max_iter: int = 30) -> tuple[np.ndarray, int]:
    """Newton's method on l(X) = l with the analytic Jacobian.

    Returns (X, iterations). Converged when every leg length matches to
    ``tol`` [m]; raises :class:`ConvergenceError` otherwise.
    """
    check_lengths(geom, l)
    X = X_guess.copy()
    for it in range(max_iter + 1):
        _, Ra, _, lx, u = leg_vectors(geom, X)
        r = lx - l
        err = float(np.max(np.abs(r)))
        if err <= tol:
            return X, it
        J = jacobian_from(Ra, u, X[3:])
        try:
            X -= np.linalg.solve(J, r)
        except np.linalg.LinAlgError:
            break
        if not np.all(np.isfinite(X)):
            break
    raise ConvergenceError(
        f"forward kinematics did not converge: length residual {err:.3g} m after "
        f"{it} iterations (tolerance {tol:.3g} m)"
    )


def sample_poses(geom: LegGeometry, home: np.ndarray, n: int, rng: np.random.Generator,
                 span: np.ndarray | None = None) -> np.ndarray:
    """(n, 6) random poses inside the workspace, uniform in a box about home.

    ``span`` gives the half-widths [m, m, m, rad, rad, rad] of the box
    (default 40 mm and 6°, 6°, 10°); poses outside the workspace are rejected.
    """
    if span is None:
        span = np.array([0.04, 0.04, 0.04, np.radians(6), np.radians(6), np.radians(10)])
    out = []
    while len(out) < n:
        X = home + rng.uniform(-1.0, 1.0, 6) * span
        if in_workspace(geom, X):
            out.append(X)
    return np.array(out)
