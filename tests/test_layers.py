"""The layers run one way: nothing in the installed library imports the reproduction layer.

An AST scan of every module of ``u2dmarkov/`` (module-level and function-level imports,
``importlib.import_module("analysis...")`` and ``__import__`` calls with literal names):
none may name ``analysis``.  A scan rather than an import test, so a lazy import inside a
function that no test happens to call is caught too.
"""
import ast
from pathlib import Path

import pytest

import u2dmarkov

#: The package under test: the checkout's, or the installed wheel's when the tests run
#: against an installed package (.ci/run).
PACKAGE = Path(u2dmarkov.__file__).resolve().parent
FORBIDDEN = "analysis"


def _imported_names(tree):
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0 and node.module:
                yield node.lineno, node.module
        elif isinstance(node, ast.Call):
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", None)
            if name in ("import_module", "__import__") and node.args \
                    and isinstance(node.args[0], ast.Constant) \
                    and isinstance(node.args[0].value, str):
                yield node.lineno, node.args[0].value.partition(":")[0]


def _library_modules():
    mods = sorted(PACKAGE.rglob("*.py"))
    assert len(mods) > 10, PACKAGE             # the scan sees the whole package
    return mods


@pytest.mark.parametrize("path", _library_modules(), ids=lambda p: p.name)
def test_library_never_imports_the_analysis_layer(path):
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    bad = [(line, name) for line, name in _imported_names(tree)
           if name == FORBIDDEN or name.startswith(FORBIDDEN + ".")]
    assert not bad, f"{path.name} imports the reproduction layer: {bad}"


def test_scan_detects_a_forbidden_import():
    """The scan itself works: each spelling of an import of ``analysis`` is found."""
    src = ("import analysis\nfrom analysis.common import x\n"
           "def f():\n    import analysis.fig9_maps\n"
           "importlib.import_module('analysis.registry')\n__import__('analysis')\n")
    found = sorted(_imported_names(ast.parse(src)))
    assert found == [(1, "analysis"), (2, "analysis.common"), (4, "analysis.fig9_maps"),
                     (5, "analysis.registry"), (6, "analysis")]
