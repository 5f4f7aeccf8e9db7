"""What rcac-sim and rcac-analyze share: checking output paths, writing the table, JSON, figure."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ..core.analysis import analyse, format_table
from ..core.engine import SimulationResult
from ..output_files import OutputPathError, check_output_path, staged_output, write_output
from ..scenarios import ScenarioError

EXIT_USAGE = 2
EXIT_STOPPED = 1
FIGURE_SUFFIXES = ('.png', '.svg', '.pdf')


def output_paths(json_path: Path | None, plot_path: Path | None) -> tuple[Path | None, ...]:
    """Check --json / --plot before any work (``output_files``: a device or FIFO is written in
    place, a symlink through); ScenarioError names the option at fault."""
    for path, option in ((json_path, '--json'), (plot_path, '--plot')):
        if path is None:
            continue
        try:
            check_output_path(path, option)
        except OutputPathError as error:
            raise ScenarioError(str(error)) from None
    if plot_path is not None and plot_path.suffix.lower() not in FIGURE_SUFFIXES:
        raise ScenarioError(f'--plot {plot_path}: allowed suffixes ' + ', '.join(FIGURE_SUFFIXES))
    return json_path, plot_path


def report(
    result: SimulationResult,
    json_path: Path | None,
    plot_path: Path | None,
    program: str,
    extra: dict | None = None,
) -> int:
    """Analyse, print the table, write JSON and figure; exit code (1 if the run was stopped:
    a non-finite controller value under policy 'error', or a diverged plant). Each misuse
    check the run trips (``analysis['misuse']``, core/misuse.py) is one line on stderr,
    ``<program>: warning: <message>``; it does not change the exit code."""
    analysis = analyse(result)
    print(format_table(analysis))
    for warning in analysis['misuse']:
        print(f'{program}: warning: {warning["message"]}', file=sys.stderr)
    target = json_path
    try:
        if json_path is not None:
            document = {**analysis, **(extra or {})}  # extra: rcac-analyze's 'recording'
            write_output(
                json_path, json.dumps(document, indent=2, allow_nan=False) + '\n', '--json'
            )
            print(f'wrote {json_path}')
        target = plot_path
        if plot_path is not None:
            from ..plotting import plot_result

            with staged_output(plot_path, '--plot') as staged:
                plot_result(result, analysis, staged)
            print(f'wrote {plot_path}')
    except OSError as error:  # a directory refusing files (/proc), a full disk
        print(f'{program}: error: cannot write {target}: {error.strerror}', file=sys.stderr)
        return EXIT_USAGE
    except OutputPathError as error:  # the path changed since it was checked
        print(f'{program}: error: {error}', file=sys.stderr)
        return EXIT_USAGE
    if result.stopped_early:
        print(f'{program}: the run stopped early: {result.stopped_early}', file=sys.stderr)
        return EXIT_STOPPED
    return 0
