"""Tests of u2dmarkov.learn.coop: the VDN gradient against finite differences, its target by hand,
one update against a recomputation, bit-for-bit resume of both cooperative learners, and
learning a coordination task whose optimum is computed exactly."""
from __future__ import annotations

import importlib.util
import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from u2dmarkov.learn.coop import VDN, SharedDQN, vdn_loss_and_grad, vdn_targets
from u2dmarkov.learn.dqn import DQNConfig, MultiAgentDQN
from u2dmarkov.learn.networks import MLPStack
from u2dmarkov.learn.optim import DivergenceError
from u2dmarkov.util.checkpoint import atomic_savez


def _line_env():
    """The toy environment of tests/test_dqn.py (one definition for both files)."""
    spec = importlib.util.spec_from_file_location("_dqn_toy", Path(__file__).with_name(
        "test_dqn.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_toy = _line_env()
_STAY, MOVES, train_team = _toy._STAY, _toy.MOVES, _toy.train_team


class TeamLineEnv(_toy.LineEnv):
    """test_dqn's line with two agents, L = 4, 5-cycle episodes, and an exact optimum.

    ``task="goals"``: agent ``k`` earns ``1 - |x_k - g_k| / (L-1)`` after each joint move
    (goals ``g = (L-1, 0)``): VDN, trained on the sum only, must assign the credit, and a
    shared network must tell the agents apart by their ids.  ``task="cover"``: the team
    earns the number of the goals 0 and L-1 occupied (0, 1 or 2), shared equally; the best
    joint policy sends the agents to different goals.
    """

    def __init__(self, discount=0.9, task="goals"):
        super().__init__(length=4, horizon=5, goals=(3, 0), discount=discount)
        self.task = task

    def rewards(self, pos):
        if self.task == "cover":
            return [float((0 in pos) + (self.length - 1 in pos)) / 2] * 2
        return super().rewards(pos)

    def optimum(self, start):
        """Best discounted team return over ``horizon`` cycles from ``start``: backward
        induction over all joint states and joint moves (the exact reference)."""
        rho, cells = self.params.discount, range(self.length)
        value = {s: 0.0 for s in itertools.product(cells, cells)}
        for _ in range(self.horizon):
            new = {}
            for s in value:
                best = -np.inf
                for acts in itertools.product(MOVES, repeat=2):
                    if all(self._mask(x)[a] for x, a in zip(s, acts)):
                        nxt = tuple(x + MOVES[a] for x, a in zip(s, acts))
                        best = max(best, sum(self.rewards(nxt)) + rho * value[nxt])
                new[s] = best
            value = new
        return value[tuple(start)]


COOP_CONFIG = DQNConfig(hidden=(64,), memory_size=1000, batch_size=32, target_update=10,
                        lr=3e-3, lr_decay=1.0, epsilon_decay_steps=300, learning_starts=32,
                        seed=1)


def _greedy_team_return(team, env):
    """Mean greedy discounted team return over every start, and the exact optimal mean."""
    got, best = [], []
    for start in itertools.product(range(env.length), repeat=2):
        stats = team.run_episode(env, train=False, options={"start": start})
        got.append(sum(stats["discounted"].values()))
        best.append(env.optimum(start))
    return float(np.mean(got)), float(np.mean(best))


# ---------------------------------------------------------------------------------------
# VDN kernels
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("loss", ["mse", "huber"])
def test_vdn_gradient_matches_finite_differences(loss, numeric_grad):
    """The team loss mean l(sum_k Q_k(s, a_k) - y) differentiated with respect to every
    agent's network, against central differences in float64 (h = 1e-6: truncation ~1e-12,
    rounding ~1e-10, so 1e-6 relative is tight)."""
    rng = np.random.default_rng(2)
    nets = MLPStack((4, 9, 6), [np.random.default_rng(k) for k in range(3)], dtype=np.float64)
    nets.params[...] += 0.05 * rng.standard_normal(nets.params.shape)
    obs = rng.standard_normal((3, 7, 4))
    actions = rng.integers(0, 6, (3, 7))
    y = 2.0 * rng.standard_normal(7)                    # Huber sees both branches
    value, grad = vdn_loss_and_grad(nets, obs, actions, y, loss, huber_delta=0.5)
    grad = grad.copy()
    for k in range(3):
        idx = rng.choice(nets.n_params, 40, replace=False)
        num = numeric_grad(lambda: vdn_loss_and_grad(nets, obs, actions, y, loss, 0.5)[0],
                           nets.params[k], idx, 1e-6)
        np.testing.assert_allclose(grad[k, idx], num, rtol=1e-6, atol=1e-9)
    assert np.abs(grad).max() > 1e-3
    # the value itself, from the per-agent outputs
    q = nets.forward(obs)
    d = q[np.arange(3)[:, None], np.arange(7), actions].sum(axis=0) - y
    expected = np.mean(d ** 2) if loss == "mse" else np.mean(
        np.where(np.abs(d) <= 0.5, 0.5 * d ** 2, 0.5 * (np.abs(d) - 0.25)))
    assert value == pytest.approx(expected, rel=1e-12)


def test_vdn_target_by_hand():
    """Two agents, three actions, networks that output constants (zero weights, set
    biases): Q_hat_0 = (1, 5, -2), Q_hat_1 = (4, 0, 3).  The joint masked max is the sum of
    the per-agent masked maxes (not the max of sums over a joint mask)."""
    nets = MLPStack((2, 3), [np.random.default_rng(0), np.random.default_rng(1)],
                    dtype=np.float64)
    nets.weights[0][...] = 0.0
    nets.biases[0][...] = [[1.0, 5.0, -2.0], [4.0, 0.0, 3.0]]
    masks = np.array([[[True, False, True], [True, True, True], [False, False, True]],
                      [[False, True, True], [True, True, False], [True, False, False]]])
    rewards = np.array([0.5, -1.0, 2.0])
    terminal = np.array([False, False, True])
    y = vdn_targets(nets, np.zeros((2, 3, 2)), masks, rewards, terminal, 0.8)
    # transition 0: agent 0 max over {0, 2} = 1, agent 1 over {1, 2} = 3: 0.5 + 0.8 * 4
    # transition 1: agent 0 over all = 5, agent 1 over {0, 1} = 4: -1 + 0.8 * 9
    # transition 2: terminal: just the reward
    np.testing.assert_allclose(y, [0.5 + 0.8 * 4, -1.0 + 0.8 * 9, 2.0], rtol=1e-15)
    with pytest.raises(ValueError, match="next_masks"):
        vdn_targets(nets, np.zeros((2, 3, 2)), np.zeros((2, 3, 3), bool), rewards,
                    terminal, 0.8)


def test_vdn_update_matches_a_recomputation(clone_rng):
    """One VDN update: the mini-batch from the team generator, the target and loss from
    the public kernels on copies of the networks, the new weights Adam's step (t = 1) on
    that gradient (float32 vs float64: the tolerances of test_dqn's reference test)."""
    env = TeamLineEnv()
    cfg = COOP_CONFIG.replace(batch_size=8, learning_starts=8, hidden=(16,))
    team = VDN.from_env(env, cfg)
    rng = np.random.default_rng(0)
    mem = team.memory
    for _ in range(20):                             # random joint transitions
        masks = (rng.random((2, 27)) < 0.5) | (np.arange(27) == _STAY)
        mem.put(rng.random((2, 2)), rng.integers(0, 27, 2), float(rng.random()),
                 rng.random((2, 2)), masks, bool(rng.random() < 0.3))
    online = MLPStack(team.online.sizes, [np.random.default_rng(0)] * 2, dtype=np.float64)
    online.params[...] = team.online.params
    target = online.copy()
    target.params[...] = team.target.params
    draw = clone_rng(team.rng)
    loss = team.update()
    idx = draw.integers(0, len(mem), 8)
    y = vdn_targets(target, mem.next_obs[idx].transpose(1, 0, 2),
                    mem.next_mask[idx].transpose(1, 0, 2), mem.reward[idx],
                    mem.terminal[idx], env.params.discount)
    value, grad = vdn_loss_and_grad(online, mem.obs[idx].transpose(1, 0, 2),
                                    mem.action[idx].T, y)
    assert loss == pytest.approx(value, rel=1e-5)
    got = team.online.grad.astype(np.float64)
    np.testing.assert_allclose(got, grad, rtol=0, atol=1e-5 * np.abs(grad).max())
    step = cfg.lr * got / (np.sqrt(got ** 2) + 1e-8)     # m_hat = g, v_hat = g^2 at t = 1
    np.testing.assert_allclose(team.online.params, online.params - step, rtol=0, atol=1e-7)
    assert team.updates == 1


def test_vdn_needs_the_whole_team():
    class Partial(TeamLineEnv):
        def step(self, actions):
            obs, r, te, tr, inf = super().step(actions)
            te["uav_1"] = True
            return obs, r, te, tr, inf
    with pytest.raises(ValueError, match="terminate together"):
        train_team(Partial(), COOP_CONFIG, 1, learner=VDN)
    team = VDN.from_env(TeamLineEnv(), COOP_CONFIG)
    obs, infos = TeamLineEnv().reset(seed=0)
    with pytest.raises(ValueError, match="every agent must act"):
        team._learn(obs, infos, {"uav_0": _STAY}, {"uav_0": 0.0}, obs, {"uav_0": False}, infos)


def test_vdn_divergence_is_reported():
    env = TeamLineEnv()
    team = VDN.from_env(env, COOP_CONFIG.replace(learning_starts=5, batch_size=5))
    team.run_episode(env)
    team.online.params[1, 0] = np.nan
    with pytest.raises(DivergenceError, match="team TD loss is nan"):
        team.run_episode(env)


# ---------------------------------------------------------------------------------------
# shared parameters
# ---------------------------------------------------------------------------------------
def test_shared_dqn_feeds_the_agent_id_and_pools_transitions():
    env = TeamLineEnv()
    team = SharedDQN.from_env(env, COOP_CONFIG)
    assert team.learner.online.sizes == (2 + 2, 64, 27)
    assert (team.pooled_config.memory_size, team.pooled_config.batch_size,
            team.pooled_config.learning_starts) == (2000, 64, 64)
    team.run_episode(env)
    mem = team.learner.memory
    assert len(mem) == 2 * 5                      # both agents' transitions, one memory
    np.testing.assert_array_equal(mem.obs[:10, 2:], np.tile(np.eye(2), (5, 1)))
    np.testing.assert_array_equal(mem.obs[0, :2], mem.obs[1, :2])   # same joint state
    # the two agents' greedy values differ only through the id
    q = team.learner.online.forward(np.array([[0.0, 1.0, 1.0, 0.0], [0.0, 1.0, 0.0, 1.0]]))
    assert not np.array_equal(q[0], q[1])


# ---------------------------------------------------------------------------------------
# trainer protocol: resume, checkpoints, learning
# ---------------------------------------------------------------------------------------
def _state_arrays(path):
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


@pytest.mark.parametrize("learner", [SharedDQN, VDN])
def test_resume_is_bit_for_bit(learner, tmp_path):
    cfg = COOP_CONFIG.replace(epsilon_decay_steps=40, hidden=(16,))
    full = train_team(TeamLineEnv(task="cover"), cfg, 10, learner=learner,
                      checkpoint_path=tmp_path / "full.npz")
    half = train_team(TeamLineEnv(task="cover"), cfg, 5, learner=learner,
                      checkpoint_path=tmp_path / "half.npz")
    assert half.history().undiscounted.shape == (5, 2)
    resumed = train_team(TeamLineEnv(task="cover"), cfg, 10, learner=learner,
                         resume_from=tmp_path / "half.npz",
                         checkpoint_path=tmp_path / "res.npz")
    a, b = _state_arrays(tmp_path / "full.npz"), _state_arrays(tmp_path / "res.npz")
    assert a.keys() == b.keys()
    for k in a:
        if k != "meta":
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    assert json.loads(a["meta"].tobytes()) == json.loads(b["meta"].tobytes())
    np.testing.assert_array_equal(full.history().discounted, resumed.history().discounted)
    np.testing.assert_array_equal(full.history().mean_loss, resumed.history().mean_loss)
    assert type(resumed) is learner
    # each format is its own: another learner's file is refused
    other = VDN if learner is SharedDQN else SharedDQN
    with pytest.raises(ValueError, match="has format"):
        other.load(tmp_path / "full.npz")
    with pytest.raises(ValueError, match="has format"):
        MultiAgentDQN.load(tmp_path / "full.npz")


@pytest.mark.parametrize("learner", [SharedDQN, VDN])
def test_checkpoint_with_nan_is_refused(learner, tmp_path):
    res = train_team(TeamLineEnv(), COOP_CONFIG.replace(hidden=(8,)), 2, learner=learner,
                     checkpoint_path=tmp_path / "c.npz")
    arrays = _state_arrays(tmp_path / "c.npz")
    meta = json.loads(arrays.pop("meta").tobytes())
    key = "shared.online" if learner is SharedDQN else "online"
    arrays[key] = arrays[key].copy()
    arrays[key].flat[0] = np.nan
    atomic_savez(tmp_path / "bad.npz", meta, arrays)
    with pytest.raises(ValueError, match=f"array '{key}' holds 1 non-finite"):
        learner.load(tmp_path / "bad.npz")
    assert res.discount == 0.9


@pytest.mark.parametrize("learner", [MultiAgentDQN, SharedDQN, VDN])
def test_learns_the_optimum(learner):
    """After 300 episodes (1500 cycles) the greedy joint policy is optimal from every start
    (the exact backward induction over joint states and moves); checked for the seeds 0..7
    of each learner when this test was written, so seed 1 is not a lucky pick.  The
    untrained policy is far from it."""
    env = TeamLineEnv()
    before = learner.from_env(env, COOP_CONFIG)
    untrained, optimum = _greedy_team_return(before, env)
    res = train_team(env, COOP_CONFIG, 300, learner=learner)
    learned, _ = _greedy_team_return(res, env)
    assert untrained < 0.9 * optimum
    assert learned >= (1 - 1e-12) * optimum, (learned, optimum)
