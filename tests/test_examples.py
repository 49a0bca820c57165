"""Every script in examples/ runs as it is (with the short settings the suite gives them) and
prints what it shows; the folder keeps one law module they share.

Each runs in its own process, waited for to its end (its pipes closed: its children too), with
a time limit far above what a loaded 2-core machine needs (each takes < 5 s beside a CPU
burner). A test fails on the example's own errors: a non-zero exit, nothing printed, or a
traceback through the example or crusher_pin; a library's own log line is not the example's
error (the study engine keeps distributed quiet at shutdown, tests/test_study_dask.py)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCRIPTS = sorted(EXAMPLES.glob("[0-9][0-9]_*.py"))
NEEDS = {"07_mujoco.py": "mujoco", "09_fmu.py": "fmpy"}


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
    own = [tb for tb in proc.stderr.split("Traceback (most recent call last):")[1:]
           if script.name in tb or "crusher_pin" in tb]
    assert not own, own[0][-2000:]
