"""Tests of the lattice MDP (u2dmarkov.game.env): API conformance, determinism, masks, rewards."""
import itertools
import warnings

import numpy as np
import pytest

import u2dmarkov as um
from u2dmarkov.game.env import DEFAULT_MAX_CYCLES, LatticeEnv
from u2dmarkov.game.lattice import ACTIONS, BOUNDARY_TOL, HOVER, N_ACTIONS
from u2dmarkov.model.topology import make_topology, random_topology

#: The cache must reproduce cycle.cycle: the same floating-point expressions are evaluated,
#: so agreement is expected to the last bits; 1e-12 leaves room for a different summation
#: order inside a vectorised kernel and nothing else.
REWARD_TOL = 1e-12

P_SMALL = um.Params(n_uavs=3, n_subchannels=1, cell_radius=100.0)
C_SMALL = 6


@pytest.fixture(scope="module")
def env():
    return LatticeEnv.random(P_SMALL, seed=7, max_cycles=C_SMALL)


def _random_actions(env, infos, rng):
    return {a: int(rng.choice(np.flatnonzero(infos[a]["action_mask"]))) for a in env.agents}


def _play(env, seed, rng_seed):
    rng = np.random.default_rng(rng_seed)
    obs, infos = env.reset(seed=seed)
    out = [(obs, infos)]
    while env.agents:
        step = env.step(_random_actions(env, infos, rng))
        obs, infos = step[0], step[4]
        out.append(step)
    return out


# ----------------------------------------------------------------------------- conformance
def test_parallel_api_conformance(env):
    """Modelled on PettingZoo's parallel_api_test: keys, types, masks, truncation, end."""
    assert env.possible_agents == [f"uav_{i}" for i in range(P_SMALL.n_uavs)]
    assert env.agents == [] or set(env.agents) <= set(env.possible_agents)
    rng = np.random.default_rng(0)
    obs, infos = env.reset(seed=0)
    assert env.agents == env.possible_agents
    assert set(obs) == set(infos) == set(env.agents)
    for cyc in range(C_SMALL):
        for a in env.agents:
            o = obs[a]
            assert o.dtype == np.float32 and o.shape == (env.observation_size,)
            assert np.all(np.abs(o) <= 1.0)
            m = infos[a]["action_mask"]
            assert m.dtype == np.int8 and m.shape == (N_ACTIONS,) and m[HOVER] == 1
            assert set(np.unique(m)) <= {0, 1}
        live = list(env.agents)
        obs, rew, term, trunc, infos = env.step(_random_actions(env, infos, rng))
        for d in (obs, rew, term, trunc, infos):
            assert set(d) == set(live)
        for a in live:
            assert isinstance(rew[a], float) and 0.0 <= rew[a] <= 1.0
            assert term[a] is False
            assert trunc[a] is (cyc == C_SMALL - 1)
            assert infos[a]["action_mask"].dtype == np.int8   # also at the truncation
    assert env.agents == []
    with pytest.raises(ValueError, match="after the episode ended"):
        env.step({a: HOVER for a in env.possible_agents})
    obs, infos = env.reset()
    assert env.agents == env.possible_agents and env.cycle_index == 0


def test_default_episode_length():
    e = LatticeEnv(random_topology(um.Params(n_uavs=2), np.random.default_rng(0)),
                   um.Params(n_uavs=2))
    assert e.max_cycles == DEFAULT_MAX_CYCLES == 30


def test_observation_normalisation(env):
    obs, infos = env.reset()
    p = P_SMALL
    pos = np.stack([infos[a]["position"] for a in env.possible_agents])
    expect = np.column_stack([pos[:, 0] / p.cell_radius, pos[:, 1] / p.cell_radius,
                              (pos[:, 2] - 100.0) / 50.0]).ravel()
    np.testing.assert_allclose(obs["uav_0"], expect, rtol=1e-6)
    assert all(np.array_equal(obs[a], obs["uav_0"]) for a in env.possible_agents)


# ----------------------------------------------------------------------------- determinism
def test_same_seed_same_trajectory(env):
    a = _play(env, seed=3, rng_seed=11)
    b = _play(env, seed=3, rng_seed=11)
    for sa, sb in zip(a, b):
        for da, db in zip(sa, sb):
            for k in da:
                va, vb = da[k], db[k]
                if isinstance(va, dict):
                    assert va["index"] == vb["index"]
                    assert np.array_equal(va["action_mask"], vb["action_mask"])
                else:
                    assert np.array_equal(va, vb)


def test_reset_seed_keeps_topology():
    e = LatticeEnv.random(P_SMALL, seed=1, max_cycles=2)
    dev = e.topology.devices.copy()
    for s in (0, 1, 12345):
        obs, infos = e.reset(seed=s)
        assert np.array_equal(e.topology.devices, dev)
        assert np.array_equal(e.positions(), e.topology.starts)
    other = random_topology(P_SMALL, np.random.default_rng(99))
    e.reset(options={"topology": other})
    assert np.array_equal(e.topology.devices, other.devices)
    assert np.array_equal(e.positions(), other.starts)
    e.reset(options={"topolgy": other, "options": 1})       # unknown keys: ignored
    assert np.array_equal(e.topology.devices, other.devices)
    with pytest.raises(TypeError, match="options must be a dict"):
        e.reset(options=[("topology", other)])
    with pytest.raises(ValueError, match="seed"):
        e.reset(seed=-1)
    with pytest.raises(TypeError, match="seed"):
        e.reset(seed=1.5)
    with pytest.raises(TypeError, match="topology must be"):
        e.reset(options={"topology": other.devices})


# ----------------------------------------------------------------------------- masks
def test_lattice_and_masks_match_constraints(env):
    p = P_SMALL
    for i, lat in enumerate(env.lattices):
        origin = env.topology.starts[i]
        # every integer offset in a generous box, tested with the stated rule
        box = int(2 * p.cell_radius / p.delta) + 2
        ks = np.array(list(itertools.product(range(-box, box + 1), range(-box, box + 1),
                                             range(-4, 5))))
        pts = origin + ks * p.delta
        ok = ((np.sqrt(pts[:, 0] ** 2 + pts[:, 1] ** 2) <= p.cell_radius + BOUNDARY_TOL)
              & (pts[:, 2] >= p.h_min - BOUNDARY_TOL) & (pts[:, 2] <= p.h_max + BOUNDARY_TOL))
        assert {tuple(k) for k in ks[ok]} == {tuple(k) for k in lat.offsets}
        assert lat.index_of(origin) == lat.start_index
        # masks: destination offset is a lattice point; next_index points at it
        offs = {tuple(k): j for j, k in enumerate(lat.offsets)}
        for j in range(0, lat.n_points, 7):
            for a in range(N_ACTIONS):
                dest = tuple(lat.offsets[j] + ACTIONS[a])
                assert (lat.next_index[j, a] >= 0) == (dest in offs)
                if dest in offs:
                    assert lat.next_index[j, a] == offs[dest]
        assert set(np.unique(lat.points[:, 2])) == {50.0, 75.0, 100.0, 125.0, 150.0}


def test_action_order():
    assert ACTIONS.shape == (27, 3)
    assert ACTIONS[HOVER].tolist() == [0, 0, 0]
    for a, (dx, dy, dz) in enumerate(ACTIONS.tolist()):
        assert a == 9 * (dx + 1) + 3 * (dy + 1) + (dz + 1)


# ----------------------------------------------------------------------------- rewards
def test_rewards_equal_cycle_after_many_steps():
    """Random episodes revisit positions, so later steps are cache hits; every reward must
    still be cycle.cycle's at those positions."""
    e = LatticeEnv.random(P_SMALL, seed=7, max_cycles=C_SMALL)
    top = e.topology
    rng = np.random.default_rng(5)
    worst = 0.0
    for episode in range(4):
        obs, infos = e.reset(seed=episode)
        while e.agents:
            start = e.positions()
            acts = _random_actions(e, infos, rng) if episode % 2 == 0 else \
                {a: HOVER if rng.random() < 0.5 else
                 int(rng.choice(np.flatnonzero(infos[a]["action_mask"]))) for a in e.agents}
            obs, rew, _, _, infos = e.step(acts)
            ref = um.cycle(start, e.positions(), top.devices, top.targets, P_SMALL).reward
            got = np.array([rew[a] for a in e.possible_agents])
            worst = max(worst, float(np.max(np.abs(got - ref))))
            # positions are origin + k * delta, so differences carry rounding of ~1e-14 m
            np.testing.assert_allclose(
                e.positions() - start,
                np.array([ACTIONS[acts[a]] for a in e.possible_agents]) * P_SMALL.delta,
                rtol=0, atol=BOUNDARY_TOL)
    assert worst <= REWARD_TOL
    info = e.cache_info()
    assert info["move_hits"] > 0 and info["entries_filled"] > 0


def test_helpers_match_chain(env):
    env.reset()
    lat = [env.lattice(i) for i in range(env.n_uavs)]
    start = env.topology.starts
    end = np.stack([l.points[l.next_index[l.start_index, 0]] for l in lat])  # (-1,-1,-1) move
    ref = um.cycle(start, end, env.topology.devices, env.topology.targets, P_SMALL)
    np.testing.assert_allclose(env.cycle_reward(start, end), ref.reward, rtol=0, atol=REWARD_TOL)
    traj = np.stack([start, end, end])
    r = env.trajectory_rewards(traj)
    np.testing.assert_allclose(r[0], ref.reward, atol=REWARD_TOL)
    expect = sum(um.utility(r[:, i], P_SMALL.discount) for i in range(env.n_uavs))
    assert env.total_utility(traj) == pytest.approx(expect, abs=1e-15)
    lp = env.link_probabilities(1, end[1])
    dev = env.topology.devices[1]
    assert float(lp.p_u) == pytest.approx(float(um.stp_u2d(end[1], dev, P_SMALL)), abs=1e-15)
    assert float(lp.p_ts) == pytest.approx(float(um.stp_total(end[1], dev, P_SMALL)), abs=1e-15)
    assert float(lp.mode_u + lp.mode_c) == pytest.approx(float(lp.p_ts), abs=1e-12)
    with pytest.raises(ValueError, match="not a point"):
        env.cycle_reward(start + 1.0, end)
    with pytest.raises(ValueError, match="one lattice move"):
        env.cycle_reward(start, start + [[0.0, 0.0, 50.0]] * 3)   # two steps up


def test_given_topology():
    top = make_topology([[-350, -150, 0], [200, 100, 0]], [[50, -200, 0], [0, 0, 0]],
                        um.Params(n_uavs=2))
    e = LatticeEnv(top, um.Params(n_uavs=2), max_cycles=2)
    obs, infos = e.reset()
    assert infos["uav_0"]["position"].tolist() == [-350.0, -150.0, 100.0]
    with pytest.raises(ValueError, match="n_uavs"):
        LatticeEnv(top, um.Params(n_uavs=3))


# ----------------------------------------------------------------------------- bad input
def test_invalid_actions_raise():
    e = LatticeEnv.from_positions([[0, 0, 0], [490, 0, 0]], [[0, 0, 0], [0, 0, 0]],
                                  um.Params(n_uavs=2), max_cycles=3)
    with pytest.raises(ValueError, match="before reset"):
        e.step({"uav_0": HOVER, "uav_1": HOVER})
    obs, infos = e.reset()
    outward = 9 * 2 + 3 * 1 + 1          # (+1, 0, 0): UAV 1 at x = 490 leaves the disc
    assert not infos["uav_1"]["action_mask"][outward]
    with pytest.raises(ValueError, match="uav_1.*not available"):
        e.step({"uav_0": HOVER, "uav_1": outward})
    with pytest.raises(ValueError, match="unknown agent"):
        e.step({"uav_0": HOVER, "uav_1": HOVER, "uav_7": HOVER})
    with pytest.raises(ValueError, match="missing action.*uav_1"):
        e.step({"uav_0": HOVER})
    for bad in (27, -1):
        with pytest.raises(ValueError, match="uav_0"):
            e.step({"uav_0": bad, "uav_1": HOVER})
    for bad in (1.5, 13.0, True, np.bool_(True), "3", None, np.array([HOVER])):
        with pytest.raises(TypeError, match="action of agent 'uav_0' must be an integer"):
            e.step({"uav_0": bad, "uav_1": HOVER})
    with pytest.raises(TypeError, match="dict"):
        e.step([HOVER, HOVER])
    assert e.cycle_index == 0            # nothing was applied
    e.step({"uav_0": np.int64(HOVER), "uav_1": HOVER})
    assert e.cycle_index == 1


# ----------------------------------------------------------------------- issue 9, item 4
def test_move_probabilities_validates_indices_and_actions(env):
    """v0.1.0 cast with ``dtype=int64``: 1.7 became 1 and True became 1, silently."""
    lat = env.lattice(0)
    k = lat.start_index
    pu, pc, ssp = env.move_probabilities(0, [k], [HOVER])
    assert pu.shape == (1, P_SMALL.t_trans) and ssp.shape == (1,)
    for bad in ([1.7], [True], ["3"]):
        with pytest.raises(TypeError, match="indices must be integers"):
            env.move_probabilities(0, bad, [HOVER])
        with pytest.raises(TypeError, match="actions must be integers"):
            env.move_probabilities(0, [k], bad)
    with pytest.raises(ValueError, match=rf"indices must be indices in \[0, {lat.n_points}\), "
                                         rf"got {lat.n_points} at index \(0,\)"):
        env.move_probabilities(0, [lat.n_points], [HOVER])
    with pytest.raises(ValueError, match=r"actions must be indices in \[0, 27\), got -1"):
        env.move_probabilities(0, [k], [-1])
    with pytest.raises(TypeError, match="uav"):
        env.move_probabilities(0.0, [k], [HOVER])
    off = np.flatnonzero(lat.next_index[:, 0] < 0)[0]
    with pytest.raises(ValueError, match=f"action 0 from lattice index {off} is not available"):
        env.move_scores(0, [off], [0])


def test_refuses_a_uav_count_whose_tables_would_not_fit():
    """v0.1.0 allocated them (300 UAVs at the paper's sizes: 2.8 GB) or died trying."""
    from u2dmarkov.game.env import ENV_MAX_TABLE_BYTES
    p = um.Params(n_uavs=300)
    with pytest.raises(ValueError, match=r"per-move tables of N = 300 UAVs would need more "
                                         r"than .* GiB .*ENV_MAX_TABLE_BYTES = 2 GiB"):
        LatticeEnv.random(p, seed=0)
    assert ENV_MAX_TABLE_BYTES == 2 ** 31


def test_refuses_a_lattice_too_fine_to_build():
    with pytest.raises(ValueError, match="LATTICE_MAX_POINTS"):
        LatticeEnv.random(um.Params(n_uavs=1, delta=0.05), seed=0)


@pytest.mark.parametrize("t_sense, t_trans", [(2, 2), (1, 3), (2, 6), (3, 1)])
def test_each_distinct_position_is_evaluated_once(t_sense, t_trans):
    """The fill's matching of positions against an exact rational key: every entry maps
    to a representative at its own position, and representatives are distinct points."""
    from u2dmarkov.game.tables import _distinct_positions
    from u2dmarkov.model.sensing import _positions

    p = um.Params(n_uavs=2, cell_radius=80.0, t_sense=t_sense, t_trans=t_trans)
    e = LatticeEnv.random(p, seed=1)
    uav, idx, act = [], [], []
    for i, lat in enumerate(e.lattices):
        ix, ac = np.nonzero(lat.mask)
        uav.append(np.full(ix.size, i))
        idx.append(ix)
        act.append(ac)
    uav, idx, act = map(np.concatenate, (uav, idx, act))
    starts = np.array([e.lattices[u].points[j] for u, j in zip(uav, idx)])
    ends = np.array([e.lattices[u].points[e.lattices[u].next_index[j, a]]
                     for u, j, a in zip(uav, idx, act)])
    pos = _positions(starts, ends, t_sense + 1, p.t_cycle, p.t_cycle).reshape(-1, 3)
    tabs = e._tables
    g = tabs.base[uav] + idx
    first, inverse = _distinct_positions(uav, tabs.next[g, act], tabs.offsets[g], act,
                                         int(tabs.base[-1]), p)
    who = np.tile(uav, t_trans)
    np.testing.assert_allclose(pos[first][inverse], pos, rtol=0, atol=BOUNDARY_TOL)
    np.testing.assert_array_equal(who[first][inverse], who)
    exact = set()                      # the integer names (uav, T_c k + t a) of all frames
    offs = np.array([e.lattices[u].offsets[j] for u, j in zip(uav, idx)])
    for t in range(t_sense + 1, p.t_cycle + 1):
        key = p.t_cycle * offs + t * ACTIONS[act]
        exact |= {(int(w), *map(int, k)) for w, k in zip(uav, key)}
    assert first.size == len(exact)


# ----------------------------------------------------------------------- issue 10, item 1
def test_pettingzoo_parallel_api_test_passes():
    """PettingZoo's own conformance test, as it is, with its default 1000 cycles (it sets
    ``max_cycles``) and no warning; before issue 10 it failed (no ``unwrapped``, no spaces,
    unknown reset options refused, bool masks)."""
    from pettingzoo.test import parallel_api_test

    e = LatticeEnv.random(P_SMALL, seed=3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # "Live agent was not given ..." and the like
        parallel_api_test(e)
    assert e.max_cycles == 1000
    e.reset()
    for _ in range(1000):
        *_, trunc, infos = e.step({a: HOVER for a in e.agents})
    assert all(trunc.values()) and e.agents == []


def test_pettingzoo_parallel_api_test_at_the_papers_size():
    from pettingzoo.test import parallel_api_test

    e = LatticeEnv.random(um.Params(), seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parallel_api_test(e, num_cycles=40)
    assert e.n_uavs == 10


def test_spaces_contain_what_the_env_returns():
    """Every observation and state lies in its Box (float32, [-1, 1]), every sampled masked
    action is available, and the spaces are one object per agent."""
    e = LatticeEnv.random(P_SMALL, seed=2, max_cycles=25)
    n = 3 * P_SMALL.n_uavs
    for a in e.possible_agents:
        assert e.observation_space(a) is e.observation_space(a)
        assert e.action_space(a) is e.action_space(a)
        box = e.observation_space(a)
        assert box.shape == (n,) and box.dtype == np.float32
        assert np.all(box.low == -1.0) and np.all(box.high == 1.0)
        assert e.action_space(a).n == N_ACTIONS
    assert e.action_space("uav_0") is not e.action_space("uav_1")   # seeded separately
    assert e.state_space.shape == (n,)
    with pytest.raises(ValueError, match="unknown agent"):
        e.action_space("uav_9")
    for a in e.possible_agents:
        e.action_space(a).seed(11)
    obs, infos = e.reset(seed=0)
    while True:
        assert e.state_space.contains(e.state())
        assert np.array_equal(e.state(), obs["uav_0"])
        for a in e.possible_agents:
            assert e.observation_space(a).contains(obs[a])
        if not e.agents:
            break
        acts = {a: e.action_space(a).sample(mask=infos[a]["action_mask"]) for a in e.agents}
        for a, v in acts.items():
            assert infos[a]["action_mask"][v] == 1
        obs, _, _, _, infos = e.step(acts)


def test_observations_at_the_boundary_stay_in_the_box():
    """UAVs driven to the disc's edge and to both altitude limits: still inside the Box."""
    e = LatticeEnv.from_positions([[490, 0, 0], [0, -490, 0]], [[0, 0, 0], [0, 0, 0]],
                                  um.Params(n_uavs=2), max_cycles=12)
    box = e.observation_space("uav_0")
    obs, infos = e.reset()
    def code(dx, dy, dz):
        return 9 * (dx + 1) + 3 * (dy + 1) + (dz + 1)

    prefer = {"uav_0": [code(1, 0, 1), code(1, 0, 0), code(0, 0, 1)],     # out and up
              "uav_1": [code(0, -1, -1), code(0, -1, 0), code(0, 0, -1)]}  # out and down
    while e.agents:
        acts = {a: next((c for c in prefer[a] if infos[a]["action_mask"][c]), HOVER)
                for a in e.agents}
        obs, _, _, _, infos = e.step(acts)
        assert box.contains(obs["uav_0"])
    pos = e.positions()
    assert pos[0, 2] == 150.0 and pos[1, 2] == 50.0
    assert np.hypot(*pos[0, :2]) > 475 and np.hypot(*pos[1, :2]) > 475


def test_unwrapped_render_close_metadata():
    e = LatticeEnv.random(P_SMALL, seed=1, max_cycles=2, render_mode="ansi")
    assert e.unwrapped is e
    assert e.metadata["render_modes"] == ["ansi"] and e.metadata["name"]
    e.reset()
    frame = e.render()
    assert frame.splitlines()[0] == "cycle 0/2" and len(frame.splitlines()) == 4
    x = e.positions()[2]
    assert frame.splitlines()[3] == f"  uav_2: ({x[0]:.1f}, {x[1]:.1f}, {x[2]:.1f}) m"
    assert e.num_agents == e.max_num_agents == 3
    assert LatticeEnv.random(P_SMALL, seed=1).render() is None
    e.close()
    e.step({a: HOVER for a in e.agents})        # close releases nothing the env needs
    with pytest.raises(ValueError, match="render_mode"):
        LatticeEnv.random(P_SMALL, seed=1, render_mode="human")
    with pytest.raises(ValueError, match="max_cycles"):
        e.max_cycles = 0
    with pytest.raises(TypeError, match="max_cycles"):
        e.max_cycles = 2.0


def test_masks_are_read_only_int8_views_of_the_lattice():
    e = LatticeEnv.random(P_SMALL, seed=4, max_cycles=3)
    obs, infos = e.reset()
    for i, a in enumerate(e.possible_agents):
        m = infos[a]["action_mask"]
        lat = e.lattice(i)
        assert np.array_equal(m.astype(bool), lat.mask[infos[a]["index"]])
        with pytest.raises(ValueError, match="read-only"):
            m[HOVER] = 0
    assert np.array_equal(e.action_masks(),
                          np.stack([infos[a]["action_mask"] for a in e.possible_agents]) == 1)


def test_int8_masks_are_checked_by_the_learners_validation():
    """The learners turn int8 masks into bool (u2dmarkov.util.checks.as_mask) and still refuse
    anything but 0/1."""
    from u2dmarkov.util.checks import as_mask

    m = np.zeros(N_ACTIONS, np.int8)
    m[[0, HOVER]] = 1
    out = as_mask(m, N_ACTIONS)
    assert out.dtype == np.bool_ and np.flatnonzero(out).tolist() == [0, HOVER]
    for bad in (2, -1):
        b = m.copy()
        b[5] = bad
        with pytest.raises(ValueError, match="only 0 and 1"):
            as_mask(b, N_ACTIONS)
    with pytest.raises(TypeError, match="boolean or 0/1 integer"):
        as_mask(m.astype(float), N_ACTIONS)


def test_pettingzoo_wrappers_step_the_env():
    """Through PettingZoo's AEC conversion and its order-enforcing and bounds-asserting
    wrappers, and back to parallel: the same rewards as stepping the env directly."""
    from pettingzoo.test import api_test
    from pettingzoo.utils import aec_to_parallel, parallel_to_aec, wrappers

    def wrapped():
        aec = parallel_to_aec(LatticeEnv.random(P_SMALL, seed=5, max_cycles=C_SMALL))
        return wrappers.OrderEnforcingWrapper(wrappers.AssertOutOfBoundsWrapper(aec))

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")         # api_test warns about obs-only style checks
        api_test(wrapped(), num_cycles=50)
    direct = LatticeEnv.random(P_SMALL, seed=5, max_cycles=C_SMALL)
    par = aec_to_parallel(wrapped())
    assert par.unwrapped.metadata["name"] == direct.metadata["name"]
    rng = np.random.default_rng(0)
    obs, infos = par.reset(seed=1)
    d_obs, d_infos = direct.reset(seed=1)
    total = 0.0
    while par.agents:
        acts = {a: int(rng.choice(np.flatnonzero(infos[a]["action_mask"]))) for a in par.agents}
        obs, rew, term, trunc, infos = par.step(acts)
        d_obs, d_rew, _, d_trunc, d_infos = direct.step(acts)
        assert rew == d_rew and trunc == d_trunc
        assert all(np.array_equal(obs[a], d_obs[a]) for a in obs)
        total += sum(rew.values())
    assert total > 0 and direct.agents == []


def test_the_pettingzoo_page_runs_as_written(capsys):
    """docs/pettingzoo.md's example: PettingZoo's test and wrappers on the env."""
    from pathlib import Path

    page = (Path(__file__).resolve().parents[1] / "docs" / "pettingzoo.md").read_text()
    blocks = page.split("```python")[1:]
    assert len(blocks) >= 1                  # the first: PettingZoo's; then the rl extra's
    exec(compile(blocks[0].split("```")[0], "docs/pettingzoo.md", "exec"), {})
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "Passed Parallel API test"
    assert out[1].startswith("AEC episode: 10 cycles, total reward ")
    assert out[2].startswith("hover through both conversions: total reward ")
