"""Run every bundled paper example; write docs/figures/<name>.png and docs/reproduction.json.

Prints the README reproduction table (markdown).
Usage: .venv/bin/python scripts/reproduce_paper.py
"""

import json
import re
import sys
import time
from pathlib import Path

from rcac_friction_ros.core.analysis import analyse
from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.plotting import plot_result
from rcac_friction_ros.scenarios import list_examples, load_scenario, resolve_scenario

PAPER_EXAMPLE = re.compile(r'example_\d_\d(_dahl|_lugre)?')


def paper_examples() -> list[str]:
    """The bundled files of the paper's examples (not the PID baselines or other extensions)."""
    return [name for name in list_examples() if PAPER_EXAMPLE.fullmatch(name)]


DOCS = Path(__file__).resolve().parents[1] / 'docs'


def _seconds(value: float | None) -> str:
    return '-' if value is None else f'{value:.3f}'


def _row(name: str, metrics: dict, wall_s: float) -> str:
    tones = metrics['tones']
    phase = ', '.join(f'{t["phase_ur_deg"]:+.2f} / {t["phase_uy_deg"]:+.2f}' for t in tones)
    residual = ', '.join(f'{t["phase_sum_deg"]:+.4f}' for t in tones)
    gain = ', '.join(f'{t["gain_product"] - 1.0:+.1e}' for t in tones)
    denominator = ', '.join(f'{t["controller_denominator_abs"]:.2f}' for t in tones)
    return (
        f'| {name} | {metrics["rms_z_over_amplitude_last_period"]:.2e} | '
        f'{_seconds(metrics["t_5pct_s"])} | {_seconds(metrics["t_1pct_s"])} | '
        f'{metrics["peak_abs_u_n"]:.3g} | '
        f'{metrics["peak_abs_u_after_1s_n"]:.3g} | {metrics["rms_u_last_period_n"]:.3g} | '
        f'{phase} | {residual} | {gain} | {denominator} | {wall_s:.1f} |'
    )


def main() -> int:
    (DOCS / 'figures').mkdir(parents=True, exist_ok=True)
    print(
        '| example | RMS z / A | t 5 % (s) | t 1 % (s) | peak u (N) | peak u > 1 s (N) | '
        'RMS u (N) | <G_ur / <G_uy (deg) | sum (deg) | gain prod - 1 | abs(1 - M) | wall (s) |'
    )
    print('|---|---|---|---|---|---|---|---|---|---|---|---|')
    everything = {}
    for name in paper_examples():
        print(f'running {name}', file=sys.stderr, flush=True)
        start = time.perf_counter()
        result = simulate(load_scenario(resolve_scenario(name)))
        wall_s = time.perf_counter() - start
        metrics = analyse(result)
        plot_result(result, metrics, DOCS / 'figures' / f'{name}.png')
        everything[name] = metrics
        print(_row(name, metrics, wall_s), flush=True)
    (DOCS / 'reproduction.json').write_text(json.dumps(everything, indent=1) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
