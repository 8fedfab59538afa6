"""One sense-and-send cycle of all UAVs: the outer chain with the inner chain inside (paper
Sections III-IV, eqs. 8-14; Section V-B, reward).

:func:`cycle` composes the per-cycle link state
(:func:`u2dmarkov.model.link.build_cycle_state`: eq. 9 positions, eq. 10 sensing, the
per-frame mode probabilities and ranking score) with the inner chain
(:mod:`u2dmarkov.markov.inner`) and the reward; :func:`cycle_outcome` is the one place
that turns a cycle's link state into rewards (``cycle()`` and the environment's tables),
the chain's results clipped by :func:`u2dmarkov.markov.inner.clip_rounding`.  :func:`utility` is
the discounted sum of rewards over cycles.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .inner import ALGORITHMS, _absorb
from ..model.link import MODE_METHODS, build_cycle_state
from ..model.params import as_cycle_geometry, as_params
from ..util.checks import as_choice, as_real, as_real_array
from ..util.portable import int_power

__all__ = ["CycleResult", "cycle", "utility", "cycle_outcome", "reward"]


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
    state comes from one pass of the compiled kernel
    (:func:`u2dmarkov.model.link.build_cycle_state`, the arithmetic of
    :func:`u2dmarkov.model.link.cycle_state`); the BS ranks by the outage ``1 - P_ts``
    computed directly.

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
        Inner-chain algorithm (see :func:`~u2dmarkov.markov.inner.absorption`; named
        ``chain_method`` in v0.1.0).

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
    >>> res = cycle(uav, uav, dev, [[50, -200, 0], [200, 100, 0]],
    ...             Params(n_uavs=2, n_subchannels=1))
    >>> res.reward.shape, bool(res.reward[1] > res.reward[0])
    ((2,), True)
    """
    p = as_params(params)
    method = as_choice(method, "method", MODE_METHODS)
    algorithm = as_choice(algorithm, "algorithm", ALGORITHMS)
    start, end, devices, targets = as_cycle_geometry(start, end, devices, targets, p)
    st = build_cycle_state(start, end, devices, targets, p, method)
    pu, pc, score = (np.moveaxis(a, 0, -2) for a in (st.pu, st.pc, st.score))  # (..., T_t, N)
    u2d, cell, fail, reward = cycle_outcome(st.ssp, pu, pc, score, p.n_subchannels,
                                            algorithm)
    return CycleResult(ssp=st.ssp, u2d=u2d, cellular=cell, failed=fail, reward=reward,
                       pu=np.ascontiguousarray(pu), pc=np.ascontiguousarray(pc),
                       positions=np.moveaxis(st.positions, 0, -3),
                       rank=np.argsort(-score, axis=-1, kind="stable"))


def cycle_outcome(ssp, pu, pc, score, k, algorithm="recursion"):
    """Inner chain and reward of a batch of cycles: ``(u2d, cellular, failed, reward)``.

    Validated inputs, no checks: ``ssp`` ``(..., N)``; ``pu``, ``pc``, ``score``
    ``(..., T_t, N)`` (as :class:`~u2dmarkov.model.link.CycleState` holds them, frames
    moved next to the UAV axis); ``k`` the number of subchannels, ``algorithm`` one of
    :data:`~u2dmarkov.markov.inner.ALGORITHMS`.  The one place that turns the per-cycle
    link state into rewards (:func:`cycle` and the environment's tables).
    """
    batch = pu.shape[:-2]
    n = pu.shape[-1]
    u2d, cell, fail = (np.empty(batch + (n,)) for _ in range(3))
    for idx in np.ndindex(*batch):      # each result clipped to [0, 1] (clip_rounding)
        u2d[idx], cell[idx], fail[idx] = _absorb(pu[idx], pc[idx], k, algorithm, score[idx])
    return u2d, cell, fail, reward(ssp, u2d, cell)


def reward(ssp, u2d, cellular):
    r"""The reward of a cycle, :math:`r_i = p_{ss,i} (p^u_{ts,i} + p^c_{ts,i})` (Section V-B).

    Validated inputs, no checks (arrays that broadcast).  The one place this product is
    formed (the cycle, the environment's tables, the maps, the exact optimum); the sum is
    clipped at 1, which it can exceed by an ulp although each term is at most 1.
    """
    return ssp * np.minimum(u2d + cellular, 1.0)
