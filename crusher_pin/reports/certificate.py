"""Validated bounds of the robust argument's model-error constants over a tube of poses.

The tube is {X_d(t) + e : t ∈ [0, T), eᵀ·P·e <= r²} around the gyration. It is covered by
axis-aligned boxes of poses (a box is dropped only when it is proved to miss the tube), and on
each box the Lagrange terms are enclosed in affine arithmetic (:mod:`.enclosures`,
:mod:`.intervals`): M = M_c + ΔM with ΔM bounded, likewise M̂ − M = D_c + ΔD, Ĝ − G and the
Christoffel coefficients of Ĉ − C. From those, per box (docs/robust_control.md, "What is
proved"):

- η = ‖M_c^(−½)·ΔM·M_c^(−½)‖₂ bounds the relative change of M, so (1 − η)·M_c ⪯ M ⪯ (1 + η)·M_c:
  λmin(M) >= (1 − η)·λmin(M_c), λmax(M) <= (1 + η)·λmax(M_c), q² <= λmax(M_c⁻¹·P)/(1 − η);
- ‖M̂ − M‖ <= ‖D_c‖ + ‖ΔD‖; a_s <= (λmax(D_c², M_c)^½ + ‖ΔD·M_c^(−½)‖)/√(1 − η);
  a_e <= ‖D_c·P^(−½)‖ + ‖ΔD‖·‖P^(−½)‖; c_C <= ‖T_c‖_F + ‖ΔT‖_F; ‖Ĝ − G‖ <= ‖g_c‖ + ‖Δg‖.

Norms of the perturbations use rigorous bounds (‖A‖₂ <= √(‖A‖₁‖A‖∞), Frobenius) on their
enclosures. Eigenvalues and norms of the centre matrices (floats) come from LAPACK and are
widened by :data:`FLOAT_SLACK` of the matrix's norm, far above LAPACK's backward error
(a small multiple of n·u·‖A‖ ≈ 1e-15·‖A‖). A branch-and-bound bisects the boxes whose bounds
exceed their targets; the constants are the worst box bounds over the final cover.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from ..machine import kinematics
from ..machine.lagrange import LagrangeModel
from . import enclosures as en
from .intervals import Affine, Interval, norm2_upper

NAMES = ("dM", "a_s", "a_e", "dC", "dG", "lambda_min", "lambda_max", "q2")
FLOAT_SLACK = 1e-9  # relative widening of LAPACK's eigenvalues and norms of float matrices
BATCH = 256  # boxes evaluated together


def _sym_inv_half(M: np.ndarray) -> np.ndarray:
    w, U = np.linalg.eigh(M)
    return (U * w[..., None, :] ** -0.5) @ np.swapaxes(U, -1, -2)


def _lin_norm(f: Affine) -> np.ndarray:
    """A bound of ‖Σ_k a_k·ε_k + δ‖₂ over the set of an affine (B, m, m) matrix (its
    deviation from the centre): Σ_k ‖a_k‖ + ‖e‖, each by √(‖·‖₁‖·‖∞)."""
    return norm2_upper(f.a).sum(0) * (1 + 1e-12) + norm2_upper(f.e)


def _lin_frob(f: Affine, axes: tuple) -> np.ndarray:
    """A bound of the Frobenius norm of the deviation, over ``axes`` (negative)."""
    a = np.sqrt((f.a * f.a).sum(axes))
    return (a.sum(0) + np.sqrt((f.e * f.e).sum(axes))) * (1 + 1e-9)


def _scaled_dev(f: Affine, W: np.ndarray) -> np.ndarray:
    """A bound of ‖W·Δ·W‖₂ over the deviations Δ of the affine (B, 6, 6) matrix f, W (B, 6, 6)
    float: Σ_k ‖W·a_k·W‖ + ‖|W|·e·|W|‖ (floats products widened by FLOAT_SLACK)."""
    lin = norm2_upper(W @ f.a @ W).sum(0)
    Wa = np.abs(W)
    err = norm2_upper(Wa @ f.e @ Wa)
    return (lin + err) * (1 + FLOAT_SLACK)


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
        self.P_inv_half = _sym_inv_half(self.P)
        self.P_inv_half_norm = float(np.linalg.norm(self.P_inv_half, 2)) * (1 + FLOAT_SLACK)


def box_constants(pb: Problem, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(B, 8) validated bounds of :data:`NAMES` over each pose box [lo, hi] (B, 6): upper
    bounds, a lower bound for λmin; NaN where η >= 1 (the box is too large to say)."""
    st = en.pose_boxes(pb.true, Affine.variables(Interval(lo, hi)))
    Mt, _ = en.mass_and_gravity(pb.true, pb.qt, st)
    Md, Gd = en.mass_and_gravity(pb.true, pb.qd, st)
    Td = en.christoffel(pb.qd, st)
    s = 1 + FLOAT_SLACK
    s2 = 1 + 10 * FLOAT_SLACK  # results relative to W = M_c^(−½) as computed (η0 below)
    Mc = 0.5 * (Mt.c + np.swapaxes(Mt.c, -1, -2))  # centre (symmetric to rounding)
    asym = np.abs(Mt.c - Mc).max(axis=(-1, -2)) * 6  # folded into η below
    W = _sym_inv_half(Mc)
    w = np.linalg.eigvalsh(Mc)
    nM = np.abs(w).max(-1)
    eta0 = norm2_upper(W @ Mc @ W - np.eye(6)) + FLOAT_SLACK  # W's own error
    eta = _scaled_dev(Mt, W) + eta0 + asym / (w[:, 0] - FLOAT_SLACK * nM)
    mDev = _lin_norm(Mt) + asym  # ‖ΔM‖₂: Weyl's absolute bounds, beside the relative ones
    lam_min = np.maximum((1 - eta) * (w[:, 0] - FLOAT_SLACK * nM),
                         w[:, 0] - FLOAT_SLACK * nM - mDev)
    lam_max = np.minimum((1 + eta) * (w[:, -1] + FLOAT_SLACK * nM),
                         w[:, -1] + FLOAT_SLACK * nM + mDev)
    Dc = Md.c
    dDev = _lin_norm(Md)
    dM = np.linalg.norm(Dc, 2, axis=(-2, -1)) * s + dDev
    gen = np.array([scipy.linalg.eigh(d.T @ d, m, eigvals_only=True)[-1]
                    for d, m in zip(Dc, Mc)])  # λmax(D_cᵀD_c, M_c) = ‖D_c·M_c^(−½)‖²
    dW = norm2_upper(np.abs(Md.a) @ np.abs(W)).sum(0) + norm2_upper(Md.e @ np.abs(W))
    with np.errstate(invalid="ignore", divide="ignore"):
        root = np.sqrt(1 - eta)
        a_s = (np.sqrt(np.maximum(gen, 0) * s2) + dW * s) / root
        q2 = np.array([scipy.linalg.eigh(pb.P, m, eigvals_only=True)[-1]
                       for m in Mc]) * s2 / (1 - eta)
    a_e = np.linalg.norm(Dc @ pb.P_inv_half, 2, axis=(-2, -1)) * s + dDev * pb.P_inv_half_norm
    dC = np.sqrt((Td.c * Td.c).sum((-1, -2, -3))) * s + _lin_frob(Td, (-1, -2, -3))
    dG = np.linalg.norm(Gd.c, axis=-1) * s + _lin_frob(Gd, (-1,))
    out = np.stack([dM, a_s, a_e, dC, dG, lam_min, lam_max, q2], -1)
    out[eta >= 1] = np.nan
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
    Jc = J.c * scale
    dev = (norm2_upper(np.abs(J.a) * scale).sum(0) + norm2_upper(J.e * scale)) * (1 + 1e-12)
    sv = np.linalg.svd(Jc, compute_uv=False)
    smin = sv[:, -1] - FLOAT_SLACK * sv[:, 0] - dev
    with np.errstate(divide="ignore"):
        cond = np.where(smin > 0, (sv[:, 0] * (1 + FLOAT_SLACK) + dev) / smin, np.inf)
    return np.stack([l.lo.min(-1), l.hi.max(-1), cos_tilt.lo.min(-1), cond], -1), dims


def _q2(q: tuple, a: np.ndarray, c: np.ndarray) -> np.ndarray:
    """p_ii·a² + 2·p_ij·a·c + p_jj·c² for q = (p_ii, p_ij, p_jj)."""
    return q[0] * a * a + 2 * q[1] * a * c + q[2] * c * c


# -- the cover of the tube -----------------------------------------------------------------------
@dataclass
class Tube:
    """{X_d(t) + e : eᵀ·P·e <= r²}: the reference sampled at ``n_t`` times of one period, and
    the gap ‖X_d(t) − X_d(t_j)‖_P <= √λmax(P)·‖Ẋ_d‖max·Δt/2 between samples."""

    pb: Problem
    radius: float
    n_t: int = 720

    def __post_init__(self) -> None:
        T = self.pb.traj.period
        t = (np.arange(self.n_t) + 0.5) * T / self.n_t
        self.ref = np.asarray(self.pb.traj(t)[0], dtype=float)
        P = self.pb.P
        pmax = float(np.linalg.eigvalsh(P)[-1]) * (1 + FLOAT_SLACK)
        self.gap = math.sqrt(pmax) * self.pb.xd_dot_max * 0.5 * T / self.n_t * (1 + 1e-9) + 1e-9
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
        self.rest = float(np.abs(P - Pb).sum(1).max()) * (1 + 1e-9)
        half = self.radius * np.sqrt(np.diag(np.linalg.inv(P))) * (1 + 1e-6) + 1e-9
        reach = self.pb.xd_dot_max * 0.5 * T / self.n_t
        self.lo = self.ref.min(0) - half - reach
        self.hi = self.ref.max(0) + half + reach

    def _min_quadratic(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """A lower bound of min yᵀ·P·y over the boxes y ∈ [lo, hi] (…, 6)."""
        P = self.pb.P
        total = np.zeros(lo.shape[:-1])
        for b in self.pairs:
            if len(b) == 1:
                i = b[0]
                d = np.maximum(np.maximum(lo[..., i], -hi[..., i]), 0.0)
                total += P[i, i] * d * d
                continue
            i, j = b
            pii, pjj, pij = P[i, i], P[j, j], P[i, j]
            q = (pii, pij, pjj)
            best = np.full(lo.shape[:-1], np.inf)
            for a in (lo[..., i], hi[..., i]):  # the convex minimum lies on an edge
                best = np.minimum(best, _q2(q, a, np.clip(-pij * a / pjj, lo[..., j], hi[..., j])))
            for c in (lo[..., j], hi[..., j]):
                best = np.minimum(best, _q2(q, np.clip(-pij * c / pii, lo[..., i], hi[..., i]), c))
            inside = (lo[..., i] <= 0) & (hi[..., i] >= 0) & (lo[..., j] <= 0) & (hi[..., j] >= 0)
            total += np.where(inside, 0.0, np.maximum(best, 0.0))
        far = np.maximum(np.abs(lo), np.abs(hi))
        return total * (1 - 1e-9) - self.rest * (far * far).sum(-1)

    def misses(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """(B,) True where the box [lo, hi] is proved not to meet the tube."""
        out = np.ones(len(lo), dtype=bool)
        for k in range(0, len(lo), 64):
            a = lo[k:k + 64, None, :] - self.ref[None]
            b = hi[k:k + 64, None, :] - self.ref[None]
            d2 = self._min_quadratic(a, b)  # (b, n_t)
            d = np.sqrt(np.maximum(d2, 0.0))
            out[k:k + 64] = (d - self.gap > self.radius * (1 + 1e-9)).all(-1)
        return out

    def initial_boxes(self, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A grid of boxes of half-widths at most ``half`` (6,) over the tube's bounding box,
        without those that miss the tube."""
        n = np.maximum(np.ceil((self.hi - self.lo) / (2 * half)).astype(int), 1)
        edges = [np.linspace(self.lo[i], self.hi[i], n[i] + 1) for i in range(6)]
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
                        budget: int = 60000, progress=None) -> dict:
    """The constants of :data:`NAMES` bounded over the whole tube of P-radius ``radius``
    (validated), bisecting until every box meets ``targets`` (name -> value; a box above an
    upper target or below λmin's is split) or ``budget`` boxes were evaluated."""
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
