"""Issue 15's sweep part: nothing lost, nothing left running, one line per error.

* processes: SIGINT, SIGTERM and kill -9 at random moments of a tiny ``u2dmarkov sweep
  --workers 2``, then the whole process tree read from /proc (no descendant left), and a
  resume gives the complete, duplicate-free table; Ctrl-C while the pool shuts down; a
  dask sweep that is interrupted (its runs stop on the workers) or loses its scheduler;
* the run folder validated when opened: a missing last newline, rows cut short, a NUL
  line, duplicates, deleted or truncated curves, a BOM, CRLF, garbage;
* sizes refused before any work (n_uavs, the lattice, the tables, seeds, episodes), a
  JSON spec with a key given twice, and a full disk (a tmpfs in a private mount
  namespace).
"""
import csv
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import textwrap
import time
import tracemalloc
import warnings
from pathlib import Path

import pytest

from u2dmarkov.runs import execute as E, folder as F, spec as SP

#: Quick fixed-policy runs (no curves): folder tests that need many rows.
FIXED = {"algos": ["hover", "to-target"], "seeds": 1, "topology_seeds": 6, "episodes": 1,
         "max_cycles": 3, "params": {"n_uavs": 2, "cell_radius": 60.0}}
#: Learners with curves and a fixed policy: 10 short runs (the signal tests, the curves).
LEARN = {"algos": ["dqn", "iql", "hover"], "seeds": 2, "topology_seeds": 2, "episodes": 30,
         "max_cycles": 4, "hidden": 0, "eval_every": 10,
         "params": {"n_uavs": 2, "cell_radius": 60.0}}
TIMES = ("train_seconds", "seconds", "cpu_seconds")


def _toml(spec):
    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        return repr(v)
    lines = [f"{k} = {val(v)}" for k, v in spec.items()
             if v is not None and not isinstance(v, dict)]
    for table in ("cross", "params"):
        if table in spec:
            lines += [f"[{table}]"] + [f"{k} = {val(v)}" for k, v in spec[table].items()]
    return "\n".join(lines) + "\n"


def _spec_file(folder, spec, name="spec.toml"):
    path = Path(folder) / name
    path.write_text(_toml(spec))
    return path


def _rows(folder):
    """runs.csv as {key: row without the times}; asserts every row is whole and unique."""
    with open(Path(folder) / F.RUNS, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    keys = [r["key"] for r in rows]
    assert len(keys) == len(set(keys)), "duplicate rows"
    assert all(None not in r and None not in r.values() for r in rows), "a partial row"
    return {r["key"]: {k: v for k, v in r.items() if k not in TIMES} for r in rows}


def _cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "u2dmarkov", *map(str, args)],
                          capture_output=True, text=True, timeout=600, **kw)


@pytest.fixture(scope="module")
def fixed_ref(tmp_path_factory):
    out = tmp_path_factory.mktemp("fixed_ref")
    assert E.run_sweep(FIXED, out).done == 12
    return out


@pytest.fixture(scope="module")
def learn_ref(tmp_path_factory):
    out = tmp_path_factory.mktemp("learn_ref")
    assert E.run_sweep(LEARN, out).done == 10
    return out


# ----------------------------------------------------------------------------- processes
def _session(sid):
    """Live processes of session ``sid`` (a command started with start_new_session:
    its pool workers and resource tracker keep the session even once orphaned)."""
    found = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            stat = Path(f"/proc/{d}/stat").read_text()
        except OSError:
            continue
        state, _ppid, _pgrp, session = stat[stat.rindex(")") + 2:].split()[:4]
        if int(session) == sid and state != "Z":
            found.append(int(d))
    return found


def _left_after(sid, limit=15.0):
    """The session's processes still alive after up to ``limit`` s (polled)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < limit:
        left = _session(sid)
        if not left:
            return []
        time.sleep(0.1)
    return _session(sid)


#: Every process group a test starts, killed when the test ends (a test that fails must
#: not leave a hung sweep and its workers behind).
_GROUPS = []


@pytest.fixture(autouse=True)
def _kill_leftovers():
    yield
    while _GROUPS:
        try:
            os.killpg(_GROUPS.pop(), signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass


def _popen(argv):
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    _GROUPS.append(proc.pid)
    return proc


def _finish(proc, timeout, what):
    """``(stdout, stderr)`` of ``proc``; its group killed and the test failed if it hangs."""
    try:
        return proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"the sweep hung after {what}")


def _sweep_proc(spec, out, *extra):
    return _popen([sys.executable, "-m", "u2dmarkov", "sweep", str(spec), "--out", str(out),
                   "--quiet", *map(str, extra)])


needs_proc = pytest.mark.skipif(not Path("/proc/self/stat").is_file(),
                                reason="reads the process tree from /proc (Linux)")


@needs_proc
def test_signals_at_random_moments_leave_no_process_and_a_resume_completes(learn_ref,
                                                                          tmp_path):
    """SIGINT and SIGTERM to the main process alone, and kill -9 of it, each at a random
    moment once the command runs (the folder checked: then workers start, runs are in
    flight, rows are written): one line and 130 / 143 within seconds, and no process of
    the command left (workers, resource tracker) a few seconds later; then a resume
    completes the table, no row twice.  (The moments before the command starts -- the
    interpreter importing ``u2dmarkov.cli.main`` -- are not the sweep's; a trial whose
    sweep had finished -- its summary printed: a signal in the interpreter's last instant,
    after it restored the default handlers, ends it by that signal -- starts over.)"""
    rng = random.Random(15)
    spec = _spec_file(tmp_path, LEARN)
    out = tmp_path / "out"
    for sig in (signal.SIGKILL, signal.SIGINT, signal.SIGTERM):
        before = out.stat().st_mtime_ns if out.is_dir() else None
        proc = _sweep_proc(spec, out, "--workers", 2)
        assert _poll(lambda: out.is_dir() and out.stat().st_mtime_ns != before, 120)
        delay = rng.uniform(0.0, 4.0)
        time.sleep(delay)
        os.kill(proc.pid, sig)
        out_text, err = _finish(proc, 60, sig.name)
        left = _left_after(proc.pid)
        if left:
            os.killpg(proc.pid, signal.SIGKILL)
        assert not left, f"processes left after {sig.name}: {left}"
        if "runs in the spec" in out_text:     # it finished before the signal: start over
            shutil.rmtree(out)
            continue
        if sig == signal.SIGINT:
            assert (proc.returncode, err.strip()) == (130, "u2dmarkov: interrupted"), \
                (delay, sorted(p.name for p in out.iterdir()))
        elif sig == signal.SIGTERM:
            assert (proc.returncode, err.strip()) == (143, "u2dmarkov: terminated (SIGTERM)")
        else:
            assert proc.returncode == -signal.SIGKILL
        if (out / F.RUNS).is_file():
            partial = _rows(out)
            ref = _rows(learn_ref)
            assert all(partial[k] == ref[k] for k in partial)
    r = _cli("sweep", spec, "--out", out, "--workers", 2, "--quiet")
    assert r.returncode == 0, r.stderr
    assert _rows(out) == _rows(learn_ref)
    assert not [p for p in out.rglob("*.tmp")]


#: Drivers that send the sweep a signal at a precise moment.  ``shutdown``: while the
#: pool's workers are joined at the end (from the pool's manager thread as it joins
#: them), twice, as an impatient Ctrl-C does; ``spawn``: while the first worker process
#: is being started (cut there, the child printed a traceback of its own, or the
#: interpreter's exit waited for it forever); ``import``: while the command imports the
#: sweep's modules.
MOMENTS = {
    "shutdown": """
        import concurrent.futures.process as P
        join = P._ExecutorManagerThread.join_executor_internals
        def hooked(self):
            os.kill(os.getpid(), SIG)
            time.sleep(0.05)
            os.kill(os.getpid(), SIG)
            time.sleep(1.0)
            return join(self)
        P._ExecutorManagerThread.join_executor_internals = hooked
        """,
    "spawn": """
        import multiprocessing.util as U
        spawn = U.spawnv_passfds
        def hooked(path, args, passfds):
            pid = spawn(path, args, passfds)
            if "spawn_main" in repr(args) and not getattr(hooked, "done", False):
                hooked.done = True
                os.kill(os.getpid(), SIG)
                time.sleep(0.5)
            return pid
        U.spawnv_passfds = hooked
        """,
    "import": """
        class Hook:
            def find_spec(self, name, path=None, target=None):
                if name == "scipy.sparse":
                    os.kill(os.getpid(), SIG)
                    time.sleep(0.5)
                return None
        sys.meta_path.insert(0, Hook())
        """}


@needs_proc
@pytest.mark.parametrize("moment, sig, code, line", [
    ("shutdown", signal.SIGINT, 130, "u2dmarkov: interrupted"),
    ("spawn", signal.SIGINT, 130, "u2dmarkov: interrupted"),
    ("import", signal.SIGTERM, 143, "u2dmarkov: terminated (SIGTERM)")])
def test_a_signal_at_a_precise_moment_is_one_line(tmp_path, moment, sig, code, line):
    """SIGINT (Ctrl-C) or SIGTERM while the pool shuts down, or while the command imports
    its modules: one line and 130 / 143, no traceback, no process left -- not a traceback
    at interpreter exit with status 0, nor death by SIGINT after the message."""
    spec = _spec_file(tmp_path, {**FIXED, "topology_seeds": 1})
    driver = "import os, signal, sys, time\nSIG = signal." + sig.name + "\n" + \
        textwrap.dedent(MOMENTS[moment]) + textwrap.dedent(f"""
        from u2dmarkov.cli.main import main
        sys.exit(main(["sweep", {str(spec)!r}, "--out", {str(tmp_path / "out")!r},
                       "--workers", "1", "--quiet"]))
        """)
    proc = _popen([sys.executable, "-c", driver])
    _, err = _finish(proc, 120, f"{sig.name} at {moment}")
    assert not _left_after(proc.pid)
    assert (proc.returncode, err.strip()) == (code, line)


def _dask_cluster(tmp_path):
    """A scheduler and a one-thread worker as processes of their own (so that the
    scheduler can be killed), and a client of the test."""
    distributed = pytest.importorskip("distributed")
    file = tmp_path / "scheduler.json"
    log = open(tmp_path / "scheduler.log", "w")
    sched = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler",
                              "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                              "--scheduler-file", str(file)], stdout=log, stderr=log,
                             start_new_session=True)
    t0 = time.monotonic()
    while not file.is_file() and time.monotonic() - t0 < 60:
        time.sleep(0.1)
    workers = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker",
                                "--scheduler-file", str(file), "--nworkers", "1",
                                "--nthreads", "1", "--no-dashboard"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                               start_new_session=True)
    client = distributed.Client(scheduler_file=str(file), timeout=60)
    client.wait_for_workers(1, timeout=120)
    return sched, workers, client, client.scheduler.address


def _executing(client):
    return sum(client.run(lambda dask_worker: len(dask_worker.state.executing)).values())


def _poll(predicate, limit):
    t0 = time.monotonic()
    while time.monotonic() - t0 < limit:
        if predicate():
            return True
        time.sleep(0.2)
    return False


@needs_proc
def test_a_dask_sweep_stops_its_runs_on_the_cluster_and_a_lost_scheduler_is_one_line(
        tmp_path):
    """SIGINT to a dask sweep: 130 and one line; its futures are cancelled on the cluster
    and the runs that were executing stop (within an episode), and the scheduler logs no
    CommClosedError for the client.  Then a sweep whose scheduler is killed: one line
    (exit 1) that blames no run, and no process of the command left."""
    spec = _spec_file(tmp_path, {**LEARN, "algos": ["dqn"], "seeds": 4, "topology_seeds": 1,
                                 "episodes": 200_000, "eval_every": None})
    sched, workers, client, address = _dask_cluster(tmp_path)
    try:
        proc = _sweep_proc(spec, tmp_path / "out", "--scheduler", address)
        assert _poll(lambda: _executing(client) == 1, 120), "the runs never started"
        os.kill(proc.pid, signal.SIGINT)
        _, err = _finish(proc, 60, "SIGINT")
        assert (proc.returncode, err.strip()) == (130, "u2dmarkov: interrupted")
        assert not _left_after(proc.pid)
        assert _poll(lambda: _executing(client) == 0, 60), "cancelled runs kept computing"
        assert _poll(lambda: client.run_on_scheduler(
            lambda dask_scheduler: len(dask_scheduler.tasks)) == 0, 30)
        time.sleep(1.0)                         # what the scheduler logs after the close
        log = (tmp_path / "scheduler.log").read_text()
        assert "CommClosedError" not in log and "Traceback" not in log, log[-3000:]

        proc = _sweep_proc(spec, tmp_path / "out", "--scheduler", address)
        assert _poll(lambda: _executing(client) == 1, 120), "the runs never started"
        client.close()
        os.killpg(sched.pid, signal.SIGKILL)
        _, err = _finish(proc, 120, "the scheduler was killed")
        assert proc.returncode == 1, err
        assert len(err.strip().splitlines()) == 1, err
        assert err.startswith("u2dmarkov: error: lost the dask scheduler"), err
        assert not _left_after(proc.pid)
    finally:
        client.close()
        for p in (sched, workers):
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            p.wait(timeout=60)


def test_a_dead_worker_blames_no_run():
    import concurrent.futures.process as P

    exc = E.SweepRunError("dqn-t0-s0", P.BrokenProcessPool("terminated abruptly"))
    assert exc.key is None and str(exc).startswith("a worker process died")


def test_local_pool_workers_ignore_sigint_and_watch_their_parent():
    pool = E.local_pool(1)
    try:
        assert pool.submit(signal.getsignal, signal.SIGINT).result() == signal.SIG_IGN
        names = pool.submit(eval, "[t.name for t in __import__('threading').enumerate()]")
        assert "u2dmarkov-parent-watch" in names.result()
    finally:
        E.stop_pool(pool, kill=True)


# ----------------------------------------------------------------------------- the folder
def _copy(ref, out):
    shutil.copytree(ref, out, dirs_exist_ok=True)


def _damage(out, edit):
    path = out / F.RUNS
    path.write_bytes(edit(path.read_bytes()))


def _resume(spec, out):
    """run_sweep into ``out`` again: the report."""
    return E.run_sweep(spec, out)


def test_a_last_row_without_its_newline_is_repaired_not_glued(fixed_ref, tmp_path):
    E.run_sweep({**FIXED, "topology_seeds": 3}, tmp_path)
    _damage(tmp_path, lambda b: b.rstrip(b"\n"))
    report = _resume(FIXED, tmp_path)
    assert _rows(tmp_path) == _rows(fixed_ref)             # no row glued onto another
    assert (report.skipped, report.done) == (6, 6)
    assert any("missing newline added" in r for r in report.repairs)


def test_a_partial_last_row_is_set_aside_and_its_run_rerun(fixed_ref, tmp_path):
    _copy(fixed_ref, tmp_path)
    data = (tmp_path / F.RUNS).read_bytes()
    last = data.rstrip(b"\n").rsplit(b"\n", 1)[1]
    _damage(tmp_path, lambda b: b[:len(b) - len(last) // 2 - 1])   # cut mid-row, no newline
    report = _resume(FIXED, tmp_path)
    assert (report.skipped, report.done) == (11, 1)
    assert _rows(tmp_path) == _rows(fixed_ref)
    kept = (tmp_path / F.DAMAGED).read_bytes()
    assert last[:len(last) - len(last) // 2] in kept and b"incomplete row" in kept


@pytest.mark.parametrize("damage, why", [
    (lambda line: line[:line.rindex(b",")] + b"\n", "incomplete row"),       # a field short
    (lambda line: b"\x00\n", "a NUL byte"),
    (lambda line: line.replace(b",ok,", b",okay,") + b"\n", "status 'okay'"),
    (lambda line: line.replace(b",0,0,ok,", b",0,x0,ok,") + b"\n", "is not an integer"),
    (lambda line: line.replace(b"hover-t", b"hover-T", 1) + b"\n", "is not the key"),
    (lambda line: line[:40] + b"\xff\xfe" + line[40:] + b"\n", "not UTF-8"),
])
def test_a_row_that_is_not_whole_is_not_finished(fixed_ref, tmp_path, damage, why):
    """A row cut short, a NUL line, a bad status, an unparsable number, a key that is not
    its fields', bytes that are not UTF-8: not finished -- set aside (kept in
    runs.damaged.txt) and its run rerun; the table ends with every row whole."""
    _copy(fixed_ref, tmp_path)
    lines = (tmp_path / F.RUNS).read_bytes().splitlines(keepends=True)
    victim = lines[3].rstrip(b"\n")
    lines[3] = damage(victim)
    (tmp_path / F.RUNS).write_bytes(b"".join(lines))
    assert len(F.finished_keys(tmp_path / F.RUNS)) == 11
    report = _resume(FIXED, tmp_path)
    assert report.done == 1, report
    assert _rows(tmp_path) == _rows(fixed_ref)
    assert any(why in r and "line 4" in r for r in report.repairs), report.repairs
    assert why.encode() in (tmp_path / F.DAMAGED).read_bytes()


def test_a_duplicated_row_is_set_aside(fixed_ref, tmp_path):
    _copy(fixed_ref, tmp_path)
    lines = (tmp_path / F.RUNS).read_bytes().splitlines(keepends=True)
    (tmp_path / F.RUNS).write_bytes(b"".join(lines + [lines[2]]))
    report = _resume(FIXED, tmp_path)
    assert _rows(tmp_path) == _rows(fixed_ref)
    assert report.done == 0 and any("a second row" in r for r in report.repairs)


def test_deleted_or_truncated_curves_are_noticed_and_rerun(learn_ref, tmp_path):
    _copy(learn_ref, tmp_path)
    curves = sorted((tmp_path / F.RUNS_DIR).glob(f"*/{F.CURVE}"))
    assert len(curves) == 8
    curves[0].unlink()
    data = curves[1].read_bytes()
    curves[1].write_bytes(data[:len(data) // 2])                  # cut mid-line
    curves[2].write_bytes(data[:data.index(b"\n", len(data) // 2) + 1])   # whole lines, too few
    report = _resume(LEARN, tmp_path)
    assert report.done == 3, report
    assert _rows(tmp_path) == _rows(learn_ref)
    assert any("3 row(s) set aside" in r for r in report.repairs), report.repairs
    for c in curves[:3]:
        key = c.parent.name
        assert c.read_bytes() == (learn_ref / F.RUNS_DIR / key / F.CURVE).read_bytes()


def test_a_bom_and_crlf_from_a_spreadsheet_are_accepted(fixed_ref, tmp_path):
    _copy(fixed_ref, tmp_path)
    _damage(tmp_path, lambda b: b"\xef\xbb\xbf" + b.replace(b"\n", b"\r\n"))
    assert len(F.read_runs(tmp_path)) == 12
    report = _resume(FIXED, tmp_path)
    assert (report.skipped, report.done) == (12, 0)
    assert _rows(tmp_path) == _rows(fixed_ref)
    assert any("byte-order mark" in r for r in report.repairs)
    assert not (tmp_path / F.RUNS).read_bytes().startswith(b"\xef\xbb\xbf")


def test_a_garbage_runs_table_is_one_line_naming_the_file_and_line(fixed_ref, tmp_path):
    spec = _spec_file(tmp_path, FIXED)
    out = tmp_path / "out"
    _copy(fixed_ref, out)
    for garbage in (b"not,a,sweep\n1,2,3\n", b"\xff\xfe\x00k\x00e\x00y\x00",
                    b"\x00\x01garbage\xff\n"):
        (out / F.RUNS).write_bytes(garbage)
        with pytest.raises(ValueError, match=rf"^'{out / F.RUNS}' line 1"):
            E.run_sweep(FIXED, out)
        assert (out / F.RUNS).read_bytes() == garbage          # refused, not touched
    r = _cli("sweep", spec, "--out", out, "--workers", 1, "--quiet")
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1, r.stderr
    assert r.stderr.startswith(f"u2dmarkov: error: '{out / F.RUNS}' line 1 "), r.stderr


def test_read_runs_skips_rows_that_are_not_whole_with_a_warning(fixed_ref, tmp_path):
    _copy(fixed_ref, tmp_path)
    _damage(tmp_path, lambda b: b + b"hover-t9,hov")
    with pytest.warns(UserWarning, match="line 14: incomplete row"):
        rows = F.read_runs(tmp_path)
    assert len(rows) == 12
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert len(F.read_runs(fixed_ref)) == 12


# ----------------------------------------------------------------------------- sizes
@pytest.mark.parametrize("change, message", [
    ({"params": {"n_uavs": 100_000}}, "params: n_uavs = 100000 is over MAX_UAVS = 100"),
    ({"cross": {"n_uavs": [2, 100_000]}, "params": {}},
     "cross n_uavs=100000: n_uavs = 100000 is over"),
    ({"cross": {"cell_radius": [60.0, 1e308]}, "params": {"n_uavs": 2}},
     r"cross cell_radius=1e\+308: Params.cell_radius must be in \(0, 10000\]"),
    ({"cross": {"cell_radius": [60.0, 10000.0]}, "params": {"n_uavs": 2, "delta": 3.0}},
     r"cross cell_radius=10000.0: the lattice .* over LATTICE_MAX_POINTS"),
    ({"params": {"n_uavs": 2, "delta": 0.001}}, "params: the lattice .* over LATTICE_MAX_POINTS = 50,000,000"),
    ({"params": {"n_uavs": 60, "cell_radius": 2000.0}}, "params: the env's per-move tables .* ENV_MAX_TABLE_BYTES = 2 GiB"),
    ({"params": {"n_uavs": 2, "t_trans": 100_000}}, "params: .*t_trans = 100000.* ENV_MAX_TABLE_BYTES"),
    ({"max_cycles": 10 ** 9}, r"max_cycles must be an integer in \[1, 1000\]"),
    ({"episodes": 10 ** 12}, r"episodes must be an integer in \[1, 1000000\]"),
    ({"episodes": None, "budget": 3 * 10 ** 12}, "budget must be at most MAX_EPISODES"),
    ({"seeds": 10 ** 12}, "seeds must be at most 100000 seeds"),
    ({"topology_seeds": list(range(100_001))}, "topology_seeds must be at most 100000"),
])
def test_sizes_without_a_limit_are_refused_before_any_work(change, message):
    spec = {**FIXED, **change}
    spec = {k: v for k, v in spec.items() if v is not None}
    with pytest.raises(ValueError, match=f"^spec: {message}"):
        SP.SweepSpec.from_dict(spec)


def test_the_seed_count_is_checked_before_the_seeds_are_listed():
    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match="MAX_RUNS"):
            SP.SweepSpec.from_dict({**FIXED, "seeds": 10 ** 7})
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 20 * 2 ** 20, peak                # a tuple of 10^7 seeds is ~360 MB


def test_the_help_states_the_limits():
    from u2dmarkov.cli.sweep import SPEC_HELP

    assert (f"limits: {SP.MAX_RUNS} runs, n_uavs <= {SP.MAX_UAVS}, max_cycles <= "
            f"{SP.MAX_CYCLES}, episodes <= {SP.MAX_EPISODES}, ") in SPEC_HELP


def test_cli_refuses_a_huge_spec_in_one_line_before_touching_out(tmp_path):
    spec = _spec_file(tmp_path, {**FIXED, "params": {"n_uavs": 100_000}})
    r = _cli("sweep", spec, "--out", tmp_path / "out")
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "MAX_UAVS" in r.stderr and not (tmp_path / "out").exists()


def test_a_key_given_twice_is_refused_in_json_and_toml(tmp_path):
    body = json.dumps(FIXED)[1:-1]
    path = tmp_path / "spec.json"
    path.write_text('{"seeds": 3, ' + body + "}")
    with pytest.raises(ValueError, match="key 'seeds' appears twice"):
        SP.load_spec(path)
    path.write_text('{' + body.replace('"n_uavs": 2', '"n_uavs": 2, "n_uavs": 5') + "}")
    with pytest.raises(ValueError, match="key 'n_uavs' appears twice"):
        SP.load_spec(path)
    toml = tmp_path / "spec.toml"
    toml.write_text("seeds = 3\n" + _toml(FIXED))
    with pytest.raises(ValueError, match="not valid TOML: .*line"):
        SP.load_spec(toml)


# ----------------------------------------------------------------------------- full disk
def _namespace_cmd(probe_dir):
    """``unshare`` arguments that give a private mount namespace in which a tmpfs can be
    mounted (as root, or as an unprivileged user's mapped root), or None."""
    if shutil.which("unshare") is None:
        return None
    probe_dir.mkdir()
    for cmd in (["unshare", "-m"], ["unshare", "-r", "-m"]):
        probe = subprocess.run(cmd + ["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs",
                                      str(probe_dir)], capture_output=True, timeout=60)
        if probe.returncode == 0:
            return cmd
    return None


def test_a_full_disk_is_one_line_and_damages_nothing(fixed_ref, tmp_path):
    """A sweep into a 12 kB tmpfs (in a private mount namespace) runs out of space while
    writing runs.csv: one line naming the file, exit 1; the folder (copied out before the
    namespace goes) holds whole rows only and no temporary file, and a resume elsewhere
    completes it."""
    cmd = _namespace_cmd(tmp_path / "probe")
    if cmd is None:
        pytest.skip("no private mount namespace here (unshare -m and unshare -r -m both "
                    "refused: no CAP_SYS_ADMIN and no unprivileged user namespaces), so no "
                    "small tmpfs can be mounted to fill")
    spec = _spec_file(tmp_path, {**FIXED, "topology_seeds": 40})
    mnt, copy = tmp_path / "mnt", tmp_path / "copy"
    mnt.mkdir()
    script = (f'mount -t tmpfs -o size=12k tmpfs "{mnt}" && '
              f'"{sys.executable}" -m u2dmarkov sweep "{spec}" --out "{mnt}/out" --workers 1 '
              f'--quiet 2> "{tmp_path}/err"; echo $? > "{tmp_path}/rc"; '
              f'cp -a "{mnt}/out" "{copy}"')
    proc = _popen(cmd + ["sh", "-c", script])
    _finish(proc, 600, "the disk filled")
    assert proc.returncode == 0
    rc = int((tmp_path / "rc").read_text())
    err = (tmp_path / "err").read_text()
    assert rc == 1 and err.count("\n") == 1, err
    assert err.startswith(f"u2dmarkov: error: cannot write '{mnt}/out/") and \
        "No space left on device" in err, err
    partial = _rows(copy)
    assert 0 < len(partial) < 80
    assert not list(copy.rglob("*.tmp"))
    E.run_sweep({**FIXED, "topology_seeds": 40}, copy)
    full = _rows(copy)
    assert len(full) == 80 and all(full[k] == v for k, v in partial.items())
