"""Validation on held-out poses, reported as ISO 9283 pose accuracy and repeatability
(docs/calibration.md, issue 48).

A calibration is judged on poses it was not fitted to: a share of the campaign's rows set
aside (:func:`split`), or a second campaign file. At each held-out pose the calibrated
geometry computes the pose from the readings (forward kinematics, its encoder offsets
subtracted): the "command" of ISO 9283 (§7.2), the instrument's measurement the attained pose.
Over the visits of one pose (rows whose measured poses coincide within the instrument's
noise, :data:`SAME_POSE`):

- **pose accuracy** AP_P = |x̄ − x_c| (the barycentre of the attained positions against the
  computed one), AP_a, AP_b, AP_c the mean angle deviations per axis;
- **pose repeatability** RP_l = l̄ + 3·S_l (l_j the distance of each attained position from
  their barycentre, S_l their standard deviation), RP_a, RP_b, RP_c = ±3·S per angle — where
  a pose was visited more than once (ISO 9283 asks 30 cycles).

Each is reported per pose and as the largest over the poses. What the instrument's own noise
puts in them is stated beside: a single visit's accuracy cannot be told from the instrument
below its σ.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..errors import ConfigurationError
from ..machine import kinematics
from ..machine.parameters import CrusherParameters
from .campaign import Campaign

#: poses measured within this of each other are visits of one pose (CHOSEN: 10× the
#: instrument's default σ, far below the design's pose spacing of millimetres) [m, rad]
SAME_POSE = (1e-4, 2e-4)


def split(campaign: Campaign, fraction: float) -> tuple[Campaign, Campaign]:
    """(the rows to fit, the rows held out): every k-th row held out, k = round(1/fraction),
    so the held-out poses spread over the campaign as it was measured."""
    if not 0.0 < fraction < 0.5:
        raise ConfigurationError(f"--holdout {fraction!r} must lie in (0, 0.5): a share of the "
                                 f"campaign's poses set aside, the rest to fit")
    n = len(campaign.poses)
    k = max(2, int(round(1.0 / fraction)))
    out = np.arange(n) % k == k - 1
    if out.sum() < 1:
        raise ConfigurationError(f"--holdout {fraction:g} of {n} poses sets none aside")

    def rows(mask):
        true = None if campaign.true_poses is None else campaign.true_poses[mask]
        return replace(campaign, poses=campaign.poses[mask], readings=campaign.readings[mask],
                       true_poses=true)

    return rows(~out), rows(out)


def pose_accuracy(params: CrusherParameters, held: Campaign) -> dict:
    """ISO 9283 pose accuracy and repeatability of the geometry ``params`` on the held-out
    campaign ``held`` (the module docstring) [m, rad]."""
    geom = kinematics.geometry_from_params(params)
    offsets = np.asarray(params.encoder_offsets)
    computed = np.array([kinematics.forward_kinematics(geom, y - offsets, X)[0]
                         for X, y in zip(held.poses, held.readings)])
    measured = held.poses
    # group the visits of one pose
    groups: list[list[int]] = []
    tol = np.array([SAME_POSE[0]] * 3 + [SAME_POSE[1]] * 3)
    for j, X in enumerate(measured):
        for g in groups:
            if np.all(np.abs(measured[g[0]] - X) <= tol):
                g.append(j)
                break
        else:
            groups.append([j])
    rows = []
    for g in groups:
        att, cmd = measured[g], computed[g]
        bary = att.mean(axis=0)
        row = {"visits": len(g), "AP_P_m": float(np.linalg.norm(bary[:3] - cmd[:, :3].mean(0))),
               "AP_abc_rad": np.abs(bary[3:] - cmd[:, 3:].mean(0)).tolist()}
        if len(g) > 1:
            dist = np.linalg.norm(att[:, :3] - bary[:3], axis=1)
            row["RP_l_m"] = float(dist.mean() + 3 * dist.std(ddof=1))
            row["RP_abc_rad"] = (3 * att[:, 3:].std(axis=0, ddof=1)).tolist()
        rows.append(row)
    rep = [r for r in rows if "RP_l_m" in r]
    return {"poses": len(groups), "visits": len(measured),
            "AP_P_max_m": max(r["AP_P_m"] for r in rows),
            "AP_P_mean_m": float(np.mean([r["AP_P_m"] for r in rows])),
            "AP_abc_max_rad": np.max([r["AP_abc_rad"] for r in rows], axis=0).tolist(),
            "RP_l_max_m": max(r["RP_l_m"] for r in rep) if rep else None,
            "RP_abc_max_rad": (np.max([r["RP_abc_rad"] for r in rep], axis=0).tolist()
                               if rep else None),
            "instrument_noise": list(held.pose_noise), "per_pose": rows}
