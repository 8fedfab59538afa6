"""Tests of the inner Markov chain (u2dmarkov.markov.inner, .matrix) and its Monte Carlo
(u2dmarkov.markov.simulate).

Exact algorithms agree to ``EXACT_TOL``; hand-derived closed forms follow the model of
docs/model.md, "Inner chain" (allocation to the K best pending UAVs, ties to the lower
index; docs/errata.md, errata 4 and 6).  The Monte
Carlo is checked with a 5-sigma bound at a fixed seed.
"""
import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from u2dmarkov.markov.inner import Absorption, absorption, allocate
from u2dmarkov.markov.inputs import PROB_SUM_TOL
from u2dmarkov.markov.matrix import (MATRIX_MAX_BYTES, MATRIX_MAX_UAVS, ROW_SUM_TOL, format_matrix,
                                     inner_transition_matrices, matrix_dataframe, matrix_nbytes,
                                     state_labels)
from u2dmarkov.markov.simulate import ChainEstimate, simulate_chain

#: recursion vs matrix vs closed forms: both are exact, they differ by rounding only
EXACT_TOL = 1e-12
#: Monte Carlo bound: |mc - exact| <= Z_BOUND * se + MC_SLACK
Z_BOUND = 5.0
MC_SLACK = 1e-12

# Dyadic grid: sums are exact in binary, so equal scores are true ties.
GRID = [0.0, 0.125, 0.25, 0.375, 0.5]


@st.composite
def chains(draw, max_n=7, max_t=4, grid=True):
    n = draw(st.integers(1, max_n))
    t = draw(st.integers(1, max_t))
    k = draw(st.integers(1, max_n + 2))
    if grid:
        vals = st.sampled_from(GRID)
        pu = np.array(draw(st.lists(vals, min_size=n * t, max_size=n * t))).reshape(t, n)
        pc = np.array(draw(st.lists(vals, min_size=n * t, max_size=n * t))).reshape(t, n)
    else:
        unit = st.floats(0.0, 1.0)
        w = np.array(draw(st.lists(unit, min_size=n * t, max_size=n * t))).reshape(t, n)
        a = np.array(draw(st.lists(unit, min_size=n * t, max_size=n * t))).reshape(t, n)
        pu, pc = w * a, w * (1.0 - a)
        assume(np.all(pu + pc <= 1.0))
    return pu, pc, k


def assert_same(a, b, tol=EXACT_TOL):
    for name in ("u2d", "cellular", "failed"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=tol,
                                   err_msg=name)


def random_chain(rng, t, n, scale=1.0):
    w = rng.random((t, n)) * scale
    a = rng.random((t, n))
    return w * a, w * (1.0 - a)


@st.composite
def boundary_chains(draw, max_n=6, max_t=3):
    """Chains at the edge of the domain: many UAVs with ``PU + PC = 1`` to rounding, where
    ``failed = 1 - u2d - cellular`` fell a few ulps below 0 (179 of 300 random calls)."""
    n, t = draw(st.integers(1, max_n)), draw(st.integers(1, max_t))
    k = draw(st.integers(1, max_n + 1))
    pu = np.array(draw(st.lists(st.floats(0.0, 1.0), min_size=n * t, max_size=n * t)))
    full = np.array(draw(st.lists(st.booleans(), min_size=n * t, max_size=n * t)))
    frac = np.array(draw(st.lists(st.floats(0.0, 1.0), min_size=n * t, max_size=n * t)))
    pc = (1.0 - pu) * np.where(full, 1.0, frac)
    return pu.reshape(t, n), pc.reshape(t, n), k


@settings(deadline=None)
@given(boundary_chains())
def test_absorption_probabilities_are_exactly_in_the_unit_interval(case):
    pu, pc, k = case
    for algorithm in ("recursion", "matrix"):
        r = absorption(pu, pc, k, algorithm=algorithm)
        for name in ("u2d", "cellular", "failed"):
            x = getattr(r, name)
            assert np.all((x >= 0.0) & (x <= 1.0)), (algorithm, name, x)
        np.testing.assert_allclose(r.u2d + r.cellular + r.failed, 1.0, rtol=0, atol=EXACT_TOL)


# ----------------------------------------------------------------- recursion == matrix
@settings(deadline=None)
@given(chains())
def test_recursion_equals_matrix_with_ties(case):
    pu, pc, k = case
    assert_same(absorption(pu, pc, k), absorption(pu, pc, k, algorithm="matrix"))


@settings(deadline=None)
@given(chains(grid=False))
def test_recursion_equals_matrix_generic(case):
    pu, pc, k = case
    rec = absorption(pu, pc, k)
    assert_same(rec, absorption(pu, pc, k, algorithm="matrix"))
    np.testing.assert_allclose(rec.u2d + rec.cellular + rec.failed, 1.0, atol=EXACT_TOL)


@settings(deadline=None, max_examples=30)
@given(chains(max_n=6))
def test_matrix_rows_stochastic_and_sparse(case):
    pu, pc, k = case
    n = pu.shape[1]
    mats = inner_transition_matrices(pu, pc, k)
    assert len(mats) == pu.shape[0]
    for m in mats:
        assert isinstance(m, sp.csr_matrix) and m.shape == (3 ** n, 3 ** n)
        np.testing.assert_allclose(np.asarray(m.sum(axis=1)).ravel(), 1.0, atol=ROW_SUM_TOL)
        assert m.getnnz(axis=1).max() <= 3 ** min(k, n)
        assert m.data.min() >= 0.0


def test_padding_with_unservable_uavs_changes_nothing():
    """Zero-probability UAVs never change the others; exercises both set-up paths."""
    rng = np.random.default_rng(3)
    pu, pc = random_chain(rng, 3, 6)
    ref = absorption(pu, pc, 2, algorithm="matrix")
    for n_total in (40, 1000):  # Python set-up with compaction / NumPy set-up
        idx = np.sort(rng.choice(n_total, size=6, replace=False))
        PU, PC = np.zeros((3, n_total)), np.zeros((3, n_total))
        PU[:, idx], PC[:, idx] = pu, pc
        got = absorption(PU, PC, 2)
        np.testing.assert_allclose(got.u2d[idx], ref.u2d, atol=EXACT_TOL)
        np.testing.assert_allclose(got.cellular[idx], ref.cellular, atol=EXACT_TOL)
        rest = np.setdiff1d(np.arange(n_total), idx)
        assert np.all(got.failed[rest] == 1.0)


# ----------------------------------------------------------------- hand-derived cases
def test_single_uav():
    pu = np.array([[0.3], [0.5], [0.25]])
    pc = np.array([[0.2], [0.1], [0.5]])
    # served every frame: succeed at t after failing all earlier frames
    u2d = 0.3 + 0.5 * 0.5 + 0.5 * 0.4 * 0.25
    cell = 0.2 + 0.5 * 0.1 + 0.5 * 0.4 * 0.5
    for method in ("recursion", "matrix"):
        r = absorption(pu, pc, 1, algorithm=method)
        np.testing.assert_allclose([r.u2d[0], r.cellular[0], r.failed[0]],
                                   [u2d, cell, 1 - u2d - cell], atol=EXACT_TOL)


@pytest.mark.parametrize("method", ["recursion", "matrix"])
def test_two_uavs_one_subchannel_same_leader(method):
    # frame 1 scores (0.3, 0.7), frame 2 scores (0.6, 0.8): UAV 1 leads in both frames
    pu = np.array([[0.2, 0.5], [0.4, 0.5]])
    pc = np.array([[0.1, 0.2], [0.2, 0.3]])
    s = pu + pc
    r = absorption(pu, pc, 1, algorithm=method)
    # UAV 1: served in frame 1; if it failed it is still the best in frame 2
    np.testing.assert_allclose(r.u2d[1], pu[0, 1] + (1 - s[0, 1]) * pu[1, 1], atol=EXACT_TOL)
    np.testing.assert_allclose(r.cellular[1], pc[0, 1] + (1 - s[0, 1]) * pc[1, 1],
                               atol=EXACT_TOL)
    # UAV 0: served only in frame 2 and only if UAV 1 succeeded in frame 1
    np.testing.assert_allclose(r.u2d[0], s[0, 1] * pu[1, 0], atol=EXACT_TOL)
    np.testing.assert_allclose(r.cellular[0], s[0, 1] * pc[1, 0], atol=EXACT_TOL)


@pytest.mark.parametrize("method", ["recursion", "matrix"])
def test_two_uavs_one_subchannel_leader_changes(method):
    # frame 1 scores (0.3, 0.7): UAV 1 served; frame 2 scores (0.6, 0.4): UAV 0 served
    # whether or not UAV 1 succeeded
    pu = np.array([[0.2, 0.5], [0.4, 0.3]])
    pc = np.array([[0.1, 0.2], [0.2, 0.1]])
    r = absorption(pu, pc, 1, algorithm=method)
    np.testing.assert_allclose(r.u2d, [pu[1, 0], pu[0, 1]], atol=EXACT_TOL)
    np.testing.assert_allclose(r.cellular, [pc[1, 0], pc[0, 1]], atol=EXACT_TOL)


@pytest.mark.parametrize("method", ["recursion", "matrix"])
def test_two_uavs_tie_goes_to_lower_index(method):
    pu = np.array([[0.25, 0.5]])
    pc = np.array([[0.5, 0.25]])  # both score 0.75 exactly
    r = absorption(pu, pc, 1, algorithm=method)
    np.testing.assert_allclose(r.u2d, [0.25, 0.0], atol=EXACT_TOL)
    np.testing.assert_allclose(r.failed, [0.25, 1.0], atol=EXACT_TOL)


@pytest.mark.parametrize("method", ["recursion", "matrix"])
def test_two_uavs_two_subchannels(method):
    pu = np.array([[0.2, 0.5], [0.4, 0.3]])
    pc = np.array([[0.1, 0.2], [0.2, 0.1]])
    s = pu + pc
    r = absorption(pu, pc, 2, algorithm=method)
    # no competition: each UAV on its own
    np.testing.assert_allclose(r.u2d, pu[0] + (1 - s[0]) * pu[1], atol=EXACT_TOL)
    np.testing.assert_allclose(r.cellular, pc[0] + (1 - s[0]) * pc[1], atol=EXACT_TOL)


# The paper's example (Fig. 4): N = 3, K = 1, T_t = 2.  Frame 1 scores (0.5, 0.8, 0.2):
# UAV 2 (index 1) is served.  Frame 2 scores (0.75, 0.875, 0.75): UAV 2 leads again; if it
# has left, UAVs 1 and 3 tie at 0.75 and UAV 1 (index 0) wins.
PAPER_PU = np.array([[0.3, 0.5, 0.1], [0.5, 0.5, 0.25]])
PAPER_PC = np.array([[0.2, 0.3, 0.1], [0.25, 0.375, 0.5]])


@pytest.mark.parametrize("method", ["recursion", "matrix"])
def test_paper_example_closed_form(method):
    pu, pc = PAPER_PU, PAPER_PC
    s = pu + pc
    r = absorption(pu, pc, 1, algorithm=method)
    u2d = [s[0, 1] * pu[1, 0], pu[0, 1] + (1 - s[0, 1]) * pu[1, 1], 0.0]
    cell = [s[0, 1] * pc[1, 0], pc[0, 1] + (1 - s[0, 1]) * pc[1, 1], 0.0]
    np.testing.assert_allclose(r.u2d, u2d, atol=EXACT_TOL)
    np.testing.assert_allclose(r.cellular, cell, atol=EXACT_TOL)
    np.testing.assert_allclose(r.failed, 1 - np.add(u2d, cell), atol=EXACT_TOL)


def test_paper_example_matrix_entries_and_labels():
    labels = state_labels(3)
    assert len(labels) == 27 and labels[0] == "(0,0,0)" and labels[5] == "(0,1,2)"
    m0, m1 = inner_transition_matrices(PAPER_PU, PAPER_PC, 1)
    at = {lab: i for i, lab in enumerate(labels)}
    row = m0[at["(0,0,0)"]].toarray().ravel()
    expect = np.zeros(27)
    expect[[at["(0,0,0)"], at["(0,1,0)"], at["(0,2,0)"]]] = [0.2, 0.5, 0.3]
    np.testing.assert_allclose(row, expect, atol=EXACT_TOL)
    # frame 2 from (0,1,0): UAVs 1 and 3 tie, UAV 1 is served (Table II row 0 for it)
    row = m1[at["(0,1,0)"]].toarray().ravel()
    expect = np.zeros(27)
    expect[[at["(0,1,0)"], at["(1,1,0)"], at["(2,1,0)"]]] = [0.25, 0.5, 0.25]
    np.testing.assert_allclose(row, expect, atol=EXACT_TOL)
    # absorbing states
    assert m0[at["(1,2,1)"], at["(1,2,1)"]] == 1.0
    text = format_matrix(m0, labels, rows=["(0,0,0)"])
    assert text.startswith("(0,0,0) -> (0,0,0): 0.2, (0,1,0): 0.5, (0,2,0): 0.3")
    assert format_matrix(m0, labels).count("\n") == 26
    df = matrix_dataframe(m0, labels)
    assert df.shape == (27, 27) and df.loc["(0,0,0)", "(0,1,0)"] == 0.5


# ----------------------------------------------------------------- structural properties
@settings(deadline=None)
@given(chains(max_n=6, grid=False))
def test_no_competition_closed_form(case):
    pu, pc, _ = case
    n = pu.shape[1]
    survive = np.cumprod(1 - (pu + pc), axis=0)
    before = np.vstack([np.ones((1, n)), survive[:-1]])  # prod_{s<t} (1 - P_ts(s))
    for k in (n, n + 3):
        r = absorption(pu, pc, k)
        np.testing.assert_allclose(r.u2d, (before * pu).sum(axis=0), atol=EXACT_TOL)
        np.testing.assert_allclose(r.cellular, (before * pc).sum(axis=0), atol=EXACT_TOL)
        np.testing.assert_allclose(r.success, 1 - survive[-1], atol=EXACT_TOL)


@settings(deadline=None)
@given(chains(max_n=7, grid=False), st.randoms(use_true_random=False))
def test_permutation_equivariance(case, rnd):
    pu, pc, k = case
    s = pu + pc
    assume(all(len(set(row)) == len(row) for row in s.tolist()))  # distinct scores
    perm = np.array(rnd.sample(range(pu.shape[1]), pu.shape[1]))
    a = absorption(pu, pc, k)
    b = absorption(pu[:, perm], pc[:, perm], k)
    for name in ("u2d", "cellular", "failed"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name)[perm], atol=EXACT_TOL)


@settings(deadline=None)
@given(chains(max_n=7, grid=True))
def test_success_non_decreasing_in_k(case):
    pu, pc, _ = case
    n = pu.shape[1]
    prev = absorption(pu, pc, 1).success
    for k in range(2, n + 2):
        cur = absorption(pu, pc, k).success
        assert np.all(cur >= prev - EXACT_TOL)
        prev = cur


def test_large_n_exact_and_cheap():
    rng = np.random.default_rng(7)
    pu, pc = random_chain(rng, 4, 1000)
    r = absorption(pu, pc, 4)
    np.testing.assert_allclose(r.u2d + r.cellular + r.failed, 1.0, atol=EXACT_TOL)
    # at most K T_t (T_t+1)/2 = 40 UAVs can ever be served
    assert np.count_nonzero(r.success) <= 40
    assert r.success.sum() <= 4 * 4 + EXACT_TOL  # at most K successes a frame


def test_result_is_frozen_and_read_only():
    r = absorption(PAPER_PU, PAPER_PC, 1)
    assert isinstance(r, Absorption) and r.algorithm == "recursion"
    with pytest.raises(AttributeError):
        r.u2d = np.zeros(3)
    with pytest.raises(ValueError):
        r.u2d[0] = 1.0


# ----------------------------------------------------------------- allocation
def test_allocate_basic_and_ties():
    s = [0.5, 0.9, 0.5, 0.7]
    assert allocate(s, [True] * 4, 2).tolist() == [False, True, False, True]
    assert allocate(s, [True, False, True, False], 1).tolist() == [True, False, False, False]
    assert allocate(s, [True, False, True, False], 5).tolist() == [True, False, True, False]
    assert allocate(s, [False] * 4, 2).tolist() == [False] * 4


def test_allocate_broadcasts_over_rows():
    rng = np.random.default_rng(0)
    scores = rng.choice([0.0, 0.25, 0.5], size=6)
    pending = rng.random((50, 6)) < 0.6
    batch = allocate(scores, pending, 2)
    assert batch.shape == (50, 6)
    for row, p in zip(batch, pending):
        assert np.array_equal(row, allocate(scores, p, 2))
        assert row.sum() == min(2, p.sum()) and not np.any(row & ~p)
    per_row = allocate(np.tile(scores, (50, 1)), pending, 2)  # 2-D scores path
    assert np.array_equal(per_row, batch)


def test_allocate_validation():
    with pytest.raises(TypeError, match="pending"):
        allocate([0.1, 0.2], [1, 0], 1)
    with pytest.raises(ValueError, match="scores must be finite"):
        allocate([np.nan, 0.2], [True, True], 1)
    with pytest.raises(ValueError, match="n_subchannels"):
        allocate([0.1, 0.2], [True, True], 0)
    with pytest.raises(ValueError, match="last axis"):
        allocate([0.1, 0.2], [[True], [False]], 1)


# ----------------------------------------------------------------- validation of absorption
GOOD_PU = [[0.2, 0.3]]
GOOD_PC = [[0.1, 0.4]]


def test_rejects_pu_not_2d():
    with pytest.raises(ValueError, match="PU must be 2-D"):
        absorption([0.2, 0.3], [[0.1, 0.4]], 1)


def test_rejects_pc_not_2d():
    with pytest.raises(ValueError, match="PC must be 2-D"):
        absorption(GOOD_PU, [[[0.1, 0.4]]], 1)


def test_rejects_different_shapes():
    with pytest.raises(ValueError, match="same shape"):
        absorption(GOOD_PU, [[0.1, 0.4, 0.1]], 1)


def test_rejects_non_numeric():
    with pytest.raises(TypeError, match="PC must be array-like of real numbers"):
        absorption(GOOD_PU, [["a", "b"]], 1)


def test_rejects_empty():
    with pytest.raises(ValueError, match="at least one frame"):
        absorption(np.zeros((0, 2)), np.zeros((0, 2)), 1)


@pytest.mark.parametrize("bad", [-0.1, 1.5, np.nan, np.inf])
def test_rejects_pu_out_of_range_or_non_finite(bad):
    with pytest.raises(ValueError, match=r"PU must be probabilities in \[0, 1\]"):
        absorption([[0.2, bad]], GOOD_PC, 1)


@pytest.mark.parametrize("bad", [-1e-300, 1.0000001, np.nan, -np.inf])
def test_rejects_pc_out_of_range_or_non_finite(bad):
    with pytest.raises(ValueError, match=r"PC must be probabilities in \[0, 1\]"):
        absorption(GOOD_PU, [[bad, 0.4]], 1)


def test_rejects_sum_above_one_beyond_tolerance():
    with pytest.raises(ValueError, match=r"PU \+ PC must be <= 1.*frame 0, UAV 1"):
        absorption([[0.2, 0.6]], [[0.1, 0.4 + 1e-12]], 1)


def test_accepts_sum_above_one_within_rounding():
    pu = 0.5
    pc = np.nextafter(np.nextafter(0.5, 1.0), 1.0)  # 2 ulps above 0.5: sum = 1 + eps
    assert 1.0 < pu + pc <= 1.0 + PROB_SUM_TOL
    for method in ("recursion", "matrix"):
        r = absorption([[pu]], [[pc]], 1, algorithm=method)
        assert abs(r.failed[0]) <= PROB_SUM_TOL


@pytest.mark.parametrize("k", [1.5, True, np.bool_(True), "2", None])
def test_rejects_non_integer_k(k):
    with pytest.raises(TypeError, match="n_subchannels must be an integer"):
        absorption(GOOD_PU, GOOD_PC, k)


@pytest.mark.parametrize("k", [0, -2])
def test_rejects_k_below_one(k):
    with pytest.raises(ValueError, match="n_subchannels must be an integer >= 1"):
        absorption(GOOD_PU, GOOD_PC, k)


def test_accepts_numpy_integer_k():
    a = absorption(GOOD_PU, GOOD_PC, np.int64(1))
    assert_same(a, absorption(GOOD_PU, GOOD_PC, 1))


def test_rejects_unknown_algorithm():
    with pytest.raises(ValueError, match="algorithm must be one of"):
        absorption(GOOD_PU, GOOD_PC, 1, algorithm="exact")
    with pytest.raises(TypeError, match="method"):     # v0.1.0's name is gone (issue 9)
        absorption(GOOD_PU, GOOD_PC, 1, method="recursion")


def test_matrix_refuses_too_many_uavs():
    n = MATRIX_MAX_UAVS + 1
    with pytest.raises(ValueError, match=r"N <= MATRIX_MAX_UAVS.*algorithm=\"recursion\""):
        absorption(np.full((1, n), 0.1), np.full((1, n), 0.1), 1, algorithm="matrix")


def test_matrix_refuses_over_memory_budget():
    n, k, t = 14, 14, 4
    assert matrix_nbytes(n, k, t) > MATRIX_MAX_BYTES
    pu = np.full((t, n), 0.1)
    with pytest.raises(ValueError, match=r"GiB.*MATRIX_MAX_BYTES.*algorithm=\"recursion\""):
        inner_transition_matrices(pu, pu, k)
    with pytest.raises(ValueError, match="MATRIX_MAX_BYTES"):
        absorption(pu, pu, k, algorithm="matrix")
    absorption(pu, pu, k)  # the recursion has no such limit


def test_matrix_nbytes_matches_built_matrices():
    rng = np.random.default_rng(2)
    pu, pc = random_chain(rng, 2, 5, scale=0.9)
    pu += 0.01  # no zero entries to drop
    mats = inner_transition_matrices(pu, pc, 2)
    built = sum(m.data.nbytes + m.indices.nbytes + m.indptr.nbytes for m in mats)
    assert built == matrix_nbytes(5, 2, 2)


# ----------------------------------------------------------------- Monte Carlo
def test_monte_carlo_matches_recursion():
    rng = np.random.default_rng(11)
    pu, pc = random_chain(rng, 2, 10)  # the paper's size: N = 10, K = 2, T_t = 2
    exact = absorption(pu, pc, 2)
    n_runs = 40_000
    est = simulate_chain(pu, pc, 2, n_runs, np.random.default_rng(2024))
    assert isinstance(est, ChainEstimate) and est.n_runs == n_runs
    for name in ("u2d", "cellular", "failed"):
        p = getattr(exact, name)
        se = np.maximum(getattr(est, name + "_se"), np.sqrt(p * (1 - p) / n_runs))
        assert np.all(np.abs(getattr(est, name) - p) <= Z_BOUND * se + MC_SLACK), name
    np.testing.assert_allclose(est.u2d + est.cellular + est.failed, 1.0, atol=1e-12)


def test_monte_carlo_ties_and_chunks():
    # exact ties in the scores, and more runs than one chunk (_CHUNK_CELLS // N)
    pu = np.array([[0.25, 0.5, 0.25], [0.5, 0.25, 0.5]])
    pc = np.array([[0.5, 0.25, 0.5], [0.25, 0.5, 0.25]])
    exact = absorption(pu, pc, 1)
    n_runs = 800_000
    est = simulate_chain(pu, pc, 1, n_runs, np.random.default_rng(5))
    for name in ("u2d", "cellular", "failed"):
        p = getattr(exact, name)
        se = np.maximum(getattr(est, name + "_se"), np.sqrt(p * (1 - p) / n_runs))
        assert np.all(np.abs(getattr(est, name) - p) <= Z_BOUND * se + MC_SLACK), name


def test_monte_carlo_same_seed_same_result():
    pu, pc = random_chain(np.random.default_rng(1), 3, 5)
    a = simulate_chain(pu, pc, 2, 5000, np.random.default_rng(99))
    b = simulate_chain(pu, pc, 2, 5000, np.random.default_rng(99))
    c = simulate_chain(pu, pc, 2, 5000, np.random.default_rng(100))
    for name in ("u2d", "cellular", "failed", "u2d_se"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.u2d, c.u2d)


@pytest.mark.parametrize("rng", [None, np.random.RandomState(0), 1.5, True])
def test_monte_carlo_rejects_non_generator(rng):
    with pytest.raises(TypeError, match="rng must be a numpy.random.Generator"):
        simulate_chain(GOOD_PU, GOOD_PC, 1, 10, rng)


def test_monte_carlo_takes_a_seed_or_seed_sequence():
    a = simulate_chain(GOOD_PU, GOOD_PC, 1, 500, 42)
    b = simulate_chain(GOOD_PU, GOOD_PC, 1, 500, np.random.default_rng(42))
    c = simulate_chain(GOOD_PU, GOOD_PC, 1, 500, np.random.SeedSequence(42))
    np.testing.assert_array_equal(a.u2d, b.u2d)
    np.testing.assert_array_equal(a.u2d, c.u2d)


def test_monte_carlo_validates_runs_and_inputs():
    g = np.random.default_rng(0)
    with pytest.raises(ValueError, match="n_runs"):
        simulate_chain(GOOD_PU, GOOD_PC, 1, 0, g)
    with pytest.raises(TypeError, match="n_runs"):
        simulate_chain(GOOD_PU, GOOD_PC, 1, 10.0, g)
    with pytest.raises(ValueError, match=r"PU \+ PC"):
        simulate_chain([[0.6]], [[0.6]], 1, 10, g)


# ---- explicit ranking scores (cycle() ranks by the outage, not by PU + PC) -------------
def test_scores_decide_the_order_only():
    """Two UAVs, K = 1, one frame: the score picks who is served; PU/PC stay the outcome."""
    pu, pc = np.array([[0.3, 0.6]]), np.array([[0.1, 0.2]])
    by_default = absorption(pu, pc, 1)
    flipped = absorption(pu, pc, 1, scores=[[1.0, 0.0]])   # UAV 0 ranked first
    np.testing.assert_array_equal(by_default.u2d, [0.0, 0.6])
    np.testing.assert_array_equal(flipped.u2d, [0.3, 0.0])
    np.testing.assert_array_equal(flipped.cellular, [0.1, 0.0])
    same = absorption(pu, pc, 1, scores=pu + pc)
    np.testing.assert_array_equal(same.u2d, by_default.u2d)


@given(st.integers(1, 5), st.integers(1, 3), st.integers(1, 4), st.integers(0, 2**32 - 1))
def test_scores_recursion_equals_matrix(n, t_t, k, seed):
    rng = np.random.default_rng(seed)
    pu = rng.random((t_t, n)) * 0.6
    pc = rng.random((t_t, n)) * 0.4
    scores = rng.choice([0.0, 0.5, 1.0], (t_t, n))          # ties included
    a = absorption(pu, pc, k, "recursion", scores)
    b = absorption(pu, pc, k, "matrix", scores)
    for f in ("u2d", "cellular", "failed"):
        np.testing.assert_allclose(getattr(a, f), getattr(b, f), rtol=0, atol=1e-12)


def test_scores_validation():
    pu, pc = np.array([[0.3, 0.6]]), np.array([[0.1, 0.2]])
    with pytest.raises(ValueError, match="scores must have the shape"):
        absorption(pu, pc, 1, scores=[0.0, 1.0])
    with pytest.raises(ValueError, match="scores must be finite"):
        absorption(pu, pc, 1, scores=[[np.nan, 1.0]])
