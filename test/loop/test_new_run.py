"""A plant started again while the controller and allocator keep running (``ros2 run`` of the
plant twice, a bag played twice): the two start afresh, and the second run is the first."""
from __future__ import annotations

import time

import pytest

rclpy = pytest.importorskip('rclpy')

from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from vsc_allocator.node import AllocatorNode  # noqa: E402
from vsc_bringup.run import scenario_path  # noqa: E402
from vsc_controller.node import ControllerNode  # noqa: E402
from vsc_plant import interface  # noqa: E402
from vsc_plant.node import PlantNode  # noqa: E402
from vsc_plant.ros_common import STREAM_QOS, make_executor  # noqa: E402

pytestmark = pytest.mark.ros
DURATION = 1.3      # s: the paper's step steer starts at 1.0 s, so the controller acts


def _run_plant(ctx, ex, seen: dict[str, list[bytes]]) -> tuple[PlantNode, dict[str, list]]:
    """One lockstep run of a new plant node against the nodes already spinning in ``ex``."""
    for v in seen.values():
        v.clear()
    plant = PlantNode(context=ctx, parameter_overrides=[
        Parameter('duration', value=DURATION), Parameter('expected_subscribers', value=3)])
    ex.add_node(plant)
    try:
        deadline = time.monotonic() + 60.0
        while not plant.done.done() and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.01)
        assert plant.done.done(), f'the plant stalled at t = {plant.sim.t:.3f} s'
        end = time.monotonic() + 0.3               # the answers to the last state
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
        return plant, {k: list(v) for k, v in seen.items()}
    finally:
        ex.remove_node(plant)
        plant.destroy_node()


def test_a_plant_started_again_gets_the_same_run(domain_id):
    """Run the paper's scenario twice with a new plant node each time, against one controller
    and one allocator. Before the new-run rule the second plant's states were all older than
    the last answered one: the controller dropped them as late and the plant waited its
    lockstep timeout at every step. Now both start afresh, so the second run equals the first
    bit for bit (lockstep is deterministic), brake torques included: the adaptive estimates
    start again from cf0/cr0 and the brake pressure lag from zero."""
    ctx = rclpy.context.Context()
    rclpy.init(args=['--ros-args', '--params-file', str(scenario_path('paper_step'))],
               context=ctx, domain_id=domain_id)
    nodes = []
    try:
        ctl = ControllerNode(context=ctx)
        nodes.append(ctl)
        # with the brake pressure lag on, a chain not reset would carry run 1's pressure
        alloc = AllocatorNode(context=ctx, parameter_overrides=[
            Parameter('actuator.lag_enabled', value=True)])
        nodes.append(alloc)
        probe = rclpy.node.Node('probe', context=ctx)
        nodes.append(probe)
        seen: dict[str, list[bytes]] = {'odom': [], 'brake': []}
        probe.create_subscription(Odometry, interface.ODOM, seen['odom'].append, STREAM_QOS,
                                  raw=True)
        probe.create_subscription(JointState, interface.BRAKE_TORQUE, seen['brake'].append,
                                  STREAM_QOS, raw=True)
        ex = make_executor(ctx)
        for n in nodes:
            ex.add_node(n)
        first_plant, first = _run_plant(ctx, ex, seen)
        assert first_plant.misses == 0
        assert ctl.counts.get('new_run', 0) == 0 and getattr(alloc, 'new_runs', 0) == 0
        assert len(first['odom']) == round(DURATION / 0.001) + 1
        assert any(b != first['brake'][0] for b in first['brake'])     # the brakes acted
        second_plant, second = _run_plant(ctx, ex, seen)
        assert second_plant.misses == 0
        assert second['odom'] == first['odom']
        assert second['brake'] == first['brake']
        assert ctl.counts['new_run'] == 1 and alloc.new_runs == 1
        ex.shutdown()
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)
