"""``rcac-analyze``: the metrics and figure of ``rcac-sim`` for a recorded run.

::

    rcac-analyze RUN_DIR|RUN.mcap [--json FILE] [--plot FILE.png] [--compare-offline]

RUN_DIR is a bag directory written by ``mcap_recorder`` (or ``write_result_to_mcap``), or the
run directory ``scripts/run_experiment.sh`` writes (its ``recording/`` bag is read, and a line
on stderr says so); RUN.mcap an MCAP file. The run is rebuilt from the header stamps and the
scenario in the file's metadata (:func:`rcac_friction_ros.recording.load_run`), then analysed
exactly like an offline run: same table, same JSON keys, same figure, and in the JSON a
``recording`` entry (files, per-topic integrity, messages dropped per topic and reason, fault
events). On stderr: an unfinished recording (a killed recorder: read as far as it is intact,
``rcac-recover`` makes it complete), missing samples, one line for the bad messages dropped
(truncated, NaN, wrong length, stamps off the grid or outside the run, duplicates) and the
fault events of /rcac/events (counts per fault and node, the first few), and the misuse
checks of ``rcac-sim`` on the recorded run, the force limit from the recorded scenario (one
``warning:`` line each; the exit status is unchanged). Bad input (no such
file, not an MCAP file, a damaged one, bad metadata.yaml, no scenario metadata, missing topics)
prints one line on stderr and returns 2; a run the controller stopped returns 1.

``--compare-offline`` also simulates the recorded scenario offline over the recorded samples
and prints the largest differences of force and positions: a lockstep run is bit-identical,
a realtime run shows what its timing cost.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..core.engine import SimulationResult, simulate
from ..recording import LoadedRun, RecordingError, load_run, locate_recording
from ..scenarios import ScenarioError
from .arguments import HelpFormatter, docstring_help
from .report import EXIT_USAGE, output_paths, report

PROGRAM = 'rcac-analyze'


def build_parser() -> argparse.ArgumentParser:
    description, epilog = docstring_help(__doc__)
    parser = argparse.ArgumentParser(
        prog=PROGRAM, description=description, epilog=epilog, formatter_class=HelpFormatter
    )
    parser.add_argument(
        'recording',
        metavar='RUN_DIR|RUN.mcap',
        help='bag directory, .mcap file, or run_experiment.sh run directory',
    )
    parser.add_argument('--json', type=Path, metavar='FILE', help='write the metrics as JSON')
    parser.add_argument('--plot', type=Path, metavar='FILE.png', help='write the figure')
    parser.add_argument(
        '--compare-offline',
        action='store_true',
        help='also run the scenario offline and print how far the recording is from it',
    )
    return parser


def offline_difference(recorded: SimulationResult) -> dict[str, float | int]:
    """The recorded run against the offline engine over the same samples: the largest
    |difference| of the force (N) and of the positions (m), over the samples recorded in both
    (a gap in the recording is NaN and left out), and how many samples that is."""
    scenario = recorded.scenario
    n = recorded.times_s.size
    offline = simulate(scenario, duration_s=n * scenario.plant.sample_period_s)
    force = recorded.control_n - offline.control_n[:n]
    positions = recorded.positions_m - offline.positions_m[:n]
    both = np.isfinite(force) & np.isfinite(positions).all(axis=1)
    return {
        'samples': int(both.sum()),
        'max_force_difference_n': float(np.max(np.abs(force[both]), initial=0.0)),
        'max_position_difference_m': float(np.max(np.abs(positions[both]), initial=0.0)),
    }


def _print_difference(difference: dict[str, float | int]) -> None:
    force, position = difference['max_force_difference_n'], difference['max_position_difference_m']
    verdict = 'bit-identical' if force == 0.0 and position == 0.0 else 'different'
    print(
        f'\nAgainst the offline simulator over {difference["samples"]} samples: max |force '
        f'difference| {force:.3g} N, max |position difference| {position:.3g} m ({verdict})'
    )


def _print_recording_notes(loaded: LoadedRun) -> None:
    """Recovery, problems, drops and fault events, on stderr."""
    if loaded.recovery:
        print(
            f'{PROGRAM}: recovered by rcac-recover from {loaded.recovery.get("source", "?")} '
            f'({loaded.recovery.get("source_state", "?")}): '
            f'{loaded.recovery.get("messages", "?")} messages',
            file=sys.stderr,
        )
    for line in loaded.problems():
        print(f'{PROGRAM}: warning: {line}', file=sys.stderr)
    events = loaded.events
    if events.messages:
        print(f'{PROGRAM}: {events.describe()}', file=sys.stderr)
        for line in events.first:
            print(f'{PROGRAM}: event: {line}', file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        json_path, plot_path = output_paths(args.json, args.plot)
        recording, note = locate_recording(args.recording)
        if note:
            print(f'{PROGRAM}: {note}', file=sys.stderr)
        loaded = load_run(recording)
    except (RecordingError, ScenarioError) as error:
        print(f'{PROGRAM}: error: {error}', file=sys.stderr)
        return EXIT_USAGE

    result = loaded.result
    info = loaded.info
    print(
        f'{recording}: scenario {result.scenario.name}, {result.times_s.size} samples'
        + (f', recorded {info["start_time"]}' if 'start_time' in info else '')
        + (
            f' by {info["package"]} {info["package_version"]}' if 'package_version' in info else ''
        ),
        file=sys.stderr,
    )
    _print_recording_notes(loaded)
    code = report(result, json_path, plot_path, PROGRAM, extra={'recording': loaded.report()})
    if args.compare_offline:
        _print_difference(offline_difference(result))
    return code


if __name__ == '__main__':
    sys.exit(main())
