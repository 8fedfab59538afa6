"""Small-scale fading: Marcum Q1, Rice / Rayleigh laws in both conventions, rate densities.

Conventions (``DESIGN.md`` §1, "Fading convention"):

* ``fading="paper"`` -- the paper's eq. (4): the fading variable ``zeta`` is an
  *amplitude*; LoS is Rice with ``Omega = E[zeta^2] = 1``,
  ``P(zeta > x) = Q1(sqrt(2K), x sqrt(2(K+1)))``; NLoS is Rayleigh with sigma = 1
  (mean power 2), ``P(zeta > x) = exp(-x^2/2)``.
* ``fading="power"`` -- ``zeta = |h|^2`` with ``E|h|^2 = 1``:
  ``P(zeta > x) = Q1(sqrt(2K), sqrt(2(K+1) x))`` (LoS) and ``exp(-x)`` (NLoS).

The Marcum Q-function of order 1 is computed to ~1e-14 relative accuracy in both
tails (``Q1`` and ``1 - Q1`` separately; <= 2e-13 measured down to 1e-300) by
dispatching every point on its region of ``(a, b)``:

* ``a = 0`` or ``b = 0``: ``Q1 = exp(-b^2/2)``;
* ``|b - a| > 40``: the small tail is below ``exp(-800)``, i.e. exactly 0.0;
* ``b < 1.5``, ``a < b``: the Poisson-mixture (incomplete-gamma) double series for
  ``1 - Q1`` (Gil, Segura & Temme 2014, eq. 7), positive terms only;
* ``ab >= 20``: the asymptotic expansion for large ``xi = ab`` in incomplete gamma
  functions (Gil, Segura & Temme 2014, §4.1, eqs. 31-40; Temme 1993), all scaled by
  ``exp(-(b-a)^2/2)``; valid uniformly through the transition ``a ~ b``;
* elsewhere (``ab < 20``) the Bessel series (Marcum 1950; GST 2014 eq. 14)
  ``Q1 = exp(-(b-a)^2/2) sum_{k>=0} (a/b)^k ive(k, ab)`` for ``b > a`` and
  ``1 - Q1 = exp(-(a-b)^2/2) sum_{k>=1} (b/a)^k ive(k, ab)`` for ``a >= b``, the
  Bessel ratios by backward recurrence, the number of terms fixed per point in
  advance from a Debye-type bound, points grouped by that number.

The remaining error is dominated by the rounding of ``(b - a)^2/2`` inside
``exp(-(b-a)^2/2)``: about ``(b-a)^2 eps`` relative, 1.5e-13 at ``Q1 ~ 1e-300``.
Whole arrays are processed region by region (no Python loop per point).

References
----------
.. [1] J. I. Marcum, "Table of Q functions", RAND Res. Memo. M-339, 1950.
.. [2] A. Gil, J. Segura, N. M. Temme, "Algorithm 939: Computation of the Marcum
   Q-function", ACM TOMS 40(3), 2014 (arXiv:1311.0681).
.. [3] 3GPP TR 36.777 v15.0.0, Annex B (Rician factor of the UAV air-to-ground link).
"""
from __future__ import annotations

import functools
import math

import numpy as np
from scipy import special as sc

from ._validate import scalar_out

__all__ = ["marcum_q1", "marcum_q1_cdf",
           "rice_sf", "rice_cdf", "rice_pdf",
           "rayleigh_sf", "rayleigh_cdf", "rayleigh_pdf",
           "rate_pdf_los", "rate_pdf_nlos", "FADING_CONVENTIONS"]

FADING_CONVENTIONS = ("paper", "power")

_LN2 = math.log(2.0)
_SQRT2 = math.sqrt(2.0)

# Region boundaries of the Marcum Q1 dispatcher (chosen by measured accuracy/speed,
# see tests/test_fading.py and analysis/bench_fading.py).
_B_SMALL = 1.5        # b below this and a < b: Poisson double series for 1 - Q1
_D_FAR = 40.0         # |b - a| above this: the small tail is < exp(-800) == 0.0
_Z_ASYM = 20.0        # ab at or above this: asymptotic expansion (measured <= 3e-15)
_W_BACK = 8.0         # w above this: Gamma(1/2-n, w) by continued fraction + downward
_D_BACK = math.sqrt(2.0 * _W_BACK)
_CF_DEPTH = 24        # depth of that continued fraction (20 measured enough)
_Z_TINY = 1.0e-30     # ab below this: Bessel sums by their first term
_T_TERMS = 40.0       # ln(1/eps) margin for truncating the Bessel series (e^-40 = 4e-18)
_T_BACK = 22.0        # ln-margin between the last needed term and the backward start


# --------------------------------------------------------------------------- validation

def _as_real(x, name, *, allow_inf=False):
    """Float array of real values >= 0, finite (or +inf when ``allow_inf``)."""
    if type(x) is float or type(x) is int:     # fast path for plain scalars
        if x >= 0 and (math.isfinite(x) or (allow_inf and x == math.inf)):
            return np.asarray(x, dtype=float)
    if np.iscomplexobj(x):
        raise ValueError(f"{name} must be real, got complex {x!r}")
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be array-like of real numbers, got {x!r}") from exc
    ok = (arr >= 0) & (np.isfinite(arr) | (allow_inf & (arr == np.inf)))
    if not ok.all():
        bad = arr[~ok].flat[0]
        allowed = ">= 0 (finite or +inf)" if allow_inf else "finite and >= 0"
        raise ValueError(f"{name} must be {allowed}, got {bad!r}")
    return arr


def _as_positive(x, name):
    arr = _as_real(x, name)
    if not (arr > 0).all():
        raise ValueError(f"{name} must be finite and > 0, got {arr[~(arr > 0)].flat[0]!r}")
    return arr


def _as_rate(y, name="y"):
    if np.iscomplexobj(y):
        raise ValueError(f"{name} must be real, got complex {y!r}")
    try:
        arr = np.asarray(y, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be array-like of real numbers, got {y!r}") from exc
    if np.isnan(arr).any():
        raise ValueError(f"{name} must not be NaN, got {y!r}")
    return arr


def _check_fading(fading):
    if not isinstance(fading, str) or fading not in FADING_CONVENTIONS:
        raise ValueError(f"fading must be one of {FADING_CONVENTIONS}, got {fading!r}")
    return fading


# --------------------------------------------------------------------------- Marcum Q1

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
    ValueError
        If ``a`` or ``b`` is complex, NaN, infinite or negative.

    See Also
    --------
    marcum_q1_cdf : ``1 - Q_1(a, b)`` computed without cancellation.

    References
    ----------
    Marcum (1950); Gil, Segura & Temme, ACM TOMS 40(3) (2014); the paper's eq. (4).

    Examples
    --------
    >>> from u2dmarkov.fading import marcum_q1
    >>> print(f"{marcum_q1(0.0, 1.0):.15f}")   # exp(-1/2)
    0.606530659712633
    >>> print(f"{marcum_q1(3.0, 40.0):.6e}")   # where scipy's ncx2.sf returns 0.0
    2.093575e-299
    """
    a, b = _marcum_args(a, b)
    q, _ = _marcum(a, b)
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
    ValueError
        If ``a`` or ``b`` is complex, NaN, infinite or negative.

    References
    ----------
    Gil, Segura & Temme, ACM TOMS 40(3) (2014), eqs. (7), (14), (39).

    Examples
    --------
    >>> from u2dmarkov.fading import marcum_q1_cdf
    >>> print(f"{marcum_q1_cdf(20.0, 1.0):.6e}")   # 1 - Q1 rounds to 0.0
    1.868067e-81
    """
    a, b = _marcum_args(a, b)
    _, p = _marcum(a, b)
    return scalar_out(p)


def _marcum_args(a, b):
    a = _as_real(a, "a")
    b = _as_real(b, "b")
    return np.broadcast_arrays(a, b)


def _marcum(a, b):
    """``(Q1, 1 - Q1)`` for validated, broadcast float arrays ``a``, ``b``.

    Every point gets a region key; one stable sort by key makes each region a
    contiguous slice, so each kernel runs on views and the results are scattered back
    once.
    """
    shape = a.shape
    a = a.ravel()
    b = b.ravel()
    if a.size <= _FEW:
        # a handful of points (scalar calls, e.g. inside quad): same algorithms on
        # Python floats, ~50x cheaper than the array machinery's fixed cost.
        qp = [_marcum_scalar(float(x), float(y)) for x, y in zip(a, b)]
        q = np.array([v[0] for v in qp], dtype=float).reshape(shape)
        p = np.array([v[1] for v in qp], dtype=float).reshape(shape)
        return q, p
    d = np.abs(b - a)
    z = _xi(a, b)
    # asymptotic bands 1..7 of xi (0: the Bessel series), backward flag for w > 8
    band = np.searchsorted(_ASYM_Z_EDGES, z, side="right").astype(np.int8)
    key = np.where(band == 0, _K_SERIES, (_K_ASYM - 2) + 2 * band + (d > _D_BACK))
    key = key.astype(np.int8)
    key[(b < _B_SMALL) & (a < b)] = _K_SMALL
    key[d > _D_FAR] = _K_FAR
    key[(a == 0.0) | (b == 0.0)] = _K_TRIVIAL

    order = np.argsort(key, kind="stable")
    ks = key.take(order)
    a_s, b_s = a.take(order), b.take(order)
    q_s = np.empty_like(a_s)
    p_s = np.empty_like(a_s)
    cuts = np.flatnonzero(np.diff(ks)) + 1
    for lo, hi in zip(np.concatenate([[0], cuts]), np.concatenate([cuts, [ks.size]])):
        if hi <= lo:
            continue
        k = int(ks[lo])
        sl = slice(lo, hi)
        if k == _K_TRIVIAL:
            bb = np.minimum(b_s[sl], 1e3)                  # exp(-5e5) == 0 already
            y = 0.5 * bb * bb
            q_s[sl] = np.exp(-y)
            p_s[sl] = -np.expm1(-y)
        elif k == _K_FAR:
            up = b_s[sl] > a_s[sl]
            q_s[sl] = np.where(up, 0.0, 1.0)
            p_s[sl] = np.where(up, 1.0, 0.0)
        elif k == _K_SMALL:
            pp = _cdf_small(a_s[sl], b_s[sl])
            p_s[sl] = pp
            q_s[sl] = 1.0 - pp
        elif k == _K_SERIES:
            q_s[sl], p_s[sl] = _q1_series(a_s[sl], b_s[sl])
        else:
            group = (k - _K_ASYM) // 2
            q_s[sl], p_s[sl] = _q1_asymptotic(a_s[sl], b_s[sl],
                                              n_terms=_ASYM_TERMS[group],
                                              backward=bool((k - _K_ASYM) % 2))
    np.clip(q_s, 0.0, 1.0, out=q_s)
    np.clip(p_s, 0.0, 1.0, out=p_s)
    q = np.empty_like(q_s)
    p = np.empty_like(p_s)
    q[order] = q_s
    p[order] = p_s
    return q.reshape(shape), p.reshape(shape)


_FEW = 4   # up to this many points go through _marcum_scalar


def _marcum_scalar(a, b):
    """``(Q1, 1 - Q1)`` for one point: the kernels below, transcribed to floats."""
    if a == 0.0 or b == 0.0:
        y = 0.5 * min(b, 1e3) ** 2
        return math.exp(-y), -math.expm1(-y)
    d = abs(b - a)
    if d > _D_FAR:
        return (0.0, 1.0) if b > a else (1.0, 0.0)
    if b < _B_SMALL and a < b:
        p = float(_cdf_small(np.array([a]), np.array([b]))[0])
        return 1.0 - p, p
    xi = min(a, 1e150) * min(b, 1e150)
    up_q = b >= a
    if xi >= _Z_ASYM:
        band = int(np.searchsorted(_ASYM_Z_EDGES, xi, side="right")) - 1
        n_terms = _ASYM_TERMS[band]
        rho = b / a
        w = 0.5 * d * d
        ex0 = float(sc.erfcx(d / _SQRT2))
        if d > _D_BACK:
            g = [0.0] * n_terms
            t = w + (2.0 * _CF_DEPTH + 0.5 + n_terms)
            for kk in range(_CF_DEPTH, 0, -1):
                t = (w + (2.0 * kk - 1.5 + n_terms)) - (kk * (kk + n_terms - 0.5)) / t
            gb = 1.0 / t
            g[n_terms - 1] = gb
            for m in range(n_terms, 1, -1):
                gb = (1.0 - (m - 0.5) * gb) / w
                g[m - 2] = gb
        else:
            g = [2.0 * (1.0 - math.sqrt(math.pi * w) * ex0)]
            for n in range(2, n_terms + 1):
                g.append((1.0 - w * g[-1]) / (n - 0.5))
        inv_xi = 1.0 / xi
        pw = math.sqrt(inv_xi)
        c = 1.0 / math.sqrt(8.0 * math.pi)
        total = 0.0
        for n in range(1, n_terms + 1):
            c *= (2 * n - 1) ** 2 / (8.0 * n)
            total += c * (rho + (2 * n + 1) / (2 * n - 1)) * g[n - 1] * pw
            pw *= inv_xi
        psi0 = 0.5 * math.sqrt(rho) * ex0
        tail = math.exp(-w) * (psi0 + total if up_q else psi0 - total)
    else:
        up_q = b > a
        rho = min(a, b) / max(a, b)
        if xi < _Z_TINY:
            s0, s1 = 1.0 - xi, 0.5 * rho * xi
        else:
            m = int(_STEP_GRID[_step_key(np.array([rho]), np.array([xi]))[0]])
            k = m + 1.0
            r = xi / (k + math.sqrt(k * k + xi * xi))
            h = 1.0 / (1.0 - rho * r)
            tmp = 0.0
            for k in range(m, 0, -1):
                r = xi / (2.0 * k + xi * r)
                tmp = rho * r * h
                h = 1.0 + tmp
            i0 = float(sc.i0e(xi))
            s0, s1 = i0 * (1.0 + tmp), i0 * tmp
        tail = math.exp(-0.5 * d * d) * (s0 if up_q else s1)
    tail = min(max(tail, 0.0), 1.0)
    return (tail, 1.0 - tail) if up_q else (1.0 - tail, tail)


# Region keys of the dispatcher (sorted order is irrelevant, only distinctness).
_K_TRIVIAL, _K_FAR, _K_SMALL, _K_SERIES, _K_ASYM = 0, 1, 2, 3, 4
# Asymptotic expansion: number of terms per band of xi = ab (measured: the n-th term
# is below 1e-17 of the sum from these n on, tests/test_fading.py checks the result).
_ASYM_Z_EDGES = np.array([_Z_ASYM, 30.0, 50.0, 100.0, 300.0, 1000.0, 1.0e4])
_ASYM_TERMS = (24, 16, 13, 10, 8, 6, 5)


def _cdf_small(a, b):
    r"""``1 - Q1`` for ``0 < a < b < 1.5`` by the Poisson double series.

    With ``x = a^2/2``, ``y = b^2/2`` (GST 2014 eq. 7 with ``Q_{k+1}(y)`` expanded):
    ``1 - Q1 = e^{-x-y} sum_{m>=0} x^m/m! sum_{j>m} y^j/j!
             = e^{-x-y} y sum_m (xy)^m / (m! (m+1)!) T_m``,
    ``T_m = sum_{i>=0} y^i (m+1)!/(m+1+i)! = 1 + y T_{m+1}/(m+2)`` (backward, stable).
    All terms are positive; ``xy < 1.27`` so 16 outer and 40 inner terms reach 1e-17.
    """
    x = 0.5 * a * a
    y = 0.5 * b * b
    u = x * y
    n_out, n_in = 16, 40
    t = np.ones_like(y)
    ts = [None] * n_out
    for m in range(n_in, -1, -1):
        t = 1.0 + y * t / (m + 2)
        if m < n_out:
            ts[m] = t
    total = ts[0].copy()
    coef = np.ones_like(u)
    for m in range(1, n_out):
        coef = coef * u / (m * (m + 1))
        total += coef * ts[m]
    return np.exp(-(x + y)) * y * total


def _xi(a, b):
    """``ab``, capped at 1e300 so that it never overflows (only its size matters)."""
    return np.minimum(a, 1e150) * np.minimum(b, 1e150)


def _q1_asymptotic(a, b, n_terms, backward):
    r"""``(Q1, 1 - Q1)`` by the large-``xi = ab`` expansion (GST 2014 §4.1, mu = 1).

    With ``rho = b/a``, ``w = (b-a)^2/2`` and ``c_n = ((2n-1)!!)^2 / (8^n n!)``:

    ``Q1 = Psi_0 + sum_{n>=1} Psi_n`` (``b >= a``), ``1 - Q1 = Psi_0 - sum Psi_n``
    (``a > b``), ``Psi_0 = sqrt(rho)/2 erfc(|b-a|/sqrt 2)``,
    ``Psi_n = c_n/sqrt(8 pi) (rho + (2n+1)/(2n-1)) phi_n xi^(1/2-n)``,
    ``phi_n = w^(n-1/2) Gamma(1/2-n, w)``.  The series is asymptotic; its terms fall
    like ``n!/(2 xi)^n``, so ``xi >= 20`` with 24 terms reaches 1e-16.  Everything is
    carried scaled by ``e^-w`` (``g_n = e^w phi_n``, ``erfcx``) so nothing underflows
    before the last product.  ``backward`` selects the evaluation of ``g_n`` for
    ``w > _W_BACK`` (see :func:`_asym_g`).
    """
    xi = _xi(a, b)
    d = np.abs(b - a)
    rho = b / a
    w = 0.5 * d * d
    ex0 = sc.erfcx(d / _SQRT2)                # e^w erfc(sqrt w)
    g = _asym_g(w, ex0, n_terms, backward)
    inv_xi = 1.0 / xi
    pw = np.sqrt(inv_xi)                      # xi^(1/2 - n) at n = 1
    c = 1.0 / math.sqrt(8.0 * math.pi)
    total = np.zeros_like(xi)
    tmp = np.empty_like(xi)
    for n in range(1, n_terms + 1):
        c *= (2 * n - 1) ** 2 / (8.0 * n)
        np.add(rho, (2 * n + 1) / (2 * n - 1), out=tmp)
        tmp *= g[n - 1]
        tmp *= pw
        tmp *= c
        total += tmp
        if n < n_terms:
            pw *= inv_xi
    up = b >= a
    psi0 = 0.5 * np.sqrt(rho) * ex0
    small_tail = np.exp(-w) * np.where(up, psi0 + total, psi0 - total)
    q = np.where(up, small_tail, 1.0 - small_tail)
    p = np.where(up, 1.0 - small_tail, small_tail)
    return q, p


def _asym_g(w, ex0, n_terms, backward):
    r"""``g_n = e^w w^(n-1/2) Gamma(1/2-n, w)`` for ``n = 1..n_terms`` (list of arrays).

    ``backward=False`` (``w <= 8``): the upward recurrence
    ``g_n = (1 - w g_{n-1})/(n - 1/2)`` from ``w g_0 = sqrt(pi w) erfcx(sqrt w)``
    (GST eq. 36; it amplifies errors by about ``w^n / Gamma(n + 1/2)``, harmless for
    small ``w``).  ``backward=True`` (``w > 8``): ``g_N`` from Legendre's continued
    fraction ``Gamma(s, w) = e^-w w^s / (w + 1 - s - 1(1-s)/(w + 3 - s - 2(2-s)/...))``
    and the downward recurrence ``g_{n-1} = (1 - (n - 1/2) g_n)/w`` (stable for
    ``n < w``, mildly amplifying above).  Both measured <= 3e-14 against mpmath.
    """
    g = [None] * n_terms
    if not backward:
        gg = 2.0 * (1.0 - np.sqrt(np.pi * w) * ex0)
        g[0] = gg
        for n in range(2, n_terms + 1):
            gg = (1.0 - w * gg) / (n - 0.5)
            g[n - 1] = gg
        return g
    n = n_terms
    t = w + (2.0 * _CF_DEPTH + 0.5 + n)
    for kk in range(_CF_DEPTH, 0, -1):
        t = (w + (2.0 * kk - 1.5 + n)) - (kk * (kk + n - 0.5)) / t
    gb = 1.0 / t
    g[n - 1] = gb
    for m in range(n, 1, -1):
        gb = (1.0 - (m - 0.5) * gb) / w
        g[m - 2] = gb
    return g


def _q1_series(a, b):
    """``(Q1, 1 - Q1)`` by the Bessel series on the side where it is a small tail."""
    z = a * b
    d = np.abs(b - a)
    up = b > a
    rho = np.minimum(a, b) / np.maximum(a, b)
    s0, s1 = _bessel_sums(rho, z)
    tail = np.exp(-0.5 * d * d) * np.where(up, s0, s1)
    q = np.where(up, tail, 1.0 - tail)
    p = np.where(up, 1.0 - tail, tail)
    return q, p


# Bucket grid for the number of recurrence steps: exact up to 8, then x 2^(1/4).
_STEP_GRID = np.unique(np.concatenate([np.arange(1, 9),
                                       np.ceil(8.0 * 2.0 ** (np.arange(0, 40) / 4.0))]))


def _bessel_sums(rho, z):
    r"""``S0 = sum_{k>=0} rho^k ive(k, z)`` and ``S1 = S0 - ive(0, z)`` for ``rho <= 1``.

    The truncation index ``N`` solves ``F(N) - F(0) = T`` with
    ``F(s) = s ln(1/rho) + s asinh(s/z) - sqrt(s^2 + z^2)``, the integral of
    ``ln(1/(rho r))`` over the Amos bound ``r_s <= z/(s + sqrt(s^2 + z^2))`` of the
    Bessel ratio ``I_s/I_{s-1}``: ``rho^N I_N <= e^-T I_0``.  The backward recurrence
    starts where ``I_M/I_N <= e^-T_back``.  Newton from an upper bound converges
    from above, so neither index is too small.  Points are grouped by step count.
    """
    s0 = np.empty_like(z)
    s1 = np.empty_like(z)
    tiny = z < _Z_TINY
    if tiny.any():
        zt = z[tiny]
        s0[tiny] = 1.0 - zt
        # rho * ive(1, z) ~ rho z/2 = min(a, b)^2 / 2
        s1[tiny] = 0.5 * rho[tiny] * zt
    idx = np.flatnonzero(~tiny)
    if idx.size == 0:
        return s0, s1
    r, zz = rho[idx], z[idx]
    key = _step_key(r, zz)
    order = np.argsort(key, kind="stable")
    keys_sorted = key[order]
    cuts = np.flatnonzero(np.diff(keys_sorted)) + 1
    r_s, z_s = r[order], zz[order]
    out0 = np.empty_like(z_s)
    out1 = np.empty_like(z_s)
    for lo, hi in zip(np.concatenate([[0], cuts]), np.concatenate([cuts, [keys_sorted.size]])):
        n = int(_STEP_GRID[keys_sorted[lo]])
        out0[lo:hi], out1[lo:hi] = _backward_sums(r_s[lo:hi], z_s[lo:hi], n)
    res0 = np.empty_like(out0)
    res1 = np.empty_like(out1)
    res0[order] = out0
    res1[order] = out1
    s0[idx] = res0
    s1[idx] = res1
    return s0, s1


# Lookup of the step count: cells in log2(z) (quarter octaves over [1e-30, 20)) and
# in log2(lambda + 1/64) (half octaves), lambda = ln(1/rho); each cell holds the count
# at its worst corner (largest z, smallest lambda), as an index into _STEP_GRID.
_LZ_OFF, _LZ_N, _LL_OFF, _LL_N = 400, 420, 12, 34


@functools.cache
def _step_table():
    i = np.arange(_LZ_N)[:, None]
    j = np.arange(_LL_N)[None, :]
    z_hi = np.minimum(2.0 ** ((i - _LZ_OFF + 1) / 4.0), 2.0 * _Z_ASYM) + 0.0 * j
    lam_lo = np.maximum(2.0 ** ((j - _LL_OFF) / 2.0) - 1.0 / 64.0, 0.0) + 0.0 * i
    n_need = _solve_terms(lam_lo, z_hi, 0.0, _T_TERMS)
    m_start = _solve_terms(np.zeros_like(z_hi), z_hi, n_need, _T_BACK)
    key = np.searchsorted(_STEP_GRID, np.maximum(np.ceil(m_start), 1.0))
    return np.minimum(key, _STEP_GRID.size - 1).astype(np.int16)


def _step_key(rho, z):
    """Index into _STEP_GRID of the backward-recurrence length for ``z < 20``."""
    lam = -np.log(np.maximum(rho, 1e-300))
    i = np.clip(np.floor(4.0 * np.log2(z)) + _LZ_OFF, 0, _LZ_N - 1).astype(np.intp)
    j = np.clip(np.floor(2.0 * np.log2(lam + 1.0 / 64.0)) + _LL_OFF, 0, _LL_N - 1).astype(np.intp)
    return _step_table()[i, j]


def _solve_terms(lam, z, k0, target):
    """Smallest ``s >= k0`` (from above) with ``F(s) - F(k0) >= target`` (see above)."""
    def f(s):
        return lam * s + s * np.arcsinh(s / z) - np.sqrt(s * s + z * z)
    f0 = f(k0 + 0.0 * z)
    s = k0 + np.minimum(np.sqrt(2.0 * target * z) + target,
                        target / np.maximum(lam, 1e-300))
    for _ in range(3):
        s = s - (f(s) - f0 - target) / (lam + np.arcsinh(s / z))
    return s


def _backward_sums(rho, z, m):
    r"""``(S0, S1)`` by the backward recurrence of ``r_k = I_k/I_{k-1}`` from ``k = m``.

    ``r_k = z / (2k + z r_{k+1})`` (stable downwards), Horner accumulation
    ``H_k = 1 + rho r_k H_{k+1}`` so that ``S0 = ive(0, z) H_1`` and
    ``S1 = ive(0, z) rho r_1 H_2``.  Started with the Amos estimate of ``r_{m+1}``
    and the geometric tail ``H_{m+1} = 1/(1 - rho r_{m+1})``.
    """
    k = m + 1.0
    r = z / (k + np.sqrt(k * k + z * z))
    h = 1.0 / (1.0 - rho * r)
    tmp = np.empty_like(z)
    for k in range(m, 0, -1):
        np.multiply(z, r, out=r)
        r += 2.0 * k
        np.divide(z, r, out=r)
        np.multiply(r, h, out=tmp)
        tmp *= rho
        if k > 1:
            np.add(tmp, 1.0, out=h)
    i0 = sc.i0e(z)
    return i0 * (1.0 + tmp), i0 * tmp


# --------------------------------------------------------------------------- fading laws

def _rice_ab(x, k, fading):
    """Marcum arguments ``(a, b)`` of the Rice law at threshold ``x``."""
    a = np.sqrt(2.0 * k)
    if fading == "paper":
        b = x * np.sqrt(2.0 * (k + 1.0))
    else:
        b = np.sqrt(2.0 * (k + 1.0) * x)
    return np.broadcast_arrays(a, b)


def _rice_common(x, k, fading):
    fading = _check_fading(fading)
    x = _as_real(x, "x", allow_inf=True)
    k = _as_real(k, "k")
    x, k = np.broadcast_arrays(x, k)
    inf = np.isinf(x)
    xf = np.where(inf, 0.0, x)
    a, b = _rice_ab(xf, k, fading)
    q, p = _marcum(a, b)
    # K = 0: the Rayleigh law of the same mean power, bit for bit (a = 0 branch of Q1
    # up to the rounding of b^2/2 = (K+1) x^2 or (K+1) x).
    ray = k == 0.0
    if ray.any():
        y = (xf * xf if fading == "paper" else xf)[ray]
        q[ray] = np.exp(-y)
        p[ray] = -np.expm1(-y)
    return np.where(inf, 0.0, q), np.where(inf, 1.0, p)


def rice_sf(x, k, fading="paper"):
    r"""Survival function ``P(zeta > x)`` of the LoS (Rician) fading variable.

    .. math::

        \text{paper:}\quad P(\zeta > x) = Q_1\!\left(\sqrt{2K},\, x\sqrt{2(K+1)}\right),
        \qquad
        \text{power:}\quad P(\zeta > x) = Q_1\!\left(\sqrt{2K},\, \sqrt{2(K+1)x}\right).

    ``paper``: ``zeta`` is a Rice amplitude with ``Omega = 1`` (the paper's eq. (4),
    ``1 - F_ri``); ``power``: ``zeta = |h|^2`` with ``E|h|^2 = 1``.  ``K = 0`` is the
    Rayleigh law of the same mean power.

    Parameters
    ----------
    x : array_like
        Threshold on ``zeta``, ``>= 0``; ``+inf`` is allowed and gives 0.
    k : array_like
        Linear Rician factor ``K >= 0`` (finite); broadcast with ``x``.
    fading : {"paper", "power"}
        Convention, see the module docstring.

    Returns
    -------
    ndarray or scalar
        ``P(zeta > x)`` in [0, 1].

    Raises
    ------
    ValueError
        Negative / NaN ``x``, negative / non-finite ``k``, unknown ``fading``.

    References
    ----------
    Paper eq. (4); 3GPP TR 36.777 Annex B; Marcum (1950).

    Examples
    --------
    >>> from u2dmarkov.fading import rice_sf
    >>> print(f"{rice_sf(0.5, 10 ** 1.5):.12f}")   # K = 15 dB, half the mean amplitude
    0.999968464801
    >>> print(f"{rice_sf(1.0, 0.0, fading='power'):.15f}")   # exp(-1)
    0.367879441171442
    """
    q, _ = _rice_common(x, k, fading)
    return scalar_out(q)


def rice_cdf(x, k, fading="paper"):
    r"""CDF ``P(zeta <= x) = 1 - rice_sf`` of the LoS fading, accurate when tiny.

    .. math::

        F_{ri}(x) = 1 - Q_1\!\left(\sqrt{2K},\, x\sqrt{2(K+1)}\right) \;\text{(paper)},
        \qquad 1 - Q_1\!\left(\sqrt{2K},\, \sqrt{2(K+1)x}\right) \;\text{(power)},

    evaluated by :func:`marcum_q1_cdf` (no cancellation).

    Parameters
    ----------
    x, k, fading
        As in :func:`rice_sf`.

    Returns
    -------
    ndarray or scalar

    References
    ----------
    Paper eq. (4).

    Examples
    --------
    >>> from u2dmarkov.fading import rice_cdf
    >>> print(f"{rice_cdf(0.5, 10 ** 1.5):.6e}")
    3.153520e-05
    """
    _, p = _rice_common(x, k, fading)
    return scalar_out(p)


def rice_pdf(x, k, fading="paper"):
    r"""Density of the LoS (Rician) fading variable.

    .. math::

        \text{paper:}\quad f(x) = 2(K+1)\,x\, e^{-(K+1)x^2 - K}\,
            I_0\!\left(2\sqrt{K(K+1)}\,x\right),
        \qquad
        \text{power:}\quad f(x) = (K+1)\, e^{-K-(K+1)x}\,
            I_0\!\left(2\sqrt{K(K+1)x}\right),

    computed as ``i0e(.) * exp(-(sqrt(K+1) x - sqrt K)^2)`` (paper) and
    ``i0e(.) * exp(-(sqrt((K+1) x) - sqrt K)^2)`` (power): no overflow for large ``K``
    or ``x``.

    Parameters
    ----------
    x, k, fading
        As in :func:`rice_sf` (the density at ``x = +inf`` is 0).

    Returns
    -------
    ndarray or scalar

    References
    ----------
    Paper, proof of Proposition 1 (Rice density, ``Omega = 1``).

    Examples
    --------
    >>> from u2dmarkov.fading import rice_pdf
    >>> print(f"{rice_pdf(1.0, 0.0):.15f}")   # 2 exp(-1): Rayleigh with Omega = 1
    0.735758882342885
    """
    fading = _check_fading(fading)
    x = _as_real(x, "x", allow_inf=True)
    k = _as_real(k, "k")
    x, k = np.broadcast_arrays(x, k)
    inf = np.isinf(x)
    xf = np.where(inf, 0.0, x)
    out = np.where(inf, 0.0, _rice_pdf_kernel(xf, k, fading))
    return scalar_out(out)


def _rice_pdf_kernel(x, k, fading):
    sk = np.sqrt(k)
    sk1 = np.sqrt(k + 1.0)
    if fading == "paper":
        t = sk1 * x - sk
        return 2.0 * (k + 1.0) * x * np.exp(-t * t) * sc.i0e(2.0 * sk * sk1 * x)
    sx = np.sqrt(x)
    t = sk1 * sx - sk
    expo = np.where(k == 0.0, x, t * t)        # K = 0: exactly exp(-x)
    return (k + 1.0) * np.exp(-expo) * sc.i0e(2.0 * sk * sk1 * sx)


def rayleigh_sf(x, fading="paper"):
    r"""Survival function of the NLoS (Rayleigh) fading variable.

    .. math::

        \text{paper:}\quad P(\zeta > x) = e^{-x^2/2},
        \qquad
        \text{power:}\quad P(\zeta > x) = e^{-x}.

    ``paper`` is a Rayleigh amplitude with sigma = 1 (mean power 2, the paper's
    eq. (4) and (6)); ``power`` an exponential power of mean 1.

    Parameters
    ----------
    x : array_like
        Threshold ``>= 0`` (``+inf`` allowed).
    fading : {"paper", "power"}

    Returns
    -------
    ndarray or scalar

    References
    ----------
    Paper eqs. (4), (6).

    Examples
    --------
    >>> from u2dmarkov.fading import rayleigh_sf
    >>> print(f"{rayleigh_sf(2.0):.15f}")   # exp(-2)
    0.135335283236613
    """
    fading = _check_fading(fading)
    x = _as_real(x, "x", allow_inf=True)
    return scalar_out(np.exp(-_rayleigh_arg(x, fading)))


def rayleigh_cdf(x, fading="paper"):
    r"""CDF of the NLoS (Rayleigh) fading variable, ``-expm1`` of the exponent.

    .. math::

        \text{paper:}\quad F_{ra}(x) = 1 - e^{-x^2/2},
        \qquad
        \text{power:}\quad 1 - e^{-x}.

    Parameters
    ----------
    x, fading
        As in :func:`rayleigh_sf`.

    Returns
    -------
    ndarray or scalar

    References
    ----------
    Paper eq. (4).

    Examples
    --------
    >>> from u2dmarkov.fading import rayleigh_cdf
    >>> print(f"{rayleigh_cdf(1e-8):.6e}")
    5.000000e-17
    """
    fading = _check_fading(fading)
    x = _as_real(x, "x", allow_inf=True)
    return scalar_out(-np.expm1(-_rayleigh_arg(x, fading)))


def rayleigh_pdf(x, fading="paper"):
    r"""Density of the NLoS (Rayleigh) fading variable.

    .. math::

        \text{paper:}\quad f(x) = x\, e^{-x^2/2},
        \qquad
        \text{power:}\quad f(x) = e^{-x}.

    Parameters
    ----------
    x, fading
        As in :func:`rayleigh_sf` (0 at ``+inf``).

    Returns
    -------
    ndarray or scalar

    References
    ----------
    Paper, proof of Proposition 1.

    Examples
    --------
    >>> from u2dmarkov.fading import rayleigh_pdf
    >>> print(f"{rayleigh_pdf(1.0):.15f}")   # exp(-1/2)
    0.606530659712633
    """
    fading = _check_fading(fading)
    x = _as_real(x, "x", allow_inf=True)
    if fading == "paper":
        xf = np.where(np.isinf(x), 0.0, x)
        out = xf * np.exp(-0.5 * xf * xf)
    else:
        out = np.exp(-x)
    return scalar_out(out)


def _rayleigh_arg(x, fading):
    if fading == "paper":
        return 0.5 * x * x
    return x


# --------------------------------------------------------------------------- rate densities

def _rate_v(y, xi):
    """``v = (2^y - 1)/xi`` (capped, finite) and ``ln(2^y / xi)`` for ``y >= 0``."""
    yc = np.clip(y, 0.0, 1000.0)
    v = np.minimum(np.expm1(yc * _LN2) / xi, 1e150)
    return v, yc * _LN2 - np.log(xi)


def rate_pdf_los(y, xi, k, fading="paper"):
    r"""Density of the LoS rate ``R = log2(1 + xi zeta)`` (Proposition 1).

    In the paper convention this is the printed closed form of Proposition 1,

    .. math::

        f_{R^u_{LoS}}(y) = \frac{2\ln 2\,(K+1)(2^y - 1)\,2^y}{\xi^2}
            \exp\!\left\{-\frac{(K+1)(2^y-1)^2 + K\xi^2}{\xi^2}\right\}
            I_0\!\left(\frac{2\sqrt{(K+1)K}\,(2^y-1)}{\xi}\right),

    i.e. ``f_zeta((2^y - 1)/xi) 2^y ln 2 / xi`` with the Rice amplitude density;
    ``fading="power"`` uses the power-domain Rice density instead.  Evaluated as
    ``2 ln2 (K+1) v i0e(2 sqrt(K(K+1)) v) exp(y ln2 - ln xi - (sqrt(K+1) v - sqrt K)^2)``,
    ``v = (2^y - 1)/xi`` (no overflow).  Zero for ``y < 0``.

    Parameters
    ----------
    y : array_like
        Rate [bit/s/Hz] (any real; ``+inf`` gives 0).
    xi : array_like
        Linear mean-SNR factor ``xi = P_u / (N0 10^(L/10)) > 0``.
    k : array_like
        Linear Rician factor ``K >= 0``.
    fading : {"paper", "power"}

    Returns
    -------
    ndarray or scalar

    References
    ----------
    Paper, Proposition 1 and its proof (Appendix A).

    Examples
    --------
    >>> from u2dmarkov.fading import rate_pdf_los
    >>> print(f"{rate_pdf_los(1.0, 2.0, 10.0):.12f}")
    0.099059533561
    """
    fading = _check_fading(fading)
    y = _as_rate(y)
    xi = _as_positive(xi, "xi")
    k = _as_real(k, "k")
    y, xi, k = np.broadcast_arrays(y, xi, k)
    v, lnjac = _rate_v(y, xi)
    sk = np.sqrt(k)
    sk1 = np.sqrt(k + 1.0)
    if fading == "paper":
        t = np.minimum(sk1 * v - sk, 1e150)
        out = (2.0 * _LN2 * (k + 1.0) * v * sc.i0e(2.0 * sk * sk1 * v)
               * np.exp(lnjac - t * t))
    else:
        sv = np.sqrt(v)
        t = np.minimum(sk1 * sv - sk, 1e150)
        out = _LN2 * (k + 1.0) * sc.i0e(2.0 * sk * sk1 * sv) * np.exp(lnjac - t * t)
    out = np.where((y < 0) | np.isinf(y), 0.0, out)
    return scalar_out(out)


def rate_pdf_nlos(y, xi, fading="paper"):
    r"""Density of the NLoS rate ``R = log2(1 + xi zeta)`` (Proposition 1).

    In the paper convention this is the printed closed form of Proposition 1,

    .. math::

        f_{R^u_{NLoS}}(y) = \frac{\ln 2\,(2^y - 1)\,2^y}{\xi^2}
            \exp\!\left\{-\frac{(2^y-1)^2}{2\xi^2}\right\},

    i.e. ``f_zeta((2^y - 1)/xi) 2^y ln 2 / xi`` with the Rayleigh amplitude density
    (sigma = 1); ``fading="power"`` uses ``f_zeta(x) = exp(-x)``.  Evaluated as
    ``ln2 v exp(y ln2 - ln xi - v^2/2)``, ``v = (2^y - 1)/xi``.  Zero for ``y < 0``.

    Parameters
    ----------
    y : array_like
        Rate [bit/s/Hz] (any real; ``+inf`` gives 0).
    xi : array_like
        Linear mean-SNR factor ``> 0``.
    fading : {"paper", "power"}

    Returns
    -------
    ndarray or scalar

    References
    ----------
    Paper, Proposition 1 and its proof (Appendix A).

    Examples
    --------
    >>> from u2dmarkov.fading import rate_pdf_nlos
    >>> print(f"{rate_pdf_nlos(1.0, 1.0):.15f}")   # 2 ln2 exp(-1/2)
    0.840830033405951
    """
    fading = _check_fading(fading)
    y = _as_rate(y)
    xi = _as_positive(xi, "xi")
    y, xi = np.broadcast_arrays(y, xi)
    v, lnjac = _rate_v(y, xi)
    if fading == "paper":
        out = _LN2 * v * np.exp(lnjac - 0.5 * v * v)
    else:
        out = _LN2 * np.exp(lnjac - v)
    out = np.where((y < 0) | np.isinf(y), 0.0, out)
    return scalar_out(out)
