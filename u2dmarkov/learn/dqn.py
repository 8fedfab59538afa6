"""Multi-agent deep Q-learning in NumPy (Section V-D, Algorithm 1; settings of Section VII).

One learner per UAV learns ``Q_i(s, a_i)`` on the *joint* state ``s`` (all UAVs' positions)
with 27 outputs, one per lattice move, masked to the moves available at ``s``.
:class:`MultiAgentDQN` holds the learners of all UAVs; train it with
``u2dmarkov.learn.training.train("dqn", env, budget, seed)`` (the one training entry
point).  Everything is float32 NumPy; no deep-learning framework is needed.  The
cooperative variants (parameter sharing, VDN) are in :mod:`u2dmarkov.learn.coop` and share
this module's team base class (:class:`TeamLearner`); every learner follows the protocol of
:mod:`u2dmarkov.learn.learner`.

Reading order (top to bottom): configuration (:class:`DQNConfig`), the single agent
(:class:`DQNAgent`), the team base class (:class:`TeamLearner`), :class:`MultiAgentDQN`.
What they are built on: the Q-learning core (TD target and loss, epsilon-greedy, the stacked
learners :class:`~u2dmarkov.learn.qlearning.DQNCore`) in :mod:`u2dmarkov.learn.qlearning`,
the replay memory in :mod:`u2dmarkov.learn.replay`, the networks in
:mod:`u2dmarkov.learn.networks`, the optimisers in :mod:`u2dmarkov.learn.optim`, the losses and
schedules in :mod:`u2dmarkov.learn.losses`.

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
* **The team updates together.**  The UAVs' networks are one
  :class:`~u2dmarkov.learn.networks.MLPStack` and one optimiser: every cycle each UAV
  stores its transition, then all UAVs make their gradient step at once (a batched matrix
  product per layer over the agent axis).  Each UAV still draws its mini-batch and its
  exploration from its own generator, so the result is the same as UAVs updating one
  after the other.
* **Divergence.**  A non-finite TD loss, gradient or weight stops training with
  :class:`~u2dmarkov.learn.optim.DivergenceError` naming the UAV; checkpoints holding
  non-finite arrays are refused on load.
* **Checkpoints** are ``.npz`` archives (never pickle) written atomically; they hold the
  whole training state (per learner: online and target networks, optimiser moments and
  step counts, replay memory, generator states, epsilon and learning-rate positions; the
  history and evaluation curve of :mod:`u2dmarkov.learn.learner`) so that a resumed run is
  bit-for-bit the uninterrupted one.  Files of v0.1.0, whose configuration carried the
  discount, still load: that discount becomes the trainer's and must match the
  environment's.
"""
from __future__ import annotations

import math
from abc import abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..game.lattice import N_ACTIONS
from ..util.checkpoint import CHECKPOINT_VERSION, atomic_savez, read_npz, rng_from_state, rng_state
from ..util.checks import as_choice, as_int, as_lr, as_mask, as_obs, as_real, as_rng
from .learner import ConfigBase, Learner, LearnerReader, as_discount, env_discount, episode_seed
from .losses import LOSSES
# HIDDEN_PRESETS: the presets DQNConfig.hidden names
from .networks import HIDDEN_PRESETS, MLP, as_hidden, hidden_sizes
from .optim import OPTIMIZERS, as_flush_threshold, make_optimizer
from .qlearning import DQNCore
from .replay import Transition

__all__ = ["DQNConfig", "DQNAgent", "TeamLearner", "MultiAgentDQN", "action_mask_of",
           "LOAD_MAX_BATCH_BYTES", "check_learner_sizes", "restore_optimizer_array"]


# =======================================================================================
# Configuration
# =======================================================================================
@dataclass(frozen=True)
class DQNConfig(ConfigBase):
    """Hyper-parameters of the deep Q-learners (Table III and Section VII): of the
    independent learners (:class:`MultiAgentDQN`, ``algo = "dqn"``) and, as the subclasses
    :class:`u2dmarkov.learn.coop.SharedDQNConfig` and
    :class:`u2dmarkov.learn.coop.VDNConfig` with the same fields, of the cooperative ones.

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
        as_choice(self.loss, f"{cls}.loss", LOSSES)
        as_real(self.huber_delta, f"{cls}.huber_delta", 0.0, lo_open=True)
        as_choice(self.optimizer, f"{cls}.optimizer", OPTIMIZERS)
        betas = self.adam_betas
        if not isinstance(betas, (tuple, list)) or len(betas) != 2:
            raise ValueError(f"{cls}.adam_betas must be a pair (beta1, beta2), got {betas!r}")
        for k, b in enumerate(betas):
            as_real(b, f"{cls}.adam_betas[{k}]", 0.0, 1.0, hi_open=True)
        object.__setattr__(self, "adam_betas", (float(betas[0]), float(betas[1])))
        as_real(self.adam_eps, f"{cls}.adam_eps", 0.0, lo_open=True)
        as_real(self.sgd_momentum, f"{cls}.sgd_momentum", 0.0, 1.0, hi_open=True)
        try:
            as_flush_threshold(self.flush_threshold, np.float32)
        except (TypeError, ValueError) as exc:
            raise type(exc)(f"{cls}.{exc}") from None

    @property
    def hidden_sizes(self) -> tuple:
        """The hidden widths as a tuple (the preset resolved)."""
        return hidden_sizes(self.hidden)

    def layer_sizes(self, obs_dim, n_actions=N_ACTIONS) -> tuple:
        """``(obs_dim, *hidden_sizes, n_actions)``."""
        return (int(obs_dim), *self.hidden_sizes, int(n_actions))

    def make_optimizer(self, params):
        """The configured optimiser (``optimizer``, ``lr``, ``adam_*``, ``sgd_momentum``,
        ``flush_threshold``) over the array ``params``
        (:func:`u2dmarkov.learn.optim.make_optimizer`)."""
        return make_optimizer(self.optimizer, params, self.lr, betas=self.adam_betas,
                              eps=self.adam_eps, momentum=self.sgd_momentum,
                              flush_threshold=self.flush_threshold)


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
        self._bind(DQNCore(obs_dim, n_actions, config, [rng],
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
        weight raises :class:`~u2dmarkov.learn.optim.DivergenceError`.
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
        arrays.update(self.memory.arrays(f"{prefix}mem."))
        return meta, arrays

    def _restore(self, meta, reader, prefix):
        core, k = self._core, self.row
        for name, arr in (("online", self.online.params), ("target", self.target.params),
                          *((f"opt.{key}", v) for key, v in self.optimizer_arrays().items())):
            arr[...] = restore_optimizer_array(reader, f"{prefix}{name}", arr)
        self.memory.restore(meta, reader, f"{prefix}mem.")
        core.steps[k] = reader.count(meta, "steps", prefix=prefix)
        core.updates[k] = updates = reader.count(meta, "updates", prefix=prefix)
        core.optimizer._t[k] = reader.count(meta, "opt_t", prefix=prefix)
        if core.optimizer._t[k] != updates:
            reader.fail(f"metadata {prefix}opt_t = {int(core.optimizer._t[k])} differs from "
                        f"its updates = {updates} (one optimiser step per update)")
        core.rngs[k] = rng_from_state(reader.meta_get(meta, "rng", dict), reader,
                                      f"{prefix}rng")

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
        obs_dim = reader.meta_get(meta, "obs_dim", int, lo=1)
        n_actions = reader.meta_get(meta, "n_actions", int, lo=1)
        check_learner_sizes(reader, saved, obs_dim, n_actions)
        agent = cls(obs_dim, n_actions, saved, discount=discount)
        agent._restore(reader.meta_get(meta, "agent", dict), reader, "")
        return agent


# =======================================================================================
# The team base class (independent, parameter-shared and value-decomposed learners)
# =======================================================================================
def action_mask_of(infos, name):
    """``infos[name]["action_mask"]``: the actions available to agent ``name``, as a
    PettingZoo-style environment reports them (``ValueError`` when it does not)."""
    try:
        return infos[name]["action_mask"]
    except (KeyError, TypeError, IndexError):
        raise ValueError(f"infos[{name!r}]['action_mask'] is missing; the environment must "
                         f"report the available actions of every live agent") from None


class TeamLearner(Learner):
    """What every multi-agent deep learner here shares: construction on a
    :class:`~u2dmarkov.learn.qlearning.DQNCore`, the live agents' inputs, the greedy arrays
    and the checkpoint layout; episodes, statistics and checkpoints follow
    :class:`u2dmarkov.learn.learner.Learner`.  Subclasses: :class:`MultiAgentDQN`,
    :class:`u2dmarkov.learn.coop.SharedDQN`, :class:`u2dmarkov.learn.coop.VDN`.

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
        self._build(as_discount(discount))

    @classmethod
    def from_env(cls, env, config=None, seed=None):
        """A learner for ``env``'s agents, observation size and discount."""
        cfg = cls._config(config)
        team_seed = cfg.seed if seed is None else as_int(seed, "seed", 0)
        obs, _ = env.reset(seed=episode_seed(team_seed, 0))
        obs_dim = int(np.asarray(obs[next(iter(obs))]).size)
        return cls(list(env.possible_agents), obs_dim, N_ACTIONS, cfg, team_seed,
                   discount=env_discount(env))

    # ---- what a subclass provides ------------------------------------------------------
    @abstractmethod
    def _build(self, discount):
        """Create the learners, among them ``self._core`` (a
        :class:`~u2dmarkov.learn.qlearning.DQNCore`)."""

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
                masks[k] = as_mask(action_mask_of(infos, name), self.n_actions,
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
        self._core = DQNCore(self.obs_dim, self.n_actions, self.config,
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
            mask = None if terminal else action_mask_of(next_infos, name)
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

    @classmethod
    def _check_sizes(cls, meta, reader, names, config):
        check_learner_sizes(reader, config, reader.meta_get(meta, "obs_dim", int, lo=1),
                            reader.meta_get(meta, "n_actions", int, lo=1),
                            [f"agent{k}." for k in range(len(names))])


# =======================================================================================
# Checkpoint files: .npz + JSON metadata, atomic writes, strict reads
# =======================================================================================
_FMT_AGENT = "u2dmarkov.dqn.DQNAgent"

#: The largest mini-batch scratch memory a checkpoint's configuration may ask the deep
#: Q-learners to allocate when it is loaded [bytes] (``batch_size`` is the one size of a
#: learner no array of the file shows): 2 GiB, against about 1 MB per UAV at the paper's
#: settings.
LOAD_MAX_BATCH_BYTES = 2 ** 31


def check_learner_sizes(reader, config, obs_dim, n_actions, prefixes=("",), *, pooled=1,
                        joint=0):
    """The sizes of deep Q-learners of ``config``, checked before they are built (for
    :meth:`Learner.load`): ``{prefix}online`` (a network) and ``{prefix}mem.obs`` (its
    replay memory) of the file must have the shapes the configuration and metadata
    imply, for each of ``prefixes`` (``pooled``: memory and batch scaled by it, as
    :class:`SharedDQN`'s; ``joint``: that many stacked networks with one joint memory, as
    :class:`VDN`'s), and the mini-batch buffers, which no array shows, must fit in
    :data:`LOAD_MAX_BATCH_BYTES`; ``reader.fail`` otherwise."""
    sizes = config.layer_sizes(obs_dim, n_actions)
    n_params = sum((a + 1) * b for a, b in zip(sizes[:-1], sizes[1:]))
    for prefix in prefixes:
        if joint:
            reader.expect_shapes({f"{prefix}online": (joint, n_params),
                                  f"{prefix}mem.obs": (config.memory_size, joint, obs_dim)})
        else:
            reader.expect_shapes({f"{prefix}online": (n_params,),
                                  f"{prefix}mem.obs": (config.memory_size * pooled, obs_dim)})
    # online and target inputs, activations, deltas (float32) and ReLU masks, per network
    batch = config.batch_size * pooled
    n_nets = len(prefixes) * max(joint, 1)
    nbytes = 2 * n_nets * batch * (9 * sum(s + 1 for s in sizes) + 14 * n_actions)
    if nbytes > LOAD_MAX_BATCH_BYTES:
        reader.fail(f"config batch_size = {config.batch_size} would need "
                    f"{nbytes / 2 ** 30:.1f} GiB of mini-batch buffers, over "
                    f"LOAD_MAX_BATCH_BYTES = {LOAD_MAX_BATCH_BYTES / 2 ** 30:.0f} GiB")


def restore_optimizer_array(reader, key, arr):
    """Entry ``key`` of a deep Q-learner's checkpoint, read into the shape and dtype of
    ``arr``: finite, and Adam's second moments (``opt.v``) >= 0 (a negative one makes
    its next step NaN)."""
    got = reader.array(key, arr.shape, arr.dtype)
    if key.endswith("opt.v"):
        reader.nonneg(key, got)
    return got
