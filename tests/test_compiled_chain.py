"""The digital controller's step in compiled code (issue 33) against the Python chain, the
reference: the same estimates and commands to 1e-12 on a recorded run's readings, whole runs
that agree, a C program that runs it without Python, and misuse that is refused, not a
crash."""

from __future__ import annotations

import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin.control.chain import digital as digital_module
from crusher_pin.errors import StrokeLimitError
from crusher_pin.sim.result import CONVERGENCE_TOLERANCE
from crusher_pin.sim.simulation import (
    make_digital_controller,
    reference_and_controller,
    resolve_config,
)

EXT = Path(cp.__file__).parent / "_ext"
pytestmark = pytest.mark.skipif(not hasattr(getattr(cp, "_compiled", None), "chain_new")
                                and not (EXT / "chain.c").is_file(),
                                reason="the compiled twins are not built")

PRODUCTION = dict(scenario="crushing", trajectory="production", control_rate=2000.0,
                  sensing="encoders", encoder_resolution=1e-6, actuator_limits=True)


@pytest.fixture(scope="module")
def strong():
    return cp.build(cp.default_parameters().replace(effort_limit=5e4))


@pytest.fixture(scope="module")
def recorded(strong):
    """A 0.1 s production run's leg readings (encoders, the harmonic observer, the bed model)."""
    r = cp.simulate("adrc", duration=0.1, dt=5e-4, crusher=strong, control_delay=1,
                    observer_harmonics=[1], bed_feedforward=1.0, **PRODUCTION)
    assert r.meta["chain"] == "compiled"
    return r.t, r.l_measured


def _pair(crusher, controller, **settings):
    """The same digital controller twice: the Python chain and the compiled step."""
    cfg = resolve_config(controller=controller, duration=0.1, dt=5e-4, **{**PRODUCTION,
                                                                          **settings})
    out = []
    for backend in ("python", "auto"):
        traj, ctrl = reference_and_controller(cfg, crusher)
        dc = make_digital_controller(cfg, crusher, traj, ctrl)
        dc.backend = backend
        dc.reset(crusher.params.home_pose, np.zeros(6), hold=cfg.soft_start > 0)
        out.append(dc)
    assert out[0].compiled is None and out[1].compiled is not None
    return out


CASES = [
    ("adrc", dict(control_delay=1, observer_harmonics=[1], bed_feedforward=1.0)),
    ("adrc", dict(control_delay=2)),
    ("adrc", dict(control_delay=0, bed_feedforward=0.8, soft_start=0.0)),
    ("ctc", dict(control_delay=1, bed_feedforward=1.0)),
    ("robust", dict(control_delay=1, observer_harmonics=[1])),
]
OUTPUTS = ("command", "applied", "estimate", "rate_estimate", "disturbance")


@pytest.mark.parametrize("controller, settings", CASES)
def test_each_block_of_one_sample_is_the_python_chains_to_round_off(strong, recorded,
                                                                    controller, settings):
    """From the same start, two samples (the second uses the first's known input): every
    output the same to 1e-12 of its size over the run (at the start most rates and
    disturbances are round-off themselves, ~1e-14)."""
    t, readings = recorded
    ref = _pair(strong, controller, **settings)[0]
    size = {n: 0.0 for n in OUTPUTS}
    for k in range(1, len(t)):
        ref.sample(float(t[k]), None, None, readings[k])
        for n in OUTPUTS:
            size[n] = max(size[n], float(np.abs(getattr(ref, n)).max()))
    py, cc = _pair(strong, controller, **settings)
    for k in (1, 2):
        for dc in (py, cc):
            dc.sample(float(t[k]), None, None, readings[k])
        for name in OUTPUTS:
            a, b = getattr(cc, name), getattr(py, name)
            assert np.abs(a - b).max() <= 1e-12 * size[name], (k, name)


class _Nudged:
    """A sensor that reads as ``sensor`` does, plus a nudge of 1e-15 m (the round-off of the
    forward kinematics' pose, ~10 ulps)."""

    def __init__(self, sensor):
        self.sensor, self.kind, self.k = sensor, sensor.kind, 0

    def reset(self):
        self.sensor.reset()

    def read(self, X, Xd, lengths):
        a, b, r = self.sensor.read(X, Xd, lengths)
        self.k += 1
        return a, b, r + 1e-15 * np.sin(7.0 * self.k + np.arange(6))


@pytest.mark.parametrize("controller, settings", CASES)
def test_over_a_recorded_run_the_compiled_step_stays_within_the_chains_own_round_off(
        strong, recorded, controller, settings):
    """Over a production run's readings the pose estimates agree to 1e-14; the rates,
    disturbance estimates and commands, which the observer's gains (up to 8e8 with the harmonic
    model) make sensitive to the pose's last digits, agree at least as well as the Python
    chain agrees with itself when its readings move by 1e-15 m."""
    py, cc = _pair(strong, controller, **settings)
    nudged = _pair(strong, controller, **settings)[0]
    nudged.sensor = _Nudged(nudged.sensor)
    t, readings = recorded
    diff = {n: 0.0 for n in OUTPUTS}
    own = dict(diff)
    size = dict(diff)
    for k in range(1, len(t)):  # the recorded readings, one sample each
        for dc in (py, cc, nudged):
            dc.sample(float(t[k]), None, None, readings[k])
        for n in OUTPUTS:
            b = getattr(py, n)
            size[n] = max(size[n], float(np.abs(b).max()))
            diff[n] = max(diff[n], float(np.abs(getattr(cc, n) - b).max()))
            own[n] = max(own[n], float(np.abs(getattr(nudged, n) - b).max()))
    assert diff["estimate"] <= 1e-14 * size["estimate"]
    for n in OUTPUTS:
        assert diff[n] <= max(own[n], 1e-12 * size[n]), (n, diff[n], own[n], size[n])
    assert diff["command"] <= 1e-10 * size["command"]
    assert 1 <= cc.compiled.max_iterations <= 4  # Newton, warm-started


def test_an_ideal_sensor_feeds_the_pose_to_the_compiled_observer(strong):
    py, cc = _pair(strong, "adrc", sensing="ideal", control_delay=1)
    traj = py.reference
    for k in range(1, 80):
        t = k / 2000.0
        X, Xd, _ = traj(t)
        for dc in (py, cc):
            dc.sample(t, X + 1e-5 * np.sin(k), Xd, None)
        np.testing.assert_allclose(cc.command, py.command, rtol=1e-12, atol=1e-9)


def test_a_whole_run_on_the_compiled_chain_is_the_python_chains(strong, monkeypatch):
    kw = dict(duration=0.3, dt=1e-3, crusher=strong, control_delay=1, observer_harmonics=[1],
              bed_feedforward=1.0, **PRODUCTION)
    fast = cp.simulate("adrc", **kw)
    monkeypatch.setattr(digital_module, "compiled_step", lambda dc: None)
    slow = cp.simulate("adrc", **kw)
    assert (fast.meta["chain"], slow.meta["chain"]) == ("compiled", "python")
    # the engine's convergence criterion, and much closer: the chains' round-off differences
    # (previous test) move the closed loop's pose by ~3e-10 m over these 600 samples
    assert fast.deviations(slow, t_from=0.1, tolerance=CONVERGENCE_TOLERANCE) == []
    np.testing.assert_allclose(fast.X, slow.X, rtol=0, atol=1e-8)
    np.testing.assert_allclose(fast.tau, slow.tau, rtol=0, atol=1e-6 * np.abs(slow.tau).max())
    assert fast.meta["kinematics_iterations_max"] <= 4


def test_a_reading_beyond_the_stroke_is_refused_as_the_python_chain_refuses_it(strong,
                                                                              recorded):
    py, cc = _pair(strong, "adrc", control_delay=1)
    bad = recorded[1][1].copy()
    bad[3] = strong.params.stroke_max + 0.01
    for dc in (py, cc):
        with pytest.raises(StrokeLimitError, match="leg 4 length"):
            dc.sample(0.0005, None, None, bad)


def _engine_or_python_loop(strong, monkeypatch, engine: bool, before=None, **settings):
    """A run whose compiled chain the engine calls at its samples (engine True) or the Python
    loop calls (False); ``before(digital)`` runs where the engine would take over."""
    from crusher_pin.sim import held

    attach = held.CompiledHeldForces.attach

    def hand_over(self, digital, every, legs_q=None):
        if before is not None:
            before(digital)
        return attach(self, digital, every, legs_q if engine else None)

    monkeypatch.setattr(held.CompiledHeldForces, "attach", hand_over)
    try:
        return cp.simulate("adrc", crusher=strong, **settings)
    finally:
        monkeypatch.setattr(held.CompiledHeldForces, "attach", attach)


ENGINE_CASES = [  # the production chain; a pose sensor; 10 kHz; a sample every two steps
    dict(duration=0.1, dt=5e-4, control_delay=1, observer_harmonics=[1], bed_feedforward=1.0,
         **PRODUCTION),
    dict(duration=0.1, scenario="disturbed", sensing="ideal", control_rate=2000.0),
    dict(duration=0.05, scenario="disturbed", sensing="encoders", control_rate=10000.0,
         control_delay=2),
    dict(duration=0.2, dt=1e-3, scenario="disturbed", sensing="encoders", control_rate=500.0),
]


@pytest.mark.parametrize("settings", ENGINE_CASES)
def test_the_engine_calling_the_compiled_chain_is_the_python_loop_to_the_bit(
        strong, monkeypatch, settings):
    # the same pieces, sample times (t + (j + 1)·h, as the loop computes them), quantisation
    # and chain: the same numbers, not merely close ones
    fast = _engine_or_python_loop(strong, monkeypatch, True, **settings)
    slow = _engine_or_python_loop(strong, monkeypatch, False, **settings)
    assert fast.meta["chain"] == slow.meta["chain"] == "compiled"
    assert (fast.meta["sampled_by"], slow.meta["sampled_by"]) == ("engine", "python")
    assert fast.meta["control_samples"] == slow.meta["control_samples"] > 0
    for name in ("X", "tau", "tau_cmd", "X_hat", "l_measured"):
        a, b = getattr(fast, name), getattr(slow, name)
        if b is None:
            assert a is None
        else:
            np.testing.assert_array_equal(a, b, err_msg=name)
    assert fast.meta["kinematics_iterations_max"] == slow.meta["kinematics_iterations_max"]


def test_a_reading_the_engine_refuses_is_refused_as_the_python_loop_refuses_it(strong,
                                                                               monkeypatch):
    def offset(digital):  # from the next sample on, leg 2 reads 1 cm beyond the stroke
        lengths = digital.reading - digital.offsets
        digital.sensor.offsets = np.zeros(6)
        digital.sensor.offsets[1] = strong.params.stroke_max + 0.01 - lengths[1]

    kw = dict(duration=0.05, dt=5e-4, control_delay=1, **PRODUCTION)
    errors = []
    for engine in (True, False):
        with pytest.raises(StrokeLimitError, match="leg 2 length") as info:
            _engine_or_python_loop(strong, monkeypatch, engine, before=offset, **kw)
        errors.append(str(info.value))
    assert errors[0] == errors[1]


def _settings_file(dc, t, readings, path: Path) -> None:
    """The compiled step's settings and a run's readings as chain_main.c reads them."""
    obs, g, bed = dc.observer, dc.geometry, dc.bed
    law = cc_law = dc.compiled.vector
    del cc_law
    scalars = [dc.rate, dc.compiled.kind, g.stroke_min, g.stroke_max,
               float(dc.sensor.kind == "ideal"), dc.delay.delay,
               0.0 if bed is None else bed.ramp, dc.lead, 0.0]
    arrays = {"scalars": scalars, "law_vector": law, "model": dc.model.compiled_parameters,
              "trajectory": dc.reference.compiled_parameters, "offsets": dc.offsets,
              "Phi": obs.Phi.ravel(), "Gamma": obs.Gamma, "L": obs.L, "fvec": obs.disturbance_weights,
              "bed": [] if bed is None else bed.packed, "X0": dc.estimate,
              "Xd0": dc.rate_estimate, "times": t, "readings": np.ravel(readings)}
    path.write_text("\n".join(f"{k} {len(v)} " + " ".join(repr(float(x)) for x in v)
                              for k, v in arrays.items()) + "\n")


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_a_c_program_runs_the_step_without_python_and_survives_misuse(strong, recorded,
                                                                      tmp_path):
    py, cc = _pair(strong, "adrc", control_delay=1, observer_harmonics=[1],
                   bed_feedforward=1.0, soft_start=0.0)
    t, readings = recorded
    t, readings = t[1:], readings[1:]
    _settings_file(cc, t, readings, tmp_path / "settings.txt")
    exe = tmp_path / "chain"
    sources = [str(EXT / f) for f in ("chain.c", "lagrange.c", "laws.c", "stage.c", "bed.c",
                                      "closure.c", "supervise.c", "css.c")]
    subprocess.run(["cc", "-O2", "-I", str(EXT), str(Path(__file__).parent / "c" /
                    "chain_main.c"), *sources, "-lm", "-o", str(exe)], check=True)
    out = subprocess.run([str(exe), str(tmp_path / "settings.txt")], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr  # no signal, no refusal
    lines = out.stdout.splitlines()
    rows = np.array([[float(x) for x in line.split()] for line in lines[:len(t)]])
    for k in range(len(t)):
        py.sample(float(t[k]), None, None, readings[k])
        scale = np.abs(py.command).max()
        assert np.abs(rows[k, 1:] - py.command).max() <= 1e-12 * scale, k
    misuse = dict(line.split()[1:] for line in lines[len(t):])
    assert misuse == {"nan": "-3", "time": "-3", "stroke": "-4", "null": "-2", "never": "-1",
                      "zero": "-1", "free": "0", "freed": "-1", "freed_state": "-1",
                      "free_again": "-1", "new_null": "-2"}


def test_the_python_face_refuses_misuse_without_a_crash():
    """Every refusal is an exception; the process exits normally (no signal)."""
    script = textwrap.dedent("""
        import numpy as np
        from crusher_pin import _compiled as c
        calls = [lambda: c.chain_step(12345, 0.0, np.zeros(6), np.zeros(6)),
                 lambda: c.chain_step(0, 0.0, np.zeros(6), np.zeros(6)),
                 lambda: c.chain_free(-3),
                 lambda: c.chain_state(7, np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(6)),
                 lambda: c.chain_step(1, 0.0, np.zeros(5), np.zeros(6)),
                 lambda: c.chain_step(1, 0.0, np.zeros(6, dtype=np.float32), np.zeros(6)),
                 lambda: c.chain_new(1.0, 9, np.zeros(3), np.zeros(48), 0.3, 0.4,
                                     np.zeros(11), np.zeros(6), 0, 0, np.eye(3), np.zeros(3),
                                     np.zeros(3), np.zeros(3), None, 0.0, 0.0, np.zeros(6),
                                     np.zeros(6), False),
                 lambda: c.chain_new(1.0, 2, np.zeros(3), np.zeros(47), 0.3, 0.4,
                                     np.zeros(11), np.zeros(6), 0, 0, np.eye(3), np.zeros(3),
                                     np.zeros(3), np.zeros(3), None, 0.0, 0.0, np.zeros(6),
                                     np.zeros(6), False)]
        for f in calls:
            try:
                f()
            except (ValueError, TypeError) as exc:
                print(type(exc).__name__, str(exc).split(":")[0])
            else:
                print("accepted")
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert len(lines) == 8 and "accepted" not in lines, lines
    assert lines[0] == "ValueError compiled controller"
    assert lines[4] == "ValueError readings" and lines[5].startswith("TypeError")
