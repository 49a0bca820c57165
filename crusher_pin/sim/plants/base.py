"""What the one closed loop (:mod:`crusher_pin.sim.loop`) needs of an engine: the :class:`Plant`
protocol, its named outputs and what it can do.

A plant is an engine holding the crusher's state — Pinocchio's constrained tree (the compiled
engine), the paper's Lagrange model, MuJoCo, Drake — behind the same few calls, the way
Drake's systems or gymnasium's ``Env`` put every simulator behind one interface:

- :meth:`Plant.bind` gives it what acts on the machine: the continuous law and its reference
  (None for a sampled run) and the load (the paper's disturbance, the material bed);
- :meth:`Plant.reset` puts it at a pose at rest (or moving) at a time;
- :meth:`Plant.hold` switches it from the law to given forces (a digital controller's
  actuators, a function of time); :meth:`Plant.advance` steps it to a time under either;
- :meth:`Plant.status` is what the loop checks after every output interval (leg lengths, the
  loops' drift, whether the state is finite), :meth:`Plant.outputs` what it records, as
  :class:`PlantOutputs` (named, never an index into the engine's state), :meth:`Plant.sense`
  what a digital controller reads at a sample;
- :meth:`Plant.statistics` what the run's metadata says of the engine.

Engines that can do more say so in :attr:`Plant.caps` and have the optional calls: a batch of
output instants in one call (:meth:`Plant.advance_many`), a digital chain run inside the
engine's own steps (:meth:`Plant.attach`, :meth:`Plant.advance_sampled`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from ...errors import ConfigurationError


@dataclass(frozen=True)
class PlantCaps:
    """What an engine is and can do: ``engine`` its name; ``step`` [s] its fixed step (None:
    it chooses its own, error-controlled); ``batch`` it takes many output instants in one call;
    ``chain`` it can run a digital chain inside its steps; ``settings`` the
    :class:`~crusher_pin.SimulationConfig` fields that shape its integration (the others are
    refused by name when they are not their defaults)."""

    engine: str
    step: float | None = None
    batch: bool = False
    chain: bool = False
    settings: tuple = ()


@dataclass(slots=True)  # not frozen: built at every record, frozen costs 3x
class PlantOutputs:
    """What a plant reports of its state at time ``t`` [s], by name (the same for every
    engine; a field an engine does not have is None). Each array is (6,) for one instant or
    (n, 6) for n of them (:meth:`Plant.advance_many`; then ``t`` is (n,)).

    ``X``, ``Xd``: the mantle's pose and its rate [m, rad, m/s, rad/s]; ``leg_lengths``
    [m] and ``leg_rates`` [m/s]; ``force``: the actuator forces acting [N]; ``load`` the
    whole external load and ``bed`` the material bed's part, generalized forces on X
    [N, N·m]; ``loop_residual``: the loop-closure error of this state [m]; ``energy``: the
    kinetic and gravitational energy [J]; ``drive``: a real drive's named states ({name: (6,)
    array}, units in the names: chamber pressures, spool, motor current), None without one.
    """

    t: float | np.ndarray
    X: np.ndarray
    Xd: np.ndarray
    leg_lengths: np.ndarray
    leg_rates: np.ndarray
    force: np.ndarray
    load: np.ndarray
    bed: np.ndarray
    loop_residual: float | np.ndarray
    energy: float | np.ndarray
    drive: dict | None = None


@dataclass(slots=True)
class PlantStatus:
    """What the loop checks after an output interval: the legs' lengths [m] now, the largest
    loop drift the engine's steps left in the interval before its projection [m] (0 for an
    engine without loops to project), and whether its whole state is finite."""

    leg_lengths: np.ndarray
    drift: float
    finite: bool


class Plant(ABC):
    """An engine of the crusher behind the one closed loop (the module docstring)."""

    caps: PlantCaps

    @abstractmethod
    def bind(self, law, reference, load, *, project: bool = True) -> None:
        """What acts on the machine: the continuous ``law`` (a controller, ``law(t, X, Ẋ, ref)
        -> τ`` [N] with ``law.linearize``; None for a sampled run), its ``reference(t) ->
        (X_d, Ẋ_d, Ẍ_d)``, the ``load(t, X, Ẋ)`` on X [N, N·m] or None."""

    @abstractmethod
    def reset(self, t: float, X: np.ndarray, Xd: np.ndarray) -> None:
        """Put the machine at pose X and rate Ẋ [m, rad, m/s, rad/s] at time t [s], every loop
        closed."""

    @abstractmethod
    def hold(self, force) -> None:
        """From now on the forces are ``force(t)`` [N] (a digital controller's actuators), not
        the law's."""

    @abstractmethod
    def advance(self, t_end: float, t: float | None = None) -> None:
        """Step to t_end [s] under the law or the held forces, from the time t [s] the loop
        says it is now (default: where the plant's own clock is; the loop gives k·dt, which a
        sum of intervals need not round to)."""

    @abstractmethod
    def status(self) -> PlantStatus:
        """The checks' view of the state now (resets the drift it reports)."""

    @abstractmethod
    def outputs(self, t: float) -> PlantOutputs:
        """The named outputs of the state now, at time t [s]."""

    @abstractmethod
    def sense(self):
        """(X, Ẋ, leg lengths) for a digital controller's sample now; the lengths may be a
        function that gives them (called only by a sensor that reads them)."""

    def statistics(self) -> dict:
        """What the run's metadata says of the engine (steps, evaluations, ...)."""
        return {}

    def start(self) -> None:  # noqa: B027 - optional
        """A continuous run is about to advance (after its first record): an engine that
        prepares its steps (a dense output) does it here."""

    def sampled(self) -> None:  # noqa: B027 - optional
        """A digital sample changed the held forces (an engine that caches them drops them)."""

    # -- optional ----------------------------------------------------------------------------
    @property
    def batches(self) -> bool:
        """Whether :meth:`advance_many` runs now (``caps.batch`` and a continuous run started)."""
        return False

    def advance_many(self, times: np.ndarray):
        """(outputs at each of the output ``times``, (n,) drifts, (n,) finite flags, rows done,
        failure or None): the continuous run to each instant in one call (``caps.batch``)."""
        raise NotImplementedError

    def attach(self, digital, every: int) -> bool:
        """Run ``digital`` inside the engine, sampling at the end of every ``every``-th piece;
        True if it can (``caps.chain``; then drive the run with :meth:`advance_sampled`)."""
        return False

    def advance_sampled(self, t: float, h: float, pieces: int) -> None:
        """``pieces`` pieces of h [s] from t [s] with the attached controller sampling."""
        raise NotImplementedError


def check_settings(caps: PlantCaps, cfg, defaults) -> None:
    """Refuse a :class:`~crusher_pin.SimulationConfig` setting the engine does not take (one
    that shapes another engine's integration), naming it and why."""
    for name in ("integrator", "tolerance", "fixed_step", "baumgarte", "project"):
        if name in caps.settings:
            continue
        value, default = getattr(cfg, name), getattr(defaults, name)
        if value != default:
            how = (f"a fixed step of {caps.step:g} s" if caps.step is not None
                   else "its own error-controlled steps")
            raise ConfigurationError(f"{name} = {value!r}: engine {caps.engine!r} integrates "
                                     f"with {how}; the setting is the Pinocchio engine's")


#: how messages name the engines
LABELS = {"pinocchio": "Pinocchio", "lagrange": "Lagrange-model", "mujoco": "MuJoCo",
          "drake": "Drake", "fmu": "FMU"}


def steps_of(length: float, caps: PlantCaps, what: str) -> int:
    """How many fixed steps of the engine make ``length`` [s] (``what`` it is), or a one-line
    :class:`ConfigurationError`."""
    k = length / caps.step
    if abs(k - round(k)) > 1e-9 * max(k, 1.0) or round(k) < 1:
        raise ConfigurationError(f"{what} {length:g} s is not a whole number of "
                                 f"{LABELS.get(caps.engine, caps.engine)} steps of "
                                 f"{caps.step:g} s")
    return int(round(k))


def check_schedule(caps: PlantCaps, cfg) -> None:
    """Refuse a run whose output interval or control period a fixed-step engine cannot land
    on."""
    if caps.step is None:
        return
    steps_of(cfg.dt, caps, "the output interval dt =")
    if cfg.control_rate is not None:
        steps_of(min(cfg.dt, 1.0 / cfg.control_rate), caps, "the control period")
