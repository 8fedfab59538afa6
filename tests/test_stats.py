"""u2dmarkov.results.stats: the two readings' intervals against scipy and a plain
re-derivation, their coverage by seeded Monte Carlo, Holm against a by-hand computation
and its family-wise error by Monte Carlo, exact sides, conjunctions and universal claims."""
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import stats as sps

from analysis.common import VERDICTS, Verdict
from u2dmarkov.results import stats as S

#: Agreement with scipy / a re-derivation: both are the same closed form in float64, so
#: they agree to rounding (a few ulps of values of order 1-100).
REL = 1e-9
#: Monte Carlo coverage: replications, and the z-bound on |coverage - 0.95| (the binomial
#: standard error sqrt(0.95 * 0.05 / 2000) = 0.0049; 4 of them: a false alarm about once in
#: 16 000 seeds).  Welch-Satterthwaite is approximate, but for normal data its coverage is
#: within ~0.005 of nominal at these sizes, well inside the bound; the random reading's
#: t-interval is exact for normal per-topology differences.
MC_REPS = 2000
MC_Z = 4.0
#: Bootstrap vs t at n = 200 per sample: both approximate the same normal interval; the
#: bootstrap's quantiles from 9 999 resamples carry ~1-2 % Monte Carlo error in the width.
BOOT_REL = 0.05

values = st.lists(st.floats(-100, 100, allow_nan=False, width=32), min_size=2, max_size=12)


def _spread(x):
    return np.ptp(np.asarray(x)) > 1e-3


def _se(p, n):
    return math.sqrt(p * (1 - p) / n)


# --------------------------------------------------------------------------- fixed reading
@given(values, values)
def test_one_topology_equals_scipy_welch(a, b):
    if not (_spread(a) or _spread(b)):
        return                     # both constant: scipy's t-test is undefined (0 / 0)
    d = S.paired_difference({0: a}, {0: b}, reading="fixed")
    t = sps.ttest_ind(a, b, equal_var=False)
    ci = t.confidence_interval(0.95)
    assert d.estimate == pytest.approx(np.mean(a) - np.mean(b), rel=REL, abs=1e-9)
    assert d.low == pytest.approx(ci.low, rel=REL, abs=1e-9)
    assert d.high == pytest.approx(ci.high, rel=REL, abs=1e-9)
    assert d.p == pytest.approx(t.pvalue, rel=1e-7, abs=1e-12)
    assert (d.n_a, d.n_b, d.n_topologies, d.reading) == (len(a), len(b), 1, "fixed")


def _rederive(a, b, exact_b=False):
    """The formula written out with loops, math and scipy's t quantile."""
    tops = list(a)
    T = len(tops)
    est = sum(sum(a[t]) / len(a[t]) - sum(b[t]) / len(b[t]) for t in tops) / T
    comps = []
    for g, exact in ((a, False), (b, exact_b)):
        for t in tops:
            x = list(g[t])
            n = len(x)
            if exact:
                continue
            m = sum(x) / n
            s2 = sum((xi - m) ** 2 for xi in x) / (n - 1)
            comps.append((s2 / (n * T * T), n))
    var = sum(v for v, _ in comps)
    df = var ** 2 / sum(v * v / (n - 1) for v, n in comps)
    h = sps.t.ppf(0.975, df) * math.sqrt(var)
    return est, est - h, est + h, df


@given(st.lists(st.tuples(values, values), min_size=2, max_size=5), st.booleans())
def test_several_topologies_equal_a_plain_rederivation(pairs, exact_b):
    a = {t: p[0] for t, p in enumerate(pairs)}
    b = {t: ([p[1][0]] if exact_b else p[1]) for t, p in enumerate(pairs)}
    if not any(_spread(x) for x in a.values()) and (exact_b or not any(
            _spread(x) for x in b.values())):
        return
    d = S.paired_difference(a, b, exact_b=exact_b, reading="fixed")
    est, lo, hi, df = _rederive(a, b, exact_b)
    assert d.estimate == pytest.approx(est, rel=REL, abs=1e-9)
    assert d.low == pytest.approx(lo, rel=REL, abs=1e-9)
    assert d.high == pytest.approx(hi, rel=REL, abs=1e-9)
    assert d.df == pytest.approx(df, rel=1e-7)
    assert d.n_b == (len(pairs) if exact_b else sum(len(p[1]) for p in pairs))


# --------------------------------------------------------------------------- random reading
@given(st.lists(st.tuples(values, values), min_size=2, max_size=8), st.booleans())
def test_random_reading_equals_scipy_one_sample_t_over_topologies(pairs, exact_b):
    """Two-stage: the per-topology mean differences, then scipy.stats.ttest_1samp's
    interval and p-value (T - 1 df)."""
    a = {t: p[0] for t, p in enumerate(pairs)}
    b = {t: ([p[1][0]] if exact_b else p[1]) for t, p in enumerate(pairs)}
    d_t = np.array([np.mean(a[t]) - np.mean(b[t]) for t in a])
    if np.ptp(d_t) <= 1e-6 * max(1.0, np.abs(d_t).max()):
        return                     # no spread over topologies: no interval (tested below)
    d = S.paired_difference(a, b, exact_b=exact_b)
    t = sps.ttest_1samp(d_t, 0.0)
    ci = t.confidence_interval(0.95)
    assert d.reading == "random" and d.df == len(pairs) - 1
    assert d.estimate == pytest.approx(d_t.mean(), rel=REL, abs=1e-9)
    assert d.low == pytest.approx(ci.low, rel=REL, abs=1e-9)
    assert d.high == pytest.approx(ci.high, rel=REL, abs=1e-9)
    assert d.p == pytest.approx(t.pvalue, rel=1e-7, abs=1e-12)


def test_random_reading_clusters_average_within_a_topology_first():
    a = {(0, 1): [1.0, 2.0], (0, 2): [3.0], (1, 1): [5.0], (1, 2): [4.0, 6.0],
         (2, 1): [2.0], (2, 2): [2.5]}
    b = {k: [0.0] for k in a}
    d = S.paired_difference(a, b, exact_b=True, cluster=lambda k: k[0])
    per_top = [np.mean([1.5, 3.0]), np.mean([5.0, 5.0]), np.mean([2.0, 2.5])]
    ci = sps.ttest_1samp(per_top, 0.0).confidence_interval(0.95)
    assert d.n_topologies == 3 and d.df == 2
    assert (d.low, d.high) == pytest.approx((ci.low, ci.high), rel=REL)


def test_random_reading_without_spread_or_with_one_topology_has_no_interval():
    one = S.paired_difference({0: [1.0, 2.0]}, {0: [0.0]}, exact_b=True)
    assert not one.has_interval and "one topology" in one.reason
    flat = S.paired_difference({0: [2.0], 1: [3.0]}, {0: [1.0], 1: [2.0]}, exact_a=True,
                               exact_b=True)
    assert not flat.has_interval and "all equal" in flat.reason
    assert S.verdict(flat, ">") == "inconclusive"


def _coverage(reading, rng, n_a, n_b, exact_b, topologies):
    """Fraction of MC_REPS replications whose interval covers the reading's estimand:
    random -- topology means drawn afresh each replication from the population, the
    estimand the population's mean difference; fixed -- the same topologies, the estimand
    their mean difference."""
    T = topologies
    pop_a, pop_b, tau = 12.0, 11.0, 3.0
    fixed_a = pop_a + tau * np.sin(np.arange(T))
    fixed_b = pop_b + tau * np.cos(np.arange(T))
    sd_a = 1.0 + 0.5 * np.arange(T) % 2.0
    sd_b = 2.0 - 0.3 * (np.arange(T) % 3)
    hits = 0
    for _ in range(MC_REPS):
        if reading == "random":
            mu_a = pop_a + tau * rng.standard_normal(T)
            mu_b = mu_a - (pop_a - pop_b) + 0.5 * tau * rng.standard_normal(T)
            true = pop_a - pop_b
        else:
            mu_a, mu_b = fixed_a, fixed_b
            true = float(np.mean(mu_a - mu_b))
        a = {t: rng.normal(mu_a[t], sd_a[t], n_a) for t in range(T)}
        b = ({t: [mu_b[t]] for t in range(T)} if exact_b else
             {t: rng.normal(mu_b[t], sd_b[t], n_b) for t in range(T)})
        d = S.paired_difference(a, b, exact_b=exact_b, reading=reading)
        hits += d.low <= true <= d.high
    return hits / MC_REPS


@pytest.mark.parametrize("reading, n_a, n_b, exact_b, T", [
    ("fixed", 5, 5, False, 3), ("fixed", 5, 1, True, 3), ("fixed", 3, 8, False, 3),
    ("random", 3, 3, False, 3), ("random", 3, 1, True, 10), ("random", 1, 1, False, 5)])
def test_coverage_by_monte_carlo(reading, n_a, n_b, exact_b, T):
    """2000 seeded replications; each reading's interval covers its estimand in 95 % of
    them, within the z-bound."""
    rng = np.random.default_rng(np.random.SeedSequence([20261215, n_a, n_b, T]))
    cov = _coverage(reading, rng, n_a, n_b, exact_b, T)
    assert abs(cov - 0.95) <= MC_Z * _se(0.95, MC_REPS), cov


def test_the_fixed_reading_does_not_cover_random_layouts():
    """Why the verdicts use the random reading: with 3 topologies drawn afresh, the
    seeds-only interval misses the population's difference far more often than 5 %."""
    rng = np.random.default_rng(np.random.SeedSequence(77))
    T, hits = 3, 0
    for _ in range(MC_REPS // 4):
        mu = 10 + 3.0 * rng.standard_normal(T)
        a = {t: rng.normal(mu[t], 1.0, 5) for t in range(T)}
        b = {t: [10.0] for t in range(T)}
        d = S.paired_difference(a, b, exact_b=True, reading="fixed")
        hits += d.low <= 0.0 <= d.high
    assert hits / (MC_REPS // 4) < 0.6


def test_mean_interval_is_the_one_sample_t_interval():
    x = [3.0, 5.5, 4.25, 7.0, 4.0]
    m = S.mean_interval({0: x}, reading="fixed")
    lo, hi = sps.t.interval(0.95, len(x) - 1, loc=np.mean(x), scale=sps.sem(x))
    assert (m.low, m.high) == pytest.approx((lo, hi), rel=REL)
    means = {t: [v, v + 1.0] for t, v in enumerate(x)}
    r = S.mean_interval(means)
    lo, hi = sps.t.interval(0.95, len(x) - 1, loc=np.mean(x) + 0.5, scale=sps.sem(x))
    assert (r.low, r.high) == pytest.approx((lo, hi), rel=REL) and r.n_b == 0


# --------------------------------------------------------------------------- bootstrap
def test_bootstrap_is_seeded_stratified_and_close_to_t_for_large_samples():
    rng = np.random.default_rng(7)
    a = {t: rng.normal(10 + t, 1 + t, 200) for t in range(3)}
    b = {t: rng.normal(9 + t, 2.0, 200) for t in range(3)}
    t_int = S.paired_difference(a, b, reading="fixed")
    kw = dict(reading="fixed", method="bootstrap")
    b1 = S.paired_difference(a, b, seed=np.random.SeedSequence(3), **kw)
    b2 = S.paired_difference(a, b, seed=np.random.SeedSequence(3), **kw)
    b3 = S.paired_difference(a, b, seed=4, **kw)
    assert (b1.low, b1.high) == (b2.low, b2.high)          # same seed, same interval
    assert (b1.low, b1.high) != (b3.low, b3.high)
    assert b1.estimate == t_int.estimate and b1.p is None
    w_t, w_b = t_int.high - t_int.low, b1.high - b1.low
    assert w_b == pytest.approx(w_t, rel=BOOT_REL)
    assert abs((b1.low + b1.high) / 2 - t_int.estimate) <= BOOT_REL * w_t


def test_bootstrap_with_an_exact_side_resamples_only_the_random_one():
    a = {0: [1.0, 2.0, 3.0, 4.0], 1: [2.0, 2.0, 2.0, 2.0]}
    b = {0: [0.5], 1: [1.0]}
    d = S.paired_difference(a, b, exact_b=True, reading="fixed", method="bootstrap",
                            n_resamples=2000)
    # topology 1 has no spread: every resample's statistic is (mean of a resample of
    # topology 0 - 0.5 + 1.0) / 2, within [ (1 - 0.5 + 1) / 2, (4 - 0.5 + 1) / 2 ]
    assert 0.75 <= d.low < d.estimate < d.high <= 2.25


# --------------------------------------------------------------------------- exact sides
def test_exact_sides_have_no_zero_width_interval():
    both = S.compare({0: [2.0], 1: [3.0], 2: [2.5]}, {0: [1.0], 1: [1.0], 2: [1.5]},
                     exact_a=True, exact_b=True)
    f = both.fixed
    assert f.exact and not f.has_interval and f.p is None and f.estimate == pytest.approx(4 / 3)
    assert f.text() == "+1.333 (exact: both sides deterministic; 3 vs 3 runs, 3 topologies)"
    assert "[" not in f.text()
    assert S.verdict(f, ">") == "holds" and S.verdict(f, "<=") == "fails"
    # the random reading still samples the layouts: a real interval, T - 1 df
    r = both.random
    assert not r.exact and r.df == 2 and r.low < r.estimate < r.high
    tie = S.paired_difference({0: [1.0]}, {0: [1.0]}, exact_a=True, exact_b=True,
                              reading="fixed")
    assert S.verdict(tie, ">") == "fails" and S.verdict(tie, ">=") == "holds"


def test_a_learner_against_an_exact_side_keeps_the_learners_interval():
    x = [3.0, 4.0, 5.5, 4.5]
    d = S.paired_difference({0: x}, {0: [1.0]}, exact_b=True, reading="fixed")
    ci = sps.ttest_1samp(np.array(x) - 1.0, 0.0).confidence_interval(0.95)
    assert (d.low, d.high) == pytest.approx((ci.low, ci.high), rel=REL) and not d.exact


def test_single_seeds_and_seeds_without_spread_have_no_fixed_interval():
    one = S.paired_difference({0: [2.0, 3.0], 1: [5.0]}, {0: [1.0], 1: [1.0]}, exact_b=True,
                              reading="fixed")
    assert not one.has_interval and one.low is None and "one seed" in one.reason
    assert "A topology 1" in one.reason
    assert S.verdict(one, ">") == "inconclusive"
    assert one.estimate == pytest.approx(((2.5 - 1) + (5 - 1)) / 2)
    assert "no interval" in one.text()
    flat = S.paired_difference({0: [2.0, 2.0]}, {0: [1.0]}, exact_b=True, reading="fixed")
    assert not flat.has_interval and "no spread" in flat.reason and not flat.exact


# --------------------------------------------------------------------------- verdicts
@pytest.mark.parametrize("low, high, expected", [
    (0.5, 1.5, {">": "holds", ">=": "holds", "<": "fails", "<=": "fails"}),
    (-1.5, -0.5, {">": "fails", ">=": "fails", "<": "holds", "<=": "holds"}),
    (-0.5, 0.5, dict.fromkeys(S.CLAIMS, "inconclusive")),
    (0.0, 1.0, {">": "inconclusive", ">=": "holds", "<": "fails", "<=": "inconclusive"}),
    (-1.0, 0.0, {">": "fails", ">=": "inconclusive", "<": "inconclusive", "<=": "holds"}),
])
def test_verdict_rule(low, high, expected):
    d = S.Difference((low + high) / 2, low, high, 0.1, 10.0, 5, 5, 3)
    assert {c: S.verdict(d, c) for c in S.CLAIMS} == expected


def _holm_by_hand(p, alpha):
    """Holm (1979) as a procedure: test the sorted p-values against alpha / (m - i) and
    stop at the first that is not below; the rejected indices."""
    order = sorted(range(len(p)), key=lambda i: p[i])
    rejected = set()
    for i, k in enumerate(order):
        if p[k] < alpha / (len(p) - i):
            rejected.add(k)
        else:
            break
    return rejected


def test_holm_against_a_hand_computation():
    # m = 4, sorted 0.005 0.01 0.03 0.04: 4 x 0.005 = 0.02, 3 x 0.01 = 0.03,
    # 2 x 0.03 = 0.06, max(0.06, 1 x 0.04) = 0.06
    assert S.holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    # None (no test) is not counted: m = 3, 3 x 0.01, 2 x 0.02, max(0.04, 1 x 0.04)
    assert S.holm([0.01, None, 0.02, 0.04]) == [pytest.approx(0.03), None,
                                                pytest.approx(0.04), pytest.approx(0.04)]
    assert S.holm([0.5, None, 0.9]) == [1.0, None, 1.0]        # 2 x 0.5 capped at 1
    assert S.holm([0.3]) == [0.3] and S.holm([]) == []
    assert S.holm([0.4, 0.4]) == [0.8, 0.8]


@given(st.lists(st.floats(0, 1, allow_nan=False), min_size=1, max_size=12),
       st.sampled_from([0.01, 0.05, 0.1]))
def test_holm_adjusted_p_values_reject_what_the_step_down_procedure_rejects(p, alpha):
    adj = S.holm(p)
    assert {i for i, q in enumerate(adj) if q < alpha} == _holm_by_hand(p, alpha)
    assert all(q >= x for q, x in zip(adj, p)) and all(q <= 1.0 for q in adj)


def test_holm_controls_the_family_wise_error_by_monte_carlo():
    """A family of 5 true null comparisons (random reading, 4 topologies x 3 seeds):
    with Holm the chance that any of them is decided is at most 5 % (within the z-bound);
    without it, about 1 - 0.95^5 = 23 %."""
    rng = np.random.default_rng(np.random.SeedSequence(31))
    any_holm = any_raw = 0
    for _ in range(MC_REPS // 2):
        comps = {}
        for k in range(5):
            mu = 5.0 + rng.standard_normal(4)
            comps[k] = S.compare({t: rng.normal(mu[t], 1.0, 3) for t in range(4)},
                                 {t: rng.normal(mu[t], 1.0, 3) for t in range(4)})
        fam = S.judge(comps, ">")
        any_holm += any(j.verdict != "inconclusive" for j in fam.items)
        any_raw += any(S.verdict(c.random, ">") != "inconclusive" for c in comps.values())
    n = MC_REPS // 2
    assert any_holm / n <= 0.05 + MC_Z * _se(0.05, n)
    assert any_raw / n > 0.15


def test_a_family_of_one_is_the_interval_rule_and_holm_decides_larger_ones():
    c = S.compare({0: [3.0, 3.5], 1: [4.0, 4.4], 2: [3.6, 3.9]}, {0: [1.0], 1: [2.0],
                  2: [1.4]}, exact_b=True)
    one = S.judge({"x": c}, ">")
    assert one.items[0].verdicts == {r: S.verdict(c.reading(r), ">") for r in S.READINGS}
    assert "one comparison" in one.numbers()["family"]
    # the same comparison among four weak ones: adjusted p-values, maybe no longer decided
    weak = S.compare({0: [1.0, 1.2], 1: [0.9, 1.5], 2: [1.1, 0.8]}, {0: [1.0], 1: [1.1],
                     2: [0.9]}, exact_b=True)
    fam = S.judge({"x": c, "w1": weak, "w2": weak, "w3": weak}, ">", "the 4 cases")
    j = fam.items[0]
    assert j.p_holm["random"] == pytest.approx(min(1.0, 4 * c.random.p))
    assert j.verdict == ("holds" if 4 * c.random.p < S.ALPHA else "inconclusive")
    nums = fam.numbers()
    assert "Holm within the 4 cases" in nums["family"] and "p_Holm" in nums["x"]
    assert nums["verdict, topologies fixed"] == fam.fixed_verdict


def test_conjunction_holds_only_if_every_case_holds_and_fails_if_any_fails():
    assert S.conjunction(["holds"] * 3) == "holds"
    assert S.conjunction(["holds", "holds", "fails"]) == "fails"
    assert S.conjunction(["fails", "inconclusive"]) == "fails"
    assert S.conjunction(["holds", "inconclusive"]) == "inconclusive"
    assert S.conjunction([]) == "inconclusive"
    with pytest.raises(ValueError, match="verdict"):
        S.conjunction(["partly"])


def test_an_every_k_claim_shows_each_k_and_no_pooled_value():
    comps = {f"K={k}": S.compare({t: [s * (t + 1.0), s * (t + 1.2)] for t in range(3)},
                                 {t: [0.0] for t in range(3)}, exact_b=True)
             for k, s in ((1, 1.0), (2, -1.0))}
    fam = S.judge(comps, ">", "the 2 values of K")
    nums = fam.numbers()
    assert set(nums) == {"reading", "family", "verdict, topologies fixed", "K=1", "K=2"}
    assert not any("pooled" in k for k in nums)
    assert [j.verdicts["fixed"] for j in fam.items] == ["holds", "fails"]
    assert fam.fixed_verdict == "fails"


def test_inconclusive_is_a_verdict():
    assert "inconclusive" in VERDICTS
    assert Verdict("c", "inconclusive").verdict == "inconclusive"
    with pytest.raises(ValueError, match="verdict must be one of"):
        Verdict("c", "maybe")


# --------------------------------------------------------------------------- universal claims
@pytest.mark.parametrize("k, n", [(0, 10), (3, 10), (48, 100), (100, 100), (1, 1)])
def test_rate_interval_is_scipys_clopper_pearson(k, n):
    ci = sps.binomtest(k, n).proportion_ci(0.95, method="exact")
    assert S.rate_interval(k, n) == pytest.approx((ci.low, ci.high), rel=1e-9, abs=1e-12)


def test_every_case_is_decided_by_counterexample():
    u = S.every_case({c: [1.0] for c in range(30)}, exact=True)
    assert u.verdict == "holds" and u.counterexamples == 0 and u.fixed.exact
    assert u.random == pytest.approx(S.rate_interval(30, 30))
    nums = u.numbers()
    assert "Clopper-Pearson" in nums["rate, topologies random"]
    assert "exact" in nums["rate, topologies fixed"] and "[" not in nums["rate, topologies fixed"]
    dqn = S.every_case({0: [1.0, 1.0, 0.0], 1: [1.0, 1.0, 1.0], 2: [0.0, 1.0, 1.0]})
    assert dqn.verdict == "fails" and dqn.counterexamples == 2 and dqn.clean_configurations == 1
    assert dqn.random.reading == "random" and dqn.fixed.reading == "fixed"
    with pytest.raises(ValueError, match="0/1"):
        S.every_case({0: [0.5]})


# --------------------------------------------------------------------------- input
def test_bad_input_names_the_argument():
    with pytest.raises(ValueError, match="same topologies"):
        S.paired_difference({0: [1, 2]}, {1: [1, 2]})
    with pytest.raises(ValueError, match=r"a\[0\] must be finite"):
        S.paired_difference({0: [1, np.nan]}, {0: [1, 2]})
    with pytest.raises(ValueError, match="exact"):
        S.paired_difference({0: [1, 2]}, {0: [1, 2]}, exact_b=True)
    with pytest.raises(ValueError, match="method must be"):
        S.paired_difference({0: [1, 2]}, {0: [1, 2]}, method="z")
    with pytest.raises(ValueError, match="reading must be"):
        S.paired_difference({0: [1, 2]}, {0: [1, 2]}, reading="both")
    with pytest.raises(ValueError, match="bootstrap"):
        S.paired_difference({0: [1, 2]}, {0: [1, 2]}, method="bootstrap")
    with pytest.raises(ValueError, match="confidence"):
        S.paired_difference({0: [1, 2]}, {0: [1, 2]}, confidence=95)
    with pytest.raises(TypeError, match="exact_a"):
        S.paired_difference({0: [1, 2]}, {0: [1, 2]}, exact_a=1)
    with pytest.raises(TypeError, match="mapping"):
        S.paired_difference(np.ones(3), {0: [1, 2]})
    with pytest.raises(ValueError, match="claim must be"):
        S.verdict(S.mean_interval({0: [1.0, 2.0]}, reading="fixed"), "=")
    with pytest.raises(TypeError, match="Difference"):
        S.verdict((0, 1), ">")
    with pytest.raises(ValueError, match=r"pvalues\[1\]"):
        S.holm([0.1, 1.5])
    with pytest.raises(TypeError, match="Comparison"):
        S.judge({"x": 1.0})
    with pytest.raises(ValueError, match="k must be"):
        S.rate_interval(5, 4)


def test_groups_and_text():
    import pandas as pd

    df = pd.DataFrame({"topology_seed": [0, 0, 1, 1], "total_utility": [1.0, 2.0, np.nan, 4.0]})
    g = S.groups(df)
    assert list(g) == [0, 1] and g[0].tolist() == [1.0, 2.0] and g[1].tolist() == [4.0]
    d = S.paired_difference({0: [1.0, 2.0]}, {0: [0.0]}, exact_b=True, reading="fixed")
    assert d.text(2) == "+1.50 [-4.85, 7.85] (topologies fixed: Welch; 2 vs 1 runs, 1 topology)"
    m = S.mean_interval({0: [1.0, 2.0], 1: [2.0, 4.0]})
    assert m.n_b == 0 and m.text(2) == ("+2.25 [-7.28, 11.78] (topologies random: t over 2 "
                                        "topologies, 1 df; 4 runs)")
