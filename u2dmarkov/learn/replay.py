"""Replay memories of the deep Q-learners: ring buffers of records in preallocated arrays,
sampled uniformly with replacement.

:class:`RingBuffer` is the storage (one array per field, the oldest record overwritten when
full); :class:`ReplayMemory` holds the per-UAV transitions :class:`Transition` of Algorithm 1
(:mod:`u2dmarkov.learn.dqn`, :mod:`u2dmarkov.learn.coop`'s shared network), validated when
added; :mod:`u2dmarkov.learn.coop`'s VDN keeps joint transitions in a :class:`RingBuffer` of
its own fields.

Decision (``docs/decisions.md``): replay samples uniformly *with replacement*; a learner
updates once its memory holds ``learning_starts`` transitions (default: one mini-batch).
"""
from __future__ import annotations

import types
from typing import NamedTuple

import numpy as np

from ..game.lattice import N_ACTIONS
from ..util.checks import as_int, as_mask, as_obs, as_real, as_rng

__all__ = ["Transition", "RingBuffer", "ReplayMemory"]


class Transition(NamedTuple):
    """One sample ``m = {s, a_i, r_i, s'}`` of Algorithm 1, plus what the target needs."""

    obs: np.ndarray
    """Joint state ``s`` (float vector)."""
    action: int
    """Action ``a_i`` taken (index into the 27 moves)."""
    reward: float
    """Reward ``r_i``."""
    next_obs: np.ndarray
    """Next joint state ``s'``."""
    next_mask: np.ndarray
    """Actions available in ``s'`` (bool vector); ignored if ``terminal``."""
    terminal: bool = False
    """True if ``s'`` is terminal (no bootstrap); a time-limit truncation is not terminal."""


class RingBuffer:
    """Ring buffer of records in preallocated arrays, one per field; uniform sampling with
    replacement.

    ``spec`` maps field names to ``(shape of one record, dtype)``; field ``name`` is the
    attribute ``name``, an array ``(capacity, *shape)``.  When full, each new record
    overwrites the oldest one.

    Examples
    --------
    >>> import numpy as np
    >>> ring = RingBuffer(2, {"x": ((), np.int64)})
    >>> for k in range(3):
    ...     ring.put(k)
    >>> len(ring), ring.x.tolist(), ring.state()
    (2, [2, 1], {'position': 1, 'size': 2})
    """

    def __init__(self, capacity, spec):
        self.capacity = as_int(capacity, "capacity", 1)
        self.fields = tuple(spec)
        for name, (shape, dtype) in spec.items():
            setattr(self, name, np.zeros((self.capacity, *shape), dtype))
        self.position = 0          # where the next record goes
        self.size = 0              # how many are stored

    def __len__(self):
        return self.size

    def put(self, *values) -> None:
        """Store one record, its field values in the order of ``spec`` (validated inputs,
        no checks), overwriting the oldest when full."""
        i = self.position
        for name, value in zip(self.fields, values):
            getattr(self, name)[i] = value
        self.position = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def draw(self, rng, n) -> np.ndarray:
        """``n`` slots drawn uniformly, with replacement, from the stored records (one
        ``rng.integers`` call; validated inputs, no checks)."""
        return rng.integers(0, self.size, size=n)

    def state(self) -> dict:
        """Counters for a checkpoint (the arrays are the attributes themselves)."""
        return {"position": self.position, "size": self.size}

    def arrays(self, prefix="") -> dict:
        """``{prefix + field: array}`` of every field, for a checkpoint (the arrays
        themselves, not copies)."""
        return {f"{prefix}{name}": getattr(self, name) for name in self.fields}

    def restore(self, meta, reader, prefix="") -> None:
        """Set the arrays and counters from a checkpoint written from :meth:`arrays` and
        :meth:`state` (``meta`` holding the counters; ``reader`` a
        :class:`u2dmarkov.util.checkpoint.Reader`, which fails on any mismatch)."""
        size = reader.meta_get(meta, "size", int, lo=0, prefix=prefix)
        position = reader.meta_get(meta, "position", int, lo=0, prefix=prefix)
        if size > self.capacity or position >= self.capacity:
            reader.fail(f"replay counters {prefix}size={size}, position={position} exceed "
                        f"the capacity {self.capacity}")
        if size < self.capacity and position != size:
            reader.fail(f"replay counters {prefix}size={size}, position={position}: a "
                        f"memory that is not full has its next record at its size")
        for name in self.fields:
            arr = getattr(self, name)
            arr[...] = reader.array(f"{prefix}{name}", arr.shape, arr.dtype)
        self._check_records(reader, prefix, size)
        self.size, self.position = size, position

    def _check_records(self, reader, prefix, size):
        """The values of a restored replay memory (fields ``action``, ``next_mask``,
        ``terminal``, if present): every action an index into the masks' last axis (a
        negative or too large one would be read as another action, or fail in the middle
        of an update), and every stored non-terminal record with an available next action
        (its target's max would be -inf)."""
        if "action" not in self.fields or "next_mask" not in self.fields:
            return
        mask = self.next_mask
        reader.in_range(f"{prefix}action", self.action, 0, mask.shape[-1])
        live = mask[:size].any(axis=-1)
        if "terminal" in self.fields:
            term = self.terminal[:size]
            live |= term.reshape(term.shape + (1,) * (live.ndim - 1))
        if not live.all():
            idx = tuple(int(i) for i in np.argwhere(~live)[0])
            reader.fail(f"array {prefix + 'next_mask'!r} has no available action at index "
                        f"{idx} of a non-terminal record")


class ReplayMemory(RingBuffer):
    """The replay memory of one deep Q-learner: a :class:`RingBuffer` of transitions
    (fields ``obs, action, reward, next_obs, next_mask, terminal``), validated when added;
    uniform sampling with replacement.

    When full, each new transition overwrites the oldest one.

    Parameters
    ----------
    capacity : int
        ``M`` (Table III: 3000).
    obs_dim, n_actions : int
        Sizes of the state vector and of the action set.

    Examples
    --------
    >>> import numpy as np
    >>> from u2dmarkov.learn.replay import ReplayMemory, Transition
    >>> mem = ReplayMemory(2, obs_dim=1, n_actions=2)
    >>> for k in range(3):
    ...     mem.add(Transition([k], 0, float(k), [k + 1], [True, True]))
    >>> len(mem), mem.reward.tolist()          # the third overwrote the first
    (2, [2.0, 1.0])
    >>> mem.sample(4, np.random.default_rng(0)).reward.shape
    (4,)
    """

    def __init__(self, capacity, obs_dim, n_actions=N_ACTIONS):
        self.obs_dim = as_int(obs_dim, "obs_dim", 1)
        self.n_actions = as_int(n_actions, "n_actions", 1)
        super().__init__(capacity, {"obs": ((obs_dim,), np.float32),
                                    "action": ((), np.int64),
                                    "reward": ((), np.float32),
                                    "next_obs": ((obs_dim,), np.float32),
                                    "next_mask": ((n_actions,), bool),
                                    "terminal": ((), bool)})

    def add(self, transition: Transition) -> None:
        """Store one transition (validated), overwriting the oldest when full."""
        t = Transition(*transition)
        obs = as_obs(t.obs, self.obs_dim, "transition.obs")
        nxt = as_obs(t.next_obs, self.obs_dim, "transition.next_obs")
        action = as_int(t.action, "transition.action", 0, self.n_actions - 1)
        reward = as_real(t.reward, "transition.reward")
        terminal = bool(t.terminal)
        # a terminal s' is never bootstrapped: store an all-True mask so the max stays finite
        mask = np.ones(self.n_actions, bool) if terminal else \
            as_mask(t.next_mask, self.n_actions, "transition.next_mask")
        self.put(obs, action, reward, nxt, mask, terminal)

    def sample(self, batch_size, rng):
        """A new mini-batch of ``batch_size`` uniform draws (with replacement).

        The result has arrays ``obs, action, reward, next_obs, next_mask, terminal`` and
        ``index`` (the slots drawn).
        """
        n = as_int(batch_size, "batch_size", 1)
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay memory")
        idx = self.draw(as_rng(rng), n)
        return types.SimpleNamespace(index=idx, **{name: getattr(self, name)[idx]
                                                   for name in self.fields})

    def sample_into(self, rng, n, obs, action, reward, next_obs, next_mask, terminal):
        """Kernel of :meth:`sample` (validated inputs, no checks): ``n`` draws written into
        the given arrays (``obs``/``next_obs`` may be strided views, e.g. a network's input
        buffer); returns the slots drawn."""
        idx = self.draw(rng, n)
        for src, dst in ((self.obs, obs), (self.next_obs, next_obs)):
            np.take(src, idx, axis=0, out=dst, mode="clip")
        for src, dst in ((self.action, action), (self.reward, reward),
                         (self.next_mask, next_mask), (self.terminal, terminal)):
            np.take(src, idx, axis=0, out=dst, mode="clip")
        return idx

