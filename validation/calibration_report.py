"""Calibrate 20 machines as built and measure what it buys: the pose error of the calibrated
geometry along the gyration, designed poses against random ones of the same count, the
parameters' errors, and the time a 60-pose calibration takes; and what it is worth as a
measurement (issue 48): the truth's z-scores against the stated uncertainties, the χ² test,
the identified encoder offsets against the truth and the drawing, the predicted pose
uncertainty, and a campaign with one pose or one reading 1 mm off (named, excluded, the
result against the clean campaign's); and a campaign measured in an instrument frame 1 mm /
1 mrad off the base, calibrated unregistered and registered from 8 reference points on a
0.7 m circle measured exactly, to 2 µm and to 10 µm.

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


def run_rule(rule: str, nominal, prior: float | None = None) -> dict:
    """Every machine calibrated with ``rule`` (and ``prior`` [m], the drawing's tolerance as a
    prior, or none): pose errors, parameter errors, times."""
    from crusher_pin.calibration import model

    rows = []
    for seed in MACHINES:
        machine = cp.plant_parameters(nominal, {"hinge_error": SIGMA, "encoder_offset": SIGMA,
                                                "seed": seed})
        t0 = time.perf_counter()
        res = calibration.calibrate(machine, nominal, poses=POSES, rule=rule, seed=seed,
                                    prior=prior)
        seconds = time.perf_counter() - t0
        rep = calibration.report(res.calibration, nominal, machine)
        c = res.calibration
        truth = model.theta_of(machine)
        z = (c.theta - truth) / c.uncertainty
        o_hat, o_true, o_u = c.theta[36:], truth[36:], c.uncertainty[36:]
        rows.append(dict(rep, seed=seed, seconds=seconds, z_scores=z.tolist(),
                         offsets_closer=bool(np.all(np.abs(o_hat - o_true) < np.abs(o_true))),
                         offsets_said=bool(np.all((np.abs(o_hat - o_true) < np.abs(o_true))
                                                  | (o_u > np.abs(o_hat))))))
        print(f"{rule} machine {seed}: " + ", ".join(
            f"{1e6 * v:.2g}" for v in rep["pose_error_rms"]) + f" [µm, µrad] in {seconds:.1f} s",
            flush=True)
    err = np.array([r["pose_error_rms"] for r in rows])
    nom = np.array([r["nominal_pose_error_rms"] for r in rows])
    ws = np.array([r["workspace_pose_error_rms"] for r in rows])
    return {
        "rule": rule, "prior_m": prior,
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
        "observability_median": {k: float(np.median([r["observability"][k] for r in rows]))
                                 for k in ("O1", "O2", "O3", "O4", "O5")},
        "seconds_median": float(np.median([r["seconds"] for r in rows])),
        "seconds_max": float(max(r["seconds"] for r in rows)),
        "z_rms": float(np.sqrt(np.mean(np.concatenate([r["z_scores"] for r in rows]) ** 2))),
        "chi2_p_min": float(min(r["chi2_p"] for r in rows)),
        "chi2_p_median": float(np.median([r["chi2_p"] for r in rows])),
        "offsets_closer": int(sum(r["offsets_closer"] for r in rows)),
        "offsets_said": int(sum(r["offsets_said"] for r in rows)),
        "pose_uncertainty_gyration_median": dict(zip(DOFS, np.median(
            [r["pose_uncertainty_gyration"] for r in rows], 0).tolist())),
        "pose_uncertainty_workspace_median": dict(zip(DOFS, np.median(
            [r["pose_uncertainty_workspace"] for r in rows], 0).tolist())),
        "machines": rows,
    }


def holdout_cases(nominal, seeds=range(1, 6)) -> list:
    """ISO 9283 on held-out poses: each machine's 60 designed poses, every 5th held out, the
    fit on the other 48; pose accuracy on the 12 (one visit: the instrument's noise in it)."""
    from crusher_pin.calibration import holdout

    out = []
    for seed in seeds:
        machine = cp.plant_parameters(nominal, {"hinge_error": SIGMA, "encoder_offset": SIGMA,
                                                "seed": seed})
        res = calibration.calibrate(machine, nominal, poses=POSES, seed=seed)
        fit, held = holdout.split(res.campaign, 0.2)
        cal = calibration.identify(fit, nominal)
        iso = holdout.pose_accuracy(cal.params, held)
        iso.pop("per_pose")
        out.append({"seed": seed, **iso})
        print("holdout", seed, f"AP_P {1e6 * iso['AP_P_mean_m']:.3g} mean", flush=True)
    return out


def registration_cases(nominal, seed: int = 1) -> dict:
    """Machine ``seed``'s designed campaign measured in an instrument frame 1 mm / 1 mrad off:
    unregistered and registered from 8 reference points with 0, 2 and 10 µm noise."""
    from crusher_pin.calibration import registration as reg
    from crusher_pin.machine.rotations import rpy_matrix

    machine = cp.plant_parameters(nominal, {"hinge_error": SIGMA, "encoder_offset": SIGMA,
                                            "seed": seed})
    res = calibration.calibrate(machine, nominal, poses=POSES, seed=seed)
    clean = calibration.report(res.calibration, nominal, machine)["pose_error_rms"]
    true = reg.Registration(rpy_matrix(np.array([1e-3, -1e-3, 1e-3])),
                            np.array([1e-3, -1e-3, 1e-3]), 0.0, 0)
    inst = reg.from_base(res.campaign, true)
    blind = calibration.identify(inst, nominal)
    out = {"clean": clean, "unregistered": {
        "residual_rms_m": blind.residual_rms_after,
        "pose_error_rms": calibration.report(blind, nominal, machine)["pose_error_rms"]}}
    ang = np.radians(np.arange(8) * 45.0)
    base = np.stack([0.35 * np.cos(ang), 0.35 * np.sin(ang), np.zeros(8)], axis=1)
    for noise in (0.0, 2e-6, 1e-5):
        measured = base @ true.R.T + true.t + np.random.default_rng(seed).normal(0, noise,
                                                                                 base.shape)
        r = reg.register(base, measured)
        cal = calibration.identify(reg.to_base(inst, r), nominal)
        err = calibration.report(cal, nominal, machine)["pose_error_rms"]
        out[f"registered, points to {1e6 * noise:g} µm"] = {
            "pose_error_rms": err, "residual_rms_m": r.residual_rms,
            "largest_change_from_clean": max(abs(a / b - 1) for a, b in zip(err, clean))}
        print("registration", noise, [f"{1e6 * v:.2g}" for v in err], flush=True)
    return out


def pose_counts(nominal, counts=(120, 240)) -> list[dict]:
    """How many machines the designed campaign brings within the target with more poses
    (the instrument's noise averaged down): machines within, the worst and the median of each
    machine's worst coordinate [m, rad]."""
    out = []
    for n in counts:
        worst = []
        for seed in MACHINES:
            machine = cp.plant_parameters(nominal, {"hinge_error": SIGMA,
                                                    "encoder_offset": SIGMA, "seed": seed})
            res = calibration.calibrate(machine, nominal, poses=n, rule="greedy", seed=seed)
            worst.append(max(calibration.report(res.calibration, nominal,
                                                machine)["pose_error_rms"]))
        worst = np.array(worst)
        out.append({"poses": n, "machines_within_target": int(np.sum(worst <= TARGET)),
                    "worst": float(worst.max()), "median_of_worst": float(np.median(worst))})
        print(f"{n} poses: {out[-1]['machines_within_target']} within", flush=True)
    return out


def outlier_cases(nominal, seed: int = 1) -> dict:
    """Machine ``seed``'s designed campaign clean, with one pose 1 mm off in x and with one
    reading 1 mm off: what the fit excludes and its pose error along the gyration."""
    import dataclasses

    machine = cp.plant_parameters(nominal, {"hinge_error": SIGMA, "encoder_offset": SIGMA,
                                            "seed": seed})
    res = calibration.calibrate(machine, nominal, poses=POSES, seed=seed)
    camp = res.campaign
    out = {"clean": calibration.report(res.calibration, nominal, machine)["pose_error_rms"]}
    for case, row in (("pose 1 mm off", 17), ("reading 1 mm off", 23)):
        poses, readings = camp.poses.copy(), camp.readings.copy()
        if case.startswith("pose"):
            poses[row, 0] += 1e-3
        else:
            readings[row, 2] += 1e-3
        cal = calibration.identify(dataclasses.replace(camp, poses=poses, readings=readings),
                                   nominal)
        err = calibration.report(cal, nominal, machine)["pose_error_rms"]
        worst = max(abs(a / b - 1) for a, b in zip(err, out["clean"]))
        # the floor of this figure: the clean campaign without that row (one good pose of 60
        # less moves the few-µm errors by as much), and the result against it
        less = calibration.identify(_without(camp, row), nominal)
        err_less = calibration.report(less, nominal, machine)["pose_error_rms"]
        out[case] = {"row": row, "outliers": cal.outliers, "pose_error_rms": err,
                     "largest_change_from_clean": worst,
                     "clean_less_row_change_from_clean": max(
                         abs(a / b - 1) for a, b in zip(err_less, out["clean"])),
                     "largest_change_from_clean_less_row": max(
                         abs(a / b - 1) for a, b in zip(err, err_less))}
        print(case, cal.outliers, f"{100 * worst:.0f} % from clean", flush=True)
    return out


def _without(camp, row: int):
    """The campaign ``camp`` without its row ``row`` (every per-pose array)."""
    import dataclasses

    n = len(camp.poses)
    keep = np.arange(n) != row
    return dataclasses.replace(camp, **{
        f.name: getattr(camp, f.name)[keep] for f in dataclasses.fields(camp)
        if isinstance(getattr(camp, f.name), np.ndarray)
        and getattr(camp, f.name).shape[:1] == (n,)})


def main() -> int:
    """Both designs over the machines; the result files."""
    nominal = cp.default_parameters()
    out = {"machines": len(MACHINES), "hinge_error_m": SIGMA, "encoder_offset_m": SIGMA,
           "poses": POSES, "pose_noise": list(calibration.POSE_NOISE),
           "encoder_resolution_m": 1e-6, "target_rms": TARGET,
           "designs": {rule: run_rule(rule, nominal) for rule in ("greedy", "random")},
           "prior": run_rule("greedy", nominal, SIGMA),
           "pose_counts": pose_counts(nominal),
           "outliers": outlier_cases(nominal), "registration": registration_cases(nominal),
           "holdout": holdout_cases(nominal)}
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
        f"{k} {1e6 * v:.3g}" for k, v in g["nominal_pose_error_rms_median"].items()) + ".",
           "", f"As a measurement (the designed campaigns): the truth's z-scores against the "
           f"stated uncertainties RMS {g['z_rms']:.2f} (target 0.7 ... 1.3); χ² P(larger) "
           f"median {g['chi2_p_median']:.2f}, smallest {g['chi2_p_min']:.2g}; the encoder "
           f"offsets closer to the truth than the drawing on {g['offsets_closer']} of "
           f"{len(MACHINES)} machines, closer or with an uncertainty larger than their size on "
           f"{g['offsets_said']}; the predicted pose uncertainty (median, largest along the "
           f"gyration) " + ", ".join(f"{k} {1e6 * v:.2g}" for k, v in
                                     g["pose_uncertainty_gyration_median"].items()) + "."]
    p = out["prior"]
    md.append(f"With the drawing's tolerance ({1e3 * SIGMA:g} mm) as a prior: the pose error "
              "along the gyration median " + ", ".join(
                  f"{k} {1e6 * v:.2g}" for k, v in p["pose_error_rms_median"].items())
              + ", over the workspace median " + ", ".join(
                  f"{k} {1e6 * v:.2g}" for k, v in p["workspace_pose_error_rms_median"].items())
              + f"; hinges {1e6 * p['hinge_error_rms_median_m']:.0f} µm and encoder offsets "
              f"{1e6 * p['encoder_offset_error_rms_median_m']:.0f} µm from the truth (median); "
              f"z-scores RMS {p['z_rms']:.2f}; the offsets closer than the drawing on "
              f"{p['offsets_closer']}, closer or stated larger than themselves on "
              f"{p['offsets_said']} of {len(MACHINES)} machines.")
    md.append("- more poses (designed campaigns): " + "; ".join(
        f"{c['poses']}: {c['machines_within_target']} of {len(MACHINES)} machines within "
        f"{1e6 * TARGET:g} µm / µrad (the worst machine's worst coordinate "
        f"{1e6 * c['worst']:.2g})" for c in out["pose_counts"]))
    o = out["outliers"]
    for case in ("pose 1 mm off", "reading 1 mm off"):
        c = o[case]
        md.append(f"- {case} (row {c['row']}): excluded "
                  + (", ".join(f"row {e['row']} ({e['what']}, {abs(e['normalised_residual']):.0f} σ)"
                               for e in c["outliers"]) or "nothing")
                  + f"; the pose error along the gyration within "
                  f"{100 * c['largest_change_from_clean']:.0f} % of the clean campaign's, "
                  f"within {100 * c['largest_change_from_clean_less_row']:.2g} % of the clean "
                  f"campaign's without that row (which is itself "
                  f"{100 * c['clean_less_row_change_from_clean']:.0f} % from the clean "
                  f"campaign's: one good pose of 60 less moves these few-µm errors as much)")
    rg = out["registration"]
    md.append(f"- an instrument frame 1 mm / 1 mrad off the base: unregistered, the residual "
              f"{1e6 * rg['unregistered']['residual_rms_m']:.2g} µm (as clean) and the pose "
              f"off by " + ", ".join(f"{1e6 * v:.3g}" for v in rg["unregistered"]["pose_error_rms"])
              + "; registered from 8 reference points: " + "; ".join(
                  f"{k.split(', ')[1]}: within {100 * v['largest_change_from_clean']:.2g} % of "
                  f"the clean campaign's" for k, v in rg.items() if k.startswith("registered")))
    ho = out["holdout"]
    md.append(f"- held out (every 5th of 60 poses, {len(ho)} machines, ISO 9283, one visit each): "
              f"pose accuracy AP_P mean {1e6 * np.mean([h['AP_P_mean_m'] for h in ho]):.3g} µm, "
              f"max {1e6 * max(h['AP_P_max_m'] for h in ho):.3g} µm, AP_a,b,c max "
              + ", ".join(f"{1e6 * v:.3g}" for v in np.max([h["AP_abc_max_rad"] for h in ho], 0))
              + " µrad (the instrument's 10 µm / 20 µrad in them)")
    io.write_text(RESULTS / "calibration.json", json.dumps(out, indent=2) + "\n")
    io.write_text(RESULTS / "calibration.md", "\n".join(md) + "\n")
    print(f"wrote {RESULTS / 'calibration.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
