"""MuJoCo's plant and its runner as they were before the one loop: :class:`MujocoPlant` lives
in :mod:`crusher_pin.sim.plants.mujoco`; :func:`simulate_mujoco` is ``simulate(...,
engine="mujoco")`` on a given plant (needs ``mujoco``)."""

from __future__ import annotations

from ..errors import CrusherError
from .plants.mujoco import MUJOCO_MISSING, MujocoPlant, import_mujoco

FEEDBACK = ("explicit", "implicit")


def simulate_mujoco(plant: MujocoPlant, config=None, progress: bool = False,
                    feedback: str = "explicit", **settings):
    """The closed loop of :func:`crusher_pin.simulate` with ``plant`` (a :class:`MujocoPlant`)
    as the plant: the same law, reference, loads, digital chain and record as every engine
    (:func:`crusher_pin.sim.loop.run`). ``feedback="implicit"`` (a plant made with
    ``feedback=True``) hands the continuous law's velocity tangent to MuJoCo's implicit
    integrator through six velocity actuators on the mantle
    (:meth:`MujocoPlant.set_feedback`): the stiff feedback is then integrated implicitly and
    far longer steps stay free of chatter. The output interval ``dt`` (and a control period)
    must be whole numbers of MuJoCo steps. Returns a :class:`SimulationResult`
    (``loop_drift`` and ``loop_residual``: the equalities' violation [m]; ``energy``: MuJoCo's
    kinetic + potential energy [J])."""
    from .simulation import RunParts, resolve_config, simulate_parts

    if feedback not in FEEDBACK:
        raise CrusherError(f"feedback = {feedback!r}: choose from {', '.join(FEEDBACK)}")
    cfg = resolve_config(config, **{**settings, "engine": "mujoco"})
    plant.use_implicit_feedback(feedback == "implicit")
    return simulate_parts(plant, RunParts.from_config(cfg, plant.c), progress)


__all__ = ["MUJOCO_MISSING", "MujocoPlant", "import_mujoco", "simulate_mujoco"]
