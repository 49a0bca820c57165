"""The machine as built: the nominal parameters with a real machine's deviations applied
(what a plant in a study, a Monte Carlo over machines or a calibration campaign is)."""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from .parameters import CrusherParameters

#: plant-side names: scalar parameters of the real machine that a plant setting replaces (SI)
PLANT_SCALARS = ("mantle_mass", "mantle_com_height", "cylinder_mass", "cylinder_com", "rod_mass",
                 "rod_com", "gravity", "effort_limit")


def plant_parameters(nominal_params: CrusherParameters, plant: dict) -> CrusherParameters:
    """The real machine's parameters: the nominal ones with the ``plant.`` settings applied.

    Scalars replace the nominal value (SI); ``mantle_mass_factor`` and
    ``mantle_inertia_factor`` scale the mantle's mass and inertia, ``mantle_com_offset`` [m] is
    added to its CoM height, ``leg_mass_factor`` scales the cylinder and rod masses;
    ``hinge_error`` [m] adds to every base and mantle hinge point an offset hinge_error·n (hinge_error >= 0),
    n drawn from N(0, 1) per coordinate by the generator seeded by ``plant["seed"]`` (so one
    seed is one pattern of offsets, scaled by the error); ``encoder_offset`` [m] (>= 0) is the
    σ of each encoder's constant zero offset (an incremental encoder homed against a reference),
    drawn from the seed's own second stream. Raises
    :class:`~crusher_pin.errors.ParameterError` for an impossible machine.
    """
    changes: dict = {n: float(plant[n]) for n in PLANT_SCALARS if n in plant}
    if "mantle_mass_factor" in plant:
        changes["mantle_mass"] = float(plant["mantle_mass_factor"]) * changes.get(
            "mantle_mass", nominal_params.mantle_mass)
    if "mantle_com_offset" in plant:
        changes["mantle_com_height"] = float(plant["mantle_com_offset"]) + changes.get(
            "mantle_com_height", nominal_params.mantle_com_height)
    if "mantle_inertia_factor" in plant:
        f = float(plant["mantle_inertia_factor"])
        changes["mantle_inertia"] = tuple(f * i for i in nominal_params.mantle_inertia)
    if "leg_mass_factor" in plant:
        f = float(plant["leg_mass_factor"])
        changes["cylinder_mass"] = f * changes.get("cylinder_mass", nominal_params.cylinder_mass)
        changes["rod_mass"] = f * changes.get("rod_mass", nominal_params.rod_mass)
    if float(plant.get("hinge_error", 0.0)) < 0:
        raise ParameterError(f"hinge_error = {plant['hinge_error']!r} m is a standard deviation: "
                             f"it must be >= 0 (a negative value would silently be its size)")
    if plant.get("hinge_error"):
        rng = np.random.default_rng(int(plant["seed"]))
        sigma = float(plant["hinge_error"])
        changes["base_offsets"] = sigma * rng.standard_normal((6, 3))
        changes["mantle_offsets"] = sigma * rng.standard_normal((6, 3))
    if float(plant.get("encoder_offset", 0.0)) < 0:
        raise ParameterError(f"encoder_offset = {plant['encoder_offset']!r} m is a standard "
                             f"deviation: it must be >= 0")
    if plant.get("encoder_offset"):  # its own stream: the hinge pattern of a seed is kept
        rng = np.random.default_rng((int(plant["seed"]), 1))
        changes["encoder_offsets"] = tuple(float(plant["encoder_offset"])
                                           * rng.standard_normal(6))
    return nominal_params.replace(**changes) if changes else nominal_params
