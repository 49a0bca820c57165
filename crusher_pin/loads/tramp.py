"""Tramp: uncrushable steel in the chamber (docs/faults.md).

A block of size ``s`` [m] (a shovel tooth, a bolt) enters the chamber at time ``t`` at the
base-frame azimuth ``φ``, at the top of the bed (the fill level), and is carried down with the
material at :attr:`TrampParameters.descent_m_s` while it fits: each update (the loop's output
interval) it moves down if the gap a step lower is at least s. Where the gap at its place is
below s it is nipped: a stiff one-sided contact between the liners,

    F = max(0, k·(s − g) − c·ġ)   for g < s,   else 0,

along the mantle's outward normal n at the block's place (the mantle pushed away from the
concave, −F·n on it), beside the bed's law; ``g`` the gap there along n, ``ġ`` its rate. It
leaves through the discharge once it reaches the mantle's discharge ring with the gap there at
least s: a block as large as the open side at the discharge leaves only if the mantle opens
further than the gyration does.

The block's place is the mantle liner's point at its mantle-frame height ζ and azimuth φ (the
mantle does not spin: γ stays within micro-radians, so the mantle's azimuth is the base's).
The contact acts on the mantle as the bed does: a force at the point, returned as the
generalized force on X, (F, E(Θ)ᵀ·(r × F)).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, fields

import numpy as np

from ..errors import ConfigurationError
from ..machine.chamber import radius
from ..machine.rotations import euler_rate_matrix, rpy_matrix


@dataclass(frozen=True)
class TrampParameters:
    """The contact of steel on the manganese liners and the block's descent (SI). Every value
    CHOSEN (docs/faults.md): no measured contact law of tramp in a cone crusher was found."""

    #: [N/m] the contact's stiffness across the gap (CHOSEN: Hertz's sphere on a plane,
    #: F = 4/3·E*·√R·δ^1.5 with E* = E/(2(1 − ν²)) = 110 GPa for steel on manganese steel and
    #: R = 35 mm (a 70 mm block), its secant at 0.1 mm of indentation, 2.7e8 N/m, for the two
    #: contacts in series)
    stiffness_n_m: float = 1.4e8
    #: [-] the contact's damping, a fraction of critical on the mantle's mass (a restitution of
    #: ~0.7 for steel on steel at low speed)
    damping_ratio: float = 0.1
    #: [m/s] the most the block falls in a second while it fits (CHOSEN: free fall over the
    #: ~10 mm a place opens in half a gyration at 356 rpm, √(2·g·h) ≈ 0.45 m/s)
    descent_m_s: float = 0.5

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, numbers.Real) or not (
                    math.isfinite(v) and v > 0):
                raise ConfigurationError(f"tramp parameter {f.name} = {v!r} must be finite "
                                         f"and > 0")

    @classmethod
    def given(cls, table: dict | None) -> TrampParameters:
        """The defaults with ``table``'s values (unknown names refused, the known listed)."""
        if not table:
            return cls()
        if not isinstance(table, dict):
            raise ConfigurationError(f"tramp_params = {table!r:.60} must be a table")
        names = [f.name for f in fields(cls)]
        bad = [k for k in table if k not in names]
        if bad:
            raise ConfigurationError(f"tramp_params: unknown {bad[0]!r} (known: "
                                     f"{', '.join(names)})")
        return cls(**table)


@dataclass
class Block:
    """One block: its ``size`` [m], entry ``time`` [s] and ``angle`` φ [rad]; its state: the
    mantle-frame height ``zeta`` [m] (None: not yet in), ``left`` [s] when it passed the
    discharge (None: still in), ``touched`` [s] its first contact, ``peak`` [N] its largest
    contact force."""

    size: float
    time: float
    angle: float
    zeta: float | None = None
    left: float | None = None
    touched: float | None = None
    peak: float = 0.0
    history: list = field(default_factory=list)

    def describe(self) -> dict:
        """The block's record for the run's result."""
        return {"size": self.size, "time": self.time, "angle": self.angle,
                "first_contact": self.touched, "left": self.left, "peak_force_n": self.peak}


def check_tramp(tramp, duration: float) -> list[dict]:
    """The run's tramp list, checked: each entry a table of a ``time`` in [0, duration) [s],
    a ``size`` > 0 [m] and a finite ``angle`` [rad]. The size's upper bound (the open side)
    is the machine's, checked by :meth:`TrampLoad.check`."""
    if tramp is None:
        return []
    if isinstance(tramp, dict):
        tramp = [tramp]
    if not isinstance(tramp, (list, tuple)):
        raise ConfigurationError(f"tramp = {tramp!r:.60} must be a list of "
                                 f"{{time, size, angle}} tables")
    out = []
    for k, b in enumerate(tramp):
        if not isinstance(b, dict) or set(b) != {"time", "size", "angle"}:
            raise ConfigurationError(f"tramp[{k}] = {b!r:.80} must be a table of exactly time "
                                     f"[s], size [m] and angle [rad]")
        vals = {}
        for name in ("time", "size", "angle"):
            v = b[name]
            if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
                raise ConfigurationError(f"tramp[{k}].{name} = {v!r} must be a finite number")
            vals[name] = float(v)
        if not 0.0 <= vals["time"] < duration:
            raise ConfigurationError(f"tramp[{k}].time = {vals['time']:g} s must lie in the run, "
                                     f"[0, {duration:g}) s")
        if vals["size"] <= 0:
            raise ConfigurationError(f"tramp[{k}].size = {vals['size']:g} m must be > 0")
        out.append(vals)
    return out


class TrampLoad:
    """The blocks of a run in a chamber (module docstring): a generalized force on X at
    (t, X, Ẋ), and :meth:`advance` once per output interval to carry them down.

    ``chamber`` the plant's :class:`~crusher_pin.machine.chamber.Chamber`; ``blocks`` the
    checked tramp list; ``fill_height`` [m] the base-frame height the bed reaches (where a
    block enters); ``mantle_mass`` [kg] (the contact's damping); ``oss`` [m] the reference's
    open side at the discharge (a larger block is refused)."""

    def __init__(self, chamber, blocks: list[dict], fill_height: float, mantle_mass: float,
                 params: TrampParameters | None = None, oss: float | None = None) -> None:
        self.chamber, self.p = chamber, params or TrampParameters()
        self.blocks = [Block(**b) for b in blocks]
        self.mass = float(mantle_mass)
        self.oss = oss
        self.top = float(fill_height)
        if oss is not None:
            for k, b in enumerate(self.blocks):
                if b.size > oss:
                    raise ConfigurationError(
                        f"tramp[{k}].size = {1e3 * b.size:.4g} mm is larger than the open "
                        f"side at the discharge ({1e3 * oss:.4g} mm): it could never leave the "
                        f"chamber")

    def stiffness(self, size: float) -> float:
        """[N/m] the contact's k (:attr:`TrampParameters.stiffness_n_m`, the same for every
        size)."""
        return self.p.stiffness_n_m

    # -- the geometry of a block's place ---------------------------------------------------
    def _place(self, X: np.ndarray, zeta: float, phi: float):
        """(point, outward normal) of the mantle liner at mantle height ζ, azimuth φ, base
        frame, and the gap g along the normal to the concave."""
        r, slope = radius(self.chamber.mantle, zeta)
        r, slope = float(r), float(slope)
        k = 1.0 / math.sqrt(1.0 + slope * slope)
        c, s = math.cos(phi), math.sin(phi)
        R = rpy_matrix(np.asarray(X[3:], dtype=float))
        p = R @ np.array([r * c, r * s, zeta]) + X[:3]
        n = R @ np.array([k * c, k * s, -slope * k])
        g = float(self.chamber.ray(p, n)[0])
        return p, n, g

    def gap(self, X: np.ndarray, zeta: float, phi: float) -> float:
        """[m] the gap at a block's place (mantle height ζ [m], azimuth φ [rad]) at pose X."""
        return self._place(np.asarray(X, dtype=float), zeta, phi)[2]

    def entry_height(self, X: np.ndarray) -> float:
        """[m] the mantle-frame height where the bed's top (the fill level) meets the mantle."""
        lo, hi = self.chamber.mantle[0, 0], self.chamber.mantle[-1, 0]
        return float(np.clip(self.top - float(X[2]), lo, hi))

    def contact(self, size: float, g: float, g_rate: float) -> float:
        """[N] the contact force of a block of ``size`` in a gap g [m] closing at −ġ [m/s]:
        max(0, k·(s − g) − c·ġ) where g < s, else 0; c = 2·ζ·√(k·M)."""
        if g >= size:
            return 0.0
        k = self.stiffness(size)
        c = 2.0 * self.p.damping_ratio * math.sqrt(k * self.mass)
        return max(0.0, k * (size - g) - c * g_rate)

    # -- the load --------------------------------------------------------------------------
    def wrench(self, t: float, X: np.ndarray, Xd: np.ndarray) -> tuple[np.ndarray, list]:
        """(the generalized force on X of every block in the chamber, each block's force
        [N]) at (t, X, Ẋ)."""
        X, Xd = np.asarray(X, dtype=float), np.asarray(Xd, dtype=float)
        Q, forces = np.zeros(6), []
        E = euler_rate_matrix(X[3:])
        w = E @ Xd[3:]  # the mantle's angular velocity, base frame
        for b in self.blocks:
            if b.zeta is None or b.left is not None or t < b.time:
                forces.append(0.0)
                continue
            p, n, g = self._place(X, b.zeta, b.angle)
            v = Xd[:3] + np.cross(w, p - X[:3])
            f = self.contact(b.size, g, -float(v @ n))  # ġ = −v·n
            forces.append(f)
            if f > 0.0:
                F = -f * n
                Q[:3] += F
                Q[3:] += E.T @ np.cross(p - X[:3], F)
        return Q, forces

    def __call__(self, t: float, X: np.ndarray, Xd: np.ndarray) -> np.ndarray:
        """The generalized force on X [N, N·m] of the blocks at (t, X, Ẋ)."""
        return self.wrench(t, X, Xd)[0]

    def advance(self, t: float, X: np.ndarray, Xd: np.ndarray, dt: float) -> None:
        """After the output interval ending at t [s] (pose X): blocks due enter at the bed's
        top; each block in moves down by descent·dt where it fits a step lower, records its
        first contact and peak force, and leaves once at the discharge with room to pass."""
        X = np.asarray(X, dtype=float)
        _, forces = self.wrench(t, X, Xd)
        bottom = self.chamber.discharge
        for b, f in zip(self.blocks, forces):
            if b.left is not None or t < b.time:
                continue
            if b.zeta is None:
                b.zeta = self.entry_height(X)
                continue
            if f > 0.0:
                b.peak = max(b.peak, f)
                if b.touched is None:
                    b.touched = t
            step = self.p.descent_m_s * dt
            lower = max(bottom, b.zeta - step)
            if self.gap(X, lower, b.angle) >= b.size:
                b.zeta = lower
            if b.zeta <= bottom + 1e-12 and self.gap(X, bottom, b.angle) >= b.size:
                b.left = t

    def reset(self) -> None:
        """Every block outside the chamber again (a run's start)."""
        for b in self.blocks:
            b.zeta = b.left = b.touched = None
            b.peak = 0.0

    def describe(self) -> list[dict]:
        """Every block's record (:meth:`Block.describe`)."""
        return [b.describe() for b in self.blocks]
