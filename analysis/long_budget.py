"""The long-budget panel (issue 16, item 4): does "every learner stays below fly-to-target"
survive a 10x budget and an independent library?

Runs: the sweep ``analysis/specs/long_budget.toml`` (N = 10, the 500 m cell, K = 2,
topologies 0-2, 3 learner seeds, 15 000 environment steps = 500 episodes of C = 30
cycles, a greedy evaluation every 25 episodes): our **dqn** and **pg** and
Stable-Baselines3's **ppo** and **maskable-ppo** (shared policy, local observations:
:mod:`u2dmarkov.learn.outside`, docs/decisions.md D43), beside **hover**,
**to-target** (fly to target) and the exact cooperative references **coop-ascent** (a
feasible joint trajectory: a lower bound on the cooperative optimum) and **coop-bound** (a
proven upper bound).  ``python3 -m analysis --only long_budget --with-learning`` runs or
resumes it into ``<out>/runs/long_budget`` (:mod:`analysis.learning_sweep`);
:func:`from_stored` summarises the folder without training.

Verdicts (paired by topology, :mod:`u2dmarkov.results.stats`, D35: the verdict word is the
topologies-random reading's, the topologies-fixed reading's beside it; Holm within each
family; a side that is deterministic is exact, a difference of two such sides exact):

* **(a)** "every learner stays below fly-to-target at this budget": one family, a case per
  learner (``learner - to-target``), the conjunction of the cases.
* **(b)** "a 10x budget does not close the gap": per learner of ours (dqn, pg) the gain
  ``U(15 000) - U(1 500)`` against the gap it had at 1 500 steps, ``U(to-target) -
  U(1 500)``, the 1 500-step runs being Fig. 6's at the same K, settings and topologies
  (``<out>/runs/fig6``, read if there; never run here).  Per topology gain - gap is
  ``U(15 000) - U(to-target)``, so a case is judged on that difference, on the topologies
  both folders hold (one family over the learners); the numbers add the gain, the gap at
  1 500 steps and the share of it the budget closed.  Without Fig. 6's rows (or with
  other settings there) the verdict says so and is ``inconclusive``: nothing is made up.
* **(c)** the learners against the cooperative references: "every learner stays below the
  cooperative lower reference (coop-ascent)" judged as (a), with each learner's
  difference to the proven upper bound (coop-bound), the references' own differences to
  fly-to-target (exact) and the CPU-hours per learner (the sum of ``cpu_seconds``) as
  numbers.

A learner without rows is named in the claim it is missing from (never silently left
out).

Quick (CI): :data:`QUICK_SPEC`, Fig. 6's quick set-up (N = 3, 100 m cell, C = 10, 2
topologies x 2 seeds, Z = 1) at K = 2 and twice its budget (200 environment steps), every
algo, into ``<out>/runs/long_budget`` (``figures/quick/``).  The ppo and maskable-ppo runs
need the ``rl`` extra; without it the quick mode runs without them and the verdicts say so.
"""
from __future__ import annotations

import importlib.util

import numpy as np
import pandas as pd

from u2dmarkov import Params
from u2dmarkov.learn.outside import OUTSIDE_ALGOS
from u2dmarkov.runs.folder import RUNS
from u2dmarkov.runs.spec import CROSS_LEARNER_KEYS, SweepSpec, load_spec

from u2dmarkov.results import stats as S
from u2dmarkov.results.read import read_curves, sweep_info
from u2dmarkov.results.plotting import algo_style
from u2dmarkov.results.summary import curve_bands, paired, select, summarize

from . import fig6_utility as F6
from . import learning_sweep as LS
from .common import Verdict, caption_for, figure, save_figure

__all__ = ["main", "from_stored", "verdicts", "tables", "short_budget_rows", "sweep_spec",
           "rl_extra_available", "NAME", "FOLDER", "SHORT_FOLDER", "SPEC", "QUICK_SPEC",
           "LEARNERS", "OURS", "REFERENCE_ALGOS", "RL_MODULES", "TABLE_COLUMNS"]

NAME = "long_budget"
#: The sweep folders: this panel's, and Fig. 6's (the 1 500-step runs of verdict (b)).
FOLDER, SHORT_FOLDER = "long_budget", "fig6"
#: The full sweep.
SPEC = LS.SPECS_DIR / "long_budget.toml"
#: The learners: ours, then the outside ones (the rl extra).
OURS = ("dqn", "pg")
LEARNERS = OURS + tuple(OUTSIDE_ALGOS)
#: The deterministic references, drawn as lines at their utility.
REFERENCE_ALGOS = ("hover", "to-target", "coop-ascent", "coop-bound")
#: What the outside learners import (the ``rl`` extra).
RL_MODULES = ("torch", "stable_baselines3", "sb3_contrib", "supersuit")
K = "n_subchannels"
K_PANEL = 2
#: Quick mode: Fig. 6's quick set-up at K = 2, twice its budget (~12 s of CPU with the rl
#: extra, a third of it without).
QUICK_SPEC = {"algos": list(LEARNERS + REFERENCE_ALGOS), "seeds": F6.QUICK_SPEC["seeds"],
              "topology_seeds": list(F6.QUICK_SPEC["topology_seeds"]),
              "budget": 2 * F6.QUICK_SPEC["budget"], "max_cycles": F6.QUICK_SPEC["max_cycles"],
              "hidden": F6.QUICK_SPEC["hidden"], "eval_every": 5,
              "params": {**F6.QUICK_SPEC["params"], K: K_PANEL}}
#: The columns of ``long_budget.csv`` (docs/data.md).
TABLE_COLUMNS = ["kind", "algo", "env_steps", "mean", "exact", "random_low", "random_high",
                 "fixed_low", "fixed_high", "n_runs", "n_topologies", "cpu_hours"]


def rl_extra_available() -> bool:
    """Whether the ``rl`` extra is installed (:data:`RL_MODULES` findable; none imported)."""
    return all(importlib.util.find_spec(m) is not None for m in RL_MODULES)


def _missing_rl_text(quick):
    return (f"the rl extra (pip install \"u2dmarkov[rl]\") is not installed"
            + (", so the quick mode ran without them" if quick else " here"))


def sweep_spec(quick=False, rl=None) -> SweepSpec:
    """The panel's sweep: :data:`QUICK_SPEC` (without the outside learners when the rl
    extra is missing, ``rl`` default :func:`rl_extra_available`) or the committed
    :data:`SPEC`."""
    if not quick:
        return load_spec(SPEC)
    rl = rl_extra_available() if rl is None else rl
    d = dict(QUICK_SPEC)
    if not rl:
        d["algos"] = [a for a in d["algos"] if a not in OUTSIDE_ALGOS]
    return SweepSpec.from_dict(d, "long_budget quick spec")


def main(out_dir=None, quick=False, seed=0, workers=None):
    """Run or resume the panel's sweep into ``<out_dir>/runs/long_budget``, then summarise
    it (:func:`from_stored`).  The full spec needs the rl extra (``RuntimeError`` before any
    run without it); the quick one runs without it and says so.  ``seed`` is unused (the
    spec fixes the seeds).  Fig. 6's folder is only read."""
    if not quick and not rl_extra_available():
        raise RuntimeError(f"long_budget: the full spec runs {', '.join(OUTSIDE_ALGOS)}, "
                           "which need the rl extra (pip install \"u2dmarkov[rl]\")")
    LS.run(sweep_spec(quick), LS.runs_dir(out_dir, FOLDER),
           workers or (1 if quick else F6.FULL_WORKERS), progress=not quick)
    return from_stored(out_dir, quick)[0]


def from_stored(out_dir=None, quick=False):
    """The table, the figure and the verdicts from the rows stored in
    ``<out_dir>/runs/long_budget`` (and Fig. 6's 1 500-step rows in ``<out_dir>/runs/fig6``
    if there); returns ``(verdicts, [runs tables used])``.  ``FileNotFoundError`` if the
    panel's folder has no rows."""
    folder = LS.runs_dir(out_dir, FOLDER)
    df = LS.read(folder)
    short, why = short_budget_rows(out_dir, folder, df)
    used = [f"runs/{FOLDER}/{RUNS}"] + ([] if short is None else
                                        [f"runs/{SHORT_FOLDER}/{RUNS}"])
    name = NAME + ("_quick" if quick else "")
    curves = read_curves(folder, df[df.algo.isin(LEARNERS)])
    table = tables(df, curves)
    info = sweep_info(folder)
    params = _panel_params(info)
    _plot(table, df, params, info["fixed"], out_dir, name, quick)
    absent = _missing_rl_text(quick) if not rl_extra_available() else ""
    return verdicts(df, name + ".png", short=short, short_missing=why, k=params.n_subchannels,
                    absent_reason=absent), used


# --------------------------------------------------------------------------- Fig. 6's rows
def _panel_params(info) -> Params:
    """The panel's Params (its fixed settings; it crosses nothing)."""
    return Params.from_dict(info["fixed"]["params"])


def _learner_settings(fixed):
    return {k: fixed.get(k) for k in ("max_cycles", "hidden", "lr")} | {
        k: fixed.get(k, d) for k, d in (("invalid_action", "raise"), ("observation", "joint"))}


def short_budget_rows(out_dir, folder, df):
    """Fig. 6's rows of our learners at the panel's settings (its K, cell, UAVs, episode
    length, learner settings) on the panel's topologies, from ``<out_dir>/runs/fig6``:
    ``(rows, "")``, or ``(None, why)`` saying why there are none."""
    where = f"{SHORT_FOLDER} folder runs/{SHORT_FOLDER}"
    short_dir = LS.runs_dir(out_dir, SHORT_FOLDER)
    long_info = sweep_info(folder)
    try:
        rows = LS.read(short_dir)
        info = sweep_info(short_dir)
    except (FileNotFoundError, ValueError):
        return None, f"there is no {where} (Fig. 6's sweep) beside this one"
    p = _panel_params(long_info)
    cross = info["cross_keys"]
    diff = [f"{k} {v!r} vs {getattr(p, k)!r}" for k, v in info["fixed"]["params"].items()
            if getattr(p, k) != v]
    diff += [f"{k} {getattr(Params(), k)!r} (default) vs {getattr(p, k)!r}"
             for k in long_info["fixed"]["params"]
             if k not in info["fixed"]["params"] and k not in cross
             and getattr(Params(), k) != getattr(p, k)]
    mine, theirs = _learner_settings(long_info["fixed"]), _learner_settings(info["fixed"])
    diff += [f"{k} {theirs[k]!r} vs {mine[k]!r}" for k in mine
             if mine[k] != theirs[k] and k not in cross]
    if diff:
        return None, f"the {where} has other settings than this panel: " + ", ".join(diff)
    tops = sorted(set(df.topology_seed))
    r = rows[rows.algo.isin(OURS) & rows.topology_seed.isin(tops)]
    for k in cross:
        want = mine.get(k) if k in CROSS_LEARNER_KEYS else getattr(p, k)
        r = r[r[k] == want] if want is not None else r.iloc[:0]
    if not len(r):
        return None, (f"the {where} holds no {'/'.join(OURS)} rows at K = "
                      f"{p.n_subchannels} on topologies {', '.join(map(str, tops))}")
    return r, ""


# --------------------------------------------------------------------------- the table
def tables(df, curves) -> pd.DataFrame:
    """``long_budget.csv`` (docs/data.md): per learner and env step of its greedy curve the
    band (``kind = curve``), and per algo its final total utility with both intervals and
    its CPU-hours (``kind = final``)."""
    c = curve_bands(curves, ("algo",), "greedy_total", x="env_steps") if len(curves) else (
        pd.DataFrame(columns=["algo", "env_steps"]))
    c.insert(0, "kind", "curve")
    f = summarize(df, ("algo",))
    f.insert(0, "kind", "final")
    f["env_steps"] = f.algo.map(df.groupby("algo").budget.max())
    f["cpu_hours"] = f.algo.map(df.groupby("algo").cpu_seconds.sum() / 3600.0)
    order = {a: i for i, a in enumerate(LEARNERS + REFERENCE_ALGOS)}
    out = pd.concat([c, f], ignore_index=True).reindex(columns=TABLE_COLUMNS)
    out["_o"] = out.algo.map(lambda a: order.get(a, len(order)))
    out = out.sort_values(["kind", "_o", "env_steps"], kind="stable").drop(columns="_o")
    return out.reset_index(drop=True)


# --------------------------------------------------------------------------- verdicts
def _steps(n) -> str:
    """``15000 -> "15 000"``."""
    return f"{int(n):,}".replace(",", " ")


def _budget(df, algos):
    b = df[df.algo.isin(algos)].budget
    return int(b.max()) if len(b) else None


def _absent(df, algos, reason):
    gone = [a for a in algos if a not in set(df.algo)]
    if not gone:
        return "", {}
    why = reason if reason and set(gone) <= set(OUTSIDE_ALGOS) else "no rows in the runs table"
    return (f" -- {', '.join(gone)} not in the runs ({why})",
            {"learners not in the runs": f"{', '.join(gone)}: {why}"})


def _family(df, algos, ref, claim, name):
    base = select(df, algo=ref)
    comps = {}
    for a in algos:
        c = paired(select(df, algo=a), base)
        if c is not None:
            comps[f"{a} - {ref}"] = c
    return S.judge(comps, claim, name) if comps else None


def verdicts(df, png, *, short=None, short_missing="", k=K_PANEL, absent_reason=""):
    """The panel's verdicts (a)-(c) (module docstring) from its runs table ``df``, Fig. 6's
    1 500-step rows ``short`` (or ``None`` with ``short_missing`` saying why) and the
    reason learners may be absent (``absent_reason``); recomputable from ``runs.csv``."""
    learners = [a for a in LEARNERS if a in set(df.algo)]
    budget = _budget(df, learners)
    at = f"K = {k}, {_steps(budget)} env steps" if budget else f"K = {k}"
    note, extra = _absent(df, LEARNERS, absent_reason)
    out = []
    fam = _family(df, learners, "to-target", "<", f"the {len(learners)} learners")
    text = (f"Long budget ({at}): every learner ({', '.join(LEARNERS)}) stays below "
            "fly-to-target (each learner - fly-to-target, paired by topology; the "
            "conjunction of the learners)" + note)
    out.append(_verdict(text, fam, {"budget [env steps]": budget, **extra}, png))
    out.append(_gap_verdict(df, short, short_missing, at, budget, png))
    fam = _family(df, learners, "coop-ascent", "<", f"the {len(learners)} learners")
    text = (f"Long budget ({at}): every learner stays below the cooperative lower reference "
            "(coop-ascent, a feasible joint trajectory; each learner - coop-ascent, paired "
            "by topology), with the proven upper bound (coop-bound) beside it" + note)
    out.append(_verdict(text, fam, {**extra, **_reference_numbers(df, learners)}, png))
    return out


def _verdict(text, fam, numbers, png, unjudged="cannot be judged: no learner and "
                                                  "reference share a topology"):
    if fam is None:
        return Verdict(text + f" ({unjudged})", "inconclusive",
                       {**numbers, "not judged": unjudged}, png)
    return Verdict(text, fam.verdict, {**numbers, **fam.numbers(3)}, png)


def _gap_verdict(df, short, short_missing, at, budget, png):
    """(b): per learner of ours the gain over Fig. 6's budget against its gap there."""
    sb = None if short is None else _budget(short, OURS)
    times = f"{budget / sb:.3g}x" if sb and budget else "10x"
    head = f"Long budget ({at}): a {times} budget does not close the gap to fly-to-target"
    if short is None:
        why = short_missing or "Fig. 6's 1 500-step rows are not given"
        return Verdict(f"{head} (cannot be judged: {why})", "inconclusive",
                       {"not judged": why}, png)
    text = (f"{head}: our learners ({', '.join(OURS)}) gain less from {_steps(budget)} env "
            f"steps over Fig. 6's {_steps(sb)} than the gap to fly-to-target they had "
            f"(per topology gain - gap = U({_steps(budget)}) - U(fly-to-target); on the "
            "topologies both sweeps hold)")
    target = select(df, algo="to-target")
    comps, nums = {}, {"budgets [env steps]": f"{_steps(sb)} (Fig. 6) -> {_steps(budget)}"}
    for a in OURS:
        lo, hi = select(short, algo=a), select(df, algo=a)
        tops = sorted(set(lo.topology_seed) & set(hi.topology_seed) & set(target.topology_seed))
        if not tops:
            nums[f"{a}: not judged"] = "no topology with rows at both budgets"
            continue
        lo, hi = lo[lo.topology_seed.isin(tops)], hi[hi.topology_seed.isin(tops)]
        t = target[target.topology_seed.isin(tops)]
        gain, gap = paired(hi, lo), paired(t, lo)
        comps[f"{a}: gain - gap"] = paired(hi, t)
        nums[f"{a}: gain U({_steps(budget)}) - U({_steps(sb)})"] = gain.text(3)
        nums[f"{a}: gap at {_steps(sb)}, U(to-target) - U({_steps(sb)})"] = gap.text(3)
        g, d = gain.fixed.estimate, gap.fixed.estimate
        nums[f"{a}: share of the gap closed"] = (round(g / d, 4) if d > 0 else
                                                 "none to close (not below fly-to-target)")
    fam = S.judge(comps, "<", f"the {len(comps)} learners") if comps else None
    return _verdict(text, fam, nums, png, unjudged="no learner has rows at both budgets")


def _reference_numbers(df, learners):
    """(c)'s numbers: each learner - coop-bound, the references - fly-to-target (exact),
    the means and the CPU-hours."""
    nums = {}
    bound = select(df, algo="coop-bound")
    for a in learners:
        c = paired(select(df, algo=a), bound)
        if c is not None:
            nums[f"{a} - coop-bound"] = c.text(3)
    target = select(df, algo="to-target")
    for r in ("hover", "coop-ascent", "coop-bound"):
        c = paired(select(df, algo=r), target)
        if c is not None:
            nums[f"{r} - to-target"] = c.fixed.text(3)
    for a in [x for x in LEARNERS + REFERENCE_ALGOS if x in set(df.algo)]:
        m = S.mean_comparison(S.groups(select(df, algo=a)), exact=a in REFERENCE_ALGOS)
        nums[f"{a}: mean total utility"] = m.text(3)
    cpu = df.groupby("algo").cpu_seconds.sum() / 3600.0
    nums["CPU-hours (sum of cpu_seconds)"] = ", ".join(
        f"{a} {cpu[a]:.3g}" for a in LEARNERS + REFERENCE_ALGOS if a in cpu.index)
    return nums


# --------------------------------------------------------------------------- the figure
def _style(algo):
    """The algo's style of every figure (:func:`u2dmarkov.results.plotting.algo_style`), with
    a marker for the references too (their final values are points in panel (b))."""
    st = algo_style(algo)
    if not st["marker"]:
        st["marker"] = {"hover": "v", "to-target": "^", "coop-ascent": "D",
                        "coop-bound": "d"}.get(algo, "o")
    return st


def _plot(table, df, params, fixed, out_dir, name, quick):
    fig, (a0, a1) = figure(1, 2, figsize=(13, 4.8))
    final = table[table.kind == "final"].set_index("algo")
    curves = table[table.kind == "curve"]
    for a in LEARNERS:
        g = curves[curves.algo == a].dropna(subset=["mean"])
        if len(g):
            st = _style(a)
            a0.plot(g.env_steps, g["mean"], color=st["color"], marker=st["marker"], ms=3,
                    label=st["label"])
            a0.fill_between(g.env_steps, g.fixed_low, g.fixed_high, color=st["color"],
                            alpha=0.18, lw=0)
    for r in REFERENCE_ALGOS:
        if r in final.index:
            st = _style(r)
            a0.axhline(final.loc[r, "mean"], color=st["color"], ls=st["ls"], lw=1.3,
                       label=f"{r} {final.loc[r, 'mean']:.2f} (exact)")
    a0.set(xlabel="environment steps", ylabel="greedy total utility",
           title="(a) greedy utility while training (band: 95 % over seeds, topologies "
                 "fixed); references as lines")
    a0.legend(fontsize=7)
    _plot_finals(a1, final)
    cap = caption_for(params, N=params.n_uavs, K=params.n_subchannels, C=fixed["max_cycles"],
                      topologies=df.topology_seed.nunique(),
                      seeds=int(df.seed.dropna().nunique()),
                      budget=f"{_steps(_budget(df, LEARNERS) or 0)} steps",
                      R=f"{params.cell_radius:g} m", runs=len(df),
                      cpu=f"{df.cpu_seconds.sum() / 3600.0:.3g} h")
    if quick:
        cap = "QUICK (N=3, 100 m cell, short training): " + cap
    save_figure(fig, out_dir, name, cap, table)


def _plot_finals(ax, final):
    algos = [a for a in LEARNERS + REFERENCE_ALGOS if a in final.index]
    for x, a in enumerate(algos):
        r, st = final.loc[a], _style(a)
        if np.isfinite(r.random_low):
            ax.plot([x, x], [r.random_low, r.random_high], color=st["color"], lw=1)
        if np.isfinite(r.fixed_low):
            ax.plot([x, x], [r.fixed_low, r.fixed_high], color=st["color"], lw=5, alpha=0.6)
        ax.plot(x, r["mean"], st["marker"], color=st["color"], ms=7,
                mfc="white" if r.exact else st["color"])
        ax.annotate(f"{r['mean']:.2f}", (x, r["mean"]), xytext=(6, 0),
                    textcoords="offset points", fontsize=7, va="center")
    labels = [f"{a}\n{final.loc[a, 'cpu_hours']:.2g}\nCPU-h" if a in LEARNERS else a
              for a in algos]
    ax.set_xticks(range(len(algos)), labels, fontsize=7)
    ax.set(ylabel="final total utility",
           title="(b) final utility: mean, 95 % intervals (thin: topologies random; thick: "
                 "fixed); hollow: exact references")
