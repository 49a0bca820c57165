"""Benchmark the study engine: one study on one and on two Dask workers, measured in one run.

The study is a plant Monte Carlo of 2 s runs (both controllers, every sample a different
real machine, so every run builds its plant: the engine's whole cost). Each cluster is
started and warmed up before its clock starts; start-up is reported on its own. Targets:
two workers give >= 1.7x the runs per second of one, and scheduling, serialisation and
plant building together cost <= 5 % of the simulation time.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from crusher_pin import io, study
from crusher_pin.reports import host

RESULTS = Path(__file__).with_name("results")
SPEEDUP, OVERHEAD = 1.7, 0.05


def spec(samples: int) -> dict:
    """The benchmark study: ``samples`` real machines × both controllers, 2 s runs."""
    return {"study": {"kind": "monte_carlo", "name": "benchmark", "controllers": ["ctc", "robust"],
                      "scenario": "disturbed", "mantle_factor": 1.0, "leg_factor": 1.0,
                      "duration": 2.0, "samples": samples, "seed": 11,
                      "plant.hinge_error": 5e-4},
            "vary": {"plant.mantle_mass_factor": {"uniform": [0.8, 1.2]},
                     "plant.leg_mass_factor": {"uniform": [0.5, 1.5]}}}


def measure(workers: int, samples: int) -> dict:
    """Run the study on a fresh local cluster of ``workers`` into a fresh folder."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = study.run(spec(samples), Path(tmp), workers=workers, progress=False)
        total = time.perf_counter() - t0
    tp = res.throughput
    return {"workers": workers, "runs": tp.computed, "failed": res.failed,
            "startup_s": tp.startup, "wall_s": tp.wall, "total_s": total,
            "compute_s": tp.compute, "build_s": tp.build, "simulated_s": tp.simulated,
            "runs_per_s": tp.runs_per_second, "simulated_s_per_wall_s": tp.speed,
            "overhead": tp.overhead, "breakdown": tp.breakdown(),
            "run_s": tp.compute / tp.computed}


def _bare(samples: int, part: int, parts: int) -> None:
    """Run every ``parts``-th job of the study from ``part`` in this process, no Dask; print
    the seconds per run (the machine's own ceiling for the engine)."""
    from crusher_pin.study.task import execute

    s = study.load_spec(spec(samples))
    jobs = [r.job() for r in s.runs()][part::parts]
    execute(jobs[0])  # load and warm up, as a Dask worker does before its clock starts
    t0 = time.perf_counter()
    for job in jobs:
        execute(job)
    print(json.dumps({"runs": len(jobs), "seconds": time.perf_counter() - t0}))


def ceiling(samples: int) -> dict:
    """The same runs as plain processes without Dask: one process, then two at once."""
    def launch(part: int, parts: int):
        return subprocess.Popen([sys.executable, __file__, "--bare", str(samples), str(part),
                                 str(parts)], stdout=subprocess.PIPE, text=True)

    def read(p) -> dict:
        out, _ = p.communicate()
        if p.returncode:
            raise SystemExit(f"bare run failed ({p.returncode})")
        return json.loads(out.strip().splitlines()[-1])

    solo = read(launch(0, 1))
    pair = [launch(k, 2) for k in range(2)]
    t0 = time.perf_counter()
    both = [read(p) for p in pair]
    wall2 = time.perf_counter() - t0  # includes the two processes' start-up: a lower bound
    rate1 = solo["runs"] / solo["seconds"]
    rate2 = sum(b["runs"] for b in both) / max(b["seconds"] for b in both)
    return {"one_run_s": solo["seconds"] / solo["runs"],
            "two_run_s": sum(b["seconds"] for b in both) / sum(b["runs"] for b in both),
            "speedup": rate2 / rate1, "one_runs_per_s": rate1, "two_runs_per_s": rate2,
            "pair_wall_s": wall2}


def _median(values) -> float:
    return float(np.median(np.asarray(values, dtype=float)))


def main(argv: list[str] | None = None) -> int:
    """Measure one and two workers, and plain processes, in interleaved rounds; report."""
    if argv is None and len(sys.argv) > 1 and sys.argv[1] == "--bare":
        _bare(*(int(x) for x in sys.argv[2:5]))
        return 0
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--samples", type=int, default=30, help="machines (runs = 2 × samples)")
    ap.add_argument("--rounds", type=int, default=3,
                    help="interleaved repetitions (this host's speed drifts by ±20 %%)")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    rounds, where = [], host.describe()
    for k in range(args.rounds):
        one, two, bare = measure(1, args.samples), measure(2, args.samples), ceiling(args.samples)
        b = two["breakdown"]
        rounds.append({"one": one, "two": two, "bare": bare,
                       "speedup": two["runs_per_s"] / one["runs_per_s"],
                       "engine": b["gaps"] + b["build"] + b["task_overhead"],
                       "of_bare": two["runs_per_s"] / bare["two_runs_per_s"]})
        print(f"round {k + 1}/{args.rounds}: speed-up {rounds[-1]['speedup']:.2f}, plain "
              f"processes {bare['speedup']:.2f}, engine {100 * rounds[-1]['engine']:.2f} %",
              file=sys.stderr, flush=True)
    med = {key: _median([r[key] for r in rounds]) for key in ("speedup", "engine", "of_bare")}
    rng = {key: (min(r[key] for r in rounds), max(r[key] for r in rounds))
           for key in ("speedup", "engine", "of_bare")}
    bare_speed = [r["bare"]["speedup"] for r in rounds]
    ok = med["speedup"] >= SPEEDUP and med["engine"] <= OVERHEAD
    rows = []
    for k, r in enumerate(rounds, start=1):
        for m in (r["one"], r["two"]):
            rows.append(
                f"| {k} | {m['workers']} | {m['runs']} | {m['wall_s']:.2f} | {m['run_s']:.3f} | "
                f"{m['runs_per_s']:.3g} | {m['simulated_s_per_wall_s']:.3g} | "
                f"{100 * m['breakdown']['gaps']:.2f} | {100 * m['breakdown']['build']:.2f} | "
                f"{100 * m['breakdown']['task_overhead']:.2f} | "
                f"{100 * m['breakdown']['idle']:.2f} |")
        rows.append(f"| {k} | 1 plain process / 2 at once | {r['one']['runs']} | – | "
                    f"{r['bare']['one_run_s']:.3f} / {r['bare']['two_run_s']:.3f} | "
                    f"{r['bare']['one_runs_per_s']:.3g} / {r['bare']['two_runs_per_s']:.3g} | "
                    f"– | – | – | – | – |")
    two = rounds[-1]["two"]
    lines = [
        "# Study engine benchmark", "",
        f"Written by `python validation/benchmark_study.py` {host.sentence(where)}: a plant Monte "
        f"Carlo of {args.samples} machines × 2 controllers = {two['runs']} runs of 2 s (every run "
        "builds its own plant), on a Dask LocalCluster of one and of two worker processes (one "
        "thread each), and the same runs as plain processes without Dask, in "
        f"{args.rounds} interleaved rounds (this host's speed drifts by up to ±20 % between "
        "minutes, so each comparison is made inside a round and the medians are reported). "
        "The clock starts after the cluster is up and its workers have loaded the model.", "",
        "| round | workers | runs | wall [s] | s per run | runs/s | simulated s per wall s | "
        "gaps [%] | plant building [%] | task bookkeeping [%] | idle [%] |",
        "|---|---|---|---|---|---|---|---|---|---|---|", *rows, "",
        "Percentages are of the simulation time. *gaps*: time between consecutive runs on one "
        "worker (scheduling, serialisation, transfer of the result); *plant building*: the "
        "perturbed Pinocchio models; *task bookkeeping*: the rest of a task outside "
        "`simulate` (metrics); *idle*: workers waiting at the start or after their last run "
        "while the other finishes (shrinks as the study grows).", "",
        f"- Two workers give **{med['speedup']:.2f}×** the runs per second of one (median; "
        f"{rng['speedup'][0]:.2f}–{rng['speedup'][1]:.2f} over the rounds; target >= "
        f"{SPEEDUP:g}×) — {'met' if med['speedup'] >= SPEEDUP else 'NOT met'}.",
        f"- The machine's own ceiling: two plain processes give "
        f"{_median(bare_speed):.2f}× one ({min(bare_speed):.2f}–{max(bare_speed):.2f}), the two "
        f"cores slowing each other; two Dask workers deliver {100 * med['of_bare']:.0f} % of "
        f"the runs per second of two plain processes ({100 * rng['of_bare'][0]:.0f}–"
        f"{100 * rng['of_bare'][1]:.0f} %).",
        f"- Scheduling, serialisation and model building (gaps + building + bookkeeping) cost "
        f"**{100 * med['engine']:.2f} %** of the simulation time on two workers (median; "
        f"{100 * rng['engine'][0]:.2f}–{100 * rng['engine'][1]:.2f} %; target <= "
        f"{100 * OVERHEAD:g} %) — {'met' if med['engine'] <= OVERHEAD else 'NOT met'}.",
        f"- One 2 s run costs {two['run_s']:.3f} s of one core: a 10,000-run study of them is "
        f"{10_000 * two['run_s'] / 3600:.2f} core-hours, about "
        f"{10_000 * two['run_s'] * (1 + med['engine']) / 100 / 60:.1f} min on 100 workers.", ""]
    text = "\n".join(lines)
    args.out.mkdir(parents=True, exist_ok=True)
    io.write_text(args.out / "benchmark_study.md", text)
    io.write_json(args.out / "benchmark_study.json", {
        "rounds": rounds, "speedup": med["speedup"], "speedup_range": rng["speedup"],
        "engine_overhead": med["engine"], "engine_overhead_range": rng["engine"],
        "of_plain_processes": med["of_bare"], "plain_speedup": _median(bare_speed),
        "plain_speedup_range": [min(bare_speed), max(bare_speed)], "runs": two["runs"],
        "run_s": two["run_s"], "simulated_s_per_wall_s": two["simulated_s_per_wall_s"],
        "passed": ok, "host": where})
    print(text)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
