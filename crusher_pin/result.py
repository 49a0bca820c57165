"""Simulation results that check, save, load and plot themselves."""

from __future__ import annotations

import csv
import io as _io
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import io
from .errors import ConfigurationError

DOF = ("x", "y", "z", "alpha", "beta", "gamma")
UNITS = ("m", "m", "m", "rad", "rad", "rad")
_ARRAYS = ("t", "X", "Xd", "X_d", "Xd_d", "tau", "leg_lengths", "loop_residual", "loop_drift",
           "energy")


@dataclass
class SimulationResult:
    """A closed-loop run, sampled at ``t`` [s].

    ``X``, ``Xd`` measured pose and rate; ``X_d``, ``Xd_d`` the reference;
    ``tau`` actuator forces [N]; ``leg_lengths`` [m]; ``loop_residual`` the
    loop-closure error of the simulated state [m]; ``loop_drift`` the error
    each RK4 step produced before the projection removed it [m]; ``energy``
    the plant's kinetic + gravitational energy [J]; ``meta`` the settings.
    """

    t: np.ndarray
    X: np.ndarray
    Xd: np.ndarray
    X_d: np.ndarray
    Xd_d: np.ndarray
    tau: np.ndarray
    leg_lengths: np.ndarray
    loop_residual: np.ndarray
    loop_drift: np.ndarray
    energy: np.ndarray
    meta: dict = field(default_factory=dict)

    @property
    def error(self) -> np.ndarray:
        """Tracking error X − X_d (N, 6) [m, rad]."""
        return self.X - self.X_d

    @property
    def max_loop_residual(self) -> float:
        """Largest loop-closure error of the simulated states [m]."""
        return float(np.max(self.loop_residual))

    @property
    def max_loop_drift(self) -> float:
        """Largest loop-closure error one RK4 step made before projection [m]."""
        return float(np.max(self.loop_drift))

    def metrics(self, t_from: float = 1.0) -> dict:
        """Per-DOF RMS and max |error| for t >= ``t_from`` and the final error, plus the
        max loop residual [m], the peak actuator force [N] and the wall time [s]."""
        sel = self.t >= t_from - 1e-12
        if not sel.any():
            sel = np.ones_like(self.t, dtype=bool)
        e = self.error[sel]
        out = {"t_from": t_from}
        for i, name in enumerate(DOF):
            out[name] = {"rms": float(np.sqrt(np.mean(e[:, i] ** 2))),
                         "max": float(np.max(np.abs(e[:, i]))),
                         "final": float(self.error[-1, i])}
        out["max_loop_residual"] = self.max_loop_residual
        out["max_loop_drift"] = self.max_loop_drift
        out["max_actuator_force"] = float(np.max(np.abs(self.tau)))
        if "wall_time" in self.meta:
            out["wall_time"] = float(self.meta["wall_time"])
        return out

    # -- persistence ----------------------------------------------------------------------
    def save(self, path: str | Path) -> list[Path]:
        """Write ``path`` (.npz) and a sibling .csv atomically; return both paths."""
        path = Path(path)
        if path.suffix != ".npz":  # "run_x0.5" must not lose its ".5"
            path = path.with_name(path.name + ".npz")
        arrays = {k: getattr(self, k) for k in _ARRAYS}
        meta = json.dumps(self.meta, default=_jsonable)

        def write_npz(tmp: Path) -> None:
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, meta=np.array(meta), **arrays)

        io.write_with(path, write_npz)
        csv_path = path.with_suffix(".csv")
        io.write_text(csv_path, self.to_csv())
        return [path, csv_path]

    def to_csv(self) -> str:
        """The time series as CSV text (one row a sample)."""
        buf = _io.StringIO()
        w = csv.writer(buf)
        w.writerow(["t"] + [f"{n}" for n in DOF] + [f"{n}_d" for n in DOF]
                   + [f"tau{i}" for i in range(1, 7)] + [f"l{i}" for i in range(1, 7)]
                   + ["loop_residual", "loop_drift", "energy"])
        for k in range(len(self.t)):
            w.writerow([f"{self.t[k]:.6f}"] + [f"{x:.12g}" for x in self.X[k]]
                       + [f"{x:.12g}" for x in self.X_d[k]] + [f"{x:.9g}" for x in self.tau[k]]
                       + [f"{x:.12g}" for x in self.leg_lengths[k]]
                       + [f"{self.loop_residual[k]:.3e}", f"{self.loop_drift[k]:.3e}",
                          f"{self.energy[k]:.9g}"])
        return buf.getvalue()

    @classmethod
    def load(cls, path: str | Path) -> SimulationResult:
        """Read a result written by :meth:`save`."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as f:
                arrays = {k: f[k] for k in _ARRAYS}
                meta = json.loads(str(f["meta"]))
        except (OSError, KeyError, ValueError) as exc:
            raise ConfigurationError(f"{path} is not a crusher-pin result file: {exc}") from exc
        return cls(**arrays, meta=meta)

    # -- plotting -------------------------------------------------------------------------
    def plot(self, path: str | Path | None = None, label: str | None = None):
        """Six panels of the tracking error (mm, mrad); saved to ``path`` if given."""
        import matplotlib

        if path is not None:
            matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(3, 2, figsize=(10, 8), sharex=True)
        for i, ax in enumerate(axes.T.ravel()):
            ax.plot(self.t, 1e3 * self.error[:, i], lw=0.8, label=label)
            ax.set_ylabel(f"e_{DOF[i]} [{'mm' if i < 3 else 'mrad'}]")
            ax.grid(alpha=0.3)
        for ax in axes[-1]:
            ax.set_xlabel("t [s]")
        fig.suptitle(f"{self.meta.get('controller', '')} / {self.meta.get('scenario', '')}: "
                     "tracking error")
        fig.tight_layout()
        if path is not None:
            io.savefig(fig, path, dpi=110)
            plt.close(fig)
        return fig


def _jsonable(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    return str(x)
