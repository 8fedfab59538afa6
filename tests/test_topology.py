"""topology.random_cycle: the seeded cycle geometry shared by tests and benchmarks."""
import numpy as np
import pytest

from u2dmarkov import Params
from u2dmarkov.model.topology import LATTICE_MOVES, random_cycle, random_topology

#: Coordinates of up to ~500 m carry ~1e-13 m of rounding when a 25 m step is subtracted.
ROUND_M = 1e-9


@pytest.mark.parametrize("wander", [0, 3, 12])
def test_random_cycle_bounds_and_determinism(wander):
    p = Params()
    s, e, d, t = random_cycle(p, np.random.default_rng(5), wander)
    again = random_cycle(p, np.random.default_rng(5), wander)
    for a, b in zip((s, e, d, t), again):
        np.testing.assert_array_equal(a, b)
    assert np.all(np.abs(s[:, :2] - d[:, :2]) <= wander * p.delta + ROUND_M)       # within the wander
    assert np.all(np.abs(e - s) <= p.delta + ROUND_M) and np.all((e[:, 2] >= p.h_min) & (e[:, 2] <= p.h_max))
    if wander == 0:
        np.testing.assert_array_equal(s, d + [0, 0, p.h_start])
    else:
        assert set(np.unique((s[:, 2] - p.h_min) % p.delta)) == {0.0}    # lattice heights


def test_lattice_moves_are_the_27_unit_moves_in_action_order():
    from u2dmarkov.game.lattice import ACTIONS
    np.testing.assert_array_equal(LATTICE_MOVES, ACTIONS)


@pytest.mark.parametrize("wander, err", [(-1, ValueError), (1.5, TypeError), (True, TypeError)])
def test_random_cycle_rejects_bad_wander(wander, err):
    with pytest.raises(err, match="wander must be an integer >= 0"):
        random_cycle(Params(), np.random.default_rng(0), wander)


def test_random_topology_works_with_its_default_rng():
    """``random_topology(params)``: v0.1.0 raised TypeError (rng=None was not a Generator)."""
    p = Params(n_uavs=4)
    t = random_topology(p)
    assert t.devices.shape == (4, 3) and np.all(t.devices[:, 2] == 0.0)
    np.testing.assert_array_equal(random_topology(p, 7).devices,
                                  random_topology(p, np.random.default_rng(7)).devices)
    with pytest.raises(TypeError, match="rng"):
        random_topology(p, np.random.RandomState(0))


def test_topology_is_read_only():
    t = random_topology(Params(n_uavs=2), 0)
    for arr in (t.devices, t.targets, t.starts):
        with pytest.raises(ValueError):
            arr[0, 0] = 1.0
