"""Reading a sweep folder (``u2dmarkov sweep --out DIR``) into tidy pandas tables.

* :func:`read_sweep` -- ``runs.csv``: one row per run, typed columns (``docs/data.md``):
  ``key``, ``algo``, ``status`` strings; ``topology_seed``, ``episodes``, ``budget``
  int64; ``seed``, ``run_seed`` nullable ``Int64`` (empty for the deterministic algos);
  utilities, exploitability and times float64 (NaN where empty); each crossed key (the
  folder's ``spec.json``) int64 if every value is an integer, float64 if every value is
  a number, else a string.  Other columns (a later version's) are typed the same way.
* :func:`read_curves` -- every run's ``runs/<key>/curve.csv``, stacked into one long
  table: the run's identity (``key``, ``algo``, ``seed``, ``topology_seed``, the crossed
  keys) and ``episode``, ``env_steps`` (int64), ``train_total``, ``greedy_total``
  (float64; NaN between greedy evaluations).
* :func:`sweep_info` -- the folder's ``spec.json``: its fixed settings, crossed keys and
  the spec that created it.

Files are parsed strictly with the :mod:`csv` module: a damaged file is a ``ValueError``
naming the file and the line (a row with the wrong number of fields, a value that is not
a number, an empty required cell, a key that could not be a run's folder).  Nothing is
unpickled; pandas is imported only when a table is built.
"""
from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path

from ..runs.folder import CURVE, CURVE_COLUMNS, RUNS, RUNS_DIR, SPEC_FILE
from ..util.provenance import PROVENANCE_FIELDS, code_label

__all__ = ["REQUIRED", "CURVE_COLUMNS", "check_sweep_folder", "sweep_info", "read_sweep",
           "read_curves", "computed_by"]

#: Columns every ``runs.csv`` must have.
REQUIRED = ("key", "algo", "topology_seed", "status", "total_utility")
_STR = ("key", "algo", "status")
_INT = ("topology_seed", "episodes", "budget")
_NULLABLE_INT = ("seed", "run_seed")
_FLOAT = ("total_utility", "exploitability", "train_seconds", "seconds", "cpu_seconds")
#: What computed a row (u2dmarkov.util.provenance): text, even a commit of digits only;
#: ``dirty`` a nullable boolean (empty: unknown, e.g. an installed package).
_PROVENANCE_STR = tuple(c for c in PROVENANCE_FIELDS if c != "dirty")
#: A run key, as :mod:`u2dmarkov.runs.spec` builds it: also a folder name under ``runs/``.
_KEY = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.+=-]*$")


def check_sweep_folder(folder) -> Path:
    """``folder`` as a :class:`~pathlib.Path` if it is a sweep folder (a folder with
    ``spec.json`` of format ``u2dmarkov.sweep`` and a ``runs.csv``), else ``ValueError``
    saying what is missing.

    Examples
    --------
    >>> check_sweep_folder("no/such/folder")
    Traceback (most recent call last):
    ...
    ValueError: 'no/such/folder' is not a sweep folder: it does not exist
    """
    if not isinstance(folder, (str, Path)):
        raise TypeError(f"folder must be a path (str or Path), got {folder!r} of type "
                        f"{type(folder).__name__}")
    d = Path(folder)
    what = (None if d.is_dir() else "it does not exist" if not d.exists() else
            "it is a file, not a folder")
    if what is None:
        missing = [n for n in (SPEC_FILE, RUNS) if not (d / n).is_file()]
        if missing:
            what = (f"it has no {' and no '.join(missing)} (write one with u2dmarkov sweep "
                    "SPEC --out DIR)")
    if what:
        raise ValueError(f"{str(folder)!r} is not a sweep folder: {what}")
    return d


def sweep_info(folder) -> dict:
    """The folder's ``spec.json`` (``format``, ``fixed``, ``spec``, ``u2dmarkov``), with
    ``cross_keys`` (the crossed keys, in spec order) at the top; ``ValueError`` naming the
    file if it is not a sweep's."""
    d = check_sweep_folder(folder)
    path = d / SPEC_FILE
    try:
        info = json.loads(path.read_bytes().decode("utf-8"))
        keys = info["fixed"]["cross_keys"]
        if info.get("format") != "u2dmarkov.sweep" or not isinstance(keys, list) or not all(
                isinstance(k, str) for k in keys):
            raise ValueError("not the format u2dmarkov.sweep")
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{str(path)!r} is not a sweep's spec.json ({exc})") from None
    return {**info, "cross_keys": list(keys)}


def _read_csv(path, required):
    """``(header, rows, lines)`` of a CSV file: rows as lists of strings, each with its
    line number; ``ValueError`` naming the file and the line for a damaged one."""
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            reader = csv.reader(fh, strict=True)
            header = next(reader, None)
            if header is None:
                raise ValueError(f"{str(path)!r} is empty (no header line)")
            rows, lines = [], []
            for row in reader:
                if not row:
                    continue
                if len(row) != len(header):
                    raise ValueError(f"{str(path)!r}, line {reader.line_num}: {len(row)} "
                                     f"fields, the header has {len(header)}")
                rows.append(row)
                lines.append(reader.line_num)
    except UnicodeDecodeError as exc:
        raise ValueError(f"{str(path)!r} is not UTF-8 text ({exc.reason} at byte "
                         f"{exc.start})") from None
    except csv.Error as exc:
        raise ValueError(f"{str(path)!r}: not a CSV table ({exc})") from None
    missing = [c for c in required if c not in header]
    if missing or len(set(header)) != len(header):
        raise ValueError(f"{str(path)!r}, line 1: " + (f"columns {missing} are missing"
                         if missing else f"a column is repeated: {header}"))
    return header, rows, lines


def _bad(path, line, col, text, what):
    return ValueError(f"{str(path)!r}, line {line}: column {col!r}: {text!r} is not {what}")


def _ints(path, col, cells, lines, nullable):
    out = []
    for text, line in zip(cells, lines):
        if text == "" and nullable:
            out.append(None)
            continue
        try:
            out.append(int(text))
        except ValueError:
            raise _bad(path, line, col, text, "an integer" + (" (or empty)" if nullable
                                                             else "")) from None
    return out


def _floats(path, col, cells, lines):
    out = []
    for text, line in zip(cells, lines):
        try:
            out.append(math.nan if text == "" else float(text))
        except ValueError:
            raise _bad(path, line, col, text, "a number (or empty)") from None
    return out


def _inferred(cells):
    """A column of another kind: ints, else floats, else the strings."""
    for kind in (int, float):
        try:
            return [kind(c) for c in cells], kind
        except ValueError:
            pass
    return list(cells), str


def _booleans(path, col, cells, lines):
    """``True``/``False``/empty cells as booleans (None for empty)."""
    out = []
    for text, n in zip(cells, lines):
        if text not in ("True", "False", ""):
            raise _bad(path, n, col, text, "True, False or empty")
        out.append(None if text == "" else text == "True")
    return out


def _column(path, col, cells, lines):
    """``(values, dtype)`` of one ``runs.csv`` column (module docstring)."""
    if col in _PROVENANCE_STR:
        return list(cells), object
    if col == "dirty":
        return _booleans(path, col, cells, lines), "boolean"
    if col in _STR:
        bad = [(t, n) for t, n in zip(cells, lines) if t == ""]
        if bad:
            raise _bad(path, bad[0][1], col, "", "a value (the cell is empty)")
        return list(cells), object
    if col in _INT:
        return _ints(path, col, cells, lines, nullable=False), "int64"
    if col in _NULLABLE_INT:
        return _ints(path, col, cells, lines, nullable=True), "Int64"
    if col in _FLOAT or col.startswith("utility_uav_"):
        return _floats(path, col, cells, lines), "float64"
    values, kind = _inferred(cells)
    return values, {int: "int64", float: "float64", str: object}[kind]


def read_sweep(folder, *, status=None):
    """The runs of a sweep folder as a tidy DataFrame: one row per run, typed columns
    (module docstring), in the order of ``runs.csv``.

    Parameters
    ----------
    folder : str or Path
        A sweep folder (``u2dmarkov sweep SPEC --out folder``).
    status : str, optional
        Only the rows of this status (``"ok"``: the finished runs with utilities;
        ``"diverged"``); default every row.

    Returns
    -------
    pandas.DataFrame

    Raises
    ------
    ValueError
        Not a sweep folder, or a damaged ``runs.csv`` (the message names the file and the
        line).

    Examples
    --------
    >>> read_sweep(".")
    Traceback (most recent call last):
    ...
    ValueError: '.' is not a sweep folder: it has no spec.json and no runs.csv (write one with u2dmarkov sweep SPEC --out DIR)
    """
    import pandas as pd

    d = check_sweep_folder(folder)
    if status is not None and not isinstance(status, str):
        raise TypeError(f"status must be a run status (a str, e.g. 'ok') or None, got "
                        f"{status!r}")
    path = d / RUNS
    header, rows, lines = _read_csv(path, REQUIRED)
    cols = {}
    for i, col in enumerate(header):
        values, dtype = _column(path, col, [r[i] for r in rows], lines)
        cols[col] = pd.Series(values, dtype=dtype)
    seen = {}
    for key, line in zip(cols["key"], lines):
        if not _KEY.match(key) or key in seen:
            raise ValueError(f"{str(path)!r}, line {line}: key {key!r} " + (
                f"repeats line {seen[key]}" if key in seen else "is not a run key"))
        seen[key] = line
    df = pd.DataFrame(cols, columns=header)
    if status is not None:
        df = df[df.status == status].reset_index(drop=True)
    return df


def _read_curve(path, cols):
    header, rows, lines = _read_csv(path, CURVE_COLUMNS)
    out = {}
    for i, col in enumerate(header):
        cells = [r[i] for r in rows]
        if col in ("episode", "env_steps"):
            out[col] = _ints(path, col, cells, lines, nullable=False)
        else:
            out[col] = _floats(path, col, cells, lines)
    for col in cols:
        out.setdefault(col, [math.nan] * len(rows))
    return out, len(rows)


def read_curves(folder, runs=None):
    """The curves of a sweep's runs as one long DataFrame: a row per (run, episode) with
    the run's ``key``, ``algo``, ``seed``, ``topology_seed`` and crossed keys, then
    ``episode``, ``env_steps``, ``train_total`` and ``greedy_total`` (module docstring).

    Parameters
    ----------
    folder : str or Path
        The sweep folder.
    runs : pandas.DataFrame, optional
        The runs whose curves to read (rows of :func:`read_sweep`, e.g. a selection);
        default every run of the folder.  Runs without a curve (the deterministic algos)
        have no rows.

    Returns
    -------
    pandas.DataFrame
    """
    import pandas as pd

    d = check_sweep_folder(folder)
    cross = sweep_info(d)["cross_keys"]
    if runs is None:
        runs = read_sweep(d)
    if not isinstance(runs, pd.DataFrame):
        raise TypeError(f"runs must be a DataFrame of read_sweep's rows, got "
                        f"{type(runs).__name__}")
    ident = [c for c in ("key", "algo", "seed", "topology_seed", *cross) if c in runs]
    if "key" not in ident:
        raise ValueError("runs must have the column 'key' (rows of read_sweep)")
    parts = []
    for r in runs[ident].itertuples(index=False):
        key = r[0]
        if not isinstance(key, str) or not _KEY.match(key):
            raise ValueError(f"runs has a key that is not a run key: {key!r}")
        path = d / RUNS_DIR / key / CURVE
        if not path.is_file():
            continue
        cols, n = _read_curve(path, CURVE_COLUMNS)
        frame = pd.DataFrame(cols)
        for j, c in enumerate(ident):
            frame.insert(j, c, pd.Series([r[j]] * n, dtype=runs[c].dtype))
        parts.append(frame)
    if not parts:
        empty = {c: pd.Series([], dtype=runs[c].dtype) for c in ident}
        empty.update({c: pd.Series([], dtype="int64" if c in ("episode", "env_steps")
                                   else "float64") for c in CURVE_COLUMNS})
        return pd.DataFrame(empty)
    return pd.concat(parts, ignore_index=True)


def computed_by(runs) -> list:
    """The code versions that computed the rows of a runs table (:func:`read_sweep`):
    the sorted distinct ``<commit>`` (``<commit>+dirty`` for a changed tree), with
    ``"unknown"`` for rows that do not say (an installed package, or a table written
    before rows recorded it).  More than one: the table mixes code versions, and a
    summary of it should say so.

    Examples
    --------
    >>> import pandas as pd
    >>> computed_by(pd.DataFrame({"commit": ["abc", "abc", "def"],
    ...                           "dirty": pd.array([False, True, None], dtype="boolean")}))
    ['abc', 'abc+dirty', 'def']
    >>> computed_by(pd.DataFrame({"key": ["a"]}))
    ['unknown']
    """
    if "commit" not in runs:
        return ["unknown"] if len(runs) else []
    dirty = runs["dirty"] if "dirty" in runs else [None] * len(runs)
    return sorted({code_label(c, d) for c, d in zip(runs["commit"], dirty)})
