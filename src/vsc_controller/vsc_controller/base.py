"""The controller interface, its input and output, the registry, and the passive controller.

No rclpy here. A controller maps one measured state to a yaw moment demand (and, for the
paper's law, a lateral force demand that no actuator of this stack realises):

    out = controller.update(inp, dt)      # inp: ControllerInput, dt: s since the last update
    controller.reset()                    # back to the initial state (estimates, integrators)

``dt <= 0`` means "no time has passed / first sample": controllers must not integrate then.
Controllers must never raise on a non-finite input: they return :meth:`ControllerOutput.zero`
(holding their estimates) and restart their integrations at the next good sample.

Adding your own controller::

    from vsc_controller.base import Controller, register
    class Mine(Controller): ...
    register('mine', lambda model, reference, preset, **params: Mine(model, reference, **params))

then ``make_controller('mine', model, ...)`` (and ``controller.type:=mine`` for a node run in
the same process after the registration) builds it. Built-in kinds: ``none`` (passive, this
module), ``pi`` (:mod:`vsc_controller.pi`) and ``lyapunov`` (:mod:`vsc_controller.lyapunov`).
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Mapping, Protocol

from vsc_plant.paramspec import ParameterError, ParamSpec

from vsc_controller.design_model import DesignModel
from vsc_controller.reference import ReferenceParams, desired_yaw_rate

#: Shared spec: below this speed a controller outputs zero and freezes its integrations
#: (production ESC backs off at low speed, where yaw-rate models and brake yaw authority fade).
MIN_SPEED_SPEC = ParamSpec('min_speed', 5.0, 'speed below which the controller outputs zero and'
                           ' freezes adaptation / integration', 'm/s', 0.1, 100.0)


@dataclass(frozen=True, slots=True)
class ControllerInput:
    """One measured state (SI, REP-103 body axes at the CoM).

    t: time [s]; u, v: longitudinal and lateral velocity [m/s]; r: yaw rate [rad/s];
    delta: road-wheel steer angle [rad] and delta_dot its rate [rad/s]; u_dot = a_x + v r and
    v_dot = a_y - u r [m/s^2] from the IMU's accelerations; mu: tyre-road friction estimate or
    parameter [-].
    """

    t: float
    u: float
    v: float
    r: float
    delta: float
    delta_dot: float
    u_dot: float
    v_dot: float
    mu: float

    def is_finite(self) -> bool:
        """True when every field is finite (one sum: NaN and inf propagate through it)."""
        return math.isfinite(self.t + self.u + self.v + self.r + self.delta + self.delta_dot
                             + self.u_dot + self.v_dot + self.mu)


@dataclass(frozen=True, slots=True)
class ControllerOutput:
    """One demand. Uv [N] (lateral force: informational, see :mod:`vsc_controller.lyapunov`)
    and Ur [N m] (yaw moment, the allocator realises it by braking); the reference v_d [m/s]
    and r_d [rad/s]; the stiffness estimates Cf_hat, Cr_hat [N/rad] (0 for controllers that
    do not estimate); V the Lyapunov value [J] or None; ``active`` False when the controller
    backed off (low speed, bad input)."""

    Uv: float
    Ur: float
    v_d: float
    r_d: float
    Cf_hat: float = 0.0
    Cr_hat: float = 0.0
    V: float | None = None
    active: bool = True

    @staticmethod
    def zero(cf_hat: float = 0.0, cr_hat: float = 0.0, v_d: float = 0.0,
             r_d: float = 0.0, V: float | None = None) -> 'ControllerOutput':
        """A zero demand that keeps the estimates and the reference (inactive)."""
        return ControllerOutput(0.0, 0.0, v_d, r_d, cf_hat, cr_hat, V, False)


class Controller(ABC):
    """What the node calls. Implementations keep plain floats (1 kHz, no numpy per update)."""

    #: registry name of the kind
    kind: str = ''

    @abstractmethod
    def update(self, inp: ControllerInput, dt: float) -> ControllerOutput:
        """One control step; ``dt`` [s] since the previous update (<= 0: do not integrate)."""

    @abstractmethod
    def reset(self) -> None:
        """Return to the initial state (estimates, integrators, memories).

        The node calls it at a new run (a plant started again, a bag played again), so that
        the run is answered as by a controller just built."""

    @property
    def retunable(self) -> bool:
        """Whether the kind implements :meth:`retune` (else the node refuses run-time changes)."""
        return type(self).retune is not Controller.retune

    def retune(self, new: 'Controller') -> None:
        """Take the parameters of ``new`` and keep this controller's state.

        ``new`` is a controller of the same kind, built by :func:`make_controller` from the
        changed values (so already validated); estimates and integrators stay as they are.
        Called by the node between two updates. A kind that takes run-time changes overrides
        it.
        """
        raise NotImplementedError(f'controller {self.kind!r} does not take run-time changes')


class ControllerFactory(Protocol):
    def __call__(self, model: DesignModel, reference: ReferenceParams, preset: str,
                 **params: Any) -> Controller: ...


_REGISTRY: dict[str, ControllerFactory] = {}


def register(name: str, factory: ControllerFactory, *, replace: bool = False) -> None:
    """Make ``make_controller(name, ...)`` build ``factory(model, reference, preset, **params)``."""
    if not name or not name.replace('_', '').isalnum():
        raise ValueError(f'controller name {name!r}: use letters, digits and underscores')
    if name in _REGISTRY and not replace:
        raise ValueError(f'controller {name!r} is already registered (pass replace=True)')
    _REGISTRY[name] = factory


def _ensure_builtins() -> None:
    # Imported here, not at module level: pi and lyapunov import this module.
    from vsc_controller import lyapunov, pi  # noqa: F401  (they register themselves)


def registered() -> tuple[str, ...]:
    """Names accepted by :func:`make_controller` (built-ins first)."""
    _ensure_builtins()
    return tuple(_REGISTRY)


def make_controller(kind: str, model: DesignModel, *, preset: str = 'tuned',
                    reference: ReferenceParams | Mapping[str, Any] | None = None,
                    **params: Any) -> Controller:
    """Build a registered controller.

    ``preset`` (``paper`` or ``tuned``) selects the defaults of the reference and of the
    controller's own parameters; ``reference`` (a :class:`ReferenceParams`, or a mapping of
    values overriding the preset's) and ``params`` (the controller's parameters by name)
    override them. Refused values raise :class:`ParameterError` naming the parameter.
    """
    _ensure_builtins()
    if kind not in _REGISTRY:
        raise ParameterError(f"parameter 'controller.type': {kind!r} is not one of "
                             f"{', '.join(_REGISTRY)}")
    if not isinstance(reference, ReferenceParams):
        reference = ReferenceParams.preset(preset, **dict(reference or {}))
    return _REGISTRY[kind](model, reference, preset, **params)


class PassiveController(Controller):
    """``none``: no control (Uv = Ur = 0), but the reference is still computed and reported."""

    kind = 'none'

    def __init__(self, model: DesignModel, reference: ReferenceParams) -> None:
        self.model = model
        self.reference = reference
        self._wheelbase = model.wheelbase

    def update(self, inp: ControllerInput, dt: float) -> ControllerOutput:
        if not inp.is_finite():
            return ControllerOutput.zero()
        r_d, _ = desired_yaw_rate(self.reference, self._wheelbase, inp.u, inp.delta,
                                  inp.delta_dot, inp.u_dot, inp.mu)
        return ControllerOutput(0.0, 0.0, inp.v, r_d, 0.0, 0.0, None, False)

    def reset(self) -> None:
        pass

    def retune(self, new: Controller) -> None:
        assert isinstance(new, PassiveController)
        self.reference = new.reference


def _make_passive(model: DesignModel, reference: ReferenceParams, preset: str,
                  **params: Any) -> Controller:
    if params:
        raise ParameterError(f'unknown parameter(s) {", ".join(sorted(params))} for controller'
                             " 'none'")
    return PassiveController(model, reference)


register('none', _make_passive)
