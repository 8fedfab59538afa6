"""Validation at the public boundary, shared by every module.

Each helper raises ``ValueError`` / ``TypeError`` naming the argument, the value (or
its offending part) and what is allowed.  Nothing is clipped or coerced silently.
"""
from __future__ import annotations

import numpy as np

from .params import H_MODEL_MAX, H_MODEL_MIN, Params

__all__ = ["as_params", "as_positions", "as_uav_positions", "as_ground_positions",
           "as_nonneg", "as_probability", "scalar_out"]


def as_params(params) -> Params:
    """``params`` itself if it is a :class:`Params`, ``Params()`` for ``None``."""
    if params is None:
        return Params()
    if not isinstance(params, Params):
        raise TypeError(f"params must be a u2dmarkov.Params, got {type(params).__name__}")
    return params


def _as_float_array(x, name):
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be array-like of real numbers, got {x!r}") from exc
    return arr


def _first_bad(arr, mask):
    idx = np.argwhere(mask)[0]
    return tuple(int(i) for i in idx), arr[tuple(idx)]


def as_positions(x, name) -> np.ndarray:
    """Float array of shape ``(..., 3)`` with finite entries [m]."""
    arr = _as_float_array(x, name)
    if arr.ndim == 0 or arr.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (..., 3) (x, y, z in metres), "
                         f"got shape {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        idx, val = _first_bad(arr, bad)
        raise ValueError(f"{name} must be finite, got {val!r} at index {idx}")
    return arr


def as_uav_positions(x, name="uav") -> np.ndarray:
    """UAV positions ``(..., 3)`` with heights in the UMi-AV range (22.5, 300] m."""
    arr = as_positions(x, name)
    h = arr[..., 2]
    bad = ~((h > H_MODEL_MIN) & (h <= H_MODEL_MAX))
    if bad.any():
        idx, val = _first_bad(h, bad)
        raise ValueError(f"{name} heights must be in the UMi-AV model's range "
                         f"({H_MODEL_MIN}, {H_MODEL_MAX}] m, got {val!r} at index {idx}")
    return arr


def as_ground_positions(x, name="device") -> np.ndarray:
    """Ground positions ``(..., 3)`` with z = 0 (devices and targets lie on the ground)."""
    arr = as_positions(x, name)
    bad = arr[..., 2] != 0.0
    if bad.any():
        idx, val = _first_bad(arr[..., 2], bad)
        raise ValueError(f"{name} must lie on the ground (z = 0), got z={val!r} at index {idx}")
    return arr


def as_nonneg(x, name) -> np.ndarray:
    """Float array of finite values >= 0."""
    arr = _as_float_array(x, name)
    bad = ~(np.isfinite(arr) & (arr >= 0))
    if bad.any():
        idx, val = _first_bad(arr, bad) if arr.ndim else ((), arr[()])
        raise ValueError(f"{name} must be finite and >= 0, got {val!r}"
                         + (f" at index {idx}" if arr.ndim else ""))
    return arr


def as_probability(x, name) -> np.ndarray:
    """Float array with every entry in [0, 1]."""
    arr = _as_float_array(x, name)
    bad = ~((arr >= 0.0) & (arr <= 1.0))
    if bad.any():
        idx, val = _first_bad(arr, bad) if arr.ndim else ((), arr[()])
        raise ValueError(f"{name} must be probabilities in [0, 1], got {val!r}"
                         + (f" at index {idx}" if arr.ndim else ""))
    return arr


def scalar_out(arr):
    """A 0-d array becomes a Python float (``scipy.special`` convention)."""
    arr = np.asarray(arr)
    return arr[()] if arr.ndim == 0 else arr


def as_cycle_geometry(start, end, devices, targets, params, batch=True):
    """Validate and broadcast the four ``(..., N, 3)`` arrays of a cycle.

    UAV heights must be in the model's range, devices and targets on the ground, the four
    must broadcast, the UAV axis must have ``params.n_uavs`` entries; with ``batch=False``
    no leading dimensions are allowed.  Returns the broadcast arrays.
    """
    start = as_uav_positions(start, "start")
    end = as_uav_positions(end, "end")
    devices = as_ground_positions(devices, "devices")
    targets = as_ground_positions(targets, "targets")
    shape = "(..., N, 3)" if batch else "(N, 3)"
    try:
        start, end, devices, targets = np.broadcast_arrays(start, end, devices, targets)
    except ValueError as exc:
        raise ValueError(f"start, end, devices and targets must broadcast to {shape}, got "
                         f"{[np.shape(a) for a in (start, end, devices, targets)]}") from exc
    if start.ndim < 2 or (not batch and start.ndim != 2):
        raise ValueError(f"start, end, devices and targets must broadcast to {shape} with a "
                         f"UAV axis{'' if batch else ' and no batch dimensions'}, "
                         f"got shape {start.shape}")
    n = start.shape[-2]
    if n != params.n_uavs:
        raise ValueError(f"the UAV axis has N={n} UAVs but params.n_uavs={params.n_uavs}; "
                         "use params.replace(n_uavs=N)")
    return start, end, devices, targets
