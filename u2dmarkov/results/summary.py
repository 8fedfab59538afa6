"""Summaries and paired comparisons of a sweep's runs table
(:func:`~u2dmarkov.results.read.read_sweep`), through :mod:`u2dmarkov.results.stats`.

* :func:`paired` -- two row sets (e.g. one algo and another) as one
  :class:`~u2dmarkov.results.stats.Comparison`, paired by topology (and by crossed keys
  ``within``, averaged within a topology for the random reading);
* :func:`summarize` -- per group (e.g. algo and K): the mean over topologies of the seed
  means with its interval under both readings;
* :func:`compare_to_baseline` -- per group, each algo minus a baseline algo, both
  readings, with Holm-adjusted p-values within the group (the algos compared to the
  baseline in one group are one family);
* :func:`curve_bands` -- the same summary per episode of a long curves table.

A group is *exact* (deterministic) when every run in it is of a deterministic algo
(:data:`u2dmarkov.runs.spec.DETERMINISTIC_ALGOS`).  Rows with an empty value (a diverged
run) are left out and counted in ``n_missing``.
"""
from __future__ import annotations

import numpy as np

from ..runs.spec import DETERMINISTIC_ALGOS
from ..util.checks import as_real
from . import stats as S

__all__ = ["SUMMARY_COLUMNS", "COMPARE_COLUMNS", "is_exact", "select", "paired",
           "summarize", "compare_to_baseline", "curve_bands"]

#: The interval columns of :func:`summarize` after the group's own.
SUMMARY_COLUMNS = ("mean", "exact", "random_low", "random_high", "fixed_low", "fixed_high",
                   "n_runs", "n_topologies")
#: The columns of :func:`compare_to_baseline` after the group's own.
COMPARE_COLUMNS = ("algo", "baseline", "estimate", "random_low", "random_high", "random_p",
                   "random_p_holm", "fixed_exact", "fixed_low", "fixed_high", "fixed_p",
                   "fixed_p_holm", "n_topologies", "n_runs", "n_baseline_runs")


def is_exact(algo) -> bool:
    """Whether ``algo`` is deterministic (one run per topology, no sampling error).

    Examples
    --------
    >>> is_exact("to-target"), is_exact("dqn")
    (True, False)
    """
    return algo in DETERMINISTIC_ALGOS


def _frame(df, name="df"):
    import pandas as pd

    if not isinstance(df, pd.DataFrame):
        raise TypeError(f"{name} must be a pandas DataFrame (rows of read_sweep), got "
                        f"{type(df).__name__}")
    return df


def _columns(df, cols, name="df"):
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise ValueError(f"{name} has no column(s) {missing}; its columns: "
                         f"{', '.join(map(str, df.columns))}")


def _as_keys(by, name):
    if isinstance(by, str):
        return (by,)
    if not isinstance(by, (list, tuple)) or not all(isinstance(k, str) for k in by):
        raise TypeError(f"{name} must be a column name or a list of them, got {by!r}")
    return tuple(by)


def select(df, **where):
    """Rows of ``df`` whose columns equal the given values.

    Examples
    --------
    >>> import pandas as pd
    >>> select(pd.DataFrame({"algo": ["a", "b"], "k": [1, 2]}), algo="b").k.tolist()
    [2]
    """
    _columns(_frame(df), list(where))
    m = np.ones(len(df), dtype=bool)
    for k, v in where.items():
        m &= (df[k] == v).to_numpy()
    return df[m]


def _strata(df, within, value):
    """``{(topology, *within): values}`` of the non-empty values."""
    cols = ["topology_seed", *within]
    d = df[cols + [value]].dropna()
    return {(k if isinstance(k, tuple) else (k,)): g[value].to_numpy(dtype=float)
            for k, g in d.groupby(cols, sort=True)}


def _exact(df):
    return bool(len(df)) and bool(df["algo"].map(is_exact).all()) if "algo" in df else False


def paired(a, b, *, value="total_utility", within=(), exact_a=None, exact_b=None,
           confidence=S.CONFIDENCE):
    """The paired comparison ``a - b`` of two row sets of a runs table (both readings,
    :func:`u2dmarkov.results.stats.compare`), on the strata (topology, ``within``...) both
    hold; ``None`` if they share none.

    Parameters
    ----------
    a, b : pandas.DataFrame
        Rows with ``topology_seed`` and ``value`` (and ``algo`` to infer exactness).
    value : str
        The column compared.
    within : sequence of str
        Crossed keys the comparison is also paired by (strata (topology, K, ...)); the
        random reading averages the strata of a topology first.
    exact_a, exact_b : bool, optional
        Whether a side is deterministic; default: every row's algo is.
    confidence : float in (0, 1)

    Returns
    -------
    Comparison or None
    """
    within = _as_keys(within, "within")
    for name, x in (("a", a), ("b", b)):
        _columns(_frame(x, name), ["topology_seed", value, *within], name)
    ga, gb = _strata(a, within, value), _strata(b, within, value)
    common = sorted(set(ga) & set(gb))
    if not common:
        return None
    ea = _exact(a) if exact_a is None else exact_a
    eb = _exact(b) if exact_b is None else exact_b
    return S.compare({k: ga[k] for k in common}, {k: gb[k] for k in common}, exact_a=ea,
                     exact_b=eb, confidence=confidence, cluster=lambda k: k[0])


def _interval_row(g, value, within, exact, confidence):
    st = _strata(g, within, value)
    if not st:
        return None
    kw = dict(exact_a=exact, exact_b=True, confidence=confidence)
    zero = {k: [0.0] for k in st}
    r = S.paired_difference(st, zero, reading="random", cluster=lambda k: k[0], **kw)
    f = S.paired_difference(st, zero, reading="fixed", **kw)
    return {"mean": f.estimate, "exact": f.exact,
            "random_low": np.nan if r.low is None else r.low,
            "random_high": np.nan if r.high is None else r.high,
            "fixed_low": np.nan if f.low is None else f.low,
            "fixed_high": np.nan if f.high is None else f.high,
            "n_runs": int(sum(v.size for v in st.values())), "n_topologies": r.n_topologies}


def summarize(runs, by=("algo",), value="total_utility", *, within=(),
              confidence=S.CONFIDENCE):
    """Per group of ``by``: the mean over topologies of the seed means of ``value``, with
    its 95 % interval under both readings (:data:`SUMMARY_COLUMNS`: ``random_*`` the
    t-interval over topologies, ``fixed_*`` the seeds' Welch interval, empty when the group
    is ``exact``), its runs and topologies.

    Examples
    --------
    >>> import pandas as pd
    >>> runs = pd.DataFrame({"algo": ["dqn"] * 4 + ["hover"] * 2,
    ...                      "topology_seed": [0, 0, 1, 1, 0, 1],
    ...                      "total_utility": [3.0, 4.0, 6.0, 6.5, 2.0, 5.0]})
    >>> s = summarize(runs)
    >>> s[["algo", "mean", "exact", "n_runs", "n_topologies"]].values.tolist()
    [['dqn', 4.875, False, 4, 2], ['hover', 3.5, True, 2, 2]]
    """
    import pandas as pd

    by, within = _as_keys(by, "by"), _as_keys(within, "within")
    _columns(_frame(runs, "runs"), [*by, "topology_seed", value, *within], "runs")
    as_real(confidence, "confidence", 0.0, 1.0, lo_open=True, hi_open=True)
    rows = []
    for key, g in runs.groupby(list(by), sort=True):
        key = key if isinstance(key, tuple) else (key,)
        r = _interval_row(g, value, within, _exact(g), confidence)
        if r is not None:
            rows.append({**dict(zip(by, key)), **r})
    return pd.DataFrame(rows, columns=[*by, *SUMMARY_COLUMNS])


def compare_to_baseline(runs, baseline, *, by=(), value="total_utility", within=(),
                        algos=None, confidence=S.CONFIDENCE):
    """Per group of ``by`` and algo: ``algo - baseline``, paired by topology on the
    topologies both have (and by ``within``), under both readings, with each reading's
    p-values Holm-adjusted over the algos of the group (:data:`COMPARE_COLUMNS`).

    Parameters
    ----------
    runs : pandas.DataFrame
        A runs table (:func:`~u2dmarkov.results.read.read_sweep`).
    baseline : str
        The algo every other is compared to.
    by : sequence of str
        Group columns (e.g. ``("n_subchannels",)``); one family per group.
    value : str
    within : sequence of str
        Crossed keys paired within (pooled over, for the random reading, within a topology).
    algos : sequence of str, optional
        The algos compared (default: every other algo of ``runs``, in order of appearance).
    confidence : float in (0, 1)

    Returns
    -------
    pandas.DataFrame
    """
    import pandas as pd

    by, within = _as_keys(by, "by"), _as_keys(within, "within")
    _columns(_frame(runs, "runs"), ["algo", "topology_seed", value, *by, *within], "runs")
    present = list(dict.fromkeys(runs["algo"]))
    if baseline not in present:
        raise ValueError(f"baseline {baseline!r} is not an algo of the runs; they have: "
                         f"{', '.join(present)}")
    others = [a for a in (present if algos is None else algos) if a != baseline]
    unknown = [a for a in others if a not in present]
    if unknown:
        raise ValueError(f"algos {unknown} are not in the runs; they have: "
                         f"{', '.join(present)}")
    out = []
    groups = runs.groupby(list(by), sort=True) if by else [((), runs)]
    for key, g in groups:
        key = key if isinstance(key, tuple) else (key,)
        base = g[g.algo == baseline]
        comps = {a: paired(g[g.algo == a], base, value=value, within=within,
                           confidence=confidence) for a in others}
        comps = {a: c for a, c in comps.items() if c is not None}
        if not comps:
            continue
        fam = S.judge(comps, ">", f"the {len(comps)} algos against {baseline}")
        for j in fam.items:
            out.append({**dict(zip(by, key)), **_compare_row(j, g, base, baseline, value)})
    return pd.DataFrame(out, columns=[*by, *COMPARE_COLUMNS])


def _compare_row(j, g, base, baseline, value):
    r, f = j.comparison.random, j.comparison.fixed

    def num(x):
        return np.nan if x is None else x
    a = g[g.algo == j.label]
    return {"algo": j.label, "baseline": baseline, "estimate": f.estimate,
            "random_low": num(r.low), "random_high": num(r.high), "random_p": num(r.p),
            "random_p_holm": num(j.p_holm["random"]), "fixed_exact": f.exact,
            "fixed_low": num(f.low), "fixed_high": num(f.high), "fixed_p": num(f.p),
            "fixed_p_holm": num(j.p_holm["fixed"]), "n_topologies": r.n_topologies,
            "n_runs": int(a[value].notna().sum()),
            "n_baseline_runs": int(base[value].notna().sum())}


def curve_bands(curves, by=("algo",), value="greedy_total", *, x="episode",
                confidence=S.CONFIDENCE):
    """:func:`summarize` of a long curves table
    (:func:`~u2dmarkov.results.read.read_curves`) per group of ``by`` and per ``x``: the band of ``value`` (rows where it
    is empty, between greedy evaluations, are left out)."""
    by = _as_keys(by, "by")
    _columns(_frame(curves, "curves"), [*by, x, value, "topology_seed"], "curves")
    return summarize(curves.dropna(subset=[value]), (*by, x), value,
                     confidence=confidence)
