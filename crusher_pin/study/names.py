"""Names a study's spec and its worker tasks share: the six coordinates of an error and the
plant's scalar parameters (below both :mod:`.spec` and :mod:`.task`)."""

DOFS = ("x", "y", "z", "alpha", "beta", "gamma")
#: plant-side names: scalar parameters of the real machine (factors and errors of it are in
#: :data:`crusher_pin.study.spec.PLANT_DERIVED`)
PLANT_SCALARS = ("mantle_mass", "mantle_com_height", "cylinder_mass", "cylinder_com", "rod_mass",
                 "rod_com", "gravity", "effort_limit")


def salib(module: str):
    """SALib's ``module`` (``"sample.sobol"``, ``"analyze.sobol"``), or a one-line
    :class:`~crusher_pin.errors.ConfigurationError` naming the extra that installs it."""
    import importlib

    from ..errors import ConfigurationError

    try:
        return importlib.import_module(f"SALib.{module}")
    except ImportError:
        raise ConfigurationError("Sobol' studies need SALib, which the core install leaves out: "
                                 "pip install 'crusher-pin[sobol]'") from None
