"""A law written outside the package runs everywhere a built-in one does: simulate(controller=
object, class or import path), continuous and on the digital chain, and in a study by its
import path with the same numbers; without derivatives it is still converged; what is not a
working law is refused in one line, and in a study its run fails and the study goes on."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin.errors import ConfigurationError

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(scope="module")
def pd_module():
    sys.path.insert(0, str(EXAMPLES))  # Dask's spawned workers inherit it
    try:
        import pd_gravity

        yield pd_gravity
    finally:
        sys.path.remove(str(EXAMPLES))


@pytest.fixture(scope="module")
def model(params):
    return cp.controller_model("disturbed", params)


DIGITAL = {"control_rate": 2000.0, "sensing": "encoders", "control_delay": 1}


@pytest.mark.parametrize("settings", [{}, DIGITAL], ids=["continuous", "digital"])
def test_an_object_a_class_and_a_study_by_import_path_give_the_same_run(
        pd_module, model, crusher, tmp_path, settings):
    obj = cp.simulate(controller=pd_module.PDGravity(model), scenario="disturbed",
                      duration=1.2, crusher=crusher, **settings)
    by_class = cp.simulate(controller=pd_module.PDGravity, scenario="disturbed", duration=1.2,
                           crusher=crusher, **settings)
    assert obj.meta["law_class"] == "pd_gravity:PDGravity" and obj.meta["law_name"] == "pd_gravity"
    res = cp.study.run({"study": {"kind": "list", "duration": 1.2, "scenario": "disturbed",
                                  **settings},
                        "run": [{"controller": "pd_gravity:PDGravity"}]},
                       tmp_path / "study", workers=1, progress=False)
    row = res.table.iloc[0]
    assert row["status"] == "ok", row["message"]
    for d in ("x", "z", "alpha", "gamma"):
        rms = obj.metrics()[d]["rms"]
        assert abs(by_class.metrics()[d]["rms"] - rms) <= 1e-12 * rms
        assert abs(row[f"rms_{d}"] - rms) <= 1e-12 * rms


class _Stiff(cp.Controller):
    """A boundary-layer law (the paper's robust term alone, gain 2e5 near s = 0) without
    task_linearization: too stiff to run explicitly (it would chatter in the rates)."""

    def task_force(self, t, X, Xd, ref):
        M, _, G, J = self.model.terms(X, Xd, check=False)
        s = (Xd - ref[1]) + 20.0 * (X - ref[0])
        return M @ (ref[2] - 20.0 * (Xd - ref[1])) + G - 2000.0 * s / (np.linalg.norm(s)
                                                                        + 0.01), J


def test_a_law_without_derivatives_is_within_the_engine_criterion_of_one_with_them(
        pd_module, model, crusher):
    """The compiled engine calls a user's law back: with task_linearization implicitly, without
    it explicitly (no finite differences); both within the engine's criterion, and of the
    Python reference path's (implicit, finite differences)."""
    class NoDerivatives(pd_module.PDGravity):
        task_linearization = cp.Controller.task_linearization

    explicit = cp.simulate(controller=NoDerivatives(model), scenario="disturbed", duration=1.5,
                           crusher=crusher)
    exact = cp.simulate(controller=pd_module.PDGravity(model), scenario="disturbed",
                        duration=1.5, crusher=crusher)
    assert explicit.meta["law_called"] == "explicit" and exact.meta["law_called"] == "implicit"
    assert explicit.deviations(exact) == []
    with pytest.warns(UserWarning, match="finite differences"):  # the Python path
        python = cp.simulate(controller=NoDerivatives(model), scenario="disturbed",
                             duration=1.5, crusher=crusher, backend="numpy")
    assert python.meta["law_called"] is None and explicit.deviations(python) == []


def test_a_stiff_law_without_derivatives_runs_implicitly_and_converged(model, crusher):
    """Measured stiff before the run, it is solved implicitly with finite differences (and
    says so): the tolerance divided by ten moves nothing beyond the engine's criterion."""
    with pytest.warns(UserWarning, match="finite differences"):
        r = cp.simulate(controller=_Stiff(model), scenario="disturbed", duration=0.3,
                        crusher=crusher)
    ref = cp.simulate(controller=_Stiff(model), scenario="disturbed", duration=0.3,
                      crusher=crusher, tolerance=1e-8)
    assert r.meta["law_called"] == "implicit" and r.deviations(ref) == []


def test_a_study_runs_a_law_by_import_path_with_its_keyword_arguments(pd_module, tmp_path):
    spec = {"study": {"kind": "grid", "duration": 1.2, "scenario": "disturbed",
                      "controllers": [{"law": "pd_gravity:PDGravity", "kp": 900.0, "kd": 60.0},
                                      "no_such_module:Law"]},
            "vary": {"disturbance_amplitude": [1.0]}}
    res = cp.study.run(spec, tmp_path / "s", workers=1, progress=False)
    rows = res.table.set_index("controller")
    assert rows.loc["pd_gravity:PDGravity", "status"] == "ok"
    assert rows.loc["no_such_module:Law", "status"] == "failed"  # the study went on
    msg = rows.loc["no_such_module:Law", "message"]
    assert "cannot import 'no_such_module'" in msg and "\n" not in msg
    # built with the spec's keyword arguments, as cls(model, **kwargs)
    direct = cp.simulate(controller=pd_module.PDGravity, scenario="disturbed", duration=1.2,
                         gains={"kp": 900.0, "kd": 60.0}).metrics()["z"]["rms"]
    assert abs(rows.loc["pd_gravity:PDGravity", "rms_z"] - direct) <= 1e-12 * direct


class _Raises(cp.Controller):
    def __init__(self, model, **gains):
        raise ValueError("no gains like these")

    def task_force(self, t, X, Xd, ref):  # pragma: no cover - never built
        raise AssertionError


class _WrongShape(cp.Controller):
    def task_force(self, t, X, Xd, ref):
        M, cXd, G, J = self.model.terms(X, Xd)
        return G[:3], J


class _NaN(cp.Controller):
    def task_force(self, t, X, Xd, ref):
        M, cXd, G, J = self.model.terms(X, Xd)
        return G * np.nan, J


@pytest.mark.parametrize("make, match", [
    (lambda m: object(), "is not a crusher_pin.Controller"),
    (lambda m: "no_such_module:Law", "cannot import 'no_such_module'"),
    (lambda m: "crusher_pin:NoSuchLaw", "'crusher_pin' has no 'NoSuchLaw'"),
    (lambda m: "crusher_pin:CrusherParameters", "is not a crusher_pin.Controller subclass"),
    (lambda m: _Raises, r"_Raises\(model, \*\*\{\}\) raised ValueError: no gains like these"),
    (lambda m: _WrongShape(m), "calling it at the start raised ValueError"),
    (lambda m: _NaN(m), "must give six finite forces"),
])
def test_what_is_not_a_working_law_is_refused_in_one_line(model, crusher, make, match):
    with pytest.raises(ConfigurationError, match=match) as info:
        cp.simulate(controller=make(model), scenario="disturbed", duration=0.1, crusher=crusher)
    assert "\n" not in str(info.value)
