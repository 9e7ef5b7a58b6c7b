"""A bag folder as numpy time series on the plant's time base (:class:`RunSignals`).

:func:`load_run` reads a rosbag2 MCAP folder written by the recorder (through
:mod:`vsc_bringup.bag.reader`) and lines every topic up on the stamps of ``/vsc/odom`` (or,
without odometry, of ``/vsc/joint_states``, ``/vsc/imu`` or ``/clock``). Every message of the
stack is stamped with the simulation time of the state it describes or answers, so samples are
matched by equal stamps; a base stamp with no message on a topic gives NaN there (e.g. the
answer to the very last state, which the run may end before recording).

What comes out (README "Topics" for the field mapping; SI units, rad, REP-103 axes):

- plant: ``u, v, r, x, y, psi`` from the odometry (``psi`` from its orientation, unwrapped),
  ``ax, ay`` from the IMU's linear acceleration, ``steering_wheel``, ``road_wheel`` (FL, FR),
  ``wheel_speed`` and ``brake_applied`` (FL, FR, RL, RR) and ``phi, phi_dot`` (joint
  ``body_roll``) from the joint states; NaN arrays when a topic is absent. A bag recorded
  before the ``body_roll`` joint (December 2026) has the roll in the odometry instead, as
  q = q_z(psi) q_x(phi) and twist angular.x: it is read from there, with a note;
- controller and allocator (None when the topic is absent from the bag): ``Uv, Ur`` (wrench
  force.y, torque.z), ``r_d, v_d`` (reference twist angular.z, linear.y), ``cf_hat, cr_hat,
  lyapunov_V`` (estimate vector x, y, z), ``brake_cmd`` (brake-torque efforts by wheel name),
  ``yaw_achieved, yaw_shortfall`` (allocator vector x, y);
- derived: ``beta = atan2(v, u)`` and the wheel slips ``kappa``;
- how the run was made: :class:`ScenarioInfo` and :class:`VehicleInfo` from the stored run
  parameters (metadata record ``vsc_run``), with documented defaults when they are missing.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np
import yaml

from .bag.reader import read_run_parameters, read_with_mcap

__all__ = ['ODOM', 'IMU', 'JOINT_STATES', 'CLOCK', 'WRENCH', 'REFERENCE', 'ESTIMATE',
           'BRAKE_TORQUE', 'ALLOCATOR_MOMENT', 'WHEELS', 'PLANT_TOPICS', 'FMVSS_TOPICS',
           'ALL_TOPICS', 'SEDAN_DEFAULTS', 'ScenarioInfo', 'VehicleInfo', 'RunSignals',
           'load_run', 'load_scenario', 'load_runs', 'flatten_parameters', 'parameter',
           'wheel_slip']

# Topic and joint names (as vsc_plant.interface; repeated so that reading a bag needs no
# plant package installed).
CLOCK = '/clock'
ODOM = '/vsc/odom'
IMU = '/vsc/imu'
JOINT_STATES = '/vsc/joint_states'
WRENCH = '/vsc/controller/wrench'
REFERENCE = '/vsc/controller/reference'
ESTIMATE = '/vsc/controller/estimate'
BRAKE_TORQUE = '/vsc/brake_torque'
ALLOCATOR_MOMENT = '/vsc/allocator/yaw_moment'
WHEELS = ('wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr')
STEERING_WHEEL = 'steering_wheel'
STEER_JOINTS = ('steer_fl', 'steer_fr')
BODY_ROLL = 'body_roll'
PLANT_TOPICS = (CLOCK, ODOM, IMU, JOINT_STATES)
#: What an FMVSS 126 evaluation needs (the plant's state, acceleration and joints).
FMVSS_TOPICS = (ODOM, IMU, JOINT_STATES)
ALL_TOPICS = PLANT_TOPICS + (WRENCH, REFERENCE, ESTIMATE, BRAKE_TORQUE, ALLOCATOR_MOMENT)

#: Used when the bag stores no vehicle parameters: the sedan preset's values
#: (vsc_plant/config/vehicle_sedan.yaml).
SEDAN_DEFAULTS = {'rolling_radius': 0.304, 'track_front': 1.389888, 'track_rear': 1.423416,
                  'a': 0.88392, 'b': 1.50876}
#: Floor of the slip denominator [m/s] (the plant's default ``min_slip_speed``).
MIN_SLIP_SPEED = 3.0
_NS = 1_000_000_000


# ================================================================== stored run parameters

def flatten_parameters(params: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """The stored parameters as ``{node: {dotted.name: value}}``.

    Accepts what ``vsc_run`` stores (``{node: {name: value}}``), nested mappings (a ROS 2
    parameter file's ``{node: {ros__parameters: {...}}}`` or ``{'/**': ...}``), a flat
    ``{name: value}`` mapping (returned as node ``''``), and what a multi-process run stores,
    ``{'ros_args': [...]}``: there the ``--params-file`` files that still exist are read and
    the ``-p name:=value`` overrides applied (node ``''``).
    """
    out: dict[str, dict[str, Any]] = {}
    if not isinstance(params, Mapping):
        return out
    if 'ros_args' in params and isinstance(params['ros_args'], (list, tuple)):
        flat = _from_ros_args([str(a) for a in params['ros_args']])
        if flat:
            out[''] = flat
    flat_top: dict[str, Any] = {}
    for key, value in params.items():
        if key in ('ros_args', 'processes'):
            continue
        if isinstance(value, Mapping):
            inner = value.get('ros__parameters', value)
            out.setdefault(str(key).strip('/'), {}).update(flatten_names(inner))
        else:
            flat_top[str(key)] = value
    if flat_top:
        out.setdefault('', {}).update(flat_top)
    return out


def flatten_names(mapping: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    """Nested parameter mappings (YAML) to dotted ROS names: {'a': {'b': 1}} -> {'a.b': 1}."""
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            out.update(flatten_names(value, name + '.'))
        else:
            out[name] = value
    return out


def _from_ros_args(args: list[str]) -> dict[str, Any]:
    flat: dict[str, Any] = {}
    i = 0
    while i < len(args):
        a = args[i]
        if a == '--params-file' and i + 1 < len(args):
            path = Path(args[i + 1])
            if path.is_file():
                try:
                    data = yaml.safe_load(path.read_text(encoding='utf-8')) or {}
                except (OSError, yaml.YAMLError):
                    data = {}
                for node in data.values() if isinstance(data, Mapping) else ():
                    if isinstance(node, Mapping):
                        flat.update(flatten_names(node.get('ros__parameters', node)))
            i += 2
            continue
        if a == '-p' and i + 1 < len(args):
            name, sep, value = args[i + 1].partition(':=')
            if sep:
                try:
                    flat[name] = yaml.safe_load(value)
                except yaml.YAMLError:
                    flat[name] = value
            i += 2
            continue
        i += 1
    return flat


def parameter(params: Mapping[str, Mapping[str, Any]], name: str,
              prefer: Iterable[str] = ('plant',), default: Any = None) -> Any:
    """A parameter from flattened stored parameters: the preferred nodes first, then any."""
    for node in prefer:
        if name in params.get(node, {}):
            return params[node][name]
    for values in params.values():
        if name in values:
            return values[name]
    return default


@dataclass
class ScenarioInfo:
    """How the run was made, from its stored parameters (None: not stored)."""

    controller_type: str | None = None
    controller_preset: str | None = None
    vehicle_preset: str | None = None
    maneuver: str | None = None
    amplitude_deg: float | None = None
    steer_start: float | None = None
    steer: dict[str, Any] = field(default_factory=dict)
    speed: dict[str, Any] = field(default_factory=dict)
    mu: float | None = None
    longitudinal_model: str | None = None
    duration: float | None = None

    @property
    def controlled(self) -> bool | None:
        """False for ``controller.type`` none/passive, True for another type, None unknown."""
        if self.controller_type is None:
            return None
        return self.controller_type.lower() not in ('none', 'passive', 'off')

    @property
    def controller_label(self) -> str:
        if self.controller_type is None:
            return 'unknown controller'
        if self.controlled is False:
            return 'uncontrolled'
        if self.controller_preset:
            return f'{self.controller_type} ({self.controller_preset})'
        return self.controller_type

    @classmethod
    def from_parameters(cls, params: Mapping[str, Mapping[str, Any]]) -> 'ScenarioInfo':
        def get(name: str, prefer: tuple[str, ...] = ('plant',)) -> Any:
            return parameter(params, name, prefer)

        def num(value: Any) -> float | None:
            try:
                return float(value) if value is not None else None
            except (TypeError, ValueError):
                return None

        steer: dict[str, Any] = {}
        speed: dict[str, Any] = {}
        for node in ('plant', *params.keys()):
            for name, value in params.get(node, {}).items():
                if name.startswith('steer.'):
                    steer.setdefault(name[6:], value)
                elif name.startswith('speed.'):
                    speed.setdefault(name[6:], value)
        ctype = get('controller.type', ('controller',))
        cpreset = get('controller.preset', ('controller',))
        return cls(controller_type=None if ctype is None else str(ctype),
                   controller_preset=None if cpreset is None else str(cpreset),
                   vehicle_preset=None if get('vehicle.preset') is None
                   else str(get('vehicle.preset')),
                   maneuver=None if steer.get('maneuver') is None else str(steer['maneuver']),
                   amplitude_deg=num(steer.get('amplitude_deg')),
                   steer_start=num(steer.get('start_time')), steer=steer, speed=speed,
                   mu=num(get('mu')),
                   longitudinal_model=None if get('longitudinal_model') is None
                   else str(get('longitudinal_model')),
                   duration=num(get('duration')))


@dataclass
class VehicleInfo:
    """The few vehicle numbers the signals need; ``from_bag`` False when defaults were used."""

    rolling_radius: float
    track_front: float
    track_rear: float
    a: float = SEDAN_DEFAULTS['a']                 # CoM to front axle [m]
    b: float = SEDAN_DEFAULTS['b']                 # CoM to rear axle [m]
    mass: float | None = None
    steering_ratio: float | None = None
    from_bag: bool = False

    @classmethod
    def from_parameters(cls, params: Mapping[str, Mapping[str, Any]]) -> 'VehicleInfo':
        vals: dict[str, float] = {}
        found = True
        for key, default in SEDAN_DEFAULTS.items():
            value = parameter(params, f'vehicle.{key}')
            try:
                vals[key] = float(value)
            except (TypeError, ValueError):
                vals[key] = default
                found = False
        mass = parameter(params, 'vehicle.mass')
        ratio = parameter(params, 'vehicle.steering_ratio')
        return cls(mass=float(mass) if mass is not None else None,
                   steering_ratio=float(ratio) if ratio is not None else None,
                   from_bag=found, **vals)


# ============================================================================ the signals

def wheel_slip(u: np.ndarray, r: np.ndarray, omega: np.ndarray, rolling_radius: float,
               track_front: float, track_rear: float,
               min_speed: float = MIN_SLIP_SPEED, *, v: np.ndarray | None = None,
               a: float = 0.0, b: float = 0.0,
               steer: np.ndarray | None = None) -> np.ndarray:
    """Longitudinal slip of each wheel as the plant defines it (paper eq. 7),
    (omega r_e - v_x,i) / max(|v_x,i|, min_speed), negative when braking; shape (N, 4).

    v_x,i is the wheel centre's speed along the wheel, the allocator's
    :func:`vsc_allocator.geometry.wheel_longitudinal_speeds` (the body velocity at the wheel
    turned by its steer angle; ``steer``: (N, 2), FL and FR, the rear wheels 0). Without ``v``
    and ``steer`` it is the straight-ahead u -+ r t/2."""
    from vsc_allocator.geometry import WheelGeometry, wheel_longitudinal_speeds
    geometry = WheelGeometry(a=a, b=b, track_front=track_front, track_rear=track_rear)
    u = np.asarray(u, float)
    r = np.asarray(r, float)
    v = np.zeros_like(u) if v is None else np.asarray(v, float)
    steer = np.zeros((u.shape[0], 2)) if steer is None else np.asarray(steer, float)
    vx = np.array([wheel_longitudinal_speeds(ui, vi, ri, si, geometry)
                   for ui, vi, ri, si in zip(u, v, r, steer)]).reshape(-1, 4)
    return (np.asarray(omega, float) * rolling_radius - vx) / np.maximum(np.abs(vx), min_speed)


@dataclass
class RunSignals:
    """One run as arrays on the time base ``t`` [s] (see the module docstring)."""

    name: str
    path: Path
    t: np.ndarray
    base_topic: str | None
    # plant
    u: np.ndarray
    v: np.ndarray
    r: np.ndarray
    phi: np.ndarray
    phi_dot: np.ndarray
    x: np.ndarray
    y: np.ndarray
    psi: np.ndarray
    ax: np.ndarray
    ay: np.ndarray
    steering_wheel: np.ndarray
    road_wheel: np.ndarray          # (N, 2): steer_fl, steer_fr
    wheel_speed: np.ndarray         # (N, 4)
    brake_applied: np.ndarray       # (N, 4)
    # controller / allocator (None: topic absent)
    Uv: np.ndarray | None = None
    Ur: np.ndarray | None = None
    r_d: np.ndarray | None = None
    v_d: np.ndarray | None = None
    cf_hat: np.ndarray | None = None
    cr_hat: np.ndarray | None = None
    lyapunov_V: np.ndarray | None = None
    brake_cmd: np.ndarray | None = None     # (N, 4)
    yaw_achieved: np.ndarray | None = None
    yaw_shortfall: np.ndarray | None = None
    # how it was made
    scenario: ScenarioInfo = field(default_factory=ScenarioInfo)
    vehicle: VehicleInfo = field(default_factory=lambda: VehicleInfo(**SEDAN_DEFAULTS))
    parameters: dict[str, dict[str, Any]] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    @property
    def n(self) -> int:
        return int(self.t.size)

    @property
    def beta(self) -> np.ndarray:
        """Vehicle sideslip angle atan2(v, u) [rad]."""
        return np.arctan2(self.v, self.u)

    @property
    def kappa(self) -> np.ndarray:
        """Wheel slips (N, 4) as the plant defines them, along each steered wheel
        (:func:`wheel_slip`)."""
        veh = self.vehicle
        return wheel_slip(self.u, self.r, self.wheel_speed, veh.rolling_radius,
                          veh.track_front, veh.track_rear, v=self.v, a=veh.a, b=veh.b,
                          steer=self.road_wheel)

    @property
    def has_controller(self) -> bool:
        return self.Ur is not None

    @property
    def steer_start(self) -> float:
        """Start of the manoeuvre [s]: the stored ``steer.start_time``, else the first time the
        steering-wheel angle leaves +-0.5 deg, else the first sample."""
        if self.scenario.steer_start is not None:
            return float(self.scenario.steer_start)
        moved = np.nonzero(np.abs(self.steering_wheel) > math.radians(0.5))[0]
        if moved.size:
            return float(self.t[moved[0]])
        return float(self.t[0]) if self.n else math.nan

    @property
    def label(self) -> str:
        """A short legend label: controller and vehicle, else the bag folder name."""
        sc = self.scenario
        if sc.controller_type is None and sc.vehicle_preset is None:
            return self.name
        parts = [sc.controller_label]
        if sc.vehicle_preset:
            parts.append(sc.vehicle_preset)
        return ', '.join(parts)


def _stamp_ns(msg: Any, fallback: int) -> int:
    header = getattr(msg, 'header', None)
    stamp = getattr(header, 'stamp', None) if header is not None else getattr(msg, 'clock', None)
    if stamp is None:
        return fallback
    return int(stamp.sec) * _NS + int(stamp.nanosec)


def _read(bag: Path, topics: Iterable[str] | None, notes: list[str]
          ) -> dict[str, list[tuple[int, Any]]]:
    """Messages per topic (only ``topics`` if given: the others are not decoded); messages
    that do not decode are skipped, with a note."""
    undecodable: dict[str, int] = {}
    messages = read_with_mcap(bag, topics=None if topics is None else list(topics),
                              undecodable=undecodable)
    for topic, n in sorted(undecodable.items()):
        notes.append(f'{topic}: {n} message(s) that do not decode as the type skipped')
    return messages


def _index(base: np.ndarray, stamps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each message stamp, its row in ``base`` and whether it matched exactly."""
    pos = np.clip(np.searchsorted(base, stamps), 0, len(base) - 1)
    return pos, base[pos] == stamps


def _column(base: np.ndarray, items: list[tuple[int, Any]], getter, width: int | None = None
            ) -> np.ndarray:
    """Values of getter(msg) placed on the base stamps (NaN where no message matched; the last
    message wins on a repeated stamp)."""
    shape = (len(base),) if width is None else (len(base), width)
    out = np.full(shape, np.nan)
    if not items or len(base) == 0:
        return out
    stamps = np.array([_stamp_ns(m, ns) for ns, m in items], dtype=np.int64)
    values = np.array([getter(m) for _ns, m in items], dtype=float)
    pos, ok = _index(base, stamps)
    out[pos[ok]] = values[ok]
    return out


def _by_name(msg: Any, names: Iterable[str], attr: str) -> list[float]:
    """Values of a JointState array by joint name (NaN for a missing name or value)."""
    seq = list(getattr(msg, attr, []) or [])
    index = {n: i for i, n in enumerate(getattr(msg, 'name', []) or [])}
    out = []
    for n in names:
        i = index.get(n)
        out.append(float(seq[i]) if i is not None and i < len(seq) else math.nan)
    return out


def _euler(qw: np.ndarray, qx: np.ndarray, qy: np.ndarray, qz: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray]:
    """(psi, phi) of q = q_z(psi) q_x(phi), from the rotation matrix R = R_z(psi) R_x(phi):
    psi = atan2(R10, R00), phi = atan2(R21, R22)."""
    psi = np.arctan2(2.0 * (qx * qy + qw * qz), 1.0 - 2.0 * (qy * qy + qz * qz))
    phi = np.arctan2(2.0 * (qy * qz + qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy))
    return psi, phi


def _unwrap(a: np.ndarray) -> np.ndarray:
    out = a.copy()
    ok = np.isfinite(a)
    if ok.any():
        out[ok] = np.unwrap(a[ok])
    return out


def load_run(bag: Path | str, *, topics: Iterable[str] | None = None) -> RunSignals:
    """Read one bag folder (or .mcap file) into :class:`RunSignals`.

    ``topics`` limits what is decoded (e.g. :data:`FMVSS_TOPICS` for an FMVSS evaluation);
    the others then count as absent. Never raises for a missing topic: plant channels become
    NaN arrays, controller channels None, and ``notes`` says what was missing.
    """
    bag = Path(bag)
    notes: list[str] = []
    messages = _read(bag, topics, notes)
    try:
        raw_params = read_run_parameters(bag)
    except Exception as err:  # noqa: BLE001 - a damaged metadata record: go on without
        raw_params = {}
        notes.append(f'run parameters unreadable: {err}')
    params = flatten_parameters(raw_params)
    if not params:
        notes.append('no stored run parameters: scenario unknown, sedan geometry assumed')
    counts = {k: len(v) for k, v in messages.items()}

    base_topic = next((tp for tp in (ODOM, JOINT_STATES, IMU, CLOCK) if messages.get(tp)), None)
    if base_topic is None:
        base = np.zeros(0, dtype=np.int64)
        notes.append('no plant topic in the bag: empty time base')
    else:
        base = np.unique(np.array([_stamp_ns(m, ns) for ns, m in messages[base_topic]],
                                  dtype=np.int64))
    t = base.astype(float) / _NS
    get = lambda topic: messages.get(topic) or []  # noqa: E731

    odom = get(ODOM)
    if not odom:
        notes.append(f'{ODOM} missing: u, v, r, roll, pose are NaN')
    tw = _column(base, odom, lambda m: (m.twist.twist.linear.x, m.twist.twist.linear.y,
                                        m.twist.twist.angular.z, m.twist.twist.angular.x,
                                        m.pose.pose.position.x, m.pose.pose.position.y,
                                        m.pose.pose.orientation.w, m.pose.pose.orientation.x,
                                        m.pose.pose.orientation.y, m.pose.pose.orientation.z),
                 width=10)
    psi, phi_odom = _euler(tw[:, 6], tw[:, 7], tw[:, 8], tw[:, 9])
    imu = get(IMU)
    if not imu:
        notes.append(f'{IMU} missing: a_x, a_y are NaN')
    acc = _column(base, imu, lambda m: (m.linear_acceleration.x, m.linear_acceleration.y),
                  width=2)
    js = get(JOINT_STATES)
    if not js:
        notes.append(f'{JOINT_STATES} missing: steering, wheel speeds, brake torques, roll are NaN')
    pos_names = (STEERING_WHEEL, *STEER_JOINTS, BODY_ROLL)
    joints = _column(base, js, lambda m: (_by_name(m, pos_names, 'position')
                                          + _by_name(m, (*WHEELS, BODY_ROLL), 'velocity')
                                          + _by_name(m, WHEELS, 'effort')), width=13)
    jpos, wspeed, weff = joints[:, 0:3], joints[:, 4:8], joints[:, 9:13]
    if any(BODY_ROLL in m.name for _ns, m in js):
        phi, phi_dot = joints[:, 3], joints[:, 8]
    else:
        phi, phi_dot = phi_odom, tw[:, 3]
        if js and odom:
            notes.append(f'no {BODY_ROLL} joint (a recording from before December 2026): '
                         'roll angle and rate from the odometry, q_z(psi) q_x(phi) and '
                         'twist angular.x')

    def optional(topic: str, getter, width: int | None = None) -> np.ndarray | None:
        items = get(topic)
        return _column(base, items, getter, width) if items else None

    wrench = optional(WRENCH, lambda m: (m.wrench.force.y, m.wrench.torque.z), 2)
    ref = optional(REFERENCE, lambda m: (m.twist.angular.z, m.twist.linear.y), 2)
    est = optional(ESTIMATE, lambda m: (m.vector.x, m.vector.y, m.vector.z), 3)
    bcmd = optional(BRAKE_TORQUE, lambda m: _by_name(m, WHEELS, 'effort'), 4)
    ymom = optional(ALLOCATOR_MOMENT, lambda m: (m.vector.x, m.vector.y), 2)

    return RunSignals(
        name=bag.name if bag.is_dir() else bag.stem, path=bag, t=t, base_topic=base_topic,
        u=tw[:, 0], v=tw[:, 1], r=tw[:, 2], phi=phi, phi_dot=phi_dot, x=tw[:, 4], y=tw[:, 5],
        psi=_unwrap(psi), ax=acc[:, 0], ay=acc[:, 1], steering_wheel=jpos[:, 0],
        road_wheel=jpos[:, 1:3], wheel_speed=wspeed, brake_applied=weff,
        Uv=None if wrench is None else wrench[:, 0], Ur=None if wrench is None else wrench[:, 1],
        r_d=None if ref is None else ref[:, 0], v_d=None if ref is None else ref[:, 1],
        cf_hat=None if est is None else est[:, 0], cr_hat=None if est is None else est[:, 1],
        lyapunov_V=None if est is None else est[:, 2], brake_cmd=bcmd,
        yaw_achieved=None if ymom is None else ymom[:, 0],
        yaw_shortfall=None if ymom is None else ymom[:, 1],
        scenario=ScenarioInfo.from_parameters(params), vehicle=VehicleInfo.from_parameters(params),
        parameters=params, counts=counts, notes=notes)


def load_scenario(bag: Path | str) -> ScenarioInfo:
    """Only the scenario of a bag (from its stored parameters; no message is decoded)."""
    try:
        return ScenarioInfo.from_parameters(flatten_parameters(read_run_parameters(bag)))
    except Exception:  # noqa: BLE001 - unreadable metadata: unknown scenario
        return ScenarioInfo()


def load_runs(bags: Iterable[Path | str], **kwargs: Any) -> list[RunSignals]:
    """:func:`load_run` for each bag, in order."""
    return [load_run(b, **kwargs) for b in bags]
