"""Control out of the box: the controllers' settings rules on seeded random plants of the
envelope (``rcac_friction_ros/sweep/envelope.py``), friction unknown to them.

    python bench/random_plants.py [--families one_tone,two_tone,step,chain]
        [--variants rule,pid_rule,...] [--count 40] [--seed 7] [--workers 2]
        [--scheduler tcp://HOST:PORT] [--json FILE] [--markdown FILE] [--plot FILE.png]

Every plant of every family runs under every variant (``VARIANTS``: the rule by default,
told the true break-away force, with the nominal mass and stiffness off by 0.7-1.3, with a
1 um encoder and 0.5 um noise, with a one-sample computation delay
(``loop.actuation_delay_samples: 1``); the same for the PID's rule; the RCAC defaults without
any rule). A run works when RMS z / A over the last period is at most 1e-2 and peak |u| at most
10 F_need. Progress goes to stderr; the table (markdown) to stdout or ``--markdown``.
The runs are the sweep's points: 2 local worker processes, or a Dask cluster.
"""

from __future__ import annotations

import argparse
import io
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rcac_friction_ros.output_files import write_output  # noqa: E402
from rcac_friction_ros.sweep.envelope import (  # noqa: E402
    FAMILIES,
    VARIANTS,
    draw_plants,
    outcome,
    summary,
    variant_parameters,
)
from rcac_friction_ros.sweep.runners import DaskRunner, Job, LocalRunner  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import log  # noqa: E402

DEFAULT_COUNTS = {'one_tone': 40, 'two_tone': 20, 'step': 20, 'chain': 20}
CHAIN_VARIANTS = ('rule', 'rule_known_friction', 'rule_model_error', 'unbounded')
"""The chain has no PID rule (the PID rule is for one mass)."""


def _jobs(families, variants, count, seed):
    """(job, plant, variant) for every plant of every family under every variant."""
    entries = []
    for family in families:
        for plant in draw_plants(family, count or DEFAULT_COUNTS[family], seed):
            for variant in variants:
                if family == 'chain' and variant not in CHAIN_VARIANTS:
                    continue
                parameters = variant_parameters(plant, variant, seed)
                job = Job(len(entries), parameters, f'{plant.name} ({variant})')
                entries.append((job, plant, variant))
    return entries


def run(entries, workers: int, scheduler: str | None):
    """The outcomes of every entry, with progress on stderr."""
    jobs = [job for job, _, _ in entries]
    runner = (
        DaskRunner(scheduler, jobs[0].parameters, 'random-plants')
        if scheduler
        else LocalRunner(workers, jobs[0].parameters)
    )
    outcomes = [None] * len(entries)
    started = time.monotonic()
    with runner:
        log(f'{len(jobs)} runs on {runner.describe()}')
        for done, result in enumerate(runner.run(jobs), start=1):
            _, plant, variant = entries[result.point_id]
            row = result.row or {'status': 'error', 'error': result.failure}
            outcomes[result.point_id] = outcome(plant, variant, row)
            if done % 20 == 0 or done == len(jobs):
                log(f'  {done}/{len(jobs)} runs, {time.monotonic() - started:.0f} s')
    return outcomes


def _sensor_rms_u(outcomes) -> dict:
    """Per controller: the median RMS u the sensor adds, sqrt(rms_sensor^2 - rms_clean^2)."""
    by_key = {(o.plant, o.variant): o for o in outcomes}
    added = {}
    for controller, clean, noisy in (
        ('rcac', 'rule', 'rule_sensor'),
        ('pid', 'pid_rule', 'pid_rule_sensor'),
    ):
        values = []
        for (name, variant), noisy_run in by_key.items():
            clean_run = by_key.get((name, clean))
            if variant != noisy or clean_run is None:
                continue
            if noisy_run.rms_u_n is not None and clean_run.rms_u_n is not None:
                values.append(math.sqrt(max(noisy_run.rms_u_n**2 - clean_run.rms_u_n**2, 0.0)))
        if values:
            added[controller] = float(np.median(values))
    return added


def table(outcomes, families, variants) -> str:
    header = (
        '| family | variant | works | RMS z / A <= 1e-3 | RMS z / A <= 1e-2 | peak <= 10 F_need '
        '| 1 % band within 30 s | median RMS z / A | median peak / F_need |'
    )
    lines = [header, '|' + '---|' * 9]
    for family in families:
        for variant in variants:
            group = [o for o in outcomes if o.plant.startswith(family) and o.variant == variant]
            if not group:
                continue
            s = summary(group)
            n = s['runs']
            lines.append(
                f'| {family} | {variant} | {s["works"]}/{n} | {s["fine"]}/{n} | {s["tracks"]}/{n} '
                f'| {s["within_peak"]}/{n} | {s["settled"]}/{n} '
                f'| {s["median_rms_z_over_amplitude"]:.2e} | {s["median_peak_over_need"]:.3g} |'
            )
    return '\n'.join(lines) + '\n'


def plot(outcomes, family: str, variants, path: str) -> None:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, (ax_rms, ax_peak) = plt.subplots(1, 2, figsize=(12, 4.5))
    for variant in variants:
        group = [o for o in outcomes if o.plant.startswith(family) and o.variant == variant]
        if not group:
            continue
        for ax, values in (
            (ax_rms, [o.rms_z_over_amplitude for o in group]),
            (ax_peak, [o.peak_over_need for o in group]),
        ):
            finite = np.sort([v if v is not None else np.inf for v in values])
            fraction = np.arange(1, finite.size + 1) / finite.size
            ax.step(np.clip(finite, 1e-6, 1e20), fraction, where='post', label=variant)
    for ax, limit, label in (
        (ax_rms, 1e-2, 'RMS z / A, last period'),
        (ax_peak, 10.0, 'peak |u| / F_need'),
    ):
        ax.axvline(limit, color='k', linestyle='--', linewidth=1)
        ax.set_xscale('log')
        ax.set_xlabel(label)
        ax.set_ylabel('fraction of plants at or below')
        ax.grid(True, which='both', alpha=0.3)
    ax_rms.legend(fontsize=8)
    fig.suptitle(f'{family}: {len(group)} random plants, friction unknown (dashed: "works")')
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format='png', dpi=90)
    plt.close(fig)
    write_output(path, buffer.getvalue(), '--plot')


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--families', default=','.join(FAMILIES))
    parser.add_argument('--variants', default=','.join(VARIANTS))
    parser.add_argument('--count', type=int, default=0, help='plants per family (0: defaults)')
    parser.add_argument('--seed', type=int, default=7)
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--scheduler', help='a Dask scheduler, tcp://HOST:PORT')
    parser.add_argument('--json', help='every outcome, one object each')
    parser.add_argument('--markdown', help='the table (default: stdout)')
    parser.add_argument('--plot', help='CDFs of RMS z / A and peak / F_need, one_tone family')
    args = parser.parse_args(argv)
    families = [f for f in args.families.split(',') if f]
    variants = [v for v in args.variants.split(',') if v]
    unknown = [f for f in families if f not in FAMILIES] + [
        v for v in variants if v not in VARIANTS
    ]
    if unknown:
        parser.error(f'unknown family or variant: {", ".join(unknown)}')
    outcomes = run(_jobs(families, variants, args.count, args.seed), args.workers, args.scheduler)
    text = table(outcomes, families, variants)
    added = _sensor_rms_u(outcomes)
    if added:
        text += (
            '\nRMS u the sensor adds (median over plants): '
            + ', '.join(f'{k} {v:.3g} N' for k, v in added.items())
            + '\n'
        )
    failures = [o for o in outcomes if o.status == 'error']
    for failure in failures[:5]:
        log(f'error: {failure.plant} ({failure.variant}): {failure.error}')
    if args.json:
        write_output(args.json, json.dumps([o.__dict__ for o in outcomes], indent=1), '--json')
    if args.plot and 'one_tone' in families:
        plot(outcomes, 'one_tone', variants, args.plot)
    if args.markdown:
        write_output(args.markdown, text, '--markdown')
    else:
        sys.stdout.write(text)
    return 1 if failures else 0


if __name__ == '__main__':
    sys.exit(main())
