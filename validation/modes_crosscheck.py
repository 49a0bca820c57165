"""The elastic machine's natural frequencies from three engines, and a ring-down (needs the
``mujoco`` and ``drake`` extras).

For each machine (the published design with: 150 N/µm legs; the reference compliance, legs
and hinges; 76 N/µm hydraulic-like legs) at home, with the drives held at the static
equilibrium under gravity:

- Pinocchio: :func:`crusher_pin.machine.modes.natural_modes` (its own dynamics linearised on
  the constraint manifold);
- MuJoCo and Drake: :mod:`crusher_pin.reports.engine_modes` (each engine's own dynamics of the
  exported MJCF / Drake URDF differentiated; Drake at two SAP steps, its discretisation
  error shown);

and every engine's largest relative difference from Pinocchio over the first 12 frequencies
(all of them when the machine has fewer). Then a ring-down on Pinocchio's elastic plant
(150 N/µm legs, undamped: with their 3.7 % damping the drive modes' spectral peaks are ~65 Hz
wide, their neighbours 29 Hz away, and the peak is pulled 0.6 % off): the drives free under
their static forces, a 0.2 ms pulse of 200 N on leg 1's drive, 0.5 s sampled at 20 kHz; the
spectrum's peak (Hann window,
zero-padded ×8, parabolic interpolation of the log magnitude) of leg 1's spring deflection
against the nearest linear
frequency of the same machine with the drives free (``held = "none"``).

Writes ``validation/results/modes_crosscheck.{json,md}``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import crusher_pin as cp
from crusher_pin import io
from crusher_pin.machine.as_built import REFERENCE_COMPLIANCE
from crusher_pin.machine.modes import natural_modes
from crusher_pin.reports import host
from crusher_pin.reports.engine_modes import DRAKE_STEP, drake_modes, mujoco_modes

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
CASES = {
    "legs 150 N/µm": {"leg_stiffness": 1.5e8, "leg_damping": 2e3, "drive_mass": 5.0},
    "reference (legs + hinges)": REFERENCE_COMPLIANCE,
    "legs 76 N/µm": {"leg_stiffness": 7.6e7, "leg_damping": 2e3, "drive_mass": 5.0},
}
COMPARED = 12


def _rel(f: np.ndarray, ref: np.ndarray) -> float:
    n = min(len(f), len(ref))
    return float(np.abs(f[:n] / ref[:n] - 1).max())


def engines(nominal) -> dict:
    """Every case's first frequencies on each engine and their differences from Pinocchio."""
    out = {}
    for name, settings in CASES.items():
        c = cp.build(cp.plant_parameters(nominal, settings))
        t0 = time.perf_counter()
        ref = natural_modes(c).frequencies_hz[:COMPARED]
        t1 = time.perf_counter()
        mj = mujoco_modes(c, count=len(ref))
        t2 = time.perf_counter()
        dk = drake_modes(c, count=len(ref))
        t3 = time.perf_counter()
        dk5 = drake_modes(c, count=len(ref), timestep=5 * DRAKE_STEP)
        out[name] = {"settings": settings, "pinocchio_hz": ref.tolist(), "mujoco_hz": mj.tolist(),
                     "drake_hz": dk.tolist(), "drake_5h_hz": dk5.tolist(),
                     "mujoco_rel": _rel(mj, ref), "drake_rel": _rel(dk, ref),
                     "drake_5h_rel": _rel(dk5, ref),
                     "wall_s": {"pinocchio": t1 - t0, "mujoco": t2 - t1, "drake": t3 - t2}}
        print(f"{name}: first {ref[0]:.2f} Hz; MuJoCo {out[name]['mujoco_rel']:.1e}, Drake "
              f"{out[name]['drake_rel']:.1e} (at 5h {out[name]['drake_5h_rel']:.1e})")
    return out


class _Pulse:
    """Held forces: the static ones, and a pulse on leg 1's drive at the start."""

    def __init__(self, static: np.ndarray, size: float, width: float) -> None:
        self.static, self.size, self.width = static, size, width

    def force(self, t: float) -> np.ndarray:
        tau = self.static.copy()
        if t < self.width:
            tau[0] += self.size
        return tau


def ring_down(nominal, duration: float = 0.5, rate: float = 2e4) -> dict:
    """The pulse response's spectral peak against the nearest linear frequency."""
    from crusher_pin.machine.modes import equilibrium
    from crusher_pin.sim.plants.elastic import ElasticPlant

    # undamped: with the legs' 3.7 % damping the drive modes' peaks are ~65 Hz wide and the
    # neighbours' (29 Hz apart) pull the peak off by 0.6 %; the check is of the frequency
    c = cp.build(cp.plant_parameters(nominal, dict(CASES["legs 150 N/µm"], leg_damping=0.0)))
    X = c.params.home_pose
    _, tau = equilibrium(c, X)
    free = natural_modes(c, held="none").frequencies_hz
    cfg = cp.SimulationConfig(dt=1.0 / rate)
    plant = ElasticPlant(c, cfg)
    plant.bind(None, None, None)
    plant.reset(0.0, X, np.zeros(6))
    plant.hold(_Pulse(tau, 200.0, 2e-4), 1.0 / rate)
    n = int(round(duration * rate))
    l1 = np.empty(n)
    t0 = time.perf_counter()
    for k in range(n):
        plant.advance((k + 1) / rate, k / rate)
        l, _, u, _, _ = plant._lengths()
        l1[k] = l[0] - u[0]  # leg 1's spring deflection
    wall = time.perf_counter() - t0
    x = (l1 - l1.mean()) * np.hanning(n)
    m = 8 * n
    spec = np.abs(np.fft.rfft(x, m))
    freqs = np.fft.rfftfreq(m, 1.0 / rate)
    band = freqs > 300.0  # above the drives-free machine's slow (~1 Hz) modes' leakage
    k = int(np.flatnonzero(band)[np.argmax(spec[band])])
    a, b, g = np.log(spec[k - 1:k + 2])
    peak = freqs[k] + 0.5 * (a - g) / (a - 2 * b + g) * (freqs[1] - freqs[0])
    nearest = float(free[np.argmin(np.abs(free - peak))])
    out = {"peak_hz": float(peak), "linear_hz": nearest, "rel": abs(peak / nearest - 1),
           "free_modes_hz": free[6:].tolist(), "duration_s": duration, "rate_hz": rate,
           "plant_step_s": plant.h, "wall_s": wall}
    print(f"ring-down: peak {peak:.2f} Hz, nearest linear {nearest:.2f} Hz "
          f"({out['rel']:.1e}); {wall:.1f} s")
    return out


def markdown(res: dict) -> str:
    """The report's text."""
    lines = ["# The elastic machine's natural frequencies on three engines", "",
             f"Written by `python validation/modes_crosscheck.py` {host.sentence(res['host'])}. "
             "Home pose, "
             f"drives held, the static equilibrium under gravity; the first {COMPARED} "
             "frequencies (all, when there are fewer).", "",
             "| machine | first modes (Pinocchio) [Hz] | MuJoCo | Drake (h = 2 µs) | "
             "Drake (h = 10 µs) |", "|---|---|---|---|---|"]
    for name, r in res["engines"].items():
        first = ", ".join(f"{f:.1f}" for f in r["pinocchio_hz"][:6])
        lines.append(f"| {name} | {first} | {r['mujoco_rel']:.1e} | {r['drake_rel']:.1e} | "
                     f"{r['drake_5h_rel']:.1e} |")
    rd = res["ring_down"]
    lines += ["", "The engines' columns are the largest relative difference from Pinocchio.",
              "", f"Ring-down (150 N/µm legs undamped, drives free under their static forces, a pulse "
              f"on leg 1): the spectrum's peak at {rd['peak_hz']:.2f} Hz against the linear "
              f"{rd['linear_hz']:.2f} Hz, {rd['rel']:.1e} relative ({rd['duration_s']:g} s at "
              f"{rd['rate_hz'] / 1e3:g} kHz, the plant's RK4 step {rd['plant_step_s'] * 1e6:.1f} "
              f"µs, {rd['wall_s']:.1f} s of wall time).", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    """Run the engines and the ring-down; write the results."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    nominal = cp.load().params
    res = {"host": host.describe(), "engines": engines(nominal), "ring_down": ring_down(nominal)}
    args.out.mkdir(parents=True, exist_ok=True)
    io.write_json(args.out / "modes_crosscheck.json", res)
    io.write_text(args.out / "modes_crosscheck.md", markdown(res))
    print(f"wrote {args.out / 'modes_crosscheck.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
