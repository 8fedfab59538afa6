"""The ordered list of analyses that ``python3 -m analysis`` runs, and the runner.

Each entry names a module by its import path; the module is imported only when the analysis
runs (:mod:`importlib`), so a module that does not exist yet or fails to import gives a
clear :class:`AnalysisUnavailable` for that analysis alone.  Adding an analysis is one line
in :data:`ANALYSES`; its module must expose ``main(out_dir=None, quick=False, seed=0) ->
list[Verdict]``.  ``learning=True`` marks the (slow) learning experiments, which run only
with ``--with-learning``; their modules also expose ``from_stored(out_dir, quick) ->
(verdicts, files)``, the verdicts recomputed (and the figure redrawn) from the tables a
run stored in the folder.

One report per folder (:func:`run_all`): a run merges its verdicts into the folder's
``report.json``/``REPORT.md`` instead of replacing them.  The analyses it runs replace their
own verdicts; a learning analysis it does not run has its verdicts recomputed from its
stored tables when they are there; every other analysis keeps the verdicts of the run that
last produced them.  Each verdict carries that run (:func:`analysis.common.provenance`).
"""
from __future__ import annotations

import importlib
import platform
import sys
import time
from dataclasses import dataclass, field

from analysis.common import TABLE_COMMITS, Verdict, provenance, read_report, write_report
from u2dmarkov.results.plotting import draft_pngs

__all__ = ["Analysis", "ANALYSES", "AnalysisUnavailable", "names", "get", "select",
           "RunResult", "run_all"]


class AnalysisUnavailable(RuntimeError):
    """An analysis's module cannot be imported or has no ``main``."""


@dataclass(frozen=True)
class Analysis:
    """One registered analysis: ``name``, module path, one-line description, learning flag."""

    name: str
    module: str
    description: str
    learning: bool = False

    def load(self):
        """Import the module and return its ``main``; :class:`AnalysisUnavailable` if not."""
        try:
            mod = importlib.import_module(self.module)
        except ModuleNotFoundError as exc:
            if exc.name and self.module.startswith(exc.name):
                raise AnalysisUnavailable(f"analysis {self.name!r}: module {self.module} is "
                                          "not available (not written yet?)") from None
            raise AnalysisUnavailable(f"analysis {self.name!r}: importing {self.module} "
                                      f"failed: {exc}") from exc
        main = getattr(mod, "main", None)
        if not callable(main):
            raise AnalysisUnavailable(f"analysis {self.name!r}: {self.module} has no main()")
        return main


#: Registered analyses whose full-size results are not committed yet, with the reason
#: (tests/test_reproduce.py holds it to the committed report: exactly these have no
#: verdicts in figures/, and an entry must go once its runs are committed in full).
NOT_COMMITTED = {
    "long_budget": "the 15 000-step panel (48 runs, about 2 CPU-hours) runs as a resumable "
                   "sweep: u2dmarkov sweep analysis/specs/long_budget.toml --out "
                   "figures/runs/long_budget",
}

#: Every analysis, in the order ``python3 -m analysis`` runs them (and REPORT.md lists them).
ANALYSES = (
    Analysis("prop1_error", "analysis.prop1_error",
             "Proposition 1: printed vs exact mode probabilities over the cell, Monte Carlo check"),
    Analysis("prop12_line", "analysis.prop12_line",
             "Propositions 1-2 along the device-BS line (Fig. 5) and the parameter sweep"),
    Analysis("fig9_maps", "analysis.fig9_maps",
             "Fig. 9(a)/(b): transmission-state maps and the paper's three conclusions"),
    Analysis("switching_map", "analysis.switching_map",
             "Switching point of PU - PC along the device-BS line for every device position"),
    Analysis("fig6_utility", "analysis.fig6_utility",
             "Fig. 6: total utility against K, every learner with 95 % intervals, references",
             learning=True),
    Analysis("fig7_learning", "analysis.fig7_learning",
             "Fig. 7: seed bands of the learning curves, learning rates, hidden layers",
             learning=True),
    Analysis("long_budget", "analysis.long_budget",
             "Long-budget panel (K = 2, 15 000 steps): DQN, PG, SB3 PPO/MaskablePPO against "
             "fly-to-target and the cooperative references", learning=True),
    Analysis("fig8_trajectory", "analysis.fig8_trajectory",
             "Fig. 8: a learned UAV trajectory and its STPs per cycle", learning=True),
    Analysis("prop34_trajectories", "analysis.prop34_trajectories",
             "Propositions 3-4: trajectories in the BS-device-target prism, fixed points",
             learning=True),
)


def names():
    """Registered analysis names, in order."""
    return [a.name for a in ANALYSES]


def get(name):
    """The :class:`Analysis` called ``name``; ``ValueError`` listing the names if none."""
    for a in ANALYSES:
        if a.name == name:
            return a
    raise ValueError(f"unknown analysis {name!r}; known: {', '.join(names())}")


def select(only=None, with_learning=False):
    """The analyses to run: ``only`` (names, in registry order) or all non-learning ones.

    Examples
    --------
    >>> [a.name for a in select(["switching_map", "fig9_maps"])]
    ['fig9_maps', 'switching_map']
    >>> all(not a.learning for a in select())
    True
    """
    if only:
        wanted = {get(n).name for n in only}
        return [a for a in ANALYSES if a.name in wanted]
    return [a for a in ANALYSES if with_learning or not a.learning]


@dataclass
class RunResult:
    """What :func:`run_all` did: verdicts, seconds per analysis, analyses not run."""

    verdicts: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    errors: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.errors


def _recompute(a, out_dir, quick, previous, log, debug):
    """The verdicts of learning analysis ``a`` recomputed from the tables stored in
    ``out_dir``, with the run that produced those tables (from ``previous``); None if it
    has no stored tables there."""
    TABLE_COMMITS.clear()
    try:
        mod = importlib.import_module(a.module)
        from_stored = getattr(mod, "from_stored")
        verdicts, used = from_stored(out_dir, quick)
    except FileNotFoundError:
        return None
    except Exception as exc:  # noqa: BLE001 -- reported; the previous verdicts stay
        if debug:
            raise
        log(f"[{a.name}] stored tables not usable: {type(exc).__name__}: {exc}")
        return None
    origin = next((dict(v.run) for v in previous if v.analysis == a.name and v.run), {})
    origin.pop("from", None)
    origin.pop("recomputed", None)
    if not origin:
        origin = {"mode": "quick" if quick else "full", "seed": None, "date": None,
                  "commit": None}
    origin.update({"from": ", ".join(used), "recomputed": provenance(quick, None)["date"]})
    if TABLE_COMMITS:
        origin["tables"] = sorted(TABLE_COMMITS)
    for v in verdicts:
        v.analysis, v.run = a.name, dict(origin)
    log(f"[{a.name}] {len(verdicts)} verdict(s) recomputed from {', '.join(used)}")
    return verdicts


def run_all(analyses, out_dir=None, quick=False, seed=0, log=print, debug=False):
    """Run ``analyses``, time each, merge their verdicts into the folder's report.

    A failing analysis (unavailable module or an exception) is recorded in
    ``RunResult.errors`` and in the report's header (its earlier verdicts, if any, stay,
    labelled with their own run), and the others still run; ``debug=True`` re-raises
    instead (with the traceback).  Learning analyses not run are recomputed from their
    stored tables when present (module docstring).  ``RunResult.verdicts`` holds this run's
    verdicts only.  A quick run writes draft PNGs
    (:func:`u2dmarkov.results.plotting.draft_pngs`: full colour, fast zlib).
    """
    with draft_pngs(quick):   # a quick run's figures are looked at, not kept
        return _run_all(analyses, out_dir, quick, seed, log, debug)


def _run_all(analyses, out_dir, quick, seed, log, debug):
    res = RunResult()
    previous = read_report(out_dir)
    chosen = {a.name for a in analyses}
    fresh = {}
    t_all = time.perf_counter()
    for a in analyses:
        log(f"[{a.name}] {a.description}")
        t0 = time.perf_counter()
        TABLE_COMMITS.clear()
        try:
            verdicts = a.load()(out_dir=out_dir, quick=quick, seed=seed)
        except Exception as exc:  # noqa: BLE001 -- reported, and the others still run
            if debug:
                raise
            res.errors[a.name] = f"{type(exc).__name__}: {exc}".splitlines()[0]
            log(f"[{a.name}] NOT RUN: {res.errors[a.name]}")
            continue
        finally:
            res.timings[a.name] = time.perf_counter() - t0
        run = provenance(quick, seed)
        if TABLE_COMMITS:
            run["tables"] = sorted(TABLE_COMMITS)
        for v in verdicts:
            if not isinstance(v, Verdict):
                raise TypeError(f"analysis {a.name!r} returned {type(v).__name__}, "
                                "not Verdict")
            v.source = v.source or a.name
            v.analysis, v.run = a.name, dict(run)
        fresh[a.name] = verdicts
        res.verdicts += verdicts
        log(f"[{a.name}] {len(verdicts)} verdict(s) in {res.timings[a.name]:.1f} s")
    total = time.perf_counter() - t_all
    merged, kept, recomputed = [], [], []
    known = [a.name for a in ANALYSES] + sorted(
        {v.analysis for v in previous if v.analysis and v.analysis not in names()}
        | {n for n in fresh if n not in names()})
    by_name = {a.name: a for a in ANALYSES}
    for name in known:
        if name in fresh:
            merged += fresh[name]
            continue
        a = by_name.get(name)
        again = (_recompute(a, out_dir, quick, previous, log, debug)
                 if a is not None and a.learning and name not in chosen else None)
        if again is not None:
            merged += again
            recomputed.append(name)
            continue
        old = [v for v in previous if v.analysis == name]
        if old:
            merged += old
            kept.append(name)
    ran = [a.name for a in analyses if a.name in fresh]
    cmd = "python3 -m analysis" + (" --quick" if quick else "") + f" --seed {seed}"
    header = [f"Written by `{cmd}` ({provenance(quick, seed)['date']}, Python "
              f"{platform.python_version()}, {sys.platform}): this run produced "
              f"{len(res.verdicts)} verdicts from {', '.join(ran) or 'no analysis'} in "
              f"{total:.1f} s."]
    if recomputed:
        header.append("Recomputed from the stored tables in this folder (no re-training): "
                      + ", ".join(recomputed) + ".")
    if kept:
        header.append("Kept from earlier runs: " + ", ".join(kept) + ".")
    missing = [n for n in NOT_COMMITTED if not any(v.analysis == n for v in merged)]
    if missing:
        header.append("Not in this report yet: " + "; ".join(
            f"{n} ({NOT_COMMITTED[n]})" for n in missing) + ".")
    header += ["", "Verdicts: **holds** / **partly** / **fails**, and for the learning claims "
               "**holds** / **fails** / **inconclusive** at the budget the learners had: a "
               "paired difference by topology whose verdict word comes from the topologies-"
               "random reading (a t-interval over the topologies, T - 1 df), the topologies-"
               "fixed reading (the seeds' Welch interval; exact for deterministic sides) "
               "beside it, Holm-adjusted within each claim's K values or variants; a claim "
               "over several cases holds only if every case holds (docs/decisions.md D35). "
               "The numbers are those behind each verdict (fractions are of the stated "
               "region or sample; learning rows quote the estimate, both intervals and the "
               "runs); the run column says which run produced each verdict."]
    if res.errors:
        header += ["", "Not run this time:"] + [f"- {k}: {v}" for k, v in res.errors.items()]
    timings = dict(res.timings, total=total)
    write_report(merged, out_dir, header="\n".join(header), timings=timings)
    return res
