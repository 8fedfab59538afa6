"""UAV sensing: successful-sensing probability per frame (eq. 1) and per cycle (eqs. 9-10).

Within a cycle of ``T_c = T_s + T_t`` frames the UAV moves at uniform speed from its
start ``x'`` (its position at the end of the previous cycle) to its end ``x``:
``x(t) = x' + (t / T_c) (x - x')`` for ``t = 1 .. T_c`` (eq. 9).  It senses during the
first ``T_s`` frames.
"""
from __future__ import annotations

import numpy as np

from ._validate import as_params, as_positions, scalar_out

__all__ = ["ssp_frame", "cycle_positions", "ssp_cycle"]


def ssp_frame(uav, target, params=None):
    """Successful-sensing probability of one frame, eq. (1).

    .. math::
        \\mathcal{P}_{ss} = e^{-\\lambda t_f \\lVert x - x^t \\rVert_2}

    Parameters
    ----------
    uav, target : array_like, shape (..., 3)
        UAV and target positions [m], broadcast together.
    params : Params, optional
        Uses ``sensing_factor`` (lambda [1/(s m)]) and ``frame_s`` (t_f [s]).

    Returns
    -------
    p : ndarray or float
        Probability in (0, 1].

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
    target = as_positions(target, "target")
    dist = np.linalg.norm(uav - target, axis=-1)
    return scalar_out(np.exp(-p.sensing_factor * p.frame_s * dist))


def cycle_positions(start, end, t_cycle):
    """Positions at frames ``t = 1, ..., T_c`` of a cycle, eq. (9); shape ``(T_c, ..., 3)``.

    .. math::
        x(t) = x' + \\frac{t}{T_c} (x - x')

    Examples
    --------
    >>> cycle_positions([0, 0, 100], [25, 0, 100], 4)[:, 0]
    array([ 6.25, 12.5 , 18.75, 25.  ])
    """
    start = as_positions(start, "start")
    end = as_positions(end, "end")
    if isinstance(t_cycle, bool) or not isinstance(t_cycle, (int, np.integer)) or t_cycle < 1:
        raise ValueError(f"t_cycle must be an integer >= 1, got {t_cycle!r}")
    frac = np.arange(1, t_cycle + 1, dtype=float) / t_cycle
    frac = frac.reshape((t_cycle,) + (1,) * np.broadcast(start, end).ndim)
    return start + frac * (end - start)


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
        Sensing target [m].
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
    target = as_positions(target, "target")
    pos = cycle_positions(start, end, p.t_cycle)[: p.t_sense]
    dist = np.linalg.norm(pos - target, axis=-1).sum(axis=0)
    return scalar_out(np.exp(-p.sensing_factor * p.frame_s * dist))
