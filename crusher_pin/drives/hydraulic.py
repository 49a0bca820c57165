"""A valve-controlled asymmetric cylinder in each leg, with its pressure-feedback force loop
(docs/drives.md, The hydraulic leg; Merritt, Hydraulic Control Systems, ch. 5; the cylinder's
natural frequency as the Delta Motion note states it).

Per leg, the state is (p_a, p_b, x_v, ẋ_v, ∫e): the piston- and rod-side pressures [Pa,
absolute], the servo valve's spool (normalised opening, −1 … 1) and its rate [1/s], and the
force loop's integral of its error [N·s]. With the piston at
y = u − stroke_min [m] from full retraction (u the drive's length),

    V_a = V_0 + A_a·y,   V_b = V_0 + A_b·(L − y)
    ṗ_a = β/V_a·(Q_a − A_a·ẏ − Q_L),   ṗ_b = β/V_b·(Q_b + A_b·ẏ + Q_L),   Q_L = C_L·(p_a − p_b)
    Q_a = K·x_v·√(p_s − p_a) (x_v ≥ 0) or K·x_v·√(p_a − p_t),  and Q_b the mirror on the rod side
    ẍ_v = ω_v²·(i − x_v) − 2·ζ_v·ω_v·ẋ_v,   K = Q_N / √Δp_N (per land)
    F = p_a·A_a − p_b·A_b − F_c·tanh(ẏ/v_s) − b·ẏ

(√ is the orifice law, signed, and laminar below ``laminar_pa`` so that it has a slope at no
drop; each flow also takes the spool's null leakage, laminar through each land, C_v·Δp with
C_v = Q_null/(2·(p_s − p_t)), which keeps the chambers' common pressure from drifting at
null). The pressures stay between tank and supply: a chamber at a bound does not pass it (its
anti-cavitation check valve or its relief valve), :meth:`HydraulicDrive.project` clips them.

The force loop (analog, in the valve's electronics) closes on the pressure transducers'
force F_p = p_a·A_a − p_b·A_b, with the load's velocity compensated (the opening whose force
rate cancels the oil columns' k_oil·ẏ): i = K_F·(e + ω_I·∫e) + k_oil·ẏ/k_i, e = F_c − F_p,
saturated at ±1, k_i the valve's force rate per unit opening at the measured pressures (an
integral at ``integral_hz`` would hold the force against the leakage the spool must feed; it
is off by default: beside the outer ADRC's own integral action it costs the whole loop its
margins, Ms 2.3-10 against 1.6, docs/drives.md); K_F puts the loop's crossover at
``force_loop_hz`` with the valve as a pure integrator of force (Ḟ ≈ k_i·i at the start).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigurationError
from .base import Drive, check_fields


@dataclass(frozen=True)
class HydraulicParameters:
    """One leg's cylinder, valve and loop (SI; absolute pressures). Defaults: the production
    50 kN leg; each value's source, or CHOSEN where none was found, here and in
    docs/drives.md."""

    bore_m: float = 0.063  # CHOSEN: an ISO bore/rod pair, 65 kN at supply
    rod_m: float = 0.036  # CHOSEN (the pair's)
    stroke_m: float = 0.1  # the leg's stroke (0.305-0.405 m)
    dead_volume_m3: float = 1e-4  # each side, hoses included: the estimate
    bulk_modulus_pa: float = 1.0e9  # CHOSEN: below oil's 1.5-1.9 GPa for hoses and air
    supply_pa: float = 21e6  # CHOSEN
    tank_pa: float = 1e5  # CHOSEN: atmospheric
    rated_flow_m3_s: float = 100.0 / 60000.0  # CHOSEN, at rated_drop_pa per land: the peak
    # 0.45 m/s of the production legs (crusher-pin sizing) takes 84 L/min on the piston side
    rated_drop_pa: float = 35e5  # the per-land rating of Moog's catalogues
    valve_hz: float = 120.0  # CHOSEN: the spool's 90° point (Moog D136: >= 60 Hz at 5.7 L/min)
    valve_damping: float = 0.7  # CHOSEN
    leakage_m3_s_pa: float = 2e-13  # CHOSEN: across the piston
    valve_leakage_m3_s: float = 1.0 / 60000.0  # CHOSEN: the spool's null leakage at supply
    coulomb_n: float = 650.0  # CHOSEN: seals at 1 % of the stall force (Moog sizes for 10 %)
    viscous_n_s_m: float = 2000.0  # CHOSEN
    friction_velocity_m_s: float = 1e-3  # CHOSEN: the tanh's width
    piston_mass_kg: float = 8.0  # CHOSEN: piston, rod and the oil that moves with them
    rod_stiffness_n_m: float = 5e8  # rod (A·E/L = 6e8 for 36 mm × 0.35 m) with eyes, brackets
    rod_damping_n_s_m: float = 2500.0  # CHOSEN: 2 % of critical on the piston
    force_loop_hz: float = 40.0  # a third of the valve's 90° point (Moog's rule)
    integral_hz: float = 0.0  # the force loop's integral action (0: none, the ESO's is the loop's)
    velocity_compensation: float = 1.0  # the share of the load's velocity compensated
    laminar_pa: float = 1e5  # CHOSEN: the orifice law's laminar region

    def __post_init__(self) -> None:
        check_fields(self, {"leakage_m3_s_pa": "nonnegative", "valve_leakage_m3_s": "nonnegative",
                            "coulomb_n": "nonnegative",
                            "viscous_n_s_m": "nonnegative", "rod_damping_n_s_m": "nonnegative",
                            "valve_damping": "positive",
                            "velocity_compensation": "nonnegative",
                            "integral_hz": "nonnegative"})
        if self.rod_m >= self.bore_m:
            raise ConfigurationError(f"drive parameter rod_m = {self.rod_m:g} m must be below "
                                     f"bore_m = {self.bore_m:g} m (an annulus to push on)")
        if self.supply_pa <= self.tank_pa:
            raise ConfigurationError(f"drive parameter supply_pa = {self.supply_pa:g} Pa must be "
                                     f"above tank_pa = {self.tank_pa:g} Pa")

    @property
    def areas(self) -> tuple[float, float]:
        """(A_a, A_b) [m²]: the piston's and the annulus's."""
        a = math.pi * self.bore_m**2 / 4
        return a, a - math.pi * self.rod_m**2 / 4

    @property
    def flow_gain(self) -> float:
        """K [m³/s/√Pa]: the valve's flow at full opening per √(pressure drop), per land."""
        return self.rated_flow_m3_s / math.sqrt(self.rated_drop_pa)

    def volumes(self, y) -> tuple:
        """(V_a, V_b) [m³] with the piston at y [m] from full retraction."""
        a_a, a_b = self.areas
        return self.dead_volume_m3 + a_a * y, self.dead_volume_m3 + a_b * (self.stroke_m - y)

    def oil_stiffness(self, y) -> np.ndarray:
        """The oil columns' stiffness β·(A_a²/V_a + A_b²/V_b) [N/m] at y [m]."""
        a_a, a_b = self.areas
        v_a, v_b = self.volumes(np.asarray(y, dtype=float))
        return self.bulk_modulus_pa * (a_a**2 / v_a + a_b**2 / v_b)

    def force_range(self) -> tuple[float, float]:
        """(most pull, most push) [N] at rest: one chamber at supply, the other at tank."""
        a_a, a_b = self.areas
        return (self.tank_pa * a_a - self.supply_pa * a_b,
                self.supply_pa * a_a - self.tank_pa * a_b)


def _orifice(dp, laminar):
    """The signed orifice law √Δp, laminar (∝ Δp) below ``laminar`` [Pa]."""
    return dp / np.sqrt(np.sqrt(dp * dp + laminar * laminar))


class HydraulicDrive(Drive):
    """Six valve-controlled cylinders (module docstring) of parameters ``p``, their strokes
    starting at ``stroke_min`` [m] (the leg's shortest length: the piston fully retracted)."""

    name = "hydraulic"
    #: the states (the integral's only when the force loop has one: 4 or 5 a leg)
    NAMES = ("pressure_a_pa", "pressure_b_pa", "spool", "spool_rate_per_s",
             "force_integral_n_s")

    def __init__(self, p: HydraulicParameters, stroke_min: float) -> None:
        self.p, self.stroke_min = p, float(stroke_min)
        self.n_states = 5 if p.integral_hz > 0 else 4
        self.state_names = self.NAMES[:self.n_states]
        self.a_a, self.a_b = p.areas
        self.K = p.flow_gain
        self.w_v = 2 * math.pi * p.valve_hz
        self.k_f = None  # the force loop's gain, set at start (the valve's gain there)
        #: (6,) bool: legs whose piston-side pressure sensor has failed (reads tank; the
        #: sensor_fail fault, docs/faults.md)
        self.sensor_failed = np.zeros(6, dtype=bool)

    def with_params(self, p: HydraulicParameters) -> HydraulicDrive:  # noqa: D102
        return HydraulicDrive(p, self.stroke_min)

    @property
    def stiffness(self) -> float:  # noqa: D102
        return self.p.rod_stiffness_n_m

    @property
    def damping(self) -> float:  # noqa: D102
        return self.p.rod_damping_n_s_m

    @property
    def moving_mass(self) -> float:  # noqa: D102
        return self.p.piston_mass_kg

    @property
    def rating(self) -> float:
        """[N] the most it pushes at rest."""
        return self.p.force_range()[1]

    def natural_frequency(self, y: float) -> float:
        """[Hz] the piston on its oil columns with the rod held: √(β·(A_a²/V_a + A_b²/V_b)/m)."""
        return float(np.sqrt(self.p.oil_stiffness(y) / self.p.piston_mass_kg)) / (2 * math.pi)

    def shown(self) -> dict:  # noqa: D102
        return {"state": "pressure_a_pa", "low": self.p.tank_pa, "high": self.p.supply_pa,
                "label": "piston-chamber pressure [Pa], tank … supply"}

    def fastest(self) -> float:  # noqa: D102
        k = float(self.p.oil_stiffness(np.linspace(0, self.p.stroke_m, 21)).max())
        return max(math.sqrt((k + self.p.rod_stiffness_n_m) / self.p.piston_mass_kg),
                   self.w_v * (self.p.valve_damping + math.sqrt(1 + self.p.valve_damping**2)))

    def _y(self, u):
        return np.clip(u - self.stroke_min, 0.0, self.p.stroke_m)

    def start(self, force: np.ndarray, u: np.ndarray) -> np.ndarray:  # noqa: D102
        p, force = self.p, np.asarray(force, dtype=float)
        lo, hi = p.force_range()
        for leg, f in enumerate(force):
            if not lo <= f <= hi:
                raise ConfigurationError(
                    f"the hydraulic leg {leg + 1} cannot hold {f:.6g} N at rest: it makes "
                    f"{lo:.6g} … {hi:.6g} N (bore {p.bore_m:g} m, supply {p.supply_pa:g} Pa)")
        # the null pressures: the valve's flows in the ratio of the areas, the force balanced
        r2 = (self.a_a / self.a_b) ** 2
        p_b = (self.a_a * (p.supply_pa + r2 * p.tank_pa) - force) / (r2 * self.a_a + self.a_b)
        p_a = (force + p_b * self.a_b) / self.a_a
        s = np.zeros((self.n_states, 6))
        s[0], s[1] = np.clip(p_a, p.tank_pa, p.supply_pa), np.clip(p_b, p.tank_pa, p.supply_pa)
        # the force loop's gain: Ḟ = k_i·i at these pressures and volumes
        u = np.asarray(u, dtype=float)
        k_i = self.force_rate_gain(s, self._y(u))
        self.k_f = 2 * math.pi * p.force_loop_hz / k_i
        return self._steady(s, force, u)

    def _steady(self, s, force, u):
        """The state at rest under the command ``force``: the spool open as much as the
        leakage needs (ṗ_a = ṗ_b = 0, by Newton on (p_b, x_v) per leg), F_p = force with the
        integral holding that opening, or, without it, F_p = force − x_v/K_F (the P loop's
        offset: the drive then pushes x_v/K_F less than commanded, a few ‰ of the force)."""
        zero = np.zeros(6)
        w_i = 2 * math.pi * self.p.integral_hz

        def residual(pb, xv):
            t = s.copy()
            f_p = force if w_i > 0 else force - xv / self.k_f
            t[1], t[0], t[2] = pb, (f_p + pb * self.a_b) / self.a_a, xv
            ds = self._pressure_rates(t, u, zero)
            return np.stack([ds[0], ds[1]]), t

        pb, xv = s[1].copy(), np.zeros(6)
        for _ in range(30):
            r, t = residual(pb, xv)
            if np.all(np.abs(r) < 1e-6 * self.p.supply_pa):
                break
            hp, hx = 1e-3 * self.p.supply_pa, 1e-7
            jp = (residual(pb + hp, xv)[0] - residual(pb - hp, xv)[0]) / (2 * hp)
            jx = (residual(pb, xv + hx)[0] - residual(pb, xv - hx)[0]) / (2 * hx)
            det = jp[0] * jx[1] - jx[0] * jp[1]
            pb = pb - (jx[1] * r[0] - jx[0] * r[1]) / det
            xv = xv - (-jp[1] * r[0] + jp[0] * r[1]) / det
        _, t = residual(pb, xv)
        if w_i > 0:
            t[4] = xv / (self.k_f * w_i)  # i = K_F·ω_I·∫e = x_v
        return t

    def force_rate_gain(self, s, y, sign=1.0):
        """k_i (6,) [N/s per unit opening]: dF_p/dt from the valve, β·(A_a·Q_a'/V_a +
        A_b·Q_b'/V_b), its flows at full opening with the measured pressures through the
        lands an opening of ``sign`` uses (+: supply to the piston side, the annulus to tank;
        −: the reverse)."""
        p = self.p
        v_a, v_b = p.volumes(y)
        out = np.asarray(sign) >= 0
        drop_a = np.where(out, p.supply_pa - s[0], s[0] - p.tank_pa)
        drop_b = np.where(out, s[1] - p.tank_pa, p.supply_pa - s[1])
        qa = self.K * np.sqrt(np.maximum(drop_a, p.laminar_pa))
        qb = self.K * np.sqrt(np.maximum(drop_b, p.laminar_pa))
        return p.bulk_modulus_pa * (self.a_a * qa / v_a + self.a_b * qb / v_b)

    def valve_command(self, s, command, u, ud):
        """i (6,): the force loop's output, saturated at ±1: the force error and its integral
        through K_F, and the load's velocity compensated, the opening whose force rate k_i·i
        cancels the oil columns' k_oil·u̇ (the piston's motion compressing them)."""
        y = self._y(u)
        p_a = np.where(self.sensor_failed, self.p.tank_pa, s[0])  # what its sensor reads
        e = command - (p_a * self.a_a - s[1] * self.a_b)
        ff = self.p.velocity_compensation * self.p.oil_stiffness(y) * ud / \
            self.force_rate_gain(s, y, ud)
        w_i = 2 * math.pi * self.p.integral_hz
        integral = w_i * s[4] if w_i > 0 else 0.0
        return np.clip(self.k_f * (e + integral) + ff, -1.0, 1.0)

    def _pressure_rates(self, s, u, ud):
        """(ṗ_a, ṗ_b) at the spool opening s[2] (the module docstring's flows)."""
        p = self.p
        p_a, p_b, x = s[0], s[1], s[2]
        lam = p.laminar_pa
        open_ = x >= 0
        q_a = self.K * x * np.where(open_, _orifice(p.supply_pa - p_a, lam),
                                    _orifice(p_a - p.tank_pa, lam))
        q_b = -self.K * x * np.where(open_, _orifice(p_b - p.tank_pa, lam),
                                     _orifice(p.supply_pa - p_b, lam))
        q_l = p.leakage_m3_s_pa * (p_a - p_b)
        c_v = p.valve_leakage_m3_s / (2 * (p.supply_pa - p.tank_pa))  # each land's, laminar
        q_a = q_a + c_v * ((p.supply_pa - p_a) - (p_a - p.tank_pa))
        q_b = q_b + c_v * ((p.supply_pa - p_b) - (p_b - p.tank_pa))
        v_a, v_b = p.volumes(self._y(u))
        dp_a = p.bulk_modulus_pa / v_a * (q_a - self.a_a * ud - q_l)
        dp_b = p.bulk_modulus_pa / v_b * (q_b + self.a_b * ud + q_l)
        # a chamber at a bound does not pass it (check valve at tank, relief at supply)
        dp_a = np.where((p_a <= p.tank_pa) & (dp_a < 0) | (p_a >= p.supply_pa) & (dp_a > 0),
                        0.0, dp_a)
        dp_b = np.where((p_b <= p.tank_pa) & (dp_b < 0) | (p_b >= p.supply_pa) & (dp_b > 0),
                        0.0, dp_b)
        return dp_a, dp_b

    def derivative(self, s, command, u, ud):  # noqa: D102
        p = self.p
        i = self.valve_command(s, command, u, ud)
        dp_a, dp_b = self._pressure_rates(s, u, ud)
        xdd = self.w_v**2 * (i - s[2]) - 2 * p.valve_damping * self.w_v * s[3]
        if self.n_states == 4:
            return np.stack([dp_a, dp_b, s[3], xdd])
        return np.stack([dp_a, dp_b, s[3], xdd, command - (s[0] * self.a_a - s[1] * self.a_b)])

    def force(self, s, ud):  # noqa: D102
        p = self.p
        return (s[0] * self.a_a - s[1] * self.a_b
                - p.coulomb_n * np.tanh(ud / p.friction_velocity_m_s) - p.viscous_n_s_m * ud)

    def project(self, s):  # noqa: D102
        s = s.copy()
        s[:2] = np.clip(s[:2], self.p.tank_pa, self.p.supply_pa)
        return s
