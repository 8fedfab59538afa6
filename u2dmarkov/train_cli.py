"""``u2dmarkov train``: train one learner on a seeded topology, with checkpoints and a curve.

::

    u2dmarkov train --algo dqn|pg|iql|vi --episodes E --seed S --out DIR
                    [--topology-seed T | --device X,Y --target X,Y ...] [--max-cycles C]
                    [--hidden Z] [--lr LR] [--checkpoint-every N] [--resume CHECKPOINT]
                    [Params options ...]

Writes into ``DIR`` (checked before any work; temporary files of killed runs are removed):

* ``checkpoint.npz`` -- ``dqn``: the whole training state (:meth:`MultiAgentDQN.save`: weights,
  replay memory, optimiser, rng, schedules), after every ``--checkpoint-every`` episodes and
  at the end; ``pg``: every UAV's policy-network parameters (``net.<agent>``); ``iql``: the
  Q tables (``q.<agent>``); ``vi``: the optimal values, policy and trajectory (``N = 1``) or
  the iterated-best-response trajectories (``N > 1``).  Always ``np.savez`` with JSON
  metadata inside, written atomically (unique temp file + rename).
* ``checkpoint.json`` -- metadata (:data:`METADATA_VERSION`): ``run`` (algo, seeds,
  ``episodes`` as first planned, ``max_cycles``, hidden, lr, devices/targets if given),
  every ``Params``
  field, the DQN config, ``checkpoint_episode`` (the episodes in ``checkpoint.npz``) and,
  once finished, ``result``.  Written right after *every* checkpoint, so a run killed after
  a periodic checkpoint resumes from it.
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
  pair per UAV) give the topology instead; ``N`` is then their number.
* The learner is configured exactly as the reproduction layer's figures configure it
  (:func:`u2dmarkov.training.run_learner` with ``hidden``/``lr`` only; the DQN from
  :func:`u2dmarkov.training.dqn_config`, whose epsilon schedule depends on the planned
  ``--episodes``): the same seed, episodes and set-up give the same run, bit for bit, as the
  figure's (e.g. Fig. 8's DQN: ``--n-uavs 1 --device -350,-150 --target 50,-200``).
* ``--hidden Z`` is a preset of :data:`u2dmarkov.dqn.HIDDEN_PRESETS` for the DQN (default 3)
  and for PG's policy network (default one hidden layer of 64).  ``--lr`` is the DQN's
  initial rate (default 1e-3), PG's Adam rate (1e-2) or IQL's step ``alpha`` (0.5), in
  ``(0, LR_MAX]``; ``vi`` takes neither.
* ``--episodes`` for ``vi``: the maximum number of best-response rounds (``N > 1``).
* ``--resume`` continues a ``dqn`` run from its ``checkpoint.npz`` (periodic or final):
  bit for bit the uninterrupted run, since the trainer restores the whole state and the
  config (epsilon schedule included) saved with it.  ``--episodes`` is the total; a larger
  total than first planned extends the run with the first run's schedule.  Settings not
  given are taken from ``checkpoint.json``; settings given must equal it.  PG and IQL cannot
  resume (their trainers take no initial state), ``vi`` has nothing to resume.
* A new (not resumed) run into a folder replaces the run there: its old ``checkpoint.json``
  is removed before training, so the folder never pairs one run's metadata with another's
  checkpoint.
* Training that diverges (``u2dmarkov.nn.DivergenceError``, an ``ArithmeticError``) ends
  with one line on stderr and exit status 1.
"""
from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

from .cliutil import (add_common, check_in_cell, check_int, check_type, explicit_params,
                      lazy_choice, output_dir, point, settings)

__all__ = ["add_arguments", "run", "BR_MAX_UAVS", "CHECKPOINT", "METADATA", "RETURNS",
           "CURVE", "LR_MAX", "METADATA_VERSION", "read_metadata"]

#: Best-response fractions are computed for the first min(N, 3) UAVs (one exact C-cycle
#: solve each: seconds at the paper's sizes).
BR_MAX_UAVS = 3
CHECKPOINT, METADATA, RETURNS, CURVE = ("checkpoint.npz", "checkpoint.json", "returns.csv",
                                        "training_curve")
#: The largest ``--lr``: the learning layer's bound (:data:`u2dmarkov._nncheck.LR_MAX`: an
#: Adam step moves each weight by about ``lr``, and the paper's weights start below 0.45, so a
#: step of 1 already replaces a network by noise; IQL's ``alpha`` is a convex weight, at most
#: 1 by definition).
from ._nncheck import LR_MAX  # noqa: E402
_FORMAT = "u2dmarkov.train"
#: Version of the ``checkpoint.json`` layout (2: ``checkpoint_episode``, planned episodes,
#: devices/targets, resolved hidden/lr).
METADATA_VERSION = 2
_DEFAULTS = dict(algo=None, episodes=None, seed=0, topology_seed=None, max_cycles=30,
                 hidden=None, lr=None, checkpoint_every=None, devices=None, targets=None)
#: Settings that must agree between a checkpoint and its resumed run.
_RUN_KEYS = ("algo", "seed", "topology_seed", "max_cycles", "hidden", "lr", "devices",
             "targets")
#: Defaults per learner (None: the learner's own, see the module docstring).
_HIDDEN_DEFAULT = {"dqn": 3, "pg": None, "iql": None, "vi": None}
_LR_DEFAULT = {"dqn": 1e-3, "pg": 1e-2, "iql": 0.5, "vi": None}


def add_arguments(p):
    """The options of ``u2dmarkov train`` (imports nothing of the learning stack)."""
    p.add_argument("--algo", type=lazy_choice("u2dmarkov.training:ALGOS"), metavar="ALGO",
                   help="learner: dqn, pg, iql or vi (required)")
    p.add_argument("--episodes", type=int, help="training episodes, total (required)")
    p.add_argument("--seed", type=int, help="seed of the learner (default 0)")
    p.add_argument("--topology-seed", type=int,
                   help="seed of the devices and targets (default: --seed)")
    p.add_argument("--device", dest="devices", type=point, action="append",
                   help="a UAV's device X,Y [m] (repeat, one per UAV, with --target; "
                        "instead of a random topology)")
    p.add_argument("--target", dest="targets", type=point, action="append",
                   help="that UAV's sensing target X,Y [m] (repeat, same order)")
    p.add_argument("--max-cycles", type=int, help="episode length C [cycles] (default 30)")
    p.add_argument("--hidden", type=lazy_choice("u2dmarkov.dqn:HIDDEN_PRESETS", int),
                   metavar="Z", help="hidden-layer preset Z, one of u2dmarkov.dqn."
                                     "HIDDEN_PRESETS (dqn default 3; pg default one layer "
                                     "of 64)")
    p.add_argument("--lr", type=float,
                   help=f"learning rate in (0, {LR_MAX:g}] (dqn 1e-3, pg 1e-2, iql alpha 0.5)")
    p.add_argument("--checkpoint-every", type=int, help="dqn: also save every N episodes")
    p.add_argument("--resume", metavar="CHECKPOINT", help="continue a dqn checkpoint.npz")
    add_common(p)


# --------------------------------------------------------------------------- metadata
def _fail(path, message):
    raise ValueError(f"--resume: {path}: {message}")


def _is_int(v, lo=0):
    return isinstance(v, int) and not isinstance(v, bool) and v >= lo


def _points_field(v):
    return v is None or (isinstance(v, list) and v and all(
        isinstance(p, list) and len(p) == 3 and all(
            isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c)
            for c in p) for p in v))


def read_metadata(path):
    """Read and check a ``checkpoint.json``; every malformed field is a ``ValueError``
    naming the file and the field.  Returns ``(meta, params)``."""
    from .params import Params
    from .training import ALGOS

    path = Path(path)
    try:
        meta = json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        _fail(path, f"unreadable or not JSON ({exc})")
    if not isinstance(meta, dict) or meta.get("format") != _FORMAT:
        _fail(path, f"not a u2dmarkov train metadata file (format must be {_FORMAT!r})")
    if meta.get("version") != METADATA_VERSION:
        _fail(path, f"version {meta.get('version')!r}; this u2dmarkov reads version "
                    f"{METADATA_VERSION}")
    run = meta.get("run")
    if not isinstance(run, dict):
        _fail(path, "field 'run' must be an object")
    checks = {
        "algo": (lambda v: v in ALGOS, f"one of {ALGOS}"),
        "episodes": (lambda v: _is_int(v, 1), "an integer >= 1"),
        "seed": (_is_int, "an integer >= 0"),
        "topology_seed": (_is_int, "an integer >= 0"),
        "max_cycles": (lambda v: _is_int(v, 1), "an integer >= 1"),
        "hidden": (lambda v: v is None or _is_int(v), "null or an integer >= 0"),
        "lr": (lambda v: v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)
                                       and 0 < v <= LR_MAX), f"null or a number in (0, {LR_MAX:g}]"),
        "devices": (_points_field, "null or a list of [x, y, z]"),
        "targets": (_points_field, "null or a list of [x, y, z]"),
    }
    for key, (ok, allowed) in checks.items():
        if key not in run or not ok(run[key]):
            _fail(path, f"field 'run.{key}' = {run.get(key, '<missing>')!r} is not {allowed}")
    if not _is_int(meta.get("checkpoint_episode")):
        _fail(path, f"field 'checkpoint_episode' = {meta.get('checkpoint_episode')!r} is not "
                    "an integer >= 0")
    if not isinstance(meta.get("params"), dict):
        _fail(path, "field 'params' must be an object of Params fields")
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
    if s["episodes"] is None:
        s["episodes"] = run["episodes"]
    s["planned"] = run["episodes"]        # the plan that fixed the saved config's schedule
    return s, saved


def _checkpoint_episode(path):
    """Episodes in a DQN ``checkpoint.npz`` (its own metadata: authoritative even if the
    ``checkpoint.json`` beside it lags one checkpoint behind after a kill)."""
    import numpy as np

    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(z["meta"].tobytes().decode("utf-8"))
        episode = meta["episode"]
    except Exception as exc:  # noqa: BLE001 -- any defect of the file is one message
        raise ValueError(f"--resume {path}: checkpoint is corrupt or truncated ({exc})") \
            from None
    if not _is_int(episode):
        raise ValueError(f"--resume {path}: checkpoint has no valid episode count")
    return episode


# --------------------------------------------------------------------------- checks
def _check(s, params):
    if s["algo"] is None:
        raise ValueError("give --algo (dqn, pg, iql or vi)")
    if s["episodes"] is None:
        raise ValueError("give --episodes E (the total number of training episodes)")
    check_int(s, "episodes", 1)
    check_int(s, "seed", 0)
    check_int(s, "max_cycles", 1)
    if s["topology_seed"] is None:
        s["topology_seed"] = s["seed"]
    check_int(s, "topology_seed", 0)
    algo = s["algo"]
    if s["lr"] is not None:
        if algo == "vi":
            raise ValueError("--lr does not apply to --algo vi (an exact solver)")
        lr = check_type(s, "lr", float)
        if not (math.isfinite(lr) and 0 < lr <= LR_MAX):
            raise ValueError(f"--lr must be in (0, {LR_MAX:g}], got {lr:g}")
        s["lr"] = lr
    if s["hidden"] is not None and algo in ("iql", "vi"):
        raise ValueError(f"--hidden does not apply to --algo {algo} (tabular)")
    if s["checkpoint_every"] is not None:
        if algo != "dqn":
            raise ValueError("--checkpoint-every applies to --algo dqn only")
        check_int(s, "checkpoint_every", 1)
    s["hidden"] = _HIDDEN_DEFAULT[algo] if s["hidden"] is None else s["hidden"]
    s["lr"] = _LR_DEFAULT[algo] if s["lr"] is None else s["lr"]
    devs, tgts = s["devices"], s["targets"]
    if devs is not None or tgts is not None:
        devs, tgts = devs or [], tgts or []
        if len(devs) != len(tgts):
            raise ValueError(f"give one --target per --device, got {len(devs)} --device and "
                             f"{len(tgts)} --target")
        if len(devs) != params.n_uavs:
            raise ValueError(f"{len(devs)} --device/--target pairs for n_uavs = "
                             f"{params.n_uavs}; give --n-uavs {len(devs)}")
        for d in devs:
            check_in_cell(d, params, "--device")
        for t in tgts:
            check_in_cell(t, params, "--target")
        s["devices"] = [list(map(float, d)) for d in devs]
        s["targets"] = [list(map(float, t)) for t in tgts]
    return s


# --------------------------------------------------------------------------- run
def run(args):
    """Run ``u2dmarkov train`` (module docstring); returns the exit status."""
    s, params = settings(args, _DEFAULTS, point_lists=("devices", "targets"))
    if args.resume is not None:
        s, params = _resume_settings(args, s)
    s = _check(s, params)
    algo = s["algo"]
    start = 0
    if args.resume is not None:
        if algo != "dqn":
            raise ValueError(f"--resume works for --algo dqn only; the {algo} trainer takes "
                             "no initial state")
        start = _checkpoint_episode(args.resume)
        if s["episodes"] < start:
            raise ValueError(f"--episodes {s['episodes']} is below the {start} episodes "
                             "already in the checkpoint (--episodes is the total)")
    out = output_dir(args.out, (CHECKPOINT, METADATA, RETURNS, CURVE + ".png"))
    resumes_here = (args.resume is not None
                    and Path(args.resume).resolve() == (out / CHECKPOINT).resolve())
    if not resumes_here:
        (out / METADATA).unlink(missing_ok=True)   # never pair old metadata with a new run

    import numpy as np
    import pandas as pd

    from . import training as L
    from .checkpoint import atomic_savez
    from .files import atomic_write_text, save_csv
    from .progress import progress

    if s["devices"] is not None:
        env = L.TickingEnv.from_positions(s["devices"], s["targets"], params,
                                          max_cycles=s["max_cycles"])
    else:
        env = L.TickingEnv.random(params, seed=s["topology_seed"], max_cycles=s["max_cycles"])
    pg = {}
    if algo == "pg" and s["hidden"] is not None:
        from .dqn import HIDDEN_PRESETS

        pg = {"pg_hidden": HIDDEN_PRESETS[s["hidden"]]}

    def metadata(checkpoint_episode, trainer_config, result=None):
        return {"format": _FORMAT, "version": METADATA_VERSION,
                "run": {"episodes": s.get("planned", s["episodes"]),
                        **{k: s[k] for k in _RUN_KEYS}},
                "params": params.to_dict(), "config": trainer_config,
                "checkpoint": CHECKPOINT, "checkpoint_episode": checkpoint_episode,
                "result": result}

    def on_checkpoint(team):          # after every DQN checkpoint: its metadata, atomically
        atomic_write_text(out / METADATA, json.dumps(
            metadata(team.episode, team.config.to_dict()), indent=1))

    bar = progress(range(0), f"train {algo}", total=s["episodes"] if algo != "vi" else None,
                   enable=not args.quiet)
    bar.update(start)
    t0 = time.perf_counter()
    try:
        # the figures' own call: hidden/lr only, the DQN config built by run_learner
        res = L.run_learner(
            env, algo, s["episodes"], s["seed"], hidden=s["hidden"], lr=s["lr"], **pg,
            on_episode=lambda: bar.update(1), checkpoint_path=out / CHECKPOINT,
            checkpoint_every=s["checkpoint_every"], resume_from=args.resume,
            on_checkpoint=on_checkpoint)
    finally:
        bar.close()
    seconds = time.perf_counter() - t0
    fractions = {}
    for i in range(min(env.n_uavs, BR_MAX_UAVS)):
        u, opt, frac = L.best_response_fraction(env, res.evaluation, i)
        fractions[env.possible_agents[i]] = {"utility": u, "best_response": opt,
                                             "fraction": frac}
    done = int(len(res.curve)) if algo != "vi" else s["episodes"]
    result = {"episodes_done": done, "total_utility": res.evaluation.total_utility,
              "utilities": res.evaluation.utilities.tolist(), "best_response": fractions,
              "seconds": seconds}
    meta = metadata(done, res.trainer.config.to_dict() if res.trainer is not None else None,
                    result)
    if algo != "dqn":
        atomic_savez(out / CHECKPOINT, meta, {k: np.asarray(v) for k, v in res.arrays.items()})
    atomic_write_text(out / METADATA, json.dumps(meta, indent=1))
    table = pd.DataFrame(res.per_agent, columns=env.possible_agents)
    table.insert(0, "total", res.curve)
    table.insert(0, "episode", np.arange(1, len(table) + 1))
    save_csv(table, out / RETURNS)
    _plot(table, res.evaluation.total_utility, params, s, out)
    print(f"{algo}: {len(res.curve)} {'rounds' if algo == 'vi' else 'episodes'} in "
          f"{seconds:.1f} s; final greedy total utility {res.evaluation.total_utility:.6f} "
          f"(N = {env.n_uavs}, K = {params.n_subchannels}, C = {s['max_cycles']})")
    for name, f in fractions.items():
        print(f"  {name}: utility {f['utility']:.6f} = {100 * f['fraction']:.2f} % of its exact "
              f"best response {f['best_response']:.6f} (others following the learned policy)")
    print(f"wrote {out / CHECKPOINT}, {out / METADATA}, {out / RETURNS}, "
          f"{out / (CURVE + '.png')}")
    return 0


def _plot(table, final, params, s, out):
    from .plotting import plot_training_curve

    plot_training_curve(table, final, params, s["algo"], s["seed"], s["max_cycles"], out, CURVE,
                        unit="round" if s["algo"] == "vi" else "episode")


if __name__ == "__main__":  # pragma: no cover
    from .cli import main
    sys.exit(main(["train", *sys.argv[1:]]))
