"""The two FMUs' variable tables and the constant data their C code is compiled with.

:func:`plant_table`: the machine of a parameter file (the TOML's values, so a calibrated or
as-built machine exports too) with its start state, the paper's disturbance and the material
bed (off unless their scales are set), the integrator's tolerance. :func:`controller_table`:
a digital controller (:class:`~crusher_pin.control.chain.DigitalController`) as its compiled
step takes it: the law and its gains, the believed machine, the reference, the encoder
offsets, the delay; its observer's matrices and its bed model are compiled in (they depend on
the sample rate, fixed by the export).
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigurationError
from ..loads.disturbance import PAPER_DISTURBANCE
from ..machine import kinematics
from .variables import POSE, POSE_UNITS, RATE_UNITS, Table, model_block, pose_names

#: [m, rad] the plant's default local error of the pose per substep (CHOSEN: the figures of
#: validation/fmu_crosscheck.py do not move when it is divided by ten)
PLANT_TOLERANCE = 1e-9
#: [s] the plant integrator's longest substep (CHOSEN: 1 ms, a hundredth of the fastest
#: gyration's period, 169 ms at 356 rpm; error control shortens it where it must)
PLANT_MAX_SUBSTEP = 1e-3
#: [m] the encoders' quantum the plant's readings e1 ... e6 are rounded to (sim.config's default)
ENCODER_RESOLUTION = 1e-6


def plant_table(params, trajectory, bed=None, X0=None, Xd0=None) -> tuple[Table, dict]:
    """(the plant FMU's table, its C data) for machine ``params``
    (:class:`~crusher_pin.CrusherParameters`) running ``trajectory`` (the disturbance's
    default frequency is its ω); ``bed`` a :class:`~crusher_pin.loads.MaterialLoad` of scale 1
    with a packed twin (None: the FMU has no bed); the start state (default: home at rest)."""
    from ..machine.lagrange import LagrangeModel

    geo = kinematics.geometry_from_params(params)
    X0 = np.array(params.home_pose if X0 is None else X0, dtype=float)
    Xd0 = np.zeros(6) if Xd0 is None else np.array(Xd0, dtype=float)
    legs0 = kinematics.leg_lengths(geo, X0)
    t = Table()
    t.add("FMU_R_TAU", [f"tau{i}" for i in range(1, 7)], "input", 0.0, "N",
          [f"force of leg {i} (positive: extending), held over a step" for i in range(1, 7)])
    t.add("FMU_R_POSE", pose_names(), "output", X0, POSE_UNITS,
          [f"mantle pose {n} (origin [m], Z-Y-X Euler angles [rad], base frame)" for n in POSE])
    t.add("FMU_R_RATE", pose_names(suffix="_dot"), "output", Xd0, RATE_UNITS,
          [f"rate of {n}" for n in POSE])
    t.add("FMU_R_LEG", [f"l{i}" for i in range(1, 7)], "output", legs0, "m",
          [f"length of leg {i} (hinge to hinge)" for i in range(1, 7)])
    t.add("FMU_R_LEG_RATE", [f"ld{i}" for i in range(1, 7)], "output", 0.0, "m/s",
          [f"rate of leg {i}'s length" for i in range(1, 7)])
    offsets = np.asarray(params.encoder_offsets, dtype=float)
    t.add("FMU_R_READING", [f"e{i}" for i in range(1, 7)], "output",
          np.rint((legs0 + offsets) / ENCODER_RESOLUTION) * ENCODER_RESOLUTION, "m",
          [f"leg {i}'s encoder reading, round((l{i} + encoder_offset{i}) / encoder_resolution) "
           f"x encoder_resolution (ties to even; resolution 0: not rounded)"
           for i in range(1, 7)])
    t.add("FMU_R_BED", pose_names("bed_Q"), "output", 0.0,
          ("N", "N", "N", "N.m", "N.m", "N.m"),
          [f"the material bed's generalized force on {n} (Q_bed: force at the mantle "
           f"origin, base axes; moment as E^T m)" for n in POSE])
    model_block(t, "FMU_R_MODEL", LagrangeModel(params, backend="numpy").compiled_parameters,
                "the machine's")
    t.add("FMU_R_STROKE_MIN", ["stroke_min"], "parameter", geo.stroke_min, "m",
          "shortest leg length: a step that ends below it is an error")
    t.add("FMU_R_STROKE_MAX", ["stroke_max"], "parameter", geo.stroke_max, "m",
          "longest leg length: a step that ends beyond it is an error")
    t.add("FMU_R_X0", pose_names(suffix="0"), "parameter", X0, POSE_UNITS,
          [f"start pose {n}" for n in POSE])
    t.add("FMU_R_XD0", pose_names(suffix="_dot0"), "parameter", Xd0, RATE_UNITS,
          [f"start rate of {n}" for n in POSE])
    t.add("FMU_R_ENCODER_OFFSET", [f"encoder_offset{i}" for i in range(1, 7)], "parameter",
          offsets, "m", [f"the zero offset of leg {i}'s encoder (the machine's)"
                         for i in range(1, 7)])
    t.add("FMU_R_ENCODER_RESOLUTION", ["encoder_resolution"], "parameter", ENCODER_RESOLUTION,
          "m", "the encoders' quantum (0: readings not rounded)")
    t.add("FMU_R_DIST_SCALE", ["disturbance_scale"], "parameter", 0.0, "",
          "x the paper's disturbance d(t) (0: none; 1: the 'disturbed' scenario)")
    t.add("FMU_R_DIST_FREQUENCY", ["disturbance_frequency"], "parameter",
          float(trajectory.omega), "rad/s", "the disturbance's frequency (default: the "
          "gyration's)")
    t.add("FMU_R_DIST_AMPLITUDE", [f"disturbance_a{i}" for i in range(1, 7)], "parameter",
          PAPER_DISTURBANCE, ("N", "N", "N", "N.m", "N.m", "N.m"),
          ["the disturbance's amplitude on x (sin)", "on y (cos)", "on z (sin)",
           "on alpha (cos)", "on beta (sin)", "on gamma (sin)"])
    t.add("FMU_R_BED_SCALE", ["bed_scale"], "parameter", 0.0, "",
          "x the material bed's pressure (0: no bed; 1: the parameter file's calibrated bed)"
          if bed is not None else "x the material bed's pressure: this FMU has no bed, 0 only")
    t.add("FMU_R_BED_RAMP", ["bed_ramp"], "parameter",
          float(bed.ramp) if bed is not None else 1.0, "s",
          "the bed's feed ramp, 1/2 (1 - cos(pi t / bed_ramp)) until bed_ramp")
    t.add("FMU_R_TOLERANCE", ["tolerance"], "parameter", PLANT_TOLERANCE, "m",
          "the integrator's local error of the pose per substep [m, rad]")
    t.add("FMU_R_MAX_SUBSTEP", ["max_substep"], "parameter", PLANT_MAX_SUBSTEP, "s",
          "the integrator's longest substep")
    t.add("FMU_I_SUBSTEPS", ["substeps"], "output", 0, "",
          "the integrator's accepted substeps since initialization", type_="Integer")
    t.check()
    packed = None if bed is None else np.asarray(bed.packed, dtype=float).copy()
    if bed is not None:
        if packed is None:
            raise ConfigurationError("the bed has no packed twin (the compiled twins are not "
                                     "built): the plant FMU cannot carry it")
        packed[8] = 1.0  # the bed's scale: the FMU's bed_scale multiplies its load
    return t, {"fmu_bed": packed}


#: the laws' parameter names and units, after their kind (crusher_pin/_ext/laws.h)
LAW_NAMES = {
    0: ([f"Kp{i}" for i in range(1, 7)] + [f"Kd{i}" for i in range(1, 7)] + ["force_limit"],
        ["1/s2"] * 6 + ["1/s"] * 6 + ["N"],
        [f"computed torque: proportional gain on {n}" for n in POSE]
        + [f"computed torque: derivative gain on {n}" for n in POSE]
        + ["saturates every force at +-force_limit (0: none)"]),
    1: (["alpha", "K", "rho", "eps", "force_limit"], ["1/s", "", "", "", "N"],
        ["robust law: the sliding surface's slope", "robust law: its gain K",
         "robust law: the uncertainty bound beta rho_f", "robust law: the boundary layer",
         "saturates every force at +-force_limit (0: none)"]),
    2: (["kp", "kd", "force_limit"], ["1/s2", "1/s", "N"],
        ["ADRC: proportional gain (every coordinate)", "ADRC: derivative gain",
         "saturates every force at +-force_limit (0: none)"]),
}


def controller_table(dc, X0=None, Xd0=None, hold: bool = False) -> tuple[Table, dict, int]:
    """(the controller FMU's table, its C data, its law's kind) for the digital controller
    ``dc`` as its compiled step takes it, started with the estimate at (X0, Ẋ0) (default:
    home at rest), ``hold``: its delay line at the holding force (a soft start's). Refused
    (:class:`ConfigurationError`) what the FMU does not carry: a pose sensor (it reads leg
    encoders), a supervisor, a bed estimator, a CSS loop, deflection compensation, a law
    without a compiled twin."""
    from ..control.chain.compiled import _law, _trajectory, compiled_step

    for what, has in (("supervisor", dc.supervisor), ("bed estimator", dc.estimator),
                      ("CSS loop", dc.css_loop), ("deflection compensation", dc.compliance),
                      ("injected faults", dc.faults)):
        if has is not None:
            raise ConfigurationError(f"the controller FMU carries no {what}: export a run "
                                     f"without it")
    if dc.sensor.kind != "encoders":
        raise ConfigurationError("the controller FMU reads the leg encoders: export with "
                                 "sensing = 'encoders'")
    if compiled_step(dc) is None:
        raise ConfigurationError("this controller has no compiled step (a law of your own, "
                                 "or the NumPy backend): the FMU carries only CTC, the robust "
                                 "law and ADRC")
    kind, vector = _law(dc.law)
    vector = np.asarray(vector, dtype=float)
    params = dc.model.params
    X0 = np.array(params.home_pose if X0 is None else X0, dtype=float)
    Xd0 = np.zeros(6) if Xd0 is None else np.array(Xd0, dtype=float)
    geo = dc.geometry
    offsets = np.asarray(dc.offsets, dtype=float)
    readings0 = kinematics.leg_lengths(geo, X0) + offsets
    t = Table()
    t.add("FMU_R_READING", [f"l{i}" for i in range(1, 7)], "input", readings0, "m",
          [f"reading of leg {i}'s encoder at the communication point (length + its zero "
           f"offset)" for i in range(1, 7)])
    t.add("FMU_R_COMMAND", [f"tau{i}" for i in range(1, 7)], "output", 0.0, "N",
          [f"force command of leg {i} acting from this communication point to the next "
           f"(after the delay line)" for i in range(1, 7)])
    t.add("FMU_R_ESTIMATE", pose_names(suffix="_hat"), "output", X0, POSE_UNITS,
          [f"the observer's estimate of {n}" for n in POSE])
    t.add("FMU_R_RATE_ESTIMATE", pose_names(suffix="_dot_hat"), "output", Xd0, RATE_UNITS,
          [f"the observer's estimate of {n}'s rate" for n in POSE])
    names, units, desc = LAW_NAMES[kind]
    if kind in (0, 1):  # the vector starts with its kind
        t.add("FMU_R_LAW", ["law_code"], "calculated", vector[0], "",
              "the law (0 computed torque, 1 robust), fixed by the export")
        t.add(None, names, "parameter", vector[1:], units, desc)
    else:
        t.add("FMU_R_LAW", names, "parameter", vector, units, desc)
    model_block(t, "FMU_R_MODEL", dc.model.compiled_parameters, "the controller's believed")
    t.add("FMU_R_STROKE_MIN", ["stroke_min"], "parameter", geo.stroke_min, "m",
          "shortest leg length: a reading (less its offset) below it is refused")
    t.add("FMU_R_STROKE_MAX", ["stroke_max"], "parameter", geo.stroke_max, "m",
          "longest leg length: a reading (less its offset) beyond it is refused")
    traj = np.asarray(_trajectory(dc).compiled_parameters, dtype=float)
    t.add("FMU_R_TRAJECTORY", ["d", "theta", "omega", "z_suspension", "soft_start"]
          + pose_names("start_"), "parameter", traj,
          ["m", "rad", "rad/s", "m", "s"] + list(POSE_UNITS),
          ["the reference: suspension point above the mantle hinge plane",
           "the eccentric angle", "the gyration rate", "the suspension point's height (base "
           "frame)", "the blend from the start pose into the gyration (0: none)"]
          + [f"the reference's start pose {n}" for n in POSE])
    t.add("FMU_R_OFFSETS", [f"offset{i}" for i in range(1, 7)], "parameter", offsets, "m",
          [f"the zero offset of leg {i}'s encoder the controller believes" for i in range(1, 7)])
    t.add("FMU_R_X0", pose_names(suffix="0"), "parameter", X0, POSE_UNITS,
          [f"the estimate of {n} at power-up" for n in POSE])
    t.add("FMU_R_XD0", pose_names(suffix="_dot0"), "parameter", Xd0, RATE_UNITS,
          [f"the estimate of {n}'s rate at power-up" for n in POSE])
    bed = dc.bed
    # the constant-disturbance observer has closed forms (observer.transition, current_gains),
    # which the C evaluates: its rate and bandwidth are parameters; a harmonic model's matrices
    # need a matrix exponential, done here: fixed by the export
    tunable = "parameter" if dc.observer.size == 3 else "calculated"
    t.add("FMU_R_RATE_HZ", ["sample_rate"], tunable, dc.rate, "Hz",
          "the sample rate: the communication step is its period"
          + ("" if tunable == "parameter" else " (fixed: the observer's harmonic model was "
                                               "discretised for it)"))
    t.add("FMU_R_OBSERVER_BANDWIDTH", ["observer_bandwidth"], tunable,
          dc.observer.omega_o, "rad/s", "the extended state observer's bandwidth (its three "
          "error poles at exp(-observer_bandwidth / sample_rate))")
    t.add("FMU_R_BED_RAMP", ["bed_ramp"], "calculated",
          0.0 if bed is None else float(bed.ramp), "s",
          "the bed model's feed ramp (0: the controller has no bed model)")
    t.add("FMU_I_DELAY", ["delay"], "parameter", int(dc.delay.delay), "",
          "samples between a command's computation and its action (0 ... 64)", type_="Integer")
    t.add("FMU_I_HOLD", ["hold"], "parameter", int(bool(hold)), "",
          "1: the delay line starts at the force holding the start pose; 0: at the first "
          "command", type_="Integer")
    t.add("FMU_I_ITERATIONS", ["iterations"], "output", 0, "",
          "the forward kinematics' Newton iterations at the last sample", type_="Integer")
    t.check()
    obs = dc.observer
    data = {"fmu_Phi": np.ravel(obs.Phi), "fmu_Gamma": np.ravel(obs.Gamma),
            "fmu_L": np.ravel(obs.L), "fmu_fvec": np.ravel(obs.disturbance_weights),
            "fmu_states": int(obs.size),
            "fmu_bed": None if bed is None else np.asarray(bed.packed, dtype=float)}
    return t, data, int(kind)
