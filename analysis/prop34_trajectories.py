"""Propositions 3 and 4 over random (device, target) configurations.

Proposition 3: "in the top view the trajectory of a UAV is within the triangle with the BS,
its device and its target as vertices" (a prism in 3-D, its height the altitude band).
Proposition 4: "after enough cycles a UAV keeps still at a point or flies to and fro among
multiple adjacent points".

Setting: **one UAV** (``N = 1``, ``K = 2``): the propositions are stated for "a UAV" maximising
its own utility, and without competitors its optimum is exactly computable.  For each of
``N_CONFIGS`` configurations (device and target uniform in the disc,
:func:`u2dmarkov.topology.random_topology` with ``default_rng(seed)``):

* the **exact optimum** (:func:`u2dmarkov.optimum.solve_uav`, infinite-horizon value
  iteration, greedy policy rolled out over ``C = 30`` cycles), and
* for the first ``N_DQN`` configurations the greedy trajectory of a trained multi-agent DQN
  (Z = 3, lr 1e-3, ``DQN_EPISODES`` episodes).

Tests (definitions in :mod:`analysis.learning_common`): a trajectory is *inside* if every
position is within one lattice step ``Delta`` (horizontally) of the closed triangle; it
*settles* if its last ``L = 10`` positions visit at most ``M = 4`` pairwise adjacent lattice
points ("fixed" for one point, "to-and-fro" otherwise).  For the exact optimum the
stationary policy's **limit cycle** is also found exactly (the functional graph of a
deterministic policy on a finite lattice always ends in a cycle): Proposition 4 in the limit
``cycles -> inf`` holds for a configuration iff that cycle is one point or pairwise adjacent
points.  Counterexamples (outside the prism, or not settling) are drawn.

Quick mode: ``cell_radius = 100`` m (:data:`analysis.learning_common.QUICK_RADIUS`),
``N_QUICK`` configurations, ``N_DQN_QUICK`` DQN runs of ``DQN_EPISODES_QUICK`` episodes.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from u2dmarkov import Params
from u2dmarkov.optimum import solve_uav
from u2dmarkov.env import LatticeEnv
from u2dmarkov.topology import random_topology

from . import learning_common as L
from .common import (BS_STYLE, DEVICE_STYLE, PALETTE, TARGET_STYLE, Verdict, caption_for,
                     figure, out_path, progress, save_csv, save_figure)

__all__ = ["main", "analyse_trajectory", "verdicts", "from_stored", "N_CONFIGS", "N_DQN"]

NAME = "prop34_trajectories"
N_CONFIGS, N_QUICK = 100, 12
N_DQN, N_DQN_QUICK = 10, 2
DQN_EPISODES, DQN_EPISODES_QUICK = 200, 15
#: Counterexamples drawn (at most).
N_DRAWN = 6


def analyse_trajectory(trajectory, device, target, delta):
    """Proposition 3/4 tests of one trajectory ``(C + 1, 3)`` [m]: ``{"frac_inside",
    "max_dist_m", "inside", "settle", "settles"}``."""
    tr = np.asarray(trajectory, dtype=float)
    d = L.prism_distance(tr, device, target)
    settle = L.settling(tr, delta)
    return {"frac_inside": float(np.mean(d <= delta)), "max_dist_m": float(d.max()),
            "inside": bool(np.all(d <= delta)), "settle": settle,
            "settles": settle != "wanders"}


def _limit(env, opt):
    """Limit cycle of the stationary optimal policy: (length, pairwise adjacent?)."""
    lat = env.lattice(0)
    cyc = L.limit_cycle(lat.next_index, opt.policy[-1], lat.start_index)
    off = lat.offsets[cyc]
    adjacent = bool(np.abs(off[:, None, :] - off[None, :, :]).max() <= 1)
    return len(cyc), adjacent


def main(out_dir=None, quick=False, seed=0):
    """Propositions 3-4 (module docstring); ``quick``: small cell, few configurations."""
    params = Params(n_uavs=1, cell_radius=L.QUICK_RADIUS if quick else 500.0)
    n_cfg, n_dqn, n_ep = ((N_QUICK, N_DQN_QUICK, DQN_EPISODES_QUICK) if quick
                          else (N_CONFIGS, N_DQN, DQN_EPISODES))
    rng = np.random.default_rng(seed)
    rows, paths = [], []
    for k in progress(range(n_cfg), "prop34 configurations", enable=not quick):
        topo = random_topology(params, rng)
        env = LatticeEnv(topo, params, max_cycles=30)
        dev, tgt = topo.devices[0], topo.targets[0]
        opt = solve_uav(env, 0, "hover")
        runs = [("exact", opt.trajectory, opt.utility)]
        if k < n_dqn:
            run = L.run(env, "dqn", n_ep, seed + k, hidden=3)
            runs.append(("dqn", run.evaluation.trajectory[:, 0], run.evaluation.total_utility))
        lim_len, lim_adj = _limit(env, opt)
        for pol, tr, u in runs:
            res = analyse_trajectory(tr, dev, tgt, params.delta)
            rows.append({"config": k, "policy": pol, "device_x": dev[0], "device_y": dev[1],
                         "target_x": tgt[0], "target_y": tgt[1], "utility": u,
                         "fraction_of_exact": u / opt.utility, **res,
                         "limit_cycle_len": lim_len if pol == "exact" else np.nan,
                         "limit_adjacent": lim_adj if pol == "exact" else np.nan})
            paths.append(pd.DataFrame({"config": k, "policy": pol, "cycle": np.arange(len(tr)),
                                       "x_m": tr[:, 0], "y_m": tr[:, 1], "z_m": tr[:, 2]}))
    df = pd.DataFrame(rows)
    path_df = pd.concat(paths, ignore_index=True)
    name = NAME + ("_quick" if quick else "")
    save_csv(path_df, out_dir, name + "_paths")
    _plot(df, path_df, params, out_dir, name, quick, n_ep)
    return verdicts(df, name + ".png")


def from_stored(out_dir=None, quick=False):
    """The verdicts recomputed from a stored ``prop34_trajectories[_quick].csv`` (and its
    ``_paths`` table) in ``out_dir``, and the figure redrawn from them (no training);
    returns ``(verdicts, [csv names])``.  ``FileNotFoundError`` if they are not there."""
    name = NAME + ("_quick" if quick else "")
    used = [name + ".csv", name + "_paths.csv"]
    df, path_df = (pd.read_csv(out_path(out_dir, f)) for f in used)
    params = Params(n_uavs=1, cell_radius=L.QUICK_RADIUS if quick else 500.0)
    _plot(df, path_df, params, out_dir, name, quick,
          DQN_EPISODES_QUICK if quick else DQN_EPISODES)
    return verdicts(df, name + ".png"), used


def verdicts(df, png):
    """The verdicts from the result table (recomputable from the CSV): Proposition 3 and
    Proposition 4 (within the 30 cycles) per policy, and Proposition 4 in the limit (the
    stationary optimal policy's limit cycle) for the exact optimum."""
    out = []
    for pol, label in (("exact", "exact single-UAV optimum"), ("dqn", "trained DQN")):
        g = df[df.policy == pol]
        if g.empty:
            continue
        f_in = float(g.inside.mean())
        nums = {"configurations": len(g), "fraction inside (whole trajectory)": f_in,
                "fraction of positions inside": float(g.frac_inside.mean()),
                "worst distance outside [m]": float(g.max_dist_m.max())}
        if pol == "dqn":
            nums["mean utility / exact"] = float(g.fraction_of_exact.mean())
        out.append(Verdict(f"Proposition 3 ({label}): the trajectory stays within the "
                           "BS-device-target triangle (prism), up to one lattice step",
                           _grade(f_in), nums, png))
        f_set = float(g.settles.mean())
        nums = {"configurations": len(g), "fraction settled (fixed or to-and-fro)": f_set,
                "fixed": float((g.settle == "fixed").mean()),
                "to-and-fro": float((g.settle == "to-and-fro").mean())}
        out.append(Verdict(f"Proposition 4 ({label}): within 30 cycles the UAV ends at a point "
                           f"or flies to and fro among adjacent points (last {L.SETTLE_CYCLES} "
                           f"positions, <= {L.SETTLE_MAX_POINTS} points)", _grade(f_set), nums,
                           png))
        if pol == "exact":
            lim = g.limit_adjacent.astype(bool)
            nums = {"configurations": len(g),
                    "limit cycle is a fixed point": float((g.limit_cycle_len == 1).mean()),
                    "limit cycle of pairwise adjacent points": float(lim.mean()),
                    "max limit-cycle length": int(g.limit_cycle_len.max())}
            out.append(Verdict("Proposition 4 (exact optimum, cycles -> inf): the stationary "
                               "optimal policy ends at a fixed point or cycles among adjacent "
                               "points", _grade(float(lim.mean())), nums, png))
    return out


def _grade(fraction):
    """A proposition claims every case: holds iff all, partly iff at least half."""
    return "holds" if fraction == 1.0 else ("partly" if fraction >= 0.5 else "fails")


def _plot(df, path_df, params, out_dir, name, quick, n_ep):
    bad = df[~df.inside | ~df.settles]
    n_bad = min(N_DRAWN, len(bad))
    fig, ax = figure(2, 4, figsize=(14, 7))
    ax = ax.ravel()
    colors = (("exact", PALETTE["green"]), ("dqn", PALETTE["purple"]))
    for pol, color in colors:
        g = df[df.policy == pol]
        if len(g):
            ax[0].hist(g.max_dist_m, bins=20, alpha=0.6, color=color, label=pol)
    ax[0].axvline(params.delta, color="k", ls="--", lw=0.8, label="one lattice step")
    ax[0].set(xlabel="max distance outside the triangle [m]", ylabel="configurations",
              title="Prop. 3: worst excursion per trajectory")
    ax[0].legend(fontsize=7)
    cats = ["fixed", "to-and-fro", "wanders"]
    for j, (pol, color) in enumerate(colors):
        g = df[df.policy == pol]
        if len(g):
            frac = [float((g.settle == c).mean()) for c in cats]
            ax[1].bar(np.arange(3) + 0.4 * j, frac, 0.4, color=color, label=pol)
    ax[1].set_xticks(np.arange(3) + 0.2, cats)
    ax[1].set(ylabel="fraction of trajectories", title="Prop. 4: tail of the 30 cycles")
    ax[1].legend(fontsize=7)
    for j in range(2, 8):
        a = ax[j]
        if j - 2 >= n_bad:
            a.axis("off")
            continue
        r = bad.iloc[j - 2]
        p = path_df[(path_df.config == r.config) & (path_df.policy == r.policy)]
        tri = np.array([[0, 0], [r.device_x, r.device_y], [r.target_x, r.target_y], [0, 0]])
        a.plot(*tri.T, color="grey", ls="--", lw=0.8)
        a.plot(p.x_m, p.y_m, "o-", ms=2.5, color=PALETTE["vermillion"])
        a.plot(0, 0, **BS_STYLE)
        a.plot(r.device_x, r.device_y, **DEVICE_STYLE)
        a.plot(r.target_x, r.target_y, **TARGET_STYLE)
        a.set(aspect="equal", title=f"config {r.config} ({r.policy}): "
              f"{'outside ' + format(r.max_dist_m, '.0f') + ' m' if not r.inside else 'inside'}"
              f", {r.settle}")
        a.title.set_fontsize(8)
    if n_bad == 0:
        ax[2].text(0.5, 0.5, "no counterexample", ha="center", transform=ax[2].transAxes)
    cap = caption_for(params, N=1, K=params.n_subchannels, C=30, configs=int(df.config.nunique()),
                      dqn_episodes=n_ep, tol=f"Delta={params.delta:g} m",
                      L=L.SETTLE_CYCLES, M=L.SETTLE_MAX_POINTS)
    if quick:
        cap = "QUICK (100 m cell, few configurations): " + cap
    save_figure(fig, out_dir, name, cap, df)
