"""The MuJoCo export: the same machine as the URDF, its dynamics checked by a peer engine."""

from __future__ import annotations

import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin.cli import main
from crusher_pin.machine import mjcf, model_text
from crusher_pin.machine.files import REPO_DIR as REPO_URDF_DIR
from crusher_pin.machine.files import URDF_NAME
from crusher_pin.sim.result import ENGINE_AGREEMENT

from .scripts import validation_script

mujoco = pytest.importorskip("mujoco", reason="MuJoCo is the [mujoco] extra (in [test])")
from crusher_pin.sim.mujoco_plant import MujocoPlant, simulate_mujoco  # noqa: E402


def _crosscheck():
    return validation_script("mujoco_crosscheck")


@pytest.fixture(scope="module")
def plant(crusher):
    return MujocoPlant(crusher)


def _names(m, kind, n):
    return [mujoco.mj_id2name(m, kind, i) for i in range(n)]


def test_the_checked_in_mjcf_loads_with_the_urdfs_tree(crusher):
    m = mujoco.MjModel.from_xml_path(str(REPO_URDF_DIR / mjcf.MJCF_NAME))
    urdf = ET.parse(REPO_URDF_DIR / URDF_NAME).getroot()
    links = {ln.get("name") for ln in urdf.findall("link")}
    assert links <= set(_names(m, mujoco.mjtObj.mjOBJ_BODY, m.nbody))
    kinds = {"revolute": mujoco.mjtJoint.mjJNT_HINGE, "prismatic": mujoco.mjtJoint.mjJNT_SLIDE,
             "floating": mujoco.mjtJoint.mjJNT_FREE}
    for j in urdf.findall("joint"):
        k = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j.get("name"))
        assert k >= 0 and m.jnt_type[k] == kinds[j.get("type")], j.get("name")
        parent = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.body_parentid[m.jnt_bodyid[k]])
        child = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.jnt_bodyid[k])
        assert child == j.find("child").get("link")
        if j.get("type") != "floating":  # MuJoCo's free joints sit on top-level bodies
            assert parent == j.find("parent").get("link")
            lim = j.find("limit")
            assert m.jnt_limited[k]
            assert m.jnt_range[k] == pytest.approx([float(lim.get("lower")),
                                                    float(lim.get("upper"))], abs=1e-15)
    assert (m.nq, m.nv, m.nu, m.neq) == (crusher.model.nq, crusher.model.nv, 6, 6)
    assert np.all(m.actuator_forcerange == [[-crusher.params.effort_limit,
                                             crusher.params.effort_limit]] * 6)
    assert np.all(m.actuator_gear[:, 0] == 1.0)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)  # qpos0 is the closed home configuration, to the file's digits:
    # b_i, a_i, l0 and the hinge angles are written to 12 significant digits (each within
    # 5e-13 of the exact value on this sub-metre machine), so the chain closes to 4 × 5e-13
    assert np.abs(d.efc_pos[:18]).max() < 4 * 0.5 * 10.0 ** (1 - model_text.SIGNIFICANT)
    assert m.cam(0).name == "machine"


def test_masses_and_centres_of_mass_match_pinocchio(crusher, plant):
    m = plant.model
    for j in range(1, crusher.model.njoints):
        body = m.jnt_bodyid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT,
                                              crusher.model.names[j])]
        inertia = crusher.model.inertias[j]
        assert m.body_mass[body] == pytest.approx(max(inertia.mass, mjcf.REGULARISING_MASS),
                                                  rel=1e-15, abs=0)
        if inertia.mass > 0:
            assert m.body_ipos[body] == pytest.approx(inertia.lever, abs=1e-15)
    assert m.body_mass.sum() == pytest.approx(
        crusher.params.mantle_mass + 6 * (crusher.params.cylinder_mass + crusher.params.rod_mass)
        + 6 * mjcf.REGULARISING_MASS, rel=1e-14)


def test_regularising_inertia_changes_the_task_mass_matrix_by_under_1e_6(crusher):
    res = _crosscheck().regularisation_effect(crusher, 10, 3)
    assert res["max_relative_change"] <= 1e-6
    assert mjcf.REGULARISING_MASS >= 1e-15 and mjcf.REGULARISING_INERTIA >= 1e-15  # mjMINVAL


def test_mujoco_accelerations_agree_in_the_hard_loop_limit(crusher, plant):
    cc = _crosscheck()
    res = cc.accelerations(crusher, plant, cc.random_states(crusher, 12, 5))
    rows = {r["impedance"]: r["max_relative"] for r in res["rows"]}
    assert rows[0.9999] < 1e-3  # MuJoCo's softest-possible loops: the softness itself
    assert 5 < rows[0.999] / rows[0.9999] < 20  # linear in 1 - d
    assert res["hard_limit"]["max_relative"] < 1e-6  # measured 2e-9 over 200 states


def test_static_forces_hold_the_mujoco_mantle(crusher, plant):
    X = crusher.params.home_pose + np.array([0.01, -0.005, 0.01, 0.02, 0.01, -0.03])
    tau = crusher.inverse_dynamics(X, np.zeros(6), np.zeros(6))
    plant.set_state(X, np.zeros(6))
    plant.apply(tau)
    for _ in range(int(0.2 / plant.timestep)):
        mujoco.mj_step(plant.model, plant.data)
    Xk, Xdk = plant.task_state()
    assert np.abs(Xk - X).max() < 1e-8 and np.abs(Xdk).max() < 1e-7
    assert plant.loop_violation() < 1e-9


def test_state_mapping_round_trips(crusher, plant, rng):
    X = crusher.sample_poses(1, rng)[0]
    Xd = rng.uniform(-0.1, 0.1, 6)
    plant.set_state(X, Xd)
    Xm, Xdm = plant.task_state()
    assert np.abs(Xm - X).max() < 1e-14 and np.abs(Xdm - Xd).max() < 1e-14
    assert plant.loop_violation() < 1e-15
    mujoco.mj_forward(plant.model, plant.data)
    nefc = 18
    assert np.abs(plant.data.efc_vel[:nefc]).max() < 1e-14  # consistent velocities


@pytest.mark.parametrize("controller", ["ctc", "robust"])
def test_both_controllers_track_on_the_mujoco_plant_as_on_ours(crusher, controller):
    mj_run = simulate_mujoco(MujocoPlant(crusher), controller=controller, duration=0.3)
    pin_run = cp.simulate(controller, duration=0.3, crusher=crusher)
    assert mj_run.deviations(pin_run, t_from=0.15, tolerance=ENGINE_AGREEMENT) == []
    assert mj_run.max_loop_drift < 1e-8


def test_simulate_mujoco_refuses_an_unknown_setting(crusher):
    with pytest.raises(cp.CrusherError, match="unknown simulation setting.*controler"):
        simulate_mujoco(MujocoPlant(crusher), controler="ctc")


def test_simulate_mujoco_refuses_a_recording_interval_off_the_step(crusher):
    plant = MujocoPlant(crusher)
    plant.model.opt.timestep = 3e-4
    with pytest.raises(cp.CrusherError, match="whole number of MuJoCo steps of 0.0003 s"):
        simulate_mujoco(plant, duration=0.01, dt=5e-3)


def test_export_writes_a_model_mujoco_loads(capsys, tmp_path):
    out = tmp_path / "m" / "crusher.xml"
    assert main(["export", "--format", "mjcf", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "checked: MuJoCo" in text and "6 loop equalities" in text
    assert (out.parent / "meshes" / "mantle.obj").is_file()
    assert mujoco.MjModel.from_xml_path(str(out)).neq == 6
    urdf = tmp_path / "u" / "crusher.urdf"
    assert main(["export", "--format", "urdf", "--out", str(urdf)]) == 0
    assert cp.load(urdf, with_visuals=False).model.nq == 25


def test_export_without_mujoco_still_writes_and_says_what_checking_needs(capsys, tmp_path,
                                                                         monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco -> ImportError
    out = tmp_path / "crusher.xml"
    assert main(["export", "--out", str(out)]) == 0
    assert out.read_text() == mjcf.generate_mjcf()
    assert 'pip install -e ".[mujoco]"' in capsys.readouterr().out


@pytest.mark.parametrize("fmt, name", [("mjcf", "robotic_crusher.xml"),
                                       ("urdf", "robotic_crusher.urdf")])
def test_export_into_a_folder_existing_or_not(tmp_path, fmt, name):
    for folder in (tmp_path, tmp_path / "new" / "dir"):
        assert main(["export", "--format", fmt, "--out", str(folder)]) == 0
        assert (folder / name).is_file() and (folder / "meshes" / "mantle.obj").is_file()


@pytest.mark.parametrize("argv, match", [
    (["--format", "sdf", "--out", "x.sdf"], "invalid choice: 'sdf'"),
    (["--out", "{tmp}/file.txt/crusher.xml"], "is a file, not a folder"),
    (["--out", "/proc/crusher.xml"], "cannot write /proc/"),  # its meshes, written first
])
def test_export_bad_input_is_one_line(capsys, tmp_path, argv, match):
    (tmp_path / "file.txt").write_text("x")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert main(["export", *argv]) == 2
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("crusher-pin: error: ") and match in err, err
    assert not list(tmp_path.glob("**/.*tmp*"))


def test_the_robust_law_runs_at_a_millisecond_step_with_its_feedback_in_mujoco(crusher):
    """feedback="implicit": the law's velocity tangent is handed to MuJoCo's implicit
    integrator, so a 1 ms step (50 × the explicit limit) stays free of chatter; the same
    step with the feedback outside MuJoCo does not."""
    from crusher_pin.sim.mujoco_plant import MujocoPlant, simulate_mujoco

    plant = MujocoPlant(crusher, timestep=1e-3, feedback=True)
    r = simulate_mujoco(plant, controller="robust", scenario="disturbed", duration=1.2,
                        dt=1e-3, feedback="implicit")
    m = r.metrics(0.6)
    assert m["x"]["rms"] < 2e-5 and m["alpha"]["rms"] < 5e-5  # tracks, to micrometres
    lo, hi = m["force_range"]
    assert -100 < lo and hi < 1200  # the steady forces, not a chattering ±kN
    plain = MujocoPlant(crusher, timestep=1e-3)
    try:
        bad = simulate_mujoco(plain, controller="robust", scenario="disturbed", duration=1.2,
                              dt=1e-3)
        chatter = np.ptp(bad.tau[bad.t >= 0.6]) > 5 * (hi - lo)
    except cp.CrusherError:  # diverged
        chatter = True
    assert chatter
    with pytest.raises(cp.CrusherError, match="needs the feedback actuators"):
        simulate_mujoco(plain, controller="robust", duration=0.01, dt=1e-3, feedback="implicit")
    with pytest.raises(cp.CrusherError, match="feedback = 'sideways'"):
        simulate_mujoco(plant, controller="robust", duration=0.01, dt=1e-3, feedback="sideways")


def test_the_stroke_limits_are_as_stiff_as_the_loops(crusher):
    """An unpowered mantle falls onto the legs' stroke limits: they hold within a millimetre
    (MuJoCo's default limit softness let a leg overrun by 41 mm)."""
    from crusher_pin.sim.mujoco_plant import MujocoPlant

    plant = MujocoPlant(crusher, timestep=1e-4)
    plant.set_state(crusher.params.home_pose, np.zeros(6))
    lq = [plant._mj_q[3 * i + 2] for i in range(6)]
    low = np.inf
    for _ in range(5000):
        plant.step(np.zeros(6))
        low = min(low, float(plant.data.qpos[lq].min()))
    assert low > crusher.params.stroke_min - 1e-3
    assert low < crusher.params.stroke_min + 1e-3  # it did reach the limit
