"""The work of a Fig. 9 map, counted before it is done (:func:`map_work`), and its budget
:data:`MAP_MAX_WORK`.

Light by design -- NumPy and ``Params`` only -- so that ``u2dmarkov map`` refuses a map
that would run away in a second, before it loads the chain or touches its output folder;
:func:`u2dmarkov.markov.maps.plane_map` and :func:`~u2dmarkov.markov.maps.line_map` check
the same budget.
"""
from __future__ import annotations

import numpy as np

from .inputs import CHAIN_MAX_WORK
from ..model.params import Params, as_params
from ..util.checks import as_int

__all__ = ["MAP_MAX_WORK", "map_work", "check_map_work", "disc_points"]

#: Budget of a map's work, in element operations (:func:`map_work`): 5e9, about 30-45 s on
#: the shared 2-core machine.  The largest map ``u2dmarkov map`` draws (1001 points per
#: axis, N = 10) needs 3.3e9; the budget refuses before any work what would run for
#: minutes or exhaust the memory: other UAVs by the million (the focal chain ranks every
#: other UAV at every point and frame), long transmission parts, huge grids.
MAP_MAX_WORK = 5_000_000_000
#: Cost model of :func:`map_work` [element operations]: a point's mode probabilities (the
#: link kernel, ~36 us), per frame and other UAV the rank comparisons over the points, per
#: pending set of the focal chain its bookkeeping, per branch one update; a vector
#: operation costs at least as much as ``_MIN_VECTOR`` elements (NumPy's call overhead).
_MODE_COST, _RANK_COST, _MASK_COST, _BRANCH_COST, _MIN_VECTOR = 4000, 4, 20, 2, 1024


def map_work(params, n_points, limit=MAP_MAX_WORK):
    """An upper bound of the work of a hovering map of ``n_points`` points
    (:func:`u2dmarkov.markov.maps.plane_map`, :func:`~u2dmarkov.markov.maps.line_map`)
    [element operations, module constants], counted
    without doing it: the mode probabilities of the points, and the focal chain of
    :func:`u2dmarkov.markov.focal.focal_absorption_kernel` against the ``N - 1`` others
    over ``T_t`` frames, whose pending sets and branches do not depend on the points
    (hovering: the same ranking in every frame).  Counting stops once over ``limit``
    (the result is then some number above it).

    Examples
    --------
    >>> map_work(Params(n_uavs=10), 786_000) < MAP_MAX_WORK < map_work(Params(n_uavs=10 ** 8), 9)
    True
    """
    return _map_work(as_params(params), as_int(n_points, "n_points", 0), limit)[0]


def _map_work(p, g, limit):
    """``(work, branches of the focal chain)`` of :func:`map_work`."""
    vec = max(g, _MIN_VECTOR)
    n_others, frames = p.n_uavs - 1, p.t_trans
    work = g * _MODE_COST + vec * frames * (n_others * _RANK_COST + _MASK_COST)
    if work > limit:
        return work, 0
    masks, branches = _hover_chain_size(n_others, p.n_subchannels, frames,
                                        (limit - work) // vec)
    return work + vec * (masks * _MASK_COST + branches * _BRANCH_COST), branches


def _hover_chain_size(n_others, k, frames, limit):
    """``(pending sets summed over the frames, branches)`` of the focal chain against
    ``n_others`` hovering others (the kernel's own count of branches, before pruning),
    counting until ``masks x _MASK_COST + branches x _BRANCH_COST`` passes ``limit`` or
    the branches pass :data:`~u2dmarkov.markov.inputs.CHAIN_MAX_WORK`.  The others served
    are always the first pending ones in a fixed order, so only the first ``k T_t`` of
    them ever leave: a pending set is a bit mask over those."""
    n_eff = min(n_others, k * frames)
    dist = {(1 << n_eff) - 1}
    masks = branches = 0
    for t in range(frames):
        masks += len(dist)
        if t == frames - 1:
            break
        new = set()
        for mask in dist:
            pend, m = [], mask
            while m and len(pend) < k:
                low = m & -m
                pend.append(low)
                m ^= low
            for alloc in (pend[:k - 1], pend):
                branches += 1 << len(alloc)
                for bits in range(1 << len(alloc)):
                    gone = sum(b for i, b in enumerate(alloc) if bits >> i & 1)
                    new.add(mask & ~gone)
            if masks * _MASK_COST + branches * _BRANCH_COST > limit or \
                    branches > CHAIN_MAX_WORK:
                return masks + 1, branches
        dist = new
    return masks, branches


def check_map_work(params, n_points):
    """``ValueError`` if a hovering map of ``n_points`` points would need more than
    :data:`MAP_MAX_WORK` (:func:`map_work`), or its focal chain more than
    :data:`~u2dmarkov.markov.inputs.CHAIN_MAX_WORK` branches, naming N, K, T_t and the
    points; before any work."""
    p = as_params(params)
    work, branches = _map_work(p, as_int(n_points, "n_points", 0), MAP_MAX_WORK)
    sizes = (f"N - 1 = {p.n_uavs - 1:,} other UAVs (K = {p.n_subchannels}, T_t = "
             f"{p.t_trans})")
    if branches > CHAIN_MAX_WORK:
        raise ValueError(f"the focal chain of a map against {sizes} would visit more than "
                         f"CHAIN_MAX_WORK = {CHAIN_MAX_WORK:,} (frame, pending set, outcome) "
                         f"branches; use fewer UAVs, subchannels or frames")
    if work > MAP_MAX_WORK:
        raise ValueError(f"a map of {n_points:,} points against {sizes} would need more "
                         f"than MAP_MAX_WORK = {MAP_MAX_WORK:.2g} element operations (about "
                         f"30-45 s); use fewer UAVs, frames or grid points")


def disc_points(grid):
    """Points of a ``grid x grid`` grid over ``[-R, R]^2`` that lie in the cell disc (what
    :func:`plane_map` computes)."""
    n = as_int(grid, "grid", 1)
    if n > 4096:                 # pi/4 of the grid: far over any budget already
        return n * n * 785 // 1000
    ax = np.linspace(-1.0, 1.0, n)
    return int((np.hypot(*np.meshgrid(ax, ax)) <= 1.0).sum())
