"""Benchmark of the lattice environment and of the exact single-UAV optimum, against v0.1.0.

CPU time, threads pinned to one, this tree and v0.1.0 (commit 2534bbf, beside it:
:mod:`analysis.v010`) in two fresh worker processes, alternating repeat by repeat:

1. ``env.precompute(0)``: one UAV's per-move tables at the paper's size (N = 10, 6 315
   lattice points, 142 727 moves, 285 454 transmission-frame positions of which 142 727
   are distinct), on fresh envs (built beforehand, not timed); the ratio.
2. Env steps at N = 10, K = 2, C = 30 under a uniformly random policy, fixed seeds:
   *cold* (the first episode on a fresh env: every move new, the tables filled per step),
   *warm* (the episode replayed with the joint memo cleared: the inner chain runs each
   step), *memo* (replayed again: what a greedy evaluation costs); medians per step.
3. This tree only: value iteration for one UAV (others hovering): its reward table (the
   focal-UAV chain kernel over all its moves) and the sweeps.

Run: ``python3 -m analysis.bench_env [--repeats R] [--no-vi]``.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from analysis.timing import fmt_time, pinned
from analysis.v010 import ROOT, Worker, fmt_ratio, materialise, side_by_side

SEED = 0

SETUP = f"""
import statistics, time
import numpy as np
import u2dmarkov as um
from u2dmarkov.game.env import LatticeEnv
p = um.Params()
fresh = [LatticeEnv.random(p, seed={SEED}) for _ in range(12)]


def episode(env, acts=None, rng=None):
    obs, infos = env.reset()
    times, taken = [], []
    while env.agents:
        a = acts[len(taken)] if acts is not None else {{
            k: int(rng.choice(np.flatnonzero(infos[k]["action_mask"]))) for k in env.agents}}
        t0 = time.process_time()
        obs, _, _, _, infos = env.step(a)
        times.append(time.process_time() - t0)
        taken.append(a)
    return times, taken


def steps():
    env = LatticeEnv.random(p, seed={SEED})
    cold, acts = episode(env, rng=np.random.default_rng({SEED}))
    env._joint.clear()
    warm, _ = episode(env, acts)
    memo, _ = episode(env, acts)
    return [statistics.median(x) for x in (cold, warm, memo)]
"""


def precompute(repeats):
    with Worker(ROOT) as new, Worker(materialise()) as old:
        new.exec(SETUP)
        old.exec(SETUP)
        pre = side_by_side(new, old, "fresh.pop().precompute(0)", repeats=repeats,
                           min_time=0.0)
        step = [new.eval("steps()"), old.eval("steps()")]
        for _ in range(repeats - 1):              # alternate, keep the per-kind medians
            step.append(new.eval("steps()"))
            step.append(old.eval("steps()"))
    med = [np.median(np.array(step[j::2]), axis=0) for j in (0, 1)]
    return pre, med


def bench_vi():
    """Seconds to build one UAV's reward table (tables filled first) and to run VI."""
    import u2dmarkov as um
    from u2dmarkov.game.optimum import reward_table, solve_uav
    from u2dmarkov.game.env import LatticeEnv

    env = LatticeEnv.random(um.Params(), seed=SEED)
    env.precompute(0)
    idx = np.array([lat.start_index for lat in env.lattices])
    t0 = time.process_time()
    reward_table(env, 0, idx, idx)
    t1 = time.process_time()
    opt = solve_uav(env, 0)
    t2 = time.process_time()
    return {"points": env.lattice(0).n_points, "table": t1 - t0, "solve": t2 - t1,
            "iterations": opt.iterations, "utility": opt.utility}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-vi", action="store_true")
    args = ap.parse_args(argv)
    (t_new, t_old, ratio), (s_new, s_old) = precompute(args.repeats)
    print(f"## env at N = 10, K = 2, C = 30: CPU time, one thread, median of "
          f"{args.repeats} alternating with v0.1.0\n")
    print("| what | this tree | v0.1.0 | ratio |")
    print("|---|---:|---:|---:|")
    print(f"| precompute, one UAV (142 727 moves) | {fmt_time(t_new)} | {fmt_time(t_old)} | "
          f"{fmt_ratio(ratio)} |")
    for j, kind in enumerate(("cold step (tables filled)", "warm step (chain runs)",
                              "memo step (joint memo hit)")):
        print(f"| {kind}, median | {fmt_time(s_new[j])} | {fmt_time(s_old[j])} | "
              f"{fmt_ratio(s_old[j] / s_new[j])} |")
    if not args.no_vi:
        with pinned():
            v = bench_vi()
        print(f"\nvalue iteration, one UAV of N = 10 ({v['points']} lattice points), "
              f"tables filled: reward table {fmt_time(v['table'])}, "
              f"{v['iterations']} sweeps + rollout {fmt_time(v['solve'])} "
              f"(utility {v['utility']:.4f})")


if __name__ == "__main__":
    main()
