"""A real controller's signal chain: sensor -> estimator -> law -> delay -> actuator.

:class:`DigitalController` composes them at the control rate; each piece is a small object
with ``reset()`` and one step method (docs/adrc.md has the conventions and the design).
"""

from .actuators import DelayLine, ForceActuator
from .digital import DigitalController
from .observer import ExtendedStateObserver, current_gains, transition
from .sensors import EncoderSensor, IdealSensor

__all__ = ["DelayLine", "DigitalController", "EncoderSensor", "ExtendedStateObserver",
           "ForceActuator", "IdealSensor", "current_gains", "transition"]
