"""vsc_replay on ROS: a replay into a test subscriber, and the controller regression.

One short closed-loop bag is made per module (1.5 s, tuned gains; the step steer starts at
1 s, so the last 0.5 s has braking). Recorded facts are read back with rosbags, a reader
that the replay code does not use. Every rclpy context is on a private domain.
"""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip('rclpy')
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile,  # noqa: E402
                       ReliabilityPolicy)
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402

from vsc_bringup import replay  # noqa: E402
from vsc_bringup.bag.writer import BagWriter  # noqa: E402
from vsc_bringup.run import run_scenario  # noqa: E402
from vsc_plant import interface as itf  # noqa: E402
from vsc_plant.ros_common import make_executor  # noqa: E402

DURATION = 1.5
NS = 1_000_000_000
KEEP_ALL = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def new_domain(config) -> int:
    """A fresh domain id from the suite's allocator (test/conftest.py: next_domain_id).

    Looked up through the plugin manager: ``from conftest import ...`` gets whichever
    conftest module was imported last.
    """
    for plugin in config.pluginmanager.get_plugins():
        allocate = getattr(plugin, 'next_domain_id', None)
        if callable(allocate):
            return allocate()
    raise RuntimeError('test/conftest.py (next_domain_id) not loaded')


def rosbags_raw(bag):
    """{topic: [(log_time_ns, raw bytes), ...]} in log-time order, read by rosbags."""
    from pathlib import Path

    from rosbags.highlevel import AnyReader

    out: dict[str, list[tuple[int, bytes]]] = {}
    with AnyReader([Path(bag)]) as reader:
        for conn, timestamp, raw in reader.messages():
            out.setdefault(conn.topic, []).append((timestamp, bytes(raw)))
    return {t: sorted(v, key=lambda x: x[0]) for t, v in out.items()}


def rosbags_decoded(bag, topics):
    from pathlib import Path

    from rosbags.highlevel import AnyReader

    out: dict[str, list] = {t: [] for t in topics}
    with AnyReader([Path(bag)]) as reader:
        conns = [c for c in reader.connections if c.topic in topics]
        for conn, timestamp, raw in reader.messages(connections=conns):
            out[conn.topic].append((timestamp, reader.deserialize(raw, conn.msgtype)))
    return {t: sorted(v, key=lambda x: x[0]) for t, v in out.items()}


@pytest.fixture(scope='module')
def bag(request, tmp_path_factory):
    path = tmp_path_factory.mktemp('replay') / 'loop'
    result = run_scenario(['--duration', str(DURATION), '--gains', 'tuned', '--bag', str(path),
                           '--progress', '0', '--domain-id', str(new_domain(request.config))])
    assert result.ok, result.summary()
    return path


@pytest.fixture(scope='module')
def recorded(bag):
    return rosbags_raw(bag)


class Listener:
    """Raw subscriptions in a private context; records bytes and wall receive times."""

    def __init__(self, context, topics, types, qos=KEEP_ALL):
        self.node = rclpy.node.Node('replay_listener', context=context)
        self.got = {t: [] for t in topics}
        self.times: list[float] = []
        for t in topics:
            self.node.create_subscription(types[t], t, self._cb(t), qos, raw=True)
        self.ex = make_executor(context, 'events')
        self.ex.add_node(self.node)

    def _cb(self, topic):
        def cb(data):
            self.times.append(time.monotonic())
            self.got[topic].append(bytes(data))
        return cb

    def run(self, proc, expect=None, timeout=60.0, tail=3.0):
        """Spin until the process ended and (if given) ``expect`` counts arrived, at most
        ``tail`` s after the end."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.ex.spin_once(timeout_sec=0.02)
            if proc.poll() is not None:
                deadline = min(deadline, time.monotonic() + tail)
                if expect is None or all(len(self.got[t]) >= n for t, n in expect.items()):
                    break
        end = time.monotonic() + 0.2
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.02)
        out, err = proc.communicate(timeout=30)
        return proc.returncode, out, err

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()


def start_replay(env, *args):
    # SIGINT as an interactive shell leaves it (a non-interactive parent may ignore it)
    return subprocess.Popen([sys.executable, '-m', 'vsc_bringup.replay', *map(str, args)],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def message_types():
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu
    return {itf.CLOCK: Clock, itf.ODOM: Odometry, itf.WRENCH: WrenchStamped, itf.IMU: Imu}


# ------------------------------------------------------------------------------ replay

def test_replay_delivers_the_chosen_topics_in_order_at_twice_the_speed(
        bag, recorded, ros_context, ros_env, domain_id):
    types = message_types()
    chosen = [itf.ODOM, itf.WRENCH]
    listener = Listener(ros_context, [itf.CLOCK, *chosen, itf.IMU], types)
    try:
        # The recorded keep-last 10 loses messages whenever this process falls 5 ms behind
        # (2 kHz), which a loaded machine does; a deep history makes the check exact.
        proc = start_replay(ros_env, bag, '--topics', *chosen, '--rate', 2, '--depth', 2000,
                            '--domain-id', domain_id)
        expect = {t: len(recorded[t]) for t in (itf.CLOCK, *chosen)}
        rc, out, err = listener.run(proc, expect)
    finally:
        listener.close()
    assert rc == 0, err
    # every message of the chosen topics (and /clock, added by default), byte for byte, in
    # recorded order; nothing of the topics not chosen
    for topic in (itf.CLOCK, *chosen):
        assert listener.got[topic] == [raw for _, raw in recorded[topic]], topic
    assert listener.got[itf.IMU] == []
    # the stamps inside the delivered messages are the recorded log times
    for topic in chosen:
        stamps = [replay.stamp_ns(deserialize_message(raw, types[topic]))
                  for raw in listener.got[topic]]
        assert stamps == [t for t, _ in recorded[topic]]
    assert recorded[itf.ODOM][-1][0] - recorded[itf.ODOM][0][0] == round(DURATION * NS)
    # rate 2: about half the recorded span from the first to the last delivery
    span = (listener.times[-1] - listener.times[0]) / DURATION
    assert 0.3 < span < 0.8, span


def test_no_clock_as_fast_as_possible_keeping_all(bag, recorded, ros_context, ros_env,
                                                  domain_id):
    # --rate 0 outruns a Python subscriber; with --depth 0 (keep all) nothing is lost
    types = message_types()
    listener = Listener(ros_context, [itf.CLOCK, itf.ODOM], types)
    try:
        proc = start_replay(ros_env, bag, '--topics', itf.ODOM, '--no-clock', '--rate', 0,
                            '--depth', 0, '--domain-id', domain_id)
        rc, out, err = listener.run(proc, {itf.ODOM: len(recorded[itf.ODOM])})
    finally:
        listener.close()
    assert rc == 0, err
    assert listener.got[itf.CLOCK] == []
    assert listener.got[itf.ODOM] == [raw for _, raw in recorded[itf.ODOM]]


def test_loop_plays_again_until_sigint_and_exits_0(bag, recorded, ros_context, ros_env,
                                                    domain_id):
    types = message_types()
    one_pass = [raw for _, raw in recorded[itf.ODOM]]
    listener = Listener(ros_context, [itf.ODOM], types)
    try:
        proc = start_replay(ros_env, bag, '--topics', itf.ODOM, '--no-clock', '--loop',
                            '--rate', 4, '--domain-id', domain_id)
        deadline = time.monotonic() + 60
        while (time.monotonic() < deadline and proc.poll() is None
               and len(listener.got[itf.ODOM]) < len(one_pass) + 100):
            listener.ex.spin_once(timeout_sec=0.02)
        proc.send_signal(signal.SIGINT)
        rc, out, err = listener.run(proc)
    finally:
        listener.close()
    got = listener.got[itf.ODOM]
    assert len(got) >= len(one_pass) + 100, err
    assert rc == 0, err
    assert got[:len(one_pass)] == one_pass
    assert got[len(one_pass):len(one_pass) + 100] == one_pass[:100]   # from the start again


def test_a_controller_answers_a_looped_replay_again_from_its_initial_state(
        bag, recorded, ros_context, ros_env, domain_id):
    """``controller`` running, the bag's plant topics played twice (``--loop``): the second
    pass is a new run for the controller (its states go back in time), so it starts from its
    initial estimates and answers the pass's first states with the bytes it answered the run
    with. Before the new-run rule it dropped every state of the second pass as late.

    The controller's queues are keep-last 10, so a stall of this process longer than 10
    played periods loses a state (and changes the answers after it): the bag is played at a
    quarter of its speed (10 periods are then 40 ms), and only the first 50 answers of the
    second pass are compared, so a state lost in the first pass does not matter."""
    from sensor_msgs.msg import JointState

    from vsc_controller.node import ControllerNode
    from vsc_plant import wire

    types = {**message_types(), itf.JOINT_STATES: JointState}
    wrenches = [raw for _, raw in recorded[itf.WRENCH]]
    assert len(wrenches) == len(recorded[itf.ODOM])
    listener = Listener(ros_context, [itf.WRENCH], types)
    ctl = ControllerNode(context=ros_context)     # defaults: the bag's tuned gains, sedan
    listener.ex.add_node(ctl)
    got = listener.got[itf.WRENCH]
    scan = {'seen': 0, 'last': -1, 'split': None}

    def second_pass() -> int | None:
        """Index of the first answer stamped before the one before it (scanned once each)."""
        while scan['split'] is None and scan['seen'] < len(got):
            ns = wire.stamp_ns(wire.decode_wrench(got[scan['seen']])[0])
            if ns < scan['last']:
                scan['split'] = scan['seen']
            scan['last'] = ns
            scan['seen'] += 1
        return scan['split']

    try:
        proc = start_replay(ros_env, bag, '--topics', itf.ODOM, itf.IMU, itf.JOINT_STATES,
                            '--loop', '--rate', 0.25, '--depth', 0, '--domain-id', domain_id)
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and proc.poll() is None and (
                second_pass() is None or len(got) < scan['split'] + 50):
            listener.ex.spin_once(timeout_sec=0.02)
        proc.send_signal(signal.SIGINT)
        rc, out, err = listener.run(proc)
    finally:
        listener.ex.remove_node(ctl)
        ctl.destroy_node()
        listener.close()
    assert rc == 0, err
    split = second_pass()
    assert split is not None, (len(got), ctl.counts, ctl.dropped)
    assert got[split:split + 50] == wrenches[:50]
    assert ctl.counts['new_run'] == 1


def test_recorded_qos_is_offered_and_a_changed_type_hash_is_reported(
        tmp_path, ros_context, ros_env, domain_id):
    from nav_msgs.msg import Odometry

    from vsc_bringup.bag.schema import type_hash

    # a bag whose odometry was offered best effort + transient local, history unknown/0
    # (as Jazzy records it), with a type hash that is not the local one
    offered = {'history': 'unknown', 'depth': 0, 'reliability': 'best_effort',
               'durability': 'transient_local', 'liveliness': 'automatic'}
    wrong = 'RIHS01_' + 'ab' * 32
    assert wrong != type_hash('nav_msgs/msg/Odometry')
    path = tmp_path / 'qos'
    with BagWriter(path) as w:
        w.add_topic(itf.ODOM, 'nav_msgs/msg/Odometry', [offered], type_hash=wrong)
        for k in range(8):                         # 8 messages, 0.2 s apart
            m = Odometry()
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 200_000_000, NS)
            m.twist.twist.angular.z = 0.1 * k
            w.write(itf.ODOM, serialize_message(m), k * 200_000_000)
    node = rclpy.node.Node('qos_probe', context=ros_context)
    got = []
    node.create_subscription(Odometry, itf.ODOM, got.append,
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    ex = make_executor(ros_context, 'events')
    ex.add_node(node)
    offered_qos = None
    try:
        proc = start_replay(ros_env, path, '--domain-id', domain_id, '--rate', 4)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and proc.poll() is None:
            ex.spin_once(timeout_sec=0.02)
            if got and offered_qos is None:
                infos = node.get_publishers_info_by_topic(itf.ODOM)
                if infos:
                    offered_qos = infos[0].qos_profile
        out, err = proc.communicate(timeout=30)
    finally:
        ex.shutdown()
        node.destroy_node()
    assert proc.returncode == 0, err
    # best effort may drop some (the last one races the process exit): what arrives is
    # recorded content, in recorded order
    values = [round(m.twist.twist.angular.z, 6) for m in got]
    assert values, 'nothing delivered'
    assert values == sorted(set(values))
    assert set(values) <= {round(0.1 * k, 6) for k in range(8)}
    assert offered_qos is not None
    assert offered_qos.reliability == ReliabilityPolicy.BEST_EFFORT
    assert offered_qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert itf.ODOM in err and wrong in err and 'type hash' in err


# -------------------------------------------------------------------------- regression

def run_main(args, capfd):
    status = replay.main([str(a) for a in args])
    return status, capfd.readouterr()


def test_regression_with_the_bags_parameters_reproduces_the_recording(
        bag, tmp_path, domain_id, capfd):
    report = tmp_path / 'r.json'
    status, cap = run_main([bag, '--regression', '--domain-id', domain_id, '--json', report],
                           capfd)
    result = json.loads(report.read_text())
    assert status == 0, cap.out + cap.err
    assert result['ok'] and result['failed'] == [] and result['changes'] == []
    # every recorded answer was compared (counts from the independent reader)
    counts = {t: len(v) for t, v in rosbags_raw(bag).items()}
    rows = {r['signal']: r for r in result['signals']}
    assert set(rows) == set(replay.SIGNAL_TOPIC)
    for name, row in rows.items():
        assert row['compared'] == counts[replay.SIGNAL_TOPIC[name]], name
        assert row['missing'] == row['extra'] == 0
        # the stated tolerance: the same code on bit-identical inputs (measured: exactly 0)
        assert row['max_abs'] <= 1e-9, name
    assert result['steps'] == result['answered'] == counts[itf.ODOM]
    assert 'REPRODUCED' in cap.out


def test_regression_with_a_changed_yaw_gain_fails_and_names_what_changed(
        bag, tmp_path, domain_id, capfd):
    report = tmp_path / 'r.json'
    status, cap = run_main([bag, '--regression', '--domain-id', domain_id, '--json', report,
                            '-p', 'lyapunov.d_r:=2e5'], capfd)
    assert status == 1, cap.out + cap.err
    result = json.loads(report.read_text())
    rows = {r['signal']: r for r in result['signals']}
    assert 'controller: lyapunov.d_r: 100000.0 -> 200000.0' in result['changes']
    # Eq. 16: Ur = I_z r_d_dot + H p^ - D22 (r - r_d). The reference and the adaptation
    # (eq. 22) do not involve D22, and the states are the recorded ones, so only Ur and
    # what the allocator makes of it change; the change of Ur is -(2e5 - 1e5)(r - r_d).
    assert 'wrench.torque.z' in result['failed']
    assert any(s.startswith(('brake_torque.', 'yaw_moment.')) for s in result['failed'])
    for name in ('wrench.force.y', 'reference.linear.y', 'reference.angular.z',
                 'estimate.x', 'estimate.y', 'estimate.z', 'yaw_moment.z'):
        assert rows[name]['ok'] and rows[name]['max_abs'] == 0.0, name
    data = rosbags_decoded(bag, [itf.ODOM, itf.REFERENCE])
    r = {t: m.twist.twist.angular.z for t, m in data[itf.ODOM]}
    r_d = {t: m.twist.angular.z for t, m in data[itf.REFERENCE]}
    expected = {t: abs(1e5 * (r[t] - r_d[t])) for t in r}
    t_max = max(expected, key=expected.get)
    ur = rows['wrench.torque.z']
    assert ur['max_abs'] == pytest.approx(expected[t_max], rel=1e-9)
    assert ur['max_abs_stamp_ns'] == t_max
    # the table names the changed signals
    line = next(x for x in cap.out.splitlines() if x.startswith('wrench.torque.z'))
    assert 'DIFFERS' in line
    assert 'DIFFERENT:' in cap.out and 'wrench.torque.z' in cap.out.split('DIFFERENT:')[1]


def test_regression_layers_a_parameter_file_under_the_overrides(bag, tmp_path, domain_id,
                                                                capfd):
    # the file changes D22, the -p override puts the bag's value back: reproduced again
    params = tmp_path / 'gain.yaml'
    params.write_text('/**:\n  ros__parameters:\n    lyapunov:\n      d_r: 3.0e+5\n')
    status, cap = run_main([bag, '--regression', '--domain-id', domain_id,
                            '--controller-params', params, '-p', 'lyapunov.d_r:=100000'],
                           capfd)
    assert status == 0, cap.out + cap.err
    status, cap = run_main([bag, '--regression', '--domain-id', domain_id,
                            '-p', 'lyapunov.no_such_gain:=1'], capfd)
    assert status == 2 and 'lyapunov.no_such_gain' in cap.err


def test_regression_names_a_stored_parameter_no_node_declares_now(
        bag, tmp_path, domain_id, capfd, monkeypatch):
    """A parameter renamed since the recording: its stored value cannot be applied, so the
    report must not say "parameters: the bag's own" (it did, and ran with the default)."""
    real = replay.read_run_parameters

    def renamed(path):
        stored = real(path)
        stored['controller']['lyapunov.d_yaw'] = stored['controller'].pop('lyapunov.d_r')
        return stored
    monkeypatch.setattr(replay, 'read_run_parameters', renamed)
    report = tmp_path / 'r.json'
    status, cap = run_main([bag, '--regression', '--domain-id', domain_id, '--json', report],
                           capfd)
    result = json.loads(report.read_text())
    assert any(c.startswith('controller:lyapunov.d_yaw = 100000.0 stored, not applied')
               for c in result['changes']), result['changes']
    assert 'declared by no node now' in cap.err
    assert "parameters: the bag's own" not in cap.out


def test_a_run_time_parameter_change_is_recorded_and_replayed(tmp_path, ros_env, domain_id,
                                                              capfd, monkeypatch):
    """A review's finding: a parameter set while vsc_run ran was not in the bag, so the bag
    did not say how the run was made and its regression said DIFFERENT. Now the recorder
    takes /parameter_events and the regression applies the recorded change at its time:
    REPRODUCED, bit for bit; without applying it the same bag differs."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'robustness'))
    from test_kill import Lines
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    bag = tmp_path / 'changed'
    proc = subprocess.Popen([sys.executable, '-m', 'vsc_bringup.run', '--processes',
                             '--gains', 'tuned', '--duration', '3', '--bag', str(bag),
                             '--progress', '0.2'], env=ros_env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    lines, out = Lines(proc.stderr), Lines(proc.stdout)
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    try:
        i = lines.wait('states recorded', 60.0)
        while int(lines.lines[i].split()[0]) < 1200:          # 1.2 s of the 3 s run
            i = lines.wait('states recorded', 60.0, after=i)
        node = rclpy.create_node('setter', context=ctx)
        client = node.create_client(SetParameters, '/controller/set_parameters')
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(SetParameters.Request(parameters=[
            Parameter('controller.min_speed', value=100.0).to_parameter_msg()]))
        ex = make_executor(ctx)
        ex.add_node(node)
        ex.spin_until_future_complete(future, timeout_sec=10.0)
        assert future.result().results[0].successful
        ex.shutdown()
        node.destroy_node()
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
        rclpy.try_shutdown(context=ctx)
    assert 'run completed' in out.text(), '\n'.join(lines.lines[-20:])
    # (a node's own use_sim_time, set as it starts, may be recorded too: before the first
    # state, so not a run-time change, and not applied)
    changes = [c for c in replay.recorded_parameter_changes(bag) if c[2] != 'use_sim_time']
    assert [(node, name, value) for _t, node, name, value in changes] == [
        ('controller', 'controller.min_speed', 100.0)]
    assert 1.2 <= changes[0][0] / 1e9 < 3.0
    status, cap = run_main([bag, '--regression', '--domain-id', domain_id], capfd)
    assert status == 0, cap.out + cap.err
    applied = cap.out.split('applied before the first state stamped after each:\n')[1]
    assert applied.startswith('  controller: controller.min_speed = 100.0 at')
    assert 'use_sim_time' not in cap.out and 'REPRODUCED' in cap.out
    monkeypatch.setattr(replay, 'recorded_parameter_changes', lambda bag: [])
    status, cap = run_main([bag, '--regression', '--domain-id', domain_id], capfd)
    assert status == 1 and 'DIFFERENT' in cap.out
