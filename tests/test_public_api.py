"""``import symcal`` is the public face: every public name resolves, is documented (a
docstring, and an entry in the API reference), and the import stays light."""

import inspect
import re
import subprocess
import sys
from pathlib import Path

import pytest

import symcal

ROOT = Path(__file__).resolve().parents[1]
API_PAGE = ROOT / "docs" / "reference" / "api.md"
HEAVY = ("casadi", "cv2", "cvxpy", "matplotlib", "yourdfpy", "scipy")
PUBLIC = [n for n in symcal.__all__ if n != "__version__"]


@pytest.mark.parametrize("name", PUBLIC)
def test_every_public_name_resolves_and_is_documented(name):
    value = getattr(symcal, name)
    doc = inspect.getdoc(value) or ""
    assert len(doc.split()) >= 5, f"symcal.{name} has no docstring worth the name"
    assert name in dir(symcal)
    # the API reference documents it, with autodoc (parameters from the docstring)
    assert re.search(rf"^\.\. auto(function|class):: symcal\.{name}$", API_PAGE.read_text(),
                     re.M), f"symcal.{name} is not in docs/reference/api.md"


def test_functions_document_their_parameters():
    """Every public function's docstring names each of its parameters (numpydoc)."""
    missing = []
    for name in PUBLIC:
        value = getattr(symcal, name)
        if inspect.isclass(value):
            continue
        doc = inspect.getdoc(value) or ""
        for p in inspect.signature(value).parameters:
            if p not in ("self", "progress") and not re.search(rf"\b{p}\b", doc):
                missing.append(f"{name}({p})")
    assert not missing, missing


def test_the_lazy_names_are_the_modules_own():
    from symcal.fit.identify import Identification
    from symcal.sim.montecarlo import run

    assert symcal.Identification is Identification and symcal.run_monte_carlo is run
    with pytest.raises(AttributeError, match="no attribute 'nonesuch'"):
        symcal.nonesuch  # noqa: B018


def test_import_symcal_stays_light():
    code = ("import sys, symcal; symcal.__version__; symcal.InputError; "
            f"print([m for m in {HEAVY!r} if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT).stdout.strip()
    assert out == "[]", f"import symcal imported {out}"
