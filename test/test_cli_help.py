"""``--help`` of every console script and script: usage text, exit 0, plain text, writes nothing.

Each command runs in a subprocess as a user would start it (the venv's console scripts, bash,
the venv's python). The help text is argparse's or the script's own; descriptions come from
the module docstrings through ``cli.arguments.help_text``, so none may show reST markup.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

import pytest

from rcac_friction_ros.cli.arguments import docstring_help, help_text
from rcac_friction_ros.interface.plain_text import plain_text

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
COLUMNS = 80
MARKUP = ('``', ':func:', ':mod:', ':class:', ':data:')


def _run(command: list[str], cwd: Path = REPO, timeout_s: float = 60.0):
    env = {**os.environ, 'COLUMNS': str(COLUMNS)}
    return subprocess.run(
        command, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout_s, check=False
    )


def _assert_plain_help(done, usage: str, *phrases: str) -> None:
    assert done.returncode == 0, done.stderr
    assert done.stderr == ''
    assert done.stdout.startswith(usage), done.stdout
    words = ' '.join(done.stdout.split())  # a phrase may wrap
    for phrase in phrases:
        assert ' '.join(phrase.split()) in words, f'{phrase!r} not in\n{done.stdout}'
    for mark in MARKUP:
        assert mark not in done.stdout, f'{mark!r} in\n{done.stdout}'
    longest = max(done.stdout.splitlines(), key=len)
    assert len(longest) < COLUMNS, f'a line of {len(longest)} columns: {longest!r}'


@pytest.mark.parametrize(
    ('program', 'phrases'),
    [
        ('rcac-sim', ['NAME|FILE', '--duration S', 'return 2', 'core.config.MAX_WORK_S']),
        ('rcac-analyze', ['RUN_DIR|RUN.mcap', '--compare-offline', 'rcac-recover makes']),
        ('rcac-recover', ['RUN_DIR|RUN.mcap', '--in-place', 'rcac_friction_ros.recording.writer']),
        ('rcac-friction', ['--input CSV', 'friction model']),
        ('rcac-sweep', ['SPEC.yaml', '--scheduler ADDRESS', 'docs/sweep.md', 'resumes']),
        ('rcac-settings', ['NAME|FILE', 'controller.auto_settings: true', 'return 2']),
    ],
)
@pytest.mark.parametrize('flag', ['--help', '-h'])
def test_console_script_help(program, phrases, flag):
    executable = BIN / program
    assert executable.is_file(), f'{executable}: install the package (pip install -e .)'
    _assert_plain_help(_run([str(executable), flag]), f'usage: {program} ', *phrases)


@pytest.mark.parametrize('flag', ['--help', '-h'])
def test_run_experiment_help(flag):
    done = _run(['bash', 'scripts/run_experiment.sh', flag])
    _assert_plain_help(
        done,
        'Usage: scripts/run_experiment.sh [SCENARIO] [OPTIONS]',
        'Arguments:',
        'Options:',
        '--node-param NODE KEY:=VALUE',
        'Exit status',
    )
    for status in (*range(8), '129, 130, 143'):
        assert re.search(rf'^  {status} ', done.stdout, re.M), f'exit status {status} not listed'


@pytest.mark.parametrize('flag', ['--help', '-h'])
def test_run_main_help(flag):
    _assert_plain_help(
        _run(['bash', 'scripts/run_main.sh', flag]),
        'Usage: scripts/run_main.sh [OUT_DIR]',
        'Options:',
        'Exit status',
        'scripts/run_experiment.sh --help',
    )


@pytest.mark.parametrize(
    ('script', 'arguments', 'error'),
    [
        ('run_experiment.sh', ['--bogus'], 'run_experiment: unknown option --bogus'),
        ('run_experiment.sh', ['--mode'], 'run_experiment: --mode needs lockstep or realtime'),
        ('run_experiment.sh', ['--out'], 'run_experiment: --out needs a directory'),
        ('run_experiment.sh', ['--node-param', 'plant'], 'run_experiment: --node-param needs'),
        (
            'run_experiment.sh',
            ['--layout', 'threads'],
            'run_experiment: --layout threads: allowed composed, processes',
        ),
        (
            'run_experiment.sh',
            ['--rt-priority', '100'],
            'run_experiment: --rt-priority 100: allowed an integer 1..99',
        ),
        (
            'run_experiment.sh',
            ['--rt-priority', '0'],
            'run_experiment: --rt-priority 0: allowed an integer 1..99',
        ),
        ('run_main.sh', ['--bogus'], 'run_main: unknown option --bogus'),
        ('run_main.sh', ['a', 'b'], 'run_main: one OUT_DIR at most'),
    ],
)
def test_a_bad_argument_of_a_script_is_one_line_and_exit_2(script, arguments, error):
    done = _run(['bash', f'scripts/{script}', *arguments])
    assert done.returncode == 2
    assert done.stdout == ''
    assert done.stderr.startswith(error) and done.stderr.count('\n') == 1, done.stderr


@pytest.fixture
def reproduce_copy(tmp_path) -> Path:
    """scripts/reproduce_paper.py alone in a temporary tree: whatever it wrote would be there."""
    (tmp_path / 'scripts').mkdir()
    shutil.copy2(REPO / 'scripts' / 'reproduce_paper.py', tmp_path / 'scripts')
    return tmp_path / 'scripts' / 'reproduce_paper.py'


def _tree(root: Path) -> list[str]:
    return sorted(str(path.relative_to(root)) for path in root.rglob('*'))


@pytest.mark.parametrize('flag', ['--help', '-h'])
def test_reproduce_paper_help_is_quick_and_writes_nothing(reproduce_copy, flag):
    root = reproduce_copy.parents[1]
    before = _tree(root)
    start = time.monotonic()
    done = _run([sys.executable, str(reproduce_copy), flag], cwd=root)
    elapsed_s = time.monotonic() - start
    _assert_plain_help(
        done, 'usage: scripts/reproduce_paper.py ', '--out DIR', '--write-docs', 'runs/'
    )
    assert elapsed_s < 30.0  # the reproduction itself takes minutes
    assert _tree(root) == before


def test_reproduce_paper_refuses_out_and_write_docs_together(reproduce_copy):
    root = reproduce_copy.parents[1]
    before = _tree(root)
    done = _run([sys.executable, str(reproduce_copy), '--out', 'x', '--write-docs'], cwd=root)
    assert done.returncode == 2 and 'not allowed with' in done.stderr
    assert _tree(root) == before


def test_reproduce_paper_writes_into_docs_only_when_asked(reproduce_copy):
    spec = importlib.util.spec_from_file_location('reproduce_paper', reproduce_copy)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    root = reproduce_copy.parents[1]
    now = datetime(2026, 1, 2, 3, 4, 5)
    default = script.output_directory(script.parse_args([]), now)
    assert default == root / 'runs' / 'reproduce_paper_20260102_030405'
    assert script.output_directory(script.parse_args(['--out', 'x']), now) == Path('x')
    assert script.output_directory(script.parse_args(['--write-docs']), now) == root / 'docs'


# ------------------------------------------------------------------- cli.arguments help text


def test_plain_text_drops_inline_markup():
    text = 'Use ``rcac-sim``, :func:`~pkg.mod.load_run`, :mod:`pkg.mod` and :data:`X`.'
    assert plain_text(text) == 'Use rcac-sim, load_run, pkg.mod and X.'


def test_help_text_rewraps_paragraphs_and_keeps_literal_blocks():
    doc = (
        '``tool``: one line.\n\n'
        'Usage::\n\n'
        '    tool ``A``  B\n'
        '    tool --list\n\n'
        + ' '.join(['word'] * 40)
        + '\n\n- an item ``x``\n  continued\n- another item\n\n'
        'Last ::\n\n    kept'
    )
    text = help_text(doc, width=30)
    paragraphs = text.split('\n\n')
    assert paragraphs[0] == 'tool: one line.'
    assert paragraphs[1] == 'Usage:'
    assert paragraphs[2] == '    tool ``A``  B\n    tool --list'  # literal: as written
    assert all(len(line) <= 30 for line in paragraphs[3].splitlines())
    assert paragraphs[3].split() == ['word'] * 40
    assert paragraphs[4] == '- an item x continued\n- another item'
    assert paragraphs[5:] == ['Last', '    kept']


def test_docstring_help_splits_summary_from_details_without_the_synopsis():
    doc = '``tool``: does it.\n\n::\n\n    tool ARG\n\nARG is ``one`` thing.\n'
    assert docstring_help(doc) == ('tool: does it.', 'ARG is one thing.')
