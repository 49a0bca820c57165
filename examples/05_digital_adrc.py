"""A real controller's signal chain: ADRC sampled at 2 kHz on 1 µm leg encoders, one sample
of delay; the pose it estimates from the readings against the true one."""

import numpy as np
from _common import duration

import crusher_pin as cp

if __name__ == "__main__":
    r = cp.simulate("adrc", "disturbed", duration(3.0), control_rate=2000.0, control_delay=1,
                    sensing="encoders", encoder_resolution=1e-6)
    m = r.metrics()
    print("tracking RMS (t >= 1 s) [µm, µrad]:",
          np.round([1e6 * m[d]["rms"] for d in ("x", "y", "z", "alpha", "beta", "gamma")], 2))
    print("pose-estimate RMS [µm, µrad]:",
          np.round([1e6 * m["estimation"][d]["rms"] for d in ("x", "y", "z", "alpha", "beta",
                                                               "gamma")], 2))
    print(f"{r.meta['control_samples']} samples; commanded force range "
          f"{r.tau_cmd.min():.0f} … {r.tau_cmd.max():.0f} N (the start-up step included)")
