"""A study specification: what to vary, how, and the runs it expands into.

A spec is a TOML file (or the same as a dict)::

    [study]
    kind = "grid"                    # grid | monte_carlo | sobol | list
    controllers = ["ctc", "robust"]  # every point runs with each
    scenario = "disturbed"           # any other SimulationConfig field is a fixed setting
    duration = 5.0
    samples = 256                    # monte_carlo: samples; sobol: SALib's base sample N
    seed = 1
    keep_series = false              # also store each run's time series (npz)
    outputs = ["rms_z", "rms_alpha"] # sobol: the errors to analyse (default: every rms_)

    [vary]                           # grid: lists; monte_carlo / sobol: distributions
    disturbance_amplitude = [0.5, 1, 2, 4]
    mantle_factor = { uniform = [0.6, 1.2] }
    "plant.mantle_mass" = { normal = [182.0, 9.1] }

A grid value ``"default"`` leaves the setting at its default (``control_rate``: the
continuous law). A name is a :class:`~crusher_pin.SimulationConfig` field (what the controller
believes, or how the run is set up), ``plant.<name>`` (how the real machine
differs from the nominal model the controller keeps, see :data:`PLANT_NAMES`) or
``drive.<name>`` (a real drive's parameter over its preset, gathered into ``drive_params``:
``"drive.valve_hz" = [60, 120, 250]`` with ``drive = "hydraulic"``) or ``fault.<field>`` (one
fault injected, gathered into ``faults``: ``"fault.kind" = ["force_loss", "encoder_step"]``,
``"fault.leg"``, ``"fault.time"``, ``"fault.value"``; or ``fault = [{ kind = "encoder_step",
value = 2e-4 }, ...]``, tables under them — a feed surge takes no leg).
``kind = "list"`` takes explicit runs instead: ``[[run]]`` tables with a
``name`` and settings (``gains = { ... }`` too: each run's own).

Every run is a pure function of its settings and is identified by a hash of
them (:attr:`Run.run_id`), so a study can be resumed and never runs twice.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import itertools
import json
import math
import numbers
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import io
from ..control.laws.custom import law_identity
from ..errors import ConfigurationError
from ..sim.config import CONTROLLERS, LAW_PATH, SimulationConfig
from .names import (
    DOFS,
    DRIVE_NAMES,
    FAULT_NAMES,
    PLANT_COMPLIANCE,
    PLANT_DERIVED,
    PLANT_SCALARS,
    salib,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

KINDS = ("grid", "monte_carlo", "sobol", "list")
DISTRIBUTIONS = ("uniform", "normal")
PLANT_NAMES = tuple(f"plant.{n}" for n in (*PLANT_SCALARS, *PLANT_DERIVED, *PLANT_COMPLIANCE))
#: SimulationConfig fields a study may vary or fix (the controller is the study's axis)
CONFIG_NAMES = tuple(f.name for f in dataclasses.fields(SimulationConfig)
                     if f.name not in ("controller", "gains", "backend"))
#: settings whose values are names, not numbers (a grid may list them)
TEXT_NAMES = tuple(f.name for f in dataclasses.fields(SimulationConfig)
                   if f.name in CONFIG_NAMES and isinstance(f.default, str))
#: settings that are true or false (a grid may list both)
BOOL_NAMES = tuple(f.name for f in dataclasses.fields(SimulationConfig)
                   if f.name in CONFIG_NAMES and isinstance(f.default, bool)) + ("supervisor",)
#: names a spec may use beside the settings: the plant's, a real drive's, one fault's
EXTRA_NAMES = (*PLANT_NAMES, *DRIVE_NAMES, *FAULT_NAMES)
STUDY_KEYS = ("kind", "name", "description", "controllers", "calibrations", "samples", "seed",
              "keep_series", "thresholds", "thresholds_source", "t_from", "report", "outputs")
MAX_CALIBRATION_POSES = 1000  # a campaign of more poses is a typo, not a design
REPORTS = ("auto", "paper", "crushing")
#: a grid value meaning "this setting's default" (e.g. control_rate: the continuous law)
DEFAULT = "default"
MAX_SAMPLES = 100_000  # Monte Carlo samples or Sobol' base samples of one study


@dataclass(frozen=True)
class Variable:
    """One varied name: grid ``values``, or a distribution (``uniform`` [a, b] or ``normal``
    [mean, std])."""

    name: str
    values: tuple | None = None
    distribution: str | None = None
    parameters: tuple[float, float] | None = None

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """n draws of a distribution."""
        a, b = self.parameters
        return rng.uniform(a, b, n) if self.distribution == "uniform" else rng.normal(a, b, n)

    def salib(self) -> tuple[str, list[float]]:
        """(SALib distribution name, bounds) of a distribution."""
        return ("unif" if self.distribution == "uniform" else "norm"), list(self.parameters)


@dataclass(frozen=True)
class Run:
    """One simulation of a study: its controller, its settings, its plant, how its row is
    measured (``t_from`` [s], ``keep_series``) and, for the table, the values of the varied
    names (as written in the spec)."""

    controller: str
    settings: dict
    plant: dict
    values: dict
    label: str = ""
    t_from: float = 1.0
    keep_series: bool = False
    calibration: int = 0  # poses of the campaign that calibrates the controller (0: none)

    @property
    def arm(self) -> str:
        """The run's arm in the table: the controller, "+cal<N>" when it runs on the
        geometry a campaign of N poses identified on its plant."""
        return arm_name(self.controller, self.calibration)

    @functools.cached_property
    def run_id(self) -> str:
        """16 hex digits of the SHA-256 of everything the run's row depends on, in canonical
        form: every setting of the run's :class:`~crusher_pin.SimulationConfig` as the config
        resolves it (so ``3`` and ``3.0``, an explicit default and ``"default"`` are one run;
        the tolerance as the integrator gets it), the plant, ``t_from``, ``keep_series``, and
        the package's version, code and parameter file (:func:`.task.identity`)."""
        from .task import identity

        cfg = SimulationConfig(controller=self.controller, **self.settings)
        config = dataclasses.asdict(cfg)
        config["tolerance"] = cfg.step_tolerance
        what = {"config": config, "plant": self.plant, "t_from": float(self.t_from),
                "keep_series": bool(self.keep_series), "identity": identity()}
        if self.calibration:
            what["calibration"] = int(self.calibration)
        if self.controller not in CONTROLLERS:  # a law from outside: its class and source
            what["law"] = law_identity(self.controller)
        text = json.dumps(what, sort_keys=True, default=_canonical)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def job(self) -> dict:
        """What a worker needs (plain data: it crosses process and machine boundaries)."""
        from .task import identity

        return {"run_id": self.run_id, "controller": self.controller,
                "settings": dict(self.settings), "plant": dict(self.plant),
                "t_from": self.t_from, "keep_series": self.keep_series, "identity": identity(),
                "calibration": int(self.calibration)}


def arm_name(controller: str, calibration: int) -> str:
    """A table's arm: the controller, with "+cal<N>" on a calibrated geometry (N poses)."""
    return controller if not calibration else f"{controller}+cal{int(calibration)}"


def _canonical(value):
    """JSON for what json does not know: numbers as floats, arrays as lists."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (numbers.Real, np.generic)):
        return float(value)
    raise TypeError(f"cannot hash a setting of type {type(value).__name__}")


@dataclass
class StudySpec:
    """A checked study specification (see the module docstring)."""

    kind: str
    controllers: tuple[str, ...]
    fixed: dict
    vary: dict[str, Variable]
    samples: int = 0
    seed: int = 0
    keep_series: bool = False
    name: str = "study"
    description: str = ""
    thresholds: dict = field(default_factory=dict)
    thresholds_source: str = ""
    t_from: float = 1.0
    report: str = "auto"
    outputs: tuple[str, ...] = tuple(f"rms_{d}" for d in DOFS)
    listed: list[dict] = field(default_factory=list)
    source: str = "<dict>"
    #: campaign sizes the controllers run with (0: the drawing's geometry; N: the geometry a
    #: simulated campaign of N poses identified on each run's plant, crusher_pin.calibration)
    calibrations: tuple[int, ...] = (0,)
    #: the keyword arguments of the laws given by import path, by path
    law_gains: dict = field(default_factory=dict)

    @property
    def arms(self) -> tuple[str, ...]:
        """The table's arms in order: each controller at each calibration."""
        return tuple(arm_name(c, n) for c in self.controllers for n in self.calibrations)

    # -- reading -------------------------------------------------------------------------
    @classmethod
    def from_toml(cls, path: str | Path) -> StudySpec:
        """Read and check a spec file; :class:`ConfigurationError` for anything wrong."""
        path = Path(path)
        if not path.is_file():
            raise ConfigurationError(f"study spec not found: {path}")
        text = io.read_text(path, "study spec", ConfigurationError)
        try:
            raw = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigurationError(f"cannot read study spec {path}: {exc}") from None
        return cls.from_dict(raw, source=str(path), name=path.stem)

    @classmethod
    def from_dict(cls, raw: dict, source: str = "<dict>", name: str = "study") -> StudySpec:
        """Check a spec given as a dict of its tables."""
        where = source
        extra = sorted(set(raw) - {"study", "vary", "run"})
        if extra:
            raise ConfigurationError(f"{where}: unknown table(s) {', '.join(extra)} (a spec has "
                                     f"[study], [vary] and, for kind = \"list\", [[run]])")
        study = raw.get("study")
        if not isinstance(study, dict):
            raise ConfigurationError(f"{where}: a spec needs a [study] table")
        study = dict(study)
        unknown = sorted(set(study) - set(STUDY_KEYS) - set(CONFIG_NAMES) - set(EXTRA_NAMES))
        if unknown:  # before anything reads a key: a typo is named, not taken for a default
            raise ConfigurationError(f"{where}: unknown setting(s) in [study]: "
                                     + "; ".join(_unknown(n) for n in unknown))
        kind = study.pop("kind", None)
        if kind not in KINDS:
            raise ConfigurationError(f"{where}: kind = {kind!r} must be one of {', '.join(KINDS)}")
        controllers = study.pop("controllers", ["robust"])
        if isinstance(controllers, (str, dict)):
            controllers = [controllers]
        law_gains = {}
        names = []
        for entry in controllers if isinstance(controllers, list) else [None]:
            if isinstance(entry, dict):  # { law = "module:Class", <its keyword arguments> }
                kwargs = dict(entry)
                entry = kwargs.pop("law", None)
                if isinstance(entry, str):
                    law_gains[entry] = kwargs
            if not isinstance(entry, str) or not (entry in CONTROLLERS or LAW_PATH.match(entry)):
                raise ConfigurationError(
                    f"{where}: controllers = {controllers!r} must list some of "
                    f"{', '.join(CONTROLLERS)} or laws by import path (\"module:Class\", or "
                    f"{{ law = \"module:Class\", <keyword arguments> }})")
            names.append(entry)
        controllers = names
        calibrations = study.pop("calibrations", [0])
        if not isinstance(calibrations, list) or not calibrations or any(
                isinstance(n, bool) or not isinstance(n, numbers.Integral)
                or not 0 <= n <= MAX_CALIBRATION_POSES for n in calibrations) \
                or len(set(calibrations)) != len(calibrations):
            raise ConfigurationError(f"{where}: calibrations = {calibrations!r} must list "
                                     f"distinct campaign sizes, whole numbers of poses in [0, "
                                     f"{MAX_CALIBRATION_POSES}] (0: the drawing's geometry)")
        samples = study.pop("samples", 0)
        seed = study.pop("seed", 0)
        for key, value in (("samples", samples), ("seed", seed)):
            if isinstance(value, bool) or not isinstance(value, numbers.Integral):
                raise ConfigurationError(f"{where}: {key} = {value!r} must be an integer")
        if kind in ("monte_carlo", "sobol") and samples <= 0:
            raise ConfigurationError(f"{where}: samples = {samples} must be > 0 for kind {kind!r}")
        if kind in ("monte_carlo", "sobol") and samples > MAX_SAMPLES:
            raise ConfigurationError(
                f"{where}: samples = {samples} is more than the {MAX_SAMPLES:,} a study may "
                f"draw: it would expand into at least {samples:,} runs per controller (each "
                f"~0.1-10 s of a core and ~1.5 kB stored) before any is computed")
        keep = study.pop("keep_series", False)
        if not isinstance(keep, bool):
            raise ConfigurationError(f"{where}: keep_series = {keep!r} must be true or false")
        thresholds = _thresholds(study.pop("thresholds", {}), where)
        thresholds_source = study.pop("thresholds_source", "")
        if not isinstance(thresholds_source, str):
            raise ConfigurationError(f"{where}: thresholds_source = {thresholds_source!r} must "
                                     f"be text (where the thresholds come from)")
        t_from = study.pop("t_from", 1.0)
        if isinstance(t_from, bool) or not isinstance(t_from, numbers.Real) or not (
                math.isfinite(t_from) and t_from >= 0):
            raise ConfigurationError(f"{where}: t_from = {t_from!r} must be a time >= 0 [s]")
        report = study.pop("report", "auto")
        if report not in REPORTS:
            raise ConfigurationError(f"{where}: report = {report!r} must be one of "
                                     f"{', '.join(REPORTS)}")
        outputs = study.pop("outputs", [f"rms_{d}" for d in DOFS])
        valid = [f"{k}_{d}" for k in ("rms", "max") for d in DOFS] + ["peak_force"]
        if not isinstance(outputs, list) or not outputs or any(o not in valid for o in outputs):
            raise ConfigurationError(f"{where}: outputs = {outputs!r} must list some of "
                                     f"{', '.join(valid)}")
        if kind == "sobol" and samples & (samples - 1):
            raise ConfigurationError(f"{where}: samples = {samples}: Sobol' sampling needs a "
                                     f"power of two (32, 64, 128, ...)")
        label = study.pop("name", name)
        description = study.pop("description", "")
        if not isinstance(label, str) or not isinstance(description, str):
            raise ConfigurationError(f"{where}: name and description must be text")
        vary_table = raw.get("vary", {})
        if not isinstance(vary_table, dict):
            raise ConfigurationError(f"{where}: [vary] must be a table of names, got "
                                     f"{type(vary_table).__name__} {vary_table!r:.60}")
        vary = {n: _variable(n, v, kind, where) for n, v in vary_table.items()}
        per_sample = any(study.get(f"plant.{n}") for n in ("hinge_error", "encoder_offset"))
        if kind in ("grid", "sobol") and not vary or kind == "monte_carlo" and not (
                vary or per_sample):  # a Monte Carlo over machines may vary nothing else
            raise ConfigurationError(f"{where}: kind {kind!r} needs names to vary in [vary]"
                                     + (" (or, a Monte Carlo over machines, a fixed "
                                        "plant.hinge_error or plant.encoder_offset)"
                                        if kind == "monte_carlo" else ""))
        clash = sorted(set(vary) & set(study))
        if clash:
            raise ConfigurationError(f"{where}: {', '.join(clash)} both fixed and varied")
        listed = raw.get("run", [])
        if kind == "list":
            if not listed or not all(isinstance(r, dict) for r in listed):
                raise ConfigurationError(f"{where}: kind \"list\" needs [[run]] tables")
            for r in listed:
                bad = sorted(set(r) - {"name", "controller", "gains", *CONFIG_NAMES,
                                       *EXTRA_NAMES})
                if bad:
                    raise ConfigurationError(f"{where}: unknown setting(s) {', '.join(bad)} in "
                                             f"[[run]] {r.get('name', '')!r}")
        spec = cls(kind=kind, controllers=tuple(controllers), fixed=study, vary=vary,
                   samples=int(samples), seed=int(seed), keep_series=keep, name=str(label),
                   description=description, thresholds=thresholds,
                   thresholds_source=thresholds_source, t_from=float(t_from),
                   report=report, outputs=tuple(outputs), listed=list(listed), source=source,
                   calibrations=tuple(int(n) for n in calibrations), law_gains=law_gains)
        spec.runs()  # every setting checked now, before any work
        return spec

    def with_settings(self, **settings) -> StudySpec:
        """A copy with more fixed settings (``None`` values ignored), checked again."""
        given = {k: v for k, v in settings.items() if v is not None}
        unknown = sorted(set(given) - set(CONFIG_NAMES))
        if unknown:
            raise ConfigurationError(f"unknown setting(s) {', '.join(unknown)}")
        spec = dataclasses.replace(self, fixed={**self.fixed, **given})
        spec.runs()
        return spec

    # -- expanding -------------------------------------------------------------------------
    def points(self) -> list[dict]:
        """The values of the varied names at every point of the study (name -> value)."""
        names = list(self.vary)
        if self.kind == "grid":
            return [dict(zip(names, combo))
                    for combo in itertools.product(*(self.vary[n].values for n in names))]
        if self.kind == "monte_carlo":  # sample k is drawn from its own stream: the same
            # machine whatever the number of samples, so a study extended reuses its runs
            out = []
            for k in range(self.samples):
                rng = np.random.default_rng([self.seed, k])
                out.append({n: float(self.vary[n].sample(rng, 1)[0]) for n in names})
            return out
        if self.kind == "sobol":
            X = salib("sample.sobol").sample(self.problem(), self.samples, calc_second_order=False,
                                    seed=self.seed)
            return [{n: float(x) for n, x in zip(names, row)} for row in X]
        return [{k: v for k, v in r.items() if k not in ("name", "controller")}
                for r in self.listed]

    def problem(self) -> dict:
        """SALib's problem dict of a sobol spec."""
        names = list(self.vary)
        return {"num_vars": len(names), "names": names,
                "bounds": [self.vary[n].salib()[1] for n in names],
                "dists": [self.vary[n].salib()[0] for n in names]}

    def runs(self) -> list[Run]:
        """Every run of the study, checked (each controller at each point)."""
        from ..errors import ParameterError
        from ..machine.as_built import plant_parameters
        from ..machine.parameters import default_parameters
        from .task import hinge_seed

        nominal = default_parameters()
        out, seen = [], set()
        for k, point in enumerate(self.points()):
            if self.kind == "list":
                r = self.listed[k]
                controllers = [r.get("controller", self.controllers[0])]
                label = str(r.get("name", f"run{k}"))
            else:
                controllers, label = self.controllers, ""
            for c, n_cal in ((c, n) for c in controllers for n in self.calibrations):
                settings = {n: v for n, v in self.fixed.items()
                            if not n.startswith(("plant.", "drive.", "fault."))}
                if c in self.law_gains:
                    settings["gains"] = dict(self.law_gains[c])
                plant, drive, fault = {}, {}, {}
                for name, value in {**self.fixed, **point}.items():
                    if name == "fault":  # a table of fields, under the fault.<field> ones
                        fault = {**value, **fault}
                    elif name.startswith("fault."):
                        fault[name[6:]] = value  # checked by the config
                    elif name.startswith("drive."):
                        if isinstance(value, bool) or not isinstance(value, numbers.Real) or \
                                not math.isfinite(value):
                            raise ConfigurationError(f"{self.source}: {name} = {value!r} must "
                                                     f"be a finite number")
                        drive[name[6:]] = float(value)
                    elif name.startswith("plant."):
                        if isinstance(value, bool) or not isinstance(value, numbers.Real) or \
                                not math.isfinite(value):
                            raise ConfigurationError(f"{self.source}: {name} = {value!r} must "
                                                     f"be a finite number")
                        plant[name[6:]] = float(value)
                    elif name in point and value != DEFAULT:
                        settings[name] = value
                if drive:
                    settings["drive_params"] = {**(settings.get("drive_params") or {}), **drive}
                if fault:
                    if fault.get("kind") == "feed_surge":  # the bed's: fault.leg not for it
                        fault.pop("leg", None)
                    settings["faults"] = [fault]
                if plant.get("hinge_error") or plant.get("encoder_offset"):
                    # Monte Carlo: every sample its own pattern of offsets; else one pattern,
                    # scaled by the error (grid lines, Sobol' inputs)
                    plant["seed"] = hinge_seed(self.seed, f"sample {k}" if
                                               self.kind == "monte_carlo" else "pattern")
                try:
                    cfg = SimulationConfig(controller=c, **settings)
                    plant_parameters(nominal, plant)
                except (ConfigurationError, ParameterError) as exc:
                    raise ConfigurationError(f"{self.source}: point {_show(point)}: {exc}") from None
                if self.t_from >= cfg.duration:
                    raise ConfigurationError(f"{self.source}: t_from = {self.t_from:g} s leaves "
                                             f"nothing of a {cfg.duration:g} s run to measure")
                values = {n: (None if v == DEFAULT else fault_label(v) if n == "fault"
                              else _compact(v) if isinstance(v, (list, dict)) else v)
                          for n, v in point.items()
                          if n != "gains"}  # a listed run's own gains: its label says them
                run = Run(c, settings, plant, values, label, self.t_from, self.keep_series,
                          calibration=n_cal)
                if run.run_id not in seen:  # a repeated grid value is one run, not two
                    seen.add(run.run_id)
                    out.append(run)
        return out


def _compact(value) -> str:
    """A list or table setting (a bed profile, a setpoint's points) as one short text: a
    table's column holds one kind of value."""
    return json.dumps(value, separators=(",", ":"))


def fault_label(table: dict) -> str:
    """A fault table as the study's table shows it: ``kind`` or ``kind (value)``."""
    return table["kind"] + ("" if "value" not in table else f" ({table['value']:g})")


def _unknown(name: str) -> str:
    """``name`` and the known names closest to it (a short message, not the whole list)."""
    import difflib

    close = difflib.get_close_matches(name, (*STUDY_KEYS, *CONFIG_NAMES, *EXTRA_NAMES), n=3)
    return f"{name!r}" + (f" (did you mean {' or '.join(close)}?)" if close else
                          " (the study keys, settings and plant names are in README, Studies)")


def _show(point: dict) -> str:
    return ", ".join(f"{k} = {v!r}" for k, v in point.items()) or "(fixed settings)"


def _thresholds(value: object, where: str) -> dict:
    """{dof: RMS error threshold [m or rad]} for the Monte Carlo and grid reports."""
    if not isinstance(value, dict):
        raise ConfigurationError(f"{where}: thresholds = {value!r} must be a table "
                                 f"{{ z = 1e-4, ... }} of errors [m, rad]")
    out = {}
    for k, v in value.items():
        if k not in DOFS:
            raise ConfigurationError(f"{where}: thresholds: unknown coordinate {k!r} (choose "
                                     f"from {', '.join(DOFS)})")
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not (math.isfinite(v)
                                                                          and v > 0):
            raise ConfigurationError(f"{where}: thresholds.{k} = {v!r} must be an error > 0")
        out[k] = float(v)
    return out


def _variable(name: str, value: object, kind: str, where: str) -> Variable:
    if name not in CONFIG_NAMES and name not in EXTRA_NAMES:
        raise ConfigurationError(f"{where}: unknown name in [vary]: {_unknown(name)}")
    if kind == "grid":
        if not isinstance(value, list):
            raise ConfigurationError(f"{where}: {name} = {value!r}: a grid takes a list of values")
        if not value:
            raise ConfigurationError(f"{where}: {name} = []: an empty grid has no points")
        if (name in PLANT_NAMES or name in DRIVE_NAMES) and DEFAULT in value:
            raise ConfigurationError(f"{where}: {name}: a plant or drive name has no "
                                     f"{DEFAULT!r} value")
        if name == "fault":  # tables of a fault's fields
            bad = [v for v in value if not isinstance(v, dict) or "kind" not in v]
            if bad:
                raise ConfigurationError(f"{where}: fault: grid values must be tables with a "
                                         f"kind, got {bad[0]!r}")
            return Variable(name, values=tuple(value))
        if name in BOOL_NAMES:  # true or false
            bad = [v for v in value if not isinstance(v, bool)]
            if bad:
                raise ConfigurationError(f"{where}: {name}: grid values must be true or false, "
                                         f"got {bad[0]!r}")
            return Variable(name, values=tuple(value))
        if name in TEXT_NAMES or name == "fault.kind":  # a choice: checked by the config
            bad = [v for v in value if not isinstance(v, str)]
            if bad:
                raise ConfigurationError(f"{where}: {name}: grid values must be names, got "
                                         f"{bad[0]!r}")
            return Variable(name, values=tuple(value))
        bad = [v for v in value if v != DEFAULT and (isinstance(v, bool) or not isinstance(
            v, numbers.Real))]
        if bad:
            raise ConfigurationError(f"{where}: {name}: grid values must be numbers (or "
                                     f"{DEFAULT!r} for the setting's default), got {bad[0]!r}")
        return Variable(name, values=tuple(value))
    if kind in ("monte_carlo", "sobol"):
        if not isinstance(value, dict) or len(value) != 1:
            raise ConfigurationError(f"{where}: {name} = {value!r} must be one distribution: "
                                     f"{{ uniform = [a, b] }} or {{ normal = [mean, std] }}")
        (dist, params), = value.items()
        if dist not in DISTRIBUTIONS:
            raise ConfigurationError(f"{where}: {name}: unknown distribution {dist!r} (choose "
                                     f"from {', '.join(DISTRIBUTIONS)})")
        if not (isinstance(params, list) and len(params) == 2 and all(
                isinstance(x, numbers.Real) and not isinstance(x, bool) and math.isfinite(x)
                for x in params)):
            raise ConfigurationError(f"{where}: {name}: {dist} takes two finite numbers, got "
                                     f"{params!r}")
        a, b = (float(x) for x in params)
        if dist == "uniform" and not a < b:
            raise ConfigurationError(f"{where}: {name}: uniform bounds [{a:g}, {b:g}] must have "
                                     f"a < b")
        if dist == "normal" and not b > 0:
            raise ConfigurationError(f"{where}: {name}: normal standard deviation {b:g} must "
                                     f"be > 0")
        if name in ("plant.hinge_error", "plant.encoder_offset") and (dist == "normal" or a < 0):
            raise ConfigurationError(f"{where}: {name}: a standard deviation is >= 0, so its "
                                     f"draws must be: use uniform = [a, b] with a >= 0 (got "
                                     f"{dist} = [{a:g}, {b:g}])")
        return Variable(name, distribution=dist, parameters=(a, b))
    raise ConfigurationError(f"{where}: kind \"list\" takes no [vary] table")
