"""Write the README's "What the checks say" section from the result files in results/.

Every number the README states comes from a JSON file that a named command wrote;
``--check`` (the default) fails when the README and the files disagree, and
``tests/test_readme.py`` runs that check.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from crusher_pin.reports import host
from crusher_pin.sim.config import PAPER_MATERIAL_SCALE
from crusher_pin.sim.result import CONVERGENCE_TOLERANCE, ENGINE_AGREEMENT

RESULTS = Path(__file__).with_name("results")
README = Path(__file__).resolve().parent.parent / "README.md"
BEGIN, END = "<!-- checks:begin (validation/readme_numbers.py) -->", "<!-- checks:end -->"
MJ_BEGIN, MJ_END = "<!-- mujoco:begin (validation/readme_numbers.py) -->", "<!-- mujoco:end -->"
AD_BEGIN, AD_END = "<!-- adrc:begin (validation/readme_numbers.py) -->", "<!-- adrc:end -->"
ADRC_DOC = README.parent / "docs" / "adrc.md"
CR_BEGIN, CR_END = "<!-- crushing:begin (validation/readme_numbers.py) -->", "<!-- crushing:end -->"
UB_BEGIN, UB_END = ("<!-- unknown-bed:begin (validation/readme_numbers.py) -->",
                    "<!-- unknown-bed:end -->")
CRUSHING_DOC = README.parent / "docs" / "crushing.md"
CA_BEGIN = "<!-- calibration:begin (validation/readme_numbers.py) -->"
CA_END = "<!-- calibration:end -->"
CALIBRATION_DOC = README.parent / "docs" / "calibration.md"
DK_BEGIN, DK_END = "<!-- drake:begin (validation/readme_numbers.py) -->", "<!-- drake:end -->"
TI_BEGIN, TI_END = "<!-- times:begin (validation/readme_numbers.py) -->", "<!-- times:end -->"
LO_BEGIN, LO_END = "<!-- load:begin (validation/readme_numbers.py) -->", "<!-- load:end -->"
EN_BEGIN = "<!-- engines:begin (validation/readme_numbers.py) -->"
EN_END = "<!-- engines:end -->"
EL_BEGIN = "<!-- elastic:begin (validation/readme_numbers.py) -->"
EL_END = "<!-- elastic:end -->"
ELASTIC_DOC = README.parent / "docs" / "elasticity.md"
DR_BEGIN = "<!-- drives:begin (validation/readme_numbers.py) -->"
DR_END = "<!-- drives:end -->"
DRIVES_DOC = README.parent / "docs" / "drives.md"
FA_BEGIN = "<!-- faults:begin (validation/readme_numbers.py) -->"
FA_END = "<!-- faults:end -->"
FAULTS_DOC = README.parent / "docs" / "faults.md"
FM_BEGIN = "<!-- fmu:begin (validation/readme_numbers.py) -->"
FM_END = "<!-- fmu:end -->"
FMU_DOC = README.parent / "docs" / "fmu.md"
DOF = ("x", "y", "z", "alpha", "beta", "gamma")


def _load(results: Path, name: str) -> dict:
    return json.loads((results / f"{name}.json").read_text())


def _held(value: float, deviation: float) -> str:
    """``value`` to the significant digits a relative ``deviation`` from the converged one
    leaves (2.8 %: two; 0.6 %: three), at most three."""
    digits = 3 if deviation <= 0 else max(1, min(3, math.floor(-math.log10(deviation)) + 1))
    return f"{value:#.{digits}g}".rstrip(".")


def _target(t: dict) -> str:
    """One speed target of the benchmark, met or not."""
    if t["relative_to"] is None:
        return (f"{t['case']} {t['value']:,.0f} (target <= {t['bound']:,}: "
                f"{'met' if t['met'] else 'NOT met'})")
    return (f"{t['case']} {t['value']:.2g}× {t['relative_to']} (target <= {t['bound']:g}×: "
            f"{'met' if t['met'] else 'NOT met'})")


def render(results: Path = RESULTS) -> str:
    """The section's Markdown, from the result files."""
    cv = _load(results, "cross_validation")
    kin = _load(results, "kinematics")
    sc = _load(results, "step_convergence")
    bench = _load(results, "benchmark_simulation")
    dyn = _load(results, "benchmark_dynamics")
    rep = _load(results, "reproduction")
    q = cv["quantities"]
    pp = cv["passive_projected"]
    acc = sc["acceptance"]
    durations = sorted({row["duration"] for row in acc})
    drift = max(row["loop_drift"] for row in acc)
    robust = {row["duration"]: row for row in acc
              if row["controller"] == "robust" and row["scenario"] == "disturbed"}
    long = robust[durations[-1]]["default"]["rms"]
    converged = robust[durations[-1]]["reference"]["rms"]
    devs = [abs(a - b) / b for a, b in zip(long, converged)]
    off = max(devs)
    held = [_held(1e6 * v, d) for v, d in zip(long, devs)]
    sampled = sc.get("sampled", [])
    ratio = rep["robust_over_ctc_disturbed"]
    lag = dyn["LagrangeModel M + C·Xd + G (terms)"]["us"]
    raw_dyn = dyn["pin.constraintDynamics (raw, containers prebuilt)"]["us"]
    amp, frq = rep["amplitude_sweep"], rep["frequency_sweep"]
    keys = sorted(amp, key=float)
    lines = [
        BEGIN,
        "Measured on this project's 2-core machine; each line names the command that wrote",
        "the file it quotes (in `validation/results/`).",
        "",
        f"- **The engine is step-converged** (`python validation/step_convergence.py`): for "
        f"every controller × scenario, {' s and '.join(f'{d:g}' for d in durations)} s runs, "
        f"the defaults' per-DOF RMS and max errors over t ≥ 1 s lie within "
        f"{CONVERGENCE_TOLERANCE.describe()} of RK4 at 0.04 ms "
        f"({sum(r['passed'] for r in acc)}/{len(acc)} cases pass); the per-step loop drift "
        f"before projection is at most {drift:.1e} m. Sampled control (the plant under held "
        f"forces, ideal sensing) against RK4 at 0.1 ms: "
        f"{sum(r['passed'] for r in sampled)}/{len(sampled)} cases pass.",
        f"- **Speed** (`python validation/benchmark_simulation.py`, {bench['duration']:g} s "
        f"runs in one process {host.sentence(bench['host'])}, priced in raw "
        f"`pin.constraintDynamics` calls of {bench['raw_us']:.1f} µs, a price that moves "
        f"with the CPU and its load, so compare ratios): robust/disturbed {bench['raw_calls']:,.0f} "
        f"({bench['wall_time']:.2f} s, {bench['real_time_factor']:.1f}× faster than real "
        f"time; steps from {1e6 * bench['h_min']:.3g} µs in the start-up transient to "
        f"{1e3 * bench['h_max']:.3g} ms, {1e3 * bench['mean_step']:.3g} ms on average; "
        f"target <= {bench['target']:,}: {'met' if bench['target_met'] else 'NOT met'}, aim <= "
        f"{bench['aim']:,}: {'met' if bench['aim_met'] else 'not met'}); "
        + "; ".join(_target(t) for t in bench["targets"][1:]) + ".",
        f"- **The paper's comparison** (`crusher-pin reproduce`, or "
        f"`python validation/reproduce_paper.py`, {rep['duration']:g} s runs): with the "
        f"disturbance the robust controller's RMS error is "
        f"{min(ratio.values()):.2g}–{max(ratio.values()):.2g} × CTC's per coordinate; "
        f"robust/disturbed RMS x, y, z = "
        f"{', '.join(held[:3])} µm, α, β, γ = {', '.join(held[3:])} µrad (each to the digits "
        f"that hold: within {off:.1%} of the step-converged values). Sweep × {keys[0]} … × "
        f"{float(keys[-1]):g}: orientation RMS {1e6 * amp[keys[0]][1]:.3g} → "
        f"{1e6 * amp[keys[-1]][1]:.3g} µrad with the amplitude, "
        f"{1e6 * frq[keys[0]][1]:.3g} → {1e6 * frq[keys[-1]][1]:.3g} µrad with the frequency.",
        f"- **Pinocchio vs Lagrange**, {cv['states']} random states "
        f"(`python validation/cross_validate.py`, or `crusher-pin validate`): max relative "
        f"error {q['M']['max']:.1e} (M), {q['C·Xd']['max']:.1e} (C·Ẋ), {q['G']['max']:.1e} "
        f"(G), {q['J']['max']:.1e} (J), {q['forward dynamics']['max']:.1e} (forward "
        f"dynamics), {q['inverse dynamics']['max']:.1e} (inverse dynamics); Ṁ − 2C skew to "
        f"{cv['skew_symmetry_max']:.1e}. Passive motion under constant forces, "
        f"{pp['duration']:g} s at {pp['dt']:g} s: energy drift {pp['energy_drift']:.1e} J.",
        f"- **Kinematics**, {kin['poses']} poses (`python validation/kinematics_report.py`): "
        f"FK∘IK error {kin['fk_error']:.1e}, loop residual after `configuration` "
        f"{kin['loop_residual']:.1e} m, {kin['newton_median']:g} Newton iterations.",
        f"- **The Lagrange model** (`python validation/benchmark_dynamics.py`): "
        f"{lag:.1f} µs a call (compiled twin) against {raw_dyn:.1f} µs for one raw "
        f"`pin.constraintDynamics`.",
        _bounds(results),
        *_studies(results),
        END,
    ]
    return "\n".join(lines)


def _bounds(results: Path) -> str:
    """What the robust controller's Lyapunov argument shows, and with what kind of numbers
    (docs/robust_control.md)."""
    rb = _load(results, "robust_bounds")
    runs = rb["runs"]
    dmax = max(r["delta_max"] for r in runs.values())
    emax = max(r["e_max_after_1s"] for r in runs.values())
    pg, cg = rb["paper_gains"], rb["found_gains"]
    v = rb.get("validated") or {}
    proved = bool(v.get("proved"))
    line = (f"- **What the robust controller's Lyapunov argument shows** (`python "
            f"validation/robust_bounds.py`, docs/robust_control.md). **At the paper's gains it "
            f"does not close** in the family of sets searched (with estimated constants): the "
            f"smallest candidate holding the start bounds the model error by "
            f"Δ̄ = {pg['delta_bound_on_omega']:.0f} > β·ρf = {pg['rho_f']:.0f}; the stability "
            f"seen with them is measured (‖Δ‖ ≤ {dmax:.0f} along the converged runs, "
            f"‖e‖ ≤ {emax:.2g} after 1 s). ")
    if cg.get("closes"):
        g, dist = cg["gains"], cg["runs"]["disturbed"]
        c_rms, p_rms = dist["found"]["rms"], dist["paper"]["rms"]
        if proved:
            om = v["certificate"]
            kind = (f"with **validated** constants (enclosed over the whole tube, Ω proved "
                    f"inside the workspace, every step in directed rounding: a proof, for the "
                    f"Lagrange model with point-mass legs against the 0.8 × model, the paper's "
                    f"disturbance bound, trajectory and start, the continuous law, resting on "
                    f"IEEE arithmetic and libm's sin, cos, atan and asin within 1 ulp) it gets an "
                    f"invariant set holding the start (Δ̄ = {om['omega']['delta_bound']:.0f} of "
                    f"the {v['delta_tolerated']:.0f} tolerated) and ultimately ‖e‖ ≤ "
                    f"{om['ultimate_e_bound']:.2g} (mixed m/rad)")
        else:
            kind = (f"with estimated constants it gets an invariant set holding the start and "
                    f"ultimately ‖e‖ ≤ {cg['ultimate_e_bound']:.2g} (mixed m/rad); the "
                    f"validated enclosure did not prove it ({v.get('why_not', 'not run')})")
        line += (f"At {rb['search']['closes']} of {rb['search']['points']} searched gain "
                 f"sets it closes with the estimated constants; at the one with the smallest "
                 f"robust force, α = {g['alpha']:g}, α1 = {g['alpha1']:g} (ρf, ε as the "
                 f"paper's), {kind}; its converged disturbed run: RMS "
                 f"z {1e6 * c_rms[2]:.3g} µm, α {1e6 * c_rms[3]:.3g} µrad, forces "
                 f"{cg['force_range'][0]:.0f} … {cg['force_range'][1]:.0f} N, against z "
                 f"{1e6 * p_rms[2]:.3g} µm, α {1e6 * p_rms[3]:.3g} µrad at the paper's gains "
                 f"({c_rms[2] / p_rms[2]:.1f}× the error).")
    else:
        line += "At no searched gain set does it close."
    return line


def _failures(g) -> str:
    """The failed runs of the disturbance grid, in words."""
    import math

    bad = g[g["status"] != "ok"]
    if bad.empty:
        return "No run failed."
    what = "; ".join(
        f"{r['controller'].upper()} at {r['disturbance_amplitude']:g} × the amplitude and "
        f"{r['disturbance_frequency'] / (2 * math.pi):g} × ω ({r['message'].split(':')[0]})"
        for _, r in bad.iterrows())
    return f"{len(bad)} run(s) failed: {what}."


def _crushing(results: Path, table) -> list[str]:
    """The crushing case: its checks, the two controllers, and the bed's strength."""
    ck = json.loads((results / "crushing_checks.json").read_text())
    cr = json.loads((results / "studies" / "crushing" / "crushing.json").read_text())["runs"]
    sc = table("crushing_scale")
    rob, ctc = cr["robust_crushing"], cr["ctc_crushing"]
    re_, ce = rob["energy"], ctc["energy"]
    bal = max(v["balance_relative"] for v in ck["runs"].values())
    conv = max(v["energy_convergence"] for v in ck["runs"].values())
    ok = sc[sc["status"] == "ok"]
    rs = ok[ok["controller"] == "robust"].set_index("material_scale")
    lo, hi = float(sc["material_scale"].min()), float(sc["material_scale"].max())
    weak = PAPER_MATERIAL_SCALE  # the grid is 0.25 … 16 × the weak bed of the 1 Hz runs
    top = float(rs.index.max())
    failed = sc[sc["status"] != "ok"]
    fails = ("; " + ", ".join(
        f"{r['controller'].upper()} at {r['material_scale'] / weak:g} × ({r['message'].split(':')[0]})"
        for _, r in failed.iterrows()) + " failed") if len(failed) else ""
    return [
        f"- **The crushing case at 1 Hz** (`crusher-pin study crushing`, 20 s runs; checks by "
        f"`python validation/crushing_checks.py`): with the weak bed of the paper-speed runs "
        f"(1/71 of the calibrated one) the robust controller tracks to "
        f"{1e6 * rob['rms']['z']:.3g} µm in z and {1e6 * rob['rms']['alpha']:.3g} µrad in α and "
        f"its actuators do {re_['energy_per_cycle']:.3g} J per gyration net "
        f"({re_['positive_work_per_cycle']:.3g} J positive, "
        f"{re_['regenerated_work_per_cycle']:.3g} J regenerated; "
        f"{re_['material_work_per_cycle']:.3g} J into the material), peak leg force "
        f"{max(re_['peak_force_per_leg']):.0f} N of the {re_['force_limit']:.0f} N rating; CTC "
        f"yields {1e3 * ctc['rms']['z']:.3g} mm in z and crushes {ce['material_work_per_cycle']:.3g} "
        f"J per gyration. Energy balance closed to {100 * bal:.2g} % (limit 1 %), energy per "
        f"cycle converged to {100 * conv:.2g} % (tolerance ÷ 4, output ÷ 2), wrench converged "
        f"on the grid to {ck['quadrature']['max_relative_difference']:.1e}, the closed-form "
        f"axial force to {ck['closed_form']['relative_error']:.0e}, the static balance to "
        f"{ck['static']['max_acceleration']:.0e}, the refilling bed to "
        f"{ck['refill']['max_relative_difference']:.0e} of a bed laid for a sunk mantle's own "
        f"motion. Over the weak bed × {lo / weak:g} … × {hi / weak:g} (`crusher-pin study "
        f"crushing_scale`, 5 s) the robust z error grows {1e6 * rs.loc[lo, 'rms_z']:.3g} µm → "
        f"{1e3 * rs.loc[top, 'rms_z']:.3g} mm (at × {top / weak:g}) and its peak actuator force "
        f"{rs.loc[lo, 'peak_force']:.0f} → {rs.loc[top, 'peak_force']:.0f} N{fails}."]


def _studies(results: Path) -> list[str]:
    """One line per shipped study (results/studies/<name>/) and the engine's benchmark."""

    import pandas as pd

    from crusher_pin.study import load_spec
    from crusher_pin.study.report import default_agreement, power_law, sobol_indices, wilson

    def table(name):
        return pd.read_parquet(results / "studies" / name / "runs.parquet")

    def speed(name):
        tp = json.loads((results / "studies" / name / "study.json").read_text())["computed_by"]
        return f"{tp['runs_per_s']:.3g} runs/s on {tp['workers']} workers"

    out = []
    g = table("disturbance_grid")
    ok = g[g["status"] == "ok"]
    names = ["disturbance_amplitude", "disturbance_frequency"]
    rob = {d: power_law(ok, names, "robust", f"rms_{d}")[0] for d in ("alpha", "beta", "gamma")}
    ctc = power_law(ok, names, "ctc", "rms_gamma")[0]
    out.append(
        f"- **Disturbance amplitude × frequency** (`crusher-pin study disturbance_grid`, "
        f"{len(g)} runs of 5 s, {speed('disturbance_grid')}): the robust controller's "
        f"orientation RMS errors go as amplitude^{min(b[0] for b in rob.values()):.2f}…"
        f"{max(b[0] for b in rob.values()):.2f} × frequency^"
        f"{min(b[1] for b in rob.values()):+.2f}…{max(b[1] for b in rob.values()):+.2f} (power-law "
        f"fit over the 5 × 5 grid): they follow the amplitude and not the frequency, as the paper "
        f"says; its z error (the static offset) moves with neither. CTC's γ error goes as "
        f"amplitude^{ctc[0]:.2f} × frequency^{ctc[1]:+.2f}, as the impulse A/ω of each half-period "
        f"of the disturbance. "
        + _failures(g))
    r = table("control_rate")
    ok = r[r["status"] == "ok"]
    rows, first = default_agreement(ok, "control_rate", "robust")
    by = {v: (dev, f) for v, dev, f in rows}
    out.append(
        f"- **Control rate** (`crusher-pin study control_rate`, zero-order hold, 2 s runs): the "
        f"sampled robust law is within 10 % of the continuous one in every RMS error only from "
        f"{first / 1e3:g} kHz on (at 20 kHz the largest difference is {100 * by[20000.0][0]:.0f} "
        f"%); below, the robust term chatters: peak actuator force {by[10000.0][1]:.1f}× the "
        f"continuous law's at 10 kHz and {by[500.0][1]:.1f}× at 0.5 kHz, errors up to "
        f"{by[500.0][0]:.0f}× larger. CTC is within 10 % from "
        f"{default_agreement(ok, 'control_rate', 'ctc')[1] / 1e3:g} kHz on.")
    mc = table("plant_monte_carlo")
    spec = load_spec("plant_monte_carlo")
    parts = []
    for c in ("ctc", "robust"):
        sub = mc[mc["controller"] == c]
        for d, sym in (("z", "z"), ("alpha", "α")):
            k = int(((sub["status"] == "ok") & (sub[f"rms_{d}"] <= spec.thresholds[d])).sum())
            lo, hi = wilson(k, len(sub))
            parts.append(f"{c.upper()} {sym} {k / len(sub):.2f} [{lo:.2f}, {hi:.2f}]")
    rz = mc.loc[mc["controller"] == "robust", "rms_z"]
    out.append(
        f"- **Plant Monte Carlo** (`crusher-pin study plant_monte_carlo`, {spec.samples} machines × "
        f"2 controllers holding the nominal model, 3 s runs): P(RMS ≤ "
        f"{1e6 * spec.thresholds['z']:g} µm in z, ≤ {1e6 * spec.thresholds['alpha']:g} µrad in α) "
        f"with 95 % intervals: {', '.join(parts)} (thresholds declared in the spec before the "
        f"draws: {spec.thresholds_source.split(' (')[0]}); the robust z error ranges "
        f"{1e6 * rz.min():.3g}–{1e6 * rz.max():.3g} µm over the machines, "
        f"{int((mc['status'] != 'ok').sum())} runs failed.")
    sb = table("sobol_robust")
    spec = load_spec("sobol_robust")
    txt, st = [], {}
    for o, sym in (("rms_z", "z"), ("rms_alpha", "α")):
        s_ = sobol_indices(spec, sb, "robust", o)
        st[o] = s_["ST"]
        order = [int(i) for i in sorted(range(len(spec.vary)), key=lambda i: -s_["ST"][i])][:2]
        txt.append(f"{sym}: " + ", ".join(
            f"`{list(spec.vary)[i][6:]}` ST {s_['ST'][i]:.2f} [{s_['ST_low'][i]:.2f}, "
            f"{s_['ST_high'][i]:.2f}]"
            for i in order))
    out.append(
        f"- **Sobol' sensitivity** of the robust controller (`crusher-pin study sobol_robust`, "
        f"N = {spec.samples}, {len(sb)} runs, {speed('sobol_robust')}): largest total-order "
        f"indices {'; '.join(txt)}; "
        + ", ".join(f"`{n[6:]}` ST ≤ {max(st[o][i] for o in st):.2f}"
                    for i, n in enumerate(spec.vary) if max(st[o][i] for o in st) < 0.05)
        + " in both.")
    out += _crushing(results, table)
    bs = json.loads((results / "benchmark_study.json").read_text())
    met = "met" if bs["speedup"] >= 1.7 else "NOT met"
    out.append(
        f"- **The study engine** (`python validation/benchmark_study.py` "
        f"{host.sentence(bs['host'])}, {bs['runs']} runs of "
        f"2 s on a Dask LocalCluster, {len(bs['rounds'])} interleaved rounds, medians): two "
        f"workers give {bs['speedup']:.2f}× the runs per second of one "
        f"({bs['speedup_range'][0]:.2f}–{bs['speedup_range'][1]:.2f}; target 1.7×, {met}); two "
        f"plain processes without Dask give {bs['plain_speedup']:.2f}× on this host "
        f"({bs['plain_speedup_range'][0]:.2f}–{bs['plain_speedup_range'][1]:.2f}), and two Dask "
        f"workers {100 * bs['of_plain_processes']:.0f} % of their runs per second. Scheduling, "
        f"serialisation and plant building cost {100 * bs['engine_overhead']:.1f} % of the "
        f"simulation time (target ≤ 5 %); {bs['simulated_s_per_wall_s']:.3g} simulated seconds "
        f"per wall second.")
    return out


def render_mujoco(results: Path = RESULTS) -> str:
    """The "Use it in MuJoCo" section's agreement list, from mujoco_crosscheck.json."""
    mc = _load(results, "mujoco_crosscheck")
    st, dy, sp, reg = mc["static"], mc["dynamic"], mc["speed"], mc["regularisation"]
    soft = {r["impedance"]: r for r in dy["rows"]}
    cl = mc["closed_loop"]

    def off(ctrl, rot):
        row = cl[ctrl]
        dofs = DOF[3:] if rot else DOF[:3]
        return 1e6 * max(abs(row["mujoco"][d] - row["pinocchio"][d]) for d in dofs)

    ok = all(not r["mujoco_vs_pinocchio"] for r in cl.values())
    return "\n".join([
        MJ_BEGIN,
        f"Measured by `python validation/mujoco_crosscheck.py` (MuJoCo {mc['mujoco_version']}, "
        f"step {1e6 * mc['timestep_s']:g} µs; `validation/results/mujoco_crosscheck.md`):",
        "",
        f"- **Accelerations**, {dy['states']} random consistent states: MuJoCo's mantle "
        f"acceleration under the same actuator forces differs from `Crusher.forward_dynamics` by "
        f"at most {soft[0.9999]['max_relative']:.2g} (relative) with the stiffest loops MuJoCo "
        f"allows (impedance 0.9999), linearly in 1 − d ({soft[0.9]['max_relative']:.2g} at 0.9); "
        f"extrapolated to hard loops the two engines agree to "
        f"{dy['hard_limit']['max_relative']:.1g}.",
        f"- **Static**: the forces `inverse_dynamics(X, 0, 0)` hold MuJoCo's mantle at home and "
        f"three other poses to {st['max_position_drift_m']:.1g} m and "
        f"{st['max_angle_drift_rad']:.1g} rad over {st['duration_s']:g} s; the loops stay closed "
        f"to {st['max_loop_gap_m']:.1g} m.",
        f"- **Closed loop**, both controllers unchanged on the MuJoCo plant (2 s, disturbed): "
        f"RMS tracking errors {'within' if ok else 'NOT within'} two engines' agreement "
        f"({ENGINE_AGREEMENT.describe()}) of the Pinocchio plant's (CTC's millimetre errors "
        f"to {off('ctc', False):.2g} µm "
        f"/ {off('ctc', True):.2g} µrad, the robust law's micrometre errors to "
        f"{off('robust', False):.2g} µm / {off('robust', True):.2g} µrad); loops closed to "
        f"{max(r['mujoco']['max_loop_gap_m'] for r in cl.values()):.1g} m. At longer MuJoCo "
        f"steps, the feedback still computed outside MuJoCo: " + "; ".join(
            f"{ctrl.upper()} at {1e6 * co['step_s']:g} µs "
            + ("within it" if not co["vs_pinocchio"] else
               f"not (forces {co['force_range'][0]:.0f} … {co['force_range'][1]:.0f} N)")
            for ctrl in ("ctc", "robust") for co in cl[ctrl]["coarse"]) + ".",
        "- **The robust law at MuJoCo's usual steps** (`simulate_mujoco(plant, ..., "
        "feedback=\"implicit\")` on `MujocoPlant(crusher, timestep=h, feedback=True)`: the law's "
        "velocity tangent handed to MuJoCo's implicitfast integrator as six velocity actuators "
        "on the mantle, the legs supplying the law's force): free of chatter at every step "
        "tried, " + "; ".join(
            f"{1e6 * r['step_s']:g} µs: x {1e6 * r['rms']['x']:.2g} µm, α "
            f"{1e6 * r['rms']['alpha']:.3g} µrad, forces {r['force_range'][0]:.0f} … "
            f"{r['force_range'][1]:.0f} N" for r in cl["robust"]["implicit"])
        + f" (Pinocchio: x {1e6 * cl['robust']['pinocchio']['x']:.2g} µm, α "
        f"{1e6 * cl['robust']['pinocchio']['alpha']:.3g} µrad); within the agreement criterion "
        + (f"up to {1e6 * max(r['step_s'] for r in cl['robust']['implicit'] if not r['vs_pinocchio']):g} µs."
           if any(not r["vs_pinocchio"] for r in cl["robust"]["implicit"]) else
           "at none of them: a first-order step through a stiff loop blurs the micrometres.")
        + " Accelerations above are over the sampled states; near-static states, whose loop "
        "forces are larger, differ more.",
        f"- **Model**: the regularising mass and inertia ({reg['mass_kg']:g} kg, "
        f"{reg['inertia_kg_m2']:g} kg·m², MuJoCo's floor) change the task-space mass matrix by "
        f"{reg['max_relative_change']:.1g} (relative).",
        f"- **Speed**: one `mj_step` {sp['mj_step_us']:.1f} µs against {sp['plant_evaluation_us']:.1f} "
        f"µs for one evaluation of our plant, but the stiff robust law needs MuJoCo's "
        f"{1e6 * sp['mujoco_timestep_s']:g} µs step: a {sp['run_duration_s']:g} s robust run takes "
        f"{sp['mujoco_wall_s']:.0f} s on MuJoCo ({sp['mujoco_real_time_factor']:.2f}× real time) "
        f"and {sp['pinocchio_wall_s']:.1f} s on ours ({sp['pinocchio_real_time_factor']:.1f}×), "
        f"measured in the same run.",
        MJ_END,
    ])


def _um(v: float, i: int) -> str:
    return f"{1e6 * v:.2g} {'µm' if i < 3 else 'µrad'}"


def _margins(design: dict) -> str:
    """The margins sentence of the ADRC block (adrc_report.json's design part)."""
    if "gains_2khz" not in design:
        return ""
    r = {row["rate"]: row for row in design["rates"]}[2000.0]
    m, spec = r["margins"], design["margin_spec"]
    meet = [g for g in design["gains_2khz"] if g["meets"]]
    fastest = max(meet, key=lambda g: (g["omega_c_hz"], -g["omega_o_over_omega_c"]))
    return (f" Broken at the command, the 2 kHz loop has a phase margin of "
            f"{m['phase_margin_deg']:.0f}°, Ms {m['ms']:.2f} and a delay margin of "
            f"{1e3 * m['delay_margin_s']:.1f} ms (crossover {m['crossover_hz']:.0f} Hz); one "
            f"more sample of delay the observer does not know leaves "
            f"{r['phase_margin_extra_sample_deg']:.0f}°, and a force lag slower than "
            f"{r['min_lag_hz']:.0f} Hz destabilises it. The gains meet PM ≥ "
            f"{spec['phase_margin_deg']:g}° and Ms ≤ {spec['ms']:g} at 2 kHz up to ω_c = "
            f"2π·{fastest['omega_c_hz']:g} rad/s (ω_o = {fastest['omega_o_over_omega_c']:g} ω_c).")


def _chain_step(results: Path) -> str:
    """The compiled controller step's bullet, from benchmark_simulation.json."""
    b = _load(results, "benchmark_simulation")
    ch, cases = b["chain_step"], b["cases"]
    pr, di = ch["production"], ch["disturbed"]
    base = cases["robust/disturbed"]["wall_time"]
    two = cases["adrc/disturbed at 2 kHz on encoders"]["wall_time"] / base
    ten = cases["adrc/disturbed at 10 kHz on encoders"]["wall_time"] / base
    missed = [t for t in b["targets"] + b["chain_targets"] if not t["met"]]
    return (f"- **The controller step in compiled code** (`crusher_pin/_ext/crusher_chain.h`, "
            f"callable from C without Python; `python validation/benchmark_simulation.py`, one "
            f"process): per sample at 2 kHz, median {1e6 * pr['median_s']:.1f} µs, p99.9 "
            f"{1e6 * pr['p999_s']:.1f} µs, max {1e6 * pr['max_s']:.0f} µs on the production "
            f"run's readings (the bed model included), {1e6 * di['median_s']:.1f} / "
            f"{1e6 * di['p999_s']:.1f} µs without a bed (readings in, command out, the "
            f"Python call included); a whole sample through Python, the simulated encoders "
            f"included, {1e6 * pr['sample_median_s']:.1f} µs on the compiled step and "
            f"{1e6 * pr['python_median_s']:.0f} µs on the Python chain; at most "
            f"{max(pr['kinematics_iterations_max'], di['kinematics_iterations_max'])} Newton "
            f"iterations of the forward kinematics. The engine calls the compiled step at "
            f"each sample of a run on noise-free encoders: a 20 s ADRC run on encoders costs "
            f"{two:.1f}× the continuous robust run at 2 kHz and {ten:.1f}× at 10 kHz (targets "
            f"1.5× and 3×). "
            + ("Every benchmark target met." if not missed else "Not met: " + "; ".join(
                f"{t['case']} ({t['value'] / t['bound']:.2f}× its target)" for t in missed)
               + "."))


def render_adrc(results: Path = RESULTS) -> str:
    """The real controller's block (README and docs/adrc.md): the controller issue's targets
    from adrc_report.json and the `implementation` study's answers from its runs.parquet."""
    import pandas as pd

    rep = _load(results, "adrc_report")
    tg, design = rep["targets"], rep["design"]
    a, rb, ct, cont = tg["adrc"], tg["robust"], tg["ctc"], tg["robust_continuous_ideal"]
    lim = tg["adrc_actuator_limits"]

    def errs(run: dict) -> str:
        return ", ".join(f"{s} {_um(v, i)}" for i, (s, v) in enumerate(zip(
            ("x", "y", "z", "α", "β", "γ"), run["rms"])))

    meets = tg["adrc_meets"]
    missed = [k for k, v in meets.items() if not v]
    rates = {r["rate"]: r for r in design["rates"]}
    unstable = [f"{r:g}" for r, row in rates.items() if not row["stable_at_kappa_1"]]
    lines = [AD_BEGIN,
             f"- **ADRC at 2 kHz on 1 µm encoders with one sample of delay** (`python "
             f"validation/adrc_report.py`, 20 s `disturbed`, RMS over t ≥ 1 s): {errs(a)}; forces "
             f"{a['force_range'][0]:.0f} … {a['force_range'][1]:.0f} N for t ≥ 1 s, but the step "
             f"of the reference at t = 0 asks {a['peak_force_whole_run'] / 1e3:.0f} kN, so the "
             f"run within the 10 kN rating is the one with `--actuator-limits` ({errs(lim)}), "
             f"or with the soft start (`--soft-start 0.5`: from home at rest, peak "
             f"{tg['adrc_soft_start']['peak_force_whole_run']:.0f} N from t = 0 on; "
             f"{errs(tg['adrc_soft_start'])}). "
             f"The paper's robust law at the same settings: {errs(rb)}, forces "
             f"{rb['force_range'][0]:.0f} … {rb['force_range'][1]:.0f} N; CTC: {errs(ct)}; the "
             f"robust law continuous on the exact state: z {_um(cont['rms'][2], 2)}. "
             + ("Every target met." if not missed else
                "Targets not met: " + ", ".join(missed).replace("_", " ") + ".")
             + f" Cost: {a['cost_vs_continuous']:.1f}× the continuous robust run's wall time "
             f"({a['plant_evaluations']:,} plant evaluations in held-force steps of up to 1 ms, "
             f"against {cont['plant_evaluations']:,}).",
             _chain_step(results),
             f"- **Linear design check** (same script): the six decoupled loops (input gains "
             f"κ = eig(M⁻¹·M̂) = {design['machine_kappa'][0]:.3f} … "
             f"{design['machine_kappa'][1]:.3f}) are stable at every rate 0.5 … 20 kHz with one "
             f"sample of delay; at 2 kHz for κ in [{rates[2000.0]['kappa_stable'][0]:.2f}, "
             f"{rates[2000.0]['kappa_stable'][1]:.2f}]"
             + (f"; with an exact model (κ = 1) unstable at {', '.join(unstable)} Hz"
                if unstable else "") + "." + _margins(design)]
    runs = results / "studies" / "implementation" / "runs.parquet"
    if runs.is_file():
        f = pd.read_parquet(runs)
        thr = {"z": 50e-6, "alpha": 5e-6}
        ok = (f["status"] == "ok")
        for d, v in thr.items():
            ok &= f[f"rms_{d}"] <= v
        f = f.assign(passes=ok)
        parts = []
        for (ctrl, scen), g in f.groupby(["controller", "scenario"], sort=False):
            p = g[g["passes"]]
            if not len(p):
                best = g[g["status"] == "ok"]
                parts.append(f"{ctrl}/{scen}: at no point" + (
                    f" (best z {1e6 * best['rms_z'].min():.2g} µm, α "
                    f"{1e6 * best['rms_alpha'].min():.2g} µrad)" if len(best) else ""))
                continue
            low = p.loc[p["control_rate"].idxmin()]
            coarse = p.loc[p["encoder_resolution"].idxmax()]
            parts.append(f"{ctrl}/{scen}: from {low['control_rate'] / 1e3:g} kHz (with "
                         f"{low['encoder_resolution'] * 1e6:g} µm encoders, peak force "
                         f"{low['peak_force']:.0f} N), encoders up to "
                         f"{coarse['encoder_resolution'] * 1e6:g} µm (at "
                         f"{coarse['control_rate'] / 1e3:g} kHz)")
        failed = int((f["status"] != "ok").sum())
        lines.append(f"- **Where each controller holds the paper's continuous robust accuracy** "
                     f"(RMS z ≤ 50 µm and α ≤ 5 µrad; `crusher-pin study implementation`, "
                     f"{len(f)} runs of 3 s, 0.5 … 20 kHz × 0.1 / 1 / 10 µm encoders, one sample "
                     f"of delay; {failed} failed): "
                     + "; ".join(parts) + ".")
    lines.append(AD_END)
    return "\n".join(lines)


def render_crushing(results: Path = RESULTS) -> str:
    """The real operating point's block (README and docs/crushing.md): the sizing and the
    production checks from crushing_checks.json, who tracks from the crushing_production
    study's runs.parquet."""
    import pandas as pd

    pr = _load(results, "crushing_checks")["production"]
    sz, run, cont = pr["sizing"], pr["run"], pr["continuous"]
    f = pd.read_parquet(results / "studies" / "crushing_production" / "runs.parquet")
    weak = float(f["material_scale"].min())

    def length(v: float) -> str:
        return f"{1e6 * v:.3g} µm" if v < 1e-3 else f"{1e3 * v:.3g} mm"

    def angle(v: float) -> str:
        return f"{1e6 * v:.3g} µrad" if v < 1e-3 else f"{1e3 * v:.3g} mrad"

    def scale(v: float) -> str:
        return "the weak bed" if v == weak else f"× {v:g}"

    def errs(row) -> str:
        return (f"x {length(row['rms_x'])}, z {length(row['rms_z'])}, α "
                f"{angle(row['rms_alpha'])}, peak force {row['peak_force'] / 1e3:.3g} kN, CSS "
                f"RMS {length(row['css_rms'])}")

    f["model"] = f["bed_feedforward"].isna().map({True: "", False: " with its bed model"})
    parts = []
    for (ctrl, model), g in f.groupby(["controller", "model"], sort=False):
        g = g.sort_values("material_scale")
        ok, bad = g[g["status"] == "ok"], g[g["status"] != "ok"]
        name = f"**{ctrl}**{model}"
        if not len(ok):
            parts.append(f"{name} leaves the stroke at every scale, the weak bed included "
                         f"({bad.iloc[0]['message'].split(':')[0]})")
            continue
        top = scale(float(ok.iloc[-1]["material_scale"]))
        text = (f"{name} stays in the stroke at every scale" if not len(bad)
                else f"{name} stays in the stroke up to {top}")
        if len(ok) > 1:
            text += f" (at the weak bed {errs(ok.iloc[0])}; at {top}: {errs(ok.iloc[-1])})"
        else:
            text += f" ({errs(ok.iloc[0])})"
        if len(bad):
            text += f" and leaves it from {scale(float(bad['material_scale'].min()))} on"
        parts.append(text)
    failed = "; ".join(f"{k} {v['failed'].split(':')[0]}" if v["failed"] else f"{k} tracks"
                       for k, v in cont.items())
    return "\n".join([
        CR_BEGIN,
        f"- **Sizing** (`crusher-pin sizing`, perfect tracking, 356 rpm, the calibrated bed): "
        f"{sz['mean_power_w'] / 1e3:.1f} kW into the bed (the calibration target "
        f"{sz['calibration_target_w'] / 1e3:g} kW), {sz['energy_per_cycle_j'] / 1e3:.2f} kJ net "
        f"and {sz['positive_work_per_cycle_j'] / 1e3:.2f} kJ positive work per gyration, peak leg "
        f"force {sz['peak_force_n'] / 1e3:.1f} kN against the 10 kN rating (`python "
        f"validation/crushing_checks.py`).",
        f"- **Who tracks at 356 rpm** (`crusher-pin study crushing_production`: 2 kHz, 1 µm "
        f"encoders, one sample of delay, the harmonic observer, the soft start, actuators rated "
        f"50 kN and saturating, 3 s runs, RMS over t ≥ 1 s; the bed from the weak one, × "
        f"{weak:.3g}, to the calibrated one, × 1; each law without and with its own bed model "
        f"fed forward): "
        + "; ".join(parts) + f". In continuous time on the exact state at × 1: {failed}.",
        f"- **What tracking the real load takes**: ADRC at 10 kHz with ω_c = 2π·160 rad/s "
        f"(ω_o = 4ω_c) tracks the calibrated bed to x {1e6 * run['rms']['x']:.2g} µm, z "
        f"{1e6 * run['rms']['z']:.2g} µm, α {1e6 * run['rms']['alpha']:.3g} µrad with forces "
        f"{run['force_range'][0] / 1e3:.0f} … {run['force_range'][1] / 1e3:.0f} kN, "
        f"{run['energy_per_cycle'] / 1e3:.2f} kJ per gyration; energy balance "
        f"{100 * run['balance_relative']:.2f} % (limit 1 %); "
        + ("the RMS errors unchanged within the engine's criterion with the tolerance ÷ 10"
           if not run.get("rms_deviations_from_fine") else "RMS errors NOT converged")
        + " (`python validation/crushing_checks.py`).",
        CR_END])


def render_unknown_bed(results: Path = RESULTS) -> str:
    """The bed nobody knows (README and docs/crushing.md): unknown_bed.json and the
    crushing_unknown_bed study's runs.parquet."""
    import pandas as pd

    ub = _load(results, "unknown_bed")

    def um(v):
        return f"{1e6 * v:.2g}" if v < 1e-5 else f"{1e6 * v:.3g}"

    def pair(r):
        return f"x {um(r['x'])} µm, α {um(r['alpha'])} µrad"

    hid = {(r["rate"], r["case"].split(",")[0] if r["case"] == "exact bed" else r["case"]): r
           for r in ub["hidden"]}
    lines = [UB_BEGIN]
    for rate, target in ((2000.0, (50e-6, 50e-6)), (10000.0, (10e-6, 25e-6))):
        ex, no = hid[(rate, "exact bed")], hid[(rate, "hidden walk, no estimator")]
        rl = hid[(rate, "hidden walk, rls + CSS loop")]
        rp = hid[(rate, "hidden walk, repetitive + CSS loop")]

        def met(r, tgt=target):
            return "met" if (r["x"] <= tgt[0] and r["alpha"] <= tgt[1]
                             and r["beta"] <= tgt[1]) else "not met"

        lines.append(
            f"- **{rate / 1e3:g} kHz, the bed unknown** (`python validation/unknown_bed.py`: "
            f"the production point, 65 kN legs, a hidden ±30 % walk, 20 s, RMS over t ≥ 1 s; "
            f"target ≤ {um(target[0])} µm / {um(target[1])} µrad): with the bed's factor "
            f"learnt online (rls) {pair(rl)} ({met(rl)}); with the harmonic compensator "
            f"(repetitive) {pair(rp)} ({met(rp)}); without {pair(no)}; the exact bed "
            f"{pair(ex)}. The factor's error RMS {rl['bed_error_rms']:.3f}, at most "
            f"{rl['bed_error_max']:.3f}; the CSS off its setpoint by "
            f"{um(rl['css_setpoint_rms_m'])} / {um(rp['css_setpoint_rms_m'])} µm RMS (target "
            f"≤ 100 µm); peak force {rl['peak_force_n'] / 1e3:.1f} kN.")
    st = ub["steps"]
    lines.append(
        "- **A step of the bed** (2 kHz): "
        + "; ".join(f"{s['size']:+.0%}, {s['estimator']}: "
                    + ("" if s["within_5_percent_s"] is None else
                       f"the factor within 5 % after {1e3 * s['within_5_percent_s']:.0f} ms "
                       f"(target ≤ 1 s), ")
                    + f"the step's peak α {1e3 * s['peak_alpha_rad']:.2g} mrad, α RMS "
                    f"{um(s['rms_2s']['alpha'])} µrad over the 2 s after it and "
                    f"{um(s['rms_last_s']['alpha'])} µrad in the last second" for s in st)
        + f". On a constant bed (20 s) the estimate stays within "
        f"{100 * ub['constant']['max_wander']:.2g} % of it.")
    pc = ub["product_change"]
    lines.append(
        "- **The CSS held at a setpoint** (`css_setpoint`, 2 kHz, 50 kN legs): a product change "
        + "; ".join(f"of {1e3 * p['change_m']:+.0f} mm in 2 s is followed within "
                    f"{um(p['max_deviation_m'])} µm"
                    + ("" if p["max_deviation_m"] <= 10e-6 else
                       f", within 10 µm {1e3 * p['settled_after_ramp_s']:.0f} ms after the ramp")
                    + f", the legs at {p['peak_force_n'] / 1e3:.1f} kN at most" for p in pc)
        + " (target: 2 mm in ≤ 2 s within the rating).")
    mg = ub["margins"]
    ok = all(m[k]["pm_deg"] >= 40 and m[k]["ms"] <= 1.6 for m in mg
             for k in ("with", "repetitive"))
    lines.append(
        "- **Margins with each estimator** (the linearised loop: the rls one's regressor the "
        "bed's wrench at six poses of the gyration, the worst; the repetitive one's phasors "
        "states of the loop): "
        + "; ".join(f"{m['rate'] / 1e3:g} kHz PM {m['without']['pm_deg']:.1f}° → "
                    f"{m['with']['pm_deg']:.1f}° / {m['repetitive']['pm_deg']:.1f}°, Ms "
                    f"{m['without']['ms']:.2f} → {m['with']['ms']:.2f} / "
                    f"{m['repetitive']['ms']:.2f}" for m in mg)
        + f" (PM ≥ 40°, Ms ≤ 1.6: {'met' if ok else 'not met'} for both at every rate).")
    if ub.get("wear"):
        w0, w1 = ub["wear"]
        lines.append(
            f"- **A concave that wears** ({1e3 * w0['depth_m']:g} mm over 20 s, 2 kHz): the "
            f"plant's CSS ends at {1e3 * w1['css_end_m']:.2f} mm against the "
            f"{1e3 * w1['css_reference_m']:.2f} mm the CSS loop holds on the controller's "
            f"model, which does not know the wear; the factor learnt reads the worn bed as "
            f"{w1['factor_end']:.3f} of the calibrated one; {pair(w1)} with the estimator, "
            f"{pair(w0)} without. Holding the true CSS needs it measured (not modelled).")
    cv = ub["converged"]
    moved = max(abs(cv[1][k] / cv[0][k] - 1) for k in ("x", "alpha"))  # rls
    lines.append(f"- **Converged**: the 2 kHz hidden-bed run at the tolerance ÷ 10 moves x and "
                 f"α by {100 * moved:.2g} %.")
    path = results / "studies" / "crushing_unknown_bed" / "runs.parquet"
    if path.is_file():
        t = pd.read_parquet(path)
        profiles = list(dict.fromkeys(lab.split(", ")[1] for lab in t["label"]))
        lines += ["", "`crusher-pin study crushing_unknown_bed` (8 s runs, RMS over t ≥ 1 s, α "
                  "[µrad] without an estimator → with rls / repetitive; figure "
                  "`unknown_bed.png`):", "",
                  "| bed | 2 kHz | 5 kHz | 10 kHz |", "|---|---|---|---|"]
        for p in profiles:
            cells = []
            for rate in ("2 kHz", "5 kHz", "10 kHz"):
                a, b, c = (float(t["rms_alpha"][t["label"] == f"{rate}, {p}, {e}"].iloc[0])
                           for e in ("no estimator", "rls", "repetitive"))
                cells.append(f"{um(a)} → {um(b)} / {um(c)}")
            lines.append(f"| {p} | " + " | ".join(cells) + " |")
    lines.append(UB_END)
    return "\n".join(lines)


def _moved(deviations: list[str], *kinds: str) -> float:
    """The largest relative change in deviations of the form "<what> <kind> a vs b <unit>"
    whose kind is one of ``kinds``."""
    out = 0.0
    for d in deviations:
        words = d.split()
        if words[1] not in kinds:
            continue
        k = words.index("vs")
        a, b = float(words[k - 1]), float(words[k + 1])
        out = max(out, abs(a - b) / max(abs(b), 1e-300))
    return out


def render_load(results: Path = RESULTS) -> str:
    """Control under the real load (README, docs/adrc.md and docs/crushing.md): the best design
    per rate, the bed model's sensitivity, the margins, the start-up and the closed-side
    setting, from production_control.json."""
    pc = _load(results, "production_control")
    cases, best, hard = pc["cases"], pc["best"], pc["hard_start"]

    def pose(rms) -> str:
        def two(x):  # two significant digits, never in exponent form
            return f"{float(f'{x:.2g}'):g}"

        def one(i, v):
            if i < 3:
                return f"{two(1e6 * v)} µm" if v < 1e-3 else f"{two(1e3 * v)} mm"
            return f"{two(1e6 * v)} µrad" if v < 1e-3 else f"{two(1e3 * v)} mrad"
        return ", ".join(f"{n} {one(i, v)}" for i, (n, v) in enumerate(
            zip(("x", "y", "z", "α", "β", "γ"), rms)))

    def find(rate, fc, harmonics, bed):
        return next(c for c in cases if (c["rate_hz"], c["omega_c_hz"], c["harmonics"],
                                         c["bed_model"]) == (rate, fc, harmonics, bed))

    def case(c) -> str:
        obs = "the harmonic observer" if c["harmonics"] else "the constant observer"
        bed = ("no bed model" if c["bed_model"] is None else "the exact bed model"
               if c["bed_model"] == 1 else f"the bed model × {c['bed_model']:g}")
        return f"ω_c = 2π·{c['omega_c_hz']:g} rad/s, {obs}, {bed}"

    def target(rate: str) -> str:
        b = best[rate]
        t = b["target"]
        return ("" if t is None else f" (target ≤ {1e6 * t[0]:g} µm / {1e6 * t[1]:g} µrad: "
                + ("met)" if b["meets"] else "NOT met)"))

    def top(rate: float):
        mine = [c for c in cases if c["rate_hz"] == rate]
        return min(mine, key=lambda c: c["rms"][3])

    def margin_ok(c) -> bool:
        return c["phase_margin_deg"] >= 40 and c["ms"] <= 1.6

    two = [c for c in cases if c["rate_hz"] == 2000.0]
    two_ok = min((c for c in two if margin_ok(c)), key=lambda c: c["rms"][3])
    two_top, five, ten = top(2000.0), top(5000.0), top(10000.0)
    base = find(2000.0, 40.0, None, None)
    harm = find(2000.0, 40.0, [1], None)
    off = [c for c in two if c["bed_model"] not in (None, 1.0)]
    conv = pc["convergence"]
    converged = all(not c["deviations_at_tolerance_over_10"] for c in conv)
    return "\n".join([
        LO_BEGIN,
        f"- **Control under the real load** (`python validation/production_control.py`: 356 "
        f"rpm, the calibrated bed, legs rated {pc['rating_n'] / 1e3:g} kN and saturating, 1 µm "
        f"encoders, one sample of delay, the production soft start, 3 s runs, RMS over t ≥ 1 "
        f"s). At 10 kHz with {case(ten)}: {pose(ten['rms'])}{target('10000')}; at "
        f"5 kHz with {case(five)}: {pose(five['rms'])}{target('5000')}. At 2 kHz the constant "
        f"observer without a bed model leaves {pose(base['rms'])} and the harmonic one "
        f"{pose(harm['rms'])}; the best within phase margin ≥ 40° and Ms ≤ 1.6 is "
        f"{case(two_ok)}: {pose(two_ok['rms'])} (PM {two_ok['phase_margin_deg']:.0f}°, Ms "
        f"{two_ok['ms']:.2f}); the smallest error at all, {case(two_top)}: "
        f"{pose(two_top['rms'])}, has PM {two_top['phase_margin_deg']:.0f}° and Ms "
        f"{two_top['ms']:.2f}: the harmonic observer's internal model costs margin at every "
        f"gain tried. The bed model 20 % off at 2 kHz, ω_c = 2π·60 rad/s: "
        + "; ".join(f"{'harmonic' if c['harmonics'] else 'constant'} observer, × "
                    f"{c['bed_model']:g}: α {1e6 * c['rms'][3]:.3g} µrad" for c in off)
        + ": what limits 2 kHz is how well the controller knows the bed.",
        "- **Start-up and closed-side setting**: with the soft start every run stays within "
        "the rating from t = 0 "
        + ("(peak forces " if pc["forces_within_rating_whole_run"] else "(NOT: peak forces ")
        + f"{min(c['peak_force_whole_run_n'] for c in cases) / 1e3:.1f} … "
        f"{max(c['peak_force_whole_run_n'] for c in cases) / 1e3:.1f} kN); "
        + ("with the paper's hard start the legs saturate at the rating in the start-up"
           if hard["peak_force_whole_run_n"] >= (1 - 1e-9) * pc["rating_n"] else
           f"the paper's hard start peaks at {hard['peak_force_whole_run_n'] / 1e3:.1f} kN")
        + ". The closed-side setting "
        f"(the smallest discharge gap, {1e3 * ten['css']['reference']:.2f} mm by the reference) "
        f"deviates by RMS {1e6 * two_ok['css']['rms']:.2g} µm (max "
        f"{1e6 * two_ok['css']['max']:.2g} µm) at 2 kHz within the margins, "
        f"{1e6 * two_top['css']['rms']:.2g} µm at the 2 kHz best and "
        f"{1e6 * ten['css']['rms']:.2g} µm at 10 kHz; {1e3 * base['css']['rms']:.2g} mm for the "
        f"constant observer without a bed model. "
        + ("The best designs' figures hold with the tolerance ÷ 10 (the engine's 2 % "
           "criterion)." if converged else
           "With the tolerance ÷ 10 the best designs' RMS errors move by up to "
           f"{100 * max(_moved(c['deviations_at_tolerance_over_10'], 'rms') for c in conv):.1f}"
           " % and their maxima and peak forces by up to "
           f"{100 * max(_moved(c['deviations_at_tolerance_over_10'], 'max', 'min') for c in conv):.0f}"
           " % (the engine's criterion is 2 %): two digits are quoted."),
        LO_END])


def _pose(values, digits: int = 2) -> str:
    """Six pose errors [m, rad] as "x 1.2, y …, γ … µm / µrad"."""
    names = ("x", "y", "z", "α", "β", "γ")
    vals = values.values() if isinstance(values, dict) else values
    return ", ".join(f"{n} {1e6 * v:.{digits}g}" for n, v in zip(names, vals))


def render_calibration(results: Path = RESULTS) -> str:
    """The calibration block (README and docs/calibration.md): the designs from
    calibration.json, the controllers on the result from the calibration study."""
    import pandas as pd

    cal = _load(results, "calibration")
    g, r = cal["designs"]["greedy"], cal["designs"]["random"]
    f = pd.read_parquet(results / "studies" / "calibration" / "runs.parquet")
    ok = f[f["status"] == "ok"]

    def arm(name: str) -> str:
        sub = ok[ok["controller"] == name]
        med = [float(sub[f"rms_{d}"].median()) for d in DOF]
        worst = [float(sub[f"rms_{d}"].max()) for d in DOF]
        return f"median {_pose(med)}, worst {_pose(worst)}"

    n = int(f["controller"].value_counts().iloc[0])
    return "\n".join([
        CA_BEGIN,
        f"- **The pose the calibrated geometry computes** (`python validation/"
        f"calibration_report.py`: {cal['machines']} machines with σ = "
        f"{1e3 * cal['hinge_error_m']:g} mm hinge errors and {1e3 * cal['encoder_offset_m']:g} "
        f"mm encoder offsets, {cal['poses']} poses, instrument {1e6 * cal['pose_noise'][0]:g} µm"
        f" / {1e6 * cal['pose_noise'][1]:g} µrad, 1 µm encoders; RMS along the gyration in µm "
        f"and µrad): designed poses median {_pose(g['pose_error_rms_median'])}, worst "
        f"{_pose(g['pose_error_rms_max'])} ({g['machines_within_target']} of {cal['machines']} "
        f"machines within 5 µm / 5 µrad in every coordinate"
        + ("" if "pose_counts" not in cal else "; " + ", ".join(
            f"{c['machines_within_target']} with {c['poses']} poses (worst "
            f"{1e6 * c['worst']:.2g})" for c in cal["pose_counts"]))
        + "); random poses of the same count "
        f"median {_pose(r['pose_error_rms_median'])}, worst {_pose(r['pose_error_rms_max'])} "
        f"({r['machines_within_target']} within); the drawing's geometry on these machines "
        f"median {_pose(g['nominal_pose_error_rms_median'], 3)}. Over random workspace poses "
        f"the designed campaign gives median {_pose(g['workspace_pose_error_rms_median'])}.",
        f"- **The parameters**: hinge coordinates {1e6 * g['hinge_error_rms_median_m']:.0f} µm "
        f"and encoder offsets {1e6 * g['encoder_offset_error_rms_median_m']:.0f} µm RMS from the "
        f"truth (median), the well-identified combinations to "
        f"{1e6 * g['well_identified_error_rms_median_m']:.2g} µm; condition number "
        f"{g['condition_number_median']:.0f} (a hinge moved along its leg looks like an encoder "
        f"offset). A 60-pose calibration takes {g['seconds_median']:.1f} s (design and fit; at "
        f"most {g['seconds_max']:.1f} s).",
        *([] if "z_rms" not in g else [
            f"- **What it is worth as a measurement** (the same campaigns; docs/calibration.md): "
            f"the truth's z-scores against the stated standard uncertainties RMS "
            f"{g['z_rms']:.2f} (target 0.7 … 1.3: "
            f"{'met' if 0.7 <= g['z_rms'] <= 1.3 else 'not met'}); the fits' χ² P(larger) median "
            f"{g['chi2_p_median']:.2f}, smallest {g['chi2_p_min']:.2g}; the pose's predicted "
            f"uncertainty along the gyration (median of the largest) "
            f"{_pose(g['pose_uncertainty_gyration_median'])}. The encoder offsets: closer to "
            f"the truth than the drawing on {g['offsets_closer']} of {cal['machines']} "
            f"machines, closer or stated with an uncertainty larger than themselves on "
            f"{g['offsets_said']} (target: every machine; not met without a prior toward the "
            f"drawing). One pose 1 mm off and one reading 1 mm off: "
            + "; ".join(f"{c['outliers'][0]['what']} of row {c['outliers'][0]['row']} named at "
                        f"{abs(c['outliers'][0]['normalised_residual']):.0f} σ and excluded, the "
                        f"pose error within {100 * c['largest_change_from_clean']:.0f} % of the "
                        f"clean campaign's"
                        + ("" if "largest_change_from_clean_less_row" not in c else
                           f", within {100 * c['largest_change_from_clean_less_row']:.2g} % of "
                           f"the clean campaign's without that row (itself "
                           f"{100 * c['clean_less_row_change_from_clean']:.0f} % from the "
                           f"clean one's)")
                        for c in (cal["outliers"]["pose 1 mm off"],
                                  cal["outliers"]["reading 1 mm off"]))
            + " (target 10 %: not met; below this figure's own floor, since one good pose of "
              "60 less moves these few-µm errors by as much)."]),
        *([] if "registration" not in cal else [
            f"- **The instrument's frame** (an instrument 1 mm / 1 mrad off the base frame, "
            f"machine 1): unregistered the fit's residual is as clean "
            f"({1e6 * cal['registration']['unregistered']['residual_rms_m']:.2g} µm) and the pose "
            f"off by {_pose(cal['registration']['unregistered']['pose_error_rms'], 3)}; "
            f"registered from 8 reference points (`--reference-points`) "
            + "; ".join(f"{k.split(', ')[1]}: within "
                        f"{100 * v['largest_change_from_clean']:.2g} % of the clean campaign's"
                        for k, v in cal["registration"].items() if k.startswith("registered"))
            + " (target 10 %: met with exact reference points only)."]),
        *([] if "holdout" not in cal else [
            f"- **On held-out poses** (`crusher-pin calibrate --holdout 0.2`: every 5th of the "
            f"60 poses set aside, the fit on the others, {len(cal['holdout'])} machines, ISO "
            f"9283 pose accuracy of one visit each): AP_P mean "
            f"{1e6 * sum(h['AP_P_mean_m'] for h in cal['holdout']) / len(cal['holdout']):.3g} "
            f"µm, max "
            f"{1e6 * max(h['AP_P_max_m'] for h in cal['holdout']):.3g} µm; AP_a, AP_b, AP_c max "
            + ", ".join(f"{1e6 * max(v):.3g}" for v in zip(*[h["AP_abc_max_rad"]
                                                             for h in cal["holdout"]]))
            + " µrad — the instrument's 10 µm / 20 µrad is in them: one visit cannot tell the "
            "calibration's few µm from it (repeated visits give the repeatability, tests)."]),
        *([] if "prior" not in cal else [
            f"- **With the drawing's tolerance as a prior** (`crusher-pin calibrate --tolerance "
            f"{cal['prior']['prior_m']:g}`, the same campaigns): hinges "
            f"{1e6 * cal['prior']['hinge_error_rms_median_m']:.0f} µm and encoder offsets "
            f"{1e6 * cal['prior']['encoder_offset_error_rms_median_m']:.0f} µm from the truth "
            f"(median; {1e6 * g['hinge_error_rms_median_m']:.0f} and "
            f"{1e6 * g['encoder_offset_error_rms_median_m']:.0f} µm without), the offsets "
            f"closer than the drawing or stated larger than themselves on "
            f"{cal['prior']['offsets_said']} of {cal['machines']} machines, z-scores RMS "
            f"{cal['prior']['z_rms']:.2f}; the pose along the gyration median "
            f"{_pose(cal['prior']['pose_error_rms_median'])}, worst "
            f"{_pose(cal['prior']['pose_error_rms_max'])} "
            f"({cal['prior']['machines_within_target']} of {cal['machines']} within 5 µm / "
            f"5 µrad), over the workspace median "
            f"{_pose(cal['prior']['workspace_pose_error_rms_median'])}."]),
        f"- **The controllers on the result** (`crusher-pin study calibration`: {n} machines, "
        f"`disturbed`, 2 kHz, 1 µm encoders, one sample of delay, 3 s, RMS over t ≥ 1 s, the "
        f"true pose against the reference): ADRC believing the drawing {arm('adrc')}; "
        f"calibrated by 60 poses {arm('adrc+cal60')}. The paper's robust law, drawing "
        f"{arm('robust')}; calibrated {arm('robust+cal60')} (what is left is its own sampling "
        f"at 2 kHz, as on the drawn machine).",
        CA_END])


def render_drake(results: Path = RESULTS) -> str:
    """The Drake cross-check's block (drake_crosscheck.json)."""
    d = _load(results, "drake_crosscheck")
    st, ac, cl = d["static"], d["accelerations"], d["closed_loop"]

    def law(name: str) -> str:
        c = cl[name]
        h = c["largest_agreeing_step_s"]
        if h is None:
            tried = ", ".join(f"{1e6 * r['step_s']:g} µs" for r in c["rows"])
            return f"{name.upper()} agrees at none of the steps tried ({tried})"
        row = next(r for r in c["rows"] if r["step_s"] == h)
        return (f"{name.upper()} within it up to {1e6 * h:g} µs (x {1e6 * row['rms'][0]:.3g} µm,"
                f" α {1e6 * row['rms'][3]:.3g} µrad against Pinocchio's "
                f"{1e6 * row['pinocchio_rms'][0]:.3g} µm, "
                f"{1e6 * row['pinocchio_rms'][3]:.3g} µrad; {row['wall_s']:.1f} s for "
                f"{c['duration_s']:g} s, ours {c['pinocchio_wall_s']:.2f} s)")

    steps = "; ".join(f"h = {r['step_s']:g} s: {r['max_relative']:.1e}" for r in ac["rows"])
    lines = [DK_BEGIN,
             f"Measured by `python validation/drake_crosscheck.py` (Drake {d['drake']}; "
             f"`validation/results/drake_crosscheck.md`):", "",
             f"- **Static**: the forces `inverse_dynamics(X, 0, 0)` hold Drake's mantle at home "
             f"and three other poses to {st['max_drift_m']:.1e} m and {st['max_drift_rad']:.1e} "
             f"rad over {st['duration_s']:g} s at {1e6 * st['step_s']:g} µs steps; the ball "
             f"constraints stay closed to {st['max_loop_gap_m']:.0e} m.",
             f"- **Accelerations**, {ac['states']} random consistent states, the one-step "
             f"velocity change of Drake's SAP plant against `Crusher.forward_dynamics` "
             f"(largest relative difference): {steps}; extrapolated to h → 0 "
             f"{ac['extrapolated']['max_relative']:.1e}. It does not shrink with the step, "
             f"and it is SAP's, measured: at rest Drake differs from ours by "
             f"{ac['at_rest']['ours_max_relative']:.1e} (within 1e-3), which SAP's "
             f"near-rigid regularisation of the ball constraints makes (R = β²/(4π²)·‖W_ii‖/3, "
             f"β = {ac['sap_beta']:g} fixed in Drake; the plant's near-rigid threshold is for "
             f"contact): a model of the step with it, written with Pinocchio's terms, gives "
             f"Drake's to {ac['at_rest']['sap_model_max_relative']:.0e}. In motion the one step "
             f"also enforces the loops at the velocity level at its start pose (J·v⁺ = 0 in "
             f"Drake's world-frame velocities of the mantle), leaving their velocity-product "
             f"term to the next steps' position correction: "
             f"{ac['in_motion']['ours_max_relative']:.1e} from ours, "
             f"{ac['in_motion']['sap_model_max_relative']:.0e} from the model "
             f"(`sap_step_acceleration`). The trajectories agree (below).",
             f"- **Closed loop** (2 s `disturbed`, the controller evaluated at every SAP step, "
             f"RMS over t ≥ 1 s against the Pinocchio plant with the engines' agreement "
             f"criterion, 3 % + 1.5 µm / 2 µrad, forces 3 % + 10 N): {law('ctc')}; "
             f"{law('robust')}."]
    if "ctc_20s_wall_s" in d:
        lines[-1] += (f" A 20 s CTC run on Drake at {1e6 * d['ctc_20s_step_s']:g} µs takes "
                      f"{d['ctc_20s_wall_s']:.0f} s.")
    dg = d.get("digital")
    if dg is not None:
        lines.append(
            f"- **The digital chain on Drake** (ADRC at 2 kHz, 1 µm encoders, one sample of "
            f"delay, the soft start; {1e6 * dg['step_s']:g} µs steps; 2 s `disturbed`): RMS x "
            f"{1e6 * dg['rms'][0]:.2g} µm, α {1e6 * dg['rms'][3]:.2g} µrad against ours "
            f"{1e6 * dg['pinocchio_rms'][0]:.2g} µm, {1e6 * dg['pinocchio_rms'][3]:.2g} µrad: "
            + ("within" if dg["rms_agree"] else "NOT within") + " the agreement criterion"
            + ("" if not dg["deviations"] else
               " for the RMS errors; their maxima, set by the encoders' 1 µm quantisation, are "
               "not") + ".")
    return "\n".join(lines + [DK_END])


def render_times(results: Path = RESULTS) -> str:
    """How long the README's commands take (command_times.json; what it measured)."""
    t = _load(results, "command_times")
    s = t["seconds"]

    def both(name: str) -> str:
        idle, loaded = s[name]["idle"], s[name]["loaded"]
        if idle >= 120:
            return f"{idle / 60:.1f} min idle, {loaded / 60:.1f} min loaded"
        return f"{idle:.0f} s idle, {loaded:.0f} s loaded"

    parts = [f"{what} {both(name)}" for name, what in (
        ("install", "the install into a fresh virtual environment"),
        ("reproduce", "`crusher-pin reproduce`"), ("tests", "the tests")) if name in s]
    parts.append(f"a 20 s ADRC run on encoders {both('adrc_encoders_20s')} "
                 f"({t['adrc_over_robust']['idle']:g}× and {t['adrc_over_robust']['loaded']:g}× "
                 f"the continuous robust run)")
    return "\n".join([
        TI_BEGIN,
        f"On a {t['cores']}-core machine (`python validation/command_times.py`; loaded = "
        f"{t['load']}): " + "; ".join(parts) + ".",
        TI_END])


def _sig(v: float) -> str:
    """Three significant digits, never in exponent form."""
    return f"{v:,.0f}" if abs(v) >= 1000 else f"{v:.3g}"


def render_engines(results: Path = RESULTS) -> str:
    """The one loop on four engines (engines_crosscheck.json): the RMS errors of each case on
    each plant, their differences sized against the ensemble, and the speed against before."""
    e = _load(results, "engines_crosscheck")
    engines = ("pinocchio", "lagrange", "mujoco", "drake")
    titles = {"ctc": "CTC, continuous", "adrc": "ADRC, 2 kHz, encoders, 1 sample delay",
              "crushing": "robust, `crushing`"}
    lines = [EN_BEGIN,
             f"Measured by `python validation/engines_crosscheck.py` {host.sentence(e['host'])}"
             f" (MuJoCo {e['mujoco']}, Drake {e['drake']}; "
             f"`validation/results/engines_crosscheck.md`, `.png`): {e['duration_s']:g} s "
             f"`disturbed` unless said, RMS over t ≥ 1 s, x [µm] / α [µrad], and the largest "
             f"difference of the six RMS errors from Pinocchio's.", "",
             "| case | " + " | ".join(engines) + " |", "|---|" + "---|" * len(engines)]
    for name, case in e["cases"].items():
        cells = []
        for eng in engines:
            row = case["rows"][eng]
            cell = f"{_sig(1e6 * row['rms'][0])} / {_sig(1e6 * row['rms'][3])}"
            if eng != "pinocchio":
                cell += f" ({100 * max(row['rms_relative']):.2g} %)"
            cells.append(cell)
        lines.append(f"| {titles.get(name, name)} | " + " | ".join(cells) + " |")
    notes = []
    for name, case in e["cases"].items():
        ex, ens = case["explained"], case["rows"]["ensemble"]
        off = {k: v for k, v in ex.items() if isinstance(v, dict) and k in engines
               and v["verdict"] != "within 5 %"}
        if not off:
            notes.append(f"{titles.get(name, name)}: every engine within 5 % of Pinocchio")
            continue
        parts = [f"{k} {100 * v['max_rms_relative']:.2g} % on {v['worst_dof']} (at most "
                 f"{v['max_sigma']:.1f} σ from the ensemble's mean, on {v['sigma_dof']}: "
                 f"{v['verdict']})" for k, v in off.items()]
        extra = {k: v for k, v in ex.items()
                 if isinstance(v, dict) and k not in engines and not k.startswith("pinocchio")}
        shorter = [f"{k} {100 * v['max_rms_relative']:.2g} % ({v['verdict']})"
                   for k, v in extra.items()]
        # an engine beyond the ensemble that comes within it at a shorter step: its step's
        steps = [f"{k.split()[0]}'s excess is its step's: at {k.split(maxsplit=1)[1]} it is "
                 f"{v['verdict']}" for k, v in extra.items()
                 if k.split()[0] in off and off[k.split()[0]]["verdict"] == "beyond the ensemble"
                 and v["verdict"] != "beyond the ensemble"]
        notes.append(
            f"{titles.get(name, name)}: these errors are below the encoders' 1 µm resolution and "
            f"a statistic of their quantisation — Pinocchio alone, from {ens['members']} starts "
            f"moved by {ens['perturbation'] * 1e9:g} nm, moves its RMS by up to "
            f"{100 * ex['ensemble_max_relative']:.2g} % ({ex['ensemble_worst_dof']}); "
            + "; ".join(parts)
            + (f"; at shorter steps {', '.join(shorter)}" if shorter else "")
            + ("; " + "; ".join(steps) if steps else "")
            + f"; the loops' largest closure error, MuJoCo "
              f"{case['rows']['mujoco']['max_loop_residual']:.0e} m, Drake "
              f"{case['rows']['drake']['max_loop_residual']:.0e} m")
    lines += ["", "- " + ".\n- ".join(notes) + "."]
    sp = e.get("speed")
    if sp:
        ok = {k: v for k, v in sp.items() if "error" not in v}
        lines.append(
            f"- Speed against the runners before the one loop (`--before`, smallest of "
            f"{e['repeats']} fresh processes each): "
            + ", ".join(f"{k} {v['ratio']:.2f}×" for k, v in ok.items())
            + " (the crushing run gains the compiled closed-side setting of issue 42).")
    return "\n".join(lines + [EN_END])


def render_elastic(results: Path = RESULTS) -> str:
    """The elastic machine (modes_crosscheck.json, elastic_loop.json): its first frequencies
    on three engines, the ring-down, and where ADRC's sampled loop holds against the legs'
    stiffness, with the time-domain runs on 150 N/µm legs."""
    m, e = _load(results, "modes_crosscheck"), _load(results, "elastic_loop")
    lines = [EL_BEGIN, "", "| machine (drives held) | first frequencies [Hz] | MuJoCo | Drake |",
             "|---|---|---|---|"]
    def ordered(keys, first):  # the JSON's keys are sorted: the scripts' order first
        return [k for k in first if k in keys] + [k for k in keys if k not in first]

    for name in ordered(list(m["engines"]), ("legs 150 N/µm", "reference (legs + hinges)",
                                             "legs 76 N/µm")):
        r = m["engines"][name]
        first = ", ".join(f"{f:.1f}" for f in r["pinocchio_hz"][:6])
        lines.append(f"| {name} | {first} | {r['mujoco_rel']:.0e} | {r['drake_rel']:.0e} |")
    rd = m["ring_down"]
    lines += ["", f"MuJoCo's and Drake's columns: their own dynamics' largest relative "
              f"difference from Pinocchio over the first 12 (`python validation/"
              f"modes_crosscheck.py`, Drake at a 2 µs SAP step); a ring-down on the elastic "
              f"plant peaks at {rd['peak_hz']:.2f} Hz against the linear {rd['linear_hz']:.2f} "
              f"Hz. ADRC's sampled loop linearised on the machine (`python validation/"
              f"elastic_loop.py`, drive side 5 kg): the softest legs from which it is stable, "
              f"and from which it meets PM >= 40°, Ms <= 1.6, on every stiffer leg (and the "
              f"bands where it is not stable):", "",
              "| design | encoders across the legs | on the drives |", "|---|---|---|"]

    def k(v):
        return "none in 10-10,000" if v is None else f"{v / 1e6:.0f}"

    names = ordered(list(dict.fromkeys(n.rsplit(", ", 1)[0] for n in e["sweep"])),
                    ("today 2 kHz", "production 10 kHz", "below the modes 2 kHz"))
    def cell(r):
        def band(a, b):
            if a <= 1.0001e7:
                return f"≤ {b / 1e6:.0f}"
            return f"≈ {a / 1e6:.0f}" if a == b else f"{a / 1e6:.0f}-{b / 1e6:.0f}"

        bands = "; unstable " + ", ".join(band(a, b) for a, b in r.get("unstable_bands", [])) \
            if r.get("unstable_bands") else ""
        return f"{k(r['stable_from'])} / {k(r['margins_from'])} N/µm{bands}"

    for n in names:
        lines.append(f"| {n} | {cell(e['sweep'][f'{n}, leg'])} | "
                     f"{cell(e['sweep'][f'{n}, drive'])} |")
    lines += ["", "On 150 N/µm legs, 3 s of `disturbed` at 2 kHz on 1 µm encoders (RMS over "
              "t >= 1 s):", ""]
    for r in e["time_domain"]:
        if r.get("half_step"):
            continue
        what = f"{r['design']}, {r['encoder_side']} encoders" if r["encoder_side"] != \
            "rigid machine" else f"{r['design']}, the rigid machine"
        if "failed" in r:
            lines.append(f"- {what}: unstable ({r['failed'].split(': ', 1)[-1][:80]})")
        else:
            x = r["rms"]
            lines.append(f"- {what}: x {x['x'] * 1e6:.2g} µm, z {x['z'] * 1e6:.2g} µm, "
                         f"α {x['alpha'] * 1e6:.2g} µrad, γ {x['gamma'] * 1e6:.2g} µrad")
    eng = e.get("engines", [])
    if eng:
        lines += ["", "The elastic machine on three engines (150 N/µm legs, 3 s `disturbed`, x [µm] / "
                  "α [µrad] RMS, wall time):", ""]
        for law in dict.fromkeys(r["law"] for r in eng):
            rows = [r for r in eng if r["law"] == law]
            digits = 3 if law == "ctc" else 2  # ADRC's sub-µm errors hold 2 (half the step: 1 %)
            def sig(v, digits=digits):  # to ``digits`` significant digits, written out
                return f"{float(f'{v:.{digits}g}'):,g}"  # (8,980, not 8.98e+03)

            lines.append(f"- {law}: " + "; ".join(
                f"{r['engine']} {sig(r['rms']['x'] * 1e6)} / {sig(r['rms']['alpha'] * 1e6)} "
                f"({r['wall_s']:.1f} s)" for r in rows))
    comp = e.get("compensation", [])
    if comp:
        lines += ["", "Deflection compensation (`deflection_compensation`, the readings corrected "
                  "by the predicted deflection of the springs outside the encoders), z RMS off → "
                  "on:", ""]
        for off, on in zip(comp[0::2], comp[1::2]):
            lines.append(f"- {off['case']}: {off['rms']['z'] * 1e6:.2g} → "
                         f"{on['rms']['z'] * 1e6:.2g} µm (mean z {off['mean_z'] * 1e6:.2g} → "
                         f"{on['mean_z'] * 1e6:.1g} µm)")
    ch = e.get("chosen")
    if ch:
        lines += ["", "A bandwidth chosen from the modes (`choose_bandwidth`, the design chosen "
                  "on 76 N/µm legs; PM, Ms there, and the worst over every stiffer leg of the "
                  "sweep and the rigid machine):", ""]
        for d in ch["designs"]:
            lines.append(f"- {d['rate_hz'] / 1e3:g} kHz, {d['encoder_side']} encoders: ω_c = "
                         f"2π·{d['fc_hz']:.1f} Hz, ω_o = {d['ratio']:g}·ω_c; {d['pm_deg']:.0f}°, "
                         f"{d['ms']:.2f}; worst {d['stiffer_worst_pm_deg']:.0f}°, "
                         f"{d['stiffer_worst_ms']:.2f} (" + ("every one meets PM >= 40°, "
                         "Ms <= 1.6)" if d["stiffer_all_meet"] else "NOT all within the margins)"))
        lines += ["", "Chosen on 150 N/µm legs, 3 s of `disturbed` at 2 kHz (RMS over t >= 1 s):",
                  ""]
        for r in ch["runs"]:
            if r.get("half_step"):
                continue
            x = r["rms"]
            comp_ = ", compensated" if r["compensation"] else ""
            lines.append(f"- {r['encoder_side']} encoders{comp_} (ω_c = 2π·{r['fc_hz']:.1f} Hz, "
                         f"×{r['ratio']:g}): x {x['x'] * 1e6:.2g} µm, z {x['z'] * 1e6:.2g} µm, "
                         f"α {x['alpha'] * 1e6:.2g} µrad, β {x['beta'] * 1e6:.2g} µrad")
        lines += ["", "Production (10 kHz, 356 rpm, the bed fed forward, 50 kN legs) on 76 N/µm "
                  "legs with the designs chosen there, x / α RMS:", ""]
        for r in ch["production"]:
            comp_ = ", compensated" if r["compensation"] else ""
            what = (f"failed ({r['failed'][:80]})" if "failed" in r else
                    f"{r['rms']['x'] * 1e6:.3g} µm / {r['rms']['alpha'] * 1e6:.3g} µrad")
            lines.append(f"- {r['encoder_side']} encoders{comp_} (ω_c = 2π·{r['fc_hz']:.1f} Hz): "
                         f"{what}")
    sp = e.get("speed")
    if sp:
        lines += ["", f"Speed, {sp['duration_s']:g} s of `disturbed` (ADRC at 2 kHz on leg encoders, "
                  f"one process): the rigid machine {sp['rigid_s']:.2f} s on the compiled engine; "
                  f"on 150 N/µm legs " + ", ".join(
                      f"{k} {sp['elastic'][k]['wall_s']:.1f} s ({sp['elastic'][k]['ratio']:.0f}×)"
                      for k in ("pinocchio", "mujoco", "drake") if k in sp["elastic"])
                  + " (issue 44's target: 3×)."]
    return "\n".join(lines + [EL_END])


def _drives_study(results: Path) -> list[str]:
    """The `crushing_drives` study's rows (its runs.parquet), one line a run."""
    import pandas as pd

    def g4(v):  # four significant digits, written out (6,142, not 6.14e+03; 10.04, not 10)
        return f"{float(f'{v:.4g}'):,g}"

    path = results / "studies" / "crushing_drives" / "runs.parquet"
    if not path.is_file():
        return []
    f = pd.read_parquet(path)
    lines = ["", "The drives against their main parameters (`crusher-pin study crushing_drives`, "
             "3 s, RMS over t >= 1 s; the paper's point `disturbed` at 2 kHz, the production "
             "point at 10 kHz under the calibrated bed):", ""]
    for _, r in f.iterrows():
        if r["status"] != "ok":
            lines.append(f"- {r['label']}: failed ({str(r['message'])[:70]})")
            continue
        peaks = (f"pressures {r['pressure_min'] / 1e5:.3g} … {r['pressure_max'] / 1e5:.3g} bar, "
                 f"spool {r['spool_peak']:.2f}" if math.isfinite(r["pressure_max"]) else
                 f"current {r['current_peak']:.3g} A")
        power = r["mean_power"]
        power = f"{power / 1e3:.3g} kW" if abs(power) >= 1e3 else f"{power:.2g} W"
        lines.append(f"- {r['label']}: x {g4(r['rms_x'] * 1e6)} µm, α "
                     f"{g4(r['rms_alpha'] * 1e6)} µrad; peak force {r['peak_force'] / 1e3:.3g} "
                     f"kN, {peaks}; mechanical power {power}")
    return lines


def render_drives(results: Path = RESULTS) -> str:
    """Real drives (drives_loop.json): their force loops, ADRC's linearised loop on them and
    the time-domain runs."""
    d = _load(results, "drives_loop")
    lines = [DR_BEGIN, "", "Measured by `python validation/drives_loop.py`. The force loops, "
             "the rod or the nut held, a step of 10 % of the rating (63 % rise):", ""]
    for r in d["force_loops"]:
        more = (f"the piston on its oil columns {r['natural_frequency_hz']:.0f} Hz"
                if r["drive"] == "hydraulic" else
                f"a reflected rotor of {r['reflected_mass_kg']:.0f} kg a leg")
        lines.append(f"- {r['drive']}, {r['preset']} ({r['rating_n'] / 1e3:.1f} kN): "
                     f"{r['t63_s'] * 1e3:.2f} ms (≈ {r['bandwidth_hz']:.0f} Hz), overshoot "
                     f"{100 * r['overshoot']:.1f} %; {more}")
    lines += ["", "ADRC's sampled loop linearised with the drive (leg encoders, one sample of "
              "delay; paper 2 kHz, production 10 kHz): today's design, and the bandwidth "
              "chosen for it (PM >= 40°, Ms <= 1.6) with the controller's model not knowing / "
              "knowing the drive side's mass:", ""]
    for r in d["linear"]:
        t = r["today"]

        def pick(known, r=r, side="leg"):
            c = next(c for c in r["chosen"] if c["encoder_side"] == side
                     and bool(c["model_drive_mass_kg"]) == known)
            return "none meets the margins" if "none" in c else (
                f"{c['fc_hz']:.1f} Hz (×{c['ratio']:g}; {c['pm_deg']:.0f}°, {c['ms']:.2f})")
        lines.append(f"- {r['drive']}, {r['preset']}: today ρ = {t['spectral_radius']:.4f} "
                     f"({'stable' if t['stable'] else 'unstable'}); chosen {pick(False)} / "
                     f"{pick(True)}")
    lines += ["", f"The paper's machine, `disturbed` {d['duration_s']:g} s at 2 kHz on 1 µm leg "
              "encoders, a 0.5 s soft start (RMS over t >= 1 s):", ""]
    for r in d["time_domain"]:
        if r.get("half_step"):
            continue
        what = f"{r['drive']}, {r['design']} (ω_c = 2π·{r['fc_hz']:.1f} Hz)"
        if "failed" in r:
            lines.append(f"- {what}: failed ({r['failed'][:80]})")
        else:
            e = r["rms"]

            def g3(v):  # three significant digits, written out (4,840, not 4.84e+03)
                return f"{float(f'{v:.3g}'):,g}"
            lines.append(f"- {what}: x {g3(e['x'] * 1e6)} µm, z {g3(e['z'] * 1e6)} µm, "
                         f"α {g3(e['alpha'] * 1e6)} µrad; peak force "
                         f"{r['peak_force_n'] / 1e3:.2f} kN")
    for key in ("production", "production_2k"):
        rows = d.get(key, [])
        r = next((r for r in rows if not r["half_step"] and "failed" not in r), None)
        if r is None:
            continue
        e, x = r["rms"], r["extremes"]
        half = next((h for h in rows if h["half_step"] and "rms" in h), None)
        moved = "" if half is None else (f" (at half the plant's step x moves "
                                         f"{abs(half['rms']['x'] / e['x'] - 1):.0e})")
        head = (f"Production (10 kHz, 356 rpm, the calibrated bed fed forward, 50 kN legs, "
                f"{d['duration_s']:g} s): the motor's legs with ω_c = 2π·{r['fc_hz']:.1f} Hz"
                if key == "production" else
                f"Production at 2 kHz, the motor's legs with the bandwidth chosen for them "
                f"there (ω_c = 2π·{r['fc_hz']:.1f} Hz: {r['pm_deg']:.0f}°, {r['ms']:.2f})")
        lines += ["", f"{head}, the model knowing their mass: x {e['x'] * 1e6:.4g} µm, α "
                  f"{e['alpha'] * 1e6:.3g} µrad, γ {e['gamma'] * 1e6:.2g} µrad RMS over "
                  f"t >= 1 s{moved}; peak force {r['peak_force_n'] / 1e3:.1f} kN, currents "
                  f"{x['current_a'][0]:.0f} … {x['current_a'][1]:.0f} A."]
    if d.get("valves"):
        lines += ["", "The production cylinder on faster valves, the force loop at a third of "
                  "the valve's 90° point (10 kHz, leg encoders, the model knowing the piston's "
                  "mass, ω_o = 2·ω_c; PM, Ms and the loop's crossover at each ω_c):", ""]
        for r in d["valves"]:
            chosen = ("no bandwidth meets the margins" if "none" in r else
                      f"chosen ω_c = 2π·{r['fc_hz']:.1f} Hz (×{r['ratio']:g}; "
                      f"{r['pm_deg']:.0f}°, {r['ms']:.2f})")
            scan = ", ".join("unstable" if not x["stable"] else
                             f"{x['fc_hz']:g} Hz: {x['pm_deg']:.0f}°/{x['ms']:.2f} "
                             f"({x['crossover_hz']:.1f} Hz)" for x in r["scan"])
            lines.append(f"- valve {r['valve_hz']:g} Hz (force loop {r['force_loop_hz']:.0f} "
                         f"Hz): {chosen}; {scan}")
    if d.get("cost"):
        lines += ["", f"What the drive models cost ({d['duration_s']:g} s at 2 kHz, the paper's "
                  "machine, each drive's chosen design, against the elastic machine the drive "
                  "makes with ideal forces and the same controller, one after the other in "
                  "one process):", ""]
        for r in d["cost"]:
            lines.append(f"- {r['drive']}: {r['drive_s']:.1f} s against {r['elastic_s']:.1f} s, "
                         f"{r['ratio']:.2f}× (plant steps {r['drive_step_s'] * 1e6:.0f} and "
                         f"{r['elastic_step_s'] * 1e6:.0f} µs)")
    lines += _drives_study(results)
    if d.get("sizing"):
        from crusher_pin.reports.drive_sizing import lines as sizing_lines

        lines += ["", "What each drive needs and draws for perfect tracking over a gyration "
                  "(`crusher-pin sizing --drive`):", ""]
        for r in d["sizing"]:
            first, *rest = sizing_lines(r)
            lines.append(f"- {r['trajectory']} point, {first.removeprefix('drive: ')}: "
                         + "; ".join(x.strip() for x in rest))
    return "\n".join(lines + ["", DR_END])


def _script(name: str):
    """The validation script ``name`` (validation/NAME.py) as a module."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name(f"{name}.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def render_faults(results: Path = RESULTS) -> str:
    """Tramp and faults (faults.json): faults_check.py's own tables, its header left out."""
    mod = _script("faults_check")
    body = mod.markdown(_load(results, "faults")).splitlines()[2:]  # from "Written by"
    for name, rows in mod.study_summary(results).items():
        point = "production" if name == "faults" else "the paper's"
        body += ["", f"`crusher-pin study {name}` (every leg, onsets 1.2, 1.5, 1.8 s; {point} "
                 "point; with the supervisor / without it; figure `faults_study.png`):", "",
                 "| fault | detected | delay median, max | ran to its end | ended, recorded | "
                 "false alarms | without: ran to its end |", "|---|---|---|---|---|---|---|"]
        for kind, r in rows.items():
            delay = ("–" if r["delay_max_s"] is None else
                     f"{1e3 * r['delay_median_s']:.1f}, {1e3 * r['delay_max_s']:.1f} ms")
            body.append(f"| {kind} | {r['detected']}/{r['runs']} | {delay} | "
                        f"{r['ran_to_end_on']}/{r['runs']} | {r['ended_recorded_on']} | "
                        f"{r['false_alarms']} | {r['ok_off']}/{r['runs_off']} |")
    return "\n".join([FA_BEGIN, "", *body, FA_END])


def render_fmu(results: Path = RESULTS) -> str:
    """The FMUs (fmu_crosscheck.json): fmu_crosscheck.py's own summary."""
    report = _script("fmu_crosscheck").report(_load(results, "fmu_crosscheck"))
    body = report.splitlines()[2:]  # from "Written by"
    return "\n".join([FM_BEGIN, "", *body, FM_END])


BLOCKS = ((BEGIN, END, render), (MJ_BEGIN, MJ_END, render_mujoco), (AD_BEGIN, AD_END, render_adrc),
          (CR_BEGIN, CR_END, render_crushing), (CA_BEGIN, CA_END, render_calibration),
          (DK_BEGIN, DK_END, render_drake), (TI_BEGIN, TI_END, render_times),
          (LO_BEGIN, LO_END, render_load), (EN_BEGIN, EN_END, render_engines),
          (EL_BEGIN, EL_END, render_elastic), (UB_BEGIN, UB_END, render_unknown_bed),
          (FM_BEGIN, FM_END, render_fmu))
#: blocks of other pages: (file, begin, end, renderer)
DOC_BLOCKS = ((ADRC_DOC, AD_BEGIN, AD_END, render_adrc),
              (CRUSHING_DOC, CR_BEGIN, CR_END, render_crushing),
              (CALIBRATION_DOC, CA_BEGIN, CA_END, render_calibration),
              (ADRC_DOC, LO_BEGIN, LO_END, render_load),
              (CRUSHING_DOC, LO_BEGIN, LO_END, render_load),
              (ELASTIC_DOC, EL_BEGIN, EL_END, render_elastic),
              (DRIVES_DOC, DR_BEGIN, DR_END, render_drives),
              (FAULTS_DOC, FA_BEGIN, FA_END, render_faults),
              (CRUSHING_DOC, UB_BEGIN, UB_END, render_unknown_bed),
              (FMU_DOC, FM_BEGIN, FM_END, render_fmu))


def section(readme: str, begin: str = BEGIN, end: str = END) -> str:
    """The section between ``begin`` and ``end`` as it stands in the README text."""
    try:
        i, j = readme.index(begin), readme.index(end)
    except ValueError:
        raise SystemExit(f"README.md has no section between {begin!r} and {end!r}") from None
    return readme[i:j + len(end)]


def main(argv: list[str] | None = None) -> int:
    """--check (default): 0 when the README agrees with the files; --write: update it."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--results", type=Path, default=RESULTS)
    ap.add_argument("--readme", type=Path, default=README)
    args = ap.parse_args(argv)
    text = args.readme.read_text()
    if args.write:
        for begin, end, fn in BLOCKS:
            text = text.replace(section(text, begin, end), fn(args.results))
        args.readme.write_text(text)
        for path, begin, end, fn in DOC_BLOCKS:
            doc = path.read_text()
            path.write_text(doc.replace(section(doc, begin, end), fn(args.results)))
        return 0
    if any(section(text, b, e) != fn(args.results) for b, e, fn in BLOCKS) or any(
            section(p.read_text(), b, e) != fn(args.results) for p, b, e, fn in DOC_BLOCKS):
        print("README.md disagrees with the result files; run python validation/readme_numbers.py "
              "--write")
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
