"""Each FMU model's reference result, kept in its folder as the Reference-FMUs keep theirs
(``crusher_pin/_ext/fmu/plant/reference.csv``, ``controller/reference.csv``): the default
export's two FMUs connected for :data:`SAMPLES` samples at 2 kHz, the plant's encoder readings
into the controller, its commands into the plant, the paper's disturbance on. A build of the
FMUs, here or on another platform from their sources, is checked against it
(``tests/test_fmu.py``); ``python validation/fmu_crosscheck.py --reference`` writes them again.

Values are written with 12 significant digits (STYLE item 18: a function of the inputs, not of
the CPU's last bits).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .build import EXT, MODEL_FOLDER
from .runner import FmuRunner

SAMPLES = 100
PERIOD = 5e-4  # [s] the default controller's
POSE = ["x", "y", "z", "alpha", "beta", "gamma"]
COLUMNS = {"crusher_plant": POSE + [f"l{i}" for i in range(1, 7)],
           "crusher_controller": [f"tau{i}" for i in range(1, 7)]}


def path_of(identifier: str) -> Path:
    """Where FMU ``identifier``'s reference result lives."""
    return EXT / MODEL_FOLDER[identifier] / "reference.csv"


def run(plant: Path, controller: Path, samples: int = SAMPLES) -> dict:
    """{identifier: (n + 1, 1 + columns) rows [time, values...]} of the pair's loop: the plant
    after each step (its start first), the controller's command of each sample."""
    P, C = FmuRunner(plant, "plant"), FmuRunner(controller, "controller")
    P.start({"disturbance_scale": 1.0})
    C.start()
    e, tin = P.refs([f"e{i}" for i in range(1, 7)]), P.refs(COLUMNS["crusher_controller"])
    out_p = P.refs(COLUMNS["crusher_plant"])
    cin, cout = C.refs([f"l{i}" for i in range(1, 7)]), C.refs(COLUMNS["crusher_controller"])
    rows_p, rows_c = [[0.0, *P.get(out_p)]], []
    for k in range(samples):
        t = k * PERIOD
        C.set(cin, P.get(e))
        C.step(t, PERIOD)
        tau = C.get(cout)
        rows_c.append([t, *tau])
        P.set(tin, tau)
        P.step(t, PERIOD)
        rows_p.append([t + PERIOD, *P.get(out_p)])
    P.close()
    C.close()
    return {"crusher_plant": np.array(rows_p), "crusher_controller": np.array(rows_c)}


def text(identifier: str, rows: np.ndarray) -> str:
    """The CSV of ``rows``: a header, then 12 significant digits a value."""
    lines = [",".join(["time", *COLUMNS[identifier]])]
    lines += [",".join(f"{v:.12g}" for v in (r + 0.0)) for r in rows]  # + 0.0: no "-0"
    return "\n".join(lines) + "\n"


def read(identifier: str) -> np.ndarray:
    """The reference result of FMU ``identifier`` as rows [time, values...]."""
    return np.loadtxt(path_of(identifier), delimiter=",", skiprows=1, ndmin=2)
