"""Yaw-rate PI controller with anti-windup: the textbook production-ESC structure (baseline).

No rclpy here. Same reference as the Lyapunov law (:mod:`vsc_controller.reference`, eq. 24,
friction cap as configured); yaw-rate error e = r_d - r and

    Ur = sat(Kp e + Ki integral(e dt)),   |Ur| <= ur_max,      Uv = 0

(van Zanten, SAE 2000-01-1633; Rajamani, "Vehicle Dynamics and Control", 2nd ed., 2012,
sec. 8.5: yaw-rate feedback around a bicycle-model reference with a friction bound).

Gain rationale. On the linear yaw row of eq. 9 (v held), I_z e_dot = -(B22 + Kp) e - Ki
integral(e) + disturbance, a second-order loop with

    omega_n^2 = Ki / I_z,      2 zeta omega_n = (B22 + Kp) / I_z.

Kp sets the yaw-error bandwidth (B22 + Kp)/I_z: the default equals the tuned Lyapunov preset's
D22 = 1e5 N m s/rad (73 rad/s for the sedan's I_z = 1539 kg m^2 at 80 km/h), which the
same delay analysis bounds (:mod:`vsc_controller.tuning`: damping ratio >= 0.5 with one
sample of delay and up to 10 ms of actuator lag). The two controllers then share their
proportional action and differ only in feed-forward plus adaptation versus integral action.
Ki = 10 rad/s x Kp = 1e6 N m/rad puts the integral corner a decade below: omega_n = 25
rad/s, zeta about 1.4 (no overshoot from the integrator), the steady-state error removed
with a time constant of about (B22 + Kp) / Ki ~ 0.11 s.

Integration: backward rectangle, I_k = I_{k-1} + e_k dt_k (no integration when dt <= 0).
Anti-windup by clamping (conditional integration; Astrom and Hagglund, "Advanced PID
Control", 2006, sec. 3.5): an integration step is refused when the output would be beyond
the limit and the step pushes it further out. So the integral never winds up while the brakes
cannot deliver, and the output leaves saturation as soon as the error reverses.

Below ``min_speed`` the output is zero and the integrator is reset (production ESC hands
back to the driver at parking speeds).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Mapping

from vsc_plant.paramspec import ParamSpec, check_all

from vsc_controller.base import (MIN_SPEED_SPEC, Controller, ControllerInput, ControllerOutput,
                                 register)
from vsc_controller.design_model import DesignModel
from vsc_controller.reference import ReferenceParams, desired_yaw_rate

#: Specs of the PI controller's parameters (ROS parameters ``pi.<name>``).
PI_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec('kp', 1e5, 'proportional gain on the yaw-rate error', 'N m s/rad', 0.0, 1e9),
    ParamSpec('ki', 1e6, 'integral gain on the yaw-rate error', 'N m/rad', 0.0, 1e10),
    ParamSpec('ur_max', 4000.0, 'limit of |Ur| used by the anti-windup (about the yaw moment'
              ' one-sided braking can give the sedan on dry road)', 'N m', 0.0, 1e6,
              lo_open=True),
    MIN_SPEED_SPEC,
)


@dataclass(frozen=True, slots=True)
class PIParams:
    """Parameters of :class:`PIController`; meanings and ranges in :data:`PI_SPECS`."""

    kp: float
    ki: float
    ur_max: float
    min_speed: float

    def __post_init__(self) -> None:
        check_all(PI_SPECS, asdict(self), prefix='pi.')

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> 'PIParams':
        """Validate (ranges, no unknown key; missing keys take the spec default) and build."""
        return cls(**check_all(PI_SPECS, values, prefix='pi.'))


class PIController(Controller):
    """Ur = sat(Kp e + Ki int e), e = r_d - r, clamping anti-windup; Uv = 0."""

    kind = 'pi'

    def __init__(self, model: DesignModel, reference: ReferenceParams,
                 params: PIParams | None = None) -> None:
        self.model = model
        self.reference = reference
        self.params = params if params is not None else PIParams.from_mapping({})
        self._wheelbase = model.wheelbase
        self.integral = 0.0          # integral of e [rad]

    def reset(self) -> None:
        self.integral = 0.0

    def retune(self, new: Controller) -> None:
        """New gains and reference; the integral is kept (a bumpless change of Kp only)."""
        assert isinstance(new, PIController)
        self.reference, self.params = new.reference, new.params

    def update(self, inp: ControllerInput, dt: float) -> ControllerOutput:
        p = self.params
        if not inp.is_finite():
            return ControllerOutput.zero()
        r_d, _ = desired_yaw_rate(self.reference, self._wheelbase, inp.u, inp.delta,
                                  inp.delta_dot, inp.u_dot, inp.mu)
        if inp.u < p.min_speed:
            self.integral = 0.0
            return ControllerOutput.zero(v_d=inp.v, r_d=r_d)
        e = r_d - inp.r
        if dt > 0.0:
            candidate = self.integral + e * dt
            unsat = p.kp * e + p.ki * candidate
            # clamping: refuse a step that pushes a saturated output further out
            if not (abs(unsat) > p.ur_max and (candidate - self.integral) * unsat > 0.0):
                self.integral = candidate
        ur = p.kp * e + p.ki * self.integral
        lim = p.ur_max
        ur = lim if ur > lim else -lim if ur < -lim else ur
        return ControllerOutput(0.0, ur, inp.v, r_d, 0.0, 0.0, None, True)


def make_pi(model: DesignModel, reference: ReferenceParams, preset: str = 'tuned',
            **params: Any) -> PIController:
    """Registry factory (the PI gains do not depend on the preset; the reference does)."""
    return PIController(model, reference, PIParams.from_mapping(params))


register('pi', make_pi)
