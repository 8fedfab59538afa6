"""Verdict logic of analysis/claims.py on constructed curves whose answer is known."""
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from analysis import claims as C

#: Root / minimiser accuracy asked of the solvers: their xatol (1 mm) plus rounding.
X_ACC = 2 * C.ROOT_XTOL
#: Accuracy of a transition width read from 1001 linearly interpolated samples of a
#: smooth curve: interpolation error of a level crossing ~ h^2 |y''| / |y'|, far below 1e-4.
W_ACC = 1e-4


# ---- monotonicity -------------------------------------------------------------------
def test_monotone_and_non_monotone_curves():
    x = np.linspace(0, 5, 200)
    assert C.is_monotone(np.exp(-x), "decreasing")
    assert not C.is_monotone(np.exp(-x), "increasing")
    bump = np.tanh(x) + 0.01 * np.exp(-((x - 3) ** 2) / 0.01)   # rises, then a dip
    assert not C.is_monotone(bump, "increasing")
    # its largest step back is the bump's descent between two samples
    assert 0 < C.max_violation(bump, "increasing") < 0.01
    assert C.is_monotone(bump, "increasing", tol=0.01)
    assert C.is_monotone([1, 1, 1], "increasing") and C.is_monotone([1, 1, 1], "decreasing")


def test_tiny_violation_strict_vs_tolerant():
    y = np.array([0.0, 0.5, 0.5 - 1e-10, 1.0])
    assert C.max_violation(y, "increasing") == pytest.approx(1e-10, rel=1e-6)
    assert not C.is_monotone(y, "increasing", tol=0.0)
    assert C.is_monotone(y, "increasing", tol=1e-6)


def test_monotone_batch_and_validation():
    y = np.array([[0, 1, 2], [0, 2, 1]])
    assert C.is_monotone(y, "increasing").tolist() == [True, False]
    with pytest.raises(ValueError, match="direction"):
        C.is_monotone([0, 1], "up")
    with pytest.raises(ValueError, match="tol"):
        C.is_monotone([0, 1], "increasing", tol=-1)
    with pytest.raises(ValueError, match="finite"):
        C.max_violation([0, np.nan], "increasing")


# ---- transition width ---------------------------------------------------------------
def test_transition_width_of_a_logistic():
    # logistic with scale s on [-10, 10]: levels are fractions of the change between the
    # end values y0, y1, so x_q = s logit(y0 + q (y1 - y0)); 2 s ln 9 as s -> 0
    x = np.linspace(-10, 10, 1001)
    logit = lambda p: np.log(p / (1 - p))  # noqa: E731
    for s in (0.5, 1.0, 2.0):
        up = 1 / (1 + np.exp(-x / s))
        y0, y1 = up[0], up[-1]
        want = s * (logit(y0 + 0.9 * (y1 - y0)) - logit(y0 + 0.1 * (y1 - y0)))
        assert C.transition_width(x, up) == pytest.approx(want, abs=W_ACC)
        assert C.transition_width(x, 1 - up) == pytest.approx(want, abs=W_ACC)
    assert want < 2 * 2.0 * np.log(9)       # the end values shrink the width at s = 2
    # a step-like ramp from 2 to 4 over [1, 3]: 10-90 % of it is 1.6 wide
    ramp = np.clip(x - 1, 0, 2) + 2
    assert C.transition_width(x, ramp) == pytest.approx(1.6, abs=W_ACC)
    assert C.transition_width(x, ramp, lo=0.25, hi=0.75) == pytest.approx(1.0, abs=W_ACC)


def test_transition_width_sharper_curve_is_narrower_and_flat_is_inf():
    x = np.linspace(0, 1, 501)
    sharp, soft = np.tanh(20 * (x - 0.5)), np.tanh(2 * (x - 0.5))
    assert C.transition_width(x, sharp) < C.transition_width(x, soft)
    assert C.max_abs_slope(x, sharp) > C.max_abs_slope(x, soft)
    assert C.transition_width(x, np.full_like(x, 0.3)) == np.inf
    assert C.max_abs_slope(x, 3 * x) == pytest.approx(3.0)
    with pytest.raises(ValueError, match="increasing"):
        C.transition_width(x[::-1], x)
    with pytest.raises(ValueError, match="lo"):
        C.transition_width(x, x, lo=0.9, hi=0.1)


# ---- sign changes and roots ---------------------------------------------------------
def test_single_crossing():
    r = C.sign_change_roots(lambda x: np.cos(x), np.linspace(0, 3, 31))
    assert r.count == 1 and not r.up[0]
    assert r.x[0] == pytest.approx(np.pi / 2, abs=X_ACC)


def test_no_crossing_and_touching_zero():
    grid = np.linspace(-1, 1, 41)
    assert C.sign_change_roots(lambda x: x ** 2 + 0.1, grid).count == 0
    # touches zero at a grid point and turns back: no sign change
    assert C.sign_change_roots(lambda x: x ** 2, grid).count == 0


def test_double_crossing():
    r = C.sign_change_roots(lambda x: (x - 0.3) * (x - 0.7), np.linspace(0, 1, 101))
    assert r.count == 2
    np.testing.assert_allclose(r.x, [0.3, 0.7], atol=X_ACC)
    assert r.up.tolist() == [False, True]


def test_root_found_on_function_not_on_samples():
    # a coarse grid where linear interpolation would put the root far from the truth
    f = lambda x: x ** 5 - 0.5  # noqa: E731
    r = C.sign_change_roots(f, np.array([0.0, 1.0]))
    assert r.x[0] == pytest.approx(0.5 ** 0.2, abs=X_ACC)


def test_ties_are_not_crossings_but_bridged():
    # + , tie, tie, - : one sign change bridged across the ties
    line, i, j, up = C.sign_change_brackets([1.0, 1e-9, -1e-9, -1.0], atol=1e-6)
    assert (i.tolist(), j.tolist(), up.tolist()) == ([0], [3], [False])
    # without the tolerance the small values do have signs
    line, i, j, up = C.sign_change_brackets([1.0, 1e-9, -1e-9, -1.0])
    assert (i.tolist(), j.tolist()) == ([1], [2])
    # all ties: nothing
    assert C.sign_change_brackets([0.0, 0.0, 0.0])[0].size == 0


def test_batched_roots_with_per_line_args():
    grid = np.broadcast_to(np.linspace(0, 1, 51), (3, 51))
    c = np.array([0.25, 2.0, 0.6])            # root of x - c inside [0, 1] for two lines
    r = C.sign_change_roots(lambda x, c: x - c, grid, args=(c,))
    assert r.count.tolist() == [1, 0, 1]
    assert r.line.tolist() == [0, 2]
    np.testing.assert_allclose(r.x, [0.25, 0.6], atol=X_ACC)


@given(st.lists(st.floats(0.02, 0.98), min_size=1, max_size=4, unique=True))
def test_roots_of_polynomials_with_known_roots(roots):
    roots = np.sort(roots)
    if np.min(np.diff(roots), initial=1) < 0.02:   # closer than the grid spacing
        return
    f = lambda x: np.prod(np.subtract.outer(x, roots), axis=-1)  # noqa: E731
    r = C.sign_change_roots(f, np.linspace(0, 1, 201) + 1e-7)
    assert r.count == roots.size
    np.testing.assert_allclose(r.x, roots, atol=X_ACC)


# ---- minimiser -----------------------------------------------------------------------
def test_known_minimiser():
    f = lambda x: (x - 0.37) ** 2 + 1  # noqa: E731
    m = C.minimiser(f, np.linspace(0, 1, 11))
    assert m.interior and m.x == pytest.approx(0.37, abs=X_ACC)
    assert m.value == pytest.approx(1.0, abs=1e-9)


def test_boundary_and_flat_minimum():
    grid = np.linspace(0, 1, 11)
    m = C.minimiser(lambda x: x, grid)
    assert not m.interior and m.x == 0.0
    m = C.minimiser(lambda x: np.ones_like(x), grid)
    assert not m.interior and m.x == grid[0] and m.value == 1.0   # flat: first sample
    m = C.minimiser(lambda x: np.minimum(np.abs(x - 0.5), 0.2), grid)  # flat-bottomed well
    assert m.interior and m.value == pytest.approx(0.0, abs=X_ACC)


def test_batched_minimiser_global_not_local():
    # two wells; the deeper one is on the right in line 0 and on the left in line 1
    grid = np.broadcast_to(np.linspace(0, 1, 201), (2, 201))
    depth = np.array([0.5, -0.5])
    f = lambda x, d: -np.exp(-((x - 0.2) / 0.05) ** 2) * (1 - d) \
        - np.exp(-((x - 0.8) / 0.05) ** 2) * (1 + d)  # noqa: E731
    m = C.minimiser(f, grid, args=(depth,))
    # the wells' tails overlap by exp(-144): the minimisers are the centres
    np.testing.assert_allclose(m.x, [0.8, 0.2], atol=X_ACC)
    assert m.interior.tolist() == [True, True]
