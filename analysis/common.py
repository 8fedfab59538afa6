"""What every analysis shares: paths, the figure style, saving, verdicts, progress bars.

Each analysis module exposes ``main(out_dir=None, quick=False, seed=0) -> list[Verdict]``;
it writes ``<name>.png`` and the tidy ``<name>.csv`` behind it into ``out_dir`` (default
:data:`FIGURES_DIR`) and returns the verdicts of the claims it checks, which
``u2dmarkov reproduce`` collects into ``REPORT.md``.  No ``plt.show()`` anywhere.
"""
from __future__ import annotations

import json
import os
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

__all__ = ["FIGURES_DIR", "Verdict", "out_path", "figure", "save_figure", "save_csv",
           "progress", "caption_for", "write_report", "atomic_write_text", "BS_STYLE",
           "DEVICE_STYLE", "TARGET_STYLE", "VERDICTS"]

#: Where figures go by default: ``figures/`` at the repository root.
FIGURES_DIR = Path(__file__).resolve().parents[1] / "figures"

#: The allowed verdicts of a claim.
VERDICTS = ("holds", "fails", "partly")

#: Markers for the BS, the device and the target, the same in every map.
BS_STYLE = dict(marker="^", color="black", markersize=9, linestyle="none", label="BS")
DEVICE_STYLE = dict(marker="s", color="tab:blue", markeredgecolor="white", markersize=8,
                    linestyle="none", label="device")
TARGET_STYLE = dict(marker="*", color="tab:red", markeredgecolor="white", markersize=12,
                    linestyle="none", label="target")

_RC = {"figure.dpi": 110, "savefig.dpi": 110, "font.size": 9, "axes.grid": True,
       "grid.alpha": 0.3, "axes.spines.top": False, "axes.spines.right": False,
       "legend.frameon": False, "image.cmap": "viridis"}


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


def out_path(out_dir, name) -> Path:
    """``out_dir / name`` with ``out_dir`` (default :data:`FIGURES_DIR`) created."""
    d = Path(out_dir) if out_dir is not None else FIGURES_DIR
    d.mkdir(parents=True, exist_ok=True)
    return d / name


def figure(*args, **kwargs):
    """``plt.subplots`` under the shared style."""
    with plt.rc_context(_RC):
        return plt.subplots(*args, constrained_layout=True, **kwargs)


def caption_for(params, **extra) -> str:
    """A one-line caption with the parameters that matter for a figure."""
    items = [f"K_ri={params.rice_k_db:g} dB" if params.rice_k_model == "constant"
             else "K_ri=K(h)", f"fading={params.fading}", f"R_th={params.r_th:g} bit/s/Hz",
             f"P_u={params.p_uav_dbm:g} dBm", f"P_b={params.p_bs_dbm:g} dBm",
             f"N0={params.noise_dbm:g} dBm", f"f_c={params.fc_ghz:g} GHz"]
    items += [f"{k}={v}" for k, v in extra.items()]
    return ", ".join(items)


def atomic_write_text(path, text):
    """Write ``text`` to ``path`` atomically (temp file in the same folder, then rename)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.chmod(tmp, 0o644)  # mkstemp makes it 0600; figures and reports are for reading
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def save_csv(df, out_dir, name):
    """Write the tidy table behind a figure as ``<name>.csv``; returns its path."""
    path = out_path(out_dir, f"{name}.csv")
    atomic_write_text(path, df.to_csv(index=False))
    return path


def save_figure(fig, out_dir, name, caption=None, df=None):
    """Save ``fig`` as ``<name>.png`` (with ``caption`` under it) and ``df`` as CSV."""
    if caption:
        fig.text(0.5, -0.01, caption, ha="center", va="top", fontsize=7, wrap=True)
    path = out_path(out_dir, f"{name}.png")
    tmp = path.with_name(path.name + ".tmp.png")
    fig.savefig(tmp, bbox_inches="tight")
    os.replace(tmp, path)
    plt.close(fig)
    if df is not None:
        save_csv(df, out_dir, name)
    return path


def progress(iterable, desc, total=None, enable=True):
    """A tqdm progress bar on stderr (silent when ``enable`` is false)."""
    from tqdm.auto import tqdm

    return tqdm(iterable, desc=desc, total=total, disable=not enable, leave=False)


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
