"""Step convergence of the closed loop: error against step for each integrator and controller,
and the defaults against a step-converged RK4 reference for every controller × scenario."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import crusher_pin as cp
from crusher_pin import io
from crusher_pin.sim.config import DEFAULT_TOLERANCE
from crusher_pin.sim.result import CONVERGENCE_TOLERANCE, DOF

RESULTS = Path(__file__).with_name("results")
GRID = 5e-3  # [s] every run is compared on the default recording grid
REFERENCE_DT = 4e-5  # [s] RK4 for the acceptance table (stable: the robust law needs <= 4.9e-5)
ORDER_REFERENCE_DT = 1e-5  # [s] RK4 for the order study
FIXED_STEPS = (5e-3, 2.5e-3, 1.25e-3, 6.25e-4)
RK4_STEPS = {"ctc": (5e-3, 2.5e-3, 1.25e-3, 6.25e-4), "robust": (4e-5, 2e-5)}
CASES = [(c, s) for c in ("ctc", "robust") for s in ("nominal", "uncertain", "disturbed")]


def run(crusher, controller, scenario, duration, **settings):
    """One run, recorded on the common grid."""
    dt = settings.get("dt", GRID)
    every = max(1, int(round(GRID / dt)))
    return cp.simulate(controller, scenario, duration, crusher=crusher, record_every=every,
                       **settings)


def error(a, b) -> tuple[float, float]:
    """Largest position [m] and orientation [rad] difference of two runs on the same grid."""
    d = np.abs(a.X - b.X)
    return float(d[:, :3].max()), float(d[:, 3:].max())


def order_study(crusher, duration: float, log) -> dict:
    """Errors of fixed-step runs against a fine RK4 reference, robust and CTC, disturbed."""
    out = {}
    for controller in ("ctc", "robust"):
        t0 = time.perf_counter()
        ref = run(crusher, controller, "disturbed", duration, dt=ORDER_REFERENCE_DT,
                  integrator="rk4")
        log(f"  {controller}: reference RK4 at {ORDER_REFERENCE_DT:g} s "
            f"({time.perf_counter() - t0:.0f} s)")
        rows = {}
        for name in ("imex3", "imex2", "rk4"):
            steps = RK4_STEPS[controller] if name == "rk4" else FIXED_STEPS
            extra = {} if name == "rk4" else {"fixed_step": True}
            rows[name] = []
            for h in steps:
                r = run(crusher, controller, "disturbed", duration, dt=h, integrator=name, **extra)
                rows[name].append({"h": h, "error": error(r, ref), "wall": r.meta["wall_time"],
                                   "evaluations": r.meta["plant_evaluations"]})
        d = run(crusher, controller, "disturbed", duration)
        rows["default"] = [{"h": duration / d.meta["steps"], "error": error(d, ref),
                            "wall": d.meta["wall_time"], "evaluations": d.meta["plant_evaluations"],
                            "steps": d.meta["steps"]}]
        out[controller] = rows
    return out


def observed_order(rows: list[dict], k: int) -> float:
    """Slope of log(error) against log(step) over the two smallest steps."""
    a, b = rows[-2], rows[-1]
    return float(np.log(a["error"][k] / b["error"][k]) / np.log(a["h"] / b["h"]))


def acceptance(crusher, durations, log) -> list[dict]:
    """Defaults against RK4 at REFERENCE_DT for every controller × scenario and duration."""
    table = []
    for duration in durations:
        for controller, scenario in CASES:
            t0 = time.perf_counter()
            ref = run(crusher, controller, scenario, duration, dt=REFERENCE_DT, integrator="rk4")
            d = run(crusher, controller, scenario, duration)
            dev = d.deviations(ref)
            m, r = d.metrics(), ref.metrics()
            table.append({
                "controller": controller, "scenario": scenario, "duration": duration,
                "default": {k: [m[q][k] for q in DOF] for k in ("rms", "max")},
                "reference": {k: [r[q][k] for q in DOF] for k in ("rms", "max")},
                "force_range": m["force_range"], "reference_force_range": r["force_range"],
                "loop_drift": d.max_loop_drift, "steps": d.meta["steps"],
                "deviations": dev, "passed": not dev and d.max_loop_drift <= 1e-9})
            log(f"  {controller}/{scenario} {duration:g} s: "
                f"{'agrees' if not dev else 'DIFFERS: ' + '; '.join(dev)}, drift "
                f"{d.max_loop_drift:.2e} m ({time.perf_counter() - t0:.0f} s)")
    return table


SAMPLED = [("adrc", 2000.0), ("adrc", 10000.0), ("ctc", 2000.0), ("robust", 10000.0)]
SAMPLED_REFERENCE_DT = 1e-4  # [s] RK4 under held forces (not stiff): 5 to 1 steps a sample


def sampled_acceptance(crusher, durations, log) -> list[dict]:
    """Held-force plant steps of sampled runs (ideal sensing, disturbed) against RK4 at
    SAMPLED_REFERENCE_DT, which takes a whole number of steps in every sample."""
    table = []
    for duration in durations:
        for controller, rate in SAMPLED:
            if duration > 2 and controller != "adrc":
                continue
            t0 = time.perf_counter()
            kw = dict(control_rate=rate, crusher=crusher)
            every = int(round(GRID / SAMPLED_REFERENCE_DT))
            ref = cp.simulate(controller, "disturbed", duration, dt=SAMPLED_REFERENCE_DT,
                              integrator="rk4", record_every=every, **kw)
            d = cp.simulate(controller, "disturbed", duration, **kw)
            dev = d.deviations(ref)
            m, r = d.metrics(), ref.metrics()
            table.append({
                "controller": controller, "control_rate": rate, "duration": duration,
                "default": {k: [m[q][k] for q in DOF] for k in ("rms", "max")},
                "reference": {k: [r[q][k] for q in DOF] for k in ("rms", "max")},
                "force_range": m["force_range"], "reference_force_range": r["force_range"],
                "evaluations": d.meta["plant_evaluations"],
                "reference_evaluations": ref.meta["plant_evaluations"],
                "held_steps": d.meta["held_steps"], "held_h_max": d.meta["held_h_max"],
                "deviations": dev, "passed": not dev})
            log(f"  {controller} at {rate:g} Hz, {duration:g} s: "
                f"{'agrees' if not dev else 'DIFFERS: ' + '; '.join(dev)} "
                f"({time.perf_counter() - t0:.0f} s)")
    return table


def plot(study: dict, path: Path) -> None:
    """Log-log error against step, position and orientation, the default marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
    colors = {"imex3": "tab:blue", "imex2": "tab:green", "rk4": "tab:red"}
    for ax, k, unit in ((axes[0], 0, "position error [m]"), (axes[1], 1, "orientation error [rad]")):
        for controller, style in (("ctc", "--"), ("robust", "-")):
            rows = study[controller]
            for name in ("imex3", "imex2", "rk4"):
                h = [r["h"] for r in rows[name]]
                e = [r["error"][k] for r in rows[name]]
                ax.loglog(h, e, style, marker="o", color=colors[name], ms=4,
                          label=f"{name}, {controller} (order {observed_order(rows[name], k):.1f})")
            dflt = rows["default"][0]
            ax.loglog([dflt["h"]], [dflt["error"][k]], "*", color="k", ms=13,
                      label=f"default (imex3 adaptive), {controller}" if k == 0 else None)
        ax.set(xlabel="step h [s] (default: mean step)", ylabel=unit)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fig.suptitle("Step convergence, disturbed scenario (max over the run vs RK4 at 1e-5 s)")
    fig.tight_layout()
    io.savefig(fig, path, dpi=110)
    plt.close(fig)


def report(study: dict, table: list[dict], duration: float, sampled: list[dict]) -> str:
    """The Markdown report."""
    tol = CONVERGENCE_TOLERANCE
    lines = ["# Step convergence", "",
             f"Written by `python validation/step_convergence.py`. Every run is recorded every "
             f"{GRID * 1e3:g} ms and compared there.", "",
             f"## Error against step ({duration:g} s, disturbed)", "",
             f"Largest |X − X_ref| over the run against RK4 at {ORDER_REFERENCE_DT:g} s; "
             "fixed steps (imex schemes with error control off); the default is imex3 with "
             "error control, at its mean step.", "",
             "| controller | integrator | step [s] | position [m] | orientation [rad] | plant "
             "evaluations |", "|---|---|---|---|---|---|"]
    for controller, rows in study.items():
        for name in ("imex3", "imex2", "rk4", "default"):
            for r in rows[name]:
                lines.append(f"| {controller} | {name} | {r['h']:.3g} | {r['error'][0]:.2e} | "
                             f"{r['error'][1]:.2e} | {r['evaluations']} |")
        lines.append("| | observed order (two smallest steps), position / orientation | | "
                     + " ; ".join(f"{n} {observed_order(rows[n], 0):.1f}/"
                                  f"{observed_order(rows[n], 1):.1f}" for n in ("imex3", "imex2",
                                                                              "rk4"))
                     + " | | |")
    lines += ["", "RK4 on the robust law is refused above 4.9e-5 s (its stiffest closed-loop mode, "
              "|λ| = 5.7e4 1/s, h·|λ| <= 2.785); at 1 ms it used to produce a numerical limit "
              "cycle.", "",
              "## Defaults against the step-converged reference", "",
              f"Defaults (imex3, dt = {GRID:g} s, tolerance {DEFAULT_TOLERANCE:g}, steps that "
              f"cross the output instants, the output interpolated) against RK4 at "
              f"{REFERENCE_DT:g} s. Criterion: every per-DOF RMS and max error over t >= 1 s "
              f"within {tol.describe()}; and the per-step loop drift <= 1e-9 m.", "",
              "| run | duration [s] | RMS x, y, z [µm] | RMS α, β, γ [µrad] | reference RMS x, y, z | "
              "reference RMS α, β, γ | forces [N] | reference forces | loop drift [m] | steps | "
              "result |", "|---|---|---|---|---|---|---|---|---|---|---|"]

    def fmt(v):
        return ", ".join(f"{1e6 * x:.4g}" for x in v)
    for row in table:
        d, r = row["default"]["rms"], row["reference"]["rms"]
        f, rf = row["force_range"], row["reference_force_range"]
        lines.append(f"| {row['controller']}/{row['scenario']} | {row['duration']:g} | {fmt(d[:3])} "
                     f"| {fmt(d[3:])} | {fmt(r[:3])} | {fmt(r[3:])} | {f[0]:.1f} … {f[1]:.1f} | "
                     f"{rf[0]:.1f} … {rf[1]:.1f} | {row['loop_drift']:.1e} | {row['steps']} | "
                     f"{'pass' if row['passed'] else 'FAIL: ' + '; '.join(row['deviations'])} |")
    lines += ["", "## Sampled control: the plant under held forces", "",
              f"Ideal sensing, disturbed: the default held-force steps (one plant evaluation a "
              f"step, error-controlled to the same tolerance, at most 1 ms) against RK4 at "
              f"{SAMPLED_REFERENCE_DT:g} s, same criterion (no drift criterion: each held step "
              f"re-closes the legs, and what it left them is 8e-8 m in ADRC's 51 kN start, "
              f"2e-10 m when tracking). Encoder readings are left out: a reading rounds the "
              f"length to the resolution, so a 1e-12 m difference flips one and two runs become "
              f"two realisations (they agree in distribution, not sample by sample).", "",
              "| run | rate [Hz] | duration [s] | RMS x, y, z [µm] | RMS α, β, γ [µrad] | "
              "reference RMS x, y, z | reference RMS α, β, γ | forces [N] | reference forces | "
              "plant evaluations (reference) | result |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for row in sampled:
        d, r = row["default"]["rms"], row["reference"]["rms"]
        f, rf = row["force_range"], row["reference_force_range"]
        lines.append(f"| {row['controller']}/disturbed | {row['control_rate']:g} | "
                     f"{row['duration']:g} | {fmt(d[:3])} | {fmt(d[3:])} | {fmt(r[:3])} | "
                     f"{fmt(r[3:])} | {f[0]:.1f} … {f[1]:.1f} | {rf[0]:.1f} … {rf[1]:.1f} | "
                     f"{row['evaluations']} ({row['reference_evaluations']}) | "
                     f"{'pass' if row['passed'] else 'FAIL: ' + '; '.join(row['deviations'])} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Run the study; write results/step_convergence.{json,md,png}; 0 when every case passes."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=1.5, help="[s] order study and short runs")
    ap.add_argument("--long", type=float, default=20.0, help="[s] long runs (0: skip)")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)

    def log(msg):
        print(msg, file=sys.stderr, flush=True)

    c = cp.load(with_visuals=False)
    log("error against step:")
    study = order_study(c, args.duration, log)
    log("defaults against the reference:")
    durations = [args.duration] + ([args.long] if args.long > 0 else [])
    table = acceptance(c, durations, log)
    log("sampled control, held forces, against the reference:")
    sampled = sampled_acceptance(c, durations, log)
    text = report(study, table, args.duration, sampled)
    passed = all(r["passed"] for r in table + sampled)
    io.write_json(args.out / "step_convergence.json", {"order_study": study, "acceptance": table,
                                                       "sampled": sampled, "passed": passed})
    io.write_text(args.out / "step_convergence.md", text)
    plot(study, args.out / "step_convergence.png")
    print(text)
    return 0 if passed else 1


if __name__ == "__main__":
    raise SystemExit(main())
