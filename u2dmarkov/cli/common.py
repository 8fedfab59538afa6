"""What the subcommands of ``u2dmarkov`` share: the parser, options, scenario merging,
output folders and the exit statuses.

Values are checked with :mod:`u2dmarkov.util.checks`, named by where they came from
(:meth:`Settings.name`: ``--grid``, or ``scenario file 'FILE': grid``); the ``TypeError``
or ``ValueError`` of a check is the command's one-line error (exit status 2).

Light by design: importing it (and building a parser) imports neither matplotlib nor the
learning stack; each subcommand imports what it needs when it runs.

Exit statuses (:func:`u2dmarkov.cli.main.main`): 0 done, 1 the computation failed (e.g. training
diverged), 2 bad input -- one line ``u2dmarkov: error: ...`` on stderr, no traceback --, 130
interrupted (Ctrl-C).
"""
from __future__ import annotations

import argparse
import dataclasses
import importlib
import math

from ..model.params import CELL_RADIUS_MAX, FADING_CONVENTIONS, RICE_K_MODELS, Params
from ..model.scenario import load_scenario, params_from

__all__ = ["EXIT_OK", "EXIT_FAILED", "EXIT_USAGE", "EXIT_INTERRUPTED", "UsageError", "Parser",
           "lazy_choice", "point", "point_value", "add_params_options", "add_common",
           "Settings", "settings", "output_dir", "explicit_params", "refuse_options",
           "LEARNING_FIELDS", "SENSING_FIELDS"]

#: Exit statuses: done, the computation failed, bad input, interrupted (Ctrl-C, 128 + 2).
EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


class UsageError(Exception):
    """A bad command line (turned into one line on stderr and exit status 2)."""


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line (:class:`UsageError`), no usage
    block, starting like every error of the command: ``u2dmarkov: error: CMD: ...`` (the
    subcommand named inside)."""

    def error(self, message):
        command = self.prog.partition(" ")[2]
        raise UsageError(f"u2dmarkov: error: {command + ': ' if command else ''}{message}")


class lazy_choice:
    """``type=`` for argparse: a value of type ``kind`` that must be one of the values of a
    ``"module:attribute"``, imported only when the option is given -- so a parser can offer a
    heavy module's choices without importing it when it is built or prints ``--help``
    (argparse's ``choices=`` is iterated to format the help).

    Examples
    --------
    >>> lazy_choice("u2dmarkov.model.params:FADING_CONVENTIONS")("power")
    'power'
    """

    def __init__(self, ref, kind=str):
        self.ref = ref
        self.kind = kind
        self.__name__ = kind.__name__      # argparse names the type in its messages

    def choices(self):
        mod, _, attr = self.ref.partition(":")
        return tuple(getattr(importlib.import_module(mod), attr))

    def __call__(self, text):
        try:
            value = self.kind(text)
        except ValueError:
            value = None
        allowed = self.choices()
        if value not in allowed:
            raise argparse.ArgumentTypeError(
                f"invalid choice: {text!r} (choose from {', '.join(map(str, allowed))})")
        return value


# --------------------------------------------------------------------------- values
def point(text):
    """``"X,Y"`` or ``"X,Y,Z"`` [m] -> a tuple of 3 floats (``Z = 0`` if omitted).

    Examples
    --------
    >>> point("-350,-150")
    (-350.0, -150.0, 0.0)
    """
    try:
        vals = [float(v) for v in str(text).split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y or X,Y,Z in metres, got {text!r}")
    if len(vals) not in (2, 3) or not all(math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"expected X,Y or X,Y,Z in metres, got {text!r}")
    return tuple(vals + [0.0] * (3 - len(vals)))


def point_value(value, name):
    """A scenario value (list of 2-3 numbers or an ``"X,Y"`` string) -> a 3-tuple [m];
    ``name`` names it in the message."""
    if isinstance(value, str):
        try:
            return point(value)
        except argparse.ArgumentTypeError as exc:
            raise ValueError(f"{name}: {exc}") from None
    if (isinstance(value, (list, tuple)) and len(value) in (2, 3)
            and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                    and math.isfinite(v) for v in value)):
        return tuple(float(v) for v in value) + (0.0,) * (3 - len(value))
    raise ValueError(f"{name} must be [x, y] or [x, y, z] in metres, got {value!r}")


_FIELD_TYPES = {"int": int, "float": float, "str": str}
_FIELD_CHOICES = {"fading": FADING_CONVENTIONS, "rice_k_model": RICE_K_MODELS}
_FIELD_LIMITS = {"cell_radius": f"; in (0, {CELL_RADIUS_MAX:g}] m"}

#: Params fields of the learning problem only (the lattice, the altitude band, the speed,
#: the discount): what the maps and the chain never read.
LEARNING_FIELDS = ("discount", "delta", "h_min", "h_max", "h_start", "v_max")
#: Params fields of the sensing part of a cycle only.
SENSING_FIELDS = ("sensing_factor", "frame_s", "t_sense")


def add_params_options(parser):
    """One option per :class:`Params` field (``--r-th``...), default: not given."""
    g = parser.add_argument_group("model parameters (Params fields; default: Table III)")
    for f in dataclasses.fields(Params):
        g.add_argument("--" + f.name.replace("_", "-"), dest="param_" + f.name,
                       type=_FIELD_TYPES[f.type], choices=_FIELD_CHOICES.get(f.name),
                       default=None, metavar=f.name.upper() if f.name not in _FIELD_CHOICES
                       else None, help=f"Params.{f.name} (default {f.default!r}"
                                       f"{_FIELD_LIMITS.get(f.name, '')})")


def add_common(parser, out=True, out_default="."):
    """``--scenario``, ``--out`` (if ``out``), ``--quiet`` and the :class:`Params` options."""
    parser.add_argument("--scenario", metavar="FILE",
                        help="JSON or TOML file with keys of this command and a 'params' "
                             "table; options on the command line override it")
    if out:
        parser.add_argument("--out", metavar="DIR", default=None,
                            help=f"output folder (default: {out_default}); created, and "
                                 "checked before any work")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_params_options(parser)


def explicit_params(args) -> dict:
    """The :class:`Params` fields given as options on the command line."""
    return {f.name: getattr(args, "param_" + f.name) for f in dataclasses.fields(Params)
            if getattr(args, "param_" + f.name, None) is not None}


def refuse_options(args, names, context):
    """``ValueError`` for the first option of ``names`` given on the command line, which
    does not apply in ``context`` (``"with --pu/--pc"``): an option that would be ignored
    is refused, not dropped in silence.  ``names`` are :class:`Params` fields (their
    ``--option``) or other options' ``dest``; values from a scenario file are not refused
    (one file may serve several commands)."""
    given = explicit_params(args)
    for name in names:
        if name in given or (not hasattr(args, "param_" + name)
                             and getattr(args, name, None) not in (None, False)):
            raise ValueError(f"--{name.replace('_', '-')} does not apply {context}")


class Settings(dict):
    """A command's settings (:func:`settings`), each knowing where it came from.

    :meth:`name` is what a check calls the value in its message: the option (``--grid``)
    for a value of the command line or a default, ``scenario file 'FILE': grid`` for a
    value of the scenario file.
    """

    def __init__(self, values=(), sources=None):
        super().__init__(values)
        self.sources = dict(sources or {})

    def name(self, key, option=None) -> str:
        """Where ``self[key]`` came from, as a check names it: its ``option`` (default
        ``--key``) or its scenario file and key."""
        return self.sources.get(key) or option or "--" + key.replace("_", "-")


def settings(args, defaults, points=(), point_lists=()):
    """Defaults, overlaid by the scenario file, overlaid by explicit options.

    ``points`` names settings that are one position, ``point_lists`` settings that are a
    list of positions (each converted by :func:`point_value`).  Returns
    ``(settings, params)``, the settings a :class:`Settings`.
    """
    got = Settings(defaults)
    fields = {}
    if args.scenario:
        data = load_scenario(args.scenario, defaults.keys())
        fields.update(data.pop("params", {}))
        got.update(data)
        got.sources.update({key: f"scenario file {str(args.scenario)!r}: {key}"
                            for key in data})
    for key in defaults:
        val = getattr(args, key, None)
        if val is not None:
            got[key] = val
            got.sources.pop(key, None)
    for key in points:
        if got.get(key) is not None:
            got[key] = point_value(got[key], got.name(key))
    for key in point_lists:
        val = got.get(key)
        if val is None:
            continue
        if not isinstance(val, (list, tuple)) or not val:
            raise ValueError(f"{got.name(key)} must be a list of [x, y] positions in metres, "
                             f"got {val!r}")
        got[key] = [point_value(v, got.name(key)) for v in val]
    fields.update(explicit_params(args))
    return got, params_from(fields)


def output_dir(path, names=(), option="--out"):
    """:func:`u2dmarkov.util.files.prepare_output_dir` with the option named in the message
    (``path`` None: the current folder, ``--out``'s default)."""
    from ..util.files import prepare_output_dir

    path = "." if path is None else path
    try:
        return prepare_output_dir(path, names)
    except ValueError as exc:
        raise ValueError(f"{option} {path}: {exc}") from None

