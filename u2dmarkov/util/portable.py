"""Floating-point functions whose results are the same bits on every x86-64 machine.

The library's learned results must not depend on the CPU that computed them
(docs/decisions.md, D37), but three common building blocks do:

* ``pow`` of the C library (``x ** n`` in Python, :func:`numpy.power` on scalars): glibc
  picks an implementation by CPU feature (with or without FMA), and the two differ in the
  last bit for some arguments (measured: 211 of 300 000);
* NumPy's ``power``, ``exp`` and ``log`` of float64 arrays: on AVX-512 CPUs NumPy runs its
  own vectorised versions (``*_X86_V4``), which round differently from the C library;
* any product of many terms whose order a library chooses (BLAS).

Here instead:

* :func:`int_power` -- ``base ** n`` for integer ``n`` as a fixed sequence of IEEE
  multiplications (binary powering);
* :func:`exp`, :func:`log` -- fdlibm's algorithms (Sun Microsystems, 1993: argument
  reduction and a minimax polynomial, error below 1 ulp), compiled with numba from
  additions, multiplications, divisions and exact scalings by powers of two only, without
  fast-math, so no step can be fused or reordered.  The scalar kernels :func:`exp_scalar`
  and :func:`log_scalar` can be called from other compiled code.

Examples
--------
>>> int_power(0.5, 3), int_power(0.9, [0, 1, 2]).tolist()
(0.125, [1.0, 0.9, 0.81])
>>> float(exp(0.0)), float(log(1.0))
(1.0, 0.0)
"""
from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["int_power", "exp", "log", "exp_scalar", "log_scalar"]

_JIT = dict(cache=True, nogil=True, error_model="numpy")


def int_power(base, n):
    """``base ** n`` (float64) for integers ``n >= 0`` (a Python int or an integer array):
    binary powering, a fixed sequence of IEEE multiplications (at most ``2 log2(n)``, so
    within about ``2 log2(n)`` ulp of the exact power), the same bits on every machine.

    Returns a float for a scalar ``n``, else an array of ``n``'s shape.  ``ValueError``
    for a negative or a non-integer ``n``.

    Examples
    --------
    >>> int_power(2.0, 10), int_power(0.9998, 0)
    (1024.0, 1.0)
    """
    if isinstance(n, (int, np.integer)) and not isinstance(n, (bool, np.bool_)):
        if n < 0:
            raise ValueError(f"n must be an integer >= 0, got {n!r}")
        return _power(float(base), int(n))
    arr = np.asarray(n)
    if arr.dtype.kind not in "iu" or (arr.size and int(arr.min()) < 0):
        raise ValueError(f"n must be integers >= 0, got {n!r}")
    b = float(base)
    if arr.size <= _SMALL:                # per entry: faster than NumPy passes per bit
        out = np.array([_power(b, k) for k in arr.ravel().tolist()], dtype=float)
        return float(out[0]) if arr.ndim == 0 else out.reshape(arr.shape)
    e = arr.astype(np.int64)
    out = np.ones(e.shape)
    while e.any():                        # the same multiplications as _power, per entry
        odd = (e & 1).astype(bool)
        out[odd] *= b
        b *= b
        e = e >> 1
    return out


#: Arrays up to this size are powered entry by entry (the same products).
_SMALL = 64


def _power(b, e):
    """``b ** e`` by binary powering (Python floats: IEEE double multiplications)."""
    out = 1.0
    while e:
        if e & 1:
            out *= b
        b *= b
        e >>= 1
    return out


# fdlibm e_exp.c / e_log.c constants (exactly representable doubles)
_O_THRESHOLD = 7.09782712893383973096e+02
_U_THRESHOLD = -7.45133219101941108420e+02
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e+00
_P1 = 1.66666666666666019037e-01
_P2 = -2.77777777770155933842e-03
_P3 = 6.61375632143793436117e-05
_P4 = -1.65339022054652515390e-06
_P5 = 4.13813679705723846039e-08
_LG1 = 6.666666666666735130e-01
_LG2 = 3.999999999940941908e-01
_LG3 = 2.857142874366239149e-01
_LG4 = 2.222219843214978396e-01
_LG5 = 1.818357216161805012e-01
_LG6 = 1.531383769920937332e-01
_LG7 = 1.479819860511658591e-01
_SQRT_HALF = 0.70710678118654752440


@numba.njit(**_JIT)
def exp_scalar(x):                                                    # pragma: no cover
    """``e ** x`` of a float64 (compiled; fdlibm's ``__ieee754_exp``): ``x = k ln2 + r``
    with ``|r| <= ln2 / 2`` (``ln2`` split in two so ``k ln2_hi`` is exact), then
    ``exp(r) = 1 + r + r c(r) / (2 - c(r))`` with the degree-5 minimax polynomial ``c``,
    scaled by ``2**k``."""
    if x != x:
        return x
    if x > _O_THRESHOLD:
        return math.inf
    if x < _U_THRESHOLD:
        return 0.0
    ax = abs(x)
    if ax < 3.725290298461914e-09:                   # 2**-28: exp(x) = 1 + x
        return 1.0 + x
    k = 0
    hi = x
    lo = 0.0
    if ax > 0.5 * _LN2_HI:
        k = int(_INV_LN2 * x + (0.5 if x > 0.0 else -0.5))
        t = float(k)
        hi = x - t * _LN2_HI                         # exact: ln2_hi has 32 low zero bits
        lo = t * _LN2_LO
        x = hi - lo
    t = x * x
    c = x - t * (_P1 + t * (_P2 + t * (_P3 + t * (_P4 + t * _P5))))
    if k == 0:
        return 1.0 - ((x * c) / (c - 2.0) - x)
    y = 1.0 - ((lo - (x * c) / (2.0 - c)) - hi)
    return math.ldexp(y, k)                          # exact (a power-of-two scaling)


@numba.njit(**_JIT)
def log_scalar(x):                                                    # pragma: no cover
    """Natural logarithm of a float64 (compiled; fdlibm's ``__ieee754_log``): ``x = 2**k
    (1 + f)`` with ``sqrt(2)/2 <= 1 + f < sqrt(2)``, ``s = f / (2 + f)``, then ``log(1 + f)
    = f - (f^2/2 - s (f^2/2 + R(s^2)))`` with the degree-14 minimax polynomial ``R``, plus
    ``k ln2`` in two parts."""
    if x != x or x == math.inf:
        return x
    if x < 0.0:
        return math.nan
    if x == 0.0:
        return -math.inf
    m, k = math.frexp(x)                             # exact: x = m 2**k, 0.5 <= m < 1
    if m < _SQRT_HALF:
        m *= 2.0
        k -= 1
    f = m - 1.0                                      # exact (Sterbenz)
    s = f / (2.0 + f)
    z = s * s
    w = z * z
    t1 = w * (_LG2 + w * (_LG4 + w * _LG6))
    t2 = z * (_LG1 + w * (_LG3 + w * (_LG5 + w * _LG7)))
    r = t2 + t1
    hfsq = 0.5 * f * f
    dk = float(k)
    return dk * _LN2_HI - ((hfsq - (s * (hfsq + r) + dk * _LN2_LO)) - f)


@numba.njit(**_JIT)
def _map_exp(x, out):                                                 # pragma: no cover
    for i in range(x.size):
        out[i] = exp_scalar(x[i])


@numba.njit(**_JIT)
def _map_log(x, out):                                                 # pragma: no cover
    for i in range(x.size):
        out[i] = log_scalar(x[i])


def _map(kernel, x):
    a = np.asarray(x, dtype=np.float64)
    out = np.empty(a.shape)
    kernel(np.ascontiguousarray(a.reshape(-1)), out.reshape(-1))
    return out


def exp(x):
    """``e ** x`` elementwise (float64 array, or a 0-d array for a scalar), the same bits on
    every machine (module docstring); within 1 ulp of the correctly rounded value."""
    return _map(_map_exp, x)


def log(x):
    """Natural logarithm elementwise (float64), the same bits on every machine (module
    docstring); within 1 ulp of the correctly rounded value; ``-inf`` at 0, NaN below."""
    return _map(_map_log, x)
