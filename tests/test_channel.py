"""channel.py and sensing.py against a plain scalar re-derivation of TR 36.777 / the paper."""
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from u2dmarkov import Params
from u2dmarkov.model.channel import (air_geometry, los_breakpoints, los_probability,
                               pathloss_free_space, pathloss_ground, pathloss_los,
                               pathloss_nlos)
from u2dmarkov.model.sensing import cycle_positions, ssp_cycle, ssp_frame

#: Both sides evaluate the same closed forms in double precision; they may differ only by
#: the rounding of a few operations.
REL = 1e-13


# ---- the oracle: TR 36.777 Table B-1 / B-2 (UMi-AV) written out once more, scalar ------
def oracle_plos(d2d, h):
    d1 = max(294.05 * math.log10(h) - 432.94, 18.0)
    p1 = 233.98 * math.log10(h) - 0.95
    if d2d <= d1:
        return 1.0
    return d1 / d2d + (1.0 - d1 / d2d) * math.exp(-d2d / p1)


def oracle_pl(d3d, h, fc, los):
    fs = 20 * math.log10(d3d) + 20 * math.log10(fc) + 32.45
    pl_los = max(fs, 30.9 + (22.25 - 0.5 * math.log10(h)) * math.log10(d3d)
                 + 20 * math.log10(fc))
    if los:
        return pl_los
    return max(pl_los, 32.4 + (43.2 - 7.6 * math.log10(h)) * math.log10(d3d)
               + 20 * math.log10(fc))


heights = st.floats(22.5, 300.0, exclude_min=True)
dists = st.floats(0.0, 1e5)


@given(d2d=dists, h=heights)
def test_los_probability_matches_oracle(d2d, h):
    assert los_probability(d2d, h) == pytest.approx(oracle_plos(d2d, h), rel=REL, abs=1e-300)


@given(d2d=st.floats(1.0, 1e5), h=heights, fc=st.floats(0.5, 6.0))
def test_pathloss_matches_oracle(d2d, h, fc):
    d3d = math.hypot(d2d, h)
    assert pathloss_los(d3d, h, fc) == pytest.approx(oracle_pl(d3d, h, fc, True), rel=REL)
    assert pathloss_nlos(d3d, h, fc) == pytest.approx(oracle_pl(d3d, h, fc, False), rel=REL)
    assert pathloss_nlos(d3d, h, fc) >= pathloss_los(d3d, h, fc) >= pathloss_free_space(d3d, fc)


def test_breakpoints_at_100m():
    d1, p1 = los_breakpoints(100.0)
    assert d1 == pytest.approx(294.05 * 2 - 432.94, rel=REL)   # 155.16 m
    assert p1 == pytest.approx(233.98 * 2 - 0.95, rel=REL)     # 467.01 m
    # d1 floors at 18 m for low UAVs: 294.05 lg h - 432.94 < 18 for h < 34.1 m
    assert los_breakpoints(30.0)[0] == 18.0


def test_los_probability_continuous_at_breakpoint_and_decreasing():
    d1, _ = los_breakpoints(100.0)
    assert los_probability(d1 * (1 + 1e-12), 100.0) == pytest.approx(1.0, abs=1e-9)
    d = np.linspace(0, 5000, 2001)
    p = los_probability(d, 100.0)
    assert np.all(np.diff(p) <= 0) and p[-1] > 0


def test_no_warnings_at_extremes():
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        assert los_probability(0.0, 100.0) == 1.0
        assert 0 < los_probability(1e5, 22.6) < 1
        assert np.isfinite(pathloss_nlos(1e5, 300.0, 2.0))


def test_ground_loss_is_free_space():
    assert pathloss_ground(500.0, 2.0) == pytest.approx(20 * math.log10(500) + 20 * math.log10(2)
                                                        + 32.45, rel=REL)


def test_broadcasting_and_scalar_out():
    out = los_probability(np.array([[0.0], [400.0]]), np.array([50.0, 100.0, 150.0]))
    assert out.shape == (2, 3)
    assert isinstance(los_probability(400.0, 100.0), float)
    assert isinstance(pathloss_los(200.0, 100.0, 2.0), float)


@pytest.mark.parametrize("h", [22.5, 10.0, 300.5, np.nan])
def test_height_outside_model_raises(h):
    with pytest.raises(ValueError, match="h must be a UAV height"):
        los_probability(100.0, h)


@pytest.mark.parametrize("d", [-1.0, np.inf, np.nan])
def test_bad_distance_raises(d):
    with pytest.raises(ValueError, match="d2d"):
        los_probability(d, 100.0)
    with pytest.raises(ValueError, match="d3d"):
        pathloss_los(d if d != -1.0 else 0.0, 100.0, 2.0)


def test_air_geometry():
    d2d, d3d, h = air_geometry([30, 40, 110], [0, 0, 10])     # the UAV first
    assert (d2d, d3d, h) == (50.0, pytest.approx(math.hypot(50, 100)), 110.0)


# ---- sensing -------------------------------------------------------------------------
def test_ssp_frame_eq1():
    p = Params()
    assert ssp_frame([3, 4, 0], [0, 0, 0], p) == pytest.approx(math.exp(-5e-4 * 2 * 5), rel=REL)


def test_cycle_positions_eq9_ends_at_end():
    pos = cycle_positions([0, 0, 100], [25, -25, 125], 4)
    assert pos.shape == (4, 3)
    np.testing.assert_allclose(pos[-1], [25, -25, 125])
    np.testing.assert_allclose(pos[0], [6.25, -6.25, 106.25])


@given(st.lists(st.floats(-500, 500), min_size=6, max_size=6),
       st.lists(st.floats(-500, 500), min_size=2, max_size=2),
       st.integers(1, 4), st.integers(1, 4))
def test_ssp_cycle_is_product_of_frames(xy, txy, ts, tt):
    p = Params(t_sense=ts, t_trans=tt)
    start = np.array([xy[0], xy[1], 50 + abs(xy[2]) % 100])
    end = np.array([xy[3], xy[4], 50 + abs(xy[5]) % 100])
    target = np.array([txy[0], txy[1], 0.0])
    tc = ts + tt
    expected = 1.0
    for t in range(1, ts + 1):
        x = start + t / tc * (end - start)
        expected *= math.exp(-p.sensing_factor * p.frame_s * math.dist(x, target))
    assert ssp_cycle(start, end, target, p) == pytest.approx(expected, rel=1e-12)


def test_ssp_vectorised():
    starts = np.zeros((5, 3)) + [0, 0, 100]
    ends = starts + [[25 * i, 0, 0] for i in range(5)]
    out = ssp_cycle(starts, ends, [0, 0, 0])
    assert out.shape == (5,)
    assert np.all(np.diff(out) < 0)  # moving away from the target lowers the SSP


def test_sensing_bad_input():
    with pytest.raises(ValueError, match=r"uav must have shape \(\.\.\., 3\)"):
        ssp_frame([0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="target must be finite"):
        ssp_frame([0, 0, 100], [np.nan, 0, 0])
    with pytest.raises(ValueError, match="t_cycle"):
        cycle_positions([0, 0, 100], [0, 0, 100], 0)
