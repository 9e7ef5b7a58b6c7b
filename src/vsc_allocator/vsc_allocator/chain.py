"""The allocator's per-sample chain: request -> brake forces -> actuator -> slip ceiling.

Pure core (no rclpy); the node is a thin shell around :class:`BrakeChain`.

Per sample (sample time dt = the controller's period):

1. Gate: below ``allocator.min_speed`` (forward speed u) no brake torque is planned: a yaw
   moment by braking needs a rolling car, and yaw control at walking pace is not wanted
   (and the slip is ill-defined near standstill).
2. Allocation (:mod:`vsc_allocator.allocation`) with the front steer angles, the yaw rate
   and the load-transfer estimate. a_y is estimated as ``u r`` (steady-state kinematics,
   neglecting v_dot) unless given; a_x is 0 unless given (no longitudinal-acceleration
   signal on the allocator's inputs).
3. Torque command ``T_i = F_i r_e``.
4. Actuator (:mod:`vsc_allocator.actuator`): pressure build-up lag and rate limit, advanced
   by the time between this sample's measurement and the previous one's (the nominal dt when
   either is unknown), so that skipped samples do not slow it.
5. Slip ceiling (:mod:`vsc_allocator.slip_limiter`) on the actuator's output. The ceiling
   acts on the wheel's pressure itself (ABS outlet valves), so the actuator state is set to
   the limited torque: a re-apply after a release goes through the lag again.

The achieved yaw moment reported is that of the torques actually sent,
``sum_i g_i T_i / r_e`` (steady-wheel brake force), so it includes the actuator's lag and
the slip ceiling, not only the allocation's saturation.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from vsc_allocator.actuator import ActuatorParams, BrakeActuator
from vsc_allocator.allocation import (Allocation, AllocationParams, AllocatorCar,
                                      build_problem, make_allocator, zero_allocation)
from vsc_allocator.geometry import Quad, lever_arms, wheel_longitudinal_speeds
from vsc_allocator.slip_limiter import SlipLimiter, SlipParams


@dataclass(frozen=True, slots=True)
class ChainResult:
    """One sample's output.

    ``torques`` (FL, FR, RL, RR) [N m] >= 0: what to send to the brakes. ``achieved``
    [N m]: their yaw moment; ``shortfall`` = Ur - achieved [N m]; ``uv`` [N]: passed
    through. ``allocation``: the planned forces before actuator and slip ceiling.
    ``limited``: which wheels the slip ceiling reduced. ``slips``: measured kappa, or None.
    """

    torques: Quad
    achieved: float
    shortfall: float
    uv: float
    allocation: Allocation
    limited: tuple[bool, bool, bool, bool]
    slips: tuple[float | None, ...]


class BrakeChain:
    """Allocation, actuator and slip limiter for one car, at the sample time ``dt``."""

    def __init__(self, car: AllocatorCar, wheel_inertia: float, allocation: AllocationParams,
                 slip: SlipParams, actuator: ActuatorParams, dt: float) -> None:
        self.car = car
        self.params = allocation
        self.allocator = make_allocator(allocation)
        self.actuator = BrakeActuator(actuator, dt)
        self.limiter = SlipLimiter(slip, car.rolling_radius, wheel_inertia, dt)
        self.dt = dt
        #: torques sent in the last sample [N m]: they act on the wheels until the next one
        self.applied: Quad = (0.0, 0.0, 0.0, 0.0)
        self._time_prev: float | None = None     # omega_time of the last sample [s]

    def retune(self, allocation: AllocationParams, slip: SlipParams) -> None:
        """New allocation and slip-limiter parameters at run time (between two samples); the
        actuator state, the wheel-speed history and the applied torques are kept."""
        self.limiter.retune(slip)                 # checks first: refused, nothing has changed
        self.allocator = make_allocator(allocation)
        self.params = allocation

    def reset(self) -> None:
        """Zero torque on every wheel and no history (after a watchdog timeout)."""
        self.actuator.reset()
        self.limiter.reset()
        self.applied = (0.0, 0.0, 0.0, 0.0)
        self._time_prev = None

    def step(self, ur: float, uv: float, steer_angles: Sequence[float], u: float, v: float,
             r: float, omegas: Sequence[float] | None = None, a_x: float = 0.0,
             a_y: float | None = None, omega_time: float | None = None) -> ChainResult:
        """One sample: ``ur`` [N m], ``uv`` [N], front steer angles [rad], body velocities
        u, v [m/s] and yaw rate r [rad/s], wheel speeds [rad/s] (None: unknown) measured at
        ``omega_time`` [s] (None: one sample after the previous ones). The slip limiter's
        wheel-speed differences and the actuator's lag and rate limit use the time between
        the samples' ``omega_time``."""
        car = self.car
        if u < self.params.min_speed:
            alloc = zero_allocation(ur, uv)
            levers = lever_arms(steer_angles, car.geometry)
        else:
            problem = build_problem(car, self.params, ur, steer_angles, r, a_x,
                                    u * r if a_y is None else a_y, None, uv)
            alloc = self.allocator.allocate(problem)
            levers = problem.levers
        r_e = car.rolling_radius
        f = alloc.forces
        lagged = self.actuator.step((f[0] * r_e, f[1] * r_e, f[2] * r_e, f[3] * r_e),
                                    self._interval(omega_time))
        if omegas is None:
            v_wheels = None
        else:
            v_wheels = wheel_longitudinal_speeds(u, v, r, steer_angles, car.geometry)
        t = self.limiter.step(lagged, omegas, v_wheels, self.applied, omega_time)
        t = (t[0], t[1], t[2], t[3])
        limited = (t[0] < lagged[0], t[1] < lagged[1], t[2] < lagged[2], t[3] < lagged[3])
        self.actuator.reset(t)  # the ceiling acts on the wheel pressure itself
        self.applied = t
        achieved = (levers[0] * t[0] + levers[1] * t[1] + levers[2] * t[2]
                    + levers[3] * t[3]) / r_e
        return ChainResult(t, achieved, ur - achieved, uv, alloc, limited,
                           tuple(self.limiter.slips))

    def _interval(self, sample_time: float | None) -> float | None:
        """Time since the previous sample [s] for the actuator; None (the nominal dt) when
        either time is unknown. Within 1 ns of dt it is dt: the stamps are whole nanoseconds,
        so a loop at its nominal rate steps the actuator by exactly dt."""
        prev, self._time_prev = self._time_prev, sample_time
        if sample_time is None or prev is None:
            return None
        interval = sample_time - prev
        return self.dt if abs(interval - self.dt) < 1e-9 else interval
