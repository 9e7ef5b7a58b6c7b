"""Driver inputs against their definitions (FMVSS 126 S7.6 and S7.9.1, the paper's step)."""
from __future__ import annotations

import math

import pytest

from vsc_plant.driver import SpeedKeeper, SteerInput
from vsc_plant.paramspec import ParameterError

DEG = math.pi / 180.0


def test_sine_with_dwell_shape():
    a, f, t0 = 100 * DEG, 0.7, 1.0
    s = SteerInput(maneuver='sine_with_dwell', amplitude=a, start_time=t0, frequency=f, dwell=0.5)
    assert s.angle(t0 - 1e-3) == 0.0
    assert s.angle(t0 + 0.25 / f) == pytest.approx(a)           # first peak
    assert s.angle(t0 + 0.5 / f) == pytest.approx(0.0, abs=1e-12)
    assert s.angle(t0 + 0.75 / f) == pytest.approx(-a)          # second peak ...
    assert s.angle(t0 + 0.75 / f + 0.499) == pytest.approx(-a)  # ... held for 500 ms
    assert s.angle(t0 + 1.0 / f + 0.5 - 1e-6) == pytest.approx(0.0, abs=1e-4)
    assert s.angle(t0 + 3.0) == 0.0
    assert s.end_time == pytest.approx(t0 + 1.0 / f + 0.5)
    # the rate is the derivative of the angle
    for t in (t0 + 0.1, t0 + 0.9, t0 + 1.7, t0 + 1.8):
        h = 1e-6
        assert s.rate_at(t) == pytest.approx((s.angle(t + h) - s.angle(t - h)) / (2 * h), rel=1e-4, abs=1e-6)


def test_negative_amplitude_steers_right_first():
    s = SteerInput(maneuver='sine_with_dwell', amplitude=-50 * DEG, start_time=0.0)
    assert s.angle(0.25 / 0.7) == pytest.approx(-50 * DEG)


def test_slowly_increasing_steer_rate_and_limit():
    s = SteerInput(maneuver='slow_increase', amplitude=-270 * DEG, start_time=2.0, rate=13.5 * DEG)
    assert s.angle(4.0) == pytest.approx(-27.0 * DEG)
    assert s.angle(100.0) == pytest.approx(-270 * DEG)
    assert s.end_time == pytest.approx(2.0 + 20.0)


def test_step_ramp():
    s = SteerInput(maneuver='step', amplitude=80 * DEG, start_time=1.0, rise_time=0.2)
    assert s.angle(1.1) == pytest.approx(40 * DEG)
    assert s.angle(1.2) == pytest.approx(80 * DEG)
    ideal = SteerInput(maneuver='step', amplitude=80 * DEG, start_time=1.0, rise_time=0.0)
    assert ideal.angle(1.0) == pytest.approx(80 * DEG)


def test_speed_keeper_never_brakes_and_coasts_after_the_start():
    k = SpeedKeeper(mode='coast', target=20.0, mass=1000.0, rolling_radius=0.3, coast_from=1.0)
    assert sum(k.torques(0.0, 19.0, 0.001, rolling(19.0, 0.3))) > 0.0
    assert sum(k.torques(0.0, 25.0, 0.001, rolling(25.0, 0.3))) == 0.0
    assert sum(k.torques(1.0, 10.0, 0.001, rolling(10.0, 0.3))) == 0.0


def rolling(u: float, r: float) -> tuple[float, float, float, float]:
    return (u / r,) * 4


def test_speed_keeper_torque_is_limited_by_the_engine():
    k = SpeedKeeper(mode='hold', target=30.0, mass=1200.0, rolling_radius=0.3,
                    max_power=60e3, max_torque=2000.0)
    # far below the target: the PI asks for m e / T r = 1200 * 30 / 0.5 * 0.3 = 21.6 kN m
    assert sum(k.torques(0.0, 0.0, 0.001, (0.0,) * 4)) == pytest.approx(2000.0, rel=1e-12)
    # at a driveline speed of 100 rad/s the power limit, 60 kW / 100 rad/s, is the lower one
    assert sum(k.torques(0.0, 10.0, 0.001, (100.0,) * 4)) == pytest.approx(600.0, rel=1e-12)
    # the driveline speed is the torque-weighted mean: front split 0.25, front wheels at rest
    k = SpeedKeeper(mode='hold', target=30.0, mass=1200.0, rolling_radius=0.3, split_front=0.25,
                    max_power=60e3, max_torque=2000.0)
    tq = k.torques(0.0, 10.0, 0.001, (0.0, 0.0, 100.0, 200.0))
    omega_in = 0.75 * 150.0
    assert sum(tq) == pytest.approx(60e3 / omega_in, rel=1e-12)
    power = sum(t * w for t, w in zip(tq, (0.0, 0.0, 100.0, 200.0)))
    assert power == pytest.approx(60e3, rel=1e-12)    # the limit is the power the wheels take


def test_speed_keeper_does_not_wind_up_while_limited():
    k = SpeedKeeper(mode='hold', target=30.0, mass=1200.0, rolling_radius=0.3,
                    max_power=60e3, max_torque=2000.0)
    for _ in range(10_000):                         # 10 s held 10 m/s below the target
        k.torques(0.0, 20.0, 0.001, rolling(20.0, 0.3))
    assert k.integral == 0.0
    # at the target the torque is the integral's share only: nothing left to unwind
    assert sum(k.torques(0.0, 30.0, 0.001, rolling(30.0, 0.3))) == 0.0


def test_bad_steer_parameters_refused():
    with pytest.raises(ParameterError, match='steer.maneuver'):
        SteerInput.from_params({'maneuver': 'zigzag'})
    with pytest.raises(ParameterError, match='steer.frequency'):
        SteerInput.from_params({'frequency': -1.0})


def test_plant_with_the_speed_keeper_against_a_brake_stays_within_the_engine():
    """The oversteer car on mu 0.6 with one rear wheel braked spins out; the keeper, holding
    speed, may not put more power into the wheels than the engine has (before the limits it
    spun them up to about 1,500 rad/s)."""
    from vsc_plant.model import U
    from vsc_plant.sim import PlantSim, SimConfig
    from vsc_plant.vehicle import load_preset
    sim = PlantSim(load_preset('oversteer'), SimConfig(mu=0.6, longitudinal_model='combined'),
                   SteerInput(maneuver='none'), {'mode': 'hold', 'max_power_kw': 90.0})
    sim.set_brake([0.0, 0.0, 800.0, 0.0])
    worst = 0.0
    for _ in range(3000):
        spins = sim.wheel_speeds
        sim.advance(1)
        worst = max(worst, sum(t * w for t, w in zip(sim.drive, spins)))
    assert sim.state[U] < 10.0                      # it did spin out (u fell from 22 m/s)
    assert 0.0 < worst <= 90e3 * (1.0 + 1e-12)
