"""The per-move tables of the lattice MDP: each UAV's mode probabilities ``PU, PC`` at the
transmission frames, the BS's ranking score and the sensing probability ``p_ss`` of every
``(lattice point, action)``, filled lazily by the per-cycle builder.

A UAV's per-move quantities depend only on its own ``(start, move)`` (its device and target
are fixed), and not on ``K`` or ``rho``, so they are kept in dense per-UAV tables
(:class:`MoveTable`) indexed by ``(lattice index, action)``.  :class:`MoveTables` holds
those of all UAVs in one index space (UAV ``i``'s points from ``base[i]``) and fills the
unknown entries of a batch of moves in one call of
:func:`u2dmarkov.model.link.build_cycle_state`, in chunks of ``FILL_CHUNK`` moves.

A fill evaluates each distinct position once: frame ``t`` of the move ``a`` from the
lattice offset ``k`` is the point ``origin + (T_c k + t a) Delta / T_c``, so the integer
vector ``T_c k + t a`` names it (the last frame of every move into a point is that point:
142 727 of the 285 454 evaluations of a precompute at the paper's sizes are shared).

The tables cost ``n_points * 27 * (3 T_t + 1) * 8`` bytes per UAV (9.5 MB at the paper's
sizes, :meth:`MoveTable.nbytes`); :class:`u2dmarkov.game.env.LatticeEnv` refuses an env
whose tables would exceed its budget.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..model.link import build_cycle_state
from .lattice import ACTIONS, HOVER, N_ACTIONS

__all__ = ["FILL_CHUNK", "MoveTable", "MoveTables"]

#: Moves per fill call (bounds the temporaries; the kernel's cost per point is flat).
FILL_CHUNK = 200_000


class MoveTable:
    """Dense cache of one UAV's ``PU, PC`` (transmission frames), ranking score and ``p_ss``
    per move: arrays ``pu, pc, score`` ``(n, 27, T_t)``, ``ssp`` ``(n, 27)`` and the bool
    ``known`` ``(n, 27)`` of the entries filled."""

    @staticmethod
    def nbytes(n_points, t_trans):
        """Bytes of one UAV's tables: three ``(n, 27, T_t)`` and one ``(n, 27)`` float64
        arrays and the ``(n, 27)`` bool mask."""
        return n_points * N_ACTIONS * (8 * (3 * t_trans + 1) + 1)

    def __init__(self, n_points, t_trans):
        # separate arrays (2.7 MB each at the paper's sizes): NumPy asks for transparent
        # huge pages from 4 MB on, and then the first write into each 2 MB of a table
        # zeroes all of it -- measured 1.6x slower cold env steps than with small pages
        self.pu = np.zeros((n_points, N_ACTIONS, t_trans))
        self.pc = np.zeros((n_points, N_ACTIONS, t_trans))
        self.score = np.zeros((n_points, N_ACTIONS, t_trans))  # eq.-8 rank: -(1 - P_ts)
        self.ssp = np.zeros((n_points, N_ACTIONS))
        self.known = np.zeros((n_points, N_ACTIONS), dtype=bool)


class MoveTables(Sequence):
    """The :class:`MoveTable` of every UAV of a topology (``tables[i]``: UAV ``i``'s) and
    their fill, all lattices in one index space.

    Parameters
    ----------
    lattices : list of Lattice
        One per UAV.
    topology : Topology
        Its devices and targets ``(N, 3)`` [m].
    params : Params
    method : str
        Mode-selection method of the link state.

    Validated inputs, no checks (the env validates them).

    Attributes
    ----------
    base : ndarray of int, shape (N + 1,)
        UAV ``i``'s points are ``base[i] .. base[i + 1] - 1`` of the index space.
    points, offsets : ndarray, shape (base[-1], 3)
        Coordinates [m] and lattice offsets of every UAV's points.
    next : ndarray of int, shape (base[-1], 27)
        The point reached by each action, in the index space, ``-1`` where unavailable.
    """

    def __init__(self, lattices, topology, params, method):
        self.params = params
        self.method = method
        self.devices = topology.devices
        self.targets = topology.targets
        self._tables = [MoveTable(lat.n_points, params.t_trans) for lat in lattices]
        self.base = np.cumsum([0] + [lat.n_points for lat in lattices])
        self.points = np.concatenate([lat.points for lat in lattices])
        self.offsets = np.concatenate([lat.offsets for lat in lattices])
        self.next = np.concatenate([np.where(lat.next_index >= 0, lat.next_index + b, -1)
                                    for lat, b in zip(lattices, self.base)])

    def __getitem__(self, i) -> MoveTable:
        return self._tables[i]

    def __len__(self) -> int:
        return len(self._tables)

    def fill(self, requests, stats=None, distinct=False):
        """Compute the unknown entries among ``requests = [(uav, indices, actions), ...]``
        in chunks of at most ``FILL_CHUNK`` moves; return how many were computed.

        ``stats``: a dict whose ``"move_hits"`` and ``"move_misses"`` are incremented, or
        ``None``; ``distinct``: no request repeats an entry.
        """
        todo, size, computed = [], 0, 0
        for i, idx, act in requests:
            tab = self._tables[i]
            miss = ~tab.known[idx, act]
            n_miss = int(np.count_nonzero(miss))
            if stats is not None:
                stats["move_misses"] += n_miss
                stats["move_hits"] += int(miss.size) - n_miss
            if n_miss == 0:
                continue
            ix, ac = idx[miss], act[miss]
            if n_miss > 1 and not distinct:     # a request may repeat an entry: once each
                key = np.unique(ix * N_ACTIONS + ac)
                ix, ac = key // N_ACTIONS, key % N_ACTIONS
            computed += ix.size
            for lo in range(0, ix.size, FILL_CHUNK):
                todo.append((i, ix[lo:lo + FILL_CHUNK], ac[lo:lo + FILL_CHUNK]))
                size += todo[-1][1].size
                if size >= FILL_CHUNK:
                    self._fill_block(todo)
                    todo, size = [], 0
        if todo:
            self._fill_block(todo)
        return computed

    def _fill_block(self, groups):
        """Fill the table entries of ``groups = [(uav, indices, actions), ...]`` (distinct
        moves, each UAV's contiguous)."""
        p = self.params
        cut = np.cumsum([0] + [ix.size for _, ix, _ in groups])
        uav = np.repeat([i for i, _, _ in groups], np.diff(cut))
        g = self.base[uav] + np.concatenate([ix for _, ix, _ in groups])   # global points
        act = np.concatenate([ac for _, _, ac in groups])
        end = self.next[g, act]
        starts, ends = self.points[g], self.points[end]
        distinct = _distinct_positions(uav, end, self.offsets[g], act, int(self.base[-1]), p)
        state = build_cycle_state(starts, ends, self.devices[uav], self.targets[uav], p,
                                  self.method, distinct=distinct)
        ssp = state.ssp
        pu, pc, score = state.pu.T, state.pc.T, state.score.T     # (M, T_t)
        for (i, ix, ac), lo, hi in zip(groups, cut[:-1], cut[1:]):
            tab = self._tables[i]
            tab.pu[ix, ac] = pu[lo:hi]
            tab.pc[ix, ac] = pc[lo:hi]
            tab.score[ix, ac] = score[lo:hi]
            tab.ssp[ix, ac] = ssp[lo:hi]
            tab.known[ix, ac] = True


def _distinct_positions(uav, end, off, act, n_all, p):
    """Distinct transmission-frame positions of a batch of moves.

    Frame ``t`` of the move ``a`` (unit steps) from the lattice offset ``k`` is the point
    ``origin + (T_c k + t a) Delta / T_c``: the integers ``(uav, T_c k + t a)`` name it.
    The last frame is the end lattice point, shared by every move into it, and every frame
    of a hover (``a = 0``) is that point too; those are matched through the lattice index.
    Points of the other frames are matched by their integer names (a sort) only where they
    can coincide: across two or more such frames, or at ``t = T_c / 2`` (within one frame
    ``T_c (k - k') = t (a' - a)`` needs ``t (a' - a) = 0 mod T_c`` with ``|a' - a| <= 2``).
    At the paper's sizes (``T_t = 2``) nothing but the end points is matched.

    ``uav``, ``end`` (the end point in the index space of all ``n_all`` lattice points),
    ``off`` (the start's lattice offset) and ``act`` per move.  Returns ``(first,
    inverse)`` over the ``(T_t, M)`` frame-major flattening: the index of one
    representative per distinct point and, per entry, its representative's position in
    ``first``.
    """
    m = uav.size
    t_c = p.t_cycle
    if 16 * m < n_all:                           # few moves: sort them
        _, slot, end_inverse = np.unique(end, return_index=True, return_inverse=True)
        n_end = slot.size
    else:                                        # many: through an array over the points
        where = np.full(n_all, -1, dtype=np.int64)
        where[end] = np.arange(m)                # any occurrence represents the point
        reps = np.flatnonzero(where >= 0)
        rank = np.empty(n_all, dtype=np.int64)
        rank[reps] = np.arange(reps.size)
        slot, end_inverse, n_end = where[reps], rank[end], reps.size
    first = [(p.t_trans - 1) * m + slot]         # representatives: the end points first
    inverse = np.empty((p.t_trans, m), dtype=np.int64)
    inverse[-1] = end_inverse
    frames = np.arange(p.t_sense + 1, t_c)                      # the other frames
    if frames.size == 0:
        return first[0], inverse.reshape(-1)
    hover = act == HOVER
    moving = np.flatnonzero(~hover)
    inverse[:-1, hover] = end_inverse[hover]
    if frames.size == 1 and 2 * frames[0] != t_c:               # unique to its move
        first.append(moving)
        inverse[0, moving] = n_end + np.arange(moving.size)
        return np.concatenate(first), inverse.reshape(-1)
    key = (t_c * off[None, moving] + frames[:, None, None] * ACTIONS[act[moving]][None])
    span = int(np.abs(key).max(initial=0)) + 1
    base = 2 * span + 1
    who = np.broadcast_to(uav[moving][None, :, None], key.shape[:2] + (1,))
    if (int(uav.max(initial=0)) + 1) * base ** 3 < 2 ** 62:      # one int64 name
        code = ((who[..., 0] * base + (key[..., 0] + span)) * base
                + (key[..., 1] + span)) * base + (key[..., 2] + span)
        _, f, inv = np.unique(code.reshape(-1), return_index=True, return_inverse=True)
    else:                                                         # rows of integers
        _, f, inv = np.unique(np.concatenate([who, key], axis=-1).reshape(-1, 4), axis=0,
                              return_index=True, return_inverse=True)
    rows, cols = np.divmod(f, moving.size)
    first.append(rows * m + moving[cols])
    inverse[:-1, moving] = n_end + inv.reshape(frames.size, moving.size)
    return np.concatenate(first), inverse.reshape(-1)
