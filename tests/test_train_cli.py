"""``u2dmarkov train``: every learner on a tiny case, outputs checked against independent
recomputations, bit-for-bit resume of every learner (in process and after kill -9), budgets
in environment steps, and bad arguments exiting 2 with one line."""
import json

import numpy as np
import pandas as pd
import pytest

from u2dmarkov import Params
from u2dmarkov.cli import main as cli
from u2dmarkov.game.policies import evaluate, masked_argmax
from u2dmarkov.markov.cycle import utility
from u2dmarkov.learn.dqn import MultiAgentDQN
from u2dmarkov.game.env import LatticeEnv
from u2dmarkov.learn.training import ALGOS, LEARNERS

#: A tiny case: 2 UAVs on a 60 m cell (lattices of ~60 points), 5-cycle episodes.
TINY = ["--n-uavs", "2", "--cell-radius", "60", "--max-cycles", "5", "--quiet"]
#: The printed/stored utilities are recomputed by a second evaluation of the same policy:
#: the same float operations, so they agree to rounding (1e-12 relative).
REL = 1e-12


def run(argv, capsys):
    try:
        code = cli.main(argv)
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def tiny_env(meta):
    p = Params.from_dict(meta["params"])
    return LatticeEnv.random(p, seed=meta["run"]["topology_seed"],
                             max_cycles=meta["run"]["max_cycles"])


@pytest.mark.parametrize("algo", [*ALGOS, "vi"])
def test_each_algo_writes_outputs(algo, tmp_path, capsys):
    code, out, err = run(["train", "--algo", algo, "--episodes", "3", "--seed", "2",
                          "--out", str(tmp_path), *TINY], capsys)
    assert code == 0, err
    for f in ("checkpoint.npz", "checkpoint.json", "returns.csv", "training_curve.png"):
        assert (tmp_path / f).stat().st_size > 0
    meta = json.loads((tmp_path / "checkpoint.json").read_text())
    res = meta["result"]
    assert f"final greedy total utility {res['total_utility']:.6f}" in out
    table = pd.read_csv(tmp_path / "returns.csv")
    if algo != "vi":
        assert len(table) == 3 and list(table.episode) == [1, 2, 3]
        np.testing.assert_allclose(table.total, table.uav_0 + table.uav_1, rtol=REL)
        assert res["env_steps"] == 15 == meta["run"]["budget"]
    for f in res["best_response"].values():         # a best response bounds the learner
        assert 0.0 < f["fraction"] <= 1.0 + REL
    with np.load(tmp_path / "checkpoint.npz", allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    env = tiny_env(meta)
    names = env.possible_agents
    if algo != "vi":           # the saved learner, played greedily, gives the printed utility
        learner = LEARNERS[algo].load(tmp_path / "checkpoint.npz")
        assert learner.episode == 3 and learner.env_steps == 15
        assert learner.config.to_dict() == meta["config"]
        ev = evaluate(env, learner.policy())
        np.testing.assert_array_equal(learner.history().discounted,
                                      table[list(names)].to_numpy())
    if algo == "iql":          # and by hand: the saved Q tables' masked argmax
        q = [arrays[f"q.{a}"] for a in names]
        by_hand = evaluate(env, lambda o, i: {a: masked_argmax(q[k][i[a]["index"]],
                                                               i[a]["action_mask"])
                                              for k, a in enumerate(names)})
        assert by_hand.total_utility == ev.total_utility
    elif algo == "vi":         # IBR trajectories: their utility, recomputed by the env
        tr = arrays["team_trajectory"]
        assert env.total_utility(tr) == pytest.approx(res["total_utility"], rel=REL)
        if bool(arrays["converged"]):   # an equilibrium: everyone plays a best response
            assert all(f["fraction"] == pytest.approx(1.0, rel=1e-9)
                       for f in res["best_response"].values())
        ev = None
    if ev is not None:
        assert ev.total_utility == pytest.approx(res["total_utility"], rel=REL)


def test_budget_not_a_multiple_cuts_the_last_episode(tmp_path, capsys):
    """--budget 13 with C = 5: episodes of 5, 5 and 3 cycles; the run cannot be extended."""
    code, out, err = run(["train", "--algo", "iql", "--budget", "13", "--out",
                          str(tmp_path / "a"), *TINY], capsys)
    assert code == 0, err
    meta = json.loads((tmp_path / "a" / "checkpoint.json").read_text())
    assert meta["result"]["env_steps"] == 13 and meta["result"]["episodes_done"] == 3
    assert meta["run"]["budget"] == 13 and "3 episodes (13 environment steps)" in out
    learner = LEARNERS["iql"].load(tmp_path / "a" / "checkpoint.npz")
    assert learner.history().lengths.tolist() == [5, 5, 3] and learner.cut
    code, _, err = run(["train", "--algo", "iql", "--budget", "20", "--resume",
                        str(tmp_path / "a" / "checkpoint.npz"), "--out", str(tmp_path / "b"),
                        "--quiet"], capsys)
    assert_one_line_error(code, err, "cut")
    # --episodes E is the budget E x C: the same run as --budget 15
    for name, opt in (("e", ["--episodes", "3"]), ("s", ["--budget", "15"])):
        assert run(["train", "--algo", "pg", *opt, "--out", str(tmp_path / name), *TINY],
                   capsys)[0] == 0
    assert (tmp_path / "e" / "returns.csv").read_bytes() == \
        (tmp_path / "s" / "returns.csv").read_bytes()


def test_vi_one_uav_is_the_optimum(tmp_path, capsys):
    code, out, err = run(["train", "--algo", "vi", "--episodes", "1", "--out", str(tmp_path),
                          *TINY, "--n-uavs", "1"], capsys)
    assert code == 0, err
    meta = json.loads((tmp_path / "checkpoint.json").read_text())
    env = tiny_env(meta)
    with np.load(tmp_path / "checkpoint.npz", allow_pickle=False) as z:
        tr = z["trajectory"]
    u = env.total_utility(tr[:, None, :])
    assert u == pytest.approx(meta["result"]["total_utility"], rel=REL)
    assert meta["result"]["best_response"]["uav_0"]["fraction"] == pytest.approx(1.0, rel=1e-9)
    # the utility is the discounted sum of the env's per-cycle rewards along the trajectory
    r = env.trajectory_rewards(tr[:, None, :])[:, 0]
    assert u == pytest.approx(float(utility(r, env.params.discount)), rel=REL)


@pytest.mark.parametrize("algo", ALGOS)
def test_resume_is_bit_for_bit(algo, tmp_path, capsys, monkeypatch):
    """A run resumed from its periodic checkpoint after episode 3 (copied aside when it was
    written, as a killed run leaves it) ends exactly as the uninterrupted 6-episode run."""
    import shutil

    from u2dmarkov.learn import training

    hidden = ["--hidden", "1"] if algo != "iql" else []
    args = [*TINY, *hidden, "--seed", "3", "--checkpoint-every", "3"]
    full, half, res = tmp_path / "full", tmp_path / "half", tmp_path / "res"
    original = training.train

    def keep_episode_3(*a, on_checkpoint=None, **k):
        def copy(learner):
            on_checkpoint(learner)
            if learner.episode == 3:
                half.mkdir()
                for f in ("checkpoint.npz", "checkpoint.json"):
                    shutil.copy(full / f, half / f)
        return original(*a, on_checkpoint=copy, **k)

    monkeypatch.setattr(training, "train", keep_episode_3)
    assert run(["train", "--algo", algo, "--episodes", "6", "--out", str(full), *args],
               capsys)[0] == 0
    monkeypatch.setattr(training, "train", original)
    assert json.loads((half / "checkpoint.json").read_text())["checkpoint_episode"] == 3
    code, _, err = run(["train", "--algo", algo, "--episodes", "6", "--out", str(res),
                        "--resume", str(half / "checkpoint.npz"), "--quiet"], capsys)
    assert code == 0, err
    assert (full / "returns.csv").read_bytes() == (res / "returns.csv").read_bytes()
    with np.load(full / "checkpoint.npz") as a, np.load(res / "checkpoint.npz") as b:
        assert a.files == b.files
        for k in a.files:
            assert np.array_equal(a[k], b[k], equal_nan=True), k
    ma = json.loads((full / "checkpoint.json").read_text())
    mb = json.loads((res / "checkpoint.json").read_text())
    assert ma["result"]["total_utility"] == mb["result"]["total_utility"]
    assert ma["config"] == mb["config"] and ma["run"] == mb["run"]


def test_extending_a_run_keeps_its_schedule(tmp_path, capsys):
    """--episodes beyond the first run's plan continues with the first run's config (its
    epsilon schedule was fixed by the planned budget, u2dmarkov.learn.training.learner_config)."""
    from u2dmarkov.learn.training import learner_config

    a, b = tmp_path / "a", tmp_path / "b"
    assert run(["train", "--algo", "dqn", "--episodes", "3", "--out", str(a), *TINY],
               capsys)[0] == 0
    code, _, err = run(["train", "--algo", "dqn", "--episodes", "6", "--out", str(b),
                        "--resume", str(a / "checkpoint.npz"), "--quiet"], capsys)
    assert code == 0, err
    meta = json.loads((b / "checkpoint.json").read_text())
    assert meta["config"] == learner_config("dqn", 3 * 5).replace(seed=0).to_dict()
    assert meta["config"]["epsilon_decay_steps"] == 6          # 2/5 of the first budget
    assert meta["result"]["episodes_done"] == 6 and meta["run"]["episodes"] == 3
    assert meta["run"]["budget"] == 15 and meta["result"]["env_steps"] == 30


def assert_one_line_error(code, err, *fragments):
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("u2dmarkov") and "error" in lines[0]
    assert "Traceback" not in err
    for f in fragments:
        assert f in lines[0], (f, lines[0])


@pytest.mark.parametrize("argv, fragment", [
    (["--episodes", "2"], "--algo"),
    (["--algo", "dqn"], "--episodes"),
    (["--algo", "nope", "--episodes", "2"], "invalid choice"),
    (["--algo", "dqn", "--episodes", "0"], "--episodes"),
    (["--algo", "dqn", "--episodes", "2", "--seed", "-1"], "--seed"),
    (["--algo", "dqn", "--episodes", "2", "--hidden", "2"], "invalid choice"),
    (["--algo", "vi", "--episodes", "2", "--lr", "0.1"], "--lr"),
    (["--algo", "iql", "--episodes", "2", "--lr", "2"], "--lr"),
    (["--algo", "iql", "--episodes", "2", "--hidden", "1"], "--hidden"),
    (["--algo", "vi", "--episodes", "2", "--checkpoint-every", "1"], "--checkpoint-every"),
    (["--algo", "vi", "--budget", "20"], "--budget"),
    (["--algo", "pg", "--episodes", "2", "--budget", "10"], "not both"),
    (["--algo", "pg", "--budget", "0"], "--budget"),
    (["--algo", "vdn", "--budget", "-5"], "--budget"),
    (["--algo", "shared_dqn"], "--budget"),
    (["--algo", "dqn", "--episodes", "2", "--resume", "/no/such.npz"], "no such checkpoint"),
    (["--algo", "dqn", "--episodes", "2", "--n-subchannels", "0"], "n_subchannels"),
])
def test_bad_arguments_exit_2(argv, fragment, tmp_path, capsys):
    code, _, err = run(["train", *argv, "--out", str(tmp_path), "--quiet"], capsys)
    assert_one_line_error(code, err, fragment)


def test_bad_resume_exit_2(tmp_path, capsys):
    a = tmp_path / "a"
    assert run(["train", "--algo", "dqn", "--episodes", "2", "--out", str(a), *TINY,
                "--hidden", "0"], capsys)[0] == 0
    ck = str(a / "checkpoint.npz")
    for argv, frag in ((["--algo", "pg"], "differs"), (["--algo", "dqn", "--hidden", "1"],
                                                        "differs"),
                       (["--algo", "dqn", "--n-uavs", "3"], "differs"),
                       (["--algo", "dqn", "--episodes", "1"], "below")):
        argv = argv if "--episodes" in argv else argv + ["--episodes", "4"]
        code, _, err = run(["train", *argv, "--resume", ck, "--out", str(tmp_path / "b"),
                            "--quiet"], capsys)
        assert_one_line_error(code, err, frag)
    (a / "checkpoint.npz").write_bytes(b"not a zip")       # corrupt checkpoint
    code, _, err = run(["train", "--algo", "dqn", "--episodes", "4", "--resume", ck,
                        "--out", str(tmp_path / "c"), "--quiet"], capsys)
    assert_one_line_error(code, err, "corrupt")


# ---------------------------------------------------------------------------------------
# as people run it: progress bar drawn, killed and resumed, bad metadata, divergence
# ---------------------------------------------------------------------------------------
import os  # noqa: E402
import re  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

#: TINY without --quiet: the progress bar is drawn, as a person runs the command.
TINY_BAR = [a for a in TINY if a != "--quiet"]
#: Subprocess tests wait at most this long [s].
TIMEOUT = 300


def command(*argv):
    return [sys.executable, "-m", "u2dmarkov", "train", *argv]


def test_train_under_a_terminal_trains_every_episode(tmp_path):
    """Under a pseudo-terminal the tqdm bar redraws, and its update() returns True: the
    run must still train all 150 episodes (it used to stop after the first)."""
    import fcntl
    import pty
    import struct
    import termios

    master, slave = pty.openpty()
    # a terminal has a size (tqdm draws nothing on a 0-column one): 24 x 100
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    p = subprocess.Popen(command("--algo", "dqn", "--episodes", "150", "--hidden", "0",
                                 "--out", str(tmp_path), *TINY_BAR),
                         stdin=slave, stdout=slave, stderr=slave, close_fds=True)
    os.close(slave)
    screen = b""
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:              # EIO: the child closed the terminal
            break
        if not chunk:
            break
        screen += chunk
    os.close(master)
    assert p.wait(timeout=TIMEOUT) == 0, screen[-2000:]
    text = screen.decode(errors="replace")
    assert re.search(r"train dqn.*\d+/150", text), text[-2000:]     # the bar was drawn
    assert "dqn: 150 episodes" in text
    meta = json.loads((tmp_path / "checkpoint.json").read_text())
    assert meta["result"]["episodes_done"] == 150 == meta["checkpoint_episode"]
    assert len(pd.read_csv(tmp_path / "returns.csv")) == 150


def _arrays(path):
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


#: Episodes of the killed runs: long enough that the kill lands mid-run (a tabular or PG
#: episode of the tiny case takes a few ms, a checkpoint about as long).
KILL_EPISODES = {"dqn": 150, "shared_dqn": 150, "vdn": 150, "pg": 400, "iql": 600}


@pytest.mark.parametrize("algo", ALGOS)
def test_kill_9_after_a_periodic_checkpoint_resumes_bit_for_bit(algo, tmp_path):
    """A first run killed (SIGKILL) after its first periodic checkpoint resumes, in place,
    to exactly the uninterrupted run: returns, every array of the final state, utility."""
    episodes = str(KILL_EPISODES[algo])
    hidden = ["--hidden", "0"] if algo != "iql" else []
    args = ["--algo", algo, "--episodes", episodes, "--seed", "4", *hidden, *TINY]
    full, cut = tmp_path / "full", tmp_path / "cut"
    # the uninterrupted run, at the same time (two runs at once: nothing is shared)
    uninterrupted = subprocess.Popen(command(*args, "--out", str(full)),
                                     stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                     text=True)
    p = subprocess.Popen(command(*args, "--checkpoint-every", "1", "--out", str(cut)),
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    meta_path, t0 = cut / "checkpoint.json", time.monotonic()
    while True:                                   # wait for the first periodic checkpoint
        try:
            if json.loads(meta_path.read_text())["checkpoint_episode"] >= 1:
                break
        except (OSError, ValueError):
            pass
        assert p.poll() is None, p.stderr.read()
        assert time.monotonic() - t0 < TIMEOUT
        time.sleep(0.005)
    p.kill()
    p.wait(timeout=TIMEOUT)
    p.stderr.close()
    killed_at = json.loads(meta_path.read_text())["checkpoint_episode"]
    assert 1 <= killed_at < int(episodes)           # killed mid-run
    # resume in place, repeating options equal to the checkpoint's
    r = subprocess.run(command("--resume", str(cut / "checkpoint.npz"), "--episodes", episodes,
                               "--out", str(cut), "--seed", "4", "--n-uavs", "2", "--quiet"),
                       capture_output=True, text=True, timeout=TIMEOUT)
    assert r.returncode == 0, r.stderr
    _, err = uninterrupted.communicate(timeout=TIMEOUT)
    assert uninterrupted.returncode == 0, err
    assert (full / "returns.csv").read_bytes() == (cut / "returns.csv").read_bytes()
    a, b = _arrays(full / "checkpoint.npz"), _arrays(cut / "checkpoint.npz")
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=True), k
    ma = json.loads((full / "checkpoint.json").read_text())
    mb = json.loads((cut / "checkpoint.json").read_text())
    assert ma["result"]["total_utility"] == mb["result"]["total_utility"]
    # the resumed run kept the period it was not given again (issue 15, class 1)
    assert (ma["run"].pop("checkpoint_every"), mb["run"].pop("checkpoint_every")) == (None, 1)
    assert ma["run"] == mb["run"] and ma["config"] == mb["config"]
    assert not [n for n in os.listdir(cut) if n.endswith(".tmp")]


def test_periodic_checkpoints_carry_their_metadata(tmp_path, capsys):
    """checkpoint.json is rewritten with every periodic checkpoint, consistent with it."""
    from u2dmarkov.learn import training

    seen = []
    original = training.train

    def spy(*a, on_checkpoint=None, **k):
        def check(team):
            on_checkpoint(team)
            meta = json.loads((tmp_path / "checkpoint.json").read_text())
            saved = MultiAgentDQN.load(tmp_path / "checkpoint.npz")
            seen.append((meta["checkpoint_episode"], saved.episode))
        return original(*a, on_checkpoint=check, **k)

    import pytest as _pytest
    with _pytest.MonkeyPatch.context() as mp:
        mp.setattr(training, "train", spy)
        code, _, err = run(["train", "--algo", "dqn", "--episodes", "5", "--checkpoint-every",
                            "2", "--out", str(tmp_path), *TINY], capsys)
    assert code == 0, err
    assert seen == [(2, 2), (4, 4), (5, 5)]


def test_resume_accepts_options_equal_to_the_checkpoints(tmp_path, capsys):
    a = tmp_path / "a"
    assert run(["train", "--algo", "dqn", "--episodes", "2", "--out", str(a), *TINY],
               capsys)[0] == 0
    code, _, err = run(["train", "--algo", "dqn", "--episodes", "3", "--resume",
                        str(a / "checkpoint.npz"), "--out", str(tmp_path / "b"), "--hidden",
                        "3", "--lr", "0.001", "--seed", "0", "--topology-seed", "0",
                        "--max-cycles", "5", "--n-uavs", "2", "--cell-radius", "60",
                        "--quiet"], capsys)
    assert code == 0, err
    assert json.loads((tmp_path / "b" / "checkpoint.json").read_text())["result"][
        "episodes_done"] == 3


@pytest.mark.parametrize("edit, fragment", [
    (lambda m: m["run"].update(seed="zero"), "run.seed"),
    (lambda m: m["run"].update(seed=-1), "run.seed"),
    (lambda m: m["run"].update(algo="sarsa"), "run.algo"),
    (lambda m: m["run"].update(max_cycles=0), "run.max_cycles"),
    (lambda m: m["run"].update(lr=1e30), "run.lr"),
    (lambda m: m["run"].update(hidden="3"), "run.hidden"),
    (lambda m: m["run"].update(devices=[[1, 2]]), "run.devices"),
    (lambda m: m["run"].pop("topology_seed"), "run.topology_seed"),
    (lambda m: m.update(run=[1, 2]), "'run'"),
    (lambda m: m.update(checkpoint_episode=-3), "checkpoint_episode"),
    (lambda m: m.update(params={"n_uavs": 0}), "params"),
    (lambda m: m.update(params="Table III"), "params"),
    (lambda m: m.update(version=1), "version 1"),
    (lambda m: m.update(format="other"), "format"),
    (b"\xff\xfe not utf-8", "unreadable"),
    (b'{"format": "u2dmarkov.train", ', "unreadable"),
])
def test_malformed_checkpoint_json_is_one_line_exit_2(edit, fragment, tmp_path, capsys):
    a = tmp_path / "a"
    assert run(["train", "--algo", "dqn", "--episodes", "2", "--out", str(a), *TINY],
               capsys)[0] == 0
    path = a / "checkpoint.json"
    if isinstance(edit, bytes):
        path.write_bytes(edit)
    else:
        meta = json.loads(path.read_text())
        edit(meta)
        path.write_text(json.dumps(meta))
    code, _, err = run(["train", "--episodes", "3", "--resume", str(a / "checkpoint.npz"),
                        "--out", str(tmp_path / "b"), "--quiet"], capsys)
    assert_one_line_error(code, err, fragment, str(path))


@pytest.mark.parametrize("argv, fragment", [
    (["--algo", "dqn", "--episodes", "2", "--lr", "1e30"], "--lr"),
    (["--algo", "pg", "--episodes", "2", "--lr", "0"], "--lr"),
    (["--algo", "dqn", "--episodes", "2", "--lr", "nan"], "--lr"),
    (["--algo", "dqn", "--episodes", "2", "--device", "0,10"], "--target"),
    (["--algo", "dqn", "--episodes", "2", "--device", "0,10", "--target", "0,20"], "n_uavs"),
    (["--algo", "dqn", "--episodes", "2", "--n-uavs", "1", "--device", "0,900", "--target",
      "0,20"], "outside the cell"),
    (["--algo", "dqn", "--episodes", "2", "--n-uavs", "1", "--device", "0,10", "--target",
      "600,0"], "outside the cell"),
])
def test_more_bad_arguments_exit_2(argv, fragment, tmp_path, capsys):
    code, _, err = run(["train", *argv, "--out", str(tmp_path), "--quiet"], capsys)
    assert_one_line_error(code, err, fragment)


def test_bad_out_is_found_before_training(tmp_path, capsys, monkeypatch):
    from u2dmarkov.learn import training

    monkeypatch.setattr(training, "train", lambda *a, **k: pytest.fail("trained"))
    f = tmp_path / "file"
    f.write_text("x")
    code, _, err = run(["train", "--algo", "dqn", "--episodes", "2", "--out", str(f), *TINY],
                       capsys)
    assert_one_line_error(code, err, "--out", "is a file")


def test_divergence_is_one_line_exit_1(tmp_path, capsys, monkeypatch):
    """An ArithmeticError from training (u2dmarkov.learn.optim.DivergenceError is a
    FloatingPointError) ends the command with one line and exit status 1."""
    from u2dmarkov.learn import training

    def diverge(*a, **k):
        raise FloatingPointError("UAV uav_0: non-finite loss at update 7")
    monkeypatch.setattr(training, "train", diverge)
    code, _, err = run(["train", "--algo", "dqn", "--episodes", "2", "--out", str(tmp_path),
                        *TINY], capsys)
    assert code == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "non-finite loss" in lines[0] and "Traceback" not in err


def test_explicit_topology_from_devices_and_targets(tmp_path, capsys):
    code, _, err = run(["train", "--algo", "vi", "--episodes", "1", "--out", str(tmp_path),
                        *TINY, "--n-uavs", "1", "--device", "-40,10", "--target", "30,-20"],
                       capsys)
    assert code == 0, err
    meta = json.loads((tmp_path / "checkpoint.json").read_text())
    assert meta["run"]["devices"] == [[-40.0, 10.0, 0.0]]
    env = LatticeEnv.from_positions(meta["run"]["devices"], meta["run"]["targets"],
                                    Params.from_dict(meta["params"]), max_cycles=5)
    with np.load(tmp_path / "checkpoint.npz", allow_pickle=False) as z:
        tr = z["trajectory"]
    assert env.total_utility(tr[:, None, :]) == pytest.approx(
        meta["result"]["total_utility"], rel=REL)
