"""The machine as built: the nominal parameters with a real machine's deviations applied
(what a plant in a study, a Monte Carlo over machines or a calibration campaign is).

Every key :func:`plant_parameters` takes is in :data:`PLANT_KEYS`, with its unit; a key it does
not know is refused naming the closest known one, so a typo never simulates the nominal
machine in silence. Bounds beyond the physical ones are plausibility bounds, each stated where
it is checked (:data:`MAX_HINGE_ERROR_FRACTION`, :data:`MAX_ENCODER_OFFSET_FRACTION`).
"""

from __future__ import annotations

import difflib
import math
import numbers
from collections.abc import Callable

import numpy as np

from ..errors import ConfigurationError, ParameterError
from .parameters import CrusherParameters, six_values

#: plant-side names: scalar parameters of the real machine that a plant setting replaces (SI)
_SCALAR_UNITS = {"mantle_mass": "kg", "mantle_com_height": "m", "cylinder_mass": "kg",
                 "cylinder_com": "m", "rod_mass": "kg", "rod_com": "m", "gravity": "m/s²",
                 "effort_limit": "N"}
PLANT_SCALARS = tuple(_SCALAR_UNITS)
#: the plant settings derived from the nominal machine: name -> what it means [unit]
PLANT_DERIVED = {
    "mantle_mass_factor": "× the nominal mantle mass [-]",
    "mantle_inertia_factor": "× the nominal mantle inertia [-]",
    "mantle_com_offset": "added to the nominal mantle CoM height [m]",
    "leg_mass_factor": "× the nominal cylinder and rod masses [-]",
    "hinge_error": "standard deviation of a random offset of every hinge point [m]",
    "encoder_offset": "standard deviation of each encoder's random zero offset [m]",
}
#: the machine's compliance (docs/elasticity.md): a number or six (one a leg) [unit]
PLANT_COMPLIANCE = {"leg_stiffness": "N/m", "leg_damping": "N·s/m", "drive_mass": "kg",
                    "hinge_stiffness": "N/m", "hinge_damping": "N·s/m"}
#: CHOSEN: the compliance of the reference elastic machine (``crusher-pin modes`` without
#: --plant-params; docs/elasticity.md): 150 N/µm legs (between the ≈76 N/µm oil column of a
#: 63 mm cylinder and a 40 × 10 ball screw's 220-280 N/µm), 2 kN·s/m on each (≈3.6 % of
#: critical for the drive side on its spring), a 5 kg drive side (piston, rod end and oil),
#: 300 N/µm hinges (a spherical hinge and its bracket, 100-500 N/µm) with 700 N·s/m (≈2 % of
#: critical for a 1 kg socket: an undamped one rings for ever, a pole on the unit circle)
REFERENCE_COMPLIANCE = {"leg_stiffness": 1.5e8, "leg_damping": 2e3, "drive_mass": 5.0,
                        "hinge_stiffness": 3e8, "hinge_damping": 700.0}
#: every key of a plant's settings: the scalars, the derived ones, the compliance and the seed
#: of the random offsets (a whole number >= 0, needed by hinge_error and encoder_offset when
#: they are > 0)
PLANT_KEYS = (*PLANT_SCALARS, *PLANT_DERIVED, *PLANT_COMPLIANCE, "seed")
#: a hinge_error above this fraction of the smaller hinge-circle radius is refused (CHOSEN: a
#: machine whose hinges sit centimetres off the drawing is a different design, not a
#: manufacturing error; 0.1 × 0.28 m = 28 mm, 50× the 0.5 mm the studies use)
MAX_HINGE_ERROR_FRACTION = 0.1
#: an encoder_offset above this fraction of the stroke is refused (CHOSEN: 0.1 × 0.1 m =
#: 10 mm, 20× the 0.5 mm of the calibration studies; homing against a reference is better)
MAX_ENCODER_OFFSET_FRACTION = 0.1


def _plain(key: str) -> str:
    return key


def _value(label: Callable[[str], str], key: str, value: object, unit: str) -> float:
    """A finite real number (NumPy scalars included, booleans not) as a float."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ConfigurationError(f"{label(key)} = {value!r:.60} must be a number [{unit}]")
    v = float(value)
    if not math.isfinite(v):
        raise ConfigurationError(f"{label(key)} = {value!r} [{unit}] must be finite")
    return v


def check_plant(plant: dict, nominal_params: CrusherParameters,
                label: Callable[[str], str] = _plain) -> dict:
    """The plant settings ``plant`` as floats (the seed an int), every key known, every value a
    finite number within its bounds and every dependent key there; else a one-line
    :class:`~crusher_pin.errors.ConfigurationError` naming the setting as ``label(key)`` (the
    command line passes its flag's spelling) with its value and the rule."""
    if not isinstance(plant, dict):
        raise ConfigurationError(f"plant settings must be a dict of names to values, got "
                                 f"{type(plant).__name__} {plant!r:.60}")
    unknown = [k for k in plant if k not in PLANT_KEYS]
    if unknown:
        k = unknown[0]
        close = difflib.get_close_matches(str(k), PLANT_KEYS, n=1)
        hint = f" (did you mean {label(close[0])!r}?)" if close else ""
        raise ConfigurationError(f"unknown plant setting {label(str(k))!r}{hint}; known: "
                                 f"{', '.join(PLANT_KEYS)}")
    out: dict = {}
    for key, value in plant.items():
        if key == "seed":
            if isinstance(value, (bool, np.bool_)) or not (
                    isinstance(value, numbers.Integral) or isinstance(value, float)
                    and value.is_integer()) or value < 0:
                raise ConfigurationError(f"{label('seed')} = {value!r:.60} must be a whole "
                                         f"number >= 0")
            out[key] = int(value)
            continue
        if key in PLANT_COMPLIANCE:
            unit = PLANT_COMPLIANCE[key]
            try:
                if key == "drive_mass":
                    v = _value(label, key, value, unit)
                    if v <= 0:
                        raise ConfigurationError(f"{label(key)} = {value!r} kg must be > 0 (the "
                                                 f"moving mass on a leg spring's drive side)")
                    out[key] = v
                else:
                    out[key] = six_values(label(key), value, key.endswith("stiffness"), unit)
            except ParameterError as exc:
                raise ConfigurationError(str(exc)) from None
            continue
        unit = _SCALAR_UNITS.get(key) or PLANT_DERIVED[key].rpartition("[")[2].rstrip("]")
        v = _value(label, key, value, unit)
        if key in ("hinge_error", "encoder_offset") and v < 0:
            raise ConfigurationError(f"{label(key)} = {value!r} m is a standard deviation: it "
                                     f"must be >= 0 (a negative value would silently be its "
                                     f"size)")
        if key in ("mantle_mass_factor", "mantle_inertia_factor") and v <= 0:
            raise ConfigurationError(f"{label(key)} = {value!r} must be > 0 (a mantle needs "
                                     f"mass and inertia)")
        if key == "leg_mass_factor" and v < 0:
            raise ConfigurationError(f"{label(key)} = {value!r} must be >= 0")
        out[key] = v
    p = nominal_params
    radius = min(p.base_radius, p.mantle_radius)
    bounds = (("hinge_error", MAX_HINGE_ERROR_FRACTION * radius,
               f"{MAX_HINGE_ERROR_FRACTION:g} × the smaller hinge-circle radius "
               f"{radius:g} m"),
              ("encoder_offset", MAX_ENCODER_OFFSET_FRACTION * (p.stroke_max - p.stroke_min),
               f"{MAX_ENCODER_OFFSET_FRACTION:g} × the stroke "
               f"{p.stroke_max - p.stroke_min:g} m"))
    for key, bound, rule in bounds:
        if out.get(key, 0.0) > bound:
            raise ConfigurationError(f"{label(key)} = {out[key]:g} m is implausible: a "
                                     f"manufacturing error is at most {bound:g} m ({rule})")
        if out.get(key) and "seed" not in out:
            raise ConfigurationError(f"{label(key)} = {out[key]:g} m draws random offsets: it "
                                     f"needs {label('seed')} (a whole number >= 0: which "
                                     f"machine)")
    return out


def plant_parameters(nominal_params: CrusherParameters, plant: dict,
                     label: Callable[[str], str] = _plain) -> CrusherParameters:
    """The real machine's parameters: the nominal ones with the ``plant.`` settings applied.

    Scalars replace the nominal value (SI); ``mantle_mass_factor`` and
    ``mantle_inertia_factor`` scale the mantle's mass and inertia, ``mantle_com_offset`` [m] is
    added to its CoM height, ``leg_mass_factor`` scales the cylinder and rod masses;
    ``hinge_error`` [m] adds to every base and mantle hinge point an offset hinge_error·n
    (hinge_error >= 0), n drawn from N(0, 1) per coordinate by the generator seeded by
    ``plant["seed"]`` (so one seed is one pattern of offsets, scaled by the error);
    ``encoder_offset`` [m] (>= 0) is the σ of each encoder's constant zero offset (an
    incremental encoder homed against a reference), drawn from the seed's own second stream.
    The compliance (:data:`PLANT_COMPLIANCE`: ``leg_stiffness`` [N/m], ``leg_damping``
    [N·s/m], ``drive_mass`` [kg], ``hinge_stiffness`` [N/m], ``hinge_damping`` [N·s/m]; a
    number or six) makes the elastic machine (docs/elasticity.md).
    The keys are :data:`PLANT_KEYS`; each is checked first (:func:`check_plant`, messages name
    it as ``label(key)``). Raises :class:`~crusher_pin.errors.ConfigurationError` for a setting
    and :class:`~crusher_pin.errors.ParameterError` for a machine that cannot be built, naming
    the settings that made it.
    """
    plant = check_plant(plant, nominal_params, label)
    changes: dict = {n: plant[n] for n in (*PLANT_SCALARS, *PLANT_COMPLIANCE) if n in plant}
    if "mantle_mass_factor" in plant:
        changes["mantle_mass"] = plant["mantle_mass_factor"] * changes.get(
            "mantle_mass", nominal_params.mantle_mass)
    if "mantle_com_offset" in plant:
        changes["mantle_com_height"] = plant["mantle_com_offset"] + changes.get(
            "mantle_com_height", nominal_params.mantle_com_height)
    if "mantle_inertia_factor" in plant:
        f = plant["mantle_inertia_factor"]
        changes["mantle_inertia"] = tuple(f * i for i in nominal_params.mantle_inertia)
    if "leg_mass_factor" in plant:
        f = plant["leg_mass_factor"]
        changes["cylinder_mass"] = f * changes.get("cylinder_mass", nominal_params.cylinder_mass)
        changes["rod_mass"] = f * changes.get("rod_mass", nominal_params.rod_mass)
    if plant.get("hinge_error"):
        rng = np.random.default_rng(plant["seed"])
        sigma = plant["hinge_error"]
        changes["base_offsets"] = sigma * rng.standard_normal((6, 3))
        changes["mantle_offsets"] = sigma * rng.standard_normal((6, 3))
    if plant.get("encoder_offset"):  # its own stream: the hinge pattern of a seed is kept
        rng = np.random.default_rng((plant["seed"], 1))
        changes["encoder_offsets"] = tuple(plant["encoder_offset"] * rng.standard_normal(6))
    if not changes:
        return nominal_params
    try:
        return nominal_params.replace(**changes)
    except (ParameterError, ConfigurationError) as exc:  # name the cause, then the consequence
        given = ", ".join(f"{label(k)} = {v:g}" if isinstance(v, (int, float)) else
                          f"{label(k)} = {list(v)}" for k, v in plant.items())
        raise type(exc)(f"the plant settings {given} give a machine that cannot be built: "
                        f"{exc}") from None
