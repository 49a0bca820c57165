"""The Meshcat viewer: the exported page holds the scene and the animation, legs stay attached
(exaggerated too), no server for HTML, and the live server is bound, reported and ended."""

from __future__ import annotations

import base64
import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import crusher_pin as cp

meshcat = pytest.importorskip("meshcat")
umsgpack = pytest.importorskip("umsgpack")


def html_commands(text: str) -> list[dict]:
    """The Meshcat commands embedded in an exported page, decoded."""
    payloads = re.findall(r'run\("([A-Za-z0-9+/=]+)"\)', text)
    return [umsgpack.unpackb(base64.b64decode(p)) for p in payloads]


@pytest.fixture(scope="module")
def short_run(crusher):
    return cp.simulate("ctc", "disturbed", duration=0.2, crusher=crusher)


@pytest.fixture()
def offline(crusher):
    from crusher_pin.view.viewer import CrusherViewer

    return CrusherViewer(crusher, server=False)


def test_html_export_contains_scene_and_animation(offline, short_run, tmp_path):
    from crusher_pin.view.meshcat_backend import _STARTED

    before = len(_STARTED)
    path = offline.export_html(short_run, tmp_path / "anim.html", fps=20, exaggerate=10)
    assert offline.server is None and offline.url is None and len(_STARTED) == before
    text = path.read_text()
    cmds = html_commands(text)
    objects = {c["path"] for c in cmds if c["type"] == "set_object"}
    assert "/meshcat/crusher/visuals/mantle_0" in objects
    assert sum("leg" in p for p in objects) == 12  # a cylinder and a rod per leg
    assert {"/meshcat/crusher/ghost_mantle", "/meshcat/crusher/path/actual",
            "/meshcat/crusher/path/desired"} <= objects
    anims = [c for c in cmds if c["type"] == "set_animation"]
    assert len(anims) == 1 and cmds[-1]["type"] == "set_animation"  # after the objects
    assert anims[0]["options"]["repetitions"] >= 1e9  # it loops
    tracks = {a["path"]: a["clip"]["tracks"] for a in anims[0]["animations"]}
    assert any(p.endswith("leg3_rod_0") for p in tracks)
    colours = [t for p, ts in tracks.items() if p.endswith("leg1_cylinder_0/<object>") for t in ts]
    assert colours and colours[0]["name"] == ".material.color"
    values = {tuple(k["value"]) for k in colours[0]["keys"]}
    assert len(values) > 1  # the force colour changes over the run
    frames = next(iter(tracks.values()))[0]["keys"]
    assert len(frames) == 5  # 0.2 s at 20 fps, both ends
    assert "motion × 10" in text and "tracking error" in text and "actuator force" in text
    assert not list(tmp_path.glob(".*"))


def test_a_crushing_run_colours_the_chamber_by_pressure(offline, crusher, tmp_path):
    from crusher_pin.view.viewer import PRESSURE, PRESSURE_SECTORS

    run = cp.simulate("robust", "crushing", duration=1.2, crusher=crusher)
    field = offline.pressure_field(run)
    assert field.shape == (len(run.t), PRESSURE_SECTORS)
    assert np.all(field[0] == 0) and field[-1].max() > 1e4  # fed in, then loaded
    loaded = field[-1] > 0.5 * field[-1].max()
    assert 0 < loaded.sum() < PRESSURE_SECTORS // 2 + 2  # one side of the chamber
    text = offline.export_html(run, tmp_path / "c.html", fps=10).read_text()
    cmds = html_commands(text)
    sectors = {c["path"] for c in cmds if c["type"] == "set_object" and PRESSURE in c["path"]}
    assert len(sectors) == PRESSURE_SECTORS
    tracks = {a["path"] for a in cmds[-1]["animations"]}
    assert f"/meshcat/{PRESSURE}/s0/<object>" in tracks
    assert "material bed's pressure" in text
    assert offline.pressure_field(cp.simulate("robust", "disturbed", duration=0.1,
                                              crusher=crusher)) is None


@pytest.mark.parametrize("exaggerate", [1.0, 10.0])
def test_every_leg_stays_attached_in_every_frame(offline, short_run, crusher, exaggerate):
    # the rod visual of leg i ends at the rod frame, which must sit on the drawn mantle's anchor
    offline.prepare(short_run, exaggerate)
    for X in short_run.X[::10]:
        T = offline.node_transforms(X)
        mantle = next(v for k, v in T.items() if k.endswith("mantle_0"))
        for i in range(6):
            rod = next(v for k, v in T.items() if k.endswith(f"leg{i + 1}_rod_0"))
            tip = rod[:3, 3] + 0.1 * rod[:3, 2]  # the rod visual is centred 0.1 m below it
            anchor = mantle[:3, :3] @ crusher.params.mantle_points[i] + mantle[:3, 3]
            np.testing.assert_allclose(tip, anchor, atol=1e-12)


def test_exaggeration_magnifies_the_motion_about_the_reference_centre(offline, short_run):
    offline.prepare(short_run, 1.0)
    a = offline.node_transforms(short_run.X[-1])
    offline.prepare(short_run, 10.0)
    b = offline.node_transforms(short_run.X[-1])
    key = next(k for k in a if k.endswith("mantle_0"))
    centre = short_run.X_d.mean(axis=0)[:3]
    np.testing.assert_allclose(b[key][:3, 3] - centre, 10 * (a[key][:3, 3] - centre), atol=1e-12)


def test_exaggeration_magnifies_every_coordinate_of_the_drawn_pose(offline, short_run):
    # the drawn mantle is at centre + 10·(X − centre) in position and in orientation
    from crusher_pin.machine.rotations import rpy_matrix

    X = short_run.X[-1]
    centre = short_run.X_d.mean(axis=0)
    offline.prepare(short_run, 1.0)
    key = next(k for k in offline.node_transforms(X) if k.endswith("mantle_0"))
    a = offline.node_transforms(X)[key]
    offline.prepare(short_run, 10.0)
    b = offline.node_transforms(X)[key]
    shown = centre + 10 * (X - centre)
    local = rpy_matrix(X[3:]).T @ a[:3, :3]  # the mesh's own placement in the mantle frame
    np.testing.assert_allclose(b[:3, :3], rpy_matrix(shown[3:]) @ local, atol=1e-12)
    offset = a[:3, 3] - X[:3]  # the mesh origin relative to O1, in base axes at X
    np.testing.assert_allclose(b[:3, 3], shown[:3] + rpy_matrix(shown[3:]) @ (
        rpy_matrix(X[3:]).T @ offset), atol=1e-12)


def test_show_accepts_a_ghost_and_forces(offline, params):
    offline.show(params.home_pose, params.home_pose + np.array([0, 0.01, 0, 0.02, 0, 0]),
                 forces=np.linspace(300, 500, 6))
    with pytest.raises(cp.CrusherError, match="outside stroke"):
        offline.show(params.home_pose + np.array([0, 0, 0.2, 0, 0, 0]))


@pytest.mark.parametrize(("call", "match"), [
    (lambda v, r: v.set_camera("front"), "unknown camera 'front' .choose from iso, side, top"),
    (lambda v, r: v.prepare(r, 0.5), "exaggerate = 0.5 must be a number in .1, 10000."),
    (lambda v, r: v._frames(r, fps=0, speed=1.0), "fps = 0 and speed = 1.0 must be > 0"),
])
def test_bad_viewer_settings(offline, short_run, call, match):
    with pytest.raises(cp.CrusherError, match=match):
        call(offline, short_run)


def test_frames_follow_speed(offline, short_run):
    assert len(offline._frames(short_run, fps=10, speed=1.0)) == 3
    assert len(offline._frames(short_run, fps=10, speed=0.5)) == 5


def test_viewer_is_not_imported_by_the_library():
    code = ("import crusher_pin, sys; "
            "sys.exit('crusher_pin.view.viewer' in sys.modules or 'meshcat' in sys.modules)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def _children(pid: int) -> list[int]:
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as fh:
                    if int(fh.read().rsplit(")", 1)[1].split()[1]) == pid:
                        out.append(int(entry))
            except (OSError, IndexError, ValueError):
                pass
    return out


def _listening(port: int) -> list[str]:
    """Local addresses (hex) of the IPv4 sockets listening on ``port``."""
    rows = open("/proc/net/tcp").read().splitlines()[1:]
    return [r.split()[1].split(":")[0] for r in rows
            if int(r.split()[1].split(":")[1], 16) == port and r.split()[3] == "0A"]


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="needs /proc")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_the_live_server_is_local_reported_once_and_ended_by_a_signal(sig):
    p = subprocess.Popen([sys.executable, "-m", "crusher_pin", "view", "--hold", "-1"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = p.stdout.readline()
        assert line.startswith("Meshcat: http://127.0.0.1:"), line
        port = int(line.split(":")[-1].split("/")[0])
        assert _listening(port) == ["0100007F"]  # 127.0.0.1 only, not 0.0.0.0
        servers = _children(p.pid)
        assert len(servers) == 1
        time.sleep(0.5)
        p.send_signal(sig)
        p.wait(timeout=20)
    finally:
        if p.poll() is None:
            p.kill()
    out = p.stdout.read()
    assert "Meshcat:" not in out  # the URL was printed once
    for _ in range(50):
        if not os.path.exists(f"/proc/{servers[0]}"):
            break
        time.sleep(0.1)
    assert not os.path.exists(f"/proc/{servers[0]}"), "the Meshcat server was left running"
    assert _listening(port) == []
    assert p.returncode == 128 + sig


@pytest.fixture(scope="module")
def robust_run(crusher):
    return cp.simulate("robust", "disturbed", duration=1.5, crusher=crusher)


def test_the_error_mode_draws_the_reference_plus_n_times_the_error(offline, robust_run):
    """about="error": the mantle at X_d + N·(X − X_d), the ghost at X_d itself; "auto" picks it
    for a run whose errors stay below a millimetre and not for CTC's millimetres."""
    from crusher_pin.view.viewer import resolve_about

    k = len(robust_run.t) - 1
    X, X_d = robust_run.X[k], robust_run.X_d[k]
    offline.prepare(robust_run, 1.0, about="error")
    key = next(n for n in offline.node_transforms(X, X_d) if n.endswith("mantle_0"))
    a = offline.node_transforms(X, X_d)[key]
    offline.prepare(robust_run, 100.0, about="error")
    b = offline.node_transforms(X, X_d)[key]
    np.testing.assert_allclose(b[:3, 3] - a[:3, 3], 99 * (X - X_d)[:3], atol=1e-6)
    np.testing.assert_allclose(offline._shown_desired(X_d), X_d)
    assert resolve_about("auto", robust_run, 100.0) == "error"
    ctc = cp.simulate("ctc", "disturbed", duration=1.5)
    assert resolve_about("auto", ctc, 100.0) == "centre"
    with pytest.raises(cp.CrusherError, match="about = 'sideways'"):
        resolve_about("sideways", robust_run, 10.0)


def test_a_drawn_pose_outside_the_workspace_is_reported(offline, robust_run):
    offline.prepare(robust_run, 1.0, about="centre")
    assert offline.warning is None
    offline.prepare(robust_run, 100.0, about="centre")  # ±14 mm × 100: through the base
    assert offline.warning and "outside the workspace" in offline.warning
    assert "--about error" in offline.warning


def test_the_live_page_loops_the_run_with_its_side_panel(tmp_path, robust_run):
    """`view --result` hands the animation to the server (it loops, also in pages opened
    later) and serves /crusher: the live view beside the same side panel as the HTML page."""
    import tempfile
    import urllib.request
    from pathlib import Path

    pages = set(Path(tempfile.gettempdir()).glob("crusher_pin_view_*"))
    robust_run.save(tmp_path / "run")
    p = subprocess.Popen([sys.executable, "-m", "crusher_pin", "view", "--result",
                          str(tmp_path / "run.npz"), "--exaggerate", "10", "--hold", "-1"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().startswith("Meshcat: http://127.0.0.1:")
        line = p.stdout.readline()  # printed once the animation is with the server
        assert line.startswith("looping ") and "error x 10" in line, line
        url = line.rsplit(" ", 1)[-1].strip()
        page = urllib.request.urlopen(url, timeout=30).read().decode()
        assert 'src="/static/"' in page and "error × 10" in page and "RMS error" in page
        p.send_signal(signal.SIGTERM)
        p.wait(timeout=20)
    finally:
        if p.poll() is None:
            p.kill()
    assert set(Path(tempfile.gettempdir()).glob("crusher_pin_view_*")) == pages  # none left


def test_the_error_mode_draws_from_the_end_of_the_start_up(offline, robust_run, tmp_path):
    """In error mode the drawing (paths, frames, force range) starts after the start-up, so
    the steady error is what one sees, and the panel says from when; about the centre the
    whole run is drawn; ``t_from`` outside the run is refused naming the range."""
    from crusher_pin.view.viewer import start_up_end

    offline.prepare(robust_run, 100.0, about="error")
    assert offline.t_from == start_up_end(robust_run) == 0.75  # half of a 1.5 s run
    frames = offline._frames(robust_run, 20.0, 1.0)
    assert robust_run.t[frames[0]] >= 0.75 - 1e-12
    page = offline.export_html(robust_run, tmp_path / "e.html", exaggerate=100, fps=10)
    assert "drawn from t = 0.75 s on" in page.read_text()
    offline.prepare(robust_run, 2.0, about="centre")
    assert offline.t_from == robust_run.t[0]
    offline.prepare(robust_run, 100.0, about="error", t_from=0.2)
    assert offline.t_from == 0.2
    with pytest.raises(cp.CrusherError, match=r"t_from = 9 s must lie in the run, \[0, 1.5\)"):
        offline.prepare(robust_run, 10.0, t_from=9)
