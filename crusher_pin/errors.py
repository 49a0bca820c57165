"""The package's exceptions: one base class, each subclass also a built-in.

Every error carries the offending value and the limit it broke, so a caller
(or the command line) can print one line that says what to fix.
"""

from __future__ import annotations


class CrusherError(Exception):
    """Base class of every error crusher-pin raises."""


def prefixed(exc: CrusherError, cause: str) -> CrusherError:
    """The same kind of error as ``exc`` with ``cause`` said first: "cause: message" (for a
    caller that knows which of the user's settings led to it). Its own attributes are kept."""
    new = type(exc).__new__(type(exc))
    new.__dict__.update(exc.__dict__)
    Exception.__init__(new, f"{cause}: {exc}")
    return new


class InvalidInputError(CrusherError, ValueError):
    """An argument has the wrong shape, is not finite, or is out of its domain."""


class ParameterError(CrusherError, ValueError):
    """A physical parameter is invalid (negative mass, coincident hinges, ...)."""


class URDFError(CrusherError, ValueError):
    """A URDF file or one of its ``<loop_joint>`` declarations is malformed."""


class WorkspaceError(CrusherError, ValueError):
    """A requested pose lies outside the crusher's workspace."""


class StrokeLimitError(WorkspaceError):
    """An actuator length is outside its stroke [m]."""

    def __init__(self, leg: int, length: float, lower: float, upper: float) -> None:
        self.leg, self.length, self.lower, self.upper = leg, length, lower, upper
        super().__init__(
            f"leg {leg} length {length:.6g} m outside stroke [{lower:.6g}, {upper:.6g}] m"
        )


class JointLimitError(WorkspaceError):
    """A base universal joint is tilted beyond its cone limit [rad]."""

    def __init__(self, leg: int, angle: float, limit: float) -> None:
        self.leg, self.angle, self.limit = leg, angle, limit
        super().__init__(
            f"leg {leg} hinge tilt {angle * 57.29577951308232:.4g} deg from its home "
            f"direction exceeds the cone limit {limit * 57.29577951308232:.4g} deg"
        )


class SingularityError(WorkspaceError):
    """The pose is at or too near a singular configuration."""

    def __init__(self, condition: float, limit: float) -> None:
        self.condition, self.limit = condition, limit
        super().__init__(
            f"configuration too close to a singularity: Jacobian condition number "
            f"{condition:.4g} exceeds the limit {limit:.4g}"
        )


class ConvergenceError(CrusherError, RuntimeError):
    """An iterative solver did not reach its tolerance."""


class ControllerError(CrusherError, RuntimeError):
    """A control law failed during a run: it raised, or its forces (or their derivatives) are
    not six finite numbers. The message names the law, the time and what it returned."""


class ConfigurationError(CrusherError, ValueError):
    """A simulation, controller or command-line setting is invalid."""


class ResultError(CrusherError, ValueError):
    """A result file is unreadable, incomplete, or not one crusher-pin wrote."""


class StudyError(CrusherError, RuntimeError):
    """A study could not be carried out: no scheduler, no workers, runs lost or interrupted."""


class StudyInterrupted(StudyError):
    """A study was stopped (Ctrl-C) before every run finished; the finished ones are kept."""
