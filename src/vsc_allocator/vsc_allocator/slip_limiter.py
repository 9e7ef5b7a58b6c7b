"""Wheel-slip protection: an ABS-like torque ceiling on each wheel (pure core, no rclpy).

Why. The allocator plans brake forces up to mu Fz, but the torque a tyre can hold is only
known at the wheel. The wheel spins by the paper's eq. 5,

    I_p omega_dot = -T_brake - Fx r_e          (Fx < 0 when braking),

and a brake torque above the tyre's peak torque -Fx,max r_e decelerates the wheel past the
force peak until it locks, within tenths of a second. A locked tyre makes little lateral
force and no controlled yaw moment, so production ESC brakes through its ABS (van Zanten,
"Bosch ESP systems: 5 years of experience", SAE 2000-01-1633; the paper: "through the
application of braking (ABS)").

Slip. ``kappa = (omega r_e - v_x,wheel) / max(|v_x,wheel|, v_min)``: ARCHITECTURE.md's slip
with a floor v_min on the reference speed so that it stays finite while stopping (1 m/s by
default: the limiter's own choice, not the plant's 3 m/s ``min_slip_speed``; between the two
the plant's slip is the smaller, v_x,wheel / 3 of the one aimed at, so the wheel is braked
less than planned, the safe side; the allocator plans nothing below u = 3 m/s);
``v_x,wheel`` is the wheel centre's speed along the wheel
(:func:`vsc_allocator.geometry.wheel_longitudinal_speeds`). Braking makes kappa < 0. The
target slip kappa* > 0 defines the slowest wheel speed allowed,
``omega* = (v_x,wheel - kappa* max(|v_x,wheel|, v_min)) / r_e`` (not below 0).

Law. A ceiling on each wheel's torque, obtained by inverting the wheel equation (an
input-output linearisation of the wheel, as in continuous wheel-slip control: Johansen,
Petersen, Kalkkuhl & Luedemann, "Gain-scheduled wheel slip control in automotive brake
systems", IEEE Trans. Control Syst. Technol. 11(6), 2003; Savaresi & Tanelli, *Active
Braking Control Systems Design for Vehicles*, Springer 2010):

    c_n = max(0,  T_tyre_n + I_p (omega_n - omega*_n) / tau_s),
    T_tyre_n = T_{n-1} + I_p (omega_n - omega_{n-1}) / dt,
    T_out_n = min(T_cmd_n, c_n).

``T_tyre`` is the torque the road gives back (-Fx r_e), estimated from eq. 5 over the last
sample with the torque T_{n-1} that acted in it (a disturbance observer: any other torque
on the wheel, such as a drive torque, is included). With ``T = c`` and an exact estimate
the wheel obeys ``I_p omega_dot = -I_p (omega - omega*) / tau_s``: the wheel speed
approaches omega* from above with the time constant tau_s and does not pass it. With
``T_cmd < c`` the command is untouched; the limiter only ever reduces a torque. When the
slip is beyond the target (omega < omega*, e.g. a locked wheel) the ceiling falls below
the tyre torque and the wheel spins back up.

Sampled-data behaviour. Take a linear tyre, tyre torque ``k (omega_0 - omega)`` with
``k = C r_e^2 / v`` (C the slip stiffness, as in the paper's eq. 6), and a wheel that
responds exactly, within the sample, to the torque held over it. Then ``T_tyre`` is the tyre
torque averaged over the last sample, and the closed loop (states omega_n, omega_{n-1},
T_{n-1}) has its eigenvalues inside the unit circle for every ``beta = k dt / I_p``: checked
numerically for beta from 1e-3 to 1e3 and dt/tau_s up to 1.5 (hence ``tau_s >= dt`` is
required). When the wheel is much faster than the sample (beta >> 1, i.e. low speed;
beta = 4.4 at 1 m/s for the sedan's front tyre at 1 kHz), the estimate is essentially the
previous torque and the law acts as an integrator of gain dt/(tau_s beta): the slip still
converges, in about tau_s beta instead of tau_s. A real wheel-speed signal is noisy; the
backward difference would then need a filter (not needed with the simulated plant, whose
wheel speeds are exact).

Where the wheel speeds are unknown (not yet received) the limiter passes the command
through; given measurement times it divides by the actual interval between wheel-speed
samples (:meth:`SlipLimiter.step`). The brake pressure build-up lag
(:mod:`vsc_allocator.actuator`) acts before this ceiling: the ABS outlet valves release
pressure much faster than the ESC pump builds it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from vsc_plant.paramspec import ParameterError, ParamSpec, check_all

_P = ParamSpec
#: Parameters of the slip limiter (the node declares them as ``slip.<name>``).
SLIP_SPECS: tuple[ParamSpec, ...] = (
    _P('enabled', True, 'ABS-like slip limiter on each wheel'),
    _P('target', 0.1, 'largest braking slip |kappa| allowed (choose below the tyre force '
       'peak)', '', 0.01, 0.5),
    _P('time_constant', 0.01, 'time constant tau_s of the wheel speed approaching the '
       'target slip', 's', 0.0, 1.0, lo_open=True),
    _P('min_speed', 1.0, 'floor v_min on the reference speed of the slip', 'm/s', 0.1, 20.0),
)


@dataclass(frozen=True)
class SlipParams:
    """Validated slip-limiter parameters; meanings and ranges in :data:`SLIP_SPECS`."""

    enabled: bool = True
    target: float = 0.1
    time_constant: float = 0.01
    min_speed: float = 1.0

    def __post_init__(self) -> None:
        check_all(SLIP_SPECS, self.__dict__, prefix='slip.')

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> 'SlipParams':
        return cls(**check_all(SLIP_SPECS, values, prefix='slip.'))


def longitudinal_slip(omega: float, rolling_radius: float, v_wheel: float,
                      v_min: float) -> float:
    """``kappa = (omega r_e - v_x,wheel) / max(|v_x,wheel|, v_min)`` (< 0 when braking)."""
    return (omega * rolling_radius - v_wheel) / max(abs(v_wheel), v_min)


class SlipLimiter:
    """The torque ceiling of the module docstring, on ``n`` wheels (default four).

    ``step(commanded, omegas, v_wheels, applied)`` returns the limited torques [N m].
    ``omegas`` [rad/s] and ``v_wheels`` [m/s] may be None (unknown: pass through).
    ``applied`` is the torque that acted on each wheel over the last sample (the previous
    output of the brake chain), which the tyre-torque estimate pairs with the wheel's speed
    change over that sample. ``slips`` and ``ceiling`` hold the last values, for diagnostics.
    """

    def __init__(self, params: SlipParams, rolling_radius: float, wheel_inertia: float,
                 dt: float, n: int = 4) -> None:
        self.check(params, dt)
        self.params = params
        self.dt = dt
        self.n = n
        self.rolling_radius = rolling_radius
        self._inertia = wheel_inertia
        self._i_dt = wheel_inertia / dt
        self._i_tau = wheel_inertia / params.time_constant
        self.reset()

    @staticmethod
    def check(params: SlipParams, dt: float) -> None:
        """Raise :class:`ParameterError` unless ``params`` suit the sample time ``dt``."""
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ParameterError(f"parameter 'control_period': {dt!r} s must be positive")
        if params.time_constant < dt:
            raise ParameterError(
                f"parameter 'slip.time_constant': {params.time_constant} s is shorter than the "
                f'sample time {dt} s (the sampled law needs tau_s >= dt)')

    def retune(self, params: SlipParams) -> None:
        """New parameters at run time (checked as in the constructor); the history is kept."""
        self.check(params, self.dt)
        self.params = params
        self._i_tau = self._inertia / params.time_constant

    def reset(self) -> None:
        """Forget the wheel-speed history (the next sample assumes a steady wheel)."""
        self._omega_prev: list[float | None] = [None] * self.n
        self._time_prev: float | None = None
        self.slips: list[float | None] = [None] * self.n
        self.ceiling: list[float | None] = [None] * self.n

    def limited(self, commanded: Sequence[float]) -> tuple[bool, ...]:
        """Which of ``commanded`` the last ceilings reduced."""
        return tuple(c is not None and t > c for t, c in zip(commanded, self.ceiling))

    def step(self, commanded: Sequence[float], omegas: Sequence[float] | None,
             v_wheels: Sequence[float] | None, applied: Sequence[float],
             sample_time: float | None = None) -> tuple[float, ...]:
        """Limit ``commanded``; ``sample_time`` [s] is when ``omegas`` were measured.

        With ``sample_time`` the wheel-speed difference is divided by the actual interval
        between the measurements: the same measurement again (interval 0) keeps the last
        ceilings (no new information), and a gap longer than 10 dt restarts the estimate
        as for a steady wheel. Without it, measurements are taken to be dt apart.
        """
        if omegas is None or v_wheels is None:
            self.reset()
            return tuple(commanded)
        if not self.params.enabled:
            return tuple(commanded)
        i_dt: float | None = self._i_dt
        if sample_time is not None:
            prev_time = self._time_prev
            self._time_prev = sample_time
            if prev_time is not None:
                interval = sample_time - prev_time
                if interval == 0.0 and all(c is not None for c in self.ceiling):
                    return tuple(t if t <= c else c for t, c in zip(commanded, self.ceiling))
                if interval <= 0.0 or interval > 10.0 * self.dt:
                    i_dt = None
                else:
                    i_dt = self._i_dt * self.dt / interval
        r_e = self.rolling_radius
        v_min = self.params.min_speed
        target = self.params.target
        out = []
        for i in range(self.n):
            omega = omegas[i]
            v = v_wheels[i]
            ref = v if v > v_min else (-v if -v > v_min else v_min)
            self.slips[i] = (omega * r_e - v) / ref
            omega_star = (v - target * ref) / r_e
            if omega_star < 0.0:
                omega_star = 0.0
            prev = self._omega_prev[i]
            self._omega_prev[i] = omega
            tyre = applied[i]
            if prev is not None and i_dt is not None:
                tyre += i_dt * (omega - prev)
            c = tyre + self._i_tau * (omega - omega_star)
            c = c if c > 0.0 else 0.0
            self.ceiling[i] = c
            t = commanded[i]
            out.append(t if t <= c else c)
        return tuple(out)
