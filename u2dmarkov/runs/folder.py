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
* ``runs.damaged.txt`` (:data:`DAMAGED`) -- only if a damaged ``runs.csv`` was repaired:
  every line set aside, as it was, after a comment line naming its line number and why.

**A folder is validated when it is opened** (:func:`prepare_folder`, under the lock), row
by row (:func:`scan_runs`).  A row is *finished* only if it is whole: every field, each
of its kind (integers, numbers or empty, an algo and a status the sweep writes), and its
key equal to the key its algo, seeds and crossed values make; for a finished learner run
(``status = ok``) also its curve file, whole (a header and one line per episode, ending
in a newline).  Repairable damage is repaired, atomically, with one line each in
:attr:`FolderState.repairs`:

* a UTF-8 byte-order mark (a spreadsheet's save) and CRLF line ends are accepted and
  removed; blank lines are dropped;
* a last line without its newline gets one if it is a whole row (the next row would have
  been glued onto it);
* a row that is not whole (cut short, a NUL line, unparsable values, a status or key that
  is not the sweep's, not UTF-8), a second row of the same key, and a finished learner row
  whose curve file is missing, cut short or unreadable, are *set aside*: moved from
  ``runs.csv`` into ``runs.damaged.txt``, so the table holds only whole rows, and their
  runs run again.  (Decision: dropped from the table rather than ignored by readers, so
  that pandas, a spreadsheet or an older reader of ``runs.csv`` never meets them;
  ``runs.damaged.txt`` keeps them, so nothing is lost in silence.)

Damage that cannot be repaired -- a first line that is not this sweep's header, a
``runs.csv`` that cannot be read -- is refused with one ``ValueError`` naming the file
and the line.  :func:`read_runs` (pandas) skips rows that are not whole, with a warning
naming the file and the lines, and changes nothing.
"""
from __future__ import annotations

import csv
import io
import json
import math
import re
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..util.provenance import PROVENANCE_FIELDS, code_label
from .spec import DETERMINISTIC_ALGOS, SWEEP_ALGOS

__all__ = ["RUNS", "SPEC_FILE", "RUNS_DIR", "CURVE", "DAMAGED", "CURVE_COLUMNS", "STATUSES",
           "table_holds", "FolderState", "RunsTable", "SweepWriteError", "prepare_folder", "scan_runs",
           "finished_keys", "write_result", "read_runs"]

RUNS, SPEC_FILE, RUNS_DIR, CURVE = "runs.csv", "spec.json", "runs", "curve.csv"
#: Where the lines set aside from a damaged ``runs.csv`` go (module docstring).
DAMAGED = "runs.damaged.txt"
#: The columns of a curve file (:func:`u2dmarkov.runs.execute.train_run`).
CURVE_COLUMNS = ("episode", "env_steps", "train_total", "greedy_total")
#: The values of the ``status`` column.
STATUSES = ("ok", "diverged")
_LOCK = ".runs.lock"
_BOM = b"\xef\xbb\xbf"
_INT = re.compile(r"^[0-9]+$")
#: The columns before the crossed ones and after them (:meth:`SweepSpec.columns`).
_LEAD = ["key", "algo", "seed", "topology_seed", "run_seed"]
_TAIL = ["episodes", "budget", "status", "total_utility"]
_TIMES = ["exploitability", "train_seconds", "seconds", "cpu_seconds"]
#: Lines of a damaged table named in one message, at most.
_SHOW = 3


class SweepWriteError(RuntimeError):
    """A file of the sweep folder could not be written (a full disk, a lost mount); the
    file is as it was (every write is a rename of a whole new file), the rows written so
    far stay and a rerun resumes."""

    def __init__(self, path, exc):
        why = exc.strerror or str(exc) if isinstance(exc, OSError) else str(exc)
        super().__init__(f"cannot write {str(path)!r}: {why}; the folder's files are whole "
                         "(the rows written so far stay), free the space and rerun to resume")
        self.path = Path(path)


def _write(path, data: bytes):
    """:func:`u2dmarkov.util.files.atomic_write_bytes`, an ``OSError`` as
    :class:`SweepWriteError` naming ``path``."""
    from ..util.files import atomic_write_bytes

    try:
        atomic_write_bytes(path, data)
    except OSError as exc:
        raise SweepWriteError(path, exc) from None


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


@dataclass(frozen=True)
class FolderState:
    """A sweep folder as :func:`prepare_folder` opened it: ``out``, the ``keys`` of its
    finished runs, and ``repairs`` (one line per repair made, empty if none)."""

    out: Path
    keys: frozenset
    repairs: tuple = ()


def prepare_folder(out, spec) -> FolderState:
    """The sweep folder ``out`` for ``spec``, created, checked and validated before any
    work (module docstring: damage repaired, or refused with a ``ValueError`` naming the
    file and the line).

    A new folder gets ``spec.json``; a folder holding another sweep (other fixed settings,
    or a ``runs.csv`` with other columns) is a ``ValueError`` naming the difference.
    """
    from ..util.files import prepare_output_dir

    out = prepare_output_dir(out, (RUNS, SPEC_FILE, _LOCK, DAMAGED))
    _check_spec_file(out, spec)
    header = spec.columns()
    with _Lock(out):
        table = scan_runs(out / RUNS, header)
        _check_curves(out, table)
        if table.aside or table.normalise:
            _repair(out, table, header)
        if (out / RUNS).is_file():
            _write_holds(out, (out / RUNS).read_bytes())
    return FolderState(out, frozenset(table.keys), tuple(table.repairs()))


def finished_keys(path, header=None) -> set:
    """The keys of the finished (whole) runs in a ``runs.csv`` (empty if there is none),
    without repairing anything (:func:`scan_runs`); with ``header``, a ``ValueError`` if
    the file's columns differ from it."""
    return set(scan_runs(path, header).keys)


@dataclass
class RunsTable:
    """What :func:`scan_runs` found in a ``runs.csv``: ``header`` (None: no file, or an
    empty one), the whole ``rows`` ``[(line number, line text, fields)]``, the lines set
    aside ``[(line number, raw bytes, why)]``, and whether the text needs rewriting even
    so (``normalise``: a byte-order mark, CRLF, blank lines, a missing last newline, with
    ``notes`` saying which)."""

    path: Path
    header: list | None = None
    rows: list = field(default_factory=list)
    aside: list = field(default_factory=list)
    normalise: bool = False
    notes: list = field(default_factory=list)

    @property
    def keys(self) -> list:
        return [f[0] for _, _, f in self.rows]

    def repairs(self) -> list:
        """One line per kind of repair (the set-aside lines named, a few at most)."""
        out = [f"{str(self.path)!r}: {n}" for n in self.notes]
        if self.aside:
            shown = "; ".join(f"line {n}: {why}" for n, _, why in self.aside[:_SHOW])
            more = (f"; and {len(self.aside) - _SHOW} more" if len(self.aside) > _SHOW
                    else "")
            out.append(f"{str(self.path)!r}: {len(self.aside)} row(s) set aside in "
                       f"{DAMAGED!r} and their runs run again ({shown}{more})")
        return out


def scan_runs(path, header=None) -> RunsTable:
    """Read and validate a ``runs.csv`` row by row, changing nothing (module docstring).

    Raises ``ValueError`` naming the file and the line if it cannot be read, its first
    line is not a sweep's header, or (``header`` given) its columns are not ``header``.
    """
    path = Path(path)
    table = RunsTable(path)
    try:
        data = path.read_bytes() if path.is_file() else b""
    except OSError as exc:
        raise ValueError(f"cannot read {str(path)!r}: {exc.strerror}") from None
    if data.startswith(_BOM):
        data = data[len(_BOM):]
        table.normalise = True
        table.notes.append("a UTF-8 byte-order mark (as a spreadsheet saves it) removed")
    if not data:
        return table
    lines = data.split(b"\n")
    if lines[-1] == b"":
        lines.pop()
    else:                                   # the last line lacks its newline
        table.normalise = True
    if any(line.endswith(b"\r") for line in lines):
        lines = [line[:-1] if line.endswith(b"\r") else line for line in lines]
        table.normalise = True
        table.notes.append("CRLF line ends made LF")
    table.header = _header(path, lines[0], header, len(lines) == 1 and not
                           data.endswith(b"\n"))
    if table.header is None:                # a header cut short, and nothing else
        table.normalise = True
        return table
    _scan_rows(table, lines[1:])
    if table.normalise and not data.endswith(b"\n") and table.rows and \
            table.rows[-1][0] == len(lines):
        table.notes.append(f"line {len(lines)}: the last row's missing newline added")
    return table


def _header(path, line, want, alone):
    """The header's fields; ``ValueError`` naming the file and line 1 if it is not a
    sweep's (or not ``want``).  None for a prefix of ``want`` that is the whole file (a
    header cut short: no row was lost)."""
    try:
        text = line.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{str(path)!r} line 1 is not UTF-8 text (byte "
                         f"{line[exc.start]:#04x} at column {exc.start + 1}): not a sweep's "
                         "runs.csv; use another --out") from None
    fields = next(csv.reader([text]), [])
    if want is not None and fields != list(want):
        if alone and _csv_line(want).startswith(text) and text:
            return None
        if fields[:1] == ["key"] and "status" in fields:
            extra = [c for c in fields if c not in want]
            missing = [c for c in want if c not in fields]
            if missing == list(PROVENANCE_FIELDS) and not extra:
                raise ValueError(f"{str(path)!r} line 1: a table written before rows "
                                 "recorded what computed them (no columns "
                                 f"{', '.join(PROVENANCE_FIELDS)}); its rows cannot be "
                                 "resumed into; use another --out")
            raise ValueError(f"{str(path)!r} line 1: other columns than this spec writes "
                             f"(extra {extra}, missing {missing}, or another order); use "
                             "another --out")
    if fields[:len(_LEAD)] != _LEAD or not set(_TAIL + _TIMES) <= set(fields):
        raise ValueError(f"{str(path)!r} line 1 is not the header of a sweep's runs.csv "
                         f"(it starts {text[:40]!r}); use another --out")
    return fields


def _scan_rows(table, lines):
    """Sort the lines after the header into whole rows and lines set aside."""
    seen = {}
    for number, raw in enumerate(lines, start=2):
        if not raw.strip():
            table.normalise = True
            if "blank lines dropped" not in table.notes:
                table.notes.append("blank lines dropped")
            continue
        why, text, fields = _row(raw, table.header)
        if why is None and fields[0] in seen:
            why = f"a second row of run {fields[0]} (line {seen[fields[0]]} has it)"
        if why is not None:
            table.aside.append((number, raw, why))
            continue
        seen[fields[0]] = number
        table.rows.append((number, text, fields))


def _row(raw, header):
    """``(why not whole or None, text, fields)`` of one line of ``runs.csv``."""
    if b"\0" in raw:
        return "a NUL byte in the row", None, None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        return "not UTF-8 text", None, None
    try:
        fields = next(csv.reader([text]))
    except csv.Error as exc:
        return f"not CSV ({exc})", None, None
    if len(fields) != len(header):
        return f"incomplete row: {len(fields)} of {len(header)} fields", None, None
    return _row_problem(dict(zip(header, fields)), header), text, fields


def _row_problem(row, header):
    """Why a row of the right length is not a whole row the sweep wrote, or None."""
    algo, seed, status = row["algo"], row["seed"], row["status"]
    if algo not in SWEEP_ALGOS:
        return f"algo {algo!r} is not one a sweep runs"
    if status not in STATUSES:
        return f"status {status!r} is not one of {', '.join(STATUSES)}"
    seeded = algo not in DETERMINISTIC_ALGOS
    for col, want in (("seed", seeded), ("run_seed", seeded), ("topology_seed", True),
                      ("episodes", True), ("budget", True)):
        if bool(_INT.match(row[col])) != want or (not want and row[col]):
            return f"{col} {row[col]!r} is not " + ("an integer >= 0" if want else "empty")
    for col in header[header.index("status") + 1:header.index(_TIMES[-1]) + 1]:
        if row[col] and not _is_number(row[col]):
            return f"{col} {row[col]!r} is not a number"
    if status == "ok" and not row["total_utility"]:
        return "total_utility is empty in a finished run"
    crossed = header[len(_LEAD):header.index("episodes")]
    parts = [algo, f"t{row['topology_seed']}"] + ([f"s{seed}"] if seeded else [])
    key = "-".join(parts + [f"{c}={row[c]}" for c in crossed])
    if row["key"] != key:
        return f"key {row['key'][:60]!r} is not the key of its fields ({key!r})"
    return None


def _is_number(text):
    try:
        float(text)
    except ValueError:
        return False
    return True


def _curve_problem(out, key, episodes):
    """Why a finished learner run's curve file is not whole, or None."""
    path = out / RUNS_DIR / key / CURVE
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return f"its curve file {str(path)!r} is missing"
    except OSError as exc:
        return f"its curve file {str(path)!r} cannot be read ({exc.strerror})"
    want = _csv_line(CURVE_COLUMNS).encode("utf-8")
    lines = data.count(b"\n")
    if not data.startswith(want) or not data.endswith(b"\n") or lines != episodes + 1 \
            or len(data.rsplit(b"\n", 2)[-2].split(b",")) != len(CURVE_COLUMNS):
        return (f"its curve file {str(path)!r} is cut short or damaged ({lines - 1} of "
                f"{episodes} episodes)")
    return None


def _check_curves(out, table):
    """Set aside the finished learner rows whose curve file is not whole."""
    header = table.header or []
    keep = []
    for number, text, fields in table.rows:
        row = dict(zip(header, fields))
        why = None
        if row["status"] == "ok" and row["algo"] not in DETERMINISTIC_ALGOS:
            why = _curve_problem(out, row["key"], int(row["episodes"]))
        if why is None:
            keep.append((number, text, fields))
        else:
            table.aside.append((number, text.encode("utf-8"), why))
    table.rows = keep
    table.aside.sort(key=lambda a: a[0])


def _repair(out, table, header):
    """Rewrite ``runs.csv`` with the whole rows only (after appending the lines set aside
    to ``runs.damaged.txt``), each step a whole new file renamed over the old."""
    if table.aside:
        path = out / DAMAGED
        old = path.read_bytes() if path.is_file() else b""
        stamp = time.strftime("%Y-%m-%dT%H:%M:%S")
        new = b"".join(f"# {RUNS} line {n}, set aside {stamp}: {why}\n".encode("utf-8")
                       + raw + b"\n" for n, raw, why in table.aside)
        _write(path, old + new)
    lines = [_csv_line(header)] + [text + "\n" for _, text, _ in table.rows]
    _write(out / RUNS, "".join(lines).encode("utf-8"))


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
    """Append one row to ``out/runs.csv`` under the lock, as a new file renamed over the old
    (after a newline, whatever the file ends with); False (nothing written) if the key is
    already there."""
    path = out / RUNS
    with _Lock(out):
        old = path.read_bytes() if path.is_file() else b""
        if not old:
            old = _csv_line(header).encode("utf-8")
        elif not old.endswith(b"\n"):
            old += b"\n"
        if b"\n" + row["key"].encode("utf-8") + b"," in old:
            return False            # (the folder was validated when opened: rows whole)
        line = _csv_line([_cell(row.get(c)) for c in header]).encode("utf-8")
        _write(path, old + line)
        _write_holds(out, old + line)
    return True


def table_holds(data: bytes) -> dict:
    """What a ``runs.csv`` (its bytes, whole rows) holds, for ``spec.json``'s ``holds``:
    ``runs``, the rows ``by_algo`` and ``by_status``, and the ``commits`` that computed
    them (``<commit>+dirty`` for a tree with changes; ``unknown`` where a row does not
    say).  More than one commit: the table mixes code versions."""
    rows = list(csv.DictReader(io.StringIO(data.decode("utf-8"))))
    by_algo, by_status, commits = {}, {}, set()
    for r in rows:
        by_algo[r["algo"]] = by_algo.get(r["algo"], 0) + 1
        by_status[r["status"]] = by_status.get(r["status"], 0) + 1
        commits.add(code_label(r.get("commit"), r.get("dirty")))
    return {"runs": len(rows), "by_algo": dict(sorted(by_algo.items())),
            "by_status": dict(sorted(by_status.items())), "commits": sorted(commits)}


def _write_holds(out, data: bytes):
    """Rewrite ``spec.json`` with ``holds`` (:func:`table_holds`) for the table ``data``
    (under the folder's lock)."""
    path = out / SPEC_FILE
    doc = json.loads(path.read_bytes().decode("utf-8"))
    doc["holds"] = table_holds(data)
    _write(path, json.dumps(doc, indent=1).encode("utf-8"))


def _write_curve(out, key, curve):
    folder = out / RUNS_DIR / key
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SweepWriteError(folder, exc) from None
    cols = list(curve)
    lines = [_csv_line(cols)] + [_csv_line([_cell(float(v)) if c.endswith("total")
                                            else str(v) for c, v in zip(cols, vals)])
                                 for vals in zip(*(curve[c] for c in cols))]
    _write(folder / CURVE, "".join(lines).encode("utf-8"))


def _check_spec_file(out, spec):
    """Write ``spec.json`` for a new folder; refuse a spec whose fixed part differs."""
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

    _write(path, json.dumps({"format": "u2dmarkov.sweep", "fixed": want,
                             "spec": spec.to_dict(), "u2dmarkov": __version__,
                             "holds": table_holds(b"")},
                            indent=1).encode("utf-8"))


def read_runs(out):
    """``out/runs.csv`` as a pandas DataFrame: empty cells NaN, ``seed`` and ``run_seed``
    nullable integers (``Int64``: empty for the deterministic algos).

    Only whole rows (:func:`scan_runs`): the others are skipped with a ``UserWarning``
    naming the file and their lines; nothing is changed (the next sweep into the folder
    repairs it)."""
    import warnings

    import pandas as pd

    path = Path(out) / RUNS
    if not path.is_file():
        raise FileNotFoundError(f"no {RUNS} in {str(out)!r}")
    table = scan_runs(path)
    if table.header is None:
        raise ValueError(f"{str(path)!r} holds no table (empty, or a header cut short)")
    if table.aside:
        warnings.warn(f"{str(path)!r}: {len(table.aside)} row(s) that are not whole were "
                      "skipped (" + "; ".join(f"line {n}: {why}" for n, _, why
                                             in table.aside[:_SHOW]) + ")", stacklevel=2)
    text = "".join([_csv_line(table.header)] + [t + "\n" for _, t, _ in table.rows])
    return pd.read_csv(io.StringIO(text), dtype={"key": str, "algo": str, "status": str,
                                                 "seed": "Int64", "run_seed": "Int64"})
