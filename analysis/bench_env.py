"""Benchmark of the lattice environment and of the exact single-UAV optimum.

1. Env step time at the paper's size (N = 10, K = 2, C = 30), a uniformly random policy
   over the available moves, fixed seeds:
   - *cold*: the first episode on a fresh env (every move new: the per-move tables are
     filled, one ``mode_probabilities`` call per step);
   - *warm*: the same episode replayed (every step a hit of the per-move tables; the joint
     memo is cleared so the inner chain runs each step);
   - *memo*: replayed again with the joint memo (what a greedy evaluation costs);
   - *amortised*: ``--episodes`` random episodes from the start on a fresh env, the
     average step time over all of them, with the cache hit rate.
2. Value iteration for one UAV (others hovering): time to fill its move tables
   (``env.precompute``), to build the reward table (vectorised focal chain) and to iterate.

Prints medians of per-step times (the machine is shared; medians and ratios are what to read).
Run: ``python3 -m analysis.bench_env [--episodes E] [--no-vi]``.
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from u2dmarkov import Params
from u2dmarkov.baselines import reward_table, solve_uav
from u2dmarkov.env import LatticeEnv

SEED = 0


def _episode(env, actions_list=None, rng=None):
    """Play one episode; return per-step times [s] and the actions taken."""
    obs, infos = env.reset()
    times, taken, c = [], [], 0
    while env.agents:
        if actions_list is None:
            acts = {a: int(rng.choice(np.flatnonzero(infos[a]["action_mask"])))
                    for a in env.agents}
        else:
            acts = actions_list[c]
        t0 = time.perf_counter()
        obs, _, _, _, infos = env.step(acts)
        times.append(time.perf_counter() - t0)
        taken.append(acts)
        c += 1
    return times, taken


def bench_steps(n_episodes=50, params=None):
    """Step timings (see the module docstring); returns a dict of seconds and rates."""
    p = Params() if params is None else params
    env = LatticeEnv.random(p, seed=SEED)
    rng = np.random.default_rng(SEED)
    cold, acts = _episode(env, rng=rng)
    env._joint.clear()
    warm, _ = _episode(env, acts)
    memo, _ = _episode(env, acts)
    fresh = LatticeEnv.random(p, seed=SEED)
    rng = np.random.default_rng(SEED + 1)
    total, steps = 0.0, 0
    for _ in range(n_episodes):
        t, _ = _episode(fresh, rng=rng)
        total += sum(t)
        steps += len(t)
    info = fresh.cache_info()
    return {"cold": statistics.median(cold), "cold_mean": statistics.fmean(cold),
            "warm": statistics.median(warm), "memo": statistics.median(memo),
            "amortised": total / steps, "episodes": n_episodes,
            "move_hit_rate": info["move_hit_rate"], "joint_hit_rate": info["joint_hit_rate"]}


def bench_vi(params=None):
    """Seconds to precompute one UAV's move tables, build its reward table, and run VI."""
    p = Params() if params is None else params
    env = LatticeEnv.random(p, seed=SEED)
    t0 = time.perf_counter()
    n = env.precompute(0)
    t1 = time.perf_counter()
    idx = np.array([lat.start_index for lat in env.lattices])
    reward_table(env, 0, idx, idx)
    t2 = time.perf_counter()
    opt = solve_uav(env, 0)
    t3 = time.perf_counter()
    return {"points": env.lattice(0).n_points, "entries": n, "precompute": t1 - t0,
            "table": t2 - t1, "solve": t3 - t2, "iterations": opt.iterations,
            "utility": opt.utility}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--no-vi", action="store_true")
    args = ap.parse_args(argv)
    s = bench_steps(args.episodes)
    print("env step, N = 10, K = 2, C = 30, random policy (median per step):")
    print(f"  cold (first episode, tables filled)  {s['cold'] * 1e3:8.2f} ms "
          f"(mean {s['cold_mean'] * 1e3:.2f} ms)")
    print(f"  warm (tables hit, chain runs)        {s['warm'] * 1e3:8.3f} ms")
    print(f"  memo (same joint move again)         {s['memo'] * 1e3:8.3f} ms")
    print(f"  amortised over {s['episodes']} random episodes     {s['amortised'] * 1e3:8.3f} ms "
          f"(per-move hit rate {s['move_hit_rate']:.1%}, joint {s['joint_hit_rate']:.1%})")
    if not args.no_vi:
        v = bench_vi()
        print(f"value iteration, one UAV of N = 10 ({v['points']} lattice points, "
              f"{v['entries']} moves):")
        print(f"  fill its move tables (precompute)    {v['precompute']:8.2f} s")
        print(f"  reward table (vectorised chain)      {v['table']:8.3f} s")
        print(f"  solve (VI, {v['iterations']} sweeps, + rollout)    {v['solve']:8.3f} s "
              f"(utility {v['utility']:.4f})")
    return s


if __name__ == "__main__":
    main()
