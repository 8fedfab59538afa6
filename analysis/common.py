"""What every analysis shares: paths, the figure style, saving, verdicts, the report.

Each analysis module exposes ``main(out_dir=None, quick=False, seed=0) -> list[Verdict]``;
it writes ``<name>.png`` and the tidy table behind it (``<name>.csv``, or ``<name>.csv.gz``
for gridded outputs: :func:`u2dmarkov.util.files.save_table`) into ``out_dir`` (default
:data:`FIGURES_DIR`) and returns the verdicts of the claims it checks, which
``python3 -m analysis`` collects into ``REPORT.md`` and ``report.json``
(:func:`write_report`).  The learning analyses also expose ``from_stored(out_dir, quick)``:
the verdicts (and the figure) recomputed from the tables a run stored in ``out_dir``.
No ``plt.show()`` anywhere.
"""
from __future__ import annotations

import datetime
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")   # a batch layer: never a window
from u2dmarkov.util import files  # noqa: E402
from u2dmarkov.util.files import atomic_write_text  # noqa: F401,E402 (re-exported)
from u2dmarkov.results.plotting import (BS_STYLE, DEVICE_STYLE, PALETTE, TARGET_STYLE,  # noqa: F401
                                caption_for, figure, integer_ticks)
from u2dmarkov.results.plotting import save_figure as _save_figure
from u2dmarkov.util.progress import progress  # noqa: F401 (re-exported)

__all__ = ["FIGURES_DIR", "Verdict", "out_dir_or_default", "out_path", "figure",
           "save_figure", "save_csv", "progress", "caption_for", "write_report",
           "read_report", "provenance", "run_label", "markdown_cell", "atomic_write_text",
           "BS_STYLE", "DEVICE_STYLE", "TARGET_STYLE", "PALETTE", "integer_ticks", "VERDICTS",
           "REPORT_MD", "REPORT_JSON", "MATH"]

#: Where figures go by default: ``figures/`` under the current directory (run the
#: reproduction from the repository root to regenerate the committed ``figures/``).
FIGURES_DIR = Path("figures")
REPORT_MD, REPORT_JSON = "REPORT.md", "report.json"

#: The link quantities as every figure names them (mathtext): the success probabilities
#: (STPs) P^u_ts, P^c_ts and P_ts, and the exact mode probabilities PU, PC.
MATH = {"pu_stp": "$P^u_{ts}$", "pc_stp": "$P^c_{ts}$", "pts": "$P_{ts}$",
        "PU": "$\\mathbb{P}^u$", "PC": "$\\mathbb{P}^c$"}

#: The allowed verdicts of a claim: "inconclusive" is a learning verdict that its
#: statistics do not decide (u2dmarkov.results.stats); "partly" is not one of those.
VERDICTS = ("holds", "fails", "partly", "inconclusive")


@dataclass
class Verdict:
    """A claim of the paper, whether it holds here, and the numbers behind the verdict.

    ``figure``: the PNG name(s) behind it, comma-separated; ``source``: where the claim and
    its test come from; ``analysis``: the registered analysis that produced it;
    ``run``: which run produced it (:func:`provenance`, plus ``"from"`` when recomputed
    from stored tables).
    """

    claim: str
    verdict: str
    numbers: dict = field(default_factory=dict)
    figure: str = ""
    source: str = ""
    analysis: str = ""
    run: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.verdict not in VERDICTS:
            raise ValueError(f"verdict must be one of {VERDICTS}, got {self.verdict!r}")

    @property
    def figures(self) -> list:
        """The figure file names, one per entry."""
        return [f.strip() for f in str(self.figure).split(",") if f.strip()]


def out_dir_or_default(out_dir) -> Path:
    """``out_dir``, or :data:`FIGURES_DIR` for ``None``; created."""
    d = Path(out_dir) if out_dir is not None else FIGURES_DIR
    d.mkdir(parents=True, exist_ok=True)
    return d


def out_path(out_dir, name) -> Path:
    """``out_dir / name`` with ``out_dir`` (default :data:`FIGURES_DIR`) created."""
    return out_dir_or_default(out_dir) / name


def save_csv(df, out_dir, name, table=".csv"):
    """Write the tidy table behind a figure as ``<name><table>``; returns its path."""
    return files.save_table(df, out_path(out_dir, f"{name}{table}"))


def save_figure(fig, out_dir, name, caption=None, df=None, table=".csv"):
    """:func:`u2dmarkov.results.plotting.save_figure` into ``out_dir`` (default :data:`FIGURES_DIR`)."""
    return _save_figure(fig, out_dir_or_default(out_dir), name, caption, df, table)


# --------------------------------------------------------------------------- provenance
#: Rows of runs tables read by the analysis running now (:func:`note_tables`), their code
#: versions (:func:`u2dmarkov.results.read.computed_by`); the registry resets and reads it.
TABLE_COMMITS: set = set()


def note_tables(runs):
    """Record the code versions of the runs-table rows an analysis uses (its verdicts'
    ``run["tables"]``)."""
    from u2dmarkov.results.read import computed_by

    TABLE_COMMITS.update(computed_by(runs))


def _code_state():
    """``(commit, dirty)`` of this checkout, over the package and ``analysis/`` (the code
    of a report)."""
    from u2dmarkov.util.provenance import git_state

    root = Path(__file__).resolve().parents[1]
    pkg = root / "u2dmarkov"
    if not pkg.is_dir():                      # analysis/ beside an installed package
        return "unknown", None
    return git_state(pkg, (pkg, root / "analysis"))


def provenance(quick, seed) -> dict:
    """Which run this is, recorded by the code: ``mode`` (quick/full), ``seed``, ``date``
    (UTC), ``commit`` (short, ``+dirty`` if the package or ``analysis/`` differ from it;
    None outside a checkout) and the rest of :func:`u2dmarkov.util.provenance.provenance`
    (version, code hash, Python, CPU, NumPy/BLAS kernel, numba)."""
    from u2dmarkov.util.provenance import code_label, provenance as code

    commit, dirty = _code_state()
    p = code()
    return {"mode": "quick" if quick else "full", "seed": seed,
            "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d"),
            "commit": None if commit == "unknown" else code_label(commit, dirty),
            **{k: p[k] for k in p if k not in ("commit", "dirty")}}


def run_label(run) -> str:
    """One line for a verdict's ``run``.

    Examples
    --------
    >>> run_label({"mode": "full", "seed": 0, "date": "2026-12-15", "commit": "45aa2b9"})
    'full, seed 0, 2026-12-15, commit 45aa2b9'
    >>> run_label({"mode": "full", "seed": 0, "date": "2026-12-01", "commit": None,
    ...            "from": "fig6_utility.csv", "recomputed": "2026-12-15"})
    'full, seed 0, 2026-12-01; recomputed 2026-12-15 from fig6_utility.csv'
    >>> run_label({"mode": "full", "seed": 0, "date": "2026-12-20", "commit": "45aa2b9",
    ...            "tables": ["45aa2b9", "d4295a0"]})
    'full, seed 0, 2026-12-20, commit 45aa2b9; MIXED CODE: its rows were computed by 2 commits (45aa2b9, d4295a0)'
    """
    if not run:
        return "unknown"
    parts = [str(run.get("mode") or "mode unknown")]
    parts.append(f"seed {run['seed']}" if run.get("seed") is not None else "seed unknown")
    parts.append(run.get("date") or "date unknown")
    if run.get("commit"):
        parts.append(f"commit {run['commit']}")
    text = ", ".join(parts)
    tables = run.get("tables") or []
    if len(tables) > 1:
        text += f"; MIXED CODE: its rows were computed by {len(tables)} commits ({', '.join(tables)})"
    elif tables and tables[0] != (run.get("commit") or "unknown"):
        text += f"; its rows were computed by commit {tables[0]}"
    if run.get("from"):
        text += f"; recomputed {run.get('recomputed', '')} from {run['from']}".replace(
            "recomputed  from", "recomputed from")
    return text


# --------------------------------------------------------------------------- report
def markdown_cell(text) -> str:
    """Text safe inside a GitHub-flavoured Markdown table cell: ``|`` escaped, ``<`` as an
    entity, no line breaks.

    Examples
    --------
    >>> markdown_cell("max |z| <= 4\\nnext")
    'max \\\\|z\\\\| &lt;= 4 next'
    """
    s = " ".join(str(text).split())
    return s.replace("\\", "\\\\").replace("|", "\\|").replace("<", "&lt;")


def _fmt(x):
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


def _json_value(x):
    """A value ``json`` cannot write, in ``report.json``: a NumPy scalar as the Python number
    it holds (exactly; not its text, which would come back a string), anything else as its
    text.  Floats themselves are written by ``json`` as ``repr``: they read back bit for bit
    (D42)."""
    if getattr(x, "shape", None) == () and callable(getattr(x, "item", None)):
        return x.item()
    return str(x)


_COLUMNS = ("analysis", "claim", "verdict", "numbers", "figure", "run")


def _row(v):
    nums = "; ".join(f"{k} = {_fmt(x)}" for k, x in v.numbers.items())
    figs = ", ".join(f"[{f}]({f})" for f in v.figures)
    cells = [markdown_cell(v.analysis), markdown_cell(v.claim), f"**{v.verdict}**",
             markdown_cell(nums), figs, markdown_cell(run_label(v.run))]
    return "| " + " | ".join(cells) + " |"


def write_report(verdicts, out_dir, header="", timings=None):
    """Write ``REPORT.md`` (a GitHub-flavoured Markdown table: one row per verdict with the
    analysis, claim, verdict, numbers, one link per figure and the run that produced it)
    and ``report.json`` (the same verdicts as a list of objects)."""
    lines = ["# u2dmarkov report", "", header, "",
             "| " + " | ".join(_COLUMNS) + " |", "|" + "---|" * len(_COLUMNS)]
    lines += [_row(v) for v in verdicts]
    if timings:
        lines += ["", "| analysis (this run) | seconds |", "|---|---:|"]
        lines += [f"| {markdown_cell(k)} | {t:.1f} |" for k, t in timings.items()]
    atomic_write_text(out_path(out_dir, REPORT_MD), "\n".join(lines) + "\n")
    atomic_write_text(out_path(out_dir, REPORT_JSON),
                      json.dumps([asdict(v) for v in verdicts], indent=1,
                                 default=_json_value))


def read_report(out_dir) -> list:
    """The verdicts of ``out_dir/report.json`` (``[]`` if there is none or it is not a
    report of this layout)."""
    path = Path(out_dir if out_dir is not None else FIGURES_DIR) / REPORT_JSON
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        return [Verdict(**{k: v[k] for k in v if k in Verdict.__dataclass_fields__})
                for v in data]
    except (OSError, ValueError, TypeError, KeyError):
        return []
