"""Real drives in the legs (docs/drives.md): their force loops, ADRC's sampled loop on them, and
what the time-domain runs measure — the first measurements of issue 45.

1. **Force loops**, the rod (or the nut) held: the 63 % rise time and overshoot of a step of
   10 % of the rating from 30 %, for each drive and preset (paper 10 kN, production 50 kN);
   the hydraulic leg's natural frequency at mid-stroke; the motor's reflected mass.
2. **The linearised loop** (:func:`crusher_pin.sim.sampled_loop.adrc_loop` with the drive):
   today's ADRC (2 kHz, ω_c = 2π·40, ω_o = 4·ω_c; 10 kHz, ω_c = 2π·160 at production) on each
   drive; the bandwidth chosen for it (:func:`~crusher_pin.sim.sampled_loop.choose_bandwidth`,
   PM >= 40°, Ms <= 1.6), both encoder sides, the controller's model without and with the
   drive's moving mass on its legs' axes.
3. **Time domain** (the elastic plant with the drive's states): 3 s of ``disturbed`` at
   2 kHz on 1 µm encoders (leg), one sample of delay, a 0.5 s soft start, the paper's
   machine, each drive with today's design and the chosen ones (the model without and with
   the drive's mass); RMS over t >= 1 s, the peak force, the drive's extremes; the best run
   again at half the plant's step.
4. **Sizing** (``crusher-pin sizing --drive``): what each drive needs and draws at the
   production point (50 kN legs) and at the paper's (10 kN).
5. **Production** (10 kHz, 356 rpm, the calibrated bed fed forward, the constant observer,
   1 µm leg encoders, one sample of delay, forces saturating at the drive's): the motor's
   legs with the design chosen for them with their mass in the model; again at half the
   plant's step. (No ADRC bandwidth meets the margins on the production cylinders.)
6. **Cost**: each drive's best paper-point run of part 3 (ADRC at its chosen bandwidth,
   2 kHz) against the elastic machine the drive makes with ideal forces and the same
   controller (the same model: the drive's mass on its legs' axes where part 3's had it),
   one after the other in this process; wall times and their ratio.
7. **Valves** (linear, as part 2): the production cylinder on faster valves, the force loop at
   a third of the valve's 90° point (Moog's rule): the bandwidth chosen, or the best PM and
   Ms over ω_c = 2π·(5 … 80) Hz when none meets the margins.
8. **Production at 2 kHz** on the motor's legs: the bandwidth chosen for them there (the model
   knowing their mass) and the run as part 5's, again at half the plant's step.

Writes ``validation/results/drives_loop.{json,md}``.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

import crusher_pin as cp
from crusher_pin import io
from crusher_pin.drives import drive_machine, make_drive
from crusher_pin.reports import host
from crusher_pin.sim.sampled_loop import adrc_loop, choose_bandwidth

RESULTS = Path(__file__).resolve().parent / "results"
DRIVES = ("hydraulic", "electromechanical")
PRESETS = {"paper": 1e4, "production": 5e4}  # [N] the machine's effort limit


def machine(preset: str):
    """The published design rated for ``preset``'s drives."""
    return cp.default_parameters().replace(effort_limit=PRESETS[preset])


def force_loop(name: str, preset: str) -> dict:
    """Part 1 for one drive and preset."""
    d = make_drive(name, None, machine(preset))
    u, zero = np.full(6, 0.355), np.zeros(6)
    f0 = np.full(6, 0.3 * d.rating)
    s0 = d.start(f0, u)
    f1 = f0 + 0.1 * d.rating
    sol = solve_ivp(lambda t, s: d.derivative(s.reshape(s0.shape), f1, u, zero).ravel(),
                    (0.0, 0.1), s0.ravel(), method="LSODA", rtol=1e-9, atol=1e-9,
                    dense_output=True)
    ts = np.linspace(0.0, 0.1, 20001)
    F = np.array([d.force(sol.sol(t).reshape(s0.shape), zero)[0] for t in ts])
    resp = (F - d.force(s0, zero)[0]) / (f1[0] - f0[0])
    t63 = float(ts[np.argmax(resp >= 1 - math.exp(-1))])
    out = {"drive": name, "preset": preset, "rating_n": d.rating, "t63_s": t63,
           "bandwidth_hz": 1 / (2 * math.pi * t63), "overshoot": float(resp.max() - 1),
           "final": float(resp[-1]), "moving_mass_kg": d.moving_mass,
           "stiffness_n_m": d.stiffness}
    if name == "hydraulic":
        out["natural_frequency_hz"] = d.natural_frequency(0.5 * d.p.stroke_m)
        out["valve_hz"], out["force_loop_hz"] = d.p.valve_hz, d.p.force_loop_hz
    else:
        out["reflected_mass_kg"] = d.p.reflected_mass
        out["current_loop_hz"] = d.p.current_loop_hz
    return out


def linear(name: str, preset: str) -> dict:
    """Part 2 for one drive and preset."""
    p = machine(preset)
    d = make_drive(name, None, p)
    c = drive_machine(d, p)
    rate, fc = (2000.0, 40.0) if preset == "paper" else (10000.0, 160.0)
    w = 2 * np.pi * fc
    today = adrc_loop(c, rate, 1, w, 4 * w, "leg", drive=d).as_dict()
    rows = []
    for known in (0.0, d.moving_mass):
        for side in ("leg", "drive"):
            row = {"encoder_side": side, "model_drive_mass_kg": known}
            try:
                ch = choose_bandwidth(c, rate, encoder_side=side, drive=d,
                                      model_drive_mass=known)
                row.update(fc_hz=ch.omega_c / (2 * np.pi), ratio=ch.omega_o / ch.omega_c,
                           pm_deg=ch.analysis.phase_margin_deg, ms=ch.analysis.ms)
            except cp.CrusherError as exc:
                row["none"] = str(exc)
            rows.append(row)
            print(name, preset, row, flush=True)
    return {"drive": name, "preset": preset, "rate_hz": rate, "today": today, "chosen": rows}


VALVES_HZ = (120.0, 250.0, 500.0)


def valves() -> list[dict]:
    """Part 7."""
    p, out = machine("production"), []
    for hz in VALVES_HZ:
        d = make_drive("hydraulic", {"valve_hz": hz, "force_loop_hz": hz / 3}, p)
        c = drive_machine(d, p)
        row = {"valve_hz": hz, "force_loop_hz": hz / 3}
        try:
            ch = choose_bandwidth(c, 10000.0, drive=d, model_drive_mass=d.moving_mass)
            row.update(fc_hz=ch.omega_c / (2 * np.pi), ratio=ch.omega_o / ch.omega_c,
                       pm_deg=ch.analysis.phase_margin_deg, ms=ch.analysis.ms)
        except cp.CrusherError as exc:
            row["none"] = str(exc)
        scan = []
        for fc in (5.0, 10.0, 20.0, 30.0, 40.0, 60.0, 80.0):
            w = 2 * np.pi * fc
            a = adrc_loop(c, 10000.0, 1, w, 2 * w, "leg", drive=d,
                          model_drive_mass=d.moving_mass)
            scan.append({"fc_hz": fc, "stable": a.stable, "pm_deg": a.phase_margin_deg,
                         "ms": a.ms, "crossover_hz": float(np.nanmin(a.crossover_hz))})
        row["scan"] = scan
        print(row, flush=True)
        out.append(row)
    return out


def sizing() -> list[dict]:
    """Part 4: :func:`crusher_pin.reports.drive_sizing.size_drive` at both points."""
    from crusher_pin.reports import drive_sizing
    from crusher_pin.reports import sizing as perfect

    out = []
    for trajectory, preset in (("production", "production"), ("paper", "paper")):
        c = cp.build(machine(preset))
        result = perfect.size(c, trajectory)
        series = result.pop("series")
        for name in DRIVES:
            out.append(dict(drive_sizing.size_drive(name, result, series, c.params),
                            trajectory=trajectory))
            print(out[-1], flush=True)
    return out


def _motor_production(rate: float, fc: float, ratio: float, duration: float,
                      extra: dict) -> list[dict]:
    """The motor's legs at the production point at ``rate`` [Hz], ADRC at ω_c = 2π·fc and
    ω_o = ratio·ω_c, the model knowing their mass; the run again at half the plant's step.
    Each row carries ``extra``."""
    from crusher_pin.sim.plants import elastic as elastic_plant

    w, out, keep = 2 * np.pi * fc, [], elastic_plant.STEP_FRACTION
    for half in (False, True):
        elastic_plant.STEP_FRACTION = keep / 2 if half else keep
        t0 = time.perf_counter()
        row = {"drive": "electromechanical", "fc_hz": fc, "ratio": ratio, **extra,
               "half_step": half}
        try:
            r = cp.simulate("adrc", "crushing", duration, 1e-3, trajectory="production",
                            crusher=cp.build(machine("production")), control_rate=rate,
                            sensing="encoders", control_delay=1, encoder_resolution=1e-6,
                            actuator_limits=True, bed_feedforward=1.0,
                            drive="electromechanical", model_drive_mass=True,
                            gains={"omega_c": w, "omega_o": ratio * w})
            row.update(rms=_rms(r), extremes=r.meta["drive"]["extremes"],
                       peak_force_n=float(np.abs(r.tau).max()))
        except cp.CrusherError as exc:
            row["failed"] = str(exc)
        finally:
            elastic_plant.STEP_FRACTION = keep
        row["wall_s"] = time.perf_counter() - t0
        print(row, flush=True)
        out.append(row)
    return out


def production(lin: list[dict], duration: float) -> list[dict]:
    """Part 5: at 10 kHz with the design part 2 chose."""
    row0 = next(r for r in lin if r["drive"] == "electromechanical"
                and r["preset"] == "production")
    c = next(r for r in row0["chosen"] if r["encoder_side"] == "leg" and r["model_drive_mass_kg"])
    return _motor_production(10000.0, c["fc_hz"], c["ratio"], duration, {})


def production_2k(duration: float) -> list[dict]:
    """Part 8: at 2 kHz with the bandwidth chosen for it there."""
    p = machine("production")
    d = make_drive("electromechanical", None, p)
    ch = choose_bandwidth(drive_machine(d, p), 2000.0, drive=d, model_drive_mass=d.moving_mass)
    return _motor_production(2000.0, ch.omega_c / (2 * np.pi), ch.omega_o / ch.omega_c,
                             duration, {"rate_hz": 2000.0, "pm_deg": ch.analysis.phase_margin_deg,
                                        "ms": ch.analysis.ms})


def cost(lin: list[dict], duration: float) -> list[dict]:
    """Part 6."""
    from crusher_pin.control.laws import ADRCController

    p, out = machine("paper"), []
    kw = dict(control_rate=2000.0, control_delay=1, sensing="encoders", soft_start=0.5)
    for name in DRIVES:
        row0 = next(r for r in lin if r["drive"] == name and r["preset"] == "paper")
        c = max((r for r in row0["chosen"] if r["encoder_side"] == "leg" and "fc_hz" in r),
                key=lambda r: r["model_drive_mass_kg"])
        known = bool(c["model_drive_mass_kg"])
        gains = {"omega_c": 2 * np.pi * c["fc_hz"], "omega_o": c["ratio"] * 2 * np.pi * c["fc_hz"]}
        cfg = cp.SimulationConfig(controller="adrc", scenario="disturbed", drive=name,
                                  model_drive_mass=known, **kw)
        law = ADRCController(cp.controller_model(cfg, p), **gains)
        elastic = drive_machine(make_drive(name, None, p), p)
        t0 = time.perf_counter()
        a = cp.simulate(law, "disturbed", duration, crusher=elastic, **kw)
        t1 = time.perf_counter()
        b = cp.simulate("adrc", "disturbed", duration, drive=name, model_drive_mass=known,
                        gains=gains, **kw)
        t2 = time.perf_counter()
        row = {"drive": name, "fc_hz": c["fc_hz"], "model_drive_mass": known,
               "elastic_s": t1 - t0, "drive_s": t2 - t1, "ratio": (t2 - t1) / (t1 - t0),
               "elastic_step_s": a.meta["timestep"], "drive_step_s": b.meta["timestep"],
               "elastic_rms": _rms(a), "drive_rms": _rms(b)}
        print(row, flush=True)
        out.append(row)
    return out


def _rms(r) -> dict:
    m = r.metrics()
    return {k: m[k]["rms"] for k in ("x", "y", "z", "alpha", "beta", "gamma")}


def time_domain(lin: list[dict], duration: float) -> list[dict]:
    """Part 3: the paper's machine, each drive: today's design, the one chosen for it (leg
    encoders) with the controller's model as the built-ins hold it, and the one chosen with
    the drive's moving mass in the model (``model_drive_mass``); every run with a 0.5 s soft
    start (the reference blended in from home, the forces' start-up within it). Converged:
    the best run again at half the plant's step."""
    from crusher_pin.sim.plants import elastic as elastic_plant

    out = []
    for name in DRIVES:
        row0 = next(r for r in lin if r["drive"] == name and r["preset"] == "paper")
        designs = [("today", 2 * np.pi * 40.0, 4.0, False)]
        for known in (False, True):
            c = next(r for r in row0["chosen"] if r["encoder_side"] == "leg"
                     and bool(r["model_drive_mass_kg"]) == known)
            if "fc_hz" in c:
                designs.append(("chosen, model knows the drive's mass" if known else "chosen",
                                2 * np.pi * c["fc_hz"], c["ratio"], known))
        for label, w, ratio, known in designs:
            out.append(_run(name, label, w, ratio, known, duration))
    best = min((r for r in out if "rms" in r), key=lambda r: r["rms"]["alpha"])
    keep = elastic_plant.STEP_FRACTION
    elastic_plant.STEP_FRACTION = keep / 2
    try:
        w = 2 * np.pi * best["fc_hz"]
        half = _run(best["drive"], best["design"], w, best["ratio"], best["model_drive_mass"],
                    duration)
    finally:
        elastic_plant.STEP_FRACTION = keep
    out.append(dict(half, half_step=True))
    return out


def _run(name, label, w, ratio, known, duration) -> dict:
    t0 = time.perf_counter()
    row = {"drive": name, "design": label, "fc_hz": w / (2 * np.pi), "ratio": ratio,
           "model_drive_mass": known}
    try:
        r = cp.simulate("adrc", "disturbed", duration, control_rate=2000.0, control_delay=1,
                        sensing="encoders", drive=name, model_drive_mass=known,
                        soft_start=0.5, gains={"omega_c": w, "omega_o": ratio * w})
        row.update(rms=_rms(r), extremes=r.meta["drive"]["extremes"],
                   peak_force_n=float(np.abs(r.tau).max()), step_s=r.meta["timestep"])
    except cp.CrusherError as exc:
        row["failed"] = str(exc)
    row["wall_s"] = time.perf_counter() - t0
    print(row, flush=True)
    return row


def _g3(v: float) -> str:
    """Three significant digits, written out (4,840, not 4.84e+03)."""
    return f"{float(f'{v:.3g}'):,g}"


def markdown(res: dict) -> str:
    """The report's text."""
    lines = ["# Real drives in the legs", "",
             f"Written by `python validation/drives_loop.py` {host.sentence(res['host'])}.", "",
             "Force loops, the rod (or nut) held, a step of 10 % of the rating from 30 %:", "",
             "| drive | preset | rating [kN] | 63 % rise [ms] (≈ bandwidth [Hz]) | overshoot | "
             "moving mass [kg] | leg spring [N/µm] | |", "|---|---|---|---|---|---|---|---|"]
    for r in res["force_loops"]:
        extra = (f"oil column {r['natural_frequency_hz']:.0f} Hz (piston on it, mid-stroke); "
                 f"valve {r['valve_hz']:g} Hz, loop designed for {r['force_loop_hz']:g} Hz"
                 if r["drive"] == "hydraulic" else
                 f"rotor reflected {r['reflected_mass_kg']:.0f} kg; current loop "
                 f"{r['current_loop_hz']:g} Hz")
        lines.append(f"| {r['drive']} | {r['preset']} | {r['rating_n'] / 1e3:.1f} | "
                     f"{r['t63_s'] * 1e3:.2f} ({r['bandwidth_hz']:.0f}) | "
                     f"{100 * r['overshoot']:.1f} % | {r['moving_mass_kg']:.1f} | "
                     f"{r['stiffness_n_m'] / 1e6:.0f} | {extra} |")
    lines += ["", "ADRC's sampled loop linearised with the drive (one sample of delay; paper: "
              "2 kHz, today's ω_c = 2π·40; production: 10 kHz, ω_c = 2π·160), and the "
              "bandwidth chosen for it (PM >= 40°, Ms <= 1.6), with the controller's model "
              "without and with the drive's moving mass on each leg's axis:", "",
              "| drive | preset | today: ρ, Ms | encoders | model knows the drive's mass | "
              "chosen ω_c/2π [Hz], ω_o/ω_c | PM, Ms |", "|---|---|---|---|---|---|---|"]
    for r in res["linear"]:
        t = r["today"]
        head = (f"| {r['drive']} | {r['preset']} | {t['spectral_radius']:.4f} "
                f"({'stable' if t['stable'] else 'unstable'}), {t['ms']:.2f} |")
        for c in r["chosen"]:
            knows = "yes" if c["model_drive_mass_kg"] else "no"
            if "none" in c:
                lines.append(f"{head} {c['encoder_side']} | {knows} | none meets the margins | |")
            else:
                lines.append(f"{head} {c['encoder_side']} | {knows} | {c['fc_hz']:.1f}, "
                             f"{c['ratio']:g} | {c['pm_deg']:.0f}°, {c['ms']:.2f} |")
    lines += ["", f"Time domain: the paper's machine, `disturbed` {res['duration_s']:g} s at 2 kHz "
              "on 1 µm leg encoders, a 0.5 s soft start (RMS over t >= 1 s):", "",
              "| drive | design | ω_c/2π [Hz] | x [µm] | z [µm] | α [µrad] | peak force [kN] | "
              "drive's extremes | wall [s] |", "|---|---|---|---|---|---|---|---|---|"]
    for r in res["time_domain"]:
        tag = " (half step)" if r.get("half_step") else ""
        head = f"| {r['drive']} | {r['design']}{tag} | {r['fc_hz']:.1f} |"
        if "failed" in r:
            lines.append(f"{head} failed: {r['failed'][:80]} | | | | | {r['wall_s']:.0f} |")
            continue
        e, x = r["rms"], r["extremes"]
        ext = "; ".join(f"{k} {v[0]:.3g} … {v[1]:.3g}" for k, v in x.items()
                        if not k.endswith("rate_per_s"))
        lines.append(f"{head} {_g3(e['x'] * 1e6)} | {_g3(e['z'] * 1e6)} | "
                     f"{_g3(e['alpha'] * 1e6)} | {r['peak_force_n'] / 1e3:.2f} | {ext} | "
                     f"{r['wall_s']:.0f} |")
    if res.get("production"):
        lines += ["", "Production (10 kHz, 356 rpm, the calibrated bed fed forward, 50 kN legs, "
                  f"{res['duration_s']:g} s, RMS over t >= 1 s):", ""]
        for r in res["production"]:
            what = f"{r['drive']}, ω_c = 2π·{r['fc_hz']:.1f} Hz, the model knowing its mass" + (
                " (half step)" if r["half_step"] else "")
            if "failed" in r:
                lines.append(f"- {what}: failed ({r['failed'][:80]})")
                continue
            e, x = r["rms"], r["extremes"]
            lines.append(f"- {what}: x {_g3(e['x'] * 1e6)} µm, z {_g3(e['z'] * 1e6)} µm, "
                         f"α {_g3(e['alpha'] * 1e6)} µrad, γ {_g3(e['gamma'] * 1e6)} µrad; "
                         f"peak force {r['peak_force_n'] / 1e3:.1f} kN; current "
                         f"{x['current_a'][0]:.1f} … {x['current_a'][1]:.1f} A")
    for r in res.get("production_2k", []):
        if r["half_step"] or "failed" in r:
            continue
        e, x = r["rms"], r["extremes"]
        lines += ["", f"Production at 2 kHz, the motor's legs (ω_c = 2π·{r['fc_hz']:.1f} Hz "
                  f"chosen for them: {r['pm_deg']:.0f}°, {r['ms']:.2f}): x "
                  f"{_g3(e['x'] * 1e6)} µm, α {_g3(e['alpha'] * 1e6)} µrad; currents "
                  f"{x['current_a'][0]:.0f} … {x['current_a'][1]:.0f} A."]
    if res.get("valves"):
        lines += ["", "The production cylinder on faster valves (10 kHz, leg encoders, the model "
                  "knowing the piston's mass; the force loop at a third of the valve's 90° "
                  "point), ADRC with ω_o = 2·ω_c: PM, Ms (the loop's crossover) at each ω_c:", "",
                  "| valve [Hz] | force loop [Hz] | chosen ω_c/2π [Hz], ω_o/ω_c: PM, Ms | "
                  + " | ".join(f"ω_c = 2π·{s['fc_hz']:g}" for s in res["valves"][0]["scan"])
                  + " |", "|---|---|---|" + "---|" * len(res["valves"][0]["scan"])]
        for r in res["valves"]:
            chosen = ("none meets the margins" if "none" in r else
                      f"{r['fc_hz']:.1f}, {r['ratio']:g}: {r['pm_deg']:.0f}°, {r['ms']:.2f}")
            cells = [("unstable" if not s["stable"] else
                      f"{s['pm_deg']:.0f}°, {s['ms']:.2f} ({s['crossover_hz']:.1f} Hz)")
                     for s in r["scan"]]
            lines.append(f"| {r['valve_hz']:g} | {r['force_loop_hz']:.0f} | {chosen} | "
                         + " | ".join(cells) + " |")
    if res.get("cost"):
        lines += ["", f"Cost ({res['duration_s']:g} s at 2 kHz, the paper's machine, each "
                  "drive's chosen design): the run on the drive against the elastic machine it "
                  "makes with ideal forces and the same controller, one after the other:", ""]
        for r in res["cost"]:
            lines.append(f"- {r['drive']}: {r['drive_s']:.1f} s against {r['elastic_s']:.1f} s "
                         f"({r['ratio']:.2f}×; steps {r['drive_step_s'] * 1e6:.0f} and "
                         f"{r['elastic_step_s'] * 1e6:.0f} µs)")
    if res.get("sizing"):
        from crusher_pin.reports.drive_sizing import lines as sizing_lines

        lines += ["", "Sizing (`crusher-pin sizing --drive`, perfect tracking over one gyration):",
                  ""]
        for d in res["sizing"]:
            lines += [f"{d['trajectory']}, " + sizing_lines(d)[0], "",
                      *(f"    {x.strip()}" for x in sizing_lines(d)[1:]), ""]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    """Run the eight parts (or one, merged); write the results."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument("--duration", type=float, default=3.0)
    ap.add_argument("--only", choices=("sizing", "production", "cost", "valves",
                                       "production_2k"), default=None,
                    help="run that part alone and merge it into the existing result file")
    args = ap.parse_args(argv)
    if args.only:
        import json

        res = json.loads((args.out / "drives_loop.json").read_text())
        part = {"sizing": lambda: sizing(), "production": lambda: production(
            res["linear"], args.duration), "cost": lambda: cost(res["linear"], args.duration),
                "valves": valves, "production_2k": lambda: production_2k(args.duration)}
        res[args.only] = part[args.only]()
        io.write_json(args.out / "drives_loop.json", res)
        io.write_text(args.out / "drives_loop.md", markdown(res))
        print(f"wrote {args.out / 'drives_loop.md'}")
        return 0
    loops = [force_loop(n, p) for n in DRIVES for p in PRESETS]
    lin = [linear(n, p) for n in DRIVES for p in PRESETS]
    res = {"host": host.describe(), "duration_s": args.duration, "force_loops": loops,
           "linear": lin, "time_domain": time_domain(lin, args.duration), "sizing": sizing(),
           "production": production(lin, args.duration), "valves": valves(),
           "production_2k": production_2k(args.duration),
           "cost": cost(lin, args.duration)}
    args.out.mkdir(parents=True, exist_ok=True)
    io.write_json(args.out / "drives_loop.json", res)
    io.write_text(args.out / "drives_loop.md", markdown(res))
    print(f"wrote {args.out / 'drives_loop.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
