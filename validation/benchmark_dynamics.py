"""Benchmark the dynamics: cost per call as a ratio to one raw pin.constraintDynamics call."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import crusher_pin as cp
from crusher_pin import io
from crusher_pin.reports import crossval, host

RESULTS = Path(__file__).with_name("results")


def per_call(fn, states, repeats: int = 5) -> float:
    """Median over ``repeats`` of the mean time per call over ``states`` [s]."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for s in states:
            fn(*s)
        times.append((time.perf_counter() - t0) / len(states))
    return float(np.median(times))


def run(n: int = 500, out: Path = RESULTS) -> dict:
    """Measure every path on the same n states, in one run; write JSON and Markdown."""
    c = cp.load(with_visuals=False)
    lm = cp.LagrangeModel(c.params)
    states = crossval.crusher_states(c, n, seed=2)
    dyn = c.dynamics
    tree = [(c._configuration(X), c._velocity(X, Xd), dyn.actuation(tau)) for X, Xd, tau in states]
    Xdd = [(X, Xd, lm.forward_dynamics(X, Xd, tau)) for X, Xd, tau in states]
    raw = per_call(lambda q, v, t: pin.constraintDynamics(c.model, c.data, q, v, t, dyn.cms,
                                                          dyn.cds, dyn.prox), tree)
    rows = {
        "pin.constraintDynamics (raw, containers prebuilt)": raw,
        "Crusher.forward_dynamics (checked public call)": per_call(c.forward_dynamics, states),
        "Crusher.dynamics.forward (no input checks)": per_call(dyn.forward, states),
        "Crusher.inverse_dynamics": per_call(c.inverse_dynamics, Xdd),
        "LagrangeModel M + C·Xd + G (terms)": per_call(lambda X, Xd, tau: lm.terms(X, Xd), states),
        "LagrangeModel.forward_dynamics": per_call(lm.forward_dynamics, states),
    }
    Xb = np.array([s[0] for s in states])
    Xdb = np.array([s[1] for s in states])
    batch = per_call(lambda: lm.terms(Xb, Xdb), [()] * 3) / n
    rows[f"LagrangeModel terms, batched ({n} states), per state"] = batch
    single = rows["LagrangeModel M + C·Xd + G (terms)"]
    ln = cp.LagrangeModel(c.params, backend="numpy")
    rows["NumPy-only LagrangeModel terms, one state"] = per_call(
        lambda X, Xd, tau: ln.terms(X, Xd), states)
    rows[f"NumPy-only LagrangeModel terms, batched ({n} states), per state"] = per_call(
        lambda: ln.terms(Xb, Xdb), [()] * 3) / n
    lines = ["# Dynamics benchmark", "",
             f"{n} random states, one run {host.sentence(host.describe())}, median of 5 repeats; "
             f"ratio = cost / raw call.", "",
             "| path | µs per call | ratio to raw |", "|---|---|---|"]
    for name, t in rows.items():
        lines.append(f"| {name} | {t * 1e6:.1f} | {t / raw:.2f} |")
    np_single = rows["NumPy-only LagrangeModel terms, one state"]
    np_batch = rows[f"NumPy-only LagrangeModel terms, batched ({n} states), per state"]
    lines += ["", f"Lagrange model backend: {lm.backend}. Batched is {single / batch:.1f}× cheaper "
              f"per state than one call at a time ({np_single / np_batch:.1f}× for the NumPy-only "
              "backend)."]
    text = "\n".join(lines) + "\n"
    print(text)
    io.write_text(out / "benchmark_dynamics.md", text)
    report = {k: {"us": v * 1e6, "ratio": v / raw} for k, v in rows.items()}
    report["batch_speedup"] = single / batch
    report["batch_speedup_numpy"] = np_single / np_batch
    report["lagrange_backend"] = lm.backend
    report["host"] = host.describe()
    io.write_json(out / "benchmark_dynamics.json", report)
    return report


def main(argv: list[str] | None = None) -> int:
    """Command line of the benchmark."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("-n", type=int, default=500)
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    run(args.n, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
