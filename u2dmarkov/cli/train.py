"""``u2dmarkov train``: train one learner on a seeded topology, with checkpoints and a curve.

::

    u2dmarkov train --algo dqn|shared_dqn|vdn|pg|iql|vi (--episodes E | --budget STEPS)
                    --seed S --out DIR
                    [--topology-seed T | --device X,Y --target X,Y ...] [--max-cycles C]
                    [--hidden Z] [--lr LR] [--checkpoint-every N] [--resume CHECKPOINT]
                    [Params options ...]

Writes into ``DIR`` (checked before any work; temporary files of killed runs are removed):

* ``checkpoint.npz`` -- the learner's whole training state
  (:meth:`u2dmarkov.learn.learner.Learner.save`: networks or Q tables, optimiser state, replay
  memory, generator states, counters, the history), after every ``--checkpoint-every``
  episodes and at the end; ``vi``: the optimal values, policy and trajectory (``N = 1``) or
  the iterated-best-response trajectories (``N > 1``).  Always ``np.savez`` with JSON
  metadata inside, written atomically (unique temp file + rename).
* ``checkpoint.json`` -- metadata (:data:`METADATA_VERSION`): ``run`` (algo, seeds, the
  ``budget`` in environment steps and its ``episodes`` as first planned, ``max_cycles``,
  hidden, lr, devices/targets if given, ``checkpoint_every``), every ``Params`` field, the
  learner's config, ``checkpoint_episode`` (the episodes in ``checkpoint.npz``) and, once
  finished, ``result``.  Written right after *every* checkpoint, so a run killed after a
  periodic checkpoint resumes from it.  ``checkpoint.npz`` carries the run's identity too
  (``run`` without the plan and the period, and ``Params``:
  :attr:`u2dmarkov.learn.learner.Learner.identity`), so the two files are cross-checked on
  ``--resume``.
* ``returns.csv`` -- per training episode the total and per-UAV discounted return (``vi``:
  per IBR round, or the one exact solve).
* ``training_curve.png`` -- that curve, its moving average and the final greedy utility.

Printed: the final **total utility** (sum over UAVs of the discounted return of a greedy
episode from the start positions) and, for the first ``min(N, BR_MAX_UAVS)`` UAVs, the
**best-response fraction**: the UAV's utility over the exact optimum of its own C-cycle
problem with the other UAVs following the *learned* trajectories (``solve_uav(env, i,
others=learned trajectory, horizon=C)``; for ``N = 1`` the true optimum).

Decisions:

* ``--seed`` seeds the learner; the topology (devices and targets uniform in the disc) uses
  ``--topology-seed`` (default: the same value).  ``--device``/``--target`` (repeated, one
  pair per UAV) give the topology instead; ``N`` is then their number, and
  ``--topology-seed`` (which they replace) is refused beside them.
* The budget is counted in environment steps (:mod:`u2dmarkov.learn.learner`): ``--budget STEPS``,
  or ``--episodes E`` for ``E * C`` steps (one or the other).  A budget that is not a
  multiple of ``C`` ends with the last episode cut at the budget.
* The learner is configured exactly as the reproduction layer's figures configure it
  (:func:`u2dmarkov.learn.training.learner_config` for the budget, with ``hidden``/``lr`` only,
  then :func:`u2dmarkov.learn.training.train`): the same seed, episodes and set-up give the same
  run, bit for bit, as the figure's (e.g. Fig. 8's DQN: ``--n-uavs 1 --device -350,-150
  --target 50,-200``).
* ``--hidden Z`` is a preset of :data:`u2dmarkov.learn.networks.HIDDEN_PRESETS` for the DQN family
  (default 3) and for PG's policy network (default one hidden layer of 64).  ``--lr`` is the
  DQN family's initial rate (default 1e-3), PG's Adam rate (1e-2) or IQL's step ``alpha``
  (0.5), in ``(0, LR_MAX]``; ``vi`` takes neither.
* ``--episodes`` for ``vi``: the maximum number of best-response rounds (``N > 1``);
  ``--budget``, ``--checkpoint-every`` and ``--resume`` do not apply to it.
* ``--resume`` continues any learner's run from its ``checkpoint.npz`` (periodic or final):
  bit for bit the uninterrupted run, since the learner restores its whole state and the
  config (epsilon schedule included) saved with it.  ``--episodes``/``--budget`` is the
  total (default: the first run's plan); a larger total than first planned extends the run
  with the first run's schedule (not possible after a final episode cut at the budget).
  Settings not given are taken from ``checkpoint.json``; settings given must equal it.
  ``--checkpoint-every`` is the exception: it changes no result, so a value given on
  resume replaces the stored period (and is stored for the next resume); not given, the
  stored one is kept (docs/decisions.md, D38).
* ``--resume`` reads both files field by field before any work: ``checkpoint.json``
  (:func:`read_metadata`) and the whole learner of ``checkpoint.npz``
  (:meth:`u2dmarkov.learn.learner.Learner.load`: shapes, dtypes, ranges, counters,
  generator states, sizes bounded before anything is allocated), then cross-checks them:
  the run's identity (settings and ``Params``), its seed and the learner's configuration
  must be equal in both, the checkpoint being authoritative.  Any mismatch or defect is one
  line naming the file and the field, exit status 2.
* Sizes are bounded before the environment is built
  (:func:`u2dmarkov.learn.training.check_train_sizes`): ``--n-uavs`` at most
  ``TRAIN_MAX_UAVS`` = 100, ``--max-cycles`` at most ``TRAIN_MAX_CYCLES`` = 1000, the
  budget times ``N`` at most ``TRAIN_MAX_UAV_STEPS`` = 10^8 UAV-steps, and ``vi``'s
  ``--episodes`` (best-response rounds) at most ``SOLVE_MAX_ROUNDS`` = 1000.
* A new (not resumed) run into a folder replaces the run there: its old ``checkpoint.json``
  is removed before training, so the folder never pairs one run's metadata with another's
  checkpoint.
* Training that diverges (``u2dmarkov.learn.optim.DivergenceError``, an ``ArithmeticError``) ends
  with one line on stderr and exit status 1.
"""
from __future__ import annotations

import contextlib
import json
import time
from pathlib import Path

# LR_MAX, the largest --lr, is the learning layer's bound (an Adam step moves each weight by
# about lr, and the paper's weights start below 0.45, so a step of 1 already replaces a
# network by noise; IQL's alpha is a convex weight, at most 1 by definition)
from ..util.checks import (LR_MAX, as_choice, as_in_cell, as_int, as_lr, as_real,
                           file_values, parse_json)
from .common import add_common, explicit_params, lazy_choice, output_dir, point, settings

__all__ = ["add_arguments", "run", "BR_MAX_UAVS", "CHECKPOINT", "METADATA", "RETURNS",
           "CURVE", "LR_MAX", "METADATA_VERSION", "read_metadata"]

#: Best-response fractions are computed for the first min(N, 3) UAVs (one exact C-cycle
#: solve each: seconds at the paper's sizes).
BR_MAX_UAVS = 3
CHECKPOINT, METADATA, RETURNS, CURVE = ("checkpoint.npz", "checkpoint.json", "returns.csv",
                                        "training_curve")
_FORMAT = "u2dmarkov.train"
#: Version of the ``checkpoint.json`` layout (2: ``checkpoint_episode``, planned episodes,
#: devices/targets, resolved hidden/lr; 3: ``run.budget`` in environment steps and every
#: learner resumable; 4: ``run.checkpoint_every``, and ``checkpoint.npz`` carries the run's
#: identity).  Versions 2 and 3 are read too (their budget is episodes x C if missing,
#: their period unknown: none unless given).
METADATA_VERSION = 4
_READS = (2, 3, 4)
_DEFAULTS = dict(algo=None, episodes=None, budget=None, seed=0, topology_seed=None,
                 max_cycles=30, hidden=None, lr=None, checkpoint_every=None, devices=None,
                 targets=None)
#: Settings that must agree between a checkpoint and its resumed run.
_RUN_KEYS = ("algo", "seed", "topology_seed", "max_cycles", "hidden", "lr", "devices",
             "targets")
#: Learners with hidden layers (``--hidden``), and their default preset (None: PG's own).
_HIDDEN_DEFAULT = {"dqn": 3, "shared_dqn": 3, "vdn": 3, "pg": None}


def add_arguments(p):
    """The options of ``u2dmarkov train`` (imports nothing of the learning stack)."""
    # --algo and --hidden take their choices from the learning layer (learn.training,
    # learn.networks: numba and the learners), imported only when the option is given; a copy
    # of the names here would give them a second home
    p.add_argument("--algo", type=lazy_choice("u2dmarkov.learn.training:COMMAND_ALGOS"),
                   metavar="ALGO",
                   help="learner: dqn, shared_dqn, vdn, pg, iql, or vi (the exact reference); "
                        "required")
    p.add_argument("--episodes", type=int,
                   help="training episodes in all, a budget of episodes x C environment "
                        "steps (vi: best-response rounds, at most 1000); or --budget")
    p.add_argument("--budget", type=int, metavar="STEPS",
                   help="environment steps in all (the last episode is cut at the budget); "
                        "or --episodes.  The budget times N is at most 10^8 UAV-steps and "
                        "--n-uavs at most 100 (u2dmarkov.learn.training."
                        "TRAIN_MAX_UAV_STEPS, TRAIN_MAX_UAVS)")
    p.add_argument("--seed", type=int, help="seed of the learner (default 0)")
    p.add_argument("--topology-seed", type=int,
                   help="seed of the devices and targets (default: --seed)")
    p.add_argument("--device", dest="devices", type=point, action="append",
                   help="a UAV's device X,Y [m] (repeat, one per UAV, with --target; "
                        "instead of a random topology)")
    p.add_argument("--target", dest="targets", type=point, action="append",
                   help="that UAV's sensing target X,Y [m] (repeat, same order)")
    p.add_argument("--max-cycles", type=int,
                   help="episode length C [cycles] (default 30, at most 1000: "
                        "u2dmarkov.learn.training.TRAIN_MAX_CYCLES)")
    p.add_argument("--hidden", type=lazy_choice("u2dmarkov.learn.networks:HIDDEN_PRESETS", int),
                   metavar="Z", help="hidden-layer preset Z, one of u2dmarkov.learn.networks."
                                     "HIDDEN_PRESETS (dqn, shared_dqn, vdn default 3; pg "
                                     "default one layer of 64)")
    p.add_argument("--lr", type=float,
                   help=f"learning rate in (0, {LR_MAX:g}] (dqn family 1e-3, pg 1e-2, "
                        f"iql alpha 0.5)")
    p.add_argument("--checkpoint-every", type=int,
                   help="also save the learner every N episodes (kept in checkpoint.json: "
                        "a resumed run keeps the period unless given again)")
    p.add_argument("--resume", metavar="CHECKPOINT",
                   help="continue the run of a checkpoint.npz (any learner but vi)")
    add_common(p)


# --------------------------------------------------------------------------- metadata
def _fail(path, message):
    raise ValueError(f"--resume: {path}: {message}")


def _as_points(value, name):
    """Devices or targets as ``checkpoint.json`` stores them: null or a non-empty list of
    ``[x, y, z]`` (finite, metres)."""
    if value is None:
        return None
    allowed = f"{name} must be null or a non-empty list of [x, y, z]"
    if not isinstance(value, list) or not value:
        raise ValueError(f"{allowed}, got {value!r}")
    for i, p in enumerate(value):
        if not isinstance(p, list) or len(p) != 3:
            raise ValueError(f"{allowed}, got {p!r} at index {i}")
        for c in p:
            as_real(c, f"{name}[{i}]")
    return value


def _check_run(run, where):
    """The fields of a ``checkpoint.json``'s ``run``, each named ``<where>: run.<key>``."""
    from ..learn.training import COMMAND_ALGOS

    def optional(check):
        return lambda v, name: None if v is None else check(v, name)

    checks = {"algo": lambda v, name: as_choice(v, name, COMMAND_ALGOS),
              "episodes": lambda v, name: as_int(v, name, 1),
              "budget": optional(lambda v, name: as_int(v, name, 1)),
              "seed": lambda v, name: as_int(v, name, 0),
              "topology_seed": lambda v, name: as_int(v, name, 0),
              "max_cycles": lambda v, name: as_int(v, name, 1),
              "hidden": optional(lambda v, name: as_int(v, name, 0)),
              "lr": optional(as_lr),
              "devices": _as_points, "targets": _as_points,
              "checkpoint_every": optional(lambda v, name: as_int(v, name, 1))}
    for key, check in checks.items():
        if key not in run:
            raise ValueError(f"{where}: run.{key} is missing")
        check(run[key], f"{where}: run.{key}")


def read_metadata(path):
    """Read and check a ``checkpoint.json``; every malformed field is a ``ValueError``
    naming the file and the field.  Returns ``(meta, params)``; a version 2 file gets its
    ``run.budget`` (``episodes * max_cycles``)."""
    from ..model.params import Params

    path = Path(path)
    try:
        meta = parse_json(path.read_bytes(), "the file")
    except OSError as exc:
        _fail(path, f"unreadable ({exc.strerror})")
    except ValueError as exc:
        _fail(path, f"unreadable: {exc}")
    if not isinstance(meta, dict) or meta.get("format") != _FORMAT:
        _fail(path, f"not a u2dmarkov train metadata file (format must be {_FORMAT!r})")
    if meta.get("version") not in _READS:
        _fail(path, f"version {meta.get('version')!r}; this u2dmarkov reads versions "
                    f"{', '.join(map(str, _READS))}")
    run = meta.get("run")
    if not isinstance(run, dict):
        _fail(path, "field 'run' must be an object")
    if meta["version"] == 2:         # no budget yet: episodes x C, if both are counts
        with contextlib.suppress(TypeError, ValueError):
            run["budget"] = as_int(run.get("episodes"), "", 1) * as_int(run.get("max_cycles"),
                                                                        "", 1)
    if meta["version"] < 4:          # no period stored yet: none unless given
        run.setdefault("checkpoint_every", None)
    where = f"--resume: {path}"
    with file_values():
        _check_run(run, where)
        as_int(meta.get("checkpoint_episode"), f"{where}: checkpoint_episode", 0)
    if not isinstance(meta.get("params"), dict):
        _fail(path, "field 'params' must be an object of Params fields")
    if not isinstance(meta.get("config"), (dict, type(None))):
        _fail(path, "field 'config' must be an object of the learner's configuration")
    try:
        params = Params.from_dict(meta["params"])
    except (TypeError, ValueError) as exc:
        _fail(path, f"field 'params': {exc}")
    return meta, params


def _resume_settings(args, s):
    """Merge the settings of a run with those of the checkpoint it resumes."""
    ckpt = Path(args.resume)
    if not ckpt.is_file():
        raise ValueError(f"--resume {args.resume}: no such checkpoint file")
    meta_path = ckpt.with_name(METADATA)
    if not meta_path.is_file():
        raise ValueError(f"--resume {args.resume}: no {METADATA} beside it (not written by "
                         "u2dmarkov train)")
    meta, saved = read_metadata(meta_path)
    run = meta["run"]
    for key in _RUN_KEYS:
        given = s[key] if key in ("devices", "targets") else getattr(args, key, None)
        if key in ("devices", "targets") and given is not None:
            given = [list(p) for p in given]
        if given is not None and given != run[key]:
            raise ValueError(f"--{key.rstrip('s').replace('_', '-')} {given} differs from "
                             f"the checkpoint's {run[key]!r}")
        s[key] = run[key]
    for k, v in explicit_params(args).items():
        if getattr(saved, k) != v:
            raise ValueError(f"--{k.replace('_', '-')} {v} differs from the checkpoint's "
                             f"{getattr(saved, k)!r}")
    if s["episodes"] is None and s["budget"] is None:
        s["budget"] = run["budget"]
    if s["checkpoint_every"] is None:    # given: replaces the stored period (D38)
        s["checkpoint_every"] = run["checkpoint_every"]
    s["planned"] = run                   # the plan that fixed the saved config's schedule
    s["resumed_meta"] = (meta_path, meta)
    return s, saved


def _load_checkpoint(path, s, params):
    """The learner of ``checkpoint.npz``, read field by field
    (:meth:`u2dmarkov.learn.learner.Learner.load`) and cross-checked with the
    ``checkpoint.json`` beside it (module docstring): ``ValueError`` naming the file and
    the field.  The checkpoint is authoritative: its own counts say where it stands, even
    if ``checkpoint.json`` lags one checkpoint behind after a kill."""
    from ..learn.training import LEARNERS, MISSING, identity_differences

    meta_path, meta = s["resumed_meta"]
    try:
        learner = LEARNERS[s["algo"]].load(path)
    except MemoryError:
        raise ValueError(f"--resume {path}: the learner it describes does not fit in "
                         f"memory") from None
    except ValueError as exc:
        raise ValueError(f"--resume: {exc}") from None
    where = f"--resume: {meta_path}"
    if learner.identity is None:
        if meta["version"] >= 4:
            raise ValueError(f"{where}: a version {meta['version']} file, but {path} "
                             f"carries no run identity: the two files are not one run's")
    else:
        for key, mine, theirs in identity_differences(learner.identity,
                                                      _identity(s, params)):
            raise ValueError(f"{where}: {key} = "
                             f"{'missing' if theirs is MISSING else repr(theirs)} differs "
                             f"from {'nothing' if mine is MISSING else repr(mine)} in {path} "
                             f"(the checkpoint is authoritative; restore {METADATA} or "
                             f"resume another checkpoint)")
    checks = [("run.seed", learner.seed, s["seed"])]
    if meta.get("config") is not None:
        checks += [(f"config.{k}", a, b) for k, a, b in
                   identity_differences(learner.config.to_dict(), meta["config"])]
    for key, mine, theirs in checks:
        if mine != theirs:
            raise ValueError(f"{where}: {key} = {theirs!r} differs from {mine!r} in {path} "
                             f"(the checkpoint is authoritative)")
    return learner


def _identity(s, params) -> dict:
    """The run's identity as ``checkpoint.npz`` keeps it: its settings (``run``, without
    the plan and the period, which may change) and every ``Params`` field."""
    return {"run": {k: s[k] for k in _RUN_KEYS}, "params": params.to_dict()}


# --------------------------------------------------------------------------- checks
def _check(s, params):
    """The run's settings, checked and completed (budget, topology seed, hidden preset)."""
    from ..learn.training import ALGOS, COMMAND_ALGOS

    if s["algo"] is None:
        raise ValueError("give --algo (dqn, shared_dqn, vdn, pg, iql or vi)")
    algo = as_choice(s["algo"], s.name("algo"), COMMAND_ALGOS)
    if s["episodes"] is not None and s["budget"] is not None:
        raise ValueError("give --episodes or --budget, not both")
    if algo == "vi":
        for key, opt in (("budget", "--budget"), ("checkpoint_every", "--checkpoint-every")):
            if s[key] is not None:
                raise ValueError(f"{opt} does not apply to --algo vi (an exact solver; "
                                 f"--episodes is its number of best-response rounds)")
    if s["episodes"] is None and s["budget"] is None:
        raise ValueError("give --episodes E (the total number of training episodes)"
                         + (" or --budget STEPS (environment steps)" if algo != "vi" else ""))
    as_int(s["seed"], s.name("seed"), 0)
    as_int(s["max_cycles"], s.name("max_cycles"), 1)
    if s["episodes"] is not None:
        as_int(s["episodes"], s.name("episodes"), 1)
        if algo in ALGOS:
            s["budget"] = s["episodes"] * s["max_cycles"]
    else:
        as_int(s["budget"], s.name("budget"), 1)
    s["topology_seed_given"] = s["topology_seed"] is not None
    if s["topology_seed"] is None:
        s["topology_seed"] = s["seed"]
    as_int(s["topology_seed"], s.name("topology_seed"), 0)
    if s["lr"] is not None:
        if algo == "vi":
            raise ValueError("--lr does not apply to --algo vi (an exact solver)")
        s["lr"] = as_lr(s["lr"], s.name("lr"))
    if s["hidden"] is not None and algo not in _HIDDEN_DEFAULT:
        raise ValueError(f"--hidden does not apply to --algo {algo} (tabular)")
    if s["checkpoint_every"] is not None:
        as_int(s["checkpoint_every"], s.name("checkpoint_every"), 1)
    s["hidden"] = _HIDDEN_DEFAULT.get(algo) if s["hidden"] is None else s["hidden"]
    _check_sizes(s, params, algo)
    _check_positions(s, params)
    return s


def _check_sizes(s, params, algo):
    """The sizes of the run, bounded before the environment is built
    (:func:`u2dmarkov.learn.training.check_train_sizes`; ``vi``: its rounds)."""
    from ..learn.training import SOLVE_MAX_ROUNDS, check_train_sizes

    names = ("--n-uavs", s.name("max_cycles"),
             s.name("episodes") if s["episodes"] is not None else s.name("budget"))
    if algo == "vi":
        as_int(s["episodes"], s.name("episodes"), 1, SOLVE_MAX_ROUNDS,
               why="SOLVE_MAX_ROUNDS: best-response rounds of vi")
        check_train_sizes(params.n_uavs, s["max_cycles"], 1, names)
    else:
        check_train_sizes(params.n_uavs, s["max_cycles"], s["budget"], names)


def _check_positions(s, params):
    """``--device``/``--target`` pairs: one per UAV, in the cell; stored as lists."""
    devs, tgts = s["devices"], s["targets"]
    if devs is None and tgts is None:
        return
    if s.get("planned") is None and s["topology_seed_given"]:
        raise ValueError(f"{s.name('topology_seed')} does not apply with --device/--target "
                         f"(they give the topology the seed would draw)")
    devs, tgts = devs or [], tgts or []
    if len(devs) != len(tgts):
        raise ValueError(f"give one --target per --device, got {len(devs)} --device and "
                         f"{len(tgts)} --target")
    if len(devs) != params.n_uavs:
        raise ValueError(f"{len(devs)} --device/--target pairs for n_uavs = "
                         f"{params.n_uavs}; give --n-uavs {len(devs)}")
    for d in devs:
        as_in_cell(d, s.name("devices", "--device"), params.cell_radius)
    for t in tgts:
        as_in_cell(t, s.name("targets", "--target"), params.cell_radius)
    s["devices"] = [list(map(float, d)) for d in devs]
    s["targets"] = [list(map(float, t)) for t in tgts]


# --------------------------------------------------------------------------- run
def run(args):
    """Run ``u2dmarkov train`` (module docstring); returns the exit status."""
    s, params, resumed = _run_settings(args)
    out = _prepare_out(args)
    env = _make_env(s, params)
    config = _config(s, resumed=resumed is not None)
    metadata = _Metadata(s, params, _planned(s))
    res, seconds = _train(s, env, config, out, args, resumed, metadata,
                          _identity(s, params))
    result, n_points = _write_outputs(out, s, params, env, res, seconds, metadata)
    _report(s, params, env, result, n_points, out)
    return 0


def _run_settings(args):
    """The run's checked settings and Params, and the learner its checkpoint holds (read
    and cross-checked; None for a new run)."""
    s, params = settings(args, _DEFAULTS, point_lists=("devices", "targets"))
    if args.resume is not None:
        s, params = _resume_settings(args, s)
    s = _check(s, params)
    if args.resume is None:
        return s, params, None
    if s["algo"] == "vi":
        raise ValueError("--resume does not apply to --algo vi (an exact solver has "
                         "nothing to resume)")
    learner = _load_checkpoint(args.resume, s, params)
    if s["budget"] < learner.env_steps:
        given = f"--budget {s['budget']}" if s["episodes"] is None else \
            f"--episodes {s['episodes']} ({s['budget']} environment steps)"
        raise ValueError(f"{given} is below the {learner.episode} episodes "
                         f"({learner.env_steps} environment steps) already in the checkpoint "
                         f"(it is the total)")
    return s, params, learner


def _prepare_out(args):
    """``--out``, checked; a new run into it first removes the old run's metadata."""
    out = output_dir(args.out, (CHECKPOINT, METADATA, RETURNS, CURVE + ".png"))
    resumes_here = (args.resume is not None
                    and Path(args.resume).resolve() == (out / CHECKPOINT).resolve())
    if not resumes_here:
        (out / METADATA).unlink(missing_ok=True)   # never pair old metadata with a new run
    return out


def _make_env(s, params):
    from ..game.env import LatticeEnv

    if s["devices"] is not None:
        return LatticeEnv.from_positions(s["devices"], s["targets"], params,
                                         max_cycles=s["max_cycles"])
    return LatticeEnv.random(params, seed=s["topology_seed"], max_cycles=s["max_cycles"])


def _config(s, resumed):
    """The figures' own configuration of a new learner's run (``hidden``/``lr`` only, the
    rest from the budget), with ``s["lr"]`` set to its rate if not given; None for ``vi``
    and for a resumed run (its checkpoint holds its configuration)."""
    from ..learn import training as L

    if s["algo"] == "vi" or resumed:
        return None
    config = L.learner_config(s["algo"], s["budget"], hidden=s["hidden"], lr=s["lr"])
    if s["lr"] is None:
        s["lr"] = config.alpha if s["algo"] == "iql" else config.lr
    return config


def _planned(s):
    """The plan that fixes a learner's schedule: the resumed checkpoint's, or this run's."""
    if s.get("planned") is not None:
        return s["planned"]
    return {"episodes": s["episodes"] or -(-s["budget"] // s["max_cycles"]),
            "budget": s["budget"] if s["algo"] != "vi" else None}


class _Metadata:
    """The run's ``checkpoint.json``: the plan, the settings (read when called, so the
    rate a configuration resolved counts), Params, the learner's config and progress."""

    def __init__(self, s, params, planned):
        self.s, self.params, self.planned = s, params, planned

    def __call__(self, checkpoint_episode, config_dict, result=None) -> dict:
        return {"format": _FORMAT, "version": METADATA_VERSION,
                "run": {"episodes": self.planned["episodes"],
                        "budget": self.planned["budget"],
                        **{k: self.s[k] for k in _RUN_KEYS},
                        "checkpoint_every": self.s["checkpoint_every"]},
                "params": self.params.to_dict(), "config": config_dict,
                "checkpoint": CHECKPOINT, "checkpoint_episode": checkpoint_episode,
                "result": result}

    @staticmethod
    def write(out, meta):
        """``out/checkpoint.json``, atomically."""
        from ..util.files import atomic_write_text

        atomic_write_text(out / METADATA, json.dumps(meta, indent=1))

    def on_checkpoint(self, out):
        """The callback that writes the metadata of every checkpoint of a learner."""
        return lambda learner: self.write(out, self(learner.episode,
                                                    learner.config.to_dict()))


def _train(s, env, config, out, args, resumed, metadata, identity):
    """Train the learner (or solve, ``vi``) with a progress bar: ``(result, seconds)``;
    ``resumed``: the learner of ``--resume`` (None for a new run)."""
    from ..learn import training as L
    from ..util.progress import progress

    algo = s["algo"]
    total = None if algo == "vi" else -(-s["budget"] // s["max_cycles"])
    bar = progress(range(0), f"train {algo}", total=total, enable=not args.quiet)
    bar.update(0 if resumed is None else resumed.episode)
    t0 = time.perf_counter()
    try:
        if algo == "vi":
            res = L.solve_exact(env, max_rounds=s["episodes"])
            bar.update(len(res.curve))
        else:
            res = L.train(algo if config is None else config, env, s["budget"], s["seed"],
                          on_episode=lambda stats: bar.update(1),
                          checkpoint_path=out / CHECKPOINT,
                          checkpoint_every=s["checkpoint_every"],
                          on_checkpoint=metadata.on_checkpoint(out), resume_from=resumed,
                          identity=identity)
    finally:
        bar.close()
    return res, time.perf_counter() - t0


def _best_responses(env, evaluation):
    """The best-response fractions of the first :data:`BR_MAX_UAVS` UAVs, by agent."""
    from ..learn import training as L

    fractions = {}
    for i in range(min(env.n_uavs, BR_MAX_UAVS)):
        u, opt, frac = L.best_response_fraction(env, evaluation, i)
        fractions[env.possible_agents[i]] = {"utility": u, "best_response": opt,
                                             "fraction": frac}
    return fractions


def _write_outputs(out, s, params, env, res, seconds, metadata):
    """The final ``checkpoint.json`` (and ``vi``'s ``checkpoint.npz``), ``returns.csv`` and
    the curve's figure: ``(result, number of episodes or rounds of the curve)``."""
    import numpy as np
    import pandas as pd

    from ..game.policies import evaluate
    from ..util.checkpoint import atomic_savez
    from ..util.files import save_csv

    vi = s["algo"] == "vi"
    evaluation = evaluate(env, res.policy) if vi else res.evaluation
    fractions = _best_responses(env, evaluation)
    if vi:
        done, steps, curve, per_agent, config_dict = (s["episodes"], None, res.curve,
                                                      res.per_agent, None)
    else:
        done, steps, curve, per_agent, config_dict = (res.episodes, res.env_steps,
                                                      res.total_discounted, res.discounted,
                                                      res.config_dict)
    result = {"episodes_done": done, "env_steps": steps,
              "total_utility": evaluation.total_utility,
              "utilities": evaluation.utilities.tolist(), "best_response": fractions,
              "seconds": seconds}
    meta = metadata(done, config_dict, result)
    if vi:
        atomic_savez(out / CHECKPOINT, meta, {k: np.asarray(v) for k, v in res.arrays.items()})
    metadata.write(out, meta)
    table = pd.DataFrame(per_agent, columns=env.possible_agents)
    table.insert(0, "total", curve)
    table.insert(0, "episode", np.arange(1, len(table) + 1))
    save_csv(table, out / RETURNS)
    _plot(table, evaluation.total_utility, params, s, out)
    return result, len(curve)


def _report(s, params, env, result, n_points, out):
    """The lines printed at the end of a run."""
    what = f"{n_points} rounds" if s["algo"] == "vi" else \
        f"{n_points} episodes ({result['env_steps']} environment steps)"
    print(f"{s['algo']}: {what} in {result['seconds']:.1f} s; final greedy total utility "
          f"{result['total_utility']:.6f} "
          f"(N = {env.n_uavs}, K = {params.n_subchannels}, C = {s['max_cycles']})")
    for name, f in result["best_response"].items():
        print(f"  {name}: utility {f['utility']:.6f} = {100 * f['fraction']:.2f} % of its exact "
              f"best response {f['best_response']:.6f} (others following the learned policy)")
    print(f"wrote {out / CHECKPOINT}, {out / METADATA}, {out / RETURNS}, "
          f"{out / (CURVE + '.png')}")


def _plot(table, final, params, s, out):
    from ..results.plotting import plot_training_curve

    plot_training_curve(table, final, params, s["algo"], s["seed"], s["max_cycles"], out, CURVE,
                        unit="round" if s["algo"] == "vi" else "episode")
