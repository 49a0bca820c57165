"""Drake's plant and its runner as they were before the one loop: :class:`DrakePlant` lives in
:mod:`crusher_pin.sim.plants.drake`; :func:`simulate_drake` is ``simulate(..., engine="drake")``
on a given plant (needs ``drake``)."""

from __future__ import annotations

from .plants.drake import DRAKE_MISSING, TIMESTEP, DrakePlant, import_drake, parse


def simulate_drake(plant: DrakePlant, config=None, progress: bool = False, **settings):
    """The closed loop of :func:`crusher_pin.simulate` with ``plant`` (a :class:`DrakePlant`)
    as the plant: the same law, reference, loads, digital chain and record as every engine
    (:func:`crusher_pin.sim.loop.run`); the output interval ``dt`` and a control period must
    be whole numbers of SAP steps. Returns a :class:`SimulationResult` (``loop_drift``: the
    constraints' violation [m]; ``energy``: Drake's kinetic + potential energy [J])."""
    from .simulation import RunParts, resolve_config, simulate_parts

    cfg = resolve_config(config, **{**settings, "engine": "drake"})
    return simulate_parts(plant, RunParts.from_config(cfg, plant.c), progress)


__all__ = ["DRAKE_MISSING", "TIMESTEP", "DrakePlant", "import_drake", "parse", "simulate_drake"]
