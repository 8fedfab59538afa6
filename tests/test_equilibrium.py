"""Tests of the exact multi-UAV references (u2dmarkov.game.equilibrium) and the focal-UAV chain
behind them (focal_success, optimum.reward_table / team_reward_table): against the
full chain (absorption, cycle) and, on lattices small enough, against brute
force over every joint trajectory."""
import itertools

import numpy as np
import pytest
import scipy.optimize
from hypothesis import given, strategies as st

import u2dmarkov as um
from u2dmarkov.markov import focal
from u2dmarkov.markov.focal import focal_success
from u2dmarkov.markov.inner import absorption, allocate
from u2dmarkov.game.env import LatticeEnv
from u2dmarkov.game.lattice import HOVER, N_ACTIONS
from u2dmarkov.game.equilibrium import (RESPONSE_TOL, CooperativeBound, Exploitability,
                                   ResponseDynamics, _dual_table, _dual_usage,
                                   cooperative_ascent, cooperative_upper_bound,
                                   exploitability, iterated_best_response)
from u2dmarkov.game.optimum import (backward_induction, reward_table, solve_uav,
                               team_reward_table)
from u2dmarkov.game.policies import Evaluation, evaluate, hover_policy, to_target_policy

#: focal_success and inner.absorption sum the same products in a different order (and the
#: interpolation adds at most 2^T_t terms); 1e-13 is ~500 ulps of a probability.
CHAIN_TOL = 1e-13
#: Brute force and backward induction add the same C rewards in different orders, the
#: rewards from tables equal to the chain within CHAIN_TOL.
SUM_TOL = 1e-12

# tiny lattices (one altitude level, a 40 m or 30 m cell: 4-11 points a UAV) on which every
# joint trajectory can be enumerated
P2 = um.Params(n_uavs=2, n_subchannels=1, cell_radius=40.0, h_min=90.0, h_max=110.0)
P3 = um.Params(n_uavs=3, n_subchannels=1, cell_radius=30.0, h_min=90.0, h_max=110.0)
C_TINY = 3
#: Three UAVs in a 40 m cell over 2 cycles, topology 10: the ascent stops strictly below the
#: cooperative optimum (3.09305 < 3.09407) and the upper bound is strictly above it
#: (3.09493): every inequality of the bracket is tested with room on both sides.
P3_GAP, SEED_GAP, C_GAP = P3.replace(cell_radius=40.0), 10, 2


# ----------------------------------------------------------------------------- brute force
def _sequences(lat, n_cycles):
    """Every path of ``n_cycles`` available moves from the start: lattice indices
    ``(S, n_cycles + 1)`` and actions ``(S, n_cycles)``."""
    paths, acts = [np.array([[lat.start_index]])], [np.zeros((1, 0), dtype=np.int64)]
    p, a = paths[0], acts[0]
    for _ in range(n_cycles):
        nxt = lat.next_index[p[:, -1]]                  # (S, 27)
        s, m = np.nonzero(nxt >= 0)
        p = np.concatenate([p[s], nxt[s, m][:, None]], axis=1)
        a = np.concatenate([a[s], m[:, None]], axis=1)
    return p, a


def _joint_rewards(env, pos_start, pos_end):
    """``cycle.cycle`` rewards ``(M, N)`` of M joint moves ``(M, N, 3)`` (the independent
    reference: no env cache, no focal kernel)."""
    top = env.topology
    return um.cycle(pos_start, pos_end, top.devices, top.targets, env.params).reward


def _brute_totals(env, n_cycles, fixed=None, uav=None):
    """Utilities ``(J, N)`` of every joint trajectory over ``n_cycles`` cycles, and the
    trajectories' lattice indices ``(J, C + 1, N)``.  With ``fixed`` (indices ``(C + 1,
    N)``) and ``uav``: only UAV ``uav`` varies, the others follow ``fixed`` (``uav=None``:
    the one joint trajectory ``fixed``)."""
    n = env.n_uavs
    per = []
    for j in range(n):
        if fixed is not None and j != uav:
            per.append(fixed[None, :, j])
        else:
            per.append(_sequences(env.lattice(j), n_cycles)[0])
    counts = [len(x) for x in per]
    grid = np.stack(np.meshgrid(*[np.arange(c) for c in counts], indexing="ij"),
                    axis=-1).reshape(-1, n)
    idx = np.stack([per[j][grid[:, j]] for j in range(n)], axis=-1)     # (J, C + 1, N)
    rho = env.params.discount
    util = np.zeros((len(idx), n))
    for c in range(n_cycles):
        moves, inv = np.unique(idx[:, c:c + 2, :].reshape(len(idx), -1), axis=0,
                               return_inverse=True)
        moves = moves.reshape(-1, 2, n)
        start = np.stack([env.lattice(j).points[moves[:, 0, j]] for j in range(n)], axis=1)
        end = np.stack([env.lattice(j).points[moves[:, 1, j]] for j in range(n)], axis=1)
        util += rho ** c * _joint_rewards(env, start, end)[inv.ravel()]
    return util, idx


def _indices(env, trajectory):
    return np.stack([env.indices_of(x) for x in trajectory])


def _random_trajectory(env, rng, n_cycles):
    """A joint trajectory of uniformly random available moves."""
    idx = [np.array([lat.start_index for lat in env.lattices])]
    for _ in range(n_cycles):
        nxt = []
        for j, lat in enumerate(env.lattices):
            opts = lat.next_index[idx[-1][j]]
            nxt.append(rng.choice(opts[opts >= 0]))
        idx.append(np.array(nxt))
    idx = np.array(idx)
    return np.stack([env.lattice(j).points[idx[:, j]] for j in range(env.n_uavs)], axis=1)


@pytest.fixture(scope="module", params=[(P2, 0, C_TINY), (P2, 3, C_TINY), (P3, 1, C_TINY),
                                        (P3_GAP, SEED_GAP, C_GAP)],
                ids=["N2-seed0", "N2-seed3", "N3-seed1", "N3-gap"])
def tiny(request):
    p, seed, c_len = request.param
    env = LatticeEnv.random(p, seed=seed, max_cycles=c_len)
    util, idx = _brute_totals(env, c_len)
    return env, util, idx


# ----------------------------------------------------------------------------- focal chain
@st.composite
def _chain_case(draw):
    n = draw(st.integers(1, 6))
    t = draw(st.integers(1, 3))
    k = draw(st.integers(1, 4))
    levels = draw(st.booleans())           # coarse values force ties in the ranking
    prob = st.sampled_from([0.0, 0.25, 0.5, 0.75, 1.0]) if levels else \
        st.floats(0.0, 1.0, allow_nan=False)
    m = t * (n + 4)
    p = np.array(draw(st.lists(prob, min_size=m, max_size=m))).reshape(t, n + 4)
    split = np.array(draw(st.lists(st.floats(0, 1), min_size=m, max_size=m))).reshape(
        t, n + 4)
    w = np.array(draw(st.lists(st.floats(0, 2), min_size=n, max_size=n)))
    focal = draw(st.integers(0, n - 1))
    return n, t, k, p * split, p * (1 - split), w, focal


@given(_chain_case())
def test_focal_success_equals_chain(case):
    """Each alternative's success and the others' weighted success equal the full chain
    with the focal column replaced (ties in the ranking included)."""
    n, t, k, pu_all, pc_all, w, focal = case
    pu, pc = pu_all[:, :n], pc_all[:, :n]
    fu, fc = pu_all[:, n:].T.copy(), pc_all[:, n:].T.copy()        # 4 alternatives
    fu[0], fc[0] = pu[:, focal], pc[:, focal]                      # incl. a tie with itself
    s, o = focal_success(fu, fc, pu, pc, k, focal, weights=w)
    assert s.shape == o.shape == (4,)
    for b in range(4):
        tu, tc = pu.copy(), pc.copy()
        tu[:, focal], tc[:, focal] = fu[b], fc[b]
        ref = absorption(tu, tc, k).success
        assert abs(s[b] - ref[focal]) <= CHAIN_TOL
        others = np.arange(n) != focal
        assert abs(o[b] - w[others] @ ref[others]) <= CHAIN_TOL
        assert 0.0 <= s[b] <= 1.0


@given(_chain_case())
def test_focal_success_with_ranking_scores(case):
    """With explicit ranking scores (as the env passes: -(outage)) the same holds, and
    only the order of the scores matters."""
    n, t, k, pu_all, pc_all, w, focal = case
    pu, pc = pu_all[:, :n], pc_all[:, :n]
    fu, fc = pu_all[:, n:].T.copy(), pc_all[:, n:].T.copy()
    rng = np.random.default_rng(n * 100 + t * 10 + k)
    sc_team = rng.integers(0, 3, size=(t, n)).astype(float)        # many ties
    sc_focal = rng.integers(0, 3, size=(4, t)).astype(float)
    s, o = focal_success(fu, fc, pu, pc, k, focal, sc_focal, sc_team, weights=w)
    s2, o2 = focal_success(fu, fc, pu, pc, k, focal, 10 * sc_focal - 3, 10 * sc_team - 3,
                           weights=w)
    np.testing.assert_array_equal(s, s2)
    for b in range(4):
        tu, tc, ts = pu.copy(), pc.copy(), sc_team.copy()
        tu[:, focal], tc[:, focal], ts[:, focal] = fu[b], fc[b], sc_focal[b]
        ref = absorption(tu, tc, k, scores=ts).success
        assert abs(s[b] - ref[focal]) <= CHAIN_TOL
        others = np.arange(n) != focal
        assert abs(o[b] - w[others] @ ref[others]) <= CHAIN_TOL


def test_focal_success_matches_focal_absorption_and_matrix():
    """Against the other two references on one fixed case (N = 4, K = 2, T_t = 3)."""
    rng = np.random.default_rng(7)
    p = rng.random((3, 4)) * 0.9
    pu, pc = 0.6 * p, 0.4 * p
    fu, fc = 0.7 * rng.random((50, 3)), 0.3 * rng.random((50, 3))
    s, _ = focal_success(fu, fc, pu, pc, 2, 1)
    u, c = um.focal_absorption(fu, fc, pu, pc, 2, 1)
    np.testing.assert_allclose(s, u + c, rtol=0, atol=CHAIN_TOL)
    tu, tc = pu.copy(), pc.copy()
    tu[:, 1], tc[:, 1] = fu[3], fc[3]
    assert abs(s[3] - absorption(tu, tc, 2, algorithm="matrix").success[1]) <= CHAIN_TOL


def test_focal_success_edge_cases():
    # no alternatives; one UAV (served every frame); K >= N (no competition)
    s, o = focal_success(np.zeros((0, 2)), np.zeros((0, 2)), np.full((2, 3), 0.2),
                         np.full((2, 3), 0.1), 1, 0)
    assert s.shape == o.shape == (0,)
    s, o = focal_success([[0.5, 0.2]], [[0.1, 0.3]], [[0.0], [0.0]], [[0.0], [0.0]], 1, 0)
    assert s[0] == pytest.approx(1 - 0.4 * 0.5, abs=CHAIN_TOL) and o[0] == 0.0
    s, o = focal_success([[0.5]], [[0.1]], [[0.9, 0.9, 0.9]], [[0.1, 0.1, 0.1]], 3, 2)
    assert s[0] == pytest.approx(0.6, abs=CHAIN_TOL) and o[0] == pytest.approx(2.0)


def test_focal_success_bad_input():
    ok = dict(pu_focal=[[0.1]], pc_focal=[[0.1]], pu_team=[[0.2, 0.3]],
              pc_team=[[0.2, 0.3]], n_subchannels=1, focal=0)
    with pytest.raises(ValueError, match="focal"):
        focal_success(**{**ok, "focal": 2})
    with pytest.raises(TypeError, match="n_subchannels"):
        focal_success(**{**ok, "n_subchannels": 1.0})
    with pytest.raises(ValueError, match="weights"):
        focal_success(**ok, weights=[1.0, -1.0])
    with pytest.raises(ValueError, match="weights"):
        focal_success(**ok, weights=[1.0])
    with pytest.raises(ValueError, match="pu_focal"):
        focal_success(**{**ok, "pu_focal": [[0.9]], "pc_focal": [[0.9]]})
    with pytest.raises(ValueError, match="T_t"):
        focal_success(**{**ok, "pu_focal": [[0.1, 0.1]], "pc_focal": [[0.1, 0.1]]})
    with pytest.raises(ValueError, match="score_team"):
        focal_success(**ok, score_team=[[np.nan, 0.0]])


def test_focal_success_budget(monkeypatch):
    monkeypatch.setattr(focal, "FOCAL_MAX_EVALS", 1)
    with pytest.raises(ValueError, match="FOCAL_MAX_EVALS"):
        focal_success([[0.1, 0.2]], [[0.1, 0.2]], [[0.2, 0.3]] * 2, [[0.2, 0.3]] * 2, 1, 0)


# ----------------------------------------------------------------------------- tables
@pytest.fixture(scope="module")
def small_env():
    env = LatticeEnv.random(um.Params(n_uavs=4, n_subchannels=2, cell_radius=150.0), seed=3,
                            max_cycles=4)
    env.precompute()
    return env


def _random_moves(env, rng):
    """Random available joint move: start and end lattice indices ``(N,)``."""
    s0, s1 = [], []
    for lat in env.lattices:
        k = int(rng.integers(lat.n_points))
        opts = np.flatnonzero(lat.next_index[k] >= 0)
        s0.append(k)
        s1.append(int(lat.next_index[k, rng.choice(opts)]))
    return np.array(s0), np.array(s1)


@pytest.mark.parametrize("seed", range(4))
def test_reward_tables_equal_cycle_at_random_moves(small_env, seed):
    """Own and team reward tables against cycle.cycle, for random moves of the focal UAV
    with the others' random moves fixed."""
    env, rng = small_env, np.random.default_rng(seed)
    s0, s1 = _random_moves(env, rng)
    for i in range(env.n_uavs):
        own, team = reward_table(env, i, s0, s1), team_reward_table(env, i, s0, s1)
        lat = env.lattice(i)
        assert own.shape == team.shape == (lat.n_points, N_ACTIONS)
        np.testing.assert_array_equal(np.isinf(own), ~lat.mask)
        np.testing.assert_array_equal(np.isinf(team), ~lat.mask)
        pts, acts = np.nonzero(lat.mask)
        pick = rng.choice(len(pts), size=40, replace=False)
        starts = np.repeat(np.stack([env.lattice(j).points[s0[j]]
                                     for j in range(env.n_uavs)])[None], 40, axis=0)
        ends = np.repeat(np.stack([env.lattice(j).points[s1[j]]
                                   for j in range(env.n_uavs)])[None], 40, axis=0)
        starts[:, i] = lat.points[pts[pick]]
        ends[:, i] = lat.points[lat.next_index[pts[pick], acts[pick]]]
        ref = _joint_rewards(env, starts, ends)
        np.testing.assert_allclose(own[pts[pick], acts[pick]], ref[:, i], rtol=0,
                                   atol=CHAIN_TOL)
        np.testing.assert_allclose(team[pts[pick], acts[pick]], ref.sum(axis=1), rtol=0,
                                   atol=CHAIN_TOL)


def test_reward_table_falls_back_beyond_the_budget(small_env, monkeypatch):
    """Over the focal chain's budget the own table comes from focal.focal_absorption (the
    same values); the team table refuses."""
    env = small_env
    s0, s1 = _random_moves(env, np.random.default_rng(11))
    fast = reward_table(env, 1, s0, s1)
    monkeypatch.setattr(focal, "FOCAL_MAX_EVALS", 1)
    slow = reward_table(env, 1, s0, s1)
    np.testing.assert_allclose(slow, fast, rtol=0, atol=CHAIN_TOL)
    with pytest.raises(ValueError, match="FOCAL_MAX_EVALS"):
        team_reward_table(env, 1, s0, s1)


def test_backward_induction_against_enumeration():
    rng = np.random.default_rng(3)
    lat = LatticeEnv.random(P2, seed=0).lattice(0)
    tabs = [np.where(lat.mask, rng.random(lat.mask.shape), -np.inf) for _ in range(3)]
    v, pol = backward_induction(tabs, lat.next_index, 0.8)
    paths, acts = _sequences(lat, 3)
    tot = sum(0.8 ** c * tabs[c][paths[:, c], acts[:, c]] for c in range(3))
    assert v[lat.start_index] == pytest.approx(tot.max(), abs=SUM_TOL)
    assert pol.shape == (3, lat.n_points)
    with pytest.raises(ValueError, match="tables"):
        backward_induction([tabs[0][:, :3]], lat.next_index, 0.8)
    with pytest.raises(ValueError, match="discount"):
        backward_induction(tabs, lat.next_index, 1.5)
    with pytest.raises(ValueError, match="terminal"):
        backward_induction(tabs, lat.next_index, 0.8, terminal=[0.0])


# ----------------------------------------------------------------------------- exploitability
def _brute_best(env, idx, uav):
    """Brute-force best utility of UAV ``uav`` with the others following ``idx``."""
    util, _ = _brute_totals(env, len(idx) - 1, fixed=idx, uav=uav)
    return util[:, uav].max()


def _joint_policies(env):
    rng = np.random.default_rng(5)
    return [evaluate(env, hover_policy(env)), evaluate(env, to_target_policy(env)).trajectory,
            _random_trajectory(env, rng, env.max_cycles),
            _random_trajectory(env, rng, env.max_cycles)]


def test_exploitability_equals_brute_force(tiny):
    env, _, _ = tiny
    for pol in _joint_policies(env):
        ex = exploitability(env, pol)
        tr = pol.trajectory if isinstance(pol, Evaluation) else pol
        idx = _indices(env, tr)
        own = _brute_totals(env, env.max_cycles, fixed=idx)[0]      # everyone fixed
        for i in range(env.n_uavs):
            best = _brute_best(env, idx, i)
            assert ex.best_response_utilities[i] == pytest.approx(best, abs=SUM_TOL)
            assert ex.gains[i] >= 0.0
            # the reported best response earns it, against the others' fixed trajectories
            dev = tr.copy()
            dev[:, i] = ex.best_response_trajectories[i]
            r = env.trajectory_rewards(dev)[:, i]
            assert um.utility(r, env.params.discount) == pytest.approx(
                ex.best_response_utilities[i], abs=SUM_TOL)
        assert ex.exploitability == pytest.approx(ex.gains.sum())
        np.testing.assert_allclose(ex.utilities, own[0], rtol=0, atol=SUM_TOL)
        assert ex.total_utility == pytest.approx(env.total_utility(tr))


def test_exploitability_matches_solve_uav(small_env):
    """The brief's definition: solve_uav(env, i, others=trajectory, horizon=C)."""
    env = small_env
    ev = evaluate(env, to_target_policy(env))
    ex = exploitability(env, ev)
    for i in range(env.n_uavs):
        opt = solve_uav(env, i, ev.trajectory, horizon=env.max_cycles)
        assert ex.best_response_utilities[i] == pytest.approx(max(opt.utility,
                                                                  ev.utilities[i]),
                                                              abs=SUM_TOL)
    assert isinstance(ex, Exploitability) and not ex.gains.flags.writeable


# ----------------------------------------------------------------------------- cooperative
def _alone_optimum(env, i):
    """UAV ``i``'s C-cycle optimum in an env of its own (no competitors)."""
    top = env.topology
    solo = LatticeEnv.from_positions(top.devices[i:i + 1], top.targets[i:i + 1],
                                     env.params.replace(n_uavs=1), max_cycles=env.max_cycles)
    return solve_uav(solo, 0, horizon=env.max_cycles).utility


def test_cooperative_bounds_bracket_the_brute_force_optimum(tiny):
    env, util, idx = tiny
    opt = util.sum(axis=1).max()
    low = cooperative_ascent(env)
    ub = cooperative_upper_bound(env, lower=low.total_utility)
    assert isinstance(ub, CooperativeBound)
    assert low.total_utility <= opt + SUM_TOL
    assert opt <= ub.upper_bound + SUM_TOL
    # the two closed bounds: each UAV alone (competition never helps), K T_t slots a cycle
    alone = sum(_alone_optimum(env, i) for i in range(env.n_uavs))
    assert ub.alone_bound == pytest.approx(alone, abs=SUM_TOL)
    p = env.params
    assert ub.service_bound == pytest.approx(
        p.n_subchannels * p.t_trans * sum(p.discount ** c for c in range(env.max_cycles)))
    assert ub.upper_bound <= min(ub.alone_bound, ub.service_bound) + SUM_TOL
    assert ub.history[0] == pytest.approx(ub.alone_bound)
    assert np.all(ub.history >= opt - SUM_TOL)      # every multiplier gives a valid bound


def test_the_bracket_is_strict_where_it_should_be():
    """On the chosen case the ascent is a local method (below the optimum) and the bound is
    not the optimum: the bracket tests above are not met by equality alone."""
    env = LatticeEnv.random(P3_GAP, seed=SEED_GAP, max_cycles=C_GAP)
    opt = _brute_totals(env, C_GAP)[0].sum(axis=1).max()
    low = cooperative_ascent(env).total_utility
    ub = cooperative_upper_bound(env, lower=low).upper_bound
    assert low < opt - 1e-4 and ub > opt + 1e-4
    assert ub - low < 0.01 * opt                    # and yet tight: within 1 %


def test_ascent_ends_at_a_local_optimum(tiny):
    """No single UAV can raise the total (enumerating all its trajectories)."""
    env, util, _ = tiny
    res = cooperative_ascent(env)
    assert res.converged and res.objective == "team" and res.cycle_period is None
    idx = _indices(env, res.team_trajectory)
    for i in range(env.n_uavs):
        tot = _brute_totals(env, env.max_cycles, fixed=idx, uav=i)[0].sum(axis=1)
        assert tot.max() <= res.total_utility + RESPONSE_TOL
    assert res.total_utility == pytest.approx(env.total_utility(res.team_trajectory))
    assert np.all(np.diff(res.history) >= -SUM_TOL)         # the total never falls


def test_ascent_never_ends_below_its_start(tiny):
    env, _, _ = tiny
    ev = evaluate(env, to_target_policy(env))
    res = cooperative_ascent(env, init=ev)
    assert res.total_utility >= ev.total_utility - SUM_TOL
    np.testing.assert_array_equal(res.trajectories[0], ev.trajectory)


def test_ibr_equilibrium_has_zero_exploitability(tiny):
    env, _, _ = tiny
    res = iterated_best_response(env, max_rounds=30)
    assert isinstance(res, ResponseDynamics) and res.objective == "own"
    assert res.converged and res.cycle_period is None
    idx = _indices(env, res.team_trajectory)
    for i in range(env.n_uavs):           # brute force: nobody gains by deviating alone
        assert _brute_best(env, idx, i) <= res.utilities[i] + RESPONSE_TOL
    assert exploitability(env, res.team_trajectory).exploitability <= \
        env.n_uavs * RESPONSE_TOL
    assert res.total_utility == pytest.approx(env.total_utility(res.team_trajectory))


#: A set-up where iterated best response cycles (found by a search over small cells;
#: the cycle is verified below by brute force, not taken on trust).
P_CYCLE = um.Params(n_uavs=3, n_subchannels=1, cell_radius=100.0)
SEED_CYCLE, C_CYCLE = 7, 3


def test_ibr_detects_a_real_cycle():
    env = LatticeEnv.random(P_CYCLE, seed=SEED_CYCLE, max_cycles=C_CYCLE)
    res = iterated_best_response(env, max_rounds=20)
    assert not res.converged and res.cycle_period is not None
    s, period = res.cycle_start, res.cycle_period
    assert period >= 2 and res.rounds == s + period
    states = [_indices(env, t) for t in res.trajectories]
    assert len(states) == res.rounds + 1
    np.testing.assert_array_equal(states[s], states[s + period])
    assert len({x.tobytes() for x in states[s:s + period]}) == period     # no shorter loop
    # every switch inside the cycle is a strictly better exact best response, every
    # UAV that keeps its trajectory already plays one (brute force over its trajectories)
    for r in range(s, s + period):
        cur = states[r].copy()
        for i in range(env.n_uavs):
            util, cand = _brute_totals(env, C_CYCLE, fixed=cur, uav=i)
            best = util[:, i].max()
            new = states[r + 1][:, i]
            if np.array_equal(new, cur[:, i]):
                own = util[np.all(cand[:, :, i] == cur[:, i], axis=1), i]
                assert own.max() >= best - RESPONSE_TOL
            else:
                old = util[np.all(cand[:, :, i] == cur[:, i], axis=1), i].max()
                got = util[np.all(cand[:, :, i] == new, axis=1), i].max()
                assert got == pytest.approx(best, abs=SUM_TOL) and got > old + RESPONSE_TOL
                cur[:, i] = new
        np.testing.assert_array_equal(cur, states[r + 1])


def test_ibr_result_keeps_its_fields(tiny):
    env, _, _ = tiny
    res = iterated_best_response(env, max_rounds=1)
    assert res.rounds == 1 and len(res.history) == 1
    c_len = env.max_cycles
    assert res.team_trajectory.shape == (c_len + 1, env.n_uavs, 3)
    assert res.trajectories.shape == (2, c_len + 1, env.n_uavs, 3)
    assert not res.trajectories.flags.writeable


# ----------------------------------------------------------------------------- the relaxation
def _served_probabilities(pu, pc, k):
    """``y[t, j]``: probability that UAV ``j`` is pending and served in frame ``t``, by
    enumerating the chain's pending sets (the test's own forward pass)."""
    t_t, n = pu.shape
    pf = pu + pc
    y = np.zeros((t_t, n))
    dist = {tuple([True] * n): 1.0}
    for t in range(t_t):
        new = {}
        for pend, q in dist.items():
            served = allocate(pf[t], np.array(pend), k)
            y[t] += q * served
            ids = np.flatnonzero(served)
            for outcome in itertools.product((False, True), repeat=len(ids)):
                prob, nxt = q, list(pend)
                for j, ok in zip(ids, outcome):
                    prob *= pf[t, j] if ok else 1.0 - pf[t, j]
                    nxt[j] = nxt[j] and not ok
                new[tuple(nxt)] = new.get(tuple(nxt), 0.0) + prob
        dist = new
    return y


def _g_linprog(pf, ssp, mu):
    """``max sum_t (ssp P_t - mu_t) y_t`` s.t. ``y_t + sum_{s<t} P_s y_s <= 1``, ``y >= 0``
    by scipy's LP solver (the independent reference of the closed form)."""
    t_t = len(pf)
    a = np.tril(np.tile(pf, (t_t, 1)), -1) + np.eye(t_t)
    res = scipy.optimize.linprog(-(ssp * pf - mu), A_ub=a, b_ub=np.ones(t_t),
                                 bounds=[(0, None)] * t_t, method="highs")
    return -res.fun


#: Tolerance of HiGHS's optimum (its default feasibility/optimality tolerances are 1e-7).
LP_TOL = 1e-7


@given(st.integers(1, 4), st.integers(0, 2**32 - 1))
def test_relaxed_per_uav_problem(t_t, seed):
    """The closed-form g and its maximiser against an LP solver; g(mu = 0) is the UAV
    alone, ssp (1 - prod (1 - P_t))."""
    rng = np.random.default_rng(seed)
    pf = rng.random(t_t) * rng.choice([0.5, 1.0])
    ssp = rng.random()
    mu = rng.random(t_t) * rng.choice([0.0, 0.3, 1.0])
    pu = np.ascontiguousarray((0.4 * pf)[None])
    pc = np.ascontiguousarray((0.6 * pf)[None])
    rows = np.zeros(1, dtype=np.int64)
    nxt = np.zeros(N_ACTIONS, dtype=np.int64)
    wide = lambda a: np.ascontiguousarray(np.repeat(a, N_ACTIONS, axis=0))   # noqa: E731
    g = _dual_table(wide(pu), wide(pc), np.full(N_ACTIONS, ssp), nxt, rows, mu)[0, 0]
    assert g == pytest.approx(_g_linprog(pf, ssp, mu), abs=LP_TOL)
    y = _dual_usage(pf, ssp, mu)
    assert np.all(y >= 0) and np.all(y + np.concatenate([[0], np.cumsum(pf * y)[:-1]])
                                      <= 1 + 1e-15)
    assert float((ssp * pf - mu) @ y) == pytest.approx(g, abs=1e-14)
    g0 = _dual_table(wide(pu), wide(pc), np.full(N_ACTIONS, ssp), nxt, rows,
                     np.zeros(t_t))[0, 0]
    assert g0 == pytest.approx(ssp * (1 - np.prod(1 - pf)), abs=1e-15)


@given(_chain_case(), st.integers(0, 2**32 - 1))
def test_the_slot_relaxation_holds_for_every_chain(case, seed):
    """The lemma behind the upper bound, on the chain itself: y (served while pending) has
    sum_j y_t,j <= K and y_t,j <= 1 - sum_{s<t} P_s,j y_s,j (equality: the probability of
    pending), the reward is sum_t p_ss P_t y_t, so sum_j r_j <= K sum_t mu_t + sum_j g_j."""
    n, t, k, pu_all, pc_all, _, _ = case
    pu, pc = pu_all[:, :n], pc_all[:, :n]
    pf = pu + pc
    rng = np.random.default_rng(seed)
    ssp = rng.random(n)
    y = _served_probabilities(pu, pc, k)
    assert np.all(y.sum(axis=1) <= k + 1e-12)
    pending = 1 - np.concatenate([np.zeros((1, n)), np.cumsum(pf * y, axis=0)[:-1]])
    assert np.all(y <= pending + 1e-12)
    success = absorption(pu, pc, k).success
    np.testing.assert_allclose((pf * y).sum(axis=0), success, rtol=0, atol=CHAIN_TOL)
    mu = rng.random(t) * rng.choice([0.0, 0.2, 1.0])
    bound = k * mu.sum() + sum(_g_linprog(pf[:, j], ssp[j], mu) for j in range(n))
    assert ssp @ success <= bound + LP_TOL


# ----------------------------------------------------------------------------- bad input
def test_bad_input(tiny):
    env, _, _ = tiny
    with pytest.raises(TypeError, match="env"):
        exploitability("env", np.zeros((2, 2, 3)))
    with pytest.raises(ValueError, match="trajectory"):
        exploitability(env, np.zeros((1, env.n_uavs, 3)))
    with pytest.raises(ValueError, match="trajectory"):
        exploitability(env, np.zeros((3, env.n_uavs, 3)))             # off the lattices
    jump = np.repeat(env.topology.starts[None], 2, axis=0)
    jump[1, 0, 0] += 2 * env.params.delta
    with pytest.raises(ValueError, match="trajectory"):
        exploitability(env, jump)
    with pytest.raises(ValueError, match="init"):
        iterated_best_response(env, init="fly")
    with pytest.raises(ValueError, match="init"):
        cooperative_ascent(env, init=np.zeros((2, 2)))
    with pytest.raises(ValueError, match="max_rounds"):
        iterated_best_response(env, max_rounds=0)
    with pytest.raises(TypeError, match="max_rounds"):
        cooperative_ascent(env, max_rounds=1.5)
    with pytest.raises(ValueError, match="iterations"):
        cooperative_upper_bound(env, iterations=-1)
    with pytest.raises(TypeError, match="lower"):
        cooperative_upper_bound(env, lower="1")
    with pytest.raises(ValueError, match="horizon"):
        cooperative_upper_bound(env, horizon=0)
