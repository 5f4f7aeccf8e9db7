"""The docs' shape: a short README, every docs/ page in the site's toctree, README links that land.

The site is built by scripts/build_docs.sh (scripts/test.sh runs it) with warnings as errors,
which also fails on a page outside every toctree and on a broken link, the README's too (it is
the site's landing page, included by docs/index.md). These checks need no build: a pytest run
alone catches a README that grew or a link that lost its page or heading.
"""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DOCS = REPO / 'docs'
README_MAX_LINES = 250  # issue 19: what it is, quick start, tools, results, docs map, dependencies
_LINK = re.compile(r'\]\(([^)\s]+)\)')


def toctree_entries(index: Path) -> list[str]:
    """The documents the ```{toctree}``` blocks of a MyST page list, in order."""
    entries, in_toctree = [], False
    for line in index.read_text(encoding='utf-8').splitlines():
        if line.startswith('```'):
            in_toctree = line.strip() == '```{toctree}'
            continue
        if in_toctree and line.strip() and not line.startswith(':'):
            entries.append(line.strip())
    return entries


def github_slug(heading: str) -> str:
    """The anchor GitHub (and MyST's ``myst_heading_anchors``) gives a Markdown heading."""
    text = heading.replace('`', '').strip().lower()
    return re.sub(r'[^\w\- ]', '', text).replace(' ', '-')


def heading_slugs(page: Path) -> set[str]:
    slugs, in_block = set(), False
    for line in page.read_text(encoding='utf-8').splitlines():
        if line.lstrip().startswith('```'):
            in_block = not in_block
        elif not in_block and re.match(r'#{1,6} ', line):
            slugs.add(github_slug(line.lstrip('#')))
    return slugs


def test_the_readme_is_at_most_250_lines():
    lines = (REPO / 'README.md').read_text(encoding='utf-8').splitlines()
    assert len(lines) <= README_MAX_LINES, f'README.md has {len(lines)} lines: move text to docs/'


def test_every_docs_page_is_in_the_toctree_and_every_entry_is_a_page():
    pages = {page.stem for page in DOCS.glob('*.md')} - {'index'}
    entries = toctree_entries(DOCS / 'index.md')
    assert 'api' in entries and len(entries) == len(set(entries)), entries
    assert sorted(pages - set(entries)) == [], 'docs/ pages missing from the toctree of index.md'
    assert sorted(set(entries) - pages) == [], 'toctree entries of index.md with no page'


def test_the_slug_is_githubs():
    assert github_slug(' Fields of `/controller/adaptation`') == 'fields-of-controlleradaptation'
    assert github_slug('`rcac-sim`: run a scenario offline') == 'rcac-sim-run-a-scenario-offline'


def test_every_relative_link_of_the_readme_lands_on_a_file_and_heading():
    broken = []
    for target in _LINK.findall((REPO / 'README.md').read_text(encoding='utf-8')):
        if re.match(r'[a-z]+://', target):
            continue
        path, _, anchor = target.partition('#')
        page = REPO / path
        if not page.is_file():
            broken.append(f'{target}: no file')
        elif anchor and anchor not in heading_slugs(page):
            broken.append(f'{target}: no heading #{anchor} in {path}')
    assert broken == []
    assert len(_LINK.findall((REPO / 'README.md').read_text(encoding='utf-8'))) > 10
