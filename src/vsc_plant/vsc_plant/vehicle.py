"""Vehicle parameters: one frozen dataclass, its specs, and the presets (no rclpy here).

Every field is SI. A preset is a YAML file in ``vsc_plant/config/vehicle_<name>.yaml`` whose
every number carries a comment naming its source; :func:`load_preset` reads it, fills
nothing silently (a missing or unknown key is an error) and validates each value against
:data:`VEHICLE_SPECS`. The nodes declare the same specs as ROS parameters ``vehicle.<field>``
with the preset's values as defaults (``vsc_plant.ros_common.declare_vehicle``), so
``-p vehicle.mass:=1500`` overrides one number of a preset.

Derived quantities (static loads, roll arm, axle cornering stiffness and understeer
gradient of the linear model) are properties, computed from the fields, never stored twice.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

import yaml

from vsc_plant.paramspec import ParameterError, ParamSpec, check_all

G = 9.80665  # m/s^2, standard gravity (ISO 80000-3)

PRESETS = ('sedan', 'oversteer')

_P = ParamSpec
#: Specs of every vehicle parameter. Defaults are the sedan's values; ranges are physical
#: plausibility bounds for a passenger car, wide enough for research use.
VEHICLE_SPECS: tuple[ParamSpec, ...] = (
    _P('mass', 1225.89, 'total vehicle mass m', 'kg', 100.0, 2e4),
    _P('sprung_mass', 1094.54, "sprung (rolling) mass m'", 'kg', 50.0, 2e4),
    _P('unsprung_mass_front', 65.67, 'unsprung mass of the front axle', 'kg', 0.0, 2e3),
    _P('unsprung_mass_rear', 65.67, 'unsprung mass of the rear axle', 'kg', 0.0, 2e3),
    _P('yaw_inertia', 1538.85, 'yaw moment of inertia of the whole vehicle I_z', 'kg m^2', 50.0, 1e5),
    _P('sprung_roll_inertia', 244.05, "roll inertia of the sprung mass about its CoM I_x'", 'kg m^2', 10.0, 2e4),
    _P('sprung_pitch_inertia', 1342.26, "pitch inertia of the sprung mass I_y'", 'kg m^2', 10.0, 1e5),
    _P('sprung_yaw_inertia', 1338.0, "yaw inertia of the sprung mass I_z'", 'kg m^2', 10.0, 1e5),
    _P('roll_yaw_product', 0.0, "roll-yaw product of inertia of the sprung mass I_xz' (integral of x z dm)", 'kg m^2', -1e4, 1e4),
    _P('a', 0.88392, 'CoM to front axle distance', 'm', 0.1, 5.0),
    _P('b', 1.50876, 'CoM to rear axle distance', 'm', 0.1, 5.0),
    _P('track_front', 1.389888, 'front track width', 'm', 0.5, 3.0),
    _P('track_rear', 1.423416, 'rear track width', 'm', 0.5, 3.0),
    _P('cg_height', 0.557784, 'height of the whole-vehicle CoM above ground', 'm', 0.05, 3.0),
    _P('sprung_cg_height', 0.59436, 'height of the sprung-mass CoM above ground', 'm', 0.05, 3.0),
    _P('roll_centre_height_front', 0.0, 'front roll-centre height above ground', 'm', -0.5, 1.5),
    _P('roll_centre_height_rear', 0.0, 'rear roll-centre height above ground', 'm', -0.5, 1.5),
    _P('roll_stiffness_front', 34031.7, 'front suspension roll stiffness', 'N m/rad', 0.0, 1e7),
    _P('roll_stiffness_rear', 22184.2, 'rear suspension roll stiffness', 'N m/rad', 0.0, 1e7),
    _P('roll_damping_front', 1409.6, 'front suspension roll damping', 'N m s/rad', 0.0, 1e6),
    _P('roll_damping_rear', 1478.4, 'rear suspension roll damping', 'N m s/rad', 0.0, 1e6),
    _P('unsprung_cg_height', 0.304, 'height of the unsprung masses CoM (wheel centre)', 'm', 0.0, 1.5),
    _P('wheel_inertia', 1.7, 'spin inertia of one wheel with brake and half shaft I_p', 'kg m^2', 0.05, 50.0),
    _P('rolling_radius', 0.304, 'effective rolling radius r_e', 'm', 0.1, 1.5),
    _P('slip_stiffness_front', 81244.0, 'longitudinal slip stiffness C_sigma of one front tyre (paper eq. 6)', 'N', 1e3, 1e6),
    _P('slip_stiffness_rear', 41526.0, 'longitudinal slip stiffness C_sigma of one rear tyre (paper eq. 6)', 'N', 1e3, 1e6),
    _P('cornering_scale_front', 1.153, 'scale on the tyre set cornering stiffness (a3) at the front', '', 0.1, 10.0),
    _P('cornering_scale_rear', 1.164, 'scale on the tyre set cornering stiffness (a3) at the rear', '', 0.1, 10.0),
    _P('relaxation_length_front', 0.381, 'lateral relaxation length sigma_alpha of a front tyre (paper eq. 3)', 'm', 0.01, 3.0),
    _P('relaxation_length_rear', 0.266, 'lateral relaxation length sigma_alpha of a rear tyre (paper eq. 3)', 'm', 0.01, 3.0),
    _P('roll_steer_front', 0.0, 'roll steer coefficient epsilon of the front wheels (paper eq. 4: steer += epsilon phi; > 0 steers left while the body rolls right, phi > 0, as in a left turn: roll oversteer at the front)', 'rad/rad', -1.0, 1.0),
    _P('roll_steer_rear', 0.0, 'roll steer coefficient epsilon of the rear wheels (paper eq. 4: steer += epsilon phi; > 0 steers left while the body rolls right: roll understeer at the rear)', 'rad/rad', -1.0, 1.0),
    _P('compliance_steer_front', 0.0, 'lateral-force compliance steer c of a front wheel (paper eq. 4: steer += c Fy; > 0 steers towards the force: compliance oversteer at the front)', 'rad/N', -1e-4, 1e-4),
    _P('compliance_steer_rear', 0.0, 'lateral-force compliance steer c of a rear wheel (paper eq. 4: steer += c Fy; > 0 steers towards the force: compliance understeer at the rear)', 'rad/N', -1e-4, 1e-4),
    _P('steering_ratio', 16.0, 'steering-wheel angle / road-wheel angle', '', 1.0, 50.0),
    _P('max_road_wheel_angle', 0.61, 'largest road-wheel steer angle', 'rad', 0.05, 1.2),
    _P('brake_torque_max_front', 2500.0, 'largest brake torque of one front wheel', 'N m', 0.0, 2e4),
    _P('brake_torque_max_rear', 1200.0, 'largest brake torque of one rear wheel', 'N m', 0.0, 2e4),
    _P('rolling_resistance', 0.0, 'rolling resistance coefficient (moment f_r Fz r_e on each wheel)', '', 0.0, 0.1),
    _P('drag_area', 0.0, 'aerodynamic drag coefficient times frontal area C_d A', 'm^2', 0.0, 20.0),
)


@dataclass(frozen=True)
class VehicleParams:
    """The car of the 8-DOF plant (and the known part of the controller's design model).

    Field meanings, units and admissible ranges: :data:`VEHICLE_SPECS`. Construct with
    :meth:`from_mapping` (validates) or :func:`load_preset`.
    """

    mass: float
    sprung_mass: float
    unsprung_mass_front: float
    unsprung_mass_rear: float
    yaw_inertia: float
    sprung_roll_inertia: float
    sprung_pitch_inertia: float
    sprung_yaw_inertia: float
    roll_yaw_product: float
    a: float
    b: float
    track_front: float
    track_rear: float
    cg_height: float
    sprung_cg_height: float
    roll_centre_height_front: float
    roll_centre_height_rear: float
    roll_stiffness_front: float
    roll_stiffness_rear: float
    roll_damping_front: float
    roll_damping_rear: float
    unsprung_cg_height: float
    wheel_inertia: float
    rolling_radius: float
    slip_stiffness_front: float
    slip_stiffness_rear: float
    cornering_scale_front: float
    cornering_scale_rear: float
    relaxation_length_front: float
    relaxation_length_rear: float
    roll_steer_front: float
    roll_steer_rear: float
    compliance_steer_front: float
    compliance_steer_rear: float
    steering_ratio: float
    max_road_wheel_angle: float
    brake_torque_max_front: float
    brake_torque_max_rear: float
    rolling_resistance: float
    drag_area: float

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], where: str = 'vehicle.') -> 'VehicleParams':
        """Validate every field (range, finiteness, no unknown or missing key) and build."""
        missing = [s.name for s in VEHICLE_SPECS if s.name not in values]
        if missing:
            raise ParameterError(f'{where}: missing parameter(s) {", ".join(missing)}')
        checked = check_all(VEHICLE_SPECS, values, prefix='vehicle.')
        params = cls(**checked)
        params._check_consistency()
        return params

    def _check_consistency(self) -> None:
        """Relations between fields that single ranges cannot express."""
        unsprung = self.unsprung_mass_front + self.unsprung_mass_rear
        if abs(self.sprung_mass + unsprung - self.mass) > 1e-3 * self.mass:
            raise ParameterError(
                f"parameter 'vehicle.mass': {self.mass} kg is not sprung + unsprung masses "
                f'({self.sprung_mass + unsprung:.3f} kg)')
        if self.roll_arm <= 0.0:
            raise ParameterError(
                "parameter 'vehicle.sprung_cg_height': the sprung CoM must lie above the roll axis")
        if self.roll_stiffness <= self.sprung_mass * G * self.roll_arm:
            raise ParameterError(
                "parameter 'vehicle.roll_stiffness_front': total roll stiffness "
                f"{self.roll_stiffness:.0f} N m/rad does not exceed m' g h = "
                f'{self.sprung_mass * G * self.roll_arm:.0f} N m/rad: the body would fall over')

    def as_dict(self) -> dict[str, float]:
        return asdict(self)

    def replace(self, **changes: float) -> 'VehicleParams':
        """A validated copy with some fields changed."""
        values = self.as_dict()
        values.update(changes)
        return VehicleParams.from_mapping(values)

    # ---- derived quantities -------------------------------------------------------------
    @property
    def wheelbase(self) -> float:
        return self.a + self.b

    @property
    def roll_stiffness(self) -> float:
        """Total roll stiffness C_phi [N m/rad]."""
        return self.roll_stiffness_front + self.roll_stiffness_rear

    @property
    def roll_damping(self) -> float:
        """Total roll damping K_phi [N m s/rad]."""
        return self.roll_damping_front + self.roll_damping_rear

    @property
    def roll_axis_height_at_cg(self) -> float:
        """Roll-axis height below the sprung CoM, interpolated between the roll centres."""
        hf, hr = self.roll_centre_height_front, self.roll_centre_height_rear
        return hf + (hr - hf) * self.a / self.wheelbase

    @property
    def roll_arm(self) -> float:
        """h: distance of the sprung CoM above the roll axis [m]."""
        return self.sprung_cg_height - self.roll_axis_height_at_cg

    @property
    def roll_axis_inclination(self) -> float:
        """theta_r [rad], positive when the roll axis rises towards the rear."""
        return math.atan2(self.roll_centre_height_rear - self.roll_centre_height_front,
                          self.wheelbase)

    @property
    def static_loads(self) -> tuple[float, float, float, float]:
        """Static normal load of each tyre (FL, FR, RL, RR) [N]."""
        front = self.mass * G * self.b / (2.0 * self.wheelbase)
        rear = self.mass * G * self.a / (2.0 * self.wheelbase)
        return (front, front, rear, rear)


def _preset_path(name: str) -> Path:
    if name not in PRESETS:
        raise ParameterError(f"parameter 'vehicle.preset': {name!r} is not one of {', '.join(PRESETS)}")
    return Path(str(resources.files('vsc_plant') / 'config' / f'vehicle_{name}.yaml'))


def preset_values(name: str) -> dict[str, float]:
    """The raw numbers of a preset file (validated), by field name."""
    path = _preset_path(name)
    with open(path, encoding='utf-8') as f:
        data = yaml.safe_load(f)
    if not isinstance(data, dict) or not isinstance(data.get('vehicle'), dict):
        raise ParameterError(f'{path}: expected a mapping under the key "vehicle"')
    values = dict(data['vehicle'])
    values.pop('name', None)
    VehicleParams.from_mapping(values, where=str(path))
    return values


def load_preset(name: str, **overrides: float) -> VehicleParams:
    """A preset's parameters, optionally with some fields overridden (validated)."""
    values = preset_values(name)
    unknown = sorted(set(overrides) - {f.name for f in fields(VehicleParams)})
    if unknown:
        raise ParameterError(f'unknown vehicle parameter(s) {", ".join(unknown)}')
    values.update(overrides)
    return VehicleParams.from_mapping(values)
