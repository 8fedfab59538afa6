"""Propositions 3 and 4 over random (device, target) configurations.

Proposition 3: "in the top view the trajectory of a UAV is within the triangle with the BS,
its device and its target as vertices" (a prism in 3-D, its height the altitude band).
Proposition 4: "after enough cycles a UAV keeps still at a point or flies to and fro among
multiple adjacent points".

Setting: **one UAV** (``N = 1``, ``K = 2``): the propositions are stated for "a UAV" maximising
its own utility, and without competitors its optimum is exactly computable.

* **Configurations.**  Configuration ``c`` is ``LatticeEnv.random(Params(n_uavs=1), seed=c)``
  (device and target uniform in the disc): its geometry comes from its own seed, so
  configurations can be split, resumed and run anywhere, and configuration ``c`` is
  topology seed ``c`` of the sweep spec ``analysis/specs/prop34.toml``.
* The **exact optimum** on each of ``N_CONFIGS`` configurations
  (:func:`u2dmarkov.game.optimum.solve_uav`, infinite-horizon value iteration, greedy policy
  rolled out over ``C = 30`` cycles), its stationary policy's limit cycle, and the
  **constrained optimum** (:func:`constrained_optimum`): the exact ``C``-cycle optimum
  (backward induction) over the lattice restricted to the points within ``CORRIDOR`` of the
  triangle; its **loss** ``1 - U_con / U_opt`` against the unconstrained ``C``-cycle optimum
  ``U_opt`` is what Proposition 3 costs where it fails.
* The **DQN** (the runs of the sweep spec: ``analysis/specs/prop34.toml``, 30
  configurations x 3 learner seeds, Z = 3, 1 500 environment steps): each run trained by
  :func:`u2dmarkov.runs.execute.train_run` with the run's ``run_seed`` (what ``u2dmarkov sweep``
  runs, so every DQN row is the sweep's row; ``u2dmarkov train --seed RUN_SEED
  --topology-seed c`` repeats it) and its greedy trajectory tested.  The sweep's
  ``runs.csv`` does not hold trajectories, so the analysis trains the runs itself, one
  cached file per run (``prop34_runs/<key>.csv``): an interrupted run resumes.

Tests (definitions in :mod:`analysis.learning_common`): a trajectory is *inside* if every
position is within one lattice step ``Delta`` (horizontally) of the closed triangle; it
*settles* if its last ``L = 10`` positions visit at most ``M = 4`` pairwise adjacent lattice
points ("fixed" for one point, "to-and-fro" otherwise).  For the exact optimum the
stationary policy's **limit cycle** is also found exactly (the functional graph of a
deterministic policy on a finite lattice always ends in a cycle).

**Geometry classes** (:func:`geometry`, :func:`geometry_classes`): a triangle is *thin* if its
smallest angle is below ``THIN_ANGLE_DEG``; the device-to-target direction is *off-axis* if
its angle to the nearest of the 8 horizontal lattice directions (axes and diagonals) is above
``OFF_AXIS_DEG``.  The table (class, configurations, failing, loss statistics) says where
Proposition 3 fails.

**Verdicts** through :func:`u2dmarkov.results.stats.every_case` (docs/decisions.md D35,
D36): a proposition claims every configuration, so a counterexample decides *fails* (a
proof, under either reading) and none *holds* on the sample.  Each claim is its own
family (no test, so no Holm adjustment).  The rate of the claim is quoted under both
readings: topologies random -- for the exact optimum (one deterministic outcome per
configuration) the Clopper-Pearson interval of the share of random layouts without a
counterexample, for the DQN the t-interval over the configurations' seed rates; topologies
fixed -- exact for the exact optimum (no interval), the seeds' Welch interval for the DQN.

Quick mode: ``cell_radius = 100`` m (:data:`analysis.learning_common.QUICK_RADIUS`),
``N_QUICK`` configurations, the DQN of :data:`QUICK_SPEC` (2 configurations x 2 seeds, 4
episodes).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from u2dmarkov import Params
from u2dmarkov.game.env import LatticeEnv
from u2dmarkov.game.optimum import backward_induction, reward_table, solve_uav
from u2dmarkov.runs.execute import train_run
from u2dmarkov.runs.spec import SweepSpec, load_spec
from u2dmarkov.util.files import load_table

from u2dmarkov.results import stats

from . import learning_common as L
from .common import (BS_STYLE, DEVICE_STYLE, PALETTE, TARGET_STYLE, Verdict, caption_for,
                     figure, out_path, progress, save_csv, save_figure)

__all__ = ["main", "analyse_trajectory", "verdicts", "from_stored", "constrained_optimum",
           "geometry", "geometry_classes", "dqn_spec", "N_CONFIGS", "N_QUICK", "SPEC",
           "QUICK_SPEC", "CYCLES", "THIN_ANGLE_DEG", "OFF_AXIS_DEG"]

NAME = "prop34_trajectories"
N_CONFIGS, N_QUICK = 100, 8
#: Episode length [cycles].
CYCLES = 30
#: The DQN part: the sweep spec (full) and its quick version (a spec table).
SPEC = Path(__file__).resolve().parent / "specs" / "prop34.toml"
QUICK_SPEC = {"algos": ["dqn"], "seeds": 2, "topology_seeds": 2, "episodes": 4,
              "max_cycles": CYCLES, "hidden": 3,
              "params": {"n_uavs": 1, "cell_radius": L.QUICK_RADIUS}}
#: Thin triangle: smallest angle below 15 degrees (a 1:4 sliver; an equilateral one has 60).
THIN_ANGLE_DEG = 15.0
#: Off-axis: the device-to-target direction more than 10 degrees from the nearest lattice
#: direction (the largest possible is 22.5: halfway between an axis and a diagonal).
OFF_AXIS_DEG = 10.0
#: Counterexamples drawn (at most).
N_DRAWN = 4
#: Cached DQN runs (one CSV per run key) in the output folder.
RUNS_DIR = "prop34_runs"


def dqn_spec(quick=False) -> SweepSpec:
    """The sweep spec of the DQN part (:data:`SPEC`, or :data:`QUICK_SPEC`)."""
    return SweepSpec.from_dict(QUICK_SPEC, "QUICK_SPEC") if quick else load_spec(SPEC)


def _params(quick):
    return Params(n_uavs=1, cell_radius=L.QUICK_RADIUS if quick else 500.0)


def analyse_trajectory(trajectory, device, target, delta):
    """Proposition 3/4 tests of one trajectory ``(C + 1, 3)`` [m]: ``{"frac_inside",
    "max_dist_m", "inside", "settle", "settles"}``."""
    tr = np.asarray(trajectory, dtype=float)
    d = L.prism_distance(tr, device, target)
    settle = L.settling(tr, delta)
    return {"frac_inside": float(np.mean(d <= delta)), "max_dist_m": float(d.max()),
            "inside": bool(np.all(d <= delta)), "settle": settle,
            "settles": settle != "wanders"}


def geometry(device, target):
    """Shape of the BS-device-target triangle (top view): ``{"min_angle_deg",
    "compactness", "off_axis_deg"}``.

    ``min_angle_deg``: its smallest interior angle (0 for a degenerate triangle);
    ``compactness``: area / perimeter^2 (at most sqrt(3)/36 = 0.0481, equilateral);
    ``off_axis_deg``: the angle of the device-to-target direction to the nearest of the 8
    lattice directions (multiples of 45 degrees), in [0, 22.5].

    Examples
    --------
    >>> g = geometry([100.0, 0.0], [50.0, 50.0 * 3 ** 0.5])
    >>> round(g["min_angle_deg"], 6), round(g["off_axis_deg"], 6)
    (60.0, 15.0)
    """
    a, b, c = np.zeros(2), np.asarray(device, float)[:2], np.asarray(target, float)[:2]
    sides = np.array([np.hypot(*(b - c)), np.hypot(*(c - a)), np.hypot(*(a - b))])
    per = sides.sum()
    area = 0.5 * abs((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))
    if area == 0.0 or np.any(sides == 0.0):
        min_angle = 0.0
    else:
        x, y, z = sides
        cosines = np.array([(y * y + z * z - x * x) / (2 * y * z),
                            (x * x + z * z - y * y) / (2 * x * z),
                            (x * x + y * y - z * z) / (2 * x * y)])
        min_angle = float(np.degrees(np.arccos(np.clip(cosines, -1.0, 1.0))).min())
    d = c - b
    ang = float(np.degrees(np.arctan2(d[1], d[0]))) % 45.0 if np.any(d != 0) else 0.0
    return {"min_angle_deg": min_angle, "compactness": float(area / per / per) if area > 0 else 0.0,
            "off_axis_deg": min(ang, 45.0 - ang)}


def constrained_optimum(env, allowed, horizon=CYCLES):
    """The exact ``horizon``-cycle optimum of the lone UAV of ``env`` restricted to the
    lattice points ``allowed`` (bool ``(n_points,)``, the start among them), and the
    unrestricted one: ``(U_con, U_opt, path_con)``.

    Backward induction (:func:`u2dmarkov.game.optimum.backward_induction`) on the reward table
    of the hovering-free single-UAV problem (:func:`u2dmarkov.game.optimum.reward_table`) with
    every move from an allowed point to a point outside made unavailable (hovering stays
    available, so every allowed point keeps a move); ``path_con`` is the constrained
    optimal path (lattice indices ``(horizon + 1,)``).  ``U_con <= U_opt`` (a restriction).
    """
    lat = env.lattice(0)
    allowed = np.asarray(allowed, dtype=bool)
    if allowed.shape != (lat.n_points,) or not allowed[lat.start_index]:
        raise ValueError(f"allowed must be a bool mask of shape ({lat.n_points},) holding "
                         "the start point")
    idx = [lat.start_index]
    tab = reward_table(env, 0, idx, idx)
    nxt = lat.next_index
    rho = env.params.discount
    v_opt, _ = backward_induction([tab] * horizon, nxt, rho)
    cut = nxt.copy()
    cut[allowed[:, None] & (nxt >= 0) & ~allowed[np.maximum(nxt, 0)]] = -1
    v_con, pol = backward_induction([tab] * horizon, cut, rho)
    path = [lat.start_index]
    for c in range(horizon):
        path.append(int(cut[path[-1], pol[c, path[-1]]]))
    return float(v_con[lat.start_index]), float(v_opt[lat.start_index]), np.array(path)


def _limit(env, opt):
    """Limit cycle of the stationary optimal policy: (length, pairwise adjacent?)."""
    lat = env.lattice(0)
    cyc = L.limit_cycle(lat.next_index, opt.policy[-1], lat.start_index)
    off = lat.offsets[cyc]
    adjacent = bool(np.abs(off[:, None, :] - off[None, :, :]).max() <= 1)
    return len(cyc), adjacent


def _path_table(config, policy, seed, tr):
    return pd.DataFrame({"config": config, "policy": policy, "seed": seed,
                         "cycle": np.arange(len(tr)), "x_m": tr[:, 0], "y_m": tr[:, 1],
                         "z_m": tr[:, 2]})


def _dqn_run(env, run, spec, cache):
    """The greedy trajectory ``(C + 1, 3)`` and utility of one DQN run of the spec: the
    sweep's run (:func:`u2dmarkov.runs.execute.train_run`, the run's seed, BLAS on one thread as
    in a sweep worker), from the cache file when an earlier run stored it
    (:func:`analysis.learning_common.cached_evaluation`)."""
    from threadpoolctl import threadpool_limits

    task = run.task(spec)

    def compute():
        with threadpool_limits(limits=1):
            return train_run(env, run.algo, spec.episodes, run.run_seed,
                             hidden=task["hidden"], lr=task["lr"],
                             eval_every=task["eval_every"])[0]
    tr, u = L.cached_evaluation(cache / f"{run.key}-e{spec.episodes}.csv", compute)
    return tr[:, 0], float(u[0])


def rerun_cached(name, into, quick=False):
    """Recompute the cached DQN run ``name`` (a file of ``prop34_runs[_quick]/``) as
    :func:`main` does, into the folder ``into`` (``python3 -m analysis --verify``); returns
    the new file, or None if ``name`` is not a run of the current spec."""
    spec = dqn_spec(quick)
    for r in spec.runs():
        if r.algo == "dqn" and name == f"{r.key}-e{spec.episodes}.csv":
            env = LatticeEnv.random(_params(quick), seed=r.topology_seed, max_cycles=CYCLES)
            _dqn_run(env, r, spec, Path(into))
            return Path(into) / name
    return None


def main(out_dir=None, quick=False, seed=0):
    """Propositions 3-4 (module docstring); ``quick``: small cell, few configurations.
    ``seed`` is unused: every configuration and DQN run has its own seed."""
    params = _params(quick)
    spec = dqn_spec(quick)
    dqn_runs = {}
    for r in spec.runs():
        if r.algo == "dqn":
            dqn_runs.setdefault(r.topology_seed, []).append(r)
    if Params.from_dict({**Params().to_dict(), **spec.params}) != params or \
            spec.max_cycles != CYCLES:
        raise ValueError("the DQN spec's params and max_cycles must be the analysis's")
    n_cfg = N_QUICK if quick else N_CONFIGS
    cache = out_path(out_dir, RUNS_DIR + ("_quick" if quick else ""))
    rows, paths = [], []
    for k in progress(range(max(n_cfg, max(dqn_runs) + 1)), "prop34 configurations",
                      enable=not quick):
        env = LatticeEnv.random(params, seed=k, max_cycles=CYCLES)
        dev, tgt = env.topology.devices[0], env.topology.targets[0]
        base = {"config": k, "device_x": dev[0], "device_y": dev[1], "target_x": tgt[0],
                "target_y": tgt[1], **geometry(dev, tgt)}
        opt = solve_uav(env, 0, "hover")
        allowed = L.prism_distance(env.lattice(0).points, dev, tgt) <= params.delta
        u_con, u_opt, _ = constrained_optimum(env, allowed)
        lim_len, lim_adj = _limit(env, opt)
        runs = [("exact", None, None, opt.trajectory, opt.utility)] if k < n_cfg else []
        for r in dqn_runs.get(k, []):
            tr, u = _dqn_run(env, r, spec, cache)
            runs.append(("dqn", r.seed, r.run_seed, tr, u))
        for pol, s, rs, tr, u in runs:
            res = analyse_trajectory(tr, dev, tgt, params.delta)
            ex = pol == "exact"
            rows.append({**base, "policy": pol, "seed": s, "run_seed": rs, "utility": u,
                         "optimum_utility": u_opt, "fraction_of_optimum": u / u_opt, **res,
                         "constrained_utility": u_con if ex else np.nan,
                         "constrained_loss": 1.0 - u_con / u_opt if ex else np.nan,
                         "limit_cycle_len": lim_len if ex else np.nan,
                         "limit_adjacent": lim_adj if ex else np.nan})
            paths.append(_path_table(k, pol, s, tr))
    df = pd.DataFrame(rows)
    df["seed"] = df["seed"].astype("Int64")
    df["run_seed"] = df["run_seed"].astype("Int64")
    path_df = pd.concat(paths, ignore_index=True)
    path_df["seed"] = path_df["seed"].astype("Int64")
    df, path_df = L.as_stored(df), L.as_stored(path_df)    # what from_stored reads (D42)
    name = NAME + ("_quick" if quick else "")
    save_csv(path_df, out_dir, name + "_paths")
    save_csv(geometry_classes(df), out_dir, name + "_classes")
    _plot(df, path_df, params, out_dir, name, quick, spec)
    return verdicts(df, name + ".png")


def from_stored(out_dir=None, quick=False):
    """The verdicts recomputed from a stored ``prop34_trajectories[_quick].csv`` (and its
    ``_paths`` table) in ``out_dir``, the class table and the figure redrawn from them (no
    training); returns ``(verdicts, [csv names])``.  ``FileNotFoundError`` if they are not
    there."""
    name = NAME + ("_quick" if quick else "")
    used = [name + ".csv", name + "_paths.csv"]
    df, path_df = (load_table(out_path(out_dir, f)) for f in used)
    save_csv(geometry_classes(df), out_dir, name + "_classes")
    _plot(df, path_df, _params(quick), out_dir, name, quick, dqn_spec(quick))
    return verdicts(df, name + ".png"), used


def geometry_classes(df) -> pd.DataFrame:
    """Where Proposition 3 fails for the exact optimum: one row per geometry class (thin or
    not, off-axis or not; module docstring) with the configurations, the failing ones and
    their constrained-optimum loss (mean, max), and a row ``all``."""
    ex = df[df.policy == "exact"]
    thin = ex.min_angle_deg < THIN_ANGLE_DEG
    off = ex.off_axis_deg > OFF_AXIS_DEG
    label = np.where(thin, "thin", "wide") + np.where(off, ", off-axis", ", on-axis")
    out = []
    for cls in ["thin, off-axis", "thin, on-axis", "wide, off-axis", "wide, on-axis", "all"]:
        g = ex if cls == "all" else ex[label == cls]
        bad = g[~g.inside.astype(bool)]
        out.append({"class": cls, "configs": len(g), "failing": len(bad),
                    "failing_fraction": len(bad) / len(g) if len(g) else np.nan,
                    "loss_mean": float(bad.constrained_loss.mean()) if len(bad) else np.nan,
                    "loss_max": float(bad.constrained_loss.max()) if len(bad) else np.nan})
    return pd.DataFrame(out)


def _by_config(g, column):
    """``{config: values over seeds}`` of a 0/1 or real column."""
    return {c: x[column].to_numpy(dtype=float) for c, x in g.groupby("config", sort=True)}


def _every(g, column, exact):
    """The verdict of "every case has ``column``" (:func:`u2dmarkov.results.stats.
    every_case`: decided by counterexample) and the rate under both readings."""
    u = stats.every_case(_by_config(g, column), exact=exact)
    return u.verdict, u.numbers()


def verdicts(df, png):
    """The verdicts from the result table (recomputable from the CSV; module docstring):
    Proposition 3 and Proposition 4 (within the 30 cycles) per policy, and Proposition 4 in
    the limit (the stationary optimal policy's limit cycle) for the exact optimum."""
    out = []
    for pol, label in (("exact", "exact single-UAV optimum"), ("dqn", "trained DQN")):
        g = df[df.policy == pol].copy()
        if g.empty:
            continue
        exact = pol == "exact"
        g["inside"] = g.inside.astype(bool).astype(float)
        g["settles"] = g.settles.astype(bool).astype(float)
        v, nums = _every(g, "inside", exact)
        nums["worst distance outside [m]"] = float(g.max_dist_m.max())
        if exact:
            bad = g[g.inside == 0.0]
            cls = geometry_classes(df).set_index("class")
            nums["failing configurations"] = int(len(bad))
            if len(bad):
                worst = bad.loc[bad.constrained_loss.idxmax()]
                nums["constrained-optimum loss of failing: mean"] = \
                    float(bad.constrained_loss.mean())
                nums["max (config)"] = (f"{float(worst.constrained_loss):.4g} "
                                        f"({int(worst.config)})")
            for c in ("thin, off-axis", "thin, on-axis", "wide, off-axis", "wide, on-axis"):
                nums[f"failing/configs {c}"] = (f"{int(cls.loc[c, 'failing'])}/"
                                               f"{int(cls.loc[c, 'configs'])}")
        else:
            frac = stats.mean_comparison(_by_config(g, "fraction_of_optimum"))
            nums.update(L.interval_numbers(frac, "utility / 30-cycle optimum"))
        out.append(Verdict(f"Proposition 3 ({label}): the trajectory stays within the "
                           "BS-device-target triangle (prism), up to one lattice step", v,
                           nums, png))
        v, nums = _every(g, "settles", exact)
        nums.update({"fixed": float((g.settle == "fixed").mean()),
                     "to-and-fro": float((g.settle == "to-and-fro").mean())})
        out.append(Verdict(f"Proposition 4 ({label}): within 30 cycles the UAV ends at a point "
                           f"or flies to and fro among adjacent points (last {L.SETTLE_CYCLES} "
                           f"positions, <= {L.SETTLE_MAX_POINTS} points)", v, nums, png))
        if exact:
            g["limit"] = g.limit_adjacent.astype(bool).astype(float)
            v, nums = _every(g, "limit", True)
            nums.update({"limit cycle is a fixed point": float((g.limit_cycle_len == 1).mean()),
                         "max limit-cycle length": int(g.limit_cycle_len.max())})
            out.append(Verdict("Proposition 4 (exact optimum, cycles -> inf): the stationary "
                               "optimal policy ends at a fixed point or cycles among adjacent "
                               "points", v, nums, png))
    return out


def _plot(df, path_df, params, out_dir, name, quick, spec):
    inside = df.inside.astype(bool)
    bad = df[~inside | ~df.settles.astype(bool)].assign(
        _exact=lambda d: d.policy == "exact").sort_values(
        ["_exact", "constrained_loss"], ascending=False, na_position="last")
    n_bad = min(N_DRAWN, len(bad))
    fig, ax = figure(2, 4, figsize=(15, 7))
    ax = ax.ravel()
    colors = (("exact", PALETTE["green"]), ("dqn", PALETTE["purple"]))
    for pol, color in colors:
        g = df[df.policy == pol]
        if len(g):
            ax[0].hist(g.max_dist_m, bins=20, alpha=0.6, color=color, label=pol)
    ax[0].axvline(params.delta, color="k", ls="--", lw=0.8, label="one lattice step")
    ax[0].set(xlabel="max distance outside the triangle [m]", ylabel="trajectories",
              title="Prop. 3: worst excursion per trajectory")
    ax[0].title.set_fontsize(9)
    ax[0].legend(fontsize=7)
    cats = ["fixed", "to-and-fro", "wanders"]
    for j, (pol, color) in enumerate(colors):
        g = df[df.policy == pol]
        if len(g):
            frac = [float((g.settle == c).mean()) for c in cats]
            ax[1].bar(np.arange(3) + 0.4 * j, frac, 0.4, color=color, label=pol)
    ax[1].set_xticks(np.arange(3) + 0.2, cats)
    ax[1].set(ylabel="fraction of trajectories", title="Prop. 4: tail of the 30 cycles")
    ax[1].title.set_fontsize(9)
    ax[1].legend(fontsize=7)
    ex = df[df.policy == "exact"]
    fail = ex[~ex.inside.astype(bool)]
    a = ax[2]
    a.scatter(ex.min_angle_deg, ex.off_axis_deg, s=10, color="lightgrey", label="inside")
    sc = a.scatter(fail.min_angle_deg, fail.off_axis_deg, s=25,
                   c=100 * fail.constrained_loss, cmap="viridis", label="fails Prop. 3")
    if len(fail):
        fig.colorbar(sc, ax=a, label="constrained-optimum loss [%]")
    a.axvline(THIN_ANGLE_DEG, color="k", ls=":", lw=0.8)
    a.axhline(OFF_AXIS_DEG, color="k", ls=":", lw=0.8)
    a.set(xlabel="smallest triangle angle [deg]", ylabel="device-target off lattice axes "
          "[deg]", title="Prop. 3 failures by geometry (exact)")
    a.title.set_fontsize(9)
    a.legend(fontsize=7)
    cls = geometry_classes(df)
    a = ax[3]
    a.axis("off")
    text = ["class            configs failing  loss mean / max [%]"]
    for _, r in cls.iterrows():
        loss = ("-" if not r.failing else
                f"{100 * r.loss_mean:.3f} / {100 * r.loss_max:.3f}")
        text.append(f"{r['class']:16s} {int(r.configs):6d} {int(r.failing):7d}  {loss}")
    a.text(0, 0.95, "\n".join(text), family="monospace", fontsize=7, va="top",
           transform=a.transAxes)
    a.set_title("Prop. 3 (exact) by geometry class", fontsize=9)
    for j in range(4, 8):
        a = ax[j]
        if j - 4 >= n_bad:
            a.axis("off")
            continue
        r = bad.iloc[j - 4]
        sel = (path_df.config == r.config) & (path_df.policy == r.policy)
        if r.policy == "dqn":
            sel &= path_df.seed == r.seed
        p = path_df[sel]
        tri = np.array([[0, 0], [r.device_x, r.device_y], [r.target_x, r.target_y], [0, 0]])
        a.plot(*tri.T, color="grey", ls="--", lw=0.8, label="BS-device-target triangle")
        a.plot(p.x_m, p.y_m, "o-", ms=2.5, color=PALETTE["vermillion"], label="trajectory")
        a.plot(0, 0, **BS_STYLE)
        a.plot(r.device_x, r.device_y, **DEVICE_STYLE)
        a.plot(r.target_x, r.target_y, **TARGET_STYLE)
        what = ("outside " + format(r.max_dist_m, ".0f") + " m" if not r.inside else "inside")
        loss = (f", loss {100 * r.constrained_loss:.2f} %" if r.policy == "exact"
                and not r.inside else "")
        # equal scales by the data limits: every panel fills its cell (a thin triangle
        # made a narrow panel with its title wrapped onto five lines), markers inside
        a.margins(0.12)
        a.set_aspect("equal", adjustable="datalim")
        a.set(xlabel="x [m]", ylabel="y [m]",
              title=f"config {r.config} ({r.policy}): {what}, {r.settle}{loss}")
        a.title.set_fontsize(8)
        if j == 4:   # the markers' legend under the class table (over no trajectory)
            keep = ("trajectory", "BS-device-target triangle", "BS", "device", "target")
            hl = dict(zip(*a.get_legend_handles_labels()[::-1]))
            ax[3].legend([hl[k] for k in keep if k in hl], [k for k in keep if k in hl],
                         fontsize=7, loc="lower center", title="trajectory panels (below)",
                         title_fontsize=7)
    if n_bad == 0:
        ax[4].text(0.5, 0.5, "no counterexample", ha="center", transform=ax[4].transAxes)
    n_dqn = int((df.policy == "dqn").sum())
    cap = caption_for(params, N=1, K=params.n_subchannels, C=CYCLES,
                      configs=int(ex.config.nunique()), dqn_runs=n_dqn,
                      dqn_steps=spec.budget, tol=f"Delta={params.delta:g} m",
                      L=L.SETTLE_CYCLES, M=L.SETTLE_MAX_POINTS)
    if quick:
        cap = "QUICK (100 m cell, few configurations): " + cap
    save_figure(fig, out_dir, name, cap, df)
