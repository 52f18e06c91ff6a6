"""Sphinx configuration: the API pages come from the docstrings, the gallery from docs/gallery/*.png.

``make docs`` builds it (offline: no intersphinx, no remote themes). The API
page lists the project's packages and is written here, before Sphinx reads
the sources, so that it follows the layout the packages are installed in
(``downhole_dynamics.systems`` or top-level ``systems``).
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")      # importing the analyses must not need a display

ROOT = Path(__file__).resolve().parents[1]
DOCS = Path(__file__).resolve().parent

project = "downhole-dynamics"
author = "downhole-dynamics contributors"
copyright = "downhole-dynamics contributors, BSD-3-Clause"
extensions = ["sphinx.ext.autodoc", "sphinx.ext.autosummary", "sphinx.ext.napoleon"]
autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
napoleon_numpy_docstring = True
napoleon_google_docstring = False
exclude_patterns = ["_build"]
html_theme = "alabaster"
highlight_language = "none"      # docstring blocks are port tables and formulas, not Python
html_static_path: list[str] = []
html_title = "downhole-dynamics"
suppress_warnings = ["autosummary.import_cycle"]


def _api_packages() -> list[str]:
    """The packages to document, by the names they are imported under."""
    names = ["downhole_dynamics"]
    for layer in ("systems", "diagrams", "analysis"):
        inside = ROOT / "downhole_dynamics" / layer
        if inside.is_dir():                       # moved inside the core package: documented with it
            continue
        nested = importlib.util.find_spec(f"downhole_dynamics.{layer}") is not None
        names.append(f"downhole_dynamics.{layer}" if nested else layer)
    return names


def _write_api_page() -> None:
    packages = "\n".join(f"   {name}" for name in _api_packages())
    text = f"""API reference
=============

Generated from the docstrings. Each LeafSystem's docstring opens with its port table.

.. autosummary::
   :toctree: generated
   :recursive:

{packages}
"""
    page = DOCS / "api.rst"
    if not page.exists() or page.read_text() != text:
        page.write_text(text)


_write_api_page()


def _escape_bars(app, what, name, obj, options, lines):
    """Docstrings write |x| for an absolute value; reST would read a substitution. Tables and line
    blocks (lines that start with | or +) keep theirs."""
    for k, line in enumerate(lines):
        if "|" in line and not line.lstrip().startswith(("|", "+")):
            lines[k] = line.replace("|", r"\|")


def setup(app):
    app.connect("autodoc-process-docstring", _escape_bars)
