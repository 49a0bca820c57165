"""A real browser renders the scene: headless Chromium screenshots of the exported page and of
the live page show base, legs, mantle, concave and ghost, the machine filling the view, the motion
between two times, the legs in the force colours live as in the export — and the checks find
no legs in a scene without them and one colour where the legs have one."""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

import crusher_pin as cp

BROWSER = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(
    BROWSER is None,
    reason="no Chromium on this machine (Debian package 'chromium'; .ci/run installs it)")
WIDTH, HEIGHT, SIDE, GUI = 1200, 700, 420, 260  # window; side panel; Meshcat's controls [px]


def screenshot(url: str, out: Path) -> np.ndarray:
    """RGB array (H, W, 3) in [0, 1] of ``url`` rendered by headless Chromium (SwiftShader)."""
    import matplotlib.image

    with tempfile.TemporaryDirectory() as profile:
        cmd = [BROWSER, "--headless", "--no-sandbox", "--enable-unsafe-swiftshader",
               "--use-angle=swiftshader", "--disable-background-networking",
               "--disable-component-update", "--disable-sync", "--no-first-run",
               f"--user-data-dir={profile}", f"--window-size={WIDTH},{HEIGHT}",
               "--virtual-time-budget=10000", f"--screenshot={out}", url]
        subprocess.run(cmd, capture_output=True, timeout=120, check=True)
    return matplotlib.image.imread(out)[..., :3]


def parts(img: np.ndarray) -> dict[str, int]:
    """Pixels of each part of the machine by its colour (white background):
    mantle orange, ghost green, legs on the cyan-to-magenta force map, base dark slate,
    concave translucent blue-grey."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    hi, lo = img.max(-1), img.min(-1)
    return {
        "mantle": int(((r > g + 0.1) & (g > b + 0.05) & (r > 0.35)).sum()),
        "ghost": int(((g > r + 0.15) & (g > b + 0.1)).sum()),
        "legs": int(((b - np.minimum(r, g) > 0.35) & (b > 0.55)).sum()),
        "base": int(((hi < 0.4) & (hi - lo < 0.1)).sum()),
        "concave": int(((b > r + 0.03) & (r > 0.6) & (b - r < 0.2) & (hi < 0.97)).sum()),
    }


MINIMUM = {"mantle": 3000, "ghost": 2000, "legs": 2000, "base": 8000, "concave": 8000}
FORCE_SPREAD = 0.3  # the legs' colours must span this much of the force map (of 1)


def force_spread(img: np.ndarray) -> float:
    """How much of the cyan-to-magenta force map the legs' pixels span: the 5th-95th
    percentile range of r / (r + g) (x on the map (x, 1 - x, 1), whatever the shading). Legs
    of one colour, the URDF's navy or any other, give a narrow range (~0.1)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    legs = (b - np.minimum(r, g) > 0.35) & (b > 0.55)
    x = r[legs] / np.maximum(r[legs] + g[legs], 1e-6)
    lo, hi = np.percentile(x, [5, 95]) if x.size else (0.0, 0.0)
    return float(hi - lo)


def missing(img: np.ndarray) -> list[str]:
    """The parts with fewer pixels than a machine shown whole has (empty: all there)."""
    found = parts(img)
    return [k for k, n in MINIMUM.items() if found[k] < n]


def view(img: np.ndarray, side: bool) -> np.ndarray:
    """The 3-D view, left of Meshcat's controls (and of the side panel)."""
    return img[:, :WIDTH - (SIDE if side else 0) - GUI]


@pytest.fixture(scope="module")
def pages(crusher, tmp_path_factory):
    from crusher_pin.view.viewer import CrusherViewer

    out = tmp_path_factory.mktemp("pages")
    run = cp.simulate("ctc", "disturbed", duration=2.0, crusher=crusher)
    html = CrusherViewer(crusher, server=False).export_html(run, out / "anim.html", fps=20,
                                                           exaggerate=10)
    bare = CrusherViewer(crusher, server=False).export_html(run, out / "nolegs.html", fps=20,
                                                           exaggerate=10, legs=False)
    return html, bare, out


def test_exported_page_shows_every_part(pages):
    html, _, out = pages
    img = view(screenshot(html.resolve().as_uri() + "?t=1.3", out / "a.png"), side=True)
    assert missing(img) == [], parts(img)
    assert force_spread(img) > FORCE_SPREAD  # the legs are coloured by their forces
    # the machine fills at least half the picture height
    rows = np.flatnonzero((np.abs(img - 1.0).max(-1) > 0.05).any(axis=1))
    assert rows.size and (rows[-1] - rows[0]) / img.shape[0] >= 0.5, (rows[0], rows[-1])


def test_two_times_give_different_frames(pages):
    html, _, out = pages
    a = view(screenshot(html.resolve().as_uri() + "?t=0.4", out / "t1.png"), side=True)
    b = view(screenshot(html.resolve().as_uri() + "?t=1.3", out / "t2.png"), side=True)
    changed = int((np.abs(a - b).max(-1) > 0.1).sum())
    assert changed > 5000, changed


def test_the_check_finds_no_legs_where_there_are_none(pages):
    _, bare, out = pages
    img = view(screenshot(bare.resolve().as_uri() + "?t=1.3", out / "bare.png"), side=True)
    assert missing(img) == ["legs"], parts(img)


def test_live_page_renders_the_crusher(crusher, tmp_path):
    from crusher_pin.view.viewer import CrusherViewer

    with CrusherViewer(crusher) as viewer:
        plain = view(screenshot(viewer.url, tmp_path / "plain.png"), side=False)
        assert force_spread(plain) < FORCE_SPREAD  # the check sees legs of one colour
        viewer.show(crusher.params.home_pose,
                    crusher.params.home_pose + np.array([0.0, 0.01, 0.0, 0.02, 0.0, 0.0]),
                    forces=np.linspace(300, 500, 6))
        img = view(screenshot(viewer.url, tmp_path / "live.png"), side=False)
        assert missing(img) == [], parts(img)
        assert force_spread(img) > FORCE_SPREAD
        viewer.viewer["crusher/visuals/mantle_0"].set_property("visible", False)
        hidden = view(screenshot(viewer.url, tmp_path / "hidden.png"), side=False)
        assert parts(hidden)["mantle"] < 0.05 * parts(img)["mantle"]


def test_the_live_animation_colours_the_legs_as_the_exported_page_does(crusher, pages, tmp_path):
    """`crusher-pin view --result` live: the page it prints (/crusher) shows the run with the
    legs on the force map, as the HTML export of the same run does (Meshcat's server replays
    an animation before the objects it colours unless the animations go last)."""
    from crusher_pin.view.viewer import CrusherViewer

    html, _, out = pages
    run = cp.simulate("ctc", "disturbed", duration=2.0, crusher=crusher)
    exported = view(screenshot(html.resolve().as_uri() + "?t=1.3", out / "e.png"), side=True)
    with CrusherViewer(crusher) as viewer:
        viewer.animate(run, fps=20, exaggerate=10)
        live = view(screenshot(viewer.server.page_url + "?t=1.3", tmp_path / "anim.png"),
                    side=True)
    assert missing(live) == [], parts(live)
    assert force_spread(live) > FORCE_SPREAD
    assert abs(force_spread(live) - force_spread(exported)) < 0.1
