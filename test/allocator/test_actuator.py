"""Brake actuator model: exact sampling of the lag and the rate limit.

References: the analytic step response 1 - exp(-t/tau), the analytic ramp, and a fine
fixed-step RK4 integration of dT/dt = sat_R((T_cmd - T)/tau) done here.
"""
from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vsc_plant.paramspec import ParameterError
from vsc_allocator.actuator import ActuatorParams, BrakeActuator, actuator_step

DT = 0.001


def test_lag_step_response_equals_one_minus_exp_at_sample_instants() -> None:
    tau, step = 0.05, 1800.0
    act = BrakeActuator(ActuatorParams(lag_enabled=True, tau=tau), DT, n=1)
    for k in range(1, 301):
        y = act.step([step])[0]
        assert y == pytest.approx(step * (1.0 - math.exp(-k * DT / tau)), rel=1e-12)


def test_lag_release_decays_exponentially() -> None:
    tau, start = 0.02, 1000.0
    act = BrakeActuator(ActuatorParams(lag_enabled=True, tau=tau), DT, n=1)
    act.reset([start])
    for k in range(1, 101):
        assert act.step([0.0])[0] == pytest.approx(start * math.exp(-k * DT / tau), rel=1e-12)


def test_rate_limit_only_is_an_exact_ramp() -> None:
    rate, target = 5000.0, 1234.0
    act = BrakeActuator(ActuatorParams(rate_limit_enabled=True, rate_limit=rate), DT, n=1)
    for k in range(1, 400):
        assert act.step([target])[0] == pytest.approx(min(rate * k * DT, target), rel=1e-12)


def rk4_reference(y: float, u: float, dt: float, tau: float, rate: float, n: int = 20000) -> float:
    def f(t_: float) -> float:
        return max(-rate, min(rate, (u - t_) / tau))
    h = dt / n
    for _ in range(n):
        k1 = f(y)
        k2 = f(y + 0.5 * h * k1)
        k3 = f(y + 0.5 * h * k2)
        k4 = f(y + h * k3)
        y += h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return y


@pytest.mark.parametrize('y0, u', [
    (0.0, 2000.0),     # on the rate limit for the whole sample
    (0.0, 112.0),      # crosses the knee (R tau = 100 N m) inside the sample
    (0.0, 60.0),       # never on the limit
    (2000.0, 0.0),     # release on the limit
    (105.0, 0.0),      # release crossing the knee
])
def test_lag_with_rate_limit_matches_fine_integration(y0, u) -> None:
    tau, rate, dt = 0.02, 5000.0, 0.004   # knee R tau = 100 N m
    assert actuator_step(y0, u, dt, tau, rate) == pytest.approx(
        rk4_reference(y0, u, dt, tau, rate), rel=1e-9, abs=1e-9)


@pytest.mark.parametrize('lag, rate', [(True, False), (False, True), (True, True)])
def test_a_longer_interval_is_the_time_that_went_by(lag, rate) -> None:
    """A sample after k skipped ones, stepped by its interval k DT, lands where the analytic
    response is at that time (lag: 1 - exp(-t/tau); rate: the ramp R t; both: the fine
    integration), not one DT along it."""
    tau, limit, target, k = 0.02, 20000.0, 1500.0, 4
    params = ActuatorParams(lag_enabled=lag, tau=tau, rate_limit_enabled=rate, rate_limit=limit)
    act = BrakeActuator(params, DT, n=1)
    t = DT
    first = act.step([target])[0]
    later = act.step([target], interval=k * DT)[0]
    t += k * DT
    if lag and not rate:
        expected = (target * (1.0 - math.exp(-DT / tau)), target * (1.0 - math.exp(-t / tau)))
    elif rate and not lag:
        expected = (limit * DT, limit * t)
    else:
        expected = (rk4_reference(0.0, target, DT, tau, limit),
                    rk4_reference(0.0, target, t, tau, limit))
    assert (first, later) == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize('interval', [0.0, -DT, math.nan])
def test_no_time_gone_by_leaves_the_torques(interval) -> None:
    act = BrakeActuator(ActuatorParams(lag_enabled=True, rate_limit_enabled=True), DT, n=2)
    before = act.step([800.0, 300.0])
    assert act.step([2000.0, 0.0], interval=interval) == before
    assert act.step([2000.0, 0.0], interval=DT) != before      # and time moves it again


def test_off_passes_through_and_clamps_negative_commands() -> None:
    act = BrakeActuator(ActuatorParams(), DT)
    assert act.step([10.0, 0.0, 2500.0, -5.0]) == (10.0, 0.0, 2500.0, 0.0)


@settings(max_examples=200, deadline=None)
@given(cmds=st.lists(st.tuples(*[st.floats(-500.0, 5000.0)] * 4), min_size=1, max_size=30),
       lag=st.booleans(), rate=st.booleans(), tau=st.floats(0.002, 0.5),
       limit=st.floats(100.0, 1e5))
def test_torques_never_negative_and_between_old_and_command(cmds, lag, rate, tau, limit) -> None:
    act = BrakeActuator(ActuatorParams(lag_enabled=lag, tau=tau, rate_limit_enabled=rate,
                                       rate_limit=limit), DT)
    for cmd in cmds:
        old = list(act.output)
        out = act.step(cmd)
        for o, y, c in zip(old, out, cmd):
            c = max(c, 0.0)
            assert y >= 0.0
            assert min(o, c) - 1e-9 <= y <= max(o, c) + 1e-9
            if rate:
                assert abs(y - o) <= limit * DT * (1 + 1e-9) + 1e-9


def test_bad_parameters_are_named() -> None:
    with pytest.raises(ParameterError, match=r'actuator\.tau'):
        ActuatorParams.from_mapping({'lag_enabled': True, 'tau': 0.0})
    with pytest.raises(ParameterError, match=r'actuator\.rate_limit'):
        ActuatorParams(rate_limit=-1.0)
