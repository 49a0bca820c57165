"""One loop for every engine (issue 43): the Lagrange model, MuJoCo and Drake as plants of the
same loop as Pinocchio, with the digital chain and users' laws, from the API, the CLI and a
study; and the bad inputs of the engine options, each refused in one line."""

from __future__ import annotations

import builtins
import json
from pathlib import Path

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin.cli import main
from crusher_pin.errors import ConfigurationError, CrusherError
from crusher_pin.sim.result import DOF, ENGINE_AGREEMENT

ROOT = Path(__file__).resolve().parent.parent
PD_FILE = ROOT / "examples" / "pd_gravity.py"
ADRC = dict(controller="adrc", scenario="disturbed", control_rate=2000.0, sensing="encoders",
            control_delay=1)


def rms(r) -> np.ndarray:
    m = r.metrics(1.0)
    return np.array([m[d]["rms"] for d in DOF])


@pytest.fixture(scope="module")
def crusher():
    return cp.load(with_visuals=False)


def assert_one_line_error(code, err, match):
    assert code == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("crusher-pin: error: "), err
    assert match in lines[0], lines[0]


# -- the plants agree ---------------------------------------------------------------------------
def test_the_lagrange_plant_follows_pinocchio_to_the_integration_error(crusher):
    """Two exact models of one machine under one law: the same run to the engines' local
    error (measured: 2e-5 relative on x's RMS, 1e-3 N on the forces, over 3 s)."""
    a = cp.simulate(crusher=crusher, controller="ctc", scenario="disturbed", duration=1.3)
    b = cp.simulate(crusher=crusher, controller="ctc", scenario="disturbed", duration=1.3,
                    engine="lagrange")
    assert b.meta["engine"] == "lagrange" and a.meta["engine"] == "pinocchio"
    np.testing.assert_allclose(rms(b), rms(a), rtol=2e-4)
    w = a.t >= 1.0  # past the start-up transient (1 kN, differing by 0.2 N at most)
    assert np.abs(b.tau - a.tau)[w].max() < 0.01  # [N], of forces near 400 N
    assert b.max_loop_residual == 0.0  # no loops: the model is in task coordinates


def test_adrc_on_encoders_runs_the_same_compiled_chain_on_mujoco(crusher):
    """The digital chain on MuJoCo (new with the one loop), the same compiled chain code as
    on Pinocchio, its start-up of 51 kN not clipped by the MJCF's force range (the rating is
    the loop's to enforce)."""
    a = cp.simulate(crusher=crusher, duration=1.2, **ADRC)
    b = cp.simulate(crusher=crusher, duration=1.2, engine="mujoco", **ADRC)
    assert b.meta["engine"] == "mujoco" and b.meta["chain"] == a.meta["chain"] == "compiled"
    assert b.meta["control_samples"] == a.meta["control_samples"] == 2401
    assert np.abs(a.tau).max() > 2 * crusher.params.effort_limit  # the start-up, unclipped
    np.testing.assert_allclose(np.abs(b.tau).max(), np.abs(a.tau).max(), rtol=0.03)
    assert b.deviations(a, t_from=1.0, tolerance=ENGINE_AGREEMENT) == []


def test_drake_does_not_clip_the_start_up_at_the_rating(crusher):
    pytest.importorskip("pydrake", reason="Drake is the [drake] extra (in [test])")
    a = cp.simulate(crusher=crusher, duration=0.25, **ADRC)
    b = cp.simulate(crusher=crusher, duration=0.25, engine="drake", **ADRC)
    assert b.meta["engine"] == "drake" and b.meta["integrator"] == "SAP, discrete"
    assert np.abs(a.tau).max() > 2 * crusher.params.effort_limit
    np.testing.assert_allclose(np.abs(b.tau).max(), np.abs(a.tau).max(), rtol=0.03)
    start = np.abs(a.X - a.X_d)[0, :3].max()  # [m] the start's error (14 mm)
    assert np.abs(b.X - a.X)[:, :3].max() < 0.03 * start  # through the start-up
    assert np.abs(b.X - a.X)[-1, :3].max() < 1e-6  # [m] after it


def test_task_state_of_both_fixed_step_engines_is_the_state_they_were_given(crusher):
    """The scalar quaternion and rotation conversions of MuJoCo's and Drake's task state."""
    from crusher_pin.sim.plants.mujoco import MujocoPlant

    plants = [MujocoPlant(crusher)]
    try:
        from crusher_pin.sim.plants.drake import DrakePlant

        plants.append(DrakePlant(crusher))
    except CrusherError:  # pragma: no cover - without the [drake] extra
        pass
    rng = np.random.default_rng(4)
    for plant in plants:
        done = 0
        while done < 40:
            X = crusher.params.home_pose + rng.uniform(-1, 1, 6) * [0.01, 0.01, 0.01, 0.05,
                                                                    0.05, 0.3]
            Xd = rng.normal(size=6) * 0.3
            try:
                plant.set_state(X, Xd)
            except CrusherError:
                continue
            got_X, got_Xd = plant.task_state()
            np.testing.assert_allclose(got_X, X, atol=2e-15)
            np.testing.assert_allclose(got_Xd, Xd, atol=2e-15)
            done += 1


# -- users' laws on every engine: API, CLI, study -----------------------------------------------
@pytest.mark.parametrize("engine", ["pinocchio", "lagrange", "mujoco", "drake"])
def test_a_users_law_from_its_file_runs_from_the_cli_on_every_engine(engine, tmp_path, capsys):
    if engine == "drake":
        pytest.importorskip("pydrake", reason="Drake is the [drake] extra (in [test])")
    code = main(["simulate", "--controller", f"{PD_FILE}:PDGravity", "--engine", engine,
                 "--scenario", "disturbed", "--duration", "0.05", "--quiet",
                 "--out", str(tmp_path)])
    out, err = capsys.readouterr()
    assert code == 0, err
    stem = "pd_gravity_disturbed" + ("" if engine == "pinocchio" else f"_{engine}")
    meta = json.loads((tmp_path / f"{stem}_metrics.json").read_text())
    assert f"{stem}.npz" in {p.name for p in tmp_path.iterdir()}, out
    r = cp.SimulationResult.load(tmp_path / f"{stem}.npz")
    assert r.meta["engine"] == engine and r.meta["law_class"] == f"{PD_FILE}:PDGravity"
    assert meta["max_actuator_force"] > 0


def test_a_law_by_file_is_one_module_however_the_path_is_spelt(monkeypatch, crusher):
    from crusher_pin.control.laws.custom import law_path, load_law

    monkeypatch.chdir(ROOT)
    a = load_law("examples/pd_gravity.py:PDGravity")
    b = load_law(f"{PD_FILE}:PDGravity")
    assert a is b and law_path(a) == f"{PD_FILE}:PDGravity"
    r = cp.simulate(crusher=crusher, controller=a, scenario="disturbed", duration=0.05)
    assert r.meta["controller"] == f"{PD_FILE}:PDGravity"  # a class from a file: its file


def test_a_study_names_an_engine_and_a_law_by_file(tmp_path, crusher):
    spec = {"study": {"kind": "grid", "duration": 1.1, "scenario": "disturbed",
                      "controllers": [f"{PD_FILE}:PDGravity"], "engine": "lagrange"},
            "vary": {"disturbance_amplitude": [1.0]}}
    res = cp.study.run(spec, tmp_path / "s", workers=1, progress=False)
    row = res.table.iloc[0]
    assert row["status"] == "ok", row.get("message")
    direct = cp.simulate(crusher=crusher, controller=f"{PD_FILE}:PDGravity",
                         scenario="disturbed", duration=1.1, engine="lagrange")
    assert row["rms_x"] == pytest.approx(rms(direct)[0], rel=1e-12)
    other = cp.study.StudySpec.from_dict({**spec, "study": {**spec["study"],
                                                            "engine": "pinocchio"}})
    assert other.runs()[0].run_id != cp.study.StudySpec.from_dict(spec).runs()[0].run_id


# -- bad input ----------------------------------------------------------------------------------
def test_an_unknown_engine_is_refused_naming_the_choices():
    with pytest.raises(ConfigurationError, match="unknown engine 'bullet' .*pinocchio, "
                                                 "lagrange, mujoco, drake"):
        cp.simulate(engine="bullet", duration=0.01)


@pytest.mark.parametrize("engine, module, extra", [("mujoco", "mujoco", "mujoco"),
                                                   ("drake", "pydrake", "drake")])
def test_an_engine_not_installed_says_which_extra_to_install(engine, module, extra,
                                                             monkeypatch):
    real = builtins.__import__

    def refuse(name, globals=None, locals=None, fromlist=(), level=0):
        if level == 0 and (name == module or name.startswith(module + ".")):
            raise ImportError(f"No module named {name!r}")
        return real(name, globals, locals, fromlist, level)

    monkeypatch.setattr(builtins, "__import__", refuse)
    with pytest.raises(CrusherError, match=rf'pip install "crusher-pin\[{extra}\]"'):
        cp.simulate(engine=engine, duration=0.01)


@pytest.mark.parametrize("settings, match", [
    (dict(engine="mujoco", tolerance=1e-8), "tolerance = 1e-08: engine 'mujoco' integrates "
                                            "with a fixed step"),
    (dict(engine="drake", integrator="rk4"), "integrator = 'rk4': engine 'drake'"),
    (dict(engine_timestep=1e-5), "engine 'pinocchio' chooses its own steps"),
    (dict(engine="lagrange", engine_timestep=1e-5), "engine 'lagrange' chooses its own steps"),
    (dict(engine="mujoco", engine_timestep=-1.0), "engine_timestep = -1.0 s must be finite"),
    (dict(engine="mujoco", engine_timestep=float("nan")), "engine_timestep = nan s"),
])
def test_a_setting_an_engine_does_not_take_is_refused_by_name(settings, match):
    with pytest.raises(ConfigurationError, match=match):
        cp.simulate(duration=0.01, **settings)


def test_a_sampling_period_that_is_not_whole_engine_steps_is_refused():
    with pytest.raises(CrusherError, match="whole number"):
        cp.simulate(engine="mujoco", engine_timestep=3e-5, control_rate=2000.0, duration=0.01)


@pytest.mark.parametrize("law, match", [
    ("no_such_module:Law", "cannot import 'no_such_module'"),
    ("crusher_pin:NoSuchLaw", "'crusher_pin' has no 'NoSuchLaw'"),
    ("crusher_pin:SimulationConfig", "is not a crusher_pin.Controller subclass"),
    ("{dir}/missing.py:Law", "no file"),
    ("{dir}/broken.py:Law", "importing .*broken.py raised ZeroDivisionError: division by zero"),
    ("{dir}/plain.py:Law", "is not a crusher_pin.Controller subclass"),
    ("{dir}/plain.py:Nope", "has no 'Nope'"),
    ("{dir}/notes.txt:Law", "unknown controller"),
    ("README.md:Law", "cannot import 'README.md' .*it is a file: a law's file ends in .py"),
])
def test_a_law_that_does_not_load_is_refused_in_one_line_and_nothing_is_written(
        law, match, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    (tmp_path / "broken.py").write_text("x = 1 / 0\n")
    (tmp_path / "plain.py").write_text("class Law:\n    pass\n")
    (tmp_path / "notes.txt").write_text("class Law:\n    pass\n")
    law = law.format(dir=tmp_path)
    with pytest.raises(ConfigurationError, match=match):
        cp.simulate(controller=law, duration=0.01)
    out = tmp_path / "out"
    code = main(["simulate", "--controller", law, "--duration", "0.01", "--quiet",
                 "--out", str(out)])
    assert_one_line_error(code, capsys.readouterr().err, "controller")
    assert not out.exists()


@pytest.mark.parametrize("argv, match", [
    (["--engine", "bullet"], "argument --engine: invalid choice: 'bullet'"),
    (["--engine", "mujoco", "--tolerance", "1e-8"], "engine 'mujoco' integrates with a fixed"),
    (["--engine-timestep", "1e-5"], "engine 'pinocchio' chooses its own steps"),
    (["--engine", "drake", "--engine-timestep", "0"], "engine_timestep = 0.0 s must be"),
])
def test_the_cli_refuses_bad_engine_options_in_one_line(argv, match, tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["simulate", *argv, "--duration", "0.01", "--quiet", "--out", str(out)])
    assert_one_line_error(code, capsys.readouterr().err, match)
    assert not out.exists()


def test_drake_takes_exactly_one_sap_update_a_step(crusher):
    """Advancing to the accumulated time + h skipped an update at step 20 (and took two at
    the next): every step must change the state, and n steps end at n updates."""
    pytest.importorskip("pydrake", reason="Drake is the [drake] extra (in [test])")
    from crusher_pin.sim.plants.drake import DrakePlant

    plant = DrakePlant(crusher)
    X = crusher.params.home_pose
    tau = crusher.inverse_dynamics(X, np.zeros(6), np.zeros(6))
    plant.set_state(X, np.array([0.01, 0.0, 0.0, 0.0, 0.0, 0.0]))
    before = plant.plant.GetPositionsAndVelocities(plant.context).copy()
    for k in range(300):
        plant.step(tau)
        now = plant.plant.GetPositionsAndVelocities(plant.context).copy()
        assert not np.array_equal(now, before), f"step {k + 1} took no update"
        before = now
