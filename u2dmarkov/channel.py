"""Large-scale channel: 3GPP TR 36.777 Annex B, scenario UMi-AV, and the ground link.

Every function broadcasts its arguments like ``scipy.special`` (a scalar in gives a
scalar out).  Each branch of a piecewise formula is evaluated only where it applies,
so no inf/NaN arises from a discarded branch.

Units: distances and heights in metres [m], carrier frequency in GHz, losses in dB.
The UMi-AV formulas are valid for UAV heights ``22.5 < h <= 300`` m; outside that
range the functions raise ``ValueError``.
"""
from __future__ import annotations

import numpy as np

from ._validate import as_nonneg, scalar_out
from .params import H_MODEL_MAX, H_MODEL_MIN

__all__ = ["los_probability", "los_breakpoints", "pathloss_free_space", "pathloss_los",
           "pathloss_nlos", "pathloss_ground", "air_geometry"]


def _heights(h, name="h"):
    h = np.asarray(h, dtype=float)
    bad = ~((h > H_MODEL_MIN) & (h <= H_MODEL_MAX))
    if bad.any():
        val = h[bad].flat[0]
        raise ValueError(f"{name} must be a UAV height in the UMi-AV model's range "
                         f"({H_MODEL_MIN}, {H_MODEL_MAX}] m, got {val!r}")
    return h


def _positive(x, name):
    x = np.asarray(x, dtype=float)
    bad = ~(np.isfinite(x) & (x > 0))
    if bad.any():
        raise ValueError(f"{name} must be finite and > 0, got {x[bad].flat[0]!r}")
    return x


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
    lg = np.log10(h)
    d1 = np.maximum(294.05 * lg - 432.94, 18.0)
    p1 = 233.98 * lg - 0.95
    return scalar_out(d1), scalar_out(p1)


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
    d2d = as_nonneg(d2d, "d2d")
    h = _heights(h)
    d2d, h = np.broadcast_arrays(d2d, h)
    d1, p1 = los_breakpoints(h)
    d1, p1 = np.asarray(d1), np.asarray(p1)
    out = np.ones(d2d.shape)
    far = d2d > d1
    if far.any():
        r = d1[far] / d2d[far]
        out[far] = r + (1.0 - r) * np.exp(-d2d[far] / p1[far])
    return scalar_out(out)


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
    d3d = _positive(d3d, "d3d")
    fc = _positive(fc_ghz, "fc_ghz")
    return scalar_out(20.0 * np.log10(d3d) + 20.0 * np.log10(fc) + 32.45)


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
    d3d = _positive(d3d, "d3d")
    h = _heights(h)
    fc = _positive(fc_ghz, "fc_ghz")
    lfc = 20.0 * np.log10(fc)
    ld = np.log10(d3d)
    fs = 20.0 * ld + lfc + 32.45
    return scalar_out(np.maximum(fs, 30.9 + (22.25 - 0.5 * np.log10(h)) * ld + lfc))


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
    los = np.asarray(pathloss_los(d3d, h, fc_ghz))
    ld = np.log10(np.asarray(d3d, dtype=float))
    lfc = 20.0 * np.log10(np.asarray(fc_ghz, dtype=float))
    h = np.asarray(h, dtype=float)
    return scalar_out(np.maximum(los, 32.4 + (43.2 - 7.6 * np.log10(h)) * ld + lfc))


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


def air_geometry(rx, tx):
    """Horizontal and 3-D distance [m] and transmitter height [m] of an air-to-ground link.

    ``rx`` is the ground receiver (device or BS antenna), ``tx`` the UAV; both ``(..., 3)``
    and broadcast together.  Returns ``(d2d, d3d, h)`` with ``h = tx[..., 2]``.
    """
    rx = np.asarray(rx, dtype=float)
    tx = np.asarray(tx, dtype=float)
    diff = tx - rx
    d2d = np.hypot(diff[..., 0], diff[..., 1])
    d3d = np.sqrt(d2d * d2d + diff[..., 2] ** 2)
    h = np.broadcast_to(tx[..., 2], d2d.shape)
    return d2d, d3d, h
