"""The drive a crusher needs (docs/drives.md, Sizing): from the perfect-tracking sizing of an
operating point (:mod:`.sizing`: each leg's force and speed over one gyration), what a real
drive of the machine's preset must deliver and draw.

- hydraulic: the piston-side pressure the peak force needs, the peak flows, the valve's rated
  flow per land that passes them at the pressure drop left (Q_N·√(Δp/Δp_N) ≥ Q), the
  machine's first natural frequency on its oil columns in series with the rods (the pistons
  held), and the supply's power, p_s times the flow drawn (A_a·l̇ extending, A_b·|l̇|
  retracting);
- electromechanical: the screw's lead, the rotor reflected through it, the motor's peak torque
  (the leg's force, the rotor's acceleration m_r·l̈ and the nut's friction through the lead and
  the screw's efficiency) and speed, the first natural frequency on the screws (the nuts held),
  and the electrical power drawn and regenerated (the motor's efficiency
  :data:`MOTOR_EFFICIENCY` each way).

Each against the preset's own limits, ``within`` saying whether it holds them.
"""

from __future__ import annotations

import math

import numpy as np

from ..drives import make_drive, preset_for
from ..machine.model import build
from ..machine.modes import natural_modes

#: CHOSEN: a servo motor's efficiency, motoring and regenerating
MOTOR_EFFICIENCY = 0.9


def _first_hz(drive, params, stiffness: float) -> float:
    """The machine's first natural frequency [Hz] on legs of ``stiffness``, drives held."""
    machine = params.replace(leg_stiffness=stiffness, leg_damping=drive.damping,
                             drive_mass=drive.moving_mass)
    return float(natural_modes(build(machine), held="drives").frequencies_hz[0])


def size_drive(name: str, sizing: dict, series: dict, params) -> dict:
    """The ``"drive"`` record of ``crusher-pin sizing --drive name`` (module docstring) for
    the machine of ``params`` from the sizing's result and its sampled ``series``."""
    drive = make_drive(name, None, params)
    p = drive.p
    t = np.asarray(series["t"])
    F, v = np.asarray(series["force"]), np.asarray(series["speed"])
    period = 2 * math.pi / sizing["operating_point"]["omega_rad_s"]
    lo, hi = p.force_range()
    out = {"name": name, "preset": preset_for(params),
           "force_range_n": [lo, hi]}
    if name == "hydraulic":
        a_a, a_b = p.areas
        p_a = (np.maximum(F, 0.0) + p.tank_pa * a_b) / a_a  # pushing: the piston side
        p_b = (np.maximum(-F, 0.0) + p.tank_pa * a_a) / a_b  # pulling: the annulus
        q_a, q_b = a_a * np.abs(v), a_b * np.abs(v)
        # the land that feeds the motion: supply to a extending, supply to b retracting
        q_in = np.where(v >= 0, q_a, q_b)
        drop = np.where(v >= 0, p.supply_pa - p_a, p.supply_pa - p_b)
        need = q_in * np.sqrt(p.rated_drop_pa / np.maximum(drop, 1.0))
        power = p.supply_pa * q_in.sum(axis=1)
        k_oil = float(p.oil_stiffness(0.5 * p.stroke_m))
        k = 1.0 / (1.0 / k_oil + 1.0 / p.rod_stiffness_n_m)
        out.update({
            "bore_m": p.bore_m, "rod_m": p.rod_m, "supply_pa": p.supply_pa,
            "peak_pressure_pa": float(max(p_a.max(), p_b.max())),
            "peak_flow_m3_s": float(max(q_a.max(), q_b.max())),
            "valve_rated_flow_needed_m3_s": float(need.max()),
            "valve_rated_flow_m3_s": p.rated_flow_m3_s, "valve_hz": p.valve_hz,
            "oil_stiffness_n_m": k_oil, "leg_stiffness_n_m": k,
            "first_frequency_hz": _first_hz(drive, params, k),
            "supply_power_mean_w": float(power.mean()),
            "supply_power_peak_w": float(power.max())})
        out["within"] = bool(drop.min() > 0 and need.max() <= p.rated_flow_m3_s
                             and np.abs(F).max() <= max(-lo, hi))
    else:
        n = len(t)
        accel = (np.roll(v, -1, axis=0) - np.roll(v, 1, axis=0)) / (2 * period / n)
        friction = p.coulomb_n * np.tanh(v / p.friction_velocity_m_s) + p.viscous_n_s_m * v
        f_nut = F + p.reflected_mass * accel + friction
        p_nut = f_nut * v
        torque = f_nut / (p.gear * np.where(p_nut >= 0, p.efficiency, 1.0 / p.efficiency))
        shaft = np.where(p_nut >= 0, p_nut / p.efficiency, p_nut * p.efficiency)
        electric = np.where(shaft >= 0, shaft / MOTOR_EFFICIENCY, shaft * MOTOR_EFFICIENCY)
        total = electric.sum(axis=1)
        speed_rpm = np.abs(v).max() * p.gear * 60 / (2 * math.pi)
        peak_torque = p.torque_constant_n_m_a * p.peak_current_a
        out.update({
            "lead_m": p.lead_m, "reflected_mass_kg": p.reflected_mass,
            "peak_torque_n_m": float(np.abs(torque).max()), "motor_peak_torque_n_m": peak_torque,
            "peak_motor_speed_rpm": float(speed_rpm),
            "motor_max_speed_rpm": p.max_speed_rad_s * 60 / (2 * math.pi),
            "peak_rotor_force_n": float(np.abs(p.reflected_mass * accel).max()),
            "screw_stiffness_n_m": p.screw_stiffness_n_m,
            "first_frequency_hz": _first_hz(drive, params, p.screw_stiffness_n_m),
            "electrical_power_mean_w": float(total.mean()),
            "electrical_power_peak_w": float(total.max()),
            "regenerated_power_mean_w": float(np.maximum(-electric, 0.0).sum(axis=1).mean())})
        out["within"] = bool(np.abs(torque).max() <= peak_torque
                             and speed_rpm <= out["motor_max_speed_rpm"])
    out["mechanical_power_mean_w"] = sizing["machine"]["mean_power_w"]
    return out


def lines(d: dict) -> list[str]:
    """The record as the command prints it."""
    head = (f"drive: {d['name']} ({d['preset']} preset, {d['force_range_n'][0] / 1e3:.1f} … "
            f"{d['force_range_n'][1] / 1e3:.1f} kN at rest) -> "
            f"{'within its limits' if d['within'] else 'BEYOND its limits'}")
    if d["name"] == "hydraulic":
        return [head,
                f"  bore {d['bore_m'] * 1e3:g} mm, rod {d['rod_m'] * 1e3:g} mm, supply "
                f"{d['supply_pa'] / 1e5:g} bar; peak pressure {d['peak_pressure_pa'] / 1e5:.0f} bar, "
                f"peak flow {d['peak_flow_m3_s'] * 6e4:.1f} L/min",
                f"  valve: {d['valve_rated_flow_needed_m3_s'] * 6e4:.1f} L/min per land needed "
                f"(preset {d['valve_rated_flow_m3_s'] * 6e4:g}, {d['valve_hz']:g} Hz)",
                f"  oil columns {d['oil_stiffness_n_m'] / 1e6:.1f} N/µm a leg at mid-stroke, with "
                f"the rod {d['leg_stiffness_n_m'] / 1e6:.1f}: first natural frequency "
                f"{d['first_frequency_hz']:.1f} Hz",
                f"  supply power {d['supply_power_mean_w'] / 1e3:.1f} kW mean, "
                f"{d['supply_power_peak_w'] / 1e3:.1f} kW peak (mechanical "
                f"{d['mechanical_power_mean_w'] / 1e3:.1f} kW mean)"]
    return [head,
            f"  lead {d['lead_m'] * 1e3:g} mm, rotor reflected {d['reflected_mass_kg']:.0f} kg "
            f"(its acceleration takes up to {d['peak_rotor_force_n'] / 1e3:.1f} kN)",
            f"  motor: peak torque {d['peak_torque_n_m']:.1f} N·m (has "
            f"{d['motor_peak_torque_n_m']:.1f}), speed {d['peak_motor_speed_rpm']:.0f} rpm (has "
            f"{d['motor_max_speed_rpm']:.0f})",
            f"  screws {d['screw_stiffness_n_m'] / 1e6:.0f} N/µm: first natural frequency "
            f"{d['first_frequency_hz']:.1f} Hz",
            f"  electrical power {d['electrical_power_mean_w'] / 1e3:.1f} kW mean, "
            f"{d['electrical_power_peak_w'] / 1e3:.1f} kW peak, "
            f"{d['regenerated_power_mean_w'] / 1e3:.1f} kW regenerated (mechanical "
            f"{d['mechanical_power_mean_w'] / 1e3:.1f} kW mean)"]
