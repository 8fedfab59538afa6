r"""The compiled per-point link kernel behind every consumer of the model.

For a UAV at ``x`` serving its device ``x_d`` (paper Section II-C, eqs. 2-6, Proposition 1)
the kernel computes, per point and in one pass:

* the geometry and large-scale state of the two air-to-ground links (UAV-device and
  UAV-BS): LoS probability (eq. 3), mean SNR factors ``xi_LoS``, ``xi_NLoS`` (eq. 2 with
  TR 36.777 Table B-2), Rice factor ``K``; and the ground link's ``xi_g`` (eqs. 5-6);
* from **one** Marcum evaluation per link both tails, so the STPs ``P^u``, ``P^c``
  (eqs. 4-6) and the outages ``1 - P^u``, ``1 - P^c`` come together, each accurate down
  to ~1e-300 (the outage ranks the UAVs in eq. 8, where ``P_ts`` rounds to 1);
* the mode probabilities given a subchannel ``PU``, ``PC`` (Proposition 1,
  ``method="exact"`` or ``"paper"``).

The path from ``Params`` to the numbers: :func:`_link_arrays` (the Python entry, for
validated ``(..., 3)`` arrays) turns ``params`` into the constants vector of
:func:`_constants` (and the Rice table of its ``K``), then :func:`_link_loop` runs
:func:`_link_point` on every point.  The kernel's scalar pieces that are also the public
formulas' kernels keep their one home: the channel geometry and path losses in
:mod:`u2dmarkov.model.channel`, the fading tails in :mod:`u2dmarkov.model.fading`, the
Marcum function in :mod:`u2dmarkov.model.marcum`.  The public types and the one builder
of the per-frame and per-cycle link state are :mod:`u2dmarkov.model.link`'s; nothing
outside the model layer calls this module.

**The mode-selection integral.**  With ``Psi(y) = P(R^c > y)``,

.. math::
    \mathbb{P}^u = \int_{R_{th}}^\infty (1 - \Psi(y)) f_{R^u}(y)\,dy, \qquad
    \mathbb{P}^c = P^c (1 - P^u) + \int_{R_{th}}^\infty \Psi(y) f_{R^u}(y)\,dy
    \quad (\texttt{method="exact"}),

both integrands non-negative, so a tiny ``PU`` or ``PC`` (e.g. at a BS power of 46 dBm
and above, where cellular nearly always wins) is computed accurately instead of as a
difference that rounding and quadrature error can push below 0 (v0.1.0 raised there).
``1 - Psi`` is formed from the CDFs (``o_a + P_a o_g``), never as ``1 - Psi``.  The
integral is evaluated in the fading amplitude ``r`` of the UAV-device link, one LoS/NLoS
component at a time, over the window holding all but ~1e-18 of that component's mass:
each point gets its own panel edges, at the density's bump and at every factor of Psi's
transition mapped back to the amplitude, with 6 Gauss-Legendre nodes per live panel
(the rule of v0.1.0, unchanged; measured max error 1e-9 against adaptive quad).  Both
integrals of a component are then scaled by ``S/Q``, the component's exact tail mass
above ``r_th`` (from the Marcum / Rayleigh tail) over the rule's value of it, so that
``PU + PC = P_ts`` holds to rounding.  The correction is the rule's own error on the
density: up to ~1e-8 absolute where a wide tail panel carries the component (the NLoS
window's last panel, 5-9.1 sigma), and it cancels that error wherever Psi is smooth on the
panel (measured: max error 1.1e-10 against adaptive quad at such thresholds, against
~1e-8 for the unscaled rule).  Where the window above ``r_th`` is empty (``S`` below
~1e-18, the mass outside the window), the mass is split by ``Psi`` at ``r_th``.
``method="paper"`` integrates from ``r = 0`` and combines as printed:
``PU = P^u (1 - P^c) + P^u P^c (1 - I)``, ``PC = (1 - P^u) P^c + P^u P^c I`` with
``I = P(R^c > R^u)``.

**Rice tables** (constant ``K``).  Psi's Rice factor and the Rice density at the nodes
come from cubic Hermite tables with exact derivatives over ``A +- 13 sigma`` of the
amplitude (128 points per sigma), checked at build time to :data:`TABLE_TOL`; they are
kept in the bounded cache :func:`rice_table` (LRU, :data:`RICE_TABLE_CACHE_SIZE` entries).
With ``rice_k_model="height"`` every height has its own ``K`` and the kernel evaluates the
Marcum function and the density directly at every node.  Either way the rule depends only
on the point and ``params`` (decided: never on the batch), so a point's value does not
depend on its batch-mates, bit for bit.

References
----------
Paper Section II-C (eqs. 2-6), Proposition 1 and Appendix A; docs/model.md; docs/errata.md,
erratum 1 (Proposition 1 as printed) and erratum 5 (the appendix's product of marginals).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .channel import _air_geometry, _los_probability, _pathlosses
from .fading import _rayleigh_tails, _rice_pdf, _rice_tails
from .marcum import _i0e, _i1e
from .params import Params, RICE_K_HEIGHT
from ..util.checks import broadcast, frozen, kernel_input
from ..util.jit import JIT_OPTIONS

__all__ = ["MODE_METHODS", "RiceTable", "rice_table", "RICE_TABLE_CACHE_SIZE", "TABLE_TOL"]

#: Forms of Proposition 1: the exact joint event (default) or the printed formula.
MODE_METHODS = ("exact", "paper")
_METHOD_CODE = {None: 0, "exact": 1, "paper": 2}

#: Half-width of the integration window of a component, in standard units of the fading
#: amplitude: the mass left outside is below exp(-Z^2/2) ~ 1e-18, far under the 1e-8
#: accuracy the integral is held to.
_WINDOW_Z = 9.0
#: Gauss-Legendre rule per panel (6 nodes on [0, 1]) and the panel edges in standard units
#: of each fading amplitude (chosen by measurement against an adaptive reference,
#: analysis/bench_model.py).
_GL_X, _GL_W = np.polynomial.legendre.leggauss(6)
_GL_X = (_GL_X + 1.0) / 2.0
_GL_W = _GL_W / 2.0
_RICE_STEPS = np.array([-6.0, -4.0, -2.0, -1.0, 0.0, 1.0, 2.0, 4.0, 6.0])
#: The LoS density's panel edges with the window's ends: ``A + c sigma``.
_STD_C = np.concatenate([[-_WINDOW_Z], _RICE_STEPS, [_WINDOW_Z + 1.0]])
_NLOS_STEPS = np.array([0.25, 0.75, 1.5, 3.0, 5.0])
_MAX_EDGES = 2 + _RICE_STEPS.size * 2 + 2 * _NLOS_STEPS.size
#: Rice tables: grid points per standard deviation of the amplitude (error ~ h^4 f''''/384,
#: measured 7e-9 at 32 points and ~3e-11 at 128), half-width in sigmas, and the build-time
#: check at the mid-points (100x under the 1e-8 the integral is held to).
_TABLE_PER_SIGMA = 128
_TABLE_HALF_WIDTH = 13.0
TABLE_TOL = 1e-10
#: Entries of the bounded table cache (one per distinct constant K in use; ~160 kB each).
RICE_TABLE_CACHE_SIZE = 16
#: Mean-SNR factors are clamped to [1e-300, 1e300] (a huge distance gives a path loss of
#: thousands of dB): every STP is 0 or 1 to double precision long before the clamp.
_DB_CLAMP = 3000.0
_K_SLOPE, _K_OFFSET = RICE_K_HEIGHT
_LN2 = math.log(2.0)
_LN10_10 = math.log(10.0) / 10.0
#: exp(-y) is exactly 0.0 in double precision for y above this (exp(-745.14) is the
#: smallest subnormal).
_EXP_ZERO = 746.0
#: Below this, ``1 - e^-y`` comes from its series (the first omitted term is < 1e-22 y).
_EXPM1_SERIES = 1e-4
_NLOS_HI = math.sqrt(_WINDOW_Z ** 2 + 2.0 * math.log(_WINDOW_Z))

# Layout of the constants vector of the kernels (one per (params, method)).
(_C_HBS, _C_SNR_U, _C_SNR_B, _C_LFC, _C_ONE, _C_TWO, _C_POWER, _C_K, _C_KMODEL, _C_METHOD,
 _C_TLO, _C_TINV, _C_TN, _C_TAB, _C_SIZE) = range(15)
# Columns of the kernel's output per point.
(_O_PU_STP, _O_OUT_U, _O_PC_STP, _O_OUT_C, _O_MODE_U, _O_MODE_C, _N_OUT) = range(7)
# Columns of the large-scale output per point: (P_LoS, xi_LoS, xi_NLoS) of the UAV-device
# link, the same of the UAV-BS link, the Rice factor K and the ground link's xi_g.
(_L_LOS_U, _L_XLOS_U, _L_XNLOS_U, _L_LOS_B, _L_XLOS_B, _L_XNLOS_B, _L_K, _L_XI_G,
 _N_LARGE) = range(9)


# --------------------------------------------------------------------------- link scalars
@njit(**JIT_OPTIONS)
def _db_to_linear(db):
    """``10^(db/10)``, the dB value clamped to ``+-_DB_CLAMP`` (as ``exp``: cheaper than pow)."""
    return math.exp(min(max(db, -_DB_CLAMP), _DB_CLAMP) * _LN10_10)


@njit(**JIT_OPTIONS)
def _rice_k(lg_h, c):
    """Linear Rician factor: the constant one, or ``K_dB(h) = 4.217 lg h + 5.787``."""
    if c[_C_KMODEL] == 0.0:
        return c[_C_K]
    return 10.0 ** ((_K_SLOPE * lg_h + _K_OFFSET) / 10.0)


@njit(**JIT_OPTIONS)
def _air(u, rx, ry, rz, lg_h, c):
    """``(P_LoS, xi_LoS, xi_NLoS)`` of the link from the UAV ``u`` to ``(rx, ry, rz)``."""
    d2d, d3d = _air_geometry(u[0], u[1], u[2], rx, ry, rz)
    _, pl_los, pl_nlos = _pathlosses(d3d, lg_h, c[_C_LFC])
    return (_los_probability(d2d, lg_h), _db_to_linear(c[_C_SNR_U] - pl_los),
            _db_to_linear(c[_C_SNR_U] - pl_nlos))


@njit(**JIT_OPTIONS)
def _air_tails(p_los, xi_los, xi_nlos, k, excess, power):
    """``(P_a, 1 - P_a)`` of an air link for the SNR ``excess = 2^beta - 1`` (eq. 4)."""
    s_l, c_l = _rice_tails(excess / xi_los, k, power)
    s_n, c_n = _rayleigh_tails(excess / xi_nlos, power)
    return p_los * s_l + (1.0 - p_los) * s_n, p_los * c_l + (1.0 - p_los) * c_n


@njit(**JIT_OPTIONS)
def _ground_xi(d, c):
    """``xi_g`` of the BS -> device link (free-space loss, BS power; eqs. 5-6)."""
    dist = math.hypot(math.hypot(d[0], d[1]), d[2] - c[_C_HBS])
    return _db_to_linear(c[_C_SNR_B] - _pathlosses(dist, 2.0, c[_C_LFC])[0])


# --------------------------------------------------------------------------- Rice tables
@njit(**JIT_OPTIONS)
def _rice_amp(k):
    """Centre ``A`` and spread ``sigma`` of a Rice amplitude with ``Omega = 1``."""
    return math.sqrt(k / (k + 1.0)), 1.0 / math.sqrt(2.0 * (k + 1.0))


@njit(**JIT_OPTIONS)
def _rice_pdf_slope(r, k):
    r"""d/dr of the Rice amplitude density (Omega = 1), folded so nothing overflows.

    .. math:: f'(r) = 2(K+1) e^{-(\sqrt{K+1} r - \sqrt K)^2}
              [i_0(cr)(1 - 2(K+1) r^2) + c r\, i_1(cr)], \quad c = 2\sqrt{K(K+1)}
    """
    cc = 2.0 * math.sqrt(k * (k + 1.0))
    z = cc * r
    t = math.sqrt(k + 1.0) * r - math.sqrt(k)
    env = 2.0 * (k + 1.0) * math.exp(-t * t)
    return env * (_i0e(z) * (1.0 - 2.0 * (k + 1.0) * r * r) + z * _i1e(z))


@njit(inline="always", **JIT_OPTIONS)   # hot: inlined, measured 1.2-1.4x
def _hermite(f, d, i, t):
    f0 = f[i]
    f1 = f[i + 1]
    d0 = d[i]
    d1 = d[i + 1]
    return f0 + t * (d0 + t * (3.0 * (f1 - f0) - 2.0 * d0 - d1
                               + t * (2.0 * (f0 - f1) + d0 + d1)))


@njit(**JIT_OPTIONS)
def _build_table(k, lo, h, n):
    """Rows sf, h sf', cdf, h cdf', pdf, h pdf' of the amplitude law on ``lo + h i``;
    returns the table and the largest mid-point errors (sf/cdf absolute, pdf relative to
    its maximum)."""
    tab = np.empty((6, n))
    for i in range(n):
        r = lo + h * i
        sf, cdf = _rice_tails(r, k, False)
        pdf = _rice_pdf(r, k, False)
        tab[0, i] = sf
        tab[1, i] = -pdf * h
        tab[2, i] = cdf
        tab[3, i] = pdf * h
        tab[4, i] = pdf
        tab[5, i] = _rice_pdf_slope(r, k) * h
    err_tail = 0.0
    err_pdf = 0.0
    peak = 0.0
    for i in range(n - 1):
        r = lo + h * (i + 0.5)
        sf, cdf = _rice_tails(r, k, False)
        pdf = _rice_pdf(r, k, False)
        err_tail = max(err_tail, abs(_hermite(tab[0], tab[1], i, 0.5) - sf),
                       abs(_hermite(tab[2], tab[3], i, 0.5) - cdf))
        err_pdf = max(err_pdf, abs(_hermite(tab[4], tab[5], i, 0.5) - pdf))
        peak = max(peak, pdf)
    return tab, err_tail, err_pdf / peak


@dataclass(frozen=True)
class RiceTable:
    """Cubic Hermite table of a Rice amplitude law (``Omega = 1``) at one ``K``.

    Attributes
    ----------
    k : float
        Linear Rician factor.
    lo, step : float
        Grid ``lo + step * i`` [amplitude], ``step = sigma / 128``.
    values : ndarray, shape (6, n)
        Rows ``sf, step*sf', cdf, step*cdf', pdf, step*pdf'`` (read-only).
    error_tails, error_pdf : float
        Largest mid-point errors measured at build time (absolute for the tails, relative
        to the density's maximum), both ``<= TABLE_TOL``.
    """

    k: float
    lo: float
    step: float
    values: np.ndarray
    error_tails: float
    error_pdf: float


@functools.lru_cache(maxsize=RICE_TABLE_CACHE_SIZE)
def rice_table(k: float) -> RiceTable:
    """The table of the Rice amplitude law at linear factor ``k`` (bounded LRU cache).

    Built in ~2 ms and checked at every grid mid-point against the direct evaluation;
    ``rice_table.cache_info()`` / ``rice_table.cache_clear()`` inspect or empty the cache.
    A table is a pure function of ``k``, so a rebuilt one is bit-identical.

    Examples
    --------
    >>> t = rice_table(10 ** 1.5)
    >>> t.values.shape[0], t.error_tails <= TABLE_TOL
    (6, True)
    """
    k = float(k)
    a, s = _rice_amp(k)
    lo = max(a - _TABLE_HALF_WIDTH * s, 0.0)
    h = s / _TABLE_PER_SIGMA
    n = int(math.ceil((a + _TABLE_HALF_WIDTH * s - lo) / h)) + 1
    tab, err_tails, err_pdf = _build_table(k, lo, h, n)
    if not (err_tails <= TABLE_TOL and err_pdf <= TABLE_TOL):   # never for K in Params' range
        raise RuntimeError(f"internal error: Rice table for K={k!r} misses TABLE_TOL = "
                           f"{TABLE_TOL}: tails {err_tails!r}, pdf {err_pdf!r}")
    return RiceTable(k, lo, h, frozen(tab), float(err_tails), float(err_pdf))


_NO_TABLE = frozen(np.zeros((6, 2)))                 # read-only, as the real ones: one
_NO_MEMO = frozen(np.zeros((_STD_C.size - 1, _GL_X.size)))   # compilation for both models


@functools.lru_cache(maxsize=64)
def _constants(p: Params, method):
    """Constants vector, table and density memo of the kernels for ``(params, method)``."""
    c = np.zeros(_C_SIZE)
    c[_C_HBS] = p.h_bs
    c[_C_SNR_U] = p.p_uav_dbm - p.noise_dbm
    c[_C_SNR_B] = p.p_bs_dbm - p.noise_dbm
    c[_C_LFC] = 20.0 * math.log10(p.fc_ghz)
    c[_C_ONE] = math.expm1(p.r_th * _LN2)
    c[_C_TWO] = math.expm1(2.0 * p.r_th * _LN2)
    c[_C_POWER] = p.fading == "power"
    c[_C_K] = 10.0 ** (p.rice_k_db / 10.0)
    c[_C_KMODEL] = p.rice_k_model == "height"
    c[_C_METHOD] = _METHOD_CODE[method]
    tab, std_fw = _NO_TABLE, _NO_MEMO
    if p.rice_k_model == "constant":
        t = rice_table(c[_C_K])
        tab = t.values
        c[_C_TLO], c[_C_TINV], c[_C_TN], c[_C_TAB] = t.lo, 1.0 / t.step, tab.shape[1], 1.0
        std_fw = _std_panels(c[_C_K], tab, c)
        std_fw.setflags(write=False)
    c.setflags(write=False)
    return c, tab, std_fw


# --------------------------------------------------------------------------- the integral
@njit(inline="always", **JIT_OPTIONS)   # hot: inlined, measured 1.2-1.4x
def _exp_tails(y):
    """``(e^-y, 1 - e^-y)`` for ``y >= 0`` with one transcendental, each accurate."""
    if y > _LN2:
        e = math.exp(-y)
        return e, 1.0 - e
    if y < _EXPM1_SERIES:                # -expm1(-y) by 4 terms of its series: the 5th,
        m = y * (1.0 - y * (0.5 - y * (1.0 / 6.0 - y * (1.0 / 24.0))))   # y^5/120, < 1e-22 y
        return 1.0 - m, m
    m = -math.expm1(-y)
    return 1.0 - m, m


@njit(**JIT_OPTIONS)
def _amplitude_from_excess(excess, inv_xi, power):
    """The U2D amplitude ``r`` at which ``2^(2 R^u) - 1 = s (2 + s)`` equals ``excess``
    (``inv_xi`` the reciprocal of the U2D component's SNR factor)."""
    root = math.sqrt(1.0 + excess)
    s = root - 1.0 if excess > 1.0 else excess / (root + 1.0)   # sqrt(1 + e) - 1, exactly
    z = s * inv_xi
    return math.sqrt(z) if power else z


@njit(inline="always", **JIT_OPTIONS)   # hot: inlined, measured 1.2-1.4x
def _psi_pair(r, xi_comp, k, pb, inv_xlb, inv_xnb, inv_xg, tab, power, use_tab, tlo, tinv,
              tn1):
    """``(Psi, 1 - Psi)`` at the U2D amplitude ``r``: ``Psi = P_a(x0, x, 2y) P_g(2y)`` with
    ``2^(2y) - 1 = s (2 + s)``, ``s = xi_comp zeta(r)``; ``1 - Psi = o_a + P_a o_g``.

    ``inv_*`` are the reciprocals of the BS link's and the ground link's SNR factors.  The
    table's LoS factor interpolates whichever tail is the smaller one at the cell (the
    other is its complement, without cancellation).  The loop-invariant ``power``,
    ``use_tab`` and the table's ``tlo``, ``tinv`` (1/step), ``tn1`` (last cell) come as
    scalars, so the compiler keeps them in registers (measured 1.2x).
    """
    zeta = r * r if power else r
    sn = xi_comp * zeta
    excess = sn * (2.0 + sn)
    vg = excess * inv_xg
    yg = vg if power else 0.5 * vg * vg
    if yg > _EXP_ZERO:                           # P_g = exp(-yg) is exactly 0: so is Psi
        return 0.0, 1.0
    e_g, c_g = _exp_tails(yg)
    xb = excess * inv_xlb
    if use_tab:
        rb = math.sqrt(xb) if power else xb
        u = (rb - tlo) * tinv
        if u < 0.0:
            s_l, c_l = tab[0, 0], tab[2, 0]
        elif u >= tn1:
            s_l, c_l = 0.0, 1.0
        else:
            i = int(u)
            t = u - i
            if tab[0, i] < 0.5:
                s_l = min(max(_hermite(tab[0], tab[1], i, t), 0.0), 1.0)
                c_l = 1.0 - s_l
            else:
                c_l = min(max(_hermite(tab[2], tab[3], i, t), 0.0), 1.0)
                s_l = 1.0 - c_l
    else:
        s_l, c_l = _rice_tails(xb, k, power)
    if pb == 1.0:                                # all LoS: no NLoS term to add
        pa, oa = s_l, c_l
    else:
        vn = excess * inv_xnb
        e_n, c_n = _exp_tails(vn if power else 0.5 * vn * vn)
        pa = pb * s_l + (1.0 - pb) * e_n
        oa = pb * c_l + (1.0 - pb) * c_n
    return pa * e_g, oa + pa * c_g


@njit(inline="always", **JIT_OPTIONS)   # hot: inlined, measured 1.2-1.4x
def _density(r, los, k, tab, power, use_tab, tlo, tinv, tn1):
    """Density of the U2D fading amplitude: Rice (``Omega = 1``) or Rayleigh."""
    if los:
        if use_tab:
            u = (r - tlo) * tinv
            if u < 0.0 or u >= tn1:
                return 0.0
            i = int(u)
            return max(_hermite(tab[4], tab[5], i, u - i), 0.0)
        return _rice_pdf(r, k, False)
    if power:
        return 2.0 * r * math.exp(-r * r)
    return r * math.exp(-0.5 * r * r)


@njit(**JIT_OPTIONS)
def _std_edges(a, s, out):
    """The LoS density's panel edges ``A + c sigma`` (``c`` in ``_STD_C``), clipped to its
    window ``[max(A - 9 sigma, 0), A + 10 sigma]``, into ``out`` (11,)."""
    lo = max(a - _WINDOW_Z * s, 0.0)
    hi = a + (_WINDOW_Z + 1.0) * s
    out[0] = lo
    for j in range(1, _STD_C.size - 1):
        out[j] = min(max(a + _STD_C[j] * s, lo), hi)
    out[_STD_C.size - 1] = hi


@njit(**JIT_OPTIONS)
def _std_panels(k, tab, c):
    """Weighted densities ``f(r) w`` at the Gauss-Legendre nodes of the LoS density's own
    panels (10 x 6), for the table at ``k``: a memo of exactly what :func:`_component`
    computes on a panel that no threshold or Psi edge cuts."""
    a, s = _rice_amp(k)
    e = np.empty(_STD_C.size)
    _std_edges(a, s, e)
    fw = np.empty((_STD_C.size - 1, _GL_X.size))
    power, use_tab = c[_C_POWER] != 0.0, c[_C_TAB] != 0.0
    tlo, tinv, tn1 = c[_C_TLO], c[_C_TINV], c[_C_TN] - 1.0
    for p in range(_STD_C.size - 1):
        w = e[p + 1] - e[p]
        for j in range(_GL_X.size):
            r = e[p] + w * _GL_X[j]
            fw[p, j] = _density(r, True, k, tab, power, use_tab, tlo, tinv, tn1) * (w * _GL_W[j])
    return fw


# A compiled kernel over 80 lines, kept whole on purpose: the panel edges, their sort and
# the quadrature share the scratch arrays and the loop-invariant scalars, which the
# compiler keeps in registers; split into calls it would pass them back and forth.
@njit(**JIT_OPTIONS)
def _component(los, k, xi_comp, r_th, mass, pb, xlb, xnb, xg, c, tab, std_fw, edges, tags):
    """``(int Psi f, int (1 - Psi) f)`` over one LoS/NLoS component above ``r_th``, scaled
    so that the two sum to the component's exact tail mass ``mass``.

    Panel edges: the window ``[lo, hi]`` (``lo`` raised to ``r_th``), the density's own
    edges, and the edges of Psi's factors (a family whose edges all fall outside
    ``(lo, hi)`` is skipped: they would only add zero-width panels).  The LoS density's own
    edges carry tags, so that a panel between two adjacent ones, uncut, takes its weighted
    densities from the memo ``std_fw`` (the same numbers, computed once per ``K``).
    """
    power = c[_C_POWER] != 0.0
    a, s = _rice_amp(k)
    sig = math.sqrt(0.5) if power else 1.0       # the Rayleigh amplitude's sigma
    n = 0
    if los:
        _std_edges(a, s, edges)
        lo, hi = max(edges[0], r_th), edges[_STD_C.size - 1]
        if hi > lo:
            for j in range(_STD_C.size):
                e = edges[j]
                if e >= lo:
                    tags[n] = j
                    edges[n] = e
                else:
                    tags[n] = -1
                    edges[n] = lo
                n += 1
    else:
        lo, hi = max(0.0, r_th), sig * _NLOS_HI
        if hi > lo:
            edges[0] = lo
            edges[1] = hi
            tags[0] = tags[1] = -1
            n = 2
            for j in range(_NLOS_STEPS.size):
                edges[n] = min(max(sig * _NLOS_STEPS[j], lo), hi)
                tags[n] = -1
                n += 1
    inv_xi = 1.0 / xi_comp
    if n > 0:
        # Psi's LoS factor (the same K: the same UAV height), then its Rayleigh factors
        amp0 = max(a + _RICE_STEPS[0] * s, 0.0)
        amp1 = a + _RICE_STEPS[_RICE_STEPS.size - 1] * s
        first = _amplitude_from_excess((amp0 * amp0 if power else amp0) * xlb, inv_xi, power)
        last = _amplitude_from_excess((amp1 * amp1 if power else amp1) * xlb, inv_xi, power)
        if not (last <= lo or first >= hi):
            for j in range(_RICE_STEPS.size):
                amp = max(a + _RICE_STEPS[j] * s, 0.0)
                x = amp * amp if power else amp
                edges[n] = min(max(_amplitude_from_excess(x * xlb, inv_xi, power), lo), hi)
                tags[n] = -1
                n += 1
        for xi_r in (xnb, xg):
            a0 = sig * _NLOS_STEPS[0]
            a1 = sig * _NLOS_STEPS[_NLOS_STEPS.size - 1]
            first = _amplitude_from_excess((a0 * a0 if power else a0) * xi_r, inv_xi, power)
            last = _amplitude_from_excess((a1 * a1 if power else a1) * xi_r, inv_xi, power)
            if last <= lo or first >= hi:
                continue
            for j in range(_NLOS_STEPS.size):
                amp = sig * _NLOS_STEPS[j]
                x = amp * amp if power else amp
                edges[n] = min(max(_amplitude_from_excess(x * xi_r, inv_xi, power), lo), hi)
                tags[n] = -1
                n += 1
        for i in range(1, n):                    # insertion sort (n <= 30, sorted runs)
            v = edges[i]
            tv = tags[i]
            j = i - 1
            while j >= 0 and edges[j] > v:
                edges[j + 1] = edges[j]
                tags[j + 1] = tags[j]
                j -= 1
            edges[j + 1] = v
            tags[j + 1] = tv
    memo = los and c[_C_TAB] != 0.0
    use_tab, tlo, tinv, tn1 = c[_C_TAB] != 0.0, c[_C_TLO], c[_C_TINV], c[_C_TN] - 1.0
    q = 0.0
    i_psi = 0.0
    i_cpsi = 0.0
    inv_xlb, inv_xnb, inv_xg = 1.0 / xlb, 1.0 / xnb, 1.0 / xg
    for p in range(n - 1):
        w = edges[p + 1] - edges[p]
        if w <= 0.0:
            continue
        std = tags[p] if memo and tags[p] >= 0 and tags[p + 1] == tags[p] + 1 else -1
        for j in range(_GL_X.size):
            r = edges[p] + w * _GL_X[j]
            if std >= 0:
                f = std_fw[std, j]
            else:
                f = _density(r, los, k, tab, power, use_tab, tlo, tinv, tn1) * (w * _GL_W[j])
            psi, cpsi = _psi_pair(r, xi_comp, k, pb, inv_xlb, inv_xnb, inv_xg, tab, power,
                                  use_tab, tlo, tinv, tn1)
            q += f
            i_psi += f * psi
            i_cpsi += f * cpsi
    if q > 0.0:
        scale = mass / q
        return i_psi * scale, i_cpsi * scale
    psi, cpsi = _psi_pair(r_th, xi_comp, k, pb, inv_xlb, inv_xnb, inv_xg, tab, power, use_tab,
                          tlo, tinv, tn1)
    return mass * psi, mass * cpsi


# --------------------------------------------------------------------------- per point
@njit(**JIT_OPTIONS)
def _link_point(u, d, c, tab, std_fw, edges, tags, out):
    """Everything of one UAV/device pair into ``out`` (see the ``_O_*`` columns)."""
    power = c[_C_POWER] != 0.0
    lg_h = math.log10(u[2])
    k = _rice_k(lg_h, c)
    pd, xld, xnd = _air(u, d[0], d[1], d[2], lg_h, c)
    pb, xlb, xnb = _air(u, 0.0, 0.0, c[_C_HBS], lg_h, c)
    xg = _ground_xi(d, c)
    one = c[_C_ONE]
    two = c[_C_TWO]
    s_l, c_l = _rice_tails(one / xld, k, power)
    v = one / xnd
    s_n, c_n = _exp_tails(v if power else 0.5 * v * v)        # the Rayleigh tails
    pu = pd * s_l + (1.0 - pd) * s_n
    ou = pd * c_l + (1.0 - pd) * c_n
    s_b, c_b = _rice_tails(two / xlb, k, power)
    v = two / xnb
    e_b, m_b = _exp_tails(v if power else 0.5 * v * v)
    pa = pb * s_b + (1.0 - pb) * e_b
    oa = pb * c_b + (1.0 - pb) * m_b
    v = two / xg
    s_g, c_g = _exp_tails(v if power else 0.5 * v * v)
    pc = pa * s_g
    oc = oa + pa * c_g
    # Each tail pair sums to 1 only up to rounding, so a sum such as oa + pa * c_g can
    # land one ulp above 1 (a far device, oa ~ 1); the clip moves nothing by more than that.
    pu = min(pu, 1.0)
    ou = min(ou, 1.0)
    pc = min(pc, 1.0)
    oc = min(oc, 1.0)
    out[_O_PU_STP] = pu
    out[_O_OUT_U] = ou
    out[_O_PC_STP] = pc
    out[_O_OUT_C] = oc
    method = c[_C_METHOD]
    if method == 0.0:
        out[_O_MODE_U] = 0.0
        out[_O_MODE_C] = 0.0
        return
    exact = method == 1.0
    i1 = 0.0
    i0 = 0.0
    for los in (True, False):
        weight = pd if los else 1.0 - pd
        if weight == 0.0:
            continue
        xi = xld if los else xnd
        if exact:
            z = one / xi
            r_th = math.sqrt(z) if power else z
            mass = s_l if los else s_n
        else:
            r_th = 0.0
            mass = 1.0
        if mass == 0.0:
            continue
        a1, a0 = _component(los, k, xi, r_th, mass, pb, xlb, xnb, xg, c, tab, std_fw, edges,
                            tags)
        i1 += weight * a1
        i0 += weight * a0
    if exact:
        mode_u = i0
        mode_c = pc * ou + i1
    else:
        both = pu * pc
        mode_u = pu * oc + both * i0
        mode_c = ou * pc + both * i1
    out[_O_MODE_U] = min(max(mode_u, 0.0), 1.0)
    out[_O_MODE_C] = min(max(mode_c, 0.0), 1.0)


@njit(**JIT_OPTIONS)
def _link_loop(uav, dev, c, tab, std_fw, out):
    edges = np.empty(_MAX_EDGES)
    tags = np.empty(_MAX_EDGES, dtype=np.int64)
    for i in range(uav.shape[0]):
        _link_point(uav[i], dev[i], c, tab, std_fw, edges, tags, out[i])


@njit(**JIT_OPTIONS)
def _large_scale_loop(uav, dev, c, out):
    """Rows ``(P_LoS, xi_LoS, xi_NLoS)`` of the device and of the BS link, ``K``, ``xi_g``
    (the ``_L_*`` columns)."""
    for i in range(uav.shape[0]):
        u = uav[i]
        d = dev[i]
        lg_h = math.log10(u[2])
        out[i, _L_LOS_U], out[i, _L_XLOS_U], out[i, _L_XNLOS_U] = _air(u, d[0], d[1], d[2],
                                                                       lg_h, c)
        out[i, _L_LOS_B], out[i, _L_XLOS_B], out[i, _L_XNLOS_B] = _air(u, 0.0, 0.0, c[_C_HBS],
                                                                       lg_h, c)
        out[i, _L_K] = _rice_k(lg_h, c)
        out[i, _L_XI_G] = _ground_xi(d, c)


def _flat_pairs(uav, device):
    """Broadcast validated ``(..., 3)`` arrays; ``(shape, uav (M, 3), device (M, 3))``."""
    uav, device = broadcast(uav, device)
    return uav.shape[:-1], kernel_input(uav, -1, 3), kernel_input(device, -1, 3)


def _link_arrays(uav, device, p, method):
    """Kernel output ``(..., 7)`` for validated ``(..., 3)`` arrays (see ``_O_*``)."""
    shape, u, d = _flat_pairs(uav, device)
    c, tab, std_fw = _constants(p, method)
    out = np.empty((u.shape[0], _N_OUT))
    _link_loop(u, d, c, tab, std_fw, out)
    return out.reshape(shape + (_N_OUT,))


def _large_scale(uav, device, p):
    """``(..., 8)`` large-scale parameters (the ``_L_*`` columns) for validated ``(..., 3)``
    arrays."""
    shape, u, d = _flat_pairs(uav, device)
    c = _constants(p, None)[0]
    out = np.empty((u.shape[0], _N_LARGE))
    _large_scale_loop(u, d, c, out)
    return out.reshape(shape + (_N_LARGE,))
