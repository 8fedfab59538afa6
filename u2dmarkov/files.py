"""Writing result files safely: atomic, unique temporary names, readable by all.

Every file the toolkit writes (CSV, PNG, JSON, checkpoints) goes through here: the bytes
are written to a temporary file with a *unique* name in the destination folder, then
renamed over the destination (:func:`os.replace`, atomic on POSIX).  Two processes
writing the same path therefore each leave a whole file (the last rename wins), and an
interrupted write leaves at most a ``<name>.*.tmp`` file that :func:`clean_stale_temps`
removes on the next run.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["TEMP_SUFFIX", "atomic_write_bytes", "atomic_write_text", "atomic_writer",
           "save_csv"]

#: Suffix of every temporary file written here (``<name>.<random>.tmp``).
TEMP_SUFFIX = ".tmp"


class atomic_writer:
    """Context manager yielding a unique temporary path beside ``path``; on a clean exit
    the temporary file is made readable by all (0644) and renamed onto ``path``, on an
    exception it is removed.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_writer(d / "a.txt") as tmp:
    ...     _ = tmp.write_text("hello")
    >>> (d / "a.txt").read_text(), sorted(p.name for p in d.iterdir())
    ('hello', ['a.txt'])
    """

    def __init__(self, path, suffix=TEMP_SUFFIX):
        self.path = Path(path)
        self.suffix = suffix

    def __enter__(self) -> Path:
        fd, tmp = tempfile.mkstemp(dir=self.path.parent, prefix=self.path.name + ".",
                                   suffix=self.suffix)
        os.close(fd)
        self.tmp = Path(tmp)
        return self.tmp

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            try:
                os.chmod(self.tmp, 0o644)   # mkstemp makes it 0600; results are for reading
                os.replace(self.tmp, self.path)
            except BaseException:
                self.tmp.unlink(missing_ok=True)
                raise
        else:
            self.tmp.unlink(missing_ok=True)
        return False


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns ``path``."""
    with atomic_writer(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def atomic_write_text(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns ``path``."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def save_csv(df, path) -> Path:
    """Write a DataFrame as CSV (no index) to ``path`` atomically; returns ``path``."""
    return atomic_write_text(path, df.to_csv(index=False))
