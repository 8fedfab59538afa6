"""Tests of the sweep runner (u2dmarkov.runs: spec, execute, folder; ``u2dmarkov sweep``): the
spec, run seeds, resuming, atomic rows under kill -9 and concurrency, exploitability, and a
dask cluster."""
import concurrent.futures as cf
import csv
import itertools
import json
import multiprocessing
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import u2dmarkov as um
from u2dmarkov.runs import execute as E, folder as F, spec as SP
from u2dmarkov.game.env import LatticeEnv
from u2dmarkov.game.lattice import HOVER
from u2dmarkov.game.equilibrium import exploitability

#: A sweep small enough for CI (N = 2, 100 m cell, C = 4 cycles, 10 episodes): 16 runs
#: with every kind of algo, two K and the exploitability, ~1 s of work.
TINY = {"algos": ["dqn", "pg", "iql", "hover", "to-target"], "seeds": 2,
        "topology_seeds": [0], "episodes": 10, "max_cycles": 4, "hidden": 0,
        "exploitability": True, "eval_every": 5,
        "cross": {"n_subchannels": [1, 2]}, "params": {"n_uavs": 2, "cell_radius": 100.0}}
#: Columns that differ between two runs of the same spec (wall times).
TIME_COLUMNS = ["train_seconds", "seconds", "cpu_seconds"]


def _toml(spec):
    """A spec as TOML text (what a user writes)."""
    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        return repr(v)
    lines = [f"{k} = {val(v)}" for k, v in spec.items() if not isinstance(v, dict)]
    for table in ("cross", "params"):
        if table in spec:
            lines.append(f"[{table}]")
            lines += [f"{k} = {val(v)}" for k, v in spec[table].items()]
    return "\n".join(lines) + "\n"


def _rows(folder):
    """runs.csv as {key: row without the time columns}."""
    with open(Path(folder) / F.RUNS, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {r["key"]: {k: v for k, v in r.items() if k not in TIME_COLUMNS} for r in rows}


def _cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "u2dmarkov", *map(str, args)],
                          capture_output=True, text=True, timeout=600, **kw)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The TINY sweep run here, serially: the reference every other way must equal."""
    out = tmp_path_factory.mktemp("reference")
    report = E.run_sweep(TINY, out)
    assert (report.total, report.skipped, report.done) == (16, 0, 16)
    return out


# ----------------------------------------------------------------------------- the spec
def test_spec_runs_keys_and_columns():
    spec = SP.SweepSpec.from_dict(TINY)
    runs = spec.runs()
    assert len(runs) == spec.n_runs == 16             # (3 learners x 2 seeds + 2 fixed) x 2 K
    assert len({r.key for r in runs}) == 16
    assert runs[0].key == "dqn-t0-s0-n_subchannels=1"
    assert [r.key for r in runs if r.algo == "hover"] == ["hover-t0-n_subchannels=1",
                                                          "hover-t0-n_subchannels=2"]
    assert spec.columns() == ["key", "algo", "seed", "topology_seed", "run_seed",
                              "n_subchannels", "episodes", "budget", "status",
                              "total_utility", "utility_uav_0", "utility_uav_1",
                              "exploitability", "train_seconds", "seconds", "cpu_seconds"]
    assert SP.SweepSpec.from_dict(spec.to_dict()) == spec
    budget = SP.SweepSpec.from_dict({**{k: v for k, v in TINY.items() if k != "episodes"},
                                     "budget": 40})
    assert budget.episodes == 10 and budget.budget == 40 and budget.runs() == runs
    task = [r for r in runs if r.algo == "iql"][0].task(spec)
    assert task["hidden"] is None and task["params"] == {"n_uavs": 2, "cell_radius": 100.0,
                                                         "n_subchannels": 1}


@pytest.mark.parametrize("change, key", [
    ({"sedes": 3}, "sedes is not a spec key"),
    ({"algos": None}, "algos must be a non-empty list"),
    ({"algos": ["dqn", "ppo"]}, r"algos has unknown value\(s\) \['ppo'\]"),
    ({"algos": ["dqn", "dqn"]}, "algos has repeated values"),
    ({"seeds": [0, 0]}, "seeds has repeated values"),
    ({"seeds": 0}, "seeds must be a count >= 1"),
    ({"topology_seeds": [-1]}, "topology_seeds must be a count >= 1 or a non-empty list"),
    ({"budget": 40}, "budget or episodes: give exactly one"),
    ({"episodes": 0}, r"episodes must be an integer in \[1, 1000000\]"),
    ({"episodes": 2.5}, r"episodes must be an integer in \[1, 1000000\]"),
    ({"max_cycles": 0}, r"max_cycles must be an integer in \[1, 1000\]"),
    ({"hidden": 2}, r"hidden must be a hidden-layer preset, one of \(0, 1, 3, 5\)"),
    ({"lr": 0.0}, r"lr must be in \(0, 1\]"),
    ({"exploitability": "yes"}, "exploitability must be true or false"),
    ({"eval_every": 0}, "eval_every must be an integer >= 1"),
    ({"params": {"n_uav": 2}}, r"params: unknown Params field\(s\) \['n_uav'\]"),
    ({"params": {"n_uavs": 0}}, "params: Params.n_uavs must be an integer >= 1"),
    ({"cross": {"k": [1]}}, "cross.k is neither a Params field nor one of hidden, lr"),
    ({"cross": {"n_subchannels": []}}, "cross.n_subchannels must be a non-empty list"),
    ({"cross": {"n_subchannels": [1, 1]}}, "cross.n_subchannels has repeated values"),
    ({"cross": {"n_uavs": [2]}}, "cross.n_uavs is also given as a fixed value"),
    ({"cross": {"hidden": [1]}}, "cross.hidden is also given as a fixed value"),
    ({"cross": {"fading": ["a b"]}}, "cross.fading value 'a b' must be letters"),
    ({"cross": {"lr": [2.0]}}, r"cross.lr must be in \(0, 1\], got 2.0 \(a learning rate"),
    ({"cross": {"h_start": [100.0, 200.0]}},
     "cross h_start=200.0: Params.h_start must be in"),
])
def test_spec_errors_name_the_key(change, key):
    bad = {**TINY, **change}
    if change.get("algos", 0) is None:
        bad["algos"] = []
    with pytest.raises(ValueError, match=f"^spec: {key}"):
        SP.SweepSpec.from_dict(bad)


def test_spec_missing_keys_and_size_bound():
    for key in ("algos", "seeds", "topology_seeds"):
        with pytest.raises(ValueError, match=f"spec: {key} is missing"):
            SP.SweepSpec.from_dict({k: v for k, v in TINY.items() if k != key})
    with pytest.raises(ValueError, match="budget must be a whole number of episodes"):
        SP.SweepSpec.from_dict({**{k: v for k, v in TINY.items() if k != "episodes"},
                                "budget": 42})
    with pytest.raises(ValueError, match="expands to 200,000 runs, over MAX_RUNS"):
        SP.SweepSpec.from_dict({**TINY, "algos": ["dqn"], "seeds": 1000,
                                "topology_seeds": 100})
    with pytest.raises(TypeError, match="spec must be a SweepSpec, a dict or a path"):
        E.run_sweep(["dqn"], "unused")


def test_cli_bad_spec_is_one_line_and_exit_2(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(_toml({**TINY, "seeds": [1, 1]}))
    r = _cli("sweep", spec, "--out", tmp_path / "o", "--workers", 1)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.strip().splitlines() == [
        f"u2dmarkov: error: spec {str(spec)!r}: seeds has repeated values: [1, 1]"]
    assert not (tmp_path / "o").exists()              # refused before any work
    spec.write_text(_toml(TINY))
    for args, msg in ((["--workers", 0], "--workers must be an integer in [1, 256], got 0"),
                      (["--scheduler", "localhost"], "--scheduler must look like tcp://"),
                      (["--workers", 1, "--scheduler", "tcp://127.0.0.1:1"],
                       "not allowed with argument")):
        r = _cli("sweep", spec, "--out", tmp_path / "o", *args)
        assert r.returncode == 2 and msg in r.stderr and len(r.stderr.splitlines()) == 1


# ----------------------------------------------------------------------------- seeds
def test_run_seed_is_a_pure_function_of_the_identity():
    a = SP.Run("dqn", 3, 1, (("n_subchannels", 2),))
    b = SP.Run("dqn", 3, 1, (("n_subchannels", 2),))
    assert a.run_seed == b.run_seed == SP.run_seed(a.identity)
    others = [SP.Run("dqn", 4, 1, (("n_subchannels", 2),)), SP.Run("pg", 3, 1, (("n_subchannels", 2),)),
              SP.Run("dqn", 3, 0, (("n_subchannels", 2),)), SP.Run("dqn", 3, 1, (("n_subchannels", 3),))]
    seeds = {r.run_seed for r in others} | {a.run_seed}
    assert len(seeds) == 5 and all(0 <= s < 2 ** 32 for s in seeds)
    assert SP.Run("hover", None, 1).run_seed is None


def test_sub_sweep_on_a_process_pool_gives_the_same_rows(reference, tmp_path):
    """Order independence: a sub-sweep (other seeds, algos and K listed, in another order)
    on a 2-process pool with cold workers equals the serial full sweep row for row."""
    sub = {**TINY, "algos": ["to-target", "pg", "dqn"], "seeds": [1],
           "cross": {"n_subchannels": [2]}}
    with cf.ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as ex:
        report = E.run_sweep(sub, tmp_path, ex)
    assert report.done == 3
    got, ref = _rows(tmp_path), _rows(reference)
    assert set(got) == {"to-target-t0-n_subchannels=2", "pg-t0-s1-n_subchannels=2",
                        "dqn-t0-s1-n_subchannels=2"}
    for key, row in got.items():
        assert row == ref[key]


def test_a_thread_pool_gives_the_same_rows(reference, tmp_path):
    """Tasks in threads of one process (as on a dask worker with several threads): each
    thread has its own cached envs, and the rows equal the serial ones."""
    with cf.ThreadPoolExecutor(2) as ex:
        assert E.run_sweep(TINY, tmp_path, ex).done == 16
    assert _rows(tmp_path) == _rows(reference)


@pytest.mark.parametrize("algo", ["dqn", "pg", "iql"])
def test_a_row_is_reproduced_by_u2dmarkov_train_with_its_run_seed(reference, algo, tmp_path,
                                                                   capsys):
    """The recorded run_seed repeats the run outside the sweep, as the module docstring
    says: `u2dmarkov train --algo A --seed RUN_SEED --topology-seed T --episodes E` (the
    spec's settings as options), on a fresh env without precomputed tables."""
    from u2dmarkov.cli.main import main

    row = F.read_runs(reference)
    row = row[(row.algo == algo) & (row.n_subchannels == 2)].iloc[1]
    argv = ["train", "--algo", algo, "--seed", str(int(row.run_seed)), "--topology-seed", "0",
            "--episodes", "10", "--max-cycles", "4", "--n-uavs", "2", "--cell-radius", "100",
            "--n-subchannels", "2", "--out", str(tmp_path / "run"), "--quiet"]
    if algo != "iql":
        argv += ["--hidden", "0"]
    assert main(argv) == 0
    meta = json.loads((tmp_path / "run" / "checkpoint.json").read_text())
    result = meta["result"]
    assert result["total_utility"] == row.total_utility
    assert result["utilities"] == [row.utility_uav_0, row.utility_uav_1]


def test_every_learner_of_the_protocol_runs_in_a_sweep(tmp_path):
    """shared_dqn and vdn (and every learner of training.ALGOS) are sweep algos, trained on
    the spec's budget: each row's total is training.train's on that budget."""
    from u2dmarkov.learn.training import ALGOS, learner_config, train

    assert set(ALGOS) <= set(SP.SWEEP_ALGOS)
    spec = {**TINY, "algos": ["shared_dqn", "vdn"], "seeds": 1, "episodes": 3,
            "exploitability": False, "cross": {}}
    assert E.run_sweep(spec, tmp_path).done == 2
    rows = F.read_runs(tmp_path)
    env = LatticeEnv.random(um.Params(n_uavs=2, cell_radius=100.0), seed=0, max_cycles=4)
    for _, row in rows.iterrows():
        assert row.budget == 12
        res = train(learner_config(row.algo, 12, hidden=0), env, 12, int(row.run_seed))
        assert res.evaluation.total_utility == row.total_utility


# ----------------------------------------------------------------------------- outputs
def test_rows_and_curves(reference):
    rows = F.read_runs(reference)
    assert len(rows) == 16 and set(rows.status) == {"ok"}
    assert np.allclose(rows.total_utility, rows.utility_uav_0 + rows.utility_uav_1,
                       rtol=0, atol=1e-12)
    assert (rows.exploitability >= 0).all()
    fixed = rows[rows.algo.isin(["hover", "to-target"])]
    assert fixed.seed.isna().all() and fixed.run_seed.isna().all()
    assert (fixed.episodes == 0).all() and (fixed.budget == 0).all()
    learners = rows[~rows.algo.isin(["hover", "to-target"])]
    assert (learners.episodes == 10).all() and (learners.budget == 40).all()
    # hover is seed-free and K-independent in its trajectory: its rewards are the chain's
    env = LatticeEnv.random(um.Params(n_uavs=2, cell_radius=100.0, n_subchannels=1), seed=0,
                            max_cycles=4)
    from u2dmarkov.game.policies import evaluate, hover_policy
    ev = evaluate(env, hover_policy(env))
    hover = rows[(rows.algo == "hover") & (rows.n_subchannels == 1)].iloc[0]
    assert hover.total_utility == ev.total_utility
    assert hover.exploitability == pytest.approx(exploitability(env, ev).exploitability, abs=0)
    for key in learners.key:
        curve = np.genfromtxt(reference / F.RUNS_DIR / key / F.CURVE, delimiter=",",
                              names=True)
        assert curve["episode"].tolist() == list(range(1, 11))
        assert curve["env_steps"].tolist() == [4 * e for e in range(1, 11)]
        greedy = ~np.isnan(curve["greedy_total"])
        # every learner has its greedy-evaluation curve (eval_every = 5 episodes)
        assert greedy.tolist() == [e % 5 == 0 for e in range(1, 11)]
        # the last greedy point is the row's
        assert curve["greedy_total"][-1] == rows.set_index("key").total_utility[key]
    assert not (reference / F.RUNS_DIR / "hover-t0-n_subchannels=1").exists()
    meta = json.loads((reference / F.SPEC_FILE).read_text())
    assert meta["fixed"] == SP.SweepSpec.from_dict(TINY).fixed()


def test_rerun_skips_finished_runs_and_a_grown_spec_runs_only_the_new(reference, tmp_path):
    E.run_sweep({**TINY, "seeds": [0]}, tmp_path)
    assert len(_rows(tmp_path)) == 10
    report = E.run_sweep(TINY, tmp_path)                  # one more seed: the rest only
    assert (report.total, report.skipped, report.done) == (16, 10, 6)
    again = E.run_sweep(TINY, tmp_path)
    assert (again.skipped, again.done) == (16, 0)
    assert _rows(tmp_path) == _rows(reference)


def test_grown_algos_add_the_cooperative_references_and_keep_the_finished_rows(
        reference, tmp_path):
    """A folder made with the old algos accepts the spec grown by the references and runs
    only them; their rows are the exact references of equilibrium, computed directly."""
    from u2dmarkov.game.equilibrium import cooperative_ascent, cooperative_upper_bound
    from u2dmarkov.game.policies import evaluate, to_target_policy

    E.run_sweep(TINY, tmp_path)
    before = _rows(tmp_path)
    grown = {**TINY, "algos": TINY["algos"] + ["coop-ascent", "coop-bound"]}
    report = E.run_sweep(grown, tmp_path)
    assert (report.total, report.skipped, report.done) == (20, 16, 4)
    rows = _rows(tmp_path)
    assert {k: rows[k] for k in before} == before == _rows(reference)
    for k in (1, 2):
        env = LatticeEnv.random(um.Params(n_uavs=2, cell_radius=100.0, n_subchannels=k),
                                seed=0, max_cycles=4)
        tt = evaluate(env, to_target_policy(env))
        asc = cooperative_ascent(env, init=tt)
        ub = cooperative_upper_bound(env, lower=asc.total_utility)
        a = rows[f"coop-ascent-t0-n_subchannels={k}"]
        b = rows[f"coop-bound-t0-n_subchannels={k}"]
        assert float(a["total_utility"]) == asc.total_utility
        assert [float(a[f"utility_uav_{i}"]) for i in range(2)] == asc.utilities.tolist()
        assert float(a["exploitability"]) == exploitability(env, asc.team_trajectory
                                                            ).exploitability
        assert float(b["total_utility"]) == ub.upper_bound
        assert b["utility_uav_0"] == b["exploitability"] == ""
        for r in (a, b):
            assert (r["seed"], r["run_seed"], r["episodes"], r["budget"]) == ("", "", "0", "0")
        # the references bracket every joint policy of the sweep at this K
        totals = [float(r["total_utility"]) for key, r in rows.items()
                  if key.endswith(f"n_subchannels={k}") and r["total_utility"]]
        assert float(a["total_utility"]) >= float(rows[f"to-target-t0-n_subchannels={k}"]
                                                  ["total_utility"])
        assert max(totals) == float(b["total_utility"])


def test_an_incomparable_spec_is_refused(reference, tmp_path):
    E.run_sweep({**TINY, "algos": ["hover"]}, tmp_path)
    before = (tmp_path / F.RUNS).read_bytes()
    for change, what in (({"episodes": 20}, "episodes: folder 10, spec 20"),
                         ({"params": {"n_uavs": 2, "cell_radius": 90.0}}, "params: folder"),
                         ({"exploitability": False}, "exploitability"),
                         ({"cross": {"n_subchannels": [1], "r_th": [1.0]}}, "cross_keys")):
        with pytest.raises(ValueError, match=f"not comparable with this spec.*{what}"):
            E.run_sweep({**TINY, **change}, tmp_path)
    assert (tmp_path / F.RUNS).read_bytes() == before
    (tmp_path / F.SPEC_FILE).write_text("{}")
    with pytest.raises(ValueError, match="is not a sweep's spec.json"):
        E.run_sweep(TINY, tmp_path)


def test_a_diverged_run_is_a_row_and_a_failed_run_stops_the_sweep(tmp_path, monkeypatch):
    real = E.train_run

    def flaky(env, algo, *a, **kw):
        if algo == "pg":
            raise FloatingPointError("loss is NaN")       # what DivergenceError is
        if algo == "iql":
            raise KeyError("a bug")
        return real(env, algo, *a, **kw)

    monkeypatch.setattr(E, "train_run", flaky)
    spec = {**TINY, "algos": ["dqn", "pg", "iql"], "seeds": [0],
            "cross": {"n_subchannels": [1]}}
    with pytest.raises(E.SweepRunError, match="run iql-t0-s0-n_subchannels=1 failed: "
                                              "KeyError") as info:
        E.run_sweep(spec, tmp_path)
    assert info.value.key == "iql-t0-s0-n_subchannels=1"
    rows = F.read_runs(tmp_path).set_index("key")
    assert rows.status.to_dict() == {"dqn-t0-s0-n_subchannels=1": "ok",
                                     "pg-t0-s0-n_subchannels=1": "diverged"}
    assert rows.loc["pg-t0-s0-n_subchannels=1"][
        ["total_utility", "utility_uav_0", "exploitability"]].isna().all()


def test_each_run_pins_blas_to_one_thread(tmp_path, monkeypatch):
    from threadpoolctl import threadpool_info

    seen = []
    real = E.train_run

    def spy(*a, **kw):
        seen.append({i["internal_api"]: i["num_threads"] for i in threadpool_info()})
        return real(*a, **kw)

    monkeypatch.setattr(E, "train_run", spy)
    E.run_sweep({**TINY, "algos": ["hover"], "cross": {"n_subchannels": [1]}}, tmp_path)
    assert seen and all(set(s.values()) == {1} for s in seen)


def test_worker_env_is_filled_once_per_topology_and_shared_across_k():
    E._worker_envs().clear()
    spec = SP.SweepSpec.from_dict(TINY)
    tasks = [r.task(spec) for r in spec.runs()]
    e1 = E._worker_env(tasks[0])                        # K = 1
    e2 = E._worker_env([t for t in tasks if t["params"]["n_subchannels"] == 2][0])
    assert e1 is not e2 and e1._tables is e2._tables    # one set of tables for both K
    assert e1.params.n_subchannels == 1 and e2.params.n_subchannels == 2
    assert all(t.known[lat.mask].all() for t, lat in zip(e1._tables, e1.lattices))
    assert E._worker_env(tasks[0]) is e1
    for t in range(1, 1 + E.WORKER_CACHE_TOPOLOGIES):  # older topologies are dropped
        E._worker_env({**tasks[0], "topology_seed": t})
    assert len(E._worker_envs()) == E.WORKER_CACHE_TOPOLOGIES
    assert E._worker_env(tasks[0]) is not e1
    E._worker_envs().clear()


# ----------------------------------------------------------------------------- exploitability
def _best_by_enumeration(env, uav, trajectory):
    """UAV ``uav``'s best C-cycle utility against the others' ``trajectory``, over every
    sequence of available moves (the independent reference of solve_uav's induction)."""
    lat = env.lattice(uav)
    best = -np.inf
    c = env.max_cycles
    for seq in itertools.product(range(27), repeat=c):
        k, path = lat.start_index, [lat.start_index]
        for a in seq:
            k = lat.next_index[k, a]
            if k < 0:
                break
            path.append(k)
        if len(path) < c + 1:
            continue
        traj = np.array(trajectory, copy=True)
        traj[:, uav] = lat.points[path]
        r = env.trajectory_rewards(traj)[:, uav]
        best = max(best, float(um.utility(r, env.params.discount)))
    return best


@pytest.mark.parametrize("policy", ["hover", "random"])
def test_exploitability_equals_exhaustive_best_responses(policy):
    """N = 2 on a 40 m cell (45 lattice points), C = 2: every move sequence enumerated."""
    from u2dmarkov.game.policies import evaluate, hover_policy

    p = um.Params(n_uavs=2, n_subchannels=1, cell_radius=40.0)
    env = LatticeEnv.random(p, seed=3, max_cycles=2)
    if policy == "hover":
        pol = hover_policy(env)
    else:
        rng = np.random.default_rng(1)

        def pol(obs, infos):
            return {a: int(rng.choice(np.flatnonzero(infos[a]["action_mask"]))) for a in obs}
    ev = evaluate(env, pol)
    gains = [_best_by_enumeration(env, i, ev.trajectory) - ev.utilities[i] for i in range(2)]
    assert min(gains) > -1e-12                          # the policy's own path is enumerated
    expect = sum(max(g, 0.0) for g in gains)
    assert exploitability(env, ev).exploitability == pytest.approx(expect, rel=1e-12, abs=1e-12)
    assert expect > 0                                   # hovering is not a best response here


# ----------------------------------------------------------------------------- as people use it
def _spec_file(folder, spec):
    path = Path(folder) / "spec.toml"
    path.write_text(_toml(spec))
    return path


#: Many quick runs (fixed policies on many topologies, no exploitability): a kill lands
#: while rows are being appended.
MANY = {"algos": ["hover", "to-target"], "seeds": 1, "topology_seeds": 40, "episodes": 1,
        "max_cycles": 3, "params": {"n_uavs": 2, "cell_radius": 60.0}}


def _wait_rows(path, n, proc, limit=240):
    t0 = time.monotonic()
    while time.monotonic() - t0 < limit:
        if path.is_file() and path.read_bytes().count(b"\n") > n:
            return
        if proc.poll() is not None:
            pytest.fail(f"the sweep ended early: {proc.returncode} {proc.stderr.read()}")
        time.sleep(0.02)
    pytest.fail("no rows appeared")


def test_kill_9_and_ctrl_c_leave_whole_rows_and_a_rerun_completes_the_sweep(tmp_path):
    spec = _spec_file(tmp_path, MANY)
    ref = tmp_path / "ref"
    assert E.run_sweep(spec, ref).done == 80
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "u2dmarkov", "sweep", str(spec), "--out",
                             str(out), "--workers", "2", "--quiet"], stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        _wait_rows(out / F.RUNS, 5, proc)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)            # the sweep and its workers, outright
        proc.wait(timeout=60)
    text = (out / F.RUNS).read_text()
    lines = text.splitlines()
    assert text.endswith("\n") and 5 <= len(lines) - 1 < 80
    header = SP.SweepSpec.from_dict(MANY).columns()
    assert all(len(r) == len(header) for r in csv.reader(lines))   # no partial row
    partial = _rows(out)
    assert all(partial[k] == _rows(ref)[k] for k in partial)
    # resumed, then interrupted as Ctrl-C does (SIGINT to the process group): exit 130
    proc = subprocess.Popen([sys.executable, "-m", "u2dmarkov", "sweep", str(spec), "--out",
                             str(out), "--workers", "2", "--quiet"], stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        _wait_rows(out / F.RUNS, len(partial) + 3, proc)
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and err.strip() == "u2dmarkov: interrupted"
    more = _rows(out)
    assert len(more) > len(partial) and all(more[k] == _rows(ref)[k] for k in more)
    r = _cli("sweep", spec, "--out", out, "--workers", 2)
    assert r.returncode == 0, r.stderr
    assert f"{len(more)} already in" in r.stdout
    assert _rows(out) == _rows(ref)
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


def test_two_sweeps_into_one_folder_lose_and_duplicate_no_row(tmp_path):
    spec = _spec_file(tmp_path, MANY)
    out = tmp_path / "out"
    procs = [subprocess.Popen([sys.executable, "-m", "u2dmarkov", "sweep", str(spec), "--out",
                               str(out), "--workers", "1", "--quiet"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    for p in procs:
        _, err = p.communicate(timeout=600)
        assert p.returncode == 0, err
    with open(out / F.RUNS, newline="") as fh:
        keys = [r["key"] for r in csv.DictReader(fh)]
    assert len(keys) == len(set(keys)) == 80


def test_cli_local_and_dask_cluster_give_the_same_rows(reference, tmp_path):
    """The CI test of issue 10: the tiny sweep on a dask LocalCluster at 127.0.0.1 (two
    worker processes, one thread each) through ``--scheduler`` equals the local process
    pool's rows and the serial reference, row for row, all but the seconds."""
    distributed = pytest.importorskip("distributed")
    spec = _spec_file(tmp_path, TINY)
    local = _cli("sweep", spec, "--out", tmp_path / "local", "--workers", 2)
    assert local.returncode == 0, local.stderr
    assert "16 run now on 2 local workers" in local.stdout
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        dask = _cli("sweep", spec, "--out", tmp_path / "dask", "--scheduler", address)
    assert dask.returncode == 0, dask.stderr
    assert f"16 run now on dask scheduler {address}" in dask.stdout
    ref = _rows(reference)
    assert _rows(tmp_path / "local") == ref
    assert _rows(tmp_path / "dask") == ref
    for key in ref:
        if not key.startswith(("hover", "to-target")):
            assert ((tmp_path / "dask" / F.RUNS_DIR / key / F.CURVE).read_bytes()
                    == (reference / F.RUNS_DIR / key / F.CURVE).read_bytes())


def test_cli_unreachable_scheduler_is_one_line(tmp_path, monkeypatch, capsys):
    pytest.importorskip("distributed")
    from u2dmarkov.cli import sweep as sweep_cli
    from u2dmarkov.cli.main import main

    monkeypatch.setattr(sweep_cli, "SCHEDULER_TIMEOUT_S", 2)   # nothing listens on port 9
    spec = _spec_file(tmp_path, TINY)
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--quiet",
                 "--scheduler", "tcp://127.0.0.1:9"]) == 2
    assert capsys.readouterr().err.strip().splitlines()[-1].startswith(
        "u2dmarkov: error: --scheduler tcp://127.0.0.1:9: cannot reach the scheduler")


def test_env_is_stepped_identically_in_a_sweep_worker(tmp_path):
    """A hover row equals the env's own evaluation: the sweep adds nothing to the rewards."""
    spec = {**TINY, "algos": ["hover"], "cross": {"n_subchannels": [2]},
            "exploitability": False}
    E.run_sweep(spec, tmp_path)
    row = F.read_runs(tmp_path).iloc[0]
    env = LatticeEnv.random(um.Params(n_uavs=2, cell_radius=100.0), seed=0, max_cycles=4)
    obs, infos = env.reset()
    total = 0.0
    for c in range(4):
        _, rew, *_ = env.step({a: HOVER for a in env.agents})
        total += env.params.discount ** c * sum(rew.values())
    assert row.total_utility == pytest.approx(total, rel=1e-15)
    assert np.isnan(row.exploitability)


def test_data_dictionary_lists_the_sweep_columns():
    """docs/data.md's runs.csv and curve.csv sections name exactly the columns written."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "data.md").read_text()

    def documented(section):
        body = text.split(f"### `{section}`")[1].split("\n### ")[0].split("\n## ")[0]
        return [line.split("|")[1].strip().strip("`") for line in body.splitlines()
                if line.startswith("| `") or line.startswith("| one column")]

    cols = documented("runs.csv")
    spec = SP.SweepSpec.from_dict(TINY)
    expect = [c for c in spec.columns() if c not in spec.cross]
    expect = [c for c in expect if not c.startswith("utility_uav_")]
    got = [c for c in cols if not c.startswith("one column") and c != "utility_uav_<i>"]
    assert got == expect                                # the same columns, in file order
    assert "utility_uav_<i>" in cols and any(c.startswith("one column per") for c in cols)
    assert documented("runs/<key>/curve.csv") == ["episode", "env_steps", "train_total",
                                                  "greedy_total"]


ROOT = Path(__file__).resolve().parents[1]


def test_examples_validate_and_the_guide_shows_the_fig6_example():
    import tomllib

    big = SP.load_spec(ROOT / "examples" / "sweep.toml")
    assert big.n_runs == 255 and big.budget == 4500 and big.episodes == 150
    assert big.cross == {"n_subchannels": (1, 2, 3, 4, 5)} and big.params == {"n_uavs": 10}
    guide = (ROOT / "docs" / "sweeps.md").read_text()
    block = guide.split("```toml")[1].split("```")[0]
    assert SP.SweepSpec.from_dict(tomllib.loads(block)) == big
    assert "255" in guide and f"{big.n_runs} runs" in (ROOT / "examples" / "sweep.toml").read_text()
    quick = SP.load_spec(ROOT / "examples" / "sweep_quick.toml")
    assert quick.n_runs == 32


def test_the_guides_first_command_runs_as_written(tmp_path):
    """docs/sweeps.md's first command, literally, default flags (progress bar drawn, a
    worker per core), from a folder holding examples/; then again: everything skipped."""
    import shutil

    guide = (ROOT / "docs" / "sweeps.md").read_text()
    first = guide.split("```bash")[1].split("```")[0].strip().splitlines()[0]
    cmd = first.split("#")[0].split()
    assert cmd[:2] == ["u2dmarkov", "sweep"] and cmd[2] == "examples/sweep_quick.toml"
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    r = _cli(*cmd[1:], cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "sweep: 32 runs in the spec, 0 already in" in r.stdout and "sweep:" in r.stderr
    rows = F.read_runs(tmp_path / "sweeps" / "quick")
    assert len(rows) == 32 and set(rows.status) == {"ok"} and rows.exploitability.notna().all()
    r = _cli(*cmd[1:], cwd=tmp_path)
    assert "32 already in" in r.stdout and "0 run now" in r.stdout
