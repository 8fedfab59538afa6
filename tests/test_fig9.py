"""Fig. 9 maps and the switching-point map: kernel against the chain, verdict logic, mains."""
import numpy as np
import pandas as pd
import pytest
from hypothesis import given, strategies as st

from analysis import fig9_maps as f9
from analysis import switching_map as sm
from u2dmarkov.markov import maps
from u2dmarkov import Params, absorption, cycle, focal_absorption

#: Kernel vs cycle()/absorption(): the two are different summations of the same finite
#: sums of products of probabilities, so they agree to rounding; 1e-12 is ~5000 ulps of 1.
KERNEL_TOL = 1e-12


def _cycle_at(point, device, target, others, p):
    uav = np.vstack([point, others + [0, 0, 100.0]])
    res = cycle(uav, uav, np.vstack([device, others]), np.vstack([target, others]), p)
    return res


@pytest.mark.parametrize("idx", [0, 300, 1400, 2000, 2700])
def test_plane_map_matches_cycle(idx):
    p = Params()
    m = f9.plane_map(grid=61, params=p, seed=3)
    row = m.df.iloc[idx]
    res = _cycle_at([row.x, row.y, 100.0], f9.FIG9A_DEVICE, f9.FIG9A_TARGET,
                    m.other_devices, p)
    for col, got in (("u2d", res.u2d[0]), ("cellular", res.cellular[0]),
                     ("failed", res.failed[0]), ("ssp", res.ssp[0])):
        assert abs(row[col] - got) <= KERNEL_TOL, col


def test_line_map_matches_cycle():
    p = Params(n_uavs=4, n_subchannels=1, t_trans=3)
    m = f9.line_map(grid=7, params=p, seed=1, ray_deg=30.0)
    u = np.array([np.cos(np.radians(30)), np.sin(np.radians(30)), 0.0])
    for idx in (0, 10, 24, 48):
        row = m.df.iloc[idx]
        res = _cycle_at(row.l_bt * u + [0, 0, 100], row.l_bd * u, row.l_bt * u,
                        m.other_devices, p)
        assert abs(row.u2d - res.u2d[0]) <= KERNEL_TOL
        assert abs(row.cellular - res.cellular[0]) <= KERNEL_TOL


def _hover(pu, pc, i, k, t_t, sc=None):
    """The focal kernel's hovering special case: every frame the same."""
    others = np.delete(np.arange(pu.size), i)
    team_u, team_c = np.tile(pu, (t_t, 1)), np.tile(pc, (t_t, 1))
    kw = {} if sc is None else dict(score_focal=np.full((1, t_t), sc[i]),
                                    score_team=np.tile(sc, (t_t, 1)))
    u, c = focal_absorption(np.full((1, t_t), pu[i]), np.full((1, t_t), pc[i]), team_u,
                            team_c, k, i, **kw)
    assert others.size == pu.size - 1
    return u[0], c[0], 1.0 - u[0] - c[0]


@given(n=st.integers(1, 7), k=st.integers(1, 3), t_t=st.integers(1, 3),
       index_frac=st.floats(0, 1), seed=st.integers(0, 10_000),
       ties=st.booleans())
def test_hovering_focal_kernel_matches_absorption(n, k, t_t, index_frac, seed, ties):
    """Random hovering scores (some tied) against the chain's own recursion."""
    rng = np.random.default_rng(seed)
    tot = rng.choice([0.3, 0.7], n) if ties else rng.random(n)
    pu = tot * rng.random(n)
    pc = tot - pu
    i = min(int(index_frac * n), n - 1)
    u, c, fl = _hover(pu, pc, i, k, t_t)
    ref = absorption(np.tile(pu, (t_t, 1)), np.tile(pc, (t_t, 1)), k)
    assert abs(u - ref.u2d[i]) <= KERNEL_TOL
    assert abs(c - ref.cellular[i]) <= KERNEL_TOL
    assert abs(fl - ref.failed[i]) <= KERNEL_TOL


@given(n=st.integers(1, 7), k=st.integers(1, 3), t_t=st.integers(1, 3),
       index_frac=st.floats(0, 1), seed=st.integers(0, 10_000))
def test_hovering_focal_kernel_with_ranking_scores_matches_absorption(n, k, t_t, index_frac,
                                                                      seed):
    """Ranking by separate scores (as cycle() does with the outage), ties included."""
    rng = np.random.default_rng(seed)
    tot = rng.random(n)
    pu = tot * rng.random(n)
    pc = tot - pu
    sc = rng.choice([-1e-15, -1e-16, 0.0], n)
    i = min(int(index_frac * n), n - 1)
    u, c, fl = _hover(pu, pc, i, k, t_t, sc)
    ref = absorption(np.tile(pu, (t_t, 1)), np.tile(pc, (t_t, 1)), k,
                     scores=np.tile(sc, (t_t, 1)))
    assert abs(u - ref.u2d[i]) <= KERNEL_TOL
    assert abs(c - ref.cellular[i]) <= KERNEL_TOL
    assert abs(fl - ref.failed[i]) <= KERNEL_TOL


def test_hovering_focal_closed_form():
    """K = 1, T_t = 2, one UAV ahead succeeding w.p. s: the focal UAV is served in frame 2
    only, iff the one ahead succeeded in frame 1."""
    s, pu, pc = 0.37, 0.2, 0.1                      # the focal UAV (P_ts 0.3) ranks second
    u, c, fl = _hover(np.array([0.2, pu]), np.array([s - 0.2, pc]), 1, 1, 2)
    assert u == pytest.approx(s * pu, abs=1e-15) and c == pytest.approx(s * pc, abs=1e-15)
    # r >= K T_t ahead: never served
    tot = np.array([0.9] * 5 + [0.5])
    u, c, fl = _hover(tot / 2, tot / 2, 5, 2, 2)
    assert u == c == 0.0 and fl == 1.0


def test_classify_constructed():
    u = np.array([0.6, 0.59, 0.0, 0.2, 0.34])
    c = np.array([0.4, 0.41, 0.0, 0.7, 0.33])
    fl = 1 - u - c
    got = f9.classify(u, c, fl, threshold=0.6)
    assert got.tolist() == [0, f9.MIXED, 2, 1, f9.MIXED]
    with pytest.raises(ValueError, match="threshold"):
        f9.classify(u, c, fl, threshold=0.5)


def test_region_verdicts_known_answers():
    codes = np.array([0] * 9 + [3] + [1] * 10)
    region = np.zeros(20, bool)
    region[:10] = True
    assert f9.region_verdict("c", codes, region, 0).verdict == "holds"   # 9/10 = 0.9
    assert f9.region_verdict("c", codes, region, 1).verdict == "fails"   # 0/10
    region2 = np.zeros(20, bool)
    region2[5:15] = True                                                 # 4 U2D, 1 mixed, 5 cell
    v = f9.region_verdict("c", codes, region2, 1)
    assert v.verdict == "partly" and v.numbers["frac_cellular"] == 0.5
    assert v.numbers["frac_U2D"] == 0.4 and v.numbers["frac_mixed"] == 0.1


def test_conclusion_verdicts_on_constructed_map():
    """A map built to satisfy conclusions 1 and 3 but not 2."""
    ax = np.linspace(0, 500, 51)
    bd, bt = (a.ravel() for a in np.meshgrid(ax, ax))
    state = np.full(bd.size, 2)                       # failure everywhere ...
    state[np.abs(bd - bt) < 60] = 0                   # ... U2D along the diagonal
    df = pd.DataFrame(dict(l_bd=bd, l_bt=bt, state=state, pu=0.5, pc=0.2))
    m = f9.PlaneMap(df, (ax, ax), np.zeros((0, 3)), Params(), 0.6, 0.0, {})
    v1, v2, v3 = f9.conclusion_verdicts(m)
    assert (v1.verdict, v2.verdict, v3.verdict) == ("holds", "fails", "holds")
    assert v2.numbers["frac_failure"] == 1.0


def test_switching_verdict_constructed():
    all_sw = pd.DataFrame(dict(has_switch=[True] * 3, n_sign_changes=[1, 1, 2],
                               fraction=[0.2, 0.5, 0.7], l_bd=[100.0, 200.0, 300.0]))
    assert sm.switching_verdict(all_sw).verdict == "holds"
    none = all_sw.assign(has_switch=False, n_sign_changes=0, fraction=np.nan)
    v = sm.switching_verdict(none)
    assert v.verdict == "fails" and v.numbers["frac_with_switch"] == 0.0


def test_switching_root_is_sign_change():
    """The root is where PU - PC = 0 (not a derivative zero), inside (0, L_BD)."""
    dev = np.array([-350.0, -150.0, 0.0])
    l2d, frac, n = sm.switching_point(dev, n_samples=11)
    assert n == 1 and 0 < frac < 1
    below, above = sm.mode_gap(dev, [l2d - 0.5, l2d + 0.5], 100.0)
    assert below > 0 > above
    assert abs(float(sm.mode_gap(dev, l2d, 100.0))) < 1e-3   # |slope| * xtol is far below


def test_root_from_scan_no_crossing_and_crossing():
    l_grid = np.linspace(0, 100, 5)
    assert maps._root_from_scan(None, l_grid, np.array([1, 1, 0.5, 0.1, 0.2]), 100, None,
                              "exact") == (pytest.approx(np.nan, nan_ok=True), 0)
    # exact zero at a sample is the root
    assert maps._root_from_scan(None, l_grid, np.array([1, 0.5, 0.0, -0.1, -0.2]), 100,
                              None, "exact") == (50.0, 1)


def test_fig9_main_quick(tmp_path):
    verdicts = f9.main(tmp_path, quick=True, show=False)
    for name in ("fig9a_map", "fig9b_map", "fig9a_map_alone", "fig9b_map_alone"):
        assert (tmp_path / f"{name}.png").stat().st_size > 0
        df = pd.read_csv(tmp_path / f"{name}.csv.gz")   # gzip CSV, 10 significant digits
        assert np.allclose(df.u2d + df.cellular + df.failed, 1.0)
    assert len(verdicts) == 13


def test_switching_main_quick(tmp_path):
    (v,) = sm.main(tmp_path, quick=True, show=False)
    df = pd.read_csv(tmp_path / "switching_map.csv")
    assert (tmp_path / "switching_map.png").exists()
    assert v.numbers["devices"] == len(df)
    assert v.numbers["frac_with_switch"] == pytest.approx(df.has_switch.mean())
