"""``rcac-friction``: drive one friction model along a recorded motion.

::

    rcac-friction MODEL [--params FILE] --input motion.csv --output force.csv [--plot loop.png]

MODEL is one of the registered friction models with settings (``core.friction.registry``:
dahl, lugre, maxwell_slip, static, gms).

The input CSV has a header line with (at least) the columns ``t`` (s) and ``q`` (m), in any
order; other columns are ignored and the motion is linear between samples. The output CSV has
the columns ``t,q,F`` at the same instants, ``F`` (N) being the friction force at that instant in
the sign of Eq. (2): positive when it opposes positive motion. A rate-dependent model (LuGre,
static) sees the velocity of the interval that ends at the sample. The model starts relaxed at
q(0): zero force, zero bristle deflection, Maxwell-slip elements at q(0).

``--params`` names a YAML mapping of the setting names of the chosen model (its config in
:mod:`~rcac_friction_ros.core.friction`) to values; without it the paper's values are used.

Limits: a motion file of at most MAX_MOTION_ROWS data rows and MAX_MOTION_BYTES bytes, UTF-8
CSV; |t| (s), |q| (m) and the velocity of every interval (m/s) at most
``core.spec.MAGNITUDE_LIMIT``, the bound within which every accepted setting gives finite
forces. Errors in the arguments, the parameter file or the motion file (and a force or energy
that is not finite, which the bounds rule out) print one line on stderr and return 2; the
output files are written to temporary files and published only once everything succeeded
(``output_files``: a regular file is replaced atomically, a device or FIFO written in place, a
symlink written through).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import math
import stat
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ..core.friction import (
    CONFIG_CLASSES,
    TITLES,
    FrictionConfigBase,
    FrictionModel,
    friction_config,
)
from ..core.spec import MAGNITUDE_LIMIT, field_specs
from ..output_files import OutputPathError, check_output_path, staged_output
from .arguments import OneLineParser

PROGRAM = 'rcac-friction'
EXIT_USAGE = 2

MODEL_SETTINGS = {
    model: field_specs(config_class)
    for model, config_class in CONFIG_CLASSES.items()
    if field_specs(config_class)
}
"""The models the tool drives and their declared settings (``none`` has nothing to drive)."""


MOTION_COLUMNS = ('t', 'q')
MOTION_UNITS = {'t': 's', 'q': 'm'}
MAX_MOTION_ROWS = 1_000_000
"""Most data rows of a motion file (1000 s at 1 kHz): 6 s and 300 MB for LuGre or GMS at this
bound (measured, reading, computing and writing)."""
MAX_MOTION_BYTES = 200_000_000
"""Largest motion file: 200 bytes a row at the row bound (extra columns included)."""
MAX_PARAMS_BYTES = 1_000_000
"""Largest parameter file (a few settings take a few hundred bytes)."""
MAX_SHOWN_CHARS = 40
"""Longest input text quoted in a message."""


class ToolError(Exception):
    """A user error reported as one line on stderr with exit code 2."""


# --------------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------------


def _is_number(value: object) -> bool:
    """A YAML int or float within the range of a double (10**400 is not)."""
    if not isinstance(value, int | float) or isinstance(value, bool):
        return False
    try:
        float(value)
    except OverflowError:
        return False
    return True


def _number_error(source: str, key: str, value: object) -> ToolError:
    hint = ''
    if isinstance(value, str):
        try:
            float(value)
        except ValueError:
            pass
        else:  # PyYAML (YAML 1.1) reads 1e5 as text; 1.0e+5 is a float
            hint = ' (YAML reads numbers like 1e5 as text: write 1.0e+5)'
    return ToolError(
        f'{source}: parameter {key!r} must be a number, got {type(value).__name__} {value!r}{hint}'
    )


def parameter_overrides(mapping: object, model: str, source: str) -> dict[str, object]:
    """Check a parameter mapping against the keys and types of ``model``.

    Parameters
    ----------
    mapping : the loaded YAML document (None for an empty file).
    model : the model the command runs.
    source : the file name, used in error messages.

    Returns
    -------
    dict of the model config's keyword arguments (floats, or tuples of floats for the
    settings declared as lists); ranges are checked by the config itself.

    Raises
    ------
    ToolError naming the offending key: not a mapping, 'model' given, unknown key, key of
    another model, or a value of the wrong type.
    """
    if mapping is None:
        return {}
    if not isinstance(mapping, dict):
        raise ToolError(
            f'{source}: expected a mapping of parameter names to values, '
            f'got {type(mapping).__name__}'
        )
    settings = MODEL_SETTINGS[model]
    allowed = tuple(settings)
    allowed_text = f'allowed for {model}: {", ".join(allowed)}'
    overrides: dict[str, object] = {}
    for key, value in mapping.items():
        if key == 'model':
            raise ToolError(
                f"{source}: 'model' cannot be set in the parameter file; it is the "
                f'first argument of {PROGRAM} ({allowed_text})'
            )
        if key not in allowed:
            owners = [name for name, keys in MODEL_SETTINGS.items() if key in keys]
            if owners:
                raise ToolError(
                    f'{source}: parameter {key!r} belongs to {", ".join(owners)}, '
                    f'not to {model} ({allowed_text})'
                )
            raise ToolError(f'{source}: unknown parameter {key!r} ({allowed_text})')
        if settings[key].spec.type == 'double_array':
            if not isinstance(value, list):
                raise ToolError(
                    f'{source}: parameter {key!r} must be a list with one number per '
                    f'element, got {type(value).__name__} {value!r}'
                )
            for index, item in enumerate(value):
                if not _is_number(item):
                    raise _number_error(source, f'{key}[{index}]', item)
            overrides[key] = tuple(float(item) for item in value)
        else:
            if not _is_number(value):
                raise _number_error(source, key, value)
            overrides[key] = float(value)
    return overrides


def load_config(model: str, params_path: Path | None) -> FrictionConfigBase:
    """The config of ``model``: paper values, overridden by the YAML file if given."""
    if params_path is None:
        return friction_config(model=model)
    import yaml

    from ..scenarios.loader import StrictLoader  # deferred: it loads the controllers (0.7 s)

    class ParameterLoader(StrictLoader):
        """The scenario files' YAML loader (no aliases, no duplicate keys)."""

        DOCUMENT = 'a parameter file'

    text = _read_text(params_path, MAX_PARAMS_BYTES, 'YAML text file')
    try:
        document = yaml.load(text, Loader=ParameterLoader)  # a SafeLoader subclass
    except yaml.YAMLError as error:
        mark = getattr(error, 'problem_mark', None)
        where = f'{params_path}:{mark.line + 1}:{mark.column + 1}' if mark else f'{params_path}'
        problem = getattr(error, 'problem', None) or str(error).splitlines()[0]
        raise ToolError(f'{where}: invalid YAML: {problem}') from None
    except RecursionError:
        raise ToolError(
            f'{params_path}: nested too deeply: allowed a mapping of settings'
        ) from None
    overrides = parameter_overrides(document, model, str(params_path))
    try:
        return friction_config(model=model, **overrides)
    except ValueError as error:
        raise ToolError(f'{params_path}: {error}') from None


# --------------------------------------------------------------------------------------------
# Motion input
# --------------------------------------------------------------------------------------------


def _read_text(path: Path, max_bytes: int, kind: str) -> str:
    """The UTF-8 text (a byte-order mark dropped) of the regular file ``path``, at most
    ``max_bytes`` long; ToolError naming the file otherwise."""
    try:
        status = path.stat()
        if not stat.S_ISREG(status.st_mode):
            what = 'a directory' if stat.S_ISDIR(status.st_mode) else 'not a regular file'
            raise ToolError(f'{path}: {what}: allowed a {kind}')
        if status.st_size > max_bytes:
            raise ToolError(
                f'{path}: {status.st_size:,} bytes is too large: allowed a {kind} of at most '
                f'{max_bytes:,} bytes'
            )
        data = path.read_bytes()
    except FileNotFoundError:
        raise ToolError(f'{path}: no such file') from None
    except OSError as error:
        raise ToolError(f'{path}: cannot read: {error.strerror}') from None
    try:
        return data.decode('utf-8-sig')
    except UnicodeDecodeError as error:
        raise ToolError(
            f'{path}: not a UTF-8 text file (byte {error.start}): allowed a {kind}'
        ) from None


def _shown(text: str) -> str:
    """``text`` quoted for a message, cut to MAX_SHOWN_CHARS characters."""
    if len(text) <= MAX_SHOWN_CHARS:
        return repr(text)
    return f'{text[:MAX_SHOWN_CHARS]!r}... ({len(text):,} characters)'


def _motion_rows(path: Path):
    """(line, fields) of every non-blank row of the motion file, the header first."""
    rows = csv.reader(
        io.StringIO(_read_text(path, MAX_MOTION_BYTES, 'CSV text file'), newline=''), strict=True
    )
    while True:
        try:
            row = next(rows)
        except StopIteration:
            return
        except csv.Error as error:
            raise ToolError(f'{path}:{rows.line_num}: not valid CSV: {error}') from None
        if any(field.strip() for field in row):
            yield rows.line_num, row


def _motion_value(path: Path, line: int, column: str, index: int, row: list[str]) -> float:
    """The number in field ``index`` of ``row``: finite, |value| <= MAGNITUDE_LIMIT."""
    where = f'{path}:{line}: column {column!r} (field {index + 1})'
    if index >= len(row):
        raise ToolError(f'{where}: missing (the row has {len(row)} fields)')
    text = row[index].strip()
    try:
        value = float(text)
    except ValueError:
        raise ToolError(f'{where}: {_shown(text)} is not a number') from None
    if not math.isfinite(value):
        raise ToolError(f'{where}: {_shown(text)} is not finite')
    if not abs(value) <= MAGNITUDE_LIMIT:
        unit = MOTION_UNITS[column]
        raise ToolError(
            f'{where}: {value!r} {unit} is invalid: allowed |{column}| <= '
            f'{MAGNITUDE_LIMIT:g} {unit} (the models stay finite within it)'
        )
    return value


def read_motion(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Read the ``t`` (s) and ``q`` (m) columns of a CSV file with a header line.

    Returns
    -------
    times_s, positions_m : (n,) float arrays, 2 <= n <= MAX_MOTION_ROWS, t strictly
        increasing; |t|, |q| and every interval's |dq/dt| at most MAGNITUDE_LIMIT (s, m, m/s).

    Raises
    ------
    ToolError naming the file, and the line and column of the first bad value.
    """
    rows = _motion_rows(path)
    first = next(rows, None)
    if first is None:
        raise ToolError(f'{path}: empty file; expected a header line with the columns t,q')
    header_line, header = first
    names = [field.strip() for field in header]
    indices = {}
    for column in MOTION_COLUMNS:
        count = names.count(column)
        if count > 1:
            raise ToolError(f'{path}:{header_line}: column {column!r} appears {count} times')
        if count == 1:
            indices[column] = names.index(column)
    missing = [column for column in MOTION_COLUMNS if column not in indices]
    if missing:
        shown = _shown(','.join(names))
        raise ToolError(
            f'{path}:{header_line}: missing column(s) {", ".join(map(repr, missing))} '
            f'(header: {shown}; expected columns t (s) and q (m))'
        )
    times_s: list[float] = []
    positions_m: list[float] = []
    previous_line = header_line
    for line, row in rows:
        if len(times_s) == MAX_MOTION_ROWS:
            raise ToolError(
                f'{path}:{line}: more than {MAX_MOTION_ROWS:,} data rows: allowed at most '
                f'{MAX_MOTION_ROWS:,} samples'
            )
        t = _motion_value(path, line, 't', indices['t'], row)
        q = _motion_value(path, line, 'q', indices['q'], row)
        if times_s and not t > times_s[-1]:
            raise ToolError(
                f"{path}:{line}: column 't' (field {indices['t'] + 1}): t = {t!r} s "
                f'is not greater than t = {times_s[-1]!r} s on line {previous_line}; '
                'times must increase strictly'
            )
        if times_s and not abs(q - positions_m[-1]) <= MAGNITUDE_LIMIT * (t - times_s[-1]):
            speed = abs(q - positions_m[-1]) / (t - times_s[-1])
            raise ToolError(
                f'{path}:{line}: the velocity from line {previous_line} is {speed:.3g} m/s: '
                f'allowed |dq/dt| <= {MAGNITUDE_LIMIT:g} m/s (the models stay finite within it)'
            )
        times_s.append(t)
        positions_m.append(q)
        previous_line = line
    if len(times_s) < 2:
        raise ToolError(f'{path}: {len(times_s)} data row(s); need at least 2 samples of t,q')
    return np.array(times_s), np.array(positions_m)


# --------------------------------------------------------------------------------------------
# Outputs
# --------------------------------------------------------------------------------------------


def write_force_csv(
    path: Path, times_s: np.ndarray, positions_m: np.ndarray, forces_n: np.ndarray
) -> None:
    """Write ``t,q,F`` with round-trip (shortest exact) float formatting."""
    with path.open('w', encoding='utf-8', newline='') as stream:
        writer = csv.writer(stream, lineterminator='\n')
        writer.writerow(('t', 'q', 'F'))
        for row in zip(times_s.tolist(), positions_m.tolist(), forces_n.tolist(), strict=True):
            writer.writerow([repr(value) for value in row])


def supported_plot_formats() -> set[str]:
    from matplotlib.figure import Figure

    return set(Figure().canvas.get_supported_filetypes())


def plot_hysteresis(
    path: Path,
    plot_format: str,
    model: str,
    times_s: np.ndarray,
    positions_m: np.ndarray,
    forces_n: np.ndarray,
    dissipated_j: float,
) -> None:
    """Hysteresis loop F vs q coloured by time (large), F vs t and q vs t (small), on Agg."""
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure

    figure = Figure(figsize=(11.0, 5.5), dpi=110, layout='constrained')
    figure.suptitle(
        f'{TITLES[model]} friction along the input motion ({times_s.size} samples)',
        fontsize=12,
    )
    grid = figure.add_gridspec(2, 2, width_ratios=(1.5, 1.0))
    loop_axes = figure.add_subplot(grid[:, 0])
    force_axes = figure.add_subplot(grid[0, 1])
    position_axes = figure.add_subplot(grid[1, 1], sharex=force_axes)

    points = np.column_stack((positions_m, forces_n))
    path_segments = LineCollection(
        np.stack((points[:-1], points[1:]), axis=1), cmap='viridis', linewidths=1.4
    )
    path_segments.set_array(times_s[1:])
    loop_axes.add_collection(path_segments)
    loop_axes.autoscale_view()
    figure.colorbar(path_segments, ax=loop_axes, label='time t (s)', pad=0.01, aspect=40)
    loop_axes.plot(positions_m[0], forces_n[0], 'o', color='tab:red', ms=6, label='start')
    loop_axes.plot(positions_m[-1], forces_n[-1], 's', color='black', ms=5, label='end')
    loop_axes.axhline(0.0, color='0.6', lw=0.6, zorder=0)
    loop_axes.axvline(positions_m[0], color='0.6', lw=0.6, zorder=0)
    loop_axes.set_xlabel('position q (m)')
    loop_axes.set_ylabel('friction force F (N), positive opposing +q motion')
    loop_axes.set_title(
        f'hysteresis loop; dissipated sum F dq = {dissipated_j:.4g} J', loc='left', fontsize=10
    )
    loop_axes.legend(loc='upper left', fontsize=9)

    force_axes.plot(times_s, forces_n, color='tab:blue', lw=1.0)
    force_axes.set_ylabel('force F (N)')
    force_axes.set_title('force and position over time', loc='left', fontsize=10)
    force_axes.tick_params(labelbottom=False)
    position_axes.plot(times_s, positions_m, color='tab:orange', lw=1.0)
    position_axes.set_ylabel('position q (m)')
    position_axes.set_xlabel('time t (s)')
    for axes in (loop_axes, force_axes, position_axes):
        axes.grid(True, alpha=0.3)
    figure.savefig(path, format=plot_format)


# --------------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------------


def dissipated_energy_j(model: str, positions_m: np.ndarray, forces_n: np.ndarray) -> float:
    """Work done against friction along the data, the sum of F dq over the intervals (J).

    The static map's force is constant over an interval (it is F_k, Eq. (2) sign), so
    sum F_k dq_k is exact. The models with state (Dahl, LuGre, Maxwell-slip) vary continuously
    within an interval; the trapezoid (F_(k-1) + F_k) / 2 dq_k is second-order accurate and,
    unlike the end value, adds no spurious O(dq) work on an elastic (hysteresis-free) path.
    """
    steps_m = np.diff(positions_m)
    if model == 'static':
        return float(np.sum(forces_n[1:] * steps_m))
    return float(np.sum(0.5 * (forces_n[1:] + forces_n[:-1]) * steps_m))


def _check_finite(
    path: Path,
    model: str,
    times_s: np.ndarray,
    positions_m: np.ndarray,
    forces_n: np.ndarray,
    dissipated_j: float,
) -> None:
    """ToolError unless every force and the dissipated energy are finite (nothing is written
    then). The settings' and the motion's bounds are chosen so that this never fires
    (test_finite_results.py); it stays as the last guard against writing NaN."""
    bad = np.flatnonzero(~np.isfinite(forces_n))
    if bad.size:
        k = int(bad[0])
        t, q, force = float(times_s[k]), float(positions_m[k]), float(forces_n[k])
        raise ToolError(
            f'{path}: data row {k + 1} (t = {t!r} s, q = {q!r} m): the {model} force '
            f'F = {force!r} N is not finite: allowed settings and motion whose force is finite'
        )
    if not math.isfinite(dissipated_j):
        raise ToolError(
            f'{path}: the dissipated energy sum F dq = {dissipated_j!r} J is not finite: '
            'allowed a motion whose energy is finite'
        )


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog=PROGRAM,
        description=(
            f'Friction force of one model ({", ".join(TITLES[m] for m in MODEL_SETTINGS)}) '
            'along a sampled motion q(t), linear between samples, starting relaxed at q(0).'
        ),
    )
    parser.add_argument('model', choices=tuple(MODEL_SETTINGS), help='friction model')
    parser.add_argument(
        '--params',
        type=Path,
        metavar='FILE',
        help="YAML mapping of the model's settings (default: the paper's values)",
    )
    parser.add_argument(
        '--input', type=Path, required=True, metavar='CSV', help='motion: columns t (s), q (m)'
    )
    parser.add_argument(
        '--output',
        type=Path,
        required=True,
        metavar='CSV',
        help='force: columns t, q, F (N, positive when opposing positive motion)',
    )
    parser.add_argument('--plot', type=Path, metavar='IMAGE', help='hysteresis plot (e.g. .png)')
    return parser


def run(args: argparse.Namespace, print_line: Callable[[str], None]) -> None:
    """Read, compute, write: the whole command once the arguments are parsed."""
    for path, option in ((args.output, '--output'), (args.plot, '--plot')):
        if path is not None:
            try:
                check_output_path(path, option)
            except OutputPathError as error:
                raise ToolError(str(error)) from None
    plot_format = None
    if args.plot is not None:
        plot_format = args.plot.suffix.lstrip('.').lower()
        formats = supported_plot_formats()
        if plot_format not in formats:
            raise ToolError(
                f'{args.plot}: unsupported plot format {plot_format!r} '
                f'(use one of: {", ".join(sorted(formats))})'
            )
    config = load_config(args.model, args.params)
    times_s, positions_m = read_motion(args.input)

    model = FrictionModel(config, position_m=float(positions_m[0]))
    forces_n = model.response(times_s, positions_m)
    with np.errstate(all='ignore'):  # a non-finite sum is reported below, not warned about
        dissipated_j = dissipated_energy_j(args.model, positions_m, forces_n)
    _check_finite(args.input, args.model, times_s, positions_m, forces_n, dissipated_j)

    outputs = [
        (
            args.output,
            lambda path: write_force_csv(path, times_s, positions_m, forces_n),
            '--output',
        )
    ]
    if args.plot is not None:
        outputs.append(
            (
                args.plot,
                lambda path: plot_hysteresis(
                    path, plot_format, args.model, times_s, positions_m, forces_n, dissipated_j
                ),
                '--plot',
            )
        )
    try:
        with contextlib.ExitStack() as published:  # published once every one is written
            for final_path, write, option in outputs:
                write(published.enter_context(staged_output(final_path, option)))
    except OSError as error:
        raise ToolError(f'cannot write output: {error}') from None
    except OutputPathError as error:
        raise ToolError(str(error)) from None

    print_line(
        f'{args.model}: {times_s.size} samples, t = {times_s[0]:.6g} .. {times_s[-1]:.6g} s, '
        f'q = {positions_m.min():.6g} .. {positions_m.max():.6g} m'
    )
    print_line(f'force F = {forces_n.min():.6g} .. {forces_n.max():.6g} N')
    print_line(f'dissipated energy sum F dq = {dissipated_j:.6g} J')
    written = [str(path) for path, _, _ in outputs]
    print_line(f'wrote {", ".join(written)}')


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``rcac-friction``; returns the exit status (0 ok, 2 bad input)."""
    args = build_parser().parse_or_status(argv)
    if isinstance(args, int):  # --help, or a usage error already printed
        return args
    try:
        run(args, print)
    except ToolError as error:
        print(f'{PROGRAM}: error: {error}', file=sys.stderr)
        return EXIT_USAGE
    return 0


if __name__ == '__main__':
    sys.exit(main())
