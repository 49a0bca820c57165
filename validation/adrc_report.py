"""ADRC as a digital controller: the linear design check and the controller issue's targets.

1. **Design** (a linear design check of the frozen, linearised machine, not a proof for the
   nonlinear one): with scalar gains the same on every
   coordinate, the model's cancellation leaves Ẍ = K·u + f per coordinate in the eigenbasis of
   K = M⁻¹·M̂ (M the machine's task-space mass matrix, M̂ the controller's). Each eigenvalue κ
   gives one scalar loop: the exact ZOH plant, the current-form ESO, the law u = a₀ − f̂ and the
   delay line. Its spectral radius ρ < 1 is the linear loop's stability; the script reports ρ
   at the machine's κ for each rate and the κ range where ρ < 1; and the loop broken at the
   command: phase margin, peak sensitivity Ms and delay margin, the phase margin with one
   more sample of delay the observer does not know, and the slowest force lag that keeps the
   loop stable; at 2 kHz, which gains keep PM >= 40° and Ms <= 1.6.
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
from crusher_pin.control.chain import ExtendedStateObserver, current_gains, transition
from crusher_pin.control.laws.adrc import OMEGA_C, OMEGA_O
from crusher_pin.control.trajectory import preset

RESULTS = Path(__file__).with_name("results")
DOF = ("x", "y", "z", "alpha", "beta", "gamma")
RATES = (500.0, 1000.0, 2000.0, 5000.0, 10000.0, 20000.0)
PM_MIN, MS_MAX = 40.0, 1.6  # [deg], [-] the margins a design should keep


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


def open_loop(kappa: float, rate: float, delay: int, omega_c: float = OMEGA_C,
              omega_o: float = OMEGA_O, extra_delay: int = 0, lag_hz: float | None = None,
              harmonics=(), omega: float | None = None):
    """(A, B, C, D) of the scalar loop broken at the command: input w the command entering
    the delay line, output y the command the controller computes; the loop closes with
    w = y. The plant gets the command ``delay + extra_delay`` samples late, through a force
    lag τ̇ = 2π·f_a·(τ_cmd − τ) (``lag_hz`` f_a, None: none), discretised exactly with the
    plant; the observer knows only the ``delay`` and no lag. ``harmonics`` of the gyration
    ``omega`` [rad/s]: the observer with the harmonic disturbance model (f̂ = d̂₀ + Σ ĥ_k)."""
    from scipy.linalg import expm

    T = 1.0 / rate
    eso = ExtendedStateObserver(rate, omega_o, n=1, harmonics=harmonics, omega=omega)
    Phi, Gamma, L, fvec = eso.Phi, eso.Gamma, eso.L, eso.disturbance_weights
    nz = eso.size
    kp, kd = omega_c**2, 2.0 * omega_c
    q = delay + extra_delay + 1  # the commands c_k … c_{k−d−e}
    if lag_hz is None:  # plant (p, v) under a held acceleration κ·a
        Ap = np.array([[0.0, 1.0], [0.0, 0.0]])
        Bp = np.array([0.0, kappa])
    else:  # plant and lag (p, v, λ), λ̇ = ω_a·(a − λ)
        wa = 2 * np.pi * lag_hz
        Ap = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, kappa], [0.0, 0.0, -wa]])
        Bp = np.array([0.0, 0.0, wa])
    m = len(Ap)
    M = np.zeros((m + 1, m + 1))
    M[:m, :m], M[:m, m] = Ap * T, Bp * T
    E = expm(M)
    Pd, Gd = E[:m, :m], E[:m, m]
    n = m + nz + q

    def step(s: np.ndarray, w: float):
        x, z, c = s[:m], s[m:m + nz], s[m + nz:]
        x1 = Pd @ x + Gd * c[-1]  # what acts on the plant: the oldest command
        known = c[delay]  # what the observer believes acted
        zbar = Phi @ z + Gamma * known
        z1 = zbar + L * (x1[0] - zbar[0])
        y = -kp * z1[0] - kd * z1[1] - fvec @ z1
        return np.concatenate([x1, z1, [w], c[:-1]]), y

    cols = [step(e, 0.0) for e in np.eye(n)]
    A = np.column_stack([c[0] for c in cols])
    Cm = np.array([c[1] for c in cols])
    Bw, Dw = step(np.zeros(n), 1.0)
    return A, Bw, Cm, Dw


def margins(kappa: float, rate: float, delay: int, **kw) -> dict:
    """Phase margin [deg], peak sensitivity Ms = max |1/(1 + L)| and delay margin [s] of the
    loop of :func:`open_loop` (L = −G, G the frequency response from w to y on the unit
    circle up to Nyquist), at its lowest gain crossover."""
    A, B, C, D = open_loop(kappa, rate, delay, **kw)
    theta = np.geomspace(1e-5, np.pi, 20000)
    eye = np.eye(len(A))
    G = np.array([C @ np.linalg.solve(np.exp(1j * t) * eye - A, B) + D for t in theta])
    Lf = -G
    mag = np.abs(Lf)
    cross = np.flatnonzero((mag[:-1] >= 1.0) & (mag[1:] < 1.0))
    ms = float(np.max(1.0 / np.abs(1.0 + Lf)))
    if not len(cross):
        return {"phase_margin_deg": float("nan"), "delay_margin_s": float("nan"),
                "crossover_hz": float("nan"), "ms": ms}
    k = cross[0]
    pm = 180.0 + np.degrees(np.angle(Lf[k]))
    pm = (pm + 180.0) % 360.0 - 180.0
    w_gc = theta[k] * rate
    return {"phase_margin_deg": float(pm), "delay_margin_s": float(np.radians(pm) / w_gc),
            "crossover_hz": float(w_gc / (2 * np.pi)), "ms": ms}


def closed_radius(kappa: float, rate: float, delay: int, **kw) -> float:
    """Spectral radius of the closed loop of :func:`open_loop` (w = y)."""
    A, B, C, D = open_loop(kappa, rate, delay, **kw)
    return float(np.abs(np.linalg.eigvals(A + np.outer(B, C) / (1.0 - D))).max())


def min_lag_bandwidth(kappa: float, rate: float, delay: int, **kw) -> float:
    """[Hz] the slowest force lag f_a that keeps the loop stable (bisection in log f_a)."""
    lo, hi = 1.0, 1e5
    if closed_radius(kappa, rate, delay, lag_hz=hi, **kw) >= 1.0:
        return float("nan")
    for _ in range(40):
        mid = np.sqrt(lo * hi)
        if closed_radius(kappa, rate, delay, lag_hz=mid, **kw) < 1.0:
            hi = mid
        else:
            lo = mid
    return float(hi)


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


def gain_grid(kap, delay: int, fcs, ratios=(3.0, 4.0, 6.0), **observer) -> list[dict]:
    """At 2 kHz, each (ω_c = 2π·fc, ω_o = ratio·ω_c): the smaller phase margin and larger Ms
    over the machine's κ, and whether they meet PM >= 40° and Ms <= 1.6 (``observer``: the
    harmonic model's settings of :func:`open_loop`)."""
    rows = []
    for fc in fcs:
        for ratio in ratios:
            m = [margins(k, 2000.0, delay, omega_c=2 * np.pi * fc,
                         omega_o=ratio * 2 * np.pi * fc, **observer) for k in kap]
            pm = min(x["phase_margin_deg"] for x in m)
            ms = max(x["ms"] for x in m)
            rows.append({"omega_c_hz": fc, "omega_o_over_omega_c": ratio,
                         "phase_margin_deg": pm, "ms": ms,
                         "meets": bool(pm >= PM_MIN and ms <= MS_MAX)})
    return rows


def design(c: cp.Crusher, delay: int = 1) -> dict:
    """Part 1 of the module docstring."""
    kap = machine_kappas(c)
    rows = []
    for rate in RATES:
        lo, hi = kappa_range(rate, delay, around=float(kap.mean()))
        rho = [radius(k, rate, delay) for k in kap]
        worst = min((margins(k, rate, delay) for k in kap),
                    key=lambda m: (np.nan_to_num(m["phase_margin_deg"], nan=-1e9)))
        rows.append({"rate": rate, "rho_at_machine": rho, "stable_at_kappa_1": radius(
                         1.0, rate, delay) < 1.0,
                     "decay_rate": -rate * float(np.log(max(rho))),
                     "kappa_stable": [lo, hi],
                     "eso_pole": float(np.exp(-OMEGA_O / rate)),
                     "margins": worst,  # the machine's κ with the smaller phase margin
                     "phase_margin_extra_sample_deg": min(
                         margins(k, rate, delay, extra_delay=1)["phase_margin_deg"]
                         for k in kap),
                     "min_lag_hz": max(min_lag_bandwidth(k, rate, delay) for k in kap)})
    # at 2 kHz: which (ω_c, ω_o/ω_c) meet PM >= 40° and Ms <= 1.6; the same at 356 rpm with the
    # harmonic observer (observer_harmonics [1])
    gains = gain_grid(kap, delay, (20.0, 30.0, 40.0, 60.0))
    harmonic = gain_grid(kap, delay, (20.0, 30.0, 40.0, 60.0, 80.0), harmonics=(1,),
                         omega=preset("production")[2])
    return {"omega_c": OMEGA_C, "omega_o": OMEGA_O, "delay": delay,
            "machine_kappa": kap.tolist(), "rates": rows, "gains_2khz": gains,
            "gains_2khz_harmonic_production": harmonic,
            "margin_spec": {"phase_margin_deg": PM_MIN, "ms": MS_MAX}}


def targets(c: cp.Crusher, duration: float) -> dict:
    """Part 2 of the module docstring: RMS errors [m, rad], force ranges [N] and costs."""
    chain = dict(control_rate=2000.0, sensing="encoders", encoder_resolution=1e-6, control_delay=1)
    cases = {"robust_continuous_ideal": ("robust", {}),
             "adrc": ("adrc", chain), "robust": ("robust", chain), "ctc": ("ctc", chain),
             "adrc_actuator_limits": ("adrc", {**chain, "actuator_limits": True}),
             "adrc_soft_start": ("adrc", {**chain, "actuator_limits": True, "soft_start": 0.5})}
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
    s = out["adrc_soft_start"]  # the soft start: within the rating from t = 0, as accurate
    out["soft_start_meets"] = {
        "within_rating_whole_run": s["peak_force_whole_run"] <= c.params.effort_limit,
        "position_5um": all(x <= 5e-6 for x in s["rms"][:3]),
        "orientation_5urad": all(x <= 5e-6 for x in s["rms"][3:])}
    return out


def _gains_table(rows: list[dict]) -> list[str]:
    """The Markdown table of a gain grid's margins."""
    return ["| ω_c [2π·Hz] | ω_o/ω_c | PM [deg] | Ms | meets |", "|---|---|---|---|---|"] + [
        f"| {g['omega_c_hz']:g} | {g['omega_o_over_omega_c']:g} | {g['phase_margin_deg']:.1f} | "
        f"{g['ms']:.2f} | {'yes' if g['meets'] else 'no'} |" for g in rows]


def markdown(res: dict) -> str:
    """The report as Markdown."""
    d = res["design"]
    lines = ["# ADRC as a digital controller", "",
             "Written by `python validation/adrc_report.py`.", "",
             f"## Design (a linear design check, not a proof): ω_c = {d['omega_c']:.1f} rad/s, "
             f"ω_o = {d['omega_o']:.1f} rad/s, delay {d['delay']} sample", "",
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
    lines += ["", "Margins of the loop broken at the command (the machine's κ with the smaller "
              "phase margin; delay margin in ms; PM with one unknown extra sample; the slowest "
              "stable force lag):", "",
              "| rate [Hz] | PM [deg] | Ms | delay margin [ms] | crossover [Hz] | PM, +1 sample "
              "[deg] | slowest force lag [Hz] |", "|---|---|---|---|---|---|---|"]
    for r in d["rates"]:
        m = r["margins"]
        lines.append(f"| {r['rate']:g} | {m['phase_margin_deg']:.1f} | {m['ms']:.2f} | "
                     f"{1e3 * m['delay_margin_s']:.2f} | {m['crossover_hz']:.1f} | "
                     f"{r['phase_margin_extra_sample_deg']:.1f} | {r['min_lag_hz']:.0f} |")
    lines += ["", "Gains at 2 kHz against PM >= 40° and Ms <= 1.6:", "",
              *_gains_table(d["gains_2khz"]),
              "", "The same at 2 kHz with the harmonic observer (a sinusoid at the 356 rpm "
              "gyration in the disturbance model, `observer_harmonics = [1]`):", "",
              *_gains_table(d["gains_2khz_harmonic_production"])]
    lines += ["", "## Targets (measured): 20 s `disturbed`, 2 kHz, 1 µm encoders, one sample "
              "of delay", "",
              "| run | x [µm] | y | z | α [µrad] | β | γ | force range t ≥ 1 s [N] | peak whole run [N] "
              "| cost × continuous |", "|---|---|---|---|---|---|---|---|---|---|"]
    for name, v in res["targets"].items():
        if name in ("adrc_meets", "soft_start_meets"):
            continue
        if "failed" in v:
            lines.append(f"| {name} | failed: {v['failed']} |||||||||")
            continue
        e = [f"{1e6 * x:.3g}" for x in v["rms"]]
        lines.append(f"| {name} | " + " | ".join(e) + f" | {v['force_range'][0]:.0f} … "
                     f"{v['force_range'][1]:.0f} | {v['peak_force_whole_run']:.0f} | "
                     f"{v['cost_vs_continuous']:.2f} |")
    lines += ["", "Targets met by ADRC: " + ", ".join(
        f"{k} {'yes' if v else 'NO'}" for k, v in res["targets"]["adrc_meets"].items()), "",
              "With the soft start (0.5 s, `adrc_soft_start`): " + ", ".join(
                  f"{k} {'yes' if v else 'NO'}"
                  for k, v in res["targets"]["soft_start_meets"].items()), ""]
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
