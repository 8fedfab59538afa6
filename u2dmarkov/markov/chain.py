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
  :func:`inner_transition_matrices`; the reference for small ``N``.

:func:`focal_absorption` is the same chain seen from one *focal* UAV, vectorised over a
batch of its alternatives with the others fixed (the exact optimum's reward tables; the
Fig. 9 maps are its hovering special case; it replaces v0.1.0's
``baselines.focal_absorption`` and ``maps.hover_states``).  :func:`cycle` composes the
per-cycle link
state (:func:`u2dmarkov.model.link.cycle_state`) with the inner chain and the reward.

To print the paper's example (N = 3, K = 1, T_t = 2) with readable state labels::

    from u2dmarkov.markov.chain import inner_transition_matrices, state_labels, format_matrix
    mats = inner_transition_matrices(PU, PC, 1)      # PU, PC of shape (2, 3)
    print(format_matrix(mats[0], state_labels(3)))   # or matrix_dataframe(mats[0], ...)
"""
from __future__ import annotations

import math
import operator
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numba import njit

from ..model.link import MODE_METHODS, _cycle_state
from ..model.marcum import JIT_OPTIONS
from ..util.checks import (as_choice, as_cycle_geometry, as_int, as_params, as_probability,
                         as_real, as_real_array, frozen)
from ..util.portable import int_power

__all__ = [
    "Absorption", "absorption", "allocate", "inner_transition_matrices", "state_labels",
    "format_matrix", "matrix_dataframe", "matrix_nbytes", "focal_absorption", "focal_success",
    "FOCAL_MAX_EVALS", "FOCAL_MAX_CODES",
    "PROB_SUM_TOL", "ROW_SUM_TOL", "MATRIX_MAX_UAVS", "MATRIX_MAX_BYTES", "ALGORITHMS",
    "CHAIN_MAX_WORK", "CycleResult", "cycle", "utility",
]

#: Slack allowed on ``PU + PC <= 1``.  Upstream, ``PU + PC = P_ts`` holds to rounding
#: and ``P_ts = 1 - (1 - P^u)(1 - P^c) <= 1``, so ``PU + PC`` can exceed 1 by a couple
#: of ulps of 1 through rounding alone.  Four machine epsilons (~8.9e-16) admit that
#: and nothing a real modelling error would produce.  Accepted values are used as
#: given (nothing is clipped), so a "stay" probability ``1 - PU - PC`` may be as low
#: as ``-PROB_SUM_TOL`` and ``failed`` as low as ``-T_t * PROB_SUM_TOL``.
PROB_SUM_TOL = 4.0 * np.finfo(float).eps

#: Internal consistency check of :func:`inner_transition_matrices`: every row must sum
#: to 1 within this tolerance (a row is a product of ``<= K`` factors each within
#: ``PROB_SUM_TOL`` plus rounding of 1).
ROW_SUM_TOL = 1e-12

#: Largest ``N`` the matrix method accepts (``3^15 ~ 1.4e7`` states).
MATRIX_MAX_UAVS = 15

#: Budget of the matrix method: CSR storage summed over all frames,
#: 12 bytes a stored entry (float64 value + int32 column) + 4 bytes a row (int32 indptr),
#: see :func:`matrix_nbytes`.  Building needs about twice one frame's share on top.
MATRIX_MAX_BYTES = 2 ** 30  # 1 GiB

#: Below this many entries (``T_t * N``) validation and the
#: recursion's set-up run on Python floats:
#: for the paper's size NumPy's per-call overhead costs more than the arithmetic.
_SMALL = 256
#: ... and with at most this many UAVs it skips the restriction to candidates.
_COMPACT_ABOVE = 16

#: Algorithms of :func:`absorption` (``algorithm=``).
ALGORITHMS = ("recursion", "matrix")

#: Work budget of the recursion and of :func:`focal_absorption`: the number of
#: (frame, pending set, outcome) branches they may visit.  The reachable pending sets grow
#: like ``2^(K t)`` with the frame ``t`` until they fill the ``2^m`` subsets of the ``m``
#: UAVs that can be served, so long transmission parts with many candidates run away
#: (v0.1.0: T_t = 15, N = 20, K = 2 took 9 s and 660 MB; larger never ended).  At
#: ~1-2 us a branch the budget is spent in well under a second, then a ``ValueError``
#: names it and the alternatives; ``max_work=`` raises it for one call.
CHAIN_MAX_WORK = 250_000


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


# --------------------------------------------------------------------------- validation
def _check_inputs(PU, PC, n_subchannels):
    """Validate the chain's inputs; return ``(pu, pc, k)`` as float arrays and an int.

    One ``ValueError`` per rule, naming the argument; ``TypeError`` for ``n_subchannels``
    that is not an integer (``bool`` included).
    """
    pu, pc = as_real_array(PU, "PU"), as_real_array(PC, "PC")
    for arr, name in ((pu, "PU"), (pc, "PC")):
        if arr.ndim != 2:
            raise ValueError(f"{name} must be 2-D of shape (T_t, N) (frames x UAVs), "
                             f"got shape {arr.shape}")
    if pu.shape != pc.shape:
        raise ValueError(f"PU and PC must have the same shape (T_t, N), got "
                         f"{pu.shape} and {pc.shape}")
    if pu.shape[0] < 1 or pu.shape[1] < 1:
        raise ValueError(f"PU and PC need at least one frame and one UAV, got shape "
                         f"{pu.shape}")
    k = as_int(n_subchannels, "n_subchannels", 1)
    if pu.size <= _SMALL and pu.dtype == np.float64 and pc.dtype == np.float64:
        # fast path for small inputs; any failure falls through to the reporting checks
        # (a NaN can hide from min/max, never from sum: NaN != NaN)
        fu, fc = pu.ravel().tolist(), pc.ravel().tolist()
        tot = sum(fu) + sum(fc)
        if (tot == tot and min(fu) >= 0.0 and min(fc) >= 0.0 and max(fu) <= 1.0
                and max(fc) <= 1.0 and max(map(operator.add, fu, fc)) <= 1.0 + PROB_SUM_TOL):
            return pu, pc, k
    pu = as_probability(pu, "PU")
    pc = as_probability(pc, "PC")
    total = pu + pc
    bad = total > 1.0 + PROB_SUM_TOL
    if bad.any():
        t, i = (int(x) for x in np.argwhere(bad)[0])
        raise ValueError(f"PU + PC must be <= 1 (+ PROB_SUM_TOL = {PROB_SUM_TOL:.3g} for "
                         f"rounding), got {total[t, i]!r} at frame {t}, UAV {i}")
    return pu, pc, k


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


# --------------------------------------------------------------------------- matrices
def _state_digits(n):
    """``(3^n, n)`` int8 digits of every state; row ``s`` is ``s`` in base 3, UAV 0 first."""
    idx = np.arange(3 ** n)
    powers = 3 ** np.arange(n - 1, -1, -1)
    return ((idx[:, None] // powers) % 3).astype(np.int8)


def state_labels(n_uavs):
    """Readable labels of the ``3^N`` states, in the order of the matrices.

    Encoding: state ``I = (I_1, ..., I_N)`` has index ``sum_i I_i 3^(N-i)``, i.e. base 3
    with UAV 1 the most significant digit; index 0 is ``(0,...,0)`` (all pending).

    Parameters
    ----------
    n_uavs : int
        ``N``, ``1 <= N <= MATRIX_MAX_UAVS``.

    Returns
    -------
    list of str

    Examples
    --------
    >>> state_labels(2)
    ['(0,0)', '(0,1)', '(0,2)', '(1,0)', '(1,1)', '(1,2)', '(2,0)', '(2,1)', '(2,2)']
    """
    n = as_int(n_uavs, "n_uavs", 1)
    if n > MATRIX_MAX_UAVS:
        raise ValueError(f"n_uavs must be <= MATRIX_MAX_UAVS = {MATRIX_MAX_UAVS}, got {n}")
    return ["(" + ",".join(map(str, row)) + ")" for row in _state_digits(n).tolist()]


def matrix_nbytes(n_uavs, n_subchannels, n_frames):
    """CSR bytes of the matrix method: all ``n_frames`` matrices, before zero entries drop.

    A state with ``z`` pending UAVs has ``3^min(K, z)`` successors, and ``C(N, z) 2^(N-z)``
    states have ``z`` pending, so one frame stores
    ``nnz = sum_z C(N, z) 2^(N-z) 3^min(K, z)`` entries (``5^N`` for ``K >= N``);
    each costs 12 bytes (float64 value + int32 column) and each row 4 bytes (indptr).

    Parameters
    ----------
    n_uavs, n_subchannels, n_frames : int
        ``N``, ``K`` and ``T_t``, each ``>= 1``.

    Returns
    -------
    int
        Bytes; compared with ``MATRIX_MAX_BYTES`` before anything is built.

    Examples
    --------
    >>> matrix_nbytes(3, 1, 2)   # the paper's example: 2 x (65 entries, 28 indptr)
    1784
    """
    n = as_int(n_uavs, "n_uavs", 1)
    k = as_int(n_subchannels, "n_subchannels", 1)
    t = as_int(n_frames, "n_frames", 1)
    nnz = sum(math.comb(n, z) * 2 ** (n - z) * 3 ** min(k, z) for z in range(n + 1))
    return t * (12 * nnz + 4 * (3 ** n + 1))


def _check_matrix_size(n, k, t):
    if n > MATRIX_MAX_UAVS:
        raise ValueError(f"the matrix method is limited to N <= MATRIX_MAX_UAVS = "
                         f"{MATRIX_MAX_UAVS} UAVs (3^N states), got N = {n}; "
                         f"use algorithm=\"recursion\" (exact for any N)")
    nbytes = matrix_nbytes(n, k, t)
    if nbytes > MATRIX_MAX_BYTES:
        raise ValueError(f"the matrix method would need {nbytes / 2**30:.2f} GiB of CSR "
                         f"storage for N = {n}, K = {k}, T_t = {t}, over the "
                         f"MATRIX_MAX_BYTES = {MATRIX_MAX_BYTES / 2**30:.2f} GiB budget; "
                         f"use algorithm=\"recursion\" (exact for any N)")


def inner_transition_matrices(PU, PC, n_subchannels):
    """Explicit transition matrices of the inner chain, one per frame (Table II + eq. 8).

    Entry ``[a, b]`` of frame ``t``'s matrix is ``P{I(t+1) = b | I(t) = a}``, a product
    over UAVs of Table II's factors, where a pending UAV that :func:`allocate` does not
    serve stays 0 w.p. 1 (docs/errata.md, erratum 6).  States are ordered as in
    :func:`state_labels` (base 3, UAV 1 most significant).

    Parameters
    ----------
    PU, PC : array_like, shape (T_t, N)
        Success probabilities in U2D / cellular mode of a UAV allocated a subchannel;
        ``PU + PC <= 1``.
    n_subchannels : int
        ``K >= 1``.

    Returns
    -------
    list of scipy.sparse.csr_matrix, each of shape (3^N, 3^N)
        At most ``3^min(K, N)`` entries a row (exact zeros are dropped); every row sums to
        1 within ``ROW_SUM_TOL`` (checked).

    Raises
    ------
    ValueError
        For invalid inputs, or ``N > MATRIX_MAX_UAVS``, or more than ``MATRIX_MAX_BYTES``
        of storage (:func:`matrix_nbytes`); ``algorithm="recursion"`` of :func:`absorption`
        has no such limit (beyond its work budget).

    Examples
    --------
    The paper's example (N = 3, K = 1, T_t = 2), first frame: UAV 2 has the best score,
    so from ``(0,0,0)`` only UAV 2 can move.

    >>> PU = [[0.3, 0.5, 0.1], [0.6, 0.2, 0.4]]
    >>> PC = [[0.2, 0.3, 0.1], [0.1, 0.2, 0.3]]
    >>> M = inner_transition_matrices(PU, PC, 1)
    >>> labels = state_labels(3)
    >>> print(format_matrix(M[0], labels, rows=["(0,0,0)", "(1,0,0)", "(0,1,0)"]))
    (0,0,0) -> (0,0,0): 0.2, (0,1,0): 0.5, (0,2,0): 0.3
    (1,0,0) -> (1,0,0): 0.2, (1,1,0): 0.5, (1,2,0): 0.3
    (0,1,0) -> (0,1,0): 0.5, (1,1,0): 0.3, (2,1,0): 0.2
    """
    pu, pc, k = _check_inputs(PU, PC, n_subchannels)
    t_t, n = pu.shape
    _check_matrix_size(n, k, t_t)
    digits = _state_digits(n)
    return [_frame_matrix(pu[t], pc[t], k, digits) for t in range(t_t)]


def _frame_matrix(pu, pc, k, digits, rank_score=None):
    """One frame's CSR matrix, vectorised over the states, expanded slot by slot."""
    n_states, n = digits.shape
    pending = digits == 0
    score = pu + pc
    order = np.argsort(-(score if rank_score is None else rank_score), kind="stable")
    p_ord = pending[:, order]
    rank = np.cumsum(p_ord, axis=1)  # 1-based rank among pending, in score order
    place = 3 ** np.arange(n - 1, -1, -1)
    rows = np.arange(n_states)
    cols = rows.copy()
    vals = np.ones(n_states)
    stay = 1.0 - score
    # Slot j is the (j+1)-th best pending UAV; each slot multiplies the entries of the
    # states that have it by its three outcomes (stay, U2D, cellular).
    for j in range(min(k, n)):
        in_slot = p_ord & (rank == j + 1)
        has = in_slot.any(axis=1)
        uav = order[np.argmax(in_slot, axis=1)]  # meaningful where has
        e_has = has[rows]
        r0, c0, v0 = rows[~e_has], cols[~e_has], vals[~e_has]
        r1, c1, v1 = rows[e_has], cols[e_has], vals[e_has]
        u = uav[r1]
        rows = np.concatenate([r0, r1, r1, r1])
        cols = np.concatenate([c0, c1, c1 + place[u], c1 + 2 * place[u]])
        vals = np.concatenate([v0, v1 * stay[u], v1 * pu[u], v1 * pc[u]])
    keep = vals != 0.0
    m = sp.csr_matrix((vals[keep], (rows[keep], cols[keep])), shape=(n_states, n_states))
    row_sum = np.asarray(m.sum(axis=1)).ravel()
    worst = np.abs(row_sum - 1.0).max()
    if not worst <= ROW_SUM_TOL:  # internal consistency: cannot happen for valid inputs
        raise RuntimeError(f"inner transition matrix is not stochastic: a row sums to "
                           f"1 {worst:+.3g} (tolerance ROW_SUM_TOL = {ROW_SUM_TOL})")
    return m


def _matrix_kernel(pu, pc, k, rank_score=None):
    """Push ``(0,...,0)`` through the frames; marginalise per UAV."""
    t_t, n = pu.shape
    _check_matrix_size(n, k, t_t)
    digits = _state_digits(n)
    x = np.zeros(3 ** n)
    x[0] = 1.0
    for t in range(t_t):
        x = _frame_matrix(pu[t], pc[t], k, digits,
                          None if rank_score is None else rank_score[t]).T @ x
    # per UAV the mass of the states with that digit, as NumPy sums (a BLAS product would
    # sum in the order of the CPU's BLAS kernel, D37)
    u2d, cellular, failed = (np.array([x[digits[:, j] == d].sum() for j in range(n)])
                             for d in (1, 2, 0))
    return u2d, cellular, failed


def format_matrix(matrix, labels=None, *, rows=None, precision=4):
    """Readable listing of a sparse transition matrix: one line per row, its nonzeros.

    Parameters
    ----------
    matrix : scipy.sparse matrix or ndarray, shape (S, S)
    labels : sequence of str, optional
        State labels (e.g. :func:`state_labels`); default the indices.
    rows : sequence of str or int, optional
        Only these rows (labels or indices), in this order; default all.
    precision : int
        Significant digits of the probabilities.

    Returns
    -------
    str
        Lines ``"<from> -> <to>: p, <to>: p, ..."``.

    Examples
    --------
    >>> M = inner_transition_matrices([[0.5]], [[0.25]], 1)[0]
    >>> print(format_matrix(M, state_labels(1)))
    (0) -> (0): 0.25, (1): 0.5, (2): 0.25
    (1) -> (1): 1
    (2) -> (2): 1
    """
    m = sp.csr_matrix(matrix)
    if m.shape[0] != m.shape[1]:
        raise ValueError(f"matrix must be square, got shape {m.shape}")
    labels = [str(i) for i in range(m.shape[0])] if labels is None else list(labels)
    if len(labels) != m.shape[0]:
        raise ValueError(f"labels must have one entry per state ({m.shape[0]}), got "
                         f"{len(labels)}")
    where = {lab: i for i, lab in enumerate(labels)}
    if rows is None:
        idx = range(m.shape[0])
    else:
        try:
            idx = [where[r] if isinstance(r, str) else int(r) for r in rows]
        except KeyError as exc:
            raise ValueError(f"rows: unknown state label {exc.args[0]!r}") from None
    lines = []
    for i in idx:
        lo, hi = m.indptr[i], m.indptr[i + 1]
        cells = ", ".join(f"{labels[j]}: {v:.{precision}g}"
                          for j, v in zip(m.indices[lo:hi], m.data[lo:hi]))
        lines.append(f"{labels[i]} -> {cells}")
    return "\n".join(lines)


def matrix_dataframe(matrix, labels=None):
    """Dense :class:`pandas.DataFrame` of a transition matrix, rows/columns labelled.

    For small chains only (the paper's example is 27 x 27).  Needs pandas.

    Parameters
    ----------
    matrix : scipy.sparse matrix or ndarray, shape (S, S)
    labels : sequence of str, optional
        State labels (e.g. :func:`state_labels`); default the indices.

    Returns
    -------
    pandas.DataFrame

    Examples
    --------
    >>> M = inner_transition_matrices([[0.5]], [[0.25]], 1)[0]
    >>> matrix_dataframe(M, state_labels(1))
          (0)  (1)   (2)
    (0)  0.25  0.5  0.25
    (1)  0.00  1.0  0.00
    (2)  0.00  0.0  1.00
    """
    import pandas as pd

    dense = sp.csr_matrix(matrix).toarray()
    labels = list(range(dense.shape[0])) if labels is None else list(labels)
    return pd.DataFrame(dense, index=labels, columns=labels)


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
            probs, gone = [q], [0]
            for a in served:
                s = sc_t[a]
                f = 1.0 - s
                bit = 1 << a
                probs = [x * f for x in probs] + [x * s for x in probs]
                gone = gone + [g | bit for g in gone]
            work += len(probs)
            if work > max_work:
                _refuse_work(max_work, "recursion", n, k, t_t)
            for x, g in zip(probs, gone):
                if x != 0.0:
                    child = mask & ~g
                    new[child] = new.get(child, 0.0) + x
        dist = new
    return u2d, cell


# --------------------------------------------------------------------------- public
_KERNELS = {"recursion": _recursion_kernel, "matrix": _matrix_kernel}


def _absorb(pu, pc, k, algorithm, rank_score, max_work=CHAIN_MAX_WORK):
    """``(u2d, cellular, failed)`` of validated inputs with the chosen algorithm."""
    if algorithm == "matrix":
        return _matrix_kernel(pu, pc, k, rank_score)
    return _recursion_kernel(pu, pc, k, rank_score, max_work)


def _check_scores(scores, shape, name="scores"):
    s = as_real_array(scores, name)
    if s.shape != shape:
        raise ValueError(f"{name} must have the shape {shape} of the probabilities, "
                         f"got {s.shape}")
    bad = ~np.isfinite(s)
    if bad.any():
        raise ValueError(f"{name} must be finite, got {s[bad].flat[0]!r}")
    return s


def _check_max_work(max_work):
    return as_int(max_work, "max_work", 1)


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
        ``"matrix"``: pushes ``(0,...,0)`` through :func:`inner_transition_matrices`;
        small ``N`` only.  (Named ``method`` in v0.1.0; ``method`` now always means the
        form of Proposition 1.)
    scores : array_like, shape (T_t, N), optional
        The BS's ranking score (higher is served first, ties to the lower index); only the
        order matters.  Default ``PU + PC`` (= ``P_ts``).  :func:`cycle` passes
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


# --------------------------------------------------------------------------- focal UAV
def focal_absorption(pu_focal, pc_focal, pu_team, pc_team, n_subchannels, focal,
                     score_focal=None, score_team=None, *, max_work=CHAIN_MAX_WORK):
    """Inner-chain absorption of one *focal* UAV, vectorised over a batch of its own
    per-frame mode probabilities while the others' are fixed.

    The same chain as :func:`absorption` (allocation of eq. 8 with ties to the lower
    index, Table II), pushed forward over the others' pending sets while the focal UAV is
    pending: in a frame where the focal UAV is pending and ``c`` pending others rank above
    it, it is served iff ``c < K``, and then the others served are the best ``K - 1``
    pending ones, else the best ``K``.  The pending set of the others is the only state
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
        first), as :func:`absorption`'s ``scores``; default ``PU + PC``.
    max_work : int, keyword-only
        Work budget, as in :func:`absorption`.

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
    >>> team_u, team_c = np.array([[0.3, 0.6]]), np.array([[0.1, 0.2]])
    >>> u, c = focal_absorption([[0.3], [0.7]], [[0.1], [0.2]], team_u, team_c, 1, 0)
    >>> u.tolist(), float(absorption([[0.7, 0.6]], [[0.2, 0.2]], 1).u2d[0])
    ([0.0, 0.7], 0.7)
    """
    fu, fc, tu, tc, rf, rt, k, focal = _check_focal(pu_focal, pc_focal, pu_team, pc_team,
                                                    n_subchannels, focal, score_focal,
                                                    score_team)
    return _focal_kernel(fu, fc, tu, tc, rf, rt, k, focal, _check_max_work(max_work))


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


def _focal_kernel(fu, fc, tu, tc, rf, rt, k, focal, max_work=CHAIN_MAX_WORK):
    """:func:`focal_absorption` for validated arrays."""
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


class _FocalBudgetError(ValueError):
    """:func:`focal_success` refused: over ``FOCAL_MAX_EVALS`` or ``FOCAL_MAX_CODES``
    (callers with another way to the focal UAV's own success catch it)."""


def focal_success(pu_focal, pc_focal, pu_team, pc_team, n_subchannels, focal,
                  score_focal=None, score_team=None, weights=None):
    r"""Success of one *focal* UAV and the weighted success of the others, vectorised over a
    batch of the focal UAV's alternatives while the others' are fixed.

    The same chain as :func:`absorption` (eq. 8 with ties to the lower index, Table II).
    The focal UAV changes the others' outcomes only through the slot it takes: in frame
    ``t`` it is served iff fewer than ``K`` pending others rank above it, and then the
    others served are the best ``K - 1`` pending ones instead of the best ``K``.  So the
    whole chain depends on the focal UAV only through (a) its rank ``r_t`` among the others
    in each frame, and (b) its success probability ``P_t = PU_t + PC_t`` if served; and
    ``r_t`` only through its class ``clip(r_t, lo_t, hi_t)``, ``lo_t = min(K - 1, N - 1)``
    (always served) and ``hi_t = min(K (t + 1), N - 1)`` (never served: at most ``K t``
    others have left before frame ``t``).  For a fixed class vector every path of the chain
    carries at most one factor ``P_t`` or ``1 - P_t`` per frame, so both outputs are
    multilinear in ``(P_0, ..., P_{T_t - 1})`` and equal their interpolation at the
    vertices of the unit cube,

    .. math::
        f(P) = \sum_{v \in \{0, 1\}^{T_t}} f(v) \prod_t P_t^{v_t} (1 - P_t)^{1 - v_t},

    where ``f(v)`` comes from an exact :func:`absorption` run with the focal UAV's
    ``P = v`` at its class's rank (one run gives the two vertices that differ in the last
    frame).  The cost is ``2^(T_t - 1)`` runs per class vector present plus a compiled
    pass over the batch (docs/references.md, "The focal UAV's reward tables").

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
        first), as :func:`absorption`'s ``scores``; default ``PU + PC``.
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

    >>> s, o = focal_success([[0.3], [0.7]], [[0.1], [0.2]], [[0.3, 0.6]], [[0.1, 0.2]], 1, 0)
    >>> s.round(12).tolist(), o.round(12).tolist()
    ([0.0, 0.9], [0.8, 0.0])
    >>> absorption([[0.7, 0.6]], [[0.2, 0.2]], 1).success.round(12).tolist()
    [0.9, 0.0]
    """
    fu, fc, tu, tc, rf, rt, k, focal = _check_focal(pu_focal, pc_focal, pu_team, pc_team,
                                                    n_subchannels, focal, score_focal,
                                                    score_team)
    n = tu.shape[1]
    if weights is None:
        w = np.ones(n)
    else:
        w = as_real_array(weights, "weights")
        if w.shape != (n,):
            raise ValueError(f"weights must have shape ({n},) (one per UAV), got {w.shape}")
        bad = ~np.isfinite(w) | (w < 0)
        if bad.any():
            raise ValueError(f"weights must be finite and >= 0, got {w[bad][0]!r}")
    fu, fc = np.ascontiguousarray(fu), np.ascontiguousarray(fc)
    rows = np.arange(fu.shape[0], dtype=np.int64)
    classes = _focal_classes(np.ascontiguousarray(rf, dtype=float), rows, 1, None, tu, tc,
                             rt, k, focal, w)
    return _focal_interp(fu, fc, rows, 1, *classes)


def _focal_classes(rf, rows, width, valid, tu, tc, rt, k, focal, weights):
    """Rank classes of the alternatives ``q = rows[r] * width + a`` (``a < width``) of
    :func:`focal_success` and the vertex values of those present: ``(codes (rows.size *
    width,), slot, val_f, val_g)``.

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
        raise _FocalBudgetError(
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
        raise _FocalBudgetError(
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
def _interp_one(fu, fc, q, row, val_f, val_g, w):
    """Multilinear interpolation of one class's vertex values at alternative ``q``'s
    ``P_t = fu + fc``: ``(success clipped to [0, 1], others clipped to >= 0)`` (the clips
    remove rounding only); ``w`` is scratch of length ``2^T_t``."""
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
            f_out[o], g_out[o] = _interp_one(fu, fc, rows[r] * width + a, slot[codes[o]],
                                             val_f, val_g, w)
    return f_out, g_out


# --------------------------------------------------------------------------- outer chain
@dataclass(frozen=True)
class CycleResult:
    """One sense-and-send cycle of all UAVs (outer chain with the inner chain inside).

    Leading batch dimensions ``...`` are those of the inputs of :func:`cycle`.

    Attributes
    ----------
    ssp : ndarray, shape (..., N)
        ``p_ss,i``: successful-sensing probability of the cycle (eq. 10).
    u2d, cellular, failed : ndarray, shape (..., N)
        Inner-chain absorption ``p^u_ts,i``, ``p^c_ts,i``, ``p_tf,i``, each in [0, 1]:
        rounding-level excursions (``failed`` a few ulps below 0 when ``PU + PC``
        exceeds 1 by rounding, see ``PROB_SUM_TOL``) are clipped, so the three sum to 1
        within ``ROW_SUM_TOL + T_t PROB_SUM_TOL``.
    reward : ndarray, shape (..., N)
        ``r_i = p_ss,i (p^u_ts,i + p^c_ts,i)``: the valid-transmission probability (Section V-B).
    pu, pc : ndarray, shape (..., T_t, N)
        Per-frame mode probabilities given a subchannel, at frames ``T_s+1 .. T_c``.
    positions : ndarray, shape (..., T_t, N, 3)
        UAV positions at those frames (eq. 9) [m].
    rank : ndarray of int, shape (..., T_t, N)
        Per frame, UAV indices by decreasing P_ts (by increasing outage ``1 - P_ts``, computed
        directly; ties to the lower index): the BS's allocation order among pending UAVs.

    The arrays are read-only.
    """

    ssp: np.ndarray
    u2d: np.ndarray
    cellular: np.ndarray
    failed: np.ndarray
    reward: np.ndarray
    pu: np.ndarray
    pc: np.ndarray
    positions: np.ndarray
    rank: np.ndarray

    def __post_init__(self):
        for name in ("ssp", "u2d", "cellular", "failed", "reward", "pu", "pc", "positions",
                     "rank"):
            getattr(self, name).setflags(write=False)   # cycle() hands over fresh arrays

    @property
    def vtp_u2d(self):
        """Valid-transmission probability in U2D mode, ``p_ss p^u_ts``."""
        return self.ssp * self.u2d

    @property
    def vtp_cellular(self):
        """Valid-transmission probability in cellular mode, ``p_ss p^c_ts``."""
        return self.ssp * self.cellular


def utility(rewards, discount):
    r"""Discounted utility over the last (cycle) axis of ``rewards``.

    .. math::
        U_i^{(c)} = \sum_{n=0}^{C-1} \rho^n\, r_i^{(c+n)}

    the paper's infinite sum truncated to the ``C`` cycles given.  Summed in cycle order
    with ``rho^n`` from :func:`u2dmarkov.util.portable.int_power` (no BLAS product, no
    ``pow``): the same bits on every machine and for every memory layout of ``rewards``.

    Parameters
    ----------
    rewards : array_like, shape (..., C)
        Per-cycle rewards ``r^(c), r^(c+1), ...`` [-], finite; ``C >= 1``.
    discount : float
        ``rho`` in [0, 1] (``bool`` is refused).

    Returns
    -------
    ndarray or float
        Shape ``(...)``; a Python-scalar-like 0-d result for 1-D ``rewards``.

    References
    ----------
    Paper Section V-B (utility, discount ``rho``).

    Examples
    --------
    >>> float(utility([1.0, 1.0, 1.0], 0.5))
    1.75
    """
    r = as_real_array(rewards, "rewards")
    if r.ndim == 0 or r.shape[-1] == 0:
        raise ValueError(f"rewards must have a non-empty cycle axis (last), got shape {r.shape}")
    if not np.isfinite(r).all():
        raise ValueError(f"rewards must be finite, got {r[~np.isfinite(r)][0]!r}")
    discount = as_real(discount, "discount", 0.0, 1.0)
    weights = int_power(discount, np.arange(r.shape[-1]))
    out = np.zeros(r.shape[:-1])
    for n, w in enumerate(weights.tolist()):
        out += r[..., n] * w
    return out[()] if np.ndim(out) == 0 else out


def cycle(start, end, devices, targets, params=None, method="exact", algorithm="recursion"):
    """Evaluate one cycle: sensing, per-frame mode probabilities, inner chain, reward.

    Each UAV flies at uniform speed from ``start`` to ``end`` over ``T_c = T_s + T_t``
    frames (eq. 9), senses in frames ``1 .. T_s`` (eq. 10) and competes for the ``K``
    subchannels in frames ``T_s+1 .. T_c`` at the interpolated positions (eq. 8), where
    its mode probabilities are those of Proposition 1 (``method``).  The per-cycle link
    state comes from one pass of the compiled kernel (:func:`u2dmarkov.model.link.cycle_state`);
    the BS ranks by the outage ``1 - P_ts`` computed directly.

    Parameters
    ----------
    start, end : array_like, shape (..., N, 3)
        UAV positions at the end of the previous cycle and of this one [m].
    devices, targets : array_like, shape (..., N, 3)
        Each UAV's device and sensing target on the ground [m]; broadcast with ``start``.
        Leading batch dimensions may be empty (empty results).
    params : Params, optional
        ``n_subchannels`` is ``K``; ``N`` is the size of the UAV axis and must equal
        ``params.n_uavs`` (a mismatch is a ``ValueError``: it is almost always a bug).
    method : {"exact", "paper"}
        Form of Proposition 1 (see :func:`u2dmarkov.model.transmission.mode_probabilities`).
    algorithm : {"recursion", "matrix"}
        Inner-chain algorithm (see :func:`absorption`; named ``chain_method`` in v0.1.0).

    Returns
    -------
    CycleResult

    References
    ----------
    Paper Sections III-IV (eqs. 8-14), V-B (reward); docs/model.md, "Outer chain and
    reward".

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> dev = [[-350, -150, 0], [200, 100, 0]]
    >>> uav = [[-350, -150, 100], [200, 100, 100]]
    >>> res = cycle(uav, uav, dev, [[50, -200, 0], [200, 100, 0]], Params(n_uavs=2, n_subchannels=1))
    >>> res.reward.shape, bool(res.reward[1] > res.reward[0])
    ((2,), True)
    """
    p = as_params(params)
    method = as_choice(method, "method", MODE_METHODS)
    algorithm = as_choice(algorithm, "algorithm", ALGORITHMS)
    start, end, devices, targets = as_cycle_geometry(start, end, devices, targets, p)
    st = _cycle_state(start, end, devices, targets, p, method)
    pu, pc, score = (np.moveaxis(a, 0, -2) for a in (st.pu, st.pc, st.score))  # (..., T_t, N)
    u2d, cell, fail, reward = _cycle_outcome(st.ssp, pu, pc, score, p.n_subchannels,
                                             algorithm)
    return CycleResult(ssp=st.ssp, u2d=u2d, cellular=cell, failed=fail, reward=reward,
                       pu=np.ascontiguousarray(pu), pc=np.ascontiguousarray(pc),
                       positions=np.moveaxis(st.positions, 0, -3),
                       rank=np.argsort(-score, axis=-1, kind="stable"))


def _cycle_outcome(ssp, pu, pc, score, k, algorithm="recursion"):
    """Inner chain and reward of a batch of cycles: ``(u2d, cellular, failed, reward)``.

    ``ssp`` ``(..., N)``; ``pu``, ``pc``, ``score`` ``(..., T_t, N)``, validated.  The one
    place that turns the per-cycle link state into rewards (cycle() and the env's tables).
    """
    batch = pu.shape[:-2]
    n = pu.shape[-1]
    u2d, cell, fail = (np.empty(batch + (n,)) for _ in range(3))
    for idx in np.ndindex(*batch):
        u2d[idx], cell[idx], fail[idx] = _absorb(pu[idx], pc[idx], k, algorithm, score[idx])
    _clip_rounding(pu.shape[-2], u2d, cell, fail)
    return u2d, cell, fail, ssp * (u2d + cell)


def _clip_rounding(t_trans, *arrays, names=("u2d", "cellular", "failed")):
    """Clip rounding-level excursions out of [0, 1] in place; anything larger is a bug.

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
