"""Benchmark one closed-loop run: wall time and cost per plant evaluation vs a raw call."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import crusher_pin as cp
from crusher_pin import io
from crusher_pin.simulation import make_controller

RESULTS = Path(__file__).with_name("results")


def raw_call_cost(c: cp.Crusher, n: int = 2000) -> float:
    """Median time of one pin.constraintDynamics call on the crusher [s]."""
    dyn = c.dynamics
    X = c.params.home_pose + np.array([0.01, -0.01, 0.005, 0.02, -0.01, 0.01])
    q, v = c._configuration(X), c._velocity(X, np.full(6, 0.05))
    tau = dyn.actuation(np.full(6, 392.0))
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(n):
            pin.constraintDynamics(c.model, c.data, q, v, tau, dyn.cms, dyn.cds, dyn.prox)
        times.append((time.perf_counter() - t0) / n)
    return float(np.median(times))


def main(argv: list[str] | None = None) -> int:
    """Time one run (default: robust, disturbed, 20 s at 1 ms) and report the ratios."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--controller", default="robust")
    ap.add_argument("--scenario", default="disturbed")
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--dt", type=float, default=1e-3)
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    c = cp.load(with_visuals=False)
    raw_before = raw_call_cost(c)
    r = cp.simulate(args.controller, args.scenario, args.duration, args.dt, crusher=c)
    raw_after = raw_call_cost(c)
    raw = 0.5 * (raw_before + raw_after)
    # the controller alone, on the states the run visited
    ctrl = make_controller(cp.SimulationConfig(args.controller, args.scenario), c.params)
    idx = np.linspace(0, len(r.t) - 1, 2000).astype(int)
    t0 = time.perf_counter()
    for i in idx:
        ctrl(r.t[i], r.X[i], r.Xd[i], (r.X_d[i], r.Xd_d[i], np.zeros(6)))
    ctrl_cost = (time.perf_counter() - t0) / len(idx)
    wall, evals = r.meta["wall_time"], r.meta["plant_evaluations"]
    per_eval = wall / evals
    lines = [
        "# Simulation benchmark", "",
        f"{args.controller}/{args.scenario}, {args.duration:g} s at dt = {args.dt:g} s: "
        f"wall time {wall:.2f} s (target <= 10 s), {evals} plant evaluations.", "",
        f"- raw pin.constraintDynamics: {raw * 1e6:.1f} µs per call (same run)",
        f"- cost per plant evaluation (everything in the loop / evaluations): "
        f"{per_eval * 1e6:.1f} µs = {per_eval / raw:.2f} × raw (target <= 4)",
        f"- of which the controller (Lagrange model + law): {ctrl_cost * 1e6:.1f} µs "
        f"= {ctrl_cost / raw:.2f} × raw",
        f"- everything else (plant, state read-out, RK4, projection, recording): "
        f"{(per_eval - ctrl_cost) * 1e6:.1f} µs = {(per_eval - ctrl_cost) / raw:.2f} × raw",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    io.write_text(args.out / "benchmark_simulation.md", text)
    io.write_json(args.out / "benchmark_simulation.json", {
        "wall_time": wall, "plant_evaluations": evals, "raw_us": raw * 1e6,
        "per_evaluation_us": per_eval * 1e6, "ratio": per_eval / raw,
        "controller_us": ctrl_cost * 1e6})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
