"""The controllers' shared interface and gain handling."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from ..errors import ConfigurationError
from ..lagrange import LagrangeModel
from ..parameters import CrusherParameters

Reference = tuple[np.ndarray, np.ndarray, np.ndarray]


def task_gain(value: object, name: str) -> np.ndarray:
    """A task-space gain as a (6,) array: a scalar or six positive values."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigurationError(
            f"gain {name} must be a number or six numbers, got {value!r}") from None
    if arr.ndim == 0:
        arr = np.full(6, float(arr))
    if arr.shape != (6,):
        raise ConfigurationError(f"gain {name} must be a scalar or have shape (6,), got {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ConfigurationError(f"gain {name} must be finite and > 0, got {arr.tolist()}")
    return arr


def positive(value: object, name: str) -> float:
    """A finite, strictly positive scalar setting."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ConfigurationError(f"{name} must be a number, got {value!r}") from None
    if not (np.isfinite(x) and x > 0):
        raise ConfigurationError(f"{name} must be finite and > 0, got {value!r}")
    return x


class Controller(ABC):
    """A task-space controller: ``controller(t, X, Xd, reference) -> tau`` [N]."""

    name = "controller"

    def __init__(self, model: LagrangeModel | CrusherParameters) -> None:
        self.model = model if isinstance(model, LagrangeModel) else LagrangeModel(model)

    @abstractmethod
    def task_force(self, t: float, X: np.ndarray, Xd: np.ndarray, ref: Reference):
        """(F, J): the task-space force F [N, N·m] and the model's leg Jacobian at X."""

    def __call__(self, t: float, X: np.ndarray, Xd: np.ndarray, ref: Reference) -> np.ndarray:
        """Actuator forces τ = J⁻ᵀ·F [N]."""
        F, J = self.task_force(t, X, Xd, ref)
        return np.linalg.solve(J.T, F)
