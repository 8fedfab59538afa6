"""Benchmark of the inner Markov chain: memoised recursion vs explicit matrices vs Monte Carlo.

1. The paper's size (N = 10, K = 2, T_t = 2): ``absorption(..., method="recursion")``
   (the public call, validation included) against a 1e5-run ``simulate_chain`` of the
   same chain, timed in alternating blocks in the same run so load changes hit both;
   prints both medians and their ratio.
2. N = 1000, K = 4, T_t = 4, exactly.
3. A Markdown table of (N, K, T_t) against the median time of the recursion and of the
   matrix method, the matrix method's CSR storage (``matrix_nbytes``, all frames) and the
   largest |recursion - matrix| where both run.  The matrix method is skipped ("--") above
   ``--matrix-mib`` MiB (default 150) to keep the run short, and refused by the library
   itself above ``MATRIX_MAX_BYTES``.

Inputs are random at a fixed seed: per frame and UAV ``P_ts ~ U(0, 1)`` split into
``PU = P_ts a``, ``PC = P_ts (1 - a)``, ``a ~ U(0, 1)``.

Run: ``python3 analysis/bench_chain.py [--repeats N] [--matrix-mib M]``.
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from u2dmarkov.chain import MATRIX_MAX_BYTES, MATRIX_MAX_UAVS, absorption, matrix_nbytes
from u2dmarkov.simulate import simulate_chain
from analysis.timing import fmt_time, median_time, per_call  # noqa: F401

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
        t0 = time.perf_counter()
        mc_fn()
        mc.append(time.perf_counter() - t0)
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


def table(repeats, matrix_mib):
    print(f"## Time against size (median of {repeats}; matrix skipped above "
          f"{matrix_mib} MiB, refused by the library above "
          f"{_fmt_bytes(MATRIX_MAX_BYTES)} or N > {MATRIX_MAX_UAVS})\n")
    print("| N | K | T_t | recursion | matrix | matrix CSR bytes | max abs diff |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for n, k, t in TABLE_CASES:
        pu, pc = _inputs(n, t)
        rec = median_time(lambda: absorption(pu, pc, k), repeats)
        mat = diff = None
        nbytes = matrix_nbytes(n, k, t) if n <= MATRIX_MAX_UAVS else None
        if nbytes is None:
            mem = f"refused (N > {MATRIX_MAX_UAVS})"
        elif nbytes > MATRIX_MAX_BYTES:
            mem = f"{_fmt_bytes(nbytes)} (refused)"
        else:
            mem = _fmt_bytes(nbytes)
            if nbytes <= matrix_mib * 2 ** 20:
                mat = median_time(lambda: absorption(pu, pc, k, method="matrix"),
                                   max(1, repeats // 3) if nbytes > 2 ** 24 else repeats)
                a, b = absorption(pu, pc, k), absorption(pu, pc, k, method="matrix")
                diff = max(np.abs(getattr(a, f) - getattr(b, f)).max()
                           for f in ("u2d", "cellular", "failed"))
        print(f"| {n} | {k} | {t} | {fmt_time(rec)} | {fmt_time(mat)} | {mem} | "
              f"{'--' if diff is None else f'{diff:.1e}'} |")
    print()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7, help="timing repeats (median)")
    ap.add_argument("--matrix-mib", type=float, default=150.0,
                    help="skip the matrix method above this many MiB of CSR storage")
    args = ap.parse_args(argv)
    paper_size(args.repeats)
    large(args.repeats)
    table(args.repeats, args.matrix_mib)


if __name__ == "__main__":
    main()
