"""One UAV's lattice and its moves (paper Section V-A, eq. 15): the action order, the
availability rule and the points a UAV can reach.

Each UAV ``i`` moves on its own lattice of pitch ``Delta = params.delta`` centred at its
start ``x_i^(1)``.  Action ``a`` in ``0..26`` is the move ``ACTIONS[a] * Delta`` with
``ACTIONS = list(itertools.product((-1, 0, 1), repeat=3))`` over ``(dx, dy, dz)``, i.e.
``a = 9 (dx + 1) + 3 (dy + 1) + (dz + 1)`` (:func:`action_of`); ``HOVER = 13`` is the zero
move.  A move is *available* iff its destination lies in the cell disc
(``hypot(x, y) <= cell_radius``) and in the altitude band ``[h_min, h_max]``, both up to
``BOUNDARY_TOL`` (:func:`available`).  :class:`Lattice` holds a UAV's points and, per point
and action, the point reached (``-1`` where unavailable).

The per-move link quantities cached over a lattice live in :mod:`u2dmarkov.game.tables`;
the environment over all UAVs' lattices in :mod:`u2dmarkov.game.env`.

References
----------
Wu, Zhang, Wu, Song, Section V-A (lattice model, eq. 15); docs/model.md, "Lattice MDP".
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.params import as_params
from ..model.topology import LATTICE_MOVES
from ..util.checks import as_positions

__all__ = ["ACTIONS", "N_ACTIONS", "HOVER", "BOUNDARY_TOL", "LATTICE_MAX_POINTS", "Lattice",
           "available", "action_of", "availability_mask"]

#: The 27 unit moves ``(dx, dy, dz)``, in action order (see the module docstring): the
#: package's one move table, :data:`u2dmarkov.model.topology.LATTICE_MOVES`.
ACTIONS = LATTICE_MOVES
#: Number of actions.
N_ACTIONS = 27
#: Index of the zero move (hover).
HOVER = 13
#: Slack [m] of the disc and altitude constraints.  Lattice coordinates are
#: ``start + k Delta`` in floating point, so a point exactly on the boundary (e.g. a height
#: of ``h_start + 2 Delta = h_max``) may land an ulp outside; 1e-9 m admits that rounding
#: and no real lattice point (they are >= Delta apart).
BOUNDARY_TOL = 1e-9
#: Largest lattice box (points before the disc/band cut) a UAV's lattice may span.
LATTICE_MAX_POINTS = 50_000_000


def action_of(step) -> int:
    """The action of the unit move ``step = (dx, dy, dz)``, each in ``{-1, 0, 1}``:
    ``9 (dx + 1) + 3 (dy + 1) + (dz + 1)`` (validated inputs, no checks).

    Examples
    --------
    >>> action_of((0, 0, 0)) == HOVER, action_of((1, -1, 0)), ACTIONS[19].tolist()
    (True, 19, [1, -1, 0])
    """
    return int(9 * (step[0] + 1) + 3 * (step[1] + 1) + (step[2] + 1))


@dataclass(frozen=True)
class Lattice:
    """One UAV's lattice: the points inside the disc and the altitude band, and its moves.

    Attributes
    ----------
    origin : ndarray, shape (3,)
        The UAV's start position, lattice offset ``(0, 0, 0)`` [m].
    delta : float
        Pitch [m].
    offsets : ndarray of int, shape (n, 3)
        Integer offsets ``k`` of the points, ``point = origin + k * delta``; sorted
        lexicographically.
    points : ndarray, shape (n, 3)
        Coordinates [m].
    next_index : ndarray of int, shape (n, 27)
        Index of the point reached by each action, ``-1`` where unavailable.
    start_index : int
        Index of ``origin``.
    """

    origin: np.ndarray
    delta: float
    offsets: np.ndarray
    points: np.ndarray
    next_index: np.ndarray
    start_index: int
    _grid: np.ndarray   # dense offset -> index map (-1 outside), shifted by _lo
    _lo: np.ndarray

    @property
    def n_points(self) -> int:
        """Number of lattice points."""
        return int(self.points.shape[0])

    @property
    def mask(self) -> np.ndarray:
        """Available actions per point, bool ``(n, 27)``."""
        return self.next_index >= 0

    @classmethod
    def build(cls, origin, params) -> "Lattice":
        """The lattice of a UAV starting at ``origin`` [m] under ``params``.

        Examples
        --------
        >>> from u2dmarkov import Params
        >>> lat = Lattice.build([0.0, 0.0, 100.0], Params(cell_radius=40.0))
        >>> lat.n_points, int(lat.mask[lat.start_index].sum())   # 3 x 3 x 5 points, all 27
        (45, 27)
        """
        p = as_params(params)
        origin = as_positions(origin, "origin").reshape(3)
        d = float(p.delta)
        r = float(p.cell_radius)
        nxy = int(np.ceil((r + abs(origin[0]) + abs(origin[1])) / d)) + 1
        kz_lo = int(np.floor((p.h_min - origin[2]) / d)) - 1
        kz_hi = int(np.ceil((p.h_max - origin[2]) / d)) + 1
        box = (2 * nxy + 1) ** 2 * (kz_hi - kz_lo + 1)
        if box > LATTICE_MAX_POINTS:
            raise ValueError(f"the lattice of pitch delta = {d} m over a cell of radius {r} m "
                             f"would span {box:,} candidate points, over LATTICE_MAX_POINTS = "
                             f"{LATTICE_MAX_POINTS:,}; use a coarser delta or a smaller cell")
        kx = np.arange(-nxy, nxy + 1)
        kz = np.arange(kz_lo, kz_hi + 1)
        off = np.stack(np.meshgrid(kx, kx, kz, indexing="ij"), axis=-1).reshape(-1, 3)
        pts = origin + off * d
        inside = available(pts, p)
        off, pts = off[inside], pts[inside]
        lo = off.min(axis=0) - 1
        shape = tuple(off.max(axis=0) - lo + 2)
        grid = np.full(shape, -1, dtype=np.int64)
        grid[tuple((off - lo).T)] = np.arange(off.shape[0])
        nb = off[:, None, :] + ACTIONS[None, :, :] - lo          # (n, 27, 3), in the grid
        nxt = grid[nb[..., 0], nb[..., 1], nb[..., 2]]
        start = grid[tuple(-lo)]
        if start < 0:
            raise ValueError(f"the start {origin.tolist()} is outside the cell disc of radius "
                             f"{r} m or the altitude band [{p.h_min}, {p.h_max}] m")
        for a in (origin, off, pts, nxt, grid, lo):
            a.setflags(write=False)
        return cls(origin, d, off, pts, nxt, int(start), grid, lo)

    def index_of(self, positions) -> np.ndarray:
        """Lattice indices of ``positions`` ``(..., 3)`` [m]; ``-1`` for points off the lattice.

        A position is on the lattice if it is within ``1e-6 * delta`` of a lattice point.
        """
        x = np.asarray(positions, dtype=float)
        k = (x - self.origin) / self.delta
        kr = np.rint(k)
        on = np.all(np.abs(k - kr) <= 1e-6, axis=-1)
        g = kr.astype(np.int64) - self._lo
        ok = on & np.all((g >= 0) & (g < np.array(self._grid.shape)), axis=-1)
        g = np.where(ok[..., None], g, 0)
        idx = self._grid[g[..., 0], g[..., 1], g[..., 2]]
        return np.where(ok, idx, -1)


def available(points, params) -> np.ndarray:
    """The availability rule: bool ``(...)``, whether each of ``points`` ``(..., 3)`` [m] is in
    the cell disc and in the altitude band, up to ``BOUNDARY_TOL``.

    ``params`` must be a :class:`~u2dmarkov.model.params.Params` (validated inputs, no
    checks).

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> p = Params(cell_radius=100.0)                      # altitudes 50..150 m
    >>> available(np.array([[100.0, 0.0, 150.0], [100.0, 1.0, 100.0], [0.0, 0.0, 40.0]]), p)
    array([ True, False, False])
    """
    pts, p = points, params
    h = pts[..., 2]
    return ((np.hypot(pts[..., 0], pts[..., 1]) <= p.cell_radius + BOUNDARY_TOL)
            & (h >= p.h_min - BOUNDARY_TOL) & (h <= p.h_max + BOUNDARY_TOL))


def availability_mask(lattice) -> np.ndarray:
    """A lattice's availability mask as read-only ``int8`` 0/1 ``(n, 27)`` (the convention
    of ``Discrete.sample(mask=...)``, what the env's ``infos[agent]["action_mask"]`` rows
    are)."""
    m = (lattice.next_index >= 0).astype(np.int8)
    m.setflags(write=False)
    return m
