r"""The inner chain seen from one *focal* UAV, vectorised over a batch of its alternatives
while the others' per-frame probabilities are fixed (paper eqs. 8, 13-14, Table II).

:func:`focal_absorption` is the same chain as :func:`u2dmarkov.markov.inner.absorption`
pushed forward over the others' pending sets; it gives the exact optimum's reward tables,
and the Fig. 9 maps are its hovering special case (it replaces v0.1.0's
``baselines.focal_absorption`` and ``maps.hover_states``).  :func:`focal_success` also
gives the others' weighted success, by interpolation over rank classes:

**How focal_success works.**  The focal UAV changes the others' outcomes only through the
slot it takes: in frame ``t`` it is served iff fewer than ``K`` pending others rank above
it, and then the others served are the best ``K - 1`` pending ones instead of the best
``K``.  So the whole chain depends on the focal UAV only through (a) its rank ``r_t`` among
the others in each frame, and (b) its success probability ``P_t = PU_t + PC_t`` if served;
and ``r_t`` only through its class ``clip(r_t, lo_t, hi_t)``, ``lo_t = min(K - 1, N - 1)``
(always served) and ``hi_t = min(K (t + 1), N - 1)`` (never served: at most ``K t``
others have left before frame ``t``).  For a fixed class vector every path of the chain
carries at most one factor ``P_t`` or ``1 - P_t`` per frame, so both outputs are
multilinear in ``(P_0, ..., P_{T_t - 1})`` and equal their interpolation at the vertices
of the unit cube,

.. math::
    f(P) = \sum_{v \in \{0, 1\}^{T_t}} f(v) \prod_t P_t^{v_t} (1 - P_t)^{1 - v_t},

where ``f(v)`` comes from an exact :func:`~u2dmarkov.markov.inner.absorption` run with the
focal UAV's ``P = v`` at its class's rank (one run gives the two vertices that differ in
the last frame).  The cost is ``2^(T_t - 1)`` runs per class vector present plus a
compiled pass over the batch (docs/references.md, "The focal UAV's reward tables").

The kernel-level pieces the exact optimum (:mod:`u2dmarkov.game.optimum`) builds its
tables from are public, for validated inputs: :func:`focal_absorption_kernel`,
:func:`focal_classes`, :func:`focal_interp_one` and :class:`FocalBudgetError`.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .inner import CHAIN_MAX_WORK, _absorb, _refuse_work
from .inputs import PROB_SUM_TOL, _check_inputs, _check_max_work, _check_scores
from ..util.checks import as_int, as_probability, as_real_array
from ..util.jit import JIT_OPTIONS

__all__ = ["focal_absorption", "focal_success", "FOCAL_MAX_EVALS", "FOCAL_MAX_CODES",
           "focal_absorption_kernel", "focal_classes", "focal_interp_one", "FocalBudgetError"]


# --------------------------------------------------------------------------- focal UAV
def focal_absorption(pu_focal, pc_focal, pu_team, pc_team, n_subchannels, focal,
                     score_focal=None, score_team=None, *, max_work=CHAIN_MAX_WORK):
    """Inner-chain absorption of one *focal* UAV, vectorised over a batch of its own
    per-frame mode probabilities while the others' are fixed.

    The same chain as :func:`~u2dmarkov.markov.inner.absorption` (allocation of eq. 8 with
    ties to the lower index, Table II), pushed forward over the others' pending sets while
    the focal UAV is pending: in a frame where the focal UAV is pending and ``c`` pending
    others rank above it, it is served iff ``c < K``, and then the others served are the
    best ``K - 1`` pending ones, else the best ``K``.  The pending set of the others is the only state
    needed; the others' chain never sees the focal UAV below them.  Hovering (the Fig. 9
    maps) is the special case of frames that repeat.

    Parameters
    ----------
    pu_focal, pc_focal : array_like, shape (B, T_t)
        The focal UAV's ``PU``/``PC`` per frame, for ``B`` alternatives (``B = 0``
        allowed).
    pu_team, pc_team : array_like, shape (T_t, N)
        Everyone's ``PU``/``PC``; column ``focal`` is ignored.
    n_subchannels : int
        ``K``.
    focal : int
        Index of the focal UAV in ``[0, N)`` (for the tie rule).
    score_focal, score_team : array_like, optional
        Ranking scores of the same shapes as ``pu_focal`` / ``pu_team`` (higher is served
        first), as :func:`~u2dmarkov.markov.inner.absorption`'s ``scores``; default
        ``PU + PC``.
    max_work : int, keyword-only
        Work budget, as in :func:`~u2dmarkov.markov.inner.absorption`.

    Returns
    -------
    u2d, cellular : ndarray, shape (B,)
        The focal UAV's ``p^u_ts`` and ``p^c_ts`` (equal to ``absorption(...).u2d[focal]``
        with the focal column replaced by each row).

    References
    ----------
    Paper eqs. (8), (13)-(14), Table II; docs/model.md, "Inner chain".

    Examples
    --------
    >>> from u2dmarkov import absorption
    >>> team_u, team_c = np.array([[0.3, 0.6]]), np.array([[0.1, 0.2]])
    >>> u, c = focal_absorption([[0.3], [0.7]], [[0.1], [0.2]], team_u, team_c, 1, 0)
    >>> u.tolist(), float(absorption([[0.7, 0.6]], [[0.2, 0.2]], 1).u2d[0])
    ([0.0, 0.7], 0.7)
    """
    fu, fc, tu, tc, rf, rt, k, focal = _check_focal(pu_focal, pc_focal, pu_team, pc_team,
                                                    n_subchannels, focal, score_focal,
                                                    score_team)
    return focal_absorption_kernel(fu, fc, tu, tc, rf, rt, k, focal,
                                   _check_max_work(max_work))


def _check_focal(pu_focal, pc_focal, pu_team, pc_team, n_subchannels, focal, score_focal,
                 score_team):
    """Validated inputs of :func:`focal_absorption` and :func:`focal_success`:
    ``(fu, fc, tu, tc, rf, rt, k, focal)`` with the ranking scores defaulted to
    ``PU + PC``."""
    fu = as_probability(pu_focal, "pu_focal")
    fc = as_probability(pc_focal, "pc_focal")
    if fu.ndim != 2 or fu.shape != fc.shape:
        raise ValueError(f"pu_focal and pc_focal must have the same shape (B, T_t), got "
                         f"{fu.shape} and {fc.shape}")
    tu, tc, k = _check_inputs(pu_team, pc_team, n_subchannels)
    if tu.shape[0] != fu.shape[1]:
        raise ValueError(f"pu_team and pc_team must have shape (T_t, N) with T_t = "
                         f"{fu.shape[1]} (the frames of pu_focal), got {tu.shape}")
    n = tu.shape[1]
    focal = as_int(focal, "focal", 0, n - 1)
    pf = fu + fc
    if np.any(pf > 1.0 + PROB_SUM_TOL):
        raise ValueError("pu_focal + pc_focal must be <= 1 (+ PROB_SUM_TOL)")
    rf = pf if score_focal is None else _check_scores(score_focal, pf.shape, "score_focal")
    rt = (tu + tc) if score_team is None else _check_scores(score_team, tu.shape,
                                                            "score_team")
    return fu, fc, tu, tc, rf, rt, k, focal


def focal_absorption_kernel(fu, fc, tu, tc, rf, rt, k, focal, max_work=CHAIN_MAX_WORK):
    """:func:`focal_absorption` for validated inputs, no checks: ``(u2d, cellular)``.

    ``fu``, ``fc`` ``(B, T_t)`` and ``tu``, ``tc`` ``(T_t, N)`` probabilities, ``rf``,
    ``rt`` their ranking scores (as :func:`_check_focal` returns them), ``k`` and ``focal``
    Python ints.
    """
    b, n_frames = fu.shape
    n = tu.shape[1]
    others = [j for j in range(n) if j != focal]
    bit = {j: 1 << i for i, j in enumerate(others)}
    pf = fu + fc
    pt = tu + tc
    u2d = np.zeros(b)
    cell = np.zeros(b)
    dist = {(1 << len(others)) - 1: np.ones(b)}      # others' pending set -> P(focal pending)
    work = 0
    for t in range(n_frames):
        order = sorted(others, key=lambda j: (-rt[t, j], j))
        above = {j: (rt[t, j] > rf[:, t]) | ((rt[t, j] == rf[:, t]) & (j < focal))
                 for j in others}
        new = {}
        for mask, mass in dist.items():
            pend = [j for j in order if mask & bit[j]]
            count = np.zeros(b, dtype=np.int64)
            for j in pend[:k]:                       # only the first K can push it out
                count += above[j]
            served = count < k
            m_served = np.where(served, mass, 0.0)
            u2d += m_served * fu[:, t]
            cell += m_served * fc[:, t]
            if t == n_frames - 1:
                continue
            for alloc, m in ((pend[:k - 1], m_served * (1.0 - pf[:, t])),
                             (pend[:k], np.where(served, 0.0, mass))):
                work += 1 << len(alloc)
                if work > max_work:
                    _refuse_work(max_work, "focal UAV", n, k, n_frames)
                for bits in range(1 << len(alloc)):
                    prob = 1.0
                    gone = 0
                    for pos, j in enumerate(alloc):
                        if bits >> pos & 1:
                            prob *= pt[t, j]
                            gone |= bit[j]
                        else:
                            prob *= 1.0 - pt[t, j]
                    if prob == 0.0:
                        continue
                    child = mask & ~gone
                    if child in new:
                        new[child] = new[child] + prob * m
                    else:
                        new[child] = prob * m
        dist = new
    return u2d, cell


# --------------------------------------------------------------------------- focal success
#: Budget of :func:`focal_success`: the inner-chain evaluations it may run (rank classes
#: present times ``2^(T_t - 1)``, below).  At the paper's sizes (``T_t = 2``) a call needs
#: at most ``4 (K + 2)`` of them (2 classes in the first frame, ``K + 2`` in the second);
#: the budget (~1 s of evaluations) refuses long transmission parts, whose rank classes
#: grow like ``(K T_t)^T_t``.
FOCAL_MAX_EVALS = 1 << 15
#: Largest number of rank-class codes ``prod_t (hi_t - lo_t + 1)`` (a dense index array of
#: that many entries is built).
FOCAL_MAX_CODES = 1 << 22


class FocalBudgetError(ValueError):
    """:func:`focal_success` (or :func:`focal_classes`) refused: over ``FOCAL_MAX_EVALS``
    or ``FOCAL_MAX_CODES`` (callers with another way to the focal UAV's own success catch
    it)."""


def focal_success(pu_focal, pc_focal, pu_team, pc_team, n_subchannels, focal,
                  score_focal=None, score_team=None, weights=None):
    """Success of one *focal* UAV and the weighted success of the others, vectorised over a
    batch of the focal UAV's alternatives while the others' are fixed.

    The same chain as :func:`~u2dmarkov.markov.inner.absorption` (eq. 8 with ties to the
    lower index, Table II), computed by multilinear interpolation over the focal UAV's rank
    classes (the module docstring says how): ``2^(T_t - 1)`` exact chain runs per class
    vector present, then a compiled pass over the batch.

    Parameters
    ----------
    pu_focal, pc_focal : array_like, shape (B, T_t)
        The focal UAV's ``PU``/``PC`` per frame, for ``B`` alternatives (``B = 0`` allowed).
    pu_team, pc_team : array_like, shape (T_t, N)
        Everyone's ``PU``/``PC``; column ``focal`` is ignored.
    n_subchannels : int
        ``K``.
    focal : int
        Index of the focal UAV in ``[0, N)`` (for the tie rule).
    score_focal, score_team : array_like, optional
        Ranking scores of the shapes of ``pu_focal`` / ``pu_team`` (higher is served
        first), as :func:`~u2dmarkov.markov.inner.absorption`'s ``scores``; default
        ``PU + PC``.
    weights : array_like, shape (N,), optional
        Non-negative finite weight of each UAV in ``others`` (entry ``focal`` ignored),
        e.g. the others' sensing probabilities ``p_ss``; default 1.

    Returns
    -------
    success : ndarray, shape (B,)
        The focal UAV's ``p^u_ts + p^c_ts``, in [0, 1].
    others : ndarray, shape (B,)
        ``sum_{j != focal} weights[j] (p^u_ts,j + p^c_ts,j)``, each term as
        ``absorption(...)`` with the focal column replaced by that alternative.

    Raises
    ------
    ValueError
        For invalid inputs; when more than :data:`FOCAL_MAX_EVALS` chain evaluations or
        :data:`FOCAL_MAX_CODES` class codes would be needed (long transmission parts:
        :func:`focal_absorption` gives ``success`` within its own work budget).

    References
    ----------
    Paper eqs. (8), (13)-(14), Table II; docs/model.md, "Inner chain"; docs/references.md.

    Examples
    --------
    Two UAVs, one subchannel, one frame: the focal UAV 0 is served only if it ranks first,
    and then the other is not.

    >>> from u2dmarkov import absorption
    >>> s, o = focal_success([[0.3], [0.7]], [[0.1], [0.2]], [[0.3, 0.6]], [[0.1, 0.2]], 1, 0)
    >>> s.round(12).tolist(), o.round(12).tolist()
    ([0.0, 0.9], [0.8, 0.0])
    >>> absorption([[0.7, 0.6]], [[0.2, 0.2]], 1).success.round(12).tolist()
    [0.9, 0.0]
    """
    fu, fc, tu, tc, rf, rt, k, focal = _check_focal(pu_focal, pc_focal, pu_team, pc_team,
                                                    n_subchannels, focal, score_focal,
                                                    score_team)
    w = _check_weights(weights, tu.shape[1])
    fu, fc = np.ascontiguousarray(fu), np.ascontiguousarray(fc)
    rows = np.arange(fu.shape[0], dtype=np.int64)
    classes = focal_classes(np.ascontiguousarray(rf, dtype=float), rows, 1, None, tu, tc,
                            rt, k, focal, w)
    return _focal_interp(fu, fc, rows, 1, *classes)


def _check_weights(weights, n):
    """The others' weights of :func:`focal_success`: ``(n,)`` finite and ``>= 0``, or ones."""
    if weights is None:
        return np.ones(n)
    w = as_real_array(weights, "weights")
    if w.shape != (n,):
        raise ValueError(f"weights must have shape ({n},) (one per UAV), got {w.shape}")
    bad = ~np.isfinite(w) | (w < 0)
    if bad.any():
        raise ValueError(f"weights must be finite and >= 0, got {w[bad][0]!r}")
    return w


def focal_classes(rf, rows, width, valid, tu, tc, rt, k, focal, weights):
    """Rank classes of the alternatives ``q = rows[r] * width + a`` (``a < width``) of
    :func:`focal_success` and the vertex values of those present: ``(codes (rows.size *
    width,), slot, val_f, val_g)``.  For validated inputs, no checks (``tu``, ``tc``,
    ``rt`` as :func:`focal_absorption_kernel` takes them, ``weights`` ``(N,)``); raises
    :class:`FocalBudgetError` over the budgets.

    ``rf`` C-contiguous float64 ``(B, T_t)`` (a view of the env's move table, ``width =
    27``, is fine: nothing is copied); ``valid`` ``(B,)`` integers, alternatives with
    ``valid < 0`` are skipped (code ``-1``), or ``None`` (all valid).  ``slot[code]`` is
    the row of a class in ``val_f``/``val_g`` (``(present, 2^T_t)``, see
    :func:`_class_values`).
    """
    t_t, n = tu.shape
    lo, radix, stride, n_codes = _class_layout(k, n, t_t)
    others = np.array([j for j in range(n) if j != focal], dtype=np.int64)
    # the others in each frame's order of eq. (8): score descending, ties to the lower index
    order = others[np.argsort(-rt[:, others], axis=1, kind="stable")]       # (T_t, N - 1)
    codes = _focal_codes(rf, rows, width,
                         np.ones(0, dtype=np.int64) if valid is None else valid,
                         np.take_along_axis(rt, order, axis=1), order < focal, lo,
                         radix - 1 + lo, stride)
    seen = np.zeros(n_codes + 1, dtype=bool)
    seen[codes] = True                      # code -1 (skipped) lands in the spare last slot
    present = np.flatnonzero(seen[:-1])
    n_evals = present.size << (t_t - 1)
    if n_evals > FOCAL_MAX_EVALS:
        raise FocalBudgetError(
            f"the focal UAV's chain would need {n_evals:,} inner-chain evaluations (rank "
            f"classes x 2^(T_t - 1) vertex pairs) for N = {n}, K = {k}, T_t = {t_t}, over "
            f"FOCAL_MAX_EVALS = {FOCAL_MAX_EVALS:,}; use focal_absorption for the focal "
            f"UAV's own success")
    slot = np.full(n_codes, -1, dtype=np.int64)
    slot[present] = np.arange(present.size)
    val_f, val_g = _class_values(present, lo, radix, stride, tu, tc, rt, k, focal, weights)
    return codes, slot, val_f, val_g


def _class_layout(k, n, t_t):
    """Rank classes per frame: ``(lo, radix, stride, n_codes)``; a class vector ``c`` has
    the code ``sum_t (c_t - lo_t) stride_t``."""
    lo = [min(k - 1, n - 1)] * t_t
    hi = [min(k * (t + 1), n - 1) for t in range(t_t)]
    radix = [h - l + 1 for l, h in zip(lo, hi)]
    n_codes = math.prod(radix)
    if n_codes > FOCAL_MAX_CODES:
        raise FocalBudgetError(
            f"the focal UAV's chain has {n_codes:,} rank-class codes for N = {n}, K = {k}, "
            f"T_t = {t_t}, over FOCAL_MAX_CODES = {FOCAL_MAX_CODES:,}; use "
            f"focal_absorption for the focal UAV's own success")
    stride = [math.prod(radix[:t]) for t in range(t_t)]
    return (np.array(lo, dtype=np.int64), np.array(radix, dtype=np.int64),
            np.array(stride, dtype=np.int64), n_codes)


def _class_values(codes, lo, radix, stride, tu, tc, rt, k, focal, weights):
    """Vertex values ``f(v)`` (focal success) and ``g(v)`` (others' weighted success) of
    each class vector in ``codes``: arrays ``(len(codes), 2^T_t)``; vertex ``v`` has
    ``P_t = (v >> t) & 1``.

    One chain run gives two vertices: the focal UAV succeeds by ``PU = v_t`` before the
    last frame and by ``PC = 1`` in it, so its U2D absorption is ``f`` at ``P_last = 0``
    and the sum of both ``f`` at ``P_last = 1``; its outcome in the last frame changes no
    other UAV's, so ``g`` is the same at both."""
    t_t, n = tu.shape
    others = [j for j in range(n) if j != focal]
    # the others' order in each frame: by score, ties to the lower index (as eq. 8)
    orders = [sorted(others, key=lambda j, t=t: (-rt[t, j], j)) for t in range(t_t)]
    pu, pc = np.array(tu, dtype=float), np.array(tc, dtype=float)
    pc[:, focal] = 0.0
    pc[-1, focal] = 1.0
    pu[-1, focal] = 0.0
    w = np.array(weights, dtype=float)
    w[focal] = 0.0
    half = 1 << (t_t - 1)
    val_f = np.empty((len(codes), 2 * half))
    val_g = np.empty((len(codes), 2 * half))
    score = np.empty((t_t, n))
    for row, code in enumerate(codes.tolist()):
        for t in range(t_t):
            c = (code // int(stride[t])) % int(radix[t]) + int(lo[t])
            ranked = orders[t][:c] + [focal] + orders[t][c:]   # distinct scores: no ties
            score[t, ranked] = -np.arange(n, dtype=float)
        for v in range(half):
            pu[:-1, focal] = [(v >> t) & 1 for t in range(t_t - 1)]
            u2d, cell, _ = _absorb(pu, pc, k, "recursion", score)
            s = u2d + cell
            val_f[row, v] = u2d[focal]
            val_f[row, v + half] = s[focal]
            val_g[row, v] = val_g[row, v + half] = float((w * s).sum())   # no BLAS
    return val_f, val_g


@njit(**JIT_OPTIONS)
def _focal_codes(rf, rows, width, valid, rt_sorted, tie_above, lo, hi, stride):
    """Class code of each alternative ``q = rows[r] * width + a`` (at ``r * width + a``):
    per frame the number of others ranked above the focal UAV (score higher, or equal and a
    lower index), clipped to ``[lo_t, hi_t]``; ``-1`` where ``valid[q] < 0`` (``valid``
    empty: all valid).

    ``rt_sorted[t]`` are the others' scores of frame ``t`` in the order of eq. (8) (score
    descending, ties by index) and ``tie_above[t, m]`` whether the ``m``-th of them has a
    lower index than the focal UAV: the others above it are a prefix of that order, so the
    count stops at the first one below or at ``hi_t``."""
    t_t = rf.shape[1]
    m = rt_sorted.shape[1]
    out = np.empty(rows.size * width, dtype=np.int64)
    for r in range(rows.size):
        for a in range(width):
            q = rows[r] * width + a
            if valid.size and valid[q] < 0:
                out[r * width + a] = -1
                continue
            code = 0
            for t in range(t_t):
                s = rf[q, t]
                c = 0
                while c < hi[t] and c < m:
                    x = rt_sorted[t, c]
                    if x > s or (x == s and tie_above[t, c]):
                        c += 1
                    else:
                        break
                if c < lo[t]:
                    c = lo[t]
                code += (c - lo[t]) * stride[t]
            out[r * width + a] = code
    return out


@njit(inline="always", **JIT_OPTIONS)
def focal_interp_one(fu, fc, q, row, val_f, val_g, w):
    """Multilinear interpolation of one class's vertex values at alternative ``q``'s
    ``P_t = fu + fc``: ``(success clipped to [0, 1], others clipped to >= 0)`` (the clips
    remove rounding only); ``w`` is scratch of length ``2^T_t``.  Compiled, inlined into
    its callers; validated inputs, no checks (``row`` a class's row of ``val_f``/``val_g``
    from :func:`focal_classes`)."""
    w[0] = 1.0                          # w[v] = prod_t P_t^v_t (1 - P_t)^(1 - v_t)
    size = 1
    for t in range(fu.shape[1]):
        p = fu[q, t] + fc[q, t]
        for v in range(size):
            w[v + size] = w[v] * p
            w[v] *= 1.0 - p
        size *= 2
    f = 0.0
    g = 0.0
    for v in range(size):
        f += w[v] * val_f[row, v]
        g += w[v] * val_g[row, v]
    return min(max(f, 0.0), 1.0), max(g, 0.0)


@njit(**JIT_OPTIONS)
def _focal_interp(fu, fc, rows, width, codes, slot, val_f, val_g):
    """``(success, others)`` of the alternatives of :func:`_focal_codes`."""
    f_out = np.empty(codes.size)
    g_out = np.empty(codes.size)
    w = np.empty(val_f.shape[1])
    for r in range(rows.size):
        for a in range(width):
            o = r * width + a
            f_out[o], g_out[o] = focal_interp_one(fu, fc, rows[r] * width + a, slot[codes[o]],
                                             val_f, val_g, w)
    return f_out, g_out
