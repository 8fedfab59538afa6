"""What every analysis shares: paths, the figure style, saving, verdicts, progress bars.

Each analysis module exposes ``main(out_dir=None, quick=False, seed=0) -> list[Verdict]``;
it writes ``<name>.png`` and the tidy ``<name>.csv`` behind it into ``out_dir`` (default
:data:`FIGURES_DIR`) and returns the verdicts of the claims it checks, which
``u2dmarkov reproduce`` collects into ``REPORT.md``.  No ``plt.show()`` anywhere.
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")   # a batch layer: never a window
from u2dmarkov import files  # noqa: E402
from u2dmarkov.files import atomic_write_text  # noqa: F401,E402 (re-exported)
from u2dmarkov.plotting import (BS_STYLE, DEVICE_STYLE, TARGET_STYLE,  # noqa: F401
                                caption_for, figure)
from u2dmarkov.plotting import save_figure as _save_figure
from u2dmarkov.progress import progress  # noqa: F401 (re-exported)

__all__ = ["FIGURES_DIR", "Verdict", "out_dir_or_default", "out_path", "figure",
           "save_figure", "save_csv", "progress", "caption_for", "write_report",
           "atomic_write_text", "BS_STYLE", "DEVICE_STYLE", "TARGET_STYLE", "VERDICTS"]

#: Where figures go by default: ``figures/`` under the current directory (run the
#: reproduction from the repository root to regenerate the committed ``figures/``).
FIGURES_DIR = Path("figures")

#: The allowed verdicts of a claim.
VERDICTS = ("holds", "fails", "partly")


@dataclass
class Verdict:
    """A claim of the paper, whether it holds here, and the numbers behind the verdict."""

    claim: str
    verdict: str
    numbers: dict = field(default_factory=dict)
    figure: str = ""
    source: str = ""

    def __post_init__(self):
        if self.verdict not in VERDICTS:
            raise ValueError(f"verdict must be one of {VERDICTS}, got {self.verdict!r}")


def out_dir_or_default(out_dir) -> Path:
    """``out_dir``, or :data:`FIGURES_DIR` for ``None``; created."""
    d = Path(out_dir) if out_dir is not None else FIGURES_DIR
    d.mkdir(parents=True, exist_ok=True)
    return d


def out_path(out_dir, name) -> Path:
    """``out_dir / name`` with ``out_dir`` (default :data:`FIGURES_DIR`) created."""
    return out_dir_or_default(out_dir) / name


def save_csv(df, out_dir, name):
    """Write the tidy table behind a figure as ``<name>.csv``; returns its path."""
    return files.save_csv(df, out_path(out_dir, f"{name}.csv"))


def save_figure(fig, out_dir, name, caption=None, df=None):
    """:func:`u2dmarkov.plotting.save_figure` into ``out_dir`` (default :data:`FIGURES_DIR`)."""
    return _save_figure(fig, out_dir_or_default(out_dir), name, caption, df)


def write_report(verdicts, out_dir, header="", timings=None):
    """Write ``REPORT.md`` (and ``report.json``) listing each claim, verdict and numbers."""
    lines = ["# u2dmarkov report", "", header, "",
             "| claim | verdict | numbers | figure |", "|---|---|---|---|"]
    for v in verdicts:
        nums = "; ".join(f"{k} = {_fmt(x)}" for k, x in v.numbers.items())
        fig = f"[{v.figure}]({v.figure})" if v.figure else ""
        lines.append(f"| {v.claim} | **{v.verdict}** | {nums} | {fig} |")
    if timings:
        lines += ["", "| analysis | seconds |", "|---|---|"]
        lines += [f"| {k} | {t:.1f} |" for k, t in timings.items()]
    atomic_write_text(out_path(out_dir, "REPORT.md"), "\n".join(lines) + "\n")
    atomic_write_text(out_path(out_dir, "report.json"),
                      json.dumps([asdict(v) for v in verdicts], indent=1, default=_fmt))


def _fmt(x):
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)
