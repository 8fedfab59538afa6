"""The README's quick tour runs as written and its closing check holds."""
import ast
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def _first_python_block(text):
    start = text.index("```python") + len("```python")
    return text[start:text.index("```", start)]


def test_quick_tour_runs_and_its_check_holds():
    code = _first_python_block(README.read_text())
    tree = ast.parse(code)
    last = tree.body.pop()                      # the closing comparison, an expression
    assert isinstance(last, ast.Expr)
    ns = {}
    exec(compile(tree, "README.md", "exec"), ns)
    assert bool(eval(compile(ast.Expression(last.value), "README.md", "eval"), ns)) is True
    pu, pc = ns["um"].mode_probabilities([-150, -100, 100], [-350, -150, 0])
    assert (round(float(pu), 4), round(float(pc), 4)) == (0.9117, 0.0843)   # as the comment says
