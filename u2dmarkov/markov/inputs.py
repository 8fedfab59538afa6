"""What the inner chain accepts: validation of its per-frame inputs (``PU``, ``PC``, ``K``,
the ranking scores, the work budget) and the rounding slack :data:`PROB_SUM_TOL`.

Shared by every algorithm of the chain (:mod:`u2dmarkov.markov.inner`,
:mod:`u2dmarkov.markov.matrix`, :mod:`u2dmarkov.markov.focal`) and by the Monte Carlo
(:mod:`u2dmarkov.markov.simulate`), so that all refuse the same inputs with the same
messages.
"""
from __future__ import annotations

import operator

import numpy as np

from ..util.checks import as_int, as_probability, as_real_array

__all__ = ["PROB_SUM_TOL", "CHAIN_MAX_WORK"]

#: Work budget of the recursion (:mod:`u2dmarkov.markov.inner`, which exports it) and of :func:`u2dmarkov.markov.focal.focal_absorption`:
#: the number of (frame, pending set, outcome) branches they may visit.  The reachable
#: pending sets grow like ``2^(K t)`` with the frame ``t`` until they fill the ``2^m``
#: subsets of the ``m`` UAVs that can be served, so long transmission parts with many
#: candidates run away
#: (v0.1.0: T_t = 15, N = 20, K = 2 took 9 s and 660 MB; larger never ended).  At
#: ~1-2 us a branch the budget is spent in well under a second, then a ``ValueError``
#: names it and the alternatives; ``max_work=`` raises it for one call.
CHAIN_MAX_WORK = 250_000

#: Slack allowed on ``PU + PC <= 1``.  Upstream, ``PU + PC = P_ts`` holds to rounding
#: and ``P_ts = 1 - (1 - P^u)(1 - P^c) <= 1``, so ``PU + PC`` can exceed 1 by a couple
#: of ulps of 1 through rounding alone.  Four machine epsilons (~8.9e-16) admit that
#: and nothing a real modelling error would produce.  Accepted values are used as
#: given (nothing is clipped), so a "stay" probability ``1 - PU - PC`` may be as low
#: as ``-PROB_SUM_TOL`` and ``failed`` as low as ``-T_t * PROB_SUM_TOL``.
PROB_SUM_TOL = 4.0 * np.finfo(float).eps

#: Below this many entries (``T_t * N``) validation and the
#: recursion's set-up run on Python floats:
#: for the paper's size NumPy's per-call overhead costs more than the arithmetic.
_SMALL = 256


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
