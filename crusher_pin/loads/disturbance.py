"""The paper's disturbance: a generalized force on X = (x, y, z, α, β, γ) of amplitudes
:data:`PAPER_DISTURBANCE`, d(t) = a · (sin ωt, cos ωt, sin ωt, cos ωt, sin ωt, sin ωt)
(docs/robust_control.md, Plant). Its one home: the run's configuration
(:meth:`crusher_pin.SimulationConfig.disturbance`) and the plant FMU (crusher_pin.fmu) read it."""

import numpy as np

#: [N, N, N, N·m, N·m, N·m] the paper's amplitudes
PAPER_DISTURBANCE = np.array([10.0, 15.0, 10.0, 15.0, 10.0, 10.0])

__all__ = ["PAPER_DISTURBANCE"]
