"""Small-scale fading: Rice / Rayleigh laws in both conventions, rate densities.

Conventions (docs/model.md, "Fading convention"; docs/errata.md, erratum 9):

* ``fading="paper"`` -- the paper's eq. (4): the fading variable ``zeta`` is an
  *amplitude*; LoS is Rice with ``Omega = E[zeta^2] = 1``,
  ``P(zeta > x) = Q1(sqrt(2K), x sqrt(2(K+1)))``; NLoS is Rayleigh with sigma = 1
  (mean power 2), ``P(zeta > x) = exp(-x^2/2)``.
* ``fading="power"`` -- ``zeta = |h|^2`` with ``E|h|^2 = 1``:
  ``P(zeta > x) = Q1(sqrt(2K), sqrt(2(K+1) x))`` (LoS) and ``exp(-x)`` (NLoS).

Every law is one compiled scalar function (``_rice_tails``, ``_rice_pdf``,
``_rayleigh_tails``, ...) that the per-cycle kernel (:mod:`u2dmarkov.model.link`) calls
directly; the public functions below validate, broadcast and loop over it.  The Marcum
Q-function lives in :mod:`u2dmarkov.model.marcum` (it was ``u2dmarkov.model.fading.marcum_q1`` in
v0.1.0; ``u2dmarkov.marcum_q1`` is unchanged).

References
----------
.. [1] J. I. Marcum, "Table of Q functions", RAND Res. Memo. M-339, 1950.
.. [2] 3GPP TR 36.777 v15.0.0, Annex B (Rician factor of the UAV air-to-ground link).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .marcum import _i0e, _marcum_pair
from .params import FADING_CONVENTIONS
from ..util.checks import (as_choice, as_nonneg, as_not_nan, as_positive, broadcast,
                           kernel_input, scalar_out)
from ..util.jit import JIT_OPTIONS

__all__ = ["rice_sf", "rice_cdf", "rice_pdf",
           "rayleigh_sf", "rayleigh_cdf", "rayleigh_pdf",
           "rate_pdf_los", "rate_pdf_nlos", "FADING_CONVENTIONS"]

_LN2 = math.log(2.0)


# --------------------------------------------------------------------------- scalars
@njit(**JIT_OPTIONS)
def _rice_tails(x, k, power):
    """``(P(zeta > x), P(zeta <= x))`` of the Rice law (factor ``k``), each tail accurate.

    ``power`` selects the convention (``zeta = |h|^2``) over the paper's amplitude.
    ``K = 0`` is the Rayleigh law of the same mean power, bit for bit.
    """
    if x == math.inf:
        return 0.0, 1.0
    if k == 0.0:
        y = x if power else x * x
        return math.exp(-y), -math.expm1(-y)
    a = math.sqrt(2.0 * k)
    b = math.sqrt(2.0 * (k + 1.0) * x) if power else x * math.sqrt(2.0 * (k + 1.0))
    return _marcum_pair(a, b)


@njit(**JIT_OPTIONS)
def _rice_pdf(x, k, power):
    """Density of the Rice fading variable at ``x >= 0``, folded so nothing overflows."""
    if x == math.inf:
        return 0.0
    sk = math.sqrt(k)
    sk1 = math.sqrt(k + 1.0)
    if power:
        sx = math.sqrt(x)
        t = sk1 * sx - sk
        env = math.exp(-(x if k == 0.0 else t * t))       # K = 0: exactly exp(-x)
        return 0.0 if env == 0.0 else (k + 1.0) * env * _i0e(2.0 * sk * sk1 * sx)
    t = sk1 * x - sk
    env = math.exp(-t * t)
    return 0.0 if env == 0.0 else 2.0 * (k + 1.0) * x * env * _i0e(2.0 * sk * sk1 * x)


@njit(**JIT_OPTIONS)
def _rayleigh_tails(x, power):
    """``(P(zeta > x), P(zeta <= x))`` of the Rayleigh law: ``exp(-y)``, ``-expm1(-y)``."""
    y = x if power else 0.5 * x * x
    return math.exp(-y), -math.expm1(-y)


@njit(**JIT_OPTIONS)
def _rayleigh_pdf(x, power):
    if x == math.inf:
        return 0.0
    if power:
        return math.exp(-x)
    env = math.exp(-0.5 * x * x)
    return 0.0 if env == 0.0 else x * env


@njit(**JIT_OPTIONS)
def _rate_v(y, xi):
    """``v = (2^y - 1)/xi`` (capped, finite) and ``ln(2^y / xi)`` for ``y >= 0``."""
    yc = min(max(y, 0.0), 1000.0)
    return min(math.expm1(yc * _LN2) / xi, 1e150), yc * _LN2 - math.log(xi)


@njit(**JIT_OPTIONS)
def _rate_pdf_los(y, xi, k, power):
    if y < 0.0 or y == math.inf:
        return 0.0
    v, lnjac = _rate_v(y, xi)
    sk = math.sqrt(k)
    sk1 = math.sqrt(k + 1.0)
    if power:
        sv = math.sqrt(v)
        t = min(sk1 * sv - sk, 1e150)
        return _LN2 * (k + 1.0) * _i0e(2.0 * sk * sk1 * sv) * math.exp(lnjac - t * t)
    t = min(sk1 * v - sk, 1e150)
    return 2.0 * _LN2 * (k + 1.0) * v * _i0e(2.0 * sk * sk1 * v) * math.exp(lnjac - t * t)


@njit(**JIT_OPTIONS)
def _rate_pdf_nlos(y, xi, power):
    if y < 0.0 or y == math.inf:
        return 0.0
    v, lnjac = _rate_v(y, xi)
    if power:
        return _LN2 * math.exp(lnjac - v)
    return _LN2 * v * math.exp(lnjac - 0.5 * v * v)


# Codes of the laws evaluated by _law_loop.
_RICE_SF, _RICE_CDF, _RICE_PDF, _RAY_SF, _RAY_CDF, _RAY_PDF, _RATE_LOS, _RATE_NLOS = range(8)


@njit(**JIT_OPTIONS)
def _law_loop(code, u, v, w, power, out):
    """``out[i] = law(u[i], v[i], w[i])`` for the law ``code`` (flat arrays)."""
    for i in range(out.size):
        if code == _RICE_SF:
            out[i] = _rice_tails(u[i], v[i], power)[0]
        elif code == _RICE_CDF:
            out[i] = _rice_tails(u[i], v[i], power)[1]
        elif code == _RICE_PDF:
            out[i] = _rice_pdf(u[i], v[i], power)
        elif code == _RAY_SF:
            out[i] = _rayleigh_tails(u[i], power)[0]
        elif code == _RAY_CDF:
            out[i] = _rayleigh_tails(u[i], power)[1]
        elif code == _RAY_PDF:
            out[i] = _rayleigh_pdf(u[i], power)
        elif code == _RATE_LOS:
            out[i] = _rate_pdf_los(u[i], v[i], w[i], power)
        else:
            out[i] = _rate_pdf_nlos(u[i], v[i], power)


def _law(code, fading, *args):
    """Broadcast ``args`` (validated arrays), evaluate law ``code``, scalar in -> out."""
    power = as_choice(fading, "fading", FADING_CONVENTIONS) == "power"
    arrs = broadcast(*args)
    shape = arrs[0].shape
    flat = [kernel_input(a, -1) for a in arrs]
    while len(flat) < 3:
        flat.append(flat[0])
    out = np.empty(shape)
    _law_loop(code, flat[0], flat[1], flat[2], power, out.reshape(-1))
    return scalar_out(out)


def _threshold(x):
    return as_nonneg(x, "x", allow_inf=True)


def _factor(k):
    return as_nonneg(k, "k")


# --------------------------------------------------------------------------- fading laws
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
    TypeError
        ``x`` or ``k`` not real (complex, bool, str).
    ValueError
        Negative / NaN ``x``, negative / non-finite ``k``, unknown ``fading``.

    References
    ----------
    Paper eq. (4); 3GPP TR 36.777 Annex B; Marcum (1950).

    Examples
    --------
    >>> from u2dmarkov.model.fading import rice_sf
    >>> print(f"{rice_sf(0.5, 10 ** 1.5):.12f}")   # K = 15 dB, half the mean amplitude
    0.999968464801
    >>> print(f"{rice_sf(1.0, 0.0, fading='power'):.15f}")   # exp(-1)
    0.367879441171442
    """
    return _law(_RICE_SF, fading, _threshold(x), _factor(k))


def rice_cdf(x, k, fading="paper"):
    r"""CDF ``P(zeta <= x) = 1 - rice_sf`` of the LoS fading, accurate when tiny.

    .. math::

        F_{ri}(x) = 1 - Q_1\!\left(\sqrt{2K},\, x\sqrt{2(K+1)}\right) \;\text{(paper)},
        \qquad 1 - Q_1\!\left(\sqrt{2K},\, \sqrt{2(K+1)x}\right) \;\text{(power)},

    evaluated by the complementary tail of the Marcum function (no cancellation).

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
    >>> from u2dmarkov.model.fading import rice_cdf
    >>> print(f"{rice_cdf(0.5, 10 ** 1.5):.6e}")
    3.153520e-05
    """
    return _law(_RICE_CDF, fading, _threshold(x), _factor(k))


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
    >>> from u2dmarkov.model.fading import rice_pdf
    >>> print(f"{rice_pdf(1.0, 0.0):.15f}")   # 2 exp(-1): Rayleigh with Omega = 1
    0.735758882342885
    """
    return _law(_RICE_PDF, fading, _threshold(x), _factor(k))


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
    >>> from u2dmarkov.model.fading import rayleigh_sf
    >>> print(f"{rayleigh_sf(2.0):.15f}")   # exp(-2)
    0.135335283236613
    """
    return _law(_RAY_SF, fading, _threshold(x))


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
    >>> from u2dmarkov.model.fading import rayleigh_cdf
    >>> print(f"{rayleigh_cdf(1e-8):.6e}")
    5.000000e-17
    """
    return _law(_RAY_CDF, fading, _threshold(x))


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
    >>> from u2dmarkov.model.fading import rayleigh_pdf
    >>> print(f"{rayleigh_pdf(1.0):.15f}")   # exp(-1/2)
    0.606530659712633
    """
    return _law(_RAY_PDF, fading, _threshold(x))


# --------------------------------------------------------------------------- rate densities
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
    >>> from u2dmarkov.model.fading import rate_pdf_los
    >>> print(f"{rate_pdf_los(1.0, 2.0, 10.0):.12f}")
    0.099059533561
    """
    return _law(_RATE_LOS, fading, as_not_nan(y, "y"), as_positive(xi, "xi"), _factor(k))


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
    >>> from u2dmarkov.model.fading import rate_pdf_nlos
    >>> print(f"{rate_pdf_nlos(1.0, 1.0):.15f}")   # 2 ln2 exp(-1/2)
    0.840830033405951
    """
    return _law(_RATE_NLOS, fading, as_not_nan(y, "y"), as_positive(xi, "xi"))
