"""The house's layering: each stage imports only the stages below it.

The rules are those of the folders' ``__init__`` docstrings (and DESIGN.md).
Every import counts, including the ones inside functions that keep
``import symcal`` light.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "symcal"

#: stage -> stages (or top-level modules) it must never import
FORBIDDEN = {
    "kinematics": {"robots", "measurements", "vision", "fit", "analysis", "use", "sim",
                   "planning", "report", "cli", "plots"},
    "robots": {"measurements", "vision", "fit", "analysis", "use", "sim", "planning", "report",
               "cli", "plots"},
    "measurements": {"robots", "vision", "fit", "analysis", "use", "sim", "planning", "report",
                     "cli", "plots"},
    "vision": {"robots", "fit", "analysis", "use", "sim", "planning", "report", "cli", "plots"},
    "fit": {"robots", "vision", "analysis", "use", "sim", "planning", "report", "cli", "plots"},
    "analysis": {"vision", "use", "sim", "planning", "report", "cli", "plots"},
    "use": {"vision", "sim", "planning", "report", "cli", "plots"},
    "sim": {"planning", "report", "cli", "plots"},
    "planning": {"report", "cli", "plots"},
    "report": {"cli"},
    "plots": {"cli"},
    "_io": {"*"}, "errors": {"*"}, "models": {"*"},
}


def imports_of(path: Path) -> set[str]:
    """Top-level symcal stages that `path` imports (``symcal.<stage>...``), at any depth."""
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    package = parts if parts[-1] == "__init__" else parts[:-1]
    package = [p for p in package if p != "__init__"]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                target = base + (node.module.split(".") if node.module else [])
                names = [target + [a.name] for a in node.names] if not node.module else [target]
            else:
                names = [node.module.split(".")] if node.module else []
        elif isinstance(node, ast.Import):
            names = [a.name.split(".") for a in node.names]
        else:
            continue
        for n in names:
            if n[0] == "symcal" and len(n) > 1:
                found.add(n[1])
    return found


def stage_of(path: Path) -> str:
    rel = path.relative_to(PACKAGE)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def violations(package: Path = PACKAGE) -> list[str]:
    out = []
    for path in sorted(package.rglob("*.py")):
        stage = stage_of(path)
        rule = FORBIDDEN.get(stage, set())
        for target in imports_of(path) - {stage}:
            if "*" in rule and target != "errors" or target in rule:
                out.append(f"{path.relative_to(package.parent)} imports symcal.{target}")
    return out


def test_no_stage_imports_a_stage_above_it():
    assert violations() == []


def test_the_layering_check_catches_a_forbidden_import(tmp_path):
    # A copy of one stage with one forbidden import added must fail the check.
    fake = tmp_path / "symcal"
    (fake / "kinematics").mkdir(parents=True)
    (fake / "kinematics" / "chain.py").write_text(
        "def f():\n    from ..fit.identify import Identification\n    return Identification\n")
    (fake / "fit").mkdir()
    (fake / "fit" / "identify.py").write_text("from ..kinematics.chain import f\n")
    global PACKAGE
    saved, PACKAGE = PACKAGE, fake
    try:
        assert violations(fake) == ["symcal/kinematics/chain.py imports symcal.fit"]
    finally:
        PACKAGE = saved


@pytest.mark.parametrize("stage", sorted(s for s in FORBIDDEN if (PACKAGE / s).is_dir() and s != "models"))
def test_every_stage_folder_says_what_it_must_never_import(stage):
    doc = ast.get_docstring(ast.parse((PACKAGE / stage / "__init__.py").read_text())) or ""
    assert "never" in doc.lower() or "nothing" in doc.lower(), stage
