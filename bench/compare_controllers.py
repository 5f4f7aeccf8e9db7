"""RCAC against its PID baseline on every 1-DOF example: one markdown table of the same metrics.

For each of Examples 5.1-5.4 it runs ``config/<example>.yaml`` (RCAC) and its twin
``config/<example>_pid.yaml`` (PID, from ``bench/tune_pid.py --write``; same plant, friction,
command and duration) and lists, from :func:`~rcac_friction_ros.core.analysis.analyse`: RMS z / A
over the last command period, the 1 % settling time (|z| inside 1 % of A from then on; 0 when it
never leaves), peak |u|, peak |u| after 1 s and RMS u over the last period. Progress goes to
stderr, the table to stdout.

Usage::

    .venv/bin/python bench/compare_controllers.py [--example NAME] [--markdown FILE]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from rcac_friction_ros.core.analysis import analyse
from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.scenarios import load_scenario, resolve_scenario

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import log  # noqa: E402

EXAMPLES = ('example_5_1', 'example_5_2', 'example_5_3', 'example_5_4_dahl', 'example_5_4_lugre')
COLUMNS = (  # (analyse key, header, format)
    ('rms_z_over_amplitude_last_period', 'RMS z / A (last period)', '{:.3e}'),
    ('t_1pct_s', '1 % settling (s)', '{:.3f}'),
    ('peak_abs_u_n', 'peak abs(u) (N)', '{:.1f}'),
    ('peak_abs_u_after_1s_n', 'peak abs(u) after 1 s (N)', '{:.2f}'),
    ('rms_u_last_period_n', 'RMS u (last period) (N)', '{:.3f}'),
)


def run(name: str) -> dict:
    """``analyse`` of the bundled scenario ``name``, plus its controller type and wall time."""
    scenario = load_scenario(resolve_scenario(name))
    start = time.perf_counter()
    metrics = analyse(simulate(scenario))
    metrics['wall_s'] = time.perf_counter() - start
    metrics['controller_type'] = scenario.controller.controller_type
    log(
        f'{name} ({metrics["controller_type"]}, {metrics["duration_s"]:g} s): RMS z / A '
        f'{metrics["rms_z_over_amplitude_last_period"]:.3e} ({metrics["wall_s"]:.2f} s)'
    )
    return metrics


def _cell(value, pattern: str) -> str:
    return 'never' if value is None else pattern.format(value)


def table(rows: list[tuple[str, dict]]) -> str:
    """Markdown: one row per (example, controller), the ratio RCAC / PID of RMS z / A."""
    header = ['example', 'controller', *(title for _, title, _ in COLUMNS), 'RCAC / PID RMS z']
    lines = ['| ' + ' | '.join(header) + ' |', '|---|---|' + '---:|' * (len(COLUMNS) + 1)]
    rcac_rms = {}
    for example, metrics in rows:
        rms = metrics['rms_z_over_amplitude_last_period']
        ratio = ''
        if metrics['controller_type'] == 'rcac':
            rcac_rms[example] = rms
        elif rms and rcac_rms.get(example) is not None:
            ratio = f'{rcac_rms[example] / rms:.0f}'
        cells = [_cell(metrics[key], pattern) for key, _, pattern in COLUMNS]
        lines.append(
            f'| {example} | {metrics["controller_type"]} | ' + ' | '.join(cells) + f' | {ratio} |'
        )
    lines.append(
        '\n1 % settling 0.000: |z| never left the band (z(0) = 0). Last column: RMS z / A of '
        'RCAC over that of PID.'
    )
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--example', choices=EXAMPLES, action='append', help='repeatable')
    parser.add_argument('--markdown', metavar='FILE', type=Path, help='also write the table')
    args = parser.parse_args(argv)

    start = time.perf_counter()
    rows = []
    for example in args.example or EXAMPLES:
        for name in (example, f'{example}_pid'):
            rows.append((example, run(name)))
    text = table(rows)
    print(text)
    if args.markdown:
        args.markdown.write_text(text + '\n', encoding='utf-8')
        log(f'wrote {args.markdown}')
    log(f'{len(rows)} runs in {time.perf_counter() - start:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
