"""Engine II: dense output, the compiled whole-step engine against the Python stepping, the
held-force plant between control samples, and the tolerance's bounds."""

from __future__ import annotations

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin.cli import main
from crusher_pin.errors import ConfigurationError, CrusherError
from crusher_pin.sim import closed_loop
from crusher_pin.sim.integrators import DenseOutput, make_integrator
from tests.test_integrators import Oscillator


def test_dense_output_steps_do_not_depend_on_the_instants_read():
    # the steps run past the instants asked for: reading 10 or 370 instants takes the same
    # steps, and the interpolated states match the closed form to the scheme's accuracy
    counts, worst = [], []
    for n in (10, 370):
        osc = Oscillator()
        integ = make_integrator("imex3", 0.05, 1e-9)
        dense = DenseOutput(integ, osc, 0.0, np.array([1.0, 0.0]))
        ts = np.linspace(0.0, 0.37, n + 1)[1:]
        err = [abs(dense.state_at(t)[0] - osc.exact(t)) for t in ts]
        counts.append(integ.stats.steps)
        worst.append(max(err))
    assert counts[0] == counts[1]
    assert max(worst) < 1e-7
    # and not the steps of landing on every instant: those are more
    landing = make_integrator("imex3", 0.05, 1e-9)
    y, osc = np.array([1.0, 0.0]), Oscillator()
    for k in range(370):
        y = landing.advance(osc, k * 0.001, y, (k + 1) * 0.001)
    assert landing.stats.steps > counts[0]


def test_dense_output_interpolates_the_companion_linearly():
    osc = Oscillator()
    dense = DenseOutput(make_integrator("imex3", 0.05, 1e-9), osc, 0.0, np.array([1.0, 0.0]),
                        companion=lambda t, y: np.array([t]))
    dense.state_at(0.123)
    assert dense.companion_at(0.123)[0] == pytest.approx(0.123, abs=1e-12)


def _run(crusher, fuse: bool, backend: str = "auto", scenario: str = "disturbed",
         controller: str = "robust", duration: float = 0.4):
    original = closed_loop.ClosedLoop.__init__

    def init(self, *args, **kwargs):
        original(self, *args, **{**kwargs, "fuse": fuse})

    closed_loop.ClosedLoop.__init__ = init
    try:
        return cp.simulate(controller, scenario, duration, crusher=crusher, backend=backend)
    finally:
        closed_loop.ClosedLoop.__init__ = original


@pytest.mark.parametrize("controller, scenario", [("robust", "disturbed"), ("ctc", "crushing")])
def test_the_compiled_engine_takes_the_python_steps(crusher, controller, scenario):
    # the same steps, evaluations and Newton iterations, and the same numbers: the Python
    # stepping (compiled stages) and the pure-NumPy path are the reference
    fused = _run(crusher, True, controller=controller, scenario=scenario)
    stepped = _run(crusher, False, controller=controller, scenario=scenario)
    assert fused.meta["plant_evaluations"] > stepped.meta["steps"] > 0
    for key in ("steps", "rejected_steps", "plant_evaluations", "newton_iterations"):
        assert fused.meta[key] == stepped.meta[key], key
    for name in ("X", "Xd", "leg_lengths", "leg_rates", "loop_residual"):
        np.testing.assert_allclose(getattr(fused, name), getattr(stepped, name), rtol=0,
                                   atol=1e-12, err_msg=name)
    for name in ("external_load", "material_load"):
        np.testing.assert_allclose(getattr(fused, name), getattr(stepped, name), rtol=1e-12,
                                   atol=1e-12, err_msg=name)
    np.testing.assert_allclose(fused.tau, stepped.tau, rtol=0, atol=1e-7)
    assert abs(fused.energy - stepped.energy).max() < 1e-9


def test_the_numpy_path_agrees_with_the_compiled_engine(crusher):
    fused = _run(crusher, True, duration=0.15)
    numpy = _run(crusher, False, backend="numpy", duration=0.15)
    assert fused.meta["steps"] == numpy.meta["steps"]
    np.testing.assert_allclose(fused.X, numpy.X, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fused.tau, numpy.tau, rtol=0, atol=1e-7)


def test_held_forces_match_a_fine_rk4_reference(crusher):
    # ADRC sampled at 2 kHz on the exact state: one plant evaluation per 1 ms step (two
    # samples) against RK4 at 0.1 ms (five steps per sample); agreement within the engine's
    # convergence criterion (measured: the RMS errors agree to 4 digits)
    kw = dict(control_rate=2000.0, crusher=crusher)
    held = cp.simulate("adrc", "disturbed", 1.2, **kw)
    ref = cp.simulate("adrc", "disturbed", 1.2, dt=1e-4, integrator="rk4", record_every=50,
                      **kw)
    assert held.meta["plant_evaluations"] <= 1.1 * 1.2 / 1e-3  # mostly 1 ms steps
    assert held.deviations(ref) == []
    # what a step leaves the legs off their loops (re-closed after it): 8e-8 m in the 51 kN
    # start, 2e-10 m once tracking
    assert held.loop_drift[held.t >= 0.1].max() <= 1e-9


def test_held_steps_follow_the_error_estimate_and_end_on_sample_instants(crusher):
    # the 51 kN start of ADRC: small steps first, then the longest (1 ms: ten samples)
    r = cp.simulate("adrc", "disturbed", 0.3, control_rate=10000.0, crusher=crusher)
    assert r.meta["held_h_min"] == pytest.approx(1e-4)  # one sample: the first step
    assert r.meta["held_h_max"] == pytest.approx(1e-3)
    assert r.meta["plant_evaluations"] < 0.3 * 10000 / 5
    # below a sample period of a step, a sample is split evenly
    slow = cp.simulate("ctc", "disturbed", 0.1, control_rate=100.0, crusher=crusher)
    assert slow.meta["held_h_max"] <= 1e-3 + 1e-15
    assert slow.meta["held_steps"] >= 0.1 / 1e-3


def test_a_force_changing_inside_a_plant_step_moves_the_positions_at_once(crusher):
    # 10 kHz: ten samples share one plant evaluation; the forces of every sample act on the
    # positions inside the step. The result matches plant steps of one sample.
    from crusher_pin.sim.plants import pinocchio

    kw = dict(control_rate=10000.0, crusher=crusher)
    coarse = cp.simulate("adrc", "disturbed", 0.3, **kw)
    saved = pinocchio.HELD_STEP
    pinocchio.HELD_STEP = 1e-4
    try:
        fine = cp.simulate("adrc", "disturbed", 0.3, **kw)
    finally:
        pinocchio.HELD_STEP = saved
    assert coarse.meta["plant_evaluations"] * 5 < fine.meta["plant_evaluations"]
    late = coarse.t >= 0.1  # after the 51 kN start (2.5e-7 m apart there, held to 1e-7 a step)
    assert np.abs(coarse.X - fine.X)[late].max() < 1e-9
    assert np.abs(coarse.X - fine.X).max() < 1e-6
    assert np.abs(coarse.tau - fine.tau)[late].max() < 0.05


@pytest.mark.parametrize("value", [1e-300, 1e-13, 1e-3, 1e300])
def test_a_tolerance_the_scheme_cannot_honour_is_refused_before_any_work(value):
    with pytest.raises(ConfigurationError, match=r"outside \[1e-12, 0.0001\] m"):
        cp.SimulationConfig(tolerance=value)


def test_the_cli_refuses_an_unusable_tolerance_in_one_line(capsys):
    assert main(["simulate", "--tolerance", "1e300", "--duration", "0.01"]) != 0
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "1e+300" in err and "0.0001" in err


def _sampled(crusher, controller, compiled_held: bool, compiled_chain: bool, **settings):
    from crusher_pin.sim import held

    make, attach = held.CompiledHeldForces.make, held.CompiledHeldForces.attach
    if not compiled_held:
        held.CompiledHeldForces.make = classmethod(lambda cls, *a, **k: None)
    if not compiled_chain:
        held.CompiledHeldForces.attach = lambda self, *a, **k: False
    try:
        return cp.simulate(controller, "disturbed", 0.3, crusher=crusher, **settings)
    finally:
        held.CompiledHeldForces.make, held.CompiledHeldForces.attach = make, attach


def test_the_compiled_held_steps_are_the_python_ones(crusher):
    # ADRC (its observer keeps the chain in Python): held steps in C against held.py
    kw = dict(control_rate=10000.0, actuator_bandwidth=200.0, actuator_limits=True)
    c = _sampled(crusher, "adrc", True, False, **kw)
    p = _sampled(crusher, "adrc", False, False, **kw)
    assert c.meta["held_steps"] == p.meta["held_steps"] > 0
    assert c.meta["plant_evaluations"] == p.meta["plant_evaluations"]
    np.testing.assert_allclose(c.X, p.X, rtol=0, atol=1e-13)
    np.testing.assert_allclose(c.tau, p.tau, rtol=0, atol=1e-7)


@pytest.mark.parametrize("controller, settings", [
    ("robust", dict(control_rate=10000.0, actuator_bandwidth=200.0, actuator_limits=True,
                    control_delay=2)),
    ("ctc", dict(control_rate=100.0, control_delay=1)),  # a sample every two output steps
])
def test_the_compiled_digital_controller_is_the_python_one(crusher, controller, settings):
    c = _sampled(crusher, controller, True, True, **settings)
    p = _sampled(crusher, controller, True, False, **settings)
    assert c.meta["control_samples"] == p.meta["control_samples"] > 0
    np.testing.assert_allclose(c.X, p.X, rtol=0, atol=1e-12)
    np.testing.assert_allclose(c.X_hat, p.X_hat, rtol=0, atol=1e-12)
    # the robust law's gain turns the 1e-14 m of round-off into ~1e-6 N
    np.testing.assert_allclose(c.tau_cmd, p.tau_cmd, rtol=0, atol=1e-5)
    np.testing.assert_allclose(c.tau, p.tau, rtol=0, atol=1e-5)


def test_without_the_compiled_twins_everything_runs_and_says_so():
    # a machine without a C compiler: crusher_pin._compiled cannot be imported; the import
    # warns once and a run (continuous and sampled) still works, on the NumPy path
    import subprocess
    import sys

    code = ("import sys, warnings; sys.modules['crusher_pin._compiled'] = None\n"
            "with warnings.catch_warnings(record=True) as w:\n"
            "    warnings.simplefilter('always')\n"
            "    import crusher_pin as cp\n"
            "print(sum('compiled twins' in str(x.message) for x in w))\n"
            "r = cp.simulate('robust', 'disturbed', 0.02)\n"
            "s = cp.simulate('ctc', 'disturbed', 0.02, control_rate=1000.0)\n"
            "print(r.meta['steps'] > 0, s.meta['control_samples'])\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=600, check=True).stdout.split()
    assert out == ["1", "True", "21"]


def test_the_engine_refuses_what_would_crash_or_hang_it():
    # an engine never initialised, a held step before its reset, a NaN or negative step:
    # exceptions naming the problem, never a segfault or an endless loop
    from crusher_pin import _compiled

    e = _compiled.Engine.__new__(_compiled.Engine)
    y = np.zeros(31)
    with pytest.raises(RuntimeError, match="not initialised"):
        e.start(0.0)
    with pytest.raises(RuntimeError, match="not initialised"):
        e.held_advance(0.1, 0.0, np.zeros(6), np.zeros(6), -1.0, -1.0, y)
    with pytest.raises(RuntimeError, match="not initialised"):
        e.digital_state()


def test_a_live_engine_refuses_bad_steps_and_calls_out_of_order(crusher):
    from crusher_pin.sim.closed_loop import ClosedLoop
    from crusher_pin.sim.integrators import TABLEAUX
    from crusher_pin.sim.simulation import reference_and_controller, resolve_config

    cfg = resolve_config(None)
    traj, ctrl = reference_and_controller(cfg, crusher)
    loop = ClosedLoop(crusher, ctrl, traj)
    tab = TABLEAUX["imex3"]
    state = tuple(np.zeros(n) for n in (31, 31, 31, 36, 6, 6))
    state[0][:] = loop.state(crusher, crusher.params.home_pose, np.zeros(6))
    e = loop.compiled_engine(tab, tab.AE[-1] - tab.bE_hat, state)
    assert e.start(0.0)
    y, tau, kin = np.zeros(31), np.zeros(6), np.zeros(49)
    for h in (float("nan"), -1e-3, 0.0):
        with pytest.raises(ValueError, match="argument 2"):
            e.advance_to(0.01, h, 1e-7, 5e-3, 0.9, 2.0, 0.2, y, tau, kin)
    with pytest.raises(ValueError, match="argument 1 is nan"):
        e.advance_to(float("nan"), 1e-3, 1e-7, 5e-3, 0.9, 2.0, 0.2, y, tau, kin)
    with pytest.raises(ValueError, match="expected 31"):
        e.advance_to(0.01, 1e-3, 1e-7, 5e-3, 0.9, 2.0, 0.2, np.zeros(30), tau, kin)
    with pytest.raises(RuntimeError, match="held_reset first"):
        e.held_advance(0.1, 0.0, np.zeros(6), np.zeros(6), -1.0, -1.0, y)
    with pytest.raises(RuntimeError, match="digital_reset first"):
        e.digital_advance(0.1, 1e-3, 1, y)
    with pytest.raises(ValueError, match="pieces must be >= 1"):
        e.digital_advance(0.1, 1e-3, 0, y)
    with pytest.raises(ValueError, match="not a compiled controller"):  # never made
        e.digital_chain(63, 1, 1e-6, np.zeros(6), np.arange(6.0))
    with pytest.raises(RuntimeError, match="already initialised"):
        e.__init__(*([None] * 17))
    h, ok, _ = e.advance_to(0.01, 1e-3, 1e-7, 5e-3, 0.9, 2.0, 0.2, y, tau, kin)
    assert ok and np.isfinite(y).all() and h > 0


def _chunked(chunk: int, *args, **kwargs):
    from crusher_pin.sim import loop

    before = loop.OUTPUT_CHUNK
    loop.OUTPUT_CHUNK = chunk
    try:
        return cp.simulate(*args, **kwargs)
    finally:
        loop.OUTPUT_CHUNK = before


@pytest.mark.parametrize("controller, scenario, settings", [
    ("robust", "crushing", {}), ("ctc", "disturbed", {"record_every": 3}),
    ("robust", "nominal", {"project": False})])
def test_output_steps_in_chunks_are_the_one_at_a_time_steps_to_the_bit(crusher, controller,
                                                                        scenario, settings):
    # 250 output steps a compiled call, their checks and records on arrays, against one call
    # an output step and the loop's own checks and records
    a = _chunked(250, controller, scenario, 0.3, crusher=crusher, **settings)
    b = _chunked(0, controller, scenario, 0.3, crusher=crusher, **settings)
    for name in ("t", "X", "Xd", "tau", "leg_lengths", "loop_residual", "loop_drift", "energy",
                 "leg_rates", "external_load", "material_load"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            np.testing.assert_array_equal(x, y, err_msg=name)
    assert a.meta["plant_evaluations"] == b.meta["plant_evaluations"]
    assert a.meta["steps"] == b.meta["steps"]


def test_a_run_stopped_inside_a_chunk_stops_where_the_loop_stops(crusher, monkeypatch):
    from crusher_pin.errors import ConvergenceError
    from crusher_pin.sim.closed_loop import FusedSteps

    messages = []
    for chunk in (250, 0):  # the mantle sinks out of the stroke (a far too weak model)
        with pytest.raises(CrusherError, match="left the workspace") as info:
            _chunked(chunk, "ctc", "nominal", 2.0, crusher=crusher, mantle_factor=0.05,
                     leg_factor=0.0)
        messages.append(str(info.value))
    assert messages[0] == messages[1]
    # the engine giving up on the way to the fourth output step: the three before it are
    # checked and kept, and the error names the interval of the fourth
    states_at = FusedSteps.states_at

    def give_up(self, times):
        out = states_at(self, times[:4])
        self.failure = ConvergenceError("imex3: step size fell below 1e-12 s")
        return out

    monkeypatch.setattr(FusedSteps, "states_at", give_up)
    with pytest.raises(CrusherError, match=r"failed between t = 0\.015 s and 0\.02 s: imex3"):
        _chunked(250, "robust", "nominal", 0.1, crusher=crusher)
