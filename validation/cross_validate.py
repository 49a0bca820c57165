"""Cross-validate Pinocchio's closed-chain dynamics against the independent Lagrange model."""

from __future__ import annotations

import argparse
from pathlib import Path

from crusher_pin.reports import paper as reports

RESULTS = Path(__file__).with_name("results")


def main(argv: list[str] | None = None) -> int:
    """Compare over N random states; write results/cross_validation.{json,md,png}."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("-n", "--states", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument("--no-passive", action="store_true", help="skip the 5 s energy check")
    args = ap.parse_args(argv)
    ok = reports.cross_validation(args.out, args.states, args.seed, passive=not args.no_passive)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
