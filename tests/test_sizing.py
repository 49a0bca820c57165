"""Actuator sizing (crusher_pin.reports.sizing, `crusher-pin sizing`): perfect tracking of an
operating point under the calibrated bed, checked against an independent evaluation."""

from __future__ import annotations

import json

import numpy as np
import pytest

from crusher_pin.cli import main
from crusher_pin.control.trajectory import PrecessionTrajectory, preset
from crusher_pin.errors import ConfigurationError
from crusher_pin.loads import MaterialLoad
from crusher_pin.machine.lagrange import LagrangeModel
from crusher_pin.reports import sizing

LEG_KEYS = {"peak_force_n", "rms_force_n", "peak_speed_m_s", "peak_power_w", "mean_power_w",
            "positive_work_per_cycle_j", "energy_per_cycle_j"}


@pytest.fixture(scope="module")
def production(crusher):
    return sizing.size(crusher, "production", samples=180)


def test_the_peak_force_is_the_inverse_dynamics_under_the_bed(crusher, production):
    """The Lagrange model's τ = J⁻ᵀ(M·Ẍ + C·Ẋ + G − Q_bed) along the same instants, with the
    NumPy bed (not the compiled one the sizing uses)."""
    p = crusher.params
    traj = PrecessionTrajectory(*preset("production"), params=p)
    bed = MaterialLoad.for_trajectory(p.chamber, p.bed, traj, backend="numpy")
    lagrange = LagrangeModel(p, backend="numpy")
    T = traj.period
    t = 2 * T + T * np.arange(180) / 180
    X, Xd, Xdd = traj(t)
    Q = np.array([bed(float(ti), x, v) for ti, x, v in zip(t, X, Xd)])
    tau = lagrange.inverse_dynamics(X, Xd, Xdd, disturbance=Q)
    legs = production["legs"]
    assert [leg["peak_force_n"] for leg in legs] == pytest.approx(
        np.abs(tau).max(axis=0), rel=1e-9)
    speed = np.einsum("nij,nj->ni", lagrange.jacobian(X), Xd)
    power = tau * speed
    assert [leg["positive_work_per_cycle_j"] for leg in legs] == pytest.approx(
        T * np.maximum(power, 0).mean(axis=0), rel=1e-8)
    assert [leg["peak_speed_m_s"] for leg in legs] == pytest.approx(
        np.abs(speed).max(axis=0), rel=1e-12)


def test_the_production_point_draws_the_calibrated_power_and_balances(production):
    m = production["machine"]
    op = production["operating_point"]
    assert op["eccentric_speed_rpm"] == pytest.approx(356.0)
    # the calibration: 30 kW into the bed at the production point (docs/crushing.md)
    assert m["mean_power_w"] == pytest.approx(30e3, rel=0.01)
    assert abs(m["balance"]) < 0.01  # over a period all the actuators' work goes to the bed
    assert m["positive_work_per_cycle_j"] >= m["energy_per_cycle_j"] > 0
    assert m["peak_speed_m_s"] < production["rating_speed_m_s"]  # the motion is within rating
    assert m["peak_force_n"] > production["rating_force_n"]  # the load is not
    assert len(production["legs"]) == 6 and all(LEG_KEYS <= set(leg)
                                                for leg in production["legs"])


def test_bad_input_is_refused(crusher):
    with pytest.raises(ConfigurationError, match="unknown trajectory 'fast'"):
        sizing.size(crusher, "fast")
    with pytest.raises(ConfigurationError, match="material_scale = -1"):
        sizing.size(crusher, "paper", -1.0)
    with pytest.raises(ConfigurationError, match="material_scale = nan"):
        sizing.size(crusher, "paper", float("nan"))


def test_the_command_writes_the_sizing_and_refuses_bad_ratings(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(["sizing", "--trajectory", "paper", "--rating-force", "5000",
                 "--out", str(out)]) == 0
    data = json.loads((out / "sizing.json").read_text())
    assert {"operating_point", "legs", "rating_force_n", "rating_speed_m_s"} <= set(data)
    assert data["rating_force_n"] == 5000.0 and data["within_rating"] is True
    assert (out / "sizing.png").stat().st_size > 10_000
    assert "paper: 60 rpm" in capsys.readouterr().out
    for argv, message in ((["--rating-force", "-1"], "--rating-force -1.0 must be finite"),
                          (["--rating-speed", "inf"], "--rating-speed inf must be finite"),
                          (["--material-scale", "-2"], "material_scale = -2.0 must be"),
                          (["--trajectory", "fast"], "unknown trajectory 'fast'")):
        assert main(["sizing", *argv, "--out", str(tmp_path / "bad")]) == 2
        err = capsys.readouterr().err
        assert err.startswith("crusher-pin: error: ") and message in err
        assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "bad").exists()
