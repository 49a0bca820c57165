"""The property test of tests/test_fuzz.py at full strength: 10,000 seeded cases per entry
point, the short simulations and the command line included (``--reduced``: those two an
eighth and a quarter, as CI), in two processes side by side; what each case did (ran, or
refused with which error), written to validation/results/fuzz_entry_points.json and .md. A
case that raised anything else, printed a traceback or left an empty folder fails the run
(exit 1) and is shown as hypothesis reports it."""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"


#: the two halves of the test file that --jobs 2 runs side by side (the simulations are the
#: slowest entry point; the rest together take about as long)
HALVES = ("short_simulation", "not short_simulation")


def main(argv: list[str] | None = None) -> int:
    """Run the property test with ``--examples`` cases per entry point and write the report."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--examples", type=int, default=10_000)
    ap.add_argument("--reduced", action="store_true",
                    help="the short simulations an eighth and the command line a quarter of "
                         "--examples (as CI), instead of all of it")
    ap.add_argument("--jobs", type=int, choices=(1, 2), default=2,
                    help="pytest processes side by side (default 2: the two halves)")
    args = ap.parse_args(argv)
    report = RESULTS / "fuzz_entry_points.json"
    groups = HALVES if args.jobs == 2 else (None,)
    t0 = time.perf_counter()
    procs = []
    for k, group in enumerate(groups):
        env = dict(os.environ, CRUSHER_PIN_FUZZ_EXAMPLES=str(args.examples),
                   CRUSHER_PIN_FUZZ_FULL="0" if args.reduced else "1",
                   CRUSHER_PIN_FUZZ_REPORT=str(report.with_suffix(f".{k}.tmp")))
        cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-o",
               "timeout=0", str(HERE.parent / "tests" / "test_fuzz.py")]
        procs.append(subprocess.Popen(cmd + ([] if group is None else ["-k", group]), env=env,
                                      stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                      text=True))
    outputs = [p.communicate()[0] for p in procs]
    wall = time.perf_counter() - t0
    ok = all(p.returncode == 0 for p in procs)
    tail = "; ".join(o.strip().splitlines()[-1] if o.strip() else "" for o in outputs)
    found = {"examples_per_test": args.examples, "outcomes": {}}
    for k in range(len(groups)):
        part = report.with_suffix(f".{k}.tmp")
        found["outcomes"].update(json.loads(part.read_text())["outcomes"])
        part.unlink()
    slow = args.examples if not args.reduced else max(4, args.examples // 8)
    cli = args.examples if not args.reduced else max(8, args.examples // 4)
    found.update(passed=ok, pytest=tail, wall_s=round(wall, 1), jobs=args.jobs,
                 cpu=platform.processor() or platform.machine(),
                 command=f"python validation/fuzz_entry_points.py --examples {args.examples}"
                 + (" --reduced" if args.reduced else "") + f" --jobs {args.jobs}")
    report.write_text(json.dumps(found, indent=2) + "\n")
    lines = ["# The entry points against any input", "",
             f"Written by `{found['command']}` ({found['wall_s']:.0f} s, {args.jobs} "
             f"process{'es' if args.jobs > 1 else ''}): tests/test_fuzz.py with "
             f"{args.examples:,} seeded cases per entry point (the short simulations "
             f"{slow:,}, the command line {cli:,}). pytest: {tail}.", "",
             "| entry point | cases | ran | refused (CrusherError subclasses) |",
             "|---|---|---|---|"]
    for test, outcomes in found["outcomes"].items():
        total = sum(outcomes.values())
        ran = sum(n for k, n in outcomes.items() if k == "ran" or k.endswith("exit 0"))
        refused = ", ".join(f"{k.removeprefix('refused: ')} {n}" for k, n in outcomes.items()
                            if k != "ran" and not k.endswith("exit 0"))
        lines.append(f"| `{test}` | {total:,} | {ran:,} | {refused} |")
    lines += ["", "Every refusal was one line naming what was wrong; the command line printed "
              "no traceback and left no empty folder." if ok else
              "FAILED:\n\n```\n" + "\n".join(o[-6000:] for o in outputs) + "\n```"]
    report.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
