"""Real drives (crusher_pin.drives, docs/drives.md): the known answers of issue 45, the force
loops, the plant that runs them, the linearised loop with them, and their bad inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin.drives import (
    ElectromechanicalParameters,
    HydraulicParameters,
    drive_machine,
    drive_parameters,
    make_drive,
)
from crusher_pin.drives.electromechanical import ElectromechanicalDrive
from crusher_pin.drives.hydraulic import HydraulicDrive
from crusher_pin.errors import ConfigurationError


def _jacobian(f, x0, h=1e-6):
    cols = []
    for k in range(len(x0)):
        d = h * max(1.0, abs(x0[k]))
        xp, xm = x0.copy(), x0.copy()
        xp[k] += d
        xm[k] -= d
        cols.append((f(xp) - f(xm)) / (2 * d))
    return np.stack(cols, axis=1)


@pytest.mark.parametrize("y", [0.05, 0.02])
def test_the_hydraulic_legs_natural_frequency_is_the_oil_columns(y):
    """The piston (its mass alone, the rod's far end free) on its two oil columns, valve shut
    and no leakage or friction, linearised from the drive's own equations: its frequency is
    √(β·(A_a²/V_a + A_b²/V_b)/m) to 1e-6."""
    p = HydraulicParameters(leakage_m3_s_pa=0.0, valve_leakage_m3_s=0.0, coulomb_n=0.0,
                            viscous_n_s_m=0.0)
    d = HydraulicDrive(p, stroke_min=0.305)
    u0 = 0.305 + y
    s0 = d.start(np.full(6, 2e4), np.full(6, u0))

    def rhs(x):  # (y, ẏ, p_a, p_b) of leg 1, the spool held shut
        s = np.tile(np.array([x[2], x[3], 0.0, 0.0])[:, None], (1, 6))
        assert d.n_states == 4  # no integral in the force loop
        u, ud = np.full(6, 0.305 + x[0]), np.full(6, x[1])
        ds = d.derivative(s, np.zeros(6), u, ud)
        return np.array([x[1], d.force(s, ud)[0] / p.piston_mass_kg, ds[0, 0], ds[1, 0]])

    A = _jacobian(rhs, np.array([y, 0.0, s0[0, 0], s0[1, 0]]))
    w = np.abs(np.linalg.eigvals(A).imag).max()
    a_a, a_b = p.areas
    v_a, v_b = p.volumes(y)
    expected = math.sqrt(p.bulk_modulus_pa * (a_a**2 / v_a + a_b**2 / v_b) / p.piston_mass_kg)
    assert w == pytest.approx(expected, rel=1e-6)
    assert d.natural_frequency(y) * 2 * math.pi == pytest.approx(expected, rel=1e-12)


def test_a_blocked_cylinder_builds_pressure_at_beta_over_v_times_q():
    """The rod held, the spool wide open: ṗ_a = β/V_a·Q with Q = K·√(p_s − p_a) through the
    land (no leakage)."""
    p = HydraulicParameters(leakage_m3_s_pa=0.0, valve_leakage_m3_s=0.0)
    d = HydraulicDrive(p, stroke_min=0.305)
    u = np.full(6, 0.355)
    s = d.start(np.full(6, 1e4), u)
    s[2] = 1.0  # spool open to supply on the piston side
    ds = d.derivative(s, np.zeros(6), u, np.zeros(6))
    v_a, _ = p.volumes(0.05)
    dp = p.supply_pa - s[0]
    q = p.flow_gain * dp / (dp * dp + p.laminar_pa**2) ** 0.25
    assert ds[0] == pytest.approx(p.bulk_modulus_pa / v_a * q, rel=1e-12)
    assert q == pytest.approx(p.flow_gain * np.sqrt(dp), rel=1e-3)  # turbulent at this drop


def test_the_reflected_mass_is_the_rotors_inertia_through_the_lead():
    p = ElectromechanicalParameters()
    d = ElectromechanicalDrive(p)
    assert p.reflected_mass == pytest.approx(p.rotor_inertia_kg_m2 * (2 * math.pi / p.lead_m) ** 2,
                                             rel=1e-15)
    assert d.moving_mass == pytest.approx(p.nut_mass_kg + p.reflected_mass, rel=1e-15)
    assert p.reflected_mass == pytest.approx(485.6, abs=0.1)  # 12.3e-4 kg·m² through 10 mm


def test_the_motors_current_loop_is_first_order_at_its_bandwidth():
    """The nut held, a force step: the force rises as 1 − exp(−2π·f_i·t)."""
    d = ElectromechanicalDrive(ElectromechanicalParameters())
    u, zero = np.full(6, 0.355), np.zeros(6)
    s = d.start(np.full(6, 1e3), u)
    target = np.full(6, 5e3)
    h, T = 1e-7, 3e-4
    for _ in range(int(round(T / h))):  # RK4 on the linear current loop
        f = lambda x: d.derivative(x, target, u, zero)  # noqa: E731
        k1 = f(s)
        k2 = f(s + 0.5 * h * k1)
        k3 = f(s + 0.5 * h * k2)
        k4 = f(s + h * k3)
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    w = 2 * math.pi * 1000.0
    assert d.force(s, zero)[0] == pytest.approx(5e3 - 4e3 * math.exp(-w * T), rel=1e-9)


def test_a_drive_refuses_a_force_it_cannot_make():
    d = make_drive("hydraulic", None, cp.default_parameters())
    lo, hi = d.p.force_range()
    with pytest.raises(ConfigurationError, match=r"hydraulic leg 3 cannot hold 20000 N"):
        d.start(np.array([0, 0, 2e4, 0, 0, 0.0]), np.full(6, 0.35))
    assert hi == pytest.approx(16e6 * math.pi * 0.032**2 / 4 - 1e5 * (
        math.pi * (0.032**2 - 0.018**2) / 4), rel=1e-12)
    e = make_drive("electromechanical", None, cp.default_parameters())
    with pytest.raises(ConfigurationError, match=r"electromechanical leg 1 cannot hold -30000 N"):
        e.start(np.array([-3e4, 0, 0, 0, 0, 0.0]), np.full(6, 0.35))


def test_presets_follow_the_machines_rating():
    paper, production = cp.default_parameters(), cp.default_parameters().replace(
        effort_limit=5e4)
    assert make_drive("hydraulic", None, paper).p.bore_m == 0.032
    assert make_drive("hydraulic", None, production).p.bore_m == 0.063
    assert make_drive("hydraulic", None, production).rating > 5e4
    assert make_drive("electromechanical", None, production).rating > 5e4
    assert make_drive("hydraulic", {"supply_pa": 2e7}, paper).p.supply_pa == 2e7


@pytest.mark.parametrize("kw, match", [
    ({"drive": "pneumatic"}, "unknown drive 'pneumatic'"),
    ({"drive": "lag"}, "drive = 'lag' needs actuator_bandwidth"),
    ({"drive": "ideal", "actuator_bandwidth": 50.0, "control_rate": 2000.0},
     "'lag' drive's; drive = 'ideal' has none"),
    ({"drive": "hydraulic", "drive_params": {"bore_m": -1.0}}, "bore_m = -1.0 must be finite"),
    ({"drive": "hydraulic", "drive_params": {"supply_pa": float("nan")}}, "supply_pa = nan"),
    ({"drive": "hydraulic", "drive_params": {"supply_pa": 5e4}}, "must be above tank_pa"),
    ({"drive": "hydraulic", "drive_params": {"rated_flow_m3_s": 0.0}}, "rated_flow_m3_s = 0.0"),
    ({"drive": "hydraulic", "drive_params": {"rod_m": 0.07}}, "rod_m = 0.07 m must be below"),
    ({"drive": "electromechanical", "drive_params": {"lead_m": 0.0}}, "lead_m = 0.0"),
    ({"drive": "electromechanical", "drive_params": {"efficiency": 1.5}}, "efficiency = 1.5"),
    ({"drive": "electromechanical", "drive_params": {"lead": 0.01}}, "unknown 'lead'"),
    ({"drive": "ideal", "drive_params": {}}, "drive = 'ideal' takes none"),
    ({"drive": "hydraulic", "engine": "mujoco"}, "runs on engine 'pinocchio'"),
])
def test_bad_drive_settings_are_refused(kw, match):
    with pytest.raises(ConfigurationError, match=match):
        cp.SimulationConfig(**kw)


def test_ideal_and_lag_are_todays_runs_bit_for_bit():
    base = dict(control_rate=2000.0, control_delay=1, sensing="encoders")
    a = cp.simulate("adrc", "disturbed", 0.2, **base)
    b = cp.simulate("adrc", "disturbed", 0.2, drive="ideal", **base)
    assert np.array_equal(a.X, b.X) and np.array_equal(a.tau, b.tau)
    c = cp.simulate("adrc", "disturbed", 0.2, actuator_bandwidth=300.0, **base)
    d = cp.simulate("adrc", "disturbed", 0.2, actuator_bandwidth=300.0, drive="lag", **base)
    assert np.array_equal(c.X, d.X) and not np.array_equal(a.X, c.X)


@pytest.mark.parametrize("name", ["hydraulic", "electromechanical"])
def test_the_plant_starts_a_real_drive_at_rest(name):
    """The drives start at their own rest under the static equilibrium's forces: the motor's
    makes them exactly, and the machine stays put; the hydraulic P force loop pushes 62 N
    (0.5 % of its rating) more, what its spool's leakage offset costs, and on held forces the
    machine (which diverges at ~1.6 Hz under gravity) drifts ~12 µm in 20 ms."""
    from crusher_pin.machine.modes import equilibrium
    from crusher_pin.sim.plants import make_plant

    params = cp.default_parameters()
    cfg = cp.SimulationConfig(drive=name, duration=0.02, dt=1e-3)
    plant = make_plant(cfg, cp.load())
    _, tau = equilibrium(plant.c, params.home_pose)
    plant.bind(lambda t, X, Xd, ref: tau, lambda t: None, None)
    plant.reset(0.0, params.home_pose, np.zeros(6))
    s0 = plant.y[2 * plant.n_y:].reshape(plant.n_s, 6)
    rates = plant.drive.derivative(s0, tau, plant.y[6:12], np.zeros(6))
    scale = np.array([1e7, 1e7, 1.0, 1.0])[:plant.n_s, None] if name == "hydraulic" else 100.0
    assert np.abs(rates / scale).max() < 1e-9  # the drives start at their own rest
    offset = plant.drive.force(s0, np.zeros(6)) - tau  # a P force loop's leakage offset:
    assert np.abs(offset).max() < (1e-2 * plant.drive.rating if name == "hydraulic" else 1e-6)
    plant.advance(0.02)
    X = plant.outputs(0.02).X
    assert np.abs(X[:3] - params.home_pose[:3]).max() < (2e-5 if name == "hydraulic" else 1e-9)
    assert plant.statistics()["drive"]["name"] == name


def test_the_drive_machine_takes_the_drives_springs_and_mass():
    p = cp.default_parameters()
    d = make_drive("electromechanical", None, p)
    c = drive_machine(d, p)
    assert c.params.leg_stiffness == (d.stiffness,) * 6
    assert c.params.drive_mass == pytest.approx(d.moving_mass)


def test_todays_adrc_is_unstable_on_real_drives_and_a_chosen_bandwidth_holds():
    """Issue 45's premise on the linearised loop (2 kHz, one sample of delay, leg encoders):
    today's ADRC does not hold on the paper's electromechanical legs (a rotor reflected through
    a 10 mm lead, 486 kg a leg, unknown to its model) nor on the hydraulic ones (a 40 Hz force
    loop); on the hydraulic legs a bandwidth chosen below the force loop meets the margins."""
    from crusher_pin.sim.sampled_loop import adrc_loop, choose_bandwidth

    p = cp.default_parameters()
    for name in ("electromechanical", "hydraulic"):
        d = make_drive(name, None, p)
        assert not adrc_loop(drive_machine(d, p), 2000.0, drive=d).stable
    d = make_drive("hydraulic", None, p)
    chosen = choose_bandwidth(drive_machine(d, p), 2000.0, drive=d, ratios=(2.0,))
    assert chosen.analysis.meets() and chosen.omega_c < 2 * np.pi * 40  # below the force loop


def test_drive_parameters_come_from_the_presets():
    assert drive_parameters("hydraulic", "production") == HydraulicParameters()
    assert drive_parameters("electromechanical", "paper") == ElectromechanicalParameters()


def test_the_motors_legs_hold_once_the_model_knows_their_mass():
    """The paper's electromechanical legs: no ADRC bandwidth meets the margins while the
    controller's model leaves out the drive side's 489 kg a leg; with it on each leg's axis
    (M̂ + Jᵀ·m·J) one does."""
    from crusher_pin.sim.sampled_loop import choose_bandwidth

    p = cp.default_parameters()
    d = make_drive("electromechanical", None, p)
    c = drive_machine(d, p)
    with pytest.raises(ConfigurationError, match="no ADRC bandwidth"):
        choose_bandwidth(c, 2000.0, drive=d, ratios=(2.0,))
    known = choose_bandwidth(c, 2000.0, drive=d, ratios=(2.0,), model_drive_mass=d.moving_mass)
    assert known.analysis.meets() and known.omega_c > 2 * np.pi * 5


def test_the_axial_mass_model_is_lagranges_on_the_legs_axes():
    """M̂ + Jᵀ·m·J, and the Coriolis term from the kinetic energy ½·m·|J·Ẋ|² by its own
    Euler-Lagrange derivatives (finite differences): to 1e-8 relative at a random state."""
    from crusher_pin.machine.axial import AxialMassModel

    p, m = cp.default_parameters(), 50.0
    axial, plain = AxialMassModel(p, m), cp.LagrangeModel(p)
    rng = np.random.default_rng(3)
    X = p.home_pose + rng.normal(0, [3e-3, 3e-3, 3e-3, 2e-2, 2e-2, 2e-2])
    Xd = rng.normal(0, 0.1, 6)

    def momentum(X):  # ∂T/∂Ẋ
        J = plain.jacobian(X)
        return J.T @ (m * (J @ Xd))

    def energy(X):
        return 0.5 * m * np.sum((plain.jacobian(X) @ Xd) ** 2)

    h = 1e-6
    expected = (momentum(X + h * Xd) - momentum(X - h * Xd)) / (2 * h) - np.array(
        [(energy(X + h * e) - energy(X - h * e)) / (2 * h) for e in np.eye(6)])
    M1, c1, G1, J1 = axial.terms(X, Xd)
    M0, c0, G0, J0 = plain.terms(X, Xd)
    assert np.allclose(M1 - M0, J0.T @ (m * J0), rtol=0, atol=1e-12)
    assert np.abs(c1 - c0 - expected).max() < 1e-8 * np.abs(expected).max()
    assert np.array_equal(G1, G0)


def test_model_drive_mass_needs_a_real_drive():
    with pytest.raises(ConfigurationError, match="model_drive_mass puts a real drive"):
        cp.SimulationConfig(model_drive_mass=True)
    with pytest.raises(ConfigurationError, match="model_drive_mass = 'yes'"):
        cp.SimulationConfig(drive="hydraulic", model_drive_mass="yes")
    model = cp.controller_model(cp.SimulationConfig(drive="electromechanical",
                                                    model_drive_mass=True),
                                cp.default_parameters())
    assert model.axial_mass == pytest.approx(np.full(6, 488.58), abs=0.01)
    assert not model.compiled_twin  # the digital chain holding it runs in Python


def test_cli_refuses_a_bad_drive_in_one_line(tmp_path, capsys):
    from crusher_pin.cli import main

    assert main(["simulate", "--drive", "pneumatic", "--out", str(tmp_path / "r")]) == 2
    assert main(["simulate", "--drive", "hydraulic", "--engine", "mujoco", "--out",
                 str(tmp_path / "r")]) == 2
    cfg = tmp_path / "c.toml"
    cfg.write_text('[simulation]\ndrive = "hydraulic"\n[drive]\nbore_mm = 63\n')
    assert main(["simulate", "--config", str(cfg), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and "unknown 'bore_mm'" in err[2] and "Traceback" not in err[2]
    assert not (tmp_path / "r").exists()


def test_sizing_says_what_each_drive_needs(tmp_path):
    """`crusher-pin sizing --drive`: its JSON gains "drive"; the production point on 50 kN
    legs: the cylinder's peak pressure is the peak force over the piston's area, the reflected
    rotor J·(2π/lead)², the first natural frequency on the oil columns below the one on the
    stiffer screws."""
    import json

    from crusher_pin.cli import main

    out = {}
    for name in ("hydraulic", "electromechanical"):
        assert main(["sizing", "--drive", name, "--rating-force", "5e4", "--out",
                     str(tmp_path / name)]) == 0
        out[name] = json.loads((tmp_path / name / "sizing.json").read_text())
    h, e = out["hydraulic"]["drive"], out["electromechanical"]["drive"]
    peak = out["hydraulic"]["machine"]["peak_force_n"]
    a_a, a_b = HydraulicParameters().areas
    assert h["peak_pressure_pa"] == pytest.approx((peak + 1e5 * a_b) / a_a, rel=1e-9)
    assert e["reflected_mass_kg"] == pytest.approx(24.6e-4 * (2 * math.pi / 0.01) ** 2)
    assert 0 < h["first_frequency_hz"] < e["first_frequency_hz"]
    assert h["within"] and e["within"]
    assert main(["sizing", "--drive", "pneumatic", "--out", str(tmp_path / "bad")]) == 2
    assert not (tmp_path / "bad").exists()


def test_a_runs_outputs_show_its_drives_states(tmp_path, capsys):
    """Issue 45, item 6: the drive's states in the result (saved, loaded, in the CSV and the
    metrics), the run summary, and the viewer's cylinder colours (the motor's current over ±
    its peak, not the forces)."""
    from crusher_pin.cli import main
    from crusher_pin.view.viewer import leg_colouring

    assert main(["simulate", "--controller", "adrc", "--scenario", "disturbed", "--duration",
                 "0.06", "--dt", "1e-3", "--control-rate", "2000", "--sensing", "encoders",
                 "--drive", "electromechanical", "--soft-start", "0.05", "--quiet", "--out",
                 str(tmp_path)]) == 0
    line = [s for s in capsys.readouterr().out.splitlines() if "drive electromechanical" in s]
    assert len(line) == 1 and "(within -84 … 84 A)" in line[0]
    (npz,) = tmp_path.glob("*.npz")
    r = cp.SimulationResult.load(npz)
    i = r.drive_states["current_a"]
    assert i.shape == (len(r.t), 6) and 0 < np.abs(i).max() < 84.0
    # the current makes the force: τ = η·(2π/lead)·k_t·i, less the friction (at rest, none)
    p = ElectromechanicalParameters()
    assert i[0] * p.efficiency * p.gear * p.torque_constant_n_m_a == pytest.approx(r.tau[0],
                                                                                   rel=1e-9)
    header = npz.with_suffix(".csv").read_text().splitlines()[0].split(",")
    assert [f"current_a{k}" for k in range(1, 7)] == [h for h in header if "current" in h]
    assert r.metrics()["drive"]["current_a"]["max_run"] == pytest.approx(i.max())
    values, lo, hi, shown = leg_colouring(r)
    assert values is i and (lo, hi) == (-84.0, 84.0) and shown["state"] == "current_a"
    r.drive_states = None  # without them, the forces colour the legs
    assert leg_colouring(r)[0] is r.tau


def test_the_controller_knows_the_drive_installed_not_the_drawings_preset():
    """A controller believing the 10 kN drawing on a 50 kN machine (a study's plant.effort_limit)
    carries the production drive's mass: the drive is the machine's, its preset the machine's
    rating (it was the drawing's: 489 kg a leg in the model against 974 on the plant)."""
    from crusher_pin.sim.setup import reference_and_controller

    nominal = cp.default_parameters()
    plant = cp.build(nominal.replace(effort_limit=5e4))
    cfg = cp.SimulationConfig(controller="adrc", control_rate=2000.0,
                              drive="electromechanical", model_drive_mass=True)
    _, law = reference_and_controller(cfg, plant, model_params=nominal)
    real = make_drive("electromechanical", None, plant.params).moving_mass
    assert law.model.axial_mass == pytest.approx(np.full(6, real)) and real > 970
