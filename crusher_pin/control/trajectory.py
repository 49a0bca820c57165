"""The cone-crusher mantle motion: precession about a fixed suspension point (docs/lagrange.md).

The mantle axis is tilted by the eccentric angle θ and the tilt direction turns
at ω, with no spin: R(t) = Rz(ωt)·Rx(θ)·Rz(−ωt), p(t) = P − R(t)·(0, 0, d) with
P = (0, 0, h + d). Everything is closed form: with n = R·e_z the mantle axis,

    n = (sθ·sin ωt, −sθ·cos ωt, cθ),  p = P − d·n,
    ω_mantle = ω·(e_z − n),           ω̇_mantle = −ω·ṅ,

and the Euler-angle rates follow from Θ̇ = E⁻¹·ω, Θ̈ = E⁻¹·(ω̇ − Ė·Θ̇).

A soft start (``soft_start`` = T_s > 0) begins the reference at the pose the machine is in,
X₀, at rest, and blends it into the gyration over T_s: with u = t/T_s and the quintic
s(u) = 10u³ − 15u⁴ + 6u⁵ (s, s', s'' = 0 at u = 0; s = 1, s' = s'' = 0 at u = 1),

    X_r = X₀ + s·(X_g − X₀),  Ẋ_r = s·Ẋ_g + ṡ·(X_g − X₀),
    Ẍ_r = s·Ẍ_g + 2ṡ·Ẋ_g + s̈·(X_g − X₀),

so position, velocity and acceleration are continuous at both ends and the reference is the
gyration X_g itself from T_s on.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from ..errors import ConfigurationError, InvalidInputError, WorkspaceError
from ..machine import kinematics
from ..machine.parameters import CrusherParameters, default_parameters
from ..machine.rotations import euler_rate_matrix_dot, euler_rates, matrix_rpy

try:  # the compiled twin of the scalar closed form (crusher_pin/_ext/stage.c)
    from .. import _compiled
except ImportError:  # pragma: no cover - built without a C compiler
    _compiled = None


#: Named operating points (d [m], θ [rad], ω [rad/s]). "paper": the published runs' motion
#: (the gyration speed is CHOSEN, 1 Hz; the paper gives none). "production": the same throw at
#: the eccentric speed of a production cone crusher of this head size, 356 rpm (5.93 Hz;
#: docs/crushing.md, "Operating points").
TRAJECTORIES = {
    "paper": (0.40, math.radians(2.0), 2.0 * math.pi),
    "production": (0.40, math.radians(2.0), 2.0 * math.pi * 356.0 / 60.0),
}


#: [s] the soft start of the "production" operating point, CHOSEN: three gyrations at 356 rpm
#: (issue 32); "paper" keeps the paper's start (the reference on the gyration from t = 0)
SOFT_START = {"paper": 0.0, "production": 0.5}


def blend(u):
    """(s, s', s'') of the quintic s(u) = 10u³ − 15u⁴ + 6u⁵ at u (clipped to [0, 1])."""
    u = np.clip(u, 0.0, 1.0) if not isinstance(u, float) else min(max(u, 0.0), 1.0)
    u2 = u * u
    return (u2 * u * (10.0 + u * (-15.0 + 6.0 * u)), 30.0 * u2 * (1.0 - u) ** 2,
            60.0 * u * (1.0 + u * (-3.0 + 2.0 * u)))


def preset(name: str) -> tuple[float, float, float]:
    """(d, θ, ω) of a named operating point (:data:`TRAJECTORIES`); an unknown name raises
    :class:`ConfigurationError` naming the known ones."""
    if not isinstance(name, str) or name not in TRAJECTORIES:
        raise ConfigurationError(f"unknown trajectory {name!r} (choose from "
                                 f"{', '.join(TRAJECTORIES)})")
    return TRAJECTORIES[name]


class PrecessionTrajectory:
    """Desired mantle motion X_d(t), Ẋ_d(t), Ẍ_d(t) [m, rad, s].

    ``d`` [m] suspension point above the mantle hinge plane, ``theta`` [rad]
    eccentric angle, ``omega`` [rad/s] gyration rate; ``soft_start`` [s] the blend from
    ``start`` (a pose [m, rad], default the home pose of ``params``) into the gyration (0:
    none, the module docstring). The whole period and the blend are checked against the
    workspace of ``params`` on construction (``check=False`` skips it).
    """

    def __init__(self, d: float = 0.40, theta: float = np.deg2rad(2.0),
                 omega: float = 2.0 * np.pi, params: CrusherParameters | None = None,
                 check: bool = True, soft_start: float = 0.0, start=None) -> None:
        for name, value in (("d", d), ("theta", theta), ("omega", omega),
                            ("soft_start", soft_start)):
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
                raise ConfigurationError(f"trajectory {name} = {value!r:.60} must be a number")
            if not math.isfinite(value):
                raise ConfigurationError(f"trajectory {name} = {value!r} must be finite")
            if abs(value) > kinematics.MAX_MAGNITUDE:
                raise ConfigurationError(f"trajectory {name} = {value!r} is beyond any motion "
                                         f"of this machine (at most {kinematics.MAX_MAGNITUDE:g} "
                                         f"in SI units)")
        if d <= 0:
            raise ConfigurationError(f"trajectory d = {d!r} m must be > 0")
        if not 0 <= theta < np.pi / 2:
            raise ConfigurationError(f"trajectory theta = {theta!r} rad must be in [0, pi/2)")
        if soft_start < 0:
            raise ConfigurationError(f"soft_start = {soft_start!r} s must be >= 0")
        self.params = params or default_parameters()
        self.d, self.theta, self.omega = float(d), float(theta), float(omega)
        self.center = np.array([0.0, 0.0, self.params.home_height + self.d])
        self.soft_start = float(soft_start)
        self.start = np.array(self.params.home_pose if start is None else start, dtype=float)
        if self.start.shape != (6,) or not np.all(np.isfinite(self.start)):
            raise ConfigurationError(f"soft start pose {start!r} must be six finite numbers "
                                     f"[m, rad]")
        #: (d, θ, ω, z of P, T_s, X₀): the same motion for the compiled stage kernel
        #: (crusher_pin/_ext/stage.c)
        self.compiled_parameters = np.concatenate([
            [self.d, self.theta, self.omega, self.center[2], self.soft_start], self.start])
        if check:
            self.check_workspace()

    @property
    def period(self) -> float:
        """One gyration [s] (inf when omega = 0)."""
        return 2.0 * np.pi / abs(self.omega) if self.omega else float("inf")

    def check_workspace(self, samples: int = 361) -> None:
        """Raise :class:`WorkspaceError` (naming the time) if the motion leaves the workspace."""
        geom = kinematics.geometry_from_params(self.params)
        span = self.period if np.isfinite(self.period) else 1.0
        times = np.linspace(0.0, span, samples) + self.soft_start
        if self.soft_start:  # the blend from the start pose
            times = np.concatenate([np.linspace(0.0, self.soft_start, samples), times])
        for t in times:
            X = self(t)[0]
            try:
                kinematics.check_workspace(geom, X)
            except WorkspaceError as exc:
                raise WorkspaceError(
                    f"trajectory (d = {self.d:g} m, theta = {np.degrees(self.theta):g} deg) "
                    f"leaves the workspace at t = {t:.3f} s: {exc}") from exc

    def peak_leg_speed(self, samples: int = 361) -> float:
        """The largest leg speed |l̇_i| over one period [m/s] (inverse kinematics)."""
        geom = kinematics.geometry_from_params(self.params)
        span = self.period if np.isfinite(self.period) else 1.0
        X, Xd, _ = self(np.linspace(0.0, span + self.soft_start, samples))
        return float(max(np.max(np.abs(kinematics.jacobian(geom, x) @ v))
                         for x, v in zip(X, Xd)))

    def check_speed(self, limit: float | None = None) -> float:
        """The peak leg speed [m/s]; raise :class:`WorkspaceError` when it exceeds ``limit``
        (default: the actuators' speed rating)."""
        limit = self.params.velocity_limit if limit is None else float(limit)
        peak = self.peak_leg_speed()
        if peak > limit:
            raise WorkspaceError(f"trajectory (omega = {self.omega:g} rad/s) moves a leg at "
                                 f"{peak:.3g} m/s, beyond the actuators' {limit:.3g} m/s")
        return peak

    def __call__(self, t):
        """(X_d, Ẋ_d, Ẍ_d) at time(s) t [s]: shape (6,) for a scalar, (N, 6) for an array;
        :class:`InvalidInputError` for a time that is not a finite number."""
        if isinstance(t, float):
            if not (math.isfinite(t) and abs(t) <= kinematics.MAX_MAGNITUDE):
                raise InvalidInputError(f"reference time t = {t!r} s must be finite and within "
                                        f"±{kinematics.MAX_MAGNITUDE:g} s")
            if _compiled is None:
                return self._blend(t, *self._at(t))
            ref = np.empty(18)
            _compiled.precession(self.compiled_parameters, t, ref)
            return ref[:6], ref[6:12], ref[12:]
        t = kinematics.float_array(t, "reference time t", "a time or times [s]")
        if not (np.isfinite(t).all() and np.all(np.abs(t) <= kinematics.MAX_MAGNITUDE)):
            raise InvalidInputError(f"reference time t = {t.tolist()!r:.80} s must be finite "
                                    f"and within ±{kinematics.MAX_MAGNITUDE:g} s")
        return self._blend(t, *self.gyration(t))

    def _blend(self, t, X, Xd, Xdd):
        """The soft start's reference at t from the gyration's (X, Ẋ, Ẍ) there."""
        if not self.soft_start:
            return X, Xd, Xdd
        s, s1, s2 = blend(t / self.soft_start if isinstance(t, float)
                          else np.asarray(t / self.soft_start)[..., None])
        if isinstance(t, float) and s == 1.0:
            return X, Xd, Xdd
        s1, s2 = s1 / self.soft_start, s2 / self.soft_start ** 2
        dX = X - self.start
        return (self.start + s * dX, s * Xd + s1 * dX, s * Xdd + 2.0 * s1 * Xd + s2 * dX)

    def gyration(self, t):
        """(X_g, Ẋ_g, Ẍ_g) of the gyration itself at time(s) t, without the soft start."""
        if isinstance(t, float):
            return self._at(t)
        t = np.asarray(t, dtype=float)
        phi = self.omega * t
        c, s = np.cos(phi), np.sin(phi)
        ct, st = np.cos(self.theta), np.sin(self.theta)
        w = self.omega
        z = np.zeros_like(phi)
        n = np.stack([st * s, -st * c, ct + z], axis=-1)
        nd = w * np.stack([st * c, st * s, z], axis=-1)
        ndd = w * w * np.stack([-st * s, st * c, z], axis=-1)
        k = np.stack([c, s, z], axis=-1)  # rotation axis: R = rotation by θ about k
        kx = np.zeros(t.shape + (3, 3))
        kx[..., 0, 2], kx[..., 1, 2], kx[..., 2, 0], kx[..., 2, 1] = s, -c, -s, c
        R = ct * np.eye(3) + (1 - ct) * k[..., :, None] * k[..., None, :] + st * kx
        theta_ = matrix_rpy(R) if R.ndim > 2 else np.asarray(matrix_rpy(R))
        ez = np.array([0.0, 0.0, 1.0])
        om = w * (ez - n)
        omd = -w * nd
        thd = euler_rates(theta_, om)
        thdd = euler_rates(theta_, omd - (euler_rate_matrix_dot(theta_, thd)
                                          @ thd[..., None])[..., 0])
        X = np.concatenate([self.center - self.d * n, theta_], axis=-1)
        Xd = np.concatenate([-self.d * nd, thd], axis=-1)
        Xdd = np.concatenate([-self.d * ndd, thdd], axis=-1)
        return X, Xd, Xdd

    def _at(self, t: float):
        """The same closed form for one time t [s], with scalar arithmetic (the hot path).

        With φ = ωt: β = asin(sθ·sin φ), α = atan2(sθ·cos φ, cθ) and
        γ = atan2((1 − cθ)·sin φ·cos φ, cθ + (1 − cθ)·cos² φ) are the angles of
        R = rotation by θ about (cos φ, sin φ, 0).
        """
        w, d = self.omega, self.d
        c, s = math.cos(w * t), math.sin(w * t)
        ct, st = math.cos(self.theta), math.sin(self.theta)
        n = (st * s, -st * c, ct)
        nd = (w * st * c, w * st * s, 0.0)
        ndd = (-w * w * st * s, w * w * st * c, 0.0)
        a = math.atan2(st * c, ct)
        b = math.asin(st * s)
        g = math.atan2((1 - ct) * s * c, ct + (1 - ct) * c * c)
        om = (-w * n[0], -w * n[1], w * (1.0 - n[2]))  # ω·(e_z − n)
        omd = (-w * nd[0], -w * nd[1], 0.0)
        cb, sb, cg, sg = math.cos(b), math.sin(b), math.cos(g), math.sin(g)

        def rates(v):  # E⁻¹·v
            ad = (cg * v[0] + sg * v[1]) / cb
            return ad, cg * v[1] - sg * v[0], v[2] + sb * ad

        ad, bd, gd = rates(om)
        # Ė·Θ̇ (rotations.euler_rate_matrix_dot applied to Θ̇)
        ed = (-(sg * gd * cb + cg * sb * bd) * ad - cg * gd * bd,
              (cg * gd * cb - sg * sb * bd) * ad - sg * gd * bd,
              -cb * bd * ad)
        add, bdd, gdd = rates((omd[0] - ed[0], omd[1] - ed[1], omd[2] - ed[2]))
        cz = self.center[2]
        X = np.array([-d * n[0], -d * n[1], cz - d * n[2], a, b, g])
        Xd = np.array([-d * nd[0], -d * nd[1], 0.0, ad, bd, gd])
        Xdd = np.array([-d * ndd[0], -d * ndd[1], 0.0, add, bdd, gdd])
        return X, Xd, Xdd

    def __repr__(self) -> str:
        return (f"PrecessionTrajectory(d={self.d:g}, theta={self.theta:g}, "
                f"omega={self.omega:g}" + (f", soft_start={self.soft_start:g}"
                                           if self.soft_start else "") + ")")
