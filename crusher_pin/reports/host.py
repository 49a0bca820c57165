"""The machine a measurement ran on, as a benchmark states it: the CPU's model name, its
cores, the widest vector instructions the compiled twins use there, and the versions that
set the speed (Python, NumPy, Pinocchio)."""

from __future__ import annotations

import os
import platform
from pathlib import Path


def _cpuinfo() -> dict:
    """The first processor's fields of /proc/cpuinfo ({} where there is none)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return {}
    out: dict = {}
    for line in text.splitlines():
        if not line.strip():
            break
        key, _, value = line.partition(":")
        out[key.strip()] = value.strip()
    return out


def describe() -> dict:
    """{"cpu", "cores", "vector", "python", "numpy", "pinocchio"}: the CPU model name, the
    cores this process may use, "avx512" / "avx2" / "baseline" (what the bed kernel's
    load-time choice takes) and the versions."""
    import numpy
    import pinocchio

    info = _cpuinfo()
    flags = set(info.get("flags", "").split())
    vector = "avx512" if "avx512f" in flags else "avx2" if "avx2" in flags else "baseline"
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    return {"cpu": info.get("model name") or platform.processor() or platform.machine(),
            "cores": cores, "vector": vector, "python": platform.python_version(),
            "numpy": numpy.__version__, "pinocchio": pinocchio.__version__}


def sentence(h: dict) -> str:
    """One line a report opens with: "on a 2-core AMD EPYC (AVX-512; Python 3.11.7, ...)"."""
    vec = {"avx512": "AVX-512", "avx2": "AVX2", "baseline": "no AVX2"}.get(h["vector"],
                                                                         h["vector"])
    return (f"on a {h['cores']}-core {h['cpu']} ({vec}; Python {h['python']}, NumPy "
            f"{h['numpy']}, Pinocchio {h['pinocchio']})")
