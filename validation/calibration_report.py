"""Calibrate 20 machines as built and measure what it buys: the pose error of the calibrated
geometry along the gyration, designed poses against random ones of the same count, the
parameters' errors, and the time a 60-pose calibration takes.

Each machine is ``cp.plant_parameters(nominal, {"hinge_error": 5e-4, "encoder_offset": 5e-4,
"seed": s})``; each campaign has 60 poses, the default instrument (10 µm, 20 µrad) and 1 µm
encoders. Writes ``validation/results/calibration.{json,md}`` (README's calibration numbers).

    python validation/calibration_report.py
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

import crusher_pin as cp
from crusher_pin import calibration, io

RESULTS = Path(__file__).with_name("results")
MACHINES = range(1, 21)
SIGMA = 5e-4  # [m]
POSES = 60
DOFS = ("x", "y", "z", "alpha", "beta", "gamma")
TARGET = 5e-6  # [m, rad] RMS of the pose along the gyration (the target)


def run_rule(rule: str, nominal) -> dict:
    """Every machine calibrated with ``rule``: pose errors, parameter errors, times."""
    rows = []
    for seed in MACHINES:
        machine = cp.plant_parameters(nominal, {"hinge_error": SIGMA, "encoder_offset": SIGMA,
                                                "seed": seed})
        t0 = time.perf_counter()
        res = calibration.calibrate(machine, nominal, poses=POSES, rule=rule, seed=seed)
        seconds = time.perf_counter() - t0
        rep = calibration.report(res.calibration, nominal, machine)
        rows.append(dict(rep, seed=seed, seconds=seconds))
        print(f"{rule} machine {seed}: " + ", ".join(
            f"{1e6 * v:.2g}" for v in rep["pose_error_rms"]) + f" [µm, µrad] in {seconds:.1f} s",
            flush=True)
    err = np.array([r["pose_error_rms"] for r in rows])
    nom = np.array([r["nominal_pose_error_rms"] for r in rows])
    ws = np.array([r["workspace_pose_error_rms"] for r in rows])
    return {
        "rule": rule,
        "pose_error_rms_median": dict(zip(DOFS, np.median(err, 0).tolist())),
        "pose_error_rms_max": dict(zip(DOFS, err.max(0).tolist())),
        "nominal_pose_error_rms_median": dict(zip(DOFS, np.median(nom, 0).tolist())),
        "workspace_pose_error_rms_median": dict(zip(DOFS, np.median(ws, 0).tolist())),
        "machines_within_target": int(np.sum(err.max(1) <= TARGET)),
        "hinge_error_rms_median_m": float(np.median([r["hinge_error_rms_m"] for r in rows])),
        "encoder_offset_error_rms_median_m": float(np.median(
            [r["encoder_offset_error_rms_m"] for r in rows])),
        "well_identified_error_rms_median_m": float(np.median(
            [r["well_identified_error_rms_m"] for r in rows])),
        "condition_number_median": float(np.median([r["condition_number"] for r in rows])),
        "seconds_median": float(np.median([r["seconds"] for r in rows])),
        "seconds_max": float(max(r["seconds"] for r in rows)),
        "machines": rows,
    }


def main() -> int:
    """Both designs over the machines; the result files."""
    nominal = cp.default_parameters()
    out = {"machines": len(MACHINES), "hinge_error_m": SIGMA, "encoder_offset_m": SIGMA,
           "poses": POSES, "pose_noise": list(calibration.POSE_NOISE),
           "encoder_resolution_m": 1e-6, "target_rms": TARGET,
           "designs": {rule: run_rule(rule, nominal) for rule in ("greedy", "random")}}
    g, r = out["designs"]["greedy"], out["designs"]["random"]
    md = ["# Calibration of machines as built", "",
          f"Written by `python validation/calibration_report.py`: {len(MACHINES)} machines "
          f"(hinge errors and encoder offsets σ = {SIGMA * 1e3:g} mm), {POSES}-pose campaigns, "
          "instrument 10 µm / 20 µrad, 1 µm encoders. Pose error of the calibrated geometry's "
          "forward kinematics of the true readings along the paper's gyration, RMS [µm, µrad].",
          "", "| design | " + " | ".join(f"{d} median / max" for d in DOFS) + " | within 5 | s |",
          "|---|" + "---|" * (len(DOFS) + 2)]
    for d in (g, r):
        md.append(f"| {d['rule']} | " + " | ".join(
            f"{1e6 * d['pose_error_rms_median'][k]:.2g} / {1e6 * d['pose_error_rms_max'][k]:.2g}"
            for k in DOFS) + f" | {d['machines_within_target']} | {d['seconds_median']:.1f} |")
    md += ["", "The drawing's geometry on the same machines (median): " + ", ".join(
        f"{k} {1e6 * v:.3g}" for k, v in g["nominal_pose_error_rms_median"].items()) + "."]
    io.write_text(RESULTS / "calibration.json", json.dumps(out, indent=2) + "\n")
    io.write_text(RESULTS / "calibration.md", "\n".join(md) + "\n")
    print(f"wrote {RESULTS / 'calibration.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
