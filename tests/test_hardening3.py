"""The third hardening round, a test per kind of bad input (issue 42): files that are not
text, observers that cannot be designed, plant settings that do not fit together, values
finite but absurd, messages that name the cause, and laws that fail partway through a run."""

from __future__ import annotations

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin.calibration import read_csv
from crusher_pin.calibration.campaign import HEADER, MAX_POSE_NOISE, check_noise
from crusher_pin.cli import main
from crusher_pin.control.chain.observer import ExtendedStateObserver
from crusher_pin.errors import ConfigurationError, ControllerError, ParameterError, URDFError
from crusher_pin.machine.as_built import MAX_HINGE_ERROR_FRACTION
from crusher_pin.sim.config import (
    ENCODER_RANGE,
    MAX_BED_SCALE,
    MAX_DISTURBANCE,
    MAX_MODEL_FACTOR,
    SimulationConfig,
)
from crusher_pin.study import load_spec

READERS = [
    ("parameter file", lambda p: cp.CrusherParameters.from_file(p), ParameterError),
    ("config", lambda p: SimulationConfig.from_toml(p), ConfigurationError),
    ("study spec", lambda p: load_spec(p), ConfigurationError),
    ("campaign file", lambda p: read_csv(p), ConfigurationError),
    ("URDF", lambda p: cp.load(p, with_visuals=False), URDFError),
]


@pytest.mark.parametrize("what, read, error", READERS, ids=[r[0] for r in READERS])
@pytest.mark.parametrize("content", [bytes(range(256)), b"\x89PNG\r\n\x1a\n" + bytes(50),
                                     "ok so far é".encode("latin-1")])
def test_every_file_reader_refuses_a_file_that_is_not_text(tmp_path, what, read, error,
                                                           content):
    path = tmp_path / "input"
    path.write_bytes(content)
    with pytest.raises(error, match=f"{what} {path} is not text: byte 0x.. at offset \\d+ is "
                                    f"not UTF-8"):
        read(path)


@pytest.mark.parametrize("rate", [100.0, 500.0, 2000.0])
@pytest.mark.parametrize("fraction", [0.5, 0.75, 1.0, 1.5, 2.0])
def test_a_harmonic_at_or_above_nyquist_is_refused_before_any_design(rate, fraction):
    """k·f_gyration >= rate/2 is refused, naming the rule, by the config and the observer."""
    omega = 2 * np.pi * 5.93  # the production gyration
    k = 3
    rate_for = k * omega / (2 * np.pi) / fraction  # harmonic k at `fraction` × the rate
    with pytest.raises(ConfigurationError, match="Nyquist frequency.*k·f_gyration < rate/2"):
        ExtendedStateObserver(rate_for, 4 * omega, n=1, harmonics=[k], omega=omega)
    with pytest.raises(ConfigurationError, match=f"harmonic {k} of the gyration"):
        SimulationConfig(controller="adrc", control_rate=rate_for, observer_harmonics=[k],
                         omega=omega)
    below = ExtendedStateObserver(rate, 4 * omega, n=1, harmonics=[1], omega=omega)
    assert np.isfinite(below.L).all()


def test_harmonics_just_below_nyquist_still_place_their_poles():
    omega, rate = 2 * np.pi * 5.93, 2000.0
    k = int((rate / 2) / (omega / (2 * np.pi)))  # the highest harmonic below Nyquist
    eso = ExtendedStateObserver(rate, 1000.0, n=1, harmonics=[1, k], omega=omega)
    beta = np.exp(-1000.0 / rate)
    # the characteristic polynomial is (z - beta)^7 to round-off (its roots are ill-conditioned)
    np.testing.assert_allclose(np.poly(eso.error_matrix), np.poly(np.full(7, beta)), atol=1e-8)


@pytest.mark.parametrize("settings, match", [
    ({"mantle_mas": 180.0}, "unknown plant setting 'mantle_mas' \\(did you mean 'mantle_mass'"),
    ({"hinge_eror": 5e-4, "seed": 1}, "did you mean 'hinge_error'"),
    ({"effort_limt": 5e4}, "did you mean 'effort_limit'"),
    ({"hinge_error": 5e-4}, "hinge_error = 0.0005 m draws random offsets: it needs seed"),
    ({"encoder_offset": 5e-4}, "encoder_offset = 0.0005 m draws random offsets: it needs seed"),
    ({"hinge_error": 1.0, "seed": 1}, "hinge_error = 1 m is implausible"),
    ({"encoder_offset": 0.05, "seed": 1}, "encoder_offset = 0.05 m is implausible"),
    ({"seed": 1.5}, "seed = 1.5 must be a whole number"),
    ({"mantle_mass_factor": "1.2"}, "mantle_mass_factor = '1.2' must be a number"),
    ({"leg_mass_factor": float("nan")}, "leg_mass_factor = nan .* must be finite"),
])
def test_plant_settings_are_checked_key_by_key(params, settings, match):
    with pytest.raises(ConfigurationError, match=match):
        cp.plant_parameters(params, settings)


def test_a_machine_that_cannot_be_built_names_the_settings_that_made_it(params):
    bound = MAX_HINGE_ERROR_FRACTION * min(params.base_radius, params.mantle_radius)
    with pytest.raises(ParameterError, match="the plant settings effort_limit = -5 give a "
                                             "machine that cannot be built"):
        cp.plant_parameters(params, {"effort_limit": -5.0})
    assert cp.plant_parameters(params, {"hinge_error": 0.5 * bound, "seed": 2}) != params


def test_a_study_refuses_a_misspelt_plant_setting():
    with pytest.raises(ConfigurationError, match="'plant.hinge_eror' \\(did you mean plant.hinge_error"):
        load_spec({"study": {"kind": "grid", "controllers": ["robust"],
                             "plant.hinge_eror": 5e-4},
                   "vary": {"disturbance_amplitude": [1.0]}})


@pytest.mark.parametrize("name", ["material_scale", "bed_feedforward"])
def test_a_bed_factor_beyond_the_bound_is_refused(name):
    extra = {"control_rate": 2000.0} if name == "bed_feedforward" else {}
    SimulationConfig(scenario="crushing", **{name: MAX_BED_SCALE}, **extra)
    with pytest.raises(ConfigurationError, match=f"{name} = 1e\\+09 is implausible: at most "
                                                 f"{MAX_BED_SCALE:g}"):
        SimulationConfig(scenario="crushing", **{name: 1e9}, **extra)


@pytest.mark.parametrize("name, bound", [("mantle_factor", MAX_MODEL_FACTOR),
                                         ("leg_factor", MAX_MODEL_FACTOR),
                                         ("disturbance_amplitude", MAX_DISTURBANCE)])
def test_a_model_factor_or_disturbance_beyond_the_bound_is_refused(name, bound):
    """Found at 10,000 cases: a model believing 9e150 × the mantle's mass ran into an
    overflow inside the law."""
    SimulationConfig(scenario="disturbed", **{name: bound})
    with pytest.raises(ConfigurationError, match=rf"{name} = 9.3e\+150 is implausible: at most "
                                                 f"{bound:g}"):
        SimulationConfig(scenario="disturbed", **{name: 9.3e150})


def test_an_instruments_noise_beyond_the_bound_is_refused_naming_the_flag(capsys, tmp_path):
    """Found at 10,000 cases: --pose-noise 0 1e300 overflowed the covariance."""
    check_noise(MAX_POSE_NOISE)
    with pytest.raises(ConfigurationError, match=r"pose noise \(0 m, 1e\+300 rad\) is "
                                                 r"implausible"):
        check_noise((0.0, 1e300))
    assert main(["calibrate", "--pose-noise", "0", "1e300", "--poses", "8",
                 "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err.startswith("crusher-pin: error: --pose-noise: pose noise")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("row, match", [
    ("1,2,3", "line 3 has 3 values, the header 12"),
    (",".join(["0.1"] * 13), "line 3 has 13 values"),
    (",".join(["0.1"] * 11 + ["x"]), "line 3, l6_m = 'x' is not a number"),
    (",".join(["0.1"] * 5 + ["inf"] + ["0.35"] * 6), "line 3, gamma_rad = 'inf' is not finite"),
])
def test_a_campaign_row_that_is_wrong_is_named(tmp_path, row, match):
    good = ",".join(["0.0", "0.0", "0.27393", "0.0", "0.0", "0.0"] + ["0.3547"] * 6)
    path = tmp_path / "c.csv"
    path.write_text(",".join(HEADER) + f"\n{good}\n{row}\n")
    with pytest.raises(ConfigurationError, match=match):
        read_csv(path)


def test_calibrate_names_the_flag_of_an_impossible_machine(tmp_path, capsys):
    assert main(["calibrate", "--hinge-error", "1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("crusher-pin: error: --hinge-error = 1 m is implausible")
    assert main(["calibrate", "--hinge-error", "0.02", "--poses", "8",
                 "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "the machine of --hinge-error 0.02 m" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


class _FailsLater(cp.Controller):
    """PD + gravity that returns NaN (or raises) after t = 0.03 s."""

    def __init__(self, model, mode="nan"):
        super().__init__(model)
        self.mode = mode

    def task_force(self, t, X, Xd, ref):
        M, _, G, J = self.model.terms(X, Xd)
        F = M @ (2500.0 * (ref[0] - X) + 100.0 * (ref[1] - Xd)) + G
        if t > 0.03:
            if self.mode == "raise":
                raise ZeroDivisionError("my own bug")
            F = F * np.nan
        return F, J

    def task_linearization(self, t, X, Xd, ref):
        F, J = self.task_force(t, X, Xd, ref)
        M = self.model.mass_matrix(X)
        return F, J, -2500.0 * M, -100.0 * M


@pytest.mark.parametrize("chain", [{}, {"control_rate": 2000.0},
                                   {"control_rate": 2000.0, "sensing": "encoders",
                                    "control_delay": 1}], ids=["continuous", "sampled",
                                                               "encoders"])
@pytest.mark.parametrize("mode, match", [
    ("nan", r"returned forces that are not six finite numbers at t = 0\.03\d* s: \[nan"),
    ("raise", r"raised ZeroDivisionError at t = 0\.03\d* s: my own bug")])
def test_a_law_that_fails_partway_stops_the_run_at_once_naming_it(chain, mode, match):
    model = cp.controller_model("disturbed", cp.default_parameters())
    with pytest.raises(ControllerError, match="controller tests.test_hardening3:_FailsLater "
                                              + match):
        cp.simulate(_FailsLater(model, mode), "disturbed", 0.1, **chain)


def test_a_run_refused_after_its_folder_was_made_leaves_no_folder(tmp_path, capsys):
    """The robust law leaves the stroke at the production point: the folder made for the
    results goes again."""
    out = tmp_path / "a" / "b"
    assert main(["simulate", "--trajectory", "production", "--scenario", "crushing",
                 "--duration", "0.6", "--quiet", "--out", str(out)]) == 2
    assert "left the workspace" in capsys.readouterr().err
    assert not (tmp_path / "a").exists()


def test_the_production_machine_is_one_flag_away(tmp_path, capsys):
    assert main(["simulate", "--trajectory", "production", "--scenario", "crushing",
                 "--controller", "adrc", "--control-rate", "2000", "--sensing", "encoders",
                 "--control-delay", "1", "--effort-limit", "5e4", "--actuator-limits",
                 "--duration", "0.2", "--dt", "0.001", "--quiet", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "within the 50000 N rating" in out or "ABOVE the 50000 N rating" in out
    assert main(["simulate", "--effort-limit", "-1", "--out", str(tmp_path / "x")]) == 2
    assert "--effort-limit -1.0 N must be finite and > 0" in capsys.readouterr().err


def test_a_benchmark_names_the_machine_it_ran_on():
    from crusher_pin.reports import host

    h = host.describe()
    assert h["cores"] >= 1 and h["vector"] in ("avx512", "avx2", "baseline") and h["cpu"]
    assert host.sentence(h).startswith(f"on a {h['cores']}-core {h['cpu']} (")


@pytest.mark.parametrize("call, match", [
    (lambda c: c.leg_lengths([0, 0, 1e154, 0, 0, 0]), r"X = \[.*\] is beyond any value"),
    (lambda c: c.forward_dynamics(c.params.home_pose, np.zeros(6), np.full(6, 1e300)),
     "tau = .* is beyond any value"),
    (lambda c: cp.LagrangeModel(c.params).forward_dynamics(c.params.home_pose, np.zeros(6),
                                                          np.full(6, 1e300)),
     "tau = .* is beyond any value"),
    (lambda c: cp.LagrangeModel(c.params).forward_dynamics(c.params.home_pose, [0.0], [0.0]),
     r"Xd must have shape \(6,\)"),
    (lambda c: cp.PrecessionTrajectory(d=1e154), "trajectory d = 1e.154 is beyond any motion"),
    (lambda c: cp.PrecessionTrajectory()(1e300), "within ±1e.09 s"),
    (lambda c: ExtendedStateObserver(1e-252, 1.0, n=1), r"observer rate = .* must be finite and in"),
    (lambda c: ExtendedStateObserver(1e161, 1.0, n=1), r"observer rate = .* must be finite and in"),
    (lambda c: SimulationConfig(duration=9e305), "more steps than a number holds"),
])
def test_a_finite_value_beyond_the_machine_is_refused_before_it_overflows(crusher, call, match):
    """Finite but absurd magnitudes (what overflowed to inf or NaN inside, found by the
    property test at 10,000 cases) are refused at the entry, naming the value and the bound."""
    with pytest.raises(cp.CrusherError, match=match):
        call(crusher)


def test_a_bed_without_a_gyration_is_refused_before_it_divides_by_zero():
    """Found at 10,000 cases: omega = 0 with the crushing scenario divided by zero in the
    bed's feed period."""
    assert SimulationConfig(scenario="disturbed", omega=0.0).omega == 0.0  # a mantle at rest
    with pytest.raises(ConfigurationError, match="omega = 0 rad/s with a material bed"):
        SimulationConfig(scenario="crushing", omega=0.0)


@pytest.mark.parametrize("settings, match", [
    ({"encoder_resolution": 2.2e-311}, "encoder_resolution = 2.2e-311 m is implausible"),
    ({"encoder_resolution": 0.5}, "encoder_resolution = 0.5 m is implausible"),
    ({"encoder_noise": 1.0}, "encoder_noise = 1 m is implausible"),
])
def test_an_encoder_beyond_the_bounds_is_refused(settings, match):
    """Found at 10,000 cases: a subnormal quantum (2e-311 m) overflowed the readings."""
    SimulationConfig(sensing="encoders", control_rate=1000.0, encoder_resolution=ENCODER_RANGE[0])
    with pytest.raises(ConfigurationError, match=match):
        SimulationConfig(sensing="encoders", control_rate=1000.0, **settings)


def test_calibrate_takes_the_same_encoder_bounds(tmp_path, capsys):
    assert main(["calibrate", "--encoder-resolution", "1e-300", "--poses", "8",
                 "--out", str(tmp_path / "o")]) == 2
    assert "--encoder-resolution 1e-300 m must lie in [1e-12, 0.01] m" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
