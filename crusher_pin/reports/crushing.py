"""The crushing case's report: what the actuators deliver and what a gyration costs.

Written for a ``report = "crushing"`` study that keeps its series (the shipped study
``crushing``: both controllers in every scenario): ``crushing.md``/``.json`` with the tracking
errors and the energy per cycle of every run, and three figures — the crushing force over one
cycle, the leg forces and powers over one cycle, the energy per cycle per controller and
scenario.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .. import io
from ..sim.result import SimulationResult

DOFS = ("x", "y", "z", "alpha", "beta", "gamma")
COLORS = {"ctc": "tab:red", "robust": "tab:blue"}
SCENARIO_ORDER = ("nominal", "uncertain", "disturbed", "crushing")


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _last_cycle(r: SimulationResult) -> np.ndarray:
    """The samples of the last whole gyration period."""
    T = 2 * np.pi / abs(float(r.meta["omega"]))
    return r.t >= r.t[-1] - T - 1e-9


def crushing_report(out: Path, spec, runs: list, frame=None) -> list[Path]:
    """``crushing.md``, ``crushing.json`` and the figures from the kept series of ``runs``
    (``frame``, the study's table, is not needed here)."""
    from ..study.store import series_path

    res = {}
    for r in runs:
        try:
            res[(r.controller, SimulationResult.load(series_path(out, r.run_id)).meta[
                "scenario"])] = SimulationResult.load(series_path(out, r.run_id))
        except Exception:  # noqa: BLE001 - a failed run has no series: it is reported as such
            continue
    rows, table = [], {}
    for (c, sc) in sorted(res, key=lambda k: (SCENARIO_ORDER.index(k[1]), k[0])):
        r = res[(c, sc)]
        m = r.metrics(spec.t_from)
        e = m["energy"]
        table[f"{c}_{sc}"] = {"rms": {d: m[d]["rms"] for d in DOFS}, "energy": e,
                              "max_loop_drift": m["max_loop_drift"]}
        rows.append(
            f"| {c} | {sc} | " + " | ".join(f"{1e6 * m[d]['rms']:.4g}" for d in DOFS)
            + f" | {e['energy_per_cycle']:.4g} | {e['positive_work_per_cycle']:.4g} | "
              f"{e['regenerated_work_per_cycle']:.4g} | {e['material_work_per_cycle']:.4g} | "
              f"{e['energy_change']:.3g} | {e['mean_power']:.4g} | "
              f"{max(e['peak_force_per_leg']):.0f} | {max(e['peak_speed_per_leg']):.3g} | "
              f"{m['max_loop_drift']:.1e} |")
    first = next(iter(res.values()))
    limit, vlim = first.meta["effort_limit"], first.meta["velocity_limit"]
    lines = [
        "# The crushing case", "",
        f"Written by the study `{spec.name}` (`{spec.source}`): both controllers in every "
        f"scenario, {first.t[-1]:g} s runs. RMS (time-weighted) of X − X_d for t ≥ "
        f"{spec.t_from:g} s, x, y, z in µm and α, β, γ in µrad; energies per gyration period "
        f"(2π/ω) over the whole cycles after t ≥ {spec.t_from:g} s: the actuators' net work "
        "∫Στ·l̇ dt, its positive and regenerated parts, the work done on the material bed, the "
        "change of the plant's mechanical energy, the mean power; peak force and speed over "
        f"the legs against the URDF limits ({limit:g} N, {vlim:g} m/s). The material model and "
        "its coefficients: the source repository's docs/crushing.md.", "",
        "| controller | scenario | " + " | ".join(f"{d} rms" for d in DOFS)
        + " | net work [J] | positive [J] | regenerated [J] | on the material [J] | ΔE [J] | "
          "mean power [W] | peak force [N] | peak speed [m/s] | loop drift [m] |",
        "|---|---|" + "---|" * (len(DOFS) + 9), *rows, ""]
    for c in ("ctc", "robust"):
        if (c, "crushing") in res and (c, "disturbed") in res:
            a, b = table[f"{c}_crushing"], table[f"{c}_disturbed"]
            worst = max(a["rms"][d] / b["rms"][d] for d in DOFS)
            lines.append(f"- {c.upper()}: crushing costs {a['energy']['energy_per_cycle']:.4g} J "
                         f"per cycle against {b['energy']['energy_per_cycle']:.4g} J with the "
                         f"paper's disturbance; its RMS errors are up to {worst:.3g}× those of "
                         f"`disturbed`.")
    lines.append("")
    paths = [io.write_text(out / "crushing.md", "\n".join(lines) + "\n"),
             io.write_json(out / "crushing.json", {"runs": table, "t_from": spec.t_from,
                                                   "effort_limit": limit,
                                                   "velocity_limit": vlim})]
    paths += _figures(out, res, spec.t_from)
    return paths


def _figures(out: Path, res: dict, t_from: float) -> list[Path]:
    plt = _plt()
    paths = []
    crushing = {c: res[(c, "crushing")] for c in ("ctc", "robust") if (c, "crushing") in res}
    if crushing:
        fig, axes = plt.subplots(1, 3, figsize=(14, 4))
        for c, r in crushing.items():
            sel = _last_cycle(r)
            T = 2 * np.pi / abs(float(r.meta["omega"]))
            phase = (r.t[sel] - r.t[sel][0]) / T
            F = r.material_load[sel, :3]
            azimuth = np.degrees(np.unwrap(np.arctan2(F[:, 1], F[:, 0])))
            gyr = np.degrees(np.unwrap(np.arctan2(r.X_d[sel, 1], r.X_d[sel, 0])))
            axes[0].plot(phase, np.hypot(F[:, 0], F[:, 1]), color=COLORS[c], label=c.upper())
            axes[1].plot(phase, (azimuth - gyr + 180) % 360 - 180, color=COLORS[c],
                         label=c.upper())
            axes[2].plot(phase, F[:, 2], color=COLORS[c], label=c.upper())
        axes[0].set(title="lateral crushing force |F_xy| [N]", xlabel="phase of the cycle")
        axes[1].set(title="its direction against the mantle's offset [deg]",
                    xlabel="phase of the cycle")
        axes[2].set(title="axial crushing force F_z [N]", xlabel="phase of the cycle")
        for ax in axes:
            ax.grid(alpha=0.3)
            ax.legend()
        fig.suptitle("The material bed's load on the mantle over the last gyration")
        fig.tight_layout()
        paths.append(io.savefig(fig, out / "crushing_force.png", dpi=110))
        plt.close(fig)
        fig, axes = plt.subplots(2, len(crushing), figsize=(6.5 * len(crushing), 7),
                                 squeeze=False, sharex=True)
        for j, (c, r) in enumerate(crushing.items()):
            sel = _last_cycle(r)
            T = 2 * np.pi / abs(float(r.meta["omega"]))
            phase = (r.t[sel] - r.t[sel][0]) / T
            for i in range(6):
                axes[0, j].plot(phase, r.tau[sel, i], lw=1, label=f"leg {i + 1}")
                axes[1, j].plot(phase, r.tau[sel, i] * r.leg_rates[sel, i], lw=1)
            axes[0, j].set(title=f"{c.upper()}: leg forces [N]")
            axes[1, j].set(title=f"{c.upper()}: leg powers τ·l̇ [W]", xlabel="phase of the cycle")
            for ax in axes[:, j]:
                ax.grid(alpha=0.3)
        axes[0, 0].legend(fontsize=7, ncol=3)
        fig.suptitle("Crushing: the actuators over the last gyration")
        fig.tight_layout()
        paths.append(io.savefig(fig, out / "crushing_legs.png", dpi=110))
        plt.close(fig)
    scenarios = [s for s in SCENARIO_ORDER if any(k[1] == s for k in res)]
    fig, ax = plt.subplots(figsize=(10, 4.5))
    width = 0.38
    for k, c in enumerate(("ctc", "robust")):
        x = np.arange(len(scenarios)) + (k - 0.5) * width
        e = [res[(c, s)].metrics(t_from)["energy"] if (c, s) in res else None for s in scenarios]
        net = [v["energy_per_cycle"] if v else math.nan for v in e]
        pos = [v["positive_work_per_cycle"] if v else math.nan for v in e]
        neg = [-v["regenerated_work_per_cycle"] if v else math.nan for v in e]
        bed = [v["material_work_per_cycle"] if v else math.nan for v in e]
        ax.bar(x, pos, width, color=COLORS[c], alpha=0.35, label=f"{c.upper()} positive work")
        ax.bar(x, neg, width, color=COLORS[c], alpha=0.15, hatch="//",
               label=f"{c.upper()} regenerated")
        ax.plot(x, net, "o", color=COLORS[c], label=f"{c.upper()} net work")
        ax.plot(x, bed, "x", color="k", ms=8, label="work on the material" if k else None)
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xticks(np.arange(len(scenarios)), scenarios)
    ax.set(ylabel="actuator work per gyration [J]",
           title="Energy per cycle, per controller and scenario")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    paths.append(io.savefig(fig, out / "crushing_energy.png", dpi=110))
    plt.close(fig)
    return paths
