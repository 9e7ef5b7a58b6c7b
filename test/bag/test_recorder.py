"""The Recorder node: records what is published, survives SIGKILL, closes on SIGINT/SIGTERM.

Every wait is bounded; no assertion is about timing.
"""
from __future__ import annotations

import os
import queue
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip('rclpy')
from builtin_interfaces.msg import Time  # noqa: E402
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from mcap.reader import NonSeekingReader, make_reader  # noqa: E402
from rclpy.task import Future  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from bagcheck import check_mcap  # noqa: E402
from vsc_bringup.bag import BagFolderError  # noqa: E402
from vsc_bringup.bag.reader import read_run_parameters, read_with_rosbags  # noqa: E402
from vsc_bringup.bag.recover import recover  # noqa: E402
from vsc_bringup.bag.writer import header_stamp_ns  # noqa: E402
from vsc_bringup.recorder import DEFAULT_TOPICS, Recorder, message_class  # noqa: E402
from vsc_plant import interface  # noqa: E402
from vsc_plant.ros_common import STREAM_QOS, make_executor  # noqa: E402

HERE = Path(__file__).resolve().parent
ROUNDS = 20
T0_NS = 5_000_000_000
PRIME = -1          # index of the priming messages (stamped 1 ms before T0)


def spin_until(executor, predicate, timeout_s: float, what: str) -> None:
    """Spin in short slices until predicate() holds; fail (not a timing check) if it never does."""
    deadline = time.monotonic() + timeout_s
    never = Future()
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f'gave up waiting for {what} after {timeout_s} s')
        executor.spin_until_future_complete(never, timeout_sec=0.02)


def stamped(type_name: str, i: int):
    """A message of the type with stamp T0 + i ms and a value that identifies i."""
    t = T0_NS + i * 1_000_000
    stamp = Time(sec=t // 1_000_000_000, nanosec=t % 1_000_000_000)
    msg = message_class(type_name)()
    if type_name == 'rosgraph_msgs/msg/Clock':
        msg.clock = stamp
        return msg, t
    if type_name == 'rcl_interfaces/msg/ParameterEvent':
        msg.stamp, msg.node = stamp, f'/node_{i}'
        return msg, t
    msg.header.stamp = stamp
    if type_name == 'nav_msgs/msg/Odometry':
        msg.pose.pose.position.x = float(i)
    elif type_name == 'sensor_msgs/msg/Imu':
        msg.angular_velocity.z = float(i)
    elif type_name == 'sensor_msgs/msg/JointState':
        msg.name = list(interface.WHEELS)
        msg.position = [0.0] * 4
        msg.velocity = [float(i)] * 4
        msg.effort = [2.0 * i] * 4
    elif type_name == 'geometry_msgs/msg/WrenchStamped':
        msg.wrench.torque.z = float(i)
    elif type_name == 'geometry_msgs/msg/TwistStamped':
        msg.twist.angular.z = float(i)
    elif type_name == 'geometry_msgs/msg/Vector3Stamped':
        msg.vector.x = float(i)
    elif type_name == 'diagnostic_msgs/msg/DiagnosticArray':
        msg.status = [DiagnosticStatus(name='plant', message=str(i))]
    return msg, t


def value(type_name: str, msg) -> float:
    """The identifying value of a deserialized (rosbags) message."""
    if type_name == 'nav_msgs/msg/Odometry':
        return msg.pose.pose.position.x
    if type_name == 'sensor_msgs/msg/Imu':
        return msg.angular_velocity.z
    if type_name == 'sensor_msgs/msg/JointState':
        return msg.velocity[0]
    if type_name == 'geometry_msgs/msg/WrenchStamped':
        return msg.wrench.torque.z
    if type_name == 'geometry_msgs/msg/TwistStamped':
        return msg.twist.angular.z
    if type_name == 'geometry_msgs/msg/Vector3Stamped':
        return msg.vector.x
    if type_name == 'diagnostic_msgs/msg/DiagnosticArray':
        return float(msg.status[0].message)
    if type_name == 'rcl_interfaces/msg/ParameterEvent':
        return float(msg.node.removeprefix('/node_'))
    clock = msg.clock
    return (clock.sec * 10**9 + clock.nanosec - T0_NS) / 1e6


def test_recorder_records_what_was_published(ros_context, tmp_path):
    params = {'plant': {'mass': 1500.0, 'preset': 'sedan'}, 'controller': {'k': [1, 2]}}
    executor = make_executor(ros_context)
    recorder = Recorder(bag_dir=tmp_path / 'run', context=ros_context,
                        parameters_to_store=params)
    feeder = rclpy.create_node('feeder', context=ros_context)
    pubs = {name: feeder.create_publisher(message_class(t), name, STREAM_QOS)
            for name, t in DEFAULT_TOPICS.items()}
    executor.add_node(recorder)
    executor.add_node(feeder)
    try:
        spin_until(executor, lambda: all(p.get_subscription_count() for p in pubs.values()),
                   20.0, 'the recorder to match every publisher')
        for i in range(ROUNDS):
            for name, pub in pubs.items():
                pub.publish(stamped(DEFAULT_TOPICS[name], i)[0])
            spin_until(executor, lambda: recorder.message_count >= (i + 1) * len(pubs),
                       20.0, f'round {i} to be recorded {recorder.counts}')
        counts = recorder.close()
    finally:
        executor.shutdown(timeout_sec=1.0)
        recorder.destroy_node()
        feeder.destroy_node()
    # /parameter_events also carries the declarations of the feeder node made after the
    # recorder (its use_sim_time, ...): only the test's own events are compared
    events = interface.PARAMETER_EVENTS
    assert counts[events] >= ROUNDS
    assert counts == {name: ROUNDS if name != events else counts[events] for name in DEFAULT_TOPICS}
    # (every event is filed at the last stamp recorded, by rule, not as a fallback: a node's
    # events can carry its wall clock; here the round's stamp, its other topics taken first)
    assert recorder.fallback_counts == {name: 0 for name in DEFAULT_TOPICS}
    from vsc_bringup.bag.reader import read_metadata_yaml
    span = read_metadata_yaml(tmp_path / 'run')['duration']['nanoseconds']
    assert span == (ROUNDS - 1) * 1_000_000     # the rounds' stamps; no event's wall clock

    got = read_with_rosbags(tmp_path / 'run')
    assert set(got) == set(DEFAULT_TOPICS)
    got[events] = [(t, m) for t, m in got[events] if m.node.startswith('/node_')]
    for name, type_name in DEFAULT_TOPICS.items():
        items = got[name]
        assert [t for t, _ in items] == [stamped(type_name, i)[1] for i in range(ROUNDS)], name
        assert [value(type_name, m) for _, m in items] == [float(i) for i in range(ROUNDS)], name
    assert read_run_parameters(tmp_path / 'run') == params
    check_mcap(str(tmp_path / 'run' / 'run_0.mcap'))


def publish_timed(pub, msg) -> tuple[int, int]:
    """Publish; the system time [ns] just before and just after."""
    before = time.time_ns()
    pub.publish(msg)
    return before, time.time_ns()


def test_messages_wait_for_a_poll_and_close_records_the_rest(ros_context, tmp_path):
    """The recorder takes its messages when polled (its timer, vsc_run after each answer),
    never through the executor: with the timer an hour away, nothing is recorded while the
    executor spins; poll() then records each message once, and close() what came after."""
    executor = make_executor(ros_context)
    recorder = Recorder({interface.ODOM: 'nav_msgs/msg/Odometry'}, bag_dir=tmp_path / 'run',
                        context=ros_context, poll_period_s=3600.0)
    feeder = rclpy.create_node('feeder', context=ros_context)
    pub = feeder.create_publisher(message_class('nav_msgs/msg/Odometry'), interface.ODOM,
                                  STREAM_QOS)
    seen: list[bytes] = []
    feeder.create_subscription(message_class('nav_msgs/msg/Odometry'), interface.ODOM,
                               seen.append, STREAM_QOS, raw=True)
    executor.add_node(recorder)
    executor.add_node(feeder)
    try:
        spin_until(executor, lambda: pub.get_subscription_count() == 2, 20.0, 'the match')
        assert [s.topic_name for s in recorder.recorded_subscriptions] == [interface.ODOM]
        wall: dict[int, tuple[int, int]] = {}      # i -> system time before, after publishing
        for i in range(5):
            wall[i] = publish_timed(pub, stamped('nav_msgs/msg/Odometry', i)[0])
        deadline = time.monotonic() + 20.0
        taken = 0
        while taken < 5 and time.monotonic() < deadline:
            executor.spin_until_future_complete(Future(), timeout_sec=0.02)
            assert recorder.message_count == taken     # only poll() records
            taken += recorder.poll()
        assert taken == 5 and recorder.poll() == 0
        assert recorder.source_time_span(interface.CLOCK) is None     # not recorded at all
        assert recorder.end_messages(interface.CLOCK) is None
        for i in range(5, 8):
            time.sleep(0.005)          # a source timestamp tells its message from the others'
            wall[i] = publish_timed(pub, stamped('nav_msgs/msg/Odometry', i)[0])
        # once a second subscriber in this process has them, so has the recorder's queue
        spin_until(executor, lambda: len(seen) == 8, 20.0, 'the probe to hear all eight')
        counts = recorder.close()
        assert recorder.poll() == 0                    # closed: nothing more
    finally:
        executor.shutdown(timeout_sec=1.0)
        recorder.destroy_node()
        feeder.destroy_node()
    assert counts == {interface.ODOM: 8}
    # the span is that of the first message of the first poll and the last of the last poll
    first, last = recorder.source_time_span(interface.ODOM)
    assert wall[0][0] <= first <= wall[0][1]
    assert wall[7][0] <= last <= wall[7][1]
    # and so are the messages kept: the first and the last, as bytes
    ends = recorder.end_messages(interface.ODOM)
    assert [header_stamp_ns(m) for m in ends] == [T0_NS, T0_NS + 7_000_000]
    got = read_with_rosbags(tmp_path / 'run')[interface.ODOM]
    assert [value('nav_msgs/msg/Odometry', m) for _, m in got] == [float(i) for i in range(8)]


def record_text_and_odometry(ros_context, tmp_path, publish
                             ) -> tuple[list[tuple[str, int]], dict[str, int]]:
    """A recorder of a std_msgs/String topic and the odometry; ``publish(spin, text, odom)``
    publishes (``spin(n, what)`` waits until n messages are recorded). Returns the recorded
    (topic, log time) pairs in file order and the fallback counts; the recorder is closed."""
    topics = {'/test/text': 'std_msgs/msg/String', interface.ODOM: 'nav_msgs/msg/Odometry'}
    executor = make_executor(ros_context)
    recorder = Recorder(topics, bag_dir=tmp_path / 'run', context=ros_context)
    feeder = rclpy.create_node('feeder', context=ros_context)
    text = feeder.create_publisher(String, '/test/text', STREAM_QOS)
    odom = feeder.create_publisher(message_class('nav_msgs/msg/Odometry'), interface.ODOM,
                                   STREAM_QOS)
    executor.add_node(recorder)
    executor.add_node(feeder)

    def spin(n: int, what: str) -> None:
        spin_until(executor, lambda: recorder.message_count == n, 20.0, what)

    try:
        spin_until(executor, lambda: text.get_subscription_count() and
                   odom.get_subscription_count(), 20.0, 'the recorder to match')
        publish(spin, text, odom)
        recorder.close()
    finally:
        executor.shutdown(timeout_sec=1.0)
        recorder.destroy_node()
        feeder.destroy_node()
    with open(tmp_path / 'run' / 'run_0.mcap', 'rb') as stream:
        times = [(c.topic, m.log_time) for _s, c, m in make_reader(stream).iter_messages()]
    return times, recorder.fallback_counts


def test_unstamped_or_malformed_messages_use_the_recorder_clock(ros_context, tmp_path):
    def publish(spin, text, odom):
        text.publish(String(data='abc'))          # bytes 4..12 would read as 4 s + 6.5 ms
        odom.publish(b'\x00\x03\x00\x00' + bytes(16))   # PL_CDR_LE: not a plain stamp
        odom.publish(b'\x00\x01\x00\x00\x01')          # too short
        spin(3, 'three messages')

    before = time.time_ns()
    times, fallbacks = record_text_and_odometry(ros_context, tmp_path, publish)
    after = time.time_ns()
    assert fallbacks == {'/test/text': 1, interface.ODOM: 2}
    assert len(times) == 3 and all(before <= t <= after for _topic, t in times)


def test_an_unstamped_message_after_stamped_ones_takes_the_last_stamp(ros_context, tmp_path):
    """Once a stamped message is recorded, an unstamped one is filed at the last stamp, on the
    bag's (simulation) time axis; the recorder's wall clock would make a bag that starts at
    0 s decades long."""
    msg, t = stamped('nav_msgs/msg/Odometry', 3)

    def publish(spin, text, odom):
        odom.publish(msg)
        spin(1, 'the odometry')
        text.publish(String(data='abc'))
        spin(2, 'the text')

    times, fallbacks = record_text_and_odometry(ros_context, tmp_path, publish)
    assert fallbacks == {'/test/text': 1, interface.ODOM: 0}
    assert sorted(times) == [('/test/text', t), (interface.ODOM, t)]


def test_recorder_refuses_a_used_folder(ros_context, tmp_path):
    (tmp_path / 'run').mkdir()
    (tmp_path / 'run' / 'old_0.mcap').write_bytes(b'')
    with pytest.raises(BagFolderError, match='not empty'):
        Recorder(bag_dir=tmp_path / 'run', context=ros_context)


class LineReader:
    """Collects a child's stdout lines on a thread, so that reads can be bounded."""

    def __init__(self, stream) -> None:  # noqa: ANN001
        self.lines: queue.Queue[str | None] = queue.Queue()
        self._thread = threading.Thread(target=self._run, args=(stream,), daemon=True)
        self._thread.start()

    def _run(self, stream) -> None:  # noqa: ANN001
        for line in stream:
            self.lines.put(line.rstrip('\n'))
        self.lines.put(None)

    def get(self, timeout_s: float) -> str | None:
        try:
            return self.lines.get(timeout=timeout_s)
        except queue.Empty:
            return ''

    def drain(self, timeout_s: float = 10.0) -> list[str]:
        out = []
        self._thread.join(timeout_s)
        while True:
            try:
                line = self.lines.get_nowait()
            except queue.Empty:
                return out
            if line is not None:
                out.append(line)


def test_sigkill_leaves_a_file_recover_gets_every_flushed_message(ros_env, tmp_path):
    bag = tmp_path / 'killed'
    err = open(tmp_path / 'child.err', 'w')
    child = subprocess.Popen([sys.executable, str(HERE / 'recorder_child.py'), str(bag)],
                             env=ros_env, stdout=subprocess.PIPE, stderr=err, text=True)
    reader = LineReader(child.stdout)
    flushed = []
    try:
        deadline = time.monotonic() + 60.0
        while len([n for n in flushed if n > 0]) < 3:
            if time.monotonic() > deadline or child.poll() is not None:
                pytest.fail('child never flushed: ' + (tmp_path / 'child.err').read_text())
            line = reader.get(1.0)
            if line and line.startswith('FLUSHED '):
                flushed.append(int(line.split()[1]))
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=30)
        err.close()
    flushed += [int(line.split()[1]) for line in reader.drain() if line.startswith('FLUSHED ')]
    on_disk = max(flushed)
    assert child.returncode == -signal.SIGKILL
    assert not (bag / 'metadata.yaml').exists()

    report = recover(bag, tmp_path / 'fixed')
    assert not report.complete
    assert report.messages >= on_disk > 0
    check_mcap(str(tmp_path / 'fixed' / 'fixed_0.mcap'))
    got = read_with_rosbags(tmp_path / 'fixed')
    odom = got[interface.ODOM]
    xs = [m.pose.pose.position.x for _, m in odom]
    assert xs == sorted(set(xs))                            # in order, no duplicates
    assert [t for t, _ in odom] == [1_000_000_000 + int(x) * 1_000_000 for x in xs]
    for t, m in got[interface.CLOCK]:
        assert m.clock.sec * 10**9 + m.clock.nanosec == t
    assert read_run_parameters(tmp_path / 'fixed') == {'child': {'period_s': 0.002}}


def _streamed_count(path: Path, since_ns: int = 0) -> int:
    """Messages with a log time of at least since_ns already in a file still being written."""
    if not path.exists():
        return 0
    count = 0
    with open(path, 'rb') as stream:
        try:
            for _s, _c, message in NonSeekingReader(stream).iter_messages(log_time_order=False):
                count += message.log_time >= since_ns
        except Exception:  # noqa: BLE001 - the file is still being written
            pass
    return count


@pytest.mark.parametrize('signum', [signal.SIGTERM, signal.SIGINT])
def test_main_closes_the_bag_on_signal(ros_context, ros_env, tmp_path, signum):
    count = 30
    bag = tmp_path / 'run'
    (tmp_path / 'params.yaml').write_text('plant:\n  mass: 1500.0\n')
    err = open(tmp_path / 'child.err', 'w')
    child = subprocess.Popen(
        [sys.executable, '-m', 'vsc_bringup.recorder', '--bag', str(bag),
         '--topic', interface.ODOM, '--flush-period', '0.2',
         '--store-params', str(tmp_path / 'params.yaml')],
        env=ros_env, stdout=subprocess.DEVNULL, stderr=err)
    node = rclpy.create_node('feeder', context=ros_context)
    pub = node.create_publisher(message_class('nav_msgs/msg/Odometry'), interface.ODOM,
                                STREAM_QOS)
    try:
        deadline = time.monotonic() + 60.0
        while pub.get_subscription_count() == 0:
            if time.monotonic() > deadline or child.poll() is not None:
                pytest.fail('recorder never subscribed: ' + (tmp_path / 'child.err').read_text())
            time.sleep(0.05)
        # The publisher can see the recorder matched before the recorder has matched the
        # publisher, and a volatile reader drops what comes in between (eProsima/Fast-DDS#2641;
        # once, in CI, a whole first batch). So prime, stamped before T0, until a message is
        # in the file: from then on the link is matched both ways.
        deadline = time.monotonic() + 60.0
        while _streamed_count(bag / 'run_0.mcap') == 0:
            if time.monotonic() > deadline:
                pytest.fail('no priming message reached the file')
            pub.publish(stamped('nav_msgs/msg/Odometry', PRIME)[0])
            time.sleep(0.25)
        # Batches no larger than the QoS depth (10), each seen in the file (the child
        # flushes every 0.2 s) before the next: nothing can be overwritten in a history.
        for first in range(0, count, 10):
            for i in range(first, first + 10):
                pub.publish(stamped('nav_msgs/msg/Odometry', i)[0])
            deadline = time.monotonic() + 60.0
            while _streamed_count(bag / 'run_0.mcap', since_ns=T0_NS) < first + 10:
                if time.monotonic() > deadline:
                    pytest.fail('messages never reached the file')
                time.sleep(0.05)
        child.send_signal(signum)
        assert child.wait(timeout=60) == 0, (tmp_path / 'child.err').read_text()
    finally:
        if child.poll() is None:
            child.kill()
            child.wait(timeout=30)
        err.close()
        node.destroy_node()
    assert (bag / 'metadata.yaml').is_file()
    check_mcap(str(bag / 'run_0.mcap'))
    got = read_with_rosbags(bag)
    xs = [m.pose.pose.position.x for _, m in got[interface.ODOM]]
    primes = len(xs) - count
    assert primes >= 1
    assert xs == [float(PRIME)] * primes + [float(i) for i in range(count)]
    assert read_run_parameters(bag) == {'plant': {'mass': 1500.0}}
    assert f'{interface.ODOM}: {primes + count}' in (tmp_path / 'child.err').read_text()
    assert os.path.getsize(bag / 'run_0.mcap') > 0


def test_the_saturation_benchmark_records_the_stacks_own_messages(bench_module):
    """bench/recorder_saturation.py times the recorder with the bytes the nodes publish: one
    message of each per-step topic of the stack, a well-formed message of its type."""
    from rclpy.serialization import deserialize_message
    bench = bench_module('recorder_saturation')
    messages = bench.step_messages()
    assert set(messages) == set(DEFAULT_TOPICS) - {interface.DIAGNOSTICS,
                                                   interface.PARAMETER_EVENTS}
    for topic, data in messages.items():
        msg = deserialize_message(data, message_class(DEFAULT_TOPICS[topic]))
        stamp = msg.clock if topic == interface.CLOCK else msg.header.stamp
        assert (stamp.sec, stamp.nanosec) == (1, 0), topic
        if topic != interface.CLOCK:
            assert msg.header.frame_id in (interface.ODOM_FRAME, interface.BASE_FRAME), topic


def test_a_stamp_far_past_the_clock_is_filed_at_the_last_one_and_a_bad_message_is_skipped(
        ros_context, tmp_path):
    """A review's findings: one odometry stamped in 2038 made the bag 68 years long (its
    log time was its stamp), and one truncated odometry made every reader of the project
    fail on the whole bag. The first is filed at the last stamp (counted); the second is
    recorded as it came, and the readers skip and count it."""
    from vsc_bringup.bag.reader import read_metadata_yaml, read_with_mcap
    from vsc_bringup.signals import load_run
    topics = {interface.CLOCK: 'rosgraph_msgs/msg/Clock', interface.ODOM: 'nav_msgs/msg/Odometry'}
    executor = make_executor(ros_context)
    recorder = Recorder(topics, bag_dir=tmp_path / 'run', context=ros_context)
    feeder = rclpy.create_node('feeder', context=ros_context)
    pubs = {t: feeder.create_publisher(message_class(ty), t, STREAM_QOS)
            for t, ty in topics.items()}
    executor.add_node(recorder)
    executor.add_node(feeder)
    clock, t = stamped('rosgraph_msgs/msg/Clock', 3)
    good, _ = stamped('nav_msgs/msg/Odometry', 3)
    future, _ = stamped('nav_msgs/msg/Odometry', 3)
    future.header.stamp = Time(sec=2**31 - 2)
    clock_far, _ = stamped('rosgraph_msgs/msg/Clock', 3)
    clock_far.clock = Time(sec=2**31 - 2)
    from rclpy.serialization import serialize_message
    truncated = serialize_message(good)[:60]
    try:
        spin_until(executor, lambda: all(p.get_subscription_count() for p in pubs.values()),
                   20.0, 'the recorder to match')
        pubs[interface.CLOCK].publish(clock)
        spin_until(executor, lambda: recorder.message_count == 1, 20.0, 'the clock')
        pubs[interface.CLOCK].publish(clock_far)              # a corrupt /clock, in 2038
        spin_until(executor, lambda: recorder.message_count == 2, 20.0, 'the far clock')
        for msg in (good, future, truncated):
            pubs[interface.ODOM].publish(msg)
        spin_until(executor, lambda: recorder.message_count == 5, 20.0, 'the odometry')
        recorder.close()
    finally:
        executor.shutdown(timeout_sec=1.0)
        recorder.destroy_node()
        feeder.destroy_node()
    assert recorder.fallback_counts == {interface.CLOCK: 1, interface.ODOM: 1}
    meta = read_metadata_yaml(tmp_path / 'run')
    assert meta['duration']['nanoseconds'] == 0 and meta['message_count'] == 5
    with pytest.raises(Exception):
        read_with_mcap(tmp_path / 'run')                 # strict by default
    skipped: dict[str, int] = {}
    messages = read_with_mcap(tmp_path / 'run', undecodable=skipped)
    assert skipped == {interface.ODOM: 1}
    assert [ns for ns, _m in messages[interface.ODOM]] == [t, t]
    run = load_run(tmp_path / 'run')
    assert any('1 message(s) that do not decode' in n for n in run.notes), run.notes
