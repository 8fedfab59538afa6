"""Topologies of the simulation (Section VII): devices and targets uniform in the cell disc.

Each UAV starts above its device at ``h_start`` (100 m).  Randomness comes only from the
``rng`` argument (a ``numpy.random.Generator``, an integer seed or a ``SeedSequence``;
``None``, the default, draws a fresh unseeded generator as NumPy does).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .params import as_params
from ..util.checks import as_ground_positions, as_int, as_positive, as_rng, frozen

__all__ = ["Topology", "uniform_disc", "random_topology", "make_topology", "LATTICE_MOVES",
           "random_cycle"]

#: The 27 unit lattice moves ``(dx, dy, dz)`` in ``itertools.product((-1, 0, 1), repeat=3)``
#: order: the one move table of the package (:data:`u2dmarkov.game.lattice.ACTIONS` is this array;
#: action ``a`` moves by ``LATTICE_MOVES[a] * Delta``, hover is action 13).  Read-only int64.
LATTICE_MOVES = np.array([[a, b, c] for a in (-1, 0, 1) for b in (-1, 0, 1)
                          for c in (-1, 0, 1)], dtype=np.int64)
LATTICE_MOVES.setflags(write=False)


def uniform_disc(n, radius, rng):
    """``n`` points uniform in the disc of ``radius`` [m] around the BS, on the ground.

    Returns an array ``(n, 3)`` with ``z = 0``.

    Examples
    --------
    >>> pts = uniform_disc(1000, 500.0, np.random.default_rng(0))
    >>> pts.shape, bool(np.all(np.hypot(pts[:, 0], pts[:, 1]) <= 500.0))
    ((1000, 3), True)
    """
    rng = as_rng(rng)
    n = as_int(n, "n", 0)
    radius = float(as_positive(radius, "radius"))
    r = radius * np.sqrt(rng.random(n))
    th = (2.0 * np.pi * rng.random(n)).tolist()
    # the C library's cos/sin, not NumPy's: on AVX-512 CPUs NumPy runs its own vectorised
    # ones, with other last bits (docs/decisions.md, D37); elsewhere the two are the same
    cos_sin = np.array([(math.cos(t), math.sin(t)) for t in th]).reshape(n, 2)
    return np.stack([r * cos_sin[:, 0], r * cos_sin[:, 1], np.zeros(n)], axis=-1)


@dataclass(frozen=True)
class Topology:
    """Devices, targets and start positions of ``N`` UAVs, arrays ``(N, 3)`` [m] (read-only)."""

    devices: np.ndarray
    targets: np.ndarray
    starts: np.ndarray

    def __post_init__(self):
        for name in ("devices", "targets", "starts"):
            object.__setattr__(self, name, frozen(getattr(self, name)))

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
    return Topology(devices, targets, starts)


def random_topology(params=None, rng=None):
    """Seeded random topology: ``params.n_uavs`` devices and targets uniform in the disc.

    ``rng``: a ``numpy.random.Generator``, an integer seed, a ``SeedSequence``, or ``None``
    (default: a fresh unseeded generator, so ``random_topology(params)`` works; pass a
    seed to reproduce).

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> t = random_topology(Params(n_uavs=3), np.random.default_rng(1))
    >>> t.starts[:, 2].tolist()
    [100.0, 100.0, 100.0]
    """
    p = as_params(params)
    rng = as_rng(rng, none_ok=True)
    devices = uniform_disc(p.n_uavs, p.cell_radius, rng)
    targets = uniform_disc(p.n_uavs, p.cell_radius, rng)
    return make_topology(devices, targets, p)


def random_cycle(params=None, rng=None, wander=0):
    """Seeded ``(start, end, devices, targets)`` of one cycle, arrays ``(N, 3)`` [m].

    Devices and targets uniform in the disc (:func:`random_topology`).  With ``wander = 0``
    each UAV starts over its device at ``h_start`` (the paper's start, where every ``P_ts``
    is 1 to ~1e-12); otherwise at a random lattice point within ``wander`` steps of its
    device with a random lattice height in ``[h_min, h_max]``, where both modes matter.
    Then one random lattice move (of the 27), the height kept in range.

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> s, e, d, t = random_cycle(Params(n_uavs=4), np.random.default_rng(0), wander=3)
    >>> s.shape, bool(np.all(np.abs(e - s) <= 25.0))
    ((4, 3), True)
    """
    p = as_params(params)
    rng = as_rng(rng, none_ok=True)
    wander = as_int(wander, "wander", 0)
    top = random_topology(p, rng)
    if wander == 0:
        start = top.starts
    else:
        off = rng.integers(-wander, wander + 1, (p.n_uavs, 2)) * p.delta
        n_h = int(round((p.h_max - p.h_min) / p.delta))
        h = p.h_min + p.delta * rng.integers(0, n_h + 1, p.n_uavs)
        start = np.column_stack([top.devices[:, :2] + off, h])
    end = start + p.delta * LATTICE_MOVES[rng.integers(0, 27, p.n_uavs)]
    end[:, 2] = np.clip(end[:, 2], p.h_min, p.h_max)
    return start, end, top.devices, top.targets
