"""Names a study's spec and its worker tasks share: the six coordinates of an error and the
plant's scalar parameters (below both :mod:`.spec` and :mod:`.task`)."""

from ..machine.as_built import (  # noqa: F401 - the spec's plant names
    PLANT_COMPLIANCE,
    PLANT_DERIVED,
    PLANT_SCALARS,
)

DOFS = ("x", "y", "z", "alpha", "beta", "gamma")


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
