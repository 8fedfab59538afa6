"""Cooperative deep Q-learning baselines in NumPy: parameter sharing and VDN.

Beside the independent learners of Algorithm 1 (:class:`u2dmarkov.learn.dqn.MultiAgentDQN`) a
reviewer expects the two standard cooperative deep baselines:

* :class:`SharedDQN` -- **parameter sharing** (Gupta, Egorov, Kochenderfer 2017): one
  Q-network for all UAVs; UAV ``k`` feeds it the joint observation with its one-hot id
  appended, ``Q(s, e_k, a_k)``, and learns from its own reward.
* :class:`VDN` -- **value decomposition networks** (Sunehag et al. 2018): one network per
  UAV, summed into a team value ``Q_tot(s, a) = sum_k Q_k(s, a_k)`` trained on the team
  reward ``r = sum_k r_k``.  The joint greedy action is each UAV's greedy action, and the
  joint masked max of the target is the sum of the per-UAV masked maxes:
  ``y = r + rho (1 - terminal) sum_k max_{a'_k available to k in s'} Q_hat_k(s', a'_k)``.

Both are :class:`u2dmarkov.learn.dqn.TeamLearner` subclasses: the same constructor,
``act``, :meth:`~u2dmarkov.learn.learner.Learner.run_episode`, statistics
(:class:`~u2dmarkov.learn.learner.History`) and bit-for-bit checkpoints as
:class:`~u2dmarkov.learn.dqn.MultiAgentDQN`; train them with
``u2dmarkov.learn.training.train("vdn", env, budget, seed)``.  They take every setting
from a :class:`~u2dmarkov.learn.dqn.DQNConfig`
(:class:`SharedDQNConfig`, :class:`VDNConfig`: the same fields) and the discount from the
environment (``env.params.discount``).

Decisions (where the literature leaves a choice):

* **Equal budgets.**  :class:`SharedDQN` pools the UAVs' transitions in one memory of
  ``A * M`` and makes one update per cycle on a mini-batch of ``A * D``, starting after
  ``A * learning_starts`` transitions: per cycle it sees as many transitions, and makes as
  many Adam steps, as each of the ``A`` independent learners (the same data and
  gradient-sample budget).  :class:`VDN` stores one joint transition per cycle (memory
  ``M``) and makes one update on ``D`` of them.
* **Exploration.**  Each UAV explores epsilon-greedily on its own Q-values (VDN) or on the
  shared network's (SharedDQN); the schedule advances once per cycle.  SharedDQN draws
  exploration and mini-batches from one generator; VDN gives every UAV its own generator
  for exploration (as the independent learners) and the team one for mini-batches.
* **Episodes.**  VDN learns the team's joint action, so every agent must act in every
  cycle, and a transition is terminal only when all agents terminate together (anything
  else raises ``ValueError``).
* **Loss statistics.**  Both learners have one loss per update (the shared network's, the
  team's); :attr:`~u2dmarkov.learn.learner.History.mean_loss` repeats it in every agent's column.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..game.policies import masked_argmax_rows
from ..util.checkpoint import rng_from_state, rng_state
from ..util.checks import as_choice, as_mask, as_obs, as_real
from .dqn import (DQNAgent, DQNConfig, TeamLearner, action_mask_of,
                  check_learner_sizes, restore_optimizer_array)
from .losses import LOSSES, loss_and_grad
from .networks import MLPStack
from .optim import DivergenceError
from .qlearning import (DQNCore, as_actions, bootstrap_targets, epsilon_greedy_rows,
                        gather_actions, masked_max_into, scatter_actions)
from .replay import RingBuffer, Transition

__all__ = ["SharedDQNConfig", "VDNConfig", "SharedDQN", "VDN", "vdn_targets",
           "vdn_loss_and_grad"]

_ALL = slice(None)


@dataclass(frozen=True)
class SharedDQNConfig(DQNConfig):
    """The hyper-parameters of :class:`SharedDQN` (``algo = "shared_dqn"``): the fields of
    :class:`~u2dmarkov.learn.dqn.DQNConfig`, per UAV (the pooled memory and batch of the module
    docstring are derived from them)."""

    algo = "shared_dqn"


@dataclass(frozen=True)
class VDNConfig(DQNConfig):
    """The hyper-parameters of :class:`VDN` (``algo = "vdn"``): the fields of
    :class:`~u2dmarkov.learn.dqn.DQNConfig`."""

    algo = "vdn"


# =======================================================================================
# Parameter sharing
# =======================================================================================
class SharedDQN(TeamLearner):
    """Parameter-shared deep Q-learning: one network ``Q(s, e_k, a)`` for all UAVs.

    The input is the joint observation with the one-hot id ``e_k`` of the acting UAV
    appended (``obs_dim + A`` entries); everything else is the DQN of Algorithm 1 with the
    pooled memory and batch of the module docstring.  Parameters: see
    :class:`~u2dmarkov.learn.dqn.TeamLearner`.

    Attributes
    ----------
    learner : DQNAgent
        The shared learner (its memory holds the pooled transitions).
    pooled_config : DQNConfig
        ``config`` with the memory, batch and learning start scaled by ``A``.

    Examples
    --------
    >>> from u2dmarkov.learn.coop import SharedDQN
    >>> from u2dmarkov.learn.dqn import DQNConfig
    >>> team = SharedDQN(["uav_0", "uav_1"], obs_dim=6, config=DQNConfig(hidden=1))
    >>> team.learner.online.sizes, team.pooled_config.batch_size
    ((8, 250, 27), 100)
    """

    algo = "shared_dqn"
    CONFIG = SharedDQNConfig
    _FORMAT = "u2dmarkov.coop.SharedDQN"

    def _build(self, discount):
        a = len(self.agent_names)
        cfg = self.config
        self.pooled_config = cfg.replace(memory_size=a * cfg.memory_size,
                                         batch_size=a * cfg.batch_size,
                                         learning_starts=a * cfg.learning_starts)
        self._core = DQNCore(self.obs_dim + a, self.n_actions, self.pooled_config,
                              [np.random.default_rng(np.random.SeedSequence(self.seed))],
                              discount, labels=["the shared network"])
        self.learner = DQNAgent._of(self._core, 0)
        self._ids = np.eye(a, dtype=np.float32)

    def _inputs(self, obs, rows):
        """The shared network's inputs ``[obs_k, e_k]`` of the agents ``rows``."""
        return np.concatenate([obs, self._ids[rows]], axis=1)

    def act(self, obs, infos, greedy=False) -> dict:
        """Actions for every agent in ``obs`` (the mask from ``infos[name]["action_mask"]``)."""
        x, masks, live = self._live(obs, infos)
        rows = np.flatnonzero(live)
        net = self._core.online
        ws = net._workspace(rows.size, shared=True)
        ws.x[0, :, :-1] = self._inputs(x[rows], rows)
        q = net._forward(ws)[0]
        if greedy:
            actions = masked_argmax_rows(q, masks[rows])
        else:
            eps = self.learner.epsilon
            self._core.steps[0] += 1
            actions = epsilon_greedy_rows(q, masks[rows], [eps] * rows.size,
                                      [self.learner.rng] * rows.size)
        return {self.agent_names[k]: int(a) for k, a in zip(rows, actions)}

    def _learn(self, obs, infos, actions, rewards, next_obs, terms, next_infos):
        for name, action in actions.items():
            k = self._index[name]
            terminal = bool(terms[name])
            mask = None if terminal else action_mask_of(next_infos, name)
            self.learner.observe(Transition(
                np.concatenate([np.asarray(obs[name], float), self._ids[k]]), action,
                float(rewards[name]),
                np.concatenate([np.asarray(next_obs[name], float), self._ids[k]]),
                mask, terminal))
        loss = self.learner.update()
        return {n: loss for n in self.agent_names}

    def _state(self):
        meta, arrays = self.learner._state("shared.")
        return {"learner": meta}, arrays

    def _restore(self, meta, reader):
        self.learner._restore(reader.meta_get(meta, "learner", dict), reader, "shared.")

    @classmethod
    def _check_sizes(cls, meta, reader, names, config):
        a = len(names)
        check_learner_sizes(reader, config, reader.meta_get(meta, "obs_dim", int, lo=1) + a,
                            reader.meta_get(meta, "n_actions", int, lo=1), ("shared.",),
                            pooled=a)


# =======================================================================================
# Value decomposition
# =======================================================================================
def vdn_targets(target_nets, next_obs, next_masks, rewards, terminal, discount):
    """VDN targets ``y = r + rho (1 - terminal) sum_k max_{a' available to k} Q_hat_k(s'_k, a')``.

    Parameters
    ----------
    target_nets : MLPStack
        The ``A`` target networks.
    next_obs : array_like, shape (A, D, obs_dim)
        Each agent's next observation per transition.
    next_masks : array_like of bool, shape (A, D, n_actions)
        Actions available to each agent in ``s'`` (at least one per row).
    rewards : array_like, shape (D,)
        Team rewards ``r = sum_k r_k``.
    terminal : array_like of bool, shape (D,)
    discount : float
        ``rho`` in [0, 1].

    Returns
    -------
    ndarray, shape (D,)

    Examples
    --------
    >>> import numpy as np
    >>> from u2dmarkov.learn.networks import MLPStack
    >>> from u2dmarkov.learn.coop import vdn_targets
    >>> nets = MLPStack((1, 2), [np.random.default_rng(0), np.random.default_rng(1)])
    >>> nets.params[...] = 0.0
    >>> nets.biases[0][...] = [[1.0, 5.0], [2.0, 3.0]]      # Q_0 = (1, 5), Q_1 = (2, 3)
    >>> masks = np.array([[[True, False]], [[True, True]]])  # agent 0 may not take action 1
    >>> vdn_targets(nets, np.zeros((2, 1, 1)), masks, [0.5], [False], 0.9).tolist()
    [4.099999904632568]
    """
    nets, x, masks, r, term = _vdn_batch(target_nets, next_obs, next_masks, rewards, terminal)
    ws = nets._workspace(x.shape[1])
    ws.x[:, :, :-1] = x
    qmax = np.zeros(masks.shape[:2], nets.dtype)
    return _vdn_targets(nets, ws, masks, np.zeros_like(masks), qmax, r, term,
                        as_real(discount, "discount", 0.0, 1.0))


def vdn_loss_and_grad(nets, obs, actions, targets, loss="mse", huber_delta=1.0):
    """Loss of ``Q_tot(s, a) = sum_k Q_k(s_k, a_k)`` against targets ``y``, and its gradient.

    ``value = mean_j l(Q_tot(s_j, a_j) - y_j)``; the gradient w.r.t. every network's
    parameters is left in ``nets.grad`` (returned as well).  This is the kernel of
    :class:`VDN`'s update.

    Parameters
    ----------
    nets : MLPStack
        The ``A`` online networks.
    obs : array_like, shape (A, D, obs_dim)
    actions : array_like of int, shape (A, D)
    targets : array_like, shape (D,)
    loss : {"mse", "huber"}
    huber_delta : float

    Returns
    -------
    value : float
    grad : ndarray, shape (A, n)
    """
    nets, x, _, y, _ = _vdn_batch(nets, obs, None, targets, None)
    a = as_actions(actions, x.shape[:2], nets.sizes[-1])
    as_choice(loss, "loss", LOSSES)
    delta = as_real(huber_delta, "huber_delta", 0.0, lo_open=True)
    ws = nets._workspace(x.shape[1])
    ws.x[:, :, :-1] = x
    grad_out = np.zeros((*x.shape[:2], nets.sizes[-1]), nets.dtype)
    return float(_vdn_loss_grad(nets, ws, a, y, loss, delta, grad_out)), nets.grad


def _vdn_batch(nets, obs, masks, values, terminal):
    """Validate the arrays of :func:`vdn_targets` / :func:`vdn_loss_and_grad`."""
    if not isinstance(nets, MLPStack):
        raise TypeError(f"nets must be an MLPStack, got {type(nets).__name__}")
    x = np.asarray(obs, dtype=nets.dtype)
    if x.ndim != 3 or x.shape[0] != nets.n_nets or x.shape[2] != nets.sizes[0] or \
            x.shape[1] < 1:
        raise ValueError(f"observations must have shape ({nets.n_nets}, D, {nets.sizes[0]}), "
                         f"got {x.shape}")
    d = x.shape[1]
    v = np.asarray(values, dtype=nets.dtype)
    if v.shape != (d,):
        raise ValueError(f"rewards/targets must have shape ({d},), got {v.shape}")
    m = None
    if masks is not None:
        m = np.asarray(masks)
        if m.dtype != np.bool_ or m.shape != (*x.shape[:2], nets.sizes[-1]) or \
                not m.any(axis=-1).all():
            raise ValueError(f"next_masks must be boolean of shape "
                             f"{(*x.shape[:2], nets.sizes[-1])} with an available action "
                             f"per row, got {m.dtype} {m.shape}")
    t = None
    if terminal is not None:
        t = np.asarray(terminal)
        if t.dtype != np.bool_ or t.shape != (d,):
            raise ValueError(f"terminal must be boolean of shape ({d},), got {t.dtype} "
                             f"{t.shape}")
    return nets, x, m, v, t


def _vdn_targets(nets, ws, masks, invalid, qmax, rewards, terminal, discount):
    """Kernel of :func:`vdn_targets` on ``ws.x`` (filled by the caller)."""
    q_next = nets._forward(ws)                                        # scratch view
    masked_max_into(q_next, masks, invalid, qmax)
    return bootstrap_targets(rewards, terminal, discount, qmax.sum(axis=0))


def _vdn_loss_grad(nets, ws, actions, y, loss, delta, grad_out):
    """Kernel of :func:`vdn_loss_and_grad`: every agent's ``Q_k(s, a_k)`` gets the
    derivative of the team loss with respect to ``Q_tot``."""
    q = nets._forward(ws)
    value, g = loss_and_grad(gather_actions(q, actions).sum(axis=0) - y, loss, delta)
    scatter_actions(grad_out, actions, g)
    nets._backward(grad_out)
    return value


class _JointMemory(RingBuffer):
    """Replay of joint transitions: every agent's observation, action, next observation and
    next mask, the team reward, the team's terminal flag."""

    def __init__(self, capacity, n_agents, obs_dim, n_actions):
        super().__init__(capacity, {"obs": ((n_agents, obs_dim), np.float32),
                                    "action": ((n_agents,), np.int64),
                                    "reward": ((), np.float32),
                                    "next_obs": ((n_agents, obs_dim), np.float32),
                                    "next_mask": ((n_agents, n_actions), bool),
                                    "terminal": ((), bool)})


class VDN(TeamLearner):
    """Value decomposition networks: ``Q_tot = sum_k Q_k(s, a_k)`` on the team reward.

    One network per UAV (stacked: the ``A`` networks are one
    :class:`~u2dmarkov.learn.networks.MLPStack` with one optimiser), one replay memory of
    joint transitions, the target of the module docstring.  Parameters: see
    :class:`~u2dmarkov.learn.dqn.TeamLearner`.

    Attributes
    ----------
    online, target : MLPStack
    optimizer : Adam or SGD
    memory
        The joint replay memory (arrays ``obs (M, A, obs_dim)``, ``action (M, A)``,
        ``reward (M,)``, ``next_obs``, ``next_mask (M, A, n_actions)``, ``terminal (M,)``).
    rng : numpy.random.Generator
        The mini-batch generator.

    Examples
    --------
    >>> from u2dmarkov.learn.coop import VDN
    >>> from u2dmarkov.learn.dqn import DQNConfig
    >>> team = VDN(["uav_0", "uav_1"], obs_dim=6, config=DQNConfig(hidden=1))
    >>> team.online.params.shape
    (2, 8527)
    """

    algo = "vdn"
    CONFIG = VDNConfig
    _FORMAT = "u2dmarkov.coop.VDN"

    def _build(self, discount):
        a = len(self.agent_names)
        cfg = self.config
        children = np.random.SeedSequence(self.seed).spawn(a + 1)
        self._core = DQNCore(self.obs_dim, self.n_actions, cfg,
                              [np.random.default_rng(c) for c in children[:a]], discount,
                              memories=False, labels=self.agent_names)
        self.rng = np.random.default_rng(children[a])
        self.memory = _JointMemory(cfg.memory_size, a, self.obs_dim, self.n_actions)
        core = self._core
        self.online, self.target, self.optimizer = core.online, core.target, core.optimizer

    @property
    def steps(self) -> int:
        """Exploratory team actions so far (position of the epsilon schedule)."""
        return int(self._core.steps[0])

    @property
    def updates(self) -> int:
        """Gradient updates so far (position of the learning-rate schedule)."""
        return int(self._core.updates[0])

    def act(self, obs, infos, greedy=False) -> dict:
        """Actions for every agent in ``obs`` (the mask from ``infos[name]["action_mask"]``)."""
        x, masks, live = self._live(obs, infos)
        actions, rows = self._core.act(x, masks, live, greedy)
        return {self.agent_names[k]: int(a) for k, a in zip(rows, actions)}

    def _learn(self, obs, infos, actions, rewards, next_obs, terms, next_infos):
        if set(actions) != set(self.agent_names):
            raise ValueError(f"VDN learns the team's joint action: every agent must act in "
                             f"every cycle, got actions of {sorted(actions)} for the team "
                             f"{list(self.agent_names)}")
        done = [bool(terms[n]) for n in self.agent_names]
        if any(done) and not all(done):
            raise ValueError("VDN needs the team to terminate together; terminated: "
                             f"{[n for n, d in zip(self.agent_names, done) if d]}")
        terminal = all(done)
        n_act = self.n_actions
        x = np.stack([as_obs(obs[n], self.obs_dim, f"obs[{n!r}]") for n in self.agent_names])
        nxt = np.stack([as_obs(next_obs[n], self.obs_dim, f"next_obs[{n!r}]")
                        for n in self.agent_names])
        masks = np.ones((len(self.agent_names), n_act), bool) if terminal else np.stack(
            [as_mask(action_mask_of(next_infos, n), n_act, f"next_infos[{n!r}]['action_mask']")
             for n in self.agent_names])
        a = as_actions([actions[n] for n in self.agent_names], (len(self.agent_names),),
                        n_act)
        team_reward = as_real(float(sum(float(rewards[n]) for n in self.agent_names)),
                              "team reward")
        self.memory.put(x, a, team_reward, nxt, masks, terminal)
        loss = self.update()
        return {n: loss for n in self.agent_names}

    def update(self):
        """One gradient step of the team on a mini-batch of joint transitions; returns the
        loss before the step, or ``None`` before ``config.learning_starts`` transitions.

        Raises :class:`~u2dmarkov.learn.optim.DivergenceError` on a non-finite loss, gradient or
        weight."""
        cfg, core, mem = self.config, self._core, self.memory
        if len(mem) < cfg.learning_starts:
            return None
        idx = mem.draw(self.rng, cfg.batch_size)
        np.copyto(core._ws_online.x[:, :, :-1], mem.obs[idx].transpose(1, 0, 2))
        np.copyto(core._ws_target.x[:, :, :-1], mem.next_obs[idx].transpose(1, 0, 2))
        np.copyto(core._action, mem.action[idx].T)
        np.copyto(core._next_mask, mem.next_mask[idx].transpose(1, 0, 2))
        y = _vdn_targets(core.target, core._ws_target, core._next_mask, core._invalid,
                         core._qmax, mem.reward[idx], mem.terminal[idx], core.rho())
        value = _vdn_loss_grad(core.online, core._ws_online, core._action, y, cfg.loss,
                               cfg.huber_delta, core._grad_out)
        if not math.isfinite(value):
            raise DivergenceError(f"VDN: the team TD loss is {value} at update "
                                  f"{self.updates + 1}; training diverged (too large a "
                                  f"learning rate or rewards?)")
        try:
            core.optimizer.step(core.online.grad, core.lr_rows(_ALL))
        except DivergenceError as exc:
            raise DivergenceError(f"VDN: {exc} (rows: {list(self.agent_names)})") from None
        core.updates += 1
        core.copy_targets(_ALL)
        return float(value)

    def _state(self):
        core = self._core
        meta = {"steps": core.steps.tolist(), "updates": core.updates.tolist(),
                "opt_t": core.optimizer._t.tolist(),
                "rngs": [rng_state(r) for r in core.rngs], "rng": rng_state(self.rng),
                **self.memory.state()}
        arrays = {"online": core.online.params, "target": core.target.params,
                  **{f"opt.{k}": v for k, v in core.optimizer.state_arrays().items()},
                  **self.memory.arrays("mem.")}
        return meta, arrays

    def _restore(self, meta, reader):
        core = self._core
        for name, arr in (("online", core.online.params), ("target", core.target.params),
                          *((f"opt.{k}", v) for k, v in core.optimizer.state_arrays().items())):
            arr[...] = restore_optimizer_array(reader, name, arr)
        self.memory.restore(meta, reader, "mem.")
        a = len(self.agent_names)
        for key, dest in (("steps", core.steps), ("updates", core.updates),
                          ("opt_t", core.optimizer._t)):
            dest[...] = reader.counts(meta, key, a)
        if not np.array_equal(core.optimizer._t, core.updates):
            reader.fail(f"metadata opt_t = {core.optimizer._t.tolist()} differs from updates "
                        f"= {core.updates.tolist()} (one optimiser step per update)")
        rngs = reader.meta_get(meta, "rngs", list)
        if len(rngs) != a:
            reader.fail(f"metadata 'rngs' must hold {a} generator states")
        core.rngs[:] = [rng_from_state(r, reader, f"rngs[{k}]") for k, r in enumerate(rngs)]
        self.rng = rng_from_state(reader.meta_get(meta, "rng", dict), reader)

    @classmethod
    def _check_sizes(cls, meta, reader, names, config):
        check_learner_sizes(reader, config, reader.meta_get(meta, "obs_dim", int, lo=1),
                            reader.meta_get(meta, "n_actions", int, lo=1), joint=len(names))

