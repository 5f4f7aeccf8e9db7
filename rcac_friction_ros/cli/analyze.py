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
fault events of /rcac/events (counts per fault and node, the first few), the changes of the
world the nodes applied or refused (/rcac/changes: one ``change:`` line each; the run's
events, which the analysis and ``--compare-offline`` apply, are those), and the misuse
checks of ``rcac-sim`` on the recorded run, the force limit from the recorded scenario (one
``warning:`` line each; the exit status is unchanged). Bad input (no such
file, not an MCAP file, a damaged one, bad metadata.yaml, no scenario metadata, missing topics)
prints one line on stderr and returns 2; a run the controller stopped returns 1.

``--compare-offline`` also simulates the recorded scenario offline over the recorded samples
(with the recorded ``loop.actuation_delay_samples``) and prints the largest differences of
force, positions and output y, and the first sample where the recording differs: a lockstep
run is bit-identical, a realtime run shows what its timing cost. For a realtime recording it
also prints, from its last /plant/timing message, how many forces were late or missing and
the first of each (the sample k of the force(k) that was; recordings from before those fields
say unknown): with none late or missing, and every r(k) at the controller in time, the
realtime run is bit-identical to the offline one. The JSON (``--json``) has the same numbers
under ``compare_offline``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..core.engine import SimulationResult, simulate
from ..interface.topics import TIMING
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
    """The recorded run against the offline engine (same scenario, so the same computation
    delay) over the same samples: the largest |difference| of the force (N), of the positions
    (m) and of the output y (m), over the samples recorded in both (a gap in the recording is
    NaN and left out), how many samples that is, and the first of them where force or a
    position differs at all (-1: none, bit-identical)."""
    scenario = recorded.scenario
    n = recorded.times_s.size
    offline = simulate(scenario, duration_s=n * scenario.plant.sample_period_s)
    force = recorded.control_n - offline.control_n[:n]
    positions = recorded.positions_m - offline.positions_m[:n]
    output = positions[:, scenario.plant.performance_index]
    both = np.isfinite(force) & np.isfinite(positions).all(axis=1)
    differs = both & ((force != 0.0) | (positions != 0.0).any(axis=1))
    return {
        'samples': int(both.sum()),
        'max_force_difference_n': float(np.max(np.abs(force[both]), initial=0.0)),
        'max_position_difference_m': float(np.max(np.abs(positions[both]), initial=0.0)),
        'max_output_difference_m': float(np.max(np.abs(output[both]), initial=0.0)),
        'first_difference_sample': int(np.argmax(differs)) if differs.any() else -1,
    }


def timing_faults(timing: dict[str, float] | None) -> dict[str, int | None] | None:
    """A realtime recording's late and missing forces (its last /plant/timing values): the
    counts and the first sample of each (-1: none; None: not recorded, an older recording);
    None for a recording without a valid timing message (lockstep, offline)."""
    if timing is None:
        return None

    def count(name: str) -> int | None:
        value = timing.get(name)
        return None if value is None else int(value)

    return {
        'late_forces': count('late_forces'),
        'missing_forces': count('missing_forces'),
        'first_late_sample': count('first_late_sample'),
        'first_missing_sample': count('first_missing_sample'),
        'deadline_misses': count('deadline_misses'),
    }


def _first_text(sample: int | None) -> str:
    if sample is None:
        return 'unknown (not recorded)'
    return 'none' if sample < 0 else f'force({sample})'


def _print_difference(
    difference: dict[str, float | int], faults: dict | None, delay_samples: int, realtime: bool
) -> None:
    force, position = difference['max_force_difference_n'], difference['max_position_difference_m']
    first = difference['first_difference_sample']
    print(
        f'\nAgainst the offline simulator (actuation delay {delay_samples}) over '
        f'{difference["samples"]} samples: max |force difference| {force:.3g} N, max |position '
        f'difference| {position:.3g} m ({"bit-identical" if first < 0 else "different"})'
    )
    if first >= 0:
        print(
            f'First difference at sample {first}; max |y - y_offline| '
            f'{difference["max_output_difference_m"]:.3g} m'
        )
    if faults is None:
        if realtime:
            print(f'Realtime timing: no valid {TIMING} message recorded (late/missing unknown)')
        return
    late, missing = faults['late_forces'], faults['missing_forces']
    print(
        f'Realtime timing: {late} late and {missing} missing forces (first missing: '
        f'{_first_text(faults["first_missing_sample"])}, first late: '
        f'{_first_text(faults["first_late_sample"])}), {faults["deadline_misses"]} deadline '
        'misses'
    )
    if late == 0 and missing == 0:
        print(
            'Nothing late or missing: '
            + (
                'bit-identical to the offline run, as it should be'
                if first < 0
                else 'yet different (did the controller take an older r(k)? its log says)'
            )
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
    for change in loaded.changes or ():
        print(f'{PROGRAM}: change: {change.node}: {change.describe()}', file=sys.stderr)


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
    extra = {'recording': loaded.report()}
    if args.compare_offline:
        difference = offline_difference(result)
        faults = timing_faults(loaded.timing)
        extra['compare_offline'] = {**difference, 'timing': faults}
    code = report(result, json_path, plot_path, PROGRAM, extra=extra)
    if args.compare_offline:
        delay = result.scenario.loop.actuation_delay_samples
        realtime = TIMING in loaded.messages_per_topic  # the recorder took the realtime topic
        _print_difference(difference, faults, delay, realtime)
    return code


if __name__ == '__main__':
    sys.exit(main())
