"""Validated bounds of the robust argument's model-error constants over a tube of poses.

The tube is {X_d(t) + e : t ∈ [0, T), eᵀ·P·e <= r²} around the gyration. It is covered by
axis-aligned boxes of poses (a box is dropped only when it is proved to miss the tube), and on
each box the Lagrange terms are enclosed in affine arithmetic (:mod:`.enclosures`,
:mod:`.intervals`): M = M_c + ΔM with ΔM bounded, likewise M̂ − M = D_c + ΔD, Ĝ − G and the
Christoffel coefficients of Ĉ − C. With W ≈ M_c^(−½) (LAPACK's, a float matrix) and
W·M_c·W = I + F, ‖F‖ <= η₀ enclosed, per box (docs/robust_control.md, "What is proved"):

- η = ‖W·ΔM·W‖/(1 − η₀) bounds ‖M_c^(−½)·ΔM·M_c^(−½)‖ (with S = M_c^(½)·W, SᵀS = I + F, so
  ‖S⁻¹‖² <= 1/(1 − η₀)), hence (1 − η)·M_c ⪯ M ⪯ (1 + η)·M_c: λmin(M) >= (1 − η)·λmin(M_c),
  λmax(M) <= (1 + η)·λmax(M_c) (or Weyl's absolute bounds, whichever is tighter), and
  q² = λmax(M⁻¹·P) <= λmax(W·P·W)/((1 − η₀)(1 − η));
- ‖M̂ − M‖ <= ‖D_c‖ + ‖ΔD‖; a_s <= (‖D_c·W‖ + ‖ΔD·W‖)/√((1 − η₀)(1 − η));
  a_e <= ‖D_c·V‖/√(1 − η_P) + ‖ΔD‖·‖P^(−½)‖ with V ≈ P^(−½) likewise; c_C <= ‖T_c‖_F + ‖ΔT‖_F;
  ‖Ĝ − G‖ <= ‖g_c‖ + ‖Δg‖.

There is no float margin: every product, norm and eigenvalue is in directed rounding —
eigenvalues of float or interval matrices by :func:`~.intervals.sym_eigenvalues` (LAPACK's
eigenvectors made rigorous by Weyl's and Ostrowski's theorems), spectral norms by
:func:`~.intervals.norm2_bound`, scalars in :class:`~.intervals.Interval` arithmetic. The
reference X_d(t) is enclosed over each of the tube's time slices in interval arithmetic
(:func:`reference_boxes`). A branch-and-bound bisects the boxes whose bounds exceed their
targets; the constants are the worst box bounds over the final cover.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..machine import kinematics
from ..machine.lagrange import LagrangeModel
from . import enclosures as en
from .intervals import (
    Affine,
    Interval,
    matmul,
    norm2_bound,
    norm2_upper,
    stack,
    sym_eigenvalues,
)

NAMES = ("dM", "a_s", "a_e", "dC", "dG", "lambda_min", "lambda_max", "q2")
BATCH = 256  # boxes evaluated together


def _sym_inv_half(M: np.ndarray) -> np.ndarray:
    """A float approximation of M^(−½), symmetric to the bit (its error is enclosed where it
    is used, never assumed small)."""
    w, U = np.linalg.eigh(M)
    W = (U * w[..., None, :] ** -0.5) @ np.swapaxes(U, -1, -2)
    return 0.5 * (W + np.swapaxes(W, -1, -2))


def _up(x) -> np.ndarray:
    return np.nextafter(np.asarray(x, dtype=float), np.inf)


def _sum_up(terms) -> np.ndarray:
    """Σ of nonnegative float arrays, rounded up."""
    total = np.zeros(np.shape(terms[0]))
    for t in terms:
        total = _up(total + t)
    return total


def _lin_norm(f: Affine) -> np.ndarray:
    """A bound of ‖Σ_k a_k·ε_k + δ‖₂ over the set of an affine (B, m, m) matrix (its
    deviation from the centre): Σ_k ‖a_k‖ + ‖e‖, each by √(‖·‖₁‖·‖∞), summed upward."""
    return _sum_up(list(norm2_upper(f.a)) + [norm2_upper(f.e)])


def _frobenius_up(x: Interval, axes: tuple) -> np.ndarray:
    """An upper bound of the Frobenius norm over ``axes`` of every array in ``x``."""
    sq = x.square()
    for ax in sorted(axes):
        sq = sq.sum(ax)
    return _up(np.sqrt(sq.hi))


def _lin_frob(f: Affine, axes: tuple) -> np.ndarray:
    """A bound of the Frobenius norm of the deviation, over ``axes`` (negative)."""
    a = [_frobenius_up(Interval(ak), axes) for ak in f.a]
    return _sum_up(a + [_frobenius_up(Interval(f.e), axes)])


def _congruence_dev(f: Affine, W: np.ndarray, extra: np.ndarray) -> np.ndarray:
    """A bound of ‖W·(Δ + extra)·W‖₂ over the deviations Δ of the affine (B, 6, 6) matrix f
    and a float (B, 6, 6) ``extra``: Σ_k ‖W·a_k·W‖ + ‖|W|·e·|W|‖ + ‖W·extra·W‖, every product
    in interval arithmetic."""
    Wi = Interval(W)
    lin = norm2_bound(matmul(matmul(Wi, f.a), W))  # (n_vars, B)
    Wa = Interval(np.abs(W))
    err = norm2_upper(matmul(matmul(Wa, f.e), np.abs(W)).hi)
    return _sum_up(list(lin) + [err, norm2_bound(matmul(matmul(Wi, extra), W))])


def _deviation_times(f: Affine, W: np.ndarray) -> np.ndarray:
    """A bound of ‖Δ·W‖₂ over the deviations Δ of f: Σ_k ‖|a_k|·|W|‖ + ‖e·|W|‖."""
    Wa = np.abs(W)
    lin = norm2_upper(matmul(Interval(np.abs(f.a)), Wa).hi)
    return _sum_up(list(lin) + [norm2_upper(matmul(Interval(f.e), Wa).hi)])


def _scalar(x) -> Interval:
    return Interval(np.asarray(x, dtype=float))


def _congruence_error(W: np.ndarray, M: np.ndarray) -> np.ndarray:
    """η (B,): ‖W·M·W − I‖₂ enclosed (the error of W as M^(−½)); must stay below 1."""
    F = matmul(matmul(Interval(W), M), W) - np.eye(M.shape[-1])
    return norm2_upper(F.magnitude())


@dataclass
class Problem:
    """The two models (true and the controller's, same geometry), P and the reference."""

    true: LagrangeModel
    hat: LagrangeModel
    P: np.ndarray
    traj: object  # a PrecessionTrajectory: X_d(t) (…, 6) at [0]
    xd_dot_max: float  # a proved bound of ‖Ẋ_d‖ over every t
    qt: en.Inertials = field(init=False)
    qd: en.Inertials = field(init=False)

    def __post_init__(self) -> None:
        self.qt = en.Inertials.of(self.true)
        self.qd = en.Inertials.of(self.hat).minus(self.qt)
        self.P_eigenvalues = sym_eigenvalues(self.P)  # (6,) enclosures
        if not self.P_eigenvalues.lo[0] > 0:
            raise ValueError("P must be proved positive definite")
        self.P_inv_half = _sym_inv_half(self.P)  # V ≈ P^(−½)
        self.eta_P = float(_congruence_error(self.P_inv_half, self.P))
        #: ‖P^(−½)‖ = 1/√λmin(P), rounded up
        self.P_inv_half_norm = float((1.0 / _scalar(self.P_eigenvalues.lo[0]).sqrt()).hi)


def box_constants(pb: Problem, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(B, 8) validated bounds of :data:`NAMES` over each pose box [lo, hi] (B, 6): upper
    bounds, a lower bound for λmin; NaN where η >= 1 (the box is too large to say)."""
    st = en.pose_boxes(pb.true, Affine.variables(Interval(lo, hi)))
    Mt, _ = en.mass_and_gravity(pb.true, pb.qt, st)
    Md, Gd = en.mass_and_gravity(pb.true, pb.qd, st)
    Td = en.christoffel(pb.qd, st)
    Mc = 0.5 * (Mt.c + np.swapaxes(Mt.c, -1, -2))  # symmetric to the bit
    asym = Mt.c - Mc  # the enclosure's centre is symmetric only to rounding: part of ΔM
    W = _sym_inv_half(Mc)
    eta0 = _congruence_error(W, Mc)
    lam_c = sym_eigenvalues(Mc)  # (B, 6)
    one = _scalar(1.0)
    eta = (_scalar(_congruence_dev(Mt, W, asym)) / (one - _scalar(eta0))).hi
    mdev = _sum_up([_lin_norm(Mt), norm2_bound(asym)])  # ‖ΔM‖₂ (Weyl's absolute bounds)
    bad = ~(eta < 1)
    eta_s = np.where(bad, 0.0, eta)
    lmin_c, lmax_c = _scalar(lam_c.lo[:, 0]), _scalar(lam_c.hi[:, -1])
    lam_min = np.maximum(((one - _scalar(eta_s)) * lmin_c).lo, (lmin_c - _scalar(mdev)).lo)
    lam_max = np.minimum(((one + _scalar(eta_s)) * lmax_c).hi, (lmax_c + _scalar(mdev)).hi)
    Dc = Md.c
    dDev = _lin_norm(Md)
    dM = _sum_up([norm2_bound(Dc), dDev])
    shrink = (one - _scalar(eta0)) * (one - _scalar(eta_s))  # (1 − η₀)(1 − η)
    DW = norm2_bound(matmul(Interval(Dc), W))
    a_s = ((_scalar(DW) + _scalar(_deviation_times(Md, W))) / shrink.sqrt()).hi
    WPW = sym_eigenvalues(matmul(matmul(Interval(W), pb.P), W)).hi[:, -1]
    q2 = (_scalar(WPW) / shrink).hi
    DV = norm2_bound(matmul(Interval(Dc), pb.P_inv_half))
    a_e = (_scalar(DV) / (one - _scalar(pb.eta_P)).sqrt()
           + _scalar(dDev) * pb.P_inv_half_norm).hi
    dC = _sum_up([_frobenius_up(Interval(Td.c), (-1, -2, -3)), _lin_frob(Td, (-1, -2, -3))])
    dG = _sum_up([_frobenius_up(Interval(Gd.c), (-1,)), _lin_frob(Gd, (-1,))])
    out = np.stack([dM, a_s, a_e, dC, dG, lam_min, lam_max, q2], -1)
    out[bad] = np.nan
    return out


def box_workspace(model: LagrangeModel, params, lo: np.ndarray,
                  hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(B, 4) validated enclosures over each pose box [lo, hi] (B, 6) of what the workspace
    of ``params`` needs (the geometry is ``model``'s): the shortest and the longest leg [m],
    the smallest cosine of a leg's tilt from its home direction and an upper bound of the
    condition number of the scaled leg Jacobian (inf when J may be singular); and the side of
    each box along which the leg lengths change most (where to bisect)."""
    st = en.pose_boxes(model, Affine.variables(Interval(lo, hi)))
    l = st.l[..., 0].interval()
    dims = np.argmax(np.abs(st.l.a[..., 0]).max(-1), axis=0)  # the side that moves l most
    cos_tilt = (st.u * params.home_leg_directions).sum(-1).interval()
    J = en.leg_jacobian(st)
    scale = np.ones(6)
    scale[3:] = 1.0 / kinematics.geometry_from_params(params).length_scale
    Jc = Interval(J.c) * scale  # the centre's columns scaled, rounded outward
    # the deviation's spectral norm: Σ_k ‖|a_k|·diag(scale)‖ + ‖e·diag(scale)‖, upward
    dev = _sum_up(list(norm2_upper((Interval(np.abs(J.a)) * scale).hi))
                  + [norm2_upper((Interval(J.e) * scale).hi)])
    sq = sym_eigenvalues(matmul(Jc.swapaxes(-1, -2), Jc))  # σ² of the centre, enclosed
    smin = (_scalar(np.maximum(sq.lo[:, 0], 0.0)).sqrt() - _scalar(dev)).lo
    smax = (_scalar(sq.hi[:, -1]).sqrt() + _scalar(dev)).hi
    with np.errstate(divide="ignore"):
        cond = np.where(smin > 0, (_scalar(smax) / _scalar(np.where(smin > 0, smin, 1.0))).hi,
                        np.inf)
    return np.stack([l.lo.min(-1), l.hi.max(-1), cos_tilt.lo.min(-1), cond], -1), dims


def reference_boxes(traj, t_lo: np.ndarray, t_hi: np.ndarray) -> Interval:
    """(n, 6) enclosures of the gyration X_d(t) over the time slices [t_lo, t_hi] [s], in
    interval arithmetic: the closed form of :meth:`PrecessionTrajectory.gyration` (φ = ωt,
    x = −d·sθ·sin φ, y = d·sθ·cos φ, z = z_P − d·cθ, α = atan(sθ·cos φ/cθ),
    β = asin(sθ·sin φ), γ = atan((1 − cθ)·sin φ·cos φ/(cθ + (1 − cθ)·cos² φ))), the
    trajectory's float parameters taken as exact. No soft start (the tube is the gyration's)."""
    if getattr(traj, "soft_start", 0.0):
        raise ValueError("the validated tube is around the gyration: no soft start")
    phi = _scalar(traj.omega) * Interval(t_lo, t_hi)
    c, s = phi.cos(), phi.sin()
    th = _scalar(traj.theta)
    ct, st_ = th.cos(), th.sin()
    d = _scalar(traj.d)
    one = _scalar(1.0)
    k = one - ct
    alpha = (st_ * c / ct).atan()
    beta = (st_ * s).asin()
    gamma = (k * s * c / (ct + k * c.square())).atan()
    return stack([-(d * st_ * s), d * st_ * c, _scalar(traj.center[2]) - d * ct, alpha, beta,
                  gamma], -1)


_U = 2.0 ** -53  # unit roundoff


def _down(x: np.ndarray) -> np.ndarray:
    return np.nextafter(x, -np.inf)


def _q2_low(q: tuple, a: np.ndarray, c: np.ndarray) -> np.ndarray:
    """A lower bound of p_ii·a² + 2·p_ij·a·c + p_jj·c² at float a, c (q = (p_ii, p_ij, p_jj)):
    the float value less 8u·(its terms' magnitudes), the bound of its rounding errors (each of
    the ≤ 7 operations within u relative, Higham's γ_7 < 8u), rounded down."""
    v = q[0] * (a * a) + 2.0 * q[1] * (a * c) + q[2] * (c * c)
    mag = q[0] * (a * a) + 2.0 * abs(q[1]) * np.abs(a * c) + q[2] * (c * c)
    return _down(v - 8.0 * _U * mag * (1.0 + 1e-12))


def _edge_min(q: tuple, a: np.ndarray, lo: np.ndarray, hi: np.ndarray, schur: float) -> np.ndarray:
    """A lower bound of min over c in [lo, hi] of the quadratic at the float a: where its
    stationary point −p_ij·a/p_jj (its float value within 2u relative) is proved outside
    [lo, hi] the value at the nearer end, else a²·(p_ii − p_ij²/p_jj) (the minimum over every
    c; ``schur`` that coefficient rounded down, >= 0), rounded down."""
    star = (-q[1]) * a / q[2]
    slack = 3.0 * _U * np.abs(star)
    below = star + slack < lo  # the minimum over [lo, hi] is at lo
    above = star - slack > hi  # ... at hi
    free = _down(schur * (a * a) * (1.0 - 3.0 * _U))
    return np.where(below, _q2_low(q, a, lo), np.where(above, _q2_low(q, a, hi), free))


# -- the cover of the tube -----------------------------------------------------------------------
@dataclass
class Tube:
    """{X_d(t) + e : t ∈ [0, T), eᵀ·P·e <= r²}: the period cut into ``n_t`` time slices and
    X_d enclosed over each (:func:`reference_boxes`), so a pose box that is proved at P-distance
    more than r from every slice's box misses the tube, with nothing sampled."""

    pb: Problem
    radius: float
    n_t: int = 720

    def __post_init__(self) -> None:
        T = self.pb.traj.period
        edges = np.arange(self.n_t + 1) * (T / self.n_t)
        edges[-1] = T
        self.ref = reference_boxes(self.pb.traj, edges[:-1], edges[1:])  # (n_t, 6)
        P = self.pb.P
        # P's 1 × 1 and 2 × 2 blocks (its sparsity) and the rest, bounded in norm
        off = np.abs(P - np.diag(np.diag(P))) > 1e-9 * np.abs(P).max()
        self.pairs, used = [], set()
        for i in range(6):
            js = [j for j in range(6) if off[i, j] and j not in used and j != i]
            if i in used:
                continue
            if len(js) > 1:
                raise ValueError("P's blocks must be 1 x 1 or 2 x 2")
            self.pairs.append((i, js[0]) if js else (i,))
            used.update((i, *js))
        Pb = np.zeros_like(P)
        for b in self.pairs:
            Pb[np.ix_(b, b)] = P[np.ix_(b, b)]
        # ‖P − P_blocks‖₂ <= its largest row sum, rounded up
        self.rest = float(_up(np.abs(P - Pb).sum(1).max() * (1 + 8 * 2.0 ** -53)))
        # p_ii − p_ij²/p_jj for each block, both ways, rounded down (>= 0: P is positive)
        self.schur = {}
        for b in self.pairs:
            if len(b) == 2:
                for i, j in (b, b[::-1]):
                    v = (_scalar(P[i, i]) - _scalar(P[i, j]).square() / P[j, j]).lo
                    self.schur[(i, j)] = max(float(v), 0.0)
        # the tube's reach along each axis: eᵀ·P·e <= r² gives eᵀ·P_b·e <= r²·(1 + rest/λmin(P))
        # = r'² (‖e‖² <= r²/λmin(P)), and along axis i of its block e_i² <= r'²·(P_b⁻¹)_ii
        grow = (_scalar(1.0) + self.rest / _scalar(self.pb.P_eigenvalues.lo[0])).sqrt()
        r_b = _scalar(self.radius) * grow
        half = np.zeros(6)
        for b in self.pairs:
            if len(b) == 1:
                half[b[0]] = (r_b / _scalar(P[b[0], b[0]]).sqrt()).hi
                continue
            i, j = b
            det = _scalar(P[i, i]) * P[j, j] - _scalar(P[i, j]).square()
            half[i] = (r_b * (_scalar(P[j, j]) / det).sqrt()).hi
            half[j] = (r_b * (_scalar(P[i, i]) / det).sqrt()).hi
        self.lo = np.nextafter(self.ref.lo.min(0) - half, -np.inf)
        self.hi = np.nextafter(self.ref.hi.max(0) + half, np.inf)

    def _min_quadratic(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """A lower bound of min yᵀ·P·y over the boxes y ∈ [lo, hi] (…, 6), in directed
        rounding."""
        P = self.pb.P
        total = np.zeros(lo.shape[:-1])  # lower bounds, added rounding down
        for b in self.pairs:
            if len(b) == 1:
                i = b[0]
                d = np.maximum(np.maximum(lo[..., i], -hi[..., i]), 0.0)
                total = _down(total + _down(P[i, i] * (d * d) * (1.0 - 3.0 * _U)))
                continue
            i, j = b
            q = (P[i, i], P[i, j], P[j, j])
            best = np.full(lo.shape[:-1], np.inf)
            for a in (lo[..., i], hi[..., i]):  # the convex minimum lies on an edge
                best = np.minimum(best, _edge_min(q, a, lo[..., j], hi[..., j],
                                                  self.schur[(i, j)]))
            qs = (P[j, j], P[i, j], P[i, i])
            schur_j = self.schur[(j, i)]
            for c in (lo[..., j], hi[..., j]):
                best = np.minimum(best, _edge_min(qs, c, lo[..., i], hi[..., i], schur_j))
            inside = (lo[..., i] <= 0) & (hi[..., i] >= 0) & (lo[..., j] <= 0) & (hi[..., j] >= 0)
            total = _down(total + np.where(inside, 0.0, np.maximum(best, 0.0)))
        if self.rest == 0.0:
            return total
        far = np.maximum(np.abs(lo), np.abs(hi))  # |y_k| <= far_k: ‖y‖² <= Σ far², rounded up
        spill = np.nextafter(self.rest * (far * far).sum(-1) * (1.0 + 16.0 * _U), np.inf)
        return _down(total - spill)

    def misses(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """(B,) True where the box [lo, hi] is proved not to meet the tube: for every time
        slice, every y = X − X_d(t) with X in the box and X_d(t) in the slice's enclosure has
        yᵀ·P·y > r²."""
        out = np.ones(len(lo), dtype=bool)
        r2 = float((_scalar(self.radius).square()).hi)
        for k in range(0, len(lo), 64):
            a = np.nextafter(lo[k:k + 64, None, :] - self.ref.hi[None], -np.inf)
            b = np.nextafter(hi[k:k + 64, None, :] - self.ref.lo[None], np.inf)
            out[k:k + 64] = (self._min_quadratic(a, b) > r2).all(-1)
        return out

    def initial_boxes(self, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A grid of boxes of half-widths at most ``half`` (6,) over the tube's bounding box,
        without those that miss the tube."""
        n = np.maximum(np.ceil((self.hi - self.lo) / (2 * half)).astype(int), 1)
        edges = [np.linspace(self.lo[i], self.hi[i], n[i] + 1) for i in range(6)]
        for i in range(6):  # the grid's outer edges exactly the bounding box's
            edges[i][0], edges[i][-1] = self.lo[i], self.hi[i]
        idx = np.stack(np.meshgrid(*[np.arange(k) for k in n], indexing="ij"), -1).reshape(-1, 6)
        lo = np.stack([edges[i][idx[:, i]] for i in range(6)], -1)
        hi = np.stack([edges[i][idx[:, i] + 1] for i in range(6)], -1)
        keep = ~self.misses(lo, hi)
        return lo[keep], hi[keep]


def branch_and_bound(tube: Tube, evaluate, needs_split, half: np.ndarray, scale: np.ndarray,
                     budget: int, progress=None) -> dict:
    """Cover the tube with boxes; evaluate (lo, hi) -> (B, m) per box; bisect (along the
    widest side in units of ``scale``, or the side ``evaluate`` names when it returns
    (values, sides)) the boxes where needs_split(values) until none is left
    or ``budget`` boxes were evaluated (then the rest stay as they are: still a cover).

    Returns the final cover's values (N, m), boxes and counts."""
    lo, hi = tube.initial_boxes(half)
    queue = [(lo, hi)]
    done_v, done_lo, done_hi = [], [], []
    evaluated, t0, last = 0, time.perf_counter(), 0.0
    initial = len(lo)
    while queue:
        lo, hi = queue.pop()
        for k in range(0, len(lo), BATCH):
            a, b = lo[k:k + BATCH], hi[k:k + BATCH]
            v = evaluate(a, b)
            v, dims = v if isinstance(v, tuple) else (v, None)
            evaluated += len(a)
            split = needs_split(v) if evaluated < budget else np.zeros(len(a), dtype=bool)
            done_v.append(v[~split])
            done_lo.append(a[~split])
            done_hi.append(b[~split])
            if split.any():
                sa, sb = a[split], b[split]
                dim = (np.argmax((sb - sa) / scale, axis=1) if dims is None
                       else dims[split])
                mid = 0.5 * (sa + sb)[np.arange(len(sa)), dim]
                hi1, lo2 = sb.copy(), sa.copy()
                hi1[np.arange(len(sa)), dim] = mid
                lo2[np.arange(len(sa)), dim] = mid
                clo, chi = np.concatenate([sa, lo2]), np.concatenate([hi1, sb])
                keep = ~tube.misses(clo, chi)
                if keep.any():
                    queue.append((clo[keep], chi[keep]))
            now = time.perf_counter() - t0
            if progress is not None and now - last > 5.0:
                last = now
                waiting = sum(len(q[0]) for q in queue) + len(lo) - k - len(a)
                progress(f"{evaluated} boxes evaluated ({initial} in the first cover), "
                         f"{waiting} waiting, {now:.0f} s")
    return {"values": np.concatenate(done_v), "lo": np.concatenate(done_lo),
            "hi": np.concatenate(done_hi), "evaluated": evaluated, "initial": initial,
            "seconds": time.perf_counter() - t0}


LOWER = ("lambda_min",)  # bounded from below; the others from above


def validated_constants(pb: Problem, radius: float, targets: dict, half=None,
                        budget: int = 60000, progress=None, keep_cover: bool = False) -> dict:
    """The constants of :data:`NAMES` bounded over the whole tube of P-radius ``radius``
    (validated), bisecting until every box meets ``targets`` (name -> value; a box above an
    upper target or below λmin's is split) or ``budget`` boxes were evaluated;
    ``keep_cover``: also the final cover's boxes and their values (``cover``)."""
    tube = Tube(pb, radius)
    half = np.array([0.005] * 3 + [0.03] * 3) if half is None else np.asarray(half)
    tgt = np.array([targets[n] for n in NAMES])
    low = np.array([n in LOWER for n in NAMES])

    def needs_split(v):
        bad = np.isnan(v).any(-1)
        over = np.where(low, v < tgt, v > tgt)
        return bad | over.any(-1)

    run = branch_and_bound(tube, lambda a, b: box_constants(pb, a, b), needs_split, half,
                           tube.hi - tube.lo, budget, progress)
    v = run["values"]
    if np.isnan(v).any():
        return {"radius": radius, "validated": False,
                "unbounded": f"{int(np.isnan(v).any(-1).sum())} boxes where M's relative "
                             "change reaches 1 at the budget", "boxes": len(v)}
    out = {n: float(v[:, k].min() if n in LOWER else v[:, k].max())
           for k, n in enumerate(NAMES)}
    out.update(radius=radius, validated=True, kind="proved (validated enclosure)",
               boxes=len(v), boxes_evaluated=run["evaluated"], boxes_initial=run["initial"],
               seconds=run["seconds"], targets=dict(targets),
               largest_box_half_width=(0.5 * (run["hi"] - run["lo"]).max(0)).tolist())
    if keep_cover:
        out["cover"] = {k: run[k] for k in ("lo", "hi", "values")}
    return out


def validated_workspace(pb: Problem, params, radius: float, half=None, budget: int = 60000,
                        progress=None) -> dict:
    """Whether the tube of P-radius ``radius`` is proved inside the workspace of ``params``:
    every leg within its stroke, every tilt within the hinge cone and the scaled Jacobian's
    condition number within its limit, on every box of a cover (boxes that fail are bisected
    until ``budget``); with the enclosed extremes."""
    tube = Tube(pb, radius)
    half = np.array([0.005] * 3 + [0.03] * 3) if half is None else np.asarray(half)
    cos_cone = math.cos(params.cone_limit)

    def ok(v):
        return ((v[:, 0] >= params.stroke_min) & (v[:, 1] <= params.stroke_max)
                & (v[:, 2] >= cos_cone) & (v[:, 3] <= params.condition_limit))

    run = branch_and_bound(tube, lambda a, b: box_workspace(pb.true, params, a, b),
                           lambda v: ~ok(v), half, tube.hi - tube.lo, budget, progress)
    v = run["values"]
    return {"radius": radius, "proved": bool(ok(v).all()), "validated": True,
            "boxes": len(v), "boxes_failing": int((~ok(v)).sum()),
            "leg_length_min": float(v[:, 0].min()), "leg_length_max": float(v[:, 1].max()),
            "stroke": [params.stroke_min, params.stroke_max],
            "tilt_max": float(math.acos(min(1.0, float(v[:, 2].min())))),
            "cone_limit": params.cone_limit, "condition_max": float(v[:, 3].max()),
            "condition_limit": params.condition_limit, "seconds": run["seconds"]}
