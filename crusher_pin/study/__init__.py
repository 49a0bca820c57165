"""Studies: many closed-loop runs on Dask — grids, Monte Carlo, Sobol' sensitivity, lists.

``run(spec, out)`` expands a spec (:mod:`.spec`) into runs, computes those not yet stored in
``out`` on a Dask cluster (a ``LocalCluster`` of ``workers`` processes by default, or the
scheduler at ``scheduler``), stores each the moment it finishes (:mod:`.store`), then writes
``runs.parquet``, ``report.md`` and figures (:mod:`.report`). The same as
``crusher-pin study SPEC --out DIR [--workers N] [--scheduler ADDRESS]``.

The shipped studies (:data:`SHIPPED`, files in ``crusher_pin/data/studies/``) are named by
their file stem: ``crusher-pin study disturbance_grid --out DIR``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .. import io
from ..errors import ConfigurationError, StudyError
from .spec import PLANT_NAMES, StudySpec

STUDY_DIR = Path(__file__).resolve().parent.parent / "data" / "studies"
#: the studies shipped with the package: name -> spec file
SHIPPED = {p.stem: p for p in sorted(STUDY_DIR.glob("*.toml"))}

__all__ = ["PLANT_NAMES", "SHIPPED", "StudyResult", "StudySpec", "load_spec", "run"]


@dataclass
class StudyResult:
    """What :func:`run` produced: the table (pandas), the folder, the spec, the throughput
    (:class:`~crusher_pin.study.engine.Throughput`) and the report's files."""

    table: object
    out: Path
    spec: StudySpec
    throughput: object
    files: list

    @property
    def failed(self) -> int:
        """Runs with status ``failed``."""
        return int((self.table["status"] != "ok").sum()) if len(self.table) else 0


#: the reports beyond the table's a spec's ``report`` may name, as (module, function): found
#: when a study asks for one, so the study engine does not import the modules built on it
#: (the paper's figures, the crushing case). A writer takes (out, spec, runs, frame) and
#: returns the paths it wrote.
REPORT_WRITERS = {"paper": ("crusher_pin.reports.paper", "paper_report"),
                  "crushing": ("crusher_pin.reports.crushing", "crushing_report")}


def report_writer(name: str):
    """The report writer a spec's ``report = name`` asks for (see :data:`REPORT_WRITERS`)."""
    import importlib

    module, function = REPORT_WRITERS[name]
    return getattr(importlib.import_module(module), function)


def load_spec(spec: str | Path | dict | StudySpec) -> StudySpec:
    """A checked spec from a file, the name of a shipped study, a dict or a spec."""
    if isinstance(spec, StudySpec):
        return spec
    if isinstance(spec, dict):
        return StudySpec.from_dict(spec)
    if not isinstance(spec, (str, Path)):
        raise ConfigurationError(f"spec = {spec!r}: give a .toml file, a shipped study's name, "
                                 f"a dict of its tables or a StudySpec")
    path = Path(spec)
    if path.is_file() or path.suffix == ".toml" or path.parent != Path("."):
        return StudySpec.from_toml(path)
    if str(spec) in SHIPPED:  # named by where it lives in the repository, not on this disk
        loaded = StudySpec.from_toml(SHIPPED[str(spec)])
        loaded.source = f"crusher_pin/data/studies/{spec}.toml"
        return loaded
    raise ConfigurationError(f"study spec not found: {spec} (a .toml file, or a shipped study: "
                             f"{', '.join(SHIPPED)})")


def run(spec: str | Path | dict | StudySpec, out: str | Path, workers: int | None = None,
        scheduler: str | None = None, progress: bool = True,
        worker_timeout: float | None = None) -> StudyResult:
    """Carry out a study and write its results into ``out`` (see the module docstring).

    Runs stored in ``out`` by an earlier invocation are not computed again when their id
    matches: the id names every setting the row depends on (canonical: ``3`` is ``3.0``, a
    default given explicitly is the default) and the package's version, code and parameter
    file, so a row computed by other code or for other settings is computed again. A cluster
    with no worker for ``worker_timeout`` [s] (default 60) ends the study with what is
    stored. A run the machine
    cannot do is recorded with ``status = "failed"``; runs that could not be computed at all
    (a task that raised, a worker lost too often) raise :class:`StudyError` after the rest is
    stored and reported.
    """
    from . import engine, report, store

    spec = load_spec(spec)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise StudyError(f"workers = {workers!r} must be an integer >= 1")
    if worker_timeout is None:
        worker_timeout = engine.WORKER_TIMEOUT
    if isinstance(worker_timeout, bool) or not isinstance(worker_timeout, (int, float)) or not (
            0 < worker_timeout <= 86400):
        raise StudyError(f"worker_timeout = {worker_timeout!r} must be a time in (0, 86400] s")
    existed = Path(out).exists()
    out = io.output_folder(out)
    runs = spec.runs()
    rows = store.stored(out, runs, spec.keep_series)
    todo = [r for r in runs if r.run_id not in rows]
    if progress:
        import sys

        stale = store.others(out, {r.run_id for r in runs})
        print(f"{spec.name}: {len(runs)} runs, {len(runs) - len(todo)} already stored in {out}"
              + (f" ({stale} stored by other code or settings are not reused)" if stale else ""),
              file=sys.stderr)
    earlier = engine.computed_by(out, spec)
    try:
        new, tp = engine.execute(spec, out, runs, todo, workers, scheduler, progress,
                                 float(worker_timeout))
    except StudyError:
        if not existed and out.is_dir() and not any(out.iterdir()):
            out.rmdir()  # a cluster that could not be reached leaves no empty folder behind
        raise
    rows.update(new)
    frame = store.table(spec, runs, rows)
    tp.failed = int((frame["status"] != "ok").sum()) if len(frame) else 0
    by = tp if tp.computed or earlier is None else earlier  # the report quotes who computed
    files = [store.write_table(out, frame)]
    files += report.write(out, spec, frame, by, reused_now=not tp.computed)
    if spec.report in REPORT_WRITERS and not tp.lost:
        files += report_writer(spec.report)(out, spec, runs, frame)
    files.append(engine.write_summary(out, spec, tp, by))
    if tp.lost:
        run_id, message = tp.lost[0]
        raise StudyError(f"{len(tp.lost)} of {len(runs)} runs could not be computed (first: "
                         f"{run_id}: {message}); the other runs are stored and reported in "
                         f"{out}; run the study again to retry")
    return StudyResult(frame, out, spec, tp, files)
