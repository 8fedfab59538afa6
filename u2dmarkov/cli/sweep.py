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
  sweep with one line naming the run, exit status 1; the finished rows stay.  So do a full
  disk (one line naming the file; no file is damaged), a dask scheduler that goes away and
  a local worker that is killed.
* Stopping: Ctrl-C or SIGINT exits with status 130, SIGTERM with 143 (128 + 15), each with
  one line, within seconds: the local workers are killed (their runs were not written and
  will run again), the futures on a dask cluster cancelled.  The local workers also die
  by themselves if this process is killed outright (``kill -9``), and nothing is left
  running (:func:`u2dmarkov.runs.execute.local_pool`).
"""
from __future__ import annotations

import os
import re
import sys
import time

from ..util import signals
from ..util.checks import as_int
from .common import EXIT_FAILED, EXIT_OK, output_dir

__all__ = ["add_arguments", "run", "MAX_WORKERS", "SCHEDULER_TIMEOUT_S", "EXIT_TERMINATED",
           "SPEC_HELP"]

#: ``--workers`` at most 256: a pool process per core is the point; far more only
#: multiplies memory (each keeps ~100-500 MB of env tables at N = 10).
MAX_WORKERS = 256
#: Seconds to wait for a ``--scheduler`` to answer.
SCHEDULER_TIMEOUT_S = 30
_SCHEDULER_RE = re.compile(r"^(tcp|tls)://[^\s/:]+:\d{1,5}$")
#: Exit status of a sweep stopped by SIGTERM: 128 + 15, as a shell reports a process
#: killed by it (Ctrl-C / SIGINT: 130, :data:`u2dmarkov.cli.common.EXIT_INTERRUPTED`).
EXIT_TERMINATED = 143
#: The help of SPEC, with the limits of :mod:`u2dmarkov.runs.spec` (written out: building
#: the parser imports no ``u2dmarkov.runs``; a test keeps the numbers equal).
SPEC_HELP = ("sweep spec, .toml or .json (docs/sweeps.md); limits: 100000 runs, n_uavs <= 100, "
             "max_cycles <= 1000, episodes <= 1000000, and each Params combination's env "
             "within the env's own limits (its tables, its lattice)")
#: Seconds to wait for a dask client to close.
_CLOSE_TIMEOUT_S = 10


def _default_workers():
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:                     # not Linux
        return os.cpu_count() or 1


def add_arguments(p):
    """The options of ``u2dmarkov sweep`` (imports nothing of the learning stack)."""
    p.add_argument("spec", metavar="SPEC", help=SPEC_HELP)
    p.add_argument("--out", metavar="DIR", required=True,
                   help="sweep folder: runs.csv, runs/<key>/, spec.json; a rerun resumes "
                        "(damaged rows set aside in runs.damaged.txt and rerun)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N",
                       help=f"local worker processes, 1..{MAX_WORKERS} (default: the number "
                            f"of cores, here {_default_workers()})")
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                       help="run on this dask.distributed scheduler instead (extra "
                            "'distributed')")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _dask_client(address, debug=False):
    if not _SCHEDULER_RE.match(address):
        raise ValueError(f"--scheduler must look like tcp://HOST:PORT, got {address!r}")
    try:
        with signals.deferred():
            from distributed import Client
    except ImportError:
        raise ValueError("--scheduler needs dask.distributed: pip install "
                         "'u2dmarkov[distributed]'") from None
    if not debug:                  # its own log lines would break "one line per error"
        import logging

        names = [n for n in list(logging.root.manager.loggerDict)
                 if n.split(".")[0] in ("distributed", "tornado", "asyncio")]
        for name in {"distributed", "tornado", "asyncio", *names}:
            logging.getLogger(name).setLevel(logging.CRITICAL + 1)
    try:
        return Client(address, timeout=SCHEDULER_TIMEOUT_S)
    except (OSError, TimeoutError) as exc:
        raise ValueError(f"--scheduler {address}: cannot reach the scheduler ({exc})") \
            from None


def _close(executor, stopped):
    """End the executor: a dask client is closed (its futures, if the sweep stopped early,
    were cancelled by the sweep), a local pool shut down, its workers killed first if the
    sweep ``stopped`` early."""
    from ..runs.execute import stop_pool

    if hasattr(executor, "scheduler_info"):           # a distributed.Client
        try:
            executor.close(timeout=_CLOSE_TIMEOUT_S)
        except Exception:  # noqa: BLE001 -- the scheduler may be gone: nothing to close
            pass
        return
    stop_pool(executor, kill=stopped)
    if stopped:          # a worker being started when the signal came is not the pool's
        import multiprocessing   # yet, and the interpreter's exit would wait for it

        for proc in multiprocessing.active_children():
            proc.kill()
            proc.join(_CLOSE_TIMEOUT_S)


def run(args):
    """Run ``u2dmarkov sweep`` (module docstring); returns the exit status."""
    try:
        with signals.sigterm_raises():
            return _run(args)
    except signals.Terminated:
        print("u2dmarkov: terminated (SIGTERM)", file=sys.stderr)
        return EXIT_TERMINATED


def _run(args):
    with signals.deferred():            # an import cut by a signal can end the interpreter
        from ..game import env  # noqa: F401 -- what the spec's checks import, at once
        from ..runs.execute import SchedulerLostError, SweepRunError, local_pool, run_sweep
        from ..runs.folder import RUNS, SPEC_FILE, SweepWriteError, prepare_folder
        from ..runs.spec import load_spec
        from ..util import progress  # noqa: F401
        import tqdm.auto  # noqa: F401

    spec = load_spec(args.spec)
    workers = None
    if args.scheduler is None:
        workers = as_int(_default_workers() if args.workers is None else args.workers,
                         "--workers", 1, MAX_WORKERS, why="a process per core is the point")
    out = output_dir(args.out, (RUNS, SPEC_FILE))
    try:
        repairs = prepare_folder(out, spec).repairs     # validated (repaired) when opened
    except SweepWriteError as exc:
        print(f"u2dmarkov: error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    for line in repairs:
        print(f"u2dmarkov: warning: repaired {line}", file=sys.stderr)
    if args.scheduler is not None:
        executor = _dask_client(args.scheduler, getattr(args, "debug", False))
        where = f"dask scheduler {args.scheduler}"
    else:
        executor = local_pool(workers)
        where = f"{workers} local worker{'s' if workers > 1 else ''}"
    t0 = time.perf_counter()
    try:
        try:
            report = run_sweep(spec, out, executor, progress=not args.quiet)
            _close(executor, stopped=False)       # a Ctrl-C in here is an interrupt too
        except BaseException as exc:
            ending = isinstance(exc, (KeyboardInterrupt, signals.Terminated))
            with signals.ignored(keep=ending):    # bounded cleanup; a 2nd Ctrl-C waits
                _close(executor, stopped=True)
            raise
    except (SweepRunError, SchedulerLostError, SweepWriteError) as exc:
        print(f"u2dmarkov: error: {exc}".splitlines()[0], file=sys.stderr)
        return EXIT_FAILED
    print(f"sweep: {report.total} runs in the spec, {report.skipped} already in "
          f"{out / RUNS}, {report.done} run now on {where} in "
          f"{time.perf_counter() - t0:.1f} s")
    return EXIT_OK
