"""Fig. 8: the trajectory of the UAV with target (50, -200, 0) and device (-350, -150, 0) over
30 cycles, its STPs per cycle, and the cycle where its preferred mode switches.

Two settings (``K = 2``, ``C = 30`` cycles):

* **alone** (``N = 1``): no competitor, so the UAV's own optimum is exact: the **exact
  optimum** :func:`u2dmarkov.game.optimum.solve_uav` (infinite-horizon value iteration, greedy
  policy rolled out for ``C`` cycles), beside the greedy trajectories of the DQN (Z = 3,
  lr 1e-3, ``DQN_EPISODES`` episodes) for the ``N_SEEDS`` seeds ``seed, seed + 1, ...``
  (``u2dmarkov train --algo dqn --episodes DQN_EPISODES --seed S --n-uavs 1 --device
  -350,-150 --target 50,-200 --max-cycles 30`` repeats one).
* **with competitors** (the paper's setting; a decision, docs/decisions.md): the same UAV is
  UAV 0 of ``N = N_COMPETE`` UAVs; the other UAVs' devices and targets are UAVs ``1..N-1``
  of ``random_topology(Params(n_uavs=N), default_rng(COMPETITOR_SEED))``.  The focal UAV's
  **exact best response** (``solve_uav(env, 0, others=..., horizon=C)``, backward
  induction) to the others **flying to their targets** (:func:`u2dmarkov.game.policies.
  to_target_policy`), and the DQN team (``COMPETE_EPISODES`` episodes, the same seeds) with,
  per seed, the focal UAV's exact best response to that team's other trajectories.

Per cycle ``c = 0..C`` (``c = 0`` is the start; the paper's "c-th cycle" starts at index
``c - 1``) at the focal UAV's cycle-start position: ``P^u``, ``P^c``, ``P_ts`` and the mode
probabilities ``PU``, ``PC``.  The **crossing cycle** (the headline, the paper's Fig. 8(b)
quantity) is where ``P^u - P^c`` changes sign (:func:`analysis.learning_common.sign_changes`);
where ``PU - PC`` changes sign is reported beside it.

Verdicts (the claims on the exact lone trajectory; the DQN seeds' beside them; intervals and
verdict rule of the DQN comparisons from :mod:`u2dmarkov.results.stats`; their reading is
*topology fixed*: the claims are about the paper's one Fig. 8 layout, so only the seeds are
sampled, and each DQN claim is a family of one comparison, docs/decisions.md D35):

1. "the UAV first flies towards its sensing target": the horizontal distance to the target
   decreases over each of the first ``FIRST_LEG`` cycles;
2. "the trajectory is within the BS-device-target triangle": every position within one
   lattice step ``Delta`` of the triangle (:func:`analysis.learning_common.prism_distance`);
3. "it then stays at a point or flies to and fro among adjacent points": the settling test
   (:func:`analysis.learning_common.settling`);
4. "the preferred mode switches from U2D to cellular" (the paper: at the 9th cycle):
   ``P^u - P^c`` changes sign from positive to negative along the trajectory;
5. "the DQN finds the optimal trajectory" (alone): DQN - optimum over the seeds, a
   one-sample interval (the optimum is exact): holds if its interval is ``>= 0``, fails if
   it is below 0, else inconclusive;
6. the same with competitors: the focal UAV's DQN utility minus its exact best response to
   the same team's others, per seed (paired), one-sample interval.

Quick mode: ``cell_radius = 400`` m (the device at 381 m is still inside), ``N_COMPETE_QUICK``
UAVs, ``QUICK_SEEDS`` seeds of ``QUICK_DQN_EPISODES`` episodes.  Full: Table III (500 m).
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from u2dmarkov import Params
from u2dmarkov.game.env import LatticeEnv
from u2dmarkov.game.optimum import solve_uav
from u2dmarkov.game.policies import evaluate, to_target_policy
from u2dmarkov.model.topology import random_topology

from u2dmarkov.results import stats
from u2dmarkov.util.files import load_table

from . import learning_common as L
from .common import (BS_STYLE, DEVICE_STYLE, MATH, PALETTE, TARGET_STYLE, Verdict, caption_for,
                     figure, integer_ticks, out_path, save_figure)

__all__ = ["main", "verdicts", "from_stored", "DEVICE", "TARGET", "FIRST_LEG", "CYCLES",
           "EXACT", "DQN", "BEST_TO_TARGET", "BEST_TO_DQN", "N_SEEDS", "N_COMPETE",
           "COMPETITOR_SEED", "trajectory_table", "competitor_env"]

NAME = "fig8_trajectory"
#: The paper's Fig. 8 geometry [m].
DEVICE = (-350.0, -150.0, 0.0)
TARGET = (50.0, -200.0, 0.0)
#: "First flies towards the target": checked over the first 5 cycles (125 m of flight).
FIRST_LEG = 5
#: The paper's switching cycle (for the caption and the numbers only).
PAPER_SWITCH = 9
DQN_EPISODES, QUICK_DQN_EPISODES = 300, 2
#: DQN episodes of the team with competitors (N = 10: ~0.6 s of CPU an episode).
COMPETE_EPISODES = 100
N_SEEDS, QUICK_SEEDS = 5, 2
N_COMPETE, N_COMPETE_QUICK = 10, 3
#: The seed of the competitors' devices and targets.
COMPETITOR_SEED = 0
QUICK_RADIUS = 400.0
#: Episode length [cycles] (the paper's Fig. 8 shows 30).
CYCLES = 30
#: Policy labels in the table.
EXACT, DQN = "exact optimum (VI)", "DQN"
BEST_TO_TARGET, BEST_TO_DQN = "best response to fly-to-target", "best response to DQN team"
ALONE, COMPETE = "alone", "competitors"
#: Cached runs (one CSV per setting and seed) in the output folder: a rerun resumes.
RUNS_DIR = "fig8_runs"


def trajectory_table(env, team_trajectory, policy_name, uav=0):
    """Tidy per-cycle table of UAV ``uav`` along a team trajectory ``(C + 1, N, 3)`` (for
    one UAV also ``(C + 1, 3)``): position, STPs, mode probabilities, reward of the cycle
    starting there, distances to target and triangle."""
    team = np.asarray(team_trajectory, dtype=float)
    team = team[:, None, :] if team.ndim == 2 else team
    tr = team[:, uav]
    lp = env.link_probabilities(uav, tr)
    rewards = np.append(env.trajectory_rewards(team)[:, uav], np.nan)
    dev, tgt = env.topology.devices[uav], env.topology.targets[uav]
    return pd.DataFrame({
        "policy": policy_name, "cycle": np.arange(len(tr)), "x_m": tr[:, 0], "y_m": tr[:, 1],
        "z_m": tr[:, 2], "p_u": lp.p_u, "p_c": lp.p_c, "p_ts": lp.p_ts,
        "mode_u": lp.mode_u, "mode_c": lp.mode_c, "reward": rewards,
        "dist_target_m": np.hypot(*(tr[:, :2] - tgt[:2]).T),
        "prism_dist_m": L.prism_distance(tr, dev, tgt)})


def competitor_env(params, n_uavs):
    """The env with competitors: UAV 0 at the Fig. 8 geometry, UAVs ``1..N-1`` from
    ``random_topology(params with n_uavs, default_rng(COMPETITOR_SEED))``."""
    p = params.replace(n_uavs=n_uavs)
    top = random_topology(p, np.random.default_rng(COMPETITOR_SEED))
    devices, targets = np.array(top.devices), np.array(top.targets)
    devices[0], targets[0] = DEVICE, TARGET
    return LatticeEnv.from_positions(devices, targets, p, max_cycles=CYCLES)


def _claims(df, delta):
    """The measured quantities behind the verdicts, for one policy's table."""
    d = df.dist_target_m.to_numpy()
    first = bool(np.all(np.diff(d[:FIRST_LEG + 1]) < 0))
    stp = (df.p_u - df.p_c).to_numpy()
    cross = L.sign_changes(stp)
    return dict(first=first, d0=float(d[0]), d_leg=float(d[FIRST_LEG]),
                inside=float(np.mean(df.prism_dist_m <= delta)),
                max_out=float(df.prism_dist_m.max()),
                settle=L.settling(df[["x_m", "y_m", "z_m"]].to_numpy(), delta),
                cross=cross, cross_down=[c for c in cross if stp[c] < 0],
                mode=L.sign_changes(df.mode_u - df.mode_c))


def _run(env, episodes, seed, cache, tag):
    """The DQN team's greedy trajectory ``(C + 1, N, 3)`` and per-UAV utilities for one
    seed (:func:`analysis.learning_common.run`), from the cache when stored."""
    return L.cached_evaluation(cache / f"{tag}-e{episodes}-s{seed}.csv",
                               lambda: L.run(env, "dqn", episodes, seed, hidden=3).evaluation)


def rerun_cached(name, into, quick=False):
    """Recompute the cached run ``name`` (a file of ``fig8_runs[_quick]/``) as :func:`main`
    does, into the folder ``into`` (``python3 -m analysis --verify``); returns the new
    file, or None if ``name`` is not a run that :func:`main` makes (another setting or
    number of episodes)."""
    import re
    from pathlib import Path

    m = re.fullmatch(r"(alone|n(\d+))-e(\d+)-s(\d+)\.csv", name)
    if m is None:
        return None
    tag, episodes, s = m[1], int(m[3]), int(m[4])
    n_ep = QUICK_DQN_EPISODES if quick else DQN_EPISODES
    n_comp, comp_ep = ((N_COMPETE_QUICK, QUICK_DQN_EPISODES) if quick
                       else (N_COMPETE, COMPETE_EPISODES))
    if tag == "alone" and episodes == n_ep:
        env = LatticeEnv.from_positions([DEVICE], [TARGET], _params(quick), max_cycles=CYCLES)
    elif tag == f"n{n_comp}" and episodes == comp_ep:
        env = competitor_env(_params(quick), n_comp)
    else:
        return None
    _run(env, episodes, s, Path(into), tag)
    return Path(into) / name


def main(out_dir=None, quick=False, seed=0):
    """Fig. 8 (module docstring); ``quick``: 400 m cell, few short DQN runs."""
    params = _params(quick)
    n_ep, n_seeds = (QUICK_DQN_EPISODES, QUICK_SEEDS) if quick else (DQN_EPISODES, N_SEEDS)
    n_comp, comp_ep = ((N_COMPETE_QUICK, QUICK_DQN_EPISODES) if quick
                       else (N_COMPETE, COMPETE_EPISODES))
    cache = out_path(out_dir, RUNS_DIR + ("_quick" if quick else ""))
    seeds = range(seed, seed + n_seeds)
    tables = []

    def add(env, team, policy, setting, s, utility, reference):
        t = trajectory_table(env, team, policy)
        t.insert(0, "setting", setting)
        t.insert(2, "seed", s)
        t["utility"], t["reference_utility"] = utility, reference
        t["n_uavs"] = env.n_uavs
        tables.append(t)

    env = LatticeEnv.from_positions([DEVICE], [TARGET], params, max_cycles=CYCLES)
    opt = solve_uav(env, 0, "hover")
    best = solve_uav(env, 0, "hover", horizon=CYCLES)     # the C-cycle optimum: DQN's bound
    add(env, opt.trajectory, EXACT, ALONE, None, opt.utility, best.utility)
    for s in seeds:
        tr, u = _run(env, n_ep, s, cache, "alone")
        add(env, tr, DQN, ALONE, s, u[0], best.utility)
    env = competitor_env(params, n_comp)
    others = evaluate(env, to_target_policy(env)).trajectory
    br = solve_uav(env, 0, others=others, horizon=CYCLES)
    add(env, br.team_trajectory, BEST_TO_TARGET, COMPETE, None, br.utility, br.utility)
    for s in seeds:
        tr, u = _run(env, comp_ep, s, cache, f"n{n_comp}")
        br = solve_uav(env, 0, others=tr, horizon=CYCLES)
        add(env, tr, DQN, COMPETE, s, u[0], br.utility)
        add(env, br.team_trajectory, BEST_TO_DQN, COMPETE, s, br.utility, br.utility)
    df = pd.concat(tables, ignore_index=True)
    df["seed"] = df["seed"].astype("Int64")
    df = L.as_stored(df)                                   # what from_stored reads (D42)
    name = NAME + ("_quick" if quick else "")
    _plot(df, params, out_dir, name, quick)
    return verdicts(df, name + ".png", params.delta)


def _params(quick):
    return Params(n_uavs=1, cell_radius=QUICK_RADIUS if quick else 500.0)


def from_stored(out_dir=None, quick=False):
    """The verdicts recomputed from a stored ``fig8_trajectory[_quick].csv`` in ``out_dir``,
    and the figure redrawn from it (no training); returns ``(verdicts, [csv name])``.
    ``FileNotFoundError`` if the table is not there."""
    name = NAME + ("_quick" if quick else "")
    df = load_table(out_path(out_dir, name + ".csv"))
    params = _params(quick)
    _plot(df, params, out_dir, name, quick)
    return verdicts(df, name + ".png", params.delta), [name + ".csv"]


def _select(df, setting, policy):
    """``{seed or None: per-cycle table}`` of one setting and policy."""
    g = df[(df.setting == setting) & (df.policy == policy)]
    return {(None if pd.isna(s) else int(s)): t.sort_values("cycle").reset_index(drop=True)
            for s, t in g.groupby(g.seed.astype("Int64").astype(object).fillna(-1),
                                  sort=True)} if len(g) else {}


def _first(d):
    return next(iter(d.values()))


#: How the DQN claims are read (the report states it).
READING = "topology fixed: the one Fig. 8 layout, the seeds random; one comparison"


def _gap(dqn):
    """DQN - reference per seed: the one-sample interval over the seeds, on the one layout
    (:mod:`u2dmarkov.results.stats`, reading fixed)."""
    gaps = [float(t.utility.iloc[0] - t.reference_utility.iloc[0]) for t in dqn.values()]
    return stats.mean_interval({0: gaps}, reading="fixed"), gaps


def verdicts(df, png, delta=25.0):
    """The Fig. 8 verdicts from the per-cycle table (recomputable from the CSV; ``delta``
    is the lattice step [m]): the claims on the exact lone trajectory, the DQN seeds' and
    the competitors' numbers beside them, and the DQN against the exact references."""
    exact = _first(_select(df, ALONE, EXACT))
    dqn = _select(df, ALONE, DQN)
    br_tt = _first(_select(df, COMPETE, BEST_TO_TARGET))
    team = _select(df, COMPETE, DQN)
    c_vi, c_br = _claims(exact, delta), _claims(br_tt, delta)
    c_dqn = {s: _claims(t, delta) for s, t in dqn.items()}
    c_team = {s: _claims(t, delta) for s, t in team.items()}
    n = len(dqn)

    def per_seed(claims, key):
        return str({s: round(c[key], 4) if isinstance(c[key], float) else c[key]
                    for s, c in claims.items()})

    d_alone, g_alone = _gap(dqn)
    d_team, g_team = _gap(team)
    u_opt = float(exact.utility.iloc[0])
    return [
        Verdict("Fig. 8: the UAV first flies towards its sensing target (distance to the target "
                f"decreases in each of the first {FIRST_LEG} cycles)",
                "holds" if c_vi["first"] else ("partly" if c_vi["d_leg"] < c_vi["d0"]
                                               else "fails"),
                {"distance at cycle 0 [m]": c_vi["d0"],
                 f"distance at cycle {FIRST_LEG} [m]": c_vi["d_leg"],
                 "DQN seeds with a decreasing first leg":
                     f"{sum(c['first'] for c in c_dqn.values())}/{n}",
                 "with competitors, best response: decreasing first leg": str(c_br["first"])},
                png),
        Verdict("Fig. 8 / Prop. 3: the trajectory stays in the BS-device-target triangle "
                "(prism), up to one lattice step",
                "holds" if c_vi["inside"] == 1.0 else ("partly" if c_vi["inside"] >= 0.5
                                                        else "fails"),
                {"fraction of positions inside": c_vi["inside"],
                 "max distance outside [m]": c_vi["max_out"],
                 "DQN seeds: fraction inside": per_seed(c_dqn, "inside"),
                 "with competitors, best response: fraction inside": c_br["inside"]}, png),
        Verdict("Fig. 8 / Prop. 4: the UAV ends at a point or flies to and fro among adjacent "
                f"points (last {L.SETTLE_CYCLES} positions, <= {L.SETTLE_MAX_POINTS} points)",
                "holds" if c_vi["settle"] != "wanders" else "fails",
                {"exact": c_vi["settle"], "DQN seeds": per_seed(c_dqn, "settle"),
                 "with competitors, best response": c_br["settle"]}, png),
        Verdict("Fig. 8(b): the preferred mode switches from U2D to cellular along the "
                f"trajectory where P^u and P^c cross (paper: at the {PAPER_SWITCH}th cycle)",
                "holds" if c_vi["cross_down"] else "fails",
                {"P^u = P^c crossing (cycle index)": str(c_vi["cross"]),
                 "PU = PC crossing (cycle index)": str(c_vi["mode"]),
                 "paper's switching cycle": PAPER_SWITCH,
                 "DQN seeds: P^u = P^c crossing": per_seed(c_dqn, "cross"),
                 "DQN seeds: PU = PC crossing": per_seed(c_dqn, "mode"),
                 "with competitors, best response to fly-to-target: P^u = P^c crossing":
                     str(c_br["cross"]),
                 "with competitors, best response: PU = PC crossing": str(c_br["mode"]),
                 "with competitors, DQN team seeds: P^u = P^c crossing":
                     per_seed(c_team, "cross"),
                 "with competitors, DQN team seeds: PU = PC crossing":
                     per_seed(c_team, "mode")}, png),
        Verdict("Fig. 8 (alone): the DQN finds the optimal trajectory (its utility reaches the "
                "exact 30-cycle optimum)", stats.verdict(d_alone, ">="),
                {"DQN utility per seed": str({s: round(float(t.utility.iloc[0]), 4)
                                              for s, t in dqn.items()}),
                 "DQN mean utility": float(np.mean([t.utility.iloc[0] for t in dqn.values()])),
                 "exact optimum (VI rollout)": u_opt,
                 "exact 30-cycle optimum": float(exact.reference_utility.iloc[0]),
                 **L.interval_numbers(d_alone, "DQN - optimum"), "reading": READING}, png),
        Verdict(f"Fig. 8 (with {int(_n_uavs(df))} UAVs): the focal UAV's DQN trajectory is its "
                "best response to the others (its utility reaches the exact best response to "
                "the same team's trajectories)", stats.verdict(d_team, ">="),
                {"DQN focal utility per seed": str({s: round(float(t.utility.iloc[0]), 4)
                                                    for s, t in team.items()}),
                 "best response per seed": str({s: round(float(t.reference_utility.iloc[0]), 4)
                                                for s, t in team.items()}),
                 "best response to fly-to-target": float(br_tt.utility.iloc[0]),
                 **L.interval_numbers(d_team, "DQN - best response"), "reading": READING},
                png),
    ]


def _n_uavs(df):
    """The number of UAVs of the setting with competitors (the table's ``n_uavs``)."""
    return int(df[df.setting == COMPETE].n_uavs.iloc[0])


def _plot(df, params, out_dir, name, quick):
    exact = _first(_select(df, ALONE, EXACT))
    dqn = _select(df, ALONE, DQN)
    br_tt = _first(_select(df, COMPETE, BEST_TO_TARGET))
    team = _select(df, COMPETE, DQN)
    fig, ax = figure(2, 3, figsize=(14, 8.4))
    ax = ax.ravel()
    dev, tgt = np.array(DEVICE), np.array(TARGET)
    tri = np.array([[0, 0], dev[:2], tgt[:2], [0, 0]])
    for a, main_t, main_label, runs, title in (
            (ax[0], exact, EXACT, dqn, "(a) alone: top view"),
            (ax[3], br_tt, BEST_TO_TARGET, team, "(c) with competitors: top view (focal UAV)")):
        for k, t in enumerate(runs.values()):
            a.plot(t.x_m, t.y_m, color=PALETTE["purple"], marker="x", ms=2, lw=0.8,
                   alpha=0.6, label=f"DQN ({len(runs)} seeds)" if k == 0 else None)
        a.plot(main_t.x_m, main_t.y_m, color=PALETTE["green"], marker="o", ms=3,
               label=main_label)
        a.plot(*tri.T, color="grey", lw=0.8, ls="--", label="BS-device-target triangle")
        a.plot(0, 0, **BS_STYLE)
        a.plot(*dev[:2], **DEVICE_STYLE)
        a.plot(*tgt[:2], **TARGET_STYLE)
        a.set(xlabel="x [m]", ylabel="y [m]", title=title, aspect="equal")
        a.title.set_fontsize(9)
        a.legend(fontsize=7)
    a = ax[1]
    a.plot(exact.x_m, exact.z_m, color=PALETTE["green"], marker="o", ms=3, label=EXACT)
    for t in dqn.values():
        a.plot(t.x_m, t.z_m, color=PALETTE["purple"], marker="x", ms=2, lw=0.8, alpha=0.6)
    a.axhline(params.h_min, color="grey", lw=0.6)
    a.axhline(params.h_max, color="grey", lw=0.6)
    a.set(xlabel="x [m]", ylabel="altitude z [m]", title="(a') alone: side view (x-z)")
    a.title.set_fontsize(9)
    for a, t, title in ((ax[2], exact, "(b) STPs along the exact trajectory (alone)"),
                        (ax[4], br_tt, "(d) STPs along the best response (competitors)")):
        c = _claims(t, params.delta)
        a.plot(t.cycle, t.p_u, color=PALETTE["blue"], label=MATH["pu_stp"] + " (U2D STP)")
        a.plot(t.cycle, t.p_c, color=PALETTE["vermillion"], label=MATH["pc_stp"] + " (cellular STP)")
        a.plot(t.cycle, t.p_ts, color="black", label=MATH["pts"])
        a.plot(t.cycle, t.mode_u, color=PALETTE["blue"], ls=":", label=MATH["PU"] + " (mode)")
        a.plot(t.cycle, t.mode_c, color=PALETTE["vermillion"], ls=":", label=MATH["PC"] + " (mode)")
        for x in c["cross"]:
            a.axvline(x, color="k", lw=1.0)
            a.text(x, 0.08, f" $P^u = P^c$: c={x}", fontsize=7)
        for x in c["mode"]:
            a.axvline(x, color="k", lw=0.8, ls="--")
            a.text(x, 0.02, " " + MATH["PU"] + " = " + MATH["PC"] + f": c={x}", fontsize=7)
        a.axvline(PAPER_SWITCH, color=PALETTE["orange"], lw=0.8, ls="-.",
                  label=f"paper: cycle {PAPER_SWITCH}")
        a.set(xlabel="cycle c (position at the start of the cycle)", ylabel="probability",
              title=title, ylim=(-0.02, 1.02))
        a.title.set_fontsize(9)
        a.legend(fontsize=6)
        integer_ticks(a.xaxis)
    a = ax[5]
    for j, (runs, label) in enumerate(((dqn, "alone: DQN - optimum"),
                                       (team, "competitors: DQN - best response"))):
        gaps = [float(t.utility.iloc[0] - t.reference_utility.iloc[0]) for t in runs.values()]
        d = stats.mean_interval({0: gaps}, reading="fixed")
        a.scatter(np.full(len(gaps), j), gaps, color=PALETTE["purple"], s=15)
        if d.has_interval:
            a.errorbar(j + 0.15, d.estimate, yerr=[[d.estimate - d.low], [d.high - d.estimate]],
                       fmt="o", color="black", capsize=4)
    a.axhline(0, color="grey", lw=0.8)
    a.set_xticks([0, 1], ["alone:\nDQN - optimum", "competitors:\nDQN - best response"])
    a.set(ylabel="utility gap (focal UAV)", title="(e) DQN seeds against the exact references, "
          "mean and 95 % CI")
    a.title.set_fontsize(9)
    u_opt = float(exact.utility.iloc[0])
    cap = caption_for(params, N=f"1 and {_n_uavs(df)}", K=params.n_subchannels, C=CYCLES,
                      U_exact=f"{u_opt:.3f}", seeds=len(dqn),
                      dqn_episodes=f"{_episodes(quick)[0]} alone, {_episodes(quick)[1]} "
                                   "with competitors")
    if quick:
        cap = "QUICK (400 m cell, short DQN): " + cap
    save_figure(fig, out_dir, name, cap, df)


def _episodes(quick):
    return (QUICK_DQN_EPISODES, QUICK_DQN_EPISODES) if quick else (DQN_EPISODES,
                                                                    COMPETE_EPISODES)
