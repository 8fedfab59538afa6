"""Successful-transmission probabilities, rate distributions and mode selection.

Paper Section II-C (eqs. 2-6) and Proposition 1; ``../shared/DESIGN.md`` §1 "STPs" and
"Mode selection".  All functions take positions ``(..., 3)`` [m] that broadcast
together and a :class:`~u2dmarkov.Params`; a single point in gives scalars out.

Mode selection (Proposition 1).  Allocated a subchannel, a UAV uses the mode that meets
``R_th``; if both do, the one with the higher rate.  With
``Psi(y) = P(R^c > y) = P_a(x0, x, 2y) P_g(x_d, x0, 2y)``:

* ``method="exact"`` (default) -- the event probabilities themselves:
  ``PU = P(R^u >= R_th, not (R^c > R^u)) = P^u - int_{R_th}^inf Psi(y) f_Ru(y) dy`` and
  ``PC = P_ts - PU`` (``R^c > R^u >= R_th`` implies ``R^c >= R_th``).
* ``method="paper"`` -- Proposition 1 as printed:
  ``PU = P^u (1 - P^c) + P^u P^c (1 - I)``, ``PC = (1 - P^u) P^c + P^u P^c I``,
  ``I = int_0^inf Psi(y) f_Ru(y) dy = P(R^c > R^u)``.  It multiplies ``P^u P^c`` by the
  *unconditional* ``P(R^u >= R^c)`` as if that event were independent of both rates
  exceeding ``R_th`` (DESIGN.md §2, erratum 1).

Both satisfy ``PU + PC = P_ts``.  The integrals are computed in the small-scale fading
amplitude ``r`` of the UAV-device link (``zeta = r`` in the paper convention, ``zeta = r^2``
in the power convention), one Gauss-Legendre rule per LoS/NLoS component over the window
holding all but ~1e-18 of that component's mass.  The printed rate densities ``f_R(y)``
of Proposition 1 are exactly this change of variables (``f_R(y) dy = f_r(r) dr``; checked
in the tests), so integrating in ``r`` integrates Proposition 1's integral where its mass is.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import fading as _fd
from ._validate import as_nonneg, as_params, as_positions, as_uav_positions, scalar_out
from .channel import air_geometry, los_probability, pathloss_ground, pathloss_los, pathloss_nlos

__all__ = ["stp_air", "stp_ground", "stp_u2d", "stp_cellular", "stp_total",
           "outage_u2d", "outage_cellular", "outage_total",
           "rate_sf_u2d", "rate_sf_cellular", "mode_probabilities", "MODE_METHODS"]

MODE_METHODS = ("exact", "paper")

#: Half-width of the integration window of a component, in standard units of the fading
#: amplitude: the mass left outside is below exp(-Z^2/2) ~ 1e-18, far under the 1e-8
#: accuracy the integral is held to.
_WINDOW_Z = 9.0
#: Gauss-Legendre nodes per panel of the mode-selection integral, and the panel edges in
#: standard units of each fading amplitude (see :func:`_breakpoints`).  Chosen by
#: measurement against an adaptive reference (analysis/bench_model.py).
_GL_NODES = 6
_RICE_STEPS = (-6.0, -4.0, -2.0, -1.0, 0.0, 1.0, 2.0, 4.0, 6.0)
_NLOS_STEPS = (0.25, 0.75, 1.5, 3.0, 5.0)
_PSI_RICE_STEPS = _RICE_STEPS
_PSI_NLOS_STEPS = _NLOS_STEPS
#: Psi's Rice factor is interpolated (cubic Hermite, exact derivatives) on this many grid
#: points per standard deviation of the amplitude: error ~ h^4 max|f''''|/384, measured
#: 7e-9 at 32 points and ~3e-11 at 128 (3.3e3 points a table); each table is checked against
#: ``_TABLE_TOL`` (100x under the 1e-8 the integral is held to).
_TABLE_PER_SIGMA = 128
_TABLE_TOL = 1e-10
#: Rounding allowance when a probability formed as a difference lands a hair outside [0, 1].
_ROUNDING = 1e-12


@dataclass(frozen=True)
class _AirLink:
    """Large-scale state of an air-to-ground link: LoS probability, mean SNRs, Rice K."""

    p_los: np.ndarray
    xi_los: np.ndarray  # linear SNR factor P_u / (N_0 10^(L_LoS/10))
    xi_nlos: np.ndarray
    k: np.ndarray       # linear Rician factor


def _air_link(rx, tx, p) -> _AirLink:
    d2d, d3d, h = air_geometry(rx, tx)
    snr0_db = p.p_uav_dbm - p.noise_dbm
    l_los = np.asarray(pathloss_los(d3d, h, p.fc_ghz))
    l_nlos = np.asarray(pathloss_nlos(d3d, h, p.fc_ghz))
    return _AirLink(p_los=np.asarray(los_probability(d2d, h), dtype=float),
                    xi_los=10.0 ** ((snr0_db - l_los) / 10.0),
                    xi_nlos=10.0 ** ((snr0_db - l_nlos) / 10.0),
                    k=np.asarray(p.rice_k_linear(h), dtype=float))


def _ground_xi(device, p):
    x0 = np.asarray(p.bs_position)
    d = np.linalg.norm(np.asarray(device, dtype=float) - x0, axis=-1)
    return 10.0 ** ((p.p_bs_dbm - p.noise_dbm - np.asarray(pathloss_ground(d, p.fc_ghz))) / 10.0)


def _air_sf(link: _AirLink, excess, fading):
    """``P_a`` with ``excess = 2^beta - 1`` (the SNR the link must exceed)."""
    return (link.p_los * _fd.rice_sf(excess / link.xi_los, link.k, fading)
            + (1.0 - link.p_los) * _fd.rayleigh_sf(excess / link.xi_nlos, fading))


def _air_cdf(link: _AirLink, excess, fading):
    """``1 - P_a`` from the CDFs directly: accurate when tiny (near the receiver)."""
    return (link.p_los * _fd.rice_cdf(excess / link.xi_los, link.k, fading)
            + (1.0 - link.p_los) * _fd.rayleigh_cdf(excess / link.xi_nlos, fading))


def _beta(beta, name="beta"):
    beta = as_nonneg(beta, name)
    return beta


def stp_air(rx, tx, beta, params=None):
    """Air-to-ground STP ``P_a(rx, tx, beta)``, eq. (4): ``P(log2(1 + gamma_a) > beta)``.

    .. math::
        P_a = P_{LoS}\\,(1 - F_{ri}(\\chi_{LoS})) + P_{NLoS}\\,(1 - F_{ra}(\\chi_{NLoS})),
        \\qquad \\chi = \\frac{(2^\\beta - 1) N_0 10^{0.1 L}}{P_u}

    Parameters
    ----------
    rx : array_like, shape (..., 3)
        Ground receiver (device, or the BS antenna ``(0, 0, h_bs)``) [m].
    tx : array_like, shape (..., 3)
        UAV position [m]; height in (22.5, 300].
    beta : array_like
        Rate threshold [bit/s/Hz], >= 0.
    params : Params, optional

    Returns
    -------
    p : ndarray or float
        Probability in [0, 1].

    References
    ----------
    Paper eqs. (2)-(4); 3GPP TR 36.777 Annex B (UMi-AV); Rician factor DESIGN.md §1.

    Examples
    --------
    >>> round(float(stp_air([0, 0, 0], [0, 0, 100], 1.0)), 6)
    1.0
    """
    p = as_params(params)
    rx = as_positions(rx, "rx")
    tx = as_uav_positions(tx, "tx")
    beta = _beta(beta)
    link = _air_link(rx, tx, p)
    return scalar_out(_air_sf(link, np.expm1(beta * np.log(2.0)), p.fading))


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
    device = as_positions(device, "device")
    beta = _beta(beta)
    xi_g = _ground_xi(device, p)
    return scalar_out(_fd.rayleigh_sf(np.expm1(beta * np.log(2.0)) / xi_g, p.fading))


def stp_u2d(uav, device, params=None):
    """U2D STP ``P^u = P_a(x_d, x, R_th)``.

    Examples
    --------
    >>> round(float(stp_u2d([-350, -150, 100], [-350, -150, 0])), 6)
    1.0
    """
    p = as_params(params)
    return stp_air(device, uav, p.r_th, p)


def stp_cellular(uav, device, params=None):
    """Cellular STP ``P^c = P_a(x0, x, 2 R_th) P_g(x_d, x0, 2 R_th)``.

    Examples
    --------
    >>> 0.0 <= float(stp_cellular([-150, -100, 100], [-350, -150, 0])) <= 1.0
    True
    """
    p = as_params(params)
    return scalar_out(np.asarray(stp_air(p.bs_position, uav, 2.0 * p.r_th, p))
                      * np.asarray(stp_ground(device, 2.0 * p.r_th, p)))


def stp_total(uav, device, params=None):
    """Total STP ``P_ts = 1 - (1 - P^u)(1 - P^c)``, the BS's ranking score (eq. 8).

    Examples
    --------
    >>> pu = stp_u2d([-150, -100, 100], [-350, -150, 0])
    >>> pt = stp_total([-150, -100, 100], [-350, -150, 0])
    >>> bool(pt >= pu)
    True
    """
    pu = np.asarray(stp_u2d(uav, device, params))
    pc = np.asarray(stp_cellular(uav, device, params))
    return scalar_out(1.0 - (1.0 - pu) * (1.0 - pc))


def outage_u2d(uav, device, params=None):
    """U2D outage ``1 - P^u``, from the fading CDFs (accurate down to ~1e-300).

    Examples
    --------
    >>> o = outage_u2d([-350, -150, 100], [-350, -150, 0])   # right above the device
    >>> bool(0.0 < o < 1e-12), float(stp_u2d([-350, -150, 100], [-350, -150, 0]))
    (True, 1.0)
    """
    p = as_params(params)
    link = _air_link(as_positions(device, "device"), as_uav_positions(uav, "uav"), p)
    return scalar_out(_air_cdf(link, np.expm1(p.r_th * np.log(2.0)), p.fading))


def outage_cellular(uav, device, params=None):
    """Cellular outage ``1 - P^c = o_a + o_g (1 - o_a)`` with both link outages from CDFs.

    Examples
    --------
    >>> bool(outage_cellular([0, 0, 60], [-350, -150, 0]) < 1e-3)
    True
    """
    p = as_params(params)
    uav = as_uav_positions(uav, "uav")
    device = as_positions(device, "device")
    two = np.expm1(2.0 * p.r_th * np.log(2.0))
    o_a = _air_cdf(_air_link(np.asarray(p.bs_position), uav, p), two, p.fading)
    o_g = _fd.rayleigh_cdf(two / _ground_xi(device, p), p.fading)
    return scalar_out(o_a + o_g * (1.0 - o_a))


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
    return scalar_out(np.asarray(outage_u2d(uav, device, params))
                      * np.asarray(outage_cellular(uav, device, params)))


def rate_sf_u2d(y, uav, device, params=None):
    """``P(R^u > y)`` with ``R^u = log2(1 + gamma_a(x_d, x))``: equals ``P_a(x_d, x, y)``.

    Examples
    --------
    >>> bool(rate_sf_u2d(0.0, [0, 0, 100], [0, 0, 0]) == 1.0)
    True
    """
    return stp_air(device, uav, y, params)


def rate_sf_cellular(y, uav, device, params=None):
    """``Psi(y) = P(R^c > y) = P_a(x0, x, 2y) P_g(x_d, x0, 2y)``, ``R^c = min(R^c_a, R^c_g)/2``.

    Examples
    --------
    >>> bool(rate_sf_cellular(0.0, [0, 0, 100], [-350, -150, 0]) == 1.0)
    True
    """
    p = as_params(params)
    y = _beta(y, "y")
    return scalar_out(np.asarray(stp_air(p.bs_position, uav, 2.0 * y, p))
                      * np.asarray(stp_ground(device, 2.0 * y, p)))


# ----------------------------------------------------------------------------------------
# Mode selection
# ----------------------------------------------------------------------------------------

def _gl_rule(nodes):
    """Gauss-Legendre nodes and weights on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(nodes)
    return (x + 1.0) / 2.0, w / 2.0


_RULE = _gl_rule(_GL_NODES)


def _rice_amp(k):
    """Mean-ish amplitude ``A`` and spread ``sigma`` of a Rice amplitude with Omega = 1."""
    return np.sqrt(k / (k + 1.0)), 1.0 / np.sqrt(2.0 * (k + 1.0))


def _nlos_sigma(fading):
    return 1.0 if fading == "paper" else np.sqrt(0.5)  # E r^2 = 2 (paper) or 1 (power)


def _amplitude_window(k, nlos, fading):
    """Amplitude window [lo, hi] holding all but ~exp(-Z^2/2) of the fading mass."""
    if nlos:
        hi = _nlos_sigma(fading) * np.sqrt(_WINDOW_Z ** 2 + 2.0 * np.log(_WINDOW_Z))
        return np.zeros_like(k), np.broadcast_to(hi, k.shape)
    a, s = _rice_amp(k)
    return np.maximum(a - _WINDOW_Z * s, 0.0), a + (_WINDOW_Z + 1.0) * s


def _amplitude_pdf(r, k, nlos, fading):
    if nlos:
        if fading == "paper":
            return r * np.exp(-0.5 * r * r)
        return 2.0 * r * np.exp(-r * r)
    # Rice amplitude with Omega = 1 in both conventions
    return _via_tables(r, k, lambda x, kk: _fd.rice_pdf(x, kk, "paper"),
                       lambda tab, x: tab.pdf(x))


def _zeta_from_amplitude(r, fading):
    return r if fading == "paper" else r * r


def _amplitude_from_excess(excess, xi, fading):
    """The U2D amplitude r at which ``2^(2 R^u) - 1 = s (2 + s)`` equals ``excess``."""
    s = excess / (np.sqrt(1.0 + excess) + 1.0)       # s = sqrt(1 + e) - 1, no cancellation
    zeta = s / xi
    return zeta if fading == "paper" else np.sqrt(zeta)


def _breakpoints(k, nlos, xi_comp, bs, xi_g, fading):
    """Panel edges (..., B) in the U2D amplitude: the density's bump and Psi's transitions.

    Psi(y) is a product of survival functions, each of which falls from ~1 to ~0 over a
    range of the U2D amplitude that can be far narrower than the density's window; a
    fixed rule over the window misses such a step.  Edges are placed at the density's
    centre and spread and at the points where each factor of Psi passes its own centre
    and spread, mapped back to the amplitude.
    """
    edges = []
    if nlos:
        sig = _nlos_sigma(fading)
        edges += [sig * c * np.ones_like(k) for c in _NLOS_STEPS]
    else:
        a, s = _rice_amp(k)
        edges += [a + c * s for c in _RICE_STEPS]
    # Psi's LoS factor Q1(sqrt(2K'), .): its amplitude variable passes A' + c sigma'.
    a_b, s_b = _rice_amp(bs.k)
    for c in _PSI_RICE_STEPS:
        amp = np.maximum(a_b + c * s_b, 0.0)
        x = _zeta_from_amplitude(amp, fading)
        edges.append(_amplitude_from_excess(x * bs.xi_los, xi_comp, fading))
    # Psi's Rayleigh factors (BS NLoS and ground): their amplitude passes sigma * c.
    for xi_r in (bs.xi_nlos, xi_g):
        for c in _PSI_NLOS_STEPS:
            x = _zeta_from_amplitude(_nlos_sigma(fading) * c, fading)
            edges.append(_amplitude_from_excess(x * xi_r, xi_comp, fading))
    return np.stack(np.broadcast_arrays(*edges), axis=-1)


def _rice_pdf_slope(r, k):
    r"""d/dr of the Rice amplitude density (Omega = 1), folded so nothing overflows.

    .. math:: f'(r) = 2(K+1) e^{-(\sqrt{K+1} r - \sqrt K)^2}
              [i_0(cr)(1 - 2(K+1) r^2) + c r\, i_1(cr)], \quad c = 2\sqrt{K(K+1)}

    with ``i_n`` the exponentially scaled Bessel functions.
    """
    from scipy.special import i0e, i1e

    c = 2.0 * np.sqrt(k * (k + 1.0))
    z = c * r
    env = 2.0 * (k + 1.0) * np.exp(-(np.sqrt(k + 1.0) * r - np.sqrt(k)) ** 2)
    return env * (i0e(z) * (1.0 - 2.0 * (k + 1.0) * r * r) + z * i1e(z))


class _RiceTable:
    """Survival and density of a Rice amplitude (Omega = 1) with one fixed K, interpolated.

    Cubic Hermite on a uniform grid in the amplitude ``r`` of spacing
    ``sigma / _TABLE_PER_SIGMA`` over ``A +- 13 sigma``, with exact values and exact
    derivatives; outside it the survival is 1 or 0 and the density 0, to within
    ``exp(-84)``.  Built once per K and checked at the mid-points against the direct
    evaluation: a table missing ``_TABLE_TOL`` raises instead of being used.
    """

    def __init__(self, k):
        a, s = _rice_amp(np.float64(k))
        self.lo = max(float(a - 13.0 * s), 0.0)
        self.h = float(s) / _TABLE_PER_SIGMA
        n = int(np.ceil((float(a + 13.0 * s) - self.lo) / self.h)) + 1
        r = self.lo + self.h * np.arange(n)
        self.hi = float(r[-1])
        pdf = _fd.rice_pdf(r, k, "paper")
        self._sf = (_fd.rice_sf(r, k, "paper"), -pdf * self.h)
        self._pdf = (pdf, _rice_pdf_slope(r, k) * self.h)
        mid = r[:-1] + self.h / 2
        err_sf = np.max(np.abs(self._eval(mid, self._sf, 0.0) - _fd.rice_sf(mid, k, "paper")))
        err_pdf = np.max(np.abs(self._eval(mid, self._pdf, 0.0) - _fd.rice_pdf(mid, k, "paper")))
        if not (err_sf <= _TABLE_TOL and err_pdf <= _TABLE_TOL * np.max(pdf)):
            raise FloatingPointError(f"Rice table for K={k!r} misses {_TABLE_TOL}: "
                                     f"sf {err_sf!r}, pdf {err_pdf!r}")

    def _eval(self, r, table, above):
        f, d = table
        u = (np.clip(r, self.lo, self.hi) - self.lo) / self.h
        i = np.minimum(u.astype(np.intp), f.size - 2)
        t = u - i
        f0, f1, d0, d1 = f[i], f[i + 1], d[i], d[i + 1]
        out = f0 + t * (d0 + t * (3.0 * (f1 - f0) - 2.0 * d0 - d1
                                  + t * (2.0 * (f0 - f1) + d0 + d1)))
        out[r >= self.hi] = above
        out[r < self.lo] = f[0] if table is self._sf else 0.0
        return out

    def sf(self, x, fading):
        """``P(zeta > x)``: ``zeta = r`` (paper) or ``r^2`` (power)."""
        return self._eval(x if fading == "paper" else np.sqrt(x), self._sf, 0.0)

    def pdf(self, r):
        """Density of the amplitude ``r``."""
        return self._eval(r, self._pdf, 0.0)


_TABLES: dict = {}


def _via_tables(x, k, direct, tabled):
    """``tabled(table, x)`` when all of ``k`` is one value (the constant-K model), else
    ``direct(x, k)`` (the height-dependent K model gives every height its own K)."""
    if k.size == 0 or k.min() != k.max():
        return direct(x, k)
    key = float(k.flat[0])
    if key not in _TABLES:
        if len(_TABLES) >= 64:
            _TABLES.clear()
        _TABLES[key] = _RiceTable(key)
    return tabled(_TABLES[key], x)


def _expected_psi(snr_th, link_d, xi_comp, nlos, bs_link, xi_g, fading):
    """``E[Psi(R^u); R^u >= log2(1 + snr_th)]`` within one LoS/NLoS component.

    ``xi_comp`` is the component's mean-SNR factor of the UAV-device link.  The integral
    runs over that link's fading amplitude r, composite Gauss-Legendre between the
    sorted :func:`_breakpoints` clipped to the component's window above ``r_th``.
    """
    k = link_d.k
    lo, hi = _amplitude_window(k, nlos, fading)
    zeta_th = snr_th / xi_comp
    r_th = zeta_th if fading == "paper" else np.sqrt(zeta_th)
    lo = np.maximum(lo, r_th)
    hi = np.maximum(hi, lo)
    inner = _breakpoints(k, nlos, xi_comp, bs_link, xi_g, fading)
    edges = np.sort(np.clip(np.concatenate([lo[..., None], inner, hi[..., None]], axis=-1),
                            lo[..., None], hi[..., None]), axis=-1)
    width = np.diff(edges, axis=-1)                           # (..., P)
    # Evaluate only the live panels (a feature outside the window clips to zero width):
    # gather their nodes into one flat vector, integrate, scatter back by point.
    shape = width.shape[:-1]
    n_pts = int(np.prod(shape))
    width = width.reshape(n_pts, -1)
    point, panel = np.nonzero(width > 0.0)
    x, w = _RULE
    r = (edges.reshape(n_pts, -1)[point, panel][:, None]
         + width[point, panel][:, None] * x).ravel()           # live nodes
    node_pt = np.repeat(point, x.size)
    s = xi_comp.reshape(-1)[node_pt] * _zeta_from_amplitude(r, fading)  # instantaneous SNR
    excess = s * (2.0 + s)                                    # 2^(2 R^u) - 1, no cancellation
    bs = _FlatLink(bs_link, node_pt)
    psi = (bs.p_los * _via_tables(excess / bs.xi_los, bs.k,
                                  lambda x, k: _fd.rice_sf(x, k, fading),
                                  lambda tab, x: tab.sf(x, fading))
           + (1.0 - bs.p_los) * _fd.rayleigh_sf(excess / bs.xi_nlos, fading))
    psi *= _fd.rayleigh_sf(excess / xi_g.reshape(-1)[node_pt], fading)
    psi *= _amplitude_pdf(r, k.reshape(-1)[node_pt], nlos, fading)
    psi *= np.repeat(width[point, panel], x.size) * np.tile(w, point.size)
    return np.bincount(node_pt, weights=psi, minlength=n_pts).reshape(shape)


class _FlatLink:
    """An :class:`_AirLink`'s arrays gathered at the live quadrature nodes."""

    def __init__(self, link, index):
        self.p_los = np.broadcast_to(link.p_los, link.xi_los.shape).reshape(-1)[index]
        self.xi_los = link.xi_los.reshape(-1)[index]
        self.xi_nlos = link.xi_nlos.reshape(-1)[index]
        self.k = np.broadcast_to(link.k, link.xi_los.shape).reshape(-1)[index]


def _check_probability(x, name):
    """Rounding allowance only: a value further outside [0, 1] is a bug, never clipped."""
    if np.any(x < -_ROUNDING) or np.any(x > 1.0 + _ROUNDING) or not np.all(np.isfinite(x)):
        raise FloatingPointError(f"internal error: {name} left [0, 1] beyond rounding "
                                 f"(min {np.nanmin(x)!r}, max {np.nanmax(x)!r})")
    return np.clip(x, 0.0, 1.0)


def _mode_kernel(uav, device, p, method):
    """(PU, PC, P^u, P^c) for validated, broadcast arrays ``uav``, ``device``."""
    uav, device = np.broadcast_arrays(uav, device)
    link_d = _air_link(device, uav, p)
    link_b = _air_link(np.asarray(p.bs_position), uav, p)
    xi_g = _ground_xi(device, p)
    fading = p.fading
    one = np.expm1(p.r_th * np.log(2.0))
    two = np.expm1(2.0 * p.r_th * np.log(2.0))
    pu = _air_sf(link_d, one, fading)
    pc = _air_sf(link_b, two, fading) * _fd.rayleigh_sf(two / xi_g, fading)
    snr_th = one if method == "exact" else 0.0
    integral = (link_d.p_los * _expected_psi(snr_th, link_d, link_d.xi_los, False,
                                             link_b, xi_g, fading)
                + (1.0 - link_d.p_los) * _expected_psi(snr_th, link_d, link_d.xi_nlos, True,
                                                       link_b, xi_g, fading))
    pts = 1.0 - (1.0 - pu) * (1.0 - pc)
    if method == "exact":
        mode_u = _check_probability(pu - integral, "PU")
        mode_c = _check_probability(pts - mode_u, "PC")
    else:
        i_paper = _check_probability(integral, "P(R^c > R^u)")
        both = pu * pc
        mode_u = pu * (1.0 - pc) + both * (1.0 - i_paper)
        mode_c = (1.0 - pu) * pc + both * i_paper
    return mode_u, mode_c, pu, pc


def mode_probabilities(uav, device, params=None, method="exact"):
    """Probabilities of success in U2D / cellular mode given a subchannel (Proposition 1).

    .. math::
        \\mathbb{P}^u = P^u - \\int_{R_{th}}^\\infty \\Psi(y) f_{R^u}(y)\\,dy, \\quad
        \\mathbb{P}^c = P_{ts} - \\mathbb{P}^u \\qquad (\\texttt{method="exact"})

        \\mathbb{P}^u = P^u(1-P^c) + P^u P^c (1 - I), \\quad
        \\mathbb{P}^c = (1-P^u) P^c + P^u P^c I, \\quad
        I = \\int_0^\\infty \\Psi(y) f_{R^u}(y)\\,dy \\qquad (\\texttt{method="paper"})

    Parameters
    ----------
    uav : array_like, shape (..., 3)
        UAV positions [m], heights in (22.5, 300].
    device : array_like, shape (..., 3)
        Device positions [m] on the ground; broadcast with ``uav``.
    params : Params, optional
        System parameters; ``params.fading`` selects the fading convention.
    method : {"exact", "paper"}
        ``"exact"`` (default): the joint-event probabilities.  ``"paper"``: Proposition 1
        as printed (an approximation; DESIGN.md §2 erratum 1).

    Returns
    -------
    (PU, PC) : tuple of ndarray or float
        ``PU + PC = P_ts``; each in [0, 1].

    References
    ----------
    Paper Proposition 1 and Appendix A; DESIGN.md §1 "Mode selection".

    Examples
    --------
    >>> pu, pc = mode_probabilities([-150, -100, 100], [-350, -150, 0])
    >>> round(float(pu), 4), round(float(pc), 4)
    (0.9117, 0.0843)
    """
    p = as_params(params)
    if method not in MODE_METHODS:
        raise ValueError(f"method must be one of {MODE_METHODS}, got {method!r}")
    uav = as_uav_positions(uav, "uav")
    device = as_positions(device, "device")
    mode_u, mode_c, _, _ = _mode_kernel(uav, device, p, method)
    return scalar_out(mode_u), scalar_out(mode_c)
