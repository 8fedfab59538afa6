"""Figs. 6 and 7 from the sweep runner (analysis/fig6_utility.py, analysis/fig7_learning.py):
quick mode end to end, the summary tables against an independent recomputation from the
stored runs, the verdicts recomputed from the runs tables (the quick folder, and the
committed full folders when the checkout has them, against figures/report.json), and the
report machinery recomputing them without training."""
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

import u2dmarkov as um
from analysis import fig6_utility as F6
from analysis import fig7_learning as F7
from analysis import learning_sweep as LS
from analysis import registry
from u2dmarkov.runs import execute as E, folder as F, spec as SP
from u2dmarkov.markov.cycle import cycle
from u2dmarkov.game.env import LatticeEnv

ROOT = Path(__file__).resolve().parents[1]
#: Summary numbers re-derived by plain pandas/scipy in float64: rounding only.
REL = 1e-9


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("figs67")
    return out, F6.main(out, quick=True), F7.main(out, quick=True)


def _key(v):
    return (v.claim, v.verdict, v.numbers)


def _conjunction(v, reading):
    """The verdict of a claim from its cases' verdicts of one reading (their text ends
    each reading with ': <verdict>')."""
    words = [x.split(f"; {reading} ", 1)[1].split(";")[0].rsplit(": ", 1)[1]
             for k, x in v.numbers.items() if "->" in k or " - " in k]
    return ("holds" if all(w == "holds" for w in words) else
            "fails" if "fails" in words else "inconclusive")


def test_fig6_quick_runs_every_algo_and_the_summary_is_recomputable(quick):
    out, _, _ = quick
    runs = pd.read_csv(out / "runs" / "fig6" / F.RUNS)
    spec = SP.SweepSpec.from_dict(F6.QUICK_SPEC)
    assert set(runs.algo) == set(F6.QUICK_SPEC["algos"]) and len(runs) == spec.n_runs
    table = pd.read_csv(out / "fig6_utility_quick.csv")
    assert list(table.columns) == ["quantity", "algo", "K", "mean", "exact", "random_low",
                                   "random_high", "fixed_low", "fixed_high", "n_runs",
                                   "n_topologies"]
    # independent: per topology the seed mean, the mean over topologies; the random
    # reading a t-interval over the topology means, the fixed one Welch (none if exact)
    for r in table.itertuples():
        g = runs[(runs.algo == r.algo) & (runs.n_subchannels == r.K)].dropna(
            subset=[r.quantity])
        by = g.groupby("topology_seed")[r.quantity]
        assert r.mean == pytest.approx(by.mean().mean(), rel=REL)
        assert (r.n_runs, r.n_topologies) == (len(g), by.ngroups)
        ci = sps.ttest_1samp(by.mean().to_numpy(), 0.0).confidence_interval(0.95)
        if np.ptp(by.mean()) > 0:
            assert (r.random_low, r.random_high) == pytest.approx((ci.low, ci.high), rel=REL)
        if r.algo in SP.DETERMINISTIC_ALGOS:
            assert r.exact and np.isnan(r.fixed_low) and np.isnan(r.fixed_high)
        elif (by.var(ddof=1) > 0).any():
            v = (by.var(ddof=1) / by.count()).to_numpy() / by.ngroups ** 2
            df = v.sum() ** 2 / (v ** 2 / (by.count().to_numpy() - 1)).sum()
            h = sps.t.ppf(0.975, df) * np.sqrt(v.sum())
            assert not r.exact
            assert (r.fixed_low, r.fixed_high) == pytest.approx((r.mean - h, r.mean + h),
                                                                rel=REL)
    assert set(table[table.quantity == "exploitability"].algo) == set(
        F6.QUICK_SPEC["algos"]) - {"coop-bound"}          # a bound has no joint policy


def test_fig6_hover_rows_against_the_chain(quick):
    """Hovering repeats one cycle: U = sum_i r_i (1 - rho^C) / (1 - rho), r from cycle.cycle."""
    out, _, _ = quick
    runs = pd.read_csv(out / "runs" / "fig6" / F.RUNS)
    q = F6.QUICK_SPEC
    for r in runs[runs.algo == "hover"].itertuples():
        p = um.Params(**q["params"], n_subchannels=int(r.n_subchannels))
        topo = LatticeEnv.random(p, seed=int(r.topology_seed)).topology
        rew = cycle(topo.starts, topo.starts, topo.devices, topo.targets, p).reward
        c = q["max_cycles"]
        assert r.total_utility == pytest.approx(
            rew.sum() * (1 - p.discount ** c) / (1 - p.discount), rel=1e-10)


def test_fig6_references_bracket_every_joint_policy(quick):
    """The bound is above every total up to the references' rounding (RESPONSE_TOL): where
    the ascent reaches the optimum the two are sums of the same terms in other orders."""
    from u2dmarkov.game.equilibrium import RESPONSE_TOL

    out, _, _ = quick
    runs = pd.read_csv(out / "runs" / "fig6" / F.RUNS)
    for (t, k), g in runs.groupby(["topology_seed", "n_subchannels"]):
        tot = g.set_index("key").total_utility
        bound = g[g.algo == "coop-bound"].total_utility.item()
        ascent = g[g.algo == "coop-ascent"].total_utility.item()
        assert (tot <= bound + RESPONSE_TOL).all(), (t, k)
        assert ascent >= g[g.algo == "to-target"].total_utility.item()


def test_fig6_verdicts_recomputed_from_the_runs_table(quick):
    out, v6, _ = quick
    again = F6.verdicts(LS.read(out / "runs" / "fig6"), "fig6_utility_quick.png")
    assert [_key(v) for v in again] == [_key(v) for v in v6]
    claims = [v.claim for v in v6]
    assert any("higher total utility than policy gradient" in c for c in claims)
    assert any("single-agent Q-learning (every K" in c for c in claims)
    for v in v6:
        assert v.verdict in ("holds", "fails", "inconclusive")      # no "partly" any more
        assert v.verdict == _conjunction(v, "random")
        assert v.numbers["verdict, topologies fixed"] == _conjunction(v, "fixed")
        assert "topologies random" in v.numbers["reading"] and "Holm" in v.numbers["family"]
        cases = {k: x for k, x in v.numbers.items() if "->" in k or " - " in k}
        assert cases and not any("pooled" in k for k in v.numbers)
        for x in cases.values():                                     # both readings, runs
            assert "runs" in x and "; random " in x and "; fixed " in x
    png = out / "fig6_utility_quick.png"
    png.unlink()
    stored, used = F6.from_stored(out, quick=True)
    assert [_key(v) for v in stored] == [_key(v) for v in v6]
    assert png.stat().st_size > 0 and all((out / u).is_file() for u in used)
    with pytest.raises(FileNotFoundError):
        F6.from_stored(out / "empty", quick=True)


def test_fig6_a_per_k_verdict_is_the_paired_interval(quick):
    """One per-K number of the DQN-PG row rebuilt by hand from the runs table."""
    out, v6, _ = quick
    runs = LS.read(out / "runs" / "fig6")
    row = next(v for v in v6 if "than policy gradient" in v.claim)
    a = runs[(runs.algo == "dqn") & (runs.n_subchannels == 2)]
    b = runs[(runs.algo == "pg") & (runs.n_subchannels == 2)]
    ga = {t: g.total_utility.to_numpy() for t, g in a.groupby("topology_seed")}
    gb = {t: g.total_utility.to_numpy() for t, g in b.groupby("topology_seed")}
    d = np.array([ga[t].mean() - gb[t].mean() for t in ga])
    text = row.numbers["K=2: dqn - pg"]
    assert text.startswith(f"{d.mean():+.3f} (")
    # the random reading: scipy's one-sample t-interval over the per-topology differences
    ci = sps.ttest_1samp(d, 0.0).confidence_interval(0.95)
    assert f"random [{ci.low:.3f}, {ci.high:.3f}] t {len(d) - 1} df" in text
    assert text.rsplit(": ", 1)[1] in ("holds", "fails", "inconclusive")


def test_fig7_quick_joins_fig6_and_the_variant_sweeps(quick):
    out, _, v7 = quick
    rows = F7._rows(out, quick=True)
    fam = rows.groupby("family").variant.unique()
    assert set(fam["learners"]) == set(F6.LEARNERS)
    assert set(fam["lr"]) == {"lr=0.01", "lr=0.001", "lr=0.0001"}
    assert set(fam["depth"]) == {"Z=0", "Z=1", "Z=3"}
    base = rows[(rows.family == "lr") & (rows.variant == "lr=0.001")]
    assert set(base.folder) == {"fig6"} and (base.n_subchannels == F7.K_FIG7).all()
    table = pd.read_csv(out / "fig7_learning_quick.csv")
    assert set(table.curve) == {"train_return", "train_gain", "greedy_utility"}
    # the gain, by hand: each run's trailing mean of its training return over w episodes
    # minus its mean over the first w; the band's mean is over topologies of seed means
    c = F7._curves_of(rows, out)
    w = F7.gain_window(int(c.episode.max()))
    last = int(c.episode.max())
    runs = c[(c.family == "learners") & (c.variant == "pg")]
    gains = {k: g.sort_values("episode").train_total.to_numpy() for k, g in runs.groupby("key")}
    topo = runs.drop_duplicates("key").set_index("key").topology_seed
    per_run = pd.Series({k: v[-w:].mean() - v[:w].mean() for k, v in gains.items()})
    want = per_run.groupby(topo.reindex(per_run.index)).mean().mean()
    r = table[(table.family == "learners") & (table.variant == "pg")
              & (table.curve == "train_gain") & (table.episode == last)].iloc[0]
    assert r["mean"] == pytest.approx(want, rel=REL, abs=1e-12)
    at_w = table[(table.curve == "train_gain") & (table.episode == w)]
    assert np.allclose(at_w["mean"], 0.0, atol=1e-12)     # every run its own reference
    assert table[(table.curve == "train_gain") & (table.episode < w)].empty
    # one band point by hand: the mean over topologies of the seed means at episode 2
    g = c[(c.family == "depth") & (c.variant == "Z=0") & (c.episode == 2)]
    r = table[(table.family == "depth") & (table.variant == "Z=0")
              & (table.curve == "greedy_utility") & (table.episode == 2)].iloc[0]
    assert r["mean"] == pytest.approx(g.groupby("topology_seed").greedy_total.mean().mean(),
                                      rel=REL)
    # every learner has greedy evaluations
    ev = table[(table.family == "learners") & (table.curve == "greedy_utility")].dropna()
    assert set(ev.variant) == set(F6.LEARNERS)
    again, used = F7.from_stored(out, quick=True)
    assert [_key(v) for v in again] == [_key(v) for v in v7]
    assert set(used) == {"runs/fig6/runs.csv", "runs/fig7_lr/runs.csv",
                         "runs/fig7_depth/runs.csv"}
    assert len(v7) == 3 and "not decidable" in v7[2].numbers["within ~100 episodes"]


def test_the_report_recomputes_the_learning_verdicts_without_training(quick, monkeypatch):
    """What a plain `python3 -m analysis` does for learning analyses it does not run."""
    out, v6, v7 = quick

    def no_training(*a, **k):
        raise AssertionError("trained")
    monkeypatch.setattr(E, "run_sweep", no_training)
    registry.run_all([], out, quick=True, log=lambda m: None)
    report = json.loads((out / "report.json").read_text())
    got = [(v["claim"], v["verdict"], v["numbers"]) for v in report
           if v["analysis"] in ("fig6_utility", "fig7_learning")]
    assert got == [_key(v) for v in v6 + v7]
    assert "inconclusive" in (out / "REPORT.md").read_text()


def test_a_rerun_from_the_stored_sweeps_is_the_first_run(quick, monkeypatch):
    """Figs. 6-7 rerun into the same folder resume their sweeps (runs.csv and the curves
    are their cache) and train nothing: the verdicts, every table and every stored row and
    curve are the first run's, bit for bit (D42)."""
    out, v6, v7 = quick
    stored = {p.relative_to(out).as_posix(): p.read_bytes() for p in sorted(out.rglob("*.csv"))}
    assert "runs/fig6/runs.csv" in stored and "fig6_utility_quick.csv" in stored

    def no_training(*a, **k):
        raise AssertionError("trained although every run is stored")
    monkeypatch.setattr(E, "train_run", no_training)
    assert [_key(v) for v in F6.main(out, quick=True) + F7.main(out, quick=True)] == \
        [_key(v) for v in v6 + v7]
    assert {p: (out / p).read_bytes() for p in stored} == stored


def _committed(name):
    return (ROOT / "figures" / "runs" / name / F.RUNS).is_file()


@pytest.mark.skipif(not _committed("fig6"), reason="no committed figures/runs/fig6")
def test_committed_fig6_verdicts_match_the_report():
    report = json.loads((ROOT / "figures" / "report.json").read_text())
    want = [(v["claim"], v["verdict"], v["numbers"]) for v in report
            if v["analysis"] == "fig6_utility"]
    got = F6.verdicts(LS.read(ROOT / "figures" / "runs" / "fig6"), "fig6_utility.png")
    assert [_key(v) for v in got] == want


@pytest.mark.skipif(not _committed("fig6"), reason="no committed figures/runs/fig6")
def test_committed_fig7_verdicts_match_the_report():
    report = json.loads((ROOT / "figures" / "report.json").read_text())
    want = [(v["claim"], v["verdict"], v["numbers"]) for v in report
            if v["analysis"] == "fig7_learning"]
    rows = F7._rows(ROOT / "figures", quick=False)
    table = F7.curves(rows, ROOT / "figures")
    got = F7.verdicts(rows, table, F7._convergence(rows, ROOT / "figures"),
                      "fig7_learning.png")
    assert [_key(v) for v in got] == want
