"""The sweep folder: the ``runs.csv`` table, its lock, the curves, ``spec.json`` and resuming.

Outputs in the sweep folder ``DIR`` (``docs/data.md`` lists the columns):

* ``runs.csv`` (:data:`RUNS`) -- one row per finished run, appended as each run ends.
  Only the process that runs :func:`u2dmarkov.runs.execute.run_sweep` writes it, under an
  exclusive lock (``.runs.lock``), as a whole new file renamed over the old one
  (:mod:`u2dmarkov.util.files`): a reader, a crash or a ``kill -9`` never sees a partial
  row, and two sweeps into one folder at once lose no row and duplicate none (they may
  both do the same run; the first row stays).
* ``runs/<key>/curve.csv`` (:data:`RUNS_DIR`, :data:`CURVE`) -- for the learners, the
  training curve and the greedy evaluations (``eval_every``), written before the run's row.
* ``spec.json`` (:data:`SPEC_FILE`) -- what makes the rows comparable
  (:meth:`u2dmarkov.runs.spec.SweepSpec.fixed`: the fixed settings -- params, episodes,
  max_cycles, learner settings, exploitability, eval_every, the names of the crossed
  keys).  A rerun into the folder skips the runs whose key is in ``runs.csv``
  (:func:`finished_keys`), so a sweep survives interruption and can grow (more seeds,
  algos, topologies or crossed values); a spec whose fixed settings differ is refused,
  naming them (use another folder).
"""
from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

__all__ = ["RUNS", "SPEC_FILE", "RUNS_DIR", "CURVE", "prepare_folder", "finished_keys",
           "write_result", "read_runs"]

RUNS, SPEC_FILE, RUNS_DIR, CURVE = "runs.csv", "spec.json", "runs", "curve.csv"
_LOCK = ".runs.lock"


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


def prepare_folder(out, spec) -> tuple[Path, set]:
    """The sweep folder ``out`` for ``spec``, created and checked before any work:
    ``(folder, keys of the runs already in its runs.csv)``.

    A new folder gets ``spec.json``; a folder holding another sweep (other fixed settings,
    or a ``runs.csv`` with other columns) is a ``ValueError`` naming the difference.
    """
    from ..util.files import prepare_output_dir

    out = prepare_output_dir(out, (RUNS, SPEC_FILE, _LOCK))
    _check_spec_file(out, spec)
    return out, finished_keys(out / RUNS, spec.columns())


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


def write_result(out, header, result) -> bool:
    """Write one finished run (:func:`u2dmarkov.runs.execute.run_task`'s result) into the
    folder: its curve if it has one, then its row; False (no row written) if its key is
    already in ``runs.csv``."""
    if result["curve"] is not None:
        _write_curve(out, result["key"], result["curve"])
    return _append_row(out, header, result["row"])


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


def read_runs(out):
    """``out/runs.csv`` as a pandas DataFrame: empty cells NaN, ``seed`` and ``run_seed``
    nullable integers (``Int64``: empty for the deterministic algos)."""
    import pandas as pd

    return pd.read_csv(Path(out) / RUNS, dtype={"key": str, "algo": str, "status": str,
                                                 "seed": "Int64", "run_seed": "Int64"})
