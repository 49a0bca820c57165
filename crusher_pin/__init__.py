"""crusher-pin: the 6-DOF robotic crusher as a closed-chain Pinocchio model.

The one public face; the layers below it (each a sub-package, importing only the ones
beneath it)::

    machine   parameters, rotations, the URDF/MJCF writers, kinematics, dynamics, the
              Pinocchio model (Crusher), the Lagrange model, the chamber's liners
    control   the reference (PrecessionTrajectory), the laws, the digital signal chain
    loads     the material bed's load on the mantle
    drives    real drives for the legs: hydraulic cylinders and ball screws (docs/drives.md)
    sim       configuration, integrators, the closed loop, plants, simulate, results
    study     many runs on Dask          view     Meshcat          reports  the paper, checks

Public surface::

    c = crusher_pin.load()                 # Crusher: URDF tree + loops + parameters
    r = crusher_pin.robot()                # the same as a pin.RobotWrapper (collision, q0)
    crusher_pin.build(params)              # a Crusher of other parameters, in memory
    crusher_pin.plant_parameters(p, {...}) # a real machine: masses, hinge errors, ...
    crusher_pin.LagrangeModel(c.params)    # the paper's hand-derived dynamics
    crusher_pin.PrecessionTrajectory(...)  # the cone-crusher mantle motion
    crusher_pin.simulate(...)              # closed-loop simulation -> SimulationResult
    crusher_pin.simulate(..., drive="hydraulic")   # on real drives ("electromechanical")
    crusher_pin.Controller                 # the base class of every control law (your own too)
    crusher_pin.controller_model(scenario, params)  # the model a scenario's controllers hold
    crusher_pin.calibration.calibrate(...) # kinematic calibration of a machine as built
    crusher_pin.MujocoPlant, simulate_mujoco   # the same machine in MuJoCo (needs mujoco)
    crusher_pin.DrakePlant, simulate_drake     # and in Drake (needs drake)
    crusher_pin.export_fmus("fmus")        # the machine and its controller as FMUs (docs/fmu.md)
    crusher_pin.CrusherViewer              # Meshcat (needs meshcat)
    crusher_pin.study.run(spec, out)       # many runs on Dask

Units are SI throughout (m, kg, kg·m², N, s, rad). MuJoCo, Drake, Meshcat and Dask are imported
only when a name that needs them is first used.

Without the compiled twins (``crusher_pin._compiled``, built by ``pip install`` when a C
compiler is there) everything runs in NumPy with the same numbers, about 45× slower; a
warning says so once, at import.
"""

import importlib as _importlib
import warnings as _warnings

from ._version import __version__

try:
    from . import _compiled as _compiled_twins  # noqa: F401
except ImportError:  # pragma: no cover - built without a C compiler
    _warnings.warn("crusher_pin: the compiled twins (crusher_pin._compiled) were not built "
                   "(no C compiler at install time?): the NumPy path runs, same numbers, about "
                   "45x slower. Install a C compiler and reinstall to build them.",
                   RuntimeWarning, stacklevel=2)

from .control.laws import ADRCController, ComputedTorqueController, Controller, RobustController
from .control.trajectory import PrecessionTrajectory
from .errors import CrusherError
from .machine.as_built import plant_parameters
from .machine.lagrange import LagrangeModel
from .machine.model import Crusher, build, load, load_closed_chain
from .machine.parameters import CrusherParameters, default_parameters
from .machine.robot import robot
from .sim.result import SimulationResult
from .sim.simulation import SimulationConfig, controller_model, simulate

#: names whose modules need an optional dependency: imported on first use
_LAZY = {"MujocoPlant": "crusher_pin.sim.mujoco_plant",
         "simulate_mujoco": "crusher_pin.sim.mujoco_plant",
         "DrakePlant": "crusher_pin.sim.drake_plant",
         "simulate_drake": "crusher_pin.sim.drake_plant",
         "export_fmus": "crusher_pin.sim.fmu_export",
         "CrusherViewer": "crusher_pin.view.viewer",
         "study": "crusher_pin.study",
         "calibration": "crusher_pin.calibration"}


def __getattr__(name: str):
    """The lazily imported names of :data:`_LAZY` (MuJoCo, Meshcat, Dask)."""
    if name not in _LAZY:
        raise AttributeError(f"module 'crusher_pin' has no attribute {name!r}")
    module = _importlib.import_module(_LAZY[name])
    value = module if name in ("study", "calibration") else getattr(module, name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


def backend() -> str:
    """Which implementation runs: "compiled" (the C twins of crusher_pin/_ext) or "numpy"."""
    try:
        from . import _compiled  # noqa: F401
    except ImportError:  # pragma: no cover - built without a C compiler
        return "numpy (the compiled twins were not built: same numbers, about 45x slower)"
    return "compiled (crusher_pin._compiled; the NumPy path is the tested reference)"


# the lazy names (_LAZY) are public too, but left out of __all__: `import *` must not need
# MuJoCo, Meshcat or Dask
__all__ = [
    "ADRCController",
    "ComputedTorqueController",
    "Controller",
    "Crusher",
    "CrusherError",
    "CrusherParameters",
    "LagrangeModel",
    "PrecessionTrajectory",
    "RobustController",
    "SimulationConfig",
    "SimulationResult",
    "__version__",
    "backend",
    "build",
    "controller_model",
    "default_parameters",
    "load",
    "load_closed_chain",
    "plant_parameters",
    "robot",
    "simulate",
]
