"""The paper's Lagrange model of the crusher, written by hand and independently of Pinocchio.

Generalized coordinates X = (p, Θ) = (x, y, z, α, β, γ), R = Rz(γ)·Ry(β)·Rx(α).
The model holds 13 point masses (the mantle CoM, and per leg the cylinder m1
at s1 from the base hinge and the rod m2 at s2 from the mantle hinge) and the
mantle's rotational inertia. For a point r(X) with Jacobian J_r = ∂r/∂X and
for the body rate ω_b = W(Θ)·Θ̇ the Lagrange equations give

    M(X)   = Σ m·J_rᵀJ_r + Wᵀ·I_c·W
    c(X,Ẋ) = Σ m·J_rᵀ·(J̇_r·Ẋ) + Wᵀ·(I_c·Ẇ·Θ̇ + ω_b × I_c·ω_b)      (= C(X,Ẋ)·Ẋ)
    G(X)   = g·Σ m·∂z_r/∂X

so that M·Ẍ + C·Ẋ + G = Jᵀ·τ (+ d), with l̇ = J·Ẋ. The Christoffel matrix
C(X,Ẋ)_ij = Σ_k Γ_ijk·Ẋ_k is obtained exactly by polarization of the
quadratic form c: Γ is symmetric in its last two indices, so
C(X,Ẋ)·w = ¼·[c(X, Ẋ+w) − c(X, Ẋ−w)] (an algebraic identity, not a finite
difference). The derivation is written out in ``docs/lagrange.md``.

Every function takes a single state (6,) or a batch (..., 6). No Pinocchio.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigurationError, InvalidInputError
from . import kinematics
from .parameters import CrusherParameters

try:  # the compiled twin of this module (crusher_pin/_ext/lagrange.c), built by pip
    from .. import _compiled
except ImportError:  # pragma: no cover - no C compiler at install time
    _compiled = None

BACKENDS = ("auto", "c", "numpy")

# [v]× = (v @ _SKEW).reshape(..., 3, 3): one matrix product builds every cross matrix
_SKEW = np.zeros((3, 3, 3))
for _k, (_i, _j) in enumerate(((1, 2), (2, 0), (0, 1))):
    _SKEW[_k, _i, _j], _SKEW[_k, _j, _i] = -1.0, 1.0
_SKEW = _SKEW.reshape(3, 9)


def _skew(v: np.ndarray) -> np.ndarray:
    """(..., 3, 3) cross-product matrices [v]× of (..., 3) vectors: [v]×·w = v × w."""
    return (v @ _SKEW).reshape(v.shape + (3,))


def _rows(entries: list, batch: tuple) -> np.ndarray:
    """Stack scalars (or arrays of shape ``batch``) as the last axis (cheap for scalars)."""
    out = np.array(entries)
    return out if not batch else np.moveaxis(out, 0, -1)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot product of (..., 3) arrays, keeping a trailing axis of 1."""
    return (a[..., None, :] @ b[..., :, None])[..., 0]


def _mv(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A·x for stacks of matrices (..., 3, 3) and vectors (..., 3)."""
    return (A @ x[..., None])[..., 0]


class _Pose:
    """What the model needs that depends on the pose X only (batch shape B).

    ``P`` (B, 7, 3) holds R·a_i for the six hinges and R·c for the mantle CoM
    (the seventh point), ``S`` their cross matrices; ``u``, ``l`` the legs.
    """

    __slots__ = ("trig", "E", "Iw", "P", "S", "u", "l", "L", "J", "G")


class LagrangeModel:
    """The crusher's Lagrange dynamics M(X)·Ẍ + C(X, Ẋ)·Ẋ + G(X) = J(X)ᵀ·τ + d.

    ``params`` can be any :class:`CrusherParameters` (a controller may hold a
    deliberately wrong copy). Units: rows of M in kg (translation) and kg·m²
    (rotation), forces N and N·m, τ the six actuator forces [N].

    Implementation: every body's velocity is written through the twist of the
    mantle frame, (ṗ, ω) = T(Θ)·Ẋ with T = diag(I, E(Θ)); each leg's two point
    masses move with the hinge point P_i = p + R·a_i and its direction u_i, so
    a leg's kinetic energy is ½·Ṗ_iᵀ·A_i·Ṗ_i with
    A_i = m2·I + κ_i·(I − u_i·u_iᵀ), κ_i = (m1·s1² + m2·s2²)/l_i² − 2·m2·s2/l_i.
    The mantle's CoM is a seventh point with A = M·I. Forces are gathered as a
    wrench at O1 and mapped by Tᵀ (docs/lagrange.md).
    """

    def __init__(self, params: CrusherParameters, backend: str = "auto") -> None:
        if backend not in BACKENDS:
            raise ConfigurationError(f"backend {backend!r} must be one of {', '.join(BACKENDS)}")
        if backend == "c" and _compiled is None:
            raise ConfigurationError("the compiled Lagrange model is not built (reinstall with a "
                                     "C compiler, or use backend='numpy')")
        #: "c" evaluates :meth:`terms` with the compiled twin of the NumPy code below
        #: (same algorithm, checked against it in the tests); "numpy" uses this module only.
        self.backend = "numpy" if backend == "numpy" or _compiled is None else "c"
        self.params = params
        self._geometry = None  # for check(): built on first use
        self.b = params.base_points  # (6, 3) base frame
        self.mass = params.mantle_mass
        self.inertia = np.diag(params.mantle_inertia)
        com = np.array([0.0, 0.0, params.mantle_com_height])
        self.points = np.vstack([params.mantle_points, com])  # (7, 3) mantle frame
        self.m1, self.s1 = params.cylinder_mass, params.cylinder_com
        self.m2, self.s2 = params.rod_mass, params.rod_com
        self.k1 = self.m1 * self.s1**2 + self.m2 * self.s2**2
        self.g = params.gravity
        self._eye = np.eye(3)
        self._mantle_A = self.mass * np.eye(3)
        # gravity of the mantle CoM, and the constant part of each leg's (force g·e_z per point)
        self._gm = np.array([0.0, 0.0, self.g * self.mass])
        self._gl = np.array([0.0, 0.0, self.g * self.m2])
        self.gravity_moment = self.g * (self.m1 * self.s1 - self.m2 * self.s2)
        #: the parameter vector of the compiled twin (crusher_pin/_ext/lagrange.h)
        self.compiled_parameters = np.concatenate([
            self.b.ravel(), self.points.ravel(),
            [self.mass, *params.mantle_inertia, self.m1, self.s1, self.m2, self.s2, self.g]])

    # -- pose-dependent terms --------------------------------------------------------
    def _pose(self, X: np.ndarray) -> _Pose:
        X = np.asarray(X, dtype=float)
        if X.shape[-1:] != (6,):
            raise InvalidInputError(f"X must have shape (..., 6), got {X.shape}")
        st = _Pose()
        B = X.shape[:-1]
        c, s = np.cos(X[..., 3:]), np.sin(X[..., 3:])
        ca, cb, cg = c[..., 0], c[..., 1], c[..., 2]
        sa, sb, sg = s[..., 0], s[..., 1], s[..., 2]
        st.trig = (cb, sb, cg, sg)
        cgsb, sgsb, cgcb, sgcb = cg * sb, sg * sb, cg * cb, sg * cb
        R = _rows([cgcb, cgsb * sa - sg * ca, cgsb * ca + sg * sa,
                   sgcb, sgsb * sa + cg * ca, sgsb * ca - cg * sa,
                   -sb, cb * sa, cb * ca], B).reshape(B + (3, 3))
        o = 0.0 * cb
        st.E = _rows([cgcb, -sg, o, sgcb, cg, o, -sb, o, o + 1.0],
                     B).reshape(B + (3, 3))  # ω = E·Θ̇ (base axes)
        Rt = np.swapaxes(R, -1, -2)
        st.Iw = R @ self.inertia @ Rt  # mantle inertia about its CoM, base axes
        st.P = self.points @ Rt  # (B, 7, 3)
        st.S = _skew(st.P)  # (B, 7, 3, 3)
        d = X[..., None, :3] + st.P[..., :6, :] - self.b
        l2 = _dot(d, d)
        st.l = np.sqrt(l2)  # (B, 6, 1)
        st.u = d / st.l
        # twist-space inertia Λ at O1 (base axes), v = (ṗ, ω): Σ over the 7 points of
        # [[A, −A·S], [S·A... ]] with Ṗ = ṗ − S·ω, plus the mantle's rotational inertia
        kappa = (self.k1 / l2 - 2.0 * self.m2 * self.s2 / st.l)[..., None]
        A = np.empty(B + (7, 3, 3))
        A[..., :6, :, :] = (self.m2 + kappa) * self._eye - kappa * (st.u[..., :, None]
                                                                    * st.u[..., None, :])
        A[..., 6, :, :] = self._mantle_A
        AS = A @ st.S
        L = np.empty(B + (6, 6))
        L[..., :3, :3] = A.sum(-3)
        L[..., :3, 3:] = -AS.sum(-3)
        L[..., 3:, :3] = np.swapaxes(L[..., :3, 3:], -1, -2)
        L[..., 3:, 3:] = st.Iw - (st.S @ AS).sum(-3)
        st.L = L
        # gravity: the generalized force of g·e_z on every point mass (G = ∂V/∂X)
        F = np.empty(B + (7, 3))
        F[..., :6, :] = self._gl + self.gravity_moment * (self._eye[2] - st.u[..., 2:3] * st.u) / st.l
        F[..., 6, :] = self._gm
        st.G = self._wrench_to_X(st, F.sum(-2), _mv(st.S, F).sum(-2))
        st.J = np.empty(B + (6, 6))  # leg Jacobian rows [u_iᵀ, (R·a_i × u_i)ᵀ·E]
        st.J[..., :3] = st.u
        st.J[..., 3:] = _mv(st.S[..., :6, :, :], st.u) @ st.E
        return st

    def _mass(self, st: _Pose) -> np.ndarray:
        L, E = st.L, st.E
        M = np.empty(L.shape)
        M[..., :3, :3] = L[..., :3, :3]
        M[..., :3, 3:] = L[..., :3, 3:] @ E
        M[..., 3:, :3] = np.swapaxes(M[..., :3, 3:], -1, -2)
        M[..., 3:, 3:] = np.swapaxes(E, -1, -2) @ L[..., 3:, 3:] @ E
        return M

    @staticmethod
    def _wrench_to_X(st: _Pose, f: np.ndarray, n: np.ndarray) -> np.ndarray:
        """Generalized force (f, Eᵀ·n) of a wrench at O1: force f, moment n, base axes.

        f and n are (B, 3) or, for several velocities, (B, k, 3).
        """
        out = np.empty(f.shape[:-1] + (6,))
        out[..., :3] = f
        if n.ndim == st.E.ndim:  # (B, k, 3) rows times (B, 3, 3)
            out[..., 3:] = n @ st.E
        else:
            out[..., 3:] = (n[..., None, :] @ st.E)[..., 0, :]
        return out

    def _quadratic(self, st: _Pose, U: np.ndarray) -> np.ndarray:
        """c(X, u) = C(X, u)·u for velocities U of shape (B, k, 6) sharing the pose."""
        pd, thd = U[..., :3], U[..., 3:]
        omega = thd @ np.swapaxes(st.E, -1, -2)  # (B, k, 3): ω = E·Θ̇
        cb, sb, cg, sg = (t[..., None] for t in st.trig)
        ad, bd, gd = thd[..., 0], thd[..., 1], thd[..., 2]
        gdcb, bdsb = gd * cb, bd * sb
        wd = np.empty(omega.shape)  # Ė·Θ̇: the part of ω̇ not due to Θ̈
        wd[..., 0] = -(sg * gdcb + cg * bdsb) * ad - cg * gd * bd
        wd[..., 1] = (cg * gdcb - sg * bdsb) * ad - sg * gd * bd
        wd[..., 2] = -cb * bd * ad
        # the 7 points at Ẍ = 0: P̈ = ω̇ × P + ω·(ω·P) − P·|ω|²
        S, P = st.S[..., None, :, :, :], st.P[..., None, :, :]
        om = omega[..., None, :]
        Pdd = om * (P @ omega[..., :, None]) - P * _dot(omega, omega)[..., None, :] \
            - _mv(S, wd[..., None, :])
        # legs: direction u_i; ü_i from l̈_i and u̇_i (docs/lagrange.md)
        u, l = st.u[..., None, :, :], st.l[..., None, :, :]
        Pd = pd[..., None, :] - _mv(S[..., :6, :, :], om)
        P6 = Pdd[..., :6, :]
        ld = _dot(u, Pd)
        ud = (Pd - ld * u) / l
        udd = (P6 - (_dot(ud, Pd) + _dot(u, P6)) * u - 2.0 * ld * ud) / l
        # force of leg i at P_i: m2·(P̈ − s2·ü) + N·(m1·s1²·ü − m2·s2·(P̈ − s2·ü)); mantle: M·a_c
        z = self.k1 * udd - (self.m2 * self.s2) * P6
        F = np.empty(Pdd.shape)
        F[..., :6, :] = self.m2 * (P6 - self.s2 * udd) + (z - _dot(u, z) * u) / l
        F[..., 6, :] = self.mass * Pdd[..., 6, :]
        # moments about O1, plus the Euler terms I·ω̇ + ω × I·ω of the mantle's rotation
        k = omega.shape[-2]
        IW = np.concatenate([wd, omega], axis=-2) @ st.Iw  # rows I·ω̇, I·ω (I symmetric)
        n = _mv(S, F).sum(-2) + IW[..., :k, :] + _mv(_skew(omega), IW[..., k:, :])
        return self._wrench_to_X(st, F.sum(-2), n)

    # -- input checks ------------------------------------------------------------------
    def check(self, X: np.ndarray, *others: tuple[str, np.ndarray]) -> np.ndarray:
        """X as a float array (..., 6) after the same checks :class:`~crusher_pin.Crusher`
        makes: finite, shape (..., 6), every pose inside the workspace of this model's
        parameters (stroke, hinge cone, singularity). ``others`` are (name, array) pairs
        that must be finite and broadcast to X's shape (rates, forces)."""
        X = kinematics.float_array(X, "X")
        if X.ndim == 0 or X.shape[-1] != 6:
            raise InvalidInputError(f"X must have shape (..., 6), got {X.shape}")
        if not np.all(np.isfinite(X)):
            raise InvalidInputError(f"X must be finite, got {X.tolist()}")
        for name, arr in (("X", X),) + tuple(others):
            arr = kinematics.float_array(arr, name)
            if arr.size and np.all(np.isfinite(arr)) and np.abs(arr).max() > kinematics.MAX_MAGNITUDE:
                raise InvalidInputError(f"{name} = {arr.tolist()!r:.120} is beyond any value of "
                                        f"this machine (|{name}_i| <= "
                                        f"{kinematics.MAX_MAGNITUDE:g} in SI units)")
        for name, a in others:
            a = kinematics.float_array(a, name)
            try:
                if a.ndim == 0 or a.shape[-1] != 6:  # six components, as X's
                    raise ValueError
                np.broadcast_to(a, X.shape)
            except ValueError:
                raise InvalidInputError(f"{name} must have shape {X.shape}, got {a.shape}") \
                    from None
            if not np.all(np.isfinite(a)):
                raise InvalidInputError(f"{name} must be finite, got {a.tolist()}")
        if self._geometry is None:
            self._geometry = kinematics.geometry_from_params(self.params)
        for pose in X.reshape(-1, 6):
            kinematics.check_workspace(self._geometry, pose)
        return X

    # -- public ------------------------------------------------------------------------
    def mass_matrix(self, X: np.ndarray) -> np.ndarray:
        """M(X) (..., 6, 6), symmetric positive definite."""
        X = self.check(X)
        return self.terms(X, np.zeros_like(X), check=False)[0]

    def coriolis(self, X: np.ndarray, Xd: np.ndarray) -> np.ndarray:
        """C(X, Ẋ)·Ẋ (..., 6): the Coriolis and centrifugal forces [N, N·m]."""
        return self.terms(X, Xd)[1]

    def coriolis_product(self, X: np.ndarray, Xd: np.ndarray, w: np.ndarray) -> np.ndarray:
        """C(X, Ẋ)·w (..., 6) with the Christoffel C, by polarization."""
        return self.terms(X, Xd, w)[1]

    def coriolis_matrix(self, X: np.ndarray, Xd: np.ndarray) -> np.ndarray:
        """C(X, Ẋ) (..., 6, 6), C_ij = Σ_k Γ_ijk(X)·Ẋ_k (Christoffel symbols of M)."""
        X = self.check(X, ("Xd", Xd))
        Xd = np.asarray(Xd, dtype=float)
        eye = np.eye(6)
        U = np.concatenate([Xd[..., None, :] + eye, Xd[..., None, :] - eye], axis=-2)
        c = self._quadratic(self._pose(X), U)
        return 0.25 * np.swapaxes(c[..., :6, :] - c[..., 6:, :], -1, -2)

    def gravity(self, X: np.ndarray) -> np.ndarray:
        """G(X) (..., 6): gravity's generalized force [N, N·m]."""
        X = self.check(X)
        return self.terms(X, np.zeros_like(X), check=False)[2]

    def jacobian(self, X: np.ndarray) -> np.ndarray:
        """J(X) (..., 6, 6) with l̇ = J·Ẋ."""
        X = self.check(X)
        return self.terms(X, np.zeros_like(X), check=False)[3]

    def terms(self, X: np.ndarray, Xd: np.ndarray, w: np.ndarray | None = None,
              check: bool = True):
        """(M, C(X,Ẋ)·w, G, J) in one pass; w defaults to Ẋ (then C·w = c(X, Ẋ)).

        ``check=False`` skips :meth:`check` (the controllers' hot path, whose states
        the simulation keeps inside the workspace).
        """
        if check:
            X = self.check(X, ("Xd", Xd), *(() if w is None else (("w", w),)))
        if self.backend == "c":
            return self._terms_c(X, Xd, w)
        return self._terms_numpy(X, Xd, w)

    def _terms_c(self, X, Xd, w):
        X = np.ascontiguousarray(X, dtype=float)
        if X.shape[-1:] != (6,):
            raise InvalidInputError(f"X must have shape (..., 6), got {X.shape}")
        B = X.shape[:-1]
        Xd = np.ascontiguousarray(np.broadcast_to(Xd, X.shape), dtype=float)
        if w is not None:
            w = np.ascontiguousarray(np.broadcast_to(w, X.shape), dtype=float)
        M, J = np.empty(B + (6, 6)), np.empty(B + (6, 6))
        cw, G = np.empty(B + (6,)), np.empty(B + (6,))
        _compiled.terms(self.compiled_parameters, X, Xd, w, M, cw, G, J)
        return M, cw, G, J

    def _terms_numpy(self, X: np.ndarray, Xd: np.ndarray, w: np.ndarray | None = None):
        st = self._pose(X)
        Xd = np.asarray(Xd, dtype=float)
        if w is None:
            cw = self._quadratic(st, Xd[..., None, :])[..., 0, :]
        else:
            w = np.asarray(w, dtype=float)
            c = self._quadratic(st, np.stack([Xd + w, Xd - w], axis=-2))
            cw = 0.25 * (c[..., 0, :] - c[..., 1, :])
        return self._mass(st), cw, st.G, st.J

    def forward_dynamics(self, X: np.ndarray, Xd: np.ndarray, tau: np.ndarray,
                         disturbance: np.ndarray | None = None) -> np.ndarray:
        """Ẍ = M⁻¹·(Jᵀ·τ + d − C·Ẋ − G) [m/s², rad/s²]."""
        X = self.check(X, ("Xd", Xd), ("tau", tau),
                       *(() if disturbance is None else (("disturbance", disturbance),)))
        M, c, G, J = self.terms(X, Xd, check=False)
        f = (np.asarray(tau, dtype=float)[..., None, :] @ J)[..., 0, :] - c - G
        if disturbance is not None:
            f = f + disturbance
        return np.linalg.solve(M, f[..., None])[..., 0]

    def inverse_dynamics(self, X: np.ndarray, Xd: np.ndarray, Xdd: np.ndarray,
                         disturbance: np.ndarray | None = None) -> np.ndarray:
        """τ = J⁻ᵀ·(M·Ẍ + C·Ẋ + G − d) [N]."""
        X = self.check(X, ("Xd", Xd), ("Xdd", Xdd),
                       *(() if disturbance is None else (("disturbance", disturbance),)))
        M, c, G, J = self.terms(X, Xd, check=False)
        f = (M @ np.asarray(Xdd, dtype=float)[..., None])[..., 0] + c + G
        if disturbance is not None:
            f = f - disturbance
        return np.linalg.solve(np.swapaxes(J, -1, -2), f[..., None])[..., 0]

    def elastic_forward(self, X: np.ndarray, Xd: np.ndarray, u: np.ndarray, ud: np.ndarray,
                        tau: np.ndarray, disturbance: np.ndarray | None = None):
        """(Ẍ, ü) of the machine with leg springs (docs/elasticity.md, the Lagrange side): the
        paper's equations on the load side with the spring's force in place of τ, and the
        drive side a mass on the spring,

            M·Ẍ + C·Ẋ + G = Jᵀ·f + d,   m_d·ü = τ − f,   f = −k·(l − u) − c·(l̇ − u̇),

        u the drives' lengths [m], m_d = ``drive_mass`` [kg], k and c the legs' stiffness and
        damping (leg springs only: compliant hinges are the Pinocchio model's alone)."""
        p = self.params
        if p.leg_stiffness is None or p.hinge_stiffness is not None:
            raise ConfigurationError("elastic_forward needs leg springs (leg_stiffness, "
                                     "drive_mass) and rigid hinges (no hinge_stiffness)")
        X = self.check(X, ("Xd", Xd), ("u", u), ("ud", ud), ("tau", tau),
                       *(() if disturbance is None else (("disturbance", disturbance),)))
        M, c, G, J = self.terms(X, Xd, check=False)
        l = self.leg_lengths(X)
        ld = (J @ np.asarray(Xd, dtype=float)[..., None])[..., 0]
        k, damping = np.asarray(p.leg_stiffness), np.asarray(p.leg_damping or (0.0,) * 6)
        f = -k * (l - u) - damping * (ld - ud)
        rhs = (f[..., None, :] @ J)[..., 0, :] - c - G
        if disturbance is not None:
            rhs = rhs + disturbance
        Xdd = np.linalg.solve(M, rhs[..., None])[..., 0]
        return Xdd, (np.asarray(tau, dtype=float) - f) / p.drive_mass

    def leg_lengths(self, X: np.ndarray) -> np.ndarray:
        """(..., 6) hinge-to-hinge lengths ‖p + R·a_i − b_i‖ [m]."""
        return self._pose(X).l[..., 0]

    def energy(self, X: np.ndarray, Xd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(kinetic ½·ẊᵀMẊ, gravitational potential) [J], potential zero at the base plane."""
        X = self.check(X, ("Xd", Xd))
        st = self._pose(X)
        Xd = np.asarray(Xd, dtype=float)
        T = 0.5 * np.einsum("...i,...ij,...j->...", Xd, self._mass(st), Xd)
        z = np.asarray(X, dtype=float)[..., 2, None] + st.P[..., 2]  # (B, 7) point heights
        uz = st.u[..., 2]
        V = self.g * (self.mass * z[..., 6] + self.m1 * self.s1 * uz.sum(-1)
                      + self.m2 * (z[..., :6] - self.s2 * uz).sum(-1))
        return T, V
