"""The sweep's figures: a heat map of one metric over a two-key grid, and a Pareto plot.

Both read the table's rows (dicts by column). Only rows whose metric is a finite number are
drawn. matplotlib is imported in the functions, on a bare Figure with an Agg canvas (no
pyplot state, no display needed), as :mod:`rcac_friction_ros.plotting` does.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .points import SCALE_SUFFIX, SweepPoint
from .spec import SweepSpec

FIGURE_DPI = 110
ANNOTATED_CELLS = 144
"""Heat-map cells are labelled with their value up to this many cells."""


def _number(value) -> float | None:
    """``value`` as a finite float, else None (missing, None, text, a bool, non-finite)."""
    if isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value):
        return float(value)
    return None


def numeric_columns(rows: Sequence[dict]) -> list[str]:
    """The columns holding a finite number in at least one row, in first-seen order."""
    columns: dict[str, None] = {}
    for row in rows:
        columns |= {key: None for key, value in row.items() if _number(value) is not None}
    return list(columns)


def non_dominated(x: Sequence[float], y: Sequence[float]) -> list[bool]:
    """Which points (x[i], y[i]) no other point dominates, both to be minimised: j dominates
    i when x[j] <= x[i] and y[j] <= y[i], one of them strictly. O(n log n): in order of x, a
    point is on the front when its y is below every y of a smaller x and the least of its x."""
    order = sorted(range(len(x)), key=lambda i: (x[i], y[i]))
    mask = [False] * len(order)
    lowest_y_of_smaller_x = math.inf
    start = 0
    while start < len(order):
        stop = start
        while stop < len(order) and x[order[stop]] == x[order[start]]:
            stop += 1
        least_y = y[order[start]]  # the group of one x is sorted by y
        for i in order[start:stop]:
            mask[i] = y[i] == least_y and y[i] < lowest_y_of_smaller_x
        lowest_y_of_smaller_x = min(lowest_y_of_smaller_x, least_y)
        start = stop
    return mask


def _figure(size_in: tuple[float, float]):
    # Agg canvas on a bare Figure: no pyplot, no global backend switch
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=size_in, dpi=FIGURE_DPI, layout='constrained')
    FigureCanvasAgg(figure)
    return figure


def _value_label(value) -> str:
    if isinstance(value, list):
        inner = ', '.join(_value_label(item) for item in value)
        return inner if len(value) == 1 else f'[{inner}]'
    if isinstance(value, float):
        return f'{value:.4g}'
    return str(value)


def _axis_labels(spec: SweepSpec, axis: int) -> list[str]:
    """Tick labels of a grid key: its values, or 'x<factor>' for a scale form."""
    values = spec.grid[axis].values
    if values.factors is not None:
        return [f'x{factor:g}' for factor in values.factors]
    return [_value_label(value) for value in values.values]


def heat_map_possible(spec: SweepSpec) -> bool:
    """A heat map needs exactly two grid keys and no random samples (one point per cell)."""
    return len(spec.grid) == 2 and not spec.random


def plot_heat_map(
    path: Path, spec: SweepSpec, points: Sequence[SweepPoint], rows: dict[int, dict], metric: str
) -> None:
    """``metric`` over the grid of two keys (the first along x), log colour scale; cells
    without a positive finite value stay blank."""
    from matplotlib.colors import LogNorm

    x_labels, y_labels = _axis_labels(spec, 0), _axis_labels(spec, 1)
    grid = np.full((len(y_labels), len(x_labels)), np.nan)
    for point in points:
        value = _number(rows.get(point.point_id, {}).get(metric))
        if value is not None and value > 0.0:
            grid[point.grid_index[1], point.grid_index[0]] = value
    size_in = (max(6.0, 3.5 + 0.9 * len(x_labels)), max(4.0, 1.5 + 0.5 * len(y_labels)))
    figure = _figure(size_in)
    axes = figure.add_subplot()
    drawn = grid[np.isfinite(grid)]
    norm = LogNorm(vmin=drawn.min(), vmax=drawn.max()) if drawn.size else None
    image = axes.imshow(
        np.ma.masked_invalid(grid), origin='lower', norm=norm, cmap='viridis', aspect='auto'
    )
    figure.colorbar(image, ax=axes, label=f'{metric} (log scale)')
    axes.set_xticks(range(len(x_labels)), x_labels, rotation=45 if len(x_labels) > 6 else 0)
    axes.set_yticks(range(len(y_labels)), y_labels)
    axes.set_xlabel(spec.grid[0].key)
    axes.set_ylabel(spec.grid[1].key)
    if grid.size <= ANNOTATED_CELLS:
        for (row, column), value in np.ndenumerate(grid):
            finite = bool(np.isfinite(value))
            bright = not finite or norm(value) > 0.6  # a blank cell, or viridis' yellow end
            text = f'{value:.3g}' if finite else '-'
            color = 'k' if bright else 'w'
            axes.text(column, row, text, ha='center', va='center', color=color, fontsize=8)
    axes.set_title(f'{spec.source}: {metric}', fontsize=10)
    figure.savefig(path)


def plot_pareto(
    path: Path, rows: Sequence[dict], x_metric: str, y_metric: str, settings_columns: list[str]
) -> int:
    """``y_metric`` against ``x_metric`` for every point, the non-dominated ones (both
    minimised) marked, joined and labelled with their point ids; log axes where every value is
    positive. The number of non-dominated points."""
    drawn = [
        (row['point_id'], _number(row.get(x_metric)), _number(row.get(y_metric))) for row in rows
    ]
    drawn = [(point_id, x, y) for point_id, x, y in drawn if x is not None and y is not None]
    figure = _figure((7.0, 5.0))
    axes = figure.add_subplot()
    if drawn:
        ids, x, y = (list(column) for column in zip(*drawn, strict=True))
        front = non_dominated(x, y)
        axes.scatter(x, y, s=18, color='tab:gray', label='points')
        on_front = sorted((x[i], y[i], ids[i]) for i in range(len(ids)) if front[i])
        fx, fy, fids = zip(*on_front, strict=True)
        axes.step(fx, fy, where='post', color='tab:red', linewidth=1.0)
        axes.scatter(fx, fy, s=36, color='tab:red', label='non-dominated (both minimised)')
        for xi, yi, point_id in on_front:
            axes.annotate(str(point_id), (xi, yi), textcoords='offset points', xytext=(4, 4))
        if min(x) > 0.0:
            axes.set_xscale('log')
        if min(y) > 0.0:
            axes.set_yscale('log')
        axes.legend(fontsize=8)
    varied = ', '.join(column for column in settings_columns if SCALE_SUFFIX not in column)
    axes.set_title(f'{len(drawn)} points, varied: {varied}', fontsize=9)
    axes.set_xlabel(x_metric)
    axes.set_ylabel(y_metric)
    figure.savefig(path)
    return sum(front) if drawn else 0
