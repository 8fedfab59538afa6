"""Successful-transmission probabilities, rate distributions and mode selection.

Paper Section II-C (eqs. 2-6) and Proposition 1; docs/model.md ("STPs", "Mode
selection").  All functions take positions ``(..., 3)`` [m] that broadcast together and a
:class:`~u2dmarkov.Params`; a single point in gives scalars out, an empty batch empty
arrays.  **Argument order** (one convention for every link function): the UAV first, then
the ground end (device, or the BS antenna for :func:`stp_air`), then the threshold, then
``params``.

Mode selection (Proposition 1).  Allocated a subchannel, a UAV uses the mode that meets
``R_th``; if both do, the one with the higher rate.  With
``Psi(y) = P(R^c > y) = P_a(x0, x, 2y) P_g(x_d, x0, 2y)``:

* ``method="exact"`` (default) -- the event probabilities themselves:
  ``PU = P(R^u >= R_th, not (R^c > R^u)) = int_{R_th}^inf (1 - Psi(y)) f_Ru(y) dy`` and
  ``PC = P^c (1 - P^u) + int_{R_th}^inf Psi(y) f_Ru(y) dy``
  (``R^c > R^u >= R_th`` implies ``R^c >= R_th``); their sum is ``P_ts``.
* ``method="paper"`` -- Proposition 1 as printed:
  ``PU = P^u (1 - P^c) + P^u P^c (1 - I)``, ``PC = (1 - P^u) P^c + P^u P^c I``,
  ``I = int_0^inf Psi(y) f_Ru(y) dy = P(R^c > R^u)``.  It multiplies ``P^u P^c`` by the
  *unconditional* ``P(R^u >= R^c)`` as if that event were independent of both rates
  exceeding ``R_th`` (docs/errata.md, erratum 1).

Everything here is one pass of the compiled link kernel (:mod:`u2dmarkov.model.kernel`, where
the integration rule is described); the printed rate densities ``f_R(y)`` of Proposition 1 are
exactly the change of variables to the fading amplitude the kernel integrates in
(``f_R(y) dy = f_r(r) dr``; checked in the tests).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .fading import _rayleigh_tails
from .kernel import (MODE_METHODS, _C_HBS, _C_POWER, _air, _air_tails, _constants, _ground_xi,
                     _rice_k)
from .link import build_link_state
from .params import as_params, as_uav_positions
from ..util.checks import (as_choice, as_ground_positions, as_nonneg, as_receiver_positions,
                           kernel_input, scalar_out)
from ..util.jit import JIT_OPTIONS

__all__ = ["stp_air", "stp_ground", "stp_u2d", "stp_cellular", "stp_total",
           "outage_u2d", "outage_cellular", "outage_total",
           "rate_sf_u2d", "rate_sf_cellular", "mode_probabilities", "MODE_METHODS"]

_LN2 = math.log(2.0)
_AIR, _GROUND, _CELLULAR = range(3)


@njit(**JIT_OPTIONS)
def _threshold_loop(kind, uav, rx, beta, c, out):
    """STPs at per-point thresholds ``beta`` [bit/s/Hz]: ``P_a(rx, uav, beta)``,
    ``P_g(rx, beta)`` or ``Psi(beta) = P_a(x0, uav, 2 beta) P_g(rx, 2 beta)``."""
    power = c[_C_POWER] != 0.0
    for i in range(out.size):
        u = uav[i]
        r = rx[i]
        if kind == _GROUND:
            out[i] = _rayleigh_tails(math.expm1(beta[i] * _LN2) / _ground_xi(r, c), power)[0]
            continue
        lg_h = math.log10(u[2])
        k = _rice_k(lg_h, c)
        if kind == _AIR:
            p_los, xl, xn = _air(u, r[0], r[1], r[2], lg_h, c)
            out[i] = _air_tails(p_los, xl, xn, k, math.expm1(beta[i] * _LN2), power)[0]
        else:
            excess = math.expm1(2.0 * beta[i] * _LN2)
            p_los, xl, xn = _air(u, 0.0, 0.0, c[_C_HBS], lg_h, c)
            pa = _air_tails(p_los, xl, xn, k, excess, power)[0]
            out[i] = pa * _rayleigh_tails(excess / _ground_xi(r, c), power)[0]


def _at_threshold(kind, uav, rx, beta, p):
    """Broadcast validated ``uav``, ``rx`` ``(..., 3)`` and ``beta`` ``(...)``; run the loop."""
    shape = np.broadcast_shapes(uav.shape[:-1], rx.shape[:-1], beta.shape)
    flat = [kernel_input(np.broadcast_to(a, shape + (3,)), -1, 3) for a in (uav, rx)]
    b = kernel_input(np.broadcast_to(beta, shape), -1)
    out = np.empty(shape)
    _threshold_loop(kind, flat[0], flat[1], b, _constants(p, None)[0], out.reshape(-1))
    return scalar_out(out)


def _stps(uav, device, params, method=None):
    """The :class:`~u2dmarkov.model.link.LinkState` of the validated UAV/device pairs."""
    p = as_params(params)
    return build_link_state(as_uav_positions(uav, "uav"),
                            as_ground_positions(device, "device"), p, method)


_NO_UAV = np.zeros(3)   # placeholder UAV row of the ground link (which has no UAV)


def stp_air(uav, rx, beta, params=None):
    """Air-to-ground STP ``P_a(rx, uav, beta)``, eq. (4): ``P(log2(1 + gamma_a) > beta)``.

    .. math::
        P_a = P_{LoS}\\,(1 - F_{ri}(\\chi_{LoS})) + P_{NLoS}\\,(1 - F_{ra}(\\chi_{NLoS})),
        \\qquad \\chi = \\frac{(2^\\beta - 1) N_0 10^{0.1 L}}{P_u}

    Parameters
    ----------
    uav : array_like, shape (..., 3)
        UAV position (the transmitter) [m]; height in (22.5, 300].
    rx : array_like, shape (..., 3)
        Ground receiver [m]: a device (z = 0), the BS antenna ``(0, 0, h_bs)``, or any
        point with ``0 <= z <= h_bs``.
    beta : array_like
        Rate threshold [bit/s/Hz], >= 0.
    params : Params, optional

    Returns
    -------
    p : ndarray or float
        Probability in [0, 1].

    Notes
    -----
    Changed after v0.1.0 (issue 9): the UAV comes first (v0.1.0 had
    ``stp_air(rx, tx, beta)``).

    References
    ----------
    Paper eqs. (2)-(4); 3GPP TR 36.777 Annex B (UMi-AV); docs/decisions.md (Rician factor).

    Examples
    --------
    >>> round(float(stp_air([0, 0, 100], [0, 0, 0], 1.0)), 6)
    1.0
    """
    p = as_params(params)
    return _at_threshold(_AIR, as_uav_positions(uav, "uav"),
                         as_receiver_positions(rx, "rx", p.h_bs), as_nonneg(beta, "beta"), p)


def stp_ground(device, beta, params=None):
    """Ground-link STP ``P_g(device, x0, beta)``, eqs. (5)-(6): Rayleigh fading, free space.

    .. math::
        P_g = 1 - F_{ra}(\\chi_g), \\qquad \\chi_g = \\frac{(2^\\beta - 1) N_0 10^{0.1 L_g}}{P_b}

    Examples
    --------
    >>> round(float(stp_ground([-350, -150, 0], 10.0)), 6)   # 10 bit/s/Hz on the ground link
    0.966214
    """
    p = as_params(params)
    device = as_ground_positions(device, "device")
    return _at_threshold(_GROUND, _NO_UAV, device, as_nonneg(beta, "beta"), p)


def stp_u2d(uav, device, params=None):
    """U2D STP ``P^u = P_a(x_d, x, R_th)``.

    Examples
    --------
    >>> round(float(stp_u2d([-350, -150, 100], [-350, -150, 0])), 6)
    1.0
    """
    return scalar_out(_stps(uav, device, params).p_u)


def stp_cellular(uav, device, params=None):
    """Cellular STP ``P^c = P_a(x0, x, 2 R_th) P_g(x_d, x0, 2 R_th)``.

    Examples
    --------
    >>> 0.0 <= float(stp_cellular([-150, -100, 100], [-350, -150, 0])) <= 1.0
    True
    """
    return scalar_out(_stps(uav, device, params).p_c)


def stp_total(uav, device, params=None):
    """Total STP ``P_ts = 1 - (1 - P^u)(1 - P^c)``, the BS's ranking score (eq. 8).

    Examples
    --------
    >>> pu = stp_u2d([-150, -100, 100], [-350, -150, 0])
    >>> pt = stp_total([-150, -100, 100], [-350, -150, 0])
    >>> bool(pt >= pu)
    True
    """
    return scalar_out(_stps(uav, device, params).p_ts)


def outage_u2d(uav, device, params=None):
    """U2D outage ``1 - P^u``, from the fading CDFs (accurate down to ~1e-300).

    Examples
    --------
    >>> o = outage_u2d([-350, -150, 100], [-350, -150, 0])   # right above the device
    >>> bool(0.0 < o < 1e-12), float(stp_u2d([-350, -150, 100], [-350, -150, 0]))
    (True, 1.0)
    """
    return scalar_out(_stps(uav, device, params).outage_u)


def outage_cellular(uav, device, params=None):
    """Cellular outage ``1 - P^c = o_a + P_a o_g`` with both link outages from CDFs.

    Examples
    --------
    >>> bool(outage_cellular([0, 0, 60], [-350, -150, 0]) < 1e-3)
    True
    """
    return scalar_out(_stps(uav, device, params).outage_c)


def outage_total(uav, device, params=None):
    """Total outage ``1 - P_ts = (1 - P^u)(1 - P^c)``, accurate when ``P_ts`` rounds to 1.

    The BS's ranking (eq. 8) by highest ``P_ts`` is the ranking by lowest outage; near a
    device ``P_ts = 1 - 1e-15`` and ``1 - 1e-20`` both round to 1.0, the outages do not.

    Examples
    --------
    >>> o = outage_total([[-350, -150, 100], [-340, -150, 100]], [-350, -150, 0])
    >>> bool(o[0] < o[1])      # right above the device beats 10 m off, though P_ts == 1.0
    True
    """
    return scalar_out(_stps(uav, device, params).outage_total)


def rate_sf_u2d(uav, device, y, params=None):
    """``P(R^u > y)`` with ``R^u = log2(1 + gamma_a(x_d, x))``: equals ``P_a(x_d, x, y)``.

    Notes
    -----
    Changed after v0.1.0 (issue 9): the threshold follows the positions (v0.1.0:
    ``rate_sf_u2d(y, uav, device)``).

    Examples
    --------
    >>> bool(rate_sf_u2d([0, 0, 100], [0, 0, 0], 0.0) == 1.0)
    True
    """
    p = as_params(params)
    return _at_threshold(_AIR, as_uav_positions(uav, "uav"),
                         as_ground_positions(device, "device"), as_nonneg(y, "y"), p)


def rate_sf_cellular(uav, device, y, params=None):
    """``Psi(y) = P(R^c > y) = P_a(x0, x, 2y) P_g(x_d, x0, 2y)``, ``R^c = min(R^c_a, R^c_g)/2``.

    Notes
    -----
    Changed after v0.1.0 (issue 9): the threshold follows the positions (v0.1.0:
    ``rate_sf_cellular(y, uav, device)``).

    Examples
    --------
    >>> bool(rate_sf_cellular([0, 0, 100], [-350, -150, 0], 0.0) == 1.0)
    True
    """
    p = as_params(params)
    return _at_threshold(_CELLULAR, as_uav_positions(uav, "uav"),
                         as_ground_positions(device, "device"), as_nonneg(y, "y"), p)


def mode_probabilities(uav, device, params=None, method="exact"):
    """Probabilities of success in U2D / cellular mode given a subchannel (Proposition 1).

    .. math::
        \\mathbb{P}^u = \\int_{R_{th}}^\\infty (1 - \\Psi(y)) f_{R^u}(y)\\,dy, \\quad
        \\mathbb{P}^c = P^c (1 - P^u) + \\int_{R_{th}}^\\infty \\Psi(y) f_{R^u}(y)\\,dy
        \\qquad (\\texttt{method="exact"})

        \\mathbb{P}^u = P^u(1-P^c) + P^u P^c (1 - I), \\quad
        \\mathbb{P}^c = (1-P^u) P^c + P^u P^c I, \\quad
        I = \\int_0^\\infty \\Psi(y) f_{R^u}(y)\\,dy \\qquad (\\texttt{method="paper"})

    Parameters
    ----------
    uav : array_like, shape (..., 3)
        UAV positions [m], heights in (22.5, 300].
    device : array_like, shape (..., 3)
        Device positions [m] on the ground (z = 0); broadcast with ``uav``.
    params : Params, optional
        System parameters; ``params.fading`` selects the fading convention.
    method : {"exact", "paper"}
        ``"exact"`` (default): the joint-event probabilities.  ``"paper"``: Proposition 1
        as printed (an approximation; docs/errata.md, erratum 1).

    Returns
    -------
    (PU, PC) : tuple of ndarray or float
        ``PU + PC = P_ts`` to rounding; each in [0, 1], each non-negative by construction
        (both are integrals of non-negative integrands), accurate to 1e-8 absolute.

    References
    ----------
    Paper Proposition 1 and Appendix A; docs/model.md, "Mode selection".

    Examples
    --------
    >>> pu, pc = mode_probabilities([-150, -100, 100], [-350, -150, 0])
    >>> round(float(pu), 4), round(float(pc), 4)
    (0.9117, 0.0843)
    """
    method = as_choice(method, "method", MODE_METHODS)
    s = _stps(uav, device, params, method)
    return scalar_out(s.mode_u), scalar_out(s.mode_c)
