"""Inner Markov chain of the transmission part (paper Section IV-B, Table II, eqs. 8, 13-14).

The combinatorial core: given, per frame ``t`` of the transmission part and UAV ``i``,
the probabilities ``PU[t, i]`` / ``PC[t, i]`` that UAV ``i`` succeeds in U2D / cellular
mode *if* it is allocated a subchannel, compute each UAV's absorption probabilities
after the ``T_t`` frames.  Nothing here needs the channel model; ``PU`` and ``PC`` are
plain arrays of shape ``(T_t, N)``.

Model (``DESIGN.md`` §1 "Subchannel allocation", "Inner chain"; §2 items 4 and 6):

* State ``I in {0, 1, 2}^N``: 0 = pending (failed so far), 1 = U2D done, 2 = cellular
  done; 1 and 2 absorb.
* Allocation (eq. 8): each frame the BS gives the ``K`` subchannels to the ``K``
  *pending* UAVs with the highest score ``PU[t, i] + PC[t, i]`` (= ``P_ts``); ties go
  to the **lower index**, so exactly ``min(K, #pending)`` UAVs are served.
* A served pending UAV goes to 1 w.p. ``PU``, to 2 w.p. ``PC``, stays 0 otherwise,
  independently of the others; an unserved pending UAV stays 0 (Table II with the
  allocation made explicit).

Two exact methods, :func:`absorption` dispatches:

* ``"recursion"`` (default) -- eqs. (13)-(14) memoised on ``(frame, pending set)``;
  cost independent of ``N`` beyond one sort per frame.
* ``"matrix"`` -- the explicit ``3^N x 3^N`` sparse matrices of
  :func:`inner_transition_matrices`; the reference for small ``N``.

To print the paper's example (N = 3, K = 1, T_t = 2) with readable state labels::

    from u2dmarkov.chain import inner_transition_matrices, state_labels, format_matrix
    mats = inner_transition_matrices(PU, PC, 1)      # PU, PC of shape (2, 3)
    print(format_matrix(mats[0], state_labels(3)))   # or matrix_dataframe(mats[0], ...)
"""
from __future__ import annotations

import math
import numbers
import operator
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ._validate import as_probability

__all__ = [
    "Absorption", "absorption", "allocate", "inner_transition_matrices", "state_labels",
    "format_matrix", "matrix_dataframe", "matrix_nbytes",
    "PROB_SUM_TOL", "ROW_SUM_TOL", "MATRIX_MAX_UAVS", "MATRIX_MAX_BYTES", "METHODS",
    "CycleResult", "cycle", "utility",
]

#: Slack allowed on ``PU + PC <= 1``.  Upstream, ``PC`` is computed as ``P_ts - PU``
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

#: Methods of :func:`absorption`.
METHODS = ("recursion", "matrix")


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
    method : str
        The method that computed it (``"recursion"`` or ``"matrix"``).

    The arrays are read-only.
    """

    u2d: np.ndarray
    cellular: np.ndarray
    failed: np.ndarray
    method: str

    def __post_init__(self):
        for name in ("u2d", "cellular", "failed"):
            arr = np.array(getattr(self, name), dtype=float)  # own copy
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def success(self) -> np.ndarray:
        """``u2d + cellular``: probability that UAV ``i`` delivers in either mode."""
        return self.u2d + self.cellular


# --------------------------------------------------------------------------- validation
def _check_int(value, name, lo=1):
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer >= {lo}, got {value!r} "
                        f"of type {type(value).__name__}")
    if value < lo:
        raise ValueError(f"{name} must be an integer >= {lo}, got {value!r}")
    return int(value)


def _as_real(x, name):
    if isinstance(x, np.ndarray) and x.dtype == np.float64:
        return x
    try:
        return np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be array-like of real numbers, got {x!r}") from exc


def _check_inputs(PU, PC, n_subchannels):
    """Validate the chain's inputs; return ``(pu, pc, k)`` as float arrays and an int.

    One ``ValueError`` per rule, naming the argument; ``TypeError`` for ``n_subchannels``
    that is not an integer (``bool`` included).
    """
    pu, pc = _as_real(PU, "PU"), _as_real(PC, "PC")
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
    k = _check_int(n_subchannels, "n_subchannels")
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
        **Ties go to the lower index** (``DESIGN.md`` §2 item 4), so never more than
        ``K`` are served.

    Examples
    --------
    >>> allocate([0.5, 0.9, 0.5, 0.7], [True, True, True, True], 2)
    array([False,  True, False,  True])
    >>> allocate([0.5, 0.9, 0.5, 0.7], [True, False, True, False], 1)  # tie: lower index
    array([ True, False, False, False])
    """
    s = np.asarray(scores, dtype=float)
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
    k = _check_int(n_subchannels, "n_subchannels")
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
    n = _check_int(n_uavs, "n_uavs")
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
    n = _check_int(n_uavs, "n_uavs")
    k = _check_int(n_subchannels, "n_subchannels")
    t = _check_int(n_frames, "n_frames")
    nnz = sum(math.comb(n, z) * 2 ** (n - z) * 3 ** min(k, z) for z in range(n + 1))
    return t * (12 * nnz + 4 * (3 ** n + 1))


def _check_matrix_size(n, k, t):
    if n > MATRIX_MAX_UAVS:
        raise ValueError(f"the matrix method is limited to N <= MATRIX_MAX_UAVS = "
                         f"{MATRIX_MAX_UAVS} UAVs (3^N states), got N = {n}; "
                         f"use method=\"recursion\" (exact for any N)")
    nbytes = matrix_nbytes(n, k, t)
    if nbytes > MATRIX_MAX_BYTES:
        raise ValueError(f"the matrix method would need {nbytes / 2**30:.2f} GiB of CSR "
                         f"storage for N = {n}, K = {k}, T_t = {t}, over the "
                         f"MATRIX_MAX_BYTES = {MATRIX_MAX_BYTES / 2**30:.2f} GiB budget; "
                         f"use method=\"recursion\" (exact for any N)")


def inner_transition_matrices(PU, PC, n_subchannels):
    """Explicit transition matrices of the inner chain, one per frame (Table II + eq. 8).

    Entry ``[a, b]`` of frame ``t``'s matrix is ``P{I(t+1) = b | I(t) = a}``, a product
    over UAVs of Table II's factors, where a pending UAV that :func:`allocate` does not
    serve stays 0 w.p. 1 (``DESIGN.md`` §2 item 6).  States are ordered as in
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
        of storage (:func:`matrix_nbytes`); ``method="recursion"`` of :func:`absorption`
        has no such limit.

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
    u2d = x @ (digits == 1)
    cellular = x @ (digits == 2)
    return u2d, cellular, x @ (digits == 0)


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


def _recursion_kernel(pu, pc, k, rank_score=None):
    """Eqs. (13)-(14) memoised on ``(frame, pending set)``.

    Only UAVs that can ever be served matter: a UAV served in frame ``t`` has fewer than
    ``K`` pending UAVs ahead of it in that frame's ranking and at most ``K (t-1)`` have
    left, so its rank among all ``N`` is below ``K t``.  The set-up keeps those
    "candidates" (at most ``K T_t (T_t+1) / 2``, in index order so ties still go to the
    lower index) and each frame's ranking truncated to its top ``K t``; the recursion
    encodes pending sets as bitmasks over the candidates and works on Python floats.
    """
    t_t, n = pu.shape
    small = pu.size <= _SMALL
    cand, ranks, pu_l, pc_l, sc_l = (_candidates_small if small else _candidates_numpy)(
        pu, pc, k, rank_score)
    m = len(cand)
    root = _recurse(ranks, pu_l, pc_l, sc_l, k, m)
    if isinstance(cand, range):
        u2d, cellular = np.array(root[:m]), np.array(root[m:])
    elif small:
        u2d, cellular = [0.0] * n, [0.0] * n
        for j, c in enumerate(cand):
            u2d[c] = root[j]
            cellular[c] = root[m + j]
        u2d, cellular = np.array(u2d), np.array(cellular)
    else:
        u2d, cellular = np.zeros(n), np.zeros(n)
        u2d[cand] = root[:m]
        cellular[cand] = root[m:]
    return u2d, cellular, 1.0 - u2d - cellular


def _recurse(ranks, pu_l, pc_l, sc_l, k, m):
    """``V_1(all pending)`` as a list ``[u_0..u_{m-1}, c_0..c_{m-1}]`` over candidates.

    ``ranks[t]``: candidate indices best first (frame ``t``'s truncated ranking);
    ``pu_l[t][a]``, ``pc_l[t][a]``, ``sc_l[t][a] = pu + pc``: per frame and candidate.
    The last frame's values have only the first terms of eqs. (13)-(14), so the frame
    before it adds them in place instead of building a vector per last-frame state.  Once
    at most ``K`` UAVs are pending, every one of them is served in every remaining frame
    (pending sets only shrink), so ``V_t(S)`` has a closed form (``alone``).
    """
    t_t = len(ranks)
    last = t_t - 1
    memo = [dict() for _ in range(t_t)]      # (t, S) -> V_t(S), frames < last
    served_memo = [dict() for _ in range(t_t)]  # (t, S) -> served candidates A_t(S)
    zero = [0.0] * (2 * m)

    def serve(t, mask):
        got = served_memo[t].get(mask)
        if got is None:
            got = []
            for a in ranks[t]:
                if mask >> a & 1:
                    got.append(a)
                    if len(got) == k:
                        break
            served_memo[t][mask] = got
        return got

    def first_terms(acc, t, mask, q):
        pu_t, pc_t = pu_l[t], pc_l[t]
        for a in serve(t, mask):
            acc[a] += q * pu_t[a]
            acc[m + a] += q * pc_t[a]

    def alone(t, mask):
        # at most K pending (so from now on every pending UAV is served every frame):
        # each succeeds at frame s after failing frames t..s-1, on its own
        acc = zero.copy()
        for a in range(m):
            if mask >> a & 1:
                alive = 1.0
                for s in range(t, t_t):
                    acc[a] += alive * pu_l[s][a]
                    acc[m + a] += alive * pc_l[s][a]
                    alive *= 1.0 - sc_l[s][a]
        return acc

    def value(t, mask):
        # V_t(S): [u | c] success probabilities in frames t.. given pending set S (bitmask)
        got = memo[t].get(mask)
        if got is not None:
            return got
        if mask.bit_count() <= k:
            memo[t][mask] = got = alone(t, mask)
            return got
        served = serve(t, mask)
        # who of the served succeeds: 2^|A| patterns (the mode does not matter later)
        sc_t = sc_l[t]
        probs, gone = [1.0], [0]
        for a in served:
            s = sc_t[a]
            f = 1.0 - s
            bit = 1 << a
            probs = [q * f for q in probs] + [q * s for q in probs]
            gone = gone + [g | bit for g in gone]
        acc = zero.copy()
        if t + 1 == last:
            pu_n, pc_n = pu_l[last], pc_l[last]
            for q, g in zip(probs, gone):
                if q != 0.0:
                    for a in serve(last, mask & ~g):
                        acc[a] += q * pu_n[a]
                        acc[m + a] += q * pc_n[a]
        else:
            for q, g in zip(probs, gone):
                if q != 0.0:
                    acc = [x + q * y for x, y in zip(acc, value(t + 1, mask & ~g))]
        first_terms(acc, t, mask, 1.0)  # the children hold 0 for the served UAVs
        memo[t][mask] = acc
        return acc

    full = (1 << m) - 1
    if m <= k:
        return alone(0, full)
    if last == 0:
        acc = zero.copy()
        first_terms(acc, 0, full, 1.0)
        return acc
    return value(0, full)


# --------------------------------------------------------------------------- public
_KERNELS = {"recursion": _recursion_kernel, "matrix": _matrix_kernel}


def absorption(PU, PC, n_subchannels, method="recursion", scores=None):
    r"""Absorption probabilities of the inner chain after ``T_t`` frames.

    Parameters
    ----------
    PU, PC : array_like, shape (T_t, N)
        ``PU[t, i]`` / ``PC[t, i]``: probability that UAV ``i``, if allocated a subchannel
        in frame ``t``, succeeds in U2D / cellular mode (Proposition 1);
        ``PU + PC <= 1`` (up to ``PROB_SUM_TOL``).  The ranking score is ``PU + PC``.
    n_subchannels : int
        ``K >= 1``; ``K >= N`` allowed.
    method : {"recursion", "matrix"}
        ``"recursion"``: eqs. (13)-(14), exact for any ``N``.  ``"matrix"``: pushes
        ``(0,...,0)`` through :func:`inner_transition_matrices`; small ``N`` only.
    scores : array_like, shape (T_t, N), optional
        The BS's ranking score (higher is served first, ties to the lower index); only the
        order matters.  Default ``PU + PC`` (= ``P_ts``).  :func:`cycle` passes
        ``-(1 - P_ts)`` computed from the outage directly, because near a device
        ``P_ts`` rounds to 1 in double precision and would leave the ranking to rounding.

    Returns
    -------
    Absorption
        ``.u2d``, ``.cellular``, ``.failed`` of shape ``(N,)``, summing to 1 per UAV.

    Notes
    -----
    Let ``S`` be the pending set at frame ``t``, ``A = A_t(S)`` the served set of eq. (8),
    ``P_i = PU_i(t) + PC_i(t)`` and ``V_t(S)_i`` the probability that UAV ``i`` succeeds
    in U2D mode in frames ``t, ..., T_t`` (the paper's
    :math:`\mathbb{P}^u_{ts,i}\{t|\mathbf{I}(t)\}`, which depends on ``I(t)`` only
    through ``S``).  Summing eq. (13) over the served UAVs' outcomes -- the success mode
    does not change the future -- gives

    .. math::

        V_t(S)_i = \mathbb{1}[i \in A]\, PU_i(t)
          + \sum_{W \subseteq A} \prod_{j \in W} P_j \prod_{j \in A \setminus W} (1 - P_j)
            \; V_{t+1}(S \setminus W)_i, \qquad V_{T_t+1} \equiv 0,

    and ``u2d_i = V_1(\{1..N\})_i``; the same with ``PC`` for eq. (14).  A served ``i``
    is pending in the child only if it failed, which the sum handles because
    ``V_{t+1}(S')_i = 0`` for ``i`` not in ``S'``.  The table is memoised on ``(t, S)``;
    at most ``sum_t (2^K)^(t-1)`` sets are reachable from "all pending", and only the at
    most ``K T_t (T_t+1)/2`` UAVs that can ever be served enter the recursion, so the cost
    is one sort per frame plus a term independent of ``N``.

    References
    ----------
    Wu, Zhang, Wu, Song, Section III-B eq. (8) (allocation), Section IV-B eqs. (13)-(14)
    and Table II (transitions); ``DESIGN.md`` §1 "Inner chain", §2 items 4 and 6.

    Examples
    --------
    Two UAVs, one subchannel, one frame: only the better UAV (index 1) is served.

    >>> r = absorption([[0.3, 0.6]], [[0.1, 0.2]], 1)
    >>> r.u2d, r.cellular, r.failed
    (array([0. , 0.6]), array([0. , 0.2]), array([1. , 0.2]))
    >>> absorption([[0.3, 0.6]], [[0.1, 0.2]], 1, method="matrix").u2d
    array([0. , 0.6])
    """
    if method not in _KERNELS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    pu, pc, k = _check_inputs(PU, PC, n_subchannels)
    rank_score = None
    if scores is not None:
        rank_score = _as_real(scores, "scores")
        if rank_score.shape != pu.shape:
            raise ValueError(f"scores must have the shape of PU {pu.shape}, "
                             f"got {rank_score.shape}")
        if not np.all(np.isfinite(rank_score)):
            raise ValueError("scores must be finite")
    u2d, cellular, failed = _KERNELS[method](pu, pc, k, rank_score)
    return Absorption(u2d, cellular, failed, method)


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

    the paper's infinite sum truncated to the ``C`` cycles given.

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
    r = _as_real(rewards, "rewards")
    if r.ndim == 0 or r.shape[-1] == 0:
        raise ValueError(f"rewards must have a non-empty cycle axis (last), got shape {r.shape}")
    if not np.isfinite(r).all():
        raise ValueError(f"rewards must be finite, got {r[~np.isfinite(r)][0]!r}")
    if (isinstance(discount, (bool, np.bool_)) or not isinstance(discount, numbers.Real)
            or not 0.0 <= discount <= 1.0):
        raise ValueError(f"discount must be a real number in [0, 1], got {discount!r}")
    weights = float(discount) ** np.arange(r.shape[-1])
    out = r @ weights
    return out[()] if np.ndim(out) == 0 else out


def cycle(start, end, devices, targets, params=None, method="exact", chain_method="recursion"):
    """Evaluate one cycle: sensing, per-frame mode probabilities, inner chain, reward.

    Each UAV flies at uniform speed from ``start`` to ``end`` over ``T_c = T_s + T_t``
    frames (eq. 9), senses in frames ``1 .. T_s`` (eq. 10) and competes for the ``K``
    subchannels in frames ``T_s+1 .. T_c`` at the interpolated positions (eq. 8), where
    its mode probabilities are those of Proposition 1 (``method``).

    Parameters
    ----------
    start, end : array_like, shape (..., N, 3)
        UAV positions at the end of the previous cycle and of this one [m].
    devices, targets : array_like, shape (..., N, 3)
        Each UAV's device and sensing target on the ground [m]; broadcast with ``start``.
    params : Params, optional
        ``n_subchannels`` is ``K``; ``N`` is the size of the UAV axis and must equal
        ``params.n_uavs`` (a mismatch is a ``ValueError``: it is almost always a bug).
    method : {"exact", "paper"}
        Mode-selection method (see :func:`u2dmarkov.transmission.mode_probabilities`).
    chain_method : {"recursion", "matrix"}
        Inner-chain method (see :func:`absorption`).

    Returns
    -------
    CycleResult

    References
    ----------
    Paper Sections III-IV (eqs. 8-14), V-B (reward); DESIGN.md §1 "Outer chain and reward".

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> dev = [[-350, -150, 0], [200, 100, 0]]
    >>> uav = [[-350, -150, 100], [200, 100, 100]]
    >>> res = cycle(uav, uav, dev, [[50, -200, 0], [200, 100, 0]], Params(n_uavs=2, n_subchannels=1))
    >>> res.reward.shape, bool(res.reward[1] > res.reward[0])
    ((2,), True)
    """
    from ._validate import as_cycle_geometry, as_params
    from .sensing import cycle_positions, ssp_cycle
    from .transmission import MODE_METHODS, mode_probabilities, outage_total

    p = as_params(params)
    if method not in MODE_METHODS:
        raise ValueError(f"method must be one of {MODE_METHODS}, got {method!r}")
    if chain_method not in _KERNELS:
        raise ValueError(f"chain_method must be one of {METHODS}, got {chain_method!r}")
    start, end, devices, targets = as_cycle_geometry(start, end, devices, targets, p)
    n = start.shape[-2]
    ssp = np.asarray(ssp_cycle(start, end, targets, p))
    pos = cycle_positions(start, end, p.t_cycle)[p.t_sense:]          # (T_t, ..., N, 3)
    pu, pc = mode_probabilities(pos, devices[None], p, method)          # (T_t, ..., N)
    score = -np.asarray(outage_total(pos, devices[None], p))            # eq. 8, exactly
    pu, pc, score = (np.moveaxis(a, 0, -2) for a in (pu, pc, score))    # (..., T_t, N)
    batch = pu.shape[:-2]
    u2d, cell, fail = (np.empty(batch + (n,)) for _ in range(3))
    for idx in np.ndindex(*batch):
        res = absorption(pu[idx], pc[idx], p.n_subchannels, chain_method, score[idx])
        u2d[idx], cell[idx], fail[idx] = res.u2d, res.cellular, res.failed
    # absorption accepts PU + PC up to 1 + PROB_SUM_TOL (rounding upstream, where
    # P_ts = 1 - (1 - P^u)(1 - P^c) saturates at 1), so failed = 1 - u2d - cellular may
    # come out a few ulps below 0 (PROB_SUM_TOL's note).  Clip only such rounding-level
    # excursions, bounded by the accepted per-frame excess over T_t frames plus the
    # recursion's own rounding (ROW_SUM_TOL); anything larger is an internal error.
    slack = ROW_SUM_TOL + p.t_trans * PROB_SUM_TOL
    for name, arr in (("u2d", u2d), ("cellular", cell), ("failed", fail)):
        if not (np.all(arr >= -slack) and np.all(arr <= 1.0 + slack)):
            raise FloatingPointError(f"internal error: cycle() {name} left [0, 1] beyond "
                                     f"rounding (min {arr.min()!r}, max {arr.max()!r})")
        np.clip(arr, 0.0, 1.0, out=arr)
    rank = np.argsort(-score, axis=-1, kind="stable")
    return CycleResult(ssp=ssp, u2d=u2d, cellular=cell, failed=fail,
                       reward=ssp * (u2d + cell), pu=pu, pc=pc,
                       positions=np.moveaxis(pos, 0, -3), rank=rank)
