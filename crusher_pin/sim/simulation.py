"""Closed-loop simulation: :func:`simulate`, a run's parts on an engine through the one loop.

The plant is an engine of :mod:`crusher_pin.sim.plants` — by default Pinocchio's constrained
dynamics of the whole tree with the true parameters (the role ADAMS plays in the paper), or
the paper's Lagrange model, MuJoCo or Drake; the controller holds a Lagrange model with its
own, possibly wrong, parameters (the MATLAB role). :class:`~crusher_pin.sim.setup.RunParts`
builds the run's pieces once from its configuration and :func:`~crusher_pin.sim.loop.run`
drives any plant with them: continuously (the law evaluated at every stage, its feedback
treated implicitly by the default scheme) or, with ``control_rate``, as a digital controller
(:mod:`crusher_pin.control.chain`) whose forces the plant holds between samples.
"""

from __future__ import annotations

from pathlib import Path

from ..control.laws import Controller
from ..control.laws.custom import law_path
from ..errors import ConvergenceError
from .config import CONTROLLERS, DEFAULT_TOLERANCE, SCENARIOS, SimulationConfig
from .loop import run
from .plants import make_plant
from .result import SimulationResult
from .setup import (  # noqa: F401 - the module's public names before the one loop
    PlantLoad,
    RunParts,
    check_initial_state,
    closed_side_record,
    controller_model,
    make_controller,
    make_digital_controller,
    material_load,
    plant_load,
    reference_and_controller,
    resolve_config,
)

__all__ = ["CONTROLLERS", "DEFAULT_TOLERANCE", "SCENARIOS", "SimulationConfig", "controller_model",
           "make_controller", "make_digital_controller", "plant_load", "reference_and_controller",
           "resolve_config", "simulate"]


def simulate(controller: str | Controller | type | None = None, scenario: str | None = None,
             duration: float | None = None, dt: float | None = None, *,
             config: str | Path | SimulationConfig | None = None, crusher=None,
             model_params=None, progress: bool = False, **settings) -> SimulationResult:
    """Run the closed loop and return a :class:`SimulationResult`.

    Defaults: the robust controller, the ``disturbed`` scenario, 20 s recorded
    every dt = 5 ms, on the Pinocchio engine integrated by ``imex3`` with error control.
    ``controller`` is a built-in law's name ("ctc", "robust", "adrc"), a law's import path
    ("package.module:Class" or "path/to/file.py:Class"), a :class:`~crusher_pin.Controller`
    subclass (both built as the built-ins are, on :func:`controller_model` with ``gains``) or
    an instance, run as it is (its own model; the scenario's model factors do not apply to
    it). ``settings`` are further :class:`SimulationConfig` fields — ``engine`` among them
    ("pinocchio", "lagrange", "mujoco", "drake"; the result's ``meta["engine"]`` names it);
    ``config`` may be a TOML file or a config, which explicit arguments override.
    ``crusher`` is the plant (default: the repository's URDF); ``model_params`` the
    parameters the controller believes before its factors (default: the plant's) — a
    plant built from perturbed parameters keeps a controller that does not know them.
    """
    from ..machine.model import load

    instance = None
    if isinstance(controller, type) and issubclass(controller, Controller):
        controller = law_path(controller)
    elif controller is not None and not isinstance(controller, str):
        # the config's label of a law run as it is (a class defined in a function has no
        # import path: its label drops the "<locals>." of its qualified name)
        instance, controller = controller, law_path(type(controller)).replace("<locals>.", "")
    given = {k: v for k, v in (("controller", controller), ("scenario", scenario),
                               ("duration", duration), ("dt", dt)) if v is not None}
    cfg = resolve_config(config, **given, **settings)
    c = crusher or load(with_visuals=False)
    plant = make_plant(cfg, c)  # an unknown or missing engine is refused before any work
    parts = RunParts.from_config(cfg, c, model_params, instance)
    return simulate_parts(plant, parts, progress)


def simulate_parts(plant, parts: RunParts, progress: bool = False) -> SimulationResult:
    """:func:`~crusher_pin.sim.loop.run`, a failing step named with the run's time scales."""
    cfg = parts.cfg
    try:
        return run(plant, parts, progress)
    except ConvergenceError as exc:  # name the settings that set the run's time scales
        tol = cfg.step_tolerance
        raise ConvergenceError(
            f"{exc}; the run's time scales come from omega = {cfg.omega:g} rad/s (the "
            f"gyration; trajectory {cfg.trajectory!r}), dt = {cfg.dt:g} s"
            + (f", tolerance = {tol:g} m" if tol is not None else "")
            + (f", control_rate = {cfg.control_rate:g} Hz" if cfg.control_rate else "")
            + ": a motion this fast or a tolerance this tight cannot be followed") from None
