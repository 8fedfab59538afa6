"""The shape of the package (docs/architecture.md): sizes, the documented module table,
the stable root names and the moved module paths.

The import rules themselves (direction, circles, private names) are tests/test_layers.py.
"""
from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path

import pytest

import u2dmarkov

PACKAGE = Path(u2dmarkov.__file__).resolve().parent
ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "architecture.md"
in_checkout = pytest.mark.skipif(not DOC.is_file(), reason="docs/ not beside the tests")

#: No module over this many lines.
MAX_MODULE_LINES = 800
#: No function body (docstring excluded) over this many lines; compiled kernels are
#: excepted (the compiler keeps a kernel's scratch arrays and loop invariants in registers
#: only within one function: its comment says so).
MAX_FUNCTION_LINES = 80

#: ``u2dmarkov.__all__`` before the package was split into layers (0.2.0.dev0, commit
#: 0a4588b): every name stays importable from the root.
ROOT_NAMES_BEFORE_LAYERS = (
    "Params", "los_probability", "pathloss_free_space", "pathloss_ground", "pathloss_los",
    "pathloss_nlos", "marcum_q1", "marcum_q1_cdf", "rate_pdf_los", "rate_pdf_nlos",
    "rayleigh_cdf", "rayleigh_pdf", "rayleigh_sf", "rice_cdf", "rice_pdf", "rice_sf",
    "cycle_positions", "ssp_cycle", "ssp_frame", "LinkState", "link_state", "CycleState",
    "cycle_state", "mode_probabilities", "rate_sf_cellular", "rate_sf_u2d", "stp_air",
    "stp_cellular", "stp_ground", "stp_total", "stp_u2d", "outage_u2d", "outage_cellular",
    "outage_total", "Absorption", "absorption", "allocate", "focal_absorption",
    "format_matrix", "inner_transition_matrices", "matrix_dataframe", "matrix_nbytes",
    "state_labels", "CycleResult", "cycle", "utility", "ChainEstimate", "simulate_chain",
    "ProtocolEstimate", "simulate_protocol", "Topology", "make_topology", "random_topology",
    "uniform_disc", "LatticeEnv")

#: The flat module paths before the layers; none of them exists any more (no aliases:
#: CHANGELOG.md and docs/architecture.md give the new homes).
OLD_MODULES = ("validation", "files", "checkpoint", "progress", "params", "marcum", "fading",
               "channel", "sensing", "topology", "link", "transmission", "reference",
               "scenario", "chain", "simulate", "maps", "env", "policies", "optimum",
               "equilibrium", "learner", "nn", "dqn", "coop", "pg", "tabular", "training",
               "sweep", "plotting", "cliutil", "train_cli", "sweep_cli")


def _modules():
    out = []
    for p in sorted(PACKAGE.rglob("*.py")):
        rel = p.relative_to(PACKAGE)
        if len(rel.parts) == 2 and rel.name != "__init__.py":
            out.append((".".join(rel.with_suffix("").parts), p))
    return out


def _is_compiled(node):
    for d in node.decorator_list:
        f = d.func if isinstance(d, ast.Call) else d
        name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
        if name in ("njit", "jit", "vectorize", "guvectorize"):
            return True
    return False


def _body_lines(node):
    body = node.body
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
            and isinstance(body[0].value.value, str):
        body = body[1:]
    if not body:
        return 0
    return body[-1].end_lineno - body[0].lineno + 1


def long_functions(path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return [(n.name, n.lineno, _body_lines(n)) for n in ast.walk(tree)
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))
            and not _is_compiled(n) and _body_lines(n) > MAX_FUNCTION_LINES]


@pytest.mark.parametrize("name, path", _modules(), ids=[m for m, _ in _modules()])
def test_module_and_function_sizes(name, path):
    n = len(path.read_text(encoding="utf-8").splitlines())
    assert n <= MAX_MODULE_LINES, f"{name}: {n} lines"
    assert long_functions(path) == []


def test_the_size_check_finds_a_long_function(tmp_path):
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_FUNCTION_LINES + 1))
    p = tmp_path / "m.py"
    p.write_text(f'def f():\n    """doc"""\n{body}\n\n@njit\ndef g():\n{body}\n')
    assert [f[0] for f in long_functions(p)] == ["f"]


@in_checkout
def test_the_documented_module_table_is_the_package():
    text = DOC.read_text(encoding="utf-8")
    documented = set(re.findall(r"^\| `([a-z]+\.[a-z_]+)` \|", text, re.M))
    assert documented == {m for m, _ in _modules()}


def test_every_root_name_of_before_the_layers_is_still_there():
    assert set(ROOT_NAMES_BEFORE_LAYERS) <= set(u2dmarkov.__all__)
    for name in u2dmarkov.__all__:
        obj = getattr(u2dmarkov, name)
        assert getattr(obj, "__name__", name) == name
    assert sorted(u2dmarkov.__all__) == sorted(set(u2dmarkov.__all__))


@pytest.mark.parametrize("old", OLD_MODULES)
def test_old_module_paths_are_gone(old):
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module(f"u2dmarkov.{old}")


@in_checkout
def test_the_migration_table_names_modules_that_exist():
    text = DOC.read_text(encoding="utf-8")
    table = text[text.index("## Old module paths"):]
    rows = [line.split("|")[1:3] for line in table.splitlines()
            if line.startswith("| `")]
    assert len(rows) > 10
    old = {m.rpartition(".")[2] for cell, _ in rows
           for m in re.findall(r"`([a-z0-9_.]+)`", cell)}
    new = {m for _, cell in rows for m in re.findall(r"`(u2dmarkov(?:\.[a-z_]+)+)`", cell)}
    # every old path has a row; u2dmarkov.cli is a package now (its main module is cli.main)
    assert old == set(OLD_MODULES) | {"cli"}
    for name in new:
        importlib.import_module(name)
