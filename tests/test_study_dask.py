"""Studies on real Dask clusters (no mocks): a LocalCluster of two worker processes, and a
`dask scheduler` with `dask worker` processes reached through its address."""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from crusher_pin import study
from crusher_pin.cli import main
from crusher_pin.machine.as_built import plant_parameters
from crusher_pin.machine.model import build, load
from crusher_pin.sim.simulation import simulate
from crusher_pin.study.spec import DOFS

DASK = Path(sys.executable).with_name("dask")
GRID = {"study": {"kind": "grid", "name": "small_grid", "controllers": ["ctc", "robust"],
                  "scenario": "disturbed", "duration": 0.3, "t_from": 0.1},
        "vary": {"disturbance_amplitude": [0.5, 2.0],
                 "plant.mantle_mass_factor": [1.0, 1.1]}}


def _stored(out):
    """The runs stored in ``out``: their files, not the store's temporary ones (.<id>.json.*)."""
    runs = out / "runs"
    return [p for p in runs.glob("*.json") if not p.name.startswith(".")] if runs.is_dir() else []


@pytest.fixture(scope="module")
def cluster():
    """A LocalCluster with two worker processes, one thread each."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address="127.0.0.1:0") as c:
        yield c.scheduler_address


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_grid_rows_equal_direct_simulations(cluster, tmp_path):
    res = study.run(GRID, tmp_path, scheduler=cluster, progress=False)
    table = pd.read_parquet(tmp_path / "runs.parquet")
    assert len(table) == 8 and set(table["status"]) == {"ok"}
    assert res.throughput.workers == 2 and res.throughput.computed == 8
    assert list(table.columns[:6]) == ["run_id", "controller", "scenario",
                                       "disturbance_amplitude", "plant.mantle_mass_factor",
                                       "status"]
    nominal = load(with_visuals=False)
    for _, row in table.iterrows():
        factor = row["plant.mantle_mass_factor"]
        plant = nominal if factor == 1.0 else build(
            plant_parameters(nominal.params, {"mantle_mass_factor": factor}))
        r = simulate(row["controller"], "disturbed", 0.3, crusher=plant,
                     model_params=nominal.params,
                     disturbance_amplitude=row["disturbance_amplitude"])
        m = r.metrics(0.1)
        for d in DOFS:
            for k in ("rms", "max"):
                assert row[f"{k}_{d}"] == pytest.approx(m[d][k], rel=1e-12, abs=0)
        assert row["loop_drift"] == pytest.approx(m["max_loop_drift"], rel=1e-12)
        assert row["peak_force"] == pytest.approx(max(map(abs, m["force_range"])), rel=1e-12)
    report = (tmp_path / "report.md").read_text()
    assert "8 runs: 8 ok, 0 failed" in report and "runs/s" in report
    assert "10,000-run study" in report and (tmp_path / "grid_heatmap.png").stat().st_size > 0


def test_a_second_invocation_computes_nothing(cluster, tmp_path):
    first = study.run(GRID, tmp_path, scheduler=cluster, progress=False)
    again = study.run(GRID, tmp_path, scheduler=cluster, progress=False)
    assert (again.throughput.computed, again.throughput.reused) == (0, 8)
    pd.testing.assert_frame_equal(first.table, again.table)
    victim = sorted(_stored(tmp_path))[3]  # one row lost: one run computed
    victim.unlink()
    third = study.run(GRID, tmp_path, scheduler=cluster, progress=False)
    assert (third.throughput.computed, third.throughput.reused) == (1, 7)
    pd.testing.assert_frame_equal(first.table.drop(columns=["build_time", "wall_time"]),
                                  third.table.drop(columns=["build_time", "wall_time"]))


def test_a_run_that_fails_is_recorded_and_the_study_goes_on(cluster, tmp_path):
    spec = {"study": {"kind": "grid", "controllers": ["ctc"], "duration": 0.5, "t_from": 0.1},
            "vary": {"disturbance_amplitude": [1.0, 300.0]}}
    res = study.run(spec, tmp_path, scheduler=cluster, progress=False)
    table = res.table.set_index("disturbance_amplitude")
    assert table.loc[1.0, "status"] == "ok" and table.loc[300.0, "status"] == "failed"
    assert "left the workspace" in table.loc[300.0, "message"]
    assert math.isnan(table.loc[300.0, "rms_z"])
    assert res.failed == 1
    assert "1 failed" in (tmp_path / "report.md").read_text()


def test_monte_carlo_through_the_cluster_is_reproducible(cluster, tmp_path):
    spec = {"study": {"kind": "monte_carlo", "controllers": ["robust"], "samples": 4, "seed": 3,
                      "duration": 0.3, "t_from": 0.1, "plant.hinge_error": 5e-4,
                      "thresholds": {"z": 1e-4}},
            "vary": {"plant.mantle_mass_factor": {"uniform": [0.8, 1.2]}}}
    a = study.run(spec, tmp_path / "a", scheduler=cluster, progress=False)
    b = study.run(spec, tmp_path / "b", scheduler=cluster, progress=False)
    cols = ["run_id", "plant.mantle_mass_factor"] + [f"rms_{d}" for d in DOFS]
    pd.testing.assert_frame_equal(a.table[cols], b.table[cols])
    assert "P(≤ threshold)" in (tmp_path / "a" / "report.md").read_text()
    assert (tmp_path / "a" / "ecdf.png").is_file()


def test_kept_series_are_whole_result_sets(cluster, tmp_path):
    spec = {"study": {"kind": "list", "keep_series": True, "duration": 0.2, "t_from": 0.1},
            "run": [{"name": "a", "controller": "ctc"}, {"name": "b", "scenario": "nominal"}]}
    res = study.run(spec, tmp_path, scheduler=cluster, progress=False)
    from crusher_pin.sim.result import SimulationResult

    for _, row in res.table.iterrows():
        r = SimulationResult.load(tmp_path / row["series"])
        assert r.metrics(0.1)["z"]["rms"] == pytest.approx(row["rms_z"], rel=1e-12)


def test_the_shipped_crushing_study_reports_energy_and_figures(cluster, tmp_path):
    spec = study.load_spec("crushing").with_settings(duration=2.2)
    res = study.run(spec, tmp_path, scheduler=cluster, progress=False)
    assert len(res.table) == 8 and set(res.table["status"]) == {"ok"}
    crush = res.table[res.table["scenario"] == "crushing"]
    assert (crush["material_work_per_cycle"] > 0).all()
    text = (tmp_path / "crushing.md").read_text()
    assert "| robust | crushing |" in text and "on the material [J]" in text
    for name in ("crushing_force.png", "crushing_legs.png", "crushing_energy.png"):
        assert (tmp_path / name).stat().st_size > 10_000


# -- a real scheduler and workers as processes --------------------------------------------------
def _start(*argv):
    return subprocess.Popen([str(DASK), *argv], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)


def _stop(*procs):
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    for p in procs:
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)


def _wait_for_port(port: int, timeout: float = 30.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.1)
    raise AssertionError(f"no scheduler on port {port}")


def _wait_for_workers(address: str, n: int, timeout: float = 60.0) -> None:
    from distributed import Client

    with Client(address, timeout=30) as client:
        client.wait_for_workers(n, timeout=timeout)


@pytest.fixture()
def scheduler():
    port = free_port()
    proc = _start("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard")
    _wait_for_port(port)
    yield f"tcp://127.0.0.1:{port}", proc
    _stop(proc)


def test_the_cli_reaches_a_dask_scheduler_and_workers_started_as_processes(scheduler, tmp_path,
                                                                          capsys):
    address, _ = scheduler
    worker = _start("worker", address, "--nthreads", "1", "--nworkers", "2", "--no-dashboard")
    try:
        _wait_for_workers(address, 2)  # the CLI waits for one; this test counts two
        spec = tmp_path / "spec.toml"
        spec.write_text('[study]\nkind = "grid"\ncontrollers = ["ctc", "robust"]\n'
                        'duration = 0.2\nt_from = 0.1\n[vary]\nd = [0.39, 0.41]\n')
        code = main(["study", str(spec), "--out", str(tmp_path / "out"), "--scheduler",
                     address, "--quiet"])
        out = capsys.readouterr().out
        assert code == 0 and "4 runs (4 computed, 0 reused, 0 failed)" in out, out
        summary = json.loads((tmp_path / "out" / "study.json").read_text())["throughput"]
        assert summary["workers"] == 2
    finally:
        _stop(worker)


def test_a_killed_worker_loses_no_run_and_duplicates_none(scheduler, tmp_path):
    address, _ = scheduler
    workers = [_start("worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard")
               for _ in range(2)]
    out = tmp_path / "out"
    spec = tmp_path / "spec.toml"
    spec.write_text('[study]\nkind = "grid"\ncontrollers = ["ctc", "robust"]\nduration = 4.0\n'
                    '[vary]\ndisturbance_amplitude = [0.5, 1.0, 1.5, 2.0, 2.5, 3.0]\n')
    try:
        _wait_for_workers(address, 2)  # so that one of two is killed, not the only one
        proc = subprocess.Popen([str(DASK.with_name("crusher-pin")), "study", str(spec), "--out",
                                 str(out), "--scheduler", address, "--quiet"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        t0 = time.monotonic()
        while not (out / "runs").is_dir() or not _stored(out):
            assert time.monotonic() - t0 < 60 and proc.poll() is None
            time.sleep(0.05)
        os.killpg(workers[0].pid, signal.SIGKILL)  # mid-study: it holds a run in progress
        assert len(_stored(out)) < 12
        stdout, stderr = proc.communicate(timeout=120)
        assert proc.returncode == 0, stderr
        table = pd.read_parquet(out / "runs.parquet")
        assert len(table) == 12 and table["run_id"].is_unique
        assert set(table["status"]) == {"ok"}
        assert len(_stored(out)) == 12
    finally:
        _stop(*workers)


def test_an_unreachable_scheduler_is_one_line_within_ten_seconds(tmp_path, capsys):
    t0 = time.monotonic()
    out = tmp_path / "never"
    code = main(["study", "control_rate", "--out", str(out),
                 "--scheduler", f"tcp://127.0.0.1:{free_port()}", "--quiet"])
    took = time.monotonic() - t0
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert "cannot reach the Dask scheduler at 'tcp://127.0.0.1:" in err
    assert took < 10.0, took
    assert not out.exists()  # no empty folder left behind


def test_ctrl_c_keeps_the_finished_runs_and_a_rerun_computes_the_rest(tmp_path):
    spec = tmp_path / "spec.toml"
    # runs long enough (~1 s each) that the study cannot end between the poll and the signal
    spec.write_text('[study]\nkind = "grid"\ncontrollers = ["ctc", "robust"]\nduration = 12.0\n'
                    '[vary]\ndisturbance_amplitude = [0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0]\n')
    out = tmp_path / "out"
    cmd = [str(DASK.with_name("crusher-pin")), "study", str(spec), "--out", str(out),
           "--workers", "2", "--quiet"]
    # a suite started as a background job of a script runs with Ctrl-C ignored (POSIX shells
    # ignore SIGINT in asynchronous commands), and an ignored signal stays ignored across
    # exec: the study must see the signal a terminal's Ctrl-C sends, so the parent catches it
    # while the child starts (a caught signal is reset to its default by exec)
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                start_new_session=True)
    finally:
        signal.signal(signal.SIGINT, before)
    t0 = time.monotonic()
    while not (out / "runs").is_dir() or len(_stored(out)) < 2:
        assert time.monotonic() - t0 < 60 and proc.poll() is None
        time.sleep(0.05)
    signalled_at = len(_stored(out)), proc.poll(), time.monotonic() - t0
    os.killpg(proc.pid, signal.SIGINT)  # as Ctrl-C in a terminal does: the whole group
    stdout, err = proc.communicate(timeout=60)
    kept = len(_stored(out))
    assert proc.returncode == 130 and err.count("\n") == 1, (
        proc.returncode, err, kept, signalled_at, time.monotonic() - t0, stdout[-300:])
    assert err.startswith("crusher-pin: interrupted: ") and f"{kept} of 16 runs" in err
    assert 2 <= kept < 16
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr
    assert f"({16 - kept} computed, {kept} reused, 0 failed)" in again.stdout
    assert pd.read_parquet(out / "runs.parquet")["run_id"].is_unique


def test_a_local_cluster_closes_without_a_word_from_distributed(capfd):
    """What distributed logs while the study's client and cluster close (on a loaded machine: a
    heartbeat that finds the scheduler gone, a refused connection, with a traceback) is not
    printed, and its log level is back afterwards; a local worker's own log is quiet."""
    import logging

    from crusher_pin.study import engine

    log = logging.getLogger("distributed")
    before = log.level

    class Noisy:
        def close(self):
            logging.getLogger("distributed.worker").error(
                "Failed to communicate with scheduler during heartbeat.\nTraceback ...")

    engine._close([Noisy()], interrupted=False)
    assert "heartbeat" not in capfd.readouterr().err
    assert log.level == before
    import signal

    sigint = signal.getsignal(signal.SIGINT)  # the plugin ignores Ctrl-C in a worker
    try:
        engine._WarmUp(local=True).setup(None)
        assert log.level == logging.CRITICAL  # in a worker process of our own cluster
        log.setLevel(before)
        engine._WarmUp(local=False).setup(None)  # a user's cluster: its workers' logs are theirs
        assert log.level == before
    finally:
        log.setLevel(before)
        signal.signal(signal.SIGINT, sigint)
