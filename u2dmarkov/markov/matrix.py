"""The inner chain as explicit ``3^N x 3^N`` transition matrices (Table II with eq. 8): the
reference algorithm for small ``N`` (``algorithm="matrix"`` of
:func:`u2dmarkov.markov.inner.absorption`), and readable listings of the matrices.

To print the paper's example (N = 3, K = 1, T_t = 2) with readable state labels::

    from u2dmarkov.markov.matrix import inner_transition_matrices, state_labels, format_matrix
    mats = inner_transition_matrices(PU, PC, 1)      # PU, PC of shape (2, 3)
    print(format_matrix(mats[0], state_labels(3)))   # or matrix_dataframe(mats[0], ...)
"""
from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from .inputs import _check_inputs
from ..util.checks import as_int

__all__ = ["inner_transition_matrices", "state_labels", "format_matrix", "matrix_dataframe",
           "matrix_nbytes", "ROW_SUM_TOL", "MATRIX_MAX_UAVS", "MATRIX_MAX_BYTES"]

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
    over UAVs of Table II's factors, where a pending UAV that
    :func:`~u2dmarkov.markov.inner.allocate` does not serve stays 0 w.p. 1 (docs/errata.md,
    erratum 6).  States are ordered as in :func:`state_labels` (base 3, UAV 1 most
    significant).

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
        of storage (:func:`matrix_nbytes`); ``algorithm="recursion"`` of
        :func:`~u2dmarkov.markov.inner.absorption` has no such limit (beyond its work
        budget).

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
