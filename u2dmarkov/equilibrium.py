"""Multi-UAV references built on the exact single-UAV optimum (:mod:`u2dmarkov.optimum`):
iterated best response.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .chain import utility
from .env import as_lattice_env
from .optimum import solve_uav
from .validation import as_int

__all__ = ["IBRResult", "iterated_best_response"]


@dataclass(frozen=True)
class IBRResult:
    """Result of :func:`iterated_best_response`.

    Attributes
    ----------
    team_trajectory : ndarray, shape (C + 1, N, 3)
    utilities : ndarray, shape (N,)
        Each UAV's discounted return over the ``C`` cycles of the final trajectories.
    total_utility : float
    rounds : int
        Rounds played (a round = every UAV best-responds once, in index order).
    converged : bool
        True if the last round changed no UAV's trajectory (an equilibrium of the game in
        ``C``-cycle trajectories).
    history : list of float
        Total utility after each round.
    """

    team_trajectory: np.ndarray
    utilities: np.ndarray
    total_utility: float
    rounds: int
    converged: bool
    history: list = field(default_factory=list)


def iterated_best_response(env, *, max_rounds=10, init="hover") -> IBRResult:
    """Iterated best response: each UAV in turn takes its exact ``C``-cycle best response
    (:func:`solve_uav` with ``horizon = env.max_cycles``) to the others' current trajectories,
    until a round changes nothing or ``max_rounds`` rounds are played.

    Parameters
    ----------
    env : LatticeEnv
    max_rounds : int
    init : "hover" or array (C + 1, N, 3)
        Initial trajectories (default: everyone hovers).

    Notes
    -----
    Cost: filling every UAV's move tables once (``~N * n_points * 27 * T_t`` mode-probability
    evaluations: minutes at the paper's sizes), then per best response ``C`` vectorised
    reward tables (:func:`u2dmarkov.chain.focal_absorption`) and a backward induction.
    """
    as_lattice_env(env)
    max_rounds = as_int(max_rounds, "max_rounds", 1)
    n, c_len = env.n_uavs, env.max_cycles
    if isinstance(init, str):
        if init != "hover":
            raise ValueError(f"init must be 'hover' or a trajectory, got {init!r}")
        team = np.repeat(env.topology.starts[None], c_len + 1, axis=0)
    else:
        team = np.array(init, dtype=float)
        if team.shape != (c_len + 1, n, 3):
            raise ValueError(f"init must have shape ({c_len + 1}, {n}, 3), got {team.shape}")
        env.trajectory_rewards(team)        # validates the trajectory
    cache, history, converged, rounds = {}, [], False, 0
    for rounds in range(1, max_rounds + 1):
        changed = False
        for i in range(n):
            best = solve_uav(env, i, team, horizon=c_len, table_cache=cache)
            if not np.array_equal(best.trajectory, team[:, i]):
                team = team.copy()
                team[:, i] = best.trajectory
                changed = True
        history.append(env.total_utility(team))
        if not changed:
            converged = True
            break
    r = env.trajectory_rewards(team)
    u = np.asarray(utility(r.T, env.params.discount)).reshape(n)
    return IBRResult(team, u, float(u.sum()), rounds, converged, history)
