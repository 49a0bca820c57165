"""Cross-validation machinery: compare two implementations of the same quantities.

Generic on purpose: the same :func:`compare` checks Pinocchio against our
Lagrange model for the crusher and, in the tests, Pinocchio against a
textbook double pendulum, so the checker itself is checked.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

import numpy as np

Quantity = tuple[Callable[..., np.ndarray], Callable[..., np.ndarray]]


def relative_error(a: np.ndarray, ref: np.ndarray, floor: float = 1e-300) -> float:
    """max|a − ref| / max|ref| (the floor guards an all-zero reference)."""
    a, ref = np.asarray(a, dtype=float), np.asarray(ref, dtype=float)
    if a.shape != ref.shape:
        raise ValueError(f"shape mismatch {a.shape} vs {ref.shape}")
    return float(np.max(np.abs(a - ref)) / max(float(np.max(np.abs(ref))), floor))


@dataclass(frozen=True)
class Comparison:
    """Relative errors of one quantity over all states."""

    name: str
    errors: np.ndarray

    @property
    def max(self) -> float:
        """Largest relative error."""
        return float(self.errors.max())

    @property
    def median(self) -> float:
        """Median relative error."""
        return float(np.median(self.errors))

    def passes(self, tolerance: float) -> bool:
        """True when every state agrees to ``tolerance``."""
        return self.max <= tolerance


def compare(quantities: Mapping[str, Quantity], states: Iterable[tuple]) -> dict[str, Comparison]:
    """Evaluate each (candidate, reference) pair on every state tuple; relative errors."""
    errors: dict[str, list[float]] = {name: [] for name in quantities}
    for state in states:
        for name, (candidate, reference) in quantities.items():
            errors[name].append(relative_error(candidate(*state), reference(*state)))
    return {n: Comparison(n, np.array(e)) for n, e in errors.items()}


def markdown_table(results: Mapping[str, Comparison], tolerance: float) -> str:
    """The comparison as a Markdown table (quantity, max, median, pass)."""
    rows = ["| quantity | max rel. error | median rel. error | within tolerance |",
            "|---|---|---|---|"]
    for r in results.values():
        rows.append(f"| {r.name} | {r.max:.3e} | {r.median:.3e} | "
                    f"{'yes' if r.passes(tolerance) else 'NO'} (<= {tolerance:g}) |")
    return "\n".join(rows)


def crusher_states(crusher, n: int, seed: int = 0):
    """n seeded (X, Ẋ, τ) states: poses across the workspace, rates up to ~4× the
    gyration's (|ṗ| <= 0.3 m/s, |Θ̇| <= 1 rad/s), forces 392 ± 300 N."""
    rng = np.random.default_rng(seed)
    poses = crusher.sample_poses(n, rng)
    rates = rng.uniform(-1, 1, (n, 6)) * np.array([0.3, 0.3, 0.3, 1.0, 1.0, 1.0])
    forces = 392.43 + rng.uniform(-300, 300, (n, 6))
    return list(zip(poses, rates, forces))


def crusher_quantities(crusher, lagrange) -> dict[str, Quantity]:
    """Pinocchio (candidate) against the Lagrange model (reference), per state (X, Ẋ, τ)."""
    dyn = crusher.dynamics
    cache: dict = {}

    def task(X, Xd):
        key = (X.tobytes(), Xd.tobytes())
        if key not in cache:
            cache.clear()
            cache[key] = dyn.task_space(X, Xd)
        return cache[key]

    return {
        "M": (lambda X, Xd, tau: task(X, Xd)[0], lambda X, Xd, tau: lagrange.mass_matrix(X)),
        "C·Xd": (lambda X, Xd, tau: task(X, Xd)[1], lambda X, Xd, tau: lagrange.coriolis(X, Xd)),
        "G": (lambda X, Xd, tau: task(X, Xd)[2], lambda X, Xd, tau: lagrange.gravity(X)),
        "J": (lambda X, Xd, tau: task(X, Xd)[3], lambda X, Xd, tau: lagrange.jacobian(X)),
        "forward dynamics": (lambda X, Xd, tau: dyn.forward(X, Xd, tau),
                             lambda X, Xd, tau: lagrange.forward_dynamics(X, Xd, tau)),
        "inverse dynamics": (
            lambda X, Xd, tau: dyn.inverse(X, Xd, lagrange.forward_dynamics(X, Xd, tau)),
            lambda X, Xd, tau: lagrange.inverse_dynamics(X, Xd,
                                                         lagrange.forward_dynamics(X, Xd, tau))),
    }


#: [m, rad] the step of Ṁ's differences along the unit direction of Ẋ
SKEW_STEP = 1e-4


def skew_residual(lagrange, X: np.ndarray, Xd: np.ndarray, h: float = SKEW_STEP) -> float:
    """‖N + Nᵀ‖∞ / ‖N‖∞ for N = Ṁ − 2C: Ṁ = ‖Ẋ‖·∂M/∂u along u = Ẋ/‖Ẋ‖ by central
    differences at steps h and h/2 extrapolated (Richardson: truncation ~h⁴, rounding
    ~ε·‖M‖/h, so h is a step in pose units, not scaled by the rate; measured 1.3e-10 at
    h = 1e-4 over 1,200 states, where h·Ẋ with h = 1e-6 gave up to 1.2e-8). The perturbed
    poses skip the workspace check: M's formula holds a tenth of a millimetre past a stroke
    end, where a sampled state may lie."""
    X, Xd = np.asarray(X, dtype=float), np.asarray(Xd, dtype=float)
    speed = float(np.linalg.norm(Xd))
    if speed == 0.0:
        return 0.0
    u, zero = Xd / speed, np.zeros(6)

    def diff(d: float) -> np.ndarray:
        plus = lagrange.terms(X + d * u, zero, check=False)[0]
        minus = lagrange.terms(X - d * u, zero, check=False)[0]
        return (plus - minus) / (2 * d)

    Mdot = speed * (4.0 * diff(h / 2) - diff(h)) / 3.0
    N = Mdot - 2.0 * lagrange.coriolis_matrix(X, Xd)
    return float(np.abs(N + N.T).max() / np.abs(N).max())


@dataclass(frozen=True)
class PassiveMotion:
    """Outcome of a passive run under constant actuator forces."""

    duration: float  # [s]
    dt: float  # [s]
    energy_drift: float  # [J] max |H(t) − H(0)|, H = T + V − Σ τ_i·l_i
    kinetic_scale: float  # [J] max kinetic energy during the run
    loop_drift: float  # [m] max loop residual before projection
    loop_residual_end: float  # [m] loop residual of the final state
    projected: bool


def passive_motion(crusher, duration: float = 5.0, dt: float = 1e-3, project: bool = True,
                   inverted: bool = True, integrator: str = "rk4") -> PassiveMotion:
    """Integrate the tree with Pinocchio under constant forces and measure the drift of
    H = T + V_gravity − Σ τ_i·l_i, which the exact flow conserves.

    The simulation engine is the closed loop's (:class:`~crusher_pin.sim.closed_loop.ClosedLoop`
    with :class:`~crusher_pin.control.laws.ConstantForces`), stepped with fixed steps dt.
    With the legs in compression every equilibrium of constant-force motion is
    unstable (growth rates of 4–10 s⁻¹ at home), so the run leaves the
    workspace within a second. ``inverted`` reverses gravity (the machine
    hung upside down: legs in tension), where the motion stays bounded.
    """
    import pinocchio as pin

    from ..control.laws import ConstantForces
    from ..machine.model import Crusher
    from ..sim.closed_loop import ClosedLoop
    from ..sim.integrators import make_integrator

    c = Crusher(type(crusher.chain)(crusher.chain.path, with_visuals=False), crusher.params)
    if inverted:
        c.model.gravity = pin.Motion(-crusher.model.gravity.vector)
    X0 = c.params.home_pose
    tau = c.inverse_dynamics(X0, np.zeros(6), np.zeros(6))
    rest = (X0, np.zeros(6), np.zeros(6))
    system = ClosedLoop(c, ConstantForces(tau), lambda t: rest, project=project)
    integ = make_integrator(integrator, dt, None)
    X = X0 + np.array([0.005, -0.004, 0.003, 0.01, -0.01, 0.02])
    Xd = np.array([0.02, 0.01, -0.02, 0.1, 0.05, -0.1])
    y = system.state(c, X, Xd)
    nq = system.nq

    def energy(y):
        q = y[:nq]
        T, V = c.energy(q, system.evaluate(0.0, y)[1])
        return T, T + V - tau @ q[c.leg_q[:, 2]]

    H0 = energy(y)[1]
    dH = kin = 0.0
    for k in range(int(round(duration / dt))):
        y = integ.advance(system, k * dt, y, (k + 1) * dt)
        T, H = energy(y)
        dH, kin = max(dH, abs(H - H0)), max(kin, T)
    return PassiveMotion(duration, dt, dH, kin, system.step_drift, c.loop_residual(y[:nq]),
                         project)
