"""Every command README.md and docs/*.md show still works.

A command is a line of a fenced block, or an inline code span, that starts with one of the
package's console scripts (``rcac-*`` and the nodes), ``scripts/...``, ``bash scripts/...``,
``python ... .py``, ``.venv/bin/...`` or ``ros2 run``. How each is checked:

- **a usage line** (placeholders such as ``NAME|FILE``, ``[--duration S]``, ``{dahl,...}``,
  ``...``): the program's ``--help`` exits 0 and names every ``--option`` the line shows;
- **a concrete command of a quick tool** (``rcac-sim``, ``rcac-settings``, ``rcac-friction``,
  ``rcac-analyze``, ``rcac-recover``, ``rcac-sweep``): run, in a scratch directory with
  ``config/`` beside it, with ``--duration`` cut to 0.5 s, ``rcac-sweep`` as ``--dry-run``,
  ``/tmp/`` outputs moved into the scratch directory, and a recording at ``runs/my_run`` and
  a motion file made for it; exit 0;
- **a node command** (``--ros-args``): the params file exists and every ``-p NAME`` is a
  parameter the node's ``--help`` lists (or ROS 2's own ``use_sim_time``);
- **a long job** (``scripts/run_main.sh``, ``scripts/run_experiment.sh``, a bench script,
  ``scripts/reproduce_paper.py``, ``scripts/render_layout_preview.py``): its ``--help`` names
  every option shown; the runs themselves are tested elsewhere (test_experiment.py,
  test_faults.py run run_experiment.sh);
- **a bare name**: the console script or file exists.

Not run, and why (``NOT_RUN``): ``ros2 run`` (no ros2 CLI from these registries: the
executable must be a console script of setup.py), and ``bash scripts/test.sh`` (the suite
itself: CI runs it; here its syntax is checked with ``bash -n``).
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
DOCS = [REPO / 'README.md', *sorted((REPO / 'docs').glob('*.md'))]
BIN = Path(sys.executable).parent
CONSOLE_SCRIPTS = set(
    re.findall(r"'([\w-]+) = rcac_friction_ros\.", (REPO / 'setup.py').read_text())
)
NODES = {name for name in CONSOLE_SCRIPTS if '-' not in name}
QUICK_TOOLS = {'rcac-sim', 'rcac-settings', 'rcac-friction', 'rcac-analyze', 'rcac-recover'}
QUICK_TOOLS.add('rcac-sweep')
NOT_RUN = {
    'ros2': 'no ros2 CLI here (ROS 2 from PyPI wheels): the executable is checked instead',
    'scripts/test.sh': 'the test suite itself (CI runs it): its syntax is checked',
}
SHORT_DURATION_S = '0.5'
ROS_OWN_PARAMETERS = {'use_sim_time'}
_PROGRAM = (
    r'(?:rcac-[a-z-]+|bash scripts/[\w./-]+|scripts/[\w./-]+|ros2 run|\.venv/bin/[\w.-]+'
    r'|python3? [\w/.-]+\.py|' + '|'.join(sorted(NODES)) + r')'
)
_STARTS_WITH_PROGRAM = re.compile(rf'^(?:\$ )?{_PROGRAM}(?=\s|$)')
_PLACEHOLDER = re.compile(r'[\[\]{}|<>]|\.\.\.|\b(?:[A-Z][A-Z_]+|S|N|FILE\.png|SPEC\.yaml)\b')
_OPTION = re.compile(r'(?<![\w-])--[a-z][\w-]*')


@dataclass(frozen=True)
class DocCommand:
    where: str  # 'README.md:78'
    text: str  # as shown, continuation lines joined, comment dropped

    @property
    def words(self) -> list[str]:
        words = shlex.split(self.text.removeprefix('$ '))
        if words[0] == 'bash' or re.fullmatch(r'(?:\.venv/bin/)?python3?', words[0]):
            words = words[1:]
        return [words[0].removeprefix('.venv/bin/'), *words[1:]]

    @property
    def program(self) -> str:
        return 'ros2' if self.text.startswith('ros2 ') else self.words[0]


def _without_comment(line: str) -> str:
    return re.sub(r'\s+#\s.*$', '', line).strip()


def documented_commands() -> list[DocCommand]:
    found = []
    for doc in DOCS:
        in_block, pending, start = False, '', 0
        for number, line in enumerate(doc.read_text(encoding='utf-8').splitlines(), 1):
            where = f'{doc.relative_to(REPO)}:{number}'
            if line.lstrip().startswith('```'):
                in_block = not in_block
                continue
            if in_block:
                text = _without_comment(line)
                if pending:
                    pending += ' ' + text.rstrip('\\').strip()
                    if not text.endswith('\\'):
                        found.append(DocCommand(start, pending))
                        pending = ''
                elif _STARTS_WITH_PROGRAM.match(text):
                    if text.endswith('\\'):
                        pending, start = text.rstrip('\\').strip(), where
                    else:
                        found.append(DocCommand(where, text))
                continue
            for span in re.findall(r'`([^`]+)`', line):
                if _STARTS_WITH_PROGRAM.match(span.strip()):
                    found.append(DocCommand(where, span.strip()))
    return found


COMMANDS = documented_commands()


def _environ(scratch: Path) -> dict[str, str]:
    return {
        **os.environ,
        'PATH': f'{BIN}{os.pathsep}{os.environ.get("PATH", "")}',
        'ROS_LOG_DIR': str(scratch / 'ros_log'),
        'MPLBACKEND': 'Agg',
    }


def _run(words: list[str], scratch: Path, timeout_s: float = 300.0):
    program = words[0]
    if program in CONSOLE_SCRIPTS:
        words = [str(BIN / program), *words[1:]]
    elif program.endswith('.py'):
        words = [sys.executable, str(REPO / program), *words[1:]]
    else:
        words = ['bash', str(REPO / program), *words[1:]]
    return subprocess.run(
        words,
        cwd=scratch,
        env=_environ(scratch),
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
    )


def _help_names_every_option(command: DocCommand, scratch: Path) -> None:
    done = _run([command.words[0], '--help'], scratch)
    assert done.returncode == 0, f'{command.where}: {command.words[0]} --help: {done.stderr}'
    shown = set(_OPTION.findall(command.text)) - {'--help', '--ros-args', '--params-file'}
    missing = sorted(option for option in shown if option not in done.stdout)
    assert not missing, f'{command.where}: {command.text}: --help has no {missing}'


def _scratch(tmp_path: Path) -> Path:
    """A working directory with config/ beside it, a recording at runs/my_run and motion.csv."""
    (tmp_path / 'config').symlink_to(REPO / 'config')
    return tmp_path


def _prepare_inputs(command: DocCommand, scratch: Path) -> None:
    if 'runs/my_run' in command.text:
        from rcac_friction_ros.core.engine import simulate
        from rcac_friction_ros.recording import write_result_to_mcap
        from rcac_friction_ros.scenarios import load_scenario, resolve_scenario

        result = simulate(load_scenario(resolve_scenario('example_5_1')), duration_s=0.5)
        write_result_to_mcap(result, scratch / 'runs' / 'my_run')
    if 'motion.csv' in command.text:
        rows = '\n'.join(f'{k * 0.01!r},{0.001 * k * (50 - k)!r}' for k in range(101))
        (scratch / 'motion.csv').write_text(f't,q\n{rows}\n', encoding='utf-8')


def _quick_words(command: DocCommand, scratch: Path) -> list[str]:
    words = [word.replace('/tmp/', f'{scratch}/') for word in command.words]
    program = words[0]
    if program == 'rcac-sim' and '--list' not in words:
        if '--duration' in words:
            words[words.index('--duration') + 1] = SHORT_DURATION_S
        else:
            words += ['--duration', SHORT_DURATION_S]
    if program == 'rcac-sweep' and '--dry-run' not in words:
        words.append('--dry-run')
    return words


def _node_parameters_are_declared(command: DocCommand, scratch: Path) -> None:
    words = command.words
    if '--params-file' in words:
        params_file = words[words.index('--params-file') + 1]
        assert (REPO / params_file).is_file(), f'{command.where}: no {params_file}'
    names = [words[i + 1].split(':=')[0] for i, word in enumerate(words) if word == '-p']
    helps = {}

    def declared(node: str, name: str) -> bool:
        if node not in helps:
            done = _run([node, '--help'], scratch)
            assert done.returncode == 0, done.stderr
            helps[node] = done.stdout
        return bool(re.search(rf'^\s+{name} \(', helps[node], re.M))

    undeclared = []
    for name in names:
        node, _, leaf = name.rpartition(':')  # NODE:NAME: one node of loop_container
        if leaf not in ROS_OWN_PARAMETERS and not declared(node or words[0], leaf):
            undeclared.append(name)
    assert not undeclared, f'{command.where}: {words[0]} declares no {undeclared}'


def test_the_docs_show_commands_of_every_kind():
    """The extraction finds what the docs hold (a silent regex would check nothing)."""
    programs = {command.program for command in COMMANDS}
    assert {'rcac-sim', 'rcac-sweep', 'scripts/run_experiment.sh', 'ros2'} <= programs
    assert programs & NODES
    assert len(COMMANDS) > 40


@pytest.mark.parametrize('command', COMMANDS, ids=lambda command: command.where)
def test_a_documented_command_works(command, tmp_path):
    program, words = command.program, command.words
    scratch = _scratch(tmp_path)
    if program == 'ros2':
        if len(words) > 2:  # more than a mention of 'ros2 run'
            assert words[2] == 'rcac_friction_ros' and len(words) > 3, command.text
            assert words[3] in CONSOLE_SCRIPTS or words[3].startswith('<'), command.text
        return
    if program == 'scripts/test.sh':
        done = subprocess.run(['bash', '-n', str(REPO / program)], check=False)
        assert done.returncode == 0
        return
    if program in CONSOLE_SCRIPTS:
        assert (BIN / program).exists(), f'{command.where}: no console script {program}'
    else:
        assert (REPO / program).is_file(), f'{command.where}: no file {program}'
    if len(words) == 1 and not program.endswith(('.sh', '.py')):
        return  # a bare name
    only_options = all(word.startswith('-') for word in words[1:])  # e.g. `rcac-sim --json`
    usage = _PLACEHOLDER.search(command.text.split(' ', 1)[-1]) is not None
    if usage or only_options or program not in QUICK_TOOLS:
        if '--ros-args' in words:
            _node_parameters_are_declared(command, scratch)
        else:
            _help_names_every_option(command, scratch)
        return
    _prepare_inputs(command, scratch)
    done = _run(_quick_words(command, scratch), scratch)
    assert done.returncode == 0, f'{command.where}: {command.text}\n{done.stdout}\n{done.stderr}'
