"""REINFORCE with a baseline on the lattice MDP (paper Section VII's policy-gradient
baseline): one small policy network per UAV on the joint observation.
"""
from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .env import N_ACTIONS, as_lattice_env
from .nn import MLP, Adam
from .tabular import _masked_greedy
from .validation import as_int, as_real, as_rng

__all__ = ["PGResult", "train_pg"]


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
    as_lattice_env(env)
    n_episodes = as_int(n_episodes, "n_episodes", 0)
    rng = as_rng(rng, "rng")
    if not (isinstance(lr, numbers.Real) and lr > 0):
        raise ValueError(f"lr must be a real number > 0, got {lr!r}")
    beta = as_real(baseline_decay, "baseline_decay", 0.0, 1.0)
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
        sample_rng = as_rng(sample_rng, "sample_rng")

        def pol(obs, infos):
            out = {}
            for a in obs:
                pi = _masked_softmax(nets[a].forward(obs[a]), infos[a]["action_mask"])
                out[a] = int(sample_rng.choice(N_ACTIONS, p=pi))
            return out
        return pol
    return PGResult(returns, nets, policy, stochastic_policy)
