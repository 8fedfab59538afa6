"""Writing result files safely: output folders checked first, atomic writes under unique
temporary names, stale temporaries cleaned, compact tables.

Every file the toolkit writes (CSV, PNG, JSON, checkpoints) goes through
:class:`atomic_writer`: the bytes go to a temporary file with a *unique* name in the
destination folder, ``<name>.<pid>.<random>.tmp``, which is then renamed over the
destination (:func:`os.replace`, atomic on POSIX).  Two processes writing the same path
therefore each leave a whole file (the last rename wins); an exception or Ctrl-C removes the
temporary file, and a process killed outright (SIGKILL, power loss) leaves at most one
``*.tmp`` file per write in flight, which :func:`clean_stale_temps` removes -- every command
calls it through :func:`prepare_output_dir` before writing into a folder.  A temporary file
is *stale* when the process named by its ``<pid>`` no longer runs (so a concurrent writer's
file in progress is never touched).

Tables: :func:`save_table` writes ``.csv`` at full precision (``repr`` round trip) or
``.csv.gz`` -- gzip, floats at :data:`TABLE_DIGITS` significant digits, a fixed gzip
timestamp so equal tables give equal bytes -- which ``pandas.read_csv`` reads directly.
:func:`load_table` reads a table back exactly (the caches of the analyses): every float
cell through Python's correctly rounded ``float``, not the pandas C parser, and the
integer columns with gaps (``Int64``) as integers again, so that a table written, read
and written again gives the same bytes (docs/decisions.md D42).
"""
from __future__ import annotations

import gzip
import io
import math
import os
import re
import tempfile
from pathlib import Path

__all__ = ["TEMP_SUFFIX", "TABLE_DIGITS", "atomic_writer", "atomic_write_bytes",
           "atomic_write_text", "save_csv", "save_table", "load_table", "parse_table",
           "clean_stale_temps",
           "prepare_output_dir", "check_output_files"]

#: Suffix of every temporary file written here (``<name>.<pid>.<random>.tmp``).
TEMP_SUFFIX = ".tmp"
#: Significant digits of the floats in a ``.csv.gz`` table: 1e-10 relative, far below every
#: effect reported (the mode-probability integral itself is held to ~1e-9) and half the
#: size of the 17 digits of a full-precision CSV before compression.
TABLE_DIGITS = 10
#: Floats of magnitude below this are written as 0 in a ``.csv.gz`` table: below the
#: absolute resolution of a float64 near 1 (its spacing there is 2.2e-16), such values of a
#: probability or an error computed from ones near 1 are rounding residue (e.g. a failure
#: probability of 1.5e-17 beside a U2D probability of 1), and their ten digits each made the
#: Fig. 9 tables a third larger.
TABLE_ABS_FLOOR = 1e-15
_TEMP_RE = re.compile(r"^(?P<name>.+)\.(?P<pid>\d+)\.(?P<rand>[A-Za-z0-9_]+)" +
                      re.escape(TEMP_SUFFIX) + "$")


class atomic_writer:
    """Context manager yielding a unique temporary path beside ``path``; on a clean exit
    the temporary file is made readable by all (0644) and renamed onto ``path``, on an
    exception (Ctrl-C included) it is removed.

    ``durable=True`` also flushes the file and the folder to disk (checkpoints).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_writer(d / "a.txt") as tmp:
    ...     _ = tmp.write_text("hello")
    >>> (d / "a.txt").read_text(), sorted(p.name for p in d.iterdir())
    ('hello', ['a.txt'])
    """

    def __init__(self, path, durable=False):
        self.path = Path(path)
        self.durable = bool(durable)

    def __enter__(self) -> Path:
        fd, tmp = tempfile.mkstemp(dir=self.path.parent,
                                   prefix=f"{self.path.name}.{os.getpid()}.",
                                   suffix=TEMP_SUFFIX)
        os.close(fd)
        self.tmp = Path(tmp)
        return self.tmp

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            try:
                if self.durable:
                    _fsync(self.tmp, os.O_RDONLY)
                os.chmod(self.tmp, 0o644)   # mkstemp makes it 0600; results are for reading
                os.replace(self.tmp, self.path)
            except BaseException:
                self.tmp.unlink(missing_ok=True)
                raise
            if self.durable:
                try:                        # make the rename durable (best effort)
                    _fsync(self.path.parent, os.O_RDONLY)
                except OSError:
                    pass
        else:
            self.tmp.unlink(missing_ok=True)
            if isinstance(exc, OSError) and exc.filename is None:
                exc.filename = os.fspath(self.path)     # a full disk names the file
        return False


def _fsync(path, flags):
    fd = os.open(path, flags)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns ``path``."""
    with atomic_writer(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def atomic_write_text(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns ``path``."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def save_csv(df, path) -> Path:
    """Write a DataFrame as CSV (no index, full precision) to ``path`` atomically."""
    return atomic_write_text(path, df.to_csv(index=False))


def save_table(df, path) -> Path:
    """Write a DataFrame to ``path`` atomically, in the format its name asks for.

    ``*.csv.gz``: gzip-compressed CSV with floats at :data:`TABLE_DIGITS` significant
    digits, those below :data:`TABLE_ABS_FLOOR` in magnitude as 0, and gzip timestamp 0 (the same table gives the same bytes); ``*.csv``: plain CSV
    at full precision.  ``pandas.read_csv`` reads both.

    Examples
    --------
    >>> import tempfile, pathlib, pandas as pd
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> df = pd.DataFrame({"x": [1 / 3, 2.0], "n": [1, 2]})
    >>> _ = save_table(df, d / "t.csv.gz")
    >>> pd.read_csv(d / "t.csv.gz").x.tolist()
    [0.3333333333, 2.0]
    >>> _ = save_table(pd.DataFrame({"p": [1.5e-17, -3e-16, 2e-15]}), d / "u.csv.gz")
    >>> pd.read_csv(d / "u.csv.gz").p.tolist()
    [0.0, 0.0, 2e-15]
    """
    path = Path(path)
    name = path.name.lower()
    if name.endswith(".csv.gz"):
        floats = df.select_dtypes("floating").columns
        if len(floats):
            df = df.copy()
            df[floats] = df[floats].mask(df[floats].abs() < TABLE_ABS_FLOOR, 0.0)
        text = df.to_csv(index=False, float_format=f"%.{TABLE_DIGITS}g")
        return atomic_write_bytes(path, gzip.compress(text.encode("utf-8"), mtime=0))
    if name.endswith(".csv"):
        return save_csv(df, path)
    raise ValueError(f"table path must end in .csv or .csv.gz, got {str(path)!r}")


_INT_TEXT = re.compile(r"[+-]?[0-9]+")


def parse_table(text):
    """The DataFrame of a CSV table ``text`` as :func:`save_table` writes it, the numbers
    exactly as written (:func:`load_table`)."""
    import numpy as np
    import pandas as pd

    df = pd.read_csv(io.StringIO(text))
    floats = [c for c in df.columns if df[c].dtype.kind == "f"]
    if not floats:
        return df
    cells = pd.read_csv(io.StringIO(text), usecols=floats, dtype=str, keep_default_na=False)
    for c in floats:
        gap = df[c].isna().to_numpy()
        given = [t for t, g in zip(cells[c], gap) if not g]
        if given and all(_INT_TEXT.fullmatch(t) for t in given):
            df[c] = pd.array([None if g else int(t) for t, g in zip(cells[c], gap)],
                             dtype="Int64")
        else:
            df[c] = np.array([math.nan if g else float(t) for t, g in zip(cells[c], gap)],
                             dtype=float)
    return df


def load_table(path):
    """A table written by :func:`save_table` (``.csv`` or ``.csv.gz``) as a DataFrame
    holding exactly the numbers written: every float cell parsed by Python's ``float``
    (correctly rounded; the default converter of the pandas C parser is not in every pandas
    version, so a cache read back could move by an ulp), and a column of integers with
    empty cells (written from an ``Int64`` column) as ``Int64`` again, not as floats (which
    a table saved again would write as ``1.0``).  Other columns as ``pandas.read_csv``
    types them.

    Examples
    --------
    >>> import tempfile, pathlib, pandas as pd
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> df = pd.DataFrame({"x": [0.1 + 0.2, 1e-300], "seed": pd.array([3, None], "Int64")})
    >>> _ = save_table(df, d / "t.csv")
    >>> back = load_table(d / "t.csv")
    >>> back.x.tolist() == df.x.tolist(), str(back.seed.dtype)
    (True, 'Int64')
    >>> (d / "t.csv").read_text() == back.to_csv(index=False)
    True
    """
    path = Path(path)
    data = path.read_bytes()
    if path.name.lower().endswith(".gz"):
        data = gzip.decompress(data)
    return parse_table(data.decode("utf-8"))


def _alive(pid):
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, OSError):
        return True                         # exists (another user's) or cannot tell: keep
    return True


def clean_stale_temps(folder) -> list:
    """Remove the temporary files of :class:`atomic_writer` in ``folder`` whose writing
    process no longer runs (killed mid-write); returns the removed paths.

    A file whose process still runs (a concurrent writer) is left alone; so is any file
    not named ``<name>.<pid>.<random>.tmp``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "map.png.999999999.abc_x1yz.tmp").write_bytes(b"half a PNG")  # no such pid
    >>> [p.name for p in clean_stale_temps(d)], list(d.iterdir())
    (['map.png.999999999.abc_x1yz.tmp'], [])
    """
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        m = _TEMP_RE.match(entry.name)
        if m is None or not entry.is_file(follow_symlinks=False):
            continue
        if _alive(int(m["pid"])):
            continue
        try:
            os.unlink(entry.path)
        except FileNotFoundError:
            continue                        # another cleaner was first
        removed.append(Path(entry.path))
    return removed


def prepare_output_dir(path, names=()) -> Path:
    """Check an output folder *before* any work, create it, clean its stale temporaries.

    Raises ``ValueError`` naming the path if it is a file, lies under a file, cannot be
    created, or cannot be written (checked by creating and removing a temporary file there,
    which also works where permission bits say nothing, e.g. for root), or if one of
    ``names`` (the files the command will write there) exists and is not a regular file.

    Returns the folder as a :class:`~pathlib.Path`.
    """
    d = Path(path)
    if d.exists() and not d.is_dir():
        raise ValueError(f"{str(d)!r} is a file, not a folder")
    try:
        d.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise ValueError(f"{str(d)!r} cannot be created: a part of it is a file") from None
    except OSError as exc:
        raise ValueError(f"{str(d)!r} cannot be created ({exc.strerror})") from None
    try:
        with atomic_writer(d / ".u2dmarkov-write-check"):
            raise _Probe
    except _Probe:
        pass
    except OSError as exc:
        raise ValueError(f"{str(d)!r} is not writable ({exc.strerror})") from None
    clean_stale_temps(d)
    check_output_files(d, names)
    return d


class _Probe(Exception):
    """Abandons the probe write of :func:`prepare_output_dir` (its temp file is removed)."""


def check_output_files(folder, names):
    """``ValueError`` if a file to be written, ``folder / name``, exists and is not a
    regular file (a folder of that name would make the final rename fail after the work)."""
    for name in names:
        p = Path(folder) / name
        if p.exists() and not p.is_file():
            raise ValueError(f"{str(p)!r} exists and is not a regular file; remove it or "
                             "choose another output folder")
