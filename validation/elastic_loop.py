"""ADRC on the elastic machine: where the sampled loop holds against the legs' stiffness, and
what the time-domain runs measure (docs/elasticity.md, The loop on springs).

1. **Linear sweep** (:func:`crusher_pin.sim.sampled_loop.adrc_loop`): legs of 1e7 … 1e10 N/m
   (drive side 5 kg, the legs' damping at 3.65 % of critical for it, as 2 kN·s/m is at
   150 N/µm), both encoder sides, three designs: today's 2 kHz (ω_c = 2π·40, ω_o = 4·ω_c, the
   ``disturbed`` runs of README), the production 10 kHz (ω_c = 2π·160) and one chosen below
   the legs' modes (2 kHz, ω_c = 2π·20, ω_o = 3·ω_c). For each: the spectral radius, Ms and
   the phase margin against k; the softest leg at which the loop is stable and at which it
   meets PM >= 40°, Ms <= 1.6.
2. **Time domain** (the elastic plant): 3 s of ``disturbed`` at 2 kHz on 1 µm encoders, one
   sample of delay, on 150 N/µm legs, both sides, today's design and the chosen one; RMS over
   t >= 1 s. Converged: the design on leg encoders again at half the plant's step.
3. **Deflection compensation** off and on (``deflection_compensation``): the springs outside
   the encoders — the leg springs under motor encoders, the hinges under leg encoders.
4. **Three engines**: the same runs on Pinocchio's elastic plant, on MuJoCo's (its sprung
   slides) and on Drake's (its spring-dampers), CTC and ADRC on leg encoders.
5. **A bandwidth from the modes** (:func:`crusher_pin.sim.sampled_loop.choose_bandwidth`):
   the design chosen on 76 N/µm legs for each rate (2 and 10 kHz) and encoder side, checked
   on every stiffer leg of the sweep and the rigid machine; the designs chosen on 150 N/µm
   legs run 3 s of ``disturbed`` at 2 kHz (motor encoders with and without the deflection
   compensation); and the production point (10 kHz, 356 rpm, the calibrated bed fed
   forward, the constant observer, 50 kN legs) on 76 N/µm legs with the designs chosen
   there.
6. **Speed** (issue 44's target): a 20 s elastic run against the rigid one, every engine.

Writes ``validation/results/elastic_loop.{json,md,png}``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import crusher_pin as cp
from crusher_pin import io
from crusher_pin.reports import host
from crusher_pin.sim.plants import elastic as elastic_plant
from crusher_pin.sim.sampled_loop import adrc_loop, choose_bandwidth

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
DRIVE_MASS = 5.0  # [kg] CHOSEN: the reference compliance's (machine/as_built.py)
ZETA = 2e3 / (2 * np.sqrt(1.5e8 * DRIVE_MASS))  # the legs' damping ratio on the drive side
STIFFNESS = np.geomspace(1e7, 1e10, 61)  # [N/m]
DESIGNS = {  # name: (rate [Hz], ω_c/2π [Hz], ω_o/ω_c)
    "today 2 kHz": (2000.0, 40.0, 4.0),
    "production 10 kHz": (10000.0, 160.0, 4.0),
    "below the modes 2 kHz": (2000.0, 20.0, 3.0),
}
MARGINS = {"phase_margin_deg": 40.0, "ms": 1.6}


def machine(nominal, k: float):
    """The published design on legs of stiffness k [N/m] (damping at ZETA)."""
    return cp.build(nominal.replace(leg_stiffness=k, drive_mass=DRIVE_MASS,
                                    leg_damping=2 * ZETA * np.sqrt(k * DRIVE_MASS)))


def sweep(nominal) -> dict:
    """Every design's loop on every stiffness and encoder side."""
    out = {}
    machines = [machine(nominal, k) for k in STIFFNESS]
    for name, (rate, fc, ratio) in DESIGNS.items():
        w = 2 * np.pi * fc
        for side in ("leg", "drive"):
            rows = [adrc_loop(c, rate, omega_c=w, omega_o=ratio * w, encoder_side=side).as_dict()
                    for c in machines]
            ok = [r["stable"] for r in rows]
            meets = [r["stable"] and r["ms"] <= MARGINS["ms"] and (r["phase_margin_deg"] or 0)
                     >= MARGINS["phase_margin_deg"] for r in rows]
            rigid = adrc_loop(cp.load(), rate, omega_c=w, omega_o=ratio * w).as_dict()
            out[f"{name}, {side}"] = {
                "rho": [r["spectral_radius"] for r in rows], "ms": [r["ms"] for r in rows],
                "pm": [r["phase_margin_deg"] for r in rows],
                "stable_from": _softest(ok), "margins_from": _softest(meets),
                "unstable_bands": _bands(ok), "rigid": rigid}
            print(f"{name}, {side}: stable from {out[f'{name}, {side}']['stable_from']}, "
                  f"margins from {out[f'{name}, {side}']['margins_from']} N/m")
    return out


def chosen(nominal, duration: float = 3.0) -> dict:
    """Part 5 of the module docstring."""
    soft, out = machine(nominal, 7.6e7), {"designs": [], "runs": [], "production": []}
    stiffer = [machine(nominal, k) for k in STIFFNESS if k >= 7.6e7] + [cp.load()]
    for rate in (2000.0, 10000.0):
        for side in ("leg", "drive"):
            ch = choose_bandwidth(soft, rate, encoder_side=side)
            rows = [adrc_loop(c, rate, 1, ch.omega_c, ch.omega_o, side) for c in stiffer]
            out["designs"].append({
                "rate_hz": rate, "encoder_side": side, "fc_hz": ch.omega_c / (2 * np.pi),
                "ratio": ch.omega_o / ch.omega_c, "pm_deg": ch.analysis.phase_margin_deg,
                "ms": ch.analysis.ms, "stiffer_all_meet": all(r.meets() for r in rows),
                "stiffer_worst_pm_deg": min(r.phase_margin_deg for r in rows),
                "stiffer_worst_ms": max(r.ms for r in rows), "stiffer_legs": len(rows)})
            print(out["designs"][-1])
    c = machine(nominal, 1.5e8)
    for side, comp in (("leg", False), ("drive", False), ("drive", True)):
        ch = choose_bandwidth(c, 2000.0, encoder_side=side)
        t0 = time.perf_counter()
        r = cp.simulate("adrc", "disturbed", duration, crusher=c, control_rate=2000.0,
                        control_delay=1, sensing="encoders", encoder_side=side,
                        deflection_compensation=comp, gains=ch.gains)
        out["runs"].append({"encoder_side": side, "compensation": comp, "rms": _rms(r),
                            "fc_hz": ch.omega_c / (2 * np.pi), "ratio": ch.omega_o / ch.omega_c,
                            "wall_s": time.perf_counter() - t0})
        print(out["runs"][-1])
    keep = elastic_plant.STEP_FRACTION  # converged: the last run again at half the step
    elastic_plant.STEP_FRACTION = keep / 2
    try:
        r = cp.simulate("adrc", "disturbed", duration, crusher=c, control_rate=2000.0,
                        control_delay=1, sensing="encoders", encoder_side="drive",
                        deflection_compensation=True, gains=ch.gains)
        out["runs"].append(dict(out["runs"][-1], rms=_rms(r), half_step=True))
    finally:
        elastic_plant.STEP_FRACTION = keep
    prod = nominal.replace(effort_limit=5e4)
    c = machine(prod, 7.6e7)
    for side, comp in (("leg", False), ("drive", False), ("drive", True)):
        ch = choose_bandwidth(c, 10000.0, encoder_side=side, scenario="crushing",
                              reject_hz=356.0 / 60.0)
        row = {"encoder_side": side, "compensation": comp, "fc_hz": ch.omega_c / (2 * np.pi),
               "ratio": ch.omega_o / ch.omega_c}
        try:
            r = cp.simulate("adrc", "crushing", duration, 1e-3, trajectory="production",
                            crusher=c, model_params=c.params, control_rate=10000.0,
                            sensing="encoders", control_delay=1, encoder_resolution=1e-6,
                            actuator_limits=True, bed_feedforward=1.0,
                            gains=ch.gains, encoder_side=side, deflection_compensation=comp)
            row["rms"] = _rms(r)
        except cp.CrusherError as exc:
            row["failed"] = str(exc)
        out["production"].append(row)
        print(row)
    return out


def speed(nominal, duration: float = 20.0) -> dict:
    """Issue 44's speed target: a 20 s ``disturbed`` run (ADRC at 2 kHz on leg encoders) on
    150 N/µm legs on each engine against the rigid machine's on the compiled engine, one
    after the other in this process; wall times [s] and their ratios."""
    kw = dict(control_rate=2000.0, control_delay=1, sensing="encoders")
    t0 = time.perf_counter()
    cp.simulate("adrc", "disturbed", duration, **kw)
    rigid = time.perf_counter() - t0
    c, out = machine(nominal, 1.5e8), {"duration_s": duration, "rigid_s": rigid, "elastic": {}}
    for engine in ("pinocchio", "mujoco", "drake"):
        t0 = time.perf_counter()
        cp.simulate("adrc", "disturbed", duration, crusher=c, engine=engine,
                    encoder_side="leg", **kw)
        wall = time.perf_counter() - t0
        out["elastic"][engine] = {"wall_s": wall, "ratio": wall / rigid}
        print(engine, out["elastic"][engine], "rigid", rigid, flush=True)
    return out


def _bands(flags) -> list[tuple[float, float]]:
    """The stiffness ranges [N/m] (first and last grid point) where the loop is unstable."""
    out, start, prev = [], None, None
    for k, f in zip(STIFFNESS, flags):
        if not f and start is None:
            start = float(k)
        if f and start is not None:
            out.append((start, prev))
            start = None
        prev = float(k)
    if start is not None:
        out.append((start, prev))
    return out


def _softest(flags) -> float | None:
    """The softest stiffness from which every stiffer one has the property (None: none)."""
    k = None
    for kk, f in zip(STIFFNESS[::-1], flags[::-1]):
        if not f:
            break
        k = float(kk)
    return k


def _rms(r) -> dict:
    m = r.metrics()
    return {d: m[d]["rms"] for d in ("x", "y", "z", "alpha", "beta", "gamma")}


def time_domain(nominal, duration: float = 3.0) -> list[dict]:
    """The runs of the module docstring (the failures as their message)."""
    c = machine(nominal, 1.5e8)
    runs = []
    cases = [(name, side) for name in ("today 2 kHz", "below the modes 2 kHz")
             for side in ("leg", "drive")]
    for name, side in cases:
        rate, fc, ratio = DESIGNS[name]
        w = 2 * np.pi * fc
        t0 = time.perf_counter()
        row = {"design": name, "encoder_side": side, "leg_stiffness": 1.5e8}
        try:
            r = cp.simulate("adrc", "disturbed", duration, crusher=c, control_rate=rate,
                            control_delay=1, sensing="encoders", encoder_side=side,
                            gains={"omega_c": w, "omega_o": ratio * w})
            row.update(rms=_rms(r), step=r.meta["timestep"])
        except cp.CrusherError as exc:
            row.update(failed=str(exc))
        row["wall_s"] = time.perf_counter() - t0
        print(row)
        runs.append(row)
    # converged: today's design on leg encoders at half the plant's step
    keep = elastic_plant.STEP_FRACTION
    elastic_plant.STEP_FRACTION = keep / 2
    try:
        rate, fc, ratio = DESIGNS["today 2 kHz"]
        w = 2 * np.pi * fc
        r = cp.simulate("adrc", "disturbed", duration, crusher=c, control_rate=rate,
                        control_delay=1, sensing="encoders", encoder_side="leg",
                        gains={"omega_c": w, "omega_o": ratio * w})
        runs.append({"design": "today 2 kHz", "encoder_side": "leg", "half_step": True,
                     "rms": _rms(r), "step": r.meta["timestep"]})
    finally:
        elastic_plant.STEP_FRACTION = keep
    rigid = cp.simulate("adrc", "disturbed", duration, control_rate=2000.0, control_delay=1,
                        sensing="encoders")
    runs.append({"design": "today 2 kHz", "encoder_side": "rigid machine", "rms": _rms(rigid)})
    return runs


def compensation(nominal, duration: float = 1.5) -> list[dict]:
    """Deflection compensation off and on (RMS over t >= 1 s): motor encoders on 150 N/µm
    legs with the design below the modes (the leg springs outside the encoders), and encoders
    across the legs on the reference compliance with today's design (the hinges outside)."""
    from crusher_pin.reports.modes import machine as reference

    cases = [("legs 150 N/µm, drive encoders, below the modes 2 kHz", machine(nominal, 1.5e8),
              "drive", "below the modes 2 kHz"),
             ("reference compliance, leg encoders, today 2 kHz", cp.build(reference()), "leg",
              "today 2 kHz")]
    out = []
    for label, c, side, design in cases:
        rate, fc, ratio = DESIGNS[design]
        w = 2 * np.pi * fc
        for on in (False, True):
            r = cp.simulate("adrc", "disturbed", duration, crusher=c, control_rate=rate,
                            control_delay=1, sensing="encoders", encoder_side=side,
                            deflection_compensation=on,
                            gains={"omega_c": w, "omega_o": ratio * w})
            mean = r.error[r.t >= 1.0].mean(axis=0)
            out.append({"case": label, "compensation": on, "rms": _rms(r),
                        "mean_z": float(mean[2])})
            print(out[-1])
    return out


def engines(nominal, duration: float = 3.0) -> list[dict]:
    """The elastic machine (150 N/µm legs) on Pinocchio's elastic plant, MuJoCo's and Drake's:
    CTC continuous and ADRC at 2 kHz on leg encoders, RMS over t >= 1 s and the wall time."""
    try:
        import mujoco  # noqa: F401
        import pydrake  # noqa: F401
    except ImportError:
        return []
    c = machine(nominal, 1.5e8)
    out = []
    for law, kw in (("ctc", {}), ("adrc", {"control_rate": 2000.0, "control_delay": 1,
                                           "sensing": "encoders", "encoder_side": "leg"})):
        for engine in ("pinocchio", "mujoco", "drake"):
            r = cp.simulate(law, "disturbed", duration, crusher=c, engine=engine, **kw)
            out.append({"law": law, "engine": engine, "rms": _rms(r),
                        "wall_s": r.meta["wall_time"], "loop_residual": r.max_loop_residual})
            print(out[-1])
    return out


def plot(res: dict, path: Path) -> None:
    """ρ against the legs' stiffness, every design and side."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for name, r in res["sweep"].items():
        ax.semilogx(np.array(res["stiffness"]) / 1e6, r["rho"], "-" if "leg" in name else "--",
                    label=name)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.axvline(76, color="0.5", lw=0.6, ls=":")
    ax.set_xlabel("leg stiffness [N/µm]")
    ax.set_ylabel("spectral radius of the sampled loop")
    ax.set_ylim(0.85, 2.0)
    ax.set_title("ADRC on elastic legs (drive side 5 kg): < 1 stable", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, format="png", dpi=110)
    plt.close(fig)


def _k(v) -> str:
    return "none" if v is None else f"{v / 1e6:.0f} N/µm"


def markdown(res: dict) -> str:
    """The report's text."""
    lines = ["# ADRC on the elastic machine", "",
             f"Written by `python validation/elastic_loop.py` {host.sentence(res['host'])}.", "",
             "Linear sweep: the sampled loop on legs of 10-10,000 N/µm (drive side 5 kg), the "
             "softest legs from which it is stable and from which it meets PM >= 40°, "
             "Ms <= 1.6:", "",
             "| design, encoders | stable from | unstable between | margins from | rigid "
             "machine: PM, Ms |", "|---|---|---|---|---|"]
    for name, r in res["sweep"].items():
        rg = r["rigid"]
        pm = "—" if rg["phase_margin_deg"] is None else f"{rg['phase_margin_deg']:.0f}°"
        bands = ", ".join((f"≤ {b / 1e6:.0f}" if a <= STIFFNESS[0] else f"≈ {a / 1e6:.0f}"
                           if a == b else f"{a / 1e6:.0f}-{b / 1e6:.0f}")
                          for a, b in r["unstable_bands"]) or "—"
        lines.append(f"| {name} | {_k(r['stable_from'])} | {bands} N/µm | "
                     f"{_k(r['margins_from'])} | {pm}, {rg['ms']:.2f} |")
    lines += ["", "Time domain, 150 N/µm legs, `disturbed` at 2 kHz on 1 µm encoders "
              "(RMS over t >= 1 s of 3 s):", "",
              "| design | encoders | x [µm] | z [µm] | α [µrad] | γ [µrad] |",
              "|---|---|---|---|---|---|"]
    for r in res["time_domain"]:
        tag = " (half step)" if r.get("half_step") else ""
        if "failed" in r:
            lines.append(f"| {r['design']} | {r['encoder_side']} | unstable: "
                         f"{r['failed'][:90]} | | | |")
            continue
        e = r["rms"]
        lines.append(f"| {r['design']}{tag} | {r['encoder_side']} | {e['x'] * 1e6:.2g} | "
                     f"{e['z'] * 1e6:.2g} | {e['alpha'] * 1e6:.2g} | {e['gamma'] * 1e6:.2g} |")
    lines += ["", "Deflection compensation (the readings corrected by the predicted deflection "
              "of the springs outside the encoders, the force low-passed at "
              "20 Hz; 1.5 s, RMS over t >= 1 s):", "",
              "| case | compensation | x [µm] | z [µm] | mean z [µm] | α [µrad] |",
              "|---|---|---|---|---|---|"]
    for r in res.get("compensation", []):
        e = r["rms"]
        lines.append(f"| {r['case']} | {'on' if r['compensation'] else 'off'} | "
                     f"{e['x'] * 1e6:.2g} | {e['z'] * 1e6:.2g} | {r['mean_z'] * 1e6:.2g} | "
                     f"{e['alpha'] * 1e6:.2g} |")
    if res.get("engines"):
        lines += ["", "Three engines on the elastic machine (150 N/µm legs, 3 s `disturbed`, RMS over "
                  "t >= 1 s):", "", "| law | engine | x [µm] | z [µm] | α [µrad] | wall [s] | "
                  "loop closure [m] |", "|---|---|---|---|---|---|---|"]
        for r in res["engines"]:
            e = r["rms"]
            g = ".3g" if r["law"] == "ctc" else ".2g"  # ADRC's sub-µm errors hold 2 digits
            lines.append(f"| {r['law']} | {r['engine']} | {e['x'] * 1e6:{g}} | "
                         f"{e['z'] * 1e6:{g}} | {e['alpha'] * 1e6:{g}} | {r['wall_s']:.1f} | "
                         f"{r['loop_residual']:.0e} |")
    ch = res.get("chosen")
    if ch:
        lines += ["", "A bandwidth from the modes (`choose_bandwidth`: the highest ω_c of the "
                  "highest band meeting PM >= 40°, Ms <= 1.6, ω_o/ω_c in 2, 3, 4, the best "
                  "rejection at 1 Hz), chosen on 76 N/µm legs and checked on every stiffer "
                  "leg of the sweep and the rigid machine:", "",
                  "| rate | encoders | ω_c/2π [Hz] | ω_o/ω_c | PM, Ms at 76 N/µm | worst PM, Ms "
                  "on stiffer legs | all meet |", "|---|---|---|---|---|---|---|"]
        for d in ch["designs"]:
            lines.append(f"| {d['rate_hz'] / 1e3:g} kHz | {d['encoder_side']} | "
                         f"{d['fc_hz']:.1f} | {d['ratio']:g} | {d['pm_deg']:.0f}°, "
                         f"{d['ms']:.2f} | {d['stiffer_worst_pm_deg']:.0f}°, "
                         f"{d['stiffer_worst_ms']:.2f} ({d['stiffer_legs']} machines) | "
                         f"{'yes' if d['stiffer_all_meet'] else 'NO'} |")
        lines += ["", "The designs chosen on 150 N/µm legs, 3 s of `disturbed` at 2 kHz (RMS "
                  "over t >= 1 s):", "", "| encoders | compensation | ω_c/2π [Hz], ω_o/ω_c | "
                  "x [µm] | z [µm] | α [µrad] | β [µrad] |", "|---|---|---|---|---|---|---|"]
        for r in ch["runs"]:
            e = r["rms"]
            tag = " (half step)" if r.get("half_step") else ""
            lines.append(f"| {r['encoder_side']}{tag} | {'on' if r['compensation'] else 'off'} | "
                         f"{r['fc_hz']:.1f}, {r['ratio']:g} | {e['x'] * 1e6:.2g} | "
                         f"{e['z'] * 1e6:.2g} | {e['alpha'] * 1e6:.2g} | {e['beta'] * 1e6:.2g} |")
        lines += ["", "The production point (10 kHz, 356 rpm, the calibrated bed fed forward, "
                  "50 kN legs) on 76 N/µm legs with the designs chosen there (3 s, RMS over "
                  "t >= 1 s):", "", "| encoders | compensation | ω_c/2π [Hz], ω_o/ω_c | x [µm] | "
                  "z [µm] | α [µrad] |", "|---|---|---|---|---|---|"]
        for r in ch["production"]:
            head = (f"| {r['encoder_side']} | {'on' if r['compensation'] else 'off'} | "
                    f"{r['fc_hz']:.1f}, {r['ratio']:g} |")
            if "failed" in r:
                lines.append(f"{head} failed: {r['failed'][:90]} | | |")
            else:
                e = r["rms"]
                lines.append(f"{head} {e['x'] * 1e6:.3g} | {e['z'] * 1e6:.3g} | "
                             f"{e['alpha'] * 1e6:.3g} |")
    sp = res.get("speed")
    if sp:
        lines += ["", f"Speed ({sp['duration_s']:g} s of `disturbed`, ADRC at 2 kHz on leg "
                  f"encoders, one process): the rigid machine on the compiled engine "
                  f"{sp['rigid_s']:.2f} s; the elastic machine (150 N/µm legs) " + ", ".join(
                      f"{e} {sp['elastic'][e]['wall_s']:.1f} s ({sp['elastic'][e]['ratio']:.0f}×)"
                      for e in ("pinocchio", "mujoco", "drake") if e in sp["elastic"])
                  + " (target 3×)."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    """Run every part (or one, merged); write the results."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument("--duration", type=float, default=3.0)
    ap.add_argument("--only", choices=("chosen", "speed"), default=None,
                    help="run that part alone and merge it into the existing result file")
    args = ap.parse_args(argv)
    if args.only:
        import json

        res = json.loads((args.out / "elastic_loop.json").read_text())
        res[args.only] = (chosen(cp.load().params, args.duration) if args.only == "chosen"
                          else speed(cp.load().params))
        io.write_json(args.out / "elastic_loop.json", res)
        io.write_text(args.out / "elastic_loop.md", markdown(res))
        print(f"wrote {args.out / 'elastic_loop.md'}")
        return 0
    nominal = cp.load().params
    res = {"host": host.describe(), "stiffness": STIFFNESS.tolist(), "sweep": sweep(nominal),
           "time_domain": time_domain(nominal, args.duration),
           "compensation": compensation(nominal), "engines": engines(nominal, args.duration),
           "chosen": chosen(nominal, args.duration), "speed": speed(nominal)}
    args.out.mkdir(parents=True, exist_ok=True)
    io.write_json(args.out / "elastic_loop.json", res)
    io.write_text(args.out / "elastic_loop.md", markdown(res))
    plot(res, args.out / "elastic_loop.png")
    print(f"wrote {args.out / 'elastic_loop.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
