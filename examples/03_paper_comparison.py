"""The paper's comparison: computed torque against the robust law, the model 20 % light and
the disturbance on; prints the RMS errors and plots them (paper_comparison.png)."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from _common import duration  # noqa: E402

import crusher_pin as cp  # noqa: E402

if __name__ == "__main__":
    runs = {law: cp.simulate(law, "disturbed", duration(10.0)) for law in ("ctc", "robust")}
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for law, r in runs.items():
        m = r.metrics()
        print(f"{law:7s} RMS for t >= 1 s: z {1e6 * m['z']['rms']:8.1f} µm, "
              f"α {1e6 * m['alpha']['rms']:8.2f} µrad")
        axes[0].semilogy(r.t, abs(r.error[:, 2]) * 1e6 + 1e-3, label=law)
        axes[1].semilogy(r.t, abs(r.error[:, 3]) * 1e6 + 1e-3, label=law)
    axes[0].set_ylabel("|e_z| [µm]")
    axes[1].set_ylabel("|e_α| [µrad]")
    axes[1].set_xlabel("t [s]")
    axes[0].legend()
    fig.tight_layout()
    fig.savefig("paper_comparison.png", dpi=100)
    print("wrote paper_comparison.png")
