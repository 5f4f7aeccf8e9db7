"""Argument parsing shared by the console scripts: usage errors in one line, help text from
the module docstrings without their reST markup."""

from __future__ import annotations

import argparse
import inspect
import re
import textwrap
from pathlib import Path

from ..interface.plain_text import plain_text

EXIT_USAGE = 2

HELP_WIDTH = 78
"""Columns of description and epilog text: argparse's own width on an 80-column terminal."""

HelpFormatter = argparse.RawDescriptionHelpFormatter
"""The formatter for :func:`help_text` output: it keeps the paragraphs as laid out."""

_PARAGRAPH_BREAK = re.compile(r'\n[ \t]*\n')
_LIST_ITEM = re.compile(r'\n(?=[-*] )')  # a line break before a list item


def _fill(paragraph: str, width: int) -> str:
    """One paragraph re-wrapped to ``width``; a list item (``- `` or ``* ``) on its own lines."""
    lines = []
    for block in _LIST_ITEM.split(paragraph):
        marker = block[:2] if block[:2] in ('- ', '* ') else ''
        words = ' '.join(block[len(marker) :].split())
        indent = ' ' * len(marker)
        lines.append(textwrap.fill(words, width, initial_indent=marker, subsequent_indent=indent))
    return '\n'.join(lines)


def help_text(text: str, width: int = HELP_WIDTH) -> str:
    """A docstring or part of one as argparse description or epilog (with :data:`HelpFormatter`).

    The markup is removed (interface/plain_text.py) and every paragraph re-wrapped to ``width``
    columns. A literal block (the indented paragraphs after one that ends in ``::``) is kept
    line by line; a paragraph that is only ``::`` is dropped, a trailing ``::`` becomes ``:``.
    """
    out = []
    literal = False
    for paragraph in _PARAGRAPH_BREAK.split(inspect.cleandoc(text)):
        if literal and paragraph[:1].isspace():
            out.append(paragraph.rstrip())
            continue
        paragraph = paragraph.rstrip()
        literal = paragraph.endswith('::')
        if literal:
            head = paragraph[:-2]
            paragraph = head.rstrip() if not head or head[-1].isspace() else head + ':'
        if paragraph:
            out.append(_fill(plain_text(paragraph), width))
    return '\n\n'.join(out)


def docstring_help(doc: str) -> tuple[str, str]:
    """(description, epilog) of a console script from its module docstring, both through
    :func:`help_text`: the first paragraph, then the rest less a leading synopsis (a ``::``
    paragraph and its literal block: argparse's usage line says it)."""
    summary, *rest = _PARAGRAPH_BREAK.split(inspect.cleandoc(doc))
    if rest and rest[0].strip() == '::':
        rest.pop(0)
        while rest and rest[0][:1].isspace():
            rest.pop(0)
    return help_text(summary), help_text('\n\n'.join(rest))


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr, exit status 2:
    ``prog: error: <what> (see --help)``."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f'{self.prog}: error: {message} (see --help)\n')

    def parse_or_status(self, argv=None) -> argparse.Namespace | int:
        """The parsed arguments, or the exit status of a ``--help`` (0) or of a usage error (2,
        already printed): the console scripts return it instead of raising SystemExit."""
        try:
            return self.parse_args(argv)
        except SystemExit as exit_request:
            return int(exit_request.code or 0)


def add_results_options(parser: argparse.ArgumentParser, default_dir: str, docs_help: str):
    """``--out DIR`` (help naming ``default_dir``, e.g. ``runs/<script>_<date>_<time>/``) or
    ``--write-docs`` (``docs_help``), for a script that writes its results to a run directory
    or the committed docs (:func:`results_directory`)."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        '--out', type=Path, metavar='DIR', help=f'output directory (default: a new {default_dir})'
    )
    where.add_argument('--write-docs', action='store_true', help=docs_help)


def results_directory(args: argparse.Namespace, docs: Path, runs: Path, stem: str, now) -> Path:
    """``docs`` with --write-docs, else --out DIR, else ``runs/<stem>_<date>_<time>``."""
    if args.write_docs:
        return docs
    if args.out is not None:
        return args.out
    return runs / f'{stem}_{now:%Y%m%d_%H%M%S}'
