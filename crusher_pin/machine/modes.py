"""The elastic machine's natural frequencies, damping ratios and mode shapes, linearised on its
constraint manifold about a static equilibrium (docs/elasticity.md, Modes).

The plant's own dynamics ÿ = f(y, ẏ, τ, d) (y = (X, e): the mantle's pose and the elastic
coordinates, :class:`~.elastic.ElasticMachine`) is differentiated by central differences about
the equilibrium (y*, 0, τ*). A hold is a constraint G·δy = 0 kept by an input channel B (the
drives' forces for ``held="drives"``, as hexapod makers state a first natural frequency with
the actuators locked at their length; a wrench on the mantle for ``held="mantle"``): its
reaction δτ = −(G·B)⁻¹·G·(F_y·δy + F_ẏ·δẏ) is eliminated, the motion written in an orthonormal
basis Z of G's null space, and the modes are the eigenvalues of

    A = [[0, I], [Zᵀ·P·F_y·Z, Zᵀ·P·F_ẏ·Z]],   P = I − B·(G·B)⁻¹·G.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ConfigurationError, ConvergenceError
from .kinematics import as_vector
from .parameters import HINGE_SOCKET_MASS

if TYPE_CHECKING:
    from .model import Crusher

HOLDS = ("drives", "mantle", "none")
#: a load on the mantle: (X, Ẋ) -> generalized force on X [N, N·m]
Load = Callable[[np.ndarray, np.ndarray], np.ndarray]
#: central-difference steps: positions [m, rad] and rates [m/s, rad/s] (the truncation error is
#: (step / 0.3 m)² relative, ~1e-13; checked against the exact eigenvalues in the tests)
POSITION_STEP = 1e-7
RATE_STEP = 1e-4
FORCE_STEP = 1.0  # [N, N·m] the accelerations are affine in τ and d: any step is exact
#: Newton on the static equilibrium stops when the accelerations are below this [m/s², rad/s²]
#: (1e-8 g; the floor is a stiff spring's rounding, k·eps·l/m_d ≈ 4e-9 m/s² at 180 N/µm)
EQUILIBRIUM_TOLERANCE = 1e-7
EQUILIBRIUM_ITERATIONS = 20


@dataclass(frozen=True)
class Modes:
    """Modes of a linearised machine, ascending in frequency.

    ``frequencies_hz`` (m,) the undamped natural frequencies |λ|/2π [Hz]; ``damping_ratios``
    (m,) −Re λ/|λ|; ``shapes`` (m, 6 + n) each mode's shape in the coordinates (X, e)
    (``coordinates`` names them), scaled so that its largest entry is 1; ``pose`` the
    mantle's pose X [m, rad]; ``equilibrium`` the elastic coordinates e* and ``forces`` the
    drives' forces τ* [N] of the static equilibrium; ``held`` what was held.
    """

    frequencies_hz: np.ndarray
    damping_ratios: np.ndarray
    shapes: np.ndarray
    coordinates: tuple[str, ...]
    pose: np.ndarray
    equilibrium: np.ndarray
    forces: np.ndarray
    held: str

    def as_dict(self) -> dict:
        """JSON-ready: frequencies, damping ratios, the pose and the equilibrium's forces."""
        return {"frequencies_hz": self.frequencies_hz.tolist(),
                "damping_ratios": self.damping_ratios.tolist(),
                "pose": self.pose.tolist(), "forces_n": self.forces.tolist(), "held": self.held}


def _elastic(crusher: Crusher):
    if crusher.elastic is None:
        raise ConfigurationError(
            "the rigid machine has no natural modes with its drives held: give it compliance "
            "(leg_stiffness with drive_mass, or hinge_stiffness; docs/elasticity.md)")
    return crusher.elastic


def _accelerations(el, y, yd, tau, load, wrench=None):
    d = None if load is None else load(y[:6], yd[:6])
    if wrench is not None:
        d = wrench if d is None else d + wrench
    Xdd, edd = el.forward(y[:6], yd[:6], y[6:], yd[6:], tau, d)
    return np.concatenate([Xdd, edd])


def _central(fun, x0: np.ndarray, step: float) -> np.ndarray:
    cols = []
    for k in range(x0.size):
        dx = np.zeros(x0.size)
        dx[k] = step
        cols.append((fun(x0 + dx) - fun(x0 - dx)) / (2.0 * step))
    return np.stack(cols, axis=1)


def equilibrium(crusher: Crusher, X: np.ndarray, load: Load | None = None):
    """(e*, τ*): the elastic coordinates and drives' forces [N] that hold the mantle at rest at
    pose X under gravity (and ``load``: a generalized force on X [N, N·m] as a function of the
    mantle's (X, Ẋ)), by Newton.

    Raises :class:`ConvergenceError` when the accelerations do not fall below
    :data:`EQUILIBRIUM_TOLERANCE` (or, for springs so stiff on masses so light that rounding
    alone is more, 32 × that rounding: eps·l·k/m)."""
    el = _elastic(crusher)
    X = as_vector(X, 6, "X")
    crusher.check_workspace(X)
    zero = np.zeros(6 + el.n)
    e, tau = el.rest(X), np.zeros(6)

    def residual(w):
        return _accelerations(el, np.concatenate([X, w[:el.n]]), zero, w[el.n:], load)

    w = np.concatenate([e, tau])
    tol = max(EQUILIBRIUM_TOLERANCE, _rounding_floor(crusher))
    for _ in range(EQUILIBRIUM_ITERATIONS):
        r = residual(w)
        if np.abs(r).max() <= tol:
            return w[:el.n], w[el.n:]
        steps = np.diag(np.concatenate([np.full(el.n, POSITION_STEP), np.full(6, FORCE_STEP)]))
        Jw = np.stack([(residual(w + dw) - residual(w - dw)) / (2 * dw[k])
                       for k, dw in enumerate(steps)], axis=1)
        w = w - np.linalg.solve(Jw, r)
    raise ConvergenceError(f"the static equilibrium at X = {np.round(X, 6).tolist()} did not "
                           f"converge: accelerations {np.abs(r).max():.3g} after "
                           f"{EQUILIBRIUM_ITERATIONS} Newton steps (tolerance "
                           f"{EQUILIBRIUM_TOLERANCE:g})")


def _rounding_floor(crusher) -> float:
    """[m/s²] how well a stiff spring's acceleration can be computed: the rounding of a
    deflection s = l − u (eps·l) times k over the mass it moves, with a margin of 32."""
    el, p = crusher.elastic, crusher.params
    ratios = []
    if el.legs:
        ratios.append(float(np.max(el.leg_stiffness)) / p.drive_mass)
    if el.hinges:
        ratios.append(float(np.max(el.hinge_stiffness)) / HINGE_SOCKET_MASS)
    return 32 * np.finfo(float).eps * p.stroke_max * max(ratios)


def linearise(crusher: Crusher, X: np.ndarray, e: np.ndarray, tau: np.ndarray,
              held: str = "drives", load: Load | None = None):
    """(A, Z): the state matrix A (2m, 2m) of the machine linearised about the rest state
    (X, e) under forces τ, with ``held`` held (:data:`HOLDS`), and the basis Z (6 + n, m) that
    maps its position coordinates to (δX, δe)."""
    el = _elastic(crusher)
    if held not in HOLDS:
        raise ConfigurationError(f"held = {held!r} must be one of {', '.join(HOLDS)}")
    N = 6 + el.n
    y0, v0 = np.concatenate([as_vector(X, 6, "X"), as_vector(e, el.n, "e")]), np.zeros(N)
    tau = as_vector(tau, 6, "tau")
    Fy = _central(lambda y: _accelerations(el, y, v0, tau, load), y0, POSITION_STEP)
    Fv = _central(lambda v: _accelerations(el, y0, v, tau, load), v0, RATE_STEP)
    if held == "none":
        Z, P = np.eye(N), np.eye(N)
    else:
        if held == "drives":
            B = _central(lambda t: _accelerations(el, y0, v0, t, load), tau, FORCE_STEP)
            G = _central(lambda y: el.drive_lengths(y[:6], y[6:]), y0, POSITION_STEP)
        else:
            B = _central(lambda w: _accelerations(el, y0, v0, tau, load, w), np.zeros(6),
                         FORCE_STEP)
            G = np.eye(6, N)
        P = np.eye(N) - B @ np.linalg.solve(G @ B, G)
        _, sv, Vt = np.linalg.svd(G)
        Z = Vt[int(np.sum(sv > 1e-9 * sv[0])):].T
    m = Z.shape[1]
    A = np.zeros((2 * m, 2 * m))
    A[:m, m:] = np.eye(m)
    A[m:, :m] = Z.T @ P @ Fy @ Z
    A[m:, m:] = Z.T @ P @ Fv @ Z
    return A, Z


def modes_of(A: np.ndarray, Z: np.ndarray):
    """(frequencies [Hz], damping ratios, shapes (m, 6 + n)) of a state matrix A (2m, 2m).

    Complex pairs give one mode each; the real eigenvalues left (overdamped modes and the
    zero ones of a free machine) are paired in order of size, a pair with a growing one
    reported with damping ratio −1 (divergent: unstable)."""
    m = A.shape[0] // 2
    lam, vec = np.linalg.eig(A)
    scale = max(float(np.abs(lam).max()), 1.0)
    osc = np.flatnonzero(lam.imag > 1e-9 * scale)
    real = np.flatnonzero(np.abs(lam.imag) <= 1e-9 * scale)
    real = real[np.argsort(np.abs(lam[real].real))]
    freqs, zetas, shapes = [], [], []
    for k in osc:
        w = abs(lam[k])
        freqs.append(w / (2 * np.pi))
        zetas.append(-lam[k].real / w if w > 0 else 0.0)
        shapes.append(vec[:m, k])
    for a, b in zip(real[0::2], real[1::2]):
        w = float(np.sqrt(abs(lam[a].real * lam[b].real)))
        freqs.append(w / (2 * np.pi))
        if max(lam[a].real, lam[b].real) > 1e-9 * scale:
            zetas.append(-1.0)  # a divergent pair: the machine is unstable there
        else:
            zetas.append(-(lam[a].real + lam[b].real) / (2 * w) if w > 0 else 1.0)
        shapes.append(vec[:m, a])
    order = np.argsort(freqs)[:m]
    out = []
    for k in order:
        s = Z @ shapes[k]
        s = s / s[np.argmax(np.abs(s))]
        out.append(s.real)
    return (np.asarray(freqs)[order], np.asarray(zetas)[order],
            np.array(out).reshape(len(order), Z.shape[0]))


def natural_modes(crusher: Crusher, X: np.ndarray | None = None, held: str = "drives",
                  load: Load | None = None) -> Modes:
    """The modes of the elastic machine at rest at pose X (default home) with ``held`` held:
    its static equilibrium under gravity and ``load`` (:func:`equilibrium`), linearised
    (:func:`linearise`; the load's stiffness and damping included).
    Raises :class:`ConfigurationError` for a rigid machine or an unknown hold and a
    :class:`~crusher_pin.errors.WorkspaceError` for a pose outside the workspace."""
    el = _elastic(crusher)
    if held not in HOLDS:
        raise ConfigurationError(f"held = {held!r} must be one of {', '.join(HOLDS)}")
    X = crusher.params.home_pose if X is None else as_vector(X, 6, "X")
    e, tau = equilibrium(crusher, X, load)
    A, Z = linearise(crusher, X, e, tau, held, load)
    f, z, shapes = modes_of(A, Z)
    names = ("x", "y", "z", "alpha", "beta", "gamma", *el.names)
    return Modes(f, z, shapes, names, X.copy(), e, tau, held)


@dataclass(frozen=True)
class StateSpace:
    """The machine linearised about its static equilibrium at a pose, the drives free:
    ẋ = A·x + B·δτ with x = (δy, δẏ), y = (X, e) (X alone for the rigid machine); the legs'
    hinge-to-hinge lengths δl = C_leg·x and the drives' lengths δu = C_drive·x (the same on a
    rigid machine); ``forces`` the equilibrium's drive forces τ* [N]."""

    A: np.ndarray
    B: np.ndarray
    C_leg: np.ndarray
    C_drive: np.ndarray
    forces: np.ndarray


def state_space(crusher: Crusher, X: np.ndarray | None = None) -> StateSpace:
    """:class:`StateSpace` of ``crusher`` (rigid or elastic) at pose X (default home)."""
    X = crusher.params.home_pose if X is None else as_vector(X, 6, "X")
    crusher.check_workspace(X)
    el = crusher.elastic
    if el is None:
        tau = crusher.inverse_dynamics(X, np.zeros(6), np.zeros(6))
        zero = np.zeros(6)
        Fy = _central(lambda x: crusher.dynamics.forward(x, zero, tau), X, POSITION_STEP)
        Fv = _central(lambda v: crusher.dynamics.forward(X, v, tau), zero, RATE_STEP)
        Bt = _central(lambda t: crusher.dynamics.forward(X, zero, t), tau, FORCE_STEP)
        J = crusher.jacobian(X)
        C = np.hstack([J, np.zeros((6, 6))])
        N, C_leg, C_drive = 6, C, C
    else:
        e, tau = equilibrium(crusher, X)
        N = 6 + el.n
        y0, v0 = np.concatenate([X, e]), np.zeros(N)
        Fy = _central(lambda y: _accelerations(el, y, v0, tau, None), y0, POSITION_STEP)
        Fv = _central(lambda v: _accelerations(el, y0, v, tau, None), v0, RATE_STEP)
        Bt = _central(lambda t: _accelerations(el, y0, v0, t, None), tau, FORCE_STEP)
        pad = np.zeros((6, N))
        C_leg = np.hstack([_central(lambda y: el.leg_lengths(y[:6], y[6:]), y0, POSITION_STEP),
                           pad])
        C_drive = np.hstack([_central(lambda y: el.drive_lengths(y[:6], y[6:]), y0,
                                      POSITION_STEP), pad])
    A = np.zeros((2 * N, 2 * N))
    A[:N, N:] = np.eye(N)
    A[N:, :N], A[N:, N:] = Fy, Fv
    B = np.vstack([np.zeros((N, 6)), Bt])
    return StateSpace(A, B, C_leg, C_drive, tau)
