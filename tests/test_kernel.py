"""The per-cycle kernel (issue 9): valid extremes give answers, one API convention.

Every rule of issue 9, item 4, has a test here (or in test_params.py / test_env.py) that
failed on v0.1.0 (commit 2534bbf): the v0.1.0 behaviour is named in each docstring.
References are independent of the kernel: adaptive quad with a relative tolerance on
integrands formed from CDFs (``reference.mode_probabilities_quad_direct``), the explicit
transition matrices of the inner chain, and separate calls for batch-mates.
"""
import math
import warnings

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import u2dmarkov as um
from u2dmarkov.markov import inputs
from u2dmarkov.model import kernel, topology
from u2dmarkov.model.params import (FC_GHZ_RANGE, H_MODEL_MAX, H_MODEL_MIN, NOISE_DBM_RANGE,
                              POWER_DBM_RANGE, R_TH_MAX, RICE_K_DB_RANGE)
from u2dmarkov.model.reference import mode_probabilities_quad_direct

#: ``PU + PC = P_ts``: both sides are a few roundings of numbers <= 1 (the two integrals
#: are scaled to sum to the exact tail mass), so 8 ulps of 1.
SUM_TOL = 8 * np.finfo(float).eps
#: Tiny PU / PC against the direct reference: relative to the value, plus an absolute floor
#: set by the Rice tables' interpolation in the far tails (measured <= 2e-18 absolute,
#: relative errors <= 4e-8 down to values of 1e-12).
TINY_REL = 1e-6
TINY_ABS = 1e-16
#: Recursion vs explicit matrices (the chain's own contract, tests/test_chain.py).
CHAIN_TOL = 1e-12


def _in_cell(rng, n, radius=500.0):
    r = radius * np.sqrt(rng.random((2, n)))
    th = 2 * np.pi * rng.random((2, n))
    uav = np.column_stack([r[0] * np.cos(th[0]), r[0] * np.sin(th[0]), rng.uniform(50, 150, n)])
    dev = np.column_stack([r[1] * np.cos(th[1]), r[1] * np.sin(th[1]), np.zeros(n)])
    return uav, dev


# ----------------------------------------------------------------------- batch-mates
@pytest.mark.parametrize("model", ["constant", "height"])
@pytest.mark.parametrize("method", ["exact", "paper"])
def test_a_points_value_does_not_depend_on_its_batch_mates(model, method):
    """Bit for bit.  v0.1.0 used Rice tables only for batches with a single K, so with
    ``rice_k_model="height"`` a point alone (one K) and in a batch of heights differed
    by ~1e-10."""
    p = um.Params(rice_k_model=model)
    uav, dev = _in_cell(np.random.default_rng(1), 40)
    pu, pc = um.mode_probabilities(uav, dev, p, method)
    for i in (0, 7, 39):
        one = um.mode_probabilities(uav[i], dev[i], p, method)
        assert one[0] == pu[i] and one[1] == pc[i]
    s = um.link_state(uav[::-1], dev[::-1], p, method)           # other order, other mates
    np.testing.assert_array_equal(s.mode_u[::-1], pu)
    np.testing.assert_array_equal(s.mode_c[::-1], pc)


# ----------------------------------------------------------------------- high BS power
@pytest.mark.parametrize("p_bs", [46.0, 60.0, 80.0])
@pytest.mark.parametrize("fading", ["paper", "power"])
def test_high_bs_power_gives_answers_and_tiny_values_are_accurate(p_bs, fading):
    """v0.1.0 raised ``FloatingPointError: PU left [0, 1] beyond rounding`` at some
    in-cell geometries from 46 dBm on (PU was P^u minus an integral).  Now PU and PC are
    integrals of non-negative integrands: never negative, and tiny ones accurate."""
    p = um.Params(p_bs_dbm=p_bs, fading=fading)
    uav, dev = _in_cell(np.random.default_rng(int(p_bs)), 300)
    pu, pc = um.mode_probabilities(uav, dev, p)
    pts = um.stp_total(uav, dev, p)
    assert np.all((pu >= 0) & (pu <= 1) & (pc >= 0) & (pc <= 1))
    np.testing.assert_allclose(pu + pc, pts, rtol=0, atol=SUM_TOL)
    picks = list(np.argsort(pu)[:2]) + list(np.argsort(pc)[:2])
    for i in picks:
        ref_u, ref_c = mode_probabilities_quad_direct(uav[i], dev[i], p)
        assert abs(pu[i] - ref_u) <= TINY_REL * ref_u + TINY_ABS, (i, pu[i], ref_u)
        assert abs(pc[i] - ref_c) <= TINY_REL * ref_c + TINY_ABS, (i, pc[i], ref_c)


def test_direct_reference_agrees_with_the_difference_form_where_both_are_accurate():
    """The direct reference itself: equal to quad's ``P^u - int Psi f`` at moderate values."""
    from u2dmarkov.model.reference import mode_probabilities_quad

    p = um.Params()
    uav, dev = np.array([-150.0, -100.0, 100.0]), np.array([-350.0, -150.0, 0.0])
    a = mode_probabilities_quad_direct(uav, dev, p)
    b = mode_probabilities_quad(uav, dev, p)
    assert abs(a[0] - b[0]) < 1e-10 and abs(a[1] - b[1]) < 1e-10


# ----------------------------------------------------------------------- the inner chain
def test_long_transmission_part_is_iterative():
    """T_t in the thousands: v0.1.0's recursion raised RecursionError."""
    rng = np.random.default_rng(2)
    pu = rng.random((1200, 2)) * 0.01
    pc = rng.random((1200, 2)) * 0.01
    rec = um.absorption(pu, pc, 1)
    mat = um.absorption(pu, pc, 1, algorithm="matrix")
    for f in ("u2d", "cellular", "failed"):
        np.testing.assert_allclose(getattr(rec, f), getattr(mat, f), rtol=0, atol=CHAIN_TOL)
    res = um.cycle(*topology.random_cycle(um.Params(n_uavs=2, n_subchannels=1,
                                                       t_trans=2000), 3, wander=4),
                   um.Params(n_uavs=2, n_subchannels=1, t_trans=2000))
    assert res.pu.shape == (2000, 2) and np.all((res.reward >= 0) & (res.reward <= 1))


def test_work_budget_refuses_what_would_run_away():
    """T_t = 15, N = 20, K = 2: v0.1.0 ran 9 s and took 660 MB (larger never ended).  The
    refusal names the limit and the alternatives; it comes after at most the budget's
    work (~0.3 s), never after minutes."""
    rng = np.random.default_rng(3)
    pu, pc = rng.random((15, 20)) * 0.5, rng.random((15, 20)) * 0.4
    with pytest.raises(ValueError, match=r"max_work = 250,000.*algorithm=\"matrix\".*"
                                         r"simulate_chain"):
        um.absorption(pu, pc, 2)


@pytest.mark.parametrize("shape, k", [((2, 49), 24), ((2, 64), 32), ((3, 40), 20)])
def test_work_budget_is_checked_before_the_branches_are_built(shape, k):
    """Many UAVs served at once: the 2^K outcomes of the first frame alone exceed the
    budget.  The refusal comes before they are built: under 4 MiB of Python allocations
    (it took 1.5 GB and 5-7 s for (2, 49), K = 24, and (2, 64), K = 32 never ended)."""
    import tracemalloc

    p = np.full(shape, 0.01)
    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match="max_work"):
            um.absorption(p, p, k)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 4 * 2 ** 20


def test_work_budget_is_exact_work_not_a_guess():
    """A small budget refuses a chain that a larger one computes, and the result then
    equals the explicit matrices."""
    rng = np.random.default_rng(4)
    pu, pc = rng.random((4, 6)) * 0.5, rng.random((4, 6)) * 0.4
    with pytest.raises(ValueError, match="max_work = 10"):
        um.absorption(pu, pc, 2, max_work=10)
    ok = um.absorption(pu, pc, 2, max_work=10_000)
    mat = um.absorption(pu, pc, 2, algorithm="matrix")
    np.testing.assert_allclose(ok.u2d, mat.u2d, rtol=0, atol=CHAIN_TOL)
    fu, fc = pu[:, :1].T, pc[:, :1].T
    with pytest.raises(ValueError, match="focal UAV"):
        um.focal_absorption(fu, fc, pu, pc, 2, 0, max_work=10)
    u, c = um.focal_absorption(fu, fc, pu, pc, 2, 0)
    assert u[0] == pytest.approx(mat.u2d[0], abs=CHAIN_TOL)
    with pytest.raises(TypeError, match="max_work"):
        um.absorption(pu, pc, 2, max_work=1e4)


# ----------------------------------------------------------------------- empty batches
def test_empty_batches_return_empty_arrays():
    """v0.1.0 failed with a reshape error."""
    p = um.Params(n_uavs=3)
    e3 = np.zeros((0, 3))
    for f in (um.stp_u2d, um.stp_cellular, um.stp_total, um.outage_u2d, um.outage_cellular,
              um.outage_total):
        assert f(e3, e3, p).shape == (0,)
    pu, pc = um.mode_probabilities(e3, e3, p)
    assert pu.shape == pc.shape == (0,)
    assert um.link_state(e3, e3, p).mode_u.shape == (0,)
    assert um.stp_air(e3, e3, 1.0, p).shape == (0,)
    assert um.rate_sf_cellular(e3, e3, 1.0, p).shape == (0,)
    assert um.ssp_cycle(e3, e3, e3, p).shape == (0,)
    batch = np.zeros((0, 3, 3))
    res = um.cycle(batch, batch, batch, batch, p)
    assert res.reward.shape == (0, 3) and res.pu.shape == (0, p.t_trans, 3)
    u, c = um.focal_absorption(np.zeros((0, 2)), np.zeros((0, 2)), np.full((2, 3), 0.2),
                               np.full((2, 3), 0.2), 1, 0)
    assert u.shape == c.shape == (0,)


# ----------------------------------------------------------------------- wrong types
UAV = [-150.0, -100.0, 100.0]
DEV = [-350.0, -150.0, 0.0]


@pytest.mark.parametrize("bad", [[1 + 2j, 0, 100], [True, False, True], ["0", "0", "100"],
                                 np.array([0, 0, 100], dtype=object)[:0],
                                 [1.0, True, 100.0], (0.0, 0.0, np.True_)])
def test_complex_str_and_bool_positions_are_type_errors(bad):
    """v0.1.0 took ``True`` as 1 m, and complex and str failed later or were ValueErrors."""
    with pytest.raises(TypeError, match="uav must be"):
        um.mode_probabilities(bad, DEV)
    with pytest.raises(TypeError, match="device must be"):
        um.stp_u2d(UAV, bad)
    with pytest.raises(TypeError, match="start must be"):
        um.cycle([bad], [UAV], [DEV], [DEV], um.Params(n_uavs=1))


def test_a_bool_nested_in_lists_is_a_type_error_wherever_it_is():
    """NumPy turns ``[1.0, True]`` into ``[1.0, 1.0]``: a bool among the numbers of a
    list was taken as 1 (``mode_probabilities([1.0, True, 100.0], ...)``)."""
    with pytest.raises(TypeError, match=r"uav must be .*a bool \(True\)"):
        um.mode_probabilities([[0.0, 0.0, 100.0], [0.0, 10.0, True]], DEV)
    with pytest.raises(TypeError, match="PU"):
        um.absorption([[0.1, True]], [[0.1, 0.2]], 1)
    with pytest.raises(TypeError, match="a bool"):
        um.marcum_q1([1.0, 2.0], [[0.5, False]])


def test_nesting_deeper_than_an_array_can_be_is_one_value_error():
    """5 000 levels of lists ended in a RecursionError; beyond NumPy's 64 dimensions it is
    refused by name."""
    x = 1.0
    for _ in range(5000):
        x = [x]
    with pytest.raises(ValueError, match="a is nested more than 64 levels deep"):
        um.marcum_q1(x, 1.0)


def test_wrong_types_elsewhere():
    with pytest.raises(TypeError, match="PU"):
        um.absorption([[True, False]], [[0.1, 0.2]], 1)
    with pytest.raises(TypeError, match="beta"):
        um.stp_air(UAV, DEV, True)
    with pytest.raises(TypeError, match="rewards"):
        um.utility([0.5, 1 + 1j], 0.9)
    with pytest.raises(TypeError, match="n_subchannels"):
        um.absorption([[0.1]], [[0.1]], True)


# ----------------------------------------------------------------------- on the ground
GROUND_USERS = [
    ("stp_u2d", lambda d: um.stp_u2d(UAV, d)),
    ("stp_cellular", lambda d: um.stp_cellular(UAV, d)),
    ("stp_total", lambda d: um.stp_total(UAV, d)),
    ("outage_u2d", lambda d: um.outage_u2d(UAV, d)),
    ("outage_cellular", lambda d: um.outage_cellular(UAV, d)),
    ("outage_total", lambda d: um.outage_total(UAV, d)),
    ("rate_sf_u2d", lambda d: um.rate_sf_u2d(UAV, d, 1.0)),
    ("rate_sf_cellular", lambda d: um.rate_sf_cellular(UAV, d, 1.0)),
    ("mode_probabilities", lambda d: um.mode_probabilities(UAV, d)),
    ("link_state", lambda d: um.link_state(UAV, d)),
    ("stp_ground", lambda d: um.stp_ground(d, 1.0)),
    ("ssp_frame", lambda d: um.ssp_frame(UAV, d)),
    ("ssp_cycle", lambda d: um.ssp_cycle(UAV, UAV, d)),
    ("cycle_state", lambda d: um.cycle_state([UAV], [UAV], [d], [DEV], um.Params(n_uavs=1))),
]


@pytest.mark.parametrize("name, call", GROUND_USERS, ids=[g[0] for g in GROUND_USERS])
def test_devices_and_targets_must_be_on_the_ground_everywhere(name, call):
    """v0.1.0 checked this only in cycle(); the STPs took a device at any height."""
    call(DEV)                                          # fine on the ground
    with pytest.raises(ValueError, match=r"must lie on the ground \(z = 0\)"):
        call([-350.0, -150.0, 1.5])


def test_stp_air_receiver_below_the_bs_antenna():
    p = um.Params()
    assert um.stp_air(UAV, p.bs_position, 2.0, p) == pytest.approx(
        um.stp_cellular(UAV, DEV, p) / um.stp_ground(DEV, 2.0, p), rel=1e-12)
    with pytest.raises(ValueError, match="0 <= z <= h_bs"):
        um.stp_air(UAV, [0.0, 0.0, 11.0], 2.0, p)


# ----------------------------------------------------------------------- huge arguments
def test_huge_finite_arguments_give_no_warnings():
    """v0.1.0 warned (overflow in the 3-D distance, inf - inf in a table) and could return
    NaN; every answer is now a finite probability, without warnings."""
    huge = np.array([[1e300, -1e300, 100.0], [0.0, 1e300, 300.0], [-1e150, 0.0, 22.6]])
    dev = np.array([[-1e300, 1e300, 0.0], [0.0, 0.0, 0.0], [1e150, 0.0, 0.0]])
    with warnings.catch_warnings(), np.errstate(all="raise"):
        warnings.simplefilter("error")
        for method in ("exact", "paper"):
            s = um.link_state(huge, dev, um.Params(), method)
            for arr in (s.p_u, s.p_c, s.outage_u, s.outage_c, s.mode_u, s.mode_c):
                assert np.all(np.isfinite(arr)) and np.all((arr >= 0) & (arr <= 1))
        assert um.stp_air(huge[0], dev[0], 1e300) == 0.0
        assert um.rate_sf_cellular(huge[1], dev[1], 1e300) == 0.0
        ssp = um.ssp_cycle(huge, huge[::-1], dev)
        assert np.all((ssp >= 0) & (ssp <= 1))
        res = um.cycle(huge, huge[::-1], dev, dev, um.Params(n_uavs=3, n_subchannels=1))
        assert np.all(np.isfinite(res.reward)) and np.all((res.reward >= 0) & (res.reward <= 1))
        assert um.marcum_q1(1.7e308, 1.7e308) == pytest.approx(0.5, abs=1e-6)


# ----------------------------------------------------------------------- the whole domain
@st.composite
def any_params(draw):
    return um.Params(
        p_uav_dbm=draw(st.floats(*POWER_DBM_RANGE)), p_bs_dbm=draw(st.floats(*POWER_DBM_RANGE)),
        noise_dbm=draw(st.floats(*NOISE_DBM_RANGE)), fc_ghz=draw(st.floats(*FC_GHZ_RANGE)),
        r_th=draw(st.floats(1e-300, R_TH_MAX)), rice_k_db=draw(st.floats(*RICE_K_DB_RANGE)),
        h_bs=draw(st.floats(1e-300, H_MODEL_MIN)),
        fading=draw(st.sampled_from(["paper", "power"])),
        rice_k_model=draw(st.sampled_from(["constant", "height"])))


heights = st.floats(H_MODEL_MIN, H_MODEL_MAX, exclude_min=True)
coords = st.one_of(st.floats(-1e4, 1e4), st.floats(-1e300, 1e300))


@settings(max_examples=60, deadline=None)
@given(any_params(), st.lists(st.tuples(coords, coords, heights, coords, coords),
                              min_size=1, max_size=6),
       st.sampled_from(["exact", "paper"]))
@example(  # found by hypothesis: a far device, where oa + pa * c_g rounded to 1 + 1 ulp
    p=um.Params(p_uav_dbm=7.0, p_bs_dbm=0.0, noise_dbm=-53.265625, fc_ghz=0.99999, h_bs=2.0,
                r_th=1e-10, fading="paper"),
    pts=[(0.0, 0.0, 23.0, 0.0, 0.0), (7799.0, 2079.5, 113.5, 0.0, 2744228.0)],
    method="exact")
def test_whole_validated_domain(p, pts, method):
    """Powers, noise, carrier, threshold, K, BS height and positions drawn across their
    whole validated domains: no exception, no warning, probabilities in [0, 1] and
    ``PU + PC = P_ts`` within SUM_TOL (exact) or as printed (paper: the same identity)."""
    a = np.array(pts)
    uav, dev = a[:, :3], np.column_stack([a[:, 3], a[:, 4], np.zeros(len(a))])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        s = um.link_state(uav, dev, p, method)
    arrs = (s.p_u, s.p_c, s.outage_u, s.outage_c, s.mode_u, s.mode_c)
    for arr in arrs:
        assert np.all(np.isfinite(arr)) and np.all((arr >= 0) & (arr <= 1))
    np.testing.assert_allclose(s.p_u + s.outage_u, 1.0, rtol=0, atol=SUM_TOL)
    np.testing.assert_allclose(s.p_c + s.outage_c, 1.0, rtol=0, atol=SUM_TOL)
    np.testing.assert_allclose(s.mode_u + s.mode_c, s.p_ts, rtol=0, atol=SUM_TOL)


# ----------------------------------------------------------------------- tables and cache
@pytest.mark.parametrize("k_db", np.linspace(RICE_K_DB_RANGE[0], RICE_K_DB_RANGE[1], 10))
def test_rice_tables_meet_their_tolerance_over_the_whole_k_range(k_db):
    t = kernel.rice_table(10 ** (k_db / 10))
    assert t.error_tails <= kernel.TABLE_TOL and t.error_pdf <= kernel.TABLE_TOL
    assert not t.values.flags.writeable


def test_table_cache_is_bounded():
    for i in range(kernel.RICE_TABLE_CACHE_SIZE + 5):
        kernel.rice_table(1.0 + i)
    info = kernel.rice_table.cache_info()
    assert info.currsize <= info.maxsize == kernel.RICE_TABLE_CACHE_SIZE


# ----------------------------------------------------------------------- results frozen
def test_result_types_are_frozen():
    p = um.Params(n_uavs=2, n_subchannels=1)
    g = topology.random_cycle(p, 0, wander=3)
    res = um.cycle(*g, p)
    for arr in (res.reward, res.pu, res.rank, res.positions):
        with pytest.raises(ValueError):
            arr.flat[0] = 0.0
    s = um.link_state(UAV, DEV)
    with pytest.raises(AttributeError):
        s.mode_u = 0.0
    cs = um.cycle_state(*g, p)
    with pytest.raises(ValueError):
        cs.pu[0, 0] = 0.0
    est = um.simulate_chain([[0.3]], [[0.2]], 1, 10, 0)
    with pytest.raises(ValueError):
        est.u2d[0] = 1.0


def test_chain_algorithm_is_named_algorithm_and_method_is_proposition_1():
    p = um.Params(n_uavs=2, n_subchannels=1)
    g = topology.random_cycle(p, 1, wander=3)
    a = um.cycle(*g, p, method="paper", algorithm="matrix")
    b = um.cycle(*g, p, "paper", "recursion")
    np.testing.assert_allclose(a.reward, b.reward, rtol=0, atol=CHAIN_TOL)
    assert um.absorption([[0.2]], [[0.1]], 1).algorithm == "recursion"
    with pytest.raises(TypeError, match="chain_method"):
        um.cycle(*g, p, chain_method="matrix")


def test_kernel_internal_error_check_is_not_reached_by_valid_input():
    """cycle()'s rounding clip raises only on an internal error (tested with a broken
    kernel in test_cycle.py); valid extremes pass through it."""
    p = um.Params(n_uavs=3, n_subchannels=1, p_bs_dbm=80.0, p_uav_dbm=-60.0)
    res = um.cycle(*topology.random_cycle(p, 5, wander=6), p)
    assert np.all(np.isfinite(res.reward))
    assert math.isfinite(float(inputs.PROB_SUM_TOL))
