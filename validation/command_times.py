"""Time the README's commands on this machine, idle and beside a CPU burner.

What a newcomer runs — ``crusher-pin reproduce``, the test command ``python -m pytest -q``,
and a 20 s ADRC run on encoders against the continuous robust run — each timed once with the
machine otherwise idle and once with one process spinning on a core (a laptop doing other
work, CI beside another job). Writes ``validation/results/command_times.{json,md}``; the
README's "How long it takes" block is rendered from the JSON (validation/readme_numbers.py).

Run from a checkout with the package installed: ``python validation/command_times.py``
(``--skip-tests`` leaves the test suite out: it is most of the time; ``--skip-install`` the
fresh install).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from crusher_pin import io
from crusher_pin.reports import host

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results"
CLI = [sys.executable, "-m", "crusher_pin"]
COMMANDS = {
    # a fresh virtual environment and the package with its dependencies, as README line 1
    "install": ["sh", "-c", f"{sys.executable} -m venv {{tmp}}/venv && {{tmp}}/venv/bin/pip "
                f"install -q --disable-pip-version-check {ROOT}"],
    "reproduce": CLI + ["reproduce", "--out", "{tmp}/reproduce"],
    "adrc_encoders_20s": CLI + ["simulate", "--controller", "adrc", "--sensing", "encoders",
                                "--control-rate", "2000", "--control-delay", "1", "--quiet",
                                "--out", "{tmp}/simulate"],
    "robust_20s": CLI + ["simulate", "--controller", "robust", "--scenario", "disturbed",
                         "--quiet", "--out", "{tmp}/simulate"],
    "tests": [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"],
}


def _burn() -> None:  # pragma: no cover - runs in the burner process
    while True:
        pass


def _time(argv: list[str], tmp: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([a.format(tmp=tmp) for a in argv], cwd=ROOT, check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def measure(names: list[str]) -> dict:
    """{command: {"idle": s, "loaded": s}}, each timed once in each state."""
    out = {}
    for state in ("idle", "loaded"):
        burner = None
        if state == "loaded":
            burner = multiprocessing.get_context("spawn").Process(target=_burn, daemon=True)
            burner.start()
        try:
            for name in names:
                with tempfile.TemporaryDirectory() as tmp:
                    seconds = _time(COMMANDS[name], tmp)
                out.setdefault(name, {})[state] = round(seconds, 1)
                print(f"{name} ({state}): {seconds:.1f} s", flush=True)
        finally:
            if burner is not None:
                burner.terminate()
                burner.join()
    return out


def main(argv: list[str] | None = None) -> int:
    """Time the commands and write the result files."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-tests", action="store_true", help="leave the test suite out")
    ap.add_argument("--skip-install", action="store_true", help="leave the fresh install out")
    args = ap.parse_args(argv)
    skip = ({"tests"} if args.skip_tests else set()) | ({"install"} if args.skip_install else set())
    names = [n for n in COMMANDS if n not in skip]
    times = measure(names)
    where = host.describe()
    report = {"cores": os.cpu_count(), "machine": platform.machine(), "cpu": where["cpu"],
              "python": platform.python_version(), "load": "one process spinning on a core",
              "seconds": times,
              "adrc_over_robust": {s: round(times["adrc_encoders_20s"][s]
                                            / times["robust_20s"][s], 1)
                                   for s in ("idle", "loaded")}}
    md = ["# How long the README's commands take", "",
          f"Written by `python validation/command_times.py` {host.sentence(where)}; loaded = "
          f"{report['load']}.", "",
          "| command | idle [s] | loaded [s] |", "|---|---|---|"]
    md += [f"| {n} | {t['idle']:g} | {t['loaded']:g} |" for n, t in times.items()]
    io.write_text(RESULTS / "command_times.json", json.dumps(report, indent=2) + "\n")
    io.write_text(RESULTS / "command_times.md", "\n".join(md) + "\n")
    print(f"wrote {RESULTS / 'command_times.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
