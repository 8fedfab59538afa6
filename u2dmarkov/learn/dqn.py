"""Multi-agent deep Q-learning in NumPy (Section V-D, Algorithm 1; settings of Section VII).

One learner per UAV learns ``Q_i(s, a_i)`` on the *joint* state ``s`` (all UAVs' positions)
with 27 outputs, one per lattice move, masked to the moves available at ``s``.
:class:`MultiAgentDQN` holds the learners of all UAVs; :func:`train_multi_agent` runs
Algorithm 1 on a PettingZoo-style parallel environment.  Everything is float32 NumPy; no
deep-learning framework is needed.  The cooperative variants (parameter sharing, VDN) are
in :mod:`u2dmarkov.learn.coop` and share this module's trainer (:class:`TeamLearner`); every
learner follows the protocol of :mod:`u2dmarkov.learn.learner`, and
:func:`u2dmarkov.learn.training.train` trains any of them on an environment-step budget.

Reading order (top to bottom): action selection, replay memory, configuration
(:class:`DQNConfig`), the learners' kernel (:class:`_DQNCore`), the single agent
(:class:`DQNAgent`), the team trainer (:class:`TeamLearner`), :class:`MultiAgentDQN`,
:func:`train_multi_agent`, checkpoints.  The network, optimisers,
losses and schedules are in :mod:`u2dmarkov.learn.nn` (re-exported here).

Decisions (``docs/decisions.md``; ``docs/errata.md`` for the paper's target):

* **Target.** ``y = r + rho * (1 - terminal) * max_{a' valid in s'} Q_hat(s', a')``.  The
  paper prints the target without ``rho``; we use the discount (docs/errata.md, erratum 3).
  The max runs over the actions available in ``s'`` only (the next state's mask is stored
  with the transition).  Truncation (end of the cycle budget) is *not* terminal: it
  bootstraps.
* **The discount comes from the environment**, ``rho = env.params.discount``
  (:class:`u2dmarkov.Params`), never from a second copy in the learner's configuration
  (:mod:`u2dmarkov.learn.learner`).  A trainer takes it from the first environment it runs on
  (or from ``discount=``) and keeps it in its checkpoints; an environment with another
  discount is refused (``ValueError``).
* **Loss.** The paper sums squared errors over the mini-batch; we take the *mean*
  (``"mse"``: ``mean(d**2)``; ``"huber"``: ``mean(0.5 d**2 if |d| <= delta else
  delta (|d| - delta/2))``).  With Adam the scale hardly matters; with SGD it rescales the
  learning rate by ``1/D``.
* **Exploration.** Epsilon decays linearly from ``epsilon_start`` to ``epsilon_end`` over
  ``epsilon_decay_steps`` exploratory :meth:`DQNAgent.act` calls (the paper: 1.0 -> 0.1,
  duration not given; default 3000).  A random action is uniform over the *available* moves.
* **Learning rate.** ``lr_t = lr * lr_decay ** t`` with ``t`` the number of gradient
  updates done (the paper: 1e-3, "decreases exponentially"; the rate is not given, default
  ``lr_decay = 0.9998`` per update, a half-life of about 3466 updates).  ``0 < lr <= 1``
  (:data:`u2dmarkov.util.checks.LR_MAX`).
* **Ties** in the masked argmax go to the *lowest* action index (deterministic;
  :func:`u2dmarkov.game.policies.masked_argmax`).
* **Replay** samples uniformly *with replacement*; updates start once the memory holds
  ``learning_starts`` transitions (default: one mini-batch).
* **The team updates together.**  The UAVs' networks are one :class:`~u2dmarkov.learn.nn.MLPStack`
  and one optimiser: every cycle each UAV stores its transition, then all UAVs make their
  gradient step at once (a batched matrix product per layer over the agent axis).  Each UAV
  still draws its mini-batch and its exploration from its own generator, so the result is
  the same as UAVs updating one after the other.
* **Divergence.**  A non-finite TD loss, gradient or weight stops training with
  :class:`~u2dmarkov.learn.nn.DivergenceError` naming the UAV; checkpoints holding non-finite
  arrays are refused on load.
* **Checkpoints** are ``.npz`` archives (never pickle) written atomically; they hold the
  whole training state (per learner: online and target networks, optimiser moments and
  step counts, replay memory, generator states, epsilon and learning-rate positions; the
  history and evaluation curve of :mod:`u2dmarkov.learn.learner`) so that a resumed run is
  bit-for-bit the uninterrupted one.  Files of v0.1.0, whose configuration carried the
  discount, still load: that discount becomes the trainer's and must match the
  environment's.
"""
from __future__ import annotations

from abc import abstractmethod
import math
import sys
import types
from dataclasses import dataclass
from typing import Callable, ClassVar, NamedTuple

import numpy as np

from ..util.checkpoint import CHECKPOINT_VERSION, atomic_savez, read_npz, rng_from_state, rng_state
from .learner import (STOP_TRAINING, ConfigBase, Learner, LearnerReader, _check_discount,
                      _env_discount, episode_seed, fit)
from .nn import (_LOSSES, _OPTIMIZERS, HIDDEN_PRESETS, MLP, SGD, Adam, DivergenceError,
                 ExponentialSchedule, LinearSchedule, MLPStack, _check_threshold, _loss,
                 as_hidden, hidden_sizes, huber_loss, make_optimizer, mse_loss)
from ..game.policies import masked_argmax_rows, masked_argmax
from ..util.checks import as_choice, as_int, as_lr, as_mask, as_obs, as_real, as_rng

__all__ = [
    "HIDDEN_PRESETS", "N_ACTIONS", "CHECKPOINT_VERSION", "DivergenceError",
    "MLP", "MLPStack", "Adam", "SGD", "mse_loss", "huber_loss",
    "LinearSchedule", "ExponentialSchedule",
    "masked_argmax", "epsilon_greedy",
    "Transition", "ReplayMemory", "DQNConfig", "DQNAgent", "td_loss_and_grad",
    "TeamLearner", "MultiAgentDQN", "train_multi_agent", "STOP_TRAINING",
]

#: Number of lattice moves ``{-Delta, 0, Delta}^3`` (the network's output size).
N_ACTIONS = 27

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
    >>> from u2dmarkov.learn.dqn import epsilon_greedy
    >>> epsilon_greedy([0.0, 9.0, 1.0], [True, False, True], 0.0, np.random.default_rng(0))
    2
    """
    qa = np.asarray(q, dtype=float)
    if qa.ndim != 1:
        raise ValueError(f"q must be a vector of action values, got shape {qa.shape}")
    m = as_mask(mask, qa.size)
    eps = as_real(epsilon, "epsilon", 0.0, 1.0)
    return int(_epsilon_greedy(qa[None, :], m[None, :], [eps], [as_rng(rng)])[0])


def _epsilon_greedy(q, masks, epsilons, rngs):
    """Kernel: per row ``i`` one uniform from ``rngs[i]``; below ``epsilons[i]`` a uniform
    available action (one more integer drawn), else the masked argmax.  Rows in order."""
    out = masked_argmax_rows(q, masks)
    for i, (eps, rng) in enumerate(zip(epsilons, rngs)):
        if rng.random() < eps:
            valid = np.flatnonzero(masks[i])
            out[i] = valid[rng.integers(valid.size)]
    return out


def _masked_max(q, mask, invalid, out):
    """``out = max over the last axis of q where mask``; ``q`` is scratch (overwritten)."""
    np.logical_not(mask, out=invalid)
    np.copyto(q, -np.inf, where=invalid)
    np.max(q, axis=-1, out=out)
    return out


def _bootstrap(reward, terminal, discount, value):
    """``r + rho (1 - terminal) value``: the TD target from the next state's value."""
    return reward + discount * np.where(terminal, 0.0, value).astype(value.dtype)


def _gather(q, actions):
    """``q[..., actions]`` elementwise: ``(R, D, n_actions), (R, D) -> (R, D)``."""
    return np.take_along_axis(q, actions[..., None], axis=-1)[..., 0]


def _scatter(grad_out, actions, g):
    """``grad_out = 0`` except ``grad_out[..., actions] = g`` (``g`` broadcast to actions)."""
    grad_out.fill(0.0)
    np.put_along_axis(grad_out, actions[..., None],
                      np.broadcast_to(g, actions.shape)[..., None], axis=-1)


# =======================================================================================
# Replay memory
# =======================================================================================
class Transition(NamedTuple):
    """One sample ``m = {s, a_i, r_i, s'}`` of Algorithm 1, plus what the target needs."""

    obs: np.ndarray
    """Joint state ``s`` (float vector)."""
    action: int
    """Action ``a_i`` taken (index into the 27 moves)."""
    reward: float
    """Reward ``r_i``."""
    next_obs: np.ndarray
    """Next joint state ``s'``."""
    next_mask: np.ndarray
    """Actions available in ``s'`` (bool vector); ignored if ``terminal``."""
    terminal: bool = False
    """True if ``s'`` is terminal (no bootstrap); a time-limit truncation is not terminal."""


class _Ring:
    """Ring buffer of records in preallocated arrays, one per field; uniform sampling with
    replacement.  ``spec`` maps field names to ``(shape of one record, dtype)``."""

    def __init__(self, capacity, spec):
        self.capacity = as_int(capacity, "capacity", 1)
        self.fields = tuple(spec)
        for name, (shape, dtype) in spec.items():
            setattr(self, name, np.zeros((self.capacity, *shape), dtype))
        self.position = 0          # where the next record goes
        self.size = 0              # how many are stored

    def __len__(self):
        return self.size

    def _put(self, *values):
        i = self.position
        for name, value in zip(self.fields, values):
            getattr(self, name)[i] = value
        self.position = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def _draw(self, rng, n):
        return rng.integers(0, self.size, size=n)

    def state(self) -> dict:
        """Counters for a checkpoint (the arrays are the attributes themselves)."""
        return {"position": self.position, "size": self.size}

    def _arrays(self, prefix):
        return {f"{prefix}{name}": getattr(self, name) for name in self.fields}

    def _restore(self, meta, reader, prefix):
        for name in self.fields:
            arr = getattr(self, name)
            arr[...] = reader.array(f"{prefix}{name}", arr.shape, arr.dtype)
        size = reader.meta_get(meta, "size", int, lo=0)
        position = reader.meta_get(meta, "position", int, lo=0)
        if size > self.capacity or position >= self.capacity:
            reader.fail(f"replay counters size={size}, position={position} exceed the "
                        f"capacity {self.capacity}")
        self.size, self.position = size, position


class ReplayMemory(_Ring):
    """Ring buffer of transitions in preallocated arrays; uniform sampling with replacement.

    When full, each new transition overwrites the oldest one.

    Parameters
    ----------
    capacity : int
        ``M`` (Table III: 3000).
    obs_dim, n_actions : int
        Sizes of the state vector and of the action set.

    Examples
    --------
    >>> import numpy as np
    >>> from u2dmarkov.learn.dqn import ReplayMemory, Transition
    >>> mem = ReplayMemory(2, obs_dim=1, n_actions=2)
    >>> for k in range(3):
    ...     mem.add(Transition([k], 0, float(k), [k + 1], [True, True]))
    >>> len(mem), mem.reward.tolist()          # the third overwrote the first
    (2, [2.0, 1.0])
    >>> mem.sample(4, np.random.default_rng(0)).reward.shape
    (4,)
    """

    def __init__(self, capacity, obs_dim, n_actions=N_ACTIONS):
        self.obs_dim = as_int(obs_dim, "obs_dim", 1)
        self.n_actions = as_int(n_actions, "n_actions", 1)
        super().__init__(capacity, {"obs": ((obs_dim,), np.float32),
                                    "action": ((), np.int64),
                                    "reward": ((), np.float32),
                                    "next_obs": ((obs_dim,), np.float32),
                                    "next_mask": ((n_actions,), bool),
                                    "terminal": ((), bool)})

    def add(self, transition: Transition) -> None:
        """Store one transition (validated), overwriting the oldest when full."""
        t = Transition(*transition)
        obs = as_obs(t.obs, self.obs_dim, "transition.obs")
        nxt = as_obs(t.next_obs, self.obs_dim, "transition.next_obs")
        action = as_int(t.action, "transition.action", 0, self.n_actions - 1)
        reward = as_real(t.reward, "transition.reward")
        terminal = bool(t.terminal)
        # a terminal s' is never bootstrapped: store an all-True mask so the max stays finite
        mask = np.ones(self.n_actions, bool) if terminal else \
            as_mask(t.next_mask, self.n_actions, "transition.next_mask")
        self._put(obs, action, reward, nxt, mask, terminal)

    def sample(self, batch_size, rng):
        """A new mini-batch of ``batch_size`` uniform draws (with replacement).

        The result has arrays ``obs, action, reward, next_obs, next_mask, terminal`` and
        ``index`` (the slots drawn).
        """
        n = as_int(batch_size, "batch_size", 1)
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay memory")
        idx = self._draw(as_rng(rng), n)
        return types.SimpleNamespace(index=idx, **{name: getattr(self, name)[idx]
                                                   for name in self.fields})

    def _sample_into(self, rng, n, obs, action, reward, next_obs, next_mask, terminal):
        """Kernel: ``n`` draws written into the given arrays (``obs``/``next_obs`` may be
        strided views, e.g. a network's input buffer)."""
        idx = self._draw(rng, n)
        for src, dst in ((self.obs, obs), (self.next_obs, next_obs)):
            np.take(src, idx, axis=0, out=dst, mode="clip")
        for src, dst in ((self.action, action), (self.reward, reward),
                         (self.next_mask, next_mask), (self.terminal, terminal)):
            np.take(src, idx, axis=0, out=dst, mode="clip")
        return idx


# =======================================================================================
# Configuration
# =======================================================================================
@dataclass(frozen=True)
class DQNConfig(ConfigBase):
    """Hyper-parameters of the deep Q-learners (Table III and Section VII): of the
    independent learners (:class:`MultiAgentDQN`, ``algo = "dqn"``) and, as the subclasses
    :class:`u2dmarkov.learn.coop.SharedDQNConfig` and :class:`u2dmarkov.learn.coop.VDNConfig` with the
    same fields, of the cooperative ones.

    Every field is validated on construction: a value of the wrong type raises
    ``TypeError``, an invalid value ``ValueError``, naming the field, the value and what is
    allowed.  The discount ``rho`` is not a field: it is the environment's
    ``Params.discount``.

    Examples
    --------
    >>> from u2dmarkov.learn.dqn import DQNConfig
    >>> cfg = DQNConfig()
    >>> cfg.memory_size, cfg.batch_size, cfg.target_update, cfg.hidden_sizes
    (3000, 50, 30, (500, 250, 120))
    >>> DQNConfig(loss="l1")
    Traceback (most recent call last):
    ...
    ValueError: DQNConfig.loss must be one of ('mse', 'huber'), got 'l1'
    """

    algo: ClassVar[str] = "dqn"

    hidden: int | tuple = 3
    """Hidden layers: a key of :data:`HIDDEN_PRESETS` (``Z`` in 0, 1, 3, 5, Fig. 7(b)) or an
    explicit tuple of widths (each >= 1; ``()`` for no hidden layer)."""
    memory_size: int = 3000
    """Replay memory size ``M`` (Table III), integer >= 1."""
    batch_size: int = 50
    """Mini-batch size ``D`` (Table III), integer >= 1."""
    target_update: int = 30
    """Copy the online weights into the target network every ``tau`` updates (Table III)."""
    lr: float = 1e-3
    """Initial learning rate (Section VII), in (0, 1]."""
    lr_decay: float = 0.9998
    """Learning rate factor per update, ``lr_t = lr * lr_decay**t``, in (0, 1] (the paper's
    rate is not given; 0.9998 halves it every ~3466 updates)."""
    epsilon_start: float = 1.0
    """Initial exploration probability (Section VII), in [0, 1]."""
    epsilon_end: float = 0.1
    """Final exploration probability (Section VII), in [0, 1]."""
    epsilon_decay_steps: int = 3000
    """Exploratory steps over which epsilon decays linearly (not in the paper), integer >= 0
    (:func:`u2dmarkov.learn.training.learner_config` shortens it for short budgets)."""
    learning_starts: int = 50
    """Updates begin once the memory holds this many transitions, integer >= 1."""
    loss: str = "mse"
    """``"mse"`` (the paper's squared error, as a batch mean) or ``"huber"``."""
    huber_delta: float = 1.0
    """Huber threshold ``delta`` (used with ``loss="huber"``), > 0."""
    optimizer: str = "adam"
    """``"adam"`` or ``"sgd"`` (the paper says "gradient descent")."""
    adam_betas: tuple = (0.9, 0.999)
    """Adam's ``(beta1, beta2)``, each in [0, 1)."""
    adam_eps: float = 1e-8
    """Adam's ``eps`` (PyTorch convention: added to ``sqrt(v_hat)``), > 0."""
    sgd_momentum: float = 0.0
    """SGD heavy-ball momentum, in [0, 1)."""
    flush_threshold: float = 1e-30
    """Optimiser state below this magnitude is flushed to 0 (subnormal guard); 0 disables it,
    otherwise in (1.2e-38, 1e-10]."""
    seed: int = 0
    """Seed of all randomness (weights, exploration, sampling, env resets), integer >= 0
    (:func:`u2dmarkov.learn.training.train` sets it to its ``seed``)."""

    def __post_init__(self):
        cls = type(self).__name__
        object.__setattr__(self, "hidden", as_hidden(self.hidden, f"{cls}.hidden"))
        for name in ("memory_size", "batch_size", "target_update", "learning_starts"):
            as_int(getattr(self, name), f"{cls}.{name}", 1)
        as_int(self.epsilon_decay_steps, f"{cls}.epsilon_decay_steps", 0)
        as_int(self.seed, f"{cls}.seed", 0)
        as_lr(self.lr, f"{cls}.lr")
        as_real(self.lr_decay, f"{cls}.lr_decay", 0.0, 1.0, lo_open=True)
        as_real(self.epsilon_start, f"{cls}.epsilon_start", 0.0, 1.0)
        as_real(self.epsilon_end, f"{cls}.epsilon_end", 0.0, 1.0)
        as_choice(self.loss, f"{cls}.loss", _LOSSES)
        as_real(self.huber_delta, f"{cls}.huber_delta", 0.0, lo_open=True)
        as_choice(self.optimizer, f"{cls}.optimizer", _OPTIMIZERS)
        betas = self.adam_betas
        if not isinstance(betas, (tuple, list)) or len(betas) != 2:
            raise ValueError(f"{cls}.adam_betas must be a pair (beta1, beta2), got {betas!r}")
        for k, b in enumerate(betas):
            as_real(b, f"{cls}.adam_betas[{k}]", 0.0, 1.0, hi_open=True)
        object.__setattr__(self, "adam_betas", (float(betas[0]), float(betas[1])))
        as_real(self.adam_eps, f"{cls}.adam_eps", 0.0, lo_open=True)
        as_real(self.sgd_momentum, f"{cls}.sgd_momentum", 0.0, 1.0, hi_open=True)
        try:
            _check_threshold(self.flush_threshold, np.float32)
        except (TypeError, ValueError) as exc:
            raise type(exc)(f"{cls}.{exc}") from None

    @property
    def hidden_sizes(self) -> tuple:
        """The hidden widths as a tuple (the preset resolved)."""
        return hidden_sizes(self.hidden)

    def layer_sizes(self, obs_dim, n_actions=N_ACTIONS) -> tuple:
        """``(obs_dim, *hidden_sizes, n_actions)``."""
        return (int(obs_dim), *self.hidden_sizes, int(n_actions))

    def _optimizer(self, params):
        return make_optimizer(self.optimizer, params, self.lr, betas=self.adam_betas,
                              eps=self.adam_eps, momentum=self.sgd_momentum,
                              flush_threshold=self.flush_threshold)


# =======================================================================================
# The learners' kernel: A independent deep Q-learners with stacked networks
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
    a = _as_actions(actions, (x.shape[0],), net.sizes[-1])
    y = np.asarray(targets, dtype=net.dtype)
    if y.shape != (x.shape[0],):
        raise ValueError(f"targets must have shape ({x.shape[0]},), got {y.shape}")
    as_choice(loss, "loss", _LOSSES)
    delta = as_real(huber_delta, "huber_delta", 0.0, lo_open=True)
    ws = net.stack._workspace(x.shape[0], shared=True)
    ws.x[0, :, :-1] = x
    grad_out = np.zeros((1, x.shape[0], net.sizes[-1]), net.dtype)
    value = _td_loss_grad(net.stack, ws, _ALL, a[None], y[None], loss, delta, grad_out)
    return float(value[0]), net.grad


def _as_actions(actions, shape, n_actions):
    a = np.asarray(actions)
    if a.shape != shape or a.dtype.kind not in "iu" or np.any((a < 0) | (a >= n_actions)):
        raise ValueError(f"actions must be integers in [0, {n_actions}) of shape {shape}, "
                         f"got {a!r}")
    return a.astype(np.int64)


def _td_loss_grad(nets, ws, rows, actions, y, loss, delta, grad_out):
    """Kernel: forward of networks ``rows`` on ``ws.x``, per-network mean loss of
    ``Q(s, a) - y``, backward into their rows of ``nets.grad``; returns the losses."""
    q = nets._forward(ws, rows)
    values, g = _loss(_gather(q, actions) - y, loss, delta)
    _scatter(grad_out, actions, g)
    nets._backward(grad_out, rows)
    return values


class _DQNCore:
    """``A`` independent deep Q-learners (Algorithm 1) sharing only their storage.

    Learner ``k`` owns row ``k`` of the stacked online and target networks, of the
    optimiser's state and of the update buffers, the replay memory ``memories[k]``, the
    generator ``rngs[k]`` and the counters ``steps[k]``, ``updates[k]``.  All learners that
    update in a cycle do so in one pass (batched GEMMs over the rows).
    """

    def __init__(self, obs_dim, n_actions, config, rngs, discount, memories=True, labels=None):
        self.config = cfg = config
        self.obs_dim, self.n_actions = obs_dim, n_actions
        self.rngs = list(rngs)
        n = len(self.rngs)
        self.labels = [f"learner {k}" for k in range(n)] if labels is None else list(labels)
        self.online = MLPStack(cfg.layer_sizes(obs_dim, n_actions), self.rngs)
        self.target = self.online.copy()
        self.optimizer = cfg._optimizer(self.online.params)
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
        return _epsilon_greedy(q[rows], masks[rows], eps, [self.rngs[k] for k in rows]), rows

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
        values = _td_loss_grad(self.online, self._ws_online, rows, self._action[rows], y,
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
            self._index[k] = self.memories[k]._sample_into(
                self.rngs[k], self.config.batch_size, self._ws_online.x[k, :, :-1],
                self._action[k], self._reward[k], self._ws_target.x[k, :, :-1],
                self._next_mask[k], self._terminal[k])

    def _targets(self, rows):
        """``y = r + rho (1 - terminal) max_{a' available in s'} Q_hat(s', a')`` of the rows'
        sampled batches."""
        q_next = self.target._forward(self._ws_target, rows)         # scratch view
        _masked_max(q_next, self._next_mask[rows], self._invalid[rows], self._qmax[rows])
        return _bootstrap(self._reward[rows], self._terminal[rows], self.rho(),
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
        """Learning rates ``lr * lr_decay ** updates`` of ``rows``."""
        cfg = self.config
        return cfg.lr * cfg.lr_decay ** self.updates[rows].astype(float)

    def _diverged(self, ks, values):
        bad = [k for k, v in zip(ks, values) if not math.isfinite(v)]
        k = bad[0]
        return (f"{self.labels[k]}: the TD loss is {values[k - ks[0]]} at update "
                f"{int(self.updates[k]) + 1} (learning rate {self.lr_schedule(self.updates[k]):g})"
                f"; training diverged (too large a learning rate or rewards?)")


# =======================================================================================
# One agent
# =======================================================================================
class DQNAgent:
    """One UAV's deep Q-learner (Algorithm 1): online and target nets, replay, optimiser.

    A standalone agent, or (``MultiAgentDQN.agents[name]``) a view of one learner of a team,
    sharing the team's arrays.

    Parameters
    ----------
    obs_dim : int
        Length of the (joint) state vector.
    n_actions : int, optional
        Number of actions (27 lattice moves).
    config : DQNConfig, optional
    rng : numpy.random.Generator, optional
        Source of the initial weights, exploration and mini-batch sampling;
        ``np.random.default_rng(config.seed)`` if omitted.
    discount : float
        ``rho`` of the TD target, in [0, 1] (keyword; an environment's
        ``params.discount``).

    Attributes
    ----------
    online, target : MLP
    memory : ReplayMemory
    optimizer : Adam or SGD
        Over the learners' stacked parameters (shape ``(A, n)``; this agent's row is
        :attr:`row`).
    steps : int
        Exploratory :meth:`act` calls so far (position of the epsilon schedule).
    updates : int
        Gradient updates so far (position of the learning-rate schedule).

    Examples
    --------
    >>> import numpy as np
    >>> from u2dmarkov.learn.dqn import DQNAgent, DQNConfig, Transition
    >>> agent = DQNAgent(obs_dim=2, n_actions=3, discount=0.9,
    ...                  config=DQNConfig(hidden=(8,), batch_size=4, learning_starts=4))
    >>> mask = np.array([True, False, True])
    >>> a = agent.act([0.1, 0.2], mask)
    >>> bool(mask[a])
    True
    >>> for _ in range(4):
    ...     agent.observe(Transition([0.1, 0.2], a, 1.0, [0.2, 0.1], mask))
    >>> loss = agent.update()
    >>> agent.updates, loss > 0
    (1, True)
    """

    def __init__(self, obs_dim, n_actions=N_ACTIONS, config=None, rng=None, *, discount):
        config = DQNConfig() if config is None else config
        if not isinstance(config, DQNConfig):
            raise TypeError(f"config must be a DQNConfig, got {type(config).__name__}")
        obs_dim = as_int(obs_dim, "obs_dim", 1)
        n_actions = as_int(n_actions, "n_actions", 1)
        rng = np.random.default_rng(config.seed) if rng is None else as_rng(rng)
        self._bind(_DQNCore(obs_dim, n_actions, config, [rng],
                            as_real(discount, "discount", 0.0, 1.0)), 0)

    def _bind(self, core, row):
        self._core, self.row = core, row
        self.online = MLP._of(core.online, row)
        self.target = MLP._of(core.target, row)
        self.memory = core.memories[row]
        self._x = np.zeros((core.n_learners, core.obs_dim), np.float32)
        self._mask = np.ones((core.n_learners, core.n_actions), bool)
        self._live = np.zeros(core.n_learners, bool)
        self._live[row] = True
        return self

    @classmethod
    def _of(cls, core, row):
        """Learner ``row`` of ``core`` as an agent sharing its arrays."""
        return cls.__new__(cls)._bind(core, row)

    config = property(lambda self: self._core.config)
    obs_dim = property(lambda self: self._core.obs_dim)
    n_actions = property(lambda self: self._core.n_actions)
    optimizer = property(lambda self: self._core.optimizer)
    discount = property(lambda self: self._core.discount)
    epsilon_schedule = property(lambda self: self._core.epsilon_schedule)
    lr_schedule = property(lambda self: self._core.lr_schedule)

    @property
    def rng(self) -> np.random.Generator:
        """The generator of the exploration and mini-batch draws."""
        return self._core.rngs[self.row]

    @property
    def steps(self) -> int:
        return int(self._core.steps[self.row])

    @property
    def updates(self) -> int:
        return int(self._core.updates[self.row])

    @property
    def epsilon(self) -> float:
        """Exploration probability of the next exploratory :meth:`act`."""
        return self.epsilon_schedule(self.steps)

    @property
    def lr(self) -> float:
        """Learning rate of the next :meth:`update`."""
        return self.lr_schedule(self.updates)

    def optimizer_arrays(self) -> dict:
        """This agent's rows of the optimiser's state arrays (views)."""
        return {k: v[self.row] for k, v in self.optimizer.state_arrays().items()}

    def q_values(self, obs) -> np.ndarray:
        """``Q(s, .)`` of the online network for one state (a new float32 array)."""
        self._x[self.row] = as_obs(obs, self.obs_dim)
        return self._core.q_values(self._x)[self.row].copy()

    def act(self, obs, mask, greedy=False) -> int:
        """Choose an available action for state ``obs``.

        ``greedy=False``: epsilon-greedy (advances the epsilon schedule by one step);
        ``greedy=True``: the masked argmax, no randomness, no schedule change.  The result
        is always an index where ``mask`` is True; an all-False mask raises ``ValueError``.
        """
        self._x[self.row] = as_obs(obs, self.obs_dim)
        self._mask[self.row] = as_mask(mask, self.n_actions)
        actions, _ = self._core.act(self._x, self._mask, self._live, greedy)
        return int(actions[0])

    def observe(self, transition: Transition) -> None:
        """Store a transition ``(s, a, r, s', mask(s'), terminal)`` in the replay memory."""
        self.memory.add(transition)

    def update(self):
        """One gradient step on a mini-batch (Algorithm 1, lines 8-10).

        Returns the loss before the step, or ``None`` while the memory holds fewer than
        ``config.learning_starts`` transitions.  Every ``config.target_update`` updates the
        target network becomes a copy of the online one.  A non-finite loss, gradient or
        weight raises :class:`~u2dmarkov.learn.nn.DivergenceError`.
        """
        loss = self._core.update(self._live)[self.row]
        return None if math.isnan(loss) else float(loss)

    # ---- state for checkpoints -------------------------------------------------------------
    def _state(self, prefix):
        core, k = self._core, self.row
        meta = {"steps": self.steps, "updates": self.updates,
                "opt_t": int(core.optimizer._t[k]), "rng": rng_state(self.rng),
                **self.memory.state()}
        arrays = {f"{prefix}online": self.online.params, f"{prefix}target": self.target.params}
        for key, v in self.optimizer_arrays().items():
            arrays[f"{prefix}opt.{key}"] = v
        arrays.update(self.memory._arrays(f"{prefix}mem."))
        return meta, arrays

    def _restore(self, meta, reader, prefix):
        core, k = self._core, self.row
        for name, arr in (("online", self.online.params), ("target", self.target.params),
                          *((f"opt.{key}", v) for key, v in self.optimizer_arrays().items())):
            arr[...] = reader.array(f"{prefix}{name}", arr.shape, arr.dtype)
        self.memory._restore(meta, reader, f"{prefix}mem.")
        core.steps[k] = reader.meta_get(meta, "steps", int, lo=0)
        core.updates[k] = reader.meta_get(meta, "updates", int, lo=0)
        core.optimizer._t[k] = reader.meta_get(meta, "opt_t", int, lo=0)
        core.rngs[k] = rng_from_state(reader.meta_get(meta, "rng", dict), reader)

    def save(self, path) -> None:
        """Write the agent's whole state (nets, optimiser, memory, rng, counters) to ``path``."""
        meta, arrays = self._state("")
        meta = {"format": _FMT_AGENT, "version": CHECKPOINT_VERSION,
                "config": self.config.to_dict(), "obs_dim": self.obs_dim,
                "n_actions": self.n_actions, "discount": self.discount, "agent": meta}
        atomic_savez(path, meta, arrays)

    @classmethod
    def load(cls, path, config=None) -> "DQNAgent":
        """Read an agent written by :meth:`save`; ``config``, if given, must match the saved one.

        Non-finite arrays are refused (``ValueError`` naming the file and the array).
        """
        meta, arrays = read_npz(path, _FMT_AGENT)
        reader = LearnerReader(path, arrays)
        saved, discount = reader.config(meta, config, MultiAgentDQN)
        if discount is None:
            reader.fail("no discount recorded (an agent file needs one)")
        agent = cls(reader.meta_get(meta, "obs_dim", int, lo=1),
                    reader.meta_get(meta, "n_actions", int, lo=1), saved, discount=discount)
        agent._restore(reader.meta_get(meta, "agent", dict), reader, "")
        return agent


# =======================================================================================
# The team trainer (independent, parameter-shared and value-decomposed learners)
# =======================================================================================
def _action_mask(infos, name):
    try:
        return infos[name]["action_mask"]
    except (KeyError, TypeError, IndexError):
        raise ValueError(f"infos[{name!r}]['action_mask'] is missing; the environment must "
                         f"report the available actions of every live agent") from None


class TeamLearner(Learner):
    """What every multi-agent deep learner here shares: construction on a :class:`_DQNCore`,
    the live agents' inputs, the greedy arrays and the checkpoint layout; episodes,
    statistics and checkpoints follow :class:`u2dmarkov.learn.learner.Learner`.  Subclasses:
    :class:`MultiAgentDQN`, :class:`u2dmarkov.learn.coop.SharedDQN`, :class:`u2dmarkov.learn.coop.VDN`.

    A run is determined by ``seed`` (episode ``e`` resets the environment with a seed
    derived from ``(seed, e)``; the learners' generators come from
    ``SeedSequence(seed)``), so it can be resumed from a checkpoint bit for bit.

    Parameters
    ----------
    agent_names : sequence of str
    obs_dim : int
    n_actions : int, optional
    config : DQNConfig, optional
        Any :class:`DQNConfig` (its fields; stored as the learner's :attr:`CONFIG`).
    seed : int, optional
        ``config.seed`` if omitted.
    discount : float, optional
        ``rho``; by default taken from the first environment :meth:`run_episode` sees
        (``env.params.discount``).  Later environments must have the same.
    """

    CONFIG = DQNConfig
    _CONFIG_FAMILY = DQNConfig
    _META_ARGS = ("obs_dim", "n_actions")

    def __init__(self, agent_names, obs_dim, n_actions=N_ACTIONS, config=None, seed=None, *,
                 discount=None):
        config = self._config(config)
        self._setup(agent_names, config, config.seed if seed is None else seed)
        self.obs_dim = as_int(obs_dim, "obs_dim", 1)
        self.n_actions = as_int(n_actions, "n_actions", 1)
        self._build(_check_discount(discount))

    @classmethod
    def from_env(cls, env, config=None, seed=None):
        """A learner for ``env``'s agents, observation size and discount."""
        cfg = cls._config(config)
        team_seed = cfg.seed if seed is None else as_int(seed, "seed", 0)
        obs, _ = env.reset(seed=episode_seed(team_seed, 0))
        obs_dim = int(np.asarray(obs[next(iter(obs))]).size)
        return cls(list(env.possible_agents), obs_dim, N_ACTIONS, cfg, team_seed,
                   discount=_env_discount(env))

    # ---- what a subclass provides ------------------------------------------------------
    @abstractmethod
    def _build(self, discount):
        """Create the learners, among them ``self._core`` (a :class:`_DQNCore`)."""

    # ---- shared --------------------------------------------------------------------------
    @property
    def discount(self):
        """``rho`` of the TD targets (``None`` until the first environment is seen)."""
        return self._core.discount

    def _set_discount(self, rho):
        self._core.discount = rho

    @property
    def epsilon(self) -> float:
        """Exploration probability of the next exploratory action (of the first agent)."""
        return self._core.epsilon_schedule(int(self._core.steps[0]))

    def policy_arrays(self) -> dict:
        """The online networks' parameters (what the greedy action reads)."""
        return {"online": self._core.online.params}

    def _live(self, obs, infos):
        """Rows, observations ``(A, obs_dim)``, masks ``(A, n_actions)`` and the live flags
        of the agents in ``obs`` (validated)."""
        x = np.zeros((len(self.agent_names), self.obs_dim), np.float32)
        masks = np.ones((len(self.agent_names), self.n_actions), bool)
        live = np.zeros(len(self.agent_names), bool)
        for name in obs:
            k = self._index.get(name)
            if k is not None:
                x[k] = as_obs(obs[name], self.obs_dim, f"obs[{name!r}]")
                masks[k] = as_mask(_action_mask(infos, name), self.n_actions,
                                   f"infos[{name!r}]['action_mask']")
                live[k] = True
        return x, masks, live



# =======================================================================================
# Independent learners (Algorithm 1 for every UAV)
# =======================================================================================
class MultiAgentDQN(TeamLearner):
    """The agents of Algorithm 1: one deep Q-learner per UAV, all on the joint state.

    The learners are independent (each its own networks, replay memory, optimiser state and
    generator from ``SeedSequence(seed).spawn``) but stored stacked, so the team makes its
    gradient steps in one batched pass (module docstring).  Parameters: see
    :class:`TeamLearner`.

    Attributes
    ----------
    agents : dict
        ``name -> DQNAgent``, views of the learners (sharing the team's arrays).

    Examples
    --------
    >>> from u2dmarkov.learn.dqn import MultiAgentDQN, DQNConfig
    >>> team = MultiAgentDQN(["uav_0", "uav_1"], obs_dim=6, config=DQNConfig(hidden=1))
    >>> sorted(team.agents), team.agents["uav_0"].online.sizes
    (['uav_0', 'uav_1'], (6, 250, 27))
    """

    algo = "dqn"
    _FORMAT = "u2dmarkov.dqn.MultiAgentDQN"

    def _build(self, discount):
        children = np.random.SeedSequence(self.seed).spawn(len(self.agent_names))
        self._core = _DQNCore(self.obs_dim, self.n_actions, self.config,
                              [np.random.default_rng(c) for c in children], discount,
                              labels=self.agent_names)
        self.agents = {name: DQNAgent._of(self._core, k)
                       for k, name in enumerate(self.agent_names)}

    def act(self, obs, infos, greedy=False) -> dict:
        """Actions for every agent in ``obs`` (the mask from ``infos[name]["action_mask"]``)."""
        x, masks, live = self._live(obs, infos)
        actions, rows = self._core.act(x, masks, live, greedy)
        return {self.agent_names[k]: int(a) for k, a in zip(rows, actions)}

    def update(self, agents=None) -> dict:
        """One gradient step of every agent (or of the names in ``agents``) whose memory
        holds ``config.learning_starts`` transitions, all in one batched pass; returns
        ``{name: loss before the step, or None}``."""
        active = np.ones(len(self.agent_names), bool) if agents is None else \
            np.isin(self.agent_names, list(agents))
        losses = self._core.update(active)
        return {n: None if math.isnan(losses[k]) else float(losses[k])
                for n, k in self._index.items()}

    def _learn(self, obs, infos, actions, rewards, next_obs, terms, next_infos):
        for name, action in actions.items():
            terminal = bool(terms[name])
            mask = None if terminal else _action_mask(next_infos, name)
            k = self._index[name]
            self._core.memories[k].add(Transition(obs[name], action, float(rewards[name]),
                                                  next_obs[name], mask, terminal))
        return self.update(actions)

    def _state(self):
        agent_meta, arrays = [], {}
        for k, name in enumerate(self.agent_names):
            meta, arr = self.agents[name]._state(f"agent{k}.")
            agent_meta.append(meta)
            arrays.update(arr)
        return {"agents": agent_meta}, arrays

    def _restore(self, meta, reader):
        agents_meta = reader.meta_get(meta, "agents", list)
        if len(agents_meta) != len(self.agent_names):
            reader.fail(f"{len(agents_meta)} agent states for {len(self.agent_names)} agent "
                        f"names")
        for k, name in enumerate(self.agent_names):
            if not isinstance(agents_meta[k], dict):
                reader.fail(f"agent state {k} is not a mapping")
            self.agents[name]._restore(agents_meta[k], reader, f"agent{k}.")


def train_multi_agent(env, config=None, n_episodes=100, *, seed=None, max_cycles=None,
                      callback: Callable | None = None, progress=False,
                      checkpoint_path=None, checkpoint_every=None,
                      resume_from=None, learner=None, on_checkpoint=None) -> TeamLearner:
    """Train one DQN per agent of ``env`` with Algorithm 1 for ``n_episodes`` episodes (on
    any PettingZoo-style environment; :func:`u2dmarkov.learn.training.train` trains on a
    :class:`~u2dmarkov.game.env.LatticeEnv` for a budget of environment steps).

    Every cycle each agent picks an epsilon-greedy available action on the joint state, the
    environment steps once, and each agent stores its transition and makes one gradient
    step, copying its target network every ``tau`` updates.  The loop is
    :func:`u2dmarkov.learn.learner.fit`.

    Parameters
    ----------
    env
        PettingZoo-style parallel environment: ``possible_agents``, ``agents``,
        ``reset(seed, options) -> (obs, infos)``, ``step(actions) -> (obs, rewards,
        terminations, truncations, infos)``; ``infos[name]["action_mask"]`` is the mask
        of available actions, ``obs[name]`` the joint-state vector, ``params.discount``
        the discount ``rho``.
    config : DQNConfig, optional
    n_episodes : int
        Total number of training episodes (counting those before a resume).
    seed : int, optional
        Overrides ``config.seed``.
    max_cycles : int, optional
        Extra truncation after this many cycles (``C`` of Algorithm 1); ``None``: the
        environment ends the episode.
    callback : callable, optional
        ``callback(episode, stats)`` after every episode (``stats`` as returned by
        :meth:`~u2dmarkov.learn.learner.Learner.run_episode`); returning :data:`STOP_TRAINING`
        stops training, any other return value is ignored (a progress bar's ``update()``
        returns True when it redraws: that must not stop training).
    progress : bool
        Print one line per episode to stderr.
    checkpoint_path : path, optional
        Where to save the training state (after every ``checkpoint_every`` episodes and at
        the end).
    checkpoint_every : int, optional
    on_checkpoint : callable, optional
        ``on_checkpoint(trainer)`` right after every save to ``checkpoint_path`` (periodic
        and final), e.g. to write run metadata beside the checkpoint.
    resume_from : path, optional
        Continue from a state saved by a previous run (its config must equal ``config``
        if one is given).
    learner : type, optional
        The :class:`TeamLearner` to train: :class:`MultiAgentDQN` (default, independent
        learners), :class:`u2dmarkov.learn.coop.SharedDQN` or :class:`u2dmarkov.learn.coop.VDN`.

    Returns
    -------
    TeamLearner
        The trained learners; :meth:`~u2dmarkov.learn.learner.Learner.history` has the
        per-episode statistics.

    Raises
    ------
    DivergenceError
        When the loss, a gradient or a weight becomes NaN or infinite.
    """
    learner = MultiAgentDQN if learner is None else learner
    if not (isinstance(learner, type) and issubclass(learner, TeamLearner)):
        raise TypeError(f"learner must be a TeamLearner subclass, got {learner!r}")
    n_episodes = as_int(n_episodes, "n_episodes", 0)
    if checkpoint_every is not None and checkpoint_path is None:
        raise ValueError("checkpoint_every needs a checkpoint_path")
    if resume_from is not None:
        team = learner.load(resume_from, config)
        if seed is not None and seed != team.seed:
            raise ValueError(f"seed {seed} differs from the checkpoint's seed {team.seed}")
    else:
        team = learner.from_env(env, config, seed)

    def report(episode, stats):
        if progress:
            total = sum(stats["undiscounted"].values())
            print(f"episode {team.episode}/{n_episodes}: total return {total:.4f}, "
                  f"cycles {stats['length']}, epsilon {team.epsilon:.3f}", file=sys.stderr)
        return None if callback is None else callback(episode, stats)

    return fit(team, env, episodes=n_episodes, max_cycles=max_cycles, callback=report,
               checkpoint_path=checkpoint_path, checkpoint_every=checkpoint_every,
               on_checkpoint=on_checkpoint)


# =======================================================================================
# Checkpoint files: .npz + JSON metadata, atomic writes, strict reads
# =======================================================================================
_FMT_AGENT = "u2dmarkov.dqn.DQNAgent"
