"""Validation at the public boundary: the value and array checks of the library.

Public functions validate their arguments once, with these checks, and hand plain float64
arrays (or Python ints and floats) to kernels that do not check again.  The checks here
know nothing of the model: those that need :class:`~u2dmarkov.Params` (``as_params``, the
UAV height range, the geometry of a cycle) are :mod:`u2dmarkov.model.params`'s, built on
these.  The rules:

* a value of the wrong **type** raises ``TypeError``: ``bool`` where a number is expected
  (``True`` is not 1 here), complex numbers, strings, ``None`` and other objects;
* a value of the right type but outside its domain raises ``ValueError``;
* the message names the argument, the offending value (and its index in an array) and
  what is allowed.  Nothing is clipped or coerced silently.

Examples
--------
>>> from u2dmarkov.util.checks import as_positions, as_int
>>> as_positions([1, 2, 3], "uav")
array([1., 2., 3.])
>>> as_positions([1, 2], "uav")
Traceback (most recent call last):
...
ValueError: uav must have shape (..., 3) (x, y, z in metres), got shape (2,)
>>> as_int(True, "n_runs", 1)
Traceback (most recent call last):
...
TypeError: n_runs must be an integer >= 1, got True of type bool
"""
from __future__ import annotations

import contextlib
import json
import math
import numbers
import reprlib

import numpy as np

__all__ = ["as_real_array", "as_finite", "as_nonneg", "as_positive", "as_probability",
           "as_not_nan", "refuse", "as_positions", "as_ground_positions",
           "as_receiver_positions", "as_int", "as_real", "as_choice", "as_rng",
           "as_index_array", "scalar_out", "frozen", "kernel_input", "broadcast", "LR_MAX",
           "as_lr", "as_mask", "as_masks", "as_obs", "as_bool", "file_values", "as_table",
           "as_distinct", "as_choices", "as_seed_list", "as_file_stem", "as_in_cell",
           "NAME_MAX_BYTES", "TEMP_NAME_EXTRA", "JSON_MAX_DEPTH", "parse_json",
           "as_json_depth"]

_NUMERIC_KINDS = "iuf"


# --------------------------------------------------------------------------- arrays
def as_real_array(x, name) -> np.ndarray:
    """``x`` as a float64 array; ``TypeError`` unless every entry is a real number.

    Integers and floats of any NumPy width are accepted; ``bool``, complex, strings,
    ``None`` and other objects are refused (``TypeError``).  No value is checked here.
    """
    if type(x) is float:
        return np.asarray(x)
    if isinstance(x, np.ndarray) and x.dtype == np.float64:
        return x
    if isinstance(x, (bool, np.bool_)) or isinstance(x, (str, bytes)):
        raise TypeError(f"{name} must be a real number or an array of real numbers, got "
                        f"{x!r} of type {type(x).__name__}")
    if isinstance(x, (list, tuple)):
        _check_nested(x, name)
    try:
        arr = np.asarray(x)
    except (TypeError, ValueError) as exc:   # ragged nesting and the like
        raise TypeError(f"{name} must be array-like of real numbers, got {x!r}") from exc
    kind = arr.dtype.kind
    if kind == "f":
        return arr.astype(np.float64, copy=False)
    if kind in "iu":
        return arr.astype(np.float64)
    if kind == "O" and arr.size and all(isinstance(v, numbers.Real)
                                        and not isinstance(v, (bool, np.bool_))
                                        for v in arr.flat):
        return arr.astype(np.float64)
    what = {"b": "bool", "c": "complex", "U": "str", "S": "bytes"}.get(kind, str(arr.dtype))
    if kind == "O" and arr.size == 0:
        what = "an empty object array"
    raise TypeError(f"{name} must be array-like of real numbers, got {what} values: {x!r}")


#: Deepest nesting of lists accepted as an array: NumPy's own limit on dimensions.
MAX_NESTING = 64


def _check_nested(x, name, what="array-like of real numbers"):
    """``TypeError`` for a ``bool`` anywhere in nested lists/tuples (NumPy would turn
    ``[1.0, True]`` into ``[1.0, 1.0]`` in silence), ``ValueError`` for nesting deeper than
    :data:`MAX_NESTING` (which would otherwise end in a ``RecursionError``).  Iterative."""
    stack = [(x, 1)]
    while stack:
        v, depth = stack.pop()
        if isinstance(v, (list, tuple)):
            if depth > MAX_NESTING:
                raise ValueError(f"{name} is nested more than {MAX_NESTING} levels deep; an "
                                 f"array has at most {MAX_NESTING} dimensions")
            stack.extend((e, depth + 1) for e in v)
        elif isinstance(v, (bool, np.bool_)):
            raise TypeError(f"{name} must be {what}, got a bool ({v!r}) among its entries: "
                            f"{reprlib.repr(x)}")


def _first_bad(arr, bad):
    """``(index, value)`` of the first ``True`` of ``bad`` (the value as a Python number);
    ``((), value)`` for 0-d."""
    if arr.ndim == 0:
        return (), arr[()].item()
    idx = tuple(int(i) for i in np.argwhere(bad)[0])
    return idx, arr[idx].item()


def _where(idx):
    return f" at index {idx}" if idx != () else ""


def refuse(name, arr, bad, allowed):
    """Raise the ``ValueError`` of a failed array check: ``"<name> must be <allowed>, got
    <value> at index <i>"`` for the first ``True`` entry of ``bad``."""
    idx, val = _first_bad(arr, bad)
    raise ValueError(f"{name} must be {allowed}, got {val!r}{_where(idx)}")


def as_finite(x, name) -> np.ndarray:
    """Float array of finite values."""
    arr = as_real_array(x, name)
    bad = ~np.isfinite(arr)
    if bad.any():
        refuse(name, arr, bad, "finite")
    return arr


def as_not_nan(x, name) -> np.ndarray:
    """Float array without NaN (``+-inf`` allowed)."""
    arr = as_real_array(x, name)
    bad = np.isnan(arr)
    if bad.any():
        refuse(name, arr, bad, "a number (not NaN)")
    return arr


def as_nonneg(x, name, *, allow_inf=False) -> np.ndarray:
    """Float array of values ``>= 0``, finite (or also ``+inf`` with ``allow_inf``)."""
    if type(x) is float and x >= 0.0 and (x < math.inf or allow_inf):   # scalar fast path
        return np.asarray(x)
    arr = as_real_array(x, name)
    ok = arr >= 0.0
    ok &= (arr < np.inf) if not allow_inf else ok
    if not ok.all():
        refuse(name, arr, ~ok, ">= 0 (finite or +inf)" if allow_inf else "finite and >= 0")
    return arr


def as_positive(x, name) -> np.ndarray:
    """Float array of finite values ``> 0``."""
    arr = as_real_array(x, name)
    ok = (arr > 0.0) & (arr < np.inf)
    if not ok.all():
        refuse(name, arr, ~ok, "finite and > 0")
    return arr


def as_probability(x, name) -> np.ndarray:
    """Float array with every entry in [0, 1]."""
    arr = as_real_array(x, name)
    ok = (arr >= 0.0) & (arr <= 1.0)
    if not ok.all():
        refuse(name, arr, ~ok, "probabilities in [0, 1]")
    return arr


# --------------------------------------------------------------------------- positions
def as_positions(x, name) -> np.ndarray:
    """Float array of shape ``(..., 3)`` with finite entries [m]."""
    arr = as_real_array(x, name)
    if arr.ndim == 0 or arr.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (..., 3) (x, y, z in metres), "
                         f"got shape {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        idx, val = _first_bad(arr, bad)
        raise ValueError(f"{name} must be finite, got {val!r} at index {idx}")
    return arr


def as_ground_positions(x, name="device") -> np.ndarray:
    """Ground positions ``(..., 3)`` with z = 0 (devices and targets lie on the ground)."""
    arr = as_positions(x, name)
    bad = arr[..., 2] != 0.0
    if bad.any():
        idx, val = _first_bad(arr[..., 2], bad)
        raise ValueError(f"{name} must lie on the ground (z = 0), got z={val!r}{_where(idx)}")
    return arr


def as_receiver_positions(x, name, h_bs) -> np.ndarray:
    """Ground-end positions ``(..., 3)`` of an air-to-ground link: ``0 <= z <= h_bs``.

    A device (z = 0), the BS antenna (z = ``h_bs``) or anything in between; always below
    every valid UAV height, since ``Params`` keeps ``h_bs <= 22.5`` m.
    """
    arr = as_positions(x, name)
    z = arr[..., 2]
    bad = ~((z >= 0.0) & (z <= h_bs))
    if bad.any():
        idx, val = _first_bad(z, bad)
        raise ValueError(f"{name} must be a ground receiver with 0 <= z <= h_bs = {h_bs} m "
                         f"(a device or the BS antenna), got z={val!r}{_where(idx)}")
    return arr


# --------------------------------------------------------------------------- scalars
def as_int(value, name, lo=None, hi=None, *, why=None) -> int:
    """A Python ``int`` in ``[lo, hi]``; ``TypeError`` for non-integers (``bool`` too).

    ``why`` says why the upper limit ``hi`` is there; the message of a value above it
    gives the reason.

    Examples
    --------
    >>> as_int(1002, "--grid", 3, 1001, why="786 000 points in the cell, ~30 s")
    Traceback (most recent call last):
    ...
    ValueError: --grid must be an integer in [3, 1001] (786 000 points in the cell, ~30 s), got 1002
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer{_range_text(lo, hi)}, got {value!r} "
                        f"of type {type(value).__name__}")
    v = int(value)
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        hint = f" ({why})" if why and hi is not None and v > hi else ""
        raise ValueError(f"{name} must be an integer{_range_text(lo, hi)}{hint}, got {v!r}")
    return v


def _range_text(lo, hi):
    if lo is not None and hi is not None:
        return f" in [{lo}, {hi}]"
    if lo is not None:
        return f" >= {lo}"
    if hi is not None:
        return f" <= {hi}"
    return ""


def as_real(value, name, lo=-math.inf, hi=math.inf, *, lo_open=False, hi_open=False,
            what=None) -> float:
    """A finite Python ``float`` in the interval from ``lo`` to ``hi`` (closed unless open).

    ``TypeError`` for anything that is not a real number (``bool`` and strings included),
    ``ValueError`` for NaN, infinities and values outside the interval; ``what`` names
    the interval in the message (default: the interval itself).
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {value!r} of type "
                        f"{type(value).__name__}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if not ((v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)):
        raise ValueError(f"{name} must be {what or _interval_text(lo, hi, lo_open, hi_open)}, "
                         f"got {value!r}")
    return v


def _interval_text(lo, hi, lo_open, hi_open):
    if hi == math.inf:
        return f"{'>' if lo_open else '>='} {lo:g}"
    if lo == -math.inf:
        return f"{'<' if hi_open else '<='} {hi:g}"
    return f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"


def as_choice(value, name, choices, *, what=None):
    """``value`` if it is one of ``choices``, else ``ValueError``.

    The choices are strings, or integers (then ``True`` and ``1.0`` match none of them);
    ``what`` names the kind of value in the message.

    Examples
    --------
    >>> as_choice(2, "hidden", (0, 1, 3, 5), what="a hidden-layer preset")
    Traceback (most recent call last):
    ...
    ValueError: hidden must be a hidden-layer preset, one of (0, 1, 3, 5), got 2
    """
    choices = tuple(choices)
    kind = str if all(isinstance(c, str) for c in choices) else numbers.Integral
    if (not isinstance(value, kind) or isinstance(value, (bool, np.bool_))
            or value not in choices):
        raise ValueError(f"{name} must be {what + ', ' if what else ''}one of {choices}, "
                         f"got {value!r}")
    return value


def as_bool(value, name) -> bool:
    """``value`` if it is a ``bool``; ``TypeError`` for anything else (``0`` and ``1``
    too)."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be true or false (a bool), got {value!r} of type "
                        f"{type(value).__name__}")
    return bool(value)


def as_rng(rng, name="rng", *, none_ok=False) -> np.random.Generator:
    """A :class:`numpy.random.Generator` from a generator, an integer seed or a
    :class:`numpy.random.SeedSequence` (``np.random.default_rng(rng)``: the same seed gives
    the same draws).  ``None`` gives a fresh, unseeded generator only with ``none_ok``
    (where a function documents it); elsewhere it is a ``TypeError``, like ``bool``,
    floats and the legacy ``RandomState``.
    """
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, np.random.SeedSequence) or (rng is None and none_ok):
        return np.random.default_rng(rng)
    if isinstance(rng, numbers.Integral) and not isinstance(rng, (bool, np.bool_)):
        if rng < 0:
            raise ValueError(f"{name} as a seed must be an integer >= 0, got {rng!r}")
        return np.random.default_rng(int(rng))
    raise TypeError(f"{name} must be a numpy.random.Generator, a SeedSequence or an integer "
                    f"seed{' (or None)' if none_ok else ''}, got {type(rng).__name__}")


def as_index_array(x, name, size) -> np.ndarray:
    """An int64 array of indices in ``[0, size)``; ``TypeError`` unless integers (a
    ``bool`` inside a list too)."""
    if isinstance(x, (list, tuple)):
        _check_nested(x, name, "integers")
    arr = np.asarray(x)
    if arr.dtype.kind not in "iu":
        if arr.dtype.kind == "O" and arr.size and all(
                isinstance(v, numbers.Integral) and not isinstance(v, (bool, np.bool_))
                for v in arr.flat):
            arr = arr.astype(np.int64)
        elif not (arr.size == 0 and arr.dtype.kind == "f"):
            raise TypeError(f"{name} must be integers, got {arr.dtype} values: {x!r}")
    arr = arr.astype(np.int64, copy=False)
    bad = (arr < 0) | (arr >= size)
    if bad.any():
        refuse(name, arr, bad, f"indices in [0, {size})")
    return arr


# --------------------------------------------------------------------------- settings
# Values that people write: command-line options, scenario and spec files, metadata.  The
# name given says where the value came from ("--grid", "spec 'sweep.toml': budget").
@contextlib.contextmanager
def file_values():
    """Checks of values read from a file: their ``TypeError`` becomes a ``ValueError``.

    A file can hold any JSON or TOML value, so a value of the wrong type there is bad
    input like any other; the functions that read files promise one ``ValueError``
    naming the file and the key (the message stays the check's own).

    Examples
    --------
    >>> with file_values():
    ...     as_int(2.5, "spec: episodes", 1)
    Traceback (most recent call last):
    ...
    ValueError: spec: episodes must be an integer >= 1, got 2.5 of type float
    """
    try:
        yield
    except TypeError as exc:
        raise ValueError(str(exc)) from None


def as_table(value, name, what="a table (dict)") -> dict:
    """``value`` if it is a ``dict`` (a JSON object, a TOML table), else ``TypeError``;
    ``what`` says what the table holds."""
    if not isinstance(value, dict):
        raise TypeError(f"{name} must be {what}, got {type(value).__name__}")
    return value


def as_distinct(values, name):
    """``values`` unless two of them are equal (and of the same type: ``1`` and ``1.0``
    differ), else ``ValueError``."""
    if len({repr(v) for v in values}) != len(values):
        raise ValueError(f"{name} has repeated values: {values!r}")
    return values


def as_choices(values, name, choices) -> tuple:
    """A non-empty list (as JSON and TOML give it) of distinct strings of ``choices``, as a
    tuple.

    Examples
    --------
    >>> as_choices(["dqn", "ppo"], "algos", ("dqn", "pg"))
    Traceback (most recent call last):
    ...
    ValueError: algos has unknown value(s) ['ppo']; allowed: dqn, pg
    """
    allowed = ", ".join(choices)
    if not isinstance(values, list) or not all(isinstance(v, str) for v in values):
        raise TypeError(f"{name} must be a non-empty list of names from {allowed}, got "
                        f"{values!r}")
    if not values:
        raise ValueError(f"{name} must be a non-empty list of names from {allowed}, got []")
    bad = [v for v in values if v not in choices]
    if bad:
        raise ValueError(f"{name} has unknown value(s) {bad}; allowed: {allowed}")
    return tuple(as_distinct(values, name))


def as_seed_list(value, name, most=None, *, why=None) -> tuple:
    """Seeds: a count ``n >= 1`` (the seeds ``0, 1, ..., n-1``) or a non-empty list of distinct
    integers ``>= 0``, as a tuple; with ``most``, at most that many seeds (checked before
    the tuple of a count is built; ``why`` says why).

    Examples
    --------
    >>> as_seed_list(3, "seeds"), as_seed_list([4, 1], "seeds")
    ((0, 1, 2), (4, 1))
    >>> as_seed_list(10 ** 12, "seeds", 100_000)
    Traceback (most recent call last):
    ...
    ValueError: seeds must be at most 100000 seeds, got a count of 1000000000000
    """
    allowed = "a count >= 1 or a non-empty list of integers >= 0"
    hint = f" ({why})" if why else ""
    if isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_)):
        if value < 1:
            raise ValueError(f"{name} must be {allowed}, got {value}")
        if most is not None and value > most:
            raise ValueError(f"{name} must be at most {most} seeds{hint}, got a count of "
                             f"{value}")
        return tuple(range(int(value)))
    if not isinstance(value, list) or not all(
            isinstance(v, numbers.Integral) and not isinstance(v, (bool, np.bool_))
            for v in value):
        raise TypeError(f"{name} must be {allowed}, got {value!r}")
    if not value or min(value) < 0:
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    if most is not None and len(value) > most:
        raise ValueError(f"{name} must be at most {most} seeds{hint}, got a list of "
                         f"{len(value)}")
    return tuple(int(v) for v in as_distinct(value, name))


#: The longest file name (bytes, UTF-8) most file systems take (ext4, XFS, Btrfs, tmpfs:
#: NAME_MAX = 255).
NAME_MAX_BYTES = 255
#: What a temporary name (``<name>.<pid>.<random>.tmp``, :mod:`u2dmarkov.util.files`) adds to
#: a file's name at most: a dot, a pid of up to 7 digits (Linux's largest, 4194304), a dot,
#: 8 random characters and ``.tmp``.
TEMP_NAME_EXTRA = 21


def as_file_stem(value, name, suffixes=()) -> str:
    """An output file stem: non-empty, no path separator, not ``.``/``..``, printable and
    not starting with ``-``, so that the files it names stay in their folder; and short
    enough that the stem with each of ``suffixes`` (``".png"``, ``".csv.gz"``) and its
    temporary name fit in :data:`NAME_MAX_BYTES` (at most ``NAME_MAX_BYTES -
    TEMP_NAME_EXTRA`` = 234 bytes of UTF-8 with the longest suffix).

    Examples
    --------
    >>> as_file_stem("fig_a", "--name")
    'fig_a'
    >>> as_file_stem("../up", "--name")
    Traceback (most recent call last):
    ...
    ValueError: --name must be a file stem without path separators (not '', '.', '..', nor starting with '-'), got '../up'
    """
    allowed = ("a file stem without path separators (not '', '.', '..', nor starting with "
               "'-')")
    if not isinstance(value, str):
        raise TypeError(f"{name} must be {allowed}, got {value!r} of type "
                        f"{type(value).__name__}")
    if (not value or value in (".", "..") or "/" in value or "\\" in value or "\0" in value
            or not value.isprintable() or value.startswith("-")):
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    longest = max((len(sfx.encode("utf-8")) for sfx in suffixes), default=0)
    limit = NAME_MAX_BYTES - TEMP_NAME_EXTRA - longest
    size = len(value.encode("utf-8"))
    if size > limit:
        raise ValueError(f"{name} must be at most {limit} bytes long (UTF-8) so that its "
                         f"files and their temporary names fit in the file system's "
                         f"{NAME_MAX_BYTES}-byte names, got {size} bytes: "
                         f"{reprlib.repr(value)}")
    return value


def as_in_cell(position, name, cell_radius):
    """``position`` (x, y, ...) [m] if it lies in the cell disc of radius ``cell_radius``
    around the BS, else ``ValueError``."""
    x, y = float(position[0]), float(position[1])
    r = math.hypot(x, y)
    if not r <= cell_radius:
        raise ValueError(f"{name} ({x:g}, {y:g}) is outside the cell: {r:.1f} m from the BS, "
                         f"cell radius {cell_radius:g} m")
    return position


# --------------------------------------------------------------------------- learning
#: Largest learning rate accepted anywhere in the learning layer (the DQN family's and PG's
#: Adam rate, IQL's step ``alpha``).  Adam moves every parameter by about ``lr`` per step
#: whatever the gradient's scale (``|m_hat / (sqrt(v_hat) + eps)| <~ 1``), and the paper's
#: layers start with weights of at most ``sqrt(6 / fan_in) <= 0.45`` in magnitude; a step of
#: 1 already replaces a network by noise, so nothing above 1 can learn (the paper uses
#: 1e-3).  For plain SGD on a batch-mean loss the same bound keeps a step at most one
#: gradient long, and a tabular step ``alpha`` is a convex weight, at most 1 by definition.
#: The bound exists so that a typo such as ``--lr 1e30`` is refused before any work,
#: instead of training to NaN weights.
LR_MAX = 1.0


def as_lr(value, name="lr") -> float:
    """A learning rate: a finite float in ``(0, LR_MAX]`` (:data:`LR_MAX` says why).

    Examples
    --------
    >>> as_lr(1e-3)
    0.001
    >>> as_lr(2.0)
    Traceback (most recent call last):
    ...
    ValueError: lr must be in (0, 1], got 2.0 (a learning rate above 1 replaces a network by noise in one step; the paper uses 1e-3)
    """
    try:
        return as_real(value, name, 0.0, LR_MAX, lo_open=True)
    except ValueError as exc:
        raise ValueError(f"{exc} (a learning rate above {LR_MAX:g} replaces a network by "
                         f"noise in one step; the paper uses 1e-3)") from None


def as_mask(mask, n_actions, name="mask") -> np.ndarray:
    """The available actions as a bool vector of ``n_actions`` entries, at least one True.

    Integer 0/1 masks (PettingZoo's ``int8`` convention) are accepted and converted; other
    integers are a ``ValueError``, other dtypes a ``TypeError``.

    Examples
    --------
    >>> as_mask(np.array([0, 1, 1], np.int8), 3)
    array([False,  True,  True])
    """
    return _as_mask_array(mask, (n_actions,), name)


def as_masks(masks, n_rows, n_actions, name="masks") -> np.ndarray:
    """Several agents' masks (:func:`as_mask`) as one bool array ``(n_rows, n_actions)``,
    validated at once; every row needs an available action.

    Examples
    --------
    >>> as_masks([[1, 0], [0, 1]], 2, 2).tolist()
    [[True, False], [False, True]]
    """
    return _as_mask_array(masks, (n_rows, n_actions), name)


def _as_mask_array(mask, shape, name):
    arr = np.asarray(mask)
    if arr.dtype != np.bool_:
        if arr.dtype.kind not in "iu":
            raise TypeError(f"{name} must be a boolean or 0/1 integer vector (available "
                            f"actions), got dtype {arr.dtype}")
        as_bool = arr.astype(bool)
        if (arr != as_bool).any():       # 1.4 us a mask; np.isin took 28 us (every step)
            raise ValueError(f"{name} must hold only 0 and 1, got values "
                             f"{np.unique(arr)[:5]!r}")
        arr = as_bool
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    empty = ~arr.any(axis=-1)
    if empty.any():
        rows = "" if arr.ndim == 1 else f" in row(s) {np.flatnonzero(empty)[:10].tolist()}"
        raise ValueError(f"{name} has no available action (all False){rows}; "
                         f"at least one action must be allowed")
    return arr


def as_obs(obs, obs_dim, name="obs") -> np.ndarray:
    """An observation: a finite float64 vector of ``obs_dim`` entries."""
    try:
        arr = np.asarray(obs, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a vector of real numbers, got {obs!r}") from exc
    if arr.shape != (obs_dim,):
        raise ValueError(f"{name} must be a vector of shape ({obs_dim},), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite, got {arr!r}")
    return arr


# --------------------------------------------------------------------------- results
def scalar_out(arr):
    """A 0-d array becomes a NumPy scalar (``scipy.special`` convention)."""
    arr = np.asarray(arr)
    return arr[()] if arr.ndim == 0 else arr


def broadcast(*arrays):
    """``arrays`` broadcast to one shape, as read-only views (``np.broadcast_to``: unlike
    ``np.broadcast_arrays`` they never warn about writes, and :func:`kernel_input` copies
    them)."""
    shape = np.broadcast_shapes(*(np.shape(a) for a in arrays))
    return [np.broadcast_to(a, shape) for a in arrays]


def kernel_input(x, *shape):
    """``x`` as a C-contiguous, writable float64 array (reshaped to ``shape`` if given).

    The compiled kernels are specialised on the array type, read-only included, so every
    call hands them the same kind of array: one compilation per kernel, not one per
    flavour of input (a frozen topology, a broadcast view).
    """
    arr = np.ascontiguousarray(x, dtype=np.float64)
    if not arr.flags.writeable:
        arr = arr.copy()
    return arr.reshape(shape) if shape else arr


def frozen(x, dtype=float) -> np.ndarray:
    """A read-only array copy of ``x`` (for the frozen result types)."""
    arr = np.array(x, dtype=dtype)
    arr.setflags(write=False)
    return arr


# --------------------------------------------------------------------------- JSON text
#: Deepest nesting of a JSON value read from a file or an option (checkpoint metadata,
#: ``chain --pu``): the toolkit's own files nest 6 levels at most, NumPy arrays 64.
JSON_MAX_DEPTH = 64


class _RepeatedKey(Exception):
    pass


def _unique_keys(pairs):
    out = {}
    for key, value in pairs:
        if key in out:
            raise _RepeatedKey(key)
        out[key] = value
    return out


def parse_json(text, name, *, max_depth=JSON_MAX_DEPTH):
    """``text`` (``str``, or ``bytes`` of UTF-8) parsed as JSON, refusing with one
    ``ValueError`` that names ``name``: text that is not JSON (or not UTF-8), an object with
    a repeated key (JSON would keep the last one in silence), and nesting deeper than
    ``max_depth`` (checked without recursion: Python's parser itself ends in a
    ``RecursionError`` near 1000 levels).

    Examples
    --------
    >>> parse_json('{"a": [1, 2]}', "--pu")
    {'a': [1, 2]}
    >>> parse_json('{"a": 1, "a": 2}', "spec")
    Traceback (most recent call last):
    ...
    ValueError: spec: the key 'a' appears twice in one object
    >>> parse_json("[" * 100 + "]" * 100, "--pu")
    Traceback (most recent call last):
    ...
    ValueError: --pu is nested more than 64 levels deep
    """
    try:
        if isinstance(text, (bytes, bytearray)):
            text = bytes(text).decode("utf-8")
        value = json.loads(text, object_pairs_hook=_unique_keys)
    except _RepeatedKey as exc:
        raise ValueError(f"{name}: the key {exc.args[0]!r} appears twice in one object") \
            from None
    except RecursionError:
        raise ValueError(f"{name} is nested more than {max_depth} levels deep") from None
    except (UnicodeDecodeError, ValueError) as exc:
        raise ValueError(f"{name} is not valid JSON ({exc})") from None
    return as_json_depth(value, name, max_depth)


def as_json_depth(value, name, max_depth=JSON_MAX_DEPTH):
    """``value`` (lists and dicts of JSON values) unless it nests more than ``max_depth``
    levels deep (``ValueError``); iterative, so any depth is checked without recursion."""
    stack = [(value, 1)]
    while stack:
        v, depth = stack.pop()
        if isinstance(v, (list, dict)):
            if depth > max_depth:
                raise ValueError(f"{name} is nested more than {max_depth} levels deep")
            stack.extend((e, depth + 1) for e in (v.values() if isinstance(v, dict) else v))
    return value
