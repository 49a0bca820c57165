"""The engines a run's plant comes from, behind one protocol (:mod:`.base`): Pinocchio's
constrained tree (:mod:`.pinocchio`, the default and the compiled engine), the paper's Lagrange
model (:mod:`.lagrange`, the independent check as a plant), MuJoCo (:mod:`.mujoco`), Drake
(:mod:`.drake`) and a plant FMU (:mod:`.fmu`). MuJoCo, Drake and FMPy are optional: their
modules import them on first use, and asking for one that is not installed says which extra to
install."""

from __future__ import annotations

from ...drives import REAL_DRIVES, drive_machine, make_drive
from ...errors import ConfigurationError
from ..config import ENGINES, SimulationConfig
from .base import Plant, PlantCaps, PlantOutputs, PlantStatus, check_settings

#: the extra that installs an optional engine
EXTRAS = {"mujoco": "mujoco", "drake": "drake", "fmu": "fmu"}


def make_plant(cfg: SimulationConfig, crusher) -> Plant:
    """The plant of ``cfg.engine`` for ``crusher``, its settings checked against what the
    engine takes (:func:`~.base.check_settings`)."""
    engine = cfg.engine
    if cfg.drive in REAL_DRIVES:  # a real drive: the elastic machine it makes, on Pinocchio
        from .elastic import ElasticPlant

        drive = make_drive(cfg.drive, cfg.drive_params, crusher.params)
        plant = ElasticPlant(drive_machine(drive, crusher.params), cfg, drive)
        check_settings(plant.caps, cfg, SimulationConfig())
        return plant
    if getattr(crusher, "elastic", None) is not None and engine in ("pinocchio", "lagrange"):
        from .elastic import ElasticPlant, LagrangeElasticPlant  # the elastic machine

        plant = (ElasticPlant if engine == "pinocchio" else LagrangeElasticPlant)(crusher, cfg)
        check_settings(plant.caps, cfg, SimulationConfig())
        return plant
    if engine == "pinocchio":
        from .pinocchio import PinocchioPlant

        return PinocchioPlant(crusher, cfg)
    if engine == "lagrange":
        from .lagrange import LagrangePlant

        plant = LagrangePlant(crusher, cfg)
    elif engine == "mujoco":
        from .mujoco import TIMESTEP, MujocoPlant

        plant = MujocoPlant(crusher, timestep=cfg.engine_timestep or TIMESTEP)
        plant.encoder_side = cfg.encoder_side
    elif engine == "fmu":
        from .fmu import FmuPlant

        plant = FmuPlant(crusher, cfg)
    elif engine == "drake":
        from .drake import TIMESTEP, DrakePlant

        plant = DrakePlant(crusher, timestep=cfg.engine_timestep or TIMESTEP)
        plant.encoder_side = cfg.encoder_side
    else:  # pragma: no cover - the config refuses it first
        raise ConfigurationError(f"unknown engine {engine!r} (choose from {', '.join(ENGINES)})")
    check_settings(plant.caps, cfg, SimulationConfig())
    return plant


__all__ = ["ENGINES", "EXTRAS", "Plant", "PlantCaps", "PlantOutputs", "PlantStatus",
           "make_plant"]
