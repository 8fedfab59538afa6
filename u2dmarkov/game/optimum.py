"""The exact optimum of one UAV with the others' trajectories fixed (paper problem (15) for
one UAV; docs/decisions.md, docs/references.md).

* **Reward tables.**  With the others' moves of a cycle fixed, :func:`reward_table` gives
  UAV ``i``'s own reward for every lattice point and move, :func:`team_reward_table` the sum
  of *all* UAVs' rewards (its moves change the others' service through the allocation
  ranking).  Both come from :func:`u2dmarkov.markov.focal.focal_success` on the env's cached
  per-move tables (nothing is gathered or copied): the chain depends on the focal UAV only
  through its rank class and its success probability per frame, so a table costs a few
  dozen inner-chain runs and one compiled pass over the UAV's moves.
* **Single-UAV optimum** (:func:`solve_uav`): UAV ``i`` maximises *its own* discounted
  return while the others follow fixed trajectories (or hover).  With ``horizon=None`` the
  infinite-horizon problem is solved by value iteration, stopped when the sup-norm change of
  the value function is below ``VI_TOL * (1 - rho)``, which bounds the error of the values by
  ``VI_TOL * rho`` (standard contraction bound ``||V_k - V*|| <= rho/(1-rho) ||V_k - V_{k-1}||``);
  the greedy policy is then rolled out over ``C`` cycles.  With ``horizon=H`` the ``H``-cycle
  discounted problem is solved exactly by backward induction (its value is the largest
  ``H``-cycle utility any move sequence achieves, the right upper bound for learners
  evaluated over ``C = H`` cycles).
* Ties between moves go to the lowest action index everywhere (a compiled Bellman sweep,
  :func:`backward_induction`).
"""
from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..markov.cycle import reward, utility
from ..markov.inner import clip_rounding
from ..markov.focal import (FocalBudgetError, focal_absorption_kernel, focal_classes,
                            focal_interp_one)
from .env import as_lattice_env
from .lattice import N_ACTIONS
from ..util.checks import as_int, as_real, as_real_array
from ..util.jit import JIT_OPTIONS

__all__ = ["VI_TOL", "reward_table", "team_reward_table", "backward_induction",
           "UAVOptimum", "solve_uav"]

#: Value-iteration tolerance: stop when ``max |V_k - V_{k-1}| < VI_TOL * (1 - rho)``, so the
#: values are within ``VI_TOL * rho`` of the optimum (rewards are probabilities, values are
#: at most ``1 / (1 - rho)``); 1e-10 is far below any difference a figure or verdict reads.
VI_TOL = 1e-10


# --------------------------------------------------------------------------- tables
@dataclass(frozen=True)
class _Team:
    """Every UAV's per-move quantities in one cycle: ``pu, pc, score`` ``(T_t, N)``, ``ssp``
    ``(N,)`` (the focal UAV's column is ignored by the tables)."""

    pu: np.ndarray
    pc: np.ndarray
    score: np.ndarray
    ssp: np.ndarray


def _team_state(env, s0, s1, uavs=None, base=None):
    """:class:`_Team` of the joint move from lattice indices ``s0`` to ``s1`` (``(N,)``, one
    move apart); only the columns ``uavs`` are gathered (the rest copied from ``base``)."""
    n, t_t = env.n_uavs, env.params.t_trans
    acts = env.actions_between(s0, s1, "others_end")
    if base is None:
        pu, pc, sc, ssp = np.zeros((t_t, n)), np.zeros((t_t, n)), np.zeros((t_t, n)), \
            np.zeros(n)
    else:
        pu, pc, sc, ssp = base.pu.copy(), base.pc.copy(), base.score.copy(), base.ssp.copy()
    for j in range(n) if uavs is None else uavs:
        u, c, s = env.move_probabilities(j, [s0[j]], [acts[j]])
        pu[:, j], pc[:, j], ssp[j] = u[0], c[0], s[0]
        sc[:, j] = env.move_scores(j, [s0[j]], [acts[j]])[0]
    return _Team(pu, pc, sc, ssp)


#: The env move tables known to be filled for every available move (filled entries never
#: change; a new topology brings new table objects).
_FILLED = weakref.WeakSet()


def _move_arrays(env, i):
    """UAV ``i``'s per-move tables, filled, as flat views ``(P * 27, T_t)`` (``pu, pc,
    score``) and ``(P * 27,)`` (``ssp``), and the flat ``next_index``."""
    tab, t_t = env._tables[i], env.params.t_trans
    if tab not in _FILLED:
        env.precompute(i)
        _FILLED.add(tab)
    return (tab.pu.reshape(-1, t_t), tab.pc.reshape(-1, t_t), tab.score.reshape(-1, t_t),
            tab.ssp.reshape(-1), env.lattice(i).next_index.reshape(-1))


@njit(**JIT_OPTIONS)
def _table_pass(fu, fc, rows, codes, slot, val_f, val_g, ssp, beta):
    """``(rows.size, 27)`` table of ``ssp f + beta g`` of the moves from the points ``rows``
    (:func:`u2dmarkov.markov.focal.focal_interp_one`), ``-inf`` where the code is ``-1``
    (unavailable)."""
    out = np.empty((rows.size, N_ACTIONS))
    w = np.empty(val_f.shape[1])
    for r in range(rows.size):
        for a in range(N_ACTIONS):
            o = r * N_ACTIONS + a
            if codes[o] < 0:
                out[r, a] = -np.inf
                continue
            q = rows[r] * N_ACTIONS + a
            f, g = focal_interp_one(fu, fc, q, slot[codes[o]], val_f, val_g, w)
            out[r, a] = ssp[q] * f + beta * g
    return out


def _focal_table(env, i, team, beta, rows=None):
    """Table of ``p_ss,i s_i + beta sum_{j != i} p_ss,j s_j`` over UAV ``i``'s moves from
    the points ``rows`` (``s`` the inner chain's success), ``(len(rows), 27)``, ``-inf``
    where unavailable; ``rows=None``: all points.  ``beta = 0``: its own reward;
    ``beta = 1``: the team's."""
    pu, pc, sc, ssp, nxt = _move_arrays(env, i)
    rows = np.arange(env.lattice(i).n_points, dtype=np.int64) if rows is None else rows
    k = env.params.n_subchannels
    try:
        classes = focal_classes(sc, rows, N_ACTIONS, nxt, team.pu, team.pc, team.score, k, i,
                                team.ssp)
    except FocalBudgetError:
        if beta != 0.0:
            raise
        # long transmission parts: the focal UAV's own success by the pending-set pass
        sel = (rows[:, None] * N_ACTIONS + np.arange(N_ACTIONS)).reshape(-1)
        ok = nxt[sel] >= 0
        u2d, cell = focal_absorption_kernel(pu[sel[ok]], pc[sel[ok]], team.pu, team.pc,
                                            sc[sel[ok]], team.score, k, i)
        clip_rounding(env.params.t_trans, u2d, cell)
        out = np.full(sel.size, -np.inf)
        out[ok] = reward(ssp[sel[ok]], u2d, cell)
        return out.reshape(-1, N_ACTIONS)
    return _table_pass(pu, pc, rows, *classes, ssp, float(beta))


def _cycle_indices(env, uav, others_start, others_end):
    i = env._uav(uav)
    n = env.n_uavs
    s0 = np.array(np.asarray(others_start, dtype=np.int64).reshape(n))
    s1 = np.array(np.asarray(others_end, dtype=np.int64).reshape(n))
    s0[i] = s1[i] = env.lattice(i).start_index
    return i, s0, s1


def reward_table(env, uav, others_start, others_end):
    """Cycle rewards of UAV ``uav`` for every lattice point and move, others moving fixed.

    Parameters
    ----------
    env : LatticeEnv
    uav : int
    others_start, others_end : array_like of int, shape (N,)
        Lattice indices of every UAV at the start and end of the cycle (entry ``uav`` is
        ignored); each other UAV's move must be available.

    Returns
    -------
    ndarray, shape (n_points, 27)
        ``R[p, a] = p_ss (p^u_ts + p^c_ts)`` of UAV ``uav`` moving by action ``a`` from point
        ``p``, ``-inf`` where the move is unavailable; the focal UAV's inner chain is
        :func:`u2dmarkov.markov.focal.focal_success` (equal to ``cycle()``'s reward to
        rounding).  Fills the env's move tables of UAV ``uav`` (the first call per UAV
        costs ``~n_points * 27 * T_t`` mode-probability evaluations); the others' ``PU, PC``
        come from the cache once.

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> from u2dmarkov.game.env import LatticeEnv
    >>> from u2dmarkov.game.lattice import HOVER
    >>> env = LatticeEnv.random(Params(n_uavs=2, n_subchannels=1, cell_radius=60.0), seed=1)
    >>> idx = [lat.start_index for lat in env.lattices]
    >>> tab = reward_table(env, 0, idx, idx)
    >>> start = env.topology.starts
    >>> bool(np.isclose(tab[idx[0], HOVER], env.cycle_reward(start, start)[0]))
    True
    """
    as_lattice_env(env)
    i, s0, s1 = _cycle_indices(env, uav, others_start, others_end)
    return _focal_table(env, i, _team_state(env, s0, s1), 0.0)


def team_reward_table(env, uav, others_start, others_end):
    """The team's cycle reward ``sum_j r_j`` for every lattice point and move of UAV ``uav``,
    the others moving fixed.

    UAV ``uav``'s move changes the others' rewards through the allocation (eq. 8): a slot it
    takes is one an other does not get.  Same arguments as :func:`reward_table`.

    Returns
    -------
    ndarray, shape (n_points, 27)
        ``R[p, a] = sum_j p_ss,j (p^u_ts,j + p^c_ts,j)`` with UAV ``uav`` moving by ``a`` from
        ``p`` (:func:`u2dmarkov.markov.focal.focal_success` with the others' ``p_ss`` as weights),
        ``-inf`` where unavailable.

    Raises
    ------
    ValueError
        Beyond the focal chain's budget (:data:`u2dmarkov.markov.focal.FOCAL_MAX_EVALS`: long
        transmission parts).

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> from u2dmarkov.game.env import LatticeEnv
    >>> from u2dmarkov.game.lattice import HOVER
    >>> env = LatticeEnv.random(Params(n_uavs=2, n_subchannels=1, cell_radius=60.0), seed=1)
    >>> idx = [lat.start_index for lat in env.lattices]
    >>> tab = team_reward_table(env, 0, idx, idx)
    >>> start = env.topology.starts
    >>> bool(np.isclose(tab[idx[0], HOVER], env.cycle_reward(start, start).sum()))
    True
    """
    as_lattice_env(env)
    i, s0, s1 = _cycle_indices(env, uav, others_start, others_end)
    return _focal_table(env, i, _team_state(env, s0, s1), 1.0)


# --------------------------------------------------------------------------- induction
@njit(**JIT_OPTIONS)
def _bellman(table, rows, nxt, v, rho, v_out, arg_out):
    """One Bellman sweep ``v_out[p] = max_a table[r, a] + rho v[nxt[p, a]]`` at the points
    ``p = rows[r]`` over the available moves; ties to the lowest action index."""
    for r in range(rows.size):
        p = rows[r]
        best = -np.inf
        arg = -1
        for a in range(table.shape[1]):
            k = nxt[p, a]
            if k >= 0:
                q = table[r, a] + rho * v[k]
                if q > best:
                    best = q
                    arg = a
        v_out[p] = best
        arg_out[p] = arg


def _sweep(table, nxt, v, rho, rows=None):
    """One Bellman sweep at ``rows`` (default all points; ``table`` has one row each):
    ``(values, argmax)``, ``-inf`` and ``-1`` at the other points."""
    n_points = nxt.shape[0]
    rows = np.arange(n_points, dtype=np.int64) if rows is None else rows
    v_out = np.full(n_points, -np.inf)
    arg = np.full(n_points, -1, dtype=np.int64)
    _bellman(np.ascontiguousarray(table, dtype=float), rows, nxt, np.ascontiguousarray(v),
             rho, v_out, arg)
    return v_out, arg


#: Reachable sets per lattice: ``id(lattice) -> (weak reference, {n_cycles: sets})``; an
#: entry leaves with its lattice.
_REACHABLE = {}


def _reachable(lat, n_cycles):
    """Sorted lattice indices reachable from the start in exactly ``c`` moves (hovering
    allowed, so also in at most ``c``), for ``c = 0 .. n_cycles - 1``; cached per lattice
    (read-only arrays)."""
    key = id(lat)
    entry = _REACHABLE.get(key)
    if entry is None or entry[0]() is not lat:
        entry = (weakref.ref(lat, lambda _, k=key: _REACHABLE.pop(k, None)), {})
        _REACHABLE[key] = entry
    if n_cycles not in entry[1]:
        out = [np.array([lat.start_index], dtype=np.int64)]
        mark = np.zeros(lat.n_points, dtype=bool)
        for _ in range(n_cycles - 1):
            if out[-1].size < lat.n_points:       # else everything is reached: stays so
                nxt = lat.next_index[out[-1]]
                mark[nxt[nxt >= 0]] = True
                out.append(np.flatnonzero(mark))
                out[-1].setflags(write=False)
            else:
                out.append(out[-1])
        out[0].setflags(write=False)
        entry[1][n_cycles] = out
    return entry[1][n_cycles]


def backward_induction(tables, next_index, discount, terminal=None):
    """Exact finite-horizon optimum of one UAV on its lattice by backward induction.

    .. math::
        V_H = V_{end}, \\qquad V_c(p) = \\max_{a\\ \\mathrm{available}}
        R_c[p, a] + \\rho\\, V_{c+1}(\\mathrm{next}(p, a)),

    ties to the lowest action index.

    Parameters
    ----------
    tables : sequence of H arrays, shape (n_points, 27)
        Rewards of each cycle's moves (only moves with ``next_index >= 0`` are read, so
        unavailable entries may hold anything, e.g. ``-inf``).
    next_index : ndarray of int, shape (n_points, 27)
        ``Lattice.next_index`` (``-1`` where unavailable; every point needs a move).
    discount : float
        ``rho`` in [0, 1].
    terminal : array_like, shape (n_points,), optional
        ``V_H``, default 0.

    Returns
    -------
    values : ndarray, shape (n_points,)
        ``V_0``.
    policy : ndarray of int, shape (H, n_points)
        Optimal action per cycle and point.

    References
    ----------
    Paper problem (15) for one UAV over ``H`` cycles; docs/references.md.

    Examples
    --------
    A line of three points (moves: left, right), reward 1 for moving right from the
    right end (staying there):

    >>> nxt = np.array([[0, 1], [0, 2], [1, 2]])
    >>> tab = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    >>> v, pol = backward_induction([tab, tab, tab], nxt, 0.5)
    >>> v.tolist(), pol[0].tolist()
    ([0.25, 0.75, 1.75], [1, 1, 1])
    """
    nxt = np.asarray(next_index)
    if nxt.ndim != 2 or nxt.dtype.kind not in "iu":
        raise ValueError(f"next_index must be a 2-D integer array, got {nxt.dtype} of shape "
                         f"{nxt.shape}")
    nxt = np.ascontiguousarray(nxt, dtype=np.int64)
    if nxt.size and (nxt.max() >= nxt.shape[0] or not (nxt >= 0).any(axis=1).all()):
        raise ValueError("next_index must hold point indices in [0, n_points) or -1, and "
                         "every point needs at least one available move")
    rho = as_real(discount, "discount", 0.0, 1.0)
    tabs = [as_real_array(t, f"tables[{c}]") for c, t in enumerate(tables)]
    for c, t in enumerate(tabs):
        if t.shape != nxt.shape:
            raise ValueError(f"tables[{c}] must have the shape {nxt.shape} of next_index, "
                             f"got {t.shape}")
        if np.isnan(t[nxt >= 0]).any():
            raise ValueError(f"tables[{c}] must not be NaN at an available move")
    v = np.zeros(nxt.shape[0]) if terminal is None else as_real_array(terminal, "terminal")
    if v.shape != (nxt.shape[0],):
        raise ValueError(f"terminal must have shape ({nxt.shape[0]},), got {v.shape}")
    return _backward(len(tabs), tabs.__getitem__, nxt, rho, np.array(v, dtype=float))


def _backward(n_stages, table_at, nxt, rho, v=None, rows=None):
    """:func:`backward_induction` on validated inputs, ``table_at(c)`` called last cycle
    first.  With ``rows`` (``rows[c]`` the points of cycle ``c``, e.g. :func:`_reachable`)
    ``table_at(c)`` has one row per point of ``rows[c]`` and the values and the policy are
    computed there only (``-inf`` and ``-1`` elsewhere)."""
    v = np.zeros(nxt.shape[0]) if v is None else v
    policy = np.empty((n_stages, nxt.shape[0]), dtype=np.int64)
    for c in range(n_stages - 1, -1, -1):
        v, policy[c] = _sweep(table_at(c), nxt, v, rho, None if rows is None else rows[c])
    return v, policy


def _rollout(policy, nxt, start, n_cycles):
    """Path ``(n_cycles + 1,)`` of lattice indices and actions ``(n_cycles,)`` from
    ``start``; stage ``min(c, S - 1)`` of ``policy`` applies at cycle ``c``."""
    path, acts = [int(start)], []
    for c in range(n_cycles):
        a = int(policy[min(c, len(policy) - 1), path[-1]])
        acts.append(a)
        path.append(int(nxt[path[-1], a]))
    return np.array(path, dtype=np.int64), np.array(acts, dtype=np.int64)


# --------------------------------------------------------------------------- optimum
@dataclass(frozen=True)
class UAVOptimum:
    """Result of :func:`solve_uav`.

    Attributes
    ----------
    uav : int
    horizon : int or None
        ``None``: infinite-horizon value iteration; ``H``: exact ``H``-cycle problem.
    values : ndarray, shape (n_points,)
        Optimal value of each lattice point at cycle 0 (``V*(start)`` at ``start_index``).
    policy : ndarray of int, shape (S, n_points)
        Optimal action per stage; stage ``min(c, S - 1)`` applies at cycle ``c``.
    trajectory : ndarray, shape (C + 1, 3)
        The optimal trajectory from the start [m] (``C = env.max_cycles`` or ``horizon``).
    team_trajectory : ndarray, shape (C + 1, N, 3)
        Same, with the others' fixed trajectories.
    actions, rewards : ndarray, shape (C,)
    utility : float
        ``sum_c rho^c rewards[c]``, the UAV's discounted return over the ``C`` cycles.
    iterations : int
        Value-iteration sweeps of the stationary tail (0 for a finite horizon).
    residual : float
        Last sup-norm change of the tail value iteration (0 for a finite horizon).
    """

    uav: int
    horizon: int | None
    values: np.ndarray
    policy: np.ndarray
    trajectory: np.ndarray
    team_trajectory: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    utility: float
    iterations: int
    residual: float


def _others_trajectory(env, uav, others):
    """Others' trajectory as lattice indices ``(L + 1, N)`` (column ``uav`` = its start)."""
    starts = env.topology.starts
    if isinstance(others, str):
        if others != "hover":
            raise ValueError(f"others must be 'hover' or positions (N, 3) or a trajectory "
                             f"(L + 1, N, 3), got {others!r}")
        tr = starts[None]
    else:
        tr = np.array(others, dtype=float)
        if tr.shape == (env.n_uavs, 3):
            tr = tr[None]
        if tr.ndim != 3 or tr.shape[1:] != (env.n_uavs, 3) or tr.shape[0] < 1:
            raise ValueError(f"others must have shape ({env.n_uavs}, 3) or (L + 1, "
                             f"{env.n_uavs}, 3), got {tr.shape}")
    tr = tr.copy()
    tr[:, uav] = starts[uav]
    idx = np.stack([env.indices_of(x, f"others[{c}]") for c, x in enumerate(tr)])
    for c in range(len(idx) - 1):
        env.actions_between(idx[c], idx[c + 1], f"others[{c + 1}]")
    return idx


def solve_uav(env, uav, others="hover", *, horizon=None, tol=VI_TOL, max_iter=100_000,
              table_cache=None) -> UAVOptimum:
    """Exact optimum of one UAV's trajectory with the other UAVs' trajectories fixed.

    States are the UAV's lattice points (inside the disc and the altitude band); from point
    ``p`` the move ``a`` earns the chain's reward ``R_c[p, a]`` of :func:`reward_table` with the
    others moving as given in cycle ``c``.

    * ``horizon=None``: the others stay at their last given position after their trajectory;
      that stationary tail is solved by value iteration
      ``V <- max_a R[., a] + rho V[next(., a)]`` until ``max |V_k - V_{k-1}| < tol (1 - rho)``
      (values within ``tol * rho`` of the optimum), the cycles before it by backward
      induction.  Needs ``rho < 1``.
    * ``horizon=H``: backward induction over ``H`` cycles, the exact optimum of
      ``sum_{c<H} rho^c r^(c)`` (others beyond their trajectory hover at its end).

    Parameters
    ----------
    env : LatticeEnv
    uav : int or str
    others : "hover", array (N, 3) or array (L + 1, N, 3)
        The others' positions per cycle start [m] (column ``uav`` ignored); "hover": they
        stay at their starts.  A policy of the others can be turned into a trajectory with
        ``evaluate(env, policy).trajectory``.
    horizon : int, optional
    tol : float
        Value-iteration tolerance (``VI_TOL`` = 1e-10).
    max_iter : int
        Sweeps before giving up (``ValueError``).
    table_cache : dict, optional
        Reward tables keyed by the others' move, reused across calls (each table holds
        ``n_points * 27`` floats: 1.4 MB at the paper's sizes, so bound its life).

    Returns
    -------
    UAVOptimum

    References
    ----------
    Paper problem (15) for one UAV; docs/model.md, "Learning" (exact optimum).
    """
    as_lattice_env(env)
    i = env._uav(uav)
    rho = env.params.discount
    horizon, tol, max_iter = _solver_settings(rho, horizon, tol, max_iter)
    oth = _others_trajectory(env, i, others)
    n_given = len(oth) - 1
    lat = env.lattice(i)
    nxt = lat.next_index
    table = _others_tables(env, i, oth, {} if table_cache is None else table_cache)
    iterations, residual = 0, 0.0
    if horizon is None:
        tail = table(n_given)
        v, iterations, residual = _value_iteration(tail, nxt, rho, tol, max_iter)
        tail_policy = _sweep(tail, nxt, v, rho)[1]
        v, head = _backward(n_given, table, nxt, rho, v)
        policy = np.concatenate([head, tail_policy[None]])
        n_cycles = env.max_cycles
    else:
        v, policy = _backward(horizon, table, nxt, rho)
        n_cycles = horizon
    path, acts = _rollout(policy, nxt, lat.start_index, n_cycles)
    rews = np.array([table(c)[path[c], acts[c]] for c in range(n_cycles)])
    traj = lat.points[path]
    team = _team_trajectory(env, i, oth, traj)
    v.setflags(write=False)
    return UAVOptimum(i, horizon, v, policy, traj, team, acts, rews,
                      float(utility(rews, rho)), iterations, residual)


def _solver_settings(rho, horizon, tol, max_iter):
    """:func:`solve_uav`'s validated ``(horizon, tol, max_iter)``: ``horizon=None`` (the
    infinite horizon) needs ``rho < 1``, ``tol > 0`` and ``max_iter >= 1``; a finite
    ``horizon`` an integer >= 1 (``tol`` and ``max_iter`` then unused)."""
    if horizon is None:
        if rho >= 1.0:
            raise ValueError("the infinite-horizon problem needs params.discount < 1; "
                             "pass horizon=H for a finite horizon")
        tol = as_real(tol, "tol", 0.0, math.inf)
        if tol <= 0.0:
            raise ValueError(f"tol must be > 0, got {tol!r}")
        max_iter = as_int(max_iter, "max_iter", 1)
    else:
        horizon = as_int(horizon, "horizon", 1)
    return horizon, tol, max_iter


def _others_tables(env, i, oth, cache):
    """``table(c)``: UAV ``i``'s reward table ``(n_points, 27)`` in cycle ``c`` with the others
    moving along ``oth`` (lattice indices ``(L + 1, N)``; from cycle ``L`` on they hover at
    its end), memoised in ``cache`` on the others' move."""
    n_given = len(oth) - 1

    def table(c):
        c0, c1 = (c, c + 1) if c < n_given else (n_given, n_given)
        key = (i, oth[c0].tobytes(), oth[c1].tobytes())
        if key not in cache:
            cache[key] = _focal_table(env, i, _team_state(env, oth[c0], oth[c1]), 0.0)
        return cache[key]
    return table


def _value_iteration(table, nxt, rho, tol, max_iter):
    """``(values, sweeps, last change)`` of the stationary problem of one reward ``table``:
    ``V <- max_a R[., a] + rho V[next(., a)]`` from ``V = 0`` until the change is below
    ``tol (1 - rho)`` (``ValueError`` after ``max_iter`` sweeps)."""
    v = np.zeros(nxt.shape[0])
    iterations = 0
    while True:
        vn = _sweep(table, nxt, v, rho)[0]
        residual = float(np.max(np.abs(vn - v)))
        v = vn
        iterations += 1
        if residual < tol * (1.0 - rho):
            return v, iterations, residual
        if iterations >= max_iter:
            raise ValueError(f"value iteration did not reach tol = {tol} in max_iter = "
                             f"{max_iter} sweeps (last change {residual:.3g})")


def _team_trajectory(env, i, oth, traj):
    """The joint trajectory ``(C + 1, N, 3)`` [m]: UAV ``i`` along ``traj``, the others along
    ``oth`` (lattice indices; after its end they hover there)."""
    n_given = len(oth) - 1
    team = np.stack([np.stack([env.lattice(j).points[oth[min(c, n_given), j]]
                               for j in range(env.n_uavs)]) for c in range(len(traj))])
    team[:, i] = traj
    return team
