"""Sphinx configuration of the docs site: the pages of docs/ (MyST Markdown) and API pages
generated from the docstrings (autodoc + autosummary, recursive over the package, so a new
module appears by itself). Built by scripts/build_docs.sh with warnings as errors."""

import re
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # the package as checked out, also without an install

project = 'rcac_friction_ros'
author = 'rcac_friction_ros contributors'
extensions = [
    'myst_parser',
    'sphinx.ext.autodoc',
    'sphinx.ext.autosummary',
    'sphinx.ext.napoleon',  # the docstrings are numpydoc
]
source_suffix = {'.md': 'markdown', '.rst': 'restructuredtext'}
root_doc = 'index'
exclude_patterns = ['_build']
# Python cross-references are not checked (not nitpicky: an unresolved one is silent), but one
# that matches two objects warns (``type``, an attribute of two classes; ``.registry``, a module
# of controllers/ and of friction/; Sphinx takes the first): that says nothing about a link of
# the pages, which stay checked.
suppress_warnings = ['ref.python']

# GitHub's heading slugs, so that links such as ros_interface.md#faults work on GitHub and here.
myst_heading_anchors = 3

templates_path = ['_templates']  # autosummary/module.rst: the module, then its submodules
autosummary_generate = True
autodoc_default_options = {'members': True, 'ignore-module-all': True}
autodoc_member_order = 'bysource'
napoleon_google_docstring = False
napoleon_numpy_docstring = True

html_theme = 'alabaster'  # Sphinx's own
html_title = 'rcac_friction_ros'


# The docstrings write math as plain text, |z| an absolute value: a bar is never a reST
# substitution here, so it is escaped before parsing (not inside ``literals`` or :: blocks).
_LITERAL_SPAN = re.compile(r'(``.+?``)')


def _bars_as_text(line: str) -> str:
    parts = _LITERAL_SPAN.split(line)
    return ''.join(part if part.startswith('``') else part.replace('|', r'\|') for part in parts)


def _escape_bars(app, what, name, obj, options, lines: list[str]) -> None:
    block_indent = None  # the indent of the line that opened a literal block
    for i, line in enumerate(lines):
        indent = len(line) - len(line.lstrip())
        if block_indent is not None and line.strip() and indent <= block_indent:
            block_indent = None
        if block_indent is None:
            lines[i] = _bars_as_text(line)
            if line.rstrip().endswith('::'):
                block_indent = indent


def setup(app):
    app.connect('autodoc-process-docstring', _escape_bars)
