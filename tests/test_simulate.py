"""simulate_protocol (whole-cycle Monte Carlo) against cycle() (the analytic nested chain).

The Monte Carlo draws sensing outcomes, LoS states, fading and rates and applies the
protocol's rules; it never calls mode_probabilities or absorption, so agreement checks
Proposition 1 ("exact"), the inner chain, eq. (10) and the reward's product form at once.

Statistics.  Each comparison is a two-sided z-test of one frequency against the analytic
probability ``p`` with the null standard deviation ``sqrt(p (1 - p) / n_runs)``: it fails
if ``|f - p| > Z_BOUND sd + MC_SLACK``.  Under the null a single test fails with
probability ``2 Phi(-5) = 5.7e-7``; the cycle() comparison makes
``2 families x 3 seeds x 2 fadings x 4 quantities x 10 UAVs = 480`` of them, so its
family-wise false-alarm rate is at most ``480 x 5.7e-7 = 2.8e-4`` (union bound).  The
seeds are fixed, so the test is deterministic; the rate says how (un)lucky a seed must be.
The same tests reject Proposition 1 as printed (``method="paper"``) by z ~ 50-100, so
they have the power to see a modelling error of that size.
"""
import numpy as np
import pytest

from u2dmarkov import Params, cycle, outage_total
from u2dmarkov.markov.simulate import ProtocolEstimate, simulate_protocol
from u2dmarkov.model.topology import random_cycle

#: z-bound of every comparison (see the module docstring for the false-alarm rate).
Z_BOUND = 5.0
#: Absolute slack for analytic probabilities that are 0 or 1 up to rounding (where the
#: null sd vanishes): P_ts saturates at 1 - O(1e-16) over the devices.
MC_SLACK = 1e-12
#: Runs per geometry: 12 geometries x 50k runs keep the cycle() check to a few seconds
#: at ~1.5e5 runs/s; the null sd is then <= 2.2e-3, so a bias above ~0.011 is detected.
N_RUNS = 50_000
SEEDS = [0, 1, 2]
FADINGS = ["paper", "power"]
QUANTITIES = ("ssp", "u2d", "cellular", "reward")

def start_geometry(params, rng):
    """The paper's start: UAVs over their devices at h_start, one lattice step each."""
    return random_cycle(params, rng, wander=0)


def wandered_geometry(params, rng, wander=12):
    """UAVs within ``wander`` lattice steps of their devices, then one step: ``P_ts`` well
    below 1, both modes used.  Over the devices (:func:`start_geometry`) every P_ts is 1 to
    ~1e-12, so that family checks sensing and the allocation order but hardly the mode
    split."""
    return random_cycle(params, rng, wander)


def z_excess(est, res, field):
    """``|f - p| - (Z_BOUND sd + MC_SLACK)`` per UAV (> 0 means rejected) and the z."""
    f, p = getattr(est, field), getattr(res, field)
    sd = np.sqrt(p * (1.0 - p) / est.n_runs)
    excess = np.abs(f - p) - (Z_BOUND * sd + MC_SLACK)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(sd > 0, (f - p) / sd, 0.0)
    return excess, z


def _case(family, seed, fading):
    p = Params(fading=fading)               # the paper's N = 10, K = 2, T_s = T_t = 2
    geo = {"start": start_geometry, "wandered": wandered_geometry}[family](
        p, np.random.default_rng(seed))
    return p, geo


@pytest.fixture(scope="module")
def estimates():
    """Monte Carlo of every (family, seed, fading) case, shared by the tests below."""
    out = {}
    for family in ("start", "wandered"):
        for seed in SEEDS:
            for fading in FADINGS:
                p, geo = _case(family, seed, fading)
                out[family, seed, fading] = simulate_protocol(
                    *geo, p, N_RUNS, np.random.default_rng(1000 + seed))
    return out


@pytest.mark.parametrize("fading", FADINGS)
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("family", ["start", "wandered"])
def test_cycle_matches_protocol_monte_carlo(estimates, family, seed, fading):
    p, geo = _case(family, seed, fading)
    res = cycle(*geo, p)
    # precondition: both rank by the outage 1 - P_ts (eq. 8; over the devices P_ts itself
    # rounds to 1 and would leave the order to rounding)
    rank_mc = np.argsort(np.asarray(outage_total(res.positions, geo[2], p)), axis=-1,
                         kind="stable")
    np.testing.assert_array_equal(res.rank, rank_mc)
    est = estimates[family, seed, fading]
    for field in QUANTITIES:
        excess, z = z_excess(est, res, field)
        assert np.all(excess <= 0.0), (field, np.round(z, 2), getattr(est, field),
                                       getattr(res, field))


def test_monte_carlo_rejects_proposition_1_as_printed(estimates):
    """Power: the same bound rejects method="paper" somewhere in the wandered family."""
    worst = 0.0
    for seed in SEEDS:
        for fading in FADINGS:
            p, geo = _case("wandered", seed, fading)
            res = cycle(*geo, p, method="paper")
            est = estimates["wandered", seed, fading]
            for field in ("u2d", "cellular"):
                worst = max(worst, float(np.abs(z_excess(est, res, field)[1]).max()))
    assert worst > 4 * Z_BOUND


def test_frequencies_are_consistent(estimates):
    for est in estimates.values():
        counts = np.stack([est.u2d, est.cellular, est.failed]) * est.n_runs
        np.testing.assert_allclose(counts, np.round(counts), rtol=0, atol=1e-6)
        np.testing.assert_array_equal(np.round(counts).sum(axis=0), est.n_runs)
        assert np.all(est.reward <= np.minimum(est.ssp, est.u2d + est.cellular))
        for f in QUANTITIES + ("failed",):
            np.testing.assert_allclose(
                getattr(est, f + "_se"),
                np.sqrt(getattr(est, f) * (1 - getattr(est, f)) / est.n_runs), rtol=1e-15)


# --------------------------------------------------------------------------- edge
@pytest.mark.parametrize("fading", FADINGS)
def test_never_allocated_uav_gets_nothing_in_both(fading):
    # K = 1, T_t = 2: UAVs 0 and 1 hover over their devices (P_ts = 1 up to rounding), so
    # in each frame one of them is pending and outranks UAV 2, which is never served
    p = Params(n_uavs=3, n_subchannels=1, fading=fading)
    dev = np.array([[-100.0, 50.0, 0.0], [200.0, 0.0, 0.0], [-300.0, -300.0, 0.0]])
    uav = dev + [0.0, 0.0, 100.0]
    uav[2] = [300.0, 300.0, 60.0]                   # far from its device
    tgt = np.array([[0.0, 0.0, 0.0], [100.0, 100.0, 0.0], [300.0, 250.0, 0.0]])
    res = cycle(uav, uav, dev, tgt, p)
    score = res.pu + res.pc
    assert np.all(score[:, 2] < score[:, :2].min(axis=1) - 0.1)
    assert np.all(score[:, :2] > 1.0 - 1e-9)
    est = simulate_protocol(uav, uav, dev, tgt, p, 20_000, np.random.default_rng(5))
    for r in (res, est):
        assert r.u2d[2] == 0.0 and r.cellular[2] == 0.0 and r.failed[2] == 1.0
        assert r.reward[2] == 0.0
    for field in QUANTITIES:
        assert np.all(z_excess(est, res, field)[0] <= 0.0), field


# --------------------------------------------------------------------------- determinism
def test_same_seed_same_result_different_seed_different():
    p = Params()
    geo = wandered_geometry(p, np.random.default_rng(7))
    a = simulate_protocol(*geo, p, 3000, np.random.default_rng(11))
    b = simulate_protocol(*geo, p, 3000, np.random.default_rng(11))
    c = simulate_protocol(*geo, p, 3000, np.random.default_rng(12))
    for f in ("ssp", "u2d", "cellular", "failed", "reward"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert any(not np.array_equal(getattr(a, f), getattr(c, f)) for f in ("ssp", "u2d"))


def test_chunking_counts_every_run():
    p = Params()
    geo = wandered_geometry(p, np.random.default_rng(8))
    est = simulate_protocol(*geo, p, 1001, np.random.default_rng(0), chunk=7)
    assert est.n_runs == 1001
    counts = np.round(np.stack([est.u2d, est.cellular, est.failed]) * 1001)
    np.testing.assert_array_equal(counts.sum(axis=0), 1001)
    np.testing.assert_allclose(counts / 1001, np.stack([est.u2d, est.cellular, est.failed]),
                               rtol=0, atol=1e-15)


def test_result_is_frozen_and_read_only():
    p = Params(n_uavs=2, n_subchannels=1)
    est = simulate_protocol(UAV2, UAV2, GND2, GND2, p, 10, np.random.default_rng(0))
    assert isinstance(est, ProtocolEstimate)
    with pytest.raises(AttributeError):
        est.u2d = np.zeros(2)
    with pytest.raises(ValueError):
        est.u2d[0] = 1.0


# --------------------------------------------------------------------------- validation
P2 = Params(n_uavs=2, n_subchannels=1)
UAV2 = np.array([[0.0, 0.0, 100.0], [100.0, 0.0, 100.0]])
GND2 = np.array([[0.0, 50.0, 0.0], [100.0, 50.0, 0.0]])
RNG = np.random.default_rng


@pytest.mark.parametrize("rng", [None, 0.5, np.random.RandomState(0), "seed"])
def test_rejects_non_generator(rng):
    with pytest.raises(TypeError, match="rng"):
        simulate_protocol(UAV2, UAV2, GND2, GND2, P2, 10, rng)


def test_seed_is_a_generator_of_that_seed():
    a = simulate_protocol(UAV2, UAV2, GND2, GND2, P2, 200, 3)
    b = simulate_protocol(UAV2, UAV2, GND2, GND2, P2, 200, RNG(3))
    np.testing.assert_array_equal(a.reward, b.reward)


@pytest.mark.parametrize("n_runs,err", [(0, ValueError), (-3, ValueError), (1.5, TypeError),
                                        (True, TypeError), ("10", TypeError)])
def test_rejects_bad_n_runs(n_runs, err):
    with pytest.raises(err, match="n_runs"):
        simulate_protocol(UAV2, UAV2, GND2, GND2, P2, n_runs, RNG(0))


@pytest.mark.parametrize("chunk,err", [(0, ValueError), (2.0, TypeError)])
def test_rejects_bad_chunk(chunk, err):
    with pytest.raises(err, match="chunk"):
        simulate_protocol(UAV2, UAV2, GND2, GND2, P2, 10, RNG(0), chunk=chunk)


def test_rejects_shapes():
    with pytest.raises(ValueError, match="broadcast"):
        simulate_protocol(UAV2, UAV2, GND2[:1].repeat(3, axis=0), GND2, P2, 10, RNG(0))
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        simulate_protocol(UAV2[:, :2], UAV2, GND2, GND2, P2, 10, RNG(0))
    with pytest.raises(ValueError, match="no batch"):
        simulate_protocol(np.stack([UAV2, UAV2]), UAV2, GND2, GND2, P2, 10, RNG(0))
    with pytest.raises(ValueError, match="no batch"):
        simulate_protocol(UAV2[0], UAV2[0], GND2[0], GND2[0], P2, 10, RNG(0))


def test_rejects_n_not_params_n_uavs():
    with pytest.raises(ValueError, match=r"N=2 .*n_uavs=3"):
        simulate_protocol(UAV2, UAV2, GND2, GND2, Params(n_uavs=3), 10, RNG(0))


@pytest.mark.parametrize("h", [22.5, 400.0, np.inf])
@pytest.mark.parametrize("which", ["start", "end"])
def test_rejects_heights_out_of_range(h, which):
    bad = UAV2.copy()
    bad[0, 2] = h
    args = {"start": UAV2, "end": UAV2, which: bad}
    with pytest.raises(ValueError, match=which):
        simulate_protocol(args["start"], args["end"], GND2, GND2, P2, 10, RNG(0))


@pytest.mark.parametrize("which", ["devices", "targets"])
def test_rejects_ground_points_off_the_ground(which):
    bad = GND2.copy()
    bad[1, 2] = -1.0
    args = {"devices": GND2, "targets": GND2, which: bad}
    with pytest.raises(ValueError, match=which):
        simulate_protocol(UAV2, UAV2, args["devices"], args["targets"], P2, 10, RNG(0))


def test_rejects_non_params():
    with pytest.raises(TypeError, match="params"):
        simulate_protocol(UAV2, UAV2, GND2, GND2, "paper", 10, RNG(0))

