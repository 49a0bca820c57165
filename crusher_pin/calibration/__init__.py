"""Kinematic calibration: the machine as built, identified from a campaign of measured poses,
so that the controller's forward kinematics of the readings is the machine's and not only the
drawing's (docs/calibration.md).

    machine = cp.build(cp.plant_parameters(nominal, {"hinge_error": 5e-4,
                                                       "encoder_offset": 5e-4, "seed": 7}))
    result = calibration.calibrate(machine.params, nominal, poses=60)
    calibration.write_parameter_file("calibrated.toml", result.calibration.params)
    cp.simulate(..., crusher=machine, model_params=result.calibration.params)

Layers: this package uses the machine and the encoders (control.chain) only.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import io
from ..errors import ConfigurationError
from ..machine.parameters import DEFAULT_PARAMETER_FILE, MM, CrusherParameters
from . import model
from .campaign import (
    POSE_NOISE,
    Campaign,
    candidates,
    design,
    gyration_poses,
    read_csv,
    simulate,
    write_csv,
)
from .identify import Calibration, identify, pose_errors, rms

__all__ = ["POSE_NOISE", "Calibration", "Campaign", "CampaignResult", "calibrate", "design",
           "gyration_poses", "identify", "pose_errors", "read_csv", "report", "simulate",
           "write_csv", "write_parameter_file"]

WORKSPACE_SAMPLES = 300  # random workspace poses (not the campaign's) for the pose errors
WELL_SEEN = 30.0  # a direction is well identified when its singular value is > σ_max / this


@dataclass(frozen=True)
class CampaignResult:
    """A simulated campaign on a known machine and what it identified."""

    campaign: Campaign
    calibration: Calibration
    machine: CrusherParameters
    nominal: CrusherParameters
    rule: str


def calibrate(machine: CrusherParameters, nominal: CrusherParameters, poses: int = 60,
              rule: str = "greedy", pose_noise: tuple[float, float] = POSE_NOISE,
              encoder_resolution: float = 1e-6, encoder_noise: float = 0.0,
              seed: int = 0, prior: float | None = None) -> CampaignResult:
    """Design ``poses`` poses by ``rule`` on the nominal geometry, simulate the campaign on
    the real ``machine`` (instrument noise ``pose_noise`` [m, rad], its encoders) and identify
    it. The poses are chosen from reachable candidates (seed ``seed``); the noise is seeded
    by ``seed`` as well. ``prior`` [m]: the drawing's tolerance as a prior (:func:`identify`)."""
    sp, so = pose_noise
    reading_noise = float(np.hypot(encoder_resolution / np.sqrt(12.0), encoder_noise))
    chosen = design(nominal, poses, rule=rule, seed=seed, pose_noise=(sp, so),
                    reading_noise=reading_noise)
    campaign = simulate(machine, chosen, pose_noise, encoder_resolution, encoder_noise, seed)
    return CampaignResult(campaign, identify(campaign, nominal, prior=prior), machine, nominal,
                          rule)


def report(cal: Calibration, nominal: CrusherParameters,
           machine: CrusherParameters | None = None, encoder_resolution: float = 1e-6,
           workspace_seed: int = 12345) -> dict:
    """What a calibration is worth, as ``crusher-pin calibrate`` writes it to
    calibration.json: the identification's numbers and, where the real machine is known (a
    simulated campaign), the parameters' errors against it and the pose errors [m, rad] of
    the calibrated and of the nominal geometry from the machine's readings, along the
    gyration and over random workspace poses."""
    u = cal.uncertainty
    gyr = gyration_poses()
    ws = candidates(nominal, WORKSPACE_SAMPLES, seed=workspace_seed)

    def predicted(poses):  # each coordinate's largest standard uncertainty over the poses
        cov = model.pose_covariance(cal.theta, cal.covariance, poses)
        return np.sqrt(np.einsum("nii->ni", cov)).max(axis=0).tolist()

    out = {"poses": cal.poses, "condition_number": cal.condition_number,
           "singular_values": cal.singular_values.tolist(),
           "residual_rms_before_m": cal.residual_rms_before,
           "residual_rms_after_m": cal.residual_rms_after,
           "chi2": cal.chi2, "dof": cal.dof, "chi2_p": cal.chi2_p,
           "observability": dict(cal.observability),
           # the standard uncertainty (k = 1) of every identified value [m], by name
           "uncertainty": {name: float(v) for name, v in zip(model.NAMES, u)},
           "outliers": list(cal.outliers),
           "normalised_residual_max": float(np.abs(cal.normalised_residuals).max()),
           # the pose the calibrated geometry computes: its standard uncertainty from the
           # parameters' [m, rad], the largest along the gyration and over the workspace
           "pose_uncertainty_gyration": predicted(gyr),
           "pose_uncertainty_workspace": predicted(ws),
           "hinge_error_rms_m": None, "encoder_offset_error_rms_m": None,
           "well_identified_directions": None, "well_identified_error_rms_m": None,
           "pose_error_rms": None, "nominal_pose_error_rms": None,
           "workspace_pose_error_rms": None}
    if machine is None:
        return out
    err = cal.theta - model.theta_of(machine)
    out["hinge_error_rms_m"] = float(np.sqrt(np.mean(err[:36] ** 2)))
    out["encoder_offset_error_rms_m"] = float(np.sqrt(np.mean(err[36:] ** 2)))
    # the combinations the campaign sees well: θ's error along the singular directions whose
    # singular value is within WELL_SEEN of the largest (a hinge moved along its leg looks
    # like an encoder offset: those directions are not among them)
    well = cal.singular_values >= cal.singular_values[0] / WELL_SEEN
    out["well_identified_directions"] = int(well.sum())
    out["well_identified_error_rms_m"] = float(np.sqrt(np.mean((cal.directions[well] @ err)
                                                               ** 2)))
    out["pose_error_rms"] = rms(pose_errors(cal.params, machine, gyr, encoder_resolution)).tolist()
    out["nominal_pose_error_rms"] = rms(pose_errors(nominal, machine, gyr,
                                                    encoder_resolution)).tolist()
    out["workspace_pose_error_rms"] = rms(pose_errors(cal.params, machine, ws,
                                                      encoder_resolution)).tolist()
    return out


def write_parameter_file(path: str | Path, params: CrusherParameters,
                         template: str | Path = DEFAULT_PARAMETER_FILE,
                         uncertainty: np.ndarray | None = None) -> Path:
    """Write ``params`` as a parameter file (atomically): the ``template`` file (the nominal
    one) with a ``[calibration]`` table of the hinge offsets and encoder offsets [mm] that
    :meth:`CrusherParameters.from_file` reads, and with ``uncertainty`` (θ's standard
    uncertainties [m], 42) each value's beside it (``*_u_mm``, k = 1; read by nothing, there
    for who uses the file). Only the calibrated quantities differ from the template; a
    ``[calibration]`` table already in it is replaced."""
    text = Path(template).read_text()
    text = re.sub(r"\n\[calibration\].*?(?=\n\[|\Z)", "", text, flags=re.S).rstrip() + "\n"

    def rows(arr) -> str:
        return "[" + ", ".join("[" + ", ".join(repr(float(x) * MM) for x in r) + "]"
                               for r in np.asarray(arr)) + "]"

    zero = np.zeros((6, 3))
    base = zero if params.base_offsets is None else params.base_offsets
    mantle = zero if params.mantle_offsets is None else params.mantle_offsets
    table = ("\n[calibration]                   # identified (crusher-pin calibrate): the machine "
             "as built, within the uncertainties below\n"
             f"base_offsets_mm = {rows(base)}       # added to b_i, base frame\n"
             f"mantle_offsets_mm = {rows(mantle)}   # added to a_i, mantle frame\n"
             "encoder_offsets_mm = ["
             + ", ".join(repr(float(x) * MM) for x in params.encoder_offsets)
             + "]   # leg i's encoder reads l_i + offset_i\n")
    if uncertainty is not None:  # the standard uncertainty (k = 1) of each value above [mm]
        u = np.asarray(uncertainty, dtype=float)
        table += (f"base_offsets_u_mm = {rows(u[:18].reshape(6, 3))}   # standard "
                  f"uncertainties (k = 1)\n"
                  f"mantle_offsets_u_mm = {rows(u[18:36].reshape(6, 3))}\n"
                  "encoder_offsets_u_mm = [" + ", ".join(repr(float(x) * MM) for x in u[36:])
                  + "]\n")
    path = io.write_text(path, text + table)
    back = CrusherParameters.from_file(path)  # what is written reads back as it was meant
    if not np.allclose(model.theta_of(back), model.theta_of(params), rtol=0, atol=1e-12):
        raise ConfigurationError(f"{path} does not read back as the calibrated parameters")
    return path
