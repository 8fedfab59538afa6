"""Benchmark: vectorised mode selection against per-point adaptive quadrature.

Measures, in one run and on the same random in-cell geometry:

* ``mode_probabilities`` over ``n_points`` random UAV/device pairs (points/s, median of
  repeats) for both methods;
* its max error against the adaptive reference ``reference.mode_probabilities_quad``
  (scipy ``quad`` over the rate axis with the paper's densities) on a sample;
* the ratio of its per-point time to that of the reference, which is what a user would
  otherwise write.

Run: ``python3 -m analysis.bench_model [--points 20000] [--sample 40] [--repeats 5]``.
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from u2dmarkov import Params
from u2dmarkov.reference import mode_probabilities_quad
from u2dmarkov.topology import uniform_disc
from u2dmarkov.transmission import mode_probabilities


def random_points(n, params, rng):
    """UAVs uniform in the disc at heights in [h_min, h_max]; devices uniform in the disc."""
    uav = uniform_disc(n, params.cell_radius, rng)
    uav[:, 2] = rng.uniform(params.h_min, params.h_max, n)
    return uav, uniform_disc(n, params.cell_radius, rng)


def run(n_points=20_000, sample=40, repeats=5, seed=0, params=None):
    """Return a dict of the measured numbers (also printed by :func:`main`)."""
    p = params or Params()
    rng = np.random.default_rng(seed)
    uav, dev = random_points(n_points, p, rng)
    out = {"n_points": n_points, "fading": p.fading, "rice_k_db": p.rice_k_db}
    for method in ("exact", "paper"):
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            mode_probabilities(uav, dev, p, method)
            times.append(time.perf_counter() - t0)
        out[f"{method}_points_per_s"] = n_points / statistics.median(times)
    idx = rng.choice(n_points, sample, replace=False)
    errs, t_ref = [], []
    for method in ("exact", "paper"):
        fast = np.array(mode_probabilities(uav[idx], dev[idx], p, method)).T
        for j, i in enumerate(idx):
            t0 = time.perf_counter()
            ref = mode_probabilities_quad(uav[i], dev[i], p, method)
            t_ref.append(time.perf_counter() - t0)
            errs.append(np.max(np.abs(fast[j] - ref)))
    out["max_abs_error"] = float(max(errs))
    out["quad_s_per_point"] = statistics.median(t_ref)
    out["speedup_vs_quad"] = out["quad_s_per_point"] * out["exact_points_per_s"]
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=20_000)
    ap.add_argument("--sample", type=int, default=40)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    print("| fading | K_ri [dB] | exact [pts/s] | paper [pts/s] | max |err| vs quad "
          "| quad [ms/pt] | speed-up vs quad |")
    print("|---|---|---|---|---|---|---|")
    for fading in ("paper", "power"):
        for k_db in (15.0, 0.0, 40.0):
            r = run(args.points, args.sample, args.repeats, args.seed,
                    Params(fading=fading, rice_k_db=k_db))
            print(f"| {fading} | {k_db:g} | {r['exact_points_per_s']:,.0f} | "
                  f"{r['paper_points_per_s']:,.0f} | {r['max_abs_error']:.1e} | "
                  f"{1e3 * r['quad_s_per_point']:.1f} | {r['speedup_vs_quad']:,.0f}x |",
                  flush=True)


if __name__ == "__main__":
    main()
