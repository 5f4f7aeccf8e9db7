"""Reproduce the paper: run every bundled paper example offline, analyse and plot it.

Prints the table of docs/reproduction.md (markdown) on stdout and the progress on stderr, and
writes reproduction.json (the metrics of every example) and figures/<example>.png into the
output directory: a new runs/reproduce_paper_<date>_<time>/ unless --out names one. With
--write-docs it writes docs/reproduction.json and docs/figures/ instead, the results the docs
show: use that to update them after a change of the numerics.

The examples run one after the other with the offline engine of rcac-sim (the first run also
compiles the numba kernels). Exit status: 0 done, 2 bad arguments.
"""

import argparse
import json
import re
import sys
import time
from datetime import datetime
from pathlib import Path

from rcac_friction_ros.cli.arguments import (
    HelpFormatter,
    add_results_options,
    docstring_help,
    results_directory,
)
from rcac_friction_ros.core.analysis import analyse
from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.plotting import plot_result
from rcac_friction_ros.scenarios import list_examples, load_scenario, resolve_scenario

PAPER_EXAMPLE = re.compile(r'example_\d_\d(_dahl|_lugre)?')


def paper_examples() -> list[str]:
    """The bundled files of the paper's examples (not the PID baselines or other extensions)."""
    return [name for name in list_examples() if PAPER_EXAMPLE.fullmatch(name)]


REPO = Path(__file__).resolve().parents[1]
DOCS = REPO / 'docs'
RUNS = REPO / 'runs'


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    description, epilog = docstring_help(__doc__)
    parser = argparse.ArgumentParser(
        prog='scripts/reproduce_paper.py',
        description=description,
        epilog=epilog,
        formatter_class=HelpFormatter,
    )
    add_results_options(
        parser,
        'runs/reproduce_paper_<date>_<time>/',
        'write docs/reproduction.json and docs/figures/ (the committed results)',
    )
    return parser.parse_args(argv)


def output_directory(args: argparse.Namespace, now: datetime) -> Path:
    """docs/ with --write-docs, else --out DIR, else runs/reproduce_paper_<date>_<time>."""
    return results_directory(args, DOCS, RUNS, 'reproduce_paper', now)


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


def main(argv: list[str] | None = None) -> int:
    out = output_directory(parse_args(argv), datetime.now())
    (out / 'figures').mkdir(parents=True, exist_ok=True)
    print(f'writing {out}', file=sys.stderr, flush=True)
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
        plot_result(result, metrics, out / 'figures' / f'{name}.png')
        everything[name] = metrics
        print(_row(name, metrics, wall_s), flush=True)
    (out / 'reproduction.json').write_text(json.dumps(everything, indent=1) + '\n')
    print(f'wrote {out / "reproduction.json"} and {out / "figures"}/', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
