"""The crusher as FMUs (issue 49): the export, FMPy's validation, the model description against
the code, the plant against the Lagrange model, the controller against simulate, instances that
leak nothing, and every FMI error path a logged fmi2Error, never a crash."""

from __future__ import annotations

import ctypes
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin.errors import ConfigurationError, CrusherError

fmpy = pytest.importorskip("fmpy")
from fmpy.validation import validate_fmu  # noqa: E402

from crusher_pin.fmu import plant_table  # noqa: E402
from crusher_pin.fmu.build import compile_binary, platform_folder  # noqa: E402
from crusher_pin.fmu.runner import FmuRunner  # noqa: E402
from crusher_pin.sim.fmu_export import export_fmus  # noqa: E402

POSE = ["x", "y", "z", "alpha", "beta", "gamma"]
RATES = [f"{n}_dot" for n in POSE]
LEGS = [f"l{i}" for i in range(1, 7)]
TAUS = [f"tau{i}" for i in range(1, 7)]
ADRC = dict(control_rate=2000.0, control_delay=1, sensing="encoders")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    out = tmp_path_factory.mktemp("fmu")
    plant, controller = export_fmus(out)
    return plant, controller


def _description(path: Path) -> ET.Element:
    with zipfile.ZipFile(path) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def test_both_fmus_export_and_validate(fmus):
    folder, suffix = platform_folder()
    for path in fmus:
        assert validate_fmu(str(path)) == []
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
        ident = path.stem
        assert {"modelDescription.xml", f"binaries/{folder}/{ident}{suffix}",
                "sources/glue.c", "sources/vars.c", "sources/data.c",
                "sources/fmi2Functions.h"} <= names


def test_the_description_lists_exactly_the_variables_of_the_code(fmus, crusher):
    plant = fmus[0]
    root = _description(plant)
    listed = [(sv.get("name"), int(sv.get("valueReference")), sv[0].tag, sv[0].get("unit"))
              for sv in root.iter("ScalarVariable")]
    traj = cp.PrecessionTrajectory(params=crusher.params)
    table, _ = plant_table(crusher.params, traj)
    expected = ([(v.name, k, "Real", v.unit or None) for k, v in enumerate(table.reals)]
                + [(v.name, k, "Integer", None) for k, v in enumerate(table.integers)])
    assert listed == expected
    declared = {u.get("name") for u in root.iter("Unit")}
    assert {u for *_, u in listed if u} == declared
    # the C code's own names (vars.c), in value-reference order, are the description's
    with zipfile.ZipFile(plant) as z:
        vars_c = z.read("sources/vars.c").decode()
    block = vars_c[vars_c.index("fmu_real_name"):]
    names = re.findall(r'"([^"]+)"', block[:block.index("};")])
    assert names == [n for n, _, t, _ in listed if t == "Real"]
    # and the binary answers for exactly those value references
    r = FmuRunner(plant)
    r.start()
    n = len(names)
    assert np.all(np.isfinite(r.get(r.refs(names))))
    with pytest.raises(CrusherError, match=f"no Real of value reference {n}"):
        r.get(type(r.refs(["x"]))([n]))
    r.close()


def test_the_sources_alone_build_the_plant(fmus, tmp_path):
    plant = fmus[0]
    with zipfile.ZipFile(plant) as z:
        z.extractall(tmp_path)
    folder, suffix = platform_folder()
    binary = tmp_path / "binaries" / folder / f"crusher_plant{suffix}"
    binary.unlink()
    files = sorted(p.name for p in (tmp_path / "sources").glob("*.c"))
    compile_binary(tmp_path / "sources", files, binary)
    rebuilt = tmp_path / "rebuilt.fmu"
    with zipfile.ZipFile(rebuilt, "w") as z:
        for p in sorted(tmp_path.rglob("*")):
            if p.is_file() and p != rebuilt:
                z.write(p, p.relative_to(tmp_path).as_posix())
    outs = []
    for path in (plant, rebuilt):
        r = FmuRunner(path)
        r.start({"disturbance_scale": 1.0})
        r.set(r.refs(TAUS), np.full(6, 420.0))
        for k in range(20):
            r.step(k * 5e-4, 5e-4)
        outs.append(r.get(r.refs(POSE)))
        r.close()
    assert np.array_equal(outs[0], outs[1])


def test_the_plant_is_the_lagrange_model(fmus, crusher):
    """Forces held 0.1 s: the FMU's pose against the Lagrange model integrated by SciPy."""
    from scipy.integrate import solve_ivp

    X0 = crusher.params.home_pose
    tau = 1.02 * crusher.inverse_dynamics(X0, np.zeros(6), np.zeros(6)) + [30, -20, 10, 0, 5,
                                                                             -15]
    r = FmuRunner(fmus[0])
    r.start({"tolerance": 1e-11})
    r.set(r.refs(TAUS), tau)
    for k in range(200):
        r.step(k * 5e-4, 5e-4)
    y = r.get(r.refs(POSE + RATES))
    legs = r.get(r.refs(LEGS))
    r.close()
    L = cp.LagrangeModel(crusher.params)
    sol = solve_ivp(lambda t, s: np.concatenate([s[6:], L.forward_dynamics(s[:6], s[6:], tau)]),
                    (0.0, 0.1), np.concatenate([X0, np.zeros(6)]), method="DOP853",
                    rtol=1e-12, atol=1e-14)
    assert np.abs(y[:6] - sol.y[:6, -1]).max() < 1e-10
    assert np.abs(y[6:] - sol.y[6:, -1]).max() < 1e-8
    assert np.allclose(legs, crusher.leg_lengths(y[:6]), rtol=0, atol=1e-12)


def _cosim(plant: Path, controller: Path, samples: int):
    P, C = FmuRunner(plant, "plant"), FmuRunner(controller, "controller")
    P.start({"disturbance_scale": 1.0})
    C.start()
    tin, legs, cin, cout = P.refs(TAUS), P.refs(LEGS), C.refs(LEGS), C.refs(TAUS)
    readings = P.refs([f"e{i}" for i in range(1, 7)])
    T = 5e-4
    F = np.empty((samples, 6))
    for k in range(samples):
        e = P.get(readings)  # the plant's encoders: its lengths rounded as EncoderSensor does
        assert np.array_equal(e, np.rint(P.get(legs) / 1e-6) * 1e-6)
        C.set(cin, e)
        C.step(k * T, T)
        F[k] = C.get(cout)
        P.set(tin, F[k])
        P.step(k * T, T)
    P.close()
    C.close()
    return F


def test_the_two_fmus_give_the_commands_of_simulate(fmus):
    """The co-simulation's first 100 commands are simulate's (its Lagrange engine, the
    tightest tolerance: the same plant model, error-controlled from the first step)."""
    F = _cosim(*fmus, 100)
    ref = cp.simulate("adrc", "disturbed", 100 * 5e-4, dt=5e-4, engine="lagrange",
                      tolerance=1e-12, **ADRC)
    rel = np.abs(F - ref.tau[:100]).max(axis=1) / np.abs(ref.tau[:100]).max(axis=1)
    assert rel.max() < 1e-9


def test_engine_fmu_runs_the_one_loop(fmus):
    a = cp.simulate("adrc", "disturbed", 0.05, dt=5e-4, engine="lagrange", tolerance=1e-12,
                    **ADRC)
    b = cp.simulate("adrc", "disturbed", 0.05, dt=5e-4, engine="fmu", plant_fmu=str(fmus[0]),
                    tolerance=1e-12, **ADRC)
    assert b.meta["engine"] == "fmu"
    assert np.abs(b.tau - a.tau).max() / np.abs(a.tau).max() < 1e-9
    assert np.abs(b.X - a.X).max() < 1e-11
    with pytest.raises(ConfigurationError, match="a plant FMU is engine 'fmu'"):
        cp.simulate(duration=0.01, plant_fmu=str(fmus[0]))
    with pytest.raises(ConfigurationError, match="not a run's tramp"):
        cp.simulate("adrc", "crushing", 0.05, engine="fmu", plant_fmu=str(fmus[0]),
                    tramp=[{"time": 0.02, "size": 0.05, "angle": 0.0}], **ADRC)


def _rss_kb() -> int:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") // 1024


@pytest.mark.skipif(not Path("/proc/self/statm").exists(), reason="needs /proc")
def test_a_hundred_instances_leak_nothing(fmus):
    def cycle(r, legs, controller):
        r.start()
        if controller:
            r.set(legs, r.get(legs))
        r.step(0.0, 5e-4)
        r.get(r.refs(TAUS))
        r.close()

    for path in fmus:
        r = FmuRunner(path)
        legs, controller = r.refs(LEGS), "controller" in path.name
        for _ in range(20):  # the allocator's own growth first
            cycle(r, legs, controller)
        before = _rss_kb()
        for _ in range(100):
            cycle(r, legs, controller)
            assert r.blocks == 0  # every block the FMU took from the environment is back
        # what the controller takes with malloc (crusher_chain_new) is freed too: a leaked
        # handle would exhaust the table's 64 within these cycles; the process's memory flat
        assert _rss_kb() - before < 512  # [kB]


def _raw(path: Path):
    """The FMU's library and a live instance, for the calls FmuRunner never makes wrong."""
    r = FmuRunner(path)
    r.start()
    return r, r.slave.dll


def test_fmi_error_paths_are_logged_errors(fmus):
    plant, controller = fmus
    r, dll = _raw(plant)
    tau = r.refs(TAUS)
    with pytest.raises(CrusherError, match="tau1 = nan is not a finite number"):
        r.set(tau, [np.nan, 0, 0, 0, 0, 0])
    for h in (0.0, -1e-3):
        with pytest.raises(CrusherError, match="the step size must be finite and > 0"):
            r.step(0.0, h)
    with pytest.raises(CrusherError, match="a fixed parameter: set it before the "
                                           "initialization ends"):
        r.set(r.refs(["mantle_mass"]), [100.0])
    with pytest.raises(CrusherError, match="an output: it cannot be set"):
        r.set(r.refs(["x"]), [0.0])
    with pytest.raises(CrusherError, match="the FMU is at t = 0"):
        r.step(1.0, 5e-4)
    r.set(tau, np.full(6, 5e4))  # far beyond holding the mantle: it leaves the stroke
    with pytest.raises(CrusherError, match=r"leg \d length .* beyond its stroke"):
        for k in range(2000):
            r.step(k * 5e-4, 5e-4)
    with pytest.raises(CrusherError, match="failed \\(reset it\\)"):
        r.step(r.time, 5e-4)
    r.close()
    # a NULL instance (set before instantiate) is an error status, not a crash
    dll.fmi2SetReal.restype = ctypes.c_int
    assert dll.fmi2SetReal(None, None, 0, None) == 3  # fmi2Error
    assert dll.fmi2DoStep(None, ctypes.c_double(0.0), ctypes.c_double(1e-3), 1) == 3
    # parameters that are not a machine
    r2 = FmuRunner(plant)
    with pytest.raises(CrusherError, match="not a machine: mass"):
        r2.start({"mantle_mass": -1.0})
    with pytest.raises(CrusherError, match="stroke_min, stroke_max"):
        r2.start({"stroke_min": 0.5, "stroke_max": 0.4})
    r2.close()
    # the controller: its period, a reading beyond the stroke, a NaN reading
    c = FmuRunner(controller)
    c.start()
    with pytest.raises(CrusherError, match="its communication step must be 0.0005 s"):
        c.step(0.0, 1e-3)
    c.start()  # after fmi2Error an instance cannot go on (FMI 2.0.4, 2.1.3): a fresh one
    legs = c.refs(LEGS)
    with pytest.raises(CrusherError, match="not a finite number"):
        c.set(legs, [np.nan] * 6)
    c.set(legs, np.full(6, 0.9))
    with pytest.raises(CrusherError, match="outside the stroke"):
        c.step(0.0, 5e-4)
    c.close()
    with pytest.raises(CrusherError, match="delay = 99 samples"):
        c.start({"delay": 99})
    c.close()


def _cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "crusher_pin", *args], capture_output=True,
                          text=True, env=env, timeout=240)


def test_export_bad_inputs_are_one_line(tmp_path):
    env = dict(os.environ, CC="no-such-compiler-here")
    p = _cli("export", "--format", "fmu", "--out", str(tmp_path / "a"), env=env)
    assert p.returncode == 2 and "no C compiler" in p.stderr and "install" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and not (tmp_path / "a").exists()
    bad = tmp_path / "bad.toml"
    bad.write_text("[mantle]\nmass = 'heavy'\n")
    p = _cli("export", "--format", "fmu", "--plant-params", str(bad), "--out",
             str(tmp_path / "b"))
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "b").exists()
    blocked = tmp_path / "file"
    blocked.write_text("")
    p = _cli("export", "--format", "fmu", "--out", str(blocked / "x"))
    assert p.returncode == 2 and "cannot make the output folder" in p.stderr
    p = _cli("export", "--format", "mjcf", "--controller", "adrc", "--out", str(tmp_path / "m"))
    assert p.returncode == 2 and "only for --format fmu" in p.stderr


def test_export_refuses_what_the_fmus_do_not_carry(tmp_path):
    with pytest.raises(ConfigurationError, match="leg encoders"):
        export_fmus(tmp_path / "x", controller="ctc", control_rate=None, control_delay=0,
                    sensing="ideal")
    with pytest.raises(ConfigurationError, match="carries no supervisor"):
        export_fmus(tmp_path / "y", supervisor=True, **{"controller": "adrc", **ADRC})
    assert not list(tmp_path.rglob("*.fmu"))


@pytest.fixture(scope="module")
def fmus3(tmp_path_factory):
    return export_fmus(tmp_path_factory.mktemp("fmu3"), fmi_version=3)


def test_fmi3_fmus_validate_and_step_as_the_fmi2_ones(fmus, fmus3):
    folder, suffix = platform_folder(3)
    for path in fmus3:
        assert validate_fmu(str(path)) == []
        root = _description(path)
        assert root.get("fmiVersion") == "3.0"
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
        assert {f"binaries/{folder}/{path.stem}{suffix}", "sources/glue3.c",
                "sources/buildDescription.xml"} <= names
        # one namespace: Float64 from 0, Int32 after them, then the independent time
        refs = [int(v.get("valueReference")) for v in root.find("ModelVariables")]
        assert sorted(refs) == list(range(len(refs)))
    assert np.array_equal(_cosim(*fmus3, 60), _cosim(*fmus, 60))


def test_fmi3_error_paths_are_logged_errors(fmus3):
    r = FmuRunner(fmus3[0])
    r.start()
    with pytest.raises(CrusherError, match="tau1 = nan is not a finite number"):
        r.set(r.refs(TAUS), [np.nan, 0, 0, 0, 0, 0])
    with pytest.raises(CrusherError, match="an output: it cannot be set"):
        r.set(r.refs(["x"]), [0.0])
    with pytest.raises(CrusherError, match="the step size must be finite and > 0"):
        r.step(0.0, 0.0)
    r.start()
    r.set(r.refs(TAUS), np.full(6, 5e4))
    with pytest.raises(CrusherError, match=r"beyond its stroke"):
        for k in range(2000):
            r.step(k * 5e-4, 5e-4)
    r.close()
    before = _rss_kb()
    for _ in range(100):
        r.start()
        r.step(0.0, 5e-4)
        r.close()
    assert _rss_kb() - before < 512  # [kB]


def test_any_sequence_of_fmi_calls_is_a_status_never_a_crash(fmus):
    """Hypothesis: random calls (any value reference, NaN, infinities, huge and negative steps,
    resets and terminations in any order) on both FMUs each return a status; a crash would
    take the test process with it."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    runners = [FmuRunner(p) for p in fmus]
    values = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                       st.sampled_from([0.0, 1e300, -1e300, 5e4, 0.3]))
    call = st.one_of(
        st.tuples(st.just("set"), st.integers(0, 400), values),
        st.tuples(st.just("get"), st.integers(0, 400), st.just(0.0)),
        st.tuples(st.just("step"), st.floats(-1.0, 1.0), values),
        st.tuples(st.just("reset"), st.just(0), st.just(0.0)),
        st.tuples(st.just("terminate"), st.just(0), st.just(0.0)))

    @settings(max_examples=60, derandomize=True, database=None, deadline=None)
    @given(st.integers(0, 1), st.lists(call, max_size=25))
    def run(which, calls):
        r = runners[which]
        r.start()
        dll, inst = r.slave.dll, r.slave.component
        statuses = set()
        for op, a, b in calls:
            if op in ("set", "get"):
                vr, buf = (ctypes.c_uint * 1)(a), (ctypes.c_double * 1)(b)
                f = dll.fmi2SetReal if op == "set" else dll.fmi2GetReal
                statuses.add(f(inst, vr, 1, buf))
            elif op == "step":
                statuses.add(dll.fmi2DoStep(inst, ctypes.c_double(a), ctypes.c_double(b), 1))
            elif op == "reset":
                statuses.add(dll.fmi2Reset(inst))
            else:
                statuses.add(dll.fmi2Terminate(inst))
        assert statuses <= {0, 3}  # fmi2OK or fmi2Error, nothing else
        r.close()

    run()


def test_fmpy_simulate_fmu_drives_the_plant(fmus, crusher):
    """FMPy's own master (simulate_fmu: its calling sequence, its input table) on the plant:
    the holding forces keep the mantle at home."""
    from fmpy import simulate_fmu

    X0 = crusher.params.home_pose
    tau = crusher.inverse_dynamics(X0, np.zeros(6), np.zeros(6))
    inputs = np.array([(0.0, *tau), (0.05, *tau)],
                      dtype=[("time", float)] + [(n, float) for n in TAUS])
    res = simulate_fmu(str(fmus[0]), stop_time=0.05, step_size=5e-4, input=inputs,
                       output=POSE + ["e1"], validate=True)
    assert len(res) == 101
    assert max(abs(res[n] - x).max() for n, x in zip(POSE, X0)) < 1e-9


def test_the_fmus_reproduce_their_reference_results(fmus):
    """Each model folder's reference.csv (the default pair's first 100 samples) is what these
    FMUs, built here from the package's sources, give: to its 12 digits."""
    from crusher_pin.fmu import reference

    for identifier, rows in reference.run(*fmus).items():
        ref = reference.read(identifier)
        assert rows.shape == ref.shape
        scale = np.maximum(np.abs(ref).max(axis=0), 1e-300)
        assert np.all(np.abs(rows - ref) <= 1e-11 * scale + 1e-15)


@pytest.mark.parametrize("version", [2, 3])
def test_the_plant_saves_restores_and_serializes_its_state(fmus, fmus3, version):
    """An FMU state taken mid-run, set again (directly and through its bytes), replays the same
    steps to the bit; every state block freed goes back; the controller says it cannot."""
    plant, controller = fmus if version == 2 else fmus3
    flag = "canGetAndSetFMUstate" if version == 2 else "canGetAndSetFMUState"
    assert _description(plant).find("CoSimulation").get(flag) == "true"
    assert _description(controller).find("CoSimulation").get(flag) == "false"
    r = FmuRunner(plant)
    s = r.slave
    get, put, free, ser, deser = ((s.getFMUstate, s.setFMUstate, s.freeFMUstate,
                                   s.serializeFMUstate, s.deSerializeFMUstate) if version == 2
                                  else (s.getFMUState, s.setFMUState, s.freeFMUState,
                                        s.serializeFMUState, s.deserializeFMUState))
    r.start({"disturbance_scale": 1.0})
    r.set(r.refs(TAUS), np.full(6, 420.0))
    pose = r.refs(POSE + RATES)

    def steps(k0):
        r.time = k0 * 5e-4
        for k in range(k0, k0 + 20):
            r.step(k * 5e-4, 5e-4)
        return r.get(pose)

    steps(0)
    state = get()
    first = steps(20)
    put(state)
    assert np.array_equal(steps(20), first)
    copy = deser(ser(state))
    put(copy)
    assert np.array_equal(steps(20), first)
    free(state)
    free(copy)
    r.close()
    assert r.blocks == 0
    c = FmuRunner(controller)
    c.start()
    from fmpy.fmi1 import FMICallException

    with pytest.raises(FMICallException):
        (c.slave.getFMUstate if version == 2 else c.slave.getFMUState)()
    assert "cannot save its state" in c.messages[-1]
    c.close()


@pytest.mark.parametrize("law", ["ctc", "robust"])
def test_every_law_exports_and_gives_the_commands_of_simulate(law, tmp_path):
    """The computed-torque and the robust law's controller FMUs (their law vectors as the
    parameters Kp1 ... / alpha, K, rho, eps) give simulate's commands, as ADRC's do."""
    kw = dict(control_rate=2000.0, control_delay=1, sensing="encoders")
    pair = export_fmus(tmp_path, controller=law, duration=0.05, **kw)
    names = {v.name for v in FmuRunner(pair[1]).md.modelVariables}
    assert ({"Kp1", "Kd6"} if law == "ctc" else {"alpha", "K", "rho", "eps"}) <= names
    F = _cosim(*pair, 100)
    ref = cp.simulate(law, "disturbed", 0.05, dt=5e-4, engine="lagrange", tolerance=1e-12, **kw)
    rel = np.abs(F - ref.tau[:100]).max(axis=1) / np.abs(ref.tau[:100]).max(axis=1)
    assert rel.max() < 1e-9


def test_the_controller_takes_another_rate_and_bandwidth(fmus, tmp_path):
    """sample_rate and observer_bandwidth are parameters of the constant-disturbance observer's
    controller FMU: set to 1 kHz and 600 rad/s it gives simulate's commands at those."""
    kw = dict(control_delay=1, sensing="encoders")
    pair = export_fmus(tmp_path, controller="ctc", control_rate=2000.0, duration=0.1, **kw)
    P, C = FmuRunner(pair[0]), FmuRunner(pair[1])
    P.start({"disturbance_scale": 1.0})
    C.start({"sample_rate": 1000.0, "observer_bandwidth": 600.0})
    e, tin, cin, cout = P.refs([f"e{i}" for i in range(1, 7)]), P.refs(TAUS), C.refs(LEGS), \
        C.refs(TAUS)
    F = np.empty((60, 6))
    with pytest.raises(CrusherError, match="must be 0.001 s"):
        C.step(0.0, 5e-4)
    C.start({"sample_rate": 1000.0, "observer_bandwidth": 600.0})
    for k in range(60):
        C.set(cin, P.get(e))
        C.step(k * 1e-3, 1e-3)
        F[k] = C.get(cout)
        P.set(tin, F[k])
        P.step(k * 1e-3, 1e-3)
    ref = cp.simulate("ctc", "disturbed", 0.06, dt=1e-3, engine="lagrange", tolerance=1e-12,
                      control_rate=1000.0, observer_bandwidth=600.0, **kw)
    rel = np.abs(F - ref.tau[:60]).max(axis=1) / np.abs(ref.tau[:60]).max(axis=1)
    assert rel.max() < 1e-9
    with pytest.raises(CrusherError, match="sample_rate = 0 Hz"):
        C.start({"sample_rate": 0.0})
    P.close()
    C.close()


def test_engine_fmu_carries_the_bed():
    """The crushing run on engine "fmu" (its own FMU, the bed on): the bed's load it records is
    the Lagrange engine's, the same plant model, to 1e-6 of its size."""
    kw = dict(control_rate=2000.0, control_delay=1, sensing="encoders", bed_feedforward=1.0,
              dt=5e-4, tolerance=1e-12)
    a = cp.simulate("adrc", "crushing", 0.05, engine="lagrange", **kw)
    b = cp.simulate("adrc", "crushing", 0.05, engine="fmu", **kw)
    scale = np.abs(a.material_load).max()
    assert scale > 1.0
    assert np.abs(b.material_load - a.material_load).max() < 1e-6 * scale
    assert np.abs(b.external_load - a.external_load).max() < 1e-6 * scale
