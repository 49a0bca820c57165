"""The command line through main(argv): every subcommand, and one-line errors with exit 2."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from crusher_pin.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code, err, match):
    assert code == 2
    lines = [l for l in err.splitlines() if l.strip()]
    assert len(lines) == 1 and lines[0].startswith("crusher-pin: error: "), err
    assert match in lines[0] and "Traceback" not in err


def test_info(capsys):
    code, out, _ = run(capsys, "info")
    assert code == 0 and "-> 6 DOF" in out and "392.43" in out and "0.354673" in out
    code, out, _ = run(capsys, "info", "--json")
    info = json.loads(out)
    assert info["degrees_of_freedom"] == 6 and len(info["home_static_forces_N"]) == 6


def test_simulate_writes_results(capsys, tmp_path):
    code, out, err = run(capsys, "simulate", "--controller", "ctc", "--scenario", "uncertain",
                         "--duration", "0.05", "--out", str(tmp_path), "--quiet")
    assert code == 0, err
    names = {p.name for p in tmp_path.iterdir()}
    assert names == {"ctc_uncertain.npz", "ctc_uncertain.csv", "ctc_uncertain_metrics.json",
                     "ctc_uncertain_error.png"}
    assert "loop residual" in out


def test_simulate_from_toml(capsys, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[simulation]\ncontroller = "ctc"\nscenario = "nominal"\nduration = 0.02\n')
    code, out, err = run(capsys, "simulate", "--config", str(cfg), "--out", str(tmp_path / "o"),
                         "--quiet")
    assert code == 0, err and (tmp_path / "o" / "ctc_nominal.npz").is_file()


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["simulate", "--scenario", "windy"], "invalid choice: 'windy'"),
        (["simulate", "--dt", "-1", "--quiet"], "dt = -1.0 s must be finite and > 0"),
        (["simulate", "--duration", "abc"], "invalid float value: 'abc'"),
        (["bogus"], "invalid choice: 'bogus'"),
        ([], "the following arguments are required: command"),
        (["view", "--html", "x.html"], "--html needs a --result"),
        (["view", "--result", "missing.npz", "--hold", "0"], "missing.npz"),
        (["simulate", "--config", "missing.toml"], "cannot read config missing.toml"),
    ],
)
def test_errors_are_one_line(capsys, argv, match):
    code, _, err = run(capsys, *argv)
    assert_one_line_error(code, err, match)


def test_unwritable_output_is_one_line(capsys, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    code, _, err = run(capsys, "simulate", "--duration", "0.01", "--out", str(blocker), "--quiet")
    assert_one_line_error(code, err, "file")


def test_validate(capsys, tmp_path):
    code, out, err = run(capsys, "validate", "--states", "20", "--no-passive", "--out",
                         str(tmp_path))
    assert code == 0, err
    report = json.loads((tmp_path / "cross_validation.json").read_text())
    assert report["passed"] and report["states"] == 20
    assert (tmp_path / "cross_validation.png").stat().st_size > 1000


def test_reproduce_short(capsys, tmp_path):
    code, out, err = run(capsys, "reproduce", "--duration", "0.05", "--workers", "1", "--out",
                         str(tmp_path))
    report = json.loads((tmp_path / "reproduction.json").read_text())
    assert code == (0 if report["passed"] else 1)
    for name in ("fig8_tracking_errors.png", "fig9_paths.png", "fig10_disturbed.png",
                 "disturbance_sweep.png", "reproduction.md"):
        assert (tmp_path / name).is_file(), name
    assert len(list((tmp_path / "runs").glob("*.npz"))) == 12


def test_view_exports_html(capsys, tmp_path):
    code, _, err = run(capsys, "simulate", "--duration", "0.05", "--out", str(tmp_path), "--quiet")
    assert code == 0, err
    html = tmp_path / "anim.html"
    code, out, err = run(capsys, "view", "--result", str(tmp_path / "robust_disturbed.npz"),
                         "--html", str(html), "--fps", "10")
    assert code == 0, err and html.stat().st_size > 10000
    code, out, err = run(capsys, "view", "--hold", "0")
    assert code == 0 and "http://127.0.0.1" in out


def test_python_dash_m_entry_point():
    p = subprocess.run([sys.executable, "-m", "crusher_pin", "info"], capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 0 and "6 DOF" in p.stdout
    p = subprocess.run([sys.executable, "-m", "crusher_pin", "simulate", "--dt", "nan"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "Traceback" not in p.stderr
