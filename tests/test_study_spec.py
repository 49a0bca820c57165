"""Study specs: expansion into runs, reproducibility, plant perturbations and bad input (no Dask)."""

from __future__ import annotations

import numpy as np
import pytest

from crusher_pin import study
from crusher_pin.cli import main
from crusher_pin.errors import ConfigurationError, StudyError
from crusher_pin.machine.as_built import plant_parameters
from crusher_pin.machine.model import build
from crusher_pin.study import SHIPPED, StudySpec, load_spec


def grid(**vary):
    return {"study": {"kind": "grid", "controllers": ["ctc", "robust"], "duration": 2.0,
                      "t_from": 0.1}, "vary": vary}


def monte_carlo(seed=1, samples=5, **fixed):
    return {"study": {"kind": "monte_carlo", "samples": samples, "seed": seed, "duration": 2.0,
                      "t_from": 0.1, **fixed},
            "vary": {"plant.mantle_mass_factor": {"uniform": [0.8, 1.2]},
                     "disturbance_amplitude": {"normal": [1.0, 0.1]}}}


def test_a_grid_is_every_combination_with_every_controller():
    spec = StudySpec.from_dict(grid(disturbance_amplitude=[0.5, 1, 2], omega=[3.0, 6.0]))
    runs = spec.runs()
    assert len(runs) == 3 * 2 * 2
    assert len({r.run_id for r in runs}) == len(runs)
    assert {(r.values["disturbance_amplitude"], r.values["omega"], r.controller)
            for r in runs} == {(a, w, c) for a in (0.5, 1, 2) for w in (3.0, 6.0)
                               for c in ("ctc", "robust")}


def test_a_repeated_grid_value_is_one_run():
    spec = StudySpec.from_dict(grid(disturbance_amplitude=[1.0, 1.0, 2.0]))
    assert len(spec.runs()) == 4


def test_run_ids_depend_on_every_setting_and_nothing_else():
    a = StudySpec.from_dict(grid(disturbance_amplitude=[1.0])).runs()
    b = StudySpec.from_dict(grid(disturbance_amplitude=[1.0])).runs()
    assert [r.run_id for r in a] == [r.run_id for r in b]
    c = StudySpec.from_dict(grid(disturbance_amplitude=[1.0 + 1e-12])).runs()
    assert not {r.run_id for r in a} & {r.run_id for r in c}


def test_monte_carlo_is_reproducible_from_its_seed():
    one, two = StudySpec.from_dict(monte_carlo(1)), StudySpec.from_dict(monte_carlo(1))
    assert one.points() == two.points()
    assert [r.run_id for r in one.runs()] == [r.run_id for r in two.runs()]
    other = StudySpec.from_dict(monte_carlo(2))
    assert other.points() != one.points()
    x = np.array([p["plant.mantle_mass_factor"] for p in
                  StudySpec.from_dict(monte_carlo(3, samples=400)).points()])
    assert 0.8 <= x.min() and x.max() <= 1.2 and abs(x.mean() - 1.0) < 0.02


def test_sobol_points_follow_salib_and_need_a_power_of_two():
    raw = {"study": {"kind": "sobol", "samples": 8, "duration": 2.0, "t_from": 0.1},
           "vary": {"plant.leg_mass_factor": {"uniform": [0.5, 1.5]},
                    "disturbance_amplitude": {"uniform": [0.5, 2.0]}}}
    spec = StudySpec.from_dict(raw)
    assert len(spec.points()) == 8 * (2 + 2)
    raw["study"]["samples"] = 10
    with pytest.raises(ConfigurationError, match="power of two"):
        StudySpec.from_dict(raw)


def test_plant_parameters_apply_factors_offsets_and_hinge_errors(params):
    p = plant_parameters(params, {"mantle_mass_factor": 1.2, "mantle_inertia_factor": 0.9,
                                  "mantle_com_offset": 0.01, "leg_mass_factor": 0.5})
    assert p.mantle_mass == pytest.approx(1.2 * params.mantle_mass, rel=1e-15)
    assert p.mantle_inertia == pytest.approx(tuple(0.9 * i for i in params.mantle_inertia))
    assert p.mantle_com_height == pytest.approx(params.mantle_com_height + 0.01)
    assert (p.cylinder_mass, p.rod_mass) == pytest.approx((0.5 * params.cylinder_mass,
                                                           0.5 * params.rod_mass))
    h = plant_parameters(params, {"hinge_error": 5e-4, "seed": 7})
    off = np.vstack([h.base_points - params.base_points, h.mantle_points - params.mantle_points])
    assert 2e-4 < off.std() < 8e-4
    c = build(h)  # the perturbed machine is a closed chain of its own
    assert c.loop_drift(c.configuration(h.home_pose)) < 1e-12


def test_hinge_errors_are_one_machine_per_sample_or_one_pattern_per_grid():
    mc = StudySpec.from_dict(monte_carlo(1, samples=3, **{"plant.hinge_error": 5e-4}))
    assert len({r.plant["seed"] for r in mc.runs()}) == 3  # a new machine per sample ...
    by_sample = {}
    for r in mc.runs():
        by_sample.setdefault(r.values["plant.mantle_mass_factor"], set()).add(r.plant["seed"])
    assert all(len(s) == 1 for s in by_sample.values())  # ... the same for both controllers
    g = StudySpec.from_dict(grid(**{"plant.hinge_error": [2e-4, 4e-4]}))
    assert len({r.plant["seed"] for r in g.runs()}) == 1  # one pattern, scaled


def test_the_default_grid_value_leaves_a_setting_unset():
    spec = StudySpec.from_dict({"study": {"kind": "grid", "duration": 2.0, "dt": 0.001,
                                          "t_from": 0.1},
                                "vary": {"control_rate": [1000.0, "default"]}})
    rates = [r.settings.get("control_rate", "unset") for r in spec.runs()]
    assert rates == [1000.0, "unset"]
    assert spec.runs()[1].values["control_rate"] is None


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_every_shipped_study_is_a_valid_spec(name):
    spec = load_spec(name)
    assert spec.runs() and spec.name == name


def test_the_shipped_reproduction_holds_every_run_of_the_paper_report():
    spec = load_spec("reproduce")
    labels = {r.label for r in spec.runs()}
    need = {f"{c}_{s}" for s in ("nominal", "uncertain", "disturbed") for c in ("ctc", "robust")}
    need |= {f"robust_{k}_x{f:g}" for k in ("amplitude", "frequency") for f in (0.5, 2, 4)}
    assert labels == need and spec.keep_series and spec.report == "paper"
    assert {r.settings["duration"] for r in spec.with_settings(duration=2.0).runs()} == {2.0}
    with pytest.raises(ConfigurationError, match="leaves nothing of a 0.5 s run"):
        spec.with_settings(duration=0.5)


# -- bad input ---------------------------------------------------------------------------------
BAD = [
    ({"study": {"kind": "grid"}, "vary": {"mantel_factor": [1.0]}},
     "unknown name in [vary]: 'mantel_factor' (did you mean mantle_factor", None),
    ({"study": {"kind": "grid"}, "vary": {"mantle_factor": []}}, "empty grid", None),
    ({"study": {"kind": "grid"}, "vary": {}}, "needs names to vary", None),
    ({"study": {"kind": "monte_carlo", "samples": 4}, "vary": {"mantle_factor": {"beta": [1, 2]}}},
     "unknown distribution 'beta' (choose from uniform, normal)", None),
    ({"study": {"kind": "monte_carlo", "samples": 4},
      "vary": {"mantle_factor": {"uniform": [1.2, 0.8]}}}, "must have a < b", None),
    ({"study": {"kind": "monte_carlo", "samples": 4},
      "vary": {"mantle_factor": {"normal": [1.0, -0.1]}}}, "standard deviation -0.1", None),
    ({"study": {"kind": "monte_carlo", "samples": 4},
      "vary": {"mantle_factor": {"uniform": [0.8, "x"]}}}, "two finite numbers", None),
    ({"study": {"kind": "monte_carlo", "samples": 0},
      "vary": {"mantle_factor": {"uniform": [0.8, 1.2]}}}, "samples = 0 must be > 0", None),
    ({"study": {"kind": "sobol", "samples": -5},
      "vary": {"mantle_factor": {"uniform": [0.8, 1.2]}}}, "samples = -5 must be > 0", None),
    ({"study": {"kind": "cube"}}, "kind = 'cube' must be one of", None),
    ({"study": {"kind": "grid", "controlers": ["ctc"]}, "vary": {"d": [0.4]}},
     "unknown setting(s) in [study]: 'controlers' (did you mean controllers", None),
    ({"study": {"kind": "monte_carlo", "sample": 10},  # a typo is named, not read as 0
      "vary": {"plant.mantle_mass_factor": {"uniform": [0.9, 1.1]}}},
     "unknown setting(s) in [study]: 'sample' (did you mean samples", None),
    ({"study": {"kind": "grid", "controllers": ["pid"]}, "vary": {"d": [0.4]}},
     "controllers = ['pid']", None),
    ({"study": {"kind": "grid"}, "vary": {"duration": [-1.0]}}, "duration", None),
    ({"study": {"kind": "grid"}, "vary": {"plant.mantle_mass_factor": [-1.0]}},
     "mantle_mass", None),
    ({"study": {"kind": "grid"}, "vary": {"d": ["far"]}}, "grid values must be numbers", None),
    ({"study": {"kind": "grid"}, "vary": {"d": [0.4]}, "extra": {}}, "unknown table(s) extra",
     None),
    ({"study": {"kind": "grid"}, "vary": ["d"]}, "[vary] must be a table of names", None),
]


@pytest.mark.parametrize("spec", [42, None, 3.5, ["study"]])
def test_a_spec_that_is_neither_a_path_nor_a_dict_is_refused(spec, tmp_path):
    from crusher_pin import study

    with pytest.raises(ConfigurationError, match="give a .toml file, a shipped study"):
        study.run(spec, tmp_path / "never")
    assert not (tmp_path / "never").exists()


@pytest.mark.parametrize("raw, match, also", BAD)
def test_bad_specs_are_refused_with_a_message_naming_the_problem(raw, match, also):
    with pytest.raises(ConfigurationError) as exc:
        StudySpec.from_dict(raw)
    assert match in str(exc.value)
    if also:
        assert also in str(exc.value)
    assert len(str(exc.value)) < 250  # one line a person reads, not the list of every name


def test_the_cli_refuses_bad_specs_in_one_line(tmp_path, capsys):
    cases = {
        "missing": (tmp_path / "nope.toml", "study spec not found"),
        "malformed": (tmp_path / "bad.toml", "cannot read study spec"),
        "unknown name": (tmp_path / "unknown.toml", "unknown name in [vary]: 'masss'"),
        "not shipped": ("no_such_study", "a shipped study: "),
    }
    (tmp_path / "bad.toml").write_text("[study\nkind = ")
    (tmp_path / "unknown.toml").write_text('[study]\nkind = "grid"\n[vary]\nmasss = [1]\n')
    for label, (spec, match) in cases.items():
        code = main(["study", str(spec), "--out", str(tmp_path / "out")])
        err = capsys.readouterr().err
        lines = [x for x in err.splitlines() if x.strip()]
        assert code == 2 and len(lines) == 1 and lines[0].startswith("crusher-pin: error: "), \
            (label, err)
        assert match in lines[0], (label, lines[0])
    assert not (tmp_path / "out").exists()  # refused before any folder was made


@pytest.mark.parametrize("argv, match", [
    (["--workers", "0"], "--workers 0 must be >= 1"),
    (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "with --scheduler the cluster's own"),
])
def test_the_cli_refuses_bad_cluster_arguments(tmp_path, capsys, argv, match):
    code = main(["study", "control_rate", "--out", str(tmp_path), *argv])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and match in err, err


def test_run_refuses_bad_worker_counts(tmp_path):
    with pytest.raises(StudyError, match="workers = 0 must be an integer >= 1"):
        study.run(grid(d=[0.4]), tmp_path, workers=0)


def test_a_monte_carlo_over_machines_runs_each_controller_at_each_calibration():
    """`calibrations = [0, 60]`: every machine (a sample) runs each controller believing the
    drawing and calibrated; the arms are named apart and their run ids differ; a Monte Carlo
    over machines needs nothing else varied; bad campaign sizes are one line."""
    raw = {"study": {"kind": "monte_carlo", "controllers": ["adrc", "robust"],
                     "calibrations": [0, 60], "samples": 3, "seed": 1, "duration": 1.5,
                     "sensing": "encoders", "control_rate": 2000.0,
                     "plant.hinge_error": 5e-4, "plant.encoder_offset": 5e-4}}
    spec = StudySpec.from_dict(raw)
    assert spec.arms == ("adrc", "adrc+cal60", "robust", "robust+cal60")
    runs = spec.runs()
    assert len(runs) == 12 and len({r.run_id for r in runs}) == 12
    assert {r.arm for r in runs} == set(spec.arms)
    assert len({r.plant["seed"] for r in runs}) == 3  # a machine per sample, shared by arms
    assert runs[1].job()["calibration"] == 60 and runs[0].job()["calibration"] == 0
    for bad in ([-1], [60, 60], ["60"], []):
        with pytest.raises(ConfigurationError, match="calibrations = .* must list distinct"):
            StudySpec.from_dict({"study": dict(raw["study"], calibrations=bad)})
    with pytest.raises(ConfigurationError, match="needs names to vary"):
        StudySpec.from_dict({"study": {k: v for k, v in raw["study"].items()
                                       if not k.startswith("plant.")}})


def test_a_study_varies_a_real_drives_parameters_and_listed_runs_carry_their_gains():
    """``drive.<name>`` is gathered into drive_params (fixed and varied); a [[run]] may carry
    its own gains; a drive name that is not a parameter, or a default, is refused by name."""
    spec = StudySpec.from_dict({
        "study": {"kind": "grid", "controllers": ["adrc"], "drive": "hydraulic",
                  "control_rate": 2000.0, "duration": 2.0, "drive.bulk_modulus_pa": 1.2e9},
        "vary": {"drive.valve_hz": [60.0, 150.0]}})
    runs = spec.runs()
    assert [r.settings["drive_params"] for r in runs] == [
        {"bulk_modulus_pa": 1.2e9, "valve_hz": 60.0}, {"bulk_modulus_pa": 1.2e9, "valve_hz": 150.0}]
    assert runs[0].run_id != runs[1].run_id and runs[0].values == {"drive.valve_hz": 60.0}
    listed = StudySpec.from_dict({
        "study": {"kind": "list", "controllers": ["adrc"], "control_rate": 2000.0,
                  "duration": 2.0},
        "run": [{"name": "a", "gains": {"omega_c": 100.0}}, {"name": "b"}]}).runs()
    assert listed[0].settings["gains"] == {"omega_c": 100.0} and "gains" not in listed[1].settings
    assert "gains" not in listed[0].values and listed[0].run_id != listed[1].run_id
    with pytest.raises(ConfigurationError, match="'drive.valve_hertz' .did you mean drive.valve_hz"):
        StudySpec.from_dict({"study": {"kind": "grid", "drive": "hydraulic"},
                             "vary": {"drive.valve_hertz": [60.0]}})
    with pytest.raises(ConfigurationError, match="drive.valve_hz: a plant or drive name has no"):
        StudySpec.from_dict({"study": {"kind": "grid", "drive": "hydraulic"},
                             "vary": {"drive.valve_hz": ["default", 60.0]}})
    with pytest.raises(ConfigurationError, match="unknown 'lead_m' for a HydraulicParameters"):
        StudySpec.from_dict({"study": {"kind": "grid", "drive": "hydraulic",
                                       "drive.lead_m": 0.01}, "vary": {"duration": [2.0]}})


def test_a_rows_drive_figures_come_from_the_drives_states():
    from crusher_pin.study.task import drive_figures

    hyd = drive_figures({"pressure_a_pa": {"min": 2e6, "max": 9e6},
                         "pressure_b_pa": {"min": 1e5, "max": 3e6},
                         "spool": {"min": -0.4, "max": 0.3}})
    assert (hyd["pressure_min"], hyd["pressure_max"], hyd["spool_peak"]) == (1e5, 9e6, 0.4)
    assert np.isnan(hyd["current_peak"])
    em = drive_figures({"current_a": {"min": -50.0, "max": 12.0}})
    assert em["current_peak"] == 50.0 and np.isnan(em["pressure_max"])
    assert all(np.isnan(v) for v in drive_figures({}).values())


def test_a_study_sweeps_faults_and_true_or_false_settings():
    """``fault`` tables with ``fault.<field>`` over them become one fault a run (a feed surge
    takes no leg, so its legs are one run); a boolean setting's grid lists true and false."""
    spec = StudySpec.from_dict({
        "study": {"kind": "grid", "controllers": ["adrc"], "control_rate": 2000.0,
                  "duration": 2.0, "scenario": "crushing"},
        "vary": {"fault": [{"kind": "force_loss"}, {"kind": "feed_surge", "value": 3.0}],
                 "fault.leg": [1, 2], "fault.time": [1.2], "supervisor": [True, False]}})
    runs = spec.runs()
    faults = [r.settings["faults"] for r in runs]
    assert len(runs) == 6  # 2 legs x 2 for the leg's fault, 1 x 2 for the surge
    assert [{"kind": "force_loss", "leg": 2, "time": 1.2}] in faults
    assert [{"kind": "feed_surge", "value": 3.0, "time": 1.2}] in faults
    assert {r.settings["supervisor"] for r in runs} == {True, False}
    assert runs[0].values["fault"] == "force_loss" and {
        r.values["fault"] for r in runs} == {"force_loss", "feed_surge (3)"}
    with pytest.raises(ConfigurationError, match="supervisor: grid values must be true or false"):
        StudySpec.from_dict({"study": {"kind": "grid", "control_rate": 2000.0},
                             "vary": {"supervisor": [1, 0]}})
    with pytest.raises(ConfigurationError, match="unknown kind 'melt'"):
        StudySpec.from_dict({"study": {"kind": "grid", "control_rate": 2000.0, "duration": 2.0},
                             "vary": {"fault": [{"kind": "melt"}], "fault.leg": [1],
                                      "fault.time": [1.2]}})
