"""Draw the Plot panels of a Foxglove layout from a recording, with matplotlib (no Foxglove).

::

    .venv/bin/python scripts/render_layout_preview.py RECORDING [--layout FILE] [--out FILE.png]

One subplot per Plot panel of the layout (docs/foxglove_layout.json by default), in the order
of its panel tree, each with the panel's title and the same message paths and labels, evaluated
on every message of the recording (rcac_friction_ros.recording.message_paths). The x axis is
what Foxglove's Plot panel shows with ``timestampMethod: receiveTime``: the log time less the
recording's first log time (s). This is a preview of what the layout shows, not a screenshot of
Foxglove.

RECORDING is a bag directory or an .mcap file. Exit status 0, or 2 with one line on stderr for
a recording or a layout it cannot read or a path it cannot evaluate.
"""

from __future__ import annotations

import argparse
import sys
from datetime import UTC, datetime
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT_LAYOUT = REPO / 'docs' / 'foxglove_layout.json'
DEFAULT_OUT = REPO / 'docs' / 'figures' / 'foxglove_layout_preview.png'
FIGURE_WIDTH_IN = 11.0
PANEL_HEIGHT_IN = 2.1
FIGURE_DPI = 100
EXIT_USAGE = 2


def build_parser() -> argparse.ArgumentParser:
    from rcac_friction_ros.cli.arguments import HelpFormatter, OneLineParser, docstring_help

    description, epilog = docstring_help(__doc__)
    parser = OneLineParser(
        prog='scripts/render_layout_preview.py',
        description=description,
        epilog=epilog,
        formatter_class=HelpFormatter,
    )
    parser.add_argument('recording', type=Path, help='bag directory or .mcap file')
    parser.add_argument(
        '--layout',
        type=Path,
        metavar='FILE',
        default=DEFAULT_LAYOUT,
        help='Foxglove layout (default: docs/foxglove_layout.json)',
    )
    parser.add_argument(
        '--out',
        type=Path,
        metavar='FILE.png',
        default=DEFAULT_OUT,
        help='PNG to write (default: docs/figures/foxglove_layout_preview.png)',
    )
    return parser


def _first_log_time_ns(recording: Path) -> int:
    """The recording's first log time (Foxglove's start of the timeline)."""
    from rcac_friction_ros.recording.reader import scan_recording

    return min(
        span.first_log_time_ns for scan in scan_recording(recording) for span in scan.chunks
    )


def render(recording: Path, layout_path: Path, out: Path) -> list[str]:
    """Write the preview of ``layout_path``'s Plot panels for ``recording`` to ``out``; returns
    one line per panel (title, series, messages)."""
    from matplotlib.figure import Figure

    from rcac_friction_ros.recording.message_paths import layout_plots, load_layout, path_series
    from rcac_friction_ros.recording.reader import read_raw

    panels = layout_plots(load_layout(layout_path))
    series = path_series(recording, [path for panel in panels for path, _ in panel.series])
    start_ns = _first_log_time_ns(recording)
    info = read_raw(recording, topics=()).metadata.get('rcac_friction_ros', {})
    figure = Figure(
        figsize=(FIGURE_WIDTH_IN, PANEL_HEIGHT_IN * len(panels) + 0.8),
        dpi=FIGURE_DPI,
        layout='constrained',
    )
    axes = figure.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    lines = []
    for ax, panel in zip(axes, panels, strict=True):
        for path, label in panel.series:
            log_times_ns, values = series[path]
            ax.plot((log_times_ns - start_ns) / 1e9, values, lw=0.9, label=f'{label}  [{path}]')
        ax.set_title(panel.title, fontsize=10, loc='left')
        ax.legend(loc='upper right', fontsize=7, framealpha=0.8)
        ax.grid(alpha=0.3)
        counts = ', '.join(str(series[path][1].size) for path, _ in panel.series)
        lines.append(f'{panel.title}: {len(panel.series)} series, {counts} messages')
    axes[-1].set_xlabel('log time - first log time (s)  (Foxglove Plot, receive time)')
    start = datetime.fromtimestamp(start_ns / 1e9, tz=UTC).isoformat(timespec='seconds')
    scenario = info.get('scenario_name', '?')
    figure.suptitle(
        f'The panels of {layout_path.name}, drawn by scripts/render_layout_preview.py from a '
        f'recording\n({scenario}, first log time {start}; matplotlib, not a Foxglove screenshot)',
        fontsize=10,
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out, dpi=FIGURE_DPI)
    return lines


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from rcac_friction_ros.recording.message_paths import MessagePathError
    from rcac_friction_ros.recording.metadata import RecordingError

    try:
        lines = render(args.recording, args.layout, args.out)
    except (MessagePathError, RecordingError, OSError, ValueError, KeyError) as error:
        print(f'scripts/render_layout_preview.py: error: {error}', file=sys.stderr)
        return EXIT_USAGE
    for line in lines:
        print(line)
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
