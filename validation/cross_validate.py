"""Cross-validate Pinocchio's closed-chain dynamics against the independent Lagrange model."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import crusher_pin as cp
from crusher_pin import crossval, io

RESULTS = Path(__file__).with_name("results")
TOLERANCE = 1e-10  # max relative error, every quantity
SKEW_TOLERANCE = 1e-8  # Ṁ − 2C skew part, limited by the O(h²) finite difference of Ṁ
ENERGY_TOLERANCE = 1e-8  # [J] over 5 s at 1 ms (kinetic energy ~0.15 J)
LOOP_TOLERANCE = 1e-9  # [m]


def plot(results: dict, path: Path) -> None:
    """Histogram of the log10 relative errors of every quantity."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    bins = np.linspace(-18, -8, 61)
    for r in results.values():
        ax.hist(np.log10(np.maximum(r.errors, 1e-18)), bins=bins, histtype="step", label=r.name)
    ax.axvline(np.log10(TOLERANCE), color="k", ls="--", label="tolerance")
    ax.set_xlabel("log10 relative error (Pinocchio vs Lagrange)")
    ax.set_ylabel("states")
    ax.set_title(f"Cross-validation over {len(next(iter(results.values())).errors)} random states")
    ax.legend(fontsize=8)
    fig.tight_layout()
    io.savefig(fig, path, dpi=120)
    plt.close(fig)


def run(n: int = 2000, seed: int = 0, out: Path = RESULTS, passive: bool = True,
        progress: bool = True) -> int:
    """Run the comparison; write JSON, Markdown and PNG into ``out``; 0 when all pass."""
    c = cp.load(with_visuals=False)
    lm = cp.LagrangeModel(c.params)
    states = crossval.crusher_states(c, n, seed)
    t0 = time.perf_counter()
    quantities = crossval.crusher_quantities(c, lm)
    results: dict = {}
    chunk = max(1, n // 20)
    for k in range(0, n, chunk):
        part = crossval.compare(quantities, states[k:k + chunk])
        for name, r in part.items():
            prev = results.get(name)
            errs = r.errors if prev is None else np.concatenate([prev.errors, r.errors])
            results[name] = crossval.Comparison(name, errs)
        if progress:
            print(f"\r  compared {min(k + chunk, n)}/{n} states", end="", file=sys.stderr)
    if progress:
        print(file=sys.stderr)
    skew = [crossval.skew_residual(lm, X, Xd) for X, Xd, _ in states[:200]]
    report = {
        "states": n, "seed": seed, "tolerance": TOLERANCE,
        "seconds": round(time.perf_counter() - t0, 2),
        "quantities": {r.name: {"max": r.max, "median": r.median} for r in results.values()},
        "skew_symmetry_max": max(skew),
        "skew_tolerance": SKEW_TOLERANCE,
    }
    ok = all(r.passes(TOLERANCE) for r in results.values()) and max(skew) <= SKEW_TOLERANCE
    lines = [
        "# Cross-validation: Pinocchio closed-chain dynamics vs the Lagrange model", "",
        f"{n} seeded random states (seed {seed}): poses across the workspace, "
        "|ṗ| <= 0.3 m/s, |Θ̇| <= 1 rad/s, actuator forces 392 ± 300 N. "
        "Relative error per state = max|Pinocchio − Lagrange| / max|Lagrange|.", "",
        crossval.markdown_table(results, TOLERANCE), "",
        f"Skew-symmetry of Ṁ − 2C (200 states, Ṁ by central differences, h = 1e-6): "
        f"max ‖N + Nᵀ‖/‖N‖ = {max(skew):.2e} (tolerance {SKEW_TOLERANCE:g}).",
    ]
    if passive:
        for project in (True, False):
            pm = crossval.passive_motion(c, project=project)
            key = "passive_projected" if project else "passive_baumgarte_only"
            report[key] = pm.__dict__
            ok = ok and pm.energy_drift <= ENERGY_TOLERANCE and pm.loop_drift <= LOOP_TOLERANCE
            lines += ["", f"Passive motion ({'Baumgarte + projection' if project else 'Baumgarte only'},"
                      f" constant forces, machine inverted, {pm.duration:g} s at dt = {pm.dt:g} s):"
                      f" energy drift {pm.energy_drift:.2e} J (kinetic energy up to "
                      f"{pm.kinetic_scale:.3f} J), loop drift {pm.loop_drift:.2e} m, final loop "
                      f"residual {pm.loop_residual_end:.2e} m."]
    report["passed"] = ok
    text = "\n".join(lines) + "\n"
    io.write_json(out / "cross_validation.json", report)
    io.write_text(out / "cross_validation.md", text)
    plot(results, out / "cross_validation.png")
    print(text)
    print(f"{'PASSED' if ok else 'FAILED'}; results in {out}")
    return 0 if ok else 1


def main(argv: list[str] | None = None) -> int:
    """Command line of the cross-validation."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("-n", "--states", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument("--no-passive", action="store_true", help="skip the 5 s energy check")
    args = ap.parse_args(argv)
    return run(args.states, args.seed, args.out, passive=not args.no_passive)


if __name__ == "__main__":
    raise SystemExit(main())
