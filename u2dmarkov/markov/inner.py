"""Inner Markov chain of the transmission part (paper Section IV-B, Table II, eqs. 8, 13-14).

The combinatorial core: given, per frame ``t`` of the transmission part and UAV ``i``,
the probabilities ``PU[t, i]`` / ``PC[t, i]`` that UAV ``i`` succeeds in U2D / cellular
mode *if* it is allocated a subchannel, compute each UAV's absorption probabilities
after the ``T_t`` frames.  Nothing here needs the channel model; ``PU`` and ``PC`` are
plain arrays of shape ``(T_t, N)``.

Model (docs/model.md, "Subchannel allocation", "Inner chain"; docs/errata.md, errata 4
and 6):

* State ``I in {0, 1, 2}^N``: 0 = pending (failed so far), 1 = U2D done, 2 = cellular
  done; 1 and 2 absorb.
* Allocation (eq. 8): each frame the BS gives the ``K`` subchannels to the ``K``
  *pending* UAVs with the highest score ``PU[t, i] + PC[t, i]`` (= ``P_ts``); ties go
  to the **lower index**, so exactly ``min(K, #pending)`` UAVs are served.
* A served pending UAV goes to 1 w.p. ``PU``, to 2 w.p. ``PC``, stays 0 otherwise,
  independently of the others; an unserved pending UAV stays 0 (Table II with the
  allocation made explicit).

Two exact algorithms, :func:`absorption` dispatches on ``algorithm=`` (the word
``method`` is kept for the form of Proposition 1 everywhere in the library):

* ``"recursion"`` (default) -- eqs. (13)-(14) as a forward pass over the reachable
  ``(frame, pending set)`` pairs, iterative (any ``T_t``), with a work budget
  (:data:`CHAIN_MAX_WORK`) that refuses in well under a second what would run away;
  cost independent of ``N`` beyond one sort per frame.
* ``"matrix"`` -- the explicit ``3^N x 3^N`` sparse matrices of
  :func:`u2dmarkov.markov.matrix.inner_transition_matrices`; the reference for small
  ``N``.

The same chain seen from one focal UAV is :mod:`u2dmarkov.markov.focal`; the whole cycle
(sensing, link state, this chain, the reward) is :mod:`u2dmarkov.markov.cycle`.
"""

from __future__ import annotations

import operator
from dataclasses import dataclass

import numpy as np

# CHAIN_MAX_WORK is defined beside the other inputs' checks (light to import: the
# command line counts a map's work against it before loading the chain)
from .inputs import (CHAIN_MAX_WORK, PROB_SUM_TOL, _SMALL, _check_inputs, _check_max_work,
                     _check_scores)
from .matrix import MATRIX_MAX_UAVS, ROW_SUM_TOL, _matrix_kernel
from ..util.checks import as_choice, as_int, as_real_array, frozen

__all__ = ["Absorption", "absorption", "allocate", "ALGORITHMS", "CHAIN_MAX_WORK",
           "clip_rounding"]

#: ... and with at most this many UAVs it skips the restriction to candidates.
_COMPACT_ABOVE = 16

#: Algorithms of :func:`absorption` (``algorithm=``).
ALGORITHMS = ("recursion", "matrix")



# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class Absorption:
    """Absorption probabilities of the inner chain after the ``T_t`` frames.

    Attributes
    ----------
    u2d : ndarray, shape (N,)
        ``p^u_ts,i``: probability that UAV ``i`` ends in state 1 (U2D succeeded).
    cellular : ndarray, shape (N,)
        ``p^c_ts,i``: probability that UAV ``i`` ends in state 2 (cellular succeeded).
    failed : ndarray, shape (N,)
        ``p_tf,i = 1 - p^u_ts,i - p^c_ts,i``: UAV ``i`` still pending after ``T_t`` frames.
    algorithm : str
        The algorithm that computed it (``"recursion"`` or ``"matrix"``; the field was
        ``method`` in v0.1.0).

    The arrays are read-only.
    """

    u2d: np.ndarray
    cellular: np.ndarray
    failed: np.ndarray
    algorithm: str

    def __post_init__(self):
        for name in ("u2d", "cellular", "failed"):
            object.__setattr__(self, name, frozen(getattr(self, name)))

    @property
    def success(self) -> np.ndarray:
        """``u2d + cellular``: probability that UAV ``i`` delivers in either mode."""
        return self.u2d + self.cellular


# --------------------------------------------------------------------------- allocation
def allocate(scores, pending, n_subchannels):
    """Subchannel allocation of eq. (8): serve the ``K`` best pending UAVs.

    Parameters
    ----------
    scores : array_like, shape (..., N)
        Ranking score of each UAV, ``P_ts = PU + PC``; finite reals.
    pending : array_like of bool, shape (..., N)
        ``True`` where the UAV has not yet succeeded.  Broadcasts against ``scores``
        (e.g. ``scores`` of shape ``(N,)`` with ``pending`` of shape ``(n_runs, N)``).
    n_subchannels : int
        ``K >= 1``; ``K >= N`` is allowed (every pending UAV is served).

    Returns
    -------
    served : ndarray of bool, shape of the broadcast
        ``True`` for the ``min(K, #pending)`` pending UAVs with the highest scores.
        **Ties go to the lower index** (docs/errata.md, erratum 4), so never more than
        ``K`` are served.

    Examples
    --------
    >>> allocate([0.5, 0.9, 0.5, 0.7], [True, True, True, True], 2)
    array([False,  True, False,  True])
    >>> allocate([0.5, 0.9, 0.5, 0.7], [True, False, True, False], 1)  # tie: lower index
    array([ True, False, False, False])
    """
    s = as_real_array(scores, "scores")
    p = np.asarray(pending)
    if s.ndim == 0:
        raise ValueError(f"scores must have shape (..., N), got a scalar {s!r}")
    if not np.isfinite(s).all():
        raise ValueError(f"scores must be finite, got {s[~np.isfinite(s)][0]!r}")
    if p.dtype != np.bool_:
        raise TypeError(f"pending must be an array of bool, got dtype {p.dtype}")
    try:
        shape = np.broadcast_shapes(s.shape, p.shape)
    except ValueError:
        raise ValueError(f"scores and pending must broadcast, got shapes {s.shape} and "
                         f"{p.shape}") from None
    if p.ndim == 0 or s.shape[-1] != p.shape[-1]:
        raise ValueError(f"scores and pending must have the same last axis (UAVs), got "
                         f"shapes {s.shape} and {p.shape}")
    k = as_int(n_subchannels, "n_subchannels", 1)
    return _allocate(s, np.broadcast_to(p, shape), k)


def _allocate(s, p, k):
    """Kernel of :func:`allocate`; ``p`` already has the broadcast shape."""
    if s.ndim == 1:  # one ranking for all rows: sort once
        order = np.argsort(-s, kind="stable")
        p_ord = p[..., order]
        served_ord = p_ord & (np.cumsum(p_ord, axis=-1) <= k)
        served = np.empty(p.shape, dtype=bool)
        served[..., order] = served_ord
        return served
    s = np.broadcast_to(s, p.shape)
    order = np.argsort(-s, axis=-1, kind="stable")
    p_ord = np.take_along_axis(p, order, axis=-1)
    served_ord = p_ord & (np.cumsum(p_ord, axis=-1) <= k)
    served = np.empty(p.shape, dtype=bool)
    np.put_along_axis(served, order, served_ord, axis=-1)
    return served


# --------------------------------------------------------------------------- recursion
def _candidates_small(pu, pc, k, rank_score):
    """Set-up of :func:`_recursion_kernel` on Python lists (small inputs)."""
    t_t, n = pu.shape
    pu_all, pc_all = pu.tolist(), pc.tolist()
    sc_all = [list(map(operator.add, x, y)) for x, y in zip(pu_all, pc_all)]
    rk_all = sc_all if rank_score is None else rank_score.tolist()
    # sorted() is stable, also with reverse=True: equal scores keep the lower index first
    tops = [sorted(range(n), key=row.__getitem__, reverse=True)[:k * (t + 1)]
            for t, row in enumerate(rk_all)]
    if n <= _COMPACT_ABOVE:  # compaction costs more than it saves
        return range(n), tops, pu_all, pc_all, sc_all
    cand = sorted(set().union(*tops))
    pos = {c: j for j, c in enumerate(cand)}
    ranks = [[pos[i] for i in top] for top in tops]
    pick = [[row[c] for c in cand] for row in pu_all], [[row[c] for c in cand] for row in pc_all]
    return cand, ranks, pick[0], pick[1], [[row[c] for c in cand] for row in sc_all]


def _candidates_numpy(pu, pc, k, rank_score):
    """Set-up of :func:`_recursion_kernel` with NumPy (large inputs)."""
    t_t, n = pu.shape
    score = pu + pc
    rk = score if rank_score is None else rank_score
    orders = np.argsort(-rk, axis=1, kind="stable")  # stable: ties -> lower index
    tops = [orders[t, :min(n, k * (t + 1))] for t in range(t_t)]
    cand = np.unique(np.concatenate(tops))
    pos = np.empty(n, dtype=np.intp)
    pos[cand] = np.arange(cand.size)
    ranks = [pos[top].tolist() for top in tops]
    return (cand, ranks, pu[:, cand].tolist(), pc[:, cand].tolist(),
            score[:, cand].tolist())


def _recursion_kernel(pu, pc, k, rank_score=None, max_work=CHAIN_MAX_WORK):
    """Eqs. (13)-(14) forward over the reachable ``(frame, pending set)`` pairs.

    Only UAVs that can ever be served matter: a UAV served in frame ``t`` has fewer than
    ``K`` pending UAVs ahead of it in that frame's ranking and at most ``K (t-1)`` have
    left, so its rank among all ``N`` is below ``K t``.  The set-up keeps those
    "candidates" (at most ``K T_t (T_t+1) / 2``, in index order so ties still go to the
    lower index) and each frame's ranking truncated to its top ``K t``; the pass encodes
    pending sets as bitmasks over the candidates and works on Python floats.
    """
    t_t, n = pu.shape
    small = pu.size <= _SMALL
    cand, ranks, pu_l, pc_l, sc_l = (_candidates_small if small else _candidates_numpy)(
        pu, pc, k, rank_score)
    m = len(cand)
    u2d_c, cell_c = _forward(ranks, pu_l, pc_l, sc_l, k, m, max_work, n)
    if isinstance(cand, range):
        u2d, cellular = np.array(u2d_c), np.array(cell_c)
    else:
        u2d, cellular = np.zeros(n), np.zeros(n)
        u2d[np.asarray(cand)] = u2d_c
        cellular[np.asarray(cand)] = cell_c
    return u2d, cellular, 1.0 - u2d - cellular


def _alone_tails(pu_l, pc_l, sc_l, m):
    """``A[t][a]``: U2D / cellular success of candidate ``a`` in frames ``t..`` when it is
    served in every one of them (at most ``K`` pending: pending sets only shrink)."""
    t_t = len(pu_l)
    au = [[0.0] * m for _ in range(t_t + 1)]
    ac = [[0.0] * m for _ in range(t_t + 1)]
    for t in range(t_t - 1, -1, -1):
        pu_t, pc_t, sc_t, nu, nc = pu_l[t], pc_l[t], sc_l[t], au[t + 1], ac[t + 1]
        au[t] = [pu_t[a] + (1.0 - sc_t[a]) * nu[a] for a in range(m)]
        ac[t] = [pc_t[a] + (1.0 - sc_t[a]) * nc[a] for a in range(m)]
    return au, ac


def _refuse_work(max_work, what, n, k, t_t):
    raise ValueError(
        f"the inner chain ({what}) would visit more than max_work = {max_work:,} (frame, "
        f"pending set, outcome) branches for N = {n}, K = {k}, T_t = {t_t} (the reachable "
        f"pending sets grow like 2^(K t)); use algorithm=\"matrix\" for N <= "
        f"{MATRIX_MAX_UAVS} within MATRIX_MAX_BYTES, estimate it with "
        f"u2dmarkov.markov.simulate.simulate_chain (Monte Carlo), or pass a larger max_work "
        f"(CHAIN_MAX_WORK = {CHAIN_MAX_WORK:,} by default)")


def _forward(ranks, pu_l, pc_l, sc_l, k, m, max_work, n):
    """``(u2d, cellular)`` over the ``m`` candidates by the forward pass.

    ``ranks[t]``: candidate indices best first (frame ``t``'s truncated ranking);
    ``pu_l[t][a]``, ``pc_l[t][a]``, ``sc_l[t][a] = pu + pc``.  The distribution over pending
    sets (bitmasks) is pushed frame by frame; a served UAV adds its first-passage terms
    ``q PU``, ``q PC`` (eqs. 13-14), and the served UAVs' outcomes branch the mass (the
    mode of a success does not change the future).  A set with at most ``K`` pending is
    served in full every remaining frame, so it is closed at once by :func:`_alone_tails`.
    Iterative: no recursion depth, any ``T_t``.
    """
    t_t = len(ranks)
    last = t_t - 1
    u2d = [0.0] * m
    cell = [0.0] * m
    au = ac = None                              # the closed forms, built when first needed
    dist = {(1 << m) - 1: 1.0}
    work = 0
    for t in range(t_t):
        rank_t, pu_t, pc_t, sc_t = ranks[t], pu_l[t], pc_l[t], sc_l[t]
        new = {}
        for mask, q in dist.items():
            if mask.bit_count() <= k:
                if au is None:
                    au, ac = _alone_tails(pu_l, pc_l, sc_l, m)
                au_t, ac_t = au[t], ac[t]
                a = 0
                rest = mask
                while rest:
                    if rest & 1:
                        u2d[a] += q * au_t[a]
                        cell[a] += q * ac_t[a]
                    rest >>= 1
                    a += 1
                continue
            served = []
            for a in rank_t:
                if mask >> a & 1:
                    served.append(a)
                    if len(served) == k:
                        break
            for a in served:
                u2d[a] += q * pu_t[a]
                cell[a] += q * pc_t[a]
            if t == last:
                continue
            work += 1 << len(served)             # counted before the 2^|served| branches
            if work > max_work:                  # are built: a runaway costs no memory
                _refuse_work(max_work, "recursion", n, k, t_t)
            probs, gone = [q], [0]
            for a in served:
                s = sc_t[a]
                f = 1.0 - s
                bit = 1 << a
                probs = [x * f for x in probs] + [x * s for x in probs]
                gone = gone + [g | bit for g in gone]
            for x, g in zip(probs, gone):
                if x != 0.0:
                    child = mask & ~g
                    new[child] = new.get(child, 0.0) + x
        dist = new
    return u2d, cell


# --------------------------------------------------------------------------- public
def _absorb(pu, pc, k, algorithm, rank_score, max_work=CHAIN_MAX_WORK):
    """``(u2d, cellular, failed)`` of validated inputs with the chosen algorithm, each in
    [0, 1] (:func:`clip_rounding`)."""
    if algorithm == "matrix":
        out = _matrix_kernel(pu, pc, k, rank_score)
    else:
        out = _recursion_kernel(pu, pc, k, rank_score, max_work)
    clip_rounding(pu.shape[0], *out)
    return out


def clip_rounding(t_trans, *arrays, names=("u2d", "cellular", "failed")):
    """Clip rounding-level excursions out of [0, 1] in place; anything larger is a bug.

    Validated inputs, no checks: ``t_trans`` the frames of the transmission part,
    ``arrays`` the chain's results (named by ``names`` in the error message).

    The chain accepts ``PU + PC`` up to ``1 + PROB_SUM_TOL`` (``P_ts`` saturates at 1 by
    rounding upstream), so ``failed = 1 - u2d - cellular`` may come out a few ulps below
    0 (``PROB_SUM_TOL``'s note).  Clipped are only such excursions, bounded by the
    accepted per-frame excess over ``T_t`` frames plus the chain's own rounding
    (``ROW_SUM_TOL``); anything larger raises (an internal error, never for valid input).
    """
    slack = ROW_SUM_TOL + t_trans * PROB_SUM_TOL
    for name, arr in zip(names, arrays):
        if arr.size == 0:
            continue
        lo, hi = arr.min(), arr.max()
        if not (lo >= -slack and hi <= 1.0 + slack):
            raise FloatingPointError(f"internal error: the inner chain's {name} left [0, 1] "
                                     f"beyond rounding (min {lo!r}, max {hi!r})")
        if lo < 0.0 or hi > 1.0:
            np.clip(arr, 0.0, 1.0, out=arr)



def absorption(PU, PC, n_subchannels, algorithm="recursion", scores=None, *,
               max_work=CHAIN_MAX_WORK):
    r"""Absorption probabilities of the inner chain after ``T_t`` frames.

    Parameters
    ----------
    PU, PC : array_like, shape (T_t, N)
        ``PU[t, i]`` / ``PC[t, i]``: probability that UAV ``i``, if allocated a subchannel
        in frame ``t``, succeeds in U2D / cellular mode (Proposition 1);
        ``PU + PC <= 1`` (up to ``PROB_SUM_TOL``).  The ranking score is ``PU + PC``.
    n_subchannels : int
        ``K >= 1``; ``K >= N`` allowed.
    algorithm : {"recursion", "matrix"}
        ``"recursion"``: eqs. (13)-(14), exact for any ``N`` within the work budget.
        ``"matrix"``: pushes ``(0,...,0)`` through
        :func:`~u2dmarkov.markov.matrix.inner_transition_matrices`; small ``N`` only.
        (Named ``method`` in v0.1.0; ``method`` now always means the form of
        Proposition 1.)
    scores : array_like, shape (T_t, N), optional
        The BS's ranking score (higher is served first, ties to the lower index); only the
        order matters.  Default ``PU + PC`` (= ``P_ts``).
        :func:`~u2dmarkov.markov.cycle.cycle` passes
        ``-(1 - P_ts)`` computed from the outage directly, because near a device
        ``P_ts`` rounds to 1 in double precision and would leave the ranking to rounding.
    max_work : int, keyword-only
        Work budget of the recursion (default :data:`CHAIN_MAX_WORK`).

    Returns
    -------
    Absorption
        ``.u2d``, ``.cellular``, ``.failed`` of shape ``(N,)``, summing to 1 per UAV.

    Raises
    ------
    ValueError
        For invalid inputs; for the recursion when it would exceed ``max_work`` branches
        (the message names the limit and the alternatives), for the matrix algorithm above
        ``MATRIX_MAX_UAVS`` or ``MATRIX_MAX_BYTES``.

    Notes
    -----
    Let ``S`` be the pending set at frame ``t``, ``A = A_t(S)`` the served set of eq. (8),
    ``P_i = PU_i(t) + PC_i(t)``.  The probability ``q_t(S)`` that the pending set at frame
    ``t`` is ``S`` obeys

    .. math::

        q_{t+1}(S') = \sum_{S,\ W \subseteq A_t(S):\ S \setminus W = S'} q_t(S)
            \prod_{j \in W} P_j \prod_{j \in A_t(S) \setminus W} (1 - P_j),
        \qquad q_1(\{1..N\}) = 1,

    and ``u2d_i = \sum_t \sum_{S \ni i,\ i \in A_t(S)} q_t(S)\, PU_i(t)`` (the same with
    ``PC`` for the cellular side): the paper's eqs. (13)-(14) summed over the served
    UAVs' outcomes, pushed forward instead of recursed backward.  At most
    ``sum_t (2^K)^(t-1)`` sets are reachable from "all pending", and only the at most
    ``K T_t (T_t+1)/2`` UAVs that can ever be served enter the pass, so the cost is one
    sort per frame plus a term independent of ``N``.

    References
    ----------
    Wu, Zhang, Wu, Song, Section III-B eq. (8) (allocation), Section IV-B eqs. (13)-(14)
    and Table II (transitions); docs/model.md, "Inner chain"; docs/errata.md, errata 4, 6.

    Examples
    --------
    Two UAVs, one subchannel, one frame: only the better UAV (index 1) is served.

    >>> r = absorption([[0.3, 0.6]], [[0.1, 0.2]], 1)
    >>> r.u2d, r.cellular, r.failed
    (array([0. , 0.6]), array([0. , 0.2]), array([1. , 0.2]))
    >>> absorption([[0.3, 0.6]], [[0.1, 0.2]], 1, algorithm="matrix").u2d
    array([0. , 0.6])
    """
    algorithm = as_choice(algorithm, "algorithm", ALGORITHMS)
    pu, pc, k = _check_inputs(PU, PC, n_subchannels)
    max_work = _check_max_work(max_work)
    rank_score = None if scores is None else _check_scores(scores, pu.shape)
    u2d, cellular, failed = _absorb(pu, pc, k, algorithm, rank_score, max_work)
    return Absorption(u2d, cellular, failed, algorithm)
