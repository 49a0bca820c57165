"""A plant FMU as an engine of the one loop (``engine="fmu"``; needs FMPy, the ``[fmu]`` extra):
crusher-pin's own ``crusher_plant.fmu`` (exported on first use and kept in a cache folder by its
GUID) or another of the same machine (``plant_fmu``: a vendor's, with crusher-pin's variable
names), so the loop that drives Pinocchio, MuJoCo and Drake checks it too.

The FMU is stepped at its communication step ``engine_timestep`` (default 1e-4 s), its integrator
at ``tolerance`` (default: the FMU's, 1e-9 m), with the forces held over each: the digital
controller's as they are, a continuous law's evaluated at each step's start (as the fixed-step
engines do). The paper's disturbance and the material bed are the FMU's
own (its ``disturbance_scale`` and ``bed_scale`` set from the run); tramp, a feed surge, a bed
profile or wear have no twin in it and are refused. The strokes are the loop's to check (the FMU's
are opened wide), so a run that leaves the workspace is named as on every engine.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from ...control.laws.base import guarded
from ...errors import ConfigurationError
from ...fmu import PLANT, export_plant, plant_table
from ...fmu.build import guid_of
from ...fmu.runner import FmuRunner
from ...machine.lagrange import LagrangeModel
from .base import Plant, PlantCaps, PlantOutputs, PlantStatus

TIMESTEP = 1e-4  # [s] the default communication step
OUTPUTS = ("x", "y", "z", "alpha", "beta", "gamma", "x_dot", "y_dot", "z_dot", "alpha_dot",
           "beta_dot", "gamma_dot", "l1", "l2", "l3", "l4", "l5", "l6", "ld1", "ld2", "ld3",
           "ld4", "ld5", "ld6")
INPUTS = tuple(f"tau{i}" for i in range(1, 7))


def cached_plant_fmu(params, trajectory, bed) -> Path:
    """crusher-pin's plant FMU of ``params`` (its bed, a scale-1 MaterialLoad or None, for
    ``trajectory``) in the cache folder, exported when it is not there yet."""
    table, data = plant_table(params, trajectory, bed)
    guid = guid_of(PLANT, table, data, {}).strip("{}")
    path = Path(tempfile.gettempdir()) / "crusher-pin-fmu" / guid / f"{PLANT}.fmu"
    if not path.is_file():
        export_plant(path, params, trajectory, bed)
    return path


class FmuPlant(Plant):
    """A plant FMU behind the :class:`~.base.Plant` protocol (the module docstring)."""

    def __init__(self, crusher, config) -> None:
        self.c, self.cfg = crusher, config
        if getattr(crusher, "elastic", None) is not None:
            raise ConfigurationError("engine 'fmu' is the rigid machine: this one has an "
                                     "[elasticity] table")
        self.timestep = float(config.engine_timestep or TIMESTEP)
        self.caps = PlantCaps("fmu", self.timestep, settings=("tolerance",))
        self.runner = None
        self.steps = 0
        self.model = LagrangeModel(crusher.params)  # the energy of the records

    # -- the one loop's calls ------------------------------------------------------------------
    def bind(self, law, reference, load, *, project: bool = True) -> None:  # noqa: D102
        self.law, self.reference, self.load = law, reference, load
        self.held = None
        cfg = self.cfg
        self.parameters = {"disturbance_scale": 0.0, "bed_scale": 0.0}
        if cfg.tolerance is not None:  # the FMU's integrator's, same meaning as Pinocchio's
            self.parameters["tolerance"] = cfg.tolerance
        material = None
        if load is not None:
            for what in ("tramp", "surge", "profile", "wear"):
                if getattr(load, what, None) is not None:
                    raise ConfigurationError(f"engine 'fmu': the plant FMU carries the paper's "
                                             f"disturbance and the bed, not a run's {what}")
            if load.disturbed:
                self.parameters.update(disturbance_scale=cfg.disturbance_amplitude,
                                       disturbance_frequency=cfg.disturbance_frequency)
            material = load.material
            if material is not None:
                self.parameters["bed_scale"] = material.scale
        if self.runner is None:
            if cfg.plant_fmu is not None:
                path = Path(cfg.plant_fmu)
            else:
                bed = None
                if material is not None:
                    from ...loads import MaterialLoad

                    p = self.c.params
                    bed = MaterialLoad.for_trajectory(p.chamber, p.bed, reference,
                                                      ramp=material.ramp)
                path = cached_plant_fmu(self.c.params, reference, bed)
            self.runner = FmuRunner(path, "crusher_plant")
            r = self.runner
            self._in, self._out = r.refs(INPUTS), r.refs(OUTPUTS)
            names = r.variables
            self._bed = r.refs([f"bed_Q{n}" for n in ("x", "y", "z", "alpha", "beta",
                                                      "gamma")]) if "bed_Qx" in names else None
        for wide, value in (("stroke_min", 1e-6), ("stroke_max", 1e6)):
            if wide in self.runner.variables:  # the loop checks the strokes, naming the leg
                self.parameters[wide] = value
        missing = [k for k, v in self.parameters.items() if v and k not in self.runner.variables]
        if missing:
            raise ConfigurationError(f"engine 'fmu': {self.runner.path.name} has no parameter "
                                     f"{', '.join(missing)}, which this run needs")

    def reset(self, t: float, X: np.ndarray, Xd: np.ndarray) -> None:  # noqa: D102
        names = self.runner.variables
        start = dict(self.parameters)
        for k, n in enumerate(OUTPUTS[:6]):
            if f"{n}0" in names:
                start[f"{n}0"] = float(X[k])
            if f"{n}_dot0" in names:
                start[f"{n}_dot0"] = float(Xd[k])
        start = {k: v for k, v in start.items() if k in names}
        self.runner.start(start, float(t))
        self.n = int(round(t / self.timestep))
        self._read()
        self._next = None

    def _read(self) -> None:
        self._y = self.runner.get(self._out)

    def hold(self, digital, piece: float) -> None:  # noqa: D102
        self.held = digital.force
        self._next = None

    def _force(self, t: float) -> np.ndarray:
        if self.held is not None:
            return self.held(t)
        if self._next is not None and self._next[0] == self.n:
            return self._next[1]
        X, Xd = self._y[:6], self._y[6:12]
        tau = guarded(self.law, self.law, t, X, Xd, self.reference(t))
        self._next = (self.n, tau)
        return tau

    def advance(self, t_end: float, t: float | None = None) -> None:  # noqa: D102
        h, r = self.timestep, self.runner
        target = int(round(t_end / h))
        while self.n < target:
            tk = self.n * h
            r.set(self._in, self._force(tk))
            r.step(tk, h)
            self.n += 1
            self.steps += 1
            if self.held is None:  # the law reads the state at the next step
                self._read()
        if self.held is not None:
            self._read()

    def status(self) -> PlantStatus:  # noqa: D102
        ok = bool(np.all(np.isfinite(self._y)))
        return PlantStatus(self._y[12:18].copy() if ok else np.full(6, np.nan), 0.0, ok)

    def outputs(self, t: float) -> PlantOutputs:  # noqa: D102
        y = self._y
        X, Xd = y[:6].copy(), y[6:12].copy()
        tau = self.held(t) if self.held is not None else self._force(self.n * self.timestep)
        if self.load is None:
            load, bed = np.zeros(6), np.zeros(6)
        elif self._bed is not None:  # the FMU's own bed (bind refused every other load)
            bed = self.runner.get(self._bed)
            load = bed + (self.cfg.disturbance(t) if self.load.disturbed else 0.0)
        else:
            load, bed = self.load.parts(t, X, Xd)
        T, V = self.model.energy(X, Xd)
        return PlantOutputs(t=t, X=X, Xd=Xd, leg_lengths=y[12:18].copy(),
                            leg_rates=y[18:24].copy(), force=np.array(tau),
                            load=np.array(load), bed=np.array(bed), loop_residual=0.0,
                            energy=float(T + V))

    def sense(self, encoders: bool):  # noqa: D102
        legs = self._y[12:18].copy()
        if encoders:
            return None, None, legs
        return self._y[:6].copy(), self._y[6:12].copy(), lambda: legs

    def statistics(self) -> dict:  # noqa: D102
        substeps = (self.runner.get_integer("substeps")
                    if self.runner is not None and "substeps" in self.runner.variables else None)
        return {"integrator": "the FMU's own", "timestep": self.timestep, "steps": self.steps,
                "fmu": str(self.runner.path) if self.runner is not None else None,
                "fmu_substeps": substeps, "plant_evaluations": None, "law_called": None}
