"""The one closed loop: a run's parts (:class:`~crusher_pin.sim.setup.RunParts`) on any plant
(:mod:`crusher_pin.sim.plants`), written once.

Every output interval dt the loop advances the plant — under the continuous law, or under the
digital controller's held forces with its samples between (sensor, estimator, law, delay line,
actuators: :mod:`crusher_pin.control.chain`) — checks the state (:meth:`Recorder.check`: finite,
the loops' drift, the strokes) and, every ``record_every``-th interval, records the plant's
named outputs. Where the engine can (``plant.caps``), it takes many output instants in one call
(a continuous run in the compiled engine) or runs the digital chain inside its own steps; the
numbers are the same either way, to the bit (tests/test_engine.py, test_compiled_chain.py).
"""

from __future__ import annotations

import time

import numpy as np

from ..errors import ControllerError, ConvergenceError, CrusherError, WorkspaceError
from .plants.base import PlantStatus, check_schedule
from .progress import Progress
from .recorder import Recorder
from .result import SimulationResult

#: output steps a batching plant takes in one call (their checks and records on arrays)
OUTPUT_CHUNK = 250


def _failed(t: float, dt: float, exc: Exception) -> CrusherError:
    return CrusherError(f"the simulation failed between t = {t:.4g} s and {t + dt:.4g} s: {exc}")


def _read(plant, digital, t: float, encoders: bool) -> None:
    """A sample instant: the digital controller reads the plant."""
    X, Xd, legs = plant.sense(encoders)
    digital.sample(t, X, Xd, legs)


def _stopped(digital) -> bool:
    """Whether a supervisor has detected a fault: a run that fails after it ends there, its
    end recorded (``meta["ended"]``), rather than raising."""
    sup = None if digital is None else digital.supervisor
    return sup is not None and any(d["class"] in ("encoder", "leg") for d in sup.detections)


def run(plant, parts, progress: bool = False) -> SimulationResult:
    """Run ``parts`` on ``plant`` and return the :class:`SimulationResult` (its metadata names
    the engine; see the module docstring)."""
    cfg, digital = parts.cfg, parts.digital
    n, dt = cfg.steps, cfg.dt
    sampled = digital is not None
    sub = 1 if not sampled else cfg.samples_per_step  # samples per output step
    every = 1 if not sampled else cfg.steps_per_sample  # output sub-intervals per sample
    encoders = cfg.sensing == "encoders"
    check_schedule(plant.caps, cfg)
    rec = Recorder(cfg, parts.crusher, sampled)
    rec.profile = getattr(parts.load, "profile", None)
    rec.wear = getattr(parts.load, "wear", None)
    plant.bind(parts.law, parts.trajectory, parts.load)
    plant.reset(0.0, parts.X0, parts.V0)
    bar = Progress(n, parts.label, progress)
    t0 = time.perf_counter()
    chain = False
    if sampled:
        digital.reset(parts.X0, parts.V0, hold=cfg.soft_start > 0)
        _read(plant, digital, 0.0, encoders)
        plant.hold(digital, min(1.0 / cfg.control_rate, dt))
        chain = plant.attach(digital, every)
    rec.record(0, plant.outputs(0.0), 0.0, digital)
    if not sampled:
        plant.start()
    k0, last, ended = 0, 0, None
    try:
        if not sampled and plant.batches and OUTPUT_CHUNK > 0:
            chunk = min(OUTPUT_CHUNK, bar.every) if bar.enabled else OUTPUT_CHUNK
            while k0 < n:  # chunks of output steps, one call each
                k1 = min(n, k0 + chunk)
                _batch(rec, plant.advance_many(np.arange(k0, k1) * dt + dt), k0, dt, bar)
                k0 = k1
        for k in range(k0, n):
            t = k * dt
            try:
                if not sampled:
                    plant.advance(t + dt, t)
                elif chain:  # pieces and samples of this interval in one call
                    plant.advance_sampled(t, dt / sub, sub)
                else:
                    h = dt / sub
                    for j in range(sub):
                        tj = t + j * h
                        plant.advance(tj + h, tj)
                        if (k * sub + j + 1) % every == 0:
                            _read(plant, digital, t + (j + 1) * h, encoders)
                            plant.sampled()
            except (np.linalg.LinAlgError, FloatingPointError, CrusherError) as exc:
                if _stopped(digital):  # after a detected fault: the run's recorded end
                    ended = {"time": t, "why": str(exc)}
                    break
                if isinstance(exc, (WorkspaceError, ControllerError)):  # they name their time
                    raise
                raise _failed(t, dt, exc) from None
            st = plant.status()
            tk = (k + 1) * dt
            parts.after_interval(tk, dt, plant)
            try:
                rec.check(tk, st)
            except CrusherError as exc:
                if not _stopped(digital):
                    raise
                ended = {"time": tk, "why": str(exc)}
                break
            if (k + 1) % cfg.record_every == 0:
                rec.record((k + 1) // cfg.record_every, plant.outputs(tk), st.drift, digital)
                last = (k + 1) // cfg.record_every
            bar.update(k + 1)
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    meta = parts.meta()
    meta.update(engine=plant.caps.engine, wall_time=wall, **plant.statistics(), **parts.record(),
                ended=ended)
    if ended is not None:  # the rows recorded before the end
        rec.truncate(last + 1)
    if sampled:
        engine_chain = meta.pop("engine_chain", False)
        meta.update(control_samples=digital.samples,
                    # the digital chain's code: its compiled step, the compiled engine's own
                    # (exact-state laws without an observer), or the Python reference
                    chain=("compiled" if digital.compiled is not None
                           else "engine" if engine_chain else "python"),
                    # who ran the samples: the engine inside its own calls, or the loop
                    sampled_by="engine" if chain else "python",
                    kinematics_iterations_max=(digital.compiled.max_iterations
                                               if digital.compiled is not None else None),
                    observer_bandwidth_used=(digital.observer.omega_o
                                             if digital.observer is not None else None))
    else:
        meta.pop("engine_chain", None)
        meta.update(control_samples=None, chain=None, sampled_by=None,
                    kinematics_iterations_max=None, observer_bandwidth_used=None)
    return rec.result(parts.trajectory, meta, parts.bed, cfg.backend)


def _batch(rec: Recorder, b, k: int, dt: float, bar) -> None:
    """Output steps k, k + 1, ... of a batch as the loop takes them one at a time: the same
    checks in the same order and the same records, the work on whole arrays."""
    rows = len(b.legs) - (b.failure is not None)  # the failing row raised before its checks
    bad = rec.first_bad(b.legs[:rows], b.drift[:rows], b.finite[:rows])
    end = rows if bad is None else bad
    ks = k + np.arange(end)
    keep = np.flatnonzero((ks + 1) % rec.cfg.record_every == 0)
    if keep.size:
        rec.record_many((ks[keep] + 1) // rec.cfg.record_every, b.outputs(keep), b.drift[keep],
                        (ks[keep] + 1) * dt)
    bar.update(k + end)
    if bad is not None:
        rec.check((k + end + 1) * dt, PlantStatus(b.legs[end], float(b.drift[end]),
                                                  bool(b.finite[end])))
    if b.failure is not None:
        t = (k + rows) * dt
        if isinstance(b.failure, ConvergenceError):
            raise _failed(t, dt, b.failure) from None
        raise b.failure


__all__ = ["OUTPUT_CHUNK", "run"]
