"""Cross-check the exported FMUs (issue 49) with FMPy: writes
``validation/results/fmu_crosscheck.{json,md}``.

1. Export: ``crusher-pin export --format fmu`` (its wall time) and ``fmpy.validation.
   validate_fmu`` on both FMUs; each FMU's sources/ compiled again on their own (a source FMU
   another platform builds) and the rebuilt plant checked to give the same outputs.
2. The plant FMU driven by the computed-torque law from Python, the law evaluated at every
   0.1 ms communication point and held over it, against ``simulate("ctc", "disturbed", 3.0)``
   (Pinocchio, the law continuous): per-coordinate RMS tracking error over t >= 1 s and the
   leg forces at the 5 ms records; again with the plant's tolerance and simulate's divided by
   ten (the figures must not move).
3. The two FMUs connected at 2 kHz (the controller's commands to the plant's forces, the plant's
   encoder readings, its leg lengths rounded to the 1 µm encoders, to the controller's) against
   ``simulate("adrc", "disturbed", 3.0, control_rate=2000.0, control_delay=1,
   sensing="encoders")``: the RMS errors, the force commands of the first 100 samples, and the
   same against simulate's Lagrange engine at its tightest tolerance. The RMS of this run is
   the encoders' quantisation noise: the spread of Pinocchio's own figure over its tolerances
   is listed beside it.
4. Speed, in this run: the plant's doStep of 0.5 ms and the controller's step (medians inside
   a 20 s co-simulation at 2 kHz) and that co-simulation's wall time.
5. The plant FMU as engine "fmu" of ``simulate`` (the same loop as every engine) against
   Pinocchio, ADRC digital, the engines' agreement criterion.
6. The crushing case: the bed on in the plant FMU, fed forward in the controller FMU.
"""

from __future__ import annotations

import json
import shutil
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

import crusher_pin as cp
from crusher_pin import io
from crusher_pin.fmu.build import compile_binary, platform_folder
from crusher_pin.fmu.runner import FmuRunner
from crusher_pin.sim.result import DOF, ENGINE_AGREEMENT
from crusher_pin.sim.setup import RunParts, resolve_config

RESULTS = Path(__file__).with_name("results")
POSE = ["x", "y", "z", "alpha", "beta", "gamma"]
LEGS = [f"l{i}" for i in range(1, 7)]
READINGS = [f"e{i}" for i in range(1, 7)]
TAUS = [f"tau{i}" for i in range(1, 7)]
ADRC = dict(control_rate=2000.0, control_delay=1, sensing="encoders")
RMS_REL, RMS_ABS, FORCE_REL = 0.02, 1e-8, 1e-3  # the targets
COMMAND_REL = 1e-9
ENSEMBLE = 32  # Pinocchio runs from perturbed starts (as validation/engines_crosscheck.py)


def rms(t: np.ndarray, e: np.ndarray, t_from: float = 1.0) -> np.ndarray:
    """Per-column time-weighted RMS for t >= t_from (as SimulationResult.metrics)."""
    sel = t >= t_from - 1e-12
    t, e = t[sel], e[sel]
    e2 = e * e
    return np.sqrt(np.sum(0.5 * (e2[1:] + e2[:-1]) * np.diff(t)[:, None], axis=0)
                   / (t[-1] - t[0]))


def norms(t: np.ndarray, e: np.ndarray) -> list[float]:
    """RMS of the position error's norm [m] and the orientation error's [rad], t >= 1 s."""
    r = rms(t, e)
    return [float(np.sqrt(np.sum(r[:3] ** 2))), float(np.sqrt(np.sum(r[3:] ** 2)))]


def export(out: Path) -> dict:
    """Check 1: the export, FMPy's validation and a rebuild from the sources."""
    from fmpy.validation import validate_fmu

    t0 = time.perf_counter()
    from crusher_pin.sim.fmu_export import export_fmus

    paths = export_fmus(out)
    wall = time.perf_counter() - t0
    res = {"export_wall_s": wall, "files": {}}
    for p in paths:
        problems = validate_fmu(str(p))
        with zipfile.ZipFile(p) as z:
            names = z.namelist()
        res["files"][p.name] = {"bytes": p.stat().st_size, "validate_fmu": problems,
                                "sources": sorted(n for n in names if n.startswith("sources/")),
                                "binaries": sorted(n for n in names if n.startswith("binaries/"))}
    # a source FMU: its sources/ alone make the binary again
    plant = paths[0]
    rebuilt = out / "rebuilt_crusher_plant.fmu"
    folder, suffix = platform_folder()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        with zipfile.ZipFile(plant) as z:
            z.extractall(tmp)
        files = sorted(f.name for f in (tmp / "sources").glob("*.c"))
        binary = tmp / "binaries" / folder / f"crusher_plant{suffix}"
        binary.unlink()
        compile_binary(tmp / "sources", files, binary)
        with zipfile.ZipFile(rebuilt, "w", zipfile.ZIP_DEFLATED) as z:
            for f in sorted(tmp.rglob("*")):
                if f.is_file():
                    z.write(f, f.relative_to(tmp).as_posix())
    outs = []
    for path in (plant, rebuilt):
        r = FmuRunner(path, "plant")
        r.start({"disturbance_scale": 1.0})
        tin, pose = r.refs(TAUS), r.refs(POSE)
        r.set(tin, np.full(6, 400.0))
        for k in range(200):
            r.step(k * 5e-4, 5e-4)
        outs.append(r.get(pose))
        r.close()
    res["rebuilt_from_sources"] = {"files": files, "same_outputs": bool(np.array_equal(*outs)),
                                   "validate_fmu": validate_fmu(str(rebuilt))}
    # FMI 3.0: the same models behind FMI 3's functions
    paths3 = export_fmus(out / "fmi3", fmi_version=3)
    T, X2, F2, *_ = cosim(*paths, 1.0)
    T, X3, F3, *_ = cosim(*paths3, 1.0)
    res["fmi3"] = {"validate_fmu": {p.name: validate_fmu(str(p)) for p in paths3},
                   "same_commands_as_fmi2_1_s": bool(np.array_equal(F2, F3)),
                   "same_poses_as_fmi2_1_s": bool(np.array_equal(X2, X3))}
    try:  # FMPy's own CMake build of the source FMU, where CMake is installed
        from fmpy.build import build_platform_binary

        if shutil.which("cmake"):
            with tempfile.TemporaryDirectory() as tmp:
                with zipfile.ZipFile(plant) as z:
                    z.extractall(tmp)
                build_platform_binary(tmp)
                res["fmpy_build_platform_binary"] = "built"
        else:
            res["fmpy_build_platform_binary"] = "not tried: no cmake"
    except Exception as exc:  # noqa: BLE001 - reported, not fatal
        res["fmpy_build_platform_binary"] = f"failed: {exc}"
    return res, paths


def ctc_master(plant_fmu: Path, duration: float, h: float = 1e-4,
               tolerance: float | None = None, record: float = 5e-3):
    """Check 2's master loop: the CTC law of the disturbed run in Python, the plant FMU."""
    c = cp.load(with_visuals=False)
    cfg = resolve_config(None, controller="ctc", scenario="disturbed", duration=duration)
    parts = RunParts.from_config(cfg, c)
    law, ref = parts.law, parts.trajectory
    r = FmuRunner(plant_fmu, "plant")
    params = {"disturbance_scale": cfg.disturbance_amplitude,
              "disturbance_frequency": cfg.disturbance_frequency}
    if tolerance is not None:
        params["tolerance"] = tolerance
    r.start(params)
    tin, state = r.refs(TAUS), r.refs(POSE + [f"{n}_dot" for n in POSE])
    n, every = int(round(duration / h)), int(round(record / h))
    T, E, F = [], [], []
    y = r.get(state)
    t0 = time.perf_counter()
    for k in range(n + 1):
        t = k * h
        Xd_ref = ref(t)
        tau = law(t, y[:6], y[6:], Xd_ref)
        if k % every == 0:
            T.append(t)
            E.append(y[:6] - Xd_ref[0])
            F.append(np.array(tau))
        if k == n:
            break
        r.set(tin, tau)
        r.step(t, h)
        y = r.get(state)
    wall = time.perf_counter() - t0
    substeps = r.get_integer("substeps")
    r.close()
    return np.array(T), np.array(E), np.array(F), wall, substeps


def ctc_check(plant_fmu: Path, duration: float) -> dict:
    """Check 2."""
    rows = {}
    sims = {}
    for label, tol in (("default", None), ("tolerance/10", 1e-8)):
        sims[label] = cp.simulate("ctc", "disturbed", duration,
                                  **({} if tol is None else {"tolerance": tol}))
    fmus = {}
    for label, tol in (("default", None), ("tolerance/10", 1e-10)):
        fmus[label] = ctc_master(plant_fmu, duration, tolerance=tol)
    for s_label, s in sims.items():
        for f_label, (T, E, F, wall, sub) in fmus.items():
            if not np.allclose(T, s.t, atol=1e-12, rtol=0.0):
                raise AssertionError("record instants differ")
            rf, rs = rms(T, E), rms(s.t, s.error)
            within = np.abs(rf - rs) <= RMS_REL * rs + RMS_ABS
            rel = np.abs(F - s.tau) / np.abs(s.tau).max(axis=0)
            force = float(rel[T >= 1.0 - 1e-12].max())  # the RMS's window
            rows[f"simulate {s_label} / fmu {f_label}"] = {
                "rms_fmu": rf.tolist(), "rms_simulate": rs.tolist(),
                "rms_relative": (rf / rs - 1.0).tolist(), "rms_within": within.tolist(),
                "force_max_relative": force, "force_within": force <= FORCE_REL,
                "force_max_relative_whole_run": float(rel.max()),
                "force_max_relative_whole_run_at_s": float(T[np.argmax(rel.max(axis=1))]),
                "fmu_wall_s": wall, "fmu_substeps": sub}
    # the start's transient: the law sampled at 10 kHz is not the continuous law there (O(h))
    T, E, F, wall, sub = ctc_master(plant_fmu, min(duration, 0.2), h=5e-5)
    s = sims["default"]
    k = len(T)
    whole_20khz = float((np.abs(F - s.tau[:k]) / np.abs(s.tau).max(axis=0)).max())
    return {"duration_s": duration, "communication_step_s": 1e-4, "rows": rows,
            "force_window": "t >= 1 s, as the RMS",
            "force_max_relative_first_0.2_s_at_20_kHz": whole_20khz,
            "met": all(all(r["rms_within"]) and r["force_within"] for r in rows.values())}


def cosim(plant_fmu: Path, ctrl_fmu: Path, duration: float):
    """Check 3's master loop: the two FMUs at the controller's rate, the plant's encoder
    readings (its lengths rounded to the 1 µm encoders) into the controller."""
    P, C = FmuRunner(plant_fmu, "plant"), FmuRunner(ctrl_fmu, "controller")
    P.start({"disturbance_scale": 1.0})
    C.start({})
    period = 1.0 / 2000.0
    tin, legs = P.refs(TAUS), P.refs(READINGS)
    state = P.refs(POSE)
    cin, cout = C.refs(LEGS), C.refs(TAUS)
    n = int(round(duration / period))
    X = np.empty((n + 1, 6))
    F = np.empty((n + 1, 6))
    X[0] = P.get(state)
    tp, tc = np.empty(n), np.empty(n)
    t0 = time.perf_counter()
    for k in range(n):
        t = k * period
        C.set(cin, P.get(legs))  # the plant's encoder readings, rounded to 1 µm
        a = time.perf_counter()
        C.step(t, period)
        b = time.perf_counter()
        F[k] = C.get(cout)
        P.set(tin, F[k])
        c = time.perf_counter()
        P.step(t, period)
        tp[k], tc[k] = time.perf_counter() - c, b - a
        X[k + 1] = P.get(state)
    wall = time.perf_counter() - t0
    C.set(cin, P.get(legs))
    C.step(n * period, period)
    F[n] = C.get(cout)
    P.close()
    C.close()
    return np.arange(n + 1) * period, X, F, wall, tp, tc


def adrc_check(plant_fmu: Path, ctrl_fmu: Path, duration: float) -> dict:
    """Check 3 and the speed of check 4."""
    T, X, F, wall, tp, tc = cosim(plant_fmu, ctrl_fmu, duration)
    ref = cp.simulate("adrc", "disturbed", duration, dt=5e-4, **ADRC)
    if not np.allclose(ref.t, T, atol=1e-12, rtol=0.0):
        raise AssertionError("record instants differ")
    E = X - ref.X_d
    out = {"duration_s": duration, "samples": len(T) - 1}

    def compare(sim, label):
        rf, rs = rms(T, E), rms(sim.t, sim.error)
        rel = np.abs(F - sim.tau).max(axis=1) / np.abs(sim.tau).max(axis=1)
        bad = np.flatnonzero(rel > COMMAND_REL)
        return {"engine": label, "rms_fmu": rf.tolist(), "rms_simulate": rs.tolist(),
                "rms_relative": (rf / rs - 1.0).tolist(),
                "rms_within": (np.abs(rf - rs) <= RMS_REL * rs + RMS_ABS).tolist(),
                "norms_fmu": norms(T, E), "norms_simulate": norms(sim.t, sim.error),
                "first_100_commands_max_relative": float(rel[:100].max()),
                "first_100_equal": bool(rel[:100].max() <= COMMAND_REL),
                "first_differing_sample": int(bad[0]) if bad.size else None}

    out["pinocchio"] = compare(ref, "pinocchio (simulate's default)")
    lag = cp.simulate("adrc", "disturbed", duration, dt=5e-4, engine="lagrange",
                      tolerance=1e-12, **ADRC)
    out["lagrange"] = compare(lag, "lagrange, tolerance 1e-12")
    # where Pinocchio parts: its held-force stepper's first step is first order (it has no
    # history), whatever the tolerance; the first sample's pose against the Lagrange engine's
    tight = cp.simulate("adrc", "disturbed", 0.002, dt=5e-4, tolerance=1e-12, **ADRC)
    out["pinocchio_first_sample_pose_difference_m"] = float(
        np.abs(tight.X[1, :3] - lag.X[1, :3]).max())
    out["fmu_first_sample_pose_difference_m"] = float(np.abs(X[1, :3] - lag.X[1, :3]).max())
    spread = {}
    for tol in (1e-7, 1e-9, 1e-11):
        s = cp.simulate("adrc", "disturbed", duration, dt=5e-4, tolerance=tol, **ADRC)
        spread[f"{tol:g}"] = {"rms": rms(s.t, s.error).tolist(), "norms": norms(s.t, s.error)}
    # the statistic's own spread: Pinocchio from starts moved by ~1 nm (engines_crosscheck.py's
    # ensemble): a plant within 3 sigma of its mean (or inside its range) on every coordinate
    # is as close as the run's quantisation lets two runs be
    rng = np.random.default_rng(0)
    home = cp.load(with_visuals=False).params.home_pose
    ens = np.array([rms(s.t, s.error) for s in (
        cp.simulate("adrc", "disturbed", duration, X0=(home + 1e-9 * rng.normal(size=6)).tolist(),
                    **ADRC) for _ in range(ENSEMBLE))])
    mean, std, lo, hi = ens.mean(0), ens.std(0, ddof=1), ens.min(0), ens.max(0)
    out["ensemble"] = {"members": ENSEMBLE, "perturbation_m": 1e-9, "mean": mean.tolist(),
                       "std": std.tolist(), "min": lo.tolist(), "max": hi.tolist(),
                       "max_relative_to_pinocchio": float(np.maximum(
                           np.abs(hi / np.array(out["pinocchio"]["rms_simulate"]) - 1),
                           np.abs(lo / np.array(out["pinocchio"]["rms_simulate"]) - 1)).max())}
    for key in ("pinocchio", "lagrange"):
        rf = np.array(out[key]["rms_fmu"])
        z = np.abs(rf - mean) / std
        out[key]["ensemble_sigma"] = z.tolist()
        out[key]["within_ensemble"] = bool(np.all((z <= 3) | ((rf >= lo) & (rf <= hi))))
    base = np.array(spread["1e-11"]["rms"])
    out["pinocchio_rms_over_tolerances"] = spread
    out["pinocchio_rms_spread_per_coordinate"] = float(max(
        np.abs(np.array(v["rms"]) / base - 1.0).max() for v in spread.values()))
    out["speed_in_this_run"] = {"plant_doStep_median_us": float(1e6 * np.median(tp)),
                                "controller_doStep_median_us": float(1e6 * np.median(tc))}
    return out


def speed(plant_fmu: Path, ctrl_fmu: Path) -> dict:
    """Check 4: a 20 s co-simulation at 2 kHz."""
    T, X, F, wall, tp, tc = cosim(plant_fmu, ctrl_fmu, 20.0)
    return {"duration_s": 20.0, "wall_s": wall, "real_time_factor": 20.0 / wall,
            "plant_doStep_median_us": float(1e6 * np.median(tp)),
            "controller_doStep_median_us": float(1e6 * np.median(tc)),
            "targets": {"plant_us": 50.0, "controller_us": 20.0, "real_time_factor": 10.0}}


def bed_check(out: Path, duration: float = 2.0) -> dict:
    """The crushing case: the plant FMU with its bed on (the paper point's weak bed), the
    controller FMU with the bed model fed forward, against simulate's run of it."""
    from crusher_pin.sim.config import PAPER_MATERIAL_SCALE
    from crusher_pin.sim.fmu_export import export_fmus

    kw = dict(controller="adrc", scenario="crushing", bed_feedforward=1.0, duration=duration,
              **ADRC)
    plant, ctrl = export_fmus(out / "crushing", **kw)
    P, C = FmuRunner(plant, "plant"), FmuRunner(ctrl, "controller")
    P.start({"bed_scale": PAPER_MATERIAL_SCALE})
    C.start()
    e, tin, pose = P.refs(READINGS), P.refs(TAUS), P.refs(POSE)
    cin, cout = C.refs(LEGS), C.refs(TAUS)
    period = 5e-4
    n = int(round(duration / period))
    X, tp = [P.get(pose)], np.empty(n)
    for k in range(n):
        C.set(cin, P.get(e))
        C.step(k * period, period)
        P.set(tin, C.get(cout))
        a = time.perf_counter()
        P.step(k * period, period)
        tp[k] = time.perf_counter() - a
        X.append(P.get(pose))
    P.close()
    C.close()
    ref = cp.simulate(dt=period, **kw)
    T = np.arange(n + 1) * period
    rf, rs = rms(T, np.array(X) - ref.X_d), rms(ref.t, ref.error)
    from crusher_pin.loads import MaterialLoad

    p = cp.load(with_visuals=False).params
    elements = int(MaterialLoad.for_trajectory(p.chamber, p.bed, ref_trajectory(kw)).packed[0])
    return {"duration_s": duration, "bed_scale": PAPER_MATERIAL_SCALE, "bed_elements": elements,
            "rms_fmu": rf.tolist(),
            "rms_simulate": rs.tolist(), "rms_relative": (rf / rs - 1.0).tolist(),
            "plant_doStep_median_us": float(1e6 * np.median(tp))}


def ref_trajectory(kw: dict):
    """The reference of the run ``kw`` (simulate's settings)."""
    cfg = resolve_config(None, **kw)
    return RunParts.from_config(cfg, cp.load(with_visuals=False)).trajectory


def engine_check(duration: float) -> dict:
    """Check 5: engine "fmu" in the one loop against Pinocchio."""
    a = cp.simulate("adrc", "disturbed", duration, **ADRC)
    b = cp.simulate("adrc", "disturbed", duration, engine="fmu", **ADRC)
    deviations = b.deviations(a, t_from=1.0, tolerance=ENGINE_AGREEMENT)
    ra, rb = a.metrics(), b.metrics()
    return {"rms_pinocchio": [ra[d]["rms"] for d in DOF], "rms_fmu": [rb[d]["rms"] for d in DOF],
            "deviations": deviations, "agrees": not deviations, "wall_s": {"pinocchio": a.meta["wall_time"],
                                           "fmu": b.meta["wall_time"]}}


def main(argv: list[str] | None = None) -> int:
    """All checks; the result files."""
    import argparse
    from importlib.metadata import version

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=3.0)
    ap.add_argument("--reference", action="store_true",
                    help="only write the FMU models' reference results "
                         "(crusher_pin/_ext/fmu/*/reference.csv) from the default export")
    args = ap.parse_args(argv)
    if args.reference:
        from crusher_pin.fmu import reference
        from crusher_pin.sim.fmu_export import export_fmus

        with tempfile.TemporaryDirectory(prefix="fmu-reference-") as tmp:
            results = reference.run(*export_fmus(tmp))
        for identifier, rows in results.items():
            io.write_text(reference.path_of(identifier), reference.text(identifier, rows))
            print(f"wrote {reference.path_of(identifier)}")
        return 0
    with tempfile.TemporaryDirectory(prefix="fmu-check-") as tmp:
        tmp = Path(tmp)
        ex, (plant, ctrl) = export(tmp)
        res = {"fmpy": version("fmpy"), "export": ex,
               "ctc": ctc_check(plant, args.duration),
               "adrc": adrc_check(plant, ctrl, args.duration),
               "speed": speed(plant, ctrl),
               "bed": bed_check(tmp),
               "engine": engine_check(args.duration)}
    io.write_text(RESULTS / "fmu_crosscheck.json", json.dumps(res, indent=2) + "\n")
    md = report(res)
    io.write_text(RESULTS / "fmu_crosscheck.md", md)
    print(md)
    return 0


def report(res: dict) -> str:
    """The markdown summary."""
    ex, ctc, ad, sp = res["export"], res["ctc"], res["adrc"], res["speed"]
    md = ["# FMU cross-check", "", f"Written by `python validation/fmu_crosscheck.py` (FMPy "
          f"{res['fmpy']}).", ""]
    md.append(f"- Export: {ex['export_wall_s']:.1f} s for both; `validate_fmu`: "
              + "; ".join(f"{k} {len(v['validate_fmu'])} problem(s)" for k, v in
                          ex["files"].items())
              + "; the plant rebuilt from its sources/ alone gives "
              + ("the same outputs" if ex["rebuilt_from_sources"]["same_outputs"]
                 else "DIFFERENT outputs")
              + f"; FMPy's CMake build: {ex['fmpy_build_platform_binary']}.")
    f3 = ex["fmi3"]
    md.append("- FMI 3.0 (`--fmi-version 3`): `validate_fmu` " + "; ".join(
        f"{k} {len(v)} problem(s)" for k, v in f3["validate_fmu"].items())
        + "; the two connected give " + ("the same commands and poses, to the bit, as the FMI "
                                         "2.0 pair over 1 s" if f3["same_commands_as_fmi2_1_s"]
                                         and f3["same_poses_as_fmi2_1_s"]
                                         else "NOT the FMI 2.0 pair's numbers") + ".")
    rows = list(ctc["rows"].values())
    r = ctc["rows"]["simulate default / fmu default"]
    moved = max(abs(a - b) for x in rows for a, b in zip(x["rms_relative"], r["rms_relative"]))
    md.append(f"- CTC, the plant FMU and the law in Python at 10 kHz (held over each 0.1 ms) "
              f"against `simulate(\"ctc\", \"disturbed\", {ctc['duration_s']:g})`: RMS "
              + ", ".join(f"{d} {100 * x:+.2f} %" for d, x in zip(DOF, r["rms_relative"]))
              + f"; forces within {100 * r['force_max_relative']:.3f} % over t ≥ 1 s "
              + ("(met: " if all(x["rms_within"] and x["force_within"] for x in rows)
                 else "(NOT met: ")
              + f"2 % + 0.01 µm / µrad, 0.1 %), {100 * r['force_max_relative_whole_run']:.2f} % "
              f"over the whole run (at t = {r['force_max_relative_whole_run_at_s']:g} s, the "
              f"start's transient). With simulate's or the plant's tolerance divided by ten the "
              f"RMS differences move by at most {100 * moved:.2f} points.")
    md.append(f"- The start's transient is the law's sampling: at 20 kHz the forces of the first "
              f"0.2 s are within {100 * ctc['force_max_relative_first_0.2_s_at_20_kHz']:.2f} %.")
    for key in ("pinocchio", "lagrange"):
        r = ad[key]
        md.append(f"- ADRC, the two FMUs at 2 kHz against simulate, engine {r['engine']}: RMS "
                  + ", ".join(f"{d} {100 * x:+.1f} %" for d, x in zip(DOF, r["rms_relative"]))
                  + f" (position norm {1e6 * r['norms_fmu'][0]:.3f} / "
                  f"{1e6 * r['norms_simulate'][0]:.3f} µm, orientation "
                  f"{1e6 * r['norms_fmu'][1]:.3f} / {1e6 * r['norms_simulate'][1]:.3f} µrad); "
                  f"the first 100 commands within {r['first_100_commands_max_relative']:.1e} "
                  f"relative; the first sample that differs by more than 1e-9: "
                  f"{r['first_differing_sample']}; against the ensemble at most "
                  f"{max(r['ensemble_sigma']):.1f} σ: "
                  + ("within it" if r["within_ensemble"] else "BEYOND it") + ".")
    md.append(f"- Where Pinocchio parts: after the first sample its pose is "
              f"{ad['pinocchio_first_sample_pose_difference_m']:.1e} m from the Lagrange "
              f"engine's (its held-force stepper's first step is first order, whatever the "
              f"tolerance), the FMU's {ad['fmu_first_sample_pose_difference_m']:.1e} m; a 1 µm "
              f"reading flips at sample 3.")
    en_ = ad["ensemble"]
    md.append(f"- The ensemble: Pinocchio from {en_['members']} starts moved by ~1 nm moves its "
              f"RMS by up to {100 * en_['max_relative_to_pinocchio']:.1f} % (the errors are "
              f"below the encoders' 1 µm and a statistic of their quantisation).")
    spread = ad["pinocchio_rms_over_tolerances"]
    md.append("- Pinocchio's own RMS of that run over its tolerances: " + "; ".join(
        f"{k}: position {1e6 * v['norms'][0]:.3f} µm, orientation {1e6 * v['norms'][1]:.3f} "
        f"µrad" for k, v in spread.items()) + f"; per coordinate it moves by up to "
        f"{100 * ad['pinocchio_rms_spread_per_coordinate']:.1f} % between them.")
    md.append(f"- Speed: plant doStep (0.5 ms) median {sp['plant_doStep_median_us']:.1f} µs "
              f"(target 50), controller {sp['controller_doStep_median_us']:.1f} µs (target "
              f"20); 20 s at 2 kHz in {sp['wall_s']:.2f} s, {sp['real_time_factor']:.1f}x real "
              f"time (target 10x).")
    bd = res.get("bed")
    if bd:
        md.append(f"- The crushing case ({bd['duration_s']:g} s, the plant's bed on at "
                  f"{bd['bed_scale']:.3g}, the controller's bed model fed forward): RMS "
                  + ", ".join(f"{d} {100 * x:+.1f} %" for d, x in
                              zip(DOF, bd["rms_relative"]))
                  + f" of simulate's; the plant's doStep costs {bd['plant_doStep_median_us']:.0f}"
                  f" µs with the bed (six evaluations of its {bd['bed_elements']} elements a "
                  f"substep; the "
                  f"target's 50 µs is the disturbed run's).")
    en = res["engine"]
    md.append("- Engine 'fmu' in simulate against Pinocchio (ADRC digital): RMS " + ", ".join(
        f"{d} {1e6 * a:.3g} / {1e6 * b:.3g}" for d, a, b in
        zip(DOF, en["rms_fmu"], en["rms_pinocchio"])) + " µm or µrad (FMU / Pinocchio): "
        + ("within the engines' agreement criterion" if en["agrees"]
           else "; ".join(en["deviations"])) + ".")
    return "\n".join(md) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
