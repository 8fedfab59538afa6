"""Params: Table III defaults, derived quantities, and one test per validation rule."""
import dataclasses
import math

import pytest

from u2dmarkov import Params


def test_defaults_are_table_iii():
    p = Params()
    assert (p.n_uavs, p.n_subchannels, p.p_uav_dbm, p.p_bs_dbm, p.noise_dbm) == (10, 2, 10, 41, -85)
    assert (p.fc_ghz, p.h_bs, p.sensing_factor, p.frame_s, p.r_th) == (2, 10, 5e-4, 2, 1)
    assert (p.t_sense, p.t_trans, p.discount, p.delta) == (2, 2, 0.9, 25)
    assert (p.h_min, p.h_max, p.h_start, p.v_max, p.cell_radius) == (50, 150, 100, 5.4, 500)
    assert (p.rice_k_db, p.fading, p.rice_k_model) == (15, "paper", "constant")


def test_derived():
    p = Params()
    assert p.t_cycle == 4
    assert p.delta_from_speed == pytest.approx(24.94, abs=5e-3)   # erratum 8
    assert p.p_uav_mw == pytest.approx(10.0) and p.noise_mw == pytest.approx(10 ** -8.5)
    assert p.bs_position == (0.0, 0.0, 10.0)
    assert p.rice_k_linear(100.0) == pytest.approx(10 ** 1.5)
    h = Params(rice_k_model="height")
    assert h.rice_k_linear(100.0) == pytest.approx(10 ** ((4.217 * 2 + 5.787) / 10))


def test_frozen_and_replace_validates():
    p = Params()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.n_uavs = 3
    assert p.replace(n_uavs=3).n_uavs == 3
    with pytest.raises(ValueError, match="n_uavs"):
        p.replace(n_uavs=0)


def test_dict_round_trip_and_unknown_key():
    p = Params(fading="power", n_subchannels=5)
    assert Params.from_dict(p.to_dict()) == p
    with pytest.raises(ValueError, match="unknown Params field"):
        Params.from_dict({"n_uav": 3})


def test_k_at_least_n_allowed():
    assert Params(n_uavs=3, n_subchannels=7).n_subchannels == 7


@pytest.mark.parametrize("field", ["n_uavs", "n_subchannels", "t_sense", "t_trans"])
@pytest.mark.parametrize("value", [0, -1])
def test_integer_fields_at_least_one(field, value):
    with pytest.raises(ValueError, match=f"Params.{field} must be an integer >= 1"):
        Params(**{field: value})


@pytest.mark.parametrize("field", ["n_uavs", "n_subchannels", "t_sense", "t_trans"])
@pytest.mark.parametrize("value", [2.0, True, "3"])
def test_integer_fields_reject_non_integers(field, value):
    with pytest.raises(TypeError, match=f"Params.{field}"):
        Params(**{field: value})


@pytest.mark.parametrize("field", ["p_uav_dbm", "p_bs_dbm", "noise_dbm"])
@pytest.mark.parametrize("value", [math.inf, -math.inf, math.nan])
def test_powers_finite(field, value):
    with pytest.raises(ValueError, match=f"Params.{field} must be finite"):
        Params(**{field: value})


@pytest.mark.parametrize("field", ["sensing_factor", "frame_s", "delta", "v_max"])
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_positive_fields(field, value):
    with pytest.raises(ValueError, match=f"Params.{field} must be > 0"):
        Params(**{field: value})


@pytest.mark.parametrize("value", [0.0, -1.0, 10_000.5, 1e308, math.inf])
def test_cell_radius_is_bounded(value):
    """Issue 15 (7): a cell of radius 1e308 m made the maps' axes NaN; the radius is in
    (0, CELL_RADIUS_MAX]."""
    from u2dmarkov.model.params import CELL_RADIUS_MAX

    with pytest.raises(ValueError, match=r"Params.cell_radius must be (in \(0, 10000\]|finite)"):
        Params(cell_radius=value)
    assert Params(cell_radius=CELL_RADIUS_MAX).cell_radius == 10_000.0


# ---- bounds of the link budget (issue 9 item 4: each failed on v0.1.0, which accepted
# the value and then raised deep in a table or returned NaN) ------------------------------
@pytest.mark.parametrize("field, value, match", [
    ("p_uav_dbm", 1e300, r"Params.p_uav_dbm must be in \[-60, 80\]"),
    ("p_uav_dbm", -61.0, r"Params.p_uav_dbm must be in \[-60, 80\]"),
    ("p_bs_dbm", 81.0, r"Params.p_bs_dbm must be in \[-60, 80\]"),
    ("noise_dbm", 1.0, r"Params.noise_dbm must be in \[-200, 0\]"),
    ("noise_dbm", -1e300, r"Params.noise_dbm must be in \[-200, 0\]"),
    ("fc_ghz", 0.0, r"Params.fc_ghz must be in \[0.1, 100\]"),
    ("fc_ghz", 1e-300, r"Params.fc_ghz must be in \[0.1, 100\]"),
    ("fc_ghz", 1e6, r"Params.fc_ghz must be in \[0.1, 100\]"),
    ("r_th", 0.0, r"Params.r_th must be in \(0, 50\]"),
    ("r_th", 1e3, r"Params.r_th must be in \(0, 50\]"),
    ("h_bs", 0.0, r"Params.h_bs must be in \(0, 22.5\] m"),
    ("h_bs", 30.0, r"Params.h_bs must be in \(0, 22.5\] m \(below every UAV height"),
])
def test_link_budget_fields_are_bounded(field, value, match):
    with pytest.raises(ValueError, match=match):
        Params(**{field: value})


def test_link_budget_bounds_are_inclusive():
    p = Params(p_uav_dbm=80.0, p_bs_dbm=-60.0, noise_dbm=-200.0, fc_ghz=100.0, r_th=50.0,
               h_bs=22.5)
    assert (p.p_uav_dbm, p.h_bs) == (80.0, 22.5)


@pytest.mark.parametrize("field", ["fc_ghz", "r_th", "discount", "h_min", "rice_k_db"])
def test_real_fields_reject_strings(field):
    with pytest.raises(TypeError, match=f"Params.{field} must be a real number"):
        Params(**{field: "1"})


@pytest.mark.parametrize("value", [-0.1, 1.1])
def test_discount_in_unit_interval(value):
    with pytest.raises(ValueError, match=r"Params.discount must be in \[0, 1\]"):
        Params(discount=value)


@pytest.mark.parametrize("field", ["h_min", "h_max", "h_start"])
@pytest.mark.parametrize("value", [22.5, 20.0, 300.1])
def test_heights_in_model_range(field, value):
    with pytest.raises(ValueError, match=f"Params.{field} must be a UAV height"):
        Params(**{field: value})


def test_h_min_below_h_max():
    with pytest.raises(ValueError, match="h_min must be < h_max"):
        Params(h_min=150.0, h_max=150.0, h_start=150.0)


@pytest.mark.parametrize("h_start", [40.0, 160.0])
def test_h_start_between_limits(h_start):
    with pytest.raises(ValueError, match=r"h_start must be in \[h_min, h_max\]"):
        Params(h_start=h_start)


@pytest.mark.parametrize("value", [-31.0, 61.0, math.inf])
def test_rice_k_range(value):
    with pytest.raises(ValueError, match="Params.rice_k_db"):
        Params(rice_k_db=value)


def test_fading_convention():
    with pytest.raises(ValueError, match="Params.fading must be one of"):
        Params(fading="rayleigh")


def test_rice_k_model():
    with pytest.raises(ValueError, match="Params.rice_k_model must be one of"):
        Params(rice_k_model="uma")
