"""transmission.py: STPs, rate laws and Proposition 1 against independent references.

References (none imports transmission.py or fading.py):
* mpmath at 30+ digits (``u2dmarkov.model.reference.marcum_q1_mp`` / ``mode_probabilities_mp``),
* adaptive ``scipy.integrate.quad`` over the rate axis with the printed densities,
* a seeded Monte Carlo of the instantaneous rates, judged with a stated z-bound.
"""
import math
import warnings

import mpmath as mp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from u2dmarkov import Params
from u2dmarkov.model.reference import (link_parameters, marcum_q1_mp, mode_probabilities_mc,
                                 mode_probabilities_quad)
from u2dmarkov.model.transmission import (mode_probabilities, rate_sf_cellular, rate_sf_u2d,
                                    outage_total, outage_u2d, stp_air, stp_cellular,
                                    stp_ground, stp_total, stp_u2d)

DEVICE = np.array([-350.0, -150.0, 0.0])   # Fig. 9(a) device
UAV = np.array([-150.0, -100.0, 100.0])    # the geometry of docs/model.md, "Mode selection"

#: Target accuracy of the fast mode-selection integral against an adaptive reference:
#: the issue's bound.  Measured max error on random in-cell points is ~3e-9 (6-node panels).
INTEGRAL_TOL = 1e-8
#: STPs are closed forms; agreement with mpmath limited by double rounding of a few ops.
STP_REL = 1e-12
#: Monte Carlo: |estimate - exact| <= Z * stderr + 1/n.  With ~40 comparisons per run a
#: z of 4.5 gives a family-wise false-alarm rate below 3e-4 (and the seeds are fixed).
Z_BOUND = 4.5

# ---------------------------------------------------------------------------------------
# mpmath references at 30 digits.  Produced by (6 minutes a value, so stored):
#
#   import mpmath as mp
#   from u2dmarkov import Params
#   from u2dmarkov.model.reference import mode_probabilities_mp
#   with mp.workdps(30):
#       pu, pc = mode_probabilities_mp([-150, -100, 100], [-350, -150, 0],
#                                      Params(fading=FAD), METHOD, dps=30)
#       print(mp.nstr(pu, 30), mp.nstr(pc, 30))
MP_MODE = {
    ("paper", "exact"): ("0.911718882757516351216235509241", "0.0843420596188262042069342737434"),
    ("paper", "paper"): ("0.837175404968141013216861156424", "0.158885537408201542206308626561"),
    ("power", "exact"): ("0.911198111572807899847576851665", "0.0847256412859737534458361883392"),
    ("power", "paper"): ("0.836541537925961985972171791285", "0.159382214932819667321241248719"),
}


def _stp_mp(rx, tx, beta, p):
    """P_a(rx, tx, beta) at 30 digits from the Marcum series."""
    p_los, xi_l, xi_n, k = link_parameters(tx, rx, p)
    with mp.workdps(30):
        ex = mp.mpf(2) ** beta - 1
        x_l, x_n = ex / xi_l, ex / xi_n
        if p.fading == "paper":
            s_l = marcum_q1_mp(mp.sqrt(2 * k), x_l * mp.sqrt(2 * (k + 1)), 40)[0]
            s_n = mp.exp(-x_n ** 2 / 2)
        else:
            s_l = marcum_q1_mp(mp.sqrt(2 * k), mp.sqrt(2 * (k + 1) * x_l), 40)[0]
            s_n = mp.exp(-x_n)
        return p_los * s_l + (1 - p_los) * s_n


@pytest.mark.parametrize("fading", ["paper", "power"])
@pytest.mark.parametrize("uav", [[-150, -100, 100], [0, 0, 50], [400, 200, 150], [-350, -150, 60]])
def test_stp_air_against_mpmath(fading, uav):
    p = Params(fading=fading)
    for rx, beta in ((DEVICE, 1.0), (np.array(p.bs_position), 2.0), (DEVICE, 3.5)):
        ref = _stp_mp(rx, uav, beta, p)
        assert stp_air(uav, rx, beta, p) == pytest.approx(float(ref), rel=STP_REL, abs=1e-300)


@pytest.mark.parametrize("fading", ["paper", "power"])
def test_stp_ground_closed_form(fading):
    p = Params(fading=fading)
    d = math.dist(DEVICE, p.bs_position)
    xi = 10 ** ((41 + 85 - (20 * math.log10(d) + 20 * math.log10(2) + 32.45)) / 10)
    chi = 3.0 / xi  # 2^(2*1) - 1
    expected = math.exp(-chi ** 2 / 2) if fading == "paper" else math.exp(-chi)
    assert stp_ground(DEVICE, 2.0, p) == pytest.approx(expected, rel=STP_REL)


def test_mode_probabilities_against_mpmath():
    for (fading, method), (pu_ref, pc_ref) in MP_MODE.items():
        pu, pc = mode_probabilities(UAV, DEVICE, Params(fading=fading), method)
        assert abs(pu - float(pu_ref)) <= INTEGRAL_TOL
        assert abs(pc - float(pc_ref)) <= INTEGRAL_TOL


#: The adaptive reference's own accuracy: quad with epsabs=1e-13 on each component.
QUAD_TOL = 1e-12


def test_quad_reference_agrees_with_mpmath():
    """The adaptive reference used below is itself right to ~1e-12 here."""
    for (fading, method), (pu_ref, pc_ref) in MP_MODE.items():
        pu, pc = mode_probabilities_quad(UAV, DEVICE, Params(fading=fading), method)
        assert abs(pu - float(pu_ref)) < QUAD_TOL and abs(pc - float(pc_ref)) < QUAD_TOL


def test_outage_is_the_accurate_complement():
    """1 - P_ts where P_ts rounds to 1: against the 30-digit Marcum series."""
    p = Params()
    above = np.array([-350.0, -150.0, 100.0])
    o = outage_u2d(above, DEVICE, p)
    ref = 1 - _stp_mp(DEVICE, above, 1.0, p)          # mpmath: no cancellation at 30 digits
    assert 0 < o < 1e-12 and o == pytest.approx(float(ref), rel=1e-9)
    # 1 - P^u in double precision keeps about one digit of it (6.66e-16 against 6.60e-16)
    assert abs((1 - stp_u2d(above, DEVICE, p)) - float(ref)) > 1e-3 * float(ref)
    pts = stp_total(UAV, DEVICE, p)
    assert outage_total(UAV, DEVICE, p) == pytest.approx(1 - pts, rel=1e-12)


def _random_geometry(rng, n):
    r = 500 * np.sqrt(rng.random(n))
    th = rng.random(n) * 2 * np.pi
    uav = np.stack([r * np.cos(th), r * np.sin(th), 50 + 100 * rng.random(n)], -1)
    r2 = 500 * np.sqrt(rng.random(n))
    th2 = rng.random(n) * 2 * np.pi
    dev = np.stack([r2 * np.cos(th2), r2 * np.sin(th2), np.zeros(n)], -1)
    uav[:3, :2] = dev[:3, :2]   # right above the device (d2D = 0)
    uav[3:6, :2] = 0.0          # right above the BS
    return uav, dev


@pytest.mark.parametrize("fading", ["paper", "power"])
@pytest.mark.parametrize("k_db", [0.0, 15.0, 40.0])
def test_mode_probabilities_against_adaptive_quad(fading, k_db):
    p = Params(fading=fading, rice_k_db=k_db)
    uav, dev = _random_geometry(np.random.default_rng(int(k_db) + 7), 12)
    for method in ("exact", "paper"):
        pu, pc = mode_probabilities(uav, dev, p, method)
        ref = np.array([mode_probabilities_quad(u, d, p, method) for u, d in zip(uav, dev)])
        assert np.max(np.abs(pu - ref[:, 0])) <= INTEGRAL_TOL
        assert np.max(np.abs(pc - ref[:, 1])) <= INTEGRAL_TOL


GEOMETRIES = {  # (uav, device): the four regimes
    "near the device": ([-340, -140, 60], [-350, -150, 0]),
    "between device and BS": ([-175, -75, 100], [-350, -150, 0]),
    "near the BS": ([10, -10, 60], [-350, -150, 0]),
    "far from both": ([400, 300, 150], [-350, -150, 0]),
}


@pytest.mark.parametrize("fading", ["paper", "power"])
@pytest.mark.parametrize("where", list(GEOMETRIES))
def test_exact_mode_probabilities_against_rate_monte_carlo(fading, where):
    uav, dev = GEOMETRIES[where]
    p = Params(fading=fading)
    n = 200_000
    rng = np.random.default_rng(sum(map(ord, fading + where)))
    mu, mc, se_u, se_c = mode_probabilities_mc(uav, dev, p, n, rng)
    pu, pc = mode_probabilities(uav, dev, p, "exact")
    assert abs(mu - pu) <= Z_BOUND * se_u + 1 / n
    assert abs(mc - pc) <= Z_BOUND * se_c + 1 / n


def test_printed_proposition_1_error_is_pinned():
    """docs/errata.md, erratum 1: at K=15 dB the printed formula is off by 0.0745 in PU; MC
    sides with exact."""
    p = Params()
    exact = mode_probabilities(UAV, DEVICE, p, "exact")
    paper = mode_probabilities(UAV, DEVICE, p, "paper")
    assert exact[0] == pytest.approx(0.911718882757516, abs=INTEGRAL_TOL)
    assert paper[0] == pytest.approx(0.837175404968141, abs=INTEGRAL_TOL)
    mu, _, se_u, _ = mode_probabilities_mc(UAV, DEVICE, p, 400_000, np.random.default_rng(11))
    assert abs(mu - exact[0]) <= Z_BOUND * se_u
    assert abs(mu - paper[0]) >= 50 * se_u     # the printed value is ~180 sigma away


# ---- properties ------------------------------------------------------------------------
coords = st.floats(-500, 500)
heights = st.floats(50, 150)


@st.composite
def geometry(draw):
    uav = [draw(coords), draw(coords), draw(heights)]
    dev = [draw(coords), draw(coords), 0.0]
    return np.array(uav), np.array(dev)


@settings(max_examples=40)
@given(geometry(), st.sampled_from(["paper", "power"]), st.sampled_from([0.0, 15.0, 30.0]))
def test_probability_identities(geo, fading, k_db):
    uav, dev = geo
    p = Params(fading=fading, rice_k_db=k_db)
    pu_, pc_ = stp_u2d(uav, dev, p), stp_cellular(uav, dev, p)
    pts = stp_total(uav, dev, p)
    assert 0 <= pu_ <= 1 and 0 <= pc_ <= 1 and 0 <= pts <= 1
    assert pts >= max(pu_, pc_) - 1e-15
    for method in ("exact", "paper"):
        mu, mc = mode_probabilities(uav, dev, p, method)
        assert 0 <= mu <= 1 and 0 <= mc <= 1
        assert mu + mc == pytest.approx(pts, abs=1e-12)
    mu, mc = mode_probabilities(uav, dev, p, "exact")
    # a mode is chosen only if it meets R_th: exact up to the integral's accuracy
    assert mu <= pu_ + INTEGRAL_TOL and mc <= pc_ + INTEGRAL_TOL


@settings(max_examples=30)
@given(coords, coords, heights, st.sampled_from(["paper", "power"]))
def test_stps_fall_with_distance_at_fixed_altitude(x, y, h, fading):
    """At the default K = 15 dB (see the README for where this fails: K = 40 dB, power)."""
    p = Params(fading=fading)
    d = np.linspace(0, 800, 161)
    direction = np.array([x, y]) / (math.hypot(x, y) or 1.0)
    uav = np.stack([DEVICE[0] + d * direction[0], DEVICE[1] + d * direction[1],
                    np.full_like(d, h)], -1)
    assert np.all(np.diff(stp_u2d(uav, DEVICE, p)) <= 1e-15)
    uav_b = np.stack([d * direction[0], d * direction[1], np.full_like(d, h)], -1)
    assert np.all(np.diff(stp_cellular(uav_b, DEVICE, p)) <= 1e-15)


@given(st.floats(0, 8), st.floats(0, 8), geometry())
def test_outage_rises_with_threshold(b1, b2, geo):
    uav, dev = geo
    lo, hi = sorted((b1, b2))
    assert stp_air(uav, dev, hi) <= stp_air(uav, dev, lo)
    assert rate_sf_cellular(uav, dev, hi) <= rate_sf_cellular(uav, dev, lo)
    assert rate_sf_u2d(uav, dev, lo) == stp_air(uav, dev, lo)


def test_broadcasting_shapes_and_scalars():
    uav = np.zeros((4, 5, 3)) + [0, 0, 100]
    uav[..., 0] = np.arange(5) * 50
    dev = np.array([[[-350, -150, 0]]] * 4)            # (4, 1, 3)
    pu, pc = mode_probabilities(uav, dev)
    assert pu.shape == pc.shape == (4, 5)
    np.testing.assert_allclose(pu[0], pu[3])
    single = mode_probabilities(uav[1, 2], dev[1, 0])
    assert np.isclose(single[0], pu[1, 2], rtol=0, atol=1e-14)
    assert isinstance(stp_u2d(UAV, DEVICE), float)
    assert isinstance(mode_probabilities(UAV, DEVICE)[0], float)


@pytest.mark.parametrize("k_db", [0.0, 20.0, 40.0])
def test_no_warnings_at_extreme_valid_inputs(k_db):
    p = Params(rice_k_db=k_db)
    uav = np.array([[0, 0, 22.6], [-350, -150, 300], [1e5, 0, 100], [-350, -150, 23.0]])
    with warnings.catch_warnings(), np.errstate(over="raise", invalid="raise", divide="raise"):
        warnings.simplefilter("error")   # underflow to 0 is fine; NaN, inf, warnings are not
        for method in ("exact", "paper"):
            pu, pc = mode_probabilities(uav, DEVICE, p, method)
            assert np.all((pu >= 0) & (pu <= 1) & (pc >= 0) & (pc <= 1))
        assert np.all(np.isfinite(stp_total(uav, DEVICE, p)))


def test_height_dependent_k_option():
    p = Params(rice_k_model="height")
    pu, pc = mode_probabilities(np.array([UAV, UAV * [1, 1, 1.4]]), DEVICE, p)
    assert np.all((pu > 0) & (pc >= 0) & (pu + pc <= 1))


# ---- bad input ----------------------------------------------------------------------------
def test_bad_positions():
    with pytest.raises(ValueError, match=r"uav must have shape \(\.\.\., 3\)"):
        mode_probabilities([0, 0], DEVICE)
    with pytest.raises(ValueError, match="device must be finite"):
        mode_probabilities(UAV, [np.nan, 0, 0])
    with pytest.raises(ValueError, match="uav heights must be in the UMi-AV"):
        mode_probabilities([0, 0, 10], DEVICE)
    with pytest.raises(ValueError, match="uav heights"):
        stp_air([0, 0, 400], DEVICE, 1.0)


def test_bad_threshold_and_method():
    with pytest.raises(ValueError, match="beta must be finite and >= 0"):
        stp_air(UAV, DEVICE, -1.0)
    with pytest.raises(ValueError, match="y must be finite and >= 0"):
        rate_sf_cellular(UAV, DEVICE, np.nan)
    with pytest.raises(ValueError, match="method must be one of"):
        mode_probabilities(UAV, DEVICE, method="approx")
    with pytest.raises(TypeError, match="params must be a u2dmarkov.Params"):
        mode_probabilities(UAV, DEVICE, params={"r_th": 1})
