"""Mutation check: change one thing in the physics or the engine, run the tests that should
see it, revert. Every mutation must make them fail (it is "caught"); results/mutation_check.md
lists each class with the test that caught it.

Run from a checkout (it edits the sources and rebuilds the compiled twins in place, then
restores them): ``python validation/mutation_check.py``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).with_name("results")

#: (class, file, old text, new text, tests to run)
MUTATIONS = [
    ("the paper's disturbance: one amplitude 10 -> 11 N·m", "crusher_pin/loads/disturbance.py",
     "PAPER_DISTURBANCE = np.array([10.0, 15.0, 10.0, 15.0, 10.0, 10.0])",
     "PAPER_DISTURBANCE = np.array([10.0, 15.0, 10.0, 15.0, 11.0, 10.0])",
     ["tests/test_physics_pins.py"]),
    ("the disturbance's scalar path only: sin -> cos of one component", "crusher_pin/sim/config.py",
     "np.array([sn, cs, sn, cs, sn,\n", "np.array([cs, cs, sn, cs, sn,\n",
     ["tests/test_physics_pins.py"]),
    ("the bed's coefficient in the shipped parameter file", "crusher_pin/data/crusher.toml",
     "k1_kpa = 2840.0", "k1_kpa = 2841.0", ["tests/test_physics_pins.py"]),
    ("the CTC law's dF/dXd in C computed with Kp", "crusher_pin/_ext/laws.c",
     "dXd[6 * i + j] = -M[6 * i + j] * Kd[j];", "dXd[6 * i + j] = -M[6 * i + j] * Kp[j];",
     ["tests/test_physics_pins.py"]),
    ("the step controller's exponent (Python stepping)", "crusher_pin/sim/integrators.py",
     "expo = 1.0 / self.order", "expo = 1.0 / (self.order + 1)",
     ["tests/test_physics_pins.py"]),
    ("the step controller's exponent (compiled engine)", "crusher_pin/_ext/engine.c",
     "fac = *err > 0 ? safety * pow(tol / *err, 1.0 / e->order) : grow;",
     "fac = *err > 0 ? safety * pow(tol / *err, 1.0 / (e->order + 1)) : grow;",
     ["tests/test_engine.py"]),
    ("the embedded error estimate's weights", "crusher_pin/sim/integrators.py",
     "np.array([1 / 4, 0, 3 / 4, 0, 0]),", "np.array([1 / 4, 1 / 4, 1 / 2, 0, 0]),",
     ["tests/test_physics_pins.py"]),
    ("the viewer's exaggeration applied to positions only", "crusher_pin/view/viewer.py",
     "return self.centre + self.exaggerate * (X - self.centre)",
     "return np.concatenate([self.centre[:3] + self.exaggerate * (X[:3] - self.centre[:3]), "
     "X[3:]])",
     ["tests/test_viewer.py"]),
]


def build() -> None:
    """Rebuild the compiled twins in place."""
    subprocess.run([sys.executable, "setup.py", "build_ext", "--inplace"], cwd=ROOT, check=True,
                   capture_output=True)


def run_tests(tests: list[str]) -> tuple[int, str]:
    """(return code, the first failing test or '') of pytest on ``tests``."""
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider",
                        *tests], cwd=ROOT, capture_output=True, text=True, timeout=1800)
    failed = next((line.split()[1] for line in r.stdout.splitlines()
                   if line.startswith("FAILED ")), "")
    return r.returncode, failed


def main(argv: list[str] | None = None) -> int:
    """Apply, test and revert every mutation; 0 when each was caught."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    rows = []
    for what, rel, old, new, tests in MUTATIONS:
        path = ROOT / rel
        text = path.read_text()
        if text.count(old) != 1:
            raise SystemExit(f"{rel}: the text to mutate is not there exactly once: {old!r}")
        compiled = rel.endswith(".c")
        t0 = time.perf_counter()
        try:
            path.write_text(text.replace(old, new))
            if compiled:
                build()
            rc, failed = run_tests(tests)
        finally:
            path.write_text(text)
            if compiled:
                build()
        rows.append({"mutation": what, "file": rel, "tests": tests, "caught": rc != 0,
                     "caught_by": failed, "seconds": time.perf_counter() - t0})
        print(f"{'caught' if rc else 'MISSED'}: {what} ({failed or '-'})", flush=True)
    lines = ["# Mutation check", "",
             "Written by `python validation/mutation_check.py`: each mutation applied alone, the "
             "tests run, the source restored.", "",
             "| mutation | file | caught by | s |", "|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['mutation']} | `{r['file']}` | "
                     f"{'`' + r['caught_by'] + '`' if r['caught'] else 'MISSED'} | "
                     f"{r['seconds']:.0f} |")
    sys.path.insert(0, str(ROOT))
    from crusher_pin import io

    io.write_text(args.out / "mutation_check.md", "\n".join(lines) + "\n")
    io.write_json(args.out / "mutation_check.json", rows)
    return 0 if all(r["caught"] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
