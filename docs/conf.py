"""Sphinx configuration of the symcal documentation.

Build: ``pip install ".[docs]" && python -m sphinx -W -b html docs docs/_build/html``.
Nothing here reruns a study: the gallery shows the committed PNGs of ``paper_figures/``.
"""

import logging
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # document this tree's symcal, not an installed one
sys.path.insert(0, str(ROOT / "docs" / "_ext"))
os.environ.setdefault("MPLBACKEND", "Agg")

import symcal  # noqa: E402

project = "symcal"
author = "the symcal developers"
copyright = "2026, the symcal developers"
release = version = symcal.__version__

extensions = [
    "myst_parser",             # the pages are MyST markdown, as README is
    "sphinx.ext.autodoc",      # the API reference from the docstrings
    "numpydoc",                # which are numpydoc
    "symcal_cli",              # the CLI reference from the argparse parser itself (_ext/)
    "sphinx_design",           # the index page's cards
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build", "**/_build", "Thumbs.db", ".DS_Store"]
myst_enable_extensions = ["colon_fence", "deflist", "dollarmath"]
myst_heading_anchors = 3
# Pages written by others land in the globbed toctrees: a page that merely exists must not
# fail the build on a skipped heading level or on a link to a file outside the site.
suppress_warnings = ["myst.header", "myst.xref_missing"]

autodoc_member_order = "bysource"
autodoc_typehints = "none"          # numpydoc's type lines carry shape and unit
autodoc_default_options = {"members": False}
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# untagged fences are program output (the demo's table): no guessed highlighting
highlight_language = "none"

html_theme = "pydata_sphinx_theme"
html_title = "symcal"
html_static_path = ["_static"]
html_theme_options = {
    "navigation_depth": 2,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": [],
}
html_sidebars = {"index": [], "gallery": []}
html_show_sourcelink = False


class _EmptyGlob(logging.Filter):
    """Each section's toctree lists its pages in order, then globs the folder for pages added
    later (``howto/*``); the glob matching nothing new is expected, not a warning. (Sphinx
    gives that warning no type, so ``suppress_warnings`` cannot name it.)"""

    def filter(self, record):
        return "didn't match any documents" not in str(record.msg)


def setup(app):
    logging.getLogger("sphinx.sphinx.directives.other").addFilter(_EmptyGlob())
