"""Frame registration (docs/calibration.md, issue 48): the instrument's frame is never the base
frame, so the campaign's poses are brought into it before the fit.

A laser tracker or a CMM measures the mantle's target in its own frame. Before the campaign it
measures k ≥ 3 reference points whose base-frame coordinates are known (fixture holes or nests
on the base, from the drawing or a CMM of the base): the rigid transform x_I = R·x_B + t that
best maps them is the registration (:func:`register`: the least-squares rotation of Kabsch,
1976, by the SVD of the points' cross-covariance). The residual of the fit is reported: it is
the reference points' own error, and the frame's uncertainty follows from it. Each measured
pose is then the target's pose in the base frame, (Rᵀ·R_m, Rᵀ·(p_m − t))
(:func:`to_base`).

The gauge the 42 parameters keep: the base frame is the reference points'; the target's
frame is the mantle's (its hinge points a_i are identified in it).

Without registration a 1 mm / 1 mrad frame error is absorbed by the hinges without trace
(the residual does not change) and the calibrated geometry is off by it.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .. import io
from ..errors import ConfigurationError
from ..machine.rotations import matrix_rpy, rpy_matrix
from .campaign import Campaign

HEADER = ("x_base_m", "y_base_m", "z_base_m", "x_instrument_m", "y_instrument_m",
          "z_instrument_m")
#: [m] reference points whose registration leaves more than this RMS residual do not belong
#: together (CHOSEN: 100× a laser tracker's 10 µm; a point mislabelled is millimetres off)
MISFIT = 1e-3


@dataclass(frozen=True)
class Registration:
    """x_I = R·x_B + t: the instrument's frame against the base frame; ``residual_rms`` [m]
    the reference points' misfit, ``points`` their number."""

    R: np.ndarray
    t: np.ndarray
    residual_rms: float
    points: int

    def describe(self) -> dict:
        """The frame as numbers for calibration.json: t [m], its roll-pitch-yaw [rad], the
        residual [m], the points."""
        return {"translation_m": self.t.tolist(), "rpy_rad": matrix_rpy(self.R).tolist(),
                "residual_rms_m": self.residual_rms, "points": self.points}


def register(base_points, measured_points) -> Registration:
    """The rigid transform mapping ``base_points`` (k, 3) [m] onto ``measured_points`` (k, 3)
    (the same points as the instrument measured them), least squares (the module
    docstring). At least 3 points not on a line; a misfit beyond :data:`MISFIT` is refused."""
    B = np.asarray(base_points, dtype=float)
    M = np.asarray(measured_points, dtype=float)
    if B.ndim != 2 or B.shape[1:] != (3,) or B.shape != M.shape:
        raise ConfigurationError(f"reference points: base and measured must be (k, 3) alike, "
                                 f"got {B.shape} and {M.shape}")
    if not (np.all(np.isfinite(B)) and np.all(np.isfinite(M))):
        raise ConfigurationError("reference points must be finite")
    k = len(B)
    cb, cm = B.mean(axis=0), M.mean(axis=0)
    if k < 3 or np.linalg.svd(B - cb, compute_uv=False)[1] < 1e-6 * max(1.0, np.abs(B).max()):
        raise ConfigurationError(f"{k} reference point(s) on a line cannot fix a frame: give "
                                 f"at least 3 not in a line")
    U, _, Vt = np.linalg.svd((M - cm).T @ (B - cb))
    d = np.sign(np.linalg.det(U @ Vt))
    R = U @ np.diag([1.0, 1.0, d]) @ Vt
    t = cm - R @ cb
    rms = float(np.sqrt(np.mean(np.sum((B @ R.T + t - M) ** 2, axis=1))))
    if rms > MISFIT:
        raise ConfigurationError(f"the reference points misfit by {1e3 * rms:.3g} mm RMS after "
                                 f"the best registration (beyond {1e3 * MISFIT:g} mm): a point "
                                 f"mislabelled, or in other units?")
    return Registration(R, t, rms, k)


def to_base(campaign: Campaign, reg: Registration) -> Campaign:
    """The campaign with its poses (the target in the instrument's frame) brought into the
    base frame by the registration ``reg``."""
    p, th = campaign.poses[:, :3], campaign.poses[:, 3:]
    Rm = rpy_matrix(th)
    RB = np.einsum("ji,njk->nik", reg.R, Rm)  # Rᵀ·R_m
    pB = (p - reg.t) @ reg.R  # Rᵀ·(p − t) as rows
    out = np.hstack([pB, np.array([matrix_rpy(r) for r in RB])])
    return replace(campaign, poses=out)


def from_base(campaign: Campaign, reg: Registration) -> Campaign:
    """The campaign as the instrument would measure it in its frame (the inverse of
    :func:`to_base`: for simulating one)."""
    p, th = campaign.poses[:, :3], campaign.poses[:, 3:]
    RI = np.einsum("ij,njk->nik", reg.R, rpy_matrix(th))
    out = np.hstack([p @ reg.R.T + reg.t, np.array([matrix_rpy(r) for r in RI])])
    return replace(campaign, poses=out)


def read_points(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """((k, 3), (k, 3)) the reference points of a CSV with the header :data:`HEADER` [m]: each
    point in the base frame and as the instrument measured it."""
    path = Path(path)
    text = io.read_text(path, "reference points file", ConfigurationError)
    rows = list(csv.reader(text.splitlines()))
    if not rows or tuple(c.strip() for c in rows[0]) != HEADER:
        raise ConfigurationError(f"{path}: the first line must be the header {','.join(HEADER)}")
    data = []
    for line, row in enumerate(rows[1:], start=2):
        if not row:
            continue
        try:
            values = [float(c) for c in row]
        except ValueError:
            raise ConfigurationError(f"{path}: line {line} is not six numbers") from None
        if len(values) != 6 or not all(math.isfinite(v) for v in values):
            raise ConfigurationError(f"{path}: line {line} must be six finite numbers")
        data.append(values)
    if not data:
        raise ConfigurationError(f"{path}: no reference points below the header")
    data = np.array(data)
    return data[:, :3], data[:, 3:]
