"""``u2dmarkov train``: train one learner on a seeded topology, with checkpoints and a curve.

::

    u2dmarkov train --algo dqn|pg|iql|vi --episodes E --seed S --out DIR
                    [--topology-seed T] [--max-cycles C] [--hidden Z] [--lr LR]
                    [--checkpoint-every N] [--resume CHECKPOINT] [Params options ...]

Writes into ``DIR``:

* ``checkpoint.npz`` -- ``dqn``: the whole training state (:meth:`MultiAgentDQN.save`: weights,
  replay memory, optimiser, rng, schedules); ``pg``: every UAV's policy-network parameters
  (``net.<agent>``); ``iql``: the Q tables (``q.<agent>``); ``vi``: the optimal values, policy
  and trajectory (``N = 1``) or the iterated-best-response trajectories (``N > 1``).  Always
  ``np.savez`` with JSON metadata inside, written atomically (temp file + rename).
* ``checkpoint.json`` -- metadata: algo, seeds, episodes, ``max_cycles``, every ``Params``
  field, the DQN config, the results below, the wall time.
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
  ``--topology-seed`` (default: the same value).
* ``--hidden Z`` is a preset of :data:`u2dmarkov.dqn.HIDDEN_PRESETS` (0, 1, 3, 5) for the
  DQN (default 3) and for PG's policy network (default one hidden layer of 64).  ``--lr`` is
  the DQN's initial rate (default 1e-3), PG's Adam rate (1e-2) or IQL's step ``alpha`` (0.5);
  ``vi`` takes neither.
* The DQN runs with the paper's settings (:class:`u2dmarkov.dqn.DQNConfig` defaults: epsilon
  1.0 -> 0.1 over 3000 steps per UAV, whatever ``--episodes`` is, so that a run cut short and
  resumed is the same run as an uninterrupted one).
* ``--episodes`` for ``vi``: the maximum number of best-response rounds (``N > 1``).
* ``--resume`` continues a ``dqn`` run (bit for bit the uninterrupted run: the trainer
  restores the whole state); ``--episodes`` is the total.  Settings not given are taken from
  the checkpoint's ``checkpoint.json``; settings given must equal it.  PG and IQL cannot
  resume (their trainers take no initial state), ``vi`` has nothing to resume.
"""
from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from .cli import _add_common, _check_type, _settings
from .checkpoint import atomic_savez as _atomic_savez
from .dqn import HIDDEN_PRESETS
from .params import Params

__all__ = ["add_arguments", "run", "BR_MAX_UAVS", "CHECKPOINT", "METADATA"]

#: Best-response fractions are computed for the first min(N, 3) UAVs (one exact C-cycle
#: solve each: seconds at the paper's sizes).
BR_MAX_UAVS = 3
CHECKPOINT, METADATA, RETURNS, CURVE = ("checkpoint.npz", "checkpoint.json", "returns.csv",
                                        "training_curve")
_FORMAT = "u2dmarkov.train"
_DEFAULTS = dict(algo=None, episodes=None, seed=0, topology_seed=None, max_cycles=30,
                 hidden=None, lr=None, checkpoint_every=None)
#: Settings that must agree between a checkpoint and its resumed run.
_RUN_KEYS = ("algo", "seed", "topology_seed", "max_cycles", "hidden", "lr")


def add_arguments(p):
    """The options of ``u2dmarkov train``."""
    from .training import ALGOS

    p.add_argument("--algo", choices=ALGOS, help="learner (required)")
    p.add_argument("--episodes", type=int, help="training episodes, total (required)")
    p.add_argument("--seed", type=int, help="seed of the learner (default 0)")
    p.add_argument("--topology-seed", type=int,
                   help="seed of the devices and targets (default: --seed)")
    p.add_argument("--max-cycles", type=int, help="episode length C [cycles] (default 30)")
    p.add_argument("--hidden", type=int, choices=tuple(HIDDEN_PRESETS),
                   help="hidden-layer preset Z (dqn default 3; pg default one layer of 64)")
    p.add_argument("--lr", type=float,
                   help="learning rate (dqn 1e-3, pg 1e-2, iql alpha 0.5)")
    p.add_argument("--checkpoint-every", type=int, help="dqn: also save every N episodes")
    p.add_argument("--resume", metavar="CHECKPOINT", help="continue a dqn checkpoint.npz")
    _add_common(p)


def _resume_settings(args, s, params):
    """Merge the settings of a run with those of the checkpoint it resumes."""
    ckpt = Path(args.resume)
    if not ckpt.is_file():
        raise ValueError(f"--resume {args.resume}: no such checkpoint file")
    meta_path = ckpt.with_name(METADATA)
    if not meta_path.is_file():
        raise ValueError(f"--resume {args.resume}: no {METADATA} beside it (not written by "
                         "u2dmarkov train)")
    try:
        meta = json.loads(meta_path.read_text())
        saved = Params.from_dict(meta["params"])
        run = meta["run"]
    except (ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"--resume: {meta_path} is unreadable or corrupt ({exc})") from None
    for key in _RUN_KEYS:
        given = getattr(args, key, None)
        if given is not None and given != run.get(key):
            raise ValueError(f"--{key.replace('_', '-')} {given} differs from the checkpoint's "
                             f"{run.get(key)!r}")
        s[key] = run.get(key) if given is None else given
    explicit = {f.name: getattr(args, "param_" + f.name) for f in dataclasses.fields(Params)
                if getattr(args, "param_" + f.name, None) is not None}
    for k, v in explicit.items():
        if getattr(saved, k) != v:
            raise ValueError(f"--{k.replace('_', '-')} {v} differs from the checkpoint's "
                             f"{getattr(saved, k)!r}")
    return s, saved


def _check(s):
    if s["algo"] is None:
        raise ValueError("give --algo (dqn, pg, iql or vi)")
    if s["episodes"] is None:
        raise ValueError("give --episodes E (the total number of training episodes)")
    for key, lo in (("episodes", 1), ("seed", 0), ("max_cycles", 1)):
        v = _check_type(s, key, int)
        if v < lo:
            raise ValueError(f"--{key.replace('_', '-')} must be an integer >= {lo}, got {v}")
    if s["topology_seed"] is None:
        s["topology_seed"] = s["seed"]
    if _check_type(s, "topology_seed", int) < 0:
        raise ValueError(f"--topology-seed must be an integer >= 0, got {s['topology_seed']}")
    if s["lr"] is not None:
        if s["algo"] == "vi":
            raise ValueError("--lr does not apply to --algo vi (an exact solver)")
        lr = _check_type(s, "lr", float)
        if not (math.isfinite(lr) and lr > 0) or (s["algo"] == "iql" and lr > 1):
            raise ValueError(f"--lr must be > 0 (and <= 1 for iql), got {lr}")
    if s["hidden"] is not None and s["algo"] in ("iql", "vi"):
        raise ValueError(f"--hidden does not apply to --algo {s['algo']} (tabular)")
    if s["checkpoint_every"] is not None:
        if s["algo"] != "dqn":
            raise ValueError("--checkpoint-every applies to --algo dqn only")
        if _check_type(s, "checkpoint_every", int) < 1:
            raise ValueError(f"--checkpoint-every must be >= 1, got {s['checkpoint_every']}")
    return s


def run(args):
    """Run ``u2dmarkov train`` (module docstring); returns the exit status."""
    from . import training as L
    from .files import atomic_write_text, save_csv
    from .progress import progress

    s, params = _settings(args, _DEFAULTS)
    if args.resume is not None:
        s, params = _resume_settings(args, s, params)
    s = _check(s)
    algo = s["algo"]
    if args.resume is not None and algo != "dqn":
        raise ValueError(f"--resume works for --algo dqn only; the {algo} trainer takes no "
                         "initial state")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env = L.TickingEnv.random(params, seed=s["topology_seed"], max_cycles=s["max_cycles"])
    config = None
    if algo == "dqn" and args.resume is None:
        config = L.dqn_config(3 if s["hidden"] is None else s["hidden"],
                              1e-3 if s["lr"] is None else s["lr"], s["seed"])
    start = 0
    if args.resume is not None:
        start = int(json.loads(Path(args.resume).with_name(METADATA).read_text())
                    ["result"]["episodes_done"])
        if s["episodes"] < start:
            raise ValueError(f"--episodes {s['episodes']} is below the {start} episodes "
                             "already in the checkpoint (--episodes is the total)")
    total = s["episodes"] if algo != "vi" else None
    bar = progress(range(0), f"train {algo}", total=total, enable=not args.quiet)
    bar.update(start)
    t0 = time.perf_counter()
    try:
        res = L.run_learner(
            env, algo, s["episodes"], s["seed"], config=config,
            hidden=3 if s["hidden"] is None else s["hidden"], lr=s["lr"],
            pg_hidden=(64,) if s["hidden"] is None else HIDDEN_PRESETS[s["hidden"]],
            on_episode=lambda: bar.update(1), checkpoint_path=out / CHECKPOINT,
            checkpoint_every=s["checkpoint_every"], resume_from=args.resume)
    finally:
        bar.close()
    seconds = time.perf_counter() - t0
    fractions = {}
    for i in range(min(env.n_uavs, BR_MAX_UAVS)):
        u, opt, frac = L.best_response_fraction(env, res.evaluation, i)
        fractions[env.possible_agents[i]] = {"utility": u, "best_response": opt,
                                             "fraction": frac}
    result = {"episodes_done": int(len(res.curve)) if algo != "vi" else s["episodes"],
              "total_utility": res.evaluation.total_utility,
              "utilities": res.evaluation.utilities.tolist(), "best_response": fractions,
              "seconds": seconds}
    meta = {"format": _FORMAT, "version": 1, "run": {k: s[k] for k in _RUN_KEYS},
            "params": params.to_dict(),
            "config": res.trainer.config.to_dict() if res.trainer is not None else None,
            "checkpoint": CHECKPOINT, "result": result}
    if algo != "dqn":
        _atomic_savez(out / CHECKPOINT, meta, {k: np.asarray(v) for k, v in res.arrays.items()})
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
