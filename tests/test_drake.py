"""The Drake export: Drake's parser loads the checked-in file (6 ball constraints, 6
actuators), the inverse-dynamics forces hold Drake's mantle still, both engines start from
the same state, and without Drake the export still writes the file and says so."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from crusher_pin.cli import main
from crusher_pin.machine.drake import DRAKE_NAME
from crusher_pin.machine.files import REPO_DIR

pytest.importorskip("pydrake", reason="Drake is the [drake] extra (in [test]); not installed here")

from crusher_pin.sim.drake_plant import DrakePlant, parse, simulate_drake  # noqa: E402


def test_drake_parses_the_checked_in_file():
    plant = parse(REPO_DIR / DRAKE_NAME)
    assert (plant.num_constraints(), plant.num_actuators()) == (6, 6)
    assert (plant.num_positions(), plant.num_velocities()) == (25, 24)
    for i in range(1, 7):
        act = plant.GetJointActuatorByName(f"leg{i}")
        assert act.joint().name() == f"leg{i}_actuator" and act.effort_limit() == 10000.0


def test_the_inverse_dynamics_forces_hold_drakes_mantle_still(crusher):
    plant = DrakePlant(crusher, timestep=1e-4)
    X = crusher.params.home_pose + np.array([0.01, -0.005, 0.01, 0.02, 0.01, -0.03])
    plant.set_state(X, np.zeros(6))
    Xs, Xds = plant.task_state()
    assert np.abs(Xs - X).max() < 1e-14 and np.abs(Xds).max() < 1e-14
    assert plant.loop_violation() < 1e-11
    tau = crusher.inverse_dynamics(X, np.zeros(6), np.zeros(6))
    for _ in range(2000):  # 0.2 s
        plant.step(tau)
    Xk, Xdk = plant.task_state()
    assert np.abs(Xk[:3] - X[:3]).max() < 1e-6 and np.abs(Xk[3:] - X[3:]).max() < 1e-5
    assert plant.loop_violation() < 1e-7


def test_ctc_on_drake_tracks_as_on_ours(crusher):
    import crusher_pin as cp
    from crusher_pin.sim.result import ENGINE_AGREEMENT

    # at 0.2 ms, the largest step that keeps the agreement (validation/drake_crosscheck.py)
    dk = simulate_drake(DrakePlant(crusher, timestep=2e-4), controller="ctc",
                        scenario="disturbed", duration=1.2)
    ours = cp.simulate("ctc", "disturbed", 1.2, crusher=crusher)
    assert dk.deviations(ours, t_from=1.0, tolerance=ENGINE_AGREEMENT) == []
    assert dk.max_loop_drift < 1e-6


def test_without_drake_the_export_still_writes_and_says_so(capsys, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "pydrake", None)  # `import pydrake` now fails
    assert main(["export", "--format", "drake", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert (tmp_path / DRAKE_NAME).is_file() and "checking it needs Drake" in out


def test_the_digital_chain_runs_on_drake_as_on_ours(crusher):
    """ADRC sampled at 2 kHz on 1 µm encoders with one sample of delay and the soft start, on
    Drake's plant at 0.1 ms: its RMS errors within the engines' criterion of ours."""
    import crusher_pin as cp
    from crusher_pin.sim.result import ENGINE_AGREEMENT

    kw = dict(controller="adrc", scenario="disturbed", duration=1.2, dt=5e-3,
              control_rate=2000.0, sensing="encoders", control_delay=1, soft_start=0.5)
    dk = simulate_drake(DrakePlant(crusher, timestep=1e-4), **kw)
    ours = cp.simulate(crusher=crusher, **kw)
    # one loop, one schedule: t = 0 … 1.2 s on both engines
    assert dk.meta["control_samples"] == ours.meta["control_samples"] == 2401
    assert dk.meta["engine"] == "drake" and ours.meta["engine"] == "pinocchio"
    assert dk.tau_cmd is not None and dk.X_hat is not None
    rms = [d for d in dk.deviations(ours, t_from=1.0, tolerance=ENGINE_AGREEMENT)
           if d.split()[1] == "rms"]
    assert rms == []  # (the maxima of these sub-µm, quantisation-driven errors are not)


def test_a_control_period_that_is_not_whole_drake_steps_is_refused(crusher):
    from crusher_pin.errors import CrusherError

    with pytest.raises(CrusherError, match="not a whole number of Drake steps"):
        simulate_drake(DrakePlant(crusher, timestep=3e-4), controller="adrc", duration=0.3,
                       dt=3e-3, control_rate=2000.0)


def test_sap_regularisation_and_velocity_level_loops_explain_drakes_one_step_acceleration(
        crusher, monkeypatch):
    """Drake's one-step acceleration differs from ours by ~1e-3; a model of SAP's step (the
    near-rigid regularisation of the ball constraints, the loops at the velocity level)
    written with Pinocchio's terms gives Drake's to ~1e-6 at 1 µs steps, at rest and moving."""
    from .scripts import ROOT, validation_script

    monkeypatch.syspath_prepend(str(ROOT / "validation"))  # its sibling scripts
    check = validation_script("drake_crosscheck")
    random_states = validation_script("mujoco_crosscheck").random_states

    h = 1e-6
    plant = DrakePlant(crusher, timestep=h)
    for X, Xd, tau in random_states(crusher, 4, seed=5):
        for V in (0 * Xd, Xd):
            plant.set_state(X, V)
            plant.step(tau)
            got = (plant.task_state()[1] - V) / h
            scale = np.abs(got).max()
            model = check.sap_step_acceleration(crusher, X, V, tau)
            assert np.abs(model - got).max() < 1e-5 * scale
            assert np.abs(crusher.forward_dynamics(X, V, tau) - got).max() > 1e-5 * scale
