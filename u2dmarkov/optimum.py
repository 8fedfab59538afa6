"""The exact optimum of one UAV with the others' trajectories fixed (paper problem (15) for
one UAV; docs/decisions.md).

* **Single-UAV optimum** (:func:`solve_uav`): UAV ``i`` maximises *its own* discounted
  return while the others follow fixed trajectories (or hover).  With ``horizon=None`` the
  infinite-horizon problem is solved by value iteration, stopped when the sup-norm change of
  the value function is below ``VI_TOL * (1 - rho)``, which bounds the error of the values by
  ``VI_TOL * rho`` (standard contraction bound ``||V_k - V*|| <= rho/(1-rho) ||V_k - V_{k-1}||``);
  the greedy policy is then rolled out over ``C`` cycles.  With ``horizon=H`` the ``H``-cycle
  discounted problem is solved exactly by backward induction (its value is the largest
  ``H``-cycle utility any move sequence achieves, the right upper bound for learners
  evaluated over ``C = H`` cycles).
* Ties between moves go to the lowest action index everywhere.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .chain import _clip_rounding, _focal_kernel, utility
from .env import N_ACTIONS, as_lattice_env
from .validation import as_int, as_real

__all__ = ["VI_TOL", "reward_table", "UAVOptimum", "solve_uav"]

#: Value-iteration tolerance: stop when ``max |V_k - V_{k-1}| < VI_TOL * (1 - rho)``, so the
#: values are within ``VI_TOL * rho`` of the optimum (rewards are probabilities, values are
#: at most ``1 / (1 - rho)``); 1e-10 is far below any difference a figure or verdict reads.
VI_TOL = 1e-10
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
        :func:`u2dmarkov.chain.focal_absorption`.  Fills the env's move tables of UAV
        ``uav`` (the first call per UAV costs ``~n_points * 27 * T_t`` mode-probability
        evaluations); the others' ``PU, PC`` come from the cache once.
    """
    as_lattice_env(env)
    i = env._uav(uav)
    n = env.n_uavs
    s0 = np.asarray(others_start, dtype=np.int64).reshape(n)
    s1 = np.asarray(others_end, dtype=np.int64).reshape(n)
    s0, s1 = s0.copy(), s1.copy()
    lat = env.lattice(i)
    s0[i] = s1[i] = lat.start_index
    acts = env.actions_between(s0, s1, "others_end")
    t_t = env.params.t_trans
    pu_team = np.zeros((t_t, n))
    pc_team = np.zeros((t_t, n))
    sc_team = np.zeros((t_t, n))
    for j in range(n):
        if j != i:
            pu, pc, _ = env.move_probabilities(j, [s0[j]], [acts[j]])
            pu_team[:, j], pc_team[:, j] = pu[0], pc[0]
            sc_team[:, j] = env.move_scores(j, [s0[j]], [acts[j]])[0]
    idx, act = np.nonzero(lat.mask)
    pu, pc, ssp = env.move_probabilities(i, idx, act)
    u2d, cell = _focal_kernel(pu, pc, pu_team, pc_team, env.move_scores(i, idx, act),
                              sc_team, env.params.n_subchannels, i)    # env-validated
    _clip_rounding(t_t, u2d, cell)                       # as cycle() does
    table = np.full((lat.n_points, N_ACTIONS), -np.inf)
    table[idx, act] = ssp * (u2d + cell)
    return table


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


def _q_values(table, nxt, values, rho):
    q = table + rho * values[np.maximum(nxt, 0)]
    return np.where(nxt >= 0, q, -np.inf)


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
        Reward tables keyed by the others' move, reused across calls (see
        :func:`iterated_best_response`).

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
    oth = _others_trajectory(env, i, others)
    n_given = len(oth) - 1
    lat = env.lattice(i)
    nxt = lat.next_index
    cache = {} if table_cache is None else table_cache

    def table(c):
        c0, c1 = (c, c + 1) if c < n_given else (n_given, n_given)
        key = (i, oth[c0].tobytes(), oth[c1].tobytes())
        if key not in cache:
            cache[key] = reward_table(env, i, oth[c0], oth[c1])
        return cache[key]

    iterations, residual = 0, 0.0
    if horizon is None:
        tail = table(n_given)
        v = np.zeros(lat.n_points)
        while True:
            vn = _q_values(tail, nxt, v, rho).max(axis=1)
            residual = float(np.max(np.abs(vn - v)))
            v = vn
            iterations += 1
            if residual < tol * (1.0 - rho):
                break
            if iterations >= max_iter:
                raise ValueError(f"value iteration did not reach tol = {tol} in max_iter = "
                                 f"{max_iter} sweeps (last change {residual:.3g})")
        stages = [np.argmax(_q_values(tail, nxt, v, rho), axis=1)]
        for c in range(n_given - 1, -1, -1):
            q = _q_values(table(c), nxt, v, rho)
            stages.insert(0, np.argmax(q, axis=1))
            v = q.max(axis=1)
        n_cycles = env.max_cycles
    else:
        v = np.zeros(lat.n_points)
        stages = []
        for c in range(horizon - 1, -1, -1):
            q = _q_values(table(c), nxt, v, rho)
            stages.insert(0, np.argmax(q, axis=1))
            v = q.max(axis=1)
        n_cycles = horizon
    policy = np.array(stages, dtype=np.int64)
    k = lat.start_index
    path, acts, rews = [k], [], []
    for c in range(n_cycles):
        a = int(policy[min(c, len(policy) - 1), k])
        rews.append(table(c)[k, a])
        acts.append(a)
        k = int(nxt[k, a])
        path.append(k)
    traj = lat.points[np.array(path)]
    team = np.stack([np.stack([env.lattice(j).points[oth[min(c, n_given), j]]
                               for j in range(env.n_uavs)]) for c in range(n_cycles + 1)])
    team[:, i] = traj
    r = np.array(rews)
    v.setflags(write=False)
    return UAVOptimum(i, horizon, v, policy, traj, team, np.array(acts, dtype=np.int64), r,
                      float(utility(r, rho)), iterations, residual)
