"""The crusher under feedback, written as the split ODE the integrators advance.

State y = (q, v_m): the tree configuration (nq,) and the mantle's twist (6,)
(:mod:`crusher_pin.sim.tree`). With τ = κ(t, X, Ẋ) the controller's actuator
forces and a = a_m(q, v, τ, w) the plant's mantle acceleration, which is
affine in τ with the response A = ∂a_m/∂τ,

    f_I(t, y) = (0, A_n·τ),    f_E(t, y) = (q̇, a_m(q, v, τ, w) − A_n·τ),

so f_E + f_I is the exact right-hand side. A_n is taken at the first stage of
each step and held over it: the controller's (possibly very stiff) feedback
acts through f_I, which the scheme treats implicitly, while what is left in
f_E — the plant's passive dynamics, the loads and (A − A_n)·τ — is not stiff.

The implicit stage equation y = r + c·f_I(t, y) is six-dimensional: positions
are given, and with Ẋ = Γ(q)·v_m it reads Ẋ − c·B·κ(t, X, Ẋ) = Γ·r_v with
B = Γ·A_n. It is solved by Newton's method with the controller's own
derivative ∂τ/∂Ẋ and a backtracking line search, so a strongly nonlinear law
(the robust term's s/(‖s‖ + ε)) is solved, not linearised.

Two implementations give the same numbers: this module's NumPy code (the
reference) and, for the laws it knows, the compiled kernel of
``crusher_pin/_ext/stage.c``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from ..control.laws.base import guarded
from ..control.laws.called import EXPLICIT_LIMIT, CalledLaw, can_call
from ..errors import ConvergenceError
from ..machine.dynamics import disturbance_wrench
from .integrators import StageFailure
from .tree import BAUMGARTE, TreeDynamics, quaternion_matrix, unit_quaternion

try:  # the compiled stage kernel (crusher_pin/_ext/stage.c)
    from .. import _compiled
except ImportError:  # pragma: no cover - no C compiler at install time
    _compiled = None

Reference = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]
Load = Callable[[float, np.ndarray, np.ndarray], np.ndarray]

NEWTON_TOLERANCE = 1e-10  # relative residual of the implicit feedback equation (units of Ẋ)
NEWTON_MAX_ITER = 30
BACKENDS = ("auto", "numpy")


def euler_rate_inverse(theta) -> np.ndarray:
    """E(Θ)⁻¹ (3, 3): Θ̇ = E⁻¹·ω, ω the angular velocity in base axes."""
    cb, sb, cg, sg = math.cos(theta[1]), math.sin(theta[1]), math.cos(theta[2]), math.sin(theta[2])
    return np.array([[cg / cb, sg / cb, 0.0], [-sg, cg, 0.0], [cg * sb / cb, sg * sb / cb, 1.0]])


def rotation_angles(R: np.ndarray) -> tuple[float, float, float]:
    """(α, β, γ) of R = Rz(γ)·Ry(β)·Rx(α), β in (−π/2, π/2) (as the compiled kernel)."""
    return (math.atan2(R[2, 1], R[2, 2]), math.atan2(-R[2, 0], math.hypot(R[2, 1], R[2, 2])),
            math.atan2(R[1, 0], R[0, 0]))


def _task_rates(R: np.ndarray, X: np.ndarray, vm: np.ndarray) -> np.ndarray:
    """Ẋ = (R·v, E⁻¹·R·ω) of the mantle twist vm at pose X (rotation R)."""
    return np.concatenate([R @ vm[:3], euler_rate_inverse(X[3:]) @ (R @ vm[3:])])


def solve_feedback(linearize: Callable, t: float, X: np.ndarray, ref, B: np.ndarray, c: float,
                   b: np.ndarray, Xd: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Ẋ with Ẋ − c·B·τ(Ẋ) = b, by damped Newton from the guess ``Xd``; (Ẋ, τ, iterations).

    ``linearize(t, X, Ẋ, ref) -> (τ, ∂τ/∂X, ∂τ/∂Ẋ)`` is the controller's. Raises
    :class:`StageFailure` when the residual does not fall below the tolerance.
    """
    eye = np.eye(6)
    tau, _, dtau = linearize(t, X, Xd, ref)
    r = Xd - c * (B @ tau) - b
    nr = float(np.abs(r).max())
    for it in range(NEWTON_MAX_ITER):
        if nr <= NEWTON_TOLERANCE * (1.0 + float(np.abs(Xd).max())):
            return Xd, tau, it
        step = np.linalg.solve(eye - c * (B @ dtau), r)
        lam = 1.0
        while True:
            Xn = Xd - lam * step
            tn, _, dn = linearize(t, X, Xn, ref)
            rn = Xn - c * (B @ tn) - b
            nn = float(np.abs(rn).max())
            if nn < nr or lam < 1e-6:
                break
            lam *= 0.5
        Xd, tau, dtau, r, nr = Xn, tn, dn, rn, nn
    raise StageFailure(f"the implicit feedback equation did not converge at t = {t:.6g} s "
                       f"(residual {nr:.3g} after {NEWTON_MAX_ITER} iterations)")


class ClosedLoop:
    """Plant, controller, reference and loads as a split ODE (see the module docstring).

    ``controller(t, X, Ẋ, ref) -> τ`` with ``controller.linearize``; ``reference(t)
    -> (X_d, Ẋ_d, Ẍ_d)``; ``load(t, X, Ẋ)`` an optional generalized force on X
    [N, N·m] applied to the plant (the controller does not see it). With
    ``project`` every accepted step is moved back onto the loop closures;
    :attr:`step_drift` holds the largest loop drift of the steps accepted since
    it was last reset [m]. ``backend="numpy"`` forces the reference implementation;
    ``fuse=False`` keeps the compiled stages but steps in Python (:meth:`fused`).
    """

    def __init__(self, crusher, controller, reference: Reference, load: Load | None = None,
                 baumgarte: tuple[float, float] | None = BAUMGARTE, project: bool = True,
                 backend: str = "auto", fuse: bool = True) -> None:
        self.plant = TreeDynamics(crusher, baumgarte,
                                  backend="numpy" if backend == "numpy" else None)
        self.controller, self.reference, self.load = controller, reference, load
        self.project, self.fuse = project, fuse
        self.nq = self.plant.nq
        self.held: np.ndarray | None = None  # zero-order-hold forces, when sampled
        self.A = np.zeros((6, 6))
        self.step_drift = 0.0
        self.newton_iterations = 0
        self.implicit_solves = 0
        law = controller.law_vector() if getattr(controller, "compiled", False) else None
        self._kernel = None
        self._called = None  # a law from outside, called back by the compiled engine
        #: how an engine made on this loop calls the law back ("implicit": with its
        #: task_linearization; "explicit": without), None while none does
        self.law_called: str | None = None
        self._compiled_reference = False
        compiled = backend != "numpy" and self.plant.standard_layout and self.plant.backend == "c"
        traj = getattr(reference, "compiled_parameters", None)
        if compiled and law is not None:
            self._compiled_reference = traj is not None
            self._kernel = _compiled.Kernel(crusher.closure_geometry,
                                            controller.model.compiled_parameters, law, traj)
        elif compiled and traj is not None and can_call(controller):
            self._compiled_reference = True
            self._called = CalledLaw(controller)
        self.backend = "c" if self._kernel is not None else "numpy"
        self._Xd = np.zeros(6)  # last solved Ẋ: Newton's first guess (see _first_guess)
        self._Xd_ref = np.zeros(6)  # the reference's Ẋ at the time _Xd was solved
        self._stage: tuple | None = None  # (y, t, (τ, v, q̇, X, Ẋ, R)) of the last stage solved
        self._refs: dict[float, tuple] = {}  # the reference at the last few stage times

    # -- reading the state ---------------------------------------------------------------
    def _pose(self, q: np.ndarray):
        """(R, Θ, E⁻¹·R) of the mantle in configuration q."""
        R = quaternion_matrix(*unit_quaternion(q, self.plant.mq + 3))
        theta = rotation_angles(R)
        return R, theta, euler_rate_inverse(theta) @ R

    def task_state(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(X, Ẋ) of a state [m, rad, m/s, rad/s]."""
        q, vm = y[:self.nq], y[self.nq:]
        if self._kernel is not None:
            X, R, Xd = np.empty(6), np.empty(9), np.empty(6)
            _compiled.readout(y, X, R, Xd)
            return X, Xd
        R, theta, EiR = self._pose(q)
        mq = self.plant.mq
        return (np.array([q[mq], q[mq + 1], q[mq + 2], *theta]),
                np.concatenate([R @ vm[:3], EiR @ vm[3:]]))

    def hold(self, tau) -> None:
        """Apply given forces from now on instead of the controller's: fixed forces τ [N] (a
        zero-order hold) or a function of time t -> τ [N] (a digital controller's actuators,
        smooth between its samples); None: continuous control."""
        self.held = None if tau is None else tau if callable(tau) else np.array(tau, dtype=float)
        self._stage = None

    def held_force(self, t: float) -> np.ndarray:
        """The held forces at time t [N] (a fresh array)."""
        return self.held(t) if callable(self.held) else self.held.copy()

    def _reference(self, t: float):
        """(reference(t), the same as one (18,) vector): remembered for the few last times, as
        the stages of consecutive steps share some (the last stage's is the next first's)."""
        hit = self._refs.get(t)
        if hit is None:
            ref = self.reference(t)
            hit = (ref, np.concatenate(ref))
            if len(self._refs) > 8:
                self._refs.clear()
            self._refs[t] = hit
        return hit

    def _ref(self, t: float):
        """The reference at t as the compiled kernel takes it — the time itself when the kernel
        knows the trajectory, else (18,) — or None when the forces are held."""
        if self.held is not None:
            return None
        return float(t) if self._compiled_reference else self._reference(t)[1]

    def evaluate(self, t: float, y: np.ndarray):
        """(τ, v, q̇, X, Ẋ, R) at state y: the forces, tree velocity and dq/dt.

        None of these depends on the legs' positions, so the last stage solved
        also answers for its projection (:meth:`accept` keeps it).
        """
        if self._stage is not None and self._stage[0] is y and self._stage[1] == t:
            return self._stage[2]
        if self._kernel is not None:
            tau = np.empty(6) if self.held is None else self.held_force(t)
            v, qd = np.empty(self.plant.nv), np.empty(self.nq)
            X, Xd, R = np.empty(6), np.empty(6), np.empty(9)
            if not self._kernel.evaluate(self._ref(t), y, tau, v, qd, X, Xd, R):
                raise StageFailure(f"the controller's Jacobian is singular at t = {t:.6g} s")
            return tau, v, qd, X, Xd, R.reshape(3, 3)
        q, vm = y[:self.nq], y[self.nq:]
        R, theta, EiR = self._pose(q)
        mq = self.plant.mq
        X = np.array([q[mq], q[mq + 1], q[mq + 2], *theta])
        Xd = np.concatenate([R @ vm[:3], EiR @ vm[3:]])
        tau = (self.held_force(t) if self.held is not None
               else guarded(self.controller, self.controller, t, X, Xd, self._reference(t)[0]))
        v = self.plant.tree_velocity(q, vm, R)
        return tau, v, self.plant.qdot(q, v, R), X, Xd, R

    def _linearize(self, t: float, X: np.ndarray, Xd: np.ndarray, ref):
        """The controller's (τ, ∂τ/∂X, ∂τ/∂Ẋ), each checked finite (:func:`guarded`)."""
        return guarded(self.controller, self.controller.linearize, t, X, Xd, ref)

    def forces(self, t: float, y: np.ndarray) -> np.ndarray:
        """The actuator forces τ [N] acting at state y: the controller's, or the held ones."""
        return self.evaluate(t, y)[0]

    def control(self, t: float, y: np.ndarray) -> np.ndarray:
        """The controller's forces τ [N] at state y (what a sample reads), held or not."""
        X, Xd = self.task_state(y)
        return guarded(self.controller, self.controller, t, X, Xd, self._reference(t)[0])

    # -- the split right-hand side --------------------------------------------------------
    def acceleration(self, t, y, tau, v, X, Xd, R) -> np.ndarray:
        """The plant's mantle acceleration a_m at y under τ and the load."""
        wrench = None
        if self.load is not None:
            d = self.load(t, X, Xd)
            if self._kernel is not None:
                wrench = np.empty(6)
                _compiled.wrench(R, X[3:], d, wrench)
            else:
                wrench = disturbance_wrench(R, X[3:], d)
        return self.plant.acceleration(y[:self.nq], v, tau, wrench)

    def start(self, t: float, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(f_E, f_I) at a step's first stage; freezes A_n there."""
        tau, v, qd, X, Xd, R = self.evaluate(t, y)
        am = self.acceleration(t, y, tau, v, X, Xd, R)
        self.A = self.plant.response()
        fE, fI = np.empty(y.size), np.zeros(y.size)
        fI[self.nq:] = self.A @ tau
        fE[:self.nq] = qd
        fE[self.nq:] = am - fI[self.nq:]
        self._guess(t, Xd)
        return fE, fI

    def _guess(self, t: float, Xd: np.ndarray) -> None:
        """Keep Ẋ [m/s, rad/s] solved at time t [s] for Newton's next first guess."""
        self._Xd = Xd
        if self.held is None:
            self._Xd_ref = self._reference(t)[0][1]

    def _first_guess(self, t: float) -> np.ndarray:
        """Newton's first guess at stage time t: the last Ẋ solved, moved as the reference's
        rates moved since (the loop tracks, so its rates follow the reference's)."""
        return self._Xd + (self._reference(t)[0][1] - self._Xd_ref)

    def implicit(self, t: float, r: np.ndarray, c: float) -> tuple[np.ndarray, np.ndarray]:
        """(y, f_I) with y = r + c·f_I(t, y): Newton on the six mantle rates."""
        if self._kernel is not None:
            y, tau = np.empty(r.size), np.empty(6) if self.held is None else self.held_force(t)
            v, qd = np.empty(self.plant.nv), np.empty(self.nq)
            X, R = np.empty(6), np.empty(9)
            Xd = self._first_guess(t) if self.held is None else self._Xd.copy()
            it = self._kernel.implicit(self._ref(t), r, c, self.A, Xd, y, tau, v, qd, X, R)
            if it < 0:
                raise StageFailure(f"the implicit feedback equation did not converge at "
                                   f"t = {t:.6g} s")
            R = R.reshape(3, 3)
            if self.held is None:
                self._guess(t, Xd)
        else:
            q = r[:self.nq]
            R, theta, EiR = self._pose(q)
            mq = self.plant.mq
            X = np.array([q[mq], q[mq + 1], q[mq + 2], *theta])
            it = 0
            if self.held is not None:
                tau = self.held_force(t)
            else:
                B = np.vstack([R @ self.A[:3], EiR @ self.A[3:]])
                b = np.concatenate([R @ r[self.nq:self.nq + 3], EiR @ r[self.nq + 3:]])
                Xd, tau, it = solve_feedback(self._linearize, t, X,
                                             self._reference(t)[0], B, c, b,
                                             self._first_guess(t))
                self._guess(t, Xd)
            y = r.copy()
            y[self.nq:] += c * (self.A @ tau)
            vm = y[self.nq:]
            v = self.plant.tree_velocity(q, vm, R)
            qd = self.plant.qdot(q, v, R)
            Xd = np.concatenate([R @ vm[:3], EiR @ vm[3:]])
        if self.held is None:
            self.newton_iterations += it
            self.implicit_solves += 1
        fI = np.zeros(r.size)
        fI[self.nq:] = self.A @ tau
        if self._kernel is not None:
            Xd = self._Xd.copy() if self.held is None else _task_rates(R, X, y[self.nq:])
        self._stage = (y, t, (tau, v, qd, X, Xd, R))
        return y, fI

    def explicit(self, t: float, y: np.ndarray) -> np.ndarray:
        """f_E at the stage the last :meth:`implicit` call returned (or any state)."""
        tau, v, qd, X, Xd, R = self.evaluate(t, y)
        am = self.acceleration(t, y, tau, v, X, Xd, R)
        f = np.empty(y.size)
        f[:self.nq] = qd
        f[self.nq:] = am - self.A @ tau
        return f

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        """The whole right-hand side f_E + f_I (for explicit schemes)."""
        tau, v, qd, X, Xd, R = self.evaluate(t, y)
        f = np.empty(y.size)
        f[:self.nq] = qd
        f[self.nq:] = self.acceleration(t, y, tau, v, X, Xd, R)
        return f

    def error_norm(self, err: np.ndarray) -> float:
        """Largest local error of the mantle's pose components [m, and quaternion units ≈
        half a radian]; with projection on, the legs' own errors are discarded by it (each step
        re-closes them on the mantle), so they are not counted; without it, every joint."""
        return float(np.abs(err[self.plant.mq if self.project else 0:self.nq]).max())

    def accept(self, t: float, y: np.ndarray) -> np.ndarray:
        """Record the step's loop drift and, with projection on, re-close the loops."""
        q, drift = self.plant.close_loops(y[:self.nq])
        self.step_drift = max(self.step_drift, drift)
        if self.project:
            out = y.copy()
            out[:self.nq] = q
            if self._stage is not None and self._stage[0] is y:  # nothing it holds moved
                self._stage = (out, t, self._stage[2])
            return out
        return y

    def stiffness(self, crusher, t: float = 0.0, rate_derivative=None) -> float:
        """The largest rate |λ| [1/s] of the feedback's closed-loop modes while tracking: the
        spectral radius of B·∂τ/∂Ẋ at the reference state of time t (where ‖s‖ = 0 and a
        boundary-layer law is at its stiffest); ``rate_derivative(t, X, Ẋ, ref) -> ∂τ/∂Ẋ``
        (default: the controller's linearize)."""
        X_d, Xd_d, _ = self.reference(t)
        y = self.state(crusher, X_d, Xd_d)
        self.start(t, y)
        X, Xd = self.task_state(y)
        R, theta, EiR = self._pose(y[:self.nq])
        B = np.vstack([R @ self.A[:3], EiR @ self.A[3:]])
        dtau = (self._linearize(t, X, Xd, self.reference(t))[2] if rate_derivative is None
                else rate_derivative(t, X, Xd, self.reference(t)))
        self._stage = None
        return float(np.abs(np.linalg.eigvals(B @ dtau)).max())

    # -- whole steps, compiled --------------------------------------------------------------
    def fused(self, scheme, t: float, y: np.ndarray) -> FusedSteps | None:
        """The compiled engine taking whole steps of ``scheme`` (an adaptive IMEX scheme) from
        (t, y), or None where it does not apply (see :meth:`compiled_engine`; and held
        forces)."""
        if self.held is not None or not getattr(scheme, "adaptive", False) or not self.fuse:
            return None
        if self._called is not None and not self._called.implicit:  # is the law stiff?
            lam = self.stiffness(self.plant.c, t, self._called.rate_derivative)
            if lam * scheme.max_step > EXPLICIT_LIMIT:
                self._called.implicit = True  # with the base class's finite differences
        state = tuple(np.zeros(n) for n in (y.size, y.size, y.size, 36, 6, 6))
        engine = self.compiled_engine(scheme.tab, scheme.error_weights, state)
        return None if engine is None else FusedSteps(self, scheme, t, y, engine, state)

    def compiled_engine(self, tableau, error_weights, state):
        """A ``crusher_pin._compiled.Engine`` on this loop sharing the buffers ``state`` = (y,
        f_E, f_I, A, Ẋ guess, τ), or None where it does not apply: no compiled kernel or
        trajectory, or a load it does not know (the paper's disturbance and the material
        bed are known)."""
        if (self._kernel is None and self._called is None) or not self._compiled_reference \
                or not self.fuse:
            return None
        dist, bed, ramp, profile = None, None, 0.0, None
        if self.load is not None:
            known = getattr(self.load, "compiled_parameters", None)
            if known is None:
                return None
            dist, bed, ramp, profile = known
        pl, tab, ctrl = self.plant, tableau, self.controller
        q, v, tau = np.zeros(pl.nq), np.zeros(pl.nv), np.zeros(pl.nv)
        args = (pl.model, pl.data, q, v, tau, pl.cms, pl.cds, pl.prox)
        eb = np.zeros(len(tab.c))
        eb[:-1] = error_weights[:-1]
        law = ctrl.law_vector() if self._called is None else self._called.engine_argument()
        if self._called is not None and self.held is None:
            self.law_called = "implicit" if self._called.implicit else "explicit"
        engine = _compiled.Engine(
            pl.c.closure_geometry, ctrl.model.compiled_parameters, law,
            self.reference.compiled_parameters,
            (np.ascontiguousarray(tab.AE), np.ascontiguousarray(tab.AI),
             np.ascontiguousarray(tab.c, dtype=float), eb), tab.order,
            pin.constraintDynamics, args, pl.data.constraint_chol.solve, pl.unit_forces,
            pl.mantle_rows.start, np.asarray(pl.actuator_indices, dtype=float), dist, bed,
            float(ramp),
            bool(self.project), state)
        if profile is not None:  # the bed that moves: its factor over time
            engine.bed_profile(*(np.ascontiguousarray(v, dtype=float) for v in profile))
        return engine

    # -- states --------------------------------------------------------------------------
    def state(self, crusher, X: np.ndarray, Xd: np.ndarray) -> np.ndarray:
        """The state y of pose X and rate Ẋ, every loop closed."""
        q, v = crusher.configuration(X), crusher.velocity(X, Xd)
        return np.concatenate([q, v[self.plant.mv:]])


class FusedSteps:
    """Whole steps of an adaptive IMEX scheme on a :class:`ClosedLoop`, in compiled code
    (``crusher_pin/_ext/engine.c``), read at output instants (:meth:`state_at`): the same
    stages, error estimate, step-size rule, projection, first stage of the next step and
    interpolation as :class:`~crusher_pin.sim.integrators.DenseOutput` with the loop's compiled
    kernel, which stays the reference (tested to agree). ``state`` are the engine's buffers
    (see :meth:`ClosedLoop.compiled_engine`), y first.
    """

    def __init__(self, loop: ClosedLoop, scheme, t: float, y: np.ndarray, engine,
                 state: tuple) -> None:
        self.loop, self.scheme, self._engine = loop, scheme, engine
        self._state = state  # the engine writes into these
        state[0][:] = y
        self.kinematics = np.zeros(49)
        self.failure = None  # a ConvergenceError of the last call (see _follow)
        pl = loop.plant
        self._base = (pl.evaluations, loop.newton_iterations, loop.implicit_solves)
        if not self._engine.start(float(t)):
            raise StageFailure(f"the controller's Jacobian is singular at t = {t:.6g} s")
        pl.evaluations += 1

    def states_at(self, times: np.ndarray):
        """:meth:`state_at` at each of the increasing output ``times`` [s] in one compiled
        call, the same numbers: (Y (n, ny), TAU (n, 6), KIN (n, 49), DRIFT (n,), done). Row k
        holds what state_at(times[k]) would return and :attr:`kinematics` then, and DRIFT[k]
        the largest loop drift of the steps ended on the way to it [m]; ``done`` rows are
        filled (fewer than n only when the step size fell below 1e-12 s on the way to the
        last of them: :attr:`failure` then holds the ConvergenceError that state_at would
        raise there, None otherwise)."""
        sch = self.scheme
        times = np.ascontiguousarray(times, dtype=float)
        n, ny = len(times), self._state[0].size
        Y, TAU, KIN, DRIFT = np.empty((n, ny)), np.empty((n, 6)), np.empty((n, 49)), np.empty(n)
        sch.h, done, ok, err = self._engine.advance_many(
            times, sch.h, sch.tolerance, sch.max_step, sch.SAFETY, sch.GROW, sch.SHRINK, Y, TAU,
            KIN, DRIFT)
        self._follow(ok, err)  # the drift of each row is in DRIFT
        if done:
            self.kinematics = KIN[done - 1].copy()
        return Y[:done], TAU[:done], KIN[:done], DRIFT[:done], done

    def state_at(self, t_out: float) -> tuple[np.ndarray, np.ndarray]:
        """(state, forces) at t_out [s] (not before the last instant read): steps on as far as
        needed in one compiled call and interpolates as DenseOutput does, the state's legs
        re-closed when the loop projects; new arrays. :attr:`kinematics` then holds X, Ẋ, the
        tree velocity v, the loop residual [m], the external load and the bed's part of it
        [N, N·m] of that state (49,). Keeps the scheme's step size and statistics and the
        loop's counters and step drift."""
        sch = self.scheme
        y, tau = np.empty(self._state[0].size), np.empty(6)
        sch.h, ok, err = self._engine.advance_to(float(t_out), sch.h, sch.tolerance,
                                                 sch.max_step, sch.SAFETY, sch.GROW, sch.SHRINK,
                                                 y, tau, self.kinematics)
        drift = self._follow(ok, err)
        self.loop.step_drift = max(self.loop.step_drift, drift)
        if self.failure is not None:
            raise self.failure
        return y, tau

    def _follow(self, ok: bool, err: float) -> float:
        """After an engine call: the scheme's statistics and the loop's counters follow the
        engine's, :attr:`failure` is the ConvergenceError of a step size that fell below
        1e-12 s (None if ``ok``); returns the largest loop drift since the last call [m]."""
        (t, steps, rejected, h_min, h_max, drift, evals, newton,
         solves) = self._engine.statistics()
        sch, loop, base = self.scheme, self.loop, self._base
        sch.stats.steps, sch.stats.rejected = steps, rejected
        sch.stats.h_min, sch.stats.h_max = h_min, h_max
        loop.plant.evaluations = base[0] + evals
        loop.newton_iterations, loop.implicit_solves = base[1] + newton, base[2] + solves
        self.failure = None if ok else ConvergenceError(
            f"{sch.name}: step size fell below 1e-12 s at t = {t:.6g} s (error estimate "
            f"{err:.3g})")
        return drift
