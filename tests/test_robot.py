"""crusher_pin.robot(): the crusher as a pin.RobotWrapper, and the package carrying the machine."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

import crusher_pin as cp
from crusher_pin.machine.files import MJCF_NAME, URDF_NAME, machine_dir

from .scripts import ROOT


@pytest.fixture(scope="module")
def r():
    return cp.robot()


def test_the_wrapper_has_what_example_robot_data_gives_and_the_loops(r, crusher):
    assert isinstance(r, pin.RobotWrapper)
    assert (r.model.nq, r.model.nv) == (25, 24)
    assert r.collision_model.ngeoms == 14  # 6 cylinders, 6 rods, the mantle, the concave
    assert r.visual_model.ngeoms >= 14
    assert len(r.constraint_models) == 6
    # q0 is the closed home configuration, not pin.neutral (which leaves the loops open)
    assert np.abs(crusher.chain.loop_residuals(r.q0)).max() < 1e-12
    assert np.abs(crusher.chain.loop_residuals(pin.neutral(r.model))).max() > 0.1


def test_constraint_dynamics_on_the_wrapper_is_the_crushers(r, crusher):
    """pin.constraintDynamics with the wrapper's loop models gives the mantle the acceleration
    Crusher.forward_dynamics gives (unpowered legs, at rest at home)."""
    datas = pin.StdVec_RigidConstraintData()
    for cm in r.constraint_models:
        datas.append(cm.createData())
    pin.initConstraintDynamics(r.model, r.data, r.constraint_models, datas)
    zero = np.zeros(r.model.nv)
    a = pin.constraintDynamics(r.model, r.data, r.q0, zero, zero, r.constraint_models, datas)
    j = r.model.joints[r.model.getJointId("mantle_joint")]
    X = crusher.params.home_pose
    expected = crusher.forward_dynamics(X, np.zeros(6), np.zeros(6))
    assert a[j.idx_v:j.idx_v + 3] == pytest.approx(expected[:3], abs=1e-10)


def test_the_collision_model_measures_the_gap_between_the_liners(r, params):
    gdata = pin.GeometryData(r.collision_model)
    pin.computeDistances(r.model, r.data, r.collision_model, gdata, r.q0)
    d = gdata.distanceResults[0].min_distance
    # the Euclidean distance between the liners is at most the gap along the mantle normal,
    # and of its size (both surfaces are the parameter file's profiles)
    gap = params.chamber.gap(params.home_pose)[0].min()
    assert 0.5 * gap < d <= gap + 1e-3


def test_the_build_puts_the_machine_into_the_package(tmp_path):
    """setup.py's build_py copies urdf/ into crusher_pin/data/urdf/ of the build: the wheel
    carries the URDF, the MJCF and the meshes (the repository keeps one copy)."""
    proc = subprocess.run([sys.executable, "setup.py", "-q", "build_py", "--build-lib",
                           str(tmp_path)], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    data = tmp_path / "crusher_pin" / "data" / "urdf"
    for rel in (URDF_NAME, MJCF_NAME, "meshes/mantle.obj", "meshes/concave.obj"):
        assert (data / rel).read_bytes() == (machine_dir() / rel).read_bytes()
    assert (tmp_path / "crusher_pin" / "py.typed").is_file()
    assert (tmp_path / "crusher_pin" / "data" / "studies" / "crushing_production.toml").is_file()
    # every sub-package, none forgotten: each source folder is in the build
    src = [d.relative_to(ROOT) for d in (ROOT / "crusher_pin").rglob("__init__.py")]
    assert len(src) >= 10 and all((tmp_path / d).is_file() for d in src), src
