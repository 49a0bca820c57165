"""The numbers docs/robust_control.md quotes: the bounds of the robust controller's proof, sized,
and what the converged runs measure against them. Writes results/robust_bounds.{json,md}.

- λmin, λmax of the true M(X) over sampled workspace poses and along the reference gyration
  (M mixes kg and kg·m², as the proof's norm does), and ‖M̂ − M‖ of the `uncertain` model;
- the proof's ultimate bounds on ‖s‖ (d = 0 and with the paper's disturbance, ‖d‖∞² = 450),
  its guaranteed rate 2α1/λmax and the bound on ‖e‖ they imply;
- ‖s(0)‖ of the paper's start (at rest at home);
- ‖Δ(X, Ẋ, Ẋ_r, Ẍ_r)‖ = ‖(M̂ − M)·Ẍ_r + (Ĉ − C)·Ẋ_r + Ĝ − G‖ along converged 20 s runs
  (`uncertain`, `disturbed`) and on states sampled in the balls of the bounds, against ρf;
- the measured ‖s‖ and ‖e‖ along the runs, against the bounds;
- the stiffness of the robust term, β·ρf/ε over λmin(M), and h·|λ| at 1 ms;
- the invariance argument (docs/robust_control.md, "What the argument shows"): bounds on ‖M̂ − M‖, on the
  Coriolis error per unit velocity squared and on ‖Ĝ − G‖ over tubes of poses around the
  gyration (sampled, with a Lipschitz margin), the bound Δ̄ on ‖Δ‖ over the candidate sets
  Ω(c) = {V ≤ c, ‖e‖ ≤ ē(c)}, whether one of them containing the paper's start is invariant
  (at the paper's gains: no), a search of the gains (α, α1, ρf, ε) for gains where one is,
  and converged runs of the paper's three scenarios at the gains found; at those gains the
  constants again, validated (crusher_pin/reports/certificate.py), and Ω in the workspace.
"""

from __future__ import annotations

import argparse
import itertools
import math
from pathlib import Path

import numpy as np

import crusher_pin as cp
from crusher_pin import io
from crusher_pin.control.laws import RobustController
from crusher_pin.reports import certificate as vc
from crusher_pin.reports.intervals import Interval, stack, sym_eigenvalues

RESULTS = Path(__file__).with_name("results")
TUBES = (0.02, 0.05, 0.1, 0.2, 0.4)  # radii of the pose tubes bounded, in ‖e‖_P = √(eᵀ·P·e)
#: the tube whose constants are validated for the gains found (it must hold Ω's ‖e‖_P bound,
#: ~0.2 there), and the targets of its branch-and-bound: × the estimated constants of the
#: smallest estimated tube that holds it (λmin × 0.8; c_C is let go to 2×, it weighs least)
VALIDATED_RADIUS = 0.25
VALIDATED_TARGETS = {"dC": 2.0, "lambda_min": 0.8}
VALIDATED_TARGET = 1.25
MARGIN_SAFETY = 2.0  # × the largest finite-difference slope: the Lipschitz constant used
#: the gains searched for a closing argument (α [1/s], α1, ρf [N], ε); β = γ = 1, r2 = 0.1 as the
#: paper's
SEARCH = {"alpha": (2.0, 5.0, 10.0, 20.0, 50.0), "alpha1": (10.0, 50.0, 200.0),
          "rho_f": (2e3, 5e3, 1e4, 2e4, 5e4), "eps": (0.01, 0.1, 1.0)}
#: max over t of ‖d(t)‖² for the paper's disturbance: 400·sin² + 450·cos² -> 450
D_INF2 = float(np.max(np.sum(cp.SimulationConfig().disturbance(np.linspace(0, 1, 2001)) ** 2,
                             axis=1)))
#: the validated argument's ‖d‖∞: ‖d(t)‖² = 4·10²·sin² ωt + 2·15²·cos² ωt <= 450 for every t
#: (closed form), so ‖d‖ <= √450, rounded up
D_BAR = float(Interval(450.0).sqrt().hi)
assert D_INF2 <= 450.0


def eig_bounds(model: cp.LagrangeModel, X: np.ndarray) -> tuple[float, float]:
    """The smallest and largest eigenvalue of M over the poses X (N, 6)."""
    w = np.linalg.eigvalsh(model.mass_matrix(X))
    return float(w[:, 0].min()), float(w[:, -1].max())


def delta(true: cp.LagrangeModel, hat: cp.LagrangeModel, ctrl: RobustController, X, Xd, ref):
    """‖Δ‖ at each state: (M̂ − M)·Ẍ_r + (Ĉ − C)(X, Ẋ)·Ẋ_r + Ĝ − G, Ẍ_r = Ẍ_d − α·ė."""
    X_d, Xd_d, Xdd_d = ref
    e, ed = X - X_d, Xd - Xd_d
    Xr_d, Xr_dd = Xd_d - ctrl.alpha * e, Xdd_d - ctrl.alpha * ed
    out = np.empty(len(X))
    for k in range(len(X)):
        D = ((hat.mass_matrix(X[k]) - true.mass_matrix(X[k])) @ Xr_dd[k]
             + hat.coriolis_product(X[k], Xd[k], Xr_d[k])
             - true.coriolis_product(X[k], Xd[k], Xr_d[k])
             + hat.gravity(X[k]) - true.gravity(X[k]))
        out[k] = np.linalg.norm(D)
    return out


def sample_ball(c, traj, ctrl, radius: float, n: int, rng) -> tuple[np.ndarray, ...]:
    """n states with ‖s‖ <= radius and ‖e‖ <= radius/α around the gyration, in the workspace."""
    Xs, Xds, refs = [], [], []
    while len(Xs) < n:
        t = rng.uniform(0, 1)
        X_d, Xd_d, Xdd_d = traj(t)
        e = rng.normal(size=6)
        e *= rng.uniform(0, 1) ** (1 / 6) * radius / ctrl.alpha / np.linalg.norm(e)
        s = rng.normal(size=6)
        s *= rng.uniform(0, 1) ** (1 / 6) * radius / np.linalg.norm(s)
        X = X_d + e
        if not c.in_workspace(X):
            continue
        Xs.append(X)
        Xds.append(Xd_d + s - ctrl.alpha * e)  # s = ė + α·e
        refs.append((X_d, Xd_d, Xdd_d))
    ref = tuple(np.array([r[i] for r in refs]) for i in range(3))
    return np.array(Xs), np.array(Xds), ref


# -- the invariance argument ---------------------------------------------------------------------------
def wide_model(params):
    """The same rigid bodies with the machine's limits relaxed (stroke, hinge cone, condition):
    the equations of motion do not know the stroke, and a candidate set Ω may reach beyond it;
    whether it does is reported separately."""
    return params.replace(stroke_min=0.1 * params.stroke_min, stroke_max=3.0 * params.stroke_max,
                          cone_limit=math.radians(80.0), condition_limit=1e6)


def _errors(true, hat, X, P_inv_half, P) -> np.ndarray:
    """At pose X: ‖M̂ − M‖₂; a_s = ‖(M̂ − M)·M^(−½)‖₂; a_e = ‖(M̂ − M)·P^(−½)‖₂; the bound c_C
    of ‖(Ĉ − C)(X, u)·v‖ per ‖u‖·‖v‖; ‖Ĝ − G‖; λmin(M), λmax(M); q² = λmax(M^(−½)·P·M^(−½)).

    (Ĉ − C)(X, u)·v is bilinear in (u, v); its norm is bounded by the Frobenius norm of its
    6 × 6 × 6 coefficients, taken from the 36 products with unit vectors."""
    eye = np.eye(6)
    T = np.array([[hat.coriolis_product(X, eye[j], eye[k]) - true.coriolis_product(X, eye[j],
                                                                                    eye[k])
                   for k in range(6)] for j in range(6)])
    M = true.mass_matrix(X)
    dM = hat.mass_matrix(X) - M
    w, U = np.linalg.eigh(M)
    M_inv_half = U @ np.diag(w ** -0.5) @ U.T
    return np.array([np.linalg.norm(dM, 2), np.linalg.norm(dM @ M_inv_half, 2),
                     np.linalg.norm(dM @ P_inv_half, 2), np.sqrt(np.sum(T * T)),
                     np.linalg.norm(hat.gravity(X) - true.gravity(X)), w[0], w[-1],
                     np.linalg.norm(M_inv_half @ P @ M_inv_half, 2)])


ERROR_NAMES = ("dM", "a_s", "a_e", "dC", "dG", "lambda_min", "lambda_max", "q2")
LOWER = ("lambda_min",)  # bounded from below; the others from above


def _tube(traj, radius: float, n: int, rng, P_inv_half) -> np.ndarray:
    """n poses X_d(t) + e, t uniform over a period and e uniform in the ellipsoid
    ‖e‖_P = √(eᵀ·P·e) <= radius."""
    t = rng.uniform(0.0, traj.period, n)
    e = rng.normal(size=(n, 6))
    e *= (rng.uniform(0, 1, n) ** (1 / 6) * radius / np.linalg.norm(e, axis=1))[:, None]
    return traj(t)[0] + e @ P_inv_half.T


def tube_bounds(true, hat, traj, machine, radius: float, n: int, rng, P) -> dict:
    """Bounds of the model errors and of M's eigenvalues over the tube of P-radius ``radius``:
    the sample extremes plus a Lipschitz margin L·r, L = MARGIN_SAFETY × the largest
    finite-difference slope at the samples (one random direction each, step 1e-5) and r the
    covering radius (the largest distance from n/2 fresh poses of the tube to the nearest
    sample). A tube where the model refuses a pose (a singular configuration) has no bound."""
    w, U = np.linalg.eigh(P)
    P_inv_half = U @ np.diag(w ** -0.5) @ U.T
    X = _tube(traj, radius, n, rng, P_inv_half)
    try:
        f = np.array([_errors(true, hat, x, P_inv_half, P) for x in X])
        u = rng.normal(size=X.shape)
        u /= np.linalg.norm(u, axis=1)[:, None]
        h = 1e-5
        moved = np.array([_errors(true, hat, x + h * d, P_inv_half, P) for x, d in zip(X, u)])
    except cp.CrusherError as exc:
        return {"radius": radius, "samples": n, "unbounded": str(exc)}
    L = MARGIN_SAFETY * (np.abs(moved - f) / h).max(axis=0)
    test = _tube(traj, radius, max(n // 2, 1), rng, P_inv_half)
    cover = float(max(np.linalg.norm(X - y, axis=1).min() for y in test))
    out = {"radius": radius, "samples": n, "validated": False, "kind": "estimated",
           "covering_radius": cover,
           "lipschitz": dict(zip(ERROR_NAMES, L.tolist())),
           "sample_extreme": {}, "fraction_in_workspace":
               float(np.mean([machine.in_workspace(x) for x in X]))}
    for k, name in enumerate(ERROR_NAMES):
        low = name in LOWER
        ext = f[:, k].min() if low else f[:, k].max()
        out["sample_extreme"][name] = float(ext)
        out[name] = float(ext - L[k] * cover if low else ext + L[k] * cover)
    return out


def reference_bounds(d: float, theta: float, omega: float) -> dict:
    """Closed-form upper bounds on ‖Ẋ_d‖ and ‖Ẍ_d‖ over all t of the precession (d [m], θ [rad],
    ω [rad/s]; docs/lagrange.md), valid for every t, not sampled.

    With n the mantle axis, ‖ṅ‖ = ω·sin θ and ‖n̈‖ = ω²·sin θ, so ‖ṗ‖ = d·ω·sin θ and
    ‖p̈‖ = d·ω²·sin θ exactly. The angular velocity ω_m = ω·(e_z − n) has ‖ω_m‖ = ω·√(2 − 2cos θ)
    and ‖ω̇_m‖ = ω·‖ṅ‖ = ω²·sin θ. The Euler rates are Θ̇ = E⁻¹·ω_m with EᵀE = [[1, 0, −sin β],
    [0, 1, 0], [−sin β, 0, 1]] (eigenvalues 1, 1 ± sin β), so ‖E⁻¹‖ = 1/√(1 − |sin β|) and
    |sin β| = sin θ·|sin ωt| ≤ sin θ. Θ̈ = E⁻¹·(ω̇_m − Ė·Θ̇), and the columns of E that move
    have unit-bounded derivatives in β and γ, so ‖Ė·Θ̇‖ ≤ |α̇β̇| + |α̇γ̇| + |β̇γ̇| ≤ ‖Θ̇‖². Hence
    ‖Θ̇‖ ≤ k·ω·√(2 − 2cos θ) and ‖Θ̈‖ ≤ k·(ω²·sin θ + ‖Θ̇‖²max), k = 1/√(1 − sin θ).

    Evaluated in interval arithmetic (the trajectory's float d, θ, ω exact): upper bounds."""
    th, w, dd = Interval(float(theta)), Interval(abs(float(omega))), Interval(float(d))
    st, ct = th.sin(), th.cos()
    k = 1.0 / (1.0 - st).sqrt()
    rates = k * w * (2.0 - 2.0 * ct).sqrt()
    accel = k * (w.square() * st + rates.square())
    return {"xd_dot_max": float(((dd * w * st).square() + rates.square()).sqrt().hi),
            "xdd_max": float(((dd * w.square() * st).square() + accel.square()).sqrt().hi),
            "validated": True, "kind": "proved (closed form, interval arithmetic)"}


def threshold(D: float, K: float, rho: float, eps: float) -> float:
    """The ‖s‖ beyond which V̇ < 0 when ‖Δ + d‖ <= D: the positive root of
    K·s² + (K·ε + β·ρf − D)·s − D·ε = 0 (from V̇ <= ‖s‖·(D − K‖s‖ − β·ρf·‖s‖/(‖s‖ + ε)))."""
    b = K * eps + rho - D
    return (-b + math.sqrt(b * b + 4 * K * D * eps)) / (2 * K)


class Certificate:
    """The invariance argument of docs/robust_control.md ("What the argument shows") for gains
    (α, α1, β·ρf, ε), over the tube bounds: Ω(c) = {V <= c, ‖e‖_P <= r_e(c)} with
    r_e(c) = max(‖e(0)‖_P, q·√(2c)/α), P = M(X(0))."""

    def __init__(self, tubes: list[dict], traj_bounds: dict, s0_of_alpha, P: np.ndarray,
                 e0_P: float, d_bar: float) -> None:
        self.tubes = [t for t in tubes if "unbounded" not in t]
        self.tb, self.s0_of_alpha, self.P, self.e0_P, self.d_bar = (traj_bounds, s0_of_alpha,
                                                                    P, e0_P, d_bar)
        self.p_min = float(np.linalg.eigvalsh(P)[0])
        self.lam_min = min(t["lambda_min"] for t in self.tubes)
        self.lam_max = max(t["lambda_max"] for t in self.tubes)
        self.q = math.sqrt(max(t["q2"] for t in self.tubes))

    def _tube(self, r_e: float) -> dict | None:
        for t in self.tubes:  # the smallest bounded tube holding ‖e‖_P <= r_e (tubes nest)
            if r_e <= t["radius"]:
                return t
        return None

    def delta_bound(self, c: float, alpha: float, e_floor: float) -> tuple[float, float, float]:
        """(Δ̄, s̄, r_e) on Ω(c): with ‖s‖_M <= √(2c), ‖s‖ <= s̄ = √(2c/λmin),
        ‖e‖_P <= r_e, ‖e‖ <= r_e/√λmin(P) and v_r = ‖Ẋ_d‖ + α·r_e/√λmin(P) >= ‖Ẋ_r‖,
        Δ̄ = ‖M̂ − M‖·‖Ẍ_d‖ + α·a_s·√(2c) + α²·a_e·r_e + c_C·(s̄ + v_r)·v_r + ‖Ĝ − G‖."""
        s_bar = math.sqrt(2 * c / self.lam_min)
        r_e = max(e_floor, self.q * math.sqrt(2 * c) / alpha)
        t = self._tube(r_e)
        if t is None:
            return math.inf, s_bar, r_e
        vr = self.tb["xd_dot_max"] + alpha * r_e / math.sqrt(self.p_min)
        D = (t["dM"] * self.tb["xdd_max"] + alpha * t["a_s"] * math.sqrt(2 * c)
             + alpha ** 2 * t["a_e"] * r_e + t["dC"] * (s_bar + vr) * vr + t["dG"])
        return D, s_bar, r_e

    def check(self, alpha: float, alpha1: float, rho: float, eps: float,
              gamma: float = 1.0, r2: float = 0.1) -> dict:
        """Whether some Ω(c) holding the start is invariant, and the ultimate bounds then."""
        K = alpha1 + 0.5 / gamma ** 2 + 0.5 * r2 ** 2
        s0 = self.s0_of_alpha(alpha)
        V0 = float(0.5 * s0 @ self.P @ s0)
        first = self.delta_bound(V0, alpha, self.e0_P)[0]
        cert = None
        for c in V0 * np.logspace(0, 6, 600):
            D, s_bar, r_e = self.delta_bound(float(c), alpha, self.e0_P)
            if not math.isfinite(D):
                break
            if math.sqrt(2 * c / self.lam_max) >= threshold(D + self.d_bar, K, rho, eps):
                cert = {"c": float(c), "s_bar": s_bar, "e_P_bound": r_e,
                        "e_bound": r_e / math.sqrt(self.p_min), "delta_bound": D}
                break
        out = {"gains": {"alpha": alpha, "alpha1": alpha1, "beta_rho_f": rho, "eps": eps,
                         "gamma": gamma, "r2": r2, "K": K},
               "V0": V0, "s0": float(np.linalg.norm(s0)),
               "delta_bound_on_smallest_omega": first, "closes": cert is not None,
               "omega": cert}
        if cert is not None:  # the ultimate set: iterate c <- ½·λmax·s*(Δ̄(c))², r_e = q√(2c)/α
            c = cert["c"]
            for _ in range(500):
                D = self.delta_bound(c, alpha, 0.0)[0]
                new = 0.5 * self.lam_max * threshold(D + self.d_bar, K, rho, eps) ** 2
                if new >= c * (1 - 1e-12):
                    break
                c = new
            s_ult = math.sqrt(2 * c / self.lam_min)
            r_e = self.q * math.sqrt(2 * c) / alpha
            out.update(c_ultimate=c, ultimate_s_bound=s_ult,
                       ultimate_e_bound=r_e / math.sqrt(self.p_min),
                       delta_bound_ultimate=self.delta_bound(c, alpha, 0.0)[0])
        return out


def _iv(x) -> Interval:
    return x if isinstance(x, Interval) else Interval(float(x))


def threshold_upper(D: float, K: Interval, rho: float, eps: float) -> float:
    """:func:`threshold` rounded up (interval arithmetic; the root grows with D, so D an upper
    bound gives an upper bound)."""
    D, rho, eps = _iv(D), _iv(rho), _iv(eps)
    b = K * eps + rho - D
    return float(((-b + (b.square() + 4.0 * K * D * eps).sqrt()) / (2.0 * K)).hi)


class ValidatedCertificate:
    """The argument of :class:`Certificate` for one validated tube, in directed rounding: λmin
    of P, ‖e(0)‖_P, V(0), Δ̄(c), the threshold and the decrease condition are interval
    arithmetic (upper bounds where the argument needs them from above, lower where from below),
    c is chosen above V(0)'s upper bound, so the start lies inside Ω(c) with nothing left to a
    float margin."""

    def __init__(self, tube: dict, traj_bounds: dict, e0: Interval, ed0: Interval,
                 P: np.ndarray, d_bar: float) -> None:
        self.t, self.tb, self.e0, self.ed0, self.P, self.d_bar = (tube, traj_bounds, e0, ed0,
                                                                  P, d_bar)
        self.p_min = float(sym_eigenvalues(P).lo[0])  # λmin(P), rounded down
        Pe = (Interval(P) * e0[None, :]).sum(-1)
        self.e0_P = float((Pe * e0).sum(-1).sqrt().hi)
        self.lam_min, self.lam_max = tube["lambda_min"], tube["lambda_max"]
        self.q = float(Interval(tube["q2"]).sqrt().hi)

    def V0(self, alpha: float) -> float:
        """½·s(0)ᵀ·P·s(0), s(0) = ė(0) + α·e(0), rounded up."""
        s0 = self.ed0 + alpha * self.e0
        return float((0.5 * ((Interval(self.P) * s0[None, :]).sum(-1) * s0).sum(-1)).hi)

    def delta_bound(self, c: float, alpha: float, e_floor: float):
        """(Δ̄, s̄, r_e) on Ω(c) as :meth:`Certificate.delta_bound`, each rounded up; Δ̄ = inf
        when r_e leaves the tube."""
        t, two_c = self.t, 2.0 * Interval(c)
        s_bar = float((two_c / self.lam_min).sqrt().hi)
        r_e = max(e_floor, float((self.q * two_c.sqrt() / alpha).hi))
        if r_e > t["radius"]:
            return math.inf, s_bar, r_e
        vr = Interval(self.tb["xd_dot_max"]) + alpha * Interval(r_e) / Interval(
            self.p_min).sqrt()
        D = (t["dM"] * Interval(self.tb["xdd_max"]) + alpha * t["a_s"] * two_c.sqrt()
             + alpha ** 2 * t["a_e"] * Interval(r_e) + t["dC"] * (s_bar + vr) * vr + t["dG"])
        return float(D.hi), s_bar, r_e

    def check(self, alpha: float, alpha1: float, rho: float, eps: float,
              gamma: float = 1.0, r2: float = 0.1) -> dict:
        """Whether some Ω(c) with c >= V(0) (rounded up) is proved invariant, and the
        ultimate bounds then (each step rounded the safe way)."""
        K = alpha1 + 0.5 / _iv(gamma).square() + 0.5 * _iv(r2).square()
        V0 = self.V0(alpha)
        cert = None
        for f in np.logspace(0, 6, 600):
            c = float((Interval(V0) * float(f)).hi)
            D, s_bar, r_e = self.delta_bound(c, alpha, self.e0_P)
            if not math.isfinite(D):
                break
            have = float((2.0 * Interval(c) / self.lam_max).sqrt().lo)
            need = threshold_upper(float((Interval(D) + self.d_bar).hi), K, rho, eps)
            if have >= need:
                cert = {"c": c, "s_bar": s_bar, "e_P_bound": r_e,
                        "e_bound": float((Interval(r_e) / Interval(self.p_min).sqrt()).hi),
                        "delta_bound": D, "decrease_have": have, "decrease_need": need}
                break
        out = {"gains": {"alpha": alpha, "alpha1": alpha1, "beta_rho_f": rho, "eps": eps,
                         "gamma": gamma, "r2": r2, "K": float(K.hi)},
               "V0": V0, "closes": cert is not None, "omega": cert,
               "arithmetic": "interval (directed rounding)"}
        if cert is not None:  # the ultimate set: c <- ½·λmax·s*(Δ̄(c))², rounded up
            c = cert["c"]
            for _ in range(500):
                D = self.delta_bound(c, alpha, 0.0)[0]
                s_star = threshold_upper(float((Interval(D) + self.d_bar).hi), K, rho, eps)
                new = float((0.5 * self.lam_max * Interval(s_star).square()).hi)
                if new >= c:
                    break
                c = new
            out.update(c_ultimate=c,
                       ultimate_s_bound=float((2.0 * Interval(c) / self.lam_min).sqrt().hi),
                       ultimate_e_bound=float((self.q * (2.0 * Interval(c)).sqrt() / alpha
                                               / Interval(self.p_min).sqrt()).hi),
                       delta_bound_ultimate=self.delta_bound(c, alpha, 0.0)[0])
        return out


def start_error(traj, X0: np.ndarray) -> tuple[Interval, Interval]:
    """(e(0), ė(0)) of a start at rest at X0 against the gyration at t = 0, enclosed: X_d(0)
    from :func:`~crusher_pin.reports.certificate.reference_boxes` at [0, 0], and Ẋ_d(0) =
    (−d·ω·sθ, 0, 0, 0, ω·sθ, ω·(1 − cθ)) (φ = 0: β = γ = 0, E = I)."""
    Xd0 = vc.reference_boxes(traj, np.zeros(1), np.zeros(1))[0]
    th, w = Interval(float(traj.theta)), Interval(float(traj.omega))
    st, ct = th.sin(), th.cos()
    zero = Interval(0.0)
    rate = stack([-(Interval(float(traj.d)) * w * st), zero, zero, zero, w * st,
                  w * (1.0 - ct)], -1)
    return Interval(X0) - Xd0, -rate


SCENARIOS = ("nominal", "uncertain", "disturbed")
#: what kind of result each number of the argument is (issue 35)
RESULT_KINDS = {
    "tube constants (lambda_min, lambda_max, q2, dM, a_s, a_e, dC, dG), 'validated'": {
        "validated": True, "kind": "proved (validated enclosure)",
        "how": "crusher_pin/reports/certificate.py: the tube covered by pose boxes (a box is "
               "dropped only when proved to miss it), the Lagrange terms enclosed on each box "
               "in affine arithmetic rounded outward, eigenvalues by Weyl and a relative "
               "bound (1 - eta) M_c <= M <= (1 + eta) M_c; every eigenvalue and norm of the "
               "centre matrices enclosed by Weyl and Ostrowski around LAPACK's eigenvectors "
               "in interval arithmetic, the reference enclosed over 720 time slices: no float "
               "margin"},
    "Omega in the workspace ('validated.workspace')": {
        "validated": True, "kind": "proved (validated enclosure)",
        "how": "leg lengths, hinge tilts and the scaled Jacobian's singular values enclosed "
               "on a cover of Omega's pose tube (Weyl for the singular values)"},
    "tube constants of the 'tubes' list (the gain search)": {
        "validated": False, "kind": "estimated",
        "how": "the extreme over 400 random poses of each tube plus 2 x the largest "
               "finite-difference slope along one random direction times the largest "
               "nearest-sample distance of 200 test poses: neither a Lipschitz constant nor a "
               "covering radius"},
    "trajectory bounds (xd_dot_max, xdd_max)": {
        "validated": True, "kind": "proved",
        "how": "closed forms over every t (reference_bounds; 720 samples beside them)"},
    "omega_fraction_in_workspace": {"validated": False, "kind": "measured",
                                    "how": "1000 sampled poses of the set"},
    "delta along the runs, s and e along the runs": {"validated": False, "kind": "measured",
                                                     "how": "converged 20 s runs"},
    "closes with estimated constants (search, paper_gains)": {
        "validated": False, "kind": "estimated",
        "how": "the decrease condition holds with the estimated constants"},
    "found_gains.validated": {
        "validated": True, "kind": "proved",
        "how": "the decrease condition and the invariance of Omega hold with the validated "
               "constants, lambda_min(P), V(0), Delta-bar and the threshold in interval "
               "arithmetic (c above V(0) rounded up), and Omega's poses are proved inside the "
               "workspace"},
}
#: the one family of sets searched for an invariant one
FAMILY = ("Omega(c) = {V <= c, ||e||_P <= r_e(c)} with P = M(X(0)), c from V(0) up to where "
          "r_e(c) leaves the largest tube (||e||_P <= 0.4)")


def validate(c, true, hat, wtraj, P, tb, tubes, cert, gains, args) -> dict:
    """The argument at ``gains`` again with validated constants: the tube of radius
    VALIDATED_RADIUS enclosed (crusher_pin/reports/certificate.py), the decrease condition on
    it, and Ω's pose tube proved inside the machine's workspace."""
    pb = vc.Problem(true, hat, P, wtraj, tb["xd_dot_max"])
    bounded = [t for t in tubes if "unbounded" not in t]  # targets from the nearest estimate
    est = next((t for t in bounded if t["radius"] >= VALIDATED_RADIUS), bounded[-1])
    targets = {n: est[n] * VALIDATED_TARGETS.get(n, VALIDATED_TARGET) for n in ERROR_NAMES}
    half = np.array([0.005] * 3 + [0.03] * 3) * args.validate_scale

    def progress(msg):
        print(f"  validated constants: {msg}", flush=True)

    tube = vc.validated_constants(pb, VALIDATED_RADIUS, targets, half=half,
                                  budget=args.validate_budget, progress=progress)
    out = {"tube": tube, "proved": False}
    if not tube["validated"]:
        out["why_not"] = tube["unbounded"]
        return out
    e0, ed0 = start_error(wtraj, c.params.home_pose)
    vcert = ValidatedCertificate(tube, cert.tb, e0, ed0, P, D_BAR)
    check = vcert.check(gains["alpha"], gains["alpha1"], gains["rho_f"], gains["eps"])
    out["certificate"] = check
    if not check["closes"]:
        out["why_not"] = "the decrease condition fails with the validated constants"
        return out
    om = check["omega"]
    K = Interval(check["gains"]["alpha1"]) + 0.5 / Interval(check["gains"]["gamma"]).square() \
        + 0.5 * Interval(check["gains"]["r2"]).square()
    have, need = om["decrease_have"], om["decrease_need"]
    out["decrease_margin"] = have / need - 1.0  # > 0: the condition holds, with this margin
    out["delta_tolerated"] = _tolerated(om["c"], vcert.lam_max, K, gains, D_BAR)

    def wprogress(msg):
        print(f"  validated workspace: {msg}", flush=True)

    ws = vc.validated_workspace(pb, c.params, om["e_P_bound"], half=half,
                                budget=args.validate_budget * 8, progress=wprogress)
    out["workspace"] = ws
    out["proved"] = bool(ws["proved"])
    if not ws["proved"]:
        out["why_not"] = "Omega's poses are not proved inside the workspace"
    return out


def _tolerated(c: float, lam_max: float, K: Interval, gains: dict, d_bar: float) -> float:
    """A Δ̄ with which the decrease condition is proved on Ω(c), the largest a bisection finds
    (the condition in interval arithmetic)."""
    have = float((2.0 * Interval(c) / lam_max).sqrt().lo)
    lo, hi = 0.0, gains["rho_f"]
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if threshold_upper(float((Interval(mid) + d_bar).hi), K, gains["rho_f"],
                           gains["eps"]) <= have:
            lo = mid
        else:
            hi = mid
    return lo


def certify(c, traj, X0, ref0, args, rng) -> dict:
    """The argument at the paper's gains, the gain search, its validation at the gains found,
    and runs there."""
    wide = wide_model(c.params)
    true = cp.LagrangeModel(wide, backend="numpy")
    hat = cp.LagrangeModel(wide.scaled(mantle=0.8, legs=0.0), backend="numpy")
    wtraj = cp.PrecessionTrajectory(params=wide, check=False)
    P = true.mass_matrix(X0)  # the weight of the error tube: M at the start
    tubes = [tube_bounds(true, hat, wtraj, c, r, args.tube_samples, rng, P) for r in TUBES]
    t = np.linspace(0.0, traj.period, 720, endpoint=False)
    _, V, A = traj(t)
    tb = reference_bounds(traj.d, traj.theta, traj.omega)  # closed form, every t
    tb.update(sampled_xd_dot_max=float(np.linalg.norm(V, axis=1).max()),
              sampled_xdd_max=float(np.linalg.norm(A, axis=1).max()))
    e0 = X0 - ref0[0]
    ed0 = -ref0[1]
    cert = Certificate(tubes, tb, lambda a: ed0 + a * e0, P, float(np.sqrt(e0 @ P @ e0)),
                       math.sqrt(D_INF2))
    paper = RobustController(hat)
    pg = cert.check(paper.alpha, paper.alpha1, paper.beta * paper.rho_f, paper.eps)
    lam_max = cert.lam_max
    pg.update(delta_bound_on_omega=pg["delta_bound_on_smallest_omega"], rho_f=paper.rho_f,
              c_ult=paper.beta * paper.rho_f * paper.eps * lam_max
              / (2 * paper.alpha1), c_ult_with_K=paper.beta * paper.rho_f * paper.eps * lam_max
              / (2 * paper.K))
    found = []
    for a, a1, rho, eps in itertools.product(*SEARCH.values()):
        r = cert.check(a, a1, rho, eps)
        if r["closes"]:
            found.append(r)
    pg.update(validated=False, kind="estimated", family=FAMILY)
    out = {"tubes": tubes, "trajectory_bounds": tb, "d_bar": math.sqrt(D_INF2),
           "result_kinds": RESULT_KINDS, "paper_gains": pg,
           "search": {"grid": {k: list(v) for k, v in SEARCH.items()},
                      "points": int(np.prod([len(v) for v in SEARCH.values()])),
                      "closes": len(found),
                      "closing_points": [[r["gains"][k] for k in (
                          "alpha", "alpha1", "beta_rho_f", "eps")] for r in found]}}
    if not found:
        out["found_gains"] = {"closes": False}
        return out
    best = min(found, key=lambda r: (r["gains"]["beta_rho_f"], r["ultimate_e_bound"]))
    g = best["gains"]
    gains = {"alpha": g["alpha"], "alpha1": g["alpha1"], "rho_f": g["beta_rho_f"],
             "eps": g["eps"]}
    omega = best["omega"]
    validated = validate(c, true, hat, wtraj, P, tb, tubes, cert, gains, args)
    w, U = np.linalg.eigh(P)
    inside = float(np.mean([c.in_workspace(x) for x in _tube(
        traj, omega["e_P_bound"], 1000, rng, U @ np.diag(w ** -0.5) @ U.T)]))
    runs = {}
    for scenario in SCENARIOS:
        for name, kw in (("found", gains), ("paper", {})):
            r = cp.simulate("robust", scenario, args.duration, crusher=c, gains=kw)
            m = r.metrics()
            runs.setdefault(scenario, {})[name] = {
                "rms": [m[d]["rms"] for d in ("x", "y", "z", "alpha", "beta", "gamma")],
                "force_range": m["force_range"], "wall_s": r.meta["wall_time"],
                "steps": r.meta["steps"]}
    proved = validated.get("proved", False)
    out["validated"] = validated
    out["found_gains"] = dict(
        best, validated=proved, kind="proved" if proved else "estimated", gains=gains,
        omega_fraction_in_workspace=inside,
        rms=runs["disturbed"]["found"]["rms"],
        force_range=runs["disturbed"]["found"]["force_range"], runs=runs)
    return out


def render(res: dict) -> list[str]:
    """The report's lines from the computed numbers (also the block in the doc)."""
    z = res["sizes"]
    M, b, g = res["M"], res["bounds"], res["gains"]
    lo_w, hi_w = M["workspace"]["lambda_min"], M["workspace"]["lambda_max"]
    lo_t, hi_t, kappa = (M["trajectory"][k] for k in ("lambda_min", "lambda_max", "ratio"))
    dM, s_bound, s_bound_d = M["model_error_norm"], b["s_ultimate"], b["s_ultimate_disturbed"]
    a1, rho, alpha, D = g["alpha1"], g["rho"], g["alpha"], b["d_inf2"]
    s0, e0 = res["start"]["s0"], res["start"]["e0"]
    stiff = res["stiffness"]["gain_over_lambda_min"]
    s_bound_w = math.sqrt(hi_w / lo_w * rho * g["eps"] / a1)
    v0, c_ult = res["paper_gains"]["V0"], res["paper_gains"]["c_ult"]
    former = res["balls"]["former"]["radius"]
    u, d = res["runs"]["uncertain"], res["runs"]["disturbed"]
    return [
        "# The robust controller's bounds, sized and measured", "",
        f"Written by `python validation/robust_bounds.py` ({z['duration']:g} s converged runs, "
        f"{z['poses']} workspace poses, {z['samples']} states per ball). Norms mix units "
        "(m and rad, N and N·m) as the proof's do.", "",
        f"- M(X): λ ∈ [{lo_w:.3f}, {hi_w:.2f}] over the workspace samples, "
        f"[{lo_t:.3f}, {hi_t:.2f}] along the gyration (λmax/λmin = {kappa:.1f}); "
        f"‖M̂ − M‖ = {dM:.1f} (the `uncertain` model).",
        f"- Ultimate bound (valid inside an invariant set where ‖Δ‖ <= β·ρf; none was found at "
        f"these gains in the family searched, with estimated constants, below), d = 0: "
        f"‖s‖ <= √((λmax/λmin)·β·ρf·ε/α1) = {s_bound:.2f} with "
        f"λmax/λmin along the gyration, {s_bound_w:.2f} with the workspace's; with the paper's "
        f"disturbance (‖d‖∞² = {D:g}): ‖s‖ <= {s_bound_d:.2f}. Guaranteed rate 2α1/λmax = "
        f"{2 * a1 / hi_t:.3f} 1/s. Implied ‖e‖ <= limsup‖s‖/α = {s_bound / alpha:.3f} and "
        f"{s_bound_d / alpha:.3f} (the limsup bound bounds sup‖s‖ too because V(0) = "
        f"{v0:.1f} < c_ult = {c_ult:.0f}).",
        f"- Start at rest at home: ‖s(0)‖ = {s0:.3f}, ‖e(0)‖ = {e0:.4f}.",
        f"- ‖Δ‖ along the runs: `uncertain` max {u['delta_max']:.0f} (t ≥ 1 s: "
        f"{u['delta_max_after_1s']:.0f}); `disturbed` max {d['delta_max']:.0f} (t ≥ 1 s: "
        f"{d['delta_max_after_1s']:.0f}), against β·ρf = {rho:.0f}.",
        f"- ‖Δ‖ on states sampled with ‖s‖ <= √(β·ρf·ε/α1) = {former:.3f} and ‖e‖ <= that/α: "
        f"max {res['balls']['former']['delta_max']:.0f}; "
        f"{100 * res['balls']['former']['fraction_over_rho']:.1f} % of the samples have "
        f"‖Δ‖ > β·ρf.",
        f"- The same with ‖s‖ <= ‖s(0)‖ and ‖e‖ <= ‖s(0)‖/α: max "
        f"{res['balls']['s0']['delta_max']:.0f}, "
        f"{100 * res['balls']['s0']['fraction_over_rho']:.1f} % of the samples above β·ρf; "
        f"with ‖s‖ <= {s_bound:.2f}: max {res['balls']['ultimate']['delta_max']:.0f}, "
        f"{100 * res['balls']['ultimate']['fraction_over_rho']:.1f} % above.",
        f"- Measured (t ≥ 1 s): ‖s‖ <= {u['s_max_after_1s']:.2e} (`uncertain`), "
        f"{d['s_max_after_1s']:.2e} (`disturbed`); ‖e‖ <= {u['e_max_after_1s']:.2e} and "
        f"{d['e_max_after_1s']:.2e}: {s_bound / alpha / u['e_max_after_1s']:.0f} × below the "
        f"d = 0 bound on e (`uncertain`), {s_bound_d / alpha / d['e_max_after_1s']:.0f} × below "
        f"the disturbed one (`disturbed`).",
        *certificate_lines(res),
        f"- Stiffness of the robust term near s = 0: β·ρf/ε / λmin = {stiff:.3g} 1/s, "
        f"h·|λ| = {stiff * 1e-3:.0f} at 1 ms (RK4's limit 2.785).", ""]


def _e(x: float) -> str:
    return f"{x:.2e}"


def certificate_lines(res: dict) -> list[str]:
    """The certificate's lines of the report and of the doc's block."""
    pg, cg, sr = res["paper_gains"], res["found_gains"], res["search"]
    t0, tn = res["tubes"][0], res["tubes"][-1]
    lines = [
        f"- Model-error bounds over pose tubes around the gyration (‖e‖_P <= "
        f"{t0['radius']:g} … {tn['radius']:g}, P = M(X(0)); {t0['samples']} poses each, "
        f"estimated: sample extremes plus a margin of {MARGIN_SAFETY:g} × the largest "
        f"finite-difference slope seen times the largest nearest-sample distance of the test "
        f"poses, which estimate a Lipschitz constant and a covering radius): ‖M̂ − M‖ <= "
        f"{t0['dM']:.1f} … {tn['dM']:.1f}, ‖(M̂ − M)·M^(−½)‖ <= {t0['a_s']:.2f} … "
        f"{tn['a_s']:.2f}, Coriolis error <= {t0['dC']:.1f} … {tn['dC']:.1f} per unit velocity², "
        f"‖Ĝ − G‖ <= {t0['dG']:.0f} … {tn['dG']:.0f}; the reference, proved for every t in "
        f"closed form: ‖Ẋ_d‖ <= {res['trajectory_bounds']['xd_dot_max']:.3f}, ‖Ẍ_d‖ <= "
        f"{res['trajectory_bounds']['xdd_max']:.3f} (the largest of 720 samples: "
        f"{res['trajectory_bounds']['sampled_xd_dot_max']:.3f}, "
        f"{res['trajectory_bounds']['sampled_xdd_max']:.3f}).",
        "- What kind of numbers these are: the reference's bounds are proved (closed form); "
        "the model-error constants above, which the gain search uses, are **estimated** "
        "(sample extremes plus a margin that is neither a Lipschitz constant nor a covering "
        "radius); the constants at the gains found are **validated** (enclosed over the "
        "whole tube, below); the runs' figures are measured.",
        f"- **Paper's gains: the argument does not close** in the family searched, Ω(c) with "
        f"P = M(X(0)) and c from V(0) until r_e(c) leaves the largest tube: the smallest set "
        f"holding the start (V(0) = {pg['V0']:.1f}) has Δ̄ = {pg['delta_bound_on_omega']:.0f} > "
        f"β·ρf = {pg['rho_f']:.0f}, and no larger one in the family is invariant; other "
        f"weights P and larger tubes were not tried. c_ult = β·ρf·ε·λmax/(2α1) = "
        f"{pg['c_ult']:.0f} ({pg['c_ult_with_K']:.0f} with K).",
        f"- Gain search: at {sr['closes']} of {sr['points']} grid points (α, α1, ρf, ε) "
        f"the argument closes with the estimated constants, with the paper's d (‖d‖ <= "
        f"{res['d_bar']:.1f})."]
    if cg.get("closes"):
        g, om = cg["gains"], cg["omega"]
        runs = cg["runs"]
        lines += [
            f"- **Gains where it closes** with the estimated constants (smallest ρf, then "
            f"smallest bound): α = {g['alpha']:g}, "
            f"α1 = {g['alpha1']:g}, ρf = {g['rho_f']:g}, ε = {g['eps']:g} (β = γ = 1, r2 = "
            f"0.1): Ω with c = {om['c']:.2f} (V(0)), ‖s‖ <= {om['s_bar']:.2f}, ‖e‖_P <= "
            f"{om['e_P_bound']:.3f} (‖e‖ <= {om['e_bound']:.3f}), Δ̄ = {om['delta_bound']:.0f} "
            f"< β·ρf; {100 * cg['omega_fraction_in_workspace']:.1f} % of Ω's sampled poses in the "
            f"workspace. Ultimately ‖s‖ <= {cg['ultimate_s_bound']:.3g}, ‖e‖ <= "
            f"{cg['ultimate_e_bound']:.3g} (Δ̄ there {cg['delta_bound_ultimate']:.0f}).",
            *validated_lines(res.get("validated"), g),
            "- Converged runs, RMS over t ≥ 1 s (x, y, z µm; α, β, γ µrad) and force range "
            "[N], those gains | paper's gains:"]
        for sc in SCENARIOS:
            a, b = runs[sc]["found"], runs[sc]["paper"]
            lines.append(
                f"  `{sc}`: " + ", ".join(f"{1e6 * x:.3g}" for x in a["rms"])
                + f", [{a['force_range'][0]:.0f}, {a['force_range'][1]:.0f}] | "
                + ", ".join(f"{1e6 * x:.3g}" for x in b["rms"])
                + f", [{b['force_range'][0]:.0f}, {b['force_range'][1]:.0f}]")
    else:
        lines.append("- At no grid point does the argument close.")
    return lines


def validated_lines(v: dict | None, g: dict) -> list[str]:
    """The lines of the validated argument at the gains found."""
    if not v:
        return ["- The constants at these gains were not validated."]
    t = v["tube"]
    if not t.get("validated"):
        return [f"- **Not proved**: the validated enclosure did not close ({v['why_not']})."]
    lines = [
        f"- **Validated constants** at α = {g['alpha']:g}, α1 = {g['alpha1']:g} (proved, "
        f"not sampled; crusher_pin/reports/certificate.py): over the whole tube ‖e‖_P <= "
        f"{t['radius']:g} around the gyration ({t['boxes']} pose boxes, {t['seconds']:.0f} s): "
        f"λmin(M) >= {t['lambda_min']:.3f}, λmax(M) <= {t['lambda_max']:.2f}, q² <= "
        f"{t['q2']:.3f}, ‖M̂ − M‖ <= {t['dM']:.1f}, a_s <= {t['a_s']:.2f}, a_e <= "
        f"{t['a_e']:.2f}, c_C <= {t['dC']:.1f}, ‖Ĝ − G‖ <= {t['dG']:.0f}."]
    if "certificate" not in v or not v["certificate"]["closes"]:
        return lines + [f"- **Not proved**: {v['why_not']}."]
    om, ck = v["certificate"]["omega"], v["certificate"]
    ws = v["workspace"]
    lines.append(
        f"- With them: Ω with c = {om['c']:.2f}, ‖s‖ <= {om['s_bar']:.2f}, ‖e‖_P <= "
        f"{om['e_P_bound']:.3f} (‖e‖ <= {om['e_bound']:.3f}) has Δ̄ = {om['delta_bound']:.0f}, "
        f"below the {v['delta_tolerated']:.0f} the decrease condition tolerates there "
        f"(√(2c/λmax) exceeds s*(Δ̄ + ‖d‖∞) by {100 * v['decrease_margin']:.0f} %): Ω is "
        f"invariant, and ultimately ‖s‖ <= {ck['ultimate_s_bound']:.3g}, ‖e‖ <= "
        f"{ck['ultimate_e_bound']:.3g}.")
    deg = math.degrees
    lines.append(
        (f"- Ω's poses are **proved inside the workspace** ({ws['boxes']} boxes): "
         if ws["proved"] else f"- Ω's poses are **not proved inside the workspace** "
         f"({ws['boxes_failing']} of {ws['boxes']} boxes fail): ")
        + f"every leg within the stroke {ws['stroke'][0]:g} … {ws['stroke'][1]:g} m (the "
        f"boxes were bisected until their enclosures fit: {ws['leg_length_min']:.5f} … "
        f"{ws['leg_length_max']:.5f}), tilts <= {deg(ws['tilt_max']):.1f}° "
        f"(cone {deg(ws['cone_limit']):.0f}°), condition number <= {ws['condition_max']:.2f} "
        f"(limit {ws['condition_limit']:g}, so J is regular).")
    if v["proved"]:
        lines.append("- **So at these gains the argument is a proof**, within the scope stated "
                     "at the top of the page.")
    return lines


DOC = Path(__file__).resolve().parent.parent / "docs" / "robust_control.md"
BEGIN, END = "<!-- bounds:begin (validation/robust_bounds.py) -->", "<!-- bounds:end -->"


def doc_block(res: dict) -> str:
    """The block of docs/robust_control.md between its markers."""
    return "\n".join([BEGIN, *render(res)[2:], END])


def main(argv: list[str] | None = None) -> int:
    """Compute every number; write the report."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=20.0, help="[s] of the converged runs")
    ap.add_argument("--poses", type=int, default=2000, help="workspace samples for λ(M)")
    ap.add_argument("--samples", type=int, default=2000, help="states per ball for ‖Δ‖")
    ap.add_argument("--tube-samples", type=int, default=400,
                    help="poses per tube for the certificate's model-error bounds")
    ap.add_argument("--validate-budget", type=int, default=60000,
                    help="boxes the validated constants' branch-and-bound may evaluate")
    ap.add_argument("--validate-scale", type=float, default=1.0,
                    help="× the validated cover's initial box size (tests use coarse boxes)")
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument("--write-doc", action="store_true",
                    help="also write the numbers into docs/robust_control.md")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(13)
    c = cp.load(with_visuals=False)
    p = c.params
    true = cp.LagrangeModel(p, backend="numpy")
    hat = cp.LagrangeModel(p.scaled(mantle=0.8, legs=0.0), backend="numpy")
    ctrl = RobustController(hat)
    traj = cp.PrecessionTrajectory(params=p)
    T = 2 * np.pi / traj.omega
    ring = traj(np.linspace(0, T, 200, endpoint=False))
    lo_w, hi_w = eig_bounds(true, c.sample_poses(args.poses, rng))
    lo_t, hi_t = eig_bounds(true, ring[0])
    dM = max(np.linalg.norm(hat.mass_matrix(X) - true.mass_matrix(X), 2) for X in ring[0])
    kappa = hi_t / lo_t
    a1, eps, rho, r2, g = ctrl.alpha1, ctrl.eps, ctrl.beta * ctrl.rho_f, ctrl.r2, ctrl.gamma
    s_bound = float(np.sqrt(kappa * rho * eps / a1))
    s_bound_d = float(np.sqrt(kappa * (rho * eps + 0.5 * g * g * D_INF2) / (a1 + 0.5 * r2 * r2)))
    X0, V0 = p.home_pose, np.zeros(6)
    ref0 = traj(0.0)
    s0 = float(np.linalg.norm((V0 - ref0[1]) + ctrl.alpha * (X0 - ref0[0])))
    e0 = float(np.linalg.norm(X0 - ref0[0]))
    stiff = rho / eps / lo_t
    res = {"M": {"workspace": {"lambda_min": lo_w, "lambda_max": hi_w, "poses": args.poses},
                 "trajectory": {"lambda_min": lo_t, "lambda_max": hi_t, "ratio": kappa},
                 "model_error_norm": float(dM)},
           "gains": {"alpha": ctrl.alpha, "alpha1": a1, "K": ctrl.K, "rho": rho, "eps": eps,
                     "gamma": g, "r2": r2},
           "bounds": {"s_ultimate": s_bound, "s_ultimate_disturbed": s_bound_d,
                      "rate": 2 * a1 / hi_t, "e_ultimate": s_bound / ctrl.alpha,
                      "e_ultimate_disturbed": s_bound_d / ctrl.alpha, "d_inf2": D_INF2},
           "start": {"s0": s0, "e0": e0},
           "stiffness": {"gain_over_lambda_min": stiff, "h_lambda_1ms": stiff * 1e-3},
           "runs": {}, "balls": {}}
    for scenario in ("uncertain", "disturbed"):
        r = cp.simulate("robust", scenario, args.duration, crusher=c)
        ref = traj(r.t)
        e = r.X - ref[0]
        s = (r.Xd - ref[1]) + ctrl.alpha * e
        dn = delta(true, hat, ctrl, r.X, r.Xd, ref)
        late = r.t >= 1.0
        res["runs"][scenario] = {
            "delta_max": float(dn.max()), "delta_max_after_1s": float(dn[late].max()),
            "delta_p99_after_1s": float(np.percentile(dn[late], 99)),
            "s_max": float(np.linalg.norm(s, axis=1).max()),
            "s_max_after_1s": float(np.linalg.norm(s[late], axis=1).max()),
            "e_max_after_1s": float(np.linalg.norm(e[late], axis=1).max()),
            "e_rms_z_um": 1e6 * r.metrics()["z"]["rms"]}
    former = float(np.sqrt(rho * eps / a1))  # the ball the page used to claim, ‖s‖² <= 2
    for name, radius in (("former", former), ("s0", s0), ("ultimate", s_bound)):
        X, Xd, ref = sample_ball(c, traj, ctrl, radius, args.samples, rng)
        dn = delta(true, hat, ctrl, X, Xd, ref)
        res["balls"][name] = {"radius": radius, "delta_max": float(dn.max()),
                              "delta_p50": float(np.median(dn)),
                              "fraction_over_rho": float(np.mean(dn > rho))}
    res["sizes"] = {"duration": args.duration, "poses": args.poses, "samples": args.samples,
                    "tube_samples": args.tube_samples}
    res.update(certify(c, traj, X0, ref0, args, rng))
    lines = render(res)
    args.out.mkdir(parents=True, exist_ok=True)
    io.write_text(args.out / "robust_bounds.md", "\n".join(lines))
    io.write_json(args.out / "robust_bounds.json", res)
    if args.write_doc:
        text = DOC.read_text()
        i, j = text.index(BEGIN), text.index(END) + len(END)
        io.write_text(DOC, text[:i] + doc_block(res) + text[j:])
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
