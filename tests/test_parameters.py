"""The parameter file converts to SI once and every field is validated."""

from __future__ import annotations

import math

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin.errors import ParameterError


def test_paper_values_are_converted_to_si(params):
    assert params.mantle_mass == 182.0
    assert params.mantle_inertia == pytest.approx((3.45, 3.45, 5.09), rel=1e-15)
    assert params.home_height == pytest.approx(0.27393, rel=1e-15)
    assert params.mantle_com_height == pytest.approx(0.1039, rel=1e-15)
    assert (params.cylinder_com, params.rod_com) == pytest.approx((0.12113, 0.11248), rel=1e-15)
    assert params.base_angles[0] == pytest.approx(math.radians(-10.0), rel=1e-15)


def test_home_pose_and_hinge_points(params):
    np.testing.assert_array_equal(params.home_pose, [0, 0, 0.27393, 0, 0, 0])
    np.testing.assert_allclose(np.linalg.norm(params.base_points, axis=1), 0.35, rtol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(params.mantle_points, axis=1), 0.28, rtol=1e-15)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"mantle_mass": -1.0}, "mantle_mass = -1.0 must be finite and > 0"),
        ({"rod_mass": float("nan")}, "rod_mass = nan must be finite and >= 0"),
        ({"mantle_inertia": (1.0, 1.0, 3.0)}, "triangle inequality"),
        ({"base_angles": (0.0, 0.0, 2.0, 3.0, 4.0, 5.0)}, "base hinge points 1 and 2 coincide"),
        ({"mantle_angles": (0.0, 1.0, 2.0)}, "mantle_angles must hold six"),
        ({"stroke_max": 0.30}, "stroke .* is empty"),
        ({"stroke_max": 0.35}, r"home length of leg 1 = 0.354673 m outside stroke"),
    ],
)
def test_invalid_parameters_are_rejected(params, change, match):
    with pytest.raises(ParameterError, match=match):
        params.replace(**change)


def test_scaled_copies_mass_and_inertia(params):
    wrong = params.scaled(mantle=0.8, legs=0.0)
    assert wrong.mantle_mass == pytest.approx(0.8 * 182.0)
    assert wrong.mantle_inertia[2] == pytest.approx(0.8 * 5.09)
    assert wrong.cylinder_mass == wrong.rod_mass == 0.0
    assert params.mantle_mass == 182.0  # frozen original untouched


def test_unreadable_file_names_the_path(tmp_path):
    bad = tmp_path / "broken.toml"
    bad.write_text("[mantle]\nmass_kg = 182\n")
    with pytest.raises(ParameterError, match="broken.toml: missing or malformed entry"):
        cp.CrusherParameters.from_file(bad)
    with pytest.raises(ParameterError, match="cannot read parameter file"):
        cp.CrusherParameters.from_file(tmp_path / "absent.toml")
