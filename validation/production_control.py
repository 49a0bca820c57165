"""ADRC under the real crushing load: the observers' disturbance models, the bed model, the
soft start and the closed-side setting at the production point (issue 32).

The production point (356 rpm, the calibrated bed × 1), actuators rated 50 kN and saturating,
1 µm encoders, one sample of delay, the production soft start (0.5 s: the reference starts at
home at rest, the chain at the holding force), 3 s runs, RMS over t ≥ 1 s; the controller
believes the published design. Each case: a control rate, ω_c (ω_o = 4 ω_c), the observer's
disturbance model (constant, or a sinusoid at the gyration: ``observer_harmonics = [1]``) and
the controller's bed model (none, or its own bed × a factor fed forward at the hold the
command acts in: ``bed_feedforward``; 1 is exact here, 0.8 and 1.2 are 20 % off). Every case
gets the linear loop's phase margin and Ms at the machine's κ (validation/adrc_report.py).
The best designs again over 20 s, with the tolerance ÷ 10 (the convergence check), and once
with the paper's hard start.

Writes ``validation/results/production_control.{json,md}``.

    python validation/production_control.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

import crusher_pin as cp
from crusher_pin import io
from crusher_pin.control.trajectory import preset
from crusher_pin.sim.config import DEFAULT_TOLERANCE
from crusher_pin.sim.result import CONVERGENCE_TOLERANCE

sys.path.insert(0, str(Path(__file__).parent))
from adrc_report import machine_kappas, margins  # noqa: E402  (the design check's loop)

RESULTS = Path(__file__).with_name("results")
DOF = ("x", "y", "z", "alpha", "beta", "gamma")
RATING = 5e4  # [N] the production actuators (crusher-pin sizing: 43.6 kN for perfect tracking)
H = [1]
#: (rate [Hz], ω_c / 2π [Hz], harmonics, bed model factor)
CASES = (
    (2000.0, 40.0, None, None), (2000.0, 40.0, H, None), (2000.0, 40.0, None, 1.0),
    (2000.0, 40.0, H, 1.0),
    (2000.0, 60.0, None, 1.0), (2000.0, 60.0, H, 1.0), (2000.0, 60.0, None, 0.8),
    (2000.0, 60.0, None, 1.2), (2000.0, 60.0, H, 0.8),
    (5000.0, 100.0, H, None), (5000.0, 100.0, None, 1.0), (5000.0, 100.0, H, 1.0),
    (10000.0, 160.0, None, None), (10000.0, 160.0, H, None), (10000.0, 160.0, None, 1.0),
    (10000.0, 160.0, H, 1.0),
)
#: the designs run again over 20 s and at the tolerance ÷ 10: 2 kHz within the margins, 10 kHz
BEST = ((2000.0, 60.0, None, 1.0), (10000.0, 160.0, H, 1.0))
TARGETS = {2000.0: None, 5000.0: (50e-6, 100e-6), 10000.0: (10e-6, 25e-6)}  # [m], [rad] RMS


def run(plant, nominal, rate, fc, harmonics, bed, duration=3.0, **extra):
    """One production run; the result."""
    wc = 2 * np.pi * fc
    return cp.simulate("adrc", "crushing", duration, 1e-3, trajectory="production",
                       crusher=plant, model_params=nominal, control_rate=rate,
                       sensing="encoders", control_delay=1, encoder_resolution=1e-6,
                       actuator_limits=True, observer_harmonics=harmonics,
                       bed_feedforward=bed, gains={"omega_c": wc, "omega_o": 4 * wc}, **extra)


def row(case, r, kap) -> dict:
    """The figures of one run, with its loop's margins."""
    rate, fc, harmonics, bed = case
    m = r.metrics()
    wc = 2 * np.pi * fc
    mg = [margins(k, rate, 1, omega_c=wc, omega_o=4 * wc, harmonics=tuple(harmonics or ()),
                  omega=preset("production")[2]) for k in kap]
    return {"rate_hz": rate, "omega_c_hz": fc, "harmonics": harmonics, "bed_model": bed,
            "duration": float(r.t[-1]), "soft_start": r.meta["soft_start"],
            "rms": [m[d]["rms"] for d in DOF], "force_range_n": m["force_range"],
            "peak_force_whole_run_n": m["max_actuator_force"], "css": m["css"],
            "phase_margin_deg": min(x["phase_margin_deg"] for x in mg),
            "ms": max(x["ms"] for x in mg), "wall_time_s": r.meta["wall_time"]}


def label(r: dict) -> str:
    """A case in words."""
    obs = "harmonic" if r["harmonics"] else "constant"
    bed = "no bed model" if r["bed_model"] is None else f"bed model × {r['bed_model']:g}"
    return f"{r['rate_hz'] / 1e3:g} kHz, ω_c 2π·{r['omega_c_hz']:g}, {obs} ESO, {bed}"


def main() -> int:
    """Every case; the result files."""
    nominal = cp.default_parameters()
    plant = cp.build(nominal.replace(effort_limit=RATING))
    kap = machine_kappas(cp.build(nominal))
    rows, t0 = [], time.perf_counter()
    for case in CASES:
        rows.append(row(case, run(plant, nominal, *case), kap))
        r = rows[-1]
        print(f"{label(r)}: x {1e6 * r['rms'][0]:.3g} µm, α {1e6 * r['rms'][3]:.3g} µrad, CSS "
              f"RMS {1e6 * r['css']['rms']:.3g} µm, peak {r['peak_force_whole_run_n'] / 1e3:.1f} "
              f"kN, PM {r['phase_margin_deg']:.0f}°, Ms {r['ms']:.2f} "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)
    long, converged = [], []
    for case in BEST:
        long.append(row(case, run(plant, nominal, *case, duration=20.0), kap))
        ref = run(plant, nominal, *case)
        fine = run(plant, nominal, *case, tolerance=DEFAULT_TOLERANCE / 10)
        converged.append({"case": list(case), "deviations_at_tolerance_over_10": fine.deviations(
            ref, tolerance=CONVERGENCE_TOLERANCE)})
        print(f"20 s {label(long[-1])}: α {1e6 * long[-1]['rms'][3]:.3g} µrad; tolerance / 10: "
              f"{converged[-1]['deviations_at_tolerance_over_10'] or 'within the criterion'}",
              flush=True)
    hard = row(BEST[0], run(plant, nominal, *BEST[0], soft_start=0.0), kap)

    def meets(r, limits):
        return (limits is not None and all(x <= limits[0] for x in r["rms"][:3])
                and all(x <= limits[1] for x in r["rms"][3:]))

    best = {}
    for rate, limits in TARGETS.items():
        mine = [r for r in rows if r["rate_hz"] == rate]
        top = min(mine, key=lambda r: r["rms"][3])
        best[f"{rate:g}"] = {"case": label(top), "rms": top["rms"], "css": top["css"],
                             "target": limits, "meets": meets(top, limits)}
        within = [r for r in mine if r["phase_margin_deg"] >= 40 and r["ms"] <= 1.6]
        if within:
            w = min(within, key=lambda r: r["rms"][3])
            best[f"{rate:g}"].update(within_margins=label(w), within_margins_rms=w["rms"],
                                     within_margins_css=w["css"])
    out = {"rating_n": RATING, "cases": rows, "twenty_seconds": long,
           "convergence": converged, "hard_start": hard, "best": best,
           "forces_within_rating_whole_run": all(
               r["peak_force_whole_run_n"] <= RATING for r in rows + long)}
    io.write_json(RESULTS / "production_control.json", out)
    md = ["# ADRC under the real load: observers, bed model, soft start, closed-side setting",
          "", "Written by `python validation/production_control.py` (its docstring has the "
          "settings). RMS over t ≥ 1 s of 3 s runs; PM and Ms of the linear loop at the "
          "machine's κ (validation/adrc_report.py); CSS: the closed-side setting's deviation "
          "from the reference motion's.", "",
          "| rate | ω_c [2π·Hz] | ESO | bed model | x [µm] | z [µm] | α [µrad] | γ [µrad] | "
          "CSS RMS / max [µm] | forces t ≥ 1 s [kN] | peak, start-up incl. [kN] | PM [°] | "
          "Ms |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows + long + [hard]:
        tag = (" (20 s)" if r in long else " (hard start)" if r is hard else "")
        bed = "—" if r["bed_model"] is None else f"× {r['bed_model']:g}"
        md.append(f"| {r['rate_hz'] / 1e3:g} kHz{tag} | {r['omega_c_hz']:g} | "
                  f"{'harmonic' if r['harmonics'] else 'constant'} | {bed} | "
                  f"{1e6 * r['rms'][0]:.3g} | {1e6 * r['rms'][2]:.3g} | {1e6 * r['rms'][3]:.3g} | "
                  f"{1e6 * r['rms'][5]:.3g} | {1e6 * r['css']['rms']:.3g} / "
                  f"{1e6 * r['css']['max']:.3g} | {r['force_range_n'][0] / 1e3:.1f} … "
                  f"{r['force_range_n'][1] / 1e3:.1f} | {r['peak_force_whole_run_n'] / 1e3:.1f} | "
                  f"{r['phase_margin_deg']:.0f} | {r['ms']:.2f} |")
    md += ["", "Best per rate (smallest α RMS):", ""]
    for rate, b in best.items():
        t = b["target"]
        md.append(f"- {float(rate) / 1e3:g} kHz: {b['case']}: "
                  + ", ".join(f"{n} {1e6 * v:.3g}" for n, v in zip(DOF, b["rms"]))
                  + f" µm / µrad; CSS RMS {1e6 * b['css']['rms']:.3g} µm"
                  + ("" if t is None else f"; target ≤ {1e6 * t[0]:g} µm / {1e6 * t[1]:g} µrad: "
                     + ("met" if b["meets"] else "NOT met"))
                  + (f". Within PM ≥ 40° and Ms ≤ 1.6: {b['within_margins']}, α "
                     f"{1e6 * b['within_margins_rms'][3]:.3g} µrad"
                     if "within_margins" in b else ". No case meets PM ≥ 40° and Ms ≤ 1.6"))
    md += ["", f"Forces within the {RATING / 1e3:g} kN rating over every whole run, start-up "
           f"included: {'yes' if out['forces_within_rating_whole_run'] else 'NO'}; the paper's "
           f"hard start asks {hard['peak_force_whole_run_n'] / 1e3:.1f} kN.", ""]
    for c in converged:
        dev = c["deviations_at_tolerance_over_10"]
        case = dict(zip(("rate_hz", "omega_c_hz", "harmonics", "bed_model"), c["case"]))
        md.append(f"- Tolerance ÷ 10, {label(case)}: "
                  + ("within the engine's convergence criterion" if not dev else
                     "outside it: " + "; ".join(dev)))
    io.write_text(RESULTS / "production_control.md", "\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
