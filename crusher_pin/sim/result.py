"""Simulation results that check, save, load and plot themselves."""

from __future__ import annotations

import csv
import io as _io
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import io
from ..errors import ResultError

DOF = ("x", "y", "z", "alpha", "beta", "gamma")
UNITS = ("m", "m", "m", "rad", "rad", "rad")
SYMBOLS = ("x", "y", "z", "α", "β", "γ")  # the paper's


@dataclass(frozen=True)
class Tolerance:
    """How close two runs' :meth:`SimulationResult.metrics` must be: every per-DOF RMS and max
    error within ``relative``·|ref| + ``position`` [m] / ``orientation`` [rad], except where
    the reference's RMS of that DOF is below ``floor`` [m, rad] (a reference that tracks
    exactly, as robust/nominal): there within ``floor`` absolute; both ends of the force
    range within ``force_relative``·|ref| + ``force`` [N]."""

    relative: float
    position: float
    orientation: float
    force_relative: float
    force: float
    floor: float = 0.0

    def describe(self) -> str:
        """The criterion in words."""
        text = (f"{self.relative:.0%} + {self.position * 1e6:g} µm / "
                f"{self.orientation * 1e6:g} µrad per error metric")
        if self.floor:
            text += (f" ({self.floor * 1e6:g} µm / µrad absolute where the reference's RMS is "
                     f"below that)")
        return text + f", {self.force_relative:.0%} + {self.force:g} N per end of the force range"


#: the engine's convergence criterion (against a step-converged reference): 2 % + 0.01 µm /
#: 0.01 µrad, 0.1 µm / µrad absolute where the reference tracks below that, forces 1 % + 2 N
CONVERGENCE_TOLERANCE = Tolerance(0.02, 1e-8, 1e-8, 0.01, 2.0, floor=1e-7)
#: agreement of two different engines (MuJoCo against Pinocchio): 3 % + 1.5 µm / 2 µrad, 3 % + 10 N
ENGINE_AGREEMENT = Tolerance(0.03, 1.5e-6, 2e-6, 0.03, 10.0)
_ARRAYS = ("t", "X", "Xd", "X_d", "Xd_d", "tau", "leg_lengths", "loop_residual", "loop_drift",
           "energy")
#: arrays of later versions: a result without them reads them as absent (None)
_OPTIONAL = ("leg_rates", "external_load", "material_load", "tau_cmd", "X_hat", "l_measured",
             "css", "bed_factor", "css_loop")
_WIDTH = {"t": None, "loop_residual": None, "loop_drift": None, "energy": None, "css": 2,
          "bed_factor": 2, "css_loop": 2}
#: a real drive's states are saved as ``drive_<name>`` arrays, (N, 6) each
_DRIVE = "drive_"


#: metadata every result carries (what metrics, the viewer and the reports read)
REQUIRED_META = {"controller": str, "scenario": str, "d": float, "theta": float, "omega": float}
POSE_REACH = 1.0  # [m, rad] a loaded pose this far from home is not the crusher's


def _check_loaded(path: Path, arrays: dict, meta: dict) -> None:
    """A loaded result is checked like a fresh one: finite arrays, time strictly increasing,
    poses near the machine (within POSE_REACH of home), metadata complete and typed.
    :class:`ResultError` names the array or key and what is wrong."""
    for k, v in arrays.items():
        if not np.all(np.isfinite(v)):
            bad = np.argwhere(~np.isfinite(v))[0]
            raise ResultError(f"{path}: array {k} is not finite (at index {bad.tolist()})")
    t = arrays["t"]
    if len(t) > 1 and np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0))
        raise ResultError(f"{path}: time does not increase at sample {k + 1} ({t[k]:.6g} s -> "
                          f"{t[k + 1]:.6g} s)")
    for k in ("X", "X_d"):
        off = float(np.abs(arrays[k] - arrays[k][:1]).max())
        if off > POSE_REACH or np.abs(arrays[k][:, :2]).max() > POSE_REACH:
            raise ResultError(f"{path}: array {k} holds poses {off:.3g} m/rad apart or off the "
                              f"machine's axis by more than {POSE_REACH:g}: not a run of this "
                              f"machine")
    for key, kind in REQUIRED_META.items():
        value = meta.get(key)
        ok = isinstance(value, str) if kind is str else (
            isinstance(value, (int, float)) and not isinstance(value, bool)
            and np.isfinite(value))
        if not ok:
            raise ResultError(f"{path}: its metadata has no valid {key!r} (got {value!r}); a "
                              f"result written by SimulationResult.save has one")


@dataclass
class SimulationResult:
    """A closed-loop run, sampled at ``t`` [s].

    ``X``, ``Xd`` measured pose and rate; ``X_d``, ``Xd_d`` the reference;
    ``tau`` actuator forces [N]; ``leg_lengths`` [m]; ``loop_drift`` the
    largest loop-closure error an integration step left in the recording
    interval before the projection removed it [m] (the honest loop figure);
    ``loop_residual`` the loop error of the recorded, projected state [m]
    (~1e-16 by construction, a check of the projection only); ``energy`` the
    plant's kinetic + gravitational energy [J]; ``leg_rates`` l̇ [m/s];
    ``external_load`` the whole load on the plant (disturbance and material bed) and
    ``material_load`` the bed's part, generalized forces on X [N, N·m] like the
    disturbance; ``meta`` the settings and the integrator's statistics.

    A sampled run (a control rate) also records its digital controller, held between
    samples: ``tau_cmd`` the commanded forces [N] (``tau`` is what the legs applied, after
    the delay, the force lag and saturation), ``X_hat`` its pose estimate [m, rad] and, on
    encoders, ``l_measured`` the leg readings it used [m].

    A run with a material bed records the closed-side setting, ``css`` (N, 2) [m]: the
    smallest liner gap of the discharge ring over the circumference at the run's pose and at
    the reference's (:meth:`~crusher_pin.machine.chamber.Chamber.closed_side`).

    A run whose controller learns the bed (``bed_estimator``) records ``bed_factor`` (N, 2):
    the plant's bed over the calibrated one (its profile, 1 without) and the controller's
    estimate of it (docs/crushing.md).

    A run that holds the CSS at a setpoint (``css_setpoint``) records ``css_loop`` (N, 2): the
    setpoint [m] and the height [m] its outer loop raised the reference by (``X_d`` is the
    reference so raised, the one the pose loop tracked).

    A run on real drives (``drive = "hydraulic"`` or ``"electromechanical"``) records their
    states, ``drive_states`` {name: (N, 6)}, units in the names (``pressure_a_pa``,
    ``spool``, ``current_a``, ...); ``meta["drive"]`` names the drive, the state a viewer
    shows and its range (tank … supply, ± the peak current).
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
    leg_rates: np.ndarray | None = None
    external_load: np.ndarray | None = None
    material_load: np.ndarray | None = None
    tau_cmd: np.ndarray | None = None
    X_hat: np.ndarray | None = None
    l_measured: np.ndarray | None = None
    css: np.ndarray | None = None
    bed_factor: np.ndarray | None = None
    css_loop: np.ndarray | None = None
    drive_states: dict | None = None
    meta: dict = field(default_factory=dict)

    @property
    def events(self) -> list[dict]:
        """What was injected and what the supervisor did (docs/faults.md):
        ``[{"kind", "leg", "time", "detected_at", "action", "cleared_at"}, ...]``, [] when
        clean (:func:`crusher_pin.sim.events.events`)."""
        return list(self.meta.get("events", []))

    @property
    def error(self) -> np.ndarray:
        """Tracking error X − X_d (N, 6) [m, rad]."""
        return self.X - self.X_d

    @property
    def max_loop_residual(self) -> float:
        """Largest loop-closure error of the recorded (projected) states [m]."""
        return float(np.max(self.loop_residual))

    @property
    def max_loop_drift(self) -> float:
        """Largest loop-closure error one integration step made before projection [m]."""
        return float(np.max(self.loop_drift))

    def metrics(self, t_from: float = 1.0) -> dict:
        """Per-DOF RMS and max |error| for t >= ``t_from`` and the final error, plus the
        largest per-step loop drift [m], the actuator force range [N] over the same window
        (``force_range``), the peak |force| [N] over the whole run, start-up at t = 0 included
        (``max_actuator_force``), and the wall time [s].

        The RMS is time-weighted, √(∫e²dt / T) by the trapezoidal rule, so it does not depend
        on how densely the run was recorded; the max is over the recorded samples. ``energy``
        is :meth:`cycle_energy` (None without whole cycles); ``energy_per_cycle`` [J],
        ``material_work_per_cycle`` [J] and ``mean_power`` [W] repeat its headline figures.
        """
        sel = self.t >= t_from - 1e-12
        if not sel.any():
            sel = np.ones_like(self.t, dtype=bool)
        t, e = self.t[sel], self.error[sel]
        out = {"t_from": t_from}
        for i, name in enumerate(DOF):
            out[name] = {"rms": _rms(t, e[:, i]), "max": float(np.max(np.abs(e[:, i]))),
                         "final": float(self.error[-1, i])}
        if self.X_hat is not None:  # the digital controller's pose estimate against the truth
            est = (self.X_hat - self.X)[sel]
            out["estimation"] = {name: {"rms": _rms(t, est[:, i]),
                                        "max": float(np.max(np.abs(est[:, i])))}
                                 for i, name in enumerate(DOF)}
        if self.tau_cmd is not None:
            out["command_range"] = [float(self.tau_cmd[sel].min()), float(self.tau_cmd[sel].max())]
        if self.css is not None:  # the closed-side setting against the reference motion's
            dev = self.css[sel, 0] - self.css[sel, 1]
            out["css"] = {"rms": _rms(t, dev), "max": float(np.max(np.abs(dev))),
                          "min": float(np.min(self.css[sel, 0])),
                          "reference": float(np.mean(self.css[sel, 1])),
                          "oss_reference": self.meta.get("oss_reference")}
            if self.css_loop is not None:  # against the operator's setpoint
                off = self.css[sel, 0] - self.css_loop[sel, 0]
                out["css"].update(setpoint_rms=_rms(t, off),
                                  setpoint_max=float(np.max(np.abs(off))))
        if self.bed_factor is not None:  # the learnt bed against the plant's
            err = self.bed_factor[sel, 1] - self.bed_factor[sel, 0]
            out["bed_factor"] = {"rms_error": _rms(t, err),
                                 "max_error": float(np.max(np.abs(err))),
                                 "final": float(self.bed_factor[-1, 1]),
                                 "final_true": float(self.bed_factor[-1, 0])}
        if self.drive_states:  # each drive state's range over the window and the whole run
            out["drive"] = {k: {"min": float(v[sel].min()), "max": float(v[sel].max()),
                                "min_run": float(v.min()), "max_run": float(v.max())}
                            for k, v in self.drive_states.items()}
        out["max_loop_drift"] = self.max_loop_drift
        out["max_loop_residual"] = self.max_loop_residual
        out["max_actuator_force"] = float(np.max(np.abs(self.tau)))
        out["force_range"] = [float(self.tau[sel].min()), float(self.tau[sel].max())]
        if "wall_time" in self.meta:
            out["wall_time"] = float(self.meta["wall_time"])
        out["energy"] = e = self.cycle_energy(t_from)
        for k in ("energy_per_cycle", "material_work_per_cycle", "mean_power"):
            out[k] = None if e is None else e[k]  # the headline figures, also at the top
        return out

    def cycle_energy(self, t_from: float = 1.0) -> dict | None:
        """Actuator work and power per gyration period T = 2π/ω, over the whole cycles
        after ``t_from`` (None without leg rates or a whole cycle).

        ``energy_per_cycle`` [J] is the net actuator work ∫Σ τ_i·l̇_i dt per cycle;
        ``positive_work_per_cycle`` and ``regenerated_work_per_cycle`` [J] its parts with
        τ_i·l̇_i > 0 and < 0 (the latter as a positive number); ``mean_power`` [W];
        ``material_work_per_cycle`` [J] the work done on the material bed, −∫Q·Ẋ dt;
        ``load_work_per_cycle`` the same for the whole external load; ``energy_change`` [J]
        the plant's mechanical energy over the cycles, per cycle, and ``balance`` [J] what
        the actuators' work leaves unexplained: W − W_load − ΔE per cycle (0 for an exact
        integration); ``peak_force_per_leg`` [N] and ``peak_speed_per_leg`` [m/s] against
        the URDF limits; ``saturated_fraction`` of the time any force is at its limit and
        ``saturated_fraction_per_leg`` each leg's (runs with actuator limits).
        """
        if self.leg_rates is None or "omega" not in self.meta:
            return None
        T = 2 * np.pi / abs(float(self.meta["omega"]))
        t0 = self.t[self.t >= t_from - 1e-12]
        if not t0.size:
            return None
        a = float(t0[0])
        k = int(np.floor((self.t[-1] - a) / T + 1e-9))
        if k < 1:
            return None
        b = a + k * T
        P = self.tau * self.leg_rates  # (N, 6) [W] per leg

        def integral(y) -> float:
            c = np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(self.t))])
            return float(np.interp(b, self.t, c) - np.interp(a, self.t, c))

        W = integral(P.sum(axis=1))
        pos = integral(np.maximum(P, 0.0).sum(axis=1))
        neg = -integral(np.minimum(P, 0.0).sum(axis=1))
        zeros = np.zeros(len(self.t))
        load = (zeros if self.external_load is None
                else -np.sum(self.external_load * self.Xd, axis=1))
        bed = (zeros if self.material_load is None
               else -np.sum(self.material_load * self.Xd, axis=1))
        W_load, W_bed = integral(load), integral(bed)
        dE = float(np.interp(b, self.t, self.energy) - np.interp(a, self.t, self.energy))
        sel = (self.t >= a - 1e-12) & (self.t <= b + 1e-12)
        limit = float(self.meta.get("effort_limit", np.nan))
        out = {"period": T, "cycles": k, "from": a, "to": b,
               "energy_per_cycle": W / k, "positive_work_per_cycle": pos / k,
               "regenerated_work_per_cycle": neg / k, "mean_power": W / (k * T),
               "material_work_per_cycle": W_bed / k, "load_work_per_cycle": W_load / k,
               "energy_change": dE / k, "balance": (W - W_load - dE) / k,
               "peak_force_per_leg": np.abs(self.tau[sel]).max(axis=0).tolist(),
               "peak_speed_per_leg": np.abs(self.leg_rates[sel]).max(axis=0).tolist(),
               "force_limit": limit, "speed_limit": float(self.meta.get("velocity_limit",
                                                                        np.nan)),
               "saturated_fraction": None}
        if self.meta.get("actuator_limits"):
            at = np.abs(self.tau[sel]) >= limit * (1 - 1e-12)
            out["saturated_fraction"] = float(np.mean(np.any(at, axis=1)))
            out["saturated_fraction_per_leg"] = np.mean(at, axis=0).tolist()
        return out

    def deviations(self, reference: SimulationResult, t_from: float = 1.0,
                   tolerance: Tolerance | tuple = CONVERGENCE_TOLERANCE) -> list[str]:
        """What of this run's :meth:`metrics` lies outside ``tolerance`` of a reference run's
        (empty: they agree). ``tolerance`` is a :class:`Tolerance`, or (relative, position
        [m], orientation [rad], force [N]) with the same relative part for the forces.
        """
        if not isinstance(tolerance, Tolerance):
            rel, pos, rot, force = tolerance
            tolerance = Tolerance(rel, pos, rot, rel, force)
        tol = tolerance
        m, r = self.metrics(t_from), reference.metrics(t_from)
        out = []
        for i, dof in enumerate(DOF):
            floor = r[dof]["rms"] < tol.floor
            for k in ("rms", "max"):
                a, b = m[dof][k], r[dof][k]
                allowed = (tol.floor if floor else
                           tol.relative * abs(b) + (tol.position if i < 3 else tol.orientation))
                if not abs(a - b) <= allowed:
                    out.append(f"{dof} {k} {a:.4g} vs {b:.4g} {UNITS[i]}")
        for a, b, end in zip(m["force_range"], r["force_range"], ("min", "max")):
            if not abs(a - b) <= tol.force_relative * abs(b) + tol.force:
                out.append(f"force {end} {a:.5g} vs {b:.5g} N")
        return out

    # -- persistence ----------------------------------------------------------------------
    def save(self, path: str | Path, metrics: bool = False, figure: bool = False) -> list[Path]:
        """Write the result set of ``path`` (.npz): the arrays, a .csv of the time series and,
        if asked, ``<name>_metrics.json`` and ``<name>_error.png``; then the set's manifest,
        last. Every file is written atomically and the set is whole or recognised as not
        (:meth:`load` checks the manifest). Returns the paths written."""
        path = Path(path)
        if path.suffix != ".npz":  # "run_x0.5" must not lose its ".5"
            path = path.with_name(path.name + ".npz")
        stem = path.with_suffix("")
        arrays = {k: getattr(self, k) for k in _ARRAYS}
        arrays.update({k: getattr(self, k) for k in _OPTIONAL if getattr(self, k) is not None})
        arrays.update({_DRIVE + k: v for k, v in (self.drive_states or {}).items()})
        meta = json.dumps(self.meta, default=_jsonable)

        def npz(tmp: Path) -> None:
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, meta=np.array(meta), **arrays)

        writers = {path.name: npz,
                   f"{stem.name}.csv": lambda tmp: tmp.write_text(self.to_csv())}
        if metrics:
            writers[f"{stem.name}_metrics.json"] = lambda tmp: tmp.write_text(
                json.dumps(self.metrics(), indent=2, sort_keys=True) + "\n")
        if figure:
            writers[f"{stem.name}_error.png"] = lambda tmp: self._figure(tmp)
        return io.write_set(stem, writers)

    def to_csv(self) -> str:
        """The time series as CSV text (one row a sample): pose, reference, forces, leg
        lengths and (when recorded) rates, the external load on X, a sampled run's commanded
        forces, pose estimate and leg readings, a real drive's states (``<name><leg>``), the
        loop figures and the energy."""
        buf = _io.StringIO()
        w = csv.writer(buf)
        extra = [k for k in ("leg_rates", "external_load", "tau_cmd", "X_hat", "l_measured",
                             "css", "bed_factor", "css_loop") if getattr(self, k) is not None]
        names = {"leg_rates": [f"ldot{i}" for i in range(1, 7)],
                 "external_load": [f"load_{n}" for n in DOF],
                 "tau_cmd": [f"tau_cmd{i}" for i in range(1, 7)],
                 "X_hat": [f"{n}_hat" for n in DOF],
                 "l_measured": [f"l_meas{i}" for i in range(1, 7)],
                 "css": ["css", "css_d"], "bed_factor": ["bed_factor", "bed_factor_hat"],
                 "css_loop": ["css_setpoint", "css_height_offset"]}
        states = self.drive_states or {}
        w.writerow(["t"] + [f"{n}" for n in DOF] + [f"{n}_d" for n in DOF]
                   + [f"tau{i}" for i in range(1, 7)] + [f"l{i}" for i in range(1, 7)]
                   + [c for k in extra for c in names[k]]
                   + [f"{k}{i}" for k in states for i in range(1, 7)]
                   + ["loop_residual", "loop_drift", "energy"])
        for k in range(len(self.t)):
            w.writerow([f"{self.t[k]:.6f}"] + [f"{x:.12g}" for x in self.X[k]]
                       + [f"{x:.12g}" for x in self.X_d[k]] + [f"{x:.9g}" for x in self.tau[k]]
                       + [f"{x:.12g}" for x in self.leg_lengths[k]]
                       + [f"{x:.9g}" for e in extra for x in getattr(self, e)[k]]
                       + [f"{x:.9g}" for v in states.values() for x in v[k]]
                       + [f"{self.loop_residual[k]:.3e}", f"{self.loop_drift[k]:.3e}",
                          f"{self.energy[k]:.9g}"])
        return buf.getvalue()

    @classmethod
    def load(cls, path: str | Path) -> SimulationResult:
        """Read a result written by :meth:`save`; :class:`ResultError` for a file that is not
        one (missing, truncated, empty, not an npz, wrong arrays) or whose set is incomplete."""
        path = Path(path)
        if not path.is_file():
            raise ResultError(f"result file not found: {path}")
        try:
            with np.load(path, allow_pickle=False) as f:
                missing = [k for k in (*_ARRAYS, "meta") if k not in f.files]
                if missing:
                    raise ResultError(f"{path} is not a crusher-pin result: it has no "
                                      f"{', '.join(missing)}")
                arrays = {k: np.asarray(f[k], dtype=float) for k in _ARRAYS}
                arrays.update({k: np.asarray(f[k], dtype=float) for k in _OPTIONAL
                               if k in f.files})
                arrays.update({k: np.asarray(f[k], dtype=float) for k in f.files
                               if k.startswith(_DRIVE)})
                meta = json.loads(str(f["meta"]))
        except ResultError:
            raise
        except Exception as exc:  # noqa: BLE001 - a foreign or damaged zip can raise anything
            # (BadZipFile, zlib.error, NotImplementedError for an unknown compression or zip
            # version, RuntimeError for an "encrypted" member, tokenize's error in a header)
            raise ResultError(f"{path} is not a readable crusher-pin result "
                              f"({type(exc).__name__}: {str(exc)[:120]})") from None
        n = arrays["t"].shape
        for k, v in arrays.items():  # the optional arrays are (N, 6) too, css (N, 2)
            width = _WIDTH.get(k, 6)
            want = n if width is None else n + (width,)
            if len(n) != 1 or n[0] < 1 or v.shape != want:
                raise ResultError(f"{path}: array {k} has shape {v.shape}, expected {want}")
        if not isinstance(meta, dict):
            raise ResultError(f"{path}: its metadata is not a table")
        io.check_set(path, path.with_suffix(""))
        _check_loaded(path, arrays, meta)
        states = {k[len(_DRIVE):]: arrays.pop(k) for k in list(arrays) if k.startswith(_DRIVE)}
        return cls(**arrays, drive_states=states or None, meta=meta)

    # -- plotting -------------------------------------------------------------------------
    def _figure(self, path: Path) -> None:
        """Write the error figure (PNG) to ``path`` directly (the set writer owns atomicity)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig = self.plot()
        fig.savefig(path, format="png", dpi=110)
        plt.close(fig)

    def plot(self, path: str | Path | None = None, label: str | None = None):
        """Six panels of the tracking error (mm, mrad); saved to ``path`` if given."""
        import matplotlib

        if path is not None:
            matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(3, 2, figsize=(10, 8), sharex=True)
        for i, ax in enumerate(axes.T.ravel()):
            ax.plot(self.t, 1e3 * self.error[:, i], lw=0.8, label=label)
            ax.set_ylabel(f"e_{SYMBOLS[i]} [{'mm' if i < 3 else 'mrad'}]")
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


def _rms(t: np.ndarray, x: np.ndarray) -> float:
    """Time-weighted RMS of samples x(t) (trapezoidal rule); |x| of a single sample."""
    if len(t) < 2:
        return float(np.abs(x).max())
    x2 = x * x
    return float(np.sqrt(np.sum(0.5 * (x2[1:] + x2[:-1]) * np.diff(t)) / (t[-1] - t[0])))


def _jsonable(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    return str(x)
