"""The property test of tests/test_fuzz.py at full strength: 10,000 seeded cases per entry
point (the short simulations and the command line fewer: an eighth and a quarter), what each
case did (ran, or refused with which error), written to validation/results/fuzz_entry_points.json
and .md. A case that raised anything else, printed a traceback or left an empty folder fails
the run (exit 1) and is shown as hypothesis reports it."""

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


def main(argv: list[str] | None = None) -> int:
    """Run the property test with ``--examples`` cases per entry point and write the report."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--examples", type=int, default=10_000)
    args = ap.parse_args(argv)
    report = RESULTS / "fuzz_entry_points.json"
    env = dict(os.environ, CRUSHER_PIN_FUZZ_EXAMPLES=str(args.examples),
               CRUSHER_PIN_FUZZ_REPORT=str(report.with_suffix(".tmp")))
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           "-o", "timeout=0", str(HERE.parent / "tests" / "test_fuzz.py")],
                          env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    tail = proc.stdout.strip().splitlines()[-1] if proc.stdout.strip() else ""
    found = json.loads(report.with_suffix(".tmp").read_text())
    report.with_suffix(".tmp").unlink()
    found.update(passed=proc.returncode == 0, pytest=tail, wall_s=round(wall, 1),
                 cpu=platform.processor() or platform.machine(),
                 command=f"python validation/fuzz_entry_points.py --examples {args.examples}")
    report.write_text(json.dumps(found, indent=2) + "\n")
    lines = ["# The entry points against any input", "",
             f"Written by `{found['command']}` ({found['wall_s']:.0f} s): tests/test_fuzz.py "
             f"with {args.examples:,} seeded cases per entry point (the short simulations "
             f"{max(4, args.examples // 8):,}, the command line {max(8, args.examples // 4):,}). "
             f"pytest: {tail}.", "",
             "| entry point | cases | ran | refused (CrusherError subclasses) |",
             "|---|---|---|---|"]
    for test, outcomes in found["outcomes"].items():
        total = sum(outcomes.values())
        ran = sum(n for k, n in outcomes.items() if k == "ran" or k.endswith("exit 0"))
        refused = ", ".join(f"{k.removeprefix('refused: ')} {n}" for k, n in outcomes.items()
                            if k != "ran" and not k.endswith("exit 0"))
        lines.append(f"| `{test}` | {total:,} | {ran:,} | {refused} |")
    lines += ["", "Every refusal was one line naming what was wrong; the command line printed "
              "no traceback and left no empty folder." if proc.returncode == 0 else
              "FAILED:\n\n```\n" + proc.stdout[-6000:] + "\n```"]
    report.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0 if proc.returncode == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
