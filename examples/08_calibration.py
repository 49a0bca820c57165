"""Calibrate a machine as built (0.5 mm hinge errors and encoder offsets) from a 60-pose
campaign, and run ADRC on encoders believing the drawing and on the calibrated geometry."""

import numpy as np
from _common import duration

import crusher_pin as cp
from crusher_pin import calibration  # the calibration package (scipy), imported on use

if __name__ == "__main__":
    nominal = cp.default_parameters()
    machine = cp.plant_parameters(nominal, {"hinge_error": 5e-4, "encoder_offset": 5e-4,
                                            "seed": 7})
    result = calibration.calibrate(machine, nominal, poses=60, seed=7)
    rep = calibration.report(result.calibration, nominal, machine)
    print("pose from the readings along the gyration, RMS [µm, µrad]:")
    print("  the drawing :", np.round(1e6 * np.array(rep["nominal_pose_error_rms"]), 1))
    print("  calibrated  :", np.round(1e6 * np.array(rep["pose_error_rms"]), 2))
    plant = cp.build(machine)
    for label, believed in (("drawing", nominal), ("calibrated", result.calibration.params)):
        r = cp.simulate("adrc", "disturbed", duration(3.0, 1.5), crusher=plant,
                        model_params=believed, control_rate=2000.0, sensing="encoders",
                        control_delay=1)
        m = r.metrics()
        print(f"ADRC on the {label:10s}: x {1e6 * m['x']['rms']:7.1f} µm, "
              f"α {1e6 * m['alpha']['rms']:7.1f} µrad (the true error)")
