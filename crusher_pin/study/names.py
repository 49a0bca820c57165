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
#: ``fault.<field>``: one fault injected in each run (docs/faults.md), gathered into
#: ``faults = [{kind, leg, time[, value]}]``; ``fault`` a table of some of them (a grid of
#: kinds with their values), the fields over it
FAULT_NAMES = ("fault", "fault.kind", "fault.leg", "fault.time", "fault.value")
#: a row's fault figures (NaN where none applies): when the supervisor detected the run's
#: first event after its onset [s], how many false alarms it raised, when a run that failed
#: after a detected fault ended [s], the legs' least margin to their stroke [m] and the
#: least closed-side setting [m] over the whole run
FAULT_METRICS = ("detected_after", "false_alarms", "ended_at", "stroke_margin", "css_min")
#: a row's real-drive figures over t >= t_from (NaN without the drive): the chambers' lowest
#: and highest pressure [Pa], the spool's largest opening |x_v| (1: rated), the motors' largest
#: current |i| [A]
DRIVE_METRICS = ("pressure_min", "pressure_max", "spool_peak", "current_peak")
#: a row's learnt-bed figures over t >= t_from (NaN without a bed estimator): the estimate's
#: RMS and largest error against the plant's bed factor, and the last time it was more than
#: 5 % off (its convergence, for a profile that changes once) [s]
BED_METRICS = ("bed_error_rms", "bed_error_max", "bed_error_last")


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
