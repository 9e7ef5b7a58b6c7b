"""The plant node spun in an executor with test subscribers: topics, stamps, frames, units.

Each test has its own rclpy Context on its own ROS domain (``ros_context`` fixture); every
wait is bounded.
"""
from __future__ import annotations

import math
import time

import pytest
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from vsc_plant import interface as itf
from vsc_plant.node import PlantNode, periods_between
from vsc_plant.paramspec import ParameterError
from vsc_plant.ros_common import STREAM_QOS, make_executor
from vsc_plant.vehicle import G


def stamp_ns(stamp) -> int:
    """Nanoseconds of a builtin_interfaces/Time."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec

pytestmark = pytest.mark.ros


def params(**values):
    return [Parameter(k, value=v) for k, v in values.items()]


class Recorder(Node):
    """Keeps every message of the plant's four topics."""

    def __init__(self, context):
        super().__init__('test_recorder', context=context)
        self.msgs = {itf.CLOCK: [], itf.ODOM: [], itf.IMU: [], itf.JOINT_STATES: []}
        for topic, kind in ((itf.CLOCK, Clock), (itf.ODOM, Odometry), (itf.IMU, Imu),
                            (itf.JOINT_STATES, JointState)):
            self.create_subscription(kind, topic, self.msgs[topic].append, STREAM_QOS)


class FakeAllocator(Node):
    """Answers each odometry message with a brake torque stamped like it (skips some).

    ``stall`` = (n, seconds): after answering the n-th state, block the executor thread for
    that long, as a stalled machine would. ``arrivals`` keeps (stamp [ns], steady time [s])
    of every state.
    """

    def __init__(self, context, skip=(), stall=None, by_stamp=False):
        super().__init__('fake_allocator', context=context)
        self.pub = self.create_publisher(JointState, itf.BRAKE_TORQUE, STREAM_QOS)
        self.create_subscription(Odometry, itf.ODOM, self.on_odom, STREAM_QOS)
        self.skip = set(skip)
        self.stall = stall
        self.by_stamp = by_stamp    # front-left torque [N m] = the state's stamp [ms]
        self.seen = 0
        self.arrivals = []

    def on_odom(self, msg):
        self.arrivals.append((stamp_ns(msg.header.stamp), time.monotonic()))
        self.seen += 1
        if self.seen in self.skip:
            return
        out = JointState()
        out.header.stamp = msg.header.stamp
        out.name = list(itf.WHEELS)
        out.effort = [100.0, 0.0, 50.0, 0.0]
        if self.by_stamp:
            out.effort[0] = stamp_ns(msg.header.stamp) * 1e-6
        self.pub.publish(out)
        if self.stall is not None and self.seen == self.stall[0]:
            time.sleep(self.stall[1])


def brake_answer(plant, effort=(10.0, 0.0, 0.0, 0.0), ns=None):
    """Hand the plant a brake-torque message stamped ``ns`` (default: the state it awaits)."""
    msg = JointState(name=list(itf.WHEELS), effort=list(effort))
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(
        plant._awaiting if ns is None else ns, 1_000_000_000)
    plant._on_brake(serialize_message(msg))


def spin_until(executor, condition, timeout=30.0):
    deadline = time.monotonic() + timeout
    while not condition() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    return condition()


def run_free(ros_context, n_states, **overrides):
    """Run a plant with nobody answering, and a recorder, until the plant is done and the
    recorder has ``n_states`` joint states; return both (destroyed: read their fields)."""
    plant = PlantNode(context=ros_context, parameter_overrides=params(**overrides))
    rec = Recorder(ros_context)
    ex = make_executor(ros_context)
    ex.add_node(plant)
    ex.add_node(rec)
    try:
        assert spin_until(ex, plant.done.done)
        spin_until(ex, lambda: len(rec.msgs[itf.JOINT_STATES]) >= n_states, timeout=5.0)
    finally:
        ex.shutdown()
        plant.destroy_node()
        rec.destroy_node()
    return plant, rec


def test_free_running_plant_publishes_stamped_state(ros_context):
    plant, rec = run_free(ros_context, 101, duration=0.2, control_period=0.002, peer_wait=0.5,
                          **{'steer.maneuver': 'none'})
    n = len(rec.msgs[itf.ODOM])
    assert n == 101 and all(len(v) == n for v in rec.msgs.values())   # t = 0, 2 ms, ..., 0.2 s
    stamps = [stamp_ns(m.clock) for m in rec.msgs[itf.CLOCK]]
    assert stamps == sorted(stamps)
    assert stamps[1] - stamps[0] == 2_000_000                          # control period, ns
    for topic in (itf.ODOM, itf.IMU, itf.JOINT_STATES):
        assert [stamp_ns(m.header.stamp) for m in rec.msgs[topic]] == stamps
    odom = rec.msgs[itf.ODOM][-1]
    assert odom.header.frame_id == 'odom' and odom.child_frame_id == 'base_link'
    assert odom.twist.twist.linear.x == pytest.approx(80 / 3.6, rel=1e-6)   # m/s
    assert odom.pose.pose.position.x == pytest.approx(80 / 3.6 * stamps[-1] * 1e-9, rel=1e-6)
    q = odom.pose.pose.orientation
    assert math.hypot(q.w, q.x, q.y, q.z) == pytest.approx(1.0)
    imu = rec.msgs[itf.IMU][-1]
    assert imu.header.frame_id == 'base_link'
    assert imu.linear_acceleration.z == pytest.approx(G)
    js = rec.msgs[itf.JOINT_STATES][-1]
    assert list(js.name) == ['steering_wheel', 'steer_fl', 'steer_fr', *itf.WHEELS, 'body_roll']
    assert len(js.position) == len(js.velocity) == len(js.effort) == 8
    assert js.velocity[3] == pytest.approx(80 / 3.6 / 0.304, rel=1e-6)  # rad/s
    assert list(js.effort[3:]) == [0.0] * 5


def test_base_link_is_the_road_plane_frame_and_the_roll_a_joint(ros_context):
    """In a steady turn the body rolls. base_link is yaw only: the odometry's and the IMU's
    orientation are q_z(psi), their angular velocity (0, 0, r), so the IMU's vectors are in
    the frame its orientation describes (turned by it, the specific force keeps z = +g); the
    roll angle and rate are the joint body_roll."""
    plant, rec = run_free(ros_context, 501, duration=1.0, control_period=0.002, peer_wait=0.2,
                          **{'steer.maneuver': 'step', 'steer.amplitude_deg': 60.0,
                             'steer.start_time': 0.0})
    x = plant.sim.state                                # the last state published
    psi, r, phi, phi_dot = x[2], x[5], x[6], x[7]
    assert abs(phi) > 0.005 and abs(r) > 0.1           # turning and rolled
    odom, imu, js = (rec.msgs[tp][-1] for tp in (itf.ODOM, itf.IMU, itf.JOINT_STATES))
    for q in (odom.pose.pose.orientation, imu.orientation):
        assert (q.w, q.x, q.y, q.z) == pytest.approx(
            (math.cos(0.5 * psi), 0.0, 0.0, math.sin(0.5 * psi)), abs=1e-15)
    for w in (odom.twist.twist.angular, imu.angular_velocity):
        assert (w.x, w.y, w.z) == (0.0, 0.0, pytest.approx(r, rel=1e-12))
    # rotating the IMU's specific force by its own orientation leaves z = +g
    assert imu.linear_acceleration.z == G and abs(imu.linear_acceleration.y) > 1.0
    i = list(js.name).index(itf.BODY_ROLL)
    assert (js.position[i], js.velocity[i], js.effort[i]) == \
        (pytest.approx(phi, rel=1e-12), pytest.approx(phi_dot, rel=1e-12, abs=1e-15), 0.0)


def test_lockstep_waits_for_matching_answers_and_counts_a_miss(ros_context):
    plant = PlantNode(context=ros_context, parameter_overrides=params(
        duration=0.05, control_period=0.001, lockstep_timeout=0.2,
        **{'steer.maneuver': 'none'}))
    alloc = FakeAllocator(ros_context, skip={10})
    rec = Recorder(ros_context)
    answered = []                                     # the after_answer hook (vsc_run records)
    plant.after_answer = lambda: answered.append(plant.k)
    ex = make_executor(ros_context)
    for node in (plant, alloc, rec):
        ex.add_node(node)
    try:
        assert spin_until(ex, plant.done.done)
        spin_until(ex, lambda: len(rec.msgs[itf.JOINT_STATES]) >= 51, timeout=5.0)
    finally:
        ex.shutdown()
        for node in (plant, alloc, rec):
            node.destroy_node()
    assert plant.misses == 1                          # the skipped answer
    assert plant.k == 50
    # 51 states, 50 answers: the hook ran once per answer, after the step it started
    assert answered == [k for k in range(1, 51) if k != 10] + [50]
    js = rec.msgs[itf.JOINT_STATES]
    # the torque answering step k is applied over step k -> k+1 and reported from then on
    efforts = [tuple(m.effort[3:7]) for m in js]
    assert efforts[0] == (0.0, 0.0, 0.0, 0.0)
    assert efforts[1] == (100.0, 0.0, 50.0, 0.0)
    assert efforts[10] == (0.0, 0.0, 0.0, 0.0)        # step 10's answer never came: zero torque
    assert efforts[11] == (100.0, 0.0, 50.0, 0.0)
    # braking on the left yaws left
    assert rec.msgs[itf.ODOM][-1].twist.twist.angular.z > 0.0


def test_bad_brake_messages_are_refused_not_applied(ros_context):
    plant = PlantNode(context=ros_context, parameter_overrides=params(mode='realtime', duration=0.0))
    try:
        for names, effort in ((list(itf.WHEELS), [math.nan, 0.0, 0.0, 0.0]),
                              (['wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_xx'], [1.0] * 4),
                              (list(itf.WHEELS)[:3], [1.0] * 3),
                              (list(itf.WHEELS), [1.0] * 3),
                              # a wheel twice (the last would have won): refused, as the
                              # allocator refuses it
                              (list(itf.WHEELS) + ['wheel_fl'], [100.0, 0.0, 0.0, 0.0, 900.0])):
            assert plant._parse_brake(names, tuple(effort)) is None
        assert plant.rejected == 5
        ok = plant._parse_brake(list(reversed(itf.WHEELS)), (4.0, 3.0, 2.0, 1.0))
        assert ok == (1.0, 2.0, 3.0, 4.0)                 # matched by name, not by position
        plant._awaiting = 0
        plant._on_brake(serialize_message(JointState(name=list(itf.WHEELS), effort=[1.0] * 4))[:-12])
        assert plant.rejected == 6                        # malformed bytes: refused, counted
        assert plant._newest == (0.0, 0.0, 0.0, 0.0)
        assert plant.sim.set_brake((-5.0, 1e9, 0.0, 0.0)) == (0.0, 2500.0, 0.0, 0.0)
    finally:
        plant.destroy_node()


@pytest.mark.parametrize('name, value, match', [
    ('vehicle.mass', -5.0, 'vehicle.mass'),
    ('vehicle.preset', 'truck', 'vehicle.preset'),
    ('dt', 0.0, "'dt'"),
    ('mu', math.nan, "'mu'"),
    ('control_period', 0.0015, 'control_period'),
    ('steer.maneuver', 'zigzag', 'steer.maneuver'),
])
def test_bad_parameters_refused_at_start_up(ros_context, name, value, match):
    with pytest.raises(ParameterError, match=match):
        PlantNode(context=ros_context, parameter_overrides=params(**{name: value}))


def test_run_time_parameter_changes_are_refused_with_a_reason(ros_context):
    """The plant's parameters are fixed for a run: a set request (what `ros2 param set` sends)
    is refused with a reason, and the value stays."""
    plant = PlantNode(context=ros_context, parameter_overrides=params(mode='realtime', duration=0.0))
    try:
        result = plant.set_parameters([Parameter('mu', value=0.5)])[0]
        assert not result.successful
        assert 'read-only' in result.reason or 'read only' in result.reason
        assert plant.get_parameter('mu').value == 1.0
    finally:
        plant.destroy_node()


def run_realtime(ros_context, duration, *nodes, settle=None, **overrides):
    """Spin a realtime plant at a 2 ms period with ``nodes`` until it is done (then until
    ``settle(plant)`` holds, at most 2 s); returns the plant. Every node is destroyed.
    max_catch_up is 1 s unless given: a loaded machine's own stalls lose no time."""
    plant = PlantNode(context=ros_context, parameter_overrides=params(
        mode='realtime', duration=duration, control_period=0.002, peer_wait=0.3,
        **{'steer.maneuver': 'none', 'max_catch_up': 1.0, **overrides}))
    nodes = (plant, *nodes)
    ex = make_executor(ros_context)
    for node in nodes:
        ex.add_node(node)
    try:
        assert spin_until(ex, plant.done.done)
        if settle is not None:
            spin_until(ex, lambda: settle(plant), timeout=2.0)
    finally:
        ex.shutdown()
        for node in nodes:
            node.destroy_node()
    return plant


def test_realtime_mode_steps_on_the_wall_clock_and_applies_the_newest_torque(ros_context):
    alloc = FakeAllocator(ros_context)
    plant = run_realtime(ros_context, 0.3, alloc)
    assert plant.k == 150                               # 0.3 s / 2 ms
    # paced by the wall clock, not free: the first state to the last (0.3 s of simulation)
    # took about 0.3 s, where lockstep takes a few ms
    (_, first), (_, last) = alloc.arrivals[0], alloc.arrivals[-1]
    assert 0.25 < last - first < 0.5
    assert plant.sim.brake == (100.0, 0.0, 50.0, 0.0)   # the allocator's answers were applied
    assert plant.sim.state[5] > 0.0                     # left braking yawed it left


def test_realtime_applies_each_answer_over_the_period_after_its_state(ros_context):
    """The torque a state reports (effort, applied over the period that led to it) is the
    answer to the state before it when that came in time (the plant integrates that period as
    soon as the answer is in, before the tick), else an older one: never an answer from the
    future, never an older one than the last applied."""
    rec = Recorder(ros_context)
    # brake_timeout far above any stall of the machine: no period falls back to zero torque
    plant = run_realtime(ros_context, 0.3, FakeAllocator(ros_context, by_stamp=True), rec,
                         settle=lambda p: len(rec.msgs[itf.JOINT_STATES]) == 151 - p.skipped_ticks,
                         brake_timeout=10.0)
    states = [(stamp_ns(m.header.stamp) * 1e-6, m.effort[3]) for m in rec.msgs[itf.JOINT_STATES]]
    assert len(states) == 151 - plant.skipped_ticks
    assert plant.k == 150 and plant.lost_periods == 0
    in_time = 0
    for (t_prev, torque_prev), (t, torque) in zip(states, states[1:]):
        assert torque_prev <= torque <= t_prev                # newest wins, none from ahead
        in_time += torque == t_prev and t - t_prev == 2.0
    assert in_time >= 0.8 * (len(states) - 1)


def run_stalled_realtime(ros_context, after=50, seconds=0.03, **overrides):
    """A 0.4 s realtime run at 2 ms whose executor is blocked for ``seconds`` after the
    ``after``-th state; returns the plant and the fake allocator's arrivals (all of them:
    it waits for the state at 0.4 s)."""
    alloc = FakeAllocator(ros_context, stall=(after, seconds))
    plant = run_realtime(ros_context, 0.4, alloc, **overrides,
                         settle=lambda p: alloc.arrivals[-1][0] == 400_000_000)
    return plant, alloc.arrivals


def behind_wall_clock(arrivals) -> float:
    """How far simulation time fell behind the wall clock between the first state and the
    last [s]: wall time between their arrivals minus the simulation time between them."""
    (first_ns, first_wall), (last_ns, last_wall) = arrivals[0], arrivals[-1]
    return (last_wall - first_wall) - (last_ns - first_ns) * 1e-9


def test_realtime_keeps_to_the_wall_clock_through_a_stall(ros_context):
    """rcl's timer drops the ticks that fall due during a 30 ms stall (15 periods of 2 ms).
    The plant integrates those periods at the next tick, so simulation time does not fall
    behind the wall clock; it publishes only the newest state, and the periods in which the
    newest answer was older than brake_timeout (10 ms) get zero torque."""
    plant, arrivals = run_stalled_realtime(ros_context, brake_timeout=0.01)
    assert plant.k == 200                                   # 0.4 s / 2 ms, all integrated
    assert plant.skipped_ticks >= 14                        # the stall's, and any the machine adds
    assert plant.lost_periods == 0
    assert abs(behind_wall_clock(arrivals)) < 0.02          # not the 30 ms of the stall
    stamps = [ns for ns, _ in arrivals]
    steps = [(b - a) // 2_000_000 for a, b in zip(stamps, stamps[1:])]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    assert all(ns % 2_000_000 == 0 for ns in stamps)        # on the period grid
    assert max(steps) >= 15                                 # the states of the stall: not sent
    assert len(stamps) + plant.skipped_ticks == 201         # each period sent once or skipped
    # the stall's periods beyond 10 ms after the newest answer ran with zero torque; the
    # answers resumed after it
    assert plant.stale_brakes >= 8
    assert plant.sim.brake == (100.0, 0.0, 50.0, 0.0)


def test_realtime_publishes_the_last_state_when_the_last_tick_is_late(ros_context):
    """A stall of 7 ms after the state at 0.396 s: the tick that comes after it integrates
    the last periods and still publishes the state at the end, 0.4 s."""
    plant, arrivals = run_stalled_realtime(ros_context, after=199, seconds=0.007)
    assert plant.k == 200 and plant.sim.t == pytest.approx(0.4)
    assert arrivals[-1][0] == 400_000_000
    assert plant.skipped_ticks >= 1                         # 0.398 s was not published
    assert len(arrivals) + plant.skipped_ticks == 201       # each period sent once or skipped


@pytest.mark.parametrize('max_catch_up, cap', [(0.0, 0), (0.01, 5)])
def test_realtime_catch_up_is_bounded_and_the_rest_counted(ros_context, capfd, max_catch_up, cap):
    """Beyond max_catch_up (here 0 and 5 periods) the missed periods are not integrated:
    simulation time falls behind the wall clock by the periods counted as lost, and says
    so. max_catch_up 0 is rcl's timer alone: every skipped tick is a lost period."""
    plant, arrivals = run_stalled_realtime(ros_context, max_catch_up=max_catch_up)
    assert plant.k == 200
    assert plant.skipped_ticks >= 14
    if cap == 0:
        assert plant.lost_periods == plant.skipped_ticks
    else:
        assert plant.skipped_ticks - plant.lost_periods >= cap
        assert plant.lost_periods >= 14 - cap
    assert abs(behind_wall_clock(arrivals) - plant.lost_periods * 0.002) < 0.02
    assert 'periods beyond max_catch_up not integrated' in capfd.readouterr().err


def test_realtime_integrates_an_answered_period_at_once_but_not_after_the_end(ros_context):
    """The answer to the newest state fixes the next period's torque: the period is
    integrated when the answer comes (the tick then only publishes). Once the node has
    finished (here: as after a non-finite state), an answer steps nothing."""
    plant = PlantNode(context=ros_context, parameter_overrides=params(
        mode='realtime', duration=0.0, control_period=0.002))
    try:
        plant._publish_and_wait()                        # the state at t = 0 is out
        brake_answer(plant)
        assert (plant.k, plant._ahead, plant.sim.brake) == (1, True, (10.0, 0.0, 0.0, 0.0))
        brake_answer(plant)                              # the same state again: no second step
        assert plant.k == 1
        plant._ahead = False
        plant._publish_and_wait()                        # the state at 2 ms
        plant.done.set_result(True)
        brake_answer(plant)
        assert (plant.k, plant.sim.t) == (1, pytest.approx(0.002))
    finally:
        plant.destroy_node()


def test_realtime_serializes_the_state_integrated_ahead_and_the_tick_sends_it(ros_context):
    """With the period integrated on the answer, its state's messages are serialized then
    too: the tick sends those bytes without serializing again, and they are the ones it
    would have made itself. When the tick has integrated more periods than that one (a
    catch-up), it sends the newest state's, not the prepared ones."""
    plant = PlantNode(context=ros_context, parameter_overrides=params(
        mode='realtime', duration=0.0, control_period=0.002))
    sent: list[bytes] = []
    made = []

    class Publisher:
        publish = sent.append

    real_messages = plant.state_messages

    def counted():
        made.append(plant.k)
        return real_messages()
    plant.state_messages = counted
    plant.pub_clock = plant.pub_odom = plant.pub_imu = plant.pub_joints = Publisher()
    try:
        plant._publish_and_wait()                        # the state at t = 0
        brake_answer(plant)                              # integrates to 2 ms, serializes
        assert made == [0, 1] and plant._prepared[0] == 1
        fresh = real_messages()
        sent.clear()
        plant._ahead = False
        plant._publish_and_wait()                        # the tick
        assert made == [0, 1] and sent == list(fresh)    # the prepared bytes, the same ones
        assert plant._prepared is None
        assert sent[0] == plant.enc_clock.encode(0, 2_000_000)

        brake_answer(plant)                              # integrates to 4 ms, serializes
        plant._ahead = False
        plant._apply_newest_torque()
        plant._step()                                    # a caught-up period: to 6 ms
        sent.clear()
        plant._publish_and_wait()
        assert made == [0, 1, 2, 3] and sent == list(real_messages())
        assert sent[0] == plant.enc_clock.encode(0, 6_000_000)
    finally:
        plant.destroy_node()


def test_realtime_refuses_answers_with_stamps_backwards_or_ahead(ros_context):
    plant = PlantNode(context=ros_context, parameter_overrides=params(mode='realtime', duration=0.0))
    try:
        plant._awaiting = 5_000_000                   # the last state published: t = 5 ms
        brake_answer(plant, [10.0, 0.0, 0.0, 0.0], ns=5_000_000)
        assert plant._newest == (10.0, 0.0, 0.0, 0.0)
        brake_answer(plant, [20.0, 0.0, 0.0, 0.0], ns=4_000_000)  # backwards: refused
        brake_answer(plant, [30.0, 0.0, 0.0, 0.0], ns=9_000_000)  # ahead of the state: refused
        assert plant._newest == (10.0, 0.0, 0.0, 0.0)
        assert plant.rejected == 2
    finally:
        plant.destroy_node()


def test_names_the_node_does_not_declare_are_found_and_warned_about(domain_id, tmp_path, capfd):
    """ROS ignores a value for a name nobody declares; the stack names it (a misspelt gain
    would otherwise keep its default without a word). Both ways rcl passes values are seen:
    -p, and a parameter file for /** and for the node's own name."""
    import rclpy

    from vsc_plant.ros_common import undeclared_overrides, unknown_parameter_names, warn_undeclared
    from vsc_controller.node import ControllerNode
    params_file = tmp_path / 'p.yaml'
    params_file.write_text('/**:\n  ros__parameters:\n    steer.amplitud: 1.0\n'
                           'plant:\n  ros__parameters:\n    vehicle.mas: 1500.0\n'
                           '    lyapunov.d_r: 2.0e+5\n')
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=domain_id, args=[
        '--ros-args', '-p', 'nosuch:=1', '-p', 'dt:=0.001', '--params-file', str(params_file)])
    nodes = []
    try:
        plant = PlantNode(context=ctx, parameter_overrides=params(autostart=False, typo_here=2))
        nodes.append(plant)
        controller = ControllerNode(context=ctx)
        nodes.append(controller)
        # declared names (dt, autostart) are not listed; lyapunov.d_r is the controller's name,
        # but in this file it is given to the plant only
        assert undeclared_overrides(plant) == ['lyapunov.d_r', 'nosuch', 'steer.amplitud',
                                               'typo_here', 'vehicle.mas']
        # -p and /** go to every node, a file's entry for 'plant' only to the plant; dt is the
        # plant's name, not the controller's
        assert undeclared_overrides(controller) == ['dt', 'nosuch', 'steer.amplitud']
        assert unknown_parameter_names(nodes) == ['lyapunov.d_r', 'nosuch', 'steer.amplitud',
                                                  'typo_here', 'vehicle.mas']
        capfd.readouterr()
        assert warn_undeclared(plant) == undeclared_overrides(plant)
        err = capfd.readouterr().err
        assert "not declared by node 'plant'" in err and 'vehicle.mas' in err, err
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)


def test_a_name_given_to_all_nodes_is_known_if_one_declares_it(domain_id):
    import rclpy

    from vsc_controller.node import ControllerNode
    from vsc_plant.ros_common import unknown_parameter_names
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=domain_id,
               args=['--ros-args', '-p', 'lyapunov.d_r:=2.0e5', '-p', 'vehicle.mass:=1225.888'])
    nodes = []
    try:
        nodes.append(PlantNode(context=ctx, parameter_overrides=params(autostart=False)))
        nodes.append(ControllerNode(context=ctx))
        assert unknown_parameter_names(nodes) == []
        assert unknown_parameter_names(nodes[:1]) == ['lyapunov.d_r']   # the plant alone
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)


def test_lockstep_refuses_an_answer_to_another_state_and_says_so(ros_context, capfd):
    """In lockstep an answer whose stamp is not the awaited state's is refused (it was
    counted without a word: a wrongly stamping allocator looked like a dead one), and the
    refusals of content and of stamps are throttled apart, so one does not hide the other."""
    plant = PlantNode(context=ros_context, parameter_overrides=params(duration=0.0))
    try:
        answer = JointState(name=list(itf.WHEELS), effort=[1.0] * 4)
        answer.header.stamp.nanosec = 4_000_000
        plant._awaiting = 5_000_000
        plant._on_brake(serialize_message(JointState(name=['wheel_xx'], effort=[1.0])))
        plant._on_brake(serialize_message(answer))
        assert plant.rejected == 2
        err = capfd.readouterr().err
        assert 'unknown wheel name' in err
        assert ('stamp 0.004 s does not answer the state awaited (the state of 0.005 s)'
                in err)
    finally:
        plant.destroy_node()


def test_periods_between_counts_the_ticks_a_late_one_dropped():
    """rcl's timer sets its next call to the next period still ahead: a next call one period
    after the last is no drop, 3.4 periods after it is two dropped ticks (rounded to the
    grid), and a reading split by preemption (0 or less) still counts the tick itself."""
    period = 1_000_000
    assert periods_between(5 * period, 4 * period, period) == 1
    assert periods_between(4 * period + 3_400_000, 4 * period, period) == 3
    assert periods_between(4 * period + 3_600_000, 4 * period, period) == 4
    assert periods_between(4 * period, 4 * period, period) == 1
    assert periods_between(3 * period, 4 * period, period) == 1
