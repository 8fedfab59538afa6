"""``python3 -m analysis --verify``: are the committed results what this code computes?

::

    python3 -m analysis --verify [--sample N|cheap] [--seed S] [--figures DIR] [--out DIR]

Reruns a seeded sample of the results stored in ``DIR`` (default ``./figures``) and
compares them exactly (docs/decisions.md D42):

* **Sweep folders** ``DIR/runs/<name>/`` (``runs.csv``, ``spec.json``, curves): ``N`` rows
  per algo (default :data:`DEFAULT_SAMPLE`), each rebuilt as a one-run spec from the
  folder's fixed settings and the row's identity (:func:`one_run_spec`) and run through
  the library's sweep (:func:`u2dmarkov.runs.execute.run_sweep`) into a temporary folder.
  Every column of the row is compared but the times (:data:`TIME_COLUMNS`) and the
  provenance (:data:`u2dmarkov.util.provenance.PROVENANCE_FIELDS`), and the run's
  ``curve.csv`` as a whole.  The provenance columns, where the rows have them, are
  reported: rows of different code (version, commit, dirty flag, source hash) in one
  folder are an item of their own, ``MIXED``.
* **Cached learning runs** ``DIR/fig8_runs[_quick]/``, ``DIR/prop34_runs[_quick]/``: ``N``
  files per setting, each recomputed by its analysis (``rerun_cached``); a file that is
  not a run of the current analysis is ``STALE``.
* **Summaries of the stored runs** (``fig6_utility[_quick].csv``,
  ``fig7_learning[_quick].csv``): recomputed from a copy of ``DIR/runs``, no training,
  and the analysis's verdicts against ``DIR/report.json`` (claims, verdicts, numbers).
* **Non-learning tables** (every analysis of :mod:`analysis.registry` that is not a learning
  one and has verdicts in ``DIR/report.json``): the analysis is rerun whole, in the mode
  and with the seed that the report says produced it, into a temporary folder, and every
  table it writes is compared with the stored one, every row, and its verdicts with those
  of ``DIR/report.json``.

Exactly means: two cells are equal if their text is, or if both parse as the same float
(or are both empty/NaN): the tables are compared as written, so a ``.csv.gz`` table (10
significant digits) is compared at the digits it stores, a ``.csv`` at full precision.

``--sample cheap`` (the CI sample, :data:`CHEAP`): per sweep folder and algo the row
with the least recorded CPU time if that is at most :data:`CHEAP_ROW_SECONDS` (an algo
or folder without one is a note, not rerun), only the quick learning caches, the
summaries, and one non-learning analysis (the first of :data:`CHEAP_ANALYSES` the folder
holds).

Output: one line per item on stdout (``where  key  status  [column: committed A, rerun
B]  [detail]  (seconds)``), then a summary; exit status 0 if every item is equal, 1 if
any is not, 2 for bad arguments or a folder with nothing to check.  ``--out DIR`` also writes
:data:`REPORT_FILE` there.
"""
from __future__ import annotations

import csv
import gzip
import hashlib
import importlib
import io
import json
import math
import os
import shutil
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

__all__ = ["DEFAULT_SAMPLE", "CHEAP", "CHEAP_ROW_SECONDS", "TIME_COLUMNS", "FAILED",
           "CHEAP_ANALYSES", "REPORT_FILE", "parse_sample",
           "Item", "read_table", "same_cell", "first_difference", "sample_rows",
           "one_run_spec", "plan", "verify", "main"]

#: Rows per algo per sweep folder (and cached runs per setting) by default.
DEFAULT_SAMPLE = 1
#: The ``--sample`` of the CI check: the cheapest rows (module docstring).
CHEAP = "cheap"
#: ``--sample cheap`` reruns a row only if its recorded CPU time is at most this [s]: every
#: fixed policy and the cheapest learners (PG, IQL, small DQNs), not the references or
#: the deep networks (tens of seconds each; the default sample reruns them).
CHEAP_ROW_SECONDS = 2.0
#: Columns that differ between two runs of the same spec: wall and CPU times (the sweep's
#: own list; with the provenance they are its CONTEXT_COLUMNS).
from u2dmarkov.runs.spec import TIME_COLUMNS  # noqa: E402
#: Statuses that make ``--verify`` fail (``equal`` and ``note`` do not).
FAILED = ("DIFFERS", "MISSING", "STALE", "MIXED", "CANNOT RERUN")
#: The non-learning analyses ``--sample cheap`` checks: the first of these the folder holds.
CHEAP_ANALYSES = ("switching_map", "prop1_error", "fig9_maps", "prop12_line")
#: The JSON report written into ``--out``.
REPORT_FILE = "verify.json"
#: Provenance fields that name the code (the others name the machine).
CODE_FIELDS = ("u2dmarkov", "commit", "dirty", "code_sha")
#: Learning caches: folder name -> (analysis module, quick).
CACHES = {"fig8_runs": ("analysis.fig8_trajectory", False),
          "fig8_runs_quick": ("analysis.fig8_trajectory", True),
          "prop34_runs": ("analysis.prop34_trajectories", False),
          "prop34_runs_quick": ("analysis.prop34_trajectories", True)}
#: Summaries of the stored sweep rows: table stem -> analysis module.
SUMMARIES = {"fig6_utility": "analysis.fig6_utility", "fig7_learning": "analysis.fig7_learning"}


# --------------------------------------------------------------------------- items
@dataclass
class Item:
    """One checked item: ``where`` (a folder or table of ``DIR``), ``key`` (a row, a file,
    ``all rows``), ``status`` (``equal``, ``note`` or one of :data:`FAILED`), the first
    differing ``column`` with its ``committed`` and ``rerun`` text, a ``detail``, and the
    ``seconds`` its rerun took (None for a note or the second item of one rerun)."""

    where: str
    key: str
    status: str
    column: str = ""
    committed: str = ""
    rerun: str = ""
    detail: str = ""
    seconds: float | None = None

    @property
    def failed(self) -> bool:
        return self.status in FAILED

    def line(self) -> str:
        """The item's output line.

        Examples
        --------
        >>> Item("runs/fig6", "dqn-t0-s0", "DIFFERS", "total_utility", "1.5", "1.25").line()
        'runs/fig6  dqn-t0-s0  DIFFERS  total_utility: committed 1.5, rerun 1.25'
        >>> Item("runs/fig6", "hover-t0", "equal", seconds=0.25).line()
        'runs/fig6  hover-t0  equal  (0.2 s)'
        """
        parts = [self.where, self.key, self.status]
        if self.column:
            parts.append(f"{self.column}: committed {self.committed or '(empty)'}, rerun "
                         f"{self.rerun or '(empty)'}")
        if self.detail:
            parts.append(self.detail)
        if self.seconds is not None:
            parts.append(f"({self.seconds:.1f} s)")
        return "  ".join(parts)


# --------------------------------------------------------------------------- tables
def read_table(path) -> tuple[list, list]:
    """``(header, rows)`` of a CSV or gzip CSV table as text (``ValueError`` naming the
    file and the line of a row whose number of fields is not the header's)."""
    path = Path(path)
    data = path.read_bytes()
    if path.name.endswith(".gz"):
        data = gzip.decompress(data)
    rows = list(csv.reader(io.StringIO(data.decode("utf-8"), newline="")))
    if not rows:
        return [], []
    header, body = rows[0], rows[1:]
    for i, r in enumerate(body, start=2):
        if len(r) != len(header):
            raise ValueError(f"{str(path)!r} line {i}: {len(r)} fields, the header has "
                             f"{len(header)}")
    return header, body


def _number(text):
    if text.strip() == "":
        return math.nan
    return float(text)


def same_cell(a: str, b: str) -> bool:
    """Whether two table cells hold the same value: the same text, or the same float
    (``1.0`` and ``1``, empty and ``nan``).

    Examples
    --------
    >>> same_cell("0.1", "0.10"), same_cell("", "nan"), same_cell("0.1", "0.1000000001")
    (True, True, False)
    >>> same_cell("paper", "power"), same_cell("True", "True")
    (False, True)
    """
    if a == b:
        return True
    try:
        x, y = _number(a), _number(b)
    except ValueError:
        return False
    return x == y or (math.isnan(x) and math.isnan(y))


def first_difference(committed, rerun, ignore=(), label=None):
    """The first difference between two tables ``(header, rows)`` as ``(row label, column,
    committed text, rerun text)``, or None if they are equal; columns in ``ignore`` are
    skipped.  ``label(i, row dict)`` names a row (default ``row <i + 1>``).

    Examples
    --------
    >>> a = (["x", "t"], [["1", "5"], ["2", "6"]])
    >>> first_difference(a, (["x", "t"], [["1", "9"], ["2.0", "9"]]), ignore=["t"]) is None
    True
    >>> first_difference(a, (["x", "t"], [["1", "5"], ["3", "6"]]))
    ('row 2', 'x', '2', '3')
    """
    (h1, r1), (h2, r2) = committed, rerun
    c1 = [c for c in h1 if c not in ignore]
    c2 = [c for c in h2 if c not in ignore]
    if c1 != c2:
        return ("header", "columns", ",".join(c1), ",".join(c2))
    if len(r1) != len(r2):
        return ("table", "rows", str(len(r1)), str(len(r2)))
    label = label or (lambda i, row: f"row {i + 1}")
    i1 = [h1.index(c) for c in c1]
    i2 = [h2.index(c) for c in c2]
    for i, (a, b) in enumerate(zip(r1, r2)):
        for c, j1, j2 in zip(c1, i1, i2):
            if not same_cell(a[j1], b[j2]):
                return (label(i, dict(zip(h1, a))), c, a[j1], b[j2])
    return None


def _compare_files(where, key, committed_path, rerun_path, ignore=(), label=None) -> Item:
    """An :class:`Item` comparing a stored table with its recomputed one."""
    if not Path(committed_path).is_file():
        return Item(where, key, "MISSING", detail="the recomputed table is not stored")
    try:
        a = read_table(committed_path)
    except (ValueError, UnicodeDecodeError, OSError, EOFError) as exc:
        return Item(where, key, "DIFFERS", detail=f"cannot read the stored table: {exc}")
    diff = first_difference(a, read_table(rerun_path), ignore, label)
    if diff is None:
        return Item(where, key, "equal", detail=f"{len(a[1])} rows")
    at, column, x, y = diff
    return Item(where, key, "DIFFERS", column, x, y, detail=f"at {at}")


# --------------------------------------------------------------------------- sampling
def _rng(seed, *names):
    """A generator keyed by ``seed`` and names: a folder's sample does not depend on what
    else the run checks."""
    import numpy as np

    digest = hashlib.sha256(json.dumps([seed, *names]).encode("utf-8")).digest()
    return np.random.default_rng(int.from_bytes(digest[:16], "little"))


def _cpu(row):
    for c in ("cpu_seconds", "seconds"):
        try:
            x = _number(row.get(c, ""))
        except ValueError:
            continue
        if not math.isnan(x):
            return x
    return math.inf


def _topology(row):
    try:
        return int(row.get("topology_seed", ""))
    except ValueError:
        return math.inf


def sample_rows(rows, n, seed, where, group="algo") -> list:
    """The rows to rerun: ``n`` of each ``group`` value (every one if fewer), drawn
    without replacement by a generator keyed by (``seed``, ``where``, the group value),
    in file order.  ``n = "cheap"`` (:data:`CHEAP`): of each group value one row recorded
    at most :data:`CHEAP_ROW_SECONDS` of CPU, of the lowest topology seed (one env to
    build), the cheapest of those.

    Examples
    --------
    >>> rows = [{"algo": a, "cpu_seconds": t} for a, t in zip("aabbbc", "715229")]
    >>> sorted({r["algo"] for r in sample_rows(rows, 1, 0, "x")})
    ['a', 'b', 'c']
    >>> two = sample_rows(rows, 2, 0, "x")
    >>> len(two), two == sample_rows(rows, 2, 0, "x")
    (5, True)
    >>> sample_rows(rows, "cheap", 0, "x")
    [{'algo': 'a', 'cpu_seconds': '1'}, {'algo': 'b', 'cpu_seconds': '2'}]
    """
    groups = {}
    for i, r in enumerate(rows):
        groups.setdefault(r[group], []).append(i)
    chosen = []
    for value, idx in groups.items():
        if n == CHEAP:            # of the cheap rows, those of the first topology (its
            cheap = [i for i in idx if _cpu(rows[i]) <= CHEAP_ROW_SECONDS]  # env is built once)
            chosen += [min(cheap, key=lambda i: (_topology(rows[i]), _cpu(rows[i]), i))] \
                if cheap else []
        else:
            k = min(n, len(idx))
            chosen += [idx[j] for j in _rng(seed, where, value).choice(len(idx), k,
                                                                       replace=False)]
    return [rows[i] for i in sorted(chosen)]


# --------------------------------------------------------------------------- sweep rows
def _typed(text):
    """A crossed value as the spec held it: an int, a float or a string."""
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def one_run_spec(fixed, row, where="spec.json"):
    """The one-run :class:`u2dmarkov.runs.spec.SweepSpec` of a stored row: the folder's
    fixed settings (``spec.json``'s ``fixed``) and the row's algo, seed, topology seed and
    crossed values.  ``ValueError`` if it does not give back the row's key and run seed or
    the folder's fixed settings (the row cannot be rerun by this code)."""
    from u2dmarkov.runs.spec import ENV_OPTION_DEFAULTS, SPEC_VERSION, SweepSpec

    if fixed.get("version") != SPEC_VERSION:
        raise ValueError(f"{where}: version {fixed.get('version')!r}, this code writes "
                         f"{SPEC_VERSION}")
    data = {"algos": [row["algo"]], "seeds": [int(row["seed"])] if row.get("seed") else [0],
            "topology_seeds": [int(row["topology_seed"])], "episodes": fixed["episodes"],
            "max_cycles": fixed["max_cycles"], "exploitability": fixed["exploitability"],
            "params": dict(fixed["params"]),
            "cross": {k: [_typed(row[k])] for k in fixed["cross_keys"]}}
    data.update({k: fixed[k] for k in ("hidden", "lr", "eval_every")
                 if fixed.get(k) is not None})
    data.update({k: fixed[k] for k in ENV_OPTION_DEFAULTS if k in fixed})
    spec = SweepSpec.from_dict(data, f"{where}, row {row['key']}")
    got = {k: v for k, v in spec.fixed().items() if k != "uav_columns"}
    want = {k: v for k, v in fixed.items() if k != "uav_columns"}
    if got != want:
        diff = sorted(k for k in set(got) | set(want) if got.get(k) != want.get(k))
        raise ValueError(f"{where}: this code rebuilds other fixed settings ({', '.join(diff)})")
    (run,) = spec.runs()
    if run.key != row["key"]:
        raise ValueError(f"the row's identity gives the key {run.key!r}")
    if str(run.run_seed if run.run_seed is not None else "") != row.get("run_seed", ""):
        raise ValueError(f"this code gives the run seed {run.run_seed}, the row has "
                         f"{row.get('run_seed')!r}")
    return spec


def _is_time(name) -> bool:
    """A column or verdict number that is a time (differs between two runs of one code).

    Examples
    --------
    >>> [_is_time(c) for c in ("seconds", "train_seconds", "total_utility")]
    [True, True, False]
    """
    return name in TIME_COLUMNS or name.endswith("_seconds")


def _ignored(header):
    from u2dmarkov.runs.spec import CONTEXT_COLUMNS

    return [c for c in header if _is_time(c) or c in CONTEXT_COLUMNS]


def _other_machine(row):
    """Why a row of an outside learner (SB3 on PyTorch, D43) is not rerun here: computed on
    another CPU or BLAS kernel, where PyTorch may sum in another order; None to rerun it."""
    from u2dmarkov.learn.outside import OUTSIDE_ALGOS
    from u2dmarkov.util.provenance import provenance

    if row.get("algo") not in OUTSIDE_ALGOS:
        return None
    here = provenance()
    differ = [f"{k} {row.get(k)!r} (here {here[k]!r})" for k in ("cpu", "blas")
              if row.get(k) != here[k]]
    if not differ:
        return None
    return ("not rerun: PyTorch's kernels are compared only on the machine that computed "
            "the row (decisions D43); recorded " + ", ".join(differ))


def _check_row(folder, where, fixed, header, row, tmp) -> list:
    """Rerun one stored row: its row item and its curve item."""
    from threadpoolctl import threadpool_limits

    from u2dmarkov.runs.execute import run_sweep
    from u2dmarkov.runs.folder import CURVE, RUNS, RUNS_DIR

    key = row["key"]
    other = _other_machine(row)
    if other:
        return [Item(where, key, "note", detail=other)]
    try:
        spec = one_run_spec(fixed, row, f"{where}/spec.json")
    except (ValueError, TypeError, KeyError) as exc:
        return [Item(where, key, "CANNOT RERUN", detail=str(exc).splitlines()[0])]
    out = Path(tmp) / where / key
    with threadpool_limits(limits=1):  # as a sweep worker; restored after (run_task pins
        run_sweep(spec, out)           # BLAS to one thread and leaves it so)
    h2, (r2,) = read_table(out / RUNS)
    ignore = _ignored(header) + _ignored(h2)
    cols = [c for c in dict.fromkeys(header + h2) if c not in ignore]
    stored = [row.get(c, "") for c in cols]
    again = dict(zip(h2, r2))
    diff = first_difference((cols, [stored]), (cols, [[again.get(c, "") for c in cols]]))
    items = [Item(where, key, "equal") if diff is None
             else Item(where, key, "DIFFERS", *diff[1:])]
    c1, c2 = folder / RUNS_DIR / key / CURVE, out / RUNS_DIR / key / CURVE
    if c1.is_file() or c2.is_file():
        if not c2.is_file():
            items.append(Item(where, f"{key}/{CURVE}", "DIFFERS",
                              detail="stored, but the rerun writes no curve"))
        else:
            items.append(_compare_files(where, f"{key}/{CURVE}", c1, c2,
                                        label=lambda i, r: f"episode {r.get('episode', i + 1)}"))
    return items


def _provenance_item(where, header, rows) -> Item:
    """Which code computed a folder's rows (a note), or ``MIXED`` if more than one."""
    from u2dmarkov.util.provenance import PROVENANCE_FIELDS, provenance

    have = [f for f in PROVENANCE_FIELDS if f in header]
    if not have:
        return Item(where, "provenance", "note",
                    detail="no provenance columns (rows written before they were recorded)")
    code = [f for f in CODE_FIELDS if f in have]
    groups = {}
    for r in rows:
        groups.setdefault(tuple(r.get(f, "") for f in code), []).append(r)
    this = provenance().get("code_sha")

    def text(values, n):
        return ", ".join(f"{f} {v}" for f, v in zip(code, values)) + f" ({n} rows)"
    described = "; ".join(text(v, len(g)) for v, g in groups.items())
    machines = {tuple(r.get(f, "") for f in have if f not in CODE_FIELDS) for r in rows}
    detail = f"{described}; {len(machines)} platform(s); this code: code_sha {this}"
    return Item(where, "provenance", "MIXED" if len(groups) > 1 else "note", detail=detail)


def _sweep_plan(figures, sample, seed) -> list:
    """``(where, folder, fixed, header, sampled rows, items found while planning)`` of
    every sweep folder."""
    out = []
    for runs_csv in sorted((figures / "runs").glob("*/runs.csv")):
        folder = runs_csv.parent
        where = folder.relative_to(figures).as_posix()
        try:
            header, body = read_table(runs_csv)
            rows = [dict(zip(header, r)) for r in body]
            fixed = json.loads((folder / "spec.json").read_text(encoding="utf-8"))["fixed"]
        except (OSError, ValueError, KeyError, TypeError, UnicodeDecodeError) as exc:
            out.append((where, folder, None, [], [],
                        [Item(where, "runs.csv", "CANNOT RERUN", detail=str(exc))]))
            continue
        chosen = sample_rows(rows, sample, seed, where)
        notes = [_provenance_item(where, header, rows)]
        left = sorted({r["algo"] for r in rows} - {r["algo"] for r in chosen})
        if left:
            notes.append(Item(where, "not rerun", "note", detail=(
                f"{', '.join(left)}: no row recorded at <= {CHEAP_ROW_SECONDS:g} s of CPU "
                f"(--sample {CHEAP})")))
        out.append((where, folder, fixed, header, chosen, notes))
    return out


# --------------------------------------------------------------------------- caches
def _cache_plan(figures, sample, seed) -> list:
    """``(where, module, quick, sampled file names, notes)`` of every learning cache."""
    out = []
    for name, (module, quick) in CACHES.items():
        folder = figures / name
        files = sorted(p.name for p in folder.glob("*.csv")) if folder.is_dir() else []
        if not files:
            continue
        if sample == CHEAP and not quick:
            out.append((name, module, quick, [], [Item(
                name, "all files", "note", detail=f"{len(files)} full-size cached DQN runs "
                f"not rerun (--sample {CHEAP})")]))
            continue
        rows = [{"file": f, "setting": f.split("-")[0]} for f in files]
        chosen = [r["file"] for r in sample_rows(rows, 1 if sample == CHEAP else sample,
                                                 seed, name, group="setting")]
        out.append((name, module, quick, chosen, []))
    return out


def _check_cache(figures, where, module, quick, name, tmp) -> Item:
    mod = importlib.import_module(module)
    into = Path(tmp) / where
    into.mkdir(parents=True, exist_ok=True)
    path = mod.rerun_cached(name, into, quick=quick)
    if path is None:
        return Item(where, name, "STALE", detail="not a run the current analysis makes")
    return _compare_files(where, name, figures / where / name, path)


# --------------------------------------------------------------------------- tables
def _recorded_runs(figures) -> dict:
    """``{analysis: its run (mode, seed, ...)}`` from ``report.json``."""
    from analysis.common import read_report

    out = {}
    for v in read_report(figures):
        if v.analysis and v.run:
            out.setdefault(v.analysis, v.run)
    return out


def _table_plan(figures, cheap=False) -> list:
    """``(analysis, quick, seed)`` of every non-learning analysis the report names."""
    from analysis import registry

    recorded = _recorded_runs(figures)
    plan_ = [(a.name, recorded[a.name].get("mode") == "quick",
              int(recorded[a.name].get("seed") or 0))
             for a in registry.ANALYSES if not a.learning and a.name in recorded]
    if cheap:
        for name in CHEAP_ANALYSES:
            pick = [p for p in plan_ if p[0] == name]
            if pick:
                return pick
        return plan_[:1]
    return plan_


def _tables_of(folder) -> list:
    return sorted(p.name for p in Path(folder).iterdir()
                  if p.is_file() and (p.name.endswith(".csv") or p.name.endswith(".csv.gz")))


def _verdict_text(verdicts) -> list:
    """``[(claim, verdict, numbers)]`` as ``report.json`` holds them (through its JSON
    writer, so a rerun compares as the stored report reads back)."""
    from analysis.common import _json_value

    return [(v["claim"], v["verdict"], v["numbers"]) for v in json.loads(json.dumps(
        [{"claim": v.claim, "verdict": v.verdict, "numbers": v.numbers} for v in verdicts],
        default=_json_value))]


def _check_verdicts(figures, where, name, verdicts) -> Item:
    """The recomputed verdicts of analysis ``name`` against ``figures/report.json``'s:
    every claim, verdict word and number but the times (:func:`_is_time`), exactly (a
    number as ``repr``, NaN equal)."""
    from analysis.common import read_report

    stored = _verdict_text([v for v in read_report(figures) if v.analysis == name])
    again = _verdict_text(verdicts)
    if len(stored) != len(again):
        return Item(where, "report.json", "DIFFERS", "verdicts", str(len(stored)),
                    str(len(again)))
    for (c1, w1, n1), (c2, w2, n2) in zip(stored, again):
        if (c1, w1) != (c2, w2):
            return Item(where, "report.json", "DIFFERS", "verdict", f"{w1}: {c1}",
                        f"{w2}: {c2}")
        for k in dict.fromkeys([*n1, *n2]):
            if _is_time(k):
                continue
            a, b = n1.get(k, ""), n2.get(k, "")
            if not (a == b or (isinstance(a, float) and isinstance(b, float)
                               and math.isnan(a) and math.isnan(b))):
                return Item(where, "report.json", "DIFFERS", k, repr(a), repr(b),
                            detail=f"in: {c1[:60]}")
    return Item(where, "report.json", "equal", detail=f"{len(stored)} verdicts")


def _check_analysis(figures, name, quick, seed, tmp) -> list:
    from analysis import registry

    where = f"{name} ({'quick' if quick else 'full'}, seed {seed})"
    into = Path(tmp) / "tables" / name
    into.mkdir(parents=True)
    verdicts = registry.get(name).load()(out_dir=str(into), quick=quick, seed=seed)
    return ([_compare_files(where, t, figures / t, into / t) for t in _tables_of(into)]
            + [_check_verdicts(figures, where, name, verdicts)])


def _summary_plan(figures) -> list:
    """``(stem, module, quick)`` of every stored summary of the sweep rows."""
    return [(stem, module, quick) for stem, module in SUMMARIES.items()
            for quick in (False, True)
            if (figures / f"{stem}{'_quick' if quick else ''}.csv").is_file()
            and (figures / "runs").is_dir()]


def _check_summary(figures, stem, module, quick, tmp) -> list:
    """A summary of the stored sweep rows (and its analysis's verdicts) recomputed from
    them: checks the summary and the report against the rows, no training."""
    into = Path(tmp) / "summaries" / f"{stem}{'_quick' if quick else ''}"
    shutil.copytree(figures / "runs", into / "runs")
    verdicts, _ = importlib.import_module(module).from_stored(into, quick)
    table = f"{stem}{'_quick' if quick else ''}.csv"
    where = f"{table} (from runs/)"
    items = [_compare_files(where, "all rows", figures / table, into / table)]
    mode = _recorded_runs(figures).get(stem, {}).get("mode")
    if mode == ("quick" if quick else "full"):     # the report holds one mode per analysis
        items.append(_check_verdicts(figures, where, stem, verdicts))
    return items


# --------------------------------------------------------------------------- the run
@dataclass
class Plan:
    """What :func:`verify` will check (:func:`plan`)."""

    figures: Path
    sweeps: list
    caches: list
    summaries: list
    tables: list

    @property
    def empty(self) -> bool:
        return not (self.sweeps or self.caches or self.summaries or self.tables)

    def describe(self) -> str:
        rows = sum(len(s[4]) for s in self.sweeps)
        files = sum(len(c[3]) for c in self.caches)
        return (f"{rows} rows of {len(self.sweeps)} sweep folders, {files} cached runs, "
                f"{len(self.summaries)} summaries, {len(self.tables)} non-learning analyses")


def parse_sample(text):
    """``--sample``: an integer >= 1 or ``cheap`` (``ValueError`` naming what is allowed).

    Examples
    --------
    >>> parse_sample("3"), parse_sample("cheap")
    (3, 'cheap')
    """
    if text == CHEAP:
        return CHEAP
    try:
        n = int(text)
    except (TypeError, ValueError):
        n = 0
    if isinstance(text, bool) or n < 1 or str(n) != str(text).strip().lstrip("+"):
        raise ValueError(f"--sample must be an integer >= 1 (rows per algo) or {CHEAP!r} "
                         f"(the CI sample), got {text!r}")
    return n


def plan(figures, sample=DEFAULT_SAMPLE, seed=0) -> Plan:
    """What to check in the folder ``figures``: every sweep folder, learning cache,
    summary and non-learning analysis found, with the seeded samples (module docstring);
    ``sample`` an integer >= 1 or :data:`CHEAP`.  Reads only; ``ValueError`` for a folder
    that does not exist."""
    figures = Path(figures)
    if not figures.is_dir():
        raise ValueError(f"--figures {str(figures)!r}: no such folder")
    return Plan(figures, _sweep_plan(figures, sample, seed), _cache_plan(figures, sample, seed),
                _summary_plan(figures), _table_plan(figures, sample == CHEAP))


def verify(p: Plan, emit=print, debug=False) -> list:
    """Check everything in the plan ``p``; ``emit(item)`` as each is decided; returns the
    items.  A check that raises is a ``CANNOT RERUN`` item naming the error (``debug``:
    re-raised), and the others still run."""
    items = []

    def add(where, key, check, *args):
        t0 = time.perf_counter()
        try:
            new = check(*args)
        except Exception as exc:  # noqa: BLE001 -- an item of its own, the rest still run
            if debug:
                raise
            new = [Item(where, key, "CANNOT RERUN",
                        detail=f"{type(exc).__name__}: {exc}".splitlines()[0])]
        new = new if isinstance(new, list) else [new]
        if new and new[0].status != "note":
            new[0].seconds = time.perf_counter() - t0
        for it in new:
            items.append(it)
            emit(it)
    with tempfile.TemporaryDirectory(prefix="u2dmarkov-verify-") as tmp:
        for where, folder, fixed, header, rows, notes in p.sweeps:
            add(where, "", lambda n=notes: n)
            for row in sorted(rows, key=lambda r: (r.get("topology_seed", ""), r["key"])):
                add(where, row["key"], _check_row, folder, where, fixed, header, row, tmp)
        for where, module, quick, names, notes in p.caches:
            add(where, "", lambda n=notes: n)
            for name in names:
                add(where, name, _check_cache, p.figures, where, module, quick, name, tmp)
        for stem, module, quick in p.summaries:
            add(stem, "all rows", _check_summary, p.figures, stem, module, quick, tmp)
        for name, quick, seed in p.tables:
            add(name, "all tables", _check_analysis, p.figures, name, quick, seed, tmp)
    return items


def _summary_line(items, seconds, cpu) -> str:
    failed = [i for i in items if i.failed]
    checked = [i for i in items if i.status != "note"]
    by = {}
    for i in failed:
        by[i.where] = by.get(i.where, 0) + 1
    tail = ("; not equal: " + ", ".join(f"{w} {n}" for w, n in by.items())) if by else ""
    return (f"verify: {len(checked)} items checked, {len(checked) - len(failed)} equal, "
            f"{len(failed)} not equal{tail} ({seconds:.0f} s; {cpu:.0f} s CPU)")


def main(figures="figures", sample=DEFAULT_SAMPLE, seed=0, out=None, stream=None,
         debug=False) -> int:
    """The ``--verify`` command: exit status 0 (all equal), 1 (something is not) or 2
    (``ValueError`` raised for bad arguments, before any work)."""
    from u2dmarkov.util.files import atomic_write_text, prepare_output_dir
    from u2dmarkov.util.provenance import provenance

    stream = stream or sys.stdout
    sample = parse_sample(sample)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"--seed must be an integer >= 0, got {seed!r}")
    if out is not None:
        try:
            out = prepare_output_dir(out, (REPORT_FILE,))
        except ValueError as exc:
            raise ValueError(f"--out {out}: {exc}") from None
    p = plan(figures, sample, seed)
    if p.empty:
        raise ValueError(f"--figures {str(figures)!r}: nothing to verify (no runs/*/runs.csv, "
                         "learning cache, or report.json verdicts of a non-learning analysis)")
    code = provenance()
    print(f"verify {p.figures}: {p.describe()}; sample {sample}, "
          f"seed {seed}; this code: u2dmarkov {code['u2dmarkov']}, commit {code['commit']}"
          f"{' (dirty)' if code['dirty'] else ''}, code_sha {code['code_sha']}",
          file=stream, flush=True)
    t0 = time.perf_counter()
    items = verify(p, emit=lambda it: print(it.line(), file=stream, flush=True), debug=debug)
    t = os.times()                     # CPU of this process (imports included) and workers
    seconds = time.perf_counter() - t0
    cpu = t.user + t.system + t.children_user + t.children_system
    print(_summary_line(items, seconds, cpu), file=stream, flush=True)
    status = 1 if any(i.failed for i in items) else 0
    if out is not None:
        report = {"format": "u2dmarkov.verify", "figures": str(p.figures), "sample": sample,
                  "seed": seed, "code": code, "seconds": seconds,
                  "cpu_seconds": cpu, "status": status,
                  "summary": {"checked": sum(i.status != "note" for i in items),
                              "not_equal": sum(i.failed for i in items)},
                  "items": [asdict(i) for i in items]}
        atomic_write_text(out / REPORT_FILE, json.dumps(report, indent=1))
    return status
