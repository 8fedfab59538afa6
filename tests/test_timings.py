"""Every time README.md and docs/ state is measured: one of the strings of the generated
docs/timings.json (``python3 -m analysis.timing --write``), never written by hand.

Exempt: docs/timings.md (the generated table), docs/decisions.md (a dated log of what was
measured when each decision was taken), docs/errata.md (the paper's model quantities, such as
a cycle's 8 s, not run times), and the output tables of the benchmark scripts: a line that
names its ``python3 -m analysis.bench_*`` script, and the rows of a table right after such
a line (not a row: the rows of the README's table of timings each name their script;
decision D41)."""
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TIMINGS = ROOT / "docs" / "timings.json"
EXEMPT_FILES = {"timings.md", "decisions.md", "errata.md"}
#: A time: a number (or a range of two) and a unit of time.
TIME = re.compile(r"(?<![\w.^$])~?(\d+(?:\.\d+)?(?:\s?[-–]\s?\d+(?:\.\d+)?)?)\s?"
                  r"(µs|ms|s|min|minutes?|seconds?|h|hours?)(?![\w^])")
BENCH = re.compile(r"analysis\.bench_\w+")


def stated_times(text):
    """``(line number, time as written)`` of every time in ``text`` that no benchmark script
    accounts for (module docstring)."""
    out, bench_table, new_paragraph = [], False, True
    for i, line in enumerate(text.splitlines(), 1):
        row = line.lstrip().startswith("|")
        if not line.strip():
            new_paragraph = True
            continue
        if BENCH.search(line):          # the script's own line (a row or a paragraph's)
            bench_table = bench_table or not row
            new_paragraph = False
            continue
        if row and bench_table:          # a table after a paragraph naming the script
            continue
        if not row and new_paragraph:
            bench_table = False
        new_paragraph = False
        for m in TIME.finditer(line):
            out.append((i, f"{m.group(1)} {m.group(2)}".replace("  ", " ")))
    return out


def measured():
    rows = json.loads(TIMINGS.read_text())["rows"]
    return {r[k] for r in rows.values() for k in ("cpu_stated", "wall_stated") if k in r}


def test_a_hand_written_time_is_found_and_a_benchmark_table_is_not():
    text = ("The quick job takes about 20 s (12 s CPU).\n\n"
            "Chain timings (`python3 -m analysis.bench_chain`):\n\n| N | time |\n|---|---|\n"
            "| 3 | 55 µs |\n\nThen a sweep took 1.2-1.5 h and 2.3 h.\n"
            "A sweep of $T_c t_f$ and 1e-6 m tolerances, 9(a) and 3 s).\n")
    assert stated_times(text) == [(1, "20 s"), (1, "12 s"), (9, "1.2-1.5 h"), (9, "2.3 h"),
                                  (10, "3 s")]


def test_the_timing_file_is_generated_with_its_machine():
    doc = json.loads(TIMINGS.read_text())
    assert doc["generated_by"] == "python3 -m analysis.timing --write"
    assert doc["machine"]["cpu"] and doc["machine"]["cores"] >= 1 and doc["commit"]
    assert "python3 -m analysis --quick" in doc["rows"]


@pytest.mark.parametrize("path", sorted(
    [ROOT / "README.md"] + [p for p in (ROOT / "docs").glob("*.md")
                            if p.name not in EXEMPT_FILES]), ids=lambda p: p.name)
def test_every_stated_time_is_a_measured_one(path):
    known = measured()
    bad = [(n, t) for n, t in stated_times(path.read_text()) if t not in known]
    assert not bad, (f"{path.name}: times not in docs/timings.json (measure them with "
                     f"`python3 -m analysis.timing --write` and quote its strings): {bad}")
