"""The elastic machine (:mod:`crusher_pin.machine.elastic`) as a plant: Pinocchio's constrained
tree with its spring freedoms, behind the one loop.

The state is y = (X, e, Ẋ, ė): the mantle's pose, the elastic coordinates (the drives'
lengths u, the hinge sockets' deflections δ) and their rates; the loops hold by construction
(every leg is closed in closed form at every evaluation; the loop residual recorded is
Pinocchio's own check of that state). It is advanced by classical RK4 at a fixed step that
resolves the machine's fastest mode with the drives free (``STEP_FRACTION``/ω_max, made a
whole fraction of the output interval and the control period), the law (continuous) or the
held forces (digital) evaluated at every stage. The run starts at the static equilibrium of
the springs under gravity at the initial pose (no drop onto unloaded springs).

Encoders read the drives' lengths u (``encoder_side = "drive"``: a motor encoder before the
spring) or the legs' hinge-to-hinge lengths l (``"leg"``: a linear scale across it).

With a real drive (:mod:`crusher_pin.drives`: ``drive = "hydraulic"`` or
``"electromechanical"``) the state gains the drives' own states s (pressures and spool, or the
motor's current), advanced in the same RK4 steps: the law's or the digital chain's force is
the drive's command, and the force on the drive side is the drive's (friction included). The
machine is then the elastic one the drive makes (its stiffness and moving mass on the legs),
the step resolves the drive's fastest rate too, and the drives start holding the equilibrium's
forces at rest.
"""

from __future__ import annotations

import math

import numpy as np

from ...control.laws.base import guarded
from ...machine.modes import equilibrium, natural_modes
from .base import Plant, PlantCaps, PlantOutputs, PlantStatus

#: the step is this fraction of the period of the fastest mode / 2π (h·ω_max = 0.25: RK4's
#: amplitude error per step (hω)⁶/144 ≈ 2e-6, its phase error (hω)⁵/120 ≈ 8e-6 rad)
STEP_FRACTION = 0.25


def elastic_step(crusher, piece: float, fastest: float = 0.0) -> float:
    """The RK4 step [s] for ``crusher``: STEP_FRACTION/ω_max of its fastest mode with the
    drives free (or ``fastest`` [rad/s], a drive's own, if faster), a whole fraction of
    ``piece`` [s]."""
    w = max(2 * np.pi * float(natural_modes(crusher, held="none").frequencies_hz.max()),
            float(fastest))
    return piece / max(1, math.ceil(piece * w / STEP_FRACTION))


class ElasticPlant(Plant):
    """The elastic crusher (module docstring); ``config`` a
    :class:`~crusher_pin.SimulationConfig` (dt, control rate, encoder side)."""

    def __init__(self, crusher, config, drive=None) -> None:
        self.c, self.el, self.cfg, self.drive = crusher, crusher.elastic, config, drive
        piece = config.dt if config.control_rate is None else min(config.dt,
                                                                    1.0 / config.control_rate)
        self.h = elastic_step(crusher, piece, 0.0 if drive is None else drive.fastest())
        self.caps = PlantCaps("pinocchio", self.h)
        self.n_y = 6 + self.el.n
        self.n_s = 0 if drive is None else drive.n_states
        self.steps = self.evaluations = 0
        self.extremes: dict = {}  # each drive state's (min, max) over the output instants

    # -- the protocol ----------------------------------------------------------------------
    def bind(self, law, reference, load, *, project: bool = True) -> None:  # noqa: D102
        self.law, self.reference, self.load = law, reference, load
        self.held = None

    def reset(self, t: float, X: np.ndarray, Xd: np.ndarray) -> None:  # noqa: D102
        X, Xd = np.asarray(X, dtype=float), np.asarray(Xd, dtype=float)
        e, tau = equilibrium(self.c, X)
        ed = np.zeros(self.el.n)
        if self.el.legs:  # the drives move with the legs: the springs do not stretch
            ed[:6] = self.c.jacobian(X) @ Xd
        s = () if self.drive is None else (self.drive.start(tau, e[:6]).ravel(),)
        self.t, self.y = float(t), np.concatenate([X, e, Xd, ed, *s])

    def hold(self, digital, piece: float) -> None:  # noqa: D102
        self.held = digital.force

    def _force(self, t: float, y: np.ndarray) -> np.ndarray:
        if self.held is not None:
            return self.held(t)
        return guarded(self.law, self.law, t, y[:6], y[self.n_y:self.n_y + 6], self.reference(t))

    def _rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        n = self.n_y
        X, Xd = y[:6], y[n:n + 6]
        d = None if self.load is None else self.load(t, X, Xd)
        self.evaluations += 1
        if self.drive is None:
            Xdd, edd = self.accelerations(X, Xd, y[6:n], y[n + 6:], self._force(t, y), d)
            return np.concatenate([y[n:], Xdd, edd])
        s, u, ud = y[2 * n:].reshape(self.n_s, 6), y[6:12], y[n + 6:n + 12]
        ds = self.drive.derivative(s, self._force(t, y), u, ud)
        Xdd, edd = self.accelerations(X, Xd, y[6:n], y[n + 6:2 * n], self.drive.force(s, ud), d)
        return np.concatenate([y[n:2 * n], Xdd, edd, ds.ravel()])

    def accelerations(self, X, Xd, e, ed, tau, d):
        """(Ẍ, ë) of the machine's model: Pinocchio's elastic tree."""
        return self.el.forward(X, Xd, e, ed, tau, d)

    def advance(self, t_end: float, t: float | None = None) -> None:  # noqa: D102
        t = self.t if t is None else t
        k = max(1, int(round((t_end - t) / self.h)))
        h, y, f = (t_end - t) / k, self.y, self._rhs
        for i in range(k):
            ti = t + i * h
            k1 = f(ti, y)
            k2 = f(ti + 0.5 * h, y + 0.5 * h * k1)
            k3 = f(ti + 0.5 * h, y + 0.5 * h * k2)
            k4 = f(ti + h, y + h * k3)
            y = y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            if self.drive is not None:
                n = 2 * self.n_y
                y[n:] = self.drive.project(y[n:].reshape(self.n_s, 6)).ravel()
        self.steps += k
        self.y, self.t = y, float(t_end)

    def _lengths(self):
        """(l, l̇, u): the legs' hinge-to-hinge lengths and rates, and the drives' lengths."""
        n, y = self.n_y, self.y
        q, v, _ = self.el.state(y[:6], y[n:n + 6], y[6:n], y[n + 6:2 * n])
        l, ld = q[self.c.leg_q[:, 2]], v[self.c.leg_v[:, 2]]
        if self.el.legs:
            u = l.copy()
            l, ld = l + q[self.el.spring_q], ld + v[self.el.spring_v]
        else:
            u = l
        return l, ld, u, q, v

    def status(self) -> PlantStatus:  # noqa: D102
        finite = bool(np.all(np.isfinite(self.y)))
        legs = self._lengths()[0] if finite else np.full(6, np.nan)
        return PlantStatus(legs, 0.0, finite)

    def outputs(self, t: float) -> PlantOutputs:  # noqa: D102
        n, y = self.n_y, self.y
        X, Xd = y[:6].copy(), y[n:n + 6].copy()
        l, ld, _, q, _ = self._lengths()
        states = None
        if self.drive is None:
            tau = self._force(t, y)
        else:  # the force the drives make, their states and the extremes of those
            s = y[2 * n:].reshape(self.n_s, 6)
            tau = self.drive.force(s, y[n + 6:n + 12])
            states = self.drive.describe(s)
            for name, v in states.items():
                lo, hi = self.extremes.get(name, (np.inf, -np.inf))
                self.extremes[name] = (min(lo, float(v.min())), max(hi, float(v.max())))
        load, bed = (np.zeros(6), np.zeros(6)) if self.load is None else self.load.parts(
            t, X, Xd)
        energy = sum(self.el.energy(X, Xd, y[6:n], y[n + 6:2 * n]))
        return PlantOutputs(t=t, X=X, Xd=Xd, leg_lengths=l, leg_rates=ld, force=np.array(tau),
                            load=np.array(load), bed=np.array(bed),
                            loop_residual=self.c.loop_residual(q), energy=energy,
                            drive=states)

    def sense(self, encoders: bool):  # noqa: D102
        l, _, u, _, _ = self._lengths()
        legs = u if self.cfg.encoder_side == "drive" else l
        n = self.n_y
        if encoders:
            return None, None, legs
        return self.y[:6].copy(), self.y[n:n + 6].copy(), lambda: legs

    def statistics(self) -> dict:  # noqa: D102
        return {"integrator": "rk4, fixed step (the elastic machine)", "timestep": self.h,
                "steps": self.steps, "plant_evaluations": self.evaluations, "law_called": None,
                "elastic": {"freedoms": self.c.freedoms, "springs": self.c.springs,
                            "encoder_side": self.cfg.encoder_side},
                **({} if self.drive is None else {"drive": {
                    "name": self.drive.name, "rating_n": self.drive.rating,
                    "moving_mass_kg": self.drive.moving_mass,
                    "stiffness_n_m": self.drive.stiffness, "shown": self.drive.shown(),
                    "extremes": {k: list(v) for k, v in self.extremes.items()}}})}


class LagrangeElasticPlant(ElasticPlant):
    """The elastic machine with leg springs as the paper's Lagrange model sees it
    (:meth:`~crusher_pin.machine.lagrange.LagrangeModel.elastic_forward`: the load side's
    M·Ẍ + C·Ẋ + G = Jᵀ·f, the drive side m_d·ü = τ − f), advanced as :class:`ElasticPlant`
    advances Pinocchio's — the independent check as a plant. It starts at its own static
    equilibrium (f = J⁻ᵀ·G, u = l + f/k); compliant hinges are Pinocchio's alone."""

    def __init__(self, crusher, config) -> None:
        from ...errors import ConfigurationError
        from ...machine.lagrange import LagrangeModel

        if crusher.elastic.hinges or not crusher.elastic.legs:
            raise ConfigurationError("engine 'lagrange' runs the elastic machine with leg "
                                     "springs only: compliant hinges are Pinocchio's alone "
                                     "(use engine 'pinocchio', 'mujoco' or 'drake')")
        super().__init__(crusher, config)
        self.lm = LagrangeModel(crusher.params)
        self.caps = PlantCaps("lagrange", self.h)
        self._k = np.asarray(crusher.params.leg_stiffness)
        self._c = np.asarray(crusher.params.leg_damping or (0.0,) * 6)

    def reset(self, t: float, X: np.ndarray, Xd: np.ndarray) -> None:  # noqa: D102
        X, Xd = np.asarray(X, dtype=float), np.asarray(Xd, dtype=float)
        J = self.lm.jacobian(X)
        f = np.linalg.solve(J.T, self.lm.gravity(X))  # the legs' static forces (compression)
        u = self.lm.leg_lengths(X) + f / self._k
        self.t, self.y = float(t), np.concatenate([X, u, Xd, J @ Xd])

    def accelerations(self, X, Xd, e, ed, tau, d):
        """(Ẍ, ü) of the Lagrange model's leg springs."""
        return self.lm.elastic_forward(X, Xd, e, ed, tau, d)

    def _lengths(self):
        n, y = self.n_y, self.y
        X, Xd = y[:6], y[n:n + 6]
        return self.lm.leg_lengths(X), self.lm.jacobian(X) @ Xd, y[6:n].copy(), None, None

    def outputs(self, t: float) -> PlantOutputs:  # noqa: D102
        n, y = self.n_y, self.y
        X, Xd, u, ud = y[:6].copy(), y[n:n + 6].copy(), y[6:n], y[n + 6:]
        l, ld, _, _, _ = self._lengths()
        tau = self._force(t, y)
        load, bed = (np.zeros(6), np.zeros(6)) if self.load is None else self.load.parts(
            t, X, Xd)
        kin, grav = self.lm.energy(X, Xd)
        m_d = self.c.params.drive_mass
        energy = float(kin + grav + 0.5 * m_d * ud @ ud + 0.5 * self._k @ (l - u) ** 2)
        return PlantOutputs(t=t, X=X, Xd=Xd, leg_lengths=l, leg_rates=ld, force=np.array(tau),
                            load=np.array(load), bed=np.array(bed), loop_residual=0.0,
                            energy=energy)
