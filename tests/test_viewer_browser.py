"""A real browser renders the Meshcat scene: headless Chromium screenshots of the live page and
of the exported HTML show the mantle (and stop showing it when it is hidden)."""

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


def screenshot(url: str, out: Path) -> np.ndarray:
    """RGB array (H, W, 3) in [0, 1] of ``url`` rendered by headless Chromium (SwiftShader)."""
    import matplotlib.image

    with tempfile.TemporaryDirectory() as profile:
        cmd = [BROWSER, "--headless", "--no-sandbox", "--enable-unsafe-swiftshader",
               "--use-angle=swiftshader", "--disable-background-networking",
               "--disable-component-update", "--disable-sync", "--no-first-run",
               f"--user-data-dir={profile}", "--window-size=800,600",
               "--virtual-time-budget=10000", f"--screenshot={out}", url]
        subprocess.run(cmd, capture_output=True, timeout=120, check=True)
    return matplotlib.image.imread(out)[..., :3]


def mantle_pixels(img: np.ndarray) -> int:
    """Pixels of the mantle's orange-brown (manganese rgba 0.75 0.45 0.2, lit, partly seen
    through the translucent bowl): red above green above blue. The sky, the legs and the
    steel are blue or grey."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return int(np.sum((r > g + 0.08) & (g > b + 0.05)))


@pytest.fixture(scope="module")
def viewer():
    from crusher_pin.viewer import CrusherViewer

    return CrusherViewer()


def test_live_page_renders_the_crusher(viewer, tmp_path):
    from .test_viewer import html_commands

    # the server's scene tree holds the mantle (what the page loads) ...
    paths = {c["path"] for c in html_commands(viewer.viewer.static_html())
             if c["type"] == "set_object"}
    assert "/meshcat/crusher/visuals/mantle_0" in paths, sorted(paths)[:5]
    # ... and the browser draws it
    img = screenshot(viewer.url, tmp_path / "live.png")
    assert img.std() > 0.05, "the page is blank"
    shown = mantle_pixels(img)
    assert shown > 3000, f"only {shown} mantle-coloured pixels"
    viewer.viewer["crusher/visuals/mantle_0"].set_property("visible", False)
    try:
        hidden = mantle_pixels(screenshot(viewer.url, tmp_path / "hidden.png"))
    finally:
        viewer.viewer["crusher/visuals/mantle_0"].set_property("visible", True)
    assert hidden < 0.05 * shown, (shown, hidden)


def test_exported_html_renders_without_a_server(viewer, tmp_path, crusher):
    run = cp.simulate("robust", "disturbed", duration=0.1, crusher=crusher)
    html = viewer.export_html(run, tmp_path / "anim.html", ghost=False)
    img = screenshot(html.resolve().as_uri(), tmp_path / "static.png")
    assert img.std() > 0.05 and mantle_pixels(img) > 3000
