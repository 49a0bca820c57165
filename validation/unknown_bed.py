"""The bed nobody knows (docs/crushing.md, issue 47): the production point (356 rpm, 1 µm leg
encoders, one sample of delay, ADRC with each rate's design of validation/production_control.py,
the controller starting with the calibrated bed's model fed forward) while the plant's bed
moves, with the bed's factor learnt online (``bed_estimator = "rls"``) and without.

The legs are rated 65 kN (CHOSEN: 1.3 × the 43.6 kN that perfect tracking asks at the
calibrated bed, with ~15 % margin); on the 50 kN legs a bed 30 % stronger saturates them.

1. **The hidden bed**: 20 s on a seeded ±30 % walk none of the choices were made on (seed
   2026; the estimator's memory was chosen on seed 1, the study uses seed 11), at 2 and
   10 kHz, without and with the estimator, the CSS loop holding the nominal CSS in the runs
   with it; the exact bed (no profile) beside them. Pose RMS over t >= 1 s, the CSS's
   deviation from its setpoint, the legs' peak force, the estimate's error.
2. **Steps**: the bed ±30 % at 2 s, 2 kHz: when the estimate is within 5 % for good, the
   peak error the step leaves, the RMS over the 2 s after it and over the last second.
3. **A constant bed**: 20 s, 2 kHz: how far the estimate wanders.
4. **A product change**: the CSS setpoint ±2 mm in 2 s at 2 s (50 kN legs, the calibrated
   bed): the CSS's largest deviation from the setpoint, when it is within 10 µm of the new
   one, the legs' peak force.
5. **Margins**: the linearised loop (:func:`crusher_pin.sim.sampled_loop.adrc_loop`) at 2, 5
   and 10 kHz with and without the estimator, its regressor frozen at the bed's wrench at
   six poses of the gyration: the worst phase margin and Ms.
6. **Converged**: the hidden-bed run at 2 kHz with the estimator again at the plant's
   tolerance ÷ 10.
8. **Choices** (what the CHOSEN values were chosen against): the harmonic observer's margins
   at 10 kHz, the RLS memory (50 and 20 ms) and the compensator's learning time (30 … 100 ms)
   on 8 s of a ±30 % walk at 2 kHz, the CSS's slope ∂CSS/∂z.
7. **Wear**: the concave worn 2 mm over a 20 s run at 2 kHz (the calibrated bed), without an
   estimator and with the factor learnt and the CSS loop on: the plant's CSS against the
   setpoint at the end, what the estimator makes of the worn bed, the pose RMS.

Writes ``validation/results/unknown_bed.{json,md,png}`` (the figure: the study
``crushing_unknown_bed``'s tilt RMS per profile and rate, and the hidden run's estimate).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import crusher_pin as cp
from crusher_pin import io
from crusher_pin.reports import host

RESULTS = Path(__file__).resolve().parent / "results"
RATING = 6.5e4  # [N] CHOSEN (the module docstring)
HIDDEN = {"kind": "walk", "seed": 2026}
#: (rate [Hz], ω_c / 2π [Hz], observer harmonics): validation/production_control.py's designs,
#: the constant observer (the harmonic one at 10 kHz misses the margins: PM 38.7°, Ms 2.40)
DESIGNS = {2000.0: (60.0, None), 5000.0: (100.0, None), 10000.0: (160.0, None)}
TARGETS = {2000.0: (50e-6, 50e-6), 10000.0: (10e-6, 25e-6)}  # [m], [rad] RMS (issue 47)
CSS0 = 0.05513  # [m] the production point's nominal CSS (55.13 mm, crusher-pin simulate)


def run(rate: float, duration: float, rating: float = RATING, **extra):
    """One production run at ``rate`` [Hz] with its design."""
    fc, harmonics = DESIGNS[rate]
    nominal = cp.default_parameters()
    plant = cp.build(nominal.replace(effort_limit=rating))
    wc = 2 * np.pi * fc
    kw = dict(trajectory="production", crusher=plant, model_params=nominal, control_rate=rate,
              sensing="encoders", control_delay=1, encoder_resolution=1e-6,
              actuator_limits=True, bed_feedforward=1.0,
              gains={"omega_c": wc, "omega_o": 4 * wc}, **extra)
    if harmonics:
        kw["observer_harmonics"] = harmonics
    return cp.simulate("adrc", "crushing", duration, 1e-3, **kw)


def figures(r, t_from: float = 1.0) -> dict:
    """The run's pose RMS, CSS, forces and estimate figures over t >= t_from."""
    m = r.metrics(t_from)
    out = {d: m[d]["rms"] for d in ("x", "y", "z", "alpha", "beta", "gamma")}
    out.update(peak_force_n=float(np.abs(r.tau).max()), css_rms_m=m["css"]["rms"],
               css_max_m=m["css"]["max"])
    if "setpoint_rms" in m["css"]:
        out.update(css_setpoint_rms_m=m["css"]["setpoint_rms"],
                   css_setpoint_max_m=m["css"]["setpoint_max"])
    if "bed_factor" in m:
        out.update(bed_error_rms=m["bed_factor"]["rms_error"],
                   bed_error_max=m["bed_factor"]["max_error"])
    return out


def hidden(duration: float = 20.0) -> list[dict]:
    """Part 1."""
    out = []
    for rate in (2000.0, 10000.0):
        for case, extra in (("exact bed", {}),
                            ("hidden walk, no estimator", {"bed_profile": HIDDEN}),
                            ("hidden walk, rls + CSS loop",
                             {"bed_profile": HIDDEN, "bed_estimator": "rls",
                              "css_setpoint": CSS0}),
                            ("hidden walk, repetitive + CSS loop",
                             {"bed_profile": HIDDEN, "bed_estimator": "repetitive",
                              "css_setpoint": CSS0})):
            t0 = time.perf_counter()
            r = run(rate, duration, **extra)
            row = {"rate": rate, "case": case, **figures(r), "wall_s": time.perf_counter() - t0}
            if r.bed_factor is not None:
                row["series"] = {"t": r.t[::50].tolist(),
                                 "true": r.bed_factor[::50, 0].tolist(),
                                 "estimate": r.bed_factor[::50, 1].tolist()}
            print({k: v for k, v in row.items() if k != "series"}, flush=True)
            out.append(row)
    return out


def steps(duration: float = 5.0, at: float = 2.0) -> list[dict]:
    """Part 2."""
    out = []
    for size, estimator in ((0.3, "rls"), (-0.3, "rls"), (0.3, "repetitive"),
                            (-0.3, "repetitive")):
        prof = [(0.0, 1.0), (at, 1.0), (at + 1e-3, 1.0 + size)]
        r = run(2000.0, duration, bed_profile=prof, bed_estimator=estimator)
        last = None
        if r.bed_factor is not None:  # the factor's estimate
            off = np.abs(r.bed_factor[:, 1] / r.bed_factor[:, 0] - 1) > 0.05
            last = float(r.t[off & (r.t >= at)][-1]) if (off & (r.t >= at)).any() else at
        after = (r.t >= at) & (r.t <= at + 2.0)
        err = r.error
        row = {"size": size, "estimator": estimator,
               "within_5_percent_s": None if last is None else last - at,
               "peak_alpha_rad": float(np.abs(err[after, 3]).max()),
               "peak_x_m": float(np.abs(err[after, 0]).max()),
               "rms_2s": {d: float(np.sqrt(np.mean(err[after, i] ** 2)))
                          for i, d in enumerate(("x", "y", "z", "alpha", "beta", "gamma"))},
               "rms_last_s": figures(r, duration - 1.0)}
        print(row, flush=True)
        out.append(row)
    return out


def constant(duration: float = 20.0) -> dict:
    """Part 3."""
    r = run(2000.0, duration, bed_estimator="rls")
    sel = r.t >= 1.0
    out = {"duration_s": duration, "max_wander": float(np.abs(r.bed_factor[sel, 1] - 1).max()),
           "final": float(r.bed_factor[-1, 1]), **figures(r)}
    print(out, flush=True)
    return out


def product_change(duration: float = 6.0, at: float = 2.0, ramp: float = 2.0) -> list[dict]:
    """Part 4."""
    out = []
    for change in (2e-3, -2e-3):
        sp = [(0.0, CSS0), (at, CSS0), (at + ramp, CSS0 + change)]
        r = run(2000.0, duration, rating=5e4, css_setpoint=sp)
        dev = np.abs(r.css[:, 0] - r.css_loop[:, 0])
        off = (dev > 10e-6) & (r.t >= at + ramp)
        settled = float(r.t[off][-1]) - (at + ramp) if off.any() else 0.0
        row = {"change_m": change, "ramp_s": ramp, "settled_after_ramp_s": max(settled, 0.0),
               "max_deviation_m": float(dev[r.t >= 1.0].max()),
               "peak_force_n": float(np.abs(r.tau).max()), "rating_n": 5e4,
               "height_offset_m": float(r.css_loop[-1, 1])}
        print(row, flush=True)
        out.append(row)
    return out


def margins() -> list[dict]:
    """Part 5."""
    from crusher_pin.control.chain.bed_estimator import BedFactorRLS, EstimatorParameters
    from crusher_pin.sim.sampled_loop import adrc_loop
    from crusher_pin.sim.setup import material_load, reference_and_controller, resolve_config

    c = cp.load(with_visuals=False)
    out = []
    from crusher_pin.control.chain.bed_estimator import HarmonicCompensator
    from crusher_pin.control.chain.observer import ExtendedStateObserver

    memory = EstimatorParameters().memory_s
    for rate, (fc, harmonics) in DESIGNS.items():
        cfg = resolve_config(controller="adrc", scenario="crushing", trajectory="production",
                             duration=2.0, control_rate=rate, sensing="encoders",
                             bed_feedforward=1.0)
        traj, _ = reference_and_controller(cfg, c)
        bed = material_load(cfg, c, traj)
        wc = 2 * np.pi * fc
        weights = BedFactorRLS(rate, length_scale=c.params.mantle_radius).weights
        kw = dict(scenario="crushing", trajectory="production", harmonics=harmonics or ())
        base = adrc_loop(c, rate, 1, wc, 4 * wc, **kw)
        worst_pm, worst_ms, radius = np.inf, 0.0, 0.0
        period = 2 * np.pi / cfg.omega
        for k in range(6):
            t = 1.0 + period * k / 6
            X, Xd, _ = traj(t)
            a = adrc_loop(c, rate, 1, wc, 4 * wc, estimator=(memory, bed(t, X, Xd), weights),
                          **kw)
            worst_pm = min(worst_pm, float(np.nanmin(a.phase_margins_deg)))
            worst_ms = max(worst_ms, a.ms)
            radius = max(radius, a.spectral_radius)
        comp = HarmonicCompensator(rate, cfg.omega, ExtendedStateObserver(
            rate, 4 * wc, harmonics=harmonics or (), omega=cfg.omega), 1.5 / rate)
        r = adrc_loop(c, rate, 1, wc, 4 * wc, estimator=comp, **kw)
        row = {"rate": rate, "omega_c_hz": fc, "harmonics": harmonics,
               "without": {"pm_deg": float(np.nanmin(base.phase_margins_deg)), "ms": base.ms,
                           "radius": base.spectral_radius},
               "with": {"pm_deg": worst_pm, "ms": worst_ms, "radius": radius},
               "repetitive": {"pm_deg": float(np.nanmin(r.phase_margins_deg)), "ms": r.ms,
                              "radius": r.spectral_radius, "harmonics": len(comp.h),
                              "learning_s": comp.p.learning_s},
               "memory_s": memory}
        print(row, flush=True)
        out.append(row)
    return out


def converged(duration: float = 20.0) -> list[dict]:
    """Part 6."""
    from crusher_pin.sim.config import DEFAULT_TOLERANCE

    out = []
    for case, tol in (("as run", None), ("tolerance ÷ 10", DEFAULT_TOLERANCE / 10)):
        extra = {} if tol is None else {"tolerance": tol}
        r = run(2000.0, duration, bed_profile=HIDDEN, bed_estimator="rls", css_setpoint=CSS0,
                **extra)
        row = {"case": case, **figures(r)}
        print(row, flush=True)
        out.append(row)
    return out


def wear(duration: float = 20.0, depth: float = 2e-3) -> list[dict]:
    """Part 7."""
    out = []
    for case, extra in (("no estimator", {}),
                        ("rls + CSS loop", {"bed_estimator": "rls", "css_setpoint": CSS0})):
        r = run(2000.0, duration, bed_wear=depth, **extra)
        row = {"case": case, "depth_m": depth, **figures(r),
               "css_end_m": float(r.css[-1, 0]), "css_reference_m": float(r.css[-1, 1]),
               "factor_end": None if r.bed_factor is None else float(r.bed_factor[-1, 1])}
        print(row, flush=True)
        out.append(row)
    return out


def choices() -> dict:
    """Part 8."""
    from crusher_pin.machine import kinematics
    from crusher_pin.sim.sampled_loop import adrc_loop
    from crusher_pin.sim.setup import make_css_loop, reference_and_controller, resolve_config

    c = cp.load(with_visuals=False)
    wc = 2 * np.pi * 160.0
    h = adrc_loop(c, 10000.0, 1, wc, 4 * wc, scenario="crushing", trajectory="production",
                  harmonics=[1])
    out = {"harmonic_10k": {"pm_deg": float(np.nanmin(h.phase_margins_deg)), "ms": h.ms}}
    walk = {"kind": "walk", "seed": 1}
    out["rls_memory"] = [{"memory_s": m, **figures(run(2000.0, 8.0, bed_profile=walk,
                                                         bed_estimator="rls",
                                                         bed_estimator_params={"memory_s": m}))}
                         for m in (0.05, 0.02)]
    rows = []
    for tau in (0.03, 0.04, 0.05, 0.1):
        try:
            r = run(2000.0, 8.0, bed_profile={"kind": "walk", "seed": 11},
                    bed_estimator="repetitive", bed_estimator_params={"learning_s": tau})
            rows.append({"learning_s": tau, **figures(r)})
        except cp.CrusherError as exc:  # a learning too fast: the run leaves the stroke
            rows.append({"learning_s": tau, "failed": str(exc).splitlines()[0]})
    out["repetitive_learning"] = rows
    cfg = resolve_config(controller="adrc", scenario="crushing", trajectory="production",
                         duration=3.0, control_rate=2000.0, sensing="encoders",
                         css_setpoint=CSS0)
    traj, _ = reference_and_controller(cfg, c)
    loop = make_css_loop(cfg, c.params, traj, kinematics.geometry_from_params(c.params))
    out["css"] = {"css0_m": loop.css0, "k_z": loop.k_z}
    print(out, flush=True)
    return out


def _um(v):
    return f"{1e6 * v:.3g}"


def markdown(res: dict) -> str:
    """The report's text."""
    lines = ["# The bed nobody knows", "",
             f"Written by `python validation/unknown_bed.py` {host.sentence(res['host'])}.", "",
             "The production point (356 rpm, 1 µm leg encoders, one sample of delay, legs rated "
             "65 kN, CHOSEN for the bed's +30 %), ADRC with each rate's design, the controller "
             "starting with the calibrated bed's model fed forward.", "",
             "The hidden bed (a ±30 % walk, seed 2026, no choice made on it), 20 s, RMS over "
             "t ≥ 1 s:", "",
             "| rate | case | x [µm] | α [µrad] | β [µrad] | CSS off its setpoint / the "
             "reference's, RMS [µm] | peak force [kN] | estimate's error RMS, max | target |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in res["hidden"]:
        tgt = TARGETS.get(r["rate"])
        met = "" if tgt is None else (
            "met" if r["x"] <= tgt[0] and r["alpha"] <= tgt[1] and r["beta"] <= tgt[1]
            else "not met") + f" (≤ {_um(tgt[0])} µm / {_um(tgt[1])} µrad)"
        css = (f"{_um(r['css_setpoint_rms_m'])}" if "css_setpoint_rms_m" in r
               else f"– / {_um(r['css_rms_m'])}")
        est = ("–" if "bed_error_rms" not in r
               else f"{r['bed_error_rms']:.4f}, {r['bed_error_max']:.3f}")
        lines.append(f"| {r['rate'] / 1e3:g} kHz | {r['case']} | {_um(r['x'])} | "
                     f"{_um(r['alpha'])} | {_um(r['beta'])} | {css} | "
                     f"{r['peak_force_n'] / 1e3:.1f} | {est} | {met} |")
    lines += ["", "Steps of the bed at 2 s (2 kHz):", "",
              "| step | estimator | factor within 5 % after | peak x, α after the step [µm, "
              "µrad] | RMS x, α over the 2 s after | RMS x, α over the last second |",
              "|---|---|---|---|---|---|"]
    for s in res["steps"]:
        q, L = s["rms_2s"], s["rms_last_s"]
        within = ("–" if s["within_5_percent_s"] is None
                  else f"{1e3 * s['within_5_percent_s']:.0f} ms")
        lines.append(f"| {s['size']:+.0%} | {s['estimator']} | {within} | "
                     f"{_um(s['peak_x_m'])}, {_um(s['peak_alpha_rad'])} | {_um(q['x'])}, "
                     f"{_um(q['alpha'])} | {_um(L['x'])}, {_um(L['alpha'])} |")
    c = res["constant"]
    lines += ["", f"A constant bed, {c['duration_s']:g} s at 2 kHz, the estimator on: it "
              f"wanders at most {c['max_wander']:.4f} from 1 (ends at {c['final']:.4f}); x, α "
              f"RMS {_um(c['x'])} µm, {_um(c['alpha'])} µrad.", "",
              "A product change (the CSS setpoint moved in 2 s at 2 s; 50 kN legs, the "
              "calibrated bed):", "",
              "| change | CSS off its setpoint, at most | within 10 µm after the ramp | legs' "
              "peak [kN] of 50 | the height moved |", "|---|---|---|---|---|"]
    for p in res["product_change"]:
        lines.append(f"| {1e3 * p['change_m']:+.0f} mm | {_um(p['max_deviation_m'])} µm | "
                     f"{1e3 * p['settled_after_ramp_s']:.0f} ms | {p['peak_force_n'] / 1e3:.1f} | "
                     f"{1e3 * p['height_offset_m']:+.2f} mm |")
    lines += ["", f"Margins of the linearised loop, without and with the estimator (memory "
              f"{1e3 * res['margins'][0]['memory_s']:g} ms; its regressor the bed's wrench at "
              f"six poses of the gyration, the worst):", "",
              "| rate | ω_c | observer | PM: none, rls, repetitive | Ms: none, rls, "
              "repetitive | spectral radius: rls, repetitive |", "|---|---|---|---|---|---|"]
    for m in res["margins"]:
        w0, w1, w2 = m["without"], m["with"], m["repetitive"]
        lines.append(f"| {m['rate'] / 1e3:g} kHz | 2π·{m['omega_c_hz']:g} | "
                     f"{'harmonic' if m['harmonics'] else 'constant'} | {w0['pm_deg']:.1f}°, "
                     f"{w1['pm_deg']:.1f}°, {w2['pm_deg']:.1f}° | {w0['ms']:.3f}, "
                     f"{w1['ms']:.3f}, {w2['ms']:.3f} | {w1['radius']:.4f}, "
                     f"{w2['radius']:.4f} |")
    lines += ["", "Converged (the hidden-bed run at 2 kHz, the estimator and the CSS loop on):",
              "", "| run | x [µm] | α [µrad] | CSS off its setpoint RMS [µm] | estimate's "
              "error RMS |", "|---|---|---|---|---|"]
    for r in res["converged"]:
        lines.append(f"| {r['case']} | {_um(r['x'])} | {_um(r['alpha'])} | "
                     f"{_um(r['css_setpoint_rms_m'])} | {r['bed_error_rms']:.4f} |")
    if res.get("wear"):
        lines += ["", f"The concave worn {1e3 * res['wear'][0]['depth_m']:g} mm over 20 s (2 kHz, "
                  "the calibrated bed):", "",
                  "| case | x [µm] | α [µrad] | the plant's CSS at the end, against the "
                  "setpoint [mm] | the factor learnt at the end |", "|---|---|---|---|---|"]
        for w in res["wear"]:
            lines.append(f"| {w['case']} | {_um(w['x'])} | {_um(w['alpha'])} | "
                         f"{1e3 * w['css_end_m']:.2f} against {1e3 * CSS0:.2f} | "
                         + ("–" if w["factor_end"] is None else f"{w['factor_end']:.3f}") + " |")
    if res.get("choices"):
        ch = res["choices"]
        lines += ["", "What the CHOSEN values were chosen against: the harmonic observer at 10 kHz "
                  f"(2π·160) keeps PM {ch['harmonic_10k']['pm_deg']:.1f}°, Ms "
                  f"{ch['harmonic_10k']['ms']:.2f} (the constant one is used); on 8 s of a ±30 % "
                  "walk at 2 kHz the RLS memory "
                  + ", ".join(f"{1e3 * r['memory_s']:g} ms gives α {_um(r['alpha'])} µrad"
                              for r in ch["rls_memory"])
                  + "; the compensator's learning time "
                  + ", ".join(f"{1e3 * r['learning_s']:g} ms " + (
                      f"α {_um(r['alpha'])} µrad" if "alpha" in r else "fails")
                              for r in ch["repetitive_learning"])
                  + f"; the CSS {1e3 * ch['css']['css0_m']:.2f} mm at the production point, "
                  f"∂CSS/∂z = {ch['css']['k_z']:.3f}."]
    return "\n".join(lines) + "\n"


def plot(res: dict, path: Path, study: Path) -> Path:
    """The study's tilt RMS per profile and rate, without and with the estimator, and the
    hidden run's estimate against the truth."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.2))
    if (study / "runs.parquet").is_file():
        t = pd.read_parquet(study / "runs.parquet")
        names = t["label"]
        profiles = []
        for n in names:
            p = n.split(", ")[1]
            if p not in profiles:
                profiles.append(p)
        x = np.arange(len(profiles))
        for k, (rate, colour) in enumerate((("2 kHz", "C0"), ("5 kHz", "C1"),
                                            ("10 kHz", "C2"))):
            for j, (est, shade) in enumerate((("no estimator", 0.3), ("repetitive", 0.6),
                                              ("rls", 1.0))):
                v = [float(t["rms_alpha"][names == f"{rate}, {p}, {est}"].iloc[0]) * 1e6
                     for p in profiles]
                a.bar(x + (k - 1) * 0.3 + (j - 1) * 0.095, v, 0.095, color=colour,
                      alpha=shade, label=f"{rate}, {est}")
        a.set_xticks(x, profiles, rotation=30, ha="right")
        a.set_yscale("log")
        a.set_ylabel("α RMS over t ≥ 1 s [µrad]")
        a.set_title("crusher-pin study crushing_unknown_bed")
        a.legend(fontsize=6, ncol=3)
    s = truth = None
    for r in res["hidden"]:
        if "series" in r:
            s = r["series"]
            b.plot(s["t"], s["estimate"], label=f"{r['rate'] / 1e3:g} kHz, the estimate")
            truth = s["true"]
    if s is not None:
        b.plot(s["t"], truth, "k--", label="the plant's bed (hidden walk)")
    b.set_xlabel("t [s]")
    b.set_ylabel("bed / the calibrated bed")
    b.set_title("the bed's factor learnt online (rls)")
    b.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    """Run every part (or one, merged); write the results."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=RESULTS)
    parts = {"hidden": hidden, "steps": steps, "constant": constant,
             "product_change": product_change, "margins": margins, "converged": converged,
             "wear": wear, "choices": choices}
    ap.add_argument("--only", choices=tuple(parts), default=None,
                    help="run that part alone and merge it into the result file")
    ap.add_argument("--figure", action="store_true", help="only draw the figure")
    args = ap.parse_args(argv)
    study = args.out / "studies" / "crushing_unknown_bed"
    if args.only or args.figure:
        import json

        res = json.loads((args.out / "unknown_bed.json").read_text())
        if args.only:
            res[args.only] = parts[args.only]()
    else:
        res = {"host": host.describe(), **{k: f() for k, f in parts.items()}}
    args.out.mkdir(parents=True, exist_ok=True)
    io.write_json(args.out / "unknown_bed.json", res)
    io.write_text(args.out / "unknown_bed.md", markdown(res))
    plot(res, args.out / "unknown_bed.png", study)
    print(f"wrote {args.out / 'unknown_bed.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
