"""What rcac-sim and rcac-analyze share: checking output paths, writing the table, JSON, figure."""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path

from ..core.analysis import analyse, format_table
from ..core.engine import SimulationResult
from ..scenarios import ScenarioError

EXIT_USAGE = 2
EXIT_STOPPED = 1
FIGURE_SUFFIXES = ('.png', '.svg', '.pdf')


def output_paths(json_path: Path | None, plot_path: Path | None) -> tuple[Path | None, ...]:
    """Check --json / --plot before any work; ScenarioError names the option at fault."""
    for path, option in ((json_path, '--json'), (plot_path, '--plot')):
        if path is None:
            continue
        if not path.parent.is_dir():
            raise ScenarioError(f'{option} {path}: directory {path.parent} does not exist')
        if path.is_dir():
            raise ScenarioError(f'{option} {path}: a directory: allowed a file name')
        if not os.access(path.parent, os.W_OK):
            raise ScenarioError(f'{option} {path}: directory {path.parent} is not writable')
    if plot_path is not None and plot_path.suffix.lower() not in FIGURE_SUFFIXES:
        raise ScenarioError(f'--plot {plot_path}: allowed suffixes ' + ', '.join(FIGURE_SUFFIXES))
    return json_path, plot_path


def _write_atomically(path: Path, text: str) -> None:
    handle, temporary = tempfile.mkstemp(prefix=f'.{path.name}.', dir=path.parent)
    with os.fdopen(handle, 'w') as stream:
        stream.write(text)
    os.chmod(temporary, 0o644)
    os.replace(temporary, path)


def report(
    result: SimulationResult,
    json_path: Path | None,
    plot_path: Path | None,
    program: str,
    extra: dict | None = None,
) -> int:
    """Analyse, print the table, write JSON and figure; exit code (1 if the run was stopped:
    a non-finite controller value under policy 'error', or a diverged plant)."""
    analysis = analyse(result)
    print(format_table(analysis))
    target = json_path
    try:
        if json_path is not None:
            document = {**analysis, **(extra or {})}  # extra: rcac-analyze's 'recording'
            _write_atomically(json_path, json.dumps(document, indent=2, allow_nan=False) + '\n')
            print(f'wrote {json_path}')
        target = plot_path
        if plot_path is not None:
            from ..plotting import plot_result

            plot_result(result, analysis, plot_path)
            print(f'wrote {plot_path}')
    except OSError as error:  # a directory refusing files (/proc), a full disk
        print(f'{program}: error: cannot write {target}: {error.strerror}', file=sys.stderr)
        return EXIT_USAGE
    if result.stopped_early:
        print(f'{program}: the run stopped early: {result.stopped_early}', file=sys.stderr)
        return EXIT_STOPPED
    return 0
