"""What the sweep-based learning analyses (Figs. 6 and 7) share: where a figure's sweep
folder lives, running or resuming it, and reading its rows.

A figure's sweep folder is ``<out_dir>/runs/<name>`` (``figures/runs/fig6`` for the full
run, ``figures/quick/runs/fig6`` in quick mode): the same code runs both, only the spec
differs.  :func:`run` resumes a folder (:func:`u2dmarkov.runs.execute.run_sweep`), so a long
run can span sessions; :func:`read` gives its finished rows (``FileNotFoundError`` if it has
none).  Reading curves, summaries and the paired statistics are the library's
(:mod:`u2dmarkov.results`: :func:`~u2dmarkov.results.read.read_curves`,
:func:`~u2dmarkov.results.summary.summarize`, :func:`~u2dmarkov.results.summary.paired`,
:func:`~u2dmarkov.results.stats.judge`), one home for the figures and ``u2dmarkov
compare``.
"""
from __future__ import annotations

import concurrent.futures as cf
from pathlib import Path

from u2dmarkov.results.read import read_sweep
from u2dmarkov.runs import execute
from u2dmarkov.runs.folder import RUNS

from .common import note_tables, out_dir_or_default

__all__ = ["SPECS_DIR", "runs_dir", "run", "read"]

#: The committed sweep specs of the figures.
SPECS_DIR = Path(__file__).resolve().parent / "specs"


def runs_dir(out_dir, name) -> Path:
    """``<out_dir>/runs/<name>`` (``out_dir`` default ``figures``)."""
    return out_dir_or_default(out_dir) / "runs" / name


def run(spec, folder, workers=1, progress=False):
    """Run or resume ``spec`` into ``folder`` on ``workers`` local processes (1: here)."""
    if workers > 1:
        with cf.ProcessPoolExecutor(workers) as ex:
            return execute.run_sweep(spec, folder, ex, progress=progress)
    return execute.run_sweep(spec, folder, progress=progress)


def read(folder):
    """The finished rows of a sweep folder (status ``ok``,
    :func:`u2dmarkov.results.read.read_sweep`); ``FileNotFoundError`` if the folder has no
    ``runs.csv``.  The code versions of the rows go into the verdicts' ``run["tables"]``
    (:func:`analysis.common.note_tables`): a report of rows from mixed commits says so."""
    path = Path(folder) / RUNS
    if not path.is_file():
        raise FileNotFoundError(f"no sweep rows in {str(folder)!r} ({RUNS} missing)")
    rows = read_sweep(folder, status="ok")
    note_tables(rows)                       # the report says which code computed them
    return rows
