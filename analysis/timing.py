"""Timing helpers shared by the benchmark scripts (medians of repeated means; noisy machines)."""
from __future__ import annotations

import statistics
import time

__all__ = ["per_call", "median_time", "fmt_time"]


def per_call(fn, min_time=0.02):
    """Seconds per call of ``fn``: loop until ``min_time`` has passed, return the mean."""
    n, t0 = 0, time.perf_counter()
    while True:
        fn()
        n += 1
        el = time.perf_counter() - t0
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
