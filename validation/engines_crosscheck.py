"""The same closed loop on every engine (needs the ``mujoco`` and ``drake`` extras).

One run, three cases, four plants behind the one loop (``simulate(..., engine=...)``): the
same law object, reference, loads and digital chain on Pinocchio's constrained tree (the
compiled engine), the paper's Lagrange model, MuJoCo (soft equality constraints) and Drake
(SAP's ball constraints). Writes ``validation/results/engines_crosscheck.{json,md,png}``.

Cases (3 s ``disturbed`` unless said, RMS over t >= 1 s):

- ``ctc``: CTC, continuous (the law at every step of the engine);
- ``adrc``: ADRC sampled at 2 kHz on 1 µm encoders with one sample of delay;
- ``crushing``: the robust law under the calibrated material bed (``crushing``).

For each: every engine's RMS errors, the actuator forces' RMS difference from Pinocchio's,
the loops' largest closure error and the wall time. Where the RMS errors of two engines differ
by more than 5 %, the difference is sized against the **ensemble**: Pinocchio from 32
starts moved by about a nanometre (on 1 µm encoders the closed loop turns any perturbation
into another sequence of quantised readings, and its sub-µm RMS errors into a statistic with
a spread of its own); an engine within 3 σ of the ensemble's mean (or inside its range) on
every DOF differs by no more than the loop's own sensitivity. Pinocchio at a tenth of its
step tolerance is listed too, and on the ADRC case MuJoCo at half its step and Drake at a
quarter of its own (the steps' share of the difference); the loops' closure error sizes
MuJoCo's and Drake's constraint softness (the rigid engines close them to rounding).

``--before DIR`` (a checkout of the code before the one loop, built) also times the runners
there and here on the same runs, each in a fresh process: ``simulate`` (Pinocchio) and
``simulate_mujoco`` / ``simulate_drake`` with their plants, their signatures unchanged.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import crusher_pin as cp
from crusher_pin import io
from crusher_pin.reports import host
from crusher_pin.sim.result import DOF, ENGINE_AGREEMENT

RESULTS = Path(__file__).with_name("results")
ROOT = Path(__file__).resolve().parent.parent
ENGINES = ("pinocchio", "lagrange", "mujoco", "drake")
DURATION = 3.0
AGREEMENT = 0.05  # the issue's: RMS errors within 5 % of each other
MEMBERS, PERTURBATION, SEED = 32, 1e-9, 0  # the ensemble: starts moved by ~1 nm / 1 nrad
CASES = {
    "ctc": dict(controller="ctc", scenario="disturbed"),
    "adrc": dict(controller="adrc", scenario="disturbed", control_rate=2000.0,
                 sensing="encoders", encoder_resolution=1e-6, control_delay=1),
    "crushing": dict(controller="robust", scenario="crushing"),
}
#: further plants of a case: (label, settings); MuJoCo at half its default step (its loops'
#: time constant is two steps) and Drake at a quarter of its own
EXTRA = {"adrc": {"mujoco 10 µs": dict(engine="mujoco", engine_timestep=1e-5),
                  "drake 25 µs": dict(engine="drake", engine_timestep=2.5e-5)}}
#: the timing runs of --before: (name, code run in a fresh process; prints the wall time [s])
TIMED = {
    "pinocchio ctc": "cp.simulate(controller='ctc', scenario='disturbed', duration={d})",
    "pinocchio adrc": ("cp.simulate(controller='adrc', scenario='disturbed', duration={d}, "
                       "control_rate=2000.0, sensing='encoders', control_delay=1)"),
    "pinocchio crushing": "cp.simulate(controller='robust', scenario='crushing', duration={d})",
    "mujoco ctc": ("from crusher_pin.sim.mujoco_plant import MujocoPlant, simulate_mujoco\n"
                   "p = MujocoPlant(c)\nt0 = time.perf_counter()\n"
                   "simulate_mujoco(p, controller='ctc', scenario='disturbed', duration={d})"),
    "drake ctc": ("from crusher_pin.sim.drake_plant import DrakePlant, simulate_drake\n"
                  "p = DrakePlant(c)\nt0 = time.perf_counter()\n"
                  "simulate_drake(p, controller='ctc', scenario='disturbed', duration={d})"),
    "drake adrc": ("from crusher_pin.sim.drake_plant import DrakePlant, simulate_drake\n"
                   "p = DrakePlant(c)\nt0 = time.perf_counter()\n"
                   "simulate_drake(p, controller='adrc', scenario='disturbed', duration={d}, "
                   "control_rate=2000.0, sensing='encoders', control_delay=1, "
                   "soft_start=0.5)"),  # before, SAP clipped ADRC's start-up at the rating
}


def _row(r: cp.SimulationResult, ref: cp.SimulationResult | None, wall: float) -> dict:
    m = r.metrics(1.0)
    row = {"rms": [m[d]["rms"] for d in DOF], "max": [m[d]["max"] for d in DOF],
           "force_range": m["force_range"], "max_loop_residual": r.max_loop_residual,
           "wall_s": wall, "chain": r.meta.get("chain"), "integrator": r.meta.get("integrator"),
           "timestep": r.meta.get("timestep")}
    if ref is not None:
        w = r.t >= 1.0
        row["force_rms_difference_N"] = float(np.sqrt(np.mean((r.tau[w] - ref.tau[w]) ** 2)))
        row["force_rms_N"] = float(np.sqrt(np.mean(ref.tau[w] ** 2)))
        row["rms_relative"] = [abs(a / b - 1) for a, b in zip(row["rms"], _row_rms(ref))]
        row["deviations"] = r.deviations(ref, t_from=1.0, tolerance=ENGINE_AGREEMENT)
    return row


def _row_rms(r: cp.SimulationResult) -> list[float]:
    m = r.metrics(1.0)
    return [m[d]["rms"] for d in DOF]


def run_case(c: cp.Crusher, name: str, duration: float, members: int) -> tuple[dict, dict]:
    """One case on every engine, on the extra plants of ``EXTRA``, on Pinocchio at a tenth of
    its tolerance, and on Pinocchio from ``members`` starts perturbed by ~1 nm / 1 nrad (the
    ensemble): its rows and the engines' results."""
    kw = dict(CASES[name], duration=duration)
    results, rows = {}, {}
    plants = [(e, {"engine": e}) for e in ENGINES] + list(EXTRA.get(name, {}).items())
    for label, extra in plants:
        t0 = time.perf_counter()
        r = cp.simulate(crusher=c, **extra, **kw)
        wall = time.perf_counter() - t0
        if label in ENGINES:
            results[label] = r
        rows[label] = _row(r, results.get("pinocchio"), wall)
        print(f"  {name} {label}: RMS x {1e6 * rows[label]['rms'][0]:.4g} µm, "
              f"α {1e6 * rows[label]['rms'][3]:.4g} µrad ({wall:.2f} s)", flush=True)
    t0 = time.perf_counter()
    tight = cp.simulate(crusher=c, tolerance=1e-8, **kw)
    rows["pinocchio_tolerance_1e-8"] = _row(tight, results["pinocchio"], time.perf_counter() - t0)
    rng = np.random.default_rng(SEED)
    ens = np.array([_row_rms(cp.simulate(crusher=c, X0=(c.params.home_pose + PERTURBATION
                                                        * rng.normal(size=6)).tolist(), **kw))
                    for _ in range(members)])
    rows["ensemble"] = {"members": members, "perturbation": PERTURBATION,
                        "mean": ens.mean(0).tolist(), "std": ens.std(0, ddof=1).tolist(),
                        "min": ens.min(0).tolist(), "max": ens.max(0).tolist()}
    return rows, results


def explain(rows: dict) -> dict:
    """Each plant's largest RMS difference from Pinocchio and its size against the ensemble
    (how far the same engine's RMS moves when its start moves by a nanometre): the largest
    |RMS − ensemble mean| / ensemble σ over the DOFs, and a verdict — within 5 %, within
    the ensemble (every DOF within 3 σ of its mean or inside its range), or beyond it."""
    ens = rows["ensemble"]
    mean, std = np.array(ens["mean"]), np.array(ens["std"])
    lo, hi = np.array(ens["min"]), np.array(ens["max"])
    spread = np.maximum(np.abs(hi / np.array(rows["pinocchio"]["rms"]) - 1),
                        np.abs(lo / np.array(rows["pinocchio"]["rms"]) - 1))
    out = {"ensemble_max_relative": float(spread.max()),
           "ensemble_worst_dof": DOF[int(np.argmax(spread))]}
    for e, row in rows.items():
        if e in ("pinocchio", "ensemble") or "rms_relative" not in row:
            continue
        rms = np.array(row["rms"])
        z = np.abs(rms - mean) / np.where(std > 0, std, np.inf)
        inside = (z <= 3) | ((rms >= lo) & (rms <= hi))
        diff = max(row["rms_relative"])
        out[e] = {"max_rms_relative": diff, "worst_dof": DOF[int(np.argmax(row["rms_relative"]))],
                  "max_sigma": float(z.max()), "sigma_dof": DOF[int(np.argmax(z))],
                  "verdict": ("within 5 %" if diff <= AGREEMENT else
                              "within the ensemble" if inside.all() else "beyond the ensemble")}
    return out


def _timed(before: Path, name: str, duration: float, repeats: int) -> dict:
    """The wall time of ``TIMED[name]`` with the code before and the code here, interleaved in
    fresh processes; the smallest of ``repeats`` of each."""
    code = TIMED[name].format(d=duration)
    if "t0 =" not in code:
        code = "t0 = time.perf_counter()\n" + code
    script = ("import time, crusher_pin as cp\nc = cp.load(with_visuals=False)\n"
              "cp.simulate(controller='ctc', scenario='disturbed', duration=0.05)\n"  # warm
              + code + "\nprint(time.perf_counter() - t0)\n")
    walls = {"before": [], "now": []}
    for _ in range(repeats):
        for which, path in (("before", before), ("now", ROOT)):
            env = {**os.environ, "PYTHONPATH": str(path), "PYTHONWARNINGS": "ignore"}
            out = subprocess.run([sys.executable, "-c", script], env=env, cwd=str(path),
                                 capture_output=True, text=True)
            if out.returncode:
                last = (out.stderr.strip().splitlines() or ["(no message)"])[-1]
                return {"error": f"{which}: {last}"}
            walls[which].append(float(out.stdout.strip().splitlines()[-1]))
    b, n = min(walls["before"]), min(walls["now"])
    return {"before_s": b, "now_s": n, "ratio": n / b, "repeats": repeats}


def figure(results: dict, path: Path) -> None:
    """The x and α errors of every engine, one column a case."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(results), figsize=(4.2 * len(results), 5.6), sharex=True)
    for j, (name, res) in enumerate(results.items()):
        for i, (k, unit, scale) in enumerate(((0, "µm", 1e6), (3, "µrad", 1e6))):
            ax = axes[i, j]
            for e, r in res.items():
                w = r.t >= 1.0
                ax.plot(r.t[w], scale * (r.X - r.X_d)[w, k], lw=0.8, label=e)
            ax.set_ylabel(f"{DOF[k]} error [{unit}]")
            if i == 0:
                ax.set_title(name)
            else:
                ax.set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    io.savefig(fig, path, dpi=120)
    plt.close(fig)


def markdown(res: dict) -> list[str]:
    """The report's lines."""
    md = ["# One loop, four engines", "",
          f"Written by `python validation/engines_crosscheck.py` {host.sentence(res['host'])}; "
          f"MuJoCo {res['mujoco']}, Drake {res['drake']}. {res['duration_s']:g} s runs, RMS "
          f"over t >= 1 s; differences relative to Pinocchio's.", ""]
    for name, case in res["cases"].items():
        md += [f"## {name}: {case['settings']}", "",
               "| engine | x µm | y µm | z µm | α µrad | β µrad | γ µrad | max RMS diff | "
               "force RMS diff N | loop error m | chain | wall s |",
               "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for e, row in case["rows"].items():
            if e == "ensemble":
                continue
            diff = "—" if "rms_relative" not in row else f"{100 * max(row['rms_relative']):.2g} %"
            fd = ("—" if "force_rms_difference_N" not in row
                  else f"{row['force_rms_difference_N']:.3g}")
            md.append(f"| {e} | " + " | ".join(f"{1e6 * v:.4g}" for v in row["rms"])
                      + f" | {diff} | {fd} | {row['max_loop_residual']:.1e} | "
                        f"{row['chain'] or 'continuous'} | {row['wall_s']:.2f} |")
        ex, ens = case["explained"], case["rows"]["ensemble"]
        md += ["", f"Ensemble: Pinocchio from {ens['members']} starts moved by "
                   f"{ens['perturbation']:g} m / rad (normal): its RMS moves by up to "
                   f"{100 * ex['ensemble_max_relative']:.2g} % ({ex['ensemble_worst_dof']}). "
               + "; ".join(f"{e}: {100 * v['max_rms_relative']:.2g} % ({v['worst_dof']}), "
                           + (v["verdict"] if v["verdict"] == "within 5 %" else
                              f"{v['max_sigma']:.1f} σ from the ensemble's mean "
                              f"({v['sigma_dof']}), {v['verdict']}")
                           for e, v in ex.items() if isinstance(v, dict)) + ".", ""]
    if res.get("speed"):
        md += ["## Speed against the runners before the one loop", "",
               f"`--before {res['before']}`, the smallest of {res['repeats']} runs of each in "
               f"fresh processes, {res['duration_s']:g} s:", "",
               "| run | before s | now s | now / before |", "|---|---|---|---|"]
        for name, s in res["speed"].items():
            md.append(f"| {name} | failed: {s['error']} | | |" if "error" in s else
                      f"| {name} | {s['before_s']:.3f} | {s['now_s']:.3f} | {s['ratio']:.3f} |")
    return md


def main(argv: list[str] | None = None) -> int:
    """Every case on every engine; the result files."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=DURATION, help="[s] (default 3)")
    ap.add_argument("--before", type=Path, default=None,
                    help="a built checkout of the code before the one loop: time both")
    ap.add_argument("--repeats", type=int, default=5, help="timing runs of each (default 5)")
    ap.add_argument("--members", type=int, default=MEMBERS,
                    help=f"perturbed Pinocchio runs of the ensemble (default {MEMBERS})")
    args = ap.parse_args(argv)
    from importlib.metadata import version

    c = cp.load(with_visuals=False)
    res = {"host": host.describe(), "mujoco": version("mujoco"), "drake": version("drake"),
           "duration_s": args.duration, "agreement": AGREEMENT, "cases": {}}
    runs = {}
    for name in CASES:
        rows, results = run_case(c, name, args.duration, args.members)
        runs[name] = results
        res["cases"][name] = {"settings": CASES[name], "rows": rows, "explained": explain(rows)}
    if args.before is not None:
        res["before"], res["repeats"], res["speed"] = str(args.before), args.repeats, {}
        for name in TIMED:
            res["speed"][name] = _timed(args.before, name, args.duration, args.repeats)
            print(f"  {name}: {res['speed'][name]}", flush=True)
    figure(runs, RESULTS / "engines_crosscheck.png")
    md = markdown(res)
    io.write_text(RESULTS / "engines_crosscheck.json", json.dumps(res, indent=2) + "\n")
    io.write_text(RESULTS / "engines_crosscheck.md", "\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
