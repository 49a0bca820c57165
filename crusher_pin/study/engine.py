"""Carry out a study on Dask: a ``LocalCluster`` on this machine, or any scheduler by address.

Every run is submitted as one Dask task (:func:`crusher_pin.study.task.execute`) under a key
made of its run id. Results are stored the moment they arrive (:mod:`.store`), so Ctrl-C or a
lost worker loses no finished run: Dask re-runs the tasks of a worker that dies, and a second
invocation computes only what is missing.
"""

from __future__ import annotations

import logging
import math
import os
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from distributed import WorkerPlugin

from .. import io
from ..errors import StudyError, StudyInterrupted
from . import store
from .spec import Run, StudySpec

CONNECT_TIMEOUT = 8.0  # [s] to reach a scheduler (an unreachable one is reported within 10 s)
WORKER_TIMEOUT = 60.0  # [s] for a scheduler without workers to get one
RETRIES = 2  # re-runs of a task that raised (a lost worker is handled by the scheduler)
#: the local cluster's worker settings. A run is one long computation in the worker's task
#: thread; the worker's event loop wakes up to tick (every 20 ms), to sample the system (every
#: 500 ms) and to profile the task (every 10 ms), and each wake-up takes the GIL from the run.
#: Measured here: 2 s runs took 0.24-0.34 s in a default worker against 0.21 s outside Dask,
#: and 0.21-0.22 s with these settings.
WORKER_CONFIG = {"distributed.admin.tick.interval": "1s",
                 "distributed.admin.system-monitor.interval": "5s",
                 "distributed.worker.profile.enabled": False}


@dataclass
class Throughput:
    """What a study's computing cost, measured in the run that did it."""

    runs: int = 0  # runs of the spec
    computed: int = 0  # computed now
    reused: int = 0  # found stored
    failed: int = 0  # status "failed" among the spec's runs
    lost: list = field(default_factory=list)  # (run_id, message) of runs that raised
    workers: int = 0  # the most workers connected while the study ran (start or end)
    startup: float = 0.0  # [s] cluster start or connection, and the workers' warm-up
    wall: float = 0.0  # [s] first submission to last result
    compute: float = 0.0  # [s] summed simulation time in the workers
    build: float = 0.0  # [s] summed plant building in the workers
    simulated: float = 0.0  # [s] summed simulated time of the computed runs
    #: (worker process, host, start, end) wall-clock times [s] of every computed run
    timeline: list = field(default_factory=list)
    worker_memory: int = 0  # [bytes] the largest resident set of a worker after the study
    submitted: float = 0.0  # wall-clock time of the first submission [s]
    finished: float = 0.0  # wall-clock time the last result arrived [s]
    saved_breakdown: dict | None = None  # a breakdown read back from study.json
    stale: int = 0  # runs stored in the folder by other code or settings (not reused)

    @classmethod
    def from_dict(cls, d: dict) -> Throughput:
        """The throughput :meth:`as_dict` wrote (without its timeline)."""
        return cls(runs=d["runs"], computed=d["computed"], reused=d["reused"],
                   failed=d["failed"], workers=d["workers"], startup=d["startup_s"],
                   wall=d["wall_s"], compute=d["compute_s"], build=d["build_s"],
                   simulated=d["simulated_s"], worker_memory=d.get("worker_memory_bytes", 0),
                   saved_breakdown=d["breakdown"], stale=d.get("stale", 0))

    @property
    def runs_per_second(self) -> float:
        """Computed runs per wall second."""
        return self.computed / self.wall if self.wall > 0 else math.nan

    @property
    def speed(self) -> float:
        """Simulated seconds per wall second, all workers together."""
        return self.simulated / self.wall if self.wall > 0 else math.nan

    @property
    def overhead(self) -> float:
        """Worker time not spent simulating (scheduling, serialisation, plant building, idle
        workers at the end), as a fraction of the simulation time: workers·wall / compute − 1."""
        return self.workers * self.wall / self.compute - 1 if self.compute > 0 else math.nan

    def breakdown(self) -> dict:
        """Where the workers' time went beyond simulating, as fractions of the simulation
        time: ``gaps`` between consecutive runs on one worker (scheduling, serialisation,
        result transfer), ``build`` (plant models), ``idle`` (workers waiting for the first
        run or after their last while others finish)."""
        if self.saved_breakdown is not None:
            return dict(self.saved_breakdown)
        if not self.timeline or self.compute <= 0:
            return {"gaps": math.nan, "build": math.nan, "idle": math.nan,
                    "task_overhead": math.nan}
        spans: dict = {}
        for pid, host, start, end in self.timeline:
            spans.setdefault((host, pid), []).append((start, end))
        busy = sum(e - s for runs in spans.values() for s, e in runs)
        span = sum(max(e for _, e in runs) - min(s for s, _ in runs) for runs in spans.values())
        gaps = span - busy
        idle = self.workers * (self.finished - self.submitted) - span
        return {"gaps": gaps / self.compute, "build": self.build / self.compute,
                "idle": idle / self.compute,
                "task_overhead": (busy - self.compute - self.build) / self.compute}

    def as_dict(self) -> dict:
        """Plain numbers, for ``study.json``."""
        return {"runs": self.runs, "computed": self.computed, "reused": self.reused,
                "failed": self.failed, "lost": len(self.lost), "workers": self.workers,
                "startup_s": self.startup, "wall_s": self.wall, "compute_s": self.compute,
                "build_s": self.build, "simulated_s": self.simulated,
                "runs_per_s": self.runs_per_second, "simulated_s_per_wall_s": self.speed,
                "overhead": self.overhead, "breakdown": self.breakdown(),
                "worker_memory_bytes": self.worker_memory, "stale": self.stale}


class _Progress:
    """One line on stderr: runs done (of the total), failed, and the time left."""

    def __init__(self, total: int, done: int, enabled: bool, label: str) -> None:
        self.total, self.done, self.failed = total, done, 0
        self.start_done, self.enabled, self.label = done, enabled, label
        self.t0 = time.perf_counter()
        self.tty = sys.stderr.isatty()
        self.last = -1.0

    def update(self, failed: bool) -> None:
        self.done += 1
        self.failed += failed
        now = time.perf_counter()
        final = self.done == self.total
        if not self.enabled or (not final and now - self.last < (0.2 if self.tty else 10.0)):
            return
        self.last = now
        new = self.done - self.start_done
        left = (now - self.t0) / new * (self.total - self.done) if new else math.nan
        frac = self.done / self.total
        bar = "#" * int(24 * frac)
        text = (f"{self.label} [{bar:<24}] {self.done}/{self.total} runs, {self.failed} failed, "
                f"{_clock(left)} left")
        print(("\r" + text + "  ") if self.tty else text, end="" if self.tty and not final
              else "\n", file=sys.stderr, flush=True)


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "--:--"
    m, s = divmod(int(round(seconds)), 60)
    return f"{m // 60}:{m % 60:02d}:{s:02d}" if m >= 60 else f"{m}:{s:02d}"


def default_workers() -> int:
    """The local cluster's worker count: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


class _WarmUp(WorkerPlugin):
    """A Dask worker plugin: load the model once when a worker starts (and on every worker
    that joins later), so no run pays for it."""

    name = "crusher-pin-warm-up"

    def __init__(self, local: bool = False) -> None:
        self.local = local  # a worker of our own LocalCluster (its log is ours to quiet)

    def setup(self, worker) -> None:  # noqa: D102
        import signal
        import threading

        from .task import warm_up

        # Ctrl-C in a terminal reaches the whole process group: the client stops the study
        # and closes the cluster; a worker that took the signal itself would print a
        # traceback first
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        # a local worker's own log is not the user's: a loaded machine's late heartbeat, or the
        # scheduler closing first at the end, is logged by distributed with a traceback; what
        # matters of a worker (a run it lost) reaches the study's result and report instead
        if self.local:
            logging.getLogger("distributed").setLevel(logging.CRITICAL)
        warm_up()


def max_workers() -> int:
    """The most local workers a study may start: four per core, and as many as the
    available memory holds at ~250 MiB a worker."""
    import psutil

    return max(1, min(4 * default_workers(), psutil.virtual_memory().available // (250 << 20)))


def connect(workers: int | None = None, scheduler: str | None = None, quiet: bool = True,
            worker_timeout: float = WORKER_TIMEOUT):
    """A Dask client and what to close after: a new ``LocalCluster`` of ``workers`` processes
    with one thread each, or the scheduler at ``scheduler`` (answer within 10 s, a worker
    within ``worker_timeout`` [s])."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        if workers is not None:
            raise StudyError("give either a worker count (a local cluster) or a scheduler "
                             "address (its cluster's workers), not both")
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise StudyError(f"cannot reach the Dask scheduler at {scheduler!r} within "
                             f"{CONNECT_TIMEOUT:g} s: {first}") from None
        try:
            client.wait_for_workers(1, timeout=worker_timeout)
        except (TimeoutError, OSError):
            client.close()
            raise StudyError(f"the Dask scheduler at {scheduler} has no workers (waited "
                             f"{worker_timeout:g} s)") from None
        return client, [client]
    n = default_workers() if workers is None else workers
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise StudyError(f"workers = {workers!r} must be an integer >= 1")
    limit = max_workers()
    if n > limit:
        raise StudyError(f"workers = {n} is more than this machine can run: at most {limit} "
                         f"({default_workers()} cores × 4, and ~250 MiB of free memory each); "
                         f"a bigger cluster is a scheduler address (--scheduler)")
    import dask

    with dask.config.set(WORKER_CONFIG):  # the nannies hand the config to their workers
        try:
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address="127.0.0.1:0",  # no fixed 8787 to clash over
                                   silence_logs=logging.CRITICAL if quiet else logging.ERROR)
        except RuntimeError as exc:  # a worker process could not start
            raise StudyError(
                f"the local Dask cluster did not start ({exc}); a script that calls "
                f"crusher_pin.study.run must do so under `if __name__ == \"__main__\":` (Dask "
                f"starts its worker processes with spawn, which imports the script "
                f"again)") from None
    client = Client(cluster)
    return client, [client, cluster]


def execute(spec: StudySpec, out: Path, runs: list[Run], todo: list[Run], workers, scheduler,
            progress: bool, worker_timeout: float = WORKER_TIMEOUT) -> tuple[dict, Throughput]:
    """Compute ``todo`` on Dask, storing each result as it arrives; return the new rows and the
    throughput. Raises :class:`StudyInterrupted` on Ctrl-C (after stopping the cluster)."""
    from .task import execute as run_job
    from .task import identity

    tp = Throughput(runs=len(runs), reused=len(runs) - len(todo),
                    stale=store.others(out, {r.run_id for r in runs}))
    rows: dict = {}
    if not todo:
        return rows, tp
    t0 = time.perf_counter()
    client, closing = connect(workers, scheduler, quiet=not progress,
                              worker_timeout=worker_timeout)
    bar, interrupted = None, False
    try:
        if progress:
            print(f"Dask dashboard: {client.dashboard_link}", file=sys.stderr)
        client.register_plugin(_WarmUp(local=scheduler is None), name=_WarmUp.name)
        tp.workers = _connected(client)
        tp.startup = time.perf_counter() - t0
        by_key = {}
        identity()  # the run ids' code and model parts, computed here once
        t1 = time.perf_counter()
        tp.submitted = time.time()
        for r in todo:
            fut = client.submit(run_job, r.job(),
                                key=f"crusher-run-{r.run_id}", retries=RETRIES)
            by_key[fut.key] = (r, fut)
        bar = _Progress(len(runs), tp.reused, progress, spec.name)
        for fut in _completed(client, [f for _, f in by_key.values()], worker_timeout,
                              lambda: (f"{tp.reused + tp.computed} of {len(runs)} runs are "
                                       f"stored in {out}")):
            run, _ = by_key[fut.key]
            try:
                got = fut.result()
            except Exception as exc:  # noqa: BLE001 - a bug or a worker lost too often
                first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
                tp.lost.append((run.run_id, f"{type(exc).__name__}: {first}"))
                bar.update(True)
                continue
            row = got["row"]
            tp.timeline.append(tuple(got["timing"]))
            store.store(out, run, row, got["result"])
            rows[run.run_id] = row
            tp.computed += 1
            tp.compute += row["wall_time"]
            tp.build += row["build_time"]
            if row["status"] == "ok":
                tp.simulated += row["duration"]
            bar.update(row["status"] != "ok")
            fut.release()
        tp.wall = time.perf_counter() - t1
        tp.finished = time.time()
        # a worker may join a scheduler after the study started (only one is waited for);
        # one that died and was restarted is one worker, not two: count the most that served
        # at the same time
        tp.workers = max(tp.workers, _concurrent(tp.timeline), _connected(client))
        try:
            tp.worker_memory = max(client.run(_resident).values(), default=0)
        except Exception:  # noqa: BLE001 - a worker gone by now: no reading
            tp.worker_memory = 0
    except KeyboardInterrupt:
        interrupted = True
        # what a rerun will reuse, read from the store: Ctrl-C may land between a run's file
        # being written and its count (a loaded machine showed "1 of 16" beside two files)
        done = len(store.stored(out, runs, spec.keep_series))
        raise StudyInterrupted(f"interrupted: {done} of {len(runs)} runs are stored in {out}; "
                               f"run the same study again to compute the rest") from None
    finally:
        _close(closing, interrupted)
    return rows, tp


def _close(closing: list, interrupted: bool) -> None:
    """Close the client and the cluster without a word from distributed: a heartbeat that
    finds the scheduler gone, or a connection refused while the workers stop, is logged with
    a traceback on a loaded machine, and says nothing the study's own output does not."""
    log = logging.getLogger("distributed")
    level = log.level
    log.setLevel(logging.CRITICAL)
    try:
        with warnings.catch_warnings():
            if interrupted:
                warnings.simplefilter("ignore")
            for c in closing:
                try:
                    c.close()
                except (Exception, KeyboardInterrupt):  # noqa: BLE001, S110 - going away anyway
                    pass
    finally:
        if not interrupted:  # after Ctrl-C the process is ending: its one line is said
            log.setLevel(level)


POLL = 2.0  # [s] how often a study that waits for results looks at its cluster


def _completed(client, futures: list, worker_timeout: float, stored):
    """The futures as they complete; a :class:`StudyError` when the cluster has had no
    worker for ``worker_timeout`` [s] (``stored()`` says what is kept)."""
    from distributed import wait

    pending, alone = set(futures), None
    while pending:
        try:
            done, pending = wait(pending, timeout=POLL, return_when="FIRST_COMPLETED")
        except TimeoutError:
            done = set()
        yield from done
        if done or not pending:
            alone = None
            continue
        if _connected(client) > 0:
            alone = None
        elif alone is None:
            alone = time.perf_counter()
        elif time.perf_counter() - alone > worker_timeout:
            raise StudyError(f"the cluster has had no worker for {worker_timeout:g} s: "
                             f"{stored()}; run the same study again when it has workers")


def _concurrent(timeline: list) -> int:
    """The most worker processes serving at once: each process's span from its first run's
    start to its last run's end, overlapped."""
    spans: dict = {}
    for pid, host, start, end in timeline:
        lo, hi = spans.get((host, pid), (start, end))
        spans[(host, pid)] = (min(lo, start), max(hi, end))
    events = sorted([(lo, 1) for lo, _ in spans.values()] + [(hi, -1) for _, hi in spans.values()])
    best = now = 0
    for _, step in events:
        now += step
        best = max(best, now)
    return best


def _connected(client) -> int:
    """How many workers the client's scheduler has now (0 if it cannot say)."""
    try:
        return len(client.scheduler_info(n_workers=-1)["workers"])
    except Exception:  # noqa: BLE001 - a scheduler going away: no reading
        return 0


def _resident() -> int:
    """The calling process's resident memory [bytes] (run on each worker)."""
    import psutil

    return int(psutil.Process().memory_info().rss)


def computed_by(out: Path, spec: StudySpec) -> Throughput | None:
    """The throughput of the last invocation that computed runs of this study in ``out``, as
    ``study.json`` recorded it (None if there is none)."""
    import json

    try:
        d = json.loads((out / "study.json").read_text())
        if d["name"] != spec.name or d["kind"] != spec.kind:
            return None
        return Throughput.from_dict(d["computed_by"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def write_summary(out: Path, spec: StudySpec, tp: Throughput, by: Throughput) -> Path:
    """``DIR/study.json``: the spec's identity, the throughput of this invocation and of the
    last one that computed runs (the report quotes that one)."""
    return io.write_json(out / "study.json", {"name": spec.name, "kind": spec.kind,
                                              "source": spec.source, "throughput": tp.as_dict(),
                                              "computed_by": by.as_dict()})
