"""ADRC under the real crushing load with the constant and the harmonic disturbance model.

The production point (356 rpm, the calibrated bed × 1), actuators rated 50 kN and saturating,
1 µm encoders, one sample of delay, 3 s runs, RMS over t ≥ 1 s; the controller believes the
published design. At 2 kHz (ω_c = 2π·40 rad/s) and 10 kHz (ω_c = 2π·160), ω_o = 4 ω_c, with
``observer_harmonics`` None and [1]; the 10 kHz harmonic run again with the engine's tolerance
÷ 10 (the convergence check). Writes ``validation/results/harmonic_eso.{json,md}``.

    python validation/harmonic_eso.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

import crusher_pin as cp
from crusher_pin import io
from crusher_pin.sim.config import DEFAULT_TOLERANCE
from crusher_pin.sim.result import CONVERGENCE_TOLERANCE

RESULTS = Path(__file__).with_name("results")
CASES = ((2000.0, 40.0), (10000.0, 160.0))  # (rate [Hz], ω_c / 2π [Hz])
DOF = ("x", "y", "z", "alpha", "beta", "gamma")


def run(plant, nominal, rate: float, fc: float, harmonics, tolerance=None):
    """One 3 s production run; the result."""
    wc = 2 * np.pi * fc
    extra = {} if tolerance is None else {"tolerance": tolerance}
    return cp.simulate("adrc", "crushing", 3.0, trajectory="production", crusher=plant,
                       model_params=nominal, control_rate=rate, sensing="encoders",
                       control_delay=1, encoder_resolution=1e-6, actuator_limits=True,
                       observer_harmonics=harmonics,
                       gains={"omega_c": wc, "omega_o": 4 * wc}, **extra)


def main() -> int:
    """Every case; the result files."""
    nominal = cp.default_parameters()
    plant = cp.build(nominal.replace(effort_limit=5e4))
    rows = []
    for rate, fc in CASES:
        for harmonics in (None, [1]):
            m = run(plant, nominal, rate, fc, harmonics).metrics()
            rows.append({"rate_hz": rate, "omega_c_hz": fc, "harmonics": harmonics,
                         "rms": [m[d]["rms"] for d in DOF], "force_range_n": m["force_range"]})
            print(f"{rate:g} Hz, harmonics {harmonics}: x {1e6 * rows[-1]['rms'][0]:.3g} µm, "
                  f"α {1e6 * rows[-1]['rms'][3]:.3g} µrad", flush=True)
    ref = run(plant, nominal, 10000.0, 160.0, [1])
    fine = run(plant, nominal, 10000.0, 160.0, [1], tolerance=DEFAULT_TOLERANCE / 10)
    out = {"cases": rows, "convergence_10khz_harmonic": {
        "deviations_at_tolerance_over_10": fine.deviations(ref, tolerance=CONVERGENCE_TOLERANCE)}}
    io.write_text(RESULTS / "harmonic_eso.json", json.dumps(out, indent=2) + "\n")
    md = ["# ADRC under the real load: constant and harmonic observer", "",
          "Written by `python validation/harmonic_eso.py` (its docstring has the settings).", "",
          "| rate [Hz] | ω_c [2π·Hz] | harmonics | x [µm] | α [µrad] | forces [kN] |",
          "|---|---|---|---|---|---|"]
    md += [f"| {r['rate_hz']:g} | {r['omega_c_hz']:g} | {r['harmonics']} | "
           f"{1e6 * r['rms'][0]:.3g} | {1e6 * r['rms'][3]:.3g} | "
           f"{r['force_range_n'][0] / 1e3:.1f} … {r['force_range_n'][1] / 1e3:.1f} |" for r in rows]
    dev = out["convergence_10khz_harmonic"]["deviations_at_tolerance_over_10"]
    quoted = [d for d in dev if d.split()[0] in ("x", "alpha")]
    md += ["", "10 kHz harmonic run with the tolerance ÷ 10: " + (
        "within the engine's convergence criterion." if not dev else
        "outside the criterion: " + "; ".join(dev) + ". The x and α RMS quoted above "
        + ("move too." if quoted else "are within it; the other figures (the maxima of "
           "µm-level coordinates and the peak force, ~2 %) are not converged at this "
           "tolerance and are given to two digits at most."))]
    io.write_text(RESULTS / "harmonic_eso.md", "\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
