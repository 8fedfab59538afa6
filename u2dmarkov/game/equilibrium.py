"""Exact multi-UAV references built on the single-UAV optimum (:mod:`u2dmarkov.game.optimum`):
exploitability, iterated best response with cycle detection, and the cooperative lower
and upper references for the team's total utility (docs/references.md).

All of them are over the ``C`` cycles of an episode (``C = env.max_cycles`` unless a given
trajectory says otherwise) from the start positions, in *open-loop* joint trajectories:
the dynamics are deterministic, so a joint policy is judged by the joint trajectory it
produces (``policies.evaluate(env, policy).trajectory``).

* :func:`exploitability`: the sum over UAVs of the exact best-response gain against the
  others' fixed trajectories (0 exactly at an equilibrium of the game in ``C``-cycle
  trajectories).
* :func:`iterated_best_response`: UAVs in turn switch to an exact best response, until a
  round changes nothing (an equilibrium) or a joint trajectory recurs (a cycle of best
  responses, reported with its period and start).
* :func:`cooperative_ascent`: the same with each UAV maximising the *team total*: a joint
  trajectory no single UAV can improve, whose total is a lower bound on the cooperative
  optimum.
* :func:`cooperative_upper_bound`: a proven upper bound on the cooperative optimum, the
  Lagrangian dual of a relaxation of the subchannel constraint (at most ``K`` UAVs served
  per frame); it is never above the sum of each UAV's optimum alone nor above the service
  bound ``K T_t sum_c rho^c``, both of which are special multipliers.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from ..markov.cycle import utility
from .env import as_lattice_env
from .lattice import N_ACTIONS
from .optimum import (_backward, _focal_table, _move_arrays, _reachable, _rollout,
                      _team_state)
from .policies import Evaluation
from ..util.checks import as_int, as_real, frozen
from ..util.jit import JIT_OPTIONS
from ..util.portable import int_power

__all__ = ["RESPONSE_TOL", "DUAL_ITERATIONS", "Exploitability", "exploitability",
           "ResponseDynamics", "IBRResult", "iterated_best_response", "cooperative_ascent",
           "CooperativeBound", "cooperative_upper_bound"]

#: Rounding tolerance of the references [utility].  A table entry equals the chain's reward
#: to ~1e-15 (tested to 1e-13), so a discounted sum over ``C`` cycles is exact to
#: ``C * 1e-13`` at worst; 1e-10 is far above that for any episode length used (C <= 1000)
#: and far below any utility difference a figure reads.  A best response replaces a
#: trajectory only if it gains more than this; a gain of an exploitability is never below
#: ``-RESPONSE_TOL`` (else an internal error).
RESPONSE_TOL = 1e-10
#: Multiplier updates of :func:`cooperative_upper_bound` (every one gives a valid bound;
#: more only tighten it).
DUAL_ITERATIONS = 40


# --------------------------------------------------------------------------- trajectories
def _joint_indices(env, trajectory, name="trajectory"):
    """``(positions (L + 1, N, 3), lattice indices (L + 1, N))`` of a joint trajectory (an
    array or an :class:`~u2dmarkov.game.policies.Evaluation`), consecutive rows one available
    move apart, ``L >= 1``."""
    if isinstance(trajectory, Evaluation):
        trajectory = trajectory.trajectory
    tr = np.array(trajectory, dtype=float)
    n = env.n_uavs
    if tr.ndim != 3 or tr.shape[1:] != (n, 3) or tr.shape[0] < 2:
        raise ValueError(f"{name} must have shape (C + 1, {n}, 3) with C >= 1 (positions of "
                         f"every UAV at each cycle start), got {tr.shape}")
    idx = np.stack([env.indices_of(x, f"{name}[{c}]") for c, x in enumerate(tr)])
    for c in range(len(idx) - 1):
        env.actions_between(idx[c], idx[c + 1], f"{name}[{c + 1}]")
    return tr, idx


def _points(env, idx):
    """Positions ``(L + 1, N, 3)`` of lattice indices ``(L + 1, N)``."""
    return np.stack([env.lattice(j).points[idx[:, j]] for j in range(env.n_uavs)], axis=1)


def _utilities(env, idx):
    """Each UAV's discounted return ``(N,)`` over the joint trajectory ``idx`` (the env's
    chain, cached)."""
    r = env.trajectory_rewards(_points(env, idx))
    return np.asarray(utility(r.T, env.params.discount), dtype=float).reshape(env.n_uavs)


class _Responder:
    """Exact responses of single UAVs to the others' current trajectories.

    Holds the joint trajectory (lattice indices ``(C + 1, N)``) and every UAV's per-move
    quantities in every cycle (:class:`u2dmarkov.game.optimum._Team`), gathered once and updated
    column by column when a UAV changes; the reward tables of a response are built from
    them and cached by the others' joint move within the response.
    """

    def __init__(self, env, idx):
        self.env = env
        self.idx = np.array(idx, dtype=np.int64)
        self.teams = [_team_state(env, self.idx[c], self.idx[c + 1])
                      for c in range(len(self.idx) - 1)]
        self.rows = [_reachable(lat, self.n_cycles) for lat in env.lattices]

    @property
    def n_cycles(self):
        return len(self.idx) - 1

    def respond(self, i, beta):
        """UAV ``i``'s best ``C``-cycle trajectory for the objective
        ``r_i + beta sum_{j != i} r_j``: ``(path, value, current)`` with the optimal lattice
        path ``(C + 1,)``, its value and that of UAV ``i``'s current path, both from the
        same tables (over the points reachable in each cycle only)."""
        env, idx, rows = self.env, self.idx, self.rows[i]
        lat = env.lattice(i)
        nxt = lat.next_index
        rho = env.params.discount
        own = idx[:, i]
        own_act = np.argmax(nxt[own[:-1]] == own[1:, None], axis=1)
        current = np.zeros(self.n_cycles)
        cache = {}

        def table(c):
            # cached by the others' joint move; built at the first (the latest, widest)
            # cycle that needs it and cut down to the fewer points reachable earlier
            key = np.delete(idx[c:c + 2], i, axis=1).tobytes()
            if key not in cache:
                cache[key] = (rows[c], _focal_table(env, i, self.teams[c], beta, rows[c]))
            at, tab = cache[key]
            if at.size != rows[c].size:
                tab = tab[np.searchsorted(at, rows[c])]
            current[c] = tab[np.searchsorted(rows[c], own[c]), own_act[c]]
            return tab

        v, policy = _backward(self.n_cycles, table, nxt, rho, rows=rows)
        path, _ = _rollout(policy, nxt, lat.start_index, self.n_cycles)
        return path, float(v[lat.start_index]), float(utility(current, rho))

    def replace(self, i, path):
        """UAV ``i`` now follows ``path``; its columns of the cycle states are re-gathered."""
        self.idx[:, i] = path
        self.teams = [_team_state(self.env, self.idx[c], self.idx[c + 1], [i], t)
                      for c, t in enumerate(self.teams)]


# --------------------------------------------------------------------------- exploitability
@dataclass(frozen=True)
class Exploitability:
    """Result of :func:`exploitability`.  Arrays are read-only.

    Attributes
    ----------
    exploitability : float
        ``sum_i gains[i]`` [utility].
    gains : ndarray, shape (N,)
        ``best_response_utilities - utilities``, each >= 0.
    utilities : ndarray, shape (N,)
        Each UAV's discounted return under the given joint trajectory.
    best_response_utilities : ndarray, shape (N,)
        Each UAV's exact best ``C``-cycle return with the others' trajectories fixed.
    best_response_trajectories : ndarray, shape (N, C + 1, 3)
        A best response of each UAV [m] (its own trajectory where that is one).
    total_utility : float
        ``sum_i utilities[i]``.
    """

    exploitability: float
    gains: np.ndarray
    utilities: np.ndarray
    best_response_utilities: np.ndarray
    best_response_trajectories: np.ndarray
    total_utility: float

    def __post_init__(self):
        for name in ("gains", "utilities", "best_response_utilities",
                     "best_response_trajectories"):
            object.__setattr__(self, name, frozen(getattr(self, name)))


def exploitability(env, trajectory) -> Exploitability:
    r"""Exploitability of a joint policy: the sum over UAVs of what each gains by its exact
    best response to the others' fixed trajectories.

    .. math::
        \mathcal{E} = \sum_{i=1}^{N} \Bigl(\max_{\mathcal{T}_i} U_i(\mathcal{T}_i,
        \mathcal{T}_{-i}) - U_i(\mathcal{T})\Bigr) \ge 0,
        \qquad U_i = \sum_{c=0}^{C-1} \rho^c r_i^{(c)},

    the maximum over UAV ``i``'s ``C``-cycle trajectories from its start (exactly
    ``solve_uav(env, i, others=trajectory, horizon=C).utility``).  ``E = 0`` iff the joint
    trajectory is an equilibrium of the game in ``C``-cycle trajectories.

    Each best response is a backward induction over ``C`` reward tables
    (:func:`u2dmarkov.game.optimum.reward_table`: one compiled pass over the UAV's moves from the
    env's cached per-move tables, nothing copied); the others' per-move quantities are
    gathered once for all ``N`` responses.  A best response's utility is then recomputed by
    the env's chain on the deviated joint trajectory, so each gain is that of a concrete
    deviation; where it is not positive (equal up to rounding) the UAV's own trajectory is
    reported as its best response and the gain is 0.

    Parameters
    ----------
    env : LatticeEnv
        Its move tables are filled for every UAV (``env.precompute()``, ~0.4 s a UAV at the
        paper's sizes, once per env).
    trajectory : array_like, shape (C + 1, N, 3), or Evaluation
        The joint trajectory [m] of lattice points, consecutive rows one available move
        apart (``policies.evaluate(env, policy).trajectory`` or the evaluation itself);
        ``C >= 1`` cycles.

    Returns
    -------
    Exploitability

    Raises
    ------
    ValueError
        For a trajectory of the wrong shape, off the lattices or with an unavailable move.

    References
    ----------
    Paper problem (15) (each UAV maximises its own utility); docs/references.md,
    "Exploitability".

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> from u2dmarkov.game.env import LatticeEnv
    >>> from u2dmarkov.game.policies import evaluate, hover_policy
    >>> env = LatticeEnv.random(Params(n_uavs=2, n_subchannels=1, cell_radius=60.0), seed=1,
    ...                         max_cycles=4)
    >>> ex = exploitability(env, evaluate(env, hover_policy(env)))
    >>> bool(ex.exploitability >= 0), ex.gains.shape
    (True, (2,))
    """
    as_lattice_env(env)
    _, idx = _joint_indices(env, trajectory)
    env.precompute()
    resp = _Responder(env, idx)
    u = _utilities(env, idx)
    best = u.copy()
    paths = idx.T.copy()
    for i in range(env.n_uavs):
        path, value, _ = resp.respond(i, 0.0)
        if np.array_equal(path, idx[:, i]):
            continue
        dev = idx.copy()
        dev[:, i] = path
        u_dev = _utilities(env, dev)[i]
        if abs(u_dev - value) > RESPONSE_TOL or u_dev < u[i] - RESPONSE_TOL:
            raise FloatingPointError(f"internal error: UAV {i}'s best response is worth "
                                     f"{value!r} by its tables but {u_dev!r} by the chain "
                                     f"(its own trajectory: {u[i]!r})")
        if u_dev > u[i]:
            best[i], paths[i] = u_dev, path
    gains = best - u
    trajs = np.stack([env.lattice(i).points[paths[i]] for i in range(env.n_uavs)])
    return Exploitability(float(gains.sum()), gains, u, best, trajs, float(u.sum()))


# --------------------------------------------------------------------------- dynamics
@dataclass(frozen=True)
class ResponseDynamics:
    """Result of :func:`iterated_best_response` and :func:`cooperative_ascent`.

    Attributes
    ----------
    team_trajectory : ndarray, shape (C + 1, N, 3)
        The final joint trajectory [m].
    utilities : ndarray, shape (N,)
        Each UAV's discounted return over the ``C`` cycles of the final trajectories.
    total_utility : float
    rounds : int
        Rounds played (a round = every UAV responds once, in index order).
    converged : bool
        True if the last round changed no UAV's trajectory: no UAV can gain more than
        ``RESPONSE_TOL`` by changing its own trajectory (for its own utility: an
        equilibrium of the game in ``C``-cycle trajectories; for the team total: a
        coordinate-wise optimum).
    history : list of float
        Total utility after each round.
    objective : str
        ``"own"`` (iterated best response) or ``"team"`` (cooperative ascent).
    cycle_start, cycle_period : int or None
        If the joint trajectory after round ``r`` equals the one after an earlier round
        ``cycle_start`` (0 = the initial trajectories) and the rounds between changed it,
        the responses cycle with period ``cycle_period = r - cycle_start`` rounds (the
        response of a round is a deterministic function of the joint trajectory, so the
        cycle repeats for ever); the dynamics stop there.  ``None`` otherwise.
    trajectories : ndarray, shape (rounds + 1, C + 1, N, 3)
        The joint trajectory initially and after each round.
    switches : int
        Trajectories replaced in all.
    """

    team_trajectory: np.ndarray
    utilities: np.ndarray
    total_utility: float
    rounds: int
    converged: bool
    history: list = field(default_factory=list)
    objective: str = "own"
    cycle_start: int | None = None
    cycle_period: int | None = None
    trajectories: np.ndarray | None = None
    switches: int = 0


#: The name of :class:`ResponseDynamics` for iterated best response (kept from v0.1.0).
IBRResult = ResponseDynamics


def _initial(env, init):
    c_len = env.max_cycles
    if isinstance(init, str):
        if init != "hover":
            raise ValueError(f"init must be 'hover', a trajectory or an Evaluation, got "
                             f"{init!r}")
        return np.repeat(env.topology.starts[None], c_len + 1, axis=0)
    tr = init.trajectory if isinstance(init, Evaluation) else init
    tr = np.array(tr, dtype=float)
    if tr.shape != (c_len + 1, env.n_uavs, 3):
        raise ValueError(f"init must have shape ({c_len + 1}, {env.n_uavs}, 3) (C = "
                         f"env.max_cycles = {c_len}), got {tr.shape}")
    return tr


def _dynamics(env, init, max_rounds, beta, objective):
    """Rounds of single-UAV responses (``beta`` 0: own utility, 1: team total) with the
    improvement rule and cycle detection; see :class:`ResponseDynamics`."""
    as_lattice_env(env)
    max_rounds = as_int(max_rounds, "max_rounds", 1)
    _, idx = _joint_indices(env, _initial(env, init), "init")
    env.precompute()
    resp = _Responder(env, idx)
    seen = {resp.idx.tobytes(): 0}
    states, history = [resp.idx.copy()], []
    converged, start, period, switches, rounds = False, None, None, 0, 0
    for rounds in range(1, max_rounds + 1):
        changed = False
        for i in range(env.n_uavs):
            path, value, current = resp.respond(i, beta)
            if value > current + RESPONSE_TOL:
                resp.replace(i, path)
                changed = True
                switches += 1
        states.append(resp.idx.copy())
        history.append(float(_utilities(env, resp.idx).sum()))
        if not changed:
            converged = True
            break
        key = resp.idx.tobytes()
        if key in seen:
            start, period = seen[key], rounds - seen[key]
            break
        seen[key] = rounds
    u = _utilities(env, resp.idx)
    trajs = np.stack([_points(env, s) for s in states])
    trajs.setflags(write=False)
    return ResponseDynamics(_points(env, resp.idx), u, float(u.sum()), rounds, converged,
                            history, objective, start, period, trajs, switches)


def iterated_best_response(env, *, max_rounds=10, init="hover") -> ResponseDynamics:
    """Iterated best response: each UAV in turn takes its exact ``C``-cycle best response
    to the others' current trajectories, until a round changes nothing, a joint trajectory
    recurs (a cycle of best responses) or ``max_rounds`` rounds are played.

    A UAV switches only if its best response gains more than ``RESPONSE_TOL`` over its
    current trajectory (so equally good alternatives never make the dynamics wander), so
    a converged result is an equilibrium of the game in ``C``-cycle trajectories:
    :func:`exploitability` at most ``N * RESPONSE_TOL``.

    Parameters
    ----------
    env : LatticeEnv
    max_rounds : int
    init : "hover", array (C + 1, N, 3) or Evaluation
        Initial trajectories (default: everyone hovers).

    Returns
    -------
    ResponseDynamics
        ``objective = "own"``; ``cycle_start``/``cycle_period`` set if the responses cycle.

    Notes
    -----
    Cost: filling every UAV's move tables once (``env.precompute()``: ~0.4 s a UAV at the
    paper's sizes), then per response ``C`` reward tables (a few milliseconds each) and a
    compiled backward induction.

    References
    ----------
    Paper problem (15); docs/references.md, "Iterated best response".

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> from u2dmarkov.game.env import LatticeEnv
    >>> env = LatticeEnv.random(Params(n_uavs=2, n_subchannels=1, cell_radius=60.0), seed=1,
    ...                         max_cycles=4)
    >>> res = iterated_best_response(env)
    >>> res.converged, res.cycle_period, bool(exploitability(env, res.team_trajectory)
    ...                                      .exploitability <= 2 * RESPONSE_TOL)
    (True, None, True)
    """
    return _dynamics(env, init, max_rounds, 0.0, "own")


def cooperative_ascent(env, *, max_rounds=20, init="hover") -> ResponseDynamics:
    r"""Coordinate ascent on the team total: each UAV in turn takes the ``C``-cycle trajectory
    that maximises the sum of *all* UAVs' utilities with the others' trajectories fixed,
    until no UAV improves it.

    .. math::
        \mathcal{T}_i \leftarrow \arg\max_{\mathcal{T}_i} \sum_{j=1}^N
        U_j(\mathcal{T}_i, \mathcal{T}_{-i})

    Exact per UAV: with the others fixed the team reward of a cycle depends only on UAV
    ``i``'s move (:func:`u2dmarkov.game.optimum.team_reward_table`), so a backward induction over
    its lattice finds the maximum.  A UAV switches only if the total gains more than
    ``RESPONSE_TOL``, so the total rises strictly with every switch, no joint trajectory can
    recur, and the ascent ends after finitely many rounds at a joint trajectory no single
    UAV can improve (``converged``), unless ``max_rounds`` stops it first.  Its total is
    the utility of a feasible joint trajectory, hence a **lower bound** on the cooperative
    optimum ``max over joint trajectories of sum_i U_i``.

    Parameters
    ----------
    env : LatticeEnv
    max_rounds : int
    init : "hover", array (C + 1, N, 3) or Evaluation
        The starting joint trajectory (e.g. a learned policy's evaluation: the ascent never
        ends below its total).

    Returns
    -------
    ResponseDynamics
        ``objective = "team"``.

    References
    ----------
    docs/references.md, "Cooperative lower bound".

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> from u2dmarkov.game.env import LatticeEnv
    >>> env = LatticeEnv.random(Params(n_uavs=2, n_subchannels=1, cell_radius=60.0), seed=1,
    ...                         max_cycles=4)
    >>> res = cooperative_ascent(env)
    >>> res.converged, bool(res.total_utility >= res.history[0] - RESPONSE_TOL)
    (True, True)
    """
    return _dynamics(env, init, max_rounds, 1.0, "team")


# --------------------------------------------------------------------------- upper bound
@dataclass(frozen=True)
class CooperativeBound:
    """Result of :func:`cooperative_upper_bound`.  Arrays are read-only.

    Attributes
    ----------
    upper_bound : float
        The best (smallest) bound found: ``>= max over joint trajectories of sum_i U_i``.
    alone_bound : float
        The sum over UAVs of each UAV's ``C``-cycle optimum alone (no competitors; the
        multipliers 0).
    service_bound : float
        ``K T_t sum_{c<C} rho^c`` (all multipliers 1).
    multipliers : ndarray, shape (C, T_t)
        The multipliers ``mu`` of ``upper_bound``.
    history : ndarray
        The bound at each multiplier tried, in order (the first is ``alone_bound``).
    usage : ndarray, shape (C, T_t)
        At ``multipliers``: the relaxed number of UAVs served per frame, ``sum_j y_j``, of
        the maximising trajectories (``<= K`` everywhere would make them feasible for the
        relaxation).
    """

    upper_bound: float
    alone_bound: float
    service_bound: float
    multipliers: np.ndarray
    history: np.ndarray
    usage: np.ndarray

    def __post_init__(self):
        for name in ("multipliers", "history", "usage"):
            object.__setattr__(self, name, frozen(getattr(self, name)))


@njit(**JIT_OPTIONS)
def _dual_table(pu, pc, ssp, nxt, rows, mu):
    """``(rows.size, 27)`` table ``g(m; mu)`` of the relaxed per-UAV problem over the moves
    ``m`` from the points ``rows``: ``max sum_t (p_ss P_t - mu_t) y_t`` over
    ``0 <= y_t <= 1 - sum_{s<t} P_s y_s``, by the backward recursion
    ``v_t = v_{t+1} + max(0, P_t (p_ss - v_{t+1}) - mu_t)``; ``-inf`` where unavailable."""
    t_t = pu.shape[1]
    out = np.empty((rows.size, N_ACTIONS))
    for r in range(rows.size):
        for a in range(N_ACTIONS):
            q = rows[r] * N_ACTIONS + a
            if nxt[q] < 0:
                out[r, a] = -np.inf
                continue
            v = 0.0
            for t in range(t_t - 1, -1, -1):
                p = pu[q, t] + pc[q, t]
                d = p * (ssp[q] - v) - mu[t]
                if d > 0.0:
                    v += d
            out[r, a] = v
    return out


def _dual_usage(pf, ssp, mu):
    """The maximiser ``y`` ``(T_t,)`` of the relaxed per-UAV problem of one move (success
    probabilities ``pf`` ``(T_t,)``, sensing ``ssp``) at multipliers ``mu`` ``(T_t,)``."""
    t_t = len(pf)
    take = np.zeros(t_t, dtype=bool)
    v = 0.0
    for t in range(t_t - 1, -1, -1):
        d = pf[t] * (ssp - v) - mu[t]
        take[t] = d > 0.0
        v += max(d, 0.0)
    y, rest = np.zeros(t_t), 1.0
    for t in range(t_t):
        if take[t]:
            y[t] = rest
            rest *= 1.0 - pf[t]
    return y


def _dual_value(env, moves, mu, rho, weights):
    """``(D(mu), usage (C, T_t))``: the dual bound at multipliers ``mu`` ``(C, T_t)`` and
    the relaxed slots used by the maximising trajectories."""
    c_len, t_t = mu.shape
    k = env.params.n_subchannels
    total = k * float((weights * mu.sum(axis=1)).sum())      # no BLAS: the same bits anywhere
    usage = np.zeros((c_len, t_t))
    for j, (pu, pc, ssp, nxt_flat, rows) in enumerate(moves):
        lat = env.lattice(j)

        def table(c):
            return _dual_table(pu, pc, ssp, nxt_flat, rows[c], mu[c])

        v, policy = _backward(c_len, table, lat.next_index, rho, rows=rows)
        total += float(v[lat.start_index])
        path, acts = _rollout(policy, lat.next_index, lat.start_index, c_len)
        q = path[:-1] * lat.next_index.shape[1] + acts
        pf = pu[q] + pc[q]
        for c in range(c_len):
            usage[c] += _dual_usage(pf[c], ssp[q[c]], mu[c])
    return total, usage


def cooperative_upper_bound(env, *, horizon=None, lower=None,
                            iterations=DUAL_ITERATIONS) -> CooperativeBound:
    r"""A proven upper bound on the cooperative optimum, the largest total utility of any
    joint trajectory over ``C`` cycles.

    In a cycle, let ``y_{j,t}`` be the probability that UAV ``j`` is pending and served in
    frame ``t`` and ``P_{j,t}`` its success probability if served.  Then UAV ``j``'s reward
    is ``p_ss,j sum_t P_{j,t} y_{j,t}``, and whatever the allocation,
    ``sum_j y_{j,t} <= K`` (at most ``K`` served) and
    ``y_{j,t} <= 1 - sum_{s<t} P_{j,s} y_{j,s}`` (served only while pending).  Pricing the
    first constraint with multipliers ``mu_{c,t} >= 0`` decouples the UAVs:

    .. math::
        \max_{\mathcal{T}} \sum_j U_j \le D(\mu) = \sum_{c<C} \rho^c K \sum_t \mu_{c,t}
        + \sum_j \max_{\mathcal{T}_j} \sum_{c<C} \rho^c g_j(m_j^{(c)}; \mu_c),

    ``g_j(m; mu) = max_y sum_t (p_ss,j P_{j,t} - mu_t) y_t`` over the second constraint
    alone (a closed-form backward recursion per move), each maximum over UAV ``j``'s own
    trajectories a backward induction.  Every ``mu`` gives a valid bound; ``mu = 0`` is
    the sum of each UAV's optimum alone (competition never helps) and ``mu = 1`` the
    service bound ``K T_t sum_c rho^c``; the multipliers are then improved by projected
    subgradient steps (Polyak's step towards ``lower``, halved when no progress is made)
    and the smallest bound is returned.  Derivation: docs/references.md, "Cooperative upper
    bound".

    Parameters
    ----------
    env : LatticeEnv
        Its move tables are filled for every UAV.
    horizon : int, optional
        ``C``, default ``env.max_cycles``.
    lower : float, optional
        A known lower bound on the optimum (e.g. :func:`cooperative_ascent`'s total), the
        target of the step sizes; default the total of everyone hovering.
    iterations : int
        Multiplier updates after ``mu = 0`` (``DUAL_ITERATIONS`` = 40); 0 returns
        ``min(alone_bound, service_bound)``.

    Returns
    -------
    CooperativeBound

    References
    ----------
    Paper eq. (8) (at most ``K`` served per frame), Table II; docs/references.md.

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> from u2dmarkov.game.env import LatticeEnv
    >>> env = LatticeEnv.random(Params(n_uavs=2, n_subchannels=1, cell_radius=60.0), seed=1,
    ...                         max_cycles=4)
    >>> ub = cooperative_upper_bound(env)
    >>> low = cooperative_ascent(env).total_utility
    >>> bool(low <= ub.upper_bound <= min(ub.alone_bound, ub.service_bound))
    True
    """
    as_lattice_env(env)
    c_len = env.max_cycles if horizon is None else as_int(horizon, "horizon", 1)
    iterations = as_int(iterations, "iterations", 0)
    p = env.params
    weights = int_power(p.discount, np.arange(c_len))
    env.precompute()
    if lower is None:
        hover = np.repeat(env.topology.starts[None], c_len + 1, axis=0)
        lower = env.total_utility(hover)
    lower = as_real(lower, "lower")
    moves = [(pu, pc, ssp, nxt, _reachable(env.lattice(j), c_len)) for j, (pu, pc, _, ssp, nxt)
             in enumerate(_move_arrays(env, j) for j in range(env.n_uavs))]
    service = p.n_subchannels * p.t_trans * float(weights.sum())
    return _dual_descent(env, moves, weights, lower, service, iterations)


def _dual_descent(env, moves, weights, lower, service, iterations):
    """:func:`cooperative_upper_bound`'s multiplier search: ``D(0)`` (the alone bound), the
    service bound, then up to ``iterations`` projected subgradient steps (Polyak's step
    towards ``lower``; after 3 steps without progress, back to the best ``mu`` with half
    the step), keeping the smallest bound."""
    p = env.params
    rho, k, t_t = p.discount, p.n_subchannels, p.t_trans
    c_len = weights.size
    mu = np.zeros((c_len, t_t))
    value, usage = _dual_value(env, moves, mu, rho, weights)
    alone = value
    best, best_mu, best_usage = value, mu, usage
    if service < best:
        best, best_mu, best_usage = service, np.ones((c_len, t_t)), np.zeros((c_len, t_t))
    history, theta, stall = [value], 1.0, 0
    for _ in range(iterations):
        h = k - usage                               # subgradient / rho^c
        norm = float((weights * (h * h).sum(axis=1)).sum())
        if norm == 0.0 or value - lower <= RESPONSE_TOL:
            break
        step = theta * (value - lower) / norm
        mu = np.clip(mu - step * h, 0.0, 1.0)
        value, usage = _dual_value(env, moves, mu, rho, weights)
        history.append(value)
        if value < best - RESPONSE_TOL:
            best, best_mu, best_usage, stall = value, mu, usage, 0
        else:
            stall += 1
            if stall >= 3:                          # back to the best, shorter steps
                theta, stall = theta / 2.0, 0
                mu, value, usage = best_mu, best, best_usage
    return CooperativeBound(float(best), float(alone), service, best_mu, np.array(history),
                            best_usage)
