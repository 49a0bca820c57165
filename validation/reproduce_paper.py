"""Reproduce the paper's comparison: CTC vs robust control, three scenarios, disturbance sweep."""

from __future__ import annotations

import argparse
from pathlib import Path

from crusher_pin.reports import paper as reports

RESULTS = Path(__file__).with_name("results")


def main(argv: list[str] | None = None) -> int:
    """Run every simulation (the shipped study `reproduce`, on Dask), write figures and tables
    into results/."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=20.0, help="seconds per run")
    ap.add_argument("--dt", type=float, default=None, help="output interval [s] (default 0.005)")
    ap.add_argument("--workers", type=int, default=None, help="local Dask workers (one per core)")
    ap.add_argument("--scheduler", default=None, help="a Dask scheduler address instead")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    ok = reports.reproduce(args.out, args.duration, args.dt, args.workers, args.scheduler)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
