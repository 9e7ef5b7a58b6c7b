"""The plant as a time-stepping simulation: model + driver + held inputs (no rclpy here).

:class:`PlantSim` is what the ``plant`` node wraps and what tests and benchmarks drive
directly. It integrates the 8-DOF model with fixed-step RK4 (``dt``), holds the brake torques
between updates (zero-order hold, as a brake controller's output is held between samples),
computes the driver's steering and drive torques from time, and keeps the body accelerations
of the last step for the next step's load transfer (see :mod:`vsc_plant.model`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from vsc_plant.driver import SPEED_SPECS, STEER_SPECS, SpeedKeeper, SteerInput
from vsc_plant.model import (LONGITUDINAL_MODELS, OMEGA, TYRE_MODELS, R, U, V, ModelOptions,
                             Outputs, VehicleModel)
from vsc_plant.paramspec import ParameterError, ParamSpec, check_all
from vsc_plant.vehicle import VehicleParams

_P = ParamSpec
BACKENDS = ('python', 'numba')
#: Classical RK4 is stable for y' = -lambda y (lambda > 0) while lambda dt <= 2.785 (its
#: stability polynomial 1 + z + z^2/2 + z^3/6 + z^4/24 has modulus 1 at z = -2.7853).
RK4_REAL_LIMIT = 2.785
#: Simulation parameters (the node's top-level parameters).
SIM_SPECS: tuple[ParamSpec, ...] = (
    _P('dt', 0.001, 'RK4 integration step', 's', 0.0, 0.01, lo_open=True),
    _P('mu', 1.0, 'road friction coefficient (scales the tyres\' peak forces)', '', 0.05, 1.5),
    _P('longitudinal_model', 'linear', "tyre longitudinal force: 'linear' (paper eq. 6, saturated "
       "at the friction limit) or 'combined' (Magic Formula '94 with combined slip)",
       choices=LONGITUDINAL_MODELS),
    _P('tyre_set', 'tno_205_60R15', "Magic Formula '94 coefficient set", choices=('tno_205_60R15',)),
    _P('min_slip_speed', 3.0, 'floor of the speeds that divide in the slip definitions', 'm/s', 0.1, 20.0),
    _P('tyre_model', 'mf94', "'mf94': Magic Formula '94; 'linear': constant cornering stiffness "
       "(the design model's tyres, for checks)", choices=TYRE_MODELS),
    _P('backend', 'python', "implementation of the RK4 step: 'python' (the reference) or 'numba' "
       "(vsc_plant.compiled, the same arithmetic compiled; start-up: about 0.5 s, 3-4 s the "
       "first time, while it compiles)",
       choices=BACKENDS),
)


@dataclass(frozen=True)
class SimConfig:
    dt: float = 0.001
    mu: float = 1.0
    longitudinal_model: str = 'linear'
    tyre_set: str = 'tno_205_60R15'
    min_slip_speed: float = 3.0
    tyre_model: str = 'mf94'
    backend: str = 'python'

    @classmethod
    def from_params(cls, values: dict) -> 'SimConfig':
        return cls(**check_all(SIM_SPECS, values))


class PlantSim:
    """Vehicle state, time and held inputs; :meth:`advance` integrates.

    :meth:`advance` steps with ``stepper``: the :class:`VehicleModel` itself (backend
    ``python``) or a :class:`vsc_plant.compiled.CompiledModel` of it (``numba``), which copies
    the model's constants when it is built: a model changed afterwards (``replace_tyres``)
    needs a new stepper.
    """

    def __init__(self, vehicle: VehicleParams, config: SimConfig = SimConfig(),
                 steer: SteerInput = SteerInput(), speed: dict | None = None) -> None:
        self.vehicle = vehicle
        self.config = config
        self.model = VehicleModel(vehicle, ModelOptions(
            mu=config.mu, longitudinal_model=config.longitudinal_model,
            tyre_set=config.tyre_set, min_slip_speed=config.min_slip_speed,
            tyre_model=config.tyre_model))
        self.stepper = self.model          # what advance() calls step() on
        if config.backend == 'numba':
            try:
                from vsc_plant.compiled import CompiledModel
            except ImportError as exc:
                raise ParameterError(f"parameter 'backend': 'numba' needs the numba package "
                                     f"({exc}); install requirements.txt or use 'python'") from exc
            self.stepper = CompiledModel(self.model)
        self._check_wheel_spin_stability()
        self.steer = steer
        sp = check_all(SPEED_SPECS, speed or {}, prefix='speed.')
        target = sp['target_kmh'] / 3.6
        self.keeper = SpeedKeeper(mode=sp['mode'], target=target, mass=vehicle.mass,
                                  rolling_radius=vehicle.rolling_radius,
                                  time_constant=sp['time_constant'],
                                  split_front=sp['drive_split_front'],
                                  coast_from=steer.start_time,
                                  max_power=sp['max_power_kw'] * 1e3,
                                  max_torque=sp['max_torque'])
        self.brake_limits = ((vehicle.brake_torque_max_front,) * 2
                             + (vehicle.brake_torque_max_rear,) * 2)
        self.state = self.model.initial_state(target)
        self.t = 0.0
        self.steps = 0
        self.brake = (0.0, 0.0, 0.0, 0.0)
        self.drive = (0.0, 0.0, 0.0, 0.0)
        self.ax = 0.0
        self.ay = 0.0
        self.wheel_angles = [0.0, 0.0, 0.0, 0.0]   # rad, for the joint states only

    def _check_wheel_spin_stability(self) -> None:
        """Refuse a ``dt`` and ``min_slip_speed`` at which RK4 is unstable in the wheel spin.

        Below the slip floor a wheel's spin relaxes at :meth:`VehicleModel.wheel_spin_rate`;
        over RK4's limit a nudged wheel does not settle but oscillates, bounded by the tyre's
        saturation, so the state stays finite and wrong (a review measured 0.04 m/s of slip
        speed at dt = 2 ms near 5 km/h). The defaults (1 ms, 3 m/s) have a factor of 1.8 in
        hand for the sedan at its static loads (dt up to 1.83 ms); load transfer onto a
        wheel raises its rate.
        """
        dt, floor = self.config.dt, self.config.min_slip_speed
        rate = self.model.wheel_spin_rate()
        if rate * dt > RK4_REAL_LIMIT:
            need = rate * floor * dt / RK4_REAL_LIMIT
            raise ParameterError(
                f"parameters 'dt' = {dt} s and 'min_slip_speed' = {floor} m/s: RK4 is unstable "
                f"in the wheel spin at wheel-centre speeds below {need:.2f} m/s (spin rate "
                f"{rate:.0f} 1/s at the slip floor, times dt {rate * dt:.2f} > "
                f"{RK4_REAL_LIMIT}); raise min_slip_speed to {need:.2f} m/s or more, or lower "
                f"dt to {RK4_REAL_LIMIT / rate:.2g} s or less")

    # ---- inputs -----------------------------------------------------------------------
    def set_brake(self, torques: Sequence[float]) -> tuple[float, float, float, float]:
        """Hold new brake torques (N m, FL FR RL RR), clipped to [0, brake_torque_max].

        Returns what is applied. Non-finite values are refused with ValueError: the caller
        (the node) rejects such messages before they get here.
        """
        if len(torques) != 4:
            raise ValueError(f'expected 4 brake torques, got {len(torques)}')
        applied = []
        for t, hi in zip(torques, self.brake_limits):
            t = float(t)
            if not math.isfinite(t):
                raise ValueError(f'brake torque {t!r} is not finite')
            applied.append(min(max(t, 0.0), hi))
        self.brake = (applied[0], applied[1], applied[2], applied[3])
        return self.brake

    def road_wheel_angle(self, t: float) -> float:
        """Front road-wheel steer angle delta at time t [rad], limited to the steering range."""
        limit = self.vehicle.max_road_wheel_angle
        return max(-limit, min(limit, self.steer.angle(t) / self.vehicle.steering_ratio))

    # ---- integration ------------------------------------------------------------------
    def advance(self, n_steps: int = 1) -> None:
        """Integrate ``n_steps`` RK4 steps with the held brake torques."""
        dt = self.config.dt
        step = self.stepper.step
        x = self.state
        w0, w1, w2, w3 = OMEGA
        for _ in range(n_steps):
            t = self.t
            delta = self.road_wheel_angle(t)
            self.drive = self.keeper.torques(t, x[U], dt, (x[w0], x[w1], x[w2], x[w3]))
            x_new = step(x, dt, delta, self.drive, self.brake, self.ax, self.ay)
            # body accelerations over the step, held for the next step's load transfer
            self.ax = (x_new[U] - x[U]) / dt - 0.5 * (x[R] * x[V] + x_new[R] * x_new[V])
            self.ay = (x_new[V] - x[V]) / dt + 0.5 * (x[R] * x[U] + x_new[R] * x_new[U])
            w = self.wheel_angles
            for j, i in enumerate(OMEGA):
                w[j] += 0.5 * dt * (x[i] + x_new[i])
            x = x_new
            self.steps += 1
            self.t = self.steps * dt
        if not all(math.isfinite(v) for v in x):
            raise FloatingPointError(f'plant state became non-finite at t = {self.t:.4f} s')
        self.state = x
        self.wheel_angles = [math.remainder(a, 2.0 * math.pi) for a in self.wheel_angles]

    def outputs(self) -> Outputs:
        """Forces, loads, slips and accelerations at the current state and inputs."""
        delta = self.road_wheel_angle(self.t)
        return self.model.outputs(self.state, delta, self.drive, self.brake, self.ax, self.ay)

    @property
    def wheel_speeds(self) -> tuple[float, float, float, float]:
        x = self.state
        return (x[OMEGA[0]], x[OMEGA[1]], x[OMEGA[2]], x[OMEGA[3]])


__all__ = ['BACKENDS', 'PlantSim', 'SimConfig', 'SIM_SPECS', 'STEER_SPECS', 'SPEED_SPECS']
