"""Fig. 7: learning curves -- every learner, the DQN's learning rates and hidden-layer
counts -- with seed bands, from the sweep runner.

Runs (N = 10, K = 2, the 3 topologies and 5 seeds of Fig. 6, 1 500 environment steps =
50 episodes of C = 30 cycles, a greedy evaluation every 5 episodes):

* **every learner** (dqn, shared_dqn, vdn, pg, iql): Fig. 6's runs at K = 2
  (``<out>/runs/fig6``, :mod:`analysis.fig6_utility`);
* **learning rates** 1e-2 and 1e-4 of the DQN: ``analysis/specs/fig7_lr.toml`` into
  ``<out>/runs/fig7_lr``; **hidden-layer presets** Z = 0, 1, 5:
  ``analysis/specs/fig7_depth.toml`` into ``<out>/runs/fig7_depth``; the base variant
  (lr 1e-3, Z = 3) is Fig. 6's DQN at K = 2, the same fixed settings (joined, not re-run).

Curves (``runs/<key>/curve.csv``): the **training return** (total discounted return of each
training episode, with exploration) and the **greedy total utility** every
``eval_every`` episodes; drawn per variant as the mean over topologies of the seed means
with its 95 % interval over seeds (topologies fixed; :func:`u2dmarkov.results.summary.
curve_bands`, which also gives the topologies-random interval), the band.

Verdicts (paired by topology, :mod:`u2dmarkov.results.stats`, docs/decisions.md D35, "at
this budget"): the paper's "a smaller learning rate gives a higher utility" and "more
hidden layers give a higher utility" as comparisons of neighbouring variants of the final
greedy utility, each claim one **family** (its neighbouring pairs; Holm within it, per
reading; the verdict the conjunction of the pairs', the random reading's word with the
fixed one's beside it), and "the DQN converges within ~100 episodes and faster than PG"
(a family of one): the convergence episode of each run
(:func:`analysis.learning_common.convergence_episode` on its training return) paired DQN
vs PG; the 50-episode budget cannot see episode 100, so "within ~100 episodes" is reported
as the DQN's greedy gain over the second half of its budget with its interval (``holds``
there: still improving when the budget ends, so convergence is not yet reached), not
judged.

Quick (CI): Fig. 6's quick folder for the learners and the base DQN (Z = 1), and
:data:`QUICK_LR` / :data:`QUICK_DEPTH` with its fixed settings.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from u2dmarkov.runs.folder import RUNS
from u2dmarkov.runs.spec import SweepSpec, load_spec

from u2dmarkov.results import stats as S
from u2dmarkov.results.read import read_curves
from u2dmarkov.results.summary import curve_bands, paired

from . import fig6_utility as F6
from . import learning_common as L
from . import learning_sweep as LS
from u2dmarkov.results.plotting import algo_style

from .common import Verdict, caption_for, figure, save_figure

__all__ = ["main", "from_stored", "verdicts", "curves", "sweep_specs", "NAME", "LR_SPEC",
           "DEPTH_SPEC",
           "QUICK_LR", "QUICK_DEPTH", "BASE_LR", "BASE_Z", "K_FIG7"]

NAME = "fig7_learning"
LR_SPEC, DEPTH_SPEC = LS.SPECS_DIR / "fig7_lr.toml", LS.SPECS_DIR / "fig7_depth.toml"
#: The DQN's defaults (:func:`u2dmarkov.learn.training.learner_config`): Fig. 6's DQN.
BASE_LR, BASE_Z = 1e-3, 3
#: Fig. 7's number of subchannels.
K_FIG7 = 2
_Q = {k: v for k, v in F6.QUICK_SPEC.items() if k not in ("algos", "cross")}
QUICK_LR = {**_Q, "algos": ["dqn"], "cross": {"n_subchannels": [K_FIG7], "lr": [1e-2, 1e-4]}}
QUICK_DEPTH = {**{k: v for k, v in _Q.items() if k != "hidden"}, "algos": ["dqn"],
               "cross": {"n_subchannels": [K_FIG7], "hidden": [0, 3]}}
K = "n_subchannels"


def sweep_specs(quick=False):
    """The learning-rate and depth sweeps: (``QUICK_LR``, ``QUICK_DEPTH``) or the committed
    (``LR_SPEC``, ``DEPTH_SPEC``)."""
    if quick:
        return (SweepSpec.from_dict(QUICK_LR, "fig7 quick lr spec"),
                SweepSpec.from_dict(QUICK_DEPTH, "fig7 quick depth spec"))
    return load_spec(LR_SPEC), load_spec(DEPTH_SPEC)


def _base_z(quick):
    return F6.QUICK_SPEC["hidden"] if quick else BASE_Z


def main(out_dir=None, quick=False, seed=0, workers=None):
    """Run or resume Fig. 6's learners at K = 2 (a sub-spec into Fig. 6's folder) and the
    two variant sweeps, then summarise (:func:`from_stored`).  ``seed`` is unused (the
    specs fix the seeds)."""
    workers = workers or (1 if quick else F6.FULL_WORKERS)
    base = F6.sweep_spec(quick).to_dict()
    base.update(algos=list(F6.LEARNERS), cross={K: [K_FIG7]})
    LS.run(base, LS.runs_dir(out_dir, "fig6"), workers, progress=not quick)
    lr, depth = sweep_specs(quick)
    LS.run(lr, LS.runs_dir(out_dir, "fig7_lr"), workers, progress=not quick)
    LS.run(depth, LS.runs_dir(out_dir, "fig7_depth"), workers, progress=not quick)
    return from_stored(out_dir, quick)[0]


def _rows(out_dir, quick):
    """The runs of every variant: ``variant`` (``dqn``, ``pg``, ..., ``lr=0.01``, ``Z=0``),
    ``family`` (``learners``, ``lr``, ``depth``), the folder each came from."""
    parts = []
    f6 = LS.read(LS.runs_dir(out_dir, "fig6"))
    f6 = f6[(f6[K] == K_FIG7) & f6.algo.isin(F6.LEARNERS)].copy()
    f6["folder"] = "fig6"
    for fam in ("learners", "lr", "depth"):
        d = f6.copy()
        d["family"] = fam
        d["variant"] = (d.algo if fam == "learners" else
                        f"lr={BASE_LR:g}" if fam == "lr" else f"Z={_base_z(quick)}")
        if fam != "learners":
            d = d[d.algo == "dqn"]
        parts.append(d)
    for fam, col, fmt in (("lr", "lr", "lr={:g}"), ("depth", "hidden", "Z={}")):
        try:
            d = LS.read(LS.runs_dir(out_dir, f"fig7_{fam}"))
        except FileNotFoundError:
            continue
        d = d.copy()
        d["folder"], d["family"] = f"fig7_{fam}", fam
        d["variant"] = [fmt.format(v) for v in d[col]]
        parts.append(d)
    return pd.concat(parts, ignore_index=True)


def from_stored(out_dir=None, quick=False):
    """The curve table, the figure and the verdicts from the stored runs; returns
    ``(verdicts, [runs tables])``.  ``FileNotFoundError`` if Fig. 6's folder has no rows."""
    rows = _rows(out_dir, quick)
    used = sorted({f"runs/{f}/{RUNS}" for f in rows.folder})
    name = NAME + ("_quick" if quick else "")
    table = curves(rows, out_dir)
    _plot(table, rows, out_dir, name, quick)
    return verdicts(rows, table, _convergence(rows, out_dir), name + ".png"), used


def _curves_of(rows, out_dir):
    """The curves of ``rows`` with their family and variant (a run joined into several
    families appears once per family)."""
    parts = [read_curves(LS.runs_dir(out_dir, folder), g.drop_duplicates("key")).merge(
        g[["key", "family", "variant"]], on="key") for folder, g in rows.groupby("folder")]
    if not parts:
        return pd.DataFrame(columns=["key", "algo", "seed", "topology_seed", "episode",
                                     "env_steps", "train_total", "greedy_total", "family",
                                     "variant"])
    return pd.concat(parts, ignore_index=True)


#: The columns of ``fig7_learning.csv`` from :func:`u2dmarkov.results.summary.curve_bands`:
#: the seed band (every variant is a learner, none exact; the topologies-random columns
#: are left out of the committed table, which has a size budget).
BAND_COLUMNS = ["mean", "fixed_low", "fixed_high", "n_runs", "n_topologies"]


def curves(rows, out_dir) -> pd.DataFrame:
    """Per (family, variant, curve, episode): the band (docs/data.md,
    ``fig7_learning.csv``)."""
    c = _with_gain(_curves_of(rows, out_dir))
    out = []
    for q, name in (("train_total", "train_return"), ("train_gain", "train_gain"),
                    ("greedy_total", "greedy_utility")):
        s = curve_bands(c, ("family", "variant"), q)
        s.insert(2, "curve", name)
        out.append(s[["family", "variant", "curve", "episode", *BAND_COLUMNS]])
    return pd.concat(out, ignore_index=True)


def gain_window(n_episodes) -> int:
    """Episodes of the trailing mean of ``train_gain``: a fifth of the budget's episodes,
    2 to 10 (10 for the committed 50-episode runs, 2 for the quick runs' 10)."""
    return int(min(10, max(2, n_episodes // 5)))


def _with_gain(c):
    """``c`` with ``train_gain``: per run, the trailing mean of its training return over
    :func:`gain_window` episodes minus its mean over the first that many (0 at episode
    ``w``, empty before).  Each run is its own reference, so the differences between
    topologies and seeds, which make the bands of ``train_return`` overlap, cancel."""
    c = c.sort_values(["family", "key", "episode"]).reset_index(drop=True)
    if not len(c):
        return c.assign(train_gain=pd.Series(dtype=float))
    w = gain_window(int(c.episode.max()))
    g = c.groupby(["family", "key"], sort=False).train_total
    trailing = g.transform(lambda v: v.rolling(w, min_periods=w).mean())
    first = g.transform(lambda v: v.iloc[:w].mean())
    return c.assign(train_gain=trailing - first)


def _chain(rows, family, order, text, png):
    """Neighbouring variants ``order[i+1] > order[i]`` of the final greedy utility: one
    family (its pairs)."""
    d = rows[rows.family == family]
    present = [v for v in order if v in set(d.variant)]
    comps = {}
    for lo, hi in zip(present, present[1:]):
        c = paired(d[d.variant == hi], d[d.variant == lo])
        if c is not None:
            comps[f"{hi} - {lo}"] = c
    if not comps:
        return None
    fam = S.judge(comps, ">", f"the {len(comps)} neighbouring pairs")
    return Verdict(text, fam.verdict, fam.numbers(3), png)


def _convergence(rows, out_dir, families=("learners",)):
    """Per run of ``families`` (default the learners; the verdicts use those): its
    convergence episode (training return) and ``late_gain``, its greedy utility at the last
    evaluation minus that at the last one in the first half of the budget."""
    sel = rows[rows.family.isin(families)]
    c = _curves_of(sel, out_dir)
    conv, gain = {}, {}
    for k, g in c.groupby("key"):
        g = g.sort_values("episode").drop_duplicates("episode")
        conv[k] = L.convergence_episode(g.train_total.to_numpy())
        e = g.dropna(subset=["greedy_total"])
        first = e[e.episode <= e.episode.max() // 2]
        gain[k] = (e.greedy_total.iloc[-1] - first.greedy_total.iloc[-1] if len(first)
                   else np.nan)
    r = sel.drop_duplicates(["family", "key"]).copy()
    r["convergence"], r["late_gain"] = r.key.map(conv), r.key.map(gain)
    return r


def verdicts(rows, table, conv, png):
    """The Fig. 7 verdicts from the runs, the band table (:func:`curves`) and the learner
    runs with their convergence episodes (:func:`_convergence`)."""
    out = []
    lrs = sorted({float(v[3:]) for v in rows[rows.family == "lr"].variant}, reverse=True)
    v = _chain(rows, "lr", [f"lr={x:g}" for x in lrs],
               "Fig. 7(a): a smaller learning rate gives the DQN a higher utility (each "
               "neighbouring pair of rates, paired by topology, at this budget)", png)
    if v is not None:
        out.append(v)
    zs = sorted({int(v[2:]) for v in rows[rows.family == "depth"].variant})
    v = _chain(rows, "depth", [f"Z={z}" for z in zs],
               "Fig. 7(b): more hidden layers give the DQN a higher utility (each "
               "neighbouring pair of presets Z, paired by topology, at this budget)", png)
    if v is not None:
        out.append(v)
    return out + _convergence_verdict(rows, table, conv, png)


def _convergence_verdict(rows, table, conv, png):
    learners = rows[rows.family == "learners"]
    c = paired(conv[conv.algo == "dqn"], conv[conv.algo == "pg"], value="convergence")
    if c is None:
        return []
    fam = S.judge({"DQN - PG convergence episode": c}, "<")
    ep = int(learners.episodes.max())
    nums = {**fam.numbers(1), "budget [episodes]": ep}
    late = S.groups(conv[conv.algo == "dqn"], "late_gain")
    if late:
        gain = S.judge({"g": S.mean_comparison(late)}, ">").items[0]
        nums["DQN greedy gain over the second half of the budget"] = gain.text(3)
    nums["within ~100 episodes"] = (f"not decidable: the runs end at episode {ep}"
                                    if ep < 100 else "see the curves")
    return [Verdict("Fig. 7(a): the DQN converges faster than PG (convergence episode of the "
                    "training return, paired by topology; 'within ~100 episodes' is beyond "
                    "this budget)", fam.verdict, nums, png)]


_TITLES = {"learners": "(a) every learner (K = 2)", "lr": "(b) DQN learning rate",
           "depth": "(c) DQN hidden-layer preset Z"}
def _variant_styles(fam, variants, quick):
    """Every learner in its style of every figure (:func:`~u2dmarkov.results.plotting.
    algo_style`); the DQN's variants of a family in viridis colours ordered by their
    value (dark: the smallest), the base variant (Fig. 6's DQN) drawn thicker and named
    so."""
    if fam == "learners":
        return {v: algo_style(v) for v in variants}
    import matplotlib

    value = (lambda v: float(v.split("=")[1]))
    order = sorted(variants, key=value)
    base = f"lr={BASE_LR:g}" if fam == "lr" else f"Z={_base_z(quick)}"
    cmap = matplotlib.colormaps["viridis"]
    out = {}
    for i, v in enumerate(order):
        out[v] = dict(color=cmap(0.85 * i / max(1, len(order) - 1)), marker="o",
                      ls="-", lw=2.4 if v == base else 1.4,
                      label=v + (" (= Fig. 6's DQN [dqn])" if v == base else ""))
    return out


def _references(out_dir):
    """The fixed policies' utility at K = 2 (mean over topologies), from Fig. 6's runs:
    the scale of the learners' curves."""
    try:
        f6 = LS.read(LS.runs_dir(out_dir, "fig6"))
    except FileNotFoundError:
        return {}
    f6 = f6[f6[K] == K_FIG7]
    return {a: float(f6[f6.algo == a].groupby("topology_seed").total_utility.mean().mean())
            for a in F6.BASELINES if (f6.algo == a).any()}


def _band(ax, g, color):
    """A seed band readable where bands overlap: a light fill and its edges drawn thin."""
    ax.fill_between(g.episode, g.fixed_low, g.fixed_high, color=color, alpha=0.08, lw=0)
    for edge in ("fixed_low", "fixed_high"):
        ax.plot(g.episode, g[edge], color=color, lw=0.6, ls=(0, (2, 2)), alpha=0.9)


def _draw_family(ax_train, ax_greedy, t, styles, conv):
    for var, st in styles.items():
        tr = t[(t.variant == var) & (t.curve == "train_gain")].dropna(subset=["mean"])
        gr = t[(t.variant == var) & (t.curve == "greedy_utility")].dropna(subset=["mean"])
        if len(tr):
            tr = tr.sort_values("episode")
            ax_train.plot(tr.episode, tr["mean"], color=st["color"], ls=st["ls"],
                          lw=st.get("lw", 1.6), label=st["label"])
            _band(ax_train, tr, st["color"])
            c = conv.get(var)
            if c is not None and np.isfinite(c):
                y = np.interp(c, tr.episode, tr["mean"])
                ax_train.plot(c, y, marker="|", ms=14, mew=2.5, color=st["color"],
                              ls="none")
        if len(gr):
            gr = gr.sort_values("episode")
            ax_greedy.plot(gr.episode, gr["mean"], color=st["color"], ls=st["ls"],
                           lw=st.get("lw", 1.6), marker=st["marker"] or "o", ms=3.5,
                           label=st["label"])
            _band(ax_greedy, gr, st["color"])


def _draw_references(ax, refs):
    """Hover inside the axis; a reference above the curves is named at the top edge
    instead of stretching the axis (the curves' differences stay visible)."""
    lo, hi = ax.get_ylim()
    for a, u in refs.items():
        st = algo_style(a)
        if lo <= u <= hi + 0.25 * (hi - lo):
            ax.axhline(u, color=st["color"], ls=st["ls"], lw=1.2,
                       label=f"{st['label']} (exact): {u:.2f}")
        else:
            ax.annotate(f"{st['label']}: {u:.2f} (above the axis)", xy=(0.99, 0.98),
                        xycoords="axes fraction", ha="right", va="top", fontsize=7,
                        color=st["color"] if st["color"] != "black" else "0.2")


def _plot(table, rows, out_dir, name, quick):
    fig, ax = figure(2, 3, figsize=(15, 7.8), sharex=True)
    conv_runs = _convergence(rows, out_dir, families=tuple(_TITLES))
    refs = _references(out_dir)
    w = gain_window(int(table.episode.max()) if len(table) else 0)
    for j, fam in enumerate(_TITLES):
        t = table[table.family == fam]
        styles = _variant_styles(fam, sorted(set(t.variant), key=str), quick)
        if fam == "learners":
            styles = {v: styles[v] for v in F6.LEARNERS if v in styles}
        c = conv_runs[conv_runs.family == fam]
        conv = c.groupby("variant").convergence.mean().to_dict()
        _draw_family(ax[0, j], ax[1, j], t, styles, conv)
        if fam == "learners":
            _draw_references(ax[1, j], refs)
        ax[0, j].axhline(0, color="0.3", lw=0.8)
        ax[0, j].set(title=_TITLES[fam], ylabel=f"training-return gain ({w}-episode trailing "
                     f"mean\nminus the run's first {w} episodes)")
        ax[1, j].set(xlabel=f"training episode ({_cycles(quick)} environment steps each)",
                     ylabel="greedy total utility")
        if ax[0, j].get_legend_handles_labels()[0]:
            ax[0, j].plot([], [], marker="|", ms=10, mew=2.5, color="0.3", ls="none",
                          label="mean convergence episode")
            ax[0, j].legend(fontsize=7, loc="upper left")
        if fam == "learners" and ax[1, j].get_legend_handles_labels()[0]:
            h, lab = ax[1, j].get_legend_handles_labels()
            refs_only = [(a, b) for a, b in zip(h, lab) if "baseline" in b]
            if refs_only:
                ax[1, j].legend(*zip(*refs_only), fontsize=7, loc="lower right")
    spec = F6.sweep_spec(quick)
    from u2dmarkov import Params

    p = Params.from_dict({**spec.params, K: K_FIG7})
    cap = caption_for(p, N=p.n_uavs, C=spec.max_cycles, K=K_FIG7,
                      topologies=int(rows.topology_seed.nunique()),      # the rows'
                      seeds=int(rows.seed.dropna().nunique()),
                      budget=f"{spec.budget} steps", band="95 % interval over seeds "
                      "(topologies fixed)", runs=len(rows.drop_duplicates(["folder", "key"])))
    cap += (f"; top: each run's training return as a {w}-episode trailing mean minus its mean "
            f"over its first {w} episodes (each run its own reference: the topologies' and "
            "seeds' offsets cancel), the band over runs as below; the convergence episode: "
            "learning_common.convergence_episode of each run's training return")
    if quick:
        cap = "QUICK (N=3, 100 m cell, short training): " + cap
    save_figure(fig, out_dir, name, cap, table)


def _cycles(quick):
    return F6.sweep_spec(quick).max_cycles
