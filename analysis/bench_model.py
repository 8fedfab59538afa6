"""Benchmark: mode selection (``mode_probabilities``) against v0.1.0 and against adaptive quad.

Measured in one run, on the same random in-cell geometry, threads pinned to one:

1. CPU time per call of ``mode_probabilities`` for small batches (1, 10, 20, 100 points:
   what the env's cold step and ``u2dmarkov train`` without a precompute send) and large
   ones (2 500 - 160 000 points), exact method, in this tree and in v0.1.0 (commit
   2534bbf, materialised beside it by :mod:`analysis.v010`), alternating repeat by repeat
   in two fresh worker processes; points/s of each and the ratio.  The per-point cost at
   160 000 points over that at 2 500 shows that the cost is flat in the batch size.
2. The max error against the adaptive reference ``reference.mode_probabilities_quad``
   (scipy ``quad`` over the rate axis with the paper's densities) on a sample, K = 0, 15,
   40 dB, both conventions and both methods, and the cost of that reference per point.
3. ``--cold``: the first-call cost of the compiled kernel in a fresh process with an
   empty numba cache (a clean clone, a CI run) and with the cache it wrote.

Run: ``python3 -m analysis.bench_model [--repeats 5] [--sample 24] [--cold]``.
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from analysis.timing import compile_seconds, fmt_time, pinned
from analysis.v010 import ROOT, Worker, fmt_ratio, materialise, side_by_side

SIZES = (1, 10, 20, 100, 2_500, 20_000, 160_000)
SEED = 0

#: Both trees draw the geometry with the same plain NumPy code (no library call).
SETUP = f'''
import numpy as np
import u2dmarkov as um
from u2dmarkov.model.transmission import mode_probabilities
rng = np.random.default_rng({SEED})
n = {max(SIZES)}
r = 500.0 * np.sqrt(rng.random((2, n)))
th = 2 * np.pi * rng.random((2, n))
uav = np.column_stack([r[0] * np.cos(th[0]), r[0] * np.sin(th[0]), rng.uniform(50, 150, n)])
dev = np.column_stack([r[1] * np.cos(th[1]), r[1] * np.sin(th[1]), np.zeros(n)])
p = um.Params()
'''


def random_points(n, params, rng):
    """UAVs uniform in the disc at heights in [h_min, h_max]; devices uniform in the disc."""
    r = params.cell_radius * np.sqrt(rng.random((2, n)))
    th = 2 * np.pi * rng.random((2, n))
    uav = np.column_stack([r[0] * np.cos(th[0]), r[0] * np.sin(th[0]),
                           rng.uniform(params.h_min, params.h_max, n)])
    dev = np.column_stack([r[1] * np.cos(th[1]), r[1] * np.sin(th[1]), np.zeros(n)])
    return uav, dev


def throughput(repeats=5):
    """Rows ``(points, t_new, t_old, ratio)`` of CPU seconds per call, side by side."""
    rows = []
    with Worker(ROOT) as new, Worker(materialise()) as old:
        new.exec(SETUP)
        old.exec(SETUP)
        for n in SIZES:
            stmt = f"mode_probabilities(uav[:{n}], dev[:{n}], p)"
            min_time = 0.05 if n <= 2_500 else 0.0
            reps = repeats if n < 160_000 else max(2, repeats // 2)
            rows.append((n, *side_by_side(new, old, stmt, repeats=reps, min_time=min_time)))
    return rows


def accuracy(sample=24, seed=SEED):
    """Rows per (fading, K): max |error| of this tree and of v0.1.0 against adaptive quad,
    and quad's CPU seconds per point."""
    import u2dmarkov as um
    from u2dmarkov.model.reference import mode_probabilities_quad

    out = []
    with Worker(materialise()) as old:
        old.exec("import numpy as np\nimport u2dmarkov as um")
        for fading in ("paper", "power"):
            for k_db in (0.0, 15.0, 40.0):
                p = um.Params(fading=fading, rice_k_db=k_db)
                uav, dev = random_points(sample, p, np.random.default_rng(seed + int(k_db)))
                err, err_old, t_ref = 0.0, 0.0, []
                for method in ("exact", "paper"):
                    fast = np.array(um.mode_probabilities(uav, dev, p, method)).T
                    slow = np.array(old.eval(
                        f"np.array(um.mode_probabilities(np.array({uav.tolist()}), "
                        f"np.array({dev.tolist()}), um.Params(fading={fading!r}, "
                        f"rice_k_db={k_db}), {method!r})).T.tolist()"))
                    for j in range(sample):
                        t0 = time.process_time()
                        ref = mode_probabilities_quad(uav[j], dev[j], p, method)
                        t_ref.append(time.process_time() - t0)
                        err = max(err, float(np.max(np.abs(fast[j] - ref))))
                        err_old = max(err_old, float(np.max(np.abs(slow[j] - ref))))
                out.append((fading, k_db, err, err_old, statistics.median(t_ref)))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--sample", type=int, default=24, help="points per case against quad")
    ap.add_argument("--cold", action="store_true", help="also measure the first-call cost")
    args = ap.parse_args(argv)
    print(f"## mode_probabilities (exact), Params(), random in-cell points, CPU time, one "
          f"thread, median of {args.repeats} alternating with v0.1.0\n")
    print("| points | this tree | v0.1.0 | this tree [pts/s] | v0.1.0 [pts/s] | ratio |")
    print("|---:|---:|---:|---:|---:|---:|")
    rows = throughput(args.repeats)
    for n, t_new, t_old, ratio in rows:
        print(f"| {n:,} | {fmt_time(t_new)} | {fmt_time(t_old)} | {n / t_new:,.0f} | "
              f"{n / t_old:,.0f} | {fmt_ratio(ratio)} |", flush=True)
    per_pt = {n: t / n for n, t, _, _ in rows}
    print(f"\nper-point cost at 160,000 over that at 2,500: "
          f"{per_pt[160_000] / per_pt[2_500]:.2f} (v0.1.0: "
          f"{rows[-1][2] / 160_000 / (rows[4][2] / 2_500):.2f})\n")
    print(f"## accuracy against adaptive quad ({args.sample} random in-cell points per case, "
          f"both methods)\n")
    print("| fading | K_ri [dB] | max abs error | v0.1.0 max abs error | quad [ms/pt] | "
          "this tree vs quad |")
    print("|---|---:|---:|---:|---:|---:|")
    with pinned():
        for fading, k_db, err, err_old, t_ref in accuracy(args.sample):
            print(f"| {fading} | {k_db:g} | {err:.1e} | {err_old:.1e} | {1e3 * t_ref:.1f} | "
                  f"{t_ref / per_pt[20_000]:,.0f}x |", flush=True)
    if args.cold:
        cold, warm = compile_seconds()
        print("\n## first calls in a fresh process [CPU s]: empty numba cache / with its "
              "cache\n")
        for k in cold:
            print(f"- {k}: {cold[k]:.2f} / {warm[k]:.3f}")
        print(f"- total: {sum(cold.values()):.2f} / {sum(warm.values()):.3f}")


if __name__ == "__main__":
    main()
