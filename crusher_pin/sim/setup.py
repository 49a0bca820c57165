"""Everything a run is built from, once, from its configuration (:class:`RunParts`): the
controller's model and law, the reference, the digital controller, the plant's load and its
start, checked before any engine is touched. The one loop (:mod:`crusher_pin.sim.loop`) runs
these parts on any plant (:mod:`crusher_pin.sim.plants`)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..control.chain import (
    DelayLine,
    DigitalController,
    EncoderSensor,
    ExtendedStateObserver,
    ForceActuator,
    IdealSensor,
)
from ..control.laws import (
    ADRCController,
    ComputedTorqueController,
    Controller,
    RobustController,
)
from ..control.laws.custom import build_law, check_law, law_path
from ..control.trajectory import PrecessionTrajectory
from ..errors import ConfigurationError, WorkspaceError
from ..machine import kinematics
from ..machine.lagrange import LagrangeModel
from .config import (
    CONTROLLERS,
    DEFAULT_OBSERVER_BANDWIDTH,
    PAPER_DISTURBANCE,
    SimulationConfig,
)


def controller_model(config: SimulationConfig | str, params, machine=None) -> LagrangeModel:
    """The Lagrange model a run's controller holds: ``params`` with the factors of the
    config's (or the named scenario's) model on the mantle and the legs (``uncertain`` and
    ``disturbed``: 0.8 × the mantle, no legs; with ``model_drive_mass`` the real drive's
    moving mass on each leg's axis: the drive installed on the machine of parameters
    ``machine``, default ``params`` — its preset follows the real machine's rating, not the
    drawing the controller believes). Build your own law on it to run it as the built-ins
    run: ``MyLaw(cp.controller_model("disturbed", params))``."""
    if isinstance(config, str):
        config = resolve_config(scenario=config)
    believed = params.rigid().scaled(mantle=config.mantle_factor, legs=config.leg_factor)
    backend = "numpy" if config.backend == "numpy" else "auto"
    if config.model_drive_mass:  # the real drive's moving mass on the legs' axes
        from ..drives import make_drive
        from ..machine.axial import AxialMassModel

        mass = make_drive(config.drive, config.drive_params,
                          params if machine is None else machine).moving_mass
        return AxialMassModel(believed, mass, backend=backend)
    return LagrangeModel(believed, backend=backend)


def make_controller(config: SimulationConfig, params, machine=None) -> Controller:
    """The configured controller with its (possibly wrong) Lagrange model: a built-in by name,
    or a law by import path, both built as ``cls(model, **config.gains)``; ``machine`` the
    real machine's parameters (:func:`controller_model`)."""
    model = controller_model(config, params, machine)
    if config.controller not in CONTROLLERS:
        return build_law(config.controller, model, config.gains)
    cls = {"ctc": ComputedTorqueController, "robust": RobustController,
           "adrc": ADRCController}[config.controller]
    try:
        return cls(model, **config.gains)
    except TypeError as exc:
        raise ConfigurationError(f"bad gains for {config.controller}: {exc}") from None


def resolve_config(config: str | Path | SimulationConfig | None = None,
                   **settings) -> SimulationConfig:
    """The run's settings: ``config`` (a TOML file, a config or None) with ``settings``, which
    must be :class:`SimulationConfig` fields, overriding it."""
    names = {f.name for f in dataclasses.fields(SimulationConfig)}
    unknown = sorted(set(settings) - names)
    if unknown:
        raise ConfigurationError(f"unknown simulation setting(s): {', '.join(unknown)}")
    if isinstance(config, SimulationConfig):
        return dataclasses.replace(config, **settings)
    if config is not None:
        return SimulationConfig.from_toml(config, **settings)
    return SimulationConfig(**settings)


def reference_and_controller(cfg: SimulationConfig, crusher, model_params=None,
                             instance: Controller | None = None):
    """(trajectory, controller) of a run on ``crusher``: both from the parameters the
    controller believes (``model_params``, default the plant's), the forces saturated at the
    effort limit when the config asks; ``instance`` a law to run as it is. A law from outside
    is checked at the start (six finite forces) and reset."""
    believed = crusher.params if model_params is None else model_params
    X0 = np.asarray(cfg.X0 if cfg.X0 is not None else crusher.params.home_pose, float)
    traj = PrecessionTrajectory(cfg.d, cfg.theta, cfg.omega, params=believed,
                                soft_start=cfg.soft_start, start=X0)
    ctrl = instance if instance is not None else make_controller(cfg, believed, crusher.params)
    if cfg.controller not in CONTROLLERS:
        check_law(ctrl, X0, traj(0.0))
        ctrl.reset()
    if cfg.actuator_limits:
        ctrl.limit_forces(crusher.params.effort_limit)
    return traj, ctrl


def make_digital_controller(cfg: SimulationConfig, crusher, trajectory, controller,
                            model_params=None) -> DigitalController:
    """The sampled controller of a run with a control rate: its sensor, estimator (the
    controller's own geometry for the forward kinematics of readings; an extended state
    observer unless the law gets the exact state), delay line and actuators."""
    believed = crusher.params if model_params is None else model_params
    if cfg.sensing == "encoders":
        sensor = EncoderSensor(cfg.encoder_resolution, cfg.encoder_noise, cfg.noise_seed,
                               offsets=crusher.params.encoder_offsets)  # the machine's
    else:
        sensor = IdealSensor()
    omega_o = getattr(controller, "omega_o", None) or cfg.observer_bandwidth \
        or DEFAULT_OBSERVER_BANDWIDTH
    needs_observer = cfg.sensing == "encoders" or cfg.controller == "adrc"
    observer = (ExtendedStateObserver(cfg.control_rate, omega_o,
                                      harmonics=cfg.observer_harmonics or (), omega=cfg.omega)
                if needs_observer else None)
    limit = crusher.params.effort_limit if cfg.actuator_limits else None
    bed = None
    if cfg.bed_feedforward is not None and cfg.material_scale:
        from ..loads import MaterialLoad  # the controller's own chamber and bed

        bed = MaterialLoad.for_trajectory(believed.chamber, believed.bed, trajectory,
                                          cfg.material_scale * cfg.bed_feedforward,
                                          backend="numpy" if cfg.backend == "numpy" else "auto")
    compliance = deflection_compliance(believed, cfg.encoder_side) \
        if cfg.deflection_compensation else None
    geometry = kinematics.geometry_from_params(believed)
    css_loop = make_css_loop(cfg, believed, trajectory, geometry)
    faults, supervisor = supervision(cfg, crusher, trajectory if css_loop is None
                                     else css_loop.reference, geometry)
    estimator = None
    if cfg.bed_estimator is not None:
        from ..control.chain.bed_estimator import (
            BedFactorRLS,
            EstimatorParameters,
            HarmonicCompensator,
        )

        if observer is None:
            raise ConfigurationError(f"bed_estimator = {cfg.bed_estimator!r} learns from the "
                                     f"observer's disturbance estimate: the {cfg.controller} "
                                     f"law on {cfg.sensing} sensing has none (use encoders)")
        params = EstimatorParameters.given(cfg.bed_estimator_params)
        if cfg.bed_estimator == "rls":
            estimator = BedFactorRLS(cfg.control_rate, params, believed.mantle_radius, limit,
                                     cfg.soft_start)
        else:  # the harmonics, fed forward as the bed is: at the hold the command acts in
            estimator = HarmonicCompensator(cfg.control_rate, cfg.omega, observer,
                                            (cfg.control_delay + 0.5) / cfg.control_rate,
                                            params, limit, cfg.soft_start)
    return DigitalController(controller, trajectory, cfg.control_rate, sensor, observer,
                             geometry, DelayLine(cfg.control_delay),
                             ForceActuator(cfg.actuator_bandwidth, limit),
                             offsets=believed.encoder_offsets,  # what the controller believes
                             bed=bed, compliance=compliance,
                             backend="python" if cfg.backend == "numpy" else "auto",
                             faults=faults, supervisor=supervisor, estimator=estimator,
                             bed_scale=cfg.bed_feedforward or 0.0, css_loop=css_loop)


def make_css_loop(cfg: SimulationConfig, believed, trajectory, geometry):
    """The run's CSS loop (docs/crushing.md) on the controller's chamber, or None: the nominal
    CSS and ∂CSS/∂z from a gyration of the reference after the soft start; a setpoint beyond
    what the chamber and the stroke allow refused, naming it."""
    if cfg.css_setpoint is None:
        return None
    from ..control.chain.css_loop import CSSLoop, check_range
    from ..loads.profile import check_setpoint

    sp = check_setpoint(cfg.css_setpoint, cfg.duration)
    period = 2 * np.pi / abs(cfg.omega)
    poses = np.array([trajectory(cfg.soft_start + period * k / 36)[0] for k in range(36)])
    ch = believed.chamber
    backend = "numpy" if cfg.backend == "numpy" else "auto"
    css0 = float(ch.closed_side(poses, backend).mean())
    up = poses.copy()
    up[:, 2] += 1e-3
    k_z = (float(ch.closed_side(up, backend).mean()) - css0) / 1e-3
    ring = np.broadcast_to(2 * np.pi * np.arange(72) / 72, (len(poses), 72))
    oss = float(ch.discharge_gaps(poses, ring).max(axis=1).mean())
    check_range(sp, css0, k_z, poses, geometry, oss)
    return CSSLoop(trajectory, sp, ch, css0, k_z, cfg.control_rate, cfg.soft_start,
                   backend=backend)


def supervision(cfg: SimulationConfig, crusher, trajectory, geometry):
    """(the run's fault injectors or None, its supervisor or None): the supervisor on the
    reference ``trajectory`` about the gyration's centre (its mean pose over a period), the
    legs' rating the machine's."""
    from ..control.chain.faults import Faults
    from ..control.chain.supervisor import FacingTable, Supervisor, SupervisorParameters

    rating = crusher.params.effort_limit
    faults = Faults(cfg.faults, rating) if cfg.faults else None
    if not cfg.supervisor:
        return faults, None
    period = 2 * np.pi / cfg.omega if cfg.omega else 1.0
    poses = np.array([trajectory(cfg.soft_start + period * k / 72)[0] for k in range(72)])
    centre = poses.mean(axis=0)
    facing = None
    if cfg.omega:  # each pose's open side: the discharge ring's largest gap, its azimuth
        ring = 2 * np.pi * np.arange(144) / 144
        gaps = crusher.params.chamber.discharge_gaps(poses, np.broadcast_to(ring, (72, 144)))
        facing = FacingTable(poses, ring[np.argmax(gaps, axis=1)])
    return faults, Supervisor(trajectory, centre, rating, geometry,
                              SupervisorParameters(**(cfg.supervisor_params or {})), facing,
                              period if cfg.omega else 0.0)


def deflection_compliance(params, encoder_side: str) -> np.ndarray:
    """(6,) [m/N] the axial compliance outside an encoder of ``encoder_side`` on the machine
    ``params`` describes: the leg spring's 1/k when the encoder sits on the drive, plus the
    hinge's 1/k_h (a leg that pushes with τ reads l = l₀ + τ·c beyond its nominal length;
    the transverse hinge deflection is second order). A :class:`ConfigurationError` when
    there is none to compensate."""
    c = np.zeros(6)
    if encoder_side == "drive" and params.leg_stiffness is not None:
        c += 1.0 / np.asarray(params.leg_stiffness)
    if params.hinge_stiffness is not None:
        c += 1.0 / np.asarray(params.hinge_stiffness)
    if not c.any():
        raise ConfigurationError(
            f"deflection_compensation with encoders on the {encoder_side}: the controller "
            f"believes no compliance outside them (give it an elastic model: leg_stiffness "
            f"with encoder_side = 'drive', or hinge_stiffness)")
    return c


def material_load(cfg: SimulationConfig, crusher, trajectory):
    """The material bed of the real machine (the plant's chamber and bed, the run's gyration
    for its open-side settings), or None when the configuration has no bed."""
    if not cfg.material_scale:
        return None
    from ..loads import MaterialLoad

    p = crusher.params
    return MaterialLoad.for_trajectory(p.chamber, p.bed, trajectory, cfg.material_scale,
                                       backend="numpy" if cfg.backend == "numpy" else "auto")


class PlantLoad:
    """The plant's external load, a generalized force on X [N, N·m]: the paper's disturbance
    d(t) of a config, the material bed (× its profile's factor, a bed that moves, and × a feed
    surge's factor while it lasts) and tramp (:class:`~crusher_pin.loads.tramp.TrampLoad`);
    any may be absent. Callable as (t, X, Ẋ)."""

    def __init__(self, cfg: SimulationConfig, material=None, tramp=None, faults=None) -> None:
        from ..loads.profile import check_profile, check_wear

        self.cfg, self.material, self.tramp = cfg, material, tramp
        self.disturbed = cfg.disturbance_amplitude != 0
        self.surge = faults if faults is not None and faults.of("bed") else None
        #: the bed's factor over time (:class:`~crusher_pin.loads.profile.BedProfile`) or None
        self.profile = (None if material is None
                        else check_profile(cfg.bed_profile, cfg.duration))
        #: the concave's wear over time [m] (a profile of depths) or None
        self.wear = None if material is None else check_wear(cfg.bed_wear, cfg.duration)
        if self.wear is not None:
            material.set_wear(self.wear(0.0))

    def advance(self, t: float) -> None:
        """The load's state at the end of an output interval at t [s]: the concave's wear."""
        if self.wear is not None:
            self.material.set_wear(self.wear(t))

    def _bed(self, t: float, X: np.ndarray, Xd: np.ndarray):
        bed = self.material(t, X, Xd)
        if self.profile is not None:
            bed = self.profile(t) * bed
        return bed if self.surge is None else self.surge.bed_factor(t) * bed

    def __call__(self, t: float, X: np.ndarray, Xd: np.ndarray) -> np.ndarray:
        """d(t) + the bed's load + the tramp's at (t, X, Ẋ)."""
        if self.material is None:
            return self.cfg.disturbance(t)
        out = self._bed(t, X, Xd)
        if self.disturbed:
            out = self.cfg.disturbance(t) + out
        return out if self.tramp is None else out + self.tramp(t, X, Xd)

    def parts(self, t: float, X: np.ndarray, Xd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(the whole load, the bed's part of it) at (t, X, Ẋ), the bed evaluated once."""
        if self.material is None:
            return self.cfg.disturbance(t), np.zeros(6)
        bed = self._bed(t, X, Xd)
        out = bed + (self.cfg.disturbance(t) if self.disturbed else 0.0)
        return (out if self.tramp is None else out + self.tramp(t, X, Xd)), bed

    @property
    def compiled_parameters(self):
        """(disturbance (7,): amplitudes and frequency, or None; packed bed or None; the bed's
        feed ramp [s]; the bed profile's (times, factors) or None) for the compiled engine, or
        None when the load has no compiled twin (tramp and a feed surge have none)."""
        dist = (np.append(self.cfg.disturbance_amplitude * PAPER_DISTURBANCE,
                          self.cfg.disturbance_frequency) if self.disturbed else None)
        if self.material is None:
            return dist, None, 0.0, None
        packed = getattr(self.material, "packed", None)
        if packed is None or self.tramp is not None or self.surge is not None:
            return None
        prof = self.profile
        if prof is not None and len(prof.times) > 4096:  # engine.c ENGINE_MAX_PROFILE
            return None
        return dist, packed, self.material.ramp, (
            None if prof is None else (prof.times, prof.factors))


def plant_load(cfg: SimulationConfig, material=None, tramp=None,
               faults=None) -> PlantLoad | None:
    """The plant's external load: the paper's disturbance, the material bed and tramp (any
    may be absent), a generalized force on X; None without any."""
    if cfg.disturbance_amplitude == 0 and material is None:
        return None
    return PlantLoad(cfg, material, tramp, faults)


def tramp_load(cfg: SimulationConfig, crusher, trajectory):
    """The run's tramp in the plant's chamber (None without): each block checked against the
    reference's open side at the discharge (its largest gap around the ring, the mean over a
    gyration after the soft start)."""
    if not cfg.tramp:
        return None
    from ..loads.tramp import TrampLoad, TrampParameters

    p = crusher.params
    period = 2 * np.pi / cfg.omega
    poses = np.array([trajectory(cfg.soft_start + period * k / 36)[0] for k in range(36)])
    phi = np.broadcast_to(2 * np.pi * np.arange(72) / 72, (len(poses), 72))
    oss = float(p.chamber.discharge_gaps(poses, phi).max(axis=1).mean())
    return TrampLoad(p.chamber, cfg.tramp, p.bed.fill_height, p.mantle_mass,
                     TrampParameters.given(cfg.tramp_params), oss)


def closed_side_record(chamber, X: np.ndarray, X_d: np.ndarray,
                       backend: str = "auto", wear=None) -> np.ndarray:
    """(N, 2) the closed-side setting [m] at the poses X and at the reference's X_d (N, 6), in
    the plant's chamber (:meth:`~crusher_pin.machine.chamber.Chamber.closed_side`); with
    ``wear`` (the depths [m] at each row, (N,)) the run's in the chamber worn by them, the
    reference's in the chamber as drawn."""
    if wear is None:
        run = chamber.closed_side(X, backend)
    else:
        run = np.array([chamber.worn(float(w)).closed_side(x[None, :], backend)[0]
                        for x, w in zip(np.asarray(X, float), wear)])
    return np.stack([run, chamber.closed_side(X_d, backend)], axis=1)


def check_initial_state(c, X0: np.ndarray, V0: np.ndarray) -> None:
    """Refuse a start outside the workspace or with legs faster than the actuators."""
    try:
        c.check_workspace(X0)
    except WorkspaceError as exc:
        raise WorkspaceError(f"X0 = {X0.tolist()} is outside the workspace: {exc}") from None
    speeds = np.abs(c.jacobian(X0) @ V0)
    k = int(np.argmax(speeds))
    limit = c.params.velocity_limit
    if speeds[k] > limit:
        raise ConfigurationError(f"Xd0 = {V0.tolist()} moves leg {k + 1} at {speeds[k]:.3g} m/s, "
                                 f"beyond the actuators' {limit:g} m/s")




@dataclass
class RunParts:
    """A run's pieces, built once from its config by :meth:`from_config`: ``cfg``, the plant's
    ``crusher``, the ``trajectory`` (the reference), the ``law`` (the controller), its
    ``digital`` controller (None: continuous), the plant's ``load`` (None: none) and its
    ``bed``, the start ``X0``, ``V0`` [m, rad, m/s, rad/s]."""

    cfg: SimulationConfig
    crusher: object
    trajectory: PrecessionTrajectory
    law: Controller
    digital: DigitalController | None
    load: PlantLoad | None
    bed: object
    X0: np.ndarray
    V0: np.ndarray
    tramp: object = None  # the blocks (crusher_pin.loads.tramp.TrampLoad) or None

    @classmethod
    def from_config(cls, cfg: SimulationConfig, crusher, model_params=None,
                    instance: Controller | None = None) -> RunParts:
        """The parts of ``cfg`` on ``crusher``: the controller believes ``model_params``
        (default: the plant's); ``instance`` a law to run as it is."""
        traj, law = reference_and_controller(cfg, crusher, model_params, instance)
        digital = (None if cfg.control_rate is None
                   else make_digital_controller(cfg, crusher, traj, law, model_params))
        bed = material_load(cfg, crusher, traj)
        tramp = tramp_load(cfg, crusher, traj)
        X0 = crusher.params.home_pose if cfg.X0 is None else np.asarray(cfg.X0, dtype=float)
        V0 = np.zeros(6) if cfg.Xd0 is None else np.asarray(cfg.Xd0, dtype=float)
        check_initial_state(crusher, X0, V0)
        faults = None if digital is None else digital.faults
        return cls(cfg, crusher, traj, law, digital, plant_load(cfg, bed, tramp, faults), bed,
                   X0, V0, tramp)

    def after_interval(self, t: float, dt: float, plant) -> None:
        """After the output interval ending at t [s]: the tramp carried down the chamber, a
        failed pressure sensor failed in the drive (docs/faults.md)."""
        if self.tramp is not None:
            X, Xd, _ = plant.sense(False)
            self.tramp.advance(t, X, Xd, dt)
        if self.load is not None and getattr(self.load, "wear", None) is not None:
            self.load.advance(t)  # the concave worn a little more
        faults = None if self.digital is None else self.digital.faults
        drive = getattr(plant, "drive", None)
        if faults is not None and drive is not None and faults.of("pressure"):
            drive.sensor_failed = faults.pressure_failed(t)

    def record(self) -> dict:
        """What the run's metadata adds of its tramp, faults and supervisor: ``events``
        (:func:`crusher_pin.sim.events.events`), ``tramp`` (each block's record)."""
        from .events import events

        sup = None if self.digital is None else self.digital.supervisor
        if sup is not None and self.digital.compiled is not None:
            self.digital.compiled.sync()  # the compiled supervisor's record, read back
        out = {"events": events(self.cfg.faults or [], self.tramp,
                                [] if sup is None else sup.detections)}
        if self.tramp is not None:
            out["tramp_blocks"] = self.tramp.describe()
        if sup is not None:
            out["supervisor_envelope"] = dict(sup.envelope)
        return out

    @property
    def label(self) -> str:
        """What a progress bar calls the run."""
        return f"{self.cfg.controller}/{self.cfg.scenario}"

    def meta(self) -> dict:
        """The run's settings and what it ran, for the result's metadata."""
        cfg, c, law = self.cfg, self.crusher, self.law
        meta = dataclasses.asdict(cfg)
        meta.update(effort_limit=c.params.effort_limit, velocity_limit=c.params.velocity_limit,
                    stroke=[c.params.stroke_min, c.params.stroke_max],
                    law_name=getattr(law, "name", type(law).__name__),
                    law_class=law_path(type(law)))
        return meta
