"""The crusher as FMUs (FMI 2.0 co-simulation) for Simulink, OpenModelica, Dymola and every FMI
tool: the machine (:func:`export_plant`) and its digital controller (:func:`export_controller`),
each its C model without Python, its sources and the binary for this platform
(README, "Use it in Simulink / OpenModelica"; :mod:`.build`, :mod:`.tables`).

``crusher-pin export --format fmu --out DIR`` writes both (:func:`crusher_pin.sim.fmu_export`
builds the controller of a run's configuration first).
"""

from __future__ import annotations

from pathlib import Path

from .build import compiler, platform_folder, write_fmu
from .tables import PLANT_MAX_SUBSTEP, PLANT_TOLERANCE, controller_table, plant_table

PLANT = "crusher_plant"
CONTROLLER = "crusher_controller"


def export_plant(path: str | Path, params, trajectory, bed=None, X0=None, Xd0=None,
                 stop: float = 3.0, version: int = 2) -> Path:
    """``path`` (crusher_plant.fmu): the machine ``params`` as an FMU; ``trajectory`` gives
    the disturbance's frequency, ``bed`` (a scale-1 :class:`~crusher_pin.loads.MaterialLoad`
    for that trajectory, or None) the bed it can switch on; start at (X0, Ẋ0) (default home at
    rest). ``stop`` [s] the default experiment's length; ``version`` FMI 2.0 or 3.0."""
    table, data = plant_table(params, trajectory, bed, X0, Xd0)
    return write_fmu(Path(path), PLANT, table, data,
                     "The 6-DOF robotic crusher (a cone crusher on a Stewart-Gough platform): "
                     "the Lagrange model of the machine, inputs the six leg forces [N], outputs "
                     "the mantle's pose and rate, the leg lengths and rates, the bed's load",
                     step=5e-4, stop=stop, version=version)


def export_controller(path: str | Path, digital, X0=None, Xd0=None, hold: bool = False,
                      stop: float = 3.0, version: int = 2) -> Path:
    """``path`` (crusher_controller.fmu): the digital controller ``digital`` (a
    :class:`~crusher_pin.control.chain.DigitalController`) as an FMU stepped at its sample
    period; its estimate starts at (X0, Ẋ0), ``hold`` its delay line at the holding force."""
    table, data, kind = controller_table(digital, X0, Xd0, hold)
    extra = {"FMU_LAW": kind, "FMU_LAW_LENGTH": _law_length(kind)}
    return write_fmu(Path(path), CONTROLLER, table, data,
                     f"The robotic crusher's digital controller ({type(digital.law).__name__} "
                     f"at {digital.rate:g} Hz): inputs the six leg encoders' readings [m], "
                     f"outputs the force commands [N] and the pose estimate",
                     step=1.0 / digital.rate, stop=stop, extra=extra, version=version)


def _law_length(kind: int) -> int:
    return {0: 14, 1: 6, 2: 3}[kind]  # crusher_pin/_ext/laws.h, crusher_chain.h


__all__ = ["CONTROLLER", "PLANT", "PLANT_MAX_SUBSTEP", "PLANT_TOLERANCE", "compiler",
           "controller_table", "export_controller", "export_plant", "plant_table",
           "platform_folder", "write_fmu"]
