"""A closed-loop simulation of the 2-DOF car under a controller (tests, tuning; no rclpy).

The plant is the single-track car of :func:`vsc_controller.design_model.bicycle_derivative`
at constant speed u, with either linear axle tyres (then it IS the design model of eq. 9,
the setting of the paper's proof) or saturating ones,

    Fy = F_max tanh(C alpha / F_max),     F_max = mu x (static axle load),

which have the linear stiffness C at small slip and the friction limit at large slip (a
stand-in for the Magic Formula of the 8-DOF plant, without its peak). The plant is
integrated with classical RK4 (``substeps`` per control period, steer evaluated at every
stage); the controller runs every ``dt`` on sampled measurements and its moment is held
(zero-order hold) for one period, after ``delay_steps`` periods of transport delay (0: the
stack's lockstep loop, and its real-time loop when the answer comes before the next tick; 1:
a late answer, or a production ECU), optionally through a first-order actuator lag ``tau``
(the moment applied over a period is the lag's mean over it) and a limit ``ur_limit``.

Measurements given to the controller are exact unless asked otherwise: v_dot is the plant's
at the sample, with the input of the period that ends there (what a_y - u r gives), plus an
optional offset; u_dot = 0; delta_dot is the analytic steer rate.

Only Ur is applied unless ``apply_uv`` is set (see the v_d = v trap in
:mod:`vsc_controller.lyapunov`: applying Uv makes the lateral equation an algebraic loop).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, NamedTuple, Sequence

import numpy as np

from vsc_plant.vehicle import G

from vsc_controller.base import Controller, ControllerInput
from vsc_controller.design_model import DesignModel, bicycle_derivative, slip_angles


@dataclass(frozen=True)
class Steer:
    """A road-wheel steer angle delta(t) [rad] with its exact rate delta_dot(t) [rad/s]."""

    angle: Callable[[float], float]
    rate: Callable[[float], float]


def ramp_step(amplitude: float, t0: float = 0.1, ramp: float = 0.1) -> Steer:
    """A step steer of ``amplitude`` [rad] reached with a constant rate over ``ramp`` [s]."""
    slope = amplitude / ramp

    def angle(t: float) -> float:
        return 0.0 if t <= t0 else amplitude if t >= t0 + ramp else slope * (t - t0)

    def rate(t: float) -> float:
        return slope if t0 < t < t0 + ramp else 0.0

    return Steer(angle, rate)


def sum_of_sines(amplitudes: Sequence[float], freqs_hz: Sequence[float],
                 phases: Sequence[float] | None = None) -> Steer:
    """delta(t) = sum A_i sin(2 pi f_i t + phi_i): a persistently exciting steer."""
    phases = phases if phases is not None else [0.0] * len(amplitudes)
    terms = [(a, 2.0 * math.pi * f, ph) for a, f, ph in zip(amplitudes, freqs_hz, phases)]

    def angle(t: float) -> float:
        return sum(a * math.sin(w * t + ph) for a, w, ph in terms)

    def rate(t: float) -> float:
        return sum(a * w * math.cos(w * t + ph) for a, w, ph in terms)

    return Steer(angle, rate)


def constant(value: float) -> Steer:
    """A constant steer angle [rad]."""
    return Steer(lambda t: value, lambda t: 0.0)


def sine_with_dwell(amplitude: float, freq_hz: float = 0.7, dwell: float = 0.5,
                    t0: float = 0.5) -> Steer:
    """The FMVSS 126 sine with dwell: 3/4 of a sine, a dwell of ``dwell`` s at the second
    peak (-amplitude), then the last quarter; ``amplitude`` in road-wheel rad."""
    w = 2.0 * math.pi * freq_hz
    t1 = 0.75 / freq_hz                 # start of the dwell (relative to t0)
    t2 = t1 + dwell                     # end of the dwell
    t3 = 1.0 / freq_hz + dwell          # end of the manoeuvre

    def angle(t: float) -> float:
        s = t - t0
        if s <= 0.0 or s >= t3:
            return 0.0
        if s < t1:
            return amplitude * math.sin(w * s)
        if s < t2:
            return -amplitude
        return amplitude * math.sin(w * (s - dwell))

    def rate(t: float) -> float:
        s = t - t0
        if s <= 0.0 or s >= t3 or t1 <= s < t2:
            return 0.0
        return amplitude * w * math.cos(w * (s if s < t1 else s - dwell))

    return Steer(angle, rate)


@dataclass(frozen=True)
class Plant2DOF:
    """The simulated car: design model, true axle stiffnesses, speed, tyre kind, friction."""

    model: DesignModel
    cf: float
    cr: float
    u: float
    tyre: str = 'linear'        # 'linear' or 'tanh'
    mu: float = 1.0

    def forces(self, v: float, r: float, delta: float) -> tuple[float, float]:
        alpha_f, alpha_r = slip_angles(self.model, self.u, v, r, delta)
        if self.tyre == 'linear':
            return self.cf * alpha_f, self.cr * alpha_r
        m, L = self.model.mass, self.model.wheelbase
        f_max = self.mu * m * G * self.model.b / L
        r_max = self.mu * m * G * self.model.a / L
        return (f_max * math.tanh(self.cf * alpha_f / f_max),
                r_max * math.tanh(self.cr * alpha_r / r_max))

    def derivative(self, v: float, r: float, delta: float, uv: float,
                   ur: float) -> tuple[float, float]:
        fy_f, fy_r = self.forces(v, r, delta)
        return bicycle_derivative(self.model, self.u, r, fy_f, fy_r, uv, ur)


class Run(NamedTuple):
    """Samples at the control instants t_k (arrays of equal length)."""

    t: np.ndarray
    v: np.ndarray
    r: np.ndarray
    delta: np.ndarray
    r_d: np.ndarray
    v_d: np.ndarray
    ur_cmd: np.ndarray      # the controller's Ur at t_k
    ur: np.ndarray          # the moment acting on the plant over [t_k, t_k+1)
    uv_cmd: np.ndarray
    cf_hat: np.ndarray
    cr_hat: np.ndarray
    V: np.ndarray           # the controller's reported V (nan if None)


def simulate(controller: Controller, plant: Plant2DOF, steer: Steer, duration: float,
             dt: float = 1e-3, substeps: int = 1, delay_steps: int = 0, tau: float = 0.0,
             ur_limit: float = math.inf, apply_uv: bool = False, v0: float = 0.0,
             r0: float = 0.0, mu: float | None = None, v_dot_bias: float = 0.0) -> Run:
    """Run the closed loop for ``duration`` [s]; see the module docstring.

    ``v_dot_bias`` [m/s^2] is added to the measured v_dot (an accelerometer offset).
    """
    n = int(round(duration / dt)) + 1
    h = dt / substeps
    mu_c = plant.mu if mu is None else mu
    rec = np.full((11, n), np.nan)
    vs = np.full(n, np.nan)
    queue = [(0.0, 0.0)] * delay_steps           # (uv, ur) commands in transit
    ur_act = 0.0                                  # actuator state (lagged moment)
    v, r = v0, r0
    lag = math.exp(-dt / tau) if tau > 0.0 else 0.0
    mean = tau / dt * (1.0 - lag) if tau > 0.0 else 0.0  # the lag's mean over a period
    u = plant.u
    uv_app, ur_app = 0.0, 0.0
    for k in range(n):
        t = k * dt
        delta = steer.angle(t)
        v_dot = plant.derivative(v, r, delta, uv_app, ur_app)[0] + v_dot_bias
        out = controller.update(ControllerInput(t, u, v, r, delta, steer.rate(t), 0.0, v_dot,
                                                mu_c), dt if k else 0.0)
        queue.append((out.Uv if apply_uv else 0.0, out.Ur))
        uv_cmd, ur_cmd = queue.pop(0)
        ur_cmd = max(-ur_limit, min(ur_limit, ur_cmd))
        # the lag's output under the held command: its mean over the period is applied (the
        # moment's integral over the period exact), its end value carried to the next one
        uv_app, ur_app = uv_cmd, ur_cmd + mean * (ur_act - ur_cmd)
        ur_act = lag * ur_act + (1.0 - lag) * ur_cmd
        rec[:, k] = (t, v, r, delta, out.r_d, out.v_d, out.Ur, ur_app, out.Uv,
                     out.Cf_hat, out.Cr_hat)
        vs[k] = np.nan if out.V is None else out.V
        if k == n - 1:
            break
        for j in range(substeps):                         # RK4, inputs held
            ts = t + j * h
            d0, d1, d2 = steer.angle(ts), steer.angle(ts + 0.5 * h), steer.angle(ts + h)
            k1 = plant.derivative(v, r, d0, uv_app, ur_app)
            k2 = plant.derivative(v + 0.5 * h * k1[0], r + 0.5 * h * k1[1], d1, uv_app, ur_app)
            k3 = plant.derivative(v + 0.5 * h * k2[0], r + 0.5 * h * k2[1], d1, uv_app, ur_app)
            k4 = plant.derivative(v + h * k3[0], r + h * k3[1], d2, uv_app, ur_app)
            v += h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
            r += h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
    return Run(*rec[:3], rec[3], rec[4], rec[5], rec[6], rec[7], rec[8], rec[9], rec[10], vs)
