"""The learner protocol (u2dmarkov.learn.learner) and the one entry point
(u2dmarkov.learn.training.train, with fit, the loop it runs) for every learner:
budgets in environment steps and the cut last episode, bit-for-bit resume, evaluation
curves that do not change training, greedy policies that draw no randomness, policy
objects, the discount from Params only, configurations validated once, and the learners'
updates against hand computations."""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from u2dmarkov import Params
from u2dmarkov.game.env import LatticeEnv
from u2dmarkov.game.policies import OpenLoopPolicy, Policy, evaluate, masked_argmax
from u2dmarkov.learn.coop import SharedDQNConfig, VDNConfig
from u2dmarkov.learn.dqn import DQNConfig, MultiAgentDQN
from u2dmarkov.learn.pg import PGConfig, PGLearner
from u2dmarkov.learn.tabular import IQLConfig, IQLLearner
from u2dmarkov.learn.training import (ALGOS, LEARNERS, STOP_TRAINING, TrainResult, fit,
                                      learner_config, solve_exact, train)
from u2dmarkov.markov.cycle import utility

#: The tiny case: 2 UAVs on a 60 m cell (lattices of ~60 points), 5-cycle episodes.
P_TINY = Params(n_uavs=2, cell_radius=60.0)
C = 5
#: Recomputed returns use other float operations (a dot product, cycle.utility), so they
#: agree to rounding: 1e-12 relative.
REL = 1e-12


def tiny_env(cls=LatticeEnv, discount=None):
    p = P_TINY if discount is None else P_TINY.replace(discount=discount)
    return cls.random(p, seed=3, max_cycles=C)


def small_config(algo, budget):
    """Every learner, small enough to update from the first episodes."""
    if algo == "iql":
        return learner_config(algo, budget)
    extra = {} if algo == "pg" else {"batch_size": 8, "learning_starts": 8,
                                     "target_update": 4, "memory_size": 64}
    return learner_config(algo, budget, hidden=(8,), **extra)


def _checkpoint(path):
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    return json.loads(arrays.pop("meta").tobytes()), arrays


def _same_result(a, b):
    for key in ("undiscounted", "discounted", "lengths", "mean_loss", "eval_steps",
                "eval_utilities"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)
    np.testing.assert_array_equal(a.evaluation.trajectory, b.evaluation.trajectory)
    assert a.evaluation.total_utility == b.evaluation.total_utility
    sa, sb = a.policy.state_arrays(), b.policy.state_arrays()
    assert sa.keys() == sb.keys()
    for k in sa:
        np.testing.assert_array_equal(sa[k], sb[k], err_msg=k)
    return True


# ---------------------------------------------------------------------------------------
# budgets in environment steps
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("algo", ALGOS)
def test_budget_counts_steps_and_cuts_the_last_episode(algo):
    """A budget of 3 C + 2 steps: three whole episodes and one cut after 2 cycles; exactly
    the budget is spent, and the cut run cannot be trained further."""
    budget = 3 * C + 2
    res = train(small_config(algo, budget), tiny_env(), budget, seed=1)
    assert res.lengths.tolist() == [C, C, C, 2]
    assert res.env_steps == budget == res.budget and res.episodes == 4
    assert res.learner.cut and res.learner.env_steps == budget
    assert res.discounted.shape == res.undiscounted.shape == (4, 2)
    with pytest.raises(ValueError, match="cut"):
        fit(res.learner, tiny_env(), budget=budget + C)
    # a multiple of C is not cut, and a budget below one episode is one cut episode
    whole = train(small_config(algo, 2 * C), tiny_env(), 2 * C, seed=1)
    assert whole.lengths.tolist() == [C, C] and not whole.learner.cut
    short = train(small_config(algo, 3), tiny_env(), 3, seed=1)
    assert short.lengths.tolist() == [3] and short.learner.cut


@pytest.mark.parametrize("algo", ALGOS)
def test_cut_and_resumed_run_equals_the_uninterrupted_one(algo, tmp_path):
    """Trained to 3 C steps, saved, and resumed (on fresh environments) to 7 C + 3 steps:
    the same returns, losses, evaluation curve, final policy and checkpoint, bit for bit,
    as the run trained to 7 C + 3 at once."""
    budget = 7 * C + 3
    cfg = small_config(algo, budget)
    full = train(cfg, tiny_env(), budget, seed=2, eval_every=2 * C,
                 checkpoint_path=tmp_path / "full.npz")
    half = train(cfg, tiny_env(), 3 * C, seed=2, eval_every=2 * C,
                 checkpoint_path=tmp_path / "half.npz")
    assert half.episodes == 3 and not half.learner.cut
    resumed = train(cfg, tiny_env(), budget, seed=2, eval_every=2 * C,
                    resume_from=tmp_path / "half.npz", checkpoint_path=tmp_path / "res.npz")
    _same_result(full, resumed)
    (ma, a), (mb, b) = _checkpoint(tmp_path / "full.npz"), _checkpoint(tmp_path / "res.npz")
    assert ma == mb and a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    # resumed by the algorithm's name, the saved configuration is used
    again = train(algo, tiny_env(), budget, seed=2, eval_every=2 * C,
                  resume_from=tmp_path / "half.npz")
    _same_result(full, again)
    assert again.config == full.config


@pytest.mark.parametrize("algo", ALGOS)
def test_periodic_checkpoints_resume_bit_for_bit(algo, tmp_path):
    """A checkpoint written every 2 episodes, taken as a killed run leaves it, resumes to
    the uninterrupted run."""
    budget = 6 * C
    cfg = small_config(algo, budget)
    kept = {}

    def keep(learner):
        if learner.episode == 4:
            kept["arrays"] = (tmp_path / "run.npz").read_bytes()
    full = train(cfg, tiny_env(), budget, seed=5, checkpoint_path=tmp_path / "run.npz",
                 checkpoint_every=2, on_checkpoint=keep)
    (tmp_path / "cut.npz").write_bytes(kept["arrays"])
    assert LEARNERS[algo].load(tmp_path / "cut.npz").episode == 4
    resumed = train(cfg, tiny_env(), budget, seed=5, resume_from=tmp_path / "cut.npz")
    _same_result(full, resumed)


# ---------------------------------------------------------------------------------------
# evaluation curves and greedy policies
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("algo", ALGOS)
def test_evaluation_curve_does_not_change_training(algo):
    """Training with greedy evaluations every C steps equals training without; each point
    of the curve is the greedy utility of the learner trained to that budget (recomputed
    by separate runs), the last is the final evaluation."""
    budget = 4 * C
    cfg = small_config(algo, budget)
    with_eval = train(cfg, tiny_env(), budget, seed=7, eval_every=C)
    without = train(cfg, tiny_env(), budget, seed=7)
    for key in ("undiscounted", "discounted", "mean_loss"):
        np.testing.assert_array_equal(getattr(with_eval, key), getattr(without, key))
    assert without.eval_steps.tolist() == [budget]            # the end only
    assert with_eval.eval_steps.tolist() == [C, 2 * C, 3 * C, 4 * C]
    np.testing.assert_array_equal(with_eval.eval_utilities[-1], with_eval.evaluation.utilities)
    for k, steps in enumerate(with_eval.eval_steps[:-1]):
        # the same schedule, stopped early: a learner trained to `steps` steps
        short = train(cfg, tiny_env(), int(steps), seed=7)
        np.testing.assert_array_equal(with_eval.eval_utilities[k], short.evaluation.utilities)
    np.testing.assert_allclose(with_eval.eval_total, with_eval.eval_utilities.sum(axis=1),
                               rtol=REL)


def test_evaluation_after_episodes_crossing_a_multiple():
    """eval_every that is not a multiple of C: evaluated after the first episode end at or
    past each multiple, with the steps actually done."""
    res = train(small_config("iql", 23), tiny_env(), 23, seed=0, eval_every=7)
    # episode ends 5, 10, 15, 20, 23 -> multiples 7, 14, 21 crossed at 10, 15, 23
    assert res.eval_steps.tolist() == [10, 15, 23]


def _training_state(learner):
    meta, arrays = learner._state()
    return json.dumps(meta, sort_keys=True), {k: np.array(v) for k, v in arrays.items()}


@pytest.mark.parametrize("algo", ALGOS)
def test_greedy_policy_draws_no_randomness(algo):
    """Evaluating the greedy policy leaves the whole training state -- generators,
    networks, memories, counters -- as it was."""
    res = train(small_config(algo, 3 * C), tiny_env(), 3 * C, seed=4)
    meta, arrays = _training_state(res.learner)
    for _ in range(2):
        evaluate(tiny_env(), res.policy)
    meta2, arrays2 = _training_state(res.learner)
    assert meta == meta2
    for k in arrays:
        np.testing.assert_array_equal(arrays[k], arrays2[k], err_msg=k)


@pytest.mark.parametrize("algo", ALGOS)
def test_policy_objects_carry_their_state_arrays(algo):
    """The trained policy is a Policy whose state arrays, restored into an untrained
    learner of another seed, reproduce its greedy episode exactly."""
    res = train(small_config(algo, 4 * C), tiny_env(), 4 * C, seed=8)
    assert isinstance(res.policy, Policy)
    arrays = res.policy.state_arrays()
    other = LEARNERS[algo].from_env(tiny_env(), res.config, seed=9)
    before = evaluate(tiny_env(), other.policy())
    other.policy().restore({k: v.copy() for k, v in arrays.items()})
    after = evaluate(tiny_env(), other.policy())
    np.testing.assert_array_equal(after.trajectory, res.evaluation.trajectory)
    assert after.total_utility == res.evaluation.total_utility
    assert before.total_utility != after.total_utility or algo == "iql"
    key = next(iter(arrays))
    with pytest.raises(ValueError, match="policy arrays must be"):
        other.policy().restore({})
    with pytest.raises(ValueError, match="shape"):
        other.policy().restore({**arrays, key: arrays[key][..., :1]})


def test_open_loop_policy():
    env = tiny_env()
    exact = solve_exact(env, max_rounds=2)
    assert isinstance(exact.policy, OpenLoopPolicy)
    ev = evaluate(env, exact.policy)
    assert ev.total_utility == pytest.approx(env.total_utility(exact.arrays["team_trajectory"]),
                                             rel=REL)
    with pytest.raises(ValueError, match="actions must have shape"):
        OpenLoopPolicy(["uav_0"], [[1, 2]])


# ---------------------------------------------------------------------------------------
# statistics
# ---------------------------------------------------------------------------------------
class Recording(LatticeEnv):
    """Records what every step paid, and every training transition of UAV 0."""

    def reset(self, seed=None, options=None):
        self.paid = getattr(self, "paid", []) + [[]]
        return super().reset(seed, options)

    def step(self, actions):
        out = super().step(actions)
        self.paid[-1].append([out[1][a] for a in self.possible_agents])
        return out


@pytest.mark.parametrize("algo", ALGOS)
def test_returns_are_named_and_recomputed(algo):
    """``discounted`` is sum_c rho^c r of the rewards the environment paid in each training
    episode (recomputed by cycle.utility), ``undiscounted`` their sum."""
    env = tiny_env(Recording)
    budget = 2 * C + 3
    res = train(small_config(algo, budget), env, budget, seed=6)
    # the training episodes are the first that made steps (the DQN family's from_env resets
    # once without stepping; the final evaluation comes after them)
    paid = [p for p in env.paid if p][:res.episodes]
    assert [len(p) for p in paid] == res.lengths.tolist() == [C, C, 3]
    for e, r in enumerate(paid):
        r = np.array(r)
        np.testing.assert_allclose(res.undiscounted[e], r.sum(axis=0), rtol=REL)
        np.testing.assert_allclose(res.discounted[e], utility(r.T, P_TINY.discount), rtol=REL)
    assert res.total_discounted.tolist() == res.discounted.sum(axis=1).tolist()


def test_train_result_is_frozen():
    res = train("iql", tiny_env(), 2 * C, seed=0)
    assert isinstance(res, TrainResult) and res.algo == "iql" and res.seed == 0
    assert res.config_dict == res.config.to_dict() == IQLConfig.from_dict(res.config_dict).to_dict()
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.seed = 1
    with pytest.raises(ValueError, match="read-only"):
        res.discounted[0, 0] = 1.0


# ---------------------------------------------------------------------------------------
# the learners' updates against hand computations
# ---------------------------------------------------------------------------------------
class Transitions(LatticeEnv):
    """Records every step's (indices, masks) before and after, actions and rewards."""

    def reset(self, seed=None, options=None):
        self.log = getattr(self, "log", [])
        obs, infos = super().reset(seed, options)
        self._last = infos
        return obs, infos

    def step(self, actions):
        before = self._last
        obs, rew, term, trunc, infos = super().step(actions)
        self.log.append((before, dict(actions), rew, infos))
        self._last = infos
        return obs, rew, term, trunc, infos


def test_iql_update_by_hand():
    """Replaying the recorded transitions through the printed update rule gives the
    learner's Q tables exactly."""
    env = tiny_env(Transitions)
    cfg = IQLConfig(alpha=0.3, q_init=0.25, epsilon_decay_steps=2 * C)
    learner = fit(IQLLearner.from_env(env, cfg, seed=2), env, budget=4 * C + 1)
    rho = P_TINY.discount
    q = [np.full((lat.n_points, 27), 0.25) for lat in env.lattices]
    explored = 0
    for t, (before, actions, rew, after) in enumerate(env.log):
        for i, a in enumerate(env.possible_agents):
            s, act, s2 = before[a]["index"], actions[a], after[a]["index"]
            greedy = masked_argmax(q[i][s], before[a]["action_mask"])
            if t >= 2 * C:             # epsilon reached 0 after 2 C steps: greedy moves
                assert act == greedy, (t, a)
            explored += act != greedy
            boot = max(q[i][s2, b] for b in range(27) if after[a]["action_mask"][b])
            q[i][s, act] += 0.3 * (rew[a] + rho * boot - q[i][s, act])
    for i in range(2):
        np.testing.assert_array_equal(learner.q_tables[i], q[i])
    assert explored > 0                # the first episodes (epsilon 1, then 0.5) explored
    # epsilon: constant within an episode, linear in the steps done before it
    d = IQLConfig()                    # 3000 steps
    assert d.epsilon(0) == 1.0 and d.epsilon(1500) == 0.5 and d.epsilon(10 ** 6) == 0.0


def test_pg_baseline_starts_at_the_first_returns_and_a_cut_episode_learns():
    """PG's first episode has zero advantage (the baseline starts at its returns), so the
    weights do not move; a cut second episode extends nothing and updates on its cycles."""
    env = tiny_env(Transitions)
    learner = PGLearner.from_env(env, PGConfig(hidden=(8,)), seed=3)
    w0 = learner.policy_arrays()["net.uav_0"].copy()
    fit(learner, env, budget=3)
    rho = P_TINY.discount
    r = np.array([[rew[a] for a in env.possible_agents] for _, _, rew, _ in env.log])
    g = np.array([[sum(rho ** (s - t) * r[s, k] for s in range(t, 3)) for t in range(3)]
                  for k in range(2)])
    assert learner.baseline_len == 3
    np.testing.assert_allclose(learner.baseline[:, :3], g, rtol=REL)
    np.testing.assert_array_equal(learner.policy_arrays()["net.uav_0"], w0)
    assert learner.history().mean_loss.tolist() == [[0.0, 0.0]]


# ---------------------------------------------------------------------------------------
# the discount, configurations and arguments
# ---------------------------------------------------------------------------------------
CONFIGS = (DQNConfig, SharedDQNConfig, VDNConfig, PGConfig, IQLConfig)


def test_rho_comes_from_params_only(tmp_path):
    for cls in CONFIGS:
        assert "discount" not in {f.name for f in dataclasses.fields(cls)}
        with pytest.raises(ValueError, match="Params.discount"):
            cls.from_dict({**cls().to_dict(), "discount": 0.9})
    for algo in ALGOS:
        res = train(small_config(algo, C), tiny_env(discount=0.7), C, seed=0,
                    checkpoint_path=tmp_path / f"{algo}.npz")
        assert res.learner.discount == 0.7
        with pytest.raises(ValueError, match="differs from the learner's 0.7"):
            train(algo, tiny_env(), 2 * C, seed=0, resume_from=tmp_path / f"{algo}.npz")


def test_configs_are_validated_once():
    for cls in CONFIGS:
        assert cls.from_dict(json.loads(json.dumps(cls().to_dict()))) == cls()
        assert LEARNERS[cls.algo].CONFIG is cls
    for bad, exc, what in [
            (lambda: PGConfig(lr=0.0), ValueError, r"PGConfig.lr must be in \(0, 1\]"),
            (lambda: PGConfig(lr=1.5), ValueError, "PGConfig.lr"),
            (lambda: PGConfig(lr="0.1"), TypeError, "PGConfig.lr"),
            (lambda: PGConfig(hidden=2), ValueError, "PGConfig.hidden"),
            (lambda: PGConfig(hidden="64"), TypeError, "PGConfig.hidden"),
            (lambda: PGConfig(baseline_decay=1.0), ValueError, "PGConfig.baseline_decay"),
            (lambda: IQLConfig(alpha=2.0), ValueError, r"IQLConfig.alpha must be in \(0, 1\]"),
            (lambda: IQLConfig(alpha=True), TypeError, "IQLConfig.alpha"),
            (lambda: IQLConfig(epsilon_decay_steps=0), ValueError, "epsilon_decay_steps"),
            (lambda: IQLConfig(epsilon_end=-0.1), ValueError, "IQLConfig.epsilon_end"),
            (lambda: IQLConfig(q_init=float("nan")), ValueError, "IQLConfig.q_init"),
            (lambda: VDNConfig(lr=1e30), ValueError, r"VDNConfig.lr must be in \(0, 1\]"),
            (lambda: SharedDQNConfig(batch_size=0), ValueError, "SharedDQNConfig.batch_size"),
            (lambda: PGConfig.from_dict({"gamma": 1}), ValueError, "unknown PGConfig")]:
        with pytest.raises(exc, match=what):
            bad()


def test_learner_config_keeps_the_figures_schedules():
    """The configuration of a budget E * C is what the figures ran with before budgets
    were counted in steps: the DQN's epsilon over min(3000, int(0.4 E C)) steps, IQL's over
    80 % of the episodes (for every episode count of the figures)."""
    from analysis import fig6_utility, fig7_learning, fig8_trajectory, prop34_trajectories

    sweeps = [fig6_utility.sweep_spec(), fig6_utility.sweep_spec(quick=True),
              *fig7_learning.sweep_specs(False), *fig7_learning.sweep_specs(True)]
    runs = [(e, c) for e, c in [*((sp.episodes, sp.max_cycles) for sp in sweeps),
                                (fig8_trajectory.DQN_EPISODES, fig8_trajectory.CYCLES),
                                (fig8_trajectory.QUICK_DQN_EPISODES, fig8_trajectory.CYCLES),
                                (prop34_trajectories.dqn_spec().episodes, 30),
                                (prop34_trajectories.QUICK_SPEC["episodes"], 30), (3, 5),
                                (1, 1)]]
    for e, c in runs:
        cfg = learner_config("dqn", e * c)
        assert cfg.epsilon_decay_steps == min(3000, max(int(0.4 * e * c), 1)), (e, c)
        assert (cfg.hidden, cfg.lr) == (3, 1e-3)
    for e, c in ((sp.episodes, sp.max_cycles) for sp in sweeps[:2]):
        assert learner_config("iql", e * c).epsilon_decay_steps == c * max(1, int(0.8 * e))
    assert learner_config("pg", 100) == PGConfig()
    assert learner_config("shared_dqn", 100, hidden=1, lr=0.01) == \
        SharedDQNConfig(hidden=1, lr=0.01, epsilon_decay_steps=40)
    with pytest.raises(ValueError, match="hidden does not apply"):
        learner_config("iql", 100, hidden=1)
    with pytest.raises(ValueError, match="algo must be one of"):
        learner_config("sarsa", 100)


def test_bad_arguments(tmp_path):
    env = tiny_env()
    for args, kwargs, exc, what in [
            (("sarsa", env, 10, 0), {}, ValueError, "algo must be one of"),
            ((DQNConfig, env, 10, 0), {}, TypeError, "algo_or_config"),
            (("iql", "env", 10, 0), {}, TypeError, "env"),
            (("iql", env, 0, 0), {}, ValueError, "budget"),
            (("iql", env, 2.5, 0), {}, TypeError, "budget"),
            (("iql", env, 10, -1), {}, ValueError, "seed"),
            (("iql", env, 10, 0), {"eval_every": 0}, ValueError, "eval_every"),
            (("iql", env, 10, 0), {"on_episode": 3}, TypeError, "on_episode"),
            (("iql", env, 10, 0), {"checkpoint_every": 1}, ValueError, "checkpoint_path")]:
        with pytest.raises(exc, match=what):
            train(*args, **kwargs)
    train("iql", env, 2 * C, 0, checkpoint_path=tmp_path / "c.npz")
    with pytest.raises(ValueError, match="seed 1 differs"):
        train("iql", env, 2 * C, 1, resume_from=tmp_path / "c.npz")
    with pytest.raises(ValueError, match="below the 10 environment steps"):
        train("iql", env, C, 0, resume_from=tmp_path / "c.npz")
    with pytest.raises(ValueError, match="has format"):
        train("pg", env, 2 * C, 0, resume_from=tmp_path / "c.npz")
    with pytest.raises(ValueError, match="alpha: 0.5 != 0.4"):
        train(IQLConfig(alpha=0.4), env, 2 * C, 0, resume_from=tmp_path / "c.npz")
    learner = IQLLearner.from_env(env)
    for kwargs, what in [({}, "exactly one"), ({"budget": 5, "episodes": 1}, "exactly one"),
                         ({"budget": 5, "eval_every": 2}, "evaluate"),
                         ({"episodes": 1, "checkpoint_every": 1}, "checkpoint_path")]:
        with pytest.raises(ValueError, match=what):
            fit(learner, env, **kwargs)
    with pytest.raises(ValueError, match="env agents"):
        fit(learner, LatticeEnv.random(P_TINY.replace(n_uavs=3), seed=0), episodes=1)


def test_fit_callback_can_stop_and_only_stop_training_stops():
    env = tiny_env()
    seen = []
    learner = fit(IQLLearner.from_env(env), env, budget=10 * C,
                  callback=lambda e, s: seen.append((e, s["env_steps"])) or
                  (STOP_TRAINING if e == 2 else True))
    assert seen == [(0, C), (1, 2 * C), (2, 3 * C)] and learner.env_steps == 3 * C


class Int8Masks(LatticeEnv):
    """PettingZoo's convention: int8 action masks."""

    def _observe(self):
        obs, infos = super()._observe()
        for info in infos.values():
            info["action_mask"] = info["action_mask"].astype(np.int8)
        return obs, infos


@pytest.mark.parametrize("algo", ALGOS)
def test_int8_masks_train_like_bool_masks(algo):
    budget = 3 * C
    a = train(small_config(algo, budget), tiny_env(), budget, seed=1, eval_every=C)
    b = train(small_config(algo, budget), tiny_env(Int8Masks), budget, seed=1, eval_every=C)
    assert _same_result(a, b)


def test_multi_agent_dqn_is_the_dqn_learner():
    assert LEARNERS["dqn"] is MultiAgentDQN and MultiAgentDQN.algo == "dqn"
    assert set(LEARNERS) == set(ALGOS)
    res = train(DQNConfig(hidden=0, seed=99), tiny_env(), C, seed=4)
    assert res.config.seed == 4 == res.learner.seed           # train's seed wins


def test_masks_are_validated_at_the_learners_boundary():
    from u2dmarkov.util.checks import as_masks

    with pytest.raises(ValueError, match=r"no available action \(all False\) in row\(s\) \[1\]"):
        as_masks([[1, 0], [0, 0]], 2, 2)
    with pytest.raises(ValueError, match="only 0 and 1"):
        as_masks([[1, 2]], 1, 2)
    with pytest.raises(TypeError, match="boolean or 0/1"):
        as_masks([[1.0, 0.0]], 1, 2)
    with pytest.raises(ValueError, match=r"shape \(2, 2\)"):
        as_masks([[1, 0]], 2, 2)
    env = tiny_env()
    obs, infos = env.reset()
    bad = {a: {**i, "action_mask": np.zeros(27, bool)} for a, i in infos.items()}
    for algo in ALGOS:
        learner = LEARNERS[algo].from_env(env, small_config(algo, C))
        for greedy in (True, False):
            with pytest.raises(ValueError, match="no available action"):
                learner.act(obs, bad, greedy=greedy)


def test_training_runs_blas_on_one_thread_and_restores_the_count():
    """fit pins BLAS to TRAIN_BLAS_THREADS while it trains (a BLAS call then never
    oversubscribes a worker's core; no result depends on it, D37) and restores the
    caller's count."""
    from threadpoolctl import threadpool_info, threadpool_limits

    from u2dmarkov.learn.training import TRAIN_BLAS_THREADS

    def blas_threads():        # the BLAS numpy's products run on (scipy may bring its own)
        return {p["num_threads"] for p in threadpool_info()
                if p["user_api"] == "blas" and "numpy" in p["filepath"]}

    seen = []
    env = LatticeEnv.random(Params(n_uavs=1, cell_radius=60.0), seed=0, max_cycles=3)
    with threadpool_limits(limits=2, user_api="blas"):
        outside = blas_threads()
        train("dqn", env, 6, 0, on_episode=lambda stats: seen.append(blas_threads()))
        assert blas_threads() == outside
    assert TRAIN_BLAS_THREADS == 1 and seen and all(s == {1} for s in seen)


def test_base_classes_refuse_an_incomplete_subclass():
    """Policy and Learner are abstract: a subclass missing a required method is a TypeError
    when made, not a NotImplementedError deep in training."""
    from u2dmarkov.learn.learner import Learner

    class HalfPolicy(Policy):
        def act(self, obs, infos):
            return {}

    with pytest.raises(TypeError, match="state_arrays"):
        HalfPolicy()
    with pytest.raises(TypeError, match="abstract"):
        Learner.__new__(type("HalfLearner", (Learner,), {}))
