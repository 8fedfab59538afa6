"""Tests of the deep Q-learners (u2dmarkov.learn.dqn) and what they are built on
(learn.networks, learn.optim, learn.losses, learn.replay, learn.qlearning): network
gradients, optimisers, losses, schedules, masking, replay, targets, the subnormal guard,
checkpoints, and learning a toy optimum."""
from __future__ import annotations

import json
import os
import pathlib
import types
import zipfile

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from u2dmarkov.game.policies import masked_argmax
from u2dmarkov.learn import optim
from u2dmarkov.learn.dqn import DQNAgent, DQNConfig, MultiAgentDQN
from u2dmarkov.learn.losses import ExponentialSchedule, LinearSchedule, huber_loss, mse_loss
from u2dmarkov.learn.networks import HIDDEN_PRESETS, MLP, MLPStack
from u2dmarkov.learn.optim import SGD, Adam, DivergenceError
from u2dmarkov.learn.qlearning import epsilon_greedy, td_loss_and_grad
from u2dmarkov.learn.replay import ReplayMemory, Transition
from u2dmarkov.learn.training import STOP_TRAINING, fit
from u2dmarkov.util.checkpoint import atomic_savez

TINY32 = np.finfo(np.float32).tiny
DATA = pathlib.Path(__file__).with_name("data")
#: Discount of the standalone agents of these tests.
RHO = 0.9


# ---------------------------------------------------------------------------------------
# A toy environment with a known optimum (PettingZoo-style parallel API)
# ---------------------------------------------------------------------------------------
_STAY, _LEFT, _RIGHT = 13, 4, 22          # moves (0,0,0), (-1,0,0), (+1,0,0) of the 27
MOVES = {_LEFT: -1, _STAY: 0, _RIGHT: 1}


class LineEnv:
    """Agents on the cells 0..L-1 of a line; agent k is rewarded for being near goal k.

    Of the 27 lattice moves only "left", "stay", "right" (x only) are ever available, and
    none that leaves the line.  After each move agent k gets ``1 - |x_k - g_k| / (L-1)``.
    Episodes last ``horizon`` cycles (truncation).  The observation is the joint state
    ``x / (L-1)`` of all agents.  The optimal policy walks straight to the goal and stays.
    """

    def __init__(self, length=4, horizon=5, goals=(3, 0), discount=0.9, mask_dtype=bool):
        self.length, self.horizon, self.goals = length, horizon, tuple(goals)
        self.possible_agents = [f"uav_{k}" for k in range(len(goals))]
        self.agents = []
        self.params = types.SimpleNamespace(discount=discount)   # what the learners read
        self.mask_dtype = mask_dtype

    def _obs(self):
        vec = np.asarray(self.pos, float) / (self.length - 1)
        return {a: vec.copy() for a in self.agents}

    def _mask(self, x):
        m = np.zeros(27, bool)
        m[_STAY] = True
        m[_LEFT] = x > 0
        m[_RIGHT] = x < self.length - 1
        return m

    def _infos(self):
        return {a: {"action_mask": self._mask(self.pos[k]).astype(self.mask_dtype)}
                for k, a in enumerate(self.agents)}

    def reset(self, seed=None, options=None):
        rng = np.random.default_rng(seed)
        self.agents = list(self.possible_agents)
        if options and "start" in options:
            self.pos = list(options["start"])
        else:
            self.pos = [int(p) for p in rng.integers(0, self.length, len(self.goals))]
        self.t = 0
        return self._obs(), self._infos()

    def rewards(self, pos):
        """Per-agent rewards after a joint move to ``pos``."""
        return [1.0 - abs(x - g) / (self.length - 1) for x, g in zip(pos, self.goals)]

    def step(self, actions):
        for k, a in enumerate(self.agents):
            act = int(actions[a])
            if not self._mask(self.pos[k])[act]:
                raise ValueError(f"{a}: action {act} not available")
            self.pos[k] += MOVES[act]
        rewards = dict(zip(self.agents, self.rewards(self.pos)))
        self.t += 1
        done = self.t >= self.horizon
        obs, infos = self._obs(), self._infos()
        terms = {a: False for a in self.agents}
        truncs = {a: done for a in self.agents}
        if done:
            self.agents = []
        return obs, rewards, terms, truncs, infos

    def optimal_return(self, start):
        """Undiscounted return of the optimal policy from ``start``, per agent."""
        out = []
        for x, g in zip(start, self.goals):
            d = abs(x - g)
            out.append(sum(1.0 - max(d - j, 0) / (self.length - 1)
                           for j in range(1, self.horizon + 1)))
        return np.array(out)


TOY_CONFIG = DQNConfig(hidden=(64,), memory_size=1000, batch_size=32, target_update=10,
                       lr=3e-3, lr_decay=1.0, epsilon_decay_steps=300, learning_starts=32,
                       seed=3)


def train_team(env, config, episodes, *, learner=MultiAgentDQN, resume_from=None, **kwargs):
    """A team trained on a PettingZoo-style environment for ``episodes`` episodes (counting
    those before a resume): built for ``env`` (or loaded from ``resume_from``, whose config
    must equal ``config`` if one is given) and run through ``training.fit``, the training
    loop that ``training.train`` runs on a LatticeEnv; ``kwargs`` go to ``fit``."""
    team = learner.from_env(env, config) if resume_from is None else \
        learner.load(resume_from, config)
    return fit(team, env, episodes=episodes, **kwargs)


def _greedy_returns(team, env):
    """Mean greedy return over every start state, and the optimal mean."""
    got, best = [], []
    for start in np.ndindex(*(env.length,) * len(env.goals)):
        stats = team.run_episode(env, train=False, options={"start": start})
        got.append([stats["undiscounted"][a] for a in env.possible_agents])
        best.append(env.optimal_return(start))
    return float(np.mean(got)), float(np.mean(best))


def _all_arrays(team):
    """Every array of the training state, by name (for exact comparisons)."""
    out = {}
    for name, ag in team.agents.items():
        out[f"{name}.online"] = ag.online.params
        out[f"{name}.target"] = ag.target.params
        for k, v in ag.optimizer_arrays().items():
            out[f"{name}.opt.{k}"] = v
        for k in ("obs", "action", "reward", "next_obs", "next_mask", "terminal"):
            out[f"{name}.mem.{k}"] = getattr(ag.memory, k)
    return out


# ---------------------------------------------------------------------------------------
# network
# ---------------------------------------------------------------------------------------
def test_hidden_presets_are_the_papers():
    assert HIDDEN_PRESETS == {0: (), 1: (250,), 3: (500, 250, 120),
                              5: (500, 500, 250, 250, 120)}
    assert DQNConfig(hidden=5).layer_sizes(30) == (30, 500, 500, 250, 250, 120, 27)
    assert DQNConfig(hidden=0).layer_sizes(30) == (30, 27)


def test_mlp_init_needs_generator_and_is_deterministic():
    with pytest.raises(TypeError, match="Generator"):
        MLP((3, 4), None)
    a = MLP((3, 5, 2), np.random.default_rng(7))
    b = MLP((3, 5, 2), np.random.default_rng(7))
    np.testing.assert_array_equal(a.params, b.params)
    assert a.params.dtype == np.float32 and a.n_params == 3 * 5 + 5 + 5 * 2 + 2
    # He-uniform bound on the hidden layer, Glorot on the output, zero biases
    assert np.abs(a.weights[0]).max() <= np.sqrt(6 / 3)
    assert np.abs(a.weights[1]).max() <= np.sqrt(6 / 7)
    assert not a.biases[0].any() and not a.biases[1].any()
    with pytest.raises(ValueError, match="sizes"):
        MLP((3,), np.random.default_rng(0))


def test_mlp_forward_matches_explicit_formula():
    net = MLP((4, 6, 5, 3), np.random.default_rng(1))
    net.biases[0][...] = 0.1
    x = np.random.default_rng(2).standard_normal((7, 4))
    h = x.astype(np.float32)
    for k, (w, b) in enumerate(zip(net.weights, net.biases)):
        h = h @ w + b
        if k < 2:
            h = np.maximum(h, 0)
    np.testing.assert_allclose(net.forward(x), h, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(net.forward(x[0]), h[0], rtol=1e-6, atol=1e-6)
    with pytest.raises(ValueError, match="shape"):
        net.forward(np.ones((2, 5)))


@pytest.mark.parametrize("loss", ["mse", "huber"])
def test_td_gradient_matches_finite_differences_float64(loss, numeric_grad):
    """Analytic gradient of the DQN loss (the kernel update() runs) vs central differences.

    In float64 with h = 1e-6 the truncation error is O(h^2) ~ 1e-12 and the rounding error
    ~ 1e-16 / 1e-6 = 1e-10, so 1e-6 relative (plus 1e-9 absolute) is a tight bound that any
    wrong term in the backward pass violates by orders of magnitude.
    """
    rng = np.random.default_rng(5)
    net = MLP((6, 16, 12, 5), rng).copy(np.float64)
    net.params[...] += 0.05 * rng.standard_normal(net.n_params)     # non-zero biases too
    x = rng.standard_normal((9, 6))
    a = rng.integers(0, 5, 9)
    y = 3.0 * rng.standard_normal(9)          # large errors: Huber uses both branches
    value, grad = td_loss_and_grad(net, x, a, y, loss)
    grad = grad.copy()
    idx = rng.choice(net.n_params, 150, replace=False)
    num = numeric_grad(lambda: td_loss_and_grad(net, x, a, y, loss)[0], net.params, idx, 1e-6)
    np.testing.assert_allclose(grad[idx], num, rtol=1e-6, atol=1e-9)
    assert np.abs(grad).max() > 1e-3          # the check is not vacuous


def test_float32_backward_agrees_with_float64():
    """float32 vs float64 gradients of the same net.  Unit roundoff 6e-8, sums of up to a
    few hundred terms through three layers: errors of ~1e-5 of the largest entry; we allow
    1e-4 of the largest gradient entry."""
    rng = np.random.default_rng(11)
    net32 = MLP((30, 500, 250, 120, 27), rng)
    net64 = net32.copy(np.float64)
    x = rng.random((50, 30))
    a = rng.integers(0, 27, 50)
    y = rng.random(50)
    g32 = td_loss_and_grad(net32, x, a, y)[1].astype(np.float64)
    g64 = td_loss_and_grad(net64, x, a, y)[1]
    np.testing.assert_allclose(g32, g64, rtol=0, atol=1e-4 * np.abs(g64).max())


# ---------------------------------------------------------------------------------------
# optimisers
# ---------------------------------------------------------------------------------------
def test_adam_matches_hand_computed_steps():
    p0 = np.array([0.5, -1.0, 2.0])
    g1 = np.array([0.1, -0.2, 0.0])
    g2 = np.array([-0.3, 0.4, 0.5])
    lr, b1, b2, eps = 0.01, 0.9, 0.999, 1e-8
    # textbook Adam, written out
    m = (1 - b1) * g1
    v = (1 - b2) * g1 ** 2
    p = p0 - lr * (m / (1 - b1)) / (np.sqrt(v / (1 - b2)) + eps)
    m = b1 * m + (1 - b1) * g2
    v = b2 * v + (1 - b2) * g2 ** 2
    p = p - lr * (m / (1 - b1 ** 2)) / (np.sqrt(v / (1 - b2 ** 2)) + eps)
    for dtype, tol in ((np.float64, 1e-12), (np.float32, 2e-7)):
        params = p0.astype(dtype)
        opt = Adam(params, lr=lr, betas=(b1, b2), eps=eps)
        opt.step(g1.astype(dtype))
        opt.step(g2.astype(dtype))
        np.testing.assert_allclose(params, p, rtol=tol, atol=tol)
        np.testing.assert_allclose(opt.m, m, rtol=tol)
        np.testing.assert_allclose(opt.v, v, rtol=tol * 10)
        assert opt.t == 2


def test_adam_and_sgd_validate():
    p = np.zeros(3, np.float32)
    with pytest.raises(TypeError, match="grad"):
        Adam(p).step(np.zeros(3))             # float64 grad for float32 params
    with pytest.raises(ValueError, match="betas"):
        Adam(p, betas=(0.9, 1.0))
    with pytest.raises(TypeError, match="params"):
        Adam([0.0, 1.0])


def test_sgd_with_momentum_matches_hand_computation():
    p = np.array([1.0, 2.0])
    opt = SGD(p, lr=0.1, momentum=0.5)
    opt.step(np.array([1.0, -1.0]))           # buf = g
    opt.step(np.array([1.0, 1.0]))            # buf = 0.5 g1 + g2 = (1.5, 0.5)
    np.testing.assert_allclose(p, [1.0 - 0.1 - 0.15, 2.0 + 0.1 - 0.05], rtol=1e-12)


# ---------------------------------------------------------------------------------------
# losses
# ---------------------------------------------------------------------------------------
def test_mse_and_huber_values_and_gradients():
    pred = np.array([0.5, -2.0, 3.0, 0.0])
    target = np.array([0.0, 0.0, 1.0, 0.25])
    d = pred - target
    v, g = mse_loss(pred, target)
    assert v == pytest.approx(np.mean(d ** 2))
    np.testing.assert_allclose(g, 2 * d / 4)
    v, g = huber_loss(pred, target, delta=1.0)
    expected = np.where(np.abs(d) <= 1, 0.5 * d ** 2, np.abs(d) - 0.5).mean()
    assert v == pytest.approx(expected)
    np.testing.assert_allclose(g, np.clip(d, -1, 1) / 4)
    v, g = huber_loss(pred, target, delta=2.5)
    assert v == pytest.approx(np.where(np.abs(d) <= 2.5, 0.5 * d ** 2,
                                       2.5 * (np.abs(d) - 1.25)).mean())
    for fn in (mse_loss, lambda p, t: huber_loss(p, t, 0.7)):
        num = [(fn(pred + h * e, target)[0] - fn(pred - h * e, target)[0]) / (2 * h)
               for e, h in zip(np.eye(4), [1e-6] * 4)]
        np.testing.assert_allclose(fn(pred, target)[1], num, rtol=1e-6, atol=1e-9)
    with pytest.raises(ValueError, match="shape"):
        mse_loss([1.0], [1.0, 2.0])


# ---------------------------------------------------------------------------------------
# schedules
# ---------------------------------------------------------------------------------------
def test_schedules():
    eps = LinearSchedule(1.0, 0.1, 200)
    assert eps(0) == 1.0 and eps(100) == pytest.approx(0.55) and eps(200) == pytest.approx(0.1)
    assert eps(10 ** 6) == pytest.approx(0.1)
    assert LinearSchedule(1.0, 0.1, 0)(0) == 0.1
    lr = ExponentialSchedule(1e-3, 0.99)
    assert lr(0) == 1e-3 and lr(10) == pytest.approx(1e-3 * 0.99 ** 10)
    assert lr.half_life == pytest.approx(np.log(0.5) / np.log(0.99))
    with pytest.raises(ValueError, match="rate"):
        ExponentialSchedule(1e-3, 1.5)


def test_agent_advances_epsilon_and_lr_schedules():
    cfg = DQNConfig(hidden=(4,), epsilon_decay_steps=10, lr_decay=0.5, batch_size=2,
                    learning_starts=2)
    ag = DQNAgent(2, 3, cfg, discount=RHO)
    mask = np.ones(3, bool)
    for _ in range(5):
        ag.act([0.0, 0.0], mask)
    assert ag.steps == 5 and ag.epsilon == pytest.approx(0.55)
    ag.act([0.0, 0.0], mask, greedy=True)     # greedy: no schedule step
    assert ag.steps == 5
    for _ in range(2):
        ag.observe(Transition([0.0, 0.0], 1, 1.0, [0.0, 0.0], mask))
    lrs = []
    orig = ag.optimizer.step
    ag.optimizer.step = lambda g, lr=None, rows=None: (lrs.append(float(lr[0])),
                                                       orig(g, lr, rows))
    for _ in range(3):
        ag.update()
    assert lrs == [1e-3, 5e-4, 2.5e-4] and ag.lr == pytest.approx(1.25e-4)


# ---------------------------------------------------------------------------------------
# action selection
# ---------------------------------------------------------------------------------------
_masks = st.lists(st.booleans(), min_size=27, max_size=27).filter(any)
_qs = st.lists(st.one_of(st.floats(-1e6, 1e6), st.sampled_from([-np.inf, np.inf, np.nan])),
               min_size=27, max_size=27)


@settings(max_examples=200)
@given(q=_qs, mask=_masks)
def test_masked_argmax_never_picks_unavailable(q, mask):
    q, mask = np.array(q), np.array(mask)
    a = masked_argmax(q, mask)
    assert mask[a]
    valid = q[mask]
    if not np.isnan(valid).any() and np.isfinite(valid).any():
        assert q[a] == valid.max()
        assert a == np.flatnonzero(mask & (q == valid.max()))[0]      # lowest index on ties


def test_masked_argmax_edge_cases():
    assert masked_argmax([5.0, 1.0, 1.0], [False, True, True]) == 1       # tie -> lowest
    assert masked_argmax([9.0, -np.inf, -np.inf], [False, True, True]) == 1
    assert masked_argmax([[1.0, 2.0], [3.0, 0.0]], [[True, False], [True, True]]).tolist() \
        == [0, 0]
    with pytest.raises(ValueError, match="no available action"):
        masked_argmax([1.0, 2.0], [False, False])
    # PettingZoo's 0/1 integer masks mean the same as bool masks; other integers are refused
    assert masked_argmax([1.0, 2.0, 3.0], np.array([1, 1, 0], np.int8)) == 1
    with pytest.raises(ValueError, match="only 0 and 1"):
        masked_argmax([1.0, 2.0], [2, 0])
    with pytest.raises(TypeError, match="boolean"):
        masked_argmax([1.0, 2.0], [1.0, 0.0])


@settings(max_examples=60)
@given(mask=_masks, seed=st.integers(0, 2 ** 16), greedy=st.booleans(),
       epsilon=st.sampled_from([0.0, 0.5, 1.0]))
def test_act_never_returns_masked_action(mask, seed, greedy, epsilon):
    cfg = DQNConfig(hidden=(8,), epsilon_start=epsilon, epsilon_end=epsilon, seed=seed)
    ag = DQNAgent(3, 27, cfg, discount=RHO)
    ag.online.biases[-1][...] = np.linspace(5, -5, 27)      # prefers low indices
    mask = np.array(mask)
    for _ in range(5):
        assert mask[ag.act([0.1, 0.5, 0.9], mask, greedy=greedy)]
    assert mask[epsilon_greedy(np.arange(27.0), mask, epsilon, np.random.default_rng(seed))]


def test_act_rejects_bad_masks_and_observations():
    ag = DQNAgent(2, 3, DQNConfig(hidden=(4,)), discount=RHO)
    with pytest.raises(ValueError, match="all False"):
        ag.act([0.0, 0.0], [False, False, False])
    with pytest.raises(ValueError, match="shape"):
        ag.act([0.0, 0.0], [True, True])
    with pytest.raises(ValueError, match="obs"):
        ag.act([0.0, np.nan], [True, True, True])


def test_exploration_is_uniform_over_available_actions():
    cfg = DQNConfig(hidden=(4,), epsilon_start=1.0, epsilon_end=1.0)
    ag = DQNAgent(1, 27, cfg, discount=RHO)
    mask = np.zeros(27, bool)
    mask[[2, 7, 20]] = True
    counts = np.bincount([ag.act([0.0], mask) for _ in range(3000)], minlength=27)
    assert set(np.flatnonzero(counts)) == {2, 7, 20}
    assert np.all(np.abs(counts[[2, 7, 20]] - 1000) < 4 * np.sqrt(3000 * 1 / 3 * 2 / 3))


# ---------------------------------------------------------------------------------------
# replay memory
# ---------------------------------------------------------------------------------------
def test_replay_ring_buffer_semantics():
    mem = ReplayMemory(3, obs_dim=1, n_actions=2)
    full = np.ones(2, bool)
    for k in range(5):
        mem.add(Transition([k], k % 2, float(k), [k + 1], full, terminal=(k == 4)))
        assert len(mem) == min(k + 1, 3) and mem.position == (k + 1) % 3
    # slots hold transitions 3, 4, 2 (0 and 1 were overwritten, oldest first)
    assert mem.reward.tolist() == [3.0, 4.0, 2.0]
    assert mem.obs[:, 0].tolist() == [3.0, 4.0, 2.0]
    assert mem.terminal.tolist() == [False, True, False]
    b1 = mem.sample(500, np.random.default_rng(0))
    b2 = mem.sample(500, np.random.default_rng(0))
    np.testing.assert_array_equal(b1.index, b2.index)                 # rng-determined
    assert set(b1.reward.tolist()) == {2.0, 3.0, 4.0}
    np.testing.assert_array_equal(b1.reward, mem.reward[b1.index])
    np.testing.assert_array_equal(b1.next_obs, mem.next_obs[b1.index])


def test_replay_samples_only_filled_slots():
    mem = ReplayMemory(100, obs_dim=1, n_actions=2)
    for k in range(4):
        mem.add(Transition([k], 0, 1.0, [k], [True, False]))
    b = mem.sample(1000, np.random.default_rng(1))
    assert b.index.max() == 3 and b.index.min() == 0
    with pytest.raises(ValueError, match="empty"):
        ReplayMemory(5, 1, 2).sample(1, np.random.default_rng(0))
    with pytest.raises(ValueError, match="next_mask"):
        mem.add(Transition([0], 0, 1.0, [0], [False, False]))       # non-terminal, no action
    with pytest.raises(ValueError, match="action"):
        mem.add(Transition([0], 2, 1.0, [0], [True, True]))


# ---------------------------------------------------------------------------------------
# targets and target network
# ---------------------------------------------------------------------------------------
def test_td_target_uses_discount_next_mask_and_terminal():
    cfg = DQNConfig(hidden=(5,), batch_size=4, learning_starts=1)
    ag = DQNAgent(2, 4, cfg, discount=0.7)
    rng = np.random.default_rng(0)
    masks = [np.array([True, False, True, False]), np.array([False, True, False, False]),
             np.array([True, True, True, True]), np.array([False, False, True, True])]
    for k in range(4):
        ag.observe(Transition(rng.random(2), k, float(k), rng.random(2), masks[k],
                              terminal=(k == 2)))
    core = ag._core
    core._sample(range(1))
    y = core._targets(slice(0, 1))[0]
    index = core._index[0]
    q_next = ag.target.forward(ag.memory.next_obs[index]).astype(np.float64)
    for j in range(4):
        i = index[j]
        best = q_next[j][masks[i]].max()
        expected = ag.memory.reward[i] + (0.0 if i == 2 else 0.7 * best)
        assert y[j] == pytest.approx(expected, rel=1e-6, abs=1e-6)
    # the unmasked max differs somewhere, so masking is actually exercised
    assert any(q_next[j].max() != q_next[j][masks[index[j]]].max() for j in range(4)
               if index[j] != 2)


def test_target_network_copied_every_tau_updates():
    cfg = DQNConfig(hidden=(6,), batch_size=4, learning_starts=4, target_update=5)
    ag = DQNAgent(2, 3, cfg, discount=RHO)
    rng = np.random.default_rng(0)
    for _ in range(8):
        ag.observe(Transition(rng.random(2), int(rng.integers(3)), float(rng.random()),
                              rng.random(2), np.ones(3, bool)))
    initial = ag.target.params.copy()
    for k in range(1, 11):
        ag.update()
        if k % 5 == 0:
            np.testing.assert_array_equal(ag.target.params, ag.online.params)
            snapshot = ag.target.params.copy()
        else:
            assert not np.array_equal(ag.online.params, ag.target.params)
            np.testing.assert_array_equal(ag.target.params, initial if k < 5 else snapshot)


def test_update_waits_for_learning_starts():
    ag = DQNAgent(1, 2, DQNConfig(hidden=(3,), batch_size=2, learning_starts=3), discount=RHO)
    for k in range(3):
        assert ag.update() is None
        ag.observe(Transition([0.0], 0, 1.0, [0.0], [True, True]))
    assert ag.update() is not None and ag.updates == 1


# ---------------------------------------------------------------------------------------
# subnormal guard
# ---------------------------------------------------------------------------------------
def _n_subnormal(a):
    return int(np.count_nonzero((a != 0) & (np.abs(a) < TINY32)))


@pytest.mark.parametrize("threshold", [1e-30, 0.0])
def test_adam_moments_never_subnormal_when_gradients_stop(threshold):
    """Gradients vanish (dead units): m decays by 0.9 per step and, unflushed, is subnormal
    after ~800 steps.  With the flush, no step ever leaves a subnormal."""
    p = np.ones(1000, np.float32)
    opt = Adam(p, lr=1e-3, flush_threshold=threshold)
    g = np.geomspace(1e-6, 1.0, 1000).astype(np.float32)
    for _ in range(5):
        opt.step(g)
    zero = np.zeros_like(g)
    seen = 0
    for _ in range(1500):
        opt.step(zero)
        seen = max(seen, _n_subnormal(opt.m) + _n_subnormal(opt.v))
    if threshold:
        assert seen == 0 and not opt.m.any()
        assert opt.v.min() > 0                # v (decay 0.999) is far above the threshold
    else:
        assert seen > 0                       # the guard is what prevents it


def test_dead_relu_units_leave_no_subnormal_moments():
    cfg = DQNConfig(hidden=(16, 8), batch_size=8, learning_starts=8, memory_size=64)
    ag = DQNAgent(3, 4, cfg, discount=RHO)
    rng = np.random.default_rng(0)
    for _ in range(64):
        ag.observe(Transition(rng.random(3), int(rng.integers(4)), float(rng.random()),
                              rng.random(3), np.ones(4, bool)))
    for _ in range(20):
        ag.update()
    ag.online.biases[0][:12] = -1e3          # kill 12 of 16 first-layer units
    dead = slice(0, 12)
    for k in range(1200):
        ag.update()
        assert _n_subnormal(ag.optimizer.m) == 0 and _n_subnormal(ag.optimizer.v) == 0
    m_w0 = ag.optimizer_arrays()["m"][:4 * 16].reshape(4, 16)   # [W; b] of layer 0
    assert not m_w0[:, dead].any()           # their moments decayed and were flushed


def test_flush_happens_in_every_step():
    """A moment that falls below the threshold is zero after that very step (the fused
    kernel flushes every step), while one above it is kept; with the flush off it stays."""
    for threshold, kept in ((1e-30, False), (0.0, True)):
        p = np.ones(2, np.float32)
        opt = Adam(p, flush_threshold=threshold, betas=(0.5, 0.999))
        opt.m[...] = [1.5e-30, 1e-20]          # one step of decay 0.5 takes the first below
        opt.step(np.zeros(2, np.float32))
        assert opt.m[1] == np.float32(0.5e-20)
        assert (opt.m[0] != 0) == kept


# ---------------------------------------------------------------------------------------
# configuration
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("field,value,match", [
    ("memory_size", 0, "memory_size"), ("lr", 0.0, "lr"), ("lr", 1e30, r"lr must be in \(0, 1\]"),
    ("hidden", 2, r"hidden must be one of \(0, 1, 3, 5\)"), ("hidden", (10, 0), "hidden"),
    ("optimizer", "rmsprop", "optimizer must be one of"), ("loss", "l1", "loss"),
    ("adam_betas", (0.9,), "adam_betas"), ("flush_threshold", 1e-40, "flush_threshold"),
    ("seed", -1, "seed"),
])
def test_config_validation_names_field_and_value(field, value, match):
    with pytest.raises(ValueError, match=match) as info:
        DQNConfig(**{field: value})
    assert f"DQNConfig.{field}" in str(info.value) and repr(value)[:3] in str(info.value)


@pytest.mark.parametrize("field,value", [("batch_size", 2.5), ("target_update", True),
                                         ("lr", "1e-3"), ("hidden", "3")])
def test_config_wrong_types_raise_type_error(field, value):
    with pytest.raises(TypeError, match=f"DQNConfig.{field}"):
        DQNConfig(**{field: value})


def test_config_defaults_and_roundtrip():
    cfg = DQNConfig()
    assert (cfg.memory_size, cfg.batch_size, cfg.target_update, cfg.lr,
            cfg.epsilon_start, cfg.epsilon_end, cfg.loss, cfg.optimizer, cfg.hidden) == \
        (3000, 50, 30, 1e-3, 1.0, 0.1, "mse", "adam", 3)
    other = DQNConfig(hidden=[7, 3], adam_betas=[0.8, 0.99])
    assert other.hidden == (7, 3)
    for c in (cfg, other):
        assert DQNConfig.from_dict(json.loads(json.dumps(c.to_dict()))) == c
    with pytest.raises(ValueError, match="unknown"):
        DQNConfig.from_dict({"gamma": 0.9})


# ---------------------------------------------------------------------------------------
# checkpoints
# ---------------------------------------------------------------------------------------
def _trained_agent(n=30):
    cfg = DQNConfig(hidden=(8,), batch_size=4, learning_starts=4, memory_size=20)
    ag = DQNAgent(2, 3, cfg, discount=RHO)
    rng = np.random.default_rng(0)
    for _ in range(n):
        m = np.array([True, rng.random() < 0.5, True])
        a = ag.act(rng.random(2), m)
        ag.observe(Transition(rng.random(2), a, float(rng.random()), rng.random(2), m))
        ag.update()
    return ag


def test_mlp_weights_roundtrip(tmp_path):
    net = MLP((3, 7, 2), np.random.default_rng(0))
    net.save(tmp_path / "w.npz")
    back = MLP.load(tmp_path / "w.npz")
    assert back.sizes == net.sizes
    np.testing.assert_array_equal(back.params, net.params)
    with pytest.raises(ValueError, match=r"layer sizes \(3, 7, 2\) do not match"):
        MLP.load(tmp_path / "w.npz", sizes=(3, 8, 2))


def test_agent_checkpoint_roundtrip_and_identical_continuation(tmp_path):
    ag = _trained_agent()
    ag.save(tmp_path / "agent.npz")
    back = DQNAgent.load(tmp_path / "agent.npz")
    assert (back.steps, back.updates, back.optimizer.t, len(back.memory),
            back.memory.position) == (ag.steps, ag.updates, ag.optimizer.t, len(ag.memory),
                                      ag.memory.position)
    for a, b in [(ag.online.params, back.online.params), (ag.target.params, back.target.params),
                 (ag.optimizer.m, back.optimizer.m), (ag.optimizer.v, back.optimizer.v),
                 (ag.memory.obs, back.memory.obs), (ag.memory.next_mask, back.memory.next_mask)]:
        np.testing.assert_array_equal(a, b)
    for _ in range(5):                         # same rng state: same future
        assert ag.update() == back.update()
        assert ag.act([0.3, 0.3], [True, True, True]) == back.act([0.3, 0.3], [True, True, True])
    np.testing.assert_array_equal(ag.online.params, back.online.params)
    assert not list(tmp_path.glob(".tmp-*"))    # atomic write left no temp file


def test_resumed_training_is_bit_identical(tmp_path):
    env = LineEnv()
    cfg = TOY_CONFIG.replace(epsilon_decay_steps=40)
    full = train_team(env, cfg, 12)
    ckpt = tmp_path / "run.npz"
    half = train_team(LineEnv(), cfg, 6, checkpoint_path=ckpt)
    assert half.history().undiscounted.shape == (6, 2)
    resumed = train_team(LineEnv(), cfg, 12, resume_from=ckpt, checkpoint_path=ckpt)
    a, b = _all_arrays(full), _all_arrays(resumed)
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    hf, hr = full.history(), resumed.history()
    np.testing.assert_array_equal(hf.undiscounted, hr.undiscounted)
    np.testing.assert_array_equal(hf.discounted, hr.discounted)
    np.testing.assert_array_equal(hf.mean_loss, hr.mean_loss)
    for name in full.agent_names:
        fa, ra = full.agents[name], resumed.agents[name]
        assert (fa.steps, fa.updates) == (ra.steps, ra.updates)
        assert fa.rng.bit_generator.state == ra.rng.bit_generator.state
    # and the checkpoint of the finished run loads to the same state again
    again = MultiAgentDQN.load(ckpt)
    assert again.episode == 12
    np.testing.assert_array_equal(again.agents["uav_1"].online.params,
                                  full.agents["uav_1"].online.params)


def test_corrupt_and_truncated_checkpoints_raise_value_error(tmp_path):
    ag = _trained_agent()
    path = tmp_path / "a.npz"
    ag.save(path)
    raw = path.read_bytes()
    (tmp_path / "trunc.npz").write_bytes(raw[: len(raw) // 2])
    flipped = bytearray(raw)
    flipped[len(raw) // 3] ^= 0xFF
    (tmp_path / "flip.npz").write_bytes(bytes(flipped))
    (tmp_path / "junk.npz").write_bytes(b"definitely not a checkpoint")
    for name in ("trunc.npz", "flip.npz", "junk.npz"):
        with pytest.raises(ValueError, match="corrupt|unreadable|shape|dtype"):
            DQNAgent.load(tmp_path / name)
    with pytest.raises(FileNotFoundError):
        DQNAgent.load(tmp_path / "missing.npz")


def _rewrite(src, dst, meta_fn=None, drop=None):
    with np.load(src, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(arrays.pop("meta").tobytes())
    if meta_fn:
        meta_fn(meta)
    if drop:
        arrays.pop(drop)
    atomic_savez(dst, meta, arrays)


def test_mismatched_checkpoints_name_the_problem(tmp_path):
    ag = _trained_agent()
    src = tmp_path / "a.npz"
    ag.save(src)
    _rewrite(src, tmp_path / "v2.npz", meta_fn=lambda m: m.update(version=2))
    with pytest.raises(ValueError, match="version 2; this library reads version 1"):
        DQNAgent.load(tmp_path / "v2.npz")
    _rewrite(src, tmp_path / "nokey.npz", drop="opt.v")
    with pytest.raises(ValueError, match="missing array 'opt.v'"):
        DQNAgent.load(tmp_path / "nokey.npz")
    _rewrite(src, tmp_path / "wide.npz", meta_fn=lambda m: m["config"].update(hidden=[9]))
    with pytest.raises(ValueError, match="array 'online' has shape"):
        DQNAgent.load(tmp_path / "wide.npz")
    with pytest.raises(ValueError, match=r"hidden: \(8,\) != \(9,\)"):
        DQNAgent.load(src, config=ag.config.replace(hidden=(9,)))
    with pytest.raises(ValueError, match="format 'u2dmarkov.dqn.DQNAgent', expected "
                                         "'u2dmarkov.dqn.MultiAgentDQN'"):
        MultiAgentDQN.load(src)
    _rewrite(src, tmp_path / "rng.npz",
             meta_fn=lambda m: m["agent"]["rng"].update(bit_generator="Evil"))
    with pytest.raises(ValueError, match="unknown bit generator"):
        DQNAgent.load(tmp_path / "rng.npz")
    # a pickled object array is refused, never unpickled
    np.savez(tmp_path / "pickled.npz", meta=np.array([{"format": "x"}], dtype=object))
    with pytest.raises(ValueError, match="corrupt"):
        DQNAgent.load(tmp_path / "pickled.npz")


def test_atomic_write_replaces_existing_file(tmp_path):
    path = tmp_path / "w.npz"
    path.write_bytes(b"old")
    MLP((2, 2), np.random.default_rng(0)).save(path)
    assert zipfile.is_zipfile(path)
    assert sorted(os.listdir(tmp_path)) == ["w.npz"]


# ---------------------------------------------------------------------------------------
# the trainer
# ---------------------------------------------------------------------------------------
def test_trainer_learns_the_toy_optimum():
    env = LineEnv()
    before = MultiAgentDQN(env.possible_agents, 2, config=TOY_CONFIG)
    untrained, optimum = _greedy_returns(before, env)
    # 200 episodes = 1000 cycles: greedy is exactly optimal from every start for each of
    # the seeds 0..9 (checked when this test was written), so seed 3 is not a lucky pick.
    team = train_team(env, TOY_CONFIG, 200)
    result = team.history()
    assert result.undiscounted.shape == (200, 2) and result.lengths.tolist() == [5] * 200
    learned, _ = _greedy_returns(team, env)
    assert untrained < 0.9 * optimum          # the task is not solved by chance
    assert learned >= 0.99 * optimum, (learned, optimum)
    # training returns improved as epsilon fell
    assert result.total_undiscounted[-20:].mean() > result.total_undiscounted[:20].mean()


def test_trainer_callback_and_checks(tmp_path):
    env = LineEnv()
    seen = []
    res = train_team(env, TOY_CONFIG, 10,
                     callback=lambda e, s: seen.append(e) or (STOP_TRAINING if e == 3
                                                              else e == 1)).history()
    # only STOP_TRAINING stops (True, as a tqdm bar's update() returns, does not)
    assert seen == [0, 1, 2, 3] and res.undiscounted.shape == (4, 2)
    assert np.all(res.discounted <= res.undiscounted) and np.all(res.discounted > 0)
    with pytest.raises(ValueError, match="checkpoint_every needs"):
        train_team(env, TOY_CONFIG, 2, checkpoint_every=1)
    ckpt = tmp_path / "c.npz"
    train_team(env, TOY_CONFIG, 2, checkpoint_path=ckpt)
    with pytest.raises(ValueError, match="lr: 0.003 != 0.001"):
        train_team(env, TOY_CONFIG.replace(lr=1e-3), 4, resume_from=ckpt)
    with pytest.raises(ValueError, match="env agents"):
        train_team(LineEnv(goals=(3, 0, 1)), None, 4, resume_from=ckpt)


def test_missing_action_mask_is_reported():
    class NoMask(LineEnv):
        def _infos(self):
            return {a: {} for a in self.agents}
    with pytest.raises(ValueError, match="action_mask"):
        train_team(NoMask(), TOY_CONFIG, 1)


# ---------------------------------------------------------------------------------------
# stacked networks: the team's batched pass against slow references
# ---------------------------------------------------------------------------------------
#: float32 against a float64 recomputation of the same update: unit roundoff 6e-8 through
#: sums of <= 20 terms and two layers gives relative errors ~1e-6 of the loss and of the
#: largest gradient entry; 1e-5 leaves a margin that a wrong index, row or term exceeds by
#: orders of magnitude.
REF_RTOL = 1e-5
#: Adam applied to the same float32 gradient in float64: the step is ~lr = 1e-3 and the
#: float32 evaluation errs by a few ulps of it and of the parameter (|p| < 1): 1e-7.
ADAM_ATOL = 1e-7


def _ref_forward(flat, sizes, x):
    """Activations of an MLP in plain float64 NumPy from its flat parameters (MLP layout)."""
    acts, off = [np.asarray(x, np.float64)], 0
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        w = flat[off:off + a * b].reshape(a, b)
        bias = flat[off + a * b:off + a * b + b]
        off += a * b + b
        z = acts[-1] @ w + bias
        acts.append(np.maximum(z, 0.0) if i < len(sizes) - 2 else z)
    return acts


def _ref_backward(flat, sizes, acts, dout):
    """d(sum dout * output) / d(flat) by textbook backpropagation (float64)."""
    grads, offs, off = [], [], 0
    for a, b in zip(sizes[:-1], sizes[1:]):
        offs.append(off)
        off += a * b + b
    delta = dout
    for i in range(len(sizes) - 2, -1, -1):
        a, b = sizes[i], sizes[i + 1]
        w = flat[offs[i]:offs[i] + a * b].reshape(a, b)
        grads.append(np.concatenate([(acts[i].T @ delta).ravel(), delta.sum(axis=0)]))
        delta = (delta @ w.T) * (acts[i] > 0)
    return np.concatenate(grads[::-1])


@pytest.mark.parametrize("shared", [True, False])
def test_stacked_gradients_match_finite_differences(shared, numeric_grad):
    """Every network of a float64 MLPStack: analytic gradient of sum(c * output) against
    central differences (h = 1e-6: truncation ~1e-12, rounding ~1e-10; 1e-6 relative)."""
    rng = np.random.default_rng(4)
    nets = MLPStack((5, 7, 4), [np.random.default_rng(k) for k in range(3)], dtype=np.float64)
    nets.params[...] += 0.05 * rng.standard_normal(nets.params.shape)
    x = rng.standard_normal((6, 5) if shared else (3, 6, 5))
    c = rng.standard_normal((3, 6, 4))

    def f():
        return float(np.sum(c * nets.forward(x)))
    f()
    grad = nets.backward(c).copy()
    for k in range(3):
        idx = rng.choice(nets.n_params, 30, replace=False)
        num = numeric_grad(f, nets.params[k], idx, 1e-6)
        np.testing.assert_allclose(grad[k, idx], num, rtol=1e-6, atol=1e-9)
    assert np.abs(grad).max() > 1e-3


def _filled_team(n_agents=3, sizes=(4, (16, 8), 5), discount=0.7, seed=11, **cfg):
    obs_dim, hidden, n_act = sizes
    config = DQNConfig(hidden=hidden, batch_size=6, learning_starts=6, memory_size=40,
                       target_update=2, seed=seed, **cfg)
    team = MultiAgentDQN([f"uav_{k}" for k in range(n_agents)], obs_dim, n_act, config,
                         discount=discount)
    rng = np.random.default_rng(seed)
    for ag in team.agents.values():
        for _ in range(25):
            mask = rng.random(n_act) < 0.5
            mask[rng.integers(n_act)] = True
            ag.observe(Transition(rng.random(obs_dim), int(rng.integers(n_act)),
                                  float(rng.standard_normal()), rng.random(obs_dim), mask,
                                  terminal=bool(rng.random() < 0.2)))
        ag.online.params[...] += 0.05 * rng.standard_normal(ag.online.n_params)
    return team


@pytest.mark.parametrize("loss", ["mse", "huber"])
def test_team_update_matches_float64_reference(loss, clone_rng):
    """One batched update of a 3-agent team: per agent the mini-batch (from its own
    generator), the masked discounted target, the loss and the gradient equal a plain
    float64 recomputation, and the new weights are Adam's step on that gradient."""
    team = _filled_team(loss=loss, huber_delta=0.3)
    rho, sizes = team.discount, team.agents["uav_0"].online.sizes
    before = {n: (ag.online.params.astype(np.float64), ag.target.params.astype(np.float64),
                  clone_rng(ag.rng)) for n, ag in team.agents.items()}
    losses = team.update()
    for k, (name, ag) in enumerate(team.agents.items()):
        online, target, rng = before[name]
        mem = ag.memory
        idx = rng.integers(0, len(mem), size=6)
        np.testing.assert_array_equal(team._core._index[k], idx)
        q_next = _ref_forward(target, sizes, mem.next_obs[idx])[-1]
        best = np.where(mem.next_mask[idx], q_next, -np.inf).max(axis=1)
        y = mem.reward[idx] + rho * np.where(mem.terminal[idx], 0.0, best)
        acts = _ref_forward(online, sizes, mem.obs[idx])
        d = acts[-1][np.arange(6), mem.action[idx]] - y
        if loss == "mse":
            value, g = np.mean(d ** 2), 2 * d / 6
        else:
            a = np.abs(d)
            value = np.mean(np.where(a <= 0.3, 0.5 * d ** 2, 0.3 * (a - 0.15)))
            g = np.clip(d, -0.3, 0.3) / 6
        dout = np.zeros_like(acts[-1])
        dout[np.arange(6), mem.action[idx]] = g
        grad = _ref_backward(online, sizes, acts, dout)
        assert losses[name] == pytest.approx(value, rel=REF_RTOL)
        got = team._core.online.grad[k].astype(np.float64)
        np.testing.assert_allclose(got, grad, rtol=0, atol=REF_RTOL * np.abs(grad).max())
        # Adam's first step (t = 1) on the float32 gradient, in float64
        m, v = 0.1 * got, 0.001 * got ** 2
        step = 1e-3 * (m / 0.1) / (np.sqrt(v / 0.001) + 1e-8)
        np.testing.assert_allclose(ag.online.params, online - step, rtol=0, atol=ADAM_ATOL)
        assert ag.updates == 1 and ag.optimizer.t[k] == 1


def test_team_in_one_pass_equals_agents_one_after_another(clone_rng):
    """The team's stacked update gives what each agent, alone with the same generator,
    gives: the rows do not interact (float32 results equal to rounding: 1e-6 relative)."""
    team = _filled_team(n_agents=4)
    alone = []
    for name, ag in team.agents.items():
        solo = DQNAgent(ag.obs_dim, ag.n_actions, ag.config, discount=team.discount)
        solo._core.rngs[0] = clone_rng(ag.rng)
        for attr in ("online", "target"):
            getattr(solo, attr).params[...] = getattr(ag, attr).params
        for key in ag.memory.fields:
            getattr(solo.memory, key)[...] = getattr(ag.memory, key)
        solo.memory.size, solo.memory.position = ag.memory.size, ag.memory.position
        alone.append(solo)
    for _ in range(5):
        team_losses = team.update()
        for solo, name in zip(alone, team.agent_names):
            assert solo.update() == pytest.approx(team_losses[name], rel=1e-6)
    for solo, ag in zip(alone, team.agents.values()):
        np.testing.assert_allclose(ag.online.params, solo.online.params, rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(ag.target.params, solo.target.params, rtol=1e-6, atol=1e-7)
        assert ag.rng.bit_generator.state == solo.rng.bit_generator.state


def test_agents_that_do_not_act_do_not_update():
    """An agent that is not live in a cycle keeps its whole state while the others learn."""
    team = _filled_team()
    snap = {k: v.copy() for k, v in _all_arrays(team).items() if k.startswith("uav_1")}
    state = team.agents["uav_1"].rng.bit_generator.state
    losses = team.update(["uav_0", "uav_2"])
    assert losses["uav_1"] is None and losses["uav_0"] is not None
    for k, v in _all_arrays(team).items():
        if k.startswith("uav_1"):
            np.testing.assert_array_equal(v, snap[k], err_msg=k)
    assert team.agents["uav_1"].rng.bit_generator.state == state
    assert (team.agents["uav_0"].updates, team.agents["uav_1"].updates) == (1, 0)


def test_int8_action_masks_train_like_bool_masks():
    """PettingZoo's int8 masks are accepted and mean the same as bool masks."""
    cfg = TOY_CONFIG.replace(epsilon_decay_steps=40)
    a = train_team(LineEnv(), cfg, 4)
    b = train_team(LineEnv(mask_dtype=np.int8), cfg, 4)
    np.testing.assert_array_equal(a.history().undiscounted, b.history().undiscounted)
    np.testing.assert_array_equal(a.agents["uav_0"].online.params,
                                  b.agents["uav_0"].online.params)


# ---------------------------------------------------------------------------------------
# the discount comes from the environment; returns named as such
# ---------------------------------------------------------------------------------------
def test_discount_is_the_environments():
    assert "discount" not in {f.name for f in __import__("dataclasses").fields(DQNConfig)}
    with pytest.raises(ValueError, match="Params.discount"):
        DQNConfig.from_dict({**DQNConfig().to_dict(), "discount": 0.9})
    env = LineEnv(discount=0.6)
    team = train_team(env, TOY_CONFIG, 2)
    assert team.discount == 0.6
    # the targets use it: recompute one agent's target by hand
    core = team._core
    core._sample(range(1))
    y = core._targets(slice(0, 1))[0]
    ag = team.agents["uav_0"]
    idx = core._index[0]
    q_next = ag.target.forward(ag.memory.next_obs[idx]).astype(np.float64)
    best = np.where(ag.memory.next_mask[idx], q_next, -np.inf).max(axis=1)
    np.testing.assert_allclose(y, ag.memory.reward[idx] + 0.6 * best, rtol=1e-6)
    with pytest.raises(ValueError, match=r"discount=0.9 differs from the learner's 0.6"):
        team.run_episode(LineEnv(discount=0.9))
    bare = LineEnv()
    bare.params = object()                   # an environment without Params.discount
    with pytest.raises(ValueError, match="params.discount"):
        train_team(bare, TOY_CONFIG, 1)


def test_returns_are_named_and_the_discounted_one_is_recomputed():
    """``discounted`` is sum_t rho^t r_t of the rewards the environment paid (recorded by a
    wrapper), ``undiscounted`` their plain sum."""
    class Recording(LineEnv):
        def reset(self, seed=None, options=None):
            self.paid = []
            return super().reset(seed, options)

        def step(self, actions):
            out = super().step(actions)
            self.paid.append([out[1][a] for a in self.possible_agents])
            return out
    env = Recording(discount=0.8)
    team = MultiAgentDQN.from_env(env, TOY_CONFIG)
    stats = team.run_episode(env)
    r = np.array(env.paid)
    w = 0.8 ** np.arange(len(r))
    res = team.history()
    np.testing.assert_allclose(res.discounted[0], w @ r, rtol=1e-12)
    np.testing.assert_allclose(res.undiscounted[0], r.sum(axis=0), rtol=1e-12)
    assert stats["discounted"]["uav_1"] == pytest.approx(w @ r[:, 1], rel=1e-12)
    assert res.total_discounted[0] == pytest.approx((w @ r).sum(), rel=1e-12)


def test_v010_checkpoint_loads_with_its_discount(tmp_path):
    """A team checkpoint written by v0.1.0 (tests/data, made with that release: discount 0.8
    inside its config, 3 episodes of the toy environment) loads, keeps training on an
    environment with the same discount, and refuses another discount."""
    path = DATA / "dqn_team_v0.1.0.npz"
    team = MultiAgentDQN.load(path)
    assert team.discount == 0.8 and team.episode == 3
    assert team.config.hidden == (4,) and team.config.seed == 5
    with np.load(path) as z:
        np.testing.assert_array_equal(team.agents["uav_1"].online.params, z["agent1.online"])
        np.testing.assert_array_equal(team.history().undiscounted, z["history.returns"])
    assert team.agents["uav_0"].updates == 12
    with pytest.raises(ValueError, match="differs from the learner's 0.8"):
        team.run_episode(LineEnv(discount=0.9))
    res = train_team(LineEnv(discount=0.8), None, 5, resume_from=path,
                     checkpoint_path=tmp_path / "c.npz")
    assert res.history().undiscounted.shape == (5, 2) and res.agents["uav_0"].updates == 22
    assert MultiAgentDQN.load(tmp_path / "c.npz").discount == 0.8


# ---------------------------------------------------------------------------------------
# training that cannot silently diverge
# ---------------------------------------------------------------------------------------
def test_divergence_error_is_a_floating_point_error():
    assert issubclass(optim.DivergenceError, FloatingPointError)
    assert issubclass(optim.DivergenceError, ArithmeticError)
    assert DivergenceError is optim.DivergenceError


@pytest.mark.parametrize("make", [lambda p: Adam(p, lr=0.1), lambda p: SGD(p, lr=0.1),
                                  lambda p: SGD(p, lr=0.1, momentum=0.5)])
def test_optimizers_stop_on_non_finite_gradient_or_weight(make):
    p = np.ones((2, 3), np.float32)
    opt = make(p)
    g = np.zeros((2, 3), np.float32)
    g[1, 2] = np.inf
    with pytest.raises(DivergenceError, match=r"non-finite gradient in row\(s\) \[1\]"):
        opt.step(g)
    q = np.array([1.0, np.nan], np.float32)
    with pytest.raises(DivergenceError, match="non-finite new parameters"):
        make(q).step(np.ones(2, np.float32))


def test_nan_weights_stop_training_naming_the_learner():
    team = _filled_team()
    team.agents["uav_2"].online.params[3] = np.nan
    with pytest.raises(DivergenceError, match=r"uav_2: the TD loss is nan at update 1"):
        team.update()
    # a non-finite gradient with a finite loss (injected): the optimiser's error, with names
    team = _filled_team()
    team._core.online.grad[...] = 0.0
    orig = team._core.online._backward

    def poisoned(delta, rows=slice(None)):
        orig(delta, rows)
        team._core.online.grad[1, 5] = np.inf
    team._core.online._backward = poisoned
    with pytest.raises(DivergenceError, match=r"non-finite gradient in row\(s\) \[1\].*"
                                              r"'uav_1'"):
        team.update()


def test_overflowing_rewards_stop_training(tmp_path):
    """A reward of 1e38 makes the squared TD error overflow: the trainer raises instead of
    training on, and leaves no checkpoint of the diverged state."""
    class Huge(LineEnv):
        def step(self, actions):
            obs, r, te, tr, inf = super().step(actions)
            return obs, {a: 1e38 for a in r}, te, tr, inf
    ckpt = tmp_path / "c.npz"
    with pytest.raises(ArithmeticError, match="TD loss is inf"):
        train_team(Huge(), TOY_CONFIG, 20, checkpoint_path=ckpt)
    assert not ckpt.exists()


def test_checkpoints_with_non_finite_arrays_are_refused(tmp_path):
    team = _filled_team()
    team.update()
    src = tmp_path / "team.npz"
    team.save(src)
    for key in ("agent1.online", "agent0.opt.v", "agent2.mem.reward"):
        dst = tmp_path / f"{key}.npz"
        with np.load(src, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        meta = json.loads(arrays.pop("meta").tobytes())
        arrays[key] = arrays[key].copy()
        arrays[key].flat[1] = np.inf if key.endswith("v") else np.nan
        atomic_savez(dst, meta, arrays)
        with pytest.raises(ValueError, match=rf"checkpoint '.*{key}.npz': array '{key}' holds "
                                             r"1 non-finite value"):
            MultiAgentDQN.load(dst)
    net = MLP((2, 3), np.random.default_rng(0))
    net.params[0] = np.inf
    net.save(tmp_path / "w.npz")
    with pytest.raises(ValueError, match="array 'params' holds 1 non-finite"):
        MLP.load(tmp_path / "w.npz")


def test_mean_loss_nan_of_episodes_without_updates_is_kept(tmp_path):
    """Episodes before the first update have mean loss NaN: that is not a divergence."""
    cfg = TOY_CONFIG.replace(learning_starts=1000)
    res = train_team(LineEnv(), cfg, 2, checkpoint_path=tmp_path / "c.npz")
    assert np.isnan(res.history().mean_loss).all()
    back = MultiAgentDQN.load(tmp_path / "c.npz")
    assert np.isnan(back.history().mean_loss).all()


def test_learning_rates_are_bounded():
    for bad in (0.0, -1e-3, 1.5, 1e30, np.inf, np.nan):
        with pytest.raises(ValueError, match="lr must"):
            DQNConfig(lr=bad)
        with pytest.raises(ValueError, match="lr"):
            Adam(np.zeros(2, np.float32), lr=bad)
        with pytest.raises(ValueError, match="lr"):
            SGD(np.zeros(2, np.float32), lr=bad)
    assert DQNConfig(lr=1.0).lr == 1.0
    with pytest.raises(ValueError, match=r"lr must be in \[0, 1\] for a step"):
        Adam(np.zeros(2, np.float32)).step(np.zeros(2, np.float32), lr=2.0)


def test_v010_agent_checkpoint_loads_with_its_discount():
    """A DQNAgent file of v0.1.0 (tests/data: discount 0.7 in its config, 5 updates, 6
    exploratory steps) loads with that discount and continues."""
    path = DATA / "dqn_agent_v0.1.0.npz"
    ag = DQNAgent.load(path)
    assert (ag.discount, ag.updates, ag.steps, ag.config.seed) == (0.7, 5, 6, 2)
    with np.load(path) as z:
        np.testing.assert_array_equal(ag.online.params, z["online"])
        np.testing.assert_array_equal(ag.optimizer_arrays()["v"], z["opt.v"])
    assert ag.update() is not None and ag.updates == 6


@settings(max_examples=25)
@given(sizes=st.lists(st.integers(1, 9), min_size=2, max_size=4), n_nets=st.integers(1, 4),
       batch=st.integers(1, 5), shared=st.booleans(), seed=st.integers(0, 2 ** 16))
def test_stacked_pass_matches_per_network_reference(sizes, n_nets, batch, shared, seed):
    """Any layer sizes, number of networks and batch: the stacked forward and backward
    (float64) equal the textbook per-network recomputation (to rounding: 1e-12)."""
    rng = np.random.default_rng(seed)
    nets = MLPStack(sizes, [np.random.default_rng(seed + k) for k in range(n_nets)],
                    dtype=np.float64)
    nets.params[...] += 0.1 * rng.standard_normal(nets.params.shape)
    x = rng.standard_normal((batch, sizes[0]) if shared else (n_nets, batch, sizes[0]))
    c = rng.standard_normal((n_nets, batch, sizes[-1]))
    out = nets.forward(x)
    grad = nets.backward(c)
    for k in range(n_nets):
        acts = _ref_forward(nets.params[k], sizes, x if shared else x[k])
        np.testing.assert_allclose(out[k], acts[-1], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(grad[k], _ref_backward(nets.params[k], sizes, acts, c[k]),
                                   rtol=1e-12, atol=1e-12)
