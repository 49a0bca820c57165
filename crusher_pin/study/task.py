"""What a worker does with one run: build (or take from its cache) the plant, simulate, and
return a row of metrics.

Everything here runs in a Dask worker process. The nominal crusher is loaded once per
process (:func:`nominal`); a perturbed plant is built in memory from its parameters
(:func:`plant_parameters`, ~4 ms) and the last few are kept, so runs that share a plant
(the controllers at one point) build it once.
"""

from __future__ import annotations

import hashlib
import os
import socket
import time
from collections import OrderedDict
from functools import lru_cache
from pathlib import Path

import numpy as np

from .._version import __version__
from ..calibration import calibrate
from ..errors import CrusherError, StudyError
from ..machine.as_built import plant_parameters
from ..machine.parameters import DEFAULT_PARAMETER_FILE
from .names import BED_METRICS, DOFS, DRIVE_METRICS, FAULT_METRICS

#: the energy figures of a run (SimulationResult.cycle_energy) kept in its row [J, W]
ENERGY = ("energy_per_cycle", "material_work_per_cycle", "mean_power")

_PLANTS: OrderedDict = OrderedDict()
_PLANT_CACHE = 8


@lru_cache(maxsize=1)
def model_digest() -> str:
    """12 hex digits of the SHA-256 of the parameter file: part of every run's identity, so
    runs stored under another set of parameters are not taken for this one's."""
    return hashlib.sha256(DEFAULT_PARAMETER_FILE.read_bytes()).hexdigest()[:12]


#: modules that present or orchestrate and never change a row: not in the code digest (a new
#: report, CLI option or scheduler tweak does not make every stored run stale)
#: (paths below crusher_pin/; a trailing "/" is a whole sub-package)
NOT_IN_ROWS = ("__init__.py", "__main__.py", "cli.py", "urdf.py", "view/", "reports/",
               "machine/mjcf.py", "machine/drake.py", "machine/robot.py", "sim/mujoco_plant.py",
               "sim/drake_plant.py", "study/__init__.py",
               "study/engine.py", "study/report.py", "study/spec.py", "study/store.py")


def _in_rows(rel: str) -> bool:
    """Whether the source file at ``rel`` (below crusher_pin/) can change a row."""
    return rel not in NOT_IN_ROWS and not rel.startswith(
        tuple(n for n in NOT_IN_ROWS if n.endswith("/")))


@lru_cache(maxsize=1)
def code_digest() -> str:
    """12 hex digits of the SHA-256 of the package's version and of every source file that
    computes a row (``crusher_pin/**/*.py`` but :data:`NOT_IN_ROWS`, and the compiled twins'
    C sources): part of every run's identity, so rows computed by other code are not
    reused."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256(__version__.encode())
    for path in sorted(p for p in root.rglob("*") if p.suffix in (".py", ".c", ".h")
                       and "__pycache__" not in p.parts
                       and _in_rows(p.relative_to(root).as_posix())):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:12]


def identity() -> dict:
    """What a row depends on besides its settings: the package version, the code and the
    parameter file (digests)."""
    return {"version": __version__, "code": code_digest(), "model": model_digest()}


@lru_cache(maxsize=1)
def nominal():
    """The repository's crusher, loaded once per process (no visuals)."""
    from ..machine.model import load

    return load(with_visuals=False)


def hinge_seed(study_seed: int, what: object) -> int:
    """The seed of a hinge-error draw: a function of the study's seed and ``what`` (the error's
    value, or a Monte Carlo sample's index), so a run stays a pure function of its settings
    and the controllers at one point see the same machine."""
    digest = hashlib.sha256(f"{int(study_seed)}:{what!r}".encode()).digest()
    return int.from_bytes(digest[:8], "little")


def plant(settings: dict):
    """The crusher of a run's ``plant`` settings: the cached nominal one, or one built in
    memory (the last few kept)."""
    c = nominal()
    if not settings:
        return c
    key = repr(sorted(settings.items()))
    if key not in _PLANTS:
        from ..machine.model import build

        _PLANTS[key] = build(plant_parameters(c.params, settings))
        while len(_PLANTS) > _PLANT_CACHE:
            _PLANTS.popitem(last=False)
    _PLANTS.move_to_end(key)
    return _PLANTS[key]


def execute(job: dict) -> dict:
    """Run one study job and return its row (and, with ``keep_series``, its result).

    ``job``: ``run_id``, ``controller``, ``settings`` (SimulationConfig fields), ``plant``
    (``plant.`` settings without the prefix), ``t_from`` [s], ``keep_series``. A run the
    machine cannot do (it leaves the workspace, diverges, a plant that cannot exist) comes
    back with ``status = "failed"`` and the one-line message; anything else is a bug and is
    raised.
    """
    from ..sim.simulation import simulate

    wanted, mine = job.get("identity"), identity()
    if wanted is not None and wanted != mine:  # a worker on other code: refuse, do not guess
        raise StudyError(f"this worker runs crusher-pin {mine['version']} (code {mine['code']}, "
                         f"parameters {mine['model']}) but the study was made by "
                         f"{wanted['version']} (code {wanted['code']}, parameters "
                         f"{wanted['model']}): install the same version on every worker")
    row: dict = {"run_id": job["run_id"], "status": "ok", "message": ""}
    started = time.time()
    out: dict = {"row": row, "result": None, "timing": None}
    t0 = time.perf_counter()
    try:
        c = plant(job["plant"])
        believed = nominal().params
        if job.get("calibration"):  # the controller on what a campaign identified on c
            believed = calibrate(c.params, believed, poses=int(job["calibration"]),
                                 seed=int(job["plant"].get("seed", 0))).calibration.params
        t1 = time.perf_counter()
        r = simulate(job["controller"], crusher=c, model_params=believed, **job["settings"])
    except CrusherError as exc:
        row.update(status="failed", message=str(exc).splitlines()[0] if str(exc) else
                   type(exc).__name__, build_time=0.0, wall_time=time.perf_counter() - t0)
        for d in DOFS:
            row[f"rms_{d}"] = row[f"max_{d}"] = float("nan")
        row.update(peak_force=float("nan"), loop_drift=float("nan"), steps=0, duration=0.0,
                   css_rms=float("nan"), css_max=float("nan"),
                   **{k: float("nan") for k in (*ENERGY, *DRIVE_METRICS, *FAULT_METRICS,
                                                *BED_METRICS)})
        out["timing"] = (os.getpid(), socket.gethostname(), started, time.time())
        return out
    t2 = time.perf_counter()
    m = r.metrics(job["t_from"])
    for d in DOFS:
        row[f"rms_{d}"], row[f"max_{d}"] = m[d]["rms"], m[d]["max"]
    e = m["energy"] or {}
    row.update({k: float(e.get(k, float("nan"))) for k in ENERGY})
    css = m.get("css") or {}  # the closed-side setting's deviation (runs with a bed) [m]
    row.update(css_rms=float(css.get("rms", float("nan"))),
               css_max=float(css.get("max", float("nan"))))
    row.update(drive_figures(m.get("drive") or {}))
    row.update(fault_figures(r))
    row.update(bed_figures(r, job["t_from"]))
    row.update(peak_force=max(abs(f) for f in m["force_range"]),  # over t >= t_from
               loop_drift=m["max_loop_drift"], steps=int(r.meta["steps"]),
               duration=float(r.t[-1]),
               build_time=t1 - t0, wall_time=t2 - t1)
    if job.get("keep_series"):
        out["result"] = r
    out["timing"] = (os.getpid(), socket.gethostname(), started, time.time())  # not in the row:
    return out  # a row is a pure function of the run's settings


def fault_figures(r) -> dict:
    """The row's :data:`~.names.FAULT_METRICS` of result ``r``."""
    nan = float("nan")
    ev = [e for e in r.events if e["kind"] != "false_alarm"]
    first = ev[0] if ev else None
    p = r.meta
    lo, hi = float(r.leg_lengths.min()), float(r.leg_lengths.max())
    stroke = r.meta.get("stroke")
    margin = nan if stroke is None else min(lo - stroke[0], stroke[1] - hi)
    ended = p.get("ended")
    return {"detected_after": nan if first is None or first.get("detected_at") is None
            else float(first["detected_at"] - first["time"]),
            "false_alarms": float(sum(e["kind"] == "false_alarm" for e in r.events)),
            "ended_at": nan if not ended else float(ended["time"]),
            "stroke_margin": float(margin),
            "css_min": nan if r.css is None else float(r.css[:, 0].min())}


def bed_figures(r, t_from: float) -> dict:
    """The row's :data:`~.names.BED_METRICS` of result ``r`` over t >= ``t_from``."""
    nan = float("nan")
    if r.bed_factor is None:
        return dict.fromkeys(BED_METRICS, nan)
    m = r.metrics(t_from)["bed_factor"]
    sel = r.t >= t_from - 1e-12
    off = np.abs(r.bed_factor[sel, 1] / r.bed_factor[sel, 0] - 1.0) > 0.05
    return {"bed_error_rms": m["rms_error"], "bed_error_max": m["max_error"],
            "bed_error_last": float(r.t[sel][off][-1]) if off.any() else nan}


def drive_figures(states: dict) -> dict:
    """The row's :data:`~.names.DRIVE_METRICS` from ``metrics()["drive"]`` (the drive states'
    ranges over the window)."""
    nan = float("nan")
    p = [states[k] for k in ("pressure_a_pa", "pressure_b_pa") if k in states]
    return {"pressure_min": min(v["min"] for v in p) if p else nan,
            "pressure_max": max(v["max"] for v in p) if p else nan,
            "spool_peak": max(abs(states["spool"]["min"]), abs(states["spool"]["max"]))
            if "spool" in states else nan,
            "current_peak": max(abs(states["current_a"]["min"]), abs(states["current_a"]["max"]))
            if "current_a" in states else nan}


def warm_up() -> str:
    """Import and load everything a run needs (called once per worker when it starts)."""
    import crusher_pin.sim.simulation  # noqa: F401

    nominal()
    return code_digest()
