"""Benchmark of one sense-and-send cycle: analytic ``cycle()`` vs the whole-protocol Monte Carlo.

1. The whole ``cycle()`` for the paper's size (N = 10, K = 2, T_s = T_t = 2), the
   ranking by the outage included, in this tree and in v0.1.0 (commit 2534bbf, beside it:
   :mod:`analysis.v010`), CPU time, one thread, alternating in two fresh worker processes;
   the ratio.  Then this tree's split into its parts: the per-cycle link state (one pass
   of the compiled kernel: positions, sensing, PU, PC, ranking score;
   :func:`u2dmarkov.model.link.cycle_state`) and the inner chain (``absorption``).
2. ``simulate_protocol`` throughput [runs/s] at N = 10 for both fading conventions and a
   few chunk sizes (the default is ``PROTOCOL_CHUNK``).
3. ``cycle()`` against a 1e5-run ``simulate_protocol`` of the same cycle, timed in
   alternating blocks in the same run so load changes hit both; their ratio, and the
   largest |z| of the Monte Carlo against ``cycle()`` as a sanity check.

Two seeded geometries: "start" (UAVs over their devices at h_start, one lattice step;
every P_ts is 1 to ~1e-12) and "wandered" (UAVs up to 12 lattice steps from their
devices, then one step; P_ts spread over (0.6, 1)).

Run: ``python3 -m analysis.bench_cycle [--repeats N] [--runs R]``.
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from u2dmarkov import Params, absorption, cycle, cycle_state
from u2dmarkov.markov.simulate import PROTOCOL_CHUNK, simulate_protocol
from u2dmarkov.model.topology import random_cycle
from analysis.timing import fmt_time, median_time, per_call, pinned
from analysis.v010 import ROOT, Worker, fmt_ratio, materialise, side_by_side

SEED = 20240611
def geometry(params, family, seed=SEED):
    """``(start, end, devices, targets)`` of the "start" or "wandered" (12 steps) family."""
    return random_cycle(params, np.random.default_rng(seed), 0 if family == "start" else 12)


#: The same seeded geometry in both trees (topology.random_cycle exists in v0.1.0).
SETUP = f"""
import numpy as np
import u2dmarkov as um
from u2dmarkov.model.topology import random_cycle
p = um.Params()
geo = {{f: random_cycle(p, np.random.default_rng({SEED}), 0 if f == "start" else 12)
       for f in ("start", "wandered")}}
"""


def versus_v010(repeats):
    """Print the whole-cycle table; return ``{family: (t_new, t_old, ratio)}``."""
    p = Params()
    out = {}
    print(f"## cycle() at N = {p.n_uavs}, K = {p.n_subchannels}, T_s = {p.t_sense}, "
          f"T_t = {p.t_trans}, ranking included: CPU time, one thread, median of {repeats} "
          f"alternating with v0.1.0\n")
    print("| geometry | this tree | v0.1.0 | ratio |")
    print("|---|---:|---:|---:|")
    with Worker(ROOT) as new, Worker(materialise()) as old:
        new.exec(SETUP)
        old.exec(SETUP)
        for family in ("start", "wandered"):
            t_new, t_old, r = side_by_side(new, old, f"um.cycle(*geo[{family!r}], p)",
                                           repeats=repeats, min_time=0.2)
            out[family] = (t_new, t_old, r)
            print(f"| {family} | {fmt_time(t_new)} | {fmt_time(t_old)} | {fmt_ratio(r)} |",
                  flush=True)
    print()
    return out


def split(repeats, whole):
    p = Params()
    print(f"## this tree's cycle() by part (CPU time, median of {repeats}; the v0.1.0 ratio "
          f"of the whole from the table above)\n")
    print("| geometry | cycle() | link state (kernel) | chain | kernel share | v0.1.0 ratio |")
    print("|---|---:|---:|---:|---:|---:|")
    for family in ("start", "wandered"):
        start, end, dev, tgt = geometry(p, family)
        st = cycle_state(start, end, dev, tgt, p)
        t_all = median_time(lambda: cycle(start, end, dev, tgt, p), repeats, min_time=0.05)
        t_link = median_time(lambda: cycle_state(start, end, dev, tgt, p), repeats,
                             min_time=0.05)
        t_chain = median_time(lambda: absorption(st.pu, st.pc, p.n_subchannels,
                                                 scores=st.score), repeats, min_time=0.05)
        print(f"| {family} | {fmt_time(t_all)} | {fmt_time(t_link)} | {fmt_time(t_chain)} | "
              f"{t_link / t_all:.0%} | {fmt_ratio(whole[family][2])} |")
    print()


def throughput(repeats, n_runs):
    p0 = Params()
    print(f"## simulate_protocol throughput at N = {p0.n_uavs}, K = {p0.n_subchannels} "
          f"(wandered geometry, {n_runs:,} runs, CPU, median of {repeats} alternating with "
          f"v0.1.0)\n")
    print("| fading | chunk | runs/s | v0.1.0 runs/s | ratio |")
    print("|---|---:|---:|---:|---:|")
    with Worker(ROOT) as new, Worker(materialise()) as old:
        for w in (new, old):
            w.exec(SETUP + "from u2dmarkov.markov.simulate import simulate_protocol\n")
        for fading in ("paper", "power"):
            setup = (f"q = p.replace(fading={fading!r}); "
                     f"g = random_cycle(q, np.random.default_rng({SEED}), 12)")
            new.exec(setup)
            old.exec(setup)
            for chunk in sorted({512, PROTOCOL_CHUNK, 8192}):
                stmt = (f"simulate_protocol(*g, q, {n_runs}, np.random.default_rng({SEED}), "
                        f"chunk={chunk})")
                t_new, t_old, r = side_by_side(new, old, stmt, repeats=repeats, min_time=0.0)
                mark = " (default)" if chunk == PROTOCOL_CHUNK else ""
                print(f"| {fading} | {chunk}{mark} | {n_runs / t_new:,.0f} | "
                      f"{n_runs / t_old:,.0f} | {fmt_ratio(r)} |", flush=True)
    print()


def ratio(repeats, whole, n_runs=100_000):
    p = Params()
    print(f"## cycle() vs a {n_runs:,}-run simulate_protocol of the same cycle "
          f"(median of {repeats}, alternating; v0.1.0's cycle() from the first table)\n")
    print("| geometry | cycle() | Monte Carlo | ratio | v0.1.0 ratio | "
          "max abs z (u2d, cellular, reward) |")
    print("|---|---:|---:|---:|---:|---:|")
    for family in ("start", "wandered"):
        geo = geometry(p, family)
        an_fn = lambda: cycle(*geo, p)  # noqa: E731
        def mc_fn(geo=geo):
            return simulate_protocol(*geo, p, n_runs, np.random.default_rng(SEED))

        an_fn(), mc_fn()
        an, mc = [], []
        for _ in range(repeats):
            an.append(per_call(an_fn))
            t0 = time.process_time()
            est = mc_fn()
            mc.append(time.process_time() - t0)
        res = an_fn()
        zmax = 0.0
        for f in ("u2d", "cellular", "reward"):
            q = getattr(res, f)
            sd = np.sqrt(q * (1 - q) / n_runs)
            ok = sd > 0
            if ok.any():
                zmax = max(zmax, float(np.abs((getattr(est, f) - q)[ok] / sd[ok]).max()))
        a, m = statistics.median(an), statistics.median(mc)
        print(f"| {family} | {fmt_time(a)} | {fmt_time(m)} | {m / a:,.0f}x | "
              f"{m / whole[family][1]:,.0f}x | {zmax:.2f} |")
    print()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7, help="timing repeats (median)")
    ap.add_argument("--runs", type=int, default=50_000,
                    help="runs per simulate_protocol call in the throughput table")
    args = ap.parse_args(argv)
    whole = versus_v010(args.repeats)
    with pinned():
        split(args.repeats, whole)
    throughput(args.repeats, args.runs)
    with pinned():
        ratio(args.repeats, whole)


if __name__ == "__main__":
    main()
