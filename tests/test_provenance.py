"""Provenance recorded by the code (u2dmarkov.util.provenance): the commit, the dirty flag,
the source hash and the platform, each checked against a situation built for it."""
import os
import shutil
import subprocess
import sys

import pytest

from u2dmarkov.util import provenance as P

needs_git = pytest.mark.skipif(shutil.which("git") is None, reason="git is not installed")


def _package(root):
    pkg = root / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("X = 1\n")
    (pkg / "sub" / "m.py").write_text("Y = 2\n")
    return pkg


def test_fields_and_types():
    p = P.provenance()
    assert list(p) == list(P.PROVENANCE_FIELDS)
    assert p["u2dmarkov"] == __import__("u2dmarkov").__version__
    assert p["dirty"] in (True, False, None) and isinstance(p["commit"], str)
    assert all(isinstance(p[k], str) and p[k] for k in ("code_sha", "python", "cpu",
                                                         "numpy", "blas", "numba"))


def test_source_hash_names_the_code(tmp_path):
    pkg = _package(tmp_path)
    h = P.source_hash(pkg)
    assert len(h) == 12 and P.source_hash(pkg) == h
    (pkg / "sub" / "m.py").write_text("Y = 3\n")
    assert P.source_hash(pkg) != h
    (pkg / "sub" / "m.py").write_text("Y = 2\n")
    assert P.source_hash(pkg) == h
    (pkg / "notes.txt").write_text("not code")            # only .py files count
    assert P.source_hash(pkg) == h
    (pkg / "sub" / "m.py").rename(pkg / "n.py")           # the path counts, not only bytes
    assert P.source_hash(pkg) != h


@needs_git
def test_git_state_commit_and_dirty_flag(tmp_path):
    pkg = _package(tmp_path)
    env = {**os.environ, "GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t",
           "GIT_COMMITTER_NAME": "t", "GIT_COMMITTER_EMAIL": "t@t"}
    run = lambda *a: subprocess.run(["git", "-C", str(tmp_path), *a], check=True,  # noqa: E731
                                    capture_output=True, env=env)
    assert P.git_state(pkg) == ("unknown", None)           # not a checkout yet
    run("init", "-q")
    run("add", "-A")
    run("commit", "-qm", "x")
    head = subprocess.run(["git", "-C", str(tmp_path), "rev-parse", "--short=12", "HEAD"],
                          capture_output=True, text=True).stdout.strip()
    assert P.git_state(pkg) == (head, False)
    (tmp_path / "README").write_text("untracked")          # untracked: still clean
    assert P.git_state(pkg) == (head, False)
    (pkg / "sub" / "m.py").write_text("Y = 5\n")           # a tracked file changed
    assert P.git_state(pkg) == (head, True)


@needs_git
def test_a_package_inside_another_checkout_is_not_that_checkout(tmp_path):
    """An installed package under some unrelated repository (a virtualenv inside a project)
    does not take that repository's commit."""
    subprocess.run(["git", "-C", str(tmp_path), "init", "-q"], check=True)
    pkg = _package(tmp_path / "venv" / "site-packages")
    assert P.git_state(pkg) == ("unknown", None)


def test_the_blas_kernel_is_the_one_numpy_picked():
    """Under other OpenBLAS core types the recorded kernel follows the one chosen
    (OpenBLAS reports the SSE3 type Prescott by its kernel family's name, Katmai)."""
    code = "from u2dmarkov.util.provenance import blas_kernel; print(blas_kernel())"
    seen = {}
    for core in ("Haswell", "Sandybridge", "Prescott"):
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             env={**os.environ, "OPENBLAS_CORETYPE": core}, timeout=120)
        assert out.returncode == 0, out.stderr
        seen[core] = out.stdout.split()
    if any(v[:1] != ["openblas"] for v in seen.values()):
        pytest.skip(f"NumPy's BLAS is not OpenBLAS here: {seen}")
    assert seen["Haswell"][-1] == "Haswell" and seen["Sandybridge"][-1] == "Sandybridge"
    assert seen["Prescott"][-1] in ("Prescott", "Katmai")


# --------------------------------------------------------------------------- in the tables
_TINY = {"algos": ["pg", "hover"], "seeds": 1, "topology_seeds": [0], "episodes": 2,
         "max_cycles": 3, "hidden": 0, "params": {"n_uavs": 2, "cell_radius": 60.0}}


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    from u2dmarkov.runs.execute import run_sweep
    from u2dmarkov.runs.spec import SweepSpec

    out = tmp_path_factory.mktemp("prov") / "sweep"
    run_sweep(SweepSpec.from_dict(_TINY), out)
    return out


def _rows(folder):
    import csv

    with open(folder / "runs.csv", newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def test_every_row_records_the_code_and_machine_that_computed_it(swept):
    p = P.provenance()
    rows = _rows(swept)
    assert len(rows) == 2
    for r in rows:
        for k in P.PROVENANCE_FIELDS:
            assert r[k] == ("" if p[k] is None else str(p[k])), k
    assert rows[0]["code_sha"] == P.source_hash()       # the package's own .py files
    assert rows[0]["cpu"] == P.cpu_model() and rows[0]["blas"] == P.blas_kernel()


def test_spec_json_lists_what_the_table_holds(swept):
    import json

    from u2dmarkov.results.read import computed_by, read_sweep

    holds = json.loads((swept / "spec.json").read_text())["holds"]
    df = read_sweep(swept)
    assert holds["runs"] == len(df) == 2
    assert holds["by_algo"] == {"hover": 1, "pg": 1}
    assert holds["by_status"] == {"ok": 2}
    assert holds["commits"] == computed_by(df)
    assert str(df["dirty"].dtype) == "boolean" and df["commit"].map(type).eq(str).all()


def test_a_table_of_mixed_commits_says_so(swept, tmp_path):
    """A row computed by other code (edited here) shows in spec.json, in computed_by, and in
    `u2dmarkov compare`'s output; the analysis report's run label names both commits."""
    import json

    from u2dmarkov.results.read import computed_by, read_sweep
    from u2dmarkov.runs.execute import run_sweep
    from u2dmarkov.runs.spec import SweepSpec

    d = tmp_path / "mixed"
    shutil.copytree(swept, d)
    lines = (d / "runs.csv").read_text().splitlines()
    header = lines[0].split(",")
    cells = lines[2].split(",")
    cells[header.index("commit")] = "0123456789ab"
    lines[2] = ",".join(cells)
    (d / "runs.csv").write_text("\n".join(lines) + "\n")
    run_sweep(SweepSpec.from_dict(_TINY), d)              # nothing to run; holds rewritten
    commits = computed_by(read_sweep(d))
    assert len(commits) == 2 and any(c.startswith("0123456789ab") for c in commits)
    assert json.loads((d / "spec.json").read_text())["holds"]["commits"] == commits
    r = subprocess.run([sys.executable, "-m", "u2dmarkov", "compare", str(d), "--baseline",
                        "hover"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "MIXED CODE: rows computed by 2 commits" in r.stdout


def test_a_table_from_before_provenance_is_read_but_not_resumed(swept, tmp_path):
    from u2dmarkov.results.read import computed_by, read_sweep
    from u2dmarkov.runs.execute import run_sweep
    from u2dmarkov.runs.spec import SweepSpec

    d = tmp_path / "old"
    shutil.copytree(swept, d)
    rows = (d / "runs.csv").read_text().splitlines()
    n = len(P.PROVENANCE_FIELDS)
    (d / "runs.csv").write_text("\n".join(",".join(r.split(",")[:-n]) for r in rows) + "\n")
    assert computed_by(read_sweep(d)) == ["unknown"]
    with pytest.raises(ValueError, match="written before rows recorded what computed them"):
        run_sweep(SweepSpec.from_dict(_TINY), d)
