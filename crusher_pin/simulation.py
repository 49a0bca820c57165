"""Closed-loop simulation: Pinocchio plant, Lagrange-model controller (SPEC §8).

The plant is :class:`~crusher_pin.plant.Plant` (constrained dynamics of the
whole tree with the true parameters; the role ADAMS plays in the paper); the
controller holds a Lagrange model with its own, possibly wrong, parameters
(the MATLAB role). The controller reads X, Ẋ off the plant's state and is
evaluated in every RK4 stage (continuous control) or, with ``control_rate``,
sampled with a zero-order hold.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .controllers import ComputedTorqueController, Controller, RobustController
from .dynamics import disturbance_wrench
from .errors import ConfigurationError, CrusherError, WorkspaceError
from .lagrange import LagrangeModel
from .plant import BAUMGARTE, Plant
from .result import SimulationResult
from .trajectory import PrecessionTrajectory

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

SCENARIOS = ("nominal", "uncertain", "disturbed")
CONTROLLERS = ("ctc", "robust")
PAPER_DISTURBANCE = np.array([10.0, 15.0, 10.0, 15.0, 10.0, 10.0])  # [N, N, N, N·m, N·m, N·m]
_COSINE = np.array([False, True, False, True, False, False])  # 15·cos ωt on y and α


@dataclass
class SimulationConfig:
    """Every setting of a closed-loop run (SI units). Unset fields follow the scenario.

    ``mantle_factor``/``leg_factor`` scale the controller model's mantle mass
    and inertia and its leg masses; ``disturbance_amplitude`` scales the
    paper's disturbance and ``disturbance_frequency`` [rad/s] is its ω
    (default: the trajectory's ω).
    """

    controller: str = "robust"
    scenario: str = "disturbed"
    duration: float = 20.0  # [s]
    dt: float = 1e-3  # [s] RK4 step
    control_rate: float | None = None  # [Hz] zero-order hold; None = continuous
    d: float = 0.40  # [m] trajectory suspension distance
    theta: float = float(np.deg2rad(2.0))  # [rad] eccentric angle
    omega: float = float(2.0 * np.pi)  # [rad/s] gyration rate
    mantle_factor: float | None = None  # [-] controller model mantle mass/inertia factor
    leg_factor: float | None = None  # [-] controller model leg mass factor
    disturbance_amplitude: float | None = None  # [-] × paper disturbance
    disturbance_frequency: float | None = None  # [rad/s]
    gains: dict = field(default_factory=dict)  # controller keyword arguments
    X0: list | None = None  # initial pose (default home, at rest)
    Xd0: list | None = None  # initial rate
    baumgarte: tuple[float, float] = BAUMGARTE
    project: bool = True
    record_every: int = 1  # keep every n-th step

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise ConfigurationError(f"unknown controller {self.controller!r} "
                                     f"(choose from {', '.join(CONTROLLERS)})")
        if self.scenario not in SCENARIOS:
            raise ConfigurationError(f"unknown scenario {self.scenario!r} "
                                     f"(choose from {', '.join(SCENARIOS)})")
        for name in ("duration", "dt"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ConfigurationError(f"{name} = {v!r} s must be finite and > 0")
        if self.dt > self.duration:
            raise ConfigurationError(f"dt = {self.dt} s is longer than duration = {self.duration} s")
        if self.dt > 0.01:
            raise ConfigurationError(f"dt = {self.dt} s is too coarse for RK4 here (<= 0.01 s)")
        if self.control_rate is not None:
            steps = 1.0 / (self.control_rate * self.dt) if self.control_rate > 0 else 0
            if not (self.control_rate > 0 and abs(steps - round(steps)) < 1e-9 and steps >= 1):
                raise ConfigurationError(
                    f"control_rate = {self.control_rate!r} Hz must divide 1/dt = {1 / self.dt:g} Hz")
        defaults = {"nominal": (1.0, 1.0, 0.0), "uncertain": (0.8, 0.0, 0.0),
                    "disturbed": (0.8, 0.0, 1.0)}[self.scenario]
        for name, value in zip(("mantle_factor", "leg_factor", "disturbance_amplitude"), defaults):
            if getattr(self, name) is None:
                setattr(self, name, value)
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ConfigurationError(f"{name} = {v!r} must be finite and >= 0")
        if self.mantle_factor <= 0:
            raise ConfigurationError(f"mantle_factor = {self.mantle_factor!r} must be > 0")
        if self.disturbance_frequency is None:
            self.disturbance_frequency = self.omega
        if not isinstance(self.gains, dict):
            raise ConfigurationError(f"gains must be a table of keyword arguments, got {self.gains!r}")
        if int(self.record_every) != self.record_every or self.record_every < 1:
            raise ConfigurationError(f"record_every = {self.record_every!r} must be an integer >= 1")

    @classmethod
    def from_toml(cls, path: str | Path, **overrides) -> SimulationConfig:
        """Read a ``[simulation]`` table (or top-level keys) from a TOML file."""
        path = Path(path)
        try:
            raw = tomllib.loads(path.read_text())
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise ConfigurationError(f"cannot read config {path}: {exc}") from exc
        table = dict(raw.get("simulation", raw))
        if "gains" in raw:
            table["gains"] = raw["gains"]
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(table) - names)
        if unknown:
            raise ConfigurationError(f"{path}: unknown settings {', '.join(unknown)}")
        table.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**table)

    def disturbance(self, t) -> np.ndarray:
        """d(t) [N, N·m], the paper's generalized force on X: (6,) for a scalar t, (N, 6)
        for an array of times (zero without disturbance)."""
        wt = self.disturbance_frequency * np.asarray(t, dtype=float)[..., None]
        return self.disturbance_amplitude * PAPER_DISTURBANCE * np.where(
            _COSINE, np.cos(wt), np.sin(wt))


def make_controller(config: SimulationConfig, params) -> Controller:
    """The configured controller with its (possibly wrong) Lagrange model."""
    model = LagrangeModel(params.scaled(mantle=config.mantle_factor, legs=config.leg_factor))
    cls = ComputedTorqueController if config.controller == "ctc" else RobustController
    try:
        return cls(model, **config.gains)
    except TypeError as exc:
        raise ConfigurationError(f"bad gains for {config.controller}: {exc}") from None


class _Progress:
    """A one-line progress bar on stderr."""

    def __init__(self, total: int, label: str, enabled: bool) -> None:
        self.total, self.label, self.enabled = total, label, enabled
        self.t0 = time.perf_counter()
        self.next = 0
        self.tty = sys.stderr.isatty()
        self.every = max(1, total // (100 if self.tty else 10))

    def update(self, k: int) -> None:
        if self.enabled and k >= self.next:
            frac = k / self.total
            bar = "#" * int(30 * frac)
            el = time.perf_counter() - self.t0
            eta = el / frac - el if frac > 0 else 0.0
            print(f"\r{self.label} [{bar:<30}] {100 * frac:5.1f}%  eta {eta:5.1f}s",
                  end="" if self.tty else "\n", file=sys.stderr, flush=True)
            self.next = k + self.every

    def close(self) -> None:
        if self.enabled:
            print(f"\r{self.label} done in {time.perf_counter() - self.t0:.1f}s" + " " * 40,
                  file=sys.stderr)


def simulate(controller: str | None = None, scenario: str | None = None,
             duration: float | None = None, dt: float | None = None, *,
             config: str | Path | SimulationConfig | None = None, crusher=None,
             progress: bool = False, **settings) -> SimulationResult:
    """Run the closed loop and return a :class:`SimulationResult`.

    Defaults: the robust controller, the ``disturbed`` scenario, 20 s at
    dt = 1 ms. ``settings`` are further :class:`SimulationConfig` fields;
    ``config`` may be a TOML file or a config, which explicit arguments override.
    """
    from .model import load

    given = {k: v for k, v in (("controller", controller), ("scenario", scenario),
                               ("duration", duration), ("dt", dt)) if v is not None}
    given.update(settings)
    names = {f.name for f in dataclasses.fields(SimulationConfig)}
    unknown = sorted(set(given) - names)
    if unknown:
        raise ConfigurationError(f"unknown simulation setting(s): {', '.join(unknown)}")
    if isinstance(config, SimulationConfig):
        cfg = dataclasses.replace(config, **given)
    elif config is not None:
        cfg = SimulationConfig.from_toml(config, **given)
    else:
        cfg = SimulationConfig(**given)
    c = crusher or load(with_visuals=False)
    traj = PrecessionTrajectory(cfg.d, cfg.theta, cfg.omega, params=c.params)
    ctrl = make_controller(cfg, c.params)
    return _run(c, cfg, traj, ctrl, progress)


def _run(c, cfg: SimulationConfig, traj, ctrl, progress: bool) -> SimulationResult:
    plant = Plant(c, baumgarte=cfg.baumgarte, project=cfg.project)
    n = int(round(cfg.duration / cfg.dt))
    dt = cfg.dt
    # the reference at every RK4 stage time (k·dt/2), closed form, in one batch
    stage_times = 0.5 * dt * np.arange(2 * n + 1)
    Xr, Xdr, Xddr = traj(stage_times)
    D = cfg.disturbance(stage_times)
    X0 = c.params.home_pose if cfg.X0 is None else np.asarray(cfg.X0, dtype=float)
    V0 = np.zeros(6) if cfg.Xd0 is None else np.asarray(cfg.Xd0, dtype=float)
    q, v = c.configuration(X0), c.velocity(X0, V0)
    disturbed = cfg.disturbance_amplitude != 0
    hold = None if cfg.control_rate is None else int(round(1.0 / (cfg.control_rate * dt)))
    held = {"k": -1, "tau": None}
    act, mv = c.actuator_v, c.mantle_v
    m = n // cfg.record_every + 1
    rec = {k: np.zeros((m, 6)) for k in ("X", "Xd", "tau", "legs")}
    t_rec, drift_rec, resid_rec, energy_rec = np.zeros(m), np.zeros(m), np.zeros(m), np.zeros(m)
    calls = [0]

    def forcing(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        i = int(round(2.0 * t / dt))
        first_stage = calls[0] % 4 == 0  # RK4 calls the forcing 4 times, at the step start first
        calls[0] += 1
        X, Xd, R = c.task_state(q, v, with_rotation=True)
        if hold is None:
            tau = ctrl(t, X, Xd, (Xr[i], Xdr[i], Xddr[i]))
        else:
            k = (i // 2) // hold
            if k != held["k"]:
                j = 2 * k * hold
                held["k"], held["tau"] = k, ctrl(j * dt / 2, X, Xd, (Xr[j], Xdr[j], Xddr[j]))
            tau = held["tau"]
        if first_stage and (i // 2) % cfg.record_every == 0:
            rec["tau"][(i // 2) // cfg.record_every] = tau
        out = np.zeros(c.model.nv)
        out[act] = tau
        if disturbed:
            out[mv] = disturbance_wrench(R, X[3:], D[i])
        return out

    def record(j: int, k: int, q, v, drift: float) -> None:
        X, Xd = c.task_state(q, v)
        rec["X"][j], rec["Xd"][j] = X, Xd
        rec["legs"][j] = q[c.leg_q[:, 2]]
        t_rec[j], drift_rec[j], resid_rec[j] = k * dt, drift, c.loop_drift(q)
        T, V = c.energy(q, v)
        energy_rec[j] = T + V

    legs_q, stroke = c.leg_q[:, 2], (c.params.stroke_min, c.params.stroke_max)
    bar = _Progress(n, f"{cfg.controller}/{cfg.scenario}", progress)
    t0 = time.perf_counter()
    record(0, 0, q, v, 0.0)
    for k in range(n):
        q, v, drift = plant.step(k * dt, q, v, dt, forcing)
        if not (np.isfinite(drift) and drift < 1e-3):
            bar.close()
            raise CrusherError(f"simulation diverged at t = {(k + 1) * dt:.3f} s "
                               f"(loop drift {drift:.3g} m); try a smaller dt")
        lengths = q[legs_q]
        if lengths.min() < stroke[0] or lengths.max() > stroke[1]:
            bar.close()
            i = int(np.argmax(np.maximum(stroke[0] - lengths, lengths - stroke[1])))
            raise WorkspaceError(f"the mantle left the workspace at t = {(k + 1) * dt:.3f} s: "
                                 f"leg {i + 1} length {lengths[i]:.6g} m outside stroke "
                                 f"[{stroke[0]:.6g}, {stroke[1]:.6g}] m")
        if (k + 1) % cfg.record_every == 0:
            record((k + 1) // cfg.record_every, k + 1, q, v, drift)
        bar.update(k + 1)
    if n % cfg.record_every == 0:  # the force at the final state (no step follows it)
        forcing(n * dt, q, v)
    wall = time.perf_counter() - t0
    bar.close()
    idx = np.arange(m) * cfg.record_every * 2
    meta = dataclasses.asdict(cfg)
    meta.update(wall_time=wall, plant_evaluations=plant.evaluations)
    return SimulationResult(t=t_rec, X=rec["X"], Xd=rec["Xd"], X_d=Xr[idx], Xd_d=Xdr[idx],
                            tau=rec["tau"], leg_lengths=rec["legs"], loop_residual=resid_rec,
                            loop_drift=drift_rec, energy=energy_rec, meta=meta)
