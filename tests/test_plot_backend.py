"""Library code never chooses the matplotlib backend; only CLI ``main`` functions do.

A ``matplotlib.use("Agg")`` inside a plotting function switches a notebook's
kernel from the inline backend to Agg, and every figure after it is never
shown (issue 16). The rule is checked on the source: every call of
``matplotlib.use`` / ``pyplot.switch_backend`` must sit inside a function
named ``main``.
"""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("downhole_dynamics", "systems", "diagrams", "analysis")


def _backend_calls(tree: ast.AST):
    """(line, enclosing function names) of every ``*.use(...)`` on matplotlib and ``switch_backend(...)``."""
    found = []

    def visit(node, functions):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            functions = functions + (node.name,)
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            target = ast.unparse(node.func.value)
            if (node.func.attr == "use" and "matplotlib" in target) or node.func.attr == "switch_backend":
                found.append((node.lineno, functions))
        for child in ast.iter_child_nodes(node):
            visit(child, functions)

    visit(tree, ())
    return found


def test_the_scan_finds_a_backend_call_outside_main():
    # the checker itself: a call in a plotting function is found, one in main is allowed
    tree = ast.parse("import matplotlib\ndef plot():\n    matplotlib.use('Agg')\n"
                     "def main():\n    matplotlib.use('Agg')\n")
    assert [functions for _, functions in _backend_calls(tree)] == [("plot",), ("main",)]


def test_only_cli_mains_choose_the_backend():
    offenders = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            for line, functions in _backend_calls(ast.parse(path.read_text(), str(path))):
                if not functions or functions[0] != "main":
                    offenders.append(f"{path.relative_to(ROOT)}:{line} in {'.'.join(functions) or 'module'}")
    assert not offenders, offenders
