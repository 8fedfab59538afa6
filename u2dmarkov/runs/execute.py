"""Running a sweep: one run in a worker (:func:`run_task`), every run of a spec on any
``concurrent.futures`` executor or a ``distributed.Client`` (:func:`run_sweep`), and the
local process pool that never outlives its sweep (:func:`local_pool`, :func:`stop_pool`).

:func:`train_run` is the one place where a sweep runs an algo: a learner through
:func:`u2dmarkov.learn.training.train`, ``vi`` through
:func:`u2dmarkov.learn.training.solve_exact`, a fixed policy of :mod:`u2dmarkov.game.policies`
or an exact reference of :mod:`u2dmarkov.game.equilibrium`.  The spec and its runs are
:mod:`u2dmarkov.runs.spec`'s; the folder they are written into, :mod:`u2dmarkov.runs.folder`'s.

Decisions:

* **References.**  ``coop-ascent`` is :func:`u2dmarkov.game.equilibrium.cooperative_ascent`
  started from fly-to-target's joint trajectory (so it never ends below fly-to-target),
  at most :data:`COOP_ROUNDS` rounds: a feasible joint trajectory, so its row has
  utilities and (with ``exploitability``) an exploitability like any joint policy.
  ``coop-bound`` is :func:`u2dmarkov.game.equilibrium.cooperative_upper_bound` with that
  ascent's total as the step target: only a total (``total_utility`` = the bound), its
  per-UAV utilities and exploitability empty.  Both train for nothing
  (``episodes = budget = 0``).  Adding them to a finished sweep's spec keeps its rows
  valid (the algos are not part of ``spec.json``'s fixed settings): a rerun runs only
  them.
* **Budget.**  Every learner trains on ``episodes * max_cycles`` environment steps;
  ``vi`` reads ``episodes`` as its maximum number of best-response rounds; the fixed
  policies train for nothing (their rows say ``episodes = budget = 0``).
* **Divergence.**  A run whose training diverges (``ArithmeticError``) is a result: its row
  has ``status = "diverged"`` and empty utilities.  Any other exception stops the sweep
  (:class:`SweepRunError`, naming the run); the rows written so far stay.
* **Workers.**  Each run pins BLAS to one thread (threadpoolctl), so a worker is one core
  and results do not depend on the thread count (the DQN is bit-reproducible only at a
  fixed count).  A worker keeps the env of its last :data:`WORKER_CACHE_TOPOLOGIES`
  topologies with every move table filled once (:meth:`LatticeEnv.precompute`) and shares
  them across ``n_subchannels`` (:func:`u2dmarkov.learn.training.with_subchannels`); runs
  are submitted grouped by topology.  The cache is per thread (an env is stateful), so
  executors that run tasks in threads (dask workers with ``--nthreads 2``, a
  ``ThreadPoolExecutor``) stay correct, at one cache per thread.  Results do not depend on
  what a worker ran before (cached and fresh tables agree to the last bit:
  ``tests/test_env.py``).
* **Stopping.**  Nothing a sweep starts outlives it.  A local pool (:func:`local_pool`:
  ``spawn`` workers, a fresh interpreter each) ignores SIGINT in its workers (Ctrl-C
  reaches the whole process group; the parent decides) and each worker dies with its
  parent: ``PR_SET_PDEATHSIG`` on Linux (SIGKILL from the kernel the moment the parent
  thread that started it ends, even a ``kill -9``), and on every platform a thread that
  checks ``os.getppid()`` every :data:`PARENT_POLL_S` s.  With the workers gone the
  multiprocessing resource tracker, which waits on a pipe they and the parent hold, ends
  too.  :func:`stop_pool` with ``kill=True`` kills the workers at once (an interrupt, a
  failed run): their runs are lost anyway and only the parent writes the folder.  On dask
  (a ``distributed.Client`` given as the executor) the sweep submits with
  ``client.submit`` and cancels every future it submitted in one ``client.cancel`` when it
  stops early, and a learner run on a dask worker checks after every episode whether its
  task is still wanted, so a cancelled run stops within an episode instead of computing
  for nothing (:class:`RunCancelled`).  A scheduler lost mid-sweep is
  :class:`SchedulerLostError`, not a failure of the run that was waiting.

References
----------
docs/sweeps.md (the guide, with ``examples/sweep.toml``); docs/data.md (``runs.csv``).
"""
from __future__ import annotations

import json
import math
import os
import signal
import sys
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..model.params import Params
from .folder import prepare_folder, write_result
from .spec import FIXED_POLICIES, REFERENCES, SweepSpec, load_spec

__all__ = ["WORKER_CACHE_TOPOLOGIES", "COOP_ROUNDS", "PARENT_POLL_S", "SweepReport",
           "SweepRunError", "SchedulerLostError", "RunCancelled", "run_sweep", "run_task",
           "train_run", "local_pool", "stop_pool", "pool_worker_init"]

#: Topologies whose env (tables filled, ~95 MB at N = 10) a worker keeps.
WORKER_CACHE_TOPOLOGIES = 2
#: Most rounds of the ``coop-ascent`` reference (``cooperative_ascent``'s default).
COOP_ROUNDS = 20
#: Seconds between a local pool worker's checks that its parent still runs.
PARENT_POLL_S = 0.25


# --------------------------------------------------------------------------- one algo
def train_run(env, algo, episodes, seed, *, hidden=None, lr=None, eval_every=None,
              on_episode=None):
    """Train ``algo`` on ``env`` and evaluate it greedily: ``(evaluation, curve, seconds)``.

    The one place where a sweep calls the learners: :func:`u2dmarkov.learn.training.train` on a
    budget of ``episodes * env.max_cycles`` environment steps with
    :func:`~u2dmarkov.learn.training.learner_config`'s configuration (``hidden``, ``lr``), so a
    row is repeated by ``u2dmarkov train`` with the row's ``run_seed``; ``vi`` is
    :func:`~u2dmarkov.learn.training.solve_exact` with ``episodes`` best-response rounds at most.
    ``evaluation`` is a :class:`u2dmarkov.game.policies.Evaluation` (for the references an
    object with its ``total_utility``, ``utilities`` and ``trajectory``: :func:`_reference`);
    ``curve`` ``None`` (fixed policies, references, ``vi``) or a dict of equal-length
    lists ``episode``, ``env_steps``, ``train_total`` (total discounted return of each
    training episode, with exploration) and ``greedy_total`` (the greedy total utility
    after that episode where evaluated, every ``eval_every`` episodes and at the end, else
    NaN); ``seconds`` the training's wall time.  ``on_episode`` is passed to
    :func:`~u2dmarkov.learn.training.train` (learners only).
    """
    from ..game.policies import evaluate, hover_policy, to_target_policy

    if algo in FIXED_POLICIES:
        make = hover_policy if algo == "hover" else to_target_policy
        return evaluate(env, make(env)), None, 0.0
    if algo in REFERENCES:
        t0 = time.perf_counter()
        ref = _reference(env, algo)
        return ref, None, time.perf_counter() - t0
    from ..learn.training import learner_config, solve_exact, train

    if algo == "vi":
        t0 = time.perf_counter()
        exact = solve_exact(env, max_rounds=episodes)
        seconds = time.perf_counter() - t0
        return evaluate(env, exact.policy), None, seconds
    budget = episodes * env.max_cycles
    res = train(learner_config(algo, budget, hidden=hidden, lr=lr), env, budget, seed,
                eval_every=None if eval_every is None else eval_every * env.max_cycles,
                on_episode=on_episode)
    greedy = np.full(res.episodes, np.nan)
    greedy[np.asarray(res.eval_steps) // env.max_cycles - 1] = res.eval_total
    ep = np.arange(1, res.episodes + 1)
    curve = {"episode": ep.tolist(), "env_steps": np.cumsum(res.lengths).tolist(),
             "train_total": res.total_discounted.astype(float).tolist(),
             "greedy_total": greedy.tolist()}
    return res.evaluation, curve, res.seconds


@dataclass(frozen=True)
class _Joint:
    """A reference's outcome: ``total_utility``, ``utilities`` (N,) (NaN for a bound) and
    ``trajectory`` (C + 1, N, 3) (None for a bound)."""

    total_utility: float
    utilities: np.ndarray
    trajectory: np.ndarray | None


def _reference(env, algo) -> _Joint:
    """``coop-ascent`` (from fly-to-target) or ``coop-bound`` (module docstring)."""
    from ..game.equilibrium import cooperative_ascent, cooperative_upper_bound
    from ..game.policies import evaluate, to_target_policy

    ascent = cooperative_ascent(env, max_rounds=COOP_ROUNDS,
                                init=evaluate(env, to_target_policy(env)))
    if algo == "coop-ascent":
        return _Joint(ascent.total_utility, np.asarray(ascent.utilities, dtype=float),
                      ascent.team_trajectory)
    bound = cooperative_upper_bound(env, lower=ascent.total_utility)
    return _Joint(bound.upper_bound, np.full(env.n_uavs, math.nan), None)


# --------------------------------------------------------------------------- one task
_LOCAL = threading.local()     # an env is stateful: one cache per thread (dask's threads)


def _worker_envs() -> OrderedDict:
    if not hasattr(_LOCAL, "envs"):
        _LOCAL.envs = OrderedDict()
    return _LOCAL.envs


def _worker_env(task):
    """The worker's env for a task: one per topology (tables filled once), a view per K."""
    from ..game.env import LatticeEnv
    from ..learn.training import with_subchannels

    cache = _worker_envs()
    params = Params.from_dict(task["params"])
    options = task.get("env_options", {})
    base_key = json.dumps([task["topology_seed"], task["max_cycles"],
                           params.replace(n_subchannels=1).to_dict(), options], sort_keys=True)
    entry = cache.get(base_key)
    if entry is None:
        base = LatticeEnv.random(params, seed=task["topology_seed"],
                                 max_cycles=task["max_cycles"], **options)
        base.precompute()
        entry = {"base": base, "by_k": {}}
        cache[base_key] = entry
        while len(cache) > WORKER_CACHE_TOPOLOGIES:
            cache.popitem(last=False)
    cache.move_to_end(base_key)
    k = params.n_subchannels
    env = entry["by_k"].get(k)
    if env is None:
        env = entry["by_k"][k] = with_subchannels(entry["base"], k)
    return env


def run_task(task: dict) -> dict:
    """Run one task (:meth:`u2dmarkov.runs.spec.Run.task`) in a worker; returns ``{"key",
    "row", "curve"}`` with ``row`` the run's values by column.

    Pins the process's BLAS to one thread and leaves it so (a worker is one core; a
    context that restored the count on exit would unpin a run still going in another
    thread of the same worker)."""
    from threadpoolctl import threadpool_limits

    t0, c0 = time.perf_counter(), time.process_time()
    threadpool_limits(limits=1)
    env = _worker_env(task)
    try:
        ev, curve, train_seconds = train_run(
            env, task["algo"], task["episodes"], task["run_seed"], hidden=task["hidden"],
            lr=task["lr"], eval_every=task["eval_every"], on_episode=_stop_if_cancelled())
    except ArithmeticError:
        ev, curve, train_seconds, status = None, None, math.nan, "diverged"
    else:
        status = "ok"
    row = {**_outcome(task, env, ev, status), "train_seconds": train_seconds,
           "seconds": time.perf_counter() - t0, "cpu_seconds": time.process_time() - c0}
    return {"key": task["key"], "row": row, "curve": curve}


class RunCancelled(Exception):
    """Raised inside a run on a dask worker whose task was cancelled (the sweep stopped):
    the run ends within an episode instead of computing a row nobody will write."""


def _stop_if_cancelled():
    """On a dask worker, an ``on_episode`` callback that raises :class:`RunCancelled` once
    this task is no longer wanted (cancelled, released, or the worker closing); elsewhere
    ``None``.  Reads the worker's state of the running task (``distributed`` >= 2022.11);
    if that is not available, runs are not interrupted (their results are dropped)."""
    if "distributed" not in sys.modules:           # a local pool or this process
        return None
    try:
        from distributed import get_worker
        from distributed.worker import thread_state

        worker, key = get_worker(), thread_state.key
        tasks = worker.state.tasks
    except (ImportError, ValueError, AttributeError):
        return None

    def check(stats):
        ts = tasks.get(key)
        if ts is None or ts.state in ("cancelled", "released", "forgotten"):
            raise RunCancelled(f"task {key} was cancelled")

    return check


def _outcome(task, env, ev, status) -> dict:
    """A run's row but its times: identity, budget, status, utilities, exploitability
    (``ev`` None: diverged, empty utilities)."""
    from ..game.equilibrium import exploitability

    episodes = 0 if task["algo"] in FIXED_POLICIES + REFERENCES else task["episodes"]
    trajectory = getattr(ev, "trajectory", None)
    expl = (exploitability(env, trajectory).exploitability
            if trajectory is not None and task["exploitability"] else math.nan)
    utilities = ev.utilities if ev is not None else [math.nan] * env.n_uavs
    return {"key": task["key"], "algo": task["algo"], "seed": task["seed"],
            "topology_seed": task["topology_seed"], "run_seed": task["run_seed"],
            **task["cross"], "episodes": episodes, "budget": episodes * task["max_cycles"],
            "status": status,
            "total_utility": ev.total_utility if ev is not None else math.nan,
            **{f"utility_uav_{i}": (float(u) if ev is not None else math.nan)
               for i, u in enumerate(utilities)},
            "exploitability": expl}


# --------------------------------------------------------------------------- the sweep
class SweepRunError(RuntimeError):
    """A run of a sweep raised (other than diverging): ``.key`` names it; ``None`` if a
    worker process died (killed, out of memory), which fails every run it held."""

    def __init__(self, key, exc):
        import concurrent.futures as cf

        if isinstance(exc, cf.BrokenExecutor):
            key = None
            msg = ("a worker process died (killed, or out of memory) with runs in flight; "
                   "the rows written so far stay, a rerun resumes")
        else:
            msg = f"run {key} failed: {type(exc).__name__}: {exc}"
        super().__init__(msg)
        self.key = key


class SchedulerLostError(RuntimeError):
    """The dask scheduler went away mid-sweep (its futures were cancelled under us); the
    rows written so far stay, a rerun resumes."""


@dataclass(frozen=True)
class SweepReport:
    """What :func:`run_sweep` did: ``total`` runs in the spec, ``skipped`` (already in
    ``runs.csv``), ``done`` (run now), the folder ``out``, and the ``repairs`` made to it
    when it was opened (:func:`u2dmarkov.runs.folder.prepare_folder`)."""

    total: int
    skipped: int
    done: int
    out: Path
    repairs: tuple = ()


def run_sweep(spec, out, executor=None, *, progress=False, on_result=None) -> SweepReport:
    """Run every run of ``spec`` not yet in ``out/runs.csv`` (module docstring).

    Parameters
    ----------
    spec : SweepSpec, dict or path
        A spec, its table, or a ``.toml``/``.json`` file.
    out : path
        The sweep folder (created; checked before any work).
    executor : concurrent.futures.Executor or distributed.Client, optional
        Where the runs go: any executor (:func:`local_pool`, a ``ProcessPoolExecutor``,
        ``distributed.Client.get_executor()``, ...) or a ``distributed.Client`` itself,
        whose futures are then all cancelled on the cluster in one call if the sweep stops
        early (module docstring); ``None`` runs them here, one after the other.  The
        executor is not shut down here.
    progress : bool
        A progress bar on stderr.
    on_result : callable, optional
        ``on_result(result)`` after each run's row is written (``result`` as returned by
        :func:`run_task`).

    Returns
    -------
    SweepReport

    Raises
    ------
    ValueError
        A bad spec, a bad folder, or a folder holding an incomparable sweep.
    SweepRunError
        A run failed (the rows of finished runs stay; a rerun resumes).
    SchedulerLostError
        The dask scheduler went away.
    u2dmarkov.runs.folder.SweepWriteError
        A file of the folder could not be written (a full disk); no file is damaged.
    """
    from ..util.progress import progress as bar_of

    spec = _as_spec(spec)
    folder = prepare_folder(out, spec)
    out, header, runs = folder.out, spec.columns(), spec.runs()
    todo = [r for r in runs if r.key not in folder.keys]
    bar = bar_of(range(0), "sweep", total=len(todo), enable=progress)
    if executor is None:
        results = _results_here(todo, spec)
    elif _is_dask_client(executor):
        results = _results_on_dask(executor, todo, spec)
    else:
        results = _results_on(executor, todo, spec)
    try:
        for result in results:
            write_result(out, header, result)
            bar.update(1)
            if on_result is not None:
                on_result(result)
    finally:
        results.close()        # now, not when the traceback goes: cancel, unpin BLAS
        bar.close()
    return SweepReport(len(runs), len(runs) - len(todo), len(todo), out, folder.repairs)


def _as_spec(spec) -> SweepSpec:
    if isinstance(spec, (str, os.PathLike)):
        return load_spec(spec)
    if isinstance(spec, dict):
        return SweepSpec.from_dict(spec)
    if not isinstance(spec, SweepSpec):
        raise TypeError(f"spec must be a SweepSpec, a dict or a path, got "
                        f"{type(spec).__name__}")
    return spec


def _results_here(todo, spec):
    """The results of the runs ``todo``, run here one after the other, in order."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):      # restored here when the sweep ends
        for r in todo:
            try:
                result = run_task(r.task(spec))
            except Exception as exc:  # noqa: BLE001 -- named, then re-raised
                raise SweepRunError(r.key, exc) from exc
            yield result


def _results_on(executor, todo, spec):
    """The results of the runs ``todo`` on ``executor``, as they finish; the runs not
    started are cancelled when the caller stops (a failed run, an interrupt)."""
    import concurrent.futures as cf

    from ..util.signals import deferred

    futures = {}
    try:
        with deferred():     # a signal while a worker process starts: its own traceback
            for r in todo:
                futures[executor.submit(run_task, r.task(spec))] = r
        for f in cf.as_completed(futures):
            try:
                result = f.result()
            except Exception as exc:  # noqa: BLE001 -- named, then re-raised
                raise SweepRunError(futures[f].key, exc) from exc
            yield result
    finally:
        for f in futures:
            f.cancel()


def _is_dask_client(executor) -> bool:
    return (type(executor).__module__.split(".")[0] == "distributed"
            and callable(getattr(executor, "cancel", None))
            and callable(getattr(executor, "submit", None)))


def _results_on_dask(client, todo, spec):
    """The results of the runs ``todo`` on a ``distributed.Client``, as they finish.  When
    the caller stops (a failed run, an interrupt) every future still held is cancelled on
    the cluster in one call; a future cancelled by nobody here means the scheduler is
    gone (:class:`SchedulerLostError`)."""
    import uuid

    from distributed import as_completed

    from ..util.signals import deferred

    tag = uuid.uuid4().hex[:8]
    futures = {}
    try:
        with deferred():          # every future submitted is in the dict, to be cancelled
            for r in todo:
                futures[client.submit(run_task, r.task(spec), key=f"u2dmarkov-{r.key}-{tag}",
                                      pure=False)] = r
        for f in as_completed(list(futures)):
            run = futures.pop(f)
            if f.status == "cancelled":
                raise SchedulerLostError(
                    f"lost the dask scheduler, or it cancelled this sweep's runs "
                    f"({len(futures) + 1} unfinished); the rows written so far stay, a "
                    "rerun resumes")
            try:
                result = f.result()
            except Exception as exc:  # noqa: BLE001 -- named, then re-raised
                raise SweepRunError(run.key, exc) from exc
            f.release()
            yield result
    finally:
        if futures and client.status == "running":
            try:
                client.cancel(list(futures), force=True)
            except Exception:  # noqa: BLE001 -- the scheduler may be gone: nothing to cancel
                pass


# --------------------------------------------------------------------------- the local pool
def local_pool(workers):
    """A pool of ``workers`` local processes for :func:`run_sweep` that never outlives this
    process (module docstring, *Stopping*): ``spawn`` workers that ignore SIGINT and die
    with their parent.  Submit from one thread (the workers start at the first submits,
    and Linux ties ``PR_SET_PDEATHSIG`` to the thread that started them); end it with
    :func:`stop_pool`.

    Examples
    --------
    >>> pool = local_pool(1)
    >>> pool.submit(sum, [1, 2]).result()
    3
    >>> stop_pool(pool)
    """
    import concurrent.futures as cf
    import multiprocessing

    from ..util.checks import as_int

    workers = as_int(workers, "workers", 1)
    return cf.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                                  initializer=pool_worker_init, initargs=(os.getpid(),))


def stop_pool(executor, kill=False):
    """Shut a process pool down and wait for its workers; ``kill=True`` first kills them
    (SIGKILL: an interrupt or a failed run; what they were running is lost, nothing they
    held is written) and cancels the work not started."""
    if kill:
        procs = list((getattr(executor, "_processes", None) or {}).values())
        _drop_cancelled(executor)
        killer = getattr(executor, "kill_workers", None)       # Python >= 3.14
        if killer is not None:
            killer()
        for proc in procs:
            try:
                proc.kill()
            except (OSError, ValueError, AttributeError):
                pass                                           # already gone
    executor.shutdown(wait=True, cancel_futures=kill)


def _drop_cancelled(executor, limit=2.0):
    """Let a ``ProcessPoolExecutor`` drop its cancelled work items before its workers are
    killed: a broken pool sets an exception on every item still pending, and on one the
    sweep cancelled that raises ``InvalidStateError`` in the pool's thread (a traceback;
    CPython 3.11).  ``shutdown(cancel_futures=True)`` has the pool's manager thread drop
    them; this waits (at most ``limit`` s) until it has."""
    manager = getattr(executor, "_executor_manager_thread", None)
    executor.shutdown(wait=False, cancel_futures=True)
    t0 = time.monotonic()
    while manager is not None and manager.is_alive() and time.monotonic() - t0 < limit:
        try:
            items = list(getattr(manager, "pending_work_items", {}).values())
        except RuntimeError:                                   # changed while listed
            continue
        if not any(item.future.cancelled() for item in items):
            return
        time.sleep(0.01)


def pool_worker_init(parent):
    """Initializer of a :func:`local_pool` worker (public for the ``spawn`` start method;
    not for direct use): ignore SIGINT and die with the parent process ``parent``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)        # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):
            pass                                               # the thread below suffices
    if os.getppid() != parent:                                 # it died before the prctl
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True,
                     name="u2dmarkov-parent-watch").start()


def _watch_parent(parent):
    while os.getppid() == parent:
        time.sleep(PARENT_POLL_S)
    os._exit(1)
