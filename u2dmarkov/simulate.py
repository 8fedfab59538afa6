"""Monte Carlo checks of the sense-and-send protocol.

:func:`simulate_chain` simulates the transmission part frame by frame from the per-frame
``PU`` / ``PC`` alone -- the protocol the inner chain describes (``DESIGN.md`` §1
"Subchannel allocation", "Inner chain") -- without using any of the chain's algebra, so
it is an independent check of :func:`u2dmarkov.chain.absorption`.  All randomness comes
from the ``numpy.random.Generator`` passed in.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .chain import _allocate, _check_inputs, _check_int

__all__ = ["ChainEstimate", "simulate_chain"]

#: Runs are simulated in chunks of about this many (run, UAV) cells to bound memory;
#: the chunking depends only on ``(n_runs, N)``, so a seed still fixes the result.
_CHUNK_CELLS = 1 << 21


@dataclass(frozen=True)
class ChainEstimate:
    """Monte Carlo frequencies of the inner chain's end states, per UAV.

    Attributes
    ----------
    u2d, cellular, failed : ndarray, shape (N,)
        Fraction of runs in which UAV ``i`` ended in state 1, 2, 0.
    u2d_se, cellular_se, failed_se : ndarray, shape (N,)
        Their standard errors ``sqrt(p (1 - p) / n_runs)`` (binomial, plug-in ``p``).
    n_runs : int
    """

    u2d: np.ndarray
    cellular: np.ndarray
    failed: np.ndarray
    u2d_se: np.ndarray
    cellular_se: np.ndarray
    failed_se: np.ndarray
    n_runs: int

    def __post_init__(self):
        for name in ("u2d", "cellular", "failed", "u2d_se", "cellular_se", "failed_se"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)


def simulate_chain(PU, PC, n_subchannels, n_runs, rng):
    """Simulate the transmission part ``n_runs`` times; per-UAV end-state frequencies.

    Each frame: the pending UAVs are ranked by ``PU + PC`` and the best
    ``min(K, #pending)`` served (ties to the lower index, :func:`u2dmarkov.chain.allocate`);
    a served UAV draws one uniform ``u`` and succeeds in U2D mode if ``u < PU``, in
    cellular mode if ``PU <= u < PU + PC``; successful UAVs leave.  Vectorised over runs.

    Parameters
    ----------
    PU, PC : array_like, shape (T_t, N)
        As for :func:`u2dmarkov.chain.absorption` (same validation).
    n_subchannels : int
        ``K >= 1``.
    n_runs : int
        Number of independent runs, ``>= 1``.
    rng : numpy.random.Generator
        The only source of randomness; the same seed gives the same result.

    Returns
    -------
    ChainEstimate

    Examples
    --------
    >>> est = simulate_chain([[0.3, 0.6]], [[0.1, 0.2]], 1, 1000, np.random.default_rng(1))
    >>> est.u2d[0], est.cellular[0], est.failed[0]   # UAV 0 is never served
    (np.float64(0.0), np.float64(0.0), np.float64(1.0))
    >>> bool(abs(est.u2d[1] - 0.6) < 5 * est.u2d_se[1])
    True
    """
    pu, pc, k = _check_inputs(PU, PC, n_subchannels)
    n_runs = _check_int(n_runs, "n_runs")
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator (e.g. "
                        f"np.random.default_rng(seed)), got {type(rng).__name__}")
    n = pu.shape[1]
    chunk = max(1, _CHUNK_CELLS // n)
    counts = np.zeros((3, n), dtype=np.int64)
    for start in range(0, n_runs, chunk):
        state = _simulate_runs(pu, pc, k, min(chunk, n_runs - start), rng)
        for s in range(3):
            counts[s] += np.count_nonzero(state == s, axis=0)
    freq = counts / n_runs
    se = np.sqrt(freq * (1.0 - freq) / n_runs)
    return ChainEstimate(u2d=freq[1], cellular=freq[2], failed=freq[0],
                         u2d_se=se[1], cellular_se=se[2], failed_se=se[0], n_runs=n_runs)


def _simulate_runs(pu, pc, k, n_runs, rng):
    """End states ``(n_runs, N)`` (int8 in {0, 1, 2}) of ``n_runs`` runs."""
    t_t, n = pu.shape
    state = np.zeros((n_runs, n), dtype=np.int8)
    score = pu + pc
    for t in range(t_t):
        pending = state == 0
        served = _allocate(score[t], pending, k)
        u = rng.random((n_runs, n))
        to_u2d = served & (u < pu[t])
        to_cell = served & ~to_u2d & (u < score[t])
        state[to_u2d] = 1
        state[to_cell] = 2
    return state
