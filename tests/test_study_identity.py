"""A study's second run: run ids that name everything a row depends on (canonical settings,
t_from, the code), Monte Carlo samples that extend, a cluster without workers that ends,
and limits checked before any work."""

from __future__ import annotations

import time

import pytest

from crusher_pin.cli import main
from crusher_pin.errors import ConfigurationError, StudyError
from crusher_pin.study import task
from crusher_pin.study.spec import MAX_SAMPLES, StudySpec


def ids(study: dict, vary: dict | None = None) -> list[str]:
    raw = {"study": {"kind": "grid", "controllers": ["robust"], **study},
           "vary": vary or {"disturbance_amplitude": [1.0]}}
    return [r.run_id for r in StudySpec.from_dict(raw).runs()]


def test_t_from_and_kept_series_are_part_of_the_id():
    base = ids({"duration": 3.0})
    assert ids({"duration": 3.0, "t_from": 2.0}) != base
    assert ids({"duration": 3.0, "keep_series": True}) != base


def test_equal_settings_written_differently_are_one_run():
    base = ids({"duration": 3.0})
    assert ids({"duration": 3}) == base  # 3 and 3.0
    assert ids({"duration": 3.0, "dt": 0.005}) == base  # an explicit default
    assert ids({"duration": 3.0, "tolerance": 1e-7}) == base  # the default tolerance
    assert ids({"duration": 3.0}, {"disturbance_amplitude": [1.0], "control_rate": ["default"]}
               ) == base  # "default" is the setting's default
    assert ids({"duration": 3.0, "dt": 0.0025}) != base


def test_a_row_from_other_code_is_not_reused(monkeypatch):
    base = ids({"duration": 3.0})
    mine = task.identity()
    monkeypatch.setattr(task, "identity", lambda: {**mine, "code": "0" * 12})
    assert ids({"duration": 3.0}) != base
    # a worker on other code refuses the job instead of computing a row for it
    run = StudySpec.from_dict({"study": {"kind": "grid", "duration": 3.0},
                               "vary": {"disturbance_amplitude": [1.0]}}).runs()[0]
    job = {**run.job(), "identity": {**mine, "version": "0.0.0"}}
    monkeypatch.undo()
    with pytest.raises(StudyError, match="install the same version on every worker"):
        task.execute(job)


def test_the_code_digest_covers_what_computes_a_row(tmp_path, monkeypatch):
    # the digest of a copy of the package moves with the engine's code, not with a report's
    import shutil
    from pathlib import Path

    src = Path(task.__file__).resolve().parents[1]
    copy = tmp_path / "crusher_pin"
    shutil.copytree(src, copy, ignore=shutil.ignore_patterns("__pycache__", "*.so"))

    def digest_of(root):
        monkeypatch.setattr(task, "__file__", str(root / "study" / "task.py"))
        task.code_digest.cache_clear()
        try:
            return task.code_digest()
        finally:
            monkeypatch.undo()
            task.code_digest.cache_clear()

    base = digest_of(copy)
    assert base == task.code_digest()
    (copy / "study" / "report.py").write_text("# a new report\n")
    assert digest_of(copy) == base
    (copy / "reports" / "paper.py").write_text("# the paper's report rewritten\n")
    assert digest_of(copy) == base
    with open(copy / "sim" / "closed_loop.py", "a") as fh:
        fh.write("\n# a change in the engine\n")
    assert digest_of(copy) != base


def test_a_monte_carlo_study_extended_reuses_its_samples():
    def mc(n):
        raw = {"study": {"kind": "monte_carlo", "samples": n, "seed": 3, "duration": 2.0},
               "vary": {"plant.mantle_mass_factor": {"uniform": [0.9, 1.1]},
                        "plant.hinge_error": {"uniform": [0.0, 2e-4]}}}
        return [r.run_id for r in StudySpec.from_dict(raw).runs()]

    small, large = mc(5), mc(10)
    assert large[:5] == small and len(set(large)) == 10


def test_a_cluster_without_workers_ends_within_the_timeout():
    from distributed import Client, LocalCluster

    from crusher_pin.study import engine

    with LocalCluster(n_workers=0, processes=False, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        fut = client.submit(sum, [1, 2], key="never-computed")
        t0 = time.perf_counter()
        with pytest.raises(StudyError, match=r"no worker for 3 s: 0 of 1 runs are stored"):
            list(engine._completed(client, [fut], 3.0, lambda: "0 of 1 runs are stored"))
        assert time.perf_counter() - t0 < 3.0 + 3 * engine.POLL
        # and a scheduler that has none at all is refused at the start
        with pytest.raises(StudyError, match="has no workers .waited 1 s"):
            engine.connect(scheduler=cluster.scheduler_address, worker_timeout=1.0)


def test_limits_are_checked_before_any_work(tmp_path, capsys):
    raw = {"study": {"kind": "monte_carlo", "samples": 10**9},
           "vary": {"plant.mantle_mass_factor": {"uniform": [0.9, 1.1]}}}
    with pytest.raises(ConfigurationError, match=f"more than the {MAX_SAMPLES:,}"):
        StudySpec.from_dict(raw)
    from crusher_pin.study import engine

    with pytest.raises(StudyError, match="more than this machine can run"):
        engine.connect(workers=10**6)
    out = tmp_path / "never"
    assert main(["study", "disturbance_grid", "--out", str(out), "--workers", "1000000"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "more than this machine can run" in err
    assert not out.exists()
    assert main(["study", "disturbance_grid", "--out", str(out), "--worker-timeout", "0"]) == 2
    assert not out.exists()


def _synthetic(spec, error):
    """The spec's table with every run ok and RMS errors error(point) (same for each DOF)."""
    from crusher_pin.study import store

    runs = spec.runs()
    rows = {}
    for r in runs:
        e = error(r.values)
        rows[r.run_id] = {"status": "ok", "message": "", "wall_time": 0.1, "build_time": 0.0,
                          "peak_force": 1.0, "loop_drift": 0.0, "steps": 1, "duration": 2.0,
                          **{f"rms_{d}": e for d in DOFS}, **{f"max_{d}": e for d in DOFS}}
    return store.table(spec, runs, rows)


DOFS = ("x", "y", "z", "alpha", "beta", "gamma")


def test_the_monte_carlo_report_sees_a_v_shaped_effect(tmp_path):
    # error = |m − 1|: the plain rank correlation reads ~0, the one of |m − median| ~1
    from crusher_pin.study import report

    spec = StudySpec.from_dict({"study": {"kind": "monte_carlo", "samples": 60, "seed": 2,
                                          "controllers": ["robust"], "duration": 2.0},
                                "vary": {"plant.mantle_mass_factor": {"uniform": [0.8, 1.2]}}})
    frame = _synthetic(spec, lambda v: 1e-6 + abs(v["plant.mantle_mass_factor"] - 1.0))
    lines, _ = report._monte_carlo(tmp_path, spec, frame, frame)
    row = next(x for x in lines if x.startswith("| robust | `plant.mantle_mass_factor`"))
    plain, away = (float(v) for v in row.split("|")[3].split(","))
    assert abs(plain) < 0.3 and away > 0.9  # measured: 0.08 and 0.93 (60 samples)


def test_sobol_intervals_are_bootstrap_percentiles_inside_zero_one():
    from crusher_pin.study.report import sobol_indices

    spec = StudySpec.from_dict({"study": {"kind": "sobol", "samples": 64, "seed": 4,
                                          "controllers": ["robust"], "duration": 2.0},
                                "vary": {"plant.mantle_mass_factor": {"uniform": [0.8, 1.2]},
                                         "plant.leg_mass_factor": {"uniform": [0.5, 1.5]}}})
    # the error depends on the mantle only: ST ≈ (1, 0)
    frame = _synthetic(spec, lambda v: v["plant.mantle_mass_factor"] ** 2)
    s = sobol_indices(spec, frame, "robust", "rms_z")
    assert s["ST"][0] == pytest.approx(1.0, abs=0.05) and abs(s["ST"][1]) < 0.02
    for key in ("S1", "ST"):
        assert (0 <= s[f"{key}_low"]).all() and (s[f"{key}_high"] <= 1).all()
        assert (s[f"{key}_low"] <= s[f"{key}_high"]).all()


def test_heatmap_cells_fit_their_box():
    from crusher_pin.study.report import _cell

    assert [_cell(v) for v in (24512.0, 1234.5, 48.52, 0.342, 0.012345)] == [
        "25k", "1.2k", "48.5", "0.34", "0.012"]


def test_a_restarted_worker_is_not_counted_twice():
    from crusher_pin.study.engine import _concurrent

    # two workers; the second dies at t = 5 and a new process takes over from t = 6
    timeline = [(1, "h", 0.0, 4.0), (1, "h", 4.0, 10.0), (2, "h", 0.0, 5.0), (3, "h", 6.0, 9.0)]
    assert _concurrent(timeline) == 2
    assert _concurrent([]) == 0
