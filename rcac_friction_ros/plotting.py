"""The paper's figure panels (Figs. 4-7) for one run, written to a PNG.

(a) |z| (log scale) with the 5 % and 1 % bands, (b) r and the mass positions q, (c) the friction
force of each mass, (d) the control u, (e) the controller coefficients theta, (f) the r-u and
(g) the u-q Lissajous curves over the last command period, plus the tone table of
:func:`~rcac_friction_ros.core.analysis.analyse`. Each event that applied
(``scenario.events``) is a vertical line with its name on panels (a)-(e). matplotlib is
imported inside :func:`draw_result` (an Agg canvas on a bare Figure, no pyplot state), so
importing this module stays light.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .core.analysis import SETTLING_BANDS, STEP_WINDOW_FRACTION, whole_periods_window
from .core.engine import SimulationResult

FIGURE_SIZE_IN = (14.0, 10.0)
FIGURE_DPI = 110
SPIKE_CLIP_RATIO = 3.0
"""Panels (d) and (e) are clipped to their range after 1 s when the start-up peak is this many
times larger (the peak is then written on the panel)."""

EVENT_STYLE = {'color': 'tab:brown', 'ls': '-.', 'lw': 0.9}
"""The vertical line at each applied event (``scenario.events``) on the time panels."""

_BLOCK_STYLES = (
    ('M (u terms)', 'tab:blue'),
    ('N (z terms)', 'tab:orange'),
    ('Q (w terms)', 'tab:green'),
)


def _last_window(result: SimulationResult) -> slice:
    """Last whole command period (step: last 10 % of the run; short run: all of it)."""
    n = result.times_s.size
    command = result.scenario.command
    if command.kind == 'step':
        return slice(n - max(1, int(round(STEP_WINDOW_FRACTION * n))), n)
    window = whole_periods_window(n, result.scenario.plant.sample_period_s, command.period_s())
    return window if window is not None else slice(0, n)


def applied_events(result: SimulationResult) -> list[tuple[float, str]]:
    """(time (s), names) of each sample 0 < k < n at which events of the run applied, in
    order; events at the same sample share one entry, their names joined."""
    n = result.times_s.size
    names: dict[int, list[str]] = {}
    for event in result.scenario.events:
        if 0 < event.sample < n:
            names.setdefault(event.sample, []).append(event.name or 'event')
    h = result.scenario.plant.sample_period_s
    return [(sample * h, ', '.join(names[sample])) for sample in sorted(names)]


def _mark_events(axes, marks: list[tuple[float, str]]) -> None:
    """A vertical line and the name at each event on every time axis."""
    for ax in axes:
        for time_s, name in marks:
            ax.axvline(time_s, **EVENT_STYLE)
            ax.text(
                time_s,
                0.97,
                f' {name}',
                transform=ax.get_xaxis_transform(),
                rotation=90,
                ha='left',
                va='top',
                fontsize=7,
                color=EVENT_STYLE['color'],
            )


def _mass_labels(n_masses: int) -> list[str]:
    return ['q'] if n_masses == 1 else [f'q{i + 1}' for i in range(n_masses)]


def _format(value, pattern: str) -> str:
    return '-' if value is None else pattern.format(value)


def _title(result: SimulationResult, analysis: dict) -> str:
    """Scenario name and the key metrics that exist for this run."""
    first_tone = analysis['tones'][0] if analysis.get('tones') else {}
    window_s = analysis.get('metric_window_s')
    candidates = (
        (
            f'RMS z / A (last {window_s or 0:.3g} s)',
            analysis['rms_z_over_amplitude_last_period'],
            '{:.2e}',
        ),
        ('t_1%', analysis['t_1pct_s'], '{:.2f} s'),
        ('peak |u|', analysis['peak_abs_u_n'], '{:.3g} N'),
        ('RMS u', analysis['rms_u_last_period_n'], '{:.3g} N'),
        ('<G_ur + <G_uy', first_tone.get('phase_sum_deg'), '{:+.3f} deg'),
        ('|1 - M|', first_tone.get('controller_denominator_abs'), '{:.3g}'),
    )
    parts = [
        f'{label} = {pattern.format(value)}'
        for label, value, pattern in candidates
        if value is not None
    ]
    title = f'{analysis["scenario"]}: ' + ', '.join(parts)
    if analysis.get('t_1pct_s') is None:
        title += ', never within 1 % of A'
    if result.stopped_early:
        title += f'\nstopped early: {result.stopped_early}'
    return title


def _plot_error(ax, result: SimulationResult, analysis: dict) -> None:
    amplitude_m = result.scenario.command.amplitude_m
    ax.semilogy(result.times_s, np.abs(result.performance_m), color='tab:red', lw=0.8, label='|z|')
    for (key, fraction), style in zip(SETTLING_BANDS.items(), ('--', ':'), strict=True):
        if amplitude_m == 0.0:
            break
        label = f'{fraction:.0%} of A'
        ax.axhline(fraction * amplitude_m, color='0.3', ls=style, lw=0.8, label=label)
        if analysis.get(key) is not None:
            ax.axvline(
                analysis[key],
                color='0.3',
                ls=style,
                lw=0.8,
                label=f'settled {fraction:.0%}: {analysis[key]:.2f} s',
            )
    _set_log_limits(ax, np.abs(result.performance_m), amplitude_m * max(SETTLING_BANDS.values()))
    ax.set_ylabel('|z| = |r - y| (m)')
    ax.set_title('(a) command-following error', loc='left', fontsize=10)
    ax.legend(loc='upper right', fontsize=8, ncol=5)


def _set_log_limits(ax, magnitude: np.ndarray, band: float) -> None:
    """Room above the largest of |z| and the band; below, stop at the 1st percentile."""
    positive = magnitude[np.isfinite(magnitude) & (magnitude > 0.0)]
    if positive.size == 0:
        return
    top = 30.0 * max(float(positive.max()), band)  # room for the legend above the bands
    bottom = 10.0 ** np.floor(np.log10(np.percentile(positive, 1.0)))
    ax.set_ylim(min(bottom, top / 10.0), top)


def _plot_positions(ax, result: SimulationResult) -> None:
    ax.plot(result.times_s, result.command_m, color='k', ls='--', lw=1.0, label='r')
    for j, label in enumerate(_mass_labels(result.positions_m.shape[1])):
        ax.plot(result.times_s, result.positions_m[:, j], lw=0.9, label=label)
    ax.margins(y=0.25)
    ax.set_ylabel('position (m)')
    ax.set_title('(b) command r and mass positions', loc='left', fontsize=10)
    ax.legend(loc='upper right', fontsize=8, ncol=3)


def _plot_friction(ax, result: SimulationResult) -> None:
    n_masses = result.friction_n.shape[1]
    for j in range(n_masses):
        model = result.scenario.plant.friction[j].model
        label = f'F_f{j + 1} ({model})' if n_masses > 1 else f'F_f ({model})'
        ax.plot(result.times_s, result.friction_n[:, j], lw=0.9, label=label)
    ax.margins(y=0.25)
    ax.set_ylabel('friction force (N)')
    ax.set_title('(c) friction force', loc='left', fontsize=10)
    ax.legend(loc='upper right', fontsize=8, ncol=2)


def _clip_start_up(ax, times_s: np.ndarray, values: np.ndarray) -> bool:
    """Clip the y range to |values| after 1 s when the start-up peak is SPIKE_CLIP_RATIO larger.

    Returns True (and notes the peak on the axis) when clipped.
    """
    finite = np.where(np.isfinite(values), np.abs(values), 0.0)
    later = finite[times_s >= 1.0]
    peak, later_peak = float(finite.max(initial=0.0)), float(later.max(initial=0.0))
    if not (later_peak > 0.0 and peak > SPIKE_CLIP_RATIO * later_peak):
        return False
    ax.set_ylim(-1.3 * later_peak, 1.3 * later_peak)
    peak_time_s = times_s[np.unravel_index(np.argmax(finite), finite.shape)[0]]
    ax.text(
        0.99,
        0.95,
        f'start-up peak {peak:.3g} at t = {peak_time_s:.3f} s (off scale)',
        transform=ax.transAxes,
        ha='right',
        va='top',
        fontsize=7.5,
        bbox={'facecolor': 'white', 'edgecolor': '0.7', 'alpha': 0.9},
    )
    return True


def _plot_control(ax, result: SimulationResult) -> None:
    ax.plot(result.times_s, result.control_n, color='tab:purple', lw=0.8)
    _clip_start_up(ax, result.times_s, result.control_n)
    ax.set_ylabel('control u (N)')
    ax.set_title('(d) control force', loc='left', fontsize=10)


_PID_PANELS = (
    ('p_term_n', 'proportional term (N)', 'tab:blue'),
    ('i_term_n', 'integral term (N)', 'tab:orange'),
    ('d_term_n', 'derivative term (N)', 'tab:green'),
)


def _plot_record(axes, result: SimulationResult) -> None:
    """Panel (e): RCAC's theta blocks, or the PID's three terms, each on its own scale."""
    if result.adapts:
        _plot_theta(axes, result)
        return
    times = result.record_times_s
    for b, (ax, (label, title, color)) in enumerate(zip(axes, _PID_PANELS, strict=True)):
        values = result.record[:, result.record_labels.index(label)]
        if values.size:
            ax.plot(times, values, color=color, lw=0.8)
            _clip_start_up(ax, times, values)
        ax.set_title(f'(e{b + 1}) PID {title}', loc='left', fontsize=10)
        ax.set_xlabel('time t (s)')
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel('term of u (N)')


def _plot_theta(axes, result: SimulationResult) -> None:
    """Panel (e), one axis per block of theta = [M, N, Q], Eq. (19)/(34), each on its own scale."""
    n_blocks = len(_BLOCK_STYLES)
    blocks = result.theta.reshape(result.theta.shape[0], n_blocks, -1)
    for b, (ax, (label, color)) in enumerate(zip(axes, _BLOCK_STYLES, strict=True)):
        if blocks.shape[0]:
            ax.plot(result.theta_times_s, blocks[:, b, :], color=color, lw=0.7, alpha=0.8)
            _clip_start_up(ax, result.theta_times_s, blocks[:, b, :])
        ax.set_title(f'(e{b + 1}) {label}, n_c = {blocks.shape[2]}', loc='left', fontsize=10)
        ax.set_xlabel('time t (s)')
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel('theta entries')


def _plot_lissajous(ax_ru, ax_uq, result: SimulationResult) -> None:
    window = _last_window(result)
    r, u = result.command_m[window], result.control_n[window]
    ax_ru.plot(r, u, color='tab:purple', lw=1.0)
    ax_ru.plot(r[:1], u[:1], 'o', color='tab:purple', ms=4)
    ax_ru.set_xlabel('command r (m)')
    ax_ru.set_ylabel('control u (N)')
    span_s = (window.stop - window.start) * result.scenario.plant.sample_period_s
    ax_ru.set_title(f'(f) r - u over the last {span_s:.4g} s', loc='left', fontsize=10)
    labels = _mass_labels(result.positions_m.shape[1])
    for j in reversed(range(len(labels))):
        q = result.positions_m[window, j]
        ax_uq.plot(
            u,
            q,
            lw=1.0 if j == len(labels) - 1 else 0.8,
            ls='-' if j == len(labels) - 1 else '--',
            label=labels[j],
        )
    ax_uq.set_xlabel('control u (N)')
    ax_uq.set_ylabel('position q (m)')
    ax_uq.set_title(f'(g) u - q over the last {span_s:.4g} s', loc='left', fontsize=10)
    if len(labels) > 1:
        ax_uq.legend(loc='upper left', fontsize=8)
    for ax in (ax_ru, ax_uq):
        ax.grid(True, alpha=0.3)
        if result.scenario.command.kind != 'step':
            ax.ticklabel_format(useOffset=False)


def _tone_text(analysis: dict) -> str:
    columns = (
        ('omega_rad_s', 'Omega', '{:.4f}'),
        ('phase_ur_deg', '<G_ur', '{:+.2f}'),
        ('phase_uy_deg', '<G_uy', '{:+.2f}'),
        ('phase_sum_deg', 'sum', '{:+.3f}'),
        ('gain_product', '|G_ur G_uy|', '{:.5f}'),
        ('controller_denominator_abs', '|1-M|', '{:.3g}'),
    )
    cells = [[title for _, title, _ in columns]]
    cells += [
        [_format(tone.get(key), pattern) for key, _, pattern in columns]
        for tone in analysis.get('tones') or []
    ]
    widths = [max(len(line[i]) for line in cells) for i in range(len(columns))]
    rows = [
        ' '.join(f'{cell:>{w}}' for cell, w in zip(line, widths, strict=True)) for line in cells
    ]
    if len(rows) == 1:
        return 'no tone metrics (step command)'
    rows += [
        '',
        'rad/s, deg; last period. Tracking:',
        'sum = 0, |G_ur G_uy| = 1 (Eqs. (29)-(30)).',
        '|1-M| ~ 0: controller pole at the tone.',
    ]
    return '\n'.join(rows)


def plot_result(result: SimulationResult, analysis: dict, path: str | Path) -> Path:
    """Draw panels (a)-(g) of one run and save them as a PNG at ``path``.

    Parameters
    ----------
    result : the run (time histories in SI units).
    analysis : :func:`~rcac_friction_ros.core.analysis.analyse` of ``result`` (title, bands,
        tone table).
    path : output file; its parent directory must exist.

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    figure, _ = draw_result(result, analysis)
    figure.savefig(path, dpi=FIGURE_DPI)
    return path


def draw_result(result: SimulationResult, analysis: dict):
    """(the figure of :func:`plot_result`, a ``matplotlib.figure.Figure`` on an Agg canvas, not
    saved; its time panels (a)-(e), the axes whose x is the time t in s)."""
    # Agg canvas on a bare Figure: no pyplot, no global backend switch
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=FIGURE_SIZE_IN, dpi=FIGURE_DPI, layout='constrained')
    FigureCanvasAgg(figure)
    # two subfigures so the Lissajous labels do not stretch the rows of the time panels
    left, right = figure.subfigures(1, 2, width_ratios=(2.1, 0.9))
    grid = left.add_gridspec(5, 3)
    time_axes = [left.add_subplot(grid[0, :])]
    time_axes += [left.add_subplot(grid[i, :], sharex=time_axes[0]) for i in range(1, 4)]
    _plot_error(time_axes[0], result, analysis)
    _plot_positions(time_axes[1], result)
    _plot_friction(time_axes[2], result)
    _plot_control(time_axes[3], result)
    for ax in time_axes:
        ax.grid(True, alpha=0.3)
    for ax in time_axes[:-1]:
        ax.tick_params(labelbottom=False)
    time_axes[-1].set_xlabel('time t (s)')
    record_axes = [left.add_subplot(grid[4, b]) for b in range(3)]
    _plot_record(record_axes, result)
    _mark_events(time_axes + record_axes, applied_events(result))
    right_grid = right.add_gridspec(3, 1, height_ratios=(1.0, 1.0, 0.42))
    _plot_lissajous(right.add_subplot(right_grid[0]), right.add_subplot(right_grid[1]), result)
    text_ax = right.add_subplot(right_grid[2])
    text_ax.axis('off')
    table = text_ax.text(
        0.0,
        1.0,
        _tone_text(analysis),
        family='monospace',
        fontsize=9,
        va='top',
        transform=text_ax.transAxes,
    )
    table.set_in_layout(False)
    figure.suptitle(_title(result, analysis), fontsize=11)
    return figure, time_axes + record_axes


__all__ = ['EVENT_STYLE', 'applied_events', 'draw_result', 'plot_result']
