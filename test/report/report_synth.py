"""Test helper: synthetic traces and bags for the metric and report tests.

Bags are written with the project's :class:`vsc_bringup.bag.writer.BagWriter` from messages
serialized by rclpy (no rclpy context needed), in the layout of the stack's topics (README
"Topics"). Every JointState fills all of its arrays, as the stack's nodes do.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Callable, Mapping

import numpy as np
import yaml

DEG = math.pi / 180.0


def swd_angle(t: np.ndarray, amplitude: float, *, start: float = 1.0, freq: float = 0.7,
              dwell: float = 0.5) -> np.ndarray:
    """Sine-with-dwell steering-wheel angle (FMVSS 126): first half-wave in the sign of
    ``amplitude``, second peak held for ``dwell``, zero after. Same shape as the plant's."""
    tau = np.asarray(t, float) - start
    w = 2.0 * math.pi * freq
    t_peak = 0.75 / freq
    out = np.zeros_like(tau)
    a = tau < t_peak
    out[a] = amplitude * np.sin(w * tau[a])
    b = (tau >= t_peak) & (tau < t_peak + dwell)
    out[b] = -amplitude
    c = tau >= t_peak + dwell
    tau2 = tau[c] - dwell
    out[c] = np.where(tau2 < 1.0 / freq, amplitude * np.sin(w * tau2), 0.0)
    out[tau < 0.0] = 0.0
    return out


def stamp(ns: int):
    from builtin_interfaces.msg import Time

    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def quaternion(psi: float, phi: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) of q = q_z(psi) q_x(phi), as the plant node builds it."""
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    return cy * cr, cy * sr, sy * sr, sy * cr


TYPES = {
    '/clock': 'rosgraph_msgs/msg/Clock',
    '/vsc/odom': 'nav_msgs/msg/Odometry',
    '/vsc/imu': 'sensor_msgs/msg/Imu',
    '/vsc/joint_states': 'sensor_msgs/msg/JointState',
    '/vsc/controller/wrench': 'geometry_msgs/msg/WrenchStamped',
    '/vsc/controller/reference': 'geometry_msgs/msg/TwistStamped',
    '/vsc/controller/estimate': 'geometry_msgs/msg/Vector3Stamped',
    '/vsc/brake_torque': 'sensor_msgs/msg/JointState',
    '/vsc/allocator/yaw_moment': 'geometry_msgs/msg/Vector3Stamped',
}
PLANT = ('/clock', '/vsc/odom', '/vsc/imu', '/vsc/joint_states')
CONTROLLER = ('/vsc/controller/wrench', '/vsc/controller/reference',
              '/vsc/controller/estimate', '/vsc/brake_torque', '/vsc/allocator/yaw_moment')


def write_bag(path: Path, t: np.ndarray, sig: Mapping[str, np.ndarray], *,
              params: Mapping | None = None, controller: bool = False,
              skip_last_controller: bool = False,
              brake_name_order: tuple[str, ...] = ('wheel_fl', 'wheel_fr', 'wheel_rl',
                                                   'wheel_rr'),
              legacy_roll: bool = False) -> Path:
    """Write a bag of the stack's topics from arrays.

    ``sig`` keys (arrays over ``t``; missing ones are zero): u, v, r, phi, phi_dot, x, y, psi,
    ax, ay, swa, steer_fl, steer_fr, omega (N, 4), brake (N, 4); with ``controller``: Uv, Ur,
    r_d, v_d, cf, cr, V, brake_cmd (N, 4), achieved, shortfall. ``brake_name_order`` is the
    order of the wheel names in /vsc/brake_torque (efforts follow it). The roll is the joint
    ``body_roll``, as the plant publishes it; ``legacy_roll`` writes it as the plant did up to
    December 2026 instead: in the odometry's orientation q_z(psi) q_x(phi) and twist angular.x,
    with no ``body_roll`` joint.
    """
    from geometry_msgs.msg import TwistStamped, Vector3Stamped, WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu, JointState

    from vsc_bringup.bag.writer import RUN_METADATA_NAME, BagWriter

    n = len(t)

    def g(key: str, width: int | None = None) -> np.ndarray:
        if key in sig:
            return np.asarray(sig[key], float)
        return np.zeros(n if width is None else (n, width))

    u, v, r, phi, phid = g('u'), g('v'), g('r'), g('phi'), g('phi_dot')
    x, y, psi, ax, ay = g('x'), g('y'), g('psi'), g('ax'), g('ay')
    swa, sfl, sfr = g('swa'), g('steer_fl'), g('steer_fr')
    omega, brake = g('omega', 4), g('brake', 4)
    writer = BagWriter(path)
    topics = PLANT + (CONTROLLER if controller else ())
    for tp in topics:
        writer.add_topic(tp, TYPES[tp])
    if params is not None:
        writer.add_metadata(RUN_METADATA_NAME, {'parameters': yaml.safe_dump(dict(params)),
                                                'version': 'test'})
    names = ['steering_wheel', 'steer_fl', 'steer_fr', 'wheel_fl', 'wheel_fr', 'wheel_rl',
             'wheel_rr'] + ([] if legacy_roll else ['body_roll'])
    order = [('wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr').index(nm)
             for nm in brake_name_order]
    for k in range(n):
        ns = int(round(t[k] * 1e9))
        st = stamp(ns)
        writer.write('/clock', serialize_message(Clock(clock=st)), ns)
        od = Odometry()
        od.header.stamp = st
        od.header.frame_id = 'odom'
        od.child_frame_id = 'base_link'
        od.pose.pose.position.x, od.pose.pose.position.y = float(x[k]), float(y[k])
        q = od.pose.pose.orientation
        q.w, q.x, q.y, q.z = quaternion(float(psi[k]), float(phi[k]) if legacy_roll else 0.0)
        od.twist.twist.linear.x, od.twist.twist.linear.y = float(u[k]), float(v[k])
        od.twist.twist.angular.z = float(r[k])
        if legacy_roll:
            od.twist.twist.angular.x = float(phid[k])
        writer.write('/vsc/odom', serialize_message(od), ns)
        im = Imu()
        im.header.stamp = st
        im.header.frame_id = 'base_link'
        im.orientation = q
        im.angular_velocity.z = float(r[k])
        im.linear_acceleration.x, im.linear_acceleration.y = float(ax[k]), float(ay[k])
        im.linear_acceleration.z = 9.81
        writer.write('/vsc/imu', serialize_message(im), ns)
        js = JointState()
        js.header.stamp = st
        js.name = names
        roll = [] if legacy_roll else [float(phi[k])]
        js.position = [float(swa[k]), float(sfl[k]), float(sfr[k]), 0.0, 0.0, 0.0, 0.0, *roll]
        js.velocity = [0.0, 0.0, 0.0, *map(float, omega[k])] + \
            ([] if legacy_roll else [float(phid[k])])
        js.effort = [0.0, 0.0, 0.0, *map(float, brake[k])] + [0.0] * len(roll)
        writer.write('/vsc/joint_states', serialize_message(js), ns)
        if not controller or (skip_last_controller and k == n - 1):
            continue
        ws = WrenchStamped()
        ws.header.stamp = st
        ws.wrench.force.y, ws.wrench.torque.z = float(g('Uv')[k]), float(g('Ur')[k])
        writer.write('/vsc/controller/wrench', serialize_message(ws), ns)
        ts = TwistStamped()
        ts.header.stamp = st
        ts.twist.linear.y, ts.twist.angular.z = float(g('v_d')[k]), float(g('r_d')[k])
        writer.write('/vsc/controller/reference', serialize_message(ts), ns)
        ve = Vector3Stamped()
        ve.header.stamp = st
        ve.vector.x, ve.vector.y, ve.vector.z = (float(g('cf')[k]), float(g('cr')[k]),
                                                 float(g('V')[k]))
        writer.write('/vsc/controller/estimate', serialize_message(ve), ns)
        bt = JointState()
        bt.header.stamp = st
        bt.name = list(brake_name_order)
        cmd = g('brake_cmd', 4)[k]
        bt.position = [0.0] * 4
        bt.velocity = [0.0] * 4
        bt.effort = [float(cmd[i]) for i in order]
        writer.write('/vsc/brake_torque', serialize_message(bt), ns)
        ym = Vector3Stamped()
        ym.header.stamp = st
        ym.vector.x, ym.vector.y = float(g('achieved')[k]), float(g('shortfall')[k])
        writer.write('/vsc/allocator/yaw_moment', serialize_message(ym), ns)
    writer.close()
    return path


def plant_params(**steer: object) -> dict:
    """Stored parameters in the layout vsc_run writes ({node: {name: value}})."""
    plant = {'vehicle.preset': 'sedan', 'vehicle.rolling_radius': 0.31,
             'vehicle.track_front': 1.5, 'vehicle.track_rear': 1.6, 'vehicle.mass': 1300.0,
             'vehicle.a': 1.0, 'vehicle.b': 1.5,
             'speed.mode': 'coast', 'speed.target_kmh': 80.0}
    plant.update({f'steer.{k}': v for k, v in steer.items()})
    return plant


def piecewise(knots: list[tuple[float, float]]) -> Callable[[np.ndarray], np.ndarray]:
    """A piecewise-linear function through (t, value) knots, constant outside."""
    kt = np.array([k[0] for k in knots])
    kv = np.array([k[1] for k in knots])
    return lambda t: np.interp(t, kt, kv)
