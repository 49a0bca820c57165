"""The generic loop-closure loader: crusher, a four-bar, an open chain, malformed files."""

from __future__ import annotations

import shutil
from importlib.metadata import files
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import crusher_pin as cp
from crusher_pin.errors import URDFError
from crusher_pin.machine.model import DEFAULT_URDF

DATA = Path(__file__).with_name("data")


def robot_file(name: str) -> Path:
    """A URDF shipped by the example-robot-data package."""
    for f in files("example-robot-data") or []:
        if f.name == name:
            return Path(f.locate()).resolve()
    pytest.skip(f"{name} not found in example-robot-data")


def test_crusher_loops_map_to_rod_and_mantle_joints(crusher):
    m = crusher.model
    for i, lj in enumerate(crusher.chain.loops, start=1):
        assert lj.name == f"leg{i}_top"
        assert m.names[lj.joint1] == f"leg{i}_actuator"
        assert m.names[lj.joint2] == "mantle_joint"
    assert len(crusher.chain.rigid_models) == len(crusher.chain.anchor_models) == 6


def test_four_bar_loads_and_assembles():
    chain = cp.load_closed_chain(DATA / "four_bar.urdf")
    assert chain.model.nv == 3 and len(chain.loops) == 1
    # the tip link is merged into the coupler by a fixed joint: its offset is kept
    assert chain.loops[0].placement1.translation == pytest.approx([0.3, 0.0, 0.0])
    q0 = np.array([1.0, -0.9, 1.9])  # crank at 1 rad, others roughly right
    q = chain.assemble(q0)
    assert np.abs(chain.loop_residuals(q)).max() <= 1e-12
    pin.framesForwardKinematics(chain.model, chain.data, q)
    tip = chain.data.oMf[chain.model.getFrameId("coupler_tip")].translation
    assert np.linalg.norm(tip - [0.3, 0.0, 0.0]) == pytest.approx(0.25, abs=1e-12)


def test_open_chain_matches_pinocchio_parser():
    path = robot_file("ur5_robot.urdf")
    chain = cp.load_closed_chain(path)
    ref = pin.buildModelFromUrdf(str(path))
    assert chain.loops == []
    assert (chain.model.nq, chain.model.nv, list(chain.model.names)) == (ref.nq, ref.nv,
                                                                          list(ref.names))
    for a, b in zip(chain.model.inertias, ref.inertias):
        assert a.isApprox(b)
    q = pin.randomConfiguration(ref)
    np.testing.assert_allclose(pin.crba(chain.model, chain.data, q),
                               pin.crba(ref, ref.createData(), q), rtol=1e-14, atol=1e-14)


def _with_loop(tmp_path, loop_xml: str) -> Path:
    text = (DATA / "four_bar.urdf").read_text()
    start, end = text.index("<loop_joint"), text.index("</robot>")
    path = tmp_path / "bad.urdf"
    path.write_text(text[:start] + loop_xml + "\n" + text[end:])
    return path


GOOD_ENDS = '<link1 link="coupler_tip"/><link2 link="rocker" xyz="0.25 0 0"/>'


@pytest.mark.parametrize(
    ("loop", "match"),
    [
        (f'<loop_joint type="spherical">{GOOD_ENDS}</loop_joint>', "number 1 has no name"),
        (f'<loop_joint name="x">{GOOD_ENDS}</loop_joint>', "'x'.*missing type attribute"),
        (f'<loop_joint name="x" type="revolute">{GOOD_ENDS}</loop_joint>',
         "'x'.*unsupported type 'revolute'"),
        ('<loop_joint name="x" type="spherical"><link1 link="nowhere"/>'
         '<link2 link="rocker"/></loop_joint>', "'x'.*<link1> names unknown link 'nowhere'"),
        ('<loop_joint name="x" type="spherical"><link1 link="crank"/></loop_joint>',
         "'x'.*missing <link2> element"),
        ('<loop_joint name="x" type="spherical"><link1/><link2 link="rocker"/></loop_joint>',
         "'x'.*<link1> has no link attribute"),
        ('<loop_joint name="x" type="spherical"><link1 link="crank" xyz="0 a 0"/>'
         '<link2 link="rocker"/></loop_joint>', "'x'.*<link1> xyz: '0 a 0' is not three"),
        (f'<loop_joint name="x" type="spherical">{GOOD_ENDS}</loop_joint>'
         f'<loop_joint name="x" type="spherical">{GOOD_ENDS}</loop_joint>',
         "'x'.*duplicate loop joint name"),
        ('<loop_joint name="x" type="spherical"><link1 link="coupler"/>'
         '<link2 link="coupler_tip"/></loop_joint>', "move with the same joint"),
    ],
)
def test_malformed_loop_joint_is_named(tmp_path, loop, match):
    with pytest.raises(URDFError, match=match):
        cp.load_closed_chain(_with_loop(tmp_path, loop))


def test_malformed_xml_and_missing_file(tmp_path):
    bad = tmp_path / "broken.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(cp.CrusherError):
        cp.load_closed_chain(bad)
    with pytest.raises(URDFError, match="URDF file not found"):
        cp.load_closed_chain(tmp_path / "absent.urdf")


def test_crusher_urdf_must_agree_with_parameters(params):
    with pytest.raises(URDFError, match="mantle mass differs from the parameter file by 32 kg"):
        cp.load(DEFAULT_URDF, params=params.replace(mantle_mass=150.0), with_visuals=False)


def _edited_urdf(tmp_path, old, new):
    text = DEFAULT_URDF.read_text()
    assert old in text
    shutil.copytree(DEFAULT_URDF.parent / "meshes", tmp_path / "meshes")
    path = tmp_path / "edited.urdf"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize(("old", "new", "match"), [
    ('<link1 link="leg1_rod" xyz="0 0 0"', '<link1 link="leg1_rod" xyz="0.01 0 0"',
     r"loop 'leg1_top' does not close at the home pose: its two frames are 0.01 m apart"),
    ('<mass value="1.87"/>', '<mass value="1.9"/>',
     "leg1_cylinder mass differs from the parameter file by 0.03 kg"),
    ('<inertia ixx="3.45" ixy="0" ixz="0" iyy="3.45"', '<inertia ixx="3.5" ixy="0" ixz="0" '
     'iyy="3.45"', "mantle inertia differs from the parameter file by 0.05 kg·m²"),
    ('<origin xyz="0 0 0.1039"', '<origin xyz="0 0 0.11"',
     "mantle centre of mass differs from the parameter file by 0.0061 m"),
    ('effort="10000"', 'effort="5000"', "leg 1 effort limit differs from the parameter file "
                                            "by 5e\\+03 N"),
])
def test_a_urdf_inconsistent_with_the_parameters_is_refused(tmp_path, old, new, match):
    # each edit moves one number the parameter file also holds; loading must name it
    with pytest.raises(URDFError, match=match):
        cp.load(_edited_urdf(tmp_path, old, new), with_visuals=False)


def test_a_file_of_random_bytes_is_not_a_urdf(tmp_path):
    path = tmp_path / "random.urdf"
    path.write_bytes(np.random.default_rng(1).bytes(512))
    with pytest.raises(URDFError, match=f"URDF {path} is not text: byte 0x.. at offset"):
        cp.load(path, with_visuals=False)
