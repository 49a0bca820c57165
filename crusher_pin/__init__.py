"""crusher-pin: the 6-DOF robotic crusher as a closed-chain Pinocchio model.

Public surface::

    c = crusher_pin.load()                 # Crusher: URDF tree + loops + parameters
    r = crusher_pin.robot()                # the same as a pin.RobotWrapper (collision, q0)
    crusher_pin.LagrangeModel(c.params)    # the paper's hand-derived dynamics
    crusher_pin.PrecessionTrajectory(...)  # the cone-crusher mantle motion
    crusher_pin.simulate(...)              # closed-loop simulation
    crusher_pin.study.run(spec, out)       # many runs on Dask (import crusher_pin.study)
    crusher_pin.mjcf.export_mjcf(path)     # the same machine for MuJoCo (import crusher_pin.mjcf)

Units are SI throughout (m, kg, kg·m², N, s, rad).

Without the compiled twins (``crusher_pin._compiled``, built by ``pip install`` when a C
compiler is there) everything runs in NumPy with the same numbers, about 45× slower; a
warning says so once, at import.
"""

import warnings as _warnings

__version__ = "0.1.0"

try:
    from . import _compiled as _compiled_twins  # noqa: F401
except ImportError:  # pragma: no cover - built without a C compiler
    _warnings.warn("crusher_pin: the compiled twins (crusher_pin._compiled) were not built "
                   "(no C compiler at install time?): the NumPy path runs, same numbers, about "
                   "45x slower. Install a C compiler and reinstall to build them.",
                   RuntimeWarning, stacklevel=2)

from .controllers import ComputedTorqueController, RobustController
from .errors import CrusherError
from .lagrange import LagrangeModel
from .model import Crusher, load, load_closed_chain
from .parameters import CrusherParameters, default_parameters
from .result import SimulationResult
from .robot import robot
from .simulation import SimulationConfig, simulate
from .trajectory import PrecessionTrajectory


def backend() -> str:
    """Which implementation runs: "compiled" (the C twins of crusher_pin/_ext) or "numpy"."""
    try:
        from . import _compiled  # noqa: F401
    except ImportError:  # pragma: no cover - built without a C compiler
        return "numpy (the compiled twins were not built: same numbers, about 45x slower)"
    return "compiled (crusher_pin._compiled; the NumPy path is the tested reference)"

__all__ = [
    "ComputedTorqueController",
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
    "default_parameters",
    "load",
    "load_closed_chain",
    "robot",
    "simulate",
]
