"""Fig. 6: total utility against the number of subchannels K for the three learners.

Learners (docs/decisions.md, D21): the multi-agent **DQN** of Algorithm 1 (Z = 3, lr 1e-3),
**PG** (REINFORCE with a baseline, :class:`u2dmarkov.pg.PGLearner`) and single-agent
**IQL** (each UAV Q-learns on its own position, :class:`u2dmarkov.tabular.IQLLearner`); fixed
baselines: **hover** over the device and **to-target** (fly straight to the target, hover);
reference: **IBR**, iterated best response with the exact single-UAV optimum
(:func:`u2dmarkov.equilibrium.iterated_best_response`), where affordable (quick mode only: at
N = 10 one round costs ~300 exact best-response tables per (K, topology)).

For every K and topology seed (``seed, seed + 1, ...``; devices and targets uniform in the
disc) each learner is trained from scratch and its greedy episode from the start positions
gives the **total utility** (sum over UAVs of the discounted return over ``C`` cycles,
:func:`u2dmarkov.policies.evaluate`).  The spread over topologies is drawn as mean +- sd
with the min/max as whiskers.  Every policy is also scored by UAV 0's **best-response
fraction**: its utility over the exact optimum of its own C-cycle problem with the other UAVs
following that policy's trajectories (:func:`analysis.learning_common.best_response_fraction`).

The move tables of a topology are shared across K (:func:`analysis.learning_common.
with_subchannels`), filled once per topology.  ``workers > 1`` runs the topologies in that
many processes.

Full: N = 10, K = 1..5, 3 topologies, C = 30, DQN ``EPISODES["dqn"]`` episodes, PG and IQL
``EPISODES["pg"]``, ``EPISODES["iql"]``.  Quick: N = 3, 100 m cell, C = 10, K = 1..3,
2 topologies, ``QUICK_EPISODES``, Z = 1, IBR on.
"""
from __future__ import annotations

import concurrent.futures as cf

import numpy as np
import pandas as pd

from u2dmarkov import Params
from u2dmarkov.env import LatticeEnv
from u2dmarkov.policies import evaluate, hover_policy, to_target_policy
from u2dmarkov.equilibrium import iterated_best_response

from . import learning_common as L
from .common import (PALETTE, Verdict, caption_for, figure, integer_ticks, out_path, progress,
                     save_figure)

__all__ = ["main", "run_case", "verdicts", "from_stored", "LEARNERS", "EPISODES",
           "QUICK_EPISODES"]

NAME = "fig6_utility"
LEARNERS = ("dqn", "pg", "iql")
BASELINES = ("hover", "to-target")
EPISODES = {"dqn": 150, "pg": 300, "iql": 300}
QUICK_EPISODES = {"dqn": 40, "pg": 60, "iql": 60}
FULL = dict(n_uavs=10, radius=500.0, cycles=30, ks=(1, 2, 3, 4, 5), n_topologies=3,
            hidden=3, ibr=False)
QUICK = dict(n_uavs=3, radius=L.QUICK_RADIUS, cycles=L.QUICK_CYCLES, ks=(1, 2, 3),
             n_topologies=2, hidden=1, ibr=True)
#: IBR rounds (it usually stops earlier, at an equilibrium).
IBR_ROUNDS = 4


def run_case(topology_seed, ks, settings, episodes, seed):
    """All policies on one topology for every K in ``ks``: a list of result rows.  The move
    tables are filled once (:meth:`LatticeEnv.precompute`, much cheaper than thousands of
    one-entry fills during training) and shared across K."""
    base = Params(n_uavs=settings["n_uavs"], cell_radius=settings["radius"])
    env0 = LatticeEnv.random(base, seed=topology_seed, max_cycles=settings["cycles"])
    env0.precompute()
    rows = []
    for k in ks:
        rows += _case(env0, topology_seed, k, settings, episodes, seed)
    return rows


def _case(env0, topology_seed, k, settings, episodes, seed):
    env = L.with_subchannels(env0, k)
    rows = []

    def add(name, ev, seconds):
        u, opt, frac = L.best_response_fraction(env, ev)
        rows.append({"algo": name, "K": k, "topology": topology_seed,
                     "total_utility": ev.total_utility, "seconds": seconds,
                     "uav0_utility": u, "uav0_best_response": opt, "uav0_fraction": frac})
    for algo in LEARNERS:
        # Z is the DQN's; PG keeps its own network (one layer of 64), IQL has none
        run = L.run(env, algo, episodes[algo], seed,
                    hidden=settings["hidden"] if algo == "dqn" else None)
        add(algo, run.evaluation, run.seconds)
    add("hover", evaluate(env, hover_policy(env)), 0.0)
    add("to-target", evaluate(env, to_target_policy(env)), 0.0)
    if settings["ibr"]:
        ibr = iterated_best_response(env, max_rounds=IBR_ROUNDS)
        rows.append({"algo": "ibr", "K": k, "topology": topology_seed,
                     "total_utility": ibr.total_utility, "seconds": np.nan,
                     "uav0_utility": ibr.utilities[0], "uav0_best_response": np.nan,
                     "uav0_fraction": np.nan})
    return rows


def main(out_dir=None, quick=False, seed=0, workers=1):
    """Fig. 6 (module docstring)."""
    st = QUICK if quick else FULL
    episodes = QUICK_EPISODES if quick else EPISODES
    topologies = [seed + t for t in range(st["n_topologies"])]
    rows = []
    if workers > 1:
        with cf.ProcessPoolExecutor(workers) as ex:
            futs = [ex.submit(run_case, t, st["ks"], st, episodes, seed) for t in topologies]
            for f in progress(cf.as_completed(futs), "fig6 topologies", len(futs), not quick):
                rows += f.result()
    else:
        for t in progress(topologies, "fig6 topologies", enable=not quick):
            rows += run_case(t, st["ks"], st, episodes, seed)
    df = pd.DataFrame(rows).sort_values(["algo", "K", "topology"], ignore_index=True)
    name = NAME + ("_quick" if quick else "")
    _plot(df, st, episodes, out_dir, name, quick)
    return verdicts(df, name + ".png")


def from_stored(out_dir=None, quick=False):
    """The verdicts recomputed from a stored ``fig6_utility[_quick].csv`` in ``out_dir``,
    and the figure redrawn from it (no training); returns ``(verdicts, [csv name])``.
    ``FileNotFoundError`` if the table is not there."""
    name = NAME + ("_quick" if quick else "")
    df = pd.read_csv(out_path(out_dir, name + ".csv"))
    _plot(df, QUICK if quick else FULL, QUICK_EPISODES if quick else EPISODES, out_dir, name,
          quick)
    return verdicts(df, name + ".png"), [name + ".csv"]


def summary(df):
    """Mean, sd, min, max of the total utility per (algo, K)."""
    return df.groupby(["algo", "K"]).total_utility.agg(["mean", "std", "min", "max"])


def verdicts(df, png):
    """The Fig. 6 verdicts from the result table (recomputable from the CSV)."""
    s = summary(df)["mean"].unstack("K")          # algo x K
    ks = list(s.columns)
    beats = {k: bool(s.loc["dqn", k] > s.loc["pg", k] and s.loc["dqn", k] > s.loc["iql", k])
             for k in ks}
    n_win = sum(beats.values())
    nums = {f"K={k}: DQN / PG / IQL": f"{s.loc['dqn', k]:.3f} / {s.loc['pg', k]:.3f} / "
                                      f"{s.loc['iql', k]:.3f}" for k in ks}
    nums["K values where DQN beats both"] = n_win
    v = [Verdict("Fig. 6: the multi-agent DQN achieves a higher total utility than PG and "
                 "single-agent Q-learning (mean over topologies, every K)",
                 "holds" if n_win == len(ks) else ("partly" if n_win else "fails"), nums, png)]
    algos = [a for a in LEARNERS + BASELINES + ("ibr",) if a in s.index]
    mono = {a: bool(np.all(np.diff(s.loc[a].to_numpy()) >= 0)) for a in algos}
    up = {a: bool(s.loc[a, ks[-1]] > s.loc[a, ks[0]]) for a in algos}
    learners_mono = all(mono[a] for a in LEARNERS)
    nums = {f"{a}: K={ks[0]} -> K={ks[-1]}": f"{s.loc[a, ks[0]]:.3f} -> {s.loc[a, ks[-1]]:.3f}"
            f" ({'monotone' if mono[a] else 'not monotone'})" for a in algos}
    v.append(Verdict("Fig. 6: for every algorithm the total utility increases with the number "
                     "of subchannels K",
                     "holds" if learners_mono else ("partly" if all(up[a] for a in LEARNERS)
                                                    else "fails"), nums, png))
    fr = df[df.algo.isin(LEARNERS + BASELINES)].groupby("algo").uav0_fraction.mean()
    nums = {f"{a}: mean UAV-0 best-response fraction": float(fr[a]) for a in fr.index}
    best = bool(fr["dqn"] > fr["pg"] and fr["dqn"] > fr["iql"])
    v.append(Verdict("Fig. 6 (added): the DQN is the closest of the three learners to UAV 0's "
                     "exact best response to the others' learned trajectories",
                     "holds" if best else "fails", nums, png))
    return v


_STYLE = {"dqn": dict(color=PALETTE["vermillion"], marker="o"),
          "pg": dict(color=PALETTE["blue"], marker="s"),
          "iql": dict(color=PALETTE["orange"], marker="^"),
          "hover": dict(color=PALETTE["grey"], ls="--", marker=""),
          "to-target": dict(color="black", ls=":", marker=""),
          "ibr": dict(color=PALETTE["purple"], ls="-.", marker="")}
_LABEL = {"dqn": "multi-agent DQN", "pg": "policy gradient", "iql": "single-agent Q-learning",
          "hover": "hover (baseline)", "to-target": "to target (baseline)",
          "ibr": "iterated best response (exact, reference)"}


def _plot(df, st, episodes, out_dir, name, quick):
    s = summary(df)
    fig, ax = figure(1, 2, figsize=(11, 4.2))
    for j, a in enumerate([a for a in _STYLE if a in s.index.get_level_values(0)]):
        g = s.loc[a]
        ks = g.index.to_numpy() + (0.04 * (j - 2) if a in LEARNERS else 0.0)
        sd = np.nan_to_num(g["std"].to_numpy())
        ax[0].errorbar(ks, g["mean"], yerr=sd, capsize=3, label=_LABEL[a], **_STYLE[a])
        if a in LEARNERS:
            ax[0].vlines(ks, g["min"], g["max"], color=_STYLE[a]["color"], lw=0.6, alpha=0.6)
    ax[0].set(xlabel="number of subchannels K", ylabel="total utility",
              title="(a) total utility (mean +- sd, min-max)")
    ax[0].legend(fontsize=7)
    fr = df[df.algo.isin(LEARNERS + BASELINES)].groupby(["algo", "K"]).uav0_fraction.mean()
    for a in LEARNERS + BASELINES:
        ax[1].plot(fr.loc[a].index, fr.loc[a].to_numpy(), label=_LABEL[a], **_STYLE[a])
    ax[1].set(xlabel="number of subchannels K", ylabel="UAV 0 utility / exact best response",
              title="(b) fraction of the exact single-UAV optimum", ylim=(0, 1.02))
    ax[1].legend(fontsize=7)
    for a in ax:
        integer_ticks(a.xaxis)
    p = Params(n_uavs=st["n_uavs"], cell_radius=st["radius"])
    cap = caption_for(p, N=st["n_uavs"], C=st["cycles"], topologies=st["n_topologies"],
                      Z=st["hidden"], episodes="/".join(f"{a}:{e}" for a, e in episodes.items()),
                      R=f"{st['radius']:g} m")
    if quick:
        cap = "QUICK (N=3, 100 m cell, short training): " + cap
    save_figure(fig, out_dir, name, cap, df)
