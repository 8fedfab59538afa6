"""Slow, independent references for checking the fast code (not for production use).

Nothing here imports :mod:`u2dmarkov.model.fading` or :mod:`u2dmarkov.model.transmission`: the
fading laws are re-derived from their definitions, so agreement is evidence.

* :func:`marcum_q1_mp` -- Marcum Q1 by its Bessel series in mpmath at any precision.
* :func:`mode_probabilities_quad` -- Proposition 1's integral by adaptive
  ``scipy.integrate.quad`` over the *rate* axis with the paper's closed-form densities,
  one point at a time (what a user would write without this toolkit).
* :func:`mode_probabilities_quad_direct` -- the same with both probabilities as integrals
  of non-negative integrands and a relative tolerance: the reference for tiny values.
* :func:`mode_probabilities_mp` -- the same integral in mpmath at 30+ digits.
* :func:`sample_rates` -- a Monte Carlo of the instantaneous rates ``R^u`` and ``R^c``
  (LoS state and fading drawn per link), and :func:`mode_probabilities_mc` on top of it.
"""
from __future__ import annotations

import math

import mpmath as mp
import numpy as np
from scipy import integrate, special, stats

from .channel import los_probability, pathloss_ground, pathloss_los, pathloss_nlos
from .params import as_params

__all__ = ["marcum_q1_mp", "link_parameters", "mode_probabilities_quad",
           "mode_probabilities_quad_direct",
           "mode_probabilities_mp", "sample_rates", "mode_probabilities_mc"]


def marcum_q1_mp(a, b, dps=40):
    """Marcum Q1(a, b) in mpmath at ``dps`` digits, with its complement ``1 - Q1``.

    For ``b > a``: ``Q1 = exp(-(a^2+b^2)/2) sum_{k>=0} (a/b)^k I_k(ab)``; otherwise
    ``1 - Q1 = exp(-(a^2+b^2)/2) sum_{k>=1} (b/a)^k I_k(ab)``.  Both series have positive
    terms, so no cancellation; summed until a term is below ``10^-(dps+5)`` of the sum.
    Returns ``(Q1, 1 - Q1)`` as mpmath numbers.
    """
    with mp.workdps(dps):
        a, b = mp.mpf(a), mp.mpf(b)
        if b == 0:
            return mp.mpf(1), mp.mpf(0)
        if a == 0:
            q = mp.exp(-b * b / 2)
            return q, -mp.expm1(-b * b / 2)
        x = a * b
        pref = mp.exp(-(a * a + b * b) / 2)
        ratio, k = (a / b, 0) if b > a else (b / a, 1)
        total, tol = mp.mpf(0), mp.mpf(10) ** (-(dps + 5))
        while True:
            term = ratio ** k * mp.besseli(k, x)
            total += term
            if k > x and term < tol * total:
                break
            k += 1
        s = pref * total
        return (s, 1 - s) if b > a else (1 - s, s)


def link_parameters(uav, rx, params):
    """``(P_LoS, xi_LoS, xi_NLoS, K)`` of the air-to-ground link from ``uav`` to the ground
    end ``rx`` (the UAV first, since issue 9), as Python floats (geometry written out here, the TR 36.777 closed forms from
    :mod:`u2dmarkov.model.channel`, which tests/test_channel.py checks against an oracle)."""
    (ux, uy, h), (rx_, ry, rz) = (tuple(map(float, v)) for v in (uav, rx))
    d2d = math.hypot(ux - rx_, uy - ry)
    d3d = math.hypot(d2d, h - rz)
    snr0 = params.p_uav_dbm - params.noise_dbm
    return (float(los_probability(d2d, h)),
            10 ** ((snr0 - float(pathloss_los(d3d, h, params.fc_ghz))) / 10),
            10 ** ((snr0 - float(pathloss_nlos(d3d, h, params.fc_ghz))) / 10),
            float(params.rice_k_linear(h)))


def _ground_xi(device, params):
    d = math.dist(tuple(map(float, device)), params.bs_position)
    return 10 ** ((params.p_bs_dbm - params.noise_dbm
                   - float(pathloss_ground(d, params.fc_ghz))) / 10)


# ---- scipy: adaptive quad over the rate axis, the paper's densities --------------------
def _sf_scipy(x, k, los, fading):
    """P(zeta > x) from the definitions (scipy.stats)."""
    if los:
        a = math.sqrt(2 * k)
        b = x * math.sqrt(2 * (k + 1)) if fading == "paper" else math.sqrt(2 * (k + 1) * x)
        if a == 0:
            return math.exp(-b * b / 2)
        try:
            q = float(stats.ncx2.sf(b * b, 2, a * a))
        except OverflowError:  # scipy 1.17 overflows for a > ~18.4 with tiny b: use the series
            q = float(marcum_q1_mp(a, b, dps=25)[0])
        return q  # scipy's relative error in the far tails is irrelevant: the integral is absolute
    return math.exp(-x * x / 2) if fading == "paper" else math.exp(-x)


def _rate_pdf_scipy(y, xi, k, los, fading):
    """Density of R = log2(1 + xi zeta) (Proposition 1's closed forms, paper convention)."""
    g = 2.0 ** y
    z = (g - 1.0) / xi
    jac = g * math.log(2.0) / xi
    if fading == "paper":
        if los:  # Rice amplitude, Omega = 1
            arg = 2 * math.sqrt(k * (k + 1)) * z
            f = 2 * (k + 1) * z * math.exp(-(math.sqrt(k + 1) * z - math.sqrt(k)) ** 2) \
                * special.i0e(arg)
        else:    # Rayleigh amplitude, sigma = 1
            f = z * math.exp(-z * z / 2)
    else:
        if los:  # |h|^2 non-central chi-square, mean 1
            arg = 2 * math.sqrt(k * (k + 1) * z)
            f = (k + 1) * math.exp(-(math.sqrt((k + 1) * z) - math.sqrt(k)) ** 2) * special.i0e(arg)
        else:
            f = math.exp(-z)
    return f * jac


def _psi_scipy(y, bs, xi_g, fading):
    p_los, xi_l, xi_n, k = bs
    ex = 2.0 ** (2 * y) - 1.0
    pa = p_los * _sf_scipy(ex / xi_l, k, True, fading) + \
        (1 - p_los) * _sf_scipy(ex / xi_n, k, False, fading)
    return pa * _sf_scipy(ex / xi_g, 0.0, False, fading)


def _components(link, fad, y0):
    """``(los, xi, weight, lo, hi, break points)`` of the U2D link's LoS and NLoS components
    with mass: each component's rate window (its amplitude's bulk, +- 12-13 sigma, mapped
    to the rate, from ``y0`` on) and its density peak as a break point for ``quad``."""
    p_los, xi_l, xi_n, k = link
    out = []
    for los, xi, w in ((True, xi_l, p_los), (False, xi_n, 1 - p_los)):
        if w == 0.0:
            continue
        if los:
            amp = math.sqrt(k / (k + 1))
            lo_amp = max(amp - 12 / math.sqrt(2 * (k + 1)), 0.0)
            hi_amp = amp + 13 / math.sqrt(2 * (k + 1))
        else:
            sig = 1.0 if fad == "paper" else math.sqrt(0.5)
            amp, lo_amp, hi_amp = sig, 0.0, 13 * sig
        to_y = (lambda r: math.log2(1 + xi * r)) if fad == "paper" else \
            (lambda r: math.log2(1 + xi * r * r))
        lo, hi, peak = max(to_y(lo_amp), y0), to_y(hi_amp), to_y(amp)
        if hi > lo:
            out.append((los, xi, w, lo, hi, [q for q in (peak,) if lo < q < hi] or None))
    return out


def mode_probabilities_quad(uav, device, params=None, method="exact", epsabs=1e-13):
    """(PU, PC) at one point by adaptive quad over the rate axis (slow reference).

    Each LoS/NLoS component is integrated separately over ``y in [y0, y_hi]`` with the
    component's density peak passed to ``quad`` as a break point.
    """
    p = as_params(params)
    x0 = np.asarray(p.bs_position)
    dev = (float(device[0]), float(device[1]), float(device[2]))
    d_link = link_parameters(uav, dev, p)
    b_link = link_parameters(uav, x0, p)
    xi_g = _ground_xi(dev, p)
    fad = p.fading
    one, two = 2.0 ** p.r_th - 1, 2.0 ** (2 * p.r_th) - 1
    p_los, xi_l, xi_n, k = d_link
    pu = p_los * _sf_scipy(one / xi_l, k, True, fad) + (1 - p_los) * _sf_scipy(one / xi_n, k, False, fad)
    pc = (b_link[0] * _sf_scipy(two / b_link[1], b_link[3], True, fad)
          + (1 - b_link[0]) * _sf_scipy(two / b_link[2], b_link[3], False, fad)) \
        * _sf_scipy(two / xi_g, 0.0, False, fad)
    y0 = p.r_th if method == "exact" else 0.0
    total = 0.0
    for los, xi, w, lo, hi, pts in _components(d_link, fad, y0):
        val, _ = integrate.quad(lambda y: _psi_scipy(y, b_link, xi_g, fad)
                                * _rate_pdf_scipy(y, xi, k, los, fad),
                                lo, hi, points=pts, epsabs=epsabs, epsrel=1e-12, limit=400)
        total += w * val
    pts_ = 1 - (1 - pu) * (1 - pc)
    if method == "exact":
        mu = pu - total
        return mu, pts_ - mu
    return pu * (1 - pc) + pu * pc * (1 - total), (1 - pu) * pc + pu * pc * total


def _cdf_scipy(x, k, los, fading):
    """P(zeta <= x) from the definitions, accurate when tiny (scipy.stats, mpmath where
    scipy's non-central chi-square returns 0 or overflows)."""
    if los:
        a = math.sqrt(2 * k)
        b = x * math.sqrt(2 * (k + 1)) if fading == "paper" else math.sqrt(2 * (k + 1) * x)
        if a == 0:
            return -math.expm1(-b * b / 2)
        try:
            p = float(stats.ncx2.cdf(b * b, 2, a * a))
        except OverflowError:
            p = 0.0
        if p < 1e-250:
            p = float(marcum_q1_mp(a, b, dps=25)[1])
        return p
    return -math.expm1(-x * x / 2) if fading == "paper" else -math.expm1(-x)


def mode_probabilities_quad_direct(uav, device, params=None, epsrel=1e-10):
    """(PU, PC) of ``method="exact"`` with both as integrals of non-negative integrands,
    ``PU = int_{R_th} (1 - Psi) f``, ``PC = P^c (1 - P^u) + int_{R_th} Psi f``, by adaptive
    quad with a *relative* tolerance, and ``1 - Psi = (1 - P_a) + P_a (1 - P_g)`` from the
    CDFs: the reference for tiny ``PU`` or ``PC`` (e.g. at a high BS power), where
    :func:`mode_probabilities_quad`'s ``P^u - int Psi f`` cancels."""
    p = as_params(params)
    x0 = np.asarray(p.bs_position)
    dev = (float(device[0]), float(device[1]), float(device[2]))
    p_los, xi_l, xi_n, k = link_parameters(uav, dev, p)
    pb, xbl, xbn, kb = link_parameters(uav, x0, p)
    xi_g = _ground_xi(dev, p)
    fad = p.fading
    one, two = 2.0 ** p.r_th - 1, 2.0 ** (2 * p.r_th) - 1

    def air(ex):
        return (pb * _sf_scipy(ex / xbl, kb, True, fad) + (1 - pb) * _sf_scipy(ex / xbn, kb, False, fad),
                pb * _cdf_scipy(ex / xbl, kb, True, fad) + (1 - pb) * _cdf_scipy(ex / xbn, kb, False, fad))

    def psi_pair(y):
        ex = 2.0 ** (2 * y) - 1.0
        pa, oa = air(ex)
        return pa * _sf_scipy(ex / xi_g, 0.0, False, fad), oa + pa * _cdf_scipy(ex / xi_g, 0.0, False, fad)

    ou = p_los * _cdf_scipy(one / xi_l, k, True, fad) + (1 - p_los) * _cdf_scipy(one / xi_n, k, False, fad)
    pa2, _ = air(two)
    pc = pa2 * _sf_scipy(two / xi_g, 0.0, False, fad)
    i_psi = i_cpsi = 0.0
    for los, xi, w, lo, hi, pts in _components((p_los, xi_l, xi_n, k), fad, p.r_th):
        for j in (0, 1):
            val, _ = integrate.quad(lambda y: psi_pair(y)[j] * _rate_pdf_scipy(y, xi, k, los, fad),
                                    lo, hi, points=pts, epsabs=0.0, epsrel=epsrel, limit=400)
            if j == 0:
                i_psi += w * val
            else:
                i_cpsi += w * val
    return i_cpsi, pc * ou + i_psi


# ---- mpmath: the same integral at 30+ digits -----------------------------------------
def mode_probabilities_mp(uav, device, params=None, method="exact", dps=30):
    """(PU, PC) at one point with every step in mpmath at ``dps`` digits (very slow)."""
    p = as_params(params)
    x0 = np.asarray(p.bs_position)
    d_link = link_parameters(uav, device, p)
    b_link = link_parameters(uav, x0, p)
    xi_g = _ground_xi(device, p)
    fad = p.fading
    with mp.workdps(dps + 10):
        def sf(x, k, los):
            x = mp.mpf(x)
            if los:
                b = x * mp.sqrt(2 * (k + 1)) if fad == "paper" else mp.sqrt(2 * (k + 1) * x)
                return marcum_q1_mp(mp.sqrt(2 * k), b, dps + 10)[0]
            return mp.exp(-x * x / 2) if fad == "paper" else mp.exp(-x)

        def pdf(y, xi, k, los):
            g = mp.mpf(2) ** y
            z = (g - 1) / xi
            jac = g * mp.log(2) / xi
            if fad == "paper":
                f = (2 * (k + 1) * z * mp.exp(-(k + 1) * z * z - k) * mp.besseli(0, 2 * mp.sqrt(k * (k + 1)) * z)
                     if los else z * mp.exp(-z * z / 2))
            else:
                f = ((k + 1) * mp.exp(-k - (k + 1) * z) * mp.besseli(0, 2 * mp.sqrt(k * (k + 1) * z))
                     if los else mp.exp(-z))
            return f * jac

        def psi(y):
            ex = mp.mpf(2) ** (2 * y) - 1
            pa = b_link[0] * sf(ex / b_link[1], mp.mpf(b_link[3]), True) + \
                (1 - mp.mpf(b_link[0])) * sf(ex / b_link[2], mp.mpf(b_link[3]), False)
            return pa * sf(ex / xi_g, 0, False)

        p_los, xi_l, xi_n, k = (mp.mpf(v) for v in d_link)
        one, two = mp.mpf(2) ** p.r_th - 1, mp.mpf(2) ** (2 * p.r_th) - 1
        pu = p_los * sf(one / xi_l, k, True) + (1 - p_los) * sf(one / xi_n, k, False)
        pc = (b_link[0] * sf(two / b_link[1], mp.mpf(b_link[3]), True)
              + (1 - mp.mpf(b_link[0])) * sf(two / b_link[2], mp.mpf(b_link[3]), False)) \
            * sf(two / xi_g, 0, False)
        y0 = mp.mpf(p.r_th) if method == "exact" else mp.mpf(0)
        total = mp.mpf(0)
        for los, xi, w in ((True, xi_l, p_los), (False, xi_n, 1 - p_los)):
            if w == 0:
                continue
            amp = mp.sqrt(k / (k + 1)) if los else (1 if fad == "paper" else mp.sqrt(0.5))
            sig = 1 / mp.sqrt(2 * (k + 1)) if los else amp
            to_y = (lambda r: mp.log(1 + xi * r, 2)) if fad == "paper" else \
                (lambda r: mp.log(1 + xi * r * r, 2))
            lo = max(to_y(max(amp - 14 * sig, 0)) if los else mp.mpf(0), y0)
            hi = to_y(amp + 15 * sig)
            if hi <= lo:
                continue
            nodes = [lo] + [to_y(amp + j * sig) for j in range(-6, 7)
                            if lo < to_y(max(amp + j * sig, 0)) < hi] + [hi]
            total += w * mp.quad(lambda y: psi(y) * pdf(y, xi, k, los), sorted(set(nodes)))
        pts_ = 1 - (1 - pu) * (1 - pc)
        if method == "exact":
            mu = pu - total
            return mu, pts_ - mu
        return pu * (1 - pc) + pu * pc * (1 - total), (1 - pu) * pc + pu * pc * total


# ---- Monte Carlo of the instantaneous rates ------------------------------------------
def _draw_zeta(k, los_mask, fading, rng, size):
    """Small-scale fading variable zeta of one link, LoS Rice / NLoS Rayleigh."""
    n = rng.standard_normal((2,) + size)
    k = np.broadcast_to(k, size)
    a = np.sqrt(k / (k + 1))
    s = np.sqrt(1 / (2 * (k + 1)))
    r_los = np.hypot(a + s * n[0], s * n[1])                   # Rice amplitude, Omega = 1
    r_nlos = np.hypot(n[0], n[1]) * (1.0 if fading == "paper" else math.sqrt(0.5))
    r = np.where(los_mask, r_los, r_nlos)
    return r if fading == "paper" else r * r


def sample_rates(uav, device, params=None, size=100_000, rng=None):
    """Draw ``(R^u, R^c)`` [bit/s/Hz] for one UAV/device pair, ``size`` independent frames.

    Per draw: the LoS state of the UAV-device and UAV-BS links (independent Bernoulli with
    the UMi-AV probabilities), the fading of each of the three links, then
    ``R^u = log2(1 + gamma_a(x_d, x))`` and ``R^c = min(R^c_a, R^c_g) / 2``.
    """
    p = as_params(params)
    if not isinstance(rng, np.random.Generator):
        raise TypeError("rng must be a numpy.random.Generator (np.random.default_rng(seed))")
    shape = (int(size),)
    x0 = np.asarray(p.bs_position)
    out = []
    for rx in (np.asarray(device, float), x0):
        p_los, xi_l, xi_n, k = link_parameters(uav, rx, p)
        los = rng.random(shape) < p_los
        zeta = _draw_zeta(k, los, p.fading, rng, shape)
        out.append(np.log2(1 + np.where(los, xi_l, xi_n) * zeta))
    kappa = _draw_zeta(0.0, np.zeros(shape, bool), p.fading, rng, shape)
    r_g = np.log2(1 + _ground_xi(device, p) * kappa)
    return out[0], np.minimum(out[1], r_g) / 2


def mode_probabilities_mc(uav, device, params=None, size=100_000, rng=None):
    """Monte Carlo ``(PU, PC)`` and their standard errors from :func:`sample_rates`.

    The protocol rule: U2D if ``R^u >= R_th`` and not (``R^c >= R_th`` and ``R^c > R^u``);
    cellular if ``R^c >= R_th`` and not (``R^u >= R_th`` and ``R^u >= R^c``).
    Returns ``(pu, pc, se_pu, se_pc)``.
    """
    p = as_params(params)
    ru, rc = sample_rates(uav, device, p, size, rng)
    u_ok, c_ok = ru >= p.r_th, rc >= p.r_th
    u2d = u_ok & ~(c_ok & (rc > ru))
    cell = c_ok & ~(u_ok & (ru >= rc))
    pu, pc = u2d.mean(), cell.mean()
    return pu, pc, math.sqrt(pu * (1 - pu) / size), math.sqrt(pc * (1 - pc) / size)
