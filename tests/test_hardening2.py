"""The second hardening round, a test per class: result files that lie, sets written whole or
not at all, impossible machines in a URDF, silent sign drops and wrong types."""

from __future__ import annotations

import json

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin import io
from crusher_pin.cli import main
from crusher_pin.errors import ConfigurationError, ResultError, URDFError
from crusher_pin.machine.model import DEFAULT_URDF


@pytest.fixture(scope="module")
def saved(tmp_path_factory, crusher):
    r = cp.simulate("ctc", "nominal", duration=0.1, crusher=crusher)
    out = tmp_path_factory.mktemp("res") / "run"
    r.save(out)
    return r, out


def _rewrite(tmp_path, saved, **changes):
    """A copy of the saved result with arrays or metadata changed, its manifest made anew
    (so only the content lies, not the set)."""
    r, _ = saved
    arrays = {k: getattr(r, k) for k in ("t", "X", "Xd", "X_d", "Xd_d", "tau", "leg_lengths",
                                          "loop_residual", "loop_drift", "energy")}
    meta = dict(r.meta)
    for k, v in changes.items():
        if k == "meta":
            meta = v
        else:
            arrays[k] = v
    bad = cp.SimulationResult(**arrays, meta=meta)
    bad.save(tmp_path / "bad")
    return tmp_path / "bad.npz"


@pytest.mark.parametrize("change, match", [
    (lambda r: {"X": np.where(np.arange(len(r.t))[:, None] == 1, np.nan, r.X)},
     "array X is not finite"),
    (lambda r: {"t": r.t[::-1].copy()}, "time does not increase"),
    (lambda r: {"X": r.X + np.array([1000.0, 0, 0, 0, 0, 0])}, "not a run of this machine"),
    (lambda r: {"meta": {k: v for k, v in r.meta.items() if k != "omega"}},
     "no valid 'omega'"),
])
def test_a_result_that_lies_is_refused_on_load(tmp_path, saved, change, match):
    path = _rewrite(tmp_path, saved, **change(saved[0]))
    with pytest.raises(ResultError, match=match):
        cp.SimulationResult.load(path)


@pytest.mark.parametrize("files, match", [
    ([], "not a table of members"), (3, "not a table of members"),
    ({}, "does not list run.npz"),
    ({"run.npz": {"bytes": "many", "sha256": "x"}}, "is not {bytes: int"),
])
def test_a_manifest_must_list_its_member(tmp_path, saved, files, match, capsys):
    _, stem = saved
    for f in stem.parent.iterdir():
        (tmp_path / f.name).write_bytes(f.read_bytes())
    io.manifest_path(tmp_path / "run").write_text(json.dumps({"files": files}))
    with pytest.raises(ResultError, match=match):
        cp.SimulationResult.load(tmp_path / "run.npz")
    assert main(["view", "--result", str(tmp_path / "run.npz"), "--html",
                 str(tmp_path / "x.html")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("crusher-pin: error: ") and len(err.strip().splitlines()) == 1


def test_a_result_set_is_written_whole_or_not_at_all(tmp_path):
    """A writer failing half-way (a full disk) leaves no member and no manifest behind."""
    def full(tmp):
        raise OSError(28, "No space left on device")

    with pytest.raises(ResultError, match="No space left on device"):
        io.write_set(tmp_path / "run", {"run.npz": lambda p: p.write_bytes(b"x" * 100),
                                        "run.csv": lambda p: p.write_text("t\n0\n"),
                                        "run_metrics.json": full})
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("edit, match", [
    (lambda s: s.replace('<mass value="1000"/>', '<mass value="-5"/>', 1),
     r"link 'base' <inertial><mass value=\"-5\">: a mass must be >= 0"),
    (lambda s: s.replace('<origin xyz="0 0 -0.02" rpy="0 0 0"/>',
                         '<origin xyz="0 nan -0.02"/>', 1),
     r"link 'base' <visual> #1 <origin>: xyz='0 nan -0.02' must be 3"),
    (lambda s: s.replace('ixx="3.45"', 'ixx="30"', 1), "triangle inequality"),
    (lambda s: s.replace('<axis xyz="1 0 0"/>', '<axis xyz="0 0 0"/>', 1), "a zero axis"),
    (lambda s: s.replace("<robot", "<robot <", 1), "malformed URDF XML"),
])
def test_an_impossible_machine_in_a_urdf_is_refused_naming_the_element(tmp_path, edit, match):
    text = DEFAULT_URDF.read_text()
    bad = edit(text)
    assert bad != text
    path = tmp_path / "bad.urdf"
    path.write_text(bad)
    with pytest.raises(URDFError, match=match):
        cp.load_closed_chain(path)


def test_signs_and_types_are_not_dropped_silently(tmp_path):
    from crusher_pin.study import load_spec

    spec = tmp_path / "s.toml"
    spec.write_text('[study]\nkind = "grid"\ncontrollers = ["robust"]\nduration = 1.0\n'
                    '"plant.hinge_error" = -0.0005\n[vary]\ndisturbance_amplitude = [1.0]\n')
    with pytest.raises(ConfigurationError, match="hinge_error = -0.0005 m is a standard "
                                                 "deviation: it must be >= 0"):
        load_spec(spec).runs()
    with pytest.raises(ConfigurationError, match="params must be CrusherParameters"):
        cp.load(params={"mantle_mass": 182.0})
    spec.write_text('[study]\nkind = "monte_carlo"\ncontrollers = ["robust"]\nsamples = 2\n'
                    'duration = 1.0\n[vary]\n"plant.hinge_error" = { normal = [0.0, 1e-4] }\n')
    with pytest.raises(ConfigurationError, match="a standard deviation is >= 0"):
        load_spec(spec)


@pytest.mark.parametrize("argv", [
    ["simulate", "--tolerance", "1e300"], ["simulate", "--control-rate", "1e12"],
    ["simulate", "--trajectory", "fast"], ["sizing", "--material-scale", "-1"],
    ["validate", "--states", "1000000000"], ["reproduce", "--duration", "-1"],
    ["export", "--format", "sdf"],
])
def test_a_refused_command_leaves_no_output_folder(tmp_path, argv, capsys):
    out = tmp_path / "new" / "folder"
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("crusher-pin: error: ") and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "new").exists()


def test_view_of_a_bad_result_leaves_no_html_folder(tmp_path, capsys):
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    assert main(["view", "--result", str(tmp_path / "bad.npz"), "--html",
                 str(tmp_path / "new" / "page.html")]) == 2
    assert not (tmp_path / "new").exists()
