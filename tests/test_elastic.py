"""The elastic machine (issue 44): its parameters, the Pinocchio tree with spring freedoms,
the Lagrange model's leg springs, the rigid limit and the natural frequencies' known answers."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin.errors import ConfigurationError, ParameterError, WorkspaceError
from crusher_pin.machine.modes import natural_modes

SPEC_EXAMPLE = {"leg_stiffness": 1.5e8, "leg_damping": 2e3, "drive_mass": 5.0,
                "hinge_stiffness": 3e8}


@pytest.fixture(scope="module")
def legs_only(params):
    return cp.build(cp.plant_parameters(params, {"leg_stiffness": 1.5e8, "leg_damping": 2e3,
                                                 "drive_mass": 5.0}))


def _rigid_with_drive_mass(params, drive_mass):
    """The rigid machine with the drives' mass on its actuators (Pinocchio's armature)."""
    c = cp.build(params)
    c.model.armature[c.actuator_v] = drive_mass
    return c


# -- parameters ------------------------------------------------------------------------
def test_spec_example_builds_the_elastic_tree(params):
    c = cp.build(cp.plant_parameters(params, SPEC_EXAMPLE))
    assert c.model.nv == 24 + 6 + 18 and c.freedoms == 30
    assert c.springs[:2] == ["leg1_drive", "leg2_drive"] and c.springs[-1] == "leg6_socket_z"
    assert c.elastic.leg_stiffness.tolist() == [1.5e8] * 6
    assert c.loop_residual(c.configuration(params.home_pose)) < 1e-12


@pytest.mark.parametrize("changes", [{}, SPEC_EXAMPLE,
                                     {"leg_stiffness": [1e8, 2e8, 3e8, 4e8, 5e8, 6e8],
                                      "drive_mass": 0.5, "hinge_error": 1e-3, "seed": 2}])
def test_parameter_file_round_trip(params, tmp_path, changes):
    p = cp.plant_parameters(params, changes)
    back = type(p).from_file(p.to_file(tmp_path / "machine.toml"))
    for f in dataclasses.fields(p):
        a, b = getattr(p, f.name), getattr(back, f.name)
        if isinstance(a, float):
            assert b == pytest.approx(a, rel=1e-15, abs=1e-18), f.name
        else:
            np.testing.assert_allclose(np.asarray(b, dtype=float), np.asarray(a, dtype=float),
                                       rtol=1e-15, atol=1e-18, err_msg=f.name)


@pytest.mark.parametrize("plant, match", [
    ({"leg_stiffness": -1e8, "drive_mass": 1.0}, r"leg_stiffness of leg 1 = -1.*> 0"),
    ({"leg_stiffness": 0.0, "drive_mass": 1.0}, r"leg_stiffness of leg 1 = 0.*> 0"),
    ({"leg_stiffness": float("nan"), "drive_mass": 1.0}, r"leg_stiffness .*finite"),
    ({"leg_stiffness": [1e8, 1e8, float("inf"), 1e8, 1e8, 1e8], "drive_mass": 1.0},
     r"leg_stiffness of leg 3 = inf"),
    ({"leg_stiffness": [1e8] * 5, "drive_mass": 1.0}, r"six numbers.*got 5"),
    ({"leg_stiffness": 1e8}, r"drive_mass = None .*leg spring"),
    ({"leg_stiffness": 1e8, "drive_mass": 0.0}, r"drive_mass = 0.0 kg must be > 0"),
    ({"leg_stiffness": 1e8, "drive_mass": -2.0}, r"drive_mass = -2.0 kg must be > 0"),
    ({"leg_damping": 1e3}, r"leg_damping needs leg_stiffness"),
    ({"drive_mass": 3.0}, r"drive_mass = 3.0 kg needs leg_stiffness"),
    ({"hinge_stiffness": [1e8, -1.0, 1e8, 1e8, 1e8, 1e8]}, r"hinge_stiffness of leg 2 = -1"),
    ({"hinge_damping": -5.0, "hinge_stiffness": 1e8}, r"hinge_damping of leg 1 = -5.*>= 0"),
    ({"leg_stifness": 1e8}, r"did you mean 'leg_stiffness'"),
])
def test_bad_compliance_is_one_line_naming_the_value(params, plant, match):
    with pytest.raises((ConfigurationError, ParameterError), match=match) as info:
        cp.plant_parameters(params, plant)
    assert "\n" not in str(info.value)


def test_rigid_parameters_build_the_rigid_tree(params, crusher):
    c = cp.build(params)
    assert c.elastic is None and c.model.nv == crusher.model.nv == 24 and c.freedoms == 6


def test_pinocchio_takes_the_parameters_gravity(params):
    """A plant with another g: Pinocchio's tree and the Lagrange model agree (the tree used
    Pinocchio's default 9.81 m/s² before)."""
    p = params.replace(gravity=3.0)
    c, lm = cp.build(p), cp.LagrangeModel(p)
    X = params.home_pose
    np.testing.assert_allclose(c.forward_dynamics(X, np.zeros(6), np.zeros(6)),
                               lm.forward_dynamics(X, np.zeros(6), np.zeros(6)), atol=1e-10)


def test_the_elastic_machine_refuses_rigid_answers(legs_only, params):
    with pytest.raises(ConfigurationError, match="elastic"):
        legs_only.forward_dynamics(params.home_pose, np.zeros(6), np.zeros(6))


# -- dynamics ----------------------------------------------------------------------------
def test_pinocchio_elastic_equals_lagrange_elastic(legs_only):
    """50 random states (pose, rates, deflections, forces): the two independent models agree to
    1e-10 relative. Both are given the same spring deflection s = l − u (each its own l: the
    URDF's printed geometry differs from the parameters' by ~1e-13 m, which a 150 N/µm spring
    turns into 2e-5 N)."""
    c, lm = legs_only, cp.LagrangeModel(legs_only.params)
    rng = np.random.default_rng(44)
    worst = 0.0
    for X in c.sample_poses(50, rng):
        Xd, ud = 0.2 * rng.standard_normal(6), 0.2 * rng.standard_normal(6)
        s, tau = 1e-4 * rng.standard_normal(6), 3e3 * rng.standard_normal(6)
        a1, e1 = c.elastic.forward(X, Xd, c.leg_lengths(X) - s, ud, tau)
        a2, e2 = lm.elastic_forward(X, Xd, lm.leg_lengths(X) - s, ud, tau)
        worst = max(worst, np.abs(a1 - a2).max() / np.abs(a2).max(),
                    np.abs(e1 - e2).max() / np.abs(e2).max())
    assert worst < 1e-10


def test_stiff_legs_recover_the_rigid_machine(params):
    """k = 1e12 N/m, the spring carrying the rigid machine's leg force f = τ − m_d·l̈ and not
    stretching (u̇ = l̇): the elastic accelerations are the rigid machine's (with the drives'
    mass on its actuators) to 1e-6 relative, at 50 random states."""
    m_d = 5.0
    el = cp.build(params.replace(leg_stiffness=1e12, drive_mass=m_d))
    rigid = _rigid_with_drive_mass(params, m_d)
    dyn = rigid.dynamics
    rng = np.random.default_rng(45)
    worst = 0.0
    for X in el.sample_poses(50, rng):
        Xd, tau = 0.2 * rng.standard_normal(6), 3e3 * rng.standard_normal(6)
        R, q, v = dyn._tree_state(X, Xd)
        a = dyn.tree_forward(q, v, dyn.actuation(tau))
        Xdd_rigid, ldd = dyn.task_acceleration(X, Xd, R, v, a), a[rigid.actuator_v]
        f = tau - m_d * ldd
        l, ld = el.leg_lengths(X), el.jacobian(X) @ Xd
        Xdd, udd = el.elastic.forward(X, Xd, l + f / 1e12, ld, tau)
        worst = max(worst, np.abs(Xdd - Xdd_rigid).max() / np.abs(Xdd_rigid).max(),
                    np.abs(udd - ldd).max() / np.abs(ldd).max())
    assert worst < 1e-6


def test_elastic_energy_is_conserved_without_damping(params):
    """Free vibration of the undamped machine (legs and hinges) from a deflected state: kinetic
    + gravitational + elastic energy stays constant along a fine RK4 run (no drive force)."""
    c = cp.build(params.replace(leg_stiffness=1.5e8, drive_mass=5.0, hinge_stiffness=3e8))
    el = c.elastic
    X, e = params.home_pose.copy(), el.rest(params.home_pose)
    e[:6] += 1e-5
    y, yd = np.concatenate([X, e]), np.zeros(6 + el.n)

    def f(y, yd):
        Xdd, edd = el.forward(y[:6], yd[:6], y[6:], yd[6:], np.zeros(6))
        return np.concatenate([Xdd, edd])

    def energy(y, yd):
        return sum(el.energy(y[:6], yd[:6], y[6:], yd[6:]))

    E0, h = energy(y, yd), 2e-6
    for _ in range(200):  # 0.4 ms: several periods of the 2.3 kHz socket modes
        k1v, k1a = yd, f(y, yd)
        k2v, k2a = yd + h / 2 * k1a, f(y + h / 2 * k1v, yd + h / 2 * k1a)
        k3v, k3a = yd + h / 2 * k2a, f(y + h / 2 * k2v, yd + h / 2 * k2a)
        k4v, k4a = yd + h * k3a, f(y + h * k3v, yd + h * k3a)
        y = y + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        yd = yd + h / 6 * (k1a + 2 * k2a + 2 * k3a + k4a)
    elastic0 = 0.5 * 1.5e8 * 6 * 1e-10  # the energy put into the legs [J]
    assert abs(energy(y, yd) - E0) < 1e-4 * elastic0


# -- natural frequencies -------------------------------------------------------------------
def _task_terms(params):
    lm = cp.LagrangeModel(params)
    X = params.home_pose
    return lm, X, lm.mass_matrix(X), lm.jacobian(X)


def test_frequencies_are_the_eigenvalues_of_jt_k_j(params):
    """No gravity (no preload): drives held, K = Jᵀ·diag(k)·J, and the frequencies match
    eig(M⁻¹·K) to 1e-6 with M the rigid task-space mass matrix (Pinocchio's: the legs' masses
    placed as the elastic model places them; the Lagrange model's: the same to 1e-12)."""
    k = np.array([1.0e8, 1.2e8, 1.4e8, 1.6e8, 1.8e8, 2.0e8])
    p = params.replace(gravity=0.0, leg_stiffness=tuple(k), drive_mass=5.0)
    modes = natural_modes(cp.build(p))
    rigid = cp.build(params.replace(gravity=0.0))
    M = rigid.task_dynamics(p.home_pose, np.zeros(6))[0]
    J = rigid.jacobian(p.home_pose)
    exact = np.sort(np.sqrt(np.linalg.eigvals(np.linalg.solve(M, J.T @ np.diag(k) @ J)).real))
    np.testing.assert_allclose(modes.frequencies_hz, exact / (2 * np.pi), rtol=1e-6)
    _, _, M_l, J_l = _task_terms(p)
    lagrange = np.sort(np.sqrt(np.linalg.eigvals(np.linalg.solve(M_l, J_l.T @ np.diag(k) @ J_l))
                               .real)) / (2 * np.pi)
    np.testing.assert_allclose(modes.frequencies_hz, lagrange, rtol=1e-2)
    np.testing.assert_allclose(modes.damping_ratios, 0.0, atol=1e-9)


def test_preload_adds_the_geometric_stiffness(params):
    """Under gravity the legs carry the static forces τ = J⁻ᵀ·G; the stiffness with the drives
    held is the Hessian of the potential, Jᵀ·k·J + ∂G/∂X − Σ τ_i·∂²l_i/∂X² (the Lagrange
    model's G and J, differentiated here), and the frequencies follow it to 1e-6."""
    p = params.replace(leg_stiffness=1.5e8, drive_mass=5.0)
    modes = natural_modes(cp.build(p))
    lm, X, M, J = _task_terms(p)
    tau = np.linalg.solve(J.T, lm.gravity(X))
    np.testing.assert_allclose(modes.forces, tau, rtol=1e-6)
    h = 1e-6
    dG = np.empty((6, 6))
    H = np.zeros((6, 6))
    for k in range(6):
        dx = np.zeros(6)
        dx[k] = h
        dG[:, k] = (lm.gravity(X + dx) - lm.gravity(X - dx)) / (2 * h)
        dJ = (lm.jacobian(X + dx) - lm.jacobian(X - dx)) / (2 * h)  # ∂J_ij/∂X_k
        H[:, k] = tau @ dJ
    K = J.T @ (1.5e8 * J) + dG - H
    exact = np.sort(np.sqrt(np.linalg.eigvals(np.linalg.solve(M, K)).real)) / (2 * np.pi)
    np.testing.assert_allclose(modes.frequencies_hz, exact, rtol=1e-6)
    # and the preload is not negligible at this tolerance: Jᵀ·k·J alone is 1e-5 off
    bare = np.sort(np.sqrt(np.linalg.eigvals(np.linalg.solve(M, J.T @ (1.5e8 * J))).real))
    assert np.abs(bare / (2 * np.pi) / modes.frequencies_hz - 1).max() > 5e-6


def test_a_drive_on_its_spring_rings_at_sqrt_k_over_m(params):
    """The mantle held: every drive side is a mass m_d on its leg spring, f = √(k/m_d)/2π."""
    k = np.array([0.8e8, 1e8, 1.2e8, 1.4e8, 1.6e8, 1.8e8])
    c = cp.build(params.replace(leg_stiffness=tuple(k), drive_mass=2.5))
    modes = natural_modes(c, held="mantle")
    np.testing.assert_allclose(modes.frequencies_hz, np.sort(np.sqrt(k / 2.5)) / (2 * np.pi),
                               rtol=1e-9)
    assert modes.shapes.shape == (6, 12)
    # each mode moves one drive only
    assert np.all(np.sort(np.abs(modes.shapes[:, 6:]), axis=1)[:, -2] < 1e-6)


def test_the_first_mode_of_76_n_per_um_legs_is_105_hz(params):
    """The issue's figure: the mantle on 76 N/µm legs (a 63 mm hydraulic cylinder's oil
    column), drives held, rings from 105 Hz; the frequencies scale with √k."""
    m76 = natural_modes(cp.build(params.replace(leg_stiffness=7.6e7, drive_mass=5.0)))
    m150 = natural_modes(cp.build(params.replace(leg_stiffness=1.5e8, drive_mass=5.0)))
    assert m76.frequencies_hz[0] == pytest.approx(105.0, abs=0.5)
    np.testing.assert_allclose(m150.frequencies_hz / m76.frequencies_hz,
                               np.sqrt(1.5e8 / 7.6e7), rtol=1e-4)


def test_stiff_hinges_recover_the_leg_spring_machine(params):
    """Hinge springs of 1e12 N/m: the sockets ride with the mantle, and the sockets and the
    mantle's body together are the published mantle, so the modes are the leg-spring machine's
    (to 1e-4); with 300 N/µm hinges in series the machine rings lower."""
    legs = natural_modes(cp.build(params.replace(leg_stiffness=1.5e8, drive_mass=5.0)))
    stiff = natural_modes(cp.build(params.replace(leg_stiffness=1.5e8, drive_mass=5.0,
                                                  hinge_stiffness=1e12)))
    np.testing.assert_allclose(stiff.frequencies_hz[:6], legs.frequencies_hz, rtol=1e-4)
    assert stiff.frequencies_hz[6] > 10 * legs.frequencies_hz[-1]
    both = natural_modes(cp.build(cp.plant_parameters(params, SPEC_EXAMPLE)))
    assert both.frequencies_hz.size == 24
    assert both.frequencies_hz[0] < 0.9 * legs.frequencies_hz[0]
    assert 0 < both.damping_ratios[0] < 0.05


def test_modes_refuse_what_has_none(params, crusher, legs_only):
    with pytest.raises(ConfigurationError, match="rigid machine has no natural modes"):
        natural_modes(crusher)
    with pytest.raises(ConfigurationError, match="held = 'legs' must be one of"):
        natural_modes(legs_only, held="legs")
    far = params.home_pose + np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    with pytest.raises(WorkspaceError):
        natural_modes(legs_only, far)


# -- the elastic plant ---------------------------------------------------------------------
def test_a_stiff_elastic_machine_runs_as_the_rigid_one(params):
    """5 ms of the computed-torque law on legs of 1e9 and 1e10 N/m (modes at 7-22 kHz,
    resolved by the plant's RK4 step) against the rigid machine with the drives' 0.5 kg on its
    actuators (Pinocchio's armature, the NumPy engine at a 1e-12 tolerance): the difference
    falls as 1/k (≈2e-8 → 2e-9 m, rad), the rigid limit; the plant starts on loaded springs
    (no drop) and its loops hold to rounding."""
    rigid = cp.build(params)
    rigid.model.armature[rigid.actuator_v] = 0.5
    ref = cp.simulate("ctc", "disturbed", 0.005, crusher=rigid, dt=1e-3, backend="numpy",
                      tolerance=1e-12)
    gaps = []
    for k in (1e9, 1e10):
        c = cp.build(params.replace(leg_stiffness=k, drive_mass=0.5))
        el = cp.simulate("ctc", "disturbed", 0.005, crusher=c, dt=1e-3)
        gaps.append(np.abs(el.X - ref.X).max())
        assert el.max_loop_residual < 1e-12
    assert el.meta["integrator"].startswith("rk4") and el.meta["elastic"]["freedoms"] == 12
    assert gaps[1] < 1e-8 and 5 < gaps[0] / gaps[1] < 20, gaps


def test_the_encoder_side_is_what_the_encoders_read(params):
    """At rest on loaded springs a drive encoder reads u = l + τ/k, a leg scale l."""
    from crusher_pin.sim.plants.elastic import ElasticPlant

    c = cp.build(params.replace(leg_stiffness=1.5e8, drive_mass=5.0))
    X = params.home_pose
    reads = {}
    for side in ("leg", "drive"):
        plant = ElasticPlant(c, cp.SimulationConfig(encoder_side=side))
        plant.bind(None, None, None)
        plant.reset(0.0, X, np.zeros(6))
        reads[side] = plant.sense(True)[2]
    np.testing.assert_allclose(reads["leg"], c.leg_lengths(X), atol=1e-12)
    static = natural_modes(c).forces
    np.testing.assert_allclose(reads["drive"] - reads["leg"], static / 1.5e8, rtol=1e-6)
    assert np.all(static > 0)  # the drives push: the springs are compressed, u > l


def test_elastic_runs_refuse_what_they_cannot_do(params):
    hinged = cp.build(params.replace(hinge_stiffness=3e8))
    with pytest.raises(ConfigurationError, match="engine 'lagrange' runs the elastic machine "
                                                 "with leg springs only"):
        cp.simulate("ctc", "disturbed", 0.01, crusher=hinged, engine="lagrange")
    with pytest.raises(ConfigurationError, match="encoder_side"):
        cp.SimulationConfig(encoder_side="motor")


def test_the_controller_keeps_its_rigid_model(params):
    p = cp.plant_parameters(params, SPEC_EXAMPLE)
    model = cp.controller_model("disturbed", p)
    assert not model.params.elastic and model.params.rod_mass == 0.0


# -- the command line ----------------------------------------------------------------------
def test_cli_modes_writes_the_table(tmp_path, params):
    from crusher_pin.cli import main

    assert main(["modes", "--out", str(tmp_path / "m")]) == 0
    result = __import__("json").loads((tmp_path / "m" / "modes.json").read_text())
    home = result["home"]["frequencies_hz"]
    assert home == sorted(home) and len(home) == 24 and 110 < home[0] < 130
    assert len(result["gyration"]) == 12 and (tmp_path / "m" / "modes.png").stat().st_size
    assert (tmp_path / "m" / "modes.csv").read_text().count("\n") == 1 + 13 * 24
    rigid = params.to_file(tmp_path / "rigid.toml")
    assert main(["modes", "--plant-params", str(rigid), "--out", str(tmp_path / "r")]) == 2
    assert not (tmp_path / "r").exists()


# -- the other engines ---------------------------------------------------------------------
def test_the_exports_carry_the_springs(params, tmp_path, capsys):
    """The elastic machine's MJCF and Drake URDF load in their engines with the springs as
    the engines' own elements; the export command takes the machine's parameter file."""
    from crusher_pin.cli import main

    p = cp.plant_parameters(params, SPEC_EXAMPLE)
    file = p.to_file(tmp_path / "elastic.toml")
    assert main(["export", "--format", "urdf", "--plant-params", str(file),
                 "--out", str(tmp_path / "u")]) == 0
    text = (tmp_path / "u" / "robotic_crusher.urdf").read_text()
    assert text.count('type="prismatic"') == 6 + 6 + 18
    mujoco = pytest.importorskip("mujoco")
    assert main(["export", "--format", "mjcf", "--plant-params", str(file),
                 "--out", str(tmp_path / "m")]) == 0
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "m" / "robotic_crusher.xml"))
    assert m.nv == 48 and sorted(set(np.round(m.jnt_stiffness, 3))) == [0.0, 1.5e8, 3e8]
    assert m.dof_armature.max() == 5.0
    pytest.importorskip("pydrake")
    assert main(["export", "--format", "drake", "--plant-params", str(file),
                 "--out", str(tmp_path / "d")]) == 0
    assert "49 positions" in capsys.readouterr().out  # the command's own check loaded it
    from crusher_pin.sim.plants.drake import parse

    plant = parse(tmp_path / "d" / "robotic_crusher_drake.urdf")
    assert plant.num_velocities() == 48 and plant.num_force_elements() == 1 + 24


def test_three_engines_agree_on_the_frequencies(params):
    """Legs of 150 N/µm, drives held: MuJoCo's and Drake's own dynamics give Pinocchio's six
    frequencies to 1e-4 (validation/modes_crosscheck.py: 2.4e-5 and 4.6e-5)."""
    pytest.importorskip("mujoco")
    pytest.importorskip("pydrake")
    from crusher_pin.reports.engine_modes import drake_modes, mujoco_modes

    c = cp.build(params.replace(leg_stiffness=1.5e8, leg_damping=2e3, drive_mass=5.0))
    ref = natural_modes(c).frequencies_hz
    np.testing.assert_allclose(mujoco_modes(c, count=6), ref, rtol=1e-4)
    np.testing.assert_allclose(drake_modes(c, count=6), ref, rtol=1e-4)


# -- the sampled loop on springs -------------------------------------------------------------
def test_the_sampled_loop_on_the_rigid_machine_is_the_scalar_loop(crusher, params):
    """On the rigid machine the linearised MIMO loop splits into the scalar loops of
    validation/adrc_report.py, one per eigenvalue κ of M⁻¹·M̂: the same spectral radius (to
    the plant's gravity stiffness, 2e-4) and Ms (to 1 %)."""
    import importlib.util
    from pathlib import Path

    from crusher_pin.sim.sampled_loop import adrc_loop

    path = Path(__file__).resolve().parents[1] / "validation" / "adrc_report.py"
    spec = importlib.util.spec_from_file_location("adrc_report", path)
    ar = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ar)
    X = params.home_pose
    M = cp.LagrangeModel(params).mass_matrix(X)
    Mh = cp.controller_model("disturbed", params).mass_matrix(X)
    kappa = np.linalg.eigvals(np.linalg.solve(M, Mh)).real
    loop = adrc_loop(crusher, 2000.0)
    assert loop.spectral_radius == pytest.approx(max(ar.closed_radius(k, 2000.0, 1)
                                                     for k in kappa), abs=2e-4)
    assert loop.ms == pytest.approx(max(ar.margins(k, 2000.0, 1)["ms"] for k in kappa), rel=1e-2)
    assert loop.stable and 45 < np.nanmin(loop.phase_margins_deg) < 55
    # the observer with the gyration's sinusoid in its disturbance model (356 rpm): its
    # internal model costs margin as the scalar loop says, to 2 % in Ms and 1.5° (its peak
    # sits near the 5.9 Hz gyration, where the plant's gravity stiffness the scalar loop
    # leaves out, up to 100 s⁻², is 7 % of ω², against 0.2 % at today's 40 Hz crossover)
    w = 2 * np.pi * 20
    omega = cp.SimulationConfig(trajectory="production").omega
    loop = adrc_loop(crusher, 2000.0, omega_c=w, omega_o=4 * w, harmonics=(1,),
                     trajectory="production")
    scalar = [ar.margins(k, 2000.0, 1, omega_c=w, omega_o=4 * w, harmonics=(1,), omega=omega)
              for k in kappa]
    assert loop.harmonics == (1,) and loop.ms == pytest.approx(max(m["ms"] for m in scalar),
                                                               rel=2e-2)
    assert loop.phase_margin_deg == pytest.approx(min(m["phase_margin_deg"] for m in scalar),
                                                  abs=1.5)


def test_drive_encoders_destabilise_todays_adrc_on_soft_legs(params):
    """150 N/µm legs at 2 kHz, today's ADRC (ω_c = 2π·40, ω_o = 4·ω_c, one sample of delay):
    with the encoders across the legs the loop is stable (as the time-domain run is), with
    motor-side encoders it is not (the run leaves the stroke); a bandwidth chosen below the
    legs' modes (ω_c = 2π·20, ω_o = 3·ω_c) holds on both sides with PM >= 40°, Ms <= 1.6."""
    from crusher_pin.sim.sampled_loop import adrc_loop

    c = cp.build(params.replace(leg_stiffness=1.5e8, leg_damping=2e3, drive_mass=5.0))
    assert adrc_loop(c, 2000.0, encoder_side="leg").stable
    assert adrc_loop(c, 2000.0, encoder_side="drive").spectral_radius > 1.05
    c76 = cp.build(params.replace(leg_stiffness=7.6e7, leg_damping=2e3, drive_mass=5.0))
    w = 2 * np.pi * 20
    for side in ("leg", "drive"):
        a = adrc_loop(c76, 2000.0, omega_c=w, omega_o=3 * w, encoder_side=side)
        assert a.stable and a.ms <= 1.6 and np.nanmin(a.phase_margins_deg) >= 40


def test_a_bandwidth_chosen_from_the_modes_holds_on_soft_legs_with_motor_encoders(params):
    """Issue 44's target on 76 N/µm legs at 2 kHz with motor encoders: the chosen design meets
    PM >= 40°, Ms <= 1.6 on the elastic linearised loop, 5 % more bandwidth does not (the top
    of the band), and the same design keeps the margins on stiffer legs and the rigid machine."""
    from crusher_pin.sim.sampled_loop import adrc_loop, choose_bandwidth

    def legs(k):
        return cp.build(params.replace(leg_stiffness=k, leg_damping=2e3 * np.sqrt(k / 1.5e8),
                                       drive_mass=5.0))

    chosen = choose_bandwidth(legs(7.6e7), 2000.0, encoder_side="drive", ratios=(2.0,))
    assert chosen.analysis.meets() and chosen.omega_o == pytest.approx(2 * chosen.omega_c)
    assert 2 * np.pi * 15 < chosen.omega_c < 2 * np.pi * 40  # below today's 40 Hz
    w = 1.05 * chosen.omega_c
    assert not adrc_loop(legs(7.6e7), 2000.0, omega_c=w, omega_o=2 * w,
                         encoder_side="drive").meets()
    for c in (legs(3e8), legs(1e10), cp.load()):
        assert adrc_loop(c, 2000.0, omega_c=chosen.omega_c, omega_o=chosen.omega_o,
                         encoder_side="drive").meets()
    assert chosen.gains == {"omega_c": chosen.omega_c, "omega_o": chosen.omega_o}


def test_choose_bandwidth_refuses_bad_settings(crusher):
    from crusher_pin.sim.sampled_loop import choose_bandwidth

    with pytest.raises(ConfigurationError, match=r"margins = \(0, 1.6\)"):
        choose_bandwidth(crusher, 2000.0, margins=(0, 1.6))
    with pytest.raises(ConfigurationError, match="ratio omega_o/omega_c = 0.5"):
        choose_bandwidth(crusher, 2000.0, ratios=(0.5,))
    with pytest.raises(ConfigurationError, match="reject_hz = nan"):
        choose_bandwidth(crusher, 2000.0, reject_hz=float("nan"))
    with pytest.raises(ConfigurationError, match="no ADRC bandwidth"):
        choose_bandwidth(crusher, 2000.0, margins=(89.0, 1.01), ratios=(2.0,))


def test_the_sampled_loop_refuses_bad_settings(crusher):
    from crusher_pin.sim.sampled_loop import adrc_loop

    with pytest.raises(ConfigurationError, match="encoder_side = 'motor'"):
        adrc_loop(crusher, 2000.0, encoder_side="motor")
    with pytest.raises(ConfigurationError, match="delay = -1"):
        adrc_loop(crusher, 2000.0, delay=-1)


def test_cli_modes_closed_loop(tmp_path):
    from crusher_pin.cli import main

    assert main(["modes", "--closed-loop", "--encoder-side", "drive", "--omega-c", "20",
                 "--out", str(tmp_path / "m")]) == 0
    cl = __import__("json").loads((tmp_path / "m" / "modes.json").read_text())["home"][
        "closed_loop"]
    assert cl["stable"] and cl["encoder_side"] == "drive" and cl["pole_frequencies_hz"]
    for bad in ("1500", "fast", "nan"):
        assert main(["modes", "--closed-loop", "--omega-c", bad, "--out",
                     str(tmp_path / "bad")]) == 2
    assert not (tmp_path / "bad").exists()


def test_view_animates_a_mode(tmp_path, capsys):
    """`crusher-pin view --mode N` draws mode N of the elastic machine (its frequency in the
    page's panel); a number that is no mode, or a mode with a run, is one line, exit 2."""
    pytest.importorskip("meshcat")
    from crusher_pin.cli import main
    from crusher_pin.reports.modes import machine, mode_result

    r = mode_result(machine(), 3)
    assert r.meta["frequency_hz"] == pytest.approx(223.5, abs=0.1)
    drawn = np.abs(r.X - r.X_d)  # its largest motion: 2 mm (a rotation × the hinge radius)
    assert max(drawn[:, :3].max(), drawn[:, 3:].max() * 0.28) == pytest.approx(2e-3, rel=1e-9)
    page = tmp_path / "mode.html"
    assert main(["view", "--mode", "1", "--html", str(page)]) == 0
    assert "120.7 Hz" in page.read_text()
    assert main(["view", "--mode", "25", "--html", str(tmp_path / "no.html")]) == 2
    assert "has 24 modes" in capsys.readouterr().err and not (tmp_path / "no.html").exists()
    assert main(["view", "--mode", "1", "--result", "x.npz"]) == 2


# -- deflection compensation -----------------------------------------------------------------
def test_deflection_compensation_removes_the_springs_static_deflection(params):
    """Motor encoders on 150 N/µm legs (ADRC below the legs' modes, stable there): the legs'
    ~390 N of gravity compress the springs by ~2.6 µm the encoders do not see, and the mantle
    sits 3.3 µm low; with the readings corrected by c·τ̄ (c = 1/k, τ̄ the force that acted,
    low-passed) it sits within 0.1 µm."""
    c = cp.build(params.replace(leg_stiffness=1.5e8, leg_damping=2e3, drive_mass=5.0))
    w = 2 * np.pi * 20
    z = {}
    for on in (False, True):
        r = cp.simulate("adrc", "disturbed", 0.3, crusher=c, control_rate=2000.0,
                        control_delay=1, sensing="encoders", encoder_side="drive",
                        deflection_compensation=on, gains={"omega_c": w, "omega_o": 3 * w})
        z[on] = float(r.error[r.t >= 0.2, 2].mean())
        assert r.meta["chain"] == ("python" if on else "compiled")
    assert z[False] < -3e-6 and abs(z[True]) < 1e-7


def test_deflection_compensation_needs_a_compliance_it_can_correct(params):
    from crusher_pin.sim.setup import deflection_compliance

    p = params.replace(leg_stiffness=1.5e8, drive_mass=5.0, hinge_stiffness=3e8)
    np.testing.assert_allclose(deflection_compliance(p, "drive"), 1 / 1.5e8 + 1 / 3e8)
    np.testing.assert_allclose(deflection_compliance(p, "leg"), 1 / 3e8)
    with pytest.raises(ConfigurationError, match="believes no compliance outside them"):
        deflection_compliance(params.replace(leg_stiffness=1.5e8, drive_mass=5.0), "leg")
    with pytest.raises(ConfigurationError, match="needs sensing = 'encoders'"):
        cp.SimulationConfig(deflection_compensation=True)
    with pytest.raises(ConfigurationError, match="must be true or false"):
        cp.SimulationConfig(deflection_compensation="yes", sensing="encoders",
                            control_rate=2000.0)


def test_three_engines_run_the_elastic_machine(params):
    """The same CTC run, 0.3 s `disturbed` on 150 N/µm legs, on Pinocchio's elastic plant, on
    MuJoCo's (its sprung slides) and on Drake's (its spring-dampers), from the same
    loaded-spring start: the RMS errors agree to 1 % (MuJoCo) and 2 % (Drake: 0.8 % on x at
    its 100 µs SAP step); motor encoders read the drives there too."""
    pytest.importorskip("mujoco")
    pytest.importorskip("pydrake")
    c = cp.build(params.replace(leg_stiffness=1.5e8, leg_damping=2e3, drive_mass=5.0))
    rms = {}
    for eng in ("pinocchio", "mujoco", "drake"):
        r = cp.simulate("ctc", "disturbed", 0.3, crusher=c, engine=eng, dt=1e-3)
        rms[eng] = np.array([r.metrics(t_from=0.1)[d]["rms"] for d in ("x", "y", "z", "alpha",
                                                                        "beta", "gamma")])
        assert r.max_loop_residual < 1e-7
    np.testing.assert_allclose(rms["mujoco"], rms["pinocchio"], rtol=1e-2)
    np.testing.assert_allclose(rms["drake"], rms["pinocchio"], rtol=2e-2)
    from crusher_pin.sim.plants.mujoco import MujocoPlant

    plant = MujocoPlant(c)
    plant.encoder_side = "drive"
    plant.set_state(params.home_pose, np.zeros(6))
    drives = plant.sense(True)[2]
    legs = plant._legs()[0]
    np.testing.assert_allclose(drives - legs, natural_modes(c).forces / 1.5e8, rtol=1e-3)
    from crusher_pin.sim.plants.drake import DrakePlant

    dk = DrakePlant(c)
    dk.encoder_side = "drive"
    dk.set_state(params.home_pose, np.zeros(6))
    np.testing.assert_allclose(dk.sense(True)[2] - dk._legs()[0],
                               natural_modes(c).forces / 1.5e8, rtol=1e-3)


def test_the_lagrange_model_runs_the_elastic_machine_as_pinocchio_does(params):
    """The independent check as a plant: 0.1 s of CTC on 150 N/µm legs, Pinocchio's elastic
    tree against the Lagrange model's leg springs, each from its own static equilibrium: the
    poses agree to 1e-11 m, rad (8e-14 measured)."""
    c = cp.build(params.replace(leg_stiffness=1.5e8, leg_damping=2e3, drive_mass=5.0))
    a, b = (cp.simulate("ctc", "disturbed", 0.1, crusher=c, engine=eng, dt=1e-3)
            for eng in ("pinocchio", "lagrange"))
    assert b.meta["engine"] == "lagrange"
    assert np.abs(a.X - b.X).max() < 1e-11
