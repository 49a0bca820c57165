"""Your own controller: the PD law of pd_gravity.py, continuous and on the digital chain,
against the paper's robust law — and the same law in a study by its import path."""

from _common import SHORT, duration
from pd_gravity import PDGravity

import crusher_pin as cp

if __name__ == "__main__":
    params = cp.default_parameters()
    # the model the scenario's controllers hold (disturbed: 0.8 × the mantle, no legs)
    model = cp.controller_model("disturbed", params)
    T = duration(5.0)
    for name, law in (("pd_gravity", PDGravity(model, kp=2500.0, kd=100.0)), ("robust", "robust")):
        cont = cp.simulate(law, "disturbed", T)
        digi = cp.simulate(law, "disturbed", T, control_rate=2000.0, sensing="encoders",
                           control_delay=1)
        for label, r in (("continuous", cont), ("2 kHz, encoders", digi)):
            m = r.metrics()
            print(f"{name:10s} {label:16s} z {1e6 * m['z']['rms']:8.1f} µm, "
                  f"α {1e6 * m['alpha']['rms']:8.2f} µrad  ({r.meta['law_class']})")
    if not SHORT:  # the same law in a study, built from its import path on every worker
        res = cp.study.run({"study": {"kind": "grid", "controllers": [
            {"law": "pd_gravity:PDGravity", "kp": 2500.0, "kd": 100.0}, "robust"],
            "duration": T, "scenario": "disturbed"}, "vary": {"control_rate": [
                "default", 2000.0]}}, "results/my_controller", workers=2)
        print(res.table[["controller", "control_rate", "rms_z", "rms_alpha"]])
