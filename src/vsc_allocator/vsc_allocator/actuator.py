"""Brake actuator: pressure build-up lag and torque rate limit (pure core, no rclpy).

The plant applies the brake torque it receives at once; a real hydraulic brake does not.
This model sits between the allocation and the slip limiter and stands for the ESC
hydraulics (pump, valves, line and caliper compliance), each wheel independently:

    dT/dt = sat_R((T_cmd - T) / tau)

a first-order lag of time constant tau (off: T follows T_cmd at once) whose rate is
saturated at R [N m/s] (off: no limit). Both are selectable; the defaults are off, which
is what the paper's ideal loop assumes. Values of tau around 0.02-0.05 s and R of a few
kN m/s represent a pump-fed ESC brake (van Zanten, SAE 2000-01-1633, notes the limited
pressure build-up rate of active braking).

Discretisation is exact for a command held constant over each sample dt (zero-order hold),
so the step response at the sample instants is exactly ``1 - exp(-k dt / tau)``:

* lag only: ``T+ = T + (1 - exp(-dt/tau)) (T_cmd - T)``;
* rate only: ``T+ = T + clip(T_cmd - T, -R dt, R dt)``;
* both: while ``|T_cmd - T| > R tau`` the rate is saturated and the error falls linearly
  at R, for the time ``t1 = (|e| - R tau) / R``; after that the lag is linear and the
  error decays as ``exp(-(dt - t1)/tau)``. Both pieces are solved in closed form.

The output is a convex combination of the previous output and the command, so with
non-negative commands it is never negative (and it is clamped at 0 anyway).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from vsc_plant.paramspec import ParameterError, ParamSpec, check_all

_P = ParamSpec
#: Parameters of the actuator model (the node declares them as ``actuator.<name>``).
ACTUATOR_SPECS: tuple[ParamSpec, ...] = (
    _P('lag_enabled', False, 'first-order brake pressure lag on each wheel'),
    _P('tau', 0.05, 'time constant of the brake pressure lag', 's', 0.0, 2.0, lo_open=True),
    _P('rate_limit_enabled', False, 'limit the rate of change of each brake torque'),
    _P('rate_limit', 10000.0, 'largest rate of change of a brake torque', 'N m/s', 0.0, 1e7,
       lo_open=True),
)


@dataclass(frozen=True)
class ActuatorParams:
    """Validated actuator parameters; meanings and ranges in :data:`ACTUATOR_SPECS`."""

    lag_enabled: bool = False
    tau: float = 0.05
    rate_limit_enabled: bool = False
    rate_limit: float = 10000.0

    def __post_init__(self) -> None:
        check_all(ACTUATOR_SPECS, self.__dict__, prefix='actuator.')

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> 'ActuatorParams':
        return cls(**check_all(ACTUATOR_SPECS, values, prefix='actuator.'))


def actuator_step(t: float, t_cmd: float, dt: float, tau: float | None,
                  rate: float | None) -> float:
    """Exact ZOH step of ``dT/dt = sat_rate((t_cmd - T)/tau)`` over ``dt`` (module doc).

    ``tau`` None: no lag; ``rate`` None: no rate limit.
    """
    e = t_cmd - t
    if tau is None:
        if rate is None:
            return t_cmd
        step = rate * dt
        return t + (step if e > step else (-step if e < -step else e))
    if rate is not None:
        knee = rate * tau          # error at which the lag's rate equals the limit
        ae = abs(e)
        if ae > knee:
            t1 = (ae - knee) / rate  # time spent on the rate limit
            s = 1.0 if e > 0.0 else -1.0
            if t1 >= dt:
                return t + s * rate * dt
            return t_cmd - s * knee * math.exp(-(dt - t1) / tau)
    return t_cmd - e * math.exp(-dt / tau)


class BrakeActuator:
    """The actuator model on ``n`` wheels with sample time ``dt``; state = torques [N m]."""

    def __init__(self, params: ActuatorParams, dt: float, n: int = 4) -> None:
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ParameterError(f"parameter 'control_period': {dt!r} s must be positive")
        self.params = params
        self.dt = dt
        self.n = n
        self._tau = params.tau if params.lag_enabled else None
        self._rate = params.rate_limit if params.rate_limit_enabled else None
        self._decay = math.exp(-dt / params.tau)
        self.reset()

    def reset(self, torques: Sequence[float] | None = None) -> None:
        """Set the torques (default zero)."""
        self.output = [0.0] * self.n if torques is None else [max(0.0, float(t))
                                                              for t in torques]

    def step(self, commands: Sequence[float], interval: float | None = None
             ) -> tuple[float, ...]:
        """Advance with ``commands`` held; return the new torques (>= 0).

        ``interval`` [s]: the time to advance, the time since the previous sample (None: the
        sample time ``dt``). A loop that skips samples (a real-time plant that dropped ticks,
        a lost message) passes the time that actually went by, so the lag and the rate limit
        keep to time, not to the count of samples; the step is exact for any interval. An
        interval of 0 (the same sample again) leaves the torques where they are.
        """
        tau, rate, out = self._tau, self._rate, self.output
        if tau is None and rate is None:
            for i in range(self.n):
                c = commands[i]
                out[i] = c if c > 0.0 else 0.0
            return tuple(out)
        dt, decay = self.dt, self._decay
        if interval is not None and interval != dt:
            if not interval > 0.0:              # no time went by (NaN included)
                return tuple(out)
            dt = interval
            decay = math.exp(-dt / tau) if rate is None else None   # (lag only uses it)
        for i in range(self.n):
            c = commands[i]
            c = c if c > 0.0 else 0.0
            if rate is None:  # lag only: the decay over dt
                y = c - (c - out[i]) * decay
            else:
                y = actuator_step(out[i], c, dt, tau, rate)
            out[i] = y if y > 0.0 else 0.0
        return tuple(out)
