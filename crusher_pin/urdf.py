"""``python -m crusher_pin.urdf``: write the machine's generated files (the URDF, its MJCF
twin and their meshes) into the checkout's ``urdf/``, or with ``--check`` verify them.

The writers are :mod:`crusher_pin.machine.urdf` and :mod:`crusher_pin.machine.mjcf`; this
module is only their command, at the top beside :mod:`crusher_pin.cli`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .machine.files import REPO_DIR, is_checkout, machine_dir
from .machine.generated import stale_files, write


def main(argv: list[str] | None = None) -> int:
    """Command line: write ``urdf/`` or, with ``--check``, verify it."""
    ap = argparse.ArgumentParser(prog="python -m crusher_pin.urdf", description=__doc__)
    ap.add_argument("--check", action="store_true",
                    help="exit 1 if the machine's files (default: the checkout's urdf/, or the "
                         "installed package's) differ from what the generator writes")
    ap.add_argument("--dir", type=Path, default=None,
                    help="folder to write into (default: the checkout's urdf/; an installed "
                         "package writes only where it is told)")
    args = ap.parse_args(argv)
    if args.dir is None:
        if args.check:
            args.dir = machine_dir()
        elif is_checkout():
            args.dir = REPO_DIR
        else:
            print("python -m crusher_pin.urdf: not in a checkout: pass --dir DIR to write the "
                  "URDF, MJCF and meshes there", file=sys.stderr)
            return 2
    if args.check:
        stale = stale_files(args.dir)
        for rel in stale:
            print(f"out of date: {args.dir / rel}", file=sys.stderr)
        return 1 if stale else 0
    for path in write(args.dir):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
