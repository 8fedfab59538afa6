"""Timing helpers shared by the benchmark scripts (CPU seconds, medians; noisy machines).

Times are CPU seconds of this process (``time.process_time``), so other jobs on the shared
machine slow a measurement less than they slow the wall clock; BLAS threads are pinned to
one (:func:`pinned`), as in the v0.1.0 workers of :mod:`analysis.v010`.  The first call
of a compiled kernel in a fresh checkout compiles it (numba, ``cache=True``):
:func:`compile_seconds` measures that in a subprocess with an empty cache directory.
"""
from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

__all__ = ["per_call", "median_time", "fmt_time", "pinned", "compile_seconds"]

ROOT = Path(__file__).resolve().parents[1]


def per_call(fn, min_time=0.02):
    """CPU seconds per call of ``fn``: loop until ``min_time`` has passed, return the mean."""
    n, t0 = 0, time.process_time()
    while True:
        fn()
        n += 1
        el = time.process_time() - t0
        if el >= min_time:
            return el / n


def median_time(fn, repeats, min_time=0.02):
    """Median over ``repeats`` of :func:`per_call`, after one warm-up call."""
    fn()
    return statistics.median(per_call(fn, min_time) for _ in range(repeats))


def fmt_time(s):
    """``1.23 ms``-style text; ``--`` for ``None``.

    Examples
    --------
    >>> fmt_time(0.00123), fmt_time(None)
    ('1.23 ms', '--')
    """
    if s is None:
        return "--"
    for unit, f in (("s", 1.0), ("ms", 1e3), ("µs", 1e6)):
        if s * f >= 1.0 or unit == "µs":
            return f"{s * f:.3g} {unit}"


@contextmanager
def pinned(threads=1):
    """BLAS/OpenMP thread pools limited to ``threads`` (threadpoolctl, the ``bench`` extra)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(threads):
        yield


_FIRST_CALLS = r'''
import json, time
t0 = time.process_time()
import numpy as np
import u2dmarkov as um
from u2dmarkov.game.env import LatticeEnv
from u2dmarkov.model import topology
out = {"import": time.process_time() - t0}
p = um.Params()
g = topology.random_cycle(p, 0, wander=4)
for name, fn in (
        ("mode_probabilities", lambda: um.mode_probabilities([0, 0, 100], [50, 0, 0], p)),
        ("cycle", lambda: um.cycle(*g, p)),
        ("env_first_step", lambda: (lambda e: (e.reset(), e.step({a: 13 for a in e.agents})))(
            LatticeEnv.random(p, seed=0))),
        ("rest", lambda: (um.marcum_q1(1.0, 2.0), um.rice_pdf(1.0, 2.0), um.los_probability(1.0, 50.0),
                          um.stp_air([0, 0, 100], [0, 0, 0], 1.0), um.ssp_frame([0, 0, 100], [0, 0, 0]),
                          um.mode_probabilities([0, 0, 100], [50, 0, 0], p.replace(rice_k_model="height")),
                          um.simulate_protocol(*g, p, 10, 0)))):
    t = time.process_time()
    fn()
    out[name] = time.process_time() - t
print(json.dumps(out))
'''


def compile_seconds(cache_dir=None):
    """CPU seconds of the first calls in a fresh process, with numba's on-disk cache in
    ``cache_dir`` (a new empty directory by default: everything compiles, as in a fresh
    clone or CI run).  Returns ``(cold, warm)`` dicts of the steps; ``warm`` reruns with the
    cache the cold run wrote (what every later process pays)."""
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir or tmp), PYTHONPATH=str(ROOT))
        runs = []
        for _ in range(2):
            res = subprocess.run([sys.executable, "-c", _FIRST_CALLS], env=env, check=True,
                                 capture_output=True, text=True, cwd=str(ROOT))
            runs.append(json.loads(res.stdout.strip().splitlines()[-1]))
    return runs[0], runs[1]


if __name__ == "__main__":
    cold, warm = compile_seconds()
    print("first calls in a fresh process [CPU s]: cold cache / warm cache")
    for k in cold:
        print(f"  {k:20s} {cold[k]:7.2f} / {warm[k]:6.3f}")
    print(f"  {'total':20s} {sum(cold.values()):7.2f} / {sum(warm.values()):6.3f}")
