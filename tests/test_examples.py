"""Every script in examples/ runs as it is (with the short settings the suite gives them) and
prints what it shows; the folder keeps one law module they share."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCRIPTS = sorted(EXAMPLES.glob("[0-9][0-9]_*.py"))
NEEDS = {"07_mujoco.py": "mujoco"}


def test_the_examples_are_there():
    assert len(SCRIPTS) >= 8 and (EXAMPLES / "pd_gravity.py").is_file()


@pytest.mark.parametrize("script", SCRIPTS, ids=[s.name for s in SCRIPTS])
def test_the_example_runs(script, tmp_path):
    if script.name in NEEDS:
        pytest.importorskip(NEEDS[script.name])
    env = dict(os.environ, CRUSHER_PIN_EXAMPLES_SHORT="1", MPLBACKEND="Agg")
    proc = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=280)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip(), "an example prints what it shows"
    assert "Traceback" not in proc.stderr
