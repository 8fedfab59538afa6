"""Switching-point map: where along the device-BS line the preferred mode changes.

For a device at horizontal distance ``L_BD`` from the BS, a single UAV (no competition)
flies at ``altitude`` along the horizontal segment from above the device (``L_2D = 0``) to
above the BS (``L_2D = L_BD``), as in Proposition 2 / Fig. 5.  Its **switching point** is
where ``PU - PC`` (Proposition 1, mode probabilities given a subchannel) **changes sign**
-- located by :func:`scipy.optimize.brentq` on a bracket from a coarse scan, not where a
derivative vanishes (``DESIGN.md`` §2 erratum 2).  It is reported as the fraction
``L_2D / L_BD`` of the way to the BS.

Decisions:

* The scan has ``n_samples`` equally spaced points including both ends; a device "has no
  switch" when ``PU - PC`` has the same sign (or is zero) at all of them.  Two sign changes
  closer than one scan step would be missed; ``n_sign_changes`` counts those seen.
* The reported root is the first sign change from the device end.
* Devices closer than :data:`MIN_DEVICE_DISTANCE` to the BS are left out (no line).
"""
from __future__ import annotations

import math
import numbers

import numpy as np
import pandas as pd
from matplotlib.patches import Circle
from scipy.optimize import brentq

from analysis.common import BS_STYLE, Verdict, caption_for, figure, progress, save_figure
from u2dmarkov import Params
from u2dmarkov.transmission import MODE_METHODS, mode_probabilities

__all__ = ["MIN_DEVICE_DISTANCE", "ROOT_XTOL", "line_uav", "mode_gap", "switching_point",
           "switching_table", "switching_verdict", "plot_switching", "main"]

#: Devices nearer than this to the BS [m] have no device-BS line to speak of.
MIN_DEVICE_DISTANCE = 1.0
#: Absolute tolerance of the root in L_2D [m]: a centimetre, far below any map resolution.
ROOT_XTOL = 1e-2
#: Points per chunk of the vectorised scan.
_CHUNK = 4096


def line_uav(device, l2d, altitude):
    """UAV positions ``(..., 3)`` at horizontal distance ``l2d`` [m] from ``device`` toward the BS.

    Examples
    --------
    >>> line_uav([300.0, 400.0, 0.0], 250.0, 100.0).tolist()
    [150.0, 200.0, 100.0]
    """
    device = np.asarray(device, dtype=float)
    l2d = np.asarray(l2d, dtype=float)
    l_bd = np.hypot(device[..., 0], device[..., 1])
    u = -device[..., :2] / l_bd[..., None]
    xy = device[..., :2] + l2d[..., None] * u
    return np.concatenate([xy, np.full(xy.shape[:-1] + (1,), float(altitude))], axis=-1)


def mode_gap(device, l2d, altitude, params=None, method="exact"):
    """``PU - PC`` of a UAV at ``l2d`` [m] along the device-BS line (vectorised)."""
    pu, pc = mode_probabilities(line_uav(device, l2d, altitude),
                                np.asarray(device, dtype=float), params, method)
    return np.asarray(pu) - np.asarray(pc)


def _check(altitude, n_samples, method):
    if not (isinstance(altitude, numbers.Real) and not isinstance(altitude, bool)
            and math.isfinite(altitude) and 22.5 < altitude <= 300.0):
        raise ValueError(f"altitude must be a UAV height in (22.5, 300] m, got {altitude!r}")
    if isinstance(n_samples, bool) or not isinstance(n_samples, numbers.Integral) \
            or n_samples < 2:
        raise ValueError(f"n_samples must be an integer >= 2, got {n_samples!r}")
    if method not in MODE_METHODS:
        raise ValueError(f"method must be one of {MODE_METHODS}, got {method!r}")


def _root_from_scan(device, l_grid, gaps, altitude, params, method):
    """First sign change of a scan, refined by brentq; ``(l2d, n_changes)`` or ``(nan, 0)``."""
    s = np.sign(gaps)
    nz = np.flatnonzero(s)
    if nz.size == 0:
        return math.nan, 0
    changes = np.flatnonzero(s[nz][1:] != s[nz][:-1])
    if changes.size == 0:
        return math.nan, 0
    i, j = nz[changes[0]], nz[changes[0] + 1]
    if j > i + 1:                       # exact zeros in between: the first one is the root
        return float(l_grid[i + 1]), int(changes.size)
    f = lambda x: float(mode_gap(device, x, altitude, params, method))  # noqa: E731
    root = brentq(f, float(l_grid[i]), float(l_grid[j]), xtol=ROOT_XTOL)
    return float(root), int(changes.size)


def switching_point(device, altitude=100.0, params=None, n_samples=41, method="exact"):
    """Switching point of one device: ``(l2d [m], fraction of L_BD, n_sign_changes)``.

    ``l2d`` and the fraction are NaN when ``PU - PC`` does not change sign on the scan.

    References
    ----------
    Paper Proposition 2 and its proof; ``DESIGN.md`` §2 erratum 2.

    Examples
    --------
    >>> l2d, frac, n = switching_point([-350.0, -150.0, 0.0], n_samples=11)
    >>> n >= 1 and 0.0 < frac < 1.0
    True
    """
    df = switching_table(np.asarray(device, dtype=float)[None], altitude, params, n_samples,
                         method)
    row = df.iloc[0]
    return float(row.l2d_switch), float(row.fraction), int(row.n_sign_changes)


def switching_table(devices, altitude=100.0, params=None, n_samples=41, method="exact",
                    show=False):
    """Switching points of many devices ``(D, 3)``: a tidy table, one row per device.

    Columns: ``x, y`` [m] (device), ``l_bd`` [m], ``has_switch``, ``n_sign_changes``,
    ``l2d_switch`` [m], ``fraction`` (``l2d_switch / l_bd``), ``gap_device``,
    ``gap_bs`` (``PU - PC`` above the device and above the BS).
    """
    p = params if params is not None else Params()
    _check(altitude, n_samples, method)
    devices = np.asarray(devices, dtype=float)
    if devices.ndim != 2 or devices.shape[1] != 3:
        raise ValueError(f"devices must have shape (D, 3), got {devices.shape}")
    l_bd = np.hypot(devices[:, 0], devices[:, 1])
    if np.any(l_bd < MIN_DEVICE_DISTANCE):
        raise ValueError(f"devices must be at least MIN_DEVICE_DISTANCE = "
                         f"{MIN_DEVICE_DISTANCE} m from the BS")
    fr = np.linspace(0.0, 1.0, n_samples)
    l_grid = l_bd[:, None] * fr                                     # (D, S)
    dev = np.broadcast_to(devices[:, None, :], l_grid.shape + (3,)).reshape(-1, 3)
    flat_l = l_grid.ravel()
    gaps = np.empty(flat_l.size)
    starts = range(0, flat_l.size, _CHUNK)
    for i in progress(starts, "switching scan", total=len(starts), enable=show):
        gaps[i:i + _CHUNK] = mode_gap(dev[i:i + _CHUNK], flat_l[i:i + _CHUNK], altitude, p,
                                      method)
    gaps = gaps.reshape(l_grid.shape)
    rows = []
    for d in progress(range(len(devices)), "switching roots", enable=show):
        root, n_ch = _root_from_scan(devices[d], l_grid[d], gaps[d], altitude, p, method)
        rows.append((root, n_ch))
    root, n_ch = (np.array(c) for c in zip(*rows)) if rows else (np.zeros(0), np.zeros(0))
    return pd.DataFrame(dict(x=devices[:, 0], y=devices[:, 1], l_bd=l_bd,
                             has_switch=n_ch > 0, n_sign_changes=n_ch.astype(int),
                             l2d_switch=root, fraction=root / l_bd,
                             gap_device=gaps[:, 0], gap_bs=gaps[:, -1]))


def switching_verdict(df, figure_name="switching_map.png"):
    """"A switching point exists for every device position": holds iff all devices have one.

    ``partly`` when at least half do.

    Examples
    --------
    >>> d = pd.DataFrame(dict(has_switch=[True, True, False], n_sign_changes=[1, 2, 0],
    ...                       fraction=[0.4, 0.5, np.nan], l_bd=[100.0, 200.0, 50.0]))
    >>> v = switching_verdict(d)
    >>> v.verdict, round(v.numbers["frac_with_switch"], 3)
    ('partly', 0.667)
    """
    n = len(df)
    if n == 0:
        raise ValueError("no device positions to judge")
    f = float(df.has_switch.mean())
    nos = df[~df.has_switch]
    nums = {"devices": n, "frac_with_switch": f,
            "frac_multiple_changes": float((df.n_sign_changes > 1).mean()),
            "median_fraction": float(np.nanmedian(df.fraction)) if f > 0 else math.nan,
            "min_fraction": float(np.nanmin(df.fraction)) if f > 0 else math.nan,
            "max_fraction": float(np.nanmax(df.fraction)) if f > 0 else math.nan,
            "no_switch_l_bd_max": float(nos.l_bd.max()) if len(nos) else math.nan}
    verdict = "holds" if f == 1.0 else "partly" if f >= 0.5 else "fails"
    return Verdict("a switching point (sign change of PU - PC along the device-BS line) "
                   "exists for every device position", verdict, nums, figure_name,
                   "Proposition 2; DESIGN.md §2 erratum 2")


def plot_switching(df, params, altitude, n_grid, out_dir=None, name="switching_map"):
    """Map of the switching fraction over device positions, and fraction against ``L_BD``."""
    fig, (a0, a1) = figure(1, 2, figsize=(11.5, 5))
    r = params.cell_radius
    sw = df[df.has_switch]
    sc = a0.scatter(sw.x, sw.y, c=sw.fraction, cmap="viridis", vmin=0, vmax=1, s=18,
                    marker="s", label="device (colour: switch fraction)")
    fig.colorbar(sc, ax=a0, label="switching point L_2D / L_BD [-]")
    nos = df[~df.has_switch]
    a0.plot(nos.x, nos.y, "x", color="tab:red", ms=5, ls="none",
            label=f"no switch ({len(nos)} devices)")
    a0.add_patch(Circle((0, 0), r, fill=False, ls="--", color="0.5"))
    a0.plot(0, 0, **BS_STYLE)
    a0.set(xlabel="device x [m]", ylabel="device y [m]", xlim=(-1.05 * r, 1.05 * r),
           ylim=(-1.05 * r, 1.05 * r), title="where PU - PC changes sign on the device-BS line")
    a0.set_aspect("equal")
    a0.legend(fontsize=7, loc="upper right", frameon=True)
    a1.plot(sw.l_bd, sw.fraction, "o", ms=3, label="first sign change")
    multi = df[df.n_sign_changes > 1]
    a1.plot(multi.l_bd, multi.fraction, "o", mfc="none", mec="tab:red", ms=6,
            label="more than one sign change")
    a1.plot(nos.l_bd, np.zeros(len(nos)), "x", color="tab:red", ms=5, label="no switch (at 0)")
    a1.set(xlabel="BS-device distance L_BD [m]", ylabel="switching point L_2D / L_BD [-]",
           ylim=(-0.05, 1.05), title="switching fraction against L_BD")
    a1.legend(fontsize=7)
    cap = (f"Single UAV at {altitude:g} m on the device-BS segment; roots of PU - PC by brentq "
           f"(xtol {ROOT_XTOL} m) on brackets of a {n_grid}-point scan. "
           + caption_for(params))
    return save_figure(fig, out_dir, name, cap, df)


def device_grid(n, radius):
    """Devices on an ``n x n`` grid over ``[-R, R]^2``, inside the disc, off the BS."""
    ax = np.linspace(-radius, radius, n)
    xx, yy = np.meshgrid(ax, ax)
    rr = np.hypot(xx, yy)
    keep = (rr <= radius) & (rr >= MIN_DEVICE_DISTANCE)
    return np.stack([xx[keep], yy[keep], np.zeros(keep.sum())], axis=-1)


def main(out_dir=None, quick=False, seed=0, show=True):
    """Switching-point map over the cell (``quick``: 13 x 13 devices, else 41 x 41)."""
    p = Params()
    n, samples, altitude = (13, 21, 100.0) if quick else (41, 41, 100.0)
    df = switching_table(device_grid(n, p.cell_radius), altitude, p, samples, show=show)
    plot_switching(df, p, altitude, samples, out_dir)
    return [switching_verdict(df)]
