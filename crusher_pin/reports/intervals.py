"""Interval arithmetic on NumPy arrays, rounded outward: validated enclosures for proofs.

An :class:`Interval` holds two float arrays ``lo <= hi`` of one shape (a batch of boxes
broadcasts like NumPy). Every operation returns an interval that contains every value the
exact operation takes on its operands' intervals:

- ``+ − × /`` and ``sqrt`` are computed in IEEE double (correctly rounded to nearest, so within
  half an ulp) and then moved one ulp outward with ``nextafter``;
- sums over an axis (:meth:`Interval.sum`) add the classical bound of floating summation,
  (n − 1)·u·Σ|xᵢ| with u = 2⁻⁵³, before the ulp step;
- ``sin`` and ``cos`` use the Taylor form at the midpoint with its Lagrange remainder,
  f(m + h) ∈ f(m) + f'(m)·[−r, r] + [−r²/2, r²/2], plus an absolute 4·2⁻⁵³ for the library's
  own error (glibc's sin and cos are within 1 ulp, and |f| <= 1);
- ``atan`` and ``asin`` are increasing: the library's values at the ends, widened by a
  relative 4·2⁻⁵³ (glibc's are within 1 ulp, 2·2⁻⁵³ relative) and one ulp outward.

:func:`sym_eigenvalues` encloses the eigenvalues of every symmetric matrix of an interval
matrix (LAPACK's eigenvectors of the midpoint made rigorous by Weyl's and Ostrowski's
theorems, every product in this module's arithmetic), so a proof needs no float margin.

This is the "naive" interval extension: an expression that uses a variable twice is enclosed
by more than its range (the dependency effect), so enclosures shrink linearly with the boxes
and callers bisect.
"""

from __future__ import annotations

import numpy as np

_U = 2.0 ** -53  # unit roundoff of IEEE double
_TRIG_ABS = 4 * _U  # absolute allowance for libm's sin/cos (|value| <= 1, error < 1 ulp)
_LIBM = 4 * _U  # relative allowance for libm's atan and asin (within 1 ulp)


def _down(x: np.ndarray) -> np.ndarray:
    return np.nextafter(x, -np.inf)


def _up(x: np.ndarray) -> np.ndarray:
    return np.nextafter(x, np.inf)


class Interval:
    """Arrays of closed intervals [lo, hi] (same shape), with NumPy-style broadcasting.

    Floats and arrays mix with intervals as exact point intervals."""

    __slots__ = ("lo", "hi")
    __array_ufunc__ = None  # ndarray ⊕ Interval defers to Interval's reflected operators

    def __init__(self, lo, hi=None) -> None:
        lo = np.asarray(lo, dtype=float)
        hi = lo if hi is None else np.asarray(hi, dtype=float)
        if lo.shape != hi.shape:
            shape = np.broadcast_shapes(lo.shape, hi.shape)
            lo, hi = np.broadcast_to(lo, shape).copy(), np.broadcast_to(hi, shape).copy()
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise ValueError("interval bounds must be finite")
        if np.any(lo > hi):
            raise ValueError("an interval must have lo <= hi")
        self.lo, self.hi = lo, hi

    # -- construction and shape ---------------------------------------------------------------
    @property
    def shape(self) -> tuple:
        """The arrays' shape."""
        return self.lo.shape

    @property
    def ndim(self) -> int:
        """The arrays' number of axes."""
        return self.lo.ndim

    def __getitem__(self, key) -> Interval:
        return Interval(self.lo[key], self.hi[key])

    def __setitem__(self, key, value) -> None:
        v = _iv(value)
        self.lo[key], self.hi[key] = v.lo, v.hi

    def swapaxes(self, a: int, b: int) -> Interval:
        """Two axes exchanged."""
        return Interval(np.swapaxes(self.lo, a, b), np.swapaxes(self.hi, a, b))

    def mid(self) -> np.ndarray:
        """A float inside every interval (the rounded midpoint)."""
        return np.clip(0.5 * self.lo + 0.5 * self.hi, self.lo, self.hi)

    def rad(self) -> np.ndarray:
        """A float radius r with [lo, hi] ⊂ [mid − r, mid + r] (rounded up)."""
        m = self.mid()
        return _up(np.maximum(_up(self.hi - m), _up(m - self.lo)))

    def contains(self, x, slack: float = 0.0) -> np.ndarray:
        """Whether each float of x lies in its interval (widened by ``slack``)."""
        x = np.asarray(x, dtype=float)
        return (self.lo - slack <= x) & (x <= self.hi + slack)

    def __repr__(self) -> str:
        return f"Interval(lo={self.lo!r}, hi={self.hi!r})"

    # -- arithmetic -----------------------------------------------------------------------------
    def __neg__(self) -> Interval:
        return Interval(-self.hi, -self.lo)

    def __add__(self, other) -> Interval:
        if isinstance(other, Affine):
            return NotImplemented
        o = _iv(other)
        return Interval(_down(self.lo + o.lo), _up(self.hi + o.hi))

    __radd__ = __add__

    def __sub__(self, other) -> Interval:
        if isinstance(other, Affine):
            return NotImplemented
        o = _iv(other)
        return Interval(_down(self.lo - o.hi), _up(self.hi - o.lo))

    def __rsub__(self, other) -> Interval:
        if isinstance(other, Affine):
            return NotImplemented
        return _iv(other) - self

    def __mul__(self, other) -> Interval:
        if isinstance(other, Affine):
            return NotImplemented
        o = _iv(other)
        p = (self.lo * o.lo, self.lo * o.hi, self.hi * o.lo, self.hi * o.hi)
        lo = np.minimum(np.minimum(p[0], p[1]), np.minimum(p[2], p[3]))
        hi = np.maximum(np.maximum(p[0], p[1]), np.maximum(p[2], p[3]))
        return Interval(_down(lo), _up(hi))

    __rmul__ = __mul__

    def reciprocal(self) -> Interval:
        """1/x for intervals that do not contain 0."""
        if np.any((self.lo <= 0) & (self.hi >= 0)):
            raise ZeroDivisionError("interval division by an interval containing 0")
        return Interval(_down(1.0 / self.hi), _up(1.0 / self.lo))

    def __truediv__(self, other) -> Interval:
        if isinstance(other, Affine):
            return NotImplemented
        return self * _iv(other).reciprocal()

    def __rtruediv__(self, other) -> Interval:
        if isinstance(other, Affine):
            return NotImplemented
        return _iv(other) * self.reciprocal()

    def square(self) -> Interval:
        """x², tighter than x·x (one use of x)."""
        a, b = self.lo * self.lo, self.hi * self.hi
        lo = np.where((self.lo <= 0) & (self.hi >= 0), 0.0, np.minimum(a, b))
        return Interval(np.maximum(_down(lo), 0.0), _up(np.maximum(a, b)))

    def sqrt(self) -> Interval:
        """√x for x >= 0."""
        if np.any(self.lo < 0):
            raise ValueError("interval square root of a negative interval")
        return Interval(_down(np.sqrt(self.lo)), _up(np.sqrt(self.hi)))

    def sum(self, axis: int = -1) -> Interval:
        """Σ over one axis, with the bound of floating summation's error."""
        n = self.lo.shape[axis]
        g = (n - 1) * _U * (1 + 1e-10)
        lo = self.lo.sum(axis) - g * np.abs(self.lo).sum(axis)
        hi = self.hi.sum(axis) + g * np.abs(self.hi).sum(axis)
        return Interval(_down(lo), _up(hi))

    def _trig(self, f, df) -> Interval:
        m = self.mid()
        r = self.rad()
        spread = _up(_up(np.abs(df(m)) * r) + _up(0.5 * r * r)) + _TRIG_ABS
        v = f(m)
        return Interval(np.maximum(_down(v - spread), -1.0), np.minimum(_up(v + spread), 1.0))

    def sin(self) -> Interval:
        """sin x [rad]."""
        return self._trig(np.sin, np.cos)

    def cos(self) -> Interval:
        """cos x [rad]."""
        return self._trig(np.cos, np.sin)

    def _increasing(self, f) -> Interval:
        lo, hi = f(self.lo), f(self.hi)
        return Interval(_down(lo - _LIBM * np.abs(lo)), _up(hi + _LIBM * np.abs(hi)))

    def atan(self) -> Interval:
        """atan x [rad]."""
        return self._increasing(np.arctan)

    def asin(self) -> Interval:
        """asin x [rad] for x in [−1, 1]."""
        if np.any(self.lo < -1.0) or np.any(self.hi > 1.0):
            raise ValueError("interval asin outside [-1, 1]")
        return self._increasing(np.arcsin)

    def magnitude(self) -> np.ndarray:
        """max |x| over each interval (a float, exact)."""
        return np.maximum(np.abs(self.lo), np.abs(self.hi))


def _iv(x) -> Interval:
    return x if isinstance(x, Interval) else Interval(x)


class Affine:
    """First-order affine arithmetic over a box of n variables: the set
    {c + Σ_k a_k·ε_k + δ : ε ∈ [−1, 1]ⁿ, |δ| <= e} (c, e of shape S, a of shape (n,) + S).

    The variables' linear dependencies are carried exactly, so an expression that uses a variable
    many times is enclosed to within second order in the box's size (the naive interval
    extension loses first order). Non-linear steps linearise at the centre with a Lagrange
    remainder; every rounding error of the floating-point centre and coefficients is added to e
    (a bound u·(Σ of the magnitudes involved) per operation, u = 2⁻⁵³, with a factor 4), so the
    set is validated."""

    __slots__ = ("c", "a", "e")
    __array_ufunc__ = None

    def __init__(self, c, a, e) -> None:
        self.c, self.a, self.e = c, a, e

    @classmethod
    def variables(cls, X: Interval) -> Affine:
        """The last axis of X (…, n) as the n variables: X_k = mid_k + rad_k·ε_k."""
        n = X.shape[-1]
        c, r = X.mid(), X.rad()
        a = np.zeros((n,) + X.shape)
        for k in range(n):
            a[k, ..., k] = r[..., k]
        return cls(c, a, np.zeros(X.shape))

    @property
    def n(self) -> int:
        """The number of variables."""
        return self.a.shape[0]

    @property
    def shape(self) -> tuple:
        """The arrays' shape."""
        return self.c.shape

    @property
    def ndim(self) -> int:
        """The arrays' number of axes."""
        return self.c.ndim

    def radius(self) -> np.ndarray:
        """Σ|a_k| + e, rounded up."""
        return _up((np.abs(self.a).sum(0) + self.e) * _GROW)

    def interval(self) -> Interval:
        """The enclosing interval."""
        r = self.radius()
        return Interval(_down(self.c - r), _up(self.c + r))

    def _coef(self, ndim: int) -> np.ndarray:
        k = self.c.ndim
        if k == ndim:
            return self.a
        return self.a.reshape((self.n,) + (1,) * (ndim - k) + self.c.shape)

    def __getitem__(self, key) -> Affine:
        key = key if isinstance(key, tuple) else (key,)
        return Affine(self.c[key], self.a[(slice(None),) + key], self.e[key])

    def __setitem__(self, key, value) -> None:
        key = key if isinstance(key, tuple) else (key,)
        value = _affine(value, self.n)
        target = self.c[key].shape
        self.c[key] = value.c
        self.e[key] = value.e
        self.a[(slice(None),) + key] = np.broadcast_to(value._coef(len(target)),
                                                       (self.n,) + target)

    def swapaxes(self, a: int, b: int) -> Affine:
        """Two (negative) axes exchanged."""
        assert a < 0 and b < 0, "negative axes only (the coefficient axis comes first)"
        return Affine(np.swapaxes(self.c, a, b), np.swapaxes(self.a, a, b),
                      np.swapaxes(self.e, a, b))

    def sum(self, axis: int = -1) -> Affine:
        """Σ over one (negative) axis, with the summation's rounding bound."""
        assert axis < 0, "negative axes only (the coefficient axis comes first)"
        m = self.c.shape[axis]
        c, a = self.c.sum(axis), self.a.sum(axis)
        mag = np.abs(self.c).sum(axis) + np.abs(self.a).sum(axis).sum(0)
        return Affine(c, a, _up((self.e.sum(axis) + (m + 2) * _U * mag) * _GROW))

    def __neg__(self) -> Affine:
        return Affine(-self.c, -self.a, self.e)

    def __add__(self, other) -> Affine:
        o = _affine(other, self.n)
        c = self.c + o.c
        nd = c.ndim
        a = self._coef(nd) + o._coef(nd)
        e = self.e + o.e + 2 * _U * (np.abs(c) + np.abs(a).sum(0))
        return Affine(c, a, _up(e * _GROW))

    __radd__ = __add__

    def __sub__(self, other) -> Affine:
        return self + (-_affine(other, self.n))

    def __rsub__(self, other) -> Affine:
        return _affine(other, self.n) + (-self)

    def __mul__(self, other) -> Affine:
        o = _affine(other, self.n)
        c = self.c * o.c
        nd = c.ndim
        xa, ya = self._coef(nd), o._coef(nd)
        p, q = xa * o.c, ya * self.c
        a = p + q
        rx, ry = self.radius(), o.radius()
        e = (np.abs(self.c) * o.e + np.abs(o.c) * self.e + rx * ry
             + 4 * _U * (np.abs(c) + (np.abs(p) + np.abs(q)).sum(0)))
        return Affine(c, a, _up(e * _GROW))

    __rmul__ = __mul__

    def _unary(self, f0, f1, curv) -> Affine:
        """f(c) + f'(c)·(x − c) + [−½·max|f''|·R², …]; ``curv(c, R)`` bounds ½·max|f''|·R²
        on [c − R, c + R], plus the library's error of f(c) and f'(c) (relative 4u,
        absolute 4u)."""
        R = self.radius()
        v, d = f0(self.c), f1(self.c)
        a = self.a * d
        e = (np.abs(d) * self.e + curv(self.c, R)
             + 4 * _U * (np.abs(v) + 1.0 + np.abs(a).sum(0) + R))
        return Affine(v, a, _up(e * _GROW))

    def sin(self) -> Affine:
        """sin x [rad]."""
        return self._unary(np.sin, np.cos,
                           lambda c, R: 0.5 * np.minimum(1.0, np.abs(np.sin(c)) + R) * R * R)

    def cos(self) -> Affine:
        """cos x [rad]."""
        return self._unary(np.cos, lambda c: -np.sin(c),
                           lambda c, R: 0.5 * np.minimum(1.0, np.abs(np.cos(c)) + R) * R * R)

    def _low(self, what: str) -> np.ndarray:
        lo = np.abs(self.c) - self.radius()
        if np.any(lo <= 0) or np.any(np.sign(self.c) == 0):
            raise ZeroDivisionError(f"affine {what} of a set that reaches 0")
        return _down(lo)

    def reciprocal(self) -> Affine:
        """1/x for sets that do not reach 0."""
        lo = self._low("reciprocal")
        return self._unary(lambda c: 1.0 / c, lambda c: -1.0 / (c * c),
                           lambda c, R: R * R / (lo * lo * lo))

    def __truediv__(self, other) -> Affine:
        return self * _affine(other, self.n).reciprocal()

    def __rtruediv__(self, other) -> Affine:
        return _affine(other, self.n) * self.reciprocal()

    def sqrt(self) -> Affine:
        """√x for sets above 0."""
        if np.any(self.c <= 0):
            raise ValueError("affine square root of a set that reaches 0")
        lo = self._low("square root")
        return self._unary(np.sqrt, lambda c: 0.5 / np.sqrt(c),
                           lambda c, R: 0.125 * R * R / (lo * np.sqrt(lo)))

    def square(self) -> Affine:
        """x², its remainder (x − c)² in [0, R²]."""
        R = self.radius()
        c = self.c * self.c
        a = self.a * (2.0 * self.c)
        e = 2 * np.abs(self.c) * self.e + R * R + 4 * _U * (c + np.abs(a).sum(0))
        return Affine(c, a, _up(e * _GROW))


_GROW = 1.0 + 1e-12  # covers the rounding of the error terms themselves


def _affine(x, n: int) -> Affine:
    if isinstance(x, Affine):
        return x
    if isinstance(x, Interval):
        return Affine(x.mid(), np.zeros((n,) + x.shape), x.rad())
    c = np.asarray(x, dtype=float)
    return Affine(c, np.zeros((n,) + c.shape), np.zeros(c.shape))


def _kind(items):
    for x in items:
        if isinstance(x, Affine):
            return x.n
    return None


def stack(items, axis: int = -1):
    """Stack intervals, affine forms or floats along a new axis (negative ``axis``)."""
    n = _kind(items)
    if n is not None:
        assert axis < 0
        fs = [_affine(x, n) for x in items]
        shape = np.broadcast_shapes(*(f.shape for f in fs))
        return Affine(np.stack([np.broadcast_to(f.c, shape) for f in fs], axis),
                      np.stack([np.broadcast_to(f._coef(len(shape)), (n,) + shape)
                                for f in fs], axis),
                      np.stack([np.broadcast_to(f.e, shape) for f in fs], axis))
    items = [_iv(x) for x in items]
    shape = np.broadcast_shapes(*(x.shape for x in items))
    return Interval(np.stack([np.broadcast_to(x.lo, shape) for x in items], axis),
                    np.stack([np.broadcast_to(x.hi, shape) for x in items], axis))


def _broadcast(a: Interval, shape) -> Interval:
    return Interval(np.broadcast_to(a.lo, shape), np.broadcast_to(a.hi, shape))


def concatenate(items, axis: int = -1):
    """Concatenate intervals, affine forms or floats along an existing axis (negative ``axis``)."""
    n = _kind(items)
    if n is not None:
        assert axis < 0
        fs = [_affine(x, n) for x in items]
        return Affine(np.concatenate([f.c for f in fs], axis),
                      np.concatenate([f.a for f in fs], axis),
                      np.concatenate([f.e for f in fs], axis))
    items = [_iv(x) for x in items]
    return Interval(np.concatenate([x.lo for x in items], axis),
                    np.concatenate([x.hi for x in items], axis))


def empty(shape, like=None):
    """An interval (or, ``like`` an affine form, an affine) array to fill with ``[...] =``."""
    if isinstance(like, Affine):
        return Affine(np.zeros(shape), np.zeros((like.n,) + tuple(shape)), np.zeros(shape))
    return Interval(np.zeros(shape), np.zeros(shape))


def matmul(A, B):
    """A @ B for stacks of matrices (..., n, k) @ (..., k, m): intervals, affine forms or floats."""
    if not isinstance(A, (Interval, Affine)):
        if not isinstance(B, (Interval, Affine)):
            return np.asarray(A) @ np.asarray(B)
        return (B[..., None, :, :] * np.asarray(A)[..., :, :, None]).sum(-2)
    return (A[..., :, :, None] * (B[..., None, :, :] if isinstance(B, (Interval, Affine))
                                  else np.asarray(B)[..., None, :, :])).sum(-2)


def matvec(A, x):
    """A @ x for stacks (..., n, k) and (..., k)."""
    if not isinstance(A, (Interval, Affine)):
        return (x[..., None, :] * np.asarray(A)).sum(-1)
    xe = x[..., None, :] if isinstance(x, (Interval, Affine)) else np.asarray(x)[..., None, :]
    return (A * xe).sum(-1)


def dot(a, b):
    """Σ a·b over the last axis."""
    if not isinstance(a, (Interval, Affine)):
        a, b = b, a
    return (a * b).sum(-1)
def norm2_upper(R: np.ndarray) -> np.ndarray:
    """An upper bound of the spectral norm of each (..., n, m) float matrix:
    ‖R‖₂ <= √(‖R‖₁·‖R‖∞), rounded up (R's entries are exact floats)."""
    R = np.abs(np.asarray(R, dtype=float))
    n = max(R.shape[-1], R.shape[-2])
    g = 1 + 4 * n * _U
    one = R.sum(-2).max(-1) * g
    inf = R.sum(-1).max(-1) * g
    return _up(np.sqrt(_up(one * inf)) * (1 + 2 * _U))


def sym_eigenvalues(A) -> Interval:
    """(..., n) ascending enclosures of the eigenvalues of every symmetric matrix in the
    interval matrix (or float matrix) ``A`` (..., n, n).

    With U the eigenvectors LAPACK gives for the midpoint C (symmetrised) and its eigenvalues
    w, every symmetric S in A has UᵀSU = diag(w) + R, R in the interval Uᵀ·A·U − diag(w)
    (computed in this module's arithmetic), so by Weyl λ_k(UᵀSU) ∈ w_k ± ‖R‖₂; and by
    Ostrowski's theorem λ_k(UᵀSU) = θ_k·λ_k(S) with θ_k in [λmin(UᵀU), λmax(UᵀU)] ⊂ 1 ± ‖E‖₂,
    E in the interval UᵀU − I. Both norms by :func:`norm2_upper` of the magnitudes."""
    A = _iv(A)
    C = A.mid()
    C = 0.5 * (C + np.swapaxes(C, -1, -2))
    w, U = np.linalg.eigh(C)
    Ut = np.swapaxes(U, -1, -2)
    n = C.shape[-1]
    eye = np.eye(n)
    R = matmul(matmul(Ut, A), U) - w[..., :, None] * eye
    E = matmul(Interval(Ut), U) - eye
    rho = norm2_upper(R.magnitude())
    eps = norm2_upper(E.magnitude())
    if np.any(eps >= 0.5):
        raise ValueError("sym_eigenvalues: LAPACK's eigenvectors are far from orthogonal")
    mu = Interval(_down(w - rho[..., None]), _up(w + rho[..., None]))
    theta = Interval(_down(1.0 - eps), _up(1.0 + eps))[..., None]
    return mu / theta


def norm2_bound(A) -> np.ndarray:
    """An upper bound of the spectral norm of every matrix in the interval (or float) matrix
    ``A`` (..., n, m): the smaller of √(‖·‖₁‖·‖∞) of its magnitudes and √λmax(AᵀA), AᵀA
    enclosed in interval arithmetic (:func:`sym_eigenvalues`)."""
    A = _iv(A)
    gram = sym_eigenvalues(matmul(A.swapaxes(-1, -2), A)).hi[..., -1]
    return np.minimum(norm2_upper(A.magnitude()), _up(np.sqrt(np.maximum(gram, 0.0))))
