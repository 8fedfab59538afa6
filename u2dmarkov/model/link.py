"""The per-frame and per-cycle link state: its public types and the one builder of each.

Everything the model hands upward about the links passes through two builders here (for
validated arrays, no checks):

* :func:`build_link_state`: per UAV/device point, one pass of the compiled kernel
  (:mod:`u2dmarkov.model.kernel`): the STPs ``P^u``, ``P^c``, their outages, the mode
  probabilities ``PU``, ``PC`` (Proposition 1) and the BS's ranking score ``-(1 - P_ts)``
  of eq. (8) -- :class:`LinkState`, the one place that score is computed;
* :func:`build_cycle_state`: per cycle, eq. (9) positions at the transmission frames,
  eq. (10) sensing and :func:`build_link_state` at every frame position --
  :class:`CycleState`.

:func:`u2dmarkov.markov.cycle.cycle` and the environment's table fill
(:mod:`u2dmarkov.game.tables`, which evaluates each distinct lattice position once) call
:func:`build_cycle_state`; the protocol Monte Carlo (:mod:`u2dmarkov.markov.simulate`)
calls it for the ranking score (``method=None``: the STPs only) and
:func:`build_large_scale` for the parameters its own fading draws need; the Fig. 9 maps
(:mod:`u2dmarkov.markov.maps`) and the public formulas of
:mod:`u2dmarkov.model.transmission` call :func:`build_link_state`.  :func:`link_state` and
:func:`cycle_state` are the validating public entries.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .kernel import (MODE_METHODS, _L_K, _L_LOS_B, _L_LOS_U, _L_XI_G, _L_XLOS_B, _L_XLOS_U,
                     _L_XNLOS_B, _L_XNLOS_U, _O_MODE_C, _O_MODE_U, _O_OUT_C, _O_OUT_U,
                     _O_PC_STP, _O_PU_STP, _large_scale, _link_arrays)
from .params import Params, as_cycle_geometry, as_params, as_uav_positions
from .sensing import _positions, _ssp
from ..util.checks import as_choice, as_ground_positions, frozen, scalar_out

__all__ = ["MODE_METHODS", "LinkState", "link_state", "build_link_state", "CycleState",
           "cycle_state", "build_cycle_state", "LargeScale", "build_large_scale"]

#: The array fields of :class:`LinkState`, in the order of its constructor.
_LINK_ARRAYS = ("p_u", "p_c", "outage_u", "outage_c", "mode_u", "mode_c")


# --------------------------------------------------------------------------- per point
@dataclass(frozen=True)
class LinkState:
    """STPs, outages and mode probabilities of UAV/device pairs.

    :func:`link_state` returns read-only arrays; :func:`build_link_state` views of the
    kernel's output.

    Attributes
    ----------
    p_u, p_c : ndarray
        ``P^u``, ``P^c`` (eqs. 4-6).
    outage_u, outage_c : ndarray
        ``1 - P^u``, ``1 - P^c`` from the fading CDFs (accurate down to ~1e-300).
    mode_u, mode_c : ndarray or None
        ``PU``, ``PC``: success in U2D / cellular mode given a subchannel (Proposition 1,
        ``method``); ``PU + PC = P_ts`` to rounding.  ``None`` when ``method`` is ``None``
        (:func:`build_link_state` computed the STPs only).
    method : str or None
        The form of Proposition 1 used.
    score : ndarray
        The BS's ranking score ``-(1 - P_ts) = -(1 - P^u)(1 - P^c)`` (eq. 8): higher is
        served first.  Computed from the outages when the state is made, the one place the
        library computes it; near a device ``P_ts`` rounds to 1, the outages do not.
    """

    p_u: np.ndarray
    p_c: np.ndarray
    outage_u: np.ndarray
    outage_c: np.ndarray
    mode_u: np.ndarray | None
    mode_c: np.ndarray | None
    method: str | None
    score: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "score", -(self.outage_u * self.outage_c))

    @property
    def outage_total(self):
        """``1 - P_ts = (1 - P^u)(1 - P^c)``, the BS's ranking quantity (eq. 8)."""
        return -self.score

    @property
    def p_ts(self):
        """``P_ts = 1 - (1 - P^u)(1 - P^c)``."""
        return 1.0 - self.outage_total


def build_link_state(uav, device, params: Params, method) -> LinkState:
    """:func:`link_state` for validated inputs, no checks: one pass of the compiled kernel.

    ``uav``, ``device``: validated ``(..., 3)`` float arrays that broadcast; ``params`` a
    :class:`~u2dmarkov.Params`; ``method`` one of :data:`MODE_METHODS`, or ``None`` for
    the STPs and outages only (the mode probabilities are then ``None``; the kernel skips
    Proposition 1's integral).  The arrays of the result are views of the kernel's output.
    """
    out = _link_arrays(uav, device, params, method)
    mode = (None, None) if method is None else (out[..., _O_MODE_U], out[..., _O_MODE_C])
    return LinkState(out[..., _O_PU_STP], out[..., _O_PC_STP], out[..., _O_OUT_U],
                     out[..., _O_OUT_C], *mode, method=method)


def _expand(state, inverse, shape):
    """The :class:`LinkState` of distinct points expanded by the index ``inverse`` (one
    entry per point wanted) and reshaped to ``shape``."""
    def take(a):
        return None if a is None else a[inverse].reshape(shape)
    return LinkState(*(take(getattr(state, name)) for name in _LINK_ARRAYS),
                     method=state.method)


def link_state(uav, device, params=None, method="exact") -> LinkState:
    """Everything of the UAV-device and UAV-BS links at once (one kernel pass).

    .. math::
        P^u = P_a(x_d, x, R_{th}), \\quad P^c = P_a(x_0, x, 2R_{th}) P_g(x_d, x_0, 2R_{th}),
        \\quad (\\mathbb{P}^u, \\mathbb{P}^c) \\text{ of Proposition 1}

    Parameters
    ----------
    uav : array_like, shape (..., 3)
        UAV positions [m], heights in (22.5, 300].
    device : array_like, shape (..., 3)
        Devices on the ground (z = 0) [m]; broadcast with ``uav``.
    params : Params, optional
    method : {"exact", "paper"}
        Form of Proposition 1 (docs/errata.md, erratum 1).

    Returns
    -------
    LinkState
        Arrays of the broadcast shape (empty for empty input).

    References
    ----------
    Paper eqs. (2)-(6), Proposition 1; docs/model.md.

    Examples
    --------
    >>> s = link_state([-150, -100, 100], [-350, -150, 0])
    >>> round(float(s.mode_u), 4), round(float(s.mode_c), 4), bool(s.p_ts >= s.p_u)
    (0.9117, 0.0843, True)
    """
    p = as_params(params)
    method = as_choice(method, "method", MODE_METHODS)
    s = build_link_state(as_uav_positions(uav, "uav"), as_ground_positions(device, "device"),
                         p, method)
    return LinkState(*(scalar_out(frozen(getattr(s, name))) for name in _LINK_ARRAYS),
                     method=method)


# --------------------------------------------------------------------------- per cycle
@dataclass(frozen=True)
class CycleState:
    """Per-cycle inputs of the inner chain for a batch of cycles (arrays read-only).

    Attributes
    ----------
    positions : ndarray, shape (T_t, ..., N, 3)
        UAV positions at the transmission frames ``T_s+1 .. T_c`` (eq. 9) [m].
    ssp : ndarray, shape (..., N)
        Successful-sensing probability of the cycle (eq. 10).
    link : LinkState, arrays of shape (T_t, ..., N)
        The link state at those frames (:func:`build_link_state`).
    """

    positions: np.ndarray
    ssp: np.ndarray
    link: LinkState

    def __post_init__(self):
        link = self.link
        for a in (self.positions, self.ssp, link.score,
                  *(getattr(link, name) for name in _LINK_ARRAYS)):
            if a is not None:
                a.setflags(write=False)     # fresh arrays and views: freeze, no copy

    @property
    def pu(self):
        """``PU`` at the transmission frames, shape ``(T_t, ..., N)`` (Proposition 1)."""
        return self.link.mode_u

    @property
    def pc(self):
        """``PC`` at the transmission frames, shape ``(T_t, ..., N)`` (Proposition 1)."""
        return self.link.mode_c

    @property
    def score(self):
        """The BS's ranking score ``-(1 - P_ts)`` (eq. 8) at the transmission frames,
        shape ``(T_t, ..., N)``, from the outages."""
        return self.link.score


def cycle_state(start, end, devices, targets, params=None, method="exact") -> CycleState:
    """Sensing and link state of every UAV over one cycle (batches of cycles allowed).

    The per-cycle arithmetic of :func:`u2dmarkov.markov.cycle.cycle` up to the inner chain:
    eq. (9) positions at the transmission frames, eq. (10) sensing, and per frame the
    mode probabilities and the ranking score of one kernel pass.

    Parameters
    ----------
    start, end, devices, targets : array_like, shape (..., N, 3)
        As for :func:`u2dmarkov.markov.cycle.cycle`.
    params : Params, optional
    method : {"exact", "paper"}

    Returns
    -------
    CycleState

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> s = cycle_state([[0, 0, 100]], [[25, 0, 100]], [[0, 50, 0]], [[0, 0, 0]],
    ...                 Params(n_uavs=1))
    >>> s.pu.shape, s.positions[-1, 0].tolist()    # (T_t, N); the last frame is the end
    ((2, 1), [25.0, 0.0, 100.0])
    """
    p = as_params(params)
    method = as_choice(method, "method", MODE_METHODS)
    return build_cycle_state(*as_cycle_geometry(start, end, devices, targets, p), p, method)


def build_cycle_state(start, end, devices, targets, params: Params, method, *,
                      distinct=None) -> CycleState:
    """:func:`cycle_state` for validated inputs, no checks: the one per-cycle composition.

    ``start``, ``end``, ``devices``, ``targets``: validated ``(..., N, 3)`` arrays of one
    shape (as :func:`u2dmarkov.model.params.as_cycle_geometry` returns them); ``method``
    as for :func:`build_link_state` (``None``: STPs and score only).  Eq. (9) gives the
    positions at the transmission frames, eq. (10) the cycle's sensing probability, and
    :func:`build_link_state` the link state at every frame position.

    ``distinct = (first, inverse)`` evaluates the link state only at the frame positions
    ``first`` of the frame-major flattening of the ``(T_t, ..., N)`` positions and expands
    it by ``inverse`` (per position, its representative's place in ``first``): for callers
    that know which positions coincide (the environment's lattice).  A point's value does
    not depend on its batch-mates, so the result is the same bit for bit.
    """
    p = params
    pos = _positions(start, end, p.t_sense + 1, p.t_cycle, p.t_cycle)   # (T_t, ..., N, 3)
    ssp = _ssp(start, end, targets, p.t_sense, p.t_cycle, p.sensing_factor * p.frame_s)
    if distinct is None:
        link = build_link_state(pos, devices[None], p, method)
    else:
        first, inverse = distinct
        dev = np.broadcast_to(devices, pos.shape).reshape(-1, 3)
        link = _expand(build_link_state(pos.reshape(-1, 3)[first], dev[first], p, method),
                       inverse, pos.shape[:-1])
    return CycleState(pos, ssp, link)


# --------------------------------------------------------------------------- large scale
@dataclass(frozen=True)
class LargeScale:
    """Large-scale state of UAV/device pairs: what the fading of each link is drawn around
    (arrays of the pairs' broadcast shape).

    Attributes
    ----------
    p_los_u, xi_los_u, xi_nlos_u : ndarray
        UAV-device link: LoS probability (eq. 3) and the mean-SNR factors ``xi_LoS``,
        ``xi_NLoS`` (eq. 2; the SNR is ``xi zeta`` with ``zeta`` the fading).
    p_los_b, xi_los_b, xi_nlos_b : ndarray
        The same of the UAV-BS link.
    rice_k : ndarray
        Linear Rician factor of the LoS links at the UAV height.
    xi_g : ndarray
        Mean-SNR factor of the BS-device ground link (eqs. 5-6).
    """

    p_los_u: np.ndarray
    xi_los_u: np.ndarray
    xi_nlos_u: np.ndarray
    p_los_b: np.ndarray
    xi_los_b: np.ndarray
    xi_nlos_b: np.ndarray
    rice_k: np.ndarray
    xi_g: np.ndarray


def build_large_scale(uav, device, params: Params) -> LargeScale:
    """The large-scale link parameters of UAV/device pairs, for validated inputs, no checks.

    ``uav``, ``device``: validated ``(..., 3)`` float arrays that broadcast.  The same
    compiled formulas as :func:`build_link_state` (one home), without the fading tails: for
    a caller that draws the fading itself (the protocol Monte Carlo).
    """
    out = _large_scale(uav, device, params)
    return LargeScale(*(out[..., j] for j in (_L_LOS_U, _L_XLOS_U, _L_XNLOS_U, _L_LOS_B,
                                              _L_XLOS_B, _L_XNLOS_B, _L_K, _L_XI_G)))
