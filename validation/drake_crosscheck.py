"""Cross-check the crusher against Drake, a third engine (needs ``drake``).

Drake runs the generated Drake URDF (``crusher_pin.machine.drake``: the URDF's tree, the
loops as ``drake:ball_constraint``, one actuator per leg) on its discrete SAP plant;
Pinocchio runs ours. Writes ``validation/results/drake_crosscheck.{json,md}``.

1. Static: the forces ``Crusher.inverse_dynamics(X, 0, 0)`` at home and three other poses
   held on Drake for 1 s: the mantle's drift and the constraints' violation.
2. Accelerations: at random consistent states, the mantle's acceleration over one SAP step,
   (Ẋ(t + h) − Ẋ(t)) / h, against ``Crusher.forward_dynamics``, at three steps h: a discrete
   plant's one-step difference converges to the acceleration as O(h), and SAP's constraint
   regularisation adds a compliance of its own; the extrapolation to h → 0 from the two
   smallest steps separates the two.
3. Closed loop: CTC and the robust law, ``disturbed``, on the Drake plant at several steps,
   against the Pinocchio plant, with the engines' agreement criterion
   (``result.ENGINE_AGREEMENT``): the largest step that keeps it, for each law.
4. Speed, in this run: a 2 s run of each law on Drake at its largest agreeing step and on
   ours, and the 20 s CTC run.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from mujoco_crosscheck import random_states  # the same random consistent states

import crusher_pin as cp
from crusher_pin import io
from crusher_pin.sim.drake_plant import DrakePlant, simulate_drake
from crusher_pin.sim.result import DOF, ENGINE_AGREEMENT

RESULTS = Path(__file__).with_name("results")
STEPS = {"ctc": (1e-3, 5e-4, 2e-4, 1e-4), "robust": (1e-4, 5e-5, 2e-5, 1e-5)}
ACCEL_STEPS = (1e-4, 1e-5, 1e-6)


def static_hold(c: cp.Crusher, h: float = 1e-4, duration: float = 1.0) -> dict:
    """Check 1 at the step ``h`` [s]."""
    plant = DrakePlant(c, timestep=h)
    rows = []
    for dX in ([0] * 6, [0.01, -0.005, 0.01, 0.02, 0.01, -0.03],
               [-0.015, 0.01, -0.008, -0.03, 0.02, 0.05], [0.0, 0.02, 0.015, 0.0, -0.04, 0.0]):
        X = c.params.home_pose + np.array(dX, dtype=float)
        tau = c.inverse_dynamics(X, np.zeros(6), np.zeros(6))
        plant.set_state(X, np.zeros(6))
        for _ in range(int(round(duration / h))):
            plant.step(tau)
        Xk, _ = plant.task_state()
        rows.append({"pose": X.tolist(), "drift_m": float(np.abs(Xk - X)[:3].max()),
                     "drift_rad": float(np.abs(Xk - X)[3:].max()),
                     "loop_gap_m": plant.loop_violation()})
    return {"step_s": h, "duration_s": duration, "rows": rows,
            "max_drift_m": max(r["drift_m"] for r in rows),
            "max_drift_rad": max(r["drift_rad"] for r in rows),
            "max_loop_gap_m": max(r["loop_gap_m"] for r in rows)}


def accelerations(c: cp.Crusher, states) -> dict:
    """Check 2: max and median relative difference of the one-step Ẍ per step, and of the
    linear extrapolation to h → 0 from the two smallest."""
    plants = {h: DrakePlant(c, timestep=h) for h in ACCEL_STEPS}
    rel = {h: [] for h in ACCEL_STEPS}
    limit = []
    for X, Xd, tau in states:
        a = c.forward_dynamics(X, Xd, tau)
        scale = np.abs(a).max()
        got = {}
        for h, plant in plants.items():
            plant.set_state(X, Xd)
            plant.step(tau)
            got[h] = (plant.task_state()[1] - Xd) / h
            rel[h].append(float(np.abs(got[h] - a).max() / scale))
        h1, h2 = ACCEL_STEPS[-2:]
        zero = got[h2] + (got[h2] - got[h1]) * h2 / (h1 - h2)
        limit.append(float(np.abs(zero - a).max() / scale))
    return {"states": len(states),
            "rows": [{"step_s": h, "max_relative": float(np.max(rel[h])),
                      "median_relative": float(np.median(rel[h]))} for h in ACCEL_STEPS],
            "extrapolated": {"max_relative": float(np.max(limit)),
                             "median_relative": float(np.median(limit))}}


def closed_loop(c: cp.Crusher, duration: float) -> dict:
    """Check 3 and the speed of check 4: each law at each step against our plant."""
    out = {}
    for law, steps in STEPS.items():
        ours_t = time.perf_counter()
        ours = cp.simulate(law, "disturbed", duration, crusher=c)
        ours_wall = time.perf_counter() - ours_t
        rows = []
        for h in steps:
            t0 = time.perf_counter()
            try:
                run = simulate_drake(DrakePlant(c, timestep=h), controller=law,
                                     scenario="disturbed", duration=duration)
                dev = run.deviations(ours, t_from=1.0, tolerance=ENGINE_AGREEMENT)
                m, r = run.metrics(1.0), ours.metrics(1.0)
                rows.append({"step_s": h, "agrees": not dev, "deviations": dev,
                             "wall_s": time.perf_counter() - t0,
                             "rms": [m[d]["rms"] for d in DOF], "force_range": m["force_range"],
                             "pinocchio_rms": [r[d]["rms"] for d in DOF],
                             "max_loop_gap_m": float(run.max_loop_drift)})
            except cp.CrusherError as exc:
                rows.append({"step_s": h, "agrees": False, "deviations": [str(exc)],
                             "wall_s": time.perf_counter() - t0})
            print(f"{law} at {h:g} s: {'agrees' if rows[-1]['agrees'] else 'differs'} "
                  f"({rows[-1]['wall_s']:.1f} s)", flush=True)
        agreeing = [r["step_s"] for r in rows if r["agrees"]]
        out[law] = {"rows": rows, "largest_agreeing_step_s": max(agreeing) if agreeing else None,
                    "pinocchio_wall_s": ours_wall, "duration_s": duration}
    return out


def main(argv: list[str] | None = None) -> int:
    """All checks; the result files."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=100)
    ap.add_argument("--duration", type=float, default=2.0)
    args = ap.parse_args(argv)
    from importlib.metadata import version

    c = cp.load(with_visuals=False)
    res = {"drake": version("drake"),
           "static": static_hold(c),
           "accelerations": accelerations(c, random_states(c, args.states, seed=3)),
           "closed_loop": closed_loop(c, args.duration)}
    h = res["closed_loop"]["ctc"]["largest_agreeing_step_s"]
    if h is not None:
        t0 = time.perf_counter()
        simulate_drake(DrakePlant(c, timestep=h), controller="ctc", scenario="disturbed",
                       duration=20.0)
        res["ctc_20s_wall_s"] = time.perf_counter() - t0
        res["ctc_20s_step_s"] = h
    st, ac = res["static"], res["accelerations"]
    md = ["# Drake cross-check", "", f"Written by `python validation/drake_crosscheck.py` "
          f"(Drake {res['drake']}).", "",
          f"- Static hold, {len(st['rows'])} poses, 1 s at {st['step_s']:g} s steps: drift "
          f"{st['max_drift_m']:.1e} m, {st['max_drift_rad']:.1e} rad; constraints "
          f"{st['max_loop_gap_m']:.1e} m.",
          f"- Accelerations, {ac['states']} states (one SAP step): " + "; ".join(
              f"h = {r['step_s']:g} s: max {r['max_relative']:.1e}" for r in ac["rows"])
          + f"; extrapolated to h → 0: {ac['extrapolated']['max_relative']:.1e}."]
    for law, cl in res["closed_loop"].items():
        md.append(f"- {law}: largest step within the agreement criterion "
                  f"{cl['largest_agreeing_step_s']} s; " + "; ".join(
                      f"{r['step_s']:g} s {'agrees' if r['agrees'] else 'differs'} "
                      f"({r['wall_s']:.1f} s wall)" for r in cl["rows"]))
    io.write_text(RESULTS / "drake_crosscheck.json", json.dumps(res, indent=2) + "\n")
    io.write_text(RESULTS / "drake_crosscheck.md", "\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
