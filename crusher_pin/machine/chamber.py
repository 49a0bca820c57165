"""The crushing chamber: mantle and concave liners as surfaces of revolution, the gap
between them at any mantle pose, and the coefficients of the material bed that fills it.

The liners are part of the machine (the parameter file's ``[chamber]``, the meshes of
``urdf/meshes/``); the load the bed puts on the mantle is :mod:`crusher_pin.loads.material`.

Profiles are piecewise-linear lists of (height, radius) [m] from the bottom up: the mantle's
in the mantle frame (height along Z1 above the mantle hinge plane), the concave's in the
base frame (height above the base hinge plane). Both come from the parameter file
(``[chamber]``), which also generates the meshes of ``urdf/meshes/``, so what the viewer
shows is what is loaded.

The mantle liner is sampled by a grid of ``rings`` × ``sectors`` surface elements (midpoint
rule in height and azimuth, exact for the areas and axial projections of the conical
pieces). At a pose the gap of each element is its distance along the mantle's outward
normal to the concave liner [m].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigurationError
from .rotations import rpy_matrix

try:  # the compiled closed-side search (crusher_pin/_ext/css.c)
    from .. import _compiled
except ImportError:  # pragma: no cover - no C compiler at install time
    _compiled = None

MAX_SECTORS = 512  # azimuths of the mantle grid (the compiled bed keeps one ring on its stack)
CSS_AZIMUTHS = 72  # the closed-side search's first azimuths, refined by parabolas (closed_side)
CSS_REFINEMENTS = 5  # parabola steps, each 8× finer: the azimuth to ~1e-6 rad, the gap exact


def check_profile(name: str, profile) -> np.ndarray:
    """A checked (n, 2) profile: heights strictly increasing, radii >= 0, finite."""
    p = np.asarray(profile, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 2 or not np.all(np.isfinite(p)):
        raise ConfigurationError(f"{name} must be at least two finite (height, radius) points, "
                                 f"got {np.asarray(profile).tolist()}")
    if np.any(np.diff(p[:, 0]) <= 0):
        raise ConfigurationError(f"{name} heights {p[:, 0].tolist()} must increase strictly "
                                 f"from the bottom up")
    if np.any(p[:, 1] < 0):
        raise ConfigurationError(f"{name} radii {p[:, 1].tolist()} must be >= 0")
    return p


def radius(profile: np.ndarray, z) -> np.ndarray:
    """Radius of a profile at heights z, extended linearly beyond its ends [m]."""
    z = np.asarray(z, dtype=float)
    k = np.clip(np.searchsorted(profile[:, 0], z) - 1, 0, len(profile) - 2)
    z0, r0 = profile[k, 0], profile[k, 1]
    slope = (profile[k + 1, 1] - r0) / (profile[k + 1, 0] - z0)
    return r0 + slope * (z - z0), slope


class Chamber:
    """The liners and the mantle grid (see the module docstring).

    ``mantle`` and ``concave`` are the profiles [m]; ``rings`` × ``sectors`` the grid on the
    mantle liner between the heights ``band`` (mantle frame [m], default: the whole mantle
    profile); ``discharge`` the mantle-frame height [m] of the ring whose smallest gap is
    the closed-side setting (default: the band's bottom).
    """

    def __init__(self, mantle, concave, rings: int = 12, sectors: int = 48,
                 band: tuple[float, float] | None = None, nodes: int = 2,
                 discharge: float | None = None) -> None:
        self.mantle = check_profile("mantle_profile", mantle)
        self.concave = check_profile("concave_profile", concave)
        for name, n, least, most in (("rings", rings, 1, 10_000),
                                     ("sectors", sectors, 8, MAX_SECTORS)):
            if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not (
                    least <= n <= most):
                raise ConfigurationError(f"{name} = {n!r} must be an integer in "
                                         f"[{least}, {most}]")
        lo, hi = band if band is not None else (self.mantle[0, 0], self.mantle[-1, 0])
        self.discharge = float(lo if discharge is None else discharge)
        # the grid: Gauss-Legendre nodes in height (``nodes`` per ring), sector midpoints in
        # azimuth (the periodic trapezoid rule)
        edges = np.linspace(lo, hi, rings + 1)
        x, wx = np.polynomial.legendre.leggauss(nodes)
        half = 0.5 * np.diff(edges)
        zeta = (0.5 * (edges[1:] + edges[:-1])[:, None] + half[:, None] * x).ravel()
        dz = (half[:, None] * wx).ravel()
        r, slope = radius(self.mantle, zeta)
        phi = (np.arange(sectors) + 0.5) * 2 * np.pi / sectors
        rings = rings * nodes  # rows of the grid from here on
        self.rings, self.sectors = rings, sectors
        self.zeta, self.phi = zeta, phi
        cos, sin = np.cos(phi), np.sin(phi)
        # points, outward unit normals and areas in the mantle frame, (rings, sectors, ...)
        self.points = np.stack([r[:, None] * cos, r[:, None] * sin,
                                np.broadcast_to(zeta[:, None], (rings, sectors))], axis=-1)
        k = 1.0 / np.sqrt(1.0 + slope ** 2)
        # each ring's radius, height and outward normal (k·cos φ, k·sin φ, −slope·k): the grid
        # is a surface of revolution (the compiled bed, crusher_pin/_ext/bed.h, works on this)
        self.ring_radius, self.ring_normal = r, np.stack([k, -slope * k], axis=-1)
        self.normals = np.stack([k[:, None] * cos, k[:, None] * sin,
                                 np.broadcast_to((-slope * k)[:, None], (rings, sectors))],
                                axis=-1)
        self.areas = (r * dz / k)[:, None] * (2 * np.pi / sectors) * np.ones(sectors)
        c = self.concave  # its pieces as cones ρ = a + b·z over [z0, z1]
        b = np.diff(c[:, 1]) / np.diff(c[:, 0])
        self.segments = [(c[i, 1] - b[i] * c[i, 0], b[i], c[i, 0], c[i + 1, 0])
                          for i in range(len(c) - 1)]

    def worn(self, depth: float) -> Chamber:
        """This chamber with its concave worn away by ``depth`` [m] along its normal (each
        cone ρ = a + b·z moved out to a + depth·√(1 + b²)): a copy, the mantle's grid shared."""
        import copy

        out = copy.copy(self)
        out.segments = [(a + depth * float(np.sqrt(1.0 + b * b)), b, z0, z1)
                        for (a, b, z0, z1) in self._unworn_segments()]
        out._unworn = self._unworn_segments()
        out.wear = float(depth)
        return out

    def _unworn_segments(self) -> list:
        return getattr(self, "_unworn", None) or self.segments

    # -- geometry at a pose ----------------------------------------------------------------
    def surface(self, X: np.ndarray):
        """Points and outward normals of the mantle grid at pose X, base frame:
        ((rings, sectors, 3), (rings, sectors, 3), R)."""
        X = np.asarray(X, dtype=float)
        R = rpy_matrix(X[3:])
        return self.points @ R.T + X[:3], self.normals @ R.T, R

    def gap(self, X: np.ndarray):
        """Gap [m] of every grid element at pose X, along the mantle's outward normal to the
        concave liner, with the hit points' heights [m] and the concave's inward normals
        there: ((rings, sectors), (rings, sectors), (rings, sectors, 3))."""
        p, n, _ = self.surface(X)
        return self.ray(p, n)

    def ray(self, p: np.ndarray, n: np.ndarray):
        """Distance t along n from p to the concave surface ρ = r_c(z): each piece of the
        profile is a cone ρ = a + b·z, whose intersection with the ray is the positive root
        of a quadratic; the piece whose heights hold the hit (the end pieces extended) wins."""
        px, py, pz = p[..., 0], p[..., 1], p[..., 2]
        nx, ny, nz = n[..., 0], n[..., 1], n[..., 2]
        t = np.full(pz.shape, np.nan)
        seg = self.segments
        for k, (a, b, z0, z1) in enumerate(seg):
            e = a + b * pz
            A = nx * nx + ny * ny - b * b * nz * nz
            B = 2.0 * (px * nx + py * ny - b * nz * e)
            C = px * px + py * py - e * e
            tk = (-B + np.sqrt(np.maximum(B * B - 4.0 * A * C, 0.0))) / (2.0 * A)
            zk = pz + tk * nz
            lo = -np.inf if k == 0 else z0
            hi = np.inf if k == len(seg) - 1 else z1
            take = np.isnan(t) & (zk >= lo) & (zk <= hi)
            t = np.where(take, tk, t)
        q = p[..., :2] + t[..., None] * n[..., :2]
        rho = np.hypot(q[..., 0], q[..., 1])
        z = pz + t * nz
        _, slope = radius(self.concave, z)
        # the liner's face towards the mantle: −∇(ρ − r_c(z)) = (−e_r, r_c') normalised
        inward = np.concatenate([-q / rho[..., None], slope[..., None]], axis=-1)
        inward /= np.sqrt(1.0 + slope ** 2)[..., None]
        return t, z, inward

    def settings(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Closed-side and open-side settings of every ring [m]: the smallest and largest gap
        of the ring's elements over ``poses`` (N, 6), e.g. one gyration of the trajectory."""
        g = np.stack([self.gap(X)[0] for X in np.asarray(poses, dtype=float)])
        return g.min(axis=(0, 2)), g.max(axis=(0, 2))

    def discharge_gaps(self, poses: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """(N, K) gaps [m] of the discharge ring's points at mantle azimuths ``phi`` (N, K)
        [rad] at ``poses`` (N, 6), along the mantle's outward normal to the concave."""
        X = np.asarray(poses, dtype=float)
        r, slope = radius(self.mantle, self.discharge)
        k = 1.0 / np.sqrt(1.0 + slope ** 2)
        c, s = np.cos(phi), np.sin(phi)
        pts = np.stack([r * c, r * s, np.full(phi.shape, self.discharge)], axis=-1)
        nrm = np.stack([k * c, k * s, np.full(phi.shape, -slope * k)], axis=-1)
        Rt = rpy_matrix(X[:, 3:]).transpose(0, 2, 1)  # p_k = R·pts_k: (K, 3) @ Rᵀ per pose
        p = np.matmul(pts, Rt) + X[:, None, :3]
        return self.ray(p, np.matmul(nrm, Rt))[0]

    @property
    def compiled_parameters(self) -> np.ndarray:
        """The closed-side search for the compiled twin (crusher_pin/_ext/css.h)."""
        r, slope = radius(self.mantle, self.discharge)
        seg = np.array(self.segments, dtype=float).ravel()
        return np.concatenate([[CSS_AZIMUTHS, CSS_REFINEMENTS, float(r), float(slope),
                                self.discharge, len(self.segments)], seg])

    def closed_side(self, poses: np.ndarray, backend: str = "auto") -> np.ndarray:
        """(N,) the instantaneous closed-side setting [m] at each of ``poses`` (N, 6): the
        smallest gap of the discharge ring (mantle height :attr:`discharge`) over the whole
        circumference. Found on :data:`CSS_AZIMUTHS` azimuths, then refined by parabolas
        through three gaps about the smallest, each step 8× narrower (tested against a dense
        search). ``backend="auto"`` runs the compiled twin (crusher_pin/_ext/css.c, the same
        steps, ~30× faster) where it was built; ``"numpy"`` this method's own code."""
        X = np.atleast_2d(np.asarray(poses, dtype=float))
        n = len(X)
        if backend == "auto" and _compiled is not None:
            out = np.empty(n)
            _compiled.closed_side(self.compiled_parameters, np.ascontiguousarray(X), out)
            return out
        h = 2 * np.pi / CSS_AZIMUTHS
        phi = np.broadcast_to(h * np.arange(CSS_AZIMUTHS), (n, CSS_AZIMUTHS))
        best = phi[np.arange(n), np.argmin(self.discharge_gaps(X, phi), axis=1)]
        for _ in range(CSS_REFINEMENTS):
            g = self.discharge_gaps(X, best[:, None] + h * np.array([-1.0, 0.0, 1.0]))
            curve = g[:, 0] - 2.0 * g[:, 1] + g[:, 2]
            ok = curve > 0
            step = np.where(ok, 0.5 * h * (g[:, 0] - g[:, 2]) / np.where(ok, curve, 1.0), 0.0)
            best = best + np.clip(step, -h, h)
            h /= 8.0
        return self.discharge_gaps(X, best[:, None])[:, 0]

    def check_home(self, X_home: np.ndarray) -> None:
        """Refuse liners that touch or cross at the home pose (:class:`ConfigurationError`)."""
        t, z, _ = self.gap(X_home)
        inside = (z >= self.concave[0, 0]) & (z <= self.concave[-1, 0])
        if np.any(inside) and np.min(t[inside]) <= 0:
            k = np.unravel_index(np.argmin(np.where(inside, t, np.inf)), t.shape)
            raise ConfigurationError(
                f"the liners intersect at home: the gap at mantle height "
                f"{1e3 * self.zeta[k[0]]:.1f} mm is {1e3 * t[k]:.2f} mm (must be > 0); change "
                f"mantle_profile or concave_profile")


@dataclass(frozen=True)
class Bed:
    """Coefficients of the material bed (SI): ``k1``, ``k2`` [Pa]; ``fill_height`` [m] (base
    frame), ``fill_transition`` [m], ``closing_speed`` v_ε [m/s] (as used;
    :meth:`MaterialLoad.for_trajectory` scales the parameter file's 1 Hz value with the
    gyration rate)."""

    k1: float
    k2: float
    fill_height: float
    fill_transition: float
    closing_speed: float

    def __post_init__(self) -> None:
        for name in ("k1", "k2"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ConfigurationError(f"material {name} = {v!r} Pa must be finite and >= 0")
        for name in ("fill_transition", "closing_speed"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ConfigurationError(f"material {name} = {v!r} must be finite and > 0")
        if not np.isfinite(self.fill_height):
            raise ConfigurationError(f"material fill_height = {self.fill_height!r} m must be "
                                     f"finite")

    def pressure(self, s: np.ndarray) -> np.ndarray:
        """P(s) [Pa] of compression ratios s >= 0."""
        return s * (self.k1 + self.k2 * s)
