"""analysis/stats.py: the paired-difference intervals against independent computations, their
coverage by a seeded Monte Carlo, and the verdict rule."""
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import stats as sps

from analysis import stats as S
from analysis.common import VERDICTS, Verdict

#: Agreement with scipy / a re-derivation: both are the same closed form in float64, so
#: they agree to rounding (a few ulps of values of order 1-100).
REL = 1e-9
#: Monte Carlo coverage: replications, and the z-bound on |coverage - 0.95| (the binomial
#: standard error sqrt(0.95 * 0.05 / 2000) = 0.0049; 4 of them: a false alarm about once in
#: 16 000 seeds).  Welch-Satterthwaite is approximate, but for normal data its coverage is
#: within ~0.005 of nominal at these sizes, well inside the bound.
MC_REPS = 2000
MC_Z = 4.0
#: Bootstrap vs t at n = 200 per sample: both approximate the same normal interval; the
#: bootstrap's quantiles from 9 999 resamples carry ~1-2 % Monte Carlo error in the width.
BOOT_REL = 0.05

values = st.lists(st.floats(-100, 100, allow_nan=False, width=32), min_size=2, max_size=12)


def _spread(x):
    return np.ptp(np.asarray(x)) > 1e-3


@given(values, values)
def test_one_topology_equals_scipy_welch(a, b):
    if not (_spread(a) or _spread(b)):
        return                     # both constant: scipy's t-test is undefined (0 / 0)
    d = S.paired_difference({0: a}, {0: b})
    ci = sps.ttest_ind(a, b, equal_var=False).confidence_interval(0.95)
    assert d.estimate == pytest.approx(np.mean(a) - np.mean(b), rel=REL, abs=1e-9)
    assert d.low == pytest.approx(ci.low, rel=REL, abs=1e-9)
    assert d.high == pytest.approx(ci.high, rel=REL, abs=1e-9)
    assert (d.n_a, d.n_b, d.n_topologies) == (len(a), len(b), 1)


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
    d = S.paired_difference(a, b, exact_b=exact_b)
    est, lo, hi, df = _rederive(a, b, exact_b)
    assert d.estimate == pytest.approx(est, rel=REL, abs=1e-9)
    assert d.low == pytest.approx(lo, rel=REL, abs=1e-9)
    assert d.high == pytest.approx(hi, rel=REL, abs=1e-9)
    assert d.df == pytest.approx(df, rel=1e-7)
    assert d.n_b == (len(pairs) if exact_b else sum(len(p[1]) for p in pairs))


@pytest.mark.parametrize("n_a, n_b, exact_b", [(5, 5, False), (5, 1, True), (3, 8, False)])
def test_coverage_by_monte_carlo(n_a, n_b, exact_b):
    """2000 seeded replications of three topologies with different means and seed noise;
    the interval covers the true paired difference in 95 % of them, within the z-bound."""
    rng = np.random.default_rng(np.random.SeedSequence(20261215))
    mu_a, sd_a = np.array([10.0, 14.0, 20.0]), np.array([1.0, 2.5, 0.5])
    mu_b, sd_b = np.array([9.0, 15.0, 18.0]), np.array([2.0, 0.7, 1.5])
    true = float(np.mean(mu_a - mu_b))
    hits = 0
    for _ in range(MC_REPS):
        a = {t: rng.normal(mu_a[t], sd_a[t], n_a) for t in range(3)}
        b = ({t: [mu_b[t]] for t in range(3)} if exact_b else
             {t: rng.normal(mu_b[t], sd_b[t], n_b) for t in range(3)})
        d = S.paired_difference(a, b, exact_b=exact_b)
        hits += d.low <= true <= d.high
    cov = hits / MC_REPS
    se = math.sqrt(0.95 * 0.05 / MC_REPS)
    assert abs(cov - 0.95) <= MC_Z * se, (cov, se)


def test_mean_interval_is_the_one_sample_t_interval():
    x = [3.0, 5.5, 4.25, 7.0, 4.0]
    m = S.mean_interval({0: x})
    lo, hi = sps.t.interval(0.95, len(x) - 1, loc=np.mean(x), scale=sps.sem(x))
    assert (m.low, m.high) == pytest.approx((lo, hi), rel=REL)


def test_bootstrap_is_seeded_stratified_and_close_to_t_for_large_samples():
    rng = np.random.default_rng(7)
    a = {t: rng.normal(10 + t, 1 + t, 200) for t in range(3)}
    b = {t: rng.normal(9 + t, 2.0, 200) for t in range(3)}
    t_int = S.paired_difference(a, b)
    b1 = S.paired_difference(a, b, method="bootstrap", seed=np.random.SeedSequence(3))
    b2 = S.paired_difference(a, b, method="bootstrap", seed=np.random.SeedSequence(3))
    b3 = S.paired_difference(a, b, method="bootstrap", seed=4)
    assert (b1.low, b1.high) == (b2.low, b2.high)          # same seed, same interval
    assert (b1.low, b1.high) != (b3.low, b3.high)
    assert b1.estimate == t_int.estimate
    w_t, w_b = t_int.high - t_int.low, b1.high - b1.low
    assert w_b == pytest.approx(w_t, rel=BOOT_REL)
    assert abs((b1.low + b1.high) / 2 - t_int.estimate) <= BOOT_REL * w_t


def test_bootstrap_with_an_exact_side_resamples_only_the_random_one():
    a = {0: [1.0, 2.0, 3.0, 4.0], 1: [2.0, 2.0, 2.0, 2.0]}
    b = {0: [0.5], 1: [1.0]}
    d = S.paired_difference(a, b, exact_b=True, method="bootstrap", n_resamples=2000)
    # topology 1 has no spread: every resample's statistic is (mean of a resample of
    # topology 0 - 0.5 + 1.0) / 2, within [ (1 - 0.5 + 1) / 2, (4 - 0.5 + 1) / 2 ]
    assert 0.75 <= d.low < d.estimate < d.high <= 2.25


def test_exact_sides_and_single_seeds():
    both = S.paired_difference({0: [2.0], 1: [3.0]}, {0: [1.0], 1: [1.0]},
                               exact_a=True, exact_b=True)
    assert both.low == both.high == both.estimate == 1.5 and both.df == math.inf
    assert S.verdict(both, ">") == "holds" and S.verdict(both, "<=") == "fails"
    tie = S.paired_difference({0: [1.0]}, {0: [1.0]}, exact_a=True, exact_b=True)
    assert S.verdict(tie, ">") == "fails" and S.verdict(tie, ">=") == "holds"
    one = S.paired_difference({0: [2.0, 3.0], 1: [5.0]}, {0: [1.0], 1: [1.0]}, exact_b=True)
    assert not one.has_interval and one.low is None and "one seed" in one.reason
    assert "A topology 1" in one.reason
    assert S.verdict(one, ">") == "inconclusive"
    assert one.estimate == pytest.approx(((2.5 - 1) + (5 - 1)) / 2)
    assert "no interval" in one.text()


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


def test_inconclusive_is_a_verdict():
    assert "inconclusive" in VERDICTS
    assert Verdict("c", "inconclusive").verdict == "inconclusive"
    with pytest.raises(ValueError, match="verdict must be one of"):
        Verdict("c", "maybe")


def test_bad_input_names_the_argument():
    with pytest.raises(ValueError, match="same topologies"):
        S.paired_difference({0: [1, 2]}, {1: [1, 2]})
    with pytest.raises(ValueError, match=r"a\[0\] must be finite"):
        S.paired_difference({0: [1, np.nan]}, {0: [1, 2]})
    with pytest.raises(ValueError, match="exact"):
        S.paired_difference({0: [1, 2]}, {0: [1, 2]}, exact_b=True)
    with pytest.raises(ValueError, match="method must be"):
        S.paired_difference({0: [1, 2]}, {0: [1, 2]}, method="z")
    with pytest.raises(ValueError, match="confidence"):
        S.paired_difference({0: [1, 2]}, {0: [1, 2]}, confidence=95)
    with pytest.raises(TypeError, match="mapping"):
        S.paired_difference(np.ones(3), {0: [1, 2]})
    with pytest.raises(ValueError, match="claim must be"):
        S.verdict(S.mean_interval({0: [1.0, 2.0]}), "=")
    with pytest.raises(TypeError, match="Difference"):
        S.verdict((0, 1), ">")


def test_groups_and_text():
    import pandas as pd

    df = pd.DataFrame({"topology_seed": [0, 0, 1, 1], "total_utility": [1.0, 2.0, np.nan, 4.0]})
    g = S.groups(df)
    assert list(g) == [0, 1] and g[0].tolist() == [1.0, 2.0] and g[1].tolist() == [4.0]
    d = S.paired_difference({0: [1.0, 2.0]}, {0: [0.0]}, exact_b=True)
    assert d.text(2) == "+1.50 [-4.85, 7.85] (2 vs 1 runs, 1 topologies)"
    m = S.mean_interval({0: [1.0, 2.0]})
    assert m.n_b == 0 and m.text(2) == "+1.50 [-4.85, 7.85] (2 runs, 1 topologies)"
