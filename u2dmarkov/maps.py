"""Transmission-state maps (Fig. 9) and switching points (Proposition 2): the computations.

Figures and verdicts are drawn on top of these by :mod:`u2dmarkov.plotting` (the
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
  devices, drawn uniform in the cell disc by :func:`u2dmarkov.topology.uniform_disc` with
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

The kernel (:func:`hover_states`) is exact and vectorised: with every UAV hovering, the
ranking of eq. (8) is the same in all frames, so whether the mapped UAV is served in a
frame depends only on the ``r`` other UAVs ranked above it, whose chain does not see the
mapped UAV at all.  A small dynamic programme over those UAVs' pending sets gives, for each
rank ``r``, the coefficients ``c[r, j]`` = P(the mapped UAV is served in some frame after
``j`` earlier services | it keeps failing); then

.. math::
    p^u_{ts} = \\mathbb{P}^u \\sum_j c_{r,j} (1 - \\mathbb{P}_{ts})^j, \\qquad
    p^c_{ts} = \\mathbb{P}^c \\sum_j c_{r,j} (1 - \\mathbb{P}_{ts})^j,

with ``r`` the number of others whose score ``P_ts`` beats the mapped UAV's (ties go to the
lower index).  The test suite checks it against :func:`u2dmarkov.chain.cycle` point by
point.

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
import numbers
import time
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.optimize import brentq

from .params import Params
from .progress import progress
from .sensing import ssp_cycle
from .topology import uniform_disc
from .transmission import MODE_METHODS, mode_probabilities, outage_total

__all__ = ["DOMINANCE_THRESHOLD", "STATES", "MIXED", "FIG9A_DEVICE", "FIG9A_TARGET",
           "served_coefficients", "hover_states", "classify", "other_uav_devices",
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
def _check_k_t(n_subchannels, t_trans):
    for name, v in (("n_subchannels", n_subchannels), ("t_trans", t_trans)):
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
    return int(n_subchannels), int(t_trans)


def served_coefficients(scores_ahead, n_subchannels, t_trans):
    """Service coefficients of a hovering UAV ranked below ``r`` others, for every ``r``.

    Parameters
    ----------
    scores_ahead : array_like, shape (M,)
        Success probabilities ``P_ts`` of the other UAVs **in allocation order** (best
        first, ties already broken), each in [0, 1].
    n_subchannels, t_trans : int
        ``K`` and ``T_t``.

    Returns
    -------
    ndarray, shape (M + 1, T_t)
        ``c[r, j]``: probability that a UAV with the ``r`` best others ahead of it is served
        in some frame after having been served (and failed) in ``j`` earlier frames,
        given it never succeeds.  The others ahead evolve as their own chain (a lower-ranked
        UAV never takes their subchannel).  ``r < K``: served every frame (``c = 1``);
        ``r >= K T_t``: never served (``c = 0``).

    Examples
    --------
    One subchannel, two frames, one UAV ahead succeeding w.p. 0.4: served in frame 2 only
    if it succeeded in frame 1.

    >>> served_coefficients([0.4], 1, 2)
    array([[1. , 1. ],
           [0.4, 0. ]])
    """
    s = np.asarray(scores_ahead, dtype=float)
    if s.ndim != 1 or not np.all((s >= 0.0) & (s <= 1.0)):
        raise ValueError(f"scores_ahead must be a 1-D array of probabilities, got {s!r}")
    k, t_t = _check_k_t(n_subchannels, t_trans)
    m = s.size
    c = np.zeros((m + 1, t_t))
    c[:min(k, m + 1)] = 1.0
    sl = s.tolist()
    for r in range(k, min(m, k * t_t - 1) + 1):
        # distribution over (pending mask of the r ahead, services so far)
        dist = {((1 << r) - 1, 0): 1.0}
        for _ in range(t_t):
            nxt = {}
            for (mask, j), q in dist.items():
                pend = [a for a in range(r) if mask >> a & 1]
                served_ahead = pend[:k]
                if len(pend) < k:        # a subchannel is left for our UAV
                    c[r, j] += q
                    j += 1
                outs = [(mask, q)]
                for a in served_ahead:   # each served UAV ahead succeeds independently
                    outs = ([(mm, qq * (1.0 - sl[a])) for mm, qq in outs]
                            + [(mm & ~(1 << a), qq * sl[a]) for mm, qq in outs])
                for mm, qq in outs:
                    if qq != 0.0:
                        nxt[(mm, j)] = nxt.get((mm, j), 0.0) + qq
            dist = nxt
    return c


def hover_states(pu, pc, pu_others, pc_others, n_subchannels, t_trans, index=0,
                 score=None, score_others=None):
    """Inner-chain absorption of one hovering UAV against fixed hovering others.

    Parameters
    ----------
    pu, pc : array_like, shape (...)
        The mapped UAV's mode probabilities given a subchannel (the same in every frame).
    pu_others, pc_others : array_like, shape (N-1,)
        The other UAVs' mode probabilities (same in every frame), in index order skipping
        the mapped UAV.
    n_subchannels, t_trans : int
        ``K`` and ``T_t``.
    index : int
        The mapped UAV's index among all ``N`` (ties of eq. 8 go to the lower index).

    Returns
    -------
    (u2d, cellular, failed) : tuple of ndarray, shape (...)
        ``p^u_ts``, ``p^c_ts``, ``p_tf`` of the mapped UAV; they sum to 1.

    Notes
    -----
    .. math::
        p^u_{ts} = \\mathbb{P}^u A, \\quad p^c_{ts} = \\mathbb{P}^c A, \\quad
        A = \\sum_{j=0}^{T_t-1} c_{r,j} (1 - \\mathbb{P}^u - \\mathbb{P}^c)^j

    with ``c`` from :func:`served_coefficients` and ``r`` the number of others ranked
    above (score greater, or equal with a lower index).  Equal to
    :func:`u2dmarkov.chain.cycle` with every UAV hovering (tested to 1e-12).

    References
    ----------
    Paper eqs. (8), (13)-(14), Table II; docs/model.md, "Inner chain".

    Examples
    --------
    >>> u, c, f = hover_states([0.5, 0.1], [0.2, 0.1], [0.6], [0.3], 1, 1)
    >>> u.tolist(), f.tolist()   # K = 1 and both points rank below the other UAV
    ([0.0, 0.0], [1.0, 1.0])
    >>> float(hover_states(0.5, 0.2, [0.6], [0.3], 2, 1)[0])   # K = 2: always served
    0.5
    """
    pu = np.asarray(pu, dtype=float)
    pc = np.asarray(pc, dtype=float)
    po = np.asarray(pu_others, dtype=float).reshape(-1)
    qo = np.asarray(pc_others, dtype=float).reshape(-1)
    for name, a in (("pu", pu), ("pc", pc), ("pu_others", po), ("pc_others", qo)):
        if not np.all((a >= 0.0) & (a <= 1.0)):
            raise ValueError(f"{name} must be probabilities in [0, 1]")
    if po.shape != qo.shape:
        raise ValueError(f"pu_others and pc_others must have the same shape, got "
           f"{po.shape} and {qo.shape}")
    if isinstance(index, bool) or not isinstance(index, numbers.Integral) \
            or not 0 <= index <= po.size:
        raise ValueError(f"index must be an integer in [0, {po.size}], got {index!r}")
    k, t_t = _check_k_t(n_subchannels, t_trans)
    full_index = np.arange(po.size) + (np.arange(po.size) >= index)
    so = po + qo
    # ranking (eq. 8): by the given scores (cycle() passes -(1 - P_ts) from the outage),
    # else by PU + PC; success probabilities are always PU + PC
    ro = so if score_others is None else np.asarray(score_others, dtype=float).reshape(-1)
    order = np.lexsort((full_index, -ro))           # best first, ties to the lower index
    c = served_coefficients(so[order], k, t_t)       # (N, T_t)
    s = pu + pc
    rs = s if score is None else np.asarray(score, dtype=float)
    if ro.shape != so.shape or rs.shape != s.shape:
        raise ValueError("score and score_others must have the shapes of pu and pu_others")
    ahead = (ro > rs[..., None]) | ((ro == rs[..., None]) & (full_index < index))
    r = ahead.sum(axis=-1)
    stay = 1.0 - s
    a = sum(c[r, j] * stay ** j for j in range(t_t))
    u2d, cell = pu * a, pc * a
    return u2d, cell, 1.0 - u2d - cell


def classify(u2d, cellular, failed, threshold=DOMINANCE_THRESHOLD):
    """Dominant-state code per point: 0 U2D, 1 cellular, 2 failure, 3 (``MIXED``) none.

    A state dominates where its probability is ``>= threshold``; ``threshold`` must be in
    (0.5, 1] so that at most one state can.

    Examples
    --------
    >>> classify([0.7, 0.1, 0.2, 0.4], [0.2, 0.8, 0.2, 0.4], [0.1, 0.1, 0.6, 0.2]).tolist()
    [0, 1, 2, 3]
    """
    if not (isinstance(threshold, numbers.Real) and 0.5 < threshold <= 1.0):
        raise ValueError(f"threshold must be a number in (0.5, 1], got {threshold!r}")
    p = np.stack(np.broadcast_arrays(*(np.asarray(x, dtype=float)
                         for x in (u2d, cellular, failed))), axis=-1)
    code = np.argmax(p, axis=-1)
    return np.where(np.max(p, axis=-1) >= threshold, code, MIXED)


# --------------------------------------------------------------------------- maps
def other_uav_devices(params, seed):
    """Devices of the ``N - 1`` other UAVs, uniform in the cell disc, seeded ``(N-1, 3)``."""
    return uniform_disc(params.n_uavs - 1, params.cell_radius, np.random.default_rng(seed))


def _check_altitude(altitude, params):
    if not (isinstance(altitude, numbers.Real) and not isinstance(altitude, bool)
            and math.isfinite(altitude) and 22.5 < altitude <= 300.0):
        raise ValueError(f"altitude must be a UAV height in the UMi-AV range (22.5, 300] m, "
           f"got {altitude!r}")
    return float(altitude)


def _check_grid(n):
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 3:
        raise ValueError(f"grid must be an integer >= 3 (points per axis), got {n!r}")
    return int(n)


def _chunked_modes(uav, device, params, method, show):
    """``mode_probabilities`` and the ranking score ``-(1 - P_ts)`` over ``(G, 3)`` points
    in chunks, with a progress bar."""
    g = uav.shape[0]
    pu, pc, score = np.empty(g), np.empty(g), np.empty(g)
    dev = np.broadcast_to(np.asarray(device, dtype=float), uav.shape)
    starts = range(0, g, _CHUNK)
    for i in progress(starts, "mode probabilities", total=len(starts), enable=show):
        sl = slice(i, i + _CHUNK)
        pu[sl], pc[sl] = mode_probabilities(uav[sl], dev[sl], params, method)
        score[sl] = -np.asarray(outage_total(uav[sl], dev[sl], params))
    return pu, pc, score


def _others(params, seed, altitude, method):
    dev = other_uav_devices(params, seed)
    uav = dev + np.array([0.0, 0.0, altitude])
    if dev.shape[0] == 0:
        return dev, np.zeros(0), np.zeros(0), np.zeros(0)
    po, qo = mode_probabilities(uav, dev, params, method)
    so = -np.asarray(outage_total(uav, dev, params))
    return dev, np.atleast_1d(po), np.atleast_1d(qo), np.atleast_1d(so)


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


def _states_frame(pu, pc, po, qo, params, threshold, score, score_o):
    u2d, cell, fail = hover_states(pu, pc, po, qo, params.n_subchannels, params.t_trans,
                                   0, score, score_o)
    return dict(pu=pu, pc=pc, u2d=u2d, cellular=cell, failed=fail,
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
        Points per axis over ``[-R, R]^2``; only points in the cell disc are computed.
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
    p = params if params is not None else Params()
    if method not in MODE_METHODS:
        raise ValueError(f"method must be one of {MODE_METHODS}, got {method!r}")
    altitude = _check_altitude(altitude, p)
    n = _check_grid(grid)
    device = np.asarray(device, dtype=float)
    target = np.asarray(target, dtype=float)
    if device.shape != (3,) or target.shape != (3,):
        raise ValueError(f"device and target must be (x, y, z) triples, got shapes "
           f"{device.shape} and {target.shape}")
    t0 = time.perf_counter()
    ax = np.linspace(-p.cell_radius, p.cell_radius, n)
    xx, yy = np.meshgrid(ax, ax)
    inside = np.hypot(xx, yy) <= p.cell_radius
    uav = np.stack([xx[inside], yy[inside], np.full(inside.sum(), altitude)], axis=-1)
    other_dev, po, qo, so = _others(p, seed, altitude, method)
    pu, pc, score = _chunked_modes(uav, device, p, method, show)
    cols = _states_frame(pu, pc, po, qo, p, threshold, score, so)
    ssp = ssp_cycle(uav, uav, target, p)
    df = pd.DataFrame(dict(x=uav[:, 0], y=uav[:, 1], **cols, ssp=ssp,
             valid=ssp * (cols["u2d"] + cols["cellular"])))
    return PlaneMap(df, (ax, ax), other_dev, p, threshold, time.perf_counter() - t0,
                    dict(device=device, target=target, altitude=altitude, seed=seed,
           method=method))


def line_map(altitude=100.0, params=None, grid=201, seed=0, threshold=DOMINANCE_THRESHOLD,
             method="exact", ray_deg=0.0, show=False):
    """Fig. 9(b): state distribution over (L_BD, L_BT) in [0, R]^2, BS-device-target collinear.

    Device at ``L_BD`` and target at ``L_BT`` on the same ray from the BS (angle
    ``ray_deg`` [deg] from the +x axis); the UAV hovers over the target at ``altitude``;
    the other UAVs are those of :func:`plane_map` with the same ``seed``.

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
    p = params if params is not None else Params()
    if method not in MODE_METHODS:
        raise ValueError(f"method must be one of {MODE_METHODS}, got {method!r}")
    altitude = _check_altitude(altitude, p)
    n = _check_grid(grid)
    t0 = time.perf_counter()
    ax = np.linspace(0.0, p.cell_radius, n)
    bd, bt = np.meshgrid(ax, ax)  # x: L_BD, y: L_BT
    bd, bt = bd.ravel(), bt.ravel()
    u = np.array([math.cos(math.radians(ray_deg)), math.sin(math.radians(ray_deg)), 0.0])
    device = bd[:, None] * u
    uav = bt[:, None] * u + np.array([0.0, 0.0, altitude])
    other_dev, po, qo, so = _others(p, seed, altitude, method)
    pu, pc, score = _chunked_modes(uav, device, p, method, show)
    cols = _states_frame(pu, pc, po, qo, p, threshold, score, so)
    ssp = ssp_cycle(uav, uav, uav * np.array([1.0, 1.0, 0.0]), p)
    df = pd.DataFrame(dict(l_bd=bd, l_bt=bt, **cols, ssp=ssp,
             valid=ssp * (cols["u2d"] + cols["cellular"])))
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
