"""The bare-messaging ceiling of the stack's topics: the same message types, QoS, publishers
and subscriptions as the real loop, in lockstep, with no physics, no control and no bag
writing (the recorder's raw subscriptions are there, their callbacks do nothing).

Stub plant: publishes /clock, /vsc/odom, /vsc/imu, /vsc/joint_states stamped t_k, and the
next state once the brake torque stamped t_k came back. Stub controller: on odometry (it
also subscribes IMU, joint states and /clock, like the real one) publishes wrench, reference
and estimate. Stub allocator: on the wrench (subscribing joint states, odometry, /clock too)
publishes brake torque and yaw moment.

Two transports: ``typed`` (message objects published and taken, rclpy converting them) and
``wire`` (what the nodes do: bytes built by :mod:`vsc_plant.wire` published, raw
subscriptions, stamps decoded by the stub controller and allocator as the real ones do).

Two modes: lockstep (:func:`ceiling_steps_per_s`, the next state as soon as the answer is
back) and real time (:func:`realtime_ceiling`: the stub plant publishes on a 1 kHz steady
timer, as the plant does in ``--mode realtime``, and counts what the plant counts: states
not answered before the next tick, ticks the timer dropped, the loop latency). The real-time
ceiling is what this machine, rclpy and these topics allow with no physics and no control:
where it has late answers, the real loop cannot have none.
"""
from __future__ import annotations

import contextlib
import time
from typing import Iterator

import rclpy
from geometry_msgs.msg import TwistStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock as RclClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from vsc_bringup import affinity
from vsc_plant import interface as itf
from vsc_plant import wire
from vsc_plant.node import next_call_ns, periods_between
from vsc_plant.ros_common import STREAM_QOS, make_executor, spin_until_done


class StubPlant(Node):
    """Lockstep by default; with ``period`` [s], a real-time stub (see :meth:`start_realtime`)."""

    def __init__(self, context, steps: int, raw: bool, period: float | None = None):
        super().__init__('stub_plant', context=context)
        self.steps, self.k, self.done, self.raw = steps, 0, Future(), raw
        self.period = period
        # real time: what the plant counts (vsc_plant.node, _on_realtime_tick)
        self.answered = -1                  # the newest step answered
        self.sent: dict[int, float] = {}    # step -> monotonic time of its publish
        self.latencies: list[float] = []
        self.late_answers = self.dropped_ticks = 0
        self._timer = None
        self._next_due_ns = 0
        self.pubs = [self.create_publisher(t, n, STREAM_QOS) for t, n in (
            (Clock, itf.CLOCK), (Odometry, itf.ODOM), (Imu, itf.IMU),
            (JointState, itf.JOINT_STATES))]
        names = list(itf.PLANT_JOINTS)
        n = len(names)
        self.msgs = [Clock(), Odometry(), Imu(),
                     JointState(name=names, position=[0.0] * n, velocity=[0.0] * n,
                                effort=[0.0] * n)]
        self.encoders = [(wire.clock_encoder(), 0),
                         (wire.odometry_encoder(itf.ODOM_FRAME, itf.BASE_FRAME), 13),
                         (wire.imu_encoder(itf.BASE_FRAME), 10),
                         (wire.joint_state_encoder(itf.BASE_FRAME, names), 3 * n)]
        self.sub_brake = self.create_subscription(JointState, itf.BRAKE_TORQUE, self.on_brake,
                                                  STREAM_QOS, raw=raw)

    def publish(self):
        ns = self.k * 1_000_000
        sec, nsec = divmod(ns, 1_000_000_000)
        if self.raw:
            for pub, (enc, n) in zip(self.pubs, self.encoders):
                pub.publish(enc.encode(sec, nsec, *([0.0] * n)))
            return
        for pub, msg in zip(self.pubs, self.msgs):
            stamp = msg.clock if isinstance(msg, Clock) else msg.header.stamp
            stamp.sec, stamp.nanosec = sec, nsec
            pub.publish(msg)

    def start_realtime(self):
        """Publish step 0, then a state per tick of a steady 1/period timer (the plant's
        clock for real time): a tick first counts a late answer (the state of the previous
        tick not answered) and the ticks rcl's timer dropped since the last one."""
        self._timer = self.create_timer(self.period, self.on_tick,
                                        clock=RclClock(clock_type=ClockType.STEADY_TIME))
        self._next_due_ns = next_call_ns(self._timer)
        self.send()

    def on_tick(self):
        if self.done.done():
            return
        next_ns = next_call_ns(self._timer)
        due = periods_between(next_ns, self._next_due_ns, self.period * 1e9)
        self._next_due_ns = next_ns
        self.dropped_ticks += due - 1
        if self.answered != self.k:
            self.late_answers += 1
        self.k += 1
        if self.k >= self.steps:
            self._timer.cancel()
            self.done.set_result(True)
            return
        self.send()

    def send(self):
        self.sent[self.k] = time.monotonic()
        self.publish()

    def on_brake(self, msg):
        if self.period is not None:
            if self.raw:
                sec, nsec = wire.decode_joint_state(msg)[0]
            else:
                sec, nsec = msg.header.stamp.sec, msg.header.stamp.nanosec
            k = (sec * 1_000_000_000 + nsec) // 1_000_000
            sent = self.sent.pop(k, None)
            if sent is not None:
                self.latencies.append(time.monotonic() - sent)
                self.answered = max(self.answered, k)
            return
        self.k += 1
        if self.k >= self.steps:
            self.done.set_result(True)
        else:
            self.publish()


class StubController(Node):
    def __init__(self, context, raw: bool):
        super().__init__('stub_controller', context=context)
        self.raw = raw
        self.pubs = (self.create_publisher(WrenchStamped, itf.WRENCH, STREAM_QOS),
                     self.create_publisher(TwistStamped, itf.REFERENCE, STREAM_QOS),
                     self.create_publisher(Vector3Stamped, itf.ESTIMATE, STREAM_QOS))
        self.msgs = (WrenchStamped(), TwistStamped(), Vector3Stamped())
        self.encoders = ((wire.wrench_encoder(itf.BASE_FRAME), 6),
                         (wire.twist_encoder(itf.BASE_FRAME), 6),
                         (wire.vector3_encoder(itf.BASE_FRAME), 3))
        self.create_subscription(Odometry, itf.ODOM, self.on_odom, STREAM_QOS, raw=raw)
        self.create_subscription(Imu, itf.IMU, lambda m: None, STREAM_QOS, raw=raw)
        self.create_subscription(JointState, itf.JOINT_STATES, lambda m: None, STREAM_QOS,
                                 raw=raw)
        self.create_subscription(Clock, itf.CLOCK, lambda m: None, STREAM_QOS, raw=raw)

    def on_odom(self, msg):
        if self.raw:
            sec, nsec = wire.decode_odometry(msg)[0]
            for pub, (enc, n) in zip(self.pubs, self.encoders):
                pub.publish(enc.encode(sec, nsec, *([0.0] * n)))
            return
        for pub, out in zip(self.pubs, self.msgs):
            out.header.stamp = msg.header.stamp
            pub.publish(out)


class StubAllocator(Node):
    def __init__(self, context, raw: bool):
        super().__init__('stub_allocator', context=context)
        self.raw = raw
        self.pub_b = self.create_publisher(JointState, itf.BRAKE_TORQUE, STREAM_QOS)
        self.pub_m = self.create_publisher(Vector3Stamped, itf.ALLOCATOR_MOMENT, STREAM_QOS)
        self.brake = JointState(name=list(itf.WHEELS), effort=[0.0] * 4)
        self.moment = Vector3Stamped()
        self.enc_b = wire.joint_state_encoder(itf.BASE_FRAME, itf.WHEELS, position=False,
                                              velocity=False)
        self.enc_m = wire.vector3_encoder(itf.BASE_FRAME)
        self.create_subscription(WrenchStamped, itf.WRENCH, self.on_wrench, STREAM_QOS, raw=raw)
        self.create_subscription(JointState, itf.JOINT_STATES, lambda m: None, STREAM_QOS,
                                 raw=raw)
        self.create_subscription(Odometry, itf.ODOM, lambda m: None, STREAM_QOS, raw=raw)
        self.create_subscription(Clock, itf.CLOCK, lambda m: None, STREAM_QOS, raw=raw)

    def on_wrench(self, msg):
        if self.raw:
            sec, nsec = wire.decode_wrench(msg)[0]
            self.pub_b.publish(self.enc_b.encode(sec, nsec, 0.0, 0.0, 0.0, 0.0))
            self.pub_m.publish(self.enc_m.encode(sec, nsec, 0.0, 0.0, 0.0))
            return
        self.brake.header.stamp = msg.header.stamp
        self.moment.header.stamp = msg.header.stamp
        self.pub_b.publish(self.brake)
        self.pub_m.publish(self.moment)


class RawSink(Node):
    def __init__(self, context):
        super().__init__('stub_recorder', context=context)
        from vsc_bringup.recorder import DEFAULT_TOPICS, message_class
        for name, type_name in DEFAULT_TOPICS.items():
            self.create_subscription(message_class(type_name), name, lambda b: None,
                                     STREAM_QOS, raw=True)


@contextlib.contextmanager
def _stub_loop(steps: int, domain_id: int | None, executor: str, transport: str,
               period: float | None = None) -> Iterator[tuple[StubPlant, object, object]]:
    """The four stub nodes on one executor of a fresh context, the plant's state topics
    matched by the three subscribers and its brake topic by the allocator (or 10 s passed);
    yields (plant, executor, context)."""
    raw = {'wire': True, 'typed': False}[transport]
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, **({'domain_id': domain_id} if domain_id is not None else {}))
    nodes = []
    try:
        plant = StubPlant(ctx, steps, raw, period)
        nodes = [plant, StubController(ctx, raw), StubAllocator(ctx, raw), RawSink(ctx)]
        ex = make_executor(ctx, executor)
        for n in nodes:
            ex.add_node(n)
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and not (
                plant.pubs[1].get_subscription_count() >= 3
                and plant.pubs[0].get_subscription_count() >= 3
                and plant.sub_brake.get_publisher_count() >= 1):
            ex.spin_once(timeout_sec=0.01)
        yield plant, ex, ctx
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)


def ceiling_steps_per_s(steps: int = 3000, domain_id: int | None = None,
                        executor: str = 'events', transport: str = 'wire') -> float:
    """Lockstep steps per second of the stub loop (``transport``: ``wire`` or ``typed``)."""
    with _stub_loop(steps, domain_id, executor, transport) as (plant, ex, ctx):
        start = time.monotonic()
        plant.publish()
        spin_until_done(ex, plant.done, ctx)
        return plant.k / (time.monotonic() - start)


def realtime_ceiling(seconds: float = 60.0, domain_id: int | None = None,
                     cpu: int | None = None, period: float = 1e-3,
                     executor: str = 'events', transport: str = 'wire') -> dict[str, float]:
    """The stub loop in real time for ``seconds``, every thread of it on ``cpu`` (None: not
    pinned; ``vsc_run --cpu`` pins a real-time run so): the plant's real-time counts.

    Returns ticks, late_answers (states not answered before the next tick), dropped_ticks
    (ticks rcl's timer dropped after a late one), and latency_p50_ms / latency_p99_ms (from
    each publish to its answer, late answers included).
    """
    steps = max(int(round(seconds / period)), 2)
    with affinity.pinned(cpu):
        with _stub_loop(steps, domain_id, executor, transport, period) as (plant, ex, ctx):
            plant.start_realtime()
            spin_until_done(ex, plant.done, ctx)
            q = quantiles_ms(plant.latencies)
            return {'ticks': plant.k, 'late_answers': plant.late_answers,
                    'dropped_ticks': plant.dropped_ticks,
                    'latency_p50_ms': q['p50'], 'latency_p99_ms': q['p99']}


def quantiles_ms(values: list[float]) -> dict[str, float]:
    """n, and p50 / p90 / p99 in ms of durations in s (the value at the floor of the rank;
    NaN for none)."""
    v = sorted(values)
    if not v:
        return {'n': 0, 'p50': float('nan'), 'p90': float('nan'), 'p99': float('nan')}
    return {'n': len(v), **{f'p{q}': 1e3 * v[int(q / 100 * (len(v) - 1))] for q in (50, 90, 99)}}


if __name__ == '__main__':
    import argparse
    import json
    ap = argparse.ArgumentParser(description='the messaging ceiling of the stack\'s topics')
    ap.add_argument('--realtime', type=float, metavar='SECONDS',
                    help='the real-time ceiling for SECONDS (default: lockstep steps/s)')
    ap.add_argument('--cpu', type=int, default=None, help='pin the real-time ceiling to it')
    ap.add_argument('--transport', choices=('wire', 'typed'), default='wire')
    ap.add_argument('--domain', type=int, default=None)
    a = ap.parse_args()
    if a.realtime:
        print(json.dumps(realtime_ceiling(a.realtime, a.domain, a.cpu, transport=a.transport)))
    else:
        print(ceiling_steps_per_s(3000, a.domain, transport=a.transport))
