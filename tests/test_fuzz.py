"""Property: every public entry point that takes a file, a dict or a number either runs or
raises a :class:`~crusher_pin.CrusherError` subclass with a one-line message that names what
was wrong, whatever it is given; the command line never prints a traceback and never leaves
an empty folder behind (hypothesis, seeded: the same cases every run).

The count of cases per entry point is ``CRUSHER_PIN_FUZZ_EXAMPLES`` (CI: the default below;
the short simulations an eighth of it and the command line a quarter, unless
``CRUSHER_PIN_FUZZ_FULL=1``); ``python validation/fuzz_entry_points.py`` runs 10,000 of every
one and writes what it found.
"""

from __future__ import annotations

import collections
import contextlib
import io as _io
import json
import os
from pathlib import Path

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, event, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import crusher_pin as cp  # noqa: E402
from crusher_pin.calibration import read_csv  # noqa: E402
from crusher_pin.calibration.campaign import HEADER  # noqa: E402
from crusher_pin.cli import main  # noqa: E402
from crusher_pin.control.chain.observer import ExtendedStateObserver  # noqa: E402
from crusher_pin.machine.as_built import PLANT_KEYS  # noqa: E402
from crusher_pin.machine.model import DEFAULT_URDF  # noqa: E402
from crusher_pin.machine.parameters import DEFAULT_PARAMETER_FILE  # noqa: E402
from crusher_pin.sim.config import SimulationConfig  # noqa: E402
from crusher_pin.study import load_spec  # noqa: E402

N = int(os.environ.get("CRUSHER_PIN_FUZZ_EXAMPLES", "40"))
FUZZ = settings(max_examples=N, derandomize=True, database=None, deadline=None,
                suppress_health_check=list(HealthCheck))
#: CRUSHER_PIN_FUZZ_FULL=1: the simulations and the command line at the full count too
FULL = os.environ.get("CRUSHER_PIN_FUZZ_FULL") == "1"
SLOW = settings(FUZZ, max_examples=N if FULL else max(4, N // 8))  # each runs a simulation
CLI_CASES = N if FULL else max(8, N // 4)

#: what a user might type or a file might hold where a number, a list or a name is expected
NUMBER = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                   st.sampled_from([0.0, -0.0, -1.0, 1e-300, 1e300, 5e-4, 1.0, 2000.0, 3.0]),
                   st.integers(-10**20, 10**20))
ANY = st.one_of(st.none(), st.booleans(), NUMBER, st.text(max_size=6),
                st.lists(NUMBER, max_size=8),
                st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))
SETTINGS = [f for f in SimulationConfig.__dataclass_fields__ if f != "backend"]
#: (test, outcome) -> cases, written to CRUSHER_PIN_FUZZ_REPORT (a JSON file) when it is set
OUTCOMES: collections.Counter = collections.Counter()


@pytest.fixture(scope="module", autouse=True)
def _report():
    yield
    path = os.environ.get("CRUSHER_PIN_FUZZ_REPORT")
    if path:
        table: dict = {}
        for (test, outcome), n in sorted(OUTCOMES.items()):
            table.setdefault(test, {})[outcome] = n
        Path(path).write_text(json.dumps({"examples_per_test": N, "outcomes": table},
                                         indent=2) + "\n")


def _note(outcome: str) -> None:
    event(outcome)
    test = os.environ.get("PYTEST_CURRENT_TEST", "?").split("::")[-1].split(" ")[0]
    OUTCOMES[(test, outcome)] += 1


def refused_or_ran(call, *names: str):
    """``call()``; a :class:`CrusherError` is a refusal, which must be one line naming one of
    ``names`` (when given). Anything else propagates and fails the property."""
    try:
        out = call()
        _note("ran")
        return out
    except cp.CrusherError as exc:
        _note(f"refused: {type(exc).__name__}")
        text = str(exc)
        assert text.strip() and "\n" not in text.strip(), repr(text)
        assert "Traceback" not in text
        if names:
            assert any(n in text for n in names), (names, text)
        return exc


# -- dicts -------------------------------------------------------------------------------
@FUZZ
@given(st.dictionaries(st.one_of(st.sampled_from(PLANT_KEYS), st.text(max_size=12)), ANY,
                       max_size=4))
def test_plant_parameters_takes_any_dict(params, settings_):
    keys = [str(k) for k in settings_]
    refused_or_ran(lambda: cp.plant_parameters(params, settings_),
                   *keys, "plant setting", "machine")


@FUZZ
@given(st.dictionaries(st.sampled_from(SETTINGS), ANY, min_size=1, max_size=3))
def test_a_simulation_config_takes_any_settings(settings_):
    refused_or_ran(lambda: SimulationConfig(**settings_), *settings_, "control_rate", "dt",
                   "duration", "steps", "needs", "memory", "recording")


#: a spec's settings with values a user would write, and any value beside them
SPEC_VALUES = {
    "kind": st.sampled_from(["grid", "monte_carlo", "sobol", "list", "grdi"]),
    "controllers": st.sampled_from([["robust"], ["ctc", "adrc"], [], ["pkg.mod:Law"], "robust"]),
    "scenario": st.sampled_from(["disturbed", "crushing", "nominal", "windy"]),
    "duration": st.sampled_from([1.5, 2.0, 3.0, 0.5, -1.0, 0.0]),
    "samples": st.sampled_from([2, 4, 8, 0, -3, 7]),
    "seed": st.sampled_from([0, 1, -1, 2**70]),
    "control_rate": st.sampled_from([2000.0, 1e4, 0.0, 1e9]),
    "plant.hinge_error": st.sampled_from([5e-4, 0.0, -1e-4, 0.5]),
    "plant.mantle_mass": st.sampled_from([182.0, 0.0, -5.0]),
    "t_from": st.sampled_from([0.5, 1.0, 5.0, -1.0]),
    "dt": st.sampled_from([0.005, 0.001, 0.3]),
    "material_scale": st.sampled_from([0.1, 1.0, 1e9]),
}
VARY_VALUES = {
    "disturbance_amplitude": st.sampled_from([[0.5, 1.0], [1.0], [], {"uniform": [0.5, 2.0]},
                                              {"normal": [1.0, 0.1]}]),
    "plant.hinge_error": st.sampled_from([[0.0, 5e-4], {"uniform": [0.0, 1e-3]},
                                          {"normal": [0.0, 1e-4]}]),
    "control_rate": st.sampled_from([[2000.0, "default"], [1e4]]),
    "omega": st.sampled_from([[6.28, 37.28], {"uniform": [1.0, 2.0]}]),
    "nonsense": st.just([1.0]),
}


@FUZZ
@given(st.fixed_dictionaries({}, optional={k: st.one_of(v, v, v, ANY)
                                           for k, v in SPEC_VALUES.items()}),
       st.fixed_dictionaries({}, optional={k: st.one_of(v, v, v, ANY)
                                           for k, v in VARY_VALUES.items()}))
def test_a_study_spec_takes_any_dict(study, vary):
    raw = {"study": {"kind": "grid", "controllers": ["robust"], "duration": 2.0, **study},
           "vary": vary or {"disturbance_amplitude": [1.0, 2.0]}}
    refused_or_ran(lambda: load_spec(raw).runs())


# -- numbers -----------------------------------------------------------------------------
VECTOR = st.one_of(st.lists(NUMBER, min_size=0, max_size=8),
                   st.lists(st.floats(-0.05, 0.05), min_size=6, max_size=6),
                   st.text(max_size=4), st.none())


@FUZZ
@given(VECTOR, VECTOR, st.sampled_from(["leg_lengths", "jacobian", "check_workspace",
                                        "forward_kinematics", "configuration", "velocity",
                                        "forward_dynamics", "inverse_dynamics",
                                        "condition_number"]))
def test_the_crusher_takes_any_numbers(crusher, a, b, method):
    home = crusher.params.home_pose

    def pose(v):  # offsets about home where the list is six numbers, else as given
        if isinstance(v, list) and len(v) == 6 and all(isinstance(x, float) for x in v):
            return home + np.array(v)
        return v

    calls = {"leg_lengths": lambda: crusher.leg_lengths(pose(a)),
             "jacobian": lambda: crusher.jacobian(pose(a)),
             "check_workspace": lambda: crusher.check_workspace(pose(a)),
             "condition_number": lambda: crusher.condition_number(pose(a)),
             "forward_kinematics": lambda: crusher.forward_kinematics(
                 a if not isinstance(a, list) or len(a) != 6 else 0.3546 + np.array(
                     [x if isinstance(x, float) else 0.0 for x in a]) * 0.1, pose(b)),
             "configuration": lambda: crusher.configuration(pose(a)),
             "velocity": lambda: crusher.velocity(pose(a), b),
             "forward_dynamics": lambda: crusher.forward_dynamics(pose(a), b, b),
             "inverse_dynamics": lambda: crusher.inverse_dynamics(pose(a), b, b)}
    refused_or_ran(calls[method])


@FUZZ
@given(VECTOR, VECTOR, st.sampled_from(["mass_matrix", "coriolis_matrix", "gravity",
                                        "jacobian", "forward_dynamics", "inverse_dynamics",
                                        "terms", "energy"]))
def test_the_lagrange_model_takes_any_numbers(params, a, b, method):
    lm = cp.LagrangeModel(params)
    home = params.home_pose
    X = home + np.array(a) if isinstance(a, list) and len(a) == 6 and all(
        isinstance(x, float) for x in a) else a
    calls = {"mass_matrix": lambda: lm.mass_matrix(X), "gravity": lambda: lm.gravity(X),
             "jacobian": lambda: lm.jacobian(X),
             "coriolis_matrix": lambda: lm.coriolis_matrix(X, b),
             "forward_dynamics": lambda: lm.forward_dynamics(X, b, b),
             "inverse_dynamics": lambda: lm.inverse_dynamics(X, b, b),
             "terms": lambda: lm.terms(X, b), "energy": lambda: lm.energy(X, b)}
    refused_or_ran(calls[method])


@FUZZ
@given(NUMBER, NUMBER, NUMBER, ANY)
def test_the_trajectory_takes_any_numbers(d, theta, omega, t):
    def call():
        traj = cp.PrecessionTrajectory(d, theta, omega)
        return traj(t)
    refused_or_ran(call)


@FUZZ
@given(NUMBER, NUMBER, st.one_of(st.none(), st.lists(st.integers(-3, 400), max_size=4), ANY),
       NUMBER)
def test_an_observer_design_takes_any_numbers(rate, omega_o, harmonics, omega):
    refused_or_ran(lambda: ExtendedStateObserver(rate, omega_o, n=1, harmonics=harmonics,
                                                 omega=omega))


# a simulation that runs: every setting plausible, one of them wild, a short run
RUN = st.fixed_dictionaries({
    "controller": st.sampled_from(["ctc", "robust", "adrc"]),
    "scenario": st.sampled_from(["nominal", "disturbed", "crushing"]),
    "trajectory": st.sampled_from(["paper", "production"]),
    "control_rate": st.sampled_from([None, 1000.0, 2000.0, 10000.0]),
    "sensing": st.sampled_from(["ideal", "encoders"]),
    "observer_harmonics": st.sampled_from([None, [1], [1, 2], [40], [200]]),
    "bed_feedforward": st.sampled_from([None, 1.0, 0.5]),
})


@SLOW
@given(RUN, st.sampled_from(SETTINGS), ANY)
def test_a_short_simulation_takes_any_settings(crusher, run, wild, value):
    settings_ = dict(run, duration=0.02, dt=0.001)
    if run["control_rate"] is None:
        settings_.update(sensing="ideal", bed_feedforward=None, observer_harmonics=None)
        if run["controller"] == "adrc":
            settings_["controller"] = "robust"
    if wild not in ("duration", "dt", "record_every"):  # the run's length stays short
        settings_[wild] = value
    refused_or_ran(lambda: cp.simulate(crusher=crusher, **settings_))


# -- files -------------------------------------------------------------------------------
def _mutations(text: str):
    """A text file as a user might break it: a token replaced, a line dropped or doubled,
    the file cut short, or bytes that are not text."""
    lines = text.splitlines()
    return st.one_of(
        st.binary(max_size=300),
        st.builds(lambda k, v: "\n".join(lines[:k] + [v] + lines[k + 1:]),
                  st.integers(0, max(0, len(lines) - 1)), st.text(max_size=40)),
        st.builds(lambda k: "\n".join(lines[:k] + lines[k + 1:]),
                  st.integers(0, max(0, len(lines) - 1))),
        st.builds(lambda k: text[:k], st.integers(0, len(text))),
        st.builds(lambda k, r: text[:k] + r + text[k + len(r):], st.integers(0, len(text)),
                  st.sampled_from(["nan", "-1", "1e999", "\"x\"", "[]", "0", "=", "\x00",
                                   "1e-300", "[1, 2]", "true"])),
    )


def _write(tmp_path_factory, name: str, content) -> Path:
    path = tmp_path_factory.mktemp("fuzz") / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    return path


@FUZZ
@given(_mutations(DEFAULT_PARAMETER_FILE.read_text()))
def test_a_parameter_file_may_hold_anything(tmp_path_factory, content):
    path = _write(tmp_path_factory, "crusher.toml", content)
    refused_or_ran(lambda: cp.CrusherParameters.from_file(path))


CONFIG_TEXT = ('[simulation]\ncontroller = "adrc"\nscenario = "disturbed"\nduration = 0.02\n'
               'dt = 0.001\ncontrol_rate = 2000.0\nsensing = "encoders"\nobserver_harmonics = [1]\n'
               '[gains]\nomega_c = 251.0\nomega_o = 1005.0\n')


@FUZZ
@given(_mutations(CONFIG_TEXT))
def test_a_config_file_may_hold_anything(tmp_path_factory, content):
    path = _write(tmp_path_factory, "run.toml", content)
    refused_or_ran(lambda: SimulationConfig.from_toml(path))


SPEC_TEXT = ('[study]\nkind = "grid"\ncontrollers = ["robust", "ctc"]\nscenario = "disturbed"\n'
             'duration = 2.0\n"plant.hinge_error" = 0.0005\n[vary]\n'
             'disturbance_amplitude = [0.5, 1.0]\n')


@FUZZ
@given(_mutations(SPEC_TEXT))
def test_a_study_spec_file_may_hold_anything(tmp_path_factory, content):
    path = _write(tmp_path_factory, "s.toml", content)
    refused_or_ran(lambda: load_spec(path).runs())


CSV_TEXT = ",".join(HEADER) + "\n" + "\n".join(
    ",".join(f"{v:.9g}" for v in row) for row in np.hstack([
        np.tile([0.0, 0.0, 0.27393, 0.0, 0.0, 0.0], (8, 1)) + np.random.default_rng(0).normal(
            0, [0.01, 0.01, 0.01, 0.02, 0.02, 0.02], (8, 6)),
        np.full((8, 6), 0.3547)])) + "\n"


@FUZZ
@given(_mutations(CSV_TEXT))
def test_a_campaign_csv_may_hold_anything(tmp_path_factory, content):
    path = _write(tmp_path_factory, "campaign.csv", content)
    refused_or_ran(lambda: read_csv(path))


@FUZZ
@given(_mutations(DEFAULT_URDF.read_text()))
def test_a_urdf_may_hold_anything(tmp_path_factory, content):
    path = _write(tmp_path_factory, "robot.urdf", content)
    refused_or_ran(lambda: cp.load(path, with_visuals=False))


@pytest.fixture(scope="module")
def result_bytes(tmp_path_factory):
    out = tmp_path_factory.mktemp("res") / "run"
    cp.simulate("ctc", "nominal", 0.05).save(out)
    return out.with_suffix(".npz").read_bytes()


@FUZZ
@given(st.integers(0, 10**6), st.binary(min_size=1, max_size=16), st.booleans())
def test_a_result_file_may_hold_anything(tmp_path_factory, result_bytes, at, junk, cut):
    data = bytearray(result_bytes)
    k = at % len(data)
    data = data[:k] if cut else data[:k] + junk + data[k + len(junk):]
    path = _write(tmp_path_factory, "run.npz", bytes(data))
    refused_or_ran(lambda: cp.SimulationResult.load(path))


# -- the command line ----------------------------------------------------------------------
TOKENS = ["nan", "inf", "-1", "0", "1e300", "1e-300", "abc", "", "2000", "0.02", "1", "3",
          "production", "paper", "encoders", "ideal", "adrc", "ctc", "robust", "crushing",
          "disturbed", "greedy", "random", "mjcf", "urdf", "drake", "9", "5e4", "0.001",
          "mujoco", "lagrange", "pinocchio", "2e-05", "crusher_pin:Controller", "x.py:Law",
          "no_module:Law", str(Path(__file__).resolve().parent.parent / "examples"
                               / "pd_gravity.py") + ":PDGravity"]
OPTIONS = {
    "simulate": ["--controller", "--scenario", "--trajectory", "--material-scale",
                 "--effort-limit", "--dt", "--integrator", "--tolerance", "--control-rate",
                 "--control-delay", "--sensing", "--encoder-resolution", "--encoder-noise",
                 "--noise-seed", "--observer-bandwidth", "--actuator-bandwidth",
                 "--observer-harmonics", "--soft-start", "--bed-feedforward", "--config",
                 "--plant-params", "--controller-params", "--engine", "--engine-timestep"],
    "calibrate": ["--hinge-error", "--encoder-offset", "--machine-seed", "--poses",
                  "--design", "--pose-noise", "--encoder-resolution", "--measurements",
                  "--params"],
    "sizing": ["--trajectory", "--material-scale", "--params", "--rating-force",
               "--rating-speed"],
    "export": ["--format"],
    "validate": ["--states", "--seed"],
    "view": ["--result", "--speed", "--fps", "--exaggerate", "--about", "--camera",
             "--from"],
}
FILE_OPTIONS = {"--config", "--plant-params", "--controller-params", "--measurements",
                "--params", "--result"}


@st.composite
def command_lines(draw, files):
    cmd = draw(st.sampled_from(sorted(OPTIONS)))
    argv = [cmd]
    for opt in draw(st.lists(st.sampled_from(OPTIONS[cmd]), max_size=4, unique=True)):
        if opt in FILE_OPTIONS:
            argv += [opt, str(draw(st.sampled_from(files)))]
        elif opt == "--pose-noise":
            argv += [opt, draw(st.sampled_from(TOKENS)), draw(st.sampled_from(TOKENS))]
        else:
            argv += [opt, draw(st.sampled_from(TOKENS))]
    if cmd == "simulate":  # a run that is accepted stays short
        argv += ["--duration", draw(st.sampled_from(["0.02", "-1", "nan", "0.0201"])),
                 "--quiet"]
        if "--dt" not in argv:
            argv += ["--dt", "0.001"]
    if cmd == "calibrate" and "--poses" not in argv:
        argv += ["--poses", "8"]
    if cmd == "validate" and "--states" not in argv:
        argv += ["--states", "2", "--no-passive"]
    if cmd == "view":
        argv += ["--html", "OUT/page.html"]
    return argv


@pytest.fixture(scope="module")
def bad_files(tmp_path_factory, result_bytes):
    d = tmp_path_factory.mktemp("files")
    (d / "binary.toml").write_bytes(bytes(range(256)))
    (d / "empty.csv").write_text("")
    (d / "ragged.csv").write_text(",".join(HEADER) + "\n1,2,3\n")
    (d / "missing.toml").write_text('[simulation]\ncontroller = "robust"\n')
    (d / "run.npz").write_bytes(result_bytes[:100])
    return [d / "binary.toml", d / "empty.csv", d / "ragged.csv", d / "missing.toml",
            d / "run.npz", d / "nowhere.toml", DEFAULT_PARAMETER_FILE, d]


@settings(FUZZ, max_examples=CLI_CASES)
@given(st.data())
def test_the_command_line_never_tracebacks_nor_leaves_an_empty_folder(tmp_path_factory,
                                                                      bad_files, data):
    argv = data.draw(command_lines(bad_files))
    base = tmp_path_factory.mktemp("cli")
    out = base / "new" / "out"
    argv = [a.replace("OUT", str(out)) for a in argv]
    if argv[0] != "view":
        argv += ["--out", str(out)]
    err = _io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(_io.StringIO()):
        code = main(argv)
    text = err.getvalue()
    _note(f"{argv[0]} exit {code}")
    assert "Traceback" not in text, (argv, text)
    assert code in (0, 1, 2), (argv, code)
    if code == 2:
        lines = [ln for ln in text.strip().splitlines() if ln.startswith("crusher-pin:")]
        assert len(lines) == 1 and lines[0].startswith("crusher-pin: error: "), (argv, text)
        assert not (base / "new").exists(), (argv, text, list((base / "new").rglob("*")))

