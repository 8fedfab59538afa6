"""Policies for the lattice MDP and the greedy evaluation episode every learner is judged by
(paper Section VII; docs/decisions.md).

A *policy* is a callable ``policy(obs, infos) -> {agent: action}`` over the live agents of a
:class:`u2dmarkov.game.env.LatticeEnv` (``obs``/``infos`` as the env returns them; ``infos[a]``
holds ``"action_mask"``, ``"position"``, ``"index"``, ``"cycle"``).  The fixed policies here
are plain functions; a learner's greedy policy is a :class:`Policy` object, whose
:meth:`~Policy.act` is that callable and whose arrays (:meth:`~Policy.state_arrays`) are
what it depends on, so it can be saved and restored (every learner's
:meth:`~u2dmarkov.learn.learner.Learner.policy`).

* **Greedy action** (:func:`masked_argmax`, the one home of this arithmetic; the learners
  run its kernel :func:`masked_argmax_rows` on their validated arrays): the largest value
  among the available moves, ties to the lowest index.

* **Total utility** of an episode: the sum over UAVs of their discounted returns
  ``U = sum_i sum_{c=0}^{C-1} rho^c r_i^(c)`` over the ``C = env.max_cycles`` cycles of a
  greedy episode from the start positions (:func:`evaluate`).
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..markov.cycle import utility
from .env import as_lattice_env
from .lattice import ACTIONS, HOVER

__all__ = ["masked_argmax", "masked_argmax_rows", "Policy", "OpenLoopPolicy", "hover_policy",
           "to_target_policy", "Evaluation", "evaluate"]

#: Slack of "this move reduces the horizontal distance to the target" in
#: :func:`to_target_policy` [m]: a move must gain more than rounding to count.
_GAIN_TOL = 1e-9


# --------------------------------------------------------------------------- greedy action
def masked_argmax(q, mask):
    """Index of the largest ``q`` among the available actions (``mask`` true), per row.

    Unavailable actions are never returned.  Ties go to the lowest index.  A NaN among the
    available values counts as the maximum (as in :func:`numpy.argmax`); if every available
    value is ``-inf`` the first available action is returned.

    Parameters
    ----------
    q : array_like, shape (A,) or (B, A)
    mask : array_like of bool or of 0/1 integers (PettingZoo's int8 masks), same shape
        At least one available action per row (``ValueError`` otherwise).

    Returns
    -------
    int or ndarray of int, shape (B,)

    Examples
    --------
    >>> masked_argmax([3.0, 1.0, 2.0], [False, True, True])
    2
    >>> masked_argmax([[1.0, 1.0], [0.0, 5.0]], [[1, 1], [1, 0]]).tolist()
    [0, 0]
    """
    qa = np.asarray(q, dtype=float)
    ma = np.asarray(mask)
    if ma.dtype != np.bool_:
        if ma.dtype.kind not in "iu":
            raise TypeError(f"mask must be boolean or 0/1 integers, got dtype {ma.dtype}")
        if not np.isin(ma, (0, 1)).all():
            raise ValueError(f"mask must hold only 0 and 1, got values {np.unique(ma)[:5]!r}")
        ma = ma.astype(bool)
    if qa.shape != ma.shape or qa.ndim not in (1, 2) or qa.shape[-1] == 0:
        raise ValueError(f"q and mask must have the same shape (A,) or (B, A), got "
                         f"{qa.shape} and {ma.shape}")
    empty = ~ma.any(axis=-1)
    if np.any(empty):
        rows = np.flatnonzero(np.atleast_1d(empty)).tolist()
        raise ValueError(f"mask has no available action in row(s) {rows[:10]}")
    out = masked_argmax_rows(np.atleast_2d(qa), np.atleast_2d(ma))
    return int(out[0]) if qa.ndim == 1 else out


def masked_argmax_rows(q, mask):
    """Kernel of :func:`masked_argmax` (validated inputs, no checks): the greedy action of
    every row of the 2-D arrays ``q`` and ``mask`` (bool or 0/1), each row with an available
    action; ties to the lowest index.  What the learners' greedy and epsilon-greedy actions
    run on their own, already validated, arrays.

    Examples
    --------
    >>> masked_argmax_rows(np.array([[3.0, 1.0, 2.0]]), np.array([[False, True, True]]))
    array([2])
    """
    best = np.where(mask, q, -np.inf).argmax(axis=1)
    ok = mask[np.arange(len(best)), best].astype(bool)
    if not ok.all():                               # every available value was -inf
        best[~ok] = np.asarray(mask[~ok], bool).argmax(axis=1)
    return best


# --------------------------------------------------------------------------- policy objects
class Policy(ABC):
    """A deterministic policy as an object: :meth:`act` (also ``policy(obs, infos)``) and
    the arrays it depends on (:meth:`state_arrays`, :meth:`restore`).

    Subclasses implement :meth:`act` and :meth:`state_arrays`; :meth:`restore` copies
    arrays of the same names, shapes and dtypes into them (``ValueError`` otherwise), so a
    policy saved with :func:`u2dmarkov.util.checkpoint.atomic_savez` comes back bit for bit.
    """

    @abstractmethod
    def act(self, obs, infos) -> dict:
        """``{agent: action}`` for every agent in ``obs`` (the masks in ``infos``)."""

    def __call__(self, obs, infos) -> dict:
        return self.act(obs, infos)

    @abstractmethod
    def state_arrays(self) -> dict:
        """``{name: ndarray}``: the arrays :meth:`act` reads (views, not copies)."""

    def restore(self, arrays) -> None:
        """Copy ``arrays`` (as returned by :meth:`state_arrays`) into this policy."""
        own = self.state_arrays()
        if set(arrays) != set(own):
            raise ValueError(f"policy arrays must be {sorted(own)}, got {sorted(arrays)}")
        for k, dst in own.items():
            src = np.asarray(arrays[k])
            if src.shape != dst.shape or src.dtype != dst.dtype:
                raise ValueError(f"policy array {k!r} must have shape {dst.shape} and dtype "
                                 f"{dst.dtype}, got {src.shape} {src.dtype}")
        for k, dst in own.items():
            np.copyto(dst, arrays[k])


class OpenLoopPolicy(Policy):
    """A fixed move sequence: at cycle ``c`` every agent plays ``actions[c, its column]``
    (``infos[agent]["cycle"]``), e.g. an exact optimum's moves from the start positions.

    Examples
    --------
    >>> pol = OpenLoopPolicy(["uav_0"], [[13], [22]])
    >>> pol({"uav_0": None}, {"uav_0": {"cycle": 1}})
    {'uav_0': 22}
    """

    def __init__(self, agent_names, actions):
        self.agent_names = tuple(agent_names)
        acts = np.array(actions, dtype=np.int64)
        if acts.ndim != 2 or acts.shape[1] != len(self.agent_names) or acts.shape[0] < 1:
            raise ValueError(f"actions must have shape (C, {len(self.agent_names)}), got "
                             f"{acts.shape}")
        self.actions = acts
        self._column = {a: k for k, a in enumerate(self.agent_names)}

    def act(self, obs, infos) -> dict:
        return {a: int(self.actions[infos[a]["cycle"], self._column[a]]) for a in obs}

    def state_arrays(self) -> dict:
        return {"actions": self.actions}


# --------------------------------------------------------------------------- fixed policies
def hover_policy(env) -> Callable:
    """The policy that always hovers (the zero move, ``HOVER``) over the device.

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> from u2dmarkov.game.env import LatticeEnv
    >>> env = LatticeEnv.random(Params(n_uavs=2), seed=0, max_cycles=2)
    >>> obs, infos = env.reset()
    >>> hover_policy(env)(obs, infos)
    {'uav_0': 13, 'uav_1': 13}
    """
    as_lattice_env(env)

    def policy(obs, infos):
        return {a: HOVER for a in obs}
    return policy


def to_target_policy(env) -> Callable:
    """Fly straight to the target at fixed altitude, then hover.

    Among the available moves with ``dz = 0`` the one whose destination is horizontally
    closest to the UAV's target is taken if it reduces that distance by more than
    ``_GAIN_TOL``; otherwise the UAV hovers.  The distance decreases strictly until the UAV
    hovers for good (over the lattice point nearest its target that it can reach).

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> from u2dmarkov.game.env import LatticeEnv
    >>> env = LatticeEnv.from_positions([[0, 0, 0]], [[100, 0, 0]], Params(n_uavs=1))
    >>> obs, infos = env.reset()
    >>> a = to_target_policy(env)(obs, infos)["uav_0"]
    >>> ACTIONS[a].tolist()
    [1, 0, 0]
    """
    as_lattice_env(env)
    flat = np.flatnonzero(ACTIONS[:, 2] == 0)
    moves = ACTIONS[flat, :2] * env.params.delta
    targets = env.topology.targets[:, :2]
    index = {a: i for i, a in enumerate(env.possible_agents)}

    def policy(obs, infos):
        out = {}
        for a in obs:
            i = index[a]
            pos = np.asarray(infos[a]["position"])[:2]
            mask = np.asarray(infos[a]["action_mask"])[flat]
            d = np.hypot(*(pos + moves - targets[i]).T)
            d = np.where(mask, d, np.inf)
            best = int(np.argmin(d))
            here = float(np.hypot(*(pos - targets[i])))
            out[a] = int(flat[best]) if d[best] < here - _GAIN_TOL else HOVER
        return out
    return policy


# --------------------------------------------------------------------------- evaluation
@dataclass(frozen=True)
class Evaluation:
    """One evaluation episode (:func:`evaluate`).

    Attributes
    ----------
    total_utility : float
        ``sum_i utilities[i]``.
    utilities : ndarray, shape (N,)
        Discounted return ``sum_c rho^c r_i^(c)`` of each UAV.
    rewards : ndarray, shape (C, N)
    actions : ndarray of int, shape (C, N)
    trajectory : ndarray, shape (C + 1, N, 3)
        Positions at the start of each cycle and at the end [m].
    """

    total_utility: float
    utilities: np.ndarray
    rewards: np.ndarray
    actions: np.ndarray
    trajectory: np.ndarray


def evaluate(env, policy, *, seed=None) -> Evaluation:
    """Play one episode of ``env`` from the start positions with ``policy``.

    The **total utility** is the sum over UAVs of the discounted return of the episode,

    .. math:: U = \\sum_{i=1}^{N} \\sum_{c=0}^{C-1} \\rho^{c} r_i^{(c)},

    ``C = env.max_cycles``, ``rho = env.params.discount`` (paper Section V-B, truncated to
    the episode).  For a learner pass its greedy policy.

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> from u2dmarkov.game.env import LatticeEnv
    >>> env = LatticeEnv.random(Params(n_uavs=2, n_subchannels=1), seed=0, max_cycles=3)
    >>> ev = evaluate(env, hover_policy(env))
    >>> ev.rewards.shape, bool(np.isclose(ev.total_utility, ev.utilities.sum()))
    ((3, 2), True)
    """
    as_lattice_env(env)
    if not callable(policy):
        raise ValueError(f"policy must be callable policy(obs, infos) -> dict, got {policy!r}")
    obs, infos = env.reset(seed=seed)
    names = env.possible_agents
    traj, acts, rews = [env.positions()], [], []
    while env.agents:
        actions = policy(obs, infos)
        obs, rewards, _, _, infos = env.step(actions)
        acts.append([actions[a] for a in names])
        rews.append([rewards[a] for a in names])
        traj.append(env.positions())
    r = np.array(rews, dtype=float).reshape(-1, len(names))
    u = np.asarray(utility(r.T, env.params.discount), dtype=float).reshape(len(names))
    return Evaluation(float(u.sum()), u, r, np.array(acts, dtype=np.int64).reshape(r.shape),
                      np.array(traj))
