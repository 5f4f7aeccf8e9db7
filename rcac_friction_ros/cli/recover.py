"""``rcac-recover``: rewrite an unfinished or damaged recording as a complete bag.

::

    rcac-recover RUN_DIR|RUN.mcap [--out DIR | --in-place]

A recorder stopped by SIGKILL, a crash or a power loss leaves an MCAP file without summary and
``metadata.yaml``; its intact records (all but the last half second or so, see
:mod:`rcac_friction_ros.recording.writer`) are written to a new bag: ``RUN_DIR_recovered``
beside the input (``--out DIR`` elsewhere), or over the input with ``--in-place`` (through a
temporary file renamed over it). The new bag is chunked and indexed with a summary and
``metadata.yaml``, and carries a ``recovery`` record (what was read, how many messages);
``rcac-analyze``, ``mcap_replay``, ``ros2 bag`` and ``rosbags`` read it. A run directory of
``scripts/run_experiment.sh`` stands for its ``recording/`` bag (a line on stderr says so); a
symlinked file is recovered in place through the link. A complete recording is
left alone. Prints one line saying what was found and recovered; a path that is not a
recording prints one line on stderr and returns 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from ..interface import exit_codes
from ..recording import RecordingError, locate_recording, recover
from .arguments import HelpFormatter, docstring_help

PROGRAM = 'rcac-recover'


def build_parser() -> argparse.ArgumentParser:
    description, epilog = docstring_help(__doc__)
    parser = argparse.ArgumentParser(
        prog=PROGRAM, description=description, epilog=epilog, formatter_class=HelpFormatter
    )
    parser.add_argument(
        'recording',
        type=Path,
        metavar='RUN_DIR|RUN.mcap',
        help='bag directory, .mcap file, or run_experiment.sh run directory',
    )
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        '--out', type=Path, metavar='DIR', help='bag directory to write (default RUN_recovered)'
    )
    where.add_argument(
        '--in-place', action='store_true', help='replace the input (temporary file, renamed)'
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        recording, note = locate_recording(args.recording)
        if note:
            print(f'{PROGRAM}: {note}', file=sys.stderr)
        report = recover(recording, args.out, in_place=args.in_place)
    except RecordingError as error:
        print(f'{PROGRAM}: error: {error}', file=sys.stderr)
        return exit_codes.USAGE
    except OSError as error:
        print(
            f'{PROGRAM}: error: {error.filename or args.recording}: {error.strerror}',
            file=sys.stderr,
        )
        return exit_codes.USAGE
    print(f'{PROGRAM}: {report.describe()}')
    return exit_codes.OK


if __name__ == '__main__':
    sys.exit(main())
