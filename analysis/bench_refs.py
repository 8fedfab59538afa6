"""Benchmark of the exact multi-UAV references at the paper's size (Table III: N = 10, a
500 m cell, C = 30 cycles), one topology (seed 0).

1. Against the base commit ``d9c77b6`` (the exact optimum before these references,
   extracted beside the tree like v0.1.0 in :mod:`analysis.v010`), CPU time, one thread,
   two fresh worker processes alternating repeat by repeat, K = 2, move tables filled
   beforehand (not timed):

   * one reward table of UAV 0 with the others hovering (``optimum.reward_table``);
   * the exploitability of the fly-to-target joint policy: there ``N`` calls of
     ``solve_uav(env, i, others=trajectory, horizon=C)`` (the definition), here
     ``equilibrium.exploitability(env, trajectory)``, which also recomputes each best
     response's utility with the env's chain; both values printed.

2. This tree, K = 1..5: ``env.precompute()``; the exploitability of five joint policies
   (hover, fly-to-target, three trajectories of uniformly random moves, seeded): the
   median CPU time per policy; the coordinate ascent on the team total from fly-to-target
   (the lower reference), the upper bound with the ascent's total as its step target, and
   iterated best response (at most ``--ibr-rounds`` rounds, from hovering): CPU seconds
   and their values.

Run: ``python3 -m analysis.bench_refs [--repeats R] [--ibr-rounds M] [--no-base]``.
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from analysis.timing import fmt_time, pinned
from analysis.v010 import ROOT, Worker, fmt_ratio, materialise, side_by_side

#: The commit whose exact optimum the references replace (the worktree's base).
BASE_COMMIT = "d9c77b6"
SEED = 0
N_RANDOM_POLICIES = 3

SETUP = f"""
import numpy as np
import u2dmarkov as um
from u2dmarkov.game.env import LatticeEnv
from u2dmarkov.game.optimum import reward_table, solve_uav
from u2dmarkov.game.policies import evaluate, to_target_policy
env = LatticeEnv.random(um.Params(n_subchannels=2), seed={SEED})
env.precompute()
idx = np.array([lat.start_index for lat in env.lattices])
traj = evaluate(env, to_target_policy(env)).trajectory


def old_exploitability():
    u = evaluate(env, to_target_policy(env)).utilities
    return float(sum(solve_uav(env, i, traj, horizon=env.max_cycles).utility - u[i]
                     for i in range(env.n_uavs)))
"""


def versus_base(repeats):
    print(f"## against the base commit {BASE_COMMIT}: N = 10, K = 2, C = 30, CPU time, one "
          f"thread, median of {repeats} alternating\n")
    print("| what | this tree | base | ratio |")
    print("|---|---:|---:|---:|")
    with Worker(ROOT) as new, Worker(materialise(BASE_COMMIT, ROOT / "build" / "refs_base")) \
            as old:
        new.exec(SETUP)
        old.exec(SETUP)
        new.exec("from u2dmarkov.game.equilibrium import exploitability")
        t_new, t_old, r = side_by_side(new, old, "reward_table(env, 0, idx, idx)",
                                       repeats=repeats, min_time=0.3)
        print(f"| reward table, UAV 0, others hovering | {fmt_time(t_new)} | "
              f"{fmt_time(t_old)} | {fmt_ratio(r)} |", flush=True)
        t_new, t_old, r = side_by_side(new, old, "exploitability(env, traj)",
                                       "old_exploitability()", repeats=repeats, min_time=0.0)
        v_new = new.eval("exploitability(env, traj).exploitability")
        v_old = old.eval("old_exploitability()")
        print(f"| exploitability of fly-to-target (10 best responses) | {fmt_time(t_new)} | "
              f"{fmt_time(t_old)} | {fmt_ratio(r)} |")
    print(f"\nexploitability: this tree {v_new:.12f}, base {v_old:.12f} "
          f"(difference {abs(v_new - v_old):.1e})\n", flush=True)


def cpu(fn):
    t0 = time.process_time()
    out = fn()
    return out, time.process_time() - t0


def sweep(repeats, ibr_rounds):
    import u2dmarkov as um
    from u2dmarkov.game.env import LatticeEnv
    from u2dmarkov.game.equilibrium import (cooperative_ascent, cooperative_upper_bound,
                                       exploitability, iterated_best_response)
    from u2dmarkov.game.policies import evaluate, hover_policy, to_target_policy

    print(f"## this tree, N = 10, C = 30, topology {SEED}: CPU seconds, one thread "
          f"(exploitability: median over {2 + N_RANDOM_POLICIES} joint policies x "
          f"{repeats} repeats)\n")
    print("| K | precompute | exploitability / policy | ascent | upper bound | IBR | "
          "to-target | E(hover) | E(to-target) | lower (ascent) | upper | gap | alone | "
          "K T_t sum rho^c | IBR total (rounds, end) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    for k in range(1, 6):
        env = LatticeEnv.random(um.Params(n_subchannels=k), seed=SEED)
        _, t_pre = cpu(env.precompute)
        hover = evaluate(env, hover_policy(env))
        target = evaluate(env, to_target_policy(env))
        rng = np.random.default_rng(SEED)
        pols = [hover.trajectory, target.trajectory] + [
            evaluate(env, _random_policy(rng)).trajectory for _ in range(N_RANDOM_POLICIES)]
        times, values = [], []
        for _ in range(repeats):
            for tr in pols:
                ex, t = cpu(lambda tr=tr: exploitability(env, tr))
                times.append(t)
                values.append(ex.exploitability)
        low, t_asc = cpu(lambda: cooperative_ascent(env, init=target))
        up, t_ub = cpu(lambda: cooperative_upper_bound(env, lower=low.total_utility))
        ibr, t_ibr = cpu(lambda: iterated_best_response(env, max_rounds=ibr_rounds))
        end = ("converged" if ibr.converged else
               f"cycle of {ibr.cycle_period} from round {ibr.cycle_start}"
               if ibr.cycle_period else "round limit")
        gap = (up.upper_bound - low.total_utility) / up.upper_bound
        print(f"| {k} | {t_pre:.2f} | {statistics.median(times):.2f} | {t_asc:.1f} | "
              f"{t_ub:.1f} | {t_ibr:.1f} | {target.total_utility:.2f} | {values[0]:.2f} | "
              f"{values[1]:.2f} | {low.total_utility:.2f} | {up.upper_bound:.2f} | "
              f"{100 * gap:.1f} % | {up.alone_bound:.2f} | {up.service_bound:.2f} | "
              f"{ibr.total_utility:.2f} ({ibr.rounds}, {end}) |", flush=True)


def _random_policy(rng):
    """Uniformly random available moves, drawn from ``rng``."""
    def policy(obs, infos):
        return {a: int(rng.choice(np.flatnonzero(infos[a]["action_mask"]))) for a in obs}
    return policy


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--ibr-rounds", type=int, default=20)
    ap.add_argument("--no-base", action="store_true", help="skip the comparison with the base")
    args = ap.parse_args(argv)
    if not args.no_base:
        versus_base(args.repeats)
    with pinned():
        sweep(args.repeats, args.ibr_rounds)


if __name__ == "__main__":
    main()
