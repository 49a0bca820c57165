"""A servo motor on a ball screw in each leg (docs/drives.md, The electromechanical leg; the
screw's rigidity as catalogues state it, 1/K = 1/K_screw + 1/K_nut + 1/K_bearing).

Per leg, the state is the motor's current i [A], behind its current loop (first order,
``current_loop_hz``): i̇ = ω_i·(i_c − i). The torque K_t·i, through the lead and the screw's
efficiency, pushes the drive side of the leg, whose moving mass is the nut's and the rotor's
reflected through the lead, m = m_nut + J·(2π/lead)²; the screw, nut and bearings are the leg
spring. Friction (Coulomb + viscous) acts on the nut; above 90 % of the motor's top speed its
torque falls to none at the top speed (the drive's voltage limit):

    F = η·(2π/lead)·K_t·i·s(|ω_m|) − F_c·tanh(u̇/v_s) − b·u̇,   ω_m = (2π/lead)·u̇.

The force loop is the current loop with the torque computed from the command and the
friction model fed forward, i_c = (F_c + F_c·tanh(u̇/v_s) + b·u̇)/(η·(2π/lead)·K_t) saturated
at the peak current (the command's force is the force on the drive side: the rotor's inertia
is the plant's, for the task-space law to know or not).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .base import Drive, check_fields


@dataclass(frozen=True)
class ElectromechanicalParameters:
    """One leg's motor, screw and current loop (SI). Defaults: the paper's 10 kN leg — a
    Yaskawa SGMSH-50AA motor (5 kW; 15.8 N·m rated, 47.6 N·m peak, 0.60 N·m/A, 84 A peak,
    5000 rpm, 12.3e-4 kg·m²: Sigma II User's Manual, ch. 8) on a 40 × 10 mm ball screw; the
    rest CHOSEN in docs/drives.md."""

    lead_m: float = 0.01  # a 40 × 10 mm screw (the issue's)
    rotor_inertia_kg_m2: float = 12.3e-4  # SGMSH-50AA
    torque_constant_n_m_a: float = 0.60  # SGMSH-50AA
    peak_current_a: float = 84.0  # SGMSH-50AA
    max_speed_rad_s: float = 5000.0 * 2 * math.pi / 60  # SGMSH-50AA
    current_loop_hz: float = 1000.0  # CHOSEN: servo amplifiers' current loops, 1-2 kHz
    efficiency: float = 0.9  # CHOSEN: a ball screw's
    coulomb_n: float = 100.0  # CHOSEN
    viscous_n_s_m: float = 500.0  # CHOSEN
    friction_velocity_m_s: float = 1e-3  # CHOSEN: the tanh's width
    nut_mass_kg: float = 3.0  # CHOSEN: the nut and the moving parts with it
    screw_stiffness_n_m: float = 2.2e8  # screw, nut and bearings: the 220-280 N/µm
    screw_damping_n_s_m: float = 4000.0  # CHOSEN
    friction_compensation: float = 1.0  # the share of the friction model fed forward

    def __post_init__(self) -> None:
        check_fields(self, {"efficiency": "fraction", "coulomb_n": "nonnegative",
                            "viscous_n_s_m": "nonnegative", "screw_damping_n_s_m": "nonnegative",
                            "friction_compensation": "nonnegative"})

    @property
    def gear(self) -> float:
        """2π/lead [rad/m]: the motor's angle per metre of the nut."""
        return 2 * math.pi / self.lead_m

    @property
    def reflected_mass(self) -> float:
        """J·(2π/lead)² [kg]: the rotor's inertia as the nut feels it."""
        return self.rotor_inertia_kg_m2 * self.gear**2

    def force_range(self) -> tuple[float, float]:
        """(most pull, most push) [N] at rest: the peak torque through the screw."""
        f = self.efficiency * self.gear * self.torque_constant_n_m_a * self.peak_current_a
        return -f, f


class ElectromechanicalDrive(Drive):
    """Six ball-screw legs (module docstring) of parameters ``p``."""

    name = "electromechanical"
    n_states = 1
    state_names = ("current_a",)

    def __init__(self, p: ElectromechanicalParameters) -> None:
        self.p = p
        self.w_i = 2 * math.pi * p.current_loop_hz
        self.per_amp = p.efficiency * p.gear * p.torque_constant_n_m_a  # [N/A] at the nut

    def with_params(self, p: ElectromechanicalParameters) -> ElectromechanicalDrive:  # noqa: D102
        return ElectromechanicalDrive(p)

    @property
    def stiffness(self) -> float:  # noqa: D102
        return self.p.screw_stiffness_n_m

    @property
    def damping(self) -> float:  # noqa: D102
        return self.p.screw_damping_n_s_m

    @property
    def moving_mass(self) -> float:  # noqa: D102
        return self.p.nut_mass_kg + self.p.reflected_mass

    @property
    def rating(self) -> float:
        """[N] the peak force at the nut."""
        return self.p.force_range()[1]

    def fastest(self) -> float:
        """[rad/s] half the current loop's rate: its pole is real, and where the plant's RK4
        step resolves a mode at h·ω = 0.25 it takes this pole at h·λ = 0.5, which leaves a
        transient (hλ)⁴/120 ≈ 5e-4 of a sample's change in current (an oscillation's phase
        error at 0.25 is ~8e-6 a step, but it accumulates; a decay's does not)."""
        return 0.5 * self.w_i

    def shown(self) -> dict:  # noqa: D102
        return {"state": "current_a", "low": -self.p.peak_current_a,
                "high": self.p.peak_current_a, "label": "motor current [A], ± its peak"}

    def _friction(self, ud):
        p = self.p
        return p.coulomb_n * np.tanh(ud / p.friction_velocity_m_s) + p.viscous_n_s_m * ud

    def start(self, force, u):  # noqa: D102
        from ..errors import ConfigurationError

        force = np.asarray(force, dtype=float)
        lo, hi = self.p.force_range()
        for leg, f in enumerate(force):
            if not lo <= f <= hi:
                raise ConfigurationError(
                    f"the electromechanical leg {leg + 1} cannot hold {f:.6g} N: it makes "
                    f"{lo:.6g} … {hi:.6g} N (peak current {self.p.peak_current_a:g} A through "
                    f"a {self.p.lead_m:g} m lead)")
        return (force / self.per_amp)[None, :]

    def current_command(self, command, ud):
        """i_c (6,) [A]: the command's torque and the friction fed forward, saturated."""
        p = self.p
        want = command + p.friction_compensation * self._friction(ud)
        return np.clip(want / self.per_amp, -p.peak_current_a, p.peak_current_a)

    def _speed_factor(self, ud):
        w = np.abs(self.p.gear * ud) / self.p.max_speed_rad_s
        return np.clip((1.0 - w) / 0.1, 0.0, 1.0)

    def derivative(self, s, command, u, ud):  # noqa: D102
        return (self.w_i * (self.current_command(command, ud) - s[0]))[None, :]

    def force(self, s, ud):  # noqa: D102
        return self.per_amp * s[0] * self._speed_factor(ud) - self._friction(ud)
