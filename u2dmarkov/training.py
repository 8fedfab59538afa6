"""Training any learner on a :class:`~u2dmarkov.env.LatticeEnv` and evaluating it: what
``u2dmarkov train`` and the reproduction layer's learning experiments share.

Definitions (used by every learning figure and by ``u2dmarkov train``):

* **Total utility** of a policy: the sum over UAVs of the discounted return
  ``sum_{c<C} rho^c r_i^(c)`` of one greedy episode of ``C = env.max_cycles`` cycles from the
  start positions (:func:`u2dmarkov.policies.evaluate`).
* **Training curve**: the total discounted return of each *training* episode (with the
  learner's exploration: epsilon-greedy for DQN/IQL, sampled actions for PG).
* **Best-response fraction** of UAV ``i`` (:func:`best_response_fraction`): its utility under
  the learned joint policy divided by the exact optimum of its own ``C``-cycle problem with the
  other UAVs following the *learned* trajectories
  (``solve_uav(env, i, others=learned trajectory, horizon=C)``).  It is in [0, 1] by
  construction; for ``N = 1`` it is the fraction of the true optimum.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .policies import Evaluation, evaluate
from .equilibrium import iterated_best_response
from .optimum import solve_uav
from .tabular import train_iql
from .pg import train_pg
from .dqn import DQNConfig, MultiAgentDQN, train_multi_agent
from .env import LatticeEnv

__all__ = ["ALGOS", "TickingEnv", "LearnerRun", "run_learner", "dqn_config",
           "with_subchannels", "best_response_fraction"]

#: Learners understood by :func:`run_learner` (and ``u2dmarkov train --algo``).
ALGOS = ("dqn", "pg", "iql", "vi")


class TickingEnv(LatticeEnv):
    """A :class:`LatticeEnv` that calls ``on_reset()`` at every ``reset`` (progress bars for
    learners that take no callback).  Set :attr:`on_reset` to ``None`` to stop ticking."""

    on_reset: Callable | None = None

    def reset(self, seed=None, options=None):
        if self.on_reset is not None:
            self.on_reset()
        return super().reset(seed=seed, options=options)


def with_subchannels(env, k, cls=None):
    """An env on the same topology with ``n_subchannels = k``, *sharing* ``env``'s per-move
    tables (they do not depend on ``K``: env.py "Caching"), so the mode probabilities are
    computed once per topology for all ``K``.  The joint memo is not shared (it depends on K).
    """
    cls = cls or type(env)
    new = cls(env.topology, env.params.replace(n_subchannels=int(k)),
              max_cycles=env.max_cycles, method=env.method)
    new._tables = env._tables          # noqa: SLF001 -- same lattices, K-independent tables
    return new


def dqn_config(hidden=3, lr=1e-3, seed=0, n_episodes=None, max_cycles=30, **kw):
    """The paper's DQN settings; with ``n_episodes`` the epsilon schedule is scaled to end at
    40 % of the training steps when that is shorter than the default 3000 steps (so short
    runs still exploit), else the default."""
    cfg = DQNConfig(hidden=hidden, lr=lr, seed=seed, **kw)
    if n_episodes is not None:
        steps = int(0.4 * n_episodes * max_cycles)
        if steps < cfg.epsilon_decay_steps:
            cfg = cfg.replace(epsilon_decay_steps=max(steps, 1))
    return cfg


@dataclass
class LearnerRun:
    """Result of :func:`run_learner`.

    Attributes
    ----------
    algo : str
    curve : ndarray, shape (E,)
        Total discounted return of each training episode (module docstring).
    per_agent : ndarray, shape (E, N)
    policy : callable
        Greedy policy ``policy(obs, infos) -> actions``.
    evaluation : Evaluation
        Greedy evaluation episode (total utility).
    seconds : float
        Wall time of the training.
    arrays : dict
        What a checkpoint of a non-DQN learner stores (``np.savez``).
    trainer : MultiAgentDQN or None
    eval_curve : list of (episode, total utility)
        Greedy evaluations during training (DQN with ``eval_every``).
    """

    algo: str
    curve: np.ndarray
    per_agent: np.ndarray
    policy: Callable
    evaluation: Evaluation
    seconds: float
    arrays: dict = field(default_factory=dict)
    trainer: MultiAgentDQN | None = None
    eval_curve: list = field(default_factory=list)


def run_learner(env, algo, n_episodes, seed=0, *, config=None, hidden=3, lr=None,
                pg_hidden=(64,), eval_every=None, on_episode=None, checkpoint_path=None,
                checkpoint_every=None, resume_from=None, on_checkpoint=None) -> LearnerRun:
    """Train ``algo`` in ``dqn, pg, iql, vi`` on ``env`` and evaluate it greedily.

    ``dqn``: :func:`u2dmarkov.dqn.train_multi_agent` (``config`` or :func:`dqn_config`), with
    checkpoint/resume, or, with ``eval_every``, the same updates driven episode by episode
    with a greedy evaluation every ``eval_every`` episodes (greedy episodes consume no
    randomness, so training is unchanged).  ``pg``: :func:`train_pg` (``lr`` default 1e-2).
    ``iql``: :func:`train_iql` (single-agent Q-learning; ``lr`` is its step ``alpha``, default
    0.5).  ``vi``: the exact optimum --
    ``N = 1``: :func:`solve_uav` (value iteration); ``N > 1``: :func:`iterated_best_response`
    with ``max_rounds = n_episodes`` (the curve is the total utility after each round).
    ``on_episode()`` is called once per training episode (progress bars); its return value
    is ignored (a tqdm bar's ``update()`` returns True when it redraws: that must never stop
    training).  ``on_checkpoint(trainer)`` is called after every DQN checkpoint written to
    ``checkpoint_path`` (periodic and final), e.g. to write metadata beside it.

    This is the one learner configuration of the toolkit: ``u2dmarkov train`` and the
    reproduction layer's figures both call it, so the same seed, episodes and set-up give
    the same run.
    """
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
    rng = np.random.default_rng(seed)
    tick = on_episode if on_episode is not None else None
    t0 = time.perf_counter()
    arrays, trainer, evals = {}, None, []
    if algo == "dqn":
        cfg = config if config is not None else dqn_config(
            hidden, 1e-3 if lr is None else lr, seed, n_episodes, env.max_cycles)
        if eval_every is None:
            def cb(episode, stats):    # returns None: never "stop"
                tick()

            res = train_multi_agent(env, cfg if resume_from is None else config, n_episodes,
                                    seed=seed, callback=cb if tick else None,
                                    checkpoint_path=checkpoint_path,
                                    checkpoint_every=checkpoint_every, resume_from=resume_from,
                                    on_checkpoint=on_checkpoint)
            trainer = res.trainer
            per_agent = res.discounted
        else:
            trainer = MultiAgentDQN(list(env.possible_agents), env.observation_size,
                                    config=cfg, seed=seed)
            while trainer.episode < n_episodes:
                trainer.run_episode(env, train=True)
                if tick:
                    tick()
                if trainer.episode % eval_every == 0 or trainer.episode == n_episodes:
                    g = trainer.run_episode(env, train=False)
                    evals.append((trainer.episode, float(sum(g["discounted"].values()))))
            per_agent = trainer.result().discounted
        team = trainer

        def policy(obs, infos):
            return team.act(obs, infos, greedy=True)
    elif algo in ("pg", "iql"):
        if isinstance(env, TickingEnv):
            env.on_reset = tick
        try:
            if algo == "pg":
                res = train_pg(env, n_episodes, rng, hidden=tuple(pg_hidden),
                               lr=1e-2 if lr is None else lr)
                arrays = {f"net.{a}": net.params for a, net in res.nets.items()}
            else:
                res = train_iql(env, n_episodes, rng, alpha=0.5 if lr is None else lr)
                arrays = {f"q.{a}": q for a, q in zip(env.possible_agents, res.q_tables)}
        finally:
            if isinstance(env, TickingEnv):
                env.on_reset = None
        per_agent = res.returns
        policy = res.policy
    else:
        curve, per_agent, policy, arrays = _exact(env, n_episodes, tick)
    seconds = time.perf_counter() - t0
    ev = evaluate(env, policy)
    if algo != "vi":
        curve = per_agent.sum(axis=1)
    return LearnerRun(algo, curve, per_agent, policy, ev, seconds, arrays, trainer, evals)


def _exact(env, n_rounds, tick):
    """The ``vi`` learner: exact optimum (one UAV) or iterated best response (several);
    returns ``(curve, per_agent, policy, arrays)``."""
    if env.n_uavs == 1:
        opt = solve_uav(env, 0, "hover")
        if tick:
            tick()
        moves = opt.actions
        per_agent = np.array([[opt.utility]])
        curve = per_agent[:, 0]
        arrays = {"values": opt.values, "policy": opt.policy, "trajectory": opt.trajectory}
    else:
        ibr = iterated_best_response(env, max_rounds=max(1, n_rounds))
        if tick:
            for _ in ibr.history:
                tick()
        acts = [env.actions_between(env.indices_of(a), env.indices_of(b))
                for a, b in zip(ibr.team_trajectory[:-1], ibr.team_trajectory[1:])]
        moves = np.array(acts)
        curve = np.array(ibr.history)          # total utility after each round
        per_agent = np.full((len(curve), env.n_uavs), np.nan)   # per UAV: final round only
        per_agent[-1] = ibr.utilities
        arrays = {"team_trajectory": ibr.team_trajectory, "history": np.array(ibr.history),
                  "converged": np.array(ibr.converged)}
    names = env.possible_agents

    def policy(obs, infos):             # open loop: the optimal move sequence
        c = infos[names[0]]["cycle"]
        m = moves[c] if moves.ndim == 2 else [moves[c]]
        return {a: int(m[k]) for k, a in enumerate(names) if a in obs}
    return curve, per_agent, policy, arrays


def best_response_fraction(env, evaluation, uav=0):
    """``(utility, optimum, fraction)`` of UAV ``uav`` under ``evaluation`` against its exact
    ``C``-cycle best response to the others' trajectories of that evaluation (module
    docstring).  The fraction is in [0, 1] up to the rounding of the optimum."""
    opt = solve_uav(env, uav, others=evaluation.trajectory, horizon=env.max_cycles)
    u = float(evaluation.utilities[uav])
    return u, opt.utility, (u / opt.utility if opt.utility > 0 else float("nan"))
