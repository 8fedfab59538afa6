"""Outside learners as sweep algorithms: Stable-Baselines3 PPO and sb3-contrib's MaskablePPO,
trained through SuperSuit on the lattice MDP and judged by the project's own greedy
evaluation (issue 16's long-budget panel; docs/decisions.md D40).

* ``"ppo"``: SB3's PPO with one policy shared by the agents (SuperSuit's
  ``pettingzoo_env_to_vec_env_v1``: one sub-env per agent), on the env with
  ``invalid_action="hover"`` (plain PPO samples unavailable moves; they become hover and
  earn the hover's reward).
* ``"maskable-ppo"``: MaskablePPO on the same shared-policy route, its masks from the env's
  ``infos`` (:func:`u2dmarkov.game.wrappers.sb3_vec_env`), on the env as it is
  (``invalid_action="raise"``: no unavailable move is ever sampled).

Both see ``observation="local"`` (own position, own device and target, a one-hot agent id,
the others' positions): with one shared policy the agents must be told apart, which the
paper's joint vector does not do.  Both get the truncation bootstrapped
(:mod:`u2dmarkov.game.wrappers`).  Settings: SB3's defaults except the discount
``gamma = rho`` (the problem's), ``n_steps = 10 C`` (ten episodes per rollout and agent),
``batch_size = n_steps`` and one thread; :data:`PPO_SETTINGS`.

**Budget.**  ``budget`` counts environment steps (cycles) as for every learner; SB3 counts
a step of each agent's sub-env, so it trains ``budget * N`` SB3 timesteps.

**Evaluation.**  The greedy policy plays the largest logit among the available moves
(:class:`u2dmarkov.game.wrappers.SB3Policy`), on an env with the same observation and
``invalid_action="raise"``, through :func:`u2dmarkov.game.policies.evaluate`: the same
episode and total utility as every other learner.

**Reproducibility.**  Seeded (``seed``; PyTorch on one thread with its deterministic
algorithms): the same run on the same machine gives the same row.  Across machines PyTorch's
own kernels may sum in another order, so these rows are *not* bit for bit reproducible
elsewhere (unlike the project's learners, D37); ``--verify`` compares them only on the
platform that computed them.

The learners need the ``rl`` extra (``pip install "u2dmarkov[rl]"``); this module imports
them only when a run starts, and says so if they are missing.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..util.checks import as_choice, as_int

__all__ = ["OUTSIDE_ALGOS", "PPO_SETTINGS", "OutsideResult", "train_outside"]

#: The outside learners a sweep may name.
OUTSIDE_ALGOS = ("ppo", "maskable-ppo")
#: PPO's settings beyond SB3's defaults (``n_steps`` and ``batch_size`` in episodes of the
#: env, scaled by ``max_cycles`` at run time; ``gamma`` is the problem's discount).
PPO_SETTINGS = {"n_steps_episodes": 10, "n_epochs": 10, "learning_rate": 3e-4,
                "gae_lambda": 0.95, "ent_coef": 0.0, "clip_range": 0.2}


@dataclass(frozen=True)
class OutsideResult:
    """An outside learner's run: its greedy :class:`~u2dmarkov.game.policies.Evaluation`,
    the curve (``episode, env_steps, train_total, greedy_total`` lists; NaN where the greedy
    policy was not evaluated), the training's wall time [s] and the SB3 model."""

    evaluation: object
    curve: dict
    seconds: float
    model: object


def _require_rl():
    try:
        import sb3_contrib  # noqa: F401
        import stable_baselines3  # noqa: F401
        import supersuit  # noqa: F401
        import torch  # noqa: F401
    except ImportError as exc:
        raise ValueError(f"the outside learners {OUTSIDE_ALGOS} need the rl extra "
                         f"(pip install \"u2dmarkov[rl]\"): {exc}") from None


def _env_like(env, invalid_action):
    """A copy of ``env`` (same topology, parameters and episode length) with the outside
    learners' options."""
    from ..game.env import LatticeEnv

    return LatticeEnv(env.topology, env.params, max_cycles=env.max_cycles,
                      method=env.method, invalid_action=invalid_action, observation="local")


def _model(algo, vec, params, max_cycles, seed):
    from sb3_contrib import MaskablePPO
    from stable_baselines3 import PPO

    s = dict(PPO_SETTINGS)
    n_steps = s.pop("n_steps_episodes") * max_cycles
    cls = MaskablePPO if algo == "maskable-ppo" else PPO
    return cls("MlpPolicy", vec, n_steps=n_steps, batch_size=n_steps,
               gamma=params.discount, seed=seed, device="cpu", verbose=0, **s)


def _callback(train_env, eval_env, n_agents, max_cycles, eval_every, curve):
    """An SB3 callback that records each training episode's total discounted return (over
    the agents) and, every ``eval_every`` env steps and at the end, the greedy total."""
    from stable_baselines3.common.callbacks import BaseCallback

    from ..game.policies import evaluate
    from ..game.wrappers import SB3Policy

    rho = train_env.params.discount

    class Recorder(BaseCallback):
        def _on_training_start(self):
            self.step = 0
            self.acc = 0.0
            self.next_eval = eval_every or np.inf

        def _on_step(self):
            rewards = np.asarray(self.locals["rewards"], dtype=float)
            t = self.step % max_cycles
            self.acc += float(rewards.sum()) * rho ** t
            self.step += 1
            if self.step % max_cycles == 0:
                greedy = np.nan
                if self.step >= self.next_eval:
                    greedy = evaluate(eval_env, SB3Policy(self.model)).total_utility
                    self.next_eval += eval_every
                curve["episode"].append(self.step // max_cycles)
                curve["env_steps"].append(self.step)
                curve["train_total"].append(self.acc)
                curve["greedy_total"].append(greedy)
                self.acc = 0.0
            return True

    return Recorder()


def train_outside(algo, env, budget, seed, *, eval_every=None) -> OutsideResult:
    """Train the outside learner ``algo`` on ``env``'s topology for ``budget`` env steps.

    Parameters
    ----------
    algo : {"ppo", "maskable-ppo"}
    env : LatticeEnv
        The topology, parameters and episode length to train on (its own options are
        replaced by the learner's: module docstring).
    budget : int
        Environment steps (cycles), a multiple of ``env.max_cycles`` rounded down to whole
        episodes (at least one).
    seed : int
        Seed of the learner (PyTorch, SB3, the vector env).
    eval_every : int, optional
        Greedy evaluation every ``eval_every`` env steps (at episode ends, while rollouts
        are collected: the policy of the last update); the last episode's entry is the
        trained policy's evaluation.

    Returns
    -------
    OutsideResult
    """
    from ..game.env import as_lattice_env

    algo = as_choice(algo, "algo", OUTSIDE_ALGOS)
    as_lattice_env(env)
    budget = as_int(budget, "budget", 1)
    seed = as_int(seed, "seed", 0)
    if eval_every is not None:
        eval_every = as_int(eval_every, "eval_every", 1)
    _require_rl()
    import torch

    from ..game.policies import evaluate
    from ..game.wrappers import SB3Policy, sb3_vec_env

    c = env.max_cycles
    episodes = max(1, budget // c)
    train_env = _env_like(env, "hover" if algo == "ppo" else "raise")
    eval_env = _env_like(env, "raise")
    curve = {"episode": [], "env_steps": [], "train_total": [], "greedy_total": []}
    threads, strict = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    torch.set_num_threads(1)
    try:
        torch.use_deterministic_algorithms(True)
        vec = sb3_vec_env(train_env, 1)
        model = _model(algo, vec, env.params, c, seed)
        t0 = time.perf_counter()
        model.learn(total_timesteps=episodes * c * env.n_uavs,
                    callback=_callback(train_env, eval_env, env.n_uavs, c, eval_every, curve))
        seconds = time.perf_counter() - t0
        ev = evaluate(eval_env, SB3Policy(model))
    finally:
        torch.set_num_threads(threads)
        torch.use_deterministic_algorithms(strict)
    if curve["greedy_total"]:              # the end: the policy after the last update
        curve["greedy_total"][-1] = ev.total_utility
    return OutsideResult(ev, curve, seconds, model)
