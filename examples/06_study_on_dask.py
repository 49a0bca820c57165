"""A small study on Dask: the robust law's error against the disturbance amplitude, two
workers on this machine (--scheduler ADDRESS for a cluster); a second run reuses the rows."""

from _common import SHORT

import crusher_pin as cp

if __name__ == "__main__":
    spec = {"study": {"kind": "grid", "name": "amplitude", "controllers": ["robust"],
                      "scenario": "disturbed", "duration": 1.5 if SHORT else 3.0},
            "vary": {"disturbance_amplitude": [0.5, 1.0, 2.0] if not SHORT else [1.0, 2.0]}}
    res = cp.study.run(spec, "results/amplitude_study", workers=1 if SHORT else 2)
    print(res.table[["disturbance_amplitude", "rms_z", "rms_alpha", "status"]])
    print(f"report: {res.out / 'report.md'}")
