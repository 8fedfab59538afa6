"""Rebuild ``REPORT.md`` with the learning verdicts, without re-training.

``u2dmarkov reproduce`` (non-learning) writes ``report.json`` / ``REPORT.md``; the full learning
runs take over an hour (README), so their verdicts are recomputed here from the CSVs they
committed (``fig6_utility.csv``, ``fig7_learning.csv``, ``prop34_trajectories.csv``, each
module's ``verdicts(df, png)``), and Fig. 8 (25 s) is rerun.  The result is what
``u2dmarkov reproduce --with-learning`` would write, given the same full runs.

Run: ``python3 -m analysis.merge_report [--out figures]``.
"""
from __future__ import annotations

import argparse
import importlib
import json

import pandas as pd

from analysis.common import Verdict, out_path, write_report

#: Learning analyses whose verdicts are recomputed from their full-run CSV.
FROM_CSV = ("fig6_utility", "fig7_learning", "prop34_trajectories")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="figures folder (default: figures/)")
    args = ap.parse_args(argv)
    base = [Verdict(**v) for v in json.loads(out_path(args.out, "report.json").read_text())
            if not v["source"].startswith(FROM_CSV + ("fig8_trajectory",))]
    learning = []
    for name in FROM_CSV:
        mod = importlib.import_module(f"analysis.{name}")
        df = pd.read_csv(out_path(args.out, f"{name}.csv"))
        for v in mod.verdicts(df, f"{name}.png"):
            v.source = v.source or name
            learning.append(v)
    for v in importlib.import_module("analysis.fig8_trajectory").main(args.out):
        v.source = v.source or "fig8_trajectory"
        learning.append(v)
    header = ("Non-learning verdicts: `u2dmarkov reproduce` (full). Learning verdicts: "
              "recomputed by `python3 -m analysis.merge_report` from the committed full-run CSVs "
              "of Figs. 6-7 and Propositions 3-4 (see README for their settings and run times), "
              "Fig. 8 rerun.")
    write_report(base + learning, args.out, header=header)
    print(f"{len(base)} + {len(learning)} verdicts -> {out_path(args.out, 'REPORT.md')}")


if __name__ == "__main__":
    main()
