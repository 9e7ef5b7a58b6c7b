"""Fault counters reach /diagnostics (diagnostic_msgs/DiagnosticArray), the ROS convention."""
from __future__ import annotations

import math
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from vsc_plant import interface as itf
from vsc_plant.node import PlantNode
from vsc_plant.ros_common import STREAM_QOS, make_executor

pytestmark = pytest.mark.ros


def test_refused_brake_messages_are_counted_on_diagnostics(ros_context):
    plant = PlantNode(context=ros_context, parameter_overrides=[
        Parameter('mode', value='realtime'), Parameter('duration', value=0.0)])
    probe = Node('probe', context=ros_context)
    got: list[DiagnosticArray] = []
    probe.create_subscription(DiagnosticArray, itf.DIAGNOSTICS, got.append, STREAM_QOS)
    pub = probe.create_publisher(JointState, itf.BRAKE_TORQUE, STREAM_QOS)
    ex = make_executor(ros_context)
    ex.add_node(plant)
    ex.add_node(probe)
    try:
        deadline = time.monotonic() + 10
        # Matched both ways: a reader that has not yet matched the writer drops the message
        # (eProsima/Fast-DDS#2641).
        while ((pub.get_subscription_count() == 0 or plant.sub_brake.get_publisher_count() == 0)
               and time.monotonic() < deadline):
            ex.spin_once(timeout_sec=0.05)
        pub.publish(JointState(name=list(itf.WHEELS), effort=[math.nan, 0.0, 0.0, 0.0]))

        def warned():
            return any(s.level == DiagnosticStatus.WARN and s.name.startswith('plant')
                       for m in got for s in m.status)
        deadline = time.monotonic() + 10
        while not warned() and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
    finally:
        ex.shutdown()
        plant.destroy_node()
        probe.destroy_node()
    assert warned()
    status = [s for m in got for s in m.status if s.level == DiagnosticStatus.WARN][0]
    values = {kv.key: kv.value for kv in status.values}
    assert values['refused_brake_messages'] == '1'
    assert 'refused_brake_messages' in status.message


@pytest.mark.parametrize('ns, stamp', [(-5, (0, 0)), (2**31 * 10**9 + 7, (2**31 - 1, 999_999_999)),
                                       (3 * 10**9 + 4, (3, 4))])
def test_a_clock_outside_builtin_interfaces_time_stamps_the_nearest_end(ros_context, ns, stamp):
    """The report's stamp comes from the node clock, which a /clock can set past 2038 (the
    message's setter raised from the timer): clamped, not raised."""
    from vsc_plant.ros_common import DiagnosticsReporter
    node = Node('diag_probe', context=ros_context)
    try:
        rep = DiagnosticsReporter(node, 'x', dict, (), stamp_ns=lambda: ns)
        sent = []
        rep._pub = type('P', (), {'publish': staticmethod(sent.append)})()
        rep.publish()
        assert (sent[0].header.stamp.sec, sent[0].header.stamp.nanosec) == stamp
    finally:
        node.destroy_node()
