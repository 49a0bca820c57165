"""The elastic crusher: springs in the legs and hinges, its natural frequencies with the drives
held, and ADRC on it with the encoders across the legs and on the drives (docs/elasticity.md)."""

import numpy as np
from _common import duration

import crusher_pin as cp
from crusher_pin.machine.modes import natural_modes
from crusher_pin.sim.sampled_loop import adrc_loop

if __name__ == "__main__":
    nominal = cp.load().params
    legs = cp.plant_parameters(nominal, {"leg_stiffness": 1.5e8, "leg_damping": 2e3,
                                         "drive_mass": 5.0})  # 150 N/µm legs, 5 kg drive side
    c = cp.build(legs)
    print(f"{c.freedoms} freedoms ({len(c.springs)} of them the drives on their springs)")
    m = natural_modes(c)
    print("natural frequencies, drives held [Hz]:", np.round(m.frequencies_hz, 1))
    for side in ("leg", "drive"):
        loop = adrc_loop(c, 2000.0, encoder_side=side)
        print(f"ADRC at 2 kHz, encoders on the {side}: spectral radius "
              f"{loop.spectral_radius:.3f} ({'stable' if loop.stable else 'UNSTABLE'}), "
              f"Ms {loop.ms:.2f}")
    r = cp.simulate("adrc", "disturbed", duration(3.0, 0.3), crusher=c, control_rate=2000.0,
                    control_delay=1, sensing="encoders", encoder_side="leg")
    e = r.metrics(t_from=min(1.0, r.t[-1] / 2))
    print("on the springs, encoders across the legs: RMS x, z [µm], α [µrad] =",
          np.round([1e6 * e["x"]["rms"], 1e6 * e["z"]["rms"], 1e6 * e["alpha"]["rms"]], 2),
          f"({r.meta['wall_time']:.1f} s of wall time, RK4 at {1e6 * r.meta['timestep']:.0f} µs)")
