"""The same machine in MuJoCo: our controllers on MuJoCo's plant, against ours (needs the
[mujoco] extra)."""

from _common import duration

import crusher_pin as cp

if __name__ == "__main__":
    c = cp.load(with_visuals=False)
    T = duration(1.0, 0.3)
    mj = cp.simulate_mujoco(cp.MujocoPlant(c), controller="ctc", scenario="disturbed", duration=T)
    ours = cp.simulate("ctc", "disturbed", T, crusher=c)
    for name, r in (("MuJoCo", mj), ("Pinocchio", ours)):
        m = r.metrics(t_from=T / 2)
        print(f"{name:9s} CTC z RMS {1e6 * m['z']['rms']:.1f} µm, α {1e6 * m['alpha']['rms']:.1f} µrad")
