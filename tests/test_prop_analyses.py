"""The Proposition 1 and Propositions 1-2 analyses in quick mode: outputs, and verdicts
consistent with the numbers behind them (recomputed here from the CSVs and the model)."""
import numpy as np
import pandas as pd
import pytest

import u2dmarkov as um
from analysis import prop1_error, prop12_line

#: The gridded tables (.csv.gz) round to u2dmarkov.util.files.TABLE_DIGITS = 10 significant
#: digits: relative agreement 1e-9 (a factor 10 above the rounding).
CSV_REL = 1e-9


@pytest.fixture(scope="module")
def p1(tmp_path_factory):
    out = tmp_path_factory.mktemp("prop1")
    return out, prop1_error.main(out, quick=True, seed=0)


@pytest.fixture(scope="module")
def p12(tmp_path_factory):
    out = tmp_path_factory.mktemp("prop12")
    return out, prop12_line.main(out, quick=True, seed=0)


# ---- Proposition 1 across the cell ------------------------------------------------------
def test_prop1_writes_outputs_and_claims(p1):
    out, verdicts = p1
    for f in ("prop1_error.png", "prop1_error.csv.gz", "prop1_error_mc.csv"):
        assert (out / f).stat().st_size > 0
    assert verdicts[0].claim.startswith("Proposition 1 (as printed) gives the mode")
    assert "Monte Carlo" in verdicts[1].claim
    assert all(v.figure == "prop1_error.png" for v in verdicts)


def test_prop1_numbers_match_csv(p1):
    out, (v1, v2) = p1
    df = pd.read_csv(out / "prop1_error.csv.gz")
    assert set(df.fading) == {"paper", "power"}
    # the map is inside the disc only
    assert np.all(np.hypot(df.x_m, df.y_m) <= um.Params().cell_radius * (1 + 1e-9))
    for f, g in df.groupby("fading"):
        err = np.abs(g.pu_paper - g.pu_exact)
        assert v1.numbers[f"max |PU err| ({f})"] > 0
        assert v1.numbers[f"max |PU err| ({f})"] == pytest.approx(err.max(), rel=CSV_REL)
        assert v1.numbers[f"mean |PU err| over disc ({f})"] == pytest.approx(err.mean(),
                                                                             rel=CSV_REL)
        # both forms give PU + PC = P_ts, so the cellular error mirrors the U2D error
        np.testing.assert_allclose(g.pc_paper - g.pc_exact, -(g.pu_paper - g.pu_exact),
                                   atol=CSV_REL)
    worst = max(v1.numbers[f"max |PU err| ({f})"] for f in ("paper", "power"))
    assert (v1.verdict == "fails") == (worst > prop1_error.PRACTICAL_TOL
                                       and v1.numbers["MC points with printed error > 2 "
                                                      "z-bound SE"] > 0)


def test_prop1_monte_carlo_consistent_with_verdicts(p1):
    out, (v1, v2) = p1
    mc = pd.read_csv(out / "prop1_error_mc.csv")
    ex = mc[mc.method == "exact"]
    assert v2.numbers["max |z| (exact)"] == pytest.approx(np.abs(ex.z).max())
    assert (v2.verdict == "holds") == bool(np.all(np.abs(ex.z) <= prop1_error.Z_BOUND))
    # the first Monte Carlo point is the map's point of largest error
    pt = mc[(mc.point == 0) & (mc.fading == "paper")].iloc[0]
    assert v1.numbers["argmax (x, y) [m] (paper)"] == "(%.0f, %.0f)" % (pt.x_m, pt.y_m)
    # z recomputed from its definition (binomial SE under the model value, floored)
    n = mc.draws
    var = np.maximum(mc.p_model * (1 - mc.p_model), 1 / n)
    np.testing.assert_allclose(mc.z, (mc.p_mc - mc.p_model) / np.sqrt(var / n), rtol=1e-9)


# ---- Propositions 1-2 along the line ----------------------------------------------------
def test_prop12_writes_outputs_and_claims(p12):
    out, verdicts = p12
    for f, table in (("prop12_line", ".csv"), ("prop12_sweep", ".csv.gz")):
        assert (out / f"{f}.png").stat().st_size > 0
        assert (out / f"{f}{table}").stat().st_size > 0
    text = " ".join(v.claim for v in verdicts)
    for part in ("2(a)", "2(b)", "2(c)", "2(d)"):
        assert part in text
    assert len(verdicts) == 8


def test_prop12_verdicts_match_sweep_fractions(p12):
    out, verdicts = p12
    df = pd.read_csv(out / "prop12_sweep.csv.gz")
    keys = ["a_monotone", "a_strict", "b_width", "c_mode", "d_literal", "d_minimum",
            "d_literal_stp", "d_minimum_stp"]
    for v, k in zip(verdicts, keys):
        frac = df[k].mean()
        assert v.numbers["fraction of sweep"] == pytest.approx(frac)
        assert v.verdict == ("holds" if frac == 1 else "fails" if frac == 0 else "partly")
    # the claim columns are what their definitions say
    tol = prop12_line.MONOTONE_TOL
    assert (df.a_monotone == ((df.pu_max_rise <= tol) & (df.pc_max_drop <= tol))).all()
    assert (df.b_width == (df.width_pc_m < df.width_pu_m)).all()
    assert (df.c_mode <= (df.n_roots_mode == 1)).all()
    assert df.x_switch_mode_m[df.c_mode].notna().all()
    assert verdicts[3].numbers["fraction of sweep (P^u - P^c)"] == pytest.approx(df.c_stp.mean())
    assert (df.d_minimum <= df.c_mode).all() and (df.d_literal <= df.c_mode).all()
    ok = df[df.d_minimum]
    assert (np.abs(ok.x_min_pts_m - ok.x_switch_mode_m) <= prop12_line.GAP_TOL).all()


def test_prop12_headline_switching_point_is_a_sign_change(p12):
    out, verdicts = p12
    x = verdicts[3].numbers["headline switch PU=PC [m]"]
    h, d = prop12_line.HEADLINE_H, prop12_line.HEADLINE_D
    # independent of the root finder: evaluate the model 0.5 m on either side
    uav, dev = prop12_line.line_geometry(np.array([x - 0.5, x + 0.5]), h, d)
    pu, pc = um.mode_probabilities(uav, dev)
    assert pu[0] > pc[0] and pu[1] < pc[1]
    # and it lies where the sampled curves in the line CSV cross
    line = pd.read_csv(out / "prop12_line.csv")
    g = line[line.fading == "paper"]
    diff = (g.PU - g.PC).to_numpy()
    k = np.nonzero(np.diff(np.sign(diff)))[0]
    assert k.size == 1 and g.l2d_m.iloc[k[0]] <= x <= g.l2d_m.iloc[k[0] + 1]


def test_prop12_headline_minimiser_is_below_every_sample(p12):
    out, verdicts = p12
    x_min = verdicts[5].numbers["headline min P_ts at [m]"]
    v_min = verdicts[5].numbers["headline min P_ts"]
    g = pd.read_csv(out / "prop12_line.csv").query("fading == 'paper'")
    assert v_min <= g.pts.min() + 1e-15
    uav, dev = prop12_line.line_geometry(x_min, prop12_line.HEADLINE_H, prop12_line.HEADLINE_D)
    assert float(um.stp_total(uav, dev)) == pytest.approx(v_min, abs=1e-15)
    gap = verdicts[5].numbers["headline gap [m]"]
    assert gap == pytest.approx(abs(x_min - verdicts[5].numbers["headline switch [m]"]))


def test_prop12_counterexamples_fail_their_claim(p12):
    out, _ = p12
    df = pd.read_csv(out / "prop12_sweep.csv.gz")
    failing = [k for k in prop12_line.CLAIMS if not df[k].all()]
    if not failing:
        assert not (out / "prop12_counterexamples.png").exists()
        return
    assert (out / "prop12_counterexamples.png").exists()
    cx = pd.read_csv(out / "prop12_counterexamples.csv")
    assert sorted(set(cx.claim)) == sorted(failing)
    for key, g in cx.groupby("claim"):
        r = g.iloc[0]
        row = df[(df.h_m == r.h_m) & (df.d_m == r.d_m) & (df.r_th == r.r_th)
                 & (df.k_db == r.k_db) & (df.fading == r.fading)]
        assert len(row) == 1 and not bool(row[key].iloc[0])
