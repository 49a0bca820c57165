"""``crusher-pin modes``: the elastic machine's natural frequencies at home and along the
gyration, with or without the bed's linearised stiffness (docs/elasticity.md, Modes).

At each phase of the gyration the machine is linearised about the reference pose at rest
("frozen" in time): the bed, when there is one, pushes with its force at the reference pose and
velocity, and adds its stiffness ∂F/∂X and damping ∂F/∂Ẋ there; the drives hold the bed's
force (the static equilibrium), and are held for the modes.
"""

from __future__ import annotations

import csv
import io as _io
import json
from pathlib import Path

import numpy as np

from .. import io
from ..machine.as_built import REFERENCE_COMPLIANCE, plant_parameters
from ..machine.model import build
from ..machine.modes import natural_modes
from ..machine.parameters import CrusherParameters, default_parameters
from ..sim.setup import material_load, resolve_config

#: the gyration's phases at which the machine is linearised
PHASES = 12


def machine(plant_params: CrusherParameters | None = None) -> CrusherParameters:
    """The machine whose modes are asked for: ``plant_params``, or the published design with
    the reference compliance (:data:`~crusher_pin.machine.as_built.REFERENCE_COMPLIANCE`)."""
    if plant_params is not None:
        return plant_params
    return plant_parameters(default_parameters(), REFERENCE_COMPLIANCE)


def closed_loop(crusher, X, loop: dict) -> dict:
    """The sampled ADRC loop's figures at pose X (:func:`~crusher_pin.sim.sampled_loop.adrc_loop`
    with the settings ``loop``) and its poles as continuous frequencies [Hz] and damping
    ratios (s = ln z · rate), ascending, the real ones and those at the origin left out."""
    from ..sim.sampled_loop import adrc_loop

    a = adrc_loop(crusher, X=X, **loop)
    s = np.log(a.poles[(np.abs(a.poles) > 0) & (a.poles.imag >= 0)].astype(complex)) * a.rate
    s = s[np.abs(s.imag) > 1e-9]
    order = np.argsort(np.abs(s))
    return {**a.as_dict(), "pole_frequencies_hz": (np.abs(s[order]) / (2 * np.pi)).tolist(),
            "pole_damping_ratios": (-s[order].real / np.abs(s[order])).tolist()}


def gyration_modes(params: CrusherParameters, scenario: str = "nominal",
                   trajectory: str | None = None, held: str = "drives",
                   phases: int = PHASES, loop: dict | None = None) -> dict:
    """{"home": modes, "gyration": [modes at each phase], "machine": ..., "held": ...}: each
    modes a dict of ``frequencies_hz`` (ascending), ``damping_ratios``, the pose and the
    drives' forces; the gyration's also its ``phase_deg``. ``scenario = "crushing"`` adds the
    bed's force, stiffness and damping at the reference state. ``loop`` (the settings of
    :func:`~crusher_pin.sim.sampled_loop.adrc_loop`: rate, delay, omega_c, omega_o,
    encoder_side) adds each pose's ``closed_loop``: the linearised sampled ADRC loop."""
    settings = {"scenario": scenario}
    if trajectory is not None:
        settings["trajectory"] = trajectory
    cfg = resolve_config(None, **settings)
    crusher = build(params)
    from ..control.trajectory import PrecessionTrajectory

    traj = PrecessionTrajectory(cfg.d, cfg.theta, cfg.omega, params=params)
    bed = material_load(cfg, crusher, traj)
    home = natural_modes(crusher, held=held).as_dict()
    if loop is not None:
        home["closed_loop"] = closed_loop(crusher, params.home_pose, loop)
    out = {"home": home, "gyration": [],
           "held": held, "scenario": scenario, "trajectory": cfg.trajectory,
           "machine": {"freedoms": crusher.freedoms, "springs": crusher.springs,
                       **{k: getattr(params, k) for k in REFERENCE_COMPLIANCE}}}
    period = 2 * np.pi / abs(cfg.omega)
    for k in range(phases):
        t = period * (2.0 + k / phases)  # past the soft start and the bed's feed ramp
        X, Xd, _ = traj(t)
        X, Xd = np.asarray(X, dtype=float), np.asarray(Xd, dtype=float)
        load = None if bed is None else (lambda Xp, Xdp, t=t, Xd=Xd: bed(t, Xp, Xd + Xdp))
        m = natural_modes(crusher, X, held=held, load=load)
        row = {"phase_deg": 360.0 * k / phases, **m.as_dict()}
        if loop is not None:  # the loop at the pose at rest (the bed left out)
            row["closed_loop"] = closed_loop(crusher, X, loop)
        out["gyration"].append(row)
    return out


def table(result: dict, modes: int = 6) -> str:
    """The first ``modes`` frequencies at home and their range along the gyration."""
    home = result["home"]["frequencies_hz"][:modes]
    along = np.array([g["frequencies_hz"][:modes] for g in result["gyration"]])
    lines = [f"{'mode':>4}  {'home [Hz]':>10}  {'gyration [Hz]':>20}  {'damping':>8}"]
    for k, f in enumerate(home):
        lines.append(f"{k + 1:>4}  {f:>10.1f}  {along[:, k].min():>9.1f} … "
                     f"{along[:, k].max():<8.1f}  {result['home']['damping_ratios'][k]:>8.4f}")
    cl = result["home"].get("closed_loop")
    if cl is not None:
        worst = max(g["closed_loop"]["spectral_radius"] for g in result["gyration"])
        pm = "none" if cl["phase_margin_deg"] is None else f"{cl['phase_margin_deg']:.1f}°"
        rho = max(worst, cl["spectral_radius"])
        verdict = "stable" if rho < 1 else "UNSTABLE"
        lines.append(f"closed loop ({cl['rate_hz']:g} Hz, {cl['encoder_side']} encoders): "
                     f"spectral radius {cl['spectral_radius']:.4f} at home, {worst:.4f} at "
                     f"worst along the gyration ({verdict}); Ms {cl['ms']:.2f}, phase margin "
                     f"{pm}")
    return "\n".join(lines)


def csv_text(result: dict) -> str:
    """One row a mode and a pose: pose, phase_deg, mode, frequency_hz, damping_ratio."""
    buf = _io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["pose", "phase_deg", "mode", "frequency_hz", "damping_ratio"])
    rows = [("home", "", result["home"])] + [(f"gyration_{k}", g["phase_deg"], g)
                                              for k, g in enumerate(result["gyration"])]
    for name, phase, m in rows:
        for k, (f, z) in enumerate(zip(m["frequencies_hz"], m["damping_ratios"])):
            w.writerow([name, phase, k + 1, repr(f), repr(z)])
    return buf.getvalue()


def plot(result: dict, path: Path, modes: int = 12) -> None:
    """Frequency of the first ``modes`` modes against the gyration's phase."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    phase = [g["phase_deg"] for g in result["gyration"]]
    freqs = np.array([g["frequencies_hz"][:modes] for g in result["gyration"]])
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for k in range(freqs.shape[1]):
        ax.plot(phase, freqs[:, k], "o-", ms=3, label=f"mode {k + 1}")
    ax.set_yscale("log")
    ax.set_xlabel("gyration phase [deg]")
    ax.set_ylabel("natural frequency [Hz]")
    held = "nothing" if result["held"] == "none" else f"the {result['held']}"
    ax.set_title(f"natural frequencies with {held} held: {result['scenario']}, "
                 f"{result['trajectory']} operating point", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, format="png", dpi=110)
    plt.close(fig)


def write(result: dict, out: Path) -> list[Path]:
    """modes.json, modes.csv and modes.png into ``out`` (one set, atomically)."""
    return io.write_set(out / "modes", {
        "modes.json": lambda tmp: tmp.write_text(json.dumps(result, indent=2) + "\n"),
        "modes.csv": lambda tmp: tmp.write_text(csv_text(result)),
        "modes.png": lambda tmp: plot(result, tmp)})


#: a mode is drawn with its largest mantle translation this big [m] (or rotation × the
#: mantle hinge radius), once a second, for three seconds
MODE_AMPLITUDE = 2e-3
MODE_SECONDS = 3.0


def mode_result(params: CrusherParameters, number: int, held: str = "drives",
                frames_per_second: float = 60.0):
    """Mode ``number`` (1 = the lowest) of the machine at home as a
    :class:`~crusher_pin.sim.result.SimulationResult` the viewer animates: the mantle's pose
    X* + a·sin(2π·t)·shape over :data:`MODE_SECONDS` (the mode slowed to 1 Hz; a sized so that
    its largest motion is :data:`MODE_AMPLITUDE`), the reference the rest pose, the drives'
    static forces; ``meta`` names the mode and its frequency. Raises
    :class:`~crusher_pin.errors.ConfigurationError` for a number that is no mode."""
    from ..errors import ConfigurationError
    from ..sim.result import SimulationResult

    crusher = build(params)
    m = natural_modes(crusher, held=held)
    count = len(m.frequencies_hz)
    if isinstance(number, bool) or not isinstance(number, int) or not 1 <= number <= count:
        raise ConfigurationError(f"--mode {number!r}: this machine has {count} modes with the "
                                 f"{held} held (1 … {count})")
    shape = m.shapes[number - 1][:6].copy()
    size = max(float(np.abs(shape[:3]).max()),
               float(np.abs(shape[3:]).max()) * params.mantle_radius)
    if size < 1e-9:
        raise ConfigurationError(f"--mode {number}: the mantle does not move in it (a mode of "
                                 f"the springs alone: {', '.join(crusher.springs[:2])}, ...)")
    t = np.arange(0.0, MODE_SECONDS, 1.0 / frames_per_second)
    X = m.pose + np.outer(np.sin(2 * np.pi * t), shape * (MODE_AMPLITUDE / size))
    Xd = np.gradient(X, t, axis=0)
    rest = np.broadcast_to(m.pose, X.shape).copy()
    n = len(t)
    legs = np.array([crusher.leg_lengths(x) for x in X])
    meta = {"controller": f"mode {number} of {count}",
            "scenario": f"{m.frequencies_hz[number - 1]:.1f} Hz, damping "
                        f"{m.damping_ratios[number - 1]:.3f}, the {held} held (slowed to 1 Hz)",
            "mode": number, "frequency_hz": float(m.frequencies_hz[number - 1]),
            "damping_ratio": float(m.damping_ratios[number - 1]), "held": held,
            "d": 0.0, "theta": 0.0, "omega": 2 * np.pi}  # no gyration: the mode, at 1 Hz
    return SimulationResult(t=t, X=X, Xd=Xd, X_d=rest, Xd_d=np.zeros_like(X),
                            tau=np.tile(m.forces, (n, 1)), leg_lengths=legs,
                            loop_residual=np.zeros(n), loop_drift=np.zeros(n),
                            energy=np.zeros(n), meta=meta)
