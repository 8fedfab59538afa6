"""The learning analyses (Figs. 6-8, Propositions 3-4): the verdict logic on constructed
inputs with known answers, and each analysis in quick mode -- outputs written, verdicts
consistent with the CSV behind them, CSV numbers checked against independent recomputation."""
import numpy as np
import pandas as pd
import pytest
from hypothesis import given
from hypothesis import strategies as st

import u2dmarkov as um
from analysis import fig8_trajectory, prop34_trajectories
from analysis import learning_common as L
from u2dmarkov.chain import cycle
from u2dmarkov.env import LatticeEnv

#: The CSVs are written by pandas with full float precision (repr round-trip), so numbers
#: re-read from them agree with the in-memory ones to rounding.
CSV_REL = 1e-12


# ---------------------------------------------------------------- geometry (Prop. 3)
def _brute_triangle_distance(p, a, b, c, n=400):
    """Distance to a dense barycentric sample of the triangle (n + 1 points per edge): an
    upper bound exceeding the true distance by at most the sample spacing."""
    i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    keep = i + j <= n
    u, v = i[keep] / n, j[keep] / n
    pts = a + u[:, None] * (b - a) + v[:, None] * (c - a)
    return np.min(np.hypot(*(pts - p).T))


coord = st.floats(-500, 500, allow_nan=False)


@given(st.tuples(*[coord] * 8))
def test_prism_distance_against_dense_sample(v):
    a = np.zeros(2)
    b, c, p = np.array(v[0:2]), np.array(v[2:4]), np.array(v[4:6])
    d = float(L.prism_distance(np.r_[p, 100.0], b, c))
    ref = _brute_triangle_distance(p, a, b, c)
    # the sample spacing along the longest edge bounds the brute-force excess
    spacing = max(np.hypot(*b), np.hypot(*c), np.hypot(*(b - c))) / 400
    assert d <= ref + 1e-9
    assert ref - d <= spacing + 1e-9


def test_prism_known_cases():
    dev, tgt = np.array([100.0, 0.0]), np.array([0.0, 100.0])
    pts = np.array([[10, 10, 50], [50, 49, 150], [-30, 0, 100], [100, 100, 60],
                    [130, -40, 100]], float)
    expected = [0.0, 0.0, 30.0, np.hypot(50, 50), 50.0]
    np.testing.assert_allclose(L.prism_distance(pts, dev, tgt), expected, atol=1e-12)
    # one lattice step: 25 m in, 30 m out
    assert L.in_prism(pts, dev, tgt, 25.0).tolist() == [True, True, False, False, False]
    # collinear BS-device-target: the longest segment
    d = L.prism_distance([[150, 0, 0], [-10, 5, 0], [250, 0, 0]], [100, 0], [200, 0])
    np.testing.assert_allclose(d, [0.0, np.hypot(10, 5), 50.0], atol=1e-12)


# ---------------------------------------------------------------- settling (Prop. 4)
D = 25.0


def _path(offsets, origin=(-40.0, 13.0, 100.0)):
    return np.asarray(origin) + D * np.asarray(offsets, float)


def test_settling_constructed():
    run_in = [[-k, 0, 0] for k in range(8, 0, -1)]            # flies in, then:
    assert L.settling(_path(run_in + [[0, 0, 0]] * 10), D) == "fixed"
    assert L.settling(_path(run_in + [[0, 0, 0], [1, 0, 0]] * 5), D) == "to-and-fro"
    square = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]] * 3      # 4 pairwise adjacent
    assert L.settling(_path(run_in + square[:10]), D) == "to-and-fro"
    cube5 = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 1, 1]] * 2   # 5 > M points
    assert L.settling(_path(run_in + cube5), D) == "wanders"
    apart = [[0, 0, 0], [1, 0, 0], [2, 0, 0], [1, 0, 0]] * 3      # 0 and 2 not adjacent
    assert L.settling(_path(run_in + apart[:10]), D) == "wanders"
    # only the last L positions count: a wander before them does not matter
    assert L.settling(_path(run_in + [[5, 5, 0]] + [[0, 0, 0]] * 10), D) == "fixed"
    with pytest.raises(ValueError, match="trajectory"):
        L.settling(_path([[0, 0, 0]] * 3), D)


def test_limit_cycle_constructed():
    # 0 -> 1 -> 2 -> 3 -> 2 (cycle {2, 3}); a single action per point
    nxt = np.array([[1], [2], [3], [2]])
    assert L.limit_cycle(nxt, np.zeros(4, int), 0).tolist() == [2, 3]
    nxt = np.array([[1], [1]])
    assert L.limit_cycle(nxt, np.zeros(2, int), 0).tolist() == [1]


# ---------------------------------------------------------------- switching (Fig. 8)
def test_sign_changes_constructed():
    assert L.sign_changes([0.5, 0.2, 1e-12, -0.3, -0.1]) == [3]     # tie carries no sign
    assert L.sign_changes([0.5, 0.2, 0.1]) == []
    assert L.sign_changes([-1, 1, -1]) == [1, 2]
    assert L.sign_changes([0.0, 0.0, -1.0, 0.0, 1.0]) == [4]


def test_convergence_episode_constructed():
    y = np.r_[np.linspace(0, 10, 50), np.full(50, 10.0)]
    c = L.convergence_episode(y, window=5)
    # the 5-average is within 5 % of 10 once its window starts past y = 9.5 ... 9.5 -> 47/48
    assert 47 <= c <= 52
    assert L.convergence_episode(np.full(20, 3.0), window=4) == 4


def test_with_subchannels_equals_fresh_env():
    p = L.QUICK_PARAMS.replace(n_uavs=3, n_subchannels=1)
    env = LatticeEnv.random(p, seed=4, max_cycles=4)
    env.precompute()
    for k in (1, 2, 3):
        shared = L.with_subchannels(env, k)
        fresh = LatticeEnv.random(p.replace(n_subchannels=k), seed=4, max_cycles=4)
        s = env.topology.starts
        masks = env.action_masks()                  # each UAV: its first available move
        e = np.stack([lat.points[lat.next_index[lat.start_index, int(np.argmax(m))]]
                      for lat, m in zip(env.lattices, masks)])
        np.testing.assert_array_equal(shared.cycle_reward(s, e), fresh.cycle_reward(s, e))
        np.testing.assert_allclose(shared.cycle_reward(s, e), cycle(
            s, e, env.topology.devices, env.topology.targets, p.replace(n_subchannels=k)
        ).reward, rtol=1e-12)


# ---------------------------------------------------------------- analyses, quick mode
@pytest.fixture(scope="module")
def fig8(tmp_path_factory):
    out = tmp_path_factory.mktemp("fig8")
    return out, fig8_trajectory.main(out, quick=True, seed=0)


@pytest.fixture(scope="module")
def prop34(tmp_path_factory):
    out = tmp_path_factory.mktemp("prop34")
    return out, prop34_trajectories.main(out, quick=True, seed=0)


def _outputs(out, name):
    for ext in ("png", "csv"):
        assert (out / f"{name}_quick.{ext}").stat().st_size > 0
    return pd.read_csv(out / f"{name}_quick.csv")


def _same_verdicts(a, b):
    assert [(v.claim, v.verdict) for v in a] == [(v.claim, v.verdict) for v in b]
    for x, y in zip(a, b):
        assert x.numbers.keys() == y.numbers.keys()
        for k in x.numbers:
            if isinstance(x.numbers[k], float):
                assert y.numbers[k] == pytest.approx(x.numbers[k], rel=CSV_REL), k
            else:
                assert y.numbers[k] == x.numbers[k], k


def test_fig8_outputs_and_verdicts(fig8):
    out, verdicts = fig8
    df = _outputs(out, "fig8_trajectory")
    vi = df[df.policy.str.startswith("exact")].sort_values("cycle")
    assert len(vi) == 31
    p = um.Params(n_uavs=1, cell_radius=fig8_trajectory.QUICK_RADIUS)
    x = vi[["x_m", "y_m", "z_m"]].to_numpy()
    dev = np.array(fig8_trajectory.DEVICE)
    # the STP columns are the model's at the stored positions (independent evaluation)
    np.testing.assert_allclose(vi.p_u, um.stp_u2d(x, dev, p), rtol=1e-10)
    np.testing.assert_allclose(vi.p_c, um.stp_cellular(x, dev, p), rtol=1e-10)
    pu, pc = um.mode_probabilities(x, dev, p)
    np.testing.assert_allclose(vi.mode_u - vi.mode_c, pu - pc, atol=1e-12)
    # the verdicts' numbers recomputed from the CSV
    v_first, v_prism, v_settle, v_switch = verdicts
    d = vi.dist_target_m.to_numpy()
    assert (v_first.verdict == "holds") == bool(np.all(np.diff(d[:6]) < 0))
    inside = np.mean(L.prism_distance(x, dev, fig8_trajectory.TARGET) <= p.delta)
    assert v_prism.numbers["fraction of positions inside"] == pytest.approx(inside)
    assert v_settle.numbers["exact"] == L.settling(x, p.delta)
    changes = L.sign_changes(pu - pc)
    assert v_switch.numbers["PU-PC sign changes (cycle index)"] == str(changes)
    assert (v_switch.verdict == "holds") == any((pu - pc)[c] < 0 for c in changes)


def test_prop34_outputs_and_verdicts(prop34):
    out, verdicts = prop34
    df = _outputs(out, "prop34_trajectories")
    paths = pd.read_csv(out / "prop34_trajectories_quick_paths.csv")
    ex = df[df.policy == "exact"]
    assert len(ex) == prop34_trajectories.N_QUICK
    delta = um.Params().delta
    # every row's tests recomputed from its stored trajectory
    for _, r in df.iterrows():
        tr = paths[(paths.config == r.config) & (paths.policy == r.policy)] \
            .sort_values("cycle")[["x_m", "y_m", "z_m"]].to_numpy()
        assert len(tr) == 31
        res = prop34_trajectories.analyse_trajectory(
            tr, [r.device_x, r.device_y], [r.target_x, r.target_y], delta)
        assert res["inside"] == r.inside and res["settle"] == r.settle
        assert res["max_dist_m"] == pytest.approx(r.max_dist_m, rel=CSV_REL, abs=1e-9)
    v3, v4, v4_limit = verdicts[0], verdicts[1], verdicts[2]
    assert v3.numbers["fraction inside (whole trajectory)"] == pytest.approx(ex.inside.mean())
    assert v3.verdict == prop34_trajectories._grade(ex.inside.mean())
    assert v4.verdict == prop34_trajectories._grade(ex.settles.mean())
    assert v4_limit.verdict == prop34_trajectories._grade(ex.limit_adjacent.astype(bool).mean())
    again = prop34_trajectories.verdicts(df, "prop34_trajectories_quick.png")
    assert [(v.claim, v.verdict, v.numbers) for v in again] == \
        [(v.claim, v.verdict, v.numbers) for v in verdicts]
    assert (df[df.policy == "dqn"].fraction_of_exact <= 1 + 1e-12).all()


# ---------------------------------------------------------------- verdicts from stored runs
@pytest.mark.parametrize("which", ["fig8", "prop34"])   # Figs. 6-7: tests/test_fig67.py
def test_from_stored_recomputes_the_verdicts_and_redraws(which, request):
    """Each learning analysis recomputes its verdicts from the tables a run stored (what
    ``python3 -m analysis`` does when it does not train), equal to the run's own, and redraws
    its figure from them."""
    out, verdicts = request.getfixturevalue(which)
    module = {"fig8": fig8_trajectory, "prop34": prop34_trajectories}[which]
    png = out / f"{module.NAME}_quick.png"
    png.unlink()
    again, used = module.from_stored(out, quick=True)
    _same_verdicts(verdicts, again)
    assert png.stat().st_size > 0 and all((out / f).is_file() for f in used)
    with pytest.raises(FileNotFoundError):
        module.from_stored(out / "empty", quick=True)


def test_train_cli_reproduces_a_figure_dqn_run(prop34, tmp_path, capsys):
    """`u2dmarkov train` with a figure's seed, episodes and set-up trains the very same DQN
    as the figure: here the quick Propositions 3-4 DQN of configuration 0 (one UAV, 100 m
    cell, seed 0; Fig. 8 builds its DQN the same way, with 20 episodes on a 400 m cell):
    the same greedy utility, bit for bit, and the same trajectory."""
    from u2dmarkov import cli
    from u2dmarkov.policies import evaluate
    from u2dmarkov.dqn import MultiAgentDQN

    out, _ = prop34
    rows = pd.read_csv(out / "prop34_trajectories_quick.csv")
    paths = pd.read_csv(out / "prop34_trajectories_quick_paths.csv")
    r = rows[(rows.config == 0) & (rows.policy == "dqn")].iloc[0]
    path = paths[(paths.config == 0) & (paths.policy == "dqn")].sort_values("cycle")
    argv = ["train", "--algo", "dqn", "--episodes",
            str(prop34_trajectories.DQN_EPISODES_QUICK), "--seed", "0", "--n-uavs", "1",
            "--cell-radius", repr(L.QUICK_RADIUS),
            "--device", f"{float(r.device_x)!r},{float(r.device_y)!r}",
            "--target", f"{float(r.target_x)!r},{float(r.target_y)!r}", "--max-cycles", "30",
            "--out", str(tmp_path), "--quiet"]
    assert cli.main(argv) == 0, capsys.readouterr().err
    meta = __import__("json").loads((tmp_path / "checkpoint.json").read_text())
    assert meta["result"]["total_utility"] == r.utility             # CSV: repr round trip
    team = MultiAgentDQN.load(tmp_path / "checkpoint.npz")
    p = um.Params(n_uavs=1, cell_radius=L.QUICK_RADIUS)
    env = LatticeEnv.from_positions([[r.device_x, r.device_y, 0.0]],
                                    [[r.target_x, r.target_y, 0.0]], p, max_cycles=30)
    ev = evaluate(env, lambda o, i: team.act(o, i, greedy=True))
    np.testing.assert_array_equal(ev.trajectory[:, 0], path[["x_m", "y_m", "z_m"]].to_numpy())
