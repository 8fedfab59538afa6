"""Training any learner on a :class:`~u2dmarkov.game.env.LatticeEnv` and evaluating it: the one
entry point :func:`train`, which ``u2dmarkov train``, the sweep runner and the reproduction
layer's learning experiments share, and :func:`fit`, the training loop it runs.

Reading order: the learners and their configurations (:data:`ALGOS`, :func:`learner_config`),
the result (:class:`TrainResult`), :func:`train` (resolve the configuration, start or resume
the learner, run the loop, evaluate greedily), the loop :func:`fit`, then the exact reference
(:func:`solve_exact`) and helpers.

Learners (:data:`ALGOS`): ``dqn`` (independent deep Q-learners, Algorithm 1,
:class:`~u2dmarkov.learn.dqn.MultiAgentDQN`), ``shared_dqn`` (one parameter-shared network,
:class:`~u2dmarkov.learn.coop.SharedDQN`), ``vdn`` (value decomposition,
:class:`~u2dmarkov.learn.coop.VDN`), ``pg`` (REINFORCE with a baseline,
:class:`~u2dmarkov.learn.pg.PGLearner`), ``iql`` (independent tabular Q-learning,
:class:`~u2dmarkov.learn.tabular.IQLLearner`).  Each has a frozen configuration dataclass
(:class:`~u2dmarkov.learn.dqn.DQNConfig`, :class:`~u2dmarkov.learn.coop.SharedDQNConfig`,
:class:`~u2dmarkov.learn.coop.VDNConfig`, :class:`~u2dmarkov.learn.pg.PGConfig`,
:class:`~u2dmarkov.learn.tabular.IQLConfig`); :func:`learner_config` gives the one configuration
the command line and the figures use.  The protocol (budgets in environment steps, the last
episode cut at the budget, evaluation curves, checkpoints) is :mod:`u2dmarkov.learn.learner`'s.

Definitions (used by every learning figure and by ``u2dmarkov train``):

* **Total utility** of a policy: the sum over UAVs of the discounted return
  ``sum_{c<C} rho^c r_i^(c)`` of one greedy episode of ``C = env.max_cycles`` cycles from the
  start positions (:func:`u2dmarkov.game.policies.evaluate`).
* **Training curve**: the total discounted return of each *training* episode (with the
  learner's exploration: epsilon-greedy for the Q-learners, sampled actions for PG).
* **Evaluation curve**: the per-UAV utility of the greedy policy after every ``eval_every``
  environment steps (at the first episode end at or past each multiple) and at the end.
* **Best-response fraction** of UAV ``i`` (:func:`best_response_fraction`): its utility under
  the learned joint policy divided by the exact optimum of its own ``C``-cycle problem with the
  other UAVs following the *learned* trajectories
  (``solve_uav(env, i, others=learned trajectory, horizon=C)``).  It is in [0, 1] by
  construction; for ``N = 1`` it is the fraction of the true optimum.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..game.env import as_lattice_env
from ..game.equilibrium import iterated_best_response
from ..game.optimum import solve_uav
from ..game.policies import Evaluation, OpenLoopPolicy, Policy, evaluate
from ..util.checks import as_choice, as_int, frozen
from .coop import VDN, SharedDQN
from .dqn import DQNConfig, MultiAgentDQN
from .learner import ConfigBase, History, Learner
from .pg import PGLearner
from .tabular import IQLLearner

__all__ = ["ALGOS", "COMMAND_ALGOS", "LEARNERS", "TRAIN_BLAS_THREADS", "STOP_TRAINING",
           "TRAIN_MAX_UAVS", "TRAIN_MAX_CYCLES", "TRAIN_MAX_UAV_STEPS", "SOLVE_MAX_ROUNDS",
           "check_train_sizes", "identity_differences", "MISSING", "TrainResult", "train", "learner_config", "fit",
           "blas_pinned", "ExactResult", "solve_exact", "with_subchannels",
           "best_response_fraction"]

#: The learners :func:`train` runs (and ``u2dmarkov train --algo`` besides ``vi``).
ALGOS = ("dqn", "shared_dqn", "vdn", "pg", "iql")
#: What ``u2dmarkov train --algo`` accepts: the learners and ``vi``, the exact reference
#: (:func:`solve_exact`).
COMMAND_ALGOS = (*ALGOS, "vi")
#: The learner class of each algorithm.
LEARNERS = {"dqn": MultiAgentDQN, "shared_dqn": SharedDQN, "vdn": VDN, "pg": PGLearner,
            "iql": IQLLearner}
#: Default DQN-family epsilon schedule as a fraction of the budget, when that is shorter
#: than :attr:`DQNConfig.epsilon_decay_steps` (3000): 2/5, so short runs still exploit for
#: the remaining 60 % of their steps.
_DQN_EPSILON_FRACTION = (2, 5)
#: IQL's default epsilon schedule: 4/5 of the budget (then greedy: ``epsilon_end = 0``).
_IQL_EPSILON_FRACTION = (4, 5)

#: BLAS threads while a learner trains (:func:`fit`) and is evaluated by :func:`train`:
#: one.  No result depends on it any more: the networks' products are compiled kernels in
#: a fixed order (:mod:`u2dmarkov.learn.dense`, docs/decisions.md D37), not BLAS.  The pin
#: stays for the CPU: when the products were BLAS calls, a second thread on the shared
#: 2-core machine made a one-UAV DQN run of 600 steps take 34 s of CPU instead of 1.3 s,
#: and a BLAS call from a callback would still oversubscribe a sweep worker.
TRAIN_BLAS_THREADS = 1

#: The most UAVs :func:`train` trains: every learner keeps a network (or table) per UAV on
#: the ``3 N`` joint state, so the learners grow like ``N^2`` (a DQN team of 100 holds about
#: 1.5 GB of networks and replay memory at the paper's settings) and each step updates all
#: ``N``; the paper's figures have at most 10.
TRAIN_MAX_UAVS = 100
#: The longest episode ``C`` [cycles] :func:`train` trains on (the paper's: 30): the final
#: greedy evaluation and the best-response references solve ``C``-cycle problems over the
#: whole lattice, and PG keeps a baseline per cycle.
TRAIN_MAX_CYCLES = 1000
#: The largest budget :func:`train` runs, in UAV-steps (``budget x N``): every UAV acts and
#: learns in every environment step, and the history keeps a row per episode and UAV;
#: 10^8 is about 10^7 steps of a 10-UAV team, a hundred times the paper's longest runs.
TRAIN_MAX_UAV_STEPS = 10 ** 8
#: The most best-response rounds of :func:`solve_exact` (each solves the ``C``-cycle
#: problem of every UAV).
SOLVE_MAX_ROUNDS = 1000


def check_train_sizes(n_uavs, max_cycles, budget, names=("n_uavs", "max_cycles", "budget")):
    """``ValueError`` (naming ``names``) unless ``n_uavs <= TRAIN_MAX_UAVS``, ``max_cycles
    <= TRAIN_MAX_CYCLES`` and ``budget x n_uavs <= TRAIN_MAX_UAV_STEPS``; what
    :func:`train` checks, for a caller to check before it builds the environment.

    Examples
    --------
    >>> check_train_sizes(2, 30, 10 ** 9)
    Traceback (most recent call last):
    ...
    ValueError: budget must be at most 50000000 environment steps for 2 UAVs (TRAIN_MAX_UAV_STEPS = 100000000 UAV-steps), got 1000000000
    """
    n = as_int(n_uavs, names[0], 1, TRAIN_MAX_UAVS,
               why="TRAIN_MAX_UAVS: the learners grow like N^2")
    as_int(max_cycles, names[1], 1, TRAIN_MAX_CYCLES,
           why="TRAIN_MAX_CYCLES: C-cycle exact references over the lattice")
    budget = as_int(budget, names[2], 1)
    if budget * n > TRAIN_MAX_UAV_STEPS:
        raise ValueError(f"{names[2]} must be at most {TRAIN_MAX_UAV_STEPS // n} environment "
                         f"steps for {n} UAV{'s' if n > 1 else ''} (TRAIN_MAX_UAV_STEPS = "
                         f"{TRAIN_MAX_UAV_STEPS} UAV-steps), got {budget}")


#: Returned by a :func:`fit` callback to stop training (a unique object: no other return
#: value, True included, stops it; a progress bar's ``update()`` returns True when it
#: redraws, and that must never stop training).
STOP_TRAINING = object()


def learner_config(algo, budget, *, hidden=None, lr=None, **changes) -> ConfigBase:
    """The configuration of ``algo`` for a budget of ``budget`` environment steps: what
    ``u2dmarkov train`` and the reproduction layer's figures both use, so the same seed,
    budget and set-up give the same run.

    * ``dqn``, ``shared_dqn``, ``vdn``: the paper's settings (:class:`DQNConfig`) with
      ``hidden`` (default preset 3) and ``lr`` (default 1e-3); epsilon decays over
      ``min(3000, 2 budget // 5)`` steps per UAV (at least 1), so short runs still exploit.
    * ``pg``: :class:`~u2dmarkov.learn.pg.PGConfig` with ``hidden`` (default one layer of 64) and
      ``lr`` (default 1e-2).
    * ``iql``: :class:`~u2dmarkov.learn.tabular.IQLConfig` with ``lr`` as its step ``alpha``
      (default 0.5) and epsilon falling over ``4 budget // 5`` steps; ``hidden`` does not
      apply (``ValueError``).

    ``changes`` set any other field (they win over the defaults above).

    Examples
    --------
    >>> learner_config("dqn", 1200).epsilon_decay_steps
    480
    >>> learner_config("iql", 1200, lr=0.3)
    IQLConfig(alpha=0.3, epsilon_start=1.0, epsilon_end=0.0, epsilon_decay_steps=960, q_init=0.0)
    """
    algo = as_choice(algo, "algo", ALGOS)
    budget = as_int(budget, "budget", 1)
    cls = LEARNERS[algo].CONFIG
    if issubclass(cls, DQNConfig):
        num, den = _DQN_EPSILON_FRACTION
        fields = {"hidden": 3 if hidden is None else hidden,
                  "lr": 1e-3 if lr is None else lr,
                  "epsilon_decay_steps": min(DQNConfig.epsilon_decay_steps,
                                             max(1, num * budget // den))}
    elif algo == "pg":
        fields = {"hidden": cls.hidden if hidden is None else hidden,
                  "lr": cls.lr if lr is None else lr}
    else:
        if hidden is not None:
            raise ValueError(f"hidden does not apply to algo 'iql' (a tabular learner), got "
                             f"{hidden!r}")
        num, den = _IQL_EPSILON_FRACTION
        fields = {"alpha": cls.alpha if lr is None else lr,
                  "epsilon_decay_steps": max(1, num * budget // den)}
    fields.update(changes)
    return cls(**fields)


@dataclass(frozen=True)
class TrainResult(History):
    """The result of :func:`train`, the same for every learner: the learner's
    :class:`~u2dmarkov.learn.learner.History` (per-episode returns, the evaluation curve) with
    what the run was and what it produced.

    Attributes
    ----------
    agent_names : tuple of str
        The column order of the per-UAV arrays.
    undiscounted, discounted : ndarray, shape (episodes, N)
        Per training episode and UAV the undiscounted return ``sum_c r`` and the discounted
        return ``sum_c rho^c r`` (with the learner's exploration).
    lengths : ndarray of int, shape (episodes,)
        Cycles per episode.
    mean_loss : ndarray, shape (episodes, N)
        Mean training loss per episode and UAV (NaN where none).
    eval_steps : ndarray of int, shape (M,)
        Environment steps at each greedy evaluation; the last is ``env_steps``.
    eval_utilities : ndarray, shape (M, N)
        Per-UAV discounted utility of the greedy episode from the start positions at each
        evaluation; the last row is ``evaluation.utilities``.
    algo : str
        One of :data:`ALGOS`.
    config
        The learner's configuration (a frozen dataclass; :attr:`config_dict` as a dict).
    seed : int
    budget : int
        Environment steps asked for.
    env_steps : int
        Environment steps done (``budget``, unless a callback stopped training early).
    episodes : int
        Training episodes (the last one cut at the budget counts).
    policy : Policy
        The trained greedy policy (:meth:`~u2dmarkov.learn.learner.Learner.policy`).
    evaluation : Evaluation
        The final greedy episode (:func:`u2dmarkov.game.policies.evaluate`).
    seconds : float
        Wall time of the training in this call (scheduled evaluations included, the final
        one not).
    learner : Learner
        The trained learner (its whole state).
    """

    algo: str
    config: ConfigBase
    seed: int
    budget: int
    env_steps: int
    episodes: int
    policy: Policy
    evaluation: Evaluation
    seconds: float
    learner: Learner = field(repr=False, compare=False)

    @property
    def config_dict(self) -> dict:
        """:attr:`config` as JSON-compatible values."""
        return self.config.to_dict()


def train(algo_or_config, env, budget, seed, *, eval_every=None, on_episode=None,
          checkpoint_path=None, checkpoint_every=None, on_checkpoint=None,
          resume_from=None, identity=None) -> TrainResult:
    """Train a learner on ``env`` for ``budget`` environment steps and evaluate it greedily.

    The one way into training: it resolves the configuration, builds or resumes the
    learner, runs the training loop :func:`fit` and evaluates the greedy policy.

    Parameters
    ----------
    algo_or_config : str or configuration
        One of :data:`ALGOS` (configured by :func:`learner_config` for ``budget``) or a
        learner configuration (:class:`~u2dmarkov.learn.dqn.DQNConfig`,
        :class:`~u2dmarkov.learn.coop.SharedDQNConfig`, :class:`~u2dmarkov.learn.coop.VDNConfig`,
        :class:`~u2dmarkov.learn.pg.PGConfig`, :class:`~u2dmarkov.learn.tabular.IQLConfig`), used as
        given.  A DQN-family configuration's ``seed`` field is set to ``seed``.
    env : LatticeEnv
    budget : int
        Environment steps (one ``env.step``, one cycle) in all, counting those before a
        resume; a budget that is not a multiple of the episode length ends with the last
        episode cut at the budget (:mod:`u2dmarkov.learn.learner`).
    seed : int
        Seed of all of the learner's randomness (``>= 0``).
    eval_every : int, optional
        Evaluate the greedy policy after every ``eval_every`` environment steps (at the
        first episode end at or past each multiple); the end is always evaluated.
    on_episode : callable, optional
        ``on_episode(stats)`` after every training episode (``stats`` of
        :meth:`~u2dmarkov.learn.learner.Learner.run_episode`, with ``"episode"`` and
        ``"env_steps"``); its return value is ignored.
    checkpoint_path : path, optional
        Where the learner's whole state is written (every ``checkpoint_every`` episodes and
        at the end; :meth:`~u2dmarkov.learn.learner.Learner.save`).
    checkpoint_every : int, optional
        Episodes between periodic checkpoints.
    on_checkpoint : callable, optional
        ``on_checkpoint(learner)`` after every checkpoint written.
    resume_from : path or Learner, optional
        Continue the run saved there (a checkpoint of the same learner and seed; with a
        configuration given it must equal the saved one, with an algorithm name the saved
        one is used), or the run of a learner already loaded from one
        (:meth:`~u2dmarkov.learn.learner.Learner.load`).  A run cut at a checkpoint and
        resumed equals the uninterrupted run bit for bit.
    identity : dict, optional
        What the run is trained on, as the caller states it (a JSON object: e.g. its
        settings and ``Params``), kept in every checkpoint
        (:attr:`~u2dmarkov.learn.learner.Learner.identity`); a run that resumes a
        checkpoint with an identity must give an equal one (``ValueError`` naming the
        fields that differ).  Sizes are bounded: ``env.n_uavs <=`` :data:`TRAIN_MAX_UAVS`,
        ``env.max_cycles <=`` :data:`TRAIN_MAX_CYCLES`, ``budget x N <=``
        :data:`TRAIN_MAX_UAV_STEPS` (:func:`check_train_sizes`).

    Returns
    -------
    TrainResult

    Raises
    ------
    TypeError, ValueError
        For bad arguments or a checkpoint that does not fit (``ValueError`` naming it).
    u2dmarkov.learn.optim.DivergenceError
        When training diverges.

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> from u2dmarkov.game.env import LatticeEnv
    >>> env = LatticeEnv.random(Params(n_uavs=2, cell_radius=60.0), seed=0, max_cycles=4)
    >>> res = train("iql", env, budget=10, seed=0)
    >>> res.episodes, res.lengths.tolist(), res.eval_steps.tolist()
    (3, [4, 4, 2], [10])
    """
    as_lattice_env(env)
    budget = as_int(budget, "budget", 1)
    check_train_sizes(env.n_uavs, env.max_cycles, budget,
                      ("env.n_uavs", "env.max_cycles", "budget"))
    seed = as_int(seed, "seed", 0)
    if identity is not None and not isinstance(identity, dict):
        raise TypeError(f"identity must be a dict (a JSON object), got "
                        f"{type(identity).__name__}")
    algo, config = _algo_and_config(algo_or_config, budget, seed, resume_from)
    if eval_every is not None:
        eval_every = as_int(eval_every, "eval_every", 1)
    for name, fn in (("on_episode", on_episode), ("on_checkpoint", on_checkpoint)):
        if fn is not None and not callable(fn):
            raise TypeError(f"{name} must be callable, got {type(fn).__name__}")
    learner = _start(LEARNERS[algo], env, config, seed, budget, resume_from)
    _bind_identity(learner, identity, resume_from)

    t0 = time.perf_counter()
    fit(learner, env, budget=budget, callback=_episode_callback(on_episode),
        checkpoint_path=checkpoint_path, checkpoint_every=checkpoint_every,
        on_checkpoint=on_checkpoint, evaluate=_greedy_utilities(env), eval_every=eval_every)
    seconds = time.perf_counter() - t0
    return _result(learner, env, algo, seed, budget, seconds)


def _algo_and_config(algo_or_config, budget, seed, resume_from):
    """``(algo, configuration)`` of a run; the configuration is ``None`` when a run named by
    its algorithm resumes (the checkpoint's is used).  A DQN-family seed becomes ``seed``."""
    if isinstance(algo_or_config, str):
        algo = as_choice(algo_or_config, "algo", ALGOS)
        config = None if resume_from is not None else learner_config(algo, budget)
    elif isinstance(algo_or_config, ConfigBase) and algo_or_config.algo in LEARNERS:
        algo, config = algo_or_config.algo, algo_or_config
    else:
        raise TypeError(f"algo_or_config must be one of {ALGOS} or a learner configuration, "
                        f"got {algo_or_config!r}")
    if isinstance(config, DQNConfig):
        config = config.replace(seed=seed)
    return algo, config


def _start(cls, env, config, seed, budget, resume_from):
    """The learner of a run: a new ``cls`` for ``env``, or the one saved at
    ``resume_from`` (same seed, at most ``budget`` steps done, the same discount)."""
    if resume_from is None:
        return cls.from_env(env, config, seed)
    if isinstance(resume_from, Learner):
        learner = resume_from
        if type(learner) is not cls:
            raise ValueError(f"resume_from is a {type(learner).__name__}, not a "
                             f"{cls.__name__}")
        if config is not None and learner.config.differences(learner._config(config)):
            raise ValueError("config does not match the resumed learner's: " + "; ".join(
                learner.config.differences(learner._config(config))))
    else:
        learner = cls.load(resume_from, config)
    if learner.seed != seed:
        raise ValueError(f"seed {seed} differs from the checkpoint's seed {learner.seed}")
    if learner.env_steps > budget:
        raise ValueError(f"budget {budget} is below the {learner.env_steps} environment "
                         f"steps already in the checkpoint {resume_from!s} (the budget is "
                         f"the total)")
    learner._bind_discount(env)
    return learner


def _bind_identity(learner, identity, resume_from):
    """Give a new learner its run's ``identity``; a resumed one keeps its own, which must
    equal ``identity`` if both are known."""
    if identity is None:
        return
    saved = learner.identity
    if saved is not None and saved != identity:
        diff = [f"{where}: {a!r} in the checkpoint, {b!r} now"
                for where, a, b in identity_differences(saved, identity)]
        raise ValueError(f"the checkpoint {resume_from!s} was trained on another run: "
                         + "; ".join(diff[:5]) + ("; ..." if len(diff) > 5 else ""))
    learner.identity = identity


#: What :func:`identity_differences` reports for a key one side lacks.
MISSING = "<missing>"


def identity_differences(saved, given, path="") -> list:
    """``[(where, saved value, given value), ...]`` for every leaf where two JSON values
    differ, objects compared key by key (``where`` like ``"run.seed"``; a key one side
    lacks has :data:`MISSING` there).

    Examples
    --------
    >>> identity_differences({"run": {"seed": 0, "k": 2}}, {"run": {"seed": 1, "k": 2}})
    [('run.seed', 0, 1)]
    """
    if isinstance(saved, dict) and isinstance(given, dict):
        out = []
        for key in sorted(set(saved) | set(given), key=str):
            where = f"{path}.{key}" if path else str(key)
            out.extend(identity_differences(saved.get(key, MISSING),
                                            given.get(key, MISSING), where))
        return out
    same = saved == given and type(saved) is type(given)
    return [] if same else [(path, saved, given)]


def _episode_callback(on_episode):
    """:func:`fit`'s callback calling ``on_episode(stats)``: it returns ``None``, so the
    return value of ``on_episode`` never stops training."""
    def callback(episode, stats):
        if on_episode is not None:
            on_episode(stats)
    return callback


def _greedy_utilities(env):
    """:func:`fit`'s ``evaluate``: the per-UAV utilities of a greedy episode on ``env``."""
    def utilities(trained):
        return evaluate(env, trained.policy()).utilities
    return utilities


def _result(learner, env, algo, seed, budget, seconds):
    """The :class:`TrainResult` of a trained learner: its history, with the final greedy
    evaluation as the last point of the evaluation curve."""
    policy = learner.policy()
    with blas_pinned():
        ev = evaluate(env, policy)
    h = learner.history()
    steps, utils = h.eval_steps, h.eval_utilities
    if not steps.size or steps[-1] != learner.env_steps:
        steps = np.append(steps, learner.env_steps)
        utils = np.vstack([utils, ev.utilities])
    return TrainResult(learner.agent_names, frozen(h.undiscounted), frozen(h.discounted),
                       frozen(h.lengths, np.int64), frozen(h.mean_loss), frozen(steps, np.int64),
                       frozen(utils), algo, learner.config, seed, budget, learner.env_steps,
                       learner.episode, policy, ev, seconds, learner)


# --------------------------------------------------------------------------- the loop
def fit(learner, env, *, budget=None, episodes=None, max_cycles=None, callback=None,
        checkpoint_path=None, checkpoint_every=None, on_checkpoint=None, evaluate=None,
        eval_every=None):
    """Train ``learner`` on ``env`` in place: the training loop of every learner, the one
    :func:`train` runs.

    :func:`train` is the entry point: it builds or resumes the learner on a
    :class:`~u2dmarkov.game.env.LatticeEnv`, runs this loop for a budget and evaluates the
    result.  Call the loop itself only to drive a learner you built
    (``Learner.from_env``, ``Learner.load``) on another PettingZoo-style environment, or
    for a number of episodes.

    Parameters
    ----------
    learner : Learner
    env
        PettingZoo-style parallel environment (``possible_agents``, ``agents``,
        ``reset``, ``step``, ``params.discount``) with the learner's agents.
    budget : int, optional
        Train until ``learner.env_steps == budget`` (counting the steps before a resume;
        the last episode is cut at the budget, :mod:`u2dmarkov.learn.learner`).
    episodes : int, optional
        Instead of ``budget``: train until ``learner.episode == episodes``.
    max_cycles : int, optional
        Also truncate every episode after this many cycles.
    callback : callable, optional
        ``callback(episode, stats)`` after every episode (``episode`` 0-based, ``stats``
        of :meth:`~u2dmarkov.learn.learner.Learner.run_episode`); returning
        :data:`STOP_TRAINING` stops training.
    checkpoint_path : path, optional
        Where :meth:`~u2dmarkov.learn.learner.Learner.save` writes: every
        ``checkpoint_every`` episodes and at the end.
    checkpoint_every : int, optional
    on_checkpoint : callable, optional
        ``on_checkpoint(learner)`` right after every checkpoint written.
    evaluate : callable, optional
        ``evaluate(learner) -> per-UAV utilities`` of a greedy episode; with ``eval_every``
        (environment steps) the evaluation curve of :mod:`u2dmarkov.learn.learner`.
    eval_every : int, optional

    Returns
    -------
    Learner
        ``learner``, trained in place.

    Raises
    ------
    ValueError
        For bad arguments, agents that do not match, or more training of a learner whose
        last episode was cut at a budget.
    u2dmarkov.learn.optim.DivergenceError
        When training diverges (a non-finite loss, gradient or weight).
    """
    budget, episodes = _fit_arguments(learner, env, budget, episodes, max_cycles,
                                      checkpoint_path, checkpoint_every, evaluate, eval_every)
    if _remaining(learner, budget, episodes) > 0 and learner.cut:
        raise ValueError(f"the learner's last episode was cut at a budget of "
                         f"{learner.env_steps} environment steps; a cut episode cannot be "
                         f"continued, so the learner cannot be trained further (resume from "
                         f"a periodic checkpoint, or give a budget that is a multiple of "
                         f"the episode length)")
    with blas_pinned():
        _fit_loop(learner, env, budget, episodes, max_cycles, callback, checkpoint_path,
                  checkpoint_every, on_checkpoint, evaluate, eval_every)
    return learner


def _fit_arguments(learner, env, budget, episodes, max_cycles, checkpoint_path,
                   checkpoint_every, evaluate, eval_every):
    """:func:`fit`'s arguments validated; returns ``(budget, episodes)`` (one is None)."""
    if not isinstance(learner, Learner):
        raise TypeError(f"learner must be a u2dmarkov.learn.learner.Learner, got "
                        f"{type(learner).__name__}")
    if (budget is None) == (episodes is None):
        raise ValueError("give exactly one of budget (environment steps) and episodes")
    if budget is not None:
        budget = as_int(budget, "budget", 0)
    if episodes is not None:
        episodes = as_int(episodes, "episodes", 0)
    if max_cycles is not None:
        as_int(max_cycles, "max_cycles", 1)
    if checkpoint_every is not None:
        as_int(checkpoint_every, "checkpoint_every", 1)
        if checkpoint_path is None:
            raise ValueError("checkpoint_every needs a checkpoint_path")
    if eval_every is not None:
        as_int(eval_every, "eval_every", 1)
        if not callable(evaluate):
            raise ValueError("eval_every needs an evaluate function")
    if set(env.possible_agents) != set(learner.agent_names):
        raise ValueError(f"env agents {list(env.possible_agents)} do not match the learner's "
                         f"{list(learner.agent_names)}")
    return budget, episodes


def _remaining(learner, budget, episodes):
    """Environment steps (with a budget) or episodes still to train."""
    if budget is not None:
        return budget - learner.env_steps
    return episodes - learner.episode


def _fit_loop(learner, env, budget, episodes, max_cycles, callback, checkpoint_path,
              checkpoint_every, on_checkpoint, evaluate, eval_every):
    while _remaining(learner, budget, episodes) > 0:
        before = learner.env_steps
        cap = max_cycles                 # the last episode of a budget is cut at the budget
        if budget is not None:
            left = _remaining(learner, budget, episodes)
            cap = left if cap is None else min(cap, left)
        stats = learner.run_episode(env, train=True, max_cycles=cap)
        if stats["length"] == 0:
            raise ValueError("the environment ended an episode before its first step")
        if budget is not None and not stats["ended"] and learner.env_steps == budget and \
                (max_cycles is None or stats["length"] < max_cycles):
            learner.cut = True
        if eval_every is not None and before // eval_every < learner.env_steps // eval_every:
            learner.record_evaluation(learner.env_steps, evaluate(learner))
        stop = callback is not None and \
            callback(learner.episode - 1, stats) is STOP_TRAINING
        if checkpoint_every is not None and learner.episode % checkpoint_every == 0:
            _save(learner, checkpoint_path, on_checkpoint)
        if stop:
            break
    if checkpoint_path is not None:
        _save(learner, checkpoint_path, on_checkpoint)


def _save(learner, checkpoint_path, on_checkpoint):
    learner.save(checkpoint_path)
    if on_checkpoint is not None:
        on_checkpoint(learner)


def blas_pinned():
    """A context in which BLAS runs on :data:`TRAIN_BLAS_THREADS` thread(s)
    (threadpoolctl): the training loop :func:`fit` and :func:`train`'s final greedy
    evaluation run in it."""
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=TRAIN_BLAS_THREADS)


# --------------------------------------------------------------------------- exact reference
@dataclass(frozen=True)
class ExactResult:
    """The exact reference of :func:`solve_exact` (``u2dmarkov train --algo vi``).

    Attributes
    ----------
    curve : ndarray, shape (R,)
        Total utility after each best-response round (one entry for ``N = 1``).
    per_agent : ndarray, shape (R, N)
        Per-UAV utilities (``N > 1``: of the final round only, NaN before).
    policy : OpenLoopPolicy
        The optimal (or best-response) move sequence from the start positions.
    arrays : dict
        What a checkpoint of the solution stores: ``values``, ``policy``, ``trajectory``
        (``N = 1``) or ``team_trajectory``, ``history``, ``converged`` (``N > 1``).
    """

    curve: np.ndarray
    per_agent: np.ndarray
    policy: OpenLoopPolicy
    arrays: dict


def solve_exact(env, max_rounds=1) -> ExactResult:
    """The exact optimum of one UAV (``N = 1``: value iteration, :func:`solve_uav`) or
    iterated best response (``N > 1``: :func:`iterated_best_response` with ``max_rounds``)."""
    as_lattice_env(env)
    max_rounds = as_int(max_rounds, "max_rounds", 1, SOLVE_MAX_ROUNDS,
                        why="SOLVE_MAX_ROUNDS: each round solves every UAV's problem")
    if env.n_uavs == 1:
        opt = solve_uav(env, 0, "hover")
        moves = np.asarray(opt.actions).reshape(-1, 1)
        per_agent = np.array([[opt.utility]])
        curve = per_agent[:, 0]
        arrays = {"values": opt.values, "policy": opt.policy, "trajectory": opt.trajectory}
    else:
        ibr = iterated_best_response(env, max_rounds=max_rounds)
        moves = np.array([env.actions_between(env.indices_of(a), env.indices_of(b))
                          for a, b in zip(ibr.team_trajectory[:-1], ibr.team_trajectory[1:])])
        curve = np.array(ibr.history)          # total utility after each round
        per_agent = np.full((len(curve), env.n_uavs), np.nan)   # per UAV: final round only
        per_agent[-1] = ibr.utilities
        arrays = {"team_trajectory": ibr.team_trajectory, "history": np.array(ibr.history),
                  "converged": np.array(ibr.converged)}
    return ExactResult(curve, per_agent, OpenLoopPolicy(env.possible_agents, moves), arrays)


# --------------------------------------------------------------------------- helpers
def with_subchannels(env, k, cls=None):
    """An env on the same topology with ``n_subchannels = k``, *sharing* ``env``'s per-move
    tables (they do not depend on ``K``: env.py "Caching"), so the mode probabilities are
    computed once per topology for all ``K``.  The joint memo is not shared (it depends on K).
    """
    cls = cls or type(env)
    new = cls(env.topology, env.params.replace(n_subchannels=int(k)), **env.build_kwargs)
    new._tables = env._tables          # noqa: SLF001 -- same lattices, K-independent tables
    return new


def best_response_fraction(env, evaluation, uav=0):
    """``(utility, optimum, fraction)`` of UAV ``uav`` under ``evaluation`` against its exact
    ``C``-cycle best response to the others' trajectories of that evaluation (module
    docstring).  The fraction is in [0, 1] up to the rounding of the optimum."""
    opt = solve_uav(env, uav, others=evaluation.trajectory, horizon=env.max_cycles)
    u = float(evaluation.utilities[uav])
    return u, opt.utility, (u / opt.utility if opt.utility > 0 else float("nan"))
