"""Benchmark of u2dmarkov.model.marcum.marcum_q1 against scipy.stats.ncx2.sf and v0.1.0.

Prints the median CPU cost per point over 10^5 typical points (a in [0, 12], b in
[0, 15], and the STP case a = sqrt(2K), K = 15 dB), one thread, of this tree's compiled
Marcum function, of scipy's ``ncx2.sf``, and of v0.1.0's NumPy dispatcher (commit
2534bbf beside this tree, :mod:`analysis.v010`, alternating in two fresh worker
processes) with the ratio; then the largest relative error of Q1 and 1 - Q1 against an
mpmath reference (Poisson mixture at 40 digits) on a random sample over a in [0, 50],
b in [0, 60], where scipy's is printed beside ours.

Run: ``python3 -m analysis.bench_fading``.
"""
from __future__ import annotations

import time

import mpmath as mp
import numpy as np
from scipy import stats

from u2dmarkov.model.marcum import marcum_q1, marcum_q1_cdf
from u2dmarkov.model.reference import marcum_q1_mp
from analysis.timing import pinned
from analysis.v010 import ROOT, Worker, fmt_ratio, materialise, side_by_side

N_POINTS = 100_000
REPEATS = 7
N_SAMPLE = 60


def _median_us(func, n):
    times = []
    for _ in range(REPEATS):
        t0 = time.process_time()
        func()
        times.append(time.process_time() - t0)
    return 1e6 * float(np.median(times)) / n


_SETUP = f"""
import numpy as np
import u2dmarkov as um
rng = np.random.default_rng(0)
a = rng.uniform(0, 12, {N_POINTS})
b = rng.uniform(0, 15, {N_POINTS})
a_stp = np.full({N_POINTS}, np.sqrt(2 * 10 ** 1.5))
b_stp = rng.uniform(0, 16, {N_POINTS})
"""


def versus_v010():
    print(f"against v0.1.0 (CPU, median of {REPEATS}, alternating), per point:")
    with Worker(ROOT) as new, Worker(materialise()) as old:
        new.exec(_SETUP)
        old.exec(_SETUP)
        for label, stmt in (("a~U[0,12], b~U[0,15]", "um.marcum_q1(a, b)"),
                            ("STP case a=sqrt(2K)  ", "um.marcum_q1(a_stp, b_stp)"),
                            ("1 - Q1 (marcum_q1_cdf)", "um.marcum_q1_cdf(a, b)")):
            t_new, t_old, r = side_by_side(new, old, stmt, repeats=REPEATS, min_time=0.0)
            print(f"  {label}: {1e6 * t_new / N_POINTS:.3f} us vs {1e6 * t_old / N_POINTS:.3f} "
                  f"us ({fmt_ratio(r)})")


def _rel(val, ref):
    if ref < mp.mpf("1e-300"):
        return 0.0 if 0.0 <= val <= 2e-300 else float("inf")
    return float(abs(mp.mpf(float(val)) - ref) / ref)


def main():
    rng = np.random.default_rng(0)
    a = rng.uniform(0, 12, N_POINTS)
    b = rng.uniform(0, 15, N_POINTS)
    a_stp = np.full(N_POINTS, np.sqrt(2 * 10 ** 1.5))
    b_stp = rng.uniform(0, 16, N_POINTS)
    marcum_q1(a[:1000], b[:1000])                      # warm-up
    versus_v010()
    print(f"median CPU cost per point over {N_POINTS} points ({REPEATS} runs):")
    print(f"  marcum_q1      a~U[0,12], b~U[0,15]: {_median_us(lambda: marcum_q1(a, b), N_POINTS):.3f} us")
    print(f"  ncx2.sf        a~U[0,12], b~U[0,15]: "
          f"{_median_us(lambda: stats.ncx2.sf(b * b, 2, a * a), N_POINTS):.3f} us")
    print(f"  marcum_q1_cdf  same points:          {_median_us(lambda: marcum_q1_cdf(a, b), N_POINTS):.3f} us")
    print(f"  marcum_q1      STP case a=sqrt(2K):  {_median_us(lambda: marcum_q1(a_stp, b_stp), N_POINTS):.3f} us")
    print(f"  ncx2.sf        STP case:             "
          f"{_median_us(lambda: stats.ncx2.sf(b_stp ** 2, 2, a_stp ** 2), N_POINTS):.3f} us")

    sa = rng.uniform(0, 50, N_SAMPLE)
    sb = np.abs(sa + rng.uniform(-40, 40, N_SAMPLE)).clip(0, 60)
    q, p = marcum_q1(sa, sb), marcum_q1_cdf(sa, sb)
    with np.errstate(all="ignore"):
        qs, ps = stats.ncx2.sf(sb ** 2, 2, sa ** 2), stats.ncx2.cdf(sb ** 2, 2, sa ** 2)
    err = {"q": 0.0, "p": 0.0, "qs": 0.0, "ps": 0.0}
    for i in range(N_SAMPLE):
        qr, pr = marcum_q1_mp(sa[i], sb[i], dps=40)
        err["q"] = max(err["q"], _rel(q[i], qr))
        err["p"] = max(err["p"], _rel(p[i], pr))
        err["qs"] = max(err["qs"], _rel(qs[i], qr) if np.isfinite(qs[i]) else np.inf)
        err["ps"] = max(err["ps"], _rel(ps[i], pr) if np.isfinite(ps[i]) else np.inf)
    print(f"max relative error vs mpmath on {N_SAMPLE} random points "
          f"(a in [0,50], b in [0,60], values down to 1e-300):")
    print(f"  marcum_q1: {err['q']:.2e}   marcum_q1_cdf: {err['p']:.2e}")
    print(f"  ncx2.sf:   {err['qs']:.2e}   ncx2.cdf:      {err['ps']:.2e}")


if __name__ == "__main__":
    with pinned():
        main()
