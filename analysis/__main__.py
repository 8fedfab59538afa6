"""``python3 -m analysis``: run the reproduction, write the figures and ``REPORT.md``.

::

    python3 -m analysis [--quick] [--out DIR] [--seed S] [--with-learning] [--only NAME ...]
    python3 -m analysis --list
    python3 -m analysis --verify [--sample N|cheap] [--seed S] [--figures DIR] [--out DIR]

Run it from the repository root: output goes to ``./figures`` under the current directory
(``./figures/quick`` with ``--quick``, so a quick run never overwrites the full figures)
unless ``--out`` is given.  A run merges its verdicts into the folder's ``REPORT.md`` /
``report.json`` (:func:`analysis.registry.run_all`): ``--only`` and ``--quick`` never drop
other verdicts, and the learning verdicts are recomputed from the stored runs' tables when
the learning experiments are not run.  Bad arguments (and a bad ``--out``, checked before any
work) print one line on stderr and exit 2; Ctrl-C exits 130.  ``--verify`` reruns a seeded
sample of the stored results and compares them exactly (:mod:`analysis.verify`).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

EXIT_USAGE = 2
EXIT_FAILED = 1


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage block
        raise _UsageError(f"{self.prog}: error: {message}")


def build_parser():
    from analysis.common import FIGURES_DIR

    p = _Parser(prog="python3 -m analysis",
                description="Reproduce the paper's figures and write REPORT.md.")
    p.add_argument("--quick", action="store_true",
                   help="coarse grids and few samples (CI; under a minute)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help=f"output folder (default: ./{FIGURES_DIR}, or ./{FIGURES_DIR / 'quick'} "
                        "with --quick)")
    p.add_argument("--seed", type=int, default=0, help="seed of every analysis (default 0)")
    p.add_argument("--with-learning", action="store_true",
                   help="also run the learning experiments (slow)")
    p.add_argument("--only", nargs="+", metavar="NAME",
                   help="run only these analyses (see --list)")
    p.add_argument("--list", action="store_true", help="list the analyses and exit")
    p.add_argument("--debug", action="store_true", help="tracebacks instead of one-line errors")
    v = p.add_argument_group("checking the stored results (analysis/verify.py)")
    v.add_argument("--verify", action="store_true",
                   help="rerun a seeded sample (--seed) of the results in --figures and compare "
                        "them exactly: exit 0 all equal, 1 something differs; --out DIR also "
                        "writes verify.json there")
    v.add_argument("--sample", default=None, metavar="N|cheap",
                   help="rows per algo of each sweep folder, cached runs per setting (default "
                        "1); 'cheap': the CI sample (each algo's cheapest row if it took at "
                        "most a few seconds, quick caches only, one non-learning analysis)")
    v.add_argument("--figures", metavar="DIR", default=None,
                   help=f"the folder to check (default ./{FIGURES_DIR})")
    return p


def _verify(args):
    """``--verify``: the options it does not read are refused (D39)."""
    from analysis import verify
    from analysis.common import FIGURES_DIR

    for name, given in (("--quick", args.quick), ("--with-learning", args.with_learning),
                        ("--only", args.only), ("--list", args.list)):
        if given:
            raise ValueError(f"{name} is not an option of --verify")
    sample = verify.DEFAULT_SAMPLE if args.sample is None else verify.parse_sample(args.sample)
    return verify.main(args.figures or FIGURES_DIR, sample, args.seed, args.out,
                       debug=args.debug)


def run(args):
    from analysis import registry
    from analysis.common import FIGURES_DIR, REPORT_JSON, REPORT_MD, VERDICTS
    from u2dmarkov.util.files import prepare_output_dir

    if args.verify:
        return _verify(args)
    for name, given in (("--sample", args.sample is not None),
                        ("--figures", args.figures is not None)):
        if given:
            raise ValueError(f"{name} is an option of --verify only")
    if args.list:
        for a in registry.ANALYSES:
            print(f"{a.name:22s} {'(learning) ' if a.learning else ''}{a.description}")
        return 0
    chosen = registry.select(args.only, args.with_learning)  # ValueError for unknown names
    if args.seed < 0:
        raise ValueError(f"--seed must be an integer >= 0, got {args.seed}")
    if args.out is None:
        args.out = str(FIGURES_DIR / "quick" if args.quick else FIGURES_DIR)
    try:                          # checked (and stale temp files removed) before any work
        prepare_output_dir(args.out, (REPORT_MD, REPORT_JSON))
    except ValueError as exc:
        raise ValueError(f"--out {args.out}: {exc}") from None
    log = (lambda msg: print(msg, file=sys.stderr, flush=True))
    res = registry.run_all(chosen, args.out, args.quick, args.seed, log=log, debug=args.debug)
    counts = {k: sum(v.verdict == k for v in res.verdicts) for k in VERDICTS}
    print(f"{len(res.verdicts)} verdicts ({counts['holds']} hold, {counts['partly']} partly, "
          f"{counts['fails']} fail, {counts['inconclusive']} inconclusive) in {sum(res.timings.values()):.1f} s; report: "
          f"{Path(args.out) / 'REPORT.md'}")
    for name, err in res.errors.items():
        print(f"not run: {name}: {err}")
    return 0 if res.ok else EXIT_FAILED


def main(argv=None):
    """Entry point; returns the exit status (0 ok, 1 an analysis failed, 2 usage, 130)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in argv
    try:
        return run(build_parser().parse_args(argv))
    except (_UsageError, ValueError, TypeError) as exc:
        if debug:
            raise
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if not msg.startswith("python3 -m analysis"):
            msg = f"python3 -m analysis: error: {msg}"
        print(msg, file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("python3 -m analysis: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
