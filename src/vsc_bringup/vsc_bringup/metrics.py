"""Run metrics on plain arrays (numpy only; no rclpy, no plotting).

Two families:

**Paper metrics** (Tamaddoni & Taheri, DETC2008-49304, Figs. 4-7): peak and final sideslip,
yaw-rate tracking error, the stiffness estimates and the time they take to settle within a
tolerance of the true values, peak control effort, and the Lyapunov function along a run.

**FMVSS No. 126** (49 CFR 571.126), the US electronic-stability-control rule. Section numbers
cited in the comments are those of 571.126:

- S5.2.1 / S5.2.2: lateral stability, the yaw rate 1.000 s and 1.750 s after completion of
  steer must not exceed 35 % and 20 % of the peak yaw rate that follows the steering reversal;
- S5.2.3: responsiveness, the lateral displacement of the centre of gravity 1.07 s after the
  beginning of steer must be at least 1.83 m (GVWR <= 3,500 kg) or 1.52 m (heavier), for runs
  whose commanded amplitude is 5A or more;
- S7.6 / S7.6.1: slowly increasing steer, 13.5 deg/s at 80 km/h, both directions, three runs
  each; A = the steering-wheel angle of 0.3 g by linear regression, per run to 0.1 deg, and the
  mean of the six absolute values to 0.1 deg;
- S7.9.3 / S7.9.4: the sine-with-dwell series, 1.5A then +0.5A per run; the last run is the
  greater of 6.5A and 270 deg, or 300 deg when a 0.5A step up to 6.5A would exceed 300 deg;
- S7.11: post processing: S7.11.1-S7.11.3 filtering (12-pole phaseless Butterworth, 10 Hz for
  the steering-wheel angle, 6 Hz for yaw rate and lateral acceleration) and zeroing,
  S7.11.4 steering-wheel rate (derivative, 0.1 s running average), S7.11.5 the zeroing range,
  S7.11.6 beginning of steer, S7.11.7 completion of steer, S7.11.8 the second peak yaw rate and
  the interpolated yaw rates, S7.11.9 lateral displacement by double integration.

Where the rule text leaves a choice open, the function's docstring says which choice is made
and a keyword argument lets a caller make another.

Sources: the section numbers are those of the current 571.126 text (eCFR / Cornell LII); the
procedure itself was also checked against GB/T 30677-2014 (English translation), which is
derived from UN GTR No. 8 as FMVSS 126 is and states the same steps.
Only the rule's wording was used, never its sentences.

Units: SI and radians in and out, except where a name says ``_deg`` (FMVSS amplitudes and A are
in degrees of steering-wheel angle, as in the rule). Times are seconds on the run's own axis.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable

import numpy as np

__all__ = [
    # constants
    'G', 'YAW_RATIO_LIMIT_1S', 'YAW_RATIO_LIMIT_175S', 'DISPLACEMENT_TIME',
    'DISPLACEMENT_MIN_LIGHT', 'DISPLACEMENT_MIN_HEAVY', 'GVWR_LIGHT_MAX',
    # generic
    'interp_at', 'first_crossing', 'peak_abs', 'final_value', 'rms',
    # filtering
    'butterworth_sos', 'sos_response', 'sosfilt', 'zero_phase_lowpass',
    # FMVSS 126
    'steering_rate', 'zeroing_range_end', 'SwdChannels', 'process_swd_channels',
    'beginning_of_steer', 'steering_reversal', 'completion_of_steer', 'second_peak_yaw_rate',
    'yaw_rate_ratio', 'lateral_displacement', 'lateral_displacement_from_path',
    'displacement_threshold', 'SwdResult', 'sine_with_dwell_metrics',
    'SisResult', 'slowly_increasing_steer_A', 'characteristic_A', 'swd_amplitudes',
    # paper
    'TrackingError', 'tracking_error', 'time_to_within', 'LyapunovSummary', 'lyapunov_summary',
]

#: Standard gravity [m/s^2] (the rule's "g").
G = 9.80665
#: S5.2.1: yaw rate 1.000 s after completion of steer <= 35 % of the peak.
YAW_RATIO_LIMIT_1S = 0.35
#: S5.2.2: yaw rate 1.750 s after completion of steer <= 20 % of the peak.
YAW_RATIO_LIMIT_175S = 0.20
#: S5.2.3: displacement is evaluated 1.07 s after the beginning of steer.
DISPLACEMENT_TIME = 1.07
#: S5.2.3: minimum lateral displacement [m] for GVWR <= 3,500 kg ...
DISPLACEMENT_MIN_LIGHT = 1.83
#: ... and for GVWR > 3,500 kg.
DISPLACEMENT_MIN_HEAVY = 1.52
GVWR_LIGHT_MAX = 3500.0

_DEG = math.pi / 180.0


# =========================================================================== generic helpers

def interp_at(t: np.ndarray, y: np.ndarray, t0: float) -> float:
    """y at time t0 by linear interpolation; NaN outside [t[0], t[-1]] or without data."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    ok = np.isfinite(t) & np.isfinite(y)
    if ok.sum() < 2 or not math.isfinite(t0) or t0 < t[ok][0] or t0 > t[ok][-1]:
        return math.nan
    return float(np.interp(t0, t[ok], y[ok]))


def first_crossing(t: np.ndarray, y: np.ndarray, level: float, *, t_from: float = -math.inf,
                   rising: bool = True) -> float:
    """First time at or after ``t_from`` that y reaches ``level`` (rising: from below; falling:
    from above), linearly interpolated between the two samples around it; NaN if never.

    A sample exactly at ``level`` counts as reaching it.
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    s = (y - level) if rising else (level - y)
    idx = np.nonzero((t >= t_from) & (s >= 0.0) & np.isfinite(s))[0]
    if idx.size == 0:
        return math.nan
    i = int(idx[0])
    if i == 0 or t[i - 1] < t_from or not math.isfinite(s[i - 1]) or s[i] == 0.0:
        return float(t[i])
    # s[i-1] < 0 <= s[i]: interpolate the zero of s
    frac = -s[i - 1] / (s[i] - s[i - 1])
    return float(t[i - 1] + frac * (t[i] - t[i - 1]))


def _window(t: np.ndarray, t_from: float | None, t_to: float | None) -> np.ndarray:
    m = np.ones(np.shape(t), bool)
    if t_from is not None:
        m &= t >= t_from
    if t_to is not None:
        m &= t <= t_to
    return m


def peak_abs(t: np.ndarray, y: np.ndarray, *, t_from: float | None = None,
             t_to: float | None = None) -> tuple[float, float]:
    """(value, time) of the sample of largest |y| in the window (the signed value); NaNs if
    the window holds no finite sample."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    m = _window(t, t_from, t_to) & np.isfinite(y)
    if not m.any():
        return math.nan, math.nan
    idx = np.nonzero(m)[0]
    i = int(idx[np.argmax(np.abs(y[idx]))])
    return float(y[i]), float(t[i])


def final_value(t: np.ndarray, y: np.ndarray, window: float = 0.5) -> float:
    """Mean of y over the last ``window`` seconds of finite data (0: the last finite sample)."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    ok = np.isfinite(y) & np.isfinite(t)
    if not ok.any():
        return math.nan
    te = t[ok][-1]
    if window <= 0.0:
        return float(y[ok][-1])
    m = ok & (t >= te - window)
    return float(np.mean(y[m]))


def rms(y: np.ndarray) -> float:
    """Root mean square of the finite samples of y (NaN if none)."""
    y = np.asarray(y, float)
    y = y[np.isfinite(y)]
    return float(np.sqrt(np.mean(y * y))) if y.size else math.nan


# ============================================================== Butterworth, zero phase

def butterworth_sos(order: int, cutoff_hz: float, fs_hz: float) -> np.ndarray:
    """Digital low-pass Butterworth of ``order`` poles as second-order sections.

    Designed from the analog prototype (poles on the unit circle in the left half plane),
    pre-warped so that the digital filter is exactly -3 dB at ``cutoff_hz``, and mapped by the
    bilinear transform (all zeros at z = -1). Each row is ``[b0, b1, b2, 1, a1, a2]``; every
    section has unit gain at DC. An odd order ends with a first-order section (b2 = a2 = 0).
    """
    if order < 1:
        raise ValueError('order must be >= 1')
    if not 0.0 < cutoff_hz < 0.5 * fs_hz:
        raise ValueError(f'cut-off {cutoff_hz} Hz must lie in (0, fs/2 = {0.5 * fs_hz} Hz)')
    warped = 2.0 * fs_hz * math.tan(math.pi * cutoff_hz / fs_hz)     # rad/s
    k = np.arange(1, order + 1)
    s_poles = warped * np.exp(1j * math.pi * (2 * k + order - 1) / (2 * order))
    z_poles = (2.0 * fs_hz + s_poles) / (2.0 * fs_hz - s_poles)
    sections = []
    upper = [p for p in z_poles if p.imag > 1e-12]
    for p in sorted(upper, key=lambda p: -abs(p)):
        a1, a2 = -2.0 * p.real, abs(p) ** 2
        g = (1.0 + a1 + a2) / 4.0
        sections.append([g, 2.0 * g, g, 1.0, a1, a2])
    if order % 2:
        p = float(z_poles[np.argmin(np.abs(z_poles.imag))].real)
        g = (1.0 - p) / 2.0
        sections.append([g, g, 0.0, 1.0, -p, 0.0])
    return np.array(sections, float)


def sos_response(sos: np.ndarray, f_hz: np.ndarray | float, fs_hz: float) -> np.ndarray:
    """Complex frequency response of a cascade of sections at ``f_hz``."""
    z = np.exp(1j * 2.0 * math.pi * np.asarray(f_hz, float) / fs_hz)
    h = np.ones_like(z)
    for b0, b1, b2, a0, a1, a2 in np.asarray(sos, float):
        h = h * (b0 + b1 / z + b2 / z ** 2) / (a0 + a1 / z + a2 / z ** 2)
    return h


def sosfilt(sos: np.ndarray, x: np.ndarray, *, steady_start: bool = True) -> np.ndarray:
    """Run a cascade of sections along axis 0 of x (1-D or 2-D: columns are channels).

    Transposed direct form II. With ``steady_start`` each section starts in the steady state
    of a constant input equal to the first sample (no start-up transient for a signal that
    begins at rest); otherwise from zero state. (The recursion runs on Python floats, one
    channel at a time: far quicker than numpy element access for a sample-by-sample loop.)
    """
    x = np.asarray(x, float)
    one_d = x.ndim == 1
    cols = x.reshape(x.shape[0], -1)
    out = np.empty_like(cols)
    sections = np.asarray(sos, float).tolist()
    for c in range(cols.shape[1]):
        y = cols[:, c].tolist()
        for b0, b1, b2, _a0, a1, a2 in sections:
            x0 = y[0] if y else 0.0
            if steady_start:
                # constant input x0, output g x0: z2 = b2 x0 - a2 y, z1 = b1 x0 - a1 y + z2
                g = (b0 + b1 + b2) / (1.0 + a1 + a2)
                z2 = (b2 - a2 * g) * x0
                z1 = (b1 - a1 * g) * x0 + z2
            else:
                z1 = z2 = 0.0
            res = [0.0] * len(y)
            for i, xi in enumerate(y):
                yi = b0 * xi + z1
                z1 = b1 * xi - a1 * yi + z2
                z2 = b2 * xi - a2 * yi
                res[i] = yi
            y = res
        out[:, c] = y
    return out[:, 0] if one_d else out


def zero_phase_lowpass(x: np.ndarray, fs_hz: float, cutoff_hz: float, *, poles: int = 12,
                       cutoff_of: str = 'combined') -> np.ndarray:
    """Phaseless ("zero-phase") Butterworth low-pass of ``poles`` poles in total.

    S7.11.1-S7.11.3 name a "12-pole phaseless Butterworth filter". Implemented, as phaseless
    filters are, by running a Butterworth of ``poles / 2`` poles forward and then backward in
    time (12 poles in all, no phase shift, magnitude = the square of one pass). The rule does
    not say whether its cut-off is that of each pass or of the pair:

    - ``cutoff_of='combined'`` (default): each pass is designed at the frequency that makes the
      forward-backward pair -3 dB at ``cutoff_hz`` (for 6 poles per pass, about 1.076 x the
      cut-off at low fs ratios: (sqrt(2) - 1)^(-1/12)), so the stated cut-off is the -3 dB point of the whole filter;
    - ``cutoff_of='pass'``: each pass is -3 dB at ``cutoff_hz`` (the pair is -6 dB there), as a
      plain ``filtfilt`` of a 6th-order design does.

    Edges: the record is extended at both ends by point reflection about its end values (an
    odd extension) and each pass starts in steady state, so a record that begins and ends at
    rest has no edge transient. ``x`` may be 2-D (columns filtered independently).
    """
    if poles % 2:
        raise ValueError('a phaseless filter has an even number of poles (two passes)')
    x = np.asarray(x, float)
    n = x.shape[0]
    if n < 3:
        return x.copy()
    half = poles // 2
    if cutoff_of == 'combined':
        # |H(f)|^2 per pass = 1 / (1 + (tan(pi f/fs) / tan(pi fd/fs))^(2 half)); pair = square.
        ratio = (math.sqrt(2.0) - 1.0) ** (1.0 / (2 * half))
        design = fs_hz / math.pi * math.atan(math.tan(math.pi * cutoff_hz / fs_hz) / ratio)
    elif cutoff_of == 'pass':
        design = cutoff_hz
    else:
        raise ValueError("cutoff_of must be 'combined' or 'pass'")
    design = min(design, 0.499 * fs_hz)
    sos = butterworth_sos(half, design, fs_hz)
    pad = min(n - 1, max(3 * (2 * len(sos) + 1), int(math.ceil(3.0 * fs_hz / design))))
    head = 2.0 * x[0] - x[pad:0:-1]
    tail = 2.0 * x[-1] - x[-2:-pad - 2:-1]
    ext = np.concatenate([head, x, tail], axis=0)
    y = sosfilt(sos, ext)
    y = sosfilt(sos, y[::-1])[::-1]
    return y[pad:pad + n]


def _fs(t: np.ndarray) -> float:
    dt = np.diff(np.asarray(t, float))
    dt = dt[np.isfinite(dt) & (dt > 0)]
    if dt.size == 0:
        raise ValueError('the time axis needs at least two increasing samples')
    return 1.0 / float(np.median(dt))


# ============================================================ FMVSS 126: processing steps

def steering_rate(t: np.ndarray, swa: np.ndarray, *, average_s: float = 0.1) -> np.ndarray:
    """Steering-wheel rate [rad/s] from the filtered steering-wheel angle [rad].

    S7.11.4: the derivative of the filtered angle, then a 0.1 s running average. The average
    is centred on each sample (no lag; the rule does not say centred or trailing), shrinking
    at the record's ends.
    """
    t = np.asarray(t, float)
    rate = np.gradient(np.asarray(swa, float), t)
    w = 2 * int(round(0.5 * average_s * _fs(t))) + 1      # odd: centred on the sample
    if w <= 1:
        return rate
    kernel = np.ones(w)
    num = np.convolve(rate, kernel, mode='same')
    den = np.convolve(np.ones_like(rate), kernel, mode='same')
    return num / den


def zeroing_range_end(t: np.ndarray, swa_rate: np.ndarray, *,
                      threshold: float = 75.0 * _DEG, hold_s: float = 0.2) -> float:
    """End of the zeroing range: the first instant the steering-wheel rate exceeds 75 deg/s
    and then stays above it for at least 200 ms (S7.11.5.1, S7.11.5.2); NaN if never.

    "Exceeds" is taken on |rate| (the rule's runs steer both ways) and the instant is the
    first sample above the threshold (not interpolated: the rule interpolates BOS and COS,
    not this instant).
    """
    t = np.asarray(t, float)
    above = np.abs(np.asarray(swa_rate, float)) > threshold
    i = 0
    n = len(t)
    while i < n:
        if above[i]:
            j = i
            while j + 1 < n and above[j + 1]:
                j += 1
            if t[j] - t[i] >= hold_s - 1e-9:
                return float(t[i])
            i = j + 1
        else:
            i += 1
    return math.nan


@dataclass
class SwdChannels:
    """Filtered and zeroed channels of one run (S7.11.1-S7.11.5); angles in rad."""

    t: np.ndarray
    swa: np.ndarray
    yaw_rate: np.ndarray
    ay: np.ndarray
    swa_rate: np.ndarray
    zero_end: float            # end of the zeroing range [s] (NaN: pre-steer data used)
    zero_start: float
    offsets: tuple[float, float, float]    # subtracted from swa, yaw rate, ay
    notes: list[str] = field(default_factory=list)


def process_swd_channels(t: np.ndarray, swa: np.ndarray, yaw_rate: np.ndarray, ay: np.ndarray,
                         *, swa_cutoff_hz: float = 10.0, yaw_cutoff_hz: float = 6.0,
                         ay_cutoff_hz: float = 6.0, cutoff_of: str = 'combined',
                         zero_range_s: float = 1.0) -> SwdChannels:
    """Filter and zero the three channels the rule processes.

    S7.11.1: steering-wheel angle, 12-pole phaseless Butterworth, 10 Hz. S7.11.2: yaw rate,
    the same at 6 Hz. S7.11.3: lateral acceleration, the same at 6 Hz; it must also be the
    acceleration at the centre of gravity with body roll removed -- the plant's IMU already is
    (ideal, roll-compensated, at the CoM), so no transformation is applied here. S7.11.4: the
    steering rate. S7.11.5: each channel is zeroed by subtracting its mean over the 1.0 s
    before the end of the zeroing range (shorter if the record starts later). If the rate never
    passes the 75 deg/s test, or first passes it only after the angle has left +-5 deg (the
    reversal of a 0.7 Hz steer below about 28.6 deg, whose first quarter-wave never holds 75
    deg/s for 200 ms; the rule's "next instant" would zero on the first half-wave of the
    steer), the channels are zeroed over the 1.0 s before the steering-wheel angle first
    leaves +-0.5 deg of its starting value, and a note says so.
    """
    t = np.asarray(t, float)
    fs = _fs(t)
    notes: list[str] = []
    swa_f = zero_phase_lowpass(np.asarray(swa, float), fs, swa_cutoff_hz, cutoff_of=cutoff_of)
    if yaw_cutoff_hz == ay_cutoff_hz:      # one pass over both channels
        both = zero_phase_lowpass(np.column_stack([np.asarray(yaw_rate, float),
                                                   np.asarray(ay, float)]), fs, yaw_cutoff_hz,
                                  cutoff_of=cutoff_of)
        r_f, ay_f = both[:, 0], both[:, 1]
    else:
        r_f = zero_phase_lowpass(np.asarray(yaw_rate, float), fs, yaw_cutoff_hz,
                                 cutoff_of=cutoff_of)
        ay_f = zero_phase_lowpass(np.asarray(ay, float), fs, ay_cutoff_hz, cutoff_of=cutoff_of)
    rate = steering_rate(t, swa_f)
    t_end = zeroing_range_end(t, rate)
    t_left = _left_rest(t, swa_f, 0.5 * _DEG)
    if math.isfinite(t_end) and t_end > _left_rest(t, swa_f, 5.0 * _DEG):
        # The first steer of an amplitude below about 28.6 deg (0.7 Hz) never holds 75 deg/s
        # for 200 ms; its reversal does, after the wheel passed BOS's 5 deg: the 1 s before it
        # would hold the first half-wave of the steer, not the static data S7.11.1-S7.11.3
        # zero on (it moved BOS by about 0.5 s; a review found it).
        notes.append(f'the steering rate first held 75 deg/s for 200 ms at {t_end:.3f} s, after '
                     'the steer had begun (S7.11.5.1; the reversal of a small amplitude): zeroed '
                     'over the 1 s before the steering wheel left +-0.5 deg')
        t_end = math.nan
    if not math.isfinite(t_end):
        if not notes:
            notes.append('steering rate never exceeded 75 deg/s for 200 ms (S7.11.5.1): '
                         'zeroed over the 1 s before the steering wheel left +-0.5 deg')
        t_end_used = t_left
    else:
        t_end_used = t_end
    t_start = max(float(t[0]), t_end_used - zero_range_s)
    m = (t >= t_start) & (t < t_end_used)
    if not m.any():
        m = t <= t_end_used
        notes.append('no data before the zeroing instant: zeroed on the first sample')
    offs = (float(np.mean(swa_f[m])), float(np.mean(r_f[m])), float(np.mean(ay_f[m])))
    return SwdChannels(t=t, swa=swa_f - offs[0], yaw_rate=r_f - offs[1], ay=ay_f - offs[2],
                       swa_rate=rate, zero_end=t_end, zero_start=t_start, offsets=offs,
                       notes=notes)


def _left_rest(t: np.ndarray, swa: np.ndarray, band: float) -> float:
    """First time the (filtered) steering-wheel angle is more than ``band`` from its value at
    the record's start, which is the rest position before any zeroing (an angle sensor's
    offset included); the record's end if never."""
    moved = np.nonzero(np.abs(swa - swa[0]) > band)[0]
    return float(t[moved[0]]) if moved.size else float(t[-1])


def beginning_of_steer(t: np.ndarray, swa: np.ndarray, *, t_from: float = -math.inf,
                       threshold: float = 5.0 * _DEG, direction: float | None = None) -> float:
    """Beginning of steer (BOS), S7.11.6: the first time after ``t_from`` (the end of the
    zeroing range) that the filtered, zeroed steering-wheel angle reaches 5 deg in the
    direction of the initial steer; interpolated.

    The rule writes the level as -5 deg for a counterclockwise and +5 deg for a clockwise
    first steer, i.e. in its own sign convention; here the level is taken in the direction of
    the first steer whatever the sign convention (``direction`` +1 or -1; default: the sign of
    the first sample whose |angle| reaches the threshold). NaN if never reached.
    """
    t = np.asarray(t, float)
    swa = np.asarray(swa, float)
    if direction is None:
        idx = np.nonzero((t >= t_from) & (np.abs(swa) >= threshold))[0]
        if idx.size == 0:
            return math.nan
        direction = 1.0 if swa[idx[0]] > 0 else -1.0
    return first_crossing(t, direction * swa, threshold, t_from=t_from)


def steering_reversal(t: np.ndarray, swa: np.ndarray, t_bos: float) -> float:
    """The time the steering-wheel angle changes sign after BOS (between its first and second
    peaks); interpolated; NaN if it never does."""
    s1 = math.copysign(1.0, interp_at(t, swa, t_bos)) if math.isfinite(t_bos) else math.nan
    if not math.isfinite(s1):
        return math.nan
    return first_crossing(t, s1 * np.asarray(swa, float), 0.0, t_from=t_bos, rising=False)


def completion_of_steer(t: np.ndarray, swa: np.ndarray, t_bos: float) -> float:
    """Completion of steer (COS), S7.11.7: the time the steering-wheel angle returns to zero
    at the end of the sine with dwell; interpolated; NaN if it never does.

    Found as the first return to zero, from the side of the second (dwell) half-wave, after
    the extreme of that half-wave (any instant of the dwell would do: the angle stays on that
    side from the reversal to COS).
    """
    t = np.asarray(t, float)
    swa = np.asarray(swa, float)
    t_rev = steering_reversal(t, swa, t_bos)
    if not math.isfinite(t_rev):
        return math.nan
    s1 = math.copysign(1.0, interp_at(t, swa, t_bos))
    second = -s1 * swa                       # > 0 from the reversal to COS
    idx = np.nonzero((t >= t_rev) & np.isfinite(second))[0]
    if idx.size == 0:
        return math.nan
    k = int(idx[np.argmax(second[idx])])
    t_cos = first_crossing(t, second, 0.0, t_from=float(t[k]), rising=False)
    if math.isfinite(t_cos):
        return t_cos
    # no sign change (a filter without undershoot, or a record cut short): the first time the
    # angle comes within 0.1 % of the half-wave's extreme of zero
    return first_crossing(t, second, 1e-3 * float(second[k]), t_from=float(t[k]), rising=False)


def second_peak_yaw_rate(t: np.ndarray, yaw_rate: np.ndarray, swa: np.ndarray,
                         t_bos: float) -> tuple[float, float, bool]:
    """The peak yaw rate the steering reversal produces: (value [rad/s], time, found_local).

    S7.11.8 defines it as the first local yaw-rate peak produced by the reversal of the
    steering wheel; S5.2.1 as the first peak recorded after the steering-wheel angle changes
    sign (between the first and second steering peaks). Implemented: after the sign change
    of the angle, the first local maximum of the yaw rate in the direction of the second
    half-wave (the yaw rate first has to cross over from the first direction). If the yaw
    rate only grows to the end of the record (no local peak), the largest value is returned
    with ``found_local = False``. NaNs if the angle never changes sign.
    """
    t = np.asarray(t, float)
    r = np.asarray(yaw_rate, float)
    t_rev = steering_reversal(t, swa, t_bos)
    if not math.isfinite(t_rev):
        return math.nan, math.nan, False
    s2 = -math.copysign(1.0, interp_at(t, swa, t_bos))
    y = s2 * r
    idx = np.nonzero((t >= t_rev) & np.isfinite(y))[0]
    if idx.size < 3:
        return math.nan, math.nan, False
    yy = y[idx]
    inner = np.arange(1, len(yy) - 1)
    is_peak = (yy[inner] > 0.0) & (yy[inner] >= yy[inner - 1]) & (yy[inner] > yy[inner + 1])
    peaks = inner[is_peak]
    if peaks.size:
        k = int(idx[peaks[0]])
        return float(r[k]), float(t[k]), True
    k = int(idx[np.argmax(yy)])
    if y[k] <= 0.0:
        return math.nan, math.nan, False
    return float(r[k]), float(t[k]), False


def yaw_rate_ratio(t: np.ndarray, yaw_rate: np.ndarray, t_cos: float, peak: float,
                   after_s: float) -> float:
    """Yaw rate ``after_s`` after COS (interpolated, S7.11.8) over the peak yaw rate.

    Signed: a yaw rate that has swung past zero gives a negative ratio, which the limits of
    S5.2.1 / S5.2.2 ("shall not exceed") accept. NaN if the record ends too early.
    """
    if not (math.isfinite(t_cos) and math.isfinite(peak)) or peak == 0.0:
        return math.nan
    return interp_at(t, yaw_rate, t_cos + after_s) / peak


def lateral_displacement(t: np.ndarray, ay: np.ndarray, t_bos: float, *,
                         after_s: float = DISPLACEMENT_TIME) -> float:
    """Lateral displacement [m] ``after_s`` after BOS by double integration of the (filtered,
    zeroed, CoM) lateral acceleration, S7.11.9: velocity and displacement are both zero at
    BOS; the value at BOS + 1.07 s is interpolated.

    Trapezoidal integration on the samples with BOS and BOS + ``after_s`` inserted (the
    acceleration interpolated there), so a constant or linear acceleration integrates exactly.
    Signed as the acceleration is (positive = left). NaN if the record does not cover it.
    """
    t = np.asarray(t, float)
    ay = np.asarray(ay, float)
    t_end = t_bos + after_s
    if not (math.isfinite(t_bos) and t[0] <= t_bos and t_end <= t[-1]):
        return math.nan
    inner = (t > t_bos) & (t < t_end)
    tt = np.concatenate([[t_bos], t[inner], [t_end]])
    aa = np.concatenate([[interp_at(t, ay, t_bos)], ay[inner], [interp_at(t, ay, t_end)]])
    dt = np.diff(tt)
    v = np.concatenate([[0.0], np.cumsum(0.5 * (aa[1:] + aa[:-1]) * dt)])
    y = np.sum(0.5 * (v[1:] + v[:-1]) * dt)
    return float(y)


def lateral_displacement_from_path(t: np.ndarray, x: np.ndarray, y: np.ndarray,
                                   psi: np.ndarray, t_bos: float, *,
                                   after_s: float = DISPLACEMENT_TIME) -> float:
    """Cross-check of S5.2.3 from the CoM path: the displacement at BOS + ``after_s`` normal to
    the heading at BOS (positive = left of the initial straight path). The rule computes it
    from the acceleration (:func:`lateral_displacement`); this uses the position instead."""
    if not math.isfinite(t_bos):
        return math.nan
    x0, y0, p0 = interp_at(t, x, t_bos), interp_at(t, y, t_bos), interp_at(t, psi, t_bos)
    x1, y1 = interp_at(t, x, t_bos + after_s), interp_at(t, y, t_bos + after_s)
    return float(-(x1 - x0) * math.sin(p0) + (y1 - y0) * math.cos(p0))


def displacement_threshold(gvwr_kg: float | None) -> float:
    """S5.2.3 minimum lateral displacement [m]: 1.83 m up to a GVWR of 3,500 kg, else 1.52 m.
    Unknown GVWR (None) is treated as a light vehicle."""
    if gvwr_kg is not None and gvwr_kg > GVWR_LIGHT_MAX:
        return DISPLACEMENT_MIN_HEAVY
    return DISPLACEMENT_MIN_LIGHT


@dataclass
class SwdResult:
    """FMVSS 126 metrics of one sine-with-dwell run (angles rad, rates rad/s, SI)."""

    amplitude_deg: float            # commanded (or, if unknown, measured) amplitude
    direction: int                  # +1: first half-wave to the left (counterclockwise)
    t_bos: float                    # S7.11.6
    t_cos: float                    # S7.11.7
    t_reversal: float
    peak_yaw_rate: float            # S7.11.8 / S5.2.1 (signed)
    t_peak: float
    peak_is_local: bool
    yaw_rate_1s: float              # at COS + 1.000 s
    yaw_rate_175s: float            # at COS + 1.750 s
    ratio_1s: float                 # S5.2.1
    ratio_175s: float               # S5.2.2
    displacement: float             # S5.2.3 by S7.11.9, in the direction of the first steer
    displacement_path: float        # the same from the CoM path (cross-check)
    displacement_min: float
    displacement_applies: bool | None   # amplitude >= 5A (None: A unknown)
    multiple_of_A: float | None
    pass_1s: bool | None
    pass_175s: bool | None
    pass_displacement: bool | None  # None when it does not apply
    channels: SwdChannels | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool | None:
        """All criteria that apply are met: True / False, or None when a needed one could not
        be evaluated (a record too short, or A unknown and the displacement short of the
        minimum, so that whether S5.2.3 applies decides)."""
        checks = [self.pass_1s, self.pass_175s]
        if self.displacement_applies:
            checks.append(self.pass_displacement)
        if any(c is False for c in checks):
            return False
        if any(c is None for c in checks):
            return None
        if self.displacement_applies is None and self.pass_displacement is not True:
            return None
        return True


def sine_with_dwell_metrics(t: np.ndarray, swa: np.ndarray, yaw_rate: np.ndarray,
                            ay: np.ndarray, *, amplitude_deg: float | None = None,
                            A_deg: float | None = None, gvwr_kg: float | None = None,
                            x: np.ndarray | None = None, y: np.ndarray | None = None,
                            psi: np.ndarray | None = None, processed: bool = False,
                            cutoff_of: str = 'combined') -> SwdResult:
    """Everything S5.2 asks of one sine-with-dwell run, from raw channels (rad, rad/s, m/s^2).

    Processing per S7.11 (unless ``processed``: the channels are then used as given); BOS,
    COS, the peak yaw rate and the ratios at COS + 1.000 s / 1.750 s against S5.2.1 (35 %) and
    S5.2.2 (20 %); the lateral displacement at BOS + 1.07 s against S5.2.3, which applies when
    ``amplitude_deg >= 5 A_deg`` (unknown, None, without A). ``x, y, psi`` (optional) give the
    path-based displacement as a cross-check.
    """
    notes: list[str] = []
    t = np.asarray(t, float)
    if processed:
        ch = SwdChannels(t=t, swa=np.asarray(swa, float), yaw_rate=np.asarray(yaw_rate, float),
                         ay=np.asarray(ay, float), swa_rate=steering_rate(t, swa),
                         zero_end=math.nan, zero_start=math.nan, offsets=(0.0, 0.0, 0.0))
    else:
        ch = process_swd_channels(t, swa, yaw_rate, ay, cutoff_of=cutoff_of)
        notes += ch.notes
    t_from = ch.zero_end if math.isfinite(ch.zero_end) else -math.inf
    t_bos = beginning_of_steer(t, ch.swa, t_from=t_from)
    if not math.isfinite(t_bos):
        notes.append('the steering-wheel angle never reached 5 deg: no BOS (S7.11.6)')
    direction = int(math.copysign(1.0, interp_at(t, ch.swa, t_bos))) if math.isfinite(t_bos) \
        else 0
    if amplitude_deg is None:
        amplitude_deg = float(np.nanmax(np.abs(ch.swa))) / _DEG
        notes.append('amplitude not stored: measured from the filtered angle')
    t_rev = steering_reversal(t, ch.swa, t_bos)
    t_cos = completion_of_steer(t, ch.swa, t_bos)
    peak, t_peak, local = second_peak_yaw_rate(t, ch.yaw_rate, ch.swa, t_bos)
    if math.isfinite(peak) and not local:
        notes.append('no local yaw-rate peak after the reversal: the largest value is used')
    r1 = interp_at(t, ch.yaw_rate, t_cos + 1.0) if math.isfinite(t_cos) else math.nan
    r175 = interp_at(t, ch.yaw_rate, t_cos + 1.75) if math.isfinite(t_cos) else math.nan
    ratio1 = yaw_rate_ratio(t, ch.yaw_rate, t_cos, peak, 1.0)
    ratio175 = yaw_rate_ratio(t, ch.yaw_rate, t_cos, peak, 1.75)
    if math.isfinite(t_cos) and not math.isfinite(r175):
        notes.append('the record ends before COS + 1.75 s')
    disp = lateral_displacement(t, ch.ay, t_bos) * direction if direction else math.nan
    disp_path = math.nan
    if x is not None and y is not None and psi is not None and direction:
        disp_path = lateral_displacement_from_path(t, x, y, psi, t_bos) * direction
    dmin = displacement_threshold(gvwr_kg)
    multiple = amplitude_deg / A_deg if A_deg else None
    applies = None if multiple is None else bool(multiple >= 5.0 - 1e-9)

    def check(value: float, ok: bool) -> bool | None:
        return None if not math.isfinite(value) else bool(ok)

    pass1 = check(ratio1, ratio1 <= YAW_RATIO_LIMIT_1S)
    pass175 = check(ratio175, ratio175 <= YAW_RATIO_LIMIT_175S)
    pass_d = check(disp, disp >= dmin) if applies is not False else None
    return SwdResult(amplitude_deg=float(amplitude_deg), direction=direction, t_bos=t_bos,
                     t_cos=t_cos, t_reversal=t_rev, peak_yaw_rate=peak, t_peak=t_peak,
                     peak_is_local=local, yaw_rate_1s=r1, yaw_rate_175s=r175,
                     ratio_1s=ratio1, ratio_175s=ratio175, displacement=disp,
                     displacement_path=disp_path, displacement_min=dmin,
                     displacement_applies=applies, multiple_of_A=multiple, pass_1s=pass1,
                     pass_175s=pass175, pass_displacement=pass_d, channels=ch, notes=notes)


# ================================================================ slowly increasing steer

@dataclass
class SisResult:
    """S7.6.1 result of one slowly-increasing-steer run."""

    A_deg: float                # steering-wheel angle of 0.3 g, rounded to 0.1 deg (signed)
    A_exact_deg: float          # before rounding
    slope: float                # a_y per steering-wheel angle [m/s^2 / rad]
    intercept: float            # [m/s^2]
    direction: int
    n_points: int
    window: tuple[float, float]  # |a_y| range used [m/s^2]
    notes: list[str] = field(default_factory=list)


def slowly_increasing_steer_A(t: np.ndarray, swa: np.ndarray, ay: np.ndarray, *,
                              target_g: float = 0.3, window_g: tuple[float, float] = (0.1, 0.375),
                              processed: bool = False, cutoff_of: str = 'combined',
                              zero_range_s: float = 1.0) -> SisResult:
    """A of one slowly-increasing-steer run (S7.6.1): the steering-wheel angle that gives a
    lateral acceleration of 0.3 g, by a least-squares line a_y = k delta_sw + c, to 0.1 deg.

    Processing: the steering-wheel angle and lateral acceleration are filtered as for the
    sine with dwell (S7.11.1, S7.11.3, 10 Hz and 6 Hz) and zeroed with the mean of the 1 s
    before the steering wheel first leaves +-0.5 deg ("static pre-test data"; the 75 deg/s
    zeroing range of S7.11.5 cannot apply to a 13.5 deg/s input).

    Regression window: the rule says "linear regression" but not over which data; used here:
    the ramp's first pass through ``window_g`` (default 0.1 g to 0.375 g, a band around 0.3 g
    that stays clear of the near-zero start and of the saturation above): the samples in the
    band before a_y first exceeds its top (and before the largest angle), so that a car whose
    a_y falls back through the band as it lets go adds no points. Returns NaN for A if 0.3 g
    is not reached.
    """
    t = np.asarray(t, float)
    notes: list[str] = []
    if processed:
        swa_f, ay_f = np.asarray(swa, float), np.asarray(ay, float)
    else:
        fs = _fs(t)
        swa_f = zero_phase_lowpass(np.asarray(swa, float), fs, 10.0, cutoff_of=cutoff_of)
        ay_f = zero_phase_lowpass(np.asarray(ay, float), fs, 6.0, cutoff_of=cutoff_of)
        t_ref = _left_rest(t, swa_f, 0.5 * _DEG)
        m = (t >= t_ref - zero_range_s) & (t < t_ref)
        if m.any():
            swa_f = swa_f - np.mean(swa_f[m])
            ay_f = ay_f - np.mean(ay_f[m])
        else:
            notes.append('no pre-steer data: not zeroed')
    i_max = int(np.nanargmax(np.abs(swa_f)))
    direction = 1 if swa_f[i_max] > 0 else -1
    lo, hi = window_g[0] * G, window_g[1] * G
    a_dir = direction * ay_f
    above = np.nonzero(a_dir[:i_max + 1] > hi)[0]
    end = int(above[0]) if above.size else i_max + 1        # the first pass only
    sel = np.zeros(len(t), bool)
    sel[:end] = True
    sel &= (a_dir >= lo) & (a_dir <= hi) & np.isfinite(a_dir) & np.isfinite(swa_f)
    target = target_g * G
    if np.nanmax(a_dir[:i_max + 1]) < target:
        notes.append(f'{target_g:g} g was not reached (max {np.nanmax(a_dir) / G:.3f} g)')
        return SisResult(math.nan, math.nan, math.nan, math.nan, direction, int(sel.sum()),
                         (lo, hi), notes)
    if sel.sum() < 2:
        notes.append('fewer than two samples in the regression window')
        return SisResult(math.nan, math.nan, math.nan, math.nan, direction, int(sel.sum()),
                         (lo, hi), notes)
    k, c = np.polyfit(direction * swa_f[sel], a_dir[sel], 1)
    angle = (target - c) / k                      # magnitude, rad
    a_exact = direction * angle / _DEG
    return SisResult(A_deg=round(float(a_exact), 1), A_exact_deg=float(a_exact), slope=float(k),
                     intercept=float(direction * c), direction=direction,
                     n_points=int(sel.sum()), window=(lo, hi), notes=notes)


def characteristic_A(values_deg: Iterable[float]) -> float:
    """The final A of S7.6.1: the mean of the absolute values of the per-run A's (each already
    to 0.1 deg), rounded to 0.1 deg. The rule asks for six runs (three per direction); this
    averages whatever finite values it is given (NaN if none)."""
    vals = [abs(float(v)) for v in values_deg if v is not None and math.isfinite(float(v))]
    if not vals:
        return math.nan
    return round(float(np.mean([round(v, 1) for v in vals])), 1)


def swd_amplitudes(A_deg: float) -> list[float]:
    """Steering-wheel amplitudes [deg] of one sine-with-dwell series (S7.9.3, S7.9.4).

    The first run is 1.5A and each next run is 0.5A larger, never beyond the final run; the
    final run is the greater of 6.5A and 270 deg when 6.5A <= 300 deg, and 300 deg when a 0.5A
    step up to 6.5A would exceed 300 deg. So A = 30 deg gives 45, 60, ..., 255, 270 (the steps
    continue past 6.5A = 195 deg up to the 270 deg final run); A = 50 deg gives 75 ... 300.
    Values are rounded to 0.1 deg.
    """
    if not (A_deg > 0 and math.isfinite(A_deg)):
        raise ValueError('A must be a positive angle in degrees')
    top = 6.5 * A_deg
    final = max(top, 270.0) if top <= 300.0 + 1e-9 else 300.0
    out: list[float] = []
    k = 3                                  # 1.5A = 3 half-A steps
    while k * 0.5 * A_deg < final - 1e-9:
        out.append(round(k * 0.5 * A_deg, 1))
        k += 1
    out.append(round(final, 1))
    return out


# ========================================================================== paper metrics

@dataclass
class TrackingError:
    """Yaw-rate tracking error r - r_d over a window [rad/s]."""

    rms: float
    max_abs: float
    t_max: float
    t_from: float
    n: int


def tracking_error(t: np.ndarray, r: np.ndarray, r_d: np.ndarray, *,
                   t_from: float | None = None, t_to: float | None = None) -> TrackingError:
    """RMS and largest |r - r_d| from ``t_from`` (e.g. the start of steer) to ``t_to``, over
    the samples where both are finite."""
    t = np.asarray(t, float)
    e = np.asarray(r, float) - np.asarray(r_d, float)
    m = _window(t, t_from, t_to) & np.isfinite(e)
    if not m.any():
        return TrackingError(math.nan, math.nan, math.nan,
                             math.nan if t_from is None else t_from, 0)
    idx = np.nonzero(m)[0]
    i = int(idx[np.argmax(np.abs(e[idx]))])
    return TrackingError(rms=rms(e[m]), max_abs=float(abs(e[i])), t_max=float(t[i]),
                         t_from=float(t[idx[0]]), n=int(m.sum()))


def time_to_within(t: np.ndarray, estimate: np.ndarray, truth: float, *, tol: float = 0.10,
                   t_from: float | None = None) -> float:
    """The first time from which |estimate - truth| <= tol |truth| holds to the end of the
    record (finite samples only); NaN if the last sample is outside the band."""
    t = np.asarray(t, float)
    est = np.asarray(estimate, float)
    m = _window(t, t_from, None) & np.isfinite(est)
    if not m.any():
        return math.nan
    idx = np.nonzero(m)[0]
    inside = np.abs(est[idx] - truth) <= tol * abs(truth)
    if not inside[-1]:
        return math.nan
    outside = np.nonzero(~inside)[0]
    k = 0 if outside.size == 0 else int(outside[-1]) + 1
    return float(t[idx[k]])


@dataclass
class LyapunovSummary:
    """The Lyapunov function V along a run and its numerical derivative."""

    v_initial: float
    v_max: float
    t_v_max: float
    v_final: float
    vdot_max: float             # largest dV/dt (> 0 means V increased somewhere)
    t_vdot_max: float
    increasing_fraction: float  # share of samples with dV/dt > tol
    tol: float


def lyapunov_summary(t: np.ndarray, V: np.ndarray, *, t_from: float | None = None,
                     rel_tol: float = 1e-6) -> LyapunovSummary:
    """V and V_dot = dV/dt (central differences) from ``t_from`` on. ``increasing_fraction``
    counts samples with V_dot above ``rel_tol`` times max|V_dot| (the paper's eq. 23 says
    V_dot <= 0 for the ideal design model)."""
    t = np.asarray(t, float)
    V = np.asarray(V, float)
    m = _window(t, t_from, None) & np.isfinite(V)
    if m.sum() < 2:
        return LyapunovSummary(*(math.nan,) * 8)
    tt, vv = t[m], V[m]
    vdot = np.gradient(vv, tt)
    i_max = int(np.argmax(vv))
    j_max = int(np.argmax(vdot))
    tol = rel_tol * float(np.max(np.abs(vdot))) if np.any(vdot) else 0.0
    return LyapunovSummary(v_initial=float(vv[0]), v_max=float(vv[i_max]),
                           t_v_max=float(tt[i_max]), v_final=float(vv[-1]),
                           vdot_max=float(vdot[j_max]), t_vdot_max=float(tt[j_max]),
                           increasing_fraction=float(np.mean(vdot > tol)), tol=tol)

