"""Actuator sizing: what each leg must deliver for perfect tracking of an operating point under
the material bed (docs/crushing.md, "Actuator sizing").

No controller is involved: along one gyration of the chosen motion the legs' forces are the
closed-chain inverse dynamics (Pinocchio) of the desired motion with the bed's wrench acting,
τ(t) = ID(X_d, Ẋ_d, Ẍ_d; Q_bed(X_d, Ẋ_d)), the leg speeds l̇ = J(X_d)·Ẋ_d, and each leg's
power τ_i·l̇_i. Reported per leg: peak and RMS force [N], peak speed [m/s], peak and mean power
[W], the positive work per gyration [J] (what a drive that cannot recover regenerated energy
must supply) and the net energy per gyration [J], against the actuators' ratings (the URDF's
effort and velocity limits, i.e. the parameter file's ``[actuator]``).
"""

from __future__ import annotations

import math

import numpy as np

from ..control.trajectory import PrecessionTrajectory, preset
from ..errors import ConfigurationError
from ..loads import MaterialLoad
from ..sim.config import MAX_BED_SCALE, SimulationConfig

SAMPLES_PER_CYCLE = 720  # instants of one gyration (the periodic trapezoid rule)
FEED_CYCLES = 2  # gyrations before the sized one: the feed ramp is over
def default_material_scale(trajectory: str) -> float:
    """× the parameter file's (calibrated) bed an operating point is run with by default: the
    ``crushing`` scenario's (1 at "production", the weak bed at "paper")."""
    return SimulationConfig(scenario="crushing", trajectory=trajectory).material_scale


def size(crusher, trajectory: str = "production", material_scale: float | None = None,
         samples: int = SAMPLES_PER_CYCLE) -> dict:
    """The sizing of ``crusher``'s legs (see the module docstring) as a JSON-ready dict with
    ``operating_point``, ``legs`` (six records), ``machine`` (totals and the energy balance),
    ``rating_force_n``, ``rating_speed_m_s`` and the sampled ``series`` (``t`` [s], ``force``
    [N], ``speed`` [m/s], ``power`` [W], each (samples, 6))."""
    d, theta, omega = preset(trajectory)
    scale = default_material_scale(trajectory) if material_scale is None else material_scale
    if isinstance(scale, bool) or not isinstance(scale, (int, float, np.floating)) or not (
            math.isfinite(scale) and scale >= 0):
        raise ConfigurationError(f"material_scale = {scale!r} must be finite and >= 0")
    if scale > MAX_BED_SCALE:
        raise ConfigurationError(f"material_scale = {scale:g} is implausible: at most "
                                 f"{MAX_BED_SCALE:g} × the calibrated bed (a feed surge is ~3×)")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 24:
        raise ConfigurationError(f"samples = {samples!r} must be an integer >= 24")
    p = crusher.params
    traj = PrecessionTrajectory(d, theta, omega, params=p)
    bed = MaterialLoad.for_trajectory(p.chamber, p.bed, traj, scale=float(scale))
    T = traj.period
    t = FEED_CYCLES * T + T * np.arange(samples) / samples
    X, Xd, Xdd = traj(t)
    force = np.empty((samples, 6))
    speed = np.empty((samples, 6))
    bed_power = np.empty(samples)
    for k in range(samples):
        Q = bed(float(t[k]), X[k], Xd[k])
        force[k] = crusher.inverse_dynamics(X[k], Xd[k], Xdd[k], disturbance=Q)
        speed[k] = crusher.jacobian(X[k]) @ Xd[k]
        bed_power[k] = -Q @ Xd[k]
    power = force * speed
    legs = [{
        "leg": i + 1,
        "peak_force_n": float(np.max(np.abs(force[:, i]))),
        "rms_force_n": float(np.sqrt(np.mean(force[:, i] ** 2))),
        "peak_speed_m_s": float(np.max(np.abs(speed[:, i]))),
        "peak_power_w": float(np.max(power[:, i])),
        "mean_power_w": float(np.mean(power[:, i])),
        "positive_work_per_cycle_j": float(T * np.mean(np.maximum(power[:, i], 0.0))),
        "energy_per_cycle_j": float(T * np.mean(power[:, i])),
    } for i in range(6)]
    net = sum(leg["energy_per_cycle_j"] for leg in legs)
    material = float(T * np.mean(bed_power))
    css = p.chamber.closed_side(X)  # perfect tracking: the reference motion's own setting
    machine = {
        "peak_force_n": max(leg["peak_force_n"] for leg in legs),
        "rms_force_n": max(leg["rms_force_n"] for leg in legs),
        "peak_speed_m_s": max(leg["peak_speed_m_s"] for leg in legs),
        "peak_power_w": float(np.max(power.sum(axis=1))),
        "mean_power_w": float(np.mean(power.sum(axis=1))),
        "positive_work_per_cycle_j": sum(leg["positive_work_per_cycle_j"] for leg in legs),
        "energy_per_cycle_j": net,
        "material_work_per_cycle_j": material,
        # over a period of a periodic motion the plant's energy returns: W = W_bed
        "balance": (net - material) / max(abs(material), 1e-12) if material else net,
        # the closed-side setting the motion holds (smallest discharge gap over the gyration)
        # and how much it varies along it; a controller's deviation from it is its runs' css
        "closed_side_setting_m": float(css.min()),
        "closed_side_variation_m": float(css.max() - css.min()),
    }
    return {
        "operating_point": {
            "trajectory": trajectory, "d_m": d, "theta_rad": theta, "omega_rad_s": omega,
            "frequency_hz": omega / (2 * math.pi), "eccentric_speed_rpm": 60 * omega / (2 * math.pi),
            "material_scale": float(scale), "bed_k1_pa": p.bed.k1 * scale,
            "bed_k2_pa": p.bed.k2 * scale, "samples_per_cycle": samples,
            "tracking": "perfect (inverse dynamics of the desired motion, no controller)",
        },
        "legs": legs,
        "machine": machine,
        "rating_force_n": p.effort_limit,
        "rating_speed_m_s": p.velocity_limit,
        "within_rating": bool(machine["peak_force_n"] <= p.effort_limit
                              and machine["peak_speed_m_s"] <= p.velocity_limit),
        "series": {"t": (t - t[0]).tolist(), "force": force.tolist(), "speed": speed.tolist(),
                   "power": power.tolist()},
    }


def plot(sizing: dict, path) -> None:
    """The force and power of every leg over the gyration, with the force rating, as a PNG at
    ``path`` (written as it is: the caller makes it atomic)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = sizing["series"]
    op = sizing["operating_point"]
    T = 1.0 / op["frequency_hz"]
    phase = 360.0 * np.asarray(s["t"]) / T
    force, power = np.asarray(s["force"]), np.asarray(s["power"])
    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for i in range(6):
        a.plot(phase, 1e-3 * force[:, i], lw=1.2, label=f"leg {i + 1}")
        b.plot(phase, 1e-3 * power[:, i], lw=1.2)
    rating = 1e-3 * sizing["rating_force_n"]
    for sign in (1, -1):
        a.axhline(sign * rating, color="k", ls="--", lw=0.8)
    a.text(2, rating, " rating", va="bottom", fontsize=8)
    b.plot(phase, 1e-3 * power.sum(axis=1), color="k", lw=1.6, label="all legs")
    a.set_ylabel("leg force [kN]")
    b.set_ylabel("leg power [kW]")
    b.set_xlabel("gyration phase [deg]")
    a.legend(ncol=6, fontsize=7, loc="upper center")
    b.legend(fontsize=8)
    for ax in (a, b):
        ax.grid(alpha=0.3)
    a.set_title(f"{op['trajectory']}: {op['eccentric_speed_rpm']:.0f} rpm, bed × "
                f"{op['material_scale']:g}, perfect tracking; peak "
                f"{1e-3 * sizing['machine']['peak_force_n']:.3g} kN, mean "
                f"{1e-3 * sizing['machine']['mean_power_w']:.3g} kW", fontsize=9)
    b.set_xlim(0, 360)
    fig.tight_layout()
    fig.savefig(path, format="png", dpi=120)
    plt.close(fig)


def table(sizing: dict) -> str:
    """The per-leg table as text (what ``crusher-pin sizing`` prints)."""
    op = sizing["operating_point"]
    rows = [f"{op['trajectory']}: {op['eccentric_speed_rpm']:.0f} rpm ({op['frequency_hz']:.3g} Hz),"
            f" bed × {op['material_scale']:g} (k1 {1e-3 * op['bed_k1_pa']:.4g} kPa), perfect "
            f"tracking, one gyration",
            "  leg  peak F [N]  RMS F [N]  peak v [m/s]  peak P [W]  mean P [W]  W+ [J/cyc]"
            "  W [J/cyc]"]
    for leg in sizing["legs"] + [dict(sizing["machine"], leg="all")]:
        rows.append(f"  {leg['leg']!s:>3}  {leg['peak_force_n']:10.0f}  "
                    f"{leg.get('rms_force_n', float('nan')):9.0f}  {leg['peak_speed_m_s']:12.3f}"
                    f"  {leg['peak_power_w']:10.0f}  {leg['mean_power_w']:10.0f}  "
                    f"{leg['positive_work_per_cycle_j']:10.1f}  {leg['energy_per_cycle_j']:9.1f}")
    m = sizing["machine"]
    rows.append(f"  rating: {sizing['rating_force_n']:.0f} N, {sizing['rating_speed_m_s']:.3g} "
                f"m/s -> {'within' if sizing['within_rating'] else 'BEYOND'} the rating; work on "
                f"the material {m['material_work_per_cycle_j']:.4g} J per gyration (balance "
                f"{100 * m['balance']:.2g} %)")
    var = m["closed_side_variation_m"]
    rows.append(f"  closed-side setting {1e3 * m['closed_side_setting_m']:.2f} mm (the smallest "
                f"discharge gap; along the gyration "
                + (f"it varies by {1e3 * var:.2g} mm)" if var > 1e-9 else "constant to 1 nm)"))
    return "\n".join(rows)
