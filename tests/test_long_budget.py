"""The long-budget panel (analysis/long_budget.py, issue 16 item 4): the quick mode end to
end (a verdict per claim, the figure and its table, the verdicts recomputed from the stored
rows bit for bit), the verdict logic on synthetic runs tables (a learner planted above
fly-to-target fails (a); two equal deterministic sides are exact), and Fig. 6's missing
1 500-step rows making (b) say it cannot be judged."""
import numpy as np
import pandas as pd
import pytest

from analysis import fig6_utility as F6
from analysis import learning_sweep as LS
from analysis import long_budget as LB
from analysis import registry
from u2dmarkov.runs import folder as F

PNG = "long_budget_quick.png"


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    """Fig. 6's quick learners at K = 2 (the 1 500-step side of (b), here 100 steps), then
    the panel's quick mode (with the rl extra if installed)."""
    out = tmp_path_factory.mktemp("long_budget")
    base = F6.sweep_spec(quick=True).to_dict()
    base.update(algos=list(LB.OURS), cross={"n_subchannels": [LB.K_PANEL]})
    LS.run(base, LS.runs_dir(out, "fig6"))
    return out, LB.main(out, quick=True)


def _key(v):
    return (v.claim, v.verdict, v.numbers, v.figure)


def test_quick_mode_end_to_end_and_from_stored_recomputes_the_verdicts(quick):
    out, vs = quick
    claims = [v.claim for v in vs]
    assert len(vs) == 3
    assert "every learner (dqn, pg, ppo, maskable-ppo) stays below fly-to-target" in claims[0]
    assert "budget does not close the gap" in claims[1]
    assert "cooperative lower reference" in claims[2]
    for v in vs:
        assert v.verdict in ("holds", "fails", "inconclusive") and v.figure == PNG
        assert "topologies random" in v.numbers["reading"]      # each states its reading
        assert "Holm within the" in v.numbers["family"]
    # (b) judged from Fig. 6's quick rows: 100 -> 200 steps, both learners
    assert vs[1].numbers["budgets [env steps]"] == "100 (Fig. 6) -> 200"
    assert {"dqn: gain - gap", "pg: gain - gap"} <= set(vs[1].numbers)
    assert "a 2x budget" in claims[1]
    # the outside learners ran, or the verdicts say they did not
    runs = pd.read_csv(out / "runs" / "long_budget" / F.RUNS)
    if LB.rl_extra_available():
        assert set(runs.algo) == set(LB.QUICK_SPEC["algos"])
        assert "maskable-ppo - to-target" in vs[0].numbers
        assert "ppo - coop-ascent" in vs[2].numbers and "ppo - coop-bound" in vs[2].numbers
    else:
        assert not set(runs.algo) & {"ppo", "maskable-ppo"}
        assert "rl extra" in claims[0] and "ran without them" in claims[0]
    # the figure and its table
    assert (out / PNG).stat().st_size > 0
    table = pd.read_csv(out / "long_budget_quick.csv")
    assert list(table.columns) == LB.TABLE_COLUMNS
    final = table[table.kind == "final"].set_index("algo")
    assert set(final.index) == set(runs.algo)
    for a, g in runs.groupby("algo"):               # CPU-hours: the sum of cpu_seconds
        assert final.loc[a, "cpu_hours"] == pytest.approx(g.cpu_seconds.sum() / 3600,
                                                          rel=1e-12)
    assert final.loc["to-target", "exact"] and not final.loc["dqn", "exact"]
    curve = table[table.kind == "curve"]
    assert set(curve.algo) == set(runs.algo) & set(LB.LEARNERS)
    assert curve[curve.algo == "dqn"].env_steps.max() == 200
    # recomputed from the stored rows: the same verdicts, bit for bit
    again, used = LB.from_stored(out, quick=True)
    assert [_key(v) for v in again] == [_key(v) for v in vs]
    assert used == ["runs/long_budget/runs.csv", "runs/fig6/runs.csv"]
    assert registry.get("long_budget").learning


def _runs(values, budget=15000):
    """A runs table: ``{algo: {topology: [values]}}``; learners get seeds."""
    rows = []
    for algo, by_top in values.items():
        for t, xs in by_top.items():
            for s, x in enumerate(xs):
                seeded = algo in LB.LEARNERS
                rows.append({"key": f"{algo}-t{t}" + (f"-s{s}" if seeded else ""),
                             "algo": algo, "seed": s if seeded else pd.NA,
                             "topology_seed": t, "budget": budget, "total_utility": x,
                             "cpu_seconds": 36.0})
    df = pd.DataFrame(rows)
    df["seed"] = df.seed.astype("Int64")
    return df


def _table(shift=None, equal_ascent=False):
    rng = np.random.default_rng(0)
    target = {0: [20.0], 1: [21.0], 2: [19.5]}
    v = {a: {t: list(x[0] - 4.0 + rng.normal(0, 0.3, 3)) for t, x in target.items()}
         for a in LB.LEARNERS}
    if shift:
        v[shift] = {t: list(x[0] + 3.0 + rng.normal(0, 0.3, 3)) for t, x in target.items()}
    v["to-target"] = target
    v["hover"] = {t: [x[0] - 6.0] for t, x in target.items()}
    v["coop-ascent"] = (dict(target) if equal_ascent else
                        {t: [x[0] + 6.0] for t, x in target.items()})
    v["coop-bound"] = {t: [x[0] + 6.5] for t, x in target.items()}
    return _runs(v)


def test_a_planted_learner_above_fly_to_target_fails_a():
    ok = LB.verdicts(_table(), PNG, short=None, short_missing="none here")
    assert ok[0].verdict == "holds"
    bad = LB.verdicts(_table(shift="ppo"), PNG, short=None, short_missing="none here")
    assert bad[0].verdict == "fails"
    assert bad[0].numbers["ppo - to-target"].endswith("fails")
    assert bad[0].numbers["dqn - to-target"].split("random ")[1].split(";")[0].endswith(
        "holds")
    assert "15 000 env steps" in bad[0].claim


def test_equal_deterministic_sides_are_exact_and_cpu_hours_are_summed():
    v = LB.verdicts(_table(equal_ascent=True), PNG, short=None, short_missing="x")[2]
    assert v.numbers["coop-ascent - to-target"].startswith(
        "+0.000 (exact: both sides deterministic")
    assert "exact" in v.numbers["coop-bound - to-target"]
    assert "[" not in v.numbers["coop-ascent - to-target"]          # no zero-width interval
    assert "to-target: mean total utility" in v.numbers
    assert v.numbers["CPU-hours (sum of cpu_seconds)"].startswith("dqn 0.09, pg 0.09")


def test_missing_fig6_rows_make_b_unjudged(tmp_path):
    df = _table()
    v = LB.verdicts(df, PNG, short=None, short_missing="there is no fig6 folder")[1]
    assert v.verdict == "inconclusive" and "cannot be judged" in v.claim
    assert v.numbers == {"not judged": "there is no fig6 folder"}
    # the reader: no folder, then a folder without the panel's K
    from u2dmarkov.runs.execute import run_sweep

    spec = {"algos": ["hover"], "seeds": 1, "topology_seeds": [0], "budget": 20,
            "max_cycles": 10, "params": {"n_uavs": 2, "cell_radius": 100.0,
                                         "n_subchannels": 2}}
    run_sweep(spec, tmp_path / "runs" / "long_budget")
    rows, why = LB.short_budget_rows(tmp_path, tmp_path / "runs" / "long_budget",
                                     LS.read(tmp_path / "runs" / "long_budget"))
    assert rows is None and "there is no fig6 folder" in why
    run_sweep({**spec, "algos": ["pg"], "params": {"n_uavs": 2, "cell_radius": 100.0},
               "cross": {"n_subchannels": [1]}}, tmp_path / "runs" / "fig6")
    rows, why = LB.short_budget_rows(tmp_path, tmp_path / "runs" / "long_budget",
                                     LS.read(tmp_path / "runs" / "long_budget"))
    assert rows is None and "holds no dqn/pg rows at K = 2 on topologies 0" in why
    run_sweep({**spec, "algos": ["pg"], "max_cycles": 5}, tmp_path / "runs" / "other")
    (tmp_path / "runs" / "fig6").rename(tmp_path / "runs" / "fig6_k1")
    (tmp_path / "runs" / "other").rename(tmp_path / "runs" / "fig6")
    rows, why = LB.short_budget_rows(tmp_path, tmp_path / "runs" / "long_budget",
                                     LS.read(tmp_path / "runs" / "long_budget"))
    assert rows is None and "other settings than this panel: max_cycles 5 vs 10" in why


def test_without_the_rl_extra_the_quick_spec_drops_the_outside_learners_and_says_so():
    spec = LB.sweep_spec(quick=True, rl=False)
    assert "ppo" not in spec.algos and "maskable-ppo" not in spec.algos
    assert set(LB.sweep_spec(quick=True, rl=True).algos) == set(LB.QUICK_SPEC["algos"])
    df = _table()
    df = df[~df.algo.isin(["ppo", "maskable-ppo"])]
    why = LB._missing_rl_text(True)
    vs = LB.verdicts(df, PNG, short=None, short_missing="x", absent_reason=why)
    for v in (vs[0], vs[2]):
        assert "ppo, maskable-ppo not in the runs (the rl extra" in v.claim
        assert "ran without them" in v.numbers["learners not in the runs"]
