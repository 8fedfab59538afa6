"""Multi-agent deep Q-learning in NumPy (Section V-D, Algorithm 1; settings of Section VII).

One :class:`DQNAgent` per UAV learns ``Q_i(s, a_i)`` on the *joint* state ``s`` (all UAVs'
positions) with 27 outputs, one per lattice move, masked to the moves available at ``s``.
:func:`train_multi_agent` runs Algorithm 1 for all UAVs of a PettingZoo-style parallel
environment at once.  Everything is float32 NumPy; no deep-learning framework is needed.

Reading order (top to bottom): action selection, replay memory, configuration
(:class:`DQNConfig`), the agent, the multi-agent trainer, checkpoints.  The network,
optimisers, losses and schedules are in :mod:`u2dmarkov.nn` (re-exported here).

Decisions (``DESIGN.md`` §1, §2 item 3, and where the paper is silent):

* **Target.** ``y = r + rho * (1 - terminal) * max_{a' valid in s'} Q_hat(s', a')``.  The
  paper prints the target without ``rho``; we use the discount (DESIGN §2.3).  The max runs
  over the actions available in ``s'`` only (the next state's mask is stored with the
  transition).  Truncation (end of the cycle budget) is *not* terminal: it bootstraps.
* **Loss.** The paper sums squared errors over the mini-batch; we take the *mean*
  (``"mse"``: ``mean(d**2)``; ``"huber"``: ``mean(0.5 d**2 if |d| <= delta else
  delta (|d| - delta/2))``).  With Adam the scale hardly matters; with SGD it rescales the
  learning rate by ``1/D``.
* **Exploration.** Epsilon decays linearly from ``epsilon_start`` to ``epsilon_end`` over
  ``epsilon_decay_steps`` exploratory :meth:`DQNAgent.act` calls (the paper: 1.0 -> 0.1,
  duration not given; default 3000).  A random action is uniform over the *available* moves.
* **Learning rate.** ``lr_t = lr * lr_decay ** t`` with ``t`` the number of gradient
  updates done (the paper: 1e-3, "decreases exponentially"; the rate is not given, default
  ``lr_decay = 0.9998`` per update, a half-life of about 3466 updates).
* **Ties** in the masked argmax go to the *lowest* action index (deterministic).
* **Replay** samples uniformly *with replacement*; updates start once the memory holds
  ``learning_starts`` transitions (default: one mini-batch).
* **Subnormals.** When ReLU units die their gradients are exactly zero and Adam's moments
  decay geometrically (``m`` by ``beta1`` per step) into subnormal floats, which makes every
  elementwise pass over them tens of times slower.  The optimisers flush ``|m|, |v| <
  flush_threshold`` (1e-30) to zero every ``k`` steps, with ``k`` chosen from the decay rates
  so that a moment at or above the threshold cannot decay below the smallest normal float
  before the next flush (``k = 64`` for the defaults).  That costs about 1/64 of a full
  flush per step and no subnormal ever appears through decay; values below 1e-30 contribute
  less than ``lr * 1e-22`` to a step, so the trajectory is unchanged for practical purposes.
* **Speed.** Parameters, gradients and Adam moments are flat float32 arrays, every
  activation and mini-batch buffer is preallocated and the kernels write with ``out=``;
  one update at the paper's sizes takes ~1.4 ms on one core (``analysis/bench_dqn.py``
  compares it with PyTorch).  On a shared machine whose other cores are busy, a second
  OpenBLAS thread mostly waits for a core (steps of 10-70 ms were seen); limit BLAS to one
  thread there (``OPENBLAS_NUM_THREADS=1`` or ``threadpoolctl``).  This module never
  changes the thread settings itself.
* **Checkpoints** are ``.npz`` archives (never pickle) written atomically; they hold the
  whole training state so that a resumed run is bit-for-bit the uninterrupted one.
"""
from __future__ import annotations

import dataclasses
import math
import numbers
import sys
from dataclasses import dataclass, field
from typing import Callable, NamedTuple

import numpy as np

__all__ = [
    "HIDDEN_PRESETS", "N_ACTIONS", "CHECKPOINT_VERSION",
    "MLP", "Adam", "SGD", "mse_loss", "huber_loss",
    "LinearSchedule", "ExponentialSchedule",
    "masked_argmax", "epsilon_greedy",
    "Transition", "ReplayMemory", "DQNConfig", "DQNAgent", "td_loss_and_grad",
    "MultiAgentDQN", "TrainResult", "train_multi_agent", "STOP_TRAINING",
]

from .checkpoint import (CHECKPOINT_VERSION, Reader, atomic_savez, read_npz,  # noqa: F401
                         rng_from_state, rng_state)
from .nn import (  # noqa: F401  (re-exported: the network layer lives in nn.py)
    _check_int,
    _check_real,
    _check_choice,
    _check_rng,
    _as_mask,
    _as_obs,
    _Workspace,
    MLP,
    _check_threshold,
    Adam,
    SGD,
    _mse,
    _huber,
    _LOSSES,
    mse_loss,
    huber_loss,
    LinearSchedule,
    ExponentialSchedule,
)

#: Hidden layers of the paper's Fig. 7(b), keyed by the number of hidden layers ``Z``.
HIDDEN_PRESETS = {0: (), 1: (250,), 3: (500, 250, 120), 5: (500, 500, 250, 250, 120)}

#: Number of lattice moves ``{-Delta, 0, Delta}^3`` (the network's output size).
N_ACTIONS = 27



# =======================================================================================
# Action selection
# =======================================================================================
def masked_argmax(q, mask):
    """Index of the largest ``q`` among the available actions (``mask`` True), per row.

    Unavailable actions are never returned.  Ties go to the lowest index.  A NaN among the
    available values counts as the maximum (as in :func:`numpy.argmax`); if every available
    value is ``-inf`` the first available action is returned.

    Parameters
    ----------
    q : array_like, shape (A,) or (B, A)
    mask : array_like of bool, same shape
        At least one True per row (``ValueError`` otherwise).

    Examples
    --------
    >>> from u2dmarkov.dqn import masked_argmax
    >>> masked_argmax([3.0, 1.0, 2.0], [False, True, True])
    2
    >>> masked_argmax([[1.0, 1.0], [0.0, 5.0]], [[True, True], [True, False]]).tolist()
    [0, 0]
    """
    qa = np.asarray(q, dtype=float)
    ma = np.asarray(mask)
    if ma.dtype != np.bool_:
        raise ValueError(f"mask must be boolean, got dtype {ma.dtype}")
    if qa.shape != ma.shape or qa.ndim not in (1, 2) or qa.shape[-1] == 0:
        raise ValueError(f"q and mask must have the same shape (A,) or (B, A), got "
                         f"{qa.shape} and {ma.shape}")
    empty = ~ma.any(axis=-1)
    if np.any(empty):
        rows = np.flatnonzero(np.atleast_1d(empty)).tolist()
        raise ValueError(f"mask has no available action in row(s) {rows[:10]}")
    out = _masked_argmax(np.atleast_2d(qa), np.atleast_2d(ma))
    return int(out[0]) if qa.ndim == 1 else out


def _masked_argmax(q, mask):
    """Kernel on 2-D arrays whose rows each have an available action."""
    best = np.where(mask, q, -np.inf).argmax(axis=1)
    ok = mask[np.arange(len(best)), best]
    if not ok.all():                               # every available value was -inf
        best[~ok] = mask[~ok].argmax(axis=1)
    return best


def epsilon_greedy(q, mask, epsilon, rng) -> int:
    """With probability ``epsilon`` a uniform available action, else :func:`masked_argmax`.

    Draws exactly one uniform from ``rng`` per call, plus one integer when exploring.

    Examples
    --------
    >>> import numpy as np
    >>> from u2dmarkov.dqn import epsilon_greedy
    >>> epsilon_greedy([0.0, 9.0, 1.0], [True, False, True], 0.0, np.random.default_rng(0))
    2
    """
    qa = np.asarray(q, dtype=float)
    if qa.ndim != 1:
        raise ValueError(f"q must be a vector of action values, got shape {qa.shape}")
    m = _as_mask(mask, qa.size)
    eps = _check_real("epsilon", epsilon, 0.0, 1.0)
    return _epsilon_greedy(qa, m, eps, _check_rng(rng))


def _epsilon_greedy(q, mask, eps, rng):
    if rng.random() < eps:
        valid = np.flatnonzero(mask)
        return int(valid[rng.integers(valid.size)])
    return int(_masked_argmax(q[None, :], mask[None, :])[0])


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


class _Batch:
    """Preallocated mini-batch plus the scratch arrays of a DQN update."""

    def __init__(self, batch, obs_dim, n_actions):
        self.index = np.zeros(batch, np.int64)
        self.rows = np.arange(batch)
        self.obs = np.zeros((batch, obs_dim), np.float32)
        self.action = np.zeros(batch, np.int64)
        self.reward = np.zeros(batch, np.float32)
        self.next_obs = np.zeros((batch, obs_dim), np.float32)
        self.next_mask = np.zeros((batch, n_actions), bool)
        self.terminal = np.zeros(batch, bool)
        self.not_terminal = np.zeros(batch, bool)
        self.next_invalid = np.zeros((batch, n_actions), bool)
        self.cont = np.zeros(batch, np.float32)         # rho (1 - terminal)
        self.target = np.zeros(batch, np.float32)       # y
        self.grad_out = np.zeros((batch, n_actions), np.float32)


class ReplayMemory:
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
    >>> from u2dmarkov.dqn import ReplayMemory, Transition
    >>> mem = ReplayMemory(2, obs_dim=1, n_actions=2)
    >>> for k in range(3):
    ...     mem.add(Transition([k], 0, float(k), [k + 1], [True, True]))
    >>> len(mem), mem.reward.tolist()          # the third overwrote the first
    (2, [2.0, 1.0])
    >>> mem.sample(4, np.random.default_rng(0)).reward.shape
    (4,)
    """

    def __init__(self, capacity, obs_dim, n_actions=N_ACTIONS):
        self.capacity = _check_int("capacity", capacity, 1)
        self.obs_dim = _check_int("obs_dim", obs_dim, 1)
        self.n_actions = _check_int("n_actions", n_actions, 1)
        self.obs = np.zeros((capacity, obs_dim), np.float32)
        self.action = np.zeros(capacity, np.int64)
        self.reward = np.zeros(capacity, np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), np.float32)
        self.next_mask = np.zeros((capacity, n_actions), bool)
        self.terminal = np.zeros(capacity, bool)
        self.position = 0          # where the next transition goes
        self.size = 0              # how many are stored

    def __len__(self):
        return self.size

    def add(self, transition: Transition) -> None:
        """Store one transition (validated), overwriting the oldest when full."""
        t = Transition(*transition)
        obs = _as_obs(t.obs, self.obs_dim, "transition.obs")
        nxt = _as_obs(t.next_obs, self.obs_dim, "transition.next_obs")
        action = _check_int("transition.action", t.action, 0, self.n_actions - 1)
        reward = _check_real("transition.reward", t.reward)
        terminal = bool(t.terminal)
        # a terminal s' is never bootstrapped: store an all-True mask so the max stays finite
        mask = np.ones(self.n_actions, bool) if terminal else \
            _as_mask(t.next_mask, self.n_actions, "transition.next_mask")
        self._add(obs, action, reward, nxt, mask, terminal)

    def _add(self, obs, action, reward, next_obs, next_mask, terminal):
        i = self.position
        self.obs[i] = obs
        self.action[i] = action
        self.reward[i] = reward
        self.next_obs[i] = next_obs
        self.next_mask[i] = next_mask
        self.terminal[i] = terminal
        self.position = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size, rng) -> "_Batch":
        """A new mini-batch of ``batch_size`` uniform draws (with replacement).

        The result has arrays ``obs, action, reward, next_obs, next_mask, terminal`` and
        ``index`` (the slots drawn).
        """
        n = _check_int("batch_size", batch_size, 1)
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay memory")
        batch = _Batch(n, self.obs_dim, self.n_actions)
        self._sample_into(batch, _check_rng(rng))
        return batch

    def _sample_into(self, b, rng):
        b.index[...] = rng.integers(0, self.size, size=b.index.size)
        np.take(self.obs, b.index, axis=0, out=b.obs)
        np.take(self.action, b.index, out=b.action)
        np.take(self.reward, b.index, out=b.reward)
        np.take(self.next_obs, b.index, axis=0, out=b.next_obs)
        np.take(self.next_mask, b.index, axis=0, out=b.next_mask)
        np.take(self.terminal, b.index, out=b.terminal)

    def state(self) -> dict:
        """Counters for a checkpoint (the arrays are the attributes themselves)."""
        return {"position": self.position, "size": self.size}


_MEMORY_ARRAYS = ("obs", "action", "reward", "next_obs", "next_mask", "terminal")


# =======================================================================================
# Configuration
# =======================================================================================
_OPTIMIZERS = ("adam", "sgd")


@dataclass(frozen=True)
class DQNConfig:
    """Hyper-parameters of the multi-agent DQN (Table III and Section VII; DESIGN §1).

    Every field is validated on construction; an invalid value raises ``ValueError``
    naming the field, the value and what is allowed.

    Examples
    --------
    >>> from u2dmarkov.dqn import DQNConfig
    >>> cfg = DQNConfig()
    >>> cfg.memory_size, cfg.batch_size, cfg.target_update, cfg.hidden_sizes
    (3000, 50, 30, (500, 250, 120))
    >>> DQNConfig(loss="l1")
    Traceback (most recent call last):
    ...
    ValueError: DQNConfig.loss must be one of ('mse', 'huber'), got 'l1'
    """

    hidden: int | tuple = 3
    """Hidden layers: a key of :data:`HIDDEN_PRESETS` (``Z`` in 0, 1, 3, 5, Fig. 7(b)) or an
    explicit tuple of widths (each >= 1; ``()`` for no hidden layer)."""
    memory_size: int = 3000
    """Replay memory size ``M`` (Table III), integer >= 1."""
    batch_size: int = 50
    """Mini-batch size ``D`` (Table III), integer >= 1."""
    target_update: int = 30
    """Copy the online weights into the target network every ``tau`` updates (Table III)."""
    discount: float = 0.9
    """Discount ``rho`` in the target ``y = r + rho max Q_hat`` (Table III; DESIGN §2.3),
    in [0, 1]."""
    lr: float = 1e-3
    """Initial learning rate (Section VII), > 0."""
    lr_decay: float = 0.9998
    """Learning rate factor per update, ``lr_t = lr * lr_decay**t``, in (0, 1] (the paper's
    rate is not given; 0.9998 halves it every ~3466 updates)."""
    epsilon_start: float = 1.0
    """Initial exploration probability (Section VII), in [0, 1]."""
    epsilon_end: float = 0.1
    """Final exploration probability (Section VII), in [0, 1]."""
    epsilon_decay_steps: int = 3000
    """Exploratory steps over which epsilon decays linearly (not in the paper), integer >= 0."""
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
    """Seed of all randomness (weights, exploration, sampling, env resets), integer >= 0."""

    def __post_init__(self):
        hidden = self.hidden
        if isinstance(hidden, numbers.Integral) and not isinstance(hidden, bool):
            _check_choice("DQNConfig.hidden", int(hidden), tuple(HIDDEN_PRESETS))
        elif isinstance(hidden, (tuple, list)):
            if any(isinstance(h, bool) or not isinstance(h, numbers.Integral) or h < 1
                   for h in hidden):
                raise ValueError(f"DQNConfig.hidden must be a preset in {tuple(HIDDEN_PRESETS)} "
                                 f"or a tuple of widths >= 1, got {hidden!r}")
            object.__setattr__(self, "hidden", tuple(int(h) for h in hidden))
        else:
            raise ValueError(f"DQNConfig.hidden must be a preset in {tuple(HIDDEN_PRESETS)} "
                             f"or a tuple of widths >= 1, got {hidden!r}")
        for name in ("memory_size", "batch_size", "target_update", "learning_starts"):
            _check_int(f"DQNConfig.{name}", getattr(self, name), 1)
        _check_int("DQNConfig.epsilon_decay_steps", self.epsilon_decay_steps, 0)
        _check_int("DQNConfig.seed", self.seed, 0)
        _check_real("DQNConfig.discount", self.discount, 0.0, 1.0)
        _check_real("DQNConfig.lr", self.lr, 0.0, lo_open=True)
        _check_real("DQNConfig.lr_decay", self.lr_decay, 0.0, 1.0, lo_open=True)
        _check_real("DQNConfig.epsilon_start", self.epsilon_start, 0.0, 1.0)
        _check_real("DQNConfig.epsilon_end", self.epsilon_end, 0.0, 1.0)
        _check_choice("DQNConfig.loss", self.loss, _LOSSES)
        _check_real("DQNConfig.huber_delta", self.huber_delta, 0.0, lo_open=True)
        _check_choice("DQNConfig.optimizer", self.optimizer, _OPTIMIZERS)
        betas = self.adam_betas
        if not isinstance(betas, (tuple, list)) or len(betas) != 2:
            raise ValueError(f"DQNConfig.adam_betas must be a pair (beta1, beta2), got {betas!r}")
        for k, b in enumerate(betas):
            _check_real(f"DQNConfig.adam_betas[{k}]", b, 0.0, 1.0, hi_open=True)
        object.__setattr__(self, "adam_betas", (float(betas[0]), float(betas[1])))
        _check_real("DQNConfig.adam_eps", self.adam_eps, 0.0, lo_open=True)
        _check_real("DQNConfig.sgd_momentum", self.sgd_momentum, 0.0, 1.0, hi_open=True)
        try:
            _check_threshold(self.flush_threshold, np.float32)
        except ValueError as exc:
            raise ValueError(f"DQNConfig.{exc}") from None

    @property
    def hidden_sizes(self) -> tuple:
        """The hidden widths as a tuple (the preset resolved)."""
        return HIDDEN_PRESETS[self.hidden] if isinstance(self.hidden, int) else self.hidden

    def layer_sizes(self, obs_dim, n_actions=N_ACTIONS) -> tuple:
        """``(obs_dim, *hidden_sizes, n_actions)``."""
        return (int(obs_dim), *self.hidden_sizes, int(n_actions))

    def replace(self, **changes) -> "DQNConfig":
        """A validated copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """The fields as JSON-compatible values."""
        d = dataclasses.asdict(self)
        d["hidden"] = self.hidden if isinstance(self.hidden, int) else list(self.hidden)
        d["adam_betas"] = list(self.adam_betas)
        return d

    @classmethod
    def from_dict(cls, d) -> "DQNConfig":
        """Inverse of :meth:`to_dict` (unknown keys are an error)."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"unknown DQNConfig field(s) {unknown}; allowed: {sorted(names)}")
        d = dict(d)
        if isinstance(d.get("hidden"), list):
            d["hidden"] = tuple(d["hidden"])
        if isinstance(d.get("adam_betas"), list):
            d["adam_betas"] = tuple(d["adam_betas"])
        return cls(**d)


def _config_diff(a: DQNConfig, b: DQNConfig):
    return [f"{f.name}: {getattr(a, f.name)!r} != {getattr(b, f.name)!r}"
            for f in dataclasses.fields(DQNConfig)
            if getattr(a, f.name) != getattr(b, f.name)]


# =======================================================================================
# The agent
# =======================================================================================
def td_loss_and_grad(net: MLP, obs, actions, targets, loss="mse", huber_delta=1.0):
    """Loss of ``Q(s, a)`` against targets ``y`` and its gradient w.r.t. ``net.params``.

    ``value = mean(l(Q(s_j, a_j) - y_j))`` over the batch; the gradient is left in
    ``net.grad`` (returned as well).  This is the kernel :meth:`DQNAgent.update` runs.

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
        raise ValueError(f"net must be an MLP, got {type(net).__name__}")
    x = np.ascontiguousarray(np.asarray(obs, dtype=net.dtype))
    if x.ndim != 2 or x.shape[1] != net.sizes[0] or x.shape[0] < 1:
        raise ValueError(f"obs must have shape (B, {net.sizes[0]}), got {x.shape}")
    a = np.asarray(actions)
    if a.shape != (x.shape[0],) or a.dtype.kind not in "iu" or \
            np.any((a < 0) | (a >= net.sizes[-1])):
        raise ValueError(f"actions must be {x.shape[0]} integers in [0, {net.sizes[-1]}), "
                         f"got {a!r}")
    y = np.asarray(targets, dtype=net.dtype)
    if y.shape != (x.shape[0],):
        raise ValueError(f"targets must have shape ({x.shape[0]},), got {y.shape}")
    _check_choice("loss", loss, _LOSSES)
    delta = _check_real("huber_delta", huber_delta, 0.0, lo_open=True)
    grad_out = np.zeros((x.shape[0], net.sizes[-1]), net.dtype)
    value = _td_loss_grad(net, x, a.astype(np.int64), y, loss, delta,
                          net._workspace(x.shape[0]), np.arange(x.shape[0]), grad_out)
    return value, net.grad


def _td_loss_grad(net, x, actions, y, loss, delta, ws, rows, grad_out):
    """Kernel: forward with cache, loss of ``Q(s, a)`` vs ``y``, backward into ``net.grad``."""
    q = net._forward(x, ws)
    d = q[rows, actions] - y
    value, g = _mse(d) if loss == "mse" else _huber(d, delta)
    grad_out.fill(0.0)
    grad_out[rows, actions] = g
    net._backward(grad_out)
    return value


class DQNAgent:
    """One UAV's deep Q-learner (Algorithm 1): online and target nets, replay, optimiser.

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

    Attributes
    ----------
    online, target : MLP
    memory : ReplayMemory
    optimizer : Adam or SGD
    steps : int
        Exploratory :meth:`act` calls so far (position of the epsilon schedule).
    updates : int
        Gradient updates so far (position of the learning-rate schedule).

    Examples
    --------
    >>> import numpy as np
    >>> from u2dmarkov.dqn import DQNAgent, DQNConfig, Transition
    >>> agent = DQNAgent(obs_dim=2, n_actions=3,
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

    def __init__(self, obs_dim, n_actions=N_ACTIONS, config=None, rng=None):
        self.config = DQNConfig() if config is None else config
        if not isinstance(self.config, DQNConfig):
            raise ValueError(f"config must be a DQNConfig, got {type(config).__name__}")
        self.obs_dim = _check_int("obs_dim", obs_dim, 1)
        self.n_actions = _check_int("n_actions", n_actions, 1)
        self.rng = np.random.default_rng(self.config.seed) if rng is None else _check_rng(rng)
        cfg = self.config
        self.online = MLP(cfg.layer_sizes(obs_dim, n_actions), self.rng)
        self.target = self.online.copy()
        self.memory = ReplayMemory(cfg.memory_size, obs_dim, n_actions)
        if cfg.optimizer == "adam":
            self.optimizer = Adam(self.online.params, cfg.lr, cfg.adam_betas, cfg.adam_eps,
                                  cfg.flush_threshold)
        else:
            self.optimizer = SGD(self.online.params, cfg.lr, cfg.sgd_momentum,
                                 cfg.flush_threshold)
        self.epsilon_schedule = LinearSchedule(cfg.epsilon_start, cfg.epsilon_end,
                                               cfg.epsilon_decay_steps)
        self.lr_schedule = ExponentialSchedule(cfg.lr, cfg.lr_decay)
        self.steps = 0
        self.updates = 0
        self._x1 = np.zeros((1, obs_dim), np.float32)
        self._ws1 = _Workspace(self.online.sizes, 1, np.float32)
        self._batch = _Batch(cfg.batch_size, obs_dim, n_actions)
        self._ws_online = _Workspace(self.online.sizes, cfg.batch_size, np.float32)
        self._ws_target = _Workspace(self.online.sizes, cfg.batch_size, np.float32)

    @property
    def epsilon(self) -> float:
        """Exploration probability of the next exploratory :meth:`act`."""
        return self.epsilon_schedule(self.steps)

    @property
    def lr(self) -> float:
        """Learning rate of the next :meth:`update`."""
        return self.lr_schedule(self.updates)

    def q_values(self, obs) -> np.ndarray:
        """``Q(s, .)`` of the online network for one state (a new float32 array)."""
        return self._q1(_as_obs(obs, self.obs_dim)).copy()

    def _q1(self, obs):
        self._x1[0] = obs
        return self.online._forward(self._x1, self._ws1)[0]

    def act(self, obs, mask, greedy=False) -> int:
        """Choose an available action for state ``obs``.

        ``greedy=False``: epsilon-greedy (advances the epsilon schedule by one step);
        ``greedy=True``: the masked argmax, no randomness, no schedule change.  The result
        is always an index where ``mask`` is True; an all-False mask raises ``ValueError``.
        """
        x = _as_obs(obs, self.obs_dim)
        m = _as_mask(mask, self.n_actions)
        if greedy:
            return int(_masked_argmax(self._q1(x)[None, :], m[None, :])[0])
        eps = self.epsilon
        self.steps += 1
        if self.rng.random() < eps:                      # explore: uniform over available
            valid = np.flatnonzero(m)
            return int(valid[self.rng.integers(valid.size)])
        return int(_masked_argmax(self._q1(x)[None, :], m[None, :])[0])

    def observe(self, transition: Transition) -> None:
        """Store a transition ``(s, a, r, s', mask(s'), terminal)`` in the replay memory."""
        self.memory.add(transition)

    def update(self):
        """One gradient step on a mini-batch (Algorithm 1, lines 8-10).

        Returns the loss before the step, or ``None`` while the memory holds fewer than
        ``config.learning_starts`` transitions.  Every ``config.target_update`` updates the
        target network becomes a copy of the online one.
        """
        cfg = self.config
        if len(self.memory) < cfg.learning_starts:
            return None
        b = self._batch
        self.memory._sample_into(b, self.rng)
        self._targets(b)
        loss = _td_loss_grad(self.online, b.obs, b.action, b.target, cfg.loss,
                             cfg.huber_delta, self._ws_online, b.rows, b.grad_out)
        self.optimizer.step(self.online.grad, self.lr_schedule(self.updates))
        self.updates += 1
        if self.updates % cfg.target_update == 0:
            np.copyto(self.target.params, self.online.params)
        return loss

    def _targets(self, b):
        """``y = r + rho (1 - terminal) max_{a' available in s'} Q_hat(s', a')``, into
        ``b.target``."""
        q_next = self.target._forward(b.next_obs, self._ws_target)    # scratch view
        np.logical_not(b.next_mask, out=b.next_invalid)
        np.copyto(q_next, -np.inf, where=b.next_invalid)
        np.max(q_next, axis=1, out=b.target)
        np.logical_not(b.terminal, out=b.not_terminal)
        np.multiply(b.not_terminal, self.config.discount, out=b.cont)
        np.multiply(b.target, b.cont, out=b.target)
        np.add(b.target, b.reward, out=b.target)

    # ---- state for checkpoints -------------------------------------------------------------
    def _state(self, prefix):
        meta = {"steps": self.steps, "updates": self.updates, "opt_t": self.optimizer.t,
                "rng": rng_state(self.rng), **self.memory.state()}
        arrays = {f"{prefix}online": self.online.params, f"{prefix}target": self.target.params}
        for k, v in self.optimizer.state_arrays().items():
            arrays[f"{prefix}opt.{k}"] = v
        for k in _MEMORY_ARRAYS:
            arrays[f"{prefix}mem.{k}"] = getattr(self.memory, k)
        return meta, arrays

    def _restore(self, meta, reader, prefix):
        self.online.params[...] = reader.array(f"{prefix}online", self.online.params.shape,
                                               np.float32)
        self.target.params[...] = reader.array(f"{prefix}target", self.target.params.shape,
                                               np.float32)
        for k, v in self.optimizer.state_arrays().items():
            v[...] = reader.array(f"{prefix}opt.{k}", v.shape, v.dtype)
        for k in _MEMORY_ARRAYS:
            arr = getattr(self.memory, k)
            arr[...] = reader.array(f"{prefix}mem.{k}", arr.shape, arr.dtype)
        self.steps = reader.meta_get(meta, "steps", int, lo=0)
        self.updates = reader.meta_get(meta, "updates", int, lo=0)
        self.optimizer.t = reader.meta_get(meta, "opt_t", int, lo=0)
        size = reader.meta_get(meta, "size", int, lo=0)
        position = reader.meta_get(meta, "position", int, lo=0)
        if size > self.memory.capacity or position >= self.memory.capacity:
            reader.fail(f"replay counters size={size}, position={position} exceed the "
                        f"capacity {self.memory.capacity}")
        self.memory.size, self.memory.position = size, position
        self.rng = rng_from_state(reader.meta_get(meta, "rng", dict), reader)

    def save(self, path) -> None:
        """Write the agent's whole state (nets, optimiser, memory, rng, counters) to ``path``."""
        meta, arrays = self._state("")
        meta = {"format": _FMT_AGENT, "version": CHECKPOINT_VERSION,
                "config": self.config.to_dict(), "obs_dim": self.obs_dim,
                "n_actions": self.n_actions, "agent": meta}
        atomic_savez(path, meta, arrays)

    @classmethod
    def load(cls, path, config=None) -> "DQNAgent":
        """Read an agent written by :meth:`save`; ``config``, if given, must match the saved one."""
        meta, arrays = read_npz(path, _FMT_AGENT)
        reader = _Reader(path, arrays)
        saved = reader.config(meta, config)
        agent = cls(reader.meta_get(meta, "obs_dim", int, lo=1),
                    reader.meta_get(meta, "n_actions", int, lo=1), saved)
        agent._restore(reader.meta_get(meta, "agent", dict), reader, "")
        return agent


# =======================================================================================
# Multi-agent trainer (Algorithm 1 for every UAV)
# =======================================================================================
@dataclass
class TrainResult:
    """Per-episode statistics of :func:`train_multi_agent` (all episodes since the start,
    including those before a resume), and the trained agents."""

    agent_names: tuple
    """Agent names, the column order of the arrays."""
    returns: np.ndarray
    """Undiscounted return per episode and agent, shape ``(E, N)``."""
    discounted: np.ndarray
    """Discounted return ``sum_n rho^n r^(n)`` (the paper's utility from the start state),
    shape ``(E, N)``."""
    lengths: np.ndarray
    """Cycles per episode, shape ``(E,)``."""
    mean_loss: np.ndarray
    """Mean training loss per episode and agent (NaN where no update ran), shape ``(E, N)``."""
    trainer: "MultiAgentDQN" = field(repr=False, default=None)
    """The agents after training."""

    @property
    def total(self) -> np.ndarray:
        """Total (all agents) undiscounted return per episode, shape ``(E,)``."""
        return self.returns.sum(axis=1)


def _episode_seed(seed, episode):
    """Seed for ``env.reset`` in episode ``episode``: a pure function of (seed, episode)."""
    return int(np.random.SeedSequence([seed, 0x5EED, episode]).generate_state(1)[0])


class MultiAgentDQN:
    """The agents of Algorithm 1: one :class:`DQNAgent` per UAV, all on the joint state.

    Agent ``k`` gets its own generator from ``SeedSequence(seed).spawn``, and episode ``e``
    resets the environment with a seed derived from ``(seed, e)``, so a run is determined by
    ``seed`` and can be resumed from a checkpoint bit for bit.

    Parameters
    ----------
    agent_names : sequence of str
    obs_dim : int
    n_actions : int, optional
    config : DQNConfig, optional
    seed : int, optional
        ``config.seed`` if omitted.

    Examples
    --------
    >>> from u2dmarkov.dqn import MultiAgentDQN, DQNConfig
    >>> team = MultiAgentDQN(["uav_0", "uav_1"], obs_dim=6, config=DQNConfig(hidden=1))
    >>> sorted(team.agents), team.agents["uav_0"].online.sizes
    (['uav_0', 'uav_1'], (6, 250, 27))
    """

    def __init__(self, agent_names, obs_dim, n_actions=N_ACTIONS, config=None, seed=None):
        self.config = DQNConfig() if config is None else config
        if not isinstance(self.config, DQNConfig):
            raise ValueError(f"config must be a DQNConfig, got {type(config).__name__}")
        names = tuple(agent_names)
        if not names or len(set(names)) != len(names) or \
                not all(isinstance(n, str) for n in names):
            raise ValueError(f"agent_names must be distinct strings, got {agent_names!r}")
        self.agent_names = names
        self.seed = self.config.seed if seed is None else _check_int("seed", seed, 0)
        self.obs_dim = _check_int("obs_dim", obs_dim, 1)
        self.n_actions = _check_int("n_actions", n_actions, 1)
        children = np.random.SeedSequence(self.seed).spawn(len(names))
        self.agents = {name: DQNAgent(obs_dim, n_actions, self.config,
                                      np.random.default_rng(child))
                       for name, child in zip(names, children)}
        self.episode = 0
        self._history = {"returns": [], "discounted": [], "lengths": [], "mean_loss": []}

    def act(self, obs, infos, greedy=False) -> dict:
        """Actions for every agent in ``obs`` (the mask from ``infos[name]["action_mask"]``)."""
        return {name: self.agents[name].act(obs[name], _action_mask(infos, name), greedy)
                for name in obs if name in self.agents}

    def run_episode(self, env, *, train=True, max_cycles=None, options=None) -> dict:
        """Play one episode; with ``train=True`` also store transitions and update every agent
        once per cycle (Algorithm 1), and record the statistics.

        Returns ``{"returns": {name: float}, "discounted": {...}, "length": int,
        "mean_loss": {...}}``.
        """
        rho = self.config.discount
        obs, infos = env.reset(seed=_episode_seed(self.seed, self.episode), options=options)
        ret = {n: 0.0 for n in self.agent_names}
        disc = {n: 0.0 for n in self.agent_names}
        losses = {n: [] for n in self.agent_names}
        t = 0
        while list(env.agents) and (max_cycles is None or t < max_cycles):
            actions = self.act({n: obs[n] for n in env.agents}, infos, greedy=not train)
            next_obs, rewards, terms, truncs, next_infos = env.step(actions)
            for name, action in actions.items():
                r = float(rewards[name])
                ret[name] += r
                disc[name] += rho ** t * r
                if train:
                    terminal = bool(terms[name])
                    mask = None if terminal else _action_mask(next_infos, name)
                    agent = self.agents[name]
                    agent.observe(Transition(obs[name], action, r, next_obs[name], mask,
                                             terminal))
                    loss = agent.update()
                    if loss is not None:
                        losses[name].append(loss)
            obs, infos, t = next_obs, next_infos, t + 1
            if all(terms[n] or truncs[n] for n in actions):
                break
        stats = {"returns": ret, "discounted": disc, "length": t,
                 "mean_loss": {n: float(np.mean(v)) if v else math.nan
                               for n, v in losses.items()}}
        if train:
            h = self._history
            h["returns"].append([ret[n] for n in self.agent_names])
            h["discounted"].append([disc[n] for n in self.agent_names])
            h["lengths"].append(t)
            h["mean_loss"].append([stats["mean_loss"][n] for n in self.agent_names])
            self.episode += 1
        return stats

    def result(self) -> TrainResult:
        """The statistics of all training episodes so far."""
        n = len(self.agent_names)
        h = self._history
        return TrainResult(self.agent_names,
                           np.array(h["returns"], float).reshape(-1, n),
                           np.array(h["discounted"], float).reshape(-1, n),
                           np.array(h["lengths"], np.int64),
                           np.array(h["mean_loss"], float).reshape(-1, n), self)

    # ---- checkpoints ---------------------------------------------------------------------
    def save(self, path) -> None:
        """Write the whole training state to ``path`` (``.npz``, atomic, no pickle)."""
        res = self.result()
        agent_meta, arrays = [], {}
        for k, name in enumerate(self.agent_names):
            meta, arr = self.agents[name]._state(f"agent{k}.")
            agent_meta.append(meta)
            arrays.update(arr)
        arrays.update({"history.returns": res.returns, "history.discounted": res.discounted,
                       "history.lengths": res.lengths, "history.mean_loss": res.mean_loss})
        meta = {"format": _FMT_TEAM, "version": CHECKPOINT_VERSION,
                "config": self.config.to_dict(), "agent_names": list(self.agent_names),
                "obs_dim": self.obs_dim, "n_actions": self.n_actions, "seed": self.seed,
                "episode": self.episode, "agents": agent_meta}
        atomic_savez(path, meta, arrays)

    @classmethod
    def load(cls, path, config=None) -> "MultiAgentDQN":
        """Read a state written by :meth:`save`; ``config``, if given, must match."""
        meta, arrays = read_npz(path, _FMT_TEAM)
        reader = _Reader(path, arrays)
        saved = reader.config(meta, config)
        names = reader.meta_get(meta, "agent_names", list)
        agents_meta = reader.meta_get(meta, "agents", list)
        if len(agents_meta) != len(names):
            reader.fail(f"{len(agents_meta)} agent states for {len(names)} agent names")
        try:
            team = cls(names, reader.meta_get(meta, "obs_dim", int, lo=1),
                       reader.meta_get(meta, "n_actions", int, lo=1), saved,
                       reader.meta_get(meta, "seed", int, lo=0))
        except ValueError as exc:
            reader.fail(str(exc))
        for k, name in enumerate(names):
            if not isinstance(agents_meta[k], dict):
                reader.fail(f"agent state {k} is not a mapping")
            team.agents[name]._restore(agents_meta[k], reader, f"agent{k}.")
        team.episode = reader.meta_get(meta, "episode", int, lo=0)
        n = len(names)
        h = {key: reader.array(f"history.{key}", (team.episode, n), np.float64)
             for key in ("returns", "discounted", "mean_loss")}
        h["lengths"] = reader.array("history.lengths", (team.episode,), np.int64)
        team._history = {k: v.tolist() for k, v in h.items()}
        return team


def _action_mask(infos, name):
    try:
        return infos[name]["action_mask"]
    except (KeyError, TypeError, IndexError):
        raise ValueError(f"infos[{name!r}]['action_mask'] is missing; the environment must "
                         f"report the available actions of every live agent") from None


#: Returned by a :func:`train_multi_agent` callback to stop training (a unique object: no
#: other return value, True included, stops it).
STOP_TRAINING = object()


def train_multi_agent(env, config=None, n_episodes=100, *, seed=None, max_cycles=None,
                      callback: Callable | None = None, progress=False,
                      checkpoint_path=None, checkpoint_every=None,
                      resume_from=None, on_checkpoint=None) -> TrainResult:
    """Train one DQN per agent of ``env`` with Algorithm 1.

    Every cycle each agent picks an epsilon-greedy available action on the joint state, the
    environment steps once, and each agent stores its transition and makes one gradient
    step, copying its target network every ``tau`` updates.

    Parameters
    ----------
    env
        PettingZoo-style parallel environment: ``possible_agents``, ``agents``,
        ``reset(seed, options) -> (obs, infos)``, ``step(actions) -> (obs, rewards,
        terminations, truncations, infos)``; ``infos[name]["action_mask"]`` is the bool mask
        of available actions, ``obs[name]`` the joint-state vector.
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
        :meth:`MultiAgentDQN.run_episode`); returning :data:`STOP_TRAINING` stops training,
        any other return value is ignored (a progress bar's ``update()`` returns True when
        it redraws: that must not stop training).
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

    Returns
    -------
    TrainResult
    """
    n_episodes = _check_int("n_episodes", n_episodes, 0)
    if max_cycles is not None:
        _check_int("max_cycles", max_cycles, 1)
    if checkpoint_every is not None:
        _check_int("checkpoint_every", checkpoint_every, 1)
        if checkpoint_path is None:
            raise ValueError("checkpoint_every needs a checkpoint_path")
    if resume_from is not None:
        team = MultiAgentDQN.load(resume_from, config)
        if seed is not None and seed != team.seed:
            raise ValueError(f"seed {seed} differs from the checkpoint's seed {team.seed}")
        obs_dim = team.obs_dim
    else:
        cfg = DQNConfig() if config is None else config
        team_seed = cfg.seed if seed is None else _check_int("seed", seed, 0)
        obs, _ = env.reset(seed=_episode_seed(team_seed, 0))
        first = next(iter(obs))
        obs_dim = int(np.asarray(obs[first]).size)
        team = MultiAgentDQN(list(env.possible_agents), obs_dim, N_ACTIONS, cfg, team_seed)
    if set(env.possible_agents) != set(team.agent_names):
        raise ValueError(f"env agents {list(env.possible_agents)} do not match the trainer's "
                         f"{list(team.agent_names)}")
    while team.episode < n_episodes:
        stats = team.run_episode(env, train=True, max_cycles=max_cycles)
        if progress:
            total = sum(stats["returns"].values())
            eps = team.agents[team.agent_names[0]].epsilon
            print(f"episode {team.episode}/{n_episodes}: total return {total:.4f}, "
                  f"cycles {stats['length']}, epsilon {eps:.3f}", file=sys.stderr)
        stop = callback is not None and callback(team.episode - 1, stats) is STOP_TRAINING
        if checkpoint_every is not None and team.episode % checkpoint_every == 0:
            team.save(checkpoint_path)
            if on_checkpoint is not None:
                on_checkpoint(team)
        if stop:
            break
    if checkpoint_path is not None:
        team.save(checkpoint_path)
        if on_checkpoint is not None:
            on_checkpoint(team)
    return team.result()


# =======================================================================================
# Checkpoint files: .npz + JSON metadata, atomic writes, strict reads
# =======================================================================================
_FMT_MLP = "u2dmarkov.dqn.MLP"
_FMT_AGENT = "u2dmarkov.dqn.DQNAgent"
_FMT_TEAM = "u2dmarkov.dqn.MultiAgentDQN"
class _Reader(Reader):
    """A :class:`~u2dmarkov.checkpoint.Reader` that also checks a saved config."""

    def config(self, meta, expected):
        try:
            saved = DQNConfig.from_dict(self.meta_get(meta, "config", dict))
        except (TypeError, ValueError) as exc:
            self.fail(f"invalid config ({exc})")
        if expected is not None:
            if not isinstance(expected, DQNConfig):
                raise ValueError(f"config must be a DQNConfig, got {type(expected).__name__}")
            diff = _config_diff(saved, expected)
            if diff:
                self.fail("config does not match the expected one: " + "; ".join(diff))
        return saved
