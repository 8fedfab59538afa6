"""Fixed policies for the lattice MDP and the greedy evaluation episode every learner is
judged by (paper Section VII; docs/decisions.md).

A *policy* is a callable ``policy(obs, infos) -> {agent: action}`` over the live agents of a
:class:`u2dmarkov.env.LatticeEnv` (``obs``/``infos`` as the env returns them; ``infos[a]``
holds ``"action_mask"``, ``"position"``, ``"index"``).  ``MultiAgentDQN.act`` with
``greedy=True`` has this shape too (``lambda o, i: team.act(o, i, greedy=True)``).

* **Total utility** of an episode: the sum over UAVs of their discounted returns
  ``U = sum_i sum_{c=0}^{C-1} rho^c r_i^(c)`` over the ``C = env.max_cycles`` cycles of a
  greedy episode from the start positions (:func:`evaluate`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .chain import utility
from .env import ACTIONS, HOVER, as_lattice_env

__all__ = ["hover_policy", "to_target_policy", "Evaluation", "evaluate"]

#: Slack of "this move reduces the horizontal distance to the target" in
#: :func:`to_target_policy` [m]: a move must gain more than rounding to count.
_GAIN_TOL = 1e-9



# --------------------------------------------------------------------------- fixed policies
def hover_policy(env) -> Callable:
    """The policy that always hovers (the zero move, ``HOVER``) over the device.

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> from u2dmarkov.env import LatticeEnv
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
    >>> from u2dmarkov.env import LatticeEnv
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
    >>> from u2dmarkov.env import LatticeEnv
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
