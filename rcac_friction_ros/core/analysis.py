"""Performance analysis of a closed-loop run, Section IV, Eqs. (23)-(30).

Phasor convention (that of Eq. (25)): a signal x(k) holding a tone at omega is written
x(k) = Re{X exp(j omega t_k)} + (other tones), t_k = k h, so A sin(omega t + p) has the phasor
X = A exp(j (p - pi/2)). X is taken by DFT projection over a window of whole command periods,
see :func:`tone_phasor`; the ratios of phasors at a command tone Omega estimate

- G_ur(e^{j Omega h}) = U / R, Eq. (23) (command r -> control u), and
- G_uy(e^{j Omega h}) = Y / U, Eq. (24) (control u -> performance position y, the last mass),

so that, by Eqs. (25)-(28), Y / R = G_ur G_uy and z = r - y vanishes at the tone if and only if
|G_ur| |G_uy| = 1, Eq. (29), and angle(G_ur) + angle(G_uy) = 0, Eq. (30).

The paper takes these conditions as evidence of an internal model. They hold whenever y tracks
r, whatever the controller. The controller's own frequency response at each tone is therefore
also reported, as the controller gives it (``tone_response`` of the controller registry: RCAC's
from its final theta, controllers/rcac/response.py, with the internal-model test; PID's from
its gains).
"""

from __future__ import annotations

import math

import numpy as np

from .controllers.rcac.response import INTERNAL_MODEL_THRESHOLD
from .controllers.registry import tone_response
from .engine import MetricsResult, SimulationResult
from .events import scenario_at
from .metric_fold import (
    SETTLING_BANDS,
    STEP_WINDOW_FRACTION,
    BandExit,
    MetricInputs,
    metric_window,
    metric_window_label,
)
from .misuse import at_limit_n, misuse_warnings
from .phasor import angle_deg, ratio_or_none, sum_of_products
from .windows import settling_hold_s, whole_periods_window


def tone_phasor(signal: np.ndarray, times_s: np.ndarray, omega_rad_s: float) -> complex:
    """Complex phasor X of ``signal`` at the tone ``omega_rad_s``, x(t) ~ Re{X exp(j omega t)}.

    DFT projection X = (2 / N) sum_k x(t_k) exp(-j omega t_k) over the N given samples.

    Parameters
    ----------
    signal : (N,) samples x(t_k), any unit (X has the same unit).
    times_s : (N,) sample times t_k (s), uniformly spaced by the sample period h; the phase of X
        is referred to t = 0.
    omega_rad_s : tone frequency omega (rad/s), 0 < omega h < pi.

    Returns
    -------
    complex
        X; |X| is the tone's amplitude and angle(X) its phase (rad) in the cosine convention.

    Notes
    -----
    Exact (to rounding) when the window spans a whole number of periods of every tone present in
    the signal (and the signal is otherwise constant): then sum_k exp(j (omega' +- omega) t_k)
    vanishes for every other tone omega' and for the conjugate -omega, and the offset drops
    out. Otherwise other tones leak into X by O(1 / (number of periods in the window)).
    """
    x = np.asarray(signal, dtype=np.float64)
    t = np.asarray(times_s, dtype=np.float64)
    if x.shape != t.shape or x.ndim != 1 or x.size == 0:
        raise ValueError(f'signal {x.shape} and times_s {t.shape} must be equal non-empty 1-D')
    return complex(2.0 / x.size * sum_of_products(x, np.exp(-1j * omega_rad_s * t)))


def dominant_frequency_rad_s(
    signal: np.ndarray, sample_period_s: float, period_s: float | None = None
) -> float:
    """Frequency (rad/s) of the largest FFT peak of ``signal``, excluding DC.

    Parameters
    ----------
    signal : (N,) uniformly sampled signal, any unit.
    sample_period_s : h (s).
    period_s : command period T (s). If given, only the last whole number of periods of the
        signal is used, so every command tone (a multiple of 2 pi / T) falls exactly on an FFT
        bin and the answer is exact for it; if None the caller is expected to pass such a
        window.

    Returns
    -------
    float
        2 pi m / (N h) for the bin m >= 1 of largest magnitude (the mean is removed first).
    """
    x = np.asarray(signal, dtype=np.float64)
    if period_s is not None:
        window = whole_periods_window(x.size, sample_period_s, period_s, n_periods=None)
        if window is None:
            raise ValueError(
                f'signal of {x.size} samples is shorter than one period ({period_s} s)'
            )
        x = x[window]
    if x.size < 3:
        raise ValueError(f'signal has {x.size} samples: allowed at least 3')
    magnitude = np.abs(np.fft.rfft(x - x.mean()))
    peak_bin = int(np.argmax(magnitude[1:])) + 1
    return 2.0 * math.pi * peak_bin / (x.size * sample_period_s)


def settling_time_s(
    times_s: np.ndarray, error: np.ndarray, band: float, min_hold_s: float = 0.0
) -> float | None:
    """First time after which |error| <= band for the rest of the record (s).

    Parameters
    ----------
    times_s : (N,) sample times (s).
    error : (N,) error samples, e.g. z (m).
    band : allowed |error|, same unit as ``error``.
    min_hold_s : the error must stay inside for at least this long before the record ends
        (s). A sustained oscillation that merely ends near a zero crossing is inside the band
        for its last few samples; a T-periodic error that leaves the band at all does so in
        every window of length T, so ``min_hold_s = T`` rejects such false settling.

    Returns
    -------
    float or None
        The time of the sample that follows the last one outside the band (``times_s[0]``
        when all are inside); None when the record ends outside the band, inside it for less
        than ``min_hold_s`` (the last sample counts for one sample period), or is empty. On a
        sampled record this overestimates the continuous crossing by at most one sample
        period.
    """
    band_exit = BandExit(band)  # NaN counts as outside
    band_exit.add(times_s, error)
    return band_exit.settling_time_s(min_hold_s)


def wrap_deg(angle_deg: float) -> float:
    """Angle wrapped to (-180, 180] (deg)."""
    wrapped = math.fmod(angle_deg, 360.0)
    if wrapped > 180.0:
        wrapped -= 360.0
    elif wrapped <= -180.0:
        wrapped += 360.0
    return wrapped


MEASURED_TONE_KEYS = (
    'gain_ur',
    'phase_ur_deg',
    'gain_uy',
    'phase_uy_deg',
    'phase_sum_deg',
    'gain_product',
    'error_gain',
)


def measured_tone(
    times_s: np.ndarray,
    command: np.ndarray,
    control: np.ndarray,
    output: np.ndarray,
    omega_rad_s: float,
) -> dict:
    """G_ur = U/R, Eq. (23), and G_uy = Y/U, Eq. (24), at one tone over the given window.

    Parameters
    ----------
    times_s : (N,) times of a window of whole command periods (s).
    command, control, output : (N,) r (m), u (N), y (m) over that window.
    omega_rad_s : the tone Omega (rad/s).

    Returns
    -------
    dict
        ``gain_ur`` (N/m), ``phase_ur_deg``, ``gain_uy`` (m/N), ``phase_uy_deg``,
        ``phase_sum_deg`` (Eq. (30): 0 for tracking, wrapped to (-180, 180]),
        ``gain_product`` (Eq. (29): 1 for tracking) and ``error_gain`` |Z/R| = |1 - Y/R|,
        Eq. (28). None where a phasor in a denominator is exactly zero.
    """
    r_phasor, u_phasor, y_phasor = (
        tone_phasor(signal, times_s, omega_rad_s) for signal in (command, control, output)
    )
    g_ur = ratio_or_none(u_phasor, r_phasor)
    g_uy = ratio_or_none(y_phasor, u_phasor)
    tone = dict.fromkeys(MEASURED_TONE_KEYS)
    if g_ur is not None:
        tone.update(gain_ur=abs(g_ur), phase_ur_deg=angle_deg(g_ur))
        tone['error_gain'] = abs((r_phasor - y_phasor) / r_phasor)
    if g_uy is not None:
        tone.update(gain_uy=abs(g_uy), phase_uy_deg=angle_deg(g_uy))
    if g_ur is not None and g_uy is not None:
        tone['phase_sum_deg'] = wrap_deg(tone['phase_ur_deg'] + tone['phase_uy_deg'])
        tone['gain_product'] = abs(g_ur) * abs(g_uy)
    return tone


def _exogenous(result: SimulationResult | MetricsResult, inputs: MetricInputs) -> np.ndarray:
    """w of Eq. (19)/(34) over the kept samples: r ('command') or q1 ('first_position')."""
    if result.scenario.controller.exogenous_signal == 'command':
        return inputs.command_m
    return inputs.positions_m[:, 0]


def _output(result: SimulationResult | MetricsResult, inputs: MetricInputs) -> np.ndarray:
    """The performance position y over the kept samples."""
    return inputs.positions_m[:, result.scenario.plant.performance_index]


def _tone_entry(
    result: SimulationResult | MetricsResult,
    inputs: MetricInputs,
    window: slice | None,
    omega_rad_s: float,
) -> dict:
    """One row of ``tones``: measured G_ur, G_uy and the controller's own response
    (``tone_response`` of the controller registry)."""
    decimation = result.scenario.controller.decimation
    control_period_s = decimation * result.scenario.plant.sample_period_s
    omega_per_sample = omega_rad_s * control_period_s
    entry = {'omega_rad_s': omega_rad_s, 'omega_per_control_sample_rad': omega_per_sample}
    phasors = None
    if window is None:
        entry.update(dict.fromkeys(MEASURED_TONE_KEYS))
    else:
        rows = inputs.local(window)
        t = inputs.times_s[rows]
        entry.update(
            measured_tone(
                t,
                inputs.command_m[rows],
                inputs.control_n[rows],
                _output(result, inputs)[rows],
                omega_rad_s,
            )
        )
        # controller instants k % decimation == 0 inside the window
        instants = np.flatnonzero(np.arange(window.start, window.stop) % decimation == 0)
        phasors = (
            tone_phasor(signal[rows][instants], t[instants], omega_rad_s)
            for signal in (inputs.control_n, inputs.performance_m, _exogenous(result, inputs))
        )
    entry.update(
        tone_response(
            result.scenario.controller,
            result.final_record,
            control_period_s,
            omega_per_sample,
            phasors,
        )
    )
    return entry


def _norm(values: np.ndarray) -> float:
    """The Euclidean norm, BLAS-free (see :func:`~.phasor.sum_of_products`)."""
    return math.sqrt(float(sum_of_products(values, values)))


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def _saturated_samples(controller, control_n: np.ndarray) -> int | None:
    """Samples of ``control_n`` at the force limit (:func:`~.misuse.at_limit_n`); None
    without saturation. A limit that grows (RCAC's force_limit_growth) is taken as the
    largest |u| of the window when that is above force_limit_n (a clipped u equals it)."""
    if not controller.saturation_enabled:
        return None
    magnitude = np.abs(control_n)
    limit_n = controller.force_limit_n
    if getattr(controller, 'force_limit_growth', 1.0) > 1.0 and magnitude.size:
        limit_n = max(limit_n, float(np.max(magnitude)))
    return int(np.count_nonzero(magnitude >= at_limit_n(limit_n)))


def _relative(value: float | None, scale: float) -> float | None:
    return None if value is None or scale == 0.0 else value / scale


def _theta_change_last_period(
    result: SimulationResult | MetricsResult, inputs: MetricInputs, period_s: float | None
) -> float | None:
    """||theta(end) - theta(end - T)|| / ||theta(end)|| over the last command period.

    theta(end - T) is the first record at t >= t_end - T - 1e-12; the inputs keep the
    records from there (``MetricInputs.record``, [trace P, theta] rows).
    """
    if period_s is None or not result.adapts or inputs.record_count == 0:
        return None
    times_s, theta = inputs.record_times_s, inputs.record[:, 1:]
    end_s = times_s[-1]
    if end_s - inputs.record_first_time_s < period_s:
        return None
    start_row = int(np.searchsorted(times_s, end_s - period_s - 1e-12))
    norm = _norm(theta[-1])
    change = _norm(theta[-1] - theta[start_row])
    return change / norm if norm > 0.0 else None


def _json_safe(value):
    """Python scalars, lists and dicts only; non-finite floats become None."""
    if isinstance(value, dict):
        return {key: _json_safe(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(item) for item in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def analyse(result: SimulationResult | MetricsResult) -> dict:
    """Metrics of one run and the Section IV check of Eqs. (29)-(30), JSON-serialisable.

    Steady metrics use the last whole command period (``CommandConfig.period_s()``); for a step
    command the last ``STEP_WINDOW_FRACTION`` of the run and no tones; for a run shorter than
    one period they are None.

    Parameters
    ----------
    result : a run of :func:`~.engine.simulate` (or any SimulationResult), or a metrics-only
        run of :func:`~.engine.simulate_metrics`: both give the same metrics to the bit. The
        run is read through its ``metric_inputs()`` (:class:`~.metric_fold.MetricInputs`: the
        last window of samples and reductions over the whole run).

    Returns
    -------
    dict
        Scalars: ``scenario``, ``controller`` (its type), ``duration_s`` (simulated, s),
        ``sample_period_s``, ``control_period_s``, ``period_s`` (None for a step),
        ``metric_window_s``, ``amplitude_m``, ``rms_z_over_amplitude_last_period``,
        ``max_abs_z_over_amplitude_last_period``, ``t_5pct_s``, ``t_1pct_s`` (s; None if
        |z| does not then stay within 5 % / 1 % of the amplitude for ``settling_hold_s``
        until the end), ``settling_hold_s``, ``peak_abs_u_n``, ``peak_abs_u_after_1s_n``,
        ``rms_u_last_period_n``, ``rms_u_n`` (RMS u over the whole run, N),
        ``saturated_samples_last_period`` (samples of the steady window with |u| at the force
        limit; None without ``controller.saturation_enabled``),
        ``dominant_frequency_rad_s`` (of y over the last period),
        ``theta_relative_change_last_period``, ``stopped_early``, ``held_samples``,
        ``internal_model_threshold``. ``misuse``: the misuse checks that tripped
        (:mod:`~.misuse`: a start-up spike, peak |u| > 100 x ``rms_u_n``; more than half the
        window's samples at the force limit), each a dict ``code``, ``message`` (one line
        naming the keys to look at), ``settings`` and the numbers compared; empty for a run
        that shows none. ``tones``: one dict per command tone with
        ``omega_rad_s``, ``omega_per_control_sample_rad`` (W), the keys of
        :func:`measured_tone`, ``controller_residual`` and those of
        :func:`controller_response`. ``segments``, only for a run in which events applied
        (``scenario.events``): one dict per segment between them, the fields of
        :class:`~.segments.SegmentMetrics` (the amplitude in effect, RMS and max |z| / A and
        RMS u over the segment's last period or last half, peak |u|, and per event the time
        to re-enter 1 % of A, peak |u| and RMS z / A of the segment before).
    """
    inputs = result.metric_inputs()
    # the steady metrics and tones are those of the world in effect at the run's end (events:
    # its command), the settling times those of the start's amplitude; the segments the rest
    scenario = scenario_at(result.scenario, max(0, inputs.n_samples - 1))
    h_s = scenario.plant.sample_period_s
    amplitude_m = scenario.command.amplitude_m
    start_amplitude_m = result.scenario.command.amplitude_m  # the settling bands' A
    window, period_s = metric_window(inputs.n_samples, scenario)
    rows = None if window is None else inputs.local(window)
    n_samples = inputs.n_samples
    rms_u_n = math.sqrt(inputs.sum_squares_u_n2 / n_samples) if n_samples else None
    analysis = {
        'scenario': scenario.name,
        'controller': scenario.controller.controller_type,
        'duration_s': inputs.n_samples * h_s,
        'sample_period_s': h_s,
        'control_period_s': scenario.controller.decimation * h_s,
        'period_s': period_s,
        'metric_window_s': None if window is None else (window.stop - window.start) * h_s,
        'amplitude_m': amplitude_m,
        'rms_z_over_amplitude_last_period': None,
        'max_abs_z_over_amplitude_last_period': None,
        't_5pct_s': None,
        't_1pct_s': None,
        'settling_hold_s': None,
        'peak_abs_u_n': inputs.peak_abs_u_n,
        'peak_abs_u_after_1s_n': inputs.peak_abs_u_after_1s_n,
        'rms_u_last_period_n': None,
        'rms_u_n': rms_u_n,
        'saturated_samples_last_period': None,
        'dominant_frequency_rad_s': None,
        'theta_relative_change_last_period': _theta_change_last_period(result, inputs, period_s),
        'stopped_early': result.stopped_early,
        'held_samples': result.held_samples,
        'internal_model_threshold': INTERNAL_MODEL_THRESHOLD,
    }
    hold_s = settling_hold_s(analysis['duration_s'], period_s, analysis['metric_window_s'])
    analysis['settling_hold_s'] = hold_s
    for key in SETTLING_BANDS:  # bands fraction * amplitude, see MetricFold
        band_exit = inputs.band_exits[key]
        analysis[key] = band_exit.settling_time_s(hold_s) if start_amplitude_m else None
    if window is not None:
        z, u = inputs.performance_m[rows], inputs.control_n[rows]
        analysis['rms_z_over_amplitude_last_period'] = _relative(_rms(z), amplitude_m)
        analysis['max_abs_z_over_amplitude_last_period'] = _relative(
            float(np.max(np.abs(z))), amplitude_m
        )
        analysis['rms_u_last_period_n'] = _rms(u)
        analysis['saturated_samples_last_period'] = _saturated_samples(scenario.controller, u)
        if period_s is not None and window.stop - window.start >= 3:
            analysis['dominant_frequency_rad_s'] = dominant_frequency_rad_s(
                _output(result, inputs)[rows], h_s
            )
    tones = scenario.command.frequencies_rad_s if period_s is not None else ()
    analysis['tones'] = [_tone_entry(result, inputs, window, omega) for omega in tones]
    warnings = misuse_warnings(
        inputs.peak_abs_u_n,
        rms_u_n,
        analysis['saturated_samples_last_period'],
        None if window is None else window.stop - window.start,
        scenario.controller,
        metric_window_label(scenario),
    )
    analysis['misuse'] = [warning.to_dict() for warning in warnings]
    if inputs.segments:  # events applied: a world that changed mid-run
        analysis['segments'] = [segment.to_dict() for segment in inputs.segments]
    return _json_safe(analysis)


__all__ = [
    'INTERNAL_MODEL_THRESHOLD',
    'SETTLING_BANDS',
    'STEP_WINDOW_FRACTION',
    'analyse',
    'dominant_frequency_rad_s',
    'measured_tone',
    'settling_time_s',
    'tone_phasor',
    'whole_periods_window',
    'wrap_deg',
]
