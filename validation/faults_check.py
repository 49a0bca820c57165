"""Tramp and faults (docs/faults.md, issue 46): what the supervisor detects and what the machine
survives, measured at the production point (356 rpm, the calibrated bed fed forward, 50 kN
legs saturating, ADRC ω_c = 2π·60 at 2 kHz on 1 µm leg encoders, one sample of delay).

1. **Tramp**: a steel block midway between the closed-side and the open-side setting at the
   discharge, and one as large as the open side, entering at 1.5 s; with and without the
   supervisor (recorded every sample): first contact, detection, the block's peak contact
   force and exit, the legs' peak force against the rating, the least stroke margin, the
   least liner gap anywhere on the mantle, and the accuracy once back on the gyration (RMS
   over the last second) against the same run without tramp.
2. **Faults**: each kind on leg 1 at 1.2 s (a feed surge: the bed 3× for a second), 2.5 s runs
   with the supervisor: detection delay, action, whether the run survived or where it ended,
   the legs' peak force, the least stroke margin and liner gap.
3. **No false alarm**: 20 s fault-free runs with the supervisor at the paper's point
   (`disturbed`, 2 kHz) and the production point (2 and 10 kHz), and the
   `crushing_production` study's runs (every controller, bed scale, with and without the bed
   model) at 20 s with the supervisor, on Dask: their events (none expected).
4. **Cost**: the compiled controller step's time per sample with and without the supervisor
   (the same fault-free production run's readings, the two steps in turn).
5. **10 kHz**: the open-side block at the production point on the 10 kHz design (ω_c =
   2π·160, ω_o = 4·ω_c, the observer holding the gyration's harmonic): its events and the
   accuracy over the last second.
6. **Converged**: the midway block's run again at the plant's tolerance ÷ 10 and at half the
   output interval (the block's descent is updated once an interval): its first contact,
   detection, exit, peak contact force and final accuracy.

Writes ``validation/results/faults.{json,md}``. ``--figure`` draws
``validation/results/faults_study.png`` from the `faults` and `faults_paper` studies' tables
(``python validation/run_studies.py faults faults_paper``): per kind of fault, the share of
runs that end as they should with and without the supervisor, and the detection delays.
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
RATING = 5e4  # [N] the production legs'
FC = 60.0  # [Hz] ADRC's ω_c/2π at 2 kHz (validation/production_control.py)
FAULTS = [{"kind": "encoder_freeze", "leg": 1}, {"kind": "encoder_dropout", "leg": 1},
          {"kind": "encoder_step", "leg": 1, "value": 2e-4},
          {"kind": "encoder_drift", "leg": 1, "value": 1e-3},
          {"kind": "force_loss", "leg": 1}, {"kind": "force_stuck", "leg": 1},
          {"kind": "force_limited", "leg": 1, "value": 0.3},
          {"kind": "feed_surge", "value": 3.0}]


def production(duration: float, dt: float = 1e-3, rate: float = 2000.0, fc: float = FC,
               **extra):
    """A production run (the module docstring's settings), recorded every ``dt`` [s]."""
    nominal = cp.default_parameters()
    plant = cp.build(nominal.replace(effort_limit=RATING))
    wc = 2 * np.pi * fc
    return cp.simulate("adrc", "crushing", duration, dt, trajectory="production",
                       crusher=plant, model_params=nominal, control_rate=rate,
                       sensing="encoders", control_delay=1, encoder_resolution=1e-6,
                       actuator_limits=True, bed_feedforward=1.0,
                       gains={"omega_c": wc, "omega_o": 4 * wc}, **extra)


def _figures(r) -> dict:
    """The legs' peak force, the least stroke margin and liner gap of a result."""
    p = cp.default_parameters()
    margin = float(min(r.leg_lengths.min() - p.stroke_min, p.stroke_max - r.leg_lengths.max()))
    gaps = [float(np.nanmin(p.chamber.gap(X)[0])) for X in r.X[::5]]
    return {"peak_force_n": float(np.abs(r.tau).max()), "stroke_margin_m": margin,
            "least_gap_m": float(min(gaps)), "css_min_m": float(r.css[:, 0].min()),
            "ended": r.meta.get("ended"), "t_end": float(r.t[-1])}


def _rms_last(r, seconds: float = 1.0) -> dict:
    sel = r.t >= r.t[-1] - seconds
    e = r.error[sel]
    return {d: float(np.sqrt(np.mean(e[:, i] ** 2))) for i, d in enumerate(
        ("x", "y", "z", "alpha", "beta", "gamma"))}


def tramp(duration: float = 3.5) -> dict:
    """Part 1."""
    from crusher_pin.control.trajectory import PrecessionTrajectory
    from crusher_pin.sim.setup import resolve_config, tramp_load

    cfg = resolve_config(scenario="crushing", trajectory="production", control_rate=2000.0,
                         duration=duration, tramp=[{"time": 1.0, "size": 0.01, "angle": 0.0}])
    p = cp.default_parameters()
    ref = PrecessionTrajectory(cfg.d, cfg.theta, cfg.omega, params=p,
                               soft_start=cfg.soft_start)
    oss = tramp_load(cfg, cp.build(p), ref).oss
    t0 = time.perf_counter()
    clean = production(duration)
    out = {"oss_m": oss, "css_m": float(clean.css[:, 1].mean()),
           "clean": {"rms_last_s": _rms_last(clean), **_figures(clean),
                     "wall_s": time.perf_counter() - t0}, "runs": []}
    for label, size in (("midway", 0.5 * (oss + out["css_m"])), ("open side", oss)):
        for supervised in (True, False):
            t0 = time.perf_counter()
            row = {"block": label, "size_m": size, "supervisor": supervised}
            try:
                # recorded every sample: the block's first contact to 0.5 ms
                r = production(duration, dt=5e-4, supervisor=supervised,
                               tramp=[{"time": 1.5, "size": size, "angle": 0.7}])
                ev = next(e for e in r.events if e["kind"] == "tramp")
                row.update(event=ev, false_alarms=[e for e in r.events
                                                   if e["kind"] == "false_alarm"],
                           rms_last_s=_rms_last(r), **_figures(r))
            except cp.CrusherError as exc:
                row["failed"] = str(exc)
            row["wall_s"] = time.perf_counter() - t0
            print(row, flush=True)
            out["runs"].append(row)
    return out


def tramp_10k(size: float, duration: float = 3.5) -> dict:
    """Part 5."""
    t0 = time.perf_counter()
    r = production(duration, dt=5e-4, rate=10000.0, fc=160.0, observer_harmonics=[1],
                   tramp=[{"time": 1.5, "size": size, "angle": 0.7}])
    out = {"size_m": size, "events": r.events, "rms_last_s": _rms_last(r), **_figures(r),
           "wall_s": time.perf_counter() - t0}
    print(out, flush=True)
    return out


def converged(duration: float = 3.5) -> list[dict]:
    """Part 6."""
    from crusher_pin.sim.config import DEFAULT_TOLERANCE

    out = []
    for label, kw in (("as run", {"dt": 5e-4}),
                      ("tolerance ÷ 10", {"dt": 5e-4, "tolerance": DEFAULT_TOLERANCE / 10}),
                      ("output interval ÷ 2", {"dt": 2.5e-4})):
        r = production(duration, tramp=[{"time": 1.5, "size": 0.0717, "angle": 0.7}], **kw)
        e = next(x for x in r.events if x["kind"] == "tramp")
        out.append({"case": label, "first_contact": e["first_contact"],
                    "detected_at": e["detected_at"], "left": e["left"],
                    "peak_force_n": e["peak_force_n"], "rms_last_s": _rms_last(r)})
        print(out[-1], flush=True)
    return out


def faults(duration: float = 2.5) -> list[dict]:
    """Part 2."""
    out = []
    for f in FAULTS:
        t0 = time.perf_counter()
        row = {"fault": dict(f, time=1.2)}
        try:
            r = production(duration, faults=[dict(f, time=1.2)])
            ev = next(e for e in r.events if e["kind"] == f["kind"])
            row.update(event=ev, false_alarms=[e for e in r.events if e["kind"] == "false_alarm"],
                       **_figures(r))
        except cp.CrusherError as exc:
            row["failed"] = str(exc)
        row["wall_s"] = time.perf_counter() - t0
        print(row, flush=True)
        out.append(row)
    return out


def clean(duration: float = 20.0) -> list[dict]:
    """Part 3: the paper's point, the production point at 2 and 10 kHz."""
    out = []
    for point in ("paper", "production", "production, 10 kHz"):
        t0 = time.perf_counter()
        if point == "paper":
            r = cp.simulate("adrc", "disturbed", duration, control_rate=2000.0,
                            control_delay=1, sensing="encoders", supervisor=True)
        elif point == "production":
            r = production(duration, supervisor=True)
        else:
            r = production(duration, rate=10000.0, fc=160.0, observer_harmonics=[1],
                           supervisor=True)
        row = {"point": point, "duration_s": duration, "events": r.events,
               "envelope": r.meta["supervisor_envelope"],
               "rating_n": r.meta["effort_limit"], "wall_s": time.perf_counter() - t0}
        print(row, flush=True)
        out.append(row)
    return out


def clean_study(duration: float = 20.0, workers: int = 2) -> dict:
    """Part 3, the study: `crushing_production` (every controller, bed scale and bed model)
    with the supervisor and ``duration`` [s] runs, on Dask: each run's false alarms, or its
    failure (as in the study: a controller that cannot hold the bed)."""
    import tempfile

    import tomllib

    from crusher_pin import study

    table = tomllib.loads(study.SHIPPED["crushing_production"].read_text())
    table["study"].update(name="crushing_production_supervised", duration=duration,
                          supervisor=True)
    with tempfile.TemporaryDirectory() as tmp:
        res = study.run(table, Path(tmp), workers=workers, progress=False)
        rows = res.table
    keep = ("controller", "material_scale", "bed_feedforward", "status", "message",
            "false_alarms", "rms_x", "rms_alpha")
    runs = [{k: (v.item() if hasattr(v, "item") else v) for k, v in row.items() if k in keep}
            for row in rows.to_dict("records")]
    ok = [r for r in runs if r["status"] == "ok"]
    return {"duration_s": duration, "runs": runs, "ok": len(ok),
            "false_alarms": int(sum(r["false_alarms"] for r in ok))}


def cost(duration: float = 5.0) -> dict:
    """Part 4: the compiled controller step with and without the supervisor, on the same
    readings (a fault-free production run's, every sample), the two steps called in turn at
    each sample, each call timed (perf_counter_ns, the Python call included, the same in
    both): the medians and their difference."""
    from crusher_pin import _compiled
    from crusher_pin.sim.simulation import (
        make_digital_controller,
        reference_and_controller,
        resolve_config,
    )

    nominal = cp.default_parameters()
    plant = cp.build(nominal.replace(effort_limit=RATING))
    r = production(duration, dt=5e-4, supervisor=True)
    assert not r.events and r.meta["chain"] == "compiled", r.events
    wc = 2 * np.pi * FC
    steps = {}
    for supervised in (False, True):
        cfg = resolve_config(controller="adrc", scenario="crushing", duration=duration,
                             dt=5e-4, trajectory="production", control_rate=2000.0,
                             sensing="encoders", control_delay=1, encoder_resolution=1e-6,
                             actuator_limits=True, bed_feedforward=1.0,
                             gains={"omega_c": wc, "omega_o": 4 * wc}, supervisor=supervised)
        traj, ctrl = reference_and_controller(cfg, plant, nominal)
        dc = make_digital_controller(cfg, plant, traj, ctrl, nominal)
        dc.reset(r.X[0], r.Xd[0], hold=cfg.soft_start > 0)
        assert (dc.compiled.supervisor is not None) == supervised
        steps[supervised] = dc.compiled
    ns = {False: np.empty(len(r.t)), True: np.empty(len(r.t))}
    outs = {k: (np.zeros(6), *(np.zeros(6) for _ in range(4))) for k in steps}
    for k, t in enumerate(r.t):
        reading = np.ascontiguousarray(r.l_measured[k])
        for supervised in ((False, True) if k % 2 else (True, False)):  # in turn
            h, out = steps[supervised].handle, outs[supervised]
            t0 = time.perf_counter_ns()
            _compiled.chain_step(h, float(t), reading, *out)
            ns[supervised][k] = time.perf_counter_ns() - t0
    agree = float(np.abs(outs[True][0] - outs[False][0]).max())  # no action: the same command
    events = _compiled.chain_events(steps[True].handle)[0]
    med = {k: float(np.median(v)) * 1e-9 for k, v in ns.items()}
    return {"samples": len(r.t), "without_median_s": med[False], "with_median_s": med[True],
            "with_p999_s": float(np.quantile(ns[True], 0.999)) * 1e-9,
            "per_sample_s": med[True] - med[False], "target_s": 2e-6,
            "met": med[True] - med[False] <= 2e-6, "detections": int(events),
            "last_command_difference_n": agree}


STUDIES = RESULTS / "studies"


def study_summary(results: Path = RESULTS) -> dict:
    """Per study and kind of fault: runs, detected (supervisor on), the detection delays
    [s] (their median and largest), and the runs that end as they should — to their end, or
    recorded after a detection — with and without the supervisor."""
    import pandas as pd

    out = {}
    for name in ("faults", "faults_paper"):
        path = results / "studies" / name / "runs.parquet"
        if not path.is_file():
            continue
        f = pd.read_parquet(path)
        rows = {}
        for kind, g in f.groupby(f["fault"].str.split(" ").str[0], sort=False):
            on, off = g[g["supervisor"]], g[~g["supervisor"]]
            seen = on[on["status"] == "ok"]["detected_after"].dropna()
            rows[kind] = {"runs": int(len(on)), "detected": int(len(seen)),
                          "delay_median_s": float(seen.median()) if len(seen) else None,
                          "delay_max_s": float(seen.max()) if len(seen) else None,
                          "false_alarms": int(on["false_alarms"].fillna(0).sum()),
                          "ran_to_end_on": int(((on["status"] == "ok")
                                                & on["ended_at"].isna()).sum()),
                          "ended_recorded_on": int(on["ended_at"].notna().sum()),
                          "ok_off": int(((off["status"] == "ok")
                                         & off["ended_at"].isna()).sum()),
                          "runs_off": int(len(off))}
        out[name] = rows
    return out


def figure(summary: dict, path: Path) -> Path:
    """The study figure (module docstring)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(summary), figsize=(6.5 * len(summary), 4.4),
                             squeeze=False)
    for ax, (name, rows) in zip(axes[0], summary.items()):
        kinds = list(rows)
        y = np.arange(len(kinds))
        on = [rows[k]["ran_to_end_on"] / rows[k]["runs"] for k in kinds]
        rec = [rows[k]["ended_recorded_on"] / rows[k]["runs"] for k in kinds]
        off = [rows[k]["ok_off"] / max(1, rows[k]["runs_off"]) for k in kinds]
        ax.barh(y - 0.2, on, height=0.4, color="tab:green", label="supervisor: ran to its end")
        ax.barh(y - 0.2, rec, left=on, height=0.4, color="tab:olive",
                label="supervisor: ended, recorded")
        ax.barh(y + 0.2, off, height=0.4, color="tab:gray", label="no supervisor: ran to its end")
        for k, kind in enumerate(kinds):
            d = rows[kind]["delay_max_s"]
            ax.text(1.02, k, "not detected" if d is None else f"≤ {1e3 * d:.1f} ms",
                    va="center", fontsize=7)
        ax.set_yticks(y, kinds, fontsize=8)
        ax.invert_yaxis()
        ax.set_xlim(0, 1.25)
        ax.set_xlabel("share of the runs (every leg, three onsets)")
        ax.set_title(f"{name}: detection delay at the right", fontsize=9)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=3,
                  frameon=False)
    fig.tight_layout()
    path = io.savefig(fig, path, dpi=110)
    plt.close(fig)
    return path


def _ms(v):
    return "–" if v is None else f"{1e3 * v:.1f} ms"


def markdown(res: dict) -> str:
    """The report's text."""
    lines = ["# Tramp and faults", "",
             f"Written by `python validation/faults_check.py` {host.sentence(res['host'])}.", "",
             "The production point (356 rpm, the calibrated bed fed forward, 50 kN legs "
             "saturating, ADRC ω_c = 2π·60 at 2 kHz, 1 µm leg encoders, one sample of delay).",
             ""]
    t = res["tramp"]
    lines += [f"Tramp (the reference's closed side {1e3 * t['css_m']:.1f} mm, open side "
              f"{1e3 * t['oss_m']:.1f} mm at the discharge; the block at 1.5 s, 0.7 rad):", "",
              "| block | supervisor | first contact → detected | block's peak force | left at | "
              "legs' peak [kN] | stroke margin [mm] | least gap [mm] | x, α RMS last 1 s "
              "[µm, µrad] |", "|---|---|---|---|---|---|---|---|---|"]
    for r in t["runs"]:
        head = f"| {r['block']} ({1e3 * r['size_m']:.1f} mm) | {'on' if r['supervisor'] else 'off'} |"
        if "failed" in r:
            lines.append(f"{head} failed: {r['failed'][:90]} | | | | | | |")
            continue
        e = r["event"]
        det = ("not detected" if e["detected_at"] is None or e["first_contact"] is None else
               f"{e['first_contact']:.3f} s → +{_ms(e['detected_at'] - e['first_contact'])}")
        left = "still in" if e["left"] is None else f"{e['left']:.3f} s"
        q = r["rms_last_s"]
        lines.append(f"{head} {det} | {e['peak_force_n'] / 1e3:.0f} kN | {left} | "
                     f"{r['peak_force_n'] / 1e3:.1f} | {1e3 * r['stroke_margin_m']:.1f} | "
                     f"{1e3 * r['least_gap_m']:.1f} | {1e6 * q['x']:.3g}, {1e6 * q['alpha']:.3g} |")
    c = t["clean"]
    lines += ["", f"Without tramp the same run holds x {1e6 * c['rms_last_s']['x']:.3g} µm, α "
              f"{1e6 * c['rms_last_s']['alpha']:.3g} µrad RMS over its last second.", "",
              "Faults on leg 1 at 1.2 s (a feed surge: the bed 3× for a second), the "
              "supervisor on:", "",
              "| fault | detected after | action | outcome | legs' peak [kN] | stroke margin "
              "[mm] | least gap [mm] |", "|---|---|---|---|---|---|---|"]
    for r in res["faults"]:
        f = r["fault"]
        name = f["kind"] + ("" if "value" not in f else f" ({f['value']:g})")
        if "failed" in r:
            lines.append(f"| {name} | | | failed: {r['failed'][:90]} | | | |")
            continue
        e = r["event"]
        det = "not detected" if e["detected_at"] is None else _ms(e["detected_at"] - e["time"])
        outcome = ("ran to its end" if r["ended"] is None else
                   f"ended at {r['ended']['time']:.3f} s "
                   f"({r['ended']['why'].split(': ', 1)[-1][:70]})")
        if r["false_alarms"]:
            outcome += f"; {len(r['false_alarms'])} false alarm(s)"
        lines.append(f"| {name} | {det} | {e['action'] or '–'} | {outcome} | "
                     f"{r['peak_force_n'] / 1e3:.1f} | {1e3 * r['stroke_margin_m']:.1f} | "
                     f"{1e3 * r['least_gap_m']:.1f} |")
    lines += ["", "Fault-free runs with the supervisor:", ""]
    for r in res["clean"]:
        env = r["envelope"]
        lines.append(f"- {r['point']}, {r['duration_s']:g} s: "
                     + ("no event" if not r["events"] else
                        f"{len(r['events'])} event(s): {r['events'][0]}")
                     + f"; the largest leg-force residual {env['residual_n']:.0f} N "
                     f"({env['residual_n'] / r['rating_n']:.3f} of the rating), the largest "
                     f"reading innovation {1e6 * env['innovation_m']:.2g} µm")
    if res.get("clean_study"):
        c = res["clean_study"]
        failed = [r for r in c["runs"] if r["status"] != "ok"]
        lines += [f"- the `crushing_production` study with the supervisor, {c['duration_s']:g} s "
                  f"runs (every controller, bed scale and bed model): {c['false_alarms']} false "
                  f"alarm(s) in the {c['ok']} runs that hold the bed"
                  + ("" if not failed else
                     f"; {len(failed)} fail as they do without the supervisor (the study's "
                     f"controllers that cannot hold the bed: "
                     + ", ".join(sorted({f"{r['controller']}" for r in failed})) + ")")]
    if res.get("tramp_10k"):
        r = res["tramp_10k"]
        b = next(e for e in r["events"] if e["kind"] == "tramp")
        alarms = [e for e in r["events"] if e["kind"] == "false_alarm"]
        text = (f"At 10 kHz (ω_c = 2π·160, the harmonic observer) the open-side block "
                f"({1e3 * r['size_m']:.1f} mm): first contact {b['first_contact']:.4f} s, "
                f"detected {b['detected_at']:.4f} s, left {b['left']:.3f} s")
        if alarms:
            text += (f"; then {len(alarms)} more overload(s) with nothing in the chamber, on "
                     f"the return to the gyration (the first at "
                     f"{alarms[0]['detected_at']:.3f} s)")
        q = r["rms_last_s"]
        lines += ["", text + f"; x, α RMS over the last second {1e6 * q['x']:,.0f} µm, "
                  f"{1e6 * q['alpha']:,.0f} µrad."]
    if res.get("converged"):
        lines += ["", "Converged (the midway block's run, supervisor on):", "",
                  "| run | first contact | detected | left | block's peak force | x, α RMS last "
                  "1 s [µm, µrad] |", "|---|---|---|---|---|---|"]
        for c in res["converged"]:
            q = c["rms_last_s"]
            lines.append(f"| {c['case']} | {c['first_contact']:.4f} s | {c['detected_at']:.4f} s "
                         f"| {c['left']:.4f} s | {c['peak_force_n'] / 1e3:.1f} kN | "
                         f"{1e6 * q['x']:.2f}, {1e6 * q['alpha']:.1f} |")
    k = res["cost"]
    lines += ["", f"The supervisor, compiled into the controller step, costs "
              f"{1e6 * k['per_sample_s']:.2f} µs a sample (median "
              f"{1e6 * k['with_median_s']:.2f} µs with it, {1e6 * k['without_median_s']:.2f} µs "
              f"without, the Python call included in both; p99.9 "
              f"{1e6 * k['with_p999_s']:.1f} µs with it) on {k['samples']} samples of the "
              f"fault-free production run at 2 kHz, the two steps called in turn: target "
              f"≤ 2 µs {'met' if k['met'] else 'not met'}."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    """Run the six parts (or one, merged: ``--only``); write the results."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument("--only", choices=("converged", "cost", "clean", "clean_study"),
                    default=None,
                    help="run that part alone and merge it into faults.json")
    ap.add_argument("--figure", action="store_true",
                    help="only draw the fault studies' figure (faults_study.png)")
    args = ap.parse_args(argv)
    if args.figure:
        print(f"wrote {figure(study_summary(args.out), args.out / 'faults_study.png')}")
        return 0
    if args.only:  # that part alone, merged into the result file
        import json

        res = json.loads((args.out / "faults.json").read_text())
        res[args.only] = {"converged": converged, "cost": cost, "clean": clean,
                          "clean_study": clean_study}[args.only]()
        io.write_json(args.out / "faults.json", res)
        io.write_text(args.out / "faults.md", markdown(res))
        print(f"wrote {args.out / 'faults.md'}")
        return 0
    res = {"host": host.describe(), "tramp": tramp(), "faults": faults(), "clean": clean(),
           "clean_study": clean_study(), "cost": cost(), "tramp_10k": tramp_10k(0.0871),
           "converged": converged()}
    args.out.mkdir(parents=True, exist_ok=True)
    io.write_json(args.out / "faults.json", res)
    io.write_text(args.out / "faults.md", markdown(res))
    print(f"wrote {args.out / 'faults.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
