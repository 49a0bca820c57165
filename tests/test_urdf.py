"""The checked-in URDF is the generator's output, loads everywhere, and its inertias are valid."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from crusher_pin import urdf as command
from crusher_pin.machine import generated as gen
from crusher_pin.machine.files import REPO_DIR, URDF_NAME
from crusher_pin.machine.model import DEFAULT_URDF


def test_checked_in_urdf_matches_generator():
    assert gen.stale_files(REPO_DIR) == [], "run `python -m crusher_pin.urdf`"
    assert command.main(["--check"]) == 0


def test_check_mode_detects_a_stale_file(tmp_path):
    gen.write(tmp_path)
    assert command.main(["--check", "--dir", str(tmp_path)]) == 0
    path = tmp_path / URDF_NAME
    path.write_text(path.read_text().replace('value="182"', 'value="181"'))
    assert gen.stale_files(tmp_path) == [URDF_NAME]
    assert command.main(["--check", "--dir", str(tmp_path)]) == 1


def _nudged(value, rng: np.random.Generator, ulps: int):
    """``value`` (a float or nested tuples of floats) moved by up to ``ulps`` units in the last
    place each: the noise another CPU's or BLAS's arithmetic leaves in what it computes."""
    if isinstance(value, float) and value != 0.0:  # a zero parameter stays exact
        return float(value + rng.integers(-ulps, ulps + 1) * np.spacing(value))
    if isinstance(value, tuple):
        return tuple(_nudged(v, rng, ulps) for v in value)
    return value


@pytest.mark.parametrize("seed", range(6))
def test_last_bit_noise_in_the_inputs_changes_no_written_digit(params, seed):
    """Every input nudged by a few ulps: the URDF, the MJCF and the meshes are the same bytes
    (so another machine's arithmetic writes the checked-in files; STYLE item 18)."""
    rng = np.random.default_rng(seed)
    nudged = dataclasses.replace(params, **{f.name: _nudged(getattr(params, f.name), rng, 4)
                                            for f in dataclasses.fields(params)})
    assert nudged != params  # the inputs did move
    ours, theirs = gen.generated_files(params), gen.generated_files(nudged)
    assert [k for k in ours if ours[k] != theirs[k]] == []


def test_loads_in_pinocchio_with_visuals():
    model = pin.buildModelFromUrdf(str(DEFAULT_URDF))
    assert (model.nq, model.nv) == (25, 24)
    assert model.joints[model.getJointId("mantle_joint")].shortname() == "JointModelFreeFlyer"
    for i in range(1, 7):
        j = model.getJointId(f"leg{i}_actuator")
        assert model.joints[j].shortname() == "JointModelPZ"
        assert model.lowerPositionLimit[model.idx_qs[j]] == pytest.approx(0.305)
        assert model.upperPositionLimit[model.idx_qs[j]] == pytest.approx(0.405)
        assert model.effortLimit[model.idx_vs[j]] == pytest.approx(10000.0)
    visual = pin.buildGeomFromUrdf(model, str(DEFAULT_URDF), pin.GeometryType.VISUAL,
                                   package_dirs=[str(DEFAULT_URDF.parent)])
    meshes = [g.meshPath for g in visual.geometryObjects if g.meshPath.endswith(".obj")]
    assert len(meshes) == 2  # the mantle cone and the concave bowl
    assert visual.ngeoms == 2 + 1 + 12  # + base ring + cylinder and rod per leg


def test_loads_in_yourdfpy():
    robot = yourdfpy.URDF.load(str(DEFAULT_URDF), load_meshes=False)
    assert {"base", "mantle"} <= set(robot.link_map)
    assert robot.joint_map["mantle_joint"].type == "floating"
    assert len([j for j in robot.joint_map.values() if j.type == "prismatic"]) == 6


def test_loop_joints_declared(params):
    text = DEFAULT_URDF.read_text()
    assert text.count('<loop_joint name="leg') == 6
    assert 'type="spherical"' in text


def _inertia_problems(name, inertial) -> list[str]:
    m, inertia = inertial.mass, inertial.inertia
    problems = []
    if not (np.isfinite(m) and m >= 0):
        problems.append(f"{name}: mass {m}")
    if not np.all(np.isfinite(inertia)):
        problems.append(f"{name}: inertia not finite")
        return problems
    if not np.allclose(inertia, inertia.T, atol=1e-15):
        problems.append(f"{name}: inertia not symmetric")
    ev = np.linalg.eigvalsh(inertia)
    if ev.min() < -1e-12:
        problems.append(f"{name}: inertia not positive semidefinite {ev}")
    a, b, c = ev
    if a + b < c - 1e-12:
        problems.append(f"{name}: principal moments {ev} violate the triangle inequality")
    return problems


def test_every_link_inertia_is_physical():
    robot = yourdfpy.URDF.load(str(DEFAULT_URDF), load_meshes=False)
    problems = []
    for link in robot.robot.links:
        if link.inertial is not None:
            problems += _inertia_problems(link.name, link.inertial)
    assert problems == []


def test_inertia_check_reports_a_bad_link():
    class Bad:
        mass = 1.0
        inertia = np.diag([1.0, 1.0, 3.0])

    assert _inertia_problems("bad", Bad()) == [
        "bad: principal moments [1. 1. 3.] violate the triangle inequality"
    ]
