"""``u2dmarkov train``: every learner on a tiny case, outputs checked against independent
recomputations, bit-for-bit resume of the DQN, and bad arguments exiting 2 with one line."""
import json

import numpy as np
import pandas as pd
import pytest

from u2dmarkov import Params, cli
from u2dmarkov.baselines import _masked_greedy, evaluate
from u2dmarkov.chain import utility
from u2dmarkov.dqn import MultiAgentDQN
from u2dmarkov.env import LatticeEnv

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


@pytest.mark.parametrize("algo", ["dqn", "pg", "iql", "vi"])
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
    for f in res["best_response"].values():         # a best response bounds the learner
        assert 0.0 < f["fraction"] <= 1.0 + REL
    with np.load(tmp_path / "checkpoint.npz", allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    env = tiny_env(meta)
    names = env.possible_agents
    if algo == "dqn":          # the saved team, played greedily, gives the printed utility
        team = MultiAgentDQN.load(tmp_path / "checkpoint.npz")
        assert team.episode == 3
        ev = evaluate(env, lambda o, i: team.act(o, i, greedy=True))
    elif algo == "iql":        # the saved Q tables, played greedily
        q = [arrays[f"q.{a}"] for a in names]
        ev = evaluate(env, lambda o, i: {a: _masked_greedy(q[k][i[a]["index"]],
                                                           i[a]["action_mask"])
                                         for k, a in enumerate(names)})
    elif algo == "pg":
        assert {f"net.{a}" for a in names} <= set(arrays)
        ev = None
    else:                      # IBR trajectories: their utility, recomputed by the env
        tr = arrays["team_trajectory"]
        assert env.total_utility(tr) == pytest.approx(res["total_utility"], rel=REL)
        if bool(arrays["converged"]):   # an equilibrium: everyone plays a best response
            assert all(f["fraction"] == pytest.approx(1.0, rel=1e-9)
                       for f in res["best_response"].values())
        ev = None
    if ev is not None:
        assert ev.total_utility == pytest.approx(res["total_utility"], rel=REL)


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


def test_dqn_resume_is_bit_for_bit(tmp_path, capsys):
    args = [*TINY, "--hidden", "1", "--seed", "3"]
    full, half, res = tmp_path / "full", tmp_path / "half", tmp_path / "res"
    assert run(["train", "--algo", "dqn", "--episodes", "6", "--out", str(full), *args],
               capsys)[0] == 0
    assert run(["train", "--algo", "dqn", "--episodes", "3", "--out", str(half), *args],
               capsys)[0] == 0
    code, _, err = run(["train", "--algo", "dqn", "--episodes", "6", "--out", str(res),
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
    (["--algo", "pg", "--episodes", "2", "--checkpoint-every", "1"], "--checkpoint-every"),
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
