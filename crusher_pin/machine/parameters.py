"""Physical parameters of the robotic crusher, in SI units.

`CrusherParameters` is the one place the model's numbers live. The default
instance is read from ``crusher_pin/data/crusher.toml`` (paper units: mm,
kg·mm², degrees), converted to SI exactly once in :meth:`from_file`.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from .. import io
from ..errors import ParameterError
from .chamber import Bed, Chamber, check_profile

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

DEFAULT_PARAMETER_FILE = Path(__file__).resolve().parents[1] / "data" / "crusher.toml"

MM = 1000.0  # mm per m: lengths are divided by it
KG_MM2 = 1e6  # kg·mm² per kg·m²: inertias are divided by it
#: [kg] CHOSEN: the part of the mantle assembly that moves with a compliant hinge's socket
#: (the ball housing and its bracket), taken from the published mantle mass at the hinge
#: point a_i, so that the rigid limit is the published mantle exactly (docs/elasticity.md)
HINGE_SOCKET_MASS = 1.0
#: [m] the mantle grid covers the chamber (concave bottom to fill level) and this much more
CHAMBER_MARGIN = 0.08


@dataclass(frozen=True)
class CrusherParameters:
    """Masses, inertias and geometry of the 6-DOF robotic crusher (SI).

    Frames: base frame O-XYZ at the centre of the base hinge circle, Z up;
    mantle frame O1-X1Y1Z1 at the centre of the mantle hinge circle, Z1 along
    the mantle axis (docs/lagrange.md, Coordinates).
    """

    mantle_mass: float  # [kg] M, mantle assembly
    mantle_inertia: tuple[float, float, float]  # [kg·m²] diag about the CoM, mantle axes
    mantle_com_height: float  # [m] h1, CoM above the mantle hinge plane along Z1
    home_height: float  # [m] h, mantle hinge plane above the base hinge plane at home
    cylinder_mass: float  # [kg] m1, point mass per leg
    cylinder_com: float  # [m] s1, from the base hinge along the leg
    rod_mass: float  # [kg] m2, point mass per leg
    rod_com: float  # [m] s2, from the mantle hinge along the leg
    base_radius: float  # [m] R_b, base hinge circle radius
    mantle_radius: float  # [m] R_p, mantle hinge circle radius
    base_angles: tuple[float, ...]  # [rad] phi_b of legs 1..6
    mantle_angles: tuple[float, ...]  # [rad] phi_p of legs 1..6
    stroke_min: float  # [m] shortest actuator length, hinge to hinge
    stroke_max: float  # [m] longest actuator length, hinge to hinge
    effort_limit: float  # [N] actuator force limit (URDF)
    velocity_limit: float  # [m/s] actuator speed limit (URDF)
    cone_limit: float  # [rad] universal-joint tilt limit from the home leg direction
    condition_limit: float  # [-] max condition number of the dimensionless Jacobian
    gravity: float  # [m/s²] magnitude, acting along -Z
    #: [m] mantle liner (height above the mantle hinge plane on Z1, radius), bottom to top
    mantle_profile: tuple[tuple[float, float], ...] = ((0.0, 0.32), (0.38, 0.0))
    #: [m] concave liner (height above the base hinge plane, inner radius), bottom to top
    concave_profile: tuple[tuple[float, float], ...] = ((0.29393, 0.37), (0.55393, 0.30))
    concave_wall: float = 0.04  # [m] visual only
    chamber_rings: int = 10  # quadrature of the mantle liner: rings of 2 Gauss nodes in height
    chamber_sectors: int = 48  # quadrature of the mantle liner (azimuths)
    bed_k1: float = 4.0e4  # [Pa] material bed: p = k1·s + k2·s²
    bed_k2: float = 8.0e4  # [Pa]
    fill_height: float = 0.45  # [m] choke level, base frame
    fill_transition: float = 0.015  # [m]
    closing_speed: float = 0.01  # [m/s] v_ε
    base_ring_radius: float = 0.40  # [m] visual only
    #: [m] (6, 3) manufacturing errors added to the base hinge points b_i (base frame), or None
    base_offsets: tuple[tuple[float, float, float], ...] | None = None
    #: [m] (6, 3) manufacturing errors added to the mantle hinge points a_i (mantle frame)
    mantle_offsets: tuple[tuple[float, float, float], ...] | None = None
    #: [m] (6,) the encoders' zero offsets: leg i's encoder reads l_i + encoder_offsets[i]
    encoder_offsets: tuple[float, ...] = (0.0,) * 6
    # -- compliance (docs/elasticity.md); all None: the rigid machine, unchanged ------------
    #: [N/m] (6,) each leg's axial stiffness: a spring in series with its drive, or None
    leg_stiffness: tuple[float, ...] | None = None
    #: [N·s/m] (6,) the leg springs' viscous damping (needs leg_stiffness; None: 0)
    leg_damping: tuple[float, ...] | None = None
    #: [kg] the moving mass on the drive side of each leg spring (piston and oil, or a rotor's
    #: reflected inertia), along the drive's own axis; > 0, needed with leg_stiffness
    drive_mass: float | None = None
    #: [N/m] (6,) each mantle hinge's translational (radial) stiffness, isotropic, or None
    hinge_stiffness: tuple[float, ...] | None = None
    #: [N·s/m] (6,) the hinge springs' viscous damping (needs hinge_stiffness; None: 0)
    hinge_damping: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        for name in (
            "mantle_mass", "mantle_com_height", "home_height", "cylinder_com", "rod_com",
            "base_radius", "mantle_radius", "stroke_min", "stroke_max", "effort_limit",
            "velocity_limit",
            "cone_limit", "condition_limit", "concave_wall", "base_ring_radius",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(f"{name} = {value!r} must be finite and > 0")
        for name in ("cylinder_mass", "rod_mass", "gravity"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ParameterError(f"{name} = {value!r} must be finite and >= 0")
        inertia = self.mantle_inertia
        if len(inertia) != 3 or not all(math.isfinite(i) and i > 0 for i in inertia):
            raise ParameterError(f"mantle_inertia = {inertia!r} must be three values > 0")
        a, b, c = inertia
        if a + b < c or b + c < a or a + c < b:
            raise ParameterError(f"mantle_inertia = {inertia!r} violates the triangle inequality")
        for name in ("base_angles", "mantle_angles"):
            angles = getattr(self, name)
            if len(angles) != 6 or not all(math.isfinite(x) for x in angles):
                raise ParameterError(f"{name} must hold six finite angles, got {angles!r}")
        for name in ("base_offsets", "mantle_offsets"):
            off = getattr(self, name)
            if off is not None:
                arr = np.asarray(off, dtype=float)
                if arr.shape != (6, 3) or not np.all(np.isfinite(arr)):
                    raise ParameterError(f"{name} must be six finite (x, y, z) offsets [m], got "
                                         f"shape {arr.shape}")
                object.__setattr__(self, name, tuple(tuple(float(x) for x in row) for row in arr))
        enc = np.asarray(self.encoder_offsets, dtype=float)
        if enc.shape != (6,) or not np.all(np.isfinite(enc)):
            raise ParameterError(f"encoder_offsets must be six finite offsets [m], got "
                                 f"{np.asarray(self.encoder_offsets).tolist()}")
        object.__setattr__(self, "encoder_offsets", tuple(float(x) for x in enc))
        self._check_compliance()
        for name, pts in (("base", self.base_points), ("mantle", self.mantle_points)):
            dist = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=-1)
            np.fill_diagonal(dist, np.inf)
            if dist.min() < 1e-6:
                i, j = np.unravel_index(np.argmin(dist), dist.shape)
                raise ParameterError(f"{name} hinge points {i + 1} and {j + 1} coincide")
        if self.stroke_min >= self.stroke_max:
            raise ParameterError(
                f"stroke [{self.stroke_min}, {self.stroke_max}] m is empty"
            )
        for i, length in enumerate(self.home_leg_lengths, start=1):
            if not self.stroke_min <= length <= self.stroke_max:
                raise ParameterError(
                    f"home length of leg {i} = {length:.6g} m outside stroke "
                    f"[{self.stroke_min:.6g}, {self.stroke_max:.6g}] m"
                )
        for name in ("mantle_profile", "concave_profile"):
            object.__setattr__(self, name, _profile_mm(getattr(self, name), name, scale=1.0))
            check_profile(name, getattr(self, name))  # ConfigurationError: heights, radii
        if not self.concave_profile[0][0] < self.fill_height <= self.concave_profile[-1][0]:
            from ..errors import ConfigurationError

            raise ConfigurationError(
                f"material fill_height = {1e3 * self.fill_height:.1f} mm is outside the chamber: "
                f"it must lie above the concave's lower edge "
                f"({1e3 * self.concave_profile[0][0]:.1f} mm) and at most at its top "
                f"({1e3 * self.concave_profile[-1][0]:.1f} mm)")
        self.chamber.check_home(self.home_pose)  # ConfigurationError: profiles, crossing liners
        _ = self.bed  # ConfigurationError: coefficients

    def _check_compliance(self) -> None:
        """Six finite values per compliance (a scalar is all six), springs > 0, dampings >= 0,
        a drive mass > 0 with leg springs, no damping without its spring."""
        for name, positive in (("leg_stiffness", True), ("leg_damping", False),
                               ("hinge_stiffness", True), ("hinge_damping", False)):
            value = getattr(self, name)
            if value is None:
                continue
            object.__setattr__(self, name, six_values(name, value, positive,
                                                      "N/m" if positive else "N·s/m"))
        for damping, spring in (("leg_damping", "leg_stiffness"),
                                ("hinge_damping", "hinge_stiffness")):
            if getattr(self, damping) is not None and getattr(self, spring) is None:
                raise ParameterError(f"{damping} needs {spring}: there is no spring to damp")
        if self.leg_stiffness is None:
            if self.drive_mass is not None:
                raise ParameterError(f"drive_mass = {self.drive_mass!r} kg needs leg_stiffness: "
                                     f"on a rigid leg the drive side is the leg")
            return
        m = self.drive_mass
        if isinstance(m, bool) or not isinstance(m, (int, float, np.floating)) \
                or not (math.isfinite(m) and m > 0):
            raise ParameterError(f"drive_mass = {m!r} must be a finite mass > 0 [kg]: a leg "
                                 f"spring needs the moving mass on its drive side")
        object.__setattr__(self, "drive_mass", float(m))
        if not self.rod_mass > 0:
            raise ParameterError(f"leg_stiffness needs rod_mass > 0 (got {self.rod_mass!r} kg): "
                                 f"the spring's load side must carry mass")

    @property
    def elastic(self) -> bool:
        """True when the machine has any compliance (leg or hinge springs)."""
        return self.leg_stiffness is not None or self.hinge_stiffness is not None

    @cached_property
    def mantle_body(self) -> tuple[float, np.ndarray, np.ndarray]:
        """(mass [kg], CoM (3,) [m], inertia (3, 3) about the CoM [kg·m²]) of the mantle body in
        its frame: the published mantle, less the six hinge sockets (:data:`HINGE_SOCKET_MASS`
        at a_i) when the hinges are compliant, so that body and sockets together are the
        published mantle."""
        com = np.array([0.0, 0.0, self.mantle_com_height])
        inertia = np.diag(self.mantle_inertia)
        if self.hinge_stiffness is None:
            return self.mantle_mass, com, inertia

        def shift(r: np.ndarray) -> np.ndarray:  # a unit point mass at r, about the origin
            return float(r @ r) * np.eye(3) - np.outer(r, r)

        m_s, a = HINGE_SOCKET_MASS, self.mantle_points
        mass = self.mantle_mass - 6 * m_s
        about_o = inertia + self.mantle_mass * shift(com) - m_s * sum(shift(r) for r in a)
        com_b = (self.mantle_mass * com - m_s * a.sum(axis=0)) / mass
        inertia_b = about_o - mass * shift(com_b)
        if mass <= 0 or np.linalg.eigvalsh(inertia_b).min() <= 0:
            raise ParameterError(f"the mantle ({self.mantle_mass:g} kg) is too light for six "
                                 f"compliant hinge sockets of {m_s:g} kg each")
        return mass, com_b, inertia_b

    # -- derived geometry (cached: the dataclass is frozen) --------------------
    @cached_property
    def chamber(self):
        """The crushing chamber (:class:`crusher_pin.machine.chamber.Chamber`) of the liner
        profiles."""
        m, c, h = self.mantle_profile, self.concave_profile, self.home_height
        margin = CHAMBER_MARGIN  # the mantle's room to move up or down under load
        band = (max(m[0][0], c[0][0] - h - margin), min(m[-1][0], self.fill_height - h + margin))
        # the discharge: the mantle ring level with the concave's lower edge at home
        return Chamber(m, c, self.chamber_rings, self.chamber_sectors, band=band,
                       discharge=c[0][0] - h)

    @cached_property
    def bed(self):
        """The material bed's coefficients (:class:`crusher_pin.machine.chamber.Bed`)."""
        return Bed(self.bed_k1, self.bed_k2, self.fill_height, self.fill_transition,
                   self.closing_speed)

    @cached_property
    def base_points(self) -> np.ndarray:
        """(6, 3) base hinge points b_i in the base frame [m] (with ``base_offsets``)."""
        phi = np.asarray(self.base_angles)
        pts = self.base_radius * np.stack([np.cos(phi), np.sin(phi), np.zeros(6)], axis=1)
        return pts if self.base_offsets is None else pts + np.asarray(self.base_offsets)

    @cached_property
    def mantle_points(self) -> np.ndarray:
        """(6, 3) mantle hinge points a_i in the mantle frame [m] (with ``mantle_offsets``)."""
        phi = np.asarray(self.mantle_angles)
        pts = self.mantle_radius * np.stack([np.cos(phi), np.sin(phi), np.zeros(6)], axis=1)
        return pts if self.mantle_offsets is None else pts + np.asarray(self.mantle_offsets)

    @cached_property
    def home_pose(self) -> np.ndarray:
        """Home task coordinates X0 = (0, 0, h, 0, 0, 0) [m, rad]."""
        return np.array([0.0, 0.0, self.home_height, 0.0, 0.0, 0.0])

    @cached_property
    def home_leg_vectors(self) -> np.ndarray:
        """(6, 3) vectors from b_i to the mantle hinge a_i at home [m], base frame."""
        return self.mantle_points + np.array([0.0, 0.0, self.home_height]) - self.base_points

    @cached_property
    def home_leg_lengths(self) -> np.ndarray:
        """(6,) leg lengths at home [m]."""
        return np.linalg.norm(self.home_leg_vectors, axis=1)

    @cached_property
    def home_leg_directions(self) -> np.ndarray:
        """(6, 3) unit leg directions at home, base frame."""
        return self.home_leg_vectors / self.home_leg_lengths[:, None]

    # -- construction ------------------------------------------------------------
    @classmethod
    def from_file(cls, path: str | Path | None = None) -> CrusherParameters:
        """Read a parameter file in the paper's units and convert it to SI.

        ``path`` defaults to the repository's ``crusher_pin/data/crusher.toml``.
        """
        path = Path(path) if path is not None else DEFAULT_PARAMETER_FILE
        text = io.read_text(path, "parameter file", ParameterError)
        try:
            raw = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ParameterError(f"cannot read parameter file {path}: {exc}") from None
        try:
            m, a, h, ws, env = (raw[k] for k in ("mantle", "actuator", "hinges", "workspace",
                                                 "environment"))
            vis, ch, mat = raw.get("visual", {}), raw.get("chamber", {}), raw.get("material", {})
            visual = {f: vis[f"{f}_mm"] / MM for f in ("base_ring_radius",) if f"{f}_mm" in vis}
            if ch:
                visual.update(
                    mantle_profile=_profile_mm(ch["mantle_profile_mm"], "mantle_profile_mm"),
                    concave_profile=_profile_mm(ch["concave_profile_mm"], "concave_profile_mm"),
                    concave_wall=ch["concave_wall_mm"] / MM, chamber_rings=ch["rings"],
                    chamber_sectors=ch["sectors"])
            cal = raw.get("calibration", {})
            for key, field, shape in (("base_offsets_mm", "base_offsets", (6, 3)),
                                      ("mantle_offsets_mm", "mantle_offsets", (6, 3)),
                                      ("encoder_offsets_mm", "encoder_offsets", (6,))):
                if key in cal:
                    try:
                        arr = np.asarray(cal[key], dtype=float)
                    except (TypeError, ValueError):
                        arr = np.zeros(0)
                    if arr.shape != shape:
                        raise ParameterError(f"parameter file {path}: [calibration] {key} must "
                                             f"have shape {shape}, got {arr.shape}")
                    visual[field] = (tuple(map(tuple, arr / MM)) if arr.ndim == 2
                                     else tuple(arr / MM))
            el = raw.get("elasticity", {})
            for key, field in (("leg_stiffness_n_per_m", "leg_stiffness"),
                               ("leg_damping_n_s_per_m", "leg_damping"),
                               ("drive_mass_kg", "drive_mass"),
                               ("hinge_stiffness_n_per_m", "hinge_stiffness"),
                               ("hinge_damping_n_s_per_m", "hinge_damping")):
                if key in el:
                    visual[field] = el[key]
            unknown = sorted(set(el) - {"leg_stiffness_n_per_m", "leg_damping_n_s_per_m",
                                        "drive_mass_kg", "hinge_stiffness_n_per_m",
                                        "hinge_damping_n_s_per_m"})
            if unknown:
                raise ParameterError(f"parameter file {path}: unknown [elasticity] entry "
                                     f"{unknown[0]!r}; known: leg_stiffness_n_per_m, "
                                     f"leg_damping_n_s_per_m, drive_mass_kg, "
                                     f"hinge_stiffness_n_per_m, hinge_damping_n_s_per_m")
            if mat:
                visual.update(bed_k1=mat["k1_kpa"] * 1e3, bed_k2=mat["k2_kpa"] * 1e3,
                              fill_height=mat["fill_height_mm"] / MM,
                              fill_transition=mat["fill_transition_mm"] / MM,
                              closing_speed=mat["closing_speed_mm_s"] / MM)
            return cls(
                mantle_mass=float(m["mass_kg"]),
                mantle_inertia=tuple(float(i) / KG_MM2 for i in m["inertia_kg_mm2"]),
                mantle_com_height=m["com_height_mm"] / MM,
                home_height=m["home_height_mm"] / MM,
                cylinder_mass=float(a["cylinder_mass_kg"]),
                cylinder_com=a["cylinder_com_mm"] / MM,
                rod_mass=float(a["rod_mass_kg"]),
                rod_com=a["rod_com_mm"] / MM,
                stroke_min=a["stroke_mm"][0] / MM,
                stroke_max=a["stroke_mm"][1] / MM,
                effort_limit=float(a["effort_limit_n"]),
                velocity_limit=a["velocity_limit_mm_s"] / MM,
                base_radius=h["base_radius_mm"] / MM,
                mantle_radius=h["mantle_radius_mm"] / MM,
                base_angles=tuple(math.radians(x) for x in h["base_angles_deg"]),
                mantle_angles=tuple(math.radians(x) for x in h["mantle_angles_deg"]),
                cone_limit=math.radians(h["cone_limit_deg"]),
                condition_limit=float(ws["condition_limit"]),
                gravity=float(env["gravity_m_s2"]),
                **visual,
            )
        except (KeyError, IndexError, TypeError) as exc:
            raise ParameterError(f"parameter file {path}: missing or malformed entry {exc}") from exc

    def to_file(self, path: str | Path) -> Path:
        """Write every parameter as a parameter file (atomically) that :meth:`from_file` reads
        back as these parameters (to the last bit or one rounding of the mm and degree
        conversions); returns the path."""
        f = repr

        def arr(values, scale: float = 1.0) -> str:
            values = np.asarray(values, dtype=float)
            if values.ndim == 2:
                return "[" + ", ".join(arr(row, scale) for row in values) + "]"
            return "[" + ", ".join(f(float(x) * scale) for x in values) + "]"

        lines = [
            "# crusher-pin parameter file, written by CrusherParameters.to_file (paper units: mm,",
            "# kg, kg*mm^2, degrees; compliance in SI). The published design's file, with its",
            "# sources, is crusher_pin/data/crusher.toml.",
            "", "[mantle]", f"mass_kg = {f(self.mantle_mass)}",
            f"inertia_kg_mm2 = {arr(self.mantle_inertia, KG_MM2)}",
            f"com_height_mm = {f(self.mantle_com_height * MM)}",
            f"home_height_mm = {f(self.home_height * MM)}",
            "", "[actuator]", f"cylinder_mass_kg = {f(self.cylinder_mass)}",
            f"cylinder_com_mm = {f(self.cylinder_com * MM)}",
            f"rod_mass_kg = {f(self.rod_mass)}", f"rod_com_mm = {f(self.rod_com * MM)}",
            f"stroke_mm = {arr((self.stroke_min, self.stroke_max), MM)}",
            f"effort_limit_n = {f(self.effort_limit)}",
            f"velocity_limit_mm_s = {f(self.velocity_limit * MM)}",
            "", "[hinges]", f"base_radius_mm = {f(self.base_radius * MM)}",
            f"mantle_radius_mm = {f(self.mantle_radius * MM)}",
            f"base_angles_deg = {arr(np.degrees(self.base_angles))}",
            f"mantle_angles_deg = {arr(np.degrees(self.mantle_angles))}",
            f"cone_limit_deg = {f(math.degrees(self.cone_limit))}",
            "", "[workspace]", f"condition_limit = {f(self.condition_limit)}",
            "", "[environment]", f"gravity_m_s2 = {f(self.gravity)}",
            "", "[chamber]", f"mantle_profile_mm = {arr(self.mantle_profile, MM)}",
            f"concave_profile_mm = {arr(self.concave_profile, MM)}",
            f"concave_wall_mm = {f(self.concave_wall * MM)}",
            f"rings = {self.chamber_rings}", f"sectors = {self.chamber_sectors}",
            "", "[material]", f"k1_kpa = {f(self.bed_k1 / 1e3)}", f"k2_kpa = {f(self.bed_k2 / 1e3)}",
            f"fill_height_mm = {f(self.fill_height * MM)}",
            f"fill_transition_mm = {f(self.fill_transition * MM)}",
            f"closing_speed_mm_s = {f(self.closing_speed * MM)}",
            "", "[visual]", f"base_ring_radius_mm = {f(self.base_ring_radius * MM)}",
            "", "[calibration]", f"encoder_offsets_mm = {arr(self.encoder_offsets, MM)}",
        ]
        lines += [f"{name}_mm = {arr(getattr(self, name), MM)}"
                  for name in ("base_offsets", "mantle_offsets") if getattr(self, name)]
        elastic = [(key, getattr(self, field)) for key, field in (
            ("leg_stiffness_n_per_m", "leg_stiffness"), ("leg_damping_n_s_per_m", "leg_damping"),
            ("drive_mass_kg", "drive_mass"), ("hinge_stiffness_n_per_m", "hinge_stiffness"),
            ("hinge_damping_n_s_per_m", "hinge_damping")) if getattr(self, field) is not None]
        if elastic:
            lines += ["", "[elasticity]   # docs/elasticity.md"]
            lines += [f"{k} = {f(v) if isinstance(v, float) else arr(v)}" for k, v in elastic]
        return io.write_text(path, "\n".join(lines) + "\n")

    def replace(self, **changes: object) -> CrusherParameters:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def rigid(self) -> CrusherParameters:
        """A copy without compliance: the same masses and geometry on rigid legs and hinges
        (the model a controller holds unless it is given the elastic one)."""
        if not self.elastic:
            return self
        return self.replace(leg_stiffness=None, leg_damping=None, drive_mass=None,
                            hinge_stiffness=None, hinge_damping=None)

    def scaled(self, mantle: float = 1.0, legs: float = 1.0) -> CrusherParameters:
        """A copy with the mantle's mass and inertia × ``mantle`` and the leg masses × ``legs``.

        This is how the controllers' deliberately wrong models are made (docs/robust_control.md, Plant).
        """
        return self.replace(
            mantle_mass=self.mantle_mass * mantle,
            mantle_inertia=tuple(i * mantle for i in self.mantle_inertia),
            cylinder_mass=self.cylinder_mass * legs,
            rod_mass=self.rod_mass * legs,
        )


def six_values(name: str, value: object, positive: bool, unit: str) -> tuple[float, ...]:
    """``value`` (a number or six) as six finite floats, each > 0 (``positive``) or >= 0; else a
    :class:`ParameterError` naming ``name``, the value and the rule."""
    rule = "> 0" if positive else ">= 0"
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} = {value!r:.60} must be a number or six numbers "
                             f"[{unit}]") from None
    if isinstance(value, (bool, np.bool_)) or arr.ndim > 1 or arr.size not in (1, 6):
        raise ParameterError(f"{name} = {value!r:.60} must be a number or six numbers (one a "
                             f"leg) [{unit}], got {arr.size} value(s)")
    arr = np.broadcast_to(arr.ravel(), (6,))
    bad = ~np.isfinite(arr) | ((arr <= 0) if positive else (arr < 0))
    if bad.any():
        i = int(np.argmax(bad))
        raise ParameterError(f"{name} of leg {i + 1} = {float(arr[i])!r} [{unit}] must be finite and "
                             f"{rule}")
    return tuple(float(x) for x in arr)


def _profile_mm(points, name: str, scale: float = MM) -> tuple[tuple[float, float], ...]:
    """A profile's (height, radius) pairs divided by ``scale``, or :class:`ParameterError`."""
    try:
        arr = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        arr = np.zeros((0,))
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ParameterError(f"{name} must be a list of (height, radius) pairs, got {points!r}")
    return tuple((float(z) / scale, float(r) / scale) for z, r in arr)


def default_parameters() -> CrusherParameters:
    """The parameters of the published design (the repository's parameter file)."""
    return CrusherParameters.from_file()
