"""The command line through main(argv): every subcommand, and one-line errors with exit 2."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code, err, match):
    assert code == 2, err
    lines = [l for l in err.splitlines() if l.strip()]
    assert len(lines) == 1 and lines[0].startswith("crusher-pin: error: "), err
    assert match in lines[0], lines[0]
    assert "Traceback" not in err and ".tmp" not in err  # no internal temporary names


def test_info(capsys):
    code, out, _ = run(capsys, "info")
    assert code == 0 and "-> 6 DOF" in out and "392.43" in out and "0.354673" in out
    code, out, _ = run(capsys, "info", "--json")
    info = json.loads(out)
    assert info["degrees_of_freedom"] == 6 and len(info["home_static_forces_N"]) == 6


def test_simulate_writes_a_complete_result_set(capsys, tmp_path):
    code, out, err = run(capsys, "simulate", "--controller", "ctc", "--scenario", "uncertain",
                         "--duration", "0.05", "--out", str(tmp_path), "--quiet")
    assert code == 0, err
    names = {p.name for p in tmp_path.iterdir()}
    assert names == {"ctc_uncertain.npz", "ctc_uncertain.csv", "ctc_uncertain_metrics.json",
                     "ctc_uncertain_error.png", "ctc_uncertain.manifest.json"}
    manifest = json.loads((tmp_path / "ctc_uncertain.manifest.json").read_text())["files"]
    assert set(manifest) == names - {"ctc_uncertain.manifest.json"}
    assert "loop drift per step" in out


def test_results_honour_the_umask(capsys, tmp_path):
    old = os.umask(0o022)
    try:
        code, _, err = run(capsys, "simulate", "--duration", "0.01", "--out", str(tmp_path),
                           "--quiet")
    finally:
        os.umask(old)
    assert code == 0, err
    modes = {p.name: p.stat().st_mode & 0o777 for p in tmp_path.iterdir()}
    assert set(modes.values()) == {0o644}, modes


def test_simulate_from_toml(capsys, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[simulation]\ncontroller = "ctc"\nscenario = "nominal"\nduration = 0.02\n')
    code, out, err = run(capsys, "simulate", "--config", str(cfg), "--out", str(tmp_path / "o"),
                         "--quiet")
    assert code == 0, err
    assert (tmp_path / "o" / "ctc_nominal.npz").is_file()


def _config(tmp_path, text):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    return str(cfg)


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["simulate", "--scenario", "windy"], "invalid choice: 'windy'"),
        (["simulate", "--dt", "-1", "--quiet"], "dt = -1.0 s must be finite and > 0"),
        (["simulate", "--duration", "abc"], "invalid float value: 'abc'"),
        (["simulate", "--duration", "1e9", "--quiet"], "would need 9.24e+04 GiB"),
        (["simulate", "--duration", "1e300", "--quiet"], "GiB (limit"),
        (["simulate", "--dt", "1e-12", "--duration", "0.01", "--quiet"], "would need 4.62e+03 GiB"),
        (["simulate", "--duration", "0.0123", "--quiet"], "not a whole number of steps"),
        (["simulate", "--integrator", "euler", "--quiet"], "unknown integrator 'euler' (choose"),
        (["simulate", "--integrator", "rk4", "--duration", "0.01", "--quiet"],
         "'rk4' is unstable at dt = 0.005 s"),
        (["bogus"], "invalid choice: 'bogus'"),
        ([], "the following arguments are required: command"),
        (["validate", "--states", "0"], "--states 0: compare 1 … 100,000 states"),
        (["validate", "--states", "-5"], "--states -5: compare 1 … 100,000 states"),
        (["validate", "--states", "1000000000"], "--states 1000000000: compare 1 … 100,000"),
        (["validate", "--seed", "-1"], "--seed -1: a seed is an integer >= 0"),
        (["simulate", "--config", "missing.toml"], "cannot read config missing.toml"),
    ],
)
def test_errors_are_one_line(capsys, argv, match):
    code, _, err = run(capsys, *argv)
    assert_one_line_error(code, err, match)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ('[simulation]\nX0 = "home"\n', "X0 = 'home' must be 6 finite numbers"),
        ('[simulation]\nbaumgarte = "x"\n', "baumgarte = 'x' must be 2 finite numbers"),
        ("[simulation]\nXd0 = [1e6, 0, 0, 0, 0, 0]\nduration = 0.01\n",
         "moves leg 3 at 6.08e+05 m/s, beyond the actuators' 0.5 m/s"),
        ('[simulation]\nduration = 0.01\n\ncontroler = "ctc"\n', "unknown settings controler"),
        ('controler = "ctc"\n[simulation]\nduration = 0.01\n', "unknown controler beside"),
        ("[simulation]\nduration = 0.01\n[gainz]\nKp = 1\n", "unknown [gainz] beside"),
        ('[simulation]\nproject = "no"\n', "project = 'no' must be true or false"),
        ("[simulation]\nfixed_step = 1\n", "fixed_step = 1 must be true or false"),
        ("[simulation]\nrecord_every = 1.5\n", "record_every = 1.5 must be an integer"),
        ("[simulation]\nduration = true\n", "duration = True must be a number [s]"),
        ("[simulation]\ndisturbance_frequency = nan\n", "disturbance_frequency = nan rad/s "
                                                        "must be finite"),
        ("[simulation]\nX0 = [0, 0, 1, 0, 0, 0]\nduration = 0.01\n",
         "X0 = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0] is outside the workspace: leg 1 length"),
        ("[simulation\n", "cannot read config"),
    ],
)
def test_bad_config_files_are_one_line(capsys, tmp_path, text, match):
    code, _, err = run(capsys, "simulate", "--config", _config(tmp_path, text), "--quiet",
                       "--out", str(tmp_path / "o"))
    assert_one_line_error(code, err, match)


def test_output_that_is_a_file_is_refused_before_the_run(capsys, tmp_path):
    blocker = tmp_path / "blocker"
    blocker.write_text("not a folder")
    code, _, err = run(capsys, "simulate", "--duration", "20", "--out", str(blocker), "--quiet")
    assert_one_line_error(code, err, f"output folder {blocker} is a file, not a folder")
    code, _, err = run(capsys, "simulate", "--duration", "0.01", "--out",
                       str(blocker / "sub"), "--quiet")
    assert_one_line_error(code, err, "cannot make the output folder")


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
    assert len(list((tmp_path / "series").glob("*.npz"))) == 12  # the study's kept series
    assert len(list((tmp_path / "series").glob("*.manifest.json"))) == 12
    assert len(list((tmp_path / "runs").glob("*.json"))) == 12  # one stored row per run
    assert (tmp_path / "runs.parquet").is_file() and (tmp_path / "report.md").is_file()
    series = json.loads((tmp_path / "reproduction.json").read_text())["series"]
    assert all((tmp_path / p).is_file() for p in series.values()) and len(series) == 12


def test_a_result_set_interrupted_before_its_manifest_is_refused(capsys, tmp_path):
    code, _, err = run(capsys, "simulate", "--duration", "0.02", "--out", str(tmp_path), "--quiet")
    assert code == 0, err
    (tmp_path / "robust_disturbed.manifest.json").unlink()
    code, _, err = run(capsys, "view", "--result", str(tmp_path / "robust_disturbed.npz"),
                       "--html", str(tmp_path / "a.html"))
    assert_one_line_error(code, err, "belongs to an incomplete result set")


@pytest.mark.parametrize("content", ["truncated", "empty", "random", "wrong shape", "json"])
def test_unreadable_result_files_are_one_line(capsys, tmp_path, content):
    good = tmp_path / "good"
    assert run(capsys, "simulate", "--duration", "0.02", "--out", str(good), "--quiet")[0] == 0
    data = (good / "robust_disturbed.npz").read_bytes()
    bad = tmp_path / "bad.npz"
    if content == "truncated":
        bad.write_bytes(data[: len(data) // 2])
    elif content == "empty":
        bad.write_bytes(b"")
    elif content == "random":
        bad.write_bytes(np.random.default_rng(0).bytes(4096))
    elif content == "wrong shape":
        np.savez(bad, **{k: np.zeros((3, 2)) for k in ("t", "X", "Xd", "X_d", "Xd_d", "tau",
                                                       "leg_lengths", "loop_residual",
                                                       "loop_drift", "energy")},
                 meta=np.array("{}"))
    else:
        bad.write_text('{"not": "npz"}')
    code, _, err = run(capsys, "view", "--result", str(bad), "--html", str(tmp_path / "a.html"))
    assert_one_line_error(code, err, str(bad))
    assert not (tmp_path / "a.html").exists()


def test_python_dash_m_entry_point():
    p = subprocess.run([sys.executable, "-m", "crusher_pin", "info"], capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 0 and "6 DOF" in p.stdout
    p = subprocess.run([sys.executable, "-m", "crusher_pin", "simulate", "--dt", "nan"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "Traceback" not in p.stderr
    assert "dt = nan" in p.stderr


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    assert main(["simulate", "--duration", "0.2", "--out", str(out), "--quiet"]) == 0
    return out / "robust_disturbed.npz"


def test_view_exports_html_without_a_server(capsys, tmp_path, saved_run):
    from crusher_pin.view.meshcat_backend import _STARTED

    html = tmp_path / "anim.html"
    before = len(_STARTED)
    code, out, err = run(capsys, "view", "--result", str(saved_run), "--html", str(html),
                         "--fps", "10", "--exaggerate", "20", "--camera", "top")
    assert code == 0, err
    assert out.strip() == f"wrote {html} (open it in a browser; no server needed)"
    assert "http://" not in out and len(_STARTED) == before
    text = html.read_text()
    assert ("motion × 20" in text or "error × 20" in text) and "tracking error" in text
    assert html.stat().st_size > 300_000  # the viewer script, the scene and two figures


@pytest.mark.parametrize(("argv", "match"), [
    (["--speed", "0"], "--speed 0 must be in [0.01, 100]"),
    (["--speed", "1e-12"], "--speed 1e-12 must be in [0.01, 100]"),
    (["--fps", "-1"], "--fps -1 must be in [1, 240]"),
    (["--fps", "1e9"], "--fps 1e+09 must be in [1, 240]"),
    (["--hold", "inf"], "--hold inf must be -1 (until Ctrl-C) or a time in [0, 86400] s"),
    (["--hold", "nan"], "--hold nan must be -1"),
    (["--exaggerate", "0.5"], "exaggerate = 0.5 must be a number in [1, 10000]"),
    (["--exaggerate", "1e300"], "exaggerate = 1e+300 must be a number in [1, 10000]"),
    (["--camera", "front"], "--camera 'front': choose from iso, side, top"),
    (["--host", ""], "--host '' is not a host name or address"),
    (["--html", "x.html"], "--html needs a --result FILE.npz to animate"),
    (["--result", "missing.npz", "--hold", "0"], "result file not found: missing.npz"),
])
def test_bad_view_arguments_are_refused_before_any_server(capsys, argv, match):
    from crusher_pin.view.meshcat_backend import _STARTED

    before = len(_STARTED)
    code, out, err = run(capsys, "view", *argv)
    assert_one_line_error(code, err, match)
    assert len(_STARTED) == before and "http://" not in out


def test_an_animation_of_too_many_frames_is_refused(capsys, tmp_path, crusher):
    # 5 s at 0.01× real time and 240 frames/s would be 120,000 frames (at most 100,000)
    path = tmp_path / "r.npz"
    cp.simulate("ctc", "disturbed", 5.0, crusher=crusher).save(path)
    code, out, err = run(capsys, "view", "--result", str(path), "--speed", "0.01", "--fps", "240",
                         "--html", str(tmp_path / "x.html"))
    assert_one_line_error(code, err, "would draw 120,000 frames")
    assert not (tmp_path / "x.html").exists()


def test_a_reader_that_leaves_the_pipe_early_ends_quietly(monkeypatch, capsys):
    # `crusher-pin info | head -1`: the reader has gone before the output is written; no
    # "[Errno 32] Broken pipe", no traceback, status 0
    read, write = os.pipe()
    os.close(read)
    with os.fdopen(write, "w") as gone:
        with capsys.disabled():
            monkeypatch.setattr(sys, "stdout", gone)
            code = main(["info"])
            monkeypatch.undo()
    assert code == 0
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("argv", [
    ["simulate", "--dt", "-1", "--quiet"],
    ["simulate", "--tolerance", "1e300", "--quiet"],
    ["simulate", "--control-rate", "1e12", "--quiet"],
    ["reproduce", "--duration", "-1"],
    ["validate", "--states", "0"],
])
def test_a_refused_command_leaves_no_output_folder(capsys, tmp_path, argv):
    out = tmp_path / "results" / "never"
    code = main([*argv, "--out", str(out)])
    assert code == 2 and not out.exists() and not out.parent.exists()
    assert capsys.readouterr().err.count("\n") == 1


def test_simulate_says_what_it_integrated_and_flags_what_exceeds_a_rating(capsys, tmp_path):
    """A sampled run counts its control samples and held-force steps (not '0 imex3 steps');
    a peak force above the rating is flagged where it is printed; a negative net work per
    gyration says why; progress into a file is whole lines, no carriage returns."""
    code, out, err = run(capsys, "simulate", "--controller", "adrc", "--sensing", "encoders",
                         "--control-rate", "2000", "--control-delay", "1", "--duration", "1.2",
                         "--out", str(tmp_path))
    assert code == 0, err
    assert "2401 control samples at 2000 Hz" in out and "plant steps under the held forces" in out
    assert " imex3 steps" not in out
    assert "ABOVE the 10000 N rating" in out  # the paper's start-up asks ~51 kN
    code, out, err = run(capsys, "simulate", "--controller", "ctc", "--scenario", "disturbed",
                         "--duration", "2", "--out", str(tmp_path))
    assert code == 0, err
    assert "within the 10000 N rating" in out
    assert "J net (negative: the external load does net work on the mantle" in out
    assert "\r" not in err and err.count("ctc/disturbed") >= 5  # whole lines, not a tty
