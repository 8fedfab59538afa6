"""Argument checks of the learning layer (:mod:`u2dmarkov.nn`, :mod:`u2dmarkov.dqn`,
:mod:`u2dmarkov.coop`): one home for what those modules validate at their public boundary.

Every helper raises ``TypeError`` for a value of the wrong type and ``ValueError`` for a
value of the right type outside what is allowed; the message names the argument, the value
and what is allowed.  Nothing is clipped or coerced silently.
"""
from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = ["LR_MAX", "check_int", "check_real", "check_lr", "check_choice", "check_rng",
           "as_mask", "as_obs"]

#: Largest learning rate accepted anywhere in the learning layer.  Adam moves every
#: parameter by about ``lr`` per step whatever the gradient's scale
#: (``|m_hat / (sqrt(v_hat) + eps)| <~ 1``), and the paper's layers start with weights of at
#: most ``sqrt(6 / fan_in) <= 0.45`` in magnitude; a step of 1 already replaces a network by
#: noise, so nothing above 1 can learn (the paper uses 1e-3).  For plain SGD on a
#: batch-mean loss the same bound keeps a step at most one gradient long.  The bound exists
#: so that a typo such as ``--lr 1e30`` is refused before any work, instead of training to
#: NaN weights.
LR_MAX = 1.0


def check_int(name, value, lo, hi=None) -> int:
    """``value`` as an ``int`` in ``[lo, hi]`` (``hi=None``: no upper bound); bools refused."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {value!r} "
                        f"({type(value).__name__})")
    if value < lo or (hi is not None and value > hi):
        allowed = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
        raise ValueError(f"{name} must be an integer {allowed}, got {value!r}")
    return int(value)


def check_real(name, value, lo=-math.inf, hi=math.inf, lo_open=False, hi_open=False) -> float:
    """``value`` as a finite ``float`` in the interval ``lo .. hi`` (ends open or closed)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {value!r} "
                        f"({type(value).__name__})")
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    bad_lo = value <= lo if lo_open else value < lo
    bad_hi = value >= hi if hi_open else value > hi
    if bad_lo or bad_hi:
        interval = f"{'(' if lo_open else '['}{lo}, {hi}{')' if hi_open else ']'}"
        raise ValueError(f"{name} must be in {interval}, got {value!r}")
    return float(value)


def check_lr(name, value) -> float:
    """A learning rate: finite, in ``(0, LR_MAX]`` (see :data:`LR_MAX` for why)."""
    try:
        return check_real(name, value, 0.0, LR_MAX, lo_open=True)
    except ValueError as exc:
        raise ValueError(f"{exc} (a learning rate above {LR_MAX:g} replaces the network by "
                         f"noise in one step; the paper uses 1e-3)") from None


def check_choice(name, value, allowed):
    """``value`` itself if it is one of ``allowed``."""
    if value not in allowed:
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}")
    return value


def check_rng(rng, name="rng") -> np.random.Generator:
    """``rng`` itself if it is a :class:`numpy.random.Generator`."""
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"{name} must be a numpy.random.Generator "
                        f"(e.g. np.random.default_rng(0)), got {type(rng).__name__}")
    return rng


def as_mask(mask, n_actions, name="mask") -> np.ndarray:
    """A bool vector of ``n_actions`` entries with at least one True.

    Integer 0/1 masks (PettingZoo's ``int8`` convention) are accepted and converted.
    """
    arr = np.asarray(mask)
    if arr.dtype != np.bool_:
        if arr.dtype.kind not in "iu":
            raise TypeError(f"{name} must be a boolean or 0/1 integer vector (available "
                            f"actions), got dtype {arr.dtype}")
        as_bool = arr.astype(bool)
        if (arr != as_bool).any():       # 1.4 us a mask; np.isin took 28 us (every step)
            raise ValueError(f"{name} must hold only 0 and 1, got values "
                             f"{np.unique(arr)[:5]!r}")
        arr = as_bool
    if arr.shape != (n_actions,):
        raise ValueError(f"{name} must have shape ({n_actions},), got {arr.shape}")
    if not arr.any():
        raise ValueError(f"{name} has no available action (all False); "
                         f"at least one action must be allowed")
    return arr


def as_obs(obs, obs_dim, name="obs") -> np.ndarray:
    """A finite float64 vector of ``obs_dim`` entries."""
    try:
        arr = np.asarray(obs, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a vector of real numbers, got {obs!r}") from exc
    if arr.shape != (obs_dim,):
        raise ValueError(f"{name} must be a vector of shape ({obs_dim},), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite, got {arr!r}")
    return arr
