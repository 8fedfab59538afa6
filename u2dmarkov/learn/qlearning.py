"""The deep Q-learning core shared by the independent learners of Algorithm 1
(:mod:`u2dmarkov.learn.dqn`) and the cooperative ones (:mod:`u2dmarkov.learn.coop`).

Reading order: action selection (:func:`epsilon_greedy` and its kernel), the pieces of the
TD target and loss (masked max, bootstrap, gather/scatter of the taken actions), the TD loss
of one network (:func:`td_loss_and_grad`) and its kernel, and :class:`DQNCore`, ``A``
independent deep Q-learners on stacked networks that update in one batched pass.  The
decisions they implement (target, loss, exploration, learning rate, ties, the team's
batched update, divergence) are :mod:`u2dmarkov.learn.dqn`'s.

The kernels (``*_rows``, ``*_into`` and the gather/scatter helpers) take validated arrays and
check nothing; the public functions :func:`epsilon_greedy` and :func:`td_loss_and_grad`
validate their inputs and run them.
"""
from __future__ import annotations

import math

import numpy as np

from ..game.policies import masked_argmax_rows
from ..util.checks import as_choice, as_mask, as_real, as_rng
from .losses import LOSSES, ExponentialSchedule, LinearSchedule, loss_and_grad
from .networks import MLP, MLPStack
from .optim import DivergenceError
from .replay import ReplayMemory

__all__ = ["epsilon_greedy", "epsilon_greedy_rows", "masked_max_into", "bootstrap_targets",
           "gather_actions", "scatter_actions", "as_actions", "td_loss_and_grad",
           "td_loss_grad_rows", "DQNCore"]

_ALL = slice(None)


# =======================================================================================
# Action selection
# =======================================================================================
def epsilon_greedy(q, mask, epsilon, rng) -> int:
    """With probability ``epsilon`` a uniform available action, else :func:`masked_argmax`.

    Draws exactly one uniform from ``rng`` per call, plus one integer when exploring.

    Examples
    --------
    >>> import numpy as np
    >>> from u2dmarkov.learn.qlearning import epsilon_greedy
    >>> epsilon_greedy([0.0, 9.0, 1.0], [True, False, True], 0.0, np.random.default_rng(0))
    2
    """
    qa = np.asarray(q, dtype=float)
    if qa.ndim != 1:
        raise ValueError(f"q must be a vector of action values, got shape {qa.shape}")
    m = as_mask(mask, qa.size)
    eps = as_real(epsilon, "epsilon", 0.0, 1.0)
    return int(epsilon_greedy_rows(qa[None, :], m[None, :], [eps], [as_rng(rng)])[0])


def epsilon_greedy_rows(q, masks, epsilons, rngs):
    """Kernel of :func:`epsilon_greedy` (validated inputs, no checks): per row ``i`` of the
    2-D ``q``, ``masks`` one uniform from ``rngs[i]``; below ``epsilons[i]`` a uniform
    available action (one more integer drawn), else the masked argmax.  Rows in order."""
    out = masked_argmax_rows(q, masks)
    for i, (eps, rng) in enumerate(zip(epsilons, rngs)):
        if rng.random() < eps:
            valid = np.flatnonzero(masks[i])
            out[i] = valid[rng.integers(valid.size)]
    return out


def masked_max_into(q, mask, invalid, out):
    """``out = max over the last axis of q where mask`` (validated inputs, no checks; every
    row has an available action); ``q`` is scratch (overwritten), ``invalid`` a bool
    buffer of ``mask``'s shape."""
    np.logical_not(mask, out=invalid)
    np.copyto(q, -np.inf, where=invalid)
    np.max(q, axis=-1, out=out)
    return out


def bootstrap_targets(reward, terminal, discount, value):
    """``r + rho (1 - terminal) value``: the TD target from the next state's value
    (validated inputs, no checks; ``value`` is the masked max of the target network)."""
    return reward + discount * np.where(terminal, 0.0, value).astype(value.dtype)


def gather_actions(q, actions):
    """``q[..., actions]`` elementwise: ``(R, D, n_actions), (R, D) -> (R, D)`` (validated
    inputs, no checks)."""
    return np.take_along_axis(q, actions[..., None], axis=-1)[..., 0]


def scatter_actions(grad_out, actions, g):
    """``grad_out = 0`` except ``grad_out[..., actions] = g`` (``g`` broadcast to actions;
    validated inputs, no checks): the loss gradient with respect to all Q-values from the
    one with respect to the taken actions' values."""
    grad_out.fill(0.0)
    np.put_along_axis(grad_out, actions[..., None],
                      np.broadcast_to(g, actions.shape)[..., None], axis=-1)


# =======================================================================================
# The TD loss
# =======================================================================================
def td_loss_and_grad(net: MLP, obs, actions, targets, loss="mse", huber_delta=1.0):
    """Loss of ``Q(s, a)`` against targets ``y`` and its gradient w.r.t. ``net.params``.

    ``value = mean(l(Q(s_j, a_j) - y_j))`` over the batch; the gradient is left in
    ``net.grad`` (returned as well).  This is the kernel every DQN update runs.

    Parameters
    ----------
    net : MLP
    obs : array_like, shape (B, input)
    actions : array_like of int, shape (B,)
    targets : array_like, shape (B,)
    loss : {"mse", "huber"}
    huber_delta : float

    Returns
    -------
    value : float
    grad : ndarray
        ``net.grad``.
    """
    if not isinstance(net, MLP):
        raise TypeError(f"net must be an MLP, got {type(net).__name__}")
    x = np.asarray(obs, dtype=net.dtype)
    if x.ndim != 2 or x.shape[1] != net.sizes[0] or x.shape[0] < 1:
        raise ValueError(f"obs must have shape (B, {net.sizes[0]}), got {x.shape}")
    a = as_actions(actions, (x.shape[0],), net.sizes[-1])
    y = np.asarray(targets, dtype=net.dtype)
    if y.shape != (x.shape[0],):
        raise ValueError(f"targets must have shape ({x.shape[0]},), got {y.shape}")
    as_choice(loss, "loss", LOSSES)
    delta = as_real(huber_delta, "huber_delta", 0.0, lo_open=True)
    ws = net.stack._workspace(x.shape[0], shared=True)
    ws.x[0, :, :-1] = x
    grad_out = np.zeros((1, x.shape[0], net.sizes[-1]), net.dtype)
    value = td_loss_grad_rows(net.stack, ws, _ALL, a[None], y[None], loss, delta, grad_out)
    return float(value[0]), net.grad


def as_actions(actions, shape, n_actions):
    """``actions`` as int64 action indices of ``shape``, each in ``[0, n_actions)``
    (``ValueError`` otherwise)."""
    a = np.asarray(actions)
    if a.shape != shape or a.dtype.kind not in "iu" or np.any((a < 0) | (a >= n_actions)):
        raise ValueError(f"actions must be integers in [0, {n_actions}) of shape {shape}, "
                         f"got {a!r}")
    return a.astype(np.int64)


def td_loss_grad_rows(nets, ws, rows, actions, y, loss, delta, grad_out):
    """Kernel of :func:`td_loss_and_grad` (validated inputs, no checks): forward of the
    networks ``rows`` (a slice) of the :class:`~u2dmarkov.learn.networks.MLPStack` ``nets``
    on ``ws.x`` (filled by the caller), per-network mean loss of ``Q(s, a) - y``, backward
    into their rows of ``nets.grad``; returns the losses."""
    q = nets._forward(ws, rows)
    values, g = loss_and_grad(gather_actions(q, actions) - y, loss, delta)
    scatter_actions(grad_out, actions, g)
    nets._backward(grad_out, rows)
    return values


# =======================================================================================
# The learners' core: A independent deep Q-learners with stacked networks
# =======================================================================================
class DQNCore:
    """``A`` independent deep Q-learners (Algorithm 1) sharing only their storage.

    Learner ``k`` owns row ``k`` of the stacked online and target networks, of the
    optimiser's state and of the update buffers, the replay memory ``memories[k]``, the
    generator ``rngs[k]`` and the counters ``steps[k]``, ``updates[k]``.  All learners that
    update in a cycle do so in one pass (one kernel call per layer over the rows).  What
    every deep Q-learner is built on: :class:`u2dmarkov.learn.dqn.DQNAgent` (one row),
    :class:`u2dmarkov.learn.dqn.MultiAgentDQN` (a row per UAV),
    :class:`u2dmarkov.learn.coop.SharedDQN` (one row, pooled) and
    :class:`u2dmarkov.learn.coop.VDN` (a row per UAV, no per-row memories).

    Parameters
    ----------
    obs_dim, n_actions : int
        Validated sizes of the network's input and output.
    config : u2dmarkov.learn.dqn.DQNConfig
        The learners' settings (any configuration of the DQN family).
    rngs : sequence of numpy.random.Generator
        One generator per learner (``A = len(rngs)``): initial weights, exploration,
        mini-batches.
    discount : float or None
        ``rho`` of the TD targets (``None`` until known; needed by the first update).
    memories : bool
        Give every learner a :class:`~u2dmarkov.learn.replay.ReplayMemory` (``False``: the
        caller keeps its own, as VDN's joint memory).
    labels : sequence of str, optional
        The learners' names in error messages.
    """

    def __init__(self, obs_dim, n_actions, config, rngs, discount, memories=True, labels=None):
        self.config = cfg = config
        self.obs_dim, self.n_actions = obs_dim, n_actions
        self.rngs = list(rngs)
        n = len(self.rngs)
        self.labels = [f"learner {k}" for k in range(n)] if labels is None else list(labels)
        self.online = MLPStack(cfg.layer_sizes(obs_dim, n_actions), self.rngs)
        self.target = self.online.copy()
        self.optimizer = cfg.make_optimizer(self.online.params)
        self.memories = [ReplayMemory(cfg.memory_size, obs_dim, n_actions)
                         for _ in range(n)] if memories else None
        self.epsilon_schedule = LinearSchedule(cfg.epsilon_start, cfg.epsilon_end,
                                               cfg.epsilon_decay_steps)
        self.lr_schedule = ExponentialSchedule(cfg.lr, cfg.lr_decay)
        self.discount = discount
        self.steps = np.zeros(n, np.int64)
        self.updates = np.zeros(n, np.int64)
        d = cfg.batch_size
        self._ws_act = self.online._workspace(1)
        self._ws_online = self.online._workspace(d)
        self._ws_target = self.target._workspace(d)
        self._index = np.zeros((n, d), np.int64)
        self._action = np.zeros((n, d), np.int64)
        self._reward = np.zeros((n, d), np.float32)
        self._next_mask = np.zeros((n, d, n_actions), bool)
        self._invalid = np.zeros((n, d, n_actions), bool)
        self._terminal = np.zeros((n, d), bool)
        self._qmax = np.zeros((n, d), np.float32)        # max_{a'} Q_hat(s', a')
        self._grad_out = np.zeros((n, d, n_actions), np.float32)

    @property
    def n_learners(self):
        return len(self.rngs)

    def q_values(self, obs):
        """``Q_k(obs[k], .)`` for every learner: ``(A, obs_dim) -> (A, n_actions)`` (a view
        of a scratch buffer)."""
        ws = self._ws_act
        ws.x[:, 0, :-1] = obs
        return self.online._forward(ws)[:, 0, :]

    def act(self, obs, masks, live, greedy):
        """Actions of the learners ``live`` (bool ``(A,)``) for ``obs``, ``masks``; explorers
        advance their epsilon schedule."""
        q = self.q_values(obs)
        rows = np.flatnonzero(live)
        if greedy:
            return masked_argmax_rows(q[rows], masks[rows]), rows
        eps = [self.epsilon_schedule(s) for s in self.steps[rows]]
        self.steps[rows] += 1
        return epsilon_greedy_rows(q[rows], masks[rows], eps, [self.rngs[k] for k in rows]), rows

    def update(self, active):
        """One gradient step of every learner in ``active`` (bool ``(A,)``) whose memory holds
        ``learning_starts`` transitions; returns the losses (NaN for the others)."""
        ready = np.asarray(active) & (np.array([len(m) for m in self.memories])
                                      >= self.config.learning_starts)
        losses = np.full(self.n_learners, np.nan)
        if ready.all():
            losses[:] = self._update_rows(slice(0, self.n_learners))
        else:
            for k in np.flatnonzero(ready):
                losses[k] = self._update_rows(slice(k, k + 1))[0]
        return losses

    def _update_rows(self, rows):
        cfg = self.config
        ks = range(*rows.indices(self.n_learners))
        self._sample(ks)                                 # Algorithm 1, line 8
        y = self._targets(rows)                          # line 9
        values = td_loss_grad_rows(self.online, self._ws_online, rows, self._action[rows], y,
                               cfg.loss, cfg.huber_delta, self._grad_out[rows])
        if not np.isfinite(values).all():
            raise DivergenceError(self._diverged(ks, values))
        try:
            self.optimizer.step(self.online.grad, self.lr_rows(rows), rows=rows)   # line 10
        except DivergenceError as exc:
            raise DivergenceError(f"{exc} (rows {list(ks)}: {[self.labels[k] for k in ks]})"
                                  ) from None
        self.updates[rows] += 1
        self.copy_targets(rows)
        return values

    def _sample(self, ks):
        """Mini-batches of the learners ``ks`` into the update buffers (slots drawn in
        ``_index``)."""
        for k in ks:
            self._index[k] = self.memories[k].sample_into(
                self.rngs[k], self.config.batch_size, self._ws_online.x[k, :, :-1],
                self._action[k], self._reward[k], self._ws_target.x[k, :, :-1],
                self._next_mask[k], self._terminal[k])

    def _targets(self, rows):
        """``y = r + rho (1 - terminal) max_{a' available in s'} Q_hat(s', a')`` of the rows'
        sampled batches."""
        q_next = self.target._forward(self._ws_target, rows)         # scratch view
        masked_max_into(q_next, self._next_mask[rows], self._invalid[rows], self._qmax[rows])
        return bootstrap_targets(self._reward[rows], self._terminal[rows], self.rho(),
                          self._qmax[rows])

    def rho(self):
        """The discount, which must be known before the first update."""
        if self.discount is None:
            raise ValueError("the learner has no discount yet: run it on an environment "
                             "(the discount is env.params.discount) or pass discount=")
        return self.discount

    def copy_targets(self, rows):
        """Target networks of ``rows`` whose update count is a multiple of ``tau`` become
        copies of the online ones."""
        for k in range(*rows.indices(self.n_learners)):
            if self.updates[k] % self.config.target_update == 0:
                np.copyto(self.target.params[k], self.online.params[k])

    def lr_rows(self, rows):
        """Learning rates ``lr * lr_decay ** updates`` of ``rows`` (the schedule's)."""
        return self.lr_schedule(self.updates[rows])

    def _diverged(self, ks, values):
        bad = [k for k, v in zip(ks, values) if not math.isfinite(v)]
        k = bad[0]
        return (f"{self.labels[k]}: the TD loss is {values[k - ks[0]]} at update "
                f"{int(self.updates[k]) + 1} (learning rate {self.lr_schedule(self.updates[k]):g})"
                f"; training diverged (too large a learning rate or rewards?)")

