"""The layer contract of the package (docs/architecture.md), checked on the source.

The subpackages of ``u2dmarkov`` are its layers, lowest first::

    util < model < markov < game < learn < runs < results < cli

An AST scan of every module (imports at module level *and* inside functions, relative and
absolute, ``importlib.import_module("u2dmarkov...")`` / ``__import__`` with literal names,
and ``"u2dmarkov.x:attr"`` references) finds, and the tests refuse:

1. a module outside the layers (only the package root's ``__init__``/``__main__`` may be);
2. an import that runs against the direction (a layer naming a higher one), or any
   import of the package root from inside a layer (the root imports the layers);
3. any import circle between modules (a strongly connected component of the import graph);
4. a private name (``_x``) of another subpackage: imported, or read as an attribute of a
   module imported from there;
5. any import of the reproduction layer ``analysis``.

A scan rather than an import test, so a lazy import inside a function that no test happens
to call is caught too.  Each rule is shown to fire on a planted violation.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

import u2dmarkov

#: The package under test: the checkout's, or the installed wheel's when the tests run
#: against an installed package (.ci/run).
PACKAGE = Path(u2dmarkov.__file__).resolve().parent
#: The layers, lowest first: a module may import its own layer and those before it.
LAYERS = ("util", "model", "markov", "game", "learn", "runs", "results", "cli")
FORBIDDEN = "analysis"


# --------------------------------------------------------------------------- the scan
def module_name(path: Path, root: Path) -> str:
    """Dotted name of the module at ``path`` in the package at ``root``."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join([root.name] + parts)


def _resolve(module: str, is_package: bool, level: int, target: str | None) -> str:
    """Absolute name of a relative import ``from <level dots><target>`` in ``module``."""
    base = module.split(".")
    base = base if is_package else base[:-1]
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join(base + ([target] if target else []))


def _string_refs(node):
    """Module names of ``importlib.import_module("x")`` / ``__import__("x")`` calls and of
    ``"pkg.mod:attr"`` strings."""
    if isinstance(node, ast.Call):
        f = node.func
        name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", None)
        if name in ("import_module", "__import__") and node.args \
                and isinstance(node.args[0], ast.Constant) \
                and isinstance(node.args[0].value, str):
            yield node.args[0].value.partition(":")[0]
    elif isinstance(node, ast.Constant) and isinstance(node.value, str):
        text = node.value
        head, sep, attr = text.partition(":")
        if sep and attr.isidentifier() and head.replace(".", "").isidentifier() \
                and "." in head:
            yield head


def imports_of(path: Path, root: Path, modules: set):
    """``(line, target module, names)`` of every import in the file at ``path``.

    ``names`` are the names taken from the target (``from x import a, b``), or ``()``;
    ``from pkg import mod`` where ``mod`` is a module counts as an import of ``pkg.mod``.
    """
    module = module_name(path, root)
    is_package = path.name == "__init__.py"
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name, ()
        elif isinstance(node, ast.ImportFrom):
            target = node.module if node.level == 0 else \
                _resolve(module, is_package, node.level, node.module)
            plain = []
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                if sub in modules:
                    yield node.lineno, sub, ()
                else:
                    plain.append(alias.name)
            if plain:
                yield node.lineno, target, tuple(plain)
        else:
            for ref in _string_refs(node):
                yield node.lineno, ref, ()


def private_attribute_reads(path: Path, root: Path, modules: set):
    """``(line, module, attribute)`` of ``alias._x`` reads where ``alias`` names a module
    of the package imported in this file."""
    module = module_name(path, root)
    is_package = path.name == "__init__.py"
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    aliases = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            target = node.module if node.level == 0 else \
                _resolve(module, is_package, node.level, node.module)
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                if sub in modules:
                    aliases[alias.asname or alias.name] = sub
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.asname and alias.name in modules:
                    aliases[alias.asname] = alias.name
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) \
                and node.value.id in aliases and node.attr.startswith("_") \
                and not (node.attr.startswith("__") and node.attr.endswith("__")):
            yield node.lineno, aliases[node.value.id], node.attr


def layer_of(module: str, package: str):
    """The layer (subpackage) of a module of ``package``, ``None`` for the root's own
    modules (``__init__``, ``__main__``)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] != "__main__" else None


def violations(root: Path, layers=LAYERS) -> dict:
    """Every breach of the contract in the package at ``root``, by rule."""
    files = sorted(root.rglob("*.py"))
    modules = {module_name(p, root) for p in files}
    pkg = root.name
    rank = {name: i for i, name in enumerate(layers)}
    found = {"outside": [], "direction": [], "root": [], "circle": [], "private": [],
             "analysis": []}
    graph = {m: set() for m in modules}
    for path in files:
        src = module_name(path, root)
        src_layer = layer_of(src, pkg)
        where = path.relative_to(root.parent)
        if src_layer is None:
            if path.name not in ("__init__.py", "__main__.py"):
                found["outside"].append(f"{where}: a module outside the layers")
        elif src_layer not in rank:
            found["outside"].append(f"{where}: subpackage {src_layer!r} is not a layer")
        for line, target, names in imports_of(path, root, modules):
            top = target.split(".")[0]
            if top == FORBIDDEN:
                found["analysis"].append(f"{where}:{line} imports {target}")
            if top != pkg:
                continue
            resolved = target
            while resolved not in modules and "." in resolved:
                resolved = resolved.rsplit(".", 1)[0]
            if resolved in modules and resolved != src:
                graph[src].add(resolved)
            dst_layer = layer_of(resolved, pkg)
            if src_layer is None or src_layer not in rank:
                continue
            if dst_layer is None:
                found["root"].append(f"{where}:{line} imports the package root ({target})")
            elif dst_layer in rank and rank[dst_layer] > rank[src_layer]:
                found["direction"].append(f"{where}:{line} ({src_layer}) imports {target} "
                                          f"({dst_layer}, a higher layer)")
            if dst_layer != src_layer:
                bad = [n for n in names if n.startswith("_") and not n.startswith("__")]
                if bad:
                    found["private"].append(f"{where}:{line} imports {bad} from {target}")
        for line, target, attr in private_attribute_reads(path, root, modules):
            if layer_of(target, pkg) != src_layer:
                found["private"].append(f"{where}:{line} reads {target}.{attr}")
    found["circle"] = [" -> ".join(sorted(c)) for c in _cycles(graph)]
    return found


def _cycles(graph):
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index, low, on, stack, out, counter = {}, {}, set(), [], [], [0]
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = counter[0]
        counter[0] += 1
        stack.append(start)
        on.add(start)
        while work:
            node, it = work[-1]
            nxt = next(it, None)
            if nxt is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.append(w)
                        if w == node:
                            break
                    if len(comp) > 1:
                        out.append(comp)
            elif nxt not in index:
                index[nxt] = low[nxt] = counter[0]
                counter[0] += 1
                stack.append(nxt)
                on.add(nxt)
                work.append((nxt, iter(sorted(graph[nxt]))))
            elif nxt in on:
                low[node] = min(low[node], index[nxt])
    return out


# --------------------------------------------------------------------------- the package
@pytest.fixture(scope="module")
def found():
    return violations(PACKAGE)


@pytest.mark.parametrize("rule", ["outside", "direction", "root", "circle", "private",
                                  "analysis"])
def test_the_package_keeps_the_layer_contract(found, rule):
    assert found[rule] == []


def test_the_layers_are_the_subpackages():
    subs = sorted(p.parent.name for p in PACKAGE.glob("*/__init__.py"))
    assert subs == sorted(LAYERS)
    assert sorted(p.name for p in PACKAGE.glob("*.py")) == ["__init__.py", "__main__.py"]


# --------------------------------------------------------------------------- planted
def _plant(tmp_path, files):
    root = tmp_path / "pkg"
    for rel, text in {"__init__.py": "", **files}.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text, encoding="utf-8")
    for layer in ("util", "model", "learn"):
        (root / layer).mkdir(exist_ok=True)
        (root / layer / "__init__.py").touch()
    return root


PLANTED_LAYERS = ("util", "model", "learn")


def test_a_clean_planted_package_passes(tmp_path):
    root = _plant(tmp_path, {"util/a.py": "X = 1\n",
                             "model/b.py": "from ..util.a import X\nimport json\n",
                             "learn/c.py": "def f():\n    from ..model import b\n    return b.Y\n"})
    assert all(v == [] for v in violations(root, PLANTED_LAYERS).values())


@pytest.mark.parametrize("rule, files", [
    ("direction", {"model/b.py": "from ..learn.c import f\n", "learn/c.py": "def f(): pass\n"}),
    ("direction", {"model/b.py": "def g():\n    from ..learn import c\n",     # lazy
                   "learn/c.py": ""}),
    ("direction", {"model/b.py": "import importlib\n"
                                 "def g():\n    importlib.import_module('pkg.learn.c')\n",
                   "learn/c.py": ""}),
    ("direction", {"model/b.py": "REF = 'pkg.learn.c:run'\n", "learn/c.py": ""}),
    ("root", {"model/b.py": "from .. import VERSION\n"}),
    ("circle", {"model/b.py": "from .d import y\nx = 1\n",
                "model/d.py": "def f():\n    from .b import x\ny = 2\n"}),
    ("private", {"model/b.py": "from ..util.a import _helper\n", "util/a.py": ""}),
    ("private", {"learn/c.py": "from ..model import b\nz = b._kernel\n", "model/b.py": ""}),
    ("outside", {"flat.py": "X = 1\n"}),
    ("analysis", {"model/b.py": "def g():\n    import analysis.fig9_maps\n"}),
])
def test_each_rule_fires_on_a_planted_violation(tmp_path, rule, files):
    found = violations(_plant(tmp_path, files), PLANTED_LAYERS)
    assert found[rule], found
    assert all(v == [] for k, v in found.items() if k != rule), found


def test_a_private_name_within_one_subpackage_is_allowed(tmp_path):
    root = _plant(tmp_path, {"model/b.py": "from .d import _kernel\n",
                             "model/d.py": "def _kernel(): pass\n"})
    assert all(v == [] for v in violations(root, PLANTED_LAYERS).values())
