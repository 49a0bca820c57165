"""A calibration campaign: the poses the machine is driven to, what an external instrument and
the encoders read there, simulated on a known machine or read from a real campaign's file.

- **The instrument** (CHOSEN defaults of a laser-tracker class instrument with a 6-DOF
  target on the mantle): the mantle pose in the base frame with white noise of σ = 10 µm per
  position coordinate and 20 µrad per angle (:data:`POSE_NOISE`).
- **The encoders**: the machine's own, as :class:`~crusher_pin.control.chain.EncoderSensor`
  reads them (resolution, noise, the machine's zero offsets).
- **The design rule** (:func:`design`): from reachable candidate poses (inside the nominal
  workspace with a margin), greedily the one that most lowers the predicted variance of the
  calibrated pose along the gyration the machine will run (a task-oriented, I-optimal
  design; the D-optimal observability index of Sun & Hollerbach and Daney, Robotica 21, 2003,
  maximises the information on all 42 parameters alike instead), then exchange passes.
- **A real campaign's file** (:func:`read_csv`): one row per pose, the header
  ``x_m,y_m,z_m,alpha_rad,beta_rad,gamma_rad,l1_m,l2_m,l3_m,l4_m,l5_m,l6_m``: the measured
  pose (base frame, the SPEC's roll-pitch-yaw) and the six encoder readings there.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import io
from ..control.chain.sensors import EncoderSensor
from ..control.trajectory import PrecessionTrajectory
from ..errors import ConfigurationError, WorkspaceError
from ..machine import kinematics
from ..machine.parameters import CrusherParameters
from . import model

#: [m, rad] σ of the instrument per position coordinate and per angle (CHOSEN: a laser
#: tracker with a 6-DOF target, e.g. 10 µm and 20 µrad over a 1 m machine)
POSE_NOISE = (10e-6, 20e-6)
CANDIDATES = 1500  # reachable candidate poses the design picks from
#: [m, m, m, rad, rad, rad] half-widths of the candidates' box about home: the calibration
#: is run across the workspace, beyond the gyration (±14 mm, ±2°)
SPAN = np.array([0.04, 0.04, 0.035, np.radians(6), np.radians(6), np.radians(10)])
#: the candidates keep this far inside the nominal workspace, so that a machine off its drawing
#: by a few millimetres still reaches them: [m] of stroke at each end, [rad] of hinge cone, and
#: a factor on the conditioning limit
MARGIN = (0.003, np.radians(2.0), 0.8)
GYRATION_SAMPLES = 240  # poses of one period of the paper's gyration for the pose errors
HEADER = ("x_m", "y_m", "z_m", "alpha_rad", "beta_rad", "gamma_rad",
          "l1_m", "l2_m", "l3_m", "l4_m", "l5_m", "l6_m")


@dataclass(frozen=True)
class Campaign:
    """What a campaign brings back: the measured poses (n, 6) [m, rad] and the encoder
    readings at them (n, 6) [m]; the instrument's noise (σ [m], σ [rad]) and the readings'
    (σ [m]: the quantisation r/√12 with the encoders' white noise), which weight the fit;
    ``true_poses`` where the campaign was simulated."""

    poses: np.ndarray
    readings: np.ndarray
    pose_noise: tuple[float, float] = POSE_NOISE
    reading_noise: float = 1e-6 / math.sqrt(12.0)
    true_poses: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in ("poses", "readings"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.ndim != 2 or arr.shape[1] != 6:
                raise ConfigurationError(f"campaign {name} must be (n, 6), got shape "
                                         f"{arr.shape}")
            if not np.all(np.isfinite(arr)):
                bad = np.argwhere(~np.isfinite(arr))[0]
                raise ConfigurationError(f"campaign {name}[{bad[0]}, {bad[1]}] = "
                                         f"{float(arr[tuple(bad)])!r} is not finite")
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "pose_noise", check_noise(self.pose_noise))
        if not (math.isfinite(self.reading_noise) and self.reading_noise > 0):
            raise ConfigurationError(f"reading noise {self.reading_noise!r} m must be finite "
                                     f"and > 0")
        if len(self.poses) != len(self.readings):
            raise ConfigurationError(f"campaign has {len(self.poses)} poses but "
                                     f"{len(self.readings)} rows of readings")


def gyration_poses(n: int = GYRATION_SAMPLES) -> np.ndarray:
    """(n, 6) poses along one period of the paper's gyration [m, rad]."""
    traj = PrecessionTrajectory()
    return traj(np.linspace(0.0, 2 * np.pi / traj.omega, n, endpoint=False))[0]


#: the largest instrument noise (σ_position [m], σ_orientation [rad]) a campaign takes
#: (CHOSEN, a plausibility bound: 10 mm and 0.1 rad are a quarter to one of the poses' span
#: about home, SPAN, so a larger σ measures nothing; 1e300 would overflow the covariance)
MAX_POSE_NOISE = (0.01, 0.1)


def check_noise(pose_noise: tuple[float, float]) -> tuple[float, float]:
    """The instrument's (σ_position [m], σ_orientation [rad]): two finite values >= 0."""
    try:
        sp, so = (float(x) for x in pose_noise)
    except (TypeError, ValueError):
        raise ConfigurationError(f"pose noise {pose_noise!r} must be two numbers [m, rad]") \
            from None
    if not (math.isfinite(sp) and math.isfinite(so) and sp >= 0 and so >= 0):
        raise ConfigurationError(f"pose noise ({sp!r} m, {so!r} rad) must be finite and >= 0")
    if sp > MAX_POSE_NOISE[0] or so > MAX_POSE_NOISE[1]:
        raise ConfigurationError(f"pose noise ({sp:g} m, {so:g} rad) is implausible: an "
                                 f"instrument's σ is at most {MAX_POSE_NOISE[0]:g} m and "
                                 f"{MAX_POSE_NOISE[1]:g} rad (calibration.campaign.MAX_POSE_NOISE)")
    return sp, so


def candidates(nominal: CrusherParameters, n: int = CANDIDATES, seed: int = 0) -> np.ndarray:
    """(n, 6) reachable poses: uniform in :data:`SPAN` about home, inside the nominal
    workspace (stroke, hinge cones, conditioning) by :data:`MARGIN`."""
    stroke, cone, cond = MARGIN
    inner = nominal.replace(stroke_min=nominal.stroke_min + stroke,
                            stroke_max=nominal.stroke_max - stroke,
                            cone_limit=nominal.cone_limit - cone,
                            condition_limit=nominal.condition_limit * cond)
    geom = kinematics.geometry_from_params(inner)
    return kinematics.sample_poses(geom, nominal.home_pose, n, np.random.default_rng(seed),
                                   span=SPAN)


def pose_sensitivity(nominal: CrusherParameters, poses: np.ndarray) -> np.ndarray:
    """(6n, 42) ∂X̂/∂θ at ``poses``: how an error of the believed θ moves the pose its forward
    kinematics computes from the readings, δX̂ = −J_X⁻¹·J_θ·δθ (J_X = ∂l/∂X, J_θ the
    identification Jacobian's rows there) [m or rad per m]."""
    theta = model.theta_of(nominal)
    geom = kinematics.geometry_from_params(nominal)
    J_theta = model.jacobian(theta, poses).reshape(len(poses), 6, model.N_PARAMETERS)
    return np.concatenate([-np.linalg.solve(kinematics.jacobian(geom, X), Jt)
                           for X, Jt in zip(poses, J_theta)])


def design(nominal: CrusherParameters, count: int, rule: str = "greedy",
           seed: int = 0, pool: np.ndarray | None = None,
           targets: np.ndarray | None = None, pose_noise: tuple[float, float] = POSE_NOISE,
           reading_noise: float = 1e-6 / math.sqrt(12.0)) -> np.ndarray:
    """(count, 6) the campaign's poses by ``rule``: "greedy" or "random" (the first ``count``
    candidates of the pool).

    "greedy" is a task-oriented (I-optimal) design: with the residuals whitened by the noise
    they carry (:func:`model.whitening`) the identified θ has covariance (JᵀJ)⁻¹, so the pose
    the calibrated geometry computes at a target pose
    has covariance G·(JᵀJ)⁻¹·Gᵀ (G = :func:`pose_sensitivity`, metres and radians counted
    alike). Poses are added one at a time, each the candidate that most lowers
    trace(G·(JᵀJ + εI)⁻¹·Gᵀ) summed over ``targets`` (default: the paper's gyration), by the
    rank-6 Woodbury update; then exchange passes swap a chosen pose for a better candidate
    (Fedorov) until none helps. ε regularises the first few poses, before JᵀJ has full rank."""
    if rule not in ("greedy", "random"):
        raise ConfigurationError(f"design rule {rule!r}: choose greedy or random")
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
        raise ConfigurationError(f"poses = {count!r} must be a whole number >= 1")
    pool = candidates(nominal, max(CANDIDATES, 4 * count), seed) if pool is None else pool
    if rule == "random":
        return pool[:count]
    if targets is None:
        targets = gyration_poses(48)
    G = pose_sensitivity(nominal, targets)
    GtG = G.T @ G
    theta = model.theta_of(nominal)
    Jc = model.whitening(theta, pool, pose_noise, reading_noise) @ model.jacobian(
        theta, pool).reshape(len(pool), 6, model.N_PARAMETERS)
    info_all = np.einsum("nki,nkj->ij", Jc, Jc) / len(pool)
    ridge = 1e-6 * float(np.trace(info_all)) / model.N_PARAMETERS
    eye6, JcT = np.eye(6), Jc.transpose(0, 2, 1)

    def cost(info: np.ndarray) -> float:
        return float(np.trace(np.linalg.solve(info + ridge * np.eye(model.N_PARAMETERS), GtG)))

    def gains(info: np.ndarray) -> np.ndarray:
        """How much adding each candidate lowers the cost (Woodbury, all candidates at once)."""
        P = np.linalg.inv(info + ridge * np.eye(model.N_PARAMETERS))
        JP, JQ = Jc @ P, Jc @ (P @ GtG @ P)
        S, T = JP @ JcT, JQ @ JcT
        return np.trace(np.linalg.solve(eye6 + S, T), axis1=1, axis2=2)

    chosen: list[int] = []
    info = np.zeros((model.N_PARAMETERS,) * 2)
    parts = lambda k: Jc[k].T @ Jc[k]  # noqa: E731
    for _ in range(count):
        g = gains(info)
        g[chosen] = -np.inf
        k = int(np.argmax(g))
        chosen.append(k)
        info = info + parts(k)
    for _ in range(3):  # exchange passes: swap a pose out for a better candidate
        improved = False
        for slot in range(count):
            base = info - parts(chosen[slot])
            g = gains(base)
            g[chosen] = -np.inf
            k = int(np.argmax(g))
            if cost(base + parts(k)) < cost(info) * (1 - 1e-9):
                chosen[slot], info, improved = k, base + parts(k), True
        if not improved:
            break
    return pool[chosen]


def simulate(machine: CrusherParameters, poses: np.ndarray,
             pose_noise: tuple[float, float] = POSE_NOISE, encoder_resolution: float = 1e-6,
             encoder_noise: float = 0.0, seed: int = 0) -> Campaign:
    """Drive the real ``machine`` to ``poses`` [m, rad] (it reaches them: its own servo), and
    read the instrument (seeded noise) and its encoders there. Poses outside the machine's
    workspace are refused, naming the pose."""
    sp, so = check_noise(pose_noise)
    poses = np.asarray(poses, dtype=float)
    geom = kinematics.geometry_from_params(machine)
    for j, X in enumerate(poses):
        if not kinematics.in_workspace(geom, X):
            raise WorkspaceError(f"campaign pose {j} {np.round(X, 6).tolist()} is outside the "
                                 f"machine's workspace (the candidates keep {MARGIN[0]:g} m of "
                                 f"stroke and {np.degrees(MARGIN[1]):g} deg of cone inside the "
                                 f"drawing's: this machine is further off its drawing than "
                                 f"that)")
    rng = np.random.default_rng(seed)
    sensor = EncoderSensor(encoder_resolution, encoder_noise, seed + 1,
                           offsets=machine.encoder_offsets)
    reading_noise = math.hypot(encoder_resolution / math.sqrt(12.0), encoder_noise)
    lengths = model.predicted_readings(model.theta_of(machine.replace(
        encoder_offsets=(0.0,) * 6)), poses)
    readings = np.array([sensor.read(None, None, l)[2] for l in lengths])
    noise = rng.standard_normal(poses.shape) * np.array([sp] * 3 + [so] * 3)
    return Campaign(poses=poses + noise, readings=readings, pose_noise=(sp, so),
                    reading_noise=reading_noise, true_poses=poses)


def read_csv(path: str | Path, pose_noise: tuple[float, float] = POSE_NOISE,
             reading_noise: float = 1e-6 / math.sqrt(12.0)) -> Campaign:
    """A real campaign from a CSV file with the header :data:`HEADER` (SI units), taken with
    an instrument of ``pose_noise`` and encoders of ``reading_noise`` (σ)."""
    path = Path(path)
    text = io.read_text(path, "campaign file", ConfigurationError)
    try:
        rows = list(csv.reader(text.splitlines()))
    except csv.Error as exc:  # a NUL byte: text, but not a table
        raise ConfigurationError(f"campaign file {path} is not a CSV table: {exc}") from None
    if not rows or tuple(c.strip() for c in rows[0]) != HEADER:
        raise ConfigurationError(f"{path}: the first line must be the header "
                                 f"{','.join(HEADER)}")
    data = []
    for line, row in enumerate(rows[1:], start=2):
        if not row:
            continue
        if len(row) != len(HEADER):
            raise ConfigurationError(f"{path}: line {line} has {len(row)} values, the header "
                                     f"{len(HEADER)}")
        values = []
        for name, cell in zip(HEADER, row):
            try:
                v = float(cell)
            except ValueError:
                raise ConfigurationError(f"{path}: line {line}, {name} = {cell.strip()!r} is "
                                         f"not a number") from None
            if not math.isfinite(v):
                raise ConfigurationError(f"{path}: line {line}, {name} = {cell.strip()!r} is "
                                         f"not finite")
            values.append(v)
        data.append(values)
    if not data:
        raise ConfigurationError(f"{path}: the header has no rows of poses below it")
    data = np.array(data)
    return Campaign(poses=data[:, :6], readings=data[:, 6:], pose_noise=pose_noise,
                    reading_noise=reading_noise)


#: [m] a campaign's readings off the drawing's inverse kinematics by more than this (RMS) do
#: not belong to its poses (CHOSEN: the machines' hinge and encoder errors are a fraction of
#: a millimetre, 0.5 mm σ giving ~1 mm)
MISMATCH = 0.01


def check_plausible(campaign: Campaign, nominal: CrusherParameters) -> None:
    """A :class:`ConfigurationError` naming the cause when a campaign cannot be this
    machine's in SI units: poses in millimetres or degrees, readings in millimetres or
    beyond its stroke (another machine's), leg columns in the wrong order."""
    # the limits CHOSEN far beyond this machine (±40 mm, ±6° of workspace, legs of ~0.35 m)
    # and far below the same numbers in millimetres or degrees
    home = np.asarray(nominal.home_pose)
    p, a, y = campaign.poses[:, :3], campaign.poses[:, 3:], campaign.readings
    if np.abs(p - home[:3]).max() > 0.5:
        raise ConfigurationError(f"the campaign's positions reach {np.abs(p).max():.4g} m, "
                                 f"beyond the machine by far: in millimetres? (they must be "
                                 f"in m)")
    if np.abs(a).max() > 1.0:
        raise ConfigurationError(f"the campaign's angles reach {np.abs(a).max():.4g} rad, "
                                 f"beyond the hinges' cone: in degrees? (they must be in rad)")
    lo, hi = nominal.stroke_min, nominal.stroke_max
    if np.abs(y).max() > 10 * hi:
        raise ConfigurationError(f"the campaign's readings reach {np.abs(y).max():.4g}, this "
                                 f"machine's legs {1e3 * lo:.0f} ... {1e3 * hi:.0f} mm: in "
                                 f"millimetres? (they must be in m)")
    slack = 0.01  # [m] the encoders' offsets and the hinges' errors
    if y.min() < lo - slack or y.max() > hi + slack:
        raise ConfigurationError(f"the campaign's readings span {y.min():.4g} ... "
                                 f"{y.max():.4g} m, this machine's stroke {lo:g} ... {hi:g} m: "
                                 f"a campaign of another machine?")
    predicted = model.predicted_readings(model.theta_of(nominal.replace(
        encoder_offsets=(0.0,) * 6)), campaign.poses)
    off = float(np.sqrt(np.mean((y - predicted) ** 2)))
    if off > MISMATCH:
        flipped = float(np.sqrt(np.mean((y[:, ::-1] - predicted) ** 2)))
        raise ConfigurationError(
            f"the campaign's readings are {1e3 * off:.3g} mm RMS off the poses' legs on the "
            f"drawing (its errors are a fraction of a mm): "
            + ("the leg columns are in reverse order (l6 ... l1)" if flipped < MISMATCH else
               "leg columns in the wrong order, or another machine's campaign"))


def write_csv(path: str | Path, campaign: Campaign) -> Path:
    """Write a campaign in :func:`read_csv`'s format (atomically)."""
    lines = [",".join(HEADER)] + [",".join(repr(float(v)) for v in row) for row in
                                  np.hstack([campaign.poses, campaign.readings])]
    return io.write_text(path, "\n".join(lines) + "\n")
