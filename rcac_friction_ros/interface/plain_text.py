"""Docstring text as a terminal shows it: reST inline markup removed (standard library only).

The console scripts' ``--help`` (cli/arguments.py) and the nodes' ``--help``
(nodes/parameter_docs.py) take their text from module docstrings through :func:`plain_text`.
"""

from __future__ import annotations

import re

_SHORT_ROLE = re.compile(r':[a-z]+:`~(?:[^`]*\.)?([^`.]+)`')  # :func:`~a.b.name` -> name
_ROLE = re.compile(r':[a-z]+:`([^`]+)`')  # :mod:`a.b` -> a.b
_LITERAL = re.compile(r'``(.+?)``', re.S)  # ``code`` -> code


def plain_text(text: str) -> str:
    """``text`` without reST inline markup: ``code`` as code, :func:`~pkg.mod.name` as name,
    :mod:`pkg.mod` as pkg.mod. Whitespace is kept as it is."""
    return _LITERAL.sub(r'\1', _ROLE.sub(r'\1', _SHORT_ROLE.sub(r'\1', text)))
