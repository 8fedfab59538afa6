"""v0.1.0 beside the working tree: side-by-side timings for the benchmarks' ratios.

:func:`materialise` extracts commit ``2534bbf`` (v0.1.0) with ``git archive`` into
``build/v010/`` of this checkout (once; ``build/`` is git-ignored), so it works from a
clean clone.  :class:`Worker` is a subprocess that imports ``u2dmarkov`` from a given
tree -- the v0.1.0 copy or the working tree -- with BLAS threads pinned to one
(threadpoolctl) and times code on request, in CPU seconds of its own process.
:func:`side_by_side` alternates the two workers repeat by repeat, so load changes on the
shared machine hit both alike, and returns the medians and their ratio.

Both workers are fresh processes started the same way, so neither side carries the
other's caches; each statement gets one warm-up call first (for the working tree that is
where the compiled kernel is loaded from numba's on-disk cache, or compiled on the very
first run of a checkout: see ``python3 -m analysis.bench_model --cold``).

Run ``python3 -m analysis.v010`` to materialise the tree and print its location.
"""
from __future__ import annotations

import io
import json
import os
import shutil
import statistics
import subprocess
import sys
import tarfile
from pathlib import Path

__all__ = ["V010_COMMIT", "ROOT", "materialise", "Worker", "side_by_side", "fmt_ratio"]

#: The v0.1.0 commit.
V010_COMMIT = "2534bbf"
#: This checkout's root (the parent of ``analysis/``).
ROOT = Path(__file__).resolve().parents[1]
_DEST = ROOT / "build" / "v010"

_WORKER = r'''
import json, sys, time
tree = sys.argv[1]
sys.path.insert(0, tree)
from threadpoolctl import threadpool_limits
threadpool_limits(1)
import u2dmarkov
if not u2dmarkov.__file__.startswith(tree):
    raise SystemExit(f"imported {u2dmarkov.__file__}, not the tree {tree}")
ns = {"__name__": "bench"}
out = sys.stdout
sys.stdout = sys.stderr          # prints of the timed code must not break the protocol
for line in sys.stdin:
    req = json.loads(line)
    try:
        if req["op"] == "exec":
            exec(req["code"], ns)
            reply = {"ok": True}
        elif req["op"] == "eval":
            reply = {"ok": True, "value": eval(req["code"], ns)}
        else:
            code = compile(req["stmt"], "<stmt>", "exec")
            if req.get("warm", True):
                exec(code, ns)
            n, t0 = 0, time.process_time()
            while True:
                exec(code, ns)
                n += 1
                el = time.process_time() - t0
                if el >= req["min_time"]:
                    break
            reply = {"ok": True, "seconds": el / n, "calls": n}
    except Exception as exc:                      # report, keep serving
        reply = {"ok": False, "error": f"{type(exc).__name__}: {exc}"}
    out.write(json.dumps(reply) + "\n")
    out.flush()
'''


def materialise(commit=V010_COMMIT, dest=None) -> Path:
    """Extract ``commit`` of this repository into ``dest`` (default ``build/v010``) once.

    Returns the tree's path.  Needs ``git`` and the commit in the history (a clean clone
    has it); a marker file records the full commit id, so a stale copy is replaced.
    """
    dest = Path(dest) if dest is not None else _DEST
    try:
        full = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--verify",
                               f"{commit}^{{commit}}"], check=True, capture_output=True,
                              text=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError) as exc:
        raise RuntimeError(f"cannot find commit {commit} with git in {ROOT} (needed to "
                           f"compare against v0.1.0): {exc}") from exc
    marker = dest / ".commit"
    if marker.is_file() and marker.read_text().strip() == full:
        return dest
    data = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", full],
                          check=True, capture_output=True).stdout
    tmp = dest.with_name(dest.name + f".tmp{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        try:
            tar.extractall(tmp, filter="data")
        except TypeError:                         # Python without extraction filters
            tar.extractall(tmp)
    (tmp / ".commit").write_text(full + "\n")
    shutil.rmtree(dest, ignore_errors=True)
    tmp.rename(dest)
    return dest


class Worker:
    """A subprocess importing ``u2dmarkov`` from ``tree`` that runs and times code.

    Examples
    --------
    >>> w = Worker(ROOT)                                 # doctest: +SKIP
    >>> w.exec("import u2dmarkov as um")                 # doctest: +SKIP
    >>> w.eval("um.Params().n_uavs")                     # doctest: +SKIP
    10
    >>> w.close()                                        # doctest: +SKIP
    """

    def __init__(self, tree):
        self.tree = str(Path(tree).resolve())
        env = dict(os.environ, PYTHONPATH=self.tree, PYTHONHASHSEED="0")
        self._proc = subprocess.Popen([sys.executable, "-c", _WORKER, self.tree],
                                      stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                      text=True, env=env, cwd=self.tree)

    def _ask(self, **req):
        self._proc.stdin.write(json.dumps(req) + "\n")
        self._proc.stdin.flush()
        line = self._proc.stdout.readline()
        if not line:
            raise RuntimeError(f"the worker for {self.tree} died (exit code "
                               f"{self._proc.wait()})")
        reply = json.loads(line)
        if not reply["ok"]:
            raise RuntimeError(f"in the worker for {self.tree}: {reply['error']}")
        return reply

    def exec(self, code):
        """Run ``code`` in the worker's namespace."""
        self._ask(op="exec", code=code)

    def eval(self, code):
        """The JSON-able value of the expression ``code``."""
        return self._ask(op="eval", code=code)["value"]

    def time(self, stmt, min_time=0.05, warm=True):
        """CPU seconds per execution of ``stmt`` (looped until ``min_time`` has passed)."""
        return self._ask(op="time", stmt=stmt, min_time=min_time, warm=warm)["seconds"]

    def close(self):
        if self._proc.poll() is None:
            self._proc.stdin.close()
            self._proc.wait(timeout=60)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def side_by_side(new, old, stmt_new, stmt_old=None, repeats=5, min_time=0.05):
    """Median CPU seconds per call of each worker's statement, alternating; and the ratio.

    Returns ``(t_new, t_old, t_old / t_new)``.
    """
    stmt_old = stmt_new if stmt_old is None else stmt_old
    new.time(stmt_new, min_time=0.0)                 # warm-up (loads or compiles)
    old.time(stmt_old, min_time=0.0)
    tn, to = [], []
    for _ in range(repeats):
        tn.append(new.time(stmt_new, min_time, warm=False))
        to.append(old.time(stmt_old, min_time, warm=False))
    a, b = statistics.median(tn), statistics.median(to)
    return a, b, b / a


def fmt_ratio(r):
    """``12.3x``-style text."""
    return f"{r:,.1f}x" if r < 100 else f"{r:,.0f}x"


if __name__ == "__main__":
    print(materialise())
