r"""The statistics of every learning verdict: paired differences with 95 % intervals and
the holds / fails / inconclusive rule.

The data of a learning comparison are runs of two algorithms (or variants of one) ``A``
and ``B`` on the same ``T`` topologies ``t`` (devices and targets; every algo of a
topology sees the same ones) with ``n_{A,t}``, ``n_{B,t}`` learner seeds each.  The
comparison is **paired by topology**: per topology the difference of the seed means
``d_t = mean_s A[t, s] - mean_s B[t, s]``, and the estimate is their mean over topologies

.. math::
    \hat\Delta = \frac{1}{T} \sum_t \bigl(\bar A_t - \bar B_t\bigr), \qquad
    \widehat{\mathrm{Var}}(\hat\Delta) = \frac{1}{T^2} \sum_t
    \Bigl(\frac{s^2_{A,t}}{n_{A,t}} + \frac{s^2_{B,t}}{n_{B,t}}\Bigr),

``s^2`` the unbiased sample variances over seeds.

**What is inferred** (a decision, docs/decisions.md, D35): the *topologies are fixed* -- the
estimand is ``Delta = (1/T) sum_t (E[A_t] - E[B_t])``, the expected difference over the
population of learner seeds *on these topologies*; the topology-to-topology spread is not
sampled (three topologies are too few to generalise to the disc's population, and a
between-topology interval on T = 3 would have 2 degrees of freedom).  The interval
accounts for the seed noise within topologies only.

**The interval** (``method="welch"``, the default): the Welch-Satterthwaite t-interval
``Delta_hat +- t_{df, 0.975} sqrt(Var_hat)`` with

.. math::
    \nu = \frac{\bigl(\sum_j v_j\bigr)^2}{\sum_j v_j^2 / (n_j - 1)}, \qquad
    v_j = \frac{s^2_j}{n_j T^2},

the sum over every (topology, side) sample ``j`` with ``n_j >= 2``.  For ``T = 1`` it is
exactly ``scipy.stats.ttest_ind(a, b, equal_var=False).confidence_interval()``.  The
alternative ``method="bootstrap"`` is :func:`scipy.stats.bootstrap` resampling the seeds
*within* each topology (a stratified bootstrap: each topology's runs of each side are a
separate sample), percentile interval, its ``random_state`` from a
:class:`numpy.random.SeedSequence`; with five seeds a topology it is somewhat narrower than
the t-interval (the bootstrap's variance has the factor ``(n - 1) / n``), which is why the
t-interval is the default.

**Deterministic sides** (hover, fly-to-target, the cooperative references: one run per
topology): ``exact_a`` / ``exact_b`` say so; such a side has zero within-topology variance
and contributes its values as constants.  Two exact sides give a zero-width interval (the
difference is known exactly).

**One seed**: a non-exact side with a single run on some topology has no variance
estimate; the result then has no interval (``low = high = None``, ``reason`` says why) and
its verdict is ``inconclusive``.

**The verdict** (:func:`verdict`) of a claim ``A > B`` (``">"``), ``A >= B`` (``">="``),
``A < B`` (``"<"``) or ``A <= B`` (``"<="``): ``holds`` if the whole interval is on the
claimed side of 0, ``fails`` if the whole interval is on the other side, ``inconclusive``
otherwise (the interval straddles 0, or there is none) -- "at this budget": the learners'
results are for the budget they were trained with.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy import stats as _sps

__all__ = ["CONFIDENCE", "BOOTSTRAP_RESAMPLES", "CLAIMS", "Difference", "paired_difference",
           "mean_interval", "verdict", "groups"]

#: Confidence level of every interval.
CONFIDENCE = 0.95
#: Bootstrap resamples (scipy's default).
BOOTSTRAP_RESAMPLES = 9999
#: The claims :func:`verdict` judges: ``A op B``.
CLAIMS = (">", ">=", "<", "<=")
_METHODS = ("welch", "bootstrap")


@dataclass(frozen=True)
class Difference:
    """A paired difference ``A - B`` (module docstring).

    Attributes
    ----------
    estimate : float
        ``mean_t (mean_s A[t, s] - mean_s B[t, s])``.
    low, high : float or None
        The interval at ``confidence``; ``None`` if there is none (``reason`` says why).
    se : float or None
        Standard error of ``estimate`` (the Welch formula; also given for the bootstrap).
    df : float or None
        Satterthwaite's degrees of freedom (``inf`` when the variance is known to be 0).
    n_a, n_b : int
        Runs of each side in all.
    n_topologies : int
    method : str
    confidence : float
    reason : str
        Empty, or why there is no interval.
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

    @property
    def has_interval(self) -> bool:
        return self.low is not None

    def text(self, digits=3) -> str:
        """``"+1.23 [0.45, 2.01] (15 vs 15 runs, 3 topologies)"``."""
        est = f"{self.estimate:+.{digits}f}"
        ci = (f"[{self.low:.{digits}f}, {self.high:.{digits}f}]" if self.has_interval
              else f"(no interval: {self.reason})")
        runs = f"{self.n_a} vs {self.n_b} runs" if self.n_b else f"{self.n_a} runs"
        return f"{est} {ci} ({runs}, {self.n_topologies} topologies)"


def _as_groups(x, name):
    """``{topology: 1-D float array}`` from a mapping (or a sequence, indexed 0..)."""
    if isinstance(x, Mapping):
        items = list(x.items())
    elif isinstance(x, (list, tuple)):
        items = list(enumerate(x))
    else:
        raise TypeError(f"{name} must be a mapping topology -> values (or a list of value "
                        f"arrays), got {type(x).__name__}")
    out = {}
    for t, v in items:
        a = np.atleast_1d(np.asarray(v, dtype=float))
        if a.ndim != 1 or a.size == 0:
            raise ValueError(f"{name}[{t!r}] must be a non-empty 1-D list of values, got "
                             f"shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name}[{t!r}] must be finite, got {a.tolist()}")
        out[t] = a
    if not out:
        raise ValueError(f"{name} must hold at least one topology")
    return out


def _check_exact(g, name):
    for t, a in g.items():
        if a.size != 1 and np.ptp(a) != 0.0:
            raise ValueError(f"{name} is exact (deterministic) but topology {t!r} has "
                             f"differing values {a.tolist()}")


def _welch(means, variances, counts, n_top, confidence):
    """Kernel: estimate, se, df, low, high from per-sample means ``(J,)`` (signed), sample
    variances (0 for exact samples) and counts (``inf`` for exact samples), broadcasting
    over leading axes (``(..., J)``)."""
    means, variances, counts = (np.asarray(x, dtype=float) for x in (means, variances,
                                                                      counts))
    est = means.sum(axis=-1) / n_top
    v = variances / (counts * n_top ** 2)              # 0 for exact samples
    var = v.sum(axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        den = np.where(np.isfinite(counts), v ** 2 / (counts - 1.0), 0.0).sum(axis=-1)
        df = np.where(den > 0, var ** 2 / np.where(den > 0, den, 1.0), np.inf)
    se = np.sqrt(var)
    q = _sps.t.ppf(0.5 + confidence / 2.0, df)
    q = np.where(np.isfinite(df), q, _sps.norm.ppf(0.5 + confidence / 2.0))
    return est, se, df, est - q * se, est + q * se


def paired_difference(a, b, *, exact_a=False, exact_b=False, method="welch",
                      confidence=CONFIDENCE, seed=0, n_resamples=BOOTSTRAP_RESAMPLES
                      ) -> Difference:
    r"""The paired difference ``A - B`` over topologies with its interval (module
    docstring).

    .. math::
        \hat\Delta = \frac1T \sum_t (\bar A_t - \bar B_t) \pm t_{\nu}\,
        \frac1T \sqrt{\sum_t s^2_{A,t}/n_{A,t} + s^2_{B,t}/n_{B,t}}

    Parameters
    ----------
    a, b : mapping topology -> array_like
        Each side's values (e.g. total utilities) per topology, one per seed; both must
        hold the same topologies.
    exact_a, exact_b : bool
        The side is deterministic (one run per topology, zero variance).
    method : "welch" or "bootstrap"
    confidence : float in (0, 1)
    seed : int or numpy.random.SeedSequence
        The bootstrap's randomness (unused by ``"welch"``).
    n_resamples : int

    Returns
    -------
    Difference

    Examples
    --------
    >>> d = paired_difference({0: [3.0, 4.0, 5.0], 1: [6.0, 6.5, 7.0]},
    ...                       {0: [1.0], 1: [2.0]}, exact_b=True)
    >>> round(d.estimate, 6), round(d.low, 3), round(d.high, 3), d.n_a, d.n_b
    (3.75, 2.711, 4.789, 6, 2)
    >>> verdict(d, ">")
    'holds'
    """
    ga, gb = _as_groups(a, "a"), _as_groups(b, "b")
    if set(ga) != set(gb):
        raise ValueError(f"a and b must hold the same topologies, got {sorted(ga, key=str)} "
                         f"and {sorted(gb, key=str)}")
    if method not in _METHODS:
        raise ValueError(f"method must be one of {_METHODS}, got {method!r}")
    if not (isinstance(confidence, float) and 0.0 < confidence < 1.0):
        raise ValueError(f"confidence must be a float in (0, 1), got {confidence!r}")
    if exact_a:
        _check_exact(ga, "a")
    if exact_b:
        _check_exact(gb, "b")
    tops = list(ga)
    n_top = len(tops)
    n_a = sum(1 if exact_a else ga[t].size for t in tops)
    n_b = sum(1 if exact_b else gb[t].size for t in tops)
    means, variances, counts = [], [], []
    for g, sign, exact in ((ga, 1.0, exact_a), (gb, -1.0, exact_b)):
        for t in tops:
            x = g[t]
            means.append(sign * x.mean())
            variances.append(0.0 if exact or x.size < 2 else x.var(ddof=1))
            counts.append(math.inf if exact else float(x.size))
    est = float(np.sum(means) / n_top)
    single = [f"{side} topology {t!r}" for g, side, exact in ((ga, "A", exact_a),
                                                              (gb, "B", exact_b))
              for t in tops if not exact and g[t].size < 2]
    if single:
        return Difference(est, None, None, None, None, n_a, n_b, n_top, method, confidence,
                          "one seed on " + ", ".join(single) + ": no variance estimate")
    _, se, df, lo, hi = (float(x) for x in _welch(means, variances, counts, n_top,
                                                    confidence))
    if method == "bootstrap" and se > 0.0:
        lo, hi = _bootstrap(ga, gb, exact_a, exact_b, tops, confidence, seed, n_resamples)
    return Difference(est, lo, hi, se, df, n_a, n_b, n_top, method, confidence)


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

    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    res = _sps.bootstrap(tuple(samples), statistic, n_resamples=n_resamples,
                         confidence_level=confidence, method="percentile", vectorized=True,
                         random_state=np.random.default_rng(ss))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def mean_interval(a, *, exact=False, method="welch", confidence=CONFIDENCE, seed=0
                  ) -> Difference:
    """The mean over topologies of the seed means of one algo, with its interval: the
    paired difference against an exact zero (same conventions; ``n_b`` is 0).

    Examples
    --------
    >>> m = mean_interval({0: [1.0, 2.0, 3.0]})
    >>> m.estimate, round(m.low, 4), round(m.high, 4)
    (2.0, -0.4841, 4.4841)
    """
    g = _as_groups(a, "a")
    d = paired_difference(g, {t: [0.0] for t in g}, exact_a=exact, exact_b=True,
                          method=method, confidence=confidence, seed=seed)
    return dataclasses.replace(d, n_b=0)


def verdict(diff: Difference, claim: str = ">") -> str:
    """``holds`` / ``fails`` / ``inconclusive`` for the claim ``A <claim> B`` from the
    interval of ``A - B`` (module docstring).

    ``">"``: holds if ``low > 0``, fails if ``high <= 0``; ``">="``: holds if
    ``low >= 0``, fails if ``high < 0``; ``"<"`` and ``"<="`` mirrored.  No interval:
    inconclusive.

    Examples
    --------
    >>> d = Difference(1.0, 0.5, 1.5, 0.25, 10.0, 5, 5, 1)
    >>> verdict(d, ">"), verdict(d, "<"), verdict(d, "<=")
    ('holds', 'fails', 'fails')
    """
    if not isinstance(diff, Difference):
        raise TypeError(f"diff must be a Difference, got {type(diff).__name__}")
    if claim not in CLAIMS:
        raise ValueError(f"claim must be one of {CLAIMS}, got {claim!r}")
    if not diff.has_interval:
        return "inconclusive"
    lo, hi = diff.low, diff.high
    if claim in ("<", "<="):                      # A < B  <=>  B - A > 0
        lo, hi = -hi, -lo
        claim = ">" if claim == "<" else ">="
    if claim == ">":
        return "holds" if lo > 0 else ("fails" if hi <= 0 else "inconclusive")
    return "holds" if lo >= 0 else ("fails" if hi < 0 else "inconclusive")


def groups(df, value="total_utility", topology="topology_seed") -> dict:
    """``{topology: values}`` of the rows of a runs table ``df`` (NaN values dropped)."""
    d = df[[topology, value]].dropna()
    return {t: g[value].to_numpy(dtype=float) for t, g in d.groupby(topology, sort=True)}
