"""``python3 -m analysis``: --only, --quick, default folders, missing modules, one merged
report per folder (partial runs never drop verdicts; learning verdicts recomputed from the
stored tables), and REPORT.md as valid GitHub-flavoured Markdown."""
import json
import re
import sys
import types
from pathlib import Path

import pandas as pd
import pytest

from analysis import __main__ as repro_cli
from analysis import registry
from analysis.common import Verdict, markdown_cell, run_label, write_report

FIGURES = Path(__file__).resolve().parents[1] / "figures"


def run(argv, capsys):
    """``python3 -m analysis`` with ``argv`` -> (status, stdout, stderr)."""
    try:
        code = repro_cli.main(argv)
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def fake_module(name, verdicts, stored=None, learning=False):
    """A registered fake analysis ``name`` backed by a module in ``sys.modules``; its
    ``main`` returns ``verdicts()`` and records its calls; ``from_stored`` (learning) reads
    ``<name>.csv`` from the folder."""
    mod = types.ModuleType(f"analysis.{name}")
    mod.calls = []

    def main(out_dir=None, quick=False, seed=0):
        mod.calls.append((out_dir, quick, seed))
        return verdicts()

    def from_stored(out_dir=None, quick=False):
        df = pd.read_csv(Path(out_dir) / f"{name}.csv")        # FileNotFoundError if absent
        return [Verdict(f"{name} recomputed", "holds", {"rows": len(df)})], [f"{name}.csv"]

    mod.main = main
    if learning:
        mod.from_stored = from_stored
    sys.modules[mod.__name__] = mod
    return registry.Analysis(name, mod.__name__, f"fake {name}", learning=learning), mod


@pytest.fixture
def fakes(monkeypatch):
    """Two fake analyses and one fake learning analysis, registered."""
    made = {}
    for name, learning in (("fake_a", False), ("fake_b", False), ("fake_l", True)):
        entry, mod = fake_module(name, lambda n=name: [Verdict(f"claim of {n}", "holds",
                                                               {"x": 1.0})],
                                 learning=learning)
        made[name] = (entry, mod)
    monkeypatch.setattr(registry, "ANALYSES", tuple(e for e, _ in made.values()))
    yield {k: m for k, (_, m) in made.items()}
    for name in made:
        sys.modules.pop(f"analysis.{name}", None)


def test_reproduce_only_and_report(tmp_path, capsys, fakes):
    """--only runs the chosen analysis and writes REPORT.md with its timing and its run."""
    code, out, _ = run(["--only", "fake_a", "--quick", "--seed", "4",
                        "--out", str(tmp_path)], capsys)
    assert code == 0 and fakes["fake_a"].calls == [(str(tmp_path), True, 4)]
    report = (tmp_path / "REPORT.md").read_text()
    assert "| fake_a | claim of fake_a | **holds** | x = 1 |  | quick, seed 4, " in report
    assert "| fake_a | " in report.split("| analysis (this run) | seconds |")[1]
    (v,) = json.loads((tmp_path / "report.json").read_text())
    assert v["analysis"] == "fake_a" and v["run"]["mode"] == "quick" and v["run"]["seed"] == 4
    assert re.fullmatch(r"\d{4}-\d\d-\d\d", v["run"]["date"])
    from u2dmarkov.util.provenance import provenance as code

    p = code()                                      # recorded by the code, never by hand
    assert {k: v["run"][k] for k in ("u2dmarkov", "code_sha", "python", "cpu", "numpy",
                                     "blas", "numba")} == \
        {k: p[k] for k in ("u2dmarkov", "code_sha", "python", "cpu", "numpy", "blas",
                           "numba")}
    assert (v["run"]["commit"] or "unknown").split("+")[0] == p["commit"]


def test_a_verdict_from_rows_of_mixed_commits_says_so(tmp_path, capsys, monkeypatch):
    """An analysis that reads runs-table rows computed by two commits: its verdicts' run
    names both, and REPORT.md says MIXED CODE."""
    import pandas as pd

    from analysis import common

    def verdicts():
        common.note_tables(pd.DataFrame({"commit": ["aaaaaaaaaaaa", "bbbbbbbbbbbb"],
                                         "dirty": pd.array([False, False], dtype="boolean")}))
        return [Verdict("mixed claim", "holds", {"x": 1.0})]

    entry, _ = fake_module("fake_m", verdicts, learning=True)
    monkeypatch.setattr(registry, "ANALYSES", (entry,))
    try:
        assert run(["--only", "fake_m", "--out", str(tmp_path)], capsys)[0] == 0
    finally:
        sys.modules.pop("analysis.fake_m", None)
    (v,) = json.loads((tmp_path / "report.json").read_text())
    assert v["run"]["tables"] == ["aaaaaaaaaaaa", "bbbbbbbbbbbb"]
    assert "MIXED CODE: its rows were computed by 2 commits (aaaaaaaaaaaa, bbbbbbbbbbbb)" \
        in (tmp_path / "REPORT.md").read_text()


def test_partial_runs_merge_instead_of_replacing(tmp_path, capsys, fakes):
    """--only A then --only B: the report holds both, A labelled with its own run; rerunning
    A replaces A's verdicts only."""
    assert run(["--only", "fake_a", "--seed", "1", "--out", str(tmp_path)], capsys)[0] == 0
    assert run(["--only", "fake_b", "--seed", "2", "--out", str(tmp_path)], capsys)[0] == 0
    got = json.loads((tmp_path / "report.json").read_text())
    assert [(v["analysis"], v["run"]["seed"]) for v in got] == [("fake_a", 1), ("fake_b", 2)]
    assert "Kept from earlier runs: fake_a." in (tmp_path / "REPORT.md").read_text()
    assert run(["--only", "fake_a", "--seed", "3", "--out", str(tmp_path)], capsys)[0] == 0
    got = json.loads((tmp_path / "report.json").read_text())
    assert [(v["analysis"], v["run"]["seed"]) for v in got] == [("fake_a", 3), ("fake_b", 2)]


def test_full_run_recomputes_learning_verdicts_from_stored_tables(tmp_path, capsys, fakes):
    """Without --with-learning, a learning analysis is not run, but its verdicts are
    recomputed from its stored table in the folder, labelled with the run that produced
    the table; without a table its earlier verdicts stay."""
    assert run(["--with-learning", "--seed", "5", "--out", str(tmp_path)], capsys)[0] == 0
    assert len(fakes["fake_l"].calls) == 1
    (tmp_path / "fake_l.csv").write_text("a\n1\n2\n3\n")
    code, out, err = run(["--out", str(tmp_path)], capsys)           # a full non-learning run
    assert code == 0 and len(fakes["fake_l"].calls) == 1            # not trained again
    got = {v["analysis"]: v for v in json.loads((tmp_path / "report.json").read_text())}
    assert set(got) == {"fake_a", "fake_b", "fake_l"}
    lv = got["fake_l"]
    assert lv["claim"] == "fake_l recomputed" and lv["numbers"] == {"rows": 3}
    assert lv["run"]["seed"] == 5 and lv["run"]["from"] == "fake_l.csv"   # the table's run
    assert "recomputed" in run_label(lv["run"]) and "fake_l.csv" in run_label(lv["run"])
    assert "Recomputed from the stored tables in this folder (no re-training): fake_l" in \
        (tmp_path / "REPORT.md").read_text()
    (tmp_path / "fake_l.csv").unlink()
    assert run(["--out", str(tmp_path)], capsys)[0] == 0
    got = {v["analysis"]: v for v in json.loads((tmp_path / "report.json").read_text())}
    assert got["fake_l"]["claim"] == "fake_l recomputed"              # kept, not dropped


def test_quick_reproduce_never_overwrites_the_full_figures(tmp_path, capsys, monkeypatch,
                                                           fakes):
    """Without --out, --quick writes to FIGURES_DIR/quick and a full run to FIGURES_DIR."""
    import analysis.common as common

    monkeypatch.setattr(common, "FIGURES_DIR", tmp_path)
    assert run(["--only", "fake_a", "--quick"], capsys)[0] == 0
    assert run(["--only", "fake_a"], capsys)[0] == 0
    assert [c[0] for c in fakes["fake_a"].calls] == [str(tmp_path / "quick"), str(tmp_path)]
    assert (tmp_path / "quick" / "REPORT.md").exists() and (tmp_path / "REPORT.md").exists()


def test_reproduce_missing_module_is_reported(tmp_path, capsys, monkeypatch):
    entry = registry.Analysis("ghost", "analysis.ghost_module_xyz", "missing")
    monkeypatch.setattr(registry, "ANALYSES", (entry,))
    code, out, err = run(["--only", "ghost", "--out", str(tmp_path)], capsys)
    assert code == 1
    assert "not available" in out and "Traceback" not in err
    assert "ghost" in (tmp_path / "REPORT.md").read_text()


def test_bad_out_is_one_line_exit_2_before_any_work(tmp_path, capsys, fakes):
    f = tmp_path / "file"
    f.write_text("x")
    code, _, err = run(["--only", "fake_a", "--out", str(f)], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "is a file" in err
    assert fakes["fake_a"].calls == []


def test_help_and_list(capsys):
    code, out, _ = run(["--help"], capsys)
    assert code == 0 and "python3 -m analysis" in out
    code, out, _ = run(["--list"], capsys)
    assert code == 0 and all(name in out for name in registry.names())


def test_unknown_analysis_is_one_line_exit_2(capsys):
    code, _, err = run(["--only", "no_such_analysis"], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_registry_select_order_and_learning():
    assert [a.name for a in registry.select(["switching_map", "fig9_maps"])] == \
        ["fig9_maps", "switching_map"]
    assert not any(a.learning for a in registry.select())
    assert any(a.learning for a in registry.select(with_learning=True))


def test_every_learning_analysis_recomputes_from_stored_tables():
    import importlib

    for a in registry.ANALYSES:
        if a.learning:
            assert callable(getattr(importlib.import_module(a.module), "from_stored")), a.name


# --------------------------------------------------------------------------- Markdown
def _split_row(line):
    """Cells of a GFM table row: split on pipes not escaped by a backslash."""
    inner = line.strip()[1:-1]
    return [c.strip() for c in re.split(r"(?<!\\)\|", inner)]


def check_gfm_report(path):
    """Render ``path`` with markdown-it-py (GFM tables) and check every table: each source
    row has as many cells as the header, the rendered rows match, every link is one figure
    (text == target) that exists beside the report.  Returns the rendered body rows of the
    verdict table as lists of cell texts."""
    from markdown_it import MarkdownIt

    text = path.read_text(encoding="utf-8")
    lines = text.splitlines()
    tables, i = [], 0
    while i < len(lines):
        if lines[i].startswith("|") and i + 1 < len(lines) and re.fullmatch(
                r"\|(\s*:?-+:?\s*\|)+", lines[i + 1].strip()):
            j = i
            while j < len(lines) and lines[j].startswith("|"):
                j += 1
            tables.append(lines[i:j])
            i = j
        else:
            i += 1
    assert tables, "no table"
    for t in tables:
        n = len(_split_row(t[0]))
        assert all(len(_split_row(r)) == n for r in t[2:]), [r for r in t[2:]
                                                               if len(_split_row(r)) != n]
    tokens = MarkdownIt("commonmark").enable("table").parse(text)
    rendered, row, cell = [], None, None
    for tok in tokens:
        if tok.type == "tr_open":
            row = []
        elif tok.type in ("td_open", "th_open"):
            cell = []
        elif tok.type == "inline" and cell is not None:
            cell.append(tok)
        elif tok.type in ("td_close", "th_close"):
            row.append(cell)
            cell = None
        elif tok.type == "tr_close":
            rendered.append(row)
    n_rows = sum(len(t) - 1 for t in tables)            # header + body rows, no separator
    assert len(rendered) == n_rows
    verdict_rows = []
    for r in rendered:
        texts = []
        for c in r:
            children = [ch for tok in c for ch in (tok.children or [])]
            for k, ch in enumerate(children):
                if ch.type == "link_open":
                    href = ch.attrs["href"]
                    assert children[k + 1].type == "text" and children[k + 1].content == href
                    assert (path.parent / href).is_file(), href
            texts.append("".join(ch.content for ch in children if ch.type in ("text",
                                                                             "code_inline")))
        verdict_rows.append(texts)
    return verdict_rows


def test_report_is_valid_gfm_with_one_link_per_figure(tmp_path):
    """Cells with pipes, '<' and several figures render as intended."""
    for f in ("a.png", "b.png"):
        (tmp_path / f).write_bytes(b"png")
    vs = [Verdict("max |z| <= 4 | really", "holds", {"range |x|": "[0 | 1]", "n": 3},
                  "a.png, b.png", analysis="x|y", run={"mode": "full", "seed": 0,
                                                     "date": "2026-01-01", "commit": "abc"}),
          Verdict("no figure", "fails", {})]
    write_report(vs, tmp_path, header="header | with a pipe")
    rows = check_gfm_report(tmp_path / "REPORT.md")
    header, first, second = rows[0], rows[1], rows[2]
    assert header == ["analysis", "claim", "verdict", "numbers", "figure", "run"]
    assert first[:4] == ["x|y", "max |z| <= 4 | really", "holds", "range |x| = [0 | 1]; n = 3"]
    assert first[4] == "a.png, b.png"                        # two links, one per figure
    assert first[5] == "full, seed 0, 2026-01-01, commit abc"
    assert second[2] == "fails" and second[5] == "unknown"
    assert markdown_cell("a|b") == "a\\|b"


def test_committed_report_is_valid_gfm_and_consistent():
    """figures/REPORT.md renders as GFM tables, every row as many cells as the header, every
    figure link exists; its rows are report.json's verdicts, each with the run behind it."""
    rows = check_gfm_report(FIGURES / "REPORT.md")
    verdicts = json.loads((FIGURES / "report.json").read_text())
    body = [r for r in rows if r and r[0] not in ("analysis", "analysis (this run)")]
    body = body[:len(verdicts)]
    assert [r[1] for r in body] == [v["claim"] for v in verdicts]
    assert [r[2] for r in body] == [v["verdict"] for v in verdicts]
    assert all(v["analysis"] in registry.names() for v in verdicts)
    assert all(v["run"].get("mode") == "full" for v in verdicts)
    committed = {v["analysis"] for v in verdicts}
    assert committed | set(registry.NOT_COMMITTED) == set(registry.names())
    assert not committed & set(registry.NOT_COMMITTED)


def test_an_analysis_not_committed_yet_has_no_full_run_in_figures():
    """registry.NOT_COMMITTED names only analyses whose committed runs are incomplete: once a
    sweep folder holds every run of its spec, the entry must go (and its verdicts come)."""
    from u2dmarkov.runs.spec import load_spec

    for name in registry.NOT_COMMITTED:
        spec = load_spec(FIGURES.parent / "analysis" / "specs" / f"{name}.toml")
        runs = FIGURES / "runs" / name / "runs.csv"
        have = (len(runs.read_text().splitlines()) - 1) if runs.is_file() else 0
        assert have < len(spec.runs()), f"{name}: all runs committed; remove it from NOT_COMMITTED"
