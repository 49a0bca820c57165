"""A run's record: the plant's named outputs at the recorded instants, the checks every output
interval passes (once, for every engine), and the :class:`SimulationResult` it becomes."""

from __future__ import annotations

import numpy as np

from ..errors import CrusherError, WorkspaceError
from .plants.base import PlantOutputs, PlantStatus
from .result import SimulationResult
from .setup import closed_side_record

#: the largest loop drift one output interval may leave before the run is called diverged [m]
DIVERGED = 1e-3
_ROWS = ("X", "Xd", "tau", "legs", "rates", "load", "bed")
_CHAIN = ("tau_cmd", "X_hat", "l_measured")


def open_side_reference(chamber, X_d: np.ndarray) -> float:
    """[m] the reference motion's open-side setting: the discharge ring's largest gap around
    the circumference (72 azimuths), the mean over at most 200 of the poses ``X_d`` (N, 6)
    (the run's after its soft start)."""
    poses = X_d[:: max(1, len(X_d) // 200)]
    phi = np.broadcast_to(2 * np.pi * np.arange(72) / 72, (len(poses), 72))
    return float(chamber.discharge_gaps(poses, phi).max(axis=1).mean())


class Recorder:
    """The arrays of a run of ``cfg`` on ``crusher`` (``sampled``: a digital controller's too),
    filled by :meth:`record` / :meth:`record_many` at the recorded output steps."""

    def __init__(self, cfg, crusher, sampled: bool) -> None:
        self.cfg, self.c, self.sampled = cfg, crusher, sampled
        m = cfg.steps // cfg.record_every + 1
        self.rows = {k: np.zeros((m, 6)) for k in _ROWS + (_CHAIN if sampled else ())}
        self.drive: dict = {}  # a real drive's states by name, (m, 6) each, from the first row
        #: (m, 2) the plant's bed factor and the controller's estimate (the rls estimator's run)
        self.bed_factor = np.zeros((m, 2)) if sampled and cfg.bed_estimator == "rls" else None
        self.profile = None  # the plant's bed profile (the loop sets it)
        self.wear = None  # the plant's concave wear over time (the loop sets it)
        #: (m, 2) the CSS setpoint [m] and the reference's height offset [m] (a CSS loop's run)
        self.css_loop = np.zeros((m, 2)) if sampled and cfg.css_setpoint else None
        self.t, self.drift = np.zeros(m), np.zeros(m)
        self.residual, self.energy = np.zeros(m), np.zeros(m)
        p = crusher.params
        self.stroke = (p.stroke_min, p.stroke_max)

    # -- checks ------------------------------------------------------------------------------
    def check(self, t: float, st: PlantStatus) -> None:
        """Raise unless the state after the interval ending at t [s] is sound: finite, its
        loops' drift below :data:`DIVERGED`, every leg within its stroke."""
        if not (np.isfinite(st.drift) and st.drift < DIVERGED and st.finite):
            raise CrusherError(f"the simulation diverged at t = {t:.4g} s (loop drift "
                               f"{st.drift:.3g} m in one step)")
        lengths = st.leg_lengths
        lo, hi = self.stroke
        if lengths.min() < lo or lengths.max() > hi:
            i = int(np.argmax(np.maximum(lo - lengths, lengths - hi)))
            raise WorkspaceError(f"the mantle left the workspace at t = {t:.3f} s: leg {i + 1} "
                                 f"length {lengths[i]:.6g} m outside stroke [{lo:.6g}, "
                                 f"{hi:.6g}] m")

    def first_bad(self, legs: np.ndarray, drift: np.ndarray, finite: np.ndarray) -> int | None:
        """The first row of a batch that fails :meth:`check` (None: every row passes)."""
        lo, hi = self.stroke
        ok = (np.isfinite(drift) & (drift < DIVERGED) & finite
              & (legs.min(axis=1) >= lo) & (legs.max(axis=1) <= hi))
        bad = np.flatnonzero(~ok)
        return int(bad[0]) if bad.size else None

    # -- records -------------------------------------------------------------------------------
    def record(self, j: int, out: PlantOutputs, drift: float, digital=None) -> None:
        """Row j: the plant's outputs, the interval's loop drift [m] and, sampled, the digital
        controller's command, estimate and reading."""
        r = self.rows
        r["X"][j], r["Xd"][j], r["tau"][j] = out.X, out.Xd, out.force
        r["legs"][j], r["rates"][j] = out.leg_lengths, out.leg_rates
        r["load"][j], r["bed"][j] = out.load, out.bed
        if out.drive is not None:
            for name, v in out.drive.items():
                self.drive.setdefault(name, np.zeros((len(self.t), 6)))[j] = v
        if self.sampled:
            r["tau_cmd"][j], r["X_hat"][j] = digital.command, digital.estimate
            r["l_measured"][j] = digital.reading
            if self.bed_factor is not None:
                self.bed_factor[j] = (1.0 if self.profile is None else self.profile(out.t),
                                      digital.bed_factor)
            if self.css_loop is not None:
                loop = digital.css_loop
                self.css_loop[j] = (loop.setpoint(out.t)[0], loop.offset(out.t)[0]
                                    if digital.compiled is None else digital.css_state[0])
        self.t[j], self.drift[j] = out.t, drift
        self.residual[j], self.energy[j] = out.loop_residual, out.energy

    def record_many(self, js: np.ndarray, out: PlantOutputs, drift: np.ndarray,
                    t: np.ndarray) -> None:
        """Rows ``js`` at once at times t [s] (a continuous run's batch: no digital
        controller)."""
        r = self.rows
        r["X"][js], r["Xd"][js], r["tau"][js] = out.X, out.Xd, out.force
        r["legs"][js], r["rates"][js] = out.leg_lengths, out.leg_rates
        r["load"][js], r["bed"][js] = out.load, out.bed
        if out.drive is not None:
            for name, v in out.drive.items():
                self.drive.setdefault(name, np.zeros((len(self.t), 6)))[js] = v
        self.t[js], self.drift[js] = t, drift
        self.residual[js], self.energy[js] = out.loop_residual, out.energy

    def truncate(self, rows: int) -> None:
        """Keep the first ``rows`` rows (a run that ended early, after a detected fault)."""
        self.rows = {k: v[:rows] for k, v in self.rows.items()}
        self.drive = {k: v[:rows] for k, v in self.drive.items()}
        if self.bed_factor is not None:
            self.bed_factor = self.bed_factor[:rows]
        if self.css_loop is not None:
            self.css_loop = self.css_loop[:rows]
        self.t, self.drift = self.t[:rows], self.drift[:rows]
        self.residual, self.energy = self.residual[:rows], self.energy[:rows]

    # -- the result -----------------------------------------------------------------------------
    def result(self, trajectory, meta: dict, bed, backend: str) -> SimulationResult:
        """The run's :class:`SimulationResult`: the reference at the recorded times, and with a
        bed the closed-side settings of the run and of the reference."""
        r = self.rows
        Xr, Xdr, _ = trajectory(self.t)
        chain = {k: r[k] for k in _CHAIN} if self.sampled else {}
        if self.css_loop is not None:  # the reference the controller tracked: raised by it
            Xr = np.array(Xr, dtype=float)
            Xr[:, 2] += self.css_loop[:, 1]
            chain["css_loop"] = self.css_loop
        if bed is not None:
            chain["css"] = closed_side_record(self.c.params.chamber, r["X"], Xr,
                                              "numpy" if backend == "numpy" else "auto",
                                              None if self.wear is None else
                                              np.array([self.wear(t) for t in self.t]))
            after = self.t >= self.cfg.soft_start  # the gyration, not its soft start
            meta["oss_reference"] = open_side_reference(self.c.params.chamber,
                                                        Xr[after] if after.any() else Xr)
        if self.bed_factor is not None:
            chain["bed_factor"] = self.bed_factor
        if self.sampled and self.cfg.sensing != "encoders":
            chain["l_measured"] = None
        return SimulationResult(t=self.t, X=r["X"], Xd=r["Xd"], X_d=Xr, Xd_d=Xdr, tau=r["tau"],
                                leg_lengths=r["legs"], loop_residual=self.residual,
                                loop_drift=self.drift, energy=self.energy, leg_rates=r["rates"],
                                external_load=r["load"], material_load=r["bed"], meta=meta,
                                drive_states=self.drive or None, **chain)
