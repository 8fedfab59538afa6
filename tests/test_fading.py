"""Tests of u2dmarkov.model.fading: Marcum Q1 against mpmath, fading laws, rate densities.

Reference values
----------------
``_q1_mp`` below is the mpmath reference (50 digits): the Poisson mixture

    Q1(a, b)     = sum_k Pois(k; a^2/2) P(Pois(b^2/2) <= k),
    1 - Q1(a, b) = sum_k Pois(k; a^2/2) P(Pois(b^2/2) >  k),

each side summed directly from positive terms (no subtraction, so both tails keep
their relative accuracy down to any size).  It is independent of the library's
algorithms (which use Bessel series, an incomplete-gamma double series and an
asymptotic expansion in double precision).  ``_q1_quad_mp`` is a second, slower
reference by ``mpmath.quad`` of the Rice density; a few points are checked against it
live.  ``_REF_TABLE`` was produced once by ``_make_table()`` (the points come from
``_table_points()``); ``test_reference_table_rederived_live`` recomputes a sample of it.
"""
from __future__ import annotations

import math
import warnings

import mpmath as mp
import numpy as np
import pytest
import sympy as sp
from hypothesis import given, strategies as st
from scipy import integrate, stats

from u2dmarkov.model import fading as fd
from u2dmarkov.model import marcum as mq

#: Relative-error contract of marcum_q1 / marcum_q1_cdf (the task's requirement).
#: Measured max is ~2e-13, set by the rounding of (b-a)^2/2 in exp(-(b-a)^2/2) when
#: the exponent is ~690 (Q1 ~ 1e-300): 690 * 2 eps ~ 1.5e-13.  Values of the true
#: function below TINY may underflow, so there only absolute accuracy is asserted.
RTOL = 1e-12
TINY = 1e-300
REF_DPS = 50


# --------------------------------------------------------------------------- references

def _q1_mp(a, b, dps=REF_DPS):
    """(Q1, 1 - Q1) as mpf by the Poisson mixture, both sides summed directly."""
    with mp.workdps(dps):
        x = mp.mpf(a) ** 2 / 2
        y = mp.mpf(b) ** 2 / 2
        m = max(x, y)
        jmax = int(m + 45 * mp.sqrt(m + 1) + 100)      # Pois tails beyond are < e^-800
        py = [mp.exp(-y)]
        for j in range(1, jmax + 2):
            py.append(py[-1] * y / j)
        upper = [mp.mpf(0)] * (jmax + 2)                 # upper[k] = P(Pois(y) > k)
        for k in range(jmax, -1, -1):
            upper[k] = upper[k + 1] + py[k + 1]
        px = mp.exp(-x)
        cum = q = p = mp.mpf(0)
        for k in range(jmax + 1):
            cum += py[k]
            q += px * cum
            p += px * upper[k]
            px = px * x / (k + 1)
        return q, p


def _q1_quad_mp(a, b, dps=30):
    """(Q1, 1 - Q1) by mpmath.quad of t exp(-(t^2+a^2)/2) I0(at) over each side.

    mp.quad's tolerance is absolute, so each side's integrand is divided by its
    largest value on that side first (otherwise a 1e-298 tail is "converged" at once).
    """
    with mp.workdps(dps):
        a = mp.mpf(a)
        b = mp.mpf(b)
        if b == 0:
            return mp.mpf(1), mp.mpf(0)

        def f(t):
            return t * mp.exp(-(t - a) ** 2 / 2) * mp.besseli(0, a * t) * mp.exp(-a * t)

        pk = (a + mp.sqrt(a * a + 4)) / 2
        h = 1 / max(abs(b - a), 1)
        steps = (0, 0.05, 0.2, 0.5, 1, 2, 4, 8, 16, 32, 64)
        ext = [pk - 2, pk - 1, pk, pk + 1, pk + 2]
        up = sorted(set([b + s * h for s in steps] + [e for e in ext if e > b])) + [mp.inf]
        lo = sorted(set([mp.mpf(0)] + [b - s * h for s in steps if b - s * h > 0]
                        + [e for e in ext if 0 < e < b]))
        su = f(pk) if pk > b else f(b)
        sl = f(pk) if pk < b else f(b)
        return su * mp.quad(lambda t: f(t) / su, up), sl * mp.quad(lambda t: f(t) / sl, lo)


def _table_points():
    """The (a, b) points of _REF_TABLE: a grid over [0, 50] x [0, 60], the transition
    a ~ b, scipy's OverflowError zone (a > 18.4, tiny b) and random points."""
    a_grid = [0.0, 1e-3, 0.1, 0.5, 1.0, 2.0, 3.0, 5.0, 8.0, 12.0, 15.0, 18.5, 20.0, 25.0,
              30.0, 40.0, 50.0]
    b_grid = [0.0, 1e-4, 1e-3, 0.1, 0.5, 1.0, 1.4, 1.6, 2.0, 3.0, 5.0, 8.0, 10.0, 12.0,
              15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0, 50.0, 55.0, 60.0]
    pts = [(a, b) for a in a_grid for b in b_grid]
    for a in (3.0, 5.0, 10.0, 20.0, 30.0, 40.0, 50.0):
        for db in (-2.0, -1.0, -0.5, -0.1, -1e-3, -1e-8, 0.0, 1e-8, 1e-3, 0.1, 0.5, 1.0, 2.0):
            pts.append((a, a + db))
    for a in (18.5, 25.0, 40.0, 50.0):
        pts += [(a, 1e-4), (a, 1e-6)]
    rng = np.random.default_rng(20240601)
    for _ in range(220):
        kind = rng.integers(4)
        if kind == 0:
            a, b = rng.uniform(0, 50), rng.uniform(0, 60)
        elif kind == 1:
            a = rng.uniform(0, 50)
            b = a + rng.uniform(-40, 40)
        elif kind == 2:
            a, b = rng.uniform(0, 12), rng.uniform(0, 15)
        else:
            a, b = rng.uniform(0, 3), rng.uniform(0, 3)
        pts.append((float(round(a, 6)), float(round(min(abs(b), 60.0), 6))))
    return pts


def _make_table():
    """Regenerate _REF_TABLE (about a minute): one line "a b Q1 1-Q1" per point."""
    lines = []
    for a, b in _table_points():
        q, p = _q1_mp(a, b)
        lines.append(f"{a!r} {b!r} {mp.nstr(q, 22, min_fixed=1, max_fixed=0)} "
                     f"{mp.nstr(p, 22, min_fixed=1, max_fixed=0)}")
    return "\n".join(lines)


def _parse_table():
    rows = []
    with mp.workdps(30):                     # keep all 22 stored digits
        for line in _REF_TABLE.strip().splitlines():
            a, b, q, p = line.split()
            rows.append((float(a), float(b), mp.mpf(q), mp.mpf(p)))
    return rows


def _rel_err(val, ref):
    """Relative error of a float against an mpf reference; absolute below TINY."""
    val = float(val)
    if ref < TINY:
        return 0.0 if 0.0 <= val <= 2 * TINY else math.inf
    return float(abs(mp.mpf(val) - ref) / ref)


# --------------------------------------------------------------------------- Marcum Q1

def test_reference_table_accuracy():
    rows = _parse_table()
    a = np.array([r[0] for r in rows])
    b = np.array([r[1] for r in rows])
    q = mq.marcum_q1(a, b)
    p = mq.marcum_q1_cdf(a, b)
    worst = max((_rel_err(q[i], r[2]), "Q1", r[0], r[1]) for i, r in enumerate(rows))
    assert worst[0] <= RTOL, worst
    worst = max((_rel_err(p[i], r[3]), "1-Q1", r[0], r[1]) for i, r in enumerate(rows))
    assert worst[0] <= RTOL, worst


def test_reference_table_covers_the_hard_regions():
    rows = _parse_table()
    q = [r[2] for r in rows]
    p = [r[3] for r in rows]
    assert any(mp.mpf("1e-300") < v < mp.mpf("1e-290") for v in q)      # Q1 down to 1e-300
    assert any(mp.mpf("1e-300") < v < mp.mpf("1e-290") for v in p)      # 1-Q1 down to 1e-300
    assert any(mp.mpf("1e-300") < v < mp.mpf("1e-190") for v in q)      # ncx2.sf gives 0 there
    assert sum(1 for r in rows if r[0] >= 20 and abs(r[0] - r[1]) < 1e-2) >= 10   # a ~ b


def test_reference_table_rederived_live():
    rows = _parse_table()
    picks = [0, 37, 101, 250, 399, 420, 455, 500, 611, len(rows) - 1]
    for i in picks:
        a, b, q_ref, p_ref = rows[i]
        q, p = _q1_mp(a, b, dps=40)
        with mp.workdps(40):                 # the table keeps 22 significant digits
            assert abs(q - q_ref) <= mp.mpf("1e-20") * q_ref, (a, b)
            assert abs(p - p_ref) <= mp.mpf("1e-20") * max(p_ref, mp.mpf("1e-400")), (a, b)


@pytest.mark.parametrize("a, b", [(0.0, 37.0), (1e-3, 2e-3), (3.0, 4.2)])
def test_poisson_reference_agrees_with_quadrature(a, b):
    q1, p1 = _q1_mp(a, b, dps=40)
    q2, p2 = _q1_quad_mp(a, b)
    assert abs(q1 - q2) <= mp.mpf("1e-25") * q1
    assert abs(p1 - p2) <= mp.mpf("1e-25") * p1


def test_where_scipy_fails():
    # ncx2.sf returns exactly 0 for true values 1e-300 .. 1e-190
    a, b = 3.0, 40.0
    assert stats.ncx2.sf(b * b, 2, a * a) == 0.0
    assert _rel_err(mq.marcum_q1(a, b), _q1_mp(a, b)[0]) <= RTOL
    # ncx2.cdf returns 0 for b << a, a >= 15, true value ~1e-50
    a, b = 16.0, 0.5
    assert stats.ncx2.cdf(b * b, 2, a * a) == 0.0
    assert _rel_err(mq.marcum_q1_cdf(a, b), _q1_mp(a, b)[1]) <= RTOL
    # OverflowError of ncx2 for a > 18.4 and b < 1.7e-4: we give the right value
    a, b = 20.0, 1e-4
    assert _rel_err(mq.marcum_q1_cdf(a, b), _q1_mp(a, b)[1]) <= RTOL
    assert mq.marcum_q1(a, b) == 1.0


def _libm(f, x):
    """``f`` of the C library elementwise (NumPy's own SIMD exp differs by an ulp)."""
    return np.array([f(v) for v in np.ravel(x)]).reshape(np.shape(x))


def test_edge_cases_exact():
    b = np.linspace(0, 60, 121)
    np.testing.assert_array_equal(mq.marcum_q1(0.0, b), _libm(math.exp, -b * b / 2))
    np.testing.assert_array_equal(mq.marcum_q1_cdf(0.0, b), -_libm(math.expm1, -b * b / 2))
    a = np.array([0.0, 1e-300, 1.0, 50.0, 1e10])
    np.testing.assert_array_equal(mq.marcum_q1(a, 0.0), 1.0)
    np.testing.assert_array_equal(mq.marcum_q1_cdf(a, 0.0), 0.0)
    # a = b: Q1(a, a) = (1 + exp(-a^2) I0(a^2)) / 2
    for a in (0.3, 4.0, 12.0, 45.0):
        ref = (1 + mp.besseli(0, a * a) * mp.exp(-a * a)) / 2
        assert _rel_err(mq.marcum_q1(a, a), ref) <= RTOL
        assert _rel_err(mq.marcum_q1_cdf(a, a), 1 - ref) <= RTOL


def test_extreme_inputs_are_sane():
    vals = np.array([0.0, 5e-324, 1e-300, 1e-30, 1e-8, 0.7, 1.5, 19.99, 20.0, 60.0,
                     100.0, 1e3, 1e5, 1e8, 1e150, 1e300, 1.7e308])
    a, b = np.meshgrid(vals, vals)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        q = mq.marcum_q1(a, b)
        p = mq.marcum_q1_cdf(a, b)
    for arr in (q, p):
        assert np.all(np.isfinite(arr)) and np.all(arr >= 0) and np.all(arr <= 1)
    np.testing.assert_allclose(q + p, 1.0, rtol=0, atol=4e-16)
    # far out of the tested domain the values still follow the Gaussian limit
    assert mq.marcum_q1(1e8, 1e8 + 100) == 0.0 and mq.marcum_q1(1e8, 1e8 - 100) == 1.0
    assert abs(mq.marcum_q1(1e6, 1e6) - 0.5) < 1e-6


@given(st.floats(0, 60), st.floats(0, 60))
def test_q_plus_cdf_is_one_and_in_range(a, b):
    q, p = mq.marcum_q1(a, b), mq.marcum_q1_cdf(a, b)
    assert 0.0 <= q <= 1.0 and 0.0 <= p <= 1.0
    assert abs(q + p - 1.0) <= 4e-16


@given(st.floats(0, 50), st.floats(0, 59), st.floats(1e-6, 1.0))
def test_q1_monotone(a, b, step):
    # non-increasing in b, non-decreasing in a (up to rounding, 1e-15 relative)
    q = mq.marcum_q1(a, b)
    assert mq.marcum_q1(a, b + step) <= q * (1 + 1e-15)
    assert mq.marcum_q1(a + step, b) >= q * (1 - 1e-15)


def test_few_point_path_matches_array_path():
    # up to fd._FEW points go through the float transcription of the same kernels
    rng = np.random.default_rng(7)
    a = np.concatenate([rng.uniform(0, 50, 300), rng.uniform(0, 12, 300), rng.uniform(0, 3, 100)])
    b = np.concatenate([np.abs(a[:300] + rng.uniform(-42, 42, 300)).clip(0, 60),
                        rng.uniform(0, 15, 300), rng.uniform(0, 3, 100)])
    b[:5] = 0.0
    a[5:10] = 0.0
    q, p = mq.marcum_q1(a, b), mq.marcum_q1_cdf(a, b)
    q1 = np.array([mq.marcum_q1(x, y) for x, y in zip(a, b)])
    p1 = np.array([mq.marcum_q1_cdf(x, y) for x, y in zip(a, b)])
    np.testing.assert_allclose(q1, q, rtol=2e-15, atol=0)
    np.testing.assert_allclose(p1, p, rtol=2e-15, atol=0)


def test_broadcasting_and_scalars():
    out = mq.marcum_q1(np.array([[0.5], [1.0], [2.0]]), np.array([0.0, 1.0, 2.0, 3.0]))
    assert out.shape == (3, 4)
    s = mq.marcum_q1(1.0, 2.0)
    assert np.ndim(s) == 0 and isinstance(s, (float, np.floating))
    assert np.ndim(mq.marcum_q1_cdf(np.float64(1.0), 2)) == 0
    assert mq.marcum_q1(np.zeros((0,)), 1.0).shape == (0,)
    np.testing.assert_allclose(mq.marcum_q1([1.0, 2.0], 1.5),
                               [mq.marcum_q1(1.0, 1.5), mq.marcum_q1(2.0, 1.5)], rtol=0)


@pytest.mark.parametrize("func", [mq.marcum_q1, mq.marcum_q1_cdf])
@pytest.mark.parametrize("a, b, name", [(-1.0, 1.0, "a"), (1.0, -0.5, "b"),
                                        (np.nan, 1.0, "a"), (1.0, np.inf, "b"),
                                        ([1.0, -2.0], 1.0, "a")])
def test_marcum_bad_input(func, a, b, name):
    with pytest.raises(ValueError, match=rf"^{name} must"):
        func(a, b)


@pytest.mark.parametrize("func", [mq.marcum_q1, mq.marcum_q1_cdf])
@pytest.mark.parametrize("a, b, name", [(1 + 2j, 1.0, "a"), (1.0, True, "b"),
                                        (np.array([True, False]), 1.0, "a"), ("1", 1.0, "a"),
                                        (1.0, [1.0, "x"], "b"), (None, 1.0, "a")])
def test_marcum_wrong_types(func, a, b, name):
    """Complex, bool and str are a TypeError naming the argument (v0.1.0: complex was a
    ValueError, bool was taken as 0/1)."""
    with pytest.raises(TypeError, match=rf"^{name} must"):
        func(a, b)


# --------------------------------------------------------------------------- fading laws

K_VALUES = [0.0, 1e-6, 0.5, 10 ** 1.5, 1e4]


@pytest.mark.parametrize("fading", ["paper", "power"])
@pytest.mark.parametrize("k", K_VALUES)
def test_rice_pdf_integrates_to_one_and_to_sf(fading, k):
    pdf = lambda x: fd.rice_pdf(x, k, fading)      # noqa: E731
    # the mass sits near x = 1 (amplitude and power both have mean power 1)
    total = sum(integrate.quad(pdf, lo, hi, epsabs=0, epsrel=1e-12, limit=200)[0]
                for lo, hi in [(0, 0.9), (0.9, 1.1), (1.1, 3), (3, np.inf)])
    assert abs(total - 1.0) < 1e-9
    for x0 in (0.5, 0.95, 1.2):
        tail = integrate.quad(pdf, x0, np.inf, epsabs=0, epsrel=1e-12, limit=200,
                              points=None)[0] if x0 > 3 else (
            integrate.quad(pdf, x0, max(x0, 3.0), epsabs=0, epsrel=1e-12, limit=200)[0]
            + integrate.quad(pdf, 3.0, np.inf, epsabs=0, epsrel=1e-12)[0])
        assert abs(tail - fd.rice_sf(x0, k, fading)) < 1e-9


@pytest.mark.parametrize("fading", ["paper", "power"])
def test_rayleigh_laws(fading):
    x = np.linspace(0, 12, 49)
    sf, cdf, pdf = fd.rayleigh_sf(x, fading), fd.rayleigh_cdf(x, fading), fd.rayleigh_pdf(x, fading)
    np.testing.assert_allclose(sf + cdf, 1.0, rtol=0, atol=2e-16)
    total = integrate.quad(lambda t: fd.rayleigh_pdf(t, fading), 0, np.inf, epsrel=1e-12)[0]
    assert abs(total - 1) < 1e-10
    ref = np.exp(-x * x / 2) if fading == "paper" else np.exp(-x)
    np.testing.assert_allclose(sf, ref, rtol=1e-15)
    assert fd.rayleigh_cdf(1e-9, fading) > 0


@given(st.floats(0, 1e3), st.floats(0, 1e4), st.sampled_from(["paper", "power"]))
def test_rice_sf_cdf_sum_to_one_and_in_range(x, k, fading):
    s, c = fd.rice_sf(x, k, fading), fd.rice_cdf(x, k, fading)
    assert 0 <= s <= 1 and 0 <= c <= 1
    assert abs(s + c - 1) <= 4e-16


@given(st.floats(0, 100), st.floats(0, 1e3), st.sampled_from(["paper", "power"]))
def test_rice_sf_nonincreasing(k, x, fading):
    xs = np.sort(np.array([x, x * 1.001 + 1e-9, x + 0.01, x + 1.0]))
    s = fd.rice_sf(xs, k, fading)
    assert np.all(np.diff(s) <= 1e-15 * s[:-1])


def test_rice_k0_is_rayleigh_of_same_mean_power():
    x = np.linspace(0, 30, 301)
    # power convention: K = 0 is exactly the NLoS law exp(-x)
    np.testing.assert_array_equal(fd.rice_sf(x, 0.0, "power"), fd.rayleigh_sf(x, "power"))
    np.testing.assert_array_equal(fd.rice_cdf(x, 0.0, "power"), fd.rayleigh_cdf(x, "power"))
    np.testing.assert_array_equal(fd.rice_pdf(x, 0.0, "power"), fd.rayleigh_pdf(x, "power"))
    # paper convention: Rice amplitude with Omega = 1 is Rayleigh with sigma^2 = 1/2
    np.testing.assert_array_equal(fd.rice_sf(x, 0.0, "paper"), _libm(math.exp, -x * x))
    # K -> 0 is continuous
    for fading in ("paper", "power"):
        np.testing.assert_allclose(fd.rice_sf(x, 1e-9, fading), fd.rice_sf(x, 0.0, fading),
                                   rtol=1e-6, atol=1e-300)


def test_rice_sf_against_reference_and_tiny_cdf():
    k = 10 ** 1.5
    for fading, x in (("paper", 0.2), ("paper", 1.7), ("power", 0.05), ("power", 3.0)):
        a = math.sqrt(2 * k)
        b = x * math.sqrt(2 * (k + 1)) if fading == "paper" else math.sqrt(2 * (k + 1) * x)
        q, p = _q1_mp(a, b)
        assert _rel_err(fd.rice_sf(x, k, fading), q) <= 1e-11     # b carries a rounding
        assert _rel_err(fd.rice_cdf(x, k, fading), p) <= 1e-11


def test_rice_pdf_no_overflow_large_k_and_x():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for fading in ("paper", "power"):
            v = fd.rice_pdf(np.array([0.0, 0.99, 1.0, 1.01, 50.0, 1e6, np.inf]), 1e4, fading)
            assert np.all(np.isfinite(v)) and np.all(v >= 0)
            assert v[2] > 1.0          # K = 40 dB: sharply peaked at 1
            assert v[-1] == 0.0
    # the paper form matches the plain formula where the latter does not overflow
    x, k = 0.8, 3.0
    plain = 2 * (k + 1) * x * math.exp(-(k + 1) * x * x - k) * float(mp.besseli(0, 2 * math.sqrt(k * (k + 1)) * x))
    assert abs(fd.rice_pdf(x, k) / plain - 1) < 1e-14


def test_infinite_threshold():
    assert fd.rice_sf(np.inf, 3.0) == 0.0 and fd.rice_cdf(np.inf, 3.0) == 1.0
    assert fd.rice_pdf(np.inf, 3.0, "power") == 0.0
    assert fd.rayleigh_sf(np.inf) == 0.0 and fd.rayleigh_pdf(np.inf) == 0.0


@pytest.mark.parametrize("call, name", [
    (lambda: fd.rice_sf(-0.1, 1.0), "x"),
    (lambda: fd.rice_cdf(np.nan, 1.0), "x"),
    (lambda: fd.rice_pdf(1.0, -1.0), "k"),
    (lambda: fd.rice_sf(1.0, np.inf), "k"),
    (lambda: fd.rice_sf(1.0, 1.0, fading="amplitude"), "fading"),
    (lambda: fd.rice_sf(1.0, 1.0, fading=None), "fading"),
    (lambda: fd.rayleigh_sf(-1.0), "x"),
    (lambda: fd.rayleigh_pdf(1.0, fading="Paper"), "fading"),
    (lambda: fd.rate_pdf_los(1.0, 0.0, 1.0), "xi"),
    (lambda: fd.rate_pdf_los(1.0, 1.0, -1.0), "k"),
    (lambda: fd.rate_pdf_nlos(np.nan, 1.0), "y"),
    (lambda: fd.rate_pdf_nlos(1.0, -2.0), "xi"),
])
def test_fading_bad_input(call, name):
    with pytest.raises(ValueError, match=rf"^{name} must"):
        call()


def test_fading_broadcasting_and_scalars():
    x = np.linspace(0, 2, 5)[:, None]
    k = np.array([0.0, 1.0, 31.6])
    for f in (fd.rice_sf, fd.rice_cdf, fd.rice_pdf):
        assert f(x, k).shape == (5, 3)
        assert np.ndim(f(0.5, 2.0)) == 0
    assert fd.rate_pdf_los(np.linspace(0, 5, 4)[:, None, None], np.array([1.0, 10.0])[:, None],
                           k).shape == (4, 2, 3)
    assert np.ndim(fd.rate_pdf_nlos(1.0, 3.0)) == 0
    assert np.ndim(fd.rayleigh_cdf(0.3, "power")) == 0


# --------------------------------------------------------------------------- rate densities

def _printed_forms():
    """Proposition 1's printed densities (paper, near "f_{R_{LoS,i}^u}") and the change
    of variables f_zeta((2^y - 1)/xi) 2^y ln2 / xi of the paper-convention densities."""
    y, xi, k, x = sp.symbols("y xi K x", positive=True)
    u = 2 ** y - 1
    los = (2 * sp.log(2) * (k + 1) * u * 2 ** y / xi ** 2
           * sp.exp(-((k + 1) * u ** 2 + k * xi ** 2) / xi ** 2)
           * sp.besseli(0, 2 * sp.sqrt((k + 1) * k) * u / xi))
    nlos = sp.log(2) * u * 2 ** y / xi ** 2 * sp.exp(-u ** 2 / (2 * xi ** 2))
    f_rice = 2 * (k + 1) * x * sp.exp(-(k + 1) * x ** 2 - k) * sp.besseli(0, 2 * sp.sqrt(k * (k + 1)) * x)
    f_ray = x * sp.exp(-x ** 2 / 2)
    jac = 2 ** y * sp.log(2) / xi
    return dict(y=y, xi=xi, k=k, x=x, u=u, los=los, nlos=nlos,
                los_cov=f_rice.subs(x, u / xi) * jac, nlos_cov=f_ray.subs(x, u / xi) * jac)


def test_sympy_rate_densities_are_change_of_variables():
    s = _printed_forms()
    assert sp.simplify(s["nlos"] - s["nlos_cov"]) == 0
    # the Rice one: the Bessel arguments are identical, compare the rest
    ratio = sp.simplify(sp.powsimp(sp.expand(s["los"] / s["los_cov"]), force=True))
    assert ratio == 1


def test_sympy_rayleigh_rate_density_integrates_to_sf():
    s = _printed_forms()
    y, xi = s["y"], s["xi"]
    sf_rate = sp.exp(-(2 ** y - 1) ** 2 / (2 * xi ** 2))        # P(R > y) = sf((2^y-1)/xi)
    # d/dy P(R > y) = -f_R(y), and P(R > y) -> 0 as y -> inf, so int_y^inf f_R = P(R > y)
    assert sp.simplify(sp.diff(sf_rate, y) + s["nlos"]) == 0
    assert sp.limit(sf_rate, y, sp.oo) == 0
    assert sp.simplify(sf_rate.subs(y, 0)) == 1


@pytest.mark.parametrize("xi, k, y0", [(3.0, 10 ** 1.5, 1.2), (0.7, 2.0, 0.0), (20.0, 0.5, 3.0)])
def test_rice_rate_density_integrates_to_sf_mpmath(xi, k, y0):
    s = _printed_forms()
    f = sp.lambdify(s["y"], s["los"].subs({s["xi"]: xi, s["k"]: k}), modules="mpmath")
    with mp.workdps(25):
        v0 = (mp.mpf(2) ** y0 - 1) / xi
        # the amplitude (Omega = 1) lies in [0, 6] up to e^-30 relative; split at its bulk
        amps = [mp.mpf(t) for t in (0.25, 0.5, 0.75, 0.9, 1.0, 1.1, 1.3, 1.7, 2.5, 6.0)]
        pts = sorted({mp.mpf(y0)} | {mp.log(1 + xi * t, 2) for t in amps if xi * t > 2 ** y0 - 1})
        integral = mp.quad(f, pts)
        q_ref, _ = _q1_mp(math.sqrt(2 * k), float(v0 * mp.sqrt(2 * (k + 1))), dps=30)
    assert abs(integral - q_ref) < 1e-12
    # and the library's sf agrees with both
    assert abs(fd.rice_sf(float(v0), k) - float(integral)) < 1e-12


@pytest.mark.parametrize("fading", ["paper", "power"])
def test_rate_pdfs_match_formulas(fading):
    s = _printed_forms()
    y = np.array([0.0, 0.3, 1.0, 2.5, 6.0, 11.0])
    for xi, k in ((1.0, 0.0), (5.0, 31.6), (100.0, 2.0)):
        got_los = fd.rate_pdf_los(y, xi, k, fading)
        got_nlos = fd.rate_pdf_nlos(y, xi, fading)
        v = np.expm1(y * np.log(2)) / xi
        jac = 2 ** y * np.log(2) / xi
        ref_los = fd.rice_pdf(v, k, fading) * jac
        ref_nlos = fd.rayleigh_pdf(v, fading) * jac
        np.testing.assert_allclose(got_los, ref_los, rtol=1e-12, atol=1e-300)
        np.testing.assert_allclose(got_nlos, ref_nlos, rtol=1e-12, atol=1e-300)
        if fading == "paper":   # the printed closed forms, evaluated with mpmath
            fl = sp.lambdify(s["y"], s["los"].subs({s["xi"]: xi, s["k"]: k}), modules="mpmath")
            fn = sp.lambdify(s["y"], s["nlos"].subs({s["xi"]: xi}), modules="mpmath")
            with mp.workdps(30):
                for yi, gl, gn in zip(y, got_los, got_nlos):
                    rl, rn = fl(mp.mpf(yi)), fn(mp.mpf(yi))
                    assert abs(gl - rl) <= 1e-13 * abs(rl) + 1e-300
                    assert abs(gn - rn) <= 1e-13 * abs(rn) + 1e-300


@pytest.mark.parametrize("fading", ["paper", "power"])
def test_rate_pdfs_integrate_to_one_and_vanish_below_zero(fading):
    for xi, k in ((1.0, 0.0), (8.0, 31.6), (1e3, 1e4)):
        for f in (lambda t: fd.rate_pdf_los(t, xi, k, fading),
                  lambda t: fd.rate_pdf_nlos(t, xi, fading)):
            ypk = math.log2(1 + xi)
            pts = [0.0, max(ypk - 2, 0.01), ypk, ypk + 2, ypk + 20]
            total = sum(integrate.quad(f, lo, hi, epsabs=0, epsrel=1e-11, limit=200)[0]
                        for lo, hi in zip(pts[:-1], pts[1:]))
            assert abs(total - 1) < 1e-8
            assert f(-0.5) == 0.0 and f(np.inf) == 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        big = fd.rate_pdf_los(np.array([0.0, 50.0, 2000.0]), 1e-3, 1e4, fading)
        assert np.all(np.isfinite(big)) and big[-1] == 0.0


# --------------------------------------------------------------------------- the table

# Produced by _make_table() at REF_DPS = 50 digits: "a b Q1(a, b) 1-Q1(a, b)".
_REF_TABLE = """
0.0 0.0 1.0 0.0
0.0 0.0001 9.999999950000000125e-1 4.999999987500000500051e-9
0.0 0.001 9.999995000001249999791e-1 4.999998750000208541474e-7
0.0 0.1 9.950124791926823128002e-1 4.987520807317687199779e-3
0.0 0.5 8.824969025845954028649e-1 1.175030974154045971351e-1
0.0 1.0 6.065306597126334236038e-1 3.934693402873665763962e-1
0.0 1.4 3.753110988513995853823e-1 6.246889011486004146177e-1
0.0 1.6 2.780373004531940926878e-1 7.219626995468059073122e-1
0.0 2.0 1.35335283236612691894e-1 8.64664716763387308106e-1
0.0 3.0 1.110899653824230649614e-2 9.888910034617576935039e-1
0.0 5.0 3.726653172078670992925e-6 9.99996273346827921329e-1
0.0 8.0 1.266416554909417572312e-14 9.999999999999873358345e-1
0.0 10.0 1.928749847963917783017e-22 9.999999999999999999998e-1
0.0 12.0 5.380186160021138413818e-32 1.0
0.0 15.0 1.386343293641170635024e-49 1.0
0.0 20.0 1.383896526736737530649e-87 1.0
0.0 25.0 1.918555668934785067172e-136 1.0
0.0 30.0 3.693883068487256218793e-196 1.0
0.0 35.0 9.877108721519890361852e-267 1.0
0.0 40.0 3.667874584177687213455e-348 1.0
0.0 45.0 1.891633832689363680777e-440 1.0
0.0 50.0 1.354869982382869420208e-543 1.0
0.0 55.0 1.347708977457223279838e-657 1.0
0.0 60.0 1.861798063065224534454e-782 1.0
0.001 0.0 1.0 0.0
0.001 0.0001 9.999999950000025124994e-1 4.999997487500637999941e-9
0.001 0.001 9.999995000003749997916e-1 4.999996250002083540588e-7
0.001 0.1 9.950124816802128904539e-1 4.987518319787109546062e-3
0.001 0.5 8.824969577406388872034e-1 1.175030422593611127966e-1
0.001 1.0 6.065308113452699206409e-1 3.934691886547300793591e-1
0.001 1.4 3.753112827538145750086e-1 6.246887172461854249914e-1
0.001 1.6 2.780374783970503677835e-1 7.219625216029496322165e-1
0.001 2.0 1.353354185718959285048e-1 8.646645814281040714952e-1
0.001 3.0 1.110902153349232855439e-2 9.888909784665076714456e-1
0.001 5.0 3.726676463691566700534e-6 9.999962733235363084333e-1
0.001 8.0 1.266436817650281234206e-14 9.999999999999873356318e-1
0.001 10.0 1.928798066999430096844e-22 9.999999999999999999998e-1
0.001 12.0 5.38037984841766421496e-32 1.0
0.001 15.0 1.386421276528568196794e-49 1.0
0.001 20.0 1.384034919814592402396e-87 1.0
0.001 25.0 1.918855454893246457872e-136 1.0
0.001 30.0 3.694714238721745749168e-196 1.0
0.001 35.0 9.880133816908635102872e-267 1.0
0.001 40.0 3.669341880366026179739e-348 1.0
0.001 45.0 1.892591593285795581366e-440 1.0
0.001 50.0 1.355716908230826583012e-543 1.0
0.001 55.0 1.348728374826181338987e-657 1.0
0.001 60.0 1.863474057954764359014e-782 1.0
0.1 0.0 1.0 0.0
0.1 0.0001 9.999999950249376164121e-1 4.975062383587944351392e-9
0.1 0.001 9.999995024938841583154e-1 4.97506115841684599912e-7
0.1 0.1 9.950372925748537489573e-1 4.962707425146251042677e-3
0.1 0.5 8.830471724431672444042e-1 1.169528275568327555958e-1
0.1 1.0 6.080441466687939821206e-1 3.919558533312060178794e-1
0.1 1.4 3.771477798597369999281e-1 6.228522201402630000719e-1
0.1 1.6 2.79815137631579661368e-1 7.20184862368420338632e-1
0.1 2.0 1.36688634191670268752e-1 8.63311365808329731248e-1
0.1 3.0 1.135972993073630114815e-2 9.886402700692636988519e-1
0.1 5.0 3.962640153442064148785e-6 9.999960373598465579359e-1
0.1 8.0 1.476760575126649242703e-14 9.999999999999852323942e-1
0.1 10.0 2.440617453828300153998e-22 9.999999999999999999998e-1
0.1 12.0 7.493062288002550843995e-32 1.0
0.1 15.0 2.280585859883252736848e-49 1.0
0.1 20.0 3.149951242763986494293e-87 1.0
0.1 25.0 6.299516166247913007582e-136 1.0
0.1 30.0 1.798768336205867168554e-195 1.0
0.1 35.0 7.268641528030322522051e-266 1.0
0.1 40.0 4.13364710080216713827e-347 1.0
0.1 45.0 3.296751589575355649234e-439 1.0
0.1 50.0 3.678812167597990629488e-542 1.0
0.1 55.0 5.734718610161482608188e-656 1.0
0.1 60.0 1.247422018502455163237e-780 1.0
0.5 0.0 1.0 0.0
0.5 0.0001 9.999999955875154967293e-1 4.412484503270667579146e-9
0.5 0.001 9.999995587516452307871e-1 4.412483547692129322611e-7
0.5 0.1 9.955971538791815539459e-1 4.40284612081844605408e-3
0.5 0.5 8.955085810698596819431e-1 1.044914189301403180569e-1
0.5 1.0 6.427142302725437691594e-1 3.572857697274562308406e-1
0.5 1.4 4.198428899923707701117e-1 5.801571100076292298883e-1
0.5 1.6 3.215221902187036279694e-1 6.784778097812963720306e-1
0.5 2.0 1.691406385094671827068e-1 8.308593614905328172932e-1
0.5 3.0 1.78436733864822119155e-2 9.821563266135177880845e-1
0.5 5.0 1.169076501168795845152e-5 9.999883092349883120415e-1
0.5 8.0 1.334180247141452587758e-13 9.999999999998665819753e-1
0.5 10.0 4.851326439430439999418e-21 9.999999999999999999951e-1
0.5 12.0 3.317605450234051976865e-30 1.0
0.5 15.0 3.385393021307750420463e-47 1.0
0.5 20.0 3.52211733572722256601e-84 1.0
0.5 25.0 5.281479784686837997429e-132 1.0
0.5 30.0 1.125301736624718599374e-190 1.0
0.5 35.0 3.381781766925207890489e-260 1.0
0.5 40.0 1.427311592461806255644e-340 1.0
0.5 45.0 8.437318475927361975713e-432 1.0
0.5 50.0 6.972752019829426349905e-534 1.0
0.5 55.0 8.045526533469580632305e-647 1.0
0.5 60.0 1.294918504317058635146e-770 1.0
1.0 0.0 1.0 0.0
1.0 0.0001 9.999999969673467052276e-1 3.032653294772350787055e-9
1.0 0.001 9.999996967347080518479e-1 3.032652919481520718954e-7
1.0 0.1 9.969711359362548805991e-1 3.028864063745119400908e-3
1.0 0.5 9.265273979566479682693e-1 7.347260204335203173067e-2
1.0 1.0 7.32879803796820218251e-1 2.67120196203179781749e-1
1.0 1.4 5.371608124502636711815e-1 4.628391875497363288185e-1
1.0 1.6 4.4006789424226091877e-1 5.5993210575773908123e-1
1.0 2.0 2.690120600359099966785e-1 7.309879399640900033215e-1
1.0 3.0 4.371597157863568700449e-2 9.562840284213643129955e-1
1.0 5.0 7.436210694179457882982e-5 9.999256378930582054212e-1
1.0 8.0 3.711308977435569863706e-12 9.999999999962886910226e-1
1.0 10.0 3.635319497851740426873e-19 9.999999999999999996365e-1
1.0 12.0 6.715506234289096431732e-28 1.0
1.0 15.0 3.051626158230756393488e-44 1.0
1.0 20.0 3.842982941043148206877e-80 1.0
1.0 25.0 6.993274954395745703476e-127 1.0
1.0 30.0 1.810571377840675264711e-184 1.0
1.0 35.0 6.61659210665603604331e-253 1.0
1.0 40.0 3.39742246956034875275e-332 1.0
1.0 45.0 2.444050189937569113764e-422 1.0
1.0 50.0 2.458542253512160841562e-523 1.0
1.0 55.0 3.453529070432405491867e-635 1.0
1.0 60.0 6.767632111342921400868e-758 1.0
2.0 0.0 1.0 0.0
2.0 0.0001 9.999999993233235821252e-1 6.766764178747545619632e-10
2.0 0.001 9.999999323323414647861e-1 6.766765853521393385587e-8
2.0 0.1 9.993216347110855881577e-1 6.783652889144118423462e-4
2.0 0.5 9.820693672916649480461e-1 1.793063270833505195393e-2
2.0 1.0 9.181076963694060039106e-1 8.189230363059399608943e-2
2.0 1.4 8.216440091002138605925e-1 1.783559908997861394075e-1
2.0 1.6 7.573667006912284211186e-1 2.426332993087715788814e-1
2.0 2.0 6.035009606119933489475e-1 3.964990393880066510525e-1
2.0 3.0 2.143620881626494569706e-1 7.856379118373505430294e-1
2.0 5.0 2.220829737134698123576e-3 9.977791702628653018764e-1
2.0 8.0 2.008366644866376954196e-9 9.999999979916333551336e-1
2.0 10.0 1.408336693991234558317e-15 9.999999999999985916633e-1
2.0 12.0 1.883990776143816082497e-23 1.0
2.0 15.0 1.686587269467616927978e-38 1.0
2.0 20.0 3.094356291194885209459e-72 1.0
2.0 25.0 8.267996849108542849565e-117 1.0
2.0 30.0 3.154841566119971083966e-172 1.0
2.0 35.0 1.702706821240108983003e-238 1.0
2.0 40.0 1.292856484600179045714e-315 1.0
2.0 45.0 1.376474292418587940998e-403 1.0
2.0 50.0 2.050421480472753978374e-502 1.0
2.0 55.0 4.26693739365581048493e-612 1.0
2.0 60.0 1.239115079991550161304e-732 1.0
3.0 0.0 1.0 0.0
3.0 0.0001 9.999999999444550168228e-1 5.554498317723013684425e-11
3.0 0.001 9.999999944454968706924e-1 5.55450312930763076479e-9
3.0 0.1 9.999439685076831658638e-1 5.603149231683413620321e-5
3.0 0.5 9.983002327055393736665e-1 1.699767294460626333503e-3
3.0 1.0 9.891705501784521490238e-1 1.082944982154785097619e-2
3.0 1.4 9.678552946930919456742e-1 3.214470530690805432575e-2
3.0 1.6 9.488755115535521792257e-1 5.112448844644782077425e-2
3.0 2.0 8.867207544023922570359e-1 1.132792455976077429641e-1
3.0 3.0 5.674797622908615064449e-1 4.325202377091384935551e-1
3.0 5.0 3.06776020840217397862e-2 9.693223979159782602138e-1
3.0 8.0 4.759649736833893809301e-7 9.999995240350263166106e-1
3.0 10.0 2.362425924427319028041e-12 9.999999999976375740756e-1
3.0 12.0 2.275265160944074341794e-19 9.999999999999999997725e-1
3.0 15.0 3.994335776001319437114e-33 1.0
3.0 20.0 1.063936318105153694184e-64 1.0
3.0 25.0 4.167345297089609960522e-107 1.0
3.0 30.0 2.34146069111281099452e-160 1.0
3.0 35.0 1.865297368951900898087e-224 1.0
3.0 40.0 2.093575403568650000111e-299 1.0
3.0 45.0 3.297961978761571828127e-385 1.0
3.0 50.0 7.273445726938155710909e-482 1.0
3.0 55.0 2.241987521997763100561e-589 1.0
3.0 60.0 9.647095472080667371419e-708 1.0
5.0 0.0 1.0 0.0
5.0 0.0001 9.999999999999813667336e-1 1.8633266396099754439e-14
5.0 0.001 9.999999999981366680569e-1 1.863331943107472628012e-12
5.0 0.1 9.999999808268131555767e-1 1.917318684442325846158e-8
5.0 0.5 9.999991287259814131406e-1 8.712740185868593522034e-7
5.0 1.0 9.999872089763834931915e-1 1.279102361650680851533e-5
5.0 1.4 9.999221651099564322662e-1 7.783489004356773384475e-5
5.0 1.6 9.998226515012960510245e-1 1.773484987039489755211e-4
5.0 2.0 9.991992703628857918634e-1 8.007296371142081365961e-4
5.0 3.0 9.833836704327560310581e-1 1.661632956724396894187e-2
5.0 5.0 5.400983867737183542112e-1 4.599016132262816457888e-1
5.0 8.0 1.74255159093908345375e-3 9.982574484090609165462e-1
5.0 10.0 4.101491134678755112558e-7 9.999995898508865321245e-1
5.0 12.0 1.998123008705361631454e-12 9.999999999980018769913e-1
5.0 15.0 1.326307956419496894132e-23 1.0
5.0 20.0 7.363256903884964727903e-51 1.0
5.0 25.0 6.169590572188407060374e-89 1.0
5.0 30.0 7.498578485237453125367e-138 1.0
5.0 35.0 1.299740845883192028335e-197 1.0
5.0 40.0 3.184855522941133864255e-268 1.0
5.0 45.0 1.097682931938934830814e-349 1.0
5.0 50.0 5.304375886056164603173e-442 1.0
5.0 55.0 3.586221035223425737379e-545 1.0
5.0 60.0 3.38717486756928854851e-659 1.0
8.0 0.0 1.0 0.0
8.0 0.0001 9.999999999999999999999e-1 6.33208326528351534212e-23
8.0 0.001 9.999999999999999999937e-1 6.332131848307053712951e-21
8.0 0.1 9.99999999999999931652e-1 6.834798870702915451544e-17
8.0 0.5 9.999999999999928932368e-1 7.106763169004011592171e-15
8.0 1.0 9.999999999995728985115e-1 4.271014885289522610532e-13
8.0 1.4 9.999999999917648913612e-1 8.235108638789337008505e-12
8.0 1.6 9.9999999996658871881e-1 3.341128119001356898051e-11
8.0 2.0 9.999999995229183782953e-1 4.770816217047019308057e-10
8.0 3.0 9.999998291297427292771e-1 1.708702572707229396472e-7
8.0 5.0 9.989604066011408336403e-1 1.039593398859166359651e-3
8.0 8.0 5.249830266911786865622e-1 4.750169733088213134378e-1
8.0 10.0 2.594166295441573246422e-2 9.740583370455842675358e-1
8.0 12.0 3.920095304740095411892e-5 9.999607990469525990459e-1
8.0 15.0 1.762280254690379256422e-12 9.999999999982377197453e-1
8.0 20.0 2.816824004277124264223e-33 1.0
8.0 25.0 7.271459826551873947212e-65 1.0
8.0 30.0 2.791896446838326914616e-107 1.0
8.0 35.0 1.547127010147434191417e-160 1.0
8.0 40.0 1.220074267013165519984e-224 1.0
8.0 45.0 1.358817624836606175121e-299 1.0
8.0 50.0 2.127457861927077268872e-385 1.0
8.0 55.0 4.668789475258967816238e-482 1.0
8.0 60.0 1.433243783475060755759e-589 1.0
12.0 0.0 1.0 0.0
12.0 0.0001 1.0 2.690093557502118616772e-40
12.0 0.001 1.0 2.690140829437241853542e-38
12.0 0.1 1.0 3.195812960521127844596e-34
12.0 0.5 1.0 1.253174061295378802656e-31
12.0 1.0 1.0 5.320022228278222738598e-29
12.0 1.4 1.0 4.955048655194289926773e-27
12.0 1.6 1.0 4.420143102802319823063e-26
12.0 2.0 1.0 3.049562893705387836786e-24
12.0 3.0 9.999999999999999999444e-1 5.559248594730816077989e-20
12.0 5.0 9.999999999991836446171e-1 8.163553828997277095331e-13
12.0 8.0 9.999744759276753428457e-1 2.552407232465715433185e-5
12.0 10.0 9.796043623962596068018e-1 2.039563760374039319821e-2
12.0 12.0 5.166370811293996628001e-1 4.833629188706003371999e-1
12.0 15.0 1.524392283476745506833e-3 9.984756077165232544932e-1
12.0 20.0 8.059701758222631837597e-16 9.999999999999991940298e-1
12.0 25.0 8.84645373725911206075e-39 1.0
12.0 30.0 1.542130511860320530369e-72 1.0
12.0 35.0 3.983967388261135873594e-117 1.0
12.0 40.0 1.484255562799478386248e-172 1.0
12.0 45.0 7.868916135864530747704e-239 1.0
12.0 50.0 5.892631275418224894676e-316 1.0
12.0 55.0 6.204734713097977184205e-404 1.0
12.0 60.0 9.159528627478493386432e-503 1.0
15.0 0.0 1.0 0.0
15.0 0.0001 1.0 6.931718400421995652138e-58
15.0 0.001 1.0 6.931909691565415253777e-56
15.0 0.1 1.0 9.048338467218715755926e-52
15.0 0.5 1.0 1.045904501447361175338e-48
15.0 1.0 1.0 1.956514144765585013817e-45
15.0 1.4 1.0 5.991874492383354000426e-43
15.0 1.6 1.0 9.694262335352164872955e-42
15.0 2.0 1.0 2.200046188497876852846e-39
15.0 3.0 1.0 7.856941660426281851299e-34
15.0 5.0 1.0 4.363201488497997528474e-24
15.0 8.0 9.999999999990724745507e-1 9.275254493462776823449e-13
15.0 10.0 9.999997679551509366583e-1 2.320448490633417214495e-7
15.0 12.0 9.988061683109041056443e-1 1.193831689095894355708e-3
15.0 15.0 5.133054823890329384281e-1 4.866945176109670615719e-1
15.0 20.0 3.326706764133153319372e-7 9.999996673293235866847e-1
15.0 25.0 9.859727456536923854206e-24 1.0
15.0 30.0 5.198684440506525397409e-51 1.0
15.0 35.0 4.210219662776566069521e-89 1.0
15.0 40.0 4.995091809216746958357e-138 1.0
15.0 45.0 8.503391924485447197912e-198 1.0
15.0 50.0 2.054724700476904260339e-268 1.0
15.0 55.0 7.003153004223227311705e-350 1.0
15.0 60.0 3.353444102919526799743e-442 1.0
18.5 0.0 1.0 0.0
18.5 0.0001 1.0 2.400639641907647562958e-83
18.5 0.001 1.0 2.400740724477689205627e-81
18.5 0.1 1.0 3.575021800702729729473e-77
18.5 0.5 1.0 1.531967002902816051005e-73
18.5 1.0 1.0 1.628726162632857052333e-69
18.5 1.4 1.0 2.008270096853576548232e-66
18.5 1.6 1.0 6.520779963367125266431e-65
18.5 2.0 1.0 5.96055514568622746004e-62
18.5 3.0 1.0 6.925327642705332835917e-55
18.5 5.0 1.0 4.040363061475795293191e-42
18.5 8.0 1.0 2.825873325593599683189e-26
18.5 10.0 9.999999999999999930659e-1 6.934080391998526130039e-18
18.5 12.0 9.999999999678370012083e-1 3.216299879170029852295e-11
18.5 15.0 9.997922033205624808759e-1 2.077966794375191240718e-4
18.5 20.0 7.024063226309112678348e-2 9.297593677369088732165e-1
18.5 25.0 4.683479605932082384551e-11 9.999999999531652039407e-1
18.5 30.0 8.413116500830066705619e-31 1.0
18.5 35.0 2.52588571994245456795e-61 1.0
18.5 40.0 1.145496155537746789921e-102 1.0
18.5 45.0 7.562493934489888276259e-155 1.0
18.5 50.0 7.143457068322309247852e-218 1.0
18.5 55.0 9.56394052353899089943e-292 1.0
18.5 60.0 1.804679933043310918874e-376 1.0
20.0 0.0 1.0 0.0
20.0 0.0001 1.0 6.919486076126863694025e-96
20.0 0.001 1.0 6.919826883595958745532e-94
20.0 0.1 1.0 1.0975243136280211511e-89
20.0 0.5 1.0 8.332654722713478058307e-86
20.0 1.0 1.0 1.868066657661497402475e-81
20.0 1.4 1.0 4.187493062693149516461e-78
20.0 1.6 1.0 1.833378587097424209389e-76
20.0 2.0 1.0 3.047134968841462974243e-73
20.0 3.0 1.0 1.57798492145594713643e-65
20.0 5.0 1.0 1.825594667888775729118e-51
20.0 8.0 1.0 1.11862830265937125652e-33
20.0 10.0 1.0 5.364886820157278388217e-24
20.0 12.0 9.999999999999995203228e-1 4.796772242956678352812e-16
20.0 15.0 9.99999753200946997071e-1 2.467990530029290221417e-7
20.0 20.0 5.099766781409699949356e-1 4.900233218590300050644e-1
20.0 25.0 3.21757274043895504675e-7 9.999996782427259561045e-1
20.0 30.0 9.349551596309941984492e-24 1.0
20.0 35.0 4.86167933967640663219e-51 1.0
20.0 40.0 3.89724145789171462011e-89 1.0
20.0 45.0 4.58771241864371577418e-138 1.0
20.0 50.0 7.761745409860418281625e-198 1.0
20.0 55.0 1.866149025071212344119e-268 1.0
20.0 60.0 6.334170424768393349783e-350 1.0
25.0 0.0 1.0 0.0
25.0 0.0001 1.0 9.59278581505198888486e-145
25.0 0.001 1.0 9.593525401554909336711e-143
25.0 0.1 1.0 1.925655883161593185131e-138
25.0 0.5 1.0 1.011548146541209965086e-133
25.0 1.0 1.0 2.736333848787709317358e-128
25.0 1.4 1.0 4.507224626322154314725e-124
25.0 1.6 1.0 5.350148621325357819876e-122
25.0 2.0 1.0 6.536715399874816936297e-118
25.0 3.0 1.0 4.958453048708773887355e-108
25.0 5.0 1.0 1.226543741758354052997e-89
25.0 8.0 1.0 2.315650950661850243413e-65
25.0 10.0 1.0 2.315193006957538302689e-51
25.0 12.0 1.0 4.226400539148035919493e-39
25.0 15.0 1.0 5.884927328112497296801e-24
25.0 20.0 9.999997447474846928853e-1 2.552525153071147460573e-7
25.0 25.0 5.079804428157420059464e-1 4.920195571842579940536e-1
25.0 30.0 3.150364313692310176958e-7 9.99999684963568630769e-1
25.0 35.0 9.029835546222120415708e-24 1.0
25.0 40.0 4.647858774738572527785e-51 1.0
25.0 45.0 3.69682606246116822134e-89 1.0
25.0 50.0 4.324977196665897930287e-138 1.0
25.0 55.0 7.280694438542679808835e-198 1.0
25.0 60.0 1.743263574720260713489e-268 1.0
30.0 0.0 1.0 0.0
30.0 0.0001 1.0 1.846943607436272735155e-204
30.0 0.001 1.0 1.847148861153591468121e-202
30.0 0.1 1.0 4.852666547541198243192e-198
30.0 0.5 1.0 1.809899910884133266827e-192
30.0 1.0 1.0 5.927107174867965166654e-186
30.0 1.4 1.0 7.18767771880552202257e-181
30.0 1.6 1.0 2.315244598675160999108e-178
30.0 2.0 1.0 2.083175245408132989728e-173
30.0 3.0 1.0 2.325570596454007924495e-161
30.0 5.0 1.0 1.243943518816985906608e-138
30.0 8.0 1.0 7.418368207370784306314e-108
30.0 10.0 1.0 1.586506187695798399675e-89
30.0 12.0 1.0 6.148657544378774153636e-73
30.0 15.0 1.0 2.590757825512011543724e-51
30.0 20.0 1.0 6.207589807643933402399e-24
30.0 25.0 9.999997392599443065011e-1 2.607400556934988576727e-7
30.0 30.0 5.066499620620340759025e-1 4.933500379379659240975e-1
30.0 35.0 3.104786814354188913274e-7 9.999996895213185645811e-1
30.0 40.0 8.810339762421273705114e-24 1.0
30.0 45.0 4.499712183259843816648e-51 1.0
30.0 50.0 3.55697745965099499404e-89 1.0
30.0 55.0 4.140600136529139331477e-138 1.0
30.0 60.0 6.941546031796368950321e-198 1.0
40.0 0.0 1.0 0.0
40.0 0.0001 1.0 1.833940955381017761886e-356
40.0 0.001 1.0 1.834303645394055537834e-354
40.0 0.1 1.0 8.919157596766048461115e-350
40.0 0.5 1.0 1.737878888064512685538e-342
40.0 1.0 1.0 8.381410696332787625583e-334
40.0 1.4 1.0 5.524457446401619410213e-327
40.0 1.6 1.0 1.31212422012644648075e-323
40.0 2.0 1.0 6.419563279305105080282e-317
40.0 3.0 1.0 1.562575907260646417831e-300
40.0 5.0 1.0 3.9682824577003139553e-269
40.0 8.0 1.0 2.434438315153905396116e-225
40.0 10.0 1.0 2.450039302216349120842e-198
40.0 12.0 1.0 4.444173896085925349306e-173
40.0 15.0 1.0 1.869736487693259463239e-138
40.0 20.0 1.0 1.944986238242861705329e-89
40.0 25.0 1.0 2.898676105710281529754e-51
40.0 30.0 1.0 6.588868980557369427081e-24
40.0 35.0 9.999997325542641150613e-1 2.674457358849386701907e-7
40.0 40.0 5.04987168234143831351e-1 4.95012831765856168649e-1
40.0 45.0 3.046897749668086564818e-7 9.999996953102250331913e-1
40.0 50.0 8.528135465975017369462e-24 1.0
40.0 55.0 4.307418530577741113307e-51 1.0
40.0 60.0 3.374060321314266151122e-89 1.0
50.0 0.0 1.0 0.0
50.0 0.0001 1.0 6.77437106484392909664e-552
50.0 0.001 1.0 6.776465422499569482426e-550
50.0 0.1 1.0 6.570887837684101816214e-545
50.0 0.5 1.0 6.829143836100515784246e-536
50.0 1.0 1.0 4.865699026597316844338e-525
50.0 1.4 1.0 1.746385915690183773854e-516
50.0 1.6 1.0 3.061091817093174878401e-512
50.0 2.0 1.0 8.157195890153078070424e-504
50.0 3.0 1.0 4.347654333736524558597e-483
50.0 5.0 1.0 5.291412296634295568689e-443
50.0 8.0 1.0 3.39806111019611958875e-386
50.0 10.0 1.0 1.633331295062333701617e-350
50.0 12.0 1.0 1.412311006129005304657e-316
50.0 15.0 1.0 6.156554311610280165394e-269
50.0 20.0 1.0 3.101084320755504038889e-198
50.0 25.0 1.0 2.159902365602214345937e-138
50.0 30.0 1.0 2.131355885717220525854e-89
50.0 35.0 1.0 3.068667950242445802527e-51
50.0 40.0 1.0 6.807463341540815356453e-24
50.0 45.0 9.999997286079730233605e-1 2.713920269766395290624e-7
50.0 50.0 5.039896223200542459236e-1 4.960103776799457540764e-1
50.0 55.0 3.011652527825762903167e-7 9.999996988347472174237e-1
50.0 60.0 8.354296146609769023513e-24 1.0
3.0 1.0 9.891705501784521490238e-1 1.082944982154785097619e-2
3.0 2.0 8.867207544023922570359e-1 1.132792455976077429641e-1
3.0 2.5 7.538984040442231267715e-1 2.461015959557768732285e-1
3.0 2.9 6.075725616281488208301e-1 3.924274383718511791699e-1
3.0 2.999 5.678846081210692927204e-1 4.321153918789307072796e-1
3.0 2.99999999 5.674797663396472160228e-1 4.325202336603527839772e-1
3.0 3.0 5.674797622908615064449e-1 4.325202377091384935551e-1
3.0 3.00000001 5.674797582420757903322e-1 4.325202417579242096678e-1
3.0 3.001 5.670748511120108807853e-1 4.329251488879891192147e-1
3.0 3.1 5.267350667557433480679e-1 4.732649332442566519321e-1
3.0 3.5 3.656802008863562393459e-1 6.343197991136437606541e-1
3.0 4.0 1.96512189388407622767e-1 8.03487810611592377233e-1
3.0 5.0 3.06776020840217397862e-2 9.693223979159782602138e-1
5.0 3.0 9.833836704327560310581e-1 1.661632956724396894187e-2
5.0 4.0 8.67049795077925597651e-1 1.32950204922074402349e-1
5.0 4.5 7.277993267674711799057e-1 2.722006732325288200943e-1
5.0 4.9 5.799314802686830654326e-1 4.200685197313169345674e-1
5.0 4.999 5.404993507338423416539e-1 4.595006492661576583461e-1
5.0 4.99999999 5.400983907835570052293e-1 4.599016092164429947707e-1
5.0 5.0 5.400983867737183542112e-1 4.599016132262816457888e-1
5.0 5.00000001 5.40098382763879699225e-1 4.59901617236120300775e-1
5.0 5.001 5.396973831333363461765e-1 4.603026168666636538235e-1
5.0 5.1 4.998694713075870900088e-1 5.001305286924129099912e-1
5.0 5.5 3.430667540986981627911e-1 6.569332459013018372089e-1
5.0 6.0 1.818504229451436167751e-1 8.181495770548563832249e-1
5.0 7.0 2.771478629596342779715e-2 9.722852137040365722029e-1
10.0 8.0 9.801042096420503344856e-1 1.989579035794966551435e-2
10.0 9.0 8.537790056770285630473e-1 1.462209943229714369527e-1
10.0 9.5 7.093148937141031538176e-1 2.906851062858968461824e-1
10.0 9.9 5.597505688641037395596e-1 4.402494311358962604404e-1
10.0 9.999 5.203716234149260794831e-1 4.796283765850739205169e-1
10.0 9.99999999 5.199721936439866007386e-1 4.800278063560133992614e-1
10.0 10.0 5.199721896495483413238e-1 4.800278103504516586762e-1
10.0 10.00000001 5.199721856551100799167e-1 4.800278143448899200833e-1
10.0 10.001 5.195727359624236687841e-1 4.804272640375763312159e-1
10.0 10.1 4.799950888962285656426e-1 5.200049111037714343574e-1
10.0 10.5 3.25947037431949965525e-1 6.74052962568050034475e-1
10.0 11.0 1.704792135130523539615e-1 8.295207864869476460385e-1
10.0 12.0 2.532947429794141781089e-2 9.746705257020585821891e-1
20.0 18.0 9.786356624735629249159e-1 2.136433752643707508407e-2
20.0 19.0 8.474735869374288749879e-1 1.525264130625711250121e-1
20.0 19.5 7.003226371525039298364e-1 2.996773628474960701636e-1
20.0 19.9 5.497672099822606153911e-1 4.502327900177393846089e-1
20.0 19.999 5.103757402148442994087e-1 4.896242597851557005913e-1
20.0 19.99999999 5.099766821316415810147e-1 4.900233178683584189853e-1
20.0 20.0 5.099766781409699949356e-1 4.900233218590300050644e-1
20.0 20.00000001 5.099766741502984078595e-1 4.900233258497015921405e-1
20.0 20.001 5.095776060966711141279e-1 4.904223939033288858721e-1
20.0 20.1 4.700866907196923798923e-1 5.299133092803076201077e-1
20.0 20.5 3.17287517479217320565e-1 6.82712482520782679435e-1
20.0 21.0 1.646325310460303611935e-1 8.353674689539696388065e-1
20.0 22.0 2.406812955480391777731e-2 9.759318704451960822227e-1
30.0 28.0 9.78165371864926493967e-1 2.183462813507350603302e-2
30.0 29.0 8.454123528095842095188e-1 1.545876471904157904812e-1
30.0 29.5 6.973557026236315791877e-1 3.026442973763684208123e-1
30.0 29.9 5.464501584139486497428e-1 4.535498415860513502572e-1
30.0 29.999 5.070489563951829692293e-1 4.929510436048170307707e-1
30.0 29.99999999 5.066499660520116429227e-1 4.933500339479883570773e-1
30.0 30.0 5.066499620620340759025e-1 4.933500379379659240975e-1
30.0 30.00000001 5.066499580720565082174e-1 4.933500419279434917826e-1
30.0 30.001 5.062509610807740498047e-1 4.937490389192259501953e-1
30.0 30.1 4.667834504623490559661e-1 5.332165495376509440339e-1
30.0 30.5 3.143818472633875560631e-1 6.856181527366124439369e-1
30.0 31.0 1.626555811274606147267e-1 8.373444188725393852733e-1
30.0 32.0 2.363558017257943381371e-2 9.763644198274205661863e-1
40.0 38.0 9.779334648222054313227e-1 2.206653517779456867733e-2
40.0 39.0 8.443887673488235116359e-1 1.556112326511764883641e-1
40.0 39.5 6.958774658753033958102e-1 3.041225341246966041898e-1
40.0 39.9 5.447932380738787030355e-1 4.552067619261212969645e-1
40.0 39.999 5.053861391331748272707e-1 4.946138608668251727293e-1
40.0 39.99999999 5.049871722238787485289e-1 4.950128277761212514711e-1
40.0 40.0 5.04987168234143831351e-1 4.95012831765856168649e-1
40.0 40.00000001 5.049871642444089136745e-1 4.950128357555910863255e-1
40.0 40.001 5.045881923487255802538e-1 4.954118076512744197462e-1
40.0 40.1 4.651313589421915044892e-1 5.348686410578084955108e-1
40.0 40.5 3.129250272029553689595e-1 6.870749727970446310405e-1
40.0 41.0 1.616614465906443209755e-1 8.383385534093556790245e-1
40.0 42.0 2.341683739285197926007e-2 9.765831626071480207399e-1
50.0 48.0 9.777953158404664097073e-1 2.220468415953359029271e-2
50.0 49.0 8.437767981605934478768e-1 1.562232018394065521232e-1
50.0 49.5 6.949921385334730034014e-1 3.050078614665269965986e-1
50.0 49.9 5.43799548470386980636e-1 4.56200451529613019364e-1
50.0 49.999 5.043885824909472968487e-1 4.956114175090527031513e-1
50.0 49.99999999 5.039896263096768958812e-1 4.960103736903231041188e-1
50.0 50.0 5.039896223200542459236e-1 4.960103776799457540764e-1
50.0 50.00000001 5.03989618330431595567e-1 4.96010381669568404433e-1
50.0 50.001 5.035906581599389940854e-1 4.964093418400610059146e-1
50.0 50.1 4.641399034923721228209e-1 5.358600965076278771791e-1
50.0 50.5 3.120496082062059494521e-1 6.879503917937940505479e-1
50.0 51.0 1.610631004770552572543e-1 8.389368995229447427457e-1
50.0 52.0 2.328477370549102423072e-2 9.767152262945089757693e-1
18.5 0.0001 1.0 2.400639641907647562958e-83
18.5 1e-06 1.0 2.40063862098799278703e-87
25.0 0.0001 1.0 9.59278581505198888486e-145
25.0 1e-06 1.0 9.592778345420962081289e-149
40.0 0.0001 1.0 1.833940955381017761886e-356
40.0 1e-06 1.0 1.833937292455172414869e-360
50.0 0.0001 1.0 6.77437106484392909664e-552
50.0 1e-06 1.0 6.77434991402963724815e-556
29.043381 24.891675 9.999847892484850326227e-1 1.521075151496737726915e-5
2.84111 0.428233 9.981521080413437205813e-1 1.847891958656279418738e-3
1.796221 1.622043 6.87629694821437568025e-1 3.12370305178562431975e-1
39.546712 58.102713 4.422611839183808922897e-77 1.0
1.777682 11.221773 4.553284814181774587551e-21 9.999999999999999999954e-1
48.682117 60.0 5.945389611163780383376e-30 1.0
2.37881 11.365022 2.823132784991821141029e-19 9.999999999999999997177e-1
1.793476 0.024093 9.999418802418635634252e-1 5.811975813643657480002e-5
17.747458 2.447385 1.0 1.403175449607822131018e-53
1.836934 3.60648 5.772205663271844060569e-2 9.422779433672815593943e-1
25.05507 37.585492 3.120232180227155735499e-36 1.0
4.726551 9.203426 5.358197012473674708893e-6 9.999946418029875263253e-1
2.020775 0.509243 9.820796167783202215725e-1 1.792038322167977842745e-2
0.746987 0.009691 9.999644750118112477712e-1 3.552498818875222875744e-5
20.35585 0.757196 1.0 1.491251320624798339757e-86
2.01585 2.68856 3.257908881286716124732e-1 6.742091118713283875268e-1
14.870904 14.954004 4.802422018459033520815e-1 5.197577981540966479185e-1
1.60762 1.319375 7.488823450934151540284e-1 2.511176549065848459716e-1
44.257441 11.177629 1.0 1.455740011143386838485e-240
39.506227 21.09214 1.0 3.696084579335537331227e-76
8.243774 9.923219 5.217381533828518652377e-2 9.478261846617148134762e-1
3.558258 15.835837 1.266728704149640621054e-34 1.0
1.787507 1.298633 8.023384647951658400417e-1 1.976615352048341599583e-1
49.657151 36.499255 1.0 6.564967383075151182437e-40
35.50317 60.0 1.038221655651165506107e-132 1.0
46.60246 36.517531 1.0 2.847302078703227489068e-24
10.394282 14.535594 2.058786087315325801258e-5 9.99979412139126846742e-1
2.243141 0.52186 9.878925827634128184488e-1 1.210741723658718155121e-2
43.515018 36.587135 9.999999999980450390287e-1 1.954960971258751726294e-12
10.813534 11.694338 2.014947213506585748802e-1 7.985052786493414251198e-1
7.361135 14.565417 4.127533770650676141708e-13 9.999999999995872466229e-1
2.942277 1.83707 9.075936573597913796304e-1 9.240634264020862036963e-2
0.794639 0.601663 8.758835033021433686619e-1 1.241164966978566313381e-1
24.496484 54.655155 6.168438644127239368359e-200 1.0
45.896666 6.638131 1.0 8.161524041117402013273e-338
25.115177 40.336414 1.621444017587123825048e-52 1.0
41.870509 60.0 1.116701648347206676107e-73 1.0
7.735359 11.815558 2.810297004764580412706e-5 9.999718970299523541959e-1
1.66685 1.897904 5.27249505902966474699e-1 4.72750494097033525301e-1
0.548465 1.078789 6.052270990590214429198e-1 3.947729009409785570802e-1
8.757364 7.666353 8.753689272598993275299e-1 1.246310727401006724701e-1
2.706119 2.05706 8.072040998717466171477e-1 1.927959001282533828523e-1
49.667164 60.0 2.753269258426871578568e-25 1.0
27.916178 47.120124 2.229661786298795081036e-82 1.0
0.903786 53.575911 2.10760256828352987552e-604 1.0
35.70611 54.643299 3.485825589634283365786e-80 1.0
0.303471 1.847957 1.955308721230105429789e-1 8.044691278769894570211e-1
1.411652 0.172517 9.945059633367462541898e-1 5.494036663253745810231e-3
3.597936 0.133207 9.999859560527619253479e-1 1.404394723807465211377e-5
24.588831 2.409496 1.0 8.449161137808270875445e-110
7.917425 10.335925 9.056926038962212845904e-3 9.909430739610377871541e-1
33.202068 14.384971 1.0 1.797416877631575731551e-79
35.056077 20.097233 1.0 5.155239338980011778842e-51
9.085872 10.177661 1.492329307854227303736e-1 8.507670692145772696264e-1
10.568532 5.686348 9.999996209382591920916e-1 3.790617408079083913012e-7
2.706282 1.84308 8.631459675906654199722e-1 1.368540324093345800278e-1
20.600072 46.694814 3.150485022618247526698e-150 1.0
1.98322 45.764294 2.616171562286398569934e-418 1.0
8.887976 11.111686 1.487440229529227989554e-2 9.851255977047077201045e-1
24.180685 59.151636 4.866764541435427618258e-268 1.0
3.965354 4.81167 2.323818103760235209342e-1 7.676181896239764790658e-1
6.909131 27.450255 9.222945363528585793402e-94 1.0
28.509018 1.064344 1.0 7.668275811882847460832e-167
6.886544 3.968887 9.987054042981849541499e-1 1.294595701815045850115e-3
1.645834 1.131818 8.236508486313671190764e-1 1.763491513686328809236e-1
23.44143 3.383213 1.0 3.231455400408569439797e-90
35.354539 4.631228 1.0 5.016370764101839968112e-208
6.237885 3.036767 9.995412049149725811142e-1 4.587950850274188857526e-4
35.336304 4.05372 1.0 1.359383418356879605774e-215
3.604708 3.971958 4.076544328143006324473e-1 5.923455671856993675527e-1
16.690862 46.061592 1.079706588955997928236e-189 1.0
10.004734 0.641426 9.999999999999999999991e-1 9.138290267817298197613e-22
9.313488 6.840376 9.943885016862231007391e-1 5.611498313776899260852e-3
11.592643 30.916369 2.773401688739222487054e-83 1.0
5.781844 20.626382 7.146553046813607086943e-50 1.0
9.545593 5.659131 9.999615632300605037092e-1 3.843676993949629075268e-5
4.51138 5.894764 9.920086907340520285273e-2 9.007991309265947971473e-1
1.509085 0.392864 9.751692112942952227454e-1 2.483078870570477725459e-2
21.388321 55.510262 2.810223045659962778804e-255 1.0
32.190357 27.88998 9.999920936915367561179e-1 7.906308463243882125888e-6
2.698807 12.759445 9.032190347656963505725e-24 1.0
4.228768 2.205789 9.856325134794577214478e-1 1.436748652054227855216e-2
26.197259 2.820761 1.0 1.208933461407043224461e-121
48.018418 29.568196 1.0 2.035869407517954076911e-76
34.990465 40.566033 1.331155156988813293839e-8 9.999999866884484301119e-1
48.575454 46.972863 9.466341177882479237085e-1 5.336588221175207629151e-2
3.644002 0.172381 9.999797475312911427214e-1 2.02524687088572786177e-5
2.316189 2.390295 5.578541096251921763399e-1 4.421458903748078236601e-1
3.010257 3.081976 5.380664462961349051864e-1 4.619335537038650948136e-1
1.679917 2.714774 2.136501901908719064426e-1 7.863498098091280935574e-1
20.586273 17.968808 9.95896751659230195825e-1 4.103248340769804175041e-3
28.19253 15.680014 1.0 2.372636529710614255904e-36
0.135781 14.607762 1.035908344971085182592e-46 1.0
2.75043 1.265045 9.610932151022077786902e-1 3.890678489779222130978e-2
15.218023 46.05936 6.370399167192681485666e-209 1.0
3.735582 26.827689 7.462289399606982719434e-118 1.0
1.268931 1.896263 3.904387689918768327134e-1 6.095612310081231672866e-1
0.027968 11.130709 1.280862576689569401421e-27 1.0
48.457958 15.697109 1.0 6.049338454799273193342e-236
6.137883 8.814625 4.541222677143264583277e-3 9.954587773228567354167e-1
41.125033 56.959232 1.064216040329999338731e-56 1.0
2.704914 55.51585 8.166540715985170704473e-608 1.0
31.037637 44.217305 6.863278897596513538994e-40 1.0
38.376429 28.07872 1.0 3.081273065896361944543e-25
16.669149 7.758348 9.999999999999999998282e-1 1.717654020279107511127e-19
43.769356 39.651527 9.999818482100064166354e-1 1.815178999358336459182e-5
1.827223 14.157669 8.710185728688551712264e-35 1.0
0.962227 1.587364 4.351172048387190787538e-1 5.648827951612809212462e-1
43.797522 60.0 2.836125189047592594387e-59 1.0
49.194564 47.311521 9.708481241574227848277e-1 2.915187584257721517227e-2
28.165999 7.294351 1.0 2.459890921584682543746e-97
15.864388 16.87164 1.643647767382452176835e-1 8.356352232617547823165e-1
1.083651 14.473092 1.287434171124303608639e-40 1.0
47.152786 7.191973 1.0 6.837664222219121152548e-350
2.147252 1.955548 6.726230327501268065225e-1 3.273769672498731934775e-1
16.322725 36.589921 1.877143776235434891378e-91 1.0
20.524286 10.560525 1.0 7.843605665034958031664e-24
2.543569 0.888736 9.777383954657350958995e-1 2.226160453426490410047e-2
11.977405 10.53154 9.319421603245745300111e-1 6.805783967542546998893e-2
10.061748 8.184627 9.733347939009675099657e-1 2.666520609903249003432e-2
28.109801 41.603153 1.04203518145096513755e-41 1.0
10.223374 6.215163 9.999765405234373206507e-1 2.345947656267934930144e-5
2.821011 0.086864 9.999290415377112646322e-1 7.09584622887353678171e-5
29.457824 6.303643 1.0 3.043291626378630051589e-119
6.995212 59.455476 5.487707678668530064976e-600 1.0
29.710381 28.347243 9.162634491051351659239e-1 8.373655089486483407615e-2
35.503075 3.614471 1.0 6.108319711584705174415e-224
21.979906 14.660376 9.99999999999898806117e-1 1.011938829940996544077e-13
7.679879 2.165821 9.999999909969808115019e-1 9.003019188498080755171e-9
45.452319 42.53734 9.982851708994012782366e-1 1.714829100598721763358e-3
12.011711 35.920587 2.142984458324175795148e-126 1.0
49.32381 40.597336 9.999999999999999988098e-1 1.190248765088830925398e-18
3.869826 13.185661 1.123918919944076835243e-20 9.999999999999999999888e-1
45.706026 60.0 1.367706375610840967955e-46 1.0
2.228257 2.271059 5.744699643111520454275e-1 4.255300356888479545725e-1
10.977543 2.399295 9.999999999999999977917e-1 2.208297042829091328574e-18
48.39642 24.305975 1.0 1.114665972115582119011e-128
47.537525 60.0 6.723030685793515412141e-36 1.0
0.408909 1.871272 1.98905686337566301334e-1 8.01094313662433698666e-1
2.170545 9.177815 2.533121447647477763564e-12 9.999999999974668785524e-1
0.518108 2.911232 2.326597745051464811426e-2 9.767340225494853518857e-1
38.529782 22.648222 1.0 3.255804471862153086295e-57
1.130077 1.362028 5.930588304421127097189e-1 4.069411695578872902811e-1
1.941908 0.810855 9.437105623538830288107e-1 5.628943764611697118928e-2
1.967721 0.076665 9.995753975492326222938e-1 4.246024507673777062205e-4
0.089894 2.810328 1.958265408621470685022e-2 9.804173459137852931498e-1
1.275116 1.605247 5.233622897952443450039e-1 4.766377102047556549961e-1
2.514497 40.287875 6.232762085192402379512e-312 1.0
14.562587 49.267169 6.182279169260735515799e-264 1.0
2.741005 19.825315 2.621656171416374422493e-65 1.0
21.508879 2.644603 1.0 3.902137924611060469222e-80
8.880777 24.793077 4.357606950868447939654e-57 1.0
5.924919 9.866259 5.299051149828777133425e-5 9.999470094885017122287e-1
40.672919 46.331749 8.148457949061081004005e-9 9.999999918515420509389e-1
28.37667 56.301703 9.33840650675785028067e-172 1.0
47.67291 60.0 3.63420952304022839306e-35 1.0
20.956382 6.339005 1.0 5.958043579416342299242e-49
21.524424 4.406511 1.0 2.455512111722207264352e-66
46.501723 60.0 9.097502043298529516705e-42 1.0
28.339714 36.120839 4.065124398890788314399e-15 9.999999999999959348756e-1
11.952512 19.947976 8.36785944771661765928e-16 9.999999999999991632141e-1
40.142387 53.346752 4.775909349008243855262e-40 1.0
0.919427 0.594948 8.898023068743212168179e-1 1.101976931256787831821e-1
11.062556 3.080092 9.999999999999996277441e-1 3.722558951305252957425e-16
15.472295 27.537855 1.072958789793604945909e-33 1.0
2.576688 2.098487 7.581867525077556412091e-1 2.418132474922443587909e-1
1.565548 1.328071 7.34052960893147448093e-1 2.65947039106852551907e-1
49.141659 60.0 1.006468027913266380666e-27 1.0
15.333557 19.822175 4.097946957430502472393e-6 9.999959020530425694975e-1
17.127377 35.497878 1.630630006235577424828e-75 1.0
25.690858 0.576528 1.0 2.528889286846433971189e-140
5.817011 1.75168 9.999875524404771506589e-1 1.244755952284934112426e-5
0.314902 8.49836 7.668190440573143121542e-16 9.99999999999999233181e-1
5.236758 1.486322 9.9995620078320667036e-1 4.379921679332964000472e-5
10.066889 3.924059 9.999999997512176649809e-1 2.48782335019148723985e-10
48.418462 48.987439 2.881798798924609799031e-1 7.118201201075390200969e-1
20.244889 21.610946 8.977401621393841290647e-2 9.102259837860615870935e-1
2.153476 2.712798 3.644597524603053506488e-1 6.355402475396946493512e-1
19.007742 25.863545 4.148179005666253142279e-12 9.999999999958518209943e-1
0.437653 10.586423 8.547675759142735081424e-24 1.0
10.121939 0.838646 9.999999999999999999978e-1 2.245705472276240251545e-21
23.956951 13.605707 1.0 1.551664817357502531202e-25
2.829357 1.324019 9.618204161718842338379e-1 3.817958382811576616206e-2
7.66754 18.369772 7.715311024613271825204e-27 1.0
11.831504 9.886534 9.767708703925223946992e-1 2.322912960747760530078e-2
18.776363 46.682887 1.753906577153944958993e-171 1.0
25.934391 9.471391 1.0 2.039008090039676400854e-61
49.870372 16.893929 1.0 5.141303091195577095005e-239
5.382912 4.491939 8.397054842027877794603e-1 1.602945157972122205397e-1
2.188111 0.885575 9.552814453188442751413e-1 4.471855468115572485867e-2
15.726179 54.662991 1.17324599223535319625e-331 1.0
2.571491 17.199157 2.431001224078836720932e-48 1.0
8.30155 7.167019 8.848294848928836078424e-1 1.151705151071163921576e-1
5.324204 14.389978 1.022462361641813248918e-19 9.999999999999999998978e-1
5.312715 4.303942 8.673479918020322703035e-1 1.326520081979677296965e-1
0.294727 1.646234 2.730097454925154682911e-1 7.269902545074845317089e-1
15.695067 3.013429 1.0 1.620742522935574664665e-37
0.111402 7.871581 4.214334462550566307172e-14 9.999999999999578566554e-1
40.86534 26.01966 1.0 2.956867709789190333049e-50
1.31946 21.08309 1.231015183676422924809e-86 1.0
4.641789 8.737764 2.928912023638947437495e-5 9.999707108797636105256e-1
34.798024 32.270495 9.944960577237735694815e-1 5.503942276226430518522e-3
2.581946 1.330651 9.37391375063767525919e-1 6.260862493623247408099e-2
44.176741 53.022202 4.998489572606464627469e-19 9.999999999999999995002e-1
13.118615 5.389156 9.999999999999965732773e-1 3.426722737733609313841e-15
0.968356 1.360583 5.479747057543252728253e-1 4.520252942456747271747e-1
7.621602 35.320167 7.82809126876199103478e-169 1.0
1.09226 1.991627 2.972999363390494101399e-1 7.027000636609505898601e-1
48.610309 26.435852 1.0 2.232875164688111049619e-109
33.444241 4.995092 1.0 9.620720310555683078246e-179
0.400716 24.728404 3.978827828159805543431e-130 1.0
31.83788 1.448316 1.0 7.977178257513971182037e-204
6.206066 6.460985 4.302913834528799285313e-1 5.697086165471200714687e-1
3.579899 7.366008 1.120076546416046757563e-4 9.998879923453583953242e-1
0.903397 2.729348 6.67962951983410226075e-2 9.332037048016589773925e-1
36.499131 4.335095 1.0 9.659780335222899816075e-228
13.949944 5.708655 9.999999999999999459902e-1 5.40097826644339632994e-17
2.977606 6.965323 5.214372810555970685543e-5 9.999478562718944402931e-1
5.373973 6.422206 1.678168448613028023746e-1 8.321831551386971976254e-1
39.775071 4.270847 1.0 6.913307060386844303782e-277
"""


# --------------------------------------------------------------------------- compiled helpers
#: The compiled i0e / i1e / erfcx against scipy.special (Cephes / Faddeeva, independent
#: implementations): a few ulps times the number of series terms (<= ~40).
SPECIAL_REL = 5e-14


@pytest.mark.parametrize("name", ["i0e", "i1e", "erfcx"])
def test_compiled_special_functions_against_scipy(name):
    from numba import njit
    from scipy import special

    f = getattr(mq, "_" + name)
    loop = njit(lambda x: np.array([f(v) for v in x]))
    x = np.concatenate([[0.0, 1e-300, 1e-8], np.linspace(0, 40, 4001),
                        np.geomspace(1e-6, 1e6, 400), [19.999999, 20.0, 25.999, 26.0, 1e150]])
    got, ref = loop(x), getattr(special, name)(x)
    np.testing.assert_allclose(got, ref, rtol=SPECIAL_REL, atol=1e-300)


def test_compiled_special_functions_against_mpmath_at_the_switches():
    """Either side of each switch between series and asymptotic expansion, at 30 digits."""
    with mp.workdps(30):
        for x in (19.99, 20.0, 20.01, 25.99, 26.0, 26.01, 0.5, 5.0, 300.0):
            xm = mp.mpf(x)
            assert abs(mq._i0e(x) - mp.besseli(0, xm) * mp.exp(-xm)) <= 2e-15 * mp.besseli(0, xm) * mp.exp(-xm)
            assert abs(mq._i1e(x) - mp.besseli(1, xm) * mp.exp(-xm)) <= 2e-15 * mp.besseli(1, xm) * mp.exp(-xm)
            ex = mp.exp(xm * xm) * mp.erfc(xm)
            assert abs(mq._erfcx(x) - ex) <= 2e-15 * ex
