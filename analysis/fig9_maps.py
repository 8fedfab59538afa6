"""Fig. 9: transmission-state distribution of one UAV over the cell, and over (L_BD, L_BT).

What is mapped (decided here, see ``DESIGN.md`` §1 "Inner chain"): the **transmission part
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
* :func:`main` draws each map twice: as the paper sets it up (competition) and with the
  mapped UAV alone (``N = 1``), because with competition the others -- ``P_ts = 1`` to
  double precision above their devices -- take every subchannel (see :func:`main`).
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
"""
from __future__ import annotations

import math
import numbers
import time
from dataclasses import dataclass

import numpy as np
import pandas as pd

from analysis.common import (BS_STYLE, DEVICE_STYLE, TARGET_STYLE, Verdict, caption_for,
               figure, progress, save_figure)
from u2dmarkov import Params
from u2dmarkov.sensing import ssp_cycle
from u2dmarkov.topology import uniform_disc
from u2dmarkov.transmission import MODE_METHODS, mode_probabilities, outage_total

__all__ = ["DOMINANCE_THRESHOLD", "STATES", "STATE_COLORS", "MIXED", "FIG9A_DEVICE",
           "FIG9A_TARGET", "CLAIM_HOLDS_FRACTION", "CLAIM_PARTLY_FRACTION",
           "served_coefficients", "hover_states", "classify", "other_uav_devices",
           "PlaneMap", "plane_map", "line_map", "region_verdict", "plot_plane_map",
           "plot_line_map", "main"]

#: A state "dominates" a point when its probability reaches this; below it for all three
#: states the point is "mixed".  Above one half, so at most one state can reach it.
DOMINANCE_THRESHOLD = 0.6
#: State names in the order of the codes of :func:`classify` (``MIXED`` = 3).
STATES = ("U2D", "cellular", "failure")
MIXED = 3
STATE_COLORS = ("tab:blue", "tab:orange", "tab:red", "0.75")
#: The paper's Fig. 9(a) geometry [m].
FIG9A_DEVICE = (-350.0, -150.0, 0.0)
FIG9A_TARGET = (50.0, -200.0, 0.0)
#: A conclusion "holds" when the stated state dominates at least this fraction of its
#: region: 90 %, leaving room for the region's edge cells falling into the mixed zone.
CLAIM_HOLDS_FRACTION = 0.9
#: ... and "partly" holds when it dominates at least half of the region.
CLAIM_PARTLY_FRACTION = 0.5
#: ``P_ts`` this close to 1 is "numerically 1": a UAV hovering right above its device has
#: ``1 - P_ts`` of order 1e-13 or below, so rankings among such UAVs are rounding noise.
PTS_ONE_TOL = 1e-12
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
    Paper eqs. (8), (13)-(14), Table II; ``DESIGN.md`` §1 "Inner chain".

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


# --------------------------------------------------------------------------- verdicts
def region_verdict(claim, state_codes, region, state, figure_name="", source="", pts=None):
    """Verdict "``state`` dominates ``region``" from a map's state codes.

    ``holds`` if the stated state dominates at least :data:`CLAIM_HOLDS_FRACTION` of the
    region's points, ``partly`` if at least :data:`CLAIM_PARTLY_FRACTION`, else ``fails``.
    The numbers give the fraction of the region in each state (and mixed), and, if the
    mapped UAV's ``pts`` (``P_ts``) is given, the fraction of the region where it is within
    :data:`PTS_ONE_TOL` of 1 (``frac_pts_near_1``: where eq. (8)'s ranking against the
    other hovering UAVs, themselves at ``P_ts ~ 1``, rests on rounding-level differences).

    Examples
    --------
    >>> v = region_verdict("U2D near", np.array([0, 0, 0, 3]), np.array([1, 1, 1, 0], bool), 0)
    >>> v.verdict, v.numbers["frac_U2D"]
    ('holds', 1.0)
    """
    codes = np.asarray(state_codes)
    region = np.asarray(region, dtype=bool)
    if codes.shape != region.shape:
        raise ValueError(f"state_codes and region must have the same shape, got "
           f"{codes.shape} and {region.shape}")
    if state not in range(len(STATES)):
        raise ValueError(f"state must be one of 0, 1, 2 ({STATES}), got {state!r}")
    n = int(region.sum())
    if n == 0:
        raise ValueError("region contains no grid point; refine the grid")
    inside = codes[region]
    fr = {name: float(np.mean(inside == i)) for i, name in enumerate(STATES + ("mixed",))}
    f = fr[STATES[state]]
    verdict = ("holds" if f >= CLAIM_HOLDS_FRACTION else
               "partly" if f >= CLAIM_PARTLY_FRACTION else "fails")
    numbers_ = {"region_points": n, f"frac_{STATES[state]}": f}
    numbers_.update({f"frac_{k}": v for k, v in fr.items() if k != STATES[state]})
    if pts is not None:
        numbers_["frac_pts_near_1"] = float(np.mean(np.asarray(pts)[region]
                                                     >= 1.0 - PTS_ONE_TOL))
    return Verdict(claim, verdict, numbers_, figure_name, source)


def _with_pts(spec, d):
    """``region_verdict(*spec)`` with the map's ``P_ts`` for the tie diagnostic."""
    return region_verdict(*spec, pts=(d.pu + d.pc).to_numpy())


def _fig9a_verdicts(m, fig):
    d = m.df
    dev, p = m.meta["device"], m.params
    d_dev = np.hypot(d.x - dev[0], d.y - dev[1])
    d_bs = np.hypot(d.x, d.y)
    src = "Section VII (Fig. 9(a) text)"
    return [_with_pts(v, d) for v in (
        ("Fig. 9(a): U2D dominates with the UAV close to its device "
         "(within 75 m horizontally)", d.state, d_dev < 75.0, 0, fig, src),
        ("Fig. 9(a): cellular dominates with the UAV close to the BS "
         "(within 75 m horizontally)", d.state, d_bs < 75.0, 1, fig, src),
        ("Fig. 9(a): transmissions fail far from both device and BS "
         f"(> 350 m from each, inside the {p.cell_radius:g} m cell)",
         d.state, (d_dev > 350.0) & (d_bs > 350.0), 2, fig, src),
    )]


#: Regions of the three conclusions on the (L_BD, L_BT) plane [m].
CONCLUSION_REGIONS = {
    "close": "|L_BD - L_BT| < 50",
    "cellular": "L_BT < 150 and L_BD > 350",
    "failure": "L_BT > 350 and L_BD < 150",
}


def conclusion_verdicts(m, fig=""):
    """The paper's three conclusions (Section VIII) checked on a :func:`line_map`."""
    d = m.df
    src = "Section VIII, conclusions 1-3; Fig. 9(b)"
    return [_with_pts(v, d) for v in (
        ("U2D when device and target are close (" + CONCLUSION_REGIONS["close"]
         + " m)", d.state, np.abs(d.l_bd - d.l_bt) < 50.0, 0, fig, src),
        ("cellular when the target is near the BS and the device at the cell "
         "edge (" + CONCLUSION_REGIONS["cellular"] + " m)", d.state,
         (d.l_bt < 150.0) & (d.l_bd > 350.0), 1, fig, src),
        ("failure when the target is at the cell edge and the device near the "
         "BS (" + CONCLUSION_REGIONS["failure"] + " m)", d.state,
         (d.l_bt > 350.0) & (d.l_bd < 150.0), 2, fig, src),
    )]


# --------------------------------------------------------------------------- plots
def _state_image(ax, codes2d, extent):
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    cmap = ListedColormap(STATE_COLORS).with_extremes(bad="white")
    ax.imshow(np.ma.masked_invalid(codes2d), origin="lower", extent=extent, cmap=cmap,
              vmin=-0.5, vmax=3.5, interpolation="nearest")
    return [Patch(color=c, label=l) for c, l in zip(STATE_COLORS, STATES + ("mixed",))]


def _to_image(values, mask_shape, inside):
    img = np.full(mask_shape, np.nan)
    img[inside] = values
    return img


def plot_plane_map(m, out_dir=None, name="fig9a_map"):
    """Fig. 9(a) figure: dominant state, ``p^u_ts``, ``p^c_ts``, ``p_tf``, ``p_ss``, valid."""
    ax_x, ax_y = m.axes
    xx, yy = np.meshgrid(ax_x, ax_y)
    inside = np.hypot(xx, yy) <= m.params.cell_radius
    extent = (ax_x[0], ax_x[-1], ax_y[0], ax_y[-1])
    d = m.df
    fig, axs = figure(2, 3, figsize=(13, 8.2))
    handles = _state_image(axs[0, 0], _to_image(d.state.to_numpy(float), xx.shape, inside),
             extent)
    axs[0, 0].set_title(f"dominant state (>= {m.threshold:g}; else mixed)")
    panels = [("u2d", "p^u_ts: U2D success"), ("cellular", "p^c_ts: cellular success"),
              ("failed", "p_tf: failure"), ("ssp", "p_ss: sensing success (eq. 10)"),
              ("valid", "p_ss (p^u_ts + p^c_ts): valid transmission")]
    for ax, (col, title) in zip(axs.flat[1:], panels):
        im = ax.imshow(_to_image(d[col].to_numpy(), xx.shape, inside), origin="lower",
                       extent=extent, vmin=0, vmax=1)
        fig.colorbar(im, ax=ax, shrink=0.85, label="probability")
        ax.set_title(title)
    dev, tgt = m.meta["device"], m.meta["target"]
    for ax in axs.flat:
        ax.plot(0, 0, **BS_STYLE)
        ax.plot(dev[0], dev[1], **DEVICE_STYLE)
        ax.plot(tgt[0], tgt[1], **TARGET_STYLE)
        ax.plot(m.other_devices[:, 0], m.other_devices[:, 1], "x", color="black",
                markersize=5, linestyle="none", label="other UAVs (hovering)")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal")
        ax.grid(False)
    h0, _ = axs[0, 0].get_legend_handles_labels()
    fig.legend(handles=handles + h0, fontsize=8, loc="outside upper center", ncol=9)
    cap = ("Fig. 9(a): transmission part of UAV 1 hovering at each point (inner chain); "
           + _others_text(m) + caption_for(
               m.params, N=m.params.n_uavs, K=m.params.n_subchannels,
               T_t=m.params.t_trans, h=f"{m.meta['altitude']:g} m", method=m.meta["method"],
               grid=f"{len(ax_x)}x{len(ax_y)}"))
    return save_figure(fig, out_dir, name, cap, d)


def plot_line_map(m, out_dir=None, name="fig9b_map"):
    """Fig. 9(b) figure: dominant state and the three probabilities over (L_BD, L_BT)."""
    ax_x, ax_y = m.axes
    shape = (len(ax_y), len(ax_x))
    extent = (ax_x[0], ax_x[-1], ax_y[0], ax_y[-1])
    d = m.df
    fig, axs = figure(2, 2, figsize=(10, 8.4))
    handles = _state_image(axs[0, 0], d.state.to_numpy(float).reshape(shape), extent)
    axs[0, 0].set_title(f"dominant state (>= {m.threshold:g}; else mixed)")
    panels = [("u2d", "p^u_ts: U2D success"), ("cellular", "p^c_ts: cellular success"),
              ("failed", "p_tf: failure")]
    for ax, (col, title) in zip(axs.flat[1:], panels):
        im = ax.imshow(d[col].to_numpy().reshape(shape), origin="lower", extent=extent,
                       vmin=0, vmax=1)
        fig.colorbar(im, ax=ax, shrink=0.85, label="probability")
        ax.set_title(title)
    r = m.params.cell_radius
    for ax in axs.flat:
        ax.plot([0, r], [0, r], "--", color="white", lw=1.5, label="L_BD = L_BT")
        ax.plot(0, 0, **{**BS_STYLE, "label": "BS (L = 0)"})
        ax.plot([50, r], [0, r - 50], ":", color="black", lw=1)
        ax.plot([0, r - 50], [50, r], ":", color="black", lw=1)
        for (x0, x1, y0, y1) in ((350, r, 0, 150), (0, 150, 350, r)):
            ax.add_patch(_rect(x0, x1, y0, y1))
        ax.set_xlabel("L_BD: BS-device distance [m]")
        ax.set_ylabel("L_BT: BS-target distance [m] (UAV above target)")
        ax.set_aspect("equal")
        ax.grid(False)
    h0, _ = axs[0, 0].get_legend_handles_labels()
    fig.legend(handles=handles + h0, fontsize=8, loc="outside upper center", ncol=9)
    cap = ("Fig. 9(b): UAV 1 hovering over its target; BS, device, target collinear on the ray "
           f"at {m.meta['ray_deg']:g} deg; " + _others_text(m) + "dotted: regions of conclusions 1-3 (band |L_BD-L_BT| < 50 m, two corner boxes). "
           + caption_for(m.params, N=m.params.n_uavs, K=m.params.n_subchannels,
           T_t=m.params.t_trans, h=f"{m.meta['altitude']:g} m",
           method=m.meta["method"], grid=f"{len(ax_x)}x{len(ax_y)}"))
    return save_figure(fig, out_dir, name, cap, d)


def _others_text(m):
    n = m.params.n_uavs - 1
    if n == 0:
        return "no other UAVs (no competition). "
    return (f"{n} other UAVs compete, hovering over seeded random devices "
            f"(seed={m.meta['seed']}). ")


def _rect(x0, x1, y0, y1):
    from matplotlib.patches import Rectangle

    return Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ls=":", lw=1.2, ec="black")


# --------------------------------------------------------------------------- main
#: The two set-ups of :func:`main`: the paper's (the other UAVs compete, ``N = 10``) and
#: the mapped UAV alone (``N = 1``: no competition, the pure mode-selection structure).
SETUPS = (("", "with competition (N=10, K=2)", {}),
          ("_alone", "alone (N=1: no competition)", {"n_uavs": 1}))


def _label(verdicts, setup):
    for v in verdicts:
        v.claim = f"[{setup}] {v.claim}"
    return verdicts


def main(out_dir=None, quick=False, seed=0, show=True):
    """Fig. 9(a) and 9(b) maps, their CSVs and the verdicts of the paper's conclusions.

    Two set-ups each (:data:`SETUPS`): the paper's, where the other 9 UAVs hover over their
    own devices and compete for the subchannels, and the mapped UAV alone.  Hovering right
    above their devices the others have ``P_ts = 1`` to double precision, so with
    ``K T_t = 4 < 9`` they take every subchannel-frame: the mapped UAV is served only where
    its own ``P_ts`` is also 1 to rounding (a tie, which eq. (8) gives to the lower index, the
    mapped UAV) -- the numbers ``frac_pts_near_1`` report how much of each region that is.
    ``quick``: 61 x 61 grids instead of 201 x 201.
    """
    grid = 61 if quick else 201
    verdicts = []
    for suffix, setup, change in SETUPS:
        p = Params().replace(**change)
        a = plane_map(grid=grid, params=p, seed=seed, show=show)
        plot_plane_map(a, out_dir, "fig9a_map" + suffix)
        b = line_map(grid=grid, params=p, seed=seed, show=show)
        plot_line_map(b, out_dir, "fig9b_map" + suffix)
        vs = _fig9a_verdicts(a, f"fig9a_map{suffix}.png") + conclusion_verdicts(
            b, f"fig9b_map{suffix}.png")
        verdicts += _label(vs, setup)
        if not suffix:
            verdicts.append(Verdict(
                f"a {grid}x{grid} Fig. 9(a) map with the inner chain at every point takes "
                "< 10 s", "holds" if a.seconds < 10.0 else "fails",
                {"seconds": a.seconds, "points_in_cell": len(a.df),
                 "mean_p_ss": float(a.df.ssp.mean()), "max_p_ss": float(a.df.ssp.max()),
                 "fig9b_p_ss": float(b.df.ssp.iloc[0])},
                "fig9a_map.png", "issue 4, performance"))
    return verdicts
