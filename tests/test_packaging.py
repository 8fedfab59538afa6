"""The product around the code: package metadata, licence, citation, version, the Python
versions it claims, files that point nowhere outside the repository, and the doctest flags.

Tests of the source tree (pyproject.toml, LICENSE, ...) are skipped when the tests run
against an installed wheel from a folder without them (.ci/run, step 3)."""
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import u2dmarkov

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = ROOT / "pyproject.toml"
in_checkout = pytest.mark.skipif(not PYPROJECT.is_file(),
                                 reason="source tree not here (tests of an installed wheel)")


def _pyproject():
    return tomllib.loads(PYPROJECT.read_text(encoding="utf-8"))


@in_checkout
def test_metadata_license_and_python():
    meta = _pyproject()["project"]
    assert meta["license"] == "MIT" and meta["license-files"] == ["LICENSE"]
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")
    # the code needs tomllib (3.11); the running interpreter satisfies the claim
    assert meta["requires-python"] == ">=3.11" and sys.version_info >= (3, 11)
    assert meta["dynamic"] == ["version"]
    tool = _pyproject()["tool"]["setuptools"]
    # the wheel: the library and its layer subpackages only
    assert tool["packages"]["find"]["include"] == ["u2dmarkov", "u2dmarkov.*"]
    assert tool["dynamic"]["version"]["attr"] == "u2dmarkov.util.version.__version__"
    assert any(d.startswith("markdown-it-py") for d in meta["optional-dependencies"]["test"])


@in_checkout
def test_citation_names_the_software_and_the_paper():
    text = (ROOT / "CITATION.cff").read_text(encoding="utf-8")
    assert re.search(rf"^version: {re.escape(u2dmarkov.__version__)}$", text, re.M)
    assert "doi: 10.1109/TCOMM.2020.2986289" in text and "type: software" in text
    yaml = pytest.importorskip("yaml")
    cff = yaml.safe_load(text)
    assert cff["cff-version"] == "1.2.0" and cff["license"] == "MIT"
    paper = cff["preferred-citation"]
    assert [a["family-names"] for a in paper["authors"]] == ["Wu", "Zhang", "Wu", "Song"]
    assert (paper["journal"], paper["volume"], paper["issue"], paper["year"]) == \
        ("IEEE Transactions on Communications", 68, 7, 2020)


def test_version_command_matches_the_package():
    r = subprocess.run([sys.executable, "-m", "u2dmarkov", "--version"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == f"u2dmarkov {u2dmarkov.__version__}"
    from importlib.metadata import version
    assert version("u2dmarkov") == u2dmarkov.__version__          # the installed metadata


@in_checkout
def test_doctest_flags_agree_with_conftest():
    import ast

    tree = ast.parse((ROOT / "tests" / "conftest.py").read_text(encoding="utf-8"))
    (DOCTEST_FLAGS,) = [ast.literal_eval(n.value) for n in tree.body
                        if isinstance(n, ast.Assign) and n.targets[0].id == "DOCTEST_FLAGS"]
    ini = _pyproject()["tool"]["pytest"]["ini_options"]["doctest_optionflags"]
    assert tuple(ini.split()) == DOCTEST_FLAGS


#: Files scanned by test_no_file_points_outside_the_repository: every tracked file.
SCANNED = None


@in_checkout
def test_no_file_points_outside_the_repository():
    """No tracked text file refers to the design notes or the shared folder outside the
    repository: what a reader needs of them is in docs/."""
    files = subprocess.run(["git", "-C", str(ROOT), "ls-files"], capture_output=True,
                           text=True, timeout=60)
    if files.returncode != 0:
        pytest.skip("not a git checkout")
    pattern = re.compile(r"\.\./" + "shared|DESIGN" + r"\.md")   # split: not a reference
    bad = []
    for name in files.stdout.split():
        if SCANNED is not None and not name.startswith(SCANNED):
            continue
        p = ROOT / name
        if p.suffix in (".png", ".gz", ".npz") or not p.is_file():
            continue
        try:
            text = p.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        bad += [f"{name}:{i}" for i, line in enumerate(text.splitlines(), 1)
                if pattern.search(line)]
    assert not bad, bad


@in_checkout
def test_readme_links_resolve():
    """Every relative link of the README names a file of the repository (docs/ links are
    checked once docs/ is there)."""
    readme = ROOT / "README.md"
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", readme.read_text(encoding="utf-8"))
    rel = [l for l in links if not re.match(r"[a-z]+://", l)]
    assert rel
    for link in rel:
        if link.startswith("docs/") and not (ROOT / "docs").is_dir():
            continue
        assert (ROOT / link).exists(), link
