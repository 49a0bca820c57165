"""The validated enclosures under the robust argument (crusher_pin/reports/): interval and
affine arithmetic contain every point value, the Lagrange terms' enclosures contain the model's
point evaluations, the box bounds of the eight constants hold at dense samples, a shrunk margin
is caught, and the tube's cover never drops a box the tube meets."""

from __future__ import annotations

import math

import numpy as np
import pytest

import crusher_pin as cp
from crusher_pin.machine import kinematics
from crusher_pin.reports import certificate as vc
from crusher_pin.reports import enclosures as en
from crusher_pin.reports.intervals import Affine, Interval

from .scripts import validation_script

RNG = np.random.default_rng(35)


@pytest.fixture(scope="module")
def setup():
    rb = validation_script("robust_bounds")
    p = cp.default_parameters()
    wide = rb.wide_model(p)
    true = cp.LagrangeModel(wide, backend="numpy")
    hat = cp.LagrangeModel(wide.scaled(mantle=0.8, legs=0.0), backend="numpy")
    traj = cp.PrecessionTrajectory(params=wide, check=False)
    P = true.mass_matrix(p.home_pose)
    tb = rb.reference_bounds(traj.d, traj.theta, traj.omega)
    return rb, p, true, hat, vc.Problem(true, hat, P, traj, tb["xd_dot_max"])


def _boxes(p, n, half):
    """n random boxes of half-widths ``half`` near the gyration."""
    traj = cp.PrecessionTrajectory(params=p)
    X = traj(RNG.uniform(0, 1, n))[0] + RNG.normal(size=(n, 6)) * np.array([0.01] * 3 + [0.05] * 3)
    return X - half, X + half


def _inside(lo, hi, m):
    return lo[:, None, :] + RNG.uniform(0, 1, (len(lo), m, lo.shape[-1])) * (hi - lo)[:, None, :]


def test_interval_operations_contain_every_point_value():
    lo = RNG.uniform(-2, 2, (400, 2))
    hi = lo + RNG.uniform(0, 1.5, (400, 2))
    a, b = Interval(lo[:, 0], hi[:, 0]), Interval(lo[:, 1], hi[:, 1])
    pos = Interval(np.abs(lo[:, 0]) + 0.1, np.abs(lo[:, 0]) + 0.1 + (hi - lo)[:, 0])
    x = lo + RNG.uniform(0, 1, (400, 2)) * (hi - lo)
    xp = pos.lo + RNG.uniform(0, 1, 400) * (pos.hi - pos.lo)
    checks = [(a + b, x[:, 0] + x[:, 1]), (a - b, x[:, 0] - x[:, 1]), (a * b, x[:, 0] * x[:, 1]),
              (a / pos, x[:, 0] / xp), (a.square(), x[:, 0] ** 2), (pos.sqrt(), np.sqrt(xp)),
              (a.sin(), np.sin(x[:, 0])), (b.cos(), np.cos(x[:, 1])),
              (pos.reciprocal(), 1 / xp)]
    for enc, val in checks:
        assert enc.contains(val).all()
    s = Interval(lo, hi).sum(-1)
    assert s.contains(x.sum(-1)).all()
    with pytest.raises(ZeroDivisionError):
        Interval(-1.0, 1.0).reciprocal()


def test_affine_forms_contain_every_point_value_and_beat_the_naive_extension():
    lo = RNG.uniform(-1, 1, (200, 3))
    hi = lo + RNG.uniform(0, 0.3, (200, 3))
    X = Interval(lo, hi)

    def f(x, y, z):  # variables used many times: the dependency the affine form tracks
        return (x * y).sin() * z.cos() - x * (1.0 / (2.0 + y * y)) + (z * z + 1.0).sqrt() * x

    A = Affine.variables(X)
    enc = f(A[..., 0], A[..., 1], A[..., 2]).interval()
    naive = f(X[..., 0], X[..., 1], X[..., 2])
    pts = _inside(lo, hi, 300)
    val = f(*(Interval(pts[..., k]) for k in range(3))).mid()
    assert enc[:, None].contains(val).all()
    assert naive[:, None].contains(val).all()
    assert np.median(enc.rad() / naive.rad()) < 0.8


def test_the_terms_enclosures_contain_the_models_point_values(setup):
    rb, p, true, hat, pb = setup
    lo, hi = _boxes(p, 6, np.array([0.004] * 3 + [0.02] * 3))
    st = en.pose_boxes(true, Affine.variables(Interval(lo, hi)))
    M, G = en.mass_and_gravity(true, pb.qt, st)
    Md, Gd = en.mass_and_gravity(true, pb.qd, st)
    T = en.christoffel(pb.qd, st).interval()
    eye = np.eye(6)
    for b, Y in enumerate(_inside(lo, hi, 40)):
        assert M.interval()[b].contains(true.mass_matrix(Y)).all()
        assert Md.interval()[b].contains(hat.mass_matrix(Y) - true.mass_matrix(Y)).all()
        assert G.interval()[b].contains(true.gravity(Y)).all()
        assert Gd.interval()[b].contains(hat.gravity(Y) - true.gravity(Y)).all()
        for y in Y[:3]:
            Tf = np.array([[hat.coriolis_product(y, eye[j], eye[k])
                            - true.coriolis_product(y, eye[j], eye[k]) for k in range(6)]
                           for j in range(6)])
            assert T[b].contains(Tf).all()


def _dense_constants(rb, true, hat, pb, Y):
    w, U = np.linalg.eigh(pb.P)
    return np.array([rb._errors(true, hat, y, U @ np.diag(w ** -0.5) @ U.T, pb.P) for y in Y])


def test_the_box_bounds_of_the_eight_constants_hold_at_dense_samples(setup):
    rb, p, true, hat, pb = setup
    lo, hi = _boxes(p, 4, np.array([0.005] * 3 + [0.03] * 3))
    v = vc.box_constants(pb, lo, hi)
    assert not np.isnan(v).any()
    low = np.array([n in vc.LOWER for n in vc.NAMES])
    upper = [vc.NAMES.index(n) for n in ("dM", "a_s", "a_e", "dG", "lambda_max")]
    for b, Y in enumerate(_inside(lo, hi, 60)):
        f = _dense_constants(rb, true, hat, pb, Y)
        assert (np.where(low, f >= v[b], f <= v[b])).all(), (b, f.max(0), v[b])
        # and not vacuous: within 25 % of what the samples reach
        assert (v[b, upper] < 1.25 * f[:, upper].max(0)).all(), (b, f.max(0), v[b])


def test_a_shrunk_margin_is_caught(setup, monkeypatch):
    """Drop the deviation of Ĝ − G from its centre (keep only ‖g_c‖): dense samples find
    poses above that 'bound', so the check above would fail on it."""
    rb, p, true, hat, pb = setup
    lo, hi = _boxes(p, 4, np.array([0.005] * 3 + [0.03] * 3))
    monkeypatch.setattr(vc, "_lin_frob", lambda f, axes: np.zeros(f.c.shape[:f.c.ndim
                                                                            + axes[-1]]))
    v = vc.box_constants(pb, lo, hi)
    k = vc.NAMES.index("dG")
    over = [(_dense_constants(rb, true, hat, pb, Y)[:, k] > v[b, k]).any()
            for b, Y in enumerate(_inside(lo, hi, 60))]
    assert any(over)


def test_the_cover_keeps_every_box_the_tube_meets(setup):
    rb, p, true, hat, pb = setup
    tube = vc.Tube(pb, 0.1)
    w, U = np.linalg.eigh(pb.P)
    Pih = U @ np.diag(w ** -0.5) @ U.T
    z = RNG.normal(size=(300, 6))
    z *= (0.1 * RNG.uniform(0, 1, 300) ** (1 / 6) / np.linalg.norm(z, axis=1))[:, None]
    X = pb.traj(RNG.uniform(0, 1, 300))[0] + z @ Pih.T  # poses of the tube
    half = np.array([0.002] * 3 + [0.01] * 3)
    off = RNG.uniform(-1, 1, (300, 6)) * half
    assert not tube.misses(X - half + off, X + half + off).any()  # boxes holding a tube pose
    far = X + np.array([0.0, 0.0, 0.0, 0.4, 0.0, 0.0])
    assert tube.misses(far - half, far + half).all()
    lo, hi = tube.initial_boxes(np.array([0.005] * 3 + [0.03] * 3))
    inside = ((X[:, None, :] >= lo[None]) & (X[:, None, :] <= hi[None])).all(-1).any(-1)
    assert inside.all()  # the initial cover holds every sampled pose of the tube


def test_a_small_tube_is_validated_above_its_samples(setup):
    rb, p, true, hat, pb = setup
    est = {n: 1e9 for n in vc.NAMES}
    est["lambda_min"] = 0.0
    r = vc.validated_constants(pb, 0.02, est)
    assert r["validated"] and r["boxes"] > 0
    tube = rb.tube_bounds(true, hat, pb.traj, cp.load(with_visuals=False), 0.02, 60, RNG, pb.P)
    for n in vc.NAMES:
        if n in vc.LOWER:
            assert r[n] <= tube["sample_extreme"][n]
        else:
            assert r[n] >= tube["sample_extreme"][n]
    assert r["dG"] < 1.1 * tube["sample_extreme"]["dG"]


def test_the_workspace_enclosures_contain_the_leg_lengths(setup):
    rb, p, true, hat, pb = setup
    lo, hi = _boxes(p, 5, np.array([0.004] * 3 + [0.02] * 3))
    v, dims = vc.box_workspace(true, p, lo, hi)
    assert dims.shape == (5,)
    geom = kinematics.geometry_from_params(p)
    for b, Y in enumerate(_inside(lo, hi, 50)):
        ls = np.array([kinematics.leg_lengths(geom, y) for y in Y])
        assert v[b, 0] <= ls.min() and ls.max() <= v[b, 1]
        conds = [kinematics.condition_number(
            geom, kinematics.jacobian_from(*kinematics.leg_vectors(
                geom, y)[1::3], y[3:])) for y in Y]
        assert max(conds) <= v[b, 3]
    assert math.isfinite(v[:, 3].max())


def test_the_eigenvalue_enclosure_holds_for_every_symmetric_member():
    """Weyl + Ostrowski on LAPACK's eigenvectors: every member's eigenvalues inside, tight."""
    from crusher_pin.reports.intervals import norm2_bound, sym_eigenvalues

    A = RNG.normal(size=(200, 6, 6))
    A = A + np.swapaxes(A, -1, -2)
    E = sym_eigenvalues(A)
    w = np.linalg.eigvalsh(A)
    assert (E.lo <= w).all() and (w <= E.hi).all() and (E.hi - E.lo).max() < 1e-11
    r = np.abs(RNG.normal(size=(200, 6, 6))) * 1e-3
    r = r + np.swapaxes(r, -1, -2)
    E = sym_eigenvalues(Interval(A - r, A + r))
    for _ in range(20):  # symmetric members of the interval matrix
        D = RNG.uniform(-1, 1, A.shape) * r
        D = np.triu(D) + np.swapaxes(np.triu(D, 1), -1, -2)
        w = np.linalg.eigvalsh(A + D)
        assert (E.lo <= w).all() and (w <= E.hi).all()
    B = RNG.normal(size=(200, 6, 4))
    assert (np.linalg.norm(B, 2, axis=(-2, -1)) <= norm2_bound(B)).all()


def test_atan_and_asin_contain_every_point_value():
    lo = RNG.uniform(-3, 3, 500)
    x = Interval(lo, lo + RNG.uniform(0, 0.5, 500))
    pts = x.lo + RNG.uniform(0, 1, 500) * (x.hi - x.lo)
    assert x.atan().contains(np.arctan(pts)).all()
    y = Interval(np.clip(lo / 3, -1, 0.9), np.clip(lo / 3, -1, 0.9) + 0.05)
    py = y.lo + RNG.uniform(0, 1, 500) * (y.hi - y.lo)
    assert y.asin().contains(np.arcsin(py)).all()


def test_the_reference_slices_hold_the_gyration_at_every_time_in_them(setup):
    rb, p, true, hat, pb = setup
    T = pb.traj.period
    edges = np.linspace(0.0, T, 721)
    ref = vc.reference_boxes(pb.traj, edges[:-1], edges[1:])
    t = edges[:-1, None] + RNG.uniform(0, 1, (720, 8)) * np.diff(edges)[:, None]
    X = pb.traj(t.ravel())[0].reshape(720, 8, 6)
    assert ref[:, None].contains(X, slack=1e-15).all()
    width = (ref.hi - ref.lo).max(0)
    assert width[0] < 4 * pb.xd_dot_max * T / 720  # as tight as the motion over a slice


def test_every_box_of_a_cover_holds_its_bounds_at_its_own_points(setup):
    """The whole cover of a small tube (every box, not a sample of boxes): each box's eight
    bounds against the model at its centre and at two random points of it."""
    rb, p, true, hat, pb = setup
    est = {n: 1e9 for n in vc.NAMES}
    est["lambda_min"] = 0.0
    r = vc.validated_constants(pb, 0.02, est, half=np.array([0.003] * 3 + [0.015] * 3),
                               keep_cover=True)
    lo, hi, v = r["cover"]["lo"], r["cover"]["hi"], r["cover"]["values"]
    assert len(lo) == r["boxes"] and len(lo) >= 50
    low = np.array([n in vc.LOWER for n in vc.NAMES])
    pts = np.concatenate([(0.5 * (lo + hi))[:, None], _inside(lo, hi, 2)], 1)
    for b in range(len(lo)):
        f = _dense_constants(rb, true, hat, pb, pts[b])
        assert (np.where(low, f >= v[b], f <= v[b])).all(), (b, f, v[b])


def test_the_validated_argument_rounds_every_step_the_safe_way(setup):
    """V(0) from above encloses the float value, the start lies inside the Ω found, and the
    threshold from above is above the float root."""
    rb, p, true, hat, pb = setup
    e0, ed0 = rb.start_error(pb.traj, p.home_pose)
    X_d, Xd_d, _ = pb.traj(0.0)
    assert e0.contains(p.home_pose - X_d, slack=1e-15).all()
    assert ed0.contains(-Xd_d, slack=1e-15).all()
    tube = {"radius": 0.25, "dM": 40.0, "a_s": 3.5, "a_e": 3.3, "dC": 20.0, "dG": 400.0,
            "lambda_min": 2.8, "lambda_max": 190.0, "q2": 1.5}
    tb = rb.reference_bounds(pb.traj.d, pb.traj.theta, pb.traj.omega)
    cert = rb.ValidatedCertificate(tube, tb, e0, ed0, pb.P, rb.D_BAR)
    s0 = (-Xd_d) + 20.0 * (p.home_pose - X_d)
    assert cert.V0(20.0) >= 0.5 * s0 @ pb.P @ s0
    out = cert.check(20.0, 200.0, 2000.0, 0.01)
    assert out["closes"] and out["omega"]["c"] >= out["V0"]
    K = rb._iv(200.5)
    assert rb.threshold_upper(1000.0, K, 2000.0, 0.01) >= rb.threshold(1000.0, 200.5, 2000.0,
                                                                        0.01)
