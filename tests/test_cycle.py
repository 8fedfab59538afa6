"""Tests of cycle() (outer chain with the inner chain inside) and utility()
(u2dmarkov.markov.cycle).

References used here are independent re-derivations: the composition of the documented
parts by hand (eq. 9 positions written out, ssp_cycle, mode_probabilities, absorption),
the closed form of the inner chain when there is no competition (K >= N), separate calls
for batch dimensions, the explicit matrices for the recursion, and the geometric series
for the utility.  The whole-protocol Monte Carlo check is in tests/test_simulate.py.
"""
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import u2dmarkov.markov.cycle as outer
import u2dmarkov.markov.inner as inner
import u2dmarkov.model.link as link
from u2dmarkov import Params, absorption, cycle, mode_probabilities, ssp_cycle, utility
from u2dmarkov.markov.inputs import PROB_SUM_TOL
from u2dmarkov.markov.matrix import ROW_SUM_TOL
from u2dmarkov.model.topology import random_cycle
from u2dmarkov.model.transmission import outage_total

#: Agreement of two evaluations of the same floating-point formulas in a different order
#: (a product of T_s exponentials vs one exponential of a sum, sums over a different
#: number of terms): a few hundred ulps of 1, far below any modelling difference.
EXACT_TOL = 1e-12
#: recursion vs explicit matrices: the chain's own contract (tests/test_chain.py).
CHAIN_TOL = 1e-12

def geometry(params, seed, wander=8):
    """Seeded cycle with UAVs wandered within ``wander`` lattice steps of their devices
    (``P_ts`` well below 1, both modes matter): :func:`u2dmarkov.model.topology.random_cycle`."""
    return random_cycle(params, np.random.default_rng(seed), wander)


# --------------------------------------------------------------------------- composition
@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("method", ["exact", "paper"])
def test_cycle_equals_its_composition_by_hand(seed, method):
    p = Params(n_uavs=5, n_subchannels=2, t_sense=2, t_trans=3)
    start, end, dev, tgt = geometry(p, seed)
    res = cycle(start, end, dev, tgt, p, method=method)
    # eq. (9) written out: x(t) = x' + t/T_c (x - x'), transmission frames t = T_s+1..T_c
    t_c = p.t_sense + p.t_trans
    pos = np.stack([start + (t / t_c) * (end - start) for t in range(p.t_sense + 1, t_c + 1)])
    pu, pc = mode_probabilities(pos, dev[None], p, method)
    # eq. (8): highest P_ts first = lowest outage first (the outage keeps the digits P_ts loses)
    outage = outage_total(pos, dev[None], p)
    ref = absorption(pu, pc, p.n_subchannels, scores=-outage)
    # eq. (10) written out: product of the per-frame SSPs of eq. (1)
    ssp = np.prod([np.exp(-p.sensing_factor * p.frame_s
                          * np.linalg.norm(start + (t / t_c) * (end - start) - tgt, axis=-1))
                   for t in range(1, p.t_sense + 1)], axis=0)
    np.testing.assert_allclose(res.positions, np.moveaxis(pos, 0, -3), rtol=0, atol=EXACT_TOL)
    np.testing.assert_allclose(res.pu, pu, rtol=0, atol=EXACT_TOL)
    np.testing.assert_allclose(res.pc, pc, rtol=0, atol=EXACT_TOL)
    np.testing.assert_allclose(res.ssp, ssp, rtol=0, atol=EXACT_TOL)
    np.testing.assert_allclose(res.ssp, ssp_cycle(start, end, tgt, p), rtol=0, atol=EXACT_TOL)
    for f in ("u2d", "cellular", "failed"):
        np.testing.assert_allclose(getattr(res, f), getattr(ref, f), rtol=0, atol=EXACT_TOL)
    np.testing.assert_allclose(res.reward, ssp * (ref.u2d + ref.cellular), rtol=0,
                               atol=EXACT_TOL)
    np.testing.assert_array_equal(res.rank, np.argsort(outage, axis=-1, kind="stable"))


def test_allocation_ranks_by_outage_where_p_ts_rounds_to_one():
    """Two UAVs over their devices, one frame, one subchannel: both P_ts round to 1.0, so a
    ranking by P_ts would fall to the tie rule (UAV 0); the outage ranks the UAV whose device
    is near the BS (lower cellular outage) first."""
    p = Params(n_uavs=2, n_subchannels=1, t_trans=1)
    dev = np.array([[-450.0, 0.0, 0.0], [60.0, 0.0, 0.0]])
    above = dev + [0.0, 0.0, 100.0]
    res = cycle(above, above, dev, dev, p)
    score = res.pu + res.pc
    # as P_ts the two differ by rounding only: a ranking by them would be left to rounding
    assert np.all(np.abs(score - 1.0) <= 4 * np.finfo(float).eps)
    outage = outage_total(above, dev, p)
    assert outage[1] < outage[0]
    assert res.rank[0].tolist() == [1, 0]
    assert res.u2d[0] == 0.0 and res.u2d[1] + res.cellular[1] == pytest.approx(1.0)
    ref = absorption(res.pu, res.pc, 1, scores=-outage[None])
    np.testing.assert_array_equal(res.u2d, ref.u2d)


@pytest.mark.parametrize("seed", [2, 3])
def test_identities_and_ranges(seed):
    p = Params()
    res = cycle(*geometry(p, seed), p)
    for f in ("ssp", "u2d", "cellular", "failed", "reward"):
        arr = getattr(res, f)
        assert arr.shape == (p.n_uavs,)
        assert np.all((arr >= 0.0) & (arr <= 1.0)), f
    np.testing.assert_allclose(res.u2d + res.cellular + res.failed, 1.0, rtol=0,
                               atol=ROW_SUM_TOL + p.t_trans * PROB_SUM_TOL)
    np.testing.assert_allclose(res.reward, res.ssp * (res.u2d + res.cellular), rtol=0, atol=0)
    np.testing.assert_allclose(res.vtp_u2d + res.vtp_cellular, res.reward, rtol=0,
                               atol=EXACT_TOL)


# --------------------------------------------------------------------------- no competition
@pytest.mark.parametrize("k", [6, 9])
def test_k_at_least_n_is_independent_uavs(k):
    p = Params(n_uavs=6, n_subchannels=k, t_trans=3)
    res = cycle(*geometry(p, 4), p)
    score = res.pu + res.pc                                   # (T_t, N)
    alive = np.vstack([np.ones(p.n_uavs), np.cumprod(1.0 - score, axis=0)[:-1]])
    np.testing.assert_allclose(res.u2d, (alive * res.pu).sum(axis=0), rtol=0, atol=EXACT_TOL)
    np.testing.assert_allclose(res.cellular, (alive * res.pc).sum(axis=0), rtol=0,
                               atol=EXACT_TOL)
    np.testing.assert_allclose(res.u2d + res.cellular, 1.0 - np.prod(1.0 - score, axis=0),
                               rtol=0, atol=EXACT_TOL)


# --------------------------------------------------------------------------- batch, methods
def test_batch_dims_equal_separate_calls():
    p = Params(n_uavs=4, n_subchannels=1)
    geos = [geometry(p, s) for s in range(6)]
    stack = [np.stack([g[j] for g in geos]).reshape(2, 3, 4, 3) for j in range(4)]
    batch = cycle(*stack, p)
    assert batch.reward.shape == (2, 3, 4)
    assert batch.pu.shape == (2, 3, p.t_trans, 4)
    assert batch.positions.shape == (2, 3, p.t_trans, 4, 3)
    for b, g in enumerate(geos):
        one = cycle(*g, p)
        idx = np.unravel_index(b, (2, 3))
        for f in ("ssp", "u2d", "cellular", "failed", "reward", "pu", "pc", "positions",
                  "rank"):
            np.testing.assert_allclose(getattr(batch, f)[idx], getattr(one, f), rtol=0,
                                       atol=EXACT_TOL, err_msg=f)


def test_shared_devices_broadcast():
    p = Params(n_uavs=3, n_subchannels=1)
    start, end, dev, tgt = geometry(p, 5)
    starts = np.stack([start, end])
    batch = cycle(starts, end, dev, tgt, p)             # devices/targets broadcast
    for b in range(2):
        one = cycle(starts[b], end, dev, tgt, p)
        np.testing.assert_allclose(batch.reward[b], one.reward, rtol=0, atol=EXACT_TOL)


@pytest.mark.parametrize("n,k,t", [(1, 1, 2), (3, 1, 2), (5, 2, 2), (6, 2, 3), (6, 4, 2)])
def test_matrix_equals_recursion(n, k, t):
    p = Params(n_uavs=n, n_subchannels=k, t_trans=t)
    g = geometry(p, 10 + n)
    rec = cycle(*g, p)
    mat = cycle(*g, p, algorithm="matrix")
    for f in ("u2d", "cellular", "failed", "reward"):
        np.testing.assert_allclose(getattr(mat, f), getattr(rec, f), rtol=0, atol=CHAIN_TOL)


# --------------------------------------------------------------------------- rounding clip
def test_rounding_level_negative_failed_is_clipped(monkeypatch):
    # PU + PC = 1 + 2^-52 (within PROB_SUM_TOL): 1 - u2d - cellular < 0, which absorption
    # returns clipped to 0 ...
    pu, pc = np.array([[0.5]]), np.array([[0.5 + 2.0 ** -52]])
    assert 1.0 - pu[0, 0] - pc[0, 0] < 0.0 and absorption(pu, pc, 1).failed[0] == 0.0
    # ... and so does cycle(), the rest untouched
    p = Params(n_uavs=1, n_subchannels=1, t_trans=1)
    real = outer.build_cycle_state

    def fake(start, end, devices, targets, params, method):
        st = real(start, end, devices, targets, params, method)
        s = st.link
        return link.CycleState(st.positions, st.ssp,
                               link.LinkState(s.p_u, s.p_c, s.outage_u, s.outage_c,
                                              np.full(s.mode_u.shape, 0.5),
                                              np.full(s.mode_c.shape, pc[0, 0]), s.method))

    monkeypatch.setattr(outer, "build_cycle_state", fake)
    res = cycle(*geometry(p, 0), p)
    assert res.failed[0] == 0.0
    assert res.u2d[0] == 0.5 and res.cellular[0] == pc[0, 0]


def test_beyond_rounding_is_an_internal_error(monkeypatch):
    p = Params(n_uavs=2, n_subchannels=1)
    g = geometry(p, 0)
    real = inner._recursion_kernel

    def broken(*args, **kwargs):
        u2d, cell, fail = real(*args, **kwargs)
        return u2d, cell, fail - 1e-9

    monkeypatch.setattr(inner, "_recursion_kernel", broken)
    with pytest.raises(FloatingPointError, match="failed"):
        cycle(*g, p)


# --------------------------------------------------------------------------- validation
P2 = Params(n_uavs=2, n_subchannels=1)
UAV2 = np.array([[0.0, 0.0, 100.0], [100.0, 0.0, 100.0]])
GND2 = np.array([[0.0, 50.0, 0.0], [100.0, 50.0, 0.0]])


def test_reward_never_exceeds_one():
    """``u2d + cellular`` can round an ulp above 1 although each is at most 1; the reward
    ``p_ss (u2d + cellular)`` is clipped at 1 (it reached 1.0000000000000002)."""
    over = np.nextafter(np.nextafter(0.5, 1.0), 1.0)             # 0.5 + 2 ulp
    assert 0.5 + over > 1.0
    assert outer.reward(1.0, 0.5, over) == 1.0
    assert outer.reward(np.array([0.25]), np.array([0.5]), np.array([over]))[0] == 0.25
    assert outer.reward(0.8, 0.25, 0.5) == 0.8 * 0.75            # below 1: the plain product


def test_rejects_shape_mismatch():
    with pytest.raises(ValueError, match="broadcast"):
        cycle(UAV2, UAV2, GND2[:1].repeat(3, axis=0), GND2, P2)
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        cycle(UAV2[:, :2], UAV2, GND2, GND2, P2)
    with pytest.raises(ValueError, match="UAV axis"):
        cycle(UAV2[0], UAV2[0], GND2[0], GND2[0], P2)


def test_rejects_n_not_params_n_uavs():
    with pytest.raises(ValueError, match=r"N=2 .*n_uavs=3"):
        cycle(UAV2, UAV2, GND2, GND2, Params(n_uavs=3))


@pytest.mark.parametrize("kw,arg", [({"method": "Exact"}, "method"),
                                    ({"method": None}, "method"),
                                    ({"algorithm": "matrices"}, "algorithm")])
def test_rejects_bad_method_names(kw, arg):
    with pytest.raises(ValueError, match=arg):
        cycle(UAV2, UAV2, GND2, GND2, P2, **kw)


@pytest.mark.parametrize("h", [22.5, 10.0, 300.5, np.nan])
@pytest.mark.parametrize("which", ["start", "end"])
def test_rejects_uav_heights_out_of_range(h, which):
    bad = UAV2.copy()
    bad[1, 2] = h
    args = {"start": UAV2, "end": UAV2, which: bad}
    with pytest.raises(ValueError, match=which):
        cycle(args["start"], args["end"], GND2, GND2, P2)


@pytest.mark.parametrize("which", ["devices", "targets"])
def test_rejects_ground_points_off_the_ground(which):
    bad = GND2.copy()
    bad[0, 2] = 1.0
    args = {"devices": GND2, "targets": GND2, which: bad}
    with pytest.raises(ValueError, match=which):
        cycle(UAV2, UAV2, args["devices"], args["targets"], P2)


def test_rejects_non_params():
    with pytest.raises(TypeError, match="params"):
        cycle(UAV2, UAV2, GND2, GND2, {"n_uavs": 2})


# --------------------------------------------------------------------------- utility
@pytest.mark.parametrize("rho", [0.0, 0.3, 0.9, 1.0])
@pytest.mark.parametrize("c", [1, 2, 7, 50])
def test_utility_geometric_series(rho, c):
    r = 0.37
    expect = c * r if rho == 1.0 else r * (1.0 - rho ** c) / (1.0 - rho)
    assert utility(np.full(c, r), rho) == pytest.approx(expect, rel=EXACT_TOL, abs=EXACT_TOL)


@given(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=30), st.floats(0.0, 1.0))
def test_utility_is_the_discounted_sum(rewards, rho):
    expect = math.fsum(rho ** n * r for n, r in enumerate(rewards))
    assert utility(rewards, rho) == pytest.approx(expect, rel=EXACT_TOL, abs=EXACT_TOL)


def test_utility_batches_over_leading_axes():
    r = np.random.default_rng(0).random((3, 4, 5))
    out = utility(r, 0.9)
    assert out.shape == (3, 4)
    np.testing.assert_allclose(out[1, 2], utility(r[1, 2], 0.9), rtol=0, atol=EXACT_TOL)


@pytest.mark.parametrize("rewards,discount,err,match", [
    (1.0, 0.9, ValueError, "cycle axis"),
    ([], 0.9, ValueError, "cycle axis"),
    ([0.5, np.nan], 0.9, ValueError, "finite"),
    ([0.5, np.inf], 0.9, ValueError, "finite"),
    ([0.5], 1.5, ValueError, "discount"),
    ([0.5], -0.1, ValueError, "discount"),
    ([0.5], True, TypeError, "discount"),
    ([0.5], "0.9", TypeError, "discount"),
    (["a"], 0.9, TypeError, "rewards"),
])
def test_utility_validation(rewards, discount, err, match):
    with pytest.raises(err, match=match):
        utility(rewards, discount)
