"""u2dmarkov.results: what a sweep's runs say -- reading a sweep folder, the paired
statistics of learning comparisons, and the figures (the shared style, saving, the
commands' plots).

It imports the layers below it (docs/architecture.md); the command line is above it.

* :mod:`u2dmarkov.results.read`: a sweep folder's ``runs.csv`` and curves as tidy tables
  (:func:`read_sweep`, :func:`read_curves`);
* :mod:`u2dmarkov.results.stats`: paired differences by topology under two readings
  (topologies random / fixed), Holm within a family of claims, exact sides, verdicts
  (:func:`compare`, :func:`judge`, :func:`verdict`);
* :mod:`u2dmarkov.results.summary`: summaries of a runs table (:func:`summarize`,
  :func:`compare_to_baseline`, :func:`paired`, :func:`curve_bands`);
* :mod:`u2dmarkov.results.plotting`: the figure style and the commands' plots.

``u2dmarkov compare DIR`` (:mod:`u2dmarkov.cli.compare`) prints and draws the same;
docs/results.md is the guide.  The names below are imported on first use, so importing
this package loads neither pandas, SciPy nor matplotlib.

Examples
--------
>>> import u2dmarkov.results as R
>>> R.verdict(R.compare({0: [2.0, 2.5], 1: [3.0, 3.2]}, {0: [1.0], 1: [1.5]},
...                     exact_b=True).fixed, ">")
'holds'
"""
from importlib import import_module

#: The public names of the package and the module that defines each.
_EXPORTS = {
    "read": ("read_sweep", "read_curves", "sweep_info", "check_sweep_folder", "computed_by"),
    "stats": ("Difference", "Comparison", "Family", "paired_difference", "compare",
              "mean_interval", "mean_comparison", "holm", "verdict", "conjunction", "judge",
              "every_case", "rate_interval"),
    "summary": ("summarize", "compare_to_baseline", "paired", "curve_bands", "select"),
}
_HOME = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = [name for names in _EXPORTS.values() for name in names]


def __getattr__(name):
    module = _HOME.get(name)
    if module is None:
        raise AttributeError(f"module 'u2dmarkov.results' has no attribute {name!r}")
    value = getattr(import_module(f".{module}", __name__), name)
    globals()[name] = value             # later lookups skip this function
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
