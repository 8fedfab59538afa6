"""The stated times of the README and docs, and timing helpers shared by the benchmark
scripts (CPU seconds, medians; noisy machines).

``python3 -m analysis.timing [SECTION ...] [--repeats 3] [--json FILE]`` measures every job
time that README.md and docs/ state -- ``u2dmarkov --help``, the first calls of the compiled
kernels, the quick main job with a cold and a warm numba cache and each of its analyses, the
full main job, the quick learning experiments, and the CPU of the committed learning runs
(read from their tables) -- and prints each with wall and CPU seconds and the machine it ran
on (CPU model, cores, the load average at the start and the end: the machine may be shared).
The README and docs quote its output; no time there is written by hand.

The helpers below:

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

__all__ = ["per_call", "median_time", "fmt_time", "pinned", "compile_seconds", "machine",
           "run_command", "Timer", "SECTIONS", "main", "stated", "write_timings",
           "TIMINGS_JSON", "TIMINGS_MD"]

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


# ---------------------------------------------------------------------------------------
# The stated times of the README and docs: every one is printed by ``python3 -m
# analysis.timing`` (sections below), with the machine it ran on.

#: The sections of ``python3 -m analysis.timing``, in the order they run.
SECTIONS = ("help", "compile", "quick", "full", "learning", "stored")
#: Analyses of the main job (``python3 -m analysis``), in their order.
MAIN_JOB = ("prop1_error", "prop12_line", "fig9_maps", "switching_map")


def machine():
    """The CPU this runs on: model name (``/proc/cpuinfo``), logical cores, the load
    average (1, 5, 15 min, ``/proc/loadavg``) now."""
    model = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        load = tuple(float(x) for x in Path("/proc/loadavg").read_text().split()[:3])
    except (OSError, ValueError):
        load = (float("nan"),) * 3
    return {"cpu": model, "cores": os.cpu_count(), "load": load}


def run_command(argv, env=None, cwd=None):
    """Run ``argv`` to its end; ``{"wall": s, "cpu": s}`` (CPU: user + system of the
    process and the children it waited for, from ``getrusage(RUSAGE_CHILDREN)``)."""
    import resource

    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    res = subprocess.run(argv, env=env, cwd=cwd, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, argv))} exited {res.returncode}: "
                           f"{res.stderr.strip().splitlines()[-1:] or ''}")
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return {"wall": wall, "cpu": cpu, "stdout": res.stdout}


def _median(runs):
    return {"wall": statistics.median(r["wall"] for r in runs),
            "cpu": statistics.median(r["cpu"] for r in runs), "n": len(runs),
            "cpu_range": (min(r["cpu"] for r in runs), max(r["cpu"] for r in runs))}


#: One process running analyses one after the other, as ``python3 -m analysis`` does:
#: prints the CPU (process time) and wall seconds of each as JSON.
_IN_PROCESS = r'''
import json, sys, time
t = (time.process_time(), time.perf_counter())
from analysis import registry
out, quick = sys.argv[1], sys.argv[2] == "quick"
res = {"import": (time.process_time() - t[0], time.perf_counter() - t[1])}
for name in sys.argv[3:]:
    t = (time.process_time(), time.perf_counter())
    registry.get(name).load()(out_dir=out, quick=quick, seed=0)
    res[name] = (time.process_time() - t[0], time.perf_counter() - t[1])
print(json.dumps(res))
'''


class Timer:
    """The measurements of one ``python3 -m analysis.timing`` run: a numba cache directory
    of its own (empty at the start: the first quick job is a cold one, as in a fresh
    clone) and an environment with this tree first on ``PYTHONPATH`` (threads as a user
    has them: nothing pinned)."""

    def __init__(self, repeats=3, tmp=None):
        self.repeats = repeats
        self.tmp = Path(tmp or tempfile.mkdtemp(prefix="u2d-timing-"))
        self.cache = self.tmp / "numba-cache"
        self.cache.mkdir(parents=True, exist_ok=True)
        self.env = dict(os.environ, NUMBA_CACHE_DIR=str(self.cache), PYTHONPATH=str(ROOT),
                        MPLBACKEND="Agg")
        self.warm = False
        self._n = 0

    def out(self, copy_figures=False):
        """A fresh output folder; with ``copy_figures`` a copy of the committed
        ``figures/`` (so a full run recomputes the learning verdicts from the stored
        tables, as ``python3 -m analysis`` in the repository does)."""
        import shutil

        self._n += 1
        d = self.tmp / f"out{self._n}"
        if copy_figures and (ROOT / "figures").is_dir():
            shutil.copytree(ROOT / "figures", d, ignore=shutil.ignore_patterns("quick"))
        return d

    def analysis(self, *args, copy_figures=False):
        return run_command([sys.executable, "-m", "analysis", *args, "--out",
                            str(self.out(copy_figures))], env=self.env, cwd=str(ROOT))

    def ensure_warm(self):
        """The quick job once with the empty cache: the cold run (it fills the cache)."""
        if not self.warm:
            self.cold = self.analysis("--quick")
            self.warm = True
        return self.cold

    def in_process(self, quick, names):
        r = run_command([sys.executable, "-c", _IN_PROCESS, str(self.out()),
                         "quick" if quick else "full", *names], env=self.env,
                        cwd=str(ROOT))
        return json.loads(r["stdout"].strip().splitlines()[-1])

    def per_analysis(self, quick, repeats):
        """Median over ``repeats`` in-process runs of the main job's analyses: CPU and
        wall seconds of each (and of the import)."""
        runs = [self.in_process(quick, MAIN_JOB) for _ in range(repeats)]
        return {k: (statistics.median(r[k][0] for r in runs),
                    statistics.median(r[k][1] for r in runs)) for k in runs[0]}


def _help_argv():
    import shutil

    exe = shutil.which("u2dmarkov")
    return [exe, "--help"] if exe else [sys.executable, "-m", "u2dmarkov", "--help"]


def section_help(t):
    argv = _help_argv()
    runs = [run_command(argv, env=t.env, cwd=str(t.tmp)) for _ in range(max(7, t.repeats))]
    return {"u2dmarkov --help": _median(runs)}


def section_compile(t):
    cold, warm = compile_seconds()
    return {"first calls, cold cache": {"cpu": sum(cold.values()), "n": 1},
            "first calls, warm cache": {"cpu": sum(warm.values()), "n": 1},
            "first mode_probabilities, cold": {"cpu": cold["mode_probabilities"], "n": 1}}


def section_quick(t):
    out = {"python3 -m analysis --quick, cold numba cache": dict(t.ensure_warm(), n=1)}
    runs = [t.analysis("--quick") for _ in range(t.repeats)]
    out["python3 -m analysis --quick"] = _median(runs)
    for name in MAIN_JOB:
        out[f"  --quick --only {name}"] = _median(
            [t.analysis("--quick", "--only", name) for _ in range(t.repeats)])
    for k, (cpu, wall) in t.per_analysis(True, t.repeats).items():
        out[f"  quick, in one process: {k}"] = {"cpu": cpu, "wall": wall, "n": t.repeats}
    return out


def section_full(t, repeats=1):
    t.ensure_warm()
    out = {"python3 -m analysis": _median([t.analysis(copy_figures=True)
                                           for _ in range(repeats)])}
    for k, (cpu, wall) in t.per_analysis(False, repeats).items():
        out[f"  in one process: {k}"] = {"cpu": cpu, "wall": wall, "n": repeats}
    return out


def section_learning(t):
    """The quick learning experiments as the tests run them (they train)."""
    t.ensure_warm()
    out = {}
    for name in ("fig6_utility", "fig7_learning", "fig8_trajectory", "prop34_trajectories"):
        out[f"--quick --with-learning --only {name}"] = dict(
            t.analysis("--quick", "--with-learning", "--only", name), n=1)
    return out


def section_stored(t):
    """CPU seconds of the committed learning runs, from their ``cpu_seconds`` column
    (measured by the workers when the runs were made; read here, not rerun)."""
    import pandas as pd

    out = {}
    for folder in sorted((ROOT / "figures").glob("**/runs.csv")):
        df = pd.read_csv(folder)
        if "cpu_seconds" not in df:
            continue
        rel = folder.parent.relative_to(ROOT)
        out[f"{rel}: {len(df)} runs"] = {"cpu": float(df.cpu_seconds.sum()), "n": len(df),
                                          "sum": True}
        keys = ["algo"] + [c for c in ("hidden", "lr") if c in df and df[c].nunique() > 1]
        for key, g in df.groupby(keys, sort=True):
            key = key if isinstance(key, tuple) else (key,)
            label = ", ".join([str(key[0])] + [f"{c}={v}" for c, v in zip(keys[1:], key[1:])])
            out[f"  {rel}: {label}, a run"] = {"cpu": float(g.cpu_seconds.median()),
                                               "n": len(g)}
    return out


def _fmt_row(name, r):
    wall = f"wall {r['wall']:7.2f} s" if "wall" in r else " " * 14
    n = (f"(sum of {r['n']})" if r.get("sum") else f"(median of {r['n']})"
         if r.get("n", 1) > 1 else "(1 run)")
    return f"{name:52s} {wall}  CPU {r['cpu']:8.2f} s  {n}"


#: The generated place of every stated time: README.md and docs/ quote its strings
#: (tests/test_timings.py checks that every time they state is one of them).
TIMINGS_JSON, TIMINGS_MD = ROOT / "docs" / "timings.json", ROOT / "docs" / "timings.md"


def stated(seconds):
    """How README and docs write a measured time (the strings of :data:`TIMINGS_JSON`).

    Examples
    --------
    >>> stated(0.304), stated(14.56), stated(53.2), stated(134.0), stated(5580.0)
    ('0.30 s', '14.6 s', '53.2 s', '2.2 min', '1.6 h')
    """
    if seconds < 1:
        return f"{seconds:.2f} s"
    if seconds < 100:
        return f"{seconds:.1f} s"
    if seconds < 90 * 60:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


def _commit():
    try:
        r = subprocess.run(["git", "-C", str(ROOT), "describe", "--always", "--dirty"],
                           capture_output=True, text=True, timeout=10)
        return r.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def write_timings(results, start, end, json_path=TIMINGS_JSON, md_path=TIMINGS_MD):
    """The measurements as ``json_path`` (machine, commit, date, and per row ``cpu``,
    ``wall`` in seconds with their :func:`stated` strings) and ``md_path`` (the same as a
    table), both generated: README.md and docs/ quote these strings."""
    from u2dmarkov.util.files import atomic_write_text

    rows = {}
    for section, items in results.items():
        for name, r in items.items():
            row = {"section": section, "n": r.get("n", 1), "sum": bool(r.get("sum"))}
            for k in ("cpu", "wall"):
                if k in r:
                    row[k], row[k + "_stated"] = round(float(r[k]), 4), stated(float(r[k]))
            rows[name.strip()] = row
    doc = {"generated_by": "python3 -m analysis.timing --write", "commit": _commit(),
           "date": time.strftime("%Y-%m-%d"), "machine": start,
           "load_at_end": end["load"], "rows": rows}
    atomic_write_text(json_path, json.dumps(doc, indent=1, ensure_ascii=False) + "\n")
    lines = ["# Measured times", "",
             f"Generated by `python3 -m analysis.timing --write` on {doc['date']} at commit "
             f"`{doc['commit']}`; do not edit (README.md and docs/ quote these values; "
             "`tests/test_timings.py` checks that every time they state is one of them).", "",
             f"Machine: {start['cpu']}, {start['cores']} logical cores, load average "
             f"{' / '.join(f'{x:.2f}' for x in start['load'])} (1/5/15 min) at the start, "
             f"{' / '.join(f'{x:.2f}' for x in end['load'])} at the end (a shared machine). "
             "CPU: user + system seconds of the command and its children (in-process rows: "
             "the process's own CPU time); a value is the median of `n` runs (`sum`: the "
             "sum over the runs of a stored table).", "",
             "| what | CPU | wall | n |", "|---|---:|---:|---:|"]
    for name, r in rows.items():
        n = f"sum of {r['n']}" if r["sum"] else str(r["n"])
        lines.append(f"| {name} | {r.get('cpu_stated', '--')} | {r.get('wall_stated', '--')} "
                     f"| {n} |")
    atomic_write_text(md_path, "\n".join(lines) + "\n")


def main(argv=None):
    import argparse

    ap = argparse.ArgumentParser(prog="python3 -m analysis.timing", description=(
        "Measure every time stated in README.md and docs/ and print it with the machine."))
    ap.add_argument("sections", nargs="*", metavar="SECTION",
                    help=f"sections to run (default: all but learning): {', '.join(SECTIONS)}")
    ap.add_argument("--repeats", type=int, default=3, help="runs per measurement (median)")
    ap.add_argument("--json", metavar="FILE", help="also write the measurements as JSON")
    ap.add_argument("--write", action="store_true",
                    help="write docs/timings.json and docs/timings.md (what README and docs "
                         "quote)")
    args = ap.parse_args(argv)
    bad = sorted(set(args.sections) - set(SECTIONS))
    if bad or args.repeats < 1:
        ap.error(f"unknown section(s) {', '.join(bad)}" if bad else "--repeats must be >= 1")
    chosen = [s for s in SECTIONS if s in args.sections] or [
        s for s in SECTIONS if s != "learning"]
    t = Timer(args.repeats)
    start = machine()
    print(f"machine: {start['cpu']}, {start['cores']} logical cores; load average "
          f"{' '.join(f'{x:.2f}' for x in start['load'])} (1/5/15 min) at start", flush=True)
    results = {}
    for s in chosen:
        rows = globals()[f"section_{s}"](t)
        results[s] = rows
        for name, r in rows.items():
            print(_fmt_row(name, r), flush=True)
    end = machine()
    print(f"load average {' '.join(f'{x:.2f}' for x in end['load'])} at the end; CPU = user + "
          "system seconds of the command and its children", flush=True)
    if args.write:
        write_timings(results, start, end)
    if args.json:
        Path(args.json).write_text(json.dumps({"start": start, "end": end, "results": {
            s: {k: {a: b for a, b in v.items() if a != "stdout"} for k, v in rows.items()}
            for s, rows in results.items()}}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
