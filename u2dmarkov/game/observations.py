"""What the agents of the lattice MDP observe: the joint vector (the paper's) or each agent's
local vector, every entry in ``[-1, 1]``.

A position ``(x, y, z)`` [m] is normalised to ``(x / R, y / R, (z - h_mid) / h_half)`` with
``R = cell_radius``, ``h_mid = (h_min + h_max) / 2``, ``h_half = (h_max - h_min) / 2``.

* ``"joint"``: every agent sees the same float32 vector of length ``3 N``, the normalised
  positions of all UAVs in agent order (also the env's global state).
* ``"local"``: agent ``i`` sees its own float32 vector of length ``4 N + 4``, for a
  parameter-shared policy that must tell the UAVs apart:

  ========================  =========================================================
  entries                   what
  ========================  =========================================================
  ``[0:3]``                 its own position, normalised
  ``[3:5]``                 its device ``(x / R, y / R)``
  ``[5:7]``                 its target ``(x / R, y / R)``; a target outside the cell
                            disc is drawn onto its edge, in its direction
  ``[7:7+N]``               a one-hot of ``i``
  ``[7+N:4N+4]``            the others' positions, normalised, in agent order
                            without ``i`` (3 entries each)
  ========================  =========================================================

  Devices and targets lie on the ground (``z = 0``), so they have no height entry.
"""
from __future__ import annotations

import numpy as np

__all__ = ["OBSERVATIONS", "observation_size", "Observer"]

#: ``observation`` values of the env: the joint vector ``(3 N,)`` or the local ``(4 N + 4,)``.
OBSERVATIONS = ("joint", "local")


def observation_size(kind, n_uavs) -> int:
    """Length of an observation vector: ``3 N`` (``"joint"``) or ``4 N + 4`` (``"local"``).

    Examples
    --------
    >>> observation_size("joint", 10), observation_size("local", 10)
    (30, 44)
    """
    return 3 * n_uavs if kind == "joint" else 4 * n_uavs + 4


class Observer:
    """The observations of one topology under ``params`` (validated inputs, no checks):
    :meth:`joint` and :meth:`local` of joint positions, :meth:`per_agent` the list the env
    hands out (module docstring)."""

    def __init__(self, kind, params, topology):
        p = params
        n = p.n_uavs
        self.kind = kind
        self.n_uavs = n
        self.size = observation_size(kind, n)
        self._scale = np.array([p.cell_radius, p.cell_radius, 0.5 * (p.h_max - p.h_min)])
        self._shift = np.array([0.0, 0.0, 0.5 * (p.h_max + p.h_min)])
        r = p.cell_radius
        xy = topology.targets[:, :2]
        far = np.maximum(r, np.hypot(xy[:, 0], xy[:, 1]))          # onto the disc's edge
        # entries [3:7+N] of every local vector: device, target, one-hot id
        self._fixed = np.concatenate([topology.devices[:, :2] / r, xy / far[:, None],
                                      np.eye(n)], axis=1)
        self._others = np.array([[j for j in range(n) if j != i] for i in range(n)],
                                dtype=np.int64).reshape(n, n - 1)

    def normalised(self, positions) -> np.ndarray:
        """Joint ``positions`` ``(N, 3)`` [m], normalised (``ValueError`` for another shape)."""
        x = np.asarray(positions, dtype=float)
        if x.shape != (self.n_uavs, 3):
            raise ValueError(f"positions must have shape ({self.n_uavs}, 3), got {x.shape}")
        return (x - self._shift) / self._scale

    def joint(self, positions) -> np.ndarray:
        """The joint vector, float32 ``(3 N,)``, read-only."""
        out = self.normalised(positions).astype(np.float32).ravel()
        out.setflags(write=False)
        return out

    def local(self, positions) -> np.ndarray:
        """Every agent's local vector, float32 ``(N, 4 N + 4)`` (row ``i``: agent ``i``'s),
        read-only."""
        x = self.normalised(positions)
        others = x[self._others].reshape(self.n_uavs, -1)
        out = np.concatenate([x, self._fixed, others], axis=1).astype(np.float32)
        out.setflags(write=False)
        return out

    def per_agent(self, positions) -> list:
        """Each agent's observation at ``positions``, in agent order (with ``"joint"`` the
        same array for all)."""
        if self.kind == "joint":
            return [self.joint(positions)] * self.n_uavs
        return list(self.local(positions))
