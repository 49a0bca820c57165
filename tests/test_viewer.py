"""The Meshcat viewer: the exported HTML holds the scene and the animation, legs stay attached."""

from __future__ import annotations

import base64
import re

import numpy as np
import pytest

import crusher_pin as cp

meshcat = pytest.importorskip("meshcat")
umsgpack = pytest.importorskip("umsgpack")


def html_commands(text: str) -> list[dict]:
    """The Meshcat commands embedded in a static HTML export, decoded."""
    payloads = re.findall(r'data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"', text)
    return [umsgpack.unpackb(base64.b64decode(p)) for p in payloads]


@pytest.fixture(scope="module")
def viewer():
    from crusher_pin.viewer import CrusherViewer

    return CrusherViewer()


@pytest.fixture(scope="module")
def short_run(crusher):
    return cp.simulate("robust", "disturbed", duration=0.2, crusher=crusher)


def test_html_export_contains_scene_and_animation(viewer, short_run, tmp_path):
    path = viewer.export_html(short_run, tmp_path / "anim.html", fps=20)
    cmds = html_commands(path.read_text())
    objects = {c["path"] for c in cmds if c["type"] == "set_object"}
    assert any("mantle" in p for p in objects)
    assert sum("leg" in p for p in objects) == 12  # a cylinder and a rod per leg
    assert any("ghost_mantle" in p for p in objects)
    anims = [c for c in cmds if c["type"] == "set_animation"]
    assert len(anims) == 1
    tracks = {a["path"] for a in anims[0]["animations"]}
    assert any("mantle" in p for p in tracks) and any("leg3_rod" in p for p in tracks)
    frames = anims[0]["animations"][0]["clip"]["tracks"][0]["keys"]
    assert len(frames) == 5  # 0.2 s at 20 fps, inclusive of both ends
    assert not list(tmp_path.glob(".*"))


def test_every_leg_stays_attached_in_every_frame(viewer, short_run, crusher):
    # the rod visual of leg i ends at the rod frame, which must sit on the mantle anchor
    for X in short_run.X[::20]:
        T = viewer.node_transforms(X)
        mantle = next(v for k, v in T.items() if k.endswith("mantle_0"))
        for i in range(6):
            rod = next(v for k, v in T.items() if f"leg{i + 1}_rod" in k)
            # rod visual is centred 0.1 m below the rod frame along the leg axis
            tip = rod[:3, 3] + 0.1 * rod[:3, 2]
            anchor = mantle[:3, :3] @ crusher.params.mantle_points[i] + mantle[:3, 3]
            np.testing.assert_allclose(tip, anchor, atol=1e-12)


def test_show_accepts_a_ghost(viewer, params):
    viewer.show(params.home_pose, params.home_pose + np.array([0, 0.01, 0, 0.02, 0, 0]))
    with pytest.raises(cp.CrusherError):
        viewer.show(params.home_pose + np.array([0, 0, 0.2, 0, 0, 0]))


def test_frames_follow_speed(viewer, short_run):
    assert len(viewer._frames(short_run, fps=10, speed=1.0)) == 3
    assert len(viewer._frames(short_run, fps=10, speed=0.5)) == 5
    with pytest.raises(cp.CrusherError):
        viewer._frames(short_run, fps=0, speed=1.0)


def test_viewer_is_not_imported_by_the_library():
    import subprocess
    import sys

    code = ("import crusher_pin, sys; "
            "sys.exit('crusher_pin.viewer' in sys.modules or 'meshcat' in sys.modules)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_pin_visualizer_placement_matches_ours(viewer, params):
    viewer.show(params.home_pose)
    T = viewer.node_transforms(params.home_pose)
    name = next(k for k in T if k.endswith("mantle_0"))
    gid = viewer.crusher.visual_model.getGeometryId(name.split("/")[-1])
    np.testing.assert_allclose(T[name], viewer.viz.visual_data.oMg[gid].homogeneous, atol=1e-14)
