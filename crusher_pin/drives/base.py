"""What a real drive is to the plant (docs/drives.md): a few states per leg, advanced with the
machine, that turn the controller's force command into the force on the drive side of the leg.

A drive is vectorised over the six legs. The plant calls :meth:`Drive.derivative` and
:meth:`Drive.force` at every stage of its integrator with the drives' lengths u [m] and rates
u̇ [m/s] (the drive side of the leg spring), and :meth:`Drive.project` after every step (the
bounds a state cannot leave: a chamber's pressure between tank and supply). Its parameters
are a frozen dataclass checked by :func:`check_fields` on construction.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import fields

import numpy as np

from ..errors import ConfigurationError


def check_fields(params, rules: dict) -> None:
    """Each field of the dataclass ``params`` a finite number by its rule: ``"positive"``
    (> 0), ``"nonnegative"`` (>= 0) or ``"fraction"`` (in (0, 1]); the unit is the field
    name's suffix. Raises ConfigurationError naming the field, its value and the rule."""
    for f in fields(params):
        value = getattr(params, f.name)
        rule = rules.get(f.name, "positive")
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) \
            and math.isfinite(value)
        if ok:
            ok = {"positive": value > 0, "nonnegative": value >= 0,
                  "fraction": 0 < value <= 1}[rule]
        if not ok:
            what = {"positive": "> 0", "nonnegative": ">= 0", "fraction": "in (0, 1]"}[rule]
            raise ConfigurationError(f"drive parameter {f.name} = {value!r} must be finite and "
                                     f"{what}")


def replace_checked(params, given: dict | None):
    """``params`` with the fields of ``given`` replaced (unknown names refused, with the
    known ones listed)."""
    if not given:
        return params
    if not isinstance(given, dict):
        raise ConfigurationError(f"drive_params = {given!r:.60} must be a table of names and "
                                 f"values")
    names = [f.name for f in fields(params)]
    unknown = [k for k in given if k not in names]
    if unknown:
        raise ConfigurationError(f"drive_params: unknown {unknown[0]!r} for a "
                                 f"{type(params).__name__} (known: {', '.join(names)})")
    return type(params)(**{**{n: getattr(params, n) for n in names}, **given})


class Drive(ABC):
    """Six real drives (module docstring). ``n_states`` states per leg; ``state_names`` their
    names and units; ``stiffness``, ``damping`` [N/m, N·s/m] and ``moving_mass`` [kg] what the
    drive makes of the leg spring and the drive side (the plant's elastic machine takes them);
    ``rating`` [N] the force it is sized for."""

    name: str
    n_states: int
    state_names: tuple

    @property
    @abstractmethod
    def stiffness(self) -> float:
        """[N/m] the leg spring the drive makes (rod and mounts, or screw, nut and bearings)."""

    @property
    @abstractmethod
    def damping(self) -> float:
        """[N·s/m] that spring's damping."""

    @property
    @abstractmethod
    def moving_mass(self) -> float:
        """[kg] the mass on the drive side of the spring (piston, or nut and rotor)."""

    @property
    @abstractmethod
    def rating(self) -> float:
        """[N] the most it pushes at rest."""

    @abstractmethod
    def start(self, force: np.ndarray, u: np.ndarray) -> np.ndarray:
        """(n_states, 6) states at rest holding ``force`` [N] at the drives' lengths u [m];
        raises ConfigurationError (leg, force, the most it makes) if a leg cannot."""

    @abstractmethod
    def derivative(self, s: np.ndarray, command: np.ndarray, u: np.ndarray,
                   ud: np.ndarray) -> np.ndarray:
        """ṡ (n_states, 6) under the force ``command`` [N] (the controller's, into the drive's
        own force loop) at drive lengths u [m] and rates u̇ [m/s]."""

    @abstractmethod
    def force(self, s: np.ndarray, ud: np.ndarray) -> np.ndarray:
        """(6,) the force [N] the drive puts on its side of the leg (+: pushing the legs
        longer), friction included."""

    @abstractmethod
    def with_params(self, p) -> Drive:
        """The same drive on parameters ``p``."""

    def project(self, s: np.ndarray) -> np.ndarray:
        """The state within its bounds (default: unchanged)."""
        return s

    def fastest(self) -> float:
        """[rad/s] the drive's own fastest rate, for the plant's step."""
        return 0.0

    def describe(self, s: np.ndarray) -> dict:
        """Named states of ``s`` ({name: (6,) array}) for the run's record."""
        return {n: s[i].copy() for i, n in enumerate(self.state_names)}

    @abstractmethod
    def shown(self) -> dict:
        """The state a viewer colours the legs by and the range it may span:
        ``{"state": name, "low": lo, "high": hi, "label": text}`` (SI, the name's unit)."""


def linearised(drive: Drive, force: np.ndarray, u: np.ndarray, step: float = 1e-6):
    """The drive linearised at rest holding ``force`` [N] at lengths u [m], by central
    differences: (D_s, D_c, D_u, D_ud, F_s, F_ud) with ṡ = D_s·δs + D_c·δc + D_u·δu + D_ud·δu̇
    and δτ = F_s·δs + F_ud·δu̇ (s flattened state-major, (n_states·6,)). The seals' Coulomb
    friction is left out (its slope at rest, F_c/v_s, is stiction, not the damping of a
    machine in motion); its viscous part stays."""
    import dataclasses

    d = drive.with_params(dataclasses.replace(drive.p, coulomb_n=0.0))
    s0 = d.start(force, u)
    n = s0.size
    zero = np.zeros(6)

    def rhs(s, c, uu, ud):
        return d.derivative(s.reshape(s0.shape), c, uu, ud).ravel()

    def jac(fun, x0, scale):
        cols = []
        for k in range(len(x0)):
            h = step * max(scale, abs(x0[k]))
            xp, xm = x0.copy(), x0.copy()
            xp[k] += h
            xm[k] -= h
            cols.append((fun(xp) - fun(xm)) / (2 * h))
        return np.stack(cols, axis=1)

    s = s0.ravel()
    force = np.asarray(force, dtype=float)
    D_s = jac(lambda x: rhs(x, force, u, zero), s, 1.0)
    D_c = jac(lambda x: rhs(s, x, u, zero), force, max(1.0, drive.rating))
    D_u = jac(lambda x: rhs(s, force, x, zero), np.asarray(u, dtype=float), 0.1)
    D_ud = jac(lambda x: rhs(s, force, u, x), zero, 1e-3)
    F_s = jac(lambda x: d.force(x.reshape(s0.shape), zero), s, 1.0)
    F_ud = jac(lambda x: d.force(s0, x), zero, 1e-3)
    return D_s, D_c, D_u, D_ud, F_s, F_ud, n
