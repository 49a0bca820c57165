"""Cross-check the crusher against Drake, a third engine (needs ``drake``).

Drake runs the generated Drake URDF (``crusher_pin.machine.drake``: the URDF's tree, the
loops as ``drake:ball_constraint``, one actuator per leg) on its discrete SAP plant;
Pinocchio runs ours. Writes ``validation/results/drake_crosscheck.{json,md}``.

1. Static: the forces ``Crusher.inverse_dynamics(X, 0, 0)`` at home and three other poses
   held on Drake for 1 s: the mantle's drift and the constraints' violation.
2. Accelerations: at random consistent states, the mantle's acceleration over one SAP step,
   (Ẋ(t + h) − Ẋ(t)) / h, against ``Crusher.forward_dynamics``, at three steps h, at rest and
   in motion; and against a model of SAP's step written with Pinocchio's terms
   (:func:`sap_step_acceleration`), which explains the difference: SAP holds each ball
   constraint in its near-rigid regime with a regularisation R = β²/(4π²)·‖W_ii‖/3 (W the
   Delassus operator, β = 0.1 fixed in Drake for ball constraints; the plant's near-rigid
   threshold is for contact and does not reach them), and one step enforces the loops at the
   velocity level at the start pose, J·v⁺ = 0 in Drake's world-frame velocities of the free
   mantle, leaving the loops' velocity-product term to the next steps' position correction.
3. Closed loop: CTC and the robust law, ``disturbed``, on the Drake plant at several steps,
   against the Pinocchio plant, with the engines' agreement criterion
   (``result.ENGINE_AGREEMENT``): the largest step that keeps it, for each law.
3b. The digital chain: ADRC sampled at 2 kHz on 1 µm encoders with one sample of delay and
   the soft start, on Drake at 0.1 ms against ours (2 s `disturbed`, the RMS errors with the
   agreement criterion; the maxima of these sub-µm, quantisation-driven errors are listed).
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


SAP_BETA = 0.1  # Drake's near-rigid parameter of ball constraints (sap_ball_constraint.cc)


def sap_step_acceleration(c: cp.Crusher, X, Xd, tau) -> np.ndarray:
    """Ẍ of one SAP step as h → 0, from Pinocchio's terms: the free acceleration a_f, the
    constraint Jacobian J and W = J·M⁻¹·Jᵀ, the regularisation R (module docstring), and the
    constraint at the velocity level in world-frame mantle velocities (the loops' velocity
    product term of those coordinates left out: J·a = J·a₀ with a₀ the local-frame
    acceleration of a mantle whose world-frame velocity is held)."""
    import pinocchio as pin

    from crusher_pin.machine.rotations import euler_rate_matrix, rpy_matrix

    dyn = c.dynamics
    R = rpy_matrix(X[3:])
    q, v = c.tree_state(X[:3], R, Xd[:3], euler_rate_matrix(X[3:]) @ Xd[3:])
    M = pin.crba(c.model, c.data, q)
    M = np.triu(M) + np.triu(M, 1).T
    nle = pin.rnea(c.model, c.data, q, v, np.zeros(c.model.nv))
    J = c.chain.constraint_jacobian(q)
    Minv = np.linalg.inv(M)
    af = Minv @ (dyn.actuation(tau) - nle)
    W = J @ Minv @ J.T
    reg = np.repeat([SAP_BETA ** 2 / (4 * np.pi ** 2) * np.linalg.norm(W[i:i + 3, i:i + 3]) / 3
                     for i in range(0, len(W), 3)], 3)
    vm = v[c.mantle_v]
    a0 = np.zeros(c.model.nv)
    a0[c.mantle_v.start:c.mantle_v.start + 3] = -np.cross(vm[3:], vm[:3])
    a = af - Minv @ J.T @ np.linalg.solve(W + np.diag(reg), J @ (af - a0))
    return dyn.task_acceleration(X, Xd, R, v, a)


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
    explained = {"at_rest": explain(c, [(X, 0 * Xd, tau) for X, Xd, tau in states], plants),
                 "in_motion": explain(c, states, plants)}
    return {"states": len(states),
            "rows": [{"step_s": h, "max_relative": float(np.max(rel[h])),
                      "median_relative": float(np.median(rel[h]))} for h in ACCEL_STEPS],
            "extrapolated": {"max_relative": float(np.max(limit)),
                             "median_relative": float(np.median(limit))},
            "sap_beta": SAP_BETA, **explained}


def explain(c: cp.Crusher, states, plants) -> dict:
    """At the smallest step: Drake's one-step Ẍ against Pinocchio's and against
    :func:`sap_step_acceleration` (max and median relative difference), and the part of the
    first the regularisation alone makes (the rigid loops with R)."""
    h = ACCEL_STEPS[-1]
    plant = plants[h]
    ours, model = [], []
    for X, Xd, tau in states:
        plant.set_state(X, Xd)
        plant.step(tau)
        got = (plant.task_state()[1] - Xd) / h
        scale = np.abs(got).max()
        ours.append(float(np.abs(c.forward_dynamics(X, Xd, tau) - got).max() / scale))
        model.append(float(np.abs(sap_step_acceleration(c, X, Xd, tau) - got).max() / scale))
    return {"step_s": h, "ours_max_relative": max(ours), "ours_median_relative":
            float(np.median(ours)), "sap_model_max_relative": max(model),
            "sap_model_median_relative": float(np.median(model))}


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


def digital_loop(c: cp.Crusher, duration: float, h: float = 1e-4) -> dict:
    """Check 3b."""
    kw = dict(controller="adrc", scenario="disturbed", duration=duration, dt=5e-3,
              control_rate=2000.0, sensing="encoders", encoder_resolution=1e-6,
              control_delay=1, soft_start=0.5)
    t0 = time.perf_counter()
    dk = simulate_drake(DrakePlant(c, timestep=h), **kw)
    wall = time.perf_counter() - t0
    ours = cp.simulate(crusher=c, **kw)
    dev = dk.deviations(ours, t_from=1.0, tolerance=ENGINE_AGREEMENT)
    m, r = dk.metrics(1.0), ours.metrics(1.0)
    return {"step_s": h, "settings": kw, "wall_s": wall, "chain": dk.meta["chain"],
            "rms": [m[d]["rms"] for d in DOF], "pinocchio_rms": [r[d]["rms"] for d in DOF],
            "rms_agree": not [d for d in dev if d.split()[1] == "rms"], "deviations": dev}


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
           "closed_loop": closed_loop(c, args.duration),
           "digital": digital_loop(c, args.duration)}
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
          + f"; extrapolated to h → 0: {ac['extrapolated']['max_relative']:.1e}.",
          f"- At rest (h = {ac['at_rest']['step_s']:g} s): Drake against ours max "
          f"{ac['at_rest']['ours_max_relative']:.1e}, against the SAP model "
          f"{ac['at_rest']['sap_model_max_relative']:.1e}; in motion: "
          f"{ac['in_motion']['ours_max_relative']:.1e} and "
          f"{ac['in_motion']['sap_model_max_relative']:.1e}."]
    for law, cl in res["closed_loop"].items():
        md.append(f"- {law}: largest step within the agreement criterion "
                  f"{cl['largest_agreeing_step_s']} s; " + "; ".join(
                      f"{r['step_s']:g} s {'agrees' if r['agrees'] else 'differs'} "
                      f"({r['wall_s']:.1f} s wall)" for r in cl["rows"]))
    dg = res["digital"]
    md.append(f"- ADRC digital (2 kHz, 1 µm encoders, one sample of delay, soft start) at "
              f"{dg['step_s']:g} s steps: RMS x {1e6 * dg['rms'][0]:.3g} / "
              f"{1e6 * dg['pinocchio_rms'][0]:.3g} µm, α {1e6 * dg['rms'][3]:.3g} / "
              f"{1e6 * dg['pinocchio_rms'][3]:.3g} µrad (Drake / ours): RMS "
              + ("within" if dg["rms_agree"] else "NOT within") + " the agreement criterion; "
              + ("; ".join(dg["deviations"]) or "no deviations") + ".")
    io.write_text(RESULTS / "drake_crosscheck.json", json.dumps(res, indent=2) + "\n")
    io.write_text(RESULTS / "drake_crosscheck.md", "\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
