"""What computed a result: the code and the machine, recorded by the code, never by hand.

:func:`provenance` describes the running process once (it is cached): the package version;
the git commit of the checkout the package was imported from, with a *dirty* flag for
uncommitted changes to tracked files (``"unknown"`` / ``None`` for an installed package or
where git is not available); a hash of the package's own source files, which names the
code exactly in either case; and the platform -- Python, the CPU model, NumPy with its BLAS
library and the kernel it chose for this CPU (threadpoolctl), numba.

Every row of a sweep's ``runs.csv`` and every entry of a report carries these fields
(``docs/data.md``), so that a table whose rows come from different code says so.

Examples
--------
>>> p = provenance()
>>> sorted(p) == sorted(PROVENANCE_FIELDS)
True
>>> len(p["code_sha"])
12
"""
from __future__ import annotations

import functools
import hashlib
import platform
import subprocess
from pathlib import Path

from .version import __version__

__all__ = ["PROVENANCE_FIELDS", "provenance", "source_hash", "git_state", "blas_kernel",
           "cpu_model", "code_label"]

#: The fields of :func:`provenance`, in the order the tables write them.
PROVENANCE_FIELDS = ("u2dmarkov", "commit", "dirty", "code_sha", "python", "cpu", "numpy",
                     "blas", "numba")
#: Seconds a git query may take before the commit is recorded as unknown.
GIT_TIMEOUT = 10.0

_PACKAGE = Path(__file__).resolve().parents[1]


def code_label(commit, dirty) -> str:
    """One name for the code of a result: ``commit``, ``commit+dirty`` for a changed tree,
    ``"unknown"`` where no commit is recorded.  ``dirty`` may be a bool, its text
    (``"True"``, as ``runs.csv`` holds it) or missing (None, NA, empty).

    Examples
    --------
    >>> code_label("abc123", True), code_label("abc123", "False"), code_label("", None)
    ('abc123+dirty', 'abc123', 'unknown')
    """
    text = commit if isinstance(commit, str) and commit else "unknown"
    return text + ("+dirty" if str(dirty) == "True" else "")


def source_hash(package=_PACKAGE) -> str:
    """SHA-256 (first 12 hex digits) of the package's ``.py`` files, by relative path and
    content: the same code gives the same hash whether it runs from a checkout, a wheel
    or a dirty tree."""
    h = hashlib.sha256()
    for path in sorted(Path(package).rglob("*.py")):
        h.update(path.relative_to(package).as_posix().encode("utf-8") + b"\0")
        h.update(path.read_bytes() + b"\0")
    return h.hexdigest()[:12]


def git_state(package=_PACKAGE, paths=None):
    """``(commit, dirty)`` of the git checkout holding ``package``: the short commit and
    whether the tracked files under ``paths`` (default: the package itself) differ from it
    -- untracked files and the rest of the checkout (docs, figures) do not count;
    ``("unknown", None)`` outside a checkout, e.g. for an installed wheel, or without
    git."""
    def git(*args):
        return subprocess.run(["git", "-C", str(package), *args], capture_output=True,
                              text=True, timeout=GIT_TIMEOUT)
    try:
        top = git("rev-parse", "--show-toplevel")
        if top.returncode != 0 or Path(top.stdout.strip()).resolve() != Path(package).parent:
            return "unknown", None                 # not the package's own checkout
        head = git("rev-parse", "--short=12", "HEAD")
        status = git("status", "--porcelain", "--untracked-files=no", "--",
                     *[str(p) for p in (paths or (package,))])
    except (OSError, subprocess.SubprocessError):
        return "unknown", None
    if head.returncode != 0 or status.returncode != 0:
        return "unknown", None
    return head.stdout.strip(), bool(status.stdout.strip())


def blas_kernel() -> str:
    """NumPy's BLAS library, its version and the kernel it picked for this CPU, e.g.
    ``"openblas 0.3.31 Haswell"`` (threadpoolctl); ``"unknown"`` if it cannot tell."""
    import numpy  # noqa: F401  (loads the BLAS library threadpoolctl inspects)
    try:
        import threadpoolctl

        info = [i for i in threadpoolctl.threadpool_info() if i.get("user_api") == "blas"]
    except Exception:  # noqa: BLE001 -- provenance never fails the computation
        return "unknown"
    if not info:
        return "unknown"
    first = next((i for i in info if "numpy" in str(i.get("filepath", ""))), info[0])
    parts = [first.get("internal_api"), first.get("version"), first.get("architecture")]
    return " ".join(str(p) for p in parts if p)


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``; ``platform.processor()`` elsewhere)."""
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8",
                                                     errors="replace").splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


@functools.lru_cache(maxsize=1)
def provenance() -> dict:
    """The provenance of results computed by this process (module docstring): a dict of
    :data:`PROVENANCE_FIELDS`, computed once."""
    import numba
    import numpy

    commit, dirty = git_state()
    return {"u2dmarkov": __version__, "commit": commit, "dirty": dirty,
            "code_sha": source_hash(), "python": platform.python_version(),
            "cpu": cpu_model(), "numpy": numpy.__version__, "blas": blas_kernel(),
            "numba": numba.__version__}
