"""The ``u2dmarkov`` command: reproduce the paper's figures, draw maps, evaluate the chain.

Subcommands (``u2dmarkov CMD --help`` for each)::

    u2dmarkov reproduce [--quick] [--out DIR] [--seed S] [--with-learning] [--only NAME ...]
    u2dmarkov map       [geometry] [Params options] [--scenario FILE]   Fig. 9(a)-style map
    u2dmarkov switching [--device X,Y] [--grid N] ...                   switching points
    u2dmarkov chain     [--pu JSON --pc JSON | --uav X,Y,Z ... --dev X,Y ...] [--matrix]

Every :class:`~u2dmarkov.Params` field is an option (``--r-th 1.5``, ``--fading power``,
...); geometry and parameters can also come from a JSON/TOML scenario file
(:mod:`u2dmarkov.scenario`); command-line options override the file.  Bad arguments print
one line ``u2dmarkov: error: ...`` on stderr and exit with status 2 (no traceback);
``--debug`` shows the traceback instead.

Adding a subcommand is one entry in :data:`COMMANDS`: ``name -> Command(help,
add_arguments, run)``, where ``add_arguments(parser)`` adds its options and ``run(args)``
returns the exit status; either may be a ``"module:function"`` string, imported when the
parser is built, e.g. a future
``"train": Command("train the multi-agent DQN", "u2dmarkov.train_cli:add_arguments",
"u2dmarkov.train_cli:run")``.
"""
from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
import sys
import time
from pathlib import Path
from typing import Callable, NamedTuple, Union

import numpy as np

from .params import FADING_CONVENTIONS, RICE_K_MODELS, Params
from .scenario import load_scenario, params_from

__all__ = ["Command", "COMMANDS", "UsageError", "build_parser", "main"]

EXIT_USAGE = 2
EXIT_FAILED = 1

#: Illustrative per-frame probabilities of ``chain --matrix`` without ``--pu/--pc``: the
#: paper's example size N = 3, K = 1, T_t = 2 (the paper prints no numbers).
EXAMPLE_PU = [[0.3, 0.5, 0.1], [0.6, 0.2, 0.4]]
EXAMPLE_PC = [[0.2, 0.3, 0.1], [0.1, 0.2, 0.3]]
#: ``--matrix`` prints 3^N rows a frame: keep it readable.
MATRIX_PRINT_MAX_UAVS = 4


class UsageError(Exception):
    """A bad command line (turned into one line on stderr and exit status 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage block
        raise UsageError(f"{self.prog}: error: {message}")


class Command(NamedTuple):
    """A subcommand: one-line help, ``add_arguments(parser)``, ``run(args) -> int``."""

    help: str
    add_arguments: Union[Callable, str]
    run: Union[Callable, str]


def _resolve(ref):
    if callable(ref):
        return ref
    mod, _, attr = ref.partition(":")
    return getattr(importlib.import_module(mod), attr)


# --------------------------------------------------------------------------- options
def _point(text):
    """``"X,Y"`` or ``"X,Y,Z"`` [m] -> a tuple of 3 floats (``Z = 0`` if omitted)."""
    try:
        vals = [float(v) for v in str(text).split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y or X,Y,Z in metres, got {text!r}")
    if len(vals) not in (2, 3):
        raise argparse.ArgumentTypeError(f"expected X,Y or X,Y,Z in metres, got {text!r}")
    return tuple(vals + [0.0] * (3 - len(vals)))


def _point_value(value, key):
    """A scenario value (list of 2-3 numbers or an "X,Y" string) -> a 3-tuple."""
    if isinstance(value, str):
        try:
            return _point(value)
        except argparse.ArgumentTypeError as exc:
            raise ValueError(f"{key}: {exc}") from None
    if (isinstance(value, (list, tuple)) and len(value) in (2, 3)
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        return tuple(float(v) for v in value) + (0.0,) * (3 - len(value))
    raise ValueError(f"{key} must be [x, y] or [x, y, z] in metres, got {value!r}")


_FIELD_TYPES = {"int": int, "float": float, "str": str}
_FIELD_CHOICES = {"fading": FADING_CONVENTIONS, "rice_k_model": RICE_K_MODELS}


def _add_params_options(parser):
    """One option per :class:`Params` field (``--r-th``...), default: not given."""
    g = parser.add_argument_group("model parameters (Params fields; default: Table III)")
    for f in dataclasses.fields(Params):
        g.add_argument("--" + f.name.replace("_", "-"), dest="param_" + f.name,
                       type=_FIELD_TYPES[f.type], choices=_FIELD_CHOICES.get(f.name),
                       default=None, metavar=f.name.upper() if f.name not in _FIELD_CHOICES
                       else None, help=f"Params.{f.name} (default {f.default!r})")


def _add_common(parser, out=True):
    parser.add_argument("--scenario", metavar="FILE",
                        help="JSON or TOML file with keys of this command and a 'params' "
                             "table; options on the command line override it")
    if out:
        parser.add_argument("--out", metavar="DIR", default=".",
                            help="output folder for the PNG and CSV (default: .)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_params_options(parser)


def _settings(args, defaults, points=()):
    """Defaults, overlaid by the scenario file, overlaid by explicit options.

    Returns ``(settings, params)``.
    """
    got = dict(defaults)
    fields = {}
    if args.scenario:
        data = load_scenario(args.scenario, defaults.keys())
        fields.update(data.pop("params", {}))
        got.update(data)
    for key in defaults:
        val = getattr(args, key, None)
        if val is not None:
            got[key] = val
    for key in points:
        if got.get(key) is not None:
            got[key] = _point_value(got[key], key)
    for f in dataclasses.fields(Params):
        val = getattr(args, "param_" + f.name, None)
        if val is not None:
            fields[f.name] = val
    return got, params_from(fields)


def _check_type(settings, key, kind):
    val = settings[key]
    ok = (isinstance(val, kind) and not isinstance(val, bool)) if kind is not bool \
        else isinstance(val, bool)
    if kind is float:
        ok = isinstance(val, (int, float)) and not isinstance(val, bool)
    if not ok:
        raise ValueError(f"{key} must be {kind.__name__}, got {val!r}")
    return float(val) if kind is float else val


# --------------------------------------------------------------------------- reproduce
def _reproduce_args(p):
    from analysis.common import FIGURES_DIR

    p.add_argument("--quick", action="store_true",
                   help="coarse grids and few samples (CI; about 2 minutes)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help=f"output folder (default: {FIGURES_DIR}, or {FIGURES_DIR / 'quick'} "
                        "with --quick, so a quick run never overwrites the full figures)")
    p.add_argument("--seed", type=int, default=0, help="seed of every analysis (default 0)")
    p.add_argument("--with-learning", action="store_true",
                   help="also run the learning experiments (slow)")
    p.add_argument("--only", nargs="+", metavar="NAME",
                   help="run only these analyses (see --list)")
    p.add_argument("--list", action="store_true", help="list the analyses and exit")


def _reproduce(args):
    from analysis import registry

    if args.list:
        for a in registry.ANALYSES:
            print(f"{a.name:22s} {'(learning) ' if a.learning else ''}{a.description}")
        return 0
    from analysis.common import FIGURES_DIR

    chosen = registry.select(args.only, args.with_learning)  # ValueError for unknown names
    if args.out is None:
        args.out = str(FIGURES_DIR / "quick" if args.quick else FIGURES_DIR)
    log = (lambda msg: print(msg, file=sys.stderr, flush=True))
    res = registry.run_all(chosen, args.out, args.quick, args.seed, log=log,
                           debug=args.debug)
    counts = {k: sum(v.verdict == k for v in res.verdicts) for k in ("holds", "partly",
                                                                        "fails")}
    print(f"{len(res.verdicts)} verdicts ({counts['holds']} hold, {counts['partly']} partly, "
          f"{counts['fails']} fail) in {sum(res.timings.values()):.1f} s; report: "
          f"{Path(args.out) / 'REPORT.md'}")
    for name, err in res.errors.items():
        print(f"not run: {name}: {err}")
    return 0 if res.ok else EXIT_FAILED


# --------------------------------------------------------------------------- map
_MAP_DEFAULTS = dict(device=(-350.0, -150.0, 0.0), target=(50.0, -200.0, 0.0),
                     altitude=100.0, grid=201, seed=0, threshold=0.6, method="exact")


def _map_args(p):
    p.add_argument("--device", type=_point, help="the UAV's device X,Y [m] (default -350,-150)")
    p.add_argument("--target", type=_point, help="its sensing target X,Y [m] (default 50,-200)")
    p.add_argument("--altitude", type=float, help="UAV altitude [m] (default 100)")
    p.add_argument("--grid", type=int, help="points per axis (default 201)")
    p.add_argument("--seed", type=int, help="seed of the other UAVs' devices (default 0)")
    p.add_argument("--threshold", type=float,
                   help="dominance threshold in (0.5, 1]; below it 'mixed' (default 0.6)")
    p.add_argument("--method", choices=("exact", "paper"), help="Proposition 1 form")
    p.add_argument("--name", default="map", help="output file stem (default: map)")
    _add_common(p)


def _map(args):
    from analysis.fig9_maps import STATES, plane_map, plot_plane_map

    s, params = _settings(args, _MAP_DEFAULTS, points=("device", "target"))
    m = plane_map(s["device"], s["target"], _check_type(s, "altitude", float), params,
                  _check_type(s, "grid", int), _check_type(s, "seed", int),
                  _check_type(s, "threshold", float), s["method"], show=not args.quiet)
    path = plot_plane_map(m, args.out, args.name)
    counts = np.bincount(m.df.state, minlength=4) / len(m.df)
    print(f"{s['grid']}x{s['grid']} map, {len(m.df)} points in the cell, {m.seconds:.2f} s")
    for name, f in zip(STATES + ("mixed",), counts):
        print(f"  {name:9s} dominates {100 * f:5.1f} % of the cell")
    print(f"wrote {path} and {path.with_suffix('.csv')}")
    return 0


# --------------------------------------------------------------------------- switching
_SWITCH_DEFAULTS = dict(device=None, altitude=100.0, grid=41, samples=41, method="exact")


def _switching_args(p):
    p.add_argument("--device", type=_point,
                   help="one device X,Y [m]: print its switching point instead of a map")
    p.add_argument("--altitude", type=float, help="UAV altitude [m] (default 100)")
    p.add_argument("--grid", type=int, help="device grid points per axis (default 41)")
    p.add_argument("--samples", type=int,
                   help="scan points on each device-BS line before brentq (default 41)")
    p.add_argument("--method", choices=("exact", "paper"), help="Proposition 1 form")
    p.add_argument("--name", default="switching", help="output file stem (default: switching)")
    _add_common(p)


def _switching(args):
    from analysis import switching_map as sm

    s, params = _settings(args, _SWITCH_DEFAULTS, points=("device",))
    alt = _check_type(s, "altitude", float)
    samples = _check_type(s, "samples", int)
    if s["device"] is not None:
        l2d, frac, n = sm.switching_point(s["device"], alt, params, samples, s["method"])
        if n == 0:
            print(f"device {s['device'][:2]}: PU - PC does not change sign on the "
                  "device-BS line (no switching point)")
        else:
            print(f"device {s['device'][:2]}: switching point at L_2D = {l2d:.2f} m from the "
                  f"device = {frac:.4f} of L_BD ({n} sign change(s) on the scan)")
        return 0
    grid = _check_type(s, "grid", int)
    if grid < 2:
        raise ValueError(f"grid must be an integer >= 2, got {grid}")
    t0 = time.perf_counter()
    df = sm.switching_table(sm.device_grid(grid, params.cell_radius), alt, params, samples,
                            s["method"], show=not args.quiet)
    path = sm.plot_switching(df, params, alt, samples, args.out, args.name)
    v = sm.switching_verdict(df, path.name)
    print(f"{len(df)} devices in {time.perf_counter() - t0:.1f} s: {v.verdict}: {v.claim}")
    print("  " + ", ".join(f"{k} = {x:.4g}" for k, x in v.numbers.items()))
    print(f"wrote {path} and {path.with_suffix('.csv')}")
    return 0


# --------------------------------------------------------------------------- chain
_CHAIN_DEFAULTS = dict(pu=None, pc=None, uavs=None, devices=None, chain_method="recursion")


def _json_matrix(text):
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"expected a JSON array like [[0.3,0.5],[0.6,0.2]] "
                                         f"(frames x UAVs), got {text!r} ({exc.msg})")


def _chain_args(p):
    p.add_argument("--pu", type=_json_matrix, help="PU per frame and UAV, JSON (T_t x N)")
    p.add_argument("--pc", type=_json_matrix, help="PC per frame and UAV, JSON (T_t x N)")
    p.add_argument("--uav", dest="uavs", type=_point, action="append",
                   help="a hovering UAV X,Y,Z [m] (repeat; with --dev per UAV)")
    p.add_argument("--dev", dest="devices", type=_point, action="append",
                   help="that UAV's device X,Y [m] (repeat, same order as --uav)")
    p.add_argument("--chain-method", choices=("recursion", "matrix"),
                   help="inner-chain method (default recursion)")
    p.add_argument("--matrix", action="store_true",
                   help="print the explicit transition matrices with state labels "
                        f"(N <= {MATRIX_PRINT_MAX_UAVS}; without --pu/--pc: the paper's "
                        "example size N=3, K=1, T_t=2 with illustrative values)")
    _add_common(p, out=False)


def _chain(args):
    import pandas as pd

    from .chain import absorption, format_matrix, inner_transition_matrices, state_labels
    from .transmission import mode_probabilities

    s, params = _settings(args, _CHAIN_DEFAULTS)
    geometry = s["uavs"] is not None or s["devices"] is not None
    given = s["pu"] is not None or s["pc"] is not None
    if geometry and given:
        raise ValueError("give either --pu/--pc or --uav/--dev, not both")
    k = params.n_subchannels
    if geometry:
        uavs = [_point_value(u, "uav") for u in (s["uavs"] or [])]
        devs = [_point_value(d, "dev") for d in (s["devices"] or [])]
        if len(uavs) != len(devs) or not uavs:
            raise ValueError(f"give one --dev per --uav, got {len(uavs)} --uav and "
                             f"{len(devs)} --dev")
        pu, pc = mode_probabilities(np.array(uavs), np.array(devs), params)
        pu = np.tile(np.atleast_1d(pu), (params.t_trans, 1))
        pc = np.tile(np.atleast_1d(pc), (params.t_trans, 1))
    elif given:
        if s["pu"] is None or s["pc"] is None:
            raise ValueError("give both --pu and --pc")
        pu, pc = s["pu"], s["pc"]
    elif args.matrix:
        pu, pc, k = EXAMPLE_PU, EXAMPLE_PC, (k if args.param_n_subchannels else 1)
    else:
        raise ValueError("give --pu and --pc, or --uav/--dev pairs, or --matrix")
    res = absorption(pu, pc, k, s["chain_method"])
    pu, pc = np.asarray(pu, dtype=float), np.asarray(pc, dtype=float)
    t_t, n = pu.shape
    table = {"UAV": np.arange(1, n + 1)}
    for t in range(t_t):
        table[f"PU(t={t + 1})"] = pu[t]
        table[f"PC(t={t + 1})"] = pc[t]
    table.update({"p^u_ts": res.u2d, "p^c_ts": res.cellular, "p_tf": res.failed})
    print(f"inner chain: N = {n} UAVs, K = {k} subchannels, T_t = {t_t} frames "
          f"({res.method}); allocation by PU + PC, ties to the lower index")
    print(pd.DataFrame(table).to_string(index=False, float_format=lambda x: f"{x:.6f}"))
    if args.matrix:
        if n > MATRIX_PRINT_MAX_UAVS:
            raise ValueError(f"--matrix prints 3^N rows a frame; N must be <= "
                             f"{MATRIX_PRINT_MAX_UAVS}, got {n}")
        labels = state_labels(n)
        for t, mat in enumerate(inner_transition_matrices(pu, pc, k)):
            print(f"\nframe {t + 1} (T_s + {t + 1}): row state -> next state: probability")
            print(format_matrix(mat, labels))
    return 0


# --------------------------------------------------------------------------- table
#: Subcommands: name -> Command(help, add_arguments, run).  One entry adds one.
COMMANDS = {
    "reproduce": Command("run the analyses, write the figures and REPORT.md",
                         _reproduce_args, _reproduce),
    "map": Command("Fig. 9(a)-style transmission-state map of one UAV over the cell",
                   _map_args, _map),
    "switching": Command("switching points of PU - PC along device-BS lines",
                         _switching_args, _switching),
    "chain": Command("inner-chain absorption for given PU/PC or a geometry; --matrix",
                     _chain_args, _chain),
    "train": Command("train a learner (dqn/pg/iql/vi); checkpoint, curve, utility", "u2dmarkov.train_cli:add_arguments", "u2dmarkov.train_cli:run"),
}


def build_parser():
    """The argparse parser with every subcommand of :data:`COMMANDS`."""
    parser = _Parser(prog="u2dmarkov",
                     description="Cellular UAV-to-device communications (Wu, Zhang, Wu, "
                                 "Song): reproduce the figures, maps, inner chain.")
    parser.add_argument("--debug", action="store_true",
                        help="show tracebacks instead of one-line errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, cmd in COMMANDS.items():
        p = sub.add_parser(name, help=cmd.help, description=cmd.help)
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                       help="show tracebacks instead of one-line errors")
        _resolve(cmd.add_arguments)(p)
        p.set_defaults(_run=cmd.run)
    return parser


#: Options whose value may start with "-" (negative coordinates): ``--dev -350,-150`` is
#: passed to argparse as ``--dev=-350,-150``, which it would otherwise take for an option.
_POINT_OPTIONS = ("--device", "--target", "--uav", "--dev")


def _join_negative_points(argv):
    out, i = [], 0
    while i < len(argv):
        tok = argv[i]
        if (tok in _POINT_OPTIONS and i + 1 < len(argv) and len(argv[i + 1]) > 1
                and argv[i + 1][0] == "-" and (argv[i + 1][1].isdigit() or argv[i + 1][1] == ".")):
            out.append(f"{tok}={argv[i + 1]}")
            i += 2
        else:
            out.append(tok)
            i += 1
    return out


def main(argv=None):
    """Entry point of ``u2dmarkov``; returns the exit status (0 ok, 1 failed, 2 usage)."""
    argv = _join_negative_points(sys.argv[1:] if argv is None else list(argv))
    debug = "--debug" in argv
    try:
        args = build_parser().parse_args(argv)
        if args.command is None:
            raise UsageError("u2dmarkov: error: give a command: " + ", ".join(COMMANDS)
                             + " (see u2dmarkov --help)")
        return _resolve(args._run)(args)
    except (UsageError, ValueError, TypeError) as exc:
        if debug:
            raise
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if not msg.startswith("u2dmarkov"):
            msg = f"u2dmarkov: error: {msg}"
        print(msg, file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("u2dmarkov: interrupted", file=sys.stderr)
        return 130
