"""What rcac-sim and rcac-analyze share: checking output paths, writing the table (the text
form of the analysis), JSON, figure."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ..core.analysis import analyse
from ..core.controllers.registry import tone_response_title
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


_SCALAR_ROWS = (
    ('scenario', 'scenario', '', '{}'),
    ('duration_s', 'simulated duration', 's', '{:.3f}'),
    ('period_s', 'command period', 's', '{:.3f}'),
    ('metric_window_s', 'steady-metric window', 's', '{:.3f}'),
    ('amplitude_m', 'command amplitude', 'm', '{:.4g}'),
    ('rms_z_over_amplitude_last_period', 'RMS z / amplitude (last period)', '', '{:.3e}'),
    ('max_abs_z_over_amplitude_last_period', 'max |z| / amplitude (last period)', '', '{:.3e}'),
    ('t_5pct_s', 'settled to 5 % of amplitude', 's', '{:.3f}'),
    ('t_1pct_s', 'settled to 1 % of amplitude', 's', '{:.3f}'),
    ('settling_hold_s', 'settled means: inside for at least', 's', '{:.3f}'),
    ('peak_abs_u_n', 'peak |u|', 'N', '{:.4g}'),
    ('peak_abs_u_after_1s_n', 'peak |u| after 1 s', 'N', '{:.4g}'),
    ('rms_u_last_period_n', 'RMS u (last period)', 'N', '{:.4g}'),
    ('rms_u_n', 'RMS u (whole run)', 'N', '{:.4g}'),
    ('dominant_frequency_rad_s', 'dominant frequency of y', 'rad/s', '{:.4f}'),
    ('theta_relative_change_last_period', 'theta change over last period', '', '{:.2e}'),
    ('held_samples', 'held samples', '', '{}'),
    ('stopped_early', 'stopped early', '', '{}'),
)

_MEASURED_COLUMNS = (
    ('omega_rad_s', 'Omega rad/s', '{:.4f}'),
    ('gain_ur', '|U/R| N/m', '{:.4g}'),
    ('phase_ur_deg', '<U/R deg', '{:+.3f}'),
    ('gain_uy', '|Y/U| m/N', '{:.4g}'),
    ('phase_uy_deg', '<Y/U deg', '{:+.3f}'),
    ('phase_sum_deg', 'sum deg', '{:+.2e}'),
    ('gain_product', 'gain prod', '{:.6f}'),
    ('error_gain', '|Z/R|', '{:.2e}'),
)

_CONTROLLER_COLUMNS = (
    ('omega_rad_s', 'Omega rad/s', '{:.4f}'),
    ('controller_denominator_abs', '|1-M|', '{:.3g}'),
    ('controller_nearest_pole_distance', 'pole dist', '{:.3g}'),
    ('controller_gain_uz', '|U/Z|', '{:.4g}'),
    ('controller_phase_uz_deg', '<U/Z deg', '{:+.2f}'),
    ('controller_gain_uw', '|U/W|', '{:.4g}'),
    ('controller_phase_uw_deg', '<U/W deg', '{:+.2f}'),
    ('controller_residual', 'residual', '{:.1e}'),
    ('internal_model', 'int. model', '{}'),
)


_SEGMENT_COLUMNS = (
    ('index', '#', '{}'),
    ('start_s', 'from s', '{:.3f}'),
    ('stop_s', 'to s', '{:.3f}'),
    ('amplitude_m', 'A m', '{:.4g}'),
    ('window_text', 'window', '{}'),
    ('rms_z_over_amplitude', 'RMS z/A', '{:.3e}'),
    ('max_abs_z_over_amplitude', 'max |z|/A', '{:.3e}'),
    ('rms_u_n', 'RMS u N', '{:.4g}'),
    ('peak_abs_u_n', 'peak |u| N', '{:.4g}'),
    ('peak_abs_z_over_amplitude', 'peak |z|/A', '{:.3e}'),
)

_EVENT_COLUMNS = (
    ('event_text', 'event', '{}'),
    ('start_s', 'at s', '{:.3f}'),
    ('reentry_1pct_s', 're-entry 1 % s', '{:.3f}'),
    ('settling_hold_s', 'hold s', '{:.3f}'),
    ('peak_abs_u_before_n', 'peak |u| before N', '{:.4g}'),
    ('peak_abs_u_n', 'after N', '{:.4g}'),
    ('rms_z_over_amplitude_before', 'RMS z/A before', '{:.3e}'),
    ('rms_z_over_amplitude', 'after', '{:.3e}'),
)

_WINDOW_WORDS = {'last_period': 'period', 'last_half': 'half'}


def format_segments(segments: list[dict]) -> list[str]:
    """The lines of the per-segment and per-event tables of ``analysis['segments']``
    (:class:`~..core.segments.SegmentMetrics` as dicts)."""
    rows = [
        {
            **segment,
            'index': i + 1,
            'window_text': f'{_WINDOW_WORDS[segment["window"]]} {segment["window_s"]:.4g} s',
            'event_text': ', '.join(segment['events']),
        }
        for i, segment in enumerate(segments)
    ]
    return [
        'Per segment between events (window: its last command period, or its last half when '
        'shorter or a step)',
        *_format_rows(rows, _SEGMENT_COLUMNS),
        '',
        'Per event (re-entry: from the event until |z| <= 1 % of A holds for the hold; before: '
        "the segment before's window, after: the segment after's)",
        *_format_rows(rows[1:], _EVENT_COLUMNS),
    ]


def _format_value(value, pattern: str) -> str:
    if value is None or value == '':
        return '-'
    if isinstance(value, bool):
        return 'yes' if value else 'no'
    return pattern.format(value)


def _format_rows(rows: list[dict], columns: tuple) -> list[str]:
    """Right-aligned columns, each as wide as its widest cell."""
    cells = [[title for _, title, _ in columns]]
    cells += [
        [_format_value(row.get(key), pattern) for key, _, pattern in columns] for row in rows
    ]
    widths = [max(len(line[i]) for line in cells) for i in range(len(columns))]
    return [
        '  '.join(f'{cell:>{w}}' for cell, w in zip(line, widths, strict=True)) for line in cells
    ]


def format_table(analysis: dict) -> str:
    """Fixed-width text table of :func:`~..core.analysis.analyse`'s output: scalars, then one
    row per tone (measured, then the controller's own response), then for a run in which
    events applied one row per segment and one per event (:func:`format_segments`)."""
    label_width = max(len(label) + len(unit) + 3 for _, label, unit, _ in _SCALAR_ROWS)
    lines = []
    for key, label, unit, pattern in _SCALAR_ROWS:
        name = f'{label} ({unit})' if unit else label
        lines.append(f'{name:<{label_width}} {_format_value(analysis.get(key), pattern)}')
    tones = analysis.get('tones') or []
    if tones:
        lines += [
            '',
            'Measured at each tone, last period (Eqs. (23)-(30); tracking: sum 0, gain prod 1)',
        ]
        lines += _format_rows(tones, _MEASURED_COLUMNS)
        lines += ['', tone_response_title(analysis.get('controller', 'rcac'))]
        lines += _format_rows(tones, _CONTROLLER_COLUMNS)
    if analysis.get('segments'):
        lines += ['', *format_segments(analysis['segments'])]
    return '\n'.join(lines)
