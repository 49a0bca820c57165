"""Identification: the 42 parameters that best explain a campaign, and what they are worth.

:func:`identify` minimises Σ r_ij(θ)² (the inverse-kinematics residuals of
:mod:`crusher_pin.calibration.model`) by Levenberg-Marquardt (scipy's ``least_squares`` with
the analytic Jacobian), from the nominal geometry. :func:`pose_errors` measures what the
result is for: the pose the calibrated geometry computes from the real machine's readings,
against the true pose, along the gyration and over the workspace.

What the fit is worth (GUM: the uncertainty of a measurement result), from the whitened
residuals r_w (each pose's six residuals times W_j, unit variance if the noise model holds)
and the whitened Jacobian J at the solution:

- **χ² = Σ r_w²** against its 6n − 42 degrees of freedom, and the probability of a larger
  one if the model and the noise are right (``chi2_p``): a p-value near 0 says the model
  misses something (or the stated noise is too small);
- **the covariance** of θ, s²·(JᵀJ)⁻¹ with s² = χ²/dof (the noise scaled to what the
  residuals show, the usual a-posteriori estimate), and each value's **standard
  uncertainty** √diag;
- **normalised residuals**: each reading's residual over its standard deviation as the fit
  leaves it, r / (σ·√(1 − h)), σ its noise (the instrument's through the pose and the
  encoder's) and h its leverage (the hat matrix's diagonal, taken on the whitened rows);
- **outliers**: while the largest normalised residual exceeds :data:`OUTLIER_Z` the pose
  holding it is excluded and the campaign fitted again (at most :data:`MAX_OUTLIERS` of its
  poses): a pose measured wrong, or one leg's reading wrong, is named and reported, not
  absorbed. A pose whose readings leave their fit on more than one leg is called the pose's
  error; on one leg, that reading's.

**A prior toward the drawing** (``prior``, the drawing's tolerance σ_p [m]): 42 more whitened
rows (θ − θ₀)/σ_p, the maximum a-posteriori estimate of a machine built within its tolerance.
The directions the campaign does not see (a hinge moved along its leg against its encoder's
offset) then stay at the drawing instead of wandering by their noise, and their uncertainty
is the tolerance, not the data's; the covariance is (JᵀJ/s² + I/σ_p²)⁻¹. With a prior a
campaign that leaves a direction unidentified is fitted, not refused.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares
from scipy.stats import chi2 as chi2_distribution

from ..control.chain.sensors import EncoderSensor
from ..errors import ConfigurationError
from ..machine import kinematics
from ..machine.parameters import CrusherParameters
from . import model
from .campaign import Campaign, check_plausible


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
    #: χ² of the whitened residuals, its degrees of freedom, P(χ² larger | the model holds)
    chi2: float = float("nan")
    dof: int = 0
    chi2_p: float = float("nan")
    covariance: np.ndarray | None = None  # (42, 42) of θ [m²], s²·(JᵀJ)⁻¹
    #: the campaign's rows excluded as outliers: {"row" (0-based), "legs" (1-based, the
    #: readings beyond OUTLIER_Z), "normalised_residual" (the largest), "what"}
    outliers: list = field(default_factory=list)
    #: (n, 6) each kept reading's normalised residual (the rows not excluded, in order)
    normalised_residuals: np.ndarray | None = None
    #: the observability indices O1 … O5 of the whitened Jacobian (:func:`model.observability`)
    observability: dict = field(default_factory=dict)

    @property
    def uncertainty(self) -> np.ndarray:
        """(42,) the standard uncertainty of each identified value [m] (√diag of the
        covariance)."""
        return np.sqrt(np.diag(self.covariance))


#: [m, rad] the pose's accuracy along the gyration a calibration is for (issue 31's target)
TARGET = (5e-6, 5e-6)
#: a campaign whose predicted pose uncertainty along the gyration exceeds this × TARGET is
#: too weak to reach it and is refused before the fit (CHOSEN: 60 designed poses predict
#: 1.8 µm / 3.7 µrad at most, 60 random ones up to 6.7 µrad at most, RMS less)
WEAK = 2.0
#: [m] a campaign (without a prior) whose design leaves a parameter's predicted uncertainty
#: above this is refused too: the fit would leave the model's linear range about the drawing
#: (CHOSEN: 60-pose campaigns, designed or random, predict 0.4-0.7 mm at most; poses confined
#: to the gyration, to ±2 mm / ±0.2° of home or 7 of them, 130-180 mm)
PARAMETER_LIMIT = 5e-3
#: a reading whose normalised residual exceeds this is an outlier (CHOSEN: among the 360
#: readings of a 60-pose campaign a Gaussian one exceeds 5σ with probability ~2e-4)
OUTLIER_Z = 5.0
MAX_OUTLIERS = 0.1  # of the campaign's poses, at most, excluded (CHOSEN: beyond, it is bad)


def check_duplicates(campaign: Campaign) -> None:
    """A :class:`ConfigurationError` naming the first two rows (1-based, as a file's data
    lines) that repeat a pose and its readings: a campaign pasted twice counts each pose once
    in truth, twice in the fit."""
    rows = np.hstack([campaign.poses, campaign.readings])
    seen: dict = {}
    for k, row in enumerate(rows):
        key = row.tobytes()
        if key in seen:
            raise ConfigurationError(f"campaign rows {seen[key] + 1} and {k + 1} are the same "
                                     f"pose and readings (a campaign repeated?): each pose "
                                     f"once")
        seen[key] = k


def predicted_uncertainty(campaign: Campaign, nominal: CrusherParameters,
                          prior: float | None = None) -> tuple[np.ndarray, float]:
    """((6,) the standard uncertainty [m, rad] the campaign's design predicts for the pose
    along the gyration (RMS over it, per coordinate), the largest parameter's [m]), from its
    poses and stated noise at the drawing, before any fit."""
    from .campaign import gyration_poses

    theta0 = model.theta_of(nominal)
    poses = campaign.poses
    n = len(poses)
    W = model.whitening(theta0, poses, campaign.pose_noise, campaign.reading_noise)
    J = (W @ model.jacobian(theta0, poses).reshape(n, 6, -1)).reshape(6 * n, -1)
    info = J.T @ J + (0.0 if prior is None else np.eye(model.N_PARAMETERS) / prior ** 2)
    s = np.linalg.svd(info, compute_uv=False)
    if s[-1] <= s[0] * 1e-16:
        return np.full(6, np.inf), float("inf")
    inv = np.linalg.inv(info)
    cov = model.pose_covariance(theta0, inv, gyration_poses())
    return (np.sqrt(np.mean(np.einsum("nii->ni", cov), axis=0)),
            float(np.sqrt(np.diag(inv)).max()))


def check_strength(campaign: Campaign, nominal: CrusherParameters,
                   prior: float | None = None, target=TARGET) -> np.ndarray:
    """The predicted pose uncertainty along the gyration (:func:`predicted_uncertainty`), or a
    :class:`ConfigurationError` when it exceeds :data:`WEAK` × ``target`` [m, rad]: the
    campaign cannot reach it, and what it lacks is named (few poses, narrow tilts or
    positions, a noisy instrument)."""
    u, worst = predicted_uncertainty(campaign, nominal, prior)
    limit = WEAK * np.array([target[0]] * 3 + [target[1]] * 3)
    if np.all(u <= limit) and worst <= PARAMETER_LIMIT:
        return u
    from .campaign import POSE_NOISE

    poses = campaign.poses - np.asarray(nominal.home_pose)
    tilt = float(np.degrees(np.abs(poses[:, 3:5]).max()))
    shift = float(1e3 * np.abs(poses[:, :3]).max())
    lacks = []
    if len(poses) < 30:
        lacks.append(f"{len(poses)} poses (more: 60 designed ones predict about 2 µm / 4 µrad)")
    if tilt < 2.0:
        lacks.append(f"tilts within ±{tilt:.2g}° of home (wider: the design's reach ±6°)")
    if shift < 10.0:
        lacks.append(f"positions within ±{shift:.2g} mm of home (wider: ±35 mm)")
    if campaign.pose_noise[0] > 3 * POSE_NOISE[0] or campaign.pose_noise[1] > 3 * POSE_NOISE[1]:
        lacks.append(f"an instrument of {1e6 * campaign.pose_noise[0]:.3g} µm / "
                     f"{1e6 * campaign.pose_noise[1]:.3g} µrad (a better one: 10 µm / 20 µrad)")
    why = (": " + "; ".join(lacks) if lacks else
           ": its poses do not move the legs apart enough (a designed campaign does)")
    if np.all(u <= limit):  # the pose looks fine, the parameters would wander by centimetres
        raise ConfigurationError(
            f"the campaign is too weak to identify the machine: a parameter's predicted "
            f"uncertainty is {1e3 * worst:.3g} mm (beyond {1e3 * PARAMETER_LIMIT:g} mm the fit "
            f"leaves the model's range about the drawing; a prior, --tolerance, keeps it)" + why)
    k = int(np.argmax(u / limit))
    name = ("x", "y", "z", "α", "β", "γ")[k]
    unit = "µm" if k < 3 else "µrad"
    raise ConfigurationError(
        f"the campaign is too weak for {1e6 * target[k >= 3]:g} {unit} along the gyration: it "
        f"predicts {1e6 * u[k]:.3g} {unit} ({name}) before any fit" + why)


def identify(campaign: Campaign, nominal: CrusherParameters, outliers: bool = True,
             prior: float | None = None, target=TARGET) -> Calibration:
    """The least-squares θ of ``campaign`` from the nominal geometry (see the module
    docstring), each pose's residuals whitened by the noise they carry
    (:func:`model.whitening` at the nominal geometry: the maximum-likelihood weighting). A
    campaign with too few poses, or one whose Jacobian leaves a direction unidentified, is
    refused before any fitting (:func:`model.check_identifiable`), one that repeats a row
    too, and one too weak to reach ``target`` [m, rad] along the gyration
    (:func:`check_strength`; None: no such gate). ``outliers``: exclude and report them (the
    module docstring)."""
    check_plausible(campaign, nominal)  # units, columns, machine: before anything else
    n = len(campaign.poses)
    if 6 * n < model.N_PARAMETERS:
        model.check_identifiable(np.zeros((6 * n, model.N_PARAMETERS)), n)  # names the count
    check_duplicates(campaign)
    if prior is None:  # a direction it cannot see at all: named as such, before its strength
        theta0 = model.theta_of(nominal)
        W0 = model.whitening(theta0, campaign.poses, campaign.pose_noise, campaign.reading_noise)
        model.check_identifiable((W0 @ model.jacobian(theta0, campaign.poses).reshape(
            n, 6, -1)).reshape(6 * n, -1), n)
    if target is not None:
        check_strength(campaign, nominal, prior, target)
    keep = np.arange(n)
    excluded: list = []
    while True:
        cal = _fit(campaign, nominal, keep, prior)
        z = cal.normalised_residuals
        worst = int(np.argmax(np.abs(z).max(axis=1)))
        if not outliers or np.abs(z[worst]).max() <= OUTLIER_Z:
            break
        if len(excluded) + 1 > MAX_OUTLIERS * len(campaign.poses):
            raise ConfigurationError(
                f"the campaign has more than {MAX_OUTLIERS:.0%} of its poses off the fit by "
                f"more than {OUTLIER_Z:g} σ (rows "
                + ", ".join(str(e["row"] + 1) for e in excluded[:5])
                + f", {keep[worst] + 1}, ...): not outliers but a model, a unit or an "
                  f"instrument that does not hold")
        legs = [int(k) + 1 for k in np.flatnonzero(np.abs(z[worst]) > OUTLIER_Z)]
        excluded.append({"row": int(keep[worst]), "legs": legs,
                         "normalised_residual": float(z[worst][np.argmax(np.abs(z[worst]))]),
                         "what": ("the pose" if len(legs) > 1 else
                                  f"leg {legs[0]}'s reading")})
        keep = np.delete(keep, worst)
    return Calibration(**{**cal.__dict__, "outliers": excluded})


def _fit(campaign: Campaign, nominal: CrusherParameters, keep: np.ndarray,
         prior: float | None = None) -> Calibration:
    """The fit of the campaign's rows ``keep``, with its uncertainty and residuals; ``prior``
    [m] the drawing's tolerance, a Gaussian prior on θ about the drawing (None: none)."""
    theta0 = model.theta_of(nominal)
    poses, readings = campaign.poses[keep], campaign.readings[keep]
    n = len(poses)
    W = model.whitening(theta0, poses, campaign.pose_noise, campaign.reading_noise)

    def weighted(theta):
        return (W @ model.residuals(theta, poses, readings).reshape(n, 6, 1)).ravel()

    def weighted_jacobian(theta):
        return (W @ model.jacobian(theta, poses).reshape(n, 6, -1)).reshape(6 * n, -1)

    if prior is None:
        model.check_identifiable(weighted_jacobian(theta0), n)
        fun, jac = weighted, weighted_jacobian
    else:  # the drawing as a prior: (θ − θ₀)/σ_p as 42 more whitened rows
        P = np.eye(model.N_PARAMETERS) / prior

        def fun(theta):
            return np.concatenate([weighted(theta), (theta - theta0) / prior])

        def jac(theta):
            return np.vstack([weighted_jacobian(theta), P])
    fit = least_squares(fun, theta0, jac=jac, method="lm", x_scale=1e-4,
                        xtol=1e-15, ftol=1e-15, gtol=1e-15)
    J = weighted_jacobian(fit.x)
    ident = model.identifiability(J)
    rms = lambda th: float(np.sqrt(np.mean(model.residuals(th, poses, readings) ** 2)))  # noqa: E731
    U, sv, Vt = np.linalg.svd(J, full_matrices=False)
    rw = weighted(fit.x)
    chi2 = float(rw @ rw)
    dof = 6 * n - model.N_PARAMETERS
    s2 = chi2 / dof if dof > 0 else float("nan")
    if prior is None:
        cov = s2 * (Vt.T / sv ** 2) @ Vt
        lev = np.sum(U ** 2, axis=1)
    else:  # the data's noise scaled by what the residuals show, the prior's as stated
        cov = np.linalg.inv(J.T @ J / s2 + np.eye(model.N_PARAMETERS) / prior ** 2)
        lev = np.einsum("ij,jk,ik->i", J, cov, J) / s2
    # each reading's residual over its standard deviation as the fit leaves it: the noise's
    # σ of the reading (the pose's covariance diagonal), the leverage of its whitened row
    sigma = np.sqrt(np.einsum("nij,nij->ni", np.linalg.inv(W), np.linalg.inv(W)))
    lev = np.clip(lev.reshape(n, 6), 0.0, 1.0 - 1e-12)
    z = model.residuals(fit.x, poses, readings).reshape(n, 6) / (sigma * np.sqrt(1.0 - lev))
    return Calibration(params=model.params_of(fit.x, nominal), theta=fit.x,
                       singular_values=np.asarray(ident["singular_values"]),
                       directions=Vt, condition_number=ident["condition_number"],
                       residual_rms_before=rms(theta0), residual_rms_after=rms(fit.x),
                       poses=len(poses), chi2=chi2, dof=dof,
                       chi2_p=float(chi2_distribution.sf(chi2, dof)) if dof > 0 else
                       float("nan"), covariance=cov, normalised_residuals=z,
                       observability=model.observability(J, n))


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
