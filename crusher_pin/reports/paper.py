"""Reports: the cross-validation and the reproduction of the paper's comparison.

Both write JSON, Markdown and PNG files atomically into a results folder; the
scripts in ``validation/`` and the ``crusher-pin`` command line call them.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

from .. import io
from ..errors import ConfigurationError
from ..machine.lagrange import LagrangeModel
from ..machine.model import load
from ..sim.simulation import DEFAULT_TOLERANCE
from . import crossval

TOLERANCE = 1e-10  # max relative error, every quantity
SKEW_TOLERANCE = 1e-9  # Ṁ − 2C skew part, limited by Ṁ's finite differences (1.3e-10 measured)
ENERGY_TOLERANCE = 1e-8  # [J] over 5 s at 1 ms (kinetic energy ~0.15 J)
LOOP_TOLERANCE = 1e-9  # [m]


def plot_cross_validation(results: dict, path: Path) -> None:
    """Histogram of the log10 relative errors of every quantity."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    bins = np.linspace(-18, -8, 61)
    for r in results.values():
        ax.hist(np.log10(np.maximum(r.errors, 1e-18)), bins=bins, histtype="step", label=r.name)
    ax.axvline(np.log10(TOLERANCE), color="k", ls="--", label="tolerance")
    ax.set_xlabel("log10 relative error (Pinocchio vs Lagrange)")
    ax.set_ylabel("states")
    ax.set_title(f"Cross-validation over {len(next(iter(results.values())).errors)} random states")
    ax.legend(fontsize=8)
    fig.tight_layout()
    io.savefig(fig, path, dpi=120)
    plt.close(fig)


def cross_validation(out: Path, n: int = 2000, seed: int = 0, passive: bool = True,
                     progress: bool = True) -> bool:
    """Run the comparison; write JSON, Markdown and PNG into ``out``; 0 when all pass."""
    c = load(with_visuals=False)
    lm = LagrangeModel(c.params)
    states = crossval.crusher_states(c, n, seed)
    t0 = time.perf_counter()
    quantities = crossval.crusher_quantities(c, lm)
    results: dict = {}
    chunk = max(1, n // 20)
    tty = sys.stderr.isatty()
    for k in range(0, n, chunk):
        part = crossval.compare(quantities, states[k:k + chunk])
        for name, r in part.items():
            prev = results.get(name)
            errs = r.errors if prev is None else np.concatenate([prev.errors, r.errors])
            results[name] = crossval.Comparison(name, errs)
        if progress:  # a terminal redraws one line; a file or pipe gets whole lines
            text = f"  compared {min(k + chunk, n)}/{n} states"
            print("\r" + text if tty else text, end="" if tty else "\n", file=sys.stderr)
    if progress and tty:
        print(file=sys.stderr)
    skew = [crossval.skew_residual(lm, X, Xd) for X, Xd, _ in states[:200]]
    report = {
        "states": n, "seed": seed, "tolerance": TOLERANCE,
        "seconds": round(time.perf_counter() - t0, 2),
        "quantities": {r.name: {"max": r.max, "median": r.median} for r in results.values()},
        "skew_symmetry_max": max(skew),
        "skew_tolerance": SKEW_TOLERANCE,
    }
    ok = all(r.passes(TOLERANCE) for r in results.values()) and max(skew) <= SKEW_TOLERANCE
    lines = [
        "# Cross-validation: Pinocchio closed-chain dynamics vs the Lagrange model", "",
        f"{n} seeded random states (seed {seed}): poses across the workspace, "
        "|ṗ| <= 0.3 m/s, |Θ̇| <= 1 rad/s, actuator forces 392 ± 300 N. "
        "Relative error per state = max|Pinocchio − Lagrange| / max|Lagrange|.", "",
        crossval.markdown_table(results, TOLERANCE), "",
        f"Skew-symmetry of Ṁ − 2C (200 states, Ṁ by central differences along Ẋ at "
        f"{crossval.SKEW_STEP:g} and half of it, extrapolated): "
        f"max ‖N + Nᵀ‖/‖N‖ = {max(skew):.2e} (tolerance {SKEW_TOLERANCE:g}).",
    ]
    if passive:
        for project in (True, False):
            pm = crossval.passive_motion(c, project=project)
            key = "passive_projected" if project else "passive_baumgarte_only"
            report[key] = pm.__dict__
            ok = ok and pm.energy_drift <= ENERGY_TOLERANCE and pm.loop_drift <= LOOP_TOLERANCE
            lines += ["", f"Passive motion ({'Baumgarte + projection' if project else 'Baumgarte only'},"
                      f" constant forces, machine inverted, {pm.duration:g} s at dt = {pm.dt:g} s):"
                      f" energy drift {pm.energy_drift:.2e} J (kinetic energy up to "
                      f"{pm.kinetic_scale:.3f} J), loop drift {pm.loop_drift:.2e} m, final loop "
                      f"residual {pm.loop_residual_end:.2e} m."]
    report["passed"] = ok
    text = "\n".join(lines) + "\n"
    io.write_json(out / "cross_validation.json", report)
    io.write_text(out / "cross_validation.md", text)
    plot_cross_validation(results, out / "cross_validation.png")
    print(text)
    print(f"{'PASSED' if ok else 'FAILED'}; results in {out}")
    return ok




# -- the paper's comparison -----------------------------------------------------------------
DOF_LABELS = ("x [mm]", "y [mm]", "z [mm]", "α [mrad]", "β [mrad]", "γ [mrad]")
#: the paper's symbols for the per-DOF error panels
ERROR_LABELS = ("e_x [mm]", "e_y [mm]", "e_z [mm]", "e_α [mrad]", "e_β [mrad]", "e_γ [mrad]")
SWEEP = (0.5, 1.0, 2.0, 4.0)


def plot_reproduction(res: dict, out: Path) -> list[Path]:
    """Figures matching the paper's Figs. 8-10 from the runs in ``res``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    colors = {"ctc": "tab:red", "robust": "tab:blue"}
    # Fig. 8: tracking errors under model uncertainty (|e| on a log axis: CTC's are ~1000×)
    fig, axes = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
    for i, ax in enumerate(axes.T.ravel()):
        for c in ("ctc", "robust"):
            r = res[f"{c}_uncertain"]
            ax.semilogy(r.t, np.maximum(1e3 * np.abs(r.error[:, i]), 1e-9), lw=0.7,
                        color=colors[c], label=c.upper())
        ax.set_ylabel("|" + ERROR_LABELS[i].replace(" [", "| ["))
        ax.set_ylim(1e-6, None)
        ax.grid(alpha=0.3, which="both")
    axes[0, 0].legend()
    paths.append(_finish(fig, axes, "t [s]", out / "fig8_tracking_errors.png",
                         "Fig. 8 — tracking errors, model uncertainty (0.8 × mantle, no legs "
                         "in the model)"))
    # Fig. 9: X-Y and α-β paths
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 5))
    rd = res["robust_uncertain"]
    a1.plot(1e3 * rd.X_d[:, 0], 1e3 * rd.X_d[:, 1], "k--", lw=1.2, label="desired")
    a2.plot(1e3 * rd.X_d[:, 3], 1e3 * rd.X_d[:, 4], "k--", lw=1.2, label="desired")
    for c in ("ctc", "robust"):
        r = res[f"{c}_uncertain"]
        a1.plot(1e3 * r.X[:, 0], 1e3 * r.X[:, 1], lw=0.7, color=colors[c], label=c.upper())
        a2.plot(1e3 * r.X[:, 3], 1e3 * r.X[:, 4], lw=0.7, color=colors[c], label=c.upper())
    a1.set(xlabel="x [mm]", ylabel="y [mm]", title="(a) X-Y path", aspect="equal")
    a2.set(xlabel="α [mrad]", ylabel="β [mrad]", title="(b) α-β path", aspect="equal")
    for a in (a1, a2):
        a.grid(alpha=0.3)
        a.legend()
    fig.suptitle("Fig. 9 — trajectory tracking under model uncertainty")
    fig.tight_layout()
    paths.append(io.savefig(fig, out / "fig9_paths.png", dpi=110))
    plt.close(fig)
    # Fig. 10: the six coordinates with disturbance
    fig, axes = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
    rd = res["robust_disturbed"]
    for i, ax in enumerate(axes.T.ravel()):
        ax.plot(rd.t, 1e3 * rd.X_d[:, i], "k--", lw=1.0, label="desired")
        for c in ("ctc", "robust"):
            r = res[f"{c}_disturbed"]
            ax.plot(r.t, 1e3 * r.X[:, i], lw=0.7, color=colors[c], label=c.upper())
        ax.set_ylabel(DOF_LABELS[i])
        ax.set_xlim(0, min(5.0, rd.t[-1]))
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    paths.append(_finish(fig, axes, f"t [s] (first 5 s of {rd.t[-1]:g})",
                         out / "fig10_disturbed.png",
                         "Fig. 10 — tracking with the external disturbance (model uncertainty "
                         "too)"))
    return paths


def _finish(fig, axes, xlabel: str, path: Path, title: str) -> Path:
    """Label the bottom row, title, save atomically and close a 3×2 panel figure."""
    import matplotlib.pyplot as plt

    for ax in axes[-1]:
        ax.set_xlabel(xlabel)
    fig.suptitle(title)
    fig.tight_layout()
    io.savefig(fig, path, dpi=110)
    plt.close(fig)
    return path


def _rms_norms(r, t_from: float = 1.0) -> tuple[float, float]:
    """RMS over t >= t_from of the position error norm [m] and orientation error norm [rad]."""
    sel = r.t >= t_from
    e = r.error[sel] if sel.any() else r.error  # short runs: the whole run
    return (float(np.sqrt(np.mean(np.sum(e[:, :3] ** 2, 1)))),
            float(np.sqrt(np.mean(np.sum(e[:, 3:] ** 2, 1)))))


def reproduce(out: Path, duration: float = 20.0, dt: float | None = None,
              workers: int | None = None, scheduler: str | None = None,
              progress: bool = True) -> bool:
    """Run the paper's comparison (the shipped study ``reproduce``) on Dask and write its
    figures, tables and runs into ``out``; runs already stored there are reused.

    Returns True when the robust controller's RMS error is <= 0.2 × CTC's in every
    coordinate of the ``disturbed`` scenario and every run's per-step loop drift is
    <= 1e-9 m.
    """
    import json

    from .. import study

    spec = study.load_spec("reproduce")
    if duration <= spec.t_from:  # a short check: measure the whole run
        spec = dataclasses.replace(spec, t_from=0.0)
    spec = spec.with_settings(duration=duration, dt=dt)
    study.run(spec, out, workers=workers, scheduler=scheduler, progress=progress)
    return bool(json.loads((Path(out) / "reproduction.json").read_text())["passed"])


def paper_report(out: Path, spec, runs: list, frame) -> list[Path]:
    """The reproduction's own report from a ``report = "paper"`` study's stored series:
    ``reproduction.md``/``.json``, Figs. 8-10 and the sweep figure. Returns the paths."""
    from ..sim.result import SimulationResult
    from ..study.store import series_path

    t0 = time.perf_counter()
    res = {r.label: SimulationResult.load(series_path(out, r.run_id)) for r in runs}
    need = [f"{c}_{s}" for s in ("nominal", "uncertain", "disturbed") for c in ("ctc", "robust")]
    need += [f"robust_{k}_x{f:g}" for k in ("amplitude", "frequency") for f in SWEEP if f != 1]
    missing = [n for n in need if n not in res]
    if missing:
        raise ConfigurationError(f"{spec.source}: a \"paper\" report needs the runs "
                                 f"{', '.join(missing)}")
    metrics = {name: r.metrics(spec.t_from) for name, r in res.items()}
    first = res[need[0]].meta
    duration = float(res[need[0]].t[-1])
    dofs = ("x", "y", "z", "alpha", "beta", "gamma")
    ratio = {d: metrics["robust_disturbed"][d]["rms"] / metrics["ctc_disturbed"][d]["rms"]
             for d in dofs}
    loops_ok = all(m["max_loop_drift"] <= 1e-9 for m in metrics.values())
    ok = all(v <= 0.2 for v in ratio.values()) and loops_ok
    tol = DEFAULT_TOLERANCE if first["tolerance"] is None else first["tolerance"]
    lines = ["# Reproduction of the paper's comparison", "",
             f"Written by `crusher-pin reproduce` (the study `{spec.name}`, `{spec.source}`). "
             f"{duration:g} s per run, integrator "
             f"{first['integrator']} with error control (tolerance {tol:g}, "
             f"recorded every {first['dt']:g} s; step-converged, as the source repository's "
             "validation/step_convergence.py measures), Pinocchio plant, Lagrange-model "
             "controllers. RMS (time-"
             f"weighted) of X − X_d for t >= {spec.t_from:g} s; x, y, z in µm, α, β, γ in µrad. The time "
             "series are in `series/` (file names in `runs.parquet` and below).", "",
             "| run | " + " | ".join(f"{d} rms" for d in dofs) + " | loop drift per step [m] | "
             "forces [N] | steps | wall [s] |",
             "|---|" + "---|" * (len(dofs) + 4)]
    for name in need[:6]:
        m = metrics[name]
        f = m["force_range"]
        lines.append(f"| {name} | " + " | ".join(f"{1e6 * m[d]['rms']:.4g}" for d in dofs)
                     + f" | {m['max_loop_drift']:.1e} | {f[0]:.0f} … {f[1]:.0f} | "
                       f"{res[name].meta['steps']} | {m['wall_time']:.1f} |")
    lines += ["", "Robust / CTC RMS ratio, `disturbed` (target <= 0.2 in every coordinate): "
              + ", ".join(f"{d} {v:.2g}" for d, v in ratio.items())
              + (" — met." if all(v <= 0.2 for v in ratio.values()) else " — NOT met."), ""]
    # the amplitude / frequency sweep
    amp = {a: _rms_norms(res["robust_disturbed" if a == 1 else f"robust_amplitude_x{a:g}"],
                     spec.t_from)
           for a in SWEEP}
    frq = {f: _rms_norms(res["robust_disturbed" if f == 1 else f"robust_frequency_x{f:g}"],
                     spec.t_from)
           for f in SWEEP}
    lines += ["## Robust controller: disturbance amplitude and frequency", "",
              f"RMS over t >= {spec.t_from:g} s of the position error norm |(e_x, e_y, e_z)| and of the "
              "orientation error norm |(e_α, e_β, e_γ)|, `disturbed` scenario.", "",
              "| factor | amplitude: pos. RMS [µm] | amplitude: rot. RMS [µrad] | "
              "frequency: pos. RMS [µm] | frequency: rot. RMS [µrad] |", "|---|---|---|---|---|"]
    for f in SWEEP:
        lines.append(f"| × {f:g} | {1e6 * amp[f][0]:.4g} | {1e6 * amp[f][1]:.4g} | "
                     f"{1e6 * frq[f][0]:.4g} | {1e6 * frq[f][1]:.4g} |")
    spread = lambda d, i: max(v[i] for v in d.values()) / min(v[i] for v in d.values())  # noqa: E731
    lines += ["", f"Spread (max/min over × 0.5 … × 4): amplitude {spread(amp, 0):.2f} (position), "
              f"{spread(amp, 1):.2f} (orientation); frequency {spread(frq, 0):.2f} (position), "
              f"{spread(frq, 1):.2f} (orientation).", "", _sweep_reading(amp, frq), "",
              "## Time series", ""]
    lines += [f"- {r.label}: `{series_path(Path('.'), r.run_id)}`" for r in runs]
    text = "\n".join(lines) + "\n"
    paths = [io.write_text(out / "reproduction.md", text)]
    paths.append(io.write_json(out / "reproduction.json", {
        "duration": duration, "dt": first["dt"], "metrics": metrics,
        "robust_over_ctc_disturbed": ratio,
        "amplitude_sweep": {str(k): v for k, v in amp.items()},
        "frequency_sweep": {str(k): v for k, v in frq.items()},
        "series": {r.label: str(series_path(Path("."), r.run_id)) for r in runs},
        "passed": ok, "seconds": time.perf_counter() - t0}))
    paths += plot_reproduction(res, out)
    _plot_sweep(amp, frq, out / "disturbance_sweep.png")
    paths.append(out / "disturbance_sweep.png")
    print(text)
    print(f"{'PASSED' if ok else 'FAILED'}; results in {out}")
    return paths


def _sweep_reading(amp: dict, frq: dict) -> str:
    """What the sweep says about the paper's claim, from the numbers."""
    a_rot = amp[SWEEP[-1]][1] / amp[SWEEP[0]][1]
    f_rot = frq[SWEEP[-1]][1] / frq[SWEEP[0]][1]
    a_pos = amp[SWEEP[-1]][0] / amp[SWEEP[0]][0]
    f_pos = frq[SWEEP[-1]][0] / frq[SWEEP[0]][0]
    k = SWEEP[-1] / SWEEP[0]
    return (f"Reading: over a factor {k:g} the orientation error grows {a_rot:.2f}× with the "
            f"amplitude and {f_rot:.2f}× with the frequency; the position error {a_pos:.2f}× "
            f"and {f_pos:.2f}×. The position error is dominated by the static z offset that the "
            "weight the controller's model lacks (20 % of the mantle's, all of the legs') "
            "leaves against the robust term's boundary layer, which neither factor moves. "
            + ("The orientation error follows the amplitude far more than the frequency, as "
               "the paper says." if a_rot > 2 * f_rot else
               "The orientation error does not follow the amplitude more than the frequency: "
               "the paper's claim is not borne out here."))


def _plot_sweep(amp: dict, frq: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    f = np.array(SWEEP)
    for ax, i, unit in ((a1, 0, "position RMS [µm]"), (a2, 1, "orientation RMS [µrad]")):
        ax.plot(f, [1e6 * amp[k][i] for k in SWEEP], "o-", label="amplitude × factor")
        ax.plot(f, [1e6 * frq[k][i] for k in SWEEP], "s-", label="frequency × factor")
        ax.set(xscale="log", xlabel="factor", ylabel=unit)
        ax.set_xticks(f, [f"{x:g}" for x in f])
        ax.xaxis.set_minor_formatter(NullFormatter())  # no minor labels colliding with 0.5 … 4
        ax.grid(alpha=0.3)
        ax.legend()
    fig.suptitle("Robust controller, disturbed: error vs disturbance amplitude and frequency")
    fig.tight_layout()
    io.savefig(fig, path, dpi=110)
    plt.close(fig)
