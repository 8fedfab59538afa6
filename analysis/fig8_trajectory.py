"""Fig. 8: the trajectory of the UAV with target (50, -200, 0) and device (-350, -150, 0) over
30 cycles, its STPs per cycle, and the cycle where its preferred mode switches.

Setting: **one UAV** (``N = 1``, ``K = 2``; no competitor, so the trajectory is the UAV's own
optimum and the figure tests the paper's description of "a UAV").  The main trajectory is the
**exact optimum**: :func:`u2dmarkov.optimum.solve_uav` (infinite-horizon value iteration,
greedy policy rolled out for ``C = 30`` cycles); the second one is the greedy trajectory of a
multi-agent DQN (Z = 3, lr 1e-3) trained for ``DQN_EPISODES`` episodes on the same env.

Per cycle ``c = 0..C`` (``c = 0`` is the start; the paper's "c-th cycle" starts at index
``c - 1``) at the cycle-start position: ``P^u``, ``P^c``, ``P_ts`` and the mode probabilities
``PU``, ``PC``.  The **switching cycle** is where ``PU - PC`` changes sign
(:func:`analysis.learning_common.sign_changes`; the crossing of ``P^u - P^c`` is reported too).

Verdicts (on the exact trajectory; the DQN's numbers beside them):

1. "the UAV first flies towards its sensing target": the horizontal distance to the target
   decreases over each of the first ``FIRST_LEG`` cycles;
2. "the trajectory is within the BS-device-target triangle": every position within one
   lattice step ``Delta`` of the triangle (:func:`analysis.learning_common.prism_distance`);
3. "it then stays at a point or flies to and fro among adjacent points": the settling test
   (:func:`analysis.learning_common.settling`, last 10 positions, at most 4 adjacent points);
4. "the preferred mode switches from U2D to cellular" (the paper: at the 9th cycle): ``PU - PC``
   changes sign from positive to negative along the trajectory.

Quick mode: ``cell_radius = 400`` m (the device at 381 m is still inside; 60 % of the lattice
to fill) and a DQN of ``QUICK_DQN_EPISODES`` episodes.  Full: Table III (500 m).
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from u2dmarkov import Params
from u2dmarkov.optimum import solve_uav
from u2dmarkov.env import LatticeEnv

from . import learning_common as L
from .common import (BS_STYLE, DEVICE_STYLE, PALETTE, TARGET_STYLE, Verdict, caption_for,
                     figure, integer_ticks, out_path, save_figure)

__all__ = ["main", "verdicts", "from_stored", "DEVICE", "TARGET", "FIRST_LEG", "CYCLES",
           "EXACT", "trajectory_table"]

NAME = "fig8_trajectory"
#: The paper's Fig. 8 geometry [m].
DEVICE = (-350.0, -150.0, 0.0)
TARGET = (50.0, -200.0, 0.0)
#: "First flies towards the target": checked over the first 5 cycles (125 m of flight).
FIRST_LEG = 5
#: The paper's switching cycle (for the caption and the numbers only).
PAPER_SWITCH = 9
DQN_EPISODES, QUICK_DQN_EPISODES = 300, 20
QUICK_RADIUS = 400.0
#: Episode length [cycles] (the paper's Fig. 8 shows 30).
CYCLES = 30
#: Policy label of the exact optimum in the table.
EXACT = "exact optimum (VI)"


def trajectory_table(env, trajectory, policy_name):
    """Tidy per-cycle table of a one-UAV trajectory ``(C + 1, 3)``: position, STPs, mode
    probabilities, reward of the cycle starting there, distances to target and triangle."""
    tr = np.asarray(trajectory, dtype=float)
    lp = env.link_probabilities(0, tr)
    rewards = np.append(env.trajectory_rewards(tr[:, None, :])[:, 0], np.nan)
    dev, tgt = env.topology.devices[0], env.topology.targets[0]
    return pd.DataFrame({
        "policy": policy_name, "cycle": np.arange(len(tr)), "x_m": tr[:, 0], "y_m": tr[:, 1],
        "z_m": tr[:, 2], "p_u": lp.p_u, "p_c": lp.p_c, "p_ts": lp.p_ts,
        "mode_u": lp.mode_u, "mode_c": lp.mode_c, "reward": rewards,
        "dist_target_m": np.hypot(*(tr[:, :2] - tgt[:2]).T),
        "prism_dist_m": L.prism_distance(tr, dev, tgt)})


def _claims(df, delta):
    """The four measured quantities behind the verdicts, for one policy's table."""
    d = df.dist_target_m.to_numpy()
    first = bool(np.all(np.diff(d[:FIRST_LEG + 1]) < 0))
    switch = L.sign_changes(df.mode_u - df.mode_c)
    switch_stp = L.sign_changes(df.p_u - df.p_c)
    diff = (df.mode_u - df.mode_c).to_numpy()
    down = [c for c in switch if diff[c] < 0]
    return dict(first=first, d0=float(d[0]), d_leg=float(d[FIRST_LEG]),
                inside=float(np.mean(df.prism_dist_m <= delta)),
                max_out=float(df.prism_dist_m.max()),
                settle=L.settling(df[["x_m", "y_m", "z_m"]].to_numpy(), delta),
                switch=switch, switch_down=down, switch_stp=switch_stp)


def main(out_dir=None, quick=False, seed=0):
    """Fig. 8 (module docstring); ``quick``: 400 m cell, short DQN training."""
    params = _params(quick)
    env = LatticeEnv.from_positions([DEVICE], [TARGET], params, max_cycles=CYCLES)
    opt = solve_uav(env, 0, "hover")
    n_ep = QUICK_DQN_EPISODES if quick else DQN_EPISODES
    run = L.run(env, "dqn", n_ep, seed, hidden=3)
    tables = [trajectory_table(env, opt.trajectory, EXACT),
              trajectory_table(env, run.evaluation.trajectory[:, 0], f"DQN ({n_ep} ep.)")]
    tables[0]["utility"] = opt.utility
    tables[1]["utility"] = run.evaluation.total_utility
    df = pd.concat(tables, ignore_index=True)
    name = NAME + ("_quick" if quick else "")
    _plot(df, params, out_dir, name, quick, n_ep)
    return verdicts(df, name + ".png", params.delta)


def _params(quick):
    return Params(n_uavs=1, cell_radius=QUICK_RADIUS if quick else 500.0)


def from_stored(out_dir=None, quick=False):
    """The verdicts recomputed from a stored ``fig8_trajectory[_quick].csv`` in ``out_dir``,
    and the figure redrawn from it (no training); returns ``(verdicts, [csv name])``.
    ``FileNotFoundError`` if the table is not there."""
    name = NAME + ("_quick" if quick else "")
    df = pd.read_csv(out_path(out_dir, name + ".csv"))
    params = _params(quick)
    _plot(df, params, out_dir, name, quick, QUICK_DQN_EPISODES if quick else DQN_EPISODES)
    return verdicts(df, name + ".png", params.delta), [name + ".csv"]


def _split(df):
    exact = df[df.policy == EXACT].reset_index(drop=True)
    dqn = df[df.policy != EXACT].reset_index(drop=True)
    return exact, dqn


def verdicts(df, png, delta=25.0):
    """The Fig. 8 verdicts from the per-cycle table (recomputable from the CSV; ``delta``
    is the lattice step [m]): the claims on the exact trajectory, the DQN's beside them."""
    exact, dqn = _split(df)
    c_vi, c_dqn = _claims(exact, delta), _claims(dqn, delta)
    u_opt, u_dqn = float(exact.utility.iloc[0]), float(dqn.utility.iloc[0])
    dq = {"DQN utility": u_dqn, "exact utility": u_opt, "DQN / exact": u_dqn / u_opt}
    return [
        Verdict("Fig. 8: the UAV first flies towards its sensing target (distance to the target "
                f"decreases in each of the first {FIRST_LEG} cycles)",
                "holds" if c_vi["first"] else ("partly" if c_vi["d_leg"] < c_vi["d0"]
                                               else "fails"),
                {"distance at cycle 0 [m]": c_vi["d0"],
                 f"distance at cycle {FIRST_LEG} [m]": c_vi["d_leg"],
                 "DQN: decreasing first leg": str(c_dqn["first"]), **dq}, png),
        Verdict("Fig. 8 / Prop. 3: the trajectory stays in the BS-device-target triangle "
                "(prism), up to one lattice step",
                "holds" if c_vi["inside"] == 1.0 else ("partly" if c_vi["inside"] >= 0.5
                                                        else "fails"),
                {"fraction of positions inside": c_vi["inside"],
                 "max distance outside [m]": c_vi["max_out"],
                 "DQN fraction inside": c_dqn["inside"]}, png),
        Verdict("Fig. 8 / Prop. 4: the UAV ends at a point or flies to and fro among adjacent "
                f"points (last {L.SETTLE_CYCLES} positions, <= {L.SETTLE_MAX_POINTS} points)",
                "holds" if c_vi["settle"] != "wanders" else "fails",
                {"exact": c_vi["settle"], "DQN": c_dqn["settle"]}, png),
        Verdict("Fig. 8: the preferred mode switches from U2D to cellular along the trajectory "
                f"(paper: at the {PAPER_SWITCH}th cycle)",
                "holds" if c_vi["switch_down"] else "fails",
                {"PU-PC sign changes (cycle index)": str(c_vi["switch"]),
                 "P^u-P^c sign changes": str(c_vi["switch_stp"]),
                 "DQN PU-PC sign changes": str(c_dqn["switch"]),
                 "paper's switching cycle": PAPER_SWITCH}, png),
    ]


def _plot(df, params, out_dir, name, quick, n_ep):
    exact, dqn = _split(df)
    u_opt, u_dqn = float(exact.utility.iloc[0]), float(dqn.utility.iloc[0])
    c_vi = _claims(exact, params.delta)
    fig, ax = figure(1, 3, figsize=(13, 4.2))
    dev, tgt = np.array(DEVICE), np.array(TARGET)
    tri = np.array([[0, 0], dev[:2], tgt[:2], [0, 0]])
    styles = {0: dict(color=PALETTE["green"], marker="o", ms=3),
              1: dict(color=PALETTE["purple"], marker="x", ms=3, alpha=0.8)}
    for k, (pol, g) in enumerate(df.groupby("policy", sort=False)):
        st = styles[k]
        ax[0].plot(g.x_m, g.y_m, label=pol, **st)
        ax[1].plot(g.x_m, g.z_m, label=pol, **st)
        if k == 0:
            c = g.cycle
            ax[2].plot(c, g.p_u, color=PALETTE["blue"], label="P^u")
            ax[2].plot(c, g.p_c, color=PALETTE["vermillion"], label="P^c")
            ax[2].plot(c, g.p_ts, color="black", label="P_ts")
            ax[2].plot(c, g.mode_u, color=PALETTE["blue"], ls=":", label="PU (mode)")
            ax[2].plot(c, g.mode_c, color=PALETTE["vermillion"], ls=":", label="PC (mode)")
    ax[0].plot(*tri.T, color="grey", lw=0.8, ls="--", label="BS-device-target triangle")
    ax[0].plot(0, 0, **BS_STYLE)
    ax[0].plot(*dev[:2], **DEVICE_STYLE)
    ax[0].plot(*tgt[:2], **TARGET_STYLE)
    ax[0].set(xlabel="x [m]", ylabel="y [m]", title="(a) top view", aspect="equal")
    ax[0].legend(fontsize=7)
    ax[1].axhline(params.h_min, color="grey", lw=0.6)
    ax[1].axhline(params.h_max, color="grey", lw=0.6)
    ax[1].set(xlabel="x [m]", ylabel="altitude z [m]", title="(a') side view (x-z)")
    for c in c_vi["switch"]:
        ax[2].axvline(c, color="k", lw=0.8, ls="--")
        ax[2].text(c, 0.02, f" switch c={c}", fontsize=7)
    ax[2].set(xlabel="cycle c (position at the start of the cycle)", ylabel="probability",
              title="(b) STPs along the exact trajectory", ylim=(-0.02, 1.02))
    ax[2].legend(fontsize=7)
    integer_ticks(ax[2].xaxis)
    cap = caption_for(params, N=1, K=params.n_subchannels, C=CYCLES,
                      U_exact=f"{u_opt:.3f}", U_dqn=f"{u_dqn:.3f} ({n_ep} ep.)")
    if quick:
        cap = "QUICK (400 m cell, short DQN): " + cap
    save_figure(fig, out_dir, name, cap, df)
