"""Large-scale channel: 3GPP TR 36.777 Annex B, scenario UMi-AV, and the ground link.

Every formula is one compiled scalar function (``_los_probability``, ``_pathlosses``,
``_air_geometry``) that the per-cycle kernel (:mod:`u2dmarkov.model.link`) calls directly; the
public functions below validate, broadcast like ``scipy.special`` (a scalar in gives a
scalar out) and loop over them.  Each branch of a piecewise formula is evaluated only where
it applies, so no inf/NaN arises from a discarded branch, and huge finite arguments give
finite answers without warnings.

Units: distances and heights in metres [m], carrier frequency in GHz, losses in dB.
The UMi-AV formulas are valid for UAV heights ``22.5 < h <= 300`` m; outside that
range the functions raise ``ValueError``.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .params import H_MODEL_MAX, H_MODEL_MIN
from ..util.checks import (as_nonneg, as_positive, as_positions, as_real_array, broadcast,
                           kernel_input, scalar_out)
from ..util.jit import JIT_OPTIONS

__all__ = ["los_probability", "los_breakpoints", "pathloss_free_space", "pathloss_los",
           "pathloss_nlos", "pathloss_ground", "air_geometry"]


# --------------------------------------------------------------------------- scalars
@njit(**JIT_OPTIONS)
def _los_breakpoints(lg_h):
    """``(d1, p1)`` [m] of the UMi-AV LoS probability at ``lg h = log10(h)``."""
    return max(294.05 * lg_h - 432.94, 18.0), 233.98 * lg_h - 0.95


@njit(**JIT_OPTIONS)
def _los_probability(d2d, lg_h):
    """UMi-AV LoS probability at horizontal distance ``d2d`` and ``lg h = log10(h)``."""
    d1, p1 = _los_breakpoints(lg_h)
    if d2d <= d1:
        return 1.0
    r = d1 / d2d
    return r + (1.0 - r) * math.exp(-d2d / p1)


@njit(**JIT_OPTIONS)
def _pathlosses(d3d, lg_h, lfc):
    """``(PL_FS, PL_LoS, PL_NLoS)`` [dB] at ``d3d`` [m], ``lg h``, ``lfc = 20 lg f_c``."""
    lg_d = math.log10(d3d)
    fs = 20.0 * lg_d + lfc + 32.45
    los = max(fs, 30.9 + (22.25 - 0.5 * lg_h) * lg_d + lfc)
    return fs, los, max(los, 32.4 + (43.2 - 7.6 * lg_h) * lg_d + lfc)


@njit(**JIT_OPTIONS)
def _air_geometry(ux, uy, uz, rx, ry, rz):
    """``(d2d, d3d)`` [m] of the link between a UAV and a ground-end point (hypot: no
    overflow for huge coordinates)."""
    d2d = math.hypot(ux - rx, uy - ry)
    return d2d, math.hypot(d2d, uz - rz)


_LOS, _BREAK_D1, _BREAK_P1, _PL_FS, _PL_LOS, _PL_NLOS = range(6)


@njit(**JIT_OPTIONS)
def _channel_loop(code, d, h, fc, out):
    """``out[i] = formula(d[i], h[i], fc[i])`` for the formula ``code`` (flat arrays)."""
    for i in range(out.size):
        lg_h = math.log10(h[i])
        if code == _LOS:
            out[i] = _los_probability(d[i], lg_h)
        elif code == _BREAK_D1:
            out[i] = _los_breakpoints(lg_h)[0]
        elif code == _BREAK_P1:
            out[i] = _los_breakpoints(lg_h)[1]
        else:
            out[i] = _pathlosses(d[i], lg_h, 20.0 * math.log10(fc[i]))[code - _PL_FS]


def _heights(h, name="h"):
    h = as_real_array(h, name)
    bad = ~((h > H_MODEL_MIN) & (h <= H_MODEL_MAX))
    if bad.any():
        val = h[bad].flat[0]
        raise ValueError(f"{name} must be a UAV height in the UMi-AV model's range "
                         f"({H_MODEL_MIN}, {H_MODEL_MAX}] m, got {val!r}")
    return h


def _formula(code, d, h, fc):
    arrs = broadcast(d, h, fc)
    out = np.empty(arrs[0].shape)
    _channel_loop(code, *(kernel_input(a, -1) for a in arrs),
                  out.reshape(-1))
    return scalar_out(out)


_ONE = np.asarray(1.0)
_HEIGHT_ANY = np.asarray(100.0)   # a placeholder height where a formula ignores it


# --------------------------------------------------------------------------- public
def los_breakpoints(h):
    """UMi-AV LoS-probability parameters ``(d1, p1)`` [m] at UAV height ``h`` [m].

    .. math::
        d_1 = \\max(294.05 \\lg h - 432.94,\\ 18), \\qquad p_1 = 233.98 \\lg h - 0.95

    These are the paper's ``d_c`` and ``p_0`` (eq. 3).

    References
    ----------
    3GPP TR 36.777 V15.0.0, Table B-1 (UMi-AV, 22.5 m < h_UT <= 300 m); paper eq. (3).

    Examples
    --------
    >>> d1, p1 = los_breakpoints(100.0)
    >>> round(float(d1), 2), round(float(p1), 2)
    (155.16, 467.01)
    """
    h = _heights(h)
    return _formula(_BREAK_D1, _ONE, h, _ONE), _formula(_BREAK_P1, _ONE, h, _ONE)


def los_probability(d2d, h):
    """Probability of line of sight, UMi-AV, horizontal distance ``d2d`` [m], height ``h`` [m].

    .. math::
        P_{LoS} = \\begin{cases} 1, & d_{2D} \\le d_1 \\\\
        \\frac{d_1}{d_{2D}} + \\left(1 - \\frac{d_1}{d_{2D}}\\right) e^{-d_{2D}/p_1},
        & d_{2D} > d_1 \\end{cases}

    Parameters
    ----------
    d2d : array_like
        Horizontal transmitter-receiver distance [m], finite and >= 0.
    h : array_like
        UAV height [m], in (22.5, 300].

    Returns
    -------
    p : ndarray or float
        LoS probability in [0, 1], broadcast shape of the inputs.

    References
    ----------
    3GPP TR 36.777, Table B-1 (UMi-AV); paper eq. (3).

    Examples
    --------
    >>> float(los_probability(100.0, 100.0))
    1.0
    >>> round(float(los_probability(400.0, 100.0)), 4)
    0.6478
    """
    return _formula(_LOS, as_nonneg(d2d, "d2d"), _heights(h), _ONE)


def pathloss_free_space(d3d, fc_ghz):
    """Free-space path loss [dB]: ``20 lg d3D + 20 lg fc + 32.45`` (d [m], fc [GHz]).

    References
    ----------
    3GPP TR 36.777, Table B-2 (``PL_FS``); paper eq. (6) for the ground link.

    Examples
    --------
    >>> round(float(pathloss_free_space(100.0, 2.0)), 3)
    78.471
    """
    return _formula(_PL_FS, as_positive(d3d, "d3d"), _HEIGHT_ANY,
                    as_positive(fc_ghz, "fc_ghz"))


def pathloss_los(d3d, h, fc_ghz):
    """UMi-AV LoS path loss [dB].

    .. math::
        PL_{LoS} = \\max\\left(PL_{FS},\\ 30.9 + (22.25 - 0.5 \\lg h) \\lg d_{3D} + 20 \\lg f_c\\right)

    Parameters
    ----------
    d3d : array_like
        3-D distance [m], > 0.
    h : array_like
        UAV height [m], in (22.5, 300].
    fc_ghz : array_like
        Carrier frequency [GHz], > 0.

    References
    ----------
    3GPP TR 36.777, Table B-2 (UMi-AV, LoS).

    Examples
    --------
    >>> round(float(pathloss_los(141.42, 100.0, 2.0)), 3)
    82.619
    """
    return _formula(_PL_LOS, as_positive(d3d, "d3d"), _heights(h),
                    as_positive(fc_ghz, "fc_ghz"))


def pathloss_nlos(d3d, h, fc_ghz):
    """UMi-AV NLoS path loss [dB].

    .. math::
        PL_{NLoS} = \\max\\left(PL_{LoS},\\ 32.4 + (43.2 - 7.6 \\lg h) \\lg d_{3D} + 20 \\lg f_c\\right)

    References
    ----------
    3GPP TR 36.777, Table B-2 (UMi-AV, NLoS).

    Examples
    --------
    >>> round(float(pathloss_nlos(141.42, 100.0, 2.0)), 3)
    98.635
    """
    return _formula(_PL_NLOS, as_positive(d3d, "d3d"), _heights(h),
                    as_positive(fc_ghz, "fc_ghz"))


def pathloss_ground(d, fc_ghz):
    """Ground (BS -> device) path loss [dB], free space: ``20 lg d + 20 lg fc + 32.45``.

    References
    ----------
    Paper eq. (6) (below eq. 5).

    Examples
    --------
    >>> round(float(pathloss_ground(500.0, 2.0)), 3)
    92.450
    """
    return pathloss_free_space(d, fc_ghz)


def air_geometry(uav, rx):
    """Horizontal and 3-D distance [m] and UAV height [m] of an air-to-ground link.

    ``uav`` is the UAV (the transmitter), ``rx`` the ground end (device or BS antenna); both
    ``(..., 3)`` and broadcast together (the library's argument order for links: UAV
    first; changed after v0.1.0, which had ``air_geometry(rx, tx)``).  Returns
    ``(d2d, d3d, h)`` with ``h = uav[..., 2]``.

    Examples
    --------
    >>> d2d, d3d, h = air_geometry([30, 40, 110], [0, 0, 10])
    >>> float(d2d), round(float(d3d), 3), float(h)
    (50.0, 111.803, 110.0)
    """
    uav = as_positions(uav, "uav")
    rx = as_positions(rx, "rx")
    uav, rx = broadcast(uav, rx)
    d2d = np.hypot(uav[..., 0] - rx[..., 0], uav[..., 1] - rx[..., 1])
    d3d = np.hypot(d2d, uav[..., 2] - rx[..., 2])
    return scalar_out(d2d), scalar_out(d3d), scalar_out(np.array(uav[..., 2]))
