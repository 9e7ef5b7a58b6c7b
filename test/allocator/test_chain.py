"""The per-sample chain: gate, allocation, actuator, slip ceiling, achieved-moment report."""
from __future__ import annotations

import math

import pytest

from vsc_plant.vehicle import G, load_preset
from vsc_allocator.actuator import ActuatorParams
from vsc_allocator.allocation import AllocationParams, AllocatorCar, normal_loads
from vsc_allocator.chain import BrakeChain
from vsc_allocator.geometry import wheel_longitudinal_speeds, yaw_moment
from vsc_allocator.slip_limiter import SlipParams

SEDAN = load_preset('sedan')
CAR = AllocatorCar.from_vehicle(SEDAN)
R_E = SEDAN.rolling_radius
DT = 0.001
U = 22.0
FREE = [U / R_E] * 4   # free-rolling wheel speeds (straight running)


def chain(method='rule', lag=False, slip=True, **alloc) -> BrakeChain:
    return BrakeChain(CAR, SEDAN.wheel_inertia, AllocationParams(method=method, **alloc),
                      SlipParams(enabled=slip), ActuatorParams(lag_enabled=lag, tau=0.05), DT)


def free_rolling(u, v, r, steer):
    return [s / R_E for s in wheel_longitudinal_speeds(u, v, r, steer, CAR.geometry)]


@pytest.mark.parametrize('method', ['rule', 'cls'])
@pytest.mark.parametrize('ur, r, steer', [(-1500.0, 0.3, (0.06, 0.05)),
                                          (1500.0, 0.3, (0.06, 0.05)),
                                          (1500.0, -0.3, (-0.06, -0.05)),
                                          (-1500.0, -0.3, (-0.06, -0.05))])
def test_torques_make_the_requested_moment(method, ur, r, steer) -> None:
    c = chain(method)
    res = c.step(ur, 0.0, steer, U, 0.0, r, free_rolling(U, 0.0, r, steer))
    forces = [t / R_E for t in res.torques]
    assert yaw_moment(forces, steer, CAR.geometry) == pytest.approx(ur, rel=1e-3)
    assert res.achieved == pytest.approx(ur, rel=1e-3)
    assert res.shortfall == pytest.approx(0.0, abs=1e-3 * abs(ur))
    assert all(0.0 <= t for t in res.torques)
    assert res.torques[0] <= SEDAN.brake_torque_max_front
    assert res.torques[2] <= SEDAN.brake_torque_max_rear


def test_no_braking_below_min_speed() -> None:
    c = chain(min_speed=3.0)
    res = c.step(2000.0, 50.0, (0.1, 0.1), 2.9, 0.0, 0.5, [2.9 / R_E] * 4)
    assert res.torques == (0.0, 0.0, 0.0, 0.0)
    assert res.achieved == 0.0 and res.shortfall == 2000.0 and res.uv == 50.0


def test_lagged_torques_and_the_reported_moment_follow_the_actuator() -> None:
    c = chain(lag=True)
    ur, steer = -1000.0, (0.0, 0.0)
    full = 1000.0 / (SEDAN.track_front / 2) * R_E          # FR's torque, straight wheels
    for k in range(1, 6):
        res = c.step(ur, 0.0, steer, U, 0.0, 0.3, FREE)
        frac = 1.0 - math.exp(-k * DT / 0.05)
        assert res.torques[1] == pytest.approx(full * frac, rel=1e-9)
        assert res.achieved == pytest.approx(ur * frac, rel=1e-9)
        assert res.shortfall == pytest.approx(ur * (1.0 - frac), rel=1e-9)


def test_the_lag_keeps_to_the_measurement_times_across_skipped_samples() -> None:
    """Samples whose measurements are 1, 1, 3 and 0 periods apart (a real-time plant that
    dropped two ticks, then the same state again): the lag follows the time on the stamps,
    1 - exp(-t/tau) at t = 1, 2, 5, 5 periods, where counting samples would give 1, 2, 3, 4.
    Without stamps it counts samples, as before."""
    ur, steer = -1000.0, (0.0, 0.0)
    full = 1000.0 / (SEDAN.track_front / 2) * R_E          # FR's torque, straight wheels
    c = chain(lag=True)
    start = 7.0                                            # s, any stamp
    for periods, at in ((0, 1), (1, 2), (4, 5), (4, 5)):
        res = c.step(ur, 0.0, steer, U, 0.0, 0.3, FREE, omega_time=start + periods * DT)
        assert res.torques[1] == pytest.approx(full * (1.0 - math.exp(-at * DT / 0.05)),
                                               rel=1e-9), (periods, at)
    c.reset()                                              # a reset forgets the last time
    res = c.step(ur, 0.0, steer, U, 0.0, 0.3, FREE, omega_time=start + 100 * DT)
    assert res.torques[1] == pytest.approx(full * (1.0 - math.exp(-DT / 0.05)), rel=1e-9)


def test_slip_ceiling_releases_a_locked_wheel() -> None:
    c = chain()
    omegas = list(FREE)
    omegas[1] = 0.0                                        # FR locked
    res = c.step(-1000.0, 0.0, (0.0, 0.0), U, 0.0, 0.3, omegas)
    assert res.torques[1] == 0.0 and res.limited[1]
    assert res.slips[1] == pytest.approx(-1.0)
    assert res.shortfall == pytest.approx(-1000.0)


def test_load_transfer_from_u_r_limits_the_inner_rear() -> None:
    """Left turn (a_y = u r > 0): the inner (left) rear loses load; understeer request far
    beyond reach saturates RL at mu Fz_RL(a_y = u r)."""
    r = 0.35
    c = chain(slip=False)
    res = c.step(1e5, 0.0, (0.05, 0.05), U, 0.0, r)
    fz = normal_loads(CAR, 0.0, U * r)
    assert fz[2] < CAR.static_loads[2]
    assert res.allocation.forces[2] == pytest.approx(min(fz[2], SEDAN.brake_torque_max_rear / R_E))
    assert U * r < G  # a plausible a_y


def test_reset_zeroes_the_state() -> None:
    c = chain(lag=True)
    for _ in range(20):
        c.step(-1000.0, 0.0, (0.0, 0.0), U, 0.0, 0.3, FREE)
    c.reset()
    assert c.applied == (0.0, 0.0, 0.0, 0.0) and c.actuator.output == [0.0] * 4


def test_reapply_after_a_release_goes_through_the_lag_again() -> None:
    """The slip ceiling acts on the wheel pressure: after a release to zero, the torque
    builds up from zero through the lag, T (1 - exp(-k dt / tau))."""
    c = chain(lag=True)
    ur = -1000.0
    full = 1000.0 / (SEDAN.track_front / 2) * R_E
    for _ in range(10):
        c.step(ur, 0.0, (0.0, 0.0), U, 0.0, 0.3, FREE)
    locked = list(FREE)
    locked[1] = 0.0
    assert c.step(ur, 0.0, (0.0, 0.0), U, 0.0, 0.3, locked).torques[1] == 0.0
    for k in range(1, 4):
        res = c.step(ur, 0.0, (0.0, 0.0), U, 0.0, 0.3, FREE)
        assert res.torques[1] == pytest.approx(full * (1.0 - math.exp(-k * DT / 0.05)), rel=1e-9)
