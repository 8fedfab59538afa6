"""Fig. 7: learning curves of the multi-agent DQN -- (a) for several learning rates, policy
gradient (PG) as the benchmark; (b) for Z = 0, 1, 3, 5 hidden layers (HIDDEN_PRESETS).

One topology (``seed``; devices and targets uniform in the disc), K = 2.  Each variant is
trained from scratch with the same seed.  Curves: the **training return** (total discounted
return of each training episode, with exploration; drawn as a moving average of
``SMOOTH`` episodes) and, for the DQN, the **total utility** of a greedy episode every
``EVAL_EVERY`` episodes (markers).  Final utility = the greedy total utility after training
(:func:`u2dmarkov.policies.evaluate`).

Convergence episode (:func:`analysis.learning_common.convergence_episode`): the first episode
after which the moving average of the training return stays within 5 % of its final value;
measured the same way for the DQN and PG.  The DQN's epsilon decays linearly 1.0 -> 0.1 over
``min(3000, 0.4 * episodes * C)`` steps per UAV (:func:`u2dmarkov.training.learner_config`;
80 episodes in the full run), so its training return cannot settle before that.

Verdicts: "DQN converges within ~100 episodes and faster than PG" (DQN with lr = 1e-3, Z = 3);
"a smaller learning rate gives a higher final utility" (monotone over the rates);
"more hidden layers give a higher utility" (monotone over Z).

Full: N = 10, Table III cell, C = 30, ``EPISODES`` episodes.  Quick: N = 2, 100 m cell,
C = 10, ``QUICK_EPISODES`` episodes (the epsilon schedule scaled to 40 % of the steps).
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from u2dmarkov import Params
from u2dmarkov.env import LatticeEnv

from . import learning_common as L
from .common import PALETTE, Verdict, caption_for, figure, out_path, progress, save_figure

__all__ = ["main", "LEARNING_RATES", "HIDDEN", "verdicts", "from_stored"]

NAME = "fig7_learning"
LEARNING_RATES = (1e-2, 1e-3, 1e-4)
HIDDEN = (0, 1, 3, 5)
#: DQN baseline variant shared by (a) and (b).
BASE_LR, BASE_Z = 1e-3, 3
EPISODES, QUICK_EPISODES = 200, 30
EVAL_EVERY, QUICK_EVAL_EVERY = 10, 5
#: "Within ~100 episodes" (the paper's Fig. 7(a)).
PAPER_CONVERGENCE = 100
FULL = dict(n_uavs=10, radius=500.0, cycles=30)
QUICK = dict(n_uavs=2, radius=L.QUICK_RADIUS, cycles=L.QUICK_CYCLES)


def main(out_dir=None, quick=False, seed=0):
    """Fig. 7 (module docstring)."""
    st = QUICK if quick else FULL
    n_ep = QUICK_EPISODES if quick else EPISODES
    every = QUICK_EVAL_EVERY if quick else EVAL_EVERY
    params = Params(n_uavs=st["n_uavs"], cell_radius=st["radius"])
    env = LatticeEnv.random(params, seed=seed, max_cycles=st["cycles"])
    env.precompute()
    variants = [("a", f"lr={lr:g}", lr, BASE_Z) for lr in LEARNING_RATES]
    variants += [("b", f"Z={z}", BASE_LR, z) for z in HIDDEN if z != BASE_Z]
    runs = {}
    for panel, label, lr, z in progress(variants, "fig7 variants", enable=not quick):
        runs[label] = L.run(env, "dqn", n_ep, seed, hidden=z, lr=lr, eval_every=every)
    runs["PG"] = L.run(env, "pg", n_ep, seed)
    runs[f"Z={BASE_Z}"] = runs[f"lr={BASE_LR:g}"]
    rows = []
    for label, run in runs.items():
        panel = "b" if label.startswith("Z=") else "a"
        if label == f"Z={BASE_Z}":
            panel = "b"
        # greedy evaluations: the DQN's, every ``every`` episodes (data.md)
        greedy = dict(zip((run.eval_steps // st["cycles"]).tolist(), run.eval_total.tolist())) \
            if run.algo == "dqn" else {}
        for e, r in enumerate(run.total_discounted, start=1):
            rows.append({"panel": panel, "variant": label, "algo": run.algo, "episode": e,
                         "train_return": r, "greedy_utility": greedy.get(e, np.nan),
                         "final_utility": run.evaluation.total_utility,
                         "seconds": run.seconds})
    df = pd.DataFrame(rows)
    name = NAME + ("_quick" if quick else "")
    _plot(df, params, st, n_ep, out_dir, name, quick)
    return verdicts(df, name + ".png")


def from_stored(out_dir=None, quick=False):
    """The verdicts recomputed from a stored ``fig7_learning[_quick].csv`` in ``out_dir``,
    and the figure redrawn from it (no training); returns ``(verdicts, [csv name])``.
    ``FileNotFoundError`` if the table is not there."""
    name = NAME + ("_quick" if quick else "")
    df = pd.read_csv(out_path(out_dir, name + ".csv"))
    st = QUICK if quick else FULL
    params = Params(n_uavs=st["n_uavs"], cell_radius=st["radius"])
    _plot(df, params, st, int(df.episode.max()), out_dir, name, quick)
    return verdicts(df, name + ".png"), [name + ".csv"]


def verdicts(df, png):
    """The Fig. 7 verdicts from the tidy table (recomputable from the CSV)."""
    final = df.groupby("variant").final_utility.first()
    conv = {v: L.convergence_episode(g.sort_values("episode").train_return.to_numpy())
            for v, g in df.groupby("variant")}
    n_ep = int(df.episode.max())
    base = f"lr={BASE_LR:g}"
    c_dqn, c_pg = conv[base], conv["PG"]
    within = c_dqn <= PAPER_CONVERGENCE
    faster = c_dqn < c_pg
    v = [Verdict("Fig. 7(a): the DQN converges within ~100 episodes and faster than policy "
                 "gradient (training return within 5 % of its final value)",
                 "holds" if within and faster else ("partly" if within or faster else "fails"),
                 {"DQN convergence episode": c_dqn, "PG convergence episode": c_pg,
                  "episodes trained": n_ep, "DQN final utility": float(final[base]),
                  "PG final utility": float(final["PG"])}, png)]
    lr_vals = [float(final[f"lr={lr:g}"]) for lr in sorted(LEARNING_RATES)]  # small -> large
    mono = all(a >= b for a, b in zip(lr_vals, lr_vals[1:]))
    v.append(Verdict("Fig. 7(a): a smaller learning rate gives a higher final total utility",
                     "holds" if mono else ("partly" if lr_vals[0] > lr_vals[-1] else "fails"),
                     {f"final utility lr={lr:g}": u for lr, u in zip(sorted(LEARNING_RATES),
                                                                     lr_vals)}
                     | {f"convergence episode lr={lr:g}": conv[f"lr={lr:g}"]
                        for lr in sorted(LEARNING_RATES)}, png))
    z_vals = [float(final[f"Z={z}"]) for z in HIDDEN]
    mono = all(a <= b for a, b in zip(z_vals, z_vals[1:]))
    v.append(Verdict("Fig. 7(b): more hidden layers give a higher total utility",
                     "holds" if mono else ("partly" if z_vals[-1] > z_vals[0] else "fails"),
                     {f"final utility Z={z}": u for z, u in zip(HIDDEN, z_vals)}, png))
    return v


def _plot(df, params, st, n_ep, out_dir, name, quick):
    fig, ax = figure(1, 2, figsize=(11, 4.2), sharey=True)
    w = max(1, n_ep // 20)
    # the baseline variant (lr 1e-3, Z = 3) has one colour in both panels
    colors = {"PG": "blue", f"lr={BASE_LR:g}": "orange", f"Z={BASE_Z}": "orange"}
    spare = iter(["vermillion", "green", "sky", "purple", "black", "grey"])
    for panel, a in (("a", ax[0]), ("b", ax[1])):
        for label, g in df[(df.panel == panel) | ((df.variant == "PG") & (panel == "a"))] \
                .groupby("variant", sort=False):
            g = g.sort_values("episode")
            if label not in colors:
                colors[label] = next(spare)
            color = PALETTE[colors[label]]
            ma = np.convolve(g.train_return, np.ones(w) / w, mode="valid")
            name_ = "policy gradient (benchmark)" if label == "PG" else f"DQN {label}"
            a.plot(g.episode.to_numpy()[w - 1:], ma, color=color, label=name_ + " (training)")
            ge = g.dropna(subset=["greedy_utility"])
            if len(ge):
                a.plot(ge.episode, ge.greedy_utility, "o", ms=3, color=color)
        a.set(xlabel="episode", title=f"({panel}) " + ("learning rates" if panel == "a"
                                                        else "hidden layers Z"))
        a.legend(fontsize=7)
    ax[0].set_ylabel("total utility (lines: training return; dots: greedy)")
    cap = caption_for(params, N=st["n_uavs"], K=params.n_subchannels, C=st["cycles"],
                      episodes=n_ep, smoothing=w, R=f"{st['radius']:g} m")
    if quick:
        cap = "QUICK (N=2, 100 m cell, 30 episodes): " + cap
    save_figure(fig, out_dir, name, cap, df)
