"""The paper's metrics (sideslip, tracking error, settling of the estimates, Lyapunov) and the
wheel slip, on traces with hand-computed answers."""
from __future__ import annotations

import math

import numpy as np
import pytest

from vsc_bringup import metrics as mt
from vsc_bringup.signals import wheel_slip

T = np.round(np.arange(0.0, 10.0, 0.001), 9)


def test_time_to_within_ten_percent_of_a_first_order_approach():
    tau, truth, t0 = 0.8, 120_000.0, 1.0
    est = np.where(T >= t0, truth * (1.0 - np.exp(-(T - t0) / tau)), 0.0)
    # |est - truth| = truth exp(-(t - t0)/tau) <= 0.1 truth  <=>  t - t0 >= tau ln 10
    got = mt.time_to_within(T, est, truth, tol=0.10)
    assert got - t0 == pytest.approx(tau * math.log(10.0), abs=0.001)


def test_time_to_within_counts_the_last_entry_and_needs_the_end_inside():
    truth = 84_000.0
    est = np.full_like(T, truth)
    est[(T > 3.0) & (T < 4.0)] = 1.2 * truth            # leaves the band for a while
    assert mt.time_to_within(T, est, truth) == pytest.approx(4.0, abs=0.001)
    est[-1] = 0.5 * truth                                # outside at the end: never settled
    assert math.isnan(mt.time_to_within(T, est, truth))
    # just inside and just outside the band edge
    assert mt.time_to_within(T, np.full_like(T, 1.0999 * truth), truth) == T[0]
    assert math.isnan(mt.time_to_within(T, np.full_like(T, 0.8999 * truth), truth))


def test_tracking_error_rms_and_max():
    r_d = np.where(T >= 1.0, 0.3, 0.0)
    r = r_d + np.where(T >= 1.0, 0.02 * np.sin(2 * np.pi * (T - 1.0)), 0.0)
    te = mt.tracking_error(T, r, r_d, t_from=1.0, t_to=9.0)       # 8 whole periods
    assert te.rms == pytest.approx(0.02 / math.sqrt(2.0), rel=1e-4)
    assert te.max_abs == pytest.approx(0.02, rel=1e-6)
    assert te.t_max == pytest.approx(1.25, abs=0.001)
    r_d_nan = r_d.copy()
    r_d_nan[-5:] = np.nan                                            # answers missing: skipped
    assert mt.tracking_error(T, r, r_d_nan, t_from=1.0).n == (T >= 1.0).sum() - 5


def test_peak_and_final_sideslip():
    beta = np.where(T < 1.0, 0.0, -0.06 * np.exp(-(T - 1.0)) - 0.04)
    beta[T > 9.4] = -0.04
    val, when = mt.peak_abs(T, beta, t_from=1.0)
    assert val == pytest.approx(-0.10) and when == pytest.approx(1.0)
    assert mt.final_value(T, beta, 0.5) == pytest.approx(-0.04, abs=1e-12)
    ramp = T.copy()
    # last sample 9.999 s: the window holds 8.999 .. 9.999, mean 9.499
    assert mt.final_value(T, ramp, 1.0) == pytest.approx(9.499, abs=1e-9)


def test_lyapunov_summary_decreasing_and_increasing():
    down = mt.lyapunov_summary(T, 5.0 * np.exp(-T))
    assert down.v_initial == pytest.approx(5.0)
    assert down.v_max == pytest.approx(5.0) and down.t_v_max == 0.0
    assert down.vdot_max < 0.0 and down.increasing_fraction == 0.0
    bump = 5.0 * np.exp(-T) + np.where((T > 4.0) & (T < 5.0), T - 4.0, 0.0)
    up = mt.lyapunov_summary(T, bump)
    # dV/dt = 1 - 5 exp(-t) on the bump, largest at its end t = 5
    assert up.vdot_max == pytest.approx(1.0 - 5.0 * math.exp(-5.0), abs=0.01)
    assert up.increasing_fraction == pytest.approx(0.1, abs=0.002)   # 1 s of 10 s


def test_wheel_slip_per_wheel_speed_at_the_wheel_centre():
    u, r, re, tf, tr = 20.0, 0.5, 0.3, 1.4, 1.6
    # centre speeds: FL 20 - 0.35 = 19.65, FR 20.35, RL 20 - 0.4 = 19.6, RR 20.4
    omega = np.array([[19.65 * 0.9 / re, 20.35 / re, 19.6 * 0.5 / re, 0.0]])
    k = wheel_slip(np.array([u]), np.array([r]), omega, re, tf, tr)
    assert k[0] == pytest.approx([-0.1, 0.0, -0.5, -1.0], abs=1e-12)
    # near standstill the denominator is floored at 3 m/s
    k = wheel_slip(np.array([1.0]), np.array([0.0]), np.zeros((1, 4)), re, tf, tr)
    assert k[0] == pytest.approx([-1.0 / 3.0] * 4)


def test_wheel_slip_is_the_plants_along_the_steered_wheel():
    """With v, the axle distances and the steer angles the report's slip is eq. 7 as the
    plant computes it, the wheel-centre velocity turned into each steered wheel's axes:
    equal to the plant's own outputs in a braked step steer (they differed by up to 0.006
    in the paper's run with the straight-ahead speed u -+ r t/2)."""
    import math as m

    from vsc_plant.driver import SteerInput
    from vsc_plant.model import OMEGA, R, U, V
    from vsc_plant.sim import PlantSim, SimConfig
    from vsc_plant.vehicle import load_preset
    car = load_preset('sedan')
    sim = PlantSim(car, SimConfig(), SteerInput(maneuver='step', amplitude=m.radians(200.0),
                                                start_time=0.0),
                   {'mode': 'hold', 'target_kmh': 60.0})
    sim.set_brake((800.0, 0.0, 300.0, 0.0))
    sim.advance(700)
    out, x = sim.outputs(), sim.state
    k = wheel_slip(np.array([x[U]]), np.array([x[R]]), np.array([[x[i] for i in OMEGA]]),
                   car.rolling_radius, car.track_front, car.track_rear, v=np.array([x[V]]),
                   a=car.a, b=car.b, steer=np.array([out.steer[:2]]))
    assert abs(out.steer[0]) > 0.1                         # steered well away from straight
    assert k[0] == pytest.approx(list(out.kappa), rel=1e-9, abs=1e-12)


def test_runs_whose_peaks_are_far_apart_get_a_symmetric_log_axis():
    """The paper gains' Ur of 1.5e9 N m beside the tuned preset's 3e4: on a linear axis the
    latter is a flat line; a symmetric log axis shows both. Runs of one size stay linear."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from vsc_bringup.report import _log_scale_if_apart
    t = np.linspace(0.0, 1.0, 50)
    fig, (a1, a2) = plt.subplots(2)
    assert _log_scale_if_apart(a1, [1.5e9 * np.sin(t), 3.2e4 * np.sin(t), None])
    assert a1.get_yscale() == 'symlog'
    assert not _log_scale_if_apart(a2, [3.2e4 * np.sin(t), 1.0e4 * np.cos(t)])
    assert a2.get_yscale() == 'linear'
    plt.close(fig)
