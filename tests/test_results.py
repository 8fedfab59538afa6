"""u2dmarkov.results (read, summary) and ``u2dmarkov compare``, on a tiny sweep folder made
as a user makes one (``u2dmarkov sweep`` in a subprocess): typed tables equal to what
pandas reads, damaged files named by line, summaries and baseline differences against an
independent recomputation, and the command run as a user runs it (default flags, --by,
--plot), its refusals one line and exit 2 before any work."""
import json
import shutil
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

import u2dmarkov.results as R
from u2dmarkov.runs.spec import DETERMINISTIC_ALGOS, SweepSpec
from u2dmarkov.util.provenance import PROVENANCE_FIELDS

#: The tiny sweep (N = 2, 100 m cell, C = 5, 4 episodes): 3 topologies x 2 seeds of the
#: DQN and PG, the two fixed policies, K = 1 and 2: 36 runs, a few seconds.
TINY = {"algos": ["dqn", "pg", "hover", "to-target"], "seeds": 2, "topology_seeds": [0, 1, 2],
        "budget": 20, "max_cycles": 5, "hidden": 0, "eval_every": 2,
        "cross": {"n_subchannels": [1, 2]}, "params": {"n_uavs": 2, "cell_radius": 100.0}}
#: Numbers re-derived by pandas/scipy in float64 from the same values: rounding only.
REL = 1e-9
#: Generous: only to stop a hang (never a timing assertion).
TIMEOUT = 600


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "u2dmarkov", *map(str, args)],
                          capture_output=True, text=True, timeout=TIMEOUT, cwd=cwd)


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    root = tmp_path_factory.mktemp("results")
    spec = root / "tiny.json"
    spec.write_text(json.dumps(TINY))
    r = _cli("sweep", spec, "--out", root / "sweep", "--workers", 1, "--quiet")
    assert r.returncode == 0, r.stderr
    return root / "sweep"


def _copy(sweep, tmp_path):
    dst = tmp_path / "copy"
    shutil.copytree(sweep, dst)
    return dst


# --------------------------------------------------------------------------- reading
def test_read_sweep_types_every_column_and_equals_pandas(sweep):
    df = R.read_sweep(sweep)
    assert len(df) == SweepSpec.from_dict(TINY).n_runs == 36
    d = df.dtypes
    assert d["seed"] == "Int64" and d["run_seed"] == "Int64"
    assert {str(d[c]) for c in ("topology_seed", "episodes", "budget", "n_subchannels")} \
        == {"int64"}
    assert {str(d[c]) for c in ("total_utility", "utility_uav_0", "exploitability",
                                "seconds")} == {"float64"}
    assert df.seed[df.algo.isin(DETERMINISTIC_ALGOS)].isna().all()
    raw = pd.read_csv(sweep / "runs.csv")
    typed = ["seed", "run_seed", *PROVENANCE_FIELDS]     # pandas guesses these (below)
    pd.testing.assert_frame_equal(df.drop(columns=typed), raw.drop(columns=typed),
                                  check_dtype=False)
    # provenance: text even where pandas would read a commit of digits (or "1e5...") as a
    # number; ``dirty`` a nullable boolean (empty for an installed package, where pandas
    # reads NaN)
    assert str(d["dirty"]) == "boolean"
    for c in PROVENANCE_FIELDS:
        if c != "dirty":
            assert df[c].map(type).eq(str).all(), c
    texts = pd.read_csv(sweep / "runs.csv", dtype=str, keep_default_na=False)["dirty"]
    assert [None if v is pd.NA else bool(v) for v in df["dirty"]] == \
        [{"True": True, "False": False, "": None}[t] for t in texts]
    assert R.read_sweep(sweep, status="ok").shape == df.shape
    assert R.read_sweep(sweep, status="diverged").empty


def test_read_curves_is_every_learner_curve_stacked(sweep):
    runs = R.read_sweep(sweep)
    c = R.read_curves(sweep)
    assert list(c.columns) == ["key", "algo", "seed", "topology_seed", "n_subchannels",
                               "episode", "env_steps", "train_total", "greedy_total"]
    learners = runs[~runs.algo.isin(DETERMINISTIC_ALGOS)]
    assert set(c.key) == set(learners.key) and set(c.algo) == {"dqn", "pg"}
    for key in learners.key[:3]:
        one = pd.read_csv(sweep / "runs" / key / "curve.csv")
        got = c[c.key == key].reset_index(drop=True)
        pd.testing.assert_frame_equal(got[list(one.columns)], one, check_dtype=False)
        assert got.episode.tolist() == list(range(1, 5))
    sub = R.read_curves(sweep, runs[runs.algo == "pg"])
    assert set(sub.algo) == {"pg"} and str(sub.seed.dtype) == "Int64"
    assert R.read_curves(sweep, runs[runs.algo == "hover"]).empty


@pytest.mark.parametrize("edit, message", [
    (lambda ls: ls.__setitem__(4, ls[4].replace(",ok,", ",ok,abc,", 1)),
     rf"line 5: {17 + len(PROVENANCE_FIELDS)} fields, the header has "
     rf"{16 + len(PROVENANCE_FIELDS)}"),
    (lambda ls: ls.__setitem__(3, ",".join(ls[3].split(",")[:9] + ["abc"]
                                           + ls[3].split(",")[10:])),
     r"line 4: column 'total_utility': 'abc' is not a number"),
    (lambda ls: ls.__setitem__(6, ",".join(["../../x"] + ls[6].split(",")[1:])),
     r"line 7: key '../../x' is not a run key"),
    (lambda ls: ls.__setitem__(6, ",".join([ls[2].split(",")[0]] + ls[6].split(",")[1:])),
     r"line 7: key '.*' repeats line 3"),
    (lambda ls: ls.__setitem__(2, ",".join(ls[2].split(",")[:3] + ["x"]
                                           + ls[2].split(",")[4:])),
     r"line 3: column 'topology_seed': 'x' is not an integer"),
    (lambda ls: ls.__setitem__(0, ls[0].replace("total_utility", "total")),
     r"line 1: columns \['total_utility'\] are missing"),
])
def test_a_damaged_runs_csv_is_named_by_file_and_line(sweep, tmp_path, edit, message):
    d = _copy(sweep, tmp_path)
    lines = (d / "runs.csv").read_text().splitlines()
    edit(lines)
    (d / "runs.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match="runs.csv'?, " + message):
        R.read_sweep(d)


def test_a_damaged_curve_is_named_by_file_and_line(sweep, tmp_path):
    d = _copy(sweep, tmp_path)
    key = R.read_sweep(d).key[0]
    path = d / "runs" / key / "curve.csv"
    lines = path.read_text().splitlines()
    lines[2] = "2,10,oops,"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match=r"curve.csv', line 3: column 'train_total': "
                                         r"'oops' is not a number"):
        R.read_curves(d)


def test_not_a_sweep_folder(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        R.read_sweep(tmp_path / "none")
    (tmp_path / "f").write_text("x")
    with pytest.raises(ValueError, match="is a file"):
        R.read_sweep(tmp_path / "f")
    with pytest.raises(ValueError, match="no spec.json and no runs.csv"):
        R.read_sweep(tmp_path)
    (tmp_path / "spec.json").write_text("{}")
    (tmp_path / "runs.csv").write_text("key\n")
    with pytest.raises(ValueError, match="is not a sweep's spec.json"):
        R.sweep_info(tmp_path)
    with pytest.raises(TypeError, match="folder must be a path"):
        R.read_sweep(3)


# --------------------------------------------------------------------------- summaries
def test_summarize_against_an_independent_recomputation(sweep):
    runs = R.read_sweep(sweep)
    s = R.summarize(runs, ("algo", "n_subchannels"))
    assert len(s) == 8
    for r in s.itertuples():
        g = runs[(runs.algo == r.algo) & (runs.n_subchannels == r.n_subchannels)]
        by = g.groupby("topology_seed").total_utility
        assert r.mean == pytest.approx(by.mean().mean(), rel=REL)
        ci = sps.ttest_1samp(by.mean(), 0.0).confidence_interval(0.95)
        assert (r.random_low, r.random_high) == pytest.approx((ci.low, ci.high), rel=REL)
        assert r.exact == (r.algo in DETERMINISTIC_ALGOS)
        assert np.isnan(r.fixed_low) == (r.exact or bool((by.var() == 0).all()))


def test_compare_to_baseline_against_an_independent_recomputation(sweep):
    runs = R.read_sweep(sweep)
    c = R.compare_to_baseline(runs, "to-target", by=("n_subchannels",))
    assert set(c.algo) == {"dqn", "pg", "hover"} and (c.baseline == "to-target").all()
    for k, g in c.groupby("n_subchannels"):
        raw = []
        for r in g.itertuples():
            a = runs[(runs.algo == r.algo) & (runs.n_subchannels == k)]
            b = runs[(runs.algo == "to-target") & (runs.n_subchannels == k)]
            d = (a.groupby("topology_seed").total_utility.mean()
                 - b.groupby("topology_seed").total_utility.mean())
            t = sps.ttest_1samp(d, 0.0)
            ci = t.confidence_interval(0.95)
            assert r.estimate == pytest.approx(d.mean(), rel=REL)
            assert (r.random_low, r.random_high, r.random_p) == pytest.approx(
                (ci.low, ci.high, t.pvalue), rel=1e-7)
            assert r.fixed_exact == (r.algo == "hover") and r.n_topologies == 3
            raw.append(t.pvalue)
        # Holm over the three algos of the group, by hand
        order = np.argsort(raw)
        want, run = np.empty(3), 0.0
        for i, j in enumerate(order):
            run = max(run, min(1.0, (3 - i) * raw[j]))
            want[j] = run
        assert g.random_p_holm.to_numpy() == pytest.approx(want, rel=1e-7)
    with pytest.raises(ValueError, match="baseline 'ppo' is not an algo"):
        R.compare_to_baseline(runs, "ppo")
    with pytest.raises(ValueError, match="no column"):
        R.summarize(runs, ("algo", "lr"))


def test_paired_pools_within_a_topology_for_the_random_reading(sweep):
    runs = R.read_sweep(sweep)
    c = R.paired(R.select(runs, algo="dqn"), R.select(runs, algo="hover"),
                 within=("n_subchannels",))
    d = (runs[runs.algo == "dqn"].groupby(["topology_seed", "n_subchannels"]).total_utility
         .mean() - runs[runs.algo == "hover"].set_index(["topology_seed", "n_subchannels"])
         .total_utility).groupby("topology_seed").mean()
    ci = sps.ttest_1samp(d, 0.0).confidence_interval(0.95)
    assert c.random.n_topologies == 3 and c.random.df == 2
    assert (c.random.low, c.random.high) == pytest.approx((ci.low, ci.high), rel=REL)
    assert c.fixed.n_topologies == 6 and not c.fixed.exact
    assert R.paired(R.select(runs, algo="dqn"), runs.iloc[:0]) is None


# --------------------------------------------------------------------------- the command
def _numbers(line):
    return [float(x) for x in line.replace("[", " ").replace("]", " ").replace(",", " ")
            .split() if x.lstrip("+-").replace(".", "", 1).isdigit()]


def test_compare_as_a_user_runs_it(sweep):
    r = _cli("compare", sweep)
    assert r.returncode == 0 and r.stderr == "", r.stderr
    out = r.stdout
    assert "algo - to-target" in out and "n_subchannels = 1" in out and \
        "n_subchannels = 2" in out
    assert "topologies random" in out and "topologies fixed" in out and "p_Holm" in out
    # the printed means and intervals are the library's
    s = R.summarize(R.read_sweep(sweep), ("algo", "n_subchannels"))
    block = out.split("n_subchannels = 2")[1]
    for algo in TINY["algos"]:
        row = s[(s.algo == algo) & (s.n_subchannels == 2)].iloc[0]
        line = next(ln for ln in block.splitlines() if ln.split()[:1] == [algo])
        nums = _numbers(line)
        assert nums[2] == pytest.approx(row["mean"], abs=5e-4)
        assert nums[3:5] == pytest.approx([row.random_low, row.random_high], abs=5e-4)
        assert ("exact" in line) == (algo in DETERMINISTIC_ALGOS)
    assert not (sweep / "compare.png").exists()          # nothing written without --plot


def test_compare_by_a_key_and_the_plot(sweep, tmp_path):
    png = tmp_path / "figs" / "cmp.png"
    r = _cli("compare", sweep, "--baseline", "hover", "--by", "n_subchannels", "--plot", png)
    assert r.returncode == 0, r.stderr
    assert "algo - hover" in r.stdout and str(png) in r.stdout
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    table = pd.read_csv(png.with_suffix(".csv"))
    assert {"algo", "n_subchannels", "mean", "random_low", "fixed_low", "exact"} <= \
        set(table.columns)
    assert [p.name for p in png.parent.iterdir() if p.name.startswith(".")] == []


@pytest.mark.parametrize("args, message", [
    (["{tmp}/none"], "is not a sweep folder: it does not exist"),
    (["{tmp}"], "is not a sweep folder: it has no spec.json"),
    (["{sweep}", "--baseline", "ppo"], "--baseline must be an algo of the sweep"),
    (["{sweep}", "--by", "lr"], "--by must be a crossed key of the sweep"),
    (["{sweep}", "--plot", "{tmp}/out.pdf"], "--plot must name a .png file"),
    (["{sweep}", "--plot", "{file}/x.png"], "is a file, not a folder"),
    (["{sweep}", "--baseline", "ppo", "--plot", "{tmp}/new/x.png"], "--baseline"),
])
def test_bad_input_is_one_line_exit_2_before_any_work(sweep, tmp_path, args, message):
    (tmp_path / "file").write_text("x")
    argv = [a.format(tmp=tmp_path, sweep=sweep, file=tmp_path / "file") for a in args]
    r = _cli("compare", *argv)
    assert r.returncode == 2 and r.stdout == ""
    assert len(r.stderr.strip().splitlines()) == 1 and message in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "new").exists()                # no output path touched


def test_runs_without_a_utility_are_left_out_and_counted(sweep, tmp_path):
    """A diverged run (status diverged, empty utilities) is read as NaN, left out of the
    statistics, and the command says so."""
    import csv

    d = _copy(sweep, tmp_path)
    with open(d / "runs.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    key = "dqn-t0-s0-n_subchannels=1"
    for r in rows:
        if r["key"] == key:
            r.update(status="diverged", total_utility="", utility_uav_0="", utility_uav_1="")
    with open(d / "runs.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    runs = R.read_sweep(d)
    assert np.isnan(runs.set_index("key").total_utility[key])
    assert len(R.read_sweep(d, status="ok")) == 35
    s = R.summarize(runs, ("algo", "n_subchannels"))
    assert s[(s.algo == "dqn") & (s.n_subchannels == 1)].n_runs.item() == 5
    r = _cli("compare", d)
    assert r.returncode == 0 and "1 without a utility" in r.stdout, r.stderr
