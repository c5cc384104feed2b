"""The rooms of the house stay small: no file in symcal/ above 400 lines, no function above 80
(counted by ast, decorators and docstrings included)."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "symcal"
MAX_FILE, MAX_FUNCTION = 400, 80


def _sizes():
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        rel = path.relative_to(PACKAGE).as_posix()
        yield rel, len(text.splitlines()), [
            (node.name, node.end_lineno - node.lineno + 1, node.lineno)
            for node in ast.walk(ast.parse(text))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))]


def test_no_file_above_400_lines():
    long = [(rel, n) for rel, n, _ in _sizes() if n > MAX_FILE]
    assert not long, long


def test_no_function_above_80_lines():
    long = [(rel, name, n, line) for rel, _, funcs in _sizes() for name, n, line in funcs
            if n > MAX_FUNCTION]
    assert not long, long


def test_the_counter_counts(tmp_path):
    """The ast count of an 81-line function is 81 (so the limit bites where it should)."""
    body = "def f():\n" + "    x = 1\n" * 80
    node = ast.parse(body).body[0]
    assert node.end_lineno - node.lineno + 1 == 81
