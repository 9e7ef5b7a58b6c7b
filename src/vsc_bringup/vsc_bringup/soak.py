"""``make soak``: a long lockstep run with faults injected, and a count of what became of them.

A fault injector joins the closed loop (one process, as ``vsc_run``) and, at random control
steps, publishes hostile messages stamped like the real ones, on the real topics:

- a brake torque with a NaN effort, one with an unknown wheel name, one with a missing wheel
  (to the plant),
- a wrench with a NaN yaw moment, one in another frame (to the allocator),
- odometry with a NaN yaw rate (to the controller and allocator),
- a joint state with a NaN wheel speed (to the controller and allocator).

Lost and late messages are injected at the receiving end of every link of the loop (the
controller's three inputs, the allocator's three, the plant's brake torque): with probability
``loss_rate`` per message, a message is dropped (as a lossy network would), or held back and
delivered after the next one on that link (delayed, out of order).

Injected faults are counted per kind; detected faults are the nodes' own counters (the same
numbers they report on ``/diagnostics``); recovered means the loop ran on to the end of the
scenario. Afterwards the bag is checked: every recorded plant state is finite, i.e. nothing
was integrated from a bad message.

    .venv/bin/python -m vsc_bringup.soak [--duration 600] [--rate 0.01] [--loss-rate 1e-4]
                                         [--seed 1]
"""
from __future__ import annotations

import argparse
import math
import os
import random
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Sequence

import rclpy
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from vsc_bringup.argtypes import at_least, domain_id, probability
from vsc_bringup.dds import local_environment
from vsc_bringup.domains import own_domain_id
from vsc_plant import interface as itf
from vsc_plant import wire
from vsc_plant.ros_common import STREAM_QOS, StopOnSignals, make_executor, spin_until_done

KINDS = ('brake_nan', 'brake_unknown_wheel', 'brake_missing_wheel', 'wrench_nan',
         'wrench_frame', 'odom_nan', 'joints_nan')


class FaultInjector(Node):
    """Publishes one hostile message with probability ``rate`` per control step."""

    def __init__(self, context, rate: float, seed: int) -> None:
        super().__init__('fault_injector', context=context)
        self.rng = random.Random(seed)
        self.rate = rate
        self.injected: Counter[str] = Counter()
        self.brake = self.create_publisher(JointState, itf.BRAKE_TORQUE, STREAM_QOS)
        self.wrench = self.create_publisher(WrenchStamped, itf.WRENCH, STREAM_QOS)
        self.odom = self.create_publisher(Odometry, itf.ODOM, STREAM_QOS)
        self.joints = self.create_publisher(JointState, itf.JOINT_STATES, STREAM_QOS)
        self.create_subscription(Clock, itf.CLOCK, self.on_clock, STREAM_QOS)

    def on_clock(self, msg: Clock) -> None:
        if msg.clock.sec == 0 and msg.clock.nanosec < 100_000_000:
            return                                  # let the loop settle first
        if self.rng.random() >= self.rate:
            return
        kind = self.rng.choice(KINDS)
        stamp = msg.clock
        wheels = list(itf.WHEELS)
        if kind.startswith('brake'):
            m = JointState(name=wheels, effort=[100.0] * 4)
            if kind == 'brake_nan':
                m.effort[self.rng.randrange(4)] = math.nan
            elif kind == 'brake_unknown_wheel':
                m.name[self.rng.randrange(4)] = 'wheel_xx'
            else:
                m.name, m.effort = wheels[:3], [100.0] * 3
            m.header.stamp = stamp
            self.brake.publish(m)
        elif kind.startswith('wrench'):
            m = WrenchStamped()
            m.header.stamp = stamp
            m.header.frame_id = 'odom' if kind == 'wrench_frame' else itf.BASE_FRAME
            m.wrench.torque.z = math.nan if kind == 'wrench_nan' else 1e4
            self.wrench.publish(m)
        elif kind == 'odom_nan':
            m = Odometry()
            m.header.stamp = stamp
            m.header.frame_id, m.child_frame_id = itf.ODOM_FRAME, itf.BASE_FRAME
            m.twist.twist.linear.x, m.twist.twist.angular.z = 22.0, math.nan
            self.odom.publish(m)
        else:
            m = JointState(name=[itf.STEERING_WHEEL, *itf.STEER_JOINTS, *wheels],
                           position=[0.0] * 7, velocity=[0.0, 0.0, 0.0, math.nan, 1.0, 1.0, 1.0],
                           effort=[0.0] * 7)
            m.header.stamp = stamp
            self.joints.publish(m)
        self.injected[kind] += 1


class LossyLinks:
    """Drop or delay messages at the receiving subscriptions (in-process fault injection).

    Each wrapped subscription's callback, with probability ``rate`` per message, drops the
    message or keeps it back and delivers it right after the next message of that link.
    """

    def __init__(self, rate: float, seed: int) -> None:
        self.rng = random.Random(seed + 1)
        self.rate = rate
        self.injected: Counter[str] = Counter()
        self.links = 0

    def wrap(self, node: Node, topics: Sequence[str]) -> None:
        for sub in node.subscriptions:
            if sub.topic_name in topics:
                sub.callback = self._lossy(sub.callback)
                self.links += 1

    def _lossy(self, deliver):
        held: list = []

        def callback(msg) -> None:
            if self.rng.random() < self.rate:
                kind = self.rng.choice(('dropped', 'delayed'))
                self.injected[kind] += 1
                if kind == 'delayed':
                    held.append(msg)
                return
            deliver(msg)
            while held:
                deliver(held.pop(0))              # late, after a newer message
        return callback


def soak(duration: float, rate: float, seed: int, bag: Path, domain_id: int | None,
         loss_rate: float = 1e-4) -> int:
    from vsc_allocator.node import AllocatorNode
    from vsc_controller.node import ControllerNode
    from vsc_plant.node import PlantNode

    from vsc_bringup.bag.reader import iter_raw
    from vsc_bringup.recorder import Recorder
    from vsc_bringup.run import _wait_for_matches, ros_arguments, scenario_path

    args = ros_arguments(scenario_path('sine_with_dwell'),
                         ['-p', f'duration:={duration}', '-p', 'controller.preset:=tuned',
                          '-p', 'steer.maneuver:=constant', '-p', 'steer.amplitude_deg:=60.0',
                          '-p', 'speed.mode:=hold', '-p', 'lockstep_timeout:=0.05'], [])
    ctx = rclpy.context.Context()
    rclpy.init(args=args, context=ctx,
               **({'domain_id': domain_id} if domain_id is not None else {}))
    nodes = []
    try:
        plant = PlantNode(context=ctx, parameter_overrides=[
            rclpy.parameter.Parameter('autostart', value=False),
            rclpy.parameter.Parameter('expected_subscribers', value=3)])
        controller, allocator = ControllerNode(context=ctx), AllocatorNode(context=ctx)
        injector = FaultInjector(ctx, rate, seed)
        recorder = Recorder(bag_dir=bag, context=ctx, writer='process', parameters_to_store={'soak': {
            'duration': duration, 'rate': rate, 'seed': seed}})
        nodes = [plant, controller, allocator, injector, recorder]
        links = LossyLinks(loss_rate, seed)
        links.wrap(controller, (itf.ODOM, itf.IMU, itf.JOINT_STATES))
        links.wrap(allocator, (itf.WRENCH, itf.ODOM, itf.JOINT_STATES))
        links.wrap(plant, (itf.BRAKE_TORQUE,))
        ex = make_executor(ctx)
        for n in nodes:
            ex.add_node(n)
        _wait_for_matches(ex, recorder, plant)
        plant.after_answer = recorder.poll          # as vsc_run records
        start = time.monotonic()
        plant.start()
        with StopOnSignals(on_signal=plant.request_stop) as stop:
            spin_until_done(ex, plant.done, ctx, should_stop=stop)
        wall = time.monotonic() - start
        completed = plant.sim.t >= duration - 1e-9
        counts = recorder.close()
        detected = {
            'plant: refused brake messages': plant.rejected,
            'plant: missed lockstep answers': plant.misses,
            'controller: refused states (bad input)': controller.counts['bad_input'],
            'controller: dropped as late for their stamp': controller._sync.late,
            'controller: incomplete states discarded': controller._sync.incomplete,
            'controller: output timeouts': controller.counts['timeout'],
            'allocator: answered with another stamp\'s state': allocator.unmatched,
            'allocator: watchdog trips': allocator.watchdog_trips,
            'allocator: refused wrenches': allocator.rejected['wrench'],
            'allocator: refused odometry': allocator.rejected['odom'],
            'allocator: refused joint states': allocator.rejected['joint_states'],
        }
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)
    # The bag holds the injected odometry too (it was published on /vsc/odom): every
    # non-finite recorded state must be one of those. The plant checks its own state after
    # every step and stops at the first non-finite one, so a completed run with a finite
    # final state integrated nothing from a bad message.
    # (Streamed, not loaded: a 10-minute soak at 1 kHz records about 1.3 GB.)
    n_states = bad_recorded = 0
    for _, _, data in iter_raw(bag, [itf.ODOM]):
        n_states += 1
        u, v, _, _, _, r = wire.decode_odometry(data)[3]
        if not (math.isfinite(u) and math.isfinite(v) and math.isfinite(r)):
            bad_recorded += 1
    finite = bad_recorded == injector.injected['odom_nan']
    plant_finite = all(math.isfinite(v) for v in plant.sim.state)
    print(f'soak: {duration:.0f} s simulated in {wall:.0f} s wall, '
          f"{'completed' if completed else 'STOPPED EARLY'}; bag {bag} ({sum(counts.values())} messages)")
    print('injected:', ', '.join(f'{k} {n}' for k, n in sorted(injector.injected.items())),
          f'(total {sum(injector.injected.values())})')
    print('lost in transit:', ', '.join(f'{k} {n}' for k, n in sorted(links.injected.items())),
          f'(total {sum(links.injected.values())}, over {links.links} links)')
    print('detected:', ', '.join(f'{k} {n}' for k, n in detected.items()))
    print(f'non-finite recorded odometry: {bad_recorded} (all injected: {finite}); plant '
          f'state finite at the end: {plant_finite}; {n_states} odometry messages')
    ok = completed and finite and plant_finite
    print('soak:', 'PASS' if ok else 'FAIL')
    return 0 if ok else 1


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='vsc_soak', description=__doc__.split('\n\n')[0])
    ap.add_argument('--duration', type=at_least(0.0, strict=True), default=600.0,
                    help='simulated time [s]')
    ap.add_argument('--rate', type=probability, default=0.01,
                    help='probability of a fault per step')
    ap.add_argument('--loss-rate', type=probability, default=1e-4,
                    help='probability that a message on a link is dropped or delayed')
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--bag', type=Path)
    ap.add_argument('--domain-id', type=domain_id,
                    help='ROS domain id (default: ROS_DOMAIN_ID, else one claimed for this run, '
                         'see vsc_bringup.domains)')
    args = ap.parse_args(argv)
    local_environment(os.environ)
    bag = args.bag or Path(tempfile.mkdtemp(prefix='vsc_soak_')) / 'bag'
    from vsc_bringup.bag.writer import BagFolderError, check_bag_folder
    try:
        check_bag_folder(bag)           # before any node is built
    except BagFolderError as err:
        print(f'vsc_soak: {err}', file=sys.stderr)
        return 2
    domain = args.domain_id if args.domain_id is not None else own_domain_id()
    return soak(args.duration, args.rate, args.seed, bag, domain, args.loss_rate)


if __name__ == '__main__':
    sys.exit(main())
