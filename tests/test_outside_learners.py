"""Outside learners on the env (issue 16, item 1): SuperSuit + Stable-Baselines3 PPO and
sb3-contrib's MaskablePPO train on it and are judged by the project's own greedy evaluation,
the env's truncation reaches SB3 as a truncation, and TorchRL's PettingZooWrapper takes it.

Needs the ``rl`` extra (``pip install torch==2.13.0 && pip install -e ".[rl]"``); skipped
with the reason otherwise.  About 15 s of CPU together.
"""
import math
import warnings

import numpy as np
import pytest

for _name in ("torch", "supersuit", "stable_baselines3", "sb3_contrib"):
    pytest.importorskip(_name, reason=f"{_name} is not installed: the rl extra "
                                      f"(pip install -e '.[rl]') is needed")

# functions, not the module: supersuit's module __getattr__ raises ImportError for
# __wrapped__, which breaks the doctest collection of this file's globals
from supersuit import (agent_indicator_v0, concat_vec_envs_v1,   # noqa: E402
                       pettingzoo_env_to_vec_env_v1)
import torch                                                    # noqa: E402
from sb3_contrib import MaskablePPO                             # noqa: E402
from stable_baselines3 import PPO                               # noqa: E402

import u2dmarkov as um                                          # noqa: E402
from u2dmarkov.game.env import LatticeEnv, parallel_env         # noqa: E402
from u2dmarkov.game.lattice import HOVER                        # noqa: E402
from u2dmarkov.game.policies import evaluate                    # noqa: E402
from u2dmarkov.game.wrappers import SB3Policy, sb3_vec_env      # noqa: E402

P = um.Params(n_uavs=2, n_subchannels=1, cell_radius=60.0)
C = 10
STEPS = 2_000
PPO_ARGS = dict(n_steps=100, batch_size=100, n_epochs=2, seed=0, device="cpu")


@pytest.fixture(autouse=True)
def _one_thread():
    """One torch thread (the machine's cores are shared; results do not depend on it)."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)       # SB3's and SuperSuit's notices
        yield
    torch.set_num_threads(n)


def _check_evaluation(ev, env):
    """The evaluation ran the whole episode on a ``raise`` env (so no move was outside its
    mask: the env would have refused it), every move is available along the trajectory,
    and the utility is finite and in its range ``[0, N sum_c rho^c]``."""
    assert ev.rewards.shape == (env.max_cycles, env.n_uavs)
    for c in range(env.max_cycles):
        idx = env.indices_of(ev.trajectory[c])
        for i, lat in enumerate(env.lattices):
            assert lat.next_index[idx[i], ev.actions[c, i]] >= 0
    top = env.n_uavs * sum(env.params.discount ** c for c in range(env.max_cycles))
    assert math.isfinite(ev.total_utility) and 0.0 <= ev.total_utility <= top


# --------------------------------------------------------------------------- SuperSuit
def test_supersuit_takes_the_env_as_a_parallel_env():
    """Before issue 16 both asserted ``isinstance(env, ParallelEnv)`` and failed."""
    vec = pettingzoo_env_to_vec_env_v1(parallel_env(P, seed=0, max_cycles=C))
    assert vec.num_envs == 2
    ind = agent_indicator_v0(parallel_env(P, seed=0, max_cycles=C))
    obs, _ = ind.reset()
    assert obs["uav_0"].shape == (3 * 2 + 2,)


def test_supersuits_own_sb3_base_loses_truncation_masks_and_seeds():
    """What ``base_class="stable_baselines3"`` gives SB3 (SuperSuit 3.11; u2dmarkov.game.wrappers
    docstring): a done with no ``TimeLimit.truncated``, no masks, no seed.  If this fails,
    SuperSuit changed and the wrappers' docstring must be revisited."""
    vec = concat_vec_envs_v1(pettingzoo_env_to_vec_env_v1(
        parallel_env(P, seed=0, max_cycles=2)), 1, base_class="stable_baselines3")
    vec.reset()
    vec.step(np.full(2, HOVER))
    obs, rew, dones, infos = vec.step(np.full(2, HOVER))
    assert dones.all() and "terminal_observation" in infos[0]
    assert "TimeLimit.truncated" not in infos[0]
    with pytest.raises(AttributeError):
        vec.has_attr("action_masks")
    with pytest.raises(AttributeError):
        vec.seed(0)


def test_the_adapter_reports_truncation_masks_and_takes_seeds():
    env = parallel_env(P, seed=0, max_cycles=3)
    vec = sb3_vec_env(env, 2)
    assert vec.num_envs == 4 and vec.has_attr("action_masks")
    vec.seed(5)
    obs = vec.reset()
    assert obs.shape == (4, 6)
    assert [v.par_env.seed for v in vec.venv.vec_envs] == [5, 6]   # SuperSuit's copies
    masks = vec.action_masks()
    assert masks.dtype == bool and masks.shape == (4, 27)
    assert np.array_equal(np.stack(vec.env_method("action_masks")), masks)
    ref = LatticeEnv.random(P, seed=0)
    _, infos = ref.reset()
    assert np.array_equal(masks[:2], np.stack([infos[a]["action_mask"] for a in infos]) == 1)
    for t in range(3):
        obs, rew, dones, infos = vec.step(np.full(4, HOVER))
        assert dones.all() == (t == 2)
        assert [i["TimeLimit.truncated"] for i in infos] == [t == 2] * 4
    assert all("terminal_observation" in i for i in infos)
    assert np.array_equal(vec.action_masks(), masks)          # the next episode's start


def test_the_adapter_works_across_supersuits_worker_processes():
    """``num_cpus=2``: SuperSuit's processes return the reset's infos packed; the masks and
    the truncations come through as in one process."""
    env = parallel_env(P, seed=0, max_cycles=2)
    one, two = sb3_vec_env(env, 2), sb3_vec_env(env, 2, num_cpus=2)
    try:
        one.reset()
        two.reset()
        assert np.array_equal(one.action_masks(), two.action_masks())
        for t in range(2):
            _, _, dones, infos = two.step(np.full(4, HOVER))
        assert dones.all() and all(i["TimeLimit.truncated"] for i in infos)
    finally:
        two.close()


def test_ppo_bootstraps_at_the_env_truncation():
    """Through the adapter PPO adds ``gamma V(terminal_observation)`` to the reward of every
    episode's last step, and nowhere else; through SuperSuit's own SB3 base it adds nothing
    (the time limit is taken as terminal)."""
    def stored_and_raw(vec):
        model = PPO("MlpPolicy", vec, n_steps=2 * C, batch_size=2 * C, n_epochs=1, device="cpu")
        raw = []

        from stable_baselines3.common.callbacks import BaseCallback

        class Raw(BaseCallback):
            def _on_step(self):
                raw.append(np.array(self.locals["rewards"]))   # before the bootstrap
                return True
        model.learn(2 * C * vec.num_envs, callback=Raw())
        return model.rollout_buffer.rewards, np.array(raw)

    env = parallel_env(P, seed=0, max_cycles=C, invalid_action="hover")
    stored, raw = stored_and_raw(sb3_vec_env(env))
    last = np.zeros(2 * C, dtype=bool)
    last[C - 1::C] = True
    assert np.all(stored[~last] == raw[~last]) and np.all(stored[last] != raw[last])
    plain = concat_vec_envs_v1(pettingzoo_env_to_vec_env_v1(
        parallel_env(P, seed=0, max_cycles=C, invalid_action="hover")), 1,
        base_class="stable_baselines3")
    stored, raw = stored_and_raw(plain)
    assert np.array_equal(stored, raw)


# --------------------------------------------------------------------------- training
def test_ppo_through_supersuit_trains_and_is_evaluated_greedily():
    """Plain PPO (no masks) on ``invalid_action="hover"`` with the local observation; then
    the project's greedy evaluation (the best available move) on a ``raise`` env."""
    env = parallel_env(P, seed=0, max_cycles=C, invalid_action="hover", observation="local")
    model = PPO("MlpPolicy", sb3_vec_env(env), **PPO_ARGS)
    model.learn(STEPS)
    assert model.num_timesteps >= STEPS
    judge = parallel_env(P, seed=0, max_cycles=C, observation="local")
    _check_evaluation(evaluate(judge, SB3Policy(model)), judge)
    raw = evaluate(parallel_env(P, seed=0, max_cycles=C, observation="local",
                                invalid_action="hover"), SB3Policy(model, masked=False))
    assert math.isfinite(raw.total_utility)


def test_maskable_ppo_trains_on_the_masks_and_is_evaluated_greedily():
    """MaskablePPO on a ``raise`` env: every sampled move must be inside its mask (the env
    refuses any other), so the masks reach it through SuperSuit and the adapter."""
    env = parallel_env(P, seed=0, max_cycles=C)
    model = MaskablePPO("MlpPolicy", sb3_vec_env(env), **PPO_ARGS)
    model.learn(STEPS)
    assert model.num_timesteps >= STEPS
    judge = parallel_env(P, seed=0, max_cycles=C)
    ev = evaluate(judge, SB3Policy(model))
    _check_evaluation(ev, judge)
    obs, infos = judge.reset()
    x = np.stack([obs[a] for a in judge.agents])
    masks = np.stack([infos[a]["action_mask"] for a in judge.agents]).astype(bool)
    own, _ = model.predict(x, action_masks=masks, deterministic=True)
    assert own.tolist() == list(SB3Policy(model)(obs, infos).values())


def test_sb3_policy_refuses_what_is_not_a_model():
    with pytest.raises(TypeError, match="Stable-Baselines3 model"):
        SB3Policy(object())
    with pytest.raises(TypeError, match="pettingzoo.ParallelEnv"):
        sb3_vec_env(object())
    with pytest.raises(ValueError, match="num_vec_envs must be an integer >= 1"):
        sb3_vec_env(parallel_env(P), 0)


# --------------------------------------------------------------------------- TorchRL
def test_torchrl_pettingzoo_wrapper_takes_the_env():
    """Before issue 16: ``TypeError: env is not of type expected``.  The masks become the
    action spec's mask, so random rollouts stay inside them on a ``raise`` env."""
    pytest.importorskip("torchrl", reason="torchrl is not installed (the rl extra)")
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper
    from torchrl.envs.utils import check_env_specs

    env = PettingZooWrapper(env=parallel_env(P, seed=0, max_cycles=3, observation="local"),
                            use_mask=True, categorical_actions=True)
    assert env.group_map == {"uav": ["uav_0", "uav_1"]}
    check_env_specs(env)
    td = env.rollout(7, break_when_any_done=False)
    assert td["uav", "observation"].shape == (7, 2, 12)
    assert td["next", "uav", "truncated"][2].all() and not td["next", "uav", "terminated"].any()


def test_ppo_and_maskable_ppo_run_as_sweep_algos_and_repeat(tmp_path):
    """``ppo`` and ``maskable-ppo`` in a sweep spec: a row and a curve each, judged by the
    greedy evaluation, and the same row again from the same spec on this machine (D43);
    the curve ends with the row's utility."""
    import csv

    from u2dmarkov.runs.execute import run_sweep
    from u2dmarkov.runs.spec import CONTEXT_COLUMNS, SweepSpec

    spec = SweepSpec.from_dict({"algos": ["ppo", "maskable-ppo", "hover"], "seeds": 1,
                                "topology_seeds": [0], "budget": 40, "max_cycles": 10,
                                "eval_every": 2,
                                "params": {"n_uavs": 2, "n_subchannels": 1,
                                           "cell_radius": 60.0}})
    rows = {}
    for name in ("a", "b"):
        run_sweep(spec, tmp_path / name)
        with open(tmp_path / name / "runs.csv", newline="") as fh:
            rows[name] = {r["key"]: {k: v for k, v in r.items() if k not in CONTEXT_COLUMNS}
                          for r in csv.DictReader(fh)}
    assert set(rows["a"]) == {"ppo-t0-s0", "maskable-ppo-t0-s0", "hover-t0"}
    assert rows["a"] == rows["b"]
    for key in ("ppo-t0-s0", "maskable-ppo-t0-s0"):
        r = rows["a"][key]
        assert r["status"] == "ok" and 0.0 <= float(r["total_utility"]) <= 2 * 10
        with open(tmp_path / "a" / "runs" / key / "curve.csv", newline="") as fh:
            curve = list(csv.DictReader(fh))
        assert [int(c["episode"]) for c in curve] == [1, 2, 3, 4]
        assert float(curve[-1]["greedy_total"]) == float(r["total_utility"])
        assert math.isnan(float(curve[0]["greedy_total"] or "nan"))
