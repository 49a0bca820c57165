"""Benchmark the default closed loop: 20 s runs priced in raw pin.constraintDynamics calls, and
the digital controller's compiled step timed per sample (issue 33)."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import crusher_pin as cp
from crusher_pin import io
from crusher_pin.control.trajectory import preset
from crusher_pin.reports import host
from crusher_pin.sim.config import DEFAULT_TOLERANCE

RESULTS = Path(__file__).with_name("results")


def raw_call_cost(c: cp.Crusher, n: int = 2000) -> float:
    """Median time of one pin.constraintDynamics call on the crusher [s]."""
    import time

    dyn = c.dynamics
    X = c.params.home_pose + np.array([0.01, -0.01, 0.005, 0.02, -0.01, 0.01])
    q, v = c.configuration(X), c.velocity(X, np.full(6, 0.05))
    tau = dyn.actuation(np.full(6, 392.0))
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(n):
            pin.constraintDynamics(c.model, c.data, q, v, tau, dyn.cms, dyn.cds, dyn.prox)
        times.append((time.perf_counter() - t0) / n)
    return float(np.median(times))


ENCODERS = {"control_rate": 2000.0, "sensing": "encoders", "encoder_resolution": 1e-6,
            "control_delay": 1}
CASES = [  # (name, controller, scenario, settings): the figures, one process
    ("robust/disturbed", "robust", "disturbed", {}),
    ("ctc/disturbed", "ctc", "disturbed", {}),
    ("robust/crushing", "robust", "crushing", {}),
    ("robust/disturbed at 2 kHz", "robust", "disturbed", {"control_rate": 2000.0}),
    ("robust/disturbed at 10 kHz", "robust", "disturbed", {"control_rate": 10000.0}),
    ("adrc/disturbed at 2 kHz on encoders", "adrc", "disturbed", ENCODERS),
    ("adrc/disturbed at 10 kHz on encoders", "adrc", "disturbed",
     {**ENCODERS, "control_rate": 10000.0}),
]
#: (case, bound, what the bound is relative to: None for raw calls, else a case's cost)
TARGETS = [("robust/disturbed", 50_000, None), ("ctc/disturbed", 50_000, None),
           ("robust/crushing", 1.5, "robust/disturbed"),
           ("robust/disturbed at 2 kHz", 1.5, "robust/disturbed"),
           ("robust/disturbed at 10 kHz", 3.0, "robust/disturbed"),
           ("adrc/disturbed at 2 kHz on encoders", 1.5, "robust/disturbed"),
           ("adrc/disturbed at 10 kHz on encoders", 3.0, "robust/disturbed")]
STEP_MEDIAN, STEP_P999, KINEMATICS_ITERATIONS = 20e-6, 100e-6, 4  # issue 33's per-sample targets
USABLE = 0.75  # of a sample period a real-time loop can give the controller


BED_CALL = 15e-6  # [s] issue 33's target for one call of the compiled bed
CRUSHING_WHOLE = 1.5  # issue 42: the whole simulate() call, warm and first, ÷ disturbed's

FIRST_CALL = """import json, time, crusher_pin as cp
c = cp.load(with_visuals=False)
t0 = time.perf_counter()
cp.simulate("robust", {scenario!r}, {duration!r}, crusher=c)
print(json.dumps(time.perf_counter() - t0))"""


def first_calls(duration: float, rounds: int = 3) -> dict:
    """The whole simulate() call [s] of robust/disturbed and robust/crushing as the first run
    of a fresh process (the machine loaded before the clock: what a user's first run costs
    beyond the import), the median of ``rounds`` processes each, interleaved."""
    times: dict = {"disturbed": [], "crushing": []}
    for _ in range(rounds):
        for scenario in times:
            out = subprocess.run([sys.executable, "-c", FIRST_CALL.format(
                scenario=scenario, duration=duration)], capture_output=True, text=True,
                check=True)
            times[scenario].append(json.loads(out.stdout.strip().splitlines()[-1]))
    return {k: float(np.median(v)) for k, v in times.items()}


def bed_timing(c: cp.Crusher, n: int = 4000) -> dict:
    """One call of the compiled material bed (``_compiled.bed_load``) at 64 poses and rates
    of the production gyration: median [s] of five rounds of ``n`` calls, and per element."""
    import time

    from crusher_pin import _compiled
    from crusher_pin.loads import MaterialLoad

    p = c.params
    traj = cp.PrecessionTrajectory(*preset("production"), params=p)
    bed = MaterialLoad.for_trajectory(p.chamber, p.bed, traj)
    X, Xd, _ = traj(np.linspace(0.0, traj.period, 64, endpoint=False))
    Q = np.empty(6)
    rounds = []
    for _ in range(5):
        t0 = time.perf_counter()
        for k in range(n):
            _compiled.bed_load(bed.packed, X[k % 64], Xd[k % 64], Q, None)
        rounds.append((time.perf_counter() - t0) / n)
    call = float(np.median(rounds))
    elements = int(bed.packed[0])
    return {"call_s": call, "elements": elements, "per_element_s": call / elements,
            "target_s": BED_CALL, "met": call <= BED_CALL}


def chain_timing(c: cp.Crusher, duration: float) -> dict:
    """The compiled controller step timed per sample (perf_counter_ns around each call, the
    Python call included) over ``duration`` of samples at 2 kHz, on the readings of the
    production run (ADRC, the harmonic observer, the bed model, 1 µm encoders, one sample of
    delay) and of the disturbed run: median, p99.9 and max [s] and the forward kinematics'
    most Newton iterations; the Python chain on the same readings for comparison."""
    import time

    from crusher_pin.sim.simulation import (
        make_digital_controller,
        reference_and_controller,
        resolve_config,
    )

    strong = cp.build(c.params.replace(effort_limit=5e4))
    cases = {
        "production": (strong, dict(scenario="crushing", trajectory="production",
                                    observer_harmonics=[1], bed_feedforward=1.0,
                                    actuator_limits=True)),
        "disturbed": (c, dict(scenario="disturbed"))}
    out = {}
    for name, (plant, extra) in cases.items():
        run = cp.simulate("adrc", duration=min(duration, 3.0), dt=5e-4, crusher=plant,
                          **ENCODERS, **extra)
        cfg = resolve_config(controller="adrc", duration=duration, dt=5e-4, **ENCODERS,
                             **extra)
        # the recorded readings, repeated to fill the duration (the samples between are the
        # controller's own: it runs on what it is given)
        n = int(round(duration * cfg.control_rate))
        readings = run.l_measured[1:]
        times = {}
        for what in ("step", "auto", "python"):
            # "step": the compiled controller step alone (readings in, command out, through
            # its Python call); "auto" and "python": the digital controller's whole sample
            # (the simulated encoders' quantisation and the actuator's bookkeeping included)
            # on the compiled step and on the Python chain
            traj, ctrl = reference_and_controller(cfg, plant)
            dc = make_digital_controller(cfg, plant, traj, ctrl)
            dc.backend = "python" if what == "python" else "auto"
            dc.reset(plant.params.home_pose, np.zeros(6), hold=cfg.soft_start > 0)
            count = n if what == "step" else min(n, 4000)
            dt_ns = np.empty(count)
            step = dc.compiled.step if what == "step" else None
            for k in range(count):
                r = readings[k % len(readings)]
                t = k / cfg.control_rate
                if step is not None:
                    t0 = time.perf_counter_ns()
                    step(t, r)
                    dt_ns[k] = time.perf_counter_ns() - t0
                else:
                    t0 = time.perf_counter_ns()
                    dc.sample(t, None, None, r)
                    dt_ns[k] = time.perf_counter_ns() - t0
            times[what] = dt_ns * 1e-9
            if what == "step":
                iterations = dc.compiled.max_iterations
        a = times["step"]
        out[name] = {"samples": len(a), "median_s": float(np.median(a)),
                     "p999_s": float(np.quantile(a, 0.999)), "max_s": float(a.max()),
                     "kinematics_iterations_max": int(iterations),
                     "sample_median_s": float(np.median(times["auto"])),
                     "python_median_s": float(np.median(times["python"])),
                     "python_samples": len(times["python"])}
    return out
AIM = 30_000  # raw calls, robust/disturbed


def _sampling(meta: dict) -> str:
    """Who ran a sampled run's samples and with what code, from its metadata."""
    code = {"compiled": "the compiled controller step", "engine": "the engine's own law",
            "python": "the Python chain"}[meta["chain"]]
    if meta["sampled_by"] == "engine":
        return (f"the compiled engine ran the samples ({code}) inside its calls, Python only "
                f"at the {meta['dt'] * 1e3:g} ms output steps")
    return f"the Python loop ran each sample ({code})"


def main(argv: list[str] | None = None) -> int:
    """Time the cases (default 20 s, the default engine) in one process and report."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--python-seconds", type=float, default=2.0,
                    help="[s] simulated by the pure-Python path for comparison (0: skip)")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    c = cp.load(with_visuals=False)
    raw_before = raw_call_cost(c)
    runs, whole = {}, {}
    for name, controller, scenario, settings in CASES:
        t0 = time.perf_counter()
        r = cp.simulate(controller, scenario, args.duration, crusher=c, **settings)
        whole[name] = time.perf_counter() - t0  # the whole call: set-up and records too
        runs[name] = r
    raw_after = raw_call_cost(c)
    chain = chain_timing(c, args.duration)
    bed = bed_timing(c)
    first = first_calls(args.duration)
    where = host.describe()
    crushing = {"warm_whole": whole["robust/crushing"] / whole["robust/disturbed"],
                "first_whole": first["crushing"] / first["disturbed"],
                "first_call_s": first, "bound": CRUSHING_WHOLE}
    crushing["met"] = max(crushing["warm_whole"], crushing["first_whole"]) <= CRUSHING_WHOLE
    raw = 0.5 * (raw_before + raw_after)
    cost = {k: r.meta["wall_time"] / raw for k, r in runs.items()}
    py = None
    if args.python_seconds > 0:
        p = cp.simulate("robust", "disturbed", args.python_seconds, crusher=c, backend="numpy")
        py = p.meta["wall_time"] / args.python_seconds * args.duration / raw
    checks = []
    for name, bound, rel in TARGETS:
        value = cost[name] if rel is None else cost[name] / cost[rel]
        checks.append({"case": name, "value": value, "bound": bound, "relative_to": rel,
                       "met": value <= bound})
    r = runs["robust/disturbed"]
    wall, evals, steps = r.meta["wall_time"], r.meta["plant_evaluations"], r.meta["steps"]
    lines = [
        "# Simulation benchmark", "",
        f"Written by `python validation/benchmark_simulation.py`: {args.duration:g} s runs with "
        f"the defaults ({r.meta['integrator']}, dt = {r.meta['dt']:g} s, tolerance "
        f"{DEFAULT_TOLERANCE:g}), one after the other in one process "
        f"{host.sentence(where)}, priced in "
        f"raw `pin.constraintDynamics` calls measured in the same process: "
        f"{raw * 1e6:.1f} µs a call (before {raw_before * 1e6:.1f}, after "
        f"{raw_after * 1e6:.1f}).", "",
        "| run | wall [s] | raw-call equivalents | × real time | plant evaluations | "
        "steps |", "|---|---|---|---|---|---|"]
    for name, run in runs.items():
        m = run.meta
        nsteps = m["steps"] if m.get("held_steps") is None else m["held_steps"]
        lines.append(f"| {name} | {m['wall_time']:.2f} | {cost[name]:,.0f} | "
                     f"{args.duration / m['wall_time']:.1f} | {m['plant_evaluations']:,} | "
                     f"{nsteps:,}{' held' if m.get('held_steps') is not None else ''} |")
    lines += ["", "Targets (issues 18 and 33):", ""]
    for ch in checks:
        what = (f"{ch['value']:,.0f} raw calls (target <= {ch['bound']:,})" if ch["relative_to"]
                is None else f"{ch['value']:.2f}× {ch['relative_to']} (target <= "
                             f"{ch['bound']:g}×)")
        lines.append(f"- {ch['case']}: {what}: " + ("met" if ch["met"] else
                     f"NOT met ({ch['value'] / ch['bound']:.2f}× the target)"))
    lines += [
        f"- robust/crushing, the whole `simulate` call (set-up and the closed-side record "
        f"included) ÷ robust/disturbed's: {crushing['warm_whole']:.2f}× warm, "
        f"{crushing['first_whole']:.2f}× as the first run of a fresh process "
        f"({first['crushing']:.2f} s against {first['disturbed']:.2f} s; target <= "
        f"{CRUSHING_WHOLE:g}× both): " + ("met" if crushing["met"] else "NOT met"),
        f"- aim for robust/disturbed: <= {AIM:,} raw calls: "
        f"{'met' if cost['robust/disturbed'] <= AIM else 'not met'}", "",
        f"robust/disturbed in detail: {steps} steps ({r.meta['rejected_steps']} rejected; from "
        f"{r.meta['h_min'] * 1e6:.3g} µs in the start-up transient to "
        f"{r.meta['h_max'] * 1e3:.3g} ms, {args.duration / steps * 1e3:.3g} ms on average), "
        f"{evals} plant evaluations ({evals / steps:.2f} per step): Pinocchio's own calls are "
        f"{evals * raw / wall:.0%} of the wall time, {cost['robust/disturbed'] / evals:.2f} "
        f"raw calls per evaluation in all; Newton "
        f"{r.meta['newton_iterations'] / max(1, r.meta['implicit_solves']):.2f} iterations per "
        f"implicit stage; loop drift per step <= {r.max_loop_drift:.2e} m.", ""]
    for name in ("robust/disturbed at 2 kHz", "robust/disturbed at 10 kHz"):
        m = runs[name].meta
        samples = m["control_samples"]
        lines.append(f"{name}: {m['plant_evaluations'] / samples:.2f} plant evaluations a sample "
                     f"(held-force steps up to {m['held_h_max'] * 1e3:.3g} ms); "
                     f"{m['wall_time'] / samples * 1e6:.0f} µs a sample in all, of which the "
                     f"plant's calls are {m['plant_evaluations'] * raw / m['wall_time']:.0%}; "
                     f"{_sampling(m)}.")
    for name in ("adrc/disturbed at 2 kHz on encoders", "adrc/disturbed at 10 kHz on encoders"):
        m = runs[name].meta
        lines.append(f"{name}: {m['wall_time'] / m['control_samples'] * 1e6:.1f} µs a sample "
                     f"in all; {_sampling(m)}.")
    lines += ["", "The digital controller's compiled step per sample at 2 kHz (ADRC, 1 µm "
              "encoders, one sample of delay): the leg readings in, the command out (forward "
              "kinematics, observer, law, bed model, delay line), `perf_counter_ns` around each "
              "call of `CompiledStep.step`, its Python call included; budget "
              f"{USABLE:.0%} of the period, {USABLE / 2000.0 * 1e6:.0f} µs. For comparison, "
              "the digital controller's whole sample through Python (`DigitalController.sample`,"
              " which also runs the simulated encoders' quantisation and the actuator's "
              "bookkeeping), on the compiled step and on the Python chain (the reference):", "",
              "| readings | samples | median [µs] | p99.9 [µs] | max [µs] | Newton iterations "
              "(max) | whole sample, compiled step, median [µs] | whole sample, the Python "
              "chain, median [µs] |", "|---|---|---|---|---|---|---|---|"]
    for name, ch in chain.items():
        lines.append(f"| {name} | {ch['samples']:,} | {ch['median_s'] * 1e6:.1f} | "
                     f"{ch['p999_s'] * 1e6:.1f} | {ch['max_s'] * 1e6:.1f} | "
                     f"{ch['kinematics_iterations_max']} | {ch['sample_median_s'] * 1e6:.1f} | "
                     f"{ch['python_median_s'] * 1e6:.0f} |")
    step_checks = []
    for name, ch in chain.items():
        for what, value, bound in (("median", ch["median_s"], STEP_MEDIAN),
                                   ("p99.9", ch["p999_s"], STEP_P999),
                                   ("Newton iterations", ch["kinematics_iterations_max"],
                                    KINEMATICS_ITERATIONS)):
            step_checks.append({"case": f"compiled step, {name}, {what}", "value": value,
                                "bound": bound, "met": value <= bound})
    lines += [""] + [f"- {ch['case']}: " + (f"{ch['value']:g}" if "Newton" in ch["case"] else
                                             f"{ch['value'] * 1e6:.1f} µs")
                     + " (target <= " + (f"{ch['bound']:g}" if "Newton" in ch["case"] else
                                          f"{ch['bound'] * 1e6:g} µs") + "): "
                     + ("met" if ch["met"] else f"NOT met ({ch['value'] / ch['bound']:.1f}×)")
                     for ch in step_checks]
    lines += ["", f"- the compiled material bed: {bed['call_s'] * 1e6:.1f} µs a call (target <= "
              f"{BED_CALL * 1e6:g} µs): " + ("met" if bed["met"] else
                                             f"NOT met ({bed['call_s'] / BED_CALL:.1f}×)")
              + f"; {bed['elements']} surface elements, {bed['per_element_s'] * 1e9:.0f} ns "
              f"each (the ray to the concave, the pressure's smooth weights, the force and "
              f"moment sums)"]
    if py is not None:
        lines += ["", f"The pure-Python path (`backend=\"numpy\"`, same numbers) would cost "
                      f"{py:,.0f} raw calls for the robust/disturbed run "
                      f"({py / cost['robust/disturbed']:.1f}× the compiled one; timed over "
                      f"{args.python_seconds:g} s)."]
    text = "\n".join(lines) + "\n"
    print(text)
    io.write_text(args.out / "benchmark_simulation.md", text)
    io.write_json(args.out / "benchmark_simulation.json", {
        "controller": "robust", "scenario": "disturbed", "duration": args.duration,
        "wall_time": wall, "raw_us": raw * 1e6, "raw_calls": cost["robust/disturbed"],
        "target": 50_000, "aim": AIM, "target_met": checks[0]["met"],
        "aim_met": cost["robust/disturbed"] <= AIM,
        "real_time_factor": args.duration / wall, "steps": steps,
        "h_min": r.meta["h_min"], "h_max": r.meta["h_max"], "mean_step": args.duration / steps,
        "rejected_steps": r.meta["rejected_steps"], "plant_evaluations": evals,
        "newton_iterations_per_stage": r.meta["newton_iterations"] / max(1, r.meta["implicit_solves"]),
        "max_loop_drift": r.max_loop_drift, "python_path_raw_calls": py,
        "cases": {k: {"wall_time": v.meta["wall_time"], "raw_calls": cost[k],
                      "plant_evaluations": v.meta["plant_evaluations"]} for k, v in runs.items()},
        "targets": checks, "chain_step": chain, "chain_targets": step_checks, "bed": bed,
        "crushing_whole_call": crushing, "host": where})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
