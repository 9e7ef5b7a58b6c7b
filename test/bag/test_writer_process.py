"""The bag writer in a child process: the same bag as the inline writer, errors where the
caller sees them, and a complete bag when the writing process is killed."""
from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time

import pytest

from vsc_bringup.bag.reader import read_metadata_yaml, read_with_mcap, read_with_rosbags
from vsc_bringup.bag.schema import SchemaError
from vsc_bringup.bag.writer import BagFolderError, BagWriteError, BagWriter
from vsc_bringup.bag.writer_process import BagWriterProcess
from vsc_plant import wire

ODOM = wire.odometry_encoder('odom', 'base_link')
CLOCK = wire.clock_encoder()


def fill(writer, n: int) -> None:
    writer.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    writer.add_topic('/vsc/odom', 'nav_msgs/msg/Odometry')
    writer.add_metadata('vsc_run', {'parameters': 'x: 1'})
    for k in range(n):
        ns = k * 1_000_000
        writer.write('/clock', CLOCK.encode(0, ns), ns)
        writer.write('/vsc/odom', ODOM.encode(0, ns, *[k * 0.5] * 13), ns)


def test_same_bag_as_the_inline_writer(tmp_path):
    with BagWriterProcess(tmp_path / 'proc', batch_bytes=4096) as w:
        fill(w, 3000)
        assert w.message_count == 6000
    with BagWriter(tmp_path / 'inline') as w2:
        fill(w2, 3000)
    assert w.counts == w2.counts == {'/clock': 3000, '/vsc/odom': 3000}
    a, b = read_with_mcap(tmp_path / 'proc'), read_with_mcap(tmp_path / 'inline')
    for topic in a:
        assert [(t, m.header.stamp.nanosec if topic != '/clock' else m.clock.nanosec)
                for t, m in a[topic]] == [(t, m.header.stamp.nanosec if topic != '/clock'
                                           else m.clock.nanosec) for t, m in b[topic]]
    assert [m.twist.twist.linear.x for _, m in a['/vsc/odom']] == [k * 0.5 for k in range(3000)]
    meta_a, meta_b = read_metadata_yaml(tmp_path / 'proc'), read_metadata_yaml(tmp_path / 'inline')
    assert meta_a['topics_with_message_count'] == meta_b['topics_with_message_count']
    assert meta_a['message_count'] == 6000
    assert len(read_with_rosbags(tmp_path / 'proc')['/vsc/odom']) == 3000


def test_start_up_errors_are_raised_here(tmp_path):
    used = tmp_path / 'used'
    used.mkdir()
    (used / 'x.txt').write_text('earlier')
    with pytest.raises(BagFolderError, match='not empty'):
        BagWriterProcess(used)
    with BagWriterProcess(tmp_path / 'ok') as w:
        with pytest.raises(SchemaError):          # as BagWriter raises it
            w.add_topic('/x', 'not a type')


def test_a_dead_writer_process_is_an_error_for_the_caller(tmp_path):
    w = BagWriterProcess(tmp_path / 'dead', batch_bytes=1024)
    w.add_topic('/vsc/odom', 'nav_msgs/msg/Odometry')
    w._proc.kill()
    w._proc.join(5)
    with pytest.raises(BagWriteError):
        for k in range(200):                      # enough to send a batch into the dead pipe
            w.write('/vsc/odom', ODOM.encode(0, k, *[0.0] * 13), k)
    with pytest.raises(BagWriteError):
        w.close()


def test_a_writer_process_that_died_unnoticed_fails_the_close(tmp_path):
    """Killed after a few messages that never filled a batch: nothing was sent into the dead
    pipe, so only close() can tell; it must not report the lost bag as closed."""
    w = BagWriterProcess(tmp_path / 'lost', flush_period_s=3600.0)
    w.add_topic('/vsc/odom', 'nav_msgs/msg/Odometry')
    for k in range(50):
        w.write('/vsc/odom', ODOM.encode(0, k, *[1.0] * 13), k)
    w._proc.kill()
    w._proc.join(5)
    with pytest.raises(BagWriteError, match='ended early'):
        w.close()


def test_a_topic_added_twice_keeps_its_index(tmp_path):
    """As BagWriter: adding a topic again changes nothing, so later topics are filed under
    their own names (they went under the wrong one), and another type is refused."""
    from vsc_bringup.bag.writer import BagError
    with BagWriterProcess(tmp_path / 'twice') as w:
        for name in ('/a', '/b', '/a', '/c'):
            w.add_topic(name, 'rosgraph_msgs/msg/Clock')
        with pytest.raises(BagError, match='already added'):
            w.add_topic('/a', 'nav_msgs/msg/Odometry')
        for k in range(3):
            w.write('/c', CLOCK.encode(0, k), k)
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in read_metadata_yaml(tmp_path / 'twice')['topics_with_message_count']}
    assert counts == {'/a': 0, '/b': 0, '/c': 3}


CHILD = textwrap.dedent('''
    import sys, time
    from vsc_bringup.bag.writer_process import BagWriterProcess
    from vsc_plant import wire
    enc = wire.odometry_encoder('odom', 'base_link')
    w = BagWriterProcess(sys.argv[1], flush_period_s=3600.0)
    w.add_topic('/vsc/odom', 'nav_msgs/msg/Odometry')
    for k in range(500):
        w.write('/vsc/odom', enc.encode(0, k, *[1.0] * 13), k)
    w.maybe_flush()                               # hands the buffer over, no fsync
    print('SENT', flush=True)
    time.sleep(60)
''')


def test_killing_the_writing_process_leaves_a_complete_bag(tmp_path):
    """SIGKILL of the process that owns the writer: the child writes what it was given and
    closes the bag (metadata.yaml, summary): nothing to recover."""
    bag = tmp_path / 'killed'
    proc = subprocess.Popen([sys.executable, '-c', CHILD, str(bag)], stdout=subprocess.PIPE,
                            text=True)
    try:
        assert proc.stdout.readline().strip() == 'SENT'
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    deadline = time.monotonic() + 20
    while not (bag / 'metadata.yaml').exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert read_metadata_yaml(bag)['message_count'] == 500
    assert len(read_with_mcap(bag)['/vsc/odom']) == 500
