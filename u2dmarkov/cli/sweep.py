"""``u2dmarkov sweep``: every run of a spec, on local processes or a dask cluster, resumable.

::

    u2dmarkov sweep SPEC.toml --out DIR [--workers N | --scheduler tcp://HOST:PORT] [--quiet]

* ``SPEC.toml`` (or ``.json``): the spec of :mod:`u2dmarkov.runs.spec` (algos, seeds,
  topology_seeds, budget or episodes, max_cycles, ``[cross]``, ``[params]``...), validated
  before any work: a bad key is one line naming it, exit status 2.
* ``--out DIR``: the sweep folder (``runs.csv``, ``runs/<key>/curve.csv``, ``spec.json``),
  checked before any work.  A rerun into it skips the finished runs; a spec whose fixed
  settings differ from the folder's is refused (exit 2).
* ``--workers N``: a local pool of ``N`` processes (default: the cores this process may
  use), each pinned to one BLAS thread.  ``--scheduler tcp://HOST:PORT``: the runs go to
  that dask.distributed scheduler's workers instead (``pip install 'u2dmarkov[distributed]'``);
  each worker needs u2dmarkov installed, and the folder is written only here.
* Prints one line per finished sweep: runs in the spec, skipped, run now, the time.  A run
  that fails (other than diverging, which is a row with ``status = diverged``) stops the
  sweep with one line naming the run, exit status 1; the finished rows stay.
"""
from __future__ import annotations

import os
import re
import sys
import time

from ..util.checks import as_int
from .common import EXIT_FAILED, EXIT_OK, output_dir

__all__ = ["add_arguments", "run", "MAX_WORKERS", "SCHEDULER_TIMEOUT_S"]

#: ``--workers`` at most 256: a pool process per core is the point; far more only
#: multiplies memory (each keeps ~100-500 MB of env tables at N = 10).
MAX_WORKERS = 256
#: Seconds to wait for a ``--scheduler`` to answer.
SCHEDULER_TIMEOUT_S = 30
_SCHEDULER_RE = re.compile(r"^(tcp|tls)://[^\s/:]+:\d{1,5}$")


def _default_workers():
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:                     # not Linux
        return os.cpu_count() or 1


def add_arguments(p):
    """The options of ``u2dmarkov sweep`` (imports nothing of the learning stack)."""
    p.add_argument("spec", metavar="SPEC", help="sweep spec, .toml or .json (docs/sweeps.md)")
    p.add_argument("--out", metavar="DIR", required=True,
                   help="sweep folder: runs.csv, runs/<key>/, spec.json; a rerun resumes")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N",
                       help=f"local worker processes, 1..{MAX_WORKERS} (default: the number "
                            f"of cores, here {_default_workers()})")
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                       help="run on this dask.distributed scheduler instead (extra "
                            "'distributed')")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _dask_executor(address):
    if not _SCHEDULER_RE.match(address):
        raise ValueError(f"--scheduler must look like tcp://HOST:PORT, got {address!r}")
    try:
        from distributed import Client
    except ImportError:
        raise ValueError("--scheduler needs dask.distributed: pip install "
                         "'u2dmarkov[distributed]'") from None
    try:
        client = Client(address, timeout=SCHEDULER_TIMEOUT_S)
    except (OSError, TimeoutError) as exc:
        raise ValueError(f"--scheduler {address}: cannot reach the scheduler ({exc})") \
            from None
    return client, client.get_executor(pure=False)


def run(args):
    """Run ``u2dmarkov sweep`` (module docstring); returns the exit status."""
    import concurrent.futures as cf
    import multiprocessing

    from ..runs.execute import SweepRunError, run_sweep
    from ..runs.folder import RUNS, SPEC_FILE
    from ..runs.spec import load_spec

    spec = load_spec(args.spec)
    workers = None
    if args.scheduler is None:
        workers = as_int(_default_workers() if args.workers is None else args.workers,
                         "--workers", 1, MAX_WORKERS, why="a process per core is the point")
    out = output_dir(args.out, (RUNS, SPEC_FILE))
    client = None
    if args.scheduler is not None:
        client, executor = _dask_executor(args.scheduler)
        where = f"dask scheduler {args.scheduler}"
    else:
        # spawn: a fresh interpreter per worker (no forked locks or threads of this one)
        executor = cf.ProcessPoolExecutor(workers,
                                          mp_context=multiprocessing.get_context("spawn"))
        where = f"{workers} local worker{'s' if workers > 1 else ''}"
    t0 = time.perf_counter()
    try:
        report = run_sweep(spec, out, executor, progress=not args.quiet)
    except SweepRunError as exc:
        print(f"u2dmarkov: error: {exc}".splitlines()[0], file=sys.stderr)
        return EXIT_FAILED
    finally:
        if client is not None:             # its executor's shutdown takes no cancel_futures
            executor.shutdown(wait=False)
            client.close()
        else:
            executor.shutdown(wait=False, cancel_futures=True)
    print(f"sweep: {report.total} runs in the spec, {report.skipped} already in "
          f"{out / RUNS}, {report.done} run now on {where} in "
          f"{time.perf_counter() - t0:.1f} s")
    return EXIT_OK
