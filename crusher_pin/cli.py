"""The ``crusher-pin`` command line: info | validate | simulate | modes | sizing | reproduce |
study | export | view.

Every error is one line ``crusher-pin: error: ...`` on stderr with exit status 2;
results are written atomically.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
import sys
from pathlib import Path

import numpy as np

from . import io
from .errors import (
    ConfigurationError,
    CrusherError,
    ParameterError,
    StudyInterrupted,
    WorkspaceError,
    prefixed,
)
from .sim.config import ENCODER_RANGE, ENGINES

PROG = "crusher-pin"


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump) and exit status 2."""

    def error(self, message: str):  # noqa: D102
        raise _UsageError(message)


class _UsageError(Exception):
    pass


def _info(args) -> int:
    from .machine import known_answers
    from .machine.model import load

    c = load(with_visuals=False)
    p = c.params
    X0 = p.home_pose
    tau = c.inverse_dynamics(X0, np.zeros(6), np.zeros(6))
    from . import __version__, backend

    info = {
        "version": __version__,
        "backend": backend(),
        "urdf": str(c.chain.path),
        "tree": {"nq": c.model.nq, "nv": c.model.nv, "loops": len(c.chain.loops),
                 "constraints": c.chain.n_constraints},
        "degrees_of_freedom": c.model.nv - c.chain.n_constraints,
        "home_pose": X0.tolist(),
        "home_leg_lengths_m": c.leg_lengths(X0).tolist(),
        "home_static_forces_N": tau.tolist(),
        "home_condition_number": c.condition_number(X0),
        "parameters": {f.name: (list(getattr(p, f.name)) if isinstance(getattr(p, f.name), tuple)
                                else getattr(p, f.name)) for f in dataclasses.fields(p)},
    }
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(f"crusher-pin {__version__}: {c.chain.path}")
    print(f"  backend: {info['backend']}")
    print(f"  tree: nq = {c.model.nq}, nv = {c.model.nv}; {len(c.chain.loops)} spherical loop "
          f"closures ({c.chain.n_constraints} constraints) -> {info['degrees_of_freedom']} DOF")
    print(f"  mantle: M = {p.mantle_mass:g} kg, I_c = {p.mantle_inertia} kg·m², "
          f"h1 = {p.mantle_com_height:g} m, h = {p.home_height:g} m")
    print(f"  legs: m1 = {p.cylinder_mass:g} kg at s1 = {p.cylinder_com:g} m, "
          f"m2 = {p.rod_mass:g} kg at s2 = {p.rod_com:g} m, "
          f"stroke [{p.stroke_min:g}, {p.stroke_max:g}] m")
    print(f"  hinges: R_b = {p.base_radius:g} m, R_p = {p.mantle_radius:g} m (estimates)")
    print(f"  home leg lengths: {np.round(c.leg_lengths(X0), 6).tolist()} m "
          f"(known answer {known_answers.HOME_LEG_LENGTH} m)")
    print(f"  home static forces: {np.round(tau, 2).tolist()} N "
          f"(known answer {known_answers.HOME_STATIC_FORCE} N)")
    return 0


MAX_STATES = 100_000  # validate: random states to compare
VIEW_RANGES = {"speed": (0.01, 100.0), "fps": (1.0, 240.0)}  # view: × real time, frames/s
MAX_HOLD = 86_400.0  # [s] view: the longest timed serving
MAX_FRAMES = 100_000  # view: frames of one animation


def _validate(args) -> int:
    from .reports import paper as reports

    if not 1 <= args.states <= MAX_STATES:
        raise ConfigurationError(f"--states {args.states}: compare 1 … {MAX_STATES:,} states "
                                 f"(about 2 ms each)")
    if args.seed < 0:
        raise ConfigurationError(f"--seed {args.seed}: a seed is an integer >= 0")
    io.output_folder(args.out)
    ok = reports.cross_validation(args.out, args.states, args.seed, passive=not args.no_passive)
    return 0 if ok else 1


def _simulate(args) -> int:
    from .sim.simulation import resolve_config, simulate

    settings = {}
    for name in ("engine", "engine_timestep", "control_rate", "integrator", "tolerance",
                 "control_delay", "sensing",
                 "encoder_resolution", "encoder_noise", "noise_seed", "encoder_side",
                 "observer_bandwidth", "actuator_bandwidth", "observer_harmonics", "soft_start",
                 "bed_feedforward", "drive", "plant_fmu"):
        if getattr(args, name) is not None:
            settings[name] = getattr(args, name)
    if args.fixed_step:
        settings["fixed_step"] = True
    if args.actuator_limits:
        settings["actuator_limits"] = True
    if args.deflection_compensation:
        settings["deflection_compensation"] = True
    if args.material_scale is not None:
        settings["material_scale"] = args.material_scale
    if args.trajectory is not None:
        settings["trajectory"] = args.trajectory
    if args.tramp:
        settings["tramp"] = [_numbers("--tramp", t, ("time", "size", "angle")) for t in args.tramp]
    if args.fault:
        settings["faults"] = [_fault(f) for f in args.fault]
    if args.supervisor is not None:
        settings["supervisor"] = args.supervisor
    if args.bed_profile is not None:
        settings["bed_profile"] = _bed_profile(args.bed_profile)
    if args.bed_estimator is not None:
        settings["bed_estimator"] = None if args.bed_estimator == "none" else args.bed_estimator
    if args.css_setpoint is not None:
        settings["css_setpoint"] = _css_setpoint(args.css_setpoint)
    if args.bed_wear is not None:
        settings["bed_wear"] = args.bed_wear
    given = {k: v for k, v in (("controller", args.controller), ("scenario", args.scenario),
                               ("duration", args.duration), ("dt", args.dt)) if v is not None}
    cfg = resolve_config(args.config, **given, **settings)  # every setting checked first,
    believed = None
    if args.controller_params is not None:  # the controller's own machine (e.g. calibrated)
        from .machine.parameters import CrusherParameters

        believed = CrusherParameters.from_file(args.controller_params)
    crusher = None
    if args.effort_limit is not None and not (np.isfinite(args.effort_limit)
                                              and args.effort_limit > 0):
        raise ConfigurationError(f"--effort-limit {args.effort_limit!r} N must be finite and > 0")
    if args.plant_params is not None or args.effort_limit is not None:
        from .machine.model import build
        from .machine.parameters import CrusherParameters, default_parameters

        plant = (CrusherParameters.from_file(args.plant_params) if args.plant_params is not None
                 else default_parameters())
        if args.plant_params is not None:  # the real machine; the controller keeps the drawing
            believed = believed or default_parameters()
        if args.effort_limit is not None:  # the legs' rating: the machine's, not a belief
            plant = plant.replace(effort_limit=float(args.effort_limit))
        crusher = build(plant)
    out = io.output_folder(args.out)  # then the folder: a refused run leaves none behind
    r = simulate(config=cfg, progress=not args.quiet, crusher=crusher, model_params=believed)
    name = f"{_law_stem(r.meta)}_{r.meta['scenario']}"
    if r.meta.get("engine", "pinocchio") != "pinocchio":
        name += f"_{r.meta['engine']}"
    paths = r.save(out / name, metrics=True, figure=True)
    m = r.metrics()
    print(f"{name}: {r.meta['duration']:g} s simulated in {r.meta['wall_time']:.1f} s")
    print("  RMS error (t >= 1 s): " + ", ".join(
        f"{d} {m[d]['rms']:.3g}" for d in ("x", "y", "z", "alpha", "beta", "gamma"))
        + "  [m, rad]")
    if "estimation" in m:
        print("  pose estimate RMS error (t >= 1 s): " + ", ".join(
            f"{d} {m['estimation'][d]['rms']:.3g}" for d in ("x", "y", "z", "alpha", "beta",
                                                             "gamma"))
            + f"  [m, rad]; {r.meta['control_samples']} samples at {r.meta['control_rate']:g} Hz")
    lo, hi = m["force_range"]
    drift = ("loop drift per step {:.2e} m (before projection)" if r.meta.get("timestep") is None
             else "loop-closure error {:.2e} m at most (the engine's own constraints)")
    print("  " + drift.format(m["max_loop_drift"]) + "; " + _integrated(r.meta))
    rating, peak = r.meta["effort_limit"], m["max_actuator_force"]
    print(f"  actuator forces: {lo:.0f} … {hi:.0f} N for t >= {m['t_from']:g} s; peak "
          f"{peak:.0f} N over the whole run (the start-up at t = 0 included)"
          + (f" — ABOVE the {rating:.0f} N rating ({peak / rating:.1f}×; a machine with "
             f"stronger legs: --effort-limit N)" if peak > rating
             else f", within the {rating:.0f} N rating"))
    if "css" in m:
        css = m["css"]
        print(f"  closed-side setting: {1e3 * css['min']:.2f} mm at its smallest, against the "
              f"reference motion's {1e3 * css['reference']:.2f} mm; deviation RMS "
              f"{1e3 * css['rms']:.3g} mm, max {1e3 * css['max']:.3g} mm (t >= {m['t_from']:g} s)")
        if "setpoint_rms" in css:
            print(f"  CSS held at its setpoint: off by {1e3 * css['setpoint_rms']:.3g} mm RMS, "
                  f"{1e3 * css['setpoint_max']:.3g} mm at most")
    if "drive" in m:
        print("  " + _drive_line(r.meta.get("drive", {}), m["drive"]))
    if "bed_factor" in m:
        b = m["bed_factor"]
        print(f"  bed learnt: {b['final']:.3f} × the calibrated bed at the end (the plant's "
              f"{b['final_true']:.3f}); error RMS {b['rms_error']:.3g}, max "
              f"{b['max_error']:.3g} (t >= {m['t_from']:g} s)")
    for line in _events_lines(r):
        print(line)
    e = m.get("energy")
    if e is not None:
        net = e["energy_per_cycle"]
        why = (" (negative: the external load does net work on the mantle over a cycle, and "
               "the actuators absorb it)" if net < 0 else "")
        print(f"  per gyration ({e['cycles']} whole cycles after {m['t_from']:g} s): actuator "
              f"work {net:.4g} J net{why}, +{e['positive_work_per_cycle']:.4g} J "
              f"positive (regenerated {e['regenerated_work_per_cycle']:.4g} J), on the "
              f"material {e['material_work_per_cycle']:.4g} J; mean power "
              f"{e['mean_power']:.4g} W; over these cycles peak leg force "
              f"{max(e['peak_force_per_leg']):.0f} N of {e['force_limit']:.0f} N, speed "
              f"{max(e['peak_speed_per_leg']):.3g} m/s of {e['speed_limit']:.3g} m/s"
              + (f"; saturated {100 * e['saturated_fraction']:.1f} % of the time"
                 if e.get("saturated_fraction") is not None else ""))
    for p in paths:
        print(f"  wrote {p}")
    return 0


def _law_stem(meta: dict) -> str:
    """A law's name fit for a file: a built-in's own; a law from outside its ``name`` or its
    class's ("examples/pd_gravity.py:PDGravity" -> "pd_gravity"), letters, digits, ".", "-"
    and "_" only."""
    if ":" not in meta["controller"]:
        return meta["controller"]
    name = meta.get("law_name") or meta["controller"].rpartition(":")[2]
    return re.sub(r"[^\w.-]", "_", str(name)).strip("._") or "law"


def _numbers(flag: str, text: str, names: tuple) -> dict:
    """``"1.5,0.07,0.7"`` as {names: numbers}; a one-line error naming the flag otherwise."""
    parts = text.split(",")
    try:
        values = [float(x) for x in parts]
    except ValueError:
        values = None
    if values is None or len(values) != len(names):
        raise ConfigurationError(f"{flag} {text!r} must be {','.join(names)} (numbers)")
    return dict(zip(names, values))


def _bed_profile(text: str):
    """``--bed-profile T:F,T:F,...`` (piecewise linear) or ``walk:SEED`` as a bed profile."""
    if text.startswith("walk"):
        _, _, seed = text.partition(":")
        if not seed.strip().isdigit():
            raise ConfigurationError(f"--bed-profile {text!r}: a walk is walk:SEED (an integer "
                                     f">= 0)")
        return {"kind": "walk", "seed": int(seed)}
    points = []
    for part in text.split(","):
        t, _, f = part.partition(":")
        try:
            points.append((float(t), float(f)))
        except ValueError:
            raise ConfigurationError(f"--bed-profile {text!r} must be T:FACTOR,T:FACTOR,... "
                                     f"(numbers) or walk:SEED") from None
    return points


def _css_setpoint(text: str):
    """``--css-setpoint CSS`` [m] or ``T:CSS,T:CSS,...`` as a CSS setpoint."""
    try:
        if ":" not in text:
            return float(text)
        return [tuple(float(x) for x in part.split(":", 1)) for part in text.split(",")]
    except ValueError:
        raise ConfigurationError(f"--css-setpoint {text!r} must be a CSS [m] or T:CSS,T:CSS,... "
                                 f"(numbers)") from None


def _fault(text: str) -> dict:
    """``--fault kind,leg,time[,value]`` (``feed_surge,time,value``) as a fault table."""
    kind, _, rest = text.partition(",")
    if kind == "feed_surge":
        return {"kind": kind, **_numbers("--fault", rest, ("time", "value"))}
    parts = rest.split(",")
    names = ("leg", "time") + (("value",) if len(parts) > 2 else ())
    f = _numbers("--fault", rest, names)
    leg = f["leg"]
    f["leg"] = int(leg) if float(leg).is_integer() else leg
    return {"kind": kind, **f}


def _events_lines(r) -> list[str]:
    """The run summary's lines of its events (docs/faults.md)."""
    from .sim.events import describe

    out = [f"  event: {describe(e)}" for e in r.events]
    ended = r.meta.get("ended")
    if ended:
        out.append(f"  the run ended at t = {ended['time']:.4g} s after the fault: {ended['why']}")
    return out


def _drive_line(meta: dict, states: dict) -> str:
    """The run summary's line of a real drive: each state's range over the whole run, and
    the shown one against its limits (tank … supply, ± the peak current)."""
    unit = {"_pa": (1e-5, "bar"), "_a": (1.0, "A"), "_n_s": (1.0, "N·s"), "_per_s": (1.0, "/s")}

    def scaled(name):
        for suffix, (k, u) in unit.items():
            if name.endswith(suffix):
                return name[:-len(suffix)], k, u
        return name, 1.0, ""

    parts = []
    for name, v in states.items():
        label, k, u = scaled(name)
        parts.append(f"{label} {k * v['min_run']:.4g} … {k * v['max_run']:.4g}{' ' + u if u else ''}")
    line = f"drive {meta.get('name', '?')}: " + ", ".join(parts)
    shown = meta.get("shown")
    if shown and shown["state"] in states:
        _, k, u = scaled(shown["state"])
        v = states[shown["state"]]
        inside = shown["low"] <= v["min_run"] and v["max_run"] <= shown["high"]
        line += (f" ({'within' if inside else 'OUTSIDE'} {k * shown['low']:.4g} … "
                 f"{k * shown['high']:.4g} {u})")
    return line + " over the whole run"


def _integrated(meta: dict) -> str:
    """What a run integrated: the continuous engine's steps, or a sampled run's control
    samples and the plant's steps under each held force."""
    if meta.get("control_samples") is not None:
        chain = {"compiled": "the compiled step", "engine": "the compiled engine",
                 "python": "the Python chain"}.get(meta.get("chain"), "the chain")
        iterations = meta.get("kinematics_iterations_max")
        return (f"{meta['control_samples']} control samples at {meta['control_rate']:g} Hz on "
                f"{chain}" + ("" if iterations is None else
                             f" (forward kinematics: at most {iterations} Newton iterations)")
                + f", {meta.get('held_steps') or meta['steps']} plant steps under the held "
                  f"forces")
    if meta.get("timestep") is not None:  # a fixed-step engine
        return (f"{meta['steps']} {meta['engine']} steps of {meta['timestep']:g} s "
                f"({meta['integrator']})")
    return f"{meta['steps']} {meta['integrator']} steps"


def _calibrate(args) -> int:
    from . import calibration
    from .machine.as_built import plant_parameters
    from .machine.parameters import DEFAULT_PARAMETER_FILE, CrusherParameters, default_parameters

    nominal = CrusherParameters.from_file(args.params) if args.params else default_parameters()
    try:
        noise = calibration.campaign.check_noise(args.pose_noise or calibration.POSE_NOISE)
    except ConfigurationError as exc:
        raise prefixed(exc, "--pose-noise") from None
    lo, hi = ENCODER_RANGE
    if args.encoder_resolution is not None and not (np.isfinite(args.encoder_resolution)
                                                    and lo <= args.encoder_resolution <= hi):
        raise ConfigurationError(f"--encoder-resolution {args.encoder_resolution!r} m must lie "
                                 f"in [{lo:g}, {hi:g}] m (crusher_pin.sim.config.ENCODER_RANGE)")
    resolution = args.encoder_resolution or 1e-6
    prior = args.tolerance
    if prior is not None and not (np.isfinite(prior) and 0 < prior <= 0.01):
        raise ConfigurationError(f"--tolerance {prior!r} m is the drawing's tolerance (a "
                                 f"standard deviation): it must lie in (0, 0.01] m")
    machine = None
    if args.reference_points is not None and args.measurements is None:
        raise ConfigurationError("--reference-points registers a real campaign's instrument: "
                                 "give its --measurements too")
    registered = None
    from .calibration import holdout

    held = None
    if args.measurements is not None:  # a real campaign: the machine is not known
        if args.hinge_error is not None or args.encoder_offset is not None:
            raise ConfigurationError("--measurements reads a real campaign: --hinge-error and "
                                     "--encoder-offset describe a simulated machine, not both")
        campaign = calibration.read_csv(args.measurements, noise, resolution / np.sqrt(12.0))
        if args.reference_points is not None:  # the instrument's frame onto the base frame
            from .calibration import registration

            registered = registration.register(*registration.read_points(
                args.reference_points))
            campaign = registration.to_base(campaign, registered)
        if args.holdout:
            campaign, held = holdout.split(campaign, args.holdout)
        result = calibration.identify(campaign, nominal, prior=prior)
    else:
        args.hinge_error = 5e-4 if args.hinge_error is None else args.hinge_error
        args.encoder_offset = 5e-4 if args.encoder_offset is None else args.encoder_offset
        for flag, value in (("--hinge-error", args.hinge_error),
                            ("--encoder-offset", args.encoder_offset)):
            if not (np.isfinite(value) and value >= 0):
                raise ConfigurationError(f"{flag} {value!r} m is a standard deviation: it must "
                                         f"be finite and >= 0")
        if args.machine_seed < 0:
            raise ConfigurationError(f"--machine-seed {args.machine_seed} must be >= 0")
        flags = {"hinge_error": "--hinge-error", "encoder_offset": "--encoder-offset",
                 "seed": "--machine-seed"}
        machine = plant_parameters(nominal, {"hinge_error": args.hinge_error,
                                             "encoder_offset": args.encoder_offset,
                                             "seed": args.machine_seed}, label=flags.get)
        try:
            run = calibration.calibrate(machine, nominal, poses=args.poses, rule=args.design,
                                        pose_noise=noise, encoder_resolution=resolution,
                                        seed=args.machine_seed, prior=prior)
        except (WorkspaceError, ParameterError) as exc:  # the cause first: the machine's errors
            raise prefixed(exc, f"the machine of --hinge-error {args.hinge_error:g} m, "
                                f"--encoder-offset {args.encoder_offset:g} m, --machine-seed "
                                f"{args.machine_seed}") from None
        result, campaign = run.calibration, run.campaign
        if args.holdout:  # fitted again on the rows not set aside
            campaign, held = holdout.split(campaign, args.holdout)
            result = calibration.identify(campaign, nominal, prior=prior)
    report = calibration.report(result, nominal, machine, resolution)
    if args.holdout:  # ISO 9283 on the poses the fit did not see
        report["holdout"] = holdout.pose_accuracy(result.params, held)
    report.update(registration=None if registered is None else registered.describe(),
                  design=None if args.measurements else args.design,
                  pose_noise=list(noise), encoder_resolution_m=resolution,
                  machine={"hinge_error_m": args.hinge_error, "encoder_offset_m":
                           args.encoder_offset, "seed": args.machine_seed}
                  if machine is not None else None)
    out = io.output_folder(args.out)  # every input checked and the fit done: only now
    paths = [calibration.write_parameter_file(out / "calibrated.toml", result.params,
                                              args.params or DEFAULT_PARAMETER_FILE,
                                              result.uncertainty),
             io.write_json(out / "calibration.json", report),
             calibration.write_csv(out / "campaign.csv", campaign)]
    if machine is not None:  # the simulated machine itself, for simulate --plant-params
        paths.append(calibration.write_parameter_file(out / "machine.toml", machine,
                                                      args.params or DEFAULT_PARAMETER_FILE))
    print(f"calibrated from {result.poses} poses: condition number "
          f"{result.condition_number:.0f}; residual RMS {1e6 * result.residual_rms_before:.1f} "
          f"µm -> {1e6 * result.residual_rms_after:.2f} µm")
    print(f"  χ² {result.chi2:.0f} on {result.dof} degrees of freedom (P(larger) "
          f"{result.chi2_p:.2g}); standard uncertainties: hinges "
          f"{1e6 * result.uncertainty[:36].max():.0f} µm, encoder offsets "
          f"{1e6 * result.uncertainty[36:].max():.0f} µm at most; pose from the parameters "
          + ", ".join(f"{1e6 * v:.2g}" for v in report["pose_uncertainty_gyration"])
          + " [µm, µrad] at most along the gyration")
    for o in result.outliers:
        print(f"  excluded row {o['row'] + 1}: {o['what']} off by "
              f"{abs(o['normalised_residual']):.0f} σ")
    if held is not None:
        h = report["holdout"]
        print(f"  held out {h['visits']} poses (ISO 9283): pose accuracy AP_P "
              f"{1e6 * h['AP_P_mean_m']:.3g} µm mean, {1e6 * h['AP_P_max_m']:.3g} µm max, "
              f"AP_a,b,c " + ", ".join(f"{1e6 * v:.3g}" for v in h["AP_abc_max_rad"])
              + " µrad max (the instrument's σ "
              f"{1e6 * h['instrument_noise'][0]:g} µm / {1e6 * h['instrument_noise'][1]:g} µrad "
              f"in them)")
    if report["pose_error_rms"] is not None:
        print("  pose error along the gyration (RMS): calibrated "
              + ", ".join(f"{1e6 * v:.2g}" for v in report["pose_error_rms"])
              + "; the drawing " + ", ".join(f"{1e6 * v:.3g}"
                                              for v in report["nominal_pose_error_rms"])
              + "  [µm, µrad]")
    for p in paths:
        print(f"  wrote {p}")
    return 0


def _sizing(args) -> int:
    from .control.trajectory import preset
    from .machine.model import build, load
    from .machine.parameters import CrusherParameters
    from .reports import sizing

    preset(args.trajectory)  # every setting checked before any work or folder
    params = CrusherParameters.from_file(args.params) if args.params else None
    ratings = {k: v for k, v in (("effort_limit", args.rating_force),
                                 ("velocity_limit", args.rating_speed)) if v is not None}
    for name, value in ratings.items():
        if not (np.isfinite(value) and value > 0):
            flag = "--rating-force" if name == "effort_limit" else "--rating-speed"
            raise ConfigurationError(f"{flag} {value!r} must be finite and > 0")
    if ratings:
        params = (params or load(with_visuals=False).params).replace(**ratings)
    crusher = build(params) if params is not None else load(with_visuals=False)
    result = sizing.size(crusher, args.trajectory, args.material_scale)  # checks the scale
    series = result.pop("series")
    if args.drive is not None:
        from .reports import drive_sizing

        result["drive"] = drive_sizing.size_drive(args.drive, result, series, crusher.params)
    out = io.output_folder(args.out)  # only then the folder
    print(sizing.table(result))
    if args.drive is not None:
        print("\n".join(drive_sizing.lines(result["drive"])))
    paths = io.write_set(out / "sizing", {
        "sizing.json": lambda tmp: tmp.write_text(json.dumps(result, indent=2) + "\n"),
        "sizing.png": lambda tmp: sizing.plot(dict(result, series=series), tmp)})
    for path in paths:
        print(f"  wrote {path}")
    return 0


def _modes(args) -> int:
    from .machine.parameters import CrusherParameters
    from .reports import modes

    params = modes.machine(CrusherParameters.from_file(args.plant_params)
                           if args.plant_params is not None else None)
    loop = None
    if args.closed_loop:
        from .sim.config import SimulationConfig

        SimulationConfig(control_rate=args.control_rate, control_delay=args.control_delay,
                         encoder_side=args.encoder_side)  # checked as a run would check them
        loop = {"rate": args.control_rate, "delay": args.control_delay,
                "encoder_side": args.encoder_side}
        if args.omega_c == "auto":
            from .machine.model import build
            from .sim.sampled_loop import choose_bandwidth

            chosen = choose_bandwidth(build(params), args.control_rate, args.control_delay,
                                      args.encoder_side)
            loop.update(chosen.gains)
            print(f"ω_c chosen from the modes: {chosen.omega_c / (2 * np.pi):.1f} Hz, ω_o = "
                  f"{chosen.omega_o / chosen.omega_c:g}·ω_c (PM {chosen.analysis.phase_margin_deg:.0f}°, "
                  f"Ms {chosen.analysis.ms:.2f} at home)")
        elif args.omega_c is not None:
            try:
                fc = float(args.omega_c)
            except ValueError:
                raise ConfigurationError(f"--omega-c {args.omega_c!r} must be a frequency [Hz] "
                                         f"or 'auto'") from None
            if not (np.isfinite(fc) and 0 < fc < args.control_rate / 2):
                raise ConfigurationError(f"--omega-c {args.omega_c!r} Hz must be > 0 and below "
                                         f"the Nyquist frequency {args.control_rate / 2:g} Hz")
            loop["omega_c"] = 2 * np.pi * fc
    result = modes.gyration_modes(params, args.scenario, args.trajectory, args.held, loop=loop)
    out = io.output_folder(args.out)  # every setting and the machine checked before
    print(modes.table(result))
    for path in modes.write(result, out):
        print(f"  wrote {path}")
    return 0


def _reproduce(args) -> int:
    from .reports import paper as reports

    _check_workers(args)
    from .sim.simulation import resolve_config

    resolve_config(None, **{k: v for k, v in (("duration", args.duration), ("dt", args.dt))
                            if v is not None})  # the run length checked before the folder
    io.output_folder(args.out)
    ok = reports.reproduce(args.out, args.duration, args.dt, args.workers, args.scheduler,
                           progress=not args.quiet)
    return 0 if ok else 1


def _check_workers(args) -> None:
    if args.workers is not None and args.workers < 1:
        raise _UsageError(f"--workers {args.workers} must be >= 1")
    if args.workers is not None and args.scheduler is not None:
        raise _UsageError("--workers sizes a local cluster; with --scheduler the cluster's own "
                          "workers run the study")
    if args.workers is not None:
        from .study.engine import default_workers, max_workers

        if args.workers > max_workers():
            raise _UsageError(f"--workers {args.workers} is more than this machine can run: at "
                              f"most {max_workers()} ({default_workers()} cores × 4, and ~250 "
                              f"MiB of free memory each)")
    timeout = getattr(args, "worker_timeout", None)
    if timeout is not None and not (0 < timeout <= 86400):
        raise _UsageError(f"--worker-timeout {timeout:g} must be in (0, 86400] s")


def _study(args) -> int:
    from . import study

    _check_workers(args)
    spec = study.load_spec(args.spec)  # checked before any folder is made or cluster started
    res = study.run(spec, args.out, workers=args.workers, scheduler=args.scheduler,
                    worker_timeout=args.worker_timeout,
                    progress=not args.quiet)
    tp = res.throughput
    print(f"{spec.name}: {len(res.table)} runs ({tp.computed} computed, {tp.reused} reused, "
          f"{res.failed} failed); report {res.out / 'report.md'}, table "
          f"{res.out / 'runs.parquet'}")
    return 0


def _view(args) -> int:
    from .sim.result import SimulationResult
    from .view.meshcat_backend import check_host, stop_on_signals
    from .view.viewer import ABOUT, CAMERAS, check_exaggeration, check_t_from

    for name, (lo, hi) in VIEW_RANGES.items():  # every argument checked before any work
        value = getattr(args, name)
        if not (np.isfinite(value) and lo <= value <= hi):
            raise ConfigurationError(f"--{name} {value:g} must be in [{lo:g}, {hi:g}]")
    if not (args.hold == -1 or (np.isfinite(args.hold) and 0 <= args.hold <= MAX_HOLD)):
        raise ConfigurationError(f"--hold {args.hold:g} must be -1 (until Ctrl-C) or a time in "
                                 f"[0, {MAX_HOLD:g}] s")
    check_exaggeration(args.exaggerate)
    if args.about not in ABOUT:
        raise ConfigurationError(f"--about {args.about!r}: choose from {', '.join(ABOUT)}")
    check_host(args.host)
    if args.camera not in CAMERAS:
        raise ConfigurationError(f"--camera {args.camera!r}: choose from {', '.join(CAMERAS)}")
    if args.mode is not None and args.result is not None:
        raise ConfigurationError("--mode draws a mode of the machine, --result a run: give one")
    if args.plant_params is not None and args.mode is None:
        raise ConfigurationError("--plant-params is the machine whose --mode is drawn")
    if args.html and args.result is None and args.mode is None:
        raise ConfigurationError("--html needs a --result FILE.npz to animate (or a --mode)")
    result = SimulationResult.load(args.result) if args.result else None
    if args.mode is not None:  # a natural mode of the elastic machine, slowed to 1 Hz
        from .machine.parameters import CrusherParameters
        from .reports import modes

        params = modes.machine(CrusherParameters.from_file(args.plant_params)
                               if args.plant_params is not None else None)
        result = modes.mode_result(params, args.mode)
    if args.t_from is not None and result is None:
        raise ConfigurationError("--from needs a --result FILE.npz")
    if result is not None:
        if args.t_from is not None:
            check_t_from(args.t_from, result)
        frames = float(result.t[-1] - result.t[0]) / args.speed * args.fps
        if frames > MAX_FRAMES:
            raise ConfigurationError(
                f"--speed {args.speed:g} and --fps {args.fps:g} would draw {frames:,.0f} frames "
                f"of this {result.t[-1] - result.t[0]:g} s result (at most {MAX_FRAMES:,}): "
                f"raise --speed or lower --fps")
    from .view.viewer import CrusherViewer

    if args.html:  # no server: the page is self-contained
        io.output_folder(args.html.parent if str(args.html.parent) else Path("."))  # checked
        viewer = CrusherViewer(server=False, camera=args.camera)
        path = viewer.export_html(result, args.html, speed=args.speed, fps=args.fps,
                                  ghost=not args.no_ghost, exaggerate=args.exaggerate,
                                  about=args.about, t_from=args.t_from)
        _view_warning(viewer)
        print(f"wrote {path} (open it in a browser; no server needed)")
        return 0
    stop_on_signals()  # SIGTERM and SIGINT end the server too
    with CrusherViewer(host=args.host, camera=args.camera, open=args.open) as viewer:
        print(f"Meshcat: {viewer.url}", flush=True)
        if result is not None:
            viewer.animate(result, speed=args.speed, fps=args.fps, ghost=not args.no_ghost,
                           exaggerate=args.exaggerate, about=args.about, t_from=args.t_from)
            what = "error" if viewer.about == "error" else "motion"
            print(f"looping {args.result} at {args.speed:g}x, {what} x {args.exaggerate:g}; "
                  f"with its side panel: {viewer.server.page_url}", flush=True)
            _view_warning(viewer)
        if args.hold != 0:
            import time

            print("serving; press Ctrl-C to stop" if args.hold < 0 else
                  f"serving for {args.hold:g} s", flush=True)
            time.sleep(args.hold if args.hold > 0 else 1e9)
    return 0


def _view_warning(viewer) -> None:
    if viewer.warning:
        print(f"{PROG}: warning: {viewer.warning}", file=sys.stderr, flush=True)


def _export(args) -> int:
    from .machine.drake import DRAKE_NAME, export_drake
    from .machine.files import MJCF_NAME, URDF_NAME
    from .machine.mjcf import export_mjcf
    from .machine.parameters import CrusherParameters
    from .machine.urdf import export_urdf

    params = (CrusherParameters.from_file(args.plant_params) if args.plant_params is not None
              else None)  # checked before any folder
    if args.format == "fmu":
        return _export_fmu(args, params)
    fmu_only = [f"--{k.replace('_', '-')}" for k in ("controller_params", "controller",
                                                      "scenario", "trajectory", "control_rate",
                                                      "control_delay", "duration", "fmi_version")
                if getattr(args, k) is not None]
    if fmu_only:
        raise ConfigurationError(f"{', '.join(fmu_only)}: only for --format fmu")
    out = args.out
    name, writer = {"mjcf": (MJCF_NAME, export_mjcf), "urdf": (URDF_NAME, export_urdf),
                    "drake": (DRAKE_NAME, export_drake)}[args.format]
    if out.is_dir() or not out.suffix:  # a folder, existing or not: the model goes inside
        out = io.output_folder(out) / name
    written = writer(out, params)
    for path in written:
        print(f"wrote {path}")
    if args.format == "drake":
        from .sim.drake_plant import parse

        try:
            import pydrake  # noqa: F401
        except ImportError:
            print("checking it needs Drake: pip install -e \".[drake]\" (or pip install drake)")
            return 0
        plant = parse(out)  # a refusal is one line
        print(f"checked: Drake's parser loads it ({plant.num_bodies()} bodies, "
              f"{plant.num_positions()} positions, {plant.num_constraints()} ball constraints, "
              f"{plant.num_actuators()} actuators)")
        return 0
    if args.format == "mjcf":
        try:
            import mujoco
        except ImportError:
            print("checking the MJCF needs MuJoCo: pip install -e \".[mujoco]\"")
            return 0
        try:
            m = mujoco.MjModel.from_xml_path(str(out))
        except ValueError as exc:
            raise CrusherError(f"MuJoCo {mujoco.__version__} refuses {out}: "
                               f"{str(exc).splitlines()[0]}") from None
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        gap = float(abs(d.efc_pos[:3 * m.neq]).max()) if m.neq else 0.0
        print(f"checked: MuJoCo {mujoco.__version__} loads it (nq = {m.nq}, nv = {m.nv}, "
              f"{m.nu} motors, {m.neq} loop equalities, loops closed to {gap:.1g} m at home)")
    return 0


def _export_fmu(args, params) -> int:
    import time

    from .machine.model import build, load
    from .machine.parameters import CrusherParameters
    from .sim.fmu_export import DEFAULTS, export_fmus

    believed = (CrusherParameters.from_file(args.controller_params)
                if args.controller_params is not None else None)
    settings = dict(DEFAULTS)
    settings.update({k: getattr(args, k) for k in ("controller", "scenario", "trajectory",
                                                   "control_rate", "control_delay", "duration")
                     if getattr(args, k) is not None})
    crusher = build(params) if params is not None else load(with_visuals=False)
    t0 = time.perf_counter()
    written = export_fmus(args.out, crusher=crusher, model_params=believed,
                          fmi_version=args.fmi_version or 2, **settings)
    for path in written:
        print(f"wrote {path}")
    print(f"exported in {time.perf_counter() - t0:.1f} s")
    try:
        from fmpy.validation import validate_fmu
    except ImportError:
        print("checking them needs FMPy: pip install -e \".[fmu]\" (or pip install fmpy)")
        return 0
    for path in written:
        problems = validate_fmu(str(path))
        if problems:
            raise CrusherError(f"FMPy finds {len(problems)} problem(s) in {path.name}: "
                               f"{problems[0].strip()}")
        print(f"checked: FMPy's validate_fmu finds no problem in {path.name}")
    return 0


def _shipped() -> list[str]:
    from .study import STUDY_DIR

    return sorted(p.stem for p in STUDY_DIR.glob("*.toml"))


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    from . import __version__

    ap = _Parser(prog=PROG, description="The 6-DOF robotic crusher in Pinocchio.")
    ap.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)
    p = sub.add_parser("info", help="degrees of freedom, parameters, home leg lengths and forces")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_info)
    p = sub.add_parser("validate", help="cross-validate Pinocchio against the Lagrange model")
    p.add_argument("--states", type=int, default=2000, help="random states (1 … 100000)")
    p.add_argument("--seed", type=int, default=0, help="an integer >= 0")
    p.add_argument("--no-passive", action="store_true", help="skip the 5 s energy check")
    p.add_argument("--out", type=Path, default=Path("results/validation"))
    p.set_defaults(func=_validate)
    p = sub.add_parser("simulate", help="one closed-loop run: results and figures into --out")
    p.add_argument("--controller-params", type=Path, default=None,
                   help="the parameter file the controller believes (e.g. calibrate's "
                        "calibrated.toml): its geometry, encoder offsets and model")
    p.add_argument("--plant-params", type=Path, default=None,
                   help="the parameter file of the real machine (default: the published "
                        "design); the controller then believes the published design unless "
                        "--controller-params says otherwise")
    p.add_argument("--controller", default=None, metavar="LAW",
                   help="robust (default), ctc, adrc, or a law of your own: its import path "
                        "module:Class or its file path/to/file.py:Class (docs/controllers.md)")
    p.add_argument("--engine", choices=ENGINES, default=None,
                   help="the plant's engine: pinocchio (default, the compiled constrained "
                        "tree), lagrange (the paper's model), mujoco, drake or fmu (their "
                        "extras)")
    p.add_argument("--engine-timestep", type=float, default=None, metavar="S",
                   help="[s] MuJoCo's or Drake's fixed step, or the FMU's communication step "
                        "(default 2e-5, 1e-4 and 1e-4)")
    p.add_argument("--plant-fmu", type=Path, default=None, metavar="FILE",
                   help="engine fmu: a plant FMU of this machine (a vendor's; default: "
                        "crusher-pin's own, exported on first use)")
    p.add_argument("--scenario", choices=("nominal", "uncertain", "disturbed", "crushing"),
                   default=None)
    p.add_argument("--trajectory", default=None,
                   help="operating point: paper (default, 1 Hz) or production (356 rpm; the "
                        "README's production figures are for 50 kN legs: --effort-limit 5e4)")
    p.add_argument("--effort-limit", type=float, default=None, metavar="N",
                   help="[N] the legs' force rating of the simulated machine (default: the "
                        "parameter file's 10 kN; the production machine: 5e4)")
    p.add_argument("--material-scale", type=float, default=None,
                   help="× the calibrated material bed (crushing: 1/71 at paper, 1 at "
                        "production)")
    p.add_argument("--actuator-limits", action="store_true",
                   help="saturate the forces at the actuators' effort limit (10 kN)")
    p.add_argument("--duration", type=float, default=None, help="[s] (default 20)")
    p.add_argument("--dt", type=float, default=None,
                   help="output interval and longest step [s] (default 0.005)")
    p.add_argument("--integrator", default=None, help="imex3 (default), imex2 or rk4")
    p.add_argument("--tolerance", type=float, default=None,
                   help="local error of the mantle's pose per step [m] (default 1e-7, "
                        "range 1e-12 … 1e-4)")
    p.add_argument("--fixed-step", action="store_true", help="imex schemes: every step is dt")
    p.add_argument("--control-rate", type=float, default=None, help="[Hz] zero-order hold")
    p.add_argument("--control-delay", type=int, default=None,
                   help="[samples] forces computed at t_k act from t_k+d (default 0)")
    p.add_argument("--sensing", choices=("ideal", "encoders"), default=None,
                   help="ideal: the exact state (default); encoders: leg lengths only")
    p.add_argument("--encoder-resolution", type=float, default=None, help="[m] (default 1e-6)")
    p.add_argument("--encoder-noise", type=float, default=None,
                   help="[m] standard deviation of the readings' noise (default 0)")
    p.add_argument("--noise-seed", type=int, default=None, help="seed of the encoder noise")
    p.add_argument("--encoder-side", choices=("leg", "drive"), default=None,
                   help="an elastic machine's encoders: across the leg spring (leg, default) "
                        "or on the drive before it (drive)")
    p.add_argument("--deflection-compensation", action="store_true",
                   help="correct the readings by the predicted deflection of the springs "
                        "outside the encoders (an elastic machine, on encoders)")
    p.add_argument("--drive", default=None,
                   help="the legs' drives: ideal, lag (with --actuator-bandwidth), hydraulic or "
                        "electromechanical (a real drive and its force loop, docs/drives.md; "
                        "its parameters under [drive] in --config)")
    p.add_argument("--observer-bandwidth", type=float, default=None,
                   help="[rad/s] the ESO giving ctc/robust their rates on encoders (1000)")
    p.add_argument("--actuator-bandwidth", type=float, default=None,
                   help="[Hz] first-order force loop of each leg (default: ideal)")
    p.add_argument("--observer-harmonics", type=int, nargs="+", default=None, metavar="K",
                   help="multiples of the gyration frequency in the observer's disturbance "
                        "model (e.g. 1; default: the constant model)")
    p.add_argument("--soft-start", type=float, default=None,
                   help="[s] the reference's blend from the start pose into the gyration "
                        "(default: 0.5 at production, 0 at paper)")
    p.add_argument("--bed-feedforward", type=float, default=None,
                   help="x the controller's own bed model, fed forward (default: none)")
    p.add_argument("--tramp", action="append", default=None, metavar="T,SIZE,ANGLE",
                   help="a steel block entering the chamber at T [s], SIZE [m], ANGLE [rad] "
                        "(repeatable; docs/faults.md)")
    p.add_argument("--fault", action="append", default=None, metavar="KIND,LEG,T[,VALUE]",
                   help="a fault injected (repeatable): encoder_freeze|dropout|step|drift, "
                        "force_loss|stuck|limited, sensor_fail on leg 1..6 at T [s]; "
                        "feed_surge,T,FACTOR (docs/faults.md)")
    p.add_argument("--supervisor", action=argparse.BooleanOptionalAction, default=None,
                   help="the supervisor beside the controller (default: on with faults or "
                        "tramp)")
    p.add_argument("--bed-profile", default=None, metavar="T:F,T:F,...|walk:SEED",
                   help="the plant's bed times a factor over time: piecewise linear through "
                        "the points, or a seeded random walk within ±30 %% (docs/crushing.md)")
    p.add_argument("--bed-estimator", default=None, choices=("rls", "repetitive", "none"),
                   help="the controller learns the bed online: rls, its factor by recursive "
                        "least squares; repetitive, the gyration's harmonics of what its bed "
                        "model misses (docs/crushing.md)")
    p.add_argument("--bed-wear", type=float, default=None, metavar="DEPTH",
                   help="[m] the plant's concave worn that deep by the run's end, linearly "
                        "(up to 0.01; docs/crushing.md)")
    p.add_argument("--css-setpoint", default=None, metavar="CSS|T:CSS,...",
                   help="[m] hold the closed-side setting there (an outer loop on the "
                        "gyration's height), or follow T:CSS points, piecewise linear")
    p.add_argument("--config", type=Path, default=None, help="TOML file of settings")
    p.add_argument("--out", type=Path, default=Path("results/simulate"))
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_simulate)
    p = sub.add_parser("calibrate", help="identify a machine's hinge points and encoder "
                                         "offsets from a campaign of measured poses")
    p.add_argument("--reference-points", type=Path, default=None, metavar="CSV",
                   help="points known in the base frame and measured by the instrument "
                        "(x_base_m,y_base_m,z_base_m,x_instrument_m,y_instrument_m,"
                        "z_instrument_m): the instrument's frame registered onto the base "
                        "frame before the fit")
    p.add_argument("--holdout", type=float, default=None, metavar="FRACTION",
                   help="set this share of the campaign's poses aside (every k-th) and report "
                        "the calibration on them as ISO 9283 pose accuracy and repeatability")
    p.add_argument("--tolerance", type=float, default=None, metavar="M",
                   help="[m] the drawing's tolerance (σ) as a prior toward it: the directions "
                        "the campaign does not see stay at the drawing (default: no prior)")
    p.add_argument("--hinge-error", type=float, default=None,
                   help="[m] σ of every hinge coordinate's error of the simulated machine "
                        "(default 5e-4)")
    p.add_argument("--encoder-offset", type=float, default=None,
                   help="[m] σ of each encoder's zero offset of the simulated machine "
                        "(default 5e-4)")
    p.add_argument("--machine-seed", type=int, default=7, help="which simulated machine")
    p.add_argument("--poses", type=int, default=60, help="poses of the campaign (>= 7)")
    p.add_argument("--design", default="greedy", choices=("greedy", "random"),
                   help="how the poses are chosen (docs/calibration.md)")
    p.add_argument("--pose-noise", type=float, nargs=2, default=None,
                   metavar=("M", "RAD"), help="the instrument's σ per position coordinate and "
                   "per angle (default 10 µm, 20 µrad: a laser tracker)")
    p.add_argument("--encoder-resolution", type=float, default=None, help="[m] (default 1 µm)")
    p.add_argument("--measurements", type=Path, default=None,
                   help="a real campaign: CSV with the header "
                        "x_m,y_m,z_m,alpha_rad,beta_rad,gamma_rad,l1_m,...,l6_m")
    p.add_argument("--params", type=Path, default=None,
                   help="the nominal parameter file (default: the published design)")
    p.add_argument("--out", type=Path, default=Path("results/calibration"))
    p.set_defaults(func=_calibrate)
    p = sub.add_parser("modes", help="the elastic machine's natural frequencies and damping "
                                     "at home and along the gyration (drives held)")
    p.add_argument("--plant-params", type=Path, default=None,
                   help="the machine's parameter file with its [elasticity] (default: the "
                        "published design with the reference compliance, docs/elasticity.md)")
    p.add_argument("--scenario", choices=("nominal", "crushing"), default="nominal",
                   help="crushing: with the bed's force, stiffness and damping")
    p.add_argument("--trajectory", default=None, help="operating point: paper or production")
    p.add_argument("--held", choices=("drives", "mantle", "none"), default="drives",
                   help="what is held: the drives at their length (default), the mantle, or "
                        "nothing (the drives' forces constant)")
    p.add_argument("--closed-loop", action="store_true",
                   help="also the sampled ADRC loop linearised on the machine: its poles, "
                        "spectral radius, Ms and phase margin")
    p.add_argument("--control-rate", type=float, default=2000.0, help="[Hz] (default 2000)")
    p.add_argument("--control-delay", type=int, default=1, help="[samples] (default 1)")
    p.add_argument("--encoder-side", choices=("leg", "drive"), default="leg")
    p.add_argument("--omega-c", default=None, metavar="HZ|auto",
                   help="ADRC's bandwidth ω_c/2π [Hz] (default 40; the observer's 4×), or "
                        "auto: the highest that keeps PM >= 40°, Ms <= 1.6 on this machine "
                        "(docs/elasticity.md, A bandwidth from the modes)")
    p.add_argument("--out", type=Path, default=Path("results/modes"))
    p.set_defaults(func=_modes)
    p = sub.add_parser("sizing", help="what each actuator must deliver for perfect tracking "
                                      "under the material bed (no controller)")
    p.add_argument("--trajectory", default="production",
                   help="operating point: production (default, 356 rpm) or paper (1 Hz)")
    p.add_argument("--material-scale", type=float, default=None,
                   help="× the calibrated bed (default: 1 at production, 1/71 at paper)")
    p.add_argument("--params", type=Path, default=None,
                   help="a parameter file (crusher.toml's form): size another machine")
    p.add_argument("--rating-force", type=float, default=None,
                   help="[N] the actuators' force rating (default: the parameter file's)")
    p.add_argument("--rating-speed", type=float, default=None,
                   help="[m/s] the actuators' speed rating (default: the parameter file's)")
    p.add_argument("--drive", choices=("hydraulic", "electromechanical"), default=None,
                   help="also what a real drive of the machine's preset needs and draws "
                        "(docs/drives.md)")
    p.add_argument("--out", type=Path, default=Path("results/sizing"))
    p.set_defaults(func=_sizing)
    p = sub.add_parser("reproduce", help="the paper's figures and tables (about 10 s on two cores)")
    p.add_argument("--duration", type=float, default=20.0)
    p.add_argument("--dt", type=float, default=None, help="output interval [s] (default 0.005)")
    p.add_argument("--workers", type=int, default=None,
                   help="local Dask worker processes (default: one per core)")
    p.add_argument("--scheduler", default=None, help="a Dask scheduler address instead")
    p.add_argument("--out", type=Path, default=Path("results/reproduction"))
    p.add_argument("--quiet", action="store_true", help="no progress")
    p.set_defaults(func=_reproduce)
    p = sub.add_parser("study", help="many runs on Dask: a grid, Monte Carlo, Sobol' or list "
                                     "study from a spec file")
    p.add_argument("spec", help="a study spec (.toml) or a shipped study's name: "
                                + ", ".join(_shipped()))
    p.add_argument("--out", type=Path, required=True, help="folder of the study's results "
                                                          "(runs already there are reused)")
    p.add_argument("--workers", type=int, default=None,
                   help="local Dask worker processes (default: one per core)")
    p.add_argument("--scheduler", default=None,
                   help="address of a running Dask scheduler, e.g. tcp://10.0.0.1:8786")
    p.add_argument("--worker-timeout", type=float, default=None, metavar="SECONDS",
                   help="end the study when the cluster has had no worker this long (60)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_study)
    p = sub.add_parser("export", help="write the model for another engine: MJCF (MuJoCo), "
                                      "URDF, Drake's URDF, or FMUs (the machine and its "
                                      "controller, FMI 2.0 co-simulation)")
    p.add_argument("--format", choices=("mjcf", "urdf", "drake", "fmu"), default="mjcf")
    p.add_argument("--out", type=Path, required=True,
                   help="the model file (.xml / .urdf), or a folder to write "
                        "robotic_crusher.xml / .urdf into (the meshes go into meshes/ beside "
                        "it); fmu: the folder for crusher_plant.fmu and crusher_controller.fmu")
    p.add_argument("--plant-params", type=Path, default=None,
                   help="the machine's parameter file (default: the published design); with "
                        "an [elasticity] table, the elastic machine's spring freedoms")
    p.add_argument("--controller-params", type=Path, default=None,
                   help="fmu: the parameter file the controller believes (default: the "
                        "plant's)")
    p.add_argument("--controller", choices=("ctc", "robust", "adrc"), default=None,
                   help="fmu: the controller's law (default adrc)")
    p.add_argument("--scenario", choices=("nominal", "uncertain", "disturbed", "crushing"),
                   default=None, help="fmu: the run whose controller is exported (default "
                                      "disturbed)")
    p.add_argument("--trajectory", default=None, help="fmu: operating point, paper (default) "
                                                      "or production")
    p.add_argument("--control-rate", type=float, default=None,
                   help="fmu: [Hz] the controller's sample rate (default 2000)")
    p.add_argument("--control-delay", type=int, default=None,
                   help="fmu: [samples] its delay line (default 1)")
    p.add_argument("--duration", type=float, default=None,
                   help="fmu: [s] the default experiment's length (default 3)")
    p.add_argument("--fmi-version", type=int, choices=(2, 3), default=None,
                   help="fmu: FMI 2.0 (default, what most tools import) or 3.0")
    p.set_defaults(func=_export)
    p = sub.add_parser("view", help="show the crusher (and a result) in Meshcat")
    p.add_argument("--result", type=Path, default=None, help="a .npz written by simulate")
    p.add_argument("--mode", type=int, default=None, metavar="N",
                   help="animate natural mode N (1: the lowest) of the elastic machine, "
                        "drives held, slowed to 1 Hz, its frequency on the panel")
    p.add_argument("--plant-params", type=Path, default=None,
                   help="the machine of --mode (default: the reference compliance)")
    p.add_argument("--html", type=Path, default=None, help="export a self-contained HTML file")
    p.add_argument("--open", action="store_true", help="open the page in a browser")
    p.add_argument("--speed", type=float, default=1.0, help="× real time (0.01 … 100)")
    p.add_argument("--fps", type=float, default=30.0, help="frames per second (1 … 240)")
    p.add_argument("--exaggerate", type=float, default=1.0,
                   help="magnify by N (1 … 1e4, default 1): the tracking error or the motion")
    p.add_argument("--about", default="auto",
                   help="error: draw X_d + N·(X − X_d), the gyration true to scale; centre: "
                        "centre + N·(X − centre); auto (default): error when every position "
                        "error after the start-up is below 1 mm and N > 1, else centre")
    p.add_argument("--from", dest="t_from", type=float, default=None, metavar="SECONDS",
                   help="draw the run from this time on (default: in error mode after the "
                        "start-up, t >= 1 s, so the steady error shows; about the centre the "
                        "whole run)")
    p.add_argument("--camera", default="iso", help="iso (default), side or top")
    p.add_argument("--no-ghost", action="store_true", help="hide the desired pose")
    p.add_argument("--host", default="127.0.0.1",
                   help="address the live server listens on (default 127.0.0.1)")
    p.add_argument("--hold", type=float, default=-1.0,
                   help="keep serving for this many seconds, up to 86400 (-1: until Ctrl-C)")
    p.set_defaults(func=_view)
    return ap


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    try:
        args = build_parser().parse_args(argv)
        with io.removing_empty_folders():  # a command that fails leaves no empty folder
            code = args.func(args)
        sys.stdout.flush()  # a reader that left shows here, not in the interpreter's last flush
        return code
    except BrokenPipeError:  # `crusher-pin info | head -1`: the reader left; go quietly
        import os

        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # so the interpreter's last flush does not fail
        return 0
    except _UsageError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except StudyInterrupted as exc:  # Ctrl-C in a study: what is stored stays
        print(f"{PROG}: {exc}", file=sys.stderr)
        return 130
    except (CrusherError, OSError) as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except SystemExit as exc:  # a signal turned into an exit (see meshcat_backend)
        if isinstance(exc.code, int) and exc.code > 128:
            return exc.code
        raise


if __name__ == "__main__":
    sys.exit(main())
