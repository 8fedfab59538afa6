r"""Monte Carlo checks of the sense-and-send protocol.

* :func:`simulate_chain` simulates the transmission part frame by frame from the
  per-frame ``PU`` / ``PC`` alone -- the protocol the inner chain describes (docs/model.md,
  "Subchannel allocation", "Inner chain") -- without using any of the chain's
  algebra, so it is an independent check of :func:`u2dmarkov.markov.inner.absorption`.
* :func:`simulate_protocol` plays a whole cycle with random channels: per-frame sensing
  draws, LoS states and fading of every link, instantaneous rates, the BS's allocation
  and the protocol's mode rule.  It uses neither the mode-selection integrals nor the
  chain, so it is the independent check of :func:`u2dmarkov.markov.cycle.cycle`, and the
  place to change the protocol.  Its *analytic* inputs -- the BS's ranking score and the
  large-scale link parameters (LoS probabilities, mean SNRs, Rice factor) -- come from
  the model's one per-cycle builder (:func:`u2dmarkov.model.link.build_cycle_state`,
  :func:`u2dmarkov.model.link.build_large_scale`); its fading, LoS states and rates are
  drawn here.

**The protocol played.**  Per run, each UAV flies from ``start`` to ``end`` over
``T_c = T_s + T_t`` frames at the positions of eq. (9) and

* senses in frames ``1 .. T_s``: frame ``t`` succeeds with probability
  :math:`e^{-\lambda t_f l(t)}` (eq. 1), independently; the cycle's sensing succeeds iff
  all ``T_s`` frames do (so its probability is eq. 10);
* in frames ``T_s+1 .. T_c`` the BS serves the ``min(K, #pending)`` pending UAVs with the
  highest analytic ``P_ts`` at that frame's positions (eq. 8; ranked by the lowest outage
  :func:`~u2dmarkov.model.transmission.outage_total`, which orders UAVs whose ``P_ts``
  rounds to 1 correctly; ties to the lower index).  For every served UAV the LoS state of
  its UAV-device and UAV-BS links and the fading of those two links and of the BS-device
  link are drawn (an unserved UAV's channel is never looked at by the protocol, so it is
  not drawn: same distribution, ``K/N`` of the work), giving

  .. math::
      R^u = \log_2(1 + \gamma_a(x_d, x)), \qquad
      R^c = \tfrac12 \min\bigl(\log_2(1 + \gamma_a(x_0, x)),\ \log_2(1 + \gamma_g)\bigr);

  a served UAV delivers in U2D mode if ``R^u >= R_th`` and not (``R^c >= R_th`` and
  ``R^c > R^u``), in cellular mode if ``R^c >= R_th`` and not (``R^u >= R_th`` and
  ``R^u >= R^c``), and otherwise stays pending.  Delivered UAVs leave.

The transmission part runs whatever the sensing outcome (as in the chain); ``reward``
counts runs with both.  Channels are drawn afresh every frame and independently across
links, UAVs and runs; fading follows ``params.fading`` (LoS Rice with factor
``params.rice_k_linear(h)``, NLoS and ground link Rayleigh).

All randomness comes from the ``rng`` passed in (a ``numpy.random.Generator``, or a seed /
``SeedSequence`` it is built from).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .inner import _allocate
from .inputs import _check_inputs
from ..model.link import build_cycle_state, build_large_scale
from ..model.params import as_cycle_geometry, as_params
from ..model.sensing import cycle_positions, ssp_frame
from ..util.checks import as_int, as_rng, frozen

__all__ = ["ChainEstimate", "simulate_chain", "ProtocolEstimate", "simulate_protocol",
           "PROTOCOL_CHUNK", "SIMULATE_MAX_DRAWS", "PROTOCOL_MAX_CHUNK_CELLS"]

#: Runs are simulated in chunks of about this many (run, UAV) cells to bound memory;
#: the chunking depends only on ``(n_runs, N)``, so a seed still fixes the result.
_CHUNK_CELLS = 1 << 21
#: The most (run, UAV, frame) cells one call simulates: 10^10, about 7 minutes at the
#: ~2.4e7 cells/s measured here (6e5 runs/s at N = 10, 4 frames); ``n_runs`` beyond it is
#: refused before any draw (a million runs of the paper's cycle are 4e7).
SIMULATE_MAX_DRAWS = 10 ** 10
#: The most (run, UAV) cells of one chunk of :func:`simulate_protocol` (``chunk x N``):
#: 2^22, about 400 MB of working arrays (~100 bytes a cell).
PROTOCOL_MAX_CHUNK_CELLS = 1 << 22


def _check_draws(n_runs, n, frames):
    """``n_runs`` unless ``n_runs x N x frames`` is over :data:`SIMULATE_MAX_DRAWS`."""
    if n_runs * n * frames > SIMULATE_MAX_DRAWS:
        raise ValueError(f"n_runs must be at most {max(SIMULATE_MAX_DRAWS // (n * frames), 1):,} "
                         f"for N = {n} UAVs over {frames} frames (SIMULATE_MAX_DRAWS = "
                         f"{SIMULATE_MAX_DRAWS:.0e} run-UAV-frame cells, ~7 min), got "
                         f"{n_runs:,}")
    return n_runs


@dataclass(frozen=True)
class ChainEstimate:
    """Monte Carlo frequencies of the inner chain's end states, per UAV.

    Attributes
    ----------
    u2d, cellular, failed : ndarray, shape (N,)
        Fraction of runs in which UAV ``i`` ended in state 1, 2, 0.
    u2d_se, cellular_se, failed_se : ndarray, shape (N,)
        Their standard errors ``sqrt(p (1 - p) / n_runs)`` (binomial, plug-in ``p``).
    n_runs : int
    """

    u2d: np.ndarray
    cellular: np.ndarray
    failed: np.ndarray
    u2d_se: np.ndarray
    cellular_se: np.ndarray
    failed_se: np.ndarray
    n_runs: int

    def __post_init__(self):
        for name in ("u2d", "cellular", "failed", "u2d_se", "cellular_se", "failed_se"):
            object.__setattr__(self, name, frozen(getattr(self, name)))


def simulate_chain(PU, PC, n_subchannels, n_runs, rng):
    """Simulate the transmission part ``n_runs`` times; per-UAV end-state frequencies.

    Each frame: the pending UAVs are ranked by ``PU + PC`` and the best
    ``min(K, #pending)`` served (ties to the lower index, :func:`u2dmarkov.markov.inner.allocate`);
    a served UAV draws one uniform ``u`` and succeeds in U2D mode if ``u < PU``, in
    cellular mode if ``PU <= u < PU + PC``; successful UAVs leave.  Vectorised over runs.

    Parameters
    ----------
    PU, PC : array_like, shape (T_t, N)
        As for :func:`u2dmarkov.markov.inner.absorption` (same validation).
    n_subchannels : int
        ``K >= 1``.
    n_runs : int
        Number of independent runs, ``>= 1``; ``n_runs x N x T_t`` at most
        :data:`SIMULATE_MAX_DRAWS` (``ValueError`` before any draw).
    rng : numpy.random.Generator, SeedSequence or int
        The only source of randomness; the same seed gives the same result.

    Returns
    -------
    ChainEstimate

    Examples
    --------
    >>> est = simulate_chain([[0.3, 0.6]], [[0.1, 0.2]], 1, 1000, np.random.default_rng(1))
    >>> est.u2d[0], est.cellular[0], est.failed[0]   # UAV 0 is never served
    (np.float64(0.0), np.float64(0.0), np.float64(1.0))
    >>> bool(abs(est.u2d[1] - 0.6) < 5 * est.u2d_se[1])
    True
    """
    pu, pc, k = _check_inputs(PU, PC, n_subchannels)
    n_runs = _check_draws(as_int(n_runs, "n_runs", 1), pu.shape[1], pu.shape[0])
    rng = as_rng(rng)
    n = pu.shape[1]
    chunk = max(1, _CHUNK_CELLS // n)
    counts = np.zeros((3, n), dtype=np.int64)
    for start in range(0, n_runs, chunk):
        state = _simulate_runs(pu, pc, k, min(chunk, n_runs - start), rng)
        for s in range(3):
            counts[s] += np.count_nonzero(state == s, axis=0)
    freq = counts / n_runs
    se = np.sqrt(freq * (1.0 - freq) / n_runs)
    return ChainEstimate(u2d=freq[1], cellular=freq[2], failed=freq[0],
                         u2d_se=se[1], cellular_se=se[2], failed_se=se[0], n_runs=n_runs)


def _simulate_runs(pu, pc, k, n_runs, rng):
    """End states ``(n_runs, N)`` (int8 in {0, 1, 2}) of ``n_runs`` runs."""
    t_t, n = pu.shape
    state = np.zeros((n_runs, n), dtype=np.int8)
    score = pu + pc
    for t in range(t_t):
        pending = state == 0
        served = _allocate(score[t], pending, k)
        u = rng.random((n_runs, n))
        to_u2d = served & (u < pu[t])
        to_cell = served & ~to_u2d & (u < score[t])
        state[to_u2d] = 1
        state[to_cell] = 2
    return state


# --------------------------------------------------------------------------- whole protocol
#: Default runs per chunk of :func:`simulate_protocol`: 2048 runs are ~160 kB per float
#: (run x UAV) array at N = 10, so a frame's working set stays in cache; measured fastest
#: of 512..8192 in CPU time (~6e5 runs/s at N = 10, ``analysis/bench_cycle.py``).  Fixed,
#: not machine dependent, so a seed fixes the result.
PROTOCOL_CHUNK = 2048


@dataclass(frozen=True)
class ProtocolEstimate:
    """Monte Carlo frequencies of one sense-and-send cycle's outcomes, per UAV.

    Attributes
    ----------
    ssp : ndarray, shape (N,)
        Fraction of runs in which all ``T_s`` sensing frames succeeded (estimates ``p_ss``).
    u2d, cellular, failed : ndarray, shape (N,)
        Fraction of runs in which the UAV delivered in U2D mode, in cellular mode, or was
        still pending after the ``T_t`` frames (estimates ``p^u_ts``, ``p^c_ts``, ``p_tf``).
        The transmission part runs whatever the sensing outcome, as in the chain.
    reward : ndarray, shape (N,)
        Fraction of runs with sensing success **and** transmission success (estimates
        ``r = p_ss (p^u_ts + p^c_ts)``; counted jointly, so the product form is checked).
    ssp_se, u2d_se, cellular_se, failed_se, reward_se : ndarray, shape (N,)
        Standard errors ``sqrt(f (1 - f) / n_runs)`` (binomial, plug-in frequency ``f``).
    n_runs : int
    """

    ssp: np.ndarray
    u2d: np.ndarray
    cellular: np.ndarray
    failed: np.ndarray
    reward: np.ndarray
    ssp_se: np.ndarray
    u2d_se: np.ndarray
    cellular_se: np.ndarray
    failed_se: np.ndarray
    reward_se: np.ndarray
    n_runs: int

    def __post_init__(self):
        for name in _PROTOCOL_FIELDS + tuple(f + "_se" for f in _PROTOCOL_FIELDS):
            object.__setattr__(self, name, frozen(getattr(self, name)))


_PROTOCOL_FIELDS = ("ssp", "u2d", "cellular", "failed", "reward")


def _link_rows(p_los, xi_los, xi_nlos, k):
    """``(5, ...)`` rows ``(P_LoS, xi_LoS, xi_NLoS, a, s)`` of an air link: the Rice
    amplitude ``|a + s (n0 + j n1)|`` has ``E r^2 = a^2 + 2 s^2 = 1``."""
    return np.stack([p_los, xi_los, xi_nlos, np.sqrt(k / (k + 1.0)),
                     np.sqrt(0.5 / (k + 1.0))])


def _air_snr(link, cols, nlos_sigma, fading, rng):
    """Instantaneous SNR of one air link per cell.

    ``link``: that frame's ``(5, N)`` array of ``(P_LoS, xi_LoS, xi_NLoS, a, s)``;
    ``cols``: the cells' UAV indices.  LoS with probability ``P_LoS``; the fading
    amplitude is ``|a + s (n0 + j n1)|`` (Rice, ``E r^2 = 1``) in LoS and
    ``nlos_sigma |n0 + j n1|`` (Rayleigh) in NLoS with ``n0, n1`` standard normal; ``zeta``
    is the amplitude (``"paper"``) or its square (``"power"``); the SNR is ``xi zeta``
    (eq. 2).
    """
    p_los, xi_los, xi_nlos, a, s = link[:, cols]
    m = cols.size
    los = rng.random(m) < p_los
    n = rng.standard_normal((2, m))
    sd = np.where(los, s, nlos_sigma)
    power = (np.where(los, a, 0.0) + sd * n[0]) ** 2 + (sd * n[1]) ** 2
    zeta = np.sqrt(power) if fading == "paper" else power
    return np.where(los, xi_los, xi_nlos) * zeta


def _protocol_runs(links, score, ssp_frames, p, n_runs, rng):
    """Counts ``(3, 2, N)`` of runs by (end state 0/1/2, sensed no/yes, UAV).

    ``links``: ``(device_link, bs_link, xi_g)``, each link an array ``(T_t, 5, N)`` of
    ``(P_LoS, xi_LoS, xi_NLoS, a, s)`` per frame, ``xi_g`` of shape ``(N,)``.
    The channels of a frame are drawn for the served (run, UAV) cells only: the protocol
    never looks at an unserved UAV's channel, so leaving it undrawn changes nothing in
    distribution and saves ``1 - K/N`` of the work.  (A protocol that reads every UAV's
    channel, e.g. allocation by instantaneous rate, would draw for all cells here.)
    """
    t_s, n = ssp_frames.shape
    shape = (n_runs, n)
    fading = p.fading
    dev_link, bs_link, xi_g = links
    # paper: Rayleigh amplitude of sigma = 1 (E r^2 = 2); power: E |h|^2 = 1
    nlos_sigma = 1.0 if fading == "paper" else np.sqrt(0.5)
    sensed = np.ones(shape, dtype=bool)
    for t in range(t_s):                                  # frames 1 .. T_s, eq. (1)
        sensed &= rng.random(shape) < ssp_frames[t]
    state = np.zeros(shape, dtype=np.int8)                # 0 pending, 1 U2D, 2 cellular
    for t in range(score.shape[0]):                       # frames T_s+1 .. T_c
        served = _allocate(score[t], state == 0, p.n_subchannels)
        rows, cols = np.nonzero(served)
        snr_u = _air_snr(dev_link[t], cols, nlos_sigma, fading, rng)
        snr_a = _air_snr(bs_link[t], cols, nlos_sigma, fading, rng)
        e = rng.standard_exponential(cols.size)           # BS -> device, Rayleigh
        snr_g = xi_g[cols] * (np.sqrt(2.0 * e) if fading == "paper" else e)
        r_u = np.log2(1.0 + snr_u)
        r_c = 0.5 * np.log2(1.0 + np.minimum(snr_a, snr_g))
        u_ok, c_ok = r_u >= p.r_th, r_c >= p.r_th
        to_u2d = u_ok & ~(c_ok & (r_c > r_u))             # the protocol's mode rule
        to_cell = c_ok & ~(u_ok & (r_u >= r_c))
        state[rows[to_u2d], cols[to_u2d]] = 1
        state[rows[to_cell], cols[to_cell]] = 2
    # one pass: counts of (end state, sensed) per UAV, shape (3, 2, N)
    code = (state.astype(np.intp) * 2 + sensed) * n + np.arange(n)
    return np.bincount(code.ravel(), minlength=6 * n).reshape(3, 2, n)


def simulate_protocol(start, end, devices, targets, params, n_runs, rng, chunk=PROTOCOL_CHUNK):
    r"""Monte Carlo of one whole sense-and-send cycle of all UAVs; per-UAV frequencies.

    Independent of the analytic chain (it never calls
    :func:`~u2dmarkov.model.transmission.mode_probabilities` or
    :func:`~u2dmarkov.markov.inner.absorption`): it plays the protocol with random channels,
    as the module docstring describes ("The protocol played"): sensing draws per frame,
    then per transmission frame the BS's allocation by the analytic ``P_ts``, random LoS
    states and fading of the served UAVs' links, and the protocol's mode rule.

    Parameters
    ----------
    start, end : array_like, shape (N, 3)
        UAV positions at the end of the previous cycle and of this one [m]; heights in
        (22.5, 300].
    devices, targets : array_like, shape (N, 3)
        Each UAV's device and sensing target on the ground (z = 0) [m].  The four
        arguments broadcast to ``(N, 3)``; no batch dimensions.
    params : Params or None
        ``N`` (the UAV axis) must equal ``params.n_uavs``; ``K = params.n_subchannels``;
        ``None`` means ``Params()``.
    n_runs : int
        Number of independent cycles, ``>= 1``; ``n_runs x N x T_c`` at most
        :data:`SIMULATE_MAX_DRAWS` (``ValueError`` before any draw).
    rng : numpy.random.Generator, SeedSequence or int
        The only source of randomness.
    chunk : int
        Runs simulated at once (memory ~ ``100 chunk N`` bytes; ``chunk x N`` at most
        :data:`PROTOCOL_MAX_CHUNK_CELLS`).  The result is fixed by
        ``(rng's seed, n_runs, chunk)``; a different ``chunk`` gives a different (equally
        valid) sample.

    Returns
    -------
    ProtocolEstimate
        Per-UAV ``ssp, u2d, cellular, failed, reward`` and their standard errors.

    Notes
    -----
    Over its device (the start of an episode) a UAV's ``P_ts`` is 1 to ~1e-12 and
    rounds to 1.0, so ranking by ``P_ts`` itself would leave eq. 8 to rounding; both this
    simulation and :func:`~u2dmarkov.markov.cycle.cycle` rank by the outage ``1 - P_ts``
    computed from the fading CDFs, so they serve the same UAVs.

    References
    ----------
    Paper Section III (protocol, eq. 8), eqs. (1)-(6) and (9)-(10); Section V-B (reward);
    docs/model.md, "Mode selection", "Subchannel allocation"; docs/errata.md, errata 4, 6.

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> p = Params(n_uavs=2, n_subchannels=1)
    >>> uav = [[-350, -150, 100], [200, 100, 100]]
    >>> est = simulate_protocol(uav, uav, [[-350, -150, 0], [200, 100, 0]],
    ...                         [[50, -200, 0], [200, 100, 0]], p, 2000, np.random.default_rng(0))
    >>> est.u2d.shape, np.allclose(est.u2d + est.cellular + est.failed, 1.0)
    ((2,), True)
    >>> bool(abs(est.reward[1] - est.ssp[1] * (est.u2d[1] + est.cellular[1])) < 0.05)
    True
    """
    p = as_params(params)
    n_runs = _check_draws(as_int(n_runs, "n_runs", 1), p.n_uavs, p.t_cycle)
    chunk = as_int(chunk, "chunk", 1, max(PROTOCOL_MAX_CHUNK_CELLS // p.n_uavs, 1),
                   why="PROTOCOL_MAX_CHUNK_CELLS: the (run, UAV) cells of a chunk")
    rng = as_rng(rng)
    start, end, devices, targets = as_cycle_geometry(start, end, devices, targets, p,
                                                     batch=False)
    ssp_frames, score, links = _protocol_inputs(start, end, devices, targets, p)
    table = np.zeros((3, 2, start.shape[0]), dtype=np.int64)
    for first in range(0, n_runs, chunk):
        table += _protocol_runs(links, score, ssp_frames, p, min(chunk, n_runs - first), rng)
    return _protocol_estimate(table, n_runs)


def _protocol_inputs(start, end, devices, targets, p):
    """The analytic inputs of the protocol for validated ``(N, 3)`` arrays:
    ``(ssp_frames, score, links)``.

    ``ssp_frames`` ``(T_s, N)``: each sensing frame's success probability (eq. 1 at the
    eq. 9 positions); ``score`` ``(T_t, N)``: the BS's ranking score at the transmission
    frames (the model's link state, STPs only); ``links``: the large-scale rows
    ``(device_link, bs_link, xi_g)`` of :func:`_protocol_runs` at those frames.
    """
    sensing = cycle_positions(start, end, p.t_cycle)[:p.t_sense]      # frames 1 .. T_s
    ssp_frames = ssp_frame(sensing, targets, p)                        # eq. (1) per frame
    state = build_cycle_state(start, end, devices, targets, p, None)   # frames T_s+1 .. T_c
    ls = build_large_scale(state.positions, devices[None], p)          # (T_t, N) each
    d = _link_rows(ls.p_los_u, ls.xi_los_u, ls.xi_nlos_u, ls.rice_k)   # (5, T_t, N) each
    b = _link_rows(ls.p_los_b, ls.xi_los_b, ls.xi_nlos_b, ls.rice_k)
    links = (np.moveaxis(d, 0, 1), np.moveaxis(b, 0, 1), ls.xi_g[0])   # (T_t, 5, N), (N,)
    return ssp_frames, state.score, links


def _protocol_estimate(table, n_runs):
    """:class:`ProtocolEstimate` from the counts ``(3, 2, N)`` of :func:`_protocol_runs`."""
    counts = np.stack([table[:, 1].sum(axis=0),                     # ssp
                       table[1].sum(axis=0), table[2].sum(axis=0),  # u2d, cellular
                       table[0].sum(axis=0),                        # failed
                       table[1, 1] + table[2, 1]])                  # reward
    freq = counts / n_runs
    se = np.sqrt(freq * (1.0 - freq) / n_runs)
    return ProtocolEstimate(*freq, *se, n_runs=n_runs)
