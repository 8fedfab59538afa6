"""Topologies of the simulation (Section VII): devices and targets uniform in the cell disc.

Each UAV starts above its device at ``h_start`` (100 m).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._validate import as_ground_positions, as_params

__all__ = ["Topology", "uniform_disc", "random_topology", "make_topology"]


def _check_rng(rng):
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator (np.random.default_rng(seed)), "
                        f"got {type(rng).__name__}")
    return rng


def uniform_disc(n, radius, rng):
    """``n`` points uniform in the disc of ``radius`` [m] around the BS, on the ground.

    Returns an array ``(n, 3)`` with ``z = 0``.

    Examples
    --------
    >>> pts = uniform_disc(1000, 500.0, np.random.default_rng(0))
    >>> pts.shape, bool(np.all(np.hypot(pts[:, 0], pts[:, 1]) <= 500.0))
    ((1000, 3), True)
    """
    _check_rng(rng)
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise ValueError(f"n must be an integer >= 0, got {n!r}")
    if not radius > 0:
        raise ValueError(f"radius must be > 0, got {radius!r}")
    r = radius * np.sqrt(rng.random(n))
    th = 2.0 * np.pi * rng.random(n)
    return np.stack([r * np.cos(th), r * np.sin(th), np.zeros(n)], axis=-1)


@dataclass(frozen=True)
class Topology:
    """Devices, targets and start positions of ``N`` UAVs, arrays ``(N, 3)`` [m]."""

    devices: np.ndarray
    targets: np.ndarray
    starts: np.ndarray

    @property
    def n_uavs(self) -> int:
        return int(self.devices.shape[0])


def make_topology(devices, targets, params=None):
    """A :class:`Topology` from given devices and targets; UAVs start above their devices."""
    p = as_params(params)
    devices = as_ground_positions(np.atleast_2d(devices), "devices")
    targets = as_ground_positions(np.atleast_2d(targets), "targets")
    if devices.ndim != 2 or devices.shape != targets.shape:
        raise ValueError(f"devices and targets must both have shape (N, 3), got "
                         f"{devices.shape} and {targets.shape}")
    outside = np.hypot(devices[:, 0], devices[:, 1]) > p.cell_radius
    if outside.any():
        raise ValueError(f"devices must lie in the cell disc of radius {p.cell_radius} m; "
                         f"device {int(np.argmax(outside))} does not")
    starts = devices + np.array([0.0, 0.0, p.h_start])
    return Topology(devices.copy(), targets.copy(), starts)


def random_topology(params=None, rng=None):
    """Seeded random topology: ``params.n_uavs`` devices and targets uniform in the disc.

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> t = random_topology(Params(n_uavs=3), np.random.default_rng(1))
    >>> t.starts[:, 2].tolist()
    [100.0, 100.0, 100.0]
    """
    p = as_params(params)
    _check_rng(rng)
    devices = uniform_disc(p.n_uavs, p.cell_radius, rng)
    targets = uniform_disc(p.n_uavs, p.cell_radius, rng)
    return make_topology(devices, targets, p)
