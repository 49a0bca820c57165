"""Real drives for the legs (docs/drives.md): a valve-controlled hydraulic cylinder
(:mod:`.hydraulic`) and a servo motor on a ball screw (:mod:`.electromechanical`), each with
its own force loop, run by the elastic plant on the springs and moving mass they make.

``drive = "ideal"`` (the commanded force acts) and ``"lag"`` (a first-order force loop,
``actuator_bandwidth``) are the digital chain's own (crusher_pin.control.chain.actuators).
A real drive's parameters come from its preset for the machine — ``"paper"`` for a machine
rated at most :data:`PAPER_RATING` (the published 10 kN legs), ``"production"`` above
(50 kN legs) — with ``drive_params`` over them.
"""

from __future__ import annotations

from .base import Drive, replace_checked
from .electromechanical import ElectromechanicalDrive, ElectromechanicalParameters
from .hydraulic import HydraulicDrive, HydraulicParameters

DRIVES = ("ideal", "lag", "hydraulic", "electromechanical")
REAL_DRIVES = ("hydraulic", "electromechanical")
#: [N] the largest effort limit the "paper" presets are for
PAPER_RATING = 1e4

#: the presets (docs/drives.md gives each value's source or marks it CHOSEN)
PRESETS = {
    "hydraulic": {
        "production": HydraulicParameters(),
        # CHOSEN, as the production leg's, scaled to 12.8 kN at 160 bar
        "paper": HydraulicParameters(
            bore_m=0.032, rod_m=0.018, supply_pa=16e6, rated_flow_m3_s=10.0 / 60000.0,
            valve_hz=150.0, coulomb_n=130.0, viscous_n_s_m=500.0, piston_mass_kg=2.0,
            rod_stiffness_n_m=1.2e8, rod_damping_n_s_m=620.0, force_loop_hz=50.0),
    },
    "electromechanical": {
        "paper": ElectromechanicalParameters(),
        # CHOSEN: a motor of the same family with twice the SGMSH-50AA's torque constant and
        # inertia (no datasheet read for a 10 kW servo)
        "production": ElectromechanicalParameters(
            rotor_inertia_kg_m2=24.6e-4, torque_constant_n_m_a=1.20, coulomb_n=500.0,
            viscous_n_s_m=2000.0),
    },
}


def drive_parameters(name: str, preset: str, given: dict | None = None):
    """The parameters of drive ``name`` from ``preset`` ("paper" or "production") with the
    values ``given`` over them (checked: unknown names and bad values refused)."""
    return replace_checked(PRESETS[name][preset], given)


def preset_for(machine) -> str:
    """The preset for the machine of parameters ``machine``: "paper" if it is rated at most
    :data:`PAPER_RATING`, else "production"."""
    return "paper" if machine.effort_limit <= PAPER_RATING else "production"


def make_drive(name: str, given: dict | None, machine) -> Drive:
    """The six drives ``name`` for the machine of parameters ``machine`` (its effort limit
    picks the preset, its shortest leg is the pistons' full retraction)."""
    params = drive_parameters(name, preset_for(machine), given)
    if name == "hydraulic":
        return HydraulicDrive(params, machine.stroke_min)
    return ElectromechanicalDrive(params)


def drive_machine(drive: Drive, machine):
    """The elastic machine ``drive`` makes of the machine of parameters ``machine``: its
    stiffness and damping on the legs, its moving mass on their drive side (compliant hinges
    kept; leg springs the parameters had are the drive's now)."""
    from ..machine.model import build

    return build(machine.replace(leg_stiffness=drive.stiffness, leg_damping=drive.damping,
                                 drive_mass=drive.moving_mass))


__all__ = ["DRIVES", "Drive", "ElectromechanicalDrive", "ElectromechanicalParameters",
           "HydraulicDrive", "HydraulicParameters", "PAPER_RATING", "PRESETS", "REAL_DRIVES",
           "drive_machine", "drive_parameters", "make_drive", "preset_for"]
