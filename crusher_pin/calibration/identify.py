"""Identification: the 42 parameters that best explain a campaign, and what they are worth.

:func:`identify` minimises Σ r_ij(θ)² (the inverse-kinematics residuals of
:mod:`crusher_pin.calibration.model`) by Levenberg-Marquardt (scipy's ``least_squares`` with
the analytic Jacobian), from the nominal geometry. :func:`pose_errors` measures what the
result is for: the pose the calibrated geometry computes from the real machine's readings,
against the true pose, along the gyration and over the workspace.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from ..control.chain.sensors import EncoderSensor
from ..machine import kinematics
from ..machine.parameters import CrusherParameters
from . import model
from .campaign import Campaign


@dataclass(frozen=True)
class Calibration:
    """An identified machine: ``params`` (the nominal ones with the identified hinge points
    and encoder offsets), θ, the identification Jacobian's singular values and condition
    number at the solution, and the residuals' RMS before (nominal θ) and after [m]."""

    params: CrusherParameters
    theta: np.ndarray
    singular_values: np.ndarray
    directions: np.ndarray  # (42, 42) the right singular vectors, rows, σ descending
    condition_number: float
    residual_rms_before: float
    residual_rms_after: float
    poses: int


def identify(campaign: Campaign, nominal: CrusherParameters) -> Calibration:
    """The least-squares θ of ``campaign`` from the nominal geometry (see the module
    docstring), each pose's residuals whitened by the noise they carry
    (:func:`model.whitening` at the nominal geometry: the maximum-likelihood weighting). A
    campaign with too few poses, or one whose Jacobian leaves a direction unidentified, is
    refused before any fitting (:func:`model.check_identifiable`)."""
    theta0 = model.theta_of(nominal)
    poses, readings = campaign.poses, campaign.readings
    n = len(poses)
    W = model.whitening(theta0, poses, campaign.pose_noise, campaign.reading_noise)

    def weighted(theta):
        return (W @ model.residuals(theta, poses, readings).reshape(n, 6, 1)).ravel()

    def weighted_jacobian(theta):
        return (W @ model.jacobian(theta, poses).reshape(n, 6, -1)).reshape(6 * n, -1)

    model.check_identifiable(weighted_jacobian(theta0), n)
    fit = least_squares(weighted, theta0, jac=weighted_jacobian, method="lm", x_scale=1e-4,
                        xtol=1e-15, ftol=1e-15, gtol=1e-15)
    J = weighted_jacobian(fit.x)
    ident = model.identifiability(J)
    rms = lambda th: float(np.sqrt(np.mean(model.residuals(th, poses, readings) ** 2)))  # noqa: E731
    return Calibration(params=model.params_of(fit.x, nominal), theta=fit.x,
                       singular_values=np.asarray(ident["singular_values"]),
                       directions=np.linalg.svd(J, full_matrices=False)[2],
                       condition_number=ident["condition_number"],
                       residual_rms_before=rms(theta0), residual_rms_after=rms(fit.x),
                       poses=len(poses))


def pose_errors(believed: CrusherParameters, machine: CrusherParameters, poses: np.ndarray,
                encoder_resolution: float = 1e-6) -> np.ndarray:
    """(n, 6) X̂ − X [m, rad]: the pose the ``believed`` geometry computes (forward
    kinematics of the readings minus its encoder offsets) from the real ``machine``'s
    noise-free readings (rounded to ``encoder_resolution``) at its true poses."""
    sensor = EncoderSensor(encoder_resolution, 0.0, offsets=machine.encoder_offsets)
    lengths = model.predicted_readings(model.theta_of(machine.replace(
        encoder_offsets=(0.0,) * 6)), poses)
    geom = kinematics.geometry_from_params(believed)
    offsets = np.asarray(believed.encoder_offsets)
    out = np.empty_like(np.asarray(poses, dtype=float))
    for j, (X, l) in enumerate(zip(poses, lengths)):
        reading = sensor.read(None, None, l)[2]
        out[j] = kinematics.forward_kinematics(geom, reading - offsets, X)[0] - X
    return out


def rms(errors: np.ndarray) -> np.ndarray:
    """(6,) the RMS of pose errors per coordinate [m, rad]."""
    return np.sqrt(np.mean(np.asarray(errors) ** 2, axis=0))
