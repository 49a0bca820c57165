"""The crusher as two FMUs, connected by a master loop of a few lines of FMPy (needs the [fmu]
extra): the controller's force commands into the plant, the plant's encoder readings (its leg
lengths rounded to 1 µm) into the controller, at its 2 kHz; against simulate's own run of it.

What a Simulink or OpenModelica user does with their tool's FMU import (README, "Use it in
Simulink / OpenModelica"), here in Python."""

from pathlib import Path

import numpy as np
from _common import duration
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

import crusher_pin as cp
from crusher_pin.sim.fmu_export import export_fmus


def load(path):
    """An initialized co-simulation instance of the FMU at ``path`` and its value references."""
    md = read_model_description(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=Path(path).stem)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


if __name__ == "__main__":
    T, period = duration(3.0, 0.5), 1.0 / 2000.0
    plant_path, ctrl_path = export_fmus("fmus", duration=T)  # crusher-pin export --format fmu
    plant, p = load(str(plant_path))
    ctrl, c = load(str(ctrl_path))
    plant.setReal([p["disturbance_scale"]], [1.0])  # the paper's disturbance on
    plant.exitInitializationMode()
    ctrl.exitInitializationMode()
    legs, taus = [f"l{i}" for i in range(1, 7)], [f"tau{i}" for i in range(1, 7)]
    readings = [f"e{i}" for i in range(1, 7)]  # the plant's encoders
    pose = ["x", "y", "z", "alpha", "beta", "gamma"]
    X = []
    for k in range(int(round(T / period))):  # the master loop
        t = k * period
        ctrl.setReal([c[n] for n in legs], plant.getReal([p[n] for n in readings]))
        ctrl.doStep(t, period)
        plant.setReal([p[n] for n in taus], ctrl.getReal([c[n] for n in taus]))
        plant.doStep(t, period)
        X.append(plant.getReal([p[n] for n in pose]))
    for fmu in (plant, ctrl):
        fmu.terminate()
        fmu.freeInstance()
    ours = cp.simulate("adrc", "disturbed", T, dt=period, control_rate=2000.0, control_delay=1,
                       sensing="encoders")
    e = np.array(X) - ours.X_d[1:]
    sel = ours.t[1:] >= T / 3
    for name, err in (("FMUs", e[sel]), ("simulate", ours.error[1:][sel])):
        rms = np.sqrt(np.mean(err**2, axis=0))
        print(f"{name:8s} ADRC, 2 kHz, 1 µm encoders: RMS position "
              f"{1e6 * np.linalg.norm(rms[:3]):.2f} µm, orientation "
              f"{1e6 * np.linalg.norm(rms[3:]):.2f} µrad")
