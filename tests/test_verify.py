"""``python3 -m analysis --verify``: a seeded sample of the stored results rerun and compared
exactly (analysis/verify.py, docs/decisions.md D42).

The folder checked is made here, as a user would make it: a tiny sweep (``u2dmarkov
sweep``) and a quick analysis (``python3 -m analysis --quick``) into a temporary folder;
then ``--verify --sample cheap`` (the CI sample) must find every item equal, and a planted
change (a sweep row one ulp off, a deleted training curve, a changed non-learning table)
must be reported with both values and exit status 1.  Never run against the committed ``figures/``.
"""
import csv
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from analysis import __main__ as repro_cli
from analysis import verify as V

ROOT = Path(__file__).resolve().parents[1]
#: Every kind of sweep algo but the slow references, N = 2 in a 100 m cell, C = 4: 18 runs.
TINY = """\
algos = ["dqn", "pg", "iql", "hover", "to-target", "coop-ascent"]
seeds = 2
topology_seeds = [0]
episodes = 4
max_cycles = 4
hidden = 0
exploitability = true
eval_every = 2
[cross]
n_subchannels = [1, 2]
[params]
n_uavs = 2
cell_radius = 100.0
"""


def _env():
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def _run(*argv, cwd=ROOT):
    """A command as a user types it -> (status, stdout, stderr); 10 minutes against hangs."""
    r = subprocess.run(list(argv), capture_output=True, text=True, cwd=cwd, env=_env(),
                       timeout=600)
    return r.returncode, r.stdout, r.stderr


def _verify(*argv):
    return _run(sys.executable, "-m", "analysis", "--verify", *argv)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """A results folder made as a user would: a tiny sweep in ``runs/tiny`` and the quick
    switching map and Fig. 8 (its cached DQN runs) beside it."""
    d = tmp_path_factory.mktemp("results")
    spec = d / "tiny.toml"
    spec.write_text(TINY)
    code, _, err = _run(sys.executable, "-m", "u2dmarkov", "sweep", str(spec), "--out",
                        str(d / "runs" / "tiny"), "--workers", "1")
    assert code == 0, err
    code, _, err = _run(sys.executable, "-m", "analysis", "--quick", "--with-learning",
                        "--only", "switching_map", "fig8_trajectory", "--out", str(d))
    assert code == 0, err
    spec.unlink()
    return d


def _algo(key):
    return re.match(r"(.+?)-t\d", key)[1]


def _lines(out):
    return [ln for ln in out.splitlines() if ln and not ln.startswith("verify")]


def _rewrite_csv(path, edit):
    rows = list(csv.reader(open(path, newline="")))
    edit(rows)
    with open(path, "w", newline="") as fh:
        csv.writer(fh, lineterminator="\n").writerows(rows)


def test_verify_finds_a_fresh_folder_equal_then_a_planted_change(folder, tmp_path):
    """The CI sample of a fresh folder: every item equal, exit 0, the JSON report; then a
    sweep row one ulp off, a deleted training curve and a changed non-learning value:
    each reported (with both values where there are two), exit 1."""
    code, out, err = _verify("--sample", "cheap", "--figures", str(folder), "--out",
                             str(tmp_path))
    assert code == 0, out + err
    report = json.loads((tmp_path / V.REPORT_FILE).read_text())
    assert report["status"] == 0 and report["sample"] == "cheap"
    checked = [i for i in report["items"] if i["status"] != "note"]
    assert checked and all(i["status"] == "equal" for i in checked)
    keys = {i["key"] for i in checked if i["where"] == "runs/tiny"}
    algos = sorted(_algo(k) for k in keys if "/" not in k)
    assert algos == sorted(["dqn", "pg", "iql", "hover", "to-target", "coop-ascent"])
    assert {k for k in keys if k.endswith("/curve.csv")} == \
        {f"{k}/curve.csv" for k in keys if "/" not in k and _algo(k) in ("dqn", "pg", "iql")}
    assert {i["where"] for i in checked} >= {"runs/tiny", "fig8_runs_quick",
                                             "switching_map (quick, seed 0)"}
    assert ("switching_map (quick, seed 0)", "report.json") in \
        {(i["where"], i["key"]) for i in checked}
    assert len(_lines(out)) == len(report["items"])
    assert "0 not equal" in out.splitlines()[-1]

    changed = tmp_path / "changed"
    shutil.copytree(folder, changed)
    hover = next(k for k in keys if k.startswith("hover"))
    old = {}

    def one_ulp(rows):
        col = rows[0].index("total_utility")
        (row,) = [r for r in rows if r[0] == hover]
        old["x"] = row[col]
        row[col] = repr(float(np.nextafter(float(row[col]), np.inf)))
    _rewrite_csv(changed / "runs" / "tiny" / "runs.csv", one_ulp)
    learner = next(k for k in keys if k.endswith("/curve.csv"))
    (changed / "runs" / "tiny" / "runs" / learner).unlink()

    def table(rows):
        col = rows[0].index("l_bd")
        old["l_bd"] = rows[3][col]
        rows[3][col] = repr(float(rows[3][col]) * 2)
    _rewrite_csv(changed / "switching_map.csv", table)

    code, out, err = _verify("--sample", "cheap", "--figures", str(changed))
    assert code == 1, out + err
    bad = [ln for ln in _lines(out) if "  DIFFERS" in ln or "  MISSING" in ln]
    assert len(bad) == 3, out
    ulp = repr(float(np.nextafter(float(old["x"]), np.inf)))
    assert f"runs/tiny  {hover}  DIFFERS  total_utility: committed {ulp}, rerun {old['x']}" in out
    assert f"runs/tiny  {learner}  MISSING" in out
    assert ("switching_map (quick, seed 0)  switching_map.csv  DIFFERS  l_bd: committed "
            f"{float(old['l_bd']) * 2!r}, rerun {old['l_bd']}  at row 3") in out
    assert "3 not equal" in out.splitlines()[-1]


def test_the_sample_is_seeded_and_covers_every_algo(folder):
    """Every algo of the folder at least once, the same rows for the same seed, others for
    another; --sample N takes N of each (all when fewer)."""
    plans = {s: V.plan(folder, 1, s) for s in range(6)}
    keys = {s: [r["key"] for r in p.sweeps[0][4]] for s, p in plans.items()}
    assert all({_algo(k) for k in ks} == {"dqn", "pg", "iql", "hover", "to-target",
                                                  "coop-ascent"} for ks in keys.values())
    assert keys[0] == [r["key"] for r in V.plan(folder, 1, 0).sweeps[0][4]]
    assert len({tuple(k) for k in keys.values()}) > 1
    big = V.plan(folder, 3, 0).sweeps[0][4]
    count = {a: sum(r["algo"] == a for r in big) for a in ("dqn", "hover")}
    assert count == {"dqn": 3, "hover": 2}
    assert V.plan(folder, 1, 0).tables == [("switching_map", True, 0)]


def test_provenance_columns_are_ignored_and_mixed_code_is_reported(folder, tmp_path):
    """Rows with provenance columns compare equal whatever those hold; a folder whose rows
    name two codes is one MIXED item."""
    from u2dmarkov.util.provenance import PROVENANCE_FIELDS

    d = tmp_path / "prov"
    shutil.copytree(folder / "runs", d / "runs")
    path = d / "runs" / "tiny" / "runs.csv"
    rows = list(csv.reader(open(path, newline="")))
    values = dict(zip(PROVENANCE_FIELDS, ["0.1", "abc", "False", "sha-one", "3", "cpu", "2",
                                          "blas", "0.6"]))
    for f in PROVENANCE_FIELDS:            # the sweep writes them (D40); older rows do not
        if f not in rows[0]:
            rows[0].append(f)
            for r in rows[1:]:
                r.append("")
    for r in rows[1:]:                     # another code and machine than this one
        for f, v in values.items():
            r[rows[0].index(f)] = v
    with open(path, "w", newline="") as fh:
        csv.writer(fh, lineterminator="\n").writerows(rows)
    items = V.verify(V.plan(d, "cheap"), emit=lambda it: None)
    assert [i for i in items if i.failed] == []
    (note,) = [i for i in items if i.key == "provenance"]
    assert note.status == "note" and "code_sha sha-one (18 rows)" in note.detail
    rows[1][rows[0].index("code_sha")] = "sha-two"
    with open(path, "w", newline="") as fh:
        csv.writer(fh, lineterminator="\n").writerows(rows)
    (mixed,) = [i for i in V.plan(d, "cheap").sweeps[0][5] if i.key == "provenance"]
    assert mixed.status == "MIXED" and "sha-two (1 rows)" in mixed.detail


def test_rows_and_caches_this_code_cannot_make_are_reported(folder, tmp_path):
    """A row whose run seed is not its identity's cannot be rerun; a cached run the analysis
    does not make (another number of episodes) is STALE; neither trains anything."""
    fixed = json.loads((folder / "runs" / "tiny" / "spec.json").read_text())["fixed"]
    header, body = V.read_table(folder / "runs" / "tiny" / "runs.csv")
    row = dict(zip(header, next(r for r in body if r[1] == "dqn")))
    assert V.one_run_spec(fixed, row).runs()[0].key == row["key"]
    with pytest.raises(ValueError, match="run seed"):
        V.one_run_spec(fixed, {**row, "run_seed": "12345"})
    with pytest.raises(ValueError, match="version"):
        V.one_run_spec({**fixed, "version": 99}, row)
    d = tmp_path / "stale"
    (d / "fig8_runs_quick").mkdir(parents=True)
    shutil.copy(next((folder / "fig8_runs_quick").glob("alone-*.csv")),
                d / "fig8_runs_quick" / "alone-e999-s0.csv")
    (item,) = V.verify(V.plan(d), emit=lambda it: None)
    assert item.status == "STALE" and item.failed


def test_bad_arguments_are_one_line_exit_2(tmp_path, capsys):
    """Bad values, options --verify does not read and its options without it, and a folder
    with nothing to check: one line, exit 2, before any work."""
    (tmp_path / "empty").mkdir()
    for argv, words in (
            (["--verify", "--sample", "0"], "--sample must be an integer >= 1"),
            (["--verify", "--sample", "x"], "or 'cheap' (the CI sample), got 'x'"),
            (["--verify", "--seed", "-1"], "--seed"),
            (["--verify", "--quick"], "--quick is not an option of --verify"),
            (["--verify", "--only", "fig9_maps"], "--only is not an option of --verify"),
            (["--sample", "2"], "--sample is an option of --verify only"),
            (["--figures", "figures"], "--figures is an option of --verify only"),
            (["--verify", "--figures", str(tmp_path / "none")], "no such folder"),
            (["--verify", "--figures", str(tmp_path / "empty")], "nothing to verify")):
        code = repro_cli.main(argv)
        err = capsys.readouterr().err.strip()
        assert code == 2 and err.startswith("python3 -m analysis: error: ") and words in err, \
            (argv, err)
        assert len(err.splitlines()) == 1


def test_cells_are_equal_as_written_or_as_the_same_float():
    """Exactly: the same text, or the same float (formatting aside); not a tolerance."""
    assert V.same_cell("1", "1.0") and V.same_cell("", "nan") and V.same_cell("True", "True")
    assert not V.same_cell("0.30000000000000004", "0.3")
    assert not V.same_cell("1e-300", "0") and not V.same_cell("True", "1")
    a = (["x", "seconds"], [["1", "2"]])
    assert V.first_difference(a, (["x", "seconds"], [["1", "3"]]), ignore=["seconds"]) is None
    assert V.first_difference(a, (["x"], [["1"]])) == ("header", "columns", "x,seconds", "x")
    assert V.first_difference(a, (["x", "seconds"], [])) == ("table", "rows", "1", "0")


def test_an_outside_learners_row_from_another_machine_is_a_note_not_a_difference():
    """SB3 rows (D43) are compared only where they were computed: another CPU is a note."""
    from analysis.verify import _other_machine
    from u2dmarkov.util.provenance import provenance

    here = provenance()
    row = {"algo": "ppo", "cpu": here["cpu"], "blas": here["blas"]}
    assert _other_machine(row) is None
    assert _other_machine({**row, "algo": "dqn", "cpu": "another CPU"}) is None
    note = _other_machine({**row, "cpu": "another CPU"})
    assert "D43" in note and "'another CPU'" in note
