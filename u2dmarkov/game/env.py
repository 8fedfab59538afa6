"""The multi-UAV lattice MDP (paper Section V) as a PettingZoo parallel environment.

Each UAV ``i`` moves on its own lattice of pitch ``Delta = params.delta`` centred at its
start ``x_i^(1)`` (above its device at ``params.h_start``): :mod:`u2dmarkov.game.lattice`
(the action order, the availability rule, :class:`~u2dmarkov.game.lattice.Lattice`).  A
cycle's joint action is one available move per UAV out of the 27 moves
``{-Delta, 0, Delta}^3``.  The state is all UAVs' positions at the start
of a cycle; the reward of UAV ``i`` for a joint move is
``u2dmarkov.markov.cycle.cycle(start, end, devices, targets, params).reward[i]``, an
expected value, so the dynamics are deterministic.  (The learning code imports the chain,
never the reverse.)

API: PettingZoo's parallel API: :class:`LatticeEnv` is a ``pettingzoo.ParallelEnv``
(checked by ``pettingzoo.test.parallel_api_test``) with gymnasium spaces, and
:func:`parallel_env` its factory, as PettingZoo's own environments have::

    env = parallel_env(Params(), seed=0)     # = LatticeEnv.random(Params(), seed=0)
    obs, infos = env.reset()
    while env.agents:
        actions = {a: policy(obs[a], infos[a]["action_mask"]) for a in env.agents}
        obs, rewards, terminations, truncations, infos = env.step(actions)

``observation_space(agent)`` is a ``Box(-1, 1, (D,), float32)`` (``D = 3 N``, or
``4 N + 4`` with ``observation="local"``), ``action_space(agent)`` ``Discrete(27)`` (one
object per agent, the same at every call, so seeding a space sticks), ``state()``/
``state_space`` the joint vector ``(3 N,)``, ``unwrapped`` the env itself, ``render()`` a
text frame (``render_mode="ansi"``) or nothing, ``close()`` a no-op.  ``infos[agent]``
holds ``"action_mask"`` (``int8`` 0/1, the convention that ``Discrete.sample(mask=...)``
takes), ``"position"`` [m], ``"index"`` (the lattice index), ``"cycle"`` and
``"invalid_action"`` (whether the agent's move of the step was unavailable and replaced by
hover; always False after ``reset`` and with ``invalid_action="raise"``).  Tools for outside learners (Stable-Baselines3
through SuperSuit, MaskablePPO): :mod:`u2dmarkov.game.wrappers`.

Decisions (where the paper is silent):

* **Action order.**  Action ``a`` in ``0..26`` is the move ``ACTIONS[a] * Delta`` with
  ``ACTIONS = list(itertools.product((-1, 0, 1), repeat=3))`` over ``(dx, dy, dz)``, i.e.
  ``a = 9 (dx + 1) + 3 (dy + 1) + (dz + 1)``; ``HOVER = 13`` is the zero move
  (:mod:`u2dmarkov.game.lattice`).
* **Episode.**  An episode is ``max_cycles = C`` cycles from the start positions, then every
  agent is *truncated* (never terminated: the problem has an infinite horizon, truncation is
  a time limit and learners should bootstrap through it).  Default ``C = 30``, the horizon of
  the paper's Fig. 8; with ``rho = 0.9`` the cycles after the 30th weigh
  ``rho^30 = 4 %`` of an infinite-horizon utility, and 30 cycles of 25 m cross the cell radius.
* **Observation** (:mod:`u2dmarkov.game.observations`).  ``observation="joint"`` (the
  paper's, the default): the same float32 vector of length ``3 N`` for every agent: for
  each UAV in agent order, ``(x / R, y / R, (z - h_mid) / h_half)`` with
  ``R = cell_radius``, ``h_mid = (h_min + h_max) / 2``, ``h_half = (h_max - h_min) / 2``,
  so every entry is in ``[-1, 1]``.  ``observation="local"``: agent ``i``'s own vector of
  length ``4 N + 4``: its own position, its device and target ``(x / R, y / R)``, a one-hot
  of ``i`` and the others' positions, for a parameter-shared policy that must tell the UAVs
  apart.  ``state()`` is the joint vector in both cases.
* **Unavailable moves.**  ``invalid_action="raise"`` (the default): a move outside the
  mask is a ``ValueError``.  ``invalid_action="hover"``: it becomes hover (always
  available) and ``infos[agent]["invalid_action"]`` is True for that step, so a learner
  without masks (plain PPO) can train; its reward is the hover's.
* **Seeds and options.**  The topology is fixed at construction; ``reset(seed=...)`` never
  changes it (``options={"topology": t}`` replaces it explicitly).  Nothing in the env is
  random, so the seed is validated and recorded only.  Other ``options`` keys are ignored,
  as gymnasium and PettingZoo expect of an env that does not use them
  (``parallel_api_test`` resets with ``options={"options": 1}``).
* **Bad input.**  ``TypeError`` for a value of the wrong type (``actions`` not a dict, an
  action that is not an integer -- ``numpy`` integers are integers, ``bool`` and ``1.0`` are
  not --, ``options`` not a dict, a topology that is not a :class:`Topology`);
  ``ValueError`` for a wrong value (unknown or missing agents, an action outside ``0..26``
  or, with ``invalid_action="raise"``, outside the mask, stepping before ``reset`` or after
  the end, an unknown ``invalid_action`` or ``observation``).
* **Caching.**  A UAV's mode probabilities ``PU, PC`` at the transmission frames and its
  sensing probability ``p_ss`` depend only on its own ``(start, move)`` (its device and
  target are fixed), so they are kept in dense per-UAV tables indexed by
  ``(lattice index, action)`` (:mod:`u2dmarkov.game.tables`) and filled lazily, all misses
  of a step in one call of the per-cycle builder
  (:func:`u2dmarkov.model.link.build_cycle_state`, each distinct position once), or
  eagerly with :meth:`LatticeEnv.precompute`.  Only the inner chain runs per joint step
  (the same code as :func:`u2dmarkov.markov.cycle.cycle`, clip included), and its result
  is memoised on the joint ``(indices, actions)`` too.  The tables do not depend on ``K``
  or ``rho``.
* **Memory.**  The tables cost ``n_points * 27 * (3 T_t + 1) * 8`` bytes per UAV (9.5 MB
  at the paper's sizes); an env whose tables would exceed :data:`ENV_MAX_TABLE_BYTES`
  is refused at construction with a ``ValueError`` (fewer UAVs, a coarser ``delta`` or a
  smaller cell fit).

References
----------
Wu, Zhang, Wu, Song, Section V-A (lattice model, eq. 15), V-B (reward), Algorithm 1 (``C``);
docs/model.md, "Lattice MDP".
"""
from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from ..markov.cycle import cycle, cycle_outcome, utility
from ..model.link import MODE_METHODS, link_state
from ..model.params import as_params
from ..model.topology import Topology, make_topology, random_topology
from ..util.checks import as_choice, as_index_array, as_int, as_positions, frozen
from .lattice import ACTIONS, HOVER, N_ACTIONS, Lattice, action_of, availability_mask
from .observations import OBSERVATIONS, Observer, observation_size
from .tables import MoveTable, MoveTables

__all__ = ["DEFAULT_MAX_CYCLES", "ENV_MAX_TABLE_BYTES", "RENDER_MODES", "INVALID_ACTIONS",
           "LinkProbabilities", "LatticeEnv", "parallel_env", "agent_name", "as_lattice_env"]

#: Default episode length ``C`` [cycles] (the paper's Fig. 8 shows 30 cycles).
DEFAULT_MAX_CYCLES = 30
#: Entries of the joint-step memo before it is cleared (bounds memory to ~100 MB at N = 10).
_JOINT_MEMO_MAX = 1 << 18
#: Budget of the per-move tables of all UAVs together [bytes]; a larger env is refused.
ENV_MAX_TABLE_BYTES = 2 ** 31
#: ``render_mode`` values: ``None`` (``render()`` returns None) or ``"ansi"`` (a text frame).
RENDER_MODES = ("ansi",)
#: ``invalid_action`` values: an unavailable move raises ``ValueError`` or becomes hover.
INVALID_ACTIONS = ("raise", "hover")


def agent_name(i: int) -> str:
    """Name of UAV ``i``'s agent: ``"uav_<i>"``.

    Examples
    --------
    >>> agent_name(3)
    'uav_3'
    """
    return f"uav_{int(i)}"


@dataclass(frozen=True)
class LinkProbabilities:
    """STPs of a UAV at positions: ``p_u = P^u``, ``p_c = P^c``, ``p_ts = P_ts`` (eq. 4 and
    docs/model.md, "STPs"), and the mode probabilities given a subchannel ``mode_u = PU``,
    ``mode_c = PC`` (Proposition 1).  Arrays read-only (a NamedTuple in v0.1.0)."""

    p_u: np.ndarray
    p_c: np.ndarray
    p_ts: np.ndarray
    mode_u: np.ndarray
    mode_c: np.ndarray


# --------------------------------------------------------------------------- the env
def as_lattice_env(env, name="env"):
    """``env`` if it is a :class:`LatticeEnv` (or a subclass), else ``TypeError``."""
    if not isinstance(env, LatticeEnv):
        raise TypeError(f"{name} must be a u2dmarkov.game.env.LatticeEnv, got {type(env).__name__}")
    return env


class LatticeEnv(ParallelEnv):
    """Multi-UAV lattice MDP of Section V, a PettingZoo parallel environment.

    Parameters
    ----------
    topology : Topology
        Devices, targets and start positions, ``(N, 3)`` each [m]
        (:func:`u2dmarkov.model.topology.make_topology`); ``N`` must equal ``params.n_uavs``.
        Fixed for the env's life unless ``reset(options={"topology": ...})`` replaces it.
    params : Params, optional
        System parameters (``delta``, ``cell_radius``, ``h_min``, ``h_max``,
        ``n_subchannels``, ``discount`` ...).
    max_cycles : int, optional
        Episode length ``C`` [cycles], default ``DEFAULT_MAX_CYCLES = 30``.
    method : {"exact", "paper"}
        Mode-selection method passed to the chain (Proposition 1).
    render_mode : {None, "ansi"}
        What :meth:`render` returns: nothing, or a text frame.
    invalid_action : {"raise", "hover"}
        An unavailable move raises ``ValueError`` (the default), or becomes hover with
        ``infos[agent]["invalid_action"] = True``.
    observation : {"joint", "local"}
        What each agent observes: the joint vector ``(3 N,)`` (the paper's, the default)
        or its own local vector ``(4 N + 4,)``: own position, own device and target, a
        one-hot id and the others' positions (module docstring, "Observation").

    Attributes
    ----------
    possible_agents : list of str
        ``["uav_0", ..., "uav_{N-1}"]``, in UAV order.
    agents : list of str
        The live agents: all of them between ``reset`` and the truncation, else empty.
    cycle_index : int
        Cycles done in the current episode.
    max_cycles : int
        Episode length ``C`` [cycles]; may be changed between episodes (validated), as
        ``parallel_api_test`` does.
    observation_kind, invalid_action : str
        The ``observation`` and ``invalid_action`` options.
    observation_spaces, action_spaces : dict
        ``agent -> Box(-1, 1, (D,), float32)`` and ``agent -> Discrete(27)``: the objects
        :meth:`observation_space` and :meth:`action_space` return.
    state_space : gymnasium.spaces.Box
        ``Box(-1, 1, (3 N,), float32)``, the space of :meth:`state` (with the joint
        observation, equal to every observation space).

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> from u2dmarkov.game.lattice import HOVER
    >>> env = LatticeEnv.random(Params(n_uavs=2, n_subchannels=1), seed=0, max_cycles=3)
    >>> obs, infos = env.reset(seed=42)
    >>> obs["uav_0"].shape, obs["uav_0"].dtype, infos["uav_1"]["action_mask"].shape
    ((6,), dtype('float32'), (27,))
    >>> for _ in range(3):
    ...     obs, rew, term, trunc, infos = env.step({a: HOVER for a in env.agents})
    >>> trunc, env.agents
    ({'uav_0': True, 'uav_1': True}, [])
    >>> env.action_space("uav_0"), env.observation_space("uav_0").shape
    (Discrete(27), (6,))
    >>> local = LatticeEnv.random(Params(n_uavs=2), seed=0, observation="local",
    ...                           invalid_action="hover")
    >>> obs, _ = local.reset()
    >>> obs["uav_1"].shape, obs["uav_1"][7:9].tolist()      # 4 N + 4 entries; one-hot id
    ((12,), [0.0, 1.0])
    """

    metadata = {"name": "u2dmarkov_lattice_v0", "render_modes": list(RENDER_MODES),
                "is_parallelizable": True}

    def __init__(self, topology, params=None, *, max_cycles=DEFAULT_MAX_CYCLES, method="exact",
                 render_mode=None, invalid_action="raise", observation="joint"):
        self.params = as_params(params)
        self.max_cycles = max_cycles
        self.method = as_choice(method, "method", MODE_METHODS)
        if render_mode is not None:
            render_mode = as_choice(render_mode, "render_mode", RENDER_MODES)
        self.render_mode = render_mode
        self.invalid_action = as_choice(invalid_action, "invalid_action", INVALID_ACTIONS)
        self.observation_kind = as_choice(observation, "observation", OBSERVATIONS)
        n = self.params.n_uavs
        self.possible_agents = [agent_name(i) for i in range(n)]
        self._agent_index = {a: i for i, a in enumerate(self.possible_agents)}
        self.agents = []
        self.cycle_index = 0
        self.seed = None
        # one space object per agent, built once: PettingZoo requires the same object at
        # every call (a seeded space keeps its generator)
        box = dict(low=-1.0, high=1.0, dtype=np.float32)
        self.observation_spaces = {a: spaces.Box(shape=(self.observation_size,), **box)
                                   for a in self.possible_agents}
        self.action_spaces = {a: spaces.Discrete(N_ACTIONS) for a in self.possible_agents}
        self.state_space = spaces.Box(shape=(3 * n,), **box)
        self._set_topology(topology)
        self._idx = None
        self._done = False

    @property
    def max_cycles(self) -> int:
        """Episode length ``C`` [cycles], an integer >= 1."""
        return self._max_cycles

    @max_cycles.setter
    def max_cycles(self, value):
        self._max_cycles = as_int(value, "max_cycles", 1)

    @property
    def build_kwargs(self) -> dict:
        """The keyword options this env was built with (``max_cycles``, ``method``,
        ``render_mode``, ``invalid_action``, ``observation``): ``LatticeEnv(topology,
        params, **env.build_kwargs)`` builds its like."""
        return {"max_cycles": self.max_cycles, "method": self.method,
                "render_mode": self.render_mode, "invalid_action": self.invalid_action,
                "observation": self.observation_kind}

    @classmethod
    def random(cls, params=None, seed=0, **kwargs) -> "LatticeEnv":
        """An env on a seeded random topology (:func:`u2dmarkov.model.topology.random_topology`
        with ``np.random.default_rng(seed)``: devices and targets uniform in the disc);
        ``kwargs`` are the constructor's options (``max_cycles``, ``invalid_action``,
        ``observation`` ...).

        Examples
        --------
        >>> from u2dmarkov import Params
        >>> a = LatticeEnv.random(Params(n_uavs=3), seed=5)
        >>> b = LatticeEnv.random(Params(n_uavs=3), seed=5)
        >>> bool((a.topology.devices == b.topology.devices).all())
        True
        """
        p = as_params(params)
        seed = as_int(seed, "seed", 0)
        return cls(random_topology(p, np.random.default_rng(seed)), p, **kwargs)

    @classmethod
    def from_positions(cls, devices, targets, params=None, **kwargs) -> "LatticeEnv":
        """An env on given devices and targets ``(N, 3)`` [m] (:func:`make_topology`);
        ``kwargs`` as for :meth:`random`."""
        p = as_params(params)
        return cls(make_topology(devices, targets, p), p, **kwargs)

    # ---- topology and caches -----------------------------------------------------------
    def _set_topology(self, topology):
        if not isinstance(topology, Topology):
            raise TypeError(f"topology must be a u2dmarkov.model.topology.Topology "
                             f"(make_topology / random_topology), got {type(topology).__name__}")
        p = self.params
        if topology.n_uavs != p.n_uavs:
            raise ValueError(f"the topology has {topology.n_uavs} UAVs but params.n_uavs = "
                             f"{p.n_uavs}")
        lattices, nbytes = [], 0
        for i, s in enumerate(topology.starts):       # stop building as soon as over budget
            lattices.append(Lattice.build(s, p))
            nbytes += MoveTable.nbytes(lattices[-1].n_points, p.t_trans)
            if nbytes > ENV_MAX_TABLE_BYTES:
                raise ValueError(
                    f"the per-move tables of N = {p.n_uavs} UAVs would need more than "
                    f"{nbytes / 2 ** 30:.2f} GiB (the first {i + 1} already), over "
                    f"ENV_MAX_TABLE_BYTES = {ENV_MAX_TABLE_BYTES / 2 ** 30:.0f} GiB; use "
                    f"fewer UAVs, a coarser delta or a smaller cell_radius")
        self.topology = topology
        self.lattices = lattices
        # the masks of infos, int8 0/1 (PettingZoo's convention), read-only rows
        self._masks = [availability_mask(lat) for lat in lattices]
        # the per-move tables of every UAV (K-independent: learn.training.with_subchannels
        # shares them between envs of one topology)
        self._tables = MoveTables(lattices, topology, p, self.method)
        self._joint = {}
        self.cache_stats = {"move_hits": 0, "move_misses": 0, "joint_hits": 0,
                            "joint_misses": 0}
        self._observer = Observer(self.observation_kind, p, topology)

    @property
    def n_uavs(self) -> int:
        """Number of UAVs ``N``."""
        return self.params.n_uavs

    @property
    def observation_size(self) -> int:
        """Length of every observation vector: ``3 N`` (joint) or ``4 N + 4`` (local)."""
        return observation_size(self.observation_kind, self.n_uavs)

    def lattice(self, uav) -> Lattice:
        """The :class:`Lattice` of UAV ``uav`` (an index or an agent name)."""
        return self.lattices[self._uav(uav)]

    def _uav(self, uav):
        if isinstance(uav, str):
            return self._agent_index[self._agent_key(uav)]
        return as_int(uav, "uav", 0, self.n_uavs - 1)

    def cache_info(self) -> dict:
        """Cache statistics: hits and misses of the per-move tables and of the joint memo,
        their hit rates, and the number of table entries filled."""
        s = dict(self.cache_stats)
        for kind in ("move", "joint"):
            tot = s[f"{kind}_hits"] + s[f"{kind}_misses"]
            s[f"{kind}_hit_rate"] = s[f"{kind}_hits"] / tot if tot else float("nan")
        s["entries_filled"] = int(sum(t.known.sum() for t in self._tables))
        return s

    def move_probabilities(self, uav, indices, actions):
        """UAV ``uav``'s per-move quantities from the cache, filling it where needed.

        Parameters
        ----------
        uav : int or str
        indices, actions : array_like of int, same shape ``S``
            Start lattice indices and actions; every move must be available.

        Returns
        -------
        pu, pc : ndarray, shape S + (T_t,)
            Mode probabilities given a subchannel at the transmission frames
            ``T_s + 1 .. T_c`` of the move (eq. 9 positions, Proposition 1).
        ssp : ndarray, shape S
            Successful-sensing probability of the cycle (eq. 10).
        """
        i, idx, act = self._moves(uav, indices, actions)
        self._tables.fill([(i, idx.ravel(), act.ravel())], self.cache_stats)
        t = self._tables[i]
        return t.pu[idx, act], t.pc[idx, act], t.ssp[idx, act]

    def _moves(self, uav, indices, actions):
        """Validated ``(uav, indices, actions)``: integer arrays of one shape, in range,
        every move available (``TypeError`` for non-integers, ``ValueError`` else)."""
        i = self._uav(uav)
        lat = self.lattices[i]
        idx = as_index_array(indices, "indices", lat.n_points)
        act = as_index_array(actions, "actions", N_ACTIONS)
        if idx.shape != act.shape:
            raise ValueError(f"indices and actions must have the same shape, got {idx.shape} "
                             f"and {act.shape}")
        bad = lat.next_index[idx, act] < 0
        if bad.any():
            j = tuple(int(x) for x in np.argwhere(bad)[0]) if bad.ndim else ()
            raise ValueError(f"the move of UAV {i} by action {int(act[j])} from lattice index "
                             f"{int(idx[j])} is not available (outside the disc or the "
                             f"altitude band)")
        return i, idx, act

    def move_scores(self, uav, indices, actions):
        """The BS's ranking score per transmission frame of each move, shape ``S + (T_t,)``.

        ``-(1 - P_ts)`` with the outage computed directly (see
        :func:`u2dmarkov.model.transmission.outage_total`): the order of eq. (8), kept where
        ``P_ts`` itself rounds to 1.  Same arguments as :meth:`move_probabilities`.
        """
        i, idx, act = self._moves(uav, indices, actions)
        self._tables.fill([(i, idx.ravel(), act.ravel())], self.cache_stats)
        return self._tables[i].score[idx, act]

    def precompute(self, uav=None) -> int:
        """Fill the move tables of UAV ``uav`` (all UAVs if ``None``) for every available
        move; return the number of entries computed.  Costs one kernel evaluation per
        distinct transmission-frame position: 142 727 per UAV at the paper's sizes (of the
        285 454 frame positions of its moves), ~0.4 s a UAV."""
        uavs = range(self.n_uavs) if uav is None else [self._uav(uav)]
        req = []
        for i in uavs:
            lat = self.lattices[i]
            todo = lat.mask & ~self._tables[i].known
            idx, act = np.nonzero(todo)
            req.append((i, idx, act))
        return self._tables.fill(req, distinct=True)

    def _rewards(self, idx, act):
        """Rewards ``(N,)`` of the joint move ``act`` from lattice indices ``idx``."""
        key = idx.tobytes() + act.tobytes()
        hit = self._joint.get(key)
        if hit is not None:
            self.cache_stats["joint_hits"] += 1
            return hit
        self.cache_stats["joint_misses"] += 1
        n = self.n_uavs
        tabs = self._tables
        unknown = [i for i in range(n) if not tabs[i].known[idx[i], act[i]]]
        self.cache_stats["move_hits"] += n - len(unknown)
        if unknown:
            self._tables.fill([(i, idx[i:i + 1], act[i:i + 1]) for i in unknown],
                              self.cache_stats)
        t_t = self.params.t_trans
        pu, pc, score, ssp = np.empty((t_t, n)), np.empty((t_t, n)), np.empty((t_t, n)), \
            np.empty(n)
        for i in range(n):
            t, k, a = tabs[i], idx[i], act[i]
            pu[:, i] = t.pu[k, a]
            pc[:, i] = t.pc[k, a]
            score[:, i] = t.score[k, a]
            ssp[i] = t.ssp[k, a]
        reward = cycle_outcome(ssp, pu, pc, score, self.params.n_subchannels)[3]
        reward.setflags(write=False)
        if len(self._joint) >= _JOINT_MEMO_MAX:
            self._joint.clear()
        self._joint[key] = reward
        return reward

    # ---- PettingZoo parallel API -------------------------------------------------------
    def observation_space(self, agent) -> spaces.Box:
        """``Box(-1, 1, (D,), float32)``, ``D`` = :attr:`observation_size`: the same object
        for an agent at every call."""
        return self.observation_spaces[self._agent_key(agent)]

    def action_space(self, agent) -> spaces.Discrete:
        """``Discrete(27)`` (action order in the module docstring): the same object for an
        agent at every call."""
        return self.action_spaces[self._agent_key(agent)]

    def _agent_key(self, agent):
        if agent not in self._agent_index:
            raise ValueError(f"unknown agent {agent!r}; agents are {self.possible_agents}")
        return agent

    def state(self) -> np.ndarray:
        """The global state: the normalised joint position, float32 ``(3 N,)`` in
        :attr:`state_space` (what every agent observes with ``observation="joint"``)."""
        return self.observation(self.positions())

    def render(self):
        """``render_mode="ansi"``: a text frame (cycle, each UAV's position [m]); ``None``:
        nothing (returns None).

        Examples
        --------
        >>> from u2dmarkov import Params
        >>> env = LatticeEnv.random(Params(n_uavs=1), seed=0, render_mode="ansi")
        >>> _ = env.reset()
        >>> print(env.render())                                # doctest: +ELLIPSIS
        cycle 0/30
          uav_0: (..., ..., 100.0) m
        """
        if self.render_mode is None:
            return None
        lines = [f"cycle {self.cycle_index}/{self.max_cycles}"]
        for a, x in zip(self.possible_agents, self.positions()):
            lines.append(f"  {a}: ({x[0]:.1f}, {x[1]:.1f}, {x[2]:.1f}) m")
        return "\n".join(lines)

    def close(self):
        """Nothing to release (no window, no subprocess); the caches stay."""

    def reset(self, seed=None, options=None):
        """Start an episode at the start positions.

        Parameters
        ----------
        seed : int, optional
            Validated (``None`` or an integer >= 0) and stored in :attr:`seed`; the env has
            no randomness, so it changes nothing (in particular not the topology).
        options : dict, optional
            ``{"topology": Topology}`` replaces the topology (and clears the caches); other
            keys are ignored (module docstring, "Seeds and options").

        Returns
        -------
        obs : dict
            ``agent -> float32 (D,)``: the same normalised joint position for every agent, or
            each agent's local vector (module docstring, "Observation").
        infos : dict
            ``agent -> {"action_mask": int8 (27,) of 0/1, "position": (3,) [m], "index":
            int, "cycle": int, "invalid_action": False}`` (the keys of every step's infos,
            as TorchRL's wrapper requires).
        """
        if seed is not None:
            seed = as_int(seed, "seed", 0)
        if options is not None:
            if not isinstance(options, dict):
                raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
            if "topology" in options:
                self._set_topology(options["topology"])
        self.seed = seed
        self._idx = np.array([lat.start_index for lat in self.lattices], dtype=np.int64)
        self.cycle_index = 0
        self._done = False
        self.agents = list(self.possible_agents)
        return self._observe()

    def _observe(self):
        names = self.possible_agents
        obs = dict(zip(names, self._observer.per_agent(self.positions())))
        infos = {}
        for i, a in enumerate(names):
            k = int(self._idx[i])
            infos[a] = {"action_mask": self._masks[i][k],
                        "position": self.lattices[i].points[k].copy(), "index": k,
                        "cycle": self.cycle_index, "invalid_action": False}
        return obs, infos

    def observation(self, positions) -> np.ndarray:
        """The normalised joint observation of ``positions`` ``(N, 3)`` [m]: float32 ``(3N,)``
        of ``(x / R, y / R, (z - h_mid) / h_half)`` per UAV (module docstring)."""
        return self._observer.joint(positions)

    def local_observations(self, positions) -> np.ndarray:
        """Every agent's local observation at joint ``positions`` ``(N, 3)`` [m]: float32
        ``(N, 4 N + 4)``, row ``i`` agent ``i``'s (own position, device, target, one-hot id,
        the others' positions; module docstring, "Observation"), read-only.

        Examples
        --------
        >>> from u2dmarkov import Params
        >>> env = LatticeEnv.from_positions([[0, 0, 0], [50, 0, 0]], [[100, 0, 0], [0, 50, 0]],
        ...                                 Params(n_uavs=2, cell_radius=200.0))
        >>> env.local_observations(env.topology.starts)[1].tolist()
        [0.25, 0.0, 0.0, 0.25, 0.0, 0.0, 0.25, 0.0, 1.0, 0.0, 0.0, 0.0]
        """
        return self._observer.local(positions)

    def positions(self) -> np.ndarray:
        """Current positions ``(N, 3)`` [m] (the start positions before the first reset)."""
        if self._idx is None:
            return self.topology.starts.copy()
        return np.stack([lat.points[k] for lat, k in zip(self.lattices, self._idx)])

    def action_masks(self) -> np.ndarray:
        """Available actions of every UAV at the current state, bool ``(N, 27)``."""
        idx = self._idx if self._idx is not None else \
            [lat.start_index for lat in self.lattices]
        return np.stack([lat.next_index[k] >= 0 for lat, k in zip(self.lattices, idx)])

    def _check_actions(self, actions):
        """Validated actions ``(N,)`` and, per UAV, whether its move was unavailable and
        replaced by hover (``invalid_action="hover"``; else such a move raises)."""
        if self._idx is None:
            raise ValueError("step() called before reset(); call reset() first")
        if self._done:
            raise ValueError(f"step() called after the episode ended (all agents truncated "
                             f"after max_cycles = {self.max_cycles} cycles); call reset()")
        if not isinstance(actions, dict):
            raise TypeError(f"actions must be a dict agent -> action, got "
                            f"{type(actions).__name__}")
        unknown = [a for a in actions if a not in self._agent_index]
        if unknown:
            raise ValueError(f"unknown agent name(s) {unknown!r}; the agents are "
                             f"{self.possible_agents}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"missing action(s) for agent(s) {missing}; every live agent "
                             f"must act")
        act = np.empty(self.n_uavs, dtype=np.int64)
        invalid = np.zeros(self.n_uavs, dtype=bool)
        for a, v in actions.items():
            i = self._agent_index[a]
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Integral):
                raise TypeError(f"action of agent {a!r} must be an integer in "
                                f"[0, {N_ACTIONS}), got {v!r} of type {type(v).__name__}")
            if not 0 <= v < N_ACTIONS:
                raise ValueError(f"action of agent {a!r} must be in [0, {N_ACTIONS}), got {v}")
            k = int(self._idx[i])
            if self.lattices[i].next_index[k, v] < 0 and self.invalid_action == "hover":
                invalid[i], v = True, HOVER
            elif self.lattices[i].next_index[k, v] < 0:
                dest = (self.lattices[i].points[k] + ACTIONS[v] * self.params.delta).tolist()
                avail = np.flatnonzero(self.lattices[i].next_index[k] >= 0).tolist()
                raise ValueError(f"action {int(v)} (move {ACTIONS[v].tolist()} x delta) of "
                                 f"agent {a!r} is not available: its destination {dest} is "
                                 f"outside the cell disc (radius {self.params.cell_radius} m) "
                                 f"or the altitude band [{self.params.h_min}, "
                                 f"{self.params.h_max}] m; available actions: {avail} "
                                 f"(invalid_action='hover' makes such a move a hover)")
            act[i] = v
        return act, invalid

    def step(self, actions):
        """Apply one joint move (one cycle).

        Parameters
        ----------
        actions : dict
            ``agent -> int`` in ``0..26`` (action order in the module docstring), one per
            live agent, each available (``infos[agent]["action_mask"]``) unless
            ``invalid_action="hover"``, where an unavailable move becomes hover.

        Returns
        -------
        obs, rewards, terminations, truncations, infos : dict
            Keyed by agent.  ``rewards[a]`` is a float in [0, 1] (the chain's reward of that
            UAV for the cycle); ``terminations`` are always False; ``truncations`` become
            True for all agents after ``max_cycles`` cycles, after which :attr:`agents` is
            empty.  ``infos`` as in :meth:`reset` (masks of the new state, also at the end)
            and ``"invalid_action"``: True where the agent's move was replaced by hover.

        Raises
        ------
        TypeError
            ``actions`` not a dict, or an action that is not an integer.
        ValueError
            Before ``reset``, after the end of the episode, for unknown or missing agents,
            out-of-range actions, or (``invalid_action="raise"``) actions outside the mask.
        """
        act, invalid = self._check_actions(actions)
        reward = self._rewards(self._idx, act)
        self._idx = np.array([lat.next_index[k, a] for lat, k, a in
                              zip(self.lattices, self._idx, act)], dtype=np.int64)
        self.cycle_index += 1
        done = self.cycle_index >= self.max_cycles
        obs, infos = self._observe()
        names = self.possible_agents
        for i, a in enumerate(names):
            infos[a]["invalid_action"] = bool(invalid[i])
        rewards = {a: float(reward[i]) for i, a in enumerate(names)}
        terminations = {a: False for a in names}
        truncations = {a: done for a in names}
        if done:
            self._done = True
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    # ---- helpers for experiments -------------------------------------------------------
    def indices_of(self, positions, name="positions"):
        """Lattice indices ``(N,)`` of joint ``positions`` ``(N, 3)`` [m]; ValueError if a UAV's
        position is not a point of its lattice."""
        x = as_positions(positions, name)
        if x.shape != (self.n_uavs, 3):
            raise ValueError(f"{name} must have shape ({self.n_uavs}, 3), got {x.shape}")
        idx = np.array([lat.index_of(x[i]) for i, lat in enumerate(self.lattices)])
        off = np.flatnonzero(idx < 0)
        if off.size:
            raise ValueError(f"{name}[{int(off[0])}] = {x[off[0]].tolist()} is not a point of "
                             f"UAV {int(off[0])}'s lattice")
        return idx.astype(np.int64)

    def actions_between(self, idx0, idx1, name="end_positions"):
        """Actions ``(N,)`` moving each UAV from lattice index ``idx0[i]`` to ``idx1[i]``;
        ValueError if they are not one move apart."""
        act = np.empty(self.n_uavs, dtype=np.int64)
        for i, lat in enumerate(self.lattices):
            k = lat.offsets[idx1[i]] - lat.offsets[idx0[i]]
            if np.abs(k).max() > 1:
                raise ValueError(f"{name}[{i}] is not one lattice move from the start "
                                 f"(offset {k.tolist()} x delta)")
            act[i] = action_of(k)
        return act

    def cycle_reward(self, start_positions, end_positions) -> np.ndarray:
        """Rewards ``(N,)`` of the joint move between lattice points (cached).

        Equals ``cycle.cycle(start, end, devices, targets, params).reward``.

        Parameters
        ----------
        start_positions, end_positions : array_like, shape (N, 3)
            Points of each UAV's lattice [m], one available move apart.
        """
        i0 = self.indices_of(start_positions, "start_positions")
        i1 = self.indices_of(end_positions, "end_positions")
        return self._rewards(i0, self.actions_between(i0, i1)).copy()

    def cycle_result(self, start_positions, end_positions):
        """The full :class:`u2dmarkov.markov.cycle.CycleResult` of a cycle (not cached): per-UAV
        ``ssp``, ``u2d``, ``cellular``, ``reward``, per-frame ``pu``, ``pc``..."""
        return cycle(start_positions, end_positions, self.topology.devices,
                     self.topology.targets, self.params, method=self.method)

    def link_probabilities(self, uav, positions) -> LinkProbabilities:
        """STPs ``P^u, P^c, P_ts`` and mode probabilities ``PU, PC`` of UAV ``uav`` (towards
        its own device) at ``positions`` ``(..., 3)`` [m] (any positions, vectorised)."""
        i = self._uav(uav)
        s = link_state(positions, self.topology.devices[i], self.params, self.method)
        return LinkProbabilities(s.p_u, s.p_c, frozen(s.p_ts), s.mode_u, s.mode_c)

    def trajectory_rewards(self, trajectory) -> np.ndarray:
        """Per-cycle rewards ``(C, N)`` of a joint ``trajectory`` ``(C + 1, N, 3)`` [m] of
        lattice points, consecutive rows one available move apart (cached)."""
        tr = as_positions(trajectory, "trajectory")
        if tr.ndim != 3 or tr.shape[1:] != (self.n_uavs, 3) or tr.shape[0] < 1:
            raise ValueError(f"trajectory must have shape (C + 1, {self.n_uavs}, 3), got "
                             f"{tr.shape}")
        idx = [self.indices_of(x, f"trajectory[{c}]") for c, x in enumerate(tr)]
        out = np.empty((len(idx) - 1, self.n_uavs))
        for c in range(len(idx) - 1):
            act = self.actions_between(idx[c], idx[c + 1], f"trajectory[{c + 1}]")
            out[c] = self._rewards(idx[c], act)
        return out

    def total_utility(self, trajectory) -> float:
        """Total utility of a joint trajectory ``(C + 1, N, 3)``: the sum over UAVs of the
        discounted returns ``sum_c rho^c r_i^(c)`` (:func:`u2dmarkov.markov.cycle.utility`).

        .. math:: U = \\sum_{i=1}^N \\sum_{c=0}^{C-1} \\rho^c r_i^{(c)}
        """
        r = self.trajectory_rewards(trajectory)
        return float(np.sum(utility(r.T, self.params.discount)))


def parallel_env(params=None, *, seed=0, topology=None, **kwargs) -> LatticeEnv:
    """A :class:`LatticeEnv`, the way PettingZoo's own environments are made
    (``parallel_env(**kwargs)``): on ``topology`` if given, else on the random topology of
    ``seed`` (:meth:`LatticeEnv.random`).  ``kwargs`` are the env's options
    (``max_cycles``, ``method``, ``render_mode``, ``invalid_action``, ``observation``).

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> env = parallel_env(Params(n_uavs=2), seed=3, observation="local")
    >>> env.possible_agents, env.observation_space("uav_0").shape
    (['uav_0', 'uav_1'], (12,))
    """
    if topology is None:
        return LatticeEnv.random(params, seed, **kwargs)
    return LatticeEnv(topology, params, **kwargs)
