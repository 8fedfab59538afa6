"""Independent tabular Q-learning on the lattice MDP (paper Section VII's single-agent
Q-learning baseline: each UAV learns a table over its own lattice points, treating the others
as part of the environment).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .env import N_ACTIONS, as_lattice_env
from .validation import as_int, as_real, as_rng

__all__ = ["IQLResult", "train_iql"]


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
    as_lattice_env(env)
    n_episodes = as_int(n_episodes, "n_episodes", 0)
    rng = as_rng(rng, "rng")
    alpha = as_real(alpha, "alpha", 0.0, 1.0)
    eps0 = as_real(epsilon_start, "epsilon_start", 0.0, 1.0)
    eps1 = as_real(epsilon_end, "epsilon_end", 0.0, 1.0)
    decay = max(1, int(0.8 * n_episodes)) if epsilon_decay is None else \
        as_int(epsilon_decay, "epsilon_decay", 1)
    q_init = as_real(q_init, "q_init", -math.inf, math.inf)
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
