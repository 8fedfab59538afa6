"""What the sweep-based learning analyses (Figs. 6 and 7) share: where a figure's sweep
folder lives, running or resuming it, reading its rows and curves, and the paired
comparisons of :mod:`analysis.stats` on a runs table.

A figure's sweep folder is ``<out_dir>/runs/<name>`` (``figures/runs/fig6`` for the full
run, ``figures/quick/runs/fig6`` in quick mode): the same code runs both, only the spec
differs.  :func:`run` resumes a folder (:func:`u2dmarkov.runs.execute.run_sweep`), so a long
run can span sessions; :func:`read` gives its rows (``FileNotFoundError`` if it has none).
"""
from __future__ import annotations

import concurrent.futures as cf
from pathlib import Path

import numpy as np
import pandas as pd

from u2dmarkov.runs import execute
from u2dmarkov.runs.folder import CURVE, RUNS, RUNS_DIR, read_runs

from . import stats
from .common import out_dir_or_default

__all__ = ["SPECS_DIR", "runs_dir", "run", "read", "read_curves", "select", "compare",
           "summary", "combine"]

#: The committed sweep specs of the figures.
SPECS_DIR = Path(__file__).resolve().parent / "specs"


def runs_dir(out_dir, name) -> Path:
    """``<out_dir>/runs/<name>`` (``out_dir`` default ``figures``)."""
    return out_dir_or_default(out_dir) / "runs" / name


def run(spec, folder, workers=1, progress=False):
    """Run or resume ``spec`` into ``folder`` on ``workers`` local processes (1: here)."""
    if workers > 1:
        with cf.ProcessPoolExecutor(workers) as ex:
            return execute.run_sweep(spec, folder, ex, progress=progress)
    return execute.run_sweep(spec, folder, progress=progress)


def read(folder) -> pd.DataFrame:
    """The finished rows of a sweep folder (status ``ok``); ``FileNotFoundError`` if the
    folder has no ``runs.csv``."""
    path = Path(folder) / RUNS
    if not path.is_file():
        raise FileNotFoundError(f"no sweep rows in {str(folder)!r} ({RUNS} missing)")
    df = read_runs(folder)
    return df[df.status == "ok"].reset_index(drop=True)


def read_curves(folder, rows) -> pd.DataFrame:
    """The curves (``runs/<key>/curve.csv``) of ``rows`` (a runs table), stacked, with the
    row's ``key``, ``algo`` and ``topology_seed``; rows without a curve file are skipped."""
    parts = []
    for r in rows.itertuples(index=False):
        path = Path(folder) / RUNS_DIR / r.key / CURVE
        if path.is_file():
            c = pd.read_csv(path)
            c.insert(0, "key", r.key)
            c.insert(1, "algo", r.algo)
            c.insert(2, "topology_seed", r.topology_seed)
            parts.append(c)
    if not parts:
        return pd.DataFrame(columns=["key", "algo", "topology_seed", "episode", "env_steps",
                                     "train_total", "greedy_total"])
    return pd.concat(parts, ignore_index=True)


def select(df, **where) -> pd.DataFrame:
    """Rows of ``df`` whose columns equal the given values."""
    m = np.ones(len(df), dtype=bool)
    for k, v in where.items():
        m &= (df[k] == v).to_numpy()
    return df[m]


def _strata(df, by, value):
    """``{stratum: values}``: strata are the topology, or (topology, *by)."""
    cols = ["topology_seed", *by]
    d = df[cols + [value]].dropna()
    return {(k if isinstance(k, tuple) else (k,)): g[value].to_numpy(dtype=float)
            for k, g in d.groupby(cols, sort=True)}


def compare(a, b, *, exact_a=False, exact_b=False, value="total_utility", by=()):
    """:func:`analysis.stats.paired_difference` of two row sets of a runs table, paired by
    topology (and by the columns ``by``: pooled strata, e.g. ``("n_subchannels",)``), on
    the strata both hold; None if they share none."""
    ga, gb = _strata(a, by, value), _strata(b, by, value)
    common = sorted(set(ga) & set(gb))
    if not common:
        return None
    return stats.paired_difference({k: ga[k] for k in common}, {k: gb[k] for k in common},
                                   exact_a=exact_a, exact_b=exact_b)


def summary(df, by, value, exact) -> pd.DataFrame:
    """Per group of ``by``: the mean over topologies of the seed means of ``value`` with its
    95 % interval (:func:`analysis.stats.mean_interval`), runs and topologies.
    ``exact(group key) -> bool`` says whether the group is deterministic."""
    rows = []
    for key, g in df.groupby(list(by), sort=True):
        key = key if isinstance(key, tuple) else (key,)
        groups = stats.groups(g, value)
        if not groups:
            continue
        m = stats.mean_interval(groups, exact=exact(key))
        rows.append({**dict(zip(by, key)), "mean": m.estimate,
                     "ci_low": np.nan if m.low is None else m.low,
                     "ci_high": np.nan if m.high is None else m.high,
                     "n_runs": m.n_a, "n_topologies": m.n_topologies})
    return pd.DataFrame(rows, columns=[*by, "mean", "ci_low", "ci_high", "n_runs",
                                       "n_topologies"])


def combine(verdicts) -> str:
    """One verdict for a claim over several cases (e.g. "at every K"), from the verdicts of
    the cases: ``holds`` if it holds in every case; if it fails in some case, ``partly``
    when it holds in at least half of them (D24's grade) and ``fails`` otherwise; with no
    failure and some case undecided, ``inconclusive``.

    Examples
    --------
    >>> combine(["holds", "holds"]), combine(["holds", "inconclusive"])
    ('holds', 'inconclusive')
    >>> combine(["holds", "fails"]), combine(["fails", "inconclusive", "holds"]), combine([])
    ('partly', 'fails', 'inconclusive')
    """
    v = list(verdicts)
    if not v:
        return "inconclusive"
    n_hold = v.count("holds")
    if n_hold == len(v):
        return "holds"
    if "fails" in v:
        return "partly" if 2 * n_hold >= len(v) else "fails"
    return "inconclusive"
