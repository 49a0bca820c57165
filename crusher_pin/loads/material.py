"""The material bed between the liners and the load it puts on the mantle.

Pressure on a mantle element (see ``docs/crushing.md``)::

    p = P(s) · w_close(ġ) · w_fill(z),   P(s) = k1·s + k2·s²,   s = max(0, 1 − g / g_open)

- ``g`` the element's gap along the mantle normal and ``g_open`` the bed's thickness when it
  was laid down, so ``s`` is the bed's compression ratio (the piston-die form of Evertsson's
  pressure response). The chamber is choke fed: material fills the open side of every ring
  as it opens, so the bed an element compresses was laid down when that element was at the
  open side, half a gyration earlier. ``g_open`` is that ring's open-side gap *now* (the
  refilling bed, the default): the largest gap of the ring at the current pose, from the first
  two Fourier harmonics of its gaps over the sectors (smooth in X; within 5e-5 of the
  gyration's open-side setting). It equals the gap at the element's last opening whenever the
  motion changes little over half a gyration (a static sink: exactly), and it follows the
  machine — a mantle that sinks opens the chamber and the feed fills it. ``refill=False``
  instead fixes ``g_open`` per ring from a given motion (``open_setting``, e.g. the nominal
  gyration's open-side settings);
- ``w_close = ½(1 − tanh(ġ / v_ε))`` with ġ = −v·n the rate at which the element's surface
  approaches the concave along its normal: the bed pushes back while its gap closes and not
  while it opens (the bed is broken, not elastic), with a transition of width ``v_ε`` so the
  force is continuous. Gating on the same normal velocity the pressure works against makes
  the bed dissipative: its power p·(v·n) is >= 0 wherever it is loaded (up to the
  transition);
- ``w_fill``: the chamber holds material from the concave's lower edge up to the fill (choke)
  level, each edge smoothed over ``fill_transition``.

The pressure acts against the mantle's outward normal; the load is its integral over the
mantle grid, a force at O1 and a moment about O1, returned as the generalized force on X
(f, Eᵀ·m) that the plant applies like the paper's disturbance. The controller does not know it.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import ConfigurationError
from ..machine.chamber import Bed, Chamber
from ..machine.rotations import euler_rate_matrix

try:  # the compiled twin (crusher_pin/_ext/bed.c); the NumPy code below is the reference
    from .. import _compiled

    if not hasattr(_compiled, "bed_load"):
        _compiled = None
except ImportError:  # pragma: no cover - built without a C compiler
    _compiled = None

CLOSING_REFERENCE = 1.0  # [s] the period at which the parameter file's closing speed holds
GYRATION_SAMPLES = 72  # poses of one gyration for the open- and closed-side settings
OPEN_SIDE_GUARD = 1e-9  # [m] keeps the open-side estimate finite for an untilted mantle
RATIO_SMOOTHING = 0.01  # [-] the compression ratio's smooth positive part: ½(s + √(s² + ε²))


def positive(s: np.ndarray) -> np.ndarray:
    """The smooth positive part of a compression ratio: s for s ≫ ε, ε²/(4|s|) for s ≪ −ε."""
    return 0.5 * (s + np.sqrt(s * s + RATIO_SMOOTHING ** 2))


def ring_open_side(gap: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """(rings,) the largest gap of each ring [m] from its first two Fourier harmonics over the
    sector azimuths ``phi``: a0 + |C1| + Re(C2·conj(C1)²)/|C1|², the two-harmonic series at
    the first harmonic's crest. Smooth in the gaps (a discrete maximum switches sector)."""
    e = np.exp(1j * phi)
    a0 = gap.mean(axis=1)
    c1 = 2.0 * (gap * e).mean(axis=1)
    c2 = 2.0 * (gap * e * e).mean(axis=1)
    m2 = np.abs(c1) ** 2
    return a0 + np.sqrt(m2) + np.real(c2 * np.conj(c1) ** 2) / (m2 + OPEN_SIDE_GUARD ** 2)


class MaterialLoad:
    """The bed's load on the mantle: ``load(t, X, Ẋ)`` -> generalized force on X [N, N·m].

    ``open_setting`` (rings,) [m]: each ring's fixed open-side setting (from
    :meth:`for_trajectory`), or None for the refilling bed (the module docstring), which is
    what :meth:`for_trajectory` gives by default. ``scale`` multiplies every pressure (1: the
    parameter file's bed).
    """

    def __init__(self, chamber: Chamber, bed: Bed, open_setting: np.ndarray | None = None,
                 scale: float = 1.0, backend: str = "auto", ramp: float = 0.0) -> None:
        self.chamber, self.bed, self.scale = chamber, bed, float(scale)
        self.ramp = float(ramp)
        if not (np.isfinite(self.scale) and self.scale >= 0):
            raise ConfigurationError(f"material_scale = {scale!r} must be finite and >= 0")
        self.refill = open_setting is None
        if self.refill:
            self.open_setting = np.zeros(chamber.rings)
        else:
            self.open_setting = np.asarray(open_setting, dtype=float)
            if self.open_setting.shape != (chamber.rings,) or not np.all(self.open_setting > 0):
                raise ConfigurationError(f"open_setting must be {chamber.rings} gaps > 0 [m], "
                                         f"got {np.asarray(open_setting).tolist()}")
        lo, hi = chamber.concave[0, 0], chamber.concave[-1, 0]
        if not lo < bed.fill_height <= hi:
            raise ConfigurationError(
                f"material fill_height = {1e3 * bed.fill_height:.1f} mm is outside the chamber: "
                f"it must lie above the concave's lower edge ({1e3 * lo:.1f} mm) and at most "
                f"at its top ({1e3 * hi:.1f} mm)")
        self._bottom = lo
        self.packed = self._pack() if backend != "numpy" and _compiled is not None else None
        self._Q = np.empty(6)
        self._unworn, self.wear = chamber, 0.0  # [m] the concave's wear (set_wear)

    def set_wear(self, depth: float) -> None:
        """The concave worn by ``depth`` [m] along its normal (a plant's bed that wears): its
        chamber and, in place, the packed twin's concave pieces (an engine holding the packed
        vector reads them at its next call)."""
        depth = float(depth)
        if depth == self.wear:
            return
        self.chamber = self._unworn.worn(depth)
        if self.packed is not None:
            nseg = len(self.chamber.segments)
            seg = self.packed[len(self.packed) - 4 * nseg:]  # a view: {a, b, z0, z1} each
            seg[0::4] = [s[0] for s in self.chamber.segments]
        self.wear = depth

    def _pack(self) -> np.ndarray:
        """The bed as the compiled kernel's vector (see crusher_pin/_ext/bed.h)."""
        ch, bed = self.chamber, self.bed
        n = ch.rings * ch.sectors
        head = [n, len(ch.segments), bed.k1, bed.k2, self._bottom, bed.fill_height,
                2.0 / bed.fill_transition, bed.closing_speed, self.scale,
                float(self.refill), ch.sectors]
        return np.concatenate([head, ch.ring_radius, ch.zeta, ch.ring_normal[:, 0],
                               ch.ring_normal[:, 1], ch.areas[:, 0], self.open_setting,
                               np.cos(ch.phi), np.sin(ch.phi), np.cos(2 * ch.phi),
                               np.sin(2 * ch.phi),
                               np.ravel(ch.segments)]).astype(float)

    @classmethod
    def for_trajectory(cls, chamber: Chamber, bed: Bed, trajectory, scale: float = 1.0,
                       backend: str = "auto", ramp: float | None = None, refill: bool = True):
        """The load of ``bed`` on a machine running ``trajectory``, fed over ``ramp`` [s]
        (default: half a period). ``refill=False``: the open-side settings fixed at those of
        one period of ``trajectory`` (the bed before choke feed was modelled).

        The bed's ``closing_speed`` is its value at a 1 Hz gyration and scales with the
        gyration rate: the closing/opening switch then spans the same azimuth at any speed
        (at 356 rpm a fixed 10 mm/s would make it ~1° wide, finer than the grid's 7.5°
        sectors, and the leg forces ripple by 3 %)."""
        period = 2 * np.pi / abs(trajectory.omega)
        bed = dataclasses.replace(bed, closing_speed=bed.closing_speed * CLOSING_REFERENCE
                                  * abs(trajectory.omega) / (2 * np.pi))
        g_open = None
        if not refill:
            t = np.linspace(0.0, period, GYRATION_SAMPLES, endpoint=False)
            _, g_open = chamber.settings(trajectory(t)[0])
        return cls(chamber, bed, g_open, scale, backend, 0.5 * period if ramp is None else ramp)

    def open_gap(self, gap: np.ndarray) -> np.ndarray:
        """(rings,) [m] each ring's open-side gap at the pose whose element gaps are ``gap``
        (rings, sectors): the refilling bed's g_open, or the fixed settings."""
        if not self.refill:
            return self.open_setting
        return ring_open_side(gap, self.chamber.phi)

    # -- the field ---------------------------------------------------------------------------
    def field(self, X: np.ndarray, Xd: np.ndarray) -> dict:
        """Everything on the grid at (X, Ẋ): ``points``, ``normals`` (base frame), ``gap`` [m],
        ``rate`` ġ [m/s], ``ratio`` s, ``pressure`` [Pa], each (rings, sectors[, 3])."""
        ch, bed = self.chamber, self.bed
        X, Xd = np.asarray(X, dtype=float), np.asarray(Xd, dtype=float)
        p, n, _ = ch.surface(X)
        g, z_hit, _ = ch.ray(p, n)
        w = euler_rate_matrix(X[3:]) @ Xd[3:]
        vel = Xd[:3] + np.cross(w, p - X[:3])
        rate = -np.sum(vel * n, axis=-1)  # the surface's approach to the concave along n
        s = positive(1.0 - g / self.open_gap(g)[:, None])
        k = 2.0 / bed.fill_transition
        fill = (0.25 * (1.0 + np.tanh(k * (z_hit - self._bottom)))
                * (1.0 + np.tanh(k * (bed.fill_height - p[..., 2]))))
        close = 0.5 * (1.0 - np.tanh(rate / bed.closing_speed))
        pressure = self.scale * bed.pressure(s) * close * fill
        return {"points": p, "normals": n, "gap": g, "rate": rate, "ratio": s,
                "pressure": pressure}

    def wrench(self, X: np.ndarray, Xd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(force [N] on the mantle, moment [N·m] about O1), base axes."""
        f = self.field(X, Xd)
        dF = -(f["pressure"] * self.chamber.areas)[..., None] * f["normals"]
        arm = f["points"] - np.asarray(X, dtype=float)[:3]
        return dF.sum(axis=(0, 1)), np.cross(arm, dF).sum(axis=(0, 1))

    def pressures(self, X: np.ndarray, Xd: np.ndarray) -> np.ndarray:
        """(rings, sectors) pressure [Pa] at (X, Ẋ) before the feed ramp (the compiled twin
        when built)."""
        if self.packed is not None:
            out, Q = np.empty(self.chamber.rings * self.chamber.sectors), np.empty(6)
            _compiled.bed_load(self.packed, np.ascontiguousarray(X, dtype=float),
                               np.ascontiguousarray(Xd, dtype=float), Q, out)
            return out.reshape(self.chamber.rings, self.chamber.sectors)
        return self.field(X, Xd)["pressure"]

    def feed(self, t: float) -> float:
        """The fraction of the bed fed at time t: ½(1 − cos(π·t/ramp)) during the ramp, then 1
        (the chamber fills while the gyration starts, not in one blow at rest)."""
        if t >= self.ramp:
            return 1.0
        return 0.5 * (1.0 - np.cos(np.pi * max(t, 0.0) / self.ramp))

    def __call__(self, t: float, X: np.ndarray, Xd: np.ndarray) -> np.ndarray:
        """The generalized force on X at time t: feed(t)·(f, E(Θ)ᵀ·m) [N, N·m]."""
        if self.packed is not None:
            Q = np.empty(6)
            _compiled.bed_load(self.packed, np.ascontiguousarray(X, dtype=float),
                               np.ascontiguousarray(Xd, dtype=float), Q, None)
        else:
            F, M = self.wrench(X, Xd)
            Q = np.concatenate([F, euler_rate_matrix(np.asarray(X)[3:]).T @ M])
        f = self.feed(t)
        return Q if f == 1.0 else f * Q
