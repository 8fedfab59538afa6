"""Benchmark of the inner Markov chain: recursion vs explicit matrices vs Monte Carlo vs v0.1.0.

CPU time, threads pinned to one.

1. The paper's size (N = 10, K = 2, T_t = 2): ``absorption(..., algorithm="recursion")``
   (the public call, validation included) against a 1e5-run ``simulate_chain`` of the
   same chain, timed in alternating blocks in the same run so load changes hit both;
   prints both medians and their ratio.
2. N = 1000, K = 4, T_t = 4, exactly.
3. A Markdown table of (N, K, T_t) against the median time of the recursion, of v0.1.0's
   recursion (commit 2534bbf beside this tree, :mod:`analysis.v010`; alternating in two
   fresh worker processes) and of the matrix algorithm, the matrix algorithm's CSR
   storage (``matrix_nbytes``, all frames) and the largest |recursion - matrix| where both
   run.  The matrix algorithm is skipped ("--") above ``--matrix-mib`` MiB (default 150)
   to keep the run short, and refused by the library itself above ``MATRIX_MAX_BYTES``.
4. What the work budget costs: the time until the recursion refuses a chain that would
   run away (T_t = 15, N = 20, K = 2; v0.1.0 ran 9 s and 660 MB), and a transmission
   part of 2 000 frames (v0.1.0: RecursionError).

Inputs are random at a fixed seed: per frame and UAV ``P_ts ~ U(0, 1)`` split into
``PU = P_ts a``, ``PC = P_ts (1 - a)``, ``a ~ U(0, 1)``.

Run: ``python3 -m analysis.bench_chain [--repeats N] [--matrix-mib M]``.
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from u2dmarkov.markov.inner import CHAIN_MAX_WORK, absorption
from u2dmarkov.markov.matrix import MATRIX_MAX_BYTES, MATRIX_MAX_UAVS, matrix_nbytes
from u2dmarkov.markov.simulate import simulate_chain
from analysis.timing import fmt_time, median_time, per_call, pinned
from analysis.v010 import ROOT, Worker, fmt_ratio, materialise, side_by_side

SEED = 20240611
TABLE_CASES = [(3, 1, 2), (10, 2, 2), (10, 2, 4), (10, 4, 4), (12, 2, 2), (12, 3, 3),
               (14, 2, 2), (16, 2, 2), (100, 2, 2), (100, 4, 4), (1000, 2, 2),
               (1000, 4, 4), (10000, 4, 4), (100000, 2, 2)]


def _inputs(n, t, seed=SEED):
    rng = np.random.default_rng(seed)
    p = rng.random((t, n))
    a = rng.random((t, n))
    return p * a, p * (1.0 - a)


def _fmt_bytes(b):
    for unit, f in (("GiB", 2 ** 30), ("MiB", 2 ** 20), ("KiB", 2 ** 10)):
        if b >= f:
            return f"{b / f:.3g} {unit}"
    return f"{b} B"


def paper_size(repeats, n_runs=100_000):
    n, k, t = 10, 2, 2
    pu, pc = _inputs(n, t)
    rec_fn = lambda: absorption(pu, pc, k)  # noqa: E731
    mc_fn = lambda: simulate_chain(pu, pc, k, n_runs, np.random.default_rng(SEED))  # noqa: E731
    rec_fn(), mc_fn()
    rec, mc = [], []
    for _ in range(repeats):  # alternate, so that load changes hit both alike
        rec.append(per_call(rec_fn))
        t0 = time.process_time()
        mc_fn()
        mc.append(time.process_time() - t0)
    r, m = statistics.median(rec), statistics.median(mc)
    est, exact = mc_fn(), rec_fn()
    z = np.abs(est.u2d - exact.u2d) / np.maximum(est.u2d_se, 1e-300)
    print(f"## Paper size: N = {n}, K = {k}, T_t = {t} (median of {repeats})\n")
    print(f"- recursion (`absorption`, validation included): {fmt_time(r)}")
    print(f"- Monte Carlo (`simulate_chain`, {n_runs:,} runs): {fmt_time(m)}")
    print(f"- ratio Monte Carlo / recursion: {m / r:,.0f}x")
    print(f"- Monte Carlo vs exact, max |z| of u2d over UAVs: {z[np.isfinite(z)].max():.2f}\n")


def large(repeats):
    n, k, t = 1000, 4, 4
    pu, pc = _inputs(n, t)
    s = median_time(lambda: absorption(pu, pc, k), repeats, min_time=0.1)
    r = absorption(pu, pc, k)
    print(f"## N = {n}, K = {k}, T_t = {t}, exact recursion\n")
    print(f"- {fmt_time(s)} per call (median of {repeats}); "
          f"{np.count_nonzero(r.success)} UAVs can be served, "
          f"sum of success probabilities {r.success.sum():.6f}\n")


_INPUTS = f"""
import numpy as np
from u2dmarkov.markov.inner import absorption
def inputs(n, t, seed={SEED}):
    rng = np.random.default_rng(seed)
    p = rng.random((t, n))
    a = rng.random((t, n))
    return p * a, p * (1.0 - a)
"""


def table(repeats, matrix_mib):
    print(f"## Time against size (CPU, median of {repeats}; v0.1.0 alternating; matrix "
          f"skipped above {matrix_mib} MiB, refused by the library above "
          f"{_fmt_bytes(MATRIX_MAX_BYTES)} or N > {MATRIX_MAX_UAVS})\n")
    print("| N | K | T_t | recursion | v0.1.0 recursion | ratio | matrix | matrix CSR bytes "
          "| max abs diff |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    with Worker(ROOT) as new, Worker(materialise()) as old:
        new.exec(_INPUTS)
        old.exec(_INPUTS)
        for n, k, t in TABLE_CASES:
            pu, pc = _inputs(n, t)
            setup = f"pu, pc = inputs({n}, {t})"
            new.exec(setup)
            old.exec(setup)
            rec, rec_old, ratio = side_by_side(new, old, f"absorption(pu, pc, {k})",
                                               repeats=repeats, min_time=0.05)
            mat = diff = None
            nbytes = matrix_nbytes(n, k, t) if n <= MATRIX_MAX_UAVS else None
            if nbytes is None:
                mem = f"refused (N > {MATRIX_MAX_UAVS})"
            elif nbytes > MATRIX_MAX_BYTES:
                mem = f"{_fmt_bytes(nbytes)} (refused)"
            else:
                mem = _fmt_bytes(nbytes)
                if nbytes <= matrix_mib * 2 ** 20:
                    with pinned():
                        mat = median_time(lambda: absorption(pu, pc, k, algorithm="matrix"),
                                          max(1, repeats // 3) if nbytes > 2 ** 24 else repeats)
                    a, b = absorption(pu, pc, k), absorption(pu, pc, k, algorithm="matrix")
                    diff = max(np.abs(getattr(a, f) - getattr(b, f)).max()
                               for f in ("u2d", "cellular", "failed"))
            print(f"| {n} | {k} | {t} | {fmt_time(rec)} | {fmt_time(rec_old)} | "
                  f"{fmt_ratio(ratio)} | {fmt_time(mat)} | {mem} | "
                  f"{'--' if diff is None else f'{diff:.1e}'} |", flush=True)
    print()


def budget():
    print(f"## The work budget (CHAIN_MAX_WORK = {CHAIN_MAX_WORK:,} branches)\n")
    pu, pc = _inputs(20, 15)
    t0 = time.process_time()
    try:
        absorption(pu, pc, 2)
        print("- T_t = 15, N = 20, K = 2: computed (unexpected)")
    except ValueError:
        print(f"- T_t = 15, N = 20, K = 2: refused after {fmt_time(time.process_time() - t0)} "
              f"CPU (v0.1.0: 9 s and 660 MB, then an answer; larger never ended)")
    pu, pc = _inputs(3, 2000)
    t0 = time.process_time()
    absorption(pu * 0.01, pc * 0.01, 1)
    print(f"- T_t = 2000, N = 3, K = 1: {fmt_time(time.process_time() - t0)} "
          f"(v0.1.0: RecursionError)\n")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7, help="timing repeats (median)")
    ap.add_argument("--matrix-mib", type=float, default=150.0,
                    help="skip the matrix method above this many MiB of CSR storage")
    args = ap.parse_args(argv)
    with pinned():
        paper_size(args.repeats)
        large(args.repeats)
    table(args.repeats, args.matrix_mib)
    with pinned():
        budget()


if __name__ == "__main__":
    main()
