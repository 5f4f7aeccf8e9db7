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
Errors in the arguments, the parameter file or the motion file print one line on stderr and
return 2; the output files are written to temporary files and renamed only once everything
succeeded.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import tempfile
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
from ..core.spec import field_specs

PROGRAM = 'rcac-friction'
EXIT_USAGE = 2

MODEL_SETTINGS = {
    model: field_specs(config_class)
    for model, config_class in CONFIG_CLASSES.items()
    if field_specs(config_class)
}
"""The models the tool drives and their declared settings (``none`` has nothing to drive)."""


MOTION_COLUMNS = ('t', 'q')


class ToolError(Exception):
    """A user error reported as one line on stderr with exit code 2."""


# --------------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------------


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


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

    text = _read_text(params_path)
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as error:
        mark = getattr(error, 'problem_mark', None)
        where = f'{params_path}:{mark.line + 1}:{mark.column + 1}' if mark else f'{params_path}'
        problem = getattr(error, 'problem', None) or str(error).splitlines()[0]
        raise ToolError(f'{where}: invalid YAML: {problem}') from None
    overrides = parameter_overrides(document, model, str(params_path))
    try:
        return friction_config(model=model, **overrides)
    except ValueError as error:
        raise ToolError(f'{params_path}: {error}') from None


# --------------------------------------------------------------------------------------------
# Motion input
# --------------------------------------------------------------------------------------------


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding='utf-8')
    except FileNotFoundError:
        raise ToolError(f'{path}: no such file') from None
    except UnicodeDecodeError:
        raise ToolError(f'{path}: not a UTF-8 text file') from None
    except OSError as error:
        raise ToolError(f'{path}: cannot read: {error.strerror}') from None


def read_motion(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Read the ``t`` (s) and ``q`` (m) columns of a CSV file with a header line.

    Returns
    -------
    times_s, positions_m : (n,) float arrays, n >= 2, t strictly increasing, all finite.

    Raises
    ------
    ToolError naming the file, and the line and column of the first bad value.
    """
    rows = csv.reader(_read_text(path).splitlines())
    header = next((row for row in rows if any(field.strip() for field in row)), None)
    if header is None:
        raise ToolError(f'{path}: empty file; expected a header line with the columns t,q')
    header_line = rows.line_num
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
        raise ToolError(
            f'{path}:{header_line}: missing column(s) {", ".join(map(repr, missing))} '
            f'(header: {",".join(names)}; expected columns t (s) and q (m))'
        )
    times_s: list[float] = []
    positions_m: list[float] = []
    previous_line = header_line
    for row in rows:
        if not any(field.strip() for field in row):
            continue
        line = rows.line_num
        values = {}
        for column, index in indices.items():
            where = f'{path}:{line}: column {column!r} (field {index + 1})'
            if index >= len(row):
                raise ToolError(f'{where}: missing (the row has {len(row)} fields)')
            text = row[index].strip()
            try:
                value = float(text)
            except ValueError:
                raise ToolError(f'{where}: {text!r} is not a number') from None
            if not math.isfinite(value):
                raise ToolError(f'{where}: {text!r} is not finite')
            values[column] = value
        if times_s and not values['t'] > times_s[-1]:
            raise ToolError(
                f"{path}:{line}: column 't' (field {indices['t'] + 1}): t = {values['t']!r} s "
                f'is not greater than t = {times_s[-1]!r} s on line {previous_line}; '
                'times must increase strictly'
            )
        times_s.append(values['t'])
        positions_m.append(values['q'])
        previous_line = line
    if len(times_s) < 2:
        raise ToolError(f'{path}: {len(times_s)} data row(s); need at least 2 samples of t,q')
    return np.array(times_s), np.array(positions_m)


# --------------------------------------------------------------------------------------------
# Outputs
# --------------------------------------------------------------------------------------------


def _temporary_sibling(path: Path) -> Path:
    """A fresh, empty file next to ``path`` (same directory, so the final rename is atomic)."""
    try:
        descriptor, name = tempfile.mkstemp(
            dir=path.parent, prefix=f'.{path.name}.', suffix=f'.tmp{path.suffix}'
        )
    except FileNotFoundError:
        raise ToolError(f'{path}: cannot write: directory {path.parent} does not exist') from None
    except OSError as error:
        raise ToolError(f'{path}: cannot write: {error.strerror}') from None
    os.close(descriptor)
    umask = os.umask(0)  # mkstemp creates 0600; give the output the usual 0666 & ~umask
    os.umask(umask)
    os.chmod(name, 0o666 & ~umask)
    return Path(name)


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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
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
    dissipated_j = dissipated_energy_j(args.model, positions_m, forces_n)

    outputs = [(args.output, lambda path: write_force_csv(path, times_s, positions_m, forces_n))]
    if args.plot is not None:
        outputs.append(
            (
                args.plot,
                lambda path: plot_hysteresis(
                    path, plot_format, args.model, times_s, positions_m, forces_n, dissipated_j
                ),
            )
        )
    temporaries: list[tuple[Path, Path]] = []
    try:
        for final_path, write in outputs:
            temporary = _temporary_sibling(final_path)
            temporaries.append((temporary, final_path))
            write(temporary)
        for temporary, final_path in temporaries:
            os.replace(temporary, final_path)
    except OSError as error:
        raise ToolError(f'cannot write output: {error}') from None
    finally:
        for temporary, _ in temporaries:
            temporary.unlink(missing_ok=True)

    print_line(
        f'{args.model}: {times_s.size} samples, t = {times_s[0]:.6g} .. {times_s[-1]:.6g} s, '
        f'q = {positions_m.min():.6g} .. {positions_m.max():.6g} m'
    )
    print_line(f'force F = {forces_n.min():.6g} .. {forces_n.max():.6g} N')
    print_line(f'dissipated energy sum F dq = {dissipated_j:.6g} J')
    written = [str(path) for path, _ in outputs]
    print_line(f'wrote {", ".join(written)}')


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``rcac-friction``; returns the exit status (0 ok, 2 bad input)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_request:  # --help (0) or a usage error (2, already printed)
        return int(exit_request.code or 0)
    try:
        run(args, print)
    except ToolError as error:
        print(f'{PROGRAM}: error: {error}', file=sys.stderr)
        return EXIT_USAGE
    return 0


if __name__ == '__main__':
    sys.exit(main())
