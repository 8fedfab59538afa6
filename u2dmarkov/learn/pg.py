"""REINFORCE with a baseline on the lattice MDP (paper Section VII's policy-gradient
baseline): one small policy network per UAV on the joint observation.

:class:`PGLearner` follows the learner protocol of :mod:`u2dmarkov.learn.learner` (train it with
``u2dmarkov.learn.training.train("pg", env, budget, seed)``); its checkpoints hold the networks,
the Adam moments and step counts, the baseline, the generator state and the counters, so a
resumed run is the uninterrupted one bit for bit.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..game.env import as_lattice_env
from ..game.lattice import N_ACTIONS
from ..game.policies import masked_argmax_rows
from ..util.checkpoint import rng_from_state, rng_state
from ..util.checks import as_int, as_lr, as_masks, as_real, as_rng
from ..util.portable import exp, log
from .learner import ConfigBase, Learner, as_discount, env_discount
from .networks import MLP, as_hidden, hidden_sizes
from .optim import Adam

__all__ = ["PGConfig", "PGLearner"]


@dataclass(frozen=True)
class PGConfig(ConfigBase):
    """Settings of REINFORCE with a baseline (``algo = "pg"``), validated on construction
    (``TypeError``/``ValueError`` naming the field).

    Examples
    --------
    >>> PGConfig().hidden, PGConfig(hidden=1).hidden_sizes
    ((64,), (250,))
    """

    algo = "pg"

    hidden: int | tuple = (64,)
    """Hidden layers of the policy network: a preset of
    :data:`u2dmarkov.learn.networks.HIDDEN_PRESETS` or a tuple of widths >= 1."""
    lr: float = 1e-2
    """Adam learning rate, in (0, 1]."""
    baseline_decay: float = 0.9
    """Factor of the baseline's moving average, in [0, 1)."""

    def __post_init__(self):
        object.__setattr__(self, "hidden", as_hidden(self.hidden, "PGConfig.hidden"))
        as_lr(self.lr, "PGConfig.lr")
        as_real(self.baseline_decay, "PGConfig.baseline_decay", 0.0, 1.0, hi_open=True)

    @property
    def hidden_sizes(self) -> tuple:
        """The hidden widths as a tuple (the preset resolved)."""
        return hidden_sizes(self.hidden)


def _masked_softmax(logits, mask):
    """The softmax over the available actions, in float64; its ``exp`` is
    :func:`u2dmarkov.util.portable.exp` (NumPy's own differs on AVX-512 CPUs)."""
    z = np.where(mask, logits.astype(np.float64), -np.inf)
    z = z - z.max(axis=-1, keepdims=True)
    e = exp(z)
    return e / e.sum(axis=-1, keepdims=True)


class PGLearner(Learner):
    """REINFORCE with a baseline: per UAV a softmax policy over the 27 moves, masked to the
    available ones, from a small MLP (ReLU, :class:`u2dmarkov.learn.networks.MLP`) on the joint
    observation, trained with :class:`u2dmarkov.learn.optim.Adam`.

    After each episode (a cut one too), for every UAV, with ``G_t = sum_{s >= t} rho^(s-t)
    r_s``, the loss ``-(1/L) sum_t (G_t - b_t) log pi(a_t | s_t)`` over the episode's ``L``
    cycles takes one Adam step.  The baseline ``b_t`` is an exponential moving average
    (factor ``baseline_decay``) of ``G_t`` at cycle ``t`` over past episodes (the start state
    is fixed, so cycle ``t`` is a good proxy of the state's value); it starts at the first
    returns seen at that cycle.  The usual ``rho^t`` weighting of the policy-gradient
    theorem is omitted (the common practical variant).  Randomness from one generator
    ``default_rng(seed)``: first one seed per UAV for its initial weights, then one sampled
    action per cycle and UAV (in agent order).  The greedy action is the most probable
    available move (:func:`u2dmarkov.game.policies.masked_argmax` of the logits).  The training
    loss statistic is the loss above.

    Parameters
    ----------
    agent_names : sequence of str
    obs_dim : int
        Length of the joint observation.
    horizon : int
        The longest episode (the environment's ``max_cycles``): the baseline's length.
    config : PGConfig, optional
    seed : int
    discount : float, optional
        ``rho``; by default the first environment's ``params.discount``.

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> from u2dmarkov.game.env import LatticeEnv
    >>> from u2dmarkov.learn.training import train
    >>> env = LatticeEnv.random(Params(n_uavs=1, cell_radius=40.0), seed=1, max_cycles=3)
    >>> learner = train(PGConfig(hidden=(8,)), env, budget=12, seed=0).learner
    >>> learner.history().discounted.shape
    (4, 1)
    """

    algo = "pg"
    CONFIG = PGConfig
    _FORMAT = "u2dmarkov.pg.PGLearner"
    _META_ARGS = ("obs_dim", "horizon")

    def __init__(self, agent_names, obs_dim, horizon, config=None, seed=0, *, discount=None):
        self._setup(agent_names, self._config(config), seed)
        self.obs_dim = as_int(obs_dim, "obs_dim", 1)
        self.horizon = as_int(horizon, "horizon", 1)
        self._discount = as_discount(discount)
        self.rng = np.random.default_rng(self.seed)
        sizes = (self.obs_dim, *self.config.hidden_sizes, N_ACTIONS)
        seeds = self.rng.integers(0, 2 ** 63, len(self.agent_names))
        self.nets = {a: MLP(sizes, np.random.default_rng(s))
                     for a, s in zip(self.agent_names, seeds)}
        self.optimizers = {a: Adam(self.nets[a].params, lr=self.config.lr)
                           for a in self.agent_names}
        n = len(self.agent_names)
        self.baseline = np.zeros((n, self.horizon))
        self.baseline_len = 0          # cycles 0 .. baseline_len - 1 have a baseline
        self._clear()

    @classmethod
    def from_env(cls, env, config=None, seed=0):
        """A learner for ``env``'s agents, observation size, horizon and discount."""
        as_lattice_env(env)
        return cls(env.possible_agents, env.observation_size, env.max_cycles, config, seed,
                   discount=env_discount(env))

    def _clear(self):
        self._xs, self._masks, self._acts, self._rews = [], {}, {}, {}
        for a in self.agent_names:
            self._masks[a], self._acts[a], self._rews[a] = [], [], []

    def _start_episode(self, train):
        self._clear()

    def act(self, obs, infos, greedy=False) -> dict:
        """Sampled (``greedy=False``, during training) or greedy actions of the agents in
        ``obs``."""
        return self._act(obs, infos, None if greedy else self.rng)

    def _act(self, obs, infos, rng):
        names = [a for a in self.agent_names if a in obs]
        masks = as_masks([infos[a]["action_mask"] for a in names], len(names), N_ACTIONS,
                         "infos[agent]['action_mask']")
        out = {}
        for k, a in enumerate(names):           # one sampled action per UAV, in agent order
            logits = self.nets[a].forward(obs[a])
            if rng is None:
                out[a] = int(masked_argmax_rows(logits[None], masks[k][None])[0])
            else:
                out[a] = int(rng.choice(N_ACTIONS, p=_masked_softmax(logits, masks[k])))
        return out

    def stochastic_policy(self, rng):
        """A policy ``policy(obs, infos)`` sampling from the softmax with ``rng`` (not the
        learner's generator)."""
        rng = as_rng(rng, "rng")
        return lambda obs, infos: self._act(obs, infos, rng)

    def _learn(self, obs, infos, actions, rewards, next_obs, terms, next_infos):
        if set(actions) != set(self.agent_names):
            raise ValueError(f"PG learns from whole episodes of the team: every agent must act "
                             f"in every cycle, got {sorted(actions)}")
        self._xs.append(obs[self.agent_names[0]])
        for a in self.agent_names:
            self._masks[a].append(np.asarray(infos[a]["action_mask"], bool))
            self._acts[a].append(actions[a])
            self._rews[a].append(rewards[a])
        return {}

    def _end_episode(self):
        if not self._xs:
            return {}
        rho, beta, names = self.discount, self.config.baseline_decay, self.agent_names
        x = np.array(self._xs)
        n_t = len(x)
        if n_t > self.horizon:
            raise ValueError(f"an episode of {n_t} cycles is longer than the learner's "
                             f"horizon {self.horizon} (the environment's max_cycles)")
        g_all = np.zeros((len(names), n_t))
        for k, a in enumerate(names):
            r = np.array(self._rews[a])
            acc = 0.0
            for t in range(n_t - 1, -1, -1):
                acc = r[t] + rho * acc
                g_all[k, t] = acc
        base = self.baseline[:, :n_t]
        if n_t > self.baseline_len:          # first visits of these cycles: b_t = G_t
            base[:, self.baseline_len:] = g_all[:, self.baseline_len:]
            self.baseline_len = n_t
        adv = g_all - base
        self.baseline[:, :n_t] = beta * base + (1.0 - beta) * g_all
        losses = {}
        for k, a in enumerate(names):
            net = self.nets[a]
            pi = _masked_softmax(net.forward(x), np.array(self._masks[a]))
            acts = np.array(self._acts[a])
            onehot = np.zeros_like(pi)
            onehot[np.arange(n_t), acts] = 1.0
            p_taken = np.maximum(pi[np.arange(n_t), acts], np.finfo(float).tiny)
            losses[a] = float(-np.mean(adv[k] * log(p_taken)))
            grad_out = ((pi - onehot) * adv[k][:, None] / n_t).astype(np.float32)
            self.optimizers[a].step(net.backward(grad_out))
        self._clear()
        return losses

    def policy_arrays(self) -> dict:
        """The policy networks' parameters, ``{"net.<agent>": ...}``."""
        return {f"net.{a}": net.params for a, net in self.nets.items()}

    def _state(self):
        arrays = dict(self.policy_arrays())
        for a, opt in self.optimizers.items():
            arrays.update({f"opt.{a}.{k}": v for k, v in opt.state_arrays().items()})
        arrays["baseline"] = self.baseline
        meta = {"rng": rng_state(self.rng), "baseline_len": self.baseline_len,
                "opt_t": [int(self.optimizers[a].t) for a in self.agent_names]}
        return meta, arrays

    def _restore(self, meta, reader):
        own = dict(self.policy_arrays())
        for a, opt in self.optimizers.items():
            own.update({f"opt.{a}.{k}": v for k, v in opt.state_arrays().items()})
        own["baseline"] = self.baseline
        for key, arr in own.items():
            arr[...] = reader.array(key, arr.shape, arr.dtype)
            if key.endswith(".v"):                   # Adam's second moments
                reader.nonneg(key, arr)
        self.baseline_len = reader.meta_get(meta, "baseline_len", int, lo=0)
        if self.baseline_len > self.horizon:
            reader.fail(f"baseline_len {self.baseline_len} exceeds the horizon {self.horizon}")
        episodes = reader.meta_get(meta, "episode", int, lo=0)
        for a, t in zip(self.agent_names, reader.counts(meta, "opt_t", len(self.agent_names))):
            if t != episodes:
                reader.fail(f"metadata opt_t = {t} of {a!r} differs from the {episodes} "
                            f"episodes (one Adam step per episode)")
            self.optimizers[a].t = t
        self.rng = rng_from_state(reader.meta_get(meta, "rng", dict), reader)

    @classmethod
    def _check_sizes(cls, meta, reader, names, config):
        sizes = (reader.meta_get(meta, "obs_dim", int, lo=1), *config.hidden_sizes, N_ACTIONS)
        n_params = sum((a + 1) * b for a, b in zip(sizes[:-1], sizes[1:]))
        reader.expect_shapes({"baseline": (len(names), reader.meta_get(meta, "horizon", int,
                                                                       lo=1)),
                              **{f"net.{a}": (n_params,) for a in names}})
