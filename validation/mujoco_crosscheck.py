"""Cross-check the crusher's closed-chain dynamics against MuJoCo, a peer engine.

MuJoCo runs the generated MJCF (``crusher_pin.machine.mjcf``: the URDF's tree, the loops as soft
``<connect>`` equalities); Pinocchio runs ours. Writes results/mujoco_crosscheck.{json,md,png}.

1. Model: MuJoCo's loop gap at its reference configuration, and what the regularising mass
   and inertia MuJoCo needs on the massless and point-mass leg bodies change in the
   task-space mass matrix M(X) (added to the Pinocchio tree, 200 poses).
2. Static: the forces ``Crusher.inverse_dynamics(X, 0, 0)`` at home and three other poses,
   held on the MuJoCo plant for 1 s: the mantle's drift and the loops' gap.
3. Dynamic: at 200 random consistent states (poses in the workspace, random rates, the
   forces of random accelerations), MuJoCo's mantle acceleration against
   ``Crusher.forward_dynamics``, for equality impedances d = 0.9 … 0.9999 (MuJoCo's
   largest), and extrapolated to d → 1 (hard loops) from the three stiffest.
4. Closed loop: both controllers, the ``disturbed`` scenario, 2 s, on the MuJoCo plant at the
   MJCF's step and at half of it, against the Pinocchio plant: RMS tracking errors over
   [1, 2] s and the force range, compared with the engines' agreement criterion
   (result.ENGINE_AGREEMENT); and each
   at a longer step (CTC 0.1 ms, robust 50 µs), to show which needs the MJCF's.
5. Speed, in this run: one ``mj_step`` against one evaluation of our plant (constrained
   dynamics of the tree and its readout), and a 20 s run on each plant.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import crusher_pin as cp
from crusher_pin import io
from crusher_pin.machine import mjcf
from crusher_pin.sim.mujoco_plant import MujocoPlant, simulate_mujoco
from crusher_pin.sim.result import DOF, ENGINE_AGREEMENT

RESULTS = Path(__file__).with_name("results")
IMPEDANCES = (0.9, 0.99, 0.999, 0.9999)
#: [s] longer MuJoCo steps tried: CTC is not stiff; the robust law at h·|λ| ≈ 2.9 (unstable)
COARSE_STEPS = {"ctc": (1e-4,), "robust": (4e-5, 5e-5)}
IMPLICIT_STEPS = (1e-4, 2e-4, 5e-4, 1e-3)  # [s] the robust law's feedback in MuJoCo's integrator
STATIC_DRIFT, LIMIT_AGREEMENT, REGULARISATION = 1e-6, 1e-6, 1e-6  # pass marks (see the md)


def regularisation_effect(c: cp.Crusher, n: int, seed: int) -> dict:
    """Max relative change ‖ΔM‖/‖M‖ (Frobenius) of the task-space mass matrix over ``n`` poses
    when the MJCF's regularising mass and inertia are added to the Pinocchio tree."""
    reg = cp.load(c.chain.path, with_visuals=False)
    m, mass, inertia = reg.model, mjcf.REGULARISING_MASS, mjcf.REGULARISING_INERTIA
    for j in range(1, m.njoints):
        name = m.names[j]
        if name.endswith("hinge_x"):  # the massless cross
            m.inertias[j] = m.inertias[j] + pin.Inertia(mass, np.zeros(3), inertia * np.eye(3))
        elif name.endswith(("hinge_y", "actuator")):  # point masses: no inertia about the CoM
            I = m.inertias[j]
            m.inertias[j] = pin.Inertia(I.mass, I.lever, I.inertia + inertia * np.eye(3))
    worst = 0.0
    rng = np.random.default_rng(seed)
    for X in c.sample_poses(n, rng):
        Xd = rng.uniform(-1, 1, 6) * [0.05, 0.05, 0.05, 0.3, 0.3, 0.3]
        M0, M1 = c.task_dynamics(X, Xd)[0], reg.task_dynamics(X, Xd)[0]
        worst = max(worst, np.linalg.norm(M1 - M0) / np.linalg.norm(M0))
    return {"mass_kg": mass, "inertia_kg_m2": inertia, "poses": n, "max_relative_change": worst}


def static_hold(c: cp.Crusher, plant: MujocoPlant, duration: float = 1.0) -> dict:
    """Check 2: the Pinocchio static forces hold MuJoCo's mantle still."""
    poses = [c.params.home_pose, *c.sample_poses(3, 7)]
    n = int(round(duration / plant.timestep))
    rows = []
    for X in poses:
        tau = c.inverse_dynamics(X, np.zeros(6), np.zeros(6))
        plant.set_state(X, np.zeros(6))
        plant.apply(tau)
        drift, gap = np.zeros(6), 0.0
        for k in range(n):
            plant.mj.mj_step(plant.model, plant.data)
            if (k + 1) % 500 == 0:
                drift = np.maximum(drift, np.abs(plant.task_state()[0] - X))
                gap = max(gap, plant.loop_violation())
        rows.append({"X": list(X), "tau": tau.tolist(), "position_drift_m": float(drift[:3].max()),
                     "angle_drift_rad": float(drift[3:].max()), "loop_gap_m": gap})
    return {"duration_s": duration, "poses": rows,
            "max_position_drift_m": max(r["position_drift_m"] for r in rows),
            "max_angle_drift_rad": max(r["angle_drift_rad"] for r in rows),
            "max_loop_gap_m": max(r["loop_gap_m"] for r in rows)}


def random_states(c: cp.Crusher, n: int, seed: int):
    """``n`` (X, Ẋ, τ): workspace poses, rates up to 0.1 m/s and 0.5 rad/s, and the forces of
    accelerations up to 2 m/s² and 10 rad/s²."""
    rng = np.random.default_rng(seed)
    out = []
    for X in c.sample_poses(n, rng):
        Xd = rng.uniform(-1, 1, 6) * [0.1, 0.1, 0.1, 0.5, 0.5, 0.5]
        Xdd = rng.uniform(-1, 1, 6) * [2.0, 2.0, 2.0, 10.0, 10.0, 10.0]
        out.append((X, Xd, c.inverse_dynamics(X, Xd, Xdd)))
    return out


def accelerations(c: cp.Crusher, plant: MujocoPlant, states, impedances=IMPEDANCES) -> dict:
    """Check 3: max and median relative difference of Ẍ per impedance, and of the d → 1
    limit (quadratic in ε = (1 − d)/d through the three stiffest)."""
    eps = np.array([(1 - d) / d for d in impedances[-3:]])
    weights = np.array([np.prod([f / (f - e) for f in eps if f != e]) for e in eps])  # at ε = 0
    rel = {d: [] for d in impedances}
    limit = []
    for X, Xd, tau in states:
        a = c.forward_dynamics(X, Xd, tau)
        scale = np.abs(a).max()
        got = {}
        for d in impedances:
            plant.set_softness(d)
            plant.set_state(X, Xd)
            got[d] = plant.forward(tau)
            rel[d].append(np.abs(got[d] - a).max() / scale)
        hard = weights @ np.array([got[d] for d in impedances[-3:]])
        limit.append(np.abs(hard - a).max() / scale)
    plant.set_softness(mjcf.SOLIMP[0])
    rows = [{"impedance": d, "max_relative": float(np.max(rel[d])),
             "median_relative": float(np.median(rel[d]))} for d in impedances]
    return {"states": len(states), "rows": rows,
            "hard_limit": {"max_relative": float(np.max(limit)),
                           "median_relative": float(np.median(limit))}}


def closed_loop(c: cp.Crusher, duration: float, progress: bool) -> tuple[dict, dict]:
    """Check 4: both controllers on both plants; (summary, runs for the figure)."""
    out, runs = {}, {}
    h = mjcf.TIMESTEP
    for ctrl in ("ctc", "robust"):
        pin_run = cp.simulate(ctrl, "disturbed", duration, crusher=c)
        mj_runs = []
        for step in (h, h / 2):
            plant = MujocoPlant(c)
            plant.model.opt.timestep = step
            plant.set_softness(timeconst=2 * step)
            mj_runs.append(simulate_mujoco(plant, controller=ctrl, scenario="disturbed",
                                           duration=duration, progress=progress))
        t_from = min(1.0, duration / 2)
        mp, mm, mh = (r.metrics(t_from) for r in (pin_run, *mj_runs))
        out[ctrl] = {
            "t_from": t_from,
            "pinocchio": {d: mp[d]["rms"] for d in DOF} | {"force_range": mp["force_range"]},
            "mujoco": {d: mm[d]["rms"] for d in DOF} | {"force_range": mm["force_range"],
                                                         "max_loop_gap_m": mm["max_loop_drift"]},
            "mujoco_half_step": {d: mh[d]["rms"] for d in DOF} | {"force_range": mh["force_range"]},
            "mujoco_vs_pinocchio": mj_runs[0].deviations(pin_run, t_from, ENGINE_AGREEMENT),
            "mujoco_step_convergence": mj_runs[1].deviations(mj_runs[0], t_from, ENGINE_AGREEMENT),
            "mujoco_timestep_s": h,
        }
        runs[ctrl] = (pin_run, mj_runs[0])
    for ctrl, steps in COARSE_STEPS.items():  # is the MJCF's step needed?
        out[ctrl]["coarse"] = []
        for step in steps:
            plant = MujocoPlant(c)
            plant.model.opt.timestep = step
            plant.set_softness(timeconst=2 * step)
            coarse = simulate_mujoco(plant, controller=ctrl, scenario="disturbed",
                                     duration=duration)
            out[ctrl]["coarse"].append({
                "step_s": step, "vs_pinocchio": coarse.deviations(
                    runs[ctrl][0], out[ctrl]["t_from"], ENGINE_AGREEMENT),
                "force_range": coarse.metrics(out[ctrl]["t_from"])["force_range"]})
    # the stiff feedback handed to MuJoCo's implicit integrator (six velocity actuators)
    out["robust"]["implicit"] = []
    for step in IMPLICIT_STEPS:
        plant = MujocoPlant(c, timestep=step, feedback=True)
        r = simulate_mujoco(plant, controller="robust", scenario="disturbed", duration=duration,
                            dt=1e-3, feedback="implicit")
        m = r.metrics(out["robust"]["t_from"])
        out["robust"]["implicit"].append({
            "step_s": step, "rms": {d: m[d]["rms"] for d in DOF},
            "force_range": m["force_range"], "wall_s": r.meta["wall_time"],
            "vs_pinocchio": r.deviations(runs["robust"][0], out["robust"]["t_from"],
                                         ENGINE_AGREEMENT)})
    return out, runs


def speed(c: cp.Crusher, duration: float, progress: bool) -> dict:
    """Check 5: one step against one plant evaluation, and a 20 s robust run on each."""
    from crusher_pin.sim.tree import TreeDynamics as Plant

    plant = MujocoPlant(c)
    X = c.params.home_pose + np.array([0.01, -0.01, 0.005, 0.02, -0.01, 0.01])
    Xd = np.full(6, 0.05)
    tau = c.inverse_dynamics(X, Xd, np.zeros(6))
    ours = Plant(c)
    q, v = c.configuration(X), c.velocity(X, Xd)
    vm = v[c.mantle_v]
    R = pin.Quaternion(q[c.mantle_q][3:]).matrix()

    def ours_once():
        vt = ours.tree_velocity(q, vm, R)
        ours.acceleration(q, vt, tau, None)

    def mj_once():
        plant.mj.mj_step(plant.model, plant.data)

    def median(fn, n=3000):
        times = []
        for _ in range(5):
            t0 = time.perf_counter()
            for _ in range(n):
                fn()
            times.append((time.perf_counter() - t0) / n)
        return float(np.median(times))

    plant.set_state(X, Xd)
    plant.apply(tau)
    t_mj, t_ours = median(mj_once), median(ours_once)
    run_ours = cp.simulate("robust", "disturbed", duration, crusher=c)
    run_mj = simulate_mujoco(MujocoPlant(c), controller="robust", scenario="disturbed",
                             duration=duration, progress=progress)
    return {"mj_step_us": 1e6 * t_mj, "plant_evaluation_us": 1e6 * t_ours,
            "step_over_evaluation": t_mj / t_ours, "mujoco_timestep_s": plant.timestep,
            "run_duration_s": duration, "pinocchio_wall_s": run_ours.meta["wall_time"],
            "mujoco_wall_s": run_mj.meta["wall_time"],
            "pinocchio_real_time_factor": duration / run_ours.meta["wall_time"],
            "mujoco_real_time_factor": duration / run_mj.meta["wall_time"],
            "pinocchio_plant_evaluations": run_ours.meta["plant_evaluations"],
            "mujoco_steps": run_mj.meta["steps"]}


def figure(runs: dict, acc: dict, path: Path) -> None:
    """Tracking errors on both plants (both controllers) and the softness scaling."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for ax, ctrl in zip(axes[:2], ("ctc", "robust")):
        pr, mr = runs[ctrl]
        for i, (dof, col) in enumerate(zip(("x", "y", "z"), ("C0", "C1", "C2"))):
            ax.semilogy(pr.t, 1e6 * np.abs(pr.error[:, i]), color=col, lw=1.6,
                        label=f"{dof} Pinocchio")
            ax.semilogy(mr.t, 1e6 * np.abs(mr.error[:, i]), color="k", lw=0.7, ls="--",
                        label="MuJoCo" if i == 0 else None)
        ax.set_ylim(bottom=1e-2)
        ax.set_title(f"{ctrl}, disturbed: position error")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("|X − X_d| [µm]")
        ax.legend(fontsize=8)
    ax = axes[2]
    d = [r["impedance"] for r in acc["rows"]]
    ax.loglog([1 - x for x in d], [r["max_relative"] for r in acc["rows"]], "o-", label="max")
    ax.loglog([1 - x for x in d], [r["median_relative"] for r in acc["rows"]], "s--",
              label="median")
    ax.axhline(acc["hard_limit"]["max_relative"], color="C3", lw=1,
               label="extrapolated to d → 1 (max)")
    ax.set_xlabel("1 − d (equality impedance)")
    ax.set_ylabel("relative difference of Ẍ")
    ax.set_title(f"MuJoCo vs Pinocchio, {acc['states']} states")
    ax.legend(fontsize=8)
    fig.tight_layout()
    io.savefig(fig, path, dpi=110)
    plt.close(fig)


def report(res: dict) -> str:
    """The Markdown report."""
    r, s, a, sp = res["regularisation"], res["static"], res["dynamic"], res["speed"]
    lines = [
        "# MuJoCo cross-check", "",
        "Written by `python validation/mujoco_crosscheck.py` (MuJoCo "
        f"{res['mujoco_version']}, the generated `urdf/robotic_crusher.xml`: time step "
        f"{res['timestep_s'] * 1e6:g} µs, `{res['integrator']}`, equality solref "
        f"{res['solref']}, solimp {res['solimp']}).", "",
        "## Model", "",
        f"- Loop gap at MuJoCo's reference configuration: {res['home_gap_m']:.2g} m.",
        f"- Regularising mass {r['mass_kg']:g} kg (massless crosses) and inertia "
        f"{r['inertia_kg_m2']:g} kg·m² (crosses, point-mass cylinders and rods): "
        f"max relative change of the task-space M over {r['poses']} poses "
        f"**{r['max_relative_change']:.2g}** (mark ≤ {REGULARISATION:g}).", "",
        f"## Static hold ({s['duration_s']:g} s, forces from `Crusher.inverse_dynamics(X, 0, 0)`)",
        "", "| pose X | position drift [m] | angle drift [rad] | loop gap [m] |", "|---|---|---|---|",
    ]
    for row in s["poses"]:
        pose = ", ".join(f"{x:.4g}" for x in row["X"])
        lines.append(f"| ({pose}) | {row['position_drift_m']:.2g} | "
                     f"{row['angle_drift_rad']:.2g} | {row['loop_gap_m']:.2g} |")
    lines += [
        "", f"## Accelerations at {a['states']} random consistent states", "",
        "Relative difference ‖Ẍ_MuJoCo − Ẍ_Pinocchio‖∞ / ‖Ẍ_Pinocchio‖∞ per state (SI units). "
        "A soft equality obeys J·a = a_ref − R·f with R ≈ (1 − d)/d · diag(A): the difference "
        "is the softness, linear in 1 − d.", "",
        "| impedance d | max | median |", "|---|---|---|",
    ]
    for row in a["rows"]:
        lines.append(f"| {row['impedance']:g} | {row['max_relative']:.2g} | "
                     f"{row['median_relative']:.2g} |")
    h = a["hard_limit"]
    lines += [
        f"| → 1 (extrapolated) | **{h['max_relative']:.2g}** | {h['median_relative']:.2g} |", "",
        f"MuJoCo's largest impedance (0.9999) leaves {a['rows'][-1]['max_relative']:.2g}; its "
        f"hard-loop limit agrees with Pinocchio to {h['max_relative']:.2g} (mark ≤ "
        f"{LIMIT_AGREEMENT:g}).", "",
        "## Closed loop (disturbed scenario, RMS of X − X_d over the last half)", "",
        "| controller | plant | x [µm] | y [µm] | z [µm] | α [µrad] | β [µrad] | γ [µrad] | "
        "force range [N] |", "|---|---|---|---|---|---|---|---|---|",
    ]
    for ctrl, row in res["closed_loop"].items():
        for key, label in (("pinocchio", "Pinocchio"), ("mujoco", "MuJoCo"),
                           ("mujoco_half_step", "MuJoCo, step ÷ 2")):
            v = row[key]
            fr = v["force_range"]
            lines.append(f"| {ctrl} | {label} | " + " | ".join(f"{1e6 * v[d]:.4g}" for d in DOF)
                         + f" | {fr[0]:.1f} … {fr[1]:.1f} |")
    for ctrl, row in res["closed_loop"].items():
        dev, conv = row["mujoco_vs_pinocchio"], row["mujoco_step_convergence"]
        half = [abs(row["mujoco_half_step"][d] - row["mujoco"][d]) for d in DOF]
        off = [abs(row["mujoco"][d] - row["pinocchio"][d]) for d in DOF]
        lines.append("")
        lines.append(f"- {ctrl}: largest RMS difference MuJoCo − Pinocchio {1e6 * max(off[:3]):.2g} "
                     f"µm / {1e6 * max(off[3:]):.2g} µrad; halving MuJoCo's step moves its RMS "
                     f"by ≤ {1e6 * max(half[:3]):.2g} µm / {1e6 * max(half[3:]):.2g} µrad (its "
                     "semi-implicit Euler is first order).")
        lines.append(f"- {ctrl}: MuJoCo vs Pinocchio within the engines' agreement criterion: "
                     + ("**yes**" if not dev else "no: " + "; ".join(dev))
                     + "; MuJoCo converged in its step: "
                     + ("yes" if not conv else "no: " + "; ".join(conv))
                     + f"; largest loop gap {row['mujoco']['max_loop_gap_m']:.2g} m.")
    for ctrl, row in res["closed_loop"].items():
        for co in row["coarse"]:
            dev, fr = co["vs_pinocchio"], co["force_range"]
            lines.append(f"- {ctrl} at a {1e6 * co['step_s']:g} µs MuJoCo step: within the "
                         "criterion of the Pinocchio plant: " + ("**yes**" if not dev else
                                                                 "no: " + "; ".join(dev))
                         + f" (force range {fr[0]:.0f} … {fr[1]:.0f} N).")
    imp = res["closed_loop"]["robust"]["implicit"]
    ok = [r["step_s"] for r in imp if not r["vs_pinocchio"]]
    lines.append("- robust with its feedback in MuJoCo's implicit integrator (`simulate_mujoco(..., "
                 "feedback=\"implicit\")`): " + "; ".join(
                     f"{1e6 * r['step_s']:g} µs: x {1e6 * r['rms']['x']:.2g} µm, α "
                     f"{1e6 * r['rms']['alpha']:.3g} µrad, forces {r['force_range'][0]:.0f} … "
                     f"{r['force_range'][1]:.0f} N" + ("" if r["vs_pinocchio"] else " (within)")
                     for r in imp)
                 + ". Largest step within the criterion: "
                 + (f"{1e6 * max(ok):g} µs." if ok else "none of these."))
    lines += [
        "", "## Speed (this run, this machine)", "",
        f"- One `mj_step`: {sp['mj_step_us']:.1f} µs; one evaluation of our plant: "
        f"{sp['plant_evaluation_us']:.1f} µs (ratio {sp['step_over_evaluation']:.2f}).",
        f"- A {sp['run_duration_s']:g} s robust/disturbed run: Pinocchio plant "
        f"{sp['pinocchio_wall_s']:.1f} s ({sp['pinocchio_real_time_factor']:.1f}× real time, "
        f"{sp['pinocchio_plant_evaluations']} evaluations), MuJoCo plant "
        f"{sp['mujoco_wall_s']:.1f} s ({sp['mujoco_real_time_factor']:.2f}× real time, "
        f"{sp['mujoco_steps']} steps of {sp['mujoco_timestep_s'] * 1e6:g} µs). The robust law "
        "is stiff (h·|λ| < 2 needs h ≲ 35 µs with the controller outside MuJoCo's "
        "integrator); our engine treats it implicitly.", "",
        "![tracking errors and softness](mujoco_crosscheck.png)", "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run every check and write the report."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--duration", type=float, default=2.0, help="[s] closed-loop runs")
    ap.add_argument("--speed-duration", type=float, default=20.0, help="[s] timed runs")
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    out = io.output_folder(args.out)
    c = cp.load(with_visuals=False)
    plant = MujocoPlant(c)
    mj = plant.mj
    mj.mj_forward(plant.model, plant.data)
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))
    res = {"mujoco_version": mj.__version__, "timestep_s": plant.timestep,
           "integrator": "implicitfast", "solref": list(mjcf.SOLREF), "solimp": list(mjcf.SOLIMP),
           "home_gap_m": float(np.abs(plant.data.efc_pos[:18]).max())}
    say("regularisation ...")
    res["regularisation"] = regularisation_effect(c, args.states, args.seed)
    say("static hold ...")
    res["static"] = static_hold(c, plant)
    say("accelerations ...")
    res["dynamic"] = accelerations(c, plant, random_states(c, args.states, args.seed))
    say("closed loop ...")
    res["closed_loop"], runs = closed_loop(c, args.duration, not args.quiet)
    say("speed ...")
    res["speed"] = speed(c, args.speed_duration, not args.quiet)
    res["passed"] = bool(
        res["regularisation"]["max_relative_change"] <= REGULARISATION
        and res["static"]["max_position_drift_m"] <= STATIC_DRIFT
        and res["dynamic"]["hard_limit"]["max_relative"] <= LIMIT_AGREEMENT
        and all(not r["mujoco_vs_pinocchio"] and not r["mujoco_step_convergence"]
                for r in res["closed_loop"].values())
        and not res["closed_loop"]["ctc"]["coarse"][0]["vs_pinocchio"])
    figure(runs, res["dynamic"], out / "mujoco_crosscheck.png")
    io.write_text(out / "mujoco_crosscheck.md", report(res))
    io.write_json(out / "mujoco_crosscheck.json", res)
    say(f"wrote {out / 'mujoco_crosscheck.md'}: {'all checks pass' if res['passed'] else 'FAILED'}")
    return 0 if res["passed"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
