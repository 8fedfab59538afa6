r"""The statistics of learning comparisons: paired differences under two readings, Holm
within a family of claims, exact sides, and the holds / fails / inconclusive rule.

The data of a comparison are runs of two algorithms (or variants of one) ``A`` and ``B`` on
the same ``T`` topologies ``t`` (devices and targets; every algo of a topology sees the
same ones) with ``n_{A,t}``, ``n_{B,t}`` learner seeds each.  It is **paired by
topology**: per topology the difference of the seed means ``d_t = mean_s A[t, s] -
mean_s B[t, s]``, and the estimate is their mean ``Delta_hat = (1/T) sum_t d_t``.  Its
95 % interval has two **readings** (docs/decisions.md, D35):

* **topologies random** (``reading="random"``, the default; the reading of a claim about
  the paper's random layouts): the topologies are a sample of the disc's layouts, so the
  estimand is the expected difference over layouts and seeds.  Two-stage: the per-topology
  differences ``d_t`` are the sample, and the interval is the one-sample t-interval

  .. math::
      \hat\Delta \pm t_{T-1,\,0.975}\, \frac{s_d}{\sqrt T}, \qquad
      s_d^2 = \frac{1}{T-1} \sum_t (d_t - \hat\Delta)^2,

  with ``T - 1`` degrees of freedom (exactly ``scipy.stats.ttest_1samp(d)``'s interval).
  It needs ``T >= 2`` and no within-topology variance (one seed a topology is enough); a
  deterministic side is no help here, since its value still varies from layout to layout.
* **topologies fixed** (``reading="fixed"``): the estimand is the expected difference over
  learner seeds *on these topologies*; only the seed noise within topologies is sampled.
  The Welch-Satterthwaite t-interval

  .. math::
      \hat\Delta \pm t_{\nu,\,0.975} \sqrt{\textstyle\sum_j v_j}, \qquad
      v_j = \frac{s^2_j}{n_j T^2}, \qquad
      \nu = \frac{(\sum_j v_j)^2}{\sum_j v_j^2 / (n_j - 1)},

  the sums over every (topology, side) sample ``j`` with seeds; for ``T = 1`` it is
  exactly ``scipy.stats.ttest_ind(a, b, equal_var=False)``'s interval.  ``method=
  "bootstrap"`` replaces it by a stratified percentile bootstrap
  (:func:`scipy.stats.bootstrap`, the seeds resampled within each topology, seeded from a
  :class:`numpy.random.SeedSequence`; no p-value).

**Exact sides.**  A deterministic algo (hover, fly-to-target, the cooperative references,
value iteration: one run per topology) is marked ``exact``.  Under the fixed reading it
has no sampling error: a difference of two exact sides is *exact* (``Difference.exact``,
no interval, printed ``+7.115 (exact: both sides deterministic ...)``, its verdict the
sign of the estimate); against a learner the interval is the learner's sampling
interval.  There are no zero-width intervals: a learner whose seeds all agree on every
topology has no variance estimate and no interval (``reason`` says so).

**Verdicts** (:func:`verdict`) of a claim ``A > B`` (``">"``), ``A >= B``, ``A < B`` or
``A <= B``: ``holds`` if the difference is on the claimed side of 0, ``fails`` if it is on
the other side, ``inconclusive`` otherwise -- at the confidence level, for the budget the
learners had.  Alone, "on a side" means the whole 95 % interval is there.  In a **family**
(:func:`judge`: one claim over its K values or variants) each comparison's two-sided
p-value of ``Delta = 0`` is **Holm**-adjusted (:func:`holm`) within the family, per
reading, and a comparison is on a side when its adjusted p-value is below
:data:`ALPHA` (the sign of the estimate says which side).  A family of one is the
interval rule.  The intervals quoted stay the unadjusted 95 % ones.  Exact comparisons
are decided by their sign and are not counted in ``m``.  The family's verdict is the
**conjunction** (:func:`conjunction`): holds if every member holds, fails if any fails,
else inconclusive.  The verdict word is the random reading's; the fixed reading's is
reported beside it.

**Universal claims** (a proposition on every configuration, :func:`every_case`) are
decided by counterexample: one failing run is a proof that the claim fails; none is
*holds on the sample*, quoted with the rate's interval (for exact data under the random
reading the Clopper-Pearson interval of the share of random layouts without a
counterexample, :func:`rate_interval`).

Examples
--------
>>> c = compare({0: [3.0, 4.0, 5.0], 1: [6.0, 6.5, 7.0], 2: [4.0, 4.5, 4.0]},
...             {0: [1.0], 1: [2.0], 2: [1.5]}, exact_b=True)
>>> round(c.random.estimate, 4), round(c.random.low, 3), round(c.random.high, 3)
(3.3889, 0.963, 5.815)
>>> verdict(c.random, ">"), verdict(c.fixed, ">")
('holds', 'holds')
>>> compare({0: [2.0], 1: [3.0]}, {0: [1.0], 1: [1.0]}, exact_a=True, exact_b=True
...         ).fixed.text()
'+1.500 (exact: both sides deterministic; 2 vs 2 runs, 2 topologies)'
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import special as _special
from scipy import stats as _sps

from ..util.checks import as_bool, as_choice, as_finite, as_int, as_real, as_real_array

__all__ = ["CONFIDENCE", "ALPHA", "BOOTSTRAP_RESAMPLES", "CLAIMS", "READINGS", "METHODS",
           "VERDICTS", "READING_TEXT", "Difference", "Comparison", "Judgement", "Family",
           "paired_difference", "compare", "mean_interval", "mean_comparison", "holm",
           "verdict", "conjunction", "judge", "rate_interval", "Universal", "every_case",
           "groups", "p_text"]

#: Confidence level of every interval.
CONFIDENCE = 0.95
#: Level of the tests behind a family's verdicts (Holm's family-wise error rate).
ALPHA = 0.05
#: Bootstrap resamples (scipy's default).
BOOTSTRAP_RESAMPLES = 9999
#: The claims :func:`verdict` judges: ``A op B``.
CLAIMS = (">", ">=", "<", "<=")
#: The readings of an interval (module docstring): the verdict word is the first's.
READINGS = ("random", "fixed")
#: How the fixed reading's interval is computed.
METHODS = ("welch", "bootstrap")
#: A comparison's verdicts.
VERDICTS = ("holds", "fails", "inconclusive")
#: How a reading is named in the text.
READING_TEXT = {"random": "topologies random", "fixed": "topologies fixed"}


def _plural(n, word="topology"):
    return f"{n} {word}" if n == 1 else f"{n} {word[:-1]}ies"


def p_text(p) -> str:
    """A p-value as printed: ``"<0.001"``; below 0.1 three significant digits (so that
    0.0498 is not shown as 0.050 beside the level 0.05); else two decimals; ``"-"`` for
    none.

    Examples
    --------
    >>> p_text(0.0004), p_text(0.04983), p_text(0.0612), p_text(0.734), p_text(None)
    ('<0.001', '0.0498', '0.0612', '0.73', '-')
    """
    if p is None:
        return "-"
    if p < 0.001:
        return "<0.001"
    return f"{p:.3g}" if p < 0.1 else f"{p:.2f}"


@dataclass(frozen=True)
class Difference:
    """A paired difference ``A - B`` under one reading (module docstring).

    Attributes
    ----------
    estimate : float
        ``mean_t (mean_s A[t, s] - mean_s B[t, s])``.
    low, high : float or None
        The interval at ``confidence``; ``None`` if there is none (``exact`` or ``reason``).
    se : float or None
        Standard error of ``estimate`` (0 when exact).
    df : float or None
        Degrees of freedom: ``T - 1`` (random), Satterthwaite's (fixed; ``inf`` exact).
    n_a, n_b : int
        Runs of each side in all (an exact side counts one a topology).
    n_topologies : int
        Topologies (the random reading's sample size).
    method : str
        ``"two-stage t"`` (random), ``"welch"`` or ``"bootstrap"`` (fixed).
    confidence : float
    reason : str
        Empty, or why there is no interval.
    reading : str
        ``"random"`` or ``"fixed"``.
    exact : bool
        Both sides deterministic under the fixed reading: the difference is known exactly.
    p : float or None
        Two-sided p-value of ``Delta = 0`` (``None`` when exact, without an interval, or
        for the bootstrap).
    """

    estimate: float
    low: float | None
    high: float | None
    se: float | None
    df: float | None
    n_a: int
    n_b: int
    n_topologies: int
    method: str = "welch"
    confidence: float = CONFIDENCE
    reason: str = ""
    reading: str = "fixed"
    exact: bool = False
    p: float | None = None

    @property
    def has_interval(self) -> bool:
        return self.low is not None

    def _runs(self):
        return f"{self.n_a} vs {self.n_b} runs" if self.n_b else f"{self.n_a} runs"

    def interval_text(self, digits=3) -> str:
        """The interval part: ``"[0.450, 2.010] t 2 df"``, ``"exact (...)"`` or
        ``"no interval (...)"``."""
        if self.exact:
            return "exact (" + (self.reason or "deterministic") + ")"
        if not self.has_interval:
            return f"no interval ({self.reason})"
        ci = f"[{self.low:.{digits}f}, {self.high:.{digits}f}]"
        if self.reading == "random":
            return f"{ci} t {self.df:g} df"
        return f"{ci} {'bootstrap' if self.method == 'bootstrap' else 'Welch'}"

    def text(self, digits=3) -> str:
        """``"+1.230 [0.450, 2.010] (topologies random: t over 3 topologies, 2 df; 15 vs
        15 runs)"``; ``"+7.115 (exact: both sides deterministic; 3 vs 3 runs, 3
        topologies)"``; ``"+1.230 (no interval: ...; ...)"``."""
        est = f"{self.estimate:+.{digits}f}"
        where = f"{self._runs()}, {_plural(self.n_topologies, 'topology')}"
        if self.exact:
            return f"{est} (exact: {self.reason or 'deterministic'}; {where})"
        if not self.has_interval:
            return f"{est} (no interval: {self.reason}; {where})"
        ci = f"[{self.low:.{digits}f}, {self.high:.{digits}f}]"
        if self.reading == "random":
            how = (f"topologies random: t over {_plural(self.n_topologies, 'topology')}, "
                   f"{self.df:g} df; {self._runs()}")
        else:
            how = (f"topologies fixed: {'bootstrap' if self.method == 'bootstrap' else 'Welch'}"
                   f"; {where}")
        return f"{est} {ci} ({how})"


@dataclass(frozen=True)
class Comparison:
    """One comparison ``A - B`` under both readings (:func:`compare`)."""

    random: Difference
    fixed: Difference

    def reading(self, name) -> Difference:
        """The :class:`Difference` of reading ``name`` (``"random"`` or ``"fixed"``)."""
        return getattr(self, as_choice(name, "reading", READINGS))

    def text(self, digits=3) -> str:
        """``"+1.230 (15 vs 15 runs, 3 topologies); random [..] t 2 df; fixed [..] Welch"``."""
        r, f = self.random, self.fixed
        return (f"{f.estimate:+.{digits}f} ({f._runs()}, {_plural(f.n_topologies, 'topology')})"
                f"; random {r.interval_text(digits)}; fixed {f.interval_text(digits)}")


# --------------------------------------------------------------------------- input
def _as_groups(x, name):
    """``{topology: 1-D float array}`` from a mapping (or a list, indexed 0..)."""
    if isinstance(x, Mapping):
        items = list(x.items())
    elif isinstance(x, (list, tuple)):
        items = list(enumerate(x))
    else:
        raise TypeError(f"{name} must be a mapping topology -> values (or a list of value "
                        f"arrays), got {type(x).__name__}")
    out = {}
    for t, v in items:
        a = np.atleast_1d(as_real_array(v, f"{name}[{t!r}]"))
        if a.ndim != 1 or a.size == 0:
            raise ValueError(f"{name}[{t!r}] must be a non-empty 1-D list of values, got "
                             f"shape {a.shape}")
        out[t] = as_finite(a, f"{name}[{t!r}]")
    if not out:
        raise ValueError(f"{name} must hold at least one topology")
    return out


def _check_exact(g, name):
    for t, a in g.items():
        if a.size != 1 and np.ptp(a) != 0.0:
            raise ValueError(f"{name} is exact (deterministic) but topology {t!r} has "
                             f"differing values {a.tolist()}")


def _inputs(a, b, exact_a, exact_b, confidence):
    ga, gb = _as_groups(a, "a"), _as_groups(b, "b")
    if set(ga) != set(gb):
        raise ValueError(f"a and b must hold the same topologies, got {sorted(ga, key=str)} "
                         f"and {sorted(gb, key=str)}")
    exact_a, exact_b = as_bool(exact_a, "exact_a"), as_bool(exact_b, "exact_b")
    as_real(confidence, "confidence", 0.0, 1.0, lo_open=True, hi_open=True)
    if exact_a:
        _check_exact(ga, "a")
    if exact_b:
        _check_exact(gb, "b")
    return ga, gb, exact_a, exact_b


def _t_interval(est, se, df, confidence):
    """``(low, high, p)`` of a t (``df`` finite) or normal interval (scipy.special's t and
    normal laws: what ``scipy.stats.t`` evaluates, without building a distribution)."""
    if math.isfinite(df):
        q = float(_special.stdtrit(df, 0.5 + confidence / 2.0))
        p = float(2.0 * _special.stdtr(df, -abs(est) / se))
    else:
        q = float(_special.ndtri(0.5 + confidence / 2.0))
        p = float(2.0 * _special.ndtr(-abs(est) / se))
    return est - q * se, est + q * se, min(1.0, p)


# --------------------------------------------------------------------------- the readings
def _fixed(ga, gb, exact_a, exact_b, tops, confidence, method, seed, n_resamples):
    """The topologies-fixed reading (Welch, or the stratified bootstrap)."""
    n_top = len(tops)
    n_a = sum(1 if exact_a else ga[t].size for t in tops)
    n_b = sum(1 if exact_b else gb[t].size for t in tops)
    base = dict(n_a=n_a, n_b=n_b, n_topologies=n_top, method=method, confidence=confidence,
                reading="fixed")
    comps = []                                   # (signed mean, variance / n T^2, n)
    for g, sign, exact in ((ga, 1.0, exact_a), (gb, -1.0, exact_b)):
        for t in tops:
            x = g[t]
            comps.append((sign * x.mean(), 0.0 if exact or x.size < 2 else
                          x.var(ddof=1) / (x.size * n_top ** 2), math.inf if exact else x.size))
    est = float(sum(m for m, _, _ in comps) / n_top)
    if exact_a and exact_b:
        return Difference(est, None, None, 0.0, math.inf, reason="both sides deterministic",
                          exact=True, **base)
    single = [f"{side} topology {t!r}" for g, side, exact in ((ga, "A", exact_a),
                                                              (gb, "B", exact_b))
              for t in tops if not exact and g[t].size < 2]
    if single:
        return Difference(est, None, None, None, None, reason="one seed on " + ", ".join(
            single) + ": no variance estimate", **base)
    var = sum(v for _, v, _ in comps)
    if var == 0.0:
        return Difference(est, None, None, 0.0, None, reason="no spread among the seeds: "
                          "the variance estimate is 0", **base)
    den = sum(v * v / (n - 1.0) for _, v, n in comps if math.isfinite(n))
    df = var * var / den
    se = math.sqrt(var)
    lo, hi, p = _t_interval(est, se, df, confidence)
    if method == "bootstrap":
        lo, hi = _bootstrap(ga, gb, exact_a, exact_b, tops, confidence, seed, n_resamples)
        p = None
    return Difference(est, lo, hi, se, df, p=p, **base)


def _random(ga, gb, exact_a, exact_b, tops, confidence, cluster):
    """The topologies-random reading: a one-sample t-interval over the per-topology (per
    cluster) mean differences."""
    d = {t: ga[t].mean() - gb[t].mean() for t in tops}
    by = {}
    for t in tops:
        by.setdefault(cluster(t), []).append(d[t])
    dc = np.array([np.mean(v) for v in by.values()])
    n_top = dc.size
    base = dict(n_a=sum(1 if exact_a else ga[t].size for t in tops),
                n_b=sum(1 if exact_b else gb[t].size for t in tops), n_topologies=n_top,
                method="two-stage t", confidence=confidence, reading="random")
    est = float(dc.mean())
    if n_top < 2:
        return Difference(est, None, None, None, None, reason="one topology: the random "
                          "reading needs 2 or more", **base)
    sd = float(dc.std(ddof=1))
    if sd == 0.0:
        return Difference(est, None, None, 0.0, n_top - 1.0, reason="the per-topology "
                          "differences are all equal: no spread over topologies to "
                          "estimate", **base)
    se = sd / math.sqrt(n_top)
    lo, hi, p = _t_interval(est, se, n_top - 1.0, confidence)
    return Difference(est, lo, hi, se, n_top - 1.0, p=p, **base)


def paired_difference(a, b, *, exact_a=False, exact_b=False, reading="random",
                      method="welch", confidence=CONFIDENCE, seed=0,
                      n_resamples=BOOTSTRAP_RESAMPLES, cluster=None) -> Difference:
    r"""The paired difference ``A - B`` over topologies with its interval under one reading
    (module docstring).

    Parameters
    ----------
    a, b : mapping topology -> array_like
        Each side's values (e.g. total utilities) per topology, one per seed; both must
        hold the same topologies.
    exact_a, exact_b : bool
        The side is deterministic (one run per topology, no sampling error).
    reading : "random" or "fixed"
        Topologies random (a t-interval over the ``T`` per-topology differences, ``T - 1``
        df) or fixed (Welch within topologies).
    method : "welch" or "bootstrap"
        The fixed reading's interval; the random reading is always the t-interval.
    confidence : float in (0, 1)
    seed : int or numpy.random.SeedSequence
        The bootstrap's randomness (unused otherwise).
    n_resamples : int >= 100
    cluster : callable, optional
        The random reading's sampling unit of a key of ``a`` (default: the key itself): with
        keys ``(topology, K)`` and ``cluster=lambda k: k[0]`` the differences are averaged
        over ``K`` within a topology before the t-interval over topologies.

    Returns
    -------
    Difference

    Examples
    --------
    >>> d = paired_difference({0: [3.0, 4.0, 5.0], 1: [6.0, 6.5, 7.0]},
    ...                       {0: [1.0], 1: [2.0]}, exact_b=True, reading="fixed")
    >>> round(d.estimate, 6), round(d.low, 3), round(d.high, 3), d.n_a, d.n_b
    (3.75, 2.711, 4.789, 6, 2)
    >>> r = paired_difference({0: [3.0, 4.0, 5.0], 1: [6.0, 6.5, 7.0]},
    ...                       {0: [1.0], 1: [2.0]}, exact_b=True)
    >>> r.df, round(r.low, 3), round(r.high, 3)
    (1.0, -5.78, 13.28)
    """
    ga, gb, exact_a, exact_b = _inputs(a, b, exact_a, exact_b, confidence)
    reading = as_choice(reading, "reading", READINGS)
    method = as_choice(method, "method", METHODS)
    if reading == "random" and method != "welch":
        raise ValueError("method='bootstrap' is for the fixed reading (the random reading "
                         "is a t-interval over topologies: too few to resample)")
    n_resamples = as_int(n_resamples, "n_resamples", 100)
    if cluster is not None and not callable(cluster):
        raise TypeError(f"cluster must be a callable key -> topology, got {cluster!r}")
    tops = list(ga)
    if reading == "random":
        return _random(ga, gb, exact_a, exact_b, tops, float(confidence),
                       cluster or (lambda t: t))
    return _fixed(ga, gb, exact_a, exact_b, tops, float(confidence), method, seed,
                  n_resamples)


def compare(a, b, *, exact_a=False, exact_b=False, confidence=CONFIDENCE, cluster=None
            ) -> Comparison:
    """:func:`paired_difference` under both readings (Welch for the fixed one).

    Examples
    --------
    >>> c = compare({0: [1.0, 2.0], 1: [3.0, 5.0]}, {0: [0.0, 0.5], 1: [1.0, 1.5]})
    >>> round(c.random.estimate, 3), c.random.df, c.fixed.reading
    (2.0, 1.0, 'fixed')
    """
    kw = dict(exact_a=exact_a, exact_b=exact_b, confidence=confidence)
    return Comparison(paired_difference(a, b, reading="random", cluster=cluster, **kw),
                      paired_difference(a, b, reading="fixed", **kw))


def _bootstrap(ga, gb, exact_a, exact_b, tops, confidence, seed, n_resamples):
    """Stratified percentile bootstrap: every non-exact (topology, side) sample is
    resampled on its own; the exact ones are constants."""
    samples, signs, const = [], [], 0.0
    for g, sign, exact in ((ga, 1.0, exact_a), (gb, -1.0, exact_b)):
        for t in tops:
            if exact:
                const += sign * g[t].mean()
            elif np.ptp(g[t]) == 0.0:          # no spread: resampling changes nothing
                const += sign * g[t][0]
            else:
                samples.append(g[t])
                signs.append(sign)
    signs = np.asarray(signs)
    n_top = len(tops)

    def statistic(*xs, axis=-1):
        return (const + sum(s * np.mean(x, axis=axis) for s, x in zip(signs, xs))) / n_top

    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(
        as_int(seed, "seed", 0))
    res = _sps.bootstrap(tuple(samples), statistic, n_resamples=n_resamples,
                         confidence_level=confidence, method="percentile", vectorized=True,
                         random_state=np.random.default_rng(ss))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def mean_interval(a, *, exact=False, reading="random", method="welch",
                  confidence=CONFIDENCE, seed=0) -> Difference:
    """The mean over topologies of the seed means of one algo, with its interval under one
    reading: the paired difference against an exact zero (``n_b`` is 0).  Random: the
    t-interval over the ``T`` topology means; fixed: the seed noise on these topologies
    (an ``exact`` algo is then exact).

    Examples
    --------
    >>> m = mean_interval({0: [1.0, 2.0, 3.0]}, reading="fixed")
    >>> m.estimate, round(m.low, 4), round(m.high, 4)
    (2.0, -0.4841, 4.4841)
    >>> mean_interval({0: [5.0], 1: [7.0]}, exact=True, reading="fixed").text()
    '+6.000 (exact: deterministic; 2 runs, 2 topologies)'
    """
    g = _as_groups(a, "a")
    d = paired_difference(g, {t: [0.0] for t in g}, exact_a=exact, exact_b=True,
                          reading=reading, method=method, confidence=confidence, seed=seed)
    return dataclasses.replace(d, n_b=0, reason="deterministic" if d.exact else d.reason)


def mean_comparison(a, *, exact=False, confidence=CONFIDENCE) -> Comparison:
    """:func:`mean_interval` under both readings, as a :class:`Comparison` (a claim
    "mean > 0" is judged like a difference).

    Examples
    --------
    >>> mean_comparison({0: [1.0, 1.5], 1: [2.0, 2.5]}).text()
    '+1.750 (4 runs, 2 topologies); random [-4.603, 8.103] t 1 df; fixed [0.989, 2.511] Welch'
    """
    kw = dict(exact=exact, confidence=confidence)
    return Comparison(mean_interval(a, reading="random", **kw),
                      mean_interval(a, reading="fixed", **kw))


# --------------------------------------------------------------------------- verdicts
def holm(pvalues) -> list:
    """Holm's step-down adjusted p-values of a family: sorted ascending
    ``p_(1) <= p_(2) <= … <= p_(m)``, ``p~_(i) = max_{j <= i} min(1, (m - j + 1) p_(j))``, in the input order.
    ``None`` entries (no test: exact, or no interval) stay ``None`` and do not count in
    ``m``.

    Examples
    --------
    >>> holm([0.01, 0.04, None, 0.03])
    [0.03, 0.06, None, 0.06]
    """
    if isinstance(pvalues, (str, bytes)) or not isinstance(pvalues, Sequence):
        raise TypeError(f"pvalues must be a list of p-values (or None), got {pvalues!r}")
    idx = [i for i, p in enumerate(pvalues) if p is not None]
    ps = [as_real(pvalues[i], f"pvalues[{i}]", 0.0, 1.0) for i in idx]
    order = sorted(range(len(ps)), key=lambda k: ps[k])
    out = [None] * len(pvalues)
    run = 0.0
    for rank, k in enumerate(order):
        run = max(run, min(1.0, (len(ps) - rank) * ps[k]))
        out[idx[k]] = run
    return out


def _side(claim):
    """``(sign, strict)``: ``+1`` for ``>``/``>=`` (``-1`` mirrored), strict for ``>``/``<``."""
    return (1.0 if claim in (">", ">=") else -1.0), claim in (">", "<")


def verdict(diff, claim=">", *, p_adjusted=None, alpha=ALPHA) -> str:
    """``holds`` / ``fails`` / ``inconclusive`` for the claim ``A <claim> B`` from the
    difference ``A - B`` (module docstring).

    Exact: the sign of the estimate (``>``: holds if ``> 0``, else fails; ``>=``: holds if
    ``>= 0``).  No interval: inconclusive.  Without ``p_adjusted`` the interval rule
    (``>``: holds if ``low > 0``, fails if ``high <= 0``; ``>=``: holds if ``low >= 0``,
    fails if ``high < 0``; ``<``, ``<=`` mirrored); with it (a family's Holm-adjusted
    p-value) the difference is on a side when ``p_adjusted < alpha``, the side of the
    estimate's sign.

    Examples
    --------
    >>> d = Difference(1.0, 0.5, 1.5, 0.25, 10.0, 5, 5, 1, p=0.003)
    >>> verdict(d, ">"), verdict(d, "<"), verdict(d, ">", p_adjusted=0.09)
    ('holds', 'fails', 'inconclusive')
    """
    if not isinstance(diff, Difference):
        raise TypeError(f"diff must be a Difference, got {type(diff).__name__}")
    claim = as_choice(claim, "claim", CLAIMS)
    sign, strict = _side(claim)
    if diff.exact:
        x = sign * diff.estimate
        return "holds" if (x > 0 or (x == 0 and not strict)) else "fails"
    if not diff.has_interval:
        return "inconclusive"
    if p_adjusted is not None:
        if as_real(p_adjusted, "p_adjusted", 0.0, 1.0) >= as_real(alpha, "alpha", 0.0, 1.0):
            return "inconclusive"
        return "holds" if sign * diff.estimate > 0 else "fails"
    lo, hi = (diff.low, diff.high) if sign > 0 else (-diff.high, -diff.low)
    if strict:
        return "holds" if lo > 0 else ("fails" if hi <= 0 else "inconclusive")
    return "holds" if lo >= 0 else ("fails" if hi < 0 else "inconclusive")


def conjunction(verdicts) -> str:
    """One verdict for a claim over several cases ("at every K"): ``holds`` if it holds in
    every case, ``fails`` if it fails in any, else (or with no case) ``inconclusive``.

    Examples
    --------
    >>> conjunction(["holds", "holds"]), conjunction(["holds", "inconclusive"])
    ('holds', 'inconclusive')
    >>> conjunction(["holds", "fails", "inconclusive"]), conjunction([])
    ('fails', 'inconclusive')
    """
    v = list(verdicts)
    for x in v:
        as_choice(x, "verdict", VERDICTS)
    if v and all(x == "holds" for x in v):
        return "holds"
    return "fails" if "fails" in v else "inconclusive"


@dataclass(frozen=True)
class Judgement:
    """One member of a :class:`Family`: its comparison, Holm-adjusted p-values and
    verdicts per reading, and the family's number ``m`` of tested comparisons per reading
    (with ``m <= 1`` the p-value is the raw one, printed ``p``)."""

    label: str
    comparison: Comparison
    claim: str
    p_holm: dict
    verdicts: dict
    m: dict = dataclasses.field(default_factory=lambda: {"random": 2, "fixed": 2})

    @property
    def verdict(self) -> str:
        """The random reading's verdict (the verdict word)."""
        return self.verdicts["random"]

    def text(self, digits=3) -> str:
        """``"-0.379 (15 vs 15 runs, 3 topologies); random [-1.9, 1.2] t 2 df, p_Holm
        0.830: inconclusive; fixed [-1.353, 0.595] Welch, p_Holm 0.620: inconclusive"``."""
        f = self.comparison.fixed
        parts = [f"{f.estimate:+.{digits}f} ({f._runs()}, "
                 f"{_plural(f.n_topologies, 'topology')})"]
        for r in READINGS:
            d = self.comparison.reading(r)
            name = "p_Holm" if self.m[r] > 1 else "p"          # a family of one: raw p
            p = f", {name} {p_text(self.p_holm[r])}" if self.p_holm[r] is not None else ""
            parts.append(f"{r} {d.interval_text(digits)}{p}: {self.verdicts[r]}")
        return "; ".join(parts)


@dataclass(frozen=True)
class Family:
    """A claim over its cases (K values, variants), judged together (:func:`judge`)."""

    name: str
    claim: str
    items: tuple
    m: dict

    @property
    def verdict(self) -> str:
        """The conjunction of the random reading's verdicts (the verdict word)."""
        return conjunction(j.verdicts["random"] for j in self.items)

    @property
    def fixed_verdict(self) -> str:
        """The conjunction of the fixed reading's verdicts (reported beside it)."""
        return conjunction(j.verdicts["fixed"] for j in self.items)

    def numbers(self, digits=3) -> dict:
        """A report's numbers: how it was read, the fixed reading's verdict, each case."""
        n = len(self.items)
        holm_text = (f"Holm within {self.name or 'the family'} (tested: random "
                     f"{self.m['random']}, fixed {self.m['fixed']} of {n})" if n > 1 else
                     "one comparison, no adjustment")
        return {"reading": "verdict: topologies random; beside it: topologies fixed",
                "family": holm_text,
                "verdict, topologies fixed": self.fixed_verdict,
                **{j.label: j.text(digits) for j in self.items}}


def judge(comparisons, claim=">", name="") -> Family:
    """Judge one claim ``A <claim> B`` over its cases: Holm within the family per reading,
    each case's verdict, the conjunction (module docstring).

    Parameters
    ----------
    comparisons : mapping label -> Comparison
        The cases (e.g. ``{"K=1: dqn - pg": compare(...), ...}``), in order.
    claim : one of CLAIMS
    name : str
        What the family ranges over, for the text (``"the 5 values of K"``).

    Examples
    --------
    >>> c = {f"K={k}": compare({0: [k + 1.0, k + 1.5], 1: [k + 2.0, k + 2.2],
    ...                         2: [k + 1.2, k + 1.4]}, {0: [1.0], 1: [1.1], 2: [0.9]},
    ...                        exact_b=True) for k in (1, 2)}
    >>> f = judge(c, ">", "the 2 values of K")
    >>> f.verdict, f.fixed_verdict, [j.verdict for j in f.items]
    ('holds', 'holds', ['holds', 'holds'])
    """
    if not isinstance(comparisons, Mapping):
        raise TypeError(f"comparisons must be a mapping label -> Comparison, got "
                        f"{type(comparisons).__name__}")
    for k, c in comparisons.items():
        if not isinstance(c, Comparison):
            raise TypeError(f"comparisons[{k!r}] must be a Comparison, got "
                            f"{type(c).__name__}")
    claim = as_choice(claim, "claim", CLAIMS)
    labels = list(comparisons)
    adjusted, m = {}, {}
    for r in READINGS:
        ps = [comparisons[k].reading(r).p for k in labels]
        m[r] = sum(p is not None for p in ps)
        adjusted[r] = holm(ps) if m[r] > 1 else ps
    items = []
    for i, k in enumerate(labels):
        c = comparisons[k]
        p = {r: adjusted[r][i] for r in READINGS}
        v = {r: verdict(c.reading(r), claim, p_adjusted=p[r] if m[r] > 1 else None)
             for r in READINGS}
        items.append(Judgement(str(k), c, claim, p, v, dict(m)))
    return Family(str(name), claim, tuple(items), m)


# --------------------------------------------------------------------------- universal claims
def rate_interval(k, n, confidence=CONFIDENCE) -> tuple:
    """The Clopper-Pearson ("exact" binomial) interval of a rate with ``k`` successes in
    ``n`` independent trials: ``(Beta(a/2; k, n-k+1), Beta(1-a/2; k+1, n-k))``, 0 and 1 at
    the ends.

    Examples
    --------
    >>> [round(x, 4) for x in rate_interval(48, 100)]
    [0.379, 0.5822]
    >>> [round(x, 4) for x in rate_interval(100, 100)]
    [0.9638, 1.0]
    """
    n = as_int(n, "n", 1)
    k = as_int(k, "k", 0, n)
    a = 1.0 - as_real(confidence, "confidence", 0.0, 1.0, lo_open=True, hi_open=True)
    lo = 0.0 if k == 0 else float(_sps.beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(_sps.beta.ppf(1 - a / 2, k + 1, n - k))
    return lo, hi


@dataclass(frozen=True)
class Universal:
    """A claim on every case, from 0/1 outcomes per configuration (:func:`every_case`)."""

    verdict: str
    rate: float
    counterexamples: int
    n_runs: int
    n_configurations: int
    clean_configurations: int
    random: object
    fixed: Difference

    def numbers(self) -> dict:
        """A report's numbers: the rate, both readings, the counterexamples."""
        r = self.random
        if isinstance(r, tuple):
            rnd = (f"{self.clean_configurations} of {self.n_configurations} configurations "
                   f"without a counterexample: share of random layouts "
                   f"[{r[0]:.4f}, {r[1]:.4f}] (Clopper-Pearson, "
                   f"{round(100 * CONFIDENCE)} %)")
        else:
            rnd = r.text(4)
        return {"rate": round(self.rate, 4),
                "rule": "universal: a counterexample decides fails, none holds (on the "
                        "sample)",
                "counterexamples (runs)": self.counterexamples,
                "rate, topologies random": rnd,
                "rate, topologies fixed": self.fixed.text(4),
                "n configurations": self.n_configurations, "n runs": self.n_runs}


def every_case(outcomes, *, exact=False, confidence=CONFIDENCE) -> Universal:
    """A universal claim ("every configuration") from ``{configuration: 0/1 outcomes of
    its runs}``: fails with a counterexample, holds without one; the rate's interval under
    both readings -- random: Clopper-Pearson over the configurations for ``exact`` data
    (one deterministic outcome each), else the t-interval over the configurations' rates;
    fixed: exact for ``exact`` data, else the seeds' Welch interval.

    Examples
    --------
    >>> u = every_case({0: [1.0], 1: [0.0], 2: [1.0]}, exact=True)
    >>> u.verdict, u.counterexamples, u.fixed.text(2)
    ('fails', 1, '+0.67 (exact: deterministic; 3 runs, 3 topologies)')
    """
    g = _as_groups(outcomes, "outcomes")
    for c, x in g.items():
        if not np.all((x == 0.0) | (x == 1.0)):
            raise ValueError(f"outcomes[{c!r}] must be 0/1 outcomes, got {x.tolist()}")
    exact = as_bool(exact, "exact")
    n_runs = int(sum(x.size for x in g.values()))
    fails = int(sum((x == 0.0).sum() for x in g.values()))
    clean = int(sum(bool(np.all(x == 1.0)) for x in g.values()))
    fixed = mean_interval(g, exact=exact, reading="fixed", confidence=confidence)
    random = (rate_interval(clean, len(g), confidence) if exact else
              mean_interval(g, reading="random", confidence=confidence))
    return Universal("fails" if fails else "holds",
                     float(np.mean([x.mean() for x in g.values()])), fails, n_runs, len(g),
                     clean, random, fixed)


def groups(df, value="total_utility", topology="topology_seed") -> dict:
    """``{topology: values}`` of the rows of a runs table ``df`` (NaN values dropped)."""
    d = df[[topology, value]].dropna()
    return {t: g[value].to_numpy(dtype=float) for t, g in d.groupby(topology, sort=True)}
