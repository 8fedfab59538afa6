"""The env for outside libraries (issue 16, item 1): a ``pettingzoo.ParallelEnv`` subclass, the
``parallel_env`` factory, ``invalid_action`` and ``observation`` (u2dmarkov.game.env,
u2dmarkov.game.observations), and the options through ``random``, ``from_positions``,
``with_subchannels`` and the sweep spec."""
import itertools
import warnings

import numpy as np
import pettingzoo
import pytest
from pettingzoo.test import parallel_api_test

import u2dmarkov as um
from u2dmarkov.game.env import INVALID_ACTIONS, LatticeEnv, parallel_env
from u2dmarkov.game.lattice import ACTIONS, HOVER, N_ACTIONS
from u2dmarkov.game.observations import OBSERVATIONS, observation_size

P = um.Params(n_uavs=3, n_subchannels=1, cell_radius=100.0)


# --------------------------------------------------------------------------- the class
def test_the_env_is_a_pettingzoo_parallel_env():
    env = LatticeEnv.random(P, seed=0)
    assert isinstance(env, pettingzoo.ParallelEnv)
    assert env.unwrapped is env and env.max_num_agents == 3
    assert str(env) == "u2dmarkov_lattice_v0"
    env.reset()
    assert env.num_agents == 3
    assert env.observation_spaces["uav_1"] is env.observation_space("uav_1")
    assert env.action_spaces["uav_1"] is env.action_space("uav_1")


def test_parallel_env_factory_builds_the_env_of_random_and_of_a_topology():
    env = parallel_env(P, seed=4, max_cycles=7, invalid_action="hover", observation="local")
    ref = LatticeEnv.random(P, seed=4)
    assert isinstance(env, LatticeEnv) and env.max_cycles == 7
    assert np.array_equal(env.topology.devices, ref.topology.devices)
    assert (env.invalid_action, env.observation_kind) == ("hover", "local")
    same = parallel_env(P, topology=ref.topology)
    assert same.topology is ref.topology and same.build_kwargs == ref.build_kwargs
    assert parallel_env().n_uavs == um.Params().n_uavs           # defaults: Table III
    assert ref.build_kwargs == {"max_cycles": 30, "method": "exact", "render_mode": None,
                                "invalid_action": "raise", "observation": "joint"}


@pytest.mark.parametrize("invalid_action, observation",
                         list(itertools.product(INVALID_ACTIONS, OBSERVATIONS)))
def test_pettingzoo_parallel_api_test_passes_with_every_option(invalid_action, observation):
    env = LatticeEnv.random(P, seed=3, invalid_action=invalid_action, observation=observation)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parallel_api_test(env, num_cycles=60)
    obs, infos = env.reset(seed=0)           # and each observation lies in its space
    assert set(obs) == set(env.possible_agents)
    assert all(env.observation_space(a).contains(obs[a]) for a in obs)


@pytest.mark.parametrize("kwargs, match", [
    ({"invalid_action": "ignore"}, r"invalid_action must be one of \('raise', 'hover'\), "
                                   r"got 'ignore'"),
    ({"invalid_action": True}, r"invalid_action must be one of .* got True"),
    ({"observation": "global"}, r"observation must be one of \('joint', 'local'\), "
                                r"got 'global'"),
    ({"observation": None}, r"observation must be one of .* got None"),
])
def test_bad_option_values_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LatticeEnv.random(P, seed=0, **kwargs)
    with pytest.raises(ValueError, match=match):
        LatticeEnv.from_positions([[0, 0, 0]] * 3, [[10, 0, 0]] * 3, P, **kwargs)
    with pytest.raises(ValueError, match=match):
        parallel_env(P, **kwargs)


# --------------------------------------------------------------------------- invalid_action
def _edge_env(invalid_action):
    """An env whose UAV 0 starts on the cell's edge: moving outwards is unavailable."""
    p = um.Params(n_uavs=2, n_subchannels=1, cell_radius=100.0)
    return LatticeEnv.from_positions([[100, 0, 0], [0, 0, 0]], [[0, 0, 0], [50, 0, 0]], p,
                                     max_cycles=3, invalid_action=invalid_action)


def test_an_unavailable_move_becomes_hover_and_the_info_says_so():
    out = ACTIONS.tolist().index([1, 0, 0])           # outwards from x = R
    east = ACTIONS.tolist().index([0, 1, 0])
    env = _edge_env("hover")
    obs, infos = env.reset()
    assert infos["uav_0"]["action_mask"][out] == 0
    assert all(info["invalid_action"] is False for info in infos.values())
    ref = _edge_env("raise")
    ref.reset()
    obs, rew, term, trunc, infos = env.step({"uav_0": out, "uav_1": east})
    r_obs, r_rew, *_, r_infos = ref.step({"uav_0": HOVER, "uav_1": east})
    assert rew == r_rew                                  # the hover's reward, bit for bit
    assert all(np.array_equal(obs[a], r_obs[a]) for a in obs)
    assert np.array_equal(env.positions(), ref.positions())
    assert infos["uav_0"]["invalid_action"] is True and infos["uav_1"]["invalid_action"] is False
    assert r_infos["uav_0"]["invalid_action"] is False
    obs, rew, *_, infos = env.step({"uav_0": HOVER, "uav_1": HOVER})
    assert infos["uav_0"]["invalid_action"] is False    # every step says it, True or False


def test_raise_keeps_refusing_an_unavailable_move_and_both_refuse_what_is_not_a_move():
    out = ACTIONS.tolist().index([1, 0, 0])
    env = _edge_env("raise")
    env.reset()
    with pytest.raises(ValueError, match=f"action {out} .* is not available"):
        env.step({"uav_0": out, "uav_1": HOVER})
    hover = _edge_env("hover")
    hover.reset()
    with pytest.raises(ValueError, match=r"must be in \[0, 27\)"):
        hover.step({"uav_0": N_ACTIONS, "uav_1": HOVER})
    with pytest.raises(TypeError, match="must be an integer"):
        hover.step({"uav_0": 13.0, "uav_1": HOVER})


def test_uniform_random_actions_run_whole_episodes_with_hover():
    """What plain PPO does first: uniform actions.  Before issue 16 the first unavailable one
    raised (at once on this topology); now the episode runs and the flags count them."""
    env = LatticeEnv.random(P, seed=0, max_cycles=30, invalid_action="hover")
    rng = np.random.default_rng(0)
    flagged = steps = 0
    for _ in range(3):
        obs, infos = env.reset()
        while env.agents:
            acts = {a: int(rng.integers(N_ACTIONS)) for a in env.agents}
            masks = {a: infos[a]["action_mask"] for a in env.agents}
            obs, rew, term, trunc, infos = env.step(acts)
            for a, v in acts.items():
                assert infos[a]["invalid_action"] is bool(masks[a][v] == 0)
                flagged += infos[a]["invalid_action"]
                steps += 1
    assert steps == 270 and flagged > 0


# --------------------------------------------------------------------------- observation
def test_local_observation_layout_and_space():
    p = um.Params(n_uavs=3, n_subchannels=1, cell_radius=200.0)
    dev = [[0, 0, 0], [100, 0, 0], [0, -50, 0]]
    tgt = [[50, 50, 0], [0, 100, 0], [600, 0, 0]]              # the last outside the disc
    env = LatticeEnv.from_positions(dev, tgt, p, observation="local")
    assert env.observation_size == observation_size("local", 3) == 4 * 3 + 4
    space = env.observation_space("uav_2")
    assert space.shape == (16,) and space.dtype == np.float32
    assert float(space.low.min()) == -1.0 and float(space.high.max()) == 1.0
    assert env.state_space.shape == (9,)
    obs, infos = env.reset()
    x = (env.positions() - [0, 0, 100]) / [200, 200, 50]          # h_mid 100, h_half 50
    for i, a in enumerate(env.possible_agents):
        o = obs[a]
        assert o.dtype == np.float32 and space.contains(o)
        np.testing.assert_array_equal(o[0:3], x[i].astype(np.float32))
        np.testing.assert_array_equal(o[3:5], np.float32(np.array(dev[i][:2]) / 200))
        assert o[7:10].tolist() == [float(j == i) for j in range(3)]
        others = [j for j in range(3) if j != i]
        np.testing.assert_array_equal(o[10:], x[others].ravel().astype(np.float32))
    assert obs["uav_0"][5:7].tolist() == [0.25, 0.25]
    assert obs["uav_2"][5:7].tolist() == [1.0, 0.0]               # drawn onto the edge
    assert len({o.tobytes() for o in obs.values()}) == 3          # the agents differ
    np.testing.assert_array_equal(env.state(), env.observation(env.positions()))


def test_local_observations_follow_the_uavs_and_stay_in_their_space():
    env = LatticeEnv.random(P, seed=1, max_cycles=20, observation="local")
    joint = LatticeEnv.random(P, seed=1, max_cycles=20)
    rng = np.random.default_rng(3)
    obs, infos = env.reset()
    j_obs, _ = joint.reset()
    while env.agents:
        acts = {a: int(rng.choice(np.flatnonzero(infos[a]["action_mask"]))) for a in env.agents}
        obs, rew, *_, infos = env.step(acts)
        j_obs, j_rew, *_ = joint.step(acts)
        assert rew == j_rew                               # the observation changes no reward
        pos = j_obs["uav_0"].reshape(3, 3)
        for i, a in enumerate(env.possible_agents):
            assert env.observation_space(a).contains(obs[a])
            np.testing.assert_array_equal(obs[a][:3], pos[i])


def test_a_single_uav_local_observation_has_no_others():
    env = LatticeEnv.random(um.Params(n_uavs=1), seed=0, observation="local")
    obs, _ = env.reset()
    assert obs["uav_0"].shape == (8,) and obs["uav_0"][7] == 1.0


# --------------------------------------------------------------------------- passed through
def test_options_survive_with_subchannels_and_a_new_topology():
    from u2dmarkov.learn.training import with_subchannels

    env = LatticeEnv.random(P, seed=2, invalid_action="hover", observation="local")
    k2 = with_subchannels(env, 2)
    assert k2.build_kwargs == env.build_kwargs and k2._tables is env._tables
    other = LatticeEnv.random(P, seed=9).topology
    obs, _ = env.reset(options={"topology": other})
    assert obs["uav_0"][3:5].tolist() == (other.devices[0, :2] / 100.0).astype(
        np.float32).tolist()


def test_the_sweep_spec_passes_the_options_to_the_env():
    from u2dmarkov.runs import execute as E, spec as SP

    base = {"algos": ["hover"], "seeds": 1, "topology_seeds": [0], "episodes": 1,
            "max_cycles": 4, "params": {"n_uavs": 2, "n_subchannels": 1}}
    plain = SP.SweepSpec.from_dict(base)
    assert (plain.invalid_action, plain.observation) == ("raise", "joint")
    assert "invalid_action" not in plain.fixed() and "observation" not in plain.to_dict()
    spec = SP.SweepSpec.from_dict({**base, "invalid_action": "hover", "observation": "local"})
    assert spec.fixed()["invalid_action"] == "hover" and spec.fixed()["observation"] == "local"
    assert SP.SweepSpec.from_dict(spec.to_dict()) == spec
    task = spec.runs()[0].task(spec)
    E._worker_envs().clear()
    env = E._worker_env(task)
    assert (env.invalid_action, env.observation_kind) == ("hover", "local")
    assert E._worker_env(plain.runs()[0].task(plain)).observation_kind == "joint"
    row = E.run_task(task)["row"]
    assert row["status"] == "ok" and np.isfinite(row["total_utility"])
    for key, bad in (("invalid_action", "skip"), ("observation", 3)):
        with pytest.raises(ValueError, match=f"spec: {key} must be one of"):
            SP.SweepSpec.from_dict({**base, key: bad})
