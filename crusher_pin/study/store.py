"""A study's folder: one file per finished run, and the table made from them.

Layout of ``DIR``::

    runs/<run_id>.json     one finished run: its settings and its row (written atomically,
                           the moment its result arrives)
    series/<run_id>.npz    its time series, when the spec keeps them (+ .csv, manifest);
                           written before the row, so a stored row always has its series
    runs.parquet           the table of the spec's runs, in the spec's order
    report.md, *.png       the report (see :mod:`crusher_pin.study.report`)

A run is identified by a hash of its settings, so a second invocation of the same spec finds
what is done and computes only what is missing, and no run is in the table twice.
"""

from __future__ import annotations

import json
from pathlib import Path

from .. import io
from ..errors import ResultError
from ..sim.config import SimulationConfig
from .names import BED_METRICS, DRIVE_METRICS, FAULT_METRICS
from .spec import DOFS, Run, StudySpec

#: the table's metric columns, after the run's identity and varied names
METRICS = (*(f"rms_{d}" for d in DOFS), *(f"max_{d}" for d in DOFS), "peak_force", "loop_drift",
           "css_rms", "css_max", "energy_per_cycle", "material_work_per_cycle", "mean_power",
           *DRIVE_METRICS, *FAULT_METRICS, *BED_METRICS, "steps", "build_time", "wall_time")


def run_path(out: Path, run_id: str) -> Path:
    """Where a finished run's row is kept."""
    return out / "runs" / f"{run_id}.json"


def series_path(out: Path, run_id: str) -> Path:
    """Where a kept time series is stored."""
    return out / "series" / f"{run_id}.npz"


def stored(out: Path, runs: list[Run], keep_series: bool) -> dict[str, dict]:
    """The rows of ``runs`` already in ``out`` (run_id -> row). A row whose file cannot be read,
    or, when series are kept, whose series set is not whole, counts as missing."""
    from ..sim.result import SimulationResult

    done = {}
    for r in runs:
        path = run_path(out, r.run_id)
        if not path.is_file():
            continue
        try:
            row = json.loads(path.read_text())["row"]
        except (OSError, ValueError, KeyError, TypeError):
            continue
        if keep_series and row.get("status") == "ok":
            try:
                SimulationResult.load(series_path(out, r.run_id))
            except ResultError:
                continue
        done[r.run_id] = row
    return done


def others(out: Path, ids: set) -> int:
    """How many runs stored in ``out`` are none of ``ids`` (other settings, or rows computed
    by other code: their ids name the code)."""
    folder = out / "runs"
    if not folder.is_dir():
        return 0
    return sum(1 for p in folder.glob("*.json") if not p.name.startswith(".")
               and p.stem not in ids)


def store(out: Path, run: Run, row: dict, result=None) -> None:
    """Keep one finished run: its series first (if any), then its row."""
    if result is not None:
        result.save(series_path(out, run.run_id))
    io.write_json(run_path(out, run.run_id), {
        "run": {"controller": run.controller, "settings": run.settings, "plant": run.plant,
                "values": run.values, "label": run.label, "calibration": run.calibration},
        "row": row})


def table(spec: StudySpec, runs: list[Run], rows: dict[str, dict]):
    """A pandas DataFrame, one row per run of ``runs`` that has a row, in the spec's order."""
    import pandas as pd

    names = list(dict.fromkeys(n for r in runs for n in r.values if n not in ("scenario",
                                                                            "controller")))
    records = []
    for r in runs:
        row = rows.get(r.run_id)
        if row is None:
            continue
        rec = {"run_id": r.run_id}
        if spec.kind == "list":
            rec["label"] = r.label
        rec["controller"] = r.arm
        rec["scenario"] = SimulationConfig(controller=r.controller, **r.settings).scenario
        rec.update({n: r.values.get(n) for n in names})
        rec["status"], rec["message"] = row["status"], row.get("message", "")
        rec.update({k: row.get(k) for k in METRICS})
        if spec.keep_series:
            rec["series"] = (str(series_path(Path("."), r.run_id)) if row["status"] == "ok"
                             else "")
        records.append(rec)
    frame = pd.DataFrame.from_records(records)
    if "steps" in frame:
        frame["steps"] = frame["steps"].astype("int64")
    return frame


def write_table(out: Path, frame) -> Path:
    """``DIR/runs.parquet``, atomically."""
    return io.write_with(out / "runs.parquet", lambda tmp: frame.to_parquet(tmp, index=False))
