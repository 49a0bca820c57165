"""The compiled bed gives the same bits however it is built: unoptimised, vectorized for the
baseline CPU, its AVX2 and AVX-512 builds (chosen at load time where the CPU has them), and the
installed extension. What makes that hold (no fused multiply-add, the sums in the elements' order, the
smooth steps in plain IEEE arithmetic) is what lets results not depend on the machine."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin.control.trajectory import preset
from crusher_pin.loads import MaterialLoad
from crusher_pin.loads import material as material_module

EXT = Path(cp.__file__).parent / "_ext"
FLAGS = ["-O3", "-fno-math-errno", "-fno-trapping-math", "-ffp-contract=off"]  # as setup.py


def _fnv(data: bytes) -> str:
    h = 1469598103934665603
    for byte in data:
        h = ((h ^ byte) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    return f"{h:016x}"


@pytest.fixture(scope="module")
def case():
    p = cp.default_parameters()
    traj = cp.PrecessionTrajectory(*preset("production"), params=p)
    bed = MaterialLoad.for_trajectory(p.chamber, p.bed, traj)
    rng = np.random.default_rng(33)
    X, Xd, _ = traj(rng.uniform(0, traj.period, 16))
    X = X + rng.normal(0, 1e-3, X.shape)
    states = np.concatenate([X, Xd * rng.uniform(0.5, 1.5, (16, 1))], axis=1)
    return bed, states


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
@pytest.mark.skipif(material_module._compiled is None, reason="built without the C twin")
def test_every_build_of_the_bed_gives_the_same_bits(case, tmp_path):
    bed, states = case
    packed = np.ascontiguousarray(bed.packed, dtype=float)
    packed.tofile(tmp_path / "bed.bin")
    np.ascontiguousarray(states, dtype=float).tofile(tmp_path / "states.bin")
    baseline = tmp_path / "bed_baseline.c"  # the same source without its AVX2 clone
    text = (EXT / "bed.c").read_text()
    setup = (Path(__file__).parents[1] / "setup.py").read_text()
    assert all(f'"{f}"' in setup for f in FLAGS)  # the package is built with these flags
    clones = re.search(r"__attribute__\(\(target_clones\([^)]*\)\)\)", text)
    assert clones is not None
    baseline.write_text(text.replace(clones.group(0), ""))
    builds = {"-O0": (["-O0"], EXT / "bed.c"), "package": (FLAGS, EXT / "bed.c"),
              "baseline only": (FLAGS, baseline)}
    hashes = {}
    for name, (flags, src) in builds.items():
        exe = tmp_path / f"bits{len(hashes)}"
        subprocess.run(["cc", *flags, "-I", str(EXT), str(Path(__file__).parent / "c" /
                        "bed_bits.c"), str(src), "-lm", "-o", str(exe)], check=True)
        out = subprocess.run([str(exe), str(tmp_path / "bed.bin"), str(tmp_path / "states.bin")],
                             capture_output=True, text=True, timeout=60, check=True)
        hashes[name] = out.stdout.strip()
    Q, pr = np.empty(6), np.empty(int(packed[0]))
    data = bytearray()
    for row in states:
        material_module._compiled.bed_load(packed, row[:6].copy(), row[6:].copy(), Q, pr)
        data += Q.tobytes() + pr.tobytes()
    hashes["installed extension"] = _fnv(bytes(data))
    assert len(set(hashes.values())) == 1, hashes
