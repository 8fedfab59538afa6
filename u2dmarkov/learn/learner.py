"""The learner protocol: what every learner of the toolkit shares.

Every learner -- the deep Q-learners of :mod:`u2dmarkov.learn.dqn` and :mod:`u2dmarkov.learn.coop`
(:class:`~u2dmarkov.learn.dqn.MultiAgentDQN`, :class:`~u2dmarkov.learn.coop.SharedDQN`,
:class:`~u2dmarkov.learn.coop.VDN`), REINFORCE (:class:`~u2dmarkov.learn.pg.PGLearner`) and tabular
Q-learning (:class:`~u2dmarkov.learn.tabular.IQLLearner`) -- is a :class:`Learner`: an object
holding its whole training state in arrays, trained episode by episode
(:meth:`Learner.run_episode`), with a greedy :class:`~u2dmarkov.game.policies.Policy`
(:meth:`Learner.policy`) and checkpoints from which a run resumes bit for bit
(:meth:`Learner.save`, :meth:`Learner.load`).  :func:`u2dmarkov.learn.training.train` is the
one entry point that trains them; :func:`u2dmarkov.learn.training.fit` is the loop it runs.

Decisions (docs/model.md, "One learner protocol"):

* **Budget in environment steps.**  Training (:func:`u2dmarkov.learn.training.train`) runs
  until the learner has made ``budget`` environment steps (one ``env.step``, one cycle of
  the joint game), so learners can be given equal budgets.  A budget that is not a
  multiple of the episode length ends with the **last episode cut at the budget**: that
  episode is truncated (not terminated, the learner bootstraps through it) after the
  remaining steps, and it counts as an episode of the statistics (with its shorter
  return).  Exactly ``budget`` steps are made.
  A learner whose last episode was cut cannot be trained further (``ValueError``): the
  cut episode cannot be continued, so the longer run would not be the uninterrupted one.
* **Episodes.**  Episode ``e`` resets the environment with ``seed = episode_seed(seed,
  e)`` (a pure function of the learner's seed and ``e``), so a run depends on its seed
  only.  The per-episode statistics are the **undiscounted** return ``sum_c r_i^(c)`` and
  the **discounted** return ``sum_c rho^c r_i^(c)`` of every UAV (the paper's utility from
  the start state), the length and the mean training loss (NaN where none was computed).
* **The discount comes from the environment** (``env.params.discount``, i.e.
  :class:`u2dmarkov.Params`), never from a learner's configuration: a learner takes it
  from the first environment it runs on, keeps it in its checkpoints and refuses an
  environment with another one (``ValueError``).
* **Greedy evaluation curve.**  With an ``evaluate`` function and ``eval_every`` steps,
  training evaluates the greedy policy after every episode that reaches or crosses a
  multiple of ``eval_every`` environment steps, and stores ``(env steps, per-UAV utility)``
  in the learner's history (hence in its checkpoints).  Greedy episodes draw nothing from
  the learner's generators and change none of its arrays, so evaluating does not change
  training.
* **Checkpoints** (:meth:`Learner.save`) are ``.npz`` archives with JSON metadata
  (:mod:`u2dmarkov.util.checkpoint`: never pickled, written atomically) holding the whole
  training state: the learner's arrays and generator states (each learner's ``_state``
  says which), the configuration, seed, discount, episode and step counts and the history,
  evaluation curve included.  Training writes one every ``checkpoint_every`` episodes
  and at the end; checkpoints fall on episode ends only.
"""
from __future__ import annotations

import dataclasses
import math
import reprlib
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..game.policies import Policy
from ..util.checkpoint import CHECKPOINT_VERSION, COUNT_MAX, Reader, atomic_savez, read_npz
from ..util.checks import as_int, as_real
from ..util.portable import int_power

__all__ = ["ConfigBase", "History", "Learner", "GreedyPolicy", "CheckedReader",
           "LearnerReader", "episode_seed", "env_discount", "as_discount"]

def episode_seed(seed, episode) -> int:
    """Seed for ``env.reset`` in episode ``episode``: a pure function of (seed, episode)."""
    return int(np.random.SeedSequence([seed, 0x5EED, episode]).generate_state(1)[0])


# =======================================================================================
# Configurations
# =======================================================================================
class ConfigBase:
    """What the learners' frozen configuration dataclasses share: :meth:`replace`,
    :meth:`to_dict`, :meth:`from_dict`, and :attr:`algo`, the learner they configure
    (:data:`u2dmarkov.learn.training.ALGOS`)."""

    algo: ClassVar[str] = None

    def replace(self, **changes):
        """A validated copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """The fields as JSON-compatible values (tuples as lists)."""
        return {k: list(v) if isinstance(v, tuple) else v
                for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_dict(cls, d):
        """Inverse of :meth:`to_dict` (unknown keys are a ``ValueError``)."""
        if not isinstance(d, dict):
            raise TypeError(f"{cls.__name__}.from_dict needs a dict, got {type(d).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"unknown {cls.__name__} field(s) {unknown}; allowed: "
                             f"{sorted(names)}{cls._unknown_hint(unknown)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})

    @classmethod
    def _unknown_hint(cls, unknown) -> str:
        return ("; the discount is the environment's Params.discount, not a configuration "
                "field" if "discount" in unknown else "")

    def differences(self, other) -> list:
        """``["field: mine != other's", ...]`` for every field that differs."""
        return [f"{f.name}: {getattr(self, f.name)!r} != {getattr(other, f.name)!r}"
                for f in dataclasses.fields(self)
                if getattr(self, f.name) != getattr(other, f.name)]


# =======================================================================================
# Statistics
# =======================================================================================
@dataclass(frozen=True)
class History:
    """A learner's statistics: one row per training episode (all episodes since the start,
    those before a resume included) and its greedy-evaluation curve.

    Attributes
    ----------
    agent_names : tuple of str
        The column order of the per-agent arrays.
    undiscounted : ndarray, shape (E, N)
        Undiscounted return ``sum_c r_i^(c)`` per episode and agent.
    discounted : ndarray, shape (E, N)
        Discounted return ``sum_c rho^c r_i^(c)`` per episode and agent.
    lengths : ndarray of int, shape (E,)
        Cycles (environment steps) per episode.
    mean_loss : ndarray, shape (E, N)
        Mean training loss per episode and agent (NaN where none was computed); for a
        learner with one loss for the team (shared DQN, VDN) that loss in every column.
    eval_steps : ndarray of int, shape (M,)
        Environment steps done at each greedy evaluation.
    eval_utilities : ndarray, shape (M, N)
        Per-UAV discounted utility of the greedy episode from the start positions.
    """

    agent_names: tuple
    undiscounted: np.ndarray
    discounted: np.ndarray
    lengths: np.ndarray
    mean_loss: np.ndarray
    eval_steps: np.ndarray
    eval_utilities: np.ndarray

    @property
    def total_undiscounted(self) -> np.ndarray:
        """Total (all agents) undiscounted return per episode, shape ``(E,)``."""
        return self.undiscounted.sum(axis=1)

    @property
    def total_discounted(self) -> np.ndarray:
        """Total (all agents) discounted return per episode, shape ``(E,)``: the training
        curve."""
        return self.discounted.sum(axis=1)

    @property
    def eval_total(self) -> np.ndarray:
        """Total utility at each evaluation, shape ``(M,)``."""
        return self.eval_utilities.sum(axis=1)


_HISTORY = (("undiscounted", "history.undiscounted"), ("discounted", "history.discounted"),
            ("mean_loss", "history.mean_loss"), ("lengths", "history.lengths"),
            ("eval_steps", "history.eval_steps"), ("eval_utilities", "history.eval_utilities"))


def env_discount(env):
    """``env.params.discount``, validated: the discount ``rho`` a learner takes from the
    environment it runs on (``ValueError`` for an environment without one)."""
    try:
        rho = env.params.discount
    except AttributeError:
        raise ValueError("the environment has no params.discount: the discount rho is the "
                         "environment's (u2dmarkov.Params.discount)") from None
    return as_real(rho, "env.params.discount", 0.0, 1.0)


def as_discount(discount, name="discount"):
    """``discount`` validated as ``rho`` in [0, 1], or ``None`` (not known yet)."""
    return None if discount is None else as_real(discount, name, 0.0, 1.0)


# =======================================================================================
# The learner protocol
# =======================================================================================
class Learner(ABC):
    """Base of every learner (module docstring): identity, episodes, statistics, the greedy
    policy, checkpoints.

    A subclass sets :attr:`algo`, :attr:`CONFIG` (its configuration class) and
    ``_FORMAT`` (its checkpoint format name), calls :meth:`_setup` from its constructor,
    and implements :meth:`from_env`, :meth:`act`, :meth:`policy_arrays`, ``_learn`` (and
    ``_start_episode``/``_end_episode`` if it needs them), ``_meta``, ``_from_meta``,
    ``_state`` and ``_restore``.

    Attributes
    ----------
    agent_names : tuple of str
    config
        The learner's configuration (an instance of :attr:`CONFIG`).
    seed : int
    episode : int
        Training episodes done.
    env_steps : int
        Environment steps done in training (the budget used).
    cut : bool
        Whether the last episode was cut at a budget (module docstring).
    """

    algo: ClassVar[str] = None
    CONFIG: ClassVar[type] = None
    _CONFIG_FAMILY: ClassVar[type] = None
    _FORMAT: ClassVar[str] = None

    def _setup(self, agent_names, config, seed):
        names = tuple(agent_names)
        if not names or len(set(names)) != len(names) or \
                not all(isinstance(n, str) for n in names):
            raise ValueError(f"agent_names must be distinct strings, got {agent_names!r}")
        self.agent_names = names
        self._index = {n: k for k, n in enumerate(names)}
        self.config = config
        self.seed = as_int(seed, "seed", 0)
        self.episode = 0
        self.env_steps = 0
        self.cut = False
        self._history = {key: [] for key, _ in _HISTORY}

    @classmethod
    def _config(cls, config):
        """``config`` as this learner's configuration class :attr:`CONFIG` (``None``: the
        defaults).  Any configuration of the learner's family (``_CONFIG_FAMILY``, e.g.
        every :class:`~u2dmarkov.learn.dqn.DQNConfig` for the deep Q-learners) is accepted and
        converted, field for field."""
        if config is None:
            return cls.CONFIG()
        family = cls._CONFIG_FAMILY or cls.CONFIG
        if not isinstance(config, family):
            raise TypeError(f"config must be a {family.__name__}, got {type(config).__name__}")
        if type(config) is not cls.CONFIG:
            config = cls.CONFIG.from_dict(config.to_dict())
        return config

    # ---- what a subclass provides ------------------------------------------------------
    @classmethod
    @abstractmethod
    def from_env(cls, env, config=None, seed=0):
        """A learner for ``env``'s agents and observations (and its discount)."""

    @abstractmethod
    def act(self, obs, infos, greedy=False) -> dict:
        """Actions for every agent in ``obs`` (the masks in ``infos[name]["action_mask"]``);
        ``greedy=True``: the greedy action, drawing no randomness."""

    @abstractmethod
    def policy_arrays(self) -> dict:
        """``{name: ndarray}``: the arrays the greedy action reads (views)."""

    @property
    def discount(self):
        """``rho`` (``None`` until the first environment is seen)."""
        return self._discount

    def _set_discount(self, rho):
        self._discount = rho

    def _start_episode(self, train):
        """Called after every reset."""

    def _learn(self, obs, infos, actions, rewards, next_obs, terms, next_infos) -> dict:
        """Learn from one cycle (training only); ``{name: loss or None}``."""
        return {}

    def _end_episode(self) -> dict:
        """Called after every training episode; ``{name: loss or None}``."""
        return {}

    #: The integer constructor arguments (after the agent names) that rebuild the learner
    #: from a checkpoint, each an attribute of the same name (``_meta``, ``_from_meta``).
    _META_ARGS: ClassVar[tuple] = ()

    def _meta(self) -> dict:
        """What :meth:`_from_meta` needs to rebuild the learner (JSON values)."""
        return {k: getattr(self, k) for k in self._META_ARGS}

    @classmethod
    def _from_meta(cls, meta, reader, names, config, seed, discount):
        return cls(names, *(reader.meta_get(meta, k, int, lo=1) for k in cls._META_ARGS),
                   config, seed, discount=discount)

    @abstractmethod
    def _state(self):
        """``(meta, arrays)`` of the learner's training state for a checkpoint."""

    @abstractmethod
    def _restore(self, meta, reader):
        """Set the training state from a checkpoint's ``meta`` and ``reader``."""

    # ---- shared --------------------------------------------------------------------------
    def policy(self) -> "GreedyPolicy":
        """The greedy policy (:class:`GreedyPolicy`, reading this learner's arrays)."""
        return GreedyPolicy(self)

    def _bind_discount(self, env):
        rho = env_discount(env)
        if self.discount is None:
            self._set_discount(rho)
        elif rho != self.discount:
            raise ValueError(f"the environment's discount params.discount={rho!r} differs from "
                             f"the learner's {self.discount!r} (taken from the first "
                             f"environment it ran on, or from its checkpoint)")
        return rho

    def run_episode(self, env, *, train=True, max_cycles=None, options=None) -> dict:
        """Play one episode; with ``train=True`` also learn, and record the statistics.

        ``max_cycles`` stops the episode after that many cycles (a truncation, the learner
        bootstraps).  Returns ``{"undiscounted": {name: float}, "discounted": {...},
        "length": int, "ended": bool (the environment ended the episode), "mean_loss":
        {...}, "episode": episodes done, "env_steps": steps done}``.
        """
        rho = self._bind_discount(env)
        obs, infos = env.reset(seed=episode_seed(self.seed, self.episode), options=options)
        self._start_episode(train)
        names = self.agent_names
        ret = {n: 0.0 for n in names}
        disc = {n: 0.0 for n in names}
        losses = {n: [] for n in names}
        t, ended = 0, False
        while list(env.agents) and (max_cycles is None or t < max_cycles):
            actions = self.act({n: obs[n] for n in env.agents}, infos, greedy=not train)
            next_obs, rewards, terms, truncs, next_infos = env.step(actions)
            for name in actions:
                r = float(rewards[name])
                ret[name] += r
                disc[name] += int_power(rho, t) * r
            if train:
                _extend(losses, self._learn(obs, infos, actions, rewards, next_obs, terms,
                                            next_infos))
            obs, infos, t = next_obs, next_infos, t + 1
            if all(terms[n] or truncs[n] for n in actions):
                ended = True
                break
        ended = ended or not list(env.agents)
        if train:
            _extend(losses, self._end_episode())
        stats = {"undiscounted": ret, "discounted": disc, "length": t, "ended": ended,
                 "mean_loss": {n: float(np.mean(v)) if v else math.nan
                               for n, v in losses.items()}}
        if train:
            h = self._history
            for key in ("undiscounted", "discounted", "mean_loss"):
                h[key].append([stats[key][n] for n in names])
            h["lengths"].append(t)
            self.episode += 1
            self.env_steps += t
        stats.update(episode=self.episode, env_steps=self.env_steps)
        return stats

    def record_evaluation(self, env_steps, utilities) -> None:
        """Append a point ``(env steps, per-UAV utility)`` to the evaluation curve."""
        u = np.asarray(utilities, dtype=float)
        if u.shape != (len(self.agent_names),):
            raise ValueError(f"utilities must have shape ({len(self.agent_names)},), got "
                             f"{u.shape}")
        self._history["eval_steps"].append(as_int(env_steps, "env_steps", 0))
        self._history["eval_utilities"].append(u.tolist())

    def history(self) -> History:
        """The statistics of all training episodes so far, and the evaluation curve."""
        n = len(self.agent_names)
        h = self._history
        return History(self.agent_names,
                       *(np.array(h[k], float).reshape(-1, n)
                         for k in ("undiscounted", "discounted")),
                       np.array(h["lengths"], np.int64),
                       np.array(h["mean_loss"], float).reshape(-1, n),
                       np.array(h["eval_steps"], np.int64),
                       np.array(h["eval_utilities"], float).reshape(-1, n))

    #: What the run was trained on, as its caller states it (a JSON object, e.g. the
    #: command's settings and ``Params``), or None: kept in every checkpoint, and a run that
    #: resumes through :func:`u2dmarkov.learn.training.train` must state the same.
    identity = None

    def save(self, path) -> None:
        """Write the whole training state to ``path`` (``.npz``, atomic, no pickle)."""
        meta, arrays = self._state()
        hist = self.history()
        arrays.update({name: getattr(hist, key) for key, name in _HISTORY})
        meta.update({"format": self._FORMAT, "version": CHECKPOINT_VERSION,
                     "algo": self.algo, "config": self.config.to_dict(),
                     "agent_names": list(self.agent_names), "seed": self.seed,
                     "episode": self.episode, "env_steps": self.env_steps, "cut": self.cut,
                     "discount": self.discount, **self._meta()})
        if self.identity is not None:
            meta["identity"] = self.identity
        atomic_savez(path, meta, arrays)

    @classmethod
    def load(cls, path, config=None):
        """Read a state written by :meth:`save`; ``config``, if given, must equal the saved
        one.  Every defect of the file is a ``ValueError`` naming the file and the field:
        format, version, metadata (types, bounded counts, generator states), every array's presence, shape, dtype and values (finite;
        actions in range, Adam's second moments >= 0, ...), and the sizes the metadata and
        configuration imply, compared with the arrays *before* the learner is built, so a
        tampered size is refused instead of allocated."""
        meta, arrays = read_npz(path, cls._FORMAT)
        reader = LearnerReader(path, arrays)
        saved, discount = reader.config(meta, config, cls)
        names = reader.names(meta)
        seed = reader.meta_get(meta, "seed", int, lo=0)
        history = reader.history(meta, len(names))
        cls._check_sizes(meta, reader, names, saved)
        try:
            learner = cls._from_meta(meta, reader, names, saved, seed, discount)
        except (TypeError, ValueError) as exc:
            reader.fail(str(exc))
        learner._restore(meta, reader)
        learner.episode = len(history["lengths"])
        learner._history = {k: v.tolist() for k, v in history.items()}
        learner.env_steps = int(history["lengths"].sum())
        cut = meta.get("cut", False)
        if not isinstance(cut, bool):
            reader.fail(f"metadata 'cut' = {cut!r} is not a bool")
        learner.cut = cut
        identity = meta.get("identity")
        if identity is not None and not isinstance(identity, dict):
            reader.fail(f"metadata 'identity' must be an object, got {type(identity).__name__}")
        learner.identity = identity
        return learner

    @classmethod
    def _check_sizes(cls, meta, reader, names, config) -> None:
        """Before the learner the metadata describes is built: the shapes of the largest
        arrays it would allocate against the file's (``reader.expect_shapes``), and any
        buffer no array of the file shows bounded; ``reader.fail`` otherwise."""


def _extend(losses, new):
    for name, loss in (new or {}).items():
        if loss is not None:
            losses[name].append(loss)


# =======================================================================================
# Checkpoint reading: finite arrays only
# =======================================================================================
class CheckedReader(Reader):
    """A :class:`~u2dmarkov.util.checkpoint.Reader` that refuses non-finite float arrays.

    A checkpoint written by a run that diverged would otherwise load and carry NaN weights
    into every later run.  Every learner's checkpoints (:class:`LearnerReader`) and the
    network files of :meth:`u2dmarkov.learn.networks.MLP.load` are read with it.
    """

    def array(self, key, shape, dtype, finite=True):
        arr = super().array(key, shape, dtype)
        if finite and arr.dtype.kind == "f":
            bad = ~np.isfinite(arr)
            if bad.any():
                idx = tuple(int(i) for i in np.argwhere(bad)[0])
                self.fail(f"array {key!r} holds {int(bad.sum())} non-finite value(s) "
                          f"({arr[idx]!r} at index {idx}): the run that wrote it diverged; "
                          f"resume from an earlier checkpoint with a smaller learning rate")
        return arr


class LearnerReader(CheckedReader):
    """A :class:`CheckedReader` that also reads a learner's saved configuration and
    discount."""

    def config(self, meta, expected, learner):
        """``(config, discount)`` of a checkpoint of ``learner`` (a :class:`Learner`
        class); ``expected``, if given, must equal the saved configuration.  A v0.1.0 file
        keeps the discount in its configuration; it is taken from there when the file has
        no ``discount`` entry of its own."""
        d = dict(self.meta_get(meta, "config", dict))
        legacy = d.pop("discount", None)
        try:
            saved = learner.CONFIG.from_dict(d)
        except (TypeError, ValueError) as exc:
            self.fail(f"invalid config ({exc})")
        discount = meta.get("discount", legacy)
        try:
            discount = as_discount(discount, "discount")
        except (TypeError, ValueError) as exc:
            self.fail(str(exc))
        if expected is not None:
            expected = learner._config(expected)
            diff = saved.differences(expected)
            if diff:
                self.fail("config does not match the expected one: " + "; ".join(diff))
        return saved, discount

    def counts(self, meta, key, n, hi=COUNT_MAX):
        """Metadata ``key``: a list of ``n`` integers in ``[0, hi]``."""
        values = self.meta_get(meta, key, list)
        if len(values) != n or not all(isinstance(v, int) and not isinstance(v, bool)
                                       and 0 <= v <= hi for v in values):
            self.fail(f"metadata {key!r} = {reprlib.repr(values)} is not {n} integers in "
                      f"[0, {hi}]")
        return values

    def count(self, meta, key, hi=COUNT_MAX, *, prefix=""):
        """Metadata ``key``: an integer in ``[0, hi]``; messages call it ``prefix + key``
        (counters are bounded so that no int64 counter can overflow)."""
        return self.meta_get(meta, key, int, lo=0, hi=hi, prefix=prefix)

    def names(self, meta):
        """The agent names: a non-empty list of distinct strings."""
        names = self.meta_get(meta, "agent_names", list)
        if not names or not all(isinstance(n, str) for n in names) or \
                len(set(names)) != len(names):
            self.fail(f"metadata 'agent_names' = {reprlib.repr(names)} is not a non-empty "
                      f"list of distinct strings")
        return names

    def expect_shapes(self, shapes):
        """Every ``{name: shape}`` present with that shape (before anything is built)."""
        for key, shape in shapes.items():
            if key not in self.arrays:
                self.fail(f"missing array {key!r}")
            if self.arrays[key].shape != tuple(shape):
                self.fail(f"array {key!r} has shape {self.arrays[key].shape}, expected "
                          f"{tuple(shape)} from the metadata and configuration (mismatched "
                          f"layer sizes or memory size?)")

    def history(self, meta, n):
        """A learner's statistics (:class:`History` arrays by field), checked: one row per
        episode of the metadata's ``episode``, episode lengths >= 1, ``env_steps`` their
        sum, evaluation steps nondecreasing within ``[0, env_steps]``."""
        arrays = self.arrays
        e = self.meta_get(meta, "episode", int, lo=0)
        # files before the evaluation curve have none; v0.1.0 files call the undiscounted
        # returns "history.returns"
        if "history.undiscounted" not in arrays and "history.returns" in arrays:
            arrays["history.undiscounted"] = arrays["history.returns"]
        m = len(arrays["history.eval_steps"]) if "history.eval_steps" in arrays else 0
        if m == 0:
            arrays.setdefault("history.eval_steps", np.zeros(0, np.int64))
            arrays.setdefault("history.eval_utilities", np.zeros((0, n)))
        shapes = {"undiscounted": ((e, n), np.float64), "discounted": ((e, n), np.float64),
                  "mean_loss": ((e, n), np.float64), "lengths": ((e,), np.int64),
                  "eval_steps": ((m,), np.int64), "eval_utilities": ((m, n), np.float64)}
        h = {key: self.array(name, *shapes[key], finite=key != "mean_loss")
             for key, name in _HISTORY}
        self.in_range("history.lengths", h["lengths"], 1, COUNT_MAX // max(e, 1))
        steps = int(h["lengths"].sum())
        if meta.get("env_steps", steps) != steps:
            self.fail(f"metadata env_steps = {reprlib.repr(meta['env_steps'])} differs from "
                      f"the {steps} steps of its episodes")
        self.in_range("history.eval_steps", h["eval_steps"], 0, steps + 1)
        if np.any(np.diff(h["eval_steps"]) < 0):
            self.fail("array 'history.eval_steps' is not in increasing order")
        return h


class GreedyPolicy(Policy):
    """A learner's greedy policy as a :class:`~u2dmarkov.game.policies.Policy`:
    :meth:`act` is ``learner.act(obs, infos, greedy=True)`` (no randomness drawn) and
    :meth:`state_arrays` the learner's :meth:`~Learner.policy_arrays` (views: the policy
    follows the learner's training)."""

    def __init__(self, learner):
        if not isinstance(learner, Learner):
            raise TypeError(f"learner must be a u2dmarkov.learn.learner.Learner, got "
                            f"{type(learner).__name__}")
        self.learner = learner
        self.agent_names = learner.agent_names

    def act(self, obs, infos) -> dict:
        return self.learner.act(obs, infos, greedy=True)

    def state_arrays(self) -> dict:
        return self.learner.policy_arrays()
