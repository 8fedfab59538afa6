"""Sweeps: many learner runs from one spec, on any ``concurrent.futures`` executor, resumable.

A **spec** (a TOML or JSON file, or the same table as a dict) names what to cross::

    algos = ["dqn", "shared_dqn", "vdn", "pg", "iql", "hover", "to-target"]
    seeds = 5                       # or a list [0, 1, 2, 3, 4]: the learners' replicates
    topology_seeds = [0, 1, 2]      # devices and targets: LatticeEnv.random(params, seed=t)
    budget = 3000                   # environment steps per run (or: episodes = 100)
    max_cycles = 30                 # episode length C
    exploitability = true           # optional (default false): ~N exact solves per run
    eval_every = 10                 # optional: greedy evaluation every 10 episodes (curves)
    hidden = 3                      # optional: DQN/PG hidden preset Z; lr = 1e-3 likewise
    invalid_action = "raise"        # optional, the env's options (LatticeEnv): "raise" or
    observation = "joint"           #   "hover"; "joint" (the paper's) or "local"
    [cross]                         # optional: lists crossed with everything above
    n_subchannels = [1, 2, 3, 4, 5] # any Params field, or hidden / lr
    [params]                        # fixed Params fields (the rest: Table III)
    n_uavs = 10

Every key is validated before any work (:func:`load_spec`, :class:`SweepSpec`); a bad key is
one ``ValueError`` naming it.  A **run** is one (algo, seed, topology seed, crossed values);
its **key** (``dqn-t0-s1-n_subchannels=2``) names it in ``runs.csv`` and ``runs/<key>/``.

Outputs in the sweep folder ``DIR`` (``docs/data.md`` lists the columns):

* ``runs.csv`` -- one row per finished run, appended as each run ends.  Only the process
  that runs :func:`run_sweep` writes it, under an exclusive lock (``.runs.lock``), as a whole
  new file renamed over the old one (:mod:`u2dmarkov.util.files`): a reader, a crash or a
  ``kill -9`` never sees a partial row, and two sweeps into one folder at once lose no row
  and duplicate none (they may both do the same run; the first row stays).
* ``runs/<key>/curve.csv`` -- for the learners, the training curve and the greedy
  evaluations (``eval_every``), written before the run's row.
* ``spec.json`` -- what makes the rows comparable: the fixed settings (params, episodes,
  max_cycles, learner settings, exploitability, eval_every, the names of the crossed
  keys).  A rerun into the folder skips the runs whose key is in ``runs.csv``, so a sweep
  survives interruption and can grow (more seeds, algos, topologies or crossed values); a
  spec whose fixed settings differ is refused, naming them (use another folder).

Decisions:

* **Seeds.**  A learner's seed is ``run_seed``, 32 bits of
  ``SeedSequence(sha256(identity))`` (exact in any float64 reader), the identity being the JSON of (algo, seed, topology
  seed, crossed values): the same run gets the same seed whatever else the sweep holds and
  whichever executor or worker runs it (tested: a sweep and a sub-sweep give equal rows).
  The row records ``run_seed``: ``u2dmarkov train --algo A --seed RUN_SEED --topology-seed T
  --episodes E`` repeats a run.  The topology uses ``topology_seed`` itself, so every algo
  and seed of a topology sees the same devices and targets (paired comparisons).
* **Deterministic algos** (``vi``, ``hover``, ``to-target``, ``coop-ascent``,
  ``coop-bound``) ignore seeds: they run once per topology and crossed values, with an
  empty ``seed`` and ``run_seed``.
* **References.**  ``coop-ascent`` is :func:`u2dmarkov.game.equilibrium.cooperative_ascent`
  started from fly-to-target's joint trajectory (so it never ends below fly-to-target),
  at most :data:`COOP_ROUNDS` rounds: a feasible joint trajectory, so its row has
  utilities and (with ``exploitability``) an exploitability like any joint policy.
  ``coop-bound`` is :func:`u2dmarkov.game.equilibrium.cooperative_upper_bound` with that
  ascent's total as the step target: only a total (``total_utility`` = the bound), its
  per-UAV utilities and exploitability empty.  Both train for nothing
  (``episodes = budget = 0``).  Adding them to a finished sweep's spec keeps its rows
  valid (the algos are not part of ``spec.json``'s fixed settings): a rerun runs only
  them.
* **Budget.**  ``budget`` is in environment steps and must be a whole number of episodes
  (``episodes = budget / max_cycles``), the same for every learner, so learners are
  compared at equal budgets (:func:`train_run`); ``vi`` reads ``episodes`` as its maximum
  number of best-response rounds (:func:`u2dmarkov.learn.training.solve_exact`); the fixed
  policies train for nothing (their rows say ``episodes = budget = 0``).  ``hidden``
  applies to the DQN family (``dqn``, ``shared_dqn``, ``vdn``) and PG, ``lr`` to those and
  IQL (its step ``alpha``); unset: the learner's default
  (:func:`u2dmarkov.learn.training.learner_config`).  Crossed, they multiply the runs of every algo like any crossed key (an IQL
  run per ``hidden`` value is one more replicate).
* **Divergence.**  A run whose training diverges (``ArithmeticError``) is a result: its row
  has ``status = "diverged"`` and empty utilities.  Any other exception stops the sweep
  (:class:`SweepRunError`, naming the run); the rows written so far stay.
* **Workers.**  Each run pins BLAS to one thread (threadpoolctl), so a worker is one core
  and results do not depend on the thread count (the DQN is bit-reproducible only at a
  fixed count).  A worker keeps the env of its last :data:`WORKER_CACHE_TOPOLOGIES`
  topologies with every move table filled once (:meth:`LatticeEnv.precompute`) and shares
  them across ``n_subchannels`` (:func:`u2dmarkov.learn.training.with_subchannels`); runs are
  submitted grouped by topology.  The cache is per thread (an env is stateful), so
  executors that run tasks in threads (dask workers with ``--nthreads 2``, a
  ``ThreadPoolExecutor``) stay correct, at one cache per thread.  Results do not depend on what a worker ran before
  (cached and fresh tables agree to the last bit: ``tests/test_env.py``).

References
----------
docs/sweeps.md (the guide, with ``examples/sweep.toml``); docs/data.md (``runs.csv``).
"""
from __future__ import annotations

import csv
import dataclasses
import hashlib
import io
import itertools
import json
import math
import os
import re
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..model.params import Params

__all__ = ["SPEC_KEYS", "CROSS_LEARNER_KEYS", "FIXED_POLICIES", "REFERENCES",
           "DETERMINISTIC_ALGOS",
           "SWEEP_ALGOS", "RUNS", "SPEC_FILE", "RUNS_DIR", "CURVE", "SPEC_VERSION",
           "WORKER_CACHE_TOPOLOGIES", "COOP_ROUNDS", "SweepSpec", "Run", "SweepReport",
           "MAX_RUNS", "SweepRunError", "load_spec", "run_seed", "run_sweep", "run_task", "train_run",
           "read_runs", "finished_keys"]

#: The keys a spec may hold.
SPEC_KEYS = ("algos", "seeds", "topology_seeds", "budget", "episodes", "max_cycles",
             "hidden", "lr", "exploitability", "eval_every", "invalid_action", "observation",
             "cross", "params")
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
RUNS, SPEC_FILE, RUNS_DIR, CURVE = "runs.csv", "spec.json", "runs", "curve.csv"
_LOCK = ".runs.lock"
#: Version of the ``spec.json`` layout and of the ``runs.csv`` columns.
SPEC_VERSION = 1
#: Topologies whose env (tables filled, ~95 MB at N = 10) a worker keeps.
WORKER_CACHE_TOPOLOGIES = 2
#: Most rounds of the ``coop-ascent`` reference (``cooperative_ascent``'s default).
COOP_ROUNDS = 20
#: Learners whose hidden preset / learning rate the spec sets (see the module docstring).
_HIDDEN_ALGOS = ("dqn", "shared_dqn", "vdn", "pg")
_LR_ALGOS = _HIDDEN_ALGOS + ("iql",)
#: Crossed string values must be usable in a run key and a folder name.
_SAFE_VALUE = re.compile(r"^[A-Za-z0-9_.+-]+$")
#: Most runs one spec may expand to (a typo in a list should not queue a million runs).
MAX_RUNS = 100_000


# --------------------------------------------------------------------------- the spec
def _fail(where, key, message):
    raise ValueError(f"{where}: {key} {message}")


def _is_int(v):
    return isinstance(v, int) and not isinstance(v, bool)


def _is_real(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _seed_list(value, where, key):
    if _is_int(value):
        if value < 1:
            _fail(where, key, f"must be a count >= 1 or a list of integers >= 0, got {value}")
        return tuple(range(value))
    if (not isinstance(value, list) or not value
            or not all(_is_int(v) and v >= 0 for v in value)):
        _fail(where, key, f"must be a count >= 1 or a non-empty list of integers >= 0, got "
                          f"{value!r}")
    if len(set(value)) != len(value):
        _fail(where, key, f"has repeated values: {value!r}")
    return tuple(value)


def _check_hidden(v, where, key):
    from ..learn.dqn import HIDDEN_PRESETS

    if not _is_int(v) or v not in HIDDEN_PRESETS:
        _fail(where, key, f"must be a hidden-layer preset, one of {sorted(HIDDEN_PRESETS)}, "
                          f"got {v!r}")
    return v


def _check_lr(v, where, key):
    from ..util.checks import LR_MAX

    if not _is_real(v) or not 0 < v <= LR_MAX:
        _fail(where, key, f"must be a learning rate in (0, {LR_MAX:g}], got {v!r}")
    return float(v)


def _env_options(data, where):
    """The spec's env options ``{"invalid_action", "observation"}``, validated (defaults: the
    first allowed value, the env's own default)."""
    from ..game.env import INVALID_ACTIONS
    from ..game.observations import OBSERVATIONS

    out = {}
    for key, allowed in (("invalid_action", INVALID_ACTIONS), ("observation", OBSERVATIONS)):
        value = out[key] = data.get(key, allowed[0])
        if value not in allowed:
            _fail(where, key, f"must be one of {', '.join(allowed)}, got {value!r}")
    return out


def _value_text(v):
    return repr(v) if isinstance(v, float) else str(v)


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
        The env's options (:class:`u2dmarkov.game.env.LatticeEnv`), default "raise" and
        "joint".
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
        """Validate a spec table; every error is a ``ValueError`` ``"<where>: <key> ..."``.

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
        from ..game.env import DEFAULT_MAX_CYCLES
        from ..model.scenario import params_from

        if not isinstance(data, dict):
            raise TypeError(f"{where}: a spec must be a table (dict) of keys, got "
                            f"{type(data).__name__}")
        for key in data:
            if key not in SPEC_KEYS:
                _fail(where, key, f"is not a spec key; allowed: {', '.join(SPEC_KEYS)}")
        for key in ("algos", "seeds", "topology_seeds"):
            if key not in data:
                _fail(where, key, "is missing (required: algos, seeds, topology_seeds and "
                                  "budget or episodes)")
        algos = data["algos"]
        if (not isinstance(algos, list) or not algos
                or not all(isinstance(a, str) for a in algos)):
            _fail(where, "algos", f"must be a non-empty list of names from "
                                  f"{', '.join(SWEEP_ALGOS)}, got {algos!r}")
        bad = [a for a in algos if a not in SWEEP_ALGOS]
        if bad:
            _fail(where, "algos", f"has unknown algo(s) {bad}; allowed: {', '.join(SWEEP_ALGOS)}")
        if len(set(algos)) != len(algos):
            _fail(where, "algos", f"has repeated values: {algos!r}")
        seeds = _seed_list(data["seeds"], where, "seeds")
        tops = _seed_list(data["topology_seeds"], where, "topology_seeds")
        max_cycles = data.get("max_cycles", DEFAULT_MAX_CYCLES)
        if not _is_int(max_cycles) or max_cycles < 1:
            _fail(where, "max_cycles", f"must be an integer >= 1, got {max_cycles!r}")
        if ("budget" in data) == ("episodes" in data):
            _fail(where, "budget", "or episodes: give exactly one (budget in environment "
                                   "steps, episodes in episodes)")
        if "budget" in data:
            b = data["budget"]
            if not _is_int(b) or b < max_cycles or b % max_cycles:
                _fail(where, "budget", f"must be a whole number of episodes of max_cycles = "
                                       f"{max_cycles} steps (a multiple >= {max_cycles}), "
                                       f"got {b!r}")
            episodes = b // max_cycles
        else:
            episodes = data["episodes"]
            if not _is_int(episodes) or episodes < 1:
                _fail(where, "episodes", f"must be an integer >= 1, got {episodes!r}")
        hidden = data.get("hidden")
        if hidden is not None:
            hidden = _check_hidden(hidden, where, "hidden")
        lr = data.get("lr")
        if lr is not None:
            lr = _check_lr(lr, where, "lr")
        expl = data.get("exploitability", False)
        if not isinstance(expl, bool):
            _fail(where, "exploitability", f"must be true or false, got {expl!r}")
        eval_every = data.get("eval_every")
        if eval_every is not None and (not _is_int(eval_every) or eval_every < 1):
            _fail(where, "eval_every", f"must be an integer >= 1, got {eval_every!r}")
        env_options = _env_options(data, where)
        params = data.get("params", {})
        if not isinstance(params, dict):
            _fail(where, "params", "must be a table of Params fields")
        params_from(params, f"{where}: params")
        cross = data.get("cross", {})
        if not isinstance(cross, dict):
            _fail(where, "cross", "must be a table name -> list of values")
        fields = {f.name for f in dataclasses.fields(Params)}
        out = {}
        for name, values in cross.items():
            key = f"cross.{name}"
            if name not in fields and name not in CROSS_LEARNER_KEYS:
                _fail(where, key, f"is neither a Params field nor one of "
                                  f"{', '.join(CROSS_LEARNER_KEYS)}")
            if name in params or (name in CROSS_LEARNER_KEYS and data.get(name) is not None):
                _fail(where, key, "is also given as a fixed value; give it in one place")
            if (not isinstance(values, list) or not values or not all(
                    _is_real(v) or isinstance(v, str) for v in values)):
                _fail(where, key, f"must be a non-empty list of numbers or strings, got "
                                  f"{values!r}")
            if len({json.dumps(v) for v in values}) != len(values):
                _fail(where, key, f"has repeated values: {values!r}")
            for v in values:
                if isinstance(v, str) and not _SAFE_VALUE.match(v):
                    _fail(where, key, f"value {v!r} must be letters, digits and _ . + - only "
                                      "(it names run folders)")
                if name == "hidden":
                    _check_hidden(v, where, key)
                elif name == "lr":
                    _check_lr(v, where, key)
            out[name] = tuple(float(v) if name == "lr" else v for v in values)
        spec = cls(tuple(algos), seeds, tops, int(episodes), int(max_cycles), dict(params),
                   out, hidden, lr, expl, eval_every, **env_options)
        spec._check_combinations(where)
        return spec

    def _check_combinations(self, where):
        """Every crossed Params combination is valid; the number of runs is bounded."""
        from ..model.scenario import params_from

        n_runs = self.n_runs
        if n_runs > MAX_RUNS:
            raise ValueError(f"{where}: the spec expands to {n_runs:,} runs, over MAX_RUNS = "
                             f"{MAX_RUNS:,}; split it")
        for combo in self._param_combos():
            params_from({**self.params, **combo},
                        f"{where}: cross {', '.join(f'{k}={v!r}' for k, v in combo.items())}")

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
        """The env options that differ from the defaults (so a spec without them keeps the
        ``spec.json`` it had): ``invalid_action``, ``observation``."""
        return {k: getattr(self, k) for k, default in (("invalid_action", "raise"),
                                                       ("observation", "joint"))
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
    and the key."""
    from ..model.scenario import load_scenario

    return SweepSpec.from_dict(load_scenario(path, SPEC_KEYS), f"spec {str(path)!r}")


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
        """The picklable description a worker runs (:func:`run_task`)."""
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


# --------------------------------------------------------------------------- the run
def train_run(env, algo, episodes, seed, *, hidden=None, lr=None, eval_every=None):
    """Train ``algo`` on ``env`` and evaluate it greedily: ``(evaluation, curve, seconds)``.

    The one place where a sweep calls the learners: :func:`u2dmarkov.learn.training.train` on a
    budget of ``episodes * env.max_cycles`` environment steps with
    :func:`~u2dmarkov.learn.training.learner_config`'s configuration (``hidden``, ``lr``), so a
    row is repeated by ``u2dmarkov train`` with the row's ``run_seed``; ``vi`` is
    :func:`~u2dmarkov.learn.training.solve_exact` with ``episodes`` best-response rounds at most.
    ``evaluation`` is a :class:`u2dmarkov.game.policies.Evaluation` (for the references an
    object with its ``total_utility``, ``utilities`` and ``trajectory``: :func:`_reference`);
    ``curve`` ``None`` (fixed policies, references, ``vi``) or a dict of equal-length
    lists ``episode``, ``env_steps``, ``train_total`` (total discounted return of each
    training episode, with exploration) and ``greedy_total`` (the greedy total utility after that episode where evaluated,
    every ``eval_every`` episodes and at the end, else NaN); ``seconds`` the training's
    wall time.
    """
    from ..game.policies import evaluate, hover_policy, to_target_policy

    if algo in FIXED_POLICIES:
        make = hover_policy if algo == "hover" else to_target_policy
        return evaluate(env, make(env)), None, 0.0
    if algo in REFERENCES:
        t0 = time.perf_counter()
        ref = _reference(env, algo)
        return ref, None, time.perf_counter() - t0
    from ..learn.training import learner_config, solve_exact, train

    if algo == "vi":
        t0 = time.perf_counter()
        exact = solve_exact(env, max_rounds=episodes)
        seconds = time.perf_counter() - t0
        return evaluate(env, exact.policy), None, seconds
    budget = episodes * env.max_cycles
    res = train(learner_config(algo, budget, hidden=hidden, lr=lr), env, budget, seed,
                eval_every=None if eval_every is None else eval_every * env.max_cycles)
    greedy = np.full(res.episodes, np.nan)
    greedy[np.asarray(res.eval_steps) // env.max_cycles - 1] = res.eval_total
    ep = np.arange(1, res.episodes + 1)
    curve = {"episode": ep.tolist(), "env_steps": np.cumsum(res.lengths).tolist(),
             "train_total": res.total_discounted.astype(float).tolist(),
             "greedy_total": greedy.tolist()}
    return res.evaluation, curve, res.seconds


@dataclass(frozen=True)
class _Joint:
    """A reference's outcome: ``total_utility``, ``utilities`` (N,) (NaN for a bound) and
    ``trajectory`` (C + 1, N, 3) (None for a bound)."""

    total_utility: float
    utilities: np.ndarray
    trajectory: np.ndarray | None


def _reference(env, algo) -> _Joint:
    """``coop-ascent`` (from fly-to-target) or ``coop-bound`` (module docstring)."""
    from ..game.equilibrium import cooperative_ascent, cooperative_upper_bound
    from ..game.policies import evaluate, to_target_policy

    ascent = cooperative_ascent(env, max_rounds=COOP_ROUNDS,
                                init=evaluate(env, to_target_policy(env)))
    if algo == "coop-ascent":
        return _Joint(ascent.total_utility, np.asarray(ascent.utilities, dtype=float),
                      ascent.team_trajectory)
    bound = cooperative_upper_bound(env, lower=ascent.total_utility)
    return _Joint(bound.upper_bound, np.full(env.n_uavs, math.nan), None)


_LOCAL = threading.local()     # an env is stateful: one cache per thread (dask's threads)


def _worker_envs() -> OrderedDict:
    if not hasattr(_LOCAL, "envs"):
        _LOCAL.envs = OrderedDict()
    return _LOCAL.envs


def _worker_env(task):
    """The worker's env for a task: one per topology (tables filled once), a view per K."""
    from ..game.env import LatticeEnv
    from ..learn.training import with_subchannels

    cache = _worker_envs()
    params = Params.from_dict(task["params"])
    options = task.get("env_options", {})
    base_key = json.dumps([task["topology_seed"], task["max_cycles"],
                           params.replace(n_subchannels=1).to_dict(), options], sort_keys=True)
    entry = cache.get(base_key)
    if entry is None:
        base = LatticeEnv.random(params, seed=task["topology_seed"],
                                 max_cycles=task["max_cycles"], **options)
        base.precompute()
        entry = {"base": base, "by_k": {}}
        cache[base_key] = entry
        while len(cache) > WORKER_CACHE_TOPOLOGIES:
            cache.popitem(last=False)
    cache.move_to_end(base_key)
    k = params.n_subchannels
    env = entry["by_k"].get(k)
    if env is None:
        env = entry["by_k"][k] = with_subchannels(entry["base"], k)
    return env


def run_task(task: dict) -> dict:
    """Run one task (:meth:`Run.task`) in a worker; returns ``{"key", "row", "curve"}`` with
    ``row`` the run's values by column.

    Pins the process's BLAS to one thread and leaves it so (a worker is one core; a
    context that restored the count on exit would unpin a run still going in another
    thread of the same worker)."""
    from threadpoolctl import threadpool_limits

    t0, c0 = time.perf_counter(), time.process_time()
    no_training = task["algo"] in FIXED_POLICIES + REFERENCES
    episodes = 0 if no_training else task["episodes"]
    threadpool_limits(limits=1)
    env = _worker_env(task)
    try:
        ev, curve, train_seconds = train_run(
            env, task["algo"], task["episodes"], task["run_seed"], hidden=task["hidden"],
            lr=task["lr"], eval_every=task["eval_every"])
    except ArithmeticError:
        ev, curve, train_seconds, status = None, None, math.nan, "diverged"
    else:
        status = "ok"
    from ..game.equilibrium import exploitability

    trajectory = getattr(ev, "trajectory", None)
    expl = (exploitability(env, trajectory).exploitability
            if trajectory is not None and task["exploitability"] else math.nan)
    row = {"key": task["key"], "algo": task["algo"], "seed": task["seed"],
           "topology_seed": task["topology_seed"], "run_seed": task["run_seed"],
           **task["cross"], "episodes": episodes, "budget": episodes * task["max_cycles"],
           "status": status,
           "total_utility": ev.total_utility if ev is not None else math.nan,
           **{f"utility_uav_{i}": (float(u) if ev is not None else math.nan)
              for i, u in enumerate(ev.utilities if ev is not None else
                                    [math.nan] * env.n_uavs)},
           "exploitability": expl, "train_seconds": train_seconds,
           "seconds": time.perf_counter() - t0, "cpu_seconds": time.process_time() - c0}
    return {"key": task["key"], "row": row, "curve": curve}


# --------------------------------------------------------------------------- the folder
def _cell(v):
    if v is None:
        return ""
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return str(v)


def _csv_line(values) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(values)
    return buf.getvalue()


def finished_keys(path, header=None) -> set:
    """The run keys in a ``runs.csv`` (empty if there is none); with ``header``, a
    ``ValueError`` if the file's columns differ from it."""
    path = Path(path)
    if not path.is_file():
        return set()
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        return set()
    if header is not None and rows[0] != list(header):
        extra = [c for c in rows[0] if c not in header]
        missing = [c for c in header if c not in rows[0]]
        raise ValueError(f"{str(path)!r} has other columns than this spec writes (extra "
                         f"{extra}, missing {missing}, or another order); use another --out")
    return {r[0] for r in rows[1:] if r}


class _Lock:
    """An exclusive ``flock`` on ``DIR/.runs.lock`` (released by the kernel if the holder
    dies)."""

    def __init__(self, folder):
        self.path = Path(folder) / _LOCK

    def __enter__(self):
        import fcntl

        self.fh = open(self.path, "a+b")
        fcntl.flock(self.fh, fcntl.LOCK_EX)
        return self

    def __exit__(self, *exc):
        import fcntl

        fcntl.flock(self.fh, fcntl.LOCK_UN)
        self.fh.close()
        return False


def _append_row(out, header, row) -> bool:
    """Append one row to ``out/runs.csv`` under the lock, as a new file renamed over the old;
    False (nothing written) if the key is already there."""
    from ..util.files import atomic_write_bytes

    path = out / RUNS
    with _Lock(out):
        old = path.read_bytes() if path.is_file() else b""
        if not old:
            old = _csv_line(header).encode("utf-8")
        if row["key"] in finished_keys(path, header):
            return False
        line = _csv_line([_cell(row.get(c)) for c in header]).encode("utf-8")
        atomic_write_bytes(path, old + line)
    return True


def _write_curve(out, key, curve):
    from ..util.files import atomic_write_text

    folder = out / RUNS_DIR / key
    folder.mkdir(parents=True, exist_ok=True)
    cols = list(curve)
    lines = [_csv_line(cols)] + [_csv_line([_cell(float(v)) if c.endswith("total")
                                            else str(v) for c, v in zip(cols, vals)])
                                 for vals in zip(*(curve[c] for c in cols))]
    atomic_write_text(folder / CURVE, "".join(lines))


def _check_spec_file(out, spec):
    """Write ``spec.json`` for a new folder; refuse a spec whose fixed part differs."""
    from ..util.files import atomic_write_text

    path = out / SPEC_FILE
    want = spec.fixed()
    if path.is_file():
        try:
            have = json.loads(path.read_bytes().decode("utf-8"))["fixed"]
        except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"{str(path)!r} is not a sweep's spec.json ({exc}); use another "
                             "--out") from None
        diff = sorted(k for k in set(want) | set(have) if want.get(k) != have.get(k))
        if diff:
            detail = "; ".join(f"{k}: folder {have.get(k)!r}, spec {want.get(k)!r}"
                               for k in diff)
            raise ValueError(f"{str(out)!r} holds a sweep whose rows are not comparable with "
                             f"this spec ({detail}); use another --out, or the folder's spec")
        return
    from ..util.version import __version__

    atomic_write_text(path, json.dumps({"format": "u2dmarkov.sweep", "fixed": want,
                                        "spec": spec.to_dict(), "u2dmarkov": __version__},
                                       indent=1))


class SweepRunError(RuntimeError):
    """A run of a sweep raised (other than diverging): ``.key`` names it."""

    def __init__(self, key, exc):
        super().__init__(f"run {key} failed: {type(exc).__name__}: {exc}")
        self.key = key


@dataclass(frozen=True)
class SweepReport:
    """What :func:`run_sweep` did: ``total`` runs in the spec, ``skipped`` (already in
    ``runs.csv``), ``done`` (run now), the folder ``out``."""

    total: int
    skipped: int
    done: int
    out: Path


def run_sweep(spec, out, executor=None, *, progress=False, on_result=None) -> SweepReport:
    """Run every run of ``spec`` not yet in ``out/runs.csv`` (module docstring).

    Parameters
    ----------
    spec : SweepSpec, dict or path
        A spec, its table, or a ``.toml``/``.json`` file.
    out : path
        The sweep folder (created; checked before any work).
    executor : concurrent.futures.Executor, optional
        Where the runs go (a ``ProcessPoolExecutor``, ``distributed.Client.get_executor()``,
        ...); ``None`` runs them here, one after the other.
    progress : bool
        A progress bar on stderr.
    on_result : callable, optional
        ``on_result(result)`` after each run's row is written (``result`` as returned by
        :func:`run_task`).

    Returns
    -------
    SweepReport

    Raises
    ------
    ValueError
        A bad spec, a bad folder, or a folder holding an incomparable sweep.
    SweepRunError
        A run failed (the rows of finished runs stay; a rerun resumes).
    """
    import concurrent.futures as cf

    from ..util.files import prepare_output_dir
    from ..util.progress import progress as bar_of

    if isinstance(spec, (str, os.PathLike)):
        spec = load_spec(spec)
    elif isinstance(spec, dict):
        spec = SweepSpec.from_dict(spec)
    elif not isinstance(spec, SweepSpec):
        raise TypeError(f"spec must be a SweepSpec, a dict or a path, got "
                        f"{type(spec).__name__}")
    out = prepare_output_dir(out, (RUNS, SPEC_FILE, _LOCK))
    header = spec.columns()
    _check_spec_file(out, spec)
    finished_keys(out / RUNS, header)             # refuse other columns before any work
    runs = spec.runs()
    done_keys = finished_keys(out / RUNS, header)
    todo = [r for r in runs if r.key not in done_keys]
    bar = bar_of(range(0), "sweep", total=len(todo), enable=progress)

    def record(result):
        if result["curve"] is not None:
            _write_curve(out, result["key"], result["curve"])
        _append_row(out, header, result["row"])
        bar.update(1)
        if on_result is not None:
            on_result(result)

    try:
        if executor is None:
            from threadpoolctl import threadpool_limits

            with threadpool_limits(limits=1):      # restored here when the sweep ends
                for r in todo:
                    try:
                        result = run_task(r.task(spec))
                    except Exception as exc:  # noqa: BLE001 -- named, then re-raised
                        raise SweepRunError(r.key, exc) from exc
                    record(result)
        else:
            futures = {executor.submit(run_task, r.task(spec)): r for r in todo}
            try:
                for f in cf.as_completed(futures):
                    try:
                        result = f.result()
                    except Exception as exc:  # noqa: BLE001 -- named, then re-raised
                        raise SweepRunError(futures[f].key, exc) from exc
                    record(result)
            finally:
                for f in futures:
                    f.cancel()
    finally:
        bar.close()
    return SweepReport(len(runs), len(runs) - len(todo), len(todo), out)


def read_runs(out):
    """``out/runs.csv`` as a pandas DataFrame: empty cells NaN, ``seed`` and ``run_seed``
    nullable integers (``Int64``: empty for the deterministic algos)."""
    import pandas as pd

    return pd.read_csv(Path(out) / RUNS, dtype={"key": str, "algo": str, "status": str,
                                                 "seed": "Int64", "run_seed": "Int64"})
