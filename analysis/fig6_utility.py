"""Fig. 6: total utility against the number of subchannels K, from the sweep runner.

The runs are the sweep ``analysis/specs/fig6.toml`` (N = 10, the 500 m cell, K = 1..5,
3 topologies x 5 learner seeds, equal budgets of 1 500 environment steps): the learners
**dqn** (Algorithm 1), **shared_dqn** and **vdn** (:mod:`u2dmarkov.learn.coop`), **pg**
(REINFORCE) and **iql** (single-agent Q-learning), the fixed policies **hover** and
**to-target** and the exact cooperative references **coop-ascent** (a lower bound on the
cooperative optimum: a feasible joint trajectory) and **coop-bound** (a proven upper bound),
each joint policy's exploitability (:func:`u2dmarkov.game.equilibrium.exploitability`).
``python3 -m analysis --only fig6_utility --with-learning`` runs or resumes it into
``<out>/runs/fig6`` (:mod:`analysis.learning_sweep`); :func:`from_stored` summarises the
folder, which ``python3 -m analysis`` does without training.

Statistics (:mod:`u2dmarkov.results.stats`, docs/decisions.md D35): every mean is over
topologies of the seed means, with its 95 % interval under both readings (topologies
random: a t-interval over the topologies; topologies fixed: the seeds' Welch interval, or
*exact* for a deterministic algo); the figure draws the fixed one (the seed noise).  Every
verdict is a paired difference by topology and reads holds / fails / inconclusive *at
this budget*.  **Families** (Holm within each, per reading): a claim "A beats B at every
K" is one family, its comparisons the values of K; "the utility grows with K for every
algorithm" is one family of every (algo, K -> K + 1) step.  A family's verdict is the
conjunction of its cases (holds if every case holds, fails if any fails, else
inconclusive), the verdict word the random reading's, the fixed reading's beside it; no
number pooled over K is reported (effects of opposite sign would cancel).

Quick (CI): :data:`QUICK_SPEC`, N = 3, 100 m cell, C = 10, K = 1..3, 2 topologies x 2
seeds, 100 environment steps, every algo, through the same code into
``figures/quick/runs/fig6``.
"""
from __future__ import annotations

import os

import numpy as np
import pandas as pd

from u2dmarkov import Params
from u2dmarkov.runs.folder import RUNS
from u2dmarkov.runs.spec import REFERENCES, SweepSpec, load_spec

from u2dmarkov.results import stats as S
from u2dmarkov.results.summary import paired, select, summarize

from . import learning_common as L
from . import learning_sweep as LS
from u2dmarkov.results.plotting import algo_style

from .common import Verdict, caption_for, figure, integer_ticks, save_figure

__all__ = ["main", "from_stored", "verdicts", "summary", "sweep_spec", "NAME", "SPEC",
           "QUICK_SPEC",
           "LEARNERS", "BASELINES", "REFERENCES"]

NAME = "fig6_utility"
#: The full sweep.
SPEC = LS.SPECS_DIR / "fig6.toml"
LEARNERS = ("dqn", "shared_dqn", "vdn", "pg", "iql")
BASELINES = ("hover", "to-target")
#: Quick mode: every algo on a tiny set-up (~25 s of CPU).
QUICK_SPEC = {"algos": list(LEARNERS + BASELINES + REFERENCES), "seeds": 2,
              "topology_seeds": [0, 1], "budget": 100, "max_cycles": L.QUICK_CYCLES,
              "hidden": 1, "exploitability": True, "eval_every": 2,
              "cross": {"n_subchannels": [1, 2, 3]},
              "params": {"n_uavs": 3, "cell_radius": L.QUICK_RADIUS}}
#: Local worker processes of a full run (the lead's machine: 2 cores).
FULL_WORKERS = max(1, min(2, os.cpu_count() or 1))
K = "n_subchannels"


def sweep_spec(quick=False) -> SweepSpec:
    """Fig. 6's sweep: :data:`QUICK_SPEC` or the committed :data:`SPEC`."""
    return SweepSpec.from_dict(QUICK_SPEC, "fig6 quick spec") if quick else load_spec(SPEC)


def main(out_dir=None, quick=False, seed=0, workers=None):
    """Run or resume the Fig. 6 sweep into ``<out_dir>/runs/fig6``, then summarise it
    (:func:`from_stored`).  ``seed`` is not used: the spec fixes the seeds (a sweep's run
    seeds are derived from each run's identity, :func:`u2dmarkov.runs.spec.run_seed`)."""
    folder = LS.runs_dir(out_dir, "fig6")
    LS.run(sweep_spec(quick), folder, workers or (1 if quick else FULL_WORKERS),
           progress=not quick)
    return from_stored(out_dir, quick)[0]


def from_stored(out_dir=None, quick=False):
    """The summary table, the figure and the verdicts from the rows stored in
    ``<out_dir>/runs/fig6``; returns ``(verdicts, [the runs table])``.
    ``FileNotFoundError`` if the folder has no rows."""
    folder = LS.runs_dir(out_dir, "fig6")
    df = LS.read(folder)
    name = NAME + ("_quick" if quick else "")
    table = summary(df)
    _plot(table, df, sweep_spec(quick), out_dir, name, quick)
    return verdicts(df, name + ".png"), [f"runs/fig6/{RUNS}"]


def summary(df) -> pd.DataFrame:
    """Per (quantity, algo, K): mean over topologies of the seed means, its 95 % interval
    under both readings, runs, topologies (docs/data.md, ``fig6_utility.csv``)."""
    parts = []
    for q in ("total_utility", "exploitability"):
        s = summarize(df, ("algo", K), q)
        s.insert(0, "quantity", q)
        parts.append(s)
    out = pd.concat(parts, ignore_index=True).rename(columns={K: "K"})
    order = {a: i for i, a in enumerate(LEARNERS + BASELINES + REFERENCES)}
    return out.sort_values(["quantity", "algo", "K"], key=lambda c: c.map(order)
                           if c.name == "algo" else c, ignore_index=True)


def _claim(df, a, b, text, png, claim=">"):
    """One verdict row: ``a <claim> b`` at every K, a family over the values of K."""
    comps = {}
    for k in sorted(df[K].unique()):
        c = paired(select(df, algo=a, **{K: k}), select(df, algo=b, **{K: k}))
        if c is not None:
            comps[f"K={int(k)}: {a} - {b}"] = c
    if not comps:
        return None
    fam = S.judge(comps, claim, f"the {len(comps)} values of K")
    return Verdict(text, fam.verdict, fam.numbers(3), png)


_LABEL = {"dqn": "multi-agent DQN", "shared_dqn": "parameter-shared DQN", "vdn": "VDN",
          "pg": "policy gradient", "iql": "single-agent Q-learning",
          "hover": "hover (baseline)", "to-target": "fly to target (baseline)",
          "coop-ascent": "cooperative lower reference (ascent)",
          "coop-bound": "cooperative upper bound"}


def verdicts(df, png):
    """The Fig. 6 verdicts from a runs table (recomputable from ``runs.csv``)."""
    present = set(df.algo)
    specs = [("dqn", "pg", "Fig. 6: the multi-agent DQN achieves a higher total utility "
                           "than policy gradient (every K, at this budget)"),
             ("dqn", "iql", "Fig. 6: the multi-agent DQN achieves a higher total utility "
                            "than single-agent Q-learning (every K, at this budget)")]
    for a in LEARNERS:
        for b in BASELINES:
            specs.append((a, b, f"Fig. 6 (added): {_LABEL[a]} beats {_LABEL[b]} (every K, "
                                "at this budget)"))
    for a in ("shared_dqn", "vdn"):
        specs.append((a, "dqn", f"Fig. 6 (added): {_LABEL[a]} beats the independent "
                                "multi-agent DQN (every K, at this budget)"))
    out = []
    for a, b, text in specs:
        if a in present and b in present:
            v = _claim(df, a, b, text, png)
            if v is not None:
                out.append(v)
    # the utility grows with K: neighbouring K, paired by topology, every algo present
    comps = {}
    ks = sorted(df[K].unique())
    for a in [x for x in LEARNERS + BASELINES + REFERENCES if x in present]:
        for k0, k1 in zip(ks, ks[1:]):
            c = paired(select(df, algo=a, **{K: k1}), select(df, algo=a, **{K: k0}))
            if c is not None:
                comps[f"{a}: K={k0}->{k1}"] = c
    if comps:
        fam = S.judge(comps, ">", f"the {len(comps)} steps K -> K + 1 of every algorithm")
        out.append(Verdict("Fig. 6: for every algorithm the total utility increases with the "
                           "number of subchannels K (each step K -> K + 1, paired by "
                           "topology)", fam.verdict, fam.numbers(3), png))
    return out


#: The order in which the algos are drawn (their styles: one table for every figure,
#: :data:`u2dmarkov.results.plotting.ALGO_STYLES`).
_DRAW_ORDER = BASELINES + REFERENCES + LEARNERS


def _plot(table, df, spec, out_dir, name, quick):
    fig, ax = figure(1, 2, figsize=(12, 4.4))
    for panel, q in ((0, "total_utility"), (1, "exploitability")):
        t = table[table.quantity == q]
        algos = [a for a in _DRAW_ORDER if a in set(t.algo)]
        for a in algos:
            g = t[t.algo == a]
            ks = g.K.to_numpy(dtype=float)
            st = algo_style(a)
            if a in LEARNERS:
                ks = ks + 0.05 * (LEARNERS.index(a) - 2)
            if g.exact.all():                   # deterministic: a line, no interval
                st["label"] += " (exact)"
                ax[panel].plot(ks, g["mean"], **st)
                continue
            lo = np.nan_to_num(g["mean"] - g.fixed_low)
            hi = np.nan_to_num(g.fixed_high - g["mean"])
            ax[panel].errorbar(ks, g["mean"], yerr=[lo, hi], capsize=3, **st)
        integer_ticks(ax[panel].xaxis)
    handles, labels = ax[0].get_legend_handles_labels()    # every algo is in panel (a)
    fig.legend(handles, labels, fontsize=7, loc="outside upper center", ncol=3)
    ax[0].set(xlabel="number of subchannels K", ylabel="total utility",
              title="(a) total utility (mean, 95 % interval over seeds, topologies "
                    "fixed)")
    ax[1].set(xlabel="number of subchannels K", ylabel="exploitability",
              title="(b) exploitability of the joint policy (0: an equilibrium)")
    n_seeds = int(df.seed.dropna().nunique())     # what the rows hold, not what the spec asks
    p = Params.from_dict(spec.params)
    cap = caption_for(p, N=p.n_uavs, C=spec.max_cycles,
                      topologies=int(df.topology_seed.nunique()),
                      seeds=n_seeds, budget=f"{spec.budget} steps",
                      R=f"{p.cell_radius:g} m", runs=len(df))
    if quick:
        cap = "QUICK (N=3, 100 m cell, short training): " + cap
    save_figure(fig, out_dir, name, cap, table)
