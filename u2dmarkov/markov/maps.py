"""Transmission-state maps (Fig. 9) and switching points (Proposition 2): the computations.

Figures and verdicts are drawn on top of these by :mod:`u2dmarkov.results.plotting` (the
``u2dmarkov map`` / ``u2dmarkov switching`` commands) and by the reproduction layer.

**Fig. 9 maps.**
What is mapped (decided here, see docs/model.md, "Inner chain"): the **transmission part
only** -- the inner chain's absorption probabilities ``p^u_ts`` (U2D success),
``p^c_ts`` (cellular success) and ``p_tf`` (failure) of the mapped UAV, with the
competition for the ``K`` subchannels against the other ``N - 1`` UAVs.  This is the
paper's "transmission state distribution".  The sensing probability ``p_ss`` (eq. 10) and
the valid-transmission probability ``p_ss (p^u_ts + p^c_ts)`` are reported beside it, never
multiplied into the state maps.

Set-up of both panels (decided where the paper is silent):

* Every UAV **hovers** for the whole cycle (start = end), so its per-frame mode
  probabilities are the same in all ``T_t`` frames.
* The mapped UAV has index 0; the other ``N - 1`` hover at ``altitude`` over their own
  devices, drawn uniform in the cell disc by :func:`u2dmarkov.model.topology.uniform_disc` with
  ``np.random.default_rng(seed)`` (the paper: "other UAVs locate on their mobile devices
  with the altitude of 100 m").  Fig. 9(b) uses **the same** other UAVs as Fig. 9(a).
* Fig. 9(b): device, target and BS collinear, device and target on the **same ray** from
  the BS at angle ``ray_deg`` (default 0, the +x axis); the UAV hovers over the target:
  device ``L_BD (cos phi, sin phi, 0)``, UAV ``L_BT (cos phi, sin phi, 0) + (0, 0, h)``.
* The paper's figure is worth drawing twice: as the paper sets it up (competition) and with
  the mapped UAV alone (``params.n_uavs = 1``), because with competition the others --
  ``P_ts = 1`` to double precision above their devices -- take every subchannel.
* Dominant state: the state whose probability reaches :data:`DOMINANCE_THRESHOLD`
  (0.6); where none does the point is "mixed" (grey), the paper's "grey area".

The computation is the library's one link-state builder and its one focal-UAV chain: the
link state of every grid point (:func:`u2dmarkov.model.link.build_link_state`: ``PU``,
``PC`` and the score that ranks eq. 8) and
:func:`u2dmarkov.markov.focal.focal_absorption` with the mapped UAV as the focal one and
every frame the same (hovering is its special case), vectorised over the grid (v0.1.0's
``hover_states`` / ``served_coefficients`` are gone: hovering is the focal kernel's
special case).  The test suite checks it against
:func:`u2dmarkov.markov.cycle.cycle` point by point.

**Switching points.** For a device at horizontal distance ``L_BD`` from the BS, a single UAV
(no competition) flies at ``altitude`` along the horizontal segment from above the device
(``L_2D = 0``) to above the BS (``L_2D = L_BD``), as in Proposition 2 / Fig. 5.  Its
switching point is where ``PU - PC`` **changes sign** -- located by
:func:`scipy.optimize.brentq` on a bracket from a coarse scan, not where a derivative
vanishes (docs/errata.md, erratum 2) -- reported as the fraction ``L_2D / L_BD``.  The scan has
``n_samples`` equally spaced points including both ends; a device "has no switch" when
``PU - PC`` has the same sign (or is zero) at all of them.  Two sign changes closer than one
scan step would be missed; ``n_sign_changes`` counts those seen.  The reported root is the
first sign change from the device end.  Devices closer than :data:`MIN_DEVICE_DISTANCE` to
the BS are left out.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.optimize import brentq

from .cycle import reward
from .inner import clip_rounding
from .focal import focal_absorption_kernel
from .mapwork import check_map_work, disc_points
from ..model.link import MODE_METHODS, build_link_state
from ..model.params import H_MODEL_MAX, H_MODEL_MIN, Params, as_params
from ..model.sensing import ssp_cycle
from ..model.topology import uniform_disc
from ..model.transmission import mode_probabilities
from ..util.checks import as_choice, as_ground_positions, as_int, as_real
from ..util.progress import progress

__all__ = ["DOMINANCE_THRESHOLD", "STATES", "MIXED", "FIG9A_DEVICE", "FIG9A_TARGET",
           "classify", "other_uav_devices",
           "PlaneMap", "plane_map", "line_map", "MIN_DEVICE_DISTANCE", "ROOT_XTOL",
           "line_uav", "mode_gap", "switching_point", "switching_table",
           "switching_summary", "device_grid"]

#: A state "dominates" a point when its probability reaches this; below it for all three
#: states the point is "mixed".  Above one half, so at most one state can reach it.
DOMINANCE_THRESHOLD = 0.6
#: State names in the order of the codes of :func:`classify` (``MIXED`` = 3).
STATES = ("U2D", "cellular", "failure")
MIXED = 3
#: The paper's Fig. 9(a) geometry [m].
FIG9A_DEVICE = (-350.0, -150.0, 0.0)
FIG9A_TARGET = (50.0, -200.0, 0.0)
#: Points per chunk of mode-probability evaluations (one progress-bar step).
_CHUNK = 4096


# --------------------------------------------------------------------------- kernel
def _hover_states(mode, mode_others, params):
    """Inner-chain absorption of UAV 0 hovering at every point against the hovering others.

    ``mode``: ``(PU, PC, score)`` of the mapped UAV at ``G`` points; ``mode_others``: the
    same of the ``N - 1`` others.  Every frame repeats (hovering), so the frames of
    :func:`u2dmarkov.markov.focal.focal_absorption` are tiles of one.
    """
    t_t = params.t_trans
    pu, pc, score = (np.repeat(a[:, None], t_t, axis=1) for a in mode)
    team = [np.tile(np.concatenate([[0.0], a])[None], (t_t, 1)) for a in mode_others]
    u2d, cell = focal_absorption_kernel(pu, pc, team[0], team[1], score, team[2],
                                        params.n_subchannels, 0)
    fail = 1.0 - u2d - cell
    clip_rounding(t_t, u2d, cell, fail)
    return u2d, cell, fail


def classify(u2d, cellular, failed, threshold=DOMINANCE_THRESHOLD):
    """Dominant-state code per point: 0 U2D, 1 cellular, 2 failure, 3 (``MIXED``) none.

    A state dominates where its probability is ``>= threshold``; ``threshold`` must be in
    (0.5, 1] so that at most one state can.

    Examples
    --------
    >>> classify([0.7, 0.1, 0.2, 0.4], [0.2, 0.8, 0.2, 0.4], [0.1, 0.1, 0.6, 0.2]).tolist()
    [0, 1, 2, 3]
    """
    threshold = _check_threshold(threshold)
    p = np.stack(np.broadcast_arrays(*(np.asarray(x, dtype=float)
                         for x in (u2d, cellular, failed))), axis=-1)
    code = np.argmax(p, axis=-1)
    return np.where(np.max(p, axis=-1) >= threshold, code, MIXED)


# --------------------------------------------------------------------------- maps
def other_uav_devices(params, seed):
    """Devices of the ``N - 1`` other UAVs, uniform in the cell disc, seeded ``(N-1, 3)``."""
    return uniform_disc(params.n_uavs - 1, params.cell_radius, np.random.default_rng(seed))


def _check_altitude(altitude):
    return as_real(altitude, "altitude", H_MODEL_MIN, H_MODEL_MAX, lo_open=True,
                   what=f"a UAV height in the UMi-AV range ({H_MODEL_MIN}, {H_MODEL_MAX}] m")


def _check_grid(n):
    return as_int(n, "grid (points per axis)", 3)


def _check_threshold(threshold):
    return as_real(threshold, "threshold", 0.5, 1.0, lo_open=True)


def _map_args(params, method, altitude, grid, threshold):
    """The validated common arguments of the maps."""
    return (as_params(params), as_choice(method, "method", MODE_METHODS),
            _check_altitude(altitude), _check_grid(grid), _check_threshold(threshold))


def _modes(uav, device, params, method, show=False):
    """``(PU, PC, score)`` over ``(G, 3)`` points, the score the ranking ``-(1 - P_ts)`` of
    eq. (8): one :func:`~u2dmarkov.model.link.build_link_state` per chunk, with a progress
    bar."""
    g = uav.shape[0]
    pu, pc, score = np.empty(g), np.empty(g), np.empty(g)
    dev = np.broadcast_to(device, uav.shape)
    starts = range(0, g, _CHUNK)
    for i in progress(starts, "mode probabilities", total=len(starts), enable=show):
        sl = slice(i, i + _CHUNK)
        s = build_link_state(uav[sl], dev[sl], params, method)
        pu[sl], pc[sl], score[sl] = s.mode_u, s.mode_c, s.score
    return pu, pc, score


def _others(params, seed, altitude, method):
    dev = other_uav_devices(params, seed)
    return dev, _modes(dev + np.array([0.0, 0.0, altitude]), dev, params, method)


@dataclass(frozen=True)
class PlaneMap:
    """A state map: the tidy table, the grid axes and what produced it."""

    df: pd.DataFrame
    axes: tuple
    other_devices: np.ndarray
    params: Params
    threshold: float
    seconds: float
    meta: dict


def _states_frame(mode, mode_others, params, threshold):
    u2d, cell, fail = _hover_states(mode, mode_others, params)
    return dict(pu=mode[0], pc=mode[1], u2d=u2d, cellular=cell, failed=fail,
                state=classify(u2d, cell, fail, threshold))


def plane_map(device=FIG9A_DEVICE, target=FIG9A_TARGET, altitude=100.0, params=None,
              grid=201, seed=0, threshold=DOMINANCE_THRESHOLD, method="exact", show=False):
    """Fig. 9(a): state distribution of UAV 0 hovering at every grid point of the cell.

    Parameters
    ----------
    device, target : array_like, shape (3,)
        The mapped UAV's device and sensing target on the ground [m].
    altitude : float
        Height of every UAV [m], in (22.5, 300].
    params : Params, optional
        ``n_uavs`` (``N``), ``n_subchannels`` (``K``), ``t_trans`` ... (default ``Params()``).
    grid : int
        Points per axis over ``[-R, R]^2``; only points in the cell disc are computed.  The
        map's work with the other UAVs and the frames is at most
        :data:`u2dmarkov.markov.mapwork.MAP_MAX_WORK` (``ValueError`` before any work).
    seed : int
        Seed of the other UAVs' devices (:func:`other_uav_devices`).
    threshold : float
        Dominance threshold of :func:`classify`.
    method : {"exact", "paper"}
        Mode-selection method.
    show : bool
        Progress bar on stderr.

    Returns
    -------
    PlaneMap
        ``df`` columns ``x, y`` [m], ``pu, pc`` (given a subchannel), ``u2d, cellular,
        failed`` (``p^u_ts, p^c_ts, p_tf``), ``state`` (code), ``ssp`` (``p_ss``),
        ``valid`` (``p_ss (p^u_ts + p^c_ts)``).

    Examples
    --------
    >>> m = plane_map(grid=5, params=Params(n_uavs=3))
    >>> len(m.df), bool(np.allclose(m.df.u2d + m.df.cellular + m.df.failed, 1.0))
    (13, True)
    """
    p, method, altitude, n, threshold = _map_args(params, method, altitude, grid, threshold)
    check_map_work(p, disc_points(n))
    device = as_ground_positions(device, "device")
    target = as_ground_positions(target, "target")
    if device.shape != (3,) or target.shape != (3,):
        raise ValueError(f"device and target must be (x, y, z) triples, got shapes "
           f"{device.shape} and {target.shape}")
    t0 = time.perf_counter()
    ax = np.linspace(-p.cell_radius, p.cell_radius, n)
    xx, yy = np.meshgrid(ax, ax)
    inside = np.hypot(xx, yy) <= p.cell_radius
    uav = np.stack([xx[inside], yy[inside], np.full(inside.sum(), altitude)], axis=-1)
    other_dev, mode_o = _others(p, seed, altitude, method)
    cols = _states_frame(_modes(uav, device, p, method, show), mode_o, p, threshold)
    ssp = ssp_cycle(uav, uav, target, p)
    df = pd.DataFrame(dict(x=uav[:, 0], y=uav[:, 1], **cols, ssp=ssp,
             valid=reward(ssp, cols["u2d"], cols["cellular"])))
    return PlaneMap(df, (ax, ax), other_dev, p, threshold, time.perf_counter() - t0,
                    dict(device=device, target=target, altitude=altitude, seed=seed,
           method=method))


def line_map(altitude=100.0, params=None, grid=201, seed=0, threshold=DOMINANCE_THRESHOLD,
             method="exact", ray_deg=0.0, show=False):
    """Fig. 9(b): state distribution over (L_BD, L_BT) in [0, R]^2, BS-device-target collinear.

    Device at ``L_BD`` and target at ``L_BT`` on the same ray from the BS (angle
    ``ray_deg`` [deg] from the +x axis); the UAV hovers over the target at ``altitude``;
    the other UAVs are those of :func:`plane_map` with the same ``seed``.  The
    ``grid x grid`` points' work is bounded as :func:`plane_map`'s
    (:data:`u2dmarkov.markov.mapwork.MAP_MAX_WORK`).

    Returns
    -------
    PlaneMap
        ``df`` columns ``l_bd, l_bt`` [m] and the state columns of :func:`plane_map`.

    Examples
    --------
    >>> m = line_map(grid=3, params=Params(n_uavs=2))
    >>> m.df[["l_bd", "l_bt"]].shape
    (9, 2)
    """
    p, method, altitude, n, threshold = _map_args(params, method, altitude, grid, threshold)
    check_map_work(p, n * n)
    ray_deg = as_real(ray_deg, "ray_deg")
    t0 = time.perf_counter()
    ax = np.linspace(0.0, p.cell_radius, n)
    bd, bt = np.meshgrid(ax, ax)  # x: L_BD, y: L_BT
    bd, bt = bd.ravel(), bt.ravel()
    u = np.array([math.cos(math.radians(ray_deg)), math.sin(math.radians(ray_deg)), 0.0])
    device = bd[:, None] * u
    uav = bt[:, None] * u + np.array([0.0, 0.0, altitude])
    other_dev, mode_o = _others(p, seed, altitude, method)
    cols = _states_frame(_modes(uav, device, p, method, show), mode_o, p, threshold)
    ssp = ssp_cycle(uav, uav, uav * np.array([1.0, 1.0, 0.0]), p)
    df = pd.DataFrame(dict(l_bd=bd, l_bt=bt, **cols, ssp=ssp,
             valid=reward(ssp, cols["u2d"], cols["cellular"])))
    return PlaneMap(df, (ax, ax), other_dev, p, threshold, time.perf_counter() - t0,
                    dict(altitude=altitude, seed=seed, method=method, ray_deg=ray_deg))



# --------------------------------------------------------------------------- switching
#: Devices nearer than this to the BS [m] have no device-BS line to speak of.
MIN_DEVICE_DISTANCE = 1.0
#: Absolute tolerance of the root in L_2D [m]: a centimetre, far below any map resolution.
ROOT_XTOL = 1e-2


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
    _check_altitude(altitude)
    as_int(n_samples, "n_samples", 2)
    as_choice(method, "method", MODE_METHODS)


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
    Paper Proposition 2 and its proof; docs/errata.md, erratum 2.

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
    p = as_params(params)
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


def switching_summary(df) -> dict:
    """Summary numbers of a :func:`switching_table`: how many devices, the fraction with a
    switch, with more than one sign change, the median/min/max switching fraction and the
    largest ``L_BD`` of a device without a switch (NaN where undefined).

    Examples
    --------
    >>> d = pd.DataFrame(dict(has_switch=[True, True, False], n_sign_changes=[1, 2, 0],
    ...                       fraction=[0.4, 0.5, np.nan], l_bd=[100.0, 200.0, 50.0]))
    >>> s = switching_summary(d)
    >>> s["devices"], round(s["frac_with_switch"], 3), s["no_switch_l_bd_max"]
    (3, 0.667, 50.0)
    """
    n = len(df)
    if n == 0:
        raise ValueError("no device positions to summarise")
    f = float(df.has_switch.mean())
    nos = df[~df.has_switch]
    return {"devices": n, "frac_with_switch": f,
            "frac_multiple_changes": float((df.n_sign_changes > 1).mean()),
            "median_fraction": float(np.nanmedian(df.fraction)) if f > 0 else math.nan,
            "min_fraction": float(np.nanmin(df.fraction)) if f > 0 else math.nan,
            "max_fraction": float(np.nanmax(df.fraction)) if f > 0 else math.nan,
            "no_switch_l_bd_max": float(nos.l_bd.max()) if len(nos) else math.nan}


def device_grid(n, radius):
    """Devices on an ``n x n`` grid over ``[-R, R]^2``, inside the disc, off the BS."""
    ax = np.linspace(-radius, radius, n)
    xx, yy = np.meshgrid(ax, ax)
    rr = np.hypot(xx, yy)
    keep = (rr <= radius) & (rr >= MIN_DEVICE_DISTANCE)
    return np.stack([xx[keep], yy[keep], np.zeros(keep.sum())], axis=-1)
