"""Closed-loop simulation: Pinocchio plant, Lagrange-model controller (docs/robust_control.md, Plant).

The plant is :class:`~crusher_pin.sim.plant.Plant` (constrained dynamics of the
whole tree with the true parameters; the role ADAMS plays in the paper); the
controller holds a Lagrange model with its own, possibly wrong, parameters
(the MATLAB role). :class:`~crusher_pin.sim.closed_loop.ClosedLoop` joins them
into the ODE that an integrator of :mod:`crusher_pin.sim.integrators` advances and
the run reads at every output instant ``dt``. The controller acts continuously
(evaluated at every stage, its feedback treated implicitly by the default
scheme) or, with ``control_rate``, as a digital controller
(:mod:`crusher_pin.control.chain`) whose forces the plant holds between samples
(:mod:`crusher_pin.sim.held`: explicit steps of one evaluation each).
"""

from __future__ import annotations

import dataclasses
import sys
import time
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
from ..errors import (
    ConfigurationError,
    ControllerError,
    ConvergenceError,
    CrusherError,
    WorkspaceError,
)
from ..machine import kinematics
from ..machine.lagrange import LagrangeModel
from .closed_loop import ClosedLoop
from .config import (
    CONTROLLERS,
    DEFAULT_OBSERVER_BANDWIDTH,
    DEFAULT_TOLERANCE,
    PAPER_DISTURBANCE,
    SCENARIOS,
    SimulationConfig,
)
from .held import CompiledHeldForces, HeldForces
from .integrators import DEFAULT_INTEGRATOR, DenseOutput, make_integrator
from .result import SimulationResult

__all__ = ["CONTROLLERS", "DEFAULT_TOLERANCE", "SCENARIOS", "SimulationConfig", "make_controller",
           "make_digital_controller", "plant_load", "reference_and_controller", "resolve_config",
           "simulate"]
HELD_STEP = 1e-3  # [s] the longest plant step under held forces (validation/step_convergence.py)
RK4_STABILITY = 2.785  # RK4's stability limit on the negative real axis, h·|λ|

def controller_model(config: SimulationConfig | str, params) -> LagrangeModel:
    """The Lagrange model a run's controller holds: ``params`` with the factors of the
    config's (or the named scenario's) model on the mantle and the legs (``uncertain`` and
    ``disturbed``: 0.8 × the mantle, no legs). Build your own law on it to run it as the
    built-ins run: ``MyLaw(cp.controller_model("disturbed", params))``."""
    if isinstance(config, str):
        config = resolve_config(scenario=config)
    return LagrangeModel(params.scaled(mantle=config.mantle_factor, legs=config.leg_factor),
                         backend="numpy" if config.backend == "numpy" else "auto")


def make_controller(config: SimulationConfig, params) -> Controller:
    """The configured controller with its (possibly wrong) Lagrange model: a built-in by name,
    or a law by import path, both built as ``cls(model, **config.gains)``."""
    model = controller_model(config, params)
    if config.controller not in CONTROLLERS:
        return build_law(config.controller, model, config.gains)
    cls = {"ctc": ComputedTorqueController, "robust": RobustController,
           "adrc": ADRCController}[config.controller]
    try:
        return cls(model, **config.gains)
    except TypeError as exc:
        raise ConfigurationError(f"bad gains for {config.controller}: {exc}") from None


class _Progress:
    """A progress bar on stderr: one redrawn line on a terminal, ten whole lines elsewhere."""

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
            text = f"{self.label} [{bar:<30}] {100 * frac:5.1f}%  eta {eta:5.1f}s"
            # a terminal redraws one line; a file or pipe gets whole lines
            print("\r" + text if self.tty else text, end="" if self.tty else "\n",
                  file=sys.stderr, flush=True)
            self.next = k + self.every

    def close(self) -> None:
        if self.enabled:
            text = f"{self.label} done in {time.perf_counter() - self.t0:.1f}s"
            print("\r" + text + " " * 40 if self.tty else text, file=sys.stderr)


def simulate(controller: str | Controller | type | None = None, scenario: str | None = None,
             duration: float | None = None, dt: float | None = None, *,
             config: str | Path | SimulationConfig | None = None, crusher=None,
             model_params=None, progress: bool = False, **settings) -> SimulationResult:
    """Run the closed loop and return a :class:`SimulationResult`.

    Defaults: the robust controller, the ``disturbed`` scenario, 20 s recorded
    every dt = 5 ms, integrated by ``imex3`` with error control. ``controller`` is a built-in
    law's name ("ctc", "robust", "adrc"), a law's import path ("package.module:Class"), a
    :class:`~crusher_pin.Controller` subclass (both built as the built-ins are, on
    :func:`controller_model` with ``gains``) or an instance, run as it is (its own model; the
    scenario's model factors do not apply to it). ``settings``
    are further :class:`SimulationConfig` fields;
    ``config`` may be a TOML file or a config, which explicit arguments override.
    ``crusher`` is the plant (default: the repository's URDF); ``model_params`` the
    parameters the controller believes before its factors (default: the plant's) — a
    plant built from perturbed parameters keeps a controller that does not know them.
    """
    from ..machine.model import load

    instance = None
    if isinstance(controller, type) and issubclass(controller, Controller):
        controller = law_path(controller)
    elif controller is not None and not isinstance(controller, str):
        # the config's label of a law run as it is (a class defined in a function has no
        # import path: its label drops the "<locals>." of its qualified name)
        instance, controller = controller, law_path(type(controller)).replace("<locals>.", "")
    given = {k: v for k, v in (("controller", controller), ("scenario", scenario),
                               ("duration", duration), ("dt", dt)) if v is not None}
    cfg = resolve_config(config, **given, **settings)
    c = crusher or load(with_visuals=False)
    traj, ctrl = reference_and_controller(cfg, c, model_params, instance)
    digital = (None if cfg.control_rate is None
               else make_digital_controller(cfg, c, traj, ctrl, model_params))
    try:
        return _run(c, cfg, traj, ctrl, progress, digital)
    except ConvergenceError as exc:  # name the settings that set the run's time scales
        tol = cfg.step_tolerance
        raise ConvergenceError(
            f"{exc}; the run's time scales come from omega = {cfg.omega:g} rad/s (the "
            f"gyration; trajectory {cfg.trajectory!r}), dt = {cfg.dt:g} s"
            + (f", tolerance = {tol:g} m" if tol is not None else "")
            + (f", control_rate = {cfg.control_rate:g} Hz" if cfg.control_rate else "")
            + ": a motion this fast or a tolerance this tight cannot be followed") from None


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
    ctrl = instance if instance is not None else make_controller(cfg, believed)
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
    return DigitalController(controller, trajectory, cfg.control_rate, sensor, observer,
                             kinematics.geometry_from_params(believed),
                             DelayLine(cfg.control_delay),
                             ForceActuator(cfg.actuator_bandwidth, limit),
                             offsets=believed.encoder_offsets,  # what the controller believes
                             bed=bed, backend="python" if cfg.backend == "numpy" else "auto")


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
    d(t) of a config and the material bed (either may be absent). Callable as (t, X, Ẋ)."""

    def __init__(self, cfg: SimulationConfig, material=None) -> None:
        self.cfg, self.material = cfg, material
        self.disturbed = cfg.disturbance_amplitude != 0

    def __call__(self, t: float, X: np.ndarray, Xd: np.ndarray) -> np.ndarray:
        """d(t) + the bed's load at (t, X, Ẋ)."""
        if self.material is None:
            return self.cfg.disturbance(t)
        if not self.disturbed:
            return self.material(t, X, Xd)
        return self.cfg.disturbance(t) + self.material(t, X, Xd)

    @property
    def compiled_parameters(self):
        """(disturbance (7,): amplitudes and frequency, or None; packed bed or None; the bed's
        feed ramp [s]) for the compiled engine, or None when the bed has no compiled twin."""
        dist = (np.append(self.cfg.disturbance_amplitude * PAPER_DISTURBANCE,
                          self.cfg.disturbance_frequency) if self.disturbed else None)
        if self.material is None:
            return dist, None, 0.0
        packed = getattr(self.material, "packed", None)
        if packed is None:
            return None
        return dist, packed, self.material.ramp


def plant_load(cfg: SimulationConfig, material=None) -> PlantLoad | None:
    """The plant's external load: the paper's disturbance and the material bed (either may be
    absent), a generalized force on X; None without either."""
    if cfg.disturbance_amplitude == 0 and material is None:
        return None
    return PlantLoad(cfg, material)


def closed_side_record(chamber, X: np.ndarray, X_d: np.ndarray,
                       backend: str = "auto") -> np.ndarray:
    """(N, 2) the closed-side setting [m] at the poses X and at the reference's X_d (N, 6), in
    the plant's chamber (:meth:`~crusher_pin.machine.chamber.Chamber.closed_side`)."""
    return np.stack([chamber.closed_side(X, backend), chamber.closed_side(X_d, backend)],
                    axis=1)


def _check_step(c, cfg: SimulationConfig, system: ClosedLoop) -> None:
    """Refuse an explicit scheme at a step beyond its stability limit for the feedback."""
    if cfg.integrator != "rk4" or cfg.control_rate is not None:
        return
    lam = system.stiffness(c)
    if cfg.dt * lam > RK4_STABILITY:
        raise ConfigurationError(
            f"integrator 'rk4' is unstable at dt = {cfg.dt:g} s with this controller: its "
            f"stiffest closed-loop mode (|λ| = {lam:.3g} 1/s) needs dt <= "
            f"{RK4_STABILITY / lam:.3g} s (use the default integrator {DEFAULT_INTEGRATOR!r})")


def _check_initial_state(c, X0: np.ndarray, V0: np.ndarray) -> None:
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


#: output steps the compiled engine takes in one call (their checks and records on arrays;
#: 0: one call an output step, the loop's own checks and records)
OUTPUT_CHUNK = 250


def _run(c, cfg: SimulationConfig, traj, ctrl, progress: bool,
         digital: DigitalController | None = None) -> SimulationResult:
    bed = material_load(cfg, c, traj)
    load = plant_load(cfg, bed)
    system = ClosedLoop(c, ctrl, traj, load, baumgarte=cfg.baumgarte,
                        project=cfg.project, backend=cfg.backend)
    _check_step(c, cfg, system)
    integ = make_integrator(cfg.integrator, cfg.dt, cfg.step_tolerance)
    n, dt = cfg.steps, cfg.dt
    X0 = c.params.home_pose if cfg.X0 is None else np.asarray(cfg.X0, dtype=float)
    V0 = np.zeros(6) if cfg.Xd0 is None else np.asarray(cfg.Xd0, dtype=float)
    _check_initial_state(c, X0, V0)
    y = system.state(c, X0, V0)
    sampled = digital is not None
    sub = 1 if not sampled else cfg.samples_per_step  # samples per output step
    every = 1 if not sampled else cfg.steps_per_sample  # output sub-intervals per sample
    m = n // cfg.record_every + 1
    names = ("X", "Xd", "tau", "legs", "rates", "load", "bed") + (
        ("tau_cmd", "X_hat", "l_measured") if sampled else ())
    rec = {k: np.zeros((m, 6)) for k in names}
    t_rec, drift_rec, resid_rec, energy_rec = np.zeros(m), np.zeros(m), np.zeros(m), np.zeros(m)
    nq, legs_q, legs_v = system.nq, c.leg_q[:, 2], c.actuator_v
    stroke = (c.params.stroke_min, c.params.stroke_max)

    def record(j: int, t: float, y: np.ndarray, drift: float, tau=None, kin=None) -> None:
        q = y[:nq]
        if kin is None:
            tau_y, v, _, rec["X"][j], rec["Xd"][j], _ = system.evaluate(t, y)
            tau = tau_y if tau is None else tau
            resid_rec[j] = c.loop_drift(q)
        else:  # the compiled engine's kinematics of y: X, Ẋ, v, loop residual, loads
            rec["X"][j], rec["Xd"][j], v, resid_rec[j] = kin[:6], kin[6:12], kin[12:36], kin[36]
            rec["load"][j], rec["bed"][j] = kin[37:43], kin[43:49]
        rec["legs"][j], rec["tau"][j], rec["rates"][j] = q[legs_q], tau, v[legs_v]
        if kin is None and bed is not None:  # the bed once: the load is the disturbance and it
            rec["bed"][j] = bed(t, rec["X"][j], rec["Xd"][j])
            rec["load"][j] = rec["bed"][j] + (cfg.disturbance(t) if load.disturbed else 0.0)
        elif kin is None and load is not None:
            rec["load"][j] = load(t, rec["X"][j], rec["Xd"][j])
        if sampled:
            rec["tau_cmd"][j], rec["X_hat"][j] = digital.command, digital.estimate
            rec["l_measured"][j] = digital.reading
        t_rec[j], drift_rec[j] = t, drift
        T, V = c.energy(q, v)
        energy_rec[j] = T + V

    encoders = cfg.sensing == "encoders"

    def read(t: float, y: np.ndarray) -> None:  # a sample instant: the digital controller reads
        if encoders:  # the legs only: the pose is not measured
            digital.sample(t, None, None, y[legs_q])
            return
        X, Xd = system.task_state(y)
        digital.sample(t, X, Xd, lambda: y[legs_q])

    bar = _Progress(n, f"{cfg.controller}/{cfg.scenario}", progress)
    t0 = time.perf_counter()
    held = None
    if sampled:
        digital.reset(X0, V0, hold=cfg.soft_start > 0)
        read(0.0, y)
        system.hold(digital.force)
        if integ.adaptive:
            piece = min(1.0 / cfg.control_rate, dt)
            held = (CompiledHeldForces.make(system, digital.actuator, piece, HELD_STEP,
                                            cfg.step_tolerance)
                    or HeldForces(system, piece, HELD_STEP, cfg.step_tolerance))
            held.reset(0.0, y)
    compiled_held = isinstance(held, CompiledHeldForces)
    compiled_chain = compiled_held and held.attach(digital, every, legs_q)
    record(0, 0.0, y, 0.0)
    dense = (DenseOutput(integ, system, 0.0, y, companion=system.forces)
             if integ.adaptive and not sampled else None)

    def batch(k: int, Y, TAU, KIN, DRIFT, failure) -> None:
        """Output steps k, k + 1, ... (the rows) as the loop below takes them one at a time:
        the same checks in the same order and the same records, the work on whole arrays."""
        drift_ok = np.isfinite(DRIFT) & (DRIFT < 1e-3) & np.isfinite(Y).all(axis=1)
        L = Y[:, legs_q]
        inside = (L.min(axis=1) >= stroke[0]) & (L.max(axis=1) <= stroke[1])
        rows = len(Y) - (failure is not None)  # the failing row raised before its checks
        bad = np.flatnonzero(~(drift_ok & inside)[:rows])
        end = int(bad[0]) if bad.size else rows
        ks = k + np.arange(end)
        keep = np.flatnonzero((ks + 1) % cfg.record_every == 0)
        if keep.size:
            js = (ks[keep] + 1) // cfg.record_every
            K = KIN[keep]
            rec["X"][js], rec["Xd"][js], resid_rec[js] = K[:, :6], K[:, 6:12], K[:, 36]
            rec["load"][js], rec["bed"][js] = K[:, 37:43], K[:, 43:49]
            rec["legs"][js], rec["tau"][js] = Y[keep][:, legs_q], TAU[keep]
            rec["rates"][js] = K[:, 12:36][:, legs_v]
            t_rec[js], drift_rec[js] = (ks[keep] + 1) * dt, DRIFT[keep]
            for j, q, v in zip(js, Y[keep][:, :nq], K[:, 12:36]):
                T, V = c.energy(q, v)
                energy_rec[j] = T + V
        bar.update(k + end)
        if bad.size:
            tk, drift, lengths = (k + end + 1) * dt, DRIFT[end], L[end]
            bar.close()
            if not drift_ok[end]:
                raise CrusherError(f"the simulation diverged at t = {tk:.4g} s (loop drift "
                                   f"{drift:.3g} m in one step)")
            i = int(np.argmax(np.maximum(stroke[0] - lengths, lengths - stroke[1])))
            raise WorkspaceError(f"the mantle left the workspace at t = {tk:.3f} s: "
                                 f"leg {i + 1} length {lengths[i]:.6g} m outside stroke "
                                 f"[{stroke[0]:.6g}, {stroke[1]:.6g}] m")
        if failure is not None:
            t = (k + rows) * dt
            bar.close()
            raise CrusherError(f"the simulation failed between t = {t:.4g} s and "
                               f"{t + dt:.4g} s: {failure}") from None

    k0 = 0
    if OUTPUT_CHUNK > 0 and dense is not None and dense.fused is not None:  # chunks, one call each
        fused = dense.fused
        chunk = min(OUTPUT_CHUNK, bar.every) if bar.enabled else OUTPUT_CHUNK  # the bar moves
        while k0 < n:
            k1 = min(n, k0 + chunk)
            Y, TAU, KIN, DRIFT, _ = fused.states_at(np.arange(k0, k1) * dt + dt)
            batch(k0, Y, TAU, KIN, DRIFT, fused.failure)
            k0 = k1
        dense.t = (n - 1) * dt + dt if n else dense.t
    for k in range(k0, n):
        system.step_drift = 0.0
        t = k * dt
        try:
            if dense is not None:
                y = dense.state_at(t + dt)
                if cfg.project and dense.fused is None:  # interpolated: legs re-closed
                    y[:nq] = system.plant.close_loops(y[:nq])[0]
            elif not sampled:
                y = integ.advance(system, t, y, t + dt)
            elif compiled_chain:  # pieces and samples of this interval in one call
                y = held.advance_sampled(t, dt / sub, sub)
            else:
                h = dt / sub
                for j in range(sub):
                    tj = t + j * h
                    if held is not None:
                        y = held.advance(tj + h)
                    else:
                        y = integ.advance(system, tj, y, tj + h)
                    if (k * sub + j + 1) % every == 0:
                        read(t + (j + 1) * h, y)
                        if not compiled_held:  # the stage cache ends with the interval
                            system.hold(digital.force)
        except (np.linalg.LinAlgError, FloatingPointError, CrusherError) as exc:
            bar.close()
            if isinstance(exc, (WorkspaceError, ControllerError)):  # they name their time
                raise
            raise CrusherError(f"the simulation failed between t = {t:.4g} s and "
                               f"{t + dt:.4g} s: {exc}") from None
        drift = system.step_drift
        tk = (k + 1) * dt
        if not (np.isfinite(drift) and drift < 1e-3 and np.all(np.isfinite(y))):
            bar.close()
            raise CrusherError(f"the simulation diverged at t = {tk:.4g} s (loop drift "
                               f"{drift:.3g} m in one step)")
        lengths = y[legs_q]
        if lengths.min() < stroke[0] or lengths.max() > stroke[1]:
            bar.close()
            i = int(np.argmax(np.maximum(stroke[0] - lengths, lengths - stroke[1])))
            raise WorkspaceError(f"the mantle left the workspace at t = {tk:.3f} s: "
                                 f"leg {i + 1} length {lengths[i]:.6g} m outside stroke "
                                 f"[{stroke[0]:.6g}, {stroke[1]:.6g}] m")
        if (k + 1) % cfg.record_every == 0:
            record((k + 1) // cfg.record_every, tk, y, drift,
                   None if dense is None else dense.companion_at(tk),
                   None if dense is None or dense.fused is None else dense.fused.kinematics)
        bar.update(k + 1)
    wall = time.perf_counter() - t0
    bar.close()
    Xr, Xdr, _ = traj(t_rec)
    meta = dataclasses.asdict(cfg)
    meta.update(effort_limit=c.params.effort_limit, velocity_limit=c.params.velocity_limit,
                law_name=getattr(ctrl, "name", type(ctrl).__name__),
                law_class=law_path(type(ctrl)),
                # a law from outside called back by the compiled engine, and how
                law_called=system.law_called)
    meta.update(wall_time=wall, plant_evaluations=system.plant.evaluations,
                newton_iterations=system.newton_iterations, implicit_solves=system.implicit_solves,
                held_steps=None if held is None else held.steps,
                held_h_min=None if held is None else held.h_min,
                held_h_max=None if held is None else held.h_max,
                control_samples=digital.samples if sampled else None,
                # the digital chain's code: its compiled step, the compiled engine's own
                # (exact-state laws without an observer), or the Python reference
                chain=(None if not sampled else "compiled" if digital.compiled is not None
                       else "engine" if compiled_chain else "python"),
                # who ran the samples: the compiled engine inside its interval calls, or the
                # Python loop (calling the compiled step, or the Python chain)
                sampled_by=(None if not sampled else "engine" if compiled_chain else "python"),
                kinematics_iterations_max=(digital.compiled.max_iterations if sampled and
                                           digital.compiled is not None else None),
                observer_bandwidth_used=(digital.observer.omega_o if sampled and
                                         digital.observer is not None else None),
                **integ.stats.as_dict())
    chain = {k: rec[k] for k in ("tau_cmd", "X_hat", "l_measured")} if sampled else {}
    if bed is not None:  # the closed-side setting of the run and of the reference motion
        chain["css"] = closed_side_record(c.params.chamber, rec["X"], Xr,
                                          "numpy" if cfg.backend == "numpy" else "auto")
    if sampled and cfg.sensing != "encoders":
        chain["l_measured"] = None
    return SimulationResult(t=t_rec, X=rec["X"], Xd=rec["Xd"], X_d=Xr, Xd_d=Xdr,
                            tau=rec["tau"], leg_lengths=rec["legs"], loop_residual=resid_rec,
                            loop_drift=drift_rec, energy=energy_rec, leg_rates=rec["rates"],
                            external_load=rec["load"], material_load=rec["bed"], meta=meta,
                            **chain)
