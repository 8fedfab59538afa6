"""The spec of a sweep: what to cross, validated before any work, and the runs it expands to.

A **spec** (a TOML or JSON file, or the same table as a dict) names what to cross::

    algos = ["dqn", "shared_dqn", "vdn", "pg", "iql", "hover", "to-target"]
    seeds = 5                       # or a list [0, 1, 2, 3, 4]: the learners' replicates
    topology_seeds = [0, 1, 2]      # devices and targets: LatticeEnv.random(params, seed=t)
    budget = 3000                   # environment steps per run (or: episodes = 100)
    max_cycles = 30                 # episode length C
    exploitability = true           # optional (default false): ~N exact solves per run
    eval_every = 10                 # optional: greedy evaluation every 10 episodes (curves)
    hidden = 3                      # optional: DQN/PG hidden preset Z; lr = 1e-3 likewise
    [cross]                         # optional: lists crossed with everything above
    n_subchannels = [1, 2, 3, 4, 5] # any Params field, or hidden / lr
    [params]                        # fixed Params fields (the rest: Table III)
    n_uavs = 10

Every key is validated before any work (:func:`load_spec`, :class:`SweepSpec`), with the
checks of :mod:`u2dmarkov.util.checks`; a bad key is one ``ValueError`` naming it.  A
**run** (:class:`Run`) is one (algo, seed, topology seed, crossed values); its **key**
(``dqn-t0-s1-n_subchannels=2``) names it in ``runs.csv`` and ``runs/<key>/``
(:mod:`u2dmarkov.runs.folder`).

Decisions:

* **Seeds.**  A learner's seed is :func:`run_seed`, 32 bits of
  ``SeedSequence(sha256(identity))`` (exact in any float64 reader), the identity being the
  JSON of (algo, seed, topology seed, crossed values): the same run gets the same seed
  whatever else the sweep holds and whichever executor or worker runs it (tested: a sweep
  and a sub-sweep give equal rows).  The row records ``run_seed``: ``u2dmarkov train --algo
  A --seed RUN_SEED --topology-seed T --episodes E`` repeats a run.  The topology uses
  ``topology_seed`` itself, so every algo and seed of a topology sees the same devices and
  targets (paired comparisons).
* **Deterministic algos** (:data:`DETERMINISTIC_ALGOS`: ``vi``, ``hover``, ``to-target``,
  ``coop-ascent``, ``coop-bound``) ignore seeds: they run once per topology and crossed
  values, with an empty ``seed`` and ``run_seed``.
* **Budget.**  ``budget`` is in environment steps and must be a whole number of episodes
  (``episodes = budget / max_cycles``), the same for every learner, so learners are
  compared at equal budgets (:func:`u2dmarkov.runs.execute.train_run`).  ``hidden``
  applies to the DQN family (``dqn``, ``shared_dqn``, ``vdn``) and PG, ``lr`` to those and
  IQL (its step ``alpha``); unset: the learner's default
  (:func:`u2dmarkov.learn.training.learner_config`).  Crossed, they multiply the runs of
  every algo like any crossed key (an IQL run per ``hidden`` value is one more replicate).
* **Sizes.**  Every size is bounded before any work, with the limit in the message:
  :data:`MAX_RUNS` runs, :data:`MAX_UAVS` UAVs, :data:`MAX_CYCLES` cycles per episode,
  :data:`MAX_EPISODES` episodes per run (the count of ``seeds`` and ``topology_seeds``
  checked before the seeds are listed), and each combination of Params fields must give
  an env that fits the env's own limits: a lower bound of its lattice box and of its
  per-move tables (:func:`env_lower_bounds`) is compared with
  :data:`u2dmarkov.game.lattice.LATTICE_MAX_POINTS` and
  :data:`u2dmarkov.game.env.ENV_MAX_TABLE_BYTES`, so a spec the env would refuse in every
  worker (``n_uavs = 100000``, ``cell_radius = 1e308``, ``delta = 0.001``) is refused at
  once.  (A lower bound: an env within a few per cent of its limits is still refused by
  the env itself, in the worker, as a failed run.)
* **Comparable rows.**  :meth:`SweepSpec.fixed` is what makes the rows of two specs
  comparable (kept in the folder's ``spec.json``); the algos, seeds, topologies and crossed
  values are not part of it, so a spec may grow.
"""
from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass

import numpy as np

from ..game.tables import MoveTable
from ..learn.training import TRAIN_MAX_CYCLES, TRAIN_MAX_UAVS
from ..model.params import Params
from ..util.checks import (as_bool, as_choice, as_choices, as_distinct, as_int, as_lr,
                           as_seed_list, as_table, file_values)

__all__ = ["SPEC_KEYS", "CROSS_LEARNER_KEYS", "FIXED_POLICIES", "REFERENCES",
           "DETERMINISTIC_ALGOS", "SWEEP_ALGOS", "SPEC_VERSION", "MAX_RUNS", "MAX_UAVS",
           "MAX_CYCLES", "MAX_EPISODES", "SweepSpec", "Run", "load_spec", "run_seed",
           "env_lower_bounds"]

#: The keys a spec may hold.
SPEC_KEYS = ("algos", "seeds", "topology_seeds", "budget", "episodes", "max_cycles",
             "hidden", "lr", "exploitability", "eval_every", "invalid_action", "observation",
             "cross", "params")
#: The env options a spec may set (:class:`u2dmarkov.game.env.LatticeEnv`) and their
#: defaults, the env's own.
ENV_OPTION_DEFAULTS = {"invalid_action": "raise", "observation": "joint"}
#: Learner settings that ``[cross]`` may hold besides the Params fields.
CROSS_LEARNER_KEYS = ("hidden", "lr")
#: Fixed policies (no training; :mod:`u2dmarkov.game.policies`).
FIXED_POLICIES = ("hover", "to-target")
#: The exact cooperative references (:mod:`u2dmarkov.game.equilibrium`; no training):
#: ``coop-ascent`` the cooperative lower bound (a joint trajectory), ``coop-bound`` the
#: proven upper bound (a total only).
REFERENCES = ("coop-ascent", "coop-bound")
#: Algos that use no seed: one run per topology and crossed values.
DETERMINISTIC_ALGOS = ("vi",) + FIXED_POLICIES + REFERENCES
#: Everything a sweep can run: the learners of :data:`u2dmarkov.learn.training.ALGOS`, the
#: fixed policies and the references.
SWEEP_ALGOS = ("dqn", "shared_dqn", "vdn", "pg", "iql", "vi", *FIXED_POLICIES, *REFERENCES)
#: Version of the ``spec.json`` layout and of the ``runs.csv`` columns.
SPEC_VERSION = 1
#: Most runs one spec may expand to (a typo in a list should not queue a million runs).
MAX_RUNS = 100_000
#: Most UAVs of a sweep's runs: the training's own limit
#: (:data:`u2dmarkov.learn.training.TRAIN_MAX_UAVS`: each learner keeps per UAV a network
#: of ``3 N`` inputs and a replay memory of ``3 N``-long observations, so its memory grows
#: as ``N^2``), checked before any run starts.  The paper uses N <= 10.
MAX_UAVS = TRAIN_MAX_UAVS
#: Longest episode [cycles]: the training's limit
#: (:data:`u2dmarkov.learn.training.TRAIN_MAX_CYCLES`; the exact best responses of ``vi``,
#: the exploitability and the references keep ``C + 1`` value tables per UAV).  The
#: paper's episodes are 30 cycles.
MAX_CYCLES = TRAIN_MAX_CYCLES
#: Most episodes per run: the curve and the training history keep a row per episode.
MAX_EPISODES = 1_000_000
#: Learners whose hidden preset / learning rate the spec sets (see the module docstring).
_HIDDEN_ALGOS = ("dqn", "shared_dqn", "vdn", "pg")
_LR_ALGOS = _HIDDEN_ALGOS + ("iql",)
#: Crossed string values must be usable in a run key and a folder name.
_SAFE_VALUE = re.compile(r"^[A-Za-z0-9_.+-]+$")


# --------------------------------------------------------------------------- the checks
# Each takes the spec's table and ``where`` (``spec`` or ``spec 'FILE'``) and names the
# value it refuses ``<where>: <key>``.
def _check_keys(data, where):
    for key in data:
        if key not in SPEC_KEYS:
            raise ValueError(f"{where}: {key} is not a spec key; allowed: "
                             f"{', '.join(SPEC_KEYS)}")
    for key in ("algos", "seeds", "topology_seeds"):
        if key not in data:
            raise ValueError(f"{where}: {key} is missing (required: algos, seeds, "
                             "topology_seeds and budget or episodes)")


def _episodes(data, where):
    """``(episodes, max_cycles)``: the budget as a whole number of episodes."""
    from ..game.env import DEFAULT_MAX_CYCLES

    max_cycles = as_int(data.get("max_cycles", DEFAULT_MAX_CYCLES), f"{where}: max_cycles", 1,
                        MAX_CYCLES, why="MAX_CYCLES: the exact solvers keep C + 1 value "
                                        "tables per UAV")
    if ("budget" in data) == ("episodes" in data):
        raise ValueError(f"{where}: budget or episodes: give exactly one (budget in "
                         "environment steps, episodes in episodes)")
    why = "MAX_EPISODES: a curve row per episode"
    if "episodes" in data:
        return as_int(data["episodes"], f"{where}: episodes", 1, MAX_EPISODES,
                      why=why), max_cycles
    most = MAX_EPISODES * max_cycles
    try:
        budget = as_int(data["budget"], "budget", max_cycles)
        if budget % max_cycles:
            raise ValueError
    except (TypeError, ValueError):
        raise ValueError(f"{where}: budget must be a whole number of episodes of max_cycles = "
                         f"{max_cycles} steps (a multiple >= {max_cycles}), got "
                         f"{data['budget']!r}") from None
    if budget > most:
        raise ValueError(f"{where}: budget must be at most MAX_EPISODES = {MAX_EPISODES:,} "
                         f"episodes of {max_cycles} steps ({most:,}; {why}), got {budget:,}")
    return budget // max_cycles, max_cycles


def _hidden(value, name):
    from ..learn.networks import HIDDEN_PRESETS

    return int(as_choice(value, name, sorted(HIDDEN_PRESETS), what="a hidden-layer preset"))


def _learner_settings(data, where):
    """``hidden``, ``lr``, ``exploitability`` and ``eval_every``, checked."""
    hidden, lr, every = data.get("hidden"), data.get("lr"), data.get("eval_every")
    return {"hidden": None if hidden is None else _hidden(hidden, f"{where}: hidden"),
            "lr": None if lr is None else as_lr(lr, f"{where}: lr"),
            "exploitability": as_bool(data.get("exploitability", False),
                                      f"{where}: exploitability"),
            "eval_every": None if every is None else as_int(every, f"{where}: eval_every", 1)}


def _env_options(data, where):
    """The spec's env options ``{"invalid_action", "observation"}``, checked (defaults:
    :data:`ENV_OPTION_DEFAULTS`)."""
    from ..game.env import INVALID_ACTIONS
    from ..game.observations import OBSERVATIONS

    return {key: as_choice(data.get(key, ENV_OPTION_DEFAULTS[key]), f"{where}: {key}",
                           allowed)
            for key, allowed in (("invalid_action", INVALID_ACTIONS),
                                 ("observation", OBSERVATIONS))}


def _fixed_params(data, where) -> dict:
    from ..model.scenario import params_from

    params = as_table(data.get("params", {}), f"{where}: params", "a table of Params fields")
    params_from(params, f"{where}: params")
    return dict(params)


def _number_or_text(v):
    """A crossed value is a string or a finite number as JSON and TOML give them (not a
    NumPy scalar: the value is written into run keys and folder names as it prints)."""
    return isinstance(v, str) or (type(v) in (int, float) and math.isfinite(v))


def _crossed_values(name, values, data, params, where) -> tuple:
    """The values of ``[cross] name``, checked (the learner settings as such)."""
    key = f"{where}: cross.{name}"
    if name not in {f.name for f in dataclasses.fields(Params)} \
            and name not in CROSS_LEARNER_KEYS:
        raise ValueError(f"{key} is neither a Params field nor one of "
                         f"{', '.join(CROSS_LEARNER_KEYS)}")
    if name in params or (name in CROSS_LEARNER_KEYS and data.get(name) is not None):
        raise ValueError(f"{key} is also given as a fixed value; give it in one place")
    if not isinstance(values, list) or not values or not all(map(_number_or_text, values)):
        raise ValueError(f"{key} must be a non-empty list of numbers or strings, got "
                         f"{values!r}")
    as_distinct(values, key)
    for v in values:
        if isinstance(v, str) and not _SAFE_VALUE.match(v):
            raise ValueError(f"{key} value {v!r} must be letters, digits and _ . + - only "
                             "(it names run folders)")
        if name == "hidden":
            _hidden(v, key)
        elif name == "lr":
            as_lr(v, key)
    return tuple(float(v) if name == "lr" else v for v in values)


def _cross(data, params, where) -> dict:
    cross = as_table(data.get("cross", {}), f"{where}: cross", "a table name -> list of values")
    return {name: _crossed_values(name, values, data, params, where)
            for name, values in cross.items()}


def _value_text(v):
    return repr(v) if isinstance(v, float) else str(v)


# --------------------------------------------------------------------------- env sizes
def env_lower_bounds(params) -> dict:
    """Lower bounds of what :class:`u2dmarkov.game.env.LatticeEnv` builds for ``params``,
    whatever the topology: ``box`` (candidate points of a UAV's lattice box before the
    disc and altitude cut), ``points`` (lattice points a UAV has at least) and
    ``table_bytes`` (the per-move tables of all UAVs,
    :meth:`u2dmarkov.game.tables.MoveTable.nbytes` per UAV, docs/decisions.md D27).  Floats, ``inf`` where they overflow.

    A lattice of pitch ``delta`` covers the disc of radius ``r``: every point of the disc
    of radius ``r - delta / sqrt(2)`` lies in the square cell of a lattice point inside,
    so there are at least ``pi (r - delta / sqrt(2))^2 / delta^2`` of them, on each of the
    lattice's heights (every UAV starts at ``h_start``, so these are ``h_start + k delta``
    in ``[h_min, h_max]``).

    Examples
    --------
    >>> b = env_lower_bounds(Params())     # the paper's: ~1 258 points x 5 heights per UAV
    >>> round(b["points"]), round(b["table_bytes"] / 2 ** 20)
    (5847, 86)
    """
    p = params if isinstance(params, Params) else Params.from_dict(dict(params))
    r, d = float(p.cell_radius), float(p.delta)
    tol = 1e-9                                      # the env's BOUNDARY_TOL, in units of d
    heights = (_floor((float(p.h_max) - float(p.h_start)) / d + tol)
               + _floor((float(p.h_start) - float(p.h_min)) / d + tol) + 1.0)
    side = 2.0 * (r / d) + 3.0                      # 2 nxy + 1, nxy >= ceil(r / d) + 1
    span = (float(p.h_max) - float(p.h_min)) / d + 3.0
    box = side * side * span                        # float products: inf, never an error
    inner = max(0.0, r - d / math.sqrt(2.0)) / d
    points = math.pi * inner * inner * heights
    return {"box": box, "points": points,
            "table_bytes": p.n_uavs * MoveTable.nbytes(points, p.t_trans)}


def _floor(x: float) -> float:
    return float(math.floor(x)) if math.isfinite(x) else x


def _check_env_size(p, where):
    """``ValueError`` if ``p`` has too many UAVs or gives an env the env would refuse."""
    from ..game.env import ENV_MAX_TABLE_BYTES
    from ..game.lattice import LATTICE_MAX_POINTS

    if p.n_uavs > MAX_UAVS:
        raise ValueError(f"{where}: n_uavs = {p.n_uavs} is over MAX_UAVS = {MAX_UAVS} (a "
                         "learner's memory grows as N^2: a network of 3 N inputs and a "
                         "replay memory per UAV)")
    b = env_lower_bounds(p)
    if b["box"] > LATTICE_MAX_POINTS:
        raise ValueError(f"{where}: the lattice of delta = {p.delta} m over a cell of radius "
                         f"{p.cell_radius} m would span at least {b['box']:.3g} candidate "
                         f"points per UAV, over LATTICE_MAX_POINTS = {LATTICE_MAX_POINTS:,} "
                         "(u2dmarkov.game.lattice); use a coarser delta or a smaller cell_radius")
    if b["table_bytes"] > ENV_MAX_TABLE_BYTES:
        raise ValueError(f"{where}: the env's per-move tables would need at least "
                         f"{b['table_bytes'] / 2 ** 30:.3g} GiB (n_uavs = {p.n_uavs}, t_trans = "
                         f"{p.t_trans}, >= {b['points']:.0f} lattice points per UAV), over "
                         f"ENV_MAX_TABLE_BYTES = {ENV_MAX_TABLE_BYTES / 2 ** 30:.0f} GiB "
                         "(u2dmarkov.game.env); use fewer UAVs, a shorter t_trans, a coarser "
                         "delta or a smaller cell_radius")


# --------------------------------------------------------------------------- the spec
@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep spec (module docstring); build it with :meth:`from_dict` or
    :func:`load_spec`.

    Attributes
    ----------
    algos, seeds, topology_seeds : tuple
    episodes, max_cycles : int
    budget : int
        ``episodes * max_cycles`` environment steps per run.
    params : dict
        The fixed Params fields given (the others: defaults).
    cross : dict
        ``name -> tuple of values``, in the spec's order.
    hidden, lr : int, float or None
    exploitability : bool
    eval_every : int or None
    invalid_action, observation : str
        The env's options (:class:`u2dmarkov.game.env.LatticeEnv`), default ``"raise"``
        and ``"joint"``.
    """

    algos: tuple
    seeds: tuple
    topology_seeds: tuple
    episodes: int
    max_cycles: int
    params: dict
    cross: dict
    hidden: int | None = None
    lr: float | None = None
    exploitability: bool = False
    eval_every: int | None = None
    invalid_action: str = "raise"
    observation: str = "joint"

    @property
    def budget(self) -> int:
        """Environment steps per run."""
        return self.episodes * self.max_cycles

    @classmethod
    def from_dict(cls, data, where="spec") -> "SweepSpec":
        """Validate a spec table; every error is a ``ValueError`` ``"<where>: <key> ..."``
        (a ``TypeError`` if ``data`` is no table at all).

        Examples
        --------
        >>> s = SweepSpec.from_dict({"algos": ["dqn", "hover"], "seeds": 2,
        ...                          "topology_seeds": [0], "budget": 60, "max_cycles": 30,
        ...                          "cross": {"n_subchannels": [1, 2]}})
        >>> s.episodes, len(s.runs()), s.runs()[0].key
        (2, 6, 'dqn-t0-s0-n_subchannels=1')
        >>> SweepSpec.from_dict({"algos": ["dqn"], "seeds": 1, "topology_seeds": 1,
        ...                      "episodes": 5, "sedes": 3})
        Traceback (most recent call last):
        ...
        ValueError: spec: sedes is not a spec key; allowed: algos, seeds, topology_seeds, budget, episodes, max_cycles, hidden, lr, exploitability, eval_every, invalid_action, observation, cross, params
        """
        as_table(data, where, "a table (dict) of spec keys")
        with file_values():
            _check_keys(data, where)
            algos = as_choices(data["algos"], f"{where}: algos", SWEEP_ALGOS)
            seeds = as_seed_list(data["seeds"], f"{where}: seeds", MAX_RUNS,
                                 why="MAX_RUNS runs in all")
            tops = as_seed_list(data["topology_seeds"], f"{where}: topology_seeds", MAX_RUNS,
                                why="MAX_RUNS runs in all")
            episodes, max_cycles = _episodes(data, where)
            learner = _learner_settings(data, where)
            learner.update(_env_options(data, where))
            params = _fixed_params(data, where)
            cross = _cross(data, params, where)
        spec = cls(algos, seeds, tops, episodes, max_cycles, params, cross, **learner)
        spec._check_combinations(where)
        return spec

    def _check_combinations(self, where):
        """Every crossed Params combination is valid; the number of runs is bounded."""
        from ..model.scenario import params_from

        n_runs = self.n_runs
        if n_runs > MAX_RUNS:
            raise ValueError(f"{where}: the spec expands to {n_runs:,} runs, over MAX_RUNS = "
                             f"{MAX_RUNS:,}; split it")
        checked = set()
        for combo in self._param_combos():
            label = (f"{where}: cross {', '.join(f'{k}={v!r}' for k, v in combo.items())}"
                     if combo else f"{where}: params")
            p = params_from({**self.params, **combo}, label)
            size = (p.n_uavs, p.cell_radius, p.delta, p.h_min, p.h_max, p.t_trans)
            if size not in checked:
                checked.add(size)
                _check_env_size(p, label)

    def _param_combos(self):
        names = [k for k in self.cross if k not in CROSS_LEARNER_KEYS]
        for values in itertools.product(*(self.cross[k] for k in names)):
            yield dict(zip(names, values))

    @property
    def n_runs(self) -> int:
        """Number of runs, without listing them."""
        per = len(self.topology_seeds) * math.prod(len(v) for v in self.cross.values())
        n_seeded = sum(a not in DETERMINISTIC_ALGOS for a in self.algos)
        return per * (n_seeded * len(self.seeds) + len(self.algos) - n_seeded)

    def runs(self) -> list:
        """Every run of the spec, grouped by topology and Params combination (the order
        they are submitted in: a worker's cached env serves consecutive runs)."""
        learner_names = [k for k in self.cross if k in CROSS_LEARNER_KEYS]
        out = []
        for t in self.topology_seeds:
            for combo in self._param_combos():
                for lvals in itertools.product(*(self.cross[k] for k in learner_names)):
                    cross = {**combo, **dict(zip(learner_names, lvals))}
                    cross = tuple((k, cross[k]) for k in self.cross)      # spec order
                    for algo in self.algos:
                        seeds = (None,) if algo in DETERMINISTIC_ALGOS else self.seeds
                        out += [Run(algo, s, t, cross) for s in seeds]
        return out

    def fixed(self) -> dict:
        """What makes rows of two specs comparable (stored in ``spec.json``)."""
        return {"version": SPEC_VERSION, "params": dict(sorted(self.params.items())),
                "episodes": self.episodes, "max_cycles": self.max_cycles,
                "hidden": self.hidden, "lr": self.lr, "exploitability": self.exploitability,
                "eval_every": self.eval_every, "cross_keys": list(self.cross),
                "uav_columns": self.max_uavs, **self.env_options()}

    def env_options(self) -> dict:
        """The env options that differ from the defaults (so that a spec without them keeps
        the ``spec.json`` it had): ``invalid_action``, ``observation``."""
        return {k: getattr(self, k) for k, default in ENV_OPTION_DEFAULTS.items()
                if getattr(self, k) != default}

    @property
    def max_uavs(self) -> int:
        """The largest ``n_uavs`` of the sweep (the number of per-UAV columns)."""
        return max(Params.from_dict({**self.params, **c}).n_uavs for c in self._param_combos())

    def to_dict(self) -> dict:
        """The spec as a table (:meth:`from_dict` of it gives it back)."""
        d = {"algos": list(self.algos), "seeds": list(self.seeds),
             "topology_seeds": list(self.topology_seeds), "episodes": self.episodes,
             "max_cycles": self.max_cycles, "exploitability": self.exploitability,
             "params": dict(self.params), "cross": {k: list(v) for k, v in self.cross.items()}}
        for k in ("hidden", "lr", "eval_every"):
            if getattr(self, k) is not None:
                d[k] = getattr(self, k)
        return {**d, **self.env_options()}

    def columns(self) -> list:
        """The columns of ``runs.csv`` (docs/data.md)."""
        return (["key", "algo", "seed", "topology_seed", "run_seed", *self.cross,
                 "episodes", "budget", "status", "total_utility"]
                + [f"utility_uav_{i}" for i in range(self.max_uavs)]
                + ["exploitability", "train_seconds", "seconds", "cpu_seconds"])


def load_spec(path) -> SweepSpec:
    """Read and validate a ``.toml`` or ``.json`` spec file (UTF-8); errors name the file
    and the key.  A key given twice in one table is refused (TOML refuses it itself; a JSON
    file is parsed by :func:`u2dmarkov.util.checks.parse_json`, which refuses it too)."""
    from ..model.scenario import load_scenario

    where = f"spec {str(path)!r}"
    return SweepSpec.from_dict(load_scenario(path, SPEC_KEYS), where)


# --------------------------------------------------------------------------- runs
def run_seed(identity: dict) -> int:
    """The learner seed of a run: 32 bits of ``SeedSequence(sha256(JSON of identity))``.

    A pure function of the identity (sorted keys), so independent of the sweep's order,
    size or executor.  32 bits: an integer below 2^53 survives every reader that turns a
    column with empty cells into floats (pandas does), and collisions between runs would
    not matter (seeds need not be distinct, only fixed).

    Examples
    --------
    >>> run_seed({"algo": "dqn", "seed": 0}) == run_seed({"seed": 0, "algo": "dqn"})
    True
    >>> run_seed({"algo": "dqn", "seed": 0}) != run_seed({"algo": "dqn", "seed": 1})
    True
    """
    digest = hashlib.sha256(json.dumps(identity, sort_keys=True).encode("utf-8")).digest()
    ss = np.random.SeedSequence(int.from_bytes(digest, "little"))
    return int(ss.generate_state(1, np.uint32)[0])


@dataclass(frozen=True)
class Run:
    """One run of a sweep: ``algo``, ``seed`` (None for deterministic algos),
    ``topology_seed`` and the crossed values ``((name, value), ...)``."""

    algo: str
    seed: int | None
    topology_seed: int
    cross: tuple = ()

    @property
    def key(self) -> str:
        """``<algo>-t<topology_seed>[-s<seed>][-<name>=<value>...]``: a file-name-safe id."""
        parts = [self.algo, f"t{self.topology_seed}"]
        if self.seed is not None:
            parts.append(f"s{self.seed}")
        parts += [f"{k}={_value_text(v)}" for k, v in self.cross]
        return "-".join(parts)

    @property
    def identity(self) -> dict:
        return {"algo": self.algo, "seed": self.seed, "topology_seed": self.topology_seed,
                "cross": dict(self.cross)}

    @property
    def run_seed(self) -> int | None:
        """The learner's seed (:func:`run_seed`), None for deterministic algos."""
        return None if self.seed is None else run_seed(self.identity)

    def task(self, spec: SweepSpec) -> dict:
        """The picklable description a worker runs
        (:func:`u2dmarkov.runs.execute.run_task`)."""
        cross = dict(self.cross)
        params = {**spec.params, **{k: v for k, v in cross.items()
                                    if k not in CROSS_LEARNER_KEYS}}
        hidden = cross.get("hidden", spec.hidden)
        lr = cross.get("lr", spec.lr)
        return {"key": self.key, "algo": self.algo, "seed": self.seed,
                "run_seed": self.run_seed, "topology_seed": self.topology_seed,
                "cross": cross, "params": params, "max_cycles": spec.max_cycles,
                "episodes": spec.episodes,
                "hidden": hidden if self.algo in _HIDDEN_ALGOS else None,
                "lr": lr if self.algo in _LR_ALGOS else None,
                "exploitability": spec.exploitability, "eval_every": spec.eval_every,
                "env_options": spec.env_options()}
