"""``u2dmarkov compare``: the algos of a sweep folder side by side, with paired statistics.

::

    u2dmarkov compare DIR [--baseline ALGO] [--by KEY] [--plot FILE.png]

* ``DIR``: a sweep folder (``u2dmarkov sweep SPEC --out DIR``).
* Prints, per group, each algo's mean total utility (the mean over topologies of its seed
  means) with its 95 % interval under both readings -- *topologies random* (a t-interval
  over the ``T`` topologies, ``T - 1`` degrees of freedom: for claims about random
  layouts) and *topologies fixed* (the seeds' Welch interval on these topologies;
  ``exact`` for a deterministic algo) -- and its difference to the baseline, paired by
  topology over the topologies both have, under both readings, with p-values
  Holm-adjusted over the algos of the group (docs/results.md).
* ``--baseline ALGO``: default fly-to-target (``to-target``) if the sweep has it, else the
  first algo of the folder's spec.
* ``--by KEY``: group by this crossed key of the sweep, pairing within (and, for the
  random reading, averaging over) the other crossed keys; default: group by every crossed
  key (each combination of crossed values is a group).
* ``--plot FILE.png``: also draw one figure (greedy-evaluation curves with seed bands per
  algo and group, and the final utilities with their intervals), with the summary table
  beside it as ``FILE.csv``; at most :data:`MAX_PLOT_GROUPS` groups (a panel each).

Bad input -- not a sweep folder, a damaged ``runs.csv`` (the message names the line), an
unknown algo or key, a plot path that cannot be written -- is one line and exit status 2,
before any computation or output.  Reads only; nothing in ``DIR`` is written.
"""
from __future__ import annotations

from pathlib import Path

from ..util.checks import as_choice, as_file_stem
from .common import EXIT_OK, output_dir

__all__ = ["add_arguments", "run", "DEFAULT_BASELINE", "VALUE", "MAX_PLOT_GROUPS"]

#: The baseline when ``--baseline`` is not given and the sweep has it.
DEFAULT_BASELINE = "to-target"
#: The column compared.
VALUE = "total_utility"
#: Most groups ``--plot`` draws (one panel of curves each): beyond, a figure is unreadable.
MAX_PLOT_GROUPS = 12


def add_arguments(p):
    """The options of ``u2dmarkov compare`` (imports nothing heavy)."""
    p.add_argument("folder", metavar="DIR", help="a sweep folder (u2dmarkov sweep --out DIR)")
    p.add_argument("--baseline", metavar="ALGO",
                   help=f"the algo the others are compared to (default: {DEFAULT_BASELINE} "
                        "if the sweep has it, else the first algo of its spec)")
    p.add_argument("--by", metavar="KEY",
                   help="group by this crossed key, pairing within the others (default: "
                        "every crossed key: one group per combination)")
    p.add_argument("--plot", metavar="FILE.png",
                   help="draw the curves and final utilities into FILE.png (the table "
                        "beside it as FILE.csv)")


def _algos(runs, info):
    """The sweep's algos: the order of its spec, then any other in order of appearance."""
    present = list(dict.fromkeys(runs.algo))
    spec = [a for a in info.get("spec", {}).get("algos", []) if a in present]
    return spec + [a for a in present if a not in spec]


def _plot_target(path):
    p = Path(path)
    if p.suffix != ".png":
        raise ValueError(f"--plot must name a .png file, got {path!r}")
    stem = as_file_stem(p.stem, "--plot's file name")
    folder = output_dir(p.parent, (p.name, stem + ".csv"), option="--plot")
    return folder, stem


def _inputs(args):
    """Everything checked before any work: ``(runs, algos, baseline, by, within, plot)``."""
    from ..results.read import read_sweep, sweep_info

    info = sweep_info(args.folder)
    runs = read_sweep(args.folder)
    if not len(runs):
        raise ValueError(f"{args.folder!r} holds no runs yet (runs.csv has only its header)")
    algos = _algos(runs, info)
    baseline = args.baseline
    if baseline is None:
        baseline = DEFAULT_BASELINE if DEFAULT_BASELINE in algos else algos[0]
    as_choice(baseline, "--baseline", algos, what="an algo of the sweep")
    cross = [k for k in info["cross_keys"] if k in runs.columns]
    if args.by is not None:
        if not cross:
            raise ValueError(f"--by {args.by}: the sweep crosses no key (nothing to group by)")
        as_choice(args.by, "--by", cross, what="a crossed key of the sweep")
    by = cross if args.by is None else [args.by]
    within = [k for k in cross if k not in by]
    plot = None
    if args.plot is not None:
        n = runs.groupby(by).ngroups if by else 1
        if n > MAX_PLOT_GROUPS:
            raise ValueError(f"--plot draws at most {MAX_PLOT_GROUPS} groups; this sweep has "
                             f"{n} (group with --by KEY)")
        plot = _plot_target(args.plot)
    return runs, algos, baseline, by, within, plot


def _fmt(x, digits=3):
    import math

    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def _interval(lo, hi, exact=False):
    import math

    if exact:
        return "exact"
    return "no interval" if math.isnan(lo) else f"[{lo:.3f}, {hi:.3f}]"


def _print_group(label, s, c, algos, baseline):
    from ..results.stats import p_text

    print(f"\n{label}")
    print(f"  {'algo':<14}{'runs':>5}{'topo':>5}{'mean':>10}  {'topologies random':<20}"
          "topologies fixed")
    for a in algos:
        for r in s[s.algo == a].itertuples():
            print(f"  {a:<14}{r.n_runs:>5}{r.n_topologies:>5}{r.mean:>10.3f}  "
                  f"{_interval(r.random_low, r.random_high):<20}"
                  f"{_interval(r.fixed_low, r.fixed_high, r.exact)}")
    if not len(c):
        return
    print(f"  {'algo - ' + baseline:<24}{'topo':>5}{'estimate':>10}  "
          f"{'topologies random':<20}{'p_Holm':>7}  {'topologies fixed':<20}{'p_Holm':>7}")
    for a in algos:
        for r in c[c.algo == a].itertuples():
            pr = None if r.random_p_holm != r.random_p_holm else r.random_p_holm
            pf = None if r.fixed_p_holm != r.fixed_p_holm else r.fixed_p_holm
            print(f"  {a:<24}{r.n_topologies:>5}{r.estimate:>+10.3f}  "
                  f"{_interval(r.random_low, r.random_high):<20}{p_text(pr):>7}  "
                  f"{_interval(r.fixed_low, r.fixed_high, r.fixed_exact):<20}{p_text(pf):>7}")


def _header(args, runs, algos, baseline, by, within):
    n_bad = int(runs[VALUE].isna().sum())
    print(f"sweep {args.folder}: {len(runs)} runs" + (f" ({n_bad} without a utility, e.g. "
          "diverged: left out)" if n_bad else "") + f", {runs.topology_seed.nunique()} "
          f"topologies, algos {', '.join(algos)}")
    from ..results.read import computed_by

    commits = computed_by(runs)
    print(f"computed by commit {commits[0]}" if len(commits) == 1 else
          f"MIXED CODE: rows computed by {len(commits)} commits ({', '.join(commits)}); "
          "rerun the older rows into a fresh folder before comparing them")
    print("total utility: the mean over topologies of the seed means, with 95 % intervals: "
          "topologies random = t over the T topologies (T - 1 df), the reading for claims "
          "about random layouts; topologies fixed = Welch over the seeds on these "
          "topologies; exact = deterministic on these topologies")
    print(f"differences: algo - {baseline}, paired by topology on the topologies both have"
          + (f" (and by {', '.join(within)}, averaged within a topology)" if within else "")
          + "; p_Holm: two-sided p-value of a zero difference, Holm-adjusted over the algos "
          "of the group")


def run(args):
    """Run ``u2dmarkov compare`` (module docstring); returns the exit status."""
    runs, algos, baseline, by, within, plot = _inputs(args)

    from ..results.summary import compare_to_baseline, summarize

    group_cols = ["algo", *by]
    s = summarize(runs, group_cols, VALUE, within=within)
    c = compare_to_baseline(runs, baseline, by=by, value=VALUE, within=within, algos=algos)
    _header(args, runs, algos, baseline, by, within)
    keys = [()] if not by else list(s.groupby(by, sort=True).groups)
    for key in keys:
        key = key if isinstance(key, tuple) else (key,)
        label = ", ".join(f"{k} = {v}" for k, v in zip(by, key)) or "all runs"
        sel_s, sel_c = s, c
        for k, v in zip(by, key):
            sel_s, sel_c = sel_s[sel_s[k] == v], sel_c[sel_c[k] == v]
        _print_group(label, sel_s, sel_c, algos, baseline)
    if plot is not None:
        _draw(args, runs, s, by, within, plot, algos)
    return EXIT_OK


def _draw(args, runs, summary, by, within, plot, algos):
    from ..results.plotting import plot_comparison
    from ..results.read import read_curves
    from ..results.summary import curve_bands

    curves = read_curves(args.folder, runs[runs.status == "ok"])
    bands = curve_bands(curves, ("algo", *by), "greedy_total") if len(curves) else \
        summary.iloc[:0].assign(episode=[])
    cap = (f"u2dmarkov compare {args.folder}: greedy total utility per episode (mean over "
           "topologies of the seed means; band: 95 % interval over seeds, topologies fixed)"
           + (f"; pooled over {', '.join(within)}" if within else ""))
    path = plot_comparison(summary, bands, by, plot[0], plot[1], cap, algos)
    print(f"\nplot: {path} (table: {path.with_suffix('.csv')})")
