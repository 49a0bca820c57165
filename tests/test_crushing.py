"""The crushing case: chamber geometry, the material bed, its load on the plant, energy per
cycle and actuator limits."""

from __future__ import annotations

import re

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin.cli import main
from crusher_pin.control.trajectory import PrecessionTrajectory
from crusher_pin.errors import ConfigurationError
from crusher_pin.loads import MaterialLoad
from crusher_pin.loads import material as material_module
from crusher_pin.machine.chamber import Chamber
from crusher_pin.machine.model import build
from crusher_pin.machine.parameters import CHAMBER_MARGIN, CrusherParameters
from crusher_pin.sim.config import PAPER_MATERIAL_SCALE
from crusher_pin.sim.simulation import SimulationConfig

from .scripts import validation_script


@pytest.fixture(scope="module")
def trajectory(params):
    return PrecessionTrajectory(params=params)


@pytest.fixture(scope="module")
def load(params, trajectory):
    return MaterialLoad.for_trajectory(params.chamber, params.bed, trajectory)


def test_the_gap_is_the_distance_along_the_normal_to_the_concave(params):
    ch = params.chamber
    X = params.home_pose + np.array([0.004, -0.002, 0.001, 0.01, -0.02, 0.0])
    g, z, _ = ch.gap(X)
    p, n, _ = ch.surface(X)
    q = p + g[..., None] * n
    rho = np.hypot(q[..., 0], q[..., 1])
    rc = np.interp(q[..., 2], *np.asarray(params.concave_profile).T, left=np.nan, right=np.nan)
    inside = np.isfinite(rc)
    assert inside.sum() > 100
    assert np.abs(rho[inside] - rc[inside]).max() < 1e-12
    assert np.all(g > 0)


def test_settings_close_on_one_side_and_open_on_the_other(params, trajectory):
    t = np.linspace(0, 1, 72, endpoint=False)
    css, oss = params.chamber.settings(trajectory(t)[0])
    assert np.all(css < oss) and np.all(css > 0)
    # at the bottom of the chamber the gyration swings the gap by about 2·L·sin θ
    assert 0.015 < (oss - css)[0] < 0.04


def test_a_uniform_pressure_gives_the_closed_form_axial_force(params):
    ch = Chamber(params.mantle_profile, params.concave_profile, 7, 48, band=(0.05, 0.2))
    force = -1e5 * np.sum(ch.areas[..., None] * ch.normals, axis=(0, 1))
    r = np.interp([0.05, 0.2], *np.asarray(params.mantle_profile).T)
    assert force[2] == pytest.approx(-1e5 * np.pi * (r[0] ** 2 - r[1] ** 2), rel=1e-13)
    assert np.hypot(force[0], force[1]) < 1e-9


def test_the_wrench_is_converged_in_the_grid(params, trajectory, load):
    m, c, h = params.mantle_profile, params.concave_profile, params.home_height
    band = (max(m[0][0], c[0][0] - h - CHAMBER_MARGIN),
            min(m[-1][0], params.fill_height - h + CHAMBER_MARGIN))
    fine = MaterialLoad.for_trajectory(
        Chamber(m, c, 2 * params.chamber_rings, 2 * params.chamber_sectors, band=band),
        params.bed, trajectory)
    for t in (1.1, 1.45, 1.8):
        X, Xd, _ = trajectory(t)
        a, b = load(t, X, Xd), fine(t, X, Xd)
        assert np.linalg.norm(a[:3] - b[:3]) <= 1e-3 * np.linalg.norm(b[:3])
        assert np.linalg.norm(a[3:] - b[3:]) <= 1e-3 * np.linalg.norm(b[3:])


@pytest.mark.skipif(material_module._compiled is None, reason="built without the C twin")
def test_the_compiled_bed_equals_the_numpy_one(params, trajectory, load, rng):
    ref = MaterialLoad.for_trajectory(params.chamber, params.bed, trajectory, backend="numpy")
    pressure = np.empty(params.chamber.rings * params.chamber.sectors)
    for _ in range(50):
        X = trajectory(rng.uniform(0, 1))[0] + rng.normal(0, 2e-3, 6)
        Xd = rng.normal(0, 0.05, 6)
        Q = np.empty(6)
        material_module._compiled.bed_load(load.packed, X, Xd, Q, pressure)
        f = ref.field(X, Xd)
        assert np.allclose(pressure, f["pressure"].ravel(), rtol=1e-12, atol=1e-9)
        scale = np.sum(f["pressure"] * params.chamber.areas)  # the load before cancelling
        assert np.abs(Q - ref(2.0, X, Xd)).max() <= 1e-12 * scale


@pytest.mark.skipif(material_module._compiled is None, reason="built without the C twin")
def test_the_compiled_fixed_setting_bed_equals_the_numpy_one(params, trajectory, rng):
    fixed = MaterialLoad.for_trajectory(params.chamber, params.bed, trajectory, refill=False)
    ref = MaterialLoad.for_trajectory(params.chamber, params.bed, trajectory, refill=False,
                                      backend="numpy")
    for _ in range(10):
        X = trajectory(rng.uniform(0, 1))[0] + rng.normal(0, 2e-3, 6)
        Xd = rng.normal(0, 0.05, 6)
        scale = np.sum(ref.field(X, Xd)["pressure"] * params.chamber.areas)
        assert np.abs(fixed(2.0, X, Xd) - ref(2.0, X, Xd)).max() <= 1e-12 * scale


@pytest.mark.parametrize("sink", [0.020, 0.038])
def test_the_refilling_bed_follows_a_sunk_mantle(params, trajectory, sink):
    """Choke feed refills the chamber: a bed whose compression is measured against the
    chamber's open side now does the work of a bed laid down for the lowered motion itself
    (its open-side settings computed from that motion's poses), not the falling work of a
    bed fixed to the nominal gyration. (The lowered motion and the work integral are those of
    validation/crushing_checks.py, check 7.)"""
    cc = validation_script("crushing_checks")
    lowered = cc._Lowered(trajectory, sink)
    refill = MaterialLoad.for_trajectory(params.chamber, params.bed, trajectory)
    own = MaterialLoad.for_trajectory(params.chamber, params.bed, lowered, refill=False)
    nominal = MaterialLoad.for_trajectory(params.chamber, params.bed, trajectory, refill=False)
    w_refill, w_own = cc._work(refill, lowered, 240), cc._work(own, lowered, 240)
    w_level = cc._work(refill, trajectory, 240)
    assert w_refill == pytest.approx(w_own, rel=1e-3)
    assert w_refill < w_level  # a lower mantle leaves a wider chamber: less compression
    assert cc._work(nominal, lowered, 240) < 0.7 * w_refill  # the bed that never refills


def test_the_bed_pushes_only_while_the_gap_closes(params, trajectory, load):
    X, Xd, _ = trajectory(1.3)
    f = load.field(X, Xd)
    v = params.closing_speed  # the switch's width: beyond 5 of it the bed is on or off
    closing, opening = f["rate"] < -5 * v, f["rate"] > 5 * v
    assert f["pressure"][closing].max() > 1e3
    assert f["pressure"][opening].max() < 1e-4 * f["pressure"][closing].max()
    power = f["pressure"] * params.chamber.areas * -f["rate"]  # work done on the material
    # dissipative but for the switch's smoothing, which gives back a little
    assert power[power < 0].sum() > -0.01 * power[power > 0].sum()


def test_held_where_the_bed_is_compressed_the_forces_are_inverse_dynamics_with_the_load(
        crusher, trajectory, load):
    X, zero = trajectory(0.3)[0], np.zeros(6)
    Q = load(10.0, X, zero)
    assert np.linalg.norm(Q[:3]) > 100
    tau = crusher.inverse_dynamics(X, zero, zero, disturbance=Q)
    assert np.abs(crusher.forward_dynamics(X, zero, tau, disturbance=Q)).max() < 1e-9
    assert np.abs(tau - crusher.inverse_dynamics(X, zero, zero)).max() > 50


def test_the_load_is_fed_in_over_half_a_cycle(trajectory, load):
    X, Xd, _ = trajectory(0.1)
    assert np.allclose(load(0.0, X, Xd), 0.0)
    assert load.feed(0.25) == pytest.approx(0.5)
    assert np.allclose(load(0.6, X, Xd), load(5.0, X, Xd))


@pytest.fixture(scope="module")
def crushing_runs():
    return {c: cp.simulate(c, "crushing", 3.0) for c in ("ctc", "robust")}


def test_crushing_runs_report_the_load_power_and_a_closed_energy_balance(crushing_runs):
    for c, r in crushing_runs.items():
        e = r.metrics()["energy"]
        assert r.metrics()["energy_per_cycle"] == e["energy_per_cycle"]
        assert r.external_load.shape == r.material_load.shape == r.X.shape
        assert np.allclose(r.external_load, r.material_load)  # no disturbance in `crushing`
        assert e["cycles"] == 2 and e["period"] == pytest.approx(1.0)
        assert e["material_work_per_cycle"] > 0  # the bed absorbs work
        assert abs(e["balance"]) <= 0.01 * abs(e["energy_per_cycle"]), c
        assert e["positive_work_per_cycle"] - e["regenerated_work_per_cycle"] == pytest.approx(
            e["energy_per_cycle"], rel=1e-9)
        assert max(e["peak_force_per_leg"]) < e["force_limit"] == 10000.0
        assert max(e["peak_speed_per_leg"]) < e["speed_limit"] == 0.5
        assert r.max_loop_drift <= 1e-9
    rob = crushing_runs["robust"].metrics()
    assert rob["z"]["rms"] < 1e-3  # the robust controller holds the bed's load
    assert crushing_runs["ctc"].metrics()["z"]["rms"] > 10 * rob["z"]["rms"]


def test_results_keep_the_new_series_and_read_old_files(crushing_runs, tmp_path):
    r = crushing_runs["robust"]
    r.save(tmp_path / "a")
    back = cp.SimulationResult.load(tmp_path / "a.npz")
    for k in ("leg_rates", "external_load", "material_load"):
        assert np.array_equal(getattr(back, k), getattr(r, k))
    assert "load_x" in (tmp_path / "a.csv").read_text().splitlines()[0]
    old = cp.SimulationResult(**{k: getattr(r, k) for k in (
        "t", "X", "Xd", "X_d", "Xd_d", "tau", "leg_lengths", "loop_residual", "loop_drift",
        "energy")}, meta=r.meta)
    old.save(tmp_path / "old")
    back = cp.SimulationResult.load(tmp_path / "old.npz")
    assert back.leg_rates is None and back.metrics()["energy"] is None


def test_the_crushing_scenario_and_its_settings():
    cfg = SimulationConfig(scenario="crushing")
    assert (cfg.mantle_factor, cfg.leg_factor, cfg.disturbance_amplitude,
            cfg.material_scale) == (0.8, 0.0, 0.0, PAPER_MATERIAL_SCALE)
    production = SimulationConfig(scenario="crushing", trajectory="production")
    assert production.material_scale == 1.0 and production.omega == pytest.approx(
        2 * np.pi * 356 / 60)
    assert SimulationConfig(trajectory="production", omega=3.0).omega == 3.0  # set wins
    with pytest.raises(ConfigurationError, match="unknown trajectory 'fast'"):
        SimulationConfig(trajectory="fast")
    assert SimulationConfig(scenario="disturbed").material_scale == 0.0
    with pytest.raises(ConfigurationError, match="material_scale = -1"):
        SimulationConfig(scenario="crushing", material_scale=-1)
    with pytest.raises(ConfigurationError, match="actuator_limits"):
        SimulationConfig(actuator_limits="yes")


def test_actuator_limits_saturate_the_forces(params):
    plant = build(params.replace(effort_limit=850.0))  # a rating the crushing load exceeds
    r = cp.simulate("robust", "crushing", 1.5, crusher=plant, model_params=params,
                    actuator_limits=True)
    e = r.metrics(0.5)["energy"]
    assert np.abs(r.tau).max() <= 850.0 + 1e-9
    assert 0.0 < e["saturated_fraction"] <= 1.0  # the load turns: some leg is always at it
    assert all(0.0 < f < 0.6 for f in e["saturated_fraction_per_leg"])
    free = cp.simulate("robust", "crushing", 1.5, crusher=plant, model_params=params)
    assert np.abs(free.tau).max() > 600.0 and free.metrics(0.5)["energy"][
        "saturated_fraction"] is None


def test_actuator_limits_agree_between_the_compiled_and_numpy_paths(params):
    plant = build(params.replace(effort_limit=850.0))
    a = cp.simulate("robust", "crushing", 0.3, crusher=plant, model_params=params,
                    actuator_limits=True)
    b = cp.simulate("robust", "crushing", 0.3, crusher=plant, model_params=params,
                    actuator_limits=True, backend="numpy")
    assert np.abs(a.tau - b.tau).max() < 1e-6 and np.abs(a.X - b.X).max() < 1e-10


BAD = [
    ({"concave_profile": ((0.29393, 0.30), (0.55393, 0.05))}, "the liners intersect at home"),
    ({"bed_k1": -1.0}, "k1 = -1.0 Pa must be finite and >= 0"),
    ({"fill_height": 0.7}, "fill_height = 700.0 mm is outside the chamber"),
    ({"fill_height": 0.2}, "at most at its top (553.9 mm)"),
    ({"mantle_profile": ((0.0, 0.32), (0.0, 0.1))}, "must increase strictly"),
    ({"closing_speed": 0.0}, "closing_speed = 0.0 must be finite and > 0"),
]


@pytest.mark.parametrize("change, match", BAD)
def test_impossible_chambers_are_refused(params, change, match):
    with pytest.raises(ConfigurationError, match=re.escape(match)):
        params.replace(**change)


def test_a_parameter_file_with_crossing_liners_is_refused(tmp_path):
    from crusher_pin.machine.parameters import DEFAULT_PARAMETER_FILE

    text = DEFAULT_PARAMETER_FILE.read_text().replace(
        "concave_profile_mm = [[293.93, 370.0], [553.93, 300.0]]",
        "concave_profile_mm = [[293.93, 250.0], [553.93, 200.0]]")
    path = tmp_path / "crusher.toml"
    path.write_text(text)
    with pytest.raises(ConfigurationError, match="the liners intersect at home"):
        CrusherParameters.from_file(path)


def test_the_cli_runs_crushing_and_refuses_a_negative_scale(tmp_path, capsys):
    code = main(["simulate", "--scenario", "crushing", "--duration", "2.2", "--out",
                 str(tmp_path), "--quiet"])
    out = capsys.readouterr().out
    assert code == 0 and "per gyration (1 whole cycles after 1 s)" in out and "on the material" in out
    assert "over the whole run (the start-up at t = 0 included)" in out
    code = main(["simulate", "--scenario", "crushing", "--material-scale", "-2", "--out",
                 str(tmp_path), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("crusher-pin: error: material_scale = -2.0 must be")
