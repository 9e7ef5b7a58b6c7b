"""BagWriter against independent readers: rosbags, mcap + mcap_ros2, a strict record check.

Messages are real ones, serialized by rclpy (no context needed), with known stamps. Every
JointState fills all four arrays, as the stack's do: ``serialize_message`` (rmw_serialize)
pads its output to its size estimate with uninitialised bytes, up to 7 past the CDR payload
(e.g. a JointState with an empty ``effort``), and rosbags refuses more than 3. Messages that
arrive over DDS, as the recorder gets them, carry the exact payload.
"""
from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml

from bagcheck import check_mcap

serialization = pytest.importorskip('rclpy.serialization')
from builtin_interfaces.msg import Time  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from vsc_bringup.bag import BagFolderError, BagWriter, header_stamp_ns  # noqa: E402
from vsc_bringup.bag.writer import qos_yaml  # noqa: E402
from vsc_plant.ros_common import STREAM_QOS  # noqa: E402

TYPES = {
    '/vsc/odom': 'nav_msgs/msg/Odometry',
    '/vsc/joint_states': 'sensor_msgs/msg/JointState',
    '/clock': 'rosgraph_msgs/msg/Clock',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
}
N = 300
DT_NS = 1_000_000  # 1 kHz of simulation time


def share_json_hash(type_name: str) -> str:
    """The RIHS01 hash straight from the installed .json (not via the code under test)."""
    pkg, _, name = type_name.split('/')
    data = json.loads((Path(sys.prefix) / 'share' / pkg / 'msg' / f'{name}.json').read_text())
    return data['type_hashes'][0]['hash_string']


def stamp(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def make_messages(n: int = N, t0_ns: int = 2_500_000_000) -> list[tuple[str, object, int]]:
    """(topic, message, stamp_ns) for each topic at each step, with distinct values."""
    out = []
    for i in range(n):
        t = t0_ns + i * DT_NS
        odom = Odometry()
        odom.header.stamp = stamp(t)
        odom.header.frame_id = 'odom'
        odom.child_frame_id = 'base_link'
        odom.pose.pose.position.x = 0.25 * i
        odom.twist.twist.angular.z = -0.001 * i
        out.append(('/vsc/odom', odom, t))
        joints = JointState()
        joints.header.stamp = stamp(t)
        joints.name = ['wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr']
        joints.position = [0.01 * i] * 4
        joints.velocity = [float(i), float(i) + 0.5, float(i) + 1.0, float(i) + 1.5]
        joints.effort = [-1.0 * i] * 4
        out.append(('/vsc/joint_states', joints, t))
        out.append(('/clock', Clock(clock=stamp(t)), t))
        if i % 100 == 0:
            diag = DiagnosticArray()
            diag.header.stamp = stamp(t)
            diag.status = [DiagnosticStatus(level=DiagnosticStatus.OK, name='plant',
                                            message=f'step {i}',
                                            values=[KeyValue(key='i', value=str(i))])]
            out.append(('/diagnostics', diag, t))
    return out


def write_bag(path: Path, messages, **kwargs) -> BagWriter:
    with BagWriter(path, **kwargs) as writer:
        for topic, type_name in TYPES.items():
            writer.add_topic(topic, type_name, STREAM_QOS)
        writer.add_metadata('vsc_run', {'parameters': yaml.safe_dump({'plant': {'mass': 1500.0}}),
                                        'version': 'test 1.0'})
        for topic, msg, t in messages:
            data = serialization.serialize_message(msg)
            writer.write(topic, data, header_stamp_ns(data))
    return writer


def expected_counts(messages) -> dict[str, int]:
    counts = {topic: 0 for topic in TYPES}
    for topic, _msg, _t in messages:
        counts[topic] += 1
    return counts


@pytest.fixture
def bag(tmp_path):
    messages = make_messages()
    path = tmp_path / 'run1'
    write_bag(path, messages, chunk_size=16 * 1024)
    return path, messages


# ---------------------------------------------------------------------- header stamps

def test_header_stamp_from_real_cdr():
    for topic, msg, t in make_messages(3):
        data = serialization.serialize_message(msg)
        assert data[:2] == b'\x00\x01', 'rclpy writes CDR_LE'
        assert header_stamp_ns(data) == t, topic


def test_header_stamp_big_endian_and_rejections():
    body = struct.pack('>iI', 7, 123) + b'\x00' * 8
    assert header_stamp_ns(b'\x00\x00\x00\x00' + body) == 7_000_000_123
    assert header_stamp_ns(b'\x00\x01\x00\x00' + struct.pack('<iI', 7, 5)) == 7_000_000_005
    assert header_stamp_ns(b'\x00\x01\x00\x00' + b'\x00' * 7) is None           # too short
    assert header_stamp_ns(b'\x00\x03\x00\x00' + struct.pack('<iI', 1, 1)) is None  # PL_CDR_LE
    assert header_stamp_ns(b'\x00\x01\x00\x00' + struct.pack('<iI', 1, 10**9)) is None
    assert header_stamp_ns(b'\x00\x01\x00\x00' + struct.pack('<iI', -1, 0)) is None


def test_header_stamp_of_xcdr2():
    """Plain XCDR2 with the DDS-XTypes 1.3 ids (0x0006 / 0x0007): the stamp right after the
    encapsulation header. Delimited XCDR2 (0x0008 / 0x0009) nests a DHEADER per appendable
    struct, so no fixed offset holds: a Clock with DHEADERs on both structs must fall back,
    not read a length as seconds. The XTypes 1.2 values 0x0010 / 0x0011 nobody writes."""
    le, be = struct.pack('<iI', 7, 5), struct.pack('>iI', 7, 5)
    assert header_stamp_ns(b'\x00\x07\x00\x00' + le) == 7_000_000_005
    assert header_stamp_ns(b'\x00\x06\x00\x00' + be) == 7_000_000_005
    nested = struct.pack('<II', 12, 8) + le                  # Clock{ DHEADER Time{ DHEADER ...
    assert header_stamp_ns(b'\x00\x09\x00\x00' + nested) is None
    assert header_stamp_ns(b'\x00\x11\x00\x00' + le) is None


# ------------------------------------------------------------------- metadata.yaml

def test_metadata_yaml_is_rosbag2_v9(bag):
    path, messages = bag
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    stamps = [t for _topic, _msg, t in messages]
    assert info['version'] == 9
    assert info['storage_identifier'] == 'mcap'
    assert info['ros_distro'] == 'jazzy'
    assert info['relative_file_paths'] == ['run1_0.mcap']
    assert (path / 'run1_0.mcap').is_file()
    assert info['message_count'] == len(messages)
    assert info['starting_time']['nanoseconds_since_epoch'] == min(stamps)
    assert info['duration']['nanoseconds'] == max(stamps) - min(stamps)
    assert info['compression_format'] == '' and info['compression_mode'] == ''
    assert info['files'] == [{'path': 'run1_0.mcap',
                              'starting_time': {'nanoseconds_since_epoch': min(stamps)},
                              'duration': {'nanoseconds': max(stamps) - min(stamps)},
                              'message_count': len(messages)}]
    assert isinstance(info['custom_data'], dict)
    counts = expected_counts(messages)
    assert [t['topic_metadata']['name'] for t in info['topics_with_message_count']] == list(TYPES)
    for entry in info['topics_with_message_count']:
        meta = entry['topic_metadata']
        assert entry['message_count'] == counts[meta['name']]
        assert meta['type'] == TYPES[meta['name']]
        assert meta['serialization_format'] == 'cdr'
        assert meta['type_description_hash'] == share_json_hash(meta['type'])
        (qos,) = meta['offered_qos_profiles']
        assert qos['history'] == 'keep_last' and qos['depth'] == 10
        assert qos['reliability'] == 'reliable' and qos['durability'] == 'volatile'
        assert set(qos['deadline']) == {'sec', 'nsec'}


# --------------------------------------------------------------------------- rosbags

def test_rosbags_anyreader_reads_everything(bag):
    from rosbags.highlevel import AnyReader
    path, messages = bag
    counts = expected_counts(messages)
    want = {}
    for topic, msg, t in messages:
        want.setdefault(topic, []).append((t, msg))
    got: dict[str, list] = {}
    with AnyReader([Path(path)]) as reader:
        assert {c.topic for c in reader.connections} == set(TYPES)
        for conn in reader.connections:
            assert conn.msgtype == TYPES[conn.topic]
            assert conn.msgcount == counts[conn.topic]
            assert conn.digest == share_json_hash(conn.msgtype)
            (qos,) = conn.ext.offered_qos_profiles
            assert qos.reliability.name == 'RELIABLE' and qos.depth == 10
        assert reader.message_count == len(messages)
        for conn, timestamp, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            got.setdefault(conn.topic, []).append((timestamp, msg))
    for topic, items in want.items():
        assert len(got[topic]) == len(items)
        for (t, msg), (t_read, read) in zip(items, got[topic]):
            assert t_read == t
            stamp_field = read.clock if topic == '/clock' else read.header.stamp
            assert stamp_field.sec * 10**9 + stamp_field.nanosec == t_read
            if topic == '/vsc/odom':
                assert read.pose.pose.position.x == msg.pose.pose.position.x
                assert read.twist.twist.angular.z == msg.twist.twist.angular.z
                assert read.child_frame_id == 'base_link'
            elif topic == '/vsc/joint_states':
                assert list(read.name) == list(msg.name)
                assert list(read.velocity) == list(msg.velocity)
            elif topic == '/diagnostics':
                assert read.status[0].message == msg.status[0].message
                assert read.status[0].values[0].value == msg.status[0].values[0].value


# ------------------------------------------------------------------- mcap + mcap_ros2

def test_mcap_reader_decodes_and_metadata_is_rosbag2(bag):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    path, messages = bag
    want = {}
    for topic, msg, t in messages:
        want.setdefault(topic, []).append((t, msg))
    got: dict[str, list] = {}
    with open(path / 'run1_0.mcap', 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        for channel in summary.channels.values():
            schema = summary.schemas[channel.schema_id]
            assert channel.message_encoding == 'cdr'
            assert schema.encoding == 'ros2msg'
            assert schema.name == TYPES[channel.topic]
            assert channel.metadata['topic_type_hash'] == share_json_hash(schema.name)
            (qos,) = yaml.safe_load(channel.metadata['offered_qos_profiles'])
            assert qos['reliability'] == 'reliable' and qos['history'] == 'keep_last'
        for _schema, channel, message, decoded in reader.iter_decoded_messages():
            got.setdefault(channel.topic, []).append((message.log_time, decoded))
            assert message.publish_time == message.log_time
    for topic, items in want.items():
        assert [t for t, _ in got[topic]] == [t for t, _ in items]
        if topic == '/vsc/odom':
            assert [m.pose.pose.position.x for _, m in got[topic]] == \
                [m.pose.pose.position.x for _, m in items]
        if topic == '/clock':
            assert [m.clock.sec * 10**9 + m.clock.nanosec for _, m in got[topic]] == \
                [t for t, _ in items]
    with open(path / 'run1_0.mcap', 'rb') as stream:
        records = {m.name: m.metadata for m in make_reader(stream).iter_metadata()}
    assert set(records) == {'vsc_run', 'rosbag2'}
    assert yaml.safe_load(records['vsc_run']['parameters']) == {'plant': {'mass': 1500.0}}
    assert records['vsc_run']['version'] == 'test 1.0'
    stored = yaml.safe_load(records['rosbag2']['serialized_metadata'])
    on_disk = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert stored == on_disk


def test_schema_text_holds_every_dependency(bag):
    from mcap.reader import make_reader
    path, _messages = bag
    share = Path(sys.prefix) / 'share'
    with open(path / 'run1_0.mcap', 'rb') as stream:
        summary = make_reader(stream).get_summary()
    texts = {s.name: s.data.decode() for s in summary.schemas.values()}
    odom = texts['nav_msgs/msg/Odometry']
    assert odom.startswith((share / 'nav_msgs/msg/Odometry.msg').read_text())
    for dep in ('geometry_msgs/PoseWithCovariance', 'geometry_msgs/Pose', 'geometry_msgs/Point',
                'geometry_msgs/Quaternion', 'geometry_msgs/TwistWithCovariance',
                'geometry_msgs/Twist', 'geometry_msgs/Vector3', 'std_msgs/Header',
                'builtin_interfaces/Time'):
        pkg, name = dep.split('/')
        block = f'{"=" * 80}\nMSG: {dep}\n' + (share / pkg / 'msg' / f'{name}.msg').read_text()
        assert block in odom, dep
    assert odom.count('MSG: ') == 9      # each dependency once
    assert 'MSG: diagnostic_msgs/KeyValue' in texts['diagnostic_msgs/msg/DiagnosticArray']


def test_strict_structure(bag):
    path, messages = bag
    result = check_mcap(str(path / 'run1_0.mcap'))
    assert result.header.profile == 'ros2'
    assert len(result.messages) == len(messages)
    assert result.chunks > 1                       # small chunks: several, all indexed
    assert [m.name for m in result.metadata] == ['vsc_run', 'rosbag2']


def test_pymcap_cli_doctor_if_available(bag):
    """Optional: pymcap-cli's `doctor` (PyPI), when on PATH or named by VSC_PYMCAP_CLI."""
    import shutil
    exe = os.environ.get('VSC_PYMCAP_CLI') or shutil.which('pymcap-cli')
    if not exe:
        pytest.skip('pymcap-cli not installed')
    path, _ = bag
    out = subprocess.run([exe, 'doctor', str(path / 'run1_0.mcap')], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    assert 'error' not in out.stdout.lower().replace('errors', '')


# --------------------------------------------------------------------------- refusals

def test_refuses_non_empty_folder(tmp_path):
    (tmp_path / 'run').mkdir()
    (tmp_path / 'run' / 'notes.txt').write_text('keep me')
    with pytest.raises(BagFolderError, match='not empty'):
        BagWriter(tmp_path / 'run')
    assert sorted(p.name for p in (tmp_path / 'run').iterdir()) == ['notes.txt']


def test_accepts_empty_existing_folder(tmp_path):
    (tmp_path / 'run').mkdir()
    BagWriter(tmp_path / 'run').close()
    assert (tmp_path / 'run' / 'metadata.yaml').is_file()


def test_refuses_unusable_path(tmp_path):
    (tmp_path / 'afile').write_text('x')
    with pytest.raises(BagFolderError, match='not a folder'):
        BagWriter(tmp_path / 'afile')
    with pytest.raises(BagFolderError, match='not writable'):
        BagWriter(tmp_path / 'afile' / 'run')


@pytest.mark.skipif(hasattr(os, 'geteuid') and os.geteuid() == 0,
                    reason='root ignores directory permissions')
def test_refuses_read_only_folder(tmp_path):
    ro = tmp_path / 'ro'
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(BagFolderError, match='not writable'):
            BagWriter(ro / 'run')
    finally:
        ro.chmod(0o700)


def test_refuses_nearly_full_disk(tmp_path):
    with pytest.raises(BagFolderError, match='free'):
        BagWriter(tmp_path / 'run', min_free_bytes=1 << 62)
    assert not (tmp_path / 'run').exists()


_FILL_DISK = textwrap.dedent('''
    import json, resource, signal, sys
    from pathlib import Path
    from vsc_bringup.bag import BagWriteError, BagWriter
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)        # get EFBIG instead of a signal
    resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))
    w = BagWriter(Path(sys.argv[1]), chunk_size=8192, flush_period_s=0.0, min_free_bytes=0)
    w.add_topic('/clock', 'rosgraph_msgs/msg/Clock', None)
    data = b'\\x00\\x01\\x00\\x00' + bytes(8)
    written, error, again, on_close = 0, None, None, None
    try:
        for i in range(10**6):
            w.write('/clock', data, i)
            written += 1
    except BagWriteError as err:
        error = str(err)
    try:
        w.write('/clock', data, 0)
    except BagWriteError as err:
        again = type(err).__name__
    try:
        w.close()
    except BagWriteError as err:
        on_close = type(err).__name__
    print(json.dumps({'written': written, 'flushed': w.flushed_message_count, 'error': error,
                      'again': again, 'on_close': on_close}))
''')


def test_write_error_raises_typed_error_and_flushed_part_recovers(tmp_path):
    """A file-size limit stands in for a full disk: the write fails loudly, every time."""
    from vsc_bringup.bag.recover import recover
    out = subprocess.run([sys.executable, '-c', _FILL_DISK, str(tmp_path / 'run')],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result['error'] is not None and 'incomplete' in result['error']
    assert result['again'] == 'BagWriteError' and result['on_close'] == 'BagWriteError'
    assert 0 < result['flushed'] <= result['written']
    assert not (tmp_path / 'run' / 'metadata.yaml').exists()
    report = recover(tmp_path / 'run', tmp_path / 'salvage')
    # The write that failed may still have reached the disk (its chunk got out, its index
    # did not): at most that one more, never fewer than were flushed.
    assert result['flushed'] <= report.messages <= result['written'] + 1
    check_mcap(str(tmp_path / 'salvage' / 'salvage_0.mcap'))


# --------------------------------------------------------------------------- QoS text

def test_qos_yaml_matches_rosbag2_field_set():
    profiles = yaml.safe_load(qos_yaml(STREAM_QOS))
    assert list(profiles[0]) == ['history', 'depth', 'reliability', 'durability', 'deadline',
                                 'lifespan', 'liveliness', 'liveliness_lease_duration',
                                 'avoid_ros_namespace_conventions']
    assert yaml.safe_load(qos_yaml(None)) == []
    text = ('- history: unknown\n  depth: 0\n  reliability: best_effort\n  durability: volatile\n'
            '  deadline:\n    sec: 9223372036\n    nsec: 854775807\n')
    (parsed,) = yaml.safe_load(qos_yaml(text))
    assert parsed['reliability'] == 'best_effort' and parsed['deadline']['sec'] == 9223372036


# --------------------------------------------------------------------------- flushing

def test_flush_puts_every_message_on_disk_while_the_bag_is_open(tmp_path):
    """What a SIGKILL would leave: after flush(), a streaming reader gets every message."""
    from mcap.reader import NonSeekingReader
    flushes = []
    writer = BagWriter(tmp_path / 'run', flush_period_s=3600.0, on_flush=flushes.append)
    writer.add_topic('/clock', 'rosgraph_msgs/msg/Clock', STREAM_QOS)
    for i in range(5):
        data = serialization.serialize_message(Clock(clock=stamp(i * DT_NS)))
        writer.write('/clock', data, i * DT_NS)
    assert writer.flushed_message_count == 0
    assert writer.maybe_flush() is False          # the period has not passed
    writer.flush()
    assert writer.flushed_message_count == 5 and flushes == [5]
    with open(writer.file_path, 'rb') as stream:
        got = []
        try:
            for _s, channel, message in NonSeekingReader(stream).iter_messages(
                    log_time_order=False):
                got.append((channel.topic, message.log_time))
        except Exception:  # noqa: BLE001 - the open file has no footer yet
            pass
    assert got == [('/clock', i * DT_NS) for i in range(5)]
    writer.close()
    assert writer.closed


def test_pure_modules_do_not_import_rclpy():
    code = ('import sys\n'
            'import vsc_bringup.bag.writer, vsc_bringup.bag.schema, vsc_bringup.bag.reader\n'
            'import vsc_bringup.bag.recover, vsc_bringup.bag.cli\n'
            'print("rclpy" in sys.modules)\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == 'False'


def test_a_bag_split_over_several_files_is_refused_not_read_in_part(tmp_path):
    """metadata.yaml naming two files (a recording split by size): the readers read one file,
    so the bag is refused by name rather than read up to the end of its first file; one
    file's own path reads that part."""
    from vsc_bringup.bag.reader import SplitBagError, mcap_path
    bag = tmp_path / 'split'
    bag.mkdir()
    meta = {'rosbag2_bagfile_information': {
        'version': 9, 'relative_file_paths': ['split_0.mcap', 'split_1.mcap']}}
    (bag / 'metadata.yaml').write_text(yaml.safe_dump(meta))
    for name in ('split_0.mcap', 'split_1.mcap'):
        (bag / name).write_bytes(b'')
    with pytest.raises(SplitBagError, match='split over 2 files'):
        mcap_path(bag)
    assert mcap_path(bag / 'split_1.mcap') == bag / 'split_1.mcap'
