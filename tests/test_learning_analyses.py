"""The learning analyses (Figs. 6-8, Propositions 3-4): the verdict logic on constructed
inputs with known answers, and each analysis in quick mode -- outputs written, verdicts
consistent with the CSV behind them, CSV numbers checked against independent recomputation."""
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given
from hypothesis import strategies as st

import u2dmarkov as um
from analysis import fig8_trajectory, prop34_trajectories
from analysis import learning_common as L
from u2dmarkov.results import stats
from u2dmarkov.markov.cycle import cycle
from u2dmarkov.game.env import LatticeEnv
from u2dmarkov.game.optimum import solve_uav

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
    return True


def test_fig8_outputs_and_verdicts(fig8):
    out, verdicts = fig8
    df = _outputs(out, "fig8_trajectory")
    alone = df[df.setting == fig8_trajectory.ALONE]
    vi = alone[alone.policy == fig8_trajectory.EXACT].sort_values("cycle")
    assert len(vi) == 31
    p = um.Params(n_uavs=1, cell_radius=fig8_trajectory.QUICK_RADIUS)
    x = vi[["x_m", "y_m", "z_m"]].to_numpy()
    dev = np.array(fig8_trajectory.DEVICE)
    # the STP columns are the model's at the stored positions (independent evaluation)
    np.testing.assert_allclose(vi.p_u, um.stp_u2d(x, dev, p), rtol=1e-10)
    np.testing.assert_allclose(vi.p_c, um.stp_cellular(x, dev, p), rtol=1e-10)
    pu, pc = um.mode_probabilities(x, dev, p)
    np.testing.assert_allclose(vi.mode_u - vi.mode_c, pu - pc, atol=1e-12)
    # seeds: QUICK_SEEDS DQN runs alone and with competitors, a best response per team
    comp = df[df.setting == fig8_trajectory.COMPETE]
    seeds = list(range(fig8_trajectory.QUICK_SEEDS))
    for frame, pol in ((alone, fig8_trajectory.DQN), (comp, fig8_trajectory.DQN),
                       (comp, fig8_trajectory.BEST_TO_DQN)):
        assert sorted(frame[frame.policy == pol].seed.unique().tolist()) == seeds
    assert (comp.n_uavs == fig8_trajectory.N_COMPETE_QUICK).all()
    # no DQN beats its exact reference (the 30-cycle optimum / the best response)
    for frame in (alone, comp):
        d = frame[frame.policy == fig8_trajectory.DQN]
        assert (d.utility <= d.reference_utility * (1 + 1e-12)).all()
    # the verdicts' numbers recomputed from the CSV
    v_first, v_prism, v_settle, v_switch, v_alone, v_team = verdicts
    d = vi.dist_target_m.to_numpy()
    assert (v_first.verdict == "holds") == bool(np.all(np.diff(d[:6]) < 0))
    inside = np.mean(L.prism_distance(x, dev, fig8_trajectory.TARGET) <= p.delta)
    assert v_prism.numbers["fraction of positions inside"] == pytest.approx(inside)
    assert v_settle.numbers["exact"] == L.settling(x, p.delta)
    su, sc = um.stp_u2d(x, dev, p), um.stp_cellular(x, dev, p)
    cross = L.sign_changes(su - sc)
    assert v_switch.numbers["P^u = P^c crossing (cycle index)"] == str(cross)
    assert v_switch.numbers["PU = PC crossing (cycle index)"] == str(L.sign_changes(pu - pc))
    assert (v_switch.verdict == "holds") == any((su - sc)[c] < 0 for c in cross)
    # the DQN gaps: the one-sample interval of the stored per-seed differences
    gaps = (alone[alone.policy == fig8_trajectory.DQN].groupby("seed")
            .apply(lambda g: g.utility.iloc[0] - g.reference_utility.iloc[0]).to_numpy())
    ref = stats.mean_interval({0: gaps}, reading="fixed")
    assert v_alone.numbers["DQN - optimum"] == round(ref.estimate, 4)
    assert v_alone.verdict == stats.verdict(ref, ">=")


def test_fig8_paper_geometry_crossings():
    """On the full 500 m cell the exact lone trajectory's P^u = P^c crossing is at cycle 10
    and the PU = PC crossing at cycle 14 (the numbers the report quotes; the paper: 9)."""
    p = um.Params(n_uavs=1)
    env = LatticeEnv.from_positions([fig8_trajectory.DEVICE], [fig8_trajectory.TARGET], p,
                                    max_cycles=fig8_trajectory.CYCLES)
    x = solve_uav(env, 0, "hover").trajectory
    dev = np.array(fig8_trajectory.DEVICE)
    assert L.sign_changes(um.stp_u2d(x, dev, p) - um.stp_cellular(x, dev, p)) == [10]
    pu, pc = um.mode_probabilities(x, dev, p)
    assert L.sign_changes(pu - pc) == [14]


def test_prop34_outputs_and_verdicts(prop34):
    out, verdicts = prop34
    df = _outputs(out, "prop34_trajectories")
    paths = pd.read_csv(out / "prop34_trajectories_quick_paths.csv")
    ex = df[df.policy == "exact"]
    assert len(ex) == prop34_trajectories.N_QUICK
    delta = um.Params().delta
    # every row's tests recomputed from its stored trajectory
    for _, r in df.iterrows():
        sel = (paths.config == r.config) & (paths.policy == r.policy)
        if r.policy == "dqn":
            sel &= paths.seed == r.seed
        tr = paths[sel].sort_values("cycle")[["x_m", "y_m", "z_m"]].to_numpy()
        assert len(tr) == 31
        res = prop34_trajectories.analyse_trajectory(
            tr, [r.device_x, r.device_y], [r.target_x, r.target_y], delta)
        assert res["inside"] == r.inside and res["settle"] == r.settle
        assert res["max_dist_m"] == pytest.approx(r.max_dist_m, rel=CSV_REL, abs=1e-9)
    # configuration c is LatticeEnv.random(params, seed=c): its own seed
    p = um.Params(n_uavs=1, cell_radius=L.QUICK_RADIUS)
    for _, r in ex.iterrows():
        dev = LatticeEnv.random(p, seed=int(r.config)).topology.devices[0]
        assert (r.device_x, r.device_y) == (dev[0], dev[1])
    # the DQN rows are the quick spec's runs, with the sweep's run seeds
    spec = prop34_trajectories.dqn_spec(quick=True)
    want = {(r.topology_seed, r.seed, r.run_seed) for r in spec.runs() if r.algo == "dqn"}
    dq = df[df.policy == "dqn"]
    assert set(zip(dq.config, dq.seed, dq.run_seed)) == want
    v3, v4, v4_limit = verdicts[0], verdicts[1], verdicts[2]
    assert v3.numbers["rate"] == pytest.approx(ex.inside.mean())
    assert v3.numbers["failing configurations"] == int((~ex.inside).sum())
    # a universal claim on exact data: holds iff no counterexample, else fails
    assert v3.verdict == ("holds" if ex.inside.all() else "fails")
    assert v4.verdict == ("holds" if ex.settles.all() else "fails")
    assert v4_limit.verdict == ("holds" if ex.limit_adjacent.astype(bool).all() else "fails")
    again = prop34_trajectories.verdicts(df, "prop34_trajectories_quick.png")
    assert [(v.claim, v.verdict, v.numbers) for v in again] == \
        [(v.claim, v.verdict, v.numbers) for v in verdicts]
    # the DQN is below the exact 30-cycle optimum; the constrained optimum below it too
    assert (dq.fraction_of_optimum <= 1 + 1e-12).all()
    assert ((ex.constrained_loss >= -1e-12) & (ex.constrained_loss < 1)).all()
    # the class table's bookkeeping
    cls = pd.read_csv(out / "prop34_trajectories_quick_classes.csv").set_index("class")
    assert cls.loc["all", "configs"] == len(ex)
    assert cls.loc["all", "failing"] == int((~ex.inside).sum())
    assert cls.drop("all").configs.sum() == len(ex)


def _tables(out):
    """The bytes of every table in ``out`` (not the caches)."""
    return {p.name: p.read_bytes() for p in sorted(out.glob("*.csv"))}


def _exact(verdicts):
    """Verdicts as text: numbers by repr, so equal means equal bit for bit (NaN too)."""
    return [(v.claim, v.verdict, {k: repr(x) for k, x in v.numbers.items()}) for v in verdicts]


@pytest.mark.parametrize("which", ["fig8", "prop34"])
def test_a_rerun_from_the_run_cache_is_the_first_run(which, request, monkeypatch):
    """A rerun into the same folder trains nothing: every DQN run comes from its cached file
    (fig8_runs_quick/, prop34_runs_quick/), and the verdicts and every table are the first
    run's, bit for bit (issue 17: a cached Prop. 3 number moved by an ulp; D42)."""
    out, verdicts = request.getfixturevalue(which)
    module = {"fig8": fig8_trajectory, "prop34": prop34_trajectories}[which]
    cached = sorted((out / f"{module.RUNS_DIR}_quick").glob("*.csv"))
    if which == "prop34":
        spec = prop34_trajectories.dqn_spec(quick=True)
        assert len(cached) == sum(r.algo == "dqn" for r in spec.runs())
    else:
        assert len(cached) == 2 * fig8_trajectory.QUICK_SEEDS        # alone, competitors
    before = _tables(out)

    def no_training(*args, **kwargs):
        raise AssertionError("trained although the run is cached")
    monkeypatch.setattr(prop34_trajectories, "train_run", no_training)
    monkeypatch.setattr(L, "run", no_training)
    again = module.main(out, quick=True)
    assert _exact(again) == _exact(verdicts)
    assert _tables(out) == before


@given(st.integers(0, 2 ** 32 - 1))
def test_prism_distance_does_not_depend_on_memory_layout(seed):
    """The same points in C and in Fortran order (a trajectory computed, and read back from
    its cache) give the same distances bit for bit; with a matrix product they differed by
    an ulp, and a rerun from the cache changed a reported number."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-500, 500, (31, 3))
    dev, tgt = rng.uniform(-400, 400, 2), rng.uniform(-400, 400, 2)
    a = L.prism_distance(np.ascontiguousarray(pts), dev, tgt)
    b = L.prism_distance(np.asfortranarray(pts), dev, tgt)
    assert a.tobytes() == b.tobytes()


def test_constrained_optimum_against_a_slow_dynamic_programme():
    """The triangle-constrained optimum equals a plain-Python backward induction over the
    allowed points whose rewards come from ``env.cycle_reward`` (the chain, not the reward
    table), and restricting to every point gives the unconstrained optimum."""
    p = um.Params(n_uavs=1, cell_radius=60.0)
    env = LatticeEnv.random(p, seed=4, max_cycles=6)
    lat = env.lattice(0)
    dev, tgt = env.topology.devices[0], env.topology.targets[0]
    allowed = L.prism_distance(lat.points, dev, tgt) <= p.delta
    assert 0 < allowed.sum() < lat.n_points
    u_con, u_opt, path = prop34_trajectories.constrained_optimum(env, allowed, horizon=6)
    assert allowed[path].all() and u_con <= u_opt
    pts = np.flatnonzero(allowed)
    r = {(k, a): env.cycle_reward(lat.points[k][None], lat.points[n][None])[0]
         for k in pts for a, n in enumerate(lat.next_index[k]) if n >= 0 and allowed[n]}
    v = dict.fromkeys(pts, 0.0)
    for _ in range(6):
        v = {k: max(r[k, a] + p.discount * v[lat.next_index[k, a]]
                    for a in range(27) if (k, a) in r) for k in pts}
    assert u_con == pytest.approx(v[lat.start_index], rel=1e-9)
    everything = prop34_trajectories.constrained_optimum(env, np.ones(lat.n_points, bool), 6)
    assert everything[0] == pytest.approx(u_opt, rel=1e-12)
    assert everything[1] == u_opt
    with pytest.raises(ValueError, match="allowed"):
        prop34_trajectories.constrained_optimum(env, np.zeros(lat.n_points, bool))


@given(st.floats(-400, 400), st.floats(-400, 400), st.floats(-400, 400), st.floats(-400, 400))
def test_triangle_geometry(dx, dy, tx, ty):
    """Smallest angle at most 60 degrees and the angles sum to 180 (law of cosines against
    atan2 angles); the off-axis angle is in [0, 22.5] and invariant under a 45-degree
    rotation of the plane."""
    g = prop34_trajectories.geometry([dx, dy], [tx, ty])
    assert 0.0 <= g["off_axis_deg"] <= 22.5 + 1e-9
    assert 0.0 <= g["compactness"] <= 3 ** 0.5 / 36 + 1e-12
    pts = np.array([[0.0, 0.0], [dx, dy], [tx, ty]])
    if g["min_angle_deg"] > 0.1:
        ang = []
        for i in range(3):
            u, w = pts[(i + 1) % 3] - pts[i], pts[(i + 2) % 3] - pts[i]
            ang.append(abs(np.degrees(np.arctan2(u[0] * w[1] - u[1] * w[0], u @ w))))
        assert sum(ang) == pytest.approx(180.0, abs=1e-6)
        assert g["min_angle_deg"] == pytest.approx(min(ang), abs=1e-6)
        c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
        rot = pts @ np.array([[c, s], [-s, c]])
        h = prop34_trajectories.geometry(rot[1], rot[2])
        assert h["off_axis_deg"] == pytest.approx(g["off_axis_deg"], abs=1e-6)
        assert h["min_angle_deg"] == pytest.approx(g["min_angle_deg"], abs=1e-6)


# ---------------------------------------------------------------- verdicts from stored runs
_LAYOUT = {"fig8": ("fig8_trajectory.csv", "setting"),
           "prop34": ("prop34_trajectories.csv", "constrained_loss")}


@pytest.mark.parametrize("which", ["fig8", "prop34"])
def test_committed_tables_give_the_committed_verdicts(which):
    """The Fig. 8 and Propositions 3-4 verdicts recomputed from the committed tables in
    figures/ equal those of figures/report.json (what ``python3 -m analysis`` writes)."""
    from analysis.common import read_report

    figs = Path(__file__).resolve().parents[1] / "figures"
    table, column = _LAYOUT[which]
    if not (figs / table).is_file():
        pytest.skip(f"figures/{table} not committed yet (its full run is pending)")
    if column not in pd.read_csv(figs / table, nrows=1):
        pytest.skip(f"figures/{table} is of the layout before {column!r} (full run pending)")
    module = {"fig8": fig8_trajectory, "prop34": prop34_trajectories}[which]
    df = pd.read_csv(figs / table)
    again = (module.verdicts(df, module.NAME + ".png", um.Params().delta) if which == "fig8"
             else module.verdicts(df, module.NAME + ".png"))
    stored = [v for v in read_report(figs) if v.analysis == module.NAME]
    assert stored and _same_verdicts(stored, again)


@pytest.mark.parametrize("which", ["fig8", "prop34"])   # Figs. 6-7: tests/test_fig67.py
def test_from_stored_recomputes_the_verdicts_and_redraws(which, request):
    """Each learning analysis recomputes its verdicts from the tables a run stored (what
    ``python3 -m analysis`` does when it does not train), equal to the run's own bit for bit,
    leaves the tables as they were, and redraws its figure from them."""
    out, verdicts = request.getfixturevalue(which)
    module = {"fig8": fig8_trajectory, "prop34": prop34_trajectories}[which]
    png = out / f"{module.NAME}_quick.png"
    png.unlink()
    before = _tables(out)
    again, used = module.from_stored(out, quick=True)
    assert _exact(again) == _exact(verdicts)                        # bit for bit (D42)
    assert _tables(out) == before        # an integer seed read back was rewritten as 0.0
    assert png.stat().st_size > 0 and all((out / f).is_file() for f in used)
    with pytest.raises(FileNotFoundError):
        module.from_stored(out / "empty", quick=True)


def test_train_cli_reproduces_a_figure_dqn_run(prop34, tmp_path, capsys):
    """`u2dmarkov train` with a figure's seed, episodes and set-up trains the very same DQN
    as the figure: here the quick Propositions 3-4 DQN of configuration 0 (one UAV, 100 m
    cell, the sweep's run seed; Fig. 8 builds its DQN the same way, with 20 episodes on a 400 m cell):
    the same greedy utility, bit for bit, and the same trajectory."""
    from u2dmarkov.cli import main as cli
    from u2dmarkov.game.policies import evaluate
    from u2dmarkov.learn.dqn import MultiAgentDQN

    out, _ = prop34
    rows = pd.read_csv(out / "prop34_trajectories_quick.csv")
    paths = pd.read_csv(out / "prop34_trajectories_quick_paths.csv")
    r = rows[(rows.config == 0) & (rows.policy == "dqn")].iloc[0]
    path = paths[(paths.config == 0) & (paths.policy == "dqn") & (paths.seed == r.seed)] \
        .sort_values("cycle")
    argv = ["train", "--algo", "dqn", "--episodes",
            str(prop34_trajectories.QUICK_SPEC["episodes"]), "--seed", str(int(r.run_seed)),
            "--n-uavs", "1",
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
