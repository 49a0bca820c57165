"""Names a study's spec and its worker tasks share: the six coordinates of an error and the
plant's scalar parameters, a real drive's parameters (below both :mod:`.spec` and
:mod:`.task`)."""

from ..machine.as_built import (  # noqa: F401 - the spec's plant names
    PLANT_COMPLIANCE,
    PLANT_DERIVED,
    PLANT_SCALARS,
)

DOFS = ("x", "y", "z", "alpha", "beta", "gamma")


def _drive_names() -> tuple:
    from dataclasses import fields

    from ..drives import ElectromechanicalParameters, HydraulicParameters

    return tuple(dict.fromkeys(f"drive.{f.name}" for cls in (HydraulicParameters,
                                                             ElectromechanicalParameters)
                               for f in fields(cls)))


#: ``drive.<name>``: a real drive's parameter (docs/drives.md), over its preset's
DRIVE_NAMES = _drive_names()
#: a row's real-drive figures over t >= t_from (NaN without the drive): the chambers' lowest
#: and highest pressure [Pa], the spool's largest opening |x_v| (1: rated), the motors' largest
#: current |i| [A]
DRIVE_METRICS = ("pressure_min", "pressure_max", "spool_peak", "current_peak")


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
