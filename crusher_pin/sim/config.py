"""The settings of a closed-loop run: :class:`SimulationConfig`, checked field by field.

Every field is type-checked when the config is made (from keyword arguments or a
TOML file): numbers are real numbers — NumPy scalars included, booleans not —
switches are booleans, poses are six finite numbers. A wrong value raises
:class:`~crusher_pin.errors.ConfigurationError` naming the setting, the value
and what it must be.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import io
from ..control.chain.observer import check_harmonics
from ..control.trajectory import SOFT_START, TRAJECTORIES
from ..errors import ConfigurationError
from ..loads.disturbance import PAPER_DISTURBANCE
from .closed_loop import BACKENDS
from .integrators import DEFAULT_INTEGRATOR, INTEGRATORS
from .tree import BAUMGARTE

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

SCENARIOS = ("nominal", "uncertain", "disturbed", "crushing")
#: the engines a run may take its plant from (crusher_pin.sim.plants)
ENGINES = ("pinocchio", "lagrange", "mujoco", "drake", "fmu")
ENCODER_SIDES = ("leg", "drive")
CONTROLLERS = ("ctc", "robust", "adrc")
SENSING = ("ideal", "encoders")
MAX_CONTROL_RATE = 1e5  # [Hz] the fastest sampled controller a run may ask for
DEFAULT_OBSERVER_BANDWIDTH = 1000.0  # [rad/s] the ESO that gives CTC and the robust law rates
MAX_STEP = 0.01  # [s]
DEFAULT_TOLERANCE = 1e-7  # [m, quaternion] local error of the mantle's pose per step (imex)
TOLERANCE_RANGE = (1e-12, 1e-4)  # [m] what error control can honour: below, round-off; above,
# every step is the longest allowed and the estimate steers nothing
#: × the parameter file's (calibrated) bed in the ``crushing`` scenario at the paper's 1 Hz:
#: CHOSEN, the weak bed of 40 / 80 kPa under which the paper's robust law still tracks
#: (docs/crushing.md); at the production operating point the scenario runs the calibrated bed, 1
PAPER_MATERIAL_SCALE = 1.0 / 71.0
#: the largest material_scale and bed_feedforward a run takes: × the calibrated bed (CHOSEN, a
#: plausibility bound: the calibrated bed is the production point's full chamber; a feed surge
#: is ~3× it, and 10× is beyond any feed, so a larger factor is a typo, e.g. 1e9, that would
#: otherwise run until a leg leaves its stroke)
MAX_BED_SCALE = 10.0
#: [m] the encoders' quantum and the largest σ of their noise (CHOSEN, plausibility bounds: a
#: picometre is finer than an interferometer, 10 mm is a tenth of the stroke; a subnormal
#: quantum overflowed the readings)
ENCODER_RANGE = (1e-12, 1e-2)
#: the largest mantle_factor and leg_factor (× the plant's masses the controller's model
#: believes; CHOSEN, a plausibility bound: the paper's uncertain model is 0.8×, and a model
#: ten times the machine is no longer a model of it, so a larger factor is a typo)
MAX_MODEL_FACTOR = 10.0
#: the largest disturbance_amplitude (× the paper's 10-15 N disturbance; CHOSEN: 1000× is
#: 15 kN, beyond the legs' 10 kN rating, so a larger factor is no machine's load)
MAX_DISTURBANCE = 1000.0
_COSINE = np.array([False, True, False, True, False, False])  # 15·cos ωt on y and α
RECORD_BYTES = 62 * 8  # per recorded sample: t, X, Ẋ, X_d, Ẋ_d, τ, legs, leg rates, loads, drift,
# residual, energy


def _number(name: str, value: object, unit: str = "", *, positive: bool = False,
            nonnegative: bool = False, optional: bool = False) -> float | None:
    """A finite real number (NumPy scalars included, booleans not) as a float."""
    if value is None and optional:
        return None
    suffix = f" {unit}" if unit else ""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ConfigurationError(f"{name} = {value!r} must be a number"
                                 + (f" [{unit}]" if unit else ""))
    v = float(value)
    if not math.isfinite(v):
        raise ConfigurationError(f"{name} = {value!r}{suffix} must be finite")
    if positive and v <= 0:
        raise ConfigurationError(f"{name} = {value!r}{suffix} must be finite and > 0")
    if nonnegative and v < 0:
        raise ConfigurationError(f"{name} = {value!r}{suffix} must be finite and >= 0")
    return v


def _bed_bound(name: str, value: float | None) -> None:
    """Refuse a bed factor beyond the plausibility bound :data:`MAX_BED_SCALE`."""
    if value is not None and value > MAX_BED_SCALE:
        unit = "the calibrated bed" if name == "material_scale" else "the run's own bed"
        raise ConfigurationError(f"{name} = {value:g} is implausible: at most {MAX_BED_SCALE:g} "
                                 f"× {unit} (a feed surge is ~3×; the bound is "
                                 f"crusher_pin.sim.config.MAX_BED_SCALE)")


def _boolean(name: str, value: object) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ConfigurationError(f"{name} = {value!r} must be true or false")
    return bool(value)


#: a law's import path "package.module:Class", or its file "path/to/file.py:Class"
LAW_PATH = re.compile(r"^([A-Za-z_][\w.]*|.+\.py):[A-Za-z_][\w.]*$")


def _controller(value: object) -> str:
    """A built-in law's name or a law's import path "module:Class" (checked when built)."""
    if isinstance(value, str) and (value in CONTROLLERS or LAW_PATH.match(value)):
        return value
    raise ConfigurationError(f"unknown controller {value!r} (choose from "
                             f"{', '.join(CONTROLLERS)}, or give a law's import path "
                             f"\"module:Class\" or its file \"path/to/file.py:Class\")")


def _choice(name: str, value: object, choices: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in choices:
        raise ConfigurationError(f"unknown {name} {value!r} (choose from {', '.join(choices)})")
    return value


def _vector(name: str, value: object, n: int, unit: str, optional: bool = True):
    """n finite numbers as a list of floats (None allowed when optional)."""
    if value is None and optional:
        return None
    items = list(value) if isinstance(value, (list, tuple, np.ndarray)) else None
    if items is None or len(items) != n or any(
            isinstance(x, (bool, np.bool_)) or not isinstance(x, numbers.Real)
            or not math.isfinite(float(x)) for x in items):
        raise ConfigurationError(f"{name} = {value!r} must be {n} finite numbers [{unit}]")
    return [float(x) for x in items]


@dataclass
class SimulationConfig:
    """Every setting of a closed-loop run (SI units). Unset fields follow the scenario.

    ``mantle_factor``/``leg_factor`` scale the controller model's mantle mass
    and inertia and its leg masses; ``disturbance_amplitude`` scales the
    paper's disturbance and ``disturbance_frequency`` [rad/s] is its ω
    (default: the trajectory's ω). ``trajectory`` names the operating point whose d, θ and ω
    the unset ones take ("paper", the default, or "production"). ``material_scale`` scales
    the material bed's pressure (the ``crushing`` scenario: the weak bed
    :data:`PAPER_MATERIAL_SCALE` at the paper's operating point, the calibrated bed 1 at
    "production"; the others: 0, no bed); ``actuator_limits`` saturates the
    controller's forces at the URDF effort limit.

    A real controller's signal chain (docs/adrc.md): ``control_rate`` samples the law with a
    zero-order hold, ``control_delay`` [samples] delays its forces, ``sensing = "encoders"``
    shows it only the leg lengths (quantised to ``encoder_resolution``, plus white noise
    ``encoder_noise`` seeded by ``noise_seed``; the pose by forward kinematics, the rates from
    an extended state observer of bandwidth ``observer_bandwidth``) and ``actuator_bandwidth``
    puts a first-order force loop in each leg. Encoders, a delay, a force lag and the
    ``adrc`` controller need a control rate. ``drive`` gives the legs real drives with their
    own force loops (``drive_params`` over the preset; docs/drives.md).
    """

    controller: str = "robust"
    scenario: str = "disturbed"
    duration: float = 20.0  # [s]
    dt: float = 5e-3  # [s] output interval; the longest (or, fixed, the only) step
    integrator: str = DEFAULT_INTEGRATOR  # one of integrators.INTEGRATORS
    tolerance: float | None = None  # [m, rad] local position error per step (None: the default)
    fixed_step: bool = False  # imex schemes: no error control, every step is dt
    control_rate: float | None = None  # [Hz] zero-order hold; None = continuous
    control_delay: int = 0  # [samples] forces computed at t_k act from t_(k+d)
    sensing: str = "ideal"  # "ideal": the exact state; "encoders": leg-length readings only
    encoder_resolution: float = 1e-6  # [m] quantum of a leg reading
    encoder_noise: float = 0.0  # [m] standard deviation of the readings' white noise
    noise_seed: int = 0  # seed of the encoder noise
    #: where the encoders sit on an elastic machine: "leg" (a linear scale between the hinges,
    #: reads l) or "drive" (a motor encoder before the leg spring, reads the drive's length u);
    #: the same on a rigid machine (docs/elasticity.md)
    encoder_side: str = "leg"
    #: multiples of the gyration frequency in the observer's disturbance model (None: the
    #: constant model; e.g. [1]: a sinusoid at the gyration, control.chain.observer)
    observer_harmonics: list | None = None
    observer_bandwidth: float | None = None  # [rad/s] ESO of ctc/robust on encoders (adrc:
    # its gain omega_o); None: 1000 rad/s
    actuator_bandwidth: float | None = None  # [Hz] first-order force loop per leg; None: ideal
    #: the legs' drives (crusher_pin.drives, docs/drives.md): "ideal" (the force commanded),
    #: "lag" (through actuator_bandwidth), "hydraulic" or "electromechanical" (a real drive with
    #: its force loop, on the elastic machine its stiffness and moving mass make); None: "lag"
    #: if actuator_bandwidth is given, else "ideal"
    drive: str | None = None
    drive_params: dict | None = None  # the real drive's parameters over its preset's
    #: the controller's model carries the real drive's moving mass on each leg's axis
    #: (crusher_pin.machine.axial; the Python chain then runs the digital controller)
    model_drive_mass: bool = False
    trajectory: str = "paper"  # the operating point (trajectory.TRAJECTORIES): d, theta, omega
    #: [s] the reference's blend from the start pose into the gyration, the delay line and the
    #: actuators starting at the holding force (None: the operating point's, 0.5 s at
    #: "production" or the run if shorter, none at "paper"; 0: the paper's start)
    soft_start: float | None = None
    #: × the controller's own estimate of the material bed (its parameter file's chamber and
    #: bed at the run's material_scale) whose wrench at the reference is fed forward and put
    #: in the observer's known input (None: the controller has no bed model; sampled runs)
    bed_feedforward: float | None = None
    #: correct the encoders' readings by the deflection of the compliance outside them (the
    #: leg springs on the drive side, the hinges), predicted from the force that acted and the
    #: stiffness the controller believes (docs/elasticity.md; encoders on an elastic machine)
    deflection_compensation: bool = False
    d: float | None = None  # [m] trajectory suspension distance (None: the operating point's)
    theta: float | None = None  # [rad] eccentric angle (None: the operating point's)
    omega: float | None = None  # [rad/s] gyration rate (None: the operating point's)
    mantle_factor: float | None = None  # [-] controller model mantle mass/inertia factor
    leg_factor: float | None = None  # [-] controller model leg mass factor
    disturbance_amplitude: float | None = None  # [-] × paper disturbance
    disturbance_frequency: float | None = None  # [rad/s]
    material_scale: float | None = None  # [-] × the parameter file's (calibrated) material bed
    # (crushing: PAPER_MATERIAL_SCALE at the paper's operating point, 1 at "production")
    actuator_limits: bool = False  # saturate the forces at the actuators' effort limit
    gains: dict = field(default_factory=dict)  # controller keyword arguments
    X0: list | None = None  # initial pose [m, rad] (default home)
    Xd0: list | None = None  # initial rate [m/s, rad/s] (default at rest)
    baumgarte: tuple[float, float] | None = BAUMGARTE  # (Kp [1/s²], Kd [1/s]); None: off
    project: bool = True
    record_every: int = 1  # keep every n-th output step
    backend: str = "auto"  # "numpy": the pure-Python path (controller model, law, stage kernel)
    #: uncrushable steel (docs/faults.md): [{"time" [s], "size" [m], "angle" [rad]}, ...]
    tramp: list | None = None
    tramp_params: dict | None = None  # the contact's and the descent's ([tramp] in a TOML)
    #: faults injected by time and leg (docs/faults.md): [{"kind", "leg", "time"[, "value"]}]
    faults: list | None = None
    #: the supervisor beside the controller (docs/faults.md); None: on when the run has
    #: faults or tramp, else off
    supervisor: bool | None = None
    supervisor_params: dict | None = None  # its thresholds and motions over the defaults
    #: the bed that moves (docs/crushing.md): the plant's bed times a factor over time,
    #: [(t [s], factor), ...] piecewise linear, or a seeded walk {kind = "walk", seed = N}
    bed_profile: list | dict | None = None
    #: the controller learns the bed online (docs/crushing.md): None, "rls" (the bed's
    #: factor by recursive least squares, feeding the bed feedforward; it starts from
    #: bed_feedforward, 1 when not given) or "repetitive" (the gyration's first harmonics of
    #: what the bed model misses, fed forward beside it)
    bed_estimator: str | None = None
    #: memory_s, forgetting, lower, upper (rls); harmonics, learning_s (repetitive)
    bed_estimator_params: dict | None = None
    #: hold the closed-side setting (docs/crushing.md): None (the nominal trajectory), a CSS
    #: [m] or (t [s], css [m]) points, piecewise linear (a product change)
    css_setpoint: float | list | None = None
    #: the plant's concave worn along its normal (docs/crushing.md): a depth [m] reached at
    #: the end, linearly from 0, or (t [s], depth [m]) points; None: none
    bed_wear: float | list | None = None
    #: the plant's engine (crusher_pin.sim.plants): Pinocchio's tree (the compiled engine), the
    #: paper's Lagrange model, MuJoCo, Drake or a plant FMU (those three need their extras)
    engine: str = "pinocchio"
    #: [s] the fixed step of MuJoCo or Drake, or the FMU's communication step (None: the
    #: engine's default, 2e-5 s for MuJoCo, 1e-4 s for Drake's SAP and the FMU); not for the
    #: error-controlled engines
    engine_timestep: float | None = None
    #: engine "fmu": a plant FMU of this machine (FMI 2 co-simulation, the variables of
    #: crusher-pin's: tau1..6 in; x..gamma, x_dot..gamma_dot, l1..6 out), e.g. a vendor's;
    #: None: crusher-pin's own, exported on first use
    plant_fmu: str | None = None

    def __post_init__(self) -> None:
        self.controller = _controller(self.controller)
        self.scenario = _choice("scenario", self.scenario, SCENARIOS)
        self.integrator = _choice("integrator", self.integrator, INTEGRATORS)
        self.backend = _choice("backend", self.backend, BACKENDS)
        self.engine = _choice("engine", self.engine, ENGINES)
        self.engine_timestep = _number("engine_timestep", self.engine_timestep, "s",
                                       positive=True, optional=True)
        if self.engine_timestep is not None and self.engine not in ("mujoco", "drake", "fmu"):
            raise ConfigurationError(f"engine_timestep = {self.engine_timestep:g} s: engine "
                                     f"{self.engine!r} chooses its own steps (error-controlled)"
                                     f"; a fixed step is MuJoCo's, Drake's or an FMU's")
        if self.plant_fmu is not None:
            self.plant_fmu = str(self.plant_fmu)
            if self.engine != "fmu":
                raise ConfigurationError(f"plant_fmu = {self.plant_fmu!r}: a plant FMU is "
                                         f"engine 'fmu', not {self.engine!r}")
        self.duration = _number("duration", self.duration, "s", positive=True)
        self.dt = _number("dt", self.dt, "s", positive=True)
        self.tolerance = _number("tolerance", self.tolerance, positive=True, optional=True)
        if self.tolerance is not None and not (
                TOLERANCE_RANGE[0] <= self.tolerance <= TOLERANCE_RANGE[1]):
            raise ConfigurationError(
                f"tolerance = {self.tolerance:g} m is outside [{TOLERANCE_RANGE[0]:g}, "
                f"{TOLERANCE_RANGE[1]:g}] m: below, round-off in the positions swamps the "
                f"error estimate; above, it no longer controls the step")
        self.fixed_step = _boolean("fixed_step", self.fixed_step)
        self.project = _boolean("project", self.project)
        self.control_rate = _number("control_rate", self.control_rate, "Hz", positive=True,
                                    optional=True)
        self._check_chain()
        self.trajectory = _choice("trajectory", self.trajectory, tuple(TRAJECTORIES))
        d, theta, omega = TRAJECTORIES[self.trajectory]
        self.d = _number("d", d if self.d is None else self.d, "m", positive=True)
        self.theta = _number("theta", theta if self.theta is None else self.theta, "rad",
                             nonnegative=True)
        self.omega = _number("omega", omega if self.omega is None else self.omega, "rad/s")
        harmonics = check_harmonics(self.observer_harmonics, self.omega, self.control_rate)
        self.observer_harmonics = list(harmonics) or None
        if harmonics and self.control_rate is None:
            raise ConfigurationError(f"observer_harmonics = {list(harmonics)} needs a "
                                     f"control_rate [Hz]: the observer is discrete")
        for name, bound in (("mantle_factor", "MAX_MODEL_FACTOR"),
                            ("leg_factor", "MAX_MODEL_FACTOR"),
                            ("disturbance_amplitude", "MAX_DISTURBANCE")):
            value = _number(name, getattr(self, name), nonnegative=True, optional=True)
            if value is not None and value > globals()[bound]:
                raise ConfigurationError(f"{name} = {value:g} is implausible: at most "
                                         f"{globals()[bound]:g} (the bound is "
                                         f"crusher_pin.sim.config.{bound})")
            setattr(self, name, value)
        self.material_scale = _number("material_scale", self.material_scale, nonnegative=True,
                                      optional=True)
        _bed_bound("material_scale", self.material_scale)
        self.actuator_limits = _boolean("actuator_limits", self.actuator_limits)
        self.disturbance_frequency = _number("disturbance_frequency", self.disturbance_frequency,
                                             "rad/s", optional=True)
        self.X0 = _vector("X0", self.X0, 6, "m, rad")
        self.Xd0 = _vector("Xd0", self.Xd0, 6, "m/s, rad/s")
        if self.baumgarte is not None:
            gains = _vector("baumgarte", self.baumgarte, 2, "1/s², 1/s", optional=False)
            if min(gains) < 0:
                raise ConfigurationError(f"baumgarte = {self.baumgarte!r} must be two gains >= 0")
            self.baumgarte = tuple(gains)
        if not isinstance(self.gains, dict) or not all(isinstance(k, str) for k in self.gains):
            raise ConfigurationError(f"gains must be a table of controller settings, got "
                                     f"{self.gains!r}")
        if isinstance(self.record_every, (bool, np.bool_)) or not isinstance(
                self.record_every, numbers.Integral) or self.record_every < 1:
            raise ConfigurationError(f"record_every = {self.record_every!r} must be an integer "
                                     f">= 1")
        self.record_every = int(self.record_every)
        self._check_steps()
        bed = PAPER_MATERIAL_SCALE if self.trajectory == "paper" else 1.0
        defaults = {"nominal": (1.0, 1.0, 0.0, 0.0), "uncertain": (0.8, 0.0, 0.0, 0.0),
                    "disturbed": (0.8, 0.0, 1.0, 0.0), "crushing": (0.8, 0.0, 0.0, bed)}[
            self.scenario]
        for name, value in zip(("mantle_factor", "leg_factor", "disturbance_amplitude",
                                "material_scale"), defaults):
            if getattr(self, name) is None:
                setattr(self, name, value)
        if self.mantle_factor <= 0:
            raise ConfigurationError(f"mantle_factor = {self.mantle_factor!r} must be > 0")
        if self.material_scale > 0 and self.omega == 0:
            raise ConfigurationError(f"omega = 0 rad/s with a material bed (material_scale = "
                                     f"{self.material_scale:g}): the bed is fed and crushed by "
                                     f"the gyration, and a mantle at rest has none")
        if self.disturbance_frequency is None:
            self.disturbance_frequency = self.omega
        self._check_start()
        self._check_faults()
        self._check_bed()

    def _check_faults(self) -> None:
        """``tramp``, ``faults`` and ``supervisor`` (issue 46's rules; the tramp's size against
        the machine's open side is checked where the machine is known)."""
        from ..control.chain.faults import check_faults
        from ..control.chain.supervisor import SupervisorParameters
        from ..loads.tramp import TrampParameters, check_tramp

        self.tramp = check_tramp(self.tramp, self.duration) or None
        TrampParameters.given(self.tramp_params)
        self.faults = check_faults(self.faults, self.duration) or None
        if self.supervisor is None:
            self.supervisor = bool(self.tramp or self.faults)
        self.supervisor = _boolean("supervisor", self.supervisor)
        if self.supervisor_params is not None:
            if not isinstance(self.supervisor_params, dict):
                raise ConfigurationError(f"supervisor_params = {self.supervisor_params!r:.60} "
                                         f"must be a table")
            known = [f.name for f in dataclasses.fields(SupervisorParameters)]
            bad = [k for k in self.supervisor_params if k not in known]
            if bad:
                raise ConfigurationError(f"supervisor_params: unknown {bad[0]!r} (known: "
                                         f"{', '.join(known)})")
            SupervisorParameters(**self.supervisor_params)
        needs = [w for w, on in (("supervisor", self.supervisor), ("faults", self.faults))
                 if on]
        if needs and self.control_rate is None:
            raise ConfigurationError(f"{needs[0]} needs a control_rate [Hz]: it acts on the "
                                     f"digital chain, at its samples")
        for f in self.faults or ():
            if f["kind"] == "feed_surge" and not self.material_scale:
                raise ConfigurationError("a feed_surge fault needs a material bed (scenario "
                                         "'crushing' or material_scale > 0)")
            if f["kind"] == "sensor_fail" and self.drive != "hydraulic":
                raise ConfigurationError(f"a sensor_fail fault fails a hydraulic leg's pressure "
                                         f"sensor; drive = {self.drive!r} has none")
        if self.tramp and not self.material_scale:
            raise ConfigurationError("tramp enters with the feed: it needs a material bed "
                                     "(scenario 'crushing' or material_scale > 0)")

    def _check_bed(self) -> None:
        """``bed_profile`` and ``bed_estimator`` (issue 47's rules)."""
        from ..control.chain.bed_estimator import ESTIMATORS, EstimatorParameters
        from ..loads.profile import check_profile

        if self.bed_profile is not None:
            if not self.material_scale:
                raise ConfigurationError("bed_profile moves the material bed: it needs one "
                                         "(scenario 'crushing' or material_scale > 0)")
            prof = check_profile(self.bed_profile, self.duration)
            self.bed_profile = prof.source if prof.source is not None else prof.as_points()
        if self.bed_estimator is not None:
            self.bed_estimator = _choice("bed_estimator", self.bed_estimator, ESTIMATORS)
            if not self.material_scale or self.control_rate is None:
                raise ConfigurationError(f"bed_estimator = {self.bed_estimator!r} learns the "
                                         f"material bed on the digital chain: it needs a bed "
                                         f"(scenario 'crushing') and a control_rate [Hz]")
            if self.bed_feedforward is None:  # it starts from the calibrated bed's model
                self.bed_feedforward = 1.0
            if self.bed_feedforward == 0:
                raise ConfigurationError("bed_estimator learns a factor on the controller's "
                                         "bed model: bed_feedforward = 0 leaves it none")
        EstimatorParameters.given(self.bed_estimator_params)
        if self.bed_wear is not None:
            from ..loads.profile import check_wear

            wear = check_wear(self.bed_wear, self.duration)
            if not self.material_scale or self.control_rate is None:
                raise ConfigurationError("bed_wear wears the concave of a crushing chamber "
                                         "between the output intervals of a sampled run: it "
                                         "needs a bed (scenario 'crushing') and a control_rate")
            self.bed_wear = [[float(a), float(b)] for a, b in zip(wear.times, wear.factors)]
        if self.css_setpoint is not None:
            from ..loads.profile import check_setpoint

            sp = check_setpoint(self.css_setpoint, self.duration)
            if not self.material_scale or self.control_rate is None or not self.omega:
                raise ConfigurationError("css_setpoint holds the closed-side setting of a "
                                         "crushing chamber: it needs the gyration, a bed "
                                         "(scenario 'crushing') and a control_rate [Hz]")
            if not self.soft_start:
                raise ConfigurationError("css_setpoint needs a soft start (soft_start > 0): "
                                         "the height it asks blends in with it")
            self.css_setpoint = [[float(a), float(b)] for a, b in zip(sp.times, sp.values)]

    def _check_start(self) -> None:
        """The soft start and the bed feedforward (issue 32's rules)."""
        if self.soft_start is None:
            self.soft_start = min(SOFT_START[self.trajectory], self.duration)
        self.soft_start = _number("soft_start", self.soft_start, "s", nonnegative=True)
        if self.soft_start > self.duration:
            raise ConfigurationError(f"soft_start = {self.soft_start:g} s is longer than the "
                                     f"run (duration = {self.duration:g} s)")
        self.bed_feedforward = _number("bed_feedforward", self.bed_feedforward, nonnegative=True,
                                       optional=True)
        _bed_bound("bed_feedforward", self.bed_feedforward)
        if self.bed_feedforward is not None and self.control_rate is None:
            raise ConfigurationError(f"bed_feedforward = {self.bed_feedforward:g} needs a "
                                     f"control_rate [Hz]: the bed model runs in the digital "
                                     f"controller")


    def _check_chain(self) -> None:
        """The signal chain's settings (the controller issue's rules)."""
        self.sensing = _choice("sensing", self.sensing, SENSING)
        self.encoder_side = _choice("encoder_side", self.encoder_side, ENCODER_SIDES)
        if not isinstance(self.deflection_compensation, bool):
            raise ConfigurationError(f"deflection_compensation = "
                                     f"{self.deflection_compensation!r:.40} must be true or false")
        if self.deflection_compensation and self.sensing != "encoders":
            raise ConfigurationError("deflection_compensation corrects encoder readings: it "
                                     "needs sensing = 'encoders' (and a control_rate)")
        self.encoder_resolution = _number("encoder_resolution", self.encoder_resolution, "m",
                                          positive=True)
        self.encoder_noise = _number("encoder_noise", self.encoder_noise, "m", nonnegative=True)
        lo, hi = ENCODER_RANGE
        if not lo <= self.encoder_resolution <= hi:
            raise ConfigurationError(f"encoder_resolution = {self.encoder_resolution:g} m is "
                                     f"implausible: an encoder's quantum lies in [{lo:g}, {hi:g}] m "
                                     f"(crusher_pin.sim.config.ENCODER_RANGE)")
        if self.encoder_noise > hi:
            raise ConfigurationError(f"encoder_noise = {self.encoder_noise:g} m is implausible: at "
                                     f"most {hi:g} m (a reading that noisy measures nothing; "
                                     f"crusher_pin.sim.config.ENCODER_RANGE)")
        for name in ("control_delay", "noise_seed"):
            value = getattr(self, name)
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral) \
                    or value < 0:
                raise ConfigurationError(f"{name} = {value!r} must be a whole number >= 0"
                                         + (" [samples]" if name == "control_delay" else ""))
            setattr(self, name, int(value))
        self.observer_bandwidth = _number("observer_bandwidth", self.observer_bandwidth, "rad/s",
                                          positive=True, optional=True)
        self.actuator_bandwidth = _number("actuator_bandwidth", self.actuator_bandwidth, "Hz",
                                          positive=True, optional=True)
        self._check_drive()
        rate = self.control_rate
        if rate is not None and rate > MAX_CONTROL_RATE:
            raise ConfigurationError(f"control_rate = {rate:g} Hz is above the "
                                     f"{MAX_CONTROL_RATE:g} Hz a run may sample at")
        if rate is None:
            needs = [what for what, on in (
                ("sensing = 'encoders'", self.sensing == "encoders"),
                (f"control_delay = {self.control_delay}", self.control_delay > 0),
                (f"actuator_bandwidth = {self.actuator_bandwidth}",
                 self.actuator_bandwidth is not None),
                ("controller 'adrc' (its observer is discrete)", self.controller == "adrc"),
                (f"observer_bandwidth = {self.observer_bandwidth}",
                 self.observer_bandwidth is not None)) if on]
            if needs:
                raise ConfigurationError(f"{needs[0]} needs a control_rate [Hz]: the signal "
                                         f"chain runs at the sample instants")
        if self.controller == "adrc" and self.observer_bandwidth is not None:
            raise ConfigurationError(f"observer_bandwidth = {self.observer_bandwidth:g} rad/s: "
                                     f"the adrc controller's observer is its gain omega_o "
                                     f"(set it under [gains])")

    def _check_drive(self) -> None:
        """``drive`` and ``drive_params`` (docs/drives.md): one of DRIVES, consistent with
        actuator_bandwidth; a real drive's parameters checked against its preset's."""
        from ..drives import DRIVES, REAL_DRIVES, drive_parameters

        lag = self.actuator_bandwidth is not None
        if self.drive is None:
            self.drive = "lag" if lag else "ideal"
        self.drive = _choice("drive", self.drive, DRIVES)
        if self.drive == "lag" and not lag:
            raise ConfigurationError("drive = 'lag' needs actuator_bandwidth [Hz]: the force "
                                     "loop's first-order bandwidth")
        if self.drive != "lag" and lag:
            raise ConfigurationError(f"actuator_bandwidth = {self.actuator_bandwidth:g} Hz is the "
                                     f"'lag' drive's; drive = {self.drive!r} "
                                     + ("has none" if self.drive == "ideal" else
                                        "has its own force loop (drive_params)"))
        if self.drive_params is not None and self.drive not in REAL_DRIVES:
            raise ConfigurationError(f"drive_params are a real drive's ({', '.join(REAL_DRIVES)}); "
                                     f"drive = {self.drive!r} takes none")
        if not isinstance(self.model_drive_mass, bool):
            raise ConfigurationError(f"model_drive_mass = {self.model_drive_mass!r:.40} must be "
                                     f"true or false")
        if self.model_drive_mass and self.drive not in REAL_DRIVES:
            raise ConfigurationError(f"model_drive_mass puts a real drive's moving mass in the "
                                     f"controller's model; drive = {self.drive!r} has none")
        if self.drive in REAL_DRIVES:
            drive_parameters(self.drive, "production", self.drive_params)  # checked now
            if self.engine != "pinocchio":
                raise ConfigurationError(f"drive = {self.drive!r} runs on engine 'pinocchio' "
                                         f"(its elastic plant), not {self.engine!r}")

    def _check_steps(self) -> None:
        if self.dt > self.duration:
            raise ConfigurationError(f"dt = {self.dt:g} s is longer than duration = "
                                     f"{self.duration:g} s")
        if self.dt > MAX_STEP:
            raise ConfigurationError(f"dt = {self.dt:g} s is longer than the {MAX_STEP:g} s the "
                                     f"schemes are checked for (the explicit part's accuracy)")
        steps = self.duration / self.dt
        if not math.isfinite(steps):
            raise ConfigurationError(f"duration = {self.duration:g} s in steps of dt = "
                                     f"{self.dt:g} s is more steps than a number holds")
        if abs(steps - round(steps)) > 1e-6 * steps:  # float32 inputs round to ~6e-8
            raise ConfigurationError(f"duration = {self.duration:g} s is not a whole number of "
                                     f"steps dt = {self.dt:g} s ({steps:.6g} steps)")
        self.duration = round(steps) * self.dt
        need = (round(steps) // self.record_every + 1) * RECORD_BYTES
        limit = memory_limit()
        if need > limit:
            raise ConfigurationError(
                f"recording {self.duration:g} s every {self.dt * self.record_every:g} s would "
                f"need {need / 2**30:.3g} GiB (limit {limit / 2**30:.3g} GiB, a quarter of this "
                f"machine's memory): shorten the run or raise record_every")
        if self.tolerance is not None and (self.integrator == "rk4" or self.fixed_step):
            raise ConfigurationError(f"tolerance = {self.tolerance:g} needs error control: "
                                     f"not with integrator 'rk4' or fixed_step = true")
        if self.control_rate is not None:
            k = self.dt * self.control_rate  # control samples per output step
            if not (abs(k - round(k)) < 1e-9 * max(k, 1.0) and round(k) >= 1
                    or abs(1 / k - round(1 / k)) < 1e-9 / k):
                raise ConfigurationError(
                    f"control_rate = {self.control_rate:g} Hz and dt = {self.dt:g} s must be "
                    f"commensurate: the sample period a whole multiple of dt, or dt of the "
                    f"sample period")

    # -- derived -----------------------------------------------------------------------
    @property
    def steps(self) -> int:
        """Output intervals of the run."""
        return int(round(self.duration / self.dt))

    @property
    def step_tolerance(self) -> float | None:
        """The error tolerance the integrator gets (None: fixed steps)."""
        if self.integrator == "rk4" or self.fixed_step:
            return None
        return DEFAULT_TOLERANCE if self.tolerance is None else float(self.tolerance)

    @property
    def samples_per_step(self) -> int:
        """Control samples inside one output interval (1 when the period is longer)."""
        return max(1, int(round(self.dt * self.control_rate)))

    @property
    def steps_per_sample(self) -> int:
        """Output sub-intervals per control sample (1 when the period is shorter than dt)."""
        return max(1, int(round(1.0 / (self.dt * self.control_rate))))

    @classmethod
    def from_toml(cls, path: str | Path, **overrides) -> SimulationConfig:
        """Read a config file: a ``[simulation]`` table, optional ``[gains]`` and ``[drive]``
        (a real drive's parameters, docs/drives.md) tables, or the settings at the top level.
        Anything else in the file is refused."""
        path = Path(path)
        text = io.read_text(path, "config", ConfigurationError)
        try:
            raw = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigurationError(f"cannot read config {path}: {exc}") from None
        names = {f.name for f in dataclasses.fields(cls)}
        if "simulation" in raw:
            if not isinstance(raw["simulation"], dict):
                raise ConfigurationError(f"{path}: 'simulation' must be a table of settings")
            extra = sorted(set(raw) - {"simulation", "gains", "drive", "tramp", "supervisor"})
            if extra:
                what = ", ".join(f"[{k}]" if isinstance(raw[k], dict) else k for k in extra)
                raise ConfigurationError(f"{path}: unknown {what} beside [simulation] (settings "
                                         f"go under [simulation], gains under [gains], a "
                                         f"drive's parameters under [drive])")
            table = dict(raw["simulation"])
        else:
            table = dict(raw)
        if "gains" in raw:
            table["gains"] = raw["gains"]
        if isinstance(raw.get("drive"), dict):
            table["drive_params"] = raw["drive"]
        for name in ("tramp", "supervisor"):  # their parameters' tables
            if isinstance(raw.get(name), dict):
                table[f"{name}_params"] = raw[name]
                if table.get(name) is raw[name]:  # settings at the top level: not the setting
                    del table[name]
        unknown = sorted(set(table) - names)
        if unknown:
            raise ConfigurationError(f"{path}: unknown settings {', '.join(unknown)} (known: "
                                     f"{', '.join(sorted(names))})")
        table.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**table)

    def disturbance(self, t) -> np.ndarray:
        """d(t) [N, N·m], the paper's generalized force on X: (6,) for a scalar t, (N, 6)
        for an array of times (zero without disturbance)."""
        if isinstance(t, float):
            wt = self.disturbance_frequency * t
            sn, cs = math.sin(wt), math.cos(wt)
            return self.disturbance_amplitude * PAPER_DISTURBANCE * np.array([sn, cs, sn, cs, sn,
                                                                               sn])
        wt = self.disturbance_frequency * np.asarray(t, dtype=float)[..., None]
        return self.disturbance_amplitude * PAPER_DISTURBANCE * np.where(
            _COSINE, np.cos(wt), np.sin(wt))


def memory_limit() -> int:
    """The most a run may record [bytes]: a quarter of the machine's memory (8 GiB when it
    cannot be read)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 4
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return 8 * 2**30
