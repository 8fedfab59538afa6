"""Benchmark of the sweep runner: runs per hour on this machine's cores.

The representative spec of issue 10: N = 10, K = 2, the DQN (Z = 3) for 100 episodes of
C = 30 cycles (budget 3 000 environment steps), ``--runs`` seeds on one topology, on a pool
of ``--workers`` processes (each run pins BLAS to one thread), once without and once with
the exploitability (10 exact 30-cycle best responses per run).  Each pass starts cold: its
workers fill the topology's move tables once (``env.precompute``, ~4 s at N = 10) and
then serve every run of it from them.

Printed per pass: wall time, runs per hour, and per run the medians of the training time
and of the whole run (training + greedy evaluation + exploitability), wall seconds inside
the workers, and its CPU time, from which ``workers * 3600 / CPU seconds`` estimates the
runs per hour of unshared cores (the machine is shared: wall times include other jobs).

Run: ``python3 -m analysis.bench_sweep [--runs R] [--workers W] [--episodes E]``.
"""
from __future__ import annotations

import argparse
import concurrent.futures as cf
import multiprocessing
import tempfile
import time

SPEC = {"algos": ["dqn"], "topology_seeds": [0], "max_cycles": 30, "hidden": 3,
        "params": {"n_uavs": 10, "n_subchannels": 2}}


def one_pass(runs, workers, episodes, exploitability):
    from u2dmarkov.runs.execute import run_sweep
    from u2dmarkov.runs.folder import read_runs

    spec = {**SPEC, "seeds": runs, "episodes": episodes, "exploitability": exploitability}
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        with cf.ProcessPoolExecutor(workers,
                                    mp_context=multiprocessing.get_context("spawn")) as ex:
            report = run_sweep(spec, out, ex)
        wall = time.perf_counter() - t0
        rows = read_runs(out)
    assert report.done == runs
    return wall, rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=4)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--episodes", type=int, default=100)
    a = ap.parse_args(argv)
    print(f"sweep throughput: N = 10, K = 2, DQN Z = 3, {a.episodes} episodes x 30 cycles, "
          f"{a.runs} runs on {a.workers} worker processes (BLAS 1 thread each)")
    for expl in (False, True):
        wall, rows = one_pass(a.runs, a.workers, a.episodes, expl)
        print(f"  exploitability {'on ' if expl else 'off'}: {wall:.0f} s wall, "
              f"{3600 * a.runs / wall:.0f} runs/hour; per run (median) training "
              f"{rows.train_seconds.median():.1f} s, whole run {rows.seconds.median():.1f} s "
              f"(range {rows.seconds.min():.1f}-{rows.seconds.max():.1f} s), CPU "
              f"{rows.cpu_seconds.median():.1f} s: {3600 * a.workers / rows.cpu_seconds.median():.0f}"
              f" runs/hour on {a.workers} unshared cores")


if __name__ == "__main__":
    main()
