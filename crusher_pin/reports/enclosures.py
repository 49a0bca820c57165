"""The Lagrange model's terms on boxes of poses, in interval arithmetic (validated enclosures).

:func:`pose_terms` evaluates the formulas of :class:`crusher_pin.LagrangeModel` (the same
algorithm, docs/lagrange.md) with :mod:`.intervals` for a batch of pose boxes: every pose of a
box has its M(X), G(X), the Christoffel products C(X, u)·v, the leg lengths, hinge tilts and
J(X) inside the returned intervals. The terms are linear in the inertial parameters (the
mantle's mass and inertia, m1, m2 at fixed s1, s2), so the terms of a difference of two models
that share the geometry, M̂ − M, Ĉ − C, Ĝ − G, are the terms of the difference of their
inertial parameters (:meth:`Inertials.minus`): evaluated once, not as a difference of two wide
intervals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..machine.lagrange import LagrangeModel
from .intervals import Interval, concatenate, dot, empty, matmul, matvec, stack

#: the velocity pairs (j, k), j <= k, whose Christoffel products C(X, e_j)·e_k fill the
#: symmetric 6 × 6 × 6 coefficient array: c(e_j) on the diagonal, ¼·[c(e_j + e_k) − c(e_j − e_k)]
PAIRS = [(j, k) for j in range(6) for k in range(j, 6)]


@dataclass(frozen=True)
class Inertials:
    """The inertial numbers the terms are linear in (SI): the mantle's mass, its principal
    inertia (3,), k1 = m1·s1² + m2·s2², m2, m2·s2 and g·(m1·s1 − m2·s2)."""

    mass: float
    inertia: tuple
    k1: float
    m2: float
    m2s2: float
    gn: float
    g: float

    @classmethod
    def of(cls, model: LagrangeModel) -> Inertials:
        """The numbers of a model."""
        return cls(model.mass, tuple(np.diag(model.inertia)), model.k1, model.m2,
                   model.m2 * model.s2, model.gravity_moment, model.g)

    def minus(self, other: Inertials) -> Inertials:
        """self − other (same g), every difference exact in floating point (checked: the
        rounding error of a − b, by Knuth's TwoSum, is zero; Sterbenz's lemma makes it so for
        the 0.8 × model and a model without legs), so M̂ − M = M(q̂ − q) holds exactly."""
        def exact(a: float, b: float) -> float:
            d = a - b
            bb = d - a
            if (a - (d - bb)) + (-b - bb) != 0.0:
                raise ValueError(f"the inertial difference {a!r} - {b!r} is not exact in "
                                 f"floating point: the validated model error needs intervals")
            return d
        return Inertials(exact(self.mass, other.mass),
                         tuple(exact(a, b) for a, b in zip(self.inertia, other.inertia)),
                         exact(self.k1, other.k1), exact(self.m2, other.m2),
                         exact(self.m2s2, other.m2s2), exact(self.gn, other.gn), self.g)


def _skew(v: Interval) -> Interval:
    """(..., 3, 3) cross matrices of (..., 3) interval vectors."""
    z = 0.0 * v[..., 0]
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    rows = [stack([z, -w, y], -1), stack([w, z, -x], -1), stack([-y, x, z], -1)]
    return stack(rows, -2)


def _keep(a):
    """A trailing axis of 1."""
    return a[..., None]


@dataclass
class PoseBoxes:
    """The geometry-only quantities of a batch of pose boxes (batch shape B)."""

    trig: tuple
    R: Interval  # (B, 3, 3)
    E: Interval  # (B, 3, 3): ω = E·Θ̇, base axes
    P: Interval  # (B, 7, 3): R·a_i and R·c
    S: Interval  # (B, 7, 3, 3)
    l2: Interval  # (B, 6, 1)
    l: Interval  # (B, 6, 1)
    u: Interval  # (B, 6, 3)


def pose_boxes(model: LagrangeModel, X: Interval) -> PoseBoxes:
    """The pose quantities over boxes X (B, 6) [m, rad] (geometry of ``model``)."""
    c, s = X[..., 3:].cos(), X[..., 3:].sin()
    ca, cb, cg = c[..., 0], c[..., 1], c[..., 2]
    sa, sb, sg = s[..., 0], s[..., 1], s[..., 2]
    cgsb, sgsb, cgcb, sgcb = cg * sb, sg * sb, cg * cb, sg * cb
    R = stack([stack([cgcb, cgsb * sa - sg * ca, cgsb * ca + sg * sa], -1),
               stack([sgcb, sgsb * sa + cg * ca, sgsb * ca - cg * sa], -1),
               stack([-sb, cb * sa, cb * ca], -1)], -2)
    o = 0.0 * cb
    E = stack([stack([cgcb, -sg, o], -1), stack([sgcb, cg, o], -1),
               stack([-sb, o, o + 1.0], -1)], -2)
    B = X.shape[:-1]
    Rb = R[..., None, :, :]
    P = matvec(Rb, np.broadcast_to(model.points, B + (7, 3)))
    S = _skew(P)
    d = X[..., None, :3] + P[..., :6, :] - model.b
    l2 = _keep(d[..., 0].square() + d[..., 1].square() + d[..., 2].square())
    l = l2.sqrt()
    u = d / l
    return PoseBoxes((cb, sb, cg, sg), R, E, P, S, l2, l, u)


def _wrench_to_X(E: Interval, f: Interval, n: Interval) -> Interval:
    """(f, Eᵀ·n): f, n (B, k, 3) with E (B, 3, 3)."""
    return concatenate([f, matvec(E.swapaxes(-1, -2)[..., None, :, :], n)], -1)


def mass_and_gravity(model: LagrangeModel, q: Inertials, st: PoseBoxes):
    """(M (B, 6, 6), G (B, 6)) of the inertial numbers ``q`` over the boxes."""
    B = st.l.shape[:-2]
    eye = np.eye(3)
    kappa = _keep(q.k1 / st.l2 - 2.0 * q.m2s2 / st.l)  # (B, 6, 1, 1)
    uu = st.u[..., :, None] * st.u[..., None, :]
    A6 = (kappa + q.m2) * eye - kappa * uu  # (B, 6, 3, 3)
    A7 = np.broadcast_to(q.mass * eye, B + (1, 3, 3))
    A = concatenate([A6, A7], -3)
    AS = matmul(A, st.S)
    L11 = A.sum(-3)
    L12 = -AS.sum(-3)
    Iw = matmul(matmul(st.R, np.diag(q.inertia)), st.R.swapaxes(-1, -2))
    L22 = Iw - matmul(st.S, AS).sum(-3)
    E = st.E
    M12 = matmul(L12, E)
    M = empty(B + (6, 6), like=L11)
    M[..., :3, :3] = L11
    M[..., :3, 3:] = M12
    M[..., 3:, :3] = M12.swapaxes(-1, -2)
    M[..., 3:, 3:] = matmul(matmul(E.swapaxes(-1, -2), L22), E)
    ez = np.array([0.0, 0.0, 1.0])
    F6 = q.g * q.m2 * ez + q.gn * (ez - st.u[..., 2:3] * st.u) / st.l
    F7 = np.broadcast_to(np.array([0.0, 0.0, q.g * q.mass]), B + (1, 3))
    F = concatenate([F6, F7], -2)
    f = F.sum(-2)
    n = matvec(st.S, F).sum(-2)
    G = _wrench_to_X(E, f[..., None, :], n[..., None, :])[..., 0, :]
    return M, G


def quadratic(q: Inertials, st: PoseBoxes, U: np.ndarray) -> Interval:
    """c(X, u) = C(X, u)·u (B, k, 6) for the k float velocities U (k, 6) over the boxes."""
    pd, thd = U[:, :3], U[:, 3:]
    E = st.E
    Eb = E[..., None, :, :]  # (B, 1, 3, 3)
    omega = matvec(Eb, thd)  # (B, k, 3)
    cb, sb, cg, sg = (t[..., None] for t in st.trig)
    ad, bd, gd = thd[:, 0], thd[:, 1], thd[:, 2]
    gdcb, bdsb = cb * gd, sb * bd
    wd = stack([-(sg * gdcb + cg * bdsb) * ad - cg * (gd * bd),
                (cg * gdcb - sg * bdsb) * ad - sg * (gd * bd),
                -cb * (bd * ad)], -1)  # Ė·Θ̇ (B, k, 3)
    S = st.S[..., None, :, :, :]  # (B, 1, 7, 3, 3)
    P = st.P[..., None, :, :]  # (B, 1, 7, 3)
    om = omega[..., None, :]  # (B, k, 1, 3)
    w2 = _keep(_keep(dot(omega, omega)))  # (B, k, 1, 1)
    wdb = wd[..., None, :]
    Pdd = om * _keep(dot(P, om)) - P * w2 - matvec(S, wdb)  # (B, k, 7, 3)
    u = st.u[..., None, :, :]
    l = st.l[..., None, :, :]
    Pd = pd[:, None, :] - matvec(S[..., :6, :, :], om)
    P6 = Pdd[..., :6, :]
    ld = _keep(dot(u, Pd))
    ud = (Pd - ld * u) / l
    udd = (P6 - _keep(dot(ud, Pd) + dot(u, P6)) * u - 2.0 * ld * ud) / l
    z = q.k1 * udd - q.m2s2 * P6
    F6 = q.m2 * P6 - q.m2s2 * udd + (z - _keep(dot(u, z)) * u) / l
    F7 = q.mass * Pdd[..., 6:, :]
    F = concatenate([F6, F7], -2)
    R = st.R
    Iw = matmul(matmul(R, np.diag(q.inertia)), R.swapaxes(-1, -2))
    Iwb = Iw[..., None, :, :]
    Iwd, Iom = matvec(Iwb, wd), matvec(Iwb, omega)
    n = matvec(S, F).sum(-2) + Iwd + matvec(_skew(omega), Iom)
    return _wrench_to_X(E, F.sum(-2), n)


def christoffel(q: Inertials, st: PoseBoxes) -> Interval:
    """T (B, 6, 6, 6) with T[j, k] = C(X, e_j)·e_k (symmetric in j, k) over the boxes."""
    eye = np.eye(6)
    U = [eye[j] if j == k else eye[j] + eye[k] for j, k in PAIRS]
    U += [eye[j] - eye[k] for j, k in PAIRS if j != k]
    c = quadratic(q, st, np.array(U))
    B = c.shape[:-2]
    T = empty(B + (6, 6, 6), like=c)
    minus = len(PAIRS)
    for i, (j, k) in enumerate(PAIRS):
        if j == k:
            T[..., j, j, :] = c[..., i, :]
        else:
            v = 0.25 * (c[..., i, :] - c[..., minus, :])
            minus += 1
            T[..., j, k, :] = v
            T[..., k, j, :] = v
    return T


def leg_jacobian(st: PoseBoxes) -> Interval:
    """J (B, 6, 6), rows [u_iᵀ, (R·a_i × u_i)ᵀ·E] (l̇ = J·Ẋ)."""
    Su = matvec(st.S[..., :6, :, :], st.u)  # (B, 6, 3)
    return concatenate([st.u, matvec(st.E.swapaxes(-1, -2)[..., None, :, :], Su)], -1)
