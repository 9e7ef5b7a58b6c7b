"""Driver inputs as pure functions of time: steering-wheel manoeuvres and the speed keeper.

Angles here are STEERING-WHEEL angles [rad] (positive steers left); the plant divides by the
steering ratio to get the road-wheel angle delta. Manoeuvres:

``step``
    A ramp from 0 to ``amplitude`` starting at ``start_time`` and lasting ``rise_time``
    (0 gives the paper's ideal step; ISO 7401 step-steer tests use rise times of about
    0.1-0.2 s, hence the default 0.1 s of the scenario files).
``sine_with_dwell``
    FMVSS 126 (49 CFR 571.126) S7.9.1: a sine of frequency ``frequency`` (0.7 Hz) whose
    second peak is held for ``dwell`` (0.5 s) before the last quarter period returns to zero.
    The first half period steers in the direction of ``amplitude``'s sign.
``slow_increase``
    FMVSS 126 S7.6 slowly increasing steer: ``rate`` (13.5 deg/s) from ``start_time``
    until ``amplitude`` is reached (the sign of ``amplitude`` gives the direction).
``constant``
    ``amplitude`` from ``start_time`` on.
``none``
    Straight ahead.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from vsc_plant.paramspec import ParamSpec, check_all

MANEUVERS = ('none', 'step', 'sine_with_dwell', 'slow_increase', 'constant')
SPEED_MODES = ('hold', 'coast')

_DEG = math.pi / 180.0
_P = ParamSpec
STEER_SPECS: tuple[ParamSpec, ...] = (
    _P('maneuver', 'step', 'steering manoeuvre', choices=MANEUVERS),
    _P('amplitude_deg', 80.0, 'steering-wheel amplitude (negative steers right)', 'deg', -720.0, 720.0),
    _P('start_time', 1.0, 'time the manoeuvre begins', 's', 0.0, 1e6),
    _P('rise_time', 0.1, 'ramp time of the step manoeuvre (0 = ideal step)', 's', 0.0, 5.0),
    _P('frequency', 0.7, 'sine-with-dwell frequency (FMVSS 126 S7.9.1: 0.7 Hz)', 'Hz', 0.05, 10.0),
    _P('dwell', 0.5, 'sine-with-dwell hold at the second peak (FMVSS 126: 500 ms)', 's', 0.0, 10.0),
    _P('rate_deg_s', 13.5, 'slowly increasing steer rate (FMVSS 126 S7.6: 13.5 deg/s)', 'deg/s', 0.1, 1000.0),
)

SPEED_SPECS: tuple[ParamSpec, ...] = (
    _P('mode', 'hold', 'hold: a drive-torque PI keeps the target speed; coast: the same until the '
       'manoeuvre begins, then no drive torque (FMVSS 126 releases the throttle)', choices=SPEED_MODES),
    _P('target_kmh', 80.0, 'initial and target speed', 'km/h', 0.0, 300.0),
    _P('time_constant', 0.5, 'closed-loop time constant of the speed keeper', 's', 0.01, 100.0),
    _P('drive_split_front', 0.5, 'share of the drive torque on the front axle (the paper assumes '
       'constant speed and names no driveline; 0.5 disturbs the yaw dynamics least)', '', 0.0, 1.0),
    _P('max_power_kw', 90.0, 'drive power available at the wheels (the keeper\'s torque is cut to '
       'it at the driveline speed)', 'kW', 1.0, 1000.0),
    _P('max_torque', 2200.0, 'total drive torque available at the wheels (first gear)', 'N m',
       1.0, 20000.0),
)


@dataclass(frozen=True)
class SteerInput:
    """A steering-wheel manoeuvre; see the module docstring. Angles in rad, times in s."""

    maneuver: str = 'step'
    amplitude: float = 80.0 * _DEG
    start_time: float = 1.0
    rise_time: float = 0.1
    frequency: float = 0.7
    dwell: float = 0.5
    rate: float = 13.5 * _DEG

    @classmethod
    def from_params(cls, values: dict) -> 'SteerInput':
        v = check_all(STEER_SPECS, values, prefix='steer.')
        return cls(maneuver=v['maneuver'], amplitude=v['amplitude_deg'] * _DEG,
                   start_time=v['start_time'], rise_time=v['rise_time'],
                   frequency=v['frequency'], dwell=v['dwell'], rate=v['rate_deg_s'] * _DEG)

    @property
    def end_time(self) -> float:
        """When the steering input stops changing (the FMVSS 'completion of steer')."""
        t0, a = self.start_time, self.amplitude
        if self.maneuver == 'step':
            return t0 + self.rise_time
        if self.maneuver == 'sine_with_dwell':
            return t0 + 1.0 / self.frequency + self.dwell
        if self.maneuver == 'slow_increase':
            return t0 + abs(a) / self.rate
        return t0

    def angle(self, t: float) -> float:
        """Steering-wheel angle at time t [rad]."""
        tau = t - self.start_time
        m = self.maneuver
        if m == 'none' or tau < 0.0:
            return 0.0
        a = self.amplitude
        if m == 'constant':
            return a
        if m == 'step':
            if tau >= self.rise_time:
                return a
            return a * tau / self.rise_time
        if m == 'slow_increase':
            return math.copysign(min(self.rate * tau, abs(a)), a)
        # sine with dwell: 3/4 period to the second peak, dwell, then the last quarter period
        w = 2.0 * math.pi * self.frequency
        t_peak = 0.75 / self.frequency
        if tau < t_peak:
            return a * math.sin(w * tau)
        if tau < t_peak + self.dwell:
            return -a
        tau2 = tau - self.dwell
        if tau2 < 1.0 / self.frequency:
            return a * math.sin(w * tau2)
        return 0.0

    def rate_at(self, t: float) -> float:
        """Steering-wheel angular velocity at time t [rad/s] (analytic, for the joint state)."""
        tau = t - self.start_time
        m = self.maneuver
        if m in ('none', 'constant') or tau < 0.0:
            return 0.0
        a = self.amplitude
        if m == 'step':
            return a / self.rise_time if 0.0 < self.rise_time and tau < self.rise_time else 0.0
        if m == 'slow_increase':
            return math.copysign(self.rate, a) if self.rate * tau < abs(a) else 0.0
        w = 2.0 * math.pi * self.frequency
        t_peak = 0.75 / self.frequency
        if tau < t_peak:
            return a * w * math.cos(w * tau)
        if tau < t_peak + self.dwell:
            return 0.0
        tau2 = tau - self.dwell
        if tau2 < 1.0 / self.frequency:
            return a * w * math.cos(w * tau2)
        return 0.0


@dataclass
class SpeedKeeper:
    """Drive torque that holds a target speed: a PI on u with a force-level gain, and an engine.

    F = m (e / T + e_int / (4 T^2)) with e = u_target - u gives a critically damped speed loop
    of time constant about T on a point mass. The total drive torque F r_e (never negative:
    the keeper does not brake) is limited by what an engine can give: ``max_torque`` in total
    and ``max_power`` at the driveline speed. It is split front/rear by ``split_front`` and
    equally left and right (open differentials without their dynamics), so the driveline
    speed is omega_in = s (w_fl + w_fr)/2 + (1 - s)(w_rl + w_rr)/2 and the power the wheels
    take, sum T_i w_i, equals T_total omega_in: the power limit is exact at the wheels.
    While the torque is limited the integral does not grow (conditional-integration
    anti-windup). Without the limits a keeper fighting the brakes (or a car spinning, whose u
    drops) asked for tens of kN m and spun free wheels up to 1,500 rad/s. In ``coast`` mode
    the torque is zero once the manoeuvre has begun. The integral state is advanced once per
    plant step.
    """

    mode: str
    target: float          # m/s
    mass: float
    rolling_radius: float
    time_constant: float = 0.5
    split_front: float = 0.5
    coast_from: float = math.inf
    max_power: float = 90e3       # W
    max_torque: float = 2200.0    # N m
    integral: float = 0.0

    def torque_limit(self, wheel_spin: tuple[float, float, float, float]) -> float:
        """Total drive torque the engine can give at these wheel spins [N m]."""
        s = self.split_front
        omega_in = (s * 0.5 * (wheel_spin[0] + wheel_spin[1])
                    + (1.0 - s) * 0.5 * (wheel_spin[2] + wheel_spin[3]))
        if omega_in * self.max_torque > self.max_power:
            return self.max_power / omega_in
        return self.max_torque

    def torques(self, t: float, u: float, dt: float,
                wheel_spin: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
        """Per-wheel drive torques (FL, FR, RL, RR) [N m] for this step; advances the PI.

        ``wheel_spin``: the four wheel spin rates [rad/s], for the engine's power limit.
        """
        if self.mode == 'coast' and t >= self.coast_from:
            return (0.0, 0.0, 0.0, 0.0)
        T = self.time_constant
        e = self.target - u
        # The integral never goes negative: it may not ask for braking (anti-windup).
        integral = max(0.0, self.integral + e * dt)
        total = max(0.0, self.mass * (e / T + integral / (4.0 * T * T))) * self.rolling_radius
        limit = self.torque_limit(wheel_spin)
        if total > limit:
            total = limit
            if e > 0.0:
                integral = self.integral     # held while the engine cannot give more
        self.integral = integral
        front = 0.5 * total * self.split_front
        rear = 0.5 * total * (1.0 - self.split_front)
        return (front, front, rear, rear)
