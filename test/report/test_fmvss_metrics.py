"""FMVSS 126 (49 CFR 571.126) metrics on hand-built traces with hand-computed answers."""
from __future__ import annotations

import math

import numpy as np
import pytest

from report_synth import DEG, piecewise, swd_angle
from vsc_bringup import metrics as mt

DT = 0.001
T = np.round(np.arange(0.0, 5.5, DT), 9)
START, FREQ, DWELL = 1.0, 0.7, 0.5
COS_EXACT = START + 1.0 / FREQ + DWELL          # 2.928571...
REV_EXACT = START + 0.5 / FREQ                  # sign change between the two peaks


# ------------------------------------------------------------------- series (S7.9.3/S7.9.4)

def test_amplitude_series_continues_to_270_when_6_5A_is_smaller():
    # A = 30: 1.5A = 45, steps of 15 up to the final run max(6.5A = 195, 270) = 270
    assert mt.swd_amplitudes(30.0) == [45.0 + 15.0 * k for k in range(16)]
    assert mt.swd_amplitudes(30.0)[-1] == 270.0


def test_amplitude_series_final_run_not_on_a_step():
    # A = 25: 37.5, 50, ..., 262.5 (19 steps of 12.5), then the final run 270
    series = mt.swd_amplitudes(25.0)
    assert series[:3] == [37.5, 50.0, 62.5]
    assert series[-2:] == [262.5, 270.0]
    assert len(series) == 20


def test_amplitude_series_ends_at_6_5A_between_270_and_300():
    # A = 44: 6.5A = 286 <= 300 and > 270: final run 286; 66, 88, ..., 264, 286
    assert mt.swd_amplitudes(44.0) == [66.0, 88.0, 110.0, 132.0, 154.0, 176.0, 198.0, 220.0,
                                       242.0, 264.0, 286.0]


def test_amplitude_series_capped_at_300():
    # A = 50: 6.5A = 325 > 300, so the final run is 300 (6A = 300 is not repeated)
    assert mt.swd_amplitudes(50.0) == [75.0, 100.0, 125.0, 150.0, 175.0, 200.0, 225.0, 250.0,
                                       275.0, 300.0]
    # A = 48: 6.5A = 312 > 300: ... 6A = 288, then 300
    assert mt.swd_amplitudes(48.0)[-2:] == [288.0, 300.0]


# ----------------------------------------------------------- BOS, COS (S7.11.6, S7.11.7)

@pytest.mark.parametrize('amp_deg', [100.0, -60.0])
def test_beginning_and_completion_of_steer_on_the_ideal_trace(amp_deg):
    swa = swd_angle(T, amp_deg * DEG, start=START, freq=FREQ, dwell=DWELL)
    bos = mt.beginning_of_steer(T, swa)
    # angle reaches 5 deg when |A| sin(w tau) = 5 deg
    expected_bos = START + math.asin(5.0 / abs(amp_deg)) / (2 * math.pi * FREQ)
    assert bos == pytest.approx(expected_bos, abs=1e-5)
    assert mt.completion_of_steer(T, swa, bos) == pytest.approx(COS_EXACT, abs=DT)
    assert mt.steering_reversal(T, swa, bos) == pytest.approx(REV_EXACT, abs=1e-5)


def test_bos_after_the_zeroing_range_and_none_for_small_steer():
    swa = swd_angle(T, 100 * DEG)
    # a 6 deg blip before the zeroing range ends must be ignored
    swa = swa + np.where((T > 0.2) & (T < 0.3), 6 * DEG, 0.0)
    assert mt.beginning_of_steer(T, swa) == pytest.approx(0.2, abs=2 * DT)
    assert mt.beginning_of_steer(T, swa, t_from=0.5) == pytest.approx(
        START + math.asin(0.05) / (2 * math.pi * FREQ), abs=1e-5)
    assert math.isnan(mt.beginning_of_steer(T, swd_angle(T, 4.0 * DEG)))


def test_filtered_processing_moves_bos_and_cos_only_slightly():
    swa = swd_angle(T, 100 * DEG)
    ch = mt.process_swd_channels(T, swa + 2.0 * DEG, np.zeros_like(T), np.zeros_like(T))
    # zeroed on the static data before the steer; the phaseless filter's precursor of the
    # steer reaches a little into the zeroing range, hence not exact
    assert ch.offsets[0] == pytest.approx(2.0 * DEG, abs=0.01 * DEG)
    bos = mt.beginning_of_steer(T, ch.swa, t_from=ch.zero_end)
    assert bos == pytest.approx(START + math.asin(0.05) / (2 * math.pi * FREQ), abs=0.005)
    assert mt.completion_of_steer(T, ch.swa, bos) == pytest.approx(COS_EXACT, abs=0.02)


# ------------------------------------------------------------------- zeroing (S7.11.5)

def test_zeroing_range_needs_200_ms_above_75_deg_s():
    rate = np.zeros_like(T)
    rate[(T >= 1.0) & (T < 1.15)] = 80 * DEG            # 150 ms: not valid
    rate[(T >= 2.0) & (T < 2.3)] = -80 * DEG            # 300 ms (the other way): valid
    assert mt.zeroing_range_end(T, rate) == pytest.approx(2.0, abs=1e-9)
    rate[(T >= 2.0) & (T < 2.3)] = 70 * DEG             # below 75 deg/s: never
    assert math.isnan(mt.zeroing_range_end(T, rate))


def test_steering_rate_is_the_derivative_averaged_over_0_1_s():
    swa = 2.0 * T ** 2                                  # rate 4 t
    rate = mt.steering_rate(T, swa)
    mid = (T > 1.0) & (T < 4.0)
    # a centred average of a linear function is the function itself
    assert rate[mid] == pytest.approx(4.0 * T[mid], abs=1e-6)


def test_zeroing_removes_a_sensor_offset_from_yaw_rate_and_ay():
    swa = swd_angle(T, 100 * DEG)
    yaw = np.where(T > 2.0, 0.3, 0.0) + 0.01           # 0.01 rad/s offset at rest
    ay = np.where(T > 2.0, 4.0, 0.0) - 0.2
    ch = mt.process_swd_channels(T, swa, yaw, ay)
    rest = (T > ch.zero_start) & (T < ch.zero_end)
    assert 0.9 < ch.zero_end < 1.01
    assert ch.offsets[1] == pytest.approx(0.01, abs=1e-6)
    assert ch.offsets[2] == pytest.approx(-0.2, abs=1e-6)
    assert np.abs(ch.yaw_rate[rest]).max() < 1e-6
    assert ch.yaw_rate[T > 2.5].mean() == pytest.approx(0.3, abs=1e-4)
    assert ch.ay[T > 2.5].mean() == pytest.approx(4.0, abs=1e-4)


@pytest.mark.parametrize('amp_deg', [23.5, -26.0])
def test_a_small_amplitude_is_zeroed_on_the_static_data_before_its_steer(amp_deg):
    """Below about 28.6 deg a 0.7 Hz steer's first quarter-wave never holds 75 deg/s for
    200 ms (peak rate 2 pi 0.7 A); its reversal does, once the wheel is near A. Zeroing on the
    1 s before that (the rule's "next instant", S7.11.5.1) took the first half-wave of the
    steer as the offset and put BOS 0.5 s late; the channels are zeroed on the static data
    before the steer instead, and BOS is where the ideal trace reaches 5 deg."""
    swa = swd_angle(T, amp_deg * DEG, start=START, freq=FREQ, dwell=DWELL)
    yaw = 0.01 + 0.2 * swa                              # an offset at rest, then the steer
    ch = mt.process_swd_channels(T, swa + 1.0 * DEG, yaw, 5.0 * swa)
    assert ch.offsets[0] == pytest.approx(1.0 * DEG, abs=0.01 * DEG)
    assert ch.offsets[1] == pytest.approx(0.01, abs=1e-4)
    assert any('after the steer had begun' in n for n in ch.notes)
    bos = mt.beginning_of_steer(T, ch.swa, t_from=ch.zero_start)
    expected = START + math.asin(5.0 / abs(amp_deg)) / (2 * math.pi * FREQ)
    assert bos == pytest.approx(expected, abs=0.002)
    assert mt.completion_of_steer(T, ch.swa, bos) == pytest.approx(COS_EXACT, abs=0.02)


# ------------------------------------------------------ yaw-rate ratio (S5.2.1, S5.2.2, S7.11.8)

def yaw_trace(at_1s: float, at_175s: float, *, later_bigger: bool = False) -> np.ndarray:
    """A yaw rate [rad/s] for a left-first sine with dwell: +15 deg/s first peak, crossing
    over after the steering reversal, -20 deg/s peak, then plateaus of ``at_1s`` and
    ``at_175s`` deg/s (signed as the peak: negative) around COS + 1.0 s and + 1.75 s."""
    c = COS_EXACT
    knots = [(1.0, 0.0), (1.45, 15.0), (1.95, 0.0), (2.40, -20.0)]
    if later_bigger:
        knots += [(2.70, -15.0), (c + 0.3, -25.0)]
    knots += [(c + 0.9, -at_1s), (c + 1.1, -at_1s), (c + 1.65, -at_175s), (c + 1.85, -at_175s),
              (c + 2.4, 0.0)]
    return piecewise(knots)(T) * DEG


def swd_result(yaw: np.ndarray, **kw) -> mt.SwdResult:
    swa = swd_angle(T, 100 * DEG)
    return mt.sine_with_dwell_metrics(T, swa, yaw, np.zeros_like(T), processed=True,
                                      amplitude_deg=100.0, **kw)


def test_yaw_rate_ratios_35_and_15_percent():
    res = swd_result(yaw_trace(7.0, 3.0))
    assert res.peak_yaw_rate == pytest.approx(-20 * DEG, rel=1e-9)
    assert res.t_peak == pytest.approx(2.40, abs=DT)
    assert res.ratio_1s == pytest.approx(0.35, abs=1e-9)
    assert res.ratio_175s == pytest.approx(0.15, abs=1e-9)
    assert res.yaw_rate_1s == pytest.approx(-7 * DEG, rel=1e-9)
    assert res.pass_175s is True


def test_the_peak_is_the_first_local_peak_after_the_reversal():
    res = swd_result(yaw_trace(7.0, 3.0, later_bigger=True))
    assert res.peak_yaw_rate == pytest.approx(-20 * DEG, rel=1e-9)     # not the -25 later
    assert res.ratio_1s == pytest.approx(0.35, abs=1e-9)


@pytest.mark.parametrize('at_1s, at_175s, ok_1s, ok_175s', [
    (6.8, 3.0, True, True),     # 34 %, 15 %
    (7.4, 3.0, False, True),    # 37 % > 35 %
    (6.0, 4.4, True, False),    # 22 % > 20 %
    (-3.0, -1.0, True, True),   # swung past zero: negative ratios pass
])
def test_yaw_rate_ratio_limits(at_1s, at_175s, ok_1s, ok_175s):
    res = swd_result(yaw_trace(at_1s, at_175s))
    assert res.ratio_1s == pytest.approx(at_1s / 20.0, abs=1e-9)
    assert res.ratio_175s == pytest.approx(at_175s / 20.0, abs=1e-9)
    assert res.pass_1s is ok_1s
    assert res.pass_175s is ok_175s


def test_right_first_run_is_mirrored():
    swa = swd_angle(T, -100 * DEG)
    res = mt.sine_with_dwell_metrics(T, swa, -yaw_trace(7.4, 3.0), np.zeros_like(T),
                                     processed=True, amplitude_deg=100.0)
    assert res.direction == -1
    assert res.peak_yaw_rate == pytest.approx(20 * DEG, rel=1e-9)
    assert res.ratio_1s == pytest.approx(0.37, abs=1e-9)
    assert res.pass_1s is False


def test_ratio_is_undetermined_when_the_record_ends_too_early():
    cut = T < COS_EXACT + 1.5
    swa = swd_angle(T, 100 * DEG)
    res = mt.sine_with_dwell_metrics(T[cut], swa[cut], yaw_trace(6.0, 3.0)[cut],
                                     np.zeros(cut.sum()), processed=True, amplitude_deg=100.0)
    assert res.ratio_1s == pytest.approx(0.30, abs=1e-9) and res.pass_1s is True
    assert math.isnan(res.ratio_175s) and res.pass_175s is None and res.passed is None


def test_full_processing_keeps_the_ratios():
    """Raw channels through the S7.11 filters: plateaus keep their values; the flat-topped peak
    gains under 1 % from the filter's overshoot at its corners."""
    c = COS_EXACT
    yaw = piecewise([(1.0, 0.0), (1.45, 15.0), (1.95, 0.0), (2.30, -20.0), (2.50, -20.0),
                     (c + 0.8, -6.0), (c + 1.2, -6.0), (c + 1.55, -3.0), (c + 1.95, -3.0),
                     (c + 2.4, 0.0)])(T) * DEG
    swa = swd_angle(T, 100 * DEG)
    res = mt.sine_with_dwell_metrics(T, swa, yaw, np.zeros_like(T), amplitude_deg=100.0)
    assert res.peak_yaw_rate == pytest.approx(-20 * DEG, rel=0.01)
    assert res.ratio_1s == pytest.approx(0.30, abs=0.003)
    assert res.ratio_175s == pytest.approx(0.15, abs=0.003)
    assert res.pass_1s and res.pass_175s


# ---------------------------------------------------- lateral displacement (S5.2.3, S7.11.9)

def test_constant_lateral_acceleration_gives_a_t2_over_2():
    t_bos = 1.0037                      # between samples on purpose
    a = 3.0
    got = mt.lateral_displacement(T, np.full_like(T, a), t_bos)
    assert got == pytest.approx(a * 1.07 ** 2 / 2.0, abs=1e-12)     # 1.717350 m


def test_linear_lateral_acceleration_gives_c_t3_over_6():
    t_bos = 1.2345
    c = 2.5
    ay = c * np.clip(T - t_bos, 0.0, None)
    got = mt.lateral_displacement(T, ay, t_bos)
    assert got == pytest.approx(c * 1.07 ** 3 / 6.0, abs=1e-6)


def test_acceleration_before_bos_does_not_count():
    ay = np.where(T < 1.0, 50.0, 3.0)   # velocity and displacement are zeroed at BOS
    assert mt.lateral_displacement(T, ay, 1.5) == pytest.approx(3.0 * 1.07 ** 2 / 2, abs=1e-12)


def test_path_displacement_is_normal_to_the_initial_heading():
    heading = 0.3
    # moving along the heading at 20 m/s, plus 2 m to the left of it at BOS + 1.07 s
    s = 20.0 * T
    side = np.where(T >= 2.07, 2.0, 0.0)
    x = s * math.cos(heading) - side * math.sin(heading)
    y = s * math.sin(heading) + side * math.cos(heading)
    got = mt.lateral_displacement_from_path(T, x, y, np.full_like(T, heading), 1.0)
    assert got == pytest.approx(2.0, abs=1e-9)


@pytest.mark.parametrize('gvwr, expected', [(None, 1.83), (1500.0, 1.83), (3500.0, 1.83),
                                            (3600.0, 1.52)])
def test_displacement_threshold(gvwr, expected):
    assert mt.displacement_threshold(gvwr) == expected


def test_displacement_applies_from_5A_and_decides_the_run():
    swa = swd_angle(T, 100 * DEG)
    yaw = yaw_trace(5.0, 2.0)
    ay = np.where(T >= 1.0, 3.0, 0.0)   # 3 * 1.07^2 / 2 = 1.717 m < 1.83 m
    kw = dict(processed=True, amplitude_deg=100.0)
    low = mt.sine_with_dwell_metrics(T, swa, yaw, ay, A_deg=22.0, **kw)     # 4.55 A
    assert low.displacement_applies is False and low.pass_displacement is None
    assert low.passed is True
    high = mt.sine_with_dwell_metrics(T, swa, yaw, ay, A_deg=20.0, **kw)    # 5.0 A
    assert high.multiple_of_A == pytest.approx(5.0)
    assert high.displacement_applies is True
    assert high.displacement == pytest.approx(1.717350, abs=1e-3)
    assert high.pass_displacement is False and high.passed is False
    more = mt.sine_with_dwell_metrics(T, swa, yaw, 1.1 * ay, A_deg=20.0, **kw)  # 1.889 m
    assert more.pass_displacement is True and more.passed is True
    unknown = mt.sine_with_dwell_metrics(T, swa, yaw, 1.1 * ay, **kw)
    assert unknown.displacement_applies is None and unknown.passed is True
    # A unknown and the displacement short: whether S5.2.3 applies decides, so undetermined
    assert mt.sine_with_dwell_metrics(T, swa, yaw, ay, **kw).passed is None


# ------------------------------------------------------ slowly increasing steer (S7.6.1)

def sis_trace(direction: int, *, per_deg_g: float, offset_deg: float = 0.0,
              noise: float = 0.0, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.round(np.arange(0.0, 12.0, DT), 9)
    swa = direction * np.clip(13.5 * (t - 1.0), 0.0, 135.0) * DEG
    # a_y = k (delta - offset) beyond a dead band of ``offset`` degrees (continuous)
    ay = per_deg_g * mt.G * direction * np.clip(np.abs(swa) / DEG - offset_deg, 0.0, None)
    ay = np.clip(ay, -0.8 * mt.G, 0.8 * mt.G)          # saturation, outside the window
    rng = np.random.default_rng(seed)
    return t, swa, ay + noise * rng.standard_normal(t.size)


def test_A_by_regression_on_a_linear_gain_with_noise():
    # 0.3 g at 20 deg: 0.015 g per degree
    for direction, seed in ((1, 1), (-1, 2)):
        t, swa, ay = sis_trace(direction, per_deg_g=0.015, noise=0.05, seed=seed)
        res = mt.slowly_increasing_steer_A(t, swa, ay)
        assert res.direction == direction
        assert res.A_deg == pytest.approx(direction * 20.0, abs=0.1)
        assert res.A_deg == round(res.A_deg, 1)


def test_A_uses_the_regression_intercept():
    # a_y = k (delta - 2 deg) beyond 2 deg: 0.3 g at 22 deg
    t, swa, ay = sis_trace(1, per_deg_g=0.015, offset_deg=2.0)
    assert mt.slowly_increasing_steer_A(t, swa, ay).A_deg == pytest.approx(22.0, abs=0.05)


def test_A_needs_0_3_g():
    t, swa, ay = sis_trace(1, per_deg_g=0.015)
    res = mt.slowly_increasing_steer_A(t, swa, np.clip(ay, None, 0.25 * mt.G))
    assert math.isnan(res.A_deg) and res.notes


def test_A_takes_the_first_pass_through_the_window_only():
    """a_y rises at 0.015 g/deg to 0.6 g, then falls back through the window while the steer
    still rises (a car letting go): the points of the fall would bend the line (A = 313.5
    deg before); only the first pass counts, A = 20 deg."""
    t, swa, _ = sis_trace(1, per_deg_g=0.015)
    delta = np.abs(swa) / DEG
    ay = np.where(delta <= 40.0, 0.015 * delta, np.maximum(0.6 - 0.02 * (delta - 40.0), 0.0))
    res = mt.slowly_increasing_steer_A(t, swa, ay * mt.G)
    assert res.A_deg == pytest.approx(20.0, abs=0.1)


def test_A_is_zeroed_past_an_angle_sensor_offset():
    """A 1 deg offset of the angle sensor at rest (what S7.11.1's zeroing removes) is zeroed
    on the static data before the steer: A stays 20 deg (21 deg before, not zeroed)."""
    t, swa, ay = sis_trace(1, per_deg_g=0.015)
    res = mt.slowly_increasing_steer_A(t, swa + 1.0 * DEG, ay)
    assert res.A_deg == pytest.approx(20.0, abs=0.1)
    assert not res.notes


def test_characteristic_A_averages_absolute_values_to_0_1_deg():
    assert mt.characteristic_A([20.1, -19.9, 20.0, -20.2, 20.3, -19.8]) == 20.1   # 120.3 / 6
    assert mt.characteristic_A([20.1, 20.2, -20.2]) == 20.2                       # 20.1667
    assert mt.characteristic_A([19.96, 20.04]) == 20.0      # each run first to 0.1 deg
    assert math.isnan(mt.characteristic_A([]))


def test_a_yaw_rate_that_only_grows_uses_its_largest_value():
    # a spin: after crossing over, the yaw rate grows to the end of the record (no local peak)
    yaw = piecewise([(1.0, 0.0), (1.45, 15.0), (1.95, 0.0), (T[-1], -60.0)])(T) * DEG
    res = swd_result(yaw)
    assert res.peak_is_local is False
    assert res.peak_yaw_rate == pytest.approx(-60 * DEG, rel=1e-9)
    slope = 60.0 / (T[-1] - 1.95)                       # deg/s per s after the crossing
    expected = slope * (COS_EXACT + 1.0 - 1.95) / 60.0
    assert res.ratio_1s == pytest.approx(expected, abs=2e-4)   # COS to within one sample
    assert res.pass_1s is False and res.passed is False
