"""Measure forward kinematics (accuracy, Newton iterations, time) and tree assembly."""

from __future__ import annotations

import argparse
import time

import numpy as np

import crusher_pin as cp


def main(argv: list[str] | None = None) -> int:
    """Print FK∘IK error, loop residual after configuration(), iterations and µs per call."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("-n", type=int, default=2000, help="number of random poses")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    c = cp.load(with_visuals=False)
    poses = c.sample_poses(args.n, args.seed)
    lengths = np.array([c.leg_lengths(X) for X in poses])
    fk_err, its, loop, vel = 0.0, [], 0.0, 0.0
    rng = np.random.default_rng(args.seed)
    for X, l in zip(poses, lengths):
        Xs, it = c.forward_kinematics(l, return_iterations=True)
        fk_err = max(fk_err, float(np.abs(Xs - X).max()))
        its.append(it)
        q = c.configuration(X)
        v = c.velocity(X, rng.normal(size=6) * 0.1)
        loop = max(loop, c.loop_residual(q))
        vel = max(vel, float(np.abs(c.chain.constraint_errors(q, v)[1]).max()))
    t0 = time.perf_counter()
    for l in lengths:
        c.forward_kinematics(l)
    us = (time.perf_counter() - t0) / len(lengths) * 1e6
    print(f"poses: {args.n} (seed {args.seed})")
    print(f"max |FK(IK(X)) - X|          : {fk_err:.3e} (m, rad)")
    print(f"max loop residual, configuration(X): {loop:.3e} m")
    print(f"max constraint velocity, velocity(X, Xd): {vel:.3e} m/s")
    print(f"Newton iterations from home  : median {np.median(its):.0f}, max {max(its)}")
    print(f"forward_kinematics           : {us:.1f} us per call")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
