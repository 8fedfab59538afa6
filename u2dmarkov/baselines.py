"""Baselines for the lattice MDP: fixed policies, the exact single-UAV optimum, iterated best
response, independent tabular Q-learning and REINFORCE (paper Section VII; DESIGN.md §1
"Learning").

A *policy* is a callable ``policy(obs, infos) -> {agent: action}`` over the live agents of a
:class:`u2dmarkov.env.LatticeEnv` (``obs``/``infos`` as the env returns them; ``infos[a]``
holds ``"action_mask"``, ``"position"``, ``"index"``).  ``MultiAgentDQN.act`` with
``greedy=True`` has this shape too (``lambda o, i: team.act(o, i, greedy=True)``).

Definitions used throughout:

* **Total utility** of an episode: the sum over UAVs of their discounted returns
  ``U = sum_i sum_{c=0}^{C-1} rho^c r_i^(c)`` over the ``C = env.max_cycles`` cycles of a
  greedy episode from the start positions (:func:`evaluate`).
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
import numbers
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .chain import _clip_rounding, _focal_kernel, utility
from .dqn import MLP, Adam
from .env import ACTIONS, HOVER, N_ACTIONS, LatticeEnv

__all__ = ["VI_TOL", "hover_policy", "to_target_policy", "Evaluation", "evaluate",
           "reward_table", "UAVOptimum", "solve_uav", "IBRResult",
           "iterated_best_response", "IQLResult", "train_iql", "PGResult", "train_pg"]

#: Value-iteration tolerance: stop when ``max |V_k - V_{k-1}| < VI_TOL * (1 - rho)``, so the
#: values are within ``VI_TOL * rho`` of the optimum (rewards are probabilities, values are
#: at most ``1 / (1 - rho)``); 1e-10 is far below any difference a figure or verdict reads.
VI_TOL = 1e-10
#: Slack of "this move reduces the horizontal distance to the target" in
#: :func:`to_target_policy` [m]: a move must gain more than rounding to count.
_GAIN_TOL = 1e-9


# --------------------------------------------------------------------------- validation
def _check_env(env):
    if not isinstance(env, LatticeEnv):
        raise ValueError(f"env must be a u2dmarkov.env.LatticeEnv, got {type(env).__name__}")
    return env


def _check_int(name, value, lo):
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral) \
            or value < lo:
        raise ValueError(f"{name} must be an integer >= {lo}, got {value!r}")
    return int(value)


def _check_real(name, value, lo, hi):
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or \
            not (lo <= value <= hi):
        raise ValueError(f"{name} must be a real number in [{lo}, {hi}], got {value!r}")
    return float(value)


def _check_rng(rng):
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator (np.random.default_rng(seed)), "
                         f"got {type(rng).__name__}")
    return rng


# --------------------------------------------------------------------------- fixed policies
def hover_policy(env) -> Callable:
    """The policy that always hovers (the zero move, ``HOVER``) over the device.

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> from u2dmarkov.env import LatticeEnv
    >>> env = LatticeEnv.random(Params(n_uavs=2), seed=0, max_cycles=2)
    >>> obs, infos = env.reset()
    >>> hover_policy(env)(obs, infos)
    {'uav_0': 13, 'uav_1': 13}
    """
    _check_env(env)

    def policy(obs, infos):
        return {a: HOVER for a in obs}
    return policy


def to_target_policy(env) -> Callable:
    """Fly straight to the target at fixed altitude, then hover.

    Among the available moves with ``dz = 0`` the one whose destination is horizontally
    closest to the UAV's target is taken if it reduces that distance by more than
    ``_GAIN_TOL``; otherwise the UAV hovers.  The distance decreases strictly until the UAV
    hovers for good (over the lattice point nearest its target that it can reach).

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> from u2dmarkov.env import LatticeEnv
    >>> env = LatticeEnv.from_positions([[0, 0, 0]], [[100, 0, 0]], Params(n_uavs=1))
    >>> obs, infos = env.reset()
    >>> a = to_target_policy(env)(obs, infos)["uav_0"]
    >>> ACTIONS[a].tolist()
    [1, 0, 0]
    """
    _check_env(env)
    flat = np.flatnonzero(ACTIONS[:, 2] == 0)
    moves = ACTIONS[flat, :2] * env.params.delta
    targets = env.topology.targets[:, :2]
    index = {a: i for i, a in enumerate(env.possible_agents)}

    def policy(obs, infos):
        out = {}
        for a in obs:
            i = index[a]
            pos = np.asarray(infos[a]["position"])[:2]
            mask = np.asarray(infos[a]["action_mask"])[flat]
            d = np.hypot(*(pos + moves - targets[i]).T)
            d = np.where(mask, d, np.inf)
            best = int(np.argmin(d))
            here = float(np.hypot(*(pos - targets[i])))
            out[a] = int(flat[best]) if d[best] < here - _GAIN_TOL else HOVER
        return out
    return policy


# --------------------------------------------------------------------------- evaluation
@dataclass(frozen=True)
class Evaluation:
    """One evaluation episode (:func:`evaluate`).

    Attributes
    ----------
    total_utility : float
        ``sum_i utilities[i]``.
    utilities : ndarray, shape (N,)
        Discounted return ``sum_c rho^c r_i^(c)`` of each UAV.
    rewards : ndarray, shape (C, N)
    actions : ndarray of int, shape (C, N)
    trajectory : ndarray, shape (C + 1, N, 3)
        Positions at the start of each cycle and at the end [m].
    """

    total_utility: float
    utilities: np.ndarray
    rewards: np.ndarray
    actions: np.ndarray
    trajectory: np.ndarray


def evaluate(env, policy, *, seed=None) -> Evaluation:
    """Play one episode of ``env`` from the start positions with ``policy``.

    The **total utility** is the sum over UAVs of the discounted return of the episode,

    .. math:: U = \\sum_{i=1}^{N} \\sum_{c=0}^{C-1} \\rho^{c} r_i^{(c)},

    ``C = env.max_cycles``, ``rho = env.params.discount`` (paper Section V-B, truncated to
    the episode).  For a learner pass its greedy policy.

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> from u2dmarkov.env import LatticeEnv
    >>> env = LatticeEnv.random(Params(n_uavs=2, n_subchannels=1), seed=0, max_cycles=3)
    >>> ev = evaluate(env, hover_policy(env))
    >>> ev.rewards.shape, bool(np.isclose(ev.total_utility, ev.utilities.sum()))
    ((3, 2), True)
    """
    _check_env(env)
    if not callable(policy):
        raise ValueError(f"policy must be callable policy(obs, infos) -> dict, got {policy!r}")
    obs, infos = env.reset(seed=seed)
    names = env.possible_agents
    traj, acts, rews = [env.positions()], [], []
    while env.agents:
        actions = policy(obs, infos)
        obs, rewards, _, _, infos = env.step(actions)
        acts.append([actions[a] for a in names])
        rews.append([rewards[a] for a in names])
        traj.append(env.positions())
    r = np.array(rews, dtype=float).reshape(-1, len(names))
    u = np.asarray(utility(r.T, env.params.discount), dtype=float).reshape(len(names))
    return Evaluation(float(u.sum()), u, r, np.array(acts, dtype=np.int64).reshape(r.shape),
                      np.array(traj))


# --------------------------------------------------------------------------- exact optimum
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
    _check_env(env)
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
    Paper problem (15) for one UAV; DESIGN.md §1 "Learning" (exact optimum).
    """
    _check_env(env)
    i = env._uav(uav)
    rho = env.params.discount
    if horizon is None:
        if rho >= 1.0:
            raise ValueError("the infinite-horizon problem needs params.discount < 1; "
                             "pass horizon=H for a finite horizon")
        tol = _check_real("tol", tol, 0.0, math.inf)
        if tol <= 0.0:
            raise ValueError(f"tol must be > 0, got {tol!r}")
        max_iter = _check_int("max_iter", max_iter, 1)
    else:
        horizon = _check_int("horizon", horizon, 1)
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


@dataclass(frozen=True)
class IBRResult:
    """Result of :func:`iterated_best_response`.

    Attributes
    ----------
    team_trajectory : ndarray, shape (C + 1, N, 3)
    utilities : ndarray, shape (N,)
        Each UAV's discounted return over the ``C`` cycles of the final trajectories.
    total_utility : float
    rounds : int
        Rounds played (a round = every UAV best-responds once, in index order).
    converged : bool
        True if the last round changed no UAV's trajectory (an equilibrium of the game in
        ``C``-cycle trajectories).
    history : list of float
        Total utility after each round.
    """

    team_trajectory: np.ndarray
    utilities: np.ndarray
    total_utility: float
    rounds: int
    converged: bool
    history: list = field(default_factory=list)


def iterated_best_response(env, *, max_rounds=10, init="hover") -> IBRResult:
    """Iterated best response: each UAV in turn takes its exact ``C``-cycle best response
    (:func:`solve_uav` with ``horizon = env.max_cycles``) to the others' current trajectories,
    until a round changes nothing or ``max_rounds`` rounds are played.

    Parameters
    ----------
    env : LatticeEnv
    max_rounds : int
    init : "hover" or array (C + 1, N, 3)
        Initial trajectories (default: everyone hovers).

    Notes
    -----
    Cost: filling every UAV's move tables once (``~N * n_points * 27 * T_t`` mode-probability
    evaluations: minutes at the paper's sizes), then per best response ``C`` vectorised
    reward tables (:func:`u2dmarkov.chain.focal_absorption`) and a backward induction.
    """
    _check_env(env)
    max_rounds = _check_int("max_rounds", max_rounds, 1)
    n, c_len = env.n_uavs, env.max_cycles
    if isinstance(init, str):
        if init != "hover":
            raise ValueError(f"init must be 'hover' or a trajectory, got {init!r}")
        team = np.repeat(env.topology.starts[None], c_len + 1, axis=0)
    else:
        team = np.array(init, dtype=float)
        if team.shape != (c_len + 1, n, 3):
            raise ValueError(f"init must have shape ({c_len + 1}, {n}, 3), got {team.shape}")
        env.trajectory_rewards(team)        # validates the trajectory
    cache, history, converged, rounds = {}, [], False, 0
    for rounds in range(1, max_rounds + 1):
        changed = False
        for i in range(n):
            best = solve_uav(env, i, team, horizon=c_len, table_cache=cache)
            if not np.array_equal(best.trajectory, team[:, i]):
                team = team.copy()
                team[:, i] = best.trajectory
                changed = True
        history.append(env.total_utility(team))
        if not changed:
            converged = True
            break
    r = env.trajectory_rewards(team)
    u = np.asarray(utility(r.T, env.params.discount)).reshape(n)
    return IBRResult(team, u, float(u.sum()), rounds, converged, history)


# --------------------------------------------------------------------------- learners
def _masked_greedy(q, mask):
    return int(np.argmax(np.where(mask, q, -np.inf)))


@dataclass
class IQLResult:
    """Result of :func:`train_iql`.

    Attributes
    ----------
    returns : ndarray, shape (E, N)
        Discounted return of each training episode and UAV.
    q_tables : list of ndarray, each (n_points_i, 27)
        ``Q_i(own lattice index, action)``.
    policy : callable
        The greedy policy ``policy(obs, infos) -> actions`` (masked argmax of ``Q_i``).
    """

    returns: np.ndarray
    q_tables: list
    policy: Callable


def train_iql(env, n_episodes, rng, *, alpha=0.5, epsilon_start=1.0, epsilon_end=0.0,
              epsilon_decay=None, q_init=0.0) -> IQLResult:
    """Independent tabular Q-learning: each UAV learns ``Q_i(x_i, a)`` on its own lattice
    index only; the other UAVs are part of its environment.

    Update after every cycle (truncation bootstraps, it is a time limit)::

        Q_i[s, a] += alpha * (r_i + rho * max_{a' available at s'} Q_i[s', a'] - Q_i[s, a])

    Epsilon-greedy over the available moves, epsilon linear from ``epsilon_start`` to
    ``epsilon_end`` over ``epsilon_decay`` episodes (default ``0.8 * n_episodes``), then
    constant.  Randomness only from ``rng``.

    Parameters
    ----------
    env : LatticeEnv
    n_episodes : int
    rng : numpy.random.Generator
    alpha : float
        Learning rate in (0, 1] (the dynamics and rewards are deterministic, so a large
        step is safe; 0.5 with ``epsilon_end = 0`` reached >= 93 % of the exact optimum on
        the small test cases of ``tests/test_baselines.py`` in 3000 episodes).
    epsilon_start, epsilon_end : float
        In [0, 1].
    epsilon_decay : int, optional
    q_init : float
        Initial Q-values (``1 / (1 - rho)`` is optimistic: every reward is <= 1).

    Returns
    -------
    IQLResult

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> from u2dmarkov.env import LatticeEnv
    >>> env = LatticeEnv.random(Params(n_uavs=1, cell_radius=40.0), seed=1, max_cycles=3)
    >>> res = train_iql(env, 5, np.random.default_rng(0))
    >>> res.returns.shape
    (5, 1)
    """
    _check_env(env)
    n_episodes = _check_int("n_episodes", n_episodes, 0)
    _check_rng(rng)
    alpha = _check_real("alpha", alpha, 0.0, 1.0)
    eps0 = _check_real("epsilon_start", epsilon_start, 0.0, 1.0)
    eps1 = _check_real("epsilon_end", epsilon_end, 0.0, 1.0)
    decay = max(1, int(0.8 * n_episodes)) if epsilon_decay is None else \
        _check_int("epsilon_decay", epsilon_decay, 1)
    q_init = _check_real("q_init", q_init, -math.inf, math.inf)
    rho = env.params.discount
    names = env.possible_agents
    q = [np.full((lat.n_points, N_ACTIONS), q_init) for lat in env.lattices]
    returns = np.zeros((n_episodes, len(names)))
    for e in range(n_episodes):
        eps = eps0 + (eps1 - eps0) * min(1.0, e / decay)
        obs, infos = env.reset()
        t = 0
        while env.agents:
            actions = {}
            for i, a in enumerate(names):
                mask = infos[a]["action_mask"]
                if rng.random() < eps:
                    actions[a] = int(rng.choice(np.flatnonzero(mask)))
                else:
                    actions[a] = _masked_greedy(q[i][infos[a]["index"]], mask)
            obs, rewards, terms, _, nxt = env.step(actions)
            for i, a in enumerate(names):
                s, act, s2 = infos[a]["index"], actions[a], nxt[a]["index"]
                boot = 0.0 if terms[a] else \
                    np.max(np.where(nxt[a]["action_mask"], q[i][s2], -np.inf))
                q[i][s, act] += alpha * (rewards[a] + rho * boot - q[i][s, act])
                returns[e, i] += rho ** t * rewards[a]
            infos, t = nxt, t + 1

    def policy(obs, infos):
        return {a: _masked_greedy(q[names.index(a)][infos[a]["index"]],
                                  infos[a]["action_mask"]) for a in obs}
    return IQLResult(returns, q, policy)


@dataclass
class PGResult:
    """Result of :func:`train_pg`.

    Attributes
    ----------
    returns : ndarray, shape (E, N)
        Discounted return of each training episode and UAV.
    nets : dict
        ``agent -> MLP`` producing the 27 logits from the joint observation.
    policy : callable
        Greedy policy (most probable available move).
    stochastic_policy : callable
        ``stochastic_policy(rng)`` returns a policy sampling from the softmax.
    """

    returns: np.ndarray
    nets: dict
    policy: Callable
    stochastic_policy: Callable


def _masked_softmax(logits, mask):
    z = np.where(mask, logits.astype(np.float64), -np.inf)
    z = z - z.max(axis=-1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


def train_pg(env, n_episodes, rng, *, hidden=(64,), lr=1e-2, baseline_decay=0.9) -> PGResult:
    """REINFORCE with a baseline: per UAV a softmax policy over the 27 moves, masked to the
    available ones, from a small MLP (ReLU, :class:`u2dmarkov.dqn.MLP`) on the joint
    observation, trained with :class:`u2dmarkov.dqn.Adam`.

    After each episode, for every UAV, with ``G_t = sum_{s >= t} rho^(s-t) r_s``,
    the loss ``-(1/C) sum_t (G_t - b_t) log pi(a_t | s_t)`` takes one Adam step.  The baseline
    ``b_t`` is an exponential moving average (factor ``baseline_decay``) of ``G_t`` at cycle
    ``t`` over past episodes (the start state is fixed, so cycle ``t`` is a good proxy of
    the state's value); it starts at the first episode's returns.  The usual ``rho^t``
    weighting of the policy-gradient theorem is omitted (the common practical variant).

    Parameters
    ----------
    env : LatticeEnv
    n_episodes : int
    rng : numpy.random.Generator
        Initial weights (one child generator per UAV) and action sampling.
    hidden : tuple of int
        Hidden layer sizes.
    lr : float
        Adam learning rate.
    baseline_decay : float
        In [0, 1).

    Returns
    -------
    PGResult

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> from u2dmarkov.env import LatticeEnv
    >>> env = LatticeEnv.random(Params(n_uavs=1, cell_radius=40.0), seed=1, max_cycles=3)
    >>> res = train_pg(env, 4, np.random.default_rng(0), hidden=(8,))
    >>> res.returns.shape
    (4, 1)
    """
    _check_env(env)
    n_episodes = _check_int("n_episodes", n_episodes, 0)
    _check_rng(rng)
    if not (isinstance(lr, numbers.Real) and lr > 0):
        raise ValueError(f"lr must be a real number > 0, got {lr!r}")
    beta = _check_real("baseline_decay", baseline_decay, 0.0, 1.0)
    if beta >= 1.0:
        raise ValueError(f"baseline_decay must be < 1, got {baseline_decay!r}")
    names = env.possible_agents
    sizes = (env.observation_size, *tuple(hidden), N_ACTIONS)
    nets = {a: MLP(sizes, np.random.default_rng(s))
            for a, s in zip(names, rng.integers(0, 2 ** 63, len(names)))}
    opts = {a: Adam(nets[a].params, lr=float(lr)) for a in names}
    rho = env.params.discount
    c_len = env.max_cycles
    base = None
    returns = np.zeros((n_episodes, len(names)))
    disc = rho ** np.arange(c_len)
    for e in range(n_episodes):
        obs, infos = env.reset()
        xs, masks, acts, rews = [], {a: [] for a in names}, {a: [] for a in names}, \
            {a: [] for a in names}
        while env.agents:
            xs.append(obs[names[0]])
            actions = {}
            for a in names:
                m = infos[a]["action_mask"]
                pi = _masked_softmax(nets[a].forward(obs[a]), m)
                actions[a] = int(rng.choice(N_ACTIONS, p=pi))
                masks[a].append(m)
                acts[a].append(actions[a])
            obs, rewards, _, _, infos = env.step(actions)
            for a in names:
                rews[a].append(rewards[a])
        x = np.array(xs)
        g_all = np.zeros((len(names), len(x)))
        for k, a in enumerate(names):
            r = np.array(rews[a])
            g = np.zeros(len(r))
            acc = 0.0
            for t in range(len(r) - 1, -1, -1):
                acc = r[t] + rho * acc
                g[t] = acc
            g_all[k] = g
            returns[e, k] = float(r @ disc[:len(r)])
        if base is None:
            base = g_all.copy()
        adv = g_all - base
        base = beta * base + (1.0 - beta) * g_all
        for k, a in enumerate(names):
            net = nets[a]
            pi = _masked_softmax(net.forward(x), np.array(masks[a]))
            onehot = np.zeros_like(pi)
            onehot[np.arange(len(x)), acts[a]] = 1.0
            grad_out = ((pi - onehot) * adv[k][:, None] / len(x)).astype(np.float32)
            opts[a].step(net.backward(grad_out))

    def policy(obs, infos):
        return {a: _masked_greedy(nets[a].forward(obs[a]), infos[a]["action_mask"])
                for a in obs}

    def stochastic_policy(sample_rng):
        _check_rng(sample_rng)

        def pol(obs, infos):
            out = {}
            for a in obs:
                pi = _masked_softmax(nets[a].forward(obs[a]), infos[a]["action_mask"])
                out[a] = int(sample_rng.choice(N_ACTIONS, p=pi))
            return out
        return pol
    return PGResult(returns, nets, policy, stochastic_policy)
