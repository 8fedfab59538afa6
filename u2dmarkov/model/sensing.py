"""UAV sensing: successful-sensing probability per frame (eq. 1) and per cycle (eqs. 9-10).

Within a cycle of ``T_c = T_s + T_t`` frames the UAV moves at uniform speed from its
start ``x'`` (its position at the end of the previous cycle) to its end ``x``:
``x(t) = x' + (t / T_c) (x - x')`` for ``t = 1 .. T_c`` (eq. 9), evaluated as
``(1 - t/T_c) x' + (t/T_c) x`` so that the last frame is ``x`` exactly.  It senses during
the first ``T_s`` frames.  The compiled scalar :func:`_ssp_point` is the one home of
eqs. (1), (9) and (10); the per-cycle kernel (:mod:`u2dmarkov.model.link`) calls it.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .params import as_params
from ..util.checks import (as_ground_positions, as_int, as_positions, broadcast, kernel_input,
                           scalar_out)
from ..util.jit import JIT_OPTIONS

__all__ = ["ssp_frame", "cycle_positions", "ssp_cycle"]


@njit(**JIT_OPTIONS)
def _ssp_point(s, e, g, t_sense, t_cycle, rate):
    """``exp(-rate sum_{t=1}^{T_s} ||x(t) - g||)``: eq. (10) with eq. (9) positions.

    ``s``, ``e``, ``g``: start, end and target ``(3,)`` [m]; ``rate = lambda t_f`` [1/m].
    """
    total = 0.0
    for t in range(1, t_sense + 1):
        f = t / t_cycle
        x = (1.0 - f) * s[0] + f * e[0] - g[0]
        y = (1.0 - f) * s[1] + f * e[1] - g[1]
        z = (1.0 - f) * s[2] + f * e[2] - g[2]
        total += math.hypot(math.hypot(x, y), z)
    return math.exp(-rate * total)


@njit(**JIT_OPTIONS)
def _ssp_loop(start, end, target, t_sense, t_cycle, rate, out):
    """``out[i]`` = :func:`_ssp_point` of row ``i`` of the ``(M, 3)`` arrays."""
    for i in range(out.size):
        out[i] = _ssp_point(start[i], end[i], target[i], t_sense, t_cycle, rate)


def _ssp(start, end, target, t_sense, t_cycle, rate):
    """Validated ``(..., 3)`` arrays -> SSP of shape ``(...)`` (broadcast)."""
    start, end, target = broadcast(start, end, target)
    shape = start.shape[:-1]
    out = np.empty(shape)
    _ssp_loop(*(kernel_input(a, -1, 3) for a in (start, end, target)),
              t_sense, t_cycle, rate, out.reshape(-1))
    return out


def ssp_frame(uav, target, params=None):
    """Successful-sensing probability of one frame, eq. (1).

    .. math::
        \\mathcal{P}_{ss} = e^{-\\lambda t_f \\lVert x - x^t \\rVert_2}

    Parameters
    ----------
    uav : array_like, shape (..., 3)
        UAV positions [m].
    target : array_like, shape (..., 3)
        Targets on the ground (z = 0) [m]; broadcast with ``uav``.
    params : Params, optional
        Uses ``sensing_factor`` (lambda [1/(s m)]) and ``frame_s`` (t_f [s]).

    Returns
    -------
    p : ndarray or float
        Probability in [0, 1].

    References
    ----------
    Paper eq. (1).

    Examples
    --------
    >>> round(float(ssp_frame([0, 0, 100], [0, 0, 0])), 6)   # exp(-5e-4 * 2 * 100)
    0.904837
    """
    p = as_params(params)
    uav = as_positions(uav, "uav")
    target = as_ground_positions(target, "target")
    return scalar_out(_ssp(uav, uav, target, 1, 1, p.sensing_factor * p.frame_s))


def cycle_positions(start, end, t_cycle):
    """Positions at frames ``t = 1, ..., T_c`` of a cycle, eq. (9); shape ``(T_c, ..., 3)``.

    .. math::
        x(t) = x' + \\frac{t}{T_c} (x - x')

    evaluated as ``(1 - t/T_c) x' + (t/T_c) x``, so ``x(T_c) = x`` exactly.

    Examples
    --------
    >>> cycle_positions([0, 0, 100], [25, 0, 100], 4)[:, 0]
    array([ 6.25, 12.5 , 18.75, 25.  ])
    """
    start = as_positions(start, "start")
    end = as_positions(end, "end")
    t_cycle = as_int(t_cycle, "t_cycle", 1)
    return _positions(start, end, 1, t_cycle, t_cycle)


def _positions(start, end, first, last, t_cycle):
    """Frames ``first .. last`` of eq. (9) for validated arrays: ``(frames, ..., 3)``."""
    frac = np.arange(first, last + 1, dtype=float) / t_cycle
    frac = frac.reshape((-1,) + (1,) * np.broadcast(start, end).ndim)
    return (1.0 - frac) * start + frac * end


def ssp_cycle(start, end, target, params=None):
    """Successful-sensing probability of a cycle, eq. (10).

    .. math::
        p_{ss} = \\prod_{t=1}^{T_s} e^{-\\lambda t_f l(t)}, \\qquad
        l(t) = \\lVert x(t) - x^t \\rVert_2

    with ``x(t)`` the in-cycle interpolation of eq. (9) over ``T_c = T_s + T_t`` frames.

    Parameters
    ----------
    start, end : array_like, shape (..., 3)
        UAV position at the end of the previous cycle and at the end of this one [m].
    target : array_like, shape (..., 3)
        Sensing target on the ground (z = 0) [m].
    params : Params, optional
        Uses ``sensing_factor``, ``frame_s``, ``t_sense``, ``t_trans``.

    References
    ----------
    Paper eqs. (9)-(10).

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> round(float(ssp_cycle([0, 0, 100], [0, 0, 100], [0, 0, 0], Params())), 6)  # exp(-2e-1)
    0.818731
    """
    p = as_params(params)
    start = as_positions(start, "start")
    end = as_positions(end, "end")
    target = as_ground_positions(target, "target")
    return scalar_out(_ssp(start, end, target, p.t_sense, p.t_cycle,
                           p.sensing_factor * p.frame_s))
