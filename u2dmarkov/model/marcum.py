r"""The Marcum Q-function of order 1, both tails, compiled (numba).

Kept apart from the fading laws (as ``scipy.special`` is apart from ``scipy.stats``):
:mod:`u2dmarkov.model.fading` and the per-cycle kernel :mod:`u2dmarkov.model.link` call the compiled
scalar :func:`_marcum_pair`, which returns ``(Q1, 1 - Q1)`` from **one** evaluation, each
tail to ~1e-14 relative (tested <= 1e-12 against mpmath down to 1e-300).

The point is dispatched on its region of ``(a, b)``:

* ``a = 0`` or ``b = 0``: ``Q1 = exp(-b^2/2)``;
* ``|b - a| > 40``: the small tail is below ``exp(-800)``, i.e. exactly 0.0;
* ``b < 1.5``, ``a < b``: the Poisson-mixture (incomplete-gamma) double series for
  ``1 - Q1`` (Gil, Segura & Temme 2014, eq. 7), positive terms only;
* ``ab >= 20``: the asymptotic expansion for large ``xi = ab`` in incomplete gamma
  functions (GST 2014, §4.1, eqs. 31-40; Temme 1993), all scaled by
  ``exp(-(b-a)^2/2)``; valid uniformly through the transition ``a ~ b``;
* elsewhere (``ab < 20``) the Bessel series (Marcum 1950; GST 2014 eq. 14)
  ``Q1 = exp(-(b-a)^2/2) sum_{k>=0} (a/b)^k ive(k, ab)`` for ``b > a`` and
  ``1 - Q1 = exp(-(a-b)^2/2) sum_{k>=1} (b/a)^k ive(k, ab)`` for ``a >= b``, the
  Bessel ratios by backward recurrence from a start fixed in advance (a Debye-type
  bound tabulated over ``(ab, ln(b/a))``).

The remaining error is dominated by the rounding of ``(b - a)^2/2`` inside
``exp(-(b-a)^2/2)``: about ``(b-a)^2 eps`` relative, 1.5e-13 at ``Q1 ~ 1e-300``.

The scaled Bessel functions ``i0e``, ``i1e`` and ``erfcx`` are compiled here too
(:func:`_bessel_ie`, :func:`_erfcx`), by series and asymptotic expansions without
cancellation.

References
----------
.. [1] J. I. Marcum, "Table of Q functions", RAND Res. Memo. M-339, 1950.
.. [2] A. Gil, J. Segura, N. M. Temme, "Algorithm 939: Computation of the Marcum
   Q-function", ACM TOMS 40(3), 2014 (arXiv:1311.0681).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..util.checks import as_nonneg, broadcast, kernel_input, scalar_out
from ..util.jit import JIT_OPTIONS

__all__ = ["marcum_q1", "marcum_q1_cdf"]

_SQRT2 = math.sqrt(2.0)
_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)
_INV_SQRT_PI = 1.0 / math.sqrt(math.pi)

# Region boundaries of the dispatcher (chosen by measured accuracy/speed, see
# tests/test_fading.py and analysis/bench_fading.py).
_B_SMALL = 1.5        # b below this and a < b: Poisson double series for 1 - Q1
_D_FAR = 40.0         # |b - a| above this: the small tail is < exp(-800) == 0.0
_Z_ASYM = 20.0        # ab at or above this: asymptotic expansion (measured <= 3e-15)
_W_BACK = 8.0         # w above this: Gamma(1/2-n, w) by continued fraction + downward
_D_BACK = math.sqrt(2.0 * _W_BACK)
_CF_DEPTH = 24        # depth of that continued fraction (20 measured enough)
_Z_TINY = 1.0e-30     # ab below this: Bessel sums by their first term
_T_TERMS = 40.0       # ln(1/eps) margin for truncating the Bessel series (e^-40 = 4e-18)
_T_BACK = 22.0        # ln-margin between the last needed term and the backward start
#: Relative size of the last term kept by the series of _i0e (below the double rounding).
_SERIES_EPS = 1e-17
#: erfcx switches from exp(x^2) erfc(x) (x^2 split exactly) to its asymptotic series here:
#: erfc(26) ~ 6e-296 is still a normal double, and 1/(2 x^2) < 7.4e-4 beyond.
_ERFCX_ASYM = 26.0

# Asymptotic expansion: number of terms per band of xi = ab (measured: the n-th term is
# below 1e-17 of the sum from these n on; tests/test_fading.py checks the result).
_ASYM_Z_EDGES = np.array([_Z_ASYM, 30.0, 50.0, 100.0, 300.0, 1000.0, 1.0e4])
_ASYM_TERMS = np.array([24, 16, 13, 10, 8, 6, 5], dtype=np.int64)

# Bucket grid for the number of backward-recurrence steps: exact up to 8, then x 2^(1/4).
_STEP_GRID = np.unique(np.concatenate([np.arange(1, 9),
                                       np.ceil(8.0 * 2.0 ** (np.arange(0, 40) / 4.0))]))
_STEP_GRID = _STEP_GRID.astype(np.int64)
# Lookup of the step count: cells in log2(z) (quarter octaves over [1e-30, 20)) and in
# log2(lambda + 1/64) (half octaves), lambda = ln(1/rho); each cell holds the count at its
# worst corner (largest z, smallest lambda).
_LZ_OFF, _LZ_N, _LL_OFF, _LL_N = 400, 420, 12, 34


def _solve_terms(lam, z, k0, target):
    """Smallest ``s >= k0`` (from above) with ``F(s) - F(k0) >= target``.

    ``F(s) = s ln(1/rho) + s asinh(s/z) - sqrt(s^2 + z^2)`` is the integral of
    ``ln(1/(rho r))`` over the Amos bound ``r_s <= z/(s + sqrt(s^2 + z^2))`` of the Bessel
    ratio ``I_s/I_{s-1}``, so ``rho^N I_N <= e^-T I_0`` at the solution.  Newton from an
    upper bound converges from above, so the index is never too small.
    """
    def f(s):
        return lam * s + s * np.arcsinh(s / z) - np.sqrt(s * s + z * z)
    f0 = f(k0 + 0.0 * z)
    s = k0 + np.minimum(np.sqrt(2.0 * target * z) + target,
                        target / np.maximum(lam, 1e-300))
    for _ in range(3):
        s = s - (f(s) - f0 - target) / (lam + np.arcsinh(s / z))
    return s


def _build_step_table():
    """The backward-recurrence length per ``(z, lambda)`` cell, as steps (int64)."""
    i = np.arange(_LZ_N)[:, None]
    j = np.arange(_LL_N)[None, :]
    z_hi = np.minimum(2.0 ** ((i - _LZ_OFF + 1) / 4.0), 2.0 * _Z_ASYM) + 0.0 * j
    lam_lo = np.maximum(2.0 ** ((j - _LL_OFF) / 2.0) - 1.0 / 64.0, 0.0) + 0.0 * i
    n_need = _solve_terms(lam_lo, z_hi, 0.0, _T_TERMS)
    m_start = _solve_terms(np.zeros_like(z_hi), z_hi, n_need, _T_BACK)
    key = np.searchsorted(_STEP_GRID, np.maximum(np.ceil(m_start), 1.0))
    return _STEP_GRID[np.minimum(key, _STEP_GRID.size - 1)].astype(np.int64)


_STEPS = _build_step_table()


# --------------------------------------------------------------------------- helpers
@njit(**JIT_OPTIONS)
def _bessel_ie(nu, x):
    r"""``exp(-|x|) I_nu(|x|)`` for ``nu`` = 0 or 1: the power series below 20, the
    asymptotic series above.

    ``I_nu(x) = (x/2)^nu sum_k (x^2/4)^k / (k! (k+nu)!)`` (positive terms) and
    ``I_nu(x) ~ e^x / sqrt(2 pi x) sum_k t_k``, ``t_0 = 1``,
    ``t_k = t_{k-1} ((2k-1)^2 - 4 nu^2) / (8 k x)``: for ``nu = 0`` every term is positive,
    for ``nu = 1`` every term after the first negative, so neither cancels; the terms fall
    below 1e-17 of the sum before they turn (at ``k ~ 2x``, ``e^{-2x} < 5e-18``).
    Relative error ~ (number of terms) eps, below 1e-14 (tested against scipy and mpmath).
    """
    x = abs(x)
    if x < 20.0:
        q = 0.25 * x * x
        term = 1.0
        s = 1.0
        k = 1.0
        while term > _SERIES_EPS * s:
            term *= q / (k * (k + nu))
            s += term
            k += 1.0
        return (0.5 * x if nu == 1.0 else 1.0) * s * math.exp(-x)
    inv8x = 0.125 / x
    four_nu2 = 4.0 * nu * nu
    term = 1.0
    s = 1.0
    k = 1.0
    while True:
        term *= ((2.0 * k - 1.0) * (2.0 * k - 1.0) - four_nu2) * inv8x / k
        s += term
        if abs(term) <= _SERIES_EPS * s:
            break
        k += 1.0
    return s * _INV_SQRT_2PI / math.sqrt(x)


@njit(**JIT_OPTIONS)
def _i0e(x):
    """``exp(-|x|) I_0(|x|)`` (:func:`_bessel_ie`)."""
    return _bessel_ie(0.0, x)


@njit(**JIT_OPTIONS)
def _i1e(x):
    """``exp(-|x|) I_1(|x|)`` (:func:`_bessel_ie`)."""
    return _bessel_ie(1.0, x)


@njit(**JIT_OPTIONS)
def _erfcx(x):
    r"""Scaled complementary error function ``exp(x^2) erfc(x)`` for ``x >= 0``.

    Below 26: ``exp(x^2)`` with ``x^2`` split exactly into ``hi + lo`` (Dekker), so the
    only roundings are those of ``exp`` and ``erfc`` (a few ulps); above, the asymptotic
    series ``1/(x sqrt(pi)) sum_n (-1)^n (2n-1)!! / (2x^2)^n``, 8 terms below 1e-17.
    """
    if x < _ERFCX_ASYM:
        hi = x * x
        c = 134217729.0 * x                      # 2^27 + 1: split x into 26-bit halves
        xh = c - (c - x)
        xl = x - xh
        lo = ((xh * xh - hi) + 2.0 * xh * xl) + xl * xl
        return math.exp(hi) * (1.0 + lo) * math.erfc(x)
    u = 0.5 / (x * x)
    term = 1.0
    s = 1.0
    for n in range(1, 9):
        term *= -(2.0 * n - 1.0) * u
        s += term
    return s * _INV_SQRT_PI / x


@njit(**JIT_OPTIONS)
def _cdf_small(a, b):
    r"""``1 - Q1`` for ``0 < a < b < 1.5`` by the Poisson double series.

    With ``x = a^2/2``, ``y = b^2/2`` (GST 2014 eq. 7 with ``Q_{k+1}(y)`` expanded):
    ``1 - Q1 = e^{-x-y} y sum_m (xy)^m / (m! (m+1)!) T_m``,
    ``T_m = sum_{i>=0} y^i (m+1)!/(m+1+i)! = 1 + y T_{m+1}/(m+2)`` (backward, stable).
    All terms are positive; ``xy < 1.27`` so 16 outer and 40 inner terms reach 1e-17.
    """
    x = 0.5 * a * a
    y = 0.5 * b * b
    u = x * y
    n_out, n_in = 16, 40
    ts = np.empty(n_out)
    t = 1.0
    for m in range(n_in, -1, -1):
        t = 1.0 + y * t / (m + 2)
        if m < n_out:
            ts[m] = t
    total = ts[0]
    coef = 1.0
    for m in range(1, n_out):
        coef = coef * u / (m * (m + 1))
        total += coef * ts[m]
    return math.exp(-(x + y)) * y * total


@njit(**JIT_OPTIONS)
def _asym_tail(a, b, xi, d):
    r"""The small tail (``Q1`` for ``b >= a``, else ``1 - Q1``) by the large-``xi`` expansion.

    With ``rho = b/a``, ``w = (b-a)^2/2`` and ``c_n = ((2n-1)!!)^2 / (8^n n!)``:
    ``tail = e^{-w} (Psi_0 +- sum_{n>=1} Psi_n)``, ``Psi_0 = sqrt(rho)/2 erfcx(|b-a|/sqrt 2)``,
    ``Psi_n = c_n/sqrt(8 pi) (rho + (2n+1)/(2n-1)) g_n xi^(1/2-n)``,
    ``g_n = e^w w^(n-1/2) Gamma(1/2-n, w)`` (GST 2014 §4.1, mu = 1).  For ``w <= 8`` the
    ``g_n`` come from the upward recurrence ``g_n = (1 - w g_{n-1})/(n - 1/2)`` (GST eq. 36),
    above from Legendre's continued fraction for ``g_N`` and the downward recurrence
    ``g_{n-1} = (1 - (n - 1/2) g_n)/w``; both measured <= 3e-14 against mpmath.
    """
    band = 0
    while band < _ASYM_Z_EDGES.size - 1 and xi >= _ASYM_Z_EDGES[band + 1]:
        band += 1
    n_terms = _ASYM_TERMS[band]
    rho = b / a
    w = 0.5 * d * d
    ex0 = _erfcx(d / _SQRT2)
    g = np.empty(n_terms)
    if d > _D_BACK:
        t = w + (2.0 * _CF_DEPTH + 0.5 + n_terms)
        for kk in range(_CF_DEPTH, 0, -1):
            t = (w + (2.0 * kk - 1.5 + n_terms)) - (kk * (kk + n_terms - 0.5)) / t
        gb = 1.0 / t
        g[n_terms - 1] = gb
        for m in range(n_terms, 1, -1):
            gb = (1.0 - (m - 0.5) * gb) / w
            g[m - 2] = gb
    else:
        gg = 2.0 * (1.0 - math.sqrt(math.pi * w) * ex0)
        g[0] = gg
        for n in range(2, n_terms + 1):
            gg = (1.0 - w * gg) / (n - 0.5)
            g[n - 1] = gg
    inv_xi = 1.0 / xi
    pw = math.sqrt(inv_xi)
    c = 1.0 / math.sqrt(8.0 * math.pi)
    total = 0.0
    for n in range(1, n_terms + 1):
        c *= (2 * n - 1) ** 2 / (8.0 * n)
        total += c * (rho + (2 * n + 1) / (2 * n - 1)) * g[n - 1] * pw
        pw *= inv_xi
    psi0 = 0.5 * math.sqrt(rho) * ex0
    return math.exp(-w) * (psi0 + total if b >= a else psi0 - total)


@njit(**JIT_OPTIONS)
def _series_tail(a, b, xi, d):
    r"""The small tail by the Bessel series (``xi = ab < 20``).

    ``S0 = sum_{k>=0} rho^k ive(k, xi)`` and ``S1 = S0 - ive(0, xi)`` (``rho = min/max``)
    by the backward recurrence of ``r_k = I_k/I_{k-1}``, ``r_k = xi / (2k + xi r_{k+1})``,
    with Horner accumulation ``H_k = 1 + rho r_k H_{k+1}``: ``S0 = i0e(xi) H_1``,
    ``S1 = i0e(xi) rho r_1 H_2``; started at the tabulated ``m`` with the Amos estimate
    of ``r_{m+1}`` and the geometric tail ``H_{m+1} = 1/(1 - rho r_{m+1})``.
    """
    rho = min(a, b) / max(a, b)
    if xi < _Z_TINY:
        s0, s1 = 1.0 - xi, 0.5 * rho * xi
    else:
        lam = -math.log(max(rho, 1e-300))
        i = min(max(math.floor(4.0 * math.log2(xi)) + _LZ_OFF, 0), _LZ_N - 1)
        j = min(max(math.floor(2.0 * math.log2(lam + 1.0 / 64.0)) + _LL_OFF, 0), _LL_N - 1)
        m = _STEPS[int(i), int(j)]
        k = m + 1.0
        r = xi / (k + math.sqrt(k * k + xi * xi))
        h = 1.0 / (1.0 - rho * r)
        tmp = 0.0
        for kk in range(m, 0, -1):
            r = xi / (2.0 * kk + xi * r)
            tmp = rho * r * h
            h = 1.0 + tmp
        i0 = _i0e(xi)
        s0, s1 = i0 * (1.0 + tmp), i0 * tmp
    return math.exp(-0.5 * d * d) * (s0 if b > a else s1)


@njit(**JIT_OPTIONS)
def _marcum_pair(a, b):
    """``(Q1(a, b), 1 - Q1(a, b))`` for ``a, b >= 0`` (``+inf`` allowed), each tail accurate."""
    if a == 0.0 or b == 0.0:
        y = 0.5 * min(b, 1e3) ** 2                # exp(-5e5) == 0 already
        return math.exp(-y), -math.expm1(-y)
    d = abs(b - a)
    if not d <= _D_FAR:                           # also b = inf or a = inf
        return (0.0, 1.0) if b > a else (1.0, 0.0)
    if b < _B_SMALL and a < b:
        p = _cdf_small(a, b)
        return 1.0 - p, p
    xi = min(a, 1e150) * min(b, 1e150)
    if xi >= _Z_ASYM:
        up = b >= a
        tail = _asym_tail(a, b, xi, d)
    else:
        up = b > a
        tail = _series_tail(a, b, xi, d)
    tail = min(max(tail, 0.0), 1.0)
    return (tail, 1.0 - tail) if up else (1.0 - tail, tail)


@njit(**JIT_OPTIONS)
def _marcum_loop(a, b, q, p):
    """Fill ``q``, ``p`` (flat) with both tails at the flat, equally long ``a``, ``b``."""
    for i in range(a.size):
        q[i], p[i] = _marcum_pair(a[i], b[i])


def _marcum_arrays(a, b):
    a = as_nonneg(a, "a")
    b = as_nonneg(b, "b")
    a, b = broadcast(a, b)
    shape = a.shape
    q = np.empty(shape)
    p = np.empty(shape)
    _marcum_loop(kernel_input(a, -1), kernel_input(b, -1), q.reshape(-1), p.reshape(-1))
    return q, p


# --------------------------------------------------------------------------- public
def marcum_q1(a, b):
    r"""Marcum Q-function of order 1.

    .. math::

        Q_1(a, b) = \int_b^\infty t\, e^{-(t^2 + a^2)/2} I_0(a t)\, dt
                  = P(|X| > b),

    ``X`` complex Gaussian with ``|E X| = a`` and unit variance per component;
    ``Q_1(a, b) = `` ``scipy.stats.ncx2.sf(b**2, 2, a**2)``.  Accurate to ~1e-14
    relative (tested <= 1e-12 against mpmath for ``a <= 50``, ``b <= 60``) down to
    1e-300; below that it underflows gracefully to 0.

    Parameters
    ----------
    a, b : array_like
        Non-centrality and threshold, real, finite, ``>= 0``; broadcast together.

    Returns
    -------
    ndarray or scalar
        ``Q_1(a, b)`` in [0, 1]; a scalar for scalar inputs.

    Raises
    ------
    TypeError
        If ``a`` or ``b`` is not real (complex, bool, str).
    ValueError
        If ``a`` or ``b`` is NaN, infinite or negative.

    See Also
    --------
    marcum_q1_cdf : ``1 - Q_1(a, b)`` computed without cancellation.

    References
    ----------
    Marcum (1950); Gil, Segura & Temme, ACM TOMS 40(3) (2014); the paper's eq. (4).

    Examples
    --------
    >>> from u2dmarkov.model.marcum import marcum_q1
    >>> print(f"{marcum_q1(0.0, 1.0):.15f}")   # exp(-1/2)
    0.606530659712633
    >>> print(f"{marcum_q1(3.0, 40.0):.6e}")   # where scipy's ncx2.sf returns 0.0
    2.093575e-299
    """
    q, _ = _marcum_arrays(a, b)
    return scalar_out(q)


def marcum_q1_cdf(a, b):
    r"""Complement of the Marcum Q-function, ``1 - Q_1(a, b) = P(|X| <= b)``.

    .. math::

        1 - Q_1(a, b) = \int_0^b t\, e^{-(t^2 + a^2)/2} I_0(a t)\, dt,

    computed directly (never as ``1 - Q_1`` where ``Q_1`` is close to 1), so it keeps
    full relative accuracy when tiny (``b << a`` or ``b -> 0``).

    Parameters
    ----------
    a, b : array_like
        Real, finite, ``>= 0``; broadcast together.

    Returns
    -------
    ndarray or scalar
        ``1 - Q_1(a, b)`` in [0, 1].

    Raises
    ------
    TypeError, ValueError
        As :func:`marcum_q1`.

    References
    ----------
    Gil, Segura & Temme, ACM TOMS 40(3) (2014), eqs. (7), (14), (39).

    Examples
    --------
    >>> from u2dmarkov.model.marcum import marcum_q1_cdf
    >>> print(f"{marcum_q1_cdf(20.0, 1.0):.6e}")   # 1 - Q1 rounds to 0.0
    1.868067e-81
    """
    _, p = _marcum_arrays(a, b)
    return scalar_out(p)
