"""Tests of the fixed policies, the exact optimum and the tabular/PG learners (v0.1.0's
u2dmarkov.baselines): the focal inner chain, the exact single-UAV optimum against
brute force, fixed policies and the two learners (iterated best response and the other
multi-UAV references: tests/test_equilibrium.py)."""
import itertools

import numpy as np
import pytest
from hypothesis import given, strategies as st

import u2dmarkov as um
from u2dmarkov.markov.focal import focal_absorption
from u2dmarkov.game.optimum import VI_TOL, solve_uav
from u2dmarkov.game.policies import evaluate, hover_policy, to_target_policy
from u2dmarkov.learn.training import train
from u2dmarkov.game.env import LatticeEnv
from u2dmarkov.game.lattice import HOVER, N_ACTIONS

#: focal_absorption and inner.absorption sum the same products in a different order;
#: 1e-13 is ~500 ulps of a probability, far below any modelling difference.
CHAIN_TOL = 1e-13
#: Backward induction and brute force add the same C rewards in different orders.
SUM_TOL = 1e-12
#: A learner "reaches the optimum" at this fraction of the exact single-UAV optimum.
LEARN_FRACTION = 0.9

# a tiny lattice (a 40 m cell: 45-ish points) for exhaustive search
P_TINY = um.Params(n_uavs=2, n_subchannels=1, cell_radius=40.0)
H_TINY = 3


@pytest.fixture(scope="module")
def tiny():
    return LatticeEnv.random(P_TINY, seed=2, max_cycles=H_TINY)


# ----------------------------------------------------------------------------- focal chain
@st.composite
def _chain_case(draw):
    n = draw(st.integers(1, 5))
    t = draw(st.integers(1, 3))
    k = draw(st.integers(1, 3))
    levels = draw(st.booleans())           # coarse values force ties in the ranking
    prob = st.sampled_from([0.0, 0.25, 0.5, 0.75]) if levels else \
        st.floats(0.0, 1.0, allow_nan=False)
    p = np.array(draw(st.lists(prob, min_size=t * (n + 3), max_size=t * (n + 3)))).reshape(
        t, n + 3)
    split = np.array(draw(st.lists(st.floats(0, 1), min_size=t * (n + 3),
                                   max_size=t * (n + 3)))).reshape(t, n + 3)
    focal = draw(st.integers(0, n - 1))
    return n, t, k, p * split, p * (1 - split), focal


@given(_chain_case())
def test_focal_absorption_equals_chain(case):
    n, t, k, pu_all, pc_all, focal = case
    pu, pc = pu_all[:, :n], pc_all[:, :n]
    fu, fc = pu_all[:, n:].T.copy(), pc_all[:, n:].T.copy()        # 3 alternatives
    fu[0], fc[0] = pu[:, focal], pc[:, focal]                      # incl. a tie with itself
    u, c = focal_absorption(fu, fc, pu, pc, k, focal)
    for b in range(3):
        tu, tc = pu.copy(), pc.copy()
        tu[:, focal], tc[:, focal] = fu[b], fc[b]
        ref = um.absorption(tu, tc, k)
        assert abs(u[b] - ref.u2d[focal]) <= CHAIN_TOL
        assert abs(c[b] - ref.cellular[focal]) <= CHAIN_TOL


# ----------------------------------------------------------------------------- exact optimum
def _brute_force(env, uav, others_traj, horizon):
    """Best H-cycle discounted return of UAV ``uav`` over *all* move sequences, rewards from
    cycle.cycle directly (one batched call over the distinct (cycle, point, move) used)."""
    lat = env.lattice(uav)
    seqs = np.array(list(itertools.product(range(N_ACTIONS), repeat=horizon)))
    k = np.full(len(seqs), lat.start_index)
    ok = np.ones(len(seqs), bool)
    used = []
    for c in range(horizon):
        nxt = lat.next_index[k, seqs[:, c]]
        ok &= nxt >= 0
        used.append((k.copy(), seqs[:, c].copy()))
        k = np.where(nxt >= 0, nxt, k)
    rho = env.params.discount
    total = np.zeros(len(seqs))
    top = env.topology
    for c, (kk, aa) in enumerate(used):
        keys, inv = np.unique(kk * N_ACTIONS + aa, return_inverse=True)
        pts, acts = keys // N_ACTIONS, keys % N_ACTIONS
        valid = lat.next_index[pts, acts] >= 0
        start = np.repeat(others_traj[min(c, len(others_traj) - 1)][None], len(keys), 0)
        end = np.repeat(others_traj[min(c + 1, len(others_traj) - 1)][None], len(keys), 0)
        start[:, uav] = lat.points[pts]
        end[:, uav] = lat.points[np.where(valid, lat.next_index[pts, acts], pts)]
        r = um.cycle(start, end, top.devices, top.targets, env.params).reward[:, uav]
        total += rho ** c * r[inv.ravel()]
    total[~ok] = -np.inf
    return float(total.max())


def test_finite_horizon_optimum_equals_brute_force_hovering_others(tiny):
    hover = tiny.topology.starts[None]
    for uav in range(tiny.n_uavs):
        opt = solve_uav(tiny, uav, horizon=H_TINY)
        assert opt.utility == pytest.approx(_brute_force(tiny, uav, hover, H_TINY),
                                            abs=SUM_TOL)
        assert opt.utility == pytest.approx(opt.values[tiny.lattice(uav).start_index],
                                            abs=SUM_TOL)
        # the reported trajectory really earns the reported utility in the env
        r = tiny.trajectory_rewards(opt.team_trajectory)[:, uav]
        assert um.utility(r, P_TINY.discount) == pytest.approx(opt.utility, abs=SUM_TOL)


def test_finite_horizon_optimum_equals_brute_force_moving_others(tiny):
    others = evaluate(tiny, to_target_policy(tiny)).trajectory     # UAV 1 flies, changes r_0
    opt = solve_uav(tiny, 0, others, horizon=H_TINY)
    assert opt.utility == pytest.approx(_brute_force(tiny, 0, others, H_TINY), abs=SUM_TOL)
    np.testing.assert_array_equal(opt.team_trajectory[:, 1], others[:, 1])


def test_infinite_horizon_value_iteration(tiny):
    rho = P_TINY.discount
    opt = solve_uav(tiny, 0)
    assert opt.residual < VI_TOL * (1 - rho)
    lat = tiny.lattice(0)
    s = lat.start_index
    # bracketed by the H-cycle optimum and that plus the largest possible tail rho^H/(1-rho)
    for h in (3, 20):
        vh = solve_uav(tiny, 0, horizon=h).utility
        assert vh - VI_TOL <= opt.values[s] <= vh + rho ** h / (1 - rho) + VI_TOL
    # Bellman equation at the fixed point, with the stationary reward table
    from u2dmarkov.game.optimum import reward_table
    idx = np.array([l.start_index for l in tiny.lattices])
    tab = reward_table(tiny, 0, idx, idx)
    q = np.where(lat.mask, tab + rho * opt.values[np.maximum(lat.next_index, 0)], -np.inf)
    assert np.max(np.abs(q.max(axis=1) - opt.values)) <= 2 * VI_TOL
    # never below hovering for ever (value r_hover / (1 - rho))
    assert opt.values[s] >= tab[s, HOVER] / (1 - rho) - VI_TOL
    assert len(opt.trajectory) == tiny.max_cycles + 1


@pytest.mark.parametrize("make_policy", [hover_policy, to_target_policy])
def test_optimum_beats_fixed_policies(tiny, make_policy):
    ev = evaluate(tiny, make_policy(tiny))
    for uav in range(tiny.n_uavs):
        best = solve_uav(tiny, uav, ev.trajectory, horizon=tiny.max_cycles)
        assert best.utility >= ev.utilities[uav] - SUM_TOL


# ----------------------------------------------------------------------------- policies
def test_fixed_policies():
    env = LatticeEnv.from_positions([[-100, 0, 0]], [[10, 0, 0]], um.Params(n_uavs=1),
                                    max_cycles=8)
    ev = evaluate(env, to_target_policy(env))
    x = ev.trajectory[:, 0, 0]
    assert x.tolist() == [-100, -75, -50, -25, 0, 0, 0, 0, 0]   # nearest point: 10 m off
    assert np.all(ev.trajectory[:, 0, 2] == 100.0)
    ev = evaluate(env, hover_policy(env))
    assert np.all(ev.actions == HOVER)
    assert ev.total_utility == pytest.approx(env.total_utility(ev.trajectory), abs=1e-15)


# ----------------------------------------------------------------------------- learners
P_LEARN = um.Params(n_uavs=1, n_subchannels=1, cell_radius=100.0)
C_LEARN = 10
#: topology seed where hovering is far from optimal (hover / optimum = 0.81).
TOPO_LEARN = 4


@pytest.fixture(scope="module")
def learn_case():
    env = LatticeEnv.random(P_LEARN, seed=TOPO_LEARN, max_cycles=C_LEARN)
    env.precompute()
    opt = solve_uav(env, 0, horizon=C_LEARN).utility
    hover = evaluate(env, hover_policy(env)).total_utility
    assert hover < LEARN_FRACTION * opt          # the test below is not trivially met
    return env, opt


def test_iql_learns_the_optimum(learn_case):
    # measured over learner seeds 0, 1, 2: 0.939, 0.934, 0.953 of the optimum
    env, opt = learn_case
    res = train("iql", env, 3000 * C_LEARN, 0)
    assert res.discounted.shape == (3000, 1)
    assert evaluate(env, res.policy).total_utility >= LEARN_FRACTION * opt


def test_pg_learns_the_optimum(learn_case):
    # measured over 6 topologies at learner seed 0: >= 0.995 of the optimum
    env, opt = learn_case
    res = train("pg", env, 400 * C_LEARN, 0)
    assert evaluate(env, res.policy).total_utility >= LEARN_FRACTION * opt
    ev = evaluate(env, res.learner.stochastic_policy(np.random.default_rng(1)))
    assert 0 < ev.total_utility <= opt + SUM_TOL


def test_learners_are_seeded(tiny):
    for algo in ("iql", "pg"):
        a, b = (train(algo, tiny, 5 * tiny.max_cycles, 3).discounted for _ in range(2))
        np.testing.assert_array_equal(a, b)


def test_bad_input(tiny):
    with pytest.raises(TypeError, match="seed"):
        train("iql", tiny, 2, "0")
    with pytest.raises(TypeError, match="env"):
        evaluate("env", hover_policy(tiny))
    with pytest.raises(ValueError, match="others"):
        solve_uav(tiny, 0, "fly")
    with pytest.raises(ValueError, match="discount"):
        solve_uav(LatticeEnv.random(P_TINY.replace(discount=1.0), seed=2), 0)
    with pytest.raises(ValueError, match="focal"):
        focal_absorption([[0.1]], [[0.1]], [[0.2]], [[0.2]], 1, 3)
