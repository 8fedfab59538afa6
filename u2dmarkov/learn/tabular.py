"""Independent tabular Q-learning on the lattice MDP (paper Section VII's single-agent
Q-learning baseline: each UAV learns a table over its own lattice points, treating the others
as part of the environment).

:class:`IQLLearner` follows the learner protocol of :mod:`u2dmarkov.learn.learner` (train it with
``u2dmarkov.learn.training.train("iql", env, budget, seed)``); its checkpoints hold the Q tables,
the generator state and the counters, so a resumed run is the uninterrupted one bit for bit.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..game.env import as_lattice_env
from ..game.lattice import N_ACTIONS
from ..game.policies import masked_argmax_rows
from ..util.checkpoint import COUNT_MAX, rng_from_state, rng_state
from ..util.checks import as_int, as_lr, as_masks, as_real
from .learner import ConfigBase, Learner, as_discount, env_discount

__all__ = ["IQLConfig", "IQLLearner"]


@dataclass(frozen=True)
class IQLConfig(ConfigBase):
    """Settings of independent tabular Q-learning (``algo = "iql"``), validated on
    construction (``TypeError``/``ValueError`` naming the field).

    Examples
    --------
    >>> IQLConfig().alpha
    0.5
    >>> IQLConfig(alpha=0.0)
    Traceback (most recent call last):
    ...
    ValueError: IQLConfig.alpha must be in (0, 1], got 0.0 (a learning rate above 1 replaces a network by noise in one step; the paper uses 1e-3)
    """

    algo = "iql"

    alpha: float = 0.5
    """Step of the update, in (0, 1] (the dynamics and rewards are deterministic, so a large
    step is safe; 0.5 with ``epsilon_end = 0`` reached >= 93 % of the exact optimum on the
    small test cases of ``tests/test_baselines.py`` in 30 000 steps)."""
    epsilon_start: float = 1.0
    """Exploration probability of the first episode, in [0, 1]."""
    epsilon_end: float = 0.0
    """Exploration probability after ``epsilon_decay_steps`` steps, in [0, 1]."""
    epsilon_decay_steps: int = 3000
    """Environment steps over which epsilon falls linearly, >= 1
    (:func:`u2dmarkov.learn.training.learner_config`: 80 % of the budget)."""
    q_init: float = 0.0
    """Initial Q-values, finite (``1 / (1 - rho)`` is optimistic: every reward is <= 1)."""

    def __post_init__(self):
        as_lr(self.alpha, "IQLConfig.alpha")
        as_real(self.epsilon_start, "IQLConfig.epsilon_start", 0.0, 1.0)
        as_real(self.epsilon_end, "IQLConfig.epsilon_end", 0.0, 1.0)
        as_int(self.epsilon_decay_steps, "IQLConfig.epsilon_decay_steps", 1)
        as_real(self.q_init, "IQLConfig.q_init")

    def epsilon(self, env_steps) -> float:
        """Exploration probability of an episode that starts after ``env_steps`` steps:
        ``eps0 + (eps1 - eps0) min(1, env_steps / epsilon_decay_steps)``."""
        frac = min(1.0, env_steps / self.epsilon_decay_steps)
        return self.epsilon_start + (self.epsilon_end - self.epsilon_start) * frac


class IQLLearner(Learner):
    """Independent tabular Q-learning: each UAV learns ``Q_i(x_i, a)`` on its own lattice
    index only; the other UAVs are part of its environment.

    Update after every cycle (a truncation bootstraps, it is a time limit)::

        Q_i[s, a] += alpha * (r_i + rho * max_{a' available at s'} Q_i[s', a'] - Q_i[s, a])

    Epsilon-greedy over the available moves, epsilon constant within an episode at
    :meth:`IQLConfig.epsilon` of the environment steps done before it.  Randomness from one
    generator ``default_rng(seed)``: per cycle and UAV (in agent order) one uniform, and
    an available move when exploring.  The greedy action is
    :func:`u2dmarkov.game.policies.masked_argmax` of ``Q_i`` at the UAV's index.  The training
    loss statistic is the mean squared TD error.

    Parameters
    ----------
    agent_names : sequence of str
    n_points : sequence of int
        Lattice points of each agent's lattice (the rows of its table).
    config : IQLConfig, optional
    seed : int
    discount : float, optional
        ``rho``; by default the first environment's ``params.discount``.

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> from u2dmarkov.game.env import LatticeEnv
    >>> from u2dmarkov.learn.training import train
    >>> env = LatticeEnv.random(Params(n_uavs=1, cell_radius=40.0), seed=1, max_cycles=3)
    >>> learner = train(IQLConfig(), env, budget=15, seed=0).learner
    >>> learner.episode, learner.history().discounted.shape
    (5, (5, 1))
    """

    algo = "iql"
    CONFIG = IQLConfig
    _FORMAT = "u2dmarkov.tabular.IQLLearner"

    def __init__(self, agent_names, n_points, config=None, seed=0, *, discount=None):
        self._setup(agent_names, self._config(config), seed)
        sizes = [as_int(n, f"n_points[{k}]", 1) for k, n in enumerate(n_points)]
        if len(sizes) != len(self.agent_names):
            raise ValueError(f"n_points must have one entry per agent "
                             f"({len(self.agent_names)}), got {len(sizes)}")
        self._discount = as_discount(discount)
        self.q_tables = [np.full((n, N_ACTIONS), self.config.q_init) for n in sizes]
        self.rng = np.random.default_rng(self.seed)
        self._eps = self.config.epsilon_start

    @classmethod
    def from_env(cls, env, config=None, seed=0):
        """A learner for ``env``'s agents, lattices and discount."""
        as_lattice_env(env)
        return cls(env.possible_agents, [lat.n_points for lat in env.lattices], config, seed,
                   discount=env_discount(env))

    @property
    def epsilon(self) -> float:
        """Exploration probability of the next training episode."""
        return self.config.epsilon(self.env_steps)

    def _start_episode(self, train):
        self._eps = self.epsilon

    def act(self, obs, infos, greedy=False) -> dict:
        """Epsilon-greedy (``greedy=False``, during training) or greedy actions of the
        agents in ``obs``."""
        names = [a for a in self.agent_names if a in obs]
        masks = as_masks([infos[a]["action_mask"] for a in names], len(names), N_ACTIONS,
                         "infos[agent]['action_mask']")
        q = np.array([self.q_tables[self._index[a]][infos[a]["index"]] for a in names])
        best = masked_argmax_rows(q, masks).tolist()
        if greedy:
            return dict(zip(names, best))
        rng, eps, out = self.rng, self._eps, {}
        for k, a in enumerate(names):           # one uniform per UAV, in agent order
            out[a] = int(rng.choice(np.flatnonzero(masks[k]))) if rng.random() < eps \
                else best[k]
        return out

    def _learn(self, obs, infos, actions, rewards, next_obs, terms, next_infos):
        rho, alpha, losses = self.discount, self.config.alpha, {}
        names = [a for a in self.agent_names if a in actions]
        nxt = as_masks([next_infos[a]["action_mask"] for a in names], len(names), N_ACTIONS,
                       "next_infos[agent]['action_mask']")
        for k, a in enumerate(names):
            q = self.q_tables[self._index[a]]
            s, act, s2 = infos[a]["index"], actions[a], next_infos[a]["index"]
            boot = 0.0 if terms[a] else q[s2][nxt[k]].max()
            td = rewards[a] + rho * boot - q[s, act]
            q[s, act] += alpha * td
            losses[a] = float(td * td)
        return losses

    def policy_arrays(self) -> dict:
        """The Q tables, ``{"q.<agent>": (n_points_i, 27)}``."""
        return {f"q.{a}": q for a, q in zip(self.agent_names, self.q_tables)}

    def _meta(self):
        return {"n_points": [int(q.shape[0]) for q in self.q_tables]}

    @classmethod
    def _from_meta(cls, meta, reader, names, config, seed, discount):
        return cls(names, reader.counts(meta, "n_points", len(names)), config, seed,
                   discount=discount)

    def _state(self):
        return {"rng": rng_state(self.rng)}, dict(self.policy_arrays())

    def _restore(self, meta, reader):
        for key, q in self.policy_arrays().items():
            q[...] = reader.array(key, q.shape, q.dtype)
        self.rng = rng_from_state(reader.meta_get(meta, "rng", dict), reader)

    @classmethod
    def _check_sizes(cls, meta, reader, names, config):
        n_points = reader.counts(meta, "n_points", len(names), hi=COUNT_MAX)
        reader.expect_shapes({f"q.{a}": (n, N_ACTIONS) for a, n in zip(names, n_points)})

