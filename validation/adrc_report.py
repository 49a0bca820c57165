"""ADRC as a digital controller: the linear design check and the controller issue's targets.

1. **Design** (what is proved, for the linearised machine): with scalar gains the same on every
   coordinate, the model's cancellation leaves Ẍ = K·u + f per coordinate in the eigenbasis of
   K = M⁻¹·M̂ (M the machine's task-space mass matrix, M̂ the controller's). Each eigenvalue κ
   gives one scalar loop: the exact ZOH plant, the current-form ESO, the law u = a₀ − f̂ and the
   delay line. Its spectral radius ρ < 1 is the linear loop's stability; the script reports ρ
   at the machine's κ for each rate and the κ range where ρ < 1.
2. **Targets** (measured): 20 s disturbed runs at 2 kHz, 1 µm encoders, one sample of delay —
   ADRC against the robust law and CTC at the same settings and the robust law in continuous
   time on the exact state; the cost of each run against the continuous one (same process).

Writes ``validation/results/adrc_report.{json,md}``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import crusher_pin as cp
from crusher_pin import io
from crusher_pin.control.chain import current_gains, transition
from crusher_pin.control.laws.adrc import OMEGA_C, OMEGA_O

RESULTS = Path(__file__).with_name("results")
DOF = ("x", "y", "z", "alpha", "beta", "gamma")
RATES = (500.0, 1000.0, 2000.0, 5000.0, 10000.0, 20000.0)


def loop_matrix(kappa: float, rate: float, delay: int, omega_c: float = OMEGA_C,
                omega_o: float = OMEGA_O) -> np.ndarray:
    """One sample period of the linear scalar loop (plant p, v; ESO ẑ; commands c_k … c_{k-d})
    as a matrix: ẍ = κ·a + f (f constant, it does not enter stability), a_k = c_{k-d}."""
    T = 1.0 / rate
    Phi, Gamma = transition(T)
    L = current_gains(omega_o, T)
    kp, kd = omega_c**2, 2.0 * omega_c
    n = 5 + delay + 1

    def step(s: np.ndarray) -> np.ndarray:
        p, v, z, c = s[0], s[1], s[2:5], s[5:]
        a = c[-1]  # the command of d samples ago acts now
        p1, v1 = p + T * v + 0.5 * T * T * kappa * a, v + T * kappa * a
        zbar = Phi @ z + Gamma * a
        z1 = zbar + L * (p1 - zbar[0])
        c_new = -kp * z1[0] - kd * z1[1] - z1[2]
        return np.concatenate([[p1, v1], z1, [c_new], c[:-1]])

    return np.column_stack([step(e) for e in np.eye(n)])


def radius(kappa: float, rate: float, delay: int) -> float:
    """Spectral radius of :func:`loop_matrix`."""
    return float(np.abs(np.linalg.eigvals(loop_matrix(kappa, rate, delay))).max())


def kappa_range(rate: float, delay: int, around: float = 1.0) -> tuple[float, float]:
    """The interval of input-gain ratios κ containing ``around`` where the linear loop is
    stable (ρ < 1), on a grid of 0.005 in log κ from 0.05 to 20 (NaN: unstable there)."""
    grid = np.exp(np.arange(np.log(0.05), np.log(20.0), 0.005))
    ok = np.array([radius(k, rate, delay) < 1.0 for k in grid])
    i = int(np.argmin(np.abs(grid - around)))
    if not ok[i]:
        return (float("nan"), float("nan"))
    lo, hi = i, i
    while lo > 0 and ok[lo - 1]:
        lo -= 1
    while hi < len(grid) - 1 and ok[hi + 1]:
        hi += 1
    return float(grid[lo]), float(grid[hi])


def machine_kappas(c: cp.Crusher) -> np.ndarray:
    """Eigenvalues of M⁻¹·M̂ along the gyration: the machine's M (nominal, with legs) and the
    controller's M̂ of the `disturbed` scenario (0.8 × mantle, no legs), min and max over 64
    poses of the reference."""
    traj = cp.PrecessionTrajectory(params=c.params)
    truth = cp.LagrangeModel(c.params)
    model = cp.LagrangeModel(c.params.scaled(mantle=0.8, legs=0.0))
    X = traj(np.linspace(0.0, 1.0, 64, endpoint=False))[0]
    k = np.array([np.linalg.eigvals(np.linalg.solve(truth.mass_matrix(x), model.mass_matrix(x))).real
                  for x in X])
    return np.array([k.min(), k.max()])


def design(c: cp.Crusher, delay: int = 1) -> dict:
    """Part 1 of the module docstring."""
    kap = machine_kappas(c)
    rows = []
    for rate in RATES:
        lo, hi = kappa_range(rate, delay, around=float(kap.mean()))
        rho = [radius(k, rate, delay) for k in kap]
        rows.append({"rate": rate, "rho_at_machine": rho, "stable_at_kappa_1": radius(
                         1.0, rate, delay) < 1.0,
                     "decay_rate": -rate * float(np.log(max(rho))),
                     "kappa_stable": [lo, hi],
                     "eso_pole": float(np.exp(-OMEGA_O / rate))})
    return {"omega_c": OMEGA_C, "omega_o": OMEGA_O, "delay": delay,
            "machine_kappa": kap.tolist(), "rates": rows}


def targets(c: cp.Crusher, duration: float) -> dict:
    """Part 2 of the module docstring: RMS errors [m, rad], force ranges [N] and costs."""
    chain = dict(control_rate=2000.0, sensing="encoders", encoder_resolution=1e-6, control_delay=1)
    cases = {"robust_continuous_ideal": ("robust", {}),
             "adrc": ("adrc", chain), "robust": ("robust", chain), "ctc": ("ctc", chain),
             "adrc_actuator_limits": ("adrc", {**chain, "actuator_limits": True})}
    out = {}
    for name, (ctrl, kw) in cases.items():
        t0 = time.perf_counter()
        try:
            r = cp.simulate(ctrl, "disturbed", duration, crusher=c, **kw)
        except cp.CrusherError as exc:
            out[name] = {"controller": ctrl, "settings": kw, "failed": str(exc)}
            continue
        wall = time.perf_counter() - t0
        m = r.metrics()
        out[name] = {"controller": ctrl, "settings": kw, "rms": [m[d]["rms"] for d in DOF],
                     "force_range": m["force_range"], "peak_force_whole_run": m["max_actuator_force"],
                     "wall_time": wall, "plant_evaluations": r.meta["plant_evaluations"],
                     "estimation_rms": ([m["estimation"][d]["rms"] for d in DOF]
                                        if "estimation" in m else None)}
    base = out["robust_continuous_ideal"]["wall_time"]
    for v in out.values():
        if "wall_time" in v:
            v["cost_vs_continuous"] = v["wall_time"] / base
    a = out["adrc"]
    out["adrc_meets"] = {
        "position_5um": all(x <= 5e-6 for x in a["rms"][:3]),
        "orientation_5urad": all(x <= 5e-6 for x in a["rms"][3:]),
        "within_rating_t_ge_1s": max(abs(f) for f in a["force_range"]) <= c.params.effort_limit,
        "better_than_robust_same_settings": all(
            x < y for x, y in zip(a["rms"], out["robust"].get("rms", [np.inf] * 6))),
        "z_better_than_paper_robust_continuous": a["rms"][2] < out["robust_continuous_ideal"]["rms"][2],
        "cost_at_most_2x_continuous": a["cost_vs_continuous"] <= 2.0}
    return out


def markdown(res: dict) -> str:
    """The report as Markdown."""
    d = res["design"]
    lines = ["# ADRC as a digital controller", "",
             "Written by `python validation/adrc_report.py`.", "",
             f"## Design (linear, proved): ω_c = {d['omega_c']:.1f} rad/s, ω_o = {d['omega_o']:.1f} "
             f"rad/s, delay {d['delay']} sample", "",
             f"Input-gain ratios of the machine (eigenvalues of M⁻¹·M̂ along the gyration, "
             f"`disturbed` model): κ = {d['machine_kappa'][0]:.3f} … {d['machine_kappa'][1]:.3f}.", "",
             "| rate [Hz] | ESO pole exp(−ω_o·T) | ρ at the machine's κ (min … max) | slowest decay "
             "[1/s] | stable for κ in | stable at κ = 1 |",
             "|---|---|---|---|---|---|"]
    for r in d["rates"]:
        lo, hi = r["kappa_stable"]
        lines.append(f"| {r['rate']:g} | {r['eso_pole']:.4f} | {min(r['rho_at_machine']):.4f} … "
                     f"{max(r['rho_at_machine']):.4f} | {r['decay_rate']:.3g} | [{lo:.3g}, "
                     f"{hi:.3g}] | {'yes' if r['stable_at_kappa_1'] else 'NO'} |")
    lines += ["", "## Targets (measured): 20 s `disturbed`, 2 kHz, 1 µm encoders, one sample "
              "of delay", "",
              "| run | x [µm] | y | z | α [µrad] | β | γ | force range t ≥ 1 s [N] | peak whole run [N] "
              "| cost × continuous |", "|---|---|---|---|---|---|---|---|---|---|"]
    for name, v in res["targets"].items():
        if name == "adrc_meets":
            continue
        if "failed" in v:
            lines.append(f"| {name} | failed: {v['failed']} |||||||||")
            continue
        e = [f"{1e6 * x:.3g}" for x in v["rms"]]
        lines.append(f"| {name} | " + " | ".join(e) + f" | {v['force_range'][0]:.0f} … "
                     f"{v['force_range'][1]:.0f} | {v['peak_force_whole_run']:.0f} | "
                     f"{v['cost_vs_continuous']:.2f} |")
    lines += ["", "Targets met by ADRC: " + ", ".join(
        f"{k} {'yes' if v else 'NO'}" for k, v in res["targets"]["adrc_meets"].items()), ""]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Run both parts and write the report."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    c = cp.load(with_visuals=False)
    res = {"design": design(c), "targets": targets(c, args.duration)}
    io.write_json(args.out / "adrc_report.json", res)
    io.write_text(args.out / "adrc_report.md", markdown(res))
    print(markdown(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
