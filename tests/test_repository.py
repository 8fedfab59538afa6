"""The repository stands alone, and its documentation names only things that exist.

* No tracked file refers to anything outside the repository: the design notes and the paper
  the project was started from, or absolute paths of the machine it was written on.  What a
  reader needs of them is in ``docs/`` (model, errata, decisions, data dictionary).
* Every ``u2dmarkov.<module>.<name>`` that ``docs/*.md`` names imports; every test it cites
  (``tests/<file>.py::<test>``) and every repository path it names exists; every link
  between the pages lands on a heading.
* The errata are numbered 1-9 and nothing cites an erratum outside that range.
* The data dictionary ``docs/data.md`` lists exactly the columns of every table under
  ``figures/``, and the keys of ``report.json``.

The Sphinx build (``.ci/run``) checks the same links again, with the rendered API.
"""
from __future__ import annotations

import ast
import csv
import gzip
import importlib
import io
import json
import os
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

#: References to places outside the repository.  The patterns are spelled in pieces so that
#: this file does not match them itself.
OUTSIDE = re.compile("|".join([
    r"\.\./" + "shared",                      # the folder the design notes and paper came in
    r"\bshared/" + "paper",
    r"\b" + "DESIGN" + r"(?:\.md|\s*§)",      # the founding design notes, by name
    r"(?<![\w.~])/" + "work" + r"/",           # absolute paths of the development machine
]))

#: Tracked files that still referred outside the repository when this test was written.
#: Their owners are replacing those references by ``docs/`` ones at the same time; once
#: they are merged, ``test_outside_reference_exemptions_are_still_needed`` names every
#: entry to delete here.  Nothing may be added to this list.
KNOWN_OUTSIDE_REFERENCES = frozenset({
})

#: Files that are not text (never scanned).
BINARY_SUFFIXES = (".png", ".jpg", ".gif", ".pdf", ".npz", ".gz", ".zip", ".whl", ".pyc")
#: Folders of generated or cached files, skipped when the tree is walked without git.
GENERATED_DIRS = {".git", "__pycache__", ".pytest_cache", ".hypothesis", "build", "dist",
                  "_build", "_autosummary", "quick"}

#: The nine errata, as docs/errata.md numbers them and the code cites them.
N_ERRATA = 9


# --------------------------------------------------------------------------- helpers
def tracked_files() -> list[str]:
    """Repository-relative paths of the tracked files (``git ls-files``), or, outside a git
    checkout (an unpacked sdist), of every file that is not generated."""
    if (ROOT / ".git").exists():
        try:
            out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, check=True,
                                 capture_output=True).stdout
            return sorted(p for p in out.decode("utf-8").split("\0") if p)
        except (OSError, subprocess.CalledProcessError):
            pass
    files = []
    for dirpath, dirnames, filenames in os.walk(ROOT):
        dirnames[:] = [d for d in dirnames
                       if d not in GENERATED_DIRS and not d.endswith(".egg-info")]
        files += [os.path.relpath(os.path.join(dirpath, f), ROOT) for f in filenames
                  if f != ".git"]         # a worktree's .git is a file
    return sorted(Path(f).as_posix() for f in files)


def text_of(rel: str) -> str | None:
    """The file's text, or ``None`` for a binary or missing file."""
    if rel.endswith(BINARY_SUFFIXES):
        return None
    try:
        data = (ROOT / rel).read_bytes()
    except OSError:               # tracked but deleted in the working tree
        return None
    if b"\0" in data[:8192]:
        return None
    return data.decode("utf-8", errors="replace")


def outside_references() -> dict[str, list[str]]:
    """``{file: ["line: text", ...]}`` of every tracked text file that refers outside."""
    found = {}
    for rel in tracked_files():
        text = text_of(rel)
        if text is None:
            continue
        hits = [f"{n}: {line.strip()[:100]}" for n, line in enumerate(text.splitlines(), 1)
                if OUTSIDE.search(line)]
        if hits:
            found[rel] = hits
    return found


def doc_pages() -> dict[str, str]:
    """``{name: text}`` of the Markdown pages of the documentation."""
    pages = {p.name: p.read_text(encoding="utf-8") for p in sorted(DOCS.glob("*.md"))}
    assert pages, f"no documentation pages in {DOCS}"
    return pages


def slug(title: str) -> str:
    """GitHub-style heading anchor, as MyST (``myst_heading_anchors``) and GitHub make it."""
    return re.sub(r"[^\w\- ]", "", title.strip().lower()).replace(" ", "-")


def headings(text: str) -> list[tuple[int, str]]:
    """``(level, title)`` of the Markdown headings outside fenced code."""
    out, fenced = [], False
    for line in text.splitlines():
        if line.startswith("```"):
            fenced = not fenced
        elif not fenced and (m := re.match(r"(#{1,6})\s+(.*\S)", line)):
            out.append((len(m.group(1)), m.group(2)))
    return out


def resolve(dotted: str):
    """The object ``u2dmarkov.a.b.c`` names: the longest importable module prefix, then
    attributes.  Raises ``ImportError`` / ``AttributeError`` if it does not exist."""
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ModuleNotFoundError:
            continue
        for attr in parts[k:]:
            obj = getattr(obj, attr)
        return obj
    raise ImportError(f"no module in {dotted!r}")


def functions_in(rel: str) -> set[str]:
    """Names of the top-level functions of a test file."""
    tree = ast.parse((ROOT / rel).read_text(encoding="utf-8"))
    return {n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))}




def sections(text: str, level: int = 3) -> list[tuple[str, str]]:
    """``(heading, body)`` of the sections of one heading level."""
    parts = re.split(rf"^{'#' * level} (.*)$", text, flags=re.M)
    return list(zip(parts[1::2], parts[2::2]))


def documented_columns(body: str) -> set[str]:
    """The names in backticks in the first cell of each table row of a section."""
    names = set()
    for line in body.splitlines():
        if line.startswith("|") and not re.match(r"\|\s*-", line):
            first = line.split("|")[1]
            names.update(re.findall(r"`([^`]+)`", first))
    return names


def read_header(path: Path) -> list[str]:
    """The header line of a CSV or gzip CSV."""
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt", encoding="utf-8", newline="") as fh:
        return next(csv.reader(io.StringIO(fh.readline())))


def table_stem(name: str) -> str:
    return re.sub(r"\.(csv(\.gz)?|json|md|npz)$", "", name)


# --------------------------------------------------------------------------- the repository
def test_no_file_refers_outside_the_repository():
    found = outside_references()
    new = {f: found[f] for f in sorted(set(found) - KNOWN_OUTSIDE_REFERENCES)}
    assert not new, ("these files refer to places outside the repository; point them at "
                     "docs/ (e.g. 'docs/errata.md, erratum 2') instead:\n"
                     + "\n".join(f"{f}:{hit}" for f, hits in new.items() for hit in hits))


def test_outside_reference_exemptions_are_still_needed():
    found = outside_references()
    stale = sorted(KNOWN_OUTSIDE_REFERENCES - set(found))
    assert not stale, ("no longer refer outside the repository: delete them from "
                       f"KNOWN_OUTSIDE_REFERENCES in {Path(__file__).name}: {stale}")


def test_outside_pattern_catches_what_it_should():
    # "|" is removed before matching, so that this file does not match its own examples
    bad = [s.replace("|", "") for s in ("see ..|/shared/DES|IGN.md", "DES|IGN.md §2",
                                        "(DES|IGN §2.3)", "open('/wo|rk/x/y.txt')",
                                        "sha|red/paper/000.txt")]
    good = ["docs/errata.md, erratum 2", "the network/work/ folder", "homework/",
            "trajectory design", "docs/decisions.md#d13-the-multi-agent-dqn"]
    assert all(OUTSIDE.search(s) for s in bad)
    assert not any(OUTSIDE.search(s) for s in good)


# --------------------------------------------------------------------------- the documentation
def test_docs_name_only_objects_that_exist():
    missing = []
    for page, text in doc_pages().items():
        names = set(re.findall(r"\(#(u2dmarkov(?:\.\w+)+)\)", text))        # API links
        names |= set(re.findall(r"`(u2dmarkov(?:\.\w+)+)`", text))           # code spans
        # index.md: a table of contents; timings.md: generated by analysis.timing
        assert names or page in ("index.md", "timings.md"), f"{page} names no u2dmarkov object"
        for name in sorted(names):
            try:
                resolve(name)
            except (ImportError, AttributeError) as exc:
                missing.append(f"{page}: {name} ({exc})")
    assert not missing, "docs name objects that do not exist:\n" + "\n".join(missing)


def test_docs_cite_only_tests_that_exist():
    missing, n = [], 0
    for page, text in doc_pages().items():
        for rel, func in re.findall(r"`(tests/[\w/]+\.py)::(\w+)`", text):
            n += 1
            if not (ROOT / rel).is_file():
                missing.append(f"{page}: {rel} does not exist")
            elif func not in functions_in(rel):
                missing.append(f"{page}: {rel} has no test {func}")
    assert n > 50, f"expected the decisions and errata to cite their tests, found {n}"
    assert not missing, "\n".join(missing)


def test_docs_name_only_paths_that_exist():
    missing = []
    for page, text in doc_pages().items():
        for rel in re.findall(r"`((?:analysis|docs|figures|tests|u2dmarkov)/[\w./-]+)`", text):
            if rel.startswith("figures/quick") or "<" in rel:
                continue                 # written by a run, not committed
            if not (ROOT / rel.rstrip("/")).exists():
                missing.append(f"{page}: {rel}")
    assert not missing, "docs name paths that do not exist:\n" + "\n".join(missing)


def test_links_between_pages_land_on_headings():
    pages = doc_pages()
    anchors = {name: {slug(t) for _, t in headings(text)} for name, text in pages.items()}
    broken = []
    for page, text in pages.items():
        for target, anchor in re.findall(r"\]\(([\w-]*\.md)?#([\w-]+)\)", text):
            doc = target or page
            if anchor.startswith("u2dmarkov"):
                continue                 # an API link (test_docs_name_only_objects_that_exist)
            if doc not in anchors or anchor not in anchors[doc]:
                broken.append(f"{page}: {doc}#{anchor}")
        for target in re.findall(r"\]\(([\w-]+\.(?:md|rst))\)", text):
            if not (DOCS / target).is_file():
                broken.append(f"{page}: {target}")
    assert not broken, "links to missing pages or headings:\n" + "\n".join(broken)


def test_slug_matches_the_heading_anchors_sphinx_makes():
    assert slug("Erratum 1: Proposition 1 is an approximation") == \
        "erratum-1-proposition-1-is-an-approximation"
    assert slug("D20: Tests of the trajectory propositions and of Fig. 8") == \
        "d20-tests-of-the-trajectory-propositions-and-of-fig-8"


def test_errata_are_numbered_one_to_nine():
    text = (DOCS / "errata.md").read_text(encoding="utf-8")
    numbers = [int(m.group(1)) for level, title in headings(text)
               if level == 2 and (m := re.match(r"Erratum (\d+):", title))]
    assert numbers == list(range(1, N_ERRATA + 1))
    cited = []
    for rel in tracked_files():
        body = text_of(rel)
        if body is None:
            continue
        cited += [(rel, int(n)) for n in re.findall(r"\berratum\s+(\d+)", body, flags=re.I)]
    assert cited, "nothing cites an erratum"
    assert all(1 <= n <= N_ERRATA for _, n in cited), \
        [c for c in cited if not 1 <= c[1] <= N_ERRATA]


# --------------------------------------------------------------------------- the data dictionary
def _dictionary() -> dict[str, set[str]]:
    """``{table stem: documented columns}`` from the ``###`` sections of docs/data.md."""
    out = {}
    for heading, body in sections((DOCS / "data.md").read_text(encoding="utf-8")):
        cols = documented_columns(body)
        for name in re.findall(r"`([^`]+)`", heading):
            out[table_stem(name)] = cols
    return out


def _figure_tables() -> list[Path]:
    tables = sorted((ROOT / "figures").glob("*.csv")) + sorted((ROOT / "figures").glob("*.csv.gz"))
    assert tables, "no tables under figures/"
    return tables


@pytest.mark.parametrize("path", _figure_tables(), ids=lambda p: p.name)
def test_data_dictionary_lists_exactly_the_columns(path):
    dictionary = _dictionary()
    stem = table_stem(path.name)
    assert stem in dictionary, f"docs/data.md has no section for {path.name}"
    header = read_header(path)
    assert len(header) == len(set(header)), f"{path.name} repeats a column: {header}"
    undocumented = [c for c in header if c not in dictionary[stem]]
    stale = sorted(dictionary[stem] - set(header))
    assert not undocumented and not stale, (
        f"docs/data.md, section {stem}: columns of {path.name} not documented: "
        f"{undocumented}; documented but not in the file: {stale}")


def test_data_dictionary_lists_the_report_keys():
    path = ROOT / "figures" / "report.json"
    keys = set().union(*(v.keys() for v in json.loads(path.read_text(encoding="utf-8"))))
    assert keys == _dictionary()["report"]


# --------------------------------------------------------------------------- quoted numbers
def _mode(change=None, method="exact"):
    import numpy as np

    import u2dmarkov as um
    uav, dev = np.array([-150.0, -100.0, 100.0]), np.array([-350.0, -150.0, 0.0])
    return um.mode_probabilities(uav, dev, um.Params(**(change or {})), method)


def _outage_above_device():
    import u2dmarkov as um
    return um.outage_total([-350.0, -150.0, 100.0], [-350.0, -150.0, 0.0])


def _absorption_example():
    import u2dmarkov as um
    r = um.absorption([[0.3, 0.6]], [[0.1, 0.2]], 1)
    return (r.u2d[1], r.cellular[1], r.failed[1], r.failed[0])


#: Numbers docs/errata.md quotes that the library recomputes in well under a second:
#: ``(quoted text, the numbers it states, what computes them, tolerance)``.  The mode
#: probabilities are held to 1e-8, the accuracy of the mode-selection integral
#: (tests/test_transmission.py, INTEGRAL_TOL); the others to half a unit of the last
#: quoted digit.
QUOTED = [
    ("0.911718882757516", (0.911718882757516,), lambda: _mode()[:1], 1e-8),
    ("0.084342059618826", (0.084342059618826,), lambda: _mode()[1:], 1e-8),
    ("0.837175404968141", (0.837175404968141,), lambda: _mode(method="paper")[:1], 1e-8),
    ("0.158885537408202", (0.158885537408202,), lambda: _mode(method="paper")[1:], 1e-8),
    ("0.911198111572808 | 0.084725641285974", (0.911198111572808, 0.084725641285974),
     lambda: _mode({"fading": "power"}), 1e-8),
    ("0.8485 | 0.1367", (0.8485, 0.1367), lambda: _mode({"rice_k_db": 0.0}), 5e-5),
    ("0.9117185 | 0.0843424", (0.9117185, 0.0843424),
     lambda: _mode({"rice_k_model": "height"}), 5e-8),
    ("24.941531628991836", (24.941531628991836,),
     lambda: (__import__("u2dmarkov").Params().delta_from_speed,), 1e-12),
    ("needs 5.413 m/s", (5.413,), lambda: (25.0 * 3 ** 0.5 / 8.0,), 5e-4),
    ("$P_{ts} = 1 - 6.6\\cdot10^{-16}$", (6.6e-16,), lambda: (_outage_above_device(),), 5e-18),
    ("UAV 1 is served and ends U2D with 0.6, cellular 0.2, failed\n0.2; UAV 0 is never served "
     "and fails with probability 1", (0.6, 0.2, 0.2, 1.0), _absorption_example, 1e-12),
]


@pytest.mark.parametrize("quoted, stated, compute, tol", QUOTED,
                         ids=[q[0][:24] for q in QUOTED])
def test_quoted_numbers_match_the_library(quoted, stated, compute, tol):
    text = (DOCS / "errata.md").read_text(encoding="utf-8")
    assert quoted in text, f"docs/errata.md no longer quotes {quoted!r}"
    got = tuple(float(v) for v in compute())
    assert len(got) == len(stated)
    assert all(abs(g - q) <= tol for g, q in zip(got, stated)), \
        f"docs/errata.md quotes {stated} for {quoted!r}; the library gives {got}"


# --------------------------------------------------------------------------- code on the pages
def python_blocks() -> list[tuple[str, int, str]]:
    """``(page, line, code)`` of every fenced ``python`` block of docs/*.md."""
    out = []
    for page, text in doc_pages().items():
        lines = text.splitlines()
        start = None
        for n, line in enumerate(lines):
            if start is None and line.strip() == "```python":
                start = n + 1
            elif start is not None and line.strip() == "```":
                out.append((page, start, "\n".join(lines[start:n])))
                start = None
    return out


#: Packages of optional extras (the ``rl`` extra: docs/pettingzoo.md) that a page's example
#: may import; without them the example is skipped, naming the package.
OPTIONAL_PACKAGES = ("torch", "supersuit", "stable_baselines3", "sb3_contrib", "torchrl")


def optional_imports(code) -> list:
    """The packages of :data:`OPTIONAL_PACKAGES` that ``code`` imports."""
    names = set()
    for node in ast.walk(ast.parse(code)):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names.add(node.module.split(".")[0])
    return sorted(names & set(OPTIONAL_PACKAGES))


@pytest.mark.parametrize("page, line, code", python_blocks(),
                         ids=[f"{p}:{n}" for p, n, _ in python_blocks()])
def test_python_examples_on_the_pages_run(page, line, code, capsys):
    """Every example a page shows runs against the current API: erratum 3's example still
    passed ``DQNConfig(discount=...)`` after the discount had moved to ``Params``.  (The
    numbers they print are checked where that is cheap and machine-independent: QUOTED.)
    An example of an optional extra is skipped where that extra is not installed."""
    for name in optional_imports(code):
        pytest.importorskip(name, reason=f"docs/{page}:{line} needs {name} (the rl extra)")
    exec(compile(code, f"docs/{page}:{line}", "exec"), {"__name__": "__docs__"})
    assert capsys.readouterr().out, f"docs/{page}:{line} prints nothing"


#: The committed results' budget (issue: "figures/ under 8 MB"), in bytes (10^6 per MB).
FIGURES_MAX_BYTES = 8_000_000


def test_figures_stay_under_their_size_budget():
    """Everything committed under figures/ (PNGs, tables, the learning runs' folders and
    caches; not figures/quick/, which runs write) fits the budget."""
    root = ROOT / "figures"
    if not (root / "REPORT.md").exists():
        pytest.skip("no figures/ in this tree")
    sizes = [p.stat().st_size for p in root.rglob("*")
             if p.is_file() and "quick" not in p.relative_to(root).parts]
    assert sum(sizes) < FIGURES_MAX_BYTES, f"figures/ holds {sum(sizes)} bytes"
