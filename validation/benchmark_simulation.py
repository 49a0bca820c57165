"""Benchmark the default closed loop: one 20 s run priced in raw pin.constraintDynamics calls."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pinocchio as pin

import crusher_pin as cp
from crusher_pin import io

RESULTS = Path(__file__).with_name("results")
TARGET, AIM = 150_000, 75_000  # raw calls per 20 s run: ~10× and ~20× faster than real time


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


def main(argv: list[str] | None = None) -> int:
    """Time one run (default: robust, disturbed, 20 s, the default engine) and report."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--controller", default="robust")
    ap.add_argument("--scenario", default="disturbed")
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--python-seconds", type=float, default=2.0,
                    help="[s] simulated by the pure-Python path for comparison (0: skip)")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    c = cp.load(with_visuals=False)
    raw_before = raw_call_cost(c)
    r = cp.simulate(args.controller, args.scenario, args.duration, crusher=c)
    raw_after = raw_call_cost(c)
    raw = 0.5 * (raw_before + raw_after)
    wall, evals, steps = r.meta["wall_time"], r.meta["plant_evaluations"], r.meta["steps"]
    ratio = wall / raw
    py = None
    if args.python_seconds > 0:
        p = cp.simulate(args.controller, args.scenario, args.python_seconds, crusher=c,
                        backend="numpy")
        py = p.meta["wall_time"] / args.python_seconds * args.duration / raw
    lines = [
        "# Simulation benchmark", "",
        f"Written by `python validation/benchmark_simulation.py`: {args.controller}/"
        f"{args.scenario}, {args.duration:g} s with the defaults ({r.meta['integrator']}, "
        f"dt = {r.meta['dt']:g} s, tolerance {1e-6:g}), one process on this machine.", "",
        f"- raw `pin.constraintDynamics`: {raw * 1e6:.1f} µs per call, measured before "
        f"({raw_before * 1e6:.1f}) and after ({raw_after * 1e6:.1f}) the run",
        f"- wall time {wall:.2f} s: **{ratio:,.0f} raw calls** (target <= {TARGET:,}, aim "
        f"<= {AIM:,}): {'target met' if ratio <= TARGET else 'target NOT met'}"
        f"{', aim met' if ratio <= AIM else ', aim not met'}",
        f"- {args.duration / wall:.1f}× faster than real time here",
        f"- {steps} steps ({r.meta['rejected_steps']} rejected; from {r.meta['h_min'] * 1e6:.3g} µs "
        f"in the start-up transient to {r.meta['h_max'] * 1e3:.3g} ms, "
        f"{args.duration / steps * 1e3:.3g} ms on average), {evals} plant evaluations "
        f"({evals / steps:.2f} per step): Pinocchio itself is {evals * raw / wall:.0%} of the "
        f"wall time; {ratio / steps:.1f} raw calls per step in all",
        f"- Newton: {r.meta['newton_iterations'] / max(1, r.meta['implicit_solves']):.2f} "
        f"iterations per implicit stage",
        f"- loop drift per step <= {r.max_loop_drift:.2e} m",
    ]
    if py is not None:
        lines.append(f"- the pure-Python path (`backend=\"numpy\"`, same numbers) would cost "
                     f"{py:,.0f} raw calls for the same run ({py / ratio:.1f}× the compiled one; "
                     f"timed over {args.python_seconds:g} s)")
    text = "\n".join(lines) + "\n"
    print(text)
    io.write_text(args.out / "benchmark_simulation.md", text)
    io.write_json(args.out / "benchmark_simulation.json", {
        "controller": args.controller, "scenario": args.scenario, "duration": args.duration,
        "wall_time": wall, "raw_us": raw * 1e6, "raw_calls": ratio, "target": TARGET, "aim": AIM,
        "target_met": ratio <= TARGET, "aim_met": ratio <= AIM,
        "real_time_factor": args.duration / wall, "steps": steps,
        "h_min": r.meta["h_min"], "h_max": r.meta["h_max"], "mean_step": args.duration / steps,
        "rejected_steps": r.meta["rejected_steps"], "plant_evaluations": evals,
        "newton_iterations_per_stage": r.meta["newton_iterations"] / max(1, r.meta["implicit_solves"]),
        "max_loop_drift": r.max_loop_drift, "python_path_raw_calls": py})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
