"""Check the crushing case: quadrature, a closed form, the static balance, the energy balance,
step convergence and the loops, for both controllers. Writes results/crushing_checks.{json,md}.

1. Quadrature: the bed's load at 24 states of the gyration on the parameter file's grid and on
   one twice as fine in both directions agree to 1e-3 (relative, force and moment).
2. A uniform pressure on a conical band of the mantle gives the axial force p·π·(r₂² − r₁²).
3. Static: at a pose where the bed is compressed and the mantle at rest, the forces
   ``inverse_dynamics(X, 0, 0, disturbance=load)`` hold the plant still (Ẍ ≈ 0).
4. Energy: in the 20 s crushing runs the actuators' work per cycle equals the work done on the
   material plus the change of mechanical energy to 1 %.
5. Convergence: the 20 s crushing runs at the defaults and with the tolerance ÷ 4 and the
   output interval ÷ 2 agree (errors, force range: the engine's criterion; energy per cycle
   to 1 %).
6. Loops: per-step drift <= 1e-9 m in every run.
7. The refilling bed: for perfect tracking of the gyration lowered by 20 and 38 mm, the work
   per gyration of the refilling bed equals (to 1e-3) that of a bed whose open-side settings
   are computed from the lowered motion's own poses; the bed fixed to the nominal gyration
   (before refilling was modelled) is shown beside.
8. The production point (356 rpm, the calibrated bed): the quadrature as in 1; the sizing's
   power against the calibration target (30 kW); a closed loop that tracks there (ADRC at
   10 kHz on 1 µm encoders, one sample of delay, omega_c = 2π·160 rad/s, actuators rated 50 kN
   and saturating, the production soft start; 2 s) with its energy balance (limit 1 % per
   gyration) and its convergence (tolerance ÷ 10: the engine's criterion on the RMS errors;
   the extremes — the force range, the largest errors — are listed when they move, and are
   quoted to two digits: the force minimum moves by ~1 % between any two tolerances tried,
   1e-7 … 1e-9).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import crusher_pin as cp
from crusher_pin import io
from crusher_pin.control.trajectory import PrecessionTrajectory, preset
from crusher_pin.loads import MaterialLoad
from crusher_pin.machine.chamber import Chamber
from crusher_pin.machine.model import build
from crusher_pin.machine.parameters import CHAMBER_MARGIN
from crusher_pin.reports import sizing
from crusher_pin.sim.config import DEFAULT_TOLERANCE

RESULTS = Path(__file__).with_name("results")
QUADRATURE, ENERGY, DRIFT = 1e-3, 0.01, 1e-9
SINKS = (0.020, 0.038)  # [m] check 7
CALIBRATION_POWER = 30e3  # [W] the target of the bed's calibration (crusher.toml, docs)
PRODUCTION_RATING = 50e3  # [N] the actuators of the production runs (sizing + ~15 %)
PRODUCTION_CHAIN = dict(control_rate=10000.0, sensing="encoders", encoder_resolution=1e-6,
                        control_delay=1, gains={"omega_c": 2 * np.pi * 160,
                                                "omega_o": 4 * 2 * np.pi * 160})


def quadrature(p, trajectory: str = "paper") -> dict:
    """Check 1: the default grid against one twice as fine."""
    tr = PrecessionTrajectory(*preset(trajectory), params=p)
    m, c, h = p.mantle_profile, p.concave_profile, p.home_height
    band = (max(m[0][0], c[0][0] - h - CHAMBER_MARGIN),
            min(m[-1][0], p.fill_height - h + CHAMBER_MARGIN))
    coarse = MaterialLoad.for_trajectory(p.chamber, p.bed, tr)
    fine = MaterialLoad.for_trajectory(
        Chamber(m, c, 2 * p.chamber_rings, 2 * p.chamber_sectors, band=band), p.bed, tr)
    worst = 0.0
    for t in 2 * tr.period + tr.period * np.arange(24) / 24:
        X, Xd, _ = tr(t)
        a, b = coarse(t, X, Xd), fine(t, X, Xd)
        worst = max(worst, np.linalg.norm(a[:3] - b[:3]) / np.linalg.norm(b[:3]),
                    np.linalg.norm(a[3:] - b[3:]) / np.linalg.norm(b[3:]))
    return {"grid": [p.chamber.rings, p.chamber.sectors],
            "fine_grid": [2 * p.chamber.rings, 2 * p.chamber.sectors],
            "max_relative_difference": worst, "passed": bool(worst <= QUADRATURE)}


def closed_form(p) -> dict:
    """Check 2: a uniform pressure on the band ζ ∈ [0.05, 0.20] m of the mantle."""
    z1, z2, pressure = 0.05, 0.20, 1.0e5
    ch = Chamber(p.mantle_profile, p.concave_profile, 7, 48, band=(z1, z2))
    force = -pressure * np.sum(ch.areas[..., None] * ch.normals, axis=(0, 1))
    r = np.interp([z1, z2], *np.asarray(p.mantle_profile).T)
    exact = -pressure * np.pi * (r[0] ** 2 - r[1] ** 2)
    rel = abs(force[2] - exact) / abs(exact)
    return {"pressure_pa": pressure, "band_m": [z1, z2], "axial_force_n": float(force[2]),
            "closed_form_n": float(exact), "relative_error": float(rel),
            "lateral_force_n": float(np.hypot(force[0], force[1])), "passed": bool(rel <= 1e-12)}


def static(c) -> dict:
    """Check 3: hold the mantle where the bed is compressed."""
    tr = PrecessionTrajectory(params=c.params)
    load = MaterialLoad.for_trajectory(c.params.chamber, c.params.bed, tr)
    X = tr(0.3)[0]
    zero = np.zeros(6)
    Q = load(10.0, X, zero)
    tau = c.inverse_dynamics(X, zero, zero, disturbance=Q)
    acc = c.forward_dynamics(X, zero, tau, disturbance=Q)
    bare = c.inverse_dynamics(X, zero, zero)
    return {"pose": X.tolist(), "load": Q.tolist(), "forces_n": tau.tolist(),
            "forces_without_load_n": bare.tolist(), "max_acceleration": float(np.abs(acc).max()),
            "passed": bool(np.abs(acc).max() <= 1e-9)}


def runs(c, duration: float) -> dict:
    """Checks 4-6 on 20 s crushing runs of both controllers."""
    out = {}
    for ctrl in ("ctc", "robust"):
        r = cp.simulate(ctrl, "crushing", duration, crusher=c)
        fine = cp.simulate(ctrl, "crushing", duration, crusher=c,
                           tolerance=DEFAULT_TOLERANCE / 4, dt=2.5e-3)
        e, ef = r.metrics()["energy"], fine.metrics()["energy"]
        balance = abs(e["balance"]) / abs(e["energy_per_cycle"])
        dev = r.deviations(fine)
        de = abs(e["energy_per_cycle"] - ef["energy_per_cycle"]) / abs(ef["energy_per_cycle"])
        m = r.metrics()
        out[ctrl] = {
            "rms": {d: m[d]["rms"] for d in ("x", "y", "z", "alpha", "beta", "gamma")},
            "energy_per_cycle": e["energy_per_cycle"], "fine_energy_per_cycle":
                ef["energy_per_cycle"], "material_work_per_cycle": e["material_work_per_cycle"],
            "energy_change": e["energy_change"], "balance_relative": balance,
            "energy_convergence": de, "deviations_from_fine": dev,
            "max_loop_drift": max(r.max_loop_drift, fine.max_loop_drift),
            "steps": r.meta["steps"], "fine_steps": fine.meta["steps"],
            "wall_s": r.meta["wall_time"], "passed": bool(
                balance <= ENERGY and not dev and de <= ENERGY
                and max(r.max_loop_drift, fine.max_loop_drift) <= DRIFT)}
    return out


class _Lowered:
    """The gyration of ``trajectory`` lowered by ``dz`` [m]."""

    def __init__(self, trajectory, dz: float) -> None:
        self.trajectory, self.dz, self.omega = trajectory, dz, trajectory.omega

    def __call__(self, t):
        X, Xd, Xdd = self.trajectory(t)
        X = np.array(X)
        X[..., 2] -= self.dz
        return X, Xd, Xdd


def _work(load, motion, samples: int = 720) -> float:
    """−∫ Q·Ẋ dt over one period after the feed [J] (perfect tracking of ``motion``)."""
    T = 2 * np.pi / motion.omega
    t = 2 * T + T * np.arange(samples) / samples
    X, Xd, _ = motion(t)
    return float(-T * np.mean([load(float(a), x, v) @ v for a, x, v in zip(t, X, Xd)]))


def refill(p) -> dict:
    """Check 7: the static sink."""
    tr = PrecessionTrajectory(params=p)
    scale = cp.SimulationConfig(scenario="crushing").material_scale
    bed = MaterialLoad.for_trajectory(p.chamber, p.bed, tr, scale=scale)
    fixed = MaterialLoad.for_trajectory(p.chamber, p.bed, tr, scale=scale, refill=False)
    rows = {"level": {"refilling_j": _work(bed, tr), "nominal_fixed_j": _work(fixed, tr)}}
    for dz in SINKS:
        low = _Lowered(tr, dz)
        own = MaterialLoad.for_trajectory(p.chamber, p.bed, low, scale=scale, refill=False)
        rows[f"{1e3 * dz:g} mm"] = {"refilling_j": _work(bed, low),
                                    "own_settings_j": _work(own, low),
                                    "nominal_fixed_j": _work(fixed, low)}
    worst = max(abs(r["refilling_j"] - r["own_settings_j"]) / r["own_settings_j"]
                for r in rows.values() if "own_settings_j" in r)
    return {"material_scale": scale, "work_per_gyration": rows, "max_relative_difference": worst,
            "passed": bool(worst <= QUADRATURE)}


def production(c) -> dict:
    """Check 8: the production operating point under the calibrated bed."""
    size = sizing.size(c, "production")
    size.pop("series")
    power = size["machine"]["mean_power_w"]
    plant = build(c.params.replace(effort_limit=PRODUCTION_RATING))
    settings = dict(crusher=plant, model_params=c.params, trajectory="production",
                    actuator_limits=True, dt=1e-3, **PRODUCTION_CHAIN)
    r = cp.simulate("adrc", "crushing", 2.0, **settings)
    fine = cp.simulate("adrc", "crushing", 2.0, tolerance=DEFAULT_TOLERANCE / 10, **settings)
    m, e = r.metrics(), r.metrics()["energy"]
    dev = r.deviations(fine)
    dev_rms = [d for d in dev if d.split()[1] == "rms"]  # the RMS errors: the converged claim
    continuous = {}  # the paper's controllers in continuous time on the exact state
    for ctrl in ("ctc", "robust"):
        try:
            rc = cp.simulate(ctrl, "crushing", 2.0, crusher=plant, model_params=c.params,
                             trajectory="production", actuator_limits=True)
            mc = rc.metrics()
            continuous[ctrl] = {"failed": None, "rms_z": mc["z"]["rms"],
                                "rms_alpha": mc["alpha"]["rms"]}
        except cp.CrusherError as exc:
            continuous[ctrl] = {"failed": str(exc)}
    balance = abs(e["balance"]) / abs(e["energy_per_cycle"])
    return {
        "quadrature": quadrature(c.params, "production"),
        "sizing": {"mean_power_w": power, "calibration_target_w": CALIBRATION_POWER,
                   "peak_force_n": size["machine"]["peak_force_n"],
                   "energy_per_cycle_j": size["machine"]["energy_per_cycle_j"],
                   "positive_work_per_cycle_j": size["machine"]["positive_work_per_cycle_j"]},
        "run": {"controller": "adrc", "settings": {k: v for k, v in PRODUCTION_CHAIN.items()},
                "rating_n": PRODUCTION_RATING,
                "rms": {d: m[d]["rms"] for d in ("x", "y", "z", "alpha", "beta", "gamma")},
                "force_range": m["force_range"], "energy_per_cycle": e["energy_per_cycle"],
                "positive_work_per_cycle": e["positive_work_per_cycle"],
                "material_work_per_cycle": e["material_work_per_cycle"],
                "balance_relative": balance, "deviations_from_fine": dev,
                "rms_deviations_from_fine": dev_rms,
                "saturated_fraction": e["saturated_fraction"], "wall_s": r.meta["wall_time"]},
        "continuous": continuous,
        "passed": bool(abs(power - CALIBRATION_POWER) <= 0.01 * CALIBRATION_POWER
                       and balance <= ENERGY and not dev_rms)}


def _micro(rms: dict, names) -> str:
    return ", ".join(f"{1e6 * rms[d]:.3g}" for d in names)


def main(argv: list[str] | None = None) -> int:
    """Run every check; write the report."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    c = cp.load(with_visuals=False)
    res = {"quadrature": quadrature(c.params), "closed_form": closed_form(c.params),
           "static": static(c), "runs": runs(c, args.duration), "duration": args.duration,
           "refill": refill(c.params), "production": production(c),
           "bed": {"k1_pa": c.params.bed_k1, "k2_pa": c.params.bed_k2,
                   "fill_height_m": c.params.fill_height}}
    ok = all(v["passed"] for k, v in res.items()
             if k in ("quadrature", "closed_form", "static", "refill", "production"))
    ok = ok and res["production"]["quadrature"]["passed"]
    ok = ok and all(v["passed"] for v in res["runs"].values())
    res["passed"] = ok
    q, cf, st = res["quadrature"], res["closed_form"], res["static"]
    lines = ["# Crushing case: checks", "",
             f"Written by `python validation/crushing_checks.py` ({args.duration:g} s runs).", "",
             f"1. Quadrature: grid {q['grid'][0]} × {q['grid'][1]} against {q['fine_grid'][0]} × "
             f"{q['fine_grid'][1]}, 24 states of the gyration: largest relative difference "
             f"{q['max_relative_difference']:.2e} (limit {QUADRATURE:g}).",
             f"2. Uniform {cf['pressure_pa']:g} Pa on the band ζ ∈ {cf['band_m']} m: axial force "
             f"{cf['axial_force_n']:.6f} N against p·π·(r₂² − r₁²) = {cf['closed_form_n']:.6f} N "
             f"(relative error {cf['relative_error']:.1e}); lateral {cf['lateral_force_n']:.1e} N.",
             f"3. Static: at a compressed pose at rest the forces of `inverse_dynamics` with the "
             f"bed's load ({', '.join(f'{x:.1f}' for x in st['forces_n'])} N, against "
             f"{', '.join(f'{x:.1f}' for x in st['forces_without_load_n'])} N without it) leave "
             f"an acceleration of {st['max_acceleration']:.1e}.", ""]
    lines += ["| controller | net work per cycle [J] | tol ÷ 4, dt ÷ 2 [J] | on the material [J] | "
              "ΔE per cycle [J] | balance residual | converged | loop drift [m] | steps |",
              "|---|---|---|---|---|---|---|---|---|"]
    for k, v in res["runs"].items():
        lines.append(f"| {k} | {v['energy_per_cycle']:.5g} | {v['fine_energy_per_cycle']:.5g} | "
                     f"{v['material_work_per_cycle']:.5g} | {v['energy_change']:.3g} | "
                     f"{100 * v['balance_relative']:.3f} % | "
                     f"{'yes' if not v['deviations_from_fine'] else v['deviations_from_fine']} | "
                     f"{v['max_loop_drift']:.1e} | {v['steps']} / {v['fine_steps']} |")
    rf, pr = res["refill"], res["production"]
    lines += ["", f"7. The refilling bed (bed × {rf['material_scale']:.4g}, perfect tracking), work on "
              f"the material per gyration [J]:", "",
              "| motion | refilling bed | bed laid for the motion itself | bed fixed to the "
              "nominal gyration |", "|---|---|---|---|"]
    for k, v in rf["work_per_gyration"].items():
        own = f"{v['own_settings_j']:.4g}" if "own_settings_j" in v else "–"
        lines.append(f"| {k} | {v['refilling_j']:.4g} | {own} | {v['nominal_fixed_j']:.4g} |")
    q8, sz, run = pr["quadrature"], pr["sizing"], pr["run"]
    lines += ["", f"   Largest relative difference refilling / own settings: "
              f"{rf['max_relative_difference']:.1e} (limit {QUADRATURE:g}).", "",
              f"8. Production point (356 rpm, calibrated bed): quadrature "
              f"{q8['max_relative_difference']:.2e} (limit {QUADRATURE:g}); perfect tracking "
              f"draws {sz['mean_power_w'] / 1e3:.2f} kW (target {sz['calibration_target_w'] / 1e3:g}"
              f" kW), peak leg force {sz['peak_force_n'] / 1e3:.1f} kN, "
              f"{sz['energy_per_cycle_j']:.0f} J net / {sz['positive_work_per_cycle_j']:.0f} J "
              f"positive per gyration. ADRC at 10 kHz (ω_c = 2π·160 rad/s, rated "
              f"{run['rating_n'] / 1e3:g} kN): RMS x, y, z "
              f"{_micro(run['rms'], ('x', 'y', 'z'))} µm, α, β, γ "
              f"{_micro(run['rms'], ('alpha', 'beta', 'gamma'))} µrad;"
              f" forces {run['force_range'][0] / 1e3:.0f} … {run['force_range'][1] / 1e3:.0f} kN; "
              f"{run['energy_per_cycle']:.0f} J net, {run['positive_work_per_cycle']:.0f} J "
              f"positive per gyration; energy balance {100 * run['balance_relative']:.2f} % "
              f"(limit {100 * ENERGY:g} %); tolerance ÷ 10: "
              + ("the RMS errors within the criterion" if not run["rms_deviations_from_fine"]
                 else f"RMS errors outside the criterion: {run['rms_deviations_from_fine']}")
              + (f"; extremes that move: {run['deviations_from_fine']}"
                 if run["deviations_from_fine"] else "") + ". In continuous time "
              "on the exact state: " + "; ".join(
                  f"{k} {v['failed'] or 'tracks'}" for k, v in pr["continuous"].items()) + ".",
              "", f"{'PASSED' if ok else 'FAILED'}.", ""]
    args.out.mkdir(parents=True, exist_ok=True)
    io.write_text(args.out / "crushing_checks.md", "\n".join(lines))
    io.write_json(args.out / "crushing_checks.json", res)
    print("\n".join(lines))
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
